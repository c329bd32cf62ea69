"""Aria glasses behind the tree's ports: recorded or streamed gaze, and the recorded ego view.

- :func:`import_gaze`: an MPS eye-gaze CSV (general/generalized, personalized or vergence;
  read by :func:`glance_say_bt.sim.aria.load_eye_gaze_csv`) to a :class:`GazeTrack` of
  timestamped upright RGB pixels, with an :class:`ImportReport` of dropouts, out-of-image
  samples, gaps and reordered rows. :func:`write_gaze_jsonl` / :func:`read_gaze_jsonl` keep
  it as the ``gaze.jsonl`` that ``glance-say gaze import`` writes.
- :class:`AriaGazeReplay` (a :class:`~glance_say_bt.sources.GazeSource`): plays a track on
  the session's clock, at real time or faster, never sleeping.
- :class:`AriaGazeStream` (an :class:`~glance_say_bt.sources.EventGazeSource`): live gaze
  from Aria Gen2 glasses through ``projectaria-client-sdk``'s ``StreamReceiver``.
- :class:`AriaEgoView` (an :class:`~glance_say_bt.sources.EgoObjectSource`): the RGB stream
  of a VRS file through projectaria-tools' ``VrsDataProvider``, turned upright and run
  through the ego detector and tracker (:class:`~glance_say_bt.perception.ego_pipeline.
  EgoPipeline`).

Bad recordings, and why they are handled so:

- a gap (no rows for longer than ``max_gap_s``, e.g. a blink the tracker dropped, or a lost
  stretch) plays as "no sample" (``None``), exactly as a blink does; the tree then holds
  its intent rather than follow a stale pixel;
- rows out of time order are **sorted, with a warning and a count**: each row carries the
  device's own timestamp, so the file order says nothing the timestamps do not (a
  concatenated or merged export is the usual cause), and refusing would make such a file
  unusable for no safety gain; a repeated timestamp keeps its first row (two gaze points at
  one instant cannot both be true), counted;
- a sample that projects outside the image (or not at all) plays as ``None``, counted;
- a calibration that does not match: an image size other than the stream's is refused
  (:func:`~glance_say_bt.devices.aria_calibration.check_stream_matches`), and an import where
  most samples fall outside the image is refused as a calibration for another device or
  stream (``max_outside_fraction``).
"""

from __future__ import annotations

import json
import logging
import math
import threading
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from glance_say_bt.camera import Ellipse, Point
from glance_say_bt.clock import Clock
from glance_say_bt.devices.aria_calibration import (
    INSTALL_HINT,
    RGB_LABEL,
    MissingExtraError,
    RgbCamera,
    check_stream_matches,
    load_rgb_camera,
    require_projectaria_tools,
    rgb_camera_from_device,
)
from glance_say_bt.devices.aria_trajectory import HeadTrajectory, find_trajectory, reproject_cpf
from glance_say_bt.sim.aria import load_eye_gaze_csv

log = logging.getLogger(__name__)

JSONL_FORMAT = "glance-say/aria-gaze"
JSONL_VERSION = 1
STATUSES = ("ok", "dropout", "outside")
_STATUS_DTYPE = f"<U{max(map(len, STATUSES))}"
DEFAULT_MAX_OUTSIDE_FRACTION = 0.5
_GAP_FACTOR = 1.5  # an interval this many median periods long means a missing sample


