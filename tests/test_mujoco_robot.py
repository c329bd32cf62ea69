"""MujocoRobot in a minimal physical world: the Panda at a table with a 5 cm block.

Judged by the physics state (MuJoCo's TCP site, the block's body), not by the robot's own
status alone. Timings are printed (``-s``), never asserted.
"""

import math
import time

import mujoco
import numpy as np
import py_trees
import pytest
from py_trees.common import Status

import glance_say_bt.primitives  # noqa: F401  (registers the built-ins)
from glance_say_bt.primitives import builtin_registry
from glance_say_bt.primitives.context import PrimitiveContext
from glance_say_bt.robot import panda
from glance_say_bt.robot.backend import GoalStatus, RobotBackend
from glance_say_bt.robot.kinematic import TCP_DOWN_QUAT_XYZW
from glance_say_bt.robot.mujoco_config import MujocoRobotConfig
from glance_say_bt.robot.mujoco_robot import MujocoRobot
from glance_say_bt.robot.trajectory import JointLimits
from glance_say_bt.sim.mock_scenes import make_object
from glance_say_bt.spatial import Pose
from glance_say_bt.testing import FakeClock, tick_until
from glance_say_bt.topology.scene_graph import SceneGraph, SceneObject, Support

DT_S = 0.05  # the tree's tick
BLOCK_XY_M = (0.5, 0.0)
BLOCK_HALF_M = 0.025
PLATE_XY_M = (0.42, 0.22)
PLATE_SIZE_M = (0.16, 0.16, 0.02)


