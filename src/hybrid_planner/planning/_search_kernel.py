"""The compiled Hybrid A* loop (numba, cached on disk): heap, closed set, successors,
footprint checks and both heuristics, for ~2-5 us per expansion instead of ~140 us in Python.

The loop is resumable: its whole state lives in arrays owned by the caller
(``search.run_search``), and it returns to Python whenever

* a node's analytic expansion (the Dubins / Reeds-Shepp curve, built, sampled and checked
  here) is free, or failed inside the goal region (``WANT_SHOT``): Python builds the curve from
  the word left in ``shot`` or tries what the goal region allows; otherwise the call resumes
  with that node's successors,
* it has done ``max_steps`` expansions (``PAUSED``), so that Python can read the wall clock
  (numba has none) and enforce the deadline,
* the node arrays are full (``FULL``): Python doubles them and resumes,
* the open list is empty (``EXHAUSTED``) or the expansion cap is hit (``CAPPED``).

Dubins and Reeds-Shepp words (the non-holonomic heuristic's lengths and the analytic shots) are
re-implemented here with the same formulas as ``dubins.py`` / ``reeds_shepp.py``; the tests
compare lengths and words on random poses.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ._field import compute_tile, holo_value
from ._kernels import (
    CACHE_ROWS,
    CACHE_TILE,
    HIT,
    NEED_TILE,
    _jit,
    _jit_bare,
    begin_chain,
    buffer_pose,
    motions_free,
    new_chain_buffer,
    new_chain_cache,
    pose_free_cs,
)

# numba's disk cache of this file's kernels holds the _field code they call (and its TILE)
# but is invalidated only when this file changes: bump with every change of _field.py.
# _field revision 8 (holonomic neighbours tested inline; column distances swept by rows;
# integer envelope; bucket-queue flood);
# the same for
# _kernels.py:
# _kernels revision 7 (bare checks, NEED_TILE; cheap rejections before square roots; cos,
# sin once per pose; one root per rectangle-segment distance; remainders only out of range;
# geometry in two flat arrays; the obstacles' box; lower bounds of the clearances; chains
# checked poses first; revision 8: a line test per boundary segment in the exact check)

_TWO_PI = 2.0 * math.pi
_PI = math.pi
_HALF_PI = 0.5 * math.pi
_EPS = 1e-10
_DTOL = 1e-10

# Return codes.
EXHAUSTED = 0
WANT_SHOT = 1
PAUSED = 2
FULL = 3
CAPPED = 4

# Indices into the search's float config ``scfg``.
S_WEIGHT = 0
S_CELL = 1
S_BX0 = 2
S_BY0 = 3
S_GX = 4
S_GY = 5
S_GYAW = 6
S_GOAL_TOL2 = 7  # R_Acc^2 (m^2)
S_GOAL_TOL = 8  # theta_Acc (rad)
S_RADIUS = 9  # minimum turning radius (m)
S_DIR_CHANGE = 10  # cost of a change of direction (m)
S_STEER_CHANGE = 11  # cost per unit of |steer change| / max_steer (m)
S_MAX_STEER = 12
S_STEP = 13  # primitive length d (m)
S_HX0 = 14  # holonomic grid origin and cell (m)
S_HY0 = 15
S_HCELL = 16
S_HSLACK = 17  # the holonomic value is the cell centre's: subtract this to stay optimistic
S_SX = 18
S_SY = 19
S_SYAW = 20
S_COLLISION_STEP = 21  # spacing of the poses checked along an analytic curve (m)
S_SIZE = 22
# Indices into the integer config ``icfg``.
I_BINS = 0
I_NCOL = 1
I_NROW = 2
I_REVERSE = 3
I_INTERVAL = 4  # N_I,max
I_MAX_EXPANSIONS = 5
I_SIZE = 6
# Indices into the integer state ``st``.
T_NODES = 0
T_HEAP = 1
T_EXPANDED = 2
T_SINCE_SHOT = 3
T_PENDING = 4  # node whose successors are still to be generated (after a failed shot)
T_IN_GOAL = 5  # whether the node of a WANT_SHOT lies in the goal region
T_SHOT_FREE = 6  # the kernel found the analytic curve of a WANT_SHOT free
T_SHOT_SEGMENTS = 7  # its number of segments (rows of the ``shot`` array)
T_SIZE = 8


# Python's float remainder returns x unchanged for 0 < x < 2 pi: the remainder (a call into
# numba's helper, ~5 ns) only outside, the same bits.
@_jit_bare
def _mod2pi(a: float) -> float:
    if 0.0 < a < _TWO_PI:
        return a
    return a % _TWO_PI


@_jit_bare
def _wrap(a: float) -> float:
    t = a + _PI
    if not 0.0 < t < _TWO_PI:
        t = t % _TWO_PI
    return t - _PI


# --- Dubins length (Shkel & Lumelsky 2001), the six words of dubins.py ---

@_jit
def dubins_length(sx: float, sy: float, syaw: float, gx: float, gy: float, gyaw: float,
                  radius: float) -> float:
    """Length (m) of the shortest forward path between two poses (same as dubins.py): the sum
    of the shortest word's three pieces."""
    w = dubins_word(sx, sy, syaw, gx, gy, gyaw, radius)
    return w[3] + w[4] + w[5]


