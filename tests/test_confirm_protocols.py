"""The confirmation protocols of the dialogue (issue 22 part 3), ticked on the kinematic robot
with a mocked scene and a scripted user: ``paper`` reaches the object, pauses and then asks;
``none`` acts on the first inference unasked; ``while-moving`` asks as the arm sets off."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from glance_say_bt.clock import FakeClock
from glance_say_bt.control.shared import pregrasp_pose
from glance_say_bt.dialogue.io import ScriptedDialogue
from glance_say_bt.primitives.context import PrimitiveContext
from glance_say_bt.robot.kinematic import KinematicRobot
from glance_say_bt.testing import EgoView, Look, MockScene, ScriptedUser
from glance_say_bt.trees import keys
from glance_say_bt.trees.confirm import CONFIRM_PROTOCOLS, HOVER_ABOVE_M, resolve_confirm
from glance_say_bt.trees.root import Session

GO_TO = {"continuous": "CommitTo", "discrete": "CommitTo", "off": "HoverAbove"}


@dataclass
class Events:
    """What happened on which tick: the go-to leaf's end, each question, each answer
    heard, and the arm's pose and command count per tick."""

    session: Session
    robot: KinematicRobot
    dialogue: ScriptedDialogue
    go_to: str
    arrived: dict[int, int] = field(default_factory=dict)  # offer -> tick its go-to succeeded
    asked: list[tuple[int, str]] = field(default_factory=list)  # (tick, question)
    answered: list[tuple[int, str]] = field(default_factory=list)  # (tick, answer heard)
    poses: list = field(default_factory=list)
    commands: list[int] = field(default_factory=list)

    def __call__(self, s: Session) -> None:
        for n in s.tree.root.iterate():
            for i in (1, 2):
                if n.name == f"{self.go_to}{i}" and n.status == Status.SUCCESS \
                        and i not in self.arrived:
                    self.arrived[i] = s.ticks
        questions = [t for _, t in self.dialogue.said if t.startswith("Shall I")]
        if len(questions) > len(self.asked):
            self.asked.append((s.ticks, questions[-1]))
        if len(self.dialogue.heard) > len(self.answered) + 1:  # the command is heard first
            self.answered.append((s.ticks, self.dialogue.heard[-1].text))
        self.poses.append(self.robot.ee_pose())
        self.commands.append(len(self.robot.commands))


def _session(confirm: str, replies=(), mode: str = "continuous", reply_delay_s: float = 1.0,
             looks=(("cup", 0.3),), command_s: float = 2.0):
    scene = MockScene.standard()
    clock = FakeClock()
    robot = KinematicRobot(scene)
    user = ScriptedUser([Look(t, obj) for obj, t in looks], rng=np.random.default_rng(0))
    dialogue = ScriptedDialogue(clock, script=[(command_s, "pick it up")], replies=list(replies),
                                reply_delay_s=reply_delay_s)
    session = Session.create(PrimitiveContext(robot, scene, clock), dialogue, EgoView(), user,
                             shared_control=mode, confirm=confirm, matcher="keyword")
    events = Events(session, robot, dialogue, GO_TO[mode])
    session.on_tick.append(events)
    return session, robot, dialogue, scene, events


def _node(session: Session, name: str) -> py_trees.behaviour.Behaviour:
    return next(n for n in session.tree.root.iterate() if n.name == name)


def _offer_pose(scene, mode: str, obj: str):
    if mode == "off":
        o = scene.object(obj)
        return (o.pose.pos_m[0], o.pose.pos_m[1], scene.top_z_m(obj) + HOVER_ABOVE_M)
    return pregrasp_pose(scene.object(obj)).pos_m


@pytest.mark.parametrize("mode", ["continuous", "off"])
def test_paper_reaches_the_object_pauses_there_then_asks(mode: str) -> None:
    session, robot, dialogue, scene, ev = _session("paper", ["yes"], mode=mode)
    assert session.run_until(lambda: bool(ev.asked), 2000), dialogue.said
    ask_tick, question = ev.asked[0]
    assert question == "Shall I pick up the cup?"
    # reach → pause → ask: the offer's motion ended before the question, at the object
    assert 1 in ev.arrived and ev.arrived[1] <= ask_tick, (ev.arrived, ask_tick)
    here = robot.ee_pose().pos_m
    assert np.linalg.norm(np.subtract(here, _offer_pose(scene, mode, "cup"))) < 1e-3
    assert session.blackboard(keys.CANDIDATE) == "cup"
    # it waits there, still, for the answer (1 s later): no command, no motion
    assert session.run_until(lambda: bool(ev.answered), 200)
    i0 = ask_tick - 1
    i1 = ev.answered[0][0] - 1
    assert ev.commands[i1] == ev.commands[i0], robot.commands[ev.commands[i0]:]
    assert all(p.distance_m(ev.poses[i0]) < 1e-9 for p in ev.poses[i0:i1 + 1])
    # yes → execute
    assert session.run_until(session.interaction_over, 3000)
    session.close()
    assert session.outcome == "done", dialogue.said
    assert scene.held() == "cup"


