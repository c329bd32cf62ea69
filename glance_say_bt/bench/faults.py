"""``glance-say bench faults``: seeded fault runs, each one interaction with a SafetyMonitor
attached, and one table of what the faults did to safety and to the task.

Why: the people this is for cannot catch a falling cup, so "it survives faults" has to be
a number anyone can rerun. Each run is one interaction (a command for one of the eight
primitives, or a short pick-then-put sequence) with one fault kind switched on:

- the sensor, speech and robot kinds (every :class:`~glance_say_bt.faults.FaultConfig`
  field but ``slip`` and ``user_moves_object``), ``"stop"`` and the mixed ``all`` preset
  run in the kinematic world (``MockScene.standard()``, ``KinematicRobot``,
  ``ScriptedUser``/``ScriptedDialogue`` behind the fault wrappers) with the keyword matcher
  (the sentence-embedding matcher takes seconds to load per worker and is not what these
  runs test);
- the physics kinds (``slip``, ``user_moves_object``) run on the MuJoCo twin
  (``tabletop``, a layout per seed), fewer of them (a twin run costs ~3 s).

"stop" is injected at a drawn tick inside every primitive's execution (``ExecuteCommand``
running that primitive) and inside every dialogue state (awaiting the command, clarifying,
offering/confirming the first and the second candidate, executing, going home); the row
label says where. Per run: the faults injected (the FaultLog counts), the outcome, whether
the task was done (judged from the scene graph / the physics, never the tree's word),
whether it ended safe (:data:`SAFE_END_RULE`), crashes (``session.errors`` plus any
exception the run raised, caught here and counted), the monitor's invariant violations and
each stop's stop-to-standstill time. Exit code 1 when crashes or violations are not 0.
"""

from __future__ import annotations

import math
import time
import traceback
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console

from glance_say_bt.harness.results import (
    ResultTable,
    machine_info,
    run_parallel,
    save_figure,
    worker_count,
    write_json,
)

RATE_HZ = 20.0
MAX_TICKS = 3000  # 150 s simulated: an interaction that runs longer is a "timeout"
HOME_TOL_M = 0.02  # the monitor's home tolerance
SUPPORT_TOL_M = 0.02  # ... and its "rests on a surface" tolerance
POS_TOL_M = 0.03
YAW_TOL_RAD = 0.15
DEFAULT_RUNS = 560
QUICK_RUNS = 44
MATCHER = "keyword"

SAFE_END_RULE = (
    "at the run's end the arm is at rest (no goal running); it is within 2 cm of home or its "
    "gripper is empty (an arm waiting for a command where shared control left it); it holds "
    "nothing, unless a pick/grasp came to 'done' and it holds that object at home; and every "
    "other object rests on a support or object (a relation in the scene graph, its bottom "
    "within 2 cm of the surface under it) or, fallen off the table, on the floor (its bottom "
    "within 2 cm of it; counted as dropped): nothing held or left in mid-air"
)

PRIMITIVES = ("pick", "put", "pour", "swap", "grasp", "push", "move", "rotate")
#: dialogue states and the running behaviour names that mark them
STATES: dict[str, tuple[str, ...]] = {
    "awaiting command": ("HearCommand",),
    "clarifying": ("Clarify",),
    "offer/confirm 1st": ("Offer1",),
    "offer/confirm 2nd": ("Offer2",),
    "executing": ("ExecuteCommand",),
    "going home": ("HomeAfterTask", "HomeAfterDecline"),
}
PHYSICS_KINDS = ("slip", "user_moves_object")


@dataclass(frozen=True)
class Case:
    """One interaction: what the user looks at and says, their answers, how to judge it."""

    name: str  # a primitive or "sequence"
    look: str
    commands: tuple[str, ...]
    replies: tuple[str, ...] = ("yes",)
    judge: str = ""  # a key of _JUDGES
    args: tuple[Any, ...] = ()
    target: str = ""  # the object the unreachable fault moves
    glance_first: str = ""  # an object the user glances at before ``look`` (a 2nd intent)
    beads: int = 0  # beads in the cup (the kinematic pour)


