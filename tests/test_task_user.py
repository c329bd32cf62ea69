"""The simulated user of the task benchmark: stated timing, gaze and answers, on a fake clock."""

from __future__ import annotations

import numpy as np
import pytest

from glance_say_bt.camera import Ellipse
from glance_say_bt.clock import FakeClock
from glance_say_bt.harness.task_runner import step_goal
from glance_say_bt.harness.task_user import LogNormal, SimulatedUser, UserParams, WorldView
from glance_say_bt.harness.tasks import EndCondition, Step
from glance_say_bt.trees.frontends import FrontEnd, OursFrontEnd, StepGoal

FIXED = UserParams(look_s=LogNormal(0.4), speech_onset_s=LogNormal(0.5),
                   reply_s=LogNormal(0.7), words_per_s=2.0, gaze_noise_px=0.0)
VIEW = {"cup": Ellipse(100, 100, 20, 20), "bowl": Ellipse(300, 120, 30, 20)}


class _Table:
    """The world the user sees: objects by id (label, colour, xy), a gripper the test moves."""

    def __init__(self, objects: dict[str, tuple[str, str, float, float]] | None = None) -> None:
        self.objects = objects or {"cup": ("cup", "red", 0.5, 0.0),
                                   "bowl": ("bowl", "blue", 0.5, 0.3),
                                   "plate": ("plate", "white", 0.4, -0.2)}
        self.tcp = (0.3, 0.0, 0.5)
        self.held: str | None = None

    def view(self) -> WorldView:
        return WorldView(lambda o: (*self.objects[o][2:], 0.02) if o in self.objects else None,
                         lambda: self.tcp, lambda: self.held, lambda: None,
                         lambda o: self.objects[o][0] if o in self.objects else o,
                         objects=lambda: tuple(self.objects), radius_m=lambda o: 0.03,
                         colour=lambda o: self.objects[o][1] if o in self.objects else None)


def _user(frontend: FrontEnd | None = None, params: UserParams = FIXED,
          table: _Table | None = None) -> tuple[SimulatedUser, FakeClock]:
    clock = FakeClock()
    world = (table or _Table()).view()
    return SimulatedUser(clock, frontend or OursFrontEnd(), world,
                         np.random.default_rng(0), params), clock


def _run(user: SimulatedUser, clock: FakeClock, seconds: float, dt: float = 0.05) -> list:
    got = []
    for _ in range(round(seconds / dt)):
        clock.advance(dt)
        user.gaze(clock.now_s(), VIEW)
        user.observe()
        heard = user.poll()
        if heard is not None:
            got.append((round(clock.now_s(), 2), heard))
    return got


def test_lognormal_and_params_reject_nonsense() -> None:
    with pytest.raises(ValueError, match="median"):
        LogNormal(-1.0)
    with pytest.raises(ValueError, match="sigma"):
        LogNormal(1.0, float("nan"))
    with pytest.raises(ValueError, match="false_no_rate"):
        UserParams(false_no_rate=1.5)
    with pytest.raises(ValueError, match="speech"):
        UserParams(speech="telepathy")
    draws = [LogNormal(0.5, 0.3).sample(np.random.default_rng(i)) for i in range(200)]
    assert 0.45 < float(np.median(draws)) < 0.55 and min(draws) > 0


def test_eyes_arrive_after_the_look_time_then_the_command_is_heard_at_its_end() -> None:
    user, clock = _user()
    user.begin_step(StepGoal("pour", ("cup", "bowl"), "pour the cup into the bowl", ("cup",)))
    assert user.gaze(0.0, VIEW) is None  # not looking anywhere yet
    heard = _run(user, clock, 6.0)
    # look 0.4 s (from the first tick), onset 0.5 s later, 6 words at 2 words/s = 3 s:
    # heard ~3.9 s after the start, give or take a tick
    assert len(heard) == 1
    t_heard, utterance = heard[0]
    assert utterance.text == "pour the cup into the bowl"
    assert 0.9 <= utterance.t_s <= 1.06 and 3.9 <= t_heard <= 4.06
    assert [w.text for w in utterance.words][-1] == "bowl"
    assert user.gaze(clock.now_s(), VIEW) == (100.0, 100.0)  # still on the cup (no destination)


