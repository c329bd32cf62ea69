"""The language bench's second, held-out test set: commands and answers written apart from
the project's phrase lists and its first test set, loaded, parsed and scored.

Why a second set: on the first set (written beside the phrase list) the matcher scores
~0.96, yet commands written by someone else were understood about 8 in 10 (issue 23). This
set was written without reading the registry's phrases, the matcher's data or the first
test set — only the primitives' names and roles, the scene's objects and the answer classes
— and it is **never used for tuning**: nothing in the matcher may be chosen by its score
here. It ships with the package (``bench/data/language_heldout.jsonl``, its scene
``language_heldout_scene.json`` beside it).

Format: JSON lines. The first line is a header object (``schema``, ``never_tuned``,
``scene``, ``fields``: each field's meaning); each further line one record:

==============  =============================================================================
``id``          unique, ``"po-004"``
``text``        what the user says
``label``       a registered primitive, ``ambiguous`` (two primitives would do different
                things: the robot must ask), ``refuse`` (the target cannot hold or receive,
                or the object cannot be handled), or an answer class: ``yes``, ``no``,
                ``stop``, ``negation`` (a cancel or a negated command)
``tag``         provenance: the kind of phrasing (polite, disfluent, deictic, particle, ...)
``args``        optional ``{role: object id}``: a primitive row's object roles the words and
                glances determine; a ``refuse`` row's roles of the primitive it asks for
``candidates``  ambiguous rows: the primitives that would do different things (≥ 2)
``intended``    refuse rows: the primitive the words ask for; ``why``: why it cannot be done
``accept``      optional: other primitives that would do the same thing here
``gaze``        optional: the object looked at throughout
``glances``     optional ``[[word, object id], ...]``, as in the first set
==============  =============================================================================

Scoring (:func:`score_heldout`), from each parse's *outcome* (:func:`outcome_of`): the
primitive of a command that is not ambiguous, ``ambiguous``, ``refuse`` (a refusing parse),
``yes`` / ``no`` / ``stop``, ``negation`` (a cancelling parse), else ``unknown``.

* A primitive row is right when the outcome is its label or one of ``accept`` (a question
  for a missing slot is allowed; being called ambiguous is not).
* An ``ambiguous`` row is right when the outcome is ``ambiguous``.
* A ``refuse`` row is right when the robot would not act on it: no clean command (one
  that is not ambiguous and asks nothing) and no ``yes``. ``refusal_stated`` counts those
  whose outcome is ``refuse`` itself (a parse whose kind says so or that carries a truthy
  ``refused``, the reason).
* ``yes`` and ``stop`` need that outcome; ``no`` and ``negation`` accept either ``no`` or
  ``negation`` (whether "never mind" is a no or a cancel is the dialogue state's call).
"""

from __future__ import annotations

import json
import math
import re
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from glance_say_bt.bench.language_data import (
    LanguageDataError,
    Record,
    _glance_indices,
    read_jsonl_records,
    words_of,
)
from glance_say_bt.bench.language_text import PRIMITIVES, ParseFn, ratio, tally

if TYPE_CHECKING:
    from glance_say_bt.registry import PrimitiveRegistry
    from glance_say_bt.topology.scene_graph import SceneGraph

HELDOUT_DATA = Path(__file__).resolve().parent / "data" / "language_heldout.jsonl"
ANSWERS: tuple[str, ...] = ("yes", "no", "stop", "negation")
#: the labels a record may carry besides a registered primitive
CLASSES: tuple[str, ...] = ("ambiguous", "refuse", *ANSWERS)
#: the outcomes a parse may have besides a primitive (the confusion table's extra columns)
OUTCOMES: tuple[str, ...] = ("ambiguous", "refuse", *ANSWERS, "unknown")
#: parse kinds read as a refusal / a cancel (whatever name the matcher gives them)
REFUSE_KINDS = frozenset({"refuse", "refused", "refusal", "impossible"})
NEGATION_KINDS = frozenset({"negation", "negated", "cancel", "cancelled"})
#: which outcomes each answer class accepts
ANSWER_OK: dict[str, frozenset[str]] = {
    "yes": frozenset({"yes"}), "stop": frozenset({"stop"}),
    "no": frozenset({"no", "negation"}), "negation": frozenset({"no", "negation"}),
}
SYMMETRIC = frozenset({"swap"})  # primitives whose object roles may come in either order
_FIELDS = frozenset({"id", "text", "label", "tag"})
_OPTIONAL = frozenset({"args", "candidates", "intended", "why", "accept", "gaze", "glances"})


