"""``on`` and ``in`` from geometry alone: what a camera sees, not what the physics knows.

Perception gives each object a box (a pose and extents, from its point cloud) and no
contacts, so relations are read the way a person reads a photo of the table:

* ``in(x, c)`` when ``c`` is a container, most of ``x``'s footprint (its box's vertical
  projection) lies within ``c``'s rim (its footprint shrunk by a wall), and ``x``'s bottom
  is between ``c``'s bottom and its rim; the innermost such container wins.
* ``on(x, y)`` when the footprints overlap and ``x``'s bottom rests within a contact gap of
  ``y``'s top (the highest such ``y``); ``on(x, table)`` when the bottom rests on a
  support's top; otherwise no relation (held, falling, or floating in a bad detection).
* ``on(x, y)`` also when ``x``'s box encloses ``y``'s (an upturned lid over a block: solid
  boxes cannot nest), so what ``x`` hides is not clear.

Footprints are convex polygons of the eight box corners projected down, so tilted and
lying objects are handled; overlaps use convex clipping (Sutherland–Hodgman).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull

from glance_say_bt.topology.scene_graph import SceneGraph, SceneObject, Support

CONTACT_GAP_M = 0.015  # how far a bottom may float above a top and still rest on it
WALL_M = 0.004  # how much of a container's footprint is wall, not opening
ON_OVERLAP = 0.2  # share of the smaller footprint two stacked things must share
IN_ENCLOSED = 0.85  # share of an object's footprint that must lie inside the rim

Relation = tuple[str, str] | None


@dataclass(frozen=True)
class Box:
    """An object as perception sees it: world corners, footprint and heights."""

    id: str
    footprint: np.ndarray  # (k, 2) convex polygon, counter-clockwise
    bottom_m: float
    top_m: float
    is_container: bool = False

    @property
    def area_m2(self) -> float:
        return polygon_area(self.footprint)

    @staticmethod
    def of(obj: SceneObject) -> Box:
        half = np.asarray(obj.size_m, dtype=float) / 2.0
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        rot = obj.pose.rotation.as_matrix()
        corners = np.asarray(obj.pose.pos_m) + (signs * half) @ rot.T
        return Box(obj.id, convex_footprint(corners[:, :2]), float(corners[:, 2].min()),
                   float(corners[:, 2].max()), obj.is_container)


def convex_footprint(points_xy: np.ndarray) -> np.ndarray:
    """The convex hull of points, counter-clockwise (scipy's Qhull)."""
    pts = np.asarray(points_xy, dtype=float)
    try:
        hull = ConvexHull(pts)
    except Exception:  # Qhull refuses degenerate (zero-width, collinear) input
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        return np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
    return pts[hull.vertices]


def polygon_area(poly: np.ndarray) -> float:
    if len(poly) < 3:
        return 0.0
    x, y = poly[:, 0], poly[:, 1]
    return float(abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) / 2.0)


def clip_convex(subject: np.ndarray, clip: np.ndarray) -> np.ndarray:
    """The intersection of two convex counter-clockwise polygons (Sutherland–Hodgman)."""
    out = [tuple(p) for p in subject]
    n = len(clip)
    for k in range(n):
        if not out:
            break
        a, b = clip[k], clip[(k + 1) % n]
        edge = b - a

        def inside(p: tuple[float, float], a: np.ndarray = a, edge: np.ndarray = edge) -> bool:
            return edge[0] * (p[1] - a[1]) - edge[1] * (p[0] - a[0]) >= -1e-12

        def cross_point(p: tuple[float, float], q: tuple[float, float],
                        a: np.ndarray = a, edge: np.ndarray = edge) -> tuple[float, float]:
            d = (q[0] - p[0], q[1] - p[1])
            denom = edge[0] * d[1] - edge[1] * d[0]
            if abs(denom) < 1e-15:
                return q
            t = (edge[0] * (a[1] - p[1]) - edge[1] * (a[0] - p[0])) / denom
            return (p[0] + t * d[0], p[1] + t * d[1])

        inp, out = out, []
        for i, cur in enumerate(inp):
            prev = inp[i - 1]
            if inside(cur):
                if not inside(prev):
                    out.append(cross_point(prev, cur))
                out.append(cur)
            elif inside(prev):
                out.append(cross_point(prev, cur))
    return np.asarray(out, dtype=float).reshape(-1, 2)


def overlap_m2(a: np.ndarray, b: np.ndarray) -> float:
    return polygon_area(clip_convex(a, b))


