"""``glance-say demo`` and ``glance-say replay``: play a whole interaction, and read back
the run log it wrote.

One module because ``replay`` reads what ``demo`` writes (``--log``); the work itself is in
:mod:`glance_say_bt.harness.demo`, :mod:`glance_say_bt.bench.intent_trace` (``--scenario
gaze``) and :mod:`glance_say_bt.trees.runlog`, imported when a command runs (they load
MuJoCo).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from rich.console import Console

from glance_say_bt.cli.common import (
    DEFAULT_OUT,
    check_float,
    check_int,
    check_output_dir,
    check_output_file,
)
from glance_say_bt.cli.plugins import add_plugin_option, plugin_registry

#: the scenario that plays the intent benchmark's trace instead of a scenario of
#: :data:`glance_say_bt.harness.scenarios.SCENARIOS`
GAZE_SCENARIO = "gaze"


def add_parsers(sub: Any) -> None:
    """Add ``demo`` and ``replay`` to the top-level subparsers ``sub``."""
    _add_demo(sub)
    replay = sub.add_parser(
        "replay",
        help="print a run log's timeline, or the tree at one tick",
        description="Reads a JSONL run log written by 'glance-say demo' (or a scenario test) "
        "and prints what was heard and said, the robot's commands and each leaf's outcome; "
        "with --tick N, the whole tree at tick N with statuses and feedback.",
    )
    replay.add_argument("log", type=Path, metavar="LOG")
    replay.add_argument(
        "--tick", type=int, default=None, metavar="N", help="render the tree at tick N"
    )
    replay.set_defaults(handler=cmd_replay)


def _add_demo(sub: Any) -> None:
    demo = sub.add_parser(
        "demo",
        help="run a whole Glance-Say interaction on the simulated Panda and report on it",
        description="Plays a scripted user through the real root tree: a glance, a spoken "
        "command, confirmation, the planned primitives, home. By default the MuJoCo twin "
        "performs it physically (--world sim); --world kinematic uses the ideal arm of the "
        "tests. Shows the tree, the scene graph and the dialogue live; renders the wrist and "
        "ego cameras every few ticks into DIR/frames/ and DIR/demo.gif (sim only; skipped "
        "with a note when headless rendering is unavailable); then a report judged from the "
        "physics-synced scene graph (success, when the command was heard, how long the task "
        "took) with a plot of the TCP path and its distance to the target (DIR/demo.png) and "
        "DIR/report.json. Exit code 0 when the interaction succeeds. Scenarios: pour "
        "(default), second-choice, decline, clarify, stop; 'gaze' plays the intent "
        "benchmark's trace (sticky-glance on simulated gaze) instead.",
    )
    demo.add_argument(
        "--scenario",
        default="pour",
        metavar="NAME",
        help="pour, second-choice, decline, clarify, stop, or gaze",
    )
    demo.add_argument(
        "--world",
        choices=("sim", "kinematic"),
        default="sim",
        help="sim: the MuJoCo Panda (default); kinematic: the ideal arm the tests use",
    )
    demo.add_argument(
        "--seed",
        type=int,
        default=0,
        help="the scripted gaze's noise and the user's head sway (default 0)",
    )
    demo.add_argument(
        "--perception",
        choices=("perceived", "given"),
        default=None,
        help="perceived (sim default when it can render): the wrist camera explores, the ego "
        "view comes from rendered frames through the detector and ByteTrack, and the two "
        "views are aligned; given: ellipses projected from the physics (kinematic default)",
    )
    demo.add_argument("--fast", action="store_true", help="do not pace the display")
    demo.add_argument(
        "--speed",
        type=float,
        default=4.0,
        help="playback speed, multiples of real time (default 4)",
    )
    demo.add_argument(
        "--out",
        type=Path,
        default=DEFAULT_OUT / "demo",
        metavar="DIR",
        help=f"frames, GIF, plot and report.json (default {DEFAULT_OUT}/demo/)",
    )
    demo.add_argument(
        "--no-frames",
        dest="frames",
        action="store_false",
        help="render no camera frames and no GIF (the plot and report are still written)",
    )
    demo.add_argument(
        "--frame-every",
        type=int,
        default=5,
        metavar="N",
        help="render a frame every N ticks of 50 ms (default 5)",
    )
    demo.add_argument(
        "--camera",
        choices=("both", "robot", "ego"),
        default="both",
        help="frames from the wrist camera, the user's ego camera, or both side by side",
    )
    demo.add_argument(
        "--voice",
        action="store_true",
        help="speak the user's lines with espeak-ng and hear them through the offline "
        "recogniser (pocketsphinx), so the whole audio path runs",
    )
    demo.add_argument(
        "--interactive",
        action="store_true",
        help="type the commands and answers yourself (the scenario's gaze is still scripted)",
    )
    add_intent_option(demo)
    demo.add_argument(
        "--log",
        type=Path,
        default=DEFAULT_OUT / "demo.jsonl",
        metavar="FILE",
        help=f"run log (default {DEFAULT_OUT}/demo.jsonl); see 'glance-say replay'",
    )
    add_plugin_option(demo)
    demo.set_defaults(handler=cmd_demo)


def add_intent_option(parser: Any) -> None:
    """``--intent``: the estimator of ours' ``TrackIntent`` (demo, live, bench tasks)."""
    from glance_say_bt.intent.choice import DEFAULT_INTENT, INTENT_CHOICES

    parser.add_argument("--intent", choices=tuple(INTENT_CHOICES), default=DEFAULT_INTENT,
                        help="the intent estimator of the tree: sticky-glance (the paper's "
                        "rule, default) or sticky-glance+ (docs/intent.md)")


