"""The language bench's test set: its records, their format checks, the scene they refer
to, and the gaze each record is replayed with.

Why its own module: the text and the speech halves of ``bench language`` read the same
records and replay the same glances (the speech half moved onto the recognised words' times);
the format itself is documented in :mod:`glance_say_bt.bench.language`. ``DATA_DIR`` is the
repository's ``tests/data`` folder, where the shipped test set lives.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from glance_say_bt.dialogue.history import IntentHistory, IntentSnapshot
    from glance_say_bt.dialogue.io import Utterance, Word
    from glance_say_bt.registry import PrimitiveRegistry
    from glance_say_bt.topology.scene_graph import SceneGraph

DATA_DIR = Path(__file__).resolve().parents[2] / "tests" / "data"
DEFAULT_DATA = DATA_DIR / "language_commands.jsonl"
SCENE_NAME = "language_scene.json"  # looked for beside the data file

KINDS: tuple[str, ...] = ("command", "yes", "no", "stop", "unknown")
CATEGORIES: tuple[str, ...] = (
    "plain", "synonym", "polite", "deictic", "colour", "incomplete", "conflict",
    "unknown_object", "ambiguous", "out_of_scope", "yes", "no", "stop",
)
#: categories whose records must ask a question
ASKING_CATEGORIES = frozenset({"incomplete", "conflict", "unknown_object", "ambiguous"})
_FIELDS = frozenset({"id", "text", "category", "kind", "primitive", "ambiguous", "args", "asks"})
_OPTIONAL = frozenset({"gaze", "glances", "speech", "candidates"})

T0_S = 10.0  # when the first word starts (on the gaze clock)
WORD_STEP_S = 0.35  # word i starts at T0 + i * WORD_STEP_S
WORD_S = 0.30  # and lasts this long
GAZE_RATE_HZ = 10.0
GAZE_LEAD_S = 1.0  # the history starts this long before the first word

class LanguageDataError(ValueError):
    """A test-set record that breaks the format; the message names file, line, field, value."""


# --------------------------------------------------------------------------- test set
@dataclass(frozen=True)
class Record:
    """One test utterance and what its parse must say."""

    id: str
    text: str
    category: str
    kind: str
    primitive: str | None
    ambiguous: bool
    args: Mapping[str, str]
    asks: bool
    gaze: str | None = None
    glances: tuple[tuple[str, str], ...] = ()
    speech: bool = False
    candidates: tuple[str, ...] = ()

    @property
    def unambiguous_command(self) -> bool:
        return self.kind == "command" and not self.ambiguous

    @property
    def label(self) -> str:
        """Its row in the confusion matrix."""
        if self.kind == "command":
            return "ambiguous" if self.ambiguous else str(self.primitive)
        return self.kind


def load_scene(path: Path) -> SceneGraph:
    """The test set's scene: a scene-graph JSON file, or, as ``parse --scene`` takes it, a
    packaged sim scene's name or a scene file."""
    from glance_say_bt.topology.scene_graph import SceneGraph

    if not path.is_file() or path.suffix != ".json":
        from glance_say_bt.sim.scene_graphs import load_scene_graph

        return load_scene_graph(path)
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise LanguageDataError(f"{path}: not JSON ({exc})") from exc
    try:
        return SceneGraph.from_dict(data)
    except (ValueError, KeyError) as exc:
        raise LanguageDataError(f"{path}: {exc}") from exc


def words_of(text: str) -> list[str]:
    """The words of ``text`` as spoken (punctuation dropped, apostrophes kept)."""
    return re.findall(r"[A-Za-z0-9]+(?:['’][A-Za-z]+)?", text)


def norm_word(word: str) -> str:
    """A word compared case- and apostrophe-free ("Don't" → "dont")."""
    return re.sub(r"[^a-z0-9]", "", word.lower())


def _glance_indices(text: str, glances: Sequence[tuple[str, str]]) -> list[int] | None:
    """The word index of each glance, matched in order; ``None`` when one is missing."""
    words = [norm_word(w) for w in words_of(text)]
    out: list[int] = []
    start = 0
    for word, _ in glances:
        key = norm_word(word)
        try:
            i = words.index(key, start)
        except ValueError:
            return None
        out.append(i)
        start = i + 1
    return out


