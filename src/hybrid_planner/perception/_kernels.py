"""Compiled inner loops (numba, cached on disk) of the L-shape fit and of detection.

The closeness score S_theta of a cluster of N points at T angles is an (N, T) array
expression in numpy; for the 10-100 points of one car its cost is array set-up, not
arithmetic. The loops here compute the same sums in the same order (sequentially over the
points, as numpy reduces along the first axis), so the scores are the same numbers. They
are plain Python when numba is missing (same results, much slower).
"""

from __future__ import annotations

import math

import numpy as np

from hybrid_planner.planning._compile import _jit


@_jit
def closeness_scores_kernel(points: np.ndarray,
                            thetas: np.ndarray) -> np.ndarray:  # pragma: no cover
    """S_theta for every angle (see ``lshape.closeness_scores``): points (N, 2), thetas (T,)."""
    return _scores_table(points, trig_table(thetas))


@_jit
def trig_table(thetas: np.ndarray) -> np.ndarray:  # pragma: no cover
    """cos and sin (2, T) of the angles, as ``closeness_scores_kernel`` computes them."""
    out = np.empty((2, thetas.shape[0]))
    for k in range(thetas.shape[0]):
        out[0, k] = math.cos(thetas[k])
        out[1, k] = math.sin(thetas[k])
    return out


@_jit
def _scores_table(points: np.ndarray, trig: np.ndarray) -> np.ndarray:  # pragma: no cover
    """``closeness_scores_kernel`` with the angles' cos and sin given (``trig_table``): the
    same numbers, in the same order."""
    n = points.shape[0]
    t_count = trig.shape[1]
    if n == 0:
        return np.zeros(t_count)
    out = np.empty(t_count)
    c1 = np.empty(n)
    c2 = np.empty(n)
    for k in range(t_count):
        c = trig[0, k]
        s = trig[1, k]
        a = points[0, 0] * c + points[0, 1] * s
        b = points[0, 1] * c - points[0, 0] * s
        c1[0] = a
        c2[0] = b
        lo1 = hi1 = a
        lo2 = hi2 = b
        for i in range(1, n):
            x = points[i, 0]
            y = points[i, 1]
            a = x * c + y * s
            b = y * c - x * s
            c1[i] = a
            c2[i] = b
            if a < lo1:
                lo1 = a
            if a > hi1:
                hi1 = a
            if b < lo2:
                lo2 = b
            if b > hi2:
                hi2 = b
        total = 0.0
        for i in range(n):
            d1 = min(c1[i] - lo1, hi1 - c1[i])
            d2 = min(c2[i] - lo2, hi2 - c2[i])
            total += min(d1, d2)
        out[k] = total
    return out


@_jit
def _refine_and_bounds(points: np.ndarray, coarse: np.ndarray, scores: np.ndarray,
                       offsets: np.ndarray) -> tuple[float, float, float, float, float
                                                     ]:  # pragma: no cover
    """The rest of the L-shape search once the coarse angles are scored: the best coarse
    angle, then (``offsets`` not empty) the best of theta + offsets, ties going to the offset
    nearest 0 and then to the first; theta and the points' bounds in its frame."""
    best = 0
    for k in range(1, coarse.shape[0]):
        if scores[k] < scores[best]:
            best = k
    theta = coarse[best]
    if offsets.shape[0] > 0:
        fine = theta + offsets
        fine_scores = closeness_scores_kernel(points, fine)
        pick = 0
        for k in range(1, fine.shape[0]):
            if fine_scores[k] < fine_scores[pick] or (
                    fine_scores[k] == fine_scores[pick]
                    and abs(fine[k] - theta) < abs(fine[pick] - theta)):
                pick = k
        theta = fine[pick]
    ct = math.cos(theta)
    st = math.sin(theta)
    lo1 = hi1 = lo2 = hi2 = 0.0
    for i in range(points.shape[0]):
        a = points[i, 0] * ct + points[i, 1] * st
        b = points[i, 1] * ct - points[i, 0] * st
        if i == 0 or a < lo1:
            lo1 = a
        if i == 0 or a > hi1:
            hi1 = a
        if i == 0 or b < lo2:
            lo2 = b
        if i == 0 or b > hi2:
            hi2 = b
    return theta, lo1, hi1, lo2, hi2


@_jit
def lshape_table(points: np.ndarray, coarse: np.ndarray, coarse_trig: np.ndarray,
                 offsets: np.ndarray) -> tuple[float, float, float, float, float
                                               ]:  # pragma: no cover
    """``lshape_kernel`` with the coarse angles' cos and sin given (``trig_table``)."""
    return _refine_and_bounds(points, coarse, _scores_table(points, coarse_trig), offsets)


