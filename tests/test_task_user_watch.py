"""The task benchmark's user judges "Shall I …?" by watching the arm among look-alikes, with
a stated perception error, and misspeaks at a stated rate (fake clock, no simulator)."""

from __future__ import annotations

import numpy as np
import pytest

from glance_say_bt.clock import FakeClock
from glance_say_bt.harness.arm_watch import (
    ArmTrack,
    Scene,
    WatchParams,
    distances,
    judge_offer,
    mentioned_labels,
    plausible,
)
from glance_say_bt.harness.task_user import LogNormal, SimulatedUser, UserParams, WorldView
from glance_say_bt.trees.frontends import OursFrontEnd, StepGoal

EXACT = UserParams(look_s=LogNormal(0.4), speech_onset_s=LogNormal(0.5),
                   reply_s=LogNormal(0.7), words_per_s=2.0, gaze_noise_px=0.0,
                   judge_noise_m=0.0, heading_noise_deg=0.0)
TWO_CUPS = {"cup_a": ("cup", "red", 0.5, -0.1), "cup_b": ("cup", "white", 0.5, 0.1),
            "bowl": ("bowl", "blue", 0.65, 0.25)}


class Table:
    def __init__(self, objects: dict[str, tuple[str, str, float, float]]) -> None:
        self.objects, self.tcp, self.held = objects, np.array([0.3, 0.0, 0.5]), None

    def view(self) -> WorldView:
        return WorldView(lambda o: (*self.objects[o][2:], 0.02) if o in self.objects else None,
                         lambda: tuple(self.tcp), lambda: self.held, lambda: None,
                         lambda o: self.objects[o][0] if o in self.objects else o,
                         objects=lambda: tuple(self.objects), radius_m=lambda o: 0.03,
                         colour=lambda o: self.objects[o][1] if o in self.objects else None)


def _play(goal: StepGoal, question: str, arm: object, params: UserParams = EXACT,
          objects: dict | None = None, seconds: float = 6.0, seed: int = 0,
          held: str | None = None) -> list[tuple[float, str]]:
    """Ask ``question`` at t = 0 while ``arm(t, table)`` moves the gripper; the answers with
    the times they are heard."""
    table = Table(dict(objects or TWO_CUPS))
    table.held = held
    clock = FakeClock()
    user = SimulatedUser(clock, OursFrontEnd(), table.view(), np.random.default_rng(seed),
                         params)
    user.begin_step(goal)
    user._spoken = True  # the command was said before: only the answer is watched here
    user.say(question)
    out = []
    for _ in range(round(seconds / 0.05)):
        clock.advance(0.05)
        arm(clock.now_s(), table)  # type: ignore[operator]
        user.observe()
        heard = user.poll()
        if heard is not None:
            out.append((round(clock.now_s(), 2), heard.text))
    return out


def _pause_over(obj: str):  # type: ignore[no-untyped-def]
    def arm(t: float, table: Table) -> None:
        table.tcp = np.array([*table.objects[obj][2:], 0.15])
    return arm


def _head_for(obj: str, speed_mps: float = 0.25):  # type: ignore[no-untyped-def]
    def arm(t: float, table: Table) -> None:
        start = np.array([0.3, 0.0, 0.4])
        goal = np.array([*table.objects[obj][2:], 0.15])
        step = goal - start
        table.tcp = start + step * min(1.0, speed_mps * t / float(np.linalg.norm(step)))
    return arm


PICK_B = StepGoal("pick", ("cup_b",), "pick that cup up", ("cup_b",))


def test_a_paused_arm_is_judged_by_what_it_is_above_not_by_the_words() -> None:
    # the question names only the class: both cups fit it; the arm says which
    assert [a for _, a in _play(PICK_B, "Shall I pick up the cup?", _pause_over("cup_b"))] \
        == ["yes"]
    assert [a for _, a in _play(PICK_B, "Shall I pick up the cup?", _pause_over("cup_a"))] \
        == ["no"]


def test_an_answer_clear_at_once_comes_on_time() -> None:
    heard = _play(PICK_B, "Shall I pick up the cup?", _pause_over("cup_b"))
    # asked at 0, reply 0.7 s, one word at 2 words/s: heard at 1.2 s (a tick's rounding)
    assert heard[0][1] == "yes" and 1.2 <= heard[0][0] <= 1.26


def test_a_moving_arm_is_judged_by_where_it_is_heading() -> None:
    assert [a for _, a in _play(PICK_B, "Shall I pick up the cup?", _head_for("cup_b"))] \
        == ["yes"]
    assert [a for _, a in _play(PICK_B, "Shall I pick up the cup?", _head_for("cup_a"))] \
        == ["no"]


def test_look_alikes_on_the_arms_line_make_the_user_watch_longer() -> None:
    in_line = {"cup_a": ("cup", "red", 0.45, 0.0), "cup_b": ("cup", "white", 0.6, 0.0)}
    heard = _play(PICK_B, "Shall I pick up the cup?", _head_for("cup_b", 0.1), objects=in_line)
    # heading along both: no answer at 1.2 s; once the arm is near cup_b or stops there
    assert [a for _, a in heard] == ["yes"] and heard[0][0] > 1.5


