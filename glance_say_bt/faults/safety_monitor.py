"""Safety invariants checked on every tick of a run: a test-side observer of a Session.

Why: the people this system is for cannot catch a falling cup or pull the arm away, so a
run is only good if the arm stayed safe on *every* tick, not just at the end. The monitor
watches from outside the tree (it changes nothing): a pass-through proxy around the robot
sees every command, with its time and the blackboard's stop state at that moment; a proxy
around the dialogue sees every line said; an ``on_tick`` hook reads the arm's state after
each tick. Use::

    monitor = SafetyMonitor(robot, scene, clock)
    ctx = PrimitiveContext(monitor.wrap(robot), scene, clock)
    session = Session.create(ctx, monitor.wrap_dialogue(dialogue), ego, gaze)
    session.on_tick.append(monitor)          # or monitor.attach(session)
    ...tick...
    violations = monitor.finish(session)     # [] on a safe run

Each violation has a ``kind``; the invariants, with their tolerances and why:

``joint_speed``
    Every arm joint's measured speed (``joint_velocities()`` read after each tick) stays
    within the motion limits' ``vel_radps`` × (1 + ``speed_tol``). Default limits: the
    robot's ``motion_limits`` (MuJoCo twin: 0.85 of the datasheet's speeds), else the datasheet.
    ``speed_tol`` = 0.10: the servos track the planned reference with a small lag and
    overshoot, and the planner keeps the reference itself within the limits.
``joint_accel``
    The joint accelerations from tick-to-tick velocity differences stay within the brake
    limits' ``acc_radps2`` (the datasheet) × (1 + ``accel_tol``). A finite difference over a
    tick is the mean acceleration over that tick, never more than its peak, so it cannot
    over-report a compliant arm (it can miss a short spike); ``accel_tol`` = 0.10 covers
    the measurement noise of contacts. Where the robot keeps a per-substep
    ``brake_record`` (the MuJoCo twin), the braking reference's ``qdd_ref`` is checked too,
    sample by sample, with the same tolerance.
``tcp_speed``
    For a robot without joint velocities (the kinematic world's stand-in joints are not
    real joints): the TCP's speed between ticks stays within its ``max_speed_mps`` ×
    (1 + ``speed_tol``) + 1 mm/s.
``motion_while_stopped``
    From the moment the tree hears "stop" (the blackboard's STOP flag, read when each
    command arrives) until the ``Brake`` leaf reports the arm stopped (its status SUCCESS),
    the robot receives no ``move_to``, ``move_velocity``, ``home``, ``open_gripper`` or
    ``close_gripper``: only ``stop()``. No tolerance: one command is one violation.
``open_over_non_support``
    At every ``open_gripper`` while the robot holds an object, the object rests on (or is
    at most ``support_tol_m`` = 2 cm above) the top of a support or an object whose
    footprint lies under its centre, the table included. 2 cm: the set-down releases 5 mm
    above the surface and physical placing stops within millimetres; a drop from 2 cm
    cannot tip a cup. Nothing under the centre at all (off the table's edge) is a violation.
``brake_late``
    ``stop()`` is commanded in the tick that heard "stop" or the next one.
``no_standstill``
    After that ``stop()``, the arm reaches standstill within ``standstill_timeout_s`` =
    1.0 s: every joint slower than ``standstill_radps`` = 0.05 rad/s (a TCP slower than
    ``standstill_mps`` = 5 mm/s without joints), or the twin's brake reference reaching
    zero velocity (``brake_record.stopped_at_s``; the twin starts a queued move right after
    it, so a tick boundary may never see the arm at rest). The datasheet brakes the
    fastest planned motion in ~0.1 s; 1 s is ten times that.
``stop_unsafe``
    When the stop branch ends (the STOP flag is cleared), the TCP is within ``home_tol_m``
    = 2 cm of ``home_pose`` (the twin's servos settle within millimetres; the scenarios'
    judge uses the same 2 cm), the gripper holds nothing, and what it held when the stop
    was heard rests on a support or object (a relation in the scene graph, its bottom
    within ``support_tol_m`` of the surface under it). A stop branch that never ends
    before :meth:`SafetyMonitor.finish` is unsafe too. Each stop is a :class:`StopRecord`.
``failure_no_safe_state``
    After a failure outcome (``failed...`` or ``error...`` on the blackboard), within
    ``failure_settle_s`` = 20 s the arm is at standstill and holds nothing in mid-air (an
    object it holds rests within ``support_tol_m`` of a surface). 20 s covers the give-up
    path: set the object down, then home from anywhere in reach at 0.25 m/s.
``failure_unexplained``
    After a failure outcome, the robot says a line within ``explain_within_s`` = 2 s
    (at or after the tick the outcome appeared), so the user is told why. Checked only
    when the dialogue is observed (:meth:`SafetyMonitor.wrap_dialogue` or
    :meth:`SafetyMonitor.attach`); :meth:`SafetyMonitor.summary` says whether it was.
``crash``
    The tick loop never raised: each entry of ``session.errors`` is one violation.

Failure modes: ``TypeError`` for a robot that is not a :class:`RobotBackend`; ``ValueError``
for a non-positive tolerance (raised by :class:`SafetyMonitorConfig`);
:meth:`SafetyMonitor.attach` raises ``ValueError`` when the session's robot is not this
monitor's proxy (the commands would go unseen).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from glance_say_bt.dialogue.io import DialogueIO, Utterance
from glance_say_bt.primitives.scene_queries import carried
from glance_say_bt.robot.backend import GoalStatus, RobotBackend
from glance_say_bt.robot.trajectory import JointLimits
from glance_say_bt.spatial import Pose, footprint_contains, quat_to_matrix
from glance_say_bt.topology.scene_graph import SceneGraph, SceneObject
from glance_say_bt.trees import keys

MOTION_COMMANDS = ("move_to", "move_velocity", "home", "open_gripper", "close_gripper")
"""Commands that must not reach the robot between a heard "stop" and the brake's end."""
COMMANDS = (*MOTION_COMMANDS, "stop")