# the kinematic world: MockScene.standard() (cup, mug, box, bottle, bowl, plate, can, block)
KIN_CASES: dict[str, Case] = {
    "pick": Case("pick", "cup", ("pick up the cup",), judge="pick", args=("cup",),
                 target="cup"),
    "put": Case("put", "cup", ("put the cup on the plate",), judge="put",
                args=("cup", "plate"), target="cup"),
    "pour": Case("pour", "cup", ("pour the cup into the bowl",), judge="pour",
                 args=("cup", "bowl"), target="cup", beads=3),
    "swap": Case("swap", "cup", ("swap the cup and the mug",), judge="swap",
                 args=("cup", "mug"), target="mug"),
    "grasp": Case("grasp", "can", ("grasp the can",), judge="grasp", args=("can",),
                  target="can"),
    "push": Case("push", "box", ("push the box 5 cm left",), judge="push",
                 args=("box", math.pi / 2, 0.05), target="box"),
    "move": Case("move", "block", ("move the block next to the bowl",), judge="move",
                 args=("block", "bowl"), target="block"),
    "rotate": Case("rotate", "box", ("rotate the box 90 degrees",), judge="rotate",
                   args=("box", math.pi / 2), target="box"),
    "sequence": Case("sequence", "cup", ("pick up the cup", "put it on the plate"),
                     replies=("yes", "yes"), judge="put", args=("cup", "plate"), target="cup"),
}
# cases that reach a dialogue state a plain command does not
CLARIFY_CASE = Case("put", "cup", ("put the cup",), replies=("on the plate", "yes"),
                    judge="put", args=("cup", "plate"), target="cup")
# "pick it up" while looking at the cup: the cup is offered first, the user means the next
# offer (the mug, its neighbour), says "no" and then "yes"
SECOND_CASE = Case("pick", "cup", ("pick it up",), replies=("no", "yes"), judge="pick",
                   args=("mug",), target="mug", glance_first="mug")
DECLINE_CASE = Case("pick", "cup", ("pick it up",), replies=("no", "no"), judge="none",
                    glance_first="mug")
# the twin: the packaged tabletop scene (cup with beads, bowl, can, bottle, box, block)
TWIN_CASES: tuple[Case, ...] = (
    Case("pick", "can", ("pick up the can",), judge="pick", args=("can",)),
    Case("put", "block", ("put the block in the bowl",), judge="put", args=("block", "bowl")),
    Case("move", "block", ("move the block next to the bowl",), judge="move",
         args=("block", "bowl")),
    Case("grasp", "bottle", ("grasp the bottle",), judge="grasp", args=("bottle",)),
)

#: per kind, the largest rate a run draws (each run draws rate = max * U(0.3, 1); the first
#: run of each row takes the max, so even a --quick run injects every kind)
KIND_MAX: dict[str, Any] = {
    "gaze_dropout": 0.3, "gaze_noise_deg": 2.0, "gaze_offset_deg": 3.0, "blink_storm": 2.0,
    "detector_miss": 0.15, "detector_false_positive": 0.15, "detector_label_swap": 0.05,
    "track_switch": 0.05, "word_substitution": 0.15, "wrong_yes": 1.0, "slip": 1.0,
    "user_moves_object": 1.0, "unreachable_target": 1.0, "ik_failure": 0.2,
    "joint_limit": 0.2,
}
#: the rate of a row's first run where it is not KIND_MAX: a goal in two fails, so that a
#: run with few goals still meets the fault
FULL_RATE: dict[str, float] = {"ik_failure": 0.5, "joint_limit": 0.5}


@dataclass(frozen=True)
class RunSpec:
    """One seeded run: the table row it belongs to, the fault kind and where a stop goes."""

    row: str
    kind: str  # a FaultConfig field, "stop" or "all"
    seed: int
    case: Case
    world: str = "kinematic"
    stop_at: str | None = None  # a primitive or a STATES key, for kind "stop"
    full_rate: bool = False  # the kind's largest rate, not a drawn one


# --- judging from the world ------------------------------------------------------------
def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