@_jit
def lshape_kernel(points: np.ndarray, coarse: np.ndarray, offsets: np.ndarray
                  ) -> tuple[float, float, float, float, float]:  # pragma: no cover
    """The search of ``lshape.fit_lshape`` for centred, non-degenerate points (N, 2): the
    best coarse angle, then (``offsets`` not empty) the best of theta + offsets, ties going
    to the offset nearest 0 and then to the first; returns theta and c1min, c1max, c2min,
    c2max of the points in the frame of theta."""
    return _refine_and_bounds(points, coarse, closeness_scores_kernel(points, coarse),
                              offsets)


@_jit
def _line_fit(t: np.ndarray, c: np.ndarray, lo: int, hi: int, noise_m: float
              ) -> tuple[float, float, float]:  # pragma: no cover
    """Least-squares velocity (vx, vy) of the centres c[lo:hi] (K, 2) over the times
    t[lo:hi], and the standard error of its components (the residual scatter over both
    axes, at least ``noise_m``)."""
    n = hi - lo
    tm = 0.0
    mx = 0.0
    my = 0.0
    for i in range(lo, hi):
        tm += t[i]
        mx += c[i, 0]
        my += c[i, 1]
    tm /= n
    mx /= n
    my /= n
    stt = 0.0
    sx = 0.0
    sy = 0.0
    for i in range(lo, hi):
        d = t[i] - tm
        stt += d * d
        sx += d * (c[i, 0] - mx)
        sy += d * (c[i, 1] - my)
    vx = sx / stt
    vy = sy / stt
    rss = 0.0
    for i in range(lo, hi):
        d = t[i] - tm
        rx = c[i, 0] - mx - d * vx
        ry = c[i, 1] - my - d * vy
        rss += rx * rx + ry * ry
    dof = max(1, 2 * (n - 2))
    sigma = max(math.sqrt(rss / dof), noise_m)
    return vx, vy, sigma / math.sqrt(stt)


@_jit
def motion_statistic(t: np.ndarray, c: np.ndarray, moving_speed: float, noise_m: float
                     ) -> float:  # pragma: no cover
    """The motion test of ``tracking.Tracker`` on the measured centres c (K, 2) at times t
    (K,): straight-line fits over all of them and over each half; 0 unless the whole fit
    is faster than ``moving_speed`` and both halves move its way at least half that; else
    the fitted speed over its standard error."""
    n = t.shape[0]
    vx, vy, se = _line_fit(t, c, 0, n, noise_m)
    speed = math.hypot(vx, vy)
    half = n // 2
    v1x, v1y, _ = _line_fit(t, c, 0, half, noise_m)
    v2x, v2y, _ = _line_fit(t, c, half, n, noise_m)
    ux = vx / max(speed, 1e-12)
    uy = vy / max(speed, 1e-12)
    lo = 0.5 * moving_speed
    if speed <= moving_speed or v1x * ux + v1y * uy < lo or v2x * ux + v2y * uy < lo:
        return 0.0
    return speed / se


@_jit
def nearest_in_bin(bearing: np.ndarray, rng: np.ndarray, b: float,
                   half: float) -> tuple[int, float]:  # pragma: no cover
    """How many returns lie within ``half`` (rad) of bearing ``b`` (angles wrapped) and the
    smallest of their ranges (inf when none)."""
    count = 0
    nearest = math.inf
    two_pi = 2.0 * math.pi
    # Only bearings within ``half`` of b, or of b -+ 2 pi, can pass; the wrapped difference
    # below differs from the plain one by rounding only (1e-15 rad), far inside the margin.
    margin = half + 1e-9
    for i in range(bearing.shape[0]):
        d0 = abs(bearing[i] - b)
        if d0 > margin and abs(d0 - two_pi) > margin:
            continue
        d = abs(np.mod(bearing[i] - b + math.pi, two_pi) - math.pi)
        if d < half:
            count += 1
            if rng[i] < nearest:
                nearest = rng[i]
    return count, nearest


