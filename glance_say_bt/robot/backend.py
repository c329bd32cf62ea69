"""The one interface every robot sits behind: the kinematic test robot, the MuJoCo twin,
and a real Panda.

Every command is non-blocking: it sets a goal and returns; behaviours poll
:meth:`RobotBackend.goal_status` on each tick, so ``update()`` never blocks and a
higher-priority branch (the "stop") can pre-empt at any tick. Simulated backends advance
the world in :meth:`RobotBackend.step`; a real robot's driver moves on its own clock and
implements ``step`` as a no-op.
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from glance_say_bt.spatial import Pose

#: robots keep their last ``COMMAND_LOG_MAX`` commands in ``commands`` (what tests and logs
#: read), the oldest dropped one by one, so an hours-long session's log stays level
COMMAND_LOG_MAX = 512


class GoalStatus(enum.Enum):
    """Where the arm's current goal stands."""

    IDLE = "idle"  # no goal since the last one finished or was stopped
    RUNNING = "running"
    SUCCEEDED = "succeeded"
    FAILED = "failed"  # see failure_reason()
    STOPPED = "stopped"  # braked by stop()


class RobotError(RuntimeError):
    """A command the robot cannot accept (e.g. a pose outside the workspace)."""


@runtime_checkable
class RobotBackend(Protocol):
    """A 7-DoF arm with a parallel gripper, commanded in the world frame (SI units)."""

    # --- state -------------------------------------------------------------------------
    def ee_pose(self) -> Pose:
        """The tool centre point (between the finger pads) in the world frame."""
        ...

    def joint_positions(self) -> np.ndarray:
        """Arm joint angles in radians (7 for a Panda)."""
        ...

    @property
    def home_pose(self) -> Pose:
        """The safe pose :meth:`home` returns to."""
        ...

    # --- arm goals (non-blocking) ----------------------------------------------------------
    def move_to(self, pose: Pose, *, speed_mps: float | None = None) -> None:
        """Move the TCP to ``pose``; replaces any current goal."""
        ...

    def move_velocity(self, lin_mps: Sequence[float], ang_radps: Sequence[float]) -> None:
        """Move the TCP at a Cartesian twist until the next command; status stays RUNNING."""
        ...

    def home(self) -> None:
        """Go to :attr:`home_pose`; a goal like ``move_to``."""
        ...

    def stop(self) -> None:
        """Brake now, within the robot's limits; the goal ends as STOPPED."""
        ...

    def goal_status(self) -> GoalStatus: ...

    def failure_reason(self) -> str | None:
        """Why the last goal FAILED, in words a person can act on; ``None`` otherwise."""
        ...

    # --- gripper (non-blocking) -------------------------------------------------------------
    def open_gripper(self) -> None: ...

    def close_gripper(self) -> None: ...

    def gripper_busy(self) -> bool:
        """True while the fingers are still moving."""
        ...

    @property
    def gripper_width_m(self) -> float: ...

    def holding(self) -> str | None:
        """The id of the object held between the fingers, if any."""
        ...

    # --- world ---------------------------------------------------------------------------
    def step(self, dt_s: float) -> None:
        """Advance a simulated world by ``dt_s``; a real robot does nothing here."""
        ...
