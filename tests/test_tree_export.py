"""Groot2 export and round trip (issue 20 part 4): ``tree export`` writes BT.CPP v4 XML with a
complete ``<TreeNodesModel>``; export -> validate -> load gives the same tree (structure,
ports and remaps). And the CLI's ``tree validate FILE...``, ``--main-tree``,
``--allow-unknown``."""

from __future__ import annotations

import io
import xml.etree.ElementTree as ET
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import py_trees
import pytest
from py_trees.ports import PortsMixin
from rich.console import Console

from glance_say_bt.cli import main
from glance_say_bt.cli.trees import cmd_tree_export, cmd_tree_validate
from glance_say_bt.clock import FakeClock
from glance_say_bt.trees.btcpp import port_specs
from glance_say_bt.trees.xml_export import BUILTINS, export_document, export_root
from glance_say_bt.trees.xml_loader import default_palette, load_tree, validate_tree

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT / "tests" / "fixtures" / "btcpp_corpus" / "BehaviorTree.CPP"
PALETTE = default_palette()
CTX = SimpleNamespace(clock=FakeClock())


@pytest.fixture(autouse=True)
def _clean_blackboard() -> Any:
    py_trees.blackboard.Blackboard.clear()
    yield
    py_trees.blackboard.Blackboard.clear()


def shape(root: py_trees.behaviour.Behaviour) -> list[tuple[Any, ...]]:
    """Each node, depth first: depth, class, name, ports (entry key, or literal value) and
    the names its SubTree instance remaps (what scripts resolve)."""
    rows = []

    def walk(node: py_trees.behaviour.Behaviour, depth: int) -> None:
        ports: dict[str, Any] = {}
        if isinstance(node, PortsMixin):
            for port in {**node.input_ports(), **node.output_ports()}:
                key = node._get_blackboard_key(port)
                if str(node.id) not in key:
                    ports[port] = ("entry", key)
                elif key.endswith("__const"):
                    ports[port] = ("literal", py_trees.blackboard.Blackboard.storage.get(key))
        remaps = dict(getattr(node, "key_remappings", None) or {})
        rows.append((depth, type(node).__name__, node.name, ports, remaps))
        for child in node.children:
            walk(child, depth + 1)

    walk(root, 0)
    return rows


ROUND_TRIPS = [
    (ROOT / "trees" / "examples" / "pour_into_bowl.xml", None),
    (CORPUS / "examples__t14_subtree_model__00.xml", "MySub"),
    (CORPUS / "examples__t06_subtree_port_remapping__00.xml", "MainTree"),
    (CORPUS / "tests__gtest_subtree__04.xml", "MainTree"),
    (CORPUS / "examples__t16_global_blackboard__00.xml", "MainTree"),
    (CORPUS / "tests__gtest_preconditions__10.xml", "Main"),
]


@pytest.mark.parametrize(("path", "main_id"), ROUND_TRIPS, ids=lambda p: getattr(p, "name", p))
def test_export_validate_load_gives_the_same_tree(path: Path, main_id: str | None,
                                                  tmp_path: Path) -> None:
    first = shape(load_tree(path, palette=PALETTE, ctx=CTX, main_tree_id=main_id,
                            allow_unknown=True))
    py_trees.blackboard.Blackboard.clear()
    out = tmp_path / "exported.xml"
    out.write_text(export_document(path, palette=PALETTE, main_tree_id=main_id,
                                   allow_unknown=True))
    assert [d for d in validate_tree(out, palette=PALETTE, allow_unknown=True)
            if d.severity == "error"] == []
    again = shape(load_tree(out, palette=PALETTE, ctx=CTX, allow_unknown=True))
    assert again == first
    assert any(row[3] for row in first)  # the comparison saw ports


def test_the_model_declares_every_registered_node_with_its_ports() -> None:
    text = export_document(ROOT / "trees" / "examples" / "pour_into_bowl.xml", palette=PALETTE)
    model = ET.fromstring(text).find("TreeNodesModel")
    assert model is not None
    declared = {entry.attrib["ID"]: entry for entry in model}
    custom = [t for t in PALETTE if t not in BUILTINS]
    assert custom and set(custom) <= set(declared)
    for tag in custom:
        ports = {p.attrib["name"]: p for p in declared[tag]}
        for spec in port_specs(tag, PALETTE[tag]):
            assert ports[spec.name].tag == f"{spec.direction}_port"
            assert ports[spec.name].attrib["type"] == spec.type_name
            assert (ports[spec.name].text or "") == spec.description
            if spec.default is not None:
                assert "default" in ports[spec.name].attrib
    assert not set(declared) & BUILTINS  # Groot2 knows those


def test_export_root_writes_the_built_tree_and_loads_back(tmp_path: Path) -> None:
    from glance_say_bt.cli.demo import demo_root

    built = demo_root()
    out = tmp_path / "root.xml"
    console = Console(file=io.StringIO(), width=200)
    assert cmd_tree_export(None, lambda: built, out, console, palette=PALETTE) == 0
    text = out.read_text()
    model = {e.attrib["ID"]: e.tag for e in ET.fromstring(text).find("TreeNodesModel")}
    assert model["ExecuteCommand"] == "Control" and model["Listen"] == "Action"
    # its leaves are Python objects XML cannot build: the file's own <TreeNodesModel>
    # declares them, so they load back as declared stand-ins, without --allow-unknown
    diagnostics = validate_tree(out, palette=PALETTE)
    assert [d for d in diagnostics if d.severity == "error"] == []
    (note,) = [d.message for d in diagnostics if "declared in the file's" in d.message]
    unregistered = sorted(set(model) - set(PALETTE))
    assert "Listen" in unregistered and "Approach" not in unregistered
    assert note.startswith(f"{len(unregistered)} node(s)") and unregistered[0] in note
    loaded = load_tree(out, palette=PALETTE)

    def outline(node: py_trees.behaviour.Behaviour) -> Any:
        kind = ("composite" if isinstance(node, py_trees.composites.Composite) else
                "decorator" if isinstance(node, py_trees.decorators.Decorator) else "leaf")
        return (node.name, kind, [outline(c) for c in node.children])

    assert outline(loaded) == outline(built)