def parse_record(
    obj: Any, where: str, scene: SceneGraph, registry: PrimitiveRegistry
) -> Record:
    """One record, checked field by field against the format, the scene and the registry."""

    def bad(field_name: str, problem: str) -> LanguageDataError:
        rid = obj.get("id") if isinstance(obj, Mapping) else None
        who = f" (id {rid!r})" if isinstance(rid, str) else ""
        return LanguageDataError(f"{where}{who}: {field_name}: {problem}")

    if not isinstance(obj, Mapping):
        raise LanguageDataError(f"{where}: a record must be a JSON object, got {obj!r}")
    missing = sorted(_FIELDS - set(obj))
    if missing:
        raise bad(", ".join(missing), "missing")
    extra = sorted(set(obj) - _FIELDS - _OPTIONAL)
    if extra:
        raise bad(", ".join(extra), f"unknown field(s); known: {sorted(_FIELDS | _OPTIONAL)}")
    rid, text = obj["id"], obj["text"]
    if not isinstance(rid, str) or not re.fullmatch(r"[A-Za-z0-9_.-]+", rid):
        raise bad("id", f"must be a non-empty word like 'pour-007', got {rid!r}")
    if not isinstance(text, str) or not words_of(text):
        raise bad("text", f"must be text with at least one word, got {text!r}")
    category, kind, prim = obj["category"], obj["kind"], obj["primitive"]
    if category not in CATEGORIES:
        raise bad("category", f"must be one of {list(CATEGORIES)}, got {category!r}")
    if kind not in KINDS:
        raise bad("kind", f"must be one of {list(KINDS)}, got {kind!r}")
    for key in ("ambiguous", "asks"):
        if not isinstance(obj[key], bool):
            raise bad(key, f"must be true or false, got {obj[key]!r}")
    ambiguous, asks = obj["ambiguous"], obj["asks"]
    names = registry.names()
    if prim is not None and prim not in registry:
        raise bad("primitive", f"{prim!r} is not registered; registered: {names}")
    if kind == "command" and not ambiguous and prim is None:
        raise bad("primitive", "an unambiguous command must name its primitive")
    if (kind != "command" or ambiguous) and prim is not None:
        raise bad("primitive", f"must be null for kind {kind!r} / ambiguous, got {prim!r}")
    if ambiguous and kind != "command":
        raise bad("ambiguous", f"only a command can be ambiguous (kind is {kind!r})")
    if ambiguous and not asks:
        raise bad("asks", "an ambiguous command must ask (Put or pour?)")
    if (category == "ambiguous") != ambiguous:
        raise bad("ambiguous", f"must be true exactly in category 'ambiguous' ({category!r})")
    expected_kind = {"out_of_scope": "unknown", "yes": "yes", "no": "no", "stop": "stop"}
    if expected_kind.get(category, "command") != kind:
        raise bad("kind", f"category {category!r} needs kind "
                          f"{expected_kind.get(category, 'command')!r}, got {kind!r}")
    if category in ASKING_CATEGORIES and not asks:
        raise bad("asks", f"category {category!r} must ask")
    if kind != "command" and asks:
        raise bad("asks", f"a {kind!r} answer asks nothing")
    args = obj["args"]
    if not isinstance(args, Mapping):
        raise bad("args", f"must be an object {{param: object id}}, got {args!r}")
    if args and prim is None:
        raise bad("args", "only a record naming a primitive has arguments")
    if prim is not None:
        slots = [p.name for p in registry.get(prim).params if p.type is str]
        for k, v in args.items():
            if k not in slots:
                raise bad("args", f"{k!r} is not an object parameter of {prim!r} {slots}")
            if not isinstance(v, str) or not scene.has(v):
                raise bad(f"args.{k}", f"{v!r} is not an id in the scene")
    gaze = obj.get("gaze")
    if gaze is not None and (not isinstance(gaze, str) or not scene.has(gaze)):
        raise bad("gaze", f"{gaze!r} is not an id in the scene")
    raw = obj.get("glances", [])
    if not isinstance(raw, list) or not all(
        isinstance(g, list) and len(g) == 2 and all(isinstance(x, str) for x in g) for g in raw
    ):
        raise bad("glances", f"must be a list of [word, object id] pairs, got {raw!r}")
    glances = tuple((w, o) for w, o in raw)
    for w, o in glances:
        if not scene.has(o):
            raise bad("glances", f"{o!r} (at {w!r}) is not an id in the scene")
    if _glance_indices(text, glances) is None:
        raise bad("glances", f"the words {[w for w, _ in glances]} do not occur in order in "
                             f"{text!r}")
    speech = obj.get("speech", False)
    if not isinstance(speech, bool):
        raise bad("speech", f"must be true or false, got {speech!r}")
    cands = obj.get("candidates", [])
    if not isinstance(cands, list) or any(c not in registry for c in cands):
        raise bad("candidates", f"must list registered primitives {names}, got {cands!r}")
    if cands and not ambiguous:
        raise bad("candidates", "only an ambiguous record lists candidates")
    return Record(rid, text, category, kind, prim, ambiguous, dict(args), asks, gaze, glances,
                  speech, tuple(cands))


