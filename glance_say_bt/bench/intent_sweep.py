"""``glance-say bench intent --sweep``: every intent method along the axes that separate them,
on two gaze models, run on Ray.

Why: on the default simulated episodes every method tracks at ~0.99, so ``bench intent``
alone cannot say where one method wins and another breaks. The sweep moves **one axis at a
time** around a default point (:data:`DEFAULT`: 0.7° noise, 0.3° bias σ, the Duplo grid's
size and 2° gaps, 10 °/s, 10 Hz, pursuit gain 0.9 with no lag, 15 blinks/min): tracker noise,
calibration bias, object size, the gap between outlines (down to touching and overlapping),
target speed, tracker rate, pursuit gain, pursuit lag and blink rate. Each point is scored
for every method (:func:`glance_say_bt.bench.intent.method_factories`, so methods added
there join the sweep by name) on every seed, on both the tuned-on simulator
(:mod:`glance_say_bt.sim.gaze`, "gaze") and an independent oculomotor model
(:mod:`glance_say_bt.sim.gaze_oculomotor`, "oculomotor"), with the trial scoring of
``bench intent`` (:mod:`glance_say_bt.bench.intent_metrics`).

Determinism: a work unit is one (model, axis, point, seed); its episodes' seed comes from
``SeedSequence(seed, spawn_key=(model, axis, point))`` and each method runs after numpy's
and Python's global generators are seeded from (seed, model, axis, point, method), so every
number depends only on the seeds, never on how Ray schedules the units; results are put back
in the units' order before they are summed. All methods see the same episodes (a paired
comparison).

It ends with where :data:`CHALLENGER` (sticky-glance+) stands against the best baseline at
each point (:func:`standing`: paired over seeds, a Student-t interval), so "at or above
every baseline" is a measured statement with its uncertainty, not a reading of the tables.

Ray (the ``ray`` install extra) is imported only here, only for a sweep; ``executor="local"``
runs the same units in-process (the tests' fast path, and ``--no-ray``).
"""

from __future__ import annotations

import math
import os
import random
import time
import zlib
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from glance_say_bt.bench import intent_metrics as metrics
from glance_say_bt.harness.results import MeanStd, ResultTable, machine_info, write_json
from glance_say_bt.sim import gaze, gaze_oculomotor
from glance_say_bt.sim.gaze import GazeEpisode

RAY_EXTRA = "ray"
RAY_REQUIREMENT = "ray>=2.9"
MODELS: tuple[str, ...] = ("gaze", "oculomotor")
#: the first model's outlines (mean semi-axes 1.7° × 1.3°) and centres (5.5° × 4.5°) leave
#: ~2° between neighbours; ``gap_deg`` moves the centres by ``gap - 2``
_DEFAULT_GAP_DEG, _DEFAULT_SPACING_DEG = 2.0, (5.5, 4.5)


class RayMissingError(ValueError):
    """Ray is not installed: the sweep names the extra to install (exit 2 at the CLI)."""


@dataclass(frozen=True)
class Conditions:
    """One point of the sweep: what the tracker, the eye and the scene are like."""

    noise_deg: float = 0.7  # tracker noise σ per axis
    bias_deg: float = 0.3  # calibration bias σ per axis (oculomotor: magnitude σ√2)
    size_scale: float = 1.0  # object outlines × this
    gap_deg: float = 2.0  # static grid: gap between neighbouring outlines (< 0: overlap)
    speed_deg_s: float = 10.0  # dynamic: target speed
    rate_hz: float = 10.0  # tracker rate
    pursuit_gain: float = 0.9
    pursuit_lag_s: float = 0.0  # the eye pursues where the target was this long ago
    blink_per_min: float = 15.0


DEFAULT = Conditions()


@dataclass(frozen=True)
class Axis:
    name: str
    field: str  # the Conditions field it moves
    label: str
    points: tuple[float, ...]
    quick_points: tuple[float, ...]


