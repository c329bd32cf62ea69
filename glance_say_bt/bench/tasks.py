"""``glance-say bench tasks``: the paper's task-completeness, modality and shared-control
tables, every interaction method over the same planner and robot in the MuJoCo twin.

Each episode plays one task of a suite (``glance_say_bt/sim/data/tasks``: S3 sequences,
S4 occlusion and overlap, S4-grid nine look-alike blocks) on the layout of one seed with one
front-end (:mod:`glance_say_bt.trees.frontends`) and the stated simulated user
(:class:`~glance_say_bt.harness.task_user.UserParams`, printed with the tables), judged from the
physics (:func:`glance_say_bt.harness.task_runner.run_task`). S3 and S4 come in two
variants (:data:`VARIANT_SUITES`): ``named`` (the first suites: unique objects named) and
``gaze`` (look-alikes, pointing words and shared class names: only the glance says which
object); a table per variant, each naming the confirmation protocol it ran (``confirm``).
The default run takes :data:`PER_SEED_DEFAULT` tasks of each suite per seed and variant,
rotating through the suite from seed to seed, with :data:`DEFAULT_METHODS`, to fit 5 minutes
on 2 cores; ``full=True`` (``--full``) plays every task of every method for every seed; the
runs go to a process pool, or to Ray (``ray_address``). Figures per seed, then mean ± std over
seeds: success = share of tasks whose every step succeeded; command duration = mean over
steps of step start -> complete command; task duration = mean over successful tasks of
first step start -> last outcome; a second table (:func:`paired`) compares every baseline with
ours on the same task, seed and step, since means over each method's own completed tasks
favour a method that completes only the short ones. FAM-HRI and GlanceGaze wait an assumed
foundation-model inference time (``model_latency_s``, default
:data:`~glance_say_bt.trees.frontends.MODEL_LATENCY_S`). The shared-control table
compares our continuous mode with
``discrete`` (no pre-command motion): the gripper's distance to the target object when the
command is complete, over its distance at the step's start, on S4-grid. Perception: ground
truth by default (the tree reads the simulator's scene graph and ego ellipses; the
perception stack is measured by ``bench perception`` and ``bench align``), so the tables
measure the interaction, not the detector; ``perception="perceived"`` runs every episode on
what the robot's perception found (about 30 s more per episode: the look-around, rendering).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console

from glance_say_bt.bench.paper import figure_cell, paper_section, row_figures
from glance_say_bt.harness.results import (
    MeanStd,
    ResultTable,
    machine_info,
    run_parallel,
    save_figure,
    write_json,
)

MAIN_METHODS = ("ours", "fam_hri", "mr_gui", "glance_gaze", "freeview")
MODALITY_METHODS = ("ours", "without_gaze", "without_speech")
MAIN_SUITES = ("s3", "s4")
GRID_SUITE = "s4_grid"
#: the suite files of each variant, by the suite they stand for: "named" names unique
#: objects (the first suites), "gaze" says pointing words and shared class names among
#: look-alikes, so only the glance says which object
VARIANT_SUITES = {"named": {"s3": "s3", "s4": "s4"},
                  "gaze": {"s3": "s3_gaze", "s4": "s4_gaze"}}
VARIANTS = ("gaze", "named")
VARIANT_TEXT = {"named": "named (unique objects named)",
                "gaze": "gaze-dependent (look-alikes; pointing words, shared class names)"}
CONFIRM_PROTOCOLS = ("paper", "none", "while-moving")
CONFIRM_TEXT = {"paper": "paper (reach the target, pause, ask; no: second best; no again: "
                         "home and re-infer)",
                "none": "none (act on the first inference: the paper's Table III)",
                "while-moving": "while-moving (ask as the arm sets off)"}
STEP_TIMEOUT_S = 90.0
# tasks per seed, variant and suite: the default fits 5 minutes on 2 cores (with
# DEFAULT_METHODS); --full runs every task of every method
PER_SEED_DEFAULT = {"s3": 1, "s4": 1, "s4_grid": 1}
PER_SEED_QUICK = {"s3": 1, "s4": 1, "s4_grid": 1}
#: the default run's methods: every main method but FreeView (teleoperation: the slowest
#: runs, and the paper reports no success for it), and the modality ablations
DEFAULT_METHODS = ("ours", "fam_hri", "mr_gui", "glance_gaze", "without_gaze",
                   "without_speech")

#: bench method -> the paper's row: Table III (task completeness, S3 and S4) and Table VI
#: (the modality ablation on the S4 grid), read from the packaged figures (bench/paper.py)
PAPER_MAIN_ROWS = {"ours": "Glance-Say", "fam_hri": "FAM-HRI", "mr_gui": "MR-GUI",
                   "glance_gaze": "GlanceGaze", "freeview": "FreeView"}
PAPER_MODALITY_ROWS = {"ours": "full", "without_gaze": "without_gaze",
                       "without_speech": "without_speech"}
_MAIN_FIGURES = ("success", "command_s", "task_s")


def paper_tasks() -> dict[str, Any]:
    """The paper's figures per bench method: ``main[method][suite][figure]`` (Table III,
    ``[mean, std]`` or ``None`` where it reports none), ``modality[method][figure]``
    (Table VI) and the shared-control distance reduction."""
    main: dict[str, dict[str, dict[str, Any]]] = {}
    for m, row in PAPER_MAIN_ROWS.items():
        figures = row_figures("table_III_tasks_S3_S4", row)
        main[m] = {suite: {f: figures[f"{f}_{suite.upper()}"] for f in _MAIN_FIGURES}
                   for suite in MAIN_SUITES}
    modality = {m: row_figures("table_VI_modality_S4_grid", row)
                for m, row in PAPER_MODALITY_ROWS.items()}
    shared = paper_section("shared_control_ablation")
    return {"main": main, "main_notes": paper_section("table_III_tasks_S3_S4")["notes"],
            "modality": modality,
            "modality_notes": paper_section("table_VI_modality_S4_grid")["notes"],
            "shared_control_reduction": shared["remaining_distance_reduction_at_command"],
            "shared_control_notes": shared["notes"]}


PAPER: dict[str, Any] = paper_tasks()


PERCEPTION_TEXT = {
    "given": "ground truth (the simulator's scene graph and ego ellipses)",
    "perceived": "perceived (wrist-camera clouds after a look-around, rendered ego frames "
                 "through the tracker, views aligned by SIFT + PnP)",
}
DETECTOR_TEXT = {
    "rendered": "the segmentation render with the simulator's detection errors",
    "onnx": "the shipped ONNX segmenter on the rendered RGB (no true ids: identity from the "
            "alignment alone)",
}


@dataclass(frozen=True)
class Episode:
    suite: str
    task: str
    seed: int
    method: str
    shared_control: str | None = None
    speech: str = "text"
    perception: str = "given"
    detector: str = "rendered"  # the ego detector with perception "perceived": DETECTOR_TEXT
    model_latency_s: float | None = None  # None: the front-end's default
    intent: str | None = None  # ours' intent estimator (--intent); None: the paper's rule
    variant: str = "named"  # which suites: VARIANT_SUITES
    confirm: str = "paper"  # the confirmation protocol: CONFIRM_PROTOCOLS

    @property
    def suite_file(self) -> str:
        """The suite file played: the variant's file for S3 / S4, else ``suite``."""
        return VARIANT_SUITES.get(self.variant, {}).get(self.suite, self.suite)