@_jit
def dubins_word(sx: float, sy: float, syaw: float, gx: float, gy: float, gyaw: float,
                radius: float) -> tuple[float, float, float, float, float, float]:
    """The shortest Dubins word as (steer_1, steer_2, steer_3, length_1, length_2, length_3)
    with steer +1 left / 0 straight / -1 right and lengths in m, picked like dubins.py (first
    of LSL, RSR, LSR, RSL, RLR, LRL on ties)."""
    dx = gx - sx
    dy = gy - sy
    c = math.cos(syaw)
    s = math.sin(syaw)
    x = (c * dx + s * dy) / radius
    y = (-s * dx + c * dy) / radius
    phi = gyaw - syaw
    theta = math.atan2(y, x) if (x != 0.0 or y != 0.0) else 0.0
    alpha = _mod2pi(-theta)
    beta = _mod2pi(phi - theta)
    d = math.hypot(x, y)
    sa, ca, sb, cb = math.sin(alpha), math.cos(alpha), math.sin(beta), math.cos(beta)
    cab = math.cos(alpha - beta)
    best = math.inf
    w = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    p2 = 2.0 + d * d - 2.0 * cab + 2.0 * d * (sa - sb)
    if p2 >= -_DTOL:  # LSL
        tmp = math.atan2(cb - ca, d + sa - sb)
        t, p, q = _mod2pi(tmp - alpha), math.sqrt(max(p2, 0.0)), _mod2pi(beta - tmp)
        if t + p + q < best:
            best, w = t + p + q, (1.0, 0.0, 1.0, t, p, q)
    p2 = 2.0 + d * d - 2.0 * cab + 2.0 * d * (sb - sa)
    if p2 >= -_DTOL:  # RSR
        tmp = math.atan2(ca - cb, d - sa + sb)
        t, p, q = _mod2pi(alpha - tmp), math.sqrt(max(p2, 0.0)), _mod2pi(tmp - beta)
        if t + p + q < best:
            best, w = t + p + q, (-1.0, 0.0, -1.0, t, p, q)
    p2 = -2.0 + d * d + 2.0 * cab + 2.0 * d * (sa + sb)
    if p2 >= -_DTOL:  # LSR
        p = math.sqrt(max(p2, 0.0))
        tmp = math.atan2(-ca - cb, d + sa + sb) - math.atan2(-2.0, p)
        t, q = _mod2pi(tmp - alpha), _mod2pi(tmp - beta)
        if t + p + q < best:
            best, w = t + p + q, (1.0, 0.0, -1.0, t, p, q)
    p2 = -2.0 + d * d + 2.0 * cab - 2.0 * d * (sa + sb)
    if p2 >= -_DTOL:  # RSL
        p = math.sqrt(max(p2, 0.0))
        tmp = math.atan2(ca + cb, d - sa - sb) - math.atan2(2.0, p)
        t, q = _mod2pi(alpha - tmp), _mod2pi(beta - tmp)
        if t + p + q < best:
            best, w = t + p + q, (-1.0, 0.0, 1.0, t, p, q)
    cc = (6.0 - d * d + 2.0 * cab + 2.0 * d * (sa - sb)) / 8.0
    if abs(cc) <= 1.0 + _DTOL:  # RLR
        p = _mod2pi(_TWO_PI - math.acos(max(-1.0, min(1.0, cc))))
        t = _mod2pi(alpha - math.atan2(ca - cb, d - sa + sb) + 0.5 * p)
        q = _mod2pi(alpha - beta - t + p)
        if t + p + q < best:
            best, w = t + p + q, (-1.0, 1.0, -1.0, t, p, q)
    cc = (6.0 - d * d + 2.0 * cab + 2.0 * d * (sb - sa)) / 8.0
    if abs(cc) <= 1.0 + _DTOL:  # LRL
        p = _mod2pi(_TWO_PI - math.acos(max(-1.0, min(1.0, cc))))
        t = _mod2pi(-alpha - math.atan2(ca - cb, d + sa - sb) + 0.5 * p)
        q = _mod2pi(beta - alpha - t + p)
        if t + p + q < best:
            best, w = t + p + q, (1.0, -1.0, 1.0, t, p, q)
    return (w[0], w[1], w[2], w[3] * radius, w[4] * radius, w[5] * radius)


