"""The dialogue tree refuses an impossible command before any motion for it, and takes
"never mind" / "don't …" as calling the request off (issue 23 part 2), ticked on the
kinematic robot with a mocked scene and a scripted user."""

from __future__ import annotations

import numpy as np

from glance_say_bt.clock import FakeClock
from glance_say_bt.dialogue.io import ScriptedDialogue
from glance_say_bt.primitives.context import PrimitiveContext
from glance_say_bt.robot.kinematic import KinematicRobot
from glance_say_bt.testing import EgoView, Look, MockScene, ScriptedUser
from glance_say_bt.trees.root import Session


def _session(command: str, replies=(), confirm: str = "paper", mode: str = "off"):
    scene = MockScene.standard()
    clock = FakeClock()
    robot = KinematicRobot(scene)
    user = ScriptedUser([Look(0.3, "cup")], rng=np.random.default_rng(0))
    dialogue = ScriptedDialogue(clock, script=[(2.0, command)], replies=list(replies),
                                reply_delay_s=1.0)
    session = Session.create(PrimitiveContext(robot, scene, clock), dialogue, EgoView(), user,
                             shared_control=mode, confirm=confirm, matcher="keyword")
    return session, robot, dialogue, scene


def test_pour_onto_the_table_is_refused_with_the_reason_before_the_arm_moves() -> None:
    session, robot, dialogue, _scene = _session("pour the cup onto the table")
    home = robot.ee_pose()
    asked = lambda: any("table" in t and t.rstrip().endswith("?") for _, t in dialogue.said)  # noqa: E731
    assert session.run_until(asked, 600), dialogue.said
    refusal = next(t for _, t in dialogue.said if "table" in t)
    assert "container" in refusal.lower() or "hold" in refusal.lower(), refusal
    assert not any(t.startswith("Shall I") for _, t in dialogue.said), dialogue.said
    assert robot.ee_pose().distance_m(home) < 1e-9, "the arm moved for a refused command"
    session.close()


def test_the_refused_slot_is_asked_for_and_an_answer_fills_it() -> None:
    session, _robot, dialogue, _scene = _session("pour the cup onto the table",
                                                replies=["the bowl", "yes"])
    assert session.run_until(session.interaction_over, 4000), dialogue.said
    session.close()
    questions = [t for _, t in dialogue.said if t.startswith("Shall I")]
    assert questions and "bowl" in questions[0], dialogue.said
    assert session.outcome == "done", dialogue.said


def test_pick_the_table_is_refused() -> None:
    session, robot, dialogue, _scene = _session("pick up the table")
    home = robot.ee_pose()
    assert session.run_until(lambda: len(dialogue.said) >= 1, 600), dialogue.said
    first = dialogue.said[0][1]
    assert "table" in first and not first.startswith("Shall I"), dialogue.said
    assert robot.ee_pose().distance_m(home) < 1e-9
    session.close()


def test_never_mind_to_the_offer_ends_the_request_without_a_second_offer() -> None:
    session, robot, dialogue, scene = _session("pick it up", replies=["never mind"])
    assert session.run_until(session.interaction_over, 4000), dialogue.said
    session.close()
    offers = [t for _, t in dialogue.said if t.startswith("Shall I")]
    assert len(offers) == 1, dialogue.said
    assert session.outcome == "cancelled", (session.outcome, dialogue.said)
    assert scene.held() is None
    assert robot.ee_pose().distance_m(robot.home_pose) < 0.01


def test_a_negated_command_is_not_done_and_never_mind_then_calls_it_off() -> None:
    session, _robot, dialogue, scene = _session("don't pour the cup into the bowl",
                                               replies=["never mind"])
    assert session.run_until(session.interaction_over, 4000), dialogue.said
    session.close()
    assert not any(t.startswith("Shall I") for _, t in dialogue.said), dialogue.said
    assert session.outcome == "cancelled", (session.outcome, dialogue.said)
    assert scene.held() is None


def test_never_mind_as_the_command_asks_nothing() -> None:
    session, _robot, dialogue, _scene = _session("never mind")
    assert session.run_until(session.interaction_over, 2000), dialogue.said
    session.close()
    assert session.outcome == "cancelled", (session.outcome, dialogue.said)
    assert not any(t.rstrip().endswith("?") for _, t in dialogue.said), dialogue.said
