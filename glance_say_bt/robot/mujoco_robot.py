"""The MuJoCo twin of the Panda behind :class:`~glance_say_bt.robot.backend.RobotBackend`.

Why this shape: the behaviour tree ticks at 20 Hz and must never block, while the arm is
servoed at 1 kHz. So every command only *plans* (IK in pinocchio, a ruckig trajectory sampled
at 1 kHz) and :meth:`MujocoRobot.step` streams the plan to MuJoCo's joint position servos, one
physics substep per sample. The same semantics as the kinematic robot: non-blocking goals,
:class:`GoalStatus`, failures in words, a ``commands`` log and a ``t_s`` clock; but the grasp
is physical (the fingers squeeze, friction holds; nothing is welded or teleported) and
``holding()`` is read from the contacts.

Motion kinds (see :mod:`glance_say_bt.robot.trajectory`):

* ``move_to``: a straight TCP line (descents, carries), joint-space only when the line
  cannot be followed (a singularity or a joint limit on it);
* ``home``: a joint-space move to ``home_q`` (resets the posture);
* ``move_velocity``: a Cartesian twist by differential IK, smoothed by online ruckig, slowed
  to a stop at the workspace boundary (minimum height, the arm's reach, joint limits);
* ``stop``: online ruckig to zero joint velocity within the datasheet acceleration and jerk
  limits; a command given while the arm moves brakes first, then plans from rest.

Servo streaming: ``ctrl = q_ref + (kv + damping) / kp * q̇_ref`` — the velocity
feed-forward a position servo with damping needs so it tracks without a speed-proportional lag.

The robot is split along its seams: its settings are a :class:`MujocoRobotConfig`
(:mod:`~glance_say_bt.robot.mujoco_config`), the model's indices come from
:mod:`~glance_say_bt.robot.mujoco_indices`, planning is
:class:`~glance_say_bt.robot.move_planner.MovePlanner`, the whole-arm clearance check is
:class:`~glance_say_bt.robot.arm_clearance.ArmClearance`, and the goal bookkeeping it shares
with the kinematic robot is :class:`~glance_say_bt.robot.goals.GoalBook`. This module keeps
the commands and the 1 kHz loop.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from glance_say_bt.robot import panda
from glance_say_bt.robot.arm_clearance import ArmClearance
from glance_say_bt.robot.backend import GoalStatus
from glance_say_bt.robot.checks import fmt_m, positive
from glance_say_bt.robot.goals import GoalBook, pose_dict
from glance_say_bt.robot.ik import PandaIK
from glance_say_bt.robot.move_planner import MovePlanner
from glance_say_bt.robot.mujoco_config import MOTION_LIMIT_SCALE, MujocoRobotConfig
from glance_say_bt.robot.mujoco_indices import ObjectGeoms, PandaIndices
from glance_say_bt.robot.trajectory import (
    JointLimits,
    PathError,
    SampledTrajectory,
    VelocityFollower,
)
from glance_say_bt.spatial import Pose, matrix_to_quat, quat_angle_rad


@dataclass
class BrakeRecord:
    """One braking episode, per physics substep: the commanded (reference) joint state and
    the measured joint velocities, so tests and logs can check the brake kept the limits."""

    t_s: list[float]
    qd_ref: list[np.ndarray]
    qdd_ref: list[np.ndarray]
    qd_meas: list[np.ndarray]
    stopped_at_s: float | None = None  # when the reference reached zero velocity

    def arrays(self) -> dict[str, np.ndarray]:
        """``t_s``, ``qd_ref``, ``qdd_ref``, ``qd_meas`` and ``qdd_meas`` (finite
        differences of the measured velocities) as arrays."""
        t = np.asarray(self.t_s)
        qd_meas = np.asarray(self.qd_meas)
        qdd_meas = np.zeros_like(qd_meas)
        if len(t) > 1:
            qdd_meas[1:] = np.diff(qd_meas, axis=0) / np.diff(t)[:, None]
        return {
            "t_s": t,
            "qd_ref": np.asarray(self.qd_ref),
            "qdd_ref": np.asarray(self.qdd_ref),
            "qd_meas": qd_meas,
            "qdd_meas": qdd_meas,
        }

class MujocoRobot(GoalBook):
    """A :class:`RobotBackend` driving the Panda of ``panda.panda_mjspec()`` inside ``model``.

    Its settings are ``config`` (a :class:`MujocoRobotConfig`; the defaults there when not
    given), and each is also an attribute of the robot (``robot.max_speed_mps``, ...; the
    joint limits resolved to their defaults). ``object_bodies`` maps object ids to MuJoCo
    body names (what :meth:`holding` reports); ``prefix`` is the name prefix the Panda got
    when it was attached into a scene. The arm starts at ``home_q`` with the gripper open
    unless ``start_at_home`` is false. Workspace: the TCP stays at or above ``min_height_m``
    (world z; the table top is 0); ``move_to`` below it fails at once and ``move_velocity``
    stops there. ``motion_limits`` bound planned moves and velocity control (default: the
    datasheet values scaled by ``MOTION_LIMIT_SCALE``); ``brake_limits`` bound
    :meth:`stop` (default: the datasheet).
    ``on_step`` runs at the end of every :meth:`step` (the world syncs its scene graph
    there). Time is ``t_s``.

    A move arrives when the TCP is within ``pos_tol_m`` / ``angle_tol_rad`` of the goal
    and the arm has stopped; if it is still off when its trajectory has been over for
    ``settle_timeout_s``, it arrives if within ``settled_tol_m`` (the hand touching what it
    reaches for, a finger on a cup's side, holds it a hair off) and fails otherwise.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        *,
        config: MujocoRobotConfig | None = None,
        object_bodies: Mapping[str, str] | None = None,
        on_step: Callable[[], None] | None = None,
        prefix: str = "",
        start_at_home: bool = True,
    ) -> None:
        GoalBook.__init__(self)  # t_s, commands, the goal's status
        self.config = config = config if config is not None else MujocoRobotConfig()
        self.model, self.data = model, data
        self.max_speed_mps = config.max_speed_mps
        self.max_angular_radps = config.max_angular_radps
        self.min_height_m = config.min_height_m
        self.on_step = on_step
        self.motion_limits = config.motion_limits or JointLimits.panda(*MOTION_LIMIT_SCALE)
        self.brake_limits = config.brake_limits or JointLimits.panda()
        self.symmetric_grasp = config.symmetric_grasp
        self.pos_tol_m = config.pos_tol_m
        self.angle_tol_rad = config.angle_tol_rad
        self.settle_speed_radps = config.settle_speed_radps
        self.settle_timeout_s = config.settle_timeout_s
        self.settled_tol_m = config.settled_tol_m
        self.tracking_tol_rad = config.tracking_tol_rad
        self.gripper_settle_s = config.gripper_settle_s
        self.dt_s = float(model.opt.timestep)

        self._ids = ids = PandaIndices.find(model, prefix)
        self._objects = ObjectGeoms.find(model, object_bodies or {}, ids.finger_bodies)
        # the arm's base in the world (the IK works in the base frame)
        mujoco.mj_kinematics(model, data)
        base = np.eye(4)
        base[:3, :3] = data.xmat[ids.base_body].reshape(3, 3)
        base[:3, 3] = data.xpos[ids.base_body]
        self._world_T_base = base
        self._base_T_world = np.linalg.inv(base)
        self.ik = PandaIK(rest_q=config.home_q, floor_z_m=None)
        self.home_q = self.ik.rest_q.copy()
        self._home_pose = Pose.from_matrix(base @ self.ik.fk(self.home_q))
        if self._home_pose.pos_m[2] < self.min_height_m:
            raise ValueError(f"home_q puts the TCP below min_height_m: {self._home_pose.pos_m}")
        self._planner = MovePlanner(
            self.ik, base, motion_limits=self.motion_limits,
            max_angular_radps=self.max_angular_radps, min_height_m=self.min_height_m,
            dt_s=self.dt_s,
        )
        self._clearance = ArmClearance(model, data, ids, self._objects, self._planner)

        if start_at_home:
            data.qpos[ids.qadr] = self.home_q
            data.qvel[ids.dadr] = 0.0
            data.qpos[ids.finger_qadr] = panda.FINGER_MAX_M
            data.qvel[ids.finger_dadr] = 0.0
            mujoco.mj_forward(model, data)

        self.brake_record: BrakeRecord | None = None
        self._substeps = 0
        q = data.qpos[ids.qadr].copy()
        self._ref_q, self._ref_qd, self._ref_qdd = q, np.zeros(7), np.zeros(7)
        self._mode = "hold"  # hold | traj | velocity | brake
        self._traj: SampledTrajectory | None = None
        self._traj_k = 0
        self._traj_end_s = 0.0
        self._goal: Pose | None = None
        self._pending: tuple[str, Pose | None, float | None] | None = None
        self._lagging_since: float | None = None
        self._velocity = VelocityFollower(self.motion_limits, self.dt_s)
        self._brake = VelocityFollower(self.brake_limits, self.dt_s)
        self._twist_world = (np.zeros(3), np.zeros(3))
        self._grip_target_m = float(data.qpos[ids.finger_qadr[0]])
        self._grip_cmd_s = -math.inf
        self._fingers_still_since: float | None = 0.0
        self._write_ctrl()

    @property
    def last_plan(self) -> str | None:
        """What the last plan was: ``"line"``, ``"joint"`` or ``"hold"``, and why a fallback."""
        return self._planner.last_plan

    # --- state -------------------------------------------------------------------------------
    def ee_pose(self) -> Pose:
        rot = self.data.site_xmat[self._ids.site].reshape(3, 3)
        return Pose(tuple(self.data.site_xpos[self._ids.site]), matrix_to_quat(rot))

    def joint_positions(self) -> np.ndarray:
        return self.data.qpos[self._ids.qadr].copy()

    def joint_velocities(self) -> np.ndarray:
        return self.data.qvel[self._ids.dadr].copy()

    def reference_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The commanded joint position, velocity and acceleration (what the servos track)."""
        return self._ref_q.copy(), self._ref_qd.copy(), self._ref_qdd.copy()

    @property
    def home_pose(self) -> Pose:
        return self._home_pose

    # --- arm goals ---------------------------------------------------------------------------
    def move_to(self, pose: Pose, *, speed_mps: float | None = None) -> None:
        """Go to ``pose`` along a straight TCP line at ``speed_mps`` (capped at the maximum);
        an unreachable pose ends the goal FAILED at once. With ``symmetric_grasp`` and an
        empty hand, the pose turned half a turn about the approach axis (the same grasp for
        a parallel gripper) is used when it is closer to the arm's posture."""
        self._record("move_to", pose=pose_dict(pose), speed_mps=speed_mps)
        self._begin("move", pose, self._goal_speed(pose, speed_mps))

    def move_velocity(self, lin_mps: Sequence[float], ang_radps: Sequence[float]) -> None:
        """Move the TCP at a world-frame twist (capped at the speed limits) until the next
        command; it slows to a stop at the workspace boundary. Status stays RUNNING."""
        lin, ang = self._twist_command(lin_mps, ang_radps)
        self._failure, self._pending, self._goal = None, None, None
        self._twist_world = (lin, ang)
        if self._mode != "velocity":
            self._velocity.reset(self._ref_q, self._ref_qd, self._ref_qdd)
            self._mode = "velocity"
        self._velocity.set_target(self._velocity_target())
        self._status = GoalStatus.RUNNING

    def home(self) -> None:
        """Go to ``home_q`` by a joint-space move (TCP speed capped)."""
        self._record("home")
        self._begin("home", self._home_pose, self.max_speed_mps)

    def stop(self) -> None:
        """Brake now along a ruckig velocity trajectory to zero within ``brake_limits``;
        the goal is STOPPED at once, the arm keeps braking in :meth:`step`."""
        self._record("stop")
        self._pending, self._goal, self._failure = None, None, None
        if self._mode != "hold" or np.any(np.abs(self._ref_qd) > 1e-9):
            self._start_brake()
        self._status = GoalStatus.STOPPED

    # --- gripper -----------------------------------------------------------------------------
    def open_gripper(self) -> None:
        self._record("open_gripper")
        self._command_gripper(panda.FINGER_MAX_M)

    def close_gripper(self) -> None:
        """Drive the fingers to the bottom of the gripper's control range (closed); they stop
        on what is between them and squeeze it with the servo's force (force-limited)."""
        self._record("close_gripper")
        self._command_gripper(float(self.model.actuator_ctrlrange[self._ids.grip_act, 0]))

    def gripper_busy(self) -> bool:
        """True until the fingers have been still for ``gripper_settle_s`` after a command
        (stopped at the target or by an object)."""
        if self.t_s - self._grip_cmd_s < self.gripper_settle_s:
            return True
        still = self._fingers_still_since
        return still is None or self.t_s - still < self.gripper_settle_s

    @property
    def gripper_width_m(self) -> float:
        return float(np.sum(self.data.qpos[self._ids.finger_qadr]))

    def holding(self) -> str | None:
        """The object touching both fingers while they are more than 5 mm apart."""
        if self.gripper_width_m <= 0.005 or self.data.ncon == 0:
            return None
        contact = self.data.contact
        g1, g2 = np.asarray(contact.geom1), np.asarray(contact.geom2)
        touching: list[set[int]] = [set(), set()]
        for a, b in ((g1, g2), (g2, g1)):
            side = self._objects.geom_finger[a]
            obj = self._objects.geom_object[b]
            for s, o in zip(side[(side >= 0) & (obj >= 0)], obj[(side >= 0) & (obj >= 0)],
                            strict=True):
                touching[int(s)].add(int(o))
        both = sorted(touching[0] & touching[1])
        return self._objects.object_of_body[both[0]] if both else None

    def pose_clearance_m(
        self,
        pose: Pose,
        *,
        ignore: Sequence[str] = (),
        between_fingers: Sequence[str] = (),
        within_m: float = 0.02,
    ) -> float | None:
        """How far the whole arm would stay from the world at ``pose``: in the configuration
        the IK gives from the commanded one (as :meth:`move_to` would solve it, the gripper
        open), the deepest penetration (negative) or the smallest gap under ``within_m``
        between an arm geom and anything but the arm's base, the ``ignore``d bodies (object
        ids, bead ids), the fingers' own contacts with ``between_fingers`` (what they grasp
        or hold: the palm and the links must still keep off it) and the table top (which
        counts only once it is entered by 1 mm: the fingertips work a few millimetres above
        it); ``within_m`` when nothing is that close; ``None`` when the IK finds no
        solution, only one with a joint on its stop, or one with the arm folded over its
        base or stretched to its reach.

        Why: the primitives choose among grasps and places with it (a forearm sweeping a
        bottle's top, a wrist in a bowl), which a model of the hand alone cannot see.
        Nothing moves: it runs MuJoCo's collision detection on a scratch copy of the state,
        the arm's geom margins widened to ``within_m`` for that call only (~2 ms). The
        solution is remembered, so a move to the same goal finds it again
        (:meth:`~glance_say_bt.robot.move_planner.MovePlanner.solve`)."""
        if not isinstance(pose, Pose):
            raise TypeError(f"pose_clearance_m needs a Pose, got {type(pose).__name__}")
        within_m = positive("within_m", within_m)
        q0 = self._start_q()
        return self._clearance.clearance_m(
            pose, q0, with_twin=self._with_twin(), ignore=ignore,
            between_fingers=between_fingers, within_m=within_m,
        )

    # --- world -------------------------------------------------------------------------------
    def step(self, dt_s: float) -> None:
        """Advance the physics by ``dt_s`` in ``model.opt.timestep`` substeps, streaming the
        current plan to the servos; then call ``on_step``."""
        self._advance_clock(dt_s)
        target = round(self.t_s / self.dt_s)
        while self._substeps < target:
            self._substep()
        mujoco.mj_kinematics(self.model, self.data)  # poses of the state just integrated
        if self.on_step is not None:
            self.on_step()

    # --- internals: planning -------------------------------------------------------------------
    def _moving(self) -> bool:
        return bool(np.any(np.abs(self._ref_qd) > 1e-6))

    def _begin(self, kind: str, pose: Pose, speed: float) -> None:
        """Plan now from rest, or brake first and plan when stopped."""
        self._failure, self._goal = None, None
        reason = self._outside_workspace(pose)
        if reason is not None:
            self._fail(reason, brake=True)
            return
        self._status = GoalStatus.RUNNING
        if self._moving():
            self._pending = (kind, pose, speed)
            if self._mode != "brake":
                self._start_brake()
            return
        self._pending = None
        self._plan(kind, pose, speed)

    def _outside_workspace(self, pose: Pose) -> str | None:
        z = pose.pos_m[2]
        if z < self.min_height_m - 1e-9:
            return (
                f"target {fmt_m(pose.pos_m)} m is below the lowest allowed TCP height "
                f"{self.min_height_m:.3f} m (z = {z:.3f} m)"
            )
        return None

    def _fail(self, reason: str, *, brake: bool) -> None:
        self._status, self._failure = GoalStatus.FAILED, reason
        self._pending, self._goal = None, None
        if brake and self._moving():
            self._start_brake()

    def _start_q(self) -> np.ndarray:
        """Plan from the commanded posture, unless the arm is far from it (blocked)."""
        q = self.joint_positions()
        if float(np.max(np.abs(self._ref_q - q))) > 0.01:
            return q
        return self._ref_q.copy()

    def _with_twin(self) -> bool:
        """Whether a goal's half-turned twin may be taken: ``symmetric_grasp`` and an empty
        hand."""
        return self.symmetric_grasp and self.holding() is None

    def _plan(self, kind: str, pose: Pose, speed: float) -> None:
        """Solve and start a trajectory; never raises for an unreachable goal."""
        q0 = self._start_q()
        try:
            carrying = self.holding() is not None
            if kind == "home":
                traj = self._planner.joint_move(q0, self.home_q, speed, carrying=carrying)
                goal = self._home_pose
            else:
                traj, goal = self._planner.line_or_joint_move(
                    q0, pose, speed, with_twin=self._with_twin(), carrying=carrying
                )
        except (PathError, ValueError, RuntimeError) as exc:  # ruckig/IK: a goal, not a crash
            self._fail(str(exc), brake=False)
            return
        self._ref_q, self._ref_qd, self._ref_qdd = q0, np.zeros(7), np.zeros(7)
        self._traj, self._traj_k, self._goal = traj, 0, goal
        self._mode = "traj"
        self._lagging_since = None
        self._traj_end_s = self.t_s_substep + traj.duration_s
        self._status = GoalStatus.RUNNING

    def _start_brake(self) -> None:
        self._brake.reset(self._ref_q, self._ref_qd, self._ref_qdd)
        self._brake.set_target(np.zeros(7))
        self._mode = "brake"
        self._traj = None
        self.brake_record = BrakeRecord([], [], [], [])

    # --- internals: the 1 kHz loop -------------------------------------------------------------
    def _substep(self) -> None:
        self._advance_reference()
        self._write_ctrl()
        mujoco.mj_step(self.model, self.data)
        self._substeps += 1
        self._supervise()

    def _write_ctrl(self) -> None:
        ctrl = self._ref_q + self._ids.ff_s * self._ref_qd
        self.data.ctrl[self._ids.act] = np.clip(ctrl, self._ids.ctrl_lo, self._ids.ctrl_hi)
        self.data.ctrl[self._ids.grip_act] = self._grip_target_m

    def _advance_reference(self) -> None:
        mode = self._mode
        if mode == "traj":
            traj = self._traj
            assert traj is not None
            self._traj_k = min(self._traj_k + 1, traj.samples - 1)
            q, qd, qdd = traj.state(self._traj_k)
            self._ref_q, self._ref_qd, self._ref_qdd = q.copy(), qd.copy(), qdd.copy()
        elif mode == "velocity":
            if self._substeps % 5 == 0:
                self._velocity.set_target(self._velocity_target())
            self._velocity.step()
            v = self._velocity
            self._ref_q, self._ref_qd, self._ref_qdd = v.q.copy(), v.qd.copy(), v.qdd.copy()
        elif mode == "brake":
            done = self._brake.step()
            b = self._brake
            self._ref_q, self._ref_qd, self._ref_qdd = b.q.copy(), b.qd.copy(), b.qdd.copy()
            record = self.brake_record
            if record is not None:
                record.t_s.append(self.t_s_substep)
                record.qd_ref.append(self._ref_qd)
                record.qdd_ref.append(self._ref_qdd)
                record.qd_meas.append(self.data.qvel[self._ids.dadr].copy())
            if done:
                self._ref_qd, self._ref_qdd = np.zeros(7), np.zeros(7)
                self._mode = "hold"
                if record is not None:
                    record.stopped_at_s = self.t_s_substep
                if self._pending is not None:
                    kind, pose, speed = self._pending
                    self._pending = None
                    assert pose is not None and speed is not None
                    self._plan(kind, pose, speed)

    @property
    def t_s_substep(self) -> float:
        """Physics time of the substep being run, from this robot's start."""
        return self._substeps * self.dt_s

    def _velocity_target(self) -> np.ndarray:
        """Joint velocities for the commanded twist, its outward part removed near the
        workspace boundary (a first-order approach: the speed towards it falls with the
        distance left, 5 /s)."""
        lin_w, ang_w = self._twist_world
        lin_w = lin_w.copy()
        q = self._velocity.q
        tcp_T = self._world_T_base @ self.ik.fk(q)
        gain = 5.0
        gap = tcp_T[2, 3] - self.min_height_m
        lin_w[2] = max(lin_w[2], -gain * max(gap, 0.0))
        # the wrist point must stay inside the arm's reach from the shoulder
        R_bw = self._base_T_world[:3, :3]
        lin_b, ang_b = R_bw @ lin_w, R_bw @ ang_w
        tcp_b = self._base_T_world @ tcp_T
        wrist = self.ik.wrist_point(tcp_b)
        radial = wrist - self.ik.shoulder_m
        dist = float(np.linalg.norm(radial))
        if dist > 1e-9:
            u = radial / dist
            v_wrist = lin_b + np.cross(ang_b, wrist - tcp_b[:3, 3])
            allowed = gain * max(self.ik.reach_m - 0.02 - dist, 0.0)
            excess = float(v_wrist @ u) - allowed
            if excess > 0:
                lin_b = lin_b - excess * u
        return self.ik.joint_velocity(
            q, lin_b, ang_b,
            vel_limit_radps=self.motion_limits.vel_radps,
            acc_limit_radps2=self.motion_limits.acc_radps2,
        )

    def _supervise(self) -> None:
        """Gripper stillness, goal arrival and tracking failures, every 5 ms (a tenth of
        the shortest time they are judged over)."""
        if self._substeps % 5:
            return
        t = self.t_s_substep
        qvel = self.data.qvel
        f1, f2 = self._ids.finger_dadr
        if max(abs(qvel[f1]), abs(qvel[f2])) < 0.002:
            if self._fingers_still_since is None:
                self._fingers_still_since = t
        else:
            self._fingers_still_since = None
        if self._mode == "hold" and self._status is not GoalStatus.RUNNING:
            return
        lag = float(np.max(np.abs(self._ref_q - self.data.qpos[self._ids.qadr])))
        if lag > self.tracking_tol_rad and self._mode in ("traj", "velocity"):
            if self._lagging_since is None:
                self._lagging_since = t
            elif t - self._lagging_since > 0.1:
                self._blocked(lag)
                return
        else:
            self._lagging_since = None
        if self._mode == "traj" and self._status is GoalStatus.RUNNING:
            traj = self._traj
            assert traj is not None
            if self._traj_k >= traj.samples - 1:
                self._check_arrival(t)

    def _check_arrival(self, t: float) -> None:
        goal = self._goal
        assert goal is not None
        pos = self.data.site_xpos[self._ids.site]
        dist = float(np.linalg.norm(pos - np.asarray(goal.pos_m)))
        timed_out = t - self._traj_end_s >= self.settle_timeout_s
        if dist > self.pos_tol_m and not timed_out:
            return
        rot = self.data.site_xmat[self._ids.site].reshape(3, 3)
        angle = quat_angle_rad(matrix_to_quat(rot), goal.quat_xyzw)
        speed = float(np.max(np.abs(self.data.qvel[self._ids.dadr])))
        tol_m = self.settled_tol_m if timed_out else self.pos_tol_m
        if dist <= tol_m and angle <= self.angle_tol_rad and speed <= self.settle_speed_radps:
            self._status, self._goal = GoalStatus.SUCCEEDED, None
            self._mode = "hold"
            return
        if dist <= self.pos_tol_m and angle <= self.angle_tol_rad:
            return  # there, still settling
        if timed_out:
            self._mode = "hold"
            self._fail(
                f"the arm stopped {dist * 1e3:.0f} mm / {angle:.2f} rad from the goal "
                f"{fmt_m(goal.pos_m)} m (blocked by contact?)",
                brake=False,
            )

    def _blocked(self, lag: float) -> None:
        """The arm cannot follow its reference (a collision): stop pushing, hold where it is."""
        q = self.data.qpos[self._ids.qadr]
        joint = int(np.argmax(np.abs(self._ref_q - q))) + 1
        self._ref_q, self._ref_qd, self._ref_qdd = q.copy(), np.zeros(7), np.zeros(7)
        self._mode, self._traj, self._lagging_since = "hold", None, None
        self._fail(
            f"the arm could not follow its path: joint {joint} lagged {lag:.2f} rad behind "
            "(blocked by a collision?)",
            brake=False,
        )

    def _command_gripper(self, target_m: float) -> None:
        self._grip_target_m = float(target_m)
        self._grip_cmd_s = self.t_s
        self._fingers_still_since = None
        self.data.ctrl[self._ids.grip_act] = self._grip_target_m
