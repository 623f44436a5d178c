"""Compiled inner loops (numba, cached on disk) of the tracker (``tracking.Tracker``).

One update of the tracker compares every track with the detections near it (gates, the
per-axis measurement of ``Tracker`` 's module docstring) and corrects each matched track; in
numpy each of these is a few dozen operations on arrays of 2-4 numbers, whose cost is call
overhead, not arithmetic. Here the whole association of one update is one call
(:func:`associate`) and each correction another (:func:`correct`), with the same formulas in
the same order as the docstring of ``tracking`` describes. Plain Python when numba is
missing (same results, much slower).

The numbers are those of the numpy form up to rounding: numpy sends 2- and 4-element dot
products to BLAS, which may fuse multiply-adds, so the last bit can differ (a few 1e-16 m).

Layout of one measurement (a row of ``associate``'s output; indices ``M_*`` below): the
aligned heading, the measured centre coordinate on u and v (NaN where that axis has no
measurement), the measured centre (x, y), the extents after the detection (u, v), the
returns' smallest and largest projection on u and v, whether both ends of u / v are seen,
the shape correction per axis (new extent, side +1 / -1; side 0: none) and which ends
(low, high) of u and v the detection shows.
"""

from __future__ import annotations

import math

import numpy as np

from hybrid_planner.planning._compile import _jit

from ._kernels import motion_statistic

M_YAW = 0
M_Z = 1  # 2: z_u, z_v (NaN: no measurement on that axis)
M_CENTER = 3  # 2
M_EXTENT = 5  # 2
M_LO = 7  # 2
M_HI = 9  # 2
M_BOTH = 11  # 2
M_RESIZE = 13  # 4: new_u, side_u, new_v, side_v
M_ENDS = 17  # 4: u_low, u_high, v_low, v_high
M_TARGET = 21  # 4: re-anchored centre on u (NaN: none), its extent, the same on v
M_VAR = 25  # 2: the variance the sampling adds to the measured centre on u, v (m^2)
M_ANCHOR = 27  # 2: the anchor end on u, v after the detection (0 low, 1 high, -1 none)
M_SIZE = 29

# Columns of the track table given to ``associate``.
T_X, T_Y, T_LEN, T_WID, T_YAW, T_STRUCT, T_HITS, T_ANCHOR = 0, 1, 2, 3, 4, 5, 6, 7  # 2 anchors
T_REACH = 9  # how far (m) a young track's object may have moved beyond the gates (0: none)
T_SIZE = 10
# Columns of the detection table.
D_X, D_Y, D_LEN, D_WID, D_YAW, D_HAS_ORIGIN, D_OX, D_OY = 0, 1, 2, 3, 4, 5, 6, 7
D_SIZE = 8

_HALF_PI = 0.5 * math.pi
_TWO_PI = 2.0 * math.pi


@_jit
def wrap(a: float) -> float:  # pragma: no cover
    """``geometry.wrap_angle`` of one angle: [-pi, pi) (the same float operations)."""
    return (a + math.pi) % _TWO_PI - math.pi


@_jit
def end_gap(proj: np.ndarray, a: int, end: float, low: bool) -> float:  # pragma: no cover
    """How far (m) the second outermost return at the end ``end`` of axis ``a`` lies inward
    of it (``proj``: the returns' coordinates on the axes, (K, 2)); 0 for a single return,
    about 0 where a face at the end holds several returns."""
    outer = -1
    for i in range(proj.shape[0]):
        if proj[i, a] == end:
            outer = i
            break
    gap = 0.0
    first = True
    for i in range(proj.shape[0]):
        if i == outer:
            continue
        d = proj[i, a] - end if low else end - proj[i, a]
        if first or d < gap:
            gap = d
            first = False
    return gap


