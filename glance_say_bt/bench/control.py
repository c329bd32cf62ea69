"""``glance-say bench control``: does the shared-control arm start closer, and finish sooner?

Seeded closed-loop episodes on the MuJoCo twin. Per seed: a layout of the packaged
``tabletop`` scene (cup, bowl, can, bottle, box, block, placed at random), a target drawn
among :data:`TARGETS` (cup, can, bottle, box: the graspable ones but the block, which the
pick primitive itself cannot pick yet), a phrasing of the pick command
("pick it up", "pick that up", "pick up the cup", "grab the cup"; the first two leave the
object to gaze) and the user's glance start, uniform in :data:`GLANCE_START_S` (the user
model states no distribution for when a task begins; this spreads it over a second). The
user is :func:`glance_say_bt.sim.user.closed_loop_user`: the eye model looks at the target's
outline as the moving head's ego view sees it, the command is spoken after the model's own
lognormal delay once the eye has landed (median 1.0 s, log-σ 0.35, words at 2.5/s, heard
when the last word ends), and the robot's confirmation is answered truthfully (a "no" to a
wrong offer makes the tree offer the next candidate). The whole root tree runs
(:class:`glance_say_bt.trees.root.Session`, 20 Hz), unchanged but for ``shared_control``.

The three conditions, exactly as the tree builds them (``trees/dialogue.py``,
``trees/shared_control.py``):

* ``continuous`` — the paper. While waiting for the command, ``AssistBeforeCommand`` runs
  beside ``HearCommand`` and drives the TCP at ``v_pre = (Σ c_i v_max / |I*|) σ_e u``
  toward the confidence-weighted virtual target of sticky-glance's current intents. After
  the command, ``CommitToTarget`` moves at ``v_post = v_max σ_e u`` to the offered
  object's pre-grasp position, then a ``move_to`` aligns the last 3 cm and the
  orientation; then "Shall I …?", then the pick plan. Both laws run the speed schedule of
  :mod:`glance_say_bt.control.shared` (``v_max`` 0.10 m/s near the target, up to 0.20 m/s
  from 0.20 m out).
* ``discrete`` — a FAM-HRI-like trigger: no motion before the command; after it the same
  ``CommitToTarget`` (same law, same speed schedule, same pre-grasp) as ``continuous``.
* ``off`` — no shared control at all: no motion before the command; after it
  ``HoverAbove`` sends one plain ``move_to`` (the backend's straight-line ruckig path, up
  to its 0.8 m/s cap) to 15 cm above the offered object's top, keeping the home
  orientation; then the question and the same pick plan (which does its own approach).

So ``discrete`` and ``off`` both stand still until the command — the remaining distance at
command time is the same for both, which is the paper's "no pre-command motion" — and they
differ only after it (``off`` moves faster, to a hover point instead of the pre-grasp).

Measured per episode: the remaining distance from the TCP to the target's pre-grasp
position (``P_g`` of the law, :func:`glance_say_bt.control.shared.pregrasp_pose`) on the
tick the command is heard; time to grasp (command heard → the backend first reports the
target held, from finger contacts and width); task duration (glance start → the tree's
outcome ``done``); success from the physics state after the arm is home (the target held
and at least :data:`LIFT_SUCCESS_M` above where it stood); the TCP path and the distance
over time (10 Hz). Figures are mean ± std over seeds; reductions are paired per seed.
Timing: one shared-control step (the law plus the safety filter, ten intents), IK solves
warm and cold, and the real-time factor of the physics stepped headless without rendering
(arm moving, scene graph synced each step) and of the whole closed loop.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console

from glance_say_bt.bench.paper import paper_section
from glance_say_bt.harness.results import (
    MeanStd,
    ResultTable,
    machine_info,
    run_parallel,
    save_figure,
    worker_count,
    write_json,
)

CONDITIONS: tuple[str, ...] = ("continuous", "discrete", "off")
SCENE = "tabletop"
#: graspable objects of SCENE that the pick primitive itself can pick: the 2.4 cm block is
#: left out while ``pick(block)`` fails in the primitive itself (bench primitives' pick of
#: the block: the approach blocked by contact on 3 of seeds 0-3; here it failed in every
#: condition alike, which says nothing about shared control)
TARGETS: tuple[str, ...] = ("cup", "can", "bottle", "box")
COMMANDS: tuple[str, ...] = ("pick it up", "pick that up", "pick up the {label}",
                             "grab the {label}")
GLANCE_START_S = (0.3, 1.3)  # uniform: when the user starts wanting the target
RATE_HZ = 20.0
TRACE_EVERY = 2  # ticks per stored trace sample (10 Hz)
MAX_SIM_S = 60.0  # per episode; an interaction still running then has failed
LIFT_SUCCESS_M = 0.05
QUICK_SEEDS, DEFAULT_SEEDS = 3, 30

#: The Glance-Say paper's figure (its shared-control ablation, from the packaged figures,
#: bench/paper.py): nearly 40 % less remaining distance at command time against target-pose
#: control. Its tables give no task-duration reduction (its v1 abstract's "nearly 10 %" is
#: not among them), so that row prints "—".
PAPER: dict[str, Any] = {
    "distance_reduction":
        paper_section("shared_control_ablation")["remaining_distance_reduction_at_command"],
    "duration_reduction": None,
    "notes": paper_section("shared_control_ablation")["notes"],
}
TARGETS_TIMING: dict[str, float] = {"control_step_us": 100.0, "ik_ms": 1.0, "real_time_factor": 1.0}


@dataclass(frozen=True)
class EpisodeSpec:
    """What one seed fixes, the same for every condition (a paired comparison)."""

    seed: int
    target: str
    command: str
    glance_start_s: float


def episode_spec(seed: int) -> EpisodeSpec:
    """The target, phrasing and glance start of ``seed`` (the layout is ``SCENE`` at
    ``seed``); its own RNG stream, so it does not depend on the user's."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an int >= 0, got {seed!r}")
    rng = np.random.default_rng([int(seed), 0xC0])
    target = TARGETS[int(rng.integers(len(TARGETS)))]
    command = COMMANDS[int(rng.integers(len(COMMANDS)))].format(label=target)
    start = float(rng.uniform(*GLANCE_START_S))
    return EpisodeSpec(int(seed), target, command, round(start, 3))


