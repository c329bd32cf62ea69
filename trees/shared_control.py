"""Shared-control leaves of the root tree (the paper's continuous shared control).

* :class:`AssistBeforeCommand` runs beside :class:`~glance_say_bt.trees.dialogue.HearCommand`
  in shared-control mode ``continuous`` (see :func:`await_command`; in the other modes the
  command is heard alone): while no command has arrived, each tick it moves the arm toward
  the confidence-weighted virtual target of the current intents (``v_pre``), so the arm is
  already closer when the user speaks; the command heard ends it (it brakes). It never fails
  (bad data means "hold still"), and holds still while the hand holds something.
* :class:`CommitToTarget` runs after the command, in place of the offer's hover (modes
  ``discrete`` and ``continuous``): it moves with ``v_post`` toward the offered object's
  pre-grasp position and hands the last ``align_within_m`` (3 cm) and the orientation to a
  ``move_to`` of the pre-grasp pose. In our confirmation dialogue
  (:func:`~glance_say_bt.trees.dialogue.confirmation_subtree`) the protocol
  (:mod:`glance_say_bt.trees.confirm`) says when the question comes: ``paper`` runs it to
  the pre-grasp and asks there; ``while-moving`` runs it in parallel with the question,
  "Shall I …?" asked as the arm sets off, and the answer ends the offer wherever the arm is
  ("yes" hands it to the plan, "no" halts it and the next candidate is offered). A commit
  that fails, out of reach or stalled, fails the offer with its reason. The
  gaze-button ablation w/o speech (:mod:`glance_say_bt.trees.frontends.without_speech`)
  instead commits first and asks once the arm is at the pre-grasp.

Both brake (``robot.stop()``) when they end while they have the arm moving: ``stop`` is the
backend's brake within its own limits and ends the velocity mode, where a zero twist would
leave the arm in velocity mode for whoever comes next. The law and the safety filter are in
:mod:`glance_say_bt.control.shared`.
"""

from __future__ import annotations

import math

import py_trees
from py_trees.common import Access, Status

from glance_say_bt.control.shared import (
    ZERO,
    SharedControlConfig,
    SharedController,
    Vec3,
    commit_target,
    pregrasp_pose,
    virtual_target,
)
from glance_say_bt.primitives.context import PrimitiveContext
from glance_say_bt.primitives.scene_queries import carried
from glance_say_bt.robot.backend import GoalStatus
from glance_say_bt.spatial import Pose
from glance_say_bt.topology.scene_graph import SceneGraph, SceneObject
from glance_say_bt.trees import keys
from glance_say_bt.trees.sensing import read

_SAME_TWIST_MPS = 1e-6  # a twist this close to the last one sent is not sent again


def _fmt(pos_m: tuple[float, ...]) -> str:
    return "(" + ", ".join(f"{v:.2f}" for v in pos_m) + ")"


def _object(scene: SceneGraph, obj_id: object) -> SceneObject | None:
    """The movable object ``obj_id`` names, or ``None`` (unknown, a support, not an id)."""
    if not isinstance(obj_id, str):
        return None
    try:
        return scene.object(obj_id)
    except KeyError:
        return None


def _in_hand(ctx: PrimitiveContext) -> set[str]:
    """What moves with the gripper: the held object and what rests on or in it."""
    held = ctx.robot.holding()
    if held is None or not ctx.scene.has(held):
        return set()
    return carried(ctx.scene, held)


