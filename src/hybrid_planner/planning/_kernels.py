"""Compiled inner loops (numba, cached on disk) of the footprint checks.

The exact check tests a grown footprint rectangle against every segment and vertex near it; in
numpy that costs ~100 us a call in array set-up alone, in a compiled loop ~1 us. The fast check
looks the footprint's covering circles up in the obstacle distance field. Both are here as
scalar functions that the compiled search (``_search_kernel.py``) calls per pose, and as array
functions for the Python side (analytic curves, smoothed paths). The loops are plain Python
when numba is missing (same results, much slower).

The collision data travel as one float vector ``ccfg`` (indices ``C_*`` below) and a tuple of
arrays, built once per planner call by ``FootprintChecker``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ._compile import HAVE_NUMBA as HAVE_NUMBA  # re-exported
from ._compile import _jit, _jit_bare
from ._field import F_NTX, F_NX, F_NY, I_DONE, TILE, compute_tile

# numba's disk cache of this file's kernels holds the _field code they call (and its TILE)
# but is invalidated only when this file changes: bump with every change of _field.py.
# _field revision 8 (holonomic neighbours tested inline; column distances swept by rows;
# integer envelope; rows straight into the tiles; bucket-queue passage flood)

# What the bare pose checks return (``_jit_bare``: no reference counts, no allocation).
HIT = 0  # the pose (or the motion to it) collides
FREE = 1
NEED_TILE = 2  # a distance tile is still to be computed: ``cache[CACHE_TILE]``, then retry

# Indices into ``ccfg``.
C_CLEAR = 0  # distance above which every circle is surely clear (m)
C_FX0 = 1  # origin of the distance field (m)
C_FY0 = 2
C_RES = 3  # its cell size (m)
C_LENGTH = 4  # vehicle length, width, rear overhang (m)
C_WIDTH = 5
C_REAR = 6
C_MOBS = 7  # margin towards obstacles (R_coll) and towards boundaries and bounds (m)
C_MBND = 8
C_X0 = 9  # the bounds (m)
C_Y0 = 10
C_X1 = 11
C_Y1 = 12
C_BX0 = 13  # origin, cell size (m) and columns / rows of the obstacle buckets
C_BY0 = 14
C_BCELL = 15
C_BNX = 16
C_BNY = 17
C_SWEEP_TOL = 18  # clearance the motion between two checked poses may give up (m)
C_LB_OFFSET = 19  # circle radius + a cell diagonal: field distance minus this <= clearance
C_OX0 = 20  # bounding box of every obstacle segment and vertex, grown by 1e-9 m (an empty
C_OY0 = 21  # box, min > max, when there are none): a footprint whose box, grown by what a
C_OX1 = 22  # check looks for, misses it meets no obstacle, and the bucket walk is skipped
C_OY1 = 23
C_SIZE = 24


@_jit_bare
def _segment_meets(cx: float, cy: float, c: float, s: float, hl: float, hw: float, ax: float,
                   ay: float, bx: float, by: float) -> bool:
    """Whether the segment a-b meets the rectangle (centre, axis (c, s), half extents):
    clipped in the rectangle's frame (Liang-Barsky), which covers crossings and segments
    lying wholly inside."""
    ax -= cx
    ay -= cy
    bx -= cx
    by -= cy
    u0 = c * ax + s * ay
    v0 = -s * ax + c * ay
    du = c * bx + s * by - u0
    dv = -s * bx + c * by - v0
    t0, t1 = 0.0, 1.0
    for k in range(4):
        if k == 0:
            p, q = -du, u0 + hl
        elif k == 1:
            p, q = du, hl - u0
        elif k == 2:
            p, q = -dv, v0 + hw
        else:
            p, q = dv, hw - v0
        if p == 0.0:
            if q < 0.0:
                return False
        else:
            r = q / p
            if p < 0.0:
                if r > t1:
                    return False
                if r > t0:
                    t0 = r
            else:
                if r < t0:
                    return False
                if r < t1:
                    t1 = r
    return True


@_jit_bare
def rect_touches(cx: float, cy: float, c: float, s: float, hl: float, hw: float,
                 segments: np.ndarray, vertices: np.ndarray) -> bool:
    """Whether the rectangle with centre (cx, cy), axis (c, s) = (cos, sin) of its heading and
    half extents ``hl`` x ``hw`` contains a vertex (V, 2) or meets a segment (M, 2, 2)."""
    for j in range(vertices.shape[0]):
        dx = vertices[j, 0] - cx
        dy = vertices[j, 1] - cy
        if abs(c * dx + s * dy) <= hl and abs(-s * dx + c * dy) <= hw:
            return True
    reach = math.hypot(hl, hw)
    for j in range(segments.shape[0]):
        ax = segments[j, 0, 0] - cx
        ay = segments[j, 0, 1] - cy
        bx = segments[j, 1, 0] - cx
        by = segments[j, 1, 1] - cy
        # Cheap rejection: the segment's bounding box against the enclosing circle.
        if (min(ax, bx) > reach or max(ax, bx) < -reach or min(ay, by) > reach
                or max(ay, by) < -reach):
            continue
        if _segment_meets(cx, cy, c, s, hl, hw, segments[j, 0, 0], segments[j, 0, 1],
                          segments[j, 1, 0], segments[j, 1, 1]):
            return True
    return False


# The obstacles, road boundaries and their buckets travel as two flat arrays ``geo`` (floats)
# and ``gidx`` (integers; offsets ``G_*``), built by ``pack_geometry``: numba passes every
# array argument as a structure of 7 to 11 words, and a call the optimiser does not inline
# copies them all; the pose checks call each other several levels deep per pose, and with the
# eight arrays these two replace, the copies cost about half of a semistructured plan's
# search (measured: the exact check of a pose 195 -> 89 ns on recorded poses).
G_NSEG = 0  # obstacle segments (polygon edges), 4 floats each from geo[0]
G_NVERT = 1  # obstacle vertices (polygon corners, points), 2 floats each from geo[G_OVERT]
G_NBSEG = 2  # road boundary segments, from geo[G_OBSEG]
G_NBVERT = 3  # road boundary vertices, from geo[G_OBVERT]
G_OVERT = 4
G_OBSEG = 5
G_OBVERT = 6
G_SEGSTART = 7  # where in gidx the bucket lists start (build_buckets: start arrays, items)
G_SEGITEMS = 8
G_VERTSTART = 9
G_VERTITEMS = 10
G_OBNORM = 11  # the boundary segments' unit normals and offsets (nx, ny, n . a), from geo[G_OBNORM]
G_SIZE = 12


@_jit
def _boundary_lines(flat: np.ndarray) -> np.ndarray:
    """(nx, ny, n . a) per boundary segment of ``flat`` (ax, ay, bx, by per segment): the
    unit normal of the segment's line (zero for a segment of no length) and its offset."""
    n = flat.shape[0] // 4
    out = np.empty(3 * n)
    for j in range(n):
        ax = flat[4 * j]
        ay = flat[4 * j + 1]
        dx = flat[4 * j + 2] - ax
        dy = flat[4 * j + 3] - ay
        norm = math.sqrt(dx * dx + dy * dy)
        nx = -dy / norm if norm > 0.0 else 0.0
        ny = dx / norm if norm > 0.0 else 0.0
        out[3 * j] = nx
        out[3 * j + 1] = ny
        out[3 * j + 2] = nx * ax + ny * ay
    return out