AXES: dict[str, Axis] = {
    a.name: a
    for a in (
        Axis("noise", "noise_deg", "tracker noise σ [°]", (0.5, 0.7, 1.0, 1.5, 2.0, 2.5),
             (0.5, 1.5, 2.5)),
        Axis("bias", "bias_deg", "calibration bias σ [°]", (0.0, 0.3, 0.6, 1.0, 1.5),
             (0.0, 0.6, 1.5)),
        Axis("size", "size_scale", "object size [× Duplo brick]", (0.5, 0.75, 1.0, 1.4, 1.8),
             (0.5, 1.0, 1.8)),
        Axis("spacing", "gap_deg", "gap between outlines [°] (0 touching, < 0 overlapping)",
             (3.0, 2.0, 1.0, 0.0, -1.0), (2.0, 0.0, -1.0)),
        Axis("speed", "speed_deg_s", "target speed [°/s]", (0.0, 10.0, 20.0, 30.0, 40.0),
             (0.0, 20.0, 40.0)),
        Axis("rate", "rate_hz", "tracker rate [Hz]", (10.0, 30.0, 50.0, 70.0, 90.0),
             (10.0, 30.0, 90.0)),
        Axis("gain", "pursuit_gain", "pursuit gain", (0.5, 0.65, 0.8, 0.9, 0.98),
             (0.5, 0.9)),
        Axis("lag", "pursuit_lag_s", "pursuit lag [s]", (0.0, 0.05, 0.1, 0.2, 0.3),
             (0.0, 0.3)),
        Axis("blink", "blink_per_min", "blink rate [/min]", (0.0, 15.0, 30.0, 45.0, 60.0),
             (0.0, 60.0)),
    )
}


@dataclass(frozen=True)
class SweepConfig:
    seeds: tuple[int, ...]
    axes: tuple[str, ...] = tuple(AXES)
    models: tuple[str, ...] = MODELS
    methods: tuple[str, ...] | None = None  # None: every method of bench intent
    n_trials: int = 8  # static selections per episode
    n_switches: int = 4  # dynamic pursuit switches per episode
    grace_s: float = 0.5
    quick: bool = False

    @classmethod
    def quick_config(cls) -> SweepConfig:
        return cls(seeds=(0,), n_trials=4, n_switches=2, quick=True)

    @classmethod
    def default(cls) -> SweepConfig:
        """3 seeds: 46 points × 2 models × 3 seeds = 276 units, 388 CPU-s measured with the
        14 methods of bench intent (the 90 Hz points cost ~9× a 10 Hz one): ≈ 3 min on 2
        cores with Ray's start-up, under the guide's 5 minutes for a bench."""
        return cls(seeds=tuple(range(3)))

    def points(self, axis: str) -> tuple[float, ...]:
        a = AXES[axis]
        return a.quick_points if self.quick else a.points


@dataclass(frozen=True)
class Unit:
    """One piece of work: every method on one (model, axis, point, seed)."""

    model: str
    axis: str
    point: int  # index into the axis's points
    value: float
    seed: int
    methods: tuple[str, ...]
    n_trials: int
    n_switches: int
    grace_s: float


def _code(name: str) -> int:
    """A name's stable number (Python's ``hash`` of a str changes per process)."""
    return zlib.crc32(name.encode())


def episode_seed(seed: int, model: str, axis: str, point: int) -> int:
    ss = np.random.SeedSequence(int(seed), spawn_key=(_code(model), _code(axis), int(point)))
    return int(ss.generate_state(1)[0])


def _seed_method(unit: Unit, method: str) -> None:
    key = (_code(unit.model), _code(unit.axis), unit.point, _code(method))
    state = np.random.SeedSequence(unit.seed, spawn_key=key).generate_state(2)
    np.random.seed(int(state[0]))  # noqa: NPY002 - a method's own draws, if it has any
    random.seed(int(state[1]))


def _internal_rate(rate_hz: float, at_least_hz: float) -> float:
    return rate_hz * math.ceil(at_least_hz / rate_hz - 1e-9)