@_jit
def measure(sx: float, sy: float, s_len: float, s_wid: float, s_yaw: float,
            anchors: np.ndarray, det: np.ndarray, pts: np.ndarray, edges: np.ndarray,
            thin_m: float, full_tol: float, noise_m: float, out: np.ndarray
            ) -> None:  # pragma: no cover
    """A detection in a track's axes (``Tracker._measure`` of the module docstring of
    ``tracking``) written into ``out`` (``M_SIZE``,). ``anchors``: the track's anchor end
    on u and v (0 low, 1 high, -1 none); ``det`` a row of the detection table, ``pts`` its
    returns (K, 2), ``edges`` its silhouette edges (E, 2); ``noise_m`` the measurement
    noise: an anchor sampled more finely than that is never switched."""
    k = np.rint(wrap(s_yaw - det[D_YAW]) / _HALF_PI)
    yaw = wrap(det[D_YAW] + k * _HALF_PI)
    ux, uy = math.cos(yaw), math.sin(yaw)
    vx, vy = -uy, ux
    n = pts.shape[0]
    lo = np.empty(2)
    hi = np.empty(2)
    proj = np.empty((n, 2))
    for i in range(n):
        pu = pts[i, 0] * ux + pts[i, 1] * uy
        pv = pts[i, 0] * vx + pts[i, 1] * vy
        proj[i, 0] = pu
        proj[i, 1] = pv
        if i == 0 or pu < lo[0]:
            lo[0] = pu
        if i == 0 or pu > hi[0]:
            hi[0] = pu
        if i == 0 or pv < lo[1]:
            lo[1] = pv
        if i == 0 or pv > hi[1]:
            hi[1] = pv
    pred0 = sx * ux + sy * uy
    pred1 = sx * vx + sy * vy
    pred = (pred0, pred1)
    prev = (s_len, s_wid)
    out[M_YAW] = yaw
    out[M_LO] = lo[0]
    out[M_LO + 1] = lo[1]
    out[M_HI] = hi[0]
    out[M_HI + 1] = hi[1]
    for j in range(4):
        out[M_RESIZE + j] = 0.0
        out[M_ENDS + j] = 0.0
    out[M_TARGET] = np.nan
    out[M_TARGET + 1] = 0.0
    out[M_TARGET + 2] = np.nan
    out[M_TARGET + 3] = 0.0
    out[M_VAR] = 0.0
    out[M_VAR + 1] = 0.0
    out[M_ANCHOR] = -1.0
    out[M_ANCHOR + 1] = -1.0
    if det[D_HAS_ORIGIN] == 0.0:
        odd = int(k) % 2 == 1
        along = det[D_WID] if odd else det[D_LEN]
        across = det[D_LEN] if odd else det[D_WID]
        cx, cy = det[D_X], det[D_Y]
        out[M_Z] = cx * ux + cy * uy
        out[M_Z + 1] = cx * vx + cy * vy
        out[M_CENTER] = cx
        out[M_CENTER + 1] = cy
        out[M_EXTENT] = max(s_len, along)
        out[M_EXTENT + 1] = max(s_wid, across)
        out[M_BOTH] = 1.0
        out[M_BOTH + 1] = 1.0
        return
    ox, oy = det[D_OX], det[D_OY]
    op = (ox * ux + oy * uy, ox * vx + oy * vy)
    n_e = edges.shape[0]
    ep = np.empty((n_e, 2))
    for i in range(n_e):
        ep[i, 0] = edges[i, 0] * ux + edges[i, 1] * uy
        ep[i, 1] = edges[i, 0] * vx + edges[i, 1] * vy
    tol = max(thin_m, 0.0) * 0.5
    z = np.empty(2)
    for a in range(2):
        other = 1 - a
        ext = hi[a] - lo[a]
        real0 = False
        real1 = False
        for end in range(2):
            val = lo[a] if end == 0 else hi[a]
            toward = op[a] < val if end == 0 else op[a] > val
            if ext <= thin_m and not toward:
                continue  # a thin detection: only its side towards the sensor is an end
            face = False
            if toward:
                first = True
                mn = 0.0
                mx = 0.0
                for i in range(n):
                    if abs(proj[i, a] - val) <= tol:
                        w = proj[i, other]
                        if first or w < mn:
                            mn = w
                        if first or w > mx:
                            mx = w
                        first = False
                face = (mx - mn) > thin_m
            edge = False
            for i in range(n_e):
                if abs(ep[i, a] - val) <= tol:
                    edge = True
                    break
            if end == 0:
                real0 = face or edge
            else:
                real1 = face or edge
        out[M_BOTH + a] = 1.0 if (real0 and real1) else 0.0
        # The anchor (``Tracker`` 's module docstring): the end of this axis the position is
        # measured from. It stays while the detections show it; when they stop, before any
        # was chosen, or when the other end is shown far more precisely, an end the
        # detection shows becomes the anchor and the box is moved there instead of
        # measured (the side of that end moves to it, the centre with it, never the
        # velocity): a newly seen end, or a switch to the other end while the extent is
        # only known to a tolerance, would read as motion.
        p_lo = pred[a] - 0.5 * prev[a]
        p_hi = pred[a] + 0.5 * prev[a]
        z[a] = np.nan
        out[M_TARGET + 2 * a] = np.nan
        out[M_TARGET + 2 * a + 1] = 0.0
        gap0 = end_gap(proj, a, lo[a], True) if real0 else math.inf
        gap1 = end_gap(proj, a, hi[a], False) if real1 else math.inf
        was = anchors[a]
        anchor = -1  # the end measured: 0 low, 1 high
        if was == 0.0 and real0 and not (gap0 > noise_m and gap1 < 0.5 * gap0):
            anchor = 0
        elif was == 1.0 and real1 and not (gap1 > noise_m and gap0 < 0.5 * gap1):
            anchor = 1
        new_anchor = -1
        if anchor < 0 and (real0 or real1):
            new_anchor = 0 if gap0 <= gap1 else 1  # the more precise end seen
        if real0 and real1:
            new = ext if abs(ext - prev[a]) > full_tol else max(ext, prev[a])
            if anchor >= 0:
                out[M_RESIZE + 2 * a] = new
                out[M_RESIZE + 2 * a + 1] = 1.0 if anchor == 0 else -1.0
            elif new_anchor == 0:  # the box takes the detection's place, from its anchor
                out[M_TARGET + 2 * a] = lo[a] + 0.5 * new
                out[M_TARGET + 2 * a + 1] = new
            else:
                out[M_TARGET + 2 * a] = hi[a] - 0.5 * new
                out[M_TARGET + 2 * a + 1] = new
        elif new_anchor >= 0:
            # The side of the new anchor moves to it and the other side stays (the box grows
            # to an end beyond it, shrinks to one inside it), never thinner than thin_m (or
            # than it was); an end at or beyond the far side restarts the box there.
            floor = min(prev[a], thin_m)
            if new_anchor == 0:
                top = max(hi[a], p_hi if lo[a] < p_hi else lo[a] + prev[a], lo[a] + floor)
                out[M_TARGET + 2 * a] = 0.5 * (lo[a] + top)
                out[M_TARGET + 2 * a + 1] = top - lo[a]
            else:
                bottom = min(lo[a], p_lo if hi[a] > p_lo else hi[a] - prev[a],
                             hi[a] - floor)
                out[M_TARGET + 2 * a] = 0.5 * (bottom + hi[a])
                out[M_TARGET + 2 * a + 1] = hi[a] - bottom
        out[M_ANCHOR + a] = float(anchor if anchor >= 0 else new_anchor)
        if anchor >= 0:
            z[a] = lo[a] + 0.5 * prev[a] if anchor == 0 else hi[a] - 0.5 * prev[a]
            # The end lies between its outermost return and where the next ray would have
            # met the object: within the gap to the next return inward on this axis (the
            # bin width at that range over the face's incidence; about 0 for an end face,
            # whose returns all lie at the end), a uniform error of variance gap^2 / 12.
            gap = gap0 if anchor == 0 else gap1
            out[M_VAR + a] = gap * gap / 12.0
        out[M_ENDS + 2 * a] = 1.0 if real0 else 0.0
        out[M_ENDS + 2 * a + 1] = 1.0 if real1 else 0.0
        out[M_EXTENT + a] = prev[a]
        out[M_Z + a] = z[a]
    cu = z[0] if not math.isnan(z[0]) else pred0
    cv = z[1] if not math.isnan(z[1]) else pred1
    out[M_CENTER] = cu * ux + cv * vx
    out[M_CENTER + 1] = cu * uy + cv * vy