def make_world(*, block: bool = True, plate: bool = False) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The Panda, a table (top at z = 0) and, optionally, a free 5 cm block (0.1 kg, friction
    1) and a free plate."""
    spec = panda.panda_mjspec()
    box = mujoco.mjtGeom.mjGEOM_BOX
    table = spec.worldbody.add_body(name="table", pos=[0.4, 0.0, -0.02])
    table.add_geom(name="table_top", type=box, size=[0.4, 0.6, 0.02], friction=[1.0, 0.005, 1e-4])
    if block:
        body = spec.worldbody.add_body(name="block", pos=[*BLOCK_XY_M, BLOCK_HALF_M])
        body.add_freejoint()
        body.add_geom(name="block_geom", type=box, size=[BLOCK_HALF_M] * 3, mass=0.1,
                      friction=[1.0, 0.005, 1e-4])
    if plate:
        half = [s / 2 for s in PLATE_SIZE_M]
        body = spec.worldbody.add_body(name="plate", pos=[*PLATE_XY_M, half[2]])
        body.add_freejoint()
        body.add_geom(name="plate_geom", type=box, size=half, mass=0.3,
                      friction=[1.0, 0.005, 1e-4])
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def make_robot(**kwargs) -> tuple[MujocoRobot, mujoco.MjModel, mujoco.MjData]:
    model, data = make_world(block=kwargs.pop("block", True), plate=kwargs.pop("plate", False))
    bodies = {name: name for name in ("block", "plate")
              if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) >= 0}
    return MujocoRobot(model, data, object_bodies=bodies, **kwargs), model, data


def body_pos(model: mujoco.MjModel, data: mujoco.MjData, name: str) -> np.ndarray:
    return data.xpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)].copy()


def run_goal(robot: MujocoRobot, max_s: float = 8.0) -> GoalStatus:
    t0 = robot.t_s
    while robot.goal_status() is GoalStatus.RUNNING and robot.t_s - t0 < max_s:
        robot.step(DT_S)
    return robot.goal_status()


def run_gripper(robot: MujocoRobot, max_s: float = 3.0) -> None:
    t0 = robot.t_s
    while robot.gripper_busy() and robot.t_s - t0 < max_s:
        robot.step(DT_S)
    assert not robot.gripper_busy(), "the gripper never settled"


def down(x: float, y: float, z: float) -> Pose:
    return Pose((x, y, z), TCP_DOWN_QUAT_XYZW)


# --- interface and set-up --------------------------------------------------------------------


def test_is_a_robot_backend_starting_at_home_with_the_gripper_open() -> None:
    robot, _, _ = make_robot(block=False)
    assert isinstance(robot, RobotBackend)
    assert robot.goal_status() is GoalStatus.IDLE
    assert robot.ee_pose().distance_m(robot.home_pose) < 1e-9
    np.testing.assert_allclose(robot.joint_positions(), panda.READY_Q, atol=1e-9)
    assert robot.gripper_width_m == pytest.approx(0.08)
    assert robot.holding() is None


def test_bad_arguments_raise_clear_errors() -> None:
    robot, model, data = make_robot(block=False)
    with pytest.raises(TypeError, match="Pose"):
        robot.move_to((0.4, 0.0, 0.2))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="speed_mps"):
        robot.move_to(down(0.4, 0.0, 0.2), speed_mps=-1.0)
    with pytest.raises(ValueError, match="lin_mps"):
        robot.move_velocity([0.0, 1.0], [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="dt_s"):
        robot.step(-0.1)
    with pytest.raises(ValueError, match="no body named 'mug'"):
        MujocoRobot(model, data, object_bodies={"mug": "mug"})


# --- arm goals ---------------------------------------------------------------------------------


def test_move_to_reaches_the_pose_and_a_vertical_descent_stays_straight() -> None:
    robot, _, _ = make_robot(block=False)
    above = down(0.5, 0.1, 0.25)
    robot.move_to(above)
    assert robot.goal_status() is GoalStatus.RUNNING
    t0 = time.perf_counter()
    assert run_goal(robot) is GoalStatus.SUCCEEDED
    wall = time.perf_counter() - t0
    here = robot.ee_pose()
    assert here.distance_m(above) < 2e-3 and here.angle_to_rad(above) < 0.02
    assert np.max(np.abs(robot.joint_velocities())) < 0.05
    print(f"\nmove_to: {robot.t_s:.2f} s simulated in {wall * 1e3:.0f} ms wall, "
          f"real-time factor {robot.t_s / wall:.0f}")

    path: list[tuple[float, ...]] = []
    robot.on_step = lambda: path.append(robot.ee_pose().pos_m)
    goal = down(0.5, 0.1, 0.05)
    robot.move_to(goal, speed_mps=0.1)
    assert robot.last_plan == "line"
    assert run_goal(robot) is GoalStatus.SUCCEEDED
    pts = np.array(path)
    off_line_m = np.linalg.norm(pts[:, :2] - np.array([0.5, 0.1]), axis=1)
    assert off_line_m.max() < 5e-3, f"the descent left the line by {off_line_m.max():.4f} m"
    # speed along the line stays at the requested 0.1 m/s (sampled per tick)
    speeds = np.linalg.norm(np.diff(pts, axis=0), axis=1) / DT_S
    assert speeds.max() < 0.1 * 1.1
    assert robot.ee_pose().distance_m(goal) < 2e-3


def test_move_to_an_unreachable_pose_fails_at_once_with_the_reason() -> None:
    robot, _, _ = make_robot(block=False)
    q0 = robot.joint_positions()
    robot.move_to(down(0.95, 0.10, 0.20))
    assert robot.goal_status() is GoalStatus.FAILED
    reason = robot.failure_reason()
    assert reason is not None and "(0.95, 0.10, 0.20)" in reason and "out of reach" in reason
    assert "0.81 m" in reason  # the arm's reach from the shoulder
    robot.move_to(down(0.5, 0.0, 0.0))
    assert robot.goal_status() is GoalStatus.FAILED
    assert "below the lowest allowed TCP height 0.010 m" in robot.failure_reason()
    for _ in range(4):
        robot.step(DT_S)
    np.testing.assert_allclose(robot.joint_positions(), q0, atol=1e-3)
    assert [c[1] for c in robot.commands] == ["move_to", "move_to"]


def test_stop_during_a_fast_move_brakes_to_zero_within_the_limits() -> None:
    fast = MujocoRobotConfig(max_speed_mps=2.0, motion_limits=JointLimits.panda())
    robot, _, _ = make_robot(block=False, config=fast)
    robot.move_to(down(0.45, -0.35, 0.15))
    for _ in range(8):
        robot.step(DT_S)
    assert robot.goal_status() is GoalStatus.RUNNING
    speed_before = np.max(np.abs(robot.joint_velocities()))
    assert speed_before > 0.5  # really fast
    robot.stop()
    assert robot.goal_status() is GoalStatus.STOPPED  # at once
    for _ in range(6):
        robot.step(DT_S)
    assert robot.goal_status() is GoalStatus.STOPPED
    assert np.max(np.abs(robot.joint_velocities())) < 0.01
    record = robot.brake_record
    assert record is not None and record.stopped_at_s is not None
    arrays = record.arrays()
    limit = panda.ACC_LIMIT_RADPS2
    assert np.all(np.max(np.abs(arrays["qdd_ref"]), axis=0) <= limit * (1 + 1e-6))
    # the physical arm follows the braking reference within a small margin of the limits
    assert np.all(np.max(np.abs(arrays["qdd_meas"][1:]), axis=0) <= limit * 1.10)
    jerk_ref = np.diff(arrays["qdd_ref"], axis=0) / robot.dt_s
    assert np.all(np.max(np.abs(jerk_ref), axis=0) <= panda.JERK_LIMIT_RADPS3 * (1 + 1e-6))
    brake_s = record.stopped_at_s - record.t_s[0]
    print(f"\nbrake from {speed_before:.2f} rad/s in {brake_s * 1e3:.0f} ms; peak measured "
          f"acc / limit {np.max(np.abs(arrays['qdd_meas'][1:]) / limit):.3f}")


def test_default_moves_are_quick_and_stay_within_the_datasheet() -> None:
    """Issue 22: half the datasheet and 0.25 m/s made tasks 1.5 times a real Panda's; the
    default moves are faster now, and still inside Franka's limits with the safety
    monitor's 10 % tolerance on measured joint speeds (and on the datasheet accelerations)."""
    from glance_say_bt.faults.safety_monitor import SafetyMonitorConfig

    robot, _, _ = make_robot(block=False)
    tol = SafetyMonitorConfig().speed_tol
    vel = robot.motion_limits.vel_radps
    assert np.all(vel * (1 + tol) < panda.VEL_LIMIT_RADPS)
    assert np.all(robot.motion_limits.acc_radps2 <= panda.ACC_LIMIT_RADPS2)
    assert np.all(robot.motion_limits.jerk_radps3 <= panda.JERK_LIMIT_RADPS3)
    qd_ticks = []
    t0 = robot.t_s
    robot.move_to(down(0.45, -0.30, 0.15))  # 0.43 m from home, down and across
    while robot.goal_status() is GoalStatus.RUNNING and robot.t_s - t0 < 8.0:
        robot.step(DT_S)
        qd_ticks.append(robot.joint_velocities())
    assert robot.goal_status() is GoalStatus.SUCCEEDED
    took_s = robot.t_s - t0
    assert took_s <= 1.7, took_s  # 1.6 s; at 0.25 m/s and half the datasheet 2.35 s
    qd = np.abs(np.array(qd_ticks))
    assert np.all(qd.max(axis=0) <= vel * (1 + tol))
    acc = np.abs(np.diff(np.array(qd_ticks), axis=0)) / DT_S
    assert np.all(acc.max(axis=0) <= panda.ACC_LIMIT_RADPS2 * 1.10)