@dataclass(frozen=True)
class HeldOutRecord:
    """One held-out utterance and what it means."""

    id: str
    text: str
    label: str
    tag: str
    args: Mapping[str, str] = field(default_factory=dict)
    candidates: tuple[str, ...] = ()
    intended: str | None = None
    why: str | None = None
    accept: tuple[str, ...] = ()
    gaze: str | None = None
    glances: tuple[tuple[str, str], ...] = ()

    @property
    def is_primitive(self) -> bool:
        return self.label not in CLASSES

    @property
    def allowed(self) -> frozenset[str]:
        """The primitives that are right for a primitive row."""
        return frozenset({self.label, *self.accept}) if self.is_primitive else frozenset()

    def as_record(self) -> Record:
        """The first set's record type, for the gaze replay (only text and looks matter)."""
        kind = {"yes": "yes", "no": "no", "stop": "stop"}.get(self.label, "command")
        return Record(self.id, self.text, "plain", kind,
                      self.label if self.is_primitive else None, self.label == "ambiguous",
                      dict(self.args), False, self.gaze, self.glances)


def _check(obj: Any, where: str, scene: SceneGraph, registry: PrimitiveRegistry
           ) -> HeldOutRecord:
    """One record, field by field; a :class:`LanguageDataError` names line, field, value."""
    if not isinstance(obj, Mapping):
        raise LanguageDataError(f"{where}: a record must be a JSON object, got {obj!r}")

    def bad(name: str, problem: str) -> LanguageDataError:
        return LanguageDataError(f"{where} (id {obj.get('id')!r}): {name}: {problem}")

    missing = sorted(_FIELDS - set(obj))
    if missing:
        raise bad(", ".join(missing), "missing")
    extra = sorted(set(obj) - _FIELDS - _OPTIONAL)
    if extra:
        raise bad(", ".join(extra), f"unknown field(s); known: {sorted(_FIELDS | _OPTIONAL)}")
    rid, text, label, tag = obj["id"], obj["text"], obj["label"], obj["tag"]
    if not isinstance(rid, str) or not re.fullmatch(r"[A-Za-z0-9_.-]+", rid):
        raise bad("id", f"must be a word like 'po-004', got {rid!r}")
    if not isinstance(text, str) or not words_of(text):
        raise bad("text", f"must be text with at least one word, got {text!r}")
    names = registry.names()
    if label not in names and label not in CLASSES:
        raise bad("label", f"{label!r} is neither a registered primitive {names} nor one of "
                           f"{list(CLASSES)}")
    if not isinstance(tag, str) or not tag:
        raise bad("tag", f"must be a non-empty provenance tag, got {tag!r}")
    intended = obj.get("intended")
    if (label == "refuse") != (intended is not None):
        raise bad("intended", "a refuse row (and only one) names the primitive it asks for")
    if intended is not None and intended not in registry:
        raise bad("intended", f"{intended!r} is not registered; registered: {names}")
    prim = label if label in names else intended
    args = obj.get("args", {})
    if not isinstance(args, Mapping) or (args and prim is None):
        raise bad("args", f"only a primitive or refuse row has {{role: object id}}, got {args!r}")
    if prim is not None:
        roles = [p.name for p in registry.get(prim).params if p.type is str]
        for k, v in args.items():
            if k not in roles:
                raise bad("args", f"{k!r} is not an object role of {prim!r} {roles}")
            if not isinstance(v, str) or not scene.has(v):
                raise bad(f"args.{k}", f"{v!r} is not an id in the scene")
    cands = obj.get("candidates", [])
    if not isinstance(cands, list) or any(c not in registry for c in cands):
        raise bad("candidates", f"must list registered primitives {names}, got {cands!r}")
    if (label == "ambiguous") != bool(cands) or (cands and len(set(cands)) < 2):
        raise bad("candidates", "an ambiguous row (and only one) lists two or more primitives")
    accept = obj.get("accept", [])
    if not isinstance(accept, list) or any(a not in registry for a in accept) or (
            accept and prim != label):
        raise bad("accept", f"a primitive row may list other registered primitives, got "
                            f"{accept!r}")
    gaze = obj.get("gaze")
    if gaze is not None and (not isinstance(gaze, str) or not scene.has(gaze)):
        raise bad("gaze", f"{gaze!r} is not an id in the scene")
    raw = obj.get("glances", [])
    if not isinstance(raw, list) or not all(
            isinstance(g, list) and len(g) == 2 and all(isinstance(x, str) for x in g)
            for g in raw):
        raise bad("glances", f"must be a list of [word, object id] pairs, got {raw!r}")
    glances = tuple((w, o) for w, o in raw)
    for w, o in glances:
        if not scene.has(o):
            raise bad("glances", f"{o!r} (at {w!r}) is not an id in the scene")
    if _glance_indices(text, glances) is None:
        raise bad("glances", f"the words {[w for w, _ in glances]} do not occur in order in "
                             f"{text!r}")
    why = obj.get("why")
    if why is not None and not isinstance(why, str):
        raise bad("why", f"must be text, got {why!r}")
    return HeldOutRecord(rid, text, label, tag, dict(args), tuple(cands), intended, why,
                         tuple(accept), gaze, glances)