# --------------------------------------------------------------------------- the track
@dataclass(frozen=True)
class ImportReport:
    """What an import found. Times in seconds of the recording (device time)."""

    source: str
    calibration: str
    image_size_px: tuple[int, int]
    samples: int
    ok: int
    dropouts: int
    outside: int
    reordered: int
    duplicates: int
    gaps: int
    longest_gap_s: float
    period_s: float
    duration_s: float
    x_range_px: tuple[float, float] | None
    y_range_px: tuple[float, float] | None

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class GazeTrack:
    """Timestamped gaze pixels in the upright RGB image, sorted by time, one row a sample.

    ``xy_px`` is NaN where ``status`` is not ``"ok"`` (``"dropout"``: no gaze in the file;
    ``"outside"``: it projects outside the image, or not at all).
    """

    t_s: np.ndarray
    xy_px: np.ndarray
    status: np.ndarray
    image_size_px: tuple[int, int]
    meta: dict[str, Any] = field(default_factory=dict)
    reordered: int = 0
    duplicates: int = 0
    points_cpf_m: np.ndarray | None = None
    """``(N, 3)``: each sample's gaze point (the ray at its depth) in the CPF at its own
    time, NaN for a dropout; kept so a replay can reproject it with the head pose
    (:mod:`glance_say_bt.devices.aria_trajectory`). ``None``: not known (an old file)."""

    def __post_init__(self) -> None:
        n = len(self.t_s)
        if n == 0:
            raise ValueError(f"{self.meta.get('source', 'gaze track')}: no samples")
        if self.xy_px.shape != (n, 2) or self.status.shape != (n,) or (
                self.points_cpf_m is not None and self.points_cpf_m.shape != (n, 3)):
            raise ValueError(f"gaze track shapes differ: t {self.t_s.shape}, xy "
                             f"{self.xy_px.shape}, status {self.status.shape}, points "
                             f"{None if self.points_cpf_m is None else self.points_cpf_m.shape}")
        if np.any(np.diff(self.t_s) <= 0):
            raise ValueError("gaze track times must increase; build it with ordered_track()")

    def __len__(self) -> int:
        return len(self.t_s)

    @property
    def period_s(self) -> float:
        """The median sample period (0 for a single sample)."""
        return float(np.median(np.diff(self.t_s))) if len(self) > 1 else 0.0

    def gaps(self) -> tuple[int, float]:
        """``(count, longest_s)`` of intervals longer than 1.5 median periods."""
        if len(self) < 2:
            return 0, 0.0
        dt = np.diff(self.t_s)
        long = dt > _GAP_FACTOR * self.period_s
        return int(long.sum()), float(dt[long].max()) if long.any() else 0.0

    def report(self) -> ImportReport:
        ok = self.status == "ok"
        xy = self.xy_px[ok]
        gaps, longest = self.gaps()
        return ImportReport(
            source=str(self.meta.get("source", "")),
            calibration=str(self.meta.get("calibration", "")),
            image_size_px=self.image_size_px, samples=len(self), ok=int(ok.sum()),
            dropouts=int((self.status == "dropout").sum()),
            outside=int((self.status == "outside").sum()),
            reordered=self.reordered, duplicates=self.duplicates, gaps=gaps,
            longest_gap_s=longest, period_s=self.period_s,
            duration_s=float(self.t_s[-1] - self.t_s[0]),
            x_range_px=(float(xy[:, 0].min()), float(xy[:, 0].max())) if len(xy) else None,
            y_range_px=(float(xy[:, 1].min()), float(xy[:, 1].max())) if len(xy) else None,
        )


def ordered_track(t_s: np.ndarray, xy_px: np.ndarray, status: np.ndarray,
                  image_size_px: tuple[int, int], meta: dict[str, Any], *,
                  points_cpf_m: np.ndarray | None = None) -> GazeTrack:
    """A :class:`GazeTrack` from rows in any order: sorted by time (stable), repeated
    timestamps keep their first row; both counted and logged as a warning."""
    t = np.asarray(t_s, dtype=float)
    name = meta.get("source", "gaze")
    if not np.all(np.isfinite(t)):
        bad = int(np.flatnonzero(~np.isfinite(t))[0])
        raise ValueError(f"{name}: sample {bad + 1}: timestamp {t[bad]!r} is not finite")
    st = np.asarray(status, dtype=_STATUS_DTYPE)  # fixed width: "ok" must fit "outside"
    unknown = sorted(set(st.tolist()) - set(STATUSES))
    if unknown:
        raise ValueError(f"{name}: unknown sample status {unknown[0]!r}; use one of "
                         f"{', '.join(STATUSES)}")
    reordered = int((np.diff(t) < 0).sum())
    order = np.argsort(t, kind="stable")
    t, xy, st = t[order], np.asarray(xy_px, dtype=float)[order], st[order]
    keep = np.ones(len(t), dtype=bool)
    keep[1:] = np.diff(t) > 0
    duplicates = int((~keep).sum())
    if reordered:
        log.warning("%s: %d samples out of time order; sorted by timestamp", name, reordered)
    if duplicates:
        log.warning("%s: %d repeated timestamps; kept the first sample of each", name,
                    duplicates)
    points = None if points_cpf_m is None else np.asarray(points_cpf_m, dtype=float)[order][keep]
    return GazeTrack(t[keep], xy[keep], st[keep], image_size_px, meta, reordered, duplicates,
                     points)