def _check_condition(condition: str) -> None:
    if condition not in CONDITIONS:
        raise ValueError(f"condition must be one of {CONDITIONS}, got {condition!r}")


def run_episode(
    condition: str, seed: int, *, max_sim_s: float = MAX_SIM_S, trace: bool = True
) -> dict[str, Any]:
    """One closed-loop interaction on the layout of ``seed`` under ``condition``."""
    _check_condition(condition)
    spec = episode_spec(seed)
    from glance_say_bt.control.shared import pregrasp_pose
    from glance_say_bt.sim.twin import make_twin
    from glance_say_bt.sim.user import Task, closed_loop_user
    from glance_say_bt.trees.root import Session

    wall0 = time.perf_counter()
    twin = make_twin(SCENE, seed=spec.seed)
    target = spec.target
    z0 = float(twin.world.body_pose(target).pos_m[2])
    layout = {
        o.id: [round(o.pose.pos_m[0], 4), round(o.pose.pos_m[1], 4),
               round(0.5 * max(o.size_m[0], o.size_m[1]), 4)]
        for o in twin.scene.objects() if o.label != "bead"
    }
    user, view = closed_loop_user(
        twin.clock, spec.seed,
        tasks=[Task(target, spec.command, spec.glance_start_s)], scene=twin.scene,
    )
    session = Session.create(twin.ctx, user, view, user, shared_control=condition)
    robot, scene, clock = twin.robot, twin.scene, twin.clock
    rec: dict[str, Any] = {"t": [], "ee": [], "d": []}
    state: dict[str, Any] = {"cmd_s": None, "d_cmd": None, "path_cmd": None, "grasp_s": None,
                             "done_s": None, "path": 0.0, "last_ee": None, "start_d": None}

    def on_tick(s: Session) -> None:
        now = clock.now_s()
        ee = robot.ee_pose().pos_m
        d = math.dist(ee, pregrasp_pose(scene.object(target)).pos_m)
        if state["last_ee"] is not None:
            state["path"] += math.dist(ee, state["last_ee"])
        state["last_ee"] = ee
        if state["start_d"] is None:
            state["start_d"] = d
        if state["cmd_s"] is None and user.command_times and now >= user.command_times[0][1]:
            state["cmd_s"], state["d_cmd"], state["path_cmd"] = now, d, state["path"]
        if state["grasp_s"] is None and robot.holding() == target:
            state["grasp_s"] = now
        if state["done_s"] is None and s.outcome == "done":
            state["done_s"] = now
        if trace and s.ticks % TRACE_EVERY == 0:
            rec["t"].append(round(now, 3))
            rec["ee"].append([round(v, 4) for v in ee])
            rec["d"].append(round(d, 4))

    session.on_tick.append(on_tick)
    error = None
    try:
        session.run_until(session.interaction_over, int(max_sim_s * RATE_HZ))
    except Exception as exc:  # a crash is a failed episode with its reason, not a lost run
        error = f"{type(exc).__name__}: {exc}"
    finally:
        session.close()
    held = robot.holding()
    lift_m = float(twin.world.body_pose(target).pos_m[2]) - z0
    checks = {f"holding {target}": held == target,
              f"{target} lifted >= {LIFT_SUCCESS_M:.2f} m": lift_m >= LIFT_SUCCESS_M}
    cmd_s = state["cmd_s"]  # None: never heard; undefined figures are None (valid JSON)
    return {
        "condition": condition,
        **asdict(spec),
        "success": error is None and all(checks.values()),
        "failed_checks": [k for k, ok in checks.items() if not ok],
        "outcome": session.outcome,
        "error": error or (session.errors[0][1] if session.errors else None),
        "held": held,
        "lift_m": lift_m,
        "on_target_s": user.command_times[0][0] if user.command_times else None,
        "command_s": cmd_s,
        "start_distance_m": state["start_d"],
        "distance_at_command_m": state["d_cmd"],
        "path_before_command_m": state["path_cmd"],
        "grasped_at_s": state["grasp_s"],
        "done_at_s": state["done_s"],
        "time_to_grasp_s": state["grasp_s"] - cmd_s
        if cmd_s is not None and state["grasp_s"] is not None else None,
        "duration_s": state["done_s"] - spec.glance_start_s
        if state["done_s"] is not None else None,
        "offers": len(user.answers),
        "answers": [a.answer for a in user.answers],
        "sim_s": clock.now_s(),
        "wall_s": time.perf_counter() - wall0,
        "layout": layout,
        "trace": {"t_s": rec["t"], "ee_m": rec["ee"], "distance_m": rec["d"]} if trace else None,
    }