@_jit
def dubins_shot_free(x: float, y: float, yaw: float, scfg: np.ndarray, step: float,
                     ccfg: np.ndarray, offsets: np.ndarray, hit_distance: np.ndarray,
                     distance: Any, geo: np.ndarray, gidx: np.ndarray, word: np.ndarray) -> bool:
    """Whether the Dubins curve from (x, y, yaw) to the goal is free (``curve_free``); its
    word is left in ``word`` (5, 2)."""
    radius = scfg[S_RADIUS]
    w = dubins_word(x, y, yaw, scfg[S_GX], scfg[S_GY], scfg[S_GYAW], radius)
    for i in range(3):
        word[i, 0] = w[i]
        word[i, 1] = w[3 + i]
    return curve_free(x, y, yaw, word, 3, radius, step, ccfg, offsets, hit_distance, distance,
                      geo, gidx)


# --- Reeds-Shepp length: the base formulas of reeds_shepp.py, returning sum |segment| ---

@_jit
def _tau_omega(u: float, v: float, xi: float, eta: float, phi: float) -> tuple[float, float]:
    delta = _wrap(u - v)
    a = math.sin(u) - math.sin(delta)
    b = math.cos(u) - math.cos(delta) - 1.0
    t1 = math.atan2(eta * a - xi * b, xi * a + eta * b)
    t2 = 2.0 * (math.cos(delta) - math.cos(v) - math.cos(u)) + 3.0
    tau = _wrap(t1 + _PI) if t2 < 0 else _wrap(t1)
    return tau, _wrap(tau - u + v - phi)


@_jit
def _lpsplp(x: float, y: float, phi: float) -> tuple[float, float, float, float]:
    xx = x - math.sin(phi)
    yy = y - 1.0 + math.cos(phi)
    u = math.hypot(xx, yy)
    t = math.atan2(yy, xx)
    if t >= -_EPS:
        v = _wrap(phi - t)
        if v >= -_EPS:
            return abs(t) + abs(u) + abs(v), t, u, v
    return _NONE


@_jit
def _lpsprp(x: float, y: float, phi: float) -> tuple[float, float, float, float]:
    xx = x + math.sin(phi)
    yy = y - 1.0 - math.cos(phi)
    u1 = xx * xx + yy * yy
    t1 = math.atan2(yy, xx)
    if u1 >= 4.0:
        u = math.sqrt(u1 - 4.0)
        theta = math.atan2(2.0, u)
        t = _wrap(t1 + theta)
        v = _wrap(t - phi)
        if t >= -_EPS and v >= -_EPS:
            return abs(t) + abs(u) + abs(v), t, u, v
    return _NONE


@_jit
def _lprmlp(x: float, y: float, phi: float) -> tuple[float, float, float, float]:
    xi = x - math.sin(phi)
    eta = y - 1.0 + math.cos(phi)
    u1 = math.hypot(xi, eta)
    theta = math.atan2(eta, xi)
    if u1 <= 4.0:
        u = -2.0 * math.asin(0.25 * u1)
        t = _wrap(theta + 0.5 * u + _PI)
        v = _wrap(phi - t + u)
        if t >= -_EPS and u <= _EPS:
            return abs(t) + abs(u) + abs(v), t, u, v
    return _NONE


@_jit
def _lprupluprm(x: float, y: float, phi: float) -> tuple[float, float, float, float]:
    xi = x + math.sin(phi)
    eta = y - 1.0 - math.cos(phi)
    rho = 0.25 * (2.0 + math.hypot(xi, eta))
    if rho <= 1.0:
        u = math.acos(rho)
        t, v = _tau_omega(u, -u, xi, eta, phi)
        if t >= -_EPS and v <= _EPS:
            return abs(t) + 2.0 * abs(u) + abs(v), t, u, v
    return _NONE


@_jit
def _lprumlumrp(x: float, y: float, phi: float) -> tuple[float, float, float, float]:
    xi = x + math.sin(phi)
    eta = y - 1.0 - math.cos(phi)
    rho = (20.0 - xi * xi - eta * eta) / 16.0
    if 0.0 <= rho <= 1.0:
        u = -math.acos(rho)
        if u >= -_HALF_PI:
            t, v = _tau_omega(u, u, xi, eta, phi)
            if t >= -_EPS and v >= -_EPS:
                return abs(t) + 2.0 * abs(u) + abs(v), t, u, v
    return _NONE


@_jit
def _lprmsmlm(x: float, y: float, phi: float) -> tuple[float, float, float, float]:
    xi = x - math.sin(phi)
    eta = y - 1.0 + math.cos(phi)
    rho = math.hypot(xi, eta)
    theta = math.atan2(eta, xi)
    if rho >= 2.0:
        r = math.sqrt(rho * rho - 4.0)
        u = 2.0 - r
        t = _wrap(theta + math.atan2(r, -2.0))
        v = _wrap(phi - _HALF_PI - t)
        if t >= -_EPS and u <= _EPS and v <= _EPS:
            return abs(t) + _HALF_PI + abs(u) + abs(v), t, u, v
    return _NONE


