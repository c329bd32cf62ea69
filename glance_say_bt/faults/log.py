"""What was injected, when: the record a fault run is judged against.

Why: a benchmark must say how many faults of each kind a run met, and a failing test must
say which fault came right before it; both read this log. Counts are exact; the event list
can be bounded (``max_events``) so that a long soak run does not grow without limit.
"""

from __future__ import annotations

from collections import Counter, deque
from dataclasses import dataclass

from glance_say_bt.faults.config import FAULT_KINDS


@dataclass
class FaultEvent:
    """One injected fault: when (the shared clock), which kind (a FaultConfig field name or
    ``"stop"``) and what exactly, in words."""

    t_s: float
    kind: str
    detail: str


class FaultLog:
    """Every fault the injectors of one run record; ``counts()`` per kind.

    ``max_events``: keep only the newest that many events (``None``: all); counts stay exact.
    """

    def __init__(self, max_events: int | None = None) -> None:
        if max_events is not None and (isinstance(max_events, bool) or max_events < 1):
            raise ValueError(f"FaultLog.max_events must be >= 1 or None, got {max_events!r}")
        self._events: deque[FaultEvent] = deque(maxlen=max_events)
        self._counts: Counter[str] = Counter()

    def record(self, t_s: float, kind: str, detail: str) -> FaultEvent:
        """Add an event; ``ValueError`` for a kind that is not in :data:`FAULT_KINDS`."""
        if kind not in FAULT_KINDS:
            raise ValueError(f"FaultLog.record: unknown fault kind {kind!r}; known: "
                             f"{list(FAULT_KINDS)}")
        event = FaultEvent(float(t_s), kind, str(detail))
        self._events.append(event)
        self._counts[kind] += 1
        return event

    @property
    def events(self) -> list[FaultEvent]:
        """The events kept, oldest first."""
        return list(self._events)

    def of(self, kind: str) -> list[FaultEvent]:
        """The kept events of one kind."""
        return [e for e in self._events if e.kind == kind]

    def counts(self) -> dict[str, int]:
        """Faults injected per kind (only kinds that occurred), exact even when events are
        bounded."""
        return {k: self._counts[k] for k in FAULT_KINDS if self._counts[k]}

    def __len__(self) -> int:
        return sum(self._counts.values())