def _run_one(args: tuple[str, int]) -> dict[str, Any]:
    return run_episode(*args)


# --------------------------------------------------------------------------- timing
def physics_real_time_factor(sim_s: float = 6.0) -> dict[str, float]:
    """Simulated over wall seconds of the twin's step (1 kHz physics, servo streaming,
    scene-graph sync), headless and not rendering, with the arm moving to an object's
    pre-grasp and back home at 20 Hz steps."""
    from glance_say_bt.control.shared import pregrasp_pose
    from glance_say_bt.robot.backend import GoalStatus
    from glance_say_bt.sim.twin import make_twin

    twin = make_twin(SCENE, seed=0)
    robot = twin.robot
    goals = [pregrasp_pose(twin.scene.object("can")), robot.home_pose]
    dt_s = 1.0 / RATE_HZ
    wall = 0.0
    steps = round(sim_s * RATE_HZ)
    robot.move_to(goals[0])
    k = 1
    for _ in range(steps):
        t0 = time.perf_counter()
        twin.step(dt_s)
        wall += time.perf_counter() - t0
        if robot.goal_status() != GoalStatus.RUNNING:
            robot.move_to(goals[k % 2])
            k += 1
    return {"sim_s": steps * dt_s, "wall_s": wall, "real_time_factor": steps * dt_s / wall,
            "goals_reached": k - 1}


