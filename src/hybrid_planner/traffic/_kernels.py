"""Compiled inner loop (numba, cached on disk) of the traffic's detour check.

``TrafficModel._corridor_clear`` asks, for every moving vehicle and up to 19 headings, how
close the corridor ahead comes to every static segment (and to the edges of standing
bodies). In numpy that is ``agents._segment_distances`` on (vehicles x headings x segments)
arrays, some 40 array operations a call; here one loop with the same arithmetic term by term
(the two-term dot products as ``0.0 + a0 b0 + a1 b1``, numpy's einsum order; no fused
multiply-add: numba compiles without fast-math; cos, sin and hypot from the C library, as
numpy's; tangents from numpy, whose tan is its own; the minima by numpy's rule), so the
answers are the same bit for bit (tests/test_traffic.py). The same for the ORCA half-planes
between the bodies' discs (``agent_halfplanes``).
Plain Python when numba is missing.
"""

from __future__ import annotations

import math

import numpy as np

from hybrid_planner.planning._compile import _jit, np_max, np_min


@_jit
def _clip01(t: float) -> float:
    """np.clip(t, 0.0, 1.0) of a float."""
    m = t if (t > 0.0 or t != t) else 0.0
    return m if (m < 1.0 or m != m) else 1.0


@_jit
def _point_to_segment(px: float, py: float, sx: float, sy: float, ex: float, ey: float
                      ) -> float:
    """agents._closest_on_segments then the distance to it (the ``pd`` of
    ``_segment_distances``)."""
    ee = 0.0 + ex * ex + ey * ey
    if not ee > 0:
        ee = 1.0
    t = _clip01((0.0 + (px - sx) * ex + (py - sy) * ey) / ee)
    qx = sx + t * ex
    qy = sy + t * ey
    return math.hypot(qx - px, qy - py)


@_jit
def segment_distance(a0x: float, a0y: float, a1x: float, a1y: float, b0x: float, b0y: float,
                     b1x: float, b1y: float) -> float:
    """agents._segment_distances of one pair of segments: 0 where they cross."""
    eax, eay = a1x - a0x, a1y - a0y
    ebx, eby = b1x - b0x, b1y - b0y
    d = np_min(np_min(_point_to_segment(a0x, a0y, b0x, b0y, ebx, eby),
                        _point_to_segment(a1x, a1y, b0x, b0y, ebx, eby)),
                np_min(_point_to_segment(b0x, b0y, a0x, a0y, eax, eay),
                        _point_to_segment(b1x, b1y, a0x, a0y, eax, eay)))
    d1 = eax * (b0y - a0y) - eay * (b0x - a0x)
    d2 = eax * (b1y - a0y) - eay * (b1x - a0x)
    d3 = ebx * (a0y - b0y) - eby * (a0x - b0x)
    d4 = ebx * (a1y - b0y) - eby * (a1x - b0x)
    if d1 * d2 < 0 and d3 * d4 < 0:
        return 0.0
    return d


@_jit
def corridor_distances(start: np.ndarray, tip: np.ndarray, segs: np.ndarray,
                       skip: np.ndarray) -> np.ndarray:
    """(M, K): the smallest distance from the segment start[m] -> tip[m, k] to the segments
    ``segs`` (S, 2, 2) that ``skip`` (M, S) does not leave out; inf when none is left."""
    n_m, n_k = tip.shape[0], tip.shape[1]
    out = np.full((n_m, n_k), np.inf)
    for m in range(n_m):
        ax, ay = start[m, 0], start[m, 1]
        for k in range(n_k):
            bx, by = tip[m, k, 0], tip[m, k, 1]
            best = np.inf
            for j in range(segs.shape[0]):
                if skip[m, j]:
                    continue
                d = segment_distance(ax, ay, bx, by, segs[j, 0, 0], segs[j, 0, 1],
                                     segs[j, 1, 0], segs[j, 1, 1])
                best = np_min(best, d)
            out[m, k] = best
    return out


_EPS = 1e-9  # orca._EPS


