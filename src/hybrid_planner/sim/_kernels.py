"""Compiled inner loops (numba, cached on disk) of the closed loop's per-step geometry.

The danger check, the sensor speed limit and the last guard ask, many times a step, whether
points lie inside the ego's footprint at some of a few dozen poses. In numpy that is a full
(poses x points) matrix each time (~1 ms with the known map's ~1,500 points); here it is a
loop that stops at the first answer. The arithmetic is the numpy version's, term by term
(``u = c dx + s dy``, ``v = -s dx + c dy``, no fused multiply-add: numba compiles without
fast-math), and the cosines and sines come from numpy, so every answer is the same bit for
bit (tests/test_sim_kernels.py). Plain Python when numba is missing (same results, slower).
"""

from __future__ import annotations

import math

import numpy as np

from hybrid_planner.planning._compile import _jit, np_max, np_min


@_jit
def _hit(c: float, s: float, x: float, y: float, px: float, py: float, lo: float, hi: float,
         hw: float) -> bool:
    dx = px - x
    dy = py - y
    u = c * dx + s * dy
    v = -s * dx + c * dy
    return u >= lo and u <= hi and abs(v) <= hw


@_jit
def _gap(c: float, s: float, x: float, y: float, px: float, py: float, lo: float, hi: float,
         hw: float) -> float:
    """How far the point (px, py) lies outside the box [lo, hi] x [-hw, hw] at the pose (x, y)
    (cosine, sine c, s): danger.box_distance's max(lo - u, u - hi, |v| - hw), term by term
    with numpy's maximum (negative inside; NaN propagates)."""
    dx = px - x
    dy = py - y
    u = c * dx + s * dy
    v = -s * dx + c * dy
    return np_max(np_max(lo - u, u - hi), abs(v) - hw)


@_jit
def _closest_gap(poses: np.ndarray, c: np.ndarray, s: np.ndarray, px: float, py: float,
                 lo: float, hi: float, hw: float) -> float:
    """The least _gap of the point over the poses (numpy's minimum: NaN propagates)."""
    best = np.inf
    for i in range(poses.shape[0]):
        best = np_min(best, _gap(c[i], s[i], poses[i, 0], poses[i, 1], px, py, lo, hi, hw))
    return best


@_jit
def _near(poses: np.ndarray, points: np.ndarray, lo: float, hi: float, hw: float
          ) -> np.ndarray:
    """Indices of the points inside the poses' bounding box grown by the box's radius (a
    point farther from every pose than that cannot be inside; 1e-6 m of slack against
    rounding), in order."""
    r = np.sqrt(max(lo * lo, hi * hi) + hw * hw) + 1e-6
    x0, y0 = np.inf, np.inf
    x1, y1 = -np.inf, -np.inf
    for i in range(poses.shape[0]):
        x0 = min(x0, poses[i, 0])
        x1 = max(x1, poses[i, 0])
        y0 = min(y0, poses[i, 1])
        y1 = max(y1, poses[i, 1])
    x0 -= r
    y0 -= r
    x1 += r
    y1 += r
    keep = np.empty(points.shape[0], dtype=np.int64)
    n = 0
    for j in range(points.shape[0]):
        px, py = points[j, 0], points[j, 1]
        if px >= x0 and px <= x1 and py >= y0 and py <= y1:
            keep[n] = j
            n += 1
    return keep[:n]


@_jit
def inside_any_pose(poses: np.ndarray, c: np.ndarray, s: np.ndarray, points: np.ndarray,
                    lo: float, hi: float, hw: float) -> np.ndarray:
    """Per point: inside the box [lo, hi] x [-hw, hw] (pose frame) at any pose."""
    out = np.zeros(points.shape[0], dtype=np.bool_)
    for j in _near(poses, points, lo, hi, hw):
        px, py = points[j, 0], points[j, 1]
        for i in range(poses.shape[0]):
            if _hit(c[i], s[i], poses[i, 0], poses[i, 1], px, py, lo, hi, hw):
                out[j] = True
                break
    return out


@_jit
def first_pose_holding(poses: np.ndarray, c: np.ndarray, s: np.ndarray, points: np.ndarray,
                       lo: float, hi: float, hw: float) -> int:
    """Index of the first pose whose box holds a point; -1 when none does."""
    near = _near(poses, points, lo, hi, hw)
    for i in range(poses.shape[0]):
        x, y, ci, si = poses[i, 0], poses[i, 1], c[i], s[i]
        for j in near:
            if _hit(ci, si, x, y, points[j, 0], points[j, 1], lo, hi, hw):
                return i
    return -1