def test_a_joint_space_move_with_an_object_in_hand_accelerates_gently() -> None:
    """A joint-space move bounds no TCP acceleration; at the faster default limits a bottle
    held by friction slid out on the way home (bench control, 2 of 60), so with something
    in the hand the joints accelerate at most CARRY_JOINT_ACC_SCALE of the datasheet."""
    from glance_say_bt.robot.move_planner import CARRY_JOINT_ACC_SCALE

    robot, _, _ = make_robot(block=False)
    q0 = np.array(robot.home_q)
    q1 = q0 + np.array([0.6, 0.3, -0.4, 0.3, 0.5, -0.3, 0.8])
    free = robot._planner.joint_move(q0, q1, robot.max_speed_mps)
    held = robot._planner.joint_move(q0, q1, robot.max_speed_mps, carrying=True)
    cap = panda.ACC_LIMIT_RADPS2 * CARRY_JOINT_ACC_SCALE
    assert np.all(np.abs(held.qdd).max(axis=0) <= cap * (1 + 1e-6))
    assert np.any(np.abs(free.qdd).max(axis=0) > cap * 1.2)  # the empty hand is quicker
    assert held.duration_s > free.duration_s
    np.testing.assert_allclose(held.q[-1], q1, atol=1e-9)


def test_a_new_goal_while_moving_brakes_then_plans_from_rest() -> None:
    robot, _, _ = make_robot(block=False)
    robot.move_to(down(0.5, 0.25, 0.3))
    for _ in range(10):
        robot.step(DT_S)
    goal = down(0.4, -0.1, 0.2)
    robot.move_to(goal)
    assert robot.goal_status() is GoalStatus.RUNNING
    assert robot.brake_record is not None  # braking first, the new plan comes at rest
    assert run_goal(robot) is GoalStatus.SUCCEEDED
    assert robot.ee_pose().distance_m(goal) < 2e-3


