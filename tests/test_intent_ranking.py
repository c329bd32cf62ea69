"""TrackIntent's ranking does not depend on set order (Python's per-process string hash)."""

from __future__ import annotations

import py_trees

from glance_say_bt.camera import Ellipse
from glance_say_bt.clock import FakeClock
from glance_say_bt.trees import keys
from glance_say_bt.trees.sensing import TrackIntent


class TiedEstimator:
    """Every object at confidence 1 (sticky-glance saturates), intents as a set in a
    chosen iteration order."""

    def __init__(self, order: list[str]) -> None:
        self.order = order
        self.target = None

    @property
    def intents(self) -> set[str]:
        class Ordered(set):  # a set that iterates in the order given, as a hash seed might
            def __iter__(inner):
                return iter(self.order)

        return Ordered(self.order)

    def update(self, gaze, objects, prev_gaze=None):
        return {k: 1.0 for k in self.order}

    def reset(self) -> None:
        pass


def _track(estimator, objects: tuple[str, ...], updates: int) -> dict:
    """``updates`` ticks of TrackIntent on ``estimator`` over ``objects``; the blackboard."""
    py_trees.blackboard.Blackboard.clear()
    clock = FakeClock()
    leaf = TrackIntent(clock, estimator)
    writer = py_trees.blackboard.Client(name="sense")
    for key in (keys.EGO_OBJECTS, keys.GAZE, keys.GAZE_FRESH):
        writer.register_key(key, access=py_trees.common.Access.WRITE)
    ellipse = Ellipse(0.0, 0.0, 1.0, 1.0, 0.0)
    writer.set(keys.EGO_OBJECTS, {k: ellipse for k in objects})
    writer.set(keys.GAZE, (0.0, 0.0))
    writer.set(keys.GAZE_FRESH, True)
    leaf.initialise()
    for _ in range(updates):
        clock.advance(0.1)
        leaf.update()
    return py_trees.blackboard.Blackboard.storage


def _ranked(order: list[str]) -> tuple[str, ...]:
    return _track(TiedEstimator(order), ("box_1", "mug_2", "cup_1"), 3)[keys.RANKED]


def test_tied_confidences_rank_the_same_whatever_the_set_order() -> None:
    first = _ranked(["mug_2", "box_1", "cup_1"])
    assert first == _ranked(["cup_1", "mug_2", "box_1"]) == _ranked(["box_1", "cup_1", "mug_2"])
    assert first == ("box_1", "cup_1", "mug_2")  # equal looks: by id


class TargetFirstKey(TiedEstimator):
    """A tie at 1.0 whose estimator names the first key as its target (the base rule),
    while another object was looked at longer."""

    def __init__(self, order: list[str], looked: str) -> None:
        super().__init__(order)
        self.looked = looked
        self.calls = 0

    @property
    def target(self) -> str:
        return self.order[0]

    @target.setter
    def target(self, value: object) -> None:
        pass

    def update(self, gaze, objects, prev_gaze=None):
        self.calls += 1
        # the longer-looked object first reaches 1.0; the other joins it at the last sample
        return {k: (1.0 if k == self.looked or self.calls >= 5 else 0.0) for k in self.order}


def test_the_target_and_the_first_offer_are_one_object_on_a_tie() -> None:
    """The page marks TARGET and the dialogue offers RANKED[0]: a tie at saturated
    confidence used to mark the cup (the estimator's first key) while offering the box (the
    longer looked-at): "Shall I pick up the box?" with the cup marked."""
    storage = _track(TargetFirstKey(["cup_1", "box_1"], looked="box_1"), ("box_1", "cup_1"), 5)
    assert storage[keys.RANKED][0] == storage[keys.TARGET] == "box_1"
