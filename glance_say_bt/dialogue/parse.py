"""One utterance in, one plain record out: what ``glance-say parse`` prints and the language
benchmark scores.

The record's ``kind`` is ``command``, ``yes``, ``no``, ``stop`` or ``unknown``. A command may
still need an answer: ``ambiguous`` says *which primitive* is unclear (candidates listed),
``missing`` lists parameters the words and the gaze did not fill, and ``question`` is what
the robot would ask.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from glance_say_bt.dialogue.history import IntentSnapshot
from glance_say_bt.dialogue.io import Utterance
from glance_say_bt.dialogue.matcher import CommandMatch, CommandMatcher
from glance_say_bt.topology.scene_graph import SceneGraph

#: CommandMatch kinds -> the record's kind
_KINDS = {
    "command": "command",
    "incomplete": "command",
    "ambiguous": "command",
    "yes": "yes",
    "no": "no",
    "stop": "stop",
    "unknown": "unknown",
}


@dataclass(frozen=True)
class ParseResult:
    kind: str
    primitive: str | None
    ambiguous: bool
    args: dict[str, Any]
    score: float
    text: str
    question: str | None = None
    missing: tuple[str, ...] = ()
    candidates: tuple[str, ...] = ()
    match: CommandMatch | None = field(default=None, compare=False, repr=False)

    @property
    def asks(self) -> bool:
        """The robot would ask before acting."""
        return self.question is not None and self.kind in ("command", "unknown")

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "kind": self.kind,
            "primitive": self.primitive,
            "ambiguous": self.ambiguous,
            "args": self.args,
            "score": round(self.score, 4),
        }
        if self.question is not None:
            out["question"] = self.question
        if self.missing:
            out["missing"] = list(self.missing)
        if self.candidates:
            out["candidates"] = list(self.candidates)
        return out


def from_match(match: CommandMatch) -> ParseResult:
    args = {k: v for k, v in match.params.items() if isinstance(v, str | int | float | bool)}
    return ParseResult(
        kind=_KINDS[match.kind],
        primitive=match.primitive if match.kind != "ambiguous" else None,
        ambiguous=match.kind == "ambiguous",
        args=args,
        score=float(match.score),
        text=match.text,
        question=match.question,
        missing=tuple(match.missing),
        candidates=tuple(match.candidates),
        match=match,
    )


def parse_utterance(
    matcher: CommandMatcher,
    utterance: Utterance | str,
    scene: SceneGraph,
    intent: IntentSnapshot | None = None,
) -> ParseResult:
    """Match one utterance against ``scene`` with what gaze says (nothing by default)."""
    return from_match(matcher.match(utterance, scene, intent or IntentSnapshot()))