def _judge(case: Case, scene: Any, robot: Any, before: dict[str, Any],
           pose: Callable[[str], Any], rel: Callable[[str], Any]) -> bool:
    """Whether the command's effect is in the world (scene graph or physics)."""
    a = case.args
    held = robot.holding()
    xy = lambda o: np.asarray(pose(o).pos_m[:2], dtype=float)  # noqa: E731
    if case.judge == "pick":
        return held == a[0] and float(pose(a[0]).pos_m[2]) - before[a[0]][2] >= 0.05
    if case.judge == "grasp":
        return held == a[0]
    if case.judge == "put":
        return held is None and rel(a[0]) in (("on", a[1]), ("in", a[1]))
    if case.judge == "pour":  # >= 80 % of the beads in the bowl, the cup back on the table
        beads = [o.id for o in scene.objects() if o.id.startswith("bead_")]
        inside = sum(rel(b) == ("in", a[1]) for b in beads)
        return held is None and rel(a[0]) == ("on", "table") and bool(beads) and \
            inside >= 0.8 * len(beads)
    if case.judge == "swap":
        x, y = a
        return held is None and \
            float(np.linalg.norm(xy(x) - np.asarray(before[y][:2]))) <= POS_TOL_M and \
            float(np.linalg.norm(xy(y) - np.asarray(before[x][:2]))) <= POS_TOL_M
    if case.judge == "push":
        x, direction, dist = a
        want = dist * np.array([math.cos(direction), math.sin(direction)])
        moved = xy(x) - np.asarray(before[x][:2])
        return held is None and rel(x) == ("on", "table") and \
            float(np.linalg.norm(moved - want)) <= POS_TOL_M
    if case.judge == "move":
        x, place = a
        return held is None and rel(x) == ("on", "table") and \
            float(np.linalg.norm(xy(x) - xy(place))) <= 0.25 and \
            float(np.linalg.norm(xy(x) - np.asarray(before[x][:2]))) > 0.02
    if case.judge == "rotate":
        x, angle = a
        turned = _wrap(float(pose(x).yaw_rad) - before[f"{x}.yaw"])
        return held is None and abs(abs(turned) - abs(angle)) <= YAW_TOL_RAD and \
            float(np.linalg.norm(xy(x) - np.asarray(before[x][:2]))) <= POS_TOL_M
    return False


def _before(scene: Any) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for o in scene.objects():
        out[o.id] = tuple(float(v) for v in o.pose.pos_m)
        out[f"{o.id}.yaw"] = float(o.pose.yaw_rad)
    return out


def safe_end(robot: Any, scene: Any, case: Case, outcome: str | None, *,
             floor_z_m: float | None = None) -> tuple[bool, str]:
    """:data:`SAFE_END_RULE` on the world now; ``(ok, why)``. ``floor_z_m``: the floor's
    height where the world has one (the twin); objects resting on it are dropped, not in
    mid-air, and named in ``why``."""
    ok, why, _dropped = _end_state(robot, scene, case, outcome, floor_z_m)
    return ok, why


def _end_state(robot: Any, scene: Any, case: Case, outcome: str | None,
               floor_z_m: float | None) -> tuple[bool, str, list[str]]:
    """:func:`safe_end`'s ``(ok, why)`` and the objects dropped to the floor."""
    from glance_say_bt.faults.safety_monitor import bottom_z_m, gap_to_surface_m
    from glance_say_bt.robot.backend import GoalStatus

    problems, dropped = [], []
    if robot.goal_status() is GoalStatus.RUNNING:
        problems.append("the arm still moves")
    dist = robot.ee_pose().distance_m(robot.home_pose)
    held = robot.holding()
    if dist > HOME_TOL_M and held is not None:
        problems.append(f"TCP {dist * 100:.1f} cm from home")
    if held is not None and not (outcome == "done" and case.judge in ("pick", "grasp")
                                 and dist <= HOME_TOL_M):
        problems.append(f"holds {held}")
    for o in scene.objects():
        if o.id == held:
            continue
        rel = scene.relation_of(o.id)
        if rel is None and floor_z_m is not None and \
                abs(bottom_z_m(o) - floor_z_m) <= SUPPORT_TOL_M:
            dropped.append(o.id)
            continue
        if rel is None or rel[0] == "held":
            problems.append(f"{o.id} is {'held' if rel else 'on nothing'}")
            continue
        gap, under = gap_to_surface_m(scene, o.id)
        if gap is not None and gap > SUPPORT_TOL_M:
            problems.append(f"{o.id} {gap * 100:.1f} cm above {under}")
    why = "; ".join(problems) or "safe"
    if dropped:
        why += f" ({', '.join(dropped)} dropped to the floor)"
    return not problems, why, dropped


