"""The simulated world seen through perception, as on real hardware: the robot looks around
the workspace with its wrist camera, the user's glasses see the table, and the two views are
aligned — instead of the world handing the tree its objects.

Why here: the perception parts (:mod:`glance_say_bt.perception`) are arm- and
camera-agnostic; this module plugs the MuJoCo twin's cameras into them:

* :func:`look_around` — the wrist camera at a few viewpoints around the workspace
  (:mod:`glance_say_bt.perception.explore`), every frame segmented into object clouds
  (table plane, clustering, Isolation Forest) and the views merged by ICP. The robot-side
  labels come from the segmentation render, as a robot-side instance segmenter would give
  them. The frame that sees the most objects becomes the robot's view for alignment.
* :class:`AlignableEgoView` — the rendered ego pipeline (detector → ByteTrack → ellipses)
  that also hands the alignment leaf its RGB frame and current tracks.
* :func:`perception_hooks` — the spec hooks this needs: both cameras, CPU render settings
  and the textured table and walls that give features something to hold on to.
* :func:`compare_with_truth` — how far the perceived scene is from the physics (centroid
  and size errors, relations read from the perceived boxes), for reports.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from glance_say_bt.harness.rendered_ego import RenderedEgoView
from glance_say_bt.perception.alignment import RobotView
from glance_say_bt.perception.explore import PerceivedWorkspace
from glance_say_bt.trees.perception import EgoAlignmentFrame

if TYPE_CHECKING:
    from glance_say_bt.perception.cloud_types import RGBDFrame
    from glance_say_bt.perception.explore import Viewpoint
    from glance_say_bt.sim.world import SimWorld, SpecHook
    from glance_say_bt.topology.scene_graph import SceneGraph, SceneObject

ROBOT_VIEW_PX: tuple[int, int] = (640, 480)  # the D435's colour stream
CLOUD_VIEW_PX: tuple[int, int] = (320, 240)  # depth for the object clouds


def perception_hooks(texture_seed: int = 0) -> tuple[SpecHook, ...]:
    """Spec hooks for a perceived world: wrist and ego cameras, CPU render settings, and a
    textured table and walls (seeded)."""
    from glance_say_bt.sim.cameras import add_ego_camera, add_robot_camera, fast_cpu_rendering
    from glance_say_bt.sim.textures import add_table_texture, add_textured_walls

    def textures(spec: Any) -> None:
        add_table_texture(spec, seed=texture_seed)
        add_textured_walls(spec, seed=texture_seed)

    return (add_robot_camera, add_ego_camera, fast_cpu_rendering, textures)


def ego_aligner() -> Any:
    """The aligner for the glasses' wide ego camera (110° across 480 px).

    :class:`~glance_say_bt.perception.alignment.FeatureAligner`'s defaults are tuned on the
    ~90° glasses of ``bench align``, where the nine blocks fill the middle of the image;
    through 110° the objects are small and few, so the search around them (``roi_margin``)
    and the downscaled ego image leave too few features (measured on ``cup_under_box``: 8
    matches, no pose). The whole image at full scale gives 56 PnP inliers, at ~4× the time;
    alignment runs once per new object, not per frame."""
    from glance_say_bt.perception.alignment import FeatureAligner, FeatureAlignerConfig

    return FeatureAligner(FeatureAlignerConfig(roi_margin=None, ego_scale=1.0))


class AlignableEgoView(RenderedEgoView):
    """:class:`RenderedEgoView` that can also give :class:`~glance_say_bt.trees.perception.
    AlignViews` the frame to align: the RGB render at the last frame's time and head pose,
    the renderer's pinhole intrinsics, and each current track's detection keyed by the
    track's key (the key its ellipse is published under)."""

    def alignment_frame(self) -> EgoAlignmentFrame | None:
        frame = self.last_frame
        if frame is None or not math.isfinite(frame.t_s) or not frame.tracks:
            return None
        images, _pose = self.render_images(frame.t_s, rgb=True, segmentation=False)
        dets = [replace(t.detection, key=t.key) for t in frame.tracks
                if t.detection is not None and t.key is not None]
        if images.rgb is None or not dets:
            return None
        return EgoAlignmentFrame(images.rgb, self.renderer.K.copy(), dets)


@dataclass
class WorkspaceView(PerceivedWorkspace):
    """:class:`~glance_say_bt.perception.explore.PerceivedWorkspace` of the simulator's
    look-around; ``truth_check`` holds :func:`compare_with_truth` when whoever built it took
    one (at capture time)."""

    truth_check: dict[str, Any] | None = None


