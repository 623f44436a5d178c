"""Planar geometry shared by every stage: poses, oriented boxes, polygons, segments and rays.

Everything is in metres and radians. Functions are pure and vectorised with numpy where a
stage calls them in a hot loop (ray casting for the LiDAR, footprint corners for the planner
and the collision checks of the closed loop); exact set operations on arbitrary polygons go
through shapely, which is imported lazily so that the command line starts fast.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:  # pragma: no cover
    from shapely.geometry import Polygon as ShapelyPolygon

FloatArray = NDArray[np.float64]

TWO_PI = 2.0 * math.pi


def wrap_angle(angle: ArrayLike) -> Any:
    """Wrap an angle (or an array of angles) to [-pi, pi)."""
    if type(angle) is float:
        # The same three operations in Python floats: ``%`` is numpy's remainder (fmod, then
        # the divisor's sign), so the bits are those of the array path, ~10x sooner
        # (tests/test_geometry.py compares them).
        return (angle + math.pi) % TWO_PI - math.pi
    a = np.asarray(angle, dtype=float)
    wrapped = (a + math.pi) % TWO_PI - math.pi
    if wrapped.ndim == 0:
        return float(wrapped)
    return wrapped


def readonly(array: ArrayLike, dtype: Any = float) -> FloatArray:
    """A read-only float copy of ``array``: values passed between stages are never mutated."""
    out = np.array(array, dtype=dtype, copy=True)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, slots=True)
class Pose:
    """A planar pose: position (x, y) in metres and heading yaw in radians (from +x, CCW)."""

    x: float
    y: float
    yaw: float

    def as_array(self) -> FloatArray:
        return np.array([self.x, self.y, self.yaw], dtype=float)

    @property
    def xy(self) -> tuple[float, float]:
        return (self.x, self.y)

    def distance_to(self, other: Pose) -> float:
        return math.hypot(other.x - self.x, other.y - self.y)

    def transform_points(self, local: ArrayLike) -> FloatArray:
        """Map points from this pose's frame (x forward, y left) into the world frame."""
        p = np.asarray(local, dtype=float).reshape(-1, 2)
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        out = np.empty_like(p)
        out[:, 0] = self.x + c * p[:, 0] - s * p[:, 1]
        out[:, 1] = self.y + s * p[:, 0] + c * p[:, 1]
        return out

    def to_local(self, points: ArrayLike) -> FloatArray:
        """Map world points into this pose's frame."""
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        dx, dy = p[:, 0] - self.x, p[:, 1] - self.y
        return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=1)


def rectangle_corners(
    cx: ArrayLike, cy: ArrayLike, length: float, width: float, yaw: ArrayLike
) -> FloatArray:
    """Corners of centred rectangles, counter-clockwise from rear-right.

    Scalars give a (4, 2) array; arrays of N centres give (N, 4, 2).
    """
    if type(cx) is float and type(cy) is float and type(yaw) is float:
        return _rectangle_corners_scalar(cx, cy, length, width, yaw)
    cx_a, cy_a, yaw_a = np.broadcast_arrays(
        np.asarray(cx, float), np.asarray(cy, float), np.asarray(yaw, float)
    )
    hl, hw = 0.5 * length, 0.5 * width
    local = np.array([[-hl, -hw], [hl, -hw], [hl, hw], [-hl, hw]])
    c, s = np.cos(yaw_a)[..., None], np.sin(yaw_a)[..., None]
    x = cx_a[..., None] + c * local[:, 0] - s * local[:, 1]
    y = cy_a[..., None] + s * local[:, 0] + c * local[:, 1]
    return np.stack([x, y], axis=-1)


def _rectangle_corners_scalar(cx: float, cy: float, length: float, width: float, yaw: float
                              ) -> FloatArray:
    """rectangle_corners for one rectangle in Python floats: the array path's operations in
    its order (numpy's cos and sin of a float are the C library's, as math's), the same bits
    (tests/test_geometry.py), without a dozen small-array operations."""
    hl, hw = 0.5 * length, 0.5 * width
    c, s = math.cos(yaw), math.sin(yaw)
    out = np.empty((4, 2))
    for k, (lx, ly) in enumerate(((-hl, -hw), (hl, -hw), (hl, hw), (-hl, hw))):
        out[k, 0] = cx + c * lx - s * ly
        out[k, 1] = cy + s * lx + c * ly
    return out


