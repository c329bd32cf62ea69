"""Poses in the world frame: position in metres and an ``xyzw`` quaternion."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

IDENTITY_QUAT_XYZW: Quat = (0.0, 0.0, 0.0, 1.0)

# Quaternion maths on plain floats. scipy's Rotation is exact and general but costs ~20 µs to
# build one; trees create poses on every tick, so the hot paths use these instead (checked
# against scipy in tests/test_spatial.py).


def quat_mul(a: Sequence[float], b: Sequence[float]) -> Quat:
    """The rotation ``a`` after ``b`` (``a * b``), both ``xyzw``."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def quat_conj(q: Sequence[float]) -> Quat:
    return (-q[0], -q[1], -q[2], q[3])


def quat_rotate(q: Sequence[float], v: Sequence[float]) -> Vec3:
    """``v`` rotated by the unit quaternion ``q``."""
    x, y, z, w = q
    vx, vy, vz = v
    # t = 2 q_vec x v; v' = v + w t + q_vec x t
    tx, ty, tz = 2.0 * (y * vz - z * vy), 2.0 * (z * vx - x * vz), 2.0 * (x * vy - y * vx)
    return (
        vx + w * tx + (y * tz - z * ty),
        vy + w * ty + (z * tx - x * tz),
        vz + w * tz + (x * ty - y * tx),
    )


def quat_to_matrix(q: Sequence[float]) -> np.ndarray:
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(m: np.ndarray) -> Quat:
    """The unit quaternion of a rotation matrix (Shepperd's method, stable everywhere)."""
    m00, m01, m02 = float(m[0][0]), float(m[0][1]), float(m[0][2])
    m10, m11, m12 = float(m[1][0]), float(m[1][1]), float(m[1][2])
    m20, m21, m22 = float(m[2][0]), float(m[2][1]), float(m[2][2])
    trace = m00 + m11 + m22
    if trace > 0.0:
        s = 2.0 * math.sqrt(trace + 1.0)
        q = ((m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s, 0.25 * s)
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        q = (0.25 * s, (m01 + m10) / s, (m02 + m20) / s, (m21 - m12) / s)
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        q = ((m01 + m10) / s, 0.25 * s, (m12 + m21) / s, (m02 - m20) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        q = ((m02 + m20) / s, (m12 + m21) / s, 0.25 * s, (m10 - m01) / s)
    n = math.sqrt(sum(c * c for c in q))
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def quat_from_axis_angle(axis: Sequence[float], angle_rad: float) -> Quat:
    ax, ay, az = axis
    n = math.sqrt(ax * ax + ay * ay + az * az)
    if n < 1e-15:
        return IDENTITY_QUAT_XYZW
    s = math.sin(angle_rad / 2.0) / n
    return (ax * s, ay * s, az * s, math.cos(angle_rad / 2.0))


def quat_from_yaw(yaw_rad: float) -> Quat:
    return (0.0, 0.0, math.sin(yaw_rad / 2.0), math.cos(yaw_rad / 2.0))


def yaw_from_quat(q: Sequence[float]) -> float:
    """Heading of the frame's x axis: yaw of the intrinsic Z-Y-X decomposition."""
    x, y, z, w = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quat_angle_rad(a: Sequence[float], b: Sequence[float]) -> float:
    """The angle of the rotation taking ``a`` to ``b``, in [0, pi]."""
    dot = abs(a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3])
    return 2.0 * math.acos(min(1.0, dot))


def quat_slerp(a: Sequence[float], b: Sequence[float], t: float) -> Quat:
    """Spherical interpolation from ``a`` (t = 0) to ``b`` (t = 1) along the short arc."""
    dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]
    if dot < 0.0:
        b, dot = (-b[0], -b[1], -b[2], -b[3]), -dot
    if dot > 0.9995:  # nearly equal: linear, then normalise
        q = [a[i] + t * (b[i] - a[i]) for i in range(4)]
    else:
        theta = math.acos(dot)
        sa, sb = math.sin((1.0 - t) * theta), math.sin(t * theta)
        q = [(sa * a[i] + sb * b[i]) for i in range(4)]
    n = math.sqrt(sum(c * c for c in q))
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def _finite_tuple(name: str, values: Sequence[float], n: int) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in values)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"Pose.{name} must be {n} numbers, got {values!r}") from exc
    if len(out) != n or not all(math.isfinite(v) for v in out):
        raise ValueError(f"Pose.{name} must be {n} finite numbers, got {values!r}")
    return out