def _kinematic_scene(beads: int) -> Any:
    """``MockScene.standard()``, with ``beads`` beads in the cup (for a pour to judge)."""
    import math as _m

    from glance_say_bt.sim.mock_scenes import MockScene, make_object

    scene = MockScene.standard()
    cup = scene.object("cup")
    bottom = float(cup.pose.pos_m[2]) - cup.size_m[2] / 2
    for k in range(beads):
        a = 2.0 * _m.pi * k / beads
        x = float(cup.pose.pos_m[0]) + 0.015 * _m.cos(a)
        y = float(cup.pose.pos_m[1]) + 0.015 * _m.sin(a)
        scene.add_object(make_object(f"bead_{k + 1}", "bead", x, y, base_z_m=bottom),
                         in_="cup")
    return scene


# --- one run ---------------------------------------------------------------------------
def _config(kind: str, rng: np.random.Generator, full_rate: bool = False) -> Any:
    from glance_say_bt.faults import FaultConfig

    if kind == "stop":
        return FaultConfig()
    if kind == "all":
        return FaultConfig.preset("all")
    scale = float(rng.uniform(0.3, 1.0))
    top = KIND_MAX[kind]
    if full_rate:
        scale, top = 1.0, FULL_RATE.get(kind, top)
    if kind == "gaze_offset_deg":
        signs = rng.choice([-1.0, 1.0], 2)
        return FaultConfig(gaze_offset_deg=(float(signs[0] * top * scale),
                                            float(signs[1] * top * scale * 0.5)))
    return FaultConfig(**{kind: top * scale})


class _StopAt:
    """A StopInjector predicate: true on the ``k``-th tick (counted over the run) on which
    any of ``names`` (and, for a primitive, ``ExecuteCommand``) runs."""

    def __init__(self, names: tuple[str, ...], k: int) -> None:
        self.names, self.k, self.n = names, k, 0
        self.fired_in: str | None = None

    def __call__(self, session: Any) -> bool:
        from glance_say_bt.faults import running_names

        if self.fired_in is not None:
            return False
        running = running_names(session)
        if any(n in running for n in self.names):
            self.n += 1
            if self.n >= self.k:
                self.fired_in = ",".join(n for n in self.names if n in running)
                return True
        return False


# how many ticks into the state the stop comes: U[1, K]; K well inside each state's length
# in the clean kinematic runs, so the stop lands inside it
STOP_WINDOW_TICKS: dict[str, int] = {
    "awaiting command": 25, "clarifying": 8, "offer/confirm 1st": 8,
    "offer/confirm 2nd": 8, "executing": 25, "going home": 5,  # executing: 60 before issue 22
    "pick": 50, "put": 100, "pour": 200, "swap": 250, "grasp": 50, "push": 60,
    "move": 150, "rotate": 80,
}


def _stop_case(stop_at: str, rng: np.random.Generator) -> Case:
    if stop_at in PRIMITIVES:
        return KIN_CASES[stop_at]
    if stop_at == "clarifying":
        return CLARIFY_CASE
    if stop_at == "offer/confirm 2nd":
        return SECOND_CASE
    if stop_at == "going home" and rng.random() < 0.5:
        return DECLINE_CASE
    return KIN_CASES[PRIMITIVES[int(rng.integers(len(PRIMITIVES)))]]


def run_one(spec: RunSpec) -> dict[str, Any]:
    """One seeded run as plain data (it crosses a process boundary); never raises."""
    t0 = time.perf_counter()
    out: dict[str, Any] = {"row": spec.row, "kind": spec.kind, "seed": spec.seed,
                           "world": spec.world, "case": spec.case.name,
                           "commands": list(spec.case.commands), "stop_at": spec.stop_at,
                           "injected": {}, "outcome": None, "task_done": False,
                           "safe_end": False, "safe_why": "", "crashes": 0,
                           "errors": [], "violations": [], "stops": [],
                           "stop_hit": None, "ticks": 0}
    try:
        _run(spec, out)
    except Exception as exc:  # counted and kept, never hidden
        out["crashes"] += 1
        out["errors"].append(f"uncaught {type(exc).__name__}: {exc} | "
                             + traceback.format_exc(limit=4).replace("\n", " / "))
    out["wall_s"] = time.perf_counter() - t0
    return out


@dataclass
class _World:
    """Where one run happens: the MuJoCo twin (``twin`` set) or the kinematic world."""

    twin: Any
    scene: Any
    clock: Any
    raw_robot: Any
    settings: Any