def _run_episode(ep: Episode) -> dict[str, Any]:
    """One task run, as plain data (it crosses a process boundary)."""
    from glance_say_bt.harness.task_runner import run_task
    from glance_say_bt.harness.task_user import UserParams
    from glance_say_bt.harness.tasks import load_tasks
    t0 = time.perf_counter()
    task = load_tasks(ep.suite_file).task(ep.task)
    try:
        result = run_task(task, ep.seed, method=_frontend(ep), step_timeout_s=STEP_TIMEOUT_S,
                          shared_control=ep.shared_control, user=UserParams(speech=ep.speech),
                          perception=ep.perception, detector=ep.detector, intent=ep.intent,
                          confirm=ep.confirm)
    except Exception as exc:  # a crash is a result to report, not the end of the bench
        return {**ep.__dict__, "success": False, "steps": [], "task_s": None,
                "error": f"{type(exc).__name__}: {exc}", "wall_s": time.perf_counter() - t0}
    return {
        **ep.__dict__,
        "success": result.success,
        "task_s": result.duration_s if result.success else None,
        "steps": [s.__dict__ for s in result.steps],
        "error": None,
        "wall_s": time.perf_counter() - t0,
    }


def _frontend(ep: Episode) -> Any:
    """The episode's front-end, with its foundation model's latency where it has one."""
    from glance_say_bt.trees.frontends import make_frontend

    front = make_frontend(ep.method)
    if ep.model_latency_s is not None and hasattr(front, "with_model_latency"):
        front = front.with_model_latency(ep.model_latency_s)
    return front