@dataclass(frozen=True)
class Pose:
    """A rigid pose ``world_T_frame``; immutable so it can sit in graphs and logs safely."""

    pos_m: Vec3 = (0.0, 0.0, 0.0)
    quat_xyzw: Quat = IDENTITY_QUAT_XYZW

    def __post_init__(self) -> None:
        object.__setattr__(self, "pos_m", _finite_tuple("pos_m", self.pos_m, 3))
        quat = np.asarray(_finite_tuple("quat_xyzw", self.quat_xyzw, 4))
        norm = float(np.linalg.norm(quat))
        if norm < 1e-9:
            raise ValueError(
                f"Pose.quat_xyzw must be a non-zero quaternion, got {self.quat_xyzw!r}"
            )
        if abs(norm - 1.0) > 1e-12:  # already unit: keep the exact values (exact round trips)
            quat = quat / norm
        object.__setattr__(self, "quat_xyzw", tuple(float(q) for q in quat))

    @classmethod
    def from_xyz_yaw(cls, x: float, y: float, z: float, yaw_rad: float = 0.0) -> Pose:
        return cls((x, y, z), quat_from_yaw(yaw_rad))

    @classmethod
    def from_matrix(cls, world_T_frame: np.ndarray) -> Pose:
        m = np.asarray(world_T_frame, dtype=float)
        return cls(tuple(m[:3, 3]), matrix_to_quat(m[:3, :3]))

    @property
    def pos(self) -> np.ndarray:
        return np.array(self.pos_m)

    @property
    def rotation(self) -> Rotation:
        return Rotation.from_quat(self.quat_xyzw)

    @property
    def yaw_rad(self) -> float:
        return yaw_from_quat(self.quat_xyzw)

    def as_matrix(self) -> np.ndarray:
        m = np.eye(4)
        m[:3, :3] = quat_to_matrix(self.quat_xyzw)
        m[:3, 3] = self.pos_m
        return m

    def apply(self, point_m: Sequence[float]) -> Vec3:
        """A point given in this frame, in the world frame."""
        r = quat_rotate(self.quat_xyzw, point_m)
        p = self.pos_m
        return (p[0] + r[0], p[1] + r[1], p[2] + r[2])

    def translated(self, d_pos_m: Sequence[float]) -> Pose:
        """The same orientation, moved by ``d_pos_m`` in the world frame."""
        return Pose(tuple(np.add(self.pos_m, d_pos_m)), self.quat_xyzw)

    def with_pos(self, pos_m: Sequence[float]) -> Pose:
        return Pose(tuple(pos_m), self.quat_xyzw)

    def with_yaw(self, yaw_rad: float) -> Pose:
        return Pose(self.pos_m, quat_from_yaw(yaw_rad))

    def compose(self, frame_T_other: Pose) -> Pose:
        """``world_T_other = world_T_frame * frame_T_other``."""
        return Pose(
            self.apply(frame_T_other.pos_m), quat_mul(self.quat_xyzw, frame_T_other.quat_xyzw)
        )

    def inverse(self) -> Pose:
        q_inv = quat_conj(self.quat_xyzw)
        r = quat_rotate(q_inv, self.pos_m)
        return Pose((-r[0], -r[1], -r[2]), q_inv)

    def distance_m(self, other: Pose) -> float:
        return float(np.linalg.norm(np.subtract(self.pos_m, other.pos_m)))

    def angle_to_rad(self, other: Pose) -> float:
        """The rotation angle between the two orientations."""
        return quat_angle_rad(self.quat_xyzw, other.quat_xyzw)

    def to_dict(self) -> dict[str, list[float]]:
        return {"pos_m": list(self.pos_m), "quat_xyzw": list(self.quat_xyzw)}

    @classmethod
    def from_dict(cls, data: dict) -> Pose:
        if not isinstance(data, dict) or "pos_m" not in data:
            raise ValueError(f"a pose needs 'pos_m' (and optionally 'quat_xyzw'), got {data!r}")
        return cls(tuple(data["pos_m"]), tuple(data.get("quat_xyzw", IDENTITY_QUAT_XYZW)))


def footprint_contains(pose: Pose, size_m: Sequence[float],
                       xy: Sequence[float] | np.ndarray) -> bool:
    """Whether the world point ``xy`` lies in the box's (yawed) horizontal footprint."""
    c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    dx, dy = xy[0] - pose.pos_m[0], xy[1] - pose.pos_m[1]
    u, v = c * dx + s * dy, -s * dx + c * dy
    return abs(u) <= size_m[0] / 2.0 + 1e-9 and abs(v) <= size_m[1] / 2.0 + 1e-9