@_jit
def agent_halfplanes(ref: np.ndarray, yaw: np.ndarray, speed: np.ndarray, tan_steer: np.ndarray,
                     wheelbase: np.ndarray, d_c: np.ndarray, offs: np.ndarray, rad: np.ndarray,
                     resp_body: np.ndarray, n_agents: int, neighbor_distance: float,
                     time_horizon: float, dt: float
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``TrafficModel._agent_halfplanes`` without the rigid-disc option: the ORCA half-plane
    of every disc k of every cooperating body i against every disc l of every other body j
    whose reference point lies within ``neighbor_distance`` (pairs in the order (i, j, k, l)),
    each as ``orca.orca_lines`` builds it. Returns the normals n_v (P, 2) and offsets b (P,)
    of ``n_v . V >= b``, the owner i (P,) and the disc k (P,) of each. ``tan_steer``:
    numpy's tangent of the steering angles (its tan is not the C library's: 0.6 % of the
    values differ by an ulp, so it is taken from numpy, as the original does)."""
    n_b, m = offs.shape[0], offs.shape[1]
    pos = np.empty((n_b, m, 2))
    vel = np.empty((n_b, m, 2))
    for i in range(n_b):
        c, s = math.cos(yaw[i]), math.sin(yaw[i])
        omega = speed[i] * tan_steer[i] / wheelbase[i]
        for k in range(m):
            a = offs[i, k]
            pos[i, k, 0] = ref[i, 0] + a * c
            pos[i, k, 1] = ref[i, 1] + a * s
            # borca.point_velocities at the body offset (a, 0)
            fa = d_c[i] + a
            vel[i, k, 0] = speed[i] * c + omega * (-fa * s - 0.0 * c)
            vel[i, k, 1] = speed[i] * s + omega * (fa * c - 0.0 * s)
    n_pairs = 0
    near = np.zeros((n_agents, n_b), dtype=np.bool_)
    for i in range(n_agents):
        for j in range(n_b):
            if i != j and math.hypot(ref[i, 0] - ref[j, 0],
                                     ref[i, 1] - ref[j, 1]) <= neighbor_distance:
                near[i, j] = True
                n_pairs += 1
    total = n_pairs * m * m
    normals = np.empty((total, 2))
    offsets = np.empty(total)
    owner = np.empty(total, dtype=np.int64)
    disc = np.empty(total, dtype=np.int64)
    inv_tau = 1.0 / time_horizon
    inv_dt = 1.0 / dt
    q = 0
    for i in range(n_agents):
        for j in range(n_b):
            if not near[i, j]:
                continue
            r = rad[i] + rad[j]
            resp = resp_body[j]
            for k in range(m):
                ownx, owny = vel[i, k, 0], vel[i, k, 1]
                for l_ in range(m):
                    px = pos[j, l_, 0] - pos[i, k, 0]
                    py = pos[j, l_, 1] - pos[i, k, 1]
                    vx = ownx - vel[j, l_, 0]
                    vy = owny - vel[j, l_, 1]
                    # orca.orca_lines, one pair
                    dist_sq = px * px + py * py
                    r_sq = r * r
                    colliding = dist_sq <= r_sq
                    inv_t = inv_dt if colliding else inv_tau
                    wx = vx - inv_t * px
                    wy = vy - inv_t * py
                    w_len_sq = wx * wx + wy * wy
                    dot1 = wx * px + wy * py
                    on_cutoff = colliding or (dot1 < 0.0 and dot1 * dot1 > r_sq * w_len_sq)
                    if on_cutoff:
                        w_len = math.sqrt(w_len_sq)
                        if w_len > _EPS:
                            ux_w = wx / w_len
                            uy_w = wy / w_len
                        else:
                            ux_w = 1.0
                            uy_w = 0.0
                        dir_x, dir_y = uy_w, -ux_w
                        cut_mag = r * inv_t - w_len
                        ux, uy = cut_mag * ux_w, cut_mag * uy_w
                    else:
                        diff = dist_sq - r_sq
                        leg = math.sqrt(diff if (diff > 0.0 or diff != diff) else 0.0)
                        safe_d2 = dist_sq if dist_sq > _EPS else 1.0
                        if (px * wy - py * wx) > 0.0:
                            dir_x = (px * leg - py * r) / safe_d2
                            dir_y = (px * r + py * leg) / safe_d2
                        else:
                            dir_x = -(px * leg + py * r) / safe_d2
                            dir_y = -(-px * r + py * leg) / safe_d2
                        dot2 = vx * dir_x + vy * dir_y
                        ux = dot2 * dir_x - vx
                        uy = dot2 * dir_y - vy
                    pt_x = ownx + resp * ux
                    pt_y = owny + resp * uy
                    nx, ny = -dir_y, dir_x
                    normals[q, 0] = nx
                    normals[q, 1] = ny
                    offsets[q] = 0.0 + nx * pt_x + ny * pt_y  # einsum's order
                    owner[q] = i
                    disc[q] = k
                    q += 1
    return normals, offsets, owner, disc


@_jit
def preferred_many(starts: np.ndarray, vectors: np.ndarray, lengths: np.ndarray,
                   cumulative: np.ndarray, total: np.ndarray, ends: np.ndarray,
                   point: np.ndarray, speed: np.ndarray, desired: np.ndarray,
                   goal_tolerance: float, past_end_radius: float, lookahead: float,
                   lookahead_time: float, stop_decel: float) -> np.ndarray:
    """``agents._preferred_many`` (A vehicles, paths padded to S segments): the velocity
    (A, 2) towards the look-ahead point on each path, slowed to stop at its end."""
    n_a, n_s = starts.shape[0], starts.shape[1]
    out = np.empty((n_a, 2))
    for a in range(n_a):
        px, py = point[a, 0], point[a, 1]
        # nearest foot point on the path (the first of equal ones, numpy's argmin)
        best = -1
        best_d = np.inf
        best_t = 0.0
        for k in range(n_s):
            ln = lengths[a, k]
            ll = ln * ln if ln > 0 else 1.0
            vx, vy = vectors[a, k, 0], vectors[a, k, 1]
            sx, sy = starts[a, k, 0], starts[a, k, 1]
            t = _clip01((0.0 + (px - sx) * vx + (py - sy) * vy) / ll)
            d = math.hypot(px - (sx + t * vx), py - (sy + t * vy))
            if best < 0 or (best_d == best_d and (d < best_d or d != d)):
                best, best_d, best_t = k, d, t
        s_here = cumulative[a, best] + best_t * lengths[a, best]
        remaining = total[a] - s_here
        to_end = math.hypot(ends[a, 0] - px, ends[a, 1] - py)
        stand = to_end <= goal_tolerance or (
            remaining <= goal_tolerance and to_end <= past_end_radius)
        s_t = np_min(s_here + np_max(lookahead, lookahead_time * speed[a]), total[a])
        count = 0
        for k in range(n_s):
            if cumulative[a, k] <= s_t:
                count += 1
        j = max(count - 1, 0)
        seg_len = lengths[a, j] if lengths[a, j] > 0 else 1.0
        frac = _clip01((s_t - cumulative[a, j]) / seg_len)
        dx = starts[a, j, 0] + frac * vectors[a, j, 0] - px
        dy = starts[a, j, 1] + frac * vectors[a, j, 1] - py
        norm = math.hypot(dx, dy)
        stand = stand or norm < 1e-9
        speed_pref = np_min(desired[a], math.sqrt(2.0 * stop_decel
                                                   * np_max(remaining, to_end)))
        scale = 0.0 if stand else speed_pref / (norm if norm > 1e-9 else 1.0)
        out[a, 0] = dx * scale
        out[a, 1] = dy * scale
    return out


@_jit
def _argmin(values: np.ndarray) -> int:
    """np.argmin of a 1-d array: the first smallest value, or the first NaN."""
    best = 0
    for i in range(1, values.shape[0]):
        if values[best] != values[best]:
            break
        if values[i] < values[best] or values[i] != values[i]:
            best = i
    return best


@_jit
def _foot(px: float, py: float, ax: float, ay: float, ex: float, ey: float
          ) -> tuple[float, float]:
    """agents._closest_on_segments of one point and one segment a + t e."""
    ee = 0.0 + ex * ex + ey * ey
    if not ee > 0:
        ee = 1.0
    t = _clip01((0.0 + (px - ax) * ex + (py - ay) * ey) / ee)
    return ax + t * ex, ay + t * ey


@_jit
def static_halfplanes(ref: np.ndarray, c: np.ndarray, s: np.ndarray, corners_body: np.ndarray,
                      segs: np.ndarray, reach: np.ndarray, grow: np.ndarray,
                      obstacle_distance: float, rate: float
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``TrafficModel._static_halfplanes`` up to ``borca.transform_normals``: for every
    vehicle n (reference point ``ref[n]``, heading cosine and sine ``c[n]``, ``s[n]``, numpy's)
    and every static segment whose foot point lies within ``reach[n]`` of the reference point
    (pairs in the order (n, segment)), the separating line of the footprint (corners
    ``corners_body[n]`` in the body frame) and the segment, if they come within
    ``obstacle_distance``; of each footprint corner k within ``obstacle_distance`` of that
    line, the constraint (-n) . V_k >= -bound. Returns the normals -n (P, 2), the offsets
    -bound (P,), the owner n (P,) and the corner k (P,)."""
    n_agents, n_segs = ref.shape[0], segs.shape[0]
    cap = n_agents * n_segs * 4
    normals = np.empty((cap, 2))
    offsets = np.empty(cap)
    owner = np.empty(cap, dtype=np.int64)
    corner = np.empty(cap, dtype=np.int64)
    cw = np.empty((4, 2))
    d1 = np.empty(4)
    on_seg = np.empty((4, 2))
    d2 = np.empty(8)
    on_edge = np.empty((8, 2))
    q = 0
    for n in range(n_agents):
        rx, ry, cn, sn = ref[n, 0], ref[n, 1], c[n], s[n]
        for k in range(4):
            a, b = corners_body[n, k, 0], corners_body[n, k, 1]
            cw[k, 0] = rx + a * cn - b * sn
            cw[k, 1] = ry + a * sn + b * cn
        for j in range(n_segs):
            ax, ay = segs[j, 0, 0], segs[j, 0, 1]
            ex, ey = segs[j, 1, 0] - ax, segs[j, 1, 1] - ay
            fx, fy = _foot(rx, ry, ax, ay, ex, ey)
            if not math.hypot(fx - rx, fy - ry) <= reach[n]:
                continue
            # corner -> segment
            for k in range(4):
                ox, oy = _foot(cw[k, 0], cw[k, 1], ax, ay, ex, ey)
                on_seg[k, 0], on_seg[k, 1] = ox, oy
                d1[k] = math.hypot(ox - cw[k, 0], oy - cw[k, 1])
            # segment end -> footprint edge (ends a and a + e; edges k -> k + 1)
            for i in range(2):
                px = ax + ex if i == 1 else ax
                py = ay + ey if i == 1 else ay
                for k in range(4):
                    k2 = k + 1 if k < 3 else 0
                    gx, gy = cw[k2, 0] - cw[k, 0], cw[k2, 1] - cw[k, 1]
                    ox, oy = _foot(px, py, cw[k, 0], cw[k, 1], gx, gy)
                    on_edge[4 * i + k, 0], on_edge[4 * i + k, 1] = ox, oy
                    d2[4 * i + k] = math.hypot(ox - px, oy - py)
            k1 = _argmin(d1)
            best1 = d1[k1]
            k2 = _argmin(d2)
            best2 = d2[k2]
            if best1 <= best2:
                fpx, fpy = cw[k1, 0], cw[k1, 1]
                sgx, sgy = on_seg[k1, 0], on_seg[k1, 1]
            else:
                fpx, fpy = on_edge[k2, 0], on_edge[k2, 1]
                sgx = ax + ex if k2 >= 4 else ax
                sgy = ay + ey if k2 >= 4 else ay
            dist = np_min(best1, best2)
            if not dist <= obstacle_distance:
                continue
            sepx, sepy = sgx - fpx, sgy - fpy
            norm = math.hypot(sepx, sepy)
            # touching or overlapping: the segment's normal facing away from the reference
            nx, ny = -ey, ex
            scale = np_max(math.hypot(nx, ny), 1e-12)
            nx, ny = nx / scale, ny / scale
            if 0.0 + (ax - rx) * nx + (ay - ry) * ny < 0:
                nx, ny = -nx, -ny
            if norm > 1e-9:
                scale = np_max(norm, 1e-12)
                nx, ny = sepx / scale, sepy / scale
            g = grow[n]
            for k in range(4):
                gap = 0.0 + nx * (sgx - cw[k, 0]) + ny * (sgy - cw[k, 1])
                if gap <= obstacle_distance:
                    normals[q, 0], normals[q, 1] = -nx, -ny
                    offsets[q] = -((gap - g) * rate)
                    owner[q] = n
                    corner[q] = k
                    q += 1
    return normals[:q], offsets[:q], owner[:q], corner[:q]


