"""A designer's own primitives and leaves in the CLI (issue 20 part 5): a separate package,
really installed (``pip install --target``, its ``glance_say_bt.plugins`` entry point in its
dist-info), seen by ``primitives``, ``parse`` and ``tree validate`` in a fresh process; and
``--plugin MODULE`` for a module that is not installed."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import py_trees
import pytest

from glance_say_bt.cli import main, plugins

PLUGIN = '''
"""A designer's package: one primitive and one leaf."""
from typing import ClassVar

import py_trees
from py_trees.ports import PortInformation, PortsMixin

from glance_say_bt.registry import Param, register_primitive


class StirLeaf(PortsMixin, py_trees.behaviour.Behaviour, tag="{tag}"):
    """Stirs a container."""

    INPUT_PORTS: ClassVar[dict] = {{"x": PortInformation(str, description="what to stir"),
                                   "turns": PortInformation(int, default_value=3)}}
    OUTPUT_PORTS: ClassVar[dict] = {{}}

    def update(self):
        return py_trees.common.Status.SUCCESS


def stir(ctx, x):
    """Stir the container x with the held spoon."""
    return py_trees.behaviours.Success(f"stir {{x}}")


def register(registry):
    register_primitive("{name}", stir, params=[Param("x", str, "the container to stir")],
                       pre=["container(x)"], phrases=["{name} the {{x}}"], registry=registry)
'''

TREE = '<root BTCPP_format="4"><BehaviorTree><{tag} x="bowl" turns="2"/></BehaviorTree></root>'


def _cli(args: list[str], cwd: Path, pythonpath: Path | None) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    if pythonpath is not None:
        env["PYTHONPATH"] = str(pythonpath)
    else:
        env.pop("PYTHONPATH", None)
    code = "import sys; from glance_say_bt.cli import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.run([sys.executable, "-c", code, *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)


def test_an_installed_plugin_reaches_primitives_parse_and_tree_validate(tmp_path: Path) -> None:
    package = tmp_path / "pkg"
    (package / "stir_tasks").mkdir(parents=True)
    (package / "pyproject.toml").write_text(textwrap.dedent("""
        [build-system]
        requires = ["setuptools>=61"]
        build-backend = "setuptools.build_meta"

        [project]
        name = "stir-tasks"
        version = "0.1"

        [project.entry-points."glance_say_bt.plugins"]
        stir = "stir_tasks"
        """))
    (package / "stir_tasks" / "__init__.py").write_text(PLUGIN.format(tag="Stir", name="stir"))
    site = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps",
                    "--no-build-isolation", "--no-index", "--target", str(site), str(package)],
                   check=True, capture_output=True, timeout=300)
    tree = tmp_path / "stir.xml"
    tree.write_text(TREE.format(tag="Stir"))
    listed = _cli(["primitives"], tmp_path, site)
    assert listed.returncode == 0 and "stir the {x}" in listed.stdout, listed.stderr
    parsed = _cli(["parse", "stir the bowl", "--matcher", "keyword", "--json"], tmp_path, site)
    assert parsed.returncode == 0, parsed.stderr
    assert '"primitive": "stir"' in parsed.stdout and '"x": "bowl"' in parsed.stdout
    valid = _cli(["tree", "validate", str(tree)], tmp_path, site)
    assert valid.returncode == 0 and f"{tree}: valid" in valid.stdout
    without = _cli(["tree", "validate", str(tree)], tmp_path, None)
    assert without.returncode == 1 and "unknown node 'Stir'" in without.stdout


@pytest.fixture
def _forget_the_plugin() -> Iterator[None]:
    """The plugin's leaf joins py_trees' process-wide ports registry: take it out after, so
    later tests see the package's own palette."""
    yield
    py_trees.ports._REGISTRY.pop("WhiskTest", None)
    sys.modules.pop("whisk_plugin", None)
    plugins._LOADED.pop("whisk_plugin", None)


@pytest.mark.usefixtures("_forget_the_plugin")
def test_plugin_option_imports_a_module_for_every_registry_command(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "whisk_plugin.py").write_text(PLUGIN.format(tag="WhiskTest", name="whisk"))
    monkeypatch.syspath_prepend(str(tmp_path))
    tree = tmp_path / "whisk.xml"
    tree.write_text(TREE.format(tag="WhiskTest"))
    assert main(["primitives", "--plugin", "whisk_plugin"]) == 0
    assert "whisk the {x}" in capsys.readouterr().out
    assert main(["parse", "whisk the bowl", "--matcher", "keyword", "--json",
                 "--plugin", "whisk_plugin"]) == 0
    assert '"primitive": "whisk"' in capsys.readouterr().out
    assert main(["tree", "validate", str(tree), "--plugin", "whisk_plugin"]) == 0
    assert main(["tree", "validate", str(tree), "--builtins-only"]) == 1
    capsys.readouterr()
    assert main(["primitives", "--plugin", "no_such_plugin_module"]) == 2
    assert "plugin 'no_such_plugin_module' (--plugin): cannot import it" in \
        capsys.readouterr().out


NAV2_WAIT = '''
"""A stand-in for Nav2's Wait, whose ports are not this project's Wait's."""
from typing import ClassVar

import py_trees
from py_trees.ports import PortInformation, PortsMixin


