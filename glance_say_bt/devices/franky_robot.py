"""A real Franka Panda behind :class:`~glance_say_bt.robot.backend.RobotBackend`, through
franky (``pip install 'glance-say-bt[franka]'``: the ``franky-control`` package).

Why this shape: the tree must not be able to tell the twin from the arm. So the semantics
are :class:`~glance_say_bt.robot.mujoco_robot.MujocoRobot`'s, translated to franky's
asynchronous motions:

* every command only *sends* (``robot.move(motion, asynchronous=True)``) and returns; its
  progress is read in :meth:`FrankyRobot.step` (``poll_motion``, which also raises what
  went wrong in franky's control thread), so ``update()`` never blocks;
* ``move_to`` is a ``CartesianMotion`` to an ``Affine`` in the arm's base frame, its
  relative dynamics factor's velocity share the requested TCP speed over the Panda's
  Cartesian limit (1.7 m/s), acceleration and jerk ``dynamics_factor``; a pose below
  ``min_height_m`` or one the project's IK cannot solve fails at once, as in the twin;
* ``home`` is a ``JointMotion`` to ``home_q``; ``move_velocity`` a ``CartesianVelocityMotion``
  renewed on every step for ``velocity_hold_s`` only (a dead man's switch: if the tree stops
  ticking, the arm stops by itself), its outward part removed at the workspace boundary;
* ``stop`` sends the stop motion of the running control signal (``CartesianStopMotion``,
  ``JointStopMotion``, ``CartesianVelocityStopMotion``: franky brakes within the robot's
  limits); the goal is STOPPED at once. A command given while the arm moves brakes first and
  is sent once the arm is at rest (franky cannot change control signal type mid-motion);
* the gripper is ``franky.Gripper``'s ``move_async`` / ``grasp_async``; ``holding()`` is the
  object in ``scene`` between the fingers when a grasp closed on something (wider than 5 mm),
  carried with the TCP in the scene graph and set on what is under it when released.

Faults (each also in :meth:`device_status`, what
:class:`~glance_say_bt.devices.watch.DeviceWatch` reports): a reflex (franky's
``ControlException``: a collision, a limit) fails the running goal with its reason; the arm
is already braked by the robot. A lost connection (``NetworkException``) fails it too, and
every command fails at once until :meth:`step` has reconnected (tried every
``reconnect_interval_s``). Automatic error recovery (``recover_from_errors``) runs only for
the next motion command, only after a reflex, only with the arm at rest and at least
``recover_after_s`` after the error (the command is RUNNING meanwhile and sent after the
recovery), and at most ``max_auto_recoveries`` times; after that a person must look at the
arm and call :meth:`recover`. ``stop()`` never recovers: it only brakes.

``dry_run=True`` connects to nothing: the motions are built and logged, and an ideal arm
(:mod:`~glance_say_bt.devices.franky_dry`) carries them out, so a session runs on without
torque. Frames: the world is the project's (the arm's base at the origin unless
``world_T_base`` says otherwise); franky's end effector must be the Franka Hand's TCP
(0.1034 m past the flange, Desk's default), the twin's ``tcp`` site.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from glance_say_bt.devices.extras import require
from glance_say_bt.devices.franky_dry import (
    CARTESIAN_SPEED_LIMIT_MPS,
    SceneDryRunGripper,
    dry_run_connection,
)
from glance_say_bt.devices.status import DeviceStatus
from glance_say_bt.robot.backend import GoalStatus
from glance_say_bt.robot.checks import fmt_m, positive
from glance_say_bt.robot.goals import GoalBook, pose_dict
from glance_say_bt.robot.ik import PandaIK
from glance_say_bt.robot.mujoco_config import READY_Q
from glance_say_bt.spatial import Pose, footprint_contains

log = logging.getLogger(__name__)

HOLD_MIN_WIDTH_M = 0.005  # fingers closed further than this hold nothing (as in the twin)
#: a motion not yet running this soon after it was sent has not started yet, not ended
#: (franky's control thread takes over within a few control cycles)
MOTION_START_GRACE_S = 0.02


#: the primitives' speeds on a real arm (``PrimitiveContext.settings``): the twin's defaults
#: (0.8 m/s transit, 0.35 m/s approach, issue 22) are for the simulator's near-datasheet
#: limits; on hardware near people and objects the approaches, places and pushes stay at
#: 0.10 m/s and transit at the backend's 0.25 m/s cap, as before that speed-up
REAL_ARM_SETTINGS: dict[str, float] = {"speed_mps": 0.25, "fine_speed_mps": 0.10}


@dataclass(frozen=True)
class FrankyConfig:
    """How the Franka is driven, SI units; every number checked when made."""

    home_q: Sequence[float] = READY_Q
    max_speed_mps: float = 0.25
    max_angular_radps: float = 1.5
    min_height_m: float = 0.01
    #: the acceleration and jerk share of franky's relative dynamics factor (and the
    #: velocity share of joint moves); franky scales the robot's limits by it
    dynamics_factor: float = 0.2
    #: a move arrives when the TCP ends this close to the goal, else it fails
    pos_tol_m: float = 0.005
    angle_tol_rad: float = 0.03
    #: a velocity motion lasts this long unless renewed by the next step
    velocity_hold_s: float = 0.2
    gripper_speed_mps: float = 0.1
    grasp_force_n: float = 40.0
    #: the collision thresholds set at connection (franky's defaults: 20 N·m, 30 N)
    collision_torque_nm: float = 20.0
    collision_force_n: float = 30.0
    auto_recover: bool = True
    max_auto_recoveries: int = 3
    recover_after_s: float = 0.5
    still_radps: float = 0.05  # every joint slower than this: at rest
    #: a command waiting for the arm to rest before recovery fails after this long
    recover_wait_max_s: float = 5.0
    reconnect_interval_s: float = 2.0

    def __post_init__(self) -> None:
        for name in ("max_speed_mps", "max_angular_radps", "pos_tol_m", "angle_tol_rad",
                     "velocity_hold_s", "gripper_speed_mps", "grasp_force_n",
                     "collision_torque_nm", "collision_force_n", "recover_after_s",
                     "recover_wait_max_s",
                     "still_radps", "reconnect_interval_s"):
            object.__setattr__(self, name, positive(name, getattr(self, name)))
        if not 0.0 < float(self.dynamics_factor) <= 1.0:
            raise ValueError(f"dynamics_factor must be in (0, 1], got {self.dynamics_factor!r}")
        if not math.isfinite(float(self.min_height_m)):
            raise ValueError(f"min_height_m must be finite, got {self.min_height_m!r}")
        if int(self.max_auto_recoveries) < 0:
            raise ValueError(f"max_auto_recoveries must be >= 0, got {self.max_auto_recoveries!r}")
        q = np.asarray(self.home_q, dtype=float)
        if q.shape != (7,) or not np.all(np.isfinite(q)):
            raise ValueError(f"home_q must be 7 finite joint angles, got {self.home_q!r}")


def import_franky() -> Any:
    """The franky module, or :class:`~glance_say_bt.devices.extras.MissingExtraError`
    naming ``pip install 'glance-say-bt[franka]'``."""
    return require("franky", package="franky-control", extra="franka", adapter="FrankyRobot")


def connect_franky(fr: Any, host: str, config: FrankyConfig) -> tuple[Any, Any]:
    """franky's ``Robot`` and ``Gripper`` at ``host``, with the collision thresholds set."""
    robot = fr.Robot(host)
    robot.set_collision_behavior(config.collision_torque_nm, config.collision_force_n)
    return robot, fr.Gripper(host)


