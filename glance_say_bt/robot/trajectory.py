"""Jerk-limited joint trajectories for the Panda, by ruckig: to a joint goal, along a straight
TCP line, and online to a target joint velocity (velocity control and braking).

Why three kinds: a joint-space move is the quickest way between two postures but its TCP
path curves, which is fine in free space and wrong for a descent onto an object or a carry
between neighbours; those follow a straight line. The straight line is followed as a *path*:
IK waypoints every centimetre (each warm-started from the last, so the arm stays on one
branch), a cubic joint spline ``q(s)`` through them and a 1-DoF ruckig profile ``s(t)`` whose
limits keep the TCP speed and every joint's velocity and acceleration within bounds. Velocity
control (the Cartesian velocity interface, and ``stop()``'s brake) runs ruckig online.

Offline trajectories are sampled once, at the servo rate (1 kHz), into arrays: stepping the
simulation then costs an index, and braking can start from any sample's exact state.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import ruckig
from scipy.interpolate import CubicSpline

from glance_say_bt.robot import panda
from glance_say_bt.robot.ik import PandaIK
from glance_say_bt.spatial import matrix_to_quat, quat_slerp, quat_to_matrix


class PathError(ValueError):
    """A trajectory that cannot be planned; the message says why in words."""


@dataclass(frozen=True)
class JointLimits:
    """Per-joint velocity, acceleration and jerk bounds (rad/s, rad/s², rad/s³)."""

    vel_radps: np.ndarray
    acc_radps2: np.ndarray
    jerk_radps3: np.ndarray

    def __post_init__(self) -> None:
        for name in ("vel_radps", "acc_radps2", "jerk_radps3"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.ndim != 1 or not np.all(np.isfinite(value)) or np.any(value <= 0):
                raise ValueError(f"JointLimits.{name} must be positive numbers, got {value!r}")
            object.__setattr__(self, name, value)
        if not (len(self.vel_radps) == len(self.acc_radps2) == len(self.jerk_radps3)):
            raise ValueError("JointLimits: vel, acc and jerk need one value per joint each")

    @classmethod
    def panda(cls, vel_scale: float = 1.0, acc_scale: float = 1.0,
              jerk_scale: float = 1.0) -> JointLimits:
        """Franka's datasheet limits, each optionally scaled down."""
        return cls(panda.VEL_LIMIT_RADPS, panda.ACC_LIMIT_RADPS2, panda.JERK_LIMIT_RADPS3).scaled(
            vel_scale, acc_scale, jerk_scale
        )

    def scaled(self, vel: float = 1.0, acc: float = 1.0, jerk: float = 1.0) -> JointLimits:
        for name, value in (("vel", vel), ("acc", acc), ("jerk", jerk)):
            if not (math.isfinite(value) and 0 < value <= 1):
                raise ValueError(f"JointLimits.scaled: {name} must be in (0, 1], got {value!r}")
        return JointLimits(self.vel_radps * vel, self.acc_radps2 * acc, self.jerk_radps3 * jerk)

    @property
    def dofs(self) -> int:
        return len(self.vel_radps)


