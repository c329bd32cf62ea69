"""``glance-say bench NAME``: every benchmark's flags and the call that runs it.

The benchmarks live in :mod:`glance_say_bt.bench`, each imported only when its command
runs (most load MuJoCo, some open3d and OpenCV), so ``glance-say --help`` stays fast;
``bench language`` adds its own flags (:func:`glance_say_bt.bench.language.add_arguments`).
"""

from __future__ import annotations

import argparse
import functools
import importlib
from pathlib import Path
from typing import Any

from rich.console import Console

from glance_say_bt.cli.common import (
    DEFAULT_OUT,
    check_float,
    check_input_file,
    check_int,
    check_output_dir,
    group_help,
    with_checks,
)
from glance_say_bt.cli.demo import add_intent_option
from glance_say_bt.cli.plugins import add_plugin_option, plugin_registry

#: benches whose module's ``run(quick=, out_dir=, console=)`` is the whole command
_SIMPLE_BENCHES = {
    "topology": "glance_say_bt.bench.topology",
    "perception": "glance_say_bt.bench.perception",
}


def _add_bench_common(
    p: argparse.ArgumentParser, quick_help: str = "CI-sized run (< 60 s)"
) -> None:
    p.add_argument("--quick", action="store_true", help=quick_help)
    p.add_argument(
        "--out",
        type=Path,
        default=DEFAULT_OUT,
        metavar="DIR",
        help=f"where JSON and PNG results go (default: {DEFAULT_OUT}/)",
    )


def _add_jobs(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--jobs",
        type=int,
        default=None,
        metavar="N",
        help="worker processes (default: one per core)",
    )


def _names(text: str) -> list[str]:
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise argparse.ArgumentTypeError(f"expected comma-separated names, got {text!r}")
    return names


def add_parsers(sub: Any) -> None:
    """Add ``bench`` and one subcommand per benchmark to the top-level subparsers ``sub``."""
    bench = sub.add_parser(
        "bench",
        help="measure accuracy and speed; prints a table, writes JSON + PNG",
        description="Benchmarks, one per NAME below. Each prints its tables, writes its "
        "JSON and PNG results into --out DIR and takes --quick (CI-sized); "
        "'glance-say bench NAME --help' tells what it measures.",
    )
    bench.set_defaults(handler=group_help(bench))
    bench_sub = bench.add_subparsers(dest="bench", metavar="NAME")
    _add_intent(bench_sub)
    _add_tick(bench_sub)
    _add_primitives(bench_sub)
    _add_control(bench_sub)
    _add_topology_perception(bench_sub)
    _add_align(bench_sub)
    _add_tasks(bench_sub)
    _add_faults(bench_sub)
    _add_soak(bench_sub)
    _add_language(bench_sub)
    _add_live(bench_sub)
    for bench_parser in bench_sub.choices.values():  # every bench, those added later too
        bench_parser.set_defaults(
            handler=with_checks(bench_parser.get_default("handler"), _check_bench_args))


def _add_intent(bench_sub: Any) -> None:
    intent = bench_sub.add_parser(
        "intent",
        help="sticky-glance vs ablations and baselines on simulated gaze",
        description="Scores sticky-glance, its two ablations and the kNN, fixation, "
        "distribution, HMM and LSTM baselines on seeded static (3×3 grid, brief glances) and "
        "dynamic (moving targets, pursuit) episodes; prints tracking rate, selection accuracy "
        "and samples to select beside the paper's figures, and the simulator's gaze "
        "statistics beside a real Aria wearer's. Writes DIR/intent.json and DIR/intent.png. "
        "With --speed, times the vectorised StickyGlance against the per-object loop oracle.",
    )
    _add_bench_common(intent)
    intent.add_argument(
        "--seeds",
        type=int,
        default=None,
        metavar="N",
        help="number of seeds (default: 100, or 3 with --quick)",
    )
    intent.add_argument(
        "--methods",
        nargs="+",
        default=None,
        metavar="NAME",
        help="only these methods (default: all)",
    )
    intent.add_argument(
        "--speed",
        action="store_true",
        help="time StickyGlance against the loop oracle at 10 and 100 objects",
    )
    intent.add_argument(
        "--oracle",
        type=Path,
        default=None,
        metavar="PATH",
        help="the loop oracle for --speed (default: tests/sticky_glance_oracle.py)",
    )
    intent.add_argument("--sweep", action="store_true", help="every method along tracker "
                        "noise, bias, size, spacing, speed, rate, pursuit gain/lag and blinks "
                        "on two gaze models, on Ray (the 'ray' extra; 3 seeds, 1 with --quick)")
    intent.add_argument("--ray-address", default=None, metavar="ADDR", help="--sweep on this "
                        "Ray cluster (default: a local Ray, one CPU per core)")
    intent.add_argument("--axes", default=None, metavar="A,B", help="--sweep only these axes "
                        "(noise,bias,size,spacing,speed,rate,gain,lag,blink)")
    intent.add_argument("--no-ray", action="store_true", help="--sweep in this process")
    intent.set_defaults(handler=_cmd_bench_intent)


