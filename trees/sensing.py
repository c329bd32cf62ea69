"""Leaves that turn the world's inputs into blackboard data every tick: the ego view's
ellipses, the gaze sample, sticky-glance intent, and what the user said.

They never fail the tick: a broken input is reported in ``feedback_message`` and the log,
counted, and replaced by "no data", so the rest of the tree keeps running safely.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import py_trees
from py_trees.common import Access, Status

from glance_say_bt.camera import as_gaze_point
from glance_say_bt.clock import Clock
from glance_say_bt.dialogue.answers import is_stop
from glance_say_bt.dialogue.history import IntentHistory
from glance_say_bt.dialogue.io import DialogueIO
from glance_say_bt.intent.base import IntentEstimator
from glance_say_bt.intent.choice import make_intent
from glance_say_bt.perception.reprojection import (
    GazeReprojector,
    fixation_range_m,
    object_ranges_m,
)
from glance_say_bt.sources import EgoObjectSource, EventGazeSource, GazeSource
from glance_say_bt.topology.scene_graph import SceneGraph
from glance_say_bt.trees import keys

log = logging.getLogger(__name__)

MIN_RECENT_S = 0.2  # confidence-seconds an object needs to count as recently intended
GAZE_RATE_HZ = 10.0  # the paper's eye-tracker rate; the ego camera is read at the same rate


class SensorRate:
    """Says when a sensor running at ``rate_hz`` has a new frame on the shared clock
    (``None``: every tick). Frames fall on multiples of the period, so two sensors at the
    same rate read on the same ticks."""

    def __init__(self, rate_hz: float | None) -> None:
        if rate_hz is not None and not rate_hz > 0:
            raise ValueError(f"a sensor rate must be > 0 Hz (or None), got {rate_hz!r}")
        self.rate_hz = rate_hz
        self._frame: int | None = None

    def due(self, now_s: float) -> bool:
        if self.rate_hz is None:
            return True
        frame = int(now_s * self.rate_hz + 1e-9)
        if frame == self._frame:
            return False
        self._frame = frame
        return True


class PerceiveEgoView(py_trees.behaviour.Behaviour):
    """Objects in the user's view as ellipses (from the ego camera or the simulation).

    A source that declares ``static_view = True`` (a fixed head, as in the kinematic world)
    is asked again only when the scene graph has changed.
    """

    def __init__(
        self,
        scene: SceneGraph,
        source: EgoObjectSource,
        clock: Clock,
        frame_rate_hz: float | None = GAZE_RATE_HZ,
        name: str = "PerceiveEgoView",
    ):
        super().__init__(name)
        self.scene, self.source, self.clock = scene, source, clock
        self.rate = SensorRate(frame_rate_hz)
        self.bb = self.attach_blackboard_client(name)
        self.bb.register_key(keys.EGO_OBJECTS, access=Access.WRITE)
        self.bb.register_key(keys.HEAD_POSE, access=Access.WRITE)
        self.bb.register_key(keys.OBJECT_RANGES, access=Access.WRITE)
        self.failures = 0
        self._cached: tuple[int, dict] | None = None

    def update(self) -> Status:
        if not self.rate.due(self.clock.now_s()) and self.bb.exists(keys.EGO_OBJECTS):
            return Status.SUCCESS  # no new camera frame: the last one stands
        static = getattr(self.source, "static_view", False)
        if static and self._cached is not None and self._cached[0] == self.scene.version:
            self.bb.set(keys.EGO_OBJECTS, self._cached[1])
            return Status.SUCCESS
        try:
            objects = self.source.project(self.scene)
            self.feedback_message = f"{len(objects)} objects in view"
            self._cached = (self.scene.version, objects) if static else None
        except Exception as exc:  # a camera glitch must not crash the tick loop
            self.failures += 1
            objects = {}
            self.feedback_message = f"ego perception failed ({type(exc).__name__}: {exc})"
            log.warning(self.feedback_message)
        self.bb.set(keys.EGO_OBJECTS, objects)
        # a moving head (the glasses' odometry, the sim's head model) lets the tracker carry
        # the previous gaze sample into this frame
        pose = getattr(self.source, "last_pose", None)
        self.bb.set(keys.HEAD_POSE, pose)
        self.bb.set(keys.OBJECT_RANGES, object_ranges_m(self.scene, pose) if pose else {})
        return Status.SUCCESS


class SampleGaze(py_trees.behaviour.Behaviour):
    """This tick's gaze sample; malformed samples are counted and treated as missing.

    The gaze source is handed what the user sees: the objects' ellipses and, while a
    front-end shows them (:data:`keys.GUI`), its gaze buttons. A source is read at
    ``rate_hz`` on the clock, except an :class:`~glance_say_bt.sources.EventGazeSource`
    (a mouse, a live tracker stream), which is read on the tick after each new sample."""

    def __init__(
        self,
        source: GazeSource,
        clock: Clock,
        rate_hz: float | None = GAZE_RATE_HZ,
        name: str = "SampleGaze",
    ):
        super().__init__(name)
        self.source, self.clock = source, clock
        self.rate = SensorRate(rate_hz)
        self._event_source = isinstance(source, EventGazeSource)  # checked once, not per tick
        self.bb = self.attach_blackboard_client(name)
        self.bb.register_key(keys.EGO_OBJECTS, access=Access.READ)
        self.bb.register_key(keys.GUI, access=Access.READ)
        self.bb.register_key(keys.GAZE, access=Access.WRITE)
        self.bb.register_key(keys.GAZE_FRESH, access=Access.WRITE)
        self.malformed = 0

    def update(self) -> Status:
        if self._event_source:
            due = self.source.sample_waiting()  # type: ignore[attr-defined]
        else:
            due = self.rate.due(self.clock.now_s())
        if not due:
            self.bb.set(keys.GAZE_FRESH, False)
            return Status.SUCCESS
        self.bb.set(keys.GAZE_FRESH, True)
        objects = read(self.bb, keys.EGO_OBJECTS, {})
        gui = read(self.bb, keys.GUI)
        if gui is not None and gui.buttons:  # a front-end's gaze buttons are in view too
            objects = {**objects, **gui.buttons}
        try:
            gaze = as_gaze_point(self.source.gaze(self.clock.now_s(), objects))
            self.feedback_message = "no gaze (blink or dropout)" if gaze is None else "gaze ok"
        except Exception as exc:
            self.malformed += 1
            gaze = None
            self.feedback_message = (
                f"malformed gaze sample dropped ({exc}); {self.malformed} so far"
            )
            log.warning(self.feedback_message)
        self.bb.set(keys.GAZE, gaze)
        return Status.SUCCESS


class TrackIntent(py_trees.behaviour.Behaviour):
    """Sticky-glance over the ego view: confidences, intents, ranking and committed target.

    The ranking lists the current intents by confidence, then the other objects by how much
    confidence they gathered recently (confidence integrated over time, forgetting with a
    time constant of ``recent_s``): a glance that has moved on still counts as "the second
    best" when the user rejects the first offer, while a brief flicker across an object on
    the way does not.
    """

    def __init__(
        self,
        clock: Clock,
        estimator: IntentEstimator | None = None,
        recent_s: float = 5.0,
        name: str = "TrackIntent",
        history_s: float = 10.0,
        reprojector: GazeReprojector | None = None,
    ):
        super().__init__(name)
        self.clock = clock
        self.reprojector = reprojector  # None: g(t-1) is the last sample as it was
        self.history = IntentHistory(history_s)
        self.estimator: IntentEstimator = estimator or make_intent()  # --intent, or the paper's
        self.recent_s = recent_s
        self.recent_score: dict[str, float] = {}  # confidence-seconds, decaying
        self._last_update_s: float | None = None
        self.bb = self.attach_blackboard_client(name)
        for key in (keys.EGO_OBJECTS, keys.GAZE, keys.GAZE_FRESH, keys.HEAD_POSE,
                    keys.OBJECT_RANGES):
            self.bb.register_key(key, access=Access.READ)
        self.bb.register_key(keys.RESET_INTENT, access=Access.WRITE)
        for key in (keys.CONFIDENCE, keys.INTENTS, keys.RANKED, keys.TARGET, keys.HISTORY):
            self.bb.register_key(key, access=Access.WRITE)

    def initialise(self) -> None:
        if not self.bb.exists(keys.RESET_INTENT):
            self.bb.set(keys.RESET_INTENT, False)
        self.bb.set(keys.HISTORY, self.history)

    def update(self) -> Status:
        now = self.clock.now_s()
        reset = bool(self.bb.get(keys.RESET_INTENT))
        if reset:
            self.estimator.reset()
            self.recent_score.clear()
            self.history.clear()
            if self.reprojector is not None:
                self.reprojector.reset()
            self.bb.set(keys.RESET_INTENT, False)
        if not read(self.bb, keys.GAZE_FRESH, True) and not reset and self.bb.exists(keys.TARGET):
            return Status.SUCCESS  # no new gaze sample: intent stands as it was
        objects = read(self.bb, keys.EGO_OBJECTS, {})
        gaze = read(self.bb, keys.GAZE)
        conf = self.estimator.update(gaze, objects, prev_gaze=self._reprojected(gaze, objects))
        intents = self.estimator.intents
        dt_s = 0.0 if self._last_update_s is None else now - self._last_update_s
        self._last_update_s = now
        forget = math.exp(-dt_s / self.recent_s)
        score = {k: v * forget for k, v in self.recent_score.items() if k in objects}
        for key, c in conf.items():
            score[key] = score.get(key, 0.0) + c * dt_s
        self.recent_score = {k: v for k, v in score.items() if v > 1e-3}
        recent = sorted(
            (k for k, v in self.recent_score.items() if k not in intents and v >= MIN_RECENT_S),
            key=lambda k: (-self.recent_score[k], k),
        )
        # intents are a set, and confidences saturate at 1: ties go to the longer looked-at,
        # then the id — never to the set's (per-process, hash-seeded) order
        ranked = (*sorted(intents, key=lambda k: (-conf[k], -score.get(k, 0.0), k)), *recent)
        target, ranked = _agreeing_target(self.estimator.target, ranked, conf)
        self.bb.set(keys.CONFIDENCE, conf)
        self.bb.set(keys.INTENTS, intents)
        self.bb.set(keys.RANKED, ranked)
        self.bb.set(keys.TARGET, target)
        self.history.record(now, conf, ranked)
        self.feedback_message = f"target {target}" if target is not None else "no intent"
        return Status.SUCCESS


    def _reprojected(self, gaze: Any, objects: dict) -> Any:
        """g(t-1) carried into this frame, when the head pose is known."""
        pose = read(self.bb, keys.HEAD_POSE)
        if self.reprojector is None or pose is None:
            return None
        ranges = read(self.bb, keys.OBJECT_RANGES, {})
        try:
            return self.reprojector.step(gaze, pose, self.clock.now_s(),
                                         fixation_range_m(gaze, objects, ranges))
        except (ValueError, TypeError, np.linalg.LinAlgError) as exc:
            self.feedback_message = f"gaze reprojection skipped ({exc})"
            return None


class Listen(py_trees.behaviour.Behaviour):
    """Polls the dialogue; a "stop" raises the stop flag at once, anything else waits on the
    blackboard until a dialogue leaf consumes it."""

    def __init__(self, dialogue: DialogueIO, name: str = "Listen"):
        super().__init__(name)
        self.dialogue = dialogue
        self.bb = self.attach_blackboard_client(name)
        self.bb.register_key(keys.UTTERANCE, access=Access.WRITE)
        self.bb.register_key(keys.STOP, access=Access.WRITE)

    def initialise(self) -> None:
        for key, value in ((keys.UTTERANCE, None), (keys.STOP, False)):
            if not self.bb.exists(key):
                self.bb.set(key, value)

    def update(self) -> Status:
        try:
            utterance = self.dialogue.poll()
        except Exception as exc:
            self.feedback_message = f"speech input failed ({type(exc).__name__}: {exc})"
            log.warning(self.feedback_message)
            return Status.SUCCESS
        if utterance is not None:
            if is_stop(utterance.text):
                self.bb.set(keys.STOP, True)
                self.feedback_message = f"heard stop: {utterance.text!r}"
            else:
                self.bb.set(keys.UTTERANCE, utterance)
                self.feedback_message = f"heard {utterance.text!r}"
        return Status.SUCCESS


def read(bb: Any, key: str, default: Any = None) -> Any:
    """A blackboard value, or ``default`` while nobody has written it yet."""
    return bb.get(key) if bb.exists(key) else default


def _agreeing_target(
    target: Any, ranked: tuple[Any, ...], conf: Mapping[Any, float]
) -> tuple[Any, tuple[Any, ...]]:
    """The target and the ranking made to agree: the page marks the target and the dialogue
    offers ``ranked[0]``, so they must be one object. A tie at the top confidence (sticky
    glance saturates at 1) goes to the ranking's rule, the longer recently looked-at, rather
    than the estimator's first key; a target a method chose by another rule than its
    confidences is put first."""
    if target is None or not ranked:
        return target, ranked
    top = ranked[0]
    if top != target and conf.get(top) == conf.get(target):
        return top, ranked
    if top != target and target in ranked:
        return target, (target, *(k for k in ranked if k != target))
    return target, ranked