@_jit
def fit_pieces(p: np.ndarray, idx: np.ndarray, starts: np.ndarray, coarse: np.ndarray,
               coarse_trig: np.ndarray, offsets: np.ndarray) -> np.ndarray:  # pragma: no cover
    """The L-shape fits of all pieces of one scan (``detect``) in one call: piece k is
    ``p[idx[starts[k]:starts[k + 1]]]``, ``coarse_trig`` the ``trig_table`` of ``coarse``.
    One row per piece: (status, theta, c1min, c1max, c2min, c2max, mean x, mean y), as
    ``lshape.fit_lshape`` computes them for points in that order (the mean summed row by
    row, as numpy's ``mean(axis=0)`` does). Status 0: all points at one place; 1: two
    points, or points that may be collinear (the caller decides with an SVD, as
    ``fit_lshape`` does); 2: the L-shape search ran."""
    n_pieces = starts.shape[0] - 1
    out = np.zeros((n_pieces, 8))
    for k in range(n_pieces):
        a, b = starts[k], starts[k + 1]
        n = b - a
        sx = 0.0
        sy = 0.0
        for i in range(a, b):
            sx += p[idx[i], 0]
            sy += p[idx[i], 1]
        mx = sx / n
        my = sy / n
        out[k, 6] = mx
        out[k, 7] = my
        q = np.empty((n, 2))
        spread = 0.0
        for i in range(n):
            q[i, 0] = p[idx[a + i], 0] - mx
            q[i, 1] = p[idx[a + i], 1] - my
            spread = max(spread, abs(q[i, 0]), abs(q[i, 1]))
        if spread <= 1e-12:
            continue  # status 0
        if n == 2:
            out[k, 0] = 1.0
            continue
        # lshape._is_collinear's first test: the smaller eigenvalue of q^T q clearly
        # above zero means the points are far from collinear (else the caller decides).
        sxx = 0.0
        syy = 0.0
        sxy = 0.0
        for i in range(n):
            sxx += q[i, 0] * q[i, 0]
            syy += q[i, 1] * q[i, 1]
            sxy += q[i, 0] * q[i, 1]
        half_tr = 0.5 * (sxx + syy)
        det = sxx * syy - sxy * sxy
        root = math.sqrt(max(half_tr * half_tr - det, 0.0))
        lam_min = half_tr - root
        lam_max = half_tr + root
        if not (lam_min > 0 and math.sqrt(lam_min) > 1e-6 * max(math.sqrt(max(lam_max, 0.0)),
                                                                  spread)):
            out[k, 0] = 1.0
            continue
        theta, lo1, hi1, lo2, hi2 = lshape_table(q, coarse, coarse_trig, offsets)
        out[k, 0] = 2.0
        out[k, 1] = theta
        out[k, 2] = lo1
        out[k, 3] = hi1
        out[k, 4] = lo2
        out[k, 5] = hi2
    return out


@_jit
def edge_ends(p: np.ndarray, ox: float, oy: float, bearing: np.ndarray, rng: np.ndarray,
              idx: np.ndarray, starts: np.ndarray, res: float, tol: float, spacing: float,
              dropout: bool, range_limit: float) -> np.ndarray:  # pragma: no cover
    """The silhouette edges of all pieces of one scan (``detect._Edges``): for piece k
    (``p[idx[starts[k]:starts[k + 1]]]``, ``bearing`` and ``rng`` of every return from the
    sensor at (ox, oy)) the index into ``p`` of its first and of its last return in bearing
    order where that end is an edge, else -1 (module docstring of ``detect``)."""
    n_pieces = starts.shape[0] - 1
    out = np.full((n_pieces, 2), -1, dtype=np.int64)
    for k in range(n_pieces):
        a, b = starts[k], starts[k + 1]
        n = b - a
        if n < 2:
            continue
        members = idx[a:b]
        order = np.argsort(bearing[members], kind="mergesort")
        start = 0
        widest = -1.0
        for i in range(n):
            nxt = bearing[members[order[i + 1]]] if i + 1 < n else (
                bearing[members[order[0]]] + 2 * math.pi)
            gap = nxt - bearing[members[order[i]]]
            if gap > widest:
                widest = gap
                start = (i + 1) % n
        first = members[order[start]]
        second = members[order[(start + 1) % n]]
        last = members[order[(start + n - 1) % n]]
        before = members[order[(start + n - 2) % n]]
        for side in range(2):
            end = first if side == 0 else last
            inner = second if side == 0 else before
            sign = -1.0 if side == 0 else 1.0
            if math.hypot(p[end, 0] - p[inner, 0], p[end, 1] - p[inner, 1]) > spacing:
                continue  # a sparse grazing face: the corner may lie far beyond the return
            rx = p[end, 0] - ox
            ry = p[end, 1] - oy
            bb = math.atan2(ry, rx) + sign * res
            r = math.hypot(rx, ry)
            count, nearest = nearest_in_bin(bearing, rng, bb, 0.5 * res)
            if count:
                if nearest < r - tol:
                    continue  # a nearer surface: occluded
            elif dropout:
                continue  # an empty bin may be a dropout
            elif r > range_limit:
                continue  # the surface may go on beyond the sensor's range
            out[k, side] = end
    return out


@_jit
def _gap(r: float, min_gap: float, per_m: float, noise3: float, max_gap: float
         ) -> float:  # pragma: no cover
    """``clustering.gap_threshold`` of one range (the same float operations)."""
    return min(min_gap + r * per_m + noise3, max_gap)