def _add_tick(bench_sub: Any) -> None:
    tick = bench_sub.add_parser(
        "tick",
        help="time whole root-tree ticks in the kinematic world (target p99 <= 1 ms)",
        description="Ticks the root tree through scripted pick interactions with ten "
        "objects and times each tick; prints p50/p90/p99/max and writes DIR/tick.json and "
        "DIR/tick.png.",
    )
    _add_bench_common(tick)
    tick.add_argument("--load", action="store_true", help="keep one core busy with another "
                      "process for the run (a busy machine)")
    tick.set_defaults(handler=_cmd_bench_tick)


def _add_primitives(bench_sub: Any) -> None:
    prims = bench_sub.add_parser(
        "primitives",
        help="does each primitive physically succeed on the MuJoCo twin? (target >= 19/20)",
        description="Runs each of the eight primitives (pick, put, pour, swap, grasp, push, "
        "move, rotate) through the planner on the MuJoCo Panda, on one randomised layout of "
        "the 'tabletop' scene per seed, and judges each episode from the physics state "
        "after the arm is home (relations read from contacts, body poses, the beads in the "
        "bowl: >= 80% for pour), never from the tree's status. Prints successes per "
        "primitive against the target (>= 19 of 20 seeds) with simulated and wall time; "
        "writes DIR/primitives.json and DIR/primitives.png.",
    )
    _add_bench_common(prims, "CI-sized run: 2 layouts per primitive")
    prims.add_argument(
        "--seeds",
        type=int,
        default=None,
        metavar="N",
        help="layouts per primitive (default: 20, or 2 with --quick)",
    )
    prims.add_argument(
        "--primitives",
        type=_names,
        default=None,
        metavar="A,B",
        help="only these primitives, comma-separated (default: all eight)",
    )
    _add_jobs(prims)
    prims.set_defaults(handler=_cmd_bench_primitives)


def _add_control(bench_sub: Any) -> None:
    control = bench_sub.add_parser(
        "control",
        help="continuous shared control vs a discrete trigger vs none, on the MuJoCo twin",
        description="Seeded episodes in which a simulated user looks at a target and "
        "commands an action, once per condition: the paper's continuous shared control "
        "(the arm drifts toward the confidence-weighted intents before the command), a "
        "discrete trigger (the arm waits for the command, as FAM-HRI) and no pre-command "
        "motion. Prints remaining distance at command time, time to grasp, task duration and "
        "success (mean ± std) beside the paper's figures, and the shared-control step and IK "
        "solve times; writes DIR/control.json and DIR/control.png (end-effector paths and "
        "distance to the target over time).",
    )
    _add_bench_common(control, "CI-sized run: a few seeds per condition")
    control.add_argument(
        "--seeds",
        type=int,
        default=None,
        metavar="N",
        help="episodes per condition (default: the benchmark's, fewer with --quick)",
    )
    _add_jobs(control)
    control.set_defaults(handler=_cmd_bench_control)


def _add_topology_perception(bench_sub: Any) -> None:
    topo = bench_sub.add_parser(
        "topology",
        help="on/in relations read from (noisy) boxes vs the simulator's relations",
        description="Builds the packaged scenes in MuJoCo, perturbs every object's box and "
        "reads on/in from geometry alone; prints the accuracy against the physics.",
    )
    _add_bench_common(topo, "CI-sized run: the two random stacked/nested scenes x 2 seeds")
    topo.set_defaults(handler=functools.partial(_cmd_simple_bench, name="topology"))
    percep = bench_sub.add_parser(
        "perception",
        help="ego pipeline time, detector mask mAP and tracker identity on rendered frames",
        description="Renders the simulated ego camera at 640x480: per-frame time of detector + "
        "ByteTrack + ellipses (rendered masks; the ONNX segmenter when its model exists), mask "
        "mAP on held-out renders, ID switches / IDF1 on rendered sequences.",
    )
    _add_bench_common(percep, "CI-sized run: two short sequences, 4 mAP images")
    percep.set_defaults(handler=functools.partial(_cmd_simple_bench, name="perception"))