@_jit
def associate(tracks: np.ndarray, dets: np.ndarray, pts: np.ndarray, pstart: np.ndarray,
              edges: np.ndarray, estart: np.ndarray, gate_m: float, gate_margin_m: float,
              cos_gate: float, min_hits_confirmed: float, thin_m: float, full_tol: float,
              noise_m: float, big: float, shape_tol: float = 0.5
              ) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
    """The association costs of every track (rows of ``tracks``, columns ``T_*``) with every
    detection (rows of ``dets``, columns ``D_*``; returns ``pts[pstart[j]:pstart[j + 1]]``,
    silhouette edges ``edges[estart[j]:estart[j + 1]]``) and their measurements
    (n_tracks, n_dets, ``M_SIZE``). A pair outside the gates costs ``big``. The gates and
    the cost are those of ``Tracker.update`` (module docstring of ``tracking``); a track
    with a reach (``T_REACH`` > 0, a young track) also takes a detection outside them that
    lies at most that far beyond, displaced along one of the track's axes (within
    ``gate_margin_m`` across it) and of the track's extents within ``shape_tol``, at the
    cost of a detection that shares none of its returns with the track's box."""
    n_t = tracks.shape[0]
    n_d = dets.shape[0]
    cost = np.full((n_t, n_d), big)
    meas = np.zeros((n_t, n_d, M_SIZE))
    ext_d = np.empty(n_d)
    for j in range(n_d):
        ext_d[j] = max(dets[j, D_LEN], dets[j, D_WID])
    for i in range(n_t):
        sx, sy = tracks[i, T_X], tracks[i, T_Y]
        s_len, s_wid, s_yaw = tracks[i, T_LEN], tracks[i, T_WID], tracks[i, T_YAW]
        structure = tracks[i, T_STRUCT] != 0.0
        extra = 0.0 if structure else tracks[i, T_REACH]
        reach = gate_m + extra + max(s_len, s_wid)
        c, s = math.cos(s_yaw), math.sin(s_yaw)
        hl = 0.5 * s_len + gate_margin_m
        hw = 0.5 * s_wid + gate_margin_m
        for j in range(n_d):
            if math.hypot(dets[j, D_X] - sx, dets[j, D_Y] - sy) > reach + ext_d[j]:
                continue  # the measured centre lies within half of each extent
            a, b = pstart[j], pstart[j + 1]
            n_pts = b - a
            if n_pts == 0:
                continue  # no returns: nothing to measure (the detection starts a track)
            if structure:
                share = 1.0
            else:
                inside = 0
                near = 0
                for q in range(a, b):
                    dx = pts[q, 0] - sx
                    dy = pts[q, 1] - sy
                    u = c * dx + s * dy
                    v = -s * dx + c * dy
                    if abs(u) <= hl and abs(v) <= hw:
                        inside += 1
                    elif extra > 0.0 and ((abs(u) <= hl + extra and abs(v) <= hw)
                                          or (abs(u) <= hl and abs(v) <= hw + extra)):
                        near += 1
                share = inside / n_pts
                if share <= 0.0 and near == 0:
                    continue
                if (n_pts >= 5 and tracks[i, T_HITS] >= min_hits_confirmed
                        and abs(math.cos(2.0 * (dets[j, D_YAW] - s_yaw))) < cos_gate):
                    continue  # the heading (mod 90 deg) disagrees
            m = meas[i, j]
            measure(sx, sy, s_len, s_wid, s_yaw, tracks[i, T_ANCHOR:T_ANCHOR + 2], dets[j],
                    pts[a:b], edges[estart[j]:estart[j + 1]], thin_m, full_tol, noise_m, m)
            d = math.hypot(m[M_CENTER] - sx, m[M_CENTER + 1] - sy)
            if share <= 0.0 or d > gate_m:
                # Beyond the gates: only a young track's object driving along one of its
                # axes, with the same extents (a face seen end-on moves away from its box
                # by its speed times the scan period; the prior velocity of a new track is 0).
                if extra <= 0.0:
                    continue
                du = abs(c * (m[M_CENTER] - sx) + s * (m[M_CENTER + 1] - sy))
                dv = abs(-s * (m[M_CENTER] - sx) + c * (m[M_CENTER + 1] - sy))
                if min(du, dv) > gate_margin_m or max(du, dv) > gate_m + extra:
                    continue
                odd = int(np.rint(wrap(s_yaw - dets[j, D_YAW]) / _HALF_PI)) % 2 == 1
                along = dets[j, D_WID] if odd else dets[j, D_LEN]
                across = dets[j, D_LEN] if odd else dets[j, D_WID]
                if abs(along - s_len) > shape_tol or abs(across - s_wid) > shape_tol:
                    continue
                share = 0.0
            if structure:
                cost[i, j] = d
            else:
                blind = 0.0
                if math.isnan(m[M_Z]) and math.isnan(m[M_TARGET]):
                    blind += 1.0
                if math.isnan(m[M_Z + 1]) and math.isnan(m[M_TARGET + 2]):
                    blind += 1.0
                cost[i, j] = d + (1.0 - share + 0.5 * blind) * gate_m
    return cost, meas