class _SharedControlLeaf(py_trees.behaviour.Behaviour):
    """Blackboard access, the controller, dt from the clock and de-duplicated twists."""

    def __init__(self, ctx: PrimitiveContext, config: SharedControlConfig | None, name: str):
        super().__init__(name)
        self.ctx = ctx
        self.config = config if config is not None else SharedControlConfig()
        self.controller = SharedController(self.config)
        self.bb = self.attach_blackboard_client(name)
        for key in (keys.CONFIDENCE, keys.INTENTS):
            self.bb.register_key(key, access=Access.READ)
        self._last_t_s: float | None = None
        self._sent: Vec3 | None = None  # the last twist sent since initialise()
        self.lin_mps: Vec3 = ZERO  # the twist commanded on the last tick
        self._pregrasps: dict[str, tuple[Pose, tuple[float, ...], Pose]] = {}

    def _start(self) -> None:
        self.controller.reset()
        self._last_t_s = None
        self._sent = None
        self.lin_mps = ZERO

    def _dt_s(self) -> float:
        now = self.ctx.clock.now_s()
        last, self._last_t_s = self._last_t_s, now
        if last is None or not now > last:
            return self.config.control_period_s
        return now - last

    def _send(self, lin_mps: Vec3) -> None:
        """Command ``lin_mps`` (``ω = 0``) unless it is what the arm already does."""
        self.lin_mps = lin_mps
        if self._sent is None and lin_mps == ZERO:
            return  # never moved: nothing to hold still
        if self._sent is not None and all(
            abs(a - b) < _SAME_TWIST_MPS for a, b in zip(lin_mps, self._sent, strict=True)
        ):
            return
        self.ctx.robot.move_velocity(lin_mps, ZERO)
        self._sent = lin_mps

    def _brake_if_moving(self) -> None:
        if self._sent is not None:
            self.ctx.robot.stop()
            self._sent = None
            self.controller.reset()
            self.lin_mps = ZERO

    def pregrasp(self, obj: SceneObject) -> Pose:
        """:func:`pregrasp_pose`; a default one (derived from the geometry, ~50 µs, more
        than the whole control law) is remembered while the object keeps pose and size."""
        if obj.pregrasp:
            return obj.pregrasp[0]
        hit = self._pregrasps.get(obj.id)
        if hit is not None and hit[0] == obj.pose and hit[1] == obj.size_m:
            return hit[2]
        pose = pregrasp_pose(obj)
        self._pregrasps[obj.id] = (obj.pose, obj.size_m, pose)
        return pose

    def intent_objects(self) -> dict[str, tuple[float, SceneObject]]:
        """The current intents (the estimator's, ``c >= c_min``) with their confidences and
        objects, limited to objects in the scene and not in the hand."""
        intents = read(self.bb, keys.INTENTS, None) or ()
        conf = read(self.bb, keys.CONFIDENCE, {}) or {}
        scene, in_hand = self.ctx.scene, _in_hand(self.ctx)
        out: dict[str, tuple[float, SceneObject]] = {}
        for obj_id in sorted(intents, key=str):  # a fixed order: reproducible float sums
            obj = _object(scene, obj_id)
            try:
                c = float(conf.get(obj_id, 0.0))
            except (TypeError, ValueError):
                c = math.nan  # kept, so the law names the object it cannot use
            if obj is not None and obj_id not in in_hand and not c <= 0.0:
                out[obj_id] = (c, obj)
        return out


class AssistBeforeCommand(_SharedControlLeaf):
    """Drifts the arm toward the virtual target of the current intents; always RUNNING.

    Holds still (zero twist) while there is no current intent, and while the hand holds
    something: the assistance is for reaching toward an object to grasp, and a carried
    object swinging toward a glance is a hazard the minimum TCP height does not cover.
    ``virtual_target_m`` is the last target (``None``: none), for displays and benchmarks.
    """

    def __init__(
        self,
        ctx: PrimitiveContext,
        config: SharedControlConfig | None = None,
        name: str = "AssistBeforeCommand",
    ):
        super().__init__(ctx, config, name)
        self.virtual_target_m: Vec3 | None = None

    def initialise(self) -> None:
        self._start()
        self.virtual_target_m = None
        self.feedback_message = "waiting for an intent"

    def update(self) -> Status:
        dt_s = self._dt_s()
        robot = self.ctx.robot
        held = robot.holding()
        found = {} if held is not None else self.intent_objects()
        try:
            intents = {k: c for k, (c, _) in found.items()}
            pregrasps = {k: self.pregrasp(obj).pos_m for k, (_, obj) in found.items()}
            ee_m = robot.ee_pose().pos_m
            lin = self.controller.pre_command(ee_m, intents, pregrasps, dt_s)
            self.virtual_target_m = virtual_target(intents, pregrasps)
        except (ValueError, KeyError) as exc:  # bad confidences or geometry: hold still
            self.controller.reset()
            lin, self.virtual_target_m = ZERO, None
            self.feedback_message = f"holding still: {exc}"
            self._send(lin)
            return Status.RUNNING
        self._send(lin)
        if held is not None:
            self.feedback_message = f"holding {held}: no drift before the command"
        elif self.virtual_target_m is None:
            self.feedback_message = "no intent: holding still"
        else:
            speed = math.sqrt(sum(v * v for v in lin))
            self.feedback_message = (
                f"drifting toward {_fmt(self.virtual_target_m)} "
                f"({', '.join(sorted(intents))}) at {speed:.3f} m/s"
            )
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        self._brake_if_moving()