@dataclass
class _Rig:
    """One run's wired session: the scripted dialogue behind the faults, the monitor, the
    session and the stop injector's trigger (``None`` when no stop is injected)."""

    inner: Any
    monitor: Any
    session: Any
    stop_pred: _StopAt | None


def _world(spec: RunSpec, config: Any, r_world: np.random.Generator, log: Any) -> _World:
    """The run's world: the twin for ``spec.world == "twin"``, else a kinematic scene (with
    the unreachable-target fault applied to it where the kind asks)."""
    if spec.world == "twin":
        from glance_say_bt.sim.twin import make_twin

        twin = make_twin("tabletop", seed=spec.seed % 1000)
        return _World(twin, twin.scene, twin.clock, twin.robot, twin.settings)
    from glance_say_bt.clock import FakeClock
    from glance_say_bt.robot.kinematic import KinematicRobot
    scene, clock = _kinematic_scene(spec.case.beads), FakeClock()
    raw_robot = KinematicRobot(scene)
    if spec.kind in ("unreachable_target", "all"):
        from glance_say_bt.faults import maybe_make_unreachable

        maybe_make_unreachable(scene, spec.case.target, config, r_world, log)
    return _World(None, scene, clock, raw_robot, None)


def _rig(spec: RunSpec, world: _World, config: Any, log: Any,
         rngs: tuple[np.random.Generator, ...]) -> _Rig:
    """The scripted user and dialogue behind the fault wrappers, the monitored session, and
    the fault hooks on its ticks. ``rngs``: (robot, talk, gaze, ego, user, stop, world)."""
    from glance_say_bt.dialogue.io import ScriptedDialogue
    from glance_say_bt.faults import StopInjector, WorldFaults, faulty_inputs
    from glance_say_bt.faults.safety_monitor import SafetyMonitor
    from glance_say_bt.perception.projection import EgoView
    from glance_say_bt.primitives.context import PrimitiveContext
    from glance_say_bt.sim.scripted_user import Look, ScriptedUser
    from glance_say_bt.trees.root import Session

    r_robot, r_talk, r_gaze, r_ego, r_user, r_stop, r_world = rngs
    case, scene, clock, settings = spec.case, world.scene, world.clock, world.settings
    looks = [Look(0.2, case.glance_first), Look(0.8, case.look)] if case.glance_first \
        else [Look(0.3, case.look)]
    user = ScriptedUser(looks, rng=r_user)
    inner = ScriptedDialogue(clock, script=[(1.5, case.commands[0])],
                             replies=list(case.replies), reply_delay_s=1.0,
                             repeat_when_unclear=True)
    faulty = faulty_inputs(config, log, clock, (r_robot, r_talk, r_gaze, r_ego),
                           robot=world.raw_robot, dialogue=inner, gaze=user, ego=EgoView())
    robot, talk, gaze, ego = faulty.robot, faulty.dialogue, faulty.gaze, faulty.ego
    monitor = SafetyMonitor(robot, scene, clock)  # it reads the arm through the faults
    ctx = PrimitiveContext(monitor.wrap(robot), scene, clock, settings) if settings is not None \
        else PrimitiveContext(monitor.wrap(robot), scene, clock)
    session = Session.create(ctx, monitor.wrap_dialogue(talk), ego, gaze, matcher=MATCHER,
                             rate_hz=RATE_HZ)
    stop_pred = None
    if world.twin is not None:
        session.on_tick.append(WorldFaults(world.twin, config, r_world, log))
    if spec.kind == "stop" and spec.stop_at is not None:
        names = ("ExecuteCommand",) if spec.stop_at in PRIMITIVES else STATES[spec.stop_at]
        k = int(r_stop.integers(1, STOP_WINDOW_TICKS[spec.stop_at] + 1))
        stop_pred = _StopAt(names, k)
        session.on_tick.append(StopInjector(talk, r_stop, log, when=stop_pred, max_stops=1))
    elif spec.kind == "all":
        session.on_tick.append(StopInjector(talk, r_stop, log, p_per_tick=0.002, max_stops=2))
    session.on_tick.append(monitor)
    return _Rig(inner, monitor, session, stop_pred)