def import_gaze(
    csv_path: str | Path,
    camera: RgbCamera | None = None,
    *,
    max_outside_fraction: float = DEFAULT_MAX_OUTSIDE_FRACTION,
) -> GazeTrack:
    """An MPS eye-gaze CSV projected into the RGB camera (``None``: the default
    calibration). Raises ``ValueError`` for a bad file, or when more than
    ``max_outside_fraction`` of the gaze samples fall outside the image (a calibration for
    another device or stream), and :class:`MissingExtraError` without projectaria-tools."""
    if camera is None:
        camera = load_rgb_camera()
    gaze = load_eye_gaze_csv(csv_path)
    points = camera.gaze_points_cpf(gaze.yaw_rad, gaze.pitch_rad, gaze.depth_m)
    xy = camera.project_cpf(points)
    dropout = ~(np.isfinite(gaze.yaw_rad) & np.isfinite(gaze.pitch_rad))
    inside = camera.in_image(xy)
    status = np.where(dropout, "dropout", np.where(inside, "ok", "outside"))
    xy[status != "ok"] = np.nan
    meta = {"source": str(csv_path), "calibration": camera.source,
            "device_subtype": camera.device_subtype, "mps_format": gaze.format,
            "upright": camera.upright}
    track = ordered_track(gaze.timestamps_s, xy, status, camera.image_size_px, meta,
                          points_cpf_m=points)
    measured = int((track.status != "dropout").sum())
    outside = int((track.status == "outside").sum())
    if measured and outside > max_outside_fraction * measured:
        w, h = camera.image_size_px
        raise ValueError(
            f"{csv_path}: {outside} of {measured} gaze samples fall outside the {w}×{h} px "
            f"image with calibration {camera.source}: the calibration does not match this "
            "recording (give its own with --calib)")
    return track


def write_gaze_jsonl(track: GazeTrack, path: str | Path) -> None:
    """One header line (format, image size, calibration, source, the import's
    :class:`ImportReport`), then one line per sample:
    ``{"t_s", "xy_px": [x, y] | null, "status"[, "p_cpf_m": [x, y, z]]}`` (the gaze point
    in the CPF, for reprojection with a head trajectory, where it is known)."""
    meta = {k: v for k, v in track.meta.items() if k != "report"}
    header = {"format": JSONL_FORMAT, "version": JSONL_VERSION,
              "image_size_px": list(track.image_size_px), **meta,
              "report": track.report().as_dict()}
    with Path(path).open("w", encoding="utf-8") as fh:
        fh.write(json.dumps(header) + "\n")
        points = track.points_cpf_m
        for k, (t, xy, st) in enumerate(zip(track.t_s, track.xy_px, track.status,
                                            strict=True)):
            pixel = None if st != "ok" else [round(float(xy[0]), 3), round(float(xy[1]), 3)]
            rec: dict[str, Any] = {"t_s": round(float(t), 6), "xy_px": pixel,
                                   "status": str(st)}
            if points is not None and np.all(np.isfinite(points[k])):
                rec["p_cpf_m"] = [round(float(v), 6) for v in points[k]]
            fh.write(json.dumps(rec) + "\n")


