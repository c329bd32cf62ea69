"""The pre/postcondition language: parsing, binding, judging against scene graphs."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from glance_say_bt.spatial import Pose
from glance_say_bt.testing import MockScene
from glance_say_bt.topology.relations import (
    PREDICATES,
    AnyOf,
    Atom,
    Literal,
    Var,
    parse_condition,
)


@pytest.mark.parametrize(
    "text",
    ["on(x, y)", "in(x, y)", "holding(x)", "hand_empty()", "clear(y)", "container(y)",
     "graspable(x)", "upright(x)", "not holding(x)", "clear(y) | container(y)",
     "on(x, y) | in(x, y) | not clear(x)", "on(x, 'table')"],
)
def test_parse_then_str_round_trips(text: str) -> None:
    cond = parse_condition(text)
    assert str(cond) == text
    assert parse_condition(str(cond)) == cond


def test_structure_and_variables() -> None:
    cond = parse_condition("on(x, y) | not in(x, z)")
    assert isinstance(cond, AnyOf)
    assert cond.variables == {"x", "y", "z"}
    assert cond.literals()[1] == Literal(Atom("in", (Var("x"), Var("z"))), negated=True)
    assert parse_condition("hand_empty()").variables == frozenset()


def test_bind_replaces_variables_and_keeps_constants() -> None:
    cond = parse_condition("on(x, 'table') | in(x, y)").bind({"x": "cup", "y": "bowl"})
    assert str(cond) == "on(cup, table) | in(cup, bowl)"
    assert cond.variables == frozenset()
    assert cond.ids == {"cup", "table", "bowl"}


def test_bind_unknown_variable_names_it() -> None:
    with pytest.raises(ValueError, match="unknown variable 'y'"):
        parse_condition("on(x, y)").bind({"x": "cup"})


@pytest.mark.parametrize(
    ("text", "column", "what"),
    [
        ("on(x y)", 6, "expected ',' or ')'"),
        ("foo(x)", 1, "unknown predicate 'foo'"),
        ("on(x)", 1, "on takes 2 argument"),
        ("on(x, y) |", 11, "expected a predicate"),
        ("", 1, "expected a predicate"),
        ("on(x, y", 8, "expected ',' or ')'"),
        ("on(x, $)", 7, "unexpected character"),
        ("holding(x) holding(y)", 12, "'|' or end"),
        ("on(x, 'cup)", 7, "unterminated"),
    ],
)
def test_syntax_errors_name_text_and_column(text: str, column: int, what: str) -> None:
    with pytest.raises(ValueError) as info:
        parse_condition(text)
    message = str(info.value)
    assert repr(text) in message
    assert f"column {column}" in message
    assert what in message


def test_holds_in_mock_scenes() -> None:
    stack = MockScene.stack("cup", "box")
    holds = lambda text, **ids: parse_condition(text).bind(ids).holds(stack)  # noqa: E731
    assert holds("on(x, y)", x="box", y="cup")
    assert not holds("on(x, y)", x="cup", y="box")
    assert holds("on(x, 'table')", x="cup")
    assert not holds("clear(x)", x="cup") and holds("clear(x)", x="box")
    assert holds("container(x)", x="cup") and not holds("container(x)", x="box")
    assert holds("graspable(x)", x="box")
    assert not holds("container(x)", x="table") and not holds("graspable(x)", x="table")
    assert holds("hand_empty()") and not holds("holding(x)", x="box")
    assert holds("clear(x) | container(x)", x="cup")  # a container, though not clear
    assert holds("not holding(x)", x="cup")

    bowl = MockScene.cup_in_bowl()
    assert parse_condition("in(x, y)").bind({"x": "cup", "y": "bowl"}).holds(bowl)
    assert parse_condition("clear(y)").bind({"y": "bowl"}).holds(bowl)  # contents don't count


def test_holding_is_read_from_the_scene() -> None:
    scene = MockScene.standard()
    scene.attach("cup")
    assert parse_condition("holding(x)").bind({"x": "cup"}).holds(scene)
    assert not parse_condition("hand_empty()").holds(scene)


def test_upright_follows_the_pose() -> None:
    scene = MockScene.standard()
    upright = parse_condition("upright(x)").bind({"x": "cup"})
    assert upright.holds(scene)
    pose = scene.object("cup").pose
    tilted = Pose(pose.pos_m, (math.sin(1.0), 0.0, 0.0, math.cos(1.0)))  # 2 rad about x
    scene.set_pose("cup", tilted)
    assert not upright.holds(scene)
    assert parse_condition("upright(x)").bind({"x": "table"}).holds(scene)


def test_holds_needs_bound_known_ids() -> None:
    scene = MockScene.standard()
    with pytest.raises(ValueError, match="unbound"):
        parse_condition("clear(x)").holds(scene)
    with pytest.raises(KeyError, match="ghost"):
        parse_condition("clear(x)").bind({"x": "ghost"}).holds(scene)


_names = st.sampled_from(["x", "y", "z", "obj_1"])
_atoms = st.sampled_from(sorted(PREDICATES)).flatmap(
    lambda p: st.tuples(st.just(p), st.lists(_names, min_size=PREDICATES[p],
                                             max_size=PREDICATES[p]))
)


@given(st.lists(st.tuples(st.booleans(), _atoms), min_size=1, max_size=4))
def test_generated_conditions_round_trip(parts: list) -> None:
    text = " | ".join(
        f"{'not ' if neg else ''}{pred}({', '.join(args)})" for neg, (pred, args) in parts
    )
    cond = parse_condition(text)
    assert str(cond) == text
    assert parse_condition(str(cond)) == cond
    assert len(cond.literals()) == len(parts)


def test_room_in_a_container_counts_solid_contents_not_beads() -> None:
    """put's room(x, y): a bowl a cup fills has no room for a block beside the cup (the
    planner takes the cup out first); an empty bowl, a bowl of beads and a non-container
    have room."""
    room = parse_condition("room(x, y)")
    full = MockScene.cup_in_bowl()
    assert not room.bind({"x": "block", "y": "bowl"}).holds(full)
    assert room.bind({"x": "cup", "y": "bowl"}).holds(full)  # itself is no obstacle
    assert room.bind({"x": "block", "y": "table"}).holds(full)  # a support
    full.place("cup", on="table", pose=full.object("cup").pose.with_pos((0.5, 0.2, 0.05)))
    assert room.bind({"x": "block", "y": "bowl"}).holds(full)
    beads = MockScene.cup_under_box()  # three beads in the cup
    assert room.bind({"x": "box", "y": "bowl"}).holds(beads)
    assert str(parse_condition("room(x, 'bowl')")) == "room(x, 'bowl')"