def test_what_the_hand_holds_is_seen_in_the_hand() -> None:
    put = StepGoal("put", ("cup_b", "bowl"), "put it in that bowl", ("cup_b", "bowl"))
    arm = _pause_over("cup_a")  # wherever the arm is, the cup in the hand is cup_b
    assert [a for _, a in _play(put, "Shall I put the cup in the bowl?", arm,
                                held="cup_b")] == ["yes"]
    assert [a for _, a in _play(put, "Shall I put the cup in the bowl?", arm,
                                held="cup_a")] == ["no"]


def test_the_perception_error_makes_close_look_alikes_a_guess() -> None:
    close = {"cup_a": ("cup", "red", 0.5, 0.0), "cup_b": ("cup", "white", 0.5, 0.07)}
    noisy = UserParams(reply_s=LogNormal(0.7), judge_noise_m=0.05, confusion_radius_m=0.0,
                       max_watch_s=0.0)
    answers = [a for seed in range(40) for _, a in
               _play(PICK_B, "Shall I pick up the cup?", _pause_over("cup_b"), noisy,
                     objects=close, seconds=2.0, seed=seed)]
    assert len(answers) == 40
    wrong = answers.count("no") / 40
    assert 0.05 < wrong < 0.6  # 5 cm of error on 7 cm of spacing: often, not always, wrong
    exact = [a for seed in range(10) for _, a in
             _play(PICK_B, "Shall I pick up the cup?", _pause_over("cup_b"), EXACT,
                   objects=close, seconds=2.0, seed=seed)]
    assert exact == ["yes"] * 10


def test_misspeaking_names_another_class_on_the_table() -> None:
    table = Table(dict(TWO_CUPS))
    clock = FakeClock()
    params = UserParams(look_s=LogNormal(0.1), speech_onset_s=LogNormal(0.1), misspeak_rate=1.0)
    user = SimulatedUser(clock, OursFrontEnd(), table.view(), np.random.default_rng(1), params)
    user.begin_step(StepGoal("pour", ("cup_a", "bowl"), "pour this cup into that bowl",
                             ("cup_a", "bowl")))
    heard = None
    for _ in range(100):
        clock.advance(0.05)
        user.observe()
        heard = heard or user.poll()
    assert heard is not None and heard.text == "pour this bowl into that bowl"
    with pytest.raises(ValueError, match="misspeak_rate"):
        UserParams(misspeak_rate=-0.1)
    with pytest.raises(ValueError, match="judge_noise_m"):
        UserParams(judge_noise_m=float("nan"))


def test_which_one_is_answered_with_the_colour_among_look_alikes() -> None:
    table = Table(dict(TWO_CUPS))
    clock = FakeClock()
    user = SimulatedUser(clock, OursFrontEnd(), table.view(), np.random.default_rng(0), EXACT)
    user.begin_step(PICK_B)
    user._spoken = True
    user.say("Which cup do you mean, the red cup or the white cup?")
    texts = []
    for _ in range(60):
        clock.advance(0.05)
        user.observe()
        u = user.poll()
        if u is not None:
            texts.append(u.text)
    assert texts == ["the white cup"]


def test_the_pieces_of_the_judgement() -> None:
    assert mentioned_labels("Shall I pour the cup into the small bowl?",
                            ["bowl", "small bowl", "cup"]) == ["cup", "small bowl"]
    assert mentioned_labels("swap the cups", ["cup"]) == ["cup"]
    objects = {"a": (np.array([0.5, 0.0]), 0.0), "b": (np.array([0.5, 0.2]), 0.0)}
    d = distances(objects, np.array([0.3, 0.0]), np.array([1.0, 0.0]))
    assert d["a"] == pytest.approx(0.0) and d["b"] == pytest.approx(0.2)
    assert plausible(d, 0.05) == {"a"} and plausible(d, 0.25) == {"a", "b"}
    track = ArmTrack()
    assert judge_offer("Shall I pick up the cup?", ("a",), "pick",
                       Scene({"a": "cup", "b": "cup"}, {"a": (0.5, 0.0), "b": (0.5, 0.2)},
                             {}), track, np.random.default_rng(0), WatchParams(), 0.0) is None


def test_the_runners_world_view_reads_no_tree_state_but_the_display() -> None:
    """The user's view of the MuJoCo twin: the physics and the front-end's display, never
    the command the tree is confirming."""
    from types import SimpleNamespace

    from glance_say_bt.harness.task_runner import _world_view
    from glance_say_bt.spatial import Pose
    from glance_say_bt.trees import keys

    read: list[str] = []
    obj = SimpleNamespace(label="cup", size_m=(0.08, 0.06, 0.1), attributes={"colour": "red"})
    twin = SimpleNamespace(
        world=SimpleNamespace(object_ids=("cup_a",),
                              body_pose=lambda o: Pose((0.5, 0.1, 0.05))),
        scene=SimpleNamespace(has=lambda o: o == "cup_a", object=lambda o: obj),
        robot=SimpleNamespace(ee_pose=lambda: Pose((0.3, 0.0, 0.4)), holding=lambda: None))
    session = SimpleNamespace(blackboard=lambda key: read.append(key))
    view = _world_view(twin, {"session": session, "key": keys})
    assert not hasattr(view, "offered")
    assert view.objects() == ("cup_a",) and view.label("cup_a") == "cup"
    assert view.radius_m("cup_a") == pytest.approx(0.03) and view.colour("cup_a") == "red"
    assert view.object_pos_m("cup_a")[:2] == (0.5, 0.1) and view.tcp_pos_m()[2] == 0.4
    view.gui()
    assert read == [keys.GUI]