def read_gaze_jsonl(path: str | Path) -> GazeTrack:
    """A track written by :func:`write_gaze_jsonl`; ``ValueError`` names the file, the line
    and the field for anything else."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not UTF-8 text ({exc})") from None
    rows = [(k + 1, ln) for k, ln in enumerate(lines) if ln.strip()]
    if not rows:
        raise ValueError(f"{path}: empty file, expected a {JSONL_FORMAT} header line")
    records = []
    for lineno, text in rows:
        try:
            records.append((lineno, json.loads(text)))
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path}: line {lineno}: not JSON ({exc})") from None
    header = records[0][1]
    if not isinstance(header, dict) or header.get("format") != JSONL_FORMAT:
        raise ValueError(f"{path}: line 1: expected a header with format {JSONL_FORMAT!r}, "
                         f"got {str(header)[:80]!r}")
    size = header.get("image_size_px")
    if not (isinstance(size, list) and len(size) == 2
            and all(isinstance(v, int) and v > 0 for v in size)):
        raise ValueError(f"{path}: line 1: image_size_px must be [width, height], got {size!r}")
    t, xy, st, pts = [], [], [], []
    for lineno, rec in records[1:]:
        ts, pixel, status = _parse_sample(rec, f"{path}: line {lineno}")
        t.append(ts)
        xy.append(pixel)
        st.append(status)
        pts.append(_parse_point(rec, f"{path}: line {lineno}"))
    meta = {k: v for k, v in header.items() if k not in ("format", "version", "image_size_px")}
    meta["source"] = str(path)
    known = any(np.isfinite(p).all() for p in pts)
    return ordered_track(np.array(t), np.array(xy, dtype=float).reshape(-1, 2),
                         np.array(st), (size[0], size[1]), meta,
                         points_cpf_m=np.array(pts, dtype=float).reshape(-1, 3) if known
                         else None)


def _parse_point(rec: dict[str, Any], where: str) -> tuple[float, float, float]:
    """A sample's optional ``p_cpf_m`` (NaN when absent)."""
    point = rec.get("p_cpf_m")
    if point is None:
        return (math.nan, math.nan, math.nan)
    try:
        x, y, z = (float(v) for v in point)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: p_cpf_m must be [x, y, z] in metres, got "
                         f"{point!r}") from None
    if not all(math.isfinite(v) for v in (x, y, z)):
        raise ValueError(f"{where}: p_cpf_m must be finite, got {point!r}")
    return (x, y, z)


def _parse_sample(rec: Any, where: str) -> tuple[float, tuple[float, float], str]:
    if not isinstance(rec, dict):
        raise ValueError(f"{where}: expected an object, got {str(rec)[:60]!r}")
    t = rec.get("t_s")
    if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t):
        raise ValueError(f"{where}: t_s must be a finite number, got {t!r}")
    status = rec.get("status")
    if status not in STATUSES:
        raise ValueError(f"{where}: status must be one of {', '.join(STATUSES)}, "
                         f"got {status!r}")
    pixel = rec.get("xy_px")
    if status != "ok":
        return float(t), (math.nan, math.nan), status
    try:
        x, y = (float(v) for v in pixel)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: xy_px must be [x, y] for an 'ok' sample, "
                         f"got {pixel!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"{where}: xy_px must be finite, got {pixel!r}")
    return float(t), (x, y), status