def _add_align(bench_sub: Any) -> None:
    align_p = bench_sub.add_parser(
        "align",
        help="multi-perspective alignment: ours (SIFT + PnP) vs ArUco vs feature voting",
        description="Nine look-alike blocks on a textured table, seen by the wrist camera and by "
        "an ego camera at 30-70 cm and 0/90/180 degrees; prints successes per 100 for our "
        "feature + PnP alignment, an ArUco-marker baseline and FAM-HRI-style feature voting "
        "beside the paper's figures, and the alignment time per call; writes DIR/align.json "
        "and DIR/align.png.",
    )
    _add_bench_common(align_p, "CI-sized run: 3 trials x 4 cells")
    align_p.add_argument("--trials", type=int, default=None, metavar="N",
                         help="trials per cell (default 100; 3 with --quick)")
    _add_jobs(align_p)
    align_p.set_defaults(handler=_cmd_bench_align)


def _add_tasks(bench_sub: Any) -> None:
    tasks_p = bench_sub.add_parser(
        "tasks",
        help="task completeness, modality and shared-control tables: every interaction "
        "method on the S3/S4/S4-grid task suites with simulated users",
        description="Plays the packaged task suites (S3 sequences, S4 occlusion/overlap, "
        "S4-grid look-alike blocks) in the MuJoCo twin with each interaction front-end (ours, "
        "FAM-HRI, MR-GUI, GlanceGaze, FreeView, and the w/o gaze / w/o speech ablations) and "
        "the stated simulated user, judged from the physics; prints success, command and task "
        "duration (mean ± std over seeds) beside the paper's figures, the modality table on "
        "S4-grid and the shared-control ablation; writes DIR/tasks.json and DIR/tasks.png "
        "(`glance-say report DIR` makes an HTML page of them).",
    )
    _add_bench_common(tasks_p, "CI-sized run: one task per suite and variant, one seed, "
                      "every method")
    tasks_p.add_argument("--seeds", type=int, default=None, metavar="N",
                         help="layout seeds (default 2; 1 with --quick)")
    tasks_p.add_argument("--methods", default=None, metavar="A,B",
                         help="comma-separated front-ends (default: all): ours, fam_hri, "
                         "mr_gui, glance_gaze, freeview, without_gaze, without_speech "
                         "(--intent picks the estimator of those that run sticky-glance)")
    tasks_p.add_argument("--full", action="store_true",
                         help="every task of every suite for every seed and every method, "
                         "FreeView too (default: one task per suite, variant and seed, "
                         "rotating, without FreeView, to fit 5 minutes on 2 cores)")
    tasks_p.add_argument("--suite-variant", choices=("gaze", "named", "both"), default="both",
                         help="S3/S4 suites: gaze-dependent (look-alikes, pointing words, "
                         "shared class names), named (unique objects named), or both "
                         "(default), a table each")
    tasks_p.add_argument("--confirm", choices=("paper", "none", "while-moving"),
                         default="paper",
                         help="the confirmation protocol: paper (default: reach the target, "
                         "pause, ask), none (act on the first inference, the paper's Table "
                         "III) or while-moving (ask as the arm sets off)")
    tasks_p.add_argument("--ray", nargs="?", const="local", default=None, metavar="ADDRESS",
                         help="play the runs on Ray (the 'ray' extra): a local Ray without "
                         "ADDRESS, else the cluster at ADDRESS")
    tasks_p.add_argument("--speech", choices=("text", "audio"), default="text",
                         help="how the simulated user's words reach the robot: text with word "
                         "times (default), or espeak-ng audio through pocketsphinx")
    tasks_p.add_argument("--perception", choices=("given", "perceived"), default="given",
                         help="what the tree works on: the simulator's objects (default) or "
                         "what the robot's perception found (slower: look-around, rendering)")
    tasks_p.add_argument("--detector", choices=("rendered", "onnx"), default="rendered",
                         help="with --perception perceived, the ego view's detector: the "
                         "segmentation render (default) or the shipped ONNX segmenter on RGB "
                         "(identities from the alignment alone)")
    tasks_p.add_argument("--model-latency", type=float, default=None, metavar="S",
                         help="the assumed inference time of the baselines' foundation models "
                         "(FAM-HRI's fusion, GlanceGaze's action inference; default 1.5 s); "
                         "no model runs offline, so they wait this long instead")
    add_intent_option(tasks_p)
    _add_jobs(tasks_p)
    tasks_p.set_defaults(handler=_cmd_bench_tasks)


