"""Compiled core of :meth:`TrackPath.project <hybrid_planner.control.path.TrackPath.project>`
(numba, cached on disk): the windowed foot-point search, called several times a step by the
closed loop (locating the ego, Stanley on the front-axle path, the velocity planner). In numpy
it is ~20 small array operations (~60-100 us a call); here one loop over the path's segments
(~2 us). The arithmetic is numpy's term by term (no fused multiply-add: numba compiles
without fast-math; ``hypot`` from the C library, as numpy's), so the answers are the same
bit for bit (tests/test_project_kernel.py). Plain Python when numba is missing.
"""

from __future__ import annotations

import math

import numpy as np

from hybrid_planner.planning._compile import _jit, np_max, np_min


@_jit
def project_window(points: np.ndarray, s: np.ndarray, seg_dir: np.ndarray,
                   seg_len: np.ndarray, length: float, x: float, y: float, lo_s: float,
                   hi_s: float, lo_start: float, slack: float, extend: bool
                   ) -> tuple[int, float, float, float, float]:
    """(segment, t along it, foot x, foot y, distance) of the foot point of (x, y) on the
    segments whose arc-length range meets [lo_s, hi_s]. ``lo_start`` is where the first
    segment's search starts when ``extend`` (-inf without a hint)."""
    n_seg = seg_len.shape[0]
    idx = np.empty(n_seg, dtype=np.int64)
    m = 0
    for i in range(n_seg):
        if s[i + 1] >= lo_s and s[i] <= hi_s:
            idx[m] = i
            m += 1
    if m == 0:  # the window lies wholly beyond an end: the end segment that is nearer
        idx[0] = n_seg - 1 if lo_s > length else 0
        m = 1
    ts = np.empty(m)
    fxs = np.empty(m)
    fys = np.empty(m)
    dist = np.empty(m)
    d_min = np.inf
    for k in range(m):
        i = idx[k]
        ax, ay = points[i, 0], points[i, 1]
        dx, dy = seg_dir[i, 0], seg_dir[i, 1]
        t = (x - ax) * dx + (y - ay) * dy
        t_lo = max(lo_s - s[i], 0.0)
        t_hi = min(hi_s - s[i], seg_len[i])
        if extend:
            if i == 0:
                t_lo = lo_start
            if i == n_seg - 1 and hi_s >= length:
                t_hi = np.inf
        else:
            t_lo = min(t_lo, t_hi)
        t = min(max(t, t_lo), max(t_lo, t_hi))
        fx = ax + t * dx
        fy = ay + t * dy
        ts[k], fxs[k], fys[k] = t, fx, fy
        dist[k] = math.hypot(x - fx, y - fy)
        d_min = min(d_min, dist[k])
    limit = d_min + slack
    k = 0
    while k < m and not dist[k] <= limit:
        k += 1
    if k == m:  # (only with NaN input) as numpy's argmax of an all-False mask
        k = 0
    # Follow the chosen pass to its own closest point.
    while k + 1 < m and dist[k + 1] < dist[k] - 1e-12:
        k += 1
    return idx[k], ts[k], fxs[k], fys[k], dist[k]


@_jit
def _window_segments(s: np.ndarray, s_min: float, s_max: float) -> np.ndarray:
    """Indices of the segments whose arc-length range meets [s_min, s_max], in order."""
    n_seg = s.shape[0] - 1
    idx = np.empty(n_seg, dtype=np.int64)
    m = 0
    for i in range(n_seg):
        if s[i + 1] >= s_min and s[i] <= s_max:
            idx[m] = i
            m += 1
    return idx[:m]