def demo_root() -> object:
    """The root tree as the demo builds it (for ``tree render --root``)."""
    from glance_say_bt.harness import scenarios

    run = scenarios.start("pour")
    root = run.session.tree.root
    run.session.close()
    return root


def _check_demo(args: argparse.Namespace) -> None:
    """Every argument, before the world is built: an unknown scenario or an unwritable
    ``--out`` would otherwise surface after the look-around, or after the whole run."""
    from glance_say_bt.harness.scenarios import SCENARIOS

    choices = [*SCENARIOS, GAZE_SCENARIO]
    if args.scenario not in choices:
        raise ValueError(f"--scenario: unknown scenario {args.scenario!r}; choose from "
                         f"{choices}")
    check_int(args.seed, "--seed", minimum=0)
    check_float(args.speed, "--speed", minimum=0.0, inclusive=False)
    check_int(args.frame_every, "--frame-every", minimum=1)
    check_output_dir(args.out, "--out")
    check_output_file(args.log, "--log")


def cmd_demo(args: argparse.Namespace, console: Console) -> int:
    _check_demo(args)
    # the plugins' primitives join the tree's registry (their leaves, the ports registry)
    registry = plugin_registry(getattr(args, "plugin", ()))
    intent = getattr(args, "intent", None)
    pace = None if args.fast else time.sleep
    if args.scenario == GAZE_SCENARIO:
        from glance_say_bt.bench.intent_trace import run_trace

        report = run_trace(seed=args.seed, console=console, pace=pace, intent=intent)
        ok = report.ok()
        console.print("[bold green]demo succeeded[/]" if ok else "[bold red]demo failed[/]")
        return 0 if ok else 1
    from glance_say_bt.harness.demo import DemoConfig, run_demo, run_interactive

    if args.interactive:
        ok = run_interactive(
            args.scenario,
            world=args.world,
            seed=args.seed,
            console=console,
            pace=time.sleep,
            log_path=args.log,
            intent=intent,
            registry=registry,
        )
        return 0 if ok else 1
    config = DemoConfig(
        intent=intent,
        world=args.world,
        seed=args.seed,
        speed=args.speed,
        log_path=args.log,
        out_dir=args.out,
        frames=args.frames,
        frame_every=args.frame_every,
        camera=args.camera,
        voice=args.voice,
        perception=args.perception,
        registry=registry,
    )
    result = run_demo(args.scenario, config, console=console, pace=pace)
    return 0 if result.ok else 1


def cmd_replay(args: argparse.Namespace, console: Console) -> int:
    from glance_say_bt.trees.runlog import LoggedRun

    check_int(args.tick, "--tick", minimum=0)
    if not args.log.is_file():
        what = " (a folder, not a run log)" if args.log.is_dir() else ""
        raise FileNotFoundError(f"no run log at {args.log}{what}")
    run = LoggedRun.load(args.log)
    if args.tick is not None:
        console.print(run.render_tree(args.tick), highlight=False, markup=False)
        return 0
    meta = run.header.get("meta", {})
    console.print(f"run log {args.log}: {len(run.ticks)} ticks; {meta}", highlight=False,
                  markup=False)
    for line in run.timeline():
        console.print(line, highlight=False, markup=False)
    return 0
