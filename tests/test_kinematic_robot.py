"""The kinematic robot: bounded motion, workspace failures, grasp/carry/release/pour."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from glance_say_bt.robot.backend import GoalStatus, RobotBackend
from glance_say_bt.robot.kinematic import TCP_DOWN_QUAT_XYZW, KinematicRobot
from glance_say_bt.spatial import Pose
from glance_say_bt.testing import (
    MockScene,
    assert_hand_empty,
    assert_held,
    assert_in,
    assert_on,
)

DT_S = 0.05


def down(x: float, y: float, z: float) -> Pose:
    return Pose((x, y, z), TCP_DOWN_QUAT_XYZW)


def run_until_done(robot: KinematicRobot, max_steps: int = 400) -> int:
    for k in range(max_steps):
        robot.step(DT_S)
        if robot.goal_status() is not GoalStatus.RUNNING and not robot.gripper_busy():
            return k + 1
    raise AssertionError(f"robot still busy after {max_steps} steps: {robot.goal_status()}")


def grasp(robot: KinematicRobot, obj_id: str) -> None:
    """Open, go to the object's centre from above, close."""
    centre = robot.scene.object(obj_id).pose.pos_m
    robot.open_gripper()
    robot.move_to(down(centre[0], centre[1], centre[2] + 0.15))
    run_until_done(robot)
    robot.move_to(down(*centre))
    run_until_done(robot)
    robot.close_gripper()
    run_until_done(robot)


def test_is_a_robot_backend_and_idle_at_home():
    robot = KinematicRobot(MockScene.standard())
    assert isinstance(robot, RobotBackend)
    assert robot.goal_status() is GoalStatus.IDLE
    assert robot.ee_pose() == robot.home_pose
    assert robot.gripper_width_m == pytest.approx(0.08)
    assert robot.holding() is None
    assert robot.failure_reason() is None


def test_move_to_reaches_at_bounded_speed_and_succeeds():
    robot = KinematicRobot(MockScene.standard(), max_speed_mps=0.2)
    target = Pose.from_xyz_yaw(0.5, 0.2, 0.15, 0.3).compose(Pose((0, 0, 0), TCP_DOWN_QUAT_XYZW))
    robot.move_to(target)
    assert robot.goal_status() is GoalStatus.RUNNING
    start = robot.ee_pose()
    prev = start
    steps = 0
    while robot.goal_status() is GoalStatus.RUNNING:
        robot.step(DT_S)
        here = robot.ee_pose()
        assert here.distance_m(prev) <= 0.2 * DT_S + 1e-9
        assert here.angle_to_rad(prev) <= 1.5 * DT_S + 1e-9
        # straight line: the point stays on the start→target segment
        d = np.subtract(target.pos_m, start.pos_m)
        off = np.subtract(here.pos_m, start.pos_m)
        assert np.linalg.norm(np.cross(d, off)) / np.linalg.norm(d) < 1e-9
        prev = here
        steps += 1
        assert steps < 200
    assert robot.goal_status() is GoalStatus.SUCCEEDED
    assert robot.ee_pose().distance_m(target) <= 1e-3
    assert robot.ee_pose().angle_to_rad(target) <= 0.01
    assert steps == math.ceil(start.distance_m(target) / (0.2 * DT_S))
    assert robot.commands[0][1] == "move_to"


def test_rotation_limited_move_finishes_position_and_orientation_together():
    robot = KinematicRobot(MockScene.standard(), max_angular_radps=0.5)
    start = robot.ee_pose()
    target = start.translated((0.0, 0.01, 0.0)).compose(Pose.from_xyz_yaw(0, 0, 0, 1.0))
    robot.move_to(target)
    n = run_until_done(robot)
    assert n == math.ceil(1.0 / (0.5 * DT_S) - 1e-9)  # rotation dominates
    assert robot.goal_status() is GoalStatus.SUCCEEDED


def test_speed_override_is_capped_at_max():
    robot = KinematicRobot(MockScene.standard(), max_speed_mps=0.1)
    robot.move_to(robot.home_pose.translated((0.1, 0, 0)), speed_mps=5.0)
    robot.step(DT_S)
    assert robot.ee_pose().distance_m(robot.home_pose) == pytest.approx(0.1 * DT_S)


@pytest.mark.parametrize(
    ("target", "needle"),
    [
        (down(0.95, 0.10, 0.30), "target (0.95, 0.10, 0.30) m is 1.00 m from the base; the reach"),
        (down(0.5, 0.0, -0.05), "below the lowest allowed TCP height 0.010 m"),
    ],
)
def test_unreachable_fails_at_once_with_reason(target, needle):
    robot = KinematicRobot(MockScene.standard())
    robot.move_to(target)
    assert robot.goal_status() is GoalStatus.FAILED
    assert needle in robot.failure_reason()
    robot.step(DT_S)
    assert robot.ee_pose() == robot.home_pose  # no motion towards it


