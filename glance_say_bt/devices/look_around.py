"""The robot looks around the workspace with a device camera (the RealSense on the hand):
the same robot-view perception the twin's wrist camera feeds — object clouds, boxes, and
``on``/``in`` read from the boxes — on real frames.

Why here, not in the harness: the twin's look-around
(:func:`glance_say_bt.harness.perceived.look_around`) renders its frames and takes labels
from the segmentation render; a real camera has neither, so this drives the arm with
:class:`~glance_say_bt.perception.explore.RobotCapture` (the arm really moves; the camera's
``capture`` waits for a frame there), runs the same :func:`~glance_say_bt.perception.explore.
explore` (segmentation, ICP merge), and names the unlabelled clouds after the objects the
``--scene`` says stand there (:func:`perceived_scene`: nearest box centre, one to one,
within ``match_m``), which is where a robot-side instance segmenter's labels would come in.
The pose, box, pre-grasps and relations are the camera's; the scene contributes only a
name, a label, the container flag and the colour word.

:class:`CameraWorkspace` serves :class:`~glance_say_bt.trees.perception.RobotViewSource`
(the alignment leaf's robot side) as the harness's ``WorkspaceView`` does.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from glance_say_bt.devices.realsense import CameraUnavailable, mounted_on
from glance_say_bt.perception.alignment import RobotView
from glance_say_bt.perception.cloud_types import CloudParams, ObjectCloud, RGBDFrame
from glance_say_bt.perception.explore import (
    PerceivedWorkspace,
    RobotCapture,
    Viewpoint,
    ViewpointUnreachable,
    exploration_viewpoints,
    explore,
)
from glance_say_bt.spatial import Pose
from glance_say_bt.topology.scene_graph import SceneGraph, SceneObject, Support

log = logging.getLogger(__name__)

TCP_FROM_HAND_M = 0.1034  # the Franka Hand's TCP past the flange (Desk's default)


def load_hand_eye(path: str | Path) -> Pose:
    """``tcp_T_camera`` from a hand-eye calibration file: JSON, either a 4×4 matrix (rows)
    or ``{"tcp_T_camera": <4×4>}`` (what ``cv2.calibrateHandEye``'s rotation and translation
    make, in metres, the TCP's frame to the camera's optical frame). ``ValueError`` naming the
    file and what is wrong: a calibration that is not a rigid transform would put every
    cloud somewhere else, so it is refused rather than used."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ValueError(f"--hand-eye {path}: cannot read it ({exc.strerror or exc})") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"--hand-eye {path}: not JSON (line {exc.lineno}: {exc.msg})") from None
    if isinstance(data, dict):
        if "tcp_T_camera" not in data:
            raise ValueError(f"--hand-eye {path}: no \"tcp_T_camera\" key (a 4x4 matrix)")
        data = data["tcp_T_camera"]
    try:
        m = np.asarray(data, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"--hand-eye {path}: tcp_T_camera must be a 4x4 matrix of numbers"
                         ) from None
    if m.shape != (4, 4) or not np.all(np.isfinite(m)):
        raise ValueError(f"--hand-eye {path}: tcp_T_camera must be a 4x4 matrix of finite "
                         f"numbers, got shape {m.shape}")
    r = m[:3, :3]
    if not np.allclose(m[3], [0.0, 0.0, 0.0, 1.0], atol=1e-6) \
            or not np.allclose(r @ r.T, np.eye(3), atol=1e-4) or np.linalg.det(r) < 0:
        raise ValueError(f"--hand-eye {path}: tcp_T_camera is not a rigid transform (its "
                         "rotation must be orthonormal, its last row 0 0 0 1)")
    if np.linalg.norm(m[:3, 3]) > 0.5:
        raise ValueError(f"--hand-eye {path}: the camera is {np.linalg.norm(m[:3, 3]):.2f} m "
                         "from the TCP; a hand-mounted camera is within 0.5 m (metres, "
                         "not millimetres?)")
    return Pose.from_matrix(m)