def measure_timing(quick: bool) -> dict[str, Any]:
    """The control-step, IK and real-time-factor figures (in this process, alone)."""
    from glance_say_bt.control.shared import time_control_step_us
    from glance_say_bt.robot.ik import solve_time_stats

    time_control_step_us(10, 200)  # warm the code paths
    step_us = [time_control_step_us(10, 2000 if quick else 5000, rng=np.random.default_rng(k))
               for k in range(3)]
    ik = solve_time_stats(samples=40 if quick else 200)
    return {
        "control_step_us": min(step_us),  # best of three runs of thousands of steps
        "control_step_us_runs": step_us,
        "ik_ms": {kind: {"median": v["median_s"] * 1e3, "p95": v["p95_s"] * 1e3,
                         "converged": v["converged"]} for kind, v in ik.items()},
        "physics": physics_real_time_factor(3.0 if quick else 8.0),
    }


# --------------------------------------------------------------------------- summary
def _values(eps: Sequence[dict[str, Any]], key: str) -> list[float]:
    return [math.nan if e[key] is None else float(e[key]) for e in eps]


def paired_reduction(ours: Sequence[float], base: Sequence[float]) -> dict[str, Any]:
    """``1 − ours/base`` per seed (pairs with both finite and ``base > 0``) as mean ± std,
    and the reduction of the means over those pairs."""
    pairs = [(a, b) for a, b in zip(ours, base, strict=True)
             if math.isfinite(a) and math.isfinite(b) and b > 0]
    per = [1.0 - a / b for a, b in pairs]
    of_means = (1.0 - float(np.mean([a for a, _ in pairs])) / float(np.mean([b for _, b in pairs]))
                if pairs else None)
    return {"per_seed": MeanStd.of(per), "of_means": of_means, "pairs": len(pairs)}


def summarise(episodes: Sequence[dict[str, Any]], seeds: Sequence[int]) -> dict[str, Any]:
    by: dict[str, list[dict[str, Any]]] = {}
    for cond in CONDITIONS:
        eps = {e["seed"]: e for e in episodes if e["condition"] == cond}
        by[cond] = [eps[s] for s in seeds if s in eps]
    per: dict[str, Any] = {}
    for cond, eps in by.items():
        if not eps:
            continue
        per[cond] = {
            "runs": len(eps),
            "successes": sum(bool(e["success"]) for e in eps),
            "distance_at_command_m": MeanStd.of(_values(eps, "distance_at_command_m")),
            "start_distance_m": MeanStd.of(_values(eps, "start_distance_m")),
            "path_before_command_m": MeanStd.of(_values(eps, "path_before_command_m")),
            "time_to_grasp_s": MeanStd.of(_values(eps, "time_to_grasp_s")),
            "duration_s": MeanStd.of(_values(eps, "duration_s")),
            "first_offer_right": sum(e["answers"][:1] == ["yes"] for e in eps),
            "sim_s": MeanStd.of(_values(eps, "sim_s")),
            "wall_s": MeanStd.of(_values(eps, "wall_s")),
            "real_time_factor": sum(_values(eps, "sim_s")) / sum(_values(eps, "wall_s")),
            "failures": [{k: e[k] for k in ("seed", "target", "command", "failed_checks",
                                            "outcome", "error", "answers")}
                         for e in eps if not e["success"]],
        }
    reductions: dict[str, Any] = {}
    if by.get("continuous"):
        for base in ("discrete", "off"):
            if len(by.get(base, ())) != len(by["continuous"]):
                continue
            reductions[base] = {
                "distance_at_command": paired_reduction(
                    _values(by["continuous"], "distance_at_command_m"),
                    _values(by[base], "distance_at_command_m")),
                "time_to_grasp": paired_reduction(_values(by["continuous"], "time_to_grasp_s"),
                                                  _values(by[base], "time_to_grasp_s")),
                "duration": paired_reduction(_values(by["continuous"], "duration_s"),
                                             _values(by[base], "duration_s")),
            }
    return {"conditions": per, "reductions": reductions}