def test_reach_reason_matches_the_documented_wording():
    robot = KinematicRobot(MockScene.standard())
    robot.move_to(down(0.95, 0.10, 0.30))
    assert "the reach is 0.855 m" in robot.failure_reason()


def test_new_command_replaces_the_current_and_clears_the_failure():
    robot = KinematicRobot(MockScene.standard())
    robot.move_to(down(2.0, 0.0, 0.3))
    robot.move_to(down(0.4, 0.0, 0.3))
    assert robot.goal_status() is GoalStatus.RUNNING
    assert robot.failure_reason() is None
    robot.step(DT_S)
    robot.move_to(down(0.4, 0.2, 0.3))
    run_until_done(robot)
    assert robot.ee_pose().distance_m(down(0.4, 0.2, 0.3)) < 1e-6


def test_stop_mid_move_stops_and_nothing_moves_after():
    robot = KinematicRobot(MockScene.standard())
    robot.move_to(down(0.5, 0.2, 0.1))
    for _ in range(3):
        robot.step(DT_S)
    robot.stop()
    assert robot.goal_status() is GoalStatus.STOPPED
    frozen = robot.ee_pose()
    for _ in range(10):
        robot.step(DT_S)
    assert robot.ee_pose() == frozen
    assert robot.goal_status() is GoalStatus.STOPPED
    assert frozen != robot.home_pose


def test_velocity_mode_integrates_caps_and_stops_at_the_boundary():
    robot = KinematicRobot(MockScene.standard(), max_speed_mps=0.25)
    robot.move_velocity((0.1, 0.0, 0.0), (0.0, 0.0, 0.0))
    start = robot.ee_pose()
    for _ in range(10):
        robot.step(DT_S)
    assert robot.goal_status() is GoalStatus.RUNNING
    assert robot.ee_pose().pos_m[0] == pytest.approx(start.pos_m[0] + 0.05)
    # capped speed, then clamped at the floor
    robot.move_velocity((0.0, 0.0, -1.0), (0.0, 0.0, 0.5))
    robot.step(DT_S)
    assert robot.ee_pose().pos_m[2] == pytest.approx(start.pos_m[2] - 0.25 * DT_S)
    for _ in range(100):
        robot.step(DT_S)
    assert robot.ee_pose().pos_m[2] == pytest.approx(robot.min_height_m)
    assert robot.goal_status() is GoalStatus.RUNNING
    # and at the reach
    robot.move_velocity((0.25, 0.0, 0.0), (0.0, 0.0, 0.0))
    for _ in range(200):
        robot.step(DT_S)
    assert np.linalg.norm(robot.ee_pose().pos) == pytest.approx(0.855)
    robot.stop()
    assert robot.goal_status() is GoalStatus.STOPPED


def test_velocity_rotation_integrates_in_the_world_frame():
    robot = KinematicRobot(MockScene.standard())
    robot.move_velocity((0, 0, 0), (0.0, 0.0, 0.5))
    for _ in range(20):
        robot.step(DT_S)
    turned = robot.home_pose.rotation.inv() * robot.ee_pose().rotation
    assert turned.magnitude() == pytest.approx(0.5, abs=1e-9)


def test_bad_velocity_fails_fast():
    robot = KinematicRobot(MockScene.standard())
    with pytest.raises(ValueError, match="lin_mps"):
        robot.move_velocity((0.0, float("nan"), 0.0), (0, 0, 0))


def test_home_returns_to_home_pose():
    robot = KinematicRobot(MockScene.standard())
    robot.move_to(down(0.5, -0.2, 0.2))
    run_until_done(robot)
    robot.home()
    assert robot.goal_status() is GoalStatus.RUNNING
    run_until_done(robot)
    assert robot.goal_status() is GoalStatus.SUCCEEDED
    assert robot.ee_pose().distance_m(robot.home_pose) < 1e-9
    assert [c[1] for c in robot.commands] == ["move_to", "home"]


def test_joint_positions_are_a_deterministic_seven_vector():
    a, b = KinematicRobot(MockScene.standard()), KinematicRobot(MockScene.standard())
    assert a.joint_positions().shape == (7,)
    np.testing.assert_array_equal(a.joint_positions(), b.joint_positions())
    q0 = a.joint_positions()
    a.move_to(down(0.5, 0.2, 0.2))
    run_until_done(a)
    assert not np.allclose(a.joint_positions(), q0)