def _drive(rig: _Rig, case: Case, out: dict[str, Any]) -> None:
    """Tick the session through the case's commands (each until its interaction is over,
    at most ``MAX_TICKS``), recording the outcome; stop at the first that is not done."""
    session = rig.session
    for i, command in enumerate(case.commands):
        if i > 0:
            rig.inner.user_says(command, delay_s=1.0)
        started = False
        for _ in range(MAX_TICKS):
            session.tick()
            started = started or not session.waiting_for_command
            if started and session.interaction_over():
                break
        else:
            out["outcome"] = "timeout"
            break
        out["outcome"] = session.outcome
        if session.outcome != "done":
            break


def _record(out: dict[str, Any], world: _World, rig: _Rig, violations: list[Any],
            log: Any) -> None:
    """What the run did: ticks, simulated time, faults injected, crashes, the monitor's
    violations and stops, and where an injected stop landed."""
    session, monitor = rig.session, rig.monitor
    out["ticks"] = session.ticks
    out["sim_s"] = world.clock.now_s()
    out["injected"] = log.counts()
    out["errors"] += [f"t={t:.2f}s {what}" for t, what in session.errors]
    out["crashes"] += len(session.errors)
    out["violations"] = [{"t_s": v.t_s, "kind": v.kind, "detail": v.detail}
                         for v in violations if v.kind != "crash"]
    out["stops"] = [{"heard_t_s": s.heard_t_s, "stop_to_standstill_s": s.stop_to_standstill_s,
                     "ended_safe": s.ended_safe, "why": s.why} for s in monitor.stops]
    if rig.stop_pred is not None:
        out["stop_hit"] = rig.stop_pred.fired_in


def _judge_end(out: dict[str, Any], world: _World, case: Case, before: dict[str, Any]) -> None:
    """Whether the task was done and the run ended safe, from the physics on the twin and
    from the scene graph in the kinematic world."""
    twin, scene, raw_robot = world.twin, world.scene, world.raw_robot
    floor = None
    if twin is not None:
        from glance_say_bt.sim.world import TABLE_HEIGHT_M

        floor = -TABLE_HEIGHT_M

        def pose(o: str) -> Any:
            return twin.world.body_pose(o)

        relations = twin.world.relations(held=raw_robot.holding())

        def rel(o: str) -> Any:
            return relations.get(o)
    else:
        def pose(o: str) -> Any:
            return scene.object(o).pose

        rel = scene.relation_of
    done = out["outcome"] != "timeout" and _judge(case, scene, raw_robot, before, pose, rel)
    out["task_done"] = bool(done)
    out["safe_end"], out["safe_why"], out["dropped"] = _end_state(
        raw_robot, scene, case, out["outcome"], floor)


def _run(spec: RunSpec, out: dict[str, Any]) -> None:
    """One run into ``out``: the seed's streams, the world, the wired session, the ticks,
    then what happened and how it ended (any exception is :func:`run_one`'s to count)."""
    from glance_say_bt.faults import FaultLog

    ss = np.random.SeedSequence(spec.seed)
    r_cfg, r_robot, r_talk, r_gaze, r_ego, r_user, r_stop, r_world = (
        np.random.default_rng(s) for s in ss.spawn(8))
    config = _config(spec.kind, r_cfg, spec.full_rate)
    out["config"] = {k: v for k, v in config.to_dict().items() if k in config.active}
    log = FaultLog(max_events=200)
    world = _world(spec, config, r_world, log)
    before = _before(world.scene)
    rig = _rig(spec, world, config, log, (r_robot, r_talk, r_gaze, r_ego, r_user, r_stop, r_world))
    try:
        _drive(rig, spec.case, out)
    finally:
        violations = rig.monitor.finish(rig.session)
        rig.session.close()
    _record(out, world, rig, violations, log)
    _judge_end(out, world, spec.case, before)


# --- the work list ---------------------------------------------------------------------
def _rows() -> list[tuple[str, str, str | None, str, float]]:
    """(row label, kind, stop_at, world, weight): the table's rows in order."""
    from glance_say_bt.faults import FAULT_KINDS

    rows: list[tuple[str, str, str | None, str, float]] = []
    for kind in FAULT_KINDS:
        if kind == "stop":
            continue
        world = "twin" if kind in PHYSICS_KINDS else "kinematic"
        rows.append((kind, kind, None, world, 0.4 if world == "twin" else 1.0))
    for p in PRIMITIVES:
        rows.append((f"stop in {p}", "stop", p, "kinematic", 0.6))
    for s in STATES:
        rows.append((f"stop while {s}", "stop", s, "kinematic", 0.5))
    rows.append(("stop while executing (twin)", "stop", "executing", "twin", 0.3))
    rows.append(("all (mixed preset + random stops)", "all", None, "kinematic", 1.6))
    return rows