def episodes(model: str, c: Conditions, seed: int, n_trials: int,
             n_switches: int) -> tuple[GazeEpisode, GazeEpisode]:
    """The static and the dynamic episode of one gaze model at conditions ``c``."""
    spacing = tuple(s + c.gap_deg - _DEFAULT_GAP_DEG for s in _DEFAULT_SPACING_DEG)
    if model == "gaze":
        eye = gaze.EyeModel(
            sample_rate_hz=c.rate_hz, internal_rate_hz=_internal_rate(c.rate_hz, 200.0),
            tracker_noise_deg=c.noise_deg, calibration_bias_sd_deg=c.bias_deg,
            pursuit_gain=c.pursuit_gain, pursuit_lag_s=c.pursuit_lag_s,
            blink_rate_per_min=c.blink_per_min,
        )
        static = gaze.simulate_static_episode(seed, n_trials=n_trials, eye=eye,
                                              spacing_deg=spacing, size_scale=c.size_scale)
        dynamic = gaze.simulate_dynamic_episode(seed, speed_deg_s=c.speed_deg_s,
                                                n_switches=n_switches, eye=eye,
                                                size_scale=c.size_scale)
        return static, dynamic
    if model == "oculomotor":
        om = gaze_oculomotor.OculomotorModel(
            sample_rate_hz=c.rate_hz, tracker_noise_deg=c.noise_deg,
            calibration_bias_deg=c.bias_deg * math.sqrt(2.0), pursuit_gain=c.pursuit_gain,
            pursuit_lag_s=c.pursuit_lag_s, blink_rate_per_min=c.blink_per_min,
        )
        static = gaze_oculomotor.simulate_static_episode(
            seed, n_trials=n_trials, model=om, spacing_deg=spacing, size_scale=c.size_scale)
        dynamic = gaze_oculomotor.simulate_dynamic_episode(
            seed, speed_deg_s=c.speed_deg_s, n_switches=n_switches, model=om,
            size_scale=c.size_scale)
        return static, dynamic
    raise ValueError(f"unknown gaze model {model!r}; choose from {', '.join(MODELS)}")


_ESTIMATORS: dict[str, Any] = {}  # per process: a method's estimator, set up once


def _estimator(name: str) -> Any:
    if name not in _ESTIMATORS:
        from glance_say_bt.bench.intent import method_factories

        est = method_factories()[name]()
        setup = getattr(est, "setup", None)
        if callable(setup):
            setup()
        _ESTIMATORS[name] = est
    return _ESTIMATORS[name]


def run_unit(unit: Unit) -> dict[str, Any]:
    """Score every method of ``unit`` on its two episodes: ``{"methods": {method:
    {"selection", "tracking", "samples"}}, "cpu_s": ...}`` (the trial function of
    ``bench intent``: run_episode and its metrics; ``cpu_s`` this process's CPU time on it,
    how the sweep is sized)."""
    cpu0 = time.process_time()
    c = replace(DEFAULT, **{AXES[unit.axis].field: unit.value})
    seed = episode_seed(unit.seed, unit.model, unit.axis, unit.point)
    static, dynamic = episodes(unit.model, c, seed, unit.n_trials, unit.n_switches)
    out: dict[str, dict[str, Any]] = {}
    for name in unit.methods:
        est = _estimator(name)
        _seed_method(unit, name)
        outcomes = metrics.selection_outcomes(static, metrics.run_episode(est, static).targets)
        rate = metrics.tracking_rate(dynamic, metrics.run_episode(est, dynamic).targets,
                                     unit.grace_s)
        out[name] = {
            "selection": metrics.selection_accuracy(outcomes),
            "tracking": rate,
            "samples": metrics.samples_to_select(outcomes),
        }
    return {"methods": out, "cpu_s": time.process_time() - cpu0}


def units(cfg: SweepConfig, methods: Sequence[str]) -> list[Unit]:
    return [
        Unit(model, axis, i, float(v), int(seed), tuple(methods), cfg.n_trials, cfg.n_switches,
             cfg.grace_s)
        for model in cfg.models
        for axis in cfg.axes
        for i, v in enumerate(cfg.points(axis))
        for seed in cfg.seeds
    ]


def resolve_methods(cfg: SweepConfig) -> list[str]:
    from glance_say_bt.bench.intent import method_factories

    known = list(method_factories())
    names = list(cfg.methods) if cfg.methods else known
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ValueError(f"--methods: unknown method(s) {unknown}; choose from {known}")
    return names


def parse_axes(text: str | None) -> tuple[str, ...]:
    """``--axes A,B`` → axis names, each checked (ValueError naming the bad one)."""
    if text is None:
        return tuple(AXES)
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    bad = [n for n in names if n not in AXES]
    if bad or not names:
        raise ValueError(f"--axes {text!r}: unknown axis {', '.join(bad) or '(none given)'}; "
                         f"choose from {','.join(AXES)}")
    return names


# --------------------------------------------------------------------------- executors
Executor = Callable[[list[Unit], Callable[[], None]], list[dict[str, Any]]]


def local_executor(work: list[Unit], advance: Callable[[], None]) -> list[dict[str, Any]]:
    """The units in-process, in order (tests; ``--no-ray``)."""
    out = []
    for u in work:
        out.append(run_unit(u))
        advance()
    return out