@_jit
def project_points_window(points: np.ndarray, s: np.ndarray, seg_dir: np.ndarray,
                          seg_len: np.ndarray, p: np.ndarray, s_min: float, s_max: float
                          ) -> tuple[np.ndarray, np.ndarray]:
    """(s, distance) of the foot point of each row of ``p`` (K, 2) on the segments meeting
    [s_min, s_max], clamped to that range (no extension): the nearest one, the first of equal
    ones (numpy's argmin). NaN / inf when no segment is in range."""
    k = p.shape[0]
    out_s = np.full(k, np.nan)
    out_d = np.full(k, np.inf)
    idx = _window_segments(s, s_min, s_max)
    m = idx.shape[0]
    if k == 0 or m == 0 or s_max < s_min:
        return out_s, out_d
    t_lo = np.empty(m)
    t_hi = np.empty(m)
    box = np.empty((m, 4))  # each segment's bounding box: no foot point on it lies outside
    for j in range(m):
        i = idx[j]
        t_lo[j] = np_max(s_min - s[i], 0.0)
        t_hi[j] = np_min(s_max - s[i], seg_len[i])
        box[j, 0] = min(points[i, 0], points[i + 1, 0])
        box[j, 1] = min(points[i, 1], points[i + 1, 1])
        box[j, 2] = max(points[i, 0], points[i + 1, 0])
        box[j, 3] = max(points[i, 1], points[i + 1, 1])
    lb = np.empty(m)
    for q in range(k):
        px, py = p[q, 0], p[q, 1]
        # Squared distance to each box: a lower bound of the distance to the segment. The
        # segment of the smallest bound gives an upper bound of the answer; segments whose
        # bound exceeds it by more than the margin cannot hold the nearest foot point (nor
        # one as near), so they are skipped and the answer is the full search's, bit for bit.
        j_lb = 0
        for j in range(m):
            ex = max(box[j, 0] - px, 0.0, px - box[j, 2])
            ey = max(box[j, 1] - py, 0.0, py - box[j, 3])
            lb[j] = ex * ex + ey * ey
            if lb[j] < lb[j_lb]:
                j_lb = j
        bound = _foot(points, seg_dir, idx[j_lb], t_lo[j_lb], t_hi[j_lb], px, py)[1]
        cut = (bound + 1e-6) * (bound + 1e-6)
        if not cut < np.inf:  # NaN or inf: no skipping
            cut = np.inf
        best_d = np.inf
        best_s = np.nan
        first = True
        for j in range(m):
            if lb[j] > cut:
                continue
            i = idx[j]
            t, d = _foot(points, seg_dir, i, t_lo[j], t_hi[j], px, py)
            # argmin: the first minimum; a NaN is the minimum at once
            if first or (best_d == best_d and (d < best_d or d != d)):
                best_d = d
                best_s = s[i] + t
                first = False
        out_s[q] = best_s
        out_d[q] = best_d
    return out_s, out_d


@_jit
def _foot(points: np.ndarray, seg_dir: np.ndarray, i: int, t_lo: float, t_hi: float,
          px: float, py: float) -> tuple[float, float]:
    """(t, distance) of the foot point of (px, py) on segment i clamped to [t_lo, t_hi]."""
    dx, dy = seg_dir[i, 0], seg_dir[i, 1]
    ax, ay = points[i, 0], points[i, 1]
    t = (px - ax) * dx + (py - ay) * dy
    t = np_min(np_max(t, t_lo), t_hi)
    fx = ax + t * dx
    fy = ay + t * dy
    return t, math.hypot(px - fx, py - fy)