def load_records(
    path: Path, scene: SceneGraph, registry: PrimitiveRegistry | None = None
) -> list[Record]:
    """Every record of a JSON-lines test set (blank lines skipped), validated; ids unique."""
    registry = registry if registry is not None else default_registry()
    if not path.is_file():
        raise FileNotFoundError(f"no language test set at {path}")
    return read_jsonl_records(path, lambda obj, where: parse_record(obj, where, scene, registry))


def read_jsonl_records(path: Path, parse: Callable[[Any, str], Any], *, skip_lines: int = 0,
                       empty: str = "no records") -> list[Any]:
    """Each line of a JSON-lines file after the first ``skip_lines`` (blank lines skipped)
    as ``parse(obj, "FILE:LINE")`` makes it (a record with an ``id``); ids unique.
    ``LanguageDataError`` naming the line for bad JSON or a repeated id, and ``empty`` when
    no record is left: both test sets read this way, so both say where a fault is."""
    records: list[Any] = []
    seen: dict[str, int] = {}
    lines = path.read_text(encoding="utf-8").splitlines()
    for n, line in enumerate(lines[skip_lines:], start=skip_lines + 1):
        if not line.strip():
            continue
        where = f"{path}:{n}"
        try:
            obj = json.loads(line)
        except json.JSONDecodeError as exc:
            raise LanguageDataError(f"{where}: not JSON ({exc.msg})") from exc
        rec = parse(obj, where)
        if rec.id in seen:
            raise LanguageDataError(f"{where}: id: {rec.id!r} already used on line {seen[rec.id]}")
        seen[rec.id] = n
        records.append(rec)
    if not records:
        raise LanguageDataError(f"{path}: {empty}")
    return records


def default_registry() -> PrimitiveRegistry:
    from glance_say_bt.primitives.library import builtin_registry

    return builtin_registry()


# --------------------------------------------------------------------------- gaze replay
def synthetic_words(text: str, t0_s: float = T0_S) -> tuple[Word, ...]:
    """The words with the bench's synthetic times (see the module docstring)."""
    from glance_say_bt.dialogue.io import Word

    return tuple(Word(w, t0_s + WORD_STEP_S * i, t0_s + WORD_STEP_S * i + WORD_S)
                 for i, w in enumerate(words_of(text)))


def looks(record: Record, word_starts_s: Sequence[float], t0_s: float = T0_S,
          ) -> list[tuple[float, str | None]]:
    """``(from_s, object or None)`` in time order: the gaze, then each glance from the start
    of its word (``word_starts_s[i]``: when the record's word *i* was said)."""
    out: list[tuple[float, str | None]] = [(t0_s - GAZE_LEAD_S, record.gaze)]
    idx = _glance_indices(record.text, record.glances) or []
    for (_, obj), i in zip(record.glances, idx, strict=True):
        out.append((word_starts_s[i], obj))
    return out


def replay_history(
    segments: Sequence[tuple[float, str | None]], t_end_s: float, rate_hz: float = GAZE_RATE_HZ
) -> IntentHistory:
    """An intent history sampled at ``rate_hz`` (and at each change) from the segments'
    start to ``t_end_s``: confidence 1.0 on the looked-at object, empty while none."""
    from glance_say_bt.dialogue.history import IntentHistory

    t_start = segments[0][0]
    n = math.floor((t_end_s - t_start) * rate_hz + 1e-9)
    # exact change instants (a word's own start time): a rounded one could fall just after
    # the word it belongs to, and the word would be looked up in the glance before
    times = sorted({t_start + k / rate_hz for k in range(n + 1)}
                   | {t for t, _ in segments if t <= t_end_s} | {t_end_s})
    history = IntentHistory(horizon_s=max(10.0, t_end_s - t_start + 1.0))
    starts = [t for t, _ in segments]
    for t in times:
        k = int(np.searchsorted(starts, t + 1e-12, side="right")) - 1
        obj = segments[max(k, 0)][1]
        history.record(t, {obj: 1.0} if obj else {}, (obj,) if obj else ())
    return history


def text_case(record: Record) -> tuple[Utterance, IntentSnapshot]:
    """The utterance with synthetic word times and the intent snapshot it is heard with."""
    from glance_say_bt.dialogue.io import Utterance

    words = synthetic_words(record.text)
    t_end = words[-1].end_s
    history = replay_history(looks(record, [w.start_s for w in words]), t_end)
    return Utterance(record.text, t_end, words), history.at(t_end)
