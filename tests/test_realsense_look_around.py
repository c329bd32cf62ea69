"""The robot-view perception on the RealSense (glance_say_bt.devices.look_around): the
dry-run Franka carries the camera through viewpoints, pyrealsense2's own software device
(through its syncer and ``rs.align``, as in test_realsense_camera) gives the frames a ray
caster makes of a known table — two boxes standing on it and a third on one of them — seen
from where the camera is; the clouds, boxes and on/in must come out as the table was set.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pyrealsense2", reason="pyrealsense2 is the [realsense] extra")
pytest.importorskip("franky", reason="franky-control is the [franka] extra")

from test_realsense_camera import SoftwarePipeline, camera, intrinsics

from glance_say_bt.devices.look_around import (
    CameraWorkspace,
    look_around,
    match_to_scene,
    perceived_scene,
)
from glance_say_bt.perception.explore import exploration_viewpoints
from glance_say_bt.sim.mock_scenes import TABLE_CENTRE_M, TABLE_ID, TABLE_SIZE_M
from glance_say_bt.spatial import Pose
from glance_say_bt.topology.scene_graph import SceneGraph, SceneObject, Support

#: the table as it really is: (id, centre x, y, bottom z, size x, y, z)
BOXES = (("tall", 0.44, 0.10, 0.0, 0.06, 0.06, 0.08),
         ("flat", 0.56, -0.10, 0.0, 0.07, 0.05, 0.05),
         ("cube", 0.44, 0.10, 0.08, 0.04, 0.04, 0.04))  # standing on "tall"


def ray_cast(pose: Pose, K: np.ndarray, width: int, height: int, boxes=BOXES
             ) -> tuple[np.ndarray, np.ndarray]:
    """Depth (m, along the optical axis; inf: nothing) of the table top (z = 0) and the
    axis-aligned ``boxes`` (default :data:`BOXES`) seen from ``pose``, and which box each
    pixel sees (index into ``boxes``; -1: the table or nothing), by slab ray–box
    intersection."""
    R, o = pose.as_matrix()[:3, :3], np.asarray(pose.pos_m)
    u, v = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    d_cam = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)],
                     axis=-1)
    d = d_cam @ R.T  # camera z = 1 along each ray: the ray parameter is the depth
    which = np.full((height, width), -1)
    with np.errstate(divide="ignore", invalid="ignore"):
        best = np.where(d[..., 2] < 0, -o[2] / d[..., 2], np.inf)
        for k, (_, x, y, z0, sx, sy, sz) in enumerate(boxes):
            lo = np.array([x - sx / 2, y - sy / 2, z0])
            hi = np.array([x + sx / 2, y + sy / 2, z0 + sz])
            t1, t2 = (lo - o) / d, (hi - o) / d
            near = np.nanmax(np.minimum(t1, t2), axis=-1)
            far = np.nanmin(np.maximum(t1, t2), axis=-1)
            hit = (near <= far) & (near > 0) & (near < best)
            best = np.where(hit, near, best)
            which = np.where(hit, k, which)
    return best, which


def render_depth_mm(cam, intr, boxes=BOXES) -> np.ndarray:
    K = np.array([[intr.fx, 0, intr.ppx], [0, intr.fy, intr.ppy], [0, 0, 1.0]])
    depth, _ = ray_cast(cam.world_T_camera(), K, intr.width, intr.height, boxes)
    return np.round(np.where(np.isfinite(depth), depth, 0.0) * 1000.0).astype(np.uint16)


def known_segmenter(frame):
    """A robot-side instance segmenter that is always right: which box each pixel sees,
    keyed by the box's id (the same in every view)."""
    from dataclasses import replace

    h, w = frame.depth_m.shape
    _, which = ray_cast(frame.world_T_camera, frame.K, w, h)
    return replace(frame, segmentation=which,
                   labels={k: (b[0], f"{b[0]} box") for k, b in enumerate(BOXES)})


def setup_rig():
    from glance_say_bt.devices.franky_robot import FrankyRobot

    robot = FrankyRobot(None, dry_run=True)
    intr = intrinsics(160, 120)
    intr.fx = intr.fy = 125.0
    holder: dict = {}
    pipe = SoftwarePipeline(intr, render=lambda: render_depth_mm(holder["cam"], intr))
    cam = holder["cam"] = camera(pipe)  # no pose: look_around mounts it on the hand
    return robot, cam, pipe


def hint_scene(offset_m: float = 0.02) -> SceneGraph:
    """What ``--scene`` says: the boxes' names and labels, their positions off by
    ``offset_m``, and one object that is not on the table."""
    g = SceneGraph()
    g.add_support(Support(TABLE_ID, "table", Pose(TABLE_CENTRE_M), TABLE_SIZE_M))
    for oid, x, y, z0, sx, sy, sz in BOXES:
        g.add_object(SceneObject(oid, f"{oid} box", Pose((x + offset_m, y, z0 + sz / 2)),
                                 (sx, sy, sz), attributes={"colour": "red"}))
    g.add_object(SceneObject("ghost", "ghost", Pose((0.30, 0.40, 0.03)), (0.05, 0.05, 0.06)))
    return g


def _look(segmenter=None) -> CameraWorkspace:
    robot, cam, _pipe = setup_rig()
    views = exploration_viewpoints((0.5, 0.0, 0.0), n=4, radius_m=0.22, height_m=0.45)
    ws = look_around(robot, cam, robot.step, viewpoints=views, rng=np.random.default_rng(0),
                     segmenter=segmenter)
    assert robot.ee_pose().distance_m(robot.home_pose) < 0.01  # home again after
    return ws


