"""Objects in the ego image as ellipses, and gaze samples as checked points."""

from __future__ import annotations

import itertools
import math
import operator
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

Point = tuple[float, float]


@dataclass(frozen=True)
class Ellipse:
    """An object's outline in ego-image pixels.

    ``a`` and ``b`` are the semi-axes along the ellipse's own x and y axes; ``angle``
    (radians) turns its own x axis from the image x axis.
    """

    cx: float
    cy: float
    a: float
    b: float
    angle: float = 0.0

    def __post_init__(self) -> None:
        for name in ("cx", "cy", "angle"):
            value = getattr(self, name)
            if not _is_finite_number(value):
                raise ValueError(f"Ellipse.{name} must be a finite number, got {value!r}")
        for name in ("a", "b"):
            value = getattr(self, name)
            if not _is_finite_number(value) or value <= 0:
                raise ValueError(
                    f"Ellipse.{name} (semi-axis) must be finite and > 0, got {value!r}"
                )

    @classmethod
    def from_sequence(cls, values: Any) -> Ellipse:
        """Build from ``(cx, cy, a, b[, angle])``, as fixture files and configs write it."""
        values = list(values)
        if len(values) not in (4, 5):
            raise ValueError(
                f"an ellipse needs (cx, cy, a, b[, angle]), got {len(values)} values: {values!r}"
            )
        try:
            numbers = [float(v) for v in values]
        except OverflowError:  # an int beyond float range is no finite coordinate
            raise ValueError(
                f"an ellipse's values must be finite numbers, got {values!r}"
            ) from None
        return cls(*numbers)

    def as_tuple(self) -> tuple[float, float, float, float, float]:
        return (self.cx, self.cy, self.a, self.b, self.angle)

    def contains(self, point: Point) -> bool:
        """True when ``point`` is inside or on the outline."""
        dx, dy = point[0] - self.cx, point[1] - self.cy
        c, s = math.cos(self.angle), math.sin(self.angle)
        u, v = (c * dx + s * dy) / self.a, (-s * dx + c * dy) / self.b
        return u * u + v * v <= 1.0


def _is_finite_number(value: Any) -> bool:
    if isinstance(value, bool):
        return False
    try:
        return math.isfinite(float(value))
    except (TypeError, ValueError, OverflowError):  # OverflowError: an int beyond float range
        return False


def as_gaze_point(gaze: Any) -> Point | None:
    """A gaze sample as ``(x, y)``, or ``None`` when there is no usable sample.

    ``None`` and non-finite coordinates (NaN rows a tracker writes during a blink) are
    "no sample". Anything that is not a pair of numbers is a caller error.
    """
    if gaze is None:
        return None
    try:
        x, y = gaze
        x, y = float(x), float(y)
    except OverflowError:  # an int beyond float range: as non-finite as inf
        return None
    except (TypeError, ValueError) as exc:
        raise ValueError(f"gaze must be (x, y) in pixels or None, got {gaze!r}") from exc
    if not (math.isfinite(x) and math.isfinite(y)):
        return None
    return (x, y)


_ROW = operator.attrgetter("cx", "cy", "a", "b", "angle")


def ellipse_array(objects: Mapping[Any, Ellipse]) -> tuple[list[Any], np.ndarray]:
    """Keys and an ``(N, 5)`` array ``[cx, cy, a, b, angle]`` for vectorised maths.

    Raises ``TypeError`` naming the first object that is not an :class:`Ellipse`.
    """
    keys = list(objects)
    try:
        flat = np.fromiter(
            itertools.chain.from_iterable(map(_ROW, objects.values())), float, 5 * len(keys)
        )
    except (AttributeError, TypeError, ValueError):
        flat = None
    if flat is None or not all(type(e) is Ellipse for e in objects.values()):
        for key, ell in objects.items():
            if not isinstance(ell, Ellipse):
                raise TypeError(
                    f"object {key!r} must be an Ellipse, got {type(ell).__name__}"
                ) from None
        if flat is None:  # an Ellipse subclass with odd fields
            flat = np.array([_ROW(e) for e in objects.values()], dtype=float).ravel()
    return keys, flat.reshape(-1, 5)