# --------------------------------------------------------------------------- replay
class AriaGazeReplay:
    """A recorded :class:`GazeTrack` as a :class:`~glance_say_bt.sources.GazeSource`.

    Session time ``t_s`` (the session's injected clock, as ``SampleGaze`` passes it) maps to
    recording time ``recording_start_s + (t_s - start_s) * speed``; ``start_s`` defaults to
    the first call's time, ``recording_start_s`` to the first sample's (give both the ego
    view's to keep gaze and frames in step). The sample shown is the latest one at or before
    that time, if it is ``"ok"`` and not older than ``max_gap_s`` (default 1.5 median
    periods); otherwise ``None``. After the last sample: ``None`` and :attr:`finished`
    (``loop`` starts over). :attr:`counts` says why each call gave what it gave.

    With a head ``trajectory`` (MPS closed loop) and the ``camera`` the track was projected
    with, the sample is reprojected into the frame shown now: its CPF point goes through
    the world from the head pose at the sample's time to the pose at ``frame_time_s()``
    (the ego view's frame's device time; default: the recording time now), then through
    the camera. A sample whose time or the frame's has no pose plays as ``None``
    (``no_pose``); nothing is guessed. The track must carry its CPF points (an import
    from the CSV, or a ``gaze.jsonl`` written since they are kept).
    """

    def __init__(self, track: GazeTrack, *, speed: float = 1.0, start_s: float | None = None,
                 recording_start_s: float | None = None, max_gap_s: float | None = None,
                 loop: bool = False, trajectory: HeadTrajectory | None = None,
                 camera: RgbCamera | None = None,
                 frame_time_s: Callable[[], float | None] | None = None) -> None:
        if not (isinstance(speed, (int, float)) and math.isfinite(speed) and speed > 0):
            raise ValueError(f"speed must be a finite number > 0 (1: real time), got {speed!r}")
        period = track.period_s or 0.1
        self.max_gap_s = _GAP_FACTOR * period if max_gap_s is None else float(max_gap_s)
        if not (math.isfinite(self.max_gap_s) and self.max_gap_s > 0):
            raise ValueError(f"max_gap_s must be > 0, got {max_gap_s!r}")
        self.track = track
        self.speed = float(speed)
        self.start_s = start_s
        self.recording_start_s = (float(track.t_s[0]) if recording_start_s is None
                                  else float(recording_start_s))
        self.loop = loop
        self.finished = False
        self.counts: dict[str, int] = dict.fromkeys(
            ("ok", "dropout", "outside", "gap", "before", "ended", "no_pose"), 0)
        self._span_s = float(track.t_s[-1] - track.t_s[0]) + period
        self.trajectory, self.camera, self.frame_time_s = trajectory, camera, frame_time_s
        if trajectory is not None:
            self._check_trajectory(trajectory, camera)

    def _check_trajectory(self, trajectory: HeadTrajectory, camera: RgbCamera | None) -> None:
        name = self.track.meta.get("source", "gaze track")
        if self.track.points_cpf_m is None:
            raise ValueError(f"{name}: the track has no CPF gaze points to reproject with "
                             f"the trajectory; import it again from the MPS CSV")
        if camera is None or camera.T_device_cpf is None:
            raise ValueError(f"{name}: reprojecting with the trajectory needs the RGB "
                             "camera's calibration (with its CPF)")
        if camera.image_size_px != self.track.image_size_px:
            raise ValueError(f"{name}: the track's pixels are in a {self.track.image_size_px}"
                             f" px image, the camera's in {camera.image_size_px} px")
        ok = self.track.t_s[self.track.status != "dropout"]
        if ok.size and not trajectory.covers(ok).any():
            a, b = trajectory.span_s
            raise ValueError(
                f"{trajectory.source}: the trajectory ({a:.3f}–{b:.3f} s device time) covers "
                f"none of the gaze samples of {name} ({ok[0]:.3f}–{ok[-1]:.3f} s): a "
                "trajectory of another recording")

    @classmethod
    def from_file(cls, path: str | Path, *, calib: str | Path | None = None,
                  trajectory: str | Path | HeadTrajectory | None = None,
                  **kwargs: Any) -> AriaGazeReplay:
        """From a ``gaze.jsonl`` (pixels already) or an MPS CSV (projected now, which needs
        the ``aria`` extra; ``calib``: its device calibration); ``trajectory``: the
        recording's ``closed_loop_trajectory.csv`` (or one read already) to reproject with."""
        path = Path(path)
        if isinstance(trajectory, (str, Path)):
            trajectory = HeadTrajectory.from_csv(trajectory)
        if path.suffix.lower() == ".csv":
            camera = load_rgb_camera(calib) if calib is not None else None
            track = import_gaze(path, camera)
            if camera is None and trajectory is not None:
                camera = load_rgb_camera()
        else:
            track = read_gaze_jsonl(path)
            camera = None
            if trajectory is not None:
                camera = load_rgb_camera(calib, image_size_px=track.image_size_px[1])
        return cls(track, trajectory=trajectory, camera=camera, **kwargs)

    def recording_time_s(self, t_s: float) -> float:
        if self.start_s is None:
            self.start_s = float(t_s)
        return self.recording_start_s + (float(t_s) - self.start_s) * self.speed

    def gaze(self, t_s: float, ellipses: Mapping[str, Ellipse]) -> Point | None:
        t = self.recording_time_s(t_s)
        times = self.track.t_s
        if self.loop and t > times[0] + self._span_s:
            t = times[0] + (t - times[0]) % self._span_s
        if t < times[0]:
            return self._none("before")
        if t > times[-1] + self.max_gap_s:
            self.finished = True
            return self._none("ended")
        k = int(np.searchsorted(times, t, side="right")) - 1
        if t - times[k] > self.max_gap_s:
            return self._none("gap")
        if self.trajectory is not None:
            return self._reprojected(k, t)
        status = str(self.track.status[k])
        if status != "ok":
            return self._none(status)
        self.counts["ok"] += 1
        x, y = self.track.xy_px[k]
        return (float(x), float(y))

    def _reprojected(self, k: int, t_now_s: float) -> Point | None:
        """Sample ``k`` in the frame shown now (class doc)."""
        assert self.trajectory is not None and self.camera is not None
        point = self.track.points_cpf_m[k]  # type: ignore[index]
        if not np.all(np.isfinite(point)):
            return self._none("dropout")
        frame_s = self.frame_time_s() if self.frame_time_s is not None else None
        moved = reproject_cpf(point, float(self.track.t_s[k]),
                              t_now_s if frame_s is None else float(frame_s),
                              self.trajectory, self.camera.T_device_cpf)  # type: ignore[arg-type]
        if moved is None:
            return self._none("no_pose")
        xy = self.camera.project_cpf(moved[None, :])
        if not bool(self.camera.in_image(xy)[0]):
            return self._none("outside")
        self.counts["ok"] += 1
        return (float(xy[0, 0]), float(xy[0, 1]))

    def _none(self, why: str) -> None:
        self.counts[why] += 1
        return None