@_jit
def approached_mask(x0: float, y0: float, c0: float, s0: float, poses: np.ndarray,
                    c: np.ndarray, s: np.ndarray, points: np.ndarray, lo: float, hi: float,
                    hw: float, margin: float, tolerance: float) -> np.ndarray:
    """danger.approached: per point, False when it lies within ``margin`` of the box
    [lo, hi] x [-hw, hw] at the pose (x0, y0) (cosine, sine c0, s0) and no pose of ``poses``
    comes closer to it than that by more than ``tolerance``. The distance outside the box is
    danger.box_distance's, term by term (max(lo - u, u - hi, |v| - hw), numpy's maximum), and
    so is the minimum over the poses (NaN propagates)."""
    n = points.shape[0]
    keep = np.ones(n, dtype=np.bool_)
    if poses.shape[0] == 0:
        return keep
    for j in range(n):
        px, py = points[j, 0], points[j, 1]
        d_now = _gap(c0, s0, x0, y0, px, py, lo, hi, hw)
        if not d_now <= margin:
            continue
        keep[j] = _closest_gap(poses, c, s, px, py, lo, hi, hw) < d_now - tolerance
    return keep



@_jit
def l1_within(points: np.ndarray, x: float, y: float, reach: float) -> np.ndarray:
    """Per point (N, 2): ``|px - x| + |py - y| <= reach``, numpy's arithmetic."""
    out = np.empty(points.shape[0], dtype=np.bool_)
    for j in range(points.shape[0]):
        out[j] = abs(points[j, 0] - x) + abs(points[j, 1] - y) <= reach
    return out



@_jit
def straight_contact(x: float, y: float, yaw: float, c: float, s: float, direction: float,
                     distance: float, n: int, points: np.ndarray, lo: float, hi: float,
                     hw: float, tolerance: float) -> bool:
    """danger.contact_ahead after its checks, in one pass: the poses (x, y, yaw) + d (c, s)
    at d = direction * linspace(0, distance, n + 1) (numpy's linspace: i * (distance / n),
    the last exactly ``distance``), the points that approached_mask keeps at the first of
    them with margin 0, and whether one of those lies in the box [lo, hi] x [-hw, hw] at any
    pose. Points outside the poses' bounding box grown by the box's radius are skipped: they
    are outside every box, so kept and inside none (the answer is the same)."""
    m = n + 1
    poses = np.empty((m, 3))
    step = distance / n
    for i in range(m):
        f = distance if i == n else (i * step if step != 0.0 else (i / n) * distance) + 0.0
        d = direction * f
        poses[i, 0] = x + d * c
        poses[i, 1] = y + d * s
        poses[i, 2] = yaw
    cs = np.full(m, c)
    ss = np.full(m, s)
    near = _near(poses, points, lo, hi, hw)
    x0, y0 = poses[0, 0], poses[0, 1]
    for j in near:
        px, py = points[j, 0], points[j, 1]
        d_now = _gap(c, s, x0, y0, px, py, lo, hi, hw)
        if d_now <= 0.0:
            best = _closest_gap(poses, cs, ss, px, py, lo, hi, hw)
            if not best < d_now - tolerance:
                continue  # beside the car where it is, and no closer ahead: range noise
        for i in range(m):
            if _hit(cs[i], ss[i], poses[i, 0], poses[i, 1], px, py, lo, hi, hw):
                return True
    return False


