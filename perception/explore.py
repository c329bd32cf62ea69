"""Explore: move the wrist camera through a few viewpoints around the workspace and merge
what it saw into complete object clouds.

Why several viewpoints: one view of a table shows each object's near side and top; the
far side, what stands behind a taller object and the inside of a cup's far wall are
hidden. A handful of views on a circle around the workspace, all looking at its centre,
cover every side; :func:`glance_say_bt.perception.cloud_merge.merge_views` registers them by ICP.

The routine is arm-agnostic: :func:`explore` takes a ``capture(viewpoint)`` callable that
brings the camera to the viewpoint and returns an :class:`RGBDFrame` (or raises
:class:`ViewpointUnreachable` with the reason). :class:`RobotCapture` is that callable for
any :class:`~glance_say_bt.robot.backend.RobotBackend` with a wrist camera;
:class:`glance_say_bt.harness.explore.SimWorldCapture` is the MuJoCo twin's, which sets the
joints and renders instead of driving the arm.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from glance_say_bt.perception.alignment import RobotView
from glance_say_bt.perception.cloud_merge import merge_views
from glance_say_bt.perception.cloud_segmentation import segment_frame
from glance_say_bt.perception.cloud_types import (
    CloudParams,
    CloudResult,
    ObjectCloud,
    RGBDFrame,
)
from glance_say_bt.spatial import Pose

log = logging.getLogger(__name__)

__all__ = [
    "ExploreResult",
    "RobotCapture",
    "Viewpoint",
    "ViewpointUnreachable",
    "exploration_viewpoints",
    "explore",
]

#: the workspace centre the default viewpoints look at (the scenes' objects lie around it)
DEFAULT_CENTRE_M: tuple[float, float, float] = (0.48, 0.0, 0.0)


class ViewpointUnreachable(RuntimeError):
    """The camera cannot be brought to a viewpoint; the message says why."""


@dataclass(frozen=True)
class Viewpoint:
    """A named camera pose ``world_T_camera`` (x right, y down, z forward)."""

    name: str
    world_T_camera: Pose


@dataclass(frozen=True)
class ExploreResult:
    """The merged clouds, which viewpoints were captured, and which were skipped and why."""

    clouds: CloudResult
    captured: tuple[str, ...]
    skipped: tuple[tuple[str, str], ...]

    @property
    def ok(self) -> bool:
        return self.clouds.ok


@dataclass
class PerceivedWorkspace:
    """What the robot perceived of the workspace: the RGB-D frames the alignment matches the
    ego view against (``view`` the one that saw the most, ``views`` every viewpoint's), the
    merged object clouds by key, and the explore's record. Serves the alignment leaf's robot
    side (:class:`~glance_say_bt.trees.perception.RobotViewSource`) for the simulator's
    camera and a real one alike."""

    view: RobotView
    clouds: Mapping[str, ObjectCloud]
    explored: ExploreResult
    views: tuple[RobotView, ...] = ()
    travel_s: float = 0.0  # time the arm spent driving between viewpoints

    def robot_view(self) -> tuple[RobotView, Mapping[str, np.ndarray]] | None:
        if not self.clouds:
            return None
        return self.view, self._points()

    def robot_views(self) -> list[tuple[RobotView, Mapping[str, np.ndarray]]]:
        """Every viewpoint's frame to align against, best first: the user may sit where
        no single robot view resembles theirs."""
        if not self.clouds:
            return []
        points = self._points()
        return [(v, points) for v in (self.views or (self.view,))]

    def _points(self) -> dict[str, np.ndarray]:
        return {k: c.points_world_m for k, c in self.clouds.items()}


def _look_at(eye: np.ndarray, target: np.ndarray, roll_rad: float = 0.0) -> Pose:
    z = target - eye
    z = z / np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    if float(np.linalg.norm(x)) < 1e-9:  # straight down: image right along world −y
        x = np.array([0.0, -1.0, 0.0])
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    c, s = math.cos(roll_rad), math.sin(roll_rad)
    x, y = c * x + s * y, -s * x + c * y
    m = np.eye(4)
    m[:3, :3] = np.column_stack([x, y, z])
    m[:3, 3] = eye
    return Pose.from_matrix(m)


def exploration_viewpoints(
    centre_world_m: Sequence[float] = DEFAULT_CENTRE_M,
    n: int = 8,
    radius_m: float = 0.30,
    height_m: float = 0.50,
    *,
    first_azimuth_rad: float = math.pi,
    arc_rad: float = 2.0 * math.pi,
) -> list[Viewpoint]:
    """``n`` camera poses on a horizontal circle of ``radius_m`` around ``centre_world_m``,
    ``height_m`` above it, each looking at the centre, level (no roll).

    Azimuths start at ``first_azimuth_rad`` (π: on the robot's side of the centre, the
    easiest view to reach) and spread over ``arc_rad`` (a full circle by default: the
    last view is not the first again). ``radius_m = 0`` gives one view straight down.

    Why these defaults: the D435's 42° × 55° field from half a metre covers about
    0.4 × 0.5 m, less than the scenes' region (x 0.30–0.65, y ±0.30) with tall objects
    at its edges; on seeded tabletop / stacked / nested layouts, eight views on a 0.30 m
    circle 0.50 m up (the far one is out of reach: seven are taken) cut the worst box
    centre error from 24–53 mm (four views, 0.26 m, 0.48 m: a bottle's neck or a box on
    a cup seen by one view only) to 2–10 mm."""
    c = np.asarray(centre_world_m, dtype=float)
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise ValueError(f"centre_world_m must be 3 finite numbers, got {centre_world_m!r}")
    if int(n) < 1:
        raise ValueError(f"n must be >= 1, got {n!r}")
    if not (math.isfinite(radius_m) and radius_m >= 0 and math.isfinite(height_m)
            and height_m > 0):
        raise ValueError(f"radius_m must be >= 0 and height_m > 0, got {radius_m!r}, "
                         f"{height_m!r}")
    n = int(n)
    full = abs(abs(arc_rad) - 2.0 * math.pi) < 1e-9
    step = arc_rad / (n if full else max(n - 1, 1))
    out = []
    for k in range(n):
        a = first_azimuth_rad + k * step
        eye = c + np.array([radius_m * math.cos(a), radius_m * math.sin(a), height_m])
        out.append(Viewpoint(f"view_{k + 1}_az{math.degrees(a) % 360:.0f}", _look_at(eye, c)))
        if radius_m == 0:
            break
    return out


def explore(
    capture: Callable[[Viewpoint], RGBDFrame],
    viewpoints: Sequence[Viewpoint],
    params: CloudParams | None = None,
    rng: np.random.Generator | None = None,
) -> ExploreResult:
    """Capture every viewpoint (skipping, with the reason, those ``capture`` reports
    unreachable), segment each frame and merge them into object clouds."""
    p = params or CloudParams()
    rng = rng if rng is not None else np.random.default_rng(0)
    segs = []
    captured: list[str] = []
    skipped: list[tuple[str, str]] = []
    for vp in viewpoints:
        try:
            frame = capture(vp)
        except ViewpointUnreachable as exc:
            log.info("explore: skipping %s: %s", vp.name, exc)
            skipped.append((vp.name, str(exc)))
            continue
        captured.append(vp.name)
        segs.append(segment_frame(frame, p, rng))
    if not segs:
        why = "; ".join(f"{n}: {r}" for n, r in skipped) or "no viewpoints given"
        return ExploreResult(CloudResult((), (), (), f"no viewpoint could be captured ({why})"),
                             (), tuple(skipped))
    return ExploreResult(merge_views(segs, p), tuple(captured), tuple(skipped))


class RobotCapture:
    """``capture(viewpoint)`` that drives a :class:`~glance_say_bt.robot.backend.RobotBackend`
    to the viewpoint and then reads its wrist camera: the arm really moves (in the twin the
    physics carries it there; on hardware the driver does).

    ``camera()`` returns the camera's frame where the arm is now; ``camera_T_tcp`` is the
    camera's fixed mount (4×4, camera frame → TCP); ``wait(dt_s)`` lets ``dt_s`` pass (the
    twin's ``robot.step``; ``time.sleep`` on hardware). A viewpoint is tried at each of
    ``rolls_deg`` about the optical axis until a move succeeds; a move that fails or does not
    end within ``timeout_s`` makes it :class:`ViewpointUnreachable` with the robot's reason.
    """

    def __init__(
        self,
        robot: Any,
        camera: Callable[[], RGBDFrame],
        camera_T_tcp: np.ndarray,
        wait: Callable[[float], None],
        *,
        dt_s: float = 0.01,
        timeout_s: float = 8.0,
        rolls_deg: Sequence[float] = (0.0, 180.0),
    ) -> None:
        if not dt_s > 0 or not timeout_s > 0:
            raise ValueError(f"dt_s and timeout_s must be > 0, got {dt_s!r}, {timeout_s!r}")
        self.robot, self.camera, self.wait = robot, camera, wait
        self.camera_T_tcp = np.asarray(camera_T_tcp, dtype=float)
        if self.camera_T_tcp.shape != (4, 4):
            raise ValueError(f"camera_T_tcp must be 4×4, got {self.camera_T_tcp.shape}")
        self.dt_s, self.timeout_s = float(dt_s), float(timeout_s)
        self.rolls_deg = tuple(float(r) for r in rolls_deg)
        self.travel_s = 0.0  # time the arm spent moving between viewpoints

    def _finish(self, what: str) -> str | None:
        """Wait for the goal just set; ``None`` when it succeeded, else why not."""
        from glance_say_bt.robot.backend import GoalStatus

        t = 0.0
        while self.robot.goal_status() == GoalStatus.RUNNING and t < self.timeout_s:
            self.wait(self.dt_s)
            t += self.dt_s
        self.travel_s += t
        status = self.robot.goal_status()
        if status == GoalStatus.SUCCEEDED:
            return None
        if status == GoalStatus.RUNNING:
            self.robot.stop()
            return f"{what} did not end within {self.timeout_s:g} s"
        return self.robot.failure_reason() or f"{what} ended {status.value}"

    def _drive(self, pose: Pose) -> str | None:
        from glance_say_bt.robot.backend import RobotError

        try:
            self.robot.move_to(pose)
        except RobotError as exc:
            return str(exc)
        return self._finish("the move")

    def __call__(self, viewpoint: Viewpoint) -> RGBDFrame:
        reasons = []
        for roll in self.rolls_deg:
            half = math.radians(roll) / 2.0
            cam = viewpoint.world_T_camera.compose(
                Pose((0.0, 0.0, 0.0), (0.0, 0.0, math.sin(half), math.cos(half))))
            why = self._drive(Pose.from_matrix(cam.as_matrix() @ self.camera_T_tcp))
            if why is None:
                return self.camera()
            reasons.append(f"roll {roll:.0f}°: {why}")
        raise ViewpointUnreachable(f"{viewpoint.name}: {'; '.join(reasons)}")

    def home(self) -> str | None:
        """Send the arm home and wait; ``None`` when it got there, else why not."""
        self.robot.home()
        return self._finish("going home")
