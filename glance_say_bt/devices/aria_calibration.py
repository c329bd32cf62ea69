"""The Aria RGB camera's calibration and the projection of MPS gaze into its pixels.

MPS eye gaze is a direction (yaw, pitch) in the central pupil frame (CPF), optionally with a
depth. To drive the tree it must become a pixel of the ego (RGB) image, which needs

1. a 3-D point: the gaze ray at the MPS depth (or :data:`DEFAULT_GAZE_DEPTH_M` when the
   file has none), through ``projectaria_tools.core.mps.get_eyegaze_point_at_depth``;
2. the CPF→camera transform, from the device calibration
   (``DeviceCalibration.get_transform_device_cpf`` and the camera's ``T_Device_Camera``);
3. the camera's fisheye624 (``FisheyeRadTanThinPrism``) projection, through
   ``CameraCalibration.project``, on the calibration rescaled to the stream's resolution
   with ``calibration.rescale_camera_calibration`` (Aria records RGB at 1408×1408 px from a
   2880×2880 sensor: a crop and a scale, done the way projectaria-tools does it for VRS);
4. the upright image: the Aria RGB camera is mounted on its side, so its raw images are
   shown (and fed to the ego detector) turned 90° clockwise; pixels follow.

Every step uses projectaria-tools' own types (the ``aria`` install extra). Without it,
:func:`require_projectaria_tools` raises :class:`MissingExtraError` naming the extra.

The default calibration (:data:`DEFAULT_CALIBRATION`), for a recording that ships none: the
online-calibrated RGB and SLAM-left cameras of the device that recorded projectaria-tools'
``data/mps_sample`` (its ``trajectory/online_calibration.jsonl``, first record, tracking time
148 502 610 µs), which is the same recording as the real eye-gaze sample in
``tests/fixtures/aria-mps-gaze``. The record does not say the glasses' frame size; the CPF
comes from projectaria-tools' CAD extrinsics of the ``DVT-S`` build (assumed; ``DVT-L``
moves the CPF by ~2 mm, about 1 px at 1 m).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from glance_say_bt.devices.extras import MissingExtraError

ARIA_EXTRA = "aria"
INSTALL_HINT = "pip install 'glance-say-bt[aria]'"
RGB_LABEL = "camera-rgb"
DEFAULT_IMAGE_SIZE_PX = 1408
"""The RGB stream's side in most Aria recordings (profiles with 1408×1408 RGB)."""
DEFAULT_GAZE_DEPTH_M = 1.0
"""Where a gaze ray without an MPS depth is taken to end (projectaria-tools' tutorials use
1 m too). The RGB camera sits ~6 cm from the CPF, so a wrong depth of ±0.5 m moves the
pixel by a few pixels only."""
GEN1_BUILDS = ("DVT-S", "DVT-L")
"""Build versions projectaria-tools has CAD extrinsics (and so a CPF) for; any other string
makes its C++ loader abort the process, so it is refused here first."""
_FISHEYE624 = "FisheyeRadTanThinPrism"
_FISHEYE624_PARAMS = 15


def require_projectaria_tools() -> Any:
    """``projectaria_tools.core`` (calibration, mps, sophus), or :class:`MissingExtraError`."""
    try:
        from projectaria_tools import core
        from projectaria_tools.core import calibration, mps, sophus  # noqa: F401
    except ImportError as exc:
        raise MissingExtraError("the Aria adapters", "projectaria_tools", "projectaria-tools",
                                ARIA_EXTRA, exc) from None
    return core


def _camera_json(label: str, params: list[float], translation: list[float],
                 quat_wxyz: list[float], serial: str) -> dict[str, Any]:
    return {
        "Calibrated": True,
        "Label": label,
        "SerialNumber": serial,
        "Projection": {"Name": _FISHEYE624, "Description": "see FisheyeRadTanThinPrism.h",
                       "Params": params},
        "T_Device_Camera": {"Translation": translation,
                            "UnitQuaternion": [quat_wxyz[0], quat_wxyz[1:]]},
    }


