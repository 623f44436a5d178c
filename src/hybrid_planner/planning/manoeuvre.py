"""Leaving a tight pocket: a holonomic path refined into Reeds-Shepp pieces (Laumond et al.,
"A motion planner for nonholonomic mobile robots", IEEE T-RA 10(5), 1994).

A parked car in a slot barely longer than itself (TPCAP Case 7: 5.19 m for 4.689 m) has a
corridor of free poses out of the slot, but crossing it takes strokes of a few centimetres,
which a search with fixed primitive lengths cannot make (docs/planner.md). A car that may
reverse is small-time locally controllable, so any collision-free *holonomic* path (the car
moved and turned freely) with some clearance left can be followed by a car: replace it by
the shortest Reeds-Shepp curve between its ends, and where that collides, split the
holonomic path in two and try again on each half; the pieces get shorter and stay ever
closer to the holonomic path, so the recursion ends.

Here: a compiled Dijkstra over a local grid of poses around the pocket's pose (its frame:
``_STEP_M`` along and across, ``_STEP_DEG`` in heading) whose cells are free when the bare
footprint's exact clearance exceeds the margin by ``_SLACK_M``, the step cost growing as the
clearance shrinks, until a pose with ``_ESCAPE_M`` more clearance than the margin is reached;
then the refinement, every piece checked like the search's motions (``curve_free``). Budgets
are counts (cells, curves), not wall clock.
"""

from __future__ import annotations

import math

import numpy as np

from ..geometry import FloatArray
from . import _kernels
from . import _search_kernel as K
from ._kernels import _jit
from .collision import FootprintChecker
from .curves import CurvePath

# numba's disk cache of this file's kernels holds the _kernels code they call but checks only
# this file: _kernels revision 7 (cheap rejections before square roots; cos, sin once per
# pose; one root per rectangle-segment distance; remainders only out of range; geometry in
# two flat arrays; the obstacles' box; lower bounds of the clearances; chains checked poses
# first; revision 8: a line test per boundary segment in the exact check); _field revision
# 7 (holonomic neighbours tested inline; rows swept; integer envelope; rows straight into
# the tiles; bucket-queue flood)

_STEP_M = 0.02  # grid step along and across the pocket pose (m)
_STEP_DEG = 1.0  # grid step in heading (deg)
_REACH_M = 4.0  # the grid spans +- this along and across (m)
_REACH_DEG = 60.0  # and +- this in heading (deg)
_SLACK_M = 0.01  # a cell is free with this much clearance beyond the margin
_ESCAPE_M = 0.3  # the holonomic path ends where the clearance exceeds the margin by this
_CLEARANCE_COST_M = 0.05  # step cost x (1 + this / (clearance - margin))
_ROTATION_M = 0.05  # a degree of turn costs like this many metres
_MAX_DEPTH = 14  # halvings of one holonomic step before the refinement gives up
_SAMPLE_M = 0.05  # sampling of the refined pieces' check (m)