@_jit
def _lprmsmrm(x: float, y: float, phi: float) -> tuple[float, float, float, float]:
    xi = x + math.sin(phi)
    eta = y - 1.0 - math.cos(phi)
    rho = math.hypot(-eta, xi)
    theta = math.atan2(xi, -eta)
    if rho >= 2.0:
        t = theta
        u = 2.0 - rho
        v = _wrap(t + _HALF_PI - phi)
        if t >= -_EPS and u <= _EPS and v <= _EPS:
            return abs(t) + _HALF_PI + abs(u) + abs(v), t, u, v
    return _NONE


@_jit
def _lprmslmrp(x: float, y: float, phi: float) -> tuple[float, float, float, float]:
    xi = x + math.sin(phi)
    eta = y - 1.0 - math.cos(phi)
    rho = math.hypot(xi, eta)
    if rho >= 2.0:
        u = 4.0 - math.sqrt(rho * rho - 4.0)
        if u <= _EPS:
            t = _wrap(math.atan2((4.0 - u) * xi - 2.0 * eta, -2.0 * xi + (u - 4.0) * eta))
            v = _wrap(t - phi)
            if t >= -_EPS and v >= -_EPS:
                return abs(t) + _PI + abs(u) + abs(v), t, u, v
    return _NONE


_NONE = (math.inf, 0.0, 0.0, 0.0)


@_jit
def _rs_base(x: float, y: float, phi: float) -> tuple[float, int, float, float, float]:
    """Shortest of the base formulas (and their 'backwards' variants) for one goal: (length,
    formula index of ``_rs_segments``, t, u, v); the first of equal lengths."""
    cp = math.cos(phi)
    sp = math.sin(phi)
    xb = x * cp + y * sp  # the goal as seen when driving the word in reverse order
    yb = x * sp - y * cp
    best = _NONE
    arg = -1
    for k in range(11):
        if k == 0:
            w = _lpsplp(x, y, phi)
        elif k == 1:
            w = _lpsprp(x, y, phi)
        elif k == 2:
            w = _lprmlp(x, y, phi)
        elif k == 3:
            w = _lprmlp(xb, yb, phi)
        elif k == 4:
            w = _lprupluprm(x, y, phi)
        elif k == 5:
            w = _lprumlumrp(x, y, phi)
        elif k == 6:
            w = _lprmsmlm(x, y, phi)
        elif k == 7:
            w = _lprmsmrm(x, y, phi)
        elif k == 8:
            w = _lprmsmlm(xb, yb, phi)
        elif k == 9:
            w = _lprmsmrm(xb, yb, phi)
        else:
            w = _lprmslmrp(x, y, phi)
        if w[0] < best[0]:
            best, arg = w, k
    return best[0], arg, best[1], best[2], best[3]


@_jit
def _rs_segments(k: int, t: float, u: float, v: float, flip: bool, reflect: bool,
                 out: np.ndarray) -> int:
    """The word of base formula ``k`` (``_rs_base``) with lengths t, u, v (in radii) as rows
    (steer +1 left / 0 straight / -1 right, signed length) of ``out`` (5, 2), time-flipped
    (every length negated) and reflected (left and right swapped) as asked; returns the
    number of segments (the same words as reeds_shepp.py)."""
    q = _HALF_PI
    if k == 0:
        n, st, ln = 3, (1.0, 0.0, 1.0, 0.0, 0.0), (t, u, v, 0.0, 0.0)
    elif k == 1:
        n, st, ln = 3, (1.0, 0.0, -1.0, 0.0, 0.0), (t, u, v, 0.0, 0.0)
    elif k == 2:
        n, st, ln = 3, (1.0, -1.0, 1.0, 0.0, 0.0), (t, u, v, 0.0, 0.0)
    elif k == 3:
        n, st, ln = 3, (1.0, -1.0, 1.0, 0.0, 0.0), (v, u, t, 0.0, 0.0)
    elif k == 4:
        n, st, ln = 4, (1.0, -1.0, 1.0, -1.0, 0.0), (t, u, -u, v, 0.0)
    elif k == 5:
        n, st, ln = 4, (1.0, -1.0, 1.0, -1.0, 0.0), (t, u, u, v, 0.0)
    elif k == 6:
        n, st, ln = 4, (1.0, -1.0, 0.0, 1.0, 0.0), (t, -q, u, v, 0.0)
    elif k == 7:
        n, st, ln = 4, (1.0, -1.0, 0.0, -1.0, 0.0), (t, -q, u, v, 0.0)
    elif k == 8:
        n, st, ln = 4, (1.0, 0.0, -1.0, 1.0, 0.0), (v, u, -q, t, 0.0)
    elif k == 9:
        n, st, ln = 4, (-1.0, 0.0, -1.0, 1.0, 0.0), (v, u, -q, t, 0.0)
    else:
        n, st, ln = 5, (1.0, -1.0, 0.0, 1.0, -1.0), (t, -q, u, -q, v)
    m = 0
    for i in range(n):
        if abs(ln[i]) <= 1e-12:
            continue
        out[m, 0] = -st[i] if reflect else st[i]
        out[m, 1] = -ln[i] if flip else ln[i]
        m += 1
    return m


