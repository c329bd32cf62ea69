"""A user's "stop" at chosen, random or worst moments, as a :class:`Session` ``on_tick`` hook.

The hook runs after each tick; the stop it injects is heard by the next tick's ``Listen``,
as a spoken stop would be. Predicates for ``when`` read the tree: :func:`running_leaf_names`
says which leaves run (a primitive's ``Approach``, a dialogue's ``AskConfirmation``), so
"stop while the arm approaches" is ``lambda s: "Approach" in running_leaf_names(s)``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING

import numpy as np
import py_trees

from glance_say_bt.faults.log import FaultLog
from glance_say_bt.faults.speech import FaultyDialogue

if TYPE_CHECKING:
    from glance_say_bt.trees.root import Session


def running_leaf_names(session: Session) -> set[str]:
    """Names of the tree's leaves (behaviours without children) that are RUNNING now."""
    return {n.name for n in session.tree.root.iterate()
            if not n.children and n.status == py_trees.common.Status.RUNNING}


def running_names(session: Session) -> set[str]:
    """Names of every RUNNING behaviour, composites included (e.g. ``ExecuteCommand``)."""
    return {n.name for n in session.tree.root.iterate()
            if n.status == py_trees.common.Status.RUNNING}


class StopInjector:
    """Injects "stop" into ``dialogue``: at the ticks in ``at_ticks`` (``session.ticks``
    after the tick), with probability ``p_per_tick`` on any tick, and on each tick on which
    ``when(session)`` becomes true (rising edge, so one stop per occasion). ``max_stops``
    caps the total. ``stops`` lists ``(tick, why)``."""

    def __init__(self, dialogue: FaultyDialogue, rng: np.random.Generator, log: FaultLog, *,
                 at_ticks: Iterable[int] | None = None, p_per_tick: float = 0.0,
                 when: Callable[[Session], bool] | None = None,
                 max_stops: int | None = None) -> None:
        if not hasattr(dialogue, "inject"):
            raise TypeError(f"StopInjector needs a FaultyDialogue (with inject()), got "
                            f"{dialogue!r}")
        if isinstance(p_per_tick, bool) or not 0.0 <= float(p_per_tick) <= 1.0:
            raise ValueError(f"StopInjector: p_per_tick must be in [0, 1], got {p_per_tick!r}")
        if max_stops is not None and max_stops < 0:
            raise ValueError(f"StopInjector: max_stops must be >= 0 or None, got {max_stops!r}")
        self.dialogue, self.rng, self.log = dialogue, rng, log
        self.at_ticks = frozenset(int(t) for t in (at_ticks or ()))
        self.p_per_tick = float(p_per_tick)
        self.when = when
        self.max_stops = max_stops
        self.stops: list[tuple[int, str]] = []
        self._was_true = False

    def __call__(self, session: Session) -> None:
        why = None
        if session.ticks in self.at_ticks:
            why = f"at tick {session.ticks}"
        if self.p_per_tick > 0 and self.rng.random() < self.p_per_tick and why is None:
            why = f"random at tick {session.ticks}"
        if self.when is not None:
            now = bool(self.when(session))
            if now and not self._was_true and why is None:
                why = f"condition met at tick {session.ticks}"
            self._was_true = now
        if why is None or (self.max_stops is not None and len(self.stops) >= self.max_stops):
            return
        self.stops.append((session.ticks, why))
        detail = f"{why}; running: {', '.join(sorted(running_leaf_names(session))) or '-'}"
        self.dialogue.inject("stop", detail=detail)
        if self.log is not getattr(self.dialogue, "log", None):
            self.log.record(session.clock.now_s(), "stop", detail)