def _rotation(tasks: Sequence[Any], seed: int, per_seed: int | None) -> list[Any]:
    """``per_seed`` tasks for this seed, rotating through the suite so that consecutive
    seeds cover it (``None``: every task)."""
    if per_seed is None or per_seed >= len(tasks):
        return list(tasks)
    return [tasks[(seed * per_seed + i) % len(tasks)] for i in range(per_seed)]


def _episodes(quick: bool, seeds: int, methods: Sequence[str], full: bool,
              speech: str = "text", perception: str = "given",
              model_latency_s: float | None = None,
              variants: Sequence[str] = ("named",), confirm: str = "paper") -> list[Episode]:
    from glance_say_bt.harness.tasks import load_tasks

    per_seed = PER_SEED_QUICK if quick else None if full else PER_SEED_DEFAULT
    work: list[Episode] = []
    for seed in range(seeds):
        for variant in variants:
            for suite in MAIN_SUITES:
                tasks = _rotation(load_tasks(VARIANT_SUITES[variant][suite]).tasks, seed,
                                  per_seed[suite] if per_seed else None)
                work += [Episode(suite, t.id, seed, m, variant=variant) for t in tasks
                         for m in methods if m in MAIN_METHODS]
        grid = _rotation(load_tasks(GRID_SUITE).tasks, seed,
                         per_seed[GRID_SUITE] if per_seed else None)
        work += [Episode(GRID_SUITE, t.id, seed, m) for t in grid for m in methods
                 if m in MODALITY_METHODS]
        if "ours" in methods:
            work += [Episode(GRID_SUITE, t.id, seed, "ours", "discrete") for t in grid]
    # the longest first, so the pool's last minutes are not one long run
    slow = {"freeview": 0, "mr_gui": 1, "glance_gaze": 1, "without_speech": 2}
    work = [replace(e, speech=speech, perception=perception, model_latency_s=model_latency_s,
                    confirm=confirm) for e in work]
    return sorted(work, key=lambda e: (slow.get(e.method, 3), e.suite != "s3"))


def _per_seed(runs: list[dict[str, Any]], metric: str) -> MeanStd:
    """``metric`` per seed (success rate, mean command or task duration), then over seeds."""
    values = []
    for seed in sorted({r["seed"] for r in runs}):
        mine = [r for r in runs if r["seed"] == seed]
        if metric == "success":
            values.append(float(np.mean([r["success"] for r in mine])))
        elif metric == "command_s":
            cmd = [s["command_s"] for r in mine for s in r["steps"] if s["command_s"] is not None]
            if cmd:
                values.append(float(np.mean(cmd)))
        elif metric == "task_s":
            done = [r["task_s"] for r in mine if r["task_s"] is not None]
            if done:
                values.append(float(np.mean(done)))
        elif metric == "remaining":
            ratio = [s["command_distance_m"] / s["start_distance_m"] for r in mine
                     for s in r["steps"] if s["command_distance_m"] is not None
                     and s["start_distance_m"]]
            if ratio:
                values.append(float(np.mean(ratio)))
    return MeanStd.of(values)