def footprint_corners(
    x: ArrayLike,
    y: ArrayLike,
    yaw: ArrayLike,
    length: float,
    width: float,
    rear_overhang: float,
    margin: float = 0.0,
) -> FloatArray:
    """Corners of the vehicle footprint for rear-axle poses (interface: ``rear_overhang``).

    The footprint is the ``length`` x ``width`` rectangle whose rear edge lies ``rear_overhang``
    behind the rear axle, grown by ``margin`` on every side. Scalars give (4, 2), arrays (N, 4, 2).
    """
    if type(x) is float and type(y) is float and type(yaw) is float:
        shift = 0.5 * length - rear_overhang
        return _rectangle_corners_scalar(x + shift * math.cos(yaw), y + shift * math.sin(yaw),
                                         length + 2 * margin, width + 2 * margin, yaw)
    x_a, y_a, yaw_a = np.broadcast_arrays(
        np.asarray(x, float), np.asarray(y, float), np.asarray(yaw, float)
    )
    shift = 0.5 * length - rear_overhang  # rear axle -> footprint centre, along the heading
    cx = x_a + shift * np.cos(yaw_a)
    cy = y_a + shift * np.sin(yaw_a)
    return rectangle_corners(cx, cy, length + 2 * margin, width + 2 * margin, yaw_a)


@dataclass(frozen=True, slots=True)
class OrientedBox:
    """A rectangle with centre (x, y), ``length`` along ``yaw`` and ``width`` across it."""

    center: tuple[float, float]
    length: float
    width: float
    yaw: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", (float(self.center[0]), float(self.center[1])))
        if not (self.length >= 0 and self.width >= 0):
            raise ValueError("box length and width must be >= 0")

    def corners(self) -> FloatArray:
        """The four vertices (4, 2), counter-clockwise from rear-right (eq. 4 of the paper)."""
        # Scalar arithmetic: this is called for every box in every step of the closed loop,
        # where numpy's broadcasting set-up would cost more than the work.
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        hl, hw = 0.5 * self.length, 0.5 * self.width
        cx, cy = self.center
        ax, ay = c * hl, s * hl  # half length along the heading
        bx, by = -s * hw, c * hw  # half width to the left
        return np.array([
            [cx - ax - bx, cy - ay - by],
            [cx + ax - bx, cy + ay - by],
            [cx + ax + bx, cy + ay + by],
            [cx - ax + bx, cy - ay + by],
        ])

    @property
    def area(self) -> float:
        return self.length * self.width

    def contains(self, points: ArrayLike, tol: float = 1e-9) -> NDArray[np.bool_]:
        """Whether each point lies inside or on the box (within ``tol`` metres)."""
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        dx, dy = p[:, 0] - self.center[0], p[:, 1] - self.center[1]
        u = c * dx + s * dy
        v = -s * dx + c * dy
        return (np.abs(u) <= 0.5 * self.length + tol) & (np.abs(v) <= 0.5 * self.width + tol)

    def to_shapely(self) -> ShapelyPolygon:
        from shapely.geometry import Polygon

        return Polygon(self.corners())


def box_outline(box: OrientedBox, spacing_m: float = 0.25) -> FloatArray:
    """Points along a box's outline at most ``spacing_m`` apart, its corners included."""
    corners = box.corners()
    nxt = np.roll(corners, -1, axis=0)
    parts = [corners]
    for a, b in zip(corners, nxt, strict=True):
        n = math.ceil(float(np.hypot(*(b - a))) / spacing_m)
        if n > 1:
            f = np.linspace(0.0, 1.0, n, endpoint=False)[1:, None]
            parts.append(a + f * (b - a))
    return np.concatenate(parts, axis=0)


def polygon_signed_area(points: ArrayLike) -> float:
    """Shoelace area: positive for counter-clockwise vertex order."""
    p = np.asarray(points, dtype=float)
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def polygon_edges(points: ArrayLike) -> FloatArray:
    """The closed polygon's edges as an (N, 2, 2) array of segments."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    return np.stack([p, np.roll(p, -1, axis=0)], axis=1)


def polyline_segments(points: ArrayLike) -> FloatArray:
    """An open polyline's segments as an (N-1, 2, 2) array."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    return np.stack([p[:-1], p[1:]], axis=1)


def segments_of(
    polygons: Iterable[ArrayLike] = (), polylines: Iterable[ArrayLike] = ()
) -> FloatArray:
    """All edges of closed polygons and open polylines stacked into one (M, 2, 2) array."""
    parts = [polygon_edges(p) for p in polygons] + [polyline_segments(p) for p in polylines]
    parts = [p for p in parts if len(p)]
    if not parts:
        return np.zeros((0, 2, 2))
    return np.concatenate(parts, axis=0)


