"""Motion-planning faults behind :class:`~glance_say_bt.robot.backend.RobotBackend`.

On each ``move_to``, with probability ``ik_failure`` (else ``joint_limit``) the goal fails
at once, the way a real backend fails a goal it cannot solve: the status is FAILED, the
reason says ``"injected IK failure"`` / ``"injected joint limit"``, and the arm does not
start to move (a motion still running from the previous goal is braked, as ``move_to``
replaces it). ``home()`` is never failed: it is the way to the safe state. Everything else
is passed through unchanged.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from glance_say_bt.clock import Clock
from glance_say_bt.faults.config import FaultConfig
from glance_say_bt.faults.log import FaultLog
from glance_say_bt.robot.backend import GoalStatus, RobotBackend
from glance_say_bt.spatial import Pose


def _fmt(pose: Any) -> str:
    try:
        return "(" + ", ".join(f"{v:.3f}" for v in pose.pos_m) + ") m"
    except (AttributeError, TypeError, ValueError):
        return repr(pose)


class FaultyRobot:
    """A :class:`RobotBackend` that fails some ``move_to`` goals of ``inner`` on purpose.

    Log times come from ``clock`` when given, else the inner robot's ``t_s``.
    """

    def __init__(self, inner: RobotBackend, config: FaultConfig, rng: np.random.Generator,
                 log: FaultLog, *, clock: Clock | None = None) -> None:
        self.inner, self.config, self.rng, self.log, self.clock = inner, config, rng, log, clock
        self._injected: str | None = None  # the reason of the injected failure, until cleared
        self.injected_failures = 0

    def __getattr__(self, name: str) -> Any:
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    def _now(self) -> float:
        if self.clock is not None:
            return float(self.clock.now_s())
        return float(getattr(self.inner, "t_s", 0.0))

    # --- state -------------------------------------------------------------------------------
    def ee_pose(self) -> Pose:
        return self.inner.ee_pose()

    def joint_positions(self) -> np.ndarray:
        return self.inner.joint_positions()

    @property
    def home_pose(self) -> Pose:
        return self.inner.home_pose

    @property
    def gripper_width_m(self) -> float:
        return self.inner.gripper_width_m

    # --- arm goals ---------------------------------------------------------------------------
    def move_to(self, pose: Pose, *, speed_mps: float | None = None) -> None:
        c = self.config
        self._injected = None
        reason, kind = None, ""
        if c.ik_failure > 0 and self.rng.random() < c.ik_failure:
            reason = (f"injected IK failure: no inverse-kinematics solution for the target "
                      f"{_fmt(pose)}")
            kind = "ik_failure"
        elif c.joint_limit > 0 and self.rng.random() < c.joint_limit:
            reason = (f"injected joint limit: the path to {_fmt(pose)} would take a joint "
                      f"past its limit")
            kind = "joint_limit"
        if reason is None:
            self.inner.move_to(pose, speed_mps=speed_mps)
            return
        if not isinstance(pose, Pose):  # bad input fails as the real backend fails it
            self.inner.move_to(pose, speed_mps=speed_mps)
            return
        if self.inner.goal_status() is GoalStatus.RUNNING:
            self.inner.stop()  # the new goal replaces the running one; the arm brakes
        self._injected = reason
        self.injected_failures += 1
        self.log.record(self._now(), kind, reason)

    def move_velocity(self, lin_mps: Sequence[float], ang_radps: Sequence[float]) -> None:
        self._injected = None
        self.inner.move_velocity(lin_mps, ang_radps)

    def home(self) -> None:
        self._injected = None
        self.inner.home()

    def stop(self) -> None:
        self._injected = None
        self.inner.stop()

    def goal_status(self) -> GoalStatus:
        return GoalStatus.FAILED if self._injected is not None else self.inner.goal_status()

    def failure_reason(self) -> str | None:
        return self._injected if self._injected is not None else self.inner.failure_reason()

    # --- gripper -----------------------------------------------------------------------------
    def open_gripper(self) -> None:
        self.inner.open_gripper()

    def close_gripper(self) -> None:
        self.inner.close_gripper()

    def gripper_busy(self) -> bool:
        return self.inner.gripper_busy()

    def holding(self) -> str | None:
        return self.inner.holding()

    # --- world -------------------------------------------------------------------------------
    def step(self, dt_s: float) -> None:
        self.inner.step(dt_s)