@_jit
def first_contact_window(points: np.ndarray, s: np.ndarray, seg_dir: np.ndarray,
                         seg_len: np.ndarray, p: np.ndarray, r: float, s_min: float,
                         s_max: float) -> np.ndarray:
    """Per row of ``p`` (K, 2): the smallest arc length in [s_min, s_max] of a foot point on
    the path within ``r`` of it (inf where none), as TrackPath.first_contact describes."""
    k = p.shape[0]
    out = np.full(k, np.inf)
    idx = _window_segments(s, s_min, s_max)
    m = idx.shape[0]
    if k == 0 or m == 0 or s_max < s_min:
        return out
    # the window's bounding box grown by r (the numpy original's prefilter, same bounds)
    x0, y0 = np.inf, np.inf
    x1, y1 = -np.inf, -np.inf
    for j in range(m):
        i = idx[j]
        for e in (i, i + 1):
            x0 = np_min(x0, points[e, 0])
            y0 = np_min(y0, points[e, 1])
            x1 = np_max(x1, points[e, 0])
            y1 = np_max(y1, points[e, 1])
    x0 -= r
    y0 -= r
    x1 += r
    y1 += r
    t_lo = np.empty(m)
    t_hi = np.empty(m)
    for j in range(m):
        i = idx[j]
        t_lo[j] = np_max(s_min - s[i], 0.0)
        t_hi[j] = np_min(s_max - s[i], seg_len[i])
    rr = r * r
    for q in range(k):
        px, py = p[q, 0], p[q, 1]
        if not (px >= x0 and px <= x1 and py >= y0 and py <= y1):
            continue
        best = np.inf
        for j in range(m):
            i = idx[j]
            dx, dy = seg_dir[i, 0], seg_dir[i, 1]
            wx = px - points[i, 0]
            wy = py - points[i, 1]
            along = wx * dx + wy * dy
            t = np_min(np_max(along, t_lo[j]), t_hi[j])
            ex = wx - t * dx
            ey = wy - t * dy
            if not ex * ex + ey * ey <= rr:
                continue
            # clamped at the window's start: behind s_min; at its end: beyond s_max
            if along < t_lo[j] - 1e-9 and s[i] < s_min:
                continue
            if along > t_hi[j] + 1e-9 and s[i + 1] > s_max:
                continue
            hit = s[i] + t
            if hit < best:
                best = hit
        out[q] = best
    return out


@_jit
def outline_points(corners: np.ndarray, spacing: float) -> np.ndarray:
    """geometry.box_outline of a box's corners (K, 2): the corners, then for every edge
    a -> b (the last back to the first) cut into n = ceil(|b - a| / spacing) pieces the points
    a + f (b - a) at f = i * (1 / n), i = 1 .. n - 1 (numpy's linspace without its end)."""
    k = corners.shape[0]
    counts = np.empty(k, dtype=np.int64)
    total = k
    for e in range(k):
        f = e + 1 if e + 1 < k else 0
        dx = corners[f, 0] - corners[e, 0]
        dy = corners[f, 1] - corners[e, 1]
        n = math.ceil(math.hypot(dx, dy) / spacing)
        counts[e] = n
        if n > 1:
            total += n - 1
    out = np.empty((total, 2))
    for e in range(k):
        out[e, 0] = corners[e, 0]
        out[e, 1] = corners[e, 1]
    q = k
    for e in range(k):
        n = counts[e]
        if n <= 1:
            continue
        f = e + 1 if e + 1 < k else 0
        ax, ay = corners[e, 0], corners[e, 1]
        dx = corners[f, 0] - ax
        dy = corners[f, 1] - ay
        step = 1.0 / n
        for i in range(1, n):
            t = i * step + 0.0
            out[q, 0] = ax + t * dx
            out[q, 1] = ay + t * dy
            q += 1
    return out


@_jit
def curvature_speed(ss: np.ndarray, kk: np.ndarray, max_lateral_accel: float,
                    min_curve_speed: float, s_front: float, two_decel: float) -> float:
    """velocity._curvature_limit's numpy on the arc lengths ``ss`` and |curvature| ``kk``:
    min over the vertices of sqrt(max(sqrt(a / max(k, 1e-12)), v_min)^2
    + two_decel * max(s - s_front, 0)), numpy's maximum and minimum (NaN propagates)."""
    best = np.inf
    for i in range(ss.shape[0]):
        v_bend = np_max(math.sqrt(max_lateral_accel / np_max(kk[i], 1e-12)), min_curve_speed)
        ahead = np_max(ss[i] - s_front, 0.0)
        v_now = math.sqrt(v_bend * v_bend + two_decel * ahead)
        if i == 0:
            best = v_now
        else:
            best = np_min(best, v_now)
    return best
