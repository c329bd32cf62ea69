"""``glance-say bench language``: does the command understanding pick the right primitive
(never put for pour), flag what is unclear, and hear speech well enough, fast enough?

Text part. Every utterance of a hand-written test set (``tests/data/language_commands.jsonl``,
the scene it refers to in ``tests/data/language_scene.json``) goes through
:func:`glance_say_bt.dialogue.parse.parse_utterance` with the
:class:`~glance_say_bt.dialogue.embedding.EmbeddingCommandMatcher` the tree uses, with its
gaze replayed: the words get synthetic times (word *i* spans ``[T0 + 0.35 i, T0 + 0.35 i +
0.3]`` s, ``T0`` = 10 s) and an :class:`~glance_say_bt.dialogue.history.IntentHistory` is
recorded at 10 Hz — plus one record at each glance's first instant, as a tracker reports a
change when it happens — with confidence 1.0 on the looked-at object (nothing recorded
as looked at while the user looks at nothing). Scored: primitive accuracy on the
unambiguous commands (per primitive and overall), the confusion matrix with put ↔ pour
called out, kind accuracy, precision and recall of the ambiguity flag and of asking a
question, argument accuracy, and the parse latency per utterance after the model is loaded.

Speech part. The ``speech`` subset is rendered with espeak-ng in several voices and speeds
into a temporary directory (never kept), read back as WAV, decoded by each available
recogniser (pocketsphinx with the grammar generated from the registry and the scene's
vocabulary; Whisper when its extra is installed, on the first two voices only, see
:data:`MAX_VOICES`), and scored by word error rate, real-time factor (decode time / audio
duration) and the primitive accuracy of parsing what was heard (glances moved onto the
recognised words' times). ``--quick``: about 40 text utterances and 8 renderings in one voice.

Held-out set. A second set of commands and answers written apart from the phrase lists and
from this first set, never tuned on (:mod:`~glance_say_bt.bench.language_heldout`, shipped as
``bench/data/language_heldout.jsonl`` with its scene), is parsed the same way and reported
beside the first: accuracy per set, a confusion table per primitive, the ambiguity flag's
precision and recall, the yes / no / stop / negation accuracy, refusals of impossible
targets and the put ↔ pour count. ``--quick`` runs about 60 of its records.

Test-set format, one JSON object per line:

=============  ==================================================================================
``id``         unique, ``"pour-007"``
``text``       what the user says
``category``   plain, synonym, polite, deictic, colour, incomplete, conflict, unknown_object,
               ambiguous, out_of_scope, yes, no, stop
``kind``       ``"command"``, ``"yes"``, ``"no"``, ``"stop"`` or ``"unknown"`` (out of scope,
               gibberish)
``primitive``  the registered primitive meant, or null (ambiguous, yes/no/stop, unknown)
``ambiguous``  true only when *which primitive* is unclear ("transfer the cup to the bowl");
               ``candidates`` (optional) lists the plausible ones
``args``       ``{param: object id}``: the object parameters the words and glances determine
               (checked as a subset of what the parse returns)
``asks``       the parse must carry a clarifying question: ambiguous, a slot missing, a name
               that disagrees with the glance, an object not in the scene, or two objects that
               fit a name with no glance to choose
``gaze``       optional: the object looked at throughout
``glances``    optional ``[[word, object id], ...]``: from that word's start (the words matched
               in order) until the next listed one the user looks at the object; overrides
               ``gaze`` from then on
``speech``     optional, true: in the subset rendered for the speech part (short lines of words
               the command grammar contains)
=============  ==================================================================================

Counting rules. *Unambiguous commands* are the records of kind command that are not
ambiguous (they include those that must ask for a slot); one is right when the parse names
its primitive and does not call it ambiguous. A parse *asks* when it is a command carrying
a question ("I did not understand" answers to out-of-scope lines are not clarifications).

Layout, one job per module: :mod:`~glance_say_bt.bench.language_data` (the test set, its
checks and the gaze replay), :mod:`~glance_say_bt.bench.language_text` (predictions and the
text figures), :mod:`~glance_say_bt.bench.language_speech` (the speech half) and
:mod:`~glance_say_bt.bench.language_report` (targets, tables, figures); this module runs them
and holds the CLI, and re-exports their public names.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Iterable, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from rich.console import Console

from glance_say_bt.bench.language_data import (
    CATEGORIES,
    DATA_DIR,
    DEFAULT_DATA,
    KINDS,
    SCENE_NAME,
    T0_S,
    WORD_S,
    WORD_STEP_S,
    LanguageDataError,
    Record,
    default_registry,
    load_records,
    load_scene,
    looks,
    norm_word,
    parse_record,
    replay_history,
    synthetic_words,
    text_case,
    words_of,
)
from glance_say_bt.bench.language_heldout import (
    HELDOUT_DATA,
    HeldOutRecord,
    evaluate_heldout,
    heldout_scene_path,
    load_heldout,
    score_heldout,
)
from glance_say_bt.bench.language_heldout import counts as heldout_counts
from glance_say_bt.bench.language_heldout import subset as heldout_subset
from glance_say_bt.bench.language_report import (
    TARGETS,
    confusion_table,
    heldout_mistakes,
    plot,
    print_mistakes,
    speech_table,
    tables,
    targets_met,
)
from glance_say_bt.bench.language_speech import (
    RECOGNIZERS,
    VOICES,
    RecognizerRun,
    Voice,
    evaluate_speech,
    speech_case,
    summarise_speech,
)
from glance_say_bt.bench.language_text import (
    OUTCOMES,
    PRIMITIVES,
    ParseFn,
    Prediction,
    args_right,
    evaluate_text,
    frame_of,
    is_held_out,
    latency_stats,
    mistake,
    phrase_frames,
    prediction_of,
    primitive_right,
    score,
    tally,
    wrong_fields,
)
from glance_say_bt.harness.results import machine_info, write_json

if TYPE_CHECKING:
    from glance_say_bt.dialogue.history import IntentSnapshot
    from glance_say_bt.dialogue.io import Utterance
    from glance_say_bt.registry import PrimitiveRegistry
    from glance_say_bt.topology.scene_graph import SceneGraph

DEFAULT_OUT = Path("results")

QUICK_TEXT, QUICK_SPEECH = 40, 8  # utterances in --quick
QUICK_HELDOUT = 60  # held-out records in --quick
COLD_PARSE_TEXT = "pour the cup into the bowl"  # what the cold-start parse is timed on


# --------------------------------------------------------------------------- the run
def _subset(records: Sequence[Record], n: int) -> list[Record]:
    """About ``n`` records spread evenly over the file (every category gets some)."""
    if n >= len(records):
        return list(records)
    idx = np.unique(np.linspace(0, len(records) - 1, n).round().astype(int))
    return [records[i] for i in idx]


def _load_parser(registry: PrimitiveRegistry) -> tuple[ParseFn, float, str, dict[str, Any]]:
    """The embedding matcher's parse, its load seconds (weights + phrasings), its name and
    what the start-up cost: the backend, the weights' load, whether the phrasings'
    embeddings came from the disk cache and how long they took, and the wall time of
    ``glance-say parse COLD_PARSE_TEXT`` in a fresh Python process (interpreter, imports,
    scene, model and parse: what a user waits for)."""
    from glance_say_bt.dialogue import embedding
    from glance_say_bt.dialogue.parse import parse_utterance

    t0 = time.perf_counter()
    model = embedding.load_sentence_model()
    t1 = time.perf_counter()
    cached = embedding.examples_cached(model, embedding.matcher_examples(registry)[1])
    t2 = time.perf_counter()
    matcher = embedding.EmbeddingCommandMatcher(registry, model=model)
    t3 = time.perf_counter()

    def parse(utterance: Utterance, scene: SceneGraph, intent: IntentSnapshot) -> Any:
        return parse_utterance(matcher, utterance, scene, intent)

    cold_s, cold_error = _cold_parse()
    started = {
        "backend": str(getattr(model, "backend", "torch")), "weights_load_s": t1 - t0,
        "phrase_cache": {None: "off", True: "hit", False: "miss"}[cached],
        "phrases_s": t3 - t2, "cold_parse_text": COLD_PARSE_TEXT,
        "cold_parse_s": cold_s, "cold_parse_error": cold_error,
    }
    return parse, (t1 - t0) + (t3 - t2), type(matcher).__name__, started


def _cold_parse(timeout_s: float = 120.0) -> tuple[float | None, str | None]:
    """(wall seconds, None) of one ``glance-say parse`` in a fresh process, or (None, why)."""
    import subprocess
    import sys
    import tempfile

    code = ("import sys\nfrom glance_say_bt.cli import main\n"
            "sys.exit(main(['parse', '--json', sys.argv[1]]))\n")
    # run outside any checkout: a repository root on sys.path could shadow the install
    with tempfile.TemporaryDirectory(prefix="glance-say-cold-") as cwd:
        t0 = time.perf_counter()
        try:
            done = subprocess.run([sys.executable, "-c", code, COLD_PARSE_TEXT], cwd=cwd,
                                  capture_output=True, text=True, timeout=timeout_s)
        except (OSError, subprocess.TimeoutExpired) as exc:
            return None, f"{type(exc).__name__}: {exc}"
        wall_s = time.perf_counter() - t0
    if done.returncode != 0:
        return None, f"exit {done.returncode}: {done.stderr.strip()[-300:]}"
    return wall_s, None


def run(
    *,
    quick: bool,
    out: Path | None,
    data: Path | None,
    speech: bool = True,
    console: Console,
    recognizers: Sequence[str] = RECOGNIZERS,
    scene_path: Path | None = None,
    parser: tuple[ParseFn, float, str] | None = None,
    heldout: Path | Literal["auto"] | None = "auto",
    registry: PrimitiveRegistry | None = None,
) -> dict[str, Any]:
    """The whole benchmark: print its tables, write ``out/language.json`` and the PNGs
    (``out`` None: nothing written). ``parser``: (parse function, load seconds, name) in
    place of the embedding matcher (tests). ``heldout``: the held-out set's file, None to
    skip it; ``"auto"``: the packaged one, unless ``parser`` is given (a test's parser
    answers for its own records only). ``registry``: the primitives understood (default:
    :func:`default_registry`; ``bench language --plugin`` adds a designer's)."""
    for name in recognizers:
        if name not in RECOGNIZERS:
            raise ValueError(f"unknown recogniser {name!r}; known: {list(RECOGNIZERS)}")
    data = Path(data) if data is not None else DEFAULT_DATA
    scene_file = Path(scene_path) if scene_path is not None else data.with_name(SCENE_NAME)
    if not data.is_file():
        raise FileNotFoundError(f"no language test set at {data} (pass --data FILE)")
    wall0 = time.perf_counter()
    scene = load_scene(scene_file)
    registry = registry if registry is not None else default_registry()
    records = load_records(data, scene, registry)
    text_records = _subset(records, QUICK_TEXT) if quick else records
    if heldout == "auto":
        heldout = HELDOUT_DATA if parser is None else None
    # checked before the model loads: a bad file fails at once
    second = _load_heldout_set(Path(heldout), registry) if heldout is not None else None
    if parser is None:
        parse, load_s, matcher_name, started = _load_parser(registry)
    else:  # a parser passed in (tests) has no sentence model to time
        (parse, load_s, matcher_name), started = parser, None
    warm = text_case(text_records[0])
    parse(warm[0], scene, warm[1])  # first call builds caches; latency is per call after
    preds = evaluate_text(text_records, scene, parse)
    frames = phrase_frames(registry)
    unseen = {r.id for r in text_records if frame_of(r.text, scene) not in frames}
    result: dict[str, Any] = {
        "benchmark": "language",
        "quick": quick,
        "data": str(data),
        "scene": str(scene_file),
        "matcher": matcher_name,
        "records": len(records),
        "records_run": len(text_records),
        "counts": {"by_category": _counts(r.category for r in records),
                   "by_kind": _counts(r.kind for r in records),
                   "by_primitive": _counts(r.primitive for r in records if r.primitive),
                   "speech": sum(r.speech for r in records)},
        "model_load_s": load_s,
        "startup": started,
        "latency_ms": latency_stats([p.latency_ms for p in preds]),
        **score(text_records, preds, unseen=unseen),
        "predictions": [asdict(p) for p in preds],
    }
    result.update(_first_set_extras(text_records, preds))
    if second is not None:
        result["heldout_set"] = _run_heldout(*second, parse, quick)
    if speech:
        spoken = [r for r in records if r.speech]
        spoken = _subset(spoken, QUICK_SPEECH) if quick else spoken
        voices = VOICES[:1] if quick else VOICES
        console.print(f"speech: rendering {len(spoken)} utterances x {len(voices)} voice(s) "
                      "with espeak-ng ...")
        result["speech"] = evaluate_speech(spoken, scene, registry, parse,
                                           recognizers=recognizers, voices=voices,
                                           console=console)
    else:
        result["speech"] = {"available": False, "reason": "skipped (--no-speech)",
                            "recognizers": {}}
    result["targets"] = TARGETS
    result["targets_met"] = targets_met(result)
    result["wall_s"] = time.perf_counter() - wall0
    result["machine"] = {**machine_info(), **_torch_threads()}
    for t in tables(result):
        t.render(console)
    print_mistakes(result, console)
    heldout_mistakes(result, console)
    met = result["targets_met"]
    console.print("targets: " + ", ".join(
        f"{k} {'[green]met[/]' if v else ('[red]missed[/]' if v is False else 'n/a')}"
        for k, v in met.items()))
    console.print(f"{len(text_records)} text utterances, {result['wall_s']:.0f} s in all")
    if out is not None:
        json_path = write_json(Path(out), "language", result)
        pngs = plot(result, Path(out))
        console.print(f"wrote {json_path} and {', '.join(str(p) for p in pngs)}")
    return result


def _first_set_extras(records: Sequence[Record], preds: Sequence[Prediction]
                      ) -> dict[str, Any]:
    """The first set's even-id half scored apart, and its yes / no / stop accuracy."""
    out: dict[str, Any] = {}
    # the matcher's phrasings and thresholds were tuned on the odd-numbered records only;
    # the even-numbered half is scored apart as the held-out figure
    held = [(r, p) for r, p in zip(records, preds, strict=True) if is_held_out(r.id)]
    if held:
        hs = score([r for r, _ in held], [p for _, p in held])
        out["held_out"] = {
            "rule": "records whose id ends in an even number (never used for tuning)",
            "n": len(held),
            "primitive_accuracy": hs["primitive_accuracy"]["overall"],
            "put_pour_confusions": hs["put_pour_confusions"]["count"],
            "ambiguity": hs["ambiguity"],
        }
    answers = [(r, p) for r, p in zip(records, preds, strict=True)
               if r.kind in ("yes", "no", "stop")]
    out["answers"] = tally(sum(r.kind == p.kind for r, p in answers), len(answers))
    return out


def _load_heldout_set(path: Path, registry: PrimitiveRegistry
                      ) -> tuple[Path, Path, SceneGraph, list[HeldOutRecord]]:
    """The held-out file, its scene's file, the scene and the checked records."""
    scene_file = heldout_scene_path(path)
    if not scene_file.is_file():
        raise FileNotFoundError(f"{path}: its header names the scene {scene_file.name!r}, "
                                f"which is not beside it")
    scene = load_scene(scene_file)
    return path, scene_file, scene, load_heldout(path, scene, registry)


def _run_heldout(path: Path, scene_file: Path, scene: SceneGraph,
                 records: list[HeldOutRecord], parse: ParseFn, quick: bool) -> dict[str, Any]:
    """Parse and score the held-out set (never tuned on) with the same parse."""
    run_on = heldout_subset(records, QUICK_HELDOUT) if quick else records
    parses = evaluate_heldout(run_on, scene, parse)
    return {
        "data": str(path), "scene": str(scene_file), "never_tuned": True,
        "records": len(records), "records_run": len(run_on),
        "counts": heldout_counts(records),
        "latency_ms": latency_stats([p.latency_ms for p in parses]),
        **score_heldout(run_on, parses),
        "predictions": [asdict(p) for p in parses],
    }


def _torch_threads() -> dict[str, int]:
    """The intra-op threads torch ran the sentence model with (its latency depends on it
    when other processes share the cores)."""
    import sys

    torch = sys.modules.get("torch")
    return {"torch_threads": int(torch.get_num_threads())} if torch is not None else {}


def _counts(items: Iterable[Any]) -> dict[str, int]:
    out: dict[str, int] = {}
    for k in items:
        out[str(k)] = out.get(str(k), 0) + 1
    return out


# --------------------------------------------------------------------------- CLI
def _names(text: str) -> list[str]:
    names = [n.strip() for n in text.split(",") if n.strip()]
    bad = [n for n in names if n not in RECOGNIZERS]
    if not names or bad:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated recognisers from {list(RECOGNIZERS)}, got {text!r}")
    return names


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The flags of ``glance-say bench language``; sets ``handler`` to :func:`main`."""
    parser.add_argument("--quick", action="store_true",
                        help=f"CI-sized run: ~{QUICK_TEXT} text utterances, {QUICK_SPEECH} "
                        "speech renderings in one voice")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, metavar="DIR",
                        help=f"where JSON and PNG results go (default: {DEFAULT_OUT}/)")
    parser.add_argument("--data", type=Path, default=None, metavar="FILE",
                        help="the JSON-lines test set (default: tests/data/"
                        "language_commands.jsonl; its scene is language_scene.json beside it)")
    parser.add_argument("--scene", default=None, metavar="NAME|FILE",
                        help="the scene the test set refers to, as parse --scene takes it: a "
                        "packaged sim scene, a scene file, or a scene-graph JSON file "
                        "(default: language_scene.json beside --data)")
    parser.add_argument("--heldout", type=Path, default=HELDOUT_DATA, metavar="FILE",
                        help="the held-out JSON-lines set reported beside the first (default: "
                        "the packaged bench/data/language_heldout.jsonl)")
    parser.add_argument("--no-heldout", action="store_true",
                        help="skip the held-out set")
    parser.add_argument("--no-speech", action="store_true",
                        help="text part only (no espeak-ng rendering, no recognisers)")
    parser.add_argument("--recognizers", type=_names, default=list(RECOGNIZERS),
                        metavar="NAMES",
                        help=f"comma-separated, from {','.join(RECOGNIZERS)} (default: both)")
    parser.set_defaults(handler=main)


def main(args: argparse.Namespace, console: Console) -> int:
    """``glance-say bench language``: run, print, write; 0 when it ran (targets are
    reported, not enforced)."""
    if not args.no_heldout and not Path(args.heldout).is_file():
        raise ValueError(f"--heldout {args.heldout}: no such file")
    run(quick=args.quick, out=args.out, data=args.data, speech=not args.no_speech,
        console=console, recognizers=args.recognizers, scene_path=args.scene,
        heldout=None if args.no_heldout else args.heldout,
        registry=getattr(args, "registry", None))
    return 0


__all__ = [
    "CATEGORIES",
    "COLD_PARSE_TEXT",
    "DATA_DIR",
    "DEFAULT_DATA",
    "DEFAULT_OUT",
    "KINDS",
    "OUTCOMES",
    "PRIMITIVES",
    "QUICK_HELDOUT",
    "QUICK_SPEECH",
    "QUICK_TEXT",
    "RECOGNIZERS",
    "SCENE_NAME",
    "T0_S",
    "TARGETS",
    "VOICES",
    "WORD_S",
    "WORD_STEP_S",
    "LanguageDataError",
    "ParseFn",
    "Prediction",
    "RecognizerRun",
    "Record",
    "Voice",
    "add_arguments",
    "args_right",
    "confusion_table",
    "default_registry",
    "evaluate_speech",
    "evaluate_text",
    "frame_of",
    "is_held_out",
    "latency_stats",
    "load_records",
    "load_scene",
    "looks",
    "main",
    "mistake",
    "norm_word",
    "parse_record",
    "phrase_frames",
    "plot",
    "prediction_of",
    "primitive_right",
    "print_mistakes",
    "replay_history",
    "run",
    "score",
    "speech_case",
    "speech_table",
    "summarise_speech",
    "synthetic_words",
    "tables",
    "targets_met",
    "text_case",
    "words_of",
    "wrong_fields",
]
