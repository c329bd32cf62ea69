"""One utterance in, one plain record out: what ``glance-say parse`` prints and the language
benchmark scores.

The record's ``kind`` is ``command``, ``yes``, ``no``, ``stop`` or ``unknown``. A command may
still need an answer: ``ambiguous`` says *which primitive* is unclear (candidates listed),
``missing`` lists parameters the words and the gaze did not fill, and ``question`` is what
the robot would ask. A command the named objects make impossible ("pour the cup onto the
table") carries ``refused``, the reason, with the slot it names in ``missing``. A ``no`` may
be a cancel (``cancel``: "never mind") or a negated command (``negated``: the primitive
"don't pour the cup" names, which is not done).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

from glance_say_bt.dialogue.answers import clean_text
from glance_say_bt.dialogue.history import IntentSnapshot
from glance_say_bt.dialogue.io import Utterance
from glance_say_bt.dialogue.matcher import (
    CommandMatch,
    CommandMatcher,
    too_long_match,
    utterance_problem,
)
from glance_say_bt.dialogue.refusal import refuse_by_matcher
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
    #: what was wrong with the text itself (undecodable bytes replaced), else ``None``
    note: str | None = None
    #: why the command cannot be done as said ("I can't pour into the table: …")
    refused: str | None = None
    #: kind ``no``: the primitive a negated command names ("don't pour …": ``pour``)
    negated: str | None = None
    #: kind ``no``: the request is called off ("never mind", "forget it")
    cancel: bool = False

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
        if self.refused is not None:
            out["refused"] = self.refused
        if self.negated is not None:
            out["negated"] = self.negated
        if self.cancel:
            out["cancel"] = True
        if self.note is not None:
            out["note"] = self.note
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
        refused=match.refused,
        negated=match.negated,
        cancel=match.cancel,
    )


def parse_utterance(
    matcher: CommandMatcher,
    utterance: Utterance | str,
    scene: SceneGraph,
    intent: IntentSnapshot | None = None,
) -> ParseResult:
    """Match one utterance against ``scene`` with what gaze says (nothing by default).

    Text over :data:`~glance_say_bt.dialogue.matcher.MAX_UTTERANCE_CHARS` is not matched:
    the record is ``unknown``, asks for fewer words, and its ``note`` states the cap.
    Lone surrogates in the text (bytes that were not UTF-8, smuggled in by Python's
    ``surrogateescape``) are replaced by U+FFFD before matching, and the record's ``note``
    says so: they cannot be written as UTF-8 or valid JSON. A command whose named objects
    cannot take their part is refused with the reason
    (:func:`~glance_say_bt.dialogue.refusal.refuse_infeasible`, over the matcher's
    ``registry``)."""
    text = utterance if isinstance(utterance, str) else utterance.text
    too_long = utterance_problem(text)
    if too_long is not None:
        return replace(from_match(too_long_match(text)), note=too_long)
    cleaned = clean_text(text)
    note = None
    if cleaned != text:
        bad = cleaned.count("\ufffd") - text.count("\ufffd")
        note = (f"the text is not valid UTF-8: {bad} undecodable byte(s) or broken "
                "character(s) read as U+FFFD")
        utterance = cleaned if isinstance(utterance, str) else replace(utterance, text=cleaned)
    match = matcher.match(utterance, scene, intent or IntentSnapshot())
    match = refuse_by_matcher(match, scene, matcher)  # "pour it onto the table"
    result = from_match(match)
    return result if note is None else replace(result, note=note)