def paired(runs: list[dict[str, Any]], suite: str, method: str,
           variant: str = "named") -> dict[str, Any]:
    """``method`` against ours on the same episodes: task durations where both completed
    the same task on the same seed, command durations on the same step of the same task
    and seed where both have one, and the differences (``method`` − ours).

    The task-completeness table's task durations are means over each method's own
    completed tasks, so a method that completes only the short tasks looks fast there;
    this comparison holds the tasks fixed."""
    def by_episode(m: str) -> dict[tuple[str, int], dict[str, Any]]:
        return {(r["task"], r["seed"]): r for r in _select(runs, suite, m, variant=variant)}

    mine, ours = by_episode(method), by_episode("ours")
    both = sorted(set(mine) & set(ours))
    tasks = [(mine[k]["task_s"], ours[k]["task_s"]) for k in both
             if mine[k]["task_s"] is not None and ours[k]["task_s"] is not None]
    commands = [(a["command_s"], b["command_s"]) for k in both
                for a, b in zip(mine[k]["steps"], ours[k]["steps"], strict=False)
                if a["command_s"] is not None and b["command_s"] is not None]
    return {
        "episodes": len(tasks),
        "ours_faster": sum(1 for a, b in tasks if b < a),  # tasks ours finished sooner
        "task_s": MeanStd.of([a for a, _ in tasks]),
        "ours_task_s": MeanStd.of([b for _, b in tasks]),
        "delta_task_s": MeanStd.of([a - b for a, b in tasks]),
        "steps": len(commands),
        "command_s": MeanStd.of([a for a, _ in commands]),
        "ours_command_s": MeanStd.of([b for _, b in commands]),
        "delta_command_s": MeanStd.of([a - b for a, b in commands]),
    }


def _select(runs: list[dict[str, Any]], suite: str, method: str,
            shared_control: str | None = None, variant: str = "named") -> list[dict[str, Any]]:
    """The runs of one method on one suite (S3 / S4 of ``variant``; the grid has one)."""
    return [r for r in runs if r["suite"] == suite and r["method"] == method
            and r["shared_control"] == shared_control
            and (suite == GRID_SUITE or r.get("variant", "named") == variant)]


def _summary_key(name: str, variant: str) -> str:
    """``summary`` keys: ``main`` / ``paired`` for the named suites (as before the
    variants), ``main_gaze`` / ``paired_gaze`` for the gaze-dependent ones."""
    return name if variant == "named" else f"{name}_{variant}"


def _main_table(runs: list[dict[str, Any]], methods: Sequence[str], labels: dict[str, str],
                seeds: int, summary: dict[str, Any], variant: str = "named",
                confirm: str = "paper") -> ResultTable:
    """The task-completeness table (S3, S4 of ``variant``), with the paper's rows; fills
    ``summary["main"]`` (``"main_gaze"`` for the gaze-dependent suites)."""
    key = _summary_key("main", variant)
    summary[key] = {}
    suffix = "" if variant == "named" else ", gaze-dependent suites"
    main = ResultTable(
        title=f"Task completeness (S3 sequences, S4 occlusion/overlap{suffix}; {seeds} "
              f"seed(s); confirm {confirm})",
        columns=["method", "S3 success", "S3 command [s]", "S3 task [s]", "S4 success",
                 "S4 command [s]", "S4 task [s]"],
        caption=f"suites: {VARIANT_TEXT.get(variant, variant)}; confirmation protocol: "
                f"{CONFIRM_TEXT.get(confirm, confirm)}; mean ± std over seeds; paper rows: "
                "Glance-Say Table III, mean ± std over its participants (real robot and "
                "users, no confirmation step, its own tasks); FreeView is teleoperation there: "
                "no success rate, its task duration = its command duration; — = not reported",
    )
    for m in (m for m in methods if m in MAIN_METHODS):
        cells = []
        summary[key][m] = {}
        for suite in MAIN_SUITES:
            sel = _select(runs, suite, m, variant=variant)
            figs = {k: _per_seed(sel, k) for k in ("success", "command_s", "task_s")}
            summary[key][m][suite] = {**figs, "runs": len(sel)}
            cells += [figs["success"].fmt(2), figs["command_s"].fmt(1), figs["task_s"].fmt(1)]
        main.add(labels[m], *cells)
        if m in PAPER["main"]:
            p = PAPER["main"][m]
            main.add(f"  paper: {labels[m]}", *(figure_cell(p[s][f]) for s in MAIN_SUITES
                                                  for f in _MAIN_FIGURES))
    return main