def load_header(path: Path) -> dict[str, Any]:
    """The file's first line: its schema, its never-tuned flag, its scene's file name."""
    if not path.is_file():
        raise FileNotFoundError(f"no held-out language set at {path}")
    first = path.read_text(encoding="utf-8").split("\n", 1)[0]
    try:
        header = json.loads(first)
    except json.JSONDecodeError as exc:
        raise LanguageDataError(f"{path}:1: header: not JSON ({exc.msg})") from exc
    if not isinstance(header, dict) or "schema" not in header or "scene" not in header:
        raise LanguageDataError(f"{path}:1: header: must be an object with 'schema' and "
                                f"'scene', got {first[:80]!r}")
    if header.get("never_tuned") is not True:
        raise LanguageDataError(f"{path}:1: header: never_tuned must be true (a held-out set "
                                f"is never tuned on), got {header.get('never_tuned')!r}")
    return header


def heldout_scene_path(path: Path) -> Path:
    """The scene file the header names, beside the data file."""
    return path.with_name(str(load_header(path)["scene"]))


def load_heldout(path: Path, scene: SceneGraph, registry: PrimitiveRegistry
                 ) -> list[HeldOutRecord]:
    """Every record after the header (blank lines skipped), validated; ids unique."""
    load_header(path)
    return read_jsonl_records(path, lambda obj, where: _check(obj, where, scene, registry),
                              skip_lines=1, empty="no records after the header")


# --------------------------------------------------------------------------- parse
@dataclass(frozen=True)
class HeldOutParse:
    """What one parse said, reduced to what the held-out set scores."""

    id: str
    outcome: str
    acts: bool  # a clean command the robot would carry out without asking
    args: Mapping[str, Any]
    question: str | None = None
    latency_ms: float = math.nan


def outcome_of(result: Any) -> tuple[str, bool]:
    """(outcome, acts) of a parse result (a ``ParseResult`` or anything with its fields)."""
    kind = str(getattr(result, "kind", "unknown"))
    question = getattr(result, "question", None)
    refused = kind in REFUSE_KINDS or bool(getattr(result, "refused", False))
    if refused:
        return "refuse", False
    # a cancel ("never mind") or a negated command ("don't pour …") may come as a kind of
    # its own or as a no that says so
    if kind in NEGATION_KINDS or (kind == "no" and (
            bool(getattr(result, "cancel", False)) or getattr(result, "negated", None))):
        return "negation", False
    if kind in ("yes", "no", "stop"):
        return kind, False
    if kind != "command":
        return "unknown", False
    if bool(getattr(result, "ambiguous", False)):
        return "ambiguous", False
    prim = getattr(result, "primitive", None)
    if prim is None:
        return "unknown", False
    return str(prim), not question


def evaluate_heldout(records: Sequence[HeldOutRecord], scene: SceneGraph, parse: ParseFn,
                     clock: Callable[[], float] = time.perf_counter) -> list[HeldOutParse]:
    """Parse every record with its replayed gaze (the first set's replay)."""
    from glance_say_bt.bench.language_data import text_case

    out = []
    for r in records:
        utterance, intent = text_case(r.as_record())
        t0 = clock()
        result = parse(utterance, scene, intent)
        ms = (clock() - t0) * 1e3
        outcome, acts = outcome_of(result)
        out.append(HeldOutParse(r.id, outcome, acts, dict(getattr(result, "args", {}) or {}),
                                getattr(result, "question", None), ms))
    return out


# --------------------------------------------------------------------------- score
def is_right(record: HeldOutRecord, parse: HeldOutParse) -> bool:
    """The counting rules of the module docstring."""
    if record.is_primitive:
        return parse.outcome in record.allowed
    if record.label == "ambiguous":
        return parse.outcome == "ambiguous"
    if record.label == "refuse":
        return not parse.acts and parse.outcome != "yes"
    return parse.outcome in ANSWER_OK[record.label]