def test_home_returns_to_the_home_posture() -> None:
    robot, _, _ = make_robot(block=False)
    robot.move_to(down(0.55, -0.2, 0.1))
    assert run_goal(robot) is GoalStatus.SUCCEEDED
    robot.home()
    assert robot.last_plan == "joint"
    assert run_goal(robot) is GoalStatus.SUCCEEDED
    np.testing.assert_allclose(robot.joint_positions(), panda.READY_Q, atol=5e-3)
    assert robot.ee_pose().distance_m(robot.home_pose) < 2e-3


def test_a_blocked_motion_fails_with_a_reason_instead_of_pushing_forever() -> None:
    robot, model, data = make_robot(block=False)
    robot.move_to(down(0.5, 0.0, 0.15))
    assert run_goal(robot) is GoalStatus.SUCCEEDED
    # an obstacle the planner does not know about: joint 2 jammed within ±0.01 rad
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "panda_joint2")
    model.jnt_range[jid] = [data.qpos[1] - 0.01, data.qpos[1] + 0.01]
    model.jnt_limited[jid] = 1
    robot.move_to(down(0.5, 0.0, 0.3))
    assert run_goal(robot) is GoalStatus.FAILED
    assert "could not follow its path: joint 2 lagged" in robot.failure_reason()
    q = robot.joint_positions()
    for _ in range(4):  # it holds where it is instead of pushing on
        robot.step(DT_S)
    np.testing.assert_allclose(robot.joint_positions(), q, atol=2e-3)


@pytest.mark.parametrize("short_of_goal, arrives", [(0.05, True), (0.2, False)])
def test_a_goal_held_a_hair_off_counts_once_settled_and_farther_fails(
        short_of_goal: float, arrives: bool) -> None:
    """A hand touching what it reaches for stops a few mm short: that is arrival (within
    settled_tol_m, 5 mm); a centimetre short is a failure that says how far."""
    robot, model, data = make_robot(block=False)
    robot.move_to(down(0.5, 0.0, 0.20))
    assert run_goal(robot) is GoalStatus.SUCCEEDED
    q2_goal = float(data.qpos[1])
    robot.move_to(down(0.5, 0.0, 0.15))
    assert run_goal(robot) is GoalStatus.SUCCEEDED
    q2_start = float(data.qpos[1])
    # joint 2 stops short of its goal by a share of the way (~3 mm, ~10 mm at the TCP)
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "panda_joint2")
    stop_at = q2_goal - short_of_goal * (q2_goal - q2_start)
    model.jnt_range[jid] = sorted([stop_at, 2.0 * q2_start - q2_goal])
    model.jnt_limited[jid] = 1
    robot.move_to(down(0.5, 0.0, 0.20))
    off_m = None
    if arrives:
        assert run_goal(robot) is GoalStatus.SUCCEEDED
        off_m = robot.ee_pose().distance_m(down(0.5, 0.0, 0.20))
        assert robot.pos_tol_m < off_m <= robot.settled_tol_m
    else:
        assert run_goal(robot) is GoalStatus.FAILED
        assert "the arm stopped 10 mm" in robot.failure_reason()


