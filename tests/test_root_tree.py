"""The whole root tree in the kinematic world: every dialogue path, every primitive, and a
"stop" during each primitive. Success is judged from the scene graph and the robot."""

from __future__ import annotations

import numpy as np
import pytest

from glance_say_bt.clock import FakeClock
from glance_say_bt.dialogue.io import ScriptedDialogue
from glance_say_bt.harness import scenarios
from glance_say_bt.primitives.context import PrimitiveContext
from glance_say_bt.robot.backend import GoalStatus
from glance_say_bt.robot.kinematic import KinematicRobot
from glance_say_bt.testing import EgoView, Look, MockScene, ScriptedUser
from glance_say_bt.trees import keys
from glance_say_bt.trees.dialogue import ExecuteCommand
from glance_say_bt.trees.root import Session

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("name", sorted(scenarios.SCENARIOS))
def test_built_in_scenario_succeeds(name: str) -> None:
    run, ok, why = scenarios.run(name)
    assert ok, why
    assert run.session.outcome == run.scenario.expected_outcome


def _session(scene, look: str, command: str, replies=("yes",), seed: int = 0):
    clock = FakeClock()
    robot = KinematicRobot(scene)
    user = ScriptedUser([Look(0.3, look)], rng=np.random.default_rng(seed))
    dialogue = ScriptedDialogue(clock, script=[(1.5, command)], replies=list(replies))
    session = Session.create(PrimitiveContext(robot, scene, clock), dialogue, EgoView(), user)
    return session, robot, dialogue


def _execute_node(session) -> ExecuteCommand:
    return next(n for n in session.tree.root.iterate() if isinstance(n, ExecuteCommand))


COMMANDS = {
    # primitive: (what the user looks at, what they say, a check on the final scene)
    "pick": ("cup", "pick up the cup", lambda s: s.held() == "cup"),
    "grasp": ("can", "grasp the can", lambda s: s.held() == "can"),
    "put": ("cup", "put the cup on the plate", lambda s: s.relation_of("cup") == ("on", "plate")),
    "pour": ("cup", "pour the cup into the bowl",
             lambda s: s.relation_of("cup") == ("on", "table") and s.held() is None),
    "swap": ("cup", "swap the cup and the mug", None),
    "push": ("box", "push the box 10 cm left", None),
    "move": ("block", "move the block next to the plate",
             lambda s: s.relation_of("block") == ("on", "table") and s.held() is None),
    "rotate": ("bottle", "rotate the bottle 90 degrees", None),
}


@pytest.mark.parametrize("primitive", sorted(COMMANDS))
def test_every_primitive_through_the_root_tree(primitive: str) -> None:
    scene = MockScene.standard()
    before = scene.copy()
    look, command, check = COMMANDS[primitive]
    session, _robot, dialogue = _session(scene, look, command)
    done = session.run_until(session.interaction_over, 2000)
    session.close()
    assert done and session.outcome == "done", (session.outcome, dialogue.said)
    said = [t for _, t in dialogue.said]
    assert said[0].startswith("Shall I ") and primitive.split("_")[0] in said[0], said
    if primitive == "swap":
        cup, mug = before.object("cup").pose.pos_m, before.object("mug").pose.pos_m
        assert np.allclose(scene.object("cup").pose.pos_m[:2], mug[:2], atol=0.02)
        assert np.allclose(scene.object("mug").pose.pos_m[:2], cup[:2], atol=0.02)
    elif primitive == "push":
        moved = np.subtract(scene.object("box").pose.pos_m, before.object("box").pose.pos_m)
        assert moved[1] == pytest.approx(0.10, abs=0.02) and abs(moved[0]) < 0.02
    elif primitive == "rotate":
        turn = scene.object("bottle").pose.yaw_rad - before.object("bottle").pose.yaw_rad
        assert abs(np.angle(np.exp(1j * (turn - np.pi / 2)))) < 0.05
    else:
        assert check(scene), scene.relation_of(look)


@pytest.mark.parametrize("primitive", sorted(COMMANDS))
def test_stop_during_each_primitive_brakes_sets_down_and_goes_home(primitive: str) -> None:
    scene = MockScene.standard()
    look, command, _ = COMMANDS[primitive]
    session, robot, dialogue = _session(scene, look, command)
    execute = _execute_node(session)
    running = {"ticks": 0, "stopped_at": None}

    def stop_mid_primitive(s: Session) -> None:
        if execute.status == execute.status.RUNNING:
            running["ticks"] += 1
            if running["ticks"] == 25 and running["stopped_at"] is None:
                running["stopped_at"] = s.ticks
                dialogue.user_says("stop")

    session.on_tick.append(stop_mid_primitive)
    done = session.run_until(session.interaction_over, 2000)
    session.close()
    assert running["stopped_at"] is not None, "the primitive never ran for 25 ticks"
    assert done and session.outcome == "stopped", (session.outcome, [t for _, t in dialogue.said])
    assert scene.held() is None, "still holding after the stop"
    assert all(scene.relation_of(o.id) is not None for o in scene.objects()), "object in the air"
    assert robot.ee_pose().distance_m(robot.home_pose) < 0.01
    assert robot.goal_status() == GoalStatus.SUCCEEDED  # the last goal was the way home
    assert session.blackboard(keys.STOP) is False
    assert "stop()" in str(robot.commands) or any(c[1] == "stop" for c in robot.commands)