def test_export_of_a_tree_with_ports_writes_them() -> None:
    xml = ('<root BTCPP_format="4"><BehaviorTree ID="T"><Sequence>'
           '<Script code="x := 1"/><SetBlackboard output_key="y" value="{x}" _skipIf="x > 2"/>'
           "</Sequence></BehaviorTree></root>")
    root = load_tree(xml, palette=PALETTE)
    text = export_root(root, palette=PALETTE)
    elem = ET.fromstring(text).find(".//SetBlackboard")
    assert elem is not None and elem.attrib["value"] == "{x}"
    assert elem.attrib["output_key"] == "y" and elem.attrib["_skipIf"] == "x > 2"
    assert ET.fromstring(text).find(".//Script").attrib["code"] == "x := 1"
    assert [d for d in validate_tree(text, palette=PALETTE) if d.severity == "error"] == []


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    code = main(argv)
    return code, capsys.readouterr().out


def test_cli_export_then_validate_several_files(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    src = CORPUS / "examples__t06_subtree_port_remapping__00.xml"
    out = tmp_path / "t06.xml"
    code, text = _run(["tree", "export", str(src), "--main-tree", "MainTree",
                       "--allow-unknown", "-o", str(out)], capsys)
    assert code == 0 and f"wrote {out}" in text
    bad = tmp_path / "bad.xml"
    bad.write_text('<root BTCPP_format="4"><BehaviorTree><Nope/></BehaviorTree></root>')
    code, text = _run(["tree", "validate", str(out), str(bad), "--allow-unknown"], capsys)
    assert code == 0 and f"{out}: valid" in text and f"{bad}: valid" in text
    assert text.count("warning: unknown node 'Nope'") == 1
    code, text = _run(["tree", "validate", str(out), str(bad)], capsys)
    assert code == 1 and f"{out}: " in text and f"{bad}: 1 error" in text
    verdicts = [line for line in text.splitlines() if line.endswith(("valid", "error", "errors"))]
    assert len(verdicts) == 2


def test_cli_main_tree_picks_the_tree(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    two = tmp_path / "two.xml"
    two.write_text('<root BTCPP_format="4"><BehaviorTree ID="A"><AlwaysSuccess/></BehaviorTree>'
                   '<BehaviorTree ID="B"><SubTree ID="A"/></BehaviorTree></root>')
    code, text = _run(["tree", "render", str(two), "-o", str(tmp_path / "t.txt")], capsys)
    assert code == 2 and "--main-tree ID" in text
    code, _ = _run(["tree", "render", str(two), "--main-tree", "B", "-o",
                    str(tmp_path / "t.txt")], capsys)
    assert code == 0 and "AlwaysSuccess" in (tmp_path / "t.txt").read_text()
    code, text = _run(["tree", "validate", str(two), "--main-tree", "C"], capsys)
    assert code == 1 and "main tree 'C' is not a BehaviorTree ID" in text


def test_cmd_tree_validate_exit_codes(tmp_path: Path) -> None:
    good = tmp_path / "good.xml"
    good.write_text('<root BTCPP_format="4"><BehaviorTree><AlwaysSuccess/></BehaviorTree></root>')
    console = Console(file=io.StringIO(), width=200)
    assert cmd_tree_validate([good, good], console, palette=PALETTE) == 0
    assert cmd_tree_validate([good, tmp_path / "absent.xml"], console, palette=PALETTE) == 2


def test_cli_export_root_reloads_without_allow_unknown(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    first, second = tmp_path / "root.xml", tmp_path / "again.xml"
    assert _run(["tree", "export", "--root", "-o", str(first)], capsys)[0] == 0
    code, out = _run(["tree", "validate", str(first)], capsys)
    assert code == 0 and f"{first}: valid" in out, out
    # exporting the export writes the same file: the same tree, the same declarations
    assert _run(["tree", "export", str(first), "-o", str(second)], capsys)[0] == 0
    assert second.read_text() == first.read_text()


def test_a_declaration_unlike_the_registered_leaf_is_another_projects_node() -> None:
    xml = """<root BTCPP_format="4">
<TreeNodesModel><Action ID="Wait"><input_port name="wait_duration"/></Action></TreeNodesModel>
<BehaviorTree><Wait wait_duration="5"/></BehaviorTree></root>"""
    strict = validate_tree(xml, palette=PALETTE)
    first_error = next(d for d in strict if d.severity == "error")
    assert first_error.line == 2 and "another project's node" in first_error.message
    lenient = validate_tree(xml, palette=PALETTE, allow_unknown=True)
    assert [d for d in lenient if d.severity == "error"] == []
    loaded = load_tree(xml, palette=PALETTE, allow_unknown=True)
    assert type(loaded).__module__.endswith("xml_forms")  # the declared stand-in
    # a declaration that matches this project's Wait keeps it
    ours = xml.replace("wait_duration", "seconds")
    assert [d for d in validate_tree(ours, palette=PALETTE) if d.severity == "error"] == []
    assert type(load_tree(ours, palette=PALETTE)) is PALETTE["Wait"]