@dataclass(frozen=True)
class SampledTrajectory:
    """A trajectory sampled every ``dt_s``: sample ``k`` is the state at ``k * dt_s`` (the
    last one at the end, at rest). ``kind`` is ``"joint"``, ``"line"`` or ``"hold"``."""

    dt_s: float
    q: np.ndarray  # (samples, dofs)
    qd: np.ndarray
    qdd: np.ndarray
    kind: str

    @property
    def samples(self) -> int:
        return len(self.q)

    @property
    def duration_s(self) -> float:
        return (len(self.q) - 1) * self.dt_s

    def state(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration at sample ``k`` (held at the end)."""
        k = min(max(int(k), 0), len(self.q) - 1)
        return self.q[k], self.qd[k], self.qdd[k]


def _vec(name: str, values: Sequence[float] | None, n: int, default: float = 0.0) -> np.ndarray:
    if values is None:
        return np.full(n, default)
    out = np.asarray(values, dtype=float)
    if out.shape != (n,) or not np.all(np.isfinite(out)):
        raise ValueError(f"{name} must be {n} finite numbers, got {values!r}")
    return out


def _ruckig_offline(inp: ruckig.InputParameter, dofs: int) -> ruckig.Trajectory:
    trajectory = ruckig.Trajectory(dofs)
    try:
        result = ruckig.Ruckig(dofs).calculate(inp, trajectory)
    except RuntimeError as exc:  # ruckig raises on invalid input in its Python binding
        raise PathError(f"ruckig could not plan the motion: {exc}") from exc
    if result not in (ruckig.Result.Working, ruckig.Result.Finished):
        raise PathError(f"ruckig could not plan the motion ({result.name})")
    return trajectory


def _sample(trajectory: ruckig.Trajectory, dt_s: float) -> tuple[np.ndarray, ...]:
    duration = float(trajectory.duration)
    steps = max(1, math.ceil(duration / dt_s - 1e-9))
    times = [min(k * dt_s, duration) for k in range(steps + 1)]
    pos, vel, acc = [], [], []
    for t in times:
        p, v, a = trajectory.at_time(t)[:3]
        pos.append(p)
        vel.append(v)
        acc.append(a)
    return np.array(pos), np.array(vel), np.array(acc)


def joint_trajectory(
    q_start: Sequence[float],
    q_goal: Sequence[float],
    limits: JointLimits,
    *,
    dt_s: float = 0.001,
    qd_start: Sequence[float] | None = None,
    qdd_start: Sequence[float] | None = None,
    min_duration_s: float | None = None,
) -> SampledTrajectory:
    """A time-synchronised, jerk-limited move to ``q_goal`` (at rest), from a state that may
    be moving; at least ``min_duration_s`` long when given (slower, same shape)."""
    n = limits.dofs
    q0, q1 = _vec("q_start", q_start, n), _vec("q_goal", q_goal, n)
    inp = ruckig.InputParameter(n)
    inp.current_position = q0.tolist()
    inp.current_velocity = _vec("qd_start", qd_start, n).tolist()
    inp.current_acceleration = _vec("qdd_start", qdd_start, n).tolist()
    inp.target_position = q1.tolist()
    inp.target_velocity = [0.0] * n
    inp.target_acceleration = [0.0] * n
    inp.max_velocity = limits.vel_radps.tolist()
    inp.max_acceleration = limits.acc_radps2.tolist()
    inp.max_jerk = limits.jerk_radps3.tolist()
    if min_duration_s is not None:
        inp.minimum_duration = float(min_duration_s)
    q, qd, qdd = _sample(_ruckig_offline(inp, n), dt_s)
    q[-1] = q1
    return SampledTrajectory(dt_s, q, qd, qdd, "joint")


def hold_trajectory(q: Sequence[float], dt_s: float = 0.001) -> SampledTrajectory:
    """Stay at ``q`` (a goal already reached)."""
    q = np.asarray(q, dtype=float)[None, :]
    return SampledTrajectory(dt_s, q.copy(), np.zeros_like(q), np.zeros_like(q), "hold")


def tcp_speed_mps(ik: PandaIK, traj: SampledTrajectory, every: int = 10) -> np.ndarray:
    """The TCP's linear speed at every ``every``-th sample (J(q) q̇)."""
    idx = np.arange(0, traj.samples, max(1, int(every)))
    return np.array([np.linalg.norm(ik.jacobian(traj.q[k])[:3] @ traj.qd[k]) for k in idx])


# --- straight lines ------------------------------------------------------------------------


def line_waypoints(
    ik: PandaIK,
    q_start: Sequence[float],
    goal_T: np.ndarray,
    *,
    step_m: float = 0.01,
    step_rad: float = 0.05,
    max_joint_step_rad: float = 0.25,
) -> tuple[np.ndarray, np.ndarray]:
    """IK solutions along the straight TCP line from FK(``q_start``) to ``goal_T`` (base
    frame): positions linear, orientation slerped, a knot every ``step_m`` / ``step_rad``,
    each solve warm-started from the last. Returns the knots' path parameters ``s`` in
    [0, 1] and configurations; ``PathError`` when a knot has no solution on the branch."""
    q0 = np.asarray(q_start, dtype=float)
    start_T = ik.fk(q0)
    p0, p1 = start_T[:3, 3], goal_T[:3, 3]
    quat0, quat1 = matrix_to_quat(start_T[:3, :3]), matrix_to_quat(goal_T[:3, :3])
    length = float(np.linalg.norm(p1 - p0))
    dot = abs(sum(a * b for a, b in zip(quat0, quat1, strict=True)))
    angle = 2.0 * math.acos(min(1.0, dot))
    count = max(1, math.ceil(length / step_m), math.ceil(angle / step_rad))
    s_knots = np.linspace(0.0, 1.0, count + 1)
    qs = [q0]
    target = np.eye(4)
    for k, s in enumerate(s_knots[1:], start=1):
        target[:3, 3] = p0 + s * (p1 - p0)
        target[:3, :3] = quat_to_matrix(quat_slerp(quat0, quat1, float(s)))
        result = ik.solve(
            target if k < count else goal_T, qs[-1], restarts=0, pos_tol_m=1e-6,
            rot_tol_rad=1e-5, nullspace_gain=0.0,
        )
        jump = float(np.max(np.abs(result.q - qs[-1])))
        if not result.converged or jump > max_joint_step_rad:
            where = f"{100.0 * s:.0f}% of the way, at {_fmt(target[:3, 3])} m"
        if not result.converged:
            raise PathError(f"the straight line cannot be followed {where}: {result.reason}")
        if jump > max_joint_step_rad:
            joint = int(np.argmax(np.abs(result.q - qs[-1]))) + 1
            raise PathError(
                f"the straight line cannot be followed {where}: joint {joint} would jump "
                f"{jump:.2f} rad (a singularity or joint limit on the line)"
            )
        qs.append(result.q)
    return s_knots, np.array(qs)


def line_trajectory(
    ik: PandaIK,
    q_start: Sequence[float],
    goal_T: np.ndarray,
    *,
    speed_mps: float,
    angular_radps: float,
    limits: JointLimits,
    dt_s: float = 0.001,
    lin_acc_mps2: float = 3.0,
    ang_acc_radps2: float = 8.0,
    step_m: float = 0.01,
) -> SampledTrajectory:
    """A rest-to-rest move of the TCP along the straight line to ``goal_T`` (base frame):
    TCP speed <= ``speed_mps``, turning <= ``angular_radps``, every joint within ``limits``
    (checked on the sampled result, slowed down until it is). ``PathError`` if the line
    cannot be followed. The TCP's accelerations, 3 m/s² and 8 rad/s², are a quarter and a
    third of the datasheet's Cartesian 13 m/s² and 25 rad/s² (most moves are a few
    centimetres to 30 cm, so they set most of a move's time; 1 and 4 before issue 22)."""
    if not (speed_mps > 0 and angular_radps > 0):
        raise ValueError(f"speed_mps and angular_radps must be > 0, got {speed_mps!r}, "
                         f"{angular_radps!r}")
    s_knots, q_knots = line_waypoints(ik, q_start, goal_T, step_m=step_m)
    start_T = ik.fk(q_knots[0])
    length = float(np.linalg.norm(goal_T[:3, 3] - start_T[:3, 3]))
    trace = float(np.trace(start_T[:3, :3].T @ goal_T[:3, :3]))
    angle = math.acos(max(-1.0, min(1.0, (trace - 1.0) / 2.0)))
    if float(np.max(np.abs(q_knots[-1] - q_knots[0]))) < 1e-9:
        return hold_trajectory(q_knots[-1], dt_s)
    spline = CubicSpline(s_knots, q_knots, axis=0) if len(s_knots) > 2 else None
    dense = np.linspace(0.0, 1.0, 20 * (len(s_knots) - 1) + 1)
    if spline is None:  # one segment: a straight joint-space segment
        d1 = np.abs(q_knots[1] - q_knots[0])
        d2 = np.zeros_like(d1)
    else:
        d1 = np.max(np.abs(spline(dense, 1)), axis=0)
        d2 = np.max(np.abs(spline(dense, 2)), axis=0)
    d1 = np.maximum(d1, 1e-9)
    vel, acc, jerk = limits.vel_radps, limits.acc_radps2, limits.jerk_radps3
    v_s = float(np.min(vel / d1))
    v_s = min(v_s, float(np.min(np.sqrt(0.5 * acc / np.maximum(d2, 1e-9)))))
    a_s = float(np.min(0.5 * acc / d1))
    j_s = float(np.min(0.5 * jerk / d1))
    if length > 1e-9:
        v_s, a_s = min(v_s, speed_mps / length), min(a_s, lin_acc_mps2 / length)
    if angle > 1e-9:
        v_s, a_s = min(v_s, angular_radps / angle), min(a_s, ang_acc_radps2 / angle)
    for _ in range(4):
        traj = _sample_path(s_knots, q_knots, spline, v_s, a_s, j_s, dt_s)
        ratio = max(
            float(np.max(np.abs(traj.qd) / vel)), float(np.max(np.abs(traj.qdd) / acc))
        )
        if ratio <= 1.0:
            return traj
        v_s, a_s = v_s / math.sqrt(ratio) / 1.05, a_s / ratio / 1.05
    raise PathError("the straight line needs joint speeds beyond the limits even when slowed")


def _sample_path(
    s_knots: np.ndarray,
    q_knots: np.ndarray,
    spline: CubicSpline | None,
    v_s: float,
    a_s: float,
    j_s: float,
    dt_s: float,
) -> SampledTrajectory:
    inp = ruckig.InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [0.0], [0.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [1.0], [0.0], [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v_s], [a_s], [j_s]
    s, sd, sdd = (a[:, 0] for a in _sample(_ruckig_offline(inp, 1), dt_s))
    s = np.clip(s, 0.0, 1.0)
    if spline is None:
        dq = q_knots[1] - q_knots[0]
        q = q_knots[0] + s[:, None] * dq
        qd = sd[:, None] * dq
        qdd = sdd[:, None] * dq
    else:
        d1 = spline(s, 1)
        q = spline(s)
        qd = d1 * sd[:, None]
        qdd = d1 * sdd[:, None] + spline(s, 2) * (sd**2)[:, None]
    q[-1] = q_knots[-1]
    return SampledTrajectory(dt_s, q, qd, qdd, "line")


def _fmt(pos_m: Sequence[float]) -> str:
    return "(" + ", ".join(f"{v:.2f}" for v in pos_m) + ")"


# --- velocity control ------------------------------------------------------------------------


class VelocityFollower:
    """Online ruckig in velocity control: from the current state to a target joint velocity
    within the acceleration and jerk limits, one ``dt_s`` per :meth:`step` (1 kHz).

    Used for the Cartesian velocity interface (the target changes every step) and for
    braking (target zero).
    """

    def __init__(self, limits: JointLimits, dt_s: float = 0.001) -> None:
        self.limits = limits
        self.dt_s = float(dt_s)
        n = limits.dofs
        self._otg = ruckig.Ruckig(n, self.dt_s)
        self._inp = ruckig.InputParameter(n)
        self._inp.control_interface = ruckig.ControlInterface.Velocity
        self._inp.max_velocity = limits.vel_radps.tolist()
        self._inp.max_acceleration = limits.acc_radps2.tolist()
        self._inp.max_jerk = limits.jerk_radps3.tolist()
        self._inp.target_acceleration = [0.0] * n
        self._out = ruckig.OutputParameter(n)
        self.q = np.zeros(n)
        self.qd = np.zeros(n)
        self.qdd = np.zeros(n)
        self.finished = True

    def reset(self, q: Sequence[float], qd: Sequence[float], qdd: Sequence[float]) -> None:
        n = self.limits.dofs
        self.q = _vec("q", q, n).copy()
        self.qd = _vec("qd", qd, n).copy()
        # ruckig rejects a start outside its acceleration bounds: clip (a tiny jump)
        acc = self.limits.acc_radps2
        self.qdd = np.clip(_vec("qdd", qdd, n), -acc, acc)
        self._inp.current_position = self.q.tolist()
        self._inp.current_velocity = self.qd.tolist()
        self._inp.current_acceleration = self.qdd.tolist()
        self._otg.reset()
        self.finished = False

    def set_target(self, qd_target: Sequence[float]) -> None:
        target = _vec("qd_target", qd_target, self.limits.dofs)
        vel = self.limits.vel_radps
        self._inp.target_velocity = np.clip(target, -vel, vel).tolist()
        self.finished = False

    def step(self) -> bool:
        """Advance one ``dt_s``; True once the target velocity is reached. On a ruckig
        error the state brakes with a constant deceleration instead (never raises)."""
        result = self._otg.update(self._inp, self._out)
        if result in (ruckig.Result.Working, ruckig.Result.Finished):
            self._out.pass_to_input(self._inp)
            self.q = np.array(self._out.new_position)
            self.qd = np.array(self._out.new_velocity)
            self.qdd = np.array(self._out.new_acceleration)
            self.finished = result == ruckig.Result.Finished
            return self.finished
        self._fallback()
        return self.finished

    def _fallback(self) -> None:
        target = np.array(self._inp.target_velocity)
        max_dv = self.limits.acc_radps2 * self.dt_s
        dv = np.clip(target - self.qd, -max_dv, max_dv)
        self.qdd = dv / self.dt_s
        self.q = self.q + (self.qd + 0.5 * dv) * self.dt_s
        self.qd = self.qd + dv
        self._inp.current_position = self.q.tolist()
        self._inp.current_velocity = self.qd.tolist()
        self._inp.current_acceleration = np.zeros(self.limits.dofs).tolist()
        self.finished = bool(np.all(np.abs(target - self.qd) < 1e-9))
