"""Impossible targets (issue 23, part 2): a command whose named object cannot take its part
(pour onto a table, put into a plate, pick up the table) is refused with the reason before
any motion, and the refusal asks for what would do."""

from __future__ import annotations

import json

import pytest

import glance_say_bt.primitives  # noqa: F401  (registers the built-ins)
from glance_say_bt.cli import main
from glance_say_bt.dialogue.embedding import EmbeddingCommandMatcher
from glance_say_bt.dialogue.feasibility import infeasibility
from glance_say_bt.dialogue.history import IntentSnapshot
from glance_say_bt.dialogue.refusal import refuse_infeasible
from glance_say_bt.primitives import builtin_registry
from glance_say_bt.registry import Param, PrimitiveRegistry, register_primitive
from glance_say_bt.testing import MockScene


@pytest.fixture(scope="module")
def registry() -> PrimitiveRegistry:
    return builtin_registry()


@pytest.fixture(scope="module")
def matcher(registry) -> EmbeddingCommandMatcher:
    return EmbeddingCommandMatcher(registry)


@pytest.fixture
def scene():
    return MockScene.standard()


def test_infeasibility_reads_the_static_preconditions(registry, scene) -> None:
    pour, pick, put = (registry.get(n) for n in ("pour", "pick", "put"))
    onto_table = infeasibility(pour, {"x": "cup", "y": "table"}, scene)
    assert onto_table is not None and (onto_table.slot, onto_table.predicate) == ("y", "container")
    assert "table" in onto_table.reason and "pour" in onto_table.reason
    table = infeasibility(pick, {"x": "table"}, scene)
    assert table is not None and (table.slot, table.predicate) == ("x", "graspable")
    bowl = infeasibility(pick, {"x": "bowl"}, scene)  # fixed to the table in this scene
    assert bowl is not None and bowl.slot == "x"
    assert infeasibility(pour, {"x": "cup", "y": "bowl"}, scene) is None
    assert infeasibility(put, {"x": "cup", "y": "plate"}, scene, {"y": "on"}) is None
    into_plate = infeasibility(put, {"x": "cup", "y": "plate"}, scene, {"y": "in"})
    assert into_plate is not None and into_plate.slot == "y" and "plate" in into_plate.reason
    # only the slots the user named are checked (a glance brings in what the offer skips)
    assert infeasibility(pick, {"x": "table"}, scene, slots=()) is None
    assert infeasibility(pour, {"x": "cup", "y": "nothing_here"}, scene) is None


def test_a_plugin_primitive_is_checked_by_what_it_declares(scene) -> None:
    reg = PrimitiveRegistry()
    register_primitive("stir", lambda ctx, **kw: None, [Param("x", str, "what to stir")],
                       pre=["container(x)"], phrases=["stir the {x}"], registry=reg)
    refusal = infeasibility(reg.get("stir"), {"x": "plate"}, scene)
    assert refusal is not None and refusal.reason.startswith("I can't stir the plate")


@pytest.mark.parametrize(
    ("text", "primitive", "missing", "asked"),
    [
        ("pour the cup onto the table", "pour", ("y",), "Pour the cup into which container?"),
        ("pour the cup into the plate", "pour", ("y",), "Pour the cup into which container?"),
        ("put the cup into the plate", "put", ("y",), "Where should I put the cup?"),
        ("pick up the table", "pick", ("x",), "Which object do you mean?"),
        ("move the table next to the plate", "move", ("x",), "Which object do you mean?"),
    ],
)
def test_an_impossible_target_is_refused_with_the_reason(matcher, registry, scene, text,
                                                         primitive, missing, asked) -> None:
    understood = matcher.match(text, scene, IntentSnapshot())
    assert understood.primitive == primitive and understood.refused is None
    m = refuse_infeasible(understood, scene, registry)
    assert (m.kind, m.primitive, m.missing) == ("incomplete", primitive, missing)
    assert m.refused is not None and m.refused.startswith("I can't")
    assert m.question.startswith(m.refused) and asked in m.question


def test_possible_targets_are_not_refused(matcher, registry, scene) -> None:
    for text in ("put the cup on the plate", "pour the cup into the bowl",
                 "move the cup to the table", "put the box on the table"):
        m = refuse_infeasible(matcher.match(text, scene, IntentSnapshot()), scene, registry)
        assert m.kind == "command" and m.refused is None, (text, m.question)
    # a glanced object is not refused here: the candidate offer skips what cannot be picked
    m = matcher.match("pick it up", scene, IntentSnapshot(("plate",), {"plate": 0.9}))
    assert refuse_infeasible(m, scene, registry) == m


def test_the_refusal_is_answered_like_any_question(matcher, registry, scene) -> None:
    refused = refuse_infeasible(matcher.match("pour the cup onto the table", scene,
                                              IntentSnapshot()), scene, registry)
    answer = matcher.clarify(refused, "into the bowl", scene, IntentSnapshot())
    answer = refuse_infeasible(answer, scene, registry)
    assert (answer.kind, dict(answer.params)) == ("command", {"x": "cup", "y": "bowl"})
    again = refuse_infeasible(matcher.clarify(refused, "the plate", scene, IntentSnapshot()),
                              scene, registry)
    assert again.kind == "incomplete" and again.refused is not None


def test_parse_prints_the_refusal(capsys) -> None:
    assert main(["parse", "pour the cup onto the table", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["kind"] == "command" and record["primitive"] == "pour"
    assert record["missing"] == ["y"] and record["refused"].startswith("I can't pour into")
    assert main(["parse", "pick up the table"]) == 0
    assert '"refused"' in capsys.readouterr().out