def import_ray() -> Any:
    try:
        import ray
    except ModuleNotFoundError:
        raise RayMissingError(
            f"bench intent --sweep runs on Ray, which is not installed: install the "
            f"'{RAY_EXTRA}' extra (pip install 'glance-say-bt[{RAY_EXTRA}]', i.e. "
            f"{RAY_REQUIREMENT}), or give --no-ray to run the sweep in this process"
        ) from None
    return ray


def ray_executor(address: str | None = None) -> Executor:
    """Units as Ray tasks on a local Ray (one CPU per core) or the cluster at ``address``;
    results stream back through ``ray.wait`` and are returned in the units' order."""

    def execute(work: list[Unit], advance: Callable[[], None]) -> list[dict[str, Any]]:
        ray = import_ray()
        started = not ray.is_initialized()
        if started:
            kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                                      "configure_logging": False}
            if address:
                ray.init(address=address, **kwargs)
            else:
                ray.init(num_cpus=os.cpu_count() or 1, **kwargs)
        try:
            task = ray.remote(num_cpus=1)(run_unit)
            index = {task.remote(u): k for k, u in enumerate(work)}
            results: list[Any] = [None] * len(work)
            pending = list(index)
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                for ref in done:
                    results[index[ref]] = ray.get(ref)
                    advance()
            return results
        finally:
            if started:
                ray.shutdown()

    return execute


# --------------------------------------------------------------------------- the sweep
def run(cfg: SweepConfig, executor: Executor, console: Console | None = None) -> dict[str, Any]:
    """Every unit through ``executor``, summed per (model, axis, point, method)."""
    console = console or Console()
    methods = resolve_methods(cfg)
    work = units(cfg, methods)
    with Progress(TextColumn("[bold]intent sweep[/]"), BarColumn(), MofNCompleteColumn(),
                  TextColumn("units"), TimeElapsedColumn(), console=console,
                  transient=True) as progress:
        bar = progress.add_task("units", total=len(work))
        results = executor(work, lambda: progress.advance(bar))
    return summarise(cfg, methods, work, results)