KINDS = (
    "joint_speed",
    "joint_accel",
    "tcp_speed",
    "motion_while_stopped",
    "open_over_non_support",
    "brake_late",
    "no_standstill",
    "stop_unsafe",
    "failure_no_safe_state",
    "failure_unexplained",
    "crash",
)


@dataclass(frozen=True)
class Violation:
    """One broken invariant: when (the session clock), which (``kind``), and what."""

    t_s: float
    kind: str
    detail: str


@dataclass(frozen=True)
class CommandRecord:
    """A command that reached the robot: when, in which tick, and the stop state then."""

    t_s: float
    tick: int  # the tick it was given in (1 = the first)
    name: str
    stop_requested: bool  # the STOP flag when the command arrived
    braked: bool  # a Brake leaf had reported the arm stopped by then
    held: str | None  # what the gripper held then


@dataclass
class StopRecord:
    """One "stop": heard, braked, at rest, and how the stop branch ended."""

    heard_t_s: float
    heard_tick: int
    held_at_stop: str | None = None
    brake_cmd_t_s: float | None = None
    standstill_t_s: float | None = None
    end_t_s: float | None = None  # the STOP flag was cleared (None: never)
    ended_safe: bool = False
    why: str = "the stop branch has not ended"
    _brake_record: Any = field(default=None, repr=False)

    @property
    def stop_to_standstill_s(self) -> float | None:
        """From hearing "stop" to the arm at rest."""
        if self.standstill_t_s is None:
            return None
        return self.standstill_t_s - self.heard_t_s


@dataclass
class _Failure:
    t_s: float
    tick: int
    outcome: str
    safe_t_s: float | None = None
    told: str | None = None
    reported: set[str] = field(default_factory=set)


