"""``--models FILE``: another project's node declarations from a ``<TreeNodesModel>`` file
(:mod:`glance_say_bt.trees.xml_models`), as registering its nodes in BT.CPP's factory."""

from __future__ import annotations

from pathlib import Path

import pytest

from glance_say_bt.cli.plugins import plugin_palette
from glance_say_bt.trees.xml_loader import BUILTIN_TAGS, default_palette, validate_tree
from glance_say_bt.trees.xml_models import read_model_file

MODELS = """<root BTCPP_format="4"><TreeNodesModel>
  <Action ID="Wait"><input_port name="wait_duration" default="1.0"/></Action>
  <Control ID="PersistentSequence"><bidirectional_port name="current_child_idx"/></Control>
  <Decorator ID="Sleep"><input_port name="msec"/></Decorator>
  <SubTree ID="Sub"/>
</TreeNodesModel></root>"""


def test_a_models_file_declares_stand_ins_and_keeps_the_builtins(tmp_path: Path) -> None:
    path = tmp_path / "models.xml"
    path.write_text(MODELS)
    nodes, notes = read_model_file(path, BUILTIN_TAGS)
    assert sorted(nodes) == ["PersistentSequence", "Wait"]  # not the built-in, no SubTree
    assert notes and "Sleep" in notes[0]
    assert "current_child_idx" in nodes["PersistentSequence"].INPUT_PORTS  # an inout port
    palette = plugin_palette(models=[path])
    assert palette["Wait"] is not default_palette()["Wait"]  # Nav2's Wait, not this project's
    assert "wait_duration" in palette.attributes("Wait")
    assert palette["Sleep"] is default_palette()["Sleep"]
    tree = ('<root BTCPP_format="4"><BehaviorTree><PersistentSequence current_child_idx="{i}">'
            '<Wait wait_duration="2"/><Wait waitduration="2"/></PersistentSequence>'
            "</BehaviorTree></root>")
    errors = [d.message for d in validate_tree(tree, palette=palette) if d.severity == "error"]
    assert len(errors) == 1 and "unknown attribute 'waitduration' on Wait" in errors[0]


@pytest.mark.parametrize(("text", "why"), [
    ("<root><BehaviorTree/></root>", "not a models file"),
    ("<root><TreeNodesModel><Action/></TreeNodesModel></root>", "has no ID"),
    ("<root><TreeNodesModel>", "malformed XML"),
    ('<!DOCTYPE r [<!ENTITY x "y">]><root/>', "DTDs"),
])
def test_a_bad_models_file_is_named(tmp_path: Path, text: str, why: str) -> None:
    path = tmp_path / "bad.xml"
    path.write_text(text)
    with pytest.raises(ValueError, match=why) as caught:
        plugin_palette(models=[path])
    assert "--models" in str(caught.value) and "bad.xml" in str(caught.value)