def _add_faults(bench_sub: Any) -> None:
    faults_p = bench_sub.add_parser(
        "faults",
        help="seeded fault runs with the safety monitor: safe end, task completion, crashes "
        "and invariant violations per fault kind (exit 1 unless crashes = violations = 0)",
        description="Runs seeded interactions, one fault kind each (every FaultConfig kind; "
        "'stop' at a drawn tick in every primitive and every dialogue state; the 'all' "
        "preset), in the kinematic world (sensor, speech, robot kinds; keyword matcher) and "
        "on the MuJoCo twin (slip, user_moves_object), each with a SafetyMonitor; prints "
        "faults injected, runs, safe-end rate, task completion (judged from the world), "
        "crashes, invariant violations and stop-to-standstill time per kind; writes "
        "DIR/faults.json and DIR/faults.png. Exit code 1 when any run crashed or broke an "
        "invariant, 0 otherwise.",
    )
    _add_bench_common(faults_p, "CI-sized run: ~44 runs, under a minute")
    faults_p.add_argument("--runs", type=int, default=None, metavar="N",
                          help="about this many runs in all (default 560; 44 with --quick)")
    faults_p.add_argument("--seed", type=int, default=0, metavar="S",
                          help="base seed of the runs (default 0)")
    _add_jobs(faults_p)
    faults_p.set_defaults(handler=_cmd_bench_faults)


def _add_soak(bench_sub: Any) -> None:
    soak_p = bench_sub.add_parser(
        "soak",
        help="one long session with faults on: RSS, tracemalloc and tick latency over time",
        description="Ticks one Session continuously (the kinematic world, or the MuJoCo twin "
        "with --world twin, with a simulated user cycling through valid commands, faults "
        "from the 'all' preset and random stops), "
        "sampling RSS, tracemalloc (current and top growth) and tick latency percentiles "
        "every 200 ticks; prints the windows and a verdict on memory growth from a stated "
        "rule; writes DIR/soak.json and DIR/soak.png.",
    )
    _add_bench_common(soak_p, "CI-sized run: 1,000 ticks")
    soak_p.add_argument("--ticks", type=int, default=None, metavar="N",
                        help="ticks to run (default 10,000; 1,000 with --quick)")
    soak_p.add_argument("--world", choices=("twin", "kinematic"), default="kinematic",
                        help="the kinematic world (default: 10,000 ticks of the twin with "
                        "tracemalloc on take about 9 minutes on 2 cores) or the MuJoCo twin")
    soak_p.add_argument("--no-trace", action="store_true",
                        help="no tracemalloc: RSS and latency only (the tracer's own tables "
                        "and heap churn stay out of RSS; ticks ~5x faster)")
    soak_p.set_defaults(handler=_cmd_bench_soak)


def _add_language(bench_sub: Any) -> None:
    from glance_say_bt.bench import language

    language_p = bench_sub.add_parser(
        "language",
        help="command understanding and speech recognition on the shipped test set",
        description="Primitive accuracy (put vs pour called out), the ambiguity flag, "
        "latency per utterance, and word error rate and real-time factor of the "
        "recognisers on espeak-ng renderings.",
    )
    language.add_arguments(language_p)
    add_plugin_option(language_p)  # a designer's primitives, for a --data set that uses them
    language_p.set_defaults(handler=functools.partial(
        _with_registry, language_p.get_default("handler")))


def _with_registry(handler: Any, args: argparse.Namespace, console: Console) -> int:
    """``handler`` with ``args.registry``: the built-in primitives plus the plugins'."""
    args.registry = plugin_registry(args.plugin)
    return int(handler(args, console))