def test_move_velocity_moves_in_the_commanded_direction_and_stops_at_min_height() -> None:
    robot, _, _ = make_robot(block=False)
    robot.move_to(down(0.45, 0.1, 0.12))
    assert run_goal(robot) is GoalStatus.SUCCEEDED
    p0 = robot.ee_pose().pos
    robot.move_velocity([0.05, 0.05, 0.0], [0.0, 0.0, 0.0])
    t0 = time.perf_counter()
    for _ in range(20):
        robot.step(DT_S)
        assert robot.goal_status() is GoalStatus.RUNNING
    wall = time.perf_counter() - t0
    moved = robot.ee_pose().pos - p0
    assert moved @ np.array([1.0, 1.0, 0.0]) / np.linalg.norm(moved) / math.sqrt(2) > 0.999
    assert 0.06 < np.linalg.norm(moved) < 0.0711  # 1 s at 0.0707 m/s, less the ramp
    assert robot.ee_pose().angle_to_rad(down(0, 0, 0)) < 0.01
    print(f"\nvelocity mode: real-time factor {1.0 / wall:.0f}")

    robot.move_velocity([0.0, 0.0, -0.1], [0.0, 0.0, 0.0])
    heights = []
    for _ in range(50):
        robot.step(DT_S)
        heights.append(robot.ee_pose().pos_m[2])
    assert robot.goal_status() is GoalStatus.RUNNING
    assert min(heights) >= robot.min_height_m - 1e-3
    assert heights[-1] == pytest.approx(robot.min_height_m, abs=2e-3)
    assert heights[-6] - heights[-1] < 5e-4  # come to rest there
    robot.stop()
    for _ in range(4):
        robot.step(DT_S)
    assert robot.goal_status() is GoalStatus.STOPPED
    assert np.max(np.abs(robot.joint_velocities())) < 0.05


# --- gripper and grasps ------------------------------------------------------------------------


def test_grasp_by_friction_lift_and_release() -> None:
    robot, model, data = make_robot()
    robot.open_gripper()
    assert robot.gripper_busy()
    run_gripper(robot)
    robot.move_to(down(*BLOCK_XY_M, 0.15))
    assert run_goal(robot) is GoalStatus.SUCCEEDED
    robot.move_to(down(*BLOCK_XY_M, BLOCK_HALF_M), speed_mps=0.1)
    assert run_goal(robot) is GoalStatus.SUCCEEDED
    assert robot.holding() is None  # open fingers around it do not hold it
    robot.close_gripper()
    run_gripper(robot)  # ends although the block stops the fingers
    assert robot.gripper_width_m == pytest.approx(2 * BLOCK_HALF_M, abs=2e-3)
    assert robot.holding() == "block"

    z0 = body_pos(model, data, "block")[2]
    robot.move_to(down(*BLOCK_XY_M, BLOCK_HALF_M + 0.10), speed_mps=0.1)
    assert run_goal(robot) is GoalStatus.SUCCEEDED
    assert body_pos(model, data, "block")[2] - z0 == pytest.approx(0.10, abs=3e-3)
    assert robot.holding() == "block"

    robot.open_gripper()
    run_gripper(robot)
    for _ in range(10):
        robot.step(DT_S)
    assert robot.holding() is None
    assert body_pos(model, data, "block")[2] == pytest.approx(z0, abs=2e-3)  # fell back
    names = [c[1] for c in robot.commands]
    assert names == ["open_gripper", "move_to", "move_to", "close_gripper", "move_to",
                     "open_gripper"]


