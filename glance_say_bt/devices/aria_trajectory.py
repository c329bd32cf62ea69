"""The wearer's head pose from an MPS closed-loop trajectory, and gaze reprojected with it.

Why: a gaze sample and an RGB frame are not taken at the same instant (gaze at 10–60 Hz,
RGB at 10–30 fps, each on its own schedule), and the head turns in between: at 100 °/s a
50 ms offset moves the scene by 5° — about 60 px in the 1408 px image. To draw the gaze
in the frame shown, the gaze point (the ray at its depth, in the CPF at the gaze's time)
is taken into the world with the head pose at the gaze's time and back into the CPF with
the pose at the frame's time, then projected by the RGB camera.

:class:`HeadTrajectory` reads MPS ``closed_loop_trajectory.csv`` (the columns
``tracking_timestamp_us``, ``tx/ty/tz_world_device`` and ``qx/qy/qz/qw_world_device``:
``T_world_device``, device time in µs — the same clock as the eye-gaze CSV and the VRS
frames' device time) and interpolates it: the position linearly, the rotation with scipy's
``Slerp``. A time outside the trajectory, or inside a hole of it longer than ``max_gap_s``,
has no pose (``None``): nothing is extrapolated.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

TIME_COLUMN = "tracking_timestamp_us"
POSE_COLUMNS = ("tx_world_device", "ty_world_device", "tz_world_device",
                "qx_world_device", "qy_world_device", "qz_world_device", "qw_world_device")
TRAJECTORY_NAMES = ("closed_loop_trajectory.csv",)
DEFAULT_MAX_GAP_S = 0.2
"""MPS closed-loop poses come at 1 kHz; a hole longer than this is lost tracking, not a
sample to interpolate over."""


@dataclass(frozen=True)
class HeadTrajectory:
    """``T_world_device`` at increasing device times ``t_s`` (seconds): positions ``(N, 3)``
    in metres and unit quaternions ``(N, 4)`` as x, y, z, w (MPS's and scipy's order)."""

    t_s: np.ndarray
    positions_m: np.ndarray
    quats_xyzw: np.ndarray
    source: str = "trajectory"
    max_gap_s: float = DEFAULT_MAX_GAP_S

    def __post_init__(self) -> None:
        n = len(self.t_s)
        if n < 2:
            raise ValueError(f"{self.source}: a trajectory needs at least 2 poses, got {n}")
        if self.positions_m.shape != (n, 3) or self.quats_xyzw.shape != (n, 4):
            raise ValueError(f"{self.source}: shapes differ: t {self.t_s.shape}, positions "
                             f"{self.positions_m.shape}, quaternions {self.quats_xyzw.shape}")
        bad = np.flatnonzero(np.diff(self.t_s) <= 0)
        if bad.size:
            k = int(bad[0]) + 1
            raise ValueError(f"{self.source}: pose {k + 1}: time {self.t_s[k]:.6f} s is not "
                             f"after the previous pose's {self.t_s[k - 1]:.6f} s")
        norms = np.linalg.norm(self.quats_xyzw, axis=1)
        off = np.flatnonzero(np.abs(norms - 1.0) > 1e-3)
        if off.size:
            raise ValueError(f"{self.source}: pose {int(off[0]) + 1}: quaternion norm "
                             f"{norms[off[0]]:.4g}, expected 1")
        if not (math.isfinite(self.max_gap_s) and self.max_gap_s > 0):
            raise ValueError(f"max_gap_s must be > 0, got {self.max_gap_s!r}")
        object.__setattr__(self, "_slerp",
                           Slerp(self.t_s, Rotation.from_quat(self.quats_xyzw)))

    @classmethod
    def from_poses(cls, t_s: Sequence[float], world_T_device: Sequence[np.ndarray], *,
                   source: str = "trajectory", max_gap_s: float = DEFAULT_MAX_GAP_S
                   ) -> HeadTrajectory:
        """From 4×4 ``T_world_device`` matrices at times ``t_s``."""
        mats = np.asarray(world_T_device, dtype=float).reshape(-1, 4, 4)
        return cls(np.asarray(t_s, dtype=float), mats[:, :3, 3].copy(),
                   Rotation.from_matrix(mats[:, :3, :3]).as_quat(), source, max_gap_s)

    @classmethod
    def from_csv(cls, path: str | Path, *, max_gap_s: float = DEFAULT_MAX_GAP_S
                 ) -> HeadTrajectory:
        """An MPS ``closed_loop_trajectory.csv``; ``ValueError`` naming the file, the row
        and the column for a bad one. Rows out of time order are sorted (each carries the
        device's timestamp); a repeated timestamp keeps its first row."""
        path = Path(path)
        try:
            with path.open(newline="", encoding="utf-8") as fh:
                reader = csv.DictReader(fh)
                header = reader.fieldnames or []
                missing = [c for c in (TIME_COLUMN, *POSE_COLUMNS) if c not in header]
                if missing:
                    raise ValueError(f"{path}: not an MPS closed-loop trajectory: no column "
                                     f"{', '.join(missing)}")
                rows = [(_number(r, TIME_COLUMN, path, k),
                         [_number(r, c, path, k) for c in POSE_COLUMNS])
                        for k, r in enumerate(reader, start=2)]
        except UnicodeDecodeError as exc:
            raise ValueError(f"{path}: not UTF-8 text ({exc})") from None
        if len(rows) < 2:
            raise ValueError(f"{path}: {len(rows)} poses; a trajectory needs at least 2")
        t = np.array([r[0] for r in rows]) * 1e-6
        pose = np.array([r[1] for r in rows])
        order = np.argsort(t, kind="stable")
        t, pose = t[order], pose[order]
        keep = np.ones(len(t), dtype=bool)
        keep[1:] = np.diff(t) > 0
        return cls(t[keep], pose[keep, :3], pose[keep, 3:], str(path), max_gap_s)

    @property
    def span_s(self) -> tuple[float, float]:
        return float(self.t_s[0]), float(self.t_s[-1])

    def world_T_device(self, t_s: float) -> np.ndarray | None:
        """4×4 ``T_world_device`` at device time ``t_s``, or ``None`` outside the
        trajectory or inside a hole longer than ``max_gap_s``."""
        t = float(t_s)
        if not (math.isfinite(t) and self.t_s[0] <= t <= self.t_s[-1]):
            return None
        k = min(int(np.searchsorted(self.t_s, t, side="right")), len(self.t_s) - 1)
        t0, t1 = self.t_s[k - 1], self.t_s[k]
        if t1 - t0 > self.max_gap_s:
            return None
        a = (t - t0) / (t1 - t0)
        out = np.eye(4)
        out[:3, :3] = self._slerp([t]).as_matrix()[0]  # type: ignore[attr-defined]
        out[:3, 3] = (1.0 - a) * self.positions_m[k - 1] + a * self.positions_m[k]
        return out

    def covers(self, t_s: np.ndarray) -> np.ndarray:
        """Boolean mask of the times that have a pose."""
        return np.array([self.world_T_device(t) is not None for t in np.atleast_1d(t_s)])


def find_trajectory(folder: str | Path) -> Path | None:
    """The closed-loop trajectory of a recording folder, where MPS puts it
    (``mps/slam/``, ``slam/``, ``trajectory/`` or the folder itself), or ``None``."""
    root = Path(folder)
    for sub in ("mps/slam", "slam", "mps/trajectory", "trajectory", "."):
        for name in TRAJECTORY_NAMES:
            if (root / sub / name).is_file():
                return root / sub / name
    return None


def reproject_cpf(point_cpf_m: np.ndarray, t_from_s: float, t_to_s: float,
                  trajectory: HeadTrajectory, T_device_cpf: np.ndarray) -> np.ndarray | None:
    """A point in the CPF at time ``t_from_s``, in the CPF at ``t_to_s``: through the world
    with the head poses at both times. ``None`` when either time has no pose."""
    a, b = trajectory.world_T_device(t_from_s), trajectory.world_T_device(t_to_s)
    if a is None or b is None:
        return None
    T = np.linalg.inv(T_device_cpf) @ np.linalg.inv(b) @ a @ T_device_cpf
    p = np.asarray(point_cpf_m, dtype=float).reshape(3)
    return T[:3, :3] @ p + T[:3, 3]


def _number(row: dict[str, str | None], column: str, path: Path, line: int) -> float:
    text = row.get(column)
    try:
        value = float(text)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{path}: line {line}: {column} must be a number, got "
                         f"{text!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"{path}: line {line}: {column} must be finite, got {text!r}")
    return value


__all__ = ["HeadTrajectory", "find_trajectory", "reproject_cpf"]