def warm_up() -> None:
    """Load the kernels of the loop's step (numba's disk cache; compiled on the very first
    run): these, the path projection's (control/_project_kernel.py), the LiDAR's
    (sensing/_kernels.py) and the traffic's (traffic/_kernels.py), with the argument types
    the loop passes."""
    from ..control.path import TrackPath
    from ..sensing.lidar import cast_rays
    from ..traffic._kernels import (
        agent_halfplanes,
        corridor_distances,
        preferred_many,
        static_halfplanes,
    )

    path = TrackPath(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]))
    path.project(0.5, 0.5, hint=0.0)
    path.project_points(np.zeros((1, 2)))
    path.first_contact(np.zeros((1, 2)), 1.0, 0.0, 1.0)
    from ..control._project_kernel import curvature_speed, outline_points

    outline_points(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]), 0.25)
    curvature_speed(np.zeros(2), np.ones(2), 1.0, 0.5, 0.0, 1.0)
    cast_rays((0.0, 0.0), 0.0, 0.1, 4, np.array([[[1.0, -1.0], [1.0, 1.0]]]), 10.0)
    corridor_distances(np.zeros((1, 2)), np.ones((1, 1, 2)), np.zeros((1, 2, 2)),
                       np.zeros((1, 1), dtype=np.bool_))
    two = np.ones(2)
    agent_halfplanes(np.eye(2), two, two, two, two, two, np.ones((2, 1)), two, two, 1, 12.0,
                     3.0, 0.05)
    preferred_many(np.zeros((1, 1, 2)), np.ones((1, 1, 2)), np.ones((1, 1)), np.zeros((1, 1)),
                   np.ones(1), np.ones((1, 2)), np.zeros((1, 2)), np.ones(1), np.ones(1), 0.1,
                   0.5, 2.0, 1.0, 1.0)
    poses = np.zeros((1, 3))
    one = np.ones(1)
    static_halfplanes(np.zeros((1, 2)), one, one, np.ones((1, 4, 2)), np.ones((1, 2, 2)),
                      one, one, 1.0, 1.0)
    pts = np.zeros((1, 2))
    inside_any_pose(poses, one, one, pts, -1.0, 1.0, 1.0)
    first_pose_holding(poses, one, one, pts, -1.0, 1.0, 1.0)
    approached_mask(0.0, 0.0, 1.0, 0.0, poses, one, one, pts, -1.0, 1.0, 1.0, 0.0,
                    0.0)
    box = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    footprint_contacts(box, box + 2.0, np.array([0, 4], dtype=np.int64))
    any_box_within(box, np.zeros((1, 4)), 0.0)
    within_of_segments(pts, np.zeros((1, 2, 2)), 0.1)
    l1_within(pts, 0.0, 0.0, 1.0)
    straight_contact(0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 2, pts, -1.0, 1.0, 1.0, 0.005)


# --- footprint against footprints (World.contact's vehicles) --------------------------------
# The numpy reference is geometry.segments_intersect, points_in_polygon and
# point_segment_distance on the footprints' edges, as World.contact used them; the formulas
# below are theirs term by term.
_EPS = 1e-12


@_jit
def _cross(ux: float, uy: float, vx: float, vy: float) -> float:
    return ux * vy - uy * vx


@_jit
def _touch(px: float, py: float, qx: float, qy: float, ax: float, ay: float, bx: float,
           by: float) -> bool:
    """segments_intersect of segment p-q (``a`` in the reference) and a-b (``b``)."""
    rx, ry = qx - px, qy - py
    sx, sy = bx - ax, by - ay
    rxs = _cross(rx, ry, sx, sy)
    qpx, qpy = ax - px, ay - py
    qpxr = _cross(qpx, qpy, rx, ry)
    if abs(rxs) > _EPS:
        t = _cross(qpx, qpy, sx, sy) / rxs
        u = qpxr / rxs
        if t >= -_EPS and t <= 1 + _EPS and u >= -_EPS and u <= 1 + _EPS:
            return True
    if abs(rxs) <= _EPS and abs(qpxr) <= _EPS:
        rr = rx * rx + ry * ry
        if not rr > 0:
            rr = 1.0
        t0 = (qpx * rx + qpy * ry) / rr
        t1 = t0 + (sx * rx + sy * ry) / rr
        if max(t0, t1) >= -_EPS and min(t0, t1) <= 1 + _EPS:
            return True
    return False