DEFAULT_CALIBRATION: dict[str, Any] = {
    "DeviceClassInfo": {"BuildVersion": "DVT-S", "DeviceClass": "Aria"},
    "OriginSpecification": {"Type": "Custom", "ChildLabel": "camera-slam-left"},
    "CameraCalibrations": [
        _camera_json(
            "camera-slam-left",
            [241.746429443359375, 320.628753662109375, 242.64068603515625,
             -0.02694184333086, 0.103186674416065, -0.072545729577541, 0.01231786981225,
             0.001513113966211, -0.000479895825264, 0.001933769090101, 0.001900697243399,
             -0.003100696252658, -0.000324406602885, -0.002613446209579, 0.000016337084161],
            [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], "0072510f1b2100050300001812090001"),
        _camera_json(
            RGB_LABEL,
            [1220.019438822949951, 1461.091249679011071, 1447.087207987354077,
             0.411035882200732, -0.456468282322496, 0.038303075146701, 1.298336637403988,
             -1.770471163632234, 0.654993502244781, -0.000079203062637, 0.000044207001233,
             -0.000587384169463, 0.00056439365081, 0.000515794638327, 0.000235027249453],
            [-0.004005868551322, -0.011869797002275, -0.004418150827837],
            [0.941575995616059, 0.332483969508643, 0.03396860324855, 0.041655593774964],
            "0450577b730401974401100000000000"),
    ],
}
DEFAULT_CALIBRATION_SOURCE = (
    "default: projectaria_tools data/mps_sample online calibration (camera-rgb, DVT-S CAD)"
)


@dataclass(frozen=True)
class RgbCamera:
    """The RGB camera of one device at one stream resolution, ready to project CPF points.

    ``calib`` is projectaria-tools' ``CameraCalibration`` at the stream's (raw, sideways)
    resolution; ``T_camera_cpf`` (4×4) takes CPF points into its frame; ``upright``: pixels
    are given in the image turned 90° clockwise (how Aria RGB frames are viewed and fed to
    the ego detector). ``source`` says where the calibration came from.
    """

    calib: Any
    T_camera_cpf: np.ndarray
    width_px: int
    height_px: int
    upright: bool
    source: str
    device_subtype: str
    T_device_cpf: np.ndarray | None = None
    """4×4, CPF → device frame (the MPS trajectory's ``device``): what reprojecting gaze
    with the head pose needs (:mod:`glance_say_bt.devices.aria_trajectory`)."""

    @property
    def image_size_px(self) -> tuple[int, int]:
        """``(width, height)`` of the image the pixels are in (after the upright turn)."""
        if self.upright:
            return (self.height_px, self.width_px)
        return (self.width_px, self.height_px)

    def project_cpf(self, points_cpf_m: np.ndarray) -> np.ndarray:
        """``(N, 2)`` pixels of CPF points ``(N, 3)``; NaN where projectaria-tools refuses
        (behind the camera, beyond its field of view or valid radius, non-finite input)."""
        pts = np.atleast_2d(np.asarray(points_cpf_m, dtype=float))
        if pts.shape[-1] != 3:
            raise ValueError(f"points must be (N, 3) in CPF, got shape {pts.shape}")
        cam = pts @ self.T_camera_cpf[:3, :3].T + self.T_camera_cpf[:3, 3]
        out = np.full((len(cam), 2), np.nan)
        for k, p in enumerate(cam):
            if not np.all(np.isfinite(p)):
                continue
            uv = self.calib.project(p)
            if uv is not None:
                out[k] = np.asarray(uv, dtype=float).reshape(2)
        if self.upright:  # rot90 clockwise: raw (u, v) -> (H - 1 - v, u)
            out = np.stack([self.height_px - 1 - out[:, 1], out[:, 0]], axis=-1)
        return out

    def project_gaze(self, yaw_rad: np.ndarray, pitch_rad: np.ndarray,
                     depth_m: np.ndarray | None = None) -> np.ndarray:
        """``(N, 2)`` pixels of MPS gaze (CPF yaw/pitch, radians) at ``depth_m`` (NaN or
        absent: :data:`DEFAULT_GAZE_DEPTH_M`); NaN rows for a dropout or no projection."""
        return self.project_cpf(self.gaze_points_cpf(yaw_rad, pitch_rad, depth_m))

    @staticmethod
    def gaze_points_cpf(yaw_rad: np.ndarray, pitch_rad: np.ndarray,
                        depth_m: np.ndarray | None = None) -> np.ndarray:
        """``(N, 3)`` CPF points of MPS gaze at ``depth_m`` (NaN or absent:
        :data:`DEFAULT_GAZE_DEPTH_M`), through projectaria-tools'
        ``get_eyegaze_point_at_depth``; NaN rows for a dropout."""
        core = require_projectaria_tools()
        yaw = np.atleast_1d(np.asarray(yaw_rad, dtype=float))
        pitch = np.atleast_1d(np.asarray(pitch_rad, dtype=float))
        depth = (np.full(yaw.shape, DEFAULT_GAZE_DEPTH_M) if depth_m is None
                 else np.atleast_1d(np.asarray(depth_m, dtype=float)).copy())
        depth[~(np.isfinite(depth) & (depth > 0))] = DEFAULT_GAZE_DEPTH_M
        points = np.full((len(yaw), 3), np.nan)
        for k in range(len(yaw)):
            if math.isfinite(yaw[k]) and math.isfinite(pitch[k]):
                points[k] = np.asarray(core.mps.get_eyegaze_point_at_depth(
                    float(yaw[k]), float(pitch[k]), float(depth[k]))).reshape(3)
        return points

    def in_image(self, xy_px: np.ndarray) -> np.ndarray:
        """Boolean mask of finite pixels inside the (upright) image."""
        xy = np.asarray(xy_px, dtype=float)
        w, h = self.image_size_px
        with np.errstate(invalid="ignore"):
            return (xy[..., 0] >= 0) & (xy[..., 0] < w) & (xy[..., 1] >= 0) & (xy[..., 1] < h)