@_jit
def _unit(px: float, py: float) -> tuple[float, float, float]:
    """yielding.choose_preferred's speed and heading of a preferred velocity: (|p|, p / |p|)
    when |p| > 1e-9, else (|p|, 0, 0)."""
    sp = math.hypot(px, py)
    if sp > 1e-9:
        return sp, px / sp, py / sp
    return sp, 0.0, 0.0


@_jit
def oncoming_ahead(preferred: np.ndarray, ref: np.ndarray, velocity: np.ndarray,
                   half_width: np.ndarray, n_agents: int, neighbor_distance: float,
                   pass_clearance: float, horizon: float) -> np.ndarray:
    """yielding.choose_preferred's keep-right test: per vehicle a (A,), whether a body b
    (the vehicles by their preferred velocities, the passive bodies by their velocities)
    comes towards it within ``neighbor_distance``: heading against a's preferred direction,
    ahead of it within the distance both close in ``horizon`` s, and within the lane
    (half widths + ``pass_clearance``) of its line. numpy's arithmetic term by term (the dot
    products in einsum's order)."""
    n_b = ref.shape[0]
    out = np.zeros(n_agents, dtype=np.bool_)
    for a in range(n_agents):
        sp, hx, hy = _unit(preferred[a, 0], preferred[a, 1])
        if not sp > 1e-9:
            continue
        for b in range(n_b):
            if b == a:
                continue
            ix = preferred[b, 0] if b < n_agents else velocity[b, 0]
            iy = preferred[b, 1] if b < n_agents else velocity[b, 1]
            i_speed = math.hypot(ix, iy)
            rx, ry = ref[b, 0] - ref[a, 0], ref[b, 1] - ref[a, 1]
            if not (math.hypot(rx, ry) <= neighbor_distance and i_speed > 1e-9):
                continue
            if not (0.0 + ix * hx + iy * hy) < -0.5 * i_speed:
                continue
            along = 0.0 + rx * hx + ry * hy
            lateral = ry * hx - rx * hy
            lane = half_width[a] + half_width[b] + pass_clearance
            reach = (sp + i_speed) * horizon
            if along > 0 and along <= reach and abs(lateral) < lane:
                out[a] = True
                break
    return out


