"""Where a live session's gaze comes from: the page's mouse, a recorded Aria session, or
Aria glasses streaming (``glance-say live --gaze mouse|aria-replay:DIR|aria-stream``).

Why a module of its own: the session only needs a gaze source the tree can sample and the
page can show; which device fills it, and how its pixels map onto the twin's ego image, is
this module's business. A recording's pixels are in the glasses' upright RGB image (1408 ×
1408 for Aria Gen1); the twin's ego image is the page's (640 × 480 by default). The mapping
is one uniform scale to the ego image's height, centred: the wearer's view shown as if the
twin's head camera were the glasses' RGB camera (its aspect kept; the left and right edges
of the square image fall outside the 4:3 one and read as "not looking").

It also holds the device camera's side: :class:`CameraFrames` (its colour image as the
page's robot view) and :func:`perceive_with_camera` (the arm's look-around with it before
the tree starts, the scene graph becoming what it saw).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Mapping
from typing import Any

from glance_say_bt.camera import Ellipse, Point
from glance_say_bt.clock import Clock
from glance_say_bt.live.inputs import InputError
from glance_say_bt.live.specs import GazeSpec

log = logging.getLogger(__name__)


class DeviceGaze:
    """A device's gaze as the live session's gaze: the tree samples it (the device's own
    :meth:`gaze`, rescaled into the ego image), the page shows the last sample taken, and
    the page's mouse is refused with a message (:meth:`push`).

    ``connected``: the device's own flag where it has one (a stream that went quiet), else
    True; the session stops the arm when it turns False (docs/live.md)."""

    def __init__(self, source: Any, *, label: str, from_size_px: tuple[int, int],
                 to_size_px: tuple[int, int]) -> None:
        self.source, self.label = source, label
        (fw, fh), (tw, th) = from_size_px, to_size_px
        self._scale = th / fh
        self._offset = (tw - fw * self._scale) / 2.0, 0.0
        self.width_px, self.height_px = int(tw), int(th)
        self._lock = threading.Lock()
        self._current: Point | None = None
        self._taken_seq = 0
        self.samples = 0

    # -- the page's side: the mouse is not the gaze here
    def push(self, x: Any, y: Any, seq: Any = None) -> int:
        raise InputError(f"the gaze comes from {self.label} in this session; the mouse is "
                         f"not the gaze (start glance-say live with --gaze mouse for that)")

    # -- the tree's side
    def sample_waiting(self) -> bool:
        waiting = getattr(self.source, "sample_waiting", None)
        return bool(waiting()) if callable(waiting) else True

    def gaze(self, t_s: float, ellipses: Mapping[str, Ellipse]) -> Point | None:
        point = self.source.gaze(t_s, ellipses)
        if point is not None:
            x = point[0] * self._scale + self._offset[0]
            y = point[1] * self._scale + self._offset[1]
            point = (x, y) if 0 <= x < self.width_px and 0 <= y < self.height_px else None
        with self._lock:
            self._current = point
            self._taken_seq += 1
            self.samples += 1
        return point

    @property
    def connected(self) -> bool:
        return bool(getattr(self.source, "connected", True))

    @property
    def taken_seq(self) -> int:
        with self._lock:
            return self._taken_seq

    @property
    def current(self) -> Point | None:
        with self._lock:
            return self._current

    def close(self) -> None:
        stop = getattr(self.source, "stop", None)
        if callable(stop):
            stop()


def build_device_gaze(spec: GazeSpec, clock: Clock, ego_size_px: tuple[int, int], *,
                      speed: float = 1.0) -> DeviceGaze:
    """The device behind ``spec`` (not ``mouse``), set up. Raises ``ValueError`` for a bad
    recording and :class:`~glance_say_bt.devices.extras.MissingExtraError` (an
    ``ImportError`` naming the extra) when the device's package is not installed."""
    from glance_say_bt.devices import aria

    if spec.kind == "aria-replay":
        recording = aria.AriaRecording.find(spec.folder)
        # a person trying it wants the gaze to go on: the recording loops; with the MPS
        # closed-loop trajectory in the folder, each sample is reprojected with the head pose
        trajectory = recording.trajectory
        if trajectory is not None and recording.gaze.suffix == ".jsonl":
            try:  # a gaze.jsonl plays without the extra; reprojecting it needs the camera
                aria.require_projectaria_tools()
            except aria.MissingExtraError as exc:
                log.warning("%s: the head trajectory is not used (%s)", spec, exc)
                trajectory = None
        replay = aria.AriaGazeReplay.from_file(recording.gaze, speed=speed, loop=True,
                                               trajectory=trajectory)
        return DeviceGaze(replay, label=str(spec), from_size_px=replay.track.image_size_px,
                          to_size_px=ego_size_px)
    if spec.kind == "aria-stream":
        stream = aria.AriaGazeStream(clock, port=spec.port or 6768)
        stream.start()
        camera = stream.camera
        size = camera.image_size_px if camera is not None else (1408, 1408)
        return DeviceGaze(stream, label=str(spec), from_size_px=size, to_size_px=ego_size_px)
    raise ValueError(f"no device for --gaze {spec}")


