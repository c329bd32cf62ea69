"""A short, time-indexed memory of what gaze said, so speech can ask "what was the user
looking at when they said *that*?".

People say "put that there" while the eyes move from the object to the place; by the time
the utterance is recognised, the gaze has moved on. The tree records every intent update
here (:class:`glance_say_bt.trees.sensing.TrackIntent`), and the command matcher looks each
deictic word up at its own word time.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field


@dataclass(frozen=True)
class IntentSnapshot:
    """What gaze says at one moment: intents ranked by confidence (best first).

    ``history`` (when known) lets a reader ask about another moment with :meth:`at`.
    """

    ranked: tuple[str, ...] = ()
    confidence: Mapping[str, float] = field(default_factory=dict)
    history: IntentHistory | None = field(default=None, compare=False, repr=False)

    @property
    def best(self) -> str | None:
        return self.ranked[0] if self.ranked else None

    def at(self, t_s: float | None) -> IntentSnapshot:
        """The snapshot at ``t_s`` from the history; this one when there is no history or
        no time (typed text carries no word times)."""
        if self.history is None or t_s is None or not math.isfinite(t_s):
            return self
        return self.history.at(t_s)


class IntentHistory:
    """Intent snapshots over the last ``horizon_s`` seconds, looked up by time.

    Records must come in time order (a sample older than the newest is ignored and
    counted in :attr:`out_of_order`): the tree's clock never goes back, and a glitching
    source must not reorder the past.
    """

    def __init__(self, horizon_s: float = 10.0) -> None:
        if not (isinstance(horizon_s, int | float) and math.isfinite(horizon_s) and horizon_s > 0):
            raise ValueError(f"horizon_s must be a positive number of seconds, got {horizon_s!r}")
        self.horizon_s = float(horizon_s)
        self._times: list[float] = []
        self._snapshots: list[IntentSnapshot] = []
        self.out_of_order = 0

    def record(
        self, t_s: float, confidence: Mapping[str, float], ranked: Sequence[str]
    ) -> None:
        if not math.isfinite(t_s):
            self.out_of_order += 1
            return
        if self._times and t_s < self._times[-1]:
            self.out_of_order += 1
            return
        snap = IntentSnapshot(tuple(ranked), dict(confidence), self)
        if self._times and t_s == self._times[-1]:
            self._snapshots[-1] = snap  # the same instant, updated
        else:
            self._times.append(float(t_s))
            self._snapshots.append(snap)
        drop = bisect.bisect_left(self._times, t_s - self.horizon_s)
        if drop > 0:
            del self._times[:drop]
            del self._snapshots[:drop]

    def at(self, t_s: float) -> IntentSnapshot:
        """The latest snapshot at or before ``t_s`` (the oldest kept one when ``t_s`` is
        before it; an empty snapshot when nothing was recorded)."""
        if not self._times:
            return IntentSnapshot(history=self)
        i = bisect.bisect_right(self._times, t_s) - 1
        return self._snapshots[max(i, 0)]

    def latest(self) -> IntentSnapshot:
        return self._snapshots[-1] if self._snapshots else IntentSnapshot(history=self)

    def clear(self) -> None:
        self._times.clear()
        self._snapshots.clear()

    def __len__(self) -> int:
        return len(self._times)

    @property
    def span_s(self) -> tuple[float, float] | None:
        return (self._times[0], self._times[-1]) if self._times else None