def test_gripper_moves_at_finger_speed_and_closes_on_nothing_to_zero():
    robot = KinematicRobot(MockScene.standard(), finger_speed_mps=0.1)
    robot.close_gripper()
    assert robot.gripper_busy()
    robot.step(DT_S)
    assert robot.gripper_width_m == pytest.approx(0.08 - 0.005)
    n = run_until_done(robot)
    assert robot.gripper_width_m == 0.0
    assert n == 15  # 0.075 m more at 5 mm per step
    assert robot.holding() is None
    robot.open_gripper()
    run_until_done(robot)
    assert robot.gripper_width_m == pytest.approx(0.08)


def test_grasp_attaches_when_aligned():
    scene = MockScene.standard()
    robot = KinematicRobot(scene)
    grasp(robot, "can")
    assert robot.holding() == "can"
    assert robot.gripper_width_m == pytest.approx(0.066)
    assert_held(scene, "can")


@pytest.mark.parametrize("offset", [(0.05, 0.0, 0.0), (0.0, 0.0, 0.10)])
def test_grasp_does_not_attach_when_misaligned(offset):
    scene = MockScene.standard()
    robot = KinematicRobot(scene)
    centre = scene.object("can").pose.pos_m
    robot.move_to(down(*np.add(centre, offset)))
    run_until_done(robot)
    robot.close_gripper()
    run_until_done(robot)
    assert robot.holding() is None
    assert robot.gripper_width_m == 0.0
    assert_hand_empty(scene)


def test_too_wide_or_ungraspable_objects_are_not_grasped():
    scene = MockScene.standard()
    robot = KinematicRobot(scene)
    grasp(robot, "bowl")  # 16 cm wide, not graspable
    assert robot.holding() is None


def test_carrying_moves_the_object_and_what_is_on_it():
    scene = MockScene.stack("cup", "box")
    robot = KinematicRobot(scene)
    grasp(robot, "cup")
    assert robot.holding() == "cup"
    cup0, box0 = scene.object("cup").pose, scene.object("box").pose
    tcp0 = robot.ee_pose()
    robot.move_to(tcp0.translated((0.0, 0.2, 0.1)))
    for _ in range(3):
        robot.step(DT_S)
        tcp_to_cup = robot.ee_pose().inverse().compose(scene.object("cup").pose)
        assert tcp_to_cup.distance_m(tcp0.inverse().compose(cup0)) < 1e-9
    run_until_done(robot)
    np.testing.assert_allclose(
        np.subtract(scene.object("cup").pose.pos_m, cup0.pos_m), (0, 0.2, 0.1), atol=1e-9
    )
    np.testing.assert_allclose(
        np.subtract(scene.object("box").pose.pos_m, box0.pos_m), (0, 0.2, 0.1), atol=1e-9
    )
    assert_on(scene, "box", "cup")


def test_release_over_the_table_lands_on_the_table():
    scene = MockScene.standard()
    robot = KinematicRobot(scene)
    grasp(robot, "can")
    robot.move_to(down(0.5, 0.0 - 0.12, 0.3))  # above free table
    run_until_done(robot)
    robot.open_gripper()
    assert robot.holding() is None
    assert_on(scene, "can", "table")
    can = scene.object("can")
    assert can.pose.pos_m[:2] == pytest.approx((0.5, -0.12))
    assert can.pose.pos_m[2] == pytest.approx(0.123 / 2)
    assert Rotation.from_quat(can.pose.quat_xyzw).apply([0, 0, 1]) == pytest.approx([0, 0, 1])
    assert_hand_empty(scene)
    run_until_done(robot)
    assert robot.gripper_width_m == pytest.approx(0.08)


def test_release_over_a_plate_lands_on_it_and_into_a_bowl_goes_in():
    scene = MockScene.standard()
    robot = KinematicRobot(scene)
    grasp(robot, "block")
    plate = scene.object("plate").pose.pos_m
    robot.move_to(down(plate[0], plate[1], 0.2))
    run_until_done(robot)
    robot.open_gripper()
    assert_on(scene, "block", "plate")
    assert scene.object("block").pose.pos_m[2] == pytest.approx(0.02 + 0.025)
    grasp(robot, "block")
    bowl = scene.object("bowl").pose.pos_m
    robot.move_to(down(bowl[0], bowl[1], 0.2))
    run_until_done(robot)
    robot.open_gripper()
    assert_in(scene, "block", "bowl")
    assert scene.object("block").pose.pos_m[2] == pytest.approx(0.025)  # on the bowl's bottom
    scene.check()