def default_tcp_T_camera() -> Pose:
    """The twin's D435 bracket (:data:`glance_say_bt.sim.cameras.WRIST_CAMERA_POS_M`, tilted
    :data:`~glance_say_bt.sim.cameras.WRIST_CAMERA_TILT_DEG`) as ``tcp_T_camera``. A
    placeholder: a real mount needs its hand-eye calibration (docs/hardware.md)."""
    from glance_say_bt.sim.cameras import WRIST_CAMERA_POS_M, wrist_camera_rotation

    m = np.eye(4)
    m[:3, :3] = wrist_camera_rotation()
    m[:3, 3] = np.asarray(WRIST_CAMERA_POS_M) - np.array([0.0, 0.0, TCP_FROM_HAND_M])
    return Pose.from_matrix(m)


class CameraWorkspace(PerceivedWorkspace):
    """:class:`~glance_say_bt.perception.explore.PerceivedWorkspace` of a device camera's
    look-around (every viewpoint's frame, the merged clouds, the explore's record)."""


def look_around(
    robot: Any,
    camera: Any,
    wait: Callable[[float], None],
    *,
    tcp_T_camera: Pose | None = None,
    viewpoints: Sequence[Viewpoint] | None = None,
    params: CloudParams | None = None,
    rng: np.random.Generator | None = None,
    frame_timeout_s: float = 2.0,
    dt_s: float = 0.05,
    move_timeout_s: float = 30.0,
    segmenter: Callable[[RGBDFrame], RGBDFrame] | None = None,
) -> CameraWorkspace:
    """Drive ``robot`` through ``viewpoints`` (default:
    :func:`~glance_say_bt.perception.explore.exploration_viewpoints`), take ``camera``'s frame
    at each (a :class:`~glance_say_bt.devices.realsense.RealSenseCamera`, or anything with
    ``capture(timeout_s)`` and a ``world_T_camera`` it fills the frame's pose from), merge
    the views into object clouds and send the arm home. ``wait(dt_s)`` lets time pass
    (the dry-run arm's ``step``; sleep and ``step`` on hardware).

    The camera rides on the hand: its pose is the TCP's composed with ``tcp_T_camera``
    (default :func:`default_tcp_T_camera`), set on the camera when it has none. A viewpoint
    the arm cannot reach, or where the camera gives no frame, is skipped with the reason;
    ``ValueError`` naming the reasons when nothing was seen or the arm cannot go home.

    Without a ``segmenter`` the clouds are the depth's clusters on the table: objects that
    touch (a box on a box, a cup in a bowl) are one cloud. ``segmenter(frame)`` returns
    the frame with an instance ``segmentation`` and ``labels`` (index → key, label; the
    key the same object has in every view): the robot-side instance segmenter a lab
    plugs in, which splits them as the twin's segmentation render does."""
    tcp_T_camera = tcp_T_camera if tcp_T_camera is not None else default_tcp_T_camera()
    if isinstance(getattr(camera, "world_T_camera", None), Pose):
        raise ValueError("look_around: the camera has a fixed pose; a look-around needs it "
                         "on the hand (world_T_camera=None or mounted_on(robot, ...))")
    if getattr(camera, "world_T_camera", None) is None:
        camera.world_T_camera = mounted_on(robot, tcp_T_camera)
    frames: dict[str, RGBDFrame] = {}

    def frame_here() -> RGBDFrame:
        try:
            frame = camera.capture(frame_timeout_s)
        except CameraUnavailable as exc:
            raise ViewpointUnreachable(f"no frame: {exc}") from exc
        return frame if segmenter is None else segmenter(frame)

    # at the default dynamics factor (0.2) a Franka takes several seconds between views
    mover = RobotCapture(robot, frame_here, np.linalg.inv(tcp_T_camera.as_matrix()), wait,
                         dt_s=dt_s, timeout_s=move_timeout_s)

    def keep(vp: Viewpoint) -> RGBDFrame:
        frames[vp.name] = mover(vp)
        return frames[vp.name]

    points = list(viewpoints) if viewpoints is not None else exploration_viewpoints()
    explored = explore(keep, points, params,
                       rng=rng if rng is not None else np.random.default_rng(0))
    why = mover.home()
    if why is not None:
        raise ValueError(f"the robot could not go home after looking around: {why}")
    if not explored.ok:
        raise ValueError(f"the robot could not perceive the workspace with the camera: "
                         f"{explored.clouds.reason}")
    views = tuple(RobotView(f.rgb, f.depth_m, f.K, f.world_T_camera, frame_id=name)
                  for name, f in frames.items() if f.rgb is not None)
    if not views:
        raise ValueError("the camera gave depth without colour: nothing to align against")
    return CameraWorkspace(views[0], explored.clouds.by_key(), explored, views,
                           travel_s=mover.travel_s)