# --------------------------------------------------------------------------- live stream
class AriaGazeStream:
    """Live gaze from Aria Gen2 glasses: ``projectaria-client-sdk``'s ``StreamReceiver``
    calls back with projectaria-tools ``EyeGaze`` samples (yaw, pitch, depth in CPF), which
    are projected into the RGB camera here. An
    :class:`~glance_say_bt.sources.EventGazeSource`: ``SampleGaze`` reads each sample once.

    The camera comes from the stream's device calibration (``register_device_calib_callback``)
    unless one is given. The glasses count as gone (:attr:`connected` False, gaze ``None``)
    when no sample arrived for ``timeout_s`` on the injected clock; they come back with the
    next sample. ``receiver`` is injectable (tests, or a receiver set up elsewhere); the
    device itself is put into streaming with the SDK's ``DeviceClient`` (see
    docs/hardware.md).
    """

    def __init__(self, clock: Clock, *, camera: RgbCamera | None = None,
                 receiver: Any = None, address: str = "0.0.0.0", port: int = 6768,
                 timeout_s: float = 0.5) -> None:
        if not (math.isfinite(timeout_s) and timeout_s > 0):
            raise ValueError(f"timeout_s must be > 0, got {timeout_s!r}")
        self.clock, self.camera, self.timeout_s = clock, camera, float(timeout_s)
        self.address, self.port = address, port
        self._receiver = receiver
        self._lock = threading.Lock()
        self._latest: Point | None = None
        self._arrived_s: float | None = None
        self._waiting = False
        self.calibration_error: str | None = None
        self.counts: dict[str, int] = dict.fromkeys(
            ("ok", "dropout", "outside", "no_calibration", "malformed", "timeout"), 0)

    def start(self) -> None:
        """Register the callbacks and start the receiver's server."""
        if self._receiver is None:
            self._receiver = _make_stream_receiver(self.address, self.port)
        self._receiver.register_eye_gaze_callback(self.on_eye_gaze)
        self._receiver.register_device_calib_callback(self.on_device_calibration)
        self._receiver.start_server()

    def stop(self) -> None:
        if self._receiver is not None:
            self._receiver.stop_server()

    def on_device_calibration(self, device: Any) -> None:
        """The SDK's callback: the stream's own calibration replaces the camera. One that
        cannot be used is logged and kept in :attr:`calibration_error` (the SDK's thread
        must not die of it); samples then count as ``no_calibration``."""
        try:
            camera = rgb_camera_from_device(device, image_size_px=None, source="streamed")
        except (ValueError, RuntimeError, AttributeError) as exc:
            self.calibration_error = f"{type(exc).__name__}: {exc}"
            log.warning("Aria stream: unusable device calibration (%s)", exc)
            return
        with self._lock:
            self.camera = camera

    def on_eye_gaze(self, eye_gaze: Any) -> None:
        """The SDK's callback (its thread): project the sample and keep it as the latest;
        a malformed sample counts as ``malformed`` and reads as no sample."""
        pixel: Point | None = None
        camera = self.camera
        try:
            yaw, pitch, depth = float(eye_gaze.yaw), float(eye_gaze.pitch), eye_gaze.depth
            if camera is None:
                why = "no_calibration"
            elif not (math.isfinite(yaw) and math.isfinite(pitch)):
                why = "dropout"
            else:
                xy = camera.project_gaze([yaw], [pitch], [float(depth)])
                inside = bool(camera.in_image(xy)[0])
                why = "ok" if inside else "outside"
                pixel = (float(xy[0, 0]), float(xy[0, 1])) if inside else None
        except (AttributeError, TypeError, ValueError) as exc:
            why = "malformed"
            log.warning("Aria stream: malformed eye-gaze sample %r (%s)", eye_gaze, exc)
        with self._lock:
            self.counts[why] += 1
            self._latest, self._arrived_s, self._waiting = pixel, self.clock.now_s(), True

    @property
    def connected(self) -> bool:
        with self._lock:
            arrived = self._arrived_s
        return arrived is not None and self.clock.now_s() - arrived <= self.timeout_s

    def sample_waiting(self) -> bool:
        with self._lock:
            return self._waiting

    def gaze(self, t_s: float, ellipses: Mapping[str, Ellipse]) -> Point | None:
        with self._lock:
            self._waiting = False
            latest, arrived = self._latest, self._arrived_s
        if arrived is None or t_s - arrived > self.timeout_s:
            self.counts["timeout"] += 1
            return None
        return latest