def _paired_table(runs: list[dict[str, Any]], methods: Sequence[str], labels: dict[str, str],
                  summary: dict[str, Any], variant: str = "named") -> ResultTable:
    """Every main baseline paired with ours (:func:`paired`); fills ``summary["paired"]``
    (``"paired_gaze"``; empty without ours)."""
    suffix = "" if variant == "named" else " (gaze-dependent suites)"
    pairs = ResultTable(
        title=f"Paired with ours: the same task, seed and step{suffix}",
        columns=["method", "suite", "tasks both completed", "ours faster", "task [s] (ours)",
                 "Δ task [s]", "steps", "command [s] (ours)", "Δ command [s]"],
        caption="mean ± std over the pairs, not over seeds; Δ = method − ours (positive: "
                "ours is faster); the table above averages each method over its own "
                "completed tasks",
    )
    key = _summary_key("paired", variant)
    summary[key] = {}
    if "ours" in methods:
        for m in (m for m in methods if m in MAIN_METHODS and m != "ours"):
            summary[key][m] = {}
            for suite in MAIN_SUITES:
                pr = summary[key][m][suite] = paired(runs, suite, m, variant)
                pairs.add(labels[m], suite.upper(), pr["episodes"],
                          f"{pr['ours_faster']}/{pr['episodes']}",
                          f"{pr['task_s'].fmt(1)} ({pr['ours_task_s'].fmt(1)})",
                          pr["delta_task_s"].fmt(1), pr["steps"],
                          f"{pr['command_s'].fmt(1)} ({pr['ours_command_s'].fmt(1)})",
                          pr["delta_command_s"].fmt(1))
    return pairs


def _modality_table(runs: list[dict[str, Any]], methods: Sequence[str],
                    labels: dict[str, str], seeds: int, summary: dict[str, Any]) -> ResultTable:
    """The modality ablation on S4-grid; fills ``summary["modality"]``."""
    modality = ResultTable(
        title=f"Modality ablation on S4-grid (nine look-alike blocks; {seeds} seed(s))",
        columns=["method", "command [s]", "paper command [s]", "success", "paper success"],
        caption="w/o gaze: speech only, rows and columns said in words; w/o speech: "
                "sticky-glance + gaze buttons for the action and the answer; paper: "
                "Glance-Say Table VI, mean ± std (S4, 100 trials, 3x3 Duplo blocks)",
    )
    for m in (m for m in methods if m in MODALITY_METHODS):
        sel = _select(runs, GRID_SUITE, m)
        cmd, ok = _per_seed(sel, "command_s"), _per_seed(sel, "success")
        summary["modality"][m] = {"command_s": cmd, "success": ok, "runs": len(sel)}
        p = PAPER["modality"].get(m, {})
        modality.add(labels[m], cmd.fmt(2), figure_cell(p.get("command_s")),
                     ok.fmt(2), figure_cell(p.get("success")))
    return modality


def _shared_table(runs: list[dict[str, Any]], methods: Sequence[str],
                  summary: dict[str, Any]) -> ResultTable:
    """Continuous shared control against discrete on S4-grid; fills
    ``summary["shared_control"]`` (left empty without ours)."""
    shared = ResultTable(
        title="Shared control: remaining distance at the command (S4-grid)",
        columns=["mode", "remaining / start distance", "reduction vs discrete", "paper"],
        caption="gripper to the target object when the command is complete, over the "
                "distance at the step's start; discrete = no pre-command motion; paper: "
                "Glance-Say, nearly 40 % less remaining distance at the command against "
                "target-pose control",
    )
    if "ours" in methods:
        cont = _per_seed(_select(runs, GRID_SUITE, "ours"), "remaining")
        disc = _per_seed(_select(runs, GRID_SUITE, "ours", "discrete"), "remaining")
        reduction = 1.0 - cont.mean / disc.mean if cont.n and disc.n and disc.mean else None
        summary["shared_control"] = {"continuous": cont, "discrete": disc,
                                     "reduction": reduction}
        shared.add("continuous (ours)", cont.fmt(2),
                   "n/a" if reduction is None else f"{reduction:.0%}",
                   f"~{PAPER['shared_control_reduction']:.0%} less")
        shared.add("discrete (no pre-command motion)", disc.fmt(2), "—", "—")
    return shared