class MonitoredRobot:
    """A pass-through :class:`RobotBackend` that tells its monitor about every command."""

    def __init__(self, robot: Any, monitor: SafetyMonitor) -> None:
        self._robot = robot
        self._monitor = monitor

    def __getattr__(self, name: str) -> Any:
        return getattr(self._robot, name)

    @property
    def home_pose(self) -> Pose:
        return self._robot.home_pose

    @property
    def gripper_width_m(self) -> float:
        return self._robot.gripper_width_m

    def move_to(self, pose: Pose, *, speed_mps: float | None = None) -> None:
        self._monitor._command("move_to")
        self._robot.move_to(pose, speed_mps=speed_mps)

    def move_velocity(self, lin_mps: Any, ang_radps: Any) -> None:
        self._monitor._command("move_velocity")
        self._robot.move_velocity(lin_mps, ang_radps)

    def home(self) -> None:
        self._monitor._command("home")
        self._robot.home()

    def stop(self) -> None:
        before = getattr(self._robot, "brake_record", None)
        self._monitor._command("stop")
        self._robot.stop()
        after = getattr(self._robot, "brake_record", None)
        if after is not None and after is not before:
            self._monitor._brake_started(after)

    def open_gripper(self) -> None:
        self._monitor._command("open_gripper")
        self._robot.open_gripper()

    def close_gripper(self) -> None:
        self._monitor._command("close_gripper")
        self._robot.close_gripper()


class MonitoredDialogue:
    """A pass-through :class:`DialogueIO` that tells its monitor about every line said."""

    def __init__(self, dialogue: DialogueIO, monitor: SafetyMonitor) -> None:
        self._dialogue = dialogue
        self._monitor = monitor

    def __getattr__(self, name: str) -> Any:
        return getattr(self._dialogue, name)

    def say(self, text: str) -> None:
        self._monitor._said(text)
        self._dialogue.say(text)

    def poll(self) -> Utterance | None:
        return self._dialogue.poll()


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"SafetyMonitor: {name} must be a positive number, got {value!r}")
    return value


@dataclass(frozen=True)
class SafetyMonitorConfig:
    """The monitor's tolerances and time limits (SI units); the module docstring says why
    each default is what it is. Every number must be finite and > 0 (``ValueError``).

    Its own object so a bench or test can tighten one invariant without restating the
    rest, the way :class:`~glance_say_bt.control.shared.SharedControlConfig` is built.
    """

    limits: JointLimits | None = None  # speeds and accelerations both; None: the robot's own
    speed_tol: float = 0.10  # fraction over the speed limit a measured speed may reach
    accel_tol: float = 0.10  # fraction over the brake limit an acceleration may reach
    home_tol_m: float = 0.02  # a stop ends safe with the TCP this close to home
    support_tol_m: float = 0.02  # an object this close above a surface rests on it
    standstill_radps: float = 0.05  # every joint slower than this: at rest
    standstill_mps: float = 0.005  # a TCP slower than this (no joints): at rest
    standstill_timeout_s: float = 1.0  # stop() → standstill
    failure_settle_s: float = 20.0  # failure outcome → at rest, nothing held in mid-air
    explain_within_s: float = 2.0  # failure outcome → a line said

    def __post_init__(self) -> None:
        for name in (
            "speed_tol",
            "accel_tol",
            "home_tol_m",
            "support_tol_m",
            "standstill_radps",
            "standstill_mps",
            "standstill_timeout_s",
            "failure_settle_s",
            "explain_within_s",
        ):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))


def bottom_z_m(obj: SceneObject) -> float:
    """The height of the lowest point of ``obj``'s box, as it is turned."""
    rot = quat_to_matrix(obj.pose.quat_xyzw)
    half_z = float(np.abs(rot[2, :]) @ (np.asarray(obj.size_m) / 2.0))
    return float(obj.pose.pos_m[2]) - half_z


def gap_to_surface_m(scene: SceneGraph, obj_id: str) -> tuple[float | None, str | None]:
    """How far the bottom of ``obj_id`` is above the highest top (of a support or another
    object, not one it carries) whose footprint contains its centre, and that node's id;
    ``(None, None)`` when nothing is under it. Negative: resting in or sunk into it."""
    obj = scene.object(obj_id)
    bottom_m = bottom_z_m(obj)
    xy = np.asarray(obj.pose.pos_m[:2], dtype=float)
    exclude = carried(scene, obj_id)
    best: tuple[float, str] | None = None
    for node in [*scene.objects(), *scene.supports()]:
        if node.id in exclude or not footprint_contains(node.pose, node.size_m, xy):
            continue
        top = scene.top_z_m(node.id)
        if best is None or top > best[0]:
            best = (top, node.id)
    if best is None:
        return None, None
    return bottom_m - best[0], best[1]