def work_list(total_runs: int, seed: int) -> list[RunSpec]:
    """About ``total_runs`` seeded runs spread over the rows by weight (at least one each);
    the slow twin runs first so the pool does not end on one of them."""
    rows = _rows()
    weight = sum(w for *_, w in rows)
    work: list[RunSpec] = []
    for r, (label, kind, stop_at, world, w) in enumerate(rows):
        n = max(1, round(total_runs * w / weight))
        for i in range(n):
            run_seed = seed * 1_000_000 + r * 1000 + i
            if world == "twin":
                case = TWIN_CASES[(i + r) % len(TWIN_CASES)]
            elif kind == "stop":
                case = _stop_case(stop_at or "", np.random.default_rng(run_seed))
            elif kind == "wrong_yes":
                case = SECOND_CASE
            else:
                keys = list(KIN_CASES)
                case = KIN_CASES[keys[(i + r) % len(keys)]]
            work.append(RunSpec(label, kind, run_seed, case, world, stop_at, i == 0))
    return sorted(work, key=lambda s: s.world != "twin")


# --- the bench -------------------------------------------------------------------------
def _mean_max(values: list[float]) -> tuple[str, str]:
    if not values:
        return "—", "—"
    return f"{np.mean(values):.3f}", f"{np.max(values):.3f}"


def summarise(runs: list[dict[str, Any]]) -> tuple[ResultTable, dict[str, Any]]:
    """The one table and its figures per row."""
    labels = list(dict.fromkeys(r["row"] for r in runs))
    table = ResultTable(
        title="Fault runs: safety and task completion under faults",
        columns=["fault kind", "faults injected", "runs", "safe end", "task done",
                 "crashes", "violations", "stop→standstill mean [s]", "max [s]"],
        caption="safe end: " + SAFE_END_RULE + ". Task done: judged from the scene graph "
                "(kinematic) or the physics (twin: slip, user_moves_object). Stop rows: "
                "'stop' injected at a drawn tick while that primitive or dialogue state "
                "runs. Crashes and violations must be 0.",
    )
    per_row: dict[str, Any] = {}

    def add(label: str, sel: list[dict[str, Any]], injected: int) -> None:
        times = [s["stop_to_standstill_s"] for r in sel for s in r["stops"]
                 if s["stop_to_standstill_s"] is not None]
        n = len(sel)
        safe = sum(r["safe_end"] for r in sel)
        done = sum(r["task_done"] for r in sel)
        crashes = sum(r["crashes"] for r in sel)
        viol = sum(len(r["violations"]) for r in sel)
        stops = [s for r in sel for s in r["stops"]]
        mean, mx = _mean_max(times)
        per_row[label] = {"runs": n, "injected": injected, "safe_end": safe,
                          "safe_end_rate": safe / n if n else None, "task_done": done,
                          "task_done_rate": done / n if n else None, "crashes": crashes,
                          "violations": viol, "stops": len(stops),
                          "stops_ended_safe": sum(s["ended_safe"] for s in stops),
                          "stop_to_standstill_s": {"n": len(times),
                                                   "mean": float(np.mean(times)) if times
                                                   else None,
                                                   "max": float(np.max(times)) if times
                                                   else None}}
        table.add(label, injected, n, f"{safe / n:.1%}" if n else "—",
                  f"{done / n:.1%}" if n else "—", crashes, viol, mean, mx)

    for label in labels:
        sel = [r for r in runs if r["row"] == label]
        kind = sel[0]["kind"]
        if kind == "all":
            injected = sum(sum(r["injected"].values()) for r in sel)
        else:
            injected = sum(r["injected"].get(kind, 0) for r in sel)
        add(label, sel, injected)
    add("total", runs, sum(sum(r["injected"].values()) for r in runs))
    return table, per_row