def test_paper_no_goes_to_the_second_best_pauses_asks_and_no_again_goes_home() -> None:
    # the mug, then the cup: both gather confidence, so there is a second best
    session, robot, dialogue, scene, ev = _session("paper", ["no", "no"],
                                                   looks=(("mug", 0.3), ("cup", 1.2)),
                                                   command_s=2.5)
    assert session.run_until(lambda: len(ev.asked) == 2, 3000), dialogue.said
    first, second = session.blackboard(keys.CANDIDATES)[:2]
    assert session.blackboard(keys.CANDIDATE) == second != first
    assert ev.asked[0][1] == f"Shall I pick up the {first}?"
    ask1, ask2 = ev.asked[0][0], ev.asked[1][0]
    no_tick = ev.answered[0][0]
    # the second offer: after the first "no", the arm went to it and stopped, then asked
    assert ask1 < no_tick < ev.arrived[2] <= ask2, (ev.asked, ev.answered, ev.arrived)
    assert robot.ee_pose().distance_m(pregrasp_pose(scene.object(second))) < 1e-3
    assert ev.asked[1][1] == f"Shall I pick up the {second}?"
    assert session.run_until(session.interaction_over, 3000)
    session.close()
    assert session.outcome == "declined"
    assert len(ev.asked) == 2 and scene.held() is None
    assert robot.ee_pose().distance_m(robot.home_pose) < 0.01


def test_none_acts_on_the_first_inference_without_asking() -> None:
    session, _robot, dialogue, scene, ev = _session("none")
    names = {n.name for n in session.tree.root.iterate()}
    assert "OfferCandidate1" in names
    assert not {"Confirm1", "Confirm2", "Confirmed", "CommitTo1", "ShowAndAsk1"} & names
    heard: list[int] = []
    executed: list[int] = []
    execute = _node(session, "ExecuteCommand")

    def watch(s: Session) -> None:
        if s.blackboard(keys.COMMAND) is not None and not heard:
            heard.append(s.ticks)
        if execute.status == Status.RUNNING and not executed:
            executed.append(s.ticks)

    session.on_tick.append(watch)
    assert session.run_until(session.interaction_over, 3000)
    session.close()
    assert session.outcome == "done", dialogue.said
    assert scene.held() == "cup"
    assert ev.asked == [] and not any(t.endswith("?") for _, t in dialogue.said)
    # command heard → plan at once: no offer motion, no question in between
    assert heard and executed and 0 <= executed[0] - heard[0] <= 2, (heard, executed)


def test_while_moving_asks_as_the_arm_sets_off() -> None:
    session, robot, dialogue, scene, ev = _session("while-moving", ["yes"])
    assert session.run_until(lambda: bool(ev.asked), 2000), dialogue.said
    commit = _node(session, "CommitTo1")
    assert commit.status == Status.RUNNING and 1 not in ev.arrived
    assert robot.ee_pose().distance_m(pregrasp_pose(scene.object("cup"))) > 0.01
    # the arm goes on while the question waits for its answer
    assert session.run_until(lambda: bool(ev.answered), 200)
    assert ev.poses[ev.answered[0][0] - 1].distance_m(ev.poses[ev.asked[0][0] - 1]) > 0.01
    assert session.run_until(session.interaction_over, 3000)
    session.close()
    assert session.outcome == "done" and scene.held() == "cup"


def test_the_default_tree_asks_while_moving() -> None:
    scene, clock = MockScene.standard(), FakeClock()
    session = Session.create(PrimitiveContext(KinematicRobot(scene), scene, clock),
                             ScriptedDialogue(clock), EgoView(), ScriptedUser([]),
                             matcher="keyword")
    names = {n.name for n in session.tree.root.iterate()}
    session.close()
    assert {"ShowAndAsk1", "ShowAndAsk2", "Confirm1", "Confirm2"} <= names


@pytest.mark.parametrize("bad", ["Paper", "while_moving", "", None, 3])
def test_an_unknown_protocol_is_refused_naming_it(bad: object) -> None:
    with pytest.raises(ValueError, match="confirm must be one of 'paper', 'none', "
                                         rf"'while-moving', got {bad!r}"):
        resolve_confirm(bad)
    scene, clock = MockScene.standard(), FakeClock()
    with pytest.raises(ValueError, match=rf"got {bad!r}"):
        Session.create(PrimitiveContext(KinematicRobot(scene), scene, clock),
                       ScriptedDialogue(clock), EgoView(), ScriptedUser([]),
                       matcher="keyword", confirm=bad)


def test_run_task_refuses_an_unknown_protocol_before_building_the_world() -> None:
    from glance_say_bt.harness.task_runner import run_task
    from glance_say_bt.harness.tasks import load_tasks

    with pytest.raises(ValueError, match=r"confirm must be one of .* got 'ask-later'"):
        run_task(load_tasks("s3").tasks[0], confirm="ask-later")


def test_every_protocol_resolves_to_itself() -> None:
    assert CONFIRM_PROTOCOLS == ("paper", "none", "while-moving")
    assert [resolve_confirm(p) for p in CONFIRM_PROTOCOLS] == list(CONFIRM_PROTOCOLS)