def measure(seeds: Sequence[int], jobs: int | None = None, *, quick: bool = False,
            conditions: Sequence[str] = CONDITIONS) -> dict[str, Any]:
    """Every (condition, seed) episode (over ``jobs`` processes), then the timing figures
    alone in this process, so they do not share the cores with episodes."""
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds must name at least one seed")
    for s in seeds:
        episode_spec(s)  # validates
    for c in conditions:
        _check_condition(c)
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        raise ValueError(f"jobs must be an int >= 1, got {jobs!r}")
    work = [(c, s) for s in seeds for c in conditions]
    jobs = worker_count(jobs, len(work))
    wall0 = time.perf_counter()
    episodes = run_parallel(_run_one, work, jobs)
    episodes_wall_s = time.perf_counter() - wall0
    timing = measure_timing(quick)
    return {
        "benchmark": "control",
        "scene": SCENE,
        "seeds": seeds,
        "conditions_run": list(conditions),
        "user": {"glance_start_s_uniform": list(GLANCE_START_S), "commands": list(COMMANDS),
                 "targets": list(TARGETS),
                 "command_delay": "SpeechBehaviour default: lognormal, median 1.0 s, "
                                  "log-sd 0.35, after the eye lands on the target"},
        **summarise(episodes, seeds),
        "timing": timing,
        "paper": PAPER,
        "targets": TARGETS_TIMING,
        "episodes": episodes,
        "episodes_wall_s": episodes_wall_s,
        "wall_s": time.perf_counter() - wall0,
        "jobs": jobs,
        "machine": machine_info(),
    }


# --------------------------------------------------------------------------- output
def _pct(m: MeanStd) -> str:
    return "n/a" if m.n == 0 else f"{100 * m.mean:.0f} ± {100 * m.std:.0f}"


def _paper_pct(value: float | None) -> str:
    return "—" if value is None else f"≈ {100 * value:.0f}"


def _reduction_cell(r: dict[str, Any]) -> str:
    of_means = "n/a" if r["of_means"] is None else f"{100 * r['of_means']:.0f}"
    return f"{_pct(r['per_seed'])} ({of_means})"


def table(result: dict[str, Any]) -> ResultTable:
    """The one table: episode figures per condition, reductions beside the paper's, timing
    beside the targets."""
    n = len(result["seeds"])
    t = ResultTable(
        title=f"Shared control on the MuJoCo twin ('{result['scene']}', {n} seeded episodes "
        "per condition, simulated user)",
        columns=["figure", "ours", "paper", "target"],
        caption="mean ± std over seeds; reductions paired per seed (of the means in "
        "brackets); paper = Glance-Say (arXiv 2603.06121): its reduction is against "
        "target-pose control (no pre-command motion), — = not reported",
    )
    conds = result["conditions"]
    for key, label, digits in (
        ("distance_at_command_m", "remaining distance at command (m)", 3),
        ("time_to_grasp_s", "time to grasp, command → held (s)", 2),
        ("duration_s", "task duration, glance → done (s)", 2),
    ):
        for cond, r in conds.items():
            t.add(f"{label}, {cond}", r[key].fmt(digits), "—", "")
    for cond, r in conds.items():
        t.add(f"success (held and lifted), {cond}", f"{r['successes']}/{r['runs']}", "—", "")
    for base, red in result["reductions"].items():
        d = red["distance_at_command"]
        t.add(f"distance reduction, continuous vs {base} (%)", _reduction_cell(d),
              _paper_pct(PAPER["distance_reduction"]), "> 0")
    for base, red in result["reductions"].items():
        d = red["duration"]
        t.add(f"duration reduction, continuous vs {base} (%)", _reduction_cell(d),
              _paper_pct(PAPER["duration_reduction"]), "")
    timing = result["timing"]
    t.add("shared-control step, 10 intents (µs)", f"{timing['control_step_us']:.1f}", "—",
          f"<= {TARGETS_TIMING['control_step_us']:g}")
    for kind in ("warm", "cold"):
        ik = timing["ik_ms"][kind]
        t.add(f"IK solve, {kind}, median / p95 (ms)", f"{ik['median']:.3f} / {ik['p95']:.3f}",
              "—", f"<= {TARGETS_TIMING['ik_ms']:g}")
    t.add("real-time factor, physics headless (no rendering)",
          f"{timing['physics']['real_time_factor']:.1f}", "—",
          f"> {TARGETS_TIMING['real_time_factor']:g}")
    loop = [r["real_time_factor"] for r in conds.values()]
    if loop:
        t.add("real-time factor, whole closed loop (tree, user, physics)",
              f"{min(loop):.1f}–{max(loop):.1f}", "—", "")
    return t