@_jit
def _chord(ax: float, ay: float, cx: float, cy: float, cos_b: float, sin_b: float, ox: float,
           oy: float) -> float:  # pragma: no cover
    """``clustering._chord_range`` of one ray: the range from (ox, oy) along the ray of
    direction (cos_b, sin_b) to the chord a-c (inf when parallel)."""
    ex = cx - ax
    ey = cy - ay
    den = cos_b * ey - sin_b * ex
    wx = ax - ox
    wy = ay - oy
    num = wx * ey - wy * ex
    if abs(den) > 1e-12:
        return num / den
    return math.inf


@_jit
def scan_chain(q: np.ndarray, r: np.ndarray, b: np.ndarray, cos_b: np.ndarray,
               sin_b: np.ndarray, dist: np.ndarray, ox: float, oy: float, res: float,
               max_missing: int, min_gap: float, per_m: float, noise3: float, max_gap: float,
               limit: float, jump_min: float) -> np.ndarray:  # pragma: no cover
    """The segments of a scan as a chain in bearing order (``clustering._scan_order_labels``
    and ``_bridge_occlusions``): the returns ``q`` (N >= 2, in chain order) with their
    ranges ``r``, bearings ``b`` (and its cos and sin), and the distances ``dist`` (N - 1)
    between neighbours. Returns each return's label (the root of its run after bridging;
    labels need not be consecutive)."""
    n = q.shape[0]
    two_pi = 2.0 * math.pi
    link = np.empty(n - 1, dtype=np.bool_)
    for i in range(n - 1):
        step = (b[i + 1] - b[i]) % two_pi
        missing = np.rint(step / res) - 1
        gap = _gap(max(r[i], r[i + 1]), min_gap, per_m, noise3, max_gap)
        link[i] = missing <= max_missing and dist[i] <= gap
    # A return behind the chord of its two neighbours, next to a range jump: cut the link
    # with the larger jump (decided on the links as they were, then applied).
    cut = np.zeros(n - 1, dtype=np.bool_)
    for i in range(1, n - 1):
        if not (link[i - 1] and link[i]):
            continue
        chord = _chord(q[i - 1, 0], q[i - 1, 1], q[i + 1, 0], q[i + 1, 1], cos_b[i], sin_b[i],
                       ox, oy)
        behind = r[i] - chord
        jump_prev = abs(r[i] - r[i - 1])
        jump_next = abs(r[i + 1] - r[i])
        if behind > limit and max(jump_prev, jump_next) > jump_min:
            if jump_prev >= jump_next:
                cut[i - 1] = True
            else:
                cut[i] = True
    run = np.zeros(n, dtype=np.int64)
    for i in range(n - 1):
        run[i + 1] = run[i] + (0 if (link[i] and not cut[i]) else 1)
    n_runs = run[n - 1] + 1
    if n_runs < 3:
        return run
    starts = np.empty(n_runs, dtype=np.int64)
    ends = np.empty(n_runs, dtype=np.int64)
    starts[0] = 0
    for i in range(1, n):
        if run[i] != run[i - 1]:
            starts[run[i]] = i
            ends[run[i - 1]] = i - 1
    ends[n_runs - 1] = n - 1
    parent = np.arange(n_runs)
    for i in range(n_runs - 2):
        e = ends[i]
        for j in range(i + 2, n_runs):
            s = starts[j]
            d = math.hypot(q[s, 0] - q[e, 0], q[s, 1] - q[e, 1])
            turn = (b[s] - b[e]) % two_pi
            if turn * min(r[e], r[s]) > max_gap + 1e-9:
                break  # farther round than any gap
            if d > _gap(max(r[e], r[s]), min_gap, per_m, noise3, max_gap):
                continue
            bins = np.rint(turn / res) - 1
            if bins > (s - e - 1) + max_missing:
                continue  # rays between them saw nothing: free space
            front = True
            for m in range(e + 1, s):
                if not (r[m] < _chord(q[e, 0], q[e, 1], q[s, 0], q[s, 1], cos_b[m], sin_b[m],
                                      ox, oy) - limit):
                    front = False
                    break
            if front:
                rj = j
                while parent[rj] != rj:
                    rj = parent[rj]
                ri = i
                while parent[ri] != ri:
                    ri = parent[ri]
                parent[rj] = ri
                break
    roots = np.empty(n_runs, dtype=np.int64)
    for x in range(n_runs):
        y = x
        while parent[y] != y:
            y = parent[y]
        roots[x] = y
    out = np.empty(n, dtype=np.int64)
    for i in range(n):
        out[i] = roots[run[i]]
    return out