def ray_cast(
    origin: ArrayLike, angles: ArrayLike, segments: ArrayLike, max_range: float = math.inf
) -> FloatArray:
    """Distance along each ray from ``origin`` to the nearest segment it hits.

    ``angles`` (N,) are world headings of the rays, ``segments`` (M, 2, 2). Returns (N,)
    distances, ``inf`` where a ray hits nothing within ``max_range``. All N x M ray/segment
    pairs are solved at once (2x2 linear systems in closed form).
    """
    ang = np.asarray(angles, dtype=float).reshape(-1)
    seg = np.asarray(segments, dtype=float).reshape(-1, 2, 2)
    out = np.full(ang.shape, math.inf)
    if seg.shape[0] == 0 or ang.shape[0] == 0:
        return out
    ox, oy = float(np.asarray(origin)[0]), float(np.asarray(origin)[1])
    dx, dy = np.cos(ang)[:, None], np.sin(ang)[:, None]  # (N, 1)
    ax, ay = seg[:, 0, 0] - ox, seg[:, 0, 1] - oy  # (M,)
    ex, ey = seg[:, 1, 0] - seg[:, 0, 0], seg[:, 1, 1] - seg[:, 0, 1]
    # Solve o + t*d = a + u*e  ->  t*d - u*e = a; Cramer's rule with denom = cross(e, d).
    denom = ex * dy - ey * dx  # (N, M)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (ex * ay - ey * ax) / denom
        u = (dx * ay - dy * ax) / denom
    valid = (np.abs(denom) > 1e-12) & (t >= 0.0) & (u >= -1e-12) & (u <= 1.0 + 1e-12)
    t = np.where(valid, t, math.inf)
    best = t.min(axis=1)
    best[best > max_range] = math.inf
    return best


def point_segment_distance(points: ArrayLike, segments: ArrayLike) -> FloatArray:
    """Distance of every point (N, 2) to every segment (M, 2, 2): an (N, M) array."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    s = np.asarray(segments, dtype=float).reshape(-1, 2, 2)
    a = s[:, 0]  # (M, 2)
    e = s[:, 1] - a
    ee = np.einsum("ij,ij->i", e, e)
    ee = np.where(ee > 0, ee, 1.0)
    w = p[:, None, :] - a[None, :, :]  # (N, M, 2)
    t = np.clip(np.einsum("nmj,mj->nm", w, e) / ee, 0.0, 1.0)
    closest = a[None] + t[..., None] * e[None]
    return np.asarray(np.linalg.norm(p[:, None, :] - closest, axis=-1))


def points_min_distance(points: ArrayLike, segments: ArrayLike) -> FloatArray:
    """For each point, the distance to the nearest of ``segments`` (``inf`` if there are none)."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    s = np.asarray(segments, dtype=float).reshape(-1, 2, 2)
    if s.shape[0] == 0:
        return np.full(p.shape[0], math.inf)
    return np.asarray(point_segment_distance(p, s).min(axis=1))