def test_unclear_twice_gives_up_and_goes_home() -> None:
    scene = MockScene.standard()
    session, _robot, dialogue = _session(scene, "cup", "do something", replies=("hmm", "what"))
    done = session.run_until(session.interaction_over, 1000)
    session.close()
    assert done and session.outcome == "not understood"
    said = [t for _, t in dialogue.said]
    assert said[-1].startswith("OK. Going home")
    assert "Sorry, I did not understand. Please tell me again." in said


def test_an_impossible_command_is_refused_with_the_reason_before_any_motion() -> None:
    """"pick up the bowl" (a bowl is not graspable) is refused as soon as it is understood,
    saying why, and the arm never leaves home (it used to go, offer, plan, and then say
    "Sorry, I could not do that"; plan failures are explained in test_recovery)."""
    scene = MockScene.standard()
    session, robot, dialogue = _session(scene, "bowl", "pick up the bowl")  # bowl: not graspable
    poses: list[tuple[int, object]] = []  # (lines said, arm pose) per tick
    session.on_tick.append(lambda s: poses.append((len(dialogue.said), robot.ee_pose())))
    done = session.run_until(session.interaction_over, 1000)
    session.close()
    assert done and session.outcome == "not understood: no answer", session.outcome
    first = dialogue.said[0][1]
    assert "bowl" in first and not first.startswith("Shall I"), dialogue.said
    # from the refusal until the give-up line the arm stays where the glance-drift left it
    # (shared control's pre-command assistance is not motion for the command)
    held = [pose for n, pose in poses if n == 1]
    assert held and all(p.distance_m(held[0]) < 1e-9 for p in held), \
        "the arm moved for a refused command"


def test_broken_gaze_and_perception_do_not_crash_the_tick_loop() -> None:
    class BadGaze:
        def gaze(self, t_s, ellipses):
            return "up and to the left" if int(t_s * 20) % 2 else (float("nan"), 1.0)

    class FlakyEgo:
        def __init__(self):
            self.inner, self.calls = EgoView(), 0

        def project(self, scene):
            self.calls += 1
            if self.calls % 3 == 0:
                raise RuntimeError("camera frame dropped")
            return self.inner.project(scene)

    clock = FakeClock()
    scene = MockScene.standard()
    robot = KinematicRobot(scene)
    dialogue = ScriptedDialogue(clock, script=[(0.5, "pick it up")], replies=["yes"])
    session = Session.create(PrimitiveContext(robot, scene, clock), dialogue, FlakyEgo(), BadGaze())
    for _ in range(60):
        session.tick()
    session.close()
    sense = {n.name: n for n in session.tree.root.iterate()}
    assert sense["SampleGaze"].malformed > 0
    assert sense["PerceiveEgoView"].failures > 0
    # No gaze, no named object: the robot asks instead of guessing.
    assert any("Please look at it" in t for _, t in dialogue.said), dialogue.said
    assert scene.held() is None


def test_an_exception_inside_the_tree_brakes_and_the_loop_goes_on() -> None:
    class BrokenMatcher:
        def match(self, text, scene, intent):
            raise RuntimeError("matcher crashed")

    clock = FakeClock()
    scene = MockScene.standard()
    robot = KinematicRobot(scene)
    user = ScriptedUser([Look(0.3, "cup")], rng=np.random.default_rng(0))
    dialogue = ScriptedDialogue(clock, script=[(1.0, "pick it up")])
    session = Session.create(PrimitiveContext(robot, scene, clock), dialogue, EgoView(), user,
                             matcher=BrokenMatcher())
    for _ in range(60):
        session.tick()
    session.close()
    assert [m for _, m in session.errors] == ["RuntimeError: matcher crashed"]
    assert session.outcome == "error: RuntimeError: matcher crashed"
    assert any("Something went wrong" in t for _, t in dialogue.said)
    t_error = session.errors[0][0]
    at_error = [name for t, name, _ in robot.commands if abs(t - t_error) < 1e-9]
    assert at_error[-1] == "stop"  # it braked (with shared control it may drift again later)
    assert session.waiting_for_command  # the tree started afresh


def test_a_failed_plan_while_holding_sets_the_object_down_before_going_home() -> None:
    scene = MockScene.table(("cup", "cup", 0.40, -0.20), ("plate", "plate", 0.78, 0.55))
    session, robot, dialogue = _session(scene, "cup", "pick up the cup")
    assert session.run_until(session.interaction_over, 2000) and scene.held() == "cup"
    dialogue.user_says("put it on the plate")  # the plate lies beyond the arm's reach
    dialogue.add_replies("yes")
    session.run_until(lambda: not session.waiting_for_command, 100)
    assert session.run_until(session.interaction_over, 2000)
    session.close()
    assert session.outcome.startswith("failed: "), session.outcome
    assert scene.held() is None and scene.relation_of("cup") is not None
    assert robot.ee_pose().distance_m(robot.home_pose) < 0.01