def _read_calibration_json(path: Path) -> dict[str, Any]:
    """A device calibration document from ``path``: a factory calibration JSON (as in the
    VRS file, or ``calibration.device_calibration_to_json_string``) or an MPS
    ``online_calibration.jsonl`` (its first record)."""
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"--calib {path}: not a UTF-8 JSON file ({exc})") from None
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if not lines:
        raise ValueError(f"--calib {path}: empty file, expected a device calibration JSON")
    try:
        doc = json.loads(text)
    except json.JSONDecodeError:
        try:  # an online_calibration.jsonl: one record per line, the first one is used
            doc = json.loads(lines[0])
        except json.JSONDecodeError as exc:
            raise ValueError(f"--calib {path}: not JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise ValueError(f"--calib {path}: expected a JSON object, got {type(doc).__name__}")
    return doc


def _check_document(doc: dict[str, Any], name: str, device_subtype: str | None
                    ) -> dict[str, Any]:
    """Refuse what projectaria-tools' C++ loader would abort or crash on; fill in the
    build version and origin an online-calibration record does not carry."""
    doc = dict(doc)
    cams = doc.get("CameraCalibrations")
    if not isinstance(cams, list):
        raise ValueError(f"{name}: no 'CameraCalibrations' list (is this an Aria device "
                         "calibration?)")
    rgb = [c for c in cams if isinstance(c, dict) and c.get("Label") == RGB_LABEL]
    if not rgb:
        labels = [c.get("Label") for c in cams if isinstance(c, dict)]
        raise ValueError(f"{name}: no {RGB_LABEL!r} camera (cameras: {labels})")
    proj = rgb[0].get("Projection") or {}
    params = proj.get("Params")
    if proj.get("Name") != _FISHEYE624 or not isinstance(params, list) \
            or len(params) != _FISHEYE624_PARAMS:
        raise ValueError(
            f"{name}: {RGB_LABEL} projection must be {_FISHEYE624} with "
            f"{_FISHEYE624_PARAMS} params, got {proj.get('Name')!r} with "
            f"{len(params) if isinstance(params, list) else params!r} params")
    if not all(_finite(v) for v in params):
        raise ValueError(f"{name}: {RGB_LABEL} projection params must be finite numbers")
    _check_extrinsics(rgb[0].get("T_Device_Camera"), name)
    info = dict(doc.get("DeviceClassInfo") or {})
    build = device_subtype or info.get("BuildVersion") or "DVT-S"
    if build not in GEN1_BUILDS:
        raise ValueError(f"{name}: device build {build!r} has no CPF in projectaria-tools; "
                         f"use one of {', '.join(GEN1_BUILDS)}")
    info.update(BuildVersion=build, DeviceClass=info.get("DeviceClass", "Aria"))
    doc["DeviceClassInfo"] = info
    labels = {c.get("Label") for c in cams if isinstance(c, dict)}
    origin = (doc.get("OriginSpecification") or {}).get("ChildLabel")
    if origin is None:
        origin = "camera-slam-left"
        doc["OriginSpecification"] = {"Type": "Custom", "ChildLabel": origin}
    if origin not in labels:
        raise ValueError(f"{name}: origin sensor {origin!r} is not among the calibrated "
                         f"sensors {sorted(str(lb) for lb in labels)}")
    return doc


def _check_extrinsics(pose: Any, name: str) -> None:
    """``T_Device_Camera`` is ``{"Translation": [x, y, z], "UnitQuaternion": [w, [x, y, z]]}``
    with a unit quaternion (a zero one projects every sample to NaN)."""
    where = f"{name}: {RGB_LABEL} T_Device_Camera"
    if not isinstance(pose, dict):
        raise ValueError(f"{where} is missing or not an object, got {pose!r}")
    t, q = pose.get("Translation"), pose.get("UnitQuaternion")
    if not (isinstance(t, list) and len(t) == 3 and all(_finite(v) for v in t)):
        raise ValueError(f"{where}: Translation must be 3 finite numbers, got {t!r}")
    ok = (isinstance(q, list) and len(q) == 2 and _finite(q[0]) and isinstance(q[1], list)
          and len(q[1]) == 3 and all(_finite(v) for v in q[1]))
    if not ok:
        raise ValueError(f"{where}: UnitQuaternion must be [w, [x, y, z]], got {q!r}")
    norm = math.sqrt(q[0] ** 2 + sum(v * v for v in q[1]))
    if abs(norm - 1.0) > 1e-3:
        raise ValueError(f"{where}: UnitQuaternion must have norm 1, got {norm:.4g}")


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) \
        and math.isfinite(value)