def test_closing_on_nothing_holds_nothing() -> None:
    robot, _, _ = make_robot()
    robot.close_gripper()
    run_gripper(robot)
    assert robot.gripper_width_m < 0.005
    assert robot.holding() is None


# --- primitives run unchanged ------------------------------------------------------------------


class PhysicsSync:
    """A test-sized scene-graph sync: object poses from the bodies, ``held`` from
    ``holding()``, the released object placed on whatever is under it."""

    def __init__(self, robot: MujocoRobot, scene: SceneGraph, ids: tuple[str, ...]) -> None:
        self.robot, self.scene, self.ids = robot, scene, ids

    def pose(self, obj_id: str) -> Pose:
        m, d = self.robot.model, self.robot.data
        bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, obj_id)
        w, x, y, z = d.xquat[bid]
        return Pose(tuple(d.xpos[bid]), (x, y, z, w))

    def __call__(self) -> None:
        held = self.robot.holding()
        for obj_id in self.ids:
            pose = self.pose(obj_id)
            if held == obj_id and self.scene.held() != obj_id:
                self.scene.attach(obj_id)
            if held != obj_id and self.scene.held() == obj_id:
                self.scene.place(obj_id, on=self.under(obj_id, pose), pose=pose)
            else:
                self.scene.set_pose(obj_id, pose)

    def under(self, obj_id: str, pose: Pose) -> str:
        for other in self.ids:
            o = self.scene.object(other)
            if other != obj_id and all(
                abs(pose.pos_m[i] - o.pose.pos_m[i]) < o.size_m[i] / 2 for i in (0, 1)
            ):
                return other
        return "table"


def test_pick_then_put_primitives_run_unchanged_on_the_physical_robot() -> None:
    robot, model, data = make_robot(plate=True)
    scene = SceneGraph()
    scene.add_support(Support("table", "table", Pose((0.4, 0.0, 0.0)), (0.8, 1.2, 0.04)))
    scene.add_object(make_object("block", "block", *BLOCK_XY_M), on="table")
    plate = SceneObject("plate", "plate", Pose((*PLATE_XY_M, PLATE_SIZE_M[2] / 2)),
                        PLATE_SIZE_M, graspable=False)
    scene.add_object(plate, on="table")
    robot.on_step = PhysicsSync(robot, scene, ("block", "plate"))
    ctx = PrimitiveContext(robot=robot, scene=scene, clock=FakeClock())

    def run(tree: py_trees.behaviour.Behaviour) -> None:
        tree.setup_with_descendants()
        tick_until(tree, lambda: tree.status != Status.RUNNING, 800, clock=ctx.clock,
                   dt_s=DT_S, on_tick=lambda _: robot.step(DT_S))
        assert tree.status == Status.SUCCESS, tree.tip().feedback_message

    t0 = time.perf_counter()
    run(builtin_registry().get("pick").build(ctx, x="block"))
    assert robot.holding() == "block" and scene.held() == "block"
    assert body_pos(model, data, "block")[2] > BLOCK_HALF_M + 0.09  # lifted for real
    run(builtin_registry().get("put").build(ctx, x="block", y="plate"))
    wall = time.perf_counter() - t0
    assert robot.holding() is None
    block = body_pos(model, data, "block")
    assert np.all(np.abs(block[:2] - np.array(PLATE_XY_M)) < 0.03)
    assert block[2] == pytest.approx(PLATE_SIZE_M[2] + BLOCK_HALF_M, abs=3e-3)
    assert scene.relation_of("block") == ("on", "plate")
    print(f"\npick + put: {robot.t_s:.1f} s simulated in {wall:.2f} s wall "
          f"(real-time factor {robot.t_s / wall:.0f}, tree and sync included)")