@_jit
def _rs_best(sx: float, sy: float, syaw: float, gx: float, gy: float, gyaw: float,
             radius: float) -> tuple[float, int, float, float, float, int]:
    """The shortest word under time-flip and reflection: (length in radii, formula, t, u,
    v, symmetry 0 none / 1 flip / 2 reflect / 3 both)."""
    dx = gx - sx
    dy = gy - sy
    c = math.cos(syaw)
    s = math.sin(syaw)
    x = (c * dx + s * dy) / radius
    y = (-s * dx + c * dy) / radius
    phi = _wrap(gyaw - syaw)
    best = _rs_base(x, y, phi)
    sym = 0
    for k in range(1, 4):
        if k == 1:
            w = _rs_base(-x, y, -phi)  # time-flip
        elif k == 2:
            w = _rs_base(x, -y, -phi)  # reflection
        else:
            w = _rs_base(-x, -y, phi)  # both
        if w[0] < best[0]:
            best, sym = w, k
    return best[0], best[1], best[2], best[3], best[4], sym


@_jit
def reeds_shepp_length(sx: float, sy: float, syaw: float, gx: float, gy: float, gyaw: float,
                       radius: float) -> float:
    """Length (m) of the shortest Reeds-Shepp path (same as reeds_shepp.py): the base
    formulas under time-flip and reflection."""
    return _rs_best(sx, sy, syaw, gx, gy, gyaw, radius)[0] * radius


@_jit
def reeds_shepp_word(sx: float, sy: float, syaw: float, gx: float, gy: float, gyaw: float,
                     radius: float, out: np.ndarray) -> int:
    """The shortest Reeds-Shepp word into ``out`` (5, 2) as (steer, signed length in m) rows;
    returns the number of segments (0 when the poses are the same, -1 when no word fits:
    never, for Reeds-Shepp curves always exist)."""
    b = _rs_best(sx, sy, syaw, gx, gy, gyaw, radius)
    if b[1] < 0:
        return -1
    n = _rs_segments(b[1], b[2], b[3], b[4], b[5] == 1 or b[5] == 3, b[5] >= 2, out)
    for i in range(n):
        out[i, 1] *= radius
    return n


@_jit
def curve_free(x: float, y: float, yaw: float, word: np.ndarray, n: int, radius: float,
               step: float, ccfg: np.ndarray, offsets: np.ndarray, hit_distance: np.ndarray,
               distance: Any, geo: np.ndarray, gidx: np.ndarray) -> bool:
    """Whether the curve of ``n`` segments (rows (steer, signed length m) of ``word``) from
    (x, y, yaw) is free, sampled exactly like ``CurvePath.sample`` (every segment in
    ceil(|length| / step) equal steps), the motion between samples included, stopping at the
    first collision."""
    n_circles = offsets.shape[0]
    cache = new_chain_cache(n_circles)
    total = 1  # the start, then every sample
    for seg in range(n):
        if abs(word[seg, 1]) >= 1e-12:
            total += max(1, math.ceil(abs(word[seg, 1]) / step - 1e-9))
    buf = new_chain_buffer(total, n_circles)
    while not begin_chain(x, y, yaw, ccfg, offsets, distance, cache):
        compute_tile(distance, int(cache[CACHE_TILE]))
    buffer_pose(buf, 0, x, y, yaw, math.cos(yaw), math.sin(yaw), cache, CACHE_ROWS, n_circles)
    j = 1
    # Every sample pose first (stopping at the first that collides), then the motions.
    for seg in range(n):
        length = word[seg, 1]
        if abs(length) < 1e-12:
            continue
        m = max(1, math.ceil(abs(length) / step - 1e-9))
        kappa = word[seg, 0] / radius
        for k in range(1, m + 1):
            dist = length * k / m
            if abs(kappa) < 1e-12:
                pc = math.cos(yaw)
                ps = math.sin(yaw)
                px = x + dist * pc
                py = y + dist * ps
                pyaw = yaw
            else:
                pyaw = yaw + kappa * dist
                pc = math.cos(pyaw)
                ps = math.sin(pyaw)
                px = x + (ps - math.sin(yaw)) / kappa
                py = y - (pc - math.cos(yaw)) / kappa
            while True:
                code = pose_free_cs(px, py, pc, ps, ccfg, offsets, hit_distance, distance, geo,
                                    gidx, cache)
                if code != NEED_TILE:
                    break
                compute_tile(distance, int(cache[CACHE_TILE]))
            if code == HIT:
                return False
            buffer_pose(buf, j, px, py, pyaw, pc, ps, cache, CACHE_ROWS + n_circles, n_circles)
            j += 1
        # The next segment starts from this one's exact end.
        if abs(kappa) < 1e-12:
            x, y = x + length * math.cos(yaw), y + length * math.sin(yaw)
        else:
            nyaw = yaw + kappa * length
            x = x + (math.sin(nyaw) - math.sin(yaw)) / kappa
            y = y - (math.cos(nyaw) - math.cos(yaw)) / kappa
            yaw = nyaw
    return motions_free(buf, j, ccfg, offsets, geo, gidx, cache)