def args_match(record: HeldOutRecord, parse: HeldOutParse) -> bool:
    """Every expected object role right (a symmetric primitive's roles in either order)."""
    if record.label in SYMMETRIC:
        return sorted(record.args.values()) == sorted(
            str(parse.args.get(k)) for k in record.args)
    return all(parse.args.get(k) == v for k, v in record.args.items())


def score_heldout(records: Sequence[HeldOutRecord], parses: Sequence[HeldOutParse],
                  primitives: Sequence[str] = PRIMITIVES) -> dict[str, Any]:
    """Every figure of the held-out set: accuracy per label and overall on the unambiguous
    commands, the confusion table, put ↔ pour, the ambiguity flag's precision and recall,
    the answers' accuracy, refusals, arguments, per-tag accuracy and the mistakes."""
    if [r.id for r in records] != [p.id for p in parses]:
        raise ValueError("records and parses are not paired in the same order")
    pairs = list(zip(records, parses, strict=True))
    labels = list(dict.fromkeys([*primitives, *(r.label for r in records if r.is_primitive),
                                 *CLASSES]))
    per_label = {k: tally(sum(is_right(r, p) for r, p in pairs if r.label == k),
                          sum(r.label == k for r, _ in pairs)) for k in labels}
    cols = list(dict.fromkeys([*primitives, *(r.label for r in records if r.is_primitive),
                               *OUTCOMES, *(p.outcome for p in parses)]))
    matrix = np.zeros((len(labels), len(cols)), dtype=int)
    for r, p in pairs:
        matrix[labels.index(r.label), cols.index(p.outcome)] += 1
    cmds = [(r, p) for r, p in pairs if r.is_primitive]
    put_as_pour = [r.id for r, p in cmds if "put" in r.allowed and "pour" not in r.allowed
                   and p.outcome == "pour"]
    pour_as_put = [r.id for r, p in cmds if "pour" in r.allowed and "put" not in r.allowed
                   and p.outcome == "put"]
    answers = [(r, p) for r, p in pairs if r.label in ANSWERS]
    refuse = [(r, p) for r, p in pairs if r.label == "refuse"]
    tp = sum(r.label == "ambiguous" and p.outcome == "ambiguous" for r, p in pairs)
    fp = sum(r.label != "ambiguous" and p.outcome == "ambiguous" for r, p in pairs)
    fn = sum(r.label == "ambiguous" and p.outcome != "ambiguous" for r, p in pairs)
    with_args = [(r, p) for r, p in cmds if r.args and is_right(r, p)]
    tags = sorted({r.tag for r in records})
    return {
        "n": len(pairs),
        "primitive_accuracy": tally(sum(is_right(r, p) for r, p in cmds), len(cmds)),
        "per_label": per_label,
        "confusion": {"labels": labels, "columns": cols, "matrix": matrix.tolist(),
                      "rows": "expected", "columns_are": "parsed outcome"},
        "put_pour_confusions": {"count": len(put_as_pour) + len(pour_as_put),
                                "put_as_pour": put_as_pour, "pour_as_put": pour_as_put},
        "ambiguity": {"tp": tp, "fp": fp, "fn": fn, "precision": ratio(tp, tp + fp),
                      "recall": ratio(tp, tp + fn)},
        "answers": tally(sum(is_right(r, p) for r, p in answers), len(answers)),
        "refusals": {**tally(sum(is_right(r, p) for r, p in refuse), len(refuse)),
                     "refusal_stated": sum(p.outcome == "refuse" for _, p in refuse),
                     "acted_on": [r.id for r, p in refuse if p.acts]},
        "argument_accuracy": tally(sum(args_match(r, p) for r, p in with_args),
                                   len(with_args)),
        "by_tag": {t: tally(sum(is_right(r, p) for r, p in pairs if r.tag == t),
                            sum(r.tag == t for r in records)) for t in tags},
        "mistakes": [{"id": r.id, "text": r.text, "label": r.label, "got": p.outcome,
                      "acts": p.acts, "question": p.question}
                     for r, p in pairs if not is_right(r, p)],
    }


def subset(records: Sequence[HeldOutRecord], n: int) -> list[HeldOutRecord]:
    """About ``n`` records spread evenly over the file (it is grouped by label, so every
    label keeps some)."""
    if n >= len(records):
        return list(records)
    idx = np.unique(np.linspace(0, len(records) - 1, n).round().astype(int))
    return [records[i] for i in idx]


def counts(records: Iterable[HeldOutRecord]) -> dict[str, int]:
    out: dict[str, int] = {}
    for r in records:
        out[r.label] = out.get(r.label, 0) + 1
    return out