def match_to_scene(clouds: Sequence[ObjectCloud], hint: SceneGraph, *,
                   match_m: float = 0.06) -> dict[str, str]:
    """Cloud key → the ``hint`` object whose box centre is nearest (one to one, the
    assignment of least total distance, within ``match_m``). In 3-D: a box on a box has
    the same x, y as the one below it."""
    known = hint.objects()
    if not clouds or not known:
        return {}
    a = np.array([c.pose.pos_m for c in clouds], dtype=float)
    b = np.array([o.pose.pos_m for o in known], dtype=float)
    cost = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=-1)
    rows, cols = linear_sum_assignment(cost)
    return {clouds[i].key: known[j].id for i, j in zip(rows, cols, strict=True)
            if cost[i, j] <= match_m}


def perceived_scene(workspace: CameraWorkspace, hint: SceneGraph | None = None, *,
                    match_m: float = 0.06, supports: Sequence[Support] = ()) -> SceneGraph:
    """A scene graph of what the camera saw: one object per cloud (box, pose, pre-grasps),
    named and labelled after the ``hint`` object it matches (:func:`match_to_scene`; an
    unmatched cloud keeps its ``object_N``), on the hint's supports (or ``supports``), with
    ``on``/``in`` read from the boxes (:func:`~glance_say_bt.topology.geometry.
    relations_from_geometry`). A relation that contradicts the others (a cycle) is left out,
    as the twin's geometric reading does."""
    from glance_say_bt.perception.cloud_scene import scene_objects_from_clouds
    from glance_say_bt.topology.geometry import relations_from_geometry
    from glance_say_bt.topology.scene_terms import TopologyError

    clouds = list(workspace.clouds.values())
    names = match_to_scene(clouds, hint, match_m=match_m) if hint is not None else {}
    known = {o.id: o for o in hint.objects()} if hint is not None else {}
    renamed = [replace(c, key=names[c.key], label=known[names[c.key]].label)
               if c.key in names else c for c in clouds]
    flags = {k: known[k].is_container for k in names.values()}
    graph = SceneGraph()
    for s in (hint.supports() if hint is not None else ()) or supports:
        graph.add_support(s)
    objects: list[SceneObject] = []
    for obj in scene_objects_from_clouds(renamed, is_container=flags):
        extra = dict(known[obj.id].attributes) if obj.id in known else {}
        objects.append(replace(obj, attributes={**extra, **obj.attributes}))
    for obj in objects:
        graph.add_object(obj)
    for oid, rel in relations_from_geometry(objects, graph.supports()).items():
        if rel is None:
            continue
        try:
            if rel[0] == "in":
                graph.place(oid, in_=rel[1], pose=graph.object(oid).pose)
            else:
                graph.place(oid, on=rel[1], pose=graph.object(oid).pose)
        except TopologyError as exc:
            log.warning("perceived scene: %s %s %s left out (%s)", oid, *rel, exc)
    unmatched = sorted(set(known) - set(names.values()))
    if unmatched:
        log.warning("perceived scene: the camera did not find %s", ", ".join(unmatched))
    return graph


__all__ = ["CameraWorkspace", "default_tcp_T_camera", "load_hand_eye", "look_around",
           "match_to_scene", "perceived_scene"]
