"""How the simulated user of the task benchmark judges the robot's offer: by watching the arm
and hearing the question, as a person at the table does, never from the tree's blackboard.

Why a module of its own: the judgement is the user model's answer to "did the robot get
me?", stated once here (:func:`judge_offer`) and tested on its own, apart from the timing of
:mod:`glance_say_bt.harness.task_user`.

What the user can know:

- **The words of the question.** "Shall I pour the cup into the bowl?": the class names the
  robot says, in order (:func:`mentioned_labels`). A wrong class ("the mug" for a cup, "the
  plate" for the bowl meant) is a "no" at once. A class of which the table holds only one
  object says which object; a class with look-alikes does not.
- **The arm.** The gripper's position over the last moments (:class:`ArmTrack`): paused
  (slower than ``pause_speed_mps`` in the table plane) it is *above* something: the user
  judges its position with Gaussian error ``judge_noise_m`` per axis; moving, it is
  *heading* somewhere: the user judges its direction with Gaussian error
  ``heading_noise_deg``. An object in the hand is seen in the hand.
- Objects whose distance to the judged point (or line of motion) is within
  ``confusion_radius_m`` of the nearest one's cannot be told apart (:func:`plausible`).

The answer (:func:`judge_offer`): ``"yes"`` when the arm is clearly at or heading for the
object meant; ``"no"`` when it clearly is not (paused elsewhere, or within ``near_m`` of
another one); else ``None``: the user keeps watching, and after ``max_watch_s`` answers from
what is plausible then (yes when the meant object is among the ones they cannot tell apart).
"""

from __future__ import annotations

import math
import re
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

NEAR_M = 0.10  # a moving gripper this close to the nearest candidate has clearly chosen it


@dataclass(frozen=True)
class WatchParams:
    """The user's perception of the arm (the fields of
    :class:`~glance_say_bt.harness.task_user.UserParams` of the same names)."""

    judge_noise_m: float = 0.015
    heading_noise_deg: float = 8.0
    confusion_radius_m: float = 0.03
    pause_speed_mps: float = 0.03
    watch_window_s: float = 0.3
    max_watch_s: float = 3.0
    near_m: float = NEAR_M


class ArmTrack:
    """The gripper positions the user has seen over the last ``keep_s`` seconds."""

    def __init__(self, keep_s: float = 2.0) -> None:
        self.keep_s = float(keep_s)
        self._seen: deque[tuple[float, np.ndarray]] = deque()

    def add(self, t_s: float, pos_m: Sequence[float]) -> None:
        self._seen.append((float(t_s), np.asarray(pos_m, dtype=float)[:3]))
        while self._seen and self._seen[0][0] < t_s - self.keep_s:
            self._seen.popleft()

    def now(self) -> np.ndarray | None:
        return self._seen[-1][1] if self._seen else None

    def velocity_xy(self, window_s: float) -> np.ndarray:
        """Mean velocity in the table plane over the last ``window_s`` (zero without
        history)."""
        if len(self._seen) < 2:
            return np.zeros(2)
        t1, p1 = self._seen[-1]
        t0, p0 = next(((t, p) for t, p in self._seen if t >= t1 - window_s), self._seen[0])
        if t1 - t0 <= 0:
            return np.zeros(2)
        return (p1[:2] - p0[:2]) / (t1 - t0)


def mentioned_labels(text: str, labels: Sequence[str]) -> list[str]:
    """The class names ``labels`` said in ``text``, in the order said; a longer name wins
    over one inside it ("small bowl" is not also "bowl")."""
    low = " " + re.sub(r"[^a-z0-9 ]+", " ", text.lower().replace("_", " ")) + " "
    taken = [False] * len(low)
    found: list[tuple[int, str]] = []
    for label in sorted(set(labels), key=len, reverse=True):
        words = label.lower().replace("_", " ").strip()
        if not words:
            continue
        for m in re.finditer(rf"(?<= ){re.escape(words)}s?(?= )", low):
            if not any(taken[m.start():m.end()]):
                found.append((m.start(), label))
                for i in range(m.start(), m.end()):
                    taken[i] = True
    return [label for _, label in sorted(found)]