def pack_geometry(obs_segments: np.ndarray, obs_vertices: np.ndarray,
                  bnd_segments: np.ndarray, bnd_vertices: np.ndarray, seg_start: np.ndarray,
                  seg_items: np.ndarray, vert_start: np.ndarray, vert_items: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """``(geo, gidx)`` of the obstacle segments (M, 2, 2) and vertices (V, 2), the boundary
    segments and vertices and the obstacle buckets (``build_buckets``), in that order."""
    parts = [np.asarray(a, dtype=float).ravel()
             for a in (obs_segments, obs_vertices, bnd_segments, bnd_vertices)]
    # Each boundary segment's line (unit normal n, offset n . a; zero for a point): the
    # distance of a footprint to that line bounds its distance to the segment from below.
    geo = np.concatenate([*parts, _boundary_lines(parts[2])])
    head = np.zeros(G_SIZE, dtype=np.int64)
    head[G_NSEG], head[G_NVERT] = len(obs_segments), len(obs_vertices)
    head[G_NBSEG], head[G_NBVERT] = len(bnd_segments), len(bnd_vertices)
    head[G_OVERT] = parts[0].size
    head[G_OBSEG] = head[G_OVERT] + parts[1].size
    head[G_OBVERT] = head[G_OBSEG] + parts[2].size
    head[G_OBNORM] = head[G_OBVERT] + parts[3].size
    at = G_SIZE
    lists = (seg_start, seg_items, vert_start, vert_items)
    for k, part in zip((G_SEGSTART, G_SEGITEMS, G_VERTSTART, G_VERTITEMS), lists,
                       strict=True):
        head[k] = at
        at += len(part)
    gidx = np.concatenate([head, *(np.asarray(a, dtype=np.int64) for a in lists)])
    return geo, gidx


@_jit_bare
def _boundary_touches(cx: float, cy: float, c: float, s: float, hl: float, hw: float,
                      geo: np.ndarray, gidx: np.ndarray) -> bool:
    """``rect_touches`` against the road boundaries of ``geo``."""
    ov = gidx[G_OBVERT]
    for j in range(gidx[G_NBVERT]):
        dx = geo[ov + 2 * j] - cx
        dy = geo[ov + 2 * j + 1] - cy
        if abs(c * dx + s * dy) <= hl and abs(-s * dx + c * dy) <= hw:
            return True
    reach = math.hypot(hl, hw)
    os_ = gidx[G_OBSEG]
    on = gidx[G_OBNORM]
    for j in range(gidx[G_NBSEG]):
        e = os_ + 4 * j
        ax = geo[e] - cx
        ay = geo[e + 1] - cy
        bx = geo[e + 2] - cx
        by = geo[e + 3] - cy
        # Cheap rejection: the segment's bounding box against the enclosing circle.
        if (min(ax, bx) > reach or max(ax, bx) < -reach or min(ay, by) > reach
                or max(ay, by) < -reach):
            continue
        # and the rectangle wholly on one side of the segment's line (with _LB_EPS to spare:
        # then the clipping below finds nothing either), as beside a long road boundary.
        f = on + 3 * j
        nx = geo[f]
        ny = geo[f + 1]
        if (abs(nx * cx + ny * cy - geo[f + 2]) - abs(nx * c + ny * s) * hl
                - abs(ny * c - nx * s) * hw > _LB_EPS):
            continue
        if _segment_meets(cx, cy, c, s, hl, hw, geo[e], geo[e + 1], geo[e + 2], geo[e + 3]):
            return True
    return False


@_jit_bare
def _obstacle_touches(cx: float, cy: float, c: float, s: float, hl: float, hw: float,
                      geo: np.ndarray, gidx: np.ndarray, ccfg: np.ndarray) -> bool:
    """``rect_touches`` over the obstacles of ``geo`` in the buckets under the rectangle's
    bounding box only (LiDAR points by the hundred would otherwise be tested one by one)."""
    ex = abs(c) * hl + abs(s) * hw
    ey = abs(s) * hl + abs(c) * hw
    if (cx + ex < ccfg[C_OX0] or cx - ex > ccfg[C_OX1] or cy + ey < ccfg[C_OY0]
            or cy - ey > ccfg[C_OY1]):
        return False
    bx0, by0, cell = ccfg[C_BX0], ccfg[C_BY0], ccfg[C_BCELL]
    nbx, nby = int(ccfg[C_BNX]), int(ccfg[C_BNY])
    i0 = max(0, math.floor((cx - ex - bx0) / cell))
    i1 = min(nbx - 1, math.floor((cx + ex - bx0) / cell))
    j0 = max(0, math.floor((cy - ey - by0) / cell))
    j1 = min(nby - 1, math.floor((cy + ey - by0) / cell))
    ov = gidx[G_OVERT]
    ss, si = gidx[G_SEGSTART], gidx[G_SEGITEMS]
    vs, vi = gidx[G_VERTSTART], gidx[G_VERTITEMS]
    for j in range(j0, j1 + 1):
        for i in range(i0, i1 + 1):
            b = j * nbx + i
            for k in range(gidx[vs + b], gidx[vs + b + 1]):
                v = ov + 2 * gidx[vi + k]
                dx = geo[v] - cx
                dy = geo[v + 1] - cy
                if abs(c * dx + s * dy) <= hl and abs(-s * dx + c * dy) <= hw:
                    return True
            for k in range(gidx[ss + b], gidx[ss + b + 1]):
                e = 4 * gidx[si + k]
                if _segment_meets(cx, cy, c, s, hl, hw, geo[e], geo[e + 1], geo[e + 2],
                                  geo[e + 3]):
                    return True
    return False


@_jit
def build_buckets(boxes: np.ndarray, bx0: float, by0: float, cell: float, nbx: int,
                  nby: int) -> tuple[np.ndarray, np.ndarray]:
    """CSR bucket lists (start (nbx * nby + 1,), items) of axis-aligned boxes (N, 4) =
    (xmin, ymin, xmax, ymax): each item in every bucket its box overlaps (clamped)."""
    n = boxes.shape[0]
    count = np.zeros(nbx * nby + 1, dtype=np.int64)
    for pass_ in range(2):
        if pass_ == 1:
            for b in range(nbx * nby):
                count[b + 1] += count[b]
            items = np.empty(count[nbx * nby], dtype=np.int64)
            fill = count[:-1].copy()
        for k in range(n):
            i0 = min(max(math.floor((boxes[k, 0] - bx0) / cell), 0), nbx - 1)
            i1 = min(max(math.floor((boxes[k, 2] - bx0) / cell), 0), nbx - 1)
            j0 = min(max(math.floor((boxes[k, 1] - by0) / cell), 0), nby - 1)
            j1 = min(max(math.floor((boxes[k, 3] - by0) / cell), 0), nby - 1)
            for j in range(j0, j1 + 1):
                for i in range(i0, i1 + 1):
                    b = j * nbx + i
                    if pass_ == 0:
                        count[b + 1] += 1
                    else:
                        items[fill[b]] = k
                        fill[b] += 1
    return count, items


@_jit
def rectangles_touch(
    poses: np.ndarray, length: float, width: float, rear_overhang: float, margin: float,
    segments: np.ndarray, vertices: np.ndarray,
) -> np.ndarray:
    """(N,) True where the footprint of a rear-axle pose, grown by ``margin``, touches a
    segment (M, 2, 2) or contains a vertex (V, 2)."""
    n = poses.shape[0]
    out = np.zeros(n, dtype=np.bool_)
    hl = 0.5 * length + margin
    hw = 0.5 * width + margin
    shift = 0.5 * length - rear_overhang
    for i in range(n):
        c = math.cos(poses[i, 2])
        s = math.sin(poses[i, 2])
        out[i] = rect_touches(poses[i, 0] + shift * c, poses[i, 1] + shift * s, c, s, hl, hw,
                              segments, vertices)
    return out


@_jit_bare
def exact_pose_free(x: float, y: float, yaw: float, ccfg: np.ndarray, geo: np.ndarray,
                    gidx: np.ndarray) -> bool:
    """The exact check of one rear-axle pose (without the footprint-inside-a-polygon test,
    which a continuous motion from a valid pose never needs): the footprint grown by the
    boundary margin inside the bounds and clear of the road boundaries, grown by R_coll clear
    of the obstacles."""
    return _exact_free_cs(x, y, math.cos(yaw), math.sin(yaw), ccfg, geo, gidx)


@_jit_bare
def _exact_free_cs(x: float, y: float, c: float, s: float, ccfg: np.ndarray,
                   geo: np.ndarray, gidx: np.ndarray) -> bool:
    """``exact_pose_free`` of the heading whose cosine and sine are (c, s) (a caller that
    has them computes neither again)."""
    length = ccfg[C_LENGTH]
    shift = 0.5 * length - ccfg[C_REAR]
    cx = x + shift * c
    cy = y + shift * s
    mb = ccfg[C_MBND]
    hl = 0.5 * length + mb
    hw = 0.5 * ccfg[C_WIDTH] + mb
    ex = abs(c) * hl + abs(s) * hw  # half extents of the grown footprint's bounding box
    ey = abs(s) * hl + abs(c) * hw
    if (cx - ex < ccfg[C_X0] or cx + ex > ccfg[C_X1] or cy - ey < ccfg[C_Y0]
            or cy + ey > ccfg[C_Y1]):
        return False
    if _boundary_touches(cx, cy, c, s, hl, hw, geo, gidx):
        return False
    mo = ccfg[C_MOBS]
    return not _obstacle_touches(cx, cy, c, s, 0.5 * length + mo, 0.5 * ccfg[C_WIDTH] + mo,
                                 geo, gidx, ccfg)


CACHE_ROWS = 16  # chain caches: [0] clearances of the previous pose known, [1:3] them,
# [3:5] their caps, [5] its circle distances known, [CACHE_TILE] the tile a check needs,
# [CACHE_LB] the previous pose's lower bounds of its clearances known, [CACHE_LB + 1:3] them,
# [CACHE_LB + 3] the current pose's known, [CACHE_LB + 4:6] them, [CACHE_QC], [CACHE_QS] the
# cosine and sine of the previous pose's heading (every chain start sets them);
# from CACHE_ROWS the previous pose's circle distances, then the current one's, then
# interval_free's stack of intervals (new_chain_cache)
CACHE_TILE = 6
CACHE_LB = 7
CACHE_QC = 13
CACHE_QS = 14
_LB_EPS = 1e-9  # what a lower bound must clear beyond a threshold to stand for the exact test
_STACK_ROWS = 40  # interval_free's halvings in flight (rows of 11 values)
_STACK_COLS = 11


@_jit
def new_chain_cache(n_circles: int) -> np.ndarray:
    return np.zeros(CACHE_ROWS + 2 * n_circles + _STACK_ROWS * _STACK_COLS)


@_jit_bare
def pose_free(x: float, y: float, yaw: float, ccfg: np.ndarray, offsets: np.ndarray,
              hit_distance: np.ndarray, distance: Any, geo: np.ndarray, gidx: np.ndarray,
              cache: np.ndarray) -> int:
    """Circles first (O(1) each in the distance field ``distance``, the ``_field`` tuple):
    surely hit, surely free, or unsure, and then the exact check decides: ``HIT`` or
    ``FREE``. The circles' distances go into ``cache``'s current row (for ``interval_free``).
    A circle in a tile not computed yet gives ``NEED_TILE`` (its index in
    ``cache[CACHE_TILE]``): the caller computes it (``_field.compute_tile``) and asks again,
    which repeats the same steps."""
    return pose_free_cs(x, y, math.cos(yaw), math.sin(yaw), ccfg, offsets, hit_distance,
                         distance, geo, gidx, cache)


@_jit_bare
def pose_free_cs(x: float, y: float, c: float, s: float, ccfg: np.ndarray,
                  offsets: np.ndarray, hit_distance: np.ndarray, distance: Any,
                  geo: np.ndarray, gidx: np.ndarray, cache: np.ndarray) -> int:
    """``pose_free`` of the heading whose cosine and sine are (c, s)."""
    fx0 = ccfg[C_FX0]
    fy0 = ccfg[C_FY0]
    res = ccfg[C_RES]
    clear = ccfg[C_CLEAR]
    tiles, fcfg, idata = distance[0], distance[1], distance[2]
    nx, ny, ntx = int(fcfg[F_NX]), int(fcfg[F_NY]), int(fcfg[F_NTX])
    done0 = idata[I_DONE]
    n = offsets.shape[0]
    cur = CACHE_ROWS + n
    sure = True
    for i in range(n):
        col = min(max(math.floor((x + c * offsets[i] - fx0) / res), 0), nx - 1)
        row = min(max(math.floor((y + s * offsets[i] - fy0) / res), 0), ny - 1)
        t = (row // TILE) * ntx + col // TILE
        if idata[done0 + t] == 0:
            cache[CACHE_TILE] = t
            return NEED_TILE
        d = tiles[t, row % TILE, col % TILE]
        cache[cur + i] = d
        if d < hit_distance[i]:
            return HIT
        if d <= clear:
            sure = False
    if sure:
        return FREE
    if _exact_free_cs(x, y, c, s, ccfg, geo, gidx):
        return FREE
    return HIT


@_jit_bare
def begin_chain(x: float, y: float, yaw: float, ccfg: np.ndarray, offsets: np.ndarray,
                distance: Any, cache: np.ndarray) -> bool:
    """A chain of motions starts at the free pose (x, y, yaw): its circles' distances. False
    when a tile is still to be computed (``cache[CACHE_TILE]``; then ask again)."""
    c = math.cos(yaw)
    s = math.sin(yaw)
    tiles, fcfg, idata = distance[0], distance[1], distance[2]
    nx, ny, ntx = int(fcfg[F_NX]), int(fcfg[F_NY]), int(fcfg[F_NTX])
    done0 = idata[I_DONE]
    for i in range(offsets.shape[0]):
        row = min(max(math.floor((y + s * offsets[i] - ccfg[C_FY0]) / ccfg[C_RES]), 0),
                  ny - 1)
        col = min(max(math.floor((x + c * offsets[i] - ccfg[C_FX0]) / ccfg[C_RES]), 0),
                  nx - 1)
        t = (row // TILE) * ntx + col // TILE
        if idata[done0 + t] == 0:
            cache[CACHE_TILE] = t
            return False
        cache[CACHE_ROWS + i] = tiles[t, row % TILE, col % TILE]
    cache[0] = 0.0
    cache[5] = 1.0
    cache[CACHE_LB] = 0.0
    cache[CACHE_QC] = c
    cache[CACHE_QS] = s
    return True


@_jit_bare
def step_free(qx: float, qy: float, qyaw: float, px: float, py: float, pyaw: float,
              ccfg: np.ndarray, offsets: np.ndarray, hit_distance: np.ndarray,
              distance: Any, geo: np.ndarray, gidx: np.ndarray,
              cache: np.ndarray) -> int:
    """One step of a chain from the free pose q (the chain's last) to p: p free
    (``pose_free``) and the motion between them (``interval_free``); p becomes the chain's
    last. ``HIT``, ``FREE`` or ``NEED_TILE`` (nothing changed yet: compute it and ask
    again)."""
    return step_free_cs(qx, qy, qyaw, px, py, pyaw, math.cos(pyaw), math.sin(pyaw), ccfg,
                        offsets, hit_distance, distance, geo, gidx, cache)


@_jit_bare
def step_free_cs(qx: float, qy: float, qyaw: float, px: float, py: float, pyaw: float,
                 pc: float, ps: float, ccfg: np.ndarray, offsets: np.ndarray,
                 hit_distance: np.ndarray, distance: Any, geo: np.ndarray, gidx: np.ndarray,
                 cache: np.ndarray) -> int:
    """``step_free`` with the cosine and sine (pc, ps) of p's heading given."""
    code = pose_free_cs(px, py, pc, ps, ccfg, offsets, hit_distance, distance, geo, gidx, cache)
    if code != FREE:
        return code
    if _motion_step(qx, qy, qyaw, px, py, pyaw, pc, ps, ccfg, offsets, geo, gidx, cache):
        return FREE
    return HIT


@_jit_bare
def _motion_step(qx: float, qy: float, qyaw: float, px: float, py: float, pyaw: float,
                 pc: float, ps: float, ccfg: np.ndarray, offsets: np.ndarray, geo: np.ndarray,
                 gidx: np.ndarray, cache: np.ndarray) -> bool:
    """The motion from the chain's last pose q to the free pose p (its circles' distances in
    ``cache``'s current row): ``interval_free``; p becomes the chain's last."""
    cache[CACHE_LB + 3] = 0.0
    if not _interval_free_cs(qx, qy, qyaw, px, py, pyaw, pc, ps, ccfg, offsets, geo, gidx,
                             cache):
        return False
    n = offsets.shape[0]
    for i in range(n):
        cache[CACHE_ROWS + i] = cache[CACHE_ROWS + n + i]
    cache[5] = 1.0
    cache[CACHE_LB] = cache[CACHE_LB + 3]
    cache[CACHE_LB + 1] = cache[CACHE_LB + 4]
    cache[CACHE_LB + 2] = cache[CACHE_LB + 5]
    cache[CACHE_QC] = pc
    cache[CACHE_QS] = ps
    return True


# A chain checked poses first (every pose, stopping at the first that collides), then the
# motions between them: the same verdict as pose and motion in turn (both must pass), but a
# chain that ends in a colliding pose, as most rejected ones do beside a road boundary, no
# longer pays for the motions before it. Rows of the buffer (new_chain_buffer): x, y, yaw,
# cos and sine of the heading, then the circles' distances (row 0: the chain's start).
_B_C = 3
_B_S = 4
_B_D = 5


@_jit
def new_chain_buffer(n_poses: int, n_circles: int) -> np.ndarray:
    return np.empty((n_poses, _B_D + n_circles))


@_jit_bare
def buffer_pose(buf: np.ndarray, j: int, x: float, y: float, yaw: float, c: float, s: float,
                cache: np.ndarray, row: int, n_circles: int) -> None:
    """Row j of ``buf``: a free pose, the cosine and sine of its heading and its circles'
    distances from ``cache`` (``row``: ``CACHE_ROWS`` for a chain start of ``begin_chain``,
    ``CACHE_ROWS + n_circles`` for a pose just checked by ``pose_free_cs``)."""
    buf[j, 0], buf[j, 1], buf[j, 2], buf[j, _B_C], buf[j, _B_S] = x, y, yaw, c, s
    for i in range(n_circles):
        buf[j, _B_D + i] = cache[row + i]


@_jit_bare
def motions_free(buf: np.ndarray, k: int, ccfg: np.ndarray, offsets: np.ndarray,
                 geo: np.ndarray, gidx: np.ndarray, cache: np.ndarray) -> bool:
    """Whether the motions from row 0 of ``buf`` through rows 1 .. k - 1 (free poses,
    ``buffer_pose``) are free (``interval_free`` in turn)."""
    n = offsets.shape[0]
    for i in range(n):
        cache[CACHE_ROWS + i] = buf[0, _B_D + i]
    cache[0] = 0.0
    cache[5] = 1.0
    cache[CACHE_LB] = 0.0
    cache[CACHE_QC] = buf[0, _B_C]
    cache[CACHE_QS] = buf[0, _B_S]
    for j in range(1, k):
        for i in range(n):
            cache[CACHE_ROWS + n + i] = buf[j, _B_D + i]
        if not _motion_step(buf[j - 1, 0], buf[j - 1, 1], buf[j - 1, 2], buf[j, 0], buf[j, 1],
                            buf[j, 2], buf[j, _B_C], buf[j, _B_S], ccfg, offsets, geo, gidx,
                            cache):
            return False
    return True


@_jit
def motion_free(poses: np.ndarray, ccfg: np.ndarray, offsets: np.ndarray,
                hit_distance: np.ndarray, distance: Any, geo: np.ndarray, gidx: np.ndarray) -> bool:
    """Whether every pose (N, 3) of a motion is free (exact answer) and so is the motion
    between consecutive poses along the arc through them (``interval_free``)."""
    if poses.shape[0] == 0:
        return True
    n = offsets.shape[0]
    cache = new_chain_cache(n)
    buf = new_chain_buffer(poses.shape[0], n)
    for i in range(poses.shape[0]):
        c = math.cos(poses[i, 2])
        s = math.sin(poses[i, 2])
        while True:
            code = pose_free_cs(poses[i, 0], poses[i, 1], c, s, ccfg, offsets, hit_distance,
                                distance, geo, gidx, cache)
            if code != NEED_TILE:
                break
            compute_tile(distance, int(cache[CACHE_TILE]))
        if code == HIT:
            return False
        buffer_pose(buf, i, poses[i, 0], poses[i, 1], poses[i, 2], c, s, cache,
                    CACHE_ROWS + n, n)
    return motions_free(buf, poses.shape[0], ccfg, offsets, geo, gidx, cache)


# --- between two checked poses: the swept motion (conservative advancement) ---

@_jit_bare
def _norm(x: float, y: float) -> float:
    """sqrt(x^2 + y^2) without libm's hypot (several times slower; these bounds and
    distances only meet thresholds, and no overflow is possible at map scale)."""
    return math.sqrt(x * x + y * y)


@_jit_bare
def _point_segment(px: float, py: float, ax: float, ay: float, bx: float, by: float
                   ) -> float:
    dx = bx - ax
    dy = by - ay
    n2 = dx * dx + dy * dy
    t = 0.0 if n2 <= 0.0 else min(1.0, max(0.0, ((px - ax) * dx + (py - ay) * dy) / n2))
    return _norm(px - ax - t * dx, py - ay - t * dy)


@_jit_bare
def _point_box(cx: float, cy: float, c: float, s: float, hl: float, hw: float, px: float,
               py: float) -> float:
    """Euclidean distance from a point to the rectangle (0 inside)."""
    dx = px - cx
    dy = py - cy
    return _norm(max(abs(c * dx + s * dy) - hl, 0.0), max(abs(-s * dx + c * dy) - hw, 0.0))


@_jit_bare
def _rect_segment(cx: float, cy: float, c: float, s: float, hl: float, hw: float, ax: float,
                  ay: float, bx: float, by: float) -> float:
    """Euclidean distance from the rectangle to the segment a-b (0 when they meet): the
    nearest points of two disjoint convex polygons include a vertex of one of them. The six
    candidates are compared squared, with one square root at the end: the root is monotone
    and correctly rounded, so that is the smallest of the six roots, bit for bit."""
    if _segment_meets(cx, cy, c, s, hl, hw, ax, ay, bx, by):
        return 0.0
    q = _point_box_sq(cx, cy, c, s, hl, hw, ax, ay)
    q = min(q, _point_box_sq(cx, cy, c, s, hl, hw, bx, by))
    dx = bx - ax
    dy = by - ay
    n2 = dx * dx + dy * dy
    for k in range(4):
        u = hl if k < 2 else -hl
        v = hw if k % 2 == 0 else -hw
        px = cx + c * u - s * v
        py = cy + s * u + c * v
        t = 0.0 if n2 <= 0.0 else min(1.0, max(0.0, ((px - ax) * dx + (py - ay) * dy) / n2))
        ex = px - ax - t * dx
        ey = py - ay - t * dy
        q = min(q, ex * ex + ey * ey)
    return math.sqrt(q)


@_jit_bare
def _point_box_sq(cx: float, cy: float, c: float, s: float, hl: float, hw: float, px: float,
                  py: float) -> float:
    """The square of ``_point_box`` (the operand of its root)."""
    dx = px - cx
    dy = py - cy
    u = max(abs(c * dx + s * dy) - hl, 0.0)
    v = max(abs(-s * dx + c * dy) - hw, 0.0)
    return u * u + v * v


@_jit_bare
def _bare_box(x: float, y: float, c: float, s: float, ccfg: np.ndarray
              ) -> tuple[float, float, float, float, float, float]:
    """The bare footprint of a rear-axle pose (heading cosine and sine c, s): its centre,
    half length and width, and the half extents of its bounding box."""
    length = ccfg[C_LENGTH]
    shift = 0.5 * length - ccfg[C_REAR]
    cx = x + shift * c
    cy = y + shift * s
    hl = 0.5 * length
    hw = 0.5 * ccfg[C_WIDTH]
    ex = abs(c) * hl + abs(s) * hw
    ey = abs(s) * hl + abs(c) * hw
    return cx, cy, hl, hw, ex, ey


@_jit_bare
def _clearance_bounds(x: float, y: float, c: float, s: float, ccfg: np.ndarray,
                      geo: np.ndarray, gidx: np.ndarray) -> tuple[float, float]:
    """Lower bounds (m) of ``clearances`` (uncapped) of the pose whose heading has cosine
    and sine (c, s), from the obstacles and from the boundaries and bounds, without square
    roots or bucket walks: the bounds' distance from the footprint's bounding box; per
    boundary segment the larger of the footprint's distance to the segment's line and the
    gap between the two bounding boxes; per boundary vertex its larger distance from the
    footprint's two axes' slabs; the gap between the footprint's bounding box and that of
    every obstacle. Each may be negative (then it says nothing)."""
    cx, cy, hl, hw, ex, ey = _bare_box(x, y, c, s, ccfg)
    lo_b = min(cx - ex - ccfg[C_X0], ccfg[C_X1] - cx - ex, cy - ey - ccfg[C_Y0],
               ccfg[C_Y1] - cy - ey)
    os_ = gidx[G_OBSEG]
    on = gidx[G_OBNORM]
    for j in range(gidx[G_NBSEG]):
        e = os_ + 4 * j
        f = on + 3 * j
        nx = geo[f]
        ny = geo[f + 1]
        line = (abs(nx * cx + ny * cy - geo[f + 2])
                - abs(nx * c + ny * s) * hl - abs(ny * c - nx * s) * hw)
        gap = max(min(geo[e], geo[e + 2]) - cx - ex, cx - ex - max(geo[e], geo[e + 2]),
                  min(geo[e + 1], geo[e + 3]) - cy - ey, cy - ey - max(geo[e + 1], geo[e + 3]))
        lo_b = min(lo_b, max(line, gap))
    ov = gidx[G_OBVERT]
    for j in range(gidx[G_NBVERT]):
        dx = geo[ov + 2 * j] - cx
        dy = geo[ov + 2 * j + 1] - cy
        lo_b = min(lo_b, max(abs(c * dx + s * dy) - hl, abs(-s * dx + c * dy) - hw))
    lo_o = max(ccfg[C_OX0] - cx - ex, cx - ex - ccfg[C_OX1], ccfg[C_OY0] - cy - ey,
               cy - ey - ccfg[C_OY1])
    return lo_o, lo_b


@_jit_bare
def clearances(x: float, y: float, yaw: float, ccfg: np.ndarray, geo: np.ndarray,
               gidx: np.ndarray, cap_obs: float, cap_bnd: float) -> tuple[float, float]:
    """Euclidean clearance (m) of the bare footprint of a rear-axle pose from the obstacles
    (polygons, points) and from the road boundaries and the bounds, each at most its cap."""
    return _clearances_cs(x, y, math.cos(yaw), math.sin(yaw), ccfg, geo, gidx, cap_obs,
                          cap_bnd)


@_jit_bare
def _clearances_cs(x: float, y: float, c: float, s: float, ccfg: np.ndarray,
                   geo: np.ndarray, gidx: np.ndarray, cap_obs: float,
                   cap_bnd: float) -> tuple[float, float]:
    """``clearances`` of the heading whose cosine and sine are (c, s)."""
    cx, cy, hl, hw, ex, ey = _bare_box(x, y, c, s, ccfg)
    # The bounds: each corner's distance to the four sides (negative outside).
    d_bnd = cap_bnd
    for k in range(4):
        u = hl if k < 2 else -hl
        v = hw if k % 2 == 0 else -hw
        px = cx + c * u - s * v
        py = cy + s * u + c * v
        d_bnd = min(d_bnd, px - ccfg[C_X0], ccfg[C_X1] - px, py - ccfg[C_Y0], ccfg[C_Y1] - py)
    reach = math.hypot(hl, hw)  # a segment this much farther than the cap from the centre
    obs_seg = gidx[G_OBSEG]
    for j in range(gidx[G_NBSEG]):
        e = obs_seg + 4 * j
        ax = geo[e]
        ay = geo[e + 1]
        bx = geo[e + 2]
        by = geo[e + 3]
        if (min(ax, bx) > cx + ex + d_bnd or max(ax, bx) < cx - ex - d_bnd
                or min(ay, by) > cy + ey + d_bnd or max(ay, by) < cy - ey - d_bnd
                or _point_segment(cx, cy, ax, ay, bx, by) >= reach + d_bnd):
            continue
        d_bnd = min(d_bnd, _rect_segment(cx, cy, c, s, hl, hw, ax, ay, bx, by))
    obv = gidx[G_OBVERT]
    for j in range(gidx[G_NBVERT]):
        # A vertex farther than the nearest so far from the footprint's bounding box is no
        # nearer to the footprint (the same minimum, fewer square roots).
        vx = geo[obv + 2 * j]
        vy = geo[obv + 2 * j + 1]
        if abs(vx - cx) >= ex + d_bnd or abs(vy - cy) >= ey + d_bnd:
            continue
        d_bnd = min(d_bnd, _point_box(cx, cy, c, s, hl, hw, vx, vy))
    d_obs = cap_obs
    # Every obstacle farther than the cap from the footprint's box: none is nearer than the
    # cap (the grown box of all of them is 1e-9 m larger than theirs, far above round-off).
    if (cx + ex + cap_obs < ccfg[C_OX0] or cx - ex - cap_obs > ccfg[C_OX1]
            or cy + ey + cap_obs < ccfg[C_OY0] or cy - ey - cap_obs > ccfg[C_OY1]):
        return d_obs, d_bnd
    bx0, by0, cell = ccfg[C_BX0], ccfg[C_BY0], ccfg[C_BCELL]
    nbx, nby = int(ccfg[C_BNX]), int(ccfg[C_BNY])
    i0 = max(0, math.floor((cx - ex - cap_obs - bx0) / cell))
    i1 = min(nbx - 1, math.floor((cx + ex + cap_obs - bx0) / cell))
    j0 = max(0, math.floor((cy - ey - cap_obs - by0) / cell))
    j1 = min(nby - 1, math.floor((cy + ey + cap_obs - by0) / cell))
    ov = gidx[G_OVERT]
    ss, si = gidx[G_SEGSTART], gidx[G_SEGITEMS]
    vs, vi = gidx[G_VERTSTART], gidx[G_VERTITEMS]
    for j in range(j0, j1 + 1):
        for i in range(i0, i1 + 1):
            b = j * nbx + i
            for k in range(gidx[vs + b], gidx[vs + b + 1]):
                g = ov + 2 * gidx[vi + k]
                vx = geo[g]
                vy = geo[g + 1]
                if abs(vx - cx) >= ex + d_obs or abs(vy - cy) >= ey + d_obs:
                    continue
                d_obs = min(d_obs, _point_box(cx, cy, c, s, hl, hw, vx, vy))
            for k in range(gidx[ss + b], gidx[ss + b + 1]):
                e = 4 * gidx[si + k]
                ax = geo[e]
                ay = geo[e + 1]
                bx = geo[e + 2]
                by = geo[e + 3]
                if _point_segment(cx, cy, ax, ay, bx, by) >= reach + d_obs:
                    continue  # no nearer than the cap or the nearest so far
                d_obs = min(d_obs, _rect_segment(cx, cy, c, s, hl, hw, ax, ay, bx, by))
    return d_obs, d_bnd


@_jit_bare
def sweep_bound(ax: float, ay: float, ayaw: float, bx: float, by: float, byaw: float,
                ccfg: np.ndarray) -> float:
    """Longest path (m) any point of the footprint travels between two poses along the arc
    through them: s * sqrt((1 + kappa w / 2)^2 + (kappa x)^2) at the farthest corner."""
    chord = _norm(bx - ax, by - ay)
    turn = abs(_wrap_pi(byaw - ayaw))
    arc = chord
    if turn > 1e-9:
        arc = chord * 0.5 * turn / math.sin(min(0.5 * turn, 0.5 * math.pi))
    return _sweep(arc, turn, ccfg)


@_jit_bare
def _sweep(arc: float, turn: float, ccfg: np.ndarray) -> float:
    """``sweep_bound`` of an arc of length ``arc`` turning by ``turn`` (rad, >= 0)."""
    reach = max(ccfg[C_LENGTH] - ccfg[C_REAR], ccfg[C_REAR])
    return _norm(arc + turn * 0.5 * ccfg[C_WIDTH], turn * reach)



@_jit_bare
def _wrap_pi(a: float) -> float:
    """(a + pi) % 2 pi - pi. The remainder (a call into numba's helper) only where a + pi
    lies outside (0, 2 pi): inside, Python's float remainder returns it unchanged, so the
    bits are the same."""
    t = a + math.pi
    if not 0.0 < t < 2.0 * math.pi:
        t = t % (2.0 * math.pi)
    return t - math.pi


@_jit_bare
def _circles_clear(arc: float, turn: float, need: float, ccfg: np.ndarray,
                   offsets: np.ndarray, cache: np.ndarray) -> bool:
    """Whether the circles prove the whole motion a -> b at least ``need`` clear of
    everything (their distances at a and b in ``cache``'s two rows): circle i's centre
    travels at most D_i = hypot(arc, turn x_i), so its true distance stays above
    (d_i(a) + d_i(b) - D_i) / 2 - a cell diagonal (the field's error)."""
    n = offsets.shape[0]
    for i in range(n):
        da = cache[CACHE_ROWS + i]
        db = cache[CACHE_ROWS + n + i]
        if 0.5 * (da + db - _norm(arc, turn * offsets[i])) - ccfg[C_LB_OFFSET] < need:
            return False
    return True


@_jit_bare
def interval_free(ax: float, ay: float, ayaw: float, bx: float, by: float, byaw: float,
                  ccfg: np.ndarray, offsets: np.ndarray, distance: Any,
                  geo: np.ndarray, gidx: np.ndarray, cache: np.ndarray) -> bool:
    """Whether the motion between two free poses a and b (along the arc through them) keeps
    every pose within ``C_SWEEP_TOL`` of both margins (Euclidean clearance).

    A pose checked at a sample can still let a corner sweep past an obstacle vertex on the way
    to the next sample (one of the random problems: 0.11 m inside R_coll). No footprint point
    travels farther than D (``sweep_bound``), so the clearance at any point between a and b is
    at least (c_a + c_b - D) / 2; where that is not enough the interval is halved at the
    arc's midpoint, whose clearance must be within half the tolerance, until D is at most
    half the tolerance (conservative advancement). Cheap where the circles' lower bound
    already suffices. ``cache`` (``new_chain_cache``) holds the circles' distances at a and
    b and carries b's clearances to the next interval of the chain (``step_free``)."""
    cache[CACHE_QC] = math.cos(ayaw)
    cache[CACHE_QS] = math.sin(ayaw)
    return _interval_free_cs(ax, ay, ayaw, bx, by, byaw, math.cos(byaw), math.sin(byaw), ccfg,
                             offsets, geo, gidx, cache)


@_jit_bare
def _interval_free_cs(ax: float, ay: float, ayaw: float, bx: float, by: float, byaw: float,
                      bc: float, bs: float, ccfg: np.ndarray, offsets: np.ndarray,
                      geo: np.ndarray, gidx: np.ndarray, cache: np.ndarray) -> bool:
    """``interval_free`` with the cosine and sine (bc, bs) of b's heading given."""
    tol = ccfg[C_SWEEP_TOL]
    m_obs = ccfg[C_MOBS]
    m_bnd = ccfg[C_MBND]
    big = 0.5 * tol
    known = cache[0] > 0.0  # the clearances of a, left by the previous interval of a chain
    cache[0] = 0.0
    chord = _norm(bx - ax, by - ay)
    turn = abs(_wrap_pi(byaw - ayaw))
    arc = chord
    if turn > 1e-9:
        arc = chord * 0.5 * turn / math.sin(min(0.5 * turn, 0.5 * math.pi))
    d = _sweep(arc, turn, ccfg)  # sweep_bound(a, b)
    if d <= big:
        return True
    if cache[5] > 0.0 and _circles_clear(arc, turn, max(m_obs, m_bnd) - tol, ccfg, offsets,
                                         cache):
        return True
    # Lower bounds of the clearances at a and b (cheap, b's kept for the next interval):
    # where they already pass the test below (with _LB_EPS to spare, far above round-off),
    # so do the clearances (both poses are free: a capped clearance is at least the margin).
    if cache[CACHE_LB] > 0.0:
        la_o, la_b = cache[CACHE_LB + 1], cache[CACHE_LB + 2]
    else:
        la_o, la_b = _clearance_bounds(ax, ay, cache[CACHE_QC], cache[CACHE_QS], ccfg, geo,
                                       gidx)
    lb_o, lb_b = _clearance_bounds(bx, by, bc, bs, ccfg, geo, gidx)
    cache[CACHE_LB + 3], cache[CACHE_LB + 4], cache[CACHE_LB + 5] = 1.0, lb_o, lb_b
    if (la_o + lb_o - d >= 2.0 * (m_obs - tol) + _LB_EPS
            and la_b + lb_b - d >= 2.0 * (m_bnd - tol) + _LB_EPS):
        return True
    # Clearances beyond these caps already suffice (the next interval of the chain reuses
    # b's when its own caps are no larger).
    cap_o = m_obs + d
    cap_b = m_bnd + d
    if known and cache[3] >= cap_o and cache[4] >= cap_b:
        ca_o, ca_b = cache[1], cache[2]
    else:
        ca_o, ca_b = _clearances_cs(ax, ay, cache[CACHE_QC], cache[CACHE_QS], ccfg, geo, gidx,
                                    cap_o, cap_b)
    cb_o, cb_b = _clearances_cs(bx, by, bc, bs, ccfg, geo, gidx, cap_o, cap_b)
    cache[0], cache[1], cache[2], cache[3], cache[4] = 1.0, cb_o, cb_b, cap_o, cap_b
    if ca_o + cb_o - d >= 2.0 * (m_obs - tol) and ca_b + cb_b - d >= 2.0 * (m_bnd - tol):
        return True  # the common case: no halving needed
    # An explicit stack of intervals in ``cache`` (rows of _STACK_COLS): poses (a, b),
    # clearances at both ends, sweep bound.
    s0 = CACHE_ROWS + 2 * offsets.shape[0]
    stack = cache  # row r starts at s0 + r * _STACK_COLS
    stack[s0 + 0], stack[s0 + 1], stack[s0 + 2] = ax, ay, ayaw
    stack[s0 + 3], stack[s0 + 4], stack[s0 + 5] = bx, by, byaw
    stack[s0 + 6], stack[s0 + 7], stack[s0 + 8], stack[s0 + 9], stack[s0 + 10] = \
        ca_o, ca_b, cb_o, cb_b, d
    top = 1
    while top > 0:
        top -= 1
        e = s0 + top * _STACK_COLS  # row top: read before it is overwritten below
        d = stack[e + 10]
        if (stack[e + 6] + stack[e + 8] - d >= 2.0 * (m_obs - tol)
                and stack[e + 7] + stack[e + 9] - d >= 2.0 * (m_bnd - tol)):
            continue
        if d <= big or top + 2 > _STACK_ROWS:
            if d <= big:
                continue
            return False  # deeper than the stack allows: treat as blocked
        # The arc's midpoint: half the turn, the chord rotated back by a quarter of it.
        turn = _wrap_pi(stack[e + 5] - stack[e + 2])
        ratio = 0.5
        if abs(turn) > 1e-9:
            ratio = math.sin(0.25 * abs(turn)) / math.sin(0.5 * abs(turn))
        rc = math.cos(-0.25 * turn)
        rs = math.sin(-0.25 * turn)
        dx = stack[e + 3] - stack[e + 0]
        dy = stack[e + 4] - stack[e + 1]
        mx = stack[e + 0] + ratio * (rc * dx - rs * dy)
        my = stack[e + 1] + ratio * (rs * dx + rc * dy)
        myaw = stack[e + 2] + 0.5 * turn
        cm_o, cm_b = clearances(mx, my, myaw, ccfg, geo, gidx,
                                m_obs + 0.5 * d, m_bnd + 0.5 * d)
        if cm_o < m_obs - big or cm_b < m_bnd - big:
            return False
        h = 0.5 * d
        # Row top + 1 (the second half) first: row top is e itself.
        f = e + _STACK_COLS
        stack[f + 0], stack[f + 1], stack[f + 2] = mx, my, myaw
        stack[f + 3], stack[f + 4], stack[f + 5] = stack[e + 3], stack[e + 4], stack[e + 5]
        stack[f + 6], stack[f + 7], stack[f + 8], stack[f + 9] = \
            cm_o, cm_b, stack[e + 8], stack[e + 9]
        stack[f + 10] = h
        stack[e + 3], stack[e + 4], stack[e + 5] = mx, my, myaw
        stack[e + 8], stack[e + 9], stack[e + 10] = cm_o, cm_b, h
        top += 2
    return True