def _add_live(bench_sub: Any) -> None:
    live_p = bench_sub.add_parser(
        "live",
        help="a live session seen from a browser: gaze → confidence latency, frame rates, "
        "tick time, real-time factor",
        description="Starts a real glance-say live server on a free port and plays a "
        "scripted person through the page's websocket protocol: gaze at 10 Hz on an object, "
        "'pick it up', 'yes' to the question, until the outcome. Prints gaze → confidence "
        "latency (p50/p95, target p95 <= 100 ms), the frames received per second per view "
        "(ego >= 10, robot >= 5), the session's tick p99/max and real-time factor (>= 1.0) "
        "and whether the task finished; writes DIR/live.json, DIR/live.png and the session's "
        "run log DIR/live.jsonl.",
    )
    _add_bench_common(live_p, "CI-sized run: a 10 s session (default 30 s)")
    live_p.add_argument("--world", choices=("sim", "kinematic"), default="sim",
                        help="sim: the MuJoCo twin with its camera streams (default); "
                        "kinematic: the ideal arm, no frames (no OpenGL needed)")
    live_p.add_argument("--seconds", type=float, default=None, metavar="S",
                        help="the session's length (default 30; 10 with --quick); the "
                        "task's outcome is waited for past it")
    live_p.set_defaults(handler=_cmd_bench_live)


# --------------------------------------------------------------------------------------------
# handlers: each imports its benchmark when it runs
# --------------------------------------------------------------------------------------------


#: the bench flags that count something (at least one), by ``args`` attribute
_COUNTS = ("seeds", "jobs", "trials", "runs", "ticks")


def _check_bench_args(args: argparse.Namespace) -> None:
    """Every bench's flags, before its benchmark is imported: a bad ``--out`` would
    otherwise end a run of minutes when its JSON is written."""
    for name in _COUNTS:
        check_int(getattr(args, name, None), f"--{name}", minimum=1)
    check_int(getattr(args, "seed", None), "--seed", minimum=0)
    check_float(getattr(args, "seconds", None), "--seconds", minimum=0.0, inclusive=False,
                unit=" s")
    check_float(getattr(args, "model_latency", None), "--model-latency", minimum=0.0,
                unit=" s")
    check_input_file(getattr(args, "data", None), "--data")
    oracle = getattr(args, "oracle", None)
    if oracle is not None:
        if not oracle.is_file():
            raise FileNotFoundError(f"--oracle {oracle}: loop oracle not found (give the path "
                                    "of tests/sticky_glance_oracle.py or a file like it)")
        if not args.speed:
            raise ValueError("--oracle is the loop oracle of --speed; give --speed too")
    check_output_dir(args.out, "--out")


def _cmd_bench_intent(args: argparse.Namespace, console: Console) -> int:
    if args.sweep or args.ray_address or args.axes or args.no_ray:
        return _cmd_bench_intent_sweep(args, console)
    if args.speed:
        return _cmd_bench_intent_speed(args, console)
    from glance_say_bt.bench import intent

    intent.main(
        quick=args.quick,
        n_seeds=args.seeds,
        out_dir=args.out,
        methods=args.methods,
        console=console,
    )
    return 0


def _cmd_bench_intent_sweep(args: argparse.Namespace, console: Console) -> int:
    if not args.sweep or args.speed:
        raise ValueError("--ray-address, --axes and --no-ray go with --sweep (and --sweep "
                         "not with --speed)")
    from glance_say_bt.bench import intent_sweep

    intent_sweep.main(quick=args.quick, out_dir=args.out, n_seeds=args.seeds,
                      methods=args.methods, axes=args.axes, ray_address=args.ray_address,
                      use_ray=not args.no_ray, console=console)
    return 0


def _load_oracle(path: Path | None) -> None:
    """Import the loop oracle now, so a file that is no oracle is named before the timing:
    a syntax error or a missing ``StickyGlanceLoop`` would otherwise be a traceback."""
    from glance_say_bt.bench import intent_speed

    where = path if path is not None else intent_speed.default_oracle_path()
    try:
        oracle = intent_speed.load_oracle(path)
    except FileNotFoundError:
        raise  # its message names the path and says what to do
    except SyntaxError as exc:
        raise ValueError(f"--oracle {where}: not Python: line {exc.lineno}: {exc.msg}") from None
    except Exception as exc:  # the oracle file runs when imported: anything may fail in it
        raise ValueError(f"--oracle {where}: importing it failed: {type(exc).__name__}: "
                         f"{exc}") from None
    if not isinstance(getattr(oracle, "StickyGlanceLoop", None), type):
        raise ValueError(f"--oracle {where}: defines no class StickyGlanceLoop (the loop "
                         "oracle of tests/sticky_glance_oracle.py)")