@pytest.fixture(scope="module")
def workspace() -> CameraWorkspace:
    return _look(known_segmenter)


@pytest.fixture(scope="module")
def depth_only() -> CameraWorkspace:
    return _look()


def test_without_a_segmenter_touching_boxes_are_one_cloud(depth_only) -> None:
    """Depth alone splits what stands apart: "flat" is found where it stands; "cube" on
    "tall" is one cloud 12 cm high (a documented limit, docs/hardware.md)."""
    clouds = sorted(depth_only.clouds.values(), key=lambda c: c.box_centre_m[1])
    assert len(clouds) == 2, [c.key for c in clouds]
    flat, stack = clouds
    assert flat.box_centre_m[:2] == pytest.approx((0.56, -0.10), abs=0.012)
    assert flat.box_centre_m[2] + flat.half_extents_m[2] == pytest.approx(0.05, abs=0.012)
    assert stack.box_centre_m[2] + stack.half_extents_m[2] == pytest.approx(0.12, abs=0.012)
    scene = perceived_scene(depth_only, hint_scene())
    assert scene.relation_of("flat") == ("on", TABLE_ID)


def test_the_camera_on_the_franka_finds_every_box_where_it_stands(workspace) -> None:
    assert len(workspace.explored.captured) >= 3, workspace.explored.skipped
    clouds = sorted(workspace.clouds.values(), key=lambda c: c.box_centre_m[2])
    assert len(clouds) == 3, [c.key for c in clouds]
    for cloud, (_, x, y, z0, _sx, _sy, sz) in zip(clouds, sorted(BOXES, key=lambda b: b[3] +
                                                                 b[6] / 2), strict=True):
        top = cloud.box_centre_m[2] + cloud.half_extents_m[2]
        assert cloud.box_centre_m[:2] == pytest.approx((x, y), abs=0.012), cloud.key
        assert top == pytest.approx(z0 + sz, abs=0.012), cloud.key


def test_the_perceived_scene_has_the_scene_names_and_on_relations_from_the_boxes(
        workspace) -> None:
    scene = perceived_scene(workspace, hint_scene())
    ids = sorted(o.id for o in scene.objects())
    assert ids == ["cube", "flat", "tall"]  # "ghost" was not seen: not in the scene
    assert scene.relation_of("tall") == ("on", TABLE_ID)
    assert scene.relation_of("flat") == ("on", TABLE_ID)
    assert scene.relation_of("cube") == ("on", "tall")
    cube = scene.object("cube")
    assert cube.label == "cube box" and cube.attributes["colour"] == "red"
    assert cube.attributes["source"] == "perception"
    assert cube.pose.pos_m[0] == pytest.approx(0.44, abs=0.012)  # the camera's, not the hint's


def test_clouds_too_far_from_any_scene_object_keep_their_own_names(workspace) -> None:
    scene = perceived_scene(workspace, hint_scene(offset_m=0.15))
    assert match_to_scene(list(workspace.clouds.values()), hint_scene(0.15)) == {}
    assert sorted(o.id for o in scene.objects()) == sorted(workspace.clouds)


def test_the_workspace_serves_the_alignment_leaf(workspace) -> None:
    from glance_say_bt.trees.perception import RobotViewSource, robot_views

    assert isinstance(workspace, RobotViewSource)
    views = robot_views(workspace)
    assert len(views) == len(workspace.explored.captured)
    view, points = views[0]
    assert view.rgb.shape == (120, 160, 3) and set(points) == set(workspace.clouds)


def test_a_camera_that_gives_no_frames_is_a_clear_error() -> None:
    robot, cam, pipe = setup_rig()
    pipe.render = None
    pipe.unplugged = True
    views = exploration_viewpoints((0.5, 0.0, 0.0), n=2, radius_m=0.2, height_m=0.45)
    with pytest.raises(ValueError, match=r"could not perceive.*no frame"):
        look_around(robot, cam, robot.step, viewpoints=views)


def test_a_fixed_camera_cannot_look_around() -> None:
    robot, cam, _pipe = setup_rig()
    cam.world_T_camera = Pose((0.5, 0.0, 0.5), (1.0, 0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="fixed pose"):
        look_around(robot, cam, robot.step)


def test_the_default_mount_is_the_twins_wrist_camera() -> None:
    """Until a hand-eye calibration is given, the RealSense is taken to sit where the
    twin's wrist camera does (its pose in the TCP frame, read from the MuJoCo model)."""
    mujoco = pytest.importorskip("mujoco")
    from glance_say_bt.devices.look_around import default_tcp_T_camera
    from glance_say_bt.sim.cameras import ROBOT_CAMERA, add_robot_camera
    from glance_say_bt.sim.twin import make_twin

    twin = make_twin("tabletop", spec_hooks=(add_robot_camera,), settle_s=0.0)
    m, d = twin.world.model, twin.world.data
    cid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, ROBOT_CAMERA)
    world_T_cam = np.eye(4)
    world_T_cam[:3, :3] = d.cam_xmat[cid].reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])
    world_T_cam[:3, 3] = d.cam_xpos[cid]
    tcp_T_cam = np.linalg.inv(twin.robot.ee_pose().as_matrix()) @ world_T_cam
    np.testing.assert_allclose(default_tcp_T_camera().as_matrix(), tcp_T_cam, atol=1e-6)