class Wait(PortsMixin, py_trees.behaviour.Behaviour):
    INPUT_PORTS: ClassVar[dict] = {"wait_duration": PortInformation(float, default_value=1.0)}
    OUTPUT_PORTS: ClassVar[dict] = {}

    def update(self):
        return py_trees.common.Status.SUCCESS
'''


@pytest.fixture
def _forget_nav2_wait() -> Iterator[None]:
    from glance_say_bt.trees.xml_loader import default_palette

    ours = default_palette()["Wait"]
    yield
    py_trees.ports._REGISTRY["Wait"] = ours
    sys.modules.pop("nav2_wait_plugin", None)
    plugins._LOADED.pop("nav2_wait_plugin", None)


@pytest.mark.usefixtures("_forget_nav2_wait")
def test_a_plugins_leaf_wins_over_this_projects_leaf_of_the_same_id(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from glance_say_bt.trees.xml_loader import default_palette

    ours = default_palette()["Wait"]
    (tmp_path / "nav2_wait_plugin.py").write_text(NAV2_WAIT)
    monkeypatch.syspath_prepend(str(tmp_path))
    tree = tmp_path / "nav2.xml"
    tree.write_text('<root BTCPP_format="4"><BehaviorTree><Wait wait_duration="5"/>'
                    "</BehaviorTree></root>")
    assert main(["tree", "validate", str(tree)]) == 1
    assert "unknown attribute 'wait_duration' on Wait" in capsys.readouterr().out
    with pytest.warns(UserWarning, match="'Wait' is already registered"):
        assert main(["tree", "validate", str(tree), "--plugin", "nav2_wait_plugin"]) == 0
    # the plugin's leaf wins even when this project's leaf registers again after it
    py_trees.ports._REGISTRY["Wait"] = ours
    palette = plugins.plugin_palette(["nav2_wait_plugin"])
    assert palette["Wait"] is not ours and "wait_duration" in palette.attributes("Wait")
    assert plugins.plugin_palette(["nav2_wait_plugin"], builtins_only=True)["Wait"] \
        is palette["Wait"]


# --------------------------------------------------------------------------------------------
# --plugin on demo, live and bench language: the designer's primitive is understood
# --------------------------------------------------------------------------------------------


@pytest.mark.usefixtures("_forget_the_plugin")
def test_demo_plugin_primitive_is_understood(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import io

    (tmp_path / "whisk_plugin.py").write_text(PLUGIN.format(tag="WhiskTest", name="whisk"))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr("sys.stdin", io.StringIO("whisk the bowl\nyes\n"))
    args = ["demo", "--interactive", "--world", "kinematic", "--log", str(tmp_path / "d.jsonl"),
            "--out", str(tmp_path / "demo")]
    assert main([*args, "--plugin", "whisk_plugin"]) == 0
    # the robot offers the designer's primitive by its name: its registry knows "whisk"
    assert "Shall I whisk the bowl?" in capsys.readouterr().out


@pytest.mark.usefixtures("_forget_the_plugin")
def test_live_plugin_primitive_reaches_the_sessions_tree(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from glance_say_bt.live import run as live_run
    from glance_say_bt.live.session import LiveSession
    from glance_say_bt.testing.speech import CountingRecognizer

    (tmp_path / "whisk_plugin.py").write_text(PLUGIN.format(tag="WhiskTest", name="whisk"))
    monkeypatch.syspath_prepend(str(tmp_path))
    seen: list[Any] = []
    monkeypatch.setattr(live_run, "run_live", lambda config, **_: seen.append(config) or 0)
    assert main(["live", "--world", "kinematic", "--matcher", "keyword", "--log",
                 str(tmp_path / "live.jsonl"), "--plugin", "whisk_plugin"]) == 0
    (config,) = seen
    assert "whisk" in config.registry
    session = LiveSession(config, recognizer=CountingRecognizer()).setup()
    try:
        registries = [getattr(n, "registry", None) for n in session.session.tree.root.iterate()]
        assert any(r is config.registry for r in registries)
    finally:
        session.close()


@pytest.mark.usefixtures("_forget_the_plugin")
def test_bench_language_plugin_primitive_is_scored(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import json
    import shutil

    (tmp_path / "whisk_plugin.py").write_text(PLUGIN.format(tag="WhiskTest", name="whisk"))
    monkeypatch.syspath_prepend(str(tmp_path))
    data_dir = Path(__file__).resolve().parent / "data"
    shutil.copy(data_dir / "language_scene.json", tmp_path / "language_scene.json")
    lines = (data_dir / "language_commands.jsonl").read_text().splitlines()[:3]
    lines.append(json.dumps({"id": "whisk-001", "text": "whisk the bowl", "category": "plain",
                             "kind": "command", "primitive": "whisk", "ambiguous": False,
                             "args": {"x": "bowl"}, "asks": False}))
    data = tmp_path / "language_commands.jsonl"
    data.write_text("\n".join(lines) + "\n")
    args = ["bench", "language", "--data", str(data), "--no-speech", "--no-heldout",
            "--out", str(tmp_path / "out")]
    assert main(args) == 2  # without the plugin, 'whisk' is no primitive
    assert "whisk" in capsys.readouterr().out
    assert main([*args, "--plugin", "whisk_plugin"]) == 0
    result = json.loads((tmp_path / "out" / "language.json").read_text())
    assert "whisk" in json.dumps(result)