def load_rgb_camera(
    calib: str | Path | dict[str, Any] | None = None,
    *,
    image_size_px: int = DEFAULT_IMAGE_SIZE_PX,
    upright: bool = True,
    device_subtype: str | None = None,
) -> RgbCamera:
    """The RGB camera from a calibration file or document (``None``: the default one),
    rescaled to a square stream of ``image_size_px`` (1408 or 704 in Aria recordings; the
    sensor's 2880 for a full-resolution calibration kept as is).

    Raises ``ValueError`` naming the file and the problem, and :class:`MissingExtraError`
    without projectaria-tools.
    """
    core = require_projectaria_tools()
    if calib is None:
        doc, source = DEFAULT_CALIBRATION, DEFAULT_CALIBRATION_SOURCE
    elif isinstance(calib, dict):
        doc, source = calib, "calibration document"
    else:
        path = Path(calib)
        doc, source = _read_calibration_json(path), str(path)
    doc = _check_document(doc, source, device_subtype)
    try:
        device = core.calibration.device_calibration_from_json_string(json.dumps(doc))
    except RuntimeError as exc:  # its JSON reader on a missing or mistyped field
        raise ValueError(f"{source}: not a device calibration projectaria-tools can read "
                         f"({exc})") from None
    if device is None:
        raise ValueError(f"{source}: projectaria-tools could not read the device calibration")
    return rgb_camera_from_device(device, image_size_px=image_size_px, upright=upright,
                                  source=source)


def rgb_camera_from_device(device: Any, *, image_size_px: int | None = DEFAULT_IMAGE_SIZE_PX,
                           upright: bool = True, source: str = "device calibration"
                           ) -> RgbCamera:
    """The RGB camera of a projectaria-tools ``DeviceCalibration`` (from a VRS file, a
    stream, or :func:`load_rgb_camera`), rescaled to ``image_size_px`` (``None``: kept at
    the calibration's own size, as a VRS file's or a stream's already is)."""
    core = require_projectaria_tools()
    if image_size_px is not None and (
            not isinstance(image_size_px, int) or isinstance(image_size_px, bool)
            or not 0 < image_size_px <= 4096):
        raise ValueError(f"image size must be 1..4096 px, got {image_size_px!r}")
    cam = device.get_camera_calib(RGB_LABEL)
    if cam is None:
        raise ValueError(f"{source}: no {RGB_LABEL!r} camera in the device calibration")
    w, h = (int(v) for v in cam.get_image_size())
    if image_size_px is not None and (w, h) != (image_size_px, image_size_px):
        try:
            cam = core.calibration.rescale_camera_calibration(
                cam, np.array([image_size_px, image_size_px], dtype=np.int32),
                device.get_device_version())
        except Exception as exc:  # its C++ refuses sizes it cannot crop-and-scale to
            raise ValueError(f"{source}: cannot rescale the {w}×{h} px {RGB_LABEL} "
                             f"calibration to {image_size_px} px ({exc})") from None
        w, h = (int(v) for v in cam.get_image_size())
    T_cpf_device = device.get_transform_device_cpf().inverse()
    T_cpf_camera = (T_cpf_device @ cam.get_transform_device_camera()).to_matrix()
    T_camera_cpf = np.linalg.inv(np.asarray(T_cpf_camera, dtype=float))
    T_device_cpf = np.asarray(device.get_transform_device_cpf().to_matrix(), dtype=float)
    return RgbCamera(cam, T_camera_cpf, w, h, upright, source,
                     str(device.get_device_subtype()), T_device_cpf.reshape(4, 4))


def check_stream_matches(camera: RgbCamera, image_shape: tuple[int, ...], what: str) -> None:
    """Refuse a calibration whose image size is not the stream's: its pixels would land
    elsewhere. ``image_shape`` is a raw (sideways) frame's ``(H, W[, C])``."""
    h, w = int(image_shape[0]), int(image_shape[1])
    if (w, h) != (camera.width_px, camera.height_px):
        raise ValueError(
            f"{what}: the calibration ({camera.source}) is for {camera.width_px}×"
            f"{camera.height_px} px RGB frames, the stream's are {w}×{h} px; give the "
            "recording's calibration or its stream size")