class FrankyRobot(GoalBook):
    """A :class:`RobotBackend` on a Franka Panda at ``host`` through franky (module doc).

    ``scene`` is the tree's scene graph (``holding()`` and the carried object's pose come
    from it; without one nothing is ever held). ``connect(fr, host, config)`` returns the
    robot and gripper (default :func:`connect_franky`; tests pass fakes of the two);
    ``franky`` the module (default: imported, with the extra's name when missing).
    Time is ``t_s``, advanced by :meth:`step`.
    """

    def __init__(
        self,
        host: str | None,
        *,
        config: FrankyConfig | None = None,
        scene: Any = None,
        world_T_base: Pose | None = None,
        dry_run: bool = False,
        connect: Callable[[Any, str, FrankyConfig], tuple[Any, Any]] | None = None,
        franky: Any = None,
    ) -> None:
        GoalBook.__init__(self)
        self.fr = franky if franky is not None else import_franky()
        self.config = c = config if config is not None else FrankyConfig()
        if not dry_run and not (isinstance(host, str) and host.strip()):
            raise ValueError(f"FrankyRobot: host must be the robot's IP or hostname, got "
                             f"{host!r} (or pass dry_run=True)")
        self.host, self.dry_run, self.scene = host, bool(dry_run), scene
        self.max_speed_mps, self.max_angular_radps = c.max_speed_mps, c.max_angular_radps
        #: what a session gives its primitives on this arm (:data:`REAL_ARM_SETTINGS`)
        self.primitive_settings = dict(REAL_ARM_SETTINGS)
        self.min_height_m = float(c.min_height_m)
        self.home_q = np.asarray(c.home_q, dtype=float)
        w = Pose((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)) if world_T_base is None else world_T_base
        self._world_T_base = w.as_matrix()
        self._base_T_world = np.linalg.inv(self._world_T_base)
        self.ik = PandaIK(rest_q=self.home_q, floor_z_m=None)
        self._home_pose = Pose.from_matrix(self._world_T_base @ self.ik.fk(self.home_q))
        self._connect = connect if connect is not None else connect_franky
        self.robot: Any = None
        self.gripper: Any = None
        self._mode = "hold"  # hold | traj | velocity | brake | recovering
        self._goal: Pose | None = None
        self._pending: tuple[str, Any] | None = None
        self._twist_world = (np.zeros(3), np.zeros(3))
        self._aborting = False  # robot.stop() was called: its ControlException is ours
        self._pose = self._home_pose
        self._q, self._dq = self.home_q.copy(), np.zeros(7)
        self._grip_future: Any = None
        self._grip_kind = ""
        self._motion_kind = ""  # "move" or "home": which stop motion brakes it
        self._width_m = 0.08
        self._held: str | None = None
        self._held_T: Pose | None = None
        self.fault: DeviceStatus | None = None  # the error or loss not yet cleared
        self.events: list[tuple[float, str, str]] = []  # (t_s, kind, detail), for the log
        self.recoveries = 0
        self._error_at_s = -math.inf
        self._wait_since_s = 0.0
        self._sent_s = -math.inf  # when the last motion was sent
        self._next_connect_s = 0.0
        self.connected = False
        self._open_connection(first=True)

    # --- connection ------------------------------------------------------------------------
    def _open_connection(self, *, first: bool = False) -> None:
        try:
            if self.dry_run:
                self.robot, self.gripper = dry_run_connection(self.fr, self.home_q)
                if self.scene is not None:  # grasps close on what the scene has there
                    self.gripper = SceneDryRunGripper(self.scene, self.ee_pose)
            else:
                self.robot, self.gripper = self._connect(self.fr, self.host, self.config)
            self._read_state()
            self._width_m = float(self.gripper.width)
        except Exception as exc:  # any failure to reach it: report, retry later
            if first and not isinstance(exc, self.fr.Exception):
                raise
            self._lost(exc, connecting=True)
            if first:
                raise ConnectionError(f"FrankyRobot: cannot reach the robot at {self.host}: "
                                      f"{type(exc).__name__}: {exc}") from exc
            return
        self.connected = True
        if not first:
            self._event("reconnected", f"connected to the robot at {self.host} again")
            self.fault = None if self.fault is None or self.fault.kind == "disconnected" \
                else self.fault
            if self._has_errors():
                self._error_at_s = self.t_s
                self.fault = DeviceStatus("robot", False, "reflex", "the robot reports an "
                                          "error after reconnecting", self.t_s)

    def _lost(self, exc: BaseException, *, connecting: bool = False) -> None:
        what = "cannot reach" if connecting else "lost the connection to"
        reason = f"{what} the robot at {self.host} ({type(exc).__name__}: {exc})"
        if self.connected or (connecting and self.fault is None):
            self._event("disconnected", reason)
        self.connected = False
        self.fault = DeviceStatus("robot", False, "disconnected", reason, self.t_s)
        self._next_connect_s = self.t_s + self.config.reconnect_interval_s
        self._pending, self._mode, self._grip_future = None, "hold", None
        self._dq = np.zeros(7)
        if self._status is GoalStatus.RUNNING:
            self._status, self._failure = GoalStatus.FAILED, reason

    def device_status(self) -> DeviceStatus:
        """Whether the arm can take commands now, and why not."""
        if self.fault is not None:
            return self.fault
        return DeviceStatus("robot", True, "ok", "dry run" if self.dry_run else
                            f"connected to {self.host}", self.t_s)

    def recover(self) -> bool:
        """Run franky's automatic error recovery now (a person has checked the arm); it
        also resets the count of automatic recoveries. True when the robot is clear."""
        if not self.connected:
            return False
        ok = self._call_recover()
        if ok:
            self.recoveries = 0
        return ok

    def _call_recover(self) -> bool:
        try:
            ok = bool(self.robot.recover_from_errors())
        except self.fr.NetworkException as exc:
            self._lost(exc)
            return False
        except self.fr.Exception as exc:
            self._event("recovery_failed", f"{type(exc).__name__}: {exc}")
            return False
        self._event("recovered" if ok else "recovery_failed",
                    "franky's automatic error recovery " + ("cleared the error" if ok else
                                                            "did not clear the error"))
        if ok:
            self.fault = None
        return ok

    def _has_errors(self) -> bool:
        return bool(getattr(self.robot, "has_errors", False))

    def _readiness(self) -> tuple[str, str | None]:
        """Whether a motion can be sent now: ``("ok", None)`` (after franky's error
        recovery, when a reflex left an error and recovering is safe now), ``("wait",
        why)`` (a reflex's error, to recover from once the arm has rested) or ``("fail",
        why)``."""
        if not self.connected:
            why = self.fault.reason if self.fault is not None else "not connected"
            return "fail", f"the robot is not connected ({why}); waiting for it to come back"
        fault = self.fault.kind if self.fault is not None else None
        if not self._has_errors() and fault not in ("reflex", "user_stop"):
            return "ok", None
        c = self.config
        why = self.fault.reason if self.fault is not None else "the robot reports an error"
        if fault == "user_stop":  # a person pressed it: never undone by the software
            return "fail", f"{why}; release it once the workspace is safe, then recover()"
        if not c.auto_recover:
            return "fail", f"{why}; automatic recovery is off: check the arm, then recover()"
        if self.recoveries >= c.max_auto_recoveries:
            return "fail", (f"{why}; recovered automatically {self.recoveries} times already: "
                            "check the arm and its workspace, then recover()")
        if float(np.max(np.abs(self._dq))) > c.still_radps or \
                self.t_s - self._error_at_s < c.recover_after_s:
            return "wait", f"{why}; recovering once the arm has rested {c.recover_after_s:g} s"
        self.recoveries += 1
        if not self._call_recover():
            return "fail", f"{why}; franky's automatic error recovery failed: check the arm"
        return "ok", None

    def _wait_to_recover(self, pending: tuple[str, Any]) -> None:
        """Keep a command until recovering is safe (:meth:`step` sends it then)."""
        self._pending, self._mode, self._status = pending, "recovering", GoalStatus.RUNNING
        self._wait_since_s = self.t_s

    def _recovering(self) -> None:
        state, why = self._readiness()
        if state == "wait" and self.t_s - self._wait_since_s <= self.config.recover_wait_max_s:
            return
        pending, self._pending, self._mode = self._pending, None, "hold"
        if state != "ok":
            self._status = GoalStatus.FAILED
            self._failure = why if state == "fail" else (
                f"{why}; the arm did not come to rest within "
                f"{self.config.recover_wait_max_s:g} s")
            return
        if pending is None:
            return
        kind, args = pending
        if kind == "velocity":
            self._send_twist()
        else:
            self._send(kind, *args)

    def _event(self, kind: str, detail: str) -> None:
        self.events.append((self.t_s, kind, detail))
        del self.events[:-256]
        log.warning("franky robot at %.2f s: %s: %s", self.t_s, kind, detail)

    # --- state -------------------------------------------------------------------------------
    def _read_state(self) -> None:
        affine = self.robot.current_pose.end_effector_pose
        self._pose = Pose.from_matrix(self._world_T_base @ np.asarray(affine.matrix))
        self._q = np.asarray(self.robot.current_joint_positions, dtype=float).copy()
        self._dq = np.asarray(self.robot.current_joint_velocities, dtype=float).copy()

    def ee_pose(self) -> Pose:
        """The TCP in the world, as last read (every step; the last known one while the
        connection is down)."""
        return self._pose

    def joint_positions(self) -> np.ndarray:
        return self._q.copy()

    def joint_velocities(self) -> np.ndarray:
        return self._dq.copy()

    @property
    def home_pose(self) -> Pose:
        return self._home_pose

    # --- arm goals -----------------------------------------------------------------------------
    def move_to(self, pose: Pose, *, speed_mps: float | None = None) -> None:
        """A straight TCP line to ``pose`` at ``speed_mps`` (capped); a pose below the
        floor, one the IK cannot solve, or a robot that cannot move now fails at once."""
        self._record("move_to", pose=pose_dict(pose), speed_mps=speed_mps)
        self._begin("move", pose, self._goal_speed(pose, speed_mps))

    def home(self) -> None:
        self._record("home")
        self._begin("home", self._home_pose, self.max_speed_mps)

    def move_velocity(self, lin_mps: Sequence[float], ang_radps: Sequence[float]) -> None:
        """A world-frame twist (capped) until the next command; status stays RUNNING."""
        lin, ang = self._twist_command(lin_mps, ang_radps)
        self._failure, self._goal = None, None
        state, reason = self._readiness()
        if state == "fail":
            self._fail(reason or "the robot cannot move now")
            return
        self._twist_world = (lin, ang)
        self._status = GoalStatus.RUNNING
        if state == "wait":
            self._wait_to_recover(("velocity", None))
            return
        if self._mode in ("traj", "brake"):
            self._pending = ("velocity", None)
            if self._mode != "brake":
                self._send_stop()
            return
        self._pending = None
        if self._mode != "velocity":  # a running twist takes the new one at the next step
            self._send_twist()

    def stop(self) -> None:
        """Brake now with franky's stop motion for the running control signal; the goal is
        STOPPED at once, the arm brakes on the robot's own clock."""
        self._record("stop")
        self._pending, self._goal, self._failure = None, None, None
        if self._mode == "recovering":
            self._mode = "hold"  # nothing was sent: the command kept for after recovery goes
        elif self.connected and self._mode != "hold":
            self._send_stop()
        self._status = GoalStatus.STOPPED

    # --- gripper -------------------------------------------------------------------------------
    def open_gripper(self) -> None:
        self._record("open_gripper")
        if self._held is not None:
            self._release()
        self._gripper_call("move", lambda g: g.move_async(float(g.max_width),
                                                          self.config.gripper_speed_mps))

    def close_gripper(self) -> None:
        """Grasp whatever is between the fingers with ``grasp_force_n`` (any width: the
        grasp succeeds on an object or on nothing; what is held is read from the width)."""
        self._record("close_gripper")
        c = self.config
        self._gripper_call("grasp", lambda g: g.grasp_async(
            0.0, c.gripper_speed_mps, c.grasp_force_n, 0.005, float(g.max_width)))

    def gripper_busy(self) -> bool:
        return self._grip_future is not None

    @property
    def gripper_width_m(self) -> float:
        return self._width_m

    def holding(self) -> str | None:
        return self._held

    # --- world -------------------------------------------------------------------------------
    def step(self, dt_s: float) -> None:
        """Read what the robot did since the last step: motion progress and errors, the
        state, the gripper; renew a velocity motion; reconnect when the link is down."""
        dt_s = self._advance_clock(dt_s)
        for part in (self.robot, self.gripper):
            advance = getattr(part, "advance_s", None)  # a dry run's ideal arm
            if callable(advance):
                advance(dt_s)
        if not self.connected:
            if self.t_s >= self._next_connect_s:
                self._open_connection()
            return
        try:
            running = bool(self.robot.poll_motion())
        except self.fr.NetworkException as exc:
            self._lost(exc)
            return
        except self.fr.Exception as exc:  # ControlException and kin: raised by the motion
            running = False
            self._motion_error(exc)
        try:
            self._read_state()
        except self.fr.NetworkException as exc:
            self._lost(exc)
            return
        if self.fault is None and self._has_errors():  # an error with no motion of ours
            self._error_at_s = self.t_s
            self.fault = DeviceStatus("robot", False, "reflex", "the robot reports an error "
                                      "(a reflex with no motion running: was it pushed?)",
                                      self.t_s)
            self._event("reflex", self.fault.reason)
        if self._mode == "recovering":
            self._recovering()
        elif not running and self.t_s - self._sent_s >= MOTION_START_GRACE_S:
            self._motion_ended()
        if self._mode == "velocity" and self._status is GoalStatus.RUNNING:
            self._send_twist()
        self._poll_gripper()
        self._carry()

    # --- internals: motions ----------------------------------------------------------------------
    def _rdf(self, speed_mps: float) -> Any:
        vel = min(1.0, max(1e-3, speed_mps / CARTESIAN_SPEED_LIMIT_MPS))
        d = self.config.dynamics_factor
        return self.fr.RelativeDynamicsFactor(vel, d, d)

    def _affine(self, pose: Pose) -> Any:
        return self.fr.Affine(self._base_T_world @ pose.as_matrix())

    def _fail(self, reason: str) -> None:
        self._status, self._failure = GoalStatus.FAILED, reason
        self._pending, self._goal = None, None
        if self._mode == "recovering":
            self._mode = "hold"
        elif self._mode != "hold" and self.connected:
            self._send_stop()

    def _outside_workspace(self, pose: Pose) -> str | None:
        z = pose.pos_m[2]
        if z < self.min_height_m - 1e-9:
            return (f"target {fmt_m(pose.pos_m)} m is below the lowest allowed TCP height "
                    f"{self.min_height_m:.3f} m (z = {z:.3f} m)")
        return None

    def _begin(self, kind: str, pose: Pose, speed: float) -> None:
        self._failure, self._goal = None, None
        state, reason = "ok", self._outside_workspace(pose)
        if reason is None:
            state, why = self._readiness()
            reason = why if state == "fail" else None
        if reason is None and kind == "move":
            solved = self.ik.solve(self._base_T_world @ pose.as_matrix(), self._q)
            if not solved.converged:
                reason = solved.reason or (f"no inverse-kinematics solution for "
                                           f"{fmt_m(pose.pos_m)} m")
        if reason is not None:
            self._fail(reason)
            return
        self._status = GoalStatus.RUNNING
        if state == "wait":
            self._wait_to_recover((kind, (pose, speed)))
            return
        if self._mode == "recovering":
            self._mode = "hold"  # the kept command had sent nothing: this one replaces it
        if self._mode != "hold":
            self._pending = (kind, (pose, speed))
            if self._mode != "brake":
                self._send_stop()
            return
        self._send(kind, pose, speed)

    def _send(self, kind: str, pose: Pose, speed: float) -> None:
        fr = self.fr
        if kind == "home":
            d = self.config.dynamics_factor
            motion = fr.JointMotion(self.home_q, fr.ReferenceType.Absolute,
                                    relative_dynamics_factor=fr.RelativeDynamicsFactor(d, d, d))
        else:
            motion = fr.CartesianMotion(fr.RobotPose(self._affine(pose)),
                                        fr.ReferenceType.Absolute,
                                        relative_dynamics_factor=self._rdf(speed))
        if self._move(motion):
            self._mode, self._goal, self._status = "traj", pose, GoalStatus.RUNNING
            self._motion_kind = kind

    def _send_twist(self) -> None:
        fr = self.fr
        lin, ang = self._clamped_twist()
        R = self._base_T_world[:3, :3]
        hold_ms = max(1, round(self.config.velocity_hold_s * 1000))
        motion = fr.CartesianVelocityMotion(
            fr.RobotVelocity(fr.Twist(R @ lin, R @ ang)), duration=fr.Duration(hold_ms),
            relative_dynamics_factor=self._rdf(self.max_speed_mps))
        if self._move(motion):
            self._mode = "velocity"

    def _clamped_twist(self) -> tuple[np.ndarray, np.ndarray]:
        """The commanded twist, its part towards the floor or out of reach slowed with the
        distance left (5 /s), as the twin does."""
        lin, ang = self._twist_world[0].copy(), self._twist_world[1].copy()
        gain = 5.0
        gap = self._pose.pos_m[2] - self.min_height_m
        lin[2] = max(lin[2], -gain * max(gap, 0.0))
        tcp_b = self._base_T_world @ self._pose.as_matrix()
        wrist = self.ik.wrist_point(tcp_b)
        radial = wrist - self.ik.shoulder_m
        dist = float(np.linalg.norm(radial))
        if dist > 1e-9:
            u = self._world_T_base[:3, :3] @ (radial / dist)
            excess = float(lin @ u) - gain * max(self.ik.reach_m - 0.02 - dist, 0.0)
            if excess > 0:
                lin = lin - excess * u
        return lin, ang

    def _send_stop(self) -> None:
        fr = self.fr
        stop_for = {"velocity": fr.CartesianVelocityStopMotion,
                    "traj": fr.JointStopMotion if self._motion_kind == "home"
                    else fr.CartesianStopMotion}
        make = stop_for.get(self._mode)
        if make is not None:
            try:
                self.robot.move(make(), asynchronous=True)
                self._mode = "brake"
                return
            except self.fr.NetworkException as exc:
                self._lost(exc)
                return
            except self.fr.Exception as exc:  # the stop motion was refused: libfranka's stop
                self._event("stop_motion_refused", f"{type(exc).__name__}: {exc}")
        if self._mode == "brake":
            return
        try:
            self._aborting = True
            self.robot.stop()
            self._mode = "brake"
        except self.fr.NetworkException as exc:
            self._lost(exc)

    def _move(self, motion: Any) -> bool:
        self._sent_s = self.t_s
        try:
            self.robot.move(motion, asynchronous=True)
        except self.fr.NetworkException as exc:
            self._lost(exc)
            return False
        except self.fr.Exception as exc:
            self._motion_error(exc)
            return False
        return True

    def _motion_error(self, exc: BaseException) -> None:
        """What franky raised for a motion: ours (after ``robot.stop()``), else a reflex or
        a refused motion; the goal fails with it and the arm is held."""
        if self._aborting:
            self._aborting = False
            return
        text = str(exc).strip() or type(exc).__name__
        low = text.lower()
        kind = ("user_stop" if "user stop" in low or "userstop" in low else
                "reflex" if "reflex" in low or self._has_errors() else "motion_refused")
        reason = {"user_stop": f"the robot's user stop was pressed ({text})",
                  "reflex": f"the robot's reflex stopped the arm ({text})"}.get(
            kind, f"the robot refused the motion ({type(exc).__name__}: {text})")
        self._event(kind, text)
        if kind != "motion_refused":
            self._error_at_s = self.t_s
            self.fault = DeviceStatus("robot", False, kind, reason, self.t_s)
        self._mode, self._pending = "hold", None
        if self._status is GoalStatus.RUNNING:
            self._status, self._failure, self._goal = GoalStatus.FAILED, reason, None

    def _motion_ended(self) -> None:
        mode = self._mode
        if mode == "hold":
            return
        if mode == "velocity" and self._status is GoalStatus.RUNNING:
            return  # a twist outlived its hold between two steps: step renews it
        self._mode = "hold"
        self._aborting = False
        if mode == "brake" and self._pending is not None:
            kind, args = self._pending
            self._pending = None
            if kind == "velocity":
                self._send_twist()
            else:
                self._send(kind, *args)
            return
        if mode == "traj" and self._status is GoalStatus.RUNNING and self._goal is not None:
            goal, here = self._goal, self._pose
            dist, angle = here.distance_m(goal), here.angle_to_rad(goal)
            self._goal = None
            if dist <= self.config.pos_tol_m and angle <= self.config.angle_tol_rad:
                self._status = GoalStatus.SUCCEEDED
            else:
                self._status = GoalStatus.FAILED
                self._failure = (f"the arm stopped {dist * 1e3:.0f} mm / {angle:.2f} rad from "
                                 f"the goal {fmt_m(goal.pos_m)} m (blocked by contact?)")

    # --- internals: gripper and the held object ---------------------------------------------------
    def _gripper_call(self, kind: str, call: Callable[[Any], Any]) -> None:
        if not self.connected:
            return  # the fingers stay as they are; the next motion command says why
        try:
            if self._grip_future is not None:  # a new command replaces the running one
                self._grip_future = None
                self.gripper.stop()
            self._grip_future, self._grip_kind = call(self.gripper), kind
        except Exception as exc:  # GripperException, a lost link: report, never crash
            self._grip_future = None
            self._event("gripper_error", f"{kind}: {type(exc).__name__}: {exc}")

    def _poll_gripper(self) -> None:
        future = self._grip_future
        if future is None or not future.wait(0.0):
            return
        self._grip_future = None
        try:
            future.get()
            self._width_m = float(self.gripper.width)
        except Exception as exc:
            self._event("gripper_error", f"{self._grip_kind}: {type(exc).__name__}: {exc}")
            return
        if self._grip_kind == "grasp" and self._width_m > HOLD_MIN_WIDTH_M:
            self._take_hold()

    def _take_hold(self) -> None:
        scene = self.scene
        if scene is None:
            return
        tcp = self._pose.pos
        best: tuple[float, str] | None = None
        for obj in scene.objects():
            centre = np.asarray(obj.pose.pos_m)
            if not getattr(obj, "graspable", True) or math.hypot(*(centre[:2] - tcp[:2])) > 0.03:
                continue
            if abs(tcp[2] - centre[2]) > obj.size_m[2] / 2.0 + 0.02:
                continue
            key = (float(np.linalg.norm(centre - tcp)), obj.id)
            best = key if best is None or key < best else best
        if best is None:
            self._event("grasp_unknown", f"the fingers closed on something at "
                        f"{fmt_m(tcp)} m that is not in the scene")
            return
        self._held = best[1]
        scene.attach(self._held)
        self._held_T = self._pose.inverse().compose(scene.object(self._held).pose)

    def _carry(self) -> None:
        if self._held is None or self.scene is None:
            return
        if not self.scene.has(self._held):
            self._held, self._held_T = None, None
            return
        assert self._held_T is not None
        self.scene.set_pose(self._held, self._pose.compose(self._held_T))

    def _release(self) -> None:
        """Set the held object on (or in) the highest thing under its centre."""
        scene, obj_id = self.scene, self._held
        self._held, self._held_T = None, None
        if scene is None or obj_id is None or not scene.has(obj_id):
            return
        obj = scene.object(obj_id)
        xy = np.asarray(obj.pose.pos_m[:2])
        best: tuple[float, str] | None = None
        for node in [*scene.objects(), *scene.supports()]:
            if node.id != obj_id and footprint_contains(node.pose, node.size_m, xy):
                key = (scene.top_z_m(node.id), node.id)
                best = key if best is None or key[0] > best[0] else best
        if best is None:
            supports = scene.supports()
            if not supports:
                return
            best = (scene.top_z_m(supports[0].id), supports[0].id)
        under = best[1]
        half = obj.size_m[2] / 2.0
        if scene.has(under) and under in {o.id for o in scene.objects()} \
                and scene.object(under).is_container:
            box = scene.object(under)
            bottom = box.pose.pos_m[2] - box.size_m[2] / 2.0
            scene.detach(obj_id, in_=under,
                         pose=Pose.from_xyz_yaw(xy[0], xy[1], bottom + half, obj.pose.yaw_rad))
        else:
            scene.detach(obj_id, on=under,
                         pose=Pose.from_xyz_yaw(xy[0], xy[1], best[0] + half, obj.pose.yaw_rad))