def _make_stream_receiver(address: str, port: int) -> Any:
    try:
        from aria import sdk_gen2, stream_receiver
    except ImportError as exc:
        raise MissingExtraError("live Aria gaze (aria-stream)", "aria", "projectaria-client-sdk",
                                "aria-stream", exc) from None
    config = sdk_gen2.HttpServerConfig()
    config.address, config.port = address, port
    receiver = stream_receiver.StreamReceiver(enable_image_decoding=True)
    receiver.set_server_config(config)
    return receiver


# --------------------------------------------------------------------------- ego view
class AriaEgoView:
    """The RGB stream of a VRS recording as an :class:`~glance_say_bt.sources.
    EgoObjectSource`: the frame at the session's time (same mapping as
    :class:`AriaGazeReplay`: ``recording_start_s + (now - start_s) * speed``, device time),
    turned upright, through ``pipeline`` (detector → tracker → ellipses).

    ``provider``: a projectaria-tools ``VrsDataProvider`` (default: opened from
    ``vrs_path``). The camera is the recording's own calibration; a ``camera`` given
    instead must match the stream's frame size (else ``ValueError``). :attr:`last_frame`
    keeps the pipeline's last :class:`~glance_say_bt.perception.ego_pipeline.EgoFrame`.
    """

    def __init__(self, vrs_path: str | Path | None, pipeline: Any, clock: Clock, *,
                 provider: Any = None, camera: RgbCamera | None = None, speed: float = 1.0,
                 start_s: float | None = None, recording_start_s: float | None = None
                 ) -> None:
        core = require_projectaria_tools()
        from projectaria_tools.core.sensor_data import TimeDomain, TimeQueryOptions

        self._domain, self._closest = TimeDomain.DEVICE_TIME, TimeQueryOptions.CLOSEST
        name = str(vrs_path) if vrs_path is not None else "VRS provider"
        if provider is None:
            if vrs_path is None or not Path(vrs_path).is_file():
                raise ValueError(f"{name}: no such VRS file")
            provider = core.data_provider.create_vrs_data_provider(str(vrs_path))
            if provider is None:
                raise ValueError(f"{name}: projectaria-tools could not open the VRS file")
        self.provider, self.pipeline, self.clock, self.name = provider, pipeline, clock, name
        self.stream_id = provider.get_stream_id_from_label(RGB_LABEL)
        if self.stream_id is None:
            raise ValueError(f"{name}: no {RGB_LABEL} stream in the recording")
        config = provider.get_image_configuration(self.stream_id)
        shape = (int(config.image_height), int(config.image_width))
        if camera is None:
            device = provider.get_device_calibration()
            if device is None:
                raise ValueError(f"{name}: the recording has no device calibration; give "
                                 "one (--calib)")
            camera = rgb_camera_from_device(device, image_size_px=shape[1], source=name)
        check_stream_matches(camera, shape, name)
        self.camera = camera
        self.speed = float(speed)
        self.start_s = start_s
        first_ns = provider.get_first_time_ns(self.stream_id, self._domain)
        self.recording_start_s = (first_ns * 1e-9 if recording_start_s is None
                                  else float(recording_start_s))
        self.last_frame: Any = None
        self.last_frame_time_s: float | None = None  # device time of the last frame taken

    def frame_time_s(self) -> float | None:
        """The device time of the frame shown last (for :class:`AriaGazeReplay`'s
        ``frame_time_s``: the gaze is reprojected into it)."""
        return self.last_frame_time_s

    def frame(self, t_s: float) -> np.ndarray:
        """The upright RGB frame closest to session time ``t_s``."""
        if self.start_s is None:
            self.start_s = float(t_s)
        rec_s = self.recording_start_s + (float(t_s) - self.start_s) * self.speed
        image_data, record = self.provider.get_image_data_by_time_ns(
            self.stream_id, round(rec_s * 1e9), self._domain, self._closest)
        stamp_ns = getattr(record, "capture_timestamp_ns", None)
        self.last_frame_time_s = rec_s if stamp_ns is None else float(stamp_ns) * 1e-9
        raw = np.asarray(image_data.to_numpy_array())
        check_stream_matches(self.camera, raw.shape, self.name)
        return np.ascontiguousarray(np.rot90(raw, k=-1)) if self.camera.upright else raw

    def project(self, scene: Any) -> dict[str, Ellipse]:
        t_s = self.clock.now_s()
        self.last_frame = self.pipeline.process(self.frame(t_s), t_s)
        return dict(self.last_frame.ellipses)