class CameraFrames:
    """The robot view from a device camera (a RealSense's colour image) in the form the
    server reads (:class:`~glance_say_bt.live.frames.LiveFrames`' ``latest`` / ``fps`` /
    ``errors``): the newest frame the camera delivered, JPEG-encoded at ``robot_fps`` on
    the tick thread (a few ms at 640 × 480). There is no ego picture from a device here:
    the page draws the ellipses on its plain view."""

    def __init__(self, camera: Any, *, robot_fps: float, wall_clock: Any = None) -> None:
        import time

        from glance_say_bt.live.frames import Frame, _Stream

        self.camera, self._frame_cls = camera, Frame
        self.wall_clock = wall_clock or time.monotonic
        self.streams = {"robot": _Stream("robot", robot_fps)}
        self._latest: dict[str, Any] = {}
        self.errors: list[str] = []

    def due(self, t_s: float) -> bool:
        return t_s >= self.streams["robot"].next_due_s

    def offer(self, t_s: float) -> None:
        import cv2

        stream = self.streams["robot"]
        stream.next_due_s = max(stream.next_due_s + stream.period_s, t_s)
        frame = getattr(self.camera, "latest", None)
        if frame is None or getattr(frame, "rgb", None) is None:
            return
        ok, jpeg = cv2.imencode(".jpg", frame.rgb[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, 80])
        if not ok:
            self.errors.append("the camera's frame could not be encoded")
            return
        seq = (self._latest["robot"].seq + 1) if "robot" in self._latest else 1
        self._latest["robot"] = self._frame_cls("robot", seq, t_s, jpeg.tobytes())
        stream.made_wall_s.append(self.wall_clock())

    def start(self) -> None:
        """Nothing to start: frames are made on the tick thread."""

    def stop(self) -> None:
        close = getattr(self.camera, "close", None)
        if callable(close):
            close()

    def latest(self, view: str) -> Any:
        return self._latest.get(view)

    def fps(self) -> dict[str, float | None]:
        return {"ego": None, "robot": round(self.streams["robot"].fps(self.wall_clock()), 1)}


#: lets wall time pass while the real arm drives between viewpoints (tests replace it)
_sleep = time.sleep


def perceive_with_camera(camera: Any, robot: Any, scene: Any, robot_kind: str, *,
                         hand_eye: Any = None) -> Any:
    """The look-around of a live session with a device camera on a real arm: the Franka
    (``--robot franky:HOST``) carries the RealSense through the viewpoints
    (:func:`glance_say_bt.devices.look_around.look_around`), and the tree's scene graph
    (``scene``, the one the primitives hold) is replaced in place by what the camera saw
    (:func:`~glance_say_bt.devices.look_around.perceived_scene`: poses, boxes and on/in
    from the clouds, names from the ``--scene``). Returns the workspace, or ``None`` when
    the camera is not carried by a real arm (``world``: the ideal arm does not move it;
    ``franky-dry-run``: nor does the dry run), in which case the tree plans on
    ``--scene``. ``hand_eye``: the camera's hand-eye calibration file (``--hand-eye``;
    ``None``: the twin's bracket). ``RuntimeError`` with the reason when the look-around
    sees nothing (the CLI says it and exits 2)."""
    from glance_say_bt.devices.look_around import load_hand_eye, look_around, perceived_scene

    if robot_kind != "franky":
        log.info("--camera: the camera is not carried by a moving arm (--robot %s); the "
                 "tree plans on --scene", robot_kind)
        return None

    def wait(dt_s: float) -> None:
        _sleep(dt_s)
        robot.step(dt_s)

    try:
        tcp_T_camera = load_hand_eye(hand_eye) if hand_eye is not None else None
        workspace = look_around(robot, camera, wait, tcp_T_camera=tcp_T_camera)
    except ValueError as exc:  # the session cannot start on a table it did not see
        raise RuntimeError(f"--camera: the robot's look-around failed: {exc}") from None
    scene.replace_content(perceived_scene(workspace, scene))
    log.info("--camera: the robot perceived %s", ", ".join(sorted(workspace.clouds)))
    return workspace