def test_release_onto_a_stack_lands_on_its_top():
    scene = MockScene.table(("can", "can", 0.45, 0.0), ("block", "block", 0.45, 0.2))
    robot = KinematicRobot(scene)
    grasp(robot, "block")
    robot.move_to(down(0.45, 0.01, 0.3))
    run_until_done(robot)
    robot.open_gripper()
    assert_on(scene, "block", "can")
    assert scene.object("block").pose.pos_m[2] == pytest.approx(0.123 + 0.025)


def tilt(robot: KinematicRobot, angle_rad: float) -> None:
    here = robot.ee_pose()
    turned = Rotation.from_euler("x", angle_rad) * here.rotation
    robot.move_to(Pose(here.pos_m, tuple(turned.as_quat())))
    run_until_done(robot)


def test_pour_moves_contents_into_the_container_below_once():
    scene = MockScene.cup_under_box()
    box = scene.object("box")
    scene.place("box", on="table", pose=box.pose.with_pos((0.45, -0.25, 0.03)))
    robot = KinematicRobot(scene)
    grasp(robot, "cup")
    bowl = scene.object("bowl").pose.pos_m
    robot.move_to(down(bowl[0], bowl[1], 0.25))
    run_until_done(robot)
    tilt(robot, 0.45 * math.pi)  # 81°: not yet past 90°
    assert sorted(scene.contents("cup")) == ["bead_1", "bead_2", "bead_3"]
    tilt(robot, 0.1 * math.pi)
    assert scene.contents("cup") == []
    for bead in ("bead_1", "bead_2", "bead_3"):
        assert_in(scene, bead, "bowl")
        assert scene.object(bead).pose.pos_m[2] == pytest.approx(0.0075)
    version = scene.version
    tilt(robot, 0.05)  # still tilted: no second pour
    assert scene.version > version  # the cup moved ...
    assert all(scene.relation_of(b) == ("in", "bowl") for b in ("bead_1", "bead_2", "bead_3"))
    scene.check()


def test_pour_over_the_table_spills_onto_it():
    scene = MockScene.cup_under_box()
    scene.place("box", on="table", pose=scene.object("box").pose.with_pos((0.45, -0.25, 0.03)))
    robot = KinematicRobot(scene)
    grasp(robot, "cup")
    robot.move_to(down(0.6, 0.3, 0.25))
    run_until_done(robot)
    tilt(robot, 0.8 * math.pi)
    for bead in ("bead_1", "bead_2", "bead_3"):
        assert_on(scene, bead, "table")


def test_commands_are_logged_with_time():
    robot = KinematicRobot(MockScene.standard())
    robot.step(0.5)
    robot.close_gripper()
    robot.step(0.25)
    robot.stop()
    assert [(t, name) for t, name, _ in robot.commands] == [(0.5, "close_gripper"), (0.75, "stop")]
    assert robot.t_s == pytest.approx(0.75)


def test_invalid_configuration_fails_fast():
    with pytest.raises(ValueError, match="max_speed_mps"):
        KinematicRobot(MockScene.standard(), max_speed_mps=0.0)
    with pytest.raises(ValueError, match="home_pose"):
        KinematicRobot(MockScene.standard(), home_pose=down(2.0, 0, 0.3))
    with pytest.raises(TypeError, match="Pose"):
        KinematicRobot(MockScene.standard()).move_to((0.4, 0.0, 0.3))


def test_releasing_a_carried_stack_keeps_the_stack():
    scene = MockScene.stack("cup", "box")
    robot = KinematicRobot(scene)
    grasp(robot, "cup")
    robot.move_to(down(0.5, 0.2, 0.1))
    run_until_done(robot)
    robot.open_gripper()
    assert_on(scene, "cup", "table")
    assert_on(scene, "box", "cup")
    assert scene.object("box").pose.pos_m == pytest.approx((0.5, 0.2, 0.095 + 0.03))
    scene.check()


def test_the_command_log_stays_level_and_keeps_the_newest() -> None:
    from glance_say_bt.robot.backend import COMMAND_LOG_MAX
    from glance_say_bt.testing import MockScene

    robot = KinematicRobot(MockScene.standard())
    for k in range(COMMAND_LOG_MAX + 50):
        robot.move_velocity((0.001 * (k % 3), 0.0, 0.0), (0.0, 0.0, 0.0))
        assert len(robot.commands) <= COMMAND_LOG_MAX
    assert len(robot.commands) == COMMAND_LOG_MAX
    assert robot.commands[-1][2]["lin_mps"][0] == 0.001 * ((COMMAND_LOG_MAX + 49) % 3)