class CommitToTarget(_SharedControlLeaf):
    """After the command: ``v_post`` toward the committed object's pre-grasp, then a
    ``move_to`` of the pre-grasp pose for the last ``align_within_m`` and the orientation.

    The object is the one on ``target_key`` (the offered candidate), else ``argmax c`` over
    the current intents. SUCCESS at the pre-grasp, or at once when the object is already in
    the hand; FAILURE (with the reason) when there is no object, it left the scene, its
    pre-grasp lies outside the workspace box, the arm stalls short of it for ``stall_s``, or
    the robot fails or stops the goal.
    """

    def __init__(
        self,
        ctx: PrimitiveContext,
        config: SharedControlConfig | None = None,
        target_key: str = keys.CANDIDATE,
        name: str = "CommitToTarget",
    ):
        super().__init__(ctx, config, name)
        self.target_key = target_key
        self.bb.register_key(target_key, access=Access.READ)
        self.target: str | None = None
        self.phase = "idle"
        self._best_m = math.inf
        self._best_t_s = 0.0

    def initialise(self) -> None:
        self._start()
        target = read(self.bb, self.target_key)
        if target is None:
            target = commit_target({k: c for k, (c, _) in self.intent_objects().items()})
        self.target = target
        self.phase = "approach"
        self._best_m = math.inf
        self._best_t_s = self.ctx.clock.now_s()
        self.feedback_message = f"committing to {self.target}"

    def _fail(self, reason: str) -> Status:
        self._brake_if_moving()
        self.feedback_message = reason
        return Status.FAILURE

    def update(self) -> Status:
        target, scene, robot = self.target, self.ctx.scene, self.ctx.robot
        if target is None:
            return self._fail("no object to commit to")
        obj = _object(scene, target)
        if obj is None:
            return self._fail(f"{target} is no longer in the scene")
        if target in _in_hand(self.ctx):
            self._brake_if_moving()
            self.feedback_message = f"already holding {target}"
            return Status.SUCCESS
        pre = self.pregrasp(obj)
        if self.phase == "align":
            return self._align_outcome(target)
        if not self.config.in_workspace(pre.pos_m):
            return self._fail(
                f"cannot reach {target}: its pre-grasp {_fmt(pre.pos_m)} m lies outside "
                "the shared-control workspace"
            )
        if self._sent is not None and robot.goal_status() in (
            GoalStatus.FAILED,
            GoalStatus.STOPPED,
            GoalStatus.IDLE,
        ):
            status = robot.goal_status()
            return self._fail(
                f"cannot reach {target}: {robot.failure_reason() or status.value}"
            )
        return self._approach(target, pre)

    def _approach(self, target: str, pre: Pose) -> Status:
        robot, cfg = self.ctx.robot, self.config
        ee_m = robot.ee_pose().pos_m
        dist_m = math.dist(ee_m, pre.pos_m)
        now = self.ctx.clock.now_s()
        dt_s = self._dt_s()
        if dist_m <= cfg.align_within_m:
            robot.move_to(pre, speed_mps=cfg.v_max_mps)
            self._sent = None  # the pose goal owns the arm now
            self.phase = "align"
            self.feedback_message = f"aligning with {target}'s pre-grasp"
            return Status.RUNNING
        if dist_m < self._best_m - cfg.stall_progress_m:
            self._best_m, self._best_t_s = dist_m, now
        elif now - self._best_t_s > cfg.stall_s:
            return self._fail(
                f"cannot reach {target}: the arm stopped {dist_m:.2f} m short of its "
                "pre-grasp (out of reach or at a workspace limit)"
            )
        self._send(self.controller.post_command(ee_m, pre.pos_m, dt_s))
        self.feedback_message = f"committing to {target}: {dist_m:.3f} m to go"
        return Status.RUNNING

    def _align_outcome(self, target: str) -> Status:
        robot = self.ctx.robot
        status = robot.goal_status()
        if status == GoalStatus.SUCCEEDED:
            self.feedback_message = f"at {target}'s pre-grasp"
            return Status.SUCCESS
        if status == GoalStatus.RUNNING:
            return Status.RUNNING
        return self._fail(
            f"cannot reach {target}'s pre-grasp: {robot.failure_reason() or status.value}"
        )

    def terminate(self, new_status: Status) -> None:
        if self.status == Status.RUNNING and new_status == Status.INVALID:
            if self.phase == "align":
                self.ctx.robot.stop()  # pre-empted while the pose goal runs
            self._brake_if_moving()
        self.phase = "idle"


def await_command(
    hear: py_trees.behaviour.Behaviour,
    ctx: PrimitiveContext,
    config: SharedControlConfig,
) -> py_trees.behaviour.Behaviour:
    """``hear`` alone, or in continuous mode ``hear`` in parallel with
    :class:`AssistBeforeCommand`: the arm drifts until ``hear`` succeeds, then brakes."""
    if config.mode != "continuous":
        return hear
    parallel = py_trees.composites.Parallel(
        "AwaitCommand",
        policy=py_trees.common.ParallelPolicy.SuccessOnSelected([hear], synchronise=False),
    )
    parallel.add_children([hear, AssistBeforeCommand(ctx, config)])
    return parallel