# --- the search ---

@_jit
def _heuristic(x: float, y: float, yaw: float, scfg: np.ndarray, reverse: bool,
               hdist: Any) -> float:
    """h = max(non-holonomic length without obstacles, holonomic length with obstacles)."""
    col = math.floor((x - scfg[S_HX0]) / scfg[S_HCELL])
    row = math.floor((y - scfg[S_HY0]) / scfg[S_HCELL])
    hh = holo_value(hdist, row, col)  # inf off the grid; settled on first use
    if hh == math.inf:
        return math.inf
    if reverse:
        nh = reeds_shepp_length(x, y, yaw, scfg[S_GX], scfg[S_GY], scfg[S_GYAW],
                                scfg[S_RADIUS])
    else:
        nh = dubins_length(x, y, yaw, scfg[S_GX], scfg[S_GY], scfg[S_GYAW], scfg[S_RADIUS])
    return max(nh, hh - scfg[S_HSLACK])


@_jit_bare
def _key(x: float, y: float, yaw: float, scfg: np.ndarray, icfg: np.ndarray) -> int:
    """Closed-set index of (cell x, cell y, heading bin); -1 outside the grid."""
    cell = scfg[S_CELL]
    col = math.floor((x - scfg[S_BX0]) / cell)
    row = math.floor((y - scfg[S_BY0]) / cell)
    if col < 0 or row < 0 or col >= icfg[I_NCOL] or row >= icfg[I_NROW]:
        return -1
    bins = icfg[I_BINS]
    b = int(_mod2pi(yaw) / (_TWO_PI / bins)) % bins
    return (row * icfg[I_NCOL] + col) * bins + b


@_jit_bare
def _less(hf: np.ndarray, hn: np.ndarray, i: int, j: int) -> bool:
    # (f, h, node) order, as Python's heapq of tuples.
    if hf[i, 0] != hf[j, 0]:
        return hf[i, 0] < hf[j, 0]
    if hf[i, 1] != hf[j, 1]:
        return hf[i, 1] < hf[j, 1]
    return hn[i] < hn[j]


@_jit_bare
def _swap(hf: np.ndarray, hn: np.ndarray, i: int, j: int) -> None:
    f0, f1, n = hf[i, 0], hf[i, 1], hn[i]
    hf[i, 0], hf[i, 1], hn[i] = hf[j, 0], hf[j, 1], hn[j]
    hf[j, 0], hf[j, 1], hn[j] = f0, f1, n


@_jit_bare
def _push(hf: np.ndarray, hn: np.ndarray, size: int, f: float, h: float, node: int) -> int:
    i = size
    hf[i, 0] = f
    hf[i, 1] = h
    hn[i] = node
    while i > 0:
        up = (i - 1) // 2
        if _less(hf, hn, i, up):
            _swap(hf, hn, i, up)
            i = up
        else:
            break
    return size + 1


@_jit_bare
def _pop(hf: np.ndarray, hn: np.ndarray, size: int) -> int:
    """Moves the smallest entry to index ``size - 1``; returns the new size."""
    last = size - 1
    _swap(hf, hn, 0, last)
    i = 0
    while True:
        a = 2 * i + 1
        if a >= last:
            break
        b = a + 1
        m = b if (b < last and _less(hf, hn, b, a)) else a
        if _less(hf, hn, m, i):
            _swap(hf, hn, m, i)
            i = m
        else:
            break
    return last


# --- the closed set and the best g per cell: a hash table sized by the search ---
# Open addressing with linear probing over three arrays of a power-of-two length: ``hkeys``
# (the cell key, -1 where empty), ``hg`` (the best g met there) and ``hclosed`` (expanded).
# The caller keeps the table at least twice as long as the node arrays: every entry belongs
# to a node (the start's, or the successor that set its g), so the load stays <= 1/2. A flat
# array over the bounds x heading bins (until this release) cost 93 MB at 400 m.