def _cmd_bench_intent_speed(args: argparse.Namespace, console: Console) -> int:
    from glance_say_bt.bench import intent_speed
    from glance_say_bt.harness.results import ResultTable, machine_info, write_json

    _load_oracle(args.oracle)
    pinned = intent_speed.pin_to_one_core()
    rows = intent_speed.measure(
        repeats=3 if args.quick else 7,
        oracle_path=args.oracle,
    )
    table = ResultTable(
        title=f"StickyGlance update time, moving scene ({pinned})",
        columns=["objects", "vectorised [µs]", "loop oracle [µs]", "speed-up"],
        caption="median per update; targets: 100 objects <= 150 µs and >= 4x; "
        "10 objects no slower than the loop",
    )
    for r in rows:
        table.add(
            r.n_objects, f"{r.vectorised_us:.1f}", f"{r.loop_us:.1f}", f"{r.speedup:.2f}x"
        )
    table.render(console)
    verdicts = intent_speed.verdicts(rows)
    for what, ok in verdicts.items():
        console.print(f"{'[green]met[/]' if ok else '[red]missed[/]'}  {what}")
    write_json(
        args.out,
        "intent_speed",
        {
            "benchmark": "intent --speed",
            "pinning": pinned,
            "rows": [
                {
                    "n_objects": r.n_objects,
                    "vectorised_us": r.vectorised_us,
                    "loop_us": r.loop_us,
                    "speedup": r.speedup,
                }
                for r in rows
            ],
            "targets_met": verdicts,
            "machine": machine_info(),
        },
    )
    return 0


def _cmd_bench_tick(args: argparse.Namespace, console: Console) -> int:
    from glance_say_bt.bench import tick

    tick.main(quick=args.quick, out_dir=args.out, console=console, load=args.load)
    return 0


def _cmd_bench_primitives(args: argparse.Namespace, console: Console) -> int:
    from glance_say_bt.bench import primitives

    primitives.main(
        quick=args.quick,
        out_dir=args.out,
        console=console,
        seeds=args.seeds,
        primitives=args.primitives,
        jobs=args.jobs,
    )
    return 0


def _cmd_bench_control(args: argparse.Namespace, console: Console) -> int:
    from glance_say_bt.bench import control  # imported here: it loads MuJoCo

    control.main(
        quick=args.quick, out_dir=args.out, console=console, seeds=args.seeds, jobs=args.jobs
    )
    return 0


def _cmd_simple_bench(args: argparse.Namespace, console: Console, *, name: str) -> int:
    # imported here: these load MuJoCo (and open3d, OpenCV)
    bench_module = importlib.import_module(_SIMPLE_BENCHES[name])
    bench_module.run(quick=args.quick, out_dir=args.out, console=console)
    return 0


def _cmd_bench_align(args: argparse.Namespace, console: Console) -> int:
    from glance_say_bt.bench import align  # imported here: it loads MuJoCo

    align.main(quick=args.quick, out_dir=args.out, console=console,
               trials=args.trials, jobs=args.jobs)
    return 0


def _cmd_bench_tasks(args: argparse.Namespace, console: Console) -> int:
    from glance_say_bt.bench import tasks  # imported here: it loads MuJoCo

    methods = [m.strip() for m in args.methods.split(",") if m.strip()] if args.methods else None
    tasks.run(quick=args.quick, out_dir=args.out, console=console, seeds=args.seeds,
              methods=methods, jobs=args.jobs, full=args.full, speech=args.speech,
              perception=args.perception, model_latency_s=args.model_latency,
              intent=args.intent, variant=args.suite_variant, confirm=args.confirm,
              ray_address=args.ray, detector=args.detector)
    return 0


def _cmd_bench_faults(args: argparse.Namespace, console: Console) -> int:
    from glance_say_bt.bench import faults  # imported here: it loads MuJoCo

    result = faults.run(quick=args.quick, out_dir=args.out, console=console,
                        runs=args.runs, jobs=args.jobs, seed=args.seed)
    return 0 if result["ok"] else 1


def _cmd_bench_soak(args: argparse.Namespace, console: Console) -> int:
    from glance_say_bt.bench import soak  # imported here: it loads MuJoCo

    soak.run(quick=args.quick, out_dir=args.out, console=console,
             ticks=args.ticks, world=args.world, trace=not args.no_trace)
    return 0


def _cmd_bench_live(args: argparse.Namespace, console: Console) -> int:
    from rich.markup import escape

    from glance_say_bt.bench import live  # imported here: it starts a server and MuJoCo

    try:
        live.run(quick=args.quick, out_dir=args.out, console=console, world=args.world,
                 seconds=args.seconds)
    except live.LiveBenchError as exc:
        console.print(f"[bold red]error:[/] {escape(str(exc))}")
        return 1
    return 0