@_jit
def _holonomic_escape(px: float, py: float, pyaw: float, nu: int, nv: int, npsi: int,
                      step: float, dpsi: float, slack: float, escape: float,
                      clearance_cost: float, rotation_m: float, max_cells: int,
                      ccfg: np.ndarray, geo: np.ndarray, gidx: np.ndarray) -> np.ndarray:
    """Dijkstra from the centre cell (the pose (px, py, pyaw)) over the grid of poses
    (i, j, k) -> (u, v, psi) = ((i - nu) step, (j - nv) step, (k - npsi) dpsi) in the pose's
    frame, 26-connected, to the first cell with ``escape`` clearance beyond both margins.
    Returns the cells' poses (N, 3) from the centre to that cell; empty when none is met
    within ``max_cells`` settled cells."""
    su, sv, sk = 2 * nu + 1, 2 * nv + 1, 2 * npsi + 1
    c0 = math.cos(pyaw)
    s0 = math.sin(pyaw)
    m_obs = ccfg[_kernels.C_MOBS]
    m_bnd = ccfg[_kernels.C_MBND]
    clear: dict[int, float] = {}  # cell -> clearance beyond the margins (lazily), -1: blocked
    best: dict[int, float] = {}
    prev: dict[int, int] = {}
    heap_f = np.empty(1024)
    heap_n = np.empty(1024, dtype=np.int64)
    size = 0
    start = (npsi * sv + nv) * su + nu
    best[start] = 0.0
    prev[start] = -1
    heap_f[0] = 0.0
    heap_n[0] = start
    size = 1
    settled = 0
    goal = -1
    while size > 0 and settled < max_cells:
        # pop the smallest
        f = heap_f[0]
        cell = heap_n[0]
        size -= 1
        heap_f[0] = heap_f[size]
        heap_n[0] = heap_n[size]
        i = 0
        while True:
            a = 2 * i + 1
            if a >= size:
                break
            b = a + 1
            m = b if (b < size and heap_f[b] < heap_f[a]) else a
            if heap_f[m] < heap_f[i]:
                heap_f[m], heap_f[i] = heap_f[i], heap_f[m]
                heap_n[m], heap_n[i] = heap_n[i], heap_n[m]
                i = m
            else:
                break
        if f > best[cell]:
            continue
        settled += 1
        if cell != start and clear[cell] >= escape:
            goal = cell
            break
        ci = cell % su
        cj = (cell // su) % sv
        ck = cell // (su * sv)
        for di in range(-1, 2):
            for dj in range(-1, 2):
                for dk in range(-1, 2):
                    if di == 0 and dj == 0 and dk == 0:
                        continue
                    i2, j2, k2 = ci + di, cj + dj, ck + dk
                    if i2 < 0 or j2 < 0 or k2 < 0 or i2 >= su or j2 >= sv or k2 >= sk:
                        continue
                    nb = (k2 * sv + j2) * su + i2
                    if nb in clear:
                        cl = clear[nb]
                    else:
                        u = (i2 - nu) * step
                        v = (j2 - nv) * step
                        yaw = pyaw + (k2 - npsi) * dpsi
                        x = px + c0 * u - s0 * v
                        y = py + s0 * u + c0 * v
                        cap = max(m_obs, m_bnd) + escape + 0.1
                        co, cb = _kernels.clearances(x, y, yaw, ccfg, geo, gidx, cap, cap)
                        cl = min(co - m_obs, cb - m_bnd)
                        if cl < slack:
                            cl = -1.0
                        clear[nb] = cl
                    if cl < 0.0:
                        continue
                    length = math.sqrt((di * step) ** 2 + (dj * step) ** 2
                                       + (dk * rotation_m) ** 2)
                    g = f + length * (1.0 + clearance_cost / cl)
                    if nb in best and best[nb] <= g:
                        continue
                    best[nb] = g
                    prev[nb] = cell
                    if size >= heap_f.shape[0]:
                        grown_f = np.empty(2 * heap_f.shape[0])
                        grown_n = np.empty(2 * heap_f.shape[0], dtype=np.int64)
                        grown_f[:size] = heap_f[:size]
                        grown_n[:size] = heap_n[:size]
                        heap_f, heap_n = grown_f, grown_n
                    i = size
                    heap_f[i] = g
                    heap_n[i] = nb
                    size += 1
                    while i > 0:
                        up = (i - 1) // 2
                        if heap_f[i] < heap_f[up]:
                            heap_f[i], heap_f[up] = heap_f[up], heap_f[i]
                            heap_n[i], heap_n[up] = heap_n[up], heap_n[i]
                            i = up
                        else:
                            break
    if goal < 0:
        return np.zeros((0, 3))
    count = 0
    cell = goal
    while cell >= 0:
        count += 1
        cell = prev[cell]
    out = np.empty((count, 3))
    cell = goal
    r = count - 1
    while cell >= 0:
        ci = cell % su
        cj = (cell // su) % sv
        ck = cell // (su * sv)
        u = (ci - nu) * step
        v = (cj - nv) * step
        out[r, 0] = px + c0 * u - s0 * v
        out[r, 1] = py + s0 * u + c0 * v
        out[r, 2] = pyaw + (ck - npsi) * dpsi
        r -= 1
        cell = prev[cell]
    out[0, 0], out[0, 1], out[0, 2] = px, py, pyaw
    return out


def escape_path(pose: FloatArray, checker: FootprintChecker, radius: float,
                max_cells: int, max_curves: int) -> list[CurvePath] | None:
    """Reeds-Shepp pieces (in order, each from the previous one's end) from ``pose`` out of
    its pocket to a pose with ``_ESCAPE_M`` clearance beyond the margins, or None when the
    holonomic search or the refinement runs out of its budget (``max_cells`` settled cells,
    ``max_curves`` curves tried)."""
    kargs = checker.kernel_args
    ccfg = kargs[0]
    obstacle_args = (kargs[4], kargs[5])  # geo, gidx
    nu = nv = round(_REACH_M / _STEP_M)
    npsi = round(_REACH_DEG / _STEP_DEG)
    holo = _holonomic_escape(float(pose[0]), float(pose[1]), float(pose[2]), nu, nv, npsi,
                             _STEP_M, math.radians(_STEP_DEG), _SLACK_M, _ESCAPE_M,
                             _CLEARANCE_COST_M, _ROTATION_M, max_cells, ccfg, *obstacle_args)
    if len(holo) < 2:
        return None
    word = np.zeros((5, 2))
    tried = 0

    def shot(a: FloatArray, b: FloatArray) -> CurvePath | None:
        nonlocal tried
        tried += 1
        n = K.reeds_shepp_word(*a, *b, radius, word)
        if n < 0 or not K.curve_free(*a, word, n, radius, _SAMPLE_M, *kargs):
            return None
        return CurvePath(tuple((int(word[i, 0]), float(word[i, 1])) for i in range(n)),
                         radius)

    def halves(a: FloatArray, b: FloatArray, depth: int) -> list[CurvePath] | None:
        # One holonomic step a -> b (poses interpolated linearly, heading the short way).
        if tried >= max_curves:
            return None
        curve = shot(a, b)
        if curve is not None:
            return [curve]
        if depth >= _MAX_DEPTH:
            return None
        mid = 0.5 * (a + b)
        mid[2] = a[2] + 0.5 * math.remainder(float(b[2] - a[2]), math.tau)
        first = halves(a, mid, depth + 1)
        second = halves(mid, b, depth + 1) if first is not None else None
        return None if first is None or second is None else first + second

    def span(i: int, j: int) -> list[CurvePath] | None:
        # The holonomic path's cells i..j: one curve if it is free, else split at the middle
        # cell, down to single steps.
        if tried >= max_curves:
            return None
        curve = shot(holo[i], holo[j])
        if curve is not None:
            return [curve]
        if j - i == 1:
            return halves(holo[i], holo[j], 1)
        m = (i + j) // 2
        first = span(i, m)
        second = span(m, j) if first is not None else None
        return None if first is None or second is None else first + second

    return span(0, len(holo) - 1)


def sample_pieces(start: FloatArray, pieces: list[CurvePath], step_m: float
                  ) -> tuple[FloatArray, FloatArray]:
    """Poses (M, 3) and directions (M,) along the pieces from ``start``."""
    poses = [np.asarray(start, float).reshape(1, 3)]
    dirs: list[FloatArray] = []
    at = (float(start[0]), float(start[1]), float(start[2]))
    for curve in pieces:
        p, d = curve.sample(at, step_m)
        if not dirs:
            dirs.append(d[:1])
        poses.append(p[1:])
        dirs.append(d[1:])
        at = (float(p[-1, 0]), float(p[-1, 1]), float(p[-1, 2]))
    return np.concatenate(poses), np.concatenate(dirs) if dirs else np.ones(1)


def reversed_path(path: FloatArray, directions: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The same motion driven the other way in time: poses in reverse order, every direction
    flipped (the motion that reached pose i + 1 now leaves it backwards)."""
    path = np.asarray(path)[::-1].copy()
    d = np.asarray(directions)
    out = np.empty(len(d))
    out[1:] = -d[:0:-1]
    out[0] = out[1] if len(d) > 1 else -d[0]
    return path, out
