"""BehaviorTree.CPP v4.10's own example and test trees, and Nav2's, through the loader with
``allow_unknown`` (issue 20 "Done when"). The corpus is ``tests/fixtures/btcpp_corpus`` (see
its NOTICE and extract.py): every raw-string tree of BT.CPP's ``examples/*.cpp`` and
``tests/*.cpp``, its XML files, and Nav2's ``nav2_bt_navigator/behavior_trees``.

``manifest.json`` marks the strings whose C++ test expects BT.CPP to throw (an ``*_THROW``
in the test around it: malformed trees, recursion, duplicate names ..., but also trees that
throw only when ticked); the fraction is over the others, the trees BT.CPP accepts. A file
with several trees and no ``main_tree_to_execute`` is loaded with the tree no other tree
uses as a SubTree (BT.CPP's tests name it in ``createTree``).
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import py_trees
import pytest

from glance_say_bt.cli import main
from glance_say_bt.cli.plugins import plugin_palette
from glance_say_bt.clock import FakeClock
from glance_say_bt.trees.xml_loader import (
    NodePalette,
    TreeLoadError,
    default_palette,
    load_tree,
    validate_tree,
)

CORPUS = Path(__file__).resolve().parent / "fixtures" / "btcpp_corpus"
MANIFEST: dict[str, dict[str, Any]] = json.loads((CORPUS / "manifest.json").read_text())
CTX = SimpleNamespace(clock=FakeClock())
BTCPP_SHARE = 0.9
"""The least share of BT.CPP's accepted trees that must validate and load (245 of 255 did
when this was written; the rest use a SubTree registered from another string, are not XML,
or are negative tests the manifest does not mark)."""


@pytest.fixture(autouse=True)
def _clean_blackboard() -> Any:
    py_trees.blackboard.Blackboard.clear()
    yield
    py_trees.blackboard.Blackboard.clear()


def _top_tree(path: Path) -> str | None:
    """The BehaviorTree no other one instantiates (when there is exactly one)."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError:
        return None
    ids = [t.attrib.get("ID") for t in root.findall("BehaviorTree")]
    used = {s.attrib.get("ID") for s in root.iter("SubTree")}
    top = [i for i in ids if i and i not in used]
    return top[0] if len(top) == 1 else None


def _accepts(path: Path, palette: NodePalette) -> str | None:
    """None when ``path`` validates and loads with ``allow_unknown``; else why not."""
    errors = [d for d in validate_tree(path, palette=palette, allow_unknown=True)
              if d.severity == "error"]
    if errors:
        return f"validate: {errors[0].message}"
    try:
        load_tree(path, palette=palette, ctx=CTX, allow_unknown=True)
    except TreeLoadError as exc:
        if "loading needs" not in exc.diagnostics[0].message:
            return f"load: {exc.diagnostics[0].message}"
        py_trees.blackboard.Blackboard.clear()
        try:
            load_tree(path, palette=palette, ctx=CTX, allow_unknown=True,
                      main_tree_id=_top_tree(path))
        except TreeLoadError as again:
            return f"load: {again.diagnostics[0].message}"
    return None


def _files(prefix: str, *, throws: bool) -> list[Path]:
    return [CORPUS / name for name, info in sorted(MANIFEST.items())
            if name.startswith(prefix) and info["throws"] is throws]


def test_the_corpus_is_all_there() -> None:
    assert len(_files("BehaviorTree.CPP/", throws=False)) > 200
    assert len(_files("navigation2/", throws=False)) >= 10
    assert all(path.exists() for path in _files("", throws=False))
    assert (CORPUS / "NOTICE").exists() and (CORPUS / "BehaviorTree.CPP" / "LICENSE").exists()


def test_most_of_bt_cpps_own_trees_validate_and_load() -> None:
    palette = default_palette()
    files = _files("BehaviorTree.CPP/", throws=False)
    refused = {p.name: why for p in files if (why := _accepts(p, palette)) is not None}
    share = 1 - len(refused) / len(files)
    assert share >= BTCPP_SHARE, (f"{share:.0%} of {len(files)}", refused)


NAV2_MODELS = CORPUS / "navigation2" / "nav2_tree_nodes.xml"


def test_navs_trees_validate_against_bt_cpps_builtins() -> None:
    # Nav2's own nodes (Wait, Spin ...) are stand-ins; this project's leaves left out
    palette = NodePalette.from_registry(include_registry=False)
    refused = {p.name: why for p in _files("navigation2/", throws=False)
               if (why := _accepts(p, palette)) is not None}
    assert refused == {}


def test_navs_trees_load_with_the_full_palette_and_navs_models() -> None:
    # Nav2's models file declares its nodes (its Wait takes wait_duration, this project's
    # Wait seconds): the declared nodes win, as registering them in BT.CPP's factory does
    full = plugin_palette()
    nav2 = plugin_palette(models=[NAV2_MODELS])
    assert nav2["Wait"] is not full["Wait"] and nav2["Sequence"] is full["Sequence"]
    files = _files("navigation2/", throws=False)
    for path in files:
        assert [d.message for d in validate_tree(path, palette=nav2)
                if d.severity == "error"] == [], path.name
        py_trees.blackboard.Blackboard.clear()
        load_tree(path, palette=nav2, ctx=CTX)
    # without the models, the full palette's Wait is checked, and the error says why
    clashes = [d.message for p in files for d in validate_tree(p, palette=full)
               if "wait_duration" in d.message]
    assert clashes and all("another project's Wait?" in m for m in clashes)


def test_cli_validates_navs_trees_with_its_models(capsys: pytest.CaptureFixture[str]) -> None:
    files = [str(p) for p in _files("navigation2/", throws=False)]
    assert main(["tree", "validate", "--models", str(NAV2_MODELS), *files]) == 0
    out = capsys.readouterr().out
    assert out.count(": valid") == len(files)
    assert main(["tree", "validate", "--models", str(CORPUS / "NOTICE"), files[0]]) == 2
    assert "error: --models" in capsys.readouterr().out


@pytest.mark.parametrize("name", [
    "tests__gtest_subtree__21.xml",  # duplicate SubTree names
    "tests__gtest_subtree__18.xml",  # a tree that instantiates itself
    "tests__gtest_if_then_else__08.xml",  # four children
    "tests__gtest_factory__17.xml",  # not XML
])
def test_trees_bt_cpp_refuses_are_refused(name: str) -> None:
    assert _accepts(CORPUS / "BehaviorTree.CPP" / name, default_palette()) is not None