def test_the_eyes_move_to_the_destination_before_a_deictic_there() -> None:
    user, clock = _user()
    user.begin_step(StepGoal("put", ("block", "plate"), "put it there", ("cup", "bowl")))
    _run(user, clock, 0.9)
    assert user.gaze(clock.now_s(), VIEW) == (100.0, 100.0)
    heard = _run(user, clock, 3.0)
    there = heard[0][1].words[-1]
    assert there.text == "there"
    # the eyes left 0.3 s before speaking and arrived 0.4 s later: on the bowl before "there"
    assert user.gaze(clock.now_s(), VIEW) == (300.0, 120.0)


@pytest.mark.parametrize(("question", "answer"), [
    ("Shall I pour the cup into the bowl?", "yes"),
    ("Shall I pour the cup into the plate?", "no"),  # the wrong destination, heard
    ("Shall I pour the bowl into the cup?", "no")])
def test_confirmations_are_judged_from_the_words_where_they_name_the_only_one(
        question: str, answer: str) -> None:
    user, clock = _user()
    user.begin_step(StepGoal("pour", ("cup", "bowl"), "pour the cup into the bowl"))
    user.say(question)
    heard = [u for _, u in _run(user, clock, 5.0) if u.text in ("yes", "no")]
    assert [u.text for u in heard] == [answer]


def test_error_rates_flip_answers_and_other_questions_get_the_object_named() -> None:
    liar = UserParams(reply_s=LogNormal(0.2), false_no_rate=1.0)
    user, clock = _user(params=liar)
    user.begin_step(StepGoal("pick", ("cup",), "pick it up", ("cup",)))
    user.say("Shall I pick up the cup?")
    user.say("Which one do you mean?")
    texts = [u.text for _, u in _run(user, clock, 1.0)]
    assert texts == ["no", "the cup"]


def test_a_front_end_without_gaze_gets_no_gaze_but_the_command() -> None:
    class Blind(OursFrontEnd):
        uses_gaze = False

    user, clock = _user(Blind())
    user.begin_step(StepGoal("pick", ("cup",), "pick up the cup"))
    heard = _run(user, clock, 4.0)
    assert [u.text for _, u in heard] == ["pick up the cup"]
    assert user.gaze(clock.now_s(), VIEW) is None


def test_step_goals_come_from_the_end_conditions() -> None:
    def step(*conds: EndCondition, glance: tuple[str, ...] = ("x",)) -> StepGoal:
        return step_goal(Step("say", glance, conds))

    assert step(EndCondition("held", ("red_block",)), glance=("lid",)) == \
        StepGoal("pick", ("red_block",), "say", ("lid",))
    assert step(EndCondition("in", ("beads(cup)", "bowl"), share=0.8)).objects == ("cup", "bowl")
    assert step(EndCondition("in", ("beads(cup)", "bowl"))).action == "pour"
    assert step(EndCondition("on", ("cup", "plate"))).action == "put"
    assert step(EndCondition("swapped", ("can", "bottle"))).action == "swap"
    assert step(EndCondition("hand_empty")).action == "pick"  # nothing named: the glance


def test_the_user_looks_past_a_smaller_outline_in_front_of_the_target() -> None:
    from glance_say_bt.harness.task_user import visible_point

    plate = Ellipse(200, 200, 60, 30)
    bottle = Ellipse(200, 200, 15, 40)  # stands in front of the plate's centre
    point = visible_point("plate", {"plate": plate, "bottle": bottle})
    assert plate.contains(point) and not bottle.contains(point)
    assert visible_point("bottle", {"plate": plate, "bottle": bottle}) == (200, 200)
    assert visible_point("plate", {"plate": plate}) == (200, 200)