def _check_run_args(methods: Sequence[str], perception: str,
                    model_latency_s: float | None, variant: str = "both",
                    confirm: str = "paper", detector: str = "rendered") -> None:
    """``ValueError`` for an unknown method, perception mode, suite variant or protocol, or
    a negative latency."""
    unknown = [m for m in methods if m not in (*MAIN_METHODS, *MODALITY_METHODS)]
    if unknown:
        raise ValueError(f"unknown method(s) {', '.join(unknown)}; known: "
                         f"{', '.join(dict.fromkeys((*MAIN_METHODS, *MODALITY_METHODS)))}")
    if perception not in ("given", "perceived"):
        raise ValueError(f"perception must be 'given' or 'perceived', got {perception!r}")
    if detector not in DETECTOR_TEXT:
        raise ValueError(f"detector must be 'rendered' or 'onnx', got {detector!r}")
    if detector != "rendered" and perception != "perceived":
        raise ValueError(f"--detector {detector} is the ego view's detector on rendered frames: "
                         "it needs --perception perceived")
    if model_latency_s is not None and not model_latency_s >= 0:
        raise ValueError(f"model_latency_s must be >= 0, got {model_latency_s!r}")
    if variant not in (*VARIANTS, "both"):
        raise ValueError(f"suite variant must be 'gaze', 'named' or 'both', got {variant!r}")
    if confirm not in CONFIRM_PROTOCOLS:
        raise ValueError(f"confirm must be one of {', '.join(CONFIRM_PROTOCOLS)}, got "
                         f"{confirm!r}")


def _play(work: list[Episode], jobs: int | None, ray_address: str | None,
          console: Console) -> list[dict[str, Any]]:
    """The episodes on this machine's process pool, or on Ray when ``ray_address`` is given
    (``"local"``: a Ray on this machine)."""
    if ray_address is None:
        return run_parallel(_run_episode, work, jobs)
    from glance_say_bt.bench.ray_runs import run_on_ray

    return run_on_ray(_run_episode, work, ray_address, console=console, label="task runs")


def run(*, quick: bool, out_dir: Path | None, console: Console | None = None,
        seeds: int | None = None, methods: Sequence[str] | None = None,
        jobs: int | None = None, full: bool = False, speech: str = "text",
        perception: str = "given", model_latency_s: float | None = None,
        intent: str | None = None, variant: str = "both", confirm: str = "paper",
        ray_address: str | None = None, detector: str = "rendered") -> dict[str, Any]:
    """The benchmark. ``variant``: the S3/S4 suites played, ``"gaze"``, ``"named"`` or
    ``"both"``; ``confirm``: the confirmation protocol (:data:`CONFIRM_PROTOCOLS`);
    ``ray_address``: play the runs on Ray (``"local"`` or a cluster's address) instead of
    the process pool. Methods default to :data:`DEFAULT_METHODS`, every method with
    ``full`` or ``quick``."""
    from glance_say_bt.harness.task_user import UserParams
    from glance_say_bt.trees.frontends import MODEL_LATENCY_S, make_frontend

    console = console or Console()
    seeds = seeds or (1 if quick else 2)
    every = (*MAIN_METHODS, *[m for m in MODALITY_METHODS if m not in MAIN_METHODS])
    methods = tuple(methods or (every if full or quick else DEFAULT_METHODS))
    labels = {m: make_frontend(m).label for m in methods}
    t0 = time.perf_counter()
    _check_run_args(methods, perception, model_latency_s, variant, confirm, detector)
    if ray_address is not None:
        from glance_say_bt.bench.ray_runs import import_ray

        import_ray()  # name the missing extra before anything runs
    variants = VARIANTS if variant == "both" else (variant,)
    work = _episodes(quick, seeds, methods, full, speech, perception, model_latency_s,
                     variants, confirm)
    work = [replace(e, intent=intent, detector=detector) for e in work]  # --intent, --detector
    where = f"Ray ({ray_address})" if ray_address else f"up to {jobs or 'all'} cores"
    console.print(f"bench tasks: {len(work)} task runs ({seeds} seed(s), "
                  f"{len(methods)} methods, suites {'+'.join(variants)}, confirm {confirm}) "
                  f"on {where} ...")
    runs = _play(work, jobs, ray_address, console)

    summary: dict[str, Any] = {"main": {}, "modality": {}, "shared_control": {}}
    tables: list[ResultTable] = []
    for v in variants:
        tables.append(_main_table(runs, methods, labels, seeds, summary, v, confirm))
        pairs = _paired_table(runs, methods, labels, summary, v)
        if pairs.rows:
            tables.append(pairs)
    tables.append(_modality_table(runs, methods, labels, seeds, summary))
    tables.append(_shared_table(runs, methods, summary))
    for table in tables:
        table.render(console)
    user = UserParams(speech=speech).describe()
    console.print(f"perception: {PERCEPTION_TEXT[perception]}"
                  + (f"; ego detector: {DETECTOR_TEXT[detector]}" if perception == "perceived"
                     else ""))
    console.print(f"confirmation protocol: {CONFIRM_TEXT[confirm]}")
    latency = MODEL_LATENCY_S if model_latency_s is None else model_latency_s
    console.print(f"foundation-model latency (FAM-HRI's fusion, GlanceGaze's inference; "
                  f"assumed, no model runs offline): {latency:g} s")
    console.print("simulated user: " + "; ".join(f"{k}: {v}" for k, v in user.items()))
    errors = [f"{r['method']}/{r['suite']}/{r['task']}/{r['seed']}: {r['error']}"
              for r in runs if r["error"]]
    if errors:
        console.print(f"[yellow]{len(errors)} run(s) raised:[/] " + "; ".join(errors[:5]))
    result = {
        "benchmark": "tasks", "quick": quick, "full": full, "seeds": seeds,
        "methods": list(methods), "tasks_per_seed": None if full else
        (PER_SEED_QUICK if quick else PER_SEED_DEFAULT),
        "suite_variants": list(variants), "confirm": confirm,
        "confirm_protocol": CONFIRM_TEXT[confirm],
        "executor": f"ray {ray_address}" if ray_address else "process pool",
        "perception": PERCEPTION_TEXT[perception], "detector": detector,
        "model_latency_s": latency,
        "intent": intent or "sticky-glance",
        "user": user, "summary": summary, "paper": PAPER, "runs": runs,
        "tables": {t.title: {"columns": t.columns, "rows": t.rows} for t in tables},
        "errors": errors, "wall_s": time.perf_counter() - t0, "machine": machine_info(),
    }
    console.print(f"{len(runs)} runs in {result['wall_s']:.0f} s")
    if out_dir is not None:
        write_json(out_dir, "tasks", result)
        _plot(summary, labels, out_dir)
        console.print(f"wrote {out_dir / 'tasks.json'} and {out_dir / 'tasks.png'}")
    return result