def summarise(cfg: SweepConfig, methods: Sequence[str], work: Sequence[Unit],
              results: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The JSON-able result; per point and method, mean ± std over seeds."""
    pooled: dict[tuple[str, str, int, str], dict[str, list]] = {}
    for u, res in zip(work, results, strict=True):
        for name, r in res["methods"].items():
            p = pooled.setdefault((u.model, u.axis, u.point, name),
                                  {"selection": [], "tracking": [], "samples": []})
            p["selection"].append(r["selection"])
            p["tracking"].append(r["tracking"])
            p["samples"].extend(r["samples"])
    axes: dict[str, Any] = {}
    for axis in cfg.axes:
        pts = cfg.points(axis)
        per_model: dict[str, Any] = {}
        for model in cfg.models:
            per_model[model] = {
                name: [_cell(pooled[(model, axis, i, name)]) for i in range(len(pts))]
                for name in methods
            }
        axes[axis] = {"label": AXES[axis].label, "field": AXES[axis].field,
                      "points": list(pts), "default": getattr(DEFAULT, AXES[axis].field),
                      "models": per_model}
    return {
        "benchmark": "intent --sweep",
        "config": {"seeds": list(cfg.seeds), "axes": list(cfg.axes), "models": list(cfg.models),
                   "methods": list(methods), "n_trials": cfg.n_trials,
                   "n_switches": cfg.n_switches, "grace_s": cfg.grace_s, "quick": cfg.quick,
                   "default_point": asdict(DEFAULT), "units": len(work)},
        "axes": axes,
        # CPU seconds of the units alone (Ray's start-up and the driver not counted)
        "cpu_s": {"total": float(sum(r["cpu_s"] for r in results)),
                  "by_axis": {a: float(sum(r["cpu_s"] for u, r in zip(work, results,
                                                                     strict=True)
                                           if u.axis == a)) for a in cfg.axes}},
        "machine": machine_info(),
    }


def _cell(p: dict[str, list]) -> dict[str, Any]:
    samples = np.asarray(p["samples"], dtype=float)
    return {
        "tracking_rate": MeanStd.of(p["tracking"]).as_json(),
        "selection_accuracy": MeanStd.of(p["selection"]).as_json(),
        "samples_median": float(np.median(samples)) if samples.size else None,
        # one value per seed, in the seeds' order: what the paired comparison needs
        "per_seed": {"tracking_rate": [_finite(v) for v in p["tracking"]],
                     "selection_accuracy": [_finite(v) for v in p["selection"]]},
    }


def _finite(v: float) -> float | None:
    return float(v) if v is not None and math.isfinite(v) else None


# --------------------------------------------------------------------------- standing
#: the method the sweep holds against every baseline, and the confidence of its intervals
CHALLENGER, CONFIDENCE = "sticky-glance+", 0.95
_METRICS = (("tracking_rate", "tracking"), ("selection_accuracy", "selection"))


def _baselines(methods: Sequence[str]) -> list[str]:
    from glance_say_bt.bench.intent import method_config

    return [m for m in methods if method_config(m) in ("tuned", "paper")]


def standing(result: dict[str, Any], method: str = CHALLENGER,
             confidence: float = CONFIDENCE) -> dict[str, Any] | None:
    """``method`` against the best baseline (tuned or as in the paper, the best mean at that
    point) at every point, model and metric: the paired difference over seeds, its mean and
    the half-width of its two-sided Student-t interval. ``above``: the mean difference is
    ≥ 0; ``tie``: below 0 but the interval reaches 0; ``below``: the interval is below 0
    (with one seed there is no interval: below means below). ``None`` when ``method`` or
    every baseline was left out of the sweep."""
    from scipy import stats

    methods = result["config"]["methods"]
    rivals = _baselines(methods)
    if method not in methods or not rivals:
        return None
    cells = []
    for axis, a in result["axes"].items():
        for model, rows in a["models"].items():
            for i, value in enumerate(a["points"]):
                for key, short in _METRICS:
                    best = max(rivals, key=lambda r, i=i, key=key: _mean(rows[r][i][key]))
                    ours = rows[method][i]["per_seed"][key]
                    theirs = rows[best][i]["per_seed"][key]
                    diff = np.array([o - t for o, t in zip(ours, theirs, strict=True)
                                     if o is not None and t is not None], dtype=float)
                    if diff.size == 0:
                        continue
                    mean = float(diff.mean())
                    half = (float(stats.t.ppf(0.5 + confidence / 2, diff.size - 1)
                                  * diff.std(ddof=1) / math.sqrt(diff.size))
                            if diff.size > 1 else None)
                    verdict = ("above" if mean >= 0 else
                               "tie" if half is not None and mean + half >= 0 else "below")
                    cells.append({"model": model, "axis": axis, "value": value,
                                  "metric": short, "best": best, "diff": mean,
                                  "half_width": half, "n": int(diff.size), "verdict": verdict})
    return {"method": method, "confidence": confidence, "cells": cells}


def standing_table(st: dict[str, Any]) -> ResultTable:
    """How many points ``method`` is above, tied with and below the best baseline, per model
    and metric, and every point where it is not above."""
    table = ResultTable(
        title=f"{st['method']} against the best baseline at each point (paired over seeds, "
        f"{st['confidence']:.0%} interval)",
        columns=["model", "metric", "above", "tie", "below", "not above: axis value "
                 "(best baseline) difference ± half-width"],
        caption="above: mean difference ≥ 0; tie: below 0, the interval reaching 0; below: "
        "the interval below 0. Best baseline: the highest mean at that point, tuned or as "
        "in the paper",
    )
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for c in st["cells"]:
        groups.setdefault((c["model"], c["metric"]), []).append(c)
    for (model, metric), cells in groups.items():
        count = {v: sum(c["verdict"] == v for c in cells) for v in ("above", "tie", "below")}
        behind = "; ".join(
            f"{c['axis']} {c['value']:g} ({c['best']}) {c['diff']:+.3f}"
            + ("" if c["half_width"] is None else f" ± {c['half_width']:.3f}")
            + ("" if c["verdict"] == "tie" else " BELOW")
            for c in cells if c["verdict"] != "above") or "—"
        table.add(model, metric, str(count["above"]), str(count["tie"]), str(count["below"]),
                  behind)
    return table


def _mean(value: dict[str, Any]) -> float:
    m = value["mean"]
    return math.nan if m is None else float(m)


def axis_table(result: dict[str, Any], axis: str) -> ResultTable:
    """One axis: a row per (model, method), a column per point; cells "tracking / selection
    / median samples"."""
    a = result["axes"][axis]
    cols = [f"{v:g}" + (" (default)" if v == a["default"] else "") for v in a["points"]]
    n_seeds = len(result["config"]["seeds"])
    table = ResultTable(
        title=f"Intent sweep: {a['label']} ({n_seeds} seeds; the other axes at the default)",
        columns=["model", "method", *cols],
        caption="cells: tracking rate / selection accuracy / median samples to select, "
        "means over seeds; gaze = the simulator the methods were tuned on, oculomotor = "
        "the independent model (sim/gaze_oculomotor.py)",
    )
    for model, rows in a["models"].items():
        for name, cells in rows.items():
            table.add(model, name, *(_fmt_cell(c) for c in cells))
    return table


def _fmt_cell(c: dict[str, Any]) -> str:
    med = c["samples_median"]
    return (f"{_mean(c['tracking_rate']):.2f} / {_mean(c['selection_accuracy']):.2f} / "
            + ("–" if med is None else f"{med:g}"))


def plot_axis(result: dict[str, Any], axis: str, out_path: Path) -> Path:
    """Each method's tracking and selection along one axis, a column per gaze model."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a = result["axes"][axis]
    models = list(a["models"])
    fig, axs = plt.subplots(2, len(models), figsize=(5.2 * len(models), 7.0), sharex=True,
                            squeeze=False)
    methods = list(a["models"][models[0]])
    styles = {n: (plt.get_cmap("tab10")(i % 10), ("-", "--", ":")[i // 10 % 3])
              for i, n in enumerate(methods)}
    for col, model in enumerate(models):
        for row, (key, title) in enumerate((("tracking_rate", "tracking rate"),
                                            ("selection_accuracy", "selection accuracy"))):
            ax = axs[row, col]
            for name in methods:
                ys = [_mean(c[key]) for c in a["models"][model][name]]
                colour, ls = styles[name]
                ax.plot(a["points"], ys, marker="o", ms=3, lw=1.3, color=colour, ls=ls,
                        label=name)
            ax.axvline(a["default"], color="grey", lw=0.7, ls=":")
            ax.set_title(f"{model}: {title}", fontsize=10)
            ax.set_ylim(-0.02, 1.02)
            ax.grid(alpha=0.3)
        axs[1, col].set_xlabel(a["label"])
    handles, labels = axs[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(6, len(methods)), fontsize=8)
    fig.suptitle(f"Intent sweep along {a['label']} (dotted: the default point)", fontsize=11)
    fig.tight_layout(rect=(0, 0.1, 1, 0.96))  # room for the legend below
    out_path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_path, dpi=100)
    plt.close(fig)
    return out_path


def main(*, quick: bool, out_dir: Path, n_seeds: int | None = None,
         methods: Iterable[str] | None = None, axes: str | None = None,
         ray_address: str | None = None, use_ray: bool = True,
         console: Console | None = None) -> dict[str, Any]:
    console = console or Console()
    cfg = SweepConfig.quick_config() if quick else SweepConfig.default()
    cfg = replace(cfg, axes=parse_axes(axes), methods=tuple(methods) if methods else None)
    if n_seeds is not None:
        if n_seeds < 1:
            raise ValueError(f"--seeds must be >= 1, got {n_seeds}")
        cfg = replace(cfg, seeds=tuple(range(n_seeds)))
    resolve_methods(cfg)  # name a bad --methods before Ray starts
    if use_ray:
        import_ray()
    executor = ray_executor(ray_address) if use_ray else local_executor
    t0 = time.perf_counter()  # the sweep's wall time, Ray's start-up included
    result = run(cfg, executor, console)
    result["wall_s"] = time.perf_counter() - t0
    result["executor"] = ("ray " + (ray_address or "local")) if use_ray else "local"
    for axis in cfg.axes:
        axis_table(result, axis).render(console)
    result["standing"] = standing(result)
    if result["standing"] is not None:
        standing_table(result["standing"]).render(console)
    json_path = write_json(out_dir, "intent_sweep", result)
    pngs = [plot_axis(result, axis, out_dir / f"intent_sweep_{axis}.png") for axis in cfg.axes]
    console.print(f"{result['config']['units']} units: {result['cpu_s']['total']:.0f} CPU-s "
                  f"in the units, {result['wall_s']:.0f} s wall ({result['executor']})")
    console.print(f"wrote {json_path} and {len(pngs)} plots ({pngs[0].name} …)")
    return result