def _until_grasp(e: dict[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An episode's trace (t, TCP xyz, distance) up to the grasp (the approach), or whole
    when the target was never held."""
    t = np.asarray(e["trace"]["t_s"], dtype=float)
    ee = np.asarray(e["trace"]["ee_m"], dtype=float).reshape(-1, 3)
    d = np.asarray(e["trace"]["distance_m"], dtype=float)
    if e.get("grasped_at_s") is not None and math.isfinite(e["grasped_at_s"]):
        keep = t <= e["grasped_at_s"] + 1e-9
        t, ee, d = t[keep], ee[keep], d[keep]
    return t, ee, d


def plot(result: dict[str, Any], out_path: Path) -> Path:
    """Top view of the TCP paths up to the grasp (one layout with its objects, then every
    seed) and the distance to the target's pre-grasp around the command, per condition."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = {"continuous": "tab:green", "discrete": "tab:orange", "off": "tab:blue"}
    styles = {"continuous": "-", "discrete": "--", "off": ":"}  # the paths often coincide
    eps = [e for e in result["episodes"] if e.get("trace") and e["trace"]["t_s"]]
    fig, (ax1, ax2, ax3) = plt.subplots(1, 3, figsize=(15, 5.0))
    example_seed = result["seeds"][0]
    example = [e for e in eps if e["seed"] == example_seed]
    title1 = f"seed {example_seed}"
    if example:
        first = example[0]
        title1 += f": {first['command']!r}, target {first['target']}"
        for obj_id, (x, y, r) in first["layout"].items():
            wanted = obj_id == first["target"]
            ax1.add_patch(plt.Circle((x, y), r, ec="k", lw=0.8, fc="tab:red" if wanted else
                                     "none", alpha=0.4 if wanted else 1.0))
            ax1.annotate(obj_id, (x, y + r + 0.008), ha="center", fontsize=7)
    for ax, chosen, title, thin in ((ax1, example, title1, False),
                                    (ax2, eps, f"all {len(result['seeds'])} seeds", True)):
        for e in chosen:
            t, ee, _ = _until_grasp(e)
            c = colours[e["condition"]]
            ax.plot(ee[:, 0], ee[:, 1], styles[e["condition"]], color=c,
                    lw=0.7 if thin else 1.8,
                    alpha=0.5 if thin else 0.8, label=None if thin else e["condition"])
            if e["command_s"] is not None and len(t):
                k = min(int(np.searchsorted(t, e["command_s"])), len(t) - 1)
                ax.plot(ee[k, 0], ee[k, 1], "o", color=c, ms=3 if thin else 6)
        ax.plot(0.307, 0.0, "k^", ms=7)
        ax.set_xlim(0.25, 0.70)
        ax.set_ylim(-0.36, 0.36)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m), away from the robot")
        ax.set_ylabel("y (m)")
        ax.set_title(f"TCP path to the grasp, top view — {title}", fontsize=8)
    ax1.legend(fontsize=7, loc="lower right", title="▲ home  ● command heard",
               title_fontsize=7)
    grid = np.arange(-3.0, 10.0 + 1e-9, 0.1)
    for cond, c in colours.items():
        rows = []
        for e in eps:
            if e["condition"] != cond or e["command_s"] is None:
                continue
            t, _, d = _until_grasp(e)
            if len(t) < 2:
                continue
            t = t - e["command_s"]
            ax3.plot(t, d, color=c, lw=0.5, alpha=0.3)
            rows.append(np.interp(grid, t, d, left=np.nan, right=np.nan))
        if rows:
            stack = np.asarray(rows)
            valid = np.sum(np.isfinite(stack), axis=0) >= max(1, (len(rows) + 1) // 2)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN grid columns
                mean = np.where(valid, np.nanmean(stack, axis=0), np.nan)
                std = np.where(valid, np.nanstd(stack, axis=0), np.nan)
            ax3.plot(grid, mean, color=c, lw=2.2, label=f"{cond}, mean ± std")
            ax3.fill_between(grid, mean - std, mean + std, color=c, alpha=0.15)
    ax3.axvline(0.0, color="k", lw=0.8, ls="--")
    ax3.set_xlim(grid[0], grid[-1])
    ax3.set_ylim(bottom=0.0)
    ax3.set_xlabel("time since the command was heard (s); each line ends at the grasp")
    ax3.set_ylabel("TCP to the target's pre-grasp (m)")
    ax3.set_title("distance to the target over time (mean while half the seeds run)",
                  fontsize=8)
    ax3.legend(fontsize=7)
    fig.suptitle("Continuous shared control vs discrete trigger vs no pre-command motion "
                 f"(MuJoCo twin, '{result['scene']}')")
    return save_figure(fig, out_path)


def main(
    *,
    quick: bool,
    out_dir: Path,
    console: Console,
    seeds: int | None = None,
    jobs: int | None = None,
) -> dict[str, Any]:
    """Run the benchmark, print the table, write ``out_dir/control.json`` and ``.png``.
    ``seeds``: episodes per condition (default 3 quick, 30 full); ``jobs``: processes
    (default: every core)."""
    n = seeds if seeds is not None else (QUICK_SEEDS if quick else DEFAULT_SEEDS)
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"seeds must be an int >= 1, got {seeds!r}")
    result = measure(list(range(n)), jobs, quick=quick)
    table(result).render(console)
    for cond, r in result["conditions"].items():
        for f in r["failures"]:
            why = f["error"] or "; ".join(f["failed_checks"]) or f["outcome"]
            console.print(f"  {cond} seed {f['seed']} ({f['target']}, {f['command']!r}): "
                          f"{why}; outcome {f['outcome']!r}, answers {f['answers']}")
    red = result["reductions"].get("discrete")
    if red is not None and red["distance_at_command"]["of_means"] is not None:
        d = red["distance_at_command"]
        closer = d["of_means"] > 0
        console.print(
            ("[green]closer[/]" if closer else "[red]not closer[/]")
            + f": continuous shared control leaves {100 * d['of_means']:.0f} % less distance "
            f"to the target at command time than the discrete trigger (paired per seed "
            f"{_pct(d['per_seed'])} %; paper ≈ {100 * PAPER['distance_reduction']:.0f} % vs "
            "target-pose control, no pre-command motion)"
        )
    console.print(
        f"{len(result['episodes'])} episodes in {result['episodes_wall_s']:.0f} s on "
        f"{result['jobs']} processes, {result['wall_s']:.0f} s in all"
    )
    json_path = write_json(out_dir, "control", result)
    png_path = plot(result, out_dir / "control.png")
    console.print(f"wrote {json_path} and {png_path}")
    return result
