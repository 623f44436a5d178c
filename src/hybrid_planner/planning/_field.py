"""Compiled set-up kernels whose cost follows the search, not the bounds (issue 15 item 3).

* **The obstacle distance field**, in square tiles of ``TILE`` x ``TILE`` cells computed when
  first looked up: each tile rasterises only the geometry near it (a window reaching ``pad``
  cells beyond the tile) and runs an exact Euclidean distance transform there (Felzenszwalb
  and Huttenlocher's lower envelope of parabolas, in integer squared cell distances). A stored
  value is exact wherever the true distance is at most ``pad`` cells (the nearest occupied
  cell then lies inside the window) and is capped at ``pad`` x resolution elsewhere; every
  consumer compares it with thresholds below that cap. With ``pad`` = 0 the window is the
  whole grid (small worlds): one transform, values exact everywhere, bit-identical to
  ``scipy.ndimage.distance_transform_edt`` on the same occupancy grid (tests).
* **The holonomic heuristic**, a reverse resumable A* (Silver 2005) from the goal cell towards
  the start cell: a cell's value is final once the search has closed it, so a query for a
  cell not yet closed resumes the search until it is (or the reachable cells are exhausted:
  unreachable, inf). With a consistent heuristic the closed values are the shortest
  8-connected distances, as the full grid Dijkstra gave them.
* **The car-centre passage test**: best-first flood from the start's cell towards the goal's
  over the cells whose field value reaches a threshold, stopping when it meets the goal's
  cell (connected) or runs out (not).

numba caches each kernel with the code it calls from other modules but checks only its own
file for changes: every change here must bump the "_field revision" comment in
``_kernels.py`` and ``_search_kernel.py`` (else their cached kernels keep the old code and
layout: crashes).

The field travels into the compiled checks as one tuple ``fld = (tiles, fdata, idata)``
(``pack_field``): the tiles, a float blob (``fcfg`` then the geometry) and an integer blob
(offsets ``I_*``, the per-tile flags, the per-tile buckets). The holonomic heuristic is
``holo = (*fld, hf, hi)`` likewise. Few arrays per tuple: numba counts references per array
argument, and these tuples are passed on every pose check and heuristic lookup.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ._compile import _jit, np_max, np_min

TILE = 64  # cells per tile side

# Indices into ``fcfg``.
F_OX = 0  # grid origin (m)
F_OY = 1
F_RES = 2  # cell size (m)
F_NX = 3  # grid columns, rows
F_NY = 4
F_NTX = 5  # tile columns, rows
F_NTY = 6
F_PAD = 7  # cells a tile's window reaches beyond it (0: whole grid, computed at once)
F_CAP = 8  # stored values are capped here (m; inf with pad 0)
F_X0 = 9  # the bounds (m): cells whose centre lies outside are occupied
F_Y0 = 10
F_X1 = 11
F_Y1 = 12
F_SIZE = 13

_INF = 1e300
U = np.uint64  # an array index known to be >= 0 (see _squared_edt_rows)


@_jit
def _rasterise(fcfg: np.ndarray, poly_xy: np.ndarray, poly_start: np.ndarray,
               segments: np.ndarray, points: np.ndarray, polys: np.ndarray, segs: np.ndarray,
               pts: np.ndarray, r0: int, c0: int, h: int, w: int) -> np.ndarray:
    """Occupancy (h, w) of the grid cells [r0, r0 + h) x [c0, c0 + w): cells off the grid or
    whose centre lies outside the bounds, polygon interiors (cell centre inside, even-odd),
    cells a segment crosses (sampled every quarter cell) and cells holding a point, exactly as
    the whole-grid rasterisation marks them. ``polys``, ``segs``, ``pts`` list the items to
    draw (indices)."""
    ox, oy, res = fcfg[F_OX], fcfg[F_OY], fcfg[F_RES]
    nx, ny = int(fcfg[F_NX]), int(fcfg[F_NY])
    x0, y0, x1, y1 = fcfg[F_X0], fcfg[F_Y0], fcfg[F_X1], fcfg[F_Y1]
    # The columns off the grid or outside the bounds, once: every row inside takes them.
    outside = np.zeros(w, dtype=np.bool_)
    for j in range(w):
        c = c0 + j
        if c < 0 or c >= nx:
            outside[j] = True
        else:
            cx = ox + (c + 0.5) * res
            outside[j] = cx < x0 or cx > x1
    occ = np.empty((h, w), dtype=np.bool_)
    for i in range(h):
        r = r0 + i
        cy = oy + (r + 0.5) * res
        row_out = r < 0 or r >= ny or cy < y0 or cy > y1
        for j in range(w):
            occ[i, j] = row_out or outside[j]
    xs = np.empty(max(1, poly_xy.shape[0]))
    for pi in range(polys.shape[0]):
        p = polys[pi]
        a, b = poly_start[p], poly_start[p + 1]
        k = b - a
        ymin, ymax = poly_xy[a, 1], poly_xy[a, 1]
        xmin, xmax = poly_xy[a, 0], poly_xy[a, 0]
        for q in range(a, b):
            ymin = min(ymin, poly_xy[q, 1])
            ymax = max(ymax, poly_xy[q, 1])
            xmin = min(xmin, poly_xy[q, 0])
            xmax = max(xmax, poly_xy[q, 0])
        ra = max(0, math.ceil((ymin - oy) / res - 0.5), r0)
        rb = min(ny - 1, math.floor((ymax - oy) / res - 0.5), r0 + h - 1)
        ca = max(0, math.ceil((xmin - ox) / res - 0.5), c0)
        cb = min(nx - 1, math.floor((xmax - ox) / res - 0.5), c0 + w - 1)
        for r in range(ra, rb + 1):
            y = oy + (r + 0.5) * res
            m = 0
            for i in range(k):
                px1, py1 = poly_xy[a + i, 0], poly_xy[a + i, 1]
                px2, py2 = poly_xy[a + (i + 1) % k, 0], poly_xy[a + (i + 1) % k, 1]
                if (py1 > y) != (py2 > y):
                    xs[m] = px1 + (y - py1) * (px2 - px1) / (py2 - py1)
                    m += 1
            if m == 0:
                continue
            for c in range(ca, cb + 1):
                x = ox + (c + 0.5) * res
                count = 0
                for i in range(m):
                    if x < xs[i]:
                        count += 1
                if count % 2 == 1:
                    occ[r - r0, c - c0] = True
    for si in range(segs.shape[0]):
        g = segs[si]
        ax, ay = segments[g, 0, 0], segments[g, 0, 1]
        bx, by = segments[g, 1, 0], segments[g, 1, 1]
        n = max(2, math.ceil(math.hypot(bx - ax, by - ay) / (0.25 * res)) + 1)
        for i in range(n):
            t = i / (n - 1)
            c = min(max(math.floor((ax + t * (bx - ax) - ox) / res), 0), nx - 1) - c0
            r = min(max(math.floor((ay + t * (by - ay) - oy) / res), 0), ny - 1) - r0
            if 0 <= r < h and 0 <= c < w:
                occ[r, c] = True
    for qi in range(pts.shape[0]):
        q = pts[qi]
        c = min(max(math.floor((points[q, 0] - ox) / res), 0), nx - 1) - c0
        r = min(max(math.floor((points[q, 1] - oy) / res), 0), ny - 1) - r0
        if 0 <= r < h and 0 <= c < w:
            occ[r, c] = True
    return occ


@_jit
def squared_edt(occ: np.ndarray) -> np.ndarray:
    """Exact squared Euclidean distance (in cells) from each cell to the nearest occupied one
    (inf when there is none)."""
    h, w = occ.shape
    d2 = np.empty((h, w))
    _squared_edt_rows(occ, d2, np.empty((1, 1, 1)), 0.0, 0)
    return d2


@_jit
def _squared_edt_rows(occ: np.ndarray, d2: np.ndarray, tiles: np.ndarray, res: float,
                      ntx: int) -> None:
    """``squared_edt(occ)`` into ``d2`` (ntx == 0), or, with ntx > 0, each row's distances
    in metres (``sqrt(d2) * res``) straight into the (ntiles, TILE, TILE) ``tiles`` of a
    grid ``ntx`` tiles wide (``store_all`` without the whole-grid array in between).

    First the column distances, swept row by row (the nearest occupied cell above each cell
    going down, one running index per column, without a branch: a contiguous loop, where a
    walk down each column strode across the grid). Then, going up, each row's cells, with the
    nearest occupied cell below folded in on the way, as the 1D squared distance transform
    of Felzenszwalb and Huttenlocher: the lower envelope of the parabolas (q - p)^2 + g(p)^2
    of the row's columns p. Their intersections are kept as fractions zn / zd of integers and
    compared by cross-multiplication, so every decision is the exact one and no division is
    made (a float division per step cost half of a 20 m grid's transform); the hull's top
    site stays in locals (only the sites below it are stored). A row wholly occupied (the
    rim outside the bounds, a road boundary along a row) is all zeros without an envelope.
    The values are exact integers, so the order of the passes cannot change them (tests:
    equal to scipy's transform on random grids).

    Every array is indexed with unsigned integers (``U``): with a signed index numba adds a
    negative-index fix-up to each access, which cost a third of this transform (170 -> 123 us
    on a 206 x 206 grid). The unsigned values only index, never enter the arithmetic (numba
    types an unsigned-signed mix as float)."""
    h, w = occ.shape
    # A column distance of h or more: no occupied cell in the column (sentinels far apart
    # enough that the running differences never come back below h).
    far = h + w + 1
    g = np.empty((h, w), dtype=np.int32)  # rows above: i - (nearest occupied row at or above)
    last = np.full(w, -far, dtype=np.int32)
    for i in range(h):
        ui = U(i)
        for j in range(w):
            uj = U(j)
            last[uj] = i if occ[ui, uj] else last[uj]
            g[ui, uj] = i - last[uj]
    below = np.full(w, h + far, dtype=np.int32)  # the nearest occupied row at or below
    # The hull below its top, one row of four per site (32 bytes together, where four arrays
    # cost 5-15 % more): the site p, its g^2 + p^2, and where it takes over from the site
    # below it, zn / zd (zd = 0: from -inf).
    hull = np.empty((w + 1, 4), dtype=np.int64)
    out = np.empty(w)
    for i in range(h - 1, -1, -1):
        ui = U(i)
        free = 0
        for q in range(w):
            free += not occ[ui, U(q)]
        if free == 0:
            for q in range(w):
                below[U(q)] = i
                out[U(q)] = 0.0
        else:
            k = -1  # index of the top site
            tv = tfv = tzn = tzd = 0  # the top site, its g^2 + p^2 and where it takes over
            for q in range(w):
                uq = U(q)
                below[uq] = i if occ[ui, uq] else below[uq]
                gq = min(g[ui, uq], below[uq] - i)
                if gq >= h:
                    continue  # no occupied cell in this column
                a = int(gq) * gq + q * q
                if k < 0:
                    k, tv, tfv, tzn, tzd = 0, q, a, 0, 0
                    continue
                num = a - tfv
                den = 2 * (q - tv)
                # the intersection with the top site, num / den, at or left of the top's own
                while tzd != 0 and num * tzd <= tzn * den:
                    k -= 1
                    uk = U(k)
                    tv, tfv, tzn, tzd = hull[uk, U(0)], hull[uk, U(1)], hull[uk, U(2)], \
                        hull[uk, U(3)]
                    num = a - tfv
                    den = 2 * (q - tv)
                uk = U(k)
                hull[uk, U(0)], hull[uk, U(1)], hull[uk, U(2)], hull[uk, U(3)] = \
                    tv, tfv, tzn, tzd
                k += 1
                tv, tfv, tzn, tzd = q, a, num, den
            if k < 0:  # no occupied cell in the grid: every value is inf
                if ntx == 0:
                    for j in range(w):
                        d2[ui, U(j)] = _INF
                else:
                    base = (i // TILE) * ntx
                    for j in range(w):
                        tiles[U(base + j // TILE), U(i % TILE), U(j % TILE)] = _INF
                continue
            uk = U(k)
            hull[uk, U(0)], hull[uk, U(1)], hull[uk, U(2)], hull[uk, U(3)] = tv, tfv, tzn, tzd
            j = 0
            for q in range(w):
                while j < k and hull[U(j + 1), U(2)] < q * hull[U(j + 1), U(3)]:
                    j += 1
                uj = U(j)
                p = hull[uj, U(0)]
                out[U(q)] = float((q - p) * (q - p) + (hull[uj, U(1)] - p * p))
        if ntx == 0:
            for q in range(w):
                d2[ui, U(q)] = out[U(q)]
            continue
        # Every value of the row is finite: straight runs of square roots, a tile row at a
        # time.
        base = (i // TILE) * ntx
        r = U(i % TILE)
        for tj in range((w + TILE - 1) // TILE):
            row = tiles[U(base + tj), r]
            j0 = tj * TILE
            for jj in range(min(TILE, w - j0)):
                row[U(jj)] = math.sqrt(out[U(j0 + jj)]) * res


# Offsets into ``idata`` (the integer blob of ``fld``; ``fdata`` starts with ``fcfg``).
I_DONE = 0  # where the per-tile "computed" flags start
I_PSTART = 1  # polygon vertex ranges (I_NPOLY + 1 entries)
I_NPOLY = 2
I_PXY = 3  # polygon vertices in fdata (I_NPXY x 2)
I_NPXY = 4
I_SEG = 5  # segments in fdata (I_NSEG x 2 x 2)
I_NSEG = 6
I_PTS = 7  # points in fdata (I_NPTS x 2)
I_NPTS = 8
I_PB = 9  # per-tile buckets (start arrays of ntiles + 1, then items) of polygons,
I_PBI = 10  # segments and points whose bounding box reaches the tile's window
I_SB = 11
I_SBI = 12
I_QB = 13
I_QBI = 14
I_NTILES = 15
I_SIZE = 16


def pack_field(fcfg: np.ndarray, poly_xy: np.ndarray, poly_start: np.ndarray,
               segments: np.ndarray, points: np.ndarray, ntiles: int,
               buckets: tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The field as three arrays ``(tiles, fdata, idata)``: few arrays to pass keeps each
    compiled call cheap (numba counts references per array argument)."""
    fparts = [fcfg, poly_xy.ravel(), segments.ravel(), points.ravel()]
    fdata = np.concatenate([np.asarray(p, dtype=float) for p in fparts])
    head = np.zeros(I_SIZE, dtype=np.int64)
    iparts: list[np.ndarray] = [head, np.zeros(ntiles, dtype=np.int64), poly_start,
                                *buckets]
    at = 0
    offsets = []
    for part in iparts:
        offsets.append(at)
        at += len(part)
    head[I_DONE], head[I_PSTART] = offsets[1], offsets[2]
    head[I_PB], head[I_PBI], head[I_SB], head[I_SBI], head[I_QB], head[I_QBI] = offsets[3:9]
    head[I_NPOLY] = len(poly_start) - 1
    head[I_PXY], head[I_NPXY] = len(fcfg), len(poly_xy)
    head[I_SEG], head[I_NSEG] = len(fcfg) + poly_xy.size, len(segments)
    head[I_PTS], head[I_NPTS] = len(fcfg) + poly_xy.size + segments.size, len(points)
    head[I_NTILES] = ntiles
    idata = np.concatenate([np.asarray(p, dtype=np.int64) for p in iparts])
    return np.empty((ntiles, TILE, TILE)), fdata, idata


@_jit
def build_geometry(xy: np.ndarray, counts: np.ndarray, bxy: np.ndarray, bcounts: np.ndarray,
                   points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                                np.ndarray, np.ndarray, np.ndarray,
                                                np.ndarray, np.ndarray, np.ndarray]:
    """The obstacle geometry in the arrays the field and the checkers use, from the polygons'
    vertices ``xy`` (K, 2; polygon after polygon, ``counts`` (P,) each), the road boundaries'
    vertices ``bxy`` (polyline after polyline, ``bcounts`` each) and the points (Q, 2), in one
    compiled call (as numpy calls these cost ~40 us of a 20 m world's set-up):

    ``poly_start`` (P + 1: each polygon's first vertex), ``edges`` (K, 2, 2: each polygon's
    edges, the last closing on its first vertex), ``owner`` (K: each edge's polygon),
    ``poly_boxes`` (P, 4), ``boundary`` (the polylines' segments), ``segments`` (the edges then
    the boundary segments), ``seg_boxes`` (their boxes: xmin, ymin, xmax, ymax), ``vertices``
    (the polygons' vertices then the points), ``vertex_boxes`` (each vertex twice: its box)
    and ``obox`` (4: the bounding box of the edges
    and vertices, +inf / -inf when there are none). Values as ``polygon_arrays`` and numpy's
    stacking give them (tests)."""
    npoly = counts.shape[0]
    k = xy.shape[0]
    poly_start = np.zeros(npoly + 1, dtype=np.int64)
    for p in range(npoly):
        poly_start[p + 1] = poly_start[p] + counts[p]
    nb = 0
    for b in range(bcounts.shape[0]):
        nb += max(bcounts[b] - 1, 0)
    segments = np.empty((k + nb, 2, 2))
    owner = np.empty(k, dtype=np.int64)
    poly_boxes = np.empty((npoly, 4))
    for p in range(npoly):
        a, e = poly_start[p], poly_start[p + 1]
        bx0, by0, bx1, by1 = xy[a, 0], xy[a, 1], xy[a, 0], xy[a, 1]
        for i in range(a, e):
            j = i + 1 if i + 1 < e else a
            segments[i, 0, 0], segments[i, 0, 1] = xy[i, 0], xy[i, 1]
            segments[i, 1, 0], segments[i, 1, 1] = xy[j, 0], xy[j, 1]
            owner[i] = p
            bx0 = np_min(bx0, xy[i, 0])
            by0 = np_min(by0, xy[i, 1])
            bx1 = np_max(bx1, xy[i, 0])
            by1 = np_max(by1, xy[i, 1])
        poly_boxes[p, 0], poly_boxes[p, 1], poly_boxes[p, 2], poly_boxes[p, 3] = \
            bx0, by0, bx1, by1
    at, v0 = k, 0
    for b in range(bcounts.shape[0]):
        for i in range(v0, v0 + bcounts[b] - 1):
            segments[at, 0, 0], segments[at, 0, 1] = bxy[i, 0], bxy[i, 1]
            segments[at, 1, 0], segments[at, 1, 1] = bxy[i + 1, 0], bxy[i + 1, 1]
            at += 1
        v0 += bcounts[b]
    seg_boxes = np.empty((k + nb, 4))
    for i in range(k + nb):
        ax, ay = segments[i, 0, 0], segments[i, 0, 1]
        bx, by = segments[i, 1, 0], segments[i, 1, 1]
        seg_boxes[i, 0], seg_boxes[i, 1] = np_min(ax, bx), np_min(ay, by)
        seg_boxes[i, 2], seg_boxes[i, 3] = np_max(ax, bx), np_max(ay, by)
    nq = points.shape[0]
    vertices = np.empty((k + nq, 2))
    vertices[:k] = xy
    vertices[k:] = points
    vertex_boxes = np.empty((k + nq, 4))
    vertex_boxes[:, :2] = vertices
    vertex_boxes[:, 2:] = vertices
    obox = np.array([np.inf, np.inf, -np.inf, -np.inf])
    if k + nq > 0:
        obox[0], obox[1], obox[2], obox[3] = vertices[0, 0], vertices[0, 1], vertices[0, 0], \
            vertices[0, 1]
        for i in range(k):
            obox[0] = min(obox[0], seg_boxes[i, 0])
            obox[1] = min(obox[1], seg_boxes[i, 1])
            obox[2] = max(obox[2], seg_boxes[i, 2])
            obox[3] = max(obox[3], seg_boxes[i, 3])
        for i in range(k + nq):
            obox[0] = min(obox[0], vertices[i, 0])
            obox[1] = min(obox[1], vertices[i, 1])
            obox[2] = max(obox[2], vertices[i, 0])
            obox[3] = max(obox[3], vertices[i, 1])
    return (poly_start, segments[:k], owner, poly_boxes, segments[k:], segments, seg_boxes,
            vertices, vertex_boxes, obox)


@_jit
def pack_eager(fcfg: np.ndarray, poly_xy: np.ndarray, poly_start: np.ndarray,
               segments: np.ndarray, points: np.ndarray,
               ntiles: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``pack_field`` of a field computed at once (every bucket list empty: one window), in
    one compiled call; the same three arrays."""
    nf = fcfg.shape[0]
    npx, nseg, npts = poly_xy.shape[0], segments.shape[0], points.shape[0]
    fdata = np.empty(nf + 2 * npx + 4 * nseg + 2 * npts)
    fdata[:nf] = fcfg
    at = nf
    for i in range(npx):
        fdata[at], fdata[at + 1] = poly_xy[i, 0], poly_xy[i, 1]
        at += 2
    for i in range(nseg):
        fdata[at], fdata[at + 1] = segments[i, 0, 0], segments[i, 0, 1]
        fdata[at + 2], fdata[at + 3] = segments[i, 1, 0], segments[i, 1, 1]
        at += 4
    for i in range(npts):
        fdata[at], fdata[at + 1] = points[i, 0], points[i, 1]
        at += 2
    npoly1 = poly_start.shape[0]
    # head, done flags, polygon starts, then three (start, items) bucket lists: ntiles + 1
    # zeros each and no items.
    idata = np.zeros(I_SIZE + ntiles + npoly1 + 3 * (ntiles + 1), dtype=np.int64)
    idata[I_DONE] = I_SIZE
    idata[I_PSTART] = I_SIZE + ntiles
    idata[I_SIZE + ntiles:I_SIZE + ntiles + npoly1] = poly_start
    at = I_SIZE + ntiles + npoly1
    for which in (I_PB, I_SB, I_QB):
        idata[which] = at
        at += ntiles + 1
        idata[which + 1] = at  # the (empty) item list
    idata[I_NPOLY] = npoly1 - 1
    idata[I_PXY], idata[I_NPXY] = nf, npx
    idata[I_SEG], idata[I_NSEG] = nf + 2 * npx, nseg
    idata[I_PTS], idata[I_NPTS] = nf + 2 * npx + 4 * nseg, npts
    idata[I_NTILES] = ntiles
    return np.empty((ntiles, TILE, TILE)), fdata, idata


@_jit
def _geometry(fld: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    fdata, k = fld[1], fld[2]
    poly_xy = fdata[k[I_PXY]:k[I_PXY] + 2 * k[I_NPXY]].reshape((k[I_NPXY], 2))
    poly_start = k[k[I_PSTART]:k[I_PSTART] + k[I_NPOLY] + 1]
    segments = fdata[k[I_SEG]:k[I_SEG] + 4 * k[I_NSEG]].reshape((k[I_NSEG], 2, 2))
    points = fdata[k[I_PTS]:k[I_PTS] + 2 * k[I_NPTS]].reshape((k[I_NPTS], 2))
    return poly_xy, poly_start, segments, points


@_jit
def _bucket(k: np.ndarray, which: int, t: int) -> np.ndarray:
    start = k[which]
    items = k[which + 1]
    return k[items + k[start + t]:items + k[start + t + 1]]


@_jit
def compute_tile(fld: Any, t: int) -> None:
    """Rasterises the window around tile ``t`` and stores its exact (capped) distances."""
    tiles, fcfg, k = fld[0], fld[1], fld[2]
    poly_xy, poly_start, segments, points = _geometry(fld)
    ntx = int(fcfg[F_NTX])
    pad = int(fcfg[F_PAD])
    res, cap = fcfg[F_RES], fcfg[F_CAP]
    ty, tx = t // ntx, t % ntx
    r0, c0 = ty * TILE - pad, tx * TILE - pad
    size = TILE + 2 * pad
    occ = _rasterise(fcfg, poly_xy, poly_start, segments, points, _bucket(k, I_PB, t),
                     _bucket(k, I_SB, t), _bucket(k, I_QB, t), r0, c0, size, size)
    d2 = squared_edt(occ)
    ut = U(t)
    for i in range(TILE):  # (unsigned indices: no negative-index fix-ups)
        ui, ri = U(i), U(pad + i)
        for j in range(TILE):
            v = d2[ri, U(pad + j)]
            d = math.sqrt(v) * res if v < _INF else _INF
            tiles[ut, ui, U(j)] = d if d < cap else cap
    k[k[I_DONE] + t] = 1


@_jit
def rasterise_all(fld: Any) -> np.ndarray:
    """Occupancy of the whole grid in one window."""
    fcfg = fld[1]
    poly_xy, poly_start, segments, points = _geometry(fld)
    return _rasterise(fcfg, poly_xy, poly_start, segments, points,
                      np.arange(poly_start.shape[0] - 1), np.arange(segments.shape[0]),
                      np.arange(points.shape[0]), 0, 0, int(fcfg[F_NY]), int(fcfg[F_NX]))


@_jit
def transform_all(fld: Any, occ: np.ndarray) -> None:
    """``store_all(fld, squared_edt(occ))``: the whole grid's exact distances in the tiles,
    written row by row as the transform makes them."""
    tiles, fcfg, k = fld[0], fld[1], fld[2]
    _squared_edt_rows(occ, tiles[0], tiles, fcfg[F_RES], int(fcfg[F_NTX]))
    k[k[I_DONE]:k[I_DONE] + k[I_NTILES]] = 1


@_jit
def store_all(fld: Any, d2: np.ndarray) -> None:
    """Stores the whole grid's squared cell distances ``d2`` (from ``squared_edt`` of
    ``rasterise_all``) as metres in the tiles: exact values everywhere."""
    tiles, fcfg, k = fld[0], fld[1], fld[2]
    ntx = int(fcfg[F_NTX])
    res = fcfg[F_RES]
    for r in range(int(fcfg[F_NY])):  # the tiles' cells beyond the grid are never read
        for c in range(int(fcfg[F_NX])):
            v = d2[r, c]
            d = math.sqrt(v) * res if v < _INF else _INF
            tiles[(r // TILE) * ntx + c // TILE, r % TILE, c % TILE] = d
    k[k[I_DONE]:k[I_DONE] + k[I_NTILES]] = 1


@_jit
def window_values(fld: Any, r0: int, c0: int, h: int, w: int, pad: int, polys: np.ndarray,
                  segs: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Distances (m) of the grid cells [r0, r0 + h) x [c0, c0 + w), exact up to ``pad``
    cells and capped there: one transform over the window grown by ``pad`` with the items
    listed (those whose bounding box reaches it)."""
    fcfg = fld[1]
    poly_xy, poly_start, segments, points = _geometry(fld)
    res, cap = fcfg[F_RES], pad * fcfg[F_RES]
    occ = _rasterise(fcfg, poly_xy, poly_start, segments, points, polys, segs, pts,
                     r0 - pad, c0 - pad, h + 2 * pad, w + 2 * pad)
    d2 = squared_edt(occ)
    out = np.empty((h, w))
    for i in range(h):  # (unsigned indices: no negative-index fix-ups)
        ui, ri = U(i), U(pad + i)
        for j in range(w):
            v = d2[ri, U(pad + j)]
            d = math.sqrt(v) * res if v < _INF else _INF
            out[ui, U(j)] = d if d < cap else cap
    return out


@_jit
def tiles_done(fld: Any) -> int:
    k = fld[2]
    return int(k[k[I_DONE]:k[I_DONE] + k[I_NTILES]].sum())


@_jit
def field_value(fld: Any, row: int, col: int) -> float:
    """Stored distance (m) of grid cell (row, col), clipped into the grid; computes its tile
    on first use."""
    tiles, fcfg, k = fld[0], fld[1], fld[2]
    nx, ny = int(fcfg[F_NX]), int(fcfg[F_NY])
    col = min(max(col, 0), nx - 1)
    row = min(max(row, 0), ny - 1)
    t = (row // TILE) * int(fcfg[F_NTX]) + col // TILE
    if k[k[I_DONE] + t] == 0:
        compute_tile(fld, t)
    return tiles[t, row % TILE, col % TILE]


@_jit
def field_at_points(fld: Any, xy: np.ndarray) -> np.ndarray:
    """Stored distances (N,) at points (N, 2): the value of the cell holding each point."""
    tiles, fcfg, k = fld[0], fld[1], fld[2]
    ox, oy, res = fcfg[F_OX], fcfg[F_OY], fcfg[F_RES]
    nx, ny, ntx = int(fcfg[F_NX]), int(fcfg[F_NY]), int(fcfg[F_NTX])
    done0 = k[I_DONE]
    out = np.empty(xy.shape[0])
    for i in range(xy.shape[0]):  # (unsigned indices: no negative-index fix-ups)
        ui = U(i)
        col = min(max(math.floor((xy[ui, U(0)] - ox) / res), 0), nx - 1)
        row = min(max(math.floor((xy[ui, U(1)] - oy) / res), 0), ny - 1)
        t = (row // TILE) * ntx + col // TILE
        if k[U(done0 + t)] == 0:
            compute_tile(fld, t)
        out[ui] = tiles[U(t), U(row % TILE), U(col % TILE)]
    return out


@_jit
def field_dense(fld: Any) -> np.ndarray:
    """The whole (ny, nx) grid of stored distances (computes every tile)."""
    fcfg = fld[1]
    nx, ny = int(fcfg[F_NX]), int(fcfg[F_NY])
    out = np.empty((ny, nx))
    for r in range(ny):
        for c in range(nx):
            out[r, c] = field_value(fld, r, c)
    return out


# --- the car-centre passage test ---

_FLOOD_KEYS = 4.0  # bucket-queue keys per cell of distance to the goal's cell


@_jit
def connected(fld: Any, threshold: float, r0: int, c0: int, r1: int, c1: int) -> bool:
    """Whether an 8-connected chain of grid cells whose stored distance is at least
    ``threshold`` links cell (r0, c0) to cell (r1, c1) (both clipped into the grid):
    best-first from the first towards the second, stopping when it is met. The open cells
    wait in a bucket queue keyed on their distance to the goal's cell in quarter cells (a
    neighbour's key differs from its cell's by at most six, so a push and a pop cost O(1);
    the queue's entries live in a pool that grows with the cells reached, not with the
    grid). Until this release a binary heap keyed on the squared distance: the same verdicts,
    which do not depend on the order, at a few times the cost per cell."""
    fcfg = fld[1]
    nx, ny = int(fcfg[F_NX]), int(fcfg[F_NY])
    r0, c0 = min(max(r0, 0), ny - 1), min(max(c0, 0), nx - 1)
    r1, c1 = min(max(r1, 0), ny - 1), min(max(c1, 0), nx - 1)
    if field_value(fld, r0, c0) < threshold or field_value(fld, r1, c1) < threshold:
        return False
    if r0 == r1 and c0 == c1:
        return True
    seen = np.zeros(nx * ny, dtype=np.bool_)
    # Each bucket a stack of pool entries: head[key] the top one, below[e] the next.
    head = np.full(int(_FLOOD_KEYS * math.hypot(nx, ny)) + 2, -1, dtype=np.int64)
    cells = np.empty(1024, dtype=np.int64)
    below = np.empty(1024, dtype=np.int64)
    used = 1
    start = r0 * nx + c0
    seen[start] = True
    low = int(_FLOOD_KEYS * math.sqrt((r0 - r1) ** 2 + (c0 - c1) ** 2))
    cells[0], below[0], head[low] = start, -1, 0
    top = head.shape[0]
    # ``field_value`` of the neighbours written out below with the arrays in locals (as a
    # call it passed the field's arrays again for every neighbour).
    tiles, k = fld[0], fld[2]
    ntx = int(fcfg[F_NTX])
    done0 = k[I_DONE]
    while True:
        while low < top and head[low] < 0:
            low += 1
        if low == top:
            return False
        e = head[low]
        head[low] = below[e]
        idx = cells[e]
        r, c = idx // nx, idx % nx
        for dr in range(-1, 2):
            for dc in range(-1, 2):
                rr, cc = r + dr, c + dc
                if rr < 0 or cc < 0 or rr >= ny or cc >= nx:
                    continue
                j = rr * nx + cc
                if seen[j]:
                    continue
                seen[j] = True
                t = (rr // TILE) * ntx + cc // TILE
                if k[done0 + t] == 0:
                    compute_tile(fld, t)
                if tiles[t, rr % TILE, cc % TILE] < threshold:
                    continue
                if rr == r1 and cc == c1:
                    return True
                if used == cells.shape[0]:
                    more_c = np.empty(2 * used, dtype=np.int64)
                    more_b = np.empty(2 * used, dtype=np.int64)
                    more_c[:used] = cells
                    more_b[:used] = below
                    cells, below = more_c, more_b
                key = int(_FLOOD_KEYS * math.sqrt((rr - r1) ** 2 + (cc - c1) ** 2))
                cells[used], below[used], head[key] = j, head[key], used
                used += 1
                if key < low:
                    low = key


# --- the holonomic heuristic: reverse resumable A* ---

# ``holo = (tiles, fdata, idata, hf, hi)``: the field's three arrays, then a float blob
# hf = [hcfg (H_SIZE) | dist (n) | heap keys (m) | heap g (m)] and an integer blob
# hi = [hst (HS_SIZE) | free flags (n: 0 unknown, 1 free, 2 blocked) | closed (n) |
# heap cells (m)], n cells, m = 8 n + 1 open-list entries at most.
H_OX = 0  # heuristic grid origin, cell (m)
H_OY = 1
H_CELL = 2
H_INNER = 3  # a cell is free when the field at its centre reaches this (m)
H_SIZE = 4
HS_NX = 0
HS_NY = 1
HS_TARGET_R = 2  # the cell the reverse search heads for (the start's)
HS_TARGET_C = 3
HS_HEAP = 4  # entries in its open list
HS_N = 5  # cells
HS_M = 6  # open-list capacity
HS_SIZE = 7


def pack_holonomic(fld: tuple[np.ndarray, ...], hcfg: np.ndarray,
                   hst: np.ndarray) -> tuple[np.ndarray, ...]:
    """``holo`` for a grid of ``hst[HS_NX] x hst[HS_NY]`` cells (the open list's memory is
    only touched as far as it is used)."""
    n = int(hst[HS_NX] * hst[HS_NY])
    m = 8 * n + 1
    hst[HS_N], hst[HS_M] = n, m
    hf = np.empty(H_SIZE + n + 2 * m)
    hf[:H_SIZE] = hcfg
    hf[H_SIZE:H_SIZE + n] = np.inf
    hi = np.zeros(HS_SIZE + 2 * n + m, dtype=np.int64)
    hi[:HS_SIZE] = hst
    return (*fld, hf, hi)


@_jit
def _holo_free(holo: Any, idx: int) -> bool:
    hf, hi = holo[3], holo[4]
    s = hi[HS_SIZE + idx]
    if s == 0:
        nx = hi[HS_NX]
        r, c = idx // nx, idx % nx
        cx = hf[H_OX] + (c + 0.5) * hf[H_CELL]
        cy = hf[H_OY] + (r + 0.5) * hf[H_CELL]
        fld = (holo[0], holo[1], holo[2])
        fcfg = holo[1]
        d = field_value(fld, math.floor((cy - fcfg[F_OY]) / fcfg[F_RES]),
                        math.floor((cx - fcfg[F_OX]) / fcfg[F_RES]))
        s = 1 if d >= hf[H_INNER] else 2
        hi[HS_SIZE + idx] = s
    return s == 1


@_jit
def _holo_h(hi: np.ndarray, cell: float, r: int, c: int) -> float:
    """Octile distance (m) to the target cell: consistent for 8-connected moves."""
    dr = abs(r - hi[HS_TARGET_R])
    dc = abs(c - hi[HS_TARGET_C])
    lo, hi_ = min(dr, dc), max(dr, dc)
    return cell * ((hi_ - lo) + math.sqrt(2.0) * lo)


@_jit
def holo_value(holo: Any, row: int, col: int) -> float:
    """Shortest 8-connected distance (m) from the goal cell to cell (row, col) over the free
    cells (inf where unreachable or off the grid); resumes the reverse search as needed."""
    hf, hi = holo[3], holo[4]
    nx, ny = hi[HS_NX], hi[HS_NY]
    if row < 0 or col < 0 or row >= ny or col >= nx:
        return math.inf
    n = hi[HS_N]
    target = row * nx + col
    if hi[HS_SIZE + n + target] != 0:  # closed: final
        return hf[H_SIZE + target]
    return _holo_resume(holo, target)


@_jit
def _holo_resume(holo: Any, target: int) -> float:
    hf, hi = holo[3], holo[4]
    if not _holo_free(holo, target):
        return math.inf
    nx, ny, n, m = hi[HS_NX], hi[HS_NY], hi[HS_N], hi[HS_M]
    dist = hf[H_SIZE:H_SIZE + n]
    heap_k = hf[H_SIZE + n:H_SIZE + n + m]
    heap_g = hf[H_SIZE + n + m:H_SIZE + n + 2 * m]
    closed = hi[HS_SIZE + n:HS_SIZE + 2 * n]
    heap_i = hi[HS_SIZE + 2 * n:HS_SIZE + 2 * n + m]
    cell = hf[H_CELL]
    diag = cell * math.sqrt(2.0)
    size = hi[HS_HEAP]
    # The free test of a neighbour (``_holo_free``) and its octile distance (``_holo_h``)
    # written out here with the arrays held in locals: as calls, each passed the field's
    # and the heuristic's arrays again (numba copies 7-11 words per array argument into
    # every call it does not inline), 8 times per closed cell.
    tiles, fcfg, k = holo[0], holo[1], holo[2]
    fox, foy, fres = fcfg[F_OX], fcfg[F_OY], fcfg[F_RES]
    fnx, fny, fntx = int(fcfg[F_NX]), int(fcfg[F_NY]), int(fcfg[F_NTX])
    done0 = k[I_DONE]
    hox, hoy, inner = hf[H_OX], hf[H_OY], hf[H_INNER]
    tr, tc = hi[HS_TARGET_R], hi[HS_TARGET_C]
    sqrt2 = math.sqrt(2.0)
    while size > 0:
        idx, g = heap_i[0], heap_g[0]
        size -= 1
        heap_k[0], heap_g[0], heap_i[0] = heap_k[size], heap_g[size], heap_i[size]
        i = 0
        while True:
            a = 2 * i + 1
            if a >= size:
                break
            b = a + 1
            mm = b if (b < size and heap_k[b] < heap_k[a]) else a
            if heap_k[mm] < heap_k[i]:
                heap_k[i], heap_k[mm] = heap_k[mm], heap_k[i]
                heap_g[i], heap_g[mm] = heap_g[mm], heap_g[i]
                heap_i[i], heap_i[mm] = heap_i[mm], heap_i[i]
                i = mm
            else:
                break
        if closed[idx] != 0 or g > dist[idx]:
            continue  # stale
        closed[idx] = 1
        r, c = idx // nx, idx % nx
        for dr in range(-1, 2):
            for dc in range(-1, 2):
                if dr == 0 and dc == 0:
                    continue
                rr, cc = r + dr, c + dc
                if rr < 0 or cc < 0 or rr >= ny or cc >= nx:
                    continue
                j = rr * nx + cc
                if closed[j] != 0:
                    continue
                free = hi[HS_SIZE + j]
                if free == 0:  # _holo_free: the field at the cell's centre
                    cx = hox + (cc + 0.5) * cell
                    cy = hoy + (rr + 0.5) * cell
                    fc = min(max(math.floor((cx - fox) / fres), 0), fnx - 1)
                    fr = min(max(math.floor((cy - foy) / fres), 0), fny - 1)
                    t = (fr // TILE) * fntx + fc // TILE
                    if k[done0 + t] == 0:
                        compute_tile((tiles, fcfg, k), t)
                    free = 1 if tiles[t, fr % TILE, fc % TILE] >= inner else 2
                    hi[HS_SIZE + j] = free
                if free != 1:
                    continue
                nd = g + (diag if dr != 0 and dc != 0 else cell)
                if nd < dist[j]:
                    dist[j] = nd
                    s = size
                    hr = abs(rr - tr)  # _holo_h
                    hc = abs(cc - tc)
                    lo, hi_ = min(hr, hc), max(hr, hc)
                    h = cell * ((hi_ - lo) + sqrt2 * lo)
                    heap_k[s], heap_g[s], heap_i[s] = nd + h, nd, j
                    size += 1
                    while s > 0:
                        up = (s - 1) // 2
                        if heap_k[s] < heap_k[up]:
                            heap_k[s], heap_k[up] = heap_k[up], heap_k[s]
                            heap_g[s], heap_g[up] = heap_g[up], heap_g[s]
                            heap_i[s], heap_i[up] = heap_i[up], heap_i[s]
                            s = up
                        else:
                            break
        if idx == target:
            break
    hi[HS_HEAP] = size
    return dist[target] if closed[target] != 0 else math.inf


@_jit
def holo_start(holo: Any, goal_row: int, goal_col: int) -> None:
    """Seeds the reverse search at the goal cell (free by definition)."""
    hf, hi = holo[3], holo[4]
    n, m = hi[HS_N], hi[HS_M]
    idx = goal_row * hi[HS_NX] + goal_col
    hi[HS_SIZE + idx] = 1
    hf[H_SIZE + idx] = 0.0
    hf[H_SIZE + n] = _holo_h(hi, hf[H_CELL], goal_row, goal_col)  # heap key
    hf[H_SIZE + n + m] = 0.0  # heap g
    hi[HS_SIZE + 2 * n] = idx  # heap cell
    hi[HS_HEAP] = 1


@_jit
def holo_closed(holo: Any) -> int:
    hi = holo[4]
    n = hi[HS_N]
    return int(hi[HS_SIZE + n:HS_SIZE + 2 * n].sum())