@_jit
def _point_segment(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    """point_segment_distance of one point and one segment."""
    ex, ey = bx - ax, by - ay
    ee = ex * ex + ey * ey
    if not ee > 0:
        ee = 1.0
    t = ((px - ax) * ex + (py - ay) * ey) / ee
    t = min(max(t, 0.0), 1.0)
    cx = ax + t * ex
    cy = ay + t * ey
    dx, dy = px - cx, py - cy
    return float(np.sqrt(dx * dx + dy * dy))


@_jit
def _in_polygon(x: float, y: float, poly: np.ndarray) -> bool:
    """points_in_polygon of one point (even-odd rule)."""
    n = poly.shape[0]
    count = 0
    for i in range(n):
        x1, y1 = poly[i, 0], poly[i, 1]
        j = i + 1 if i + 1 < n else 0
        x2, y2 = poly[j, 0], poly[j, 1]
        if (y1 > y) != (y2 > y):
            xi = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
            if x < xi:
                count += 1
    return count % 2 == 1


@_jit
def footprint_contacts(fp: np.ndarray, verts: np.ndarray, starts: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """For every edge of the polygons ``verts[starts[k]:starts[k + 1]]`` (closed, in order):
    whether it touches the polygon ``fp`` (crosses an edge, or its first vertex lies inside)
    and its distance to ``fp``'s outline (min of fp's corners to the edge and of the edge's
    ends to fp's edges)."""
    n_poly = starts.shape[0] - 1
    n_fp = fp.shape[0]
    total = starts[n_poly] - starts[0]
    hit = np.zeros(total, dtype=np.bool_)
    dist = np.empty(total)
    m = 0
    for k in range(n_poly):
        a0, a1 = starts[k], starts[k + 1]
        for i in range(a0, a1):
            j = i + 1 if i + 1 < a1 else a0
            ax, ay, bx, by = verts[i, 0], verts[i, 1], verts[j, 0], verts[j, 1]
            touched = False
            d_corner = np.inf
            for e in range(n_fp):
                f = e + 1 if e + 1 < n_fp else 0
                px, py, qx, qy = fp[e, 0], fp[e, 1], fp[f, 0], fp[f, 1]
                if not touched and _touch(px, py, qx, qy, ax, ay, bx, by):
                    touched = True
                d_corner = min(d_corner, _point_segment(px, py, ax, ay, bx, by))
            if not touched and _in_polygon(ax, ay, fp):
                touched = True
            d_end = np.inf
            for e in range(n_fp):
                f = e + 1 if e + 1 < n_fp else 0
                px, py, qx, qy = fp[e, 0], fp[e, 1], fp[f, 0], fp[f, 1]
                d_end = min(d_end, _point_segment(ax, ay, px, py, qx, qy),
                            _point_segment(bx, by, px, py, qx, qy))
            hit[m] = touched
            dist[m] = 0.0 if touched else min(d_corner, d_end)
            m += 1
    return hit, dist


@_jit
def any_box_within(fp: np.ndarray, boxes: np.ndarray, reach: float) -> bool:
    """Whether any box (K, 4) [xmin, ymin, xmax, ymax] comes within ``reach`` (m, plus
    1e-6 m against rounding) of the bounding box of the points ``fp`` (N, 2). A geometry
    inside a box that does not lies farther than ``reach`` from the points' hull."""
    x0, y0 = np.inf, np.inf
    x1, y1 = -np.inf, -np.inf
    for i in range(fp.shape[0]):
        x0 = min(x0, fp[i, 0])
        x1 = max(x1, fp[i, 0])
        y0 = min(y0, fp[i, 1])
        y1 = max(y1, fp[i, 1])
    r = reach + 1e-6
    for k in range(boxes.shape[0]):
        dx = max(boxes[k, 0] - x1, x0 - boxes[k, 2], 0.0)
        dy = max(boxes[k, 1] - y1, y0 - boxes[k, 3], 0.0)
        if not (dx > r or dy > r or dx * dx + dy * dy > r * r):
            return True
    return False


@_jit
def within_of_segments(points: np.ndarray, segs: np.ndarray, reach: float) -> np.ndarray:
    """Per point (K, 2): whether it lies within ``reach`` of one of ``segs`` (M, 2, 2), as
    ``geometry.points_min_distance(points, segs) <= reach`` decides it: the foot point by
    point_segment_distance's arithmetic (einsum order, clip to [0, 1]), the distance as
    numpy's norm (the square root of the sum of squares, not hypot), so the same points."""
    n, m = points.shape[0], segs.shape[0]
    out = np.zeros(n, dtype=np.bool_)
    for q in range(n):
        px, py = points[q, 0], points[q, 1]
        best = np.inf
        for j in range(m):
            ax, ay = segs[j, 0, 0], segs[j, 0, 1]
            ex, ey = segs[j, 1, 0] - ax, segs[j, 1, 1] - ay
            ee = 0.0 + ex * ex + ey * ey
            if not ee > 0:
                ee = 1.0
            t = (0.0 + (px - ax) * ex + (py - ay) * ey) / ee
            t = t if (t > 0.0 or t != t) else 0.0
            t = t if (t < 1.0 or t != t) else 1.0
            dx = px - (ax + t * ex)
            dy = py - (ay + t * ey)
            d = math.sqrt(dx * dx + dy * dy)
            if d < best or d != d:
                best = d
                if d != d:
                    break
        out[q] = best <= reach
    return out