@_jit
def _may_touch(pax: float, pay: float, pbx: float, pby: float, vx: float, vy: float,
               reach: float, horizon: float) -> bool:
    """yielding._contact_times of one pair of discs (b's centre minus a's: pb - pa, relative
    velocity v): whether the time it gives is finite (closing in while touching, or touching
    within ``horizon``)."""
    px, py = pbx - pax, pby - pay
    pw = 0.0 + px * vx + py * vy
    ww = 0.0 + vx * vx + vy * vy
    pp = 0.0 + px * px + py * py
    rr = reach * reach
    if pp <= rr:
        return pw < 0
    disc = pw * pw - ww * (pp - rr)
    if not (disc >= 0 and ww > 1e-12):
        return False
    t_hit = (-pw - math.sqrt(np_max(disc, 0.0))) / ww
    return t_hit >= 0 and t_hit <= horizon


@_jit
def give_way(preferred: np.ndarray, chosen: np.ndarray, ref: np.ndarray, cos_h: np.ndarray,
             sin_h: np.ndarray, velocity: np.ndarray, offs: np.ndarray, radius: np.ndarray,
             rank: np.ndarray, order: np.ndarray, n_agents: int, neighbor_distance: float,
             standing_speed: float, horizon: float, wait_horizon: float) -> np.ndarray:
    """yielding.choose_preferred's give-way test: per vehicle a (A,), whether it waits: a
    moving body of higher order (``order`` < ``rank[a]``) within ``neighbor_distance`` meets
    it within ``horizon`` s if it goes on with ``chosen[a]`` (discs ``ref + offs * heading``
    of ``radius``, translating), and none of those meets it within ``wait_horizon`` s if it
    stands. ``preferred``: the path's preferred velocities (whether a wants to go at all)."""
    n_b, m = ref.shape[0], offs.shape[1]
    out = np.zeros(n_agents, dtype=np.bool_)
    for a in range(n_agents):
        if not math.hypot(preferred[a, 0], preferred[a, 1]) > 1e-9:
            continue
        conflict = passes = False
        for b in range(n_b):
            if b == a or not order[b] < rank[a]:
                continue
            if not (math.hypot(ref[b, 0] - ref[a, 0], ref[b, 1] - ref[a, 1])
                    <= neighbor_distance
                    and math.hypot(velocity[b, 0], velocity[b, 1]) >= standing_speed):
                continue
            reach = radius[a] + radius[b]
            go_x, go_y = velocity[b, 0] - chosen[a, 0], velocity[b, 1] - chosen[a, 1]
            st_x, st_y = velocity[b, 0] - 0.0, velocity[b, 1] - 0.0
            meets_going = meets_standing = False
            for k in range(m):
                pax = ref[a, 0] + offs[a, k] * cos_h[a]
                pay = ref[a, 1] + offs[a, k] * sin_h[a]
                for l_ in range(m):
                    pbx = ref[b, 0] + offs[b, l_] * cos_h[b]
                    pby = ref[b, 1] + offs[b, l_] * sin_h[b]
                    if not meets_going and _may_touch(pax, pay, pbx, pby, go_x, go_y, reach,
                                                      horizon):
                        meets_going = True
                    if not meets_standing and _may_touch(pax, pay, pbx, pby, st_x, st_y,
                                                         reach, wait_horizon):
                        meets_standing = True
            if meets_going:
                conflict = True
                if meets_standing:
                    passes = True  # waiting does not let this one pass: a goes on
                    break
        out[a] = conflict and not passes
    return out