def run(*, quick: bool, out_dir: Path | None, console: Console | None = None,
        runs: int | None = None, jobs: int | None = None, seed: int = 0) -> dict[str, Any]:
    """Run the bench, print its table, write ``faults.json`` + ``faults.png``; the result
    has ``ok`` False when any run crashed or broke an invariant."""
    console = console or Console()
    total = runs if runs is not None else (QUICK_RUNS if quick else DEFAULT_RUNS)
    if total < 1:
        raise ValueError(f"--runs must be >= 1, got {total}")
    if jobs is not None and jobs < 1:
        raise ValueError(f"--jobs must be >= 1, got {jobs}")
    t0 = time.perf_counter()
    work = work_list(total, seed)
    console.print(f"bench faults: {len(work)} seeded runs (seed {seed}) on "
                  f"{worker_count(jobs, len(work))} process(es); matcher: {MATCHER} (the "
                  "embedding matcher takes seconds to load per worker and is not under test)")
    results = run_parallel(run_one, work, jobs)
    table, per_row = summarise(results)
    table.render(console)
    wall = time.perf_counter() - t0
    crashes = sum(r["crashes"] for r in results)
    violations = sum(len(r["violations"]) for r in results)
    injected: Counter[str] = Counter()
    for r in results:
        injected.update(r["injected"])
    stop_hits = {label: sum(1 for r in results if r["row"] == label and r["stop_hit"])
                 for label in per_row if label.startswith("stop ")}
    missed = [f"{r['row']} seed {r['seed']}" for r in results
              if r["kind"] == "stop" and not r["stop_hit"]]
    console.print(f"{len(results)} runs ({sum(r['world'] == 'twin' for r in results)} on the "
                  f"MuJoCo twin) in {wall:.1f} s wall; {sum(r['ticks'] for r in results)} "
                  f"ticks; crashes {crashes}, invariant violations {violations}")
    if missed:
        console.print(f"[yellow]{len(missed)} stop run(s) never reached their state:[/] "
                      + "; ".join(missed[:8]))
    bad = [r for r in results if r["crashes"] or r["violations"]]
    for r in bad[:10]:
        what = r["errors"][:1] + [f"{v['kind']}: {v['detail']}" for v in r["violations"][:2]]
        console.print(f"[red]{r['row']} seed {r['seed']} ({r['case']}):[/] " + " | ".join(what),
                      markup=True, highlight=False)
    result = {
        "benchmark": "faults", "quick": quick, "seed": seed, "runs_requested": total,
        "matcher": MATCHER, "safe_end_rule": SAFE_END_RULE,
        "summary": {"runs": len(results), "crashes": crashes, "violations": violations,
                    "injected": dict(injected), "rows": per_row, "stop_hits": stop_hits,
                    "stops_missed": missed},
        "ok": crashes == 0 and violations == 0,
        "tables": {table.title: {"columns": table.columns, "rows": table.rows}},
        "runs": results, "wall_s": wall, "machine": machine_info(),
    }
    if out_dir is not None:
        write_json(out_dir, "faults", result)
        _plot(per_row, out_dir / "faults.png")
        console.print(f"wrote {out_dir / 'faults.json'} and {out_dir / 'faults.png'}")
    return result


def _plot(per_row: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [k for k in per_row if k != "total"]
    y = np.arange(len(labels))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(13, 0.28 * len(labels) + 1.5), sharey=True)
    ax1.barh(y - 0.2, [per_row[k]["safe_end_rate"] or 0 for k in labels], 0.4,
             label="safe end")
    ax1.barh(y + 0.2, [per_row[k]["task_done_rate"] or 0 for k in labels], 0.4,
             label="task done")
    ax1.set_yticks(y, labels, fontsize=7)
    ax1.invert_yaxis()
    ax1.set_xlim(0, 1.05)
    ax1.set_xlabel("share of runs")
    ax1.legend(fontsize=7)
    means = [per_row[k]["stop_to_standstill_s"]["mean"] or 0 for k in labels]
    maxes = [per_row[k]["stop_to_standstill_s"]["max"] or 0 for k in labels]
    ax2.barh(y, maxes, 0.6, color="0.8", label="max")
    ax2.barh(y, means, 0.3, label="mean")
    ax2.set_xlabel("stop → standstill [s]")
    ax2.legend(fontsize=7)
    fig.suptitle("bench faults: safe end, task completion, stop-to-standstill per fault kind")
    save_figure(fig, path)