@_jit
def predict(x: np.ndarray, P: np.ndarray, F: np.ndarray, Q: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
    """The constant-velocity prediction x' = F x, P' = F P F^T + Q."""
    xn = np.zeros(4)
    for r in range(4):
        acc = 0.0
        for k in range(4):
            acc += F[r, k] * x[k]
        xn[r] = acc
    fp = np.zeros((4, 4))
    for r in range(4):
        for col in range(4):
            acc = 0.0
            for k in range(4):
                acc += F[r, k] * P[k, col]
            fp[r, col] = acc
    pn = np.empty((4, 4))
    for r in range(4):
        for col in range(4):
            acc = 0.0
            for k in range(4):
                acc += fp[r, k] * F[col, k]
            pn[r, col] = acc + Q[r, col]
    return xn, pn


@_jit
def _axis_gain(P: np.ndarray, hx: float, hy: float) -> tuple[np.ndarray, float
                                                              ]:  # pragma: no cover
    """P h and h^T P h for the position along the axis (hx, hy): h = (hx, hy, 0, 0)."""
    ph = np.empty(4)
    for r in range(4):
        ph[r] = P[r, 0] * hx + P[r, 1] * hy
    return ph, hx * ph[0] + hy * ph[1]


@_jit
def correct(x: np.ndarray, P: np.ndarray, m: np.ndarray, r2: float, tol: float,
            hidden_depth: float, hidden_min_face: float, has_origin: bool, ox: float,
            oy: float, both_ends: np.ndarray, hist_t: np.ndarray, hist_c: np.ndarray,
            t: float, window_s: float, min_span_s: float, moving_speed: float,
            motion_noise: float) -> tuple[float, float, np.ndarray, np.ndarray, float
                                          ]:  # pragma: no cover
    """``Tracker._correct`` of a non-structure track (module docstring of ``tracking``), in
    place on the state ``x`` (4,), ``P`` (4, 4) and ``both_ends`` (2,): the Kalman update
    per measured axis, the box grown over the returns, the hidden depth, the centre moved
    with the growth (and the stored centres of the motion test with it), the measured
    centre appended to the motion window. Returns the new extents (u, v), the window's
    times and centres, and the motion test's statistic (0 for a window too short)."""
    ux, uy = math.cos(m[M_YAW]), math.sin(m[M_YAW])
    axes = ((ux, uy), (-uy, ux))
    for a in range(2):
        if math.isnan(m[M_TARGET + 2 * a]):
            continue
        # Re-anchored on this axis (the box moves to a newly seen end below): the position
        # along it starts again, known to the measurement noise and uncorrelated with the
        # rest of the state (the velocity keeps its estimate and its variance).
        hx, hy = axes[a]
        ph, hph = _axis_gain(P, hx, hy)
        e = (hx, hy, 0.0, 0.0)
        for r in range(4):  # P <- (I - e e^T) P (I - e e^T) + r2 e e^T
            for col in range(4):
                P[r, col] = (P[r, col] - e[r] * ph[col] - ph[r] * e[col]
                             + e[r] * e[col] * (hph + r2))
    for a in range(2):
        z = m[M_Z + a]
        if math.isnan(z):
            continue
        hx, hy = axes[a]
        ph, hph = _axis_gain(P, hx, hy)
        innov = z - (hx * x[0] + hy * x[1])
        den = hph + r2 + m[M_VAR + a]
        for r in range(4):
            g = ph[r] / den
            x[r] = x[r] + g * innov
        for r in range(4):
            g = ph[r] / den
            for col in range(4):
                P[r, col] = P[r, col] - g * ph[col]
    for r in range(4):
        for col in range(r + 1, 4):
            avg = 0.5 * (P[r, col] + P[col, r])
            P[r, col] = avg
            P[col, r] = avg
    ext = np.empty(2)
    ext[0] = m[M_EXTENT]
    ext[1] = m[M_EXTENT + 1]
    gx = 0.0
    gy = 0.0
    for a in range(2):
        side = m[M_RESIZE + 2 * a + 1]
        if side != 0.0:
            new = m[M_RESIZE + 2 * a]
            f = 0.5 * side * (new - ext[a])
            gx += f * axes[a][0]
            gy += f * axes[a][1]
            ext[a] = new
        target = m[M_TARGET + 2 * a]
        if not math.isnan(target):  # re-anchored at a newly seen end: a shift, no motion
            ax, ay = axes[a]
            f = target - (ax * x[0] + ay * x[1])
            gx += f * ax
            gy += f * ay
            ext[a] = m[M_TARGET + 2 * a + 1]
    for a in range(2):
        ax, ay = axes[a]
        c = ax * (x[0] + gx) + ay * (x[1] + gy)
        lo = c - 0.5 * ext[a]
        hi = c + 0.5 * ext[a]
        new_lo = min(lo, m[M_LO + a] + tol)
        new_hi = max(hi, m[M_HI + a] - tol)
        if new_hi - new_lo > ext[a]:
            ext[a] = new_hi - new_lo
            f = 0.5 * (new_lo + new_hi) - c
            gx += f * ax
            gy += f * ay
    if hidden_depth > 0 and has_origin and max(ext[0], ext[1]) >= hidden_min_face:
        for a in range(2):
            if m[M_BOTH + a] != 0.0:
                both_ends[a] = True
            if both_ends[a] or ext[a] >= hidden_depth:
                continue
            ax, ay = axes[a]
            away = 1.0 if ax * (x[0] + gx - ox) + ay * (x[1] + gy - oy) >= 0 else -1.0
            f = 0.5 * away * (hidden_depth - ext[a])
            gx += f * ax
            gy += f * ay
            ext[a] = hidden_depth
    x[0] += gx
    x[1] += gy
    # The motion window: the stored centres move with the growth; the new centre keeps the
    # previous one's coordinate on an axis without a measurement; old entries drop out.
    n = hist_t.shape[0]
    sx = m[M_CENTER] + gx
    sy = m[M_CENTER + 1] + gy
    if n > 0:
        lx = hist_c[n - 1, 0] + gx
        ly = hist_c[n - 1, 1] + gy
        for a in range(2):
            if math.isnan(m[M_Z + a]):
                ax, ay = axes[a]
                f = ax * (lx - sx) + ay * (ly - sy)
                sx = sx + f * ax
                sy = sy + f * ay
    first = 0
    while first < n and hist_t[first] < t - window_s - 1e-9:
        first += 1
    k = n - first + 1
    new_t = np.empty(k)
    new_c = np.empty((k, 3))
    for i in range(first, n):
        new_t[i - first] = hist_t[i]
        new_c[i - first, 0] = hist_c[i, 0] + gx
        new_c[i - first, 1] = hist_c[i, 1] + gy
        new_c[i - first, 2] = hist_c[i, 2]
    new_t[k - 1] = t
    new_c[k - 1, 0] = sx
    new_c[k - 1, 1] = sy
    new_c[k - 1, 2] = max(m[M_VAR], m[M_VAR + 1])
    stat = 0.0
    if k >= 6 and new_t[k - 1] - new_t[0] >= min_span_s - 1e-9:
        # The scatter floor of the fits: the motion noise and the sampling variance of the
        # ends the centres were measured from (their mean over the window).
        var = 0.0
        for i in range(k):
            var += new_c[i, 2]
        noise = math.sqrt(motion_noise * motion_noise + var / k)
        stat = motion_statistic(new_t, new_c, moving_speed, noise)
    return ext[0], ext[1], new_t, new_c, stat


@_jit
def strip_reach(fx: float, fy: float, ax: float, ay: float, half_b: float, grow: float,
                ox: float, oy: float, free: np.ndarray, b0: float, res: float, margin: float
                ) -> float:  # pragma: no cover
    """How far (m, at most ``grow``) a strip may reach from the face centred at (fx, fy) in
    the direction (ax, ay), ``half_b`` to either side across it, before some ray of the scan
    (ray k at bearing b0 + k res from (ox, oy), free up to ``free[k]``) would pass through
    it more than ``margin`` short of its free range: the smallest distance from the face
    of the rays' free parts within the strip of length ``grow``."""
    n = free.shape[0]
    bx, by = -ay, ax
    # the bearings the strip of full length spans, from the sensor
    bc = math.atan2(fy + 0.5 * grow * ay - oy, fx + 0.5 * grow * ax - ox)
    lo = 0.0
    hi = 0.0
    for q in range(4):
        sa = grow if q == 1 or q == 2 else 0.0
        sb = half_b if q < 2 else -half_b
        d = wrap(math.atan2(fy + sa * ay + sb * by - oy, fx + sa * ax + sb * bx - ox) - bc)
        if q == 0 or d < lo:
            lo = d
        if q == 0 or d > hi:
            hi = d
    base = wrap(bc - b0)
    k_lo = math.ceil((base + lo) / res)
    k_hi = math.floor((base + hi) / res)
    a0 = (ox - fx) * ax + (oy - fy) * ay
    c0 = (ox - fx) * bx + (oy - fy) * by
    # a ray through the strip's sides within the margin does not count: the corners of the
    # box seen lie within about a bin and the heading error of the car's
    half_b = max(0.0, half_b - margin)
    reach = grow
    if 0.0 <= a0 <= grow and abs(c0) <= half_b:
        reach = a0  # the sensor stands in the strip's way
    for k in range(k_lo, k_hi + 1):
        t_end = free[k % n] - margin
        if t_end <= 0.0:
            continue  # nothing known along this ray
        th = b0 + k * res
        dx, dy = math.cos(th), math.sin(th)
        da = dx * ax + dy * ay
        db = dx * bx + dy * by
        t_lo = 0.0
        t_hi = t_end
        ok = True
        for w in range(2):
            p0 = a0 if w == 0 else c0
            dp = da if w == 0 else db
            lo_w = 0.0 if w == 0 else -half_b
            hi_w = reach if w == 0 else half_b
            if abs(dp) < 1e-12:
                if p0 < lo_w or p0 > hi_w:
                    ok = False
                continue
            t1 = (lo_w - p0) / dp
            t2 = (hi_w - p0) / dp
            t_lo = max(t_lo, min(t1, t2))
            t_hi = min(t_hi, max(t1, t2))
        if ok and t_lo <= t_hi:
            reach = max(0.0, min(reach, a0 + t_lo * da, a0 + t_hi * da))
    return reach


@_jit
def full_extent(cx: float, cy: float, yaw: float, eu: float, ev: float, measured: np.ndarray,
                ends: np.ndarray, ox: float, oy: float, free: np.ndarray, b0: float,
                res: float, car_length: float, car_width: float, long_face: float,
                min_face: float, margin: float) -> tuple[float, float, float, float
                                                         ]:  # pragma: no cover
    """The box of a partly seen car (``Track.full_box``, module docstring of ``tracking``):
    the observed box (centre (cx, cy), heading ``yaw``, extents eu, ev) grown on each axis
    whose two ends were never both seen (``measured``) to a car's length or width, away
    from the one end the latest detection showed (``ends``: u low, u high, v low, v high;
    both ways when it showed none), each added strip only as far as it stays in space the
    scan (``free``, see ``strip_reach``) did not see free. Returns the centre's offset
    along u and v and the new extents."""
    ext = np.empty(2)
    ext[0] = eu
    ext[1] = ev
    off = np.zeros(2)
    # An extent counts as measured when one detection showed both its ends and it is at
    # least min_face long: a car is not narrower, so a shorter "measured" side is a face
    # seen edge-on whose silhouette edge lies at the far side by the noise.
    known = np.empty(2, dtype=np.bool_)
    known[0] = measured[0] and eu >= min_face
    known[1] = measured[1] and ev >= min_face
    if max(eu, ev) < min_face or (known[0] and known[1]):
        return 0.0, 0.0, eu, ev
    if max(eu, ev) >= long_face or known[0] == known[1]:
        length_axis = 0 if eu >= ev else 1
    else:
        length_axis = 1 if known[0] else 0
    ux, uy = math.cos(yaw), math.sin(yaw)
    axes = ((ux, uy), (-uy, ux))
    for step in range(2):
        a = 1 - length_axis if step == 0 else length_axis
        if known[a]:
            continue
        target = car_length if a == length_axis else car_width
        grow = target - ext[a]
        if grow <= 0.0:
            continue
        lo_seen = ends[2 * a] != 0.0
        hi_seen = ends[2 * a + 1] != 0.0
        ax, ay = axes[a]
        other = 0.5 * ext[1 - a]
        half = 0.5 * ext[a]
        base_x = cx + off[0] * axes[0][0] + off[1] * axes[1][0]
        base_y = cy + off[0] * axes[0][1] + off[1] * axes[1][1]
        # The side grown: away from the one end seen; with none seen, away from the sensor
        # first and, for what the free space leaves over, the other way.
        if lo_seen:
            first_side = 1.0
        elif hi_seen:
            first_side = -1.0
        else:
            first_side = 1.0 if ax * (base_x - ox) + ay * (base_y - oy) >= 0.0 else -1.0
        n_sides = 1 if (lo_seen or hi_seen) else 2
        for si in range(n_sides):
            side = first_side if si == 0 else -first_side
            # the longest strip beyond this side that the scan did not see free
            g = strip_reach(base_x + side * half * ax, base_y + side * half * ay, side * ax,
                            side * ay, other, target - ext[a], ox, oy, free, b0, res, margin)
            ext[a] += g
            off[a] += side * 0.5 * g
    return off[0], off[1], ext[0], ext[1]


@_jit
def free_ranges(bearing: np.ndarray, rng: np.ndarray, b0: float, res: float, n: int,
                fill: float) -> np.ndarray:  # pragma: no cover
    """``detect.FreeSpace.ranges`` of one scan: the nearest return (``bearing``, ``rng``
    from the sensor) of each of the n bins counted from bearing b0, ``fill`` where a bin
    has none."""
    out = np.full(n, fill)
    seen = np.zeros(n, dtype=np.bool_)
    for i in range(bearing.shape[0]):
        k = int(np.rint((bearing[i] - b0) / res)) % n
        if not seen[k] or rng[i] < out[k]:
            out[k] = rng[i]
            seen[k] = True
    return out