# --------------------------------------------------------------------------- a recording
GAZE_CSV_NAMES = ("personalized_eye_gaze.csv", "general_eye_gaze.csv",
                  "generalized_eye_gaze.csv", "eyegaze.csv")


@dataclass(frozen=True)
class AriaRecording:
    """The files of one recorded session in a folder as MPS and the glasses write them:
    a ``*.vrs`` (optional) and ``[mps/]eye_gaze/<one of GAZE_CSV_NAMES>`` (personalized
    preferred), or a ``gaze.jsonl`` from ``glance-say gaze import``; ``trajectory``: the
    MPS ``closed_loop_trajectory.csv`` where there is one
    (:func:`~glance_say_bt.devices.aria_trajectory.find_trajectory`)."""

    folder: Path
    gaze: Path
    vrs: Path | None
    trajectory: Path | None = None

    @classmethod
    def find(cls, folder: str | Path) -> AriaRecording:
        root = Path(folder)
        if not root.is_dir():
            raise ValueError(f"aria-replay:{root}: no such folder")
        candidates = [root / "gaze.jsonl"]
        for sub in ("mps/eye_gaze", "eye_gaze", "."):
            candidates += [root / sub / n for n in GAZE_CSV_NAMES]
        gaze = next((p for p in candidates if p.is_file()), None)
        if gaze is None:
            raise ValueError(f"aria-replay:{root}: no gaze.jsonl or MPS eye-gaze CSV "
                             f"({', '.join(GAZE_CSV_NAMES)}) in it or in mps/eye_gaze/")
        vrs = sorted(root.glob("*.vrs"))
        return cls(root, gaze, vrs[0] if vrs else None, find_trajectory(root))


__all__ = [
    "INSTALL_HINT",
    "AriaEgoView",
    "AriaGazeReplay",
    "AriaGazeStream",
    "AriaRecording",
    "GazeTrack",
    "ImportReport",
    "MissingExtraError",
    "import_gaze",
    "ordered_track",
    "read_gaze_jsonl",
    "write_gaze_jsonl",
]