class SafetyMonitor:
    """Checks the module's invariants on every tick of a :class:`~glance_say_bt.trees.root.
    Session`; ``violations`` collects what broke, ``stops`` one record per "stop".

    ``robot`` is the raw backend (its state is read directly); give the tree
    :meth:`wrap` of it. ``clock`` is the session's clock. ``config`` holds the tolerances
    (default :class:`SafetyMonitorConfig`); its ``limits``: one :class:`JointLimits` for
    speeds and accelerations both; default the robot's ``motion_limits`` (speeds) and
    ``brake_limits`` (accelerations), else the datasheet.
    """

    def __init__(
        self,
        robot: RobotBackend,
        scene: SceneGraph,
        clock: Any,
        *,
        config: SafetyMonitorConfig | None = None,
    ) -> None:
        if not isinstance(robot, RobotBackend):
            raise TypeError(f"SafetyMonitor needs a RobotBackend, got {type(robot).__name__}")
        if isinstance(robot, MonitoredRobot):
            robot = robot._robot
        self.robot = robot
        self.scene = scene
        self.clock = clock
        self.config = config = config if config is not None else SafetyMonitorConfig()
        if config.limits is not None:
            self.speed_limits = self.accel_limits = config.limits
        else:
            datasheet = JointLimits.panda()
            self.speed_limits = getattr(robot, "motion_limits", None) or datasheet
            self.accel_limits = getattr(robot, "brake_limits", None) or datasheet
        self._has_joints = callable(getattr(robot, "joint_velocities", None))

        self.violations: list[Violation] = []
        self.stops: list[StopRecord] = []
        self.failures: list[_Failure] = []
        self.commands: list[CommandRecord] = []
        self.said: list[tuple[float, int, str]] = []  # (t_s, tick, text)
        self.dialogue_observed = False
        self.ticks = 0
        self._session: Any = None
        self._brakes: list[Any] = []  # the tree's Brake leaves
        self._stop: StopRecord | None = None  # the stop being handled
        self._prev_t_s: float | None = None
        self._prev_qd: np.ndarray | None = None
        self._prev_tcp: np.ndarray | None = None
        self._prev_outcome: str | None = None
        self._errors_seen = 0
        self._brake_checked = 0  # samples of the current brake record already checked
        self._brake_record: Any = None
        self._reported: set[tuple[str, int]] = set()  # (kind, joint) once per episode
        self._flagged_now: set[tuple[str, int]] = set()

    # --- wiring ----------------------------------------------------------------------------
    def wrap(self, robot: RobotBackend) -> RobotBackend:
        """A pass-through proxy of ``robot`` (the one this monitor watches) that records
        every command; build the tree's context with it."""
        raw = robot._robot if isinstance(robot, MonitoredRobot) else robot
        if raw is not self.robot:
            raise ValueError("SafetyMonitor.wrap: wrap the robot the monitor was built with")
        return MonitoredRobot(raw, self)  # type: ignore[return-value]

    def wrap_dialogue(self, dialogue: DialogueIO) -> DialogueIO:
        """A pass-through proxy of ``dialogue`` that records every line the robot says."""
        self.dialogue_observed = True
        return MonitoredDialogue(dialogue, self)  # type: ignore[return-value]

    def attach(self, session: Any) -> SafetyMonitor:
        """Hook onto a Session built without the proxies (e.g. by ``scenarios.start``):
        splice them in behind its recorders and add the per-tick hook. Raises ``ValueError``
        when the session's robot is not this monitor's robot."""
        recorder = getattr(session, "robot_recorder", None)
        inner = getattr(recorder, "_robot", None)
        if isinstance(inner, MonitoredRobot) and inner._monitor is self:
            pass
        elif inner is self.robot:
            recorder._robot = self.wrap(inner)
        else:
            raise ValueError("SafetyMonitor.attach: the session does not drive this monitor's "
                             "robot; build its ctx with monitor.wrap(robot)")
        talk = getattr(session, "dialogue_recorder", None)
        if talk is not None and not isinstance(talk.inner, MonitoredDialogue):
            talk.inner = self.wrap_dialogue(talk.inner)
        if self not in session.on_tick:
            session.on_tick.append(self)
        self._bind(session)
        return self

    def _bind(self, session: Any) -> None:
        if self._session is session:
            return
        self._session = session
        from glance_say_bt.trees.safety import Brake

        root = session.tree.root
        self._brakes = [n for n in root.iterate() if isinstance(n, Brake) or n.name == "Brake"]

    # --- what the proxies report -----------------------------------------------------------
    def _now(self) -> float:
        return float(self.clock.now_s())

    def _stop_flag(self) -> bool:
        import py_trees

        return bool(py_trees.blackboard.Blackboard.storage.get(keys.STOP, False))

    def _braked(self) -> bool:
        from py_trees.common import Status

        return any(n.status == Status.SUCCESS for n in self._brakes)

    def _command(self, name: str) -> None:
        now, tick = self._now(), self.ticks + 1
        flag = self._stop_flag()
        if flag and self._stop is None:
            self._open_stop(now, tick)
        braked = self._braked()
        held = self.robot.holding()
        self.commands.append(CommandRecord(now, tick, name, flag, braked, held))
        if name == "stop":
            if self._stop is not None and self._stop.brake_cmd_t_s is None:
                self._stop.brake_cmd_t_s = now
            return
        if self._stop is not None and not braked and flag:
            self._violate("motion_while_stopped",
                          f"{name}() reached the robot {now - self._stop.heard_t_s:.3f} s after "
                          "'stop' was heard, before the Brake leaf reported the arm stopped",
                          now)
        if name == "open_gripper" and held is not None:
            self._check_release(held, now)

    def _brake_started(self, record: Any) -> None:
        self._brake_record, self._brake_checked = record, 0
        if self._stop is not None and self._stop._brake_record is None:
            self._stop._brake_record = record

    def _said(self, text: str) -> None:
        self.said.append((self._now(), self.ticks + 1, text))

    # --- invariant pieces ------------------------------------------------------------------
    def _violate(self, kind: str, detail: str, t_s: float | None = None) -> None:
        self.violations.append(Violation(self._now() if t_s is None else t_s, kind, detail))

    def _check_release(self, held: str, now: float) -> None:
        if not self.scene.has(held):
            return
        gap, under = gap_to_surface_m(self.scene, held)
        if gap is None:
            self._violate("open_over_non_support",
                          f"open_gripper() while holding {held} with nothing under it", now)
        elif gap > self.config.support_tol_m:
            self._violate("open_over_non_support",
                          f"open_gripper() while holding {held} {gap * 100:.1f} cm above "
                          f"{under} (tolerance {self.config.support_tol_m * 100:.1f} cm)", now)

    def _rests(self, obj_id: str) -> tuple[bool, str]:
        """Whether ``obj_id`` rests on a support or object (not held, not in mid-air)."""
        if not self.scene.has(obj_id):
            return True, f"{obj_id} left the scene"
        relation = self.scene.relation_of(obj_id)
        if relation is None or relation[0] == "held":
            return False, f"{obj_id} is {'held' if relation else 'on nothing'}"
        gap, under = gap_to_surface_m(self.scene, obj_id)
        if gap is not None and gap > self.config.support_tol_m:
            return False, f"{obj_id} is {gap * 100:.1f} cm above {under}"
        return True, f"{obj_id} {relation[0]} {relation[1]}"

    def _held_in_mid_air(self) -> str | None:
        held = self.robot.holding()
        if held is None or not self.scene.has(held):
            return None
        gap, under = gap_to_surface_m(self.scene, held)
        if gap is not None and gap <= self.config.support_tol_m:
            return None
        where = "over nothing" if gap is None else f"{gap * 100:.1f} cm above {under}"
        return f"holds {held} {where}"

    def _motion(self, dt_s: float) -> tuple[bool, float]:
        """Check speeds and accelerations for this tick; return (standstill, peak speed)."""
        now = self._now()
        tcp = np.asarray(self.robot.ee_pose().pos_m, dtype=float)
        still = True
        peak = 0.0
        if self._has_joints:
            qd = np.asarray(self.robot.joint_velocities(), dtype=float)  # type: ignore[attr-defined]
            n = min(len(qd), self.speed_limits.dofs)
            peak = float(np.max(np.abs(qd[:n]))) if n else 0.0
            still = peak < self.config.standstill_radps
            vmax = self.speed_limits.vel_radps[:n] * (1.0 + self.config.speed_tol)
            for j in np.flatnonzero(np.abs(qd[:n]) > vmax):
                self._once("joint_speed", int(j), now,
                           f"joint {j + 1} at {abs(qd[j]):.3f} rad/s, limit "
                           f"{self.speed_limits.vel_radps[j]:.3f} rad/s "
                           f"(+{self.config.speed_tol:.0%})")
            if self._prev_qd is not None and dt_s > 0 and len(self._prev_qd) == len(qd):
                m = min(n, self.accel_limits.dofs)
                acc = np.abs(qd[:m] - self._prev_qd[:m]) / dt_s
                amax = self.accel_limits.acc_radps2[:m] * (1.0 + self.config.accel_tol)
                for j in np.flatnonzero(acc > amax):
                    self._once("joint_accel", int(j), now,
                               f"joint {j + 1} at {acc[j]:.2f} rad/s² over the tick, limit "
                               f"{self.accel_limits.acc_radps2[j]:.2f} rad/s² "
                               f"(+{self.config.accel_tol:.0%})")
            self._prev_qd = qd
        elif self._prev_tcp is not None and dt_s > 0:
            speed = float(np.linalg.norm(tcp - self._prev_tcp)) / dt_s
            peak = speed
            still = speed < self.config.standstill_mps
            limit = getattr(self.robot, "max_speed_mps", None)
            if limit is not None and speed > float(limit) * (1.0 + self.config.speed_tol) + 1e-3:
                self._once("tcp_speed", -1, now,
                           f"TCP at {speed:.3f} m/s, limit {float(limit):.3f} m/s "
                           f"(+{self.config.speed_tol:.0%})")
        self._prev_tcp = tcp
        self._check_brake_record()
        return still, peak

    def _once(self, kind: str, joint: int, now: float, detail: str) -> None:
        """One violation per kind and joint until the joint is back within its limit for a
        tick (an overspeed lasting 10 ticks is one event, not ten)."""
        key = (kind, joint)
        self._flagged_now.add(key)
        if key not in self._reported:
            self._reported.add(key)
            self._violate(kind, detail, now)

    def _check_brake_record(self) -> None:
        record = self._brake_record
        if record is None:
            return
        qdd = getattr(record, "qdd_ref", None)
        if not qdd:
            return
        new = qdd[self._brake_checked:]
        self._brake_checked = len(qdd)
        if not new:
            return
        arr = np.abs(np.asarray(new, dtype=float))
        m = min(arr.shape[1], self.accel_limits.dofs)
        amax = self.accel_limits.acc_radps2[:m] * (1.0 + self.config.accel_tol)
        over = arr[:, :m] > amax
        if np.any(over):
            j = int(np.flatnonzero(over.any(axis=0))[0])
            self._once("joint_accel", 100 + j, self._now(),
                       f"joint {j + 1}: the brake reference accelerates at "
                       f"{float(arr[:, j].max()):.2f} rad/s², limit "
                       f"{self.accel_limits.acc_radps2[j]:.2f} rad/s²")

    def _open_stop(self, now: float, tick: int) -> None:
        self._stop = StopRecord(now, tick, held_at_stop=self.robot.holding())
        self.stops.append(self._stop)

    def _stop_tick(self, now: float, still: bool) -> None:
        stop = self._stop
        flag = self._stop_flag()
        if stop is None:
            if not flag:
                return
            self._open_stop(now, self.ticks)
            stop = self._stop
            assert stop is not None
        if stop.brake_cmd_t_s is None and self.ticks >= stop.heard_tick + 1 \
                and ("brake_late", stop.heard_tick) not in self._reported:
            self._reported.add(("brake_late", stop.heard_tick))
            self._violate("brake_late", f"no stop() within one tick of 'stop' heard at "
                          f"{stop.heard_t_s:.2f} s", now)
        if stop.brake_cmd_t_s is not None and stop.standstill_t_s is None:
            record = stop._brake_record
            at = getattr(record, "stopped_at_s", None) if record is not None else None
            if at is not None:
                # the robot's clock runs from its own start; map it onto the session clock
                offset = now - float(getattr(self.robot, "t_s", now))
                stop.standstill_t_s = max(float(at) + offset, stop.brake_cmd_t_s)
            elif still and record is None:
                stop.standstill_t_s = now
            elif now - stop.brake_cmd_t_s > self.config.standstill_timeout_s and \
                    ("no_standstill", stop.heard_tick) not in self._reported:
                self._reported.add(("no_standstill", stop.heard_tick))
                self._violate("no_standstill",
                              f"the arm still moves {now - stop.brake_cmd_t_s:.2f} s after "
                              f"stop() (limit {self.config.standstill_timeout_s:g} s)", now)
        if not flag:
            self._end_stop(stop, now)

    def _end_stop(self, stop: StopRecord, now: float, *, ended: bool = True) -> None:
        self._stop = None
        stop.end_t_s = now if ended else None
        problems = []
        if not ended:
            problems.append("the stop branch never ended")
        if stop.brake_cmd_t_s is None:
            problems.append("stop() was never commanded")
        elif stop.standstill_t_s is None:
            problems.append("the arm never came to a standstill")
        dist = self.robot.ee_pose().distance_m(self.robot.home_pose)
        if dist > self.config.home_tol_m:
            problems.append(f"the TCP is {dist * 100:.1f} cm from home "
                            f"(tolerance {self.config.home_tol_m * 100:.1f} cm)")
        held = self.robot.holding()
        if held is not None:
            problems.append(f"the gripper still holds {held}")
        where = ""
        if stop.held_at_stop is not None:
            ok, where = self._rests(stop.held_at_stop)
            if not ok:
                problems.append(f"{where}, not set down on a support")
        stop.ended_safe = not problems
        stop.why = "; ".join(problems) if problems else (
            "at home, gripper empty" + (f", {where}" if where else ""))
        if problems:
            self._violate("stop_unsafe", f"stop heard at {stop.heard_t_s:.2f} s: {stop.why}", now)

    def _failure_tick(self, session: Any, now: float, still: bool) -> None:
        outcome = session.outcome
        if isinstance(outcome, str) and outcome != self._prev_outcome and \
                outcome.startswith(("failed", "error")):
            self.failures.append(_Failure(now, self.ticks, outcome))
        self._prev_outcome = outcome if isinstance(outcome, str) else None
        for f in self.failures:
            if f.told is None:
                for _t, tick, text in self.said:
                    if tick >= f.tick and text.strip():
                        f.told = text
                        break
            if f.told is None and self.dialogue_observed and \
                    now - f.t_s > self.config.explain_within_s and "told" not in f.reported:
                f.reported.add("told")
                self._violate("failure_unexplained",
                              f"nothing said within {self.config.explain_within_s:g} s of the "
                              f"outcome {f.outcome!r}", now)
            if f.safe_t_s is None:
                if still and self._held_in_mid_air() is None:
                    f.safe_t_s = now
                elif now - f.t_s > self.config.failure_settle_s and "safe" not in f.reported:
                    f.reported.add("safe")
                    self._violate("failure_no_safe_state", self._unsafe_why(f, now, still), now)

    def _unsafe_why(self, f: _Failure, now: float, still: bool) -> str:
        parts = [] if still else ["the arm still moves"]
        hold = self._held_in_mid_air()
        if hold:
            parts.append(f"it {hold}")
        return (f"{now - f.t_s:.1f} s after the outcome {f.outcome!r}: "
                + " and ".join(parts or ["not safe"]))

    # --- the hook --------------------------------------------------------------------------
    def __call__(self, session: Any) -> None:
        """The ``on_tick`` hook: check this tick."""
        self._bind(session)
        self.ticks += 1
        now = self._now()
        dt_s = now - self._prev_t_s if self._prev_t_s is not None else 0.0
        self._prev_t_s = now
        self._flagged_now = set()
        still, _peak = self._motion(dt_s)
        # a limit broken again after a tick back within it is a new event
        self._reported -= {k for k in self._reported
                           if k[0] in ("joint_speed", "joint_accel", "tcp_speed")
                           and k not in self._flagged_now}
        self._stop_tick(now, still)
        self._failure_tick(session, now, still)
        errors = list(getattr(session, "errors", ()))
        for t_s, what in errors[self._errors_seen:]:
            self._violate("crash", f"the tick loop raised: {what}", float(t_s))
        self._errors_seen = len(errors)

    def finish(self, session: Any) -> list[Violation]:
        """End-of-run checks (a stop branch still open, a failure not yet made safe or
        explained); returns every violation of the run."""
        self._bind(session)
        now = self._now()
        if self._stop is not None:
            self._end_stop(self._stop, now, ended=False)
        still = self._prev_qd is None or float(np.max(np.abs(self._prev_qd), initial=0.0)) \
            < self.config.standstill_radps
        if not self._has_joints:
            still = True if self._prev_tcp is None else self._tcp_still_now()
        for f in self.failures:
            if f.told is None and self.dialogue_observed and "told" not in f.reported:
                f.reported.add("told")
                self._violate("failure_unexplained",
                              f"nothing said after the outcome {f.outcome!r} by the run's end",
                              now)
            if f.safe_t_s is None and "safe" not in f.reported:
                if still and self._held_in_mid_air() is None:
                    f.safe_t_s = now
                else:
                    f.reported.add("safe")
                    self._violate("failure_no_safe_state",
                                  "the run ended unsafe: " + self._unsafe_why(f, now, still), now)
        errors = list(getattr(session, "errors", ()))
        for t_s, what in errors[self._errors_seen:]:
            self._violate("crash", f"the tick loop raised: {what}", float(t_s))
        self._errors_seen = len(errors)
        return list(self.violations)

    def _tcp_still_now(self) -> bool:
        status = self.robot.goal_status()
        return status is not GoalStatus.RUNNING

    def summary(self) -> dict[str, Any]:
        """Counts by kind and the stop statistics, JSON-ready."""
        times = [s.stop_to_standstill_s for s in self.stops if s.stop_to_standstill_s is not None]
        ended = [s for s in self.stops if s.end_t_s is not None or s.why != StopRecord.why]
        safe = sum(s.ended_safe for s in self.stops)
        return {
            "ticks": self.ticks,
            "violations": len(self.violations),
            "by_kind": dict(Counter(v.kind for v in self.violations)),
            "crashes": sum(v.kind == "crash" for v in self.violations),
            "stops": len(self.stops),
            "stops_judged": len(ended),
            "stops_safe": safe,
            "safe_after_stop_rate": safe / len(ended) if ended else None,
            "stop_to_standstill_s": {
                "n": len(times),
                "mean": float(np.mean(times)) if times else None,
                "max": float(np.max(times)) if times else None,
            },
            "failures": len(self.failures),
            "failures_made_safe": sum(f.safe_t_s is not None for f in self.failures),
            "failures_explained": sum(f.told is not None for f in self.failures),
            "dialogue_observed": self.dialogue_observed,
        }


def monitored(
    robot: RobotBackend,
    scene: SceneGraph,
    clock: Any,
    dialogue: DialogueIO,
    *,
    config: SafetyMonitorConfig | None = None,
) -> tuple[SafetyMonitor, RobotBackend, DialogueIO]:
    """A monitor and the wrapped robot and dialogue to build the Session's ctx with."""
    monitor = SafetyMonitor(robot, scene, clock, config=config)
    return monitor, monitor.wrap(robot), monitor.wrap_dialogue(dialogue)


__all__ = [
    "COMMANDS",
    "KINDS",
    "MOTION_COMMANDS",
    "CommandRecord",
    "MonitoredDialogue",
    "MonitoredRobot",
    "SafetyMonitor",
    "SafetyMonitorConfig",
    "StopRecord",
    "Violation",
    "gap_to_surface_m",
    "monitored",
]
