"""How the MuJoCo Panda turns a goal pose into a trajectory: which IK solution (the goal or,
with an empty hand, its half-turned twin), a straight TCP line where one can be followed,
a joint-space move where not.

Why its own module: this is the planning half of
:class:`~glance_say_bt.robot.mujoco_robot.MujocoRobot` (what it does when a command comes);
the robot's other half streams the plan to the servos at 1 kHz. Planning needs only the IK,
where the arm's base stands and the limits, not the physics, and the robot's clearance
check asks it the same questions a move does (so the check and the move agree).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from glance_say_bt.robot import panda
from glance_say_bt.robot.ik import PandaIK
from glance_say_bt.robot.trajectory import (
    JointLimits,
    PathError,
    SampledTrajectory,
    joint_trajectory,
    line_trajectory,
    tcp_speed_mps,
)
from glance_say_bt.spatial import Pose

_FLIP_Z = np.diag([-1.0, -1.0, 1.0, 1.0])  # a half turn about the TCP's approach axis
#: an IK solution with a joint closer than this to its limit costs extra when choosing
#: between a goal and its half-turned twin; closer than LIMIT_REACHED_RAD it counts as
#: not comfortably reachable for pose_clearance_m
_LIMIT_COMFORT_RAD = 0.15
LIMIT_REACHED_RAD = 0.03
#: IK solutions remembered for :meth:`MovePlanner.solve` (the newest go last)
_SOLVED_MEMO = 64
#: a joint-space move with an object in the hand accelerates its joints at most this
#: fraction of the datasheet's (the motion limits before issue 22)
CARRY_JOINT_ACC_SCALE = 0.5


class _KnotIK:
    """The arm's IK as the straight-line planner uses it, with its knots solved to 10 µm /
    0.1 mrad instead of 1 µm / 0.01 mrad, in up to 150 iterations: with the arm near full
    stretch the damped steps crawl below a micrometre, the knot "fails" a few hundred
    nanometres short, and the move fell back to a joint-space sweep (seen on 13 of 36 moves
    of one swap episode); the servos track to a tenth of a millimetre anyway."""

    def __init__(self, ik: PandaIK) -> None:
        self._ik = ik

    def __getattr__(self, name: str) -> Any:
        return getattr(self._ik, name)

    def solve(self, target: Any, seed_q: Any = None, **kwargs: Any) -> Any:
        kwargs["pos_tol_m"] = max(float(kwargs.get("pos_tol_m") or 0.0), 1e-5)
        kwargs["rot_tol_rad"] = max(float(kwargs.get("rot_tol_rad") or 0.0), 1e-4)
        kwargs["max_iterations"] = max(int(kwargs.get("max_iterations") or 0), 150)
        return self._ik.solve(target, seed_q, **kwargs)


class MovePlanner:
    """Plans the arm's moves in its base frame (``world_T_base``: where the base stands).

    Moves keep within ``motion_limits``, sampled every ``dt_s``; straight lines turn at up
    to ``max_angular_radps``; joint-space moves keep the TCP above ``min_height_m`` (world
    z). ``last_plan`` says what the last plan was: ``"line"``, ``"joint"`` or ``"hold"``,
    and why a fallback.
    """

    def __init__(
        self,
        ik: PandaIK,
        world_T_base: np.ndarray,
        *,
        motion_limits: JointLimits,
        max_angular_radps: float,
        min_height_m: float,
        dt_s: float,
    ) -> None:
        self.ik = ik
        self.world_T_base = world_T_base
        self.base_T_world = np.linalg.inv(world_T_base)
        self.motion_limits = motion_limits
        self.max_angular_radps = max_angular_radps
        self.min_height_m = min_height_m
        self.dt_s = dt_s
        self.last_plan: str | None = None
        self._solved: list[tuple[np.ndarray, np.ndarray]] = []  # IK solutions: goal, q

    def candidates(self, pose: Pose, *, with_twin: bool) -> list[np.ndarray]:
        """``pose`` in the base frame and, ``with_twin``, its half-turned twin."""
        goal_T = self.base_T_world @ pose.as_matrix()
        candidates = [goal_T]
        if with_twin:
            candidates.append(goal_T @ _FLIP_Z)
        return candidates

    def remember(self, candidates: Sequence[np.ndarray],
                 solved: Sequence[np.ndarray | None]) -> None:
        """Keep the solutions found for ``candidates``, for :meth:`solve` to start from."""
        for T, qq in zip(candidates, solved, strict=True):
            if qq is not None:
                self._solved.append((T, qq))
        del self._solved[:-_SOLVED_MEMO]

    def line_or_joint_move(
        self, q0: np.ndarray, pose: Pose, speed: float, *, with_twin: bool,
        carrying: bool = False,
    ) -> tuple[SampledTrajectory, Pose]:
        """A straight line to ``pose`` (or, ``with_twin``, to its half-turned twin),
        knots every centimetre, then every 2.5 mm where a joint would jump between two
        (a fast but smooth stretch near a singularity), then the twin's line; a joint-space
        move only when no line can be followed: near objects it sweeps the hand sideways
        (seen knocking a can over on a 13 cm descent whose line jumped 0.27 rad)."""
        candidates = self.candidates(pose, with_twin=with_twin)
        results = [self.solve(T, q0) for T in candidates]
        qs = [r.q if r.converged else None for r in results]
        best = self.pick_solution(qs, q0)
        if best is None:
            raise PathError(results[0].reason or "IK failed")
        order = [best] + [i for i, q in enumerate(qs) if q is not None and i != best]
        first_error: PathError | None = None
        for i in order:
            for step_m in (0.01, 0.0025):
                try:
                    traj = line_trajectory(
                        _KnotIK(self.ik), q0, candidates[i], speed_mps=speed,
                        angular_radps=self.max_angular_radps, limits=self.motion_limits,
                        dt_s=self.dt_s, step_m=step_m,
                    )
                except PathError as exc:
                    first_error = first_error or exc
                    if "jump" not in str(exc):
                        break  # no finer knots help a pose the IK cannot reach
                    continue
                self.last_plan = traj.kind
                return traj, Pose.from_matrix(self.world_T_base @ candidates[i])
        traj = self.joint_move(q0, results[best].q, speed, carrying=carrying)
        self.last_plan = f"joint ({first_error})"
        return traj, Pose.from_matrix(self.world_T_base @ candidates[best])

    def solve(self, goal_T: np.ndarray, q0: np.ndarray) -> Any:
        """The IK from ``q0``; failing that, from where the clearance check found this
        goal reachable (the check and the move then agree, though the arm has moved on to
        a transit pose in between and the local solver would not find it from there)."""
        result = self.ik.solve(goal_T, q0)
        if result.converged or not self._solved:
            return result
        # the nearest goal checked (the scene's poses jitter by a fraction of a millimetre
        # between a leaf's check and the next leaf's move)
        off = [float(np.abs(T[:3, :] - goal_T[:3, :]).max()) for T, _ in self._solved]
        k = int(np.argmin(off))
        if off[k] > 0.01:
            return result
        known = self._solved[k][1]
        again = self.ik.solve(goal_T, known, restarts=0)
        return again if again.converged else result

    def limit_margin_rad(self, q: np.ndarray) -> float:
        """How far the joint of ``q`` nearest to its limit is from it."""
        return float(np.min(np.minimum(q - self.ik.lower_rad, self.ik.upper_rad - q)))

    def pick_solution(self, qs: Sequence[np.ndarray | None], q0: np.ndarray) -> int | None:
        """Of the IK solutions for a goal and its half-turned twin, the one nearest to
        ``q0``, but away from the joint limits: a goal reached with a joint on its stop
        leaves the next straight line no room (the knots' IK stalls there and the move
        falls back to a joint-space sweep)."""
        costs = [
            (float(np.sum(np.abs(q - q0)))
             + 10.0 * max(0.0, _LIMIT_COMFORT_RAD - self.limit_margin_rad(q)), i)
            for i, q in enumerate(qs) if q is not None
        ]
        return min(costs)[1] if costs else None

    def joint_move(self, q0: np.ndarray, q1: np.ndarray, speed: float, *,
                   carrying: bool = False) -> SampledTrajectory:
        """A joint-space move with the TCP speed capped at ``speed`` and the TCP kept above
        the minimum height; ``carrying`` (an object in the hand), its joint accelerations
        at most :data:`CARRY_JOINT_ACC_SCALE` of the datasheet's. Why: a joint-space move
        bounds no TCP acceleration (a straight line does, 3 m/s²), and at 0.85 of the
        datasheet a bottle held by friction slid out of the fingers on the way home (2 of
        60 ``bench control`` episodes)."""
        limits = self.motion_limits
        if carrying:
            cap = panda.ACC_LIMIT_RADPS2 * CARRY_JOINT_ACC_SCALE
            limits = JointLimits(limits.vel_radps, np.minimum(limits.acc_radps2, cap),
                                 limits.jerk_radps3)
        traj = joint_trajectory(q0, q1, limits, dt_s=self.dt_s)
        for _ in range(3):
            peak = float(np.max(tcp_speed_mps(self.ik, traj, every=10)))
            if peak <= speed * 1.02:
                break
            traj = joint_trajectory(
                q0, q1, limits, dt_s=self.dt_s,
                min_duration_s=traj.duration_s * peak / speed * 1.05,
            )
        z = [(self.world_T_base @ self.ik.fk(q))[2, 3] for q in traj.q[::20]]
        if min(z) < self.min_height_m - 0.005:
            raise PathError(
                f"the joint-space move would take the TCP down to z = {min(z):.3f} m, below "
                f"the lowest allowed height {self.min_height_m:.3f} m"
            )
        self.last_plan = "joint"
        return traj