@_jit
def new_cell_table(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An empty table of ``n`` slots (a power of two)."""
    return np.full(n, -1, dtype=np.int64), np.full(n, np.inf), np.zeros(n, dtype=np.bool_)


@_jit_bare
def _slot(hkeys: np.ndarray, key: int) -> int:
    """The slot holding ``key``, or the empty slot where it would go."""
    mask = hkeys.shape[0] - 1
    i = (key * 2654435761) & mask
    while True:
        k = hkeys[i]
        if k == key or k == -1:
            return i
        i = (i + 1) & mask


@_jit
def grown_cell_table(hkeys: np.ndarray, hg: np.ndarray, hclosed: np.ndarray, n: int
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The same entries in a table of ``n`` slots (a power of two)."""
    keys, g, closed = new_cell_table(n)
    for i in range(hkeys.shape[0]):
        if hkeys[i] >= 0:
            j = _slot(keys, hkeys[i])
            keys[j], g[j], closed[j] = hkeys[i], hg[i], hclosed[i]
    return keys, g, closed


@_jit
def search_init(st: np.ndarray, nodes: np.ndarray, links: np.ndarray, hf: np.ndarray,
                hn: np.ndarray, hkeys: np.ndarray, hg: np.ndarray, scfg: np.ndarray,
                icfg: np.ndarray, hdist: np.ndarray) -> float:
    """Puts the start node on the open list; returns its heuristic (inf: unreachable)."""
    x, y, yaw = scfg[S_SX], scfg[S_SY], scfg[S_SYAW]
    h = _heuristic(x, y, yaw, scfg, icfg[I_REVERSE] != 0, hdist)
    nodes[0, 0], nodes[0, 1], nodes[0, 2], nodes[0, 3] = x, y, yaw, 0.0
    links[0, 0], links[0, 1] = -1, -1
    st[T_NODES] = 1
    st[T_HEAP] = _push(hf, hn, 0, scfg[S_WEIGHT] * h, h, 0)
    st[T_EXPANDED] = 0
    st[T_SINCE_SHOT] = icfg[I_INTERVAL]  # shoot at the start node at once
    st[T_PENDING] = -1
    st[T_IN_GOAL] = 0
    k = _key(x, y, yaw, scfg, icfg)
    if k >= 0:
        j = _slot(hkeys, k)
        hkeys[j], hg[j] = k, 0.0
    return h


@_jit
def search_run(
    st: np.ndarray, nodes: np.ndarray, links: np.ndarray, hf: np.ndarray, hn: np.ndarray,
    hkeys: np.ndarray, hg: np.ndarray, hclosed: np.ndarray, closed_order: np.ndarray,
    scfg: np.ndarray, icfg: np.ndarray, hdist: np.ndarray,
    prim_end: np.ndarray, prim_cost: np.ndarray, prim_dir: np.ndarray, prim_steer: np.ndarray,
    prim_samples: np.ndarray,
    ccfg: np.ndarray, offsets: np.ndarray, hit_distance: np.ndarray, distance: Any,
    geo: np.ndarray, gidx: np.ndarray, shot: np.ndarray, max_steps: int,
) -> int:
    """Runs the weighted Hybrid A* (eq. 5: pop the smallest f = g + w h) until one of the
    return codes of the module docstring. ``nodes`` (cap, 4) hold x, y, yaw, g; ``links``
    (cap, 2) the parent and primitive index; ``hf`` (cap, 2) / ``hn`` (cap,) the heap of
    (f, h) and node; ``hkeys`` / ``hg`` / ``hclosed`` the cell table (``new_cell_table``,
    at least twice as long as ``nodes``)."""
    weight = scfg[S_WEIGHT]
    reverse = icfg[I_REVERSE] != 0
    n_prims = prim_end.shape[0]
    n_samples = prim_samples.shape[1]
    cap = nodes.shape[0]
    steps = 0
    n_circles = offsets.shape[0]
    cache = new_chain_cache(n_circles)  # the checks' state along one primitive
    buf = new_chain_buffer(n_samples + 1, n_circles)  # the node, then the primitive's poses
    while True:
        node = st[T_PENDING]
        if node < 0:
            # --- pop the next node
            if st[T_EXPANDED] >= icfg[I_MAX_EXPANSIONS]:
                return CAPPED
            if steps >= max_steps:
                return PAUSED
            # A full expansion adds at most n_prims nodes: make room first.
            if st[T_NODES] + n_prims > cap:
                return FULL
            found = False
            while st[T_HEAP] > 0:
                st[T_HEAP] = _pop(hf, hn, st[T_HEAP])
                cand = hn[st[T_HEAP]]
                k = _key(nodes[cand, 0], nodes[cand, 1], nodes[cand, 2], scfg, icfg)
                if k >= 0:
                    j = _slot(hkeys, k)
                    if hkeys[j] == k and hclosed[j]:
                        continue
                    hkeys[j] = k  # present already (its node set its g)
                    hclosed[j] = True
                node = cand
                found = True
                break
            if not found:
                return EXHAUSTED
            closed_order[st[T_EXPANDED]] = node
            st[T_EXPANDED] += 1
            steps += 1
            h = hf[st[T_HEAP], 1]
            # Analytic expansion: every node near the goal, else on a schedule that tightens
            # as the goal gets closer (h / (2 d) expansions between shots, at most N_I,max).
            st[T_SINCE_SHOT] += 1
            interval = min(icfg[I_INTERVAL], max(1, int(h / (2.0 * scfg[S_STEP]))))
            x, y, yaw = nodes[node, 0], nodes[node, 1], nodes[node, 2]
            dx = x - scfg[S_GX]
            dy = y - scfg[S_GY]
            in_goal = (dx * dx + dy * dy <= scfg[S_GOAL_TOL2]
                       and abs(_wrap(yaw - scfg[S_GYAW])) <= scfg[S_GOAL_TOL])
            if in_goal or st[T_SINCE_SHOT] >= interval:
                st[T_SINCE_SHOT] = 0
                st[T_PENDING] = node
                st[T_IN_GOAL] = 1 if in_goal else 0
                st[T_SHOT_FREE] = 0
                # Shoot here (Dubins forward, Reeds-Shepp with reverse; the word is left in
                # ``shot``), and go back to Python only for a free curve (to build it) or a
                # node in the goal region (gentler curves, a bent last motion, the region).
                if reverse:
                    n_seg = reeds_shepp_word(x, y, yaw, scfg[S_GX], scfg[S_GY], scfg[S_GYAW],
                                             scfg[S_RADIUS], shot)
                    free = n_seg >= 0 and curve_free(
                        x, y, yaw, shot, n_seg, scfg[S_RADIUS], scfg[S_COLLISION_STEP], ccfg,
                        offsets, hit_distance, distance, geo, gidx)
                    st[T_SHOT_SEGMENTS] = max(n_seg, 0)
                else:
                    free = dubins_shot_free(x, y, yaw, scfg, scfg[S_COLLISION_STEP], ccfg,
                                            offsets, hit_distance, distance, geo, gidx, shot)
                    st[T_SHOT_SEGMENTS] = 3
                if free:
                    st[T_SHOT_FREE] = 1
                    return WANT_SHOT
                if in_goal and (reverse or links[node, 0] >= 0):
                    return WANT_SHOT
        st[T_PENDING] = -1
        if st[T_NODES] + n_prims > cap:
            st[T_PENDING] = node
            return FULL
        # --- successors from the primitive table, rotated into the node's frame
        x, y, yaw, g_parent = nodes[node, 0], nodes[node, 1], nodes[node, 2], nodes[node, 3]
        c = math.cos(yaw)
        s = math.sin(yaw)
        p_parent = links[node, 1]
        while not begin_chain(x, y, yaw, ccfg, offsets, distance, cache):
            compute_tile(distance, int(cache[CACHE_TILE]))
        buffer_pose(buf, 0, x, y, yaw, c, s, cache, CACHE_ROWS, n_circles)
        dir_parent = prim_dir[p_parent] if p_parent >= 0 else 0
        steer_parent = prim_steer[p_parent] if p_parent >= 0 else 0.0
        for i in range(n_prims):
            nx_ = x + c * prim_end[i, 0] - s * prim_end[i, 1]
            ny_ = y + s * prim_end[i, 0] + c * prim_end[i, 1]
            nyaw = yaw + prim_end[i, 2]
            nk = _key(nx_, ny_, nyaw, scfg, icfg)
            if nk < 0:
                continue
            slot = _slot(hkeys, nk)
            if hkeys[slot] == nk and hclosed[slot]:
                continue
            g = g_parent + prim_cost[i]
            if dir_parent != 0 and prim_dir[i] != dir_parent:
                g += scfg[S_DIR_CHANGE]
            if scfg[S_STEER_CHANGE] != 0.0:
                g += scfg[S_STEER_CHANGE] * abs(prim_steer[i] - steer_parent) / scfg[S_MAX_STEER]
            if hkeys[slot] == nk and g >= hg[slot]:
                continue
            ok = True
            for jj in range(n_samples):
                # From the primitive's end back: where it runs into something, its far end
                # usually does, and one check rejects it.
                j = n_samples - 1 - jj
                lx = prim_samples[i, j, 0]
                ly = prim_samples[i, j, 1]
                px = x + c * lx - s * ly
                py = y + s * lx + c * ly
                pyaw = yaw + prim_samples[i, j, 2]
                pc = math.cos(pyaw)
                ps = math.sin(pyaw)
                while True:
                    code = pose_free_cs(px, py, pc, ps, ccfg, offsets, hit_distance, distance,
                                        geo, gidx, cache)
                    if code != NEED_TILE:
                        break
                    compute_tile(distance, int(cache[CACHE_TILE]))
                if code == HIT:
                    ok = False
                    break
                buffer_pose(buf, j + 1, px, py, pyaw, pc, ps, cache, CACHE_ROWS + n_circles,
                            n_circles)
            # Every pose first, then the motions between them (a corner can sweep past a
            # vertex between two samples): the same verdict, the motions only where it is
            # still open.
            if not ok or not motions_free(buf, n_samples + 1, ccfg, offsets, geo, gidx, cache):
                continue
            hn_ = _heuristic(nx_, ny_, nyaw, scfg, reverse, hdist)
            if hn_ == math.inf:
                continue
            hkeys[slot], hg[slot] = nk, g
            m = st[T_NODES]
            nodes[m, 0], nodes[m, 1], nodes[m, 2], nodes[m, 3] = nx_, ny_, nyaw, g
            links[m, 0], links[m, 1] = node, i
            st[T_NODES] = m + 1
            st[T_HEAP] = _push(hf, hn, st[T_HEAP], g + weight * hn_, hn_, m)