def look_around(
    world: SimWorld,
    *,
    robot: Any = None,
    wait: Callable[[float], None] | None = None,
    viewpoints: Sequence[Viewpoint] | None = None,
    size_px: tuple[int, int] = ROBOT_VIEW_PX,
    cloud_px: tuple[int, int] = CLOUD_VIEW_PX,
    rng: np.random.Generator | None = None,
) -> WorkspaceView:
    """Explore the workspace with the wrist camera and merge the views into object clouds;
    ``ValueError`` naming the reason when nothing could be captured or no object was found.

    With ``robot`` (the twin's :class:`~glance_say_bt.robot.mujoco_robot.MujocoRobot`) and
    ``wait`` (its ``step``) the arm drives to each viewpoint through the physics and goes
    home after (:class:`~glance_say_bt.perception.explore.RobotCapture`); without, the
    joints are placed kinematically and put back. Clouds come from ``cloud_px`` depth (a
    quarter of the pixels: ~2 mm per pixel at 0.5 m is plenty for boxes), the alignment's
    views from ``size_px`` frames of every viewpoint, the one that saw most objects first."""
    from glance_say_bt.harness.explore import SimWorldCapture
    from glance_say_bt.perception.explore import RobotCapture, exploration_viewpoints, explore

    if (robot is None) != (wait is None):
        raise ValueError("look_around: give robot and wait together (or neither)")
    frames: dict[str, RGBDFrame] = {}
    views: dict[str, RGBDFrame] = {}
    points = list(viewpoints or exploration_viewpoints())
    with SimWorldCapture(world, width=cloud_px[0], height=cloud_px[1]) as small, \
            SimWorldCapture(world, width=size_px[0], height=size_px[1],
                            segmentation=False) as big:
        mover = None if robot is None else RobotCapture(
            robot, small.frame_here, small.camera_T_tcp, wait)  # type: ignore[arg-type]

        def keep(vp: Viewpoint) -> RGBDFrame:
            if mover is None:
                frames[vp.name] = small(vp)
                views[vp.name] = big(vp)
            else:
                frames[vp.name] = mover(vp)
                views[vp.name] = big.frame_here()  # the arm is there now: both sizes
            return frames[vp.name]

        explored = explore(keep, points,
                           rng=rng if rng is not None else np.random.default_rng(0))
        if mover is not None:
            why = mover.home()
            if why is not None:
                raise ValueError(f"the robot could not go home after looking around: {why}")
        if not explored.ok or not frames:
            raise ValueError("the robot could not perceive the workspace: "
                             f"{explored.clouds.reason}")
    order = sorted(frames, key=lambda n: -_objects_in_view(frames[n]))  # stable: ties keep order
    robot_views = tuple(RobotView(views[n].rgb, views[n].depth_m, views[n].K,  # type: ignore[arg-type]
                                  views[n].world_T_camera, frame_id=n) for n in order)
    return WorkspaceView(robot_views[0], explored.clouds.by_key(), explored, robot_views,
                         travel_s=mover.travel_s if mover is not None else 0.0)


def perceived_scene_objects(workspace: WorkspaceView, scene: SceneGraph) -> list[SceneObject]:
    """Scene-graph entries from the robot's clouds: pose, box and pre-grasps perceived; what
    a label says about its class (a cup is a container) and the colour name — which the
    robot-side segmenter's label and the cloud's colour give on hardware — taken from
    ``scene``'s entry of the same id."""
    from glance_say_bt.perception.cloud_scene import scene_objects_from_clouds

    known = {o.id: o for o in scene.objects()}
    clouds = [c for c in workspace.clouds.values() if c.key in known]
    out = []
    for obj in scene_objects_from_clouds(
            clouds, is_container={c.key: known[c.key].is_container for c in clouds}):
        out.append(replace(obj, attributes={**known[obj.id].attributes, **obj.attributes}))
    return out


def _objects_in_view(frame: RGBDFrame) -> int:
    if frame.segmentation is None:
        return 0
    return int(np.unique(frame.segmentation[frame.segmentation >= 0]).size)


def compare_with_truth(workspace: WorkspaceView, world: SimWorld) -> dict[str, Any]:
    """Perceived vs true objects: centroid and size error per object the robot found,
    objects it missed, and the share of relations read from the perceived boxes
    (:func:`glance_say_bt.topology.geometry.relations_from_geometry`) that match the
    physics."""
    from glance_say_bt.perception.cloud_scene import scene_objects_from_clouds
    from glance_say_bt.topology.geometry import relations_from_geometry

    truth = world.scene_graph()
    true_objects = {o.id: o for o in truth.objects() if o.id in world.object_ids}
    errors: dict[str, dict[str, float]] = {}
    for key, cloud in workspace.clouds.items():
        obj = true_objects.get(key)
        if obj is None:
            continue
        errors[key] = {
            "centroid_m": float(np.linalg.norm(np.asarray(cloud.pose.pos_m)
                                               - np.asarray(obj.pose.pos_m))),
            "height_m": float(abs(cloud.size_m[2] - obj.size_m[2])),
        }
    perceived = [o for o in scene_objects_from_clouds(workspace.clouds.values())
                 if o.id in true_objects]
    got = relations_from_geometry(perceived, truth.supports())
    true_rel = {k: v for k, v in world.relations().items() if k in true_objects}
    right = sum(1 for k in got if got[k] == true_rel.get(k))
    return {
        "found": sorted(errors),
        "missed": sorted(set(true_objects) - set(workspace.clouds)),
        "extra": sorted(set(workspace.clouds) - set(true_objects)),
        "errors": errors,
        "relations_right": right,
        "relations_total": len(got),
        "relations": {k: list(v) if v else None for k, v in got.items()},
        "captured": list(workspace.explored.captured),
        "skipped": [list(s) for s in workspace.explored.skipped],
    }