def shrink(poly: np.ndarray, by_m: float) -> np.ndarray:
    """``poly`` pulled toward its centroid so that its narrowest width loses ``2 by_m``."""
    centre = poly.mean(axis=0)
    edges = np.roll(poly, -1, axis=0) - poly
    lengths = np.linalg.norm(edges, axis=1)
    keep = lengths > 1e-12
    if not keep.any():
        return poly
    rel = centre - poly[keep]
    # distance from the centroid to each edge's line: the inscribed half width
    radius = float(np.min(np.abs(edges[keep, 0] * rel[:, 1] - edges[keep, 1] * rel[:, 0])
                          / lengths[keep]))
    scale = max(0.0, 1.0 - by_m / radius) if radius > 0 else 0.0
    return centre + (poly - centre) * scale


def relations_from_geometry(
    objects: Iterable[SceneObject],
    supports: Sequence[Support] = (),
    *,
    contact_gap_m: float = CONTACT_GAP_M,
    wall_m: float = WALL_M,
) -> dict[str, Relation]:
    """Every object's ``("in", c)``, ``("on", y)`` or ``None`` from boxes alone."""
    boxes = [Box.of(o) for o in objects]
    rims = {b.id: shrink(b.footprint, wall_m) for b in boxes if b.is_container}
    inside = {box.id: _inside(box, boxes, rims) for box in boxes}
    out: dict[str, Relation] = {}
    for box in boxes:
        # nothing rests on what it holds: a cup is not "on" the bead lying in it
        contents = {k for k, rel in inside.items() if rel == ("in", box.id)}
        others = [b for b in boxes if b.id not in contents]
        out[box.id] = inside[box.id] or _resting(box, others, supports, contact_gap_m)
    for box in boxes:
        hidden = _covered(box, boxes, out, contact_gap_m)
        if hidden is not None:
            out[box.id] = ("on", hidden)
    return out


def _covered(cover: Box, boxes: Sequence[Box], rel: Mapping[str, Relation], gap_m: float
             ) -> str | None:
    """The tallest object whose box lies inside ``cover``'s (an upturned lid over a block:
    solid boxes cannot nest, so ``cover`` is hollow and hides it), if any; ``cover`` then
    rests over it, so it is not clear."""
    if cover.is_container:
        return None  # what lies in an open container is in it, not under it
    best: tuple[float, str] | None = None
    for b in boxes:
        area = b.area_m2
        if b.id == cover.id or area <= 0.0 or area >= cover.area_m2 or rel.get(b.id) in (
                ("on", cover.id), ("in", cover.id)):
            continue
        if not (cover.bottom_m - gap_m <= b.bottom_m and b.top_m <= cover.top_m):
            continue
        if overlap_m2(b.footprint, cover.footprint) / area < IN_ENCLOSED:
            continue
        if best is None or b.top_m > best[0]:
            best = (b.top_m, b.id)
    return None if best is None else best[1]


def _inside(box: Box, boxes: Sequence[Box], rims: Mapping[str, np.ndarray]) -> Relation:
    area = box.area_m2
    best: tuple[float, str] | None = None
    for c in boxes:
        if c.id == box.id or c.id not in rims or area <= 0.0:
            continue
        if not (c.bottom_m - 0.005 <= box.bottom_m < c.top_m):
            continue
        if overlap_m2(box.footprint, rims[c.id]) / area < IN_ENCLOSED:
            continue
        if c.area_m2 <= area:
            continue  # a container holds only what is smaller than itself
        if best is None or c.area_m2 < best[0]:
            best = (c.area_m2, c.id)
    return ("in", best[1]) if best else None


def _resting(box: Box, boxes: Sequence[Box], supports: Sequence[Support], gap_m: float
             ) -> Relation:
    best: tuple[float, str] | None = None
    for other in boxes:
        if other.id == box.id or abs(box.bottom_m - other.top_m) > gap_m:
            continue
        if other.top_m >= box.top_m:
            continue  # what stands as high as this cannot carry it
        smaller = min(box.area_m2, other.area_m2)
        if smaller <= 0 or overlap_m2(box.footprint, other.footprint) / smaller < ON_OVERLAP:
            continue
        if best is None or other.top_m > best[0]:
            best = (other.top_m, other.id)
    if best is not None:
        return ("on", best[1])
    for sup in supports:
        top = sup.pose.pos_m[2]
        half = np.asarray(sup.size_m[:2]) / 2.0
        centre = np.asarray(sup.pose.pos_m[:2])
        inside_xy = np.all(np.abs(box.footprint.mean(axis=0) - centre) <= half)
        if inside_xy and abs(box.bottom_m - top) <= gap_m:
            return ("on", sup.id)
    return None


def scene_relations(scene: SceneGraph) -> dict[str, Relation]:
    """The relations a scene graph's boxes imply (ignoring the relations it stores)."""
    return relations_from_geometry(scene.objects(), scene.supports())
