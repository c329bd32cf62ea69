"""The world a live session plays in: the MuJoCo twin with the user's ego camera and a fixed
view of the arm, or the ideal kinematic arm; and the user's seat.

Why its own module: a live world differs from a scripted one in three ways — the head
does not sway (the mouse is the eye, the seat is fixed), the ego image is the size the page
shows (its pixels are the gaze pixels), and a person wants to see the arm from the side, so
the twin gets a third camera that changes nothing in the physics.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from glance_say_bt.camera import DEFAULT_HEAD_POS_M, DEFAULT_LOOK_AT_M, EgoCamera, look_at
from glance_say_bt.clock import FakeClock
from glance_say_bt.live.config import LiveConfig
from glance_say_bt.live.specs import build_robot, parse_robot
from glance_say_bt.primitives.context import PrimitiveContext
from glance_say_bt.sources import EgoObjectSource
from glance_say_bt.spatial import Pose
from glance_say_bt.topology.scene_graph import SceneGraph

SCENE_CAMERA = "live_scene"
#: where the scene camera stands and what it looks at: beside the table on the robot's
#: right, high enough to see the arm drift and the objects' tops
SCENE_CAMERA_POS_M: tuple[float, float, float] = (1.25, -1.20, 1.05)
SCENE_CAMERA_TARGET_M: tuple[float, float, float] = (0.35, 0.0, 0.28)
SCENE_CAMERA_FOVY_DEG = 50.0
#: no shadow map: in software GL it is half an ego frame's render time (21 ms without, 43 ms
#: with a 1024² map, measured here on 2 cores), and the live streams need the time
LIVE_SHADOW_PX = 0
SIM_SETTLE_S = 1.0  # the objects settle before the session's clock starts
KINEMATIC_SCENES = ("standard", "cup_under_box", "cup_in_bowl", "overlapping", "ten_objects")


class FixedHead:
    """The seated user's head, still: ``world_T_camera`` the same at every time."""

    def __init__(self, pose: Pose) -> None:
        self.pose = pose

    def pose_at(self, t_s: float) -> Pose:
        return self.pose


@dataclass
class LiveWorld:
    """What the session ticks against: the primitives' context (robot, scene graph, clock),
    the ego source, the ego camera (the page's image), the seat, and the twin (``None`` in
    the kinematic world)."""

    ctx: PrimitiveContext
    ego: EgoObjectSource
    camera: EgoCamera
    head: FixedHead
    twin: Any = None

    @property
    def clock(self) -> FakeClock:
        return self.ctx.clock  # type: ignore[return-value]

    def truth(self) -> SceneGraph:
        """The scene as the world holds it now (the physics' reading in the twin)."""
        if self.twin is not None:
            return self.twin.world.scene_graph(held=self.twin.robot.holding())
        return self.ctx.scene

    def close(self) -> None:
        ego_close = getattr(self.ego, "close", None)
        if callable(ego_close):
            ego_close()


def add_scene_camera(spec: Any, *, resolution_px: tuple[int, int] = (480, 360)) -> None:
    """Spec hook: a fixed camera :data:`SCENE_CAMERA` on a static, geometry-free body, so the
    physics is the same with it or without it."""
    pose = look_at(SCENE_CAMERA_POS_M, SCENE_CAMERA_TARGET_M)
    x, y, z, w = pose.quat_xyzw
    body = spec.worldbody.add_body(name=f"{SCENE_CAMERA}_mount", pos=list(pose.pos_m),
                                   quat=[w, x, y, z])
    # the body frame is the computer-vision camera frame; MuJoCo cameras look along -z
    # with +y up: half a turn about x
    body.add_camera(name=SCENE_CAMERA, pos=[0.0, 0.0, 0.0], quat=[0.0, 1.0, 0.0, 0.0],
                    fovy=SCENE_CAMERA_FOVY_DEG, resolution=[int(v) for v in resolution_px])
    glob = spec.visual.global_
    glob.offwidth = max(int(glob.offwidth), int(resolution_px[0]))
    glob.offheight = max(int(glob.offheight), int(resolution_px[1]))


def build_world(config: LiveConfig) -> LiveWorld:
    """The world of ``config``: the twin of its scene with the ego, wrist and scene cameras
    (``sim``), or the kinematic arm on a mock scene. Raises ``ValueError`` naming an unknown
    scene, with the choices."""
    camera = EgoCamera(*config.ego_size_px)
    head = FixedHead(look_at(DEFAULT_HEAD_POS_M, DEFAULT_LOOK_AT_M))
    if config.world == "kinematic":
        return _kinematic_world(config, camera, head)
    return _sim_world(config, camera, head)


def _kinematic_world(config: LiveConfig, camera: EgoCamera, head: FixedHead) -> LiveWorld:
    from glance_say_bt.perception.projection import EgoView
    from glance_say_bt.robot.kinematic import KinematicRobot
    from glance_say_bt.sim.mock_scenes import MockScene

    name = config.scene_name
    if name not in KINEMATIC_SCENES:
        raise ValueError(f"unknown kinematic scene {name!r}; choose from "
                         f"{', '.join(KINEMATIC_SCENES)}")
    scene = getattr(MockScene, name)()
    clock = FakeClock()
    robot_spec = parse_robot(config.robot)
    robot = KinematicRobot(scene) if robot_spec[0] == "world" else build_robot(robot_spec, scene)
    # a real arm's own, slower primitive speeds (devices.franky_robot.REAL_ARM_SETTINGS)
    ctx = PrimitiveContext(robot, scene, clock,
                           settings=dict(getattr(robot, "primitive_settings", {})))
    return LiveWorld(ctx, EgoView(camera, head.pose), camera, head)


def _sim_world(config: LiveConfig, camera: EgoCamera, head: FixedHead) -> LiveWorld:
    import functools

    from glance_say_bt.sim.cameras import add_ego_camera, add_robot_camera, fast_cpu_rendering
    from glance_say_bt.sim.ego_source import SimEgoView
    from glance_say_bt.sim.scene_file import SCENES_DIR
    from glance_say_bt.sim.twin import make_twin

    scene = config.scene_name
    if not Path(scene).suffix and not (SCENES_DIR / f"{scene}.yaml").is_file():
        known = sorted(p.stem for p in SCENES_DIR.glob("*.yaml"))
        raise ValueError(f"unknown scene {scene!r}; choose from {', '.join(known)}, or give "
                         "a scene file")
    hooks = (add_robot_camera, functools.partial(add_ego_camera, head_pose=head.pose),
             functools.partial(add_scene_camera, resolution_px=config.robot_size_px),
             functools.partial(fast_cpu_rendering, shadow_size_px=LIVE_SHADOW_PX))
    twin = make_twin(scene, seed=config.seed, spec_hooks=hooks, settle_s=SIM_SETTLE_S)
    if config.perception == "rendered":
        from glance_say_bt.harness.rendered_ego import RenderedEgoConfig, RenderedEgoView

        ego: EgoObjectSource = RenderedEgoView(
            twin.world, twin.clock, head, camera=camera,
            rng=np.random.default_rng([config.seed, 17]),
            config=RenderedEgoConfig(scene_ids=True))
    else:
        ego = SimEgoView(twin.clock, head, camera)
    return LiveWorld(twin.ctx, ego, camera, head, twin)