def _plot(summary: dict[str, Any], labels: dict[str, str], out_dir: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 5, figsize=(20, 4))
    # the named suites' figures, or the gaze-dependent ones' when only those ran
    gaze = not summary["main"]
    main = summary.get("main_gaze", {}) if gaze else summary["main"]
    names = list(main)
    x = np.arange(len(names))
    for ax, (metric, title) in zip(axes[:3], (("success", "success rate"),
                                              ("command_s", "command duration [s]"),
                                              ("task_s", "task duration [s]")), strict=True):
        for i, suite in enumerate(MAIN_SUITES):
            cells = [main[m][suite][metric] for m in names]
            ax.bar(x + (i - 0.5) * 0.38, [c.mean if c.n else 0 for c in cells], 0.38,
                   yerr=[c.std if c.n else 0 for c in cells], label=suite.upper(), capsize=3)
        ax.set_xticks(x, [labels[m] for m in names], rotation=30, ha="right", fontsize=8)
        ax.set_title(title)
        ax.legend(fontsize=8)
    mod = summary["modality"]
    ax = axes[3]
    ax.bar(np.arange(len(mod)), [c["command_s"].mean if c["command_s"].n else 0
                                 for c in mod.values()],
           yerr=[c["command_s"].std if c["command_s"].n else 0 for c in mod.values()],
           capsize=3)
    ax.set_xticks(np.arange(len(mod)), [labels[m] for m in mod], rotation=30, ha="right",
                  fontsize=8)
    ax.set_title("S4-grid command duration [s]")
    ax = axes[4]
    pairs = summary.get("paired_gaze" if gaze else "paired", {})
    xp = np.arange(len(pairs))
    for i, suite in enumerate(MAIN_SUITES):
        cells = [pairs[m][suite]["delta_task_s"] for m in pairs]
        ax.bar(xp + (i - 0.5) * 0.38, [c.mean if c.n else 0 for c in cells], 0.38,
               yerr=[c.std if c.n else 0 for c in cells], label=suite.upper(), capsize=3)
    ax.axhline(0.0, color="black", linewidth=0.8)
    ax.set_xticks(xp, [labels[m] for m in pairs], rotation=30, ha="right", fontsize=8)
    ax.set_title("task duration − ours', same tasks [s]")
    ax.legend(fontsize=8)
    save_figure(fig, out_dir / "tasks.png")
