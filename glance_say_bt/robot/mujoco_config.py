"""The settings of the MuJoCo twin of the Panda: its posture at home, speed caps, workspace
floor, joint limits, arrival tolerances and timeouts (SI units).

Why its own module: :class:`~glance_say_bt.robot.mujoco_robot.MujocoRobot` took them as
seventeen keyword arguments next to the world it drives; gathered in one frozen, validated
value they can be built, compared, logged and passed through (``make_twin``) on their own,
and the robot's constructor keeps only what it is given from outside (the model, its data,
the object map, the scene's prefix, the step hook).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from glance_say_bt.robot import panda
from glance_say_bt.robot.checks import positive
from glance_say_bt.robot.trajectory import JointLimits

#: the default ``home_q``: Franka's "ready" posture (:data:`panda.READY_Q`)
READY_Q: tuple[float, ...] = tuple(float(v) for v in panda.READY_Q)

#: the default ``motion_limits`` as fractions of the datasheet's joint velocity,
#: acceleration and jerk limits (:data:`panda.VEL_LIMIT_RADPS`, ...). Why these: the safety
#: monitor lets a measured joint speed reach the motion limit + 10 % (servo lag and
#: overshoot), so 0.85 keeps even that at 0.94 of the datasheet; accelerations are checked
#: against the datasheet itself (+ 10 %), which :meth:`MujocoRobot.stop` already brakes at
#: in full, and 0.85 leaves the servos' tracking transients 15 % under it. (Until issue 22
#: it was half of each: tasks took 1.5 times a real Panda's.)
MOTION_LIMIT_SCALE: tuple[float, float, float] = (0.85, 0.85, 0.85)


@dataclass(frozen=True)
class MujocoRobotConfig:
    """How the MuJoCo Panda moves and when a goal counts as reached, SI units.

    Every number is checked when the config is made (finite, and > 0 where a bound or a
    time), with the message the robot gave when they were its arguments; ``home_q`` is
    checked by the IK when the robot is built (it needs the model's joint limits).
    """

    #: the posture ``home()`` returns to and the arm starts in; the IK's nullspace target
    home_q: Sequence[float] = READY_Q
    #: the TCP's top linear speed (``move_to``'s cap, ``move_velocity``'s cap); the
    #: datasheet's Cartesian limit is 1.7 m/s
    max_speed_mps: float = 0.8
    #: the TCP's top angular speed (straight lines and twists); the datasheet's is 2.5 rad/s
    max_angular_radps: float = 2.0
    #: the lowest TCP height (world z; the table top is 0): ``move_to`` below it fails at
    #: once, ``move_velocity`` stops there, joint-space moves keep above it
    min_height_m: float = 0.01
    #: bounds of planned moves and velocity control; ``None``: the datasheet values scaled
    #: by :data:`MOTION_LIMIT_SCALE`
    motion_limits: JointLimits | None = None
    #: bounds of :meth:`~glance_say_bt.robot.mujoco_robot.MujocoRobot.stop`; ``None``: the
    #: datasheet
    brake_limits: JointLimits | None = None
    #: with an empty hand, reach a pose or its half turn about the approach axis (the same
    #: grasp for a parallel gripper), whichever suits the arm's posture
    symmetric_grasp: bool = True
    #: a move arrives when the TCP is this close to the goal ...
    pos_tol_m: float = 0.002
    #: ... and turned this close to it ...
    angle_tol_rad: float = 0.02
    #: ... and every joint is slower than this
    settle_speed_radps: float = 0.02
    #: how long after its trajectory a move may still settle into ``pos_tol_m``
    settle_timeout_s: float = 1.5
    #: after ``settle_timeout_s``, a move still this close arrives (the hand touching what
    #: it reaches for holds it a hair off) and fails otherwise; never below ``pos_tol_m``
    settled_tol_m: float = 0.005
    #: a joint this far behind its reference for 0.1 s means the arm is blocked
    tracking_tol_rad: float = 0.1
    #: the gripper is busy until its fingers have been still this long after a command
    gripper_settle_s: float = 0.05

    def __post_init__(self) -> None:
        for name in ("max_speed_mps", "max_angular_radps"):
            object.__setattr__(self, name, positive(name, getattr(self, name)))
        min_height_m = float(self.min_height_m)
        if not math.isfinite(min_height_m):
            raise ValueError(f"min_height_m must be finite, got {self.min_height_m!r}")
        object.__setattr__(self, "min_height_m", min_height_m)
        object.__setattr__(self, "symmetric_grasp", bool(self.symmetric_grasp))
        for name in (
            "pos_tol_m",
            "angle_tol_rad",
            "settle_speed_radps",
            "settle_timeout_s",
            "settled_tol_m",
            "tracking_tol_rad",
            "gripper_settle_s",
        ):
            object.__setattr__(self, name, positive(name, getattr(self, name)))
        object.__setattr__(self, "settled_tol_m", max(self.settled_tol_m, self.pos_tol_m))