def points_in_polygon(points: ArrayLike, polygon: ArrayLike) -> NDArray[np.bool_]:
    """Even-odd rule point-in-polygon test, vectorised over points (boundary may go either way)."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    v = np.asarray(polygon, dtype=float).reshape(-1, 2)
    x, y = p[:, 0:1], p[:, 1:2]
    x1, y1 = v[:, 0], v[:, 1]
    x2, y2 = np.roll(x1, -1), np.roll(y1, -1)
    straddle = (y1 > y) != (y2 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xi = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
    crossings = straddle & (x < xi)
    return np.asarray(np.count_nonzero(crossings, axis=1) % 2 == 1)


def segments_intersect(a: ArrayLike, b: ArrayLike) -> NDArray[np.bool_]:
    """Whether each segment of ``a`` (N, 2, 2) touches each of ``b`` (M, 2, 2): (N, M)."""
    s1 = np.asarray(a, dtype=float).reshape(-1, 2, 2)
    s2 = np.asarray(b, dtype=float).reshape(-1, 2, 2)
    p, r = s1[:, None, 0], (s1[:, 1] - s1[:, 0])[:, None]
    q, s = s2[None, :, 0], (s2[:, 1] - s2[:, 0])[None]

    def cross(u: FloatArray, v: FloatArray) -> FloatArray:
        return np.asarray(u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0])

    eps = 1e-12
    # Degenerate inputs (near-zero or huge coordinates) may divide by ~0 or overflow; those
    # pairs are decided by the masks below, so the floating-point warnings are noise.
    with np.errstate(divide="ignore", invalid="ignore", over="ignore", under="ignore"):
        rxs = cross(r, s)
        qp = q - p
        qpxr = cross(qp, r)
        t = cross(qp, s) / rxs
        u = qpxr / rxs
        proper = (np.abs(rxs) > eps) & (t >= -eps) & (t <= 1 + eps) & (u >= -eps) \
            & (u <= 1 + eps)
        # Collinear overlapping segments.
        collinear = (np.abs(rxs) <= eps) & (np.abs(qpxr) <= eps)
        rr = np.einsum("...j,...j->...", r, r)
        rr = np.where(rr > 0, rr, 1.0)
        t0 = np.einsum("...j,...j->...", qp, r) / rr
        t1 = t0 + np.einsum("...j,...j->...", s, r) / rr
        overlap = collinear & (np.maximum(t0, t1) >= -eps) & (np.minimum(t0, t1) <= 1 + eps)
    return np.asarray(proper | overlap)


def convex_polygons_intersect(a: ArrayLike, b: ArrayLike) -> bool:
    """Separating-axis test for two convex polygons (touching counts as intersecting)."""
    pa = np.asarray(a, dtype=float).reshape(-1, 2)
    pb = np.asarray(b, dtype=float).reshape(-1, 2)
    for poly in (pa, pb):
        edges = np.roll(poly, -1, axis=0) - poly
        normals = np.stack([-edges[:, 1], edges[:, 0]], axis=1)
        proj_a = pa @ normals.T
        proj_b = pb @ normals.T
        if np.any(proj_a.max(axis=0) < proj_b.min(axis=0) - 1e-12) or np.any(
            proj_b.max(axis=0) < proj_a.min(axis=0) - 1e-12
        ):
            return False
    return True


def convex_polygons_intersect_many(a: ArrayLike, b: ArrayLike) -> NDArray[np.bool_]:
    """(K, M) :func:`convex_polygons_intersect` of every polygon of ``a`` (K, n, 2) with every
    polygon of ``b`` (M, m, 2), vectorised: the same separating-axis test (each polygon's edge
    normals, touching counts as intersecting, the same 1e-12 slack)."""
    pa = np.asarray(a, dtype=float)
    pb = np.asarray(b, dtype=float)
    if len(pa) == 0 or len(pb) == 0:
        return np.zeros((len(pa), len(pb)), dtype=bool)
    return ~(_separated_by_normals(pa, pb) | _separated_by_normals(pb, pa).T)


def _separated_by_normals(p: FloatArray, q: FloatArray) -> NDArray[np.bool_]:
    """(P, Q) whether an edge normal of polygon i of ``p`` (P, n, 2) separates it from
    polygon j of ``q`` (Q, m, 2)."""
    edges = np.concatenate([p[:, 1:], p[:, :1]], axis=1) - p
    normals = edges[..., ::-1] * np.array([-1.0, 1.0])  # (-ey, ex)
    own = np.matmul(normals, p.transpose(0, 2, 1))  # (P, axis, vertex)
    other = np.matmul(normals.reshape(-1, 2), q.reshape(-1, 2).T).reshape(
        p.shape[0], p.shape[1], q.shape[0], q.shape[1])  # (P, axis, Q, vertex)
    own_lo, own_hi = own.min(axis=2)[..., None], own.max(axis=2)[..., None]
    apart = (own_hi < other.min(axis=3) - 1e-12) | (other.max(axis=3) < own_lo - 1e-12)
    return np.asarray(apart.any(axis=1))


def polygon_distance(a: ArrayLike, b: ArrayLike) -> float:
    """Euclidean distance between two closed polygons (0 when they touch or overlap)."""
    pa = np.asarray(a, dtype=float).reshape(-1, 2)
    pb = np.asarray(b, dtype=float).reshape(-1, 2)
    ea, eb = polygon_edges(pa), polygon_edges(pb)
    if segments_intersect(ea, eb).any():
        return 0.0
    if points_in_polygon(pa[:1], pb)[0] or points_in_polygon(pb[:1], pa)[0]:
        return 0.0
    return float(min(points_min_distance(pa, eb).min(), points_min_distance(pb, ea).min()))


def polygon_polyline_distance(polygon: ArrayLike, polyline: ArrayLike) -> float:
    """Distance between a closed polygon and an open polyline (0 when they touch or cross)."""
    pa = np.asarray(polygon, dtype=float).reshape(-1, 2)
    pl = np.asarray(polyline, dtype=float).reshape(-1, 2)
    ea, sl = polygon_edges(pa), polyline_segments(pl)
    if len(sl) == 0:
        return float(points_min_distance(pl, ea).min()) if not points_in_polygon(pl, pa)[0] else 0.0
    if segments_intersect(ea, sl).any() or points_in_polygon(pl[:1], pa)[0]:
        return 0.0
    return float(min(points_min_distance(pa, sl).min(), points_min_distance(pl, ea).min()))


def polyline_length(points: ArrayLike) -> float:
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(p) < 2:
        return 0.0
    return float(np.sum(np.hypot(*np.diff(p, axis=0).T)))


def as_points(value: Sequence[Sequence[float]] | ArrayLike) -> FloatArray:
    """Coerce to a read-only (N, 2) float array."""
    arr = np.asarray(value, dtype=float).reshape(-1, 2)
    return readonly(arr)
