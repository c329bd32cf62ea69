"""``glance-say parse`` and ``glance-say listen``: the language path from the command line.

Each ``add_*`` function adds a parser with ``handler(args, console) -> int`` as its default;
:func:`add_parsers` adds both, so :mod:`glance_say_bt.cli` wires the group with one call.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any

from rich.console import Console

from glance_say_bt.cli.common import print_verbatim
from glance_say_bt.cli.plugins import add_plugin_option, plugin_registry
from glance_say_bt.dialogue.history import IntentSnapshot
from glance_say_bt.dialogue.matcher import (
    CommandMatcher,
    KeywordCommandMatcher,
    utterance_problem,
)
from glance_say_bt.dialogue.parse import ParseResult, clean_text, parse_utterance
from glance_say_bt.sim.scene_graphs import load_scene_graph
from glance_say_bt.topology.scene_graph import SceneGraph

DEFAULT_SCENE = "demo"

__all__ = ["DEFAULT_SCENE", "add_parsers", "build_matcher", "load_scene_graph"]


def build_matcher(kind: str, plugins: Sequence[str] = ()) -> CommandMatcher:
    """The matcher ``--matcher`` names, over the built-in primitives and the plugins' (the
    installed entry points and ``plugins``, see :mod:`glance_say_bt.cli.plugins`)."""
    registry = plugin_registry(plugins)
    if kind == "keyword":
        return KeywordCommandMatcher(registry)
    from glance_say_bt.dialogue.embedding import EmbeddingCommandMatcher

    return EmbeddingCommandMatcher(registry)


def _intent(scene: SceneGraph, look: str | None) -> IntentSnapshot:
    if look is None:
        return IntentSnapshot()
    if not scene.has(look):
        ids = sorted(o.id for o in scene.objects())
        raise ValueError(f"--look {look!r}: no such object in the scene; objects: {ids}")
    return IntentSnapshot((look,), {look: 1.0})


def _add_language_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--scene",
        default=DEFAULT_SCENE,
        metavar="NAME|FILE",
        help=f"the objects words can name: a packaged sim scene, a scene file, or a scene-graph "
        f"JSON file (default {DEFAULT_SCENE!r})",
    )
    p.add_argument(
        "--look",
        metavar="OBJECT",
        help="the object the user is looking at (fills 'it', 'that' and unnamed objects)",
    )
    p.add_argument(
        "--matcher",
        choices=("embedding", "keyword"),
        default="embedding",
        help="embedding: the paper's sentence-embedding matcher (default); keyword: verbs only",
    )
    add_plugin_option(p)


def cmd_parse(args: argparse.Namespace, console: Console, stdin: IO[str] | None = None) -> int:
    too_long = utterance_problem(args.text) if args.text != "-" else None
    if too_long is not None:  # one command given on the line: bad input, exit 2, at once
        raise ValueError(f"TEXT: {too_long}")
    scene = load_scene_graph(args.scene)
    intent = _intent(scene, args.look)
    matcher = build_matcher(args.matcher, args.plugin)
    if args.text == "-":
        return _parse_lines(matcher, scene, intent, stdin or sys.stdin, args.json)
    result = parse_utterance(matcher, args.text, scene, intent)
    _print_result(result, console, as_json=args.json)
    return 0


def _parse_lines(
    matcher: CommandMatcher, scene: SceneGraph, intent: IntentSnapshot, stream: IO[str],
    as_json: bool,
) -> int:
    """One JSON object per input line, flushed as it is made (the model loads once)."""
    for line in stream:
        text = line.rstrip("\n")
        try:
            record: dict[str, Any] = parse_utterance(matcher, text, scene, intent).to_json()
        except Exception as exc:  # one bad line must not end the stream
            record = {"kind": "unknown", "primitive": None, "ambiguous": False, "args": {},
                      "score": 0.0, "error": f"{type(exc).__name__}: {exc}"}
        record["text"] = clean_text(text)  # no lone surrogates in the JSON
        sys.stdout.write(json.dumps(record) + "\n" if as_json else _line(record) + "\n")
        sys.stdout.flush()
    return 0


def _line(record: dict[str, Any]) -> str:
    what = record["primitive"] or record["kind"]
    if record.get("ambiguous"):
        what = "ambiguous: " + " or ".join(record.get("candidates", []))
    args = ", ".join(f"{k}={v}" for k, v in record["args"].items())
    if record.get("negated"):
        what = f"no (refuses {record['negated']})"
    elif record.get("cancel"):
        what = "no (cancel)"
    ask = f"  -> asks: {record['question']}" if record.get("question") else ""
    if record.get("refused"):
        ask = f"  -> refused: {record['question']}"
    return f"{record['text']!r}: {what}({args}) score {record['score']:.2f}{ask}"


def _print_result(result: ParseResult, console: Console, *, as_json: bool) -> None:
    record = result.to_json()
    if as_json:
        sys.stdout.write(json.dumps(record) + "\n")
        return
    print_verbatim(console, json.dumps(record, indent=2))


def add_parse_subcommand(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "parse",
        help="match a spoken command's text to a primitive and its objects",
        description="Prints {kind, primitive, ambiguous, args, score} (and the robot's "
        "question when something is unclear) for TEXT; with TEXT '-', reads one utterance per "
        "line from stdin and prints one result per line, the model loaded once.",
    )
    p.add_argument("text", metavar="TEXT", help="what the user said, or '-' for stdin lines")
    p.add_argument("--json", action="store_true", help="compact JSON, one object per line")
    _add_language_options(p)
    p.set_defaults(handler=cmd_parse)
    return p


def cmd_listen(args: argparse.Namespace, console: Console) -> int:
    """Recognise a WAV file, print the words with their times, then parse what was heard."""
    from glance_say_bt.dialogue.audio import read_wav
    from glance_say_bt.dialogue.io import Utterance

    audio = read_wav(args.file)  # AudioError (a ValueError) names the file and the problem
    scene = load_scene_graph(args.scene)
    intent = _intent(scene, args.look)
    transcript = _recognizer(args.recognizer, scene, args.plugin).transcribe(audio)
    record: dict[str, Any] = {
        "file": str(args.file),
        "recognizer": transcript.recognizer,
        "duration_s": round(transcript.duration_s, 3),
        "decode_s": round(transcript.decode_s, 4),
        "real_time_factor": round(transcript.real_time_factor, 4),
        "text": transcript.text,
        "words": [[w.text, round(w.start_s, 3), round(w.end_s, 3)] for w in transcript.words],
    }
    if transcript.empty:
        record["message"] = transcript.message or "no words recognised"
        record["parse"] = None
    else:
        heard = Utterance(transcript.text, 0.0, transcript.words)
        record["parse"] = parse_utterance(build_matcher(args.matcher, args.plugin), heard, scene,
                                          intent).to_json()
    if args.json:
        sys.stdout.write(json.dumps(record) + "\n")
        return 0
    print_verbatim(
        console,
        f"{record['file']}: {record['duration_s']:.2f} s of audio, {record['recognizer']} "
        f"decoded it in {record['decode_s'] * 1e3:.0f} ms (real-time factor "
        f"{record['real_time_factor']:.3f})",
    )
    if transcript.empty:
        print_verbatim(console, f"heard nothing: {record['message']}")
        return 0
    print_verbatim(console, f"transcript: {transcript.text}")
    for text, start, end in record["words"]:
        print_verbatim(console, f"  {start:6.2f}-{end:6.2f} s  {text}")
    print_verbatim(console, json.dumps(record["parse"], indent=2))
    return 0


def _recognizer(name: str, scene: SceneGraph, plugins: Sequence[str] = ()) -> Any:
    """The recogniser ``--recognizer`` names; one whose package or model is missing is a
    ``ValueError`` naming the option and how to install it (not a RuntimeError's
    traceback)."""
    from glance_say_bt.dialogue.grammar import scene_vocabulary
    from glance_say_bt.dialogue.recognition import RecognizerUnavailable, make_recognizer

    kwargs: dict[str, Any] = {}
    if name == "pocketsphinx":
        kwargs = {"registry": plugin_registry(plugins), "vocabulary": scene_vocabulary(scene)}
    try:
        return make_recognizer(name, **kwargs)
    except RecognizerUnavailable as exc:
        raise ValueError(f"--recognizer {name}: {exc}") from None


def add_listen_subcommand(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "listen",
        help="recognise a WAV file offline and parse the command in it",
        description="Decodes FILE (any WAV: stereo is mixed down and other rates resampled to "
        "16 kHz) with pocketsphinx and the command grammar generated from the registry and "
        "the scene's words (or Whisper, with the [whisper] extra), prints the words with "
        "their times and the parsed command.",
    )
    p.add_argument("file", metavar="FILE.wav", type=Path, help="the recording")
    p.add_argument(
        "--recognizer",
        choices=("pocketsphinx", "whisper"),
        default="pocketsphinx",
        help="pocketsphinx (default; grammar from the registry) or whisper (open vocabulary)",
    )
    p.add_argument("--json", action="store_true", help="one JSON object instead of text")
    _add_language_options(p)
    p.set_defaults(handler=cmd_listen)
    return p


def add_parsers(sub: Any) -> None:
    """Add ``parse`` and ``listen`` to the top-level subparsers ``sub``."""
    add_parse_subcommand(sub)
    add_listen_subcommand(sub)