def distances(objects: Mapping[str, tuple[np.ndarray, float]], tcp_xy: np.ndarray,
              heading: np.ndarray | None) -> dict[str, float]:
    """Each object's distance (its footprint radius off) to the point ``tcp_xy`` (paused)
    or to the ray from it along unit ``heading`` (moving; behind the gripper: to the
    gripper)."""
    out: dict[str, float] = {}
    for oid, (xy, radius) in objects.items():
        w = xy - tcp_xy
        if heading is None:
            d = float(np.linalg.norm(w))
        else:
            along = float(w @ heading)
            d = float(np.linalg.norm(w)) if along < 0 else \
                float(np.linalg.norm(w - along * heading))
        out[oid] = max(0.0, d - radius)
    return out


def plausible(dist: Mapping[str, float], confusion_m: float) -> set[str]:
    """The objects the user cannot tell from the nearest one."""
    if not dist:
        return set()
    best = min(dist.values())
    return {o for o, d in dist.items() if d <= best + confusion_m}


@dataclass(frozen=True)
class Scene:
    """What the user sees of the table: every object's label, table-plane position and
    footprint radius, and what the gripper holds."""

    label: Mapping[str, str]
    xy_m: Mapping[str, tuple[float, float]]
    radius_m: Mapping[str, float]
    holding: str | None = None


def _words_check(question: str, scene: Scene, meant: Sequence[str], action: str
                 ) -> tuple[bool, str | None]:
    """Whether the question's class names fit the command meant, and the label it gives
    the object acted on (``None``: it names none)."""
    labels = [*scene.label.values(), "table"]
    said = mentioned_labels(question, labels)
    want = [scene.label.get(o, o.replace("_", " ")) for o in meant]
    if not said:
        return True, None
    if action == "swap":
        ok = sorted(said[:2]) == sorted(want[:2]) if len(said) >= 2 else said[0] in want[:2]
        return ok, said[0]
    if said[0] != want[0]:
        return False, said[0]
    if len(want) > 1 and len(said) > 1 and said[-1] != want[-1]:
        return False, said[0]
    return True, said[0]


def judge_offer(question: str, meant: Sequence[str], action: str, scene: Scene,
                track: ArmTrack, rng: np.random.Generator, params: WatchParams,
                waited_s: float) -> str | None:
    """``"yes"``, ``"no"`` or ``None`` (still watching) for "Shall I …?" when the user means
    the objects ``meant`` (target first; for a swap either may be the one offered)."""
    ok, said = _words_check(question, scene, meant, action)
    if not ok:
        return "no"
    targets = set(meant[:2]) if action == "swap" else {meant[0]}
    candidates = [o for o, lab in scene.label.items() if said is None or lab == said]
    if len(candidates) == 1:  # the words name the only one there is
        return "yes" if candidates[0] in targets else "no"
    if scene.holding is not None and scene.holding in candidates:
        return "yes" if scene.holding in targets else "no"  # seen in the hand
    tcp = track.now()
    if tcp is None:
        return None
    v = track.velocity_xy(params.watch_window_s)
    speed = float(np.linalg.norm(v))
    paused = speed < params.pause_speed_mps
    if paused:
        tcp_xy = tcp[:2] + rng.normal(0.0, params.judge_noise_m, 2)
        heading = None
    else:
        angle = math.atan2(v[1], v[0]) + math.radians(rng.normal(0.0, params.heading_noise_deg))
        tcp_xy, heading = tcp[:2], np.array([math.cos(angle), math.sin(angle)])
    objects = {o: (np.asarray(scene.xy_m[o], dtype=float), float(scene.radius_m.get(o, 0.0)))
               for o in candidates if o in scene.xy_m}
    dist = distances(objects, tcp_xy, heading)
    seen = plausible(dist, params.confusion_radius_m)
    if seen and seen <= targets:
        return "yes"
    if not seen & targets:
        nearest = min(dist.values()) if dist else math.inf
        if paused or nearest <= params.near_m:
            return "no"
    if waited_s >= params.max_watch_s:
        return "yes" if seen & targets else "no"
    return None


def scene_of(objects: Sequence[str], label: Callable[[str], str],
             pos_m: Callable[[str], Sequence[float] | None],
             radius_m: Callable[[str], float], holding: str | None) -> Scene:
    """A :class:`Scene` from the world view's callables (objects without a position are
    left out: out of sight)."""
    xy: dict[str, tuple[float, float]] = {}
    for o in objects:
        p = pos_m(o)
        if p is not None:
            xy[o] = (float(p[0]), float(p[1]))
    return Scene({o: label(o) for o in xy}, xy, {o: float(radius_m(o)) for o in xy}, holding)
