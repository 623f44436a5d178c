"""Path smoothing by the cost of eq. 9 (Dolgov et al. 2008), with the Voronoi field of 2010.

    J = w_p sum rho_V(x_i) + w_o sum sigma_o(|x_i - o_i| - d_max)
        + w_k sum sigma_k(dphi_i / |dx_i| - k_max) + w_s sum |dx_{i+1} - dx_i|^2      (eq. 9)

sigma are one-sided quadratic penalties, rho_V the Voronoi field
rho_V = alpha / (alpha + d_O) * d_V / (d_O + d_V) * (d_O - d_O_max)^2 / d_O_max^2 for
d_O <= d_O_max (0 beyond), with d_O the distance to the nearest obstacle and d_V the distance to
the nearest edge of the generalised Voronoi diagram (where the nearest obstacle changes). Both
distances come from distance transforms of a coarse grid around the path, read with bilinear
interpolation so that J and its gradient agree. J is minimised by conjugate gradient
(our compiled Polak-Ribiere CG, Armijo line search) with the end points of each piece fixed (the
first two and last two points, which also keeps the end headings); then one point is put
between each pair (oversampling) and J minimised again. The result is discarded for the raw
path if it collides (exact footprint check) or its curvature exceeds tan(alpha_max) / L.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from ..geometry import FloatArray
from ._compile import _jit_bare
from ._field import squared_edt
from ._kernels import _jit
from .collision import FootprintChecker
from .consistency import _arc
from .consistency import _arcs_kernel as _arcs
from .consistency import _wrap1 as _wrap_angle
from .params import PlannerParams

# numba's disk cache of this file's kernels holds the _field code they call but checks only
# this file: _field revision 8 (holonomic neighbours tested inline; rows swept; integer
# envelope; rows straight into the tiles; bucket-queue flood; branchless int32 column pass);
# consistency revision 2 (_wrap1's remainder only out of range; _arc per pair of poses)


class VoronoiField:
    """rho_V and d_O on a grid of ``cell_m`` over ``box`` (xmin, ymin, xmax, ymax)."""

    def __init__(self, checker: FootprintChecker, box: tuple[float, float, float, float],
                 cell_m: float, reach_m: float, falloff: float) -> None:
        x0, y0, x1, y1 = box
        self.cell = cell_m
        self.origin = (x0, y0)
        nx = max(2, math.ceil((x1 - x0) / cell_m) + 1)
        ny = max(2, math.ceil((y1 - y0) / cell_m) + 1)
        nodes = _grid_nodes(x0, y0, cell_m, nx, ny)
        # The planner's fine distance field, read at the nodes of this grid.
        # Exact up to the reach (and a bilinear cell beyond it).
        d_obs = np.ascontiguousarray(checker.field.at_within(nodes, reach_m + 2.0 * cell_m),
                                     dtype=float)
        # rho_V is filled node by node as the optimisation reads it (NaN until then; the
        # same values as the whole grid of ``_voronoi_rho``, tests): the two distance
        # transforms' labels and edges are global, the nodes read a corridor of the path.
        gcol, state = _voronoi_columns(d_obs, 0.5 * cell_m)
        if state == _VOR_SCIPY:  # no Voronoi edge cell although two obstacles: scipy's
            self.rho = _voronoi_rho_scipy(d_obs, cell_m, reach_m, falloff)
            state = _VOR_FILLED
        else:
            self.rho = np.full(d_obs.shape, np.nan)
        self.grid = np.array([x0, y0, cell_m, float(state), reach_m, reach_m ** 2, falloff])
        self.gcol = gcol
        self.d_obs = d_obs

    def filled_rho(self) -> FloatArray:
        """The whole grid of rho_V (every node filled)."""
        _fill_rho(self.rho, self.d_obs, self.gcol, self.grid)
        return self.rho

    def sample(self, grid: FloatArray, pts: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Bilinear values (N,) and gradients (N, 2) of ``grid`` at points (N, 2)."""
        fx = (pts[:, 0] - self.origin[0]) / self.cell
        fy = (pts[:, 1] - self.origin[1]) / self.cell
        ny, nx = grid.shape
        ix = np.clip(np.floor(fx).astype(np.intp), 0, nx - 2)
        iy = np.clip(np.floor(fy).astype(np.intp), 0, ny - 2)
        tx = np.clip(fx - ix, 0.0, 1.0)
        ty = np.clip(fy - iy, 0.0, 1.0)
        g00, g10 = grid[iy, ix], grid[iy, ix + 1]
        g01, g11 = grid[iy + 1, ix], grid[iy + 1, ix + 1]
        value = (g00 * (1 - tx) * (1 - ty) + g10 * tx * (1 - ty) + g01 * (1 - tx) * ty
                 + g11 * tx * ty)
        dx = ((g10 - g00) * (1 - ty) + (g11 - g01) * ty) / self.cell
        dy = ((g01 - g00) * (1 - tx) + (g11 - g10) * tx) / self.cell
        return value, np.stack([dx, dy], axis=1)


@_jit
def _grid_nodes(x0: float, y0: float, cell_m: float, nx: int, ny: int) -> np.ndarray:
    """The nodes (ny, nx, 2) x0 + i cell_m, y0 + j cell_m (numpy's ``x0 + arange(n) * cell``)."""
    nodes = np.empty((ny, nx, 2))
    for j in range(ny):
        y = y0 + float(j) * cell_m
        for i in range(nx):
            nodes[j, i, 0] = x0 + float(i) * cell_m
            nodes[j, i, 1] = y
    return nodes


def _voronoi_rho(d_obs: FloatArray, occupied_below: float, cell_m: float, reach_m: float,
                 reach_sq: float, falloff: float) -> FloatArray | None:
    """rho_V on the grid of ``d_obs`` (compiled, ``_voronoi_kernel``); None in the one case
    the kernel leaves to ``_voronoi_rho_scipy`` (two obstacles, no free cell between them)."""
    rho, ok = _voronoi_kernel(np.ascontiguousarray(d_obs, dtype=float), occupied_below,
                              cell_m, reach_m, reach_sq, falloff)
    return rho if ok else None


def _voronoi_rho_scipy(d_obs: FloatArray, cell_m: float, reach_m: float,
                       falloff: float) -> FloatArray:
    """rho_V by scipy's labelling and feature transform (the reference of
    ``_voronoi_kernel``, and its fallback)."""
    occupied = d_obs <= 0.5 * cell_m
    labels, count = ndimage.label(occupied)
    if count >= 2:
        _, (iy, ix) = ndimage.distance_transform_edt(~occupied, return_indices=True)
        nearest = labels[iy, ix]
        edge = np.zeros_like(occupied)
        edge[:, :-1] |= nearest[:, :-1] != nearest[:, 1:]
        edge[:-1, :] |= nearest[:-1, :] != nearest[1:, :]
        edge &= ~occupied
        d_vor = ndimage.distance_transform_edt(~edge) * cell_m
    else:  # one obstacle (or none): no Voronoi edge, the field only pushes away
        d_vor = np.full(d_obs.shape, 1e6)
    d_o = np.maximum(d_obs, 0.0)
    rho = (falloff / (falloff + d_o)) * (d_vor / np.maximum(d_o + d_vor, 1e-9)) \
        * (d_o - reach_m) ** 2 / reach_m ** 2
    rho[d_o > reach_m] = 0.0
    return np.asarray(rho)


@_jit
def _label4(occ: np.ndarray) -> tuple[np.ndarray, int]:
    """4-connected components of ``occ`` (scipy.ndimage.label's default structure): a label
    >= 1 per occupied cell (0 elsewhere) and their count, numbered as scipy numbers them (in
    the order of each component's first cell, row by row; tests). By runs: each row's runs
    of occupied cells, joined (union-find) with the runs of the row above that they touch."""
    h, w = occ.shape
    cap = h * ((w + 1) // 2)  # at most this many runs
    parent = np.empty(cap, dtype=np.int64)
    r0 = np.empty(cap, dtype=np.int64)
    r1 = np.empty(cap, dtype=np.int64)
    rows = np.empty(h + 1, dtype=np.int64)  # each row's first run
    n = 0
    for i in range(h):
        rows[i] = n
        k = rows[i - 1] if i > 0 else 0  # the runs of the row above: k .. rows[i] - 1
        j = 0
        while j < w:
            if not occ[i, j]:
                j += 1
                continue
            start = j
            while j < w and occ[i, j]:
                j += 1
            parent[n], r0[n], r1[n] = n, start, j
            while k < rows[i] and r1[k] <= start:  # ends before this run starts
                k += 1
            q = k
            while q < rows[i] and r0[q] < j:  # shares a column: one component
                a, b = _run_root(parent, q), _run_root(parent, n)
                if a < b:
                    parent[b] = a
                elif b < a:
                    parent[a] = b
                q += 1
            n += 1
    rows[h] = n
    labels = np.zeros((h, w), dtype=np.int64)
    number = np.zeros(n, dtype=np.int64)
    count = 0
    for i in range(h):
        for r in range(rows[i], rows[i + 1]):
            root = _run_root(parent, r)
            if number[root] == 0:
                count += 1
                number[root] = count
            for j in range(r0[r], r1[r]):
                labels[i, j] = number[root]
    return labels, count


@_jit_bare
def _run_root(parent: np.ndarray, r: int) -> int:
    """The root of run ``r`` in ``_label4``'s union-find (paths halved on the way)."""
    while parent[r] != r:
        parent[r] = parent[parent[r]]
        r = parent[r]
    return r


@_jit
def feature_transform(sites: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row and column (h, w) of the nearest site of every cell: the indices of
    ``scipy.ndimage.distance_transform_edt(~sites, return_indices=True)``, the same nearest
    site among equally near ones (tests). The exact feature transform of Maurer, Qi and
    Raghavan (2003), first down each column (the nearest site of the column; of two equally
    near, the upper one), then along each row over the columns' sites: a site leaves the
    row's hull when the one before it and the new one dominate it (``c vR - b uR - a wR -
    a b c > 0``), and each cell takes the first hull site at least as near as the next one.
    Needs at least one site."""
    h, w = sites.shape
    fr = np.empty((h, w), dtype=np.int64)
    fc = np.zeros((h, w), dtype=np.int64)
    last = np.full(w, -1, dtype=np.int64)
    for i in range(h):  # down each column, swept row by row: the nearest site at or above
        for j in range(w):
            if sites[i, j]:
                last[j] = i
            fr[i, j] = last[j]
    last[:] = -1
    for i in range(h - 1, -1, -1):  # and at or below: the nearer (of two equally near, above)
        for j in range(w):
            if sites[i, j]:
                last[j] = i
            below = last[j]
            if below >= 0 and (fr[i, j] < 0 or below - i < i - fr[i, j]):
                fr[i, j] = below
    # A column's site lies in that column (fc[i, j] = j wherever fr[i, j] >= 0): the hull
    # keeps each site's column and its row offset.
    hull = np.empty(w, dtype=np.int64)
    hoff = np.empty(w, dtype=np.int64)
    row_r = np.empty(w, dtype=np.int64)
    row_c = np.empty(w, dtype=np.int64)
    for i in range(h):  # then along each row
        top = -1
        for j in range(w):
            if fr[i, j] < 0:
                continue
            off = fr[i, j] - i
            w_r = float(off * off)
            along = float(j)
            while top >= 1:
                f1 = float(hull[top])
                a = f1 - float(hull[top - 1])
                b = along - f1
                c = a + b
                tu = float(hoff[top - 1])
                tv = float(hoff[top])
                if c * (tv * tv) - b * (tu * tu) - a * w_r - a * b * c <= 0.0:
                    break
                top -= 1
            top += 1
            hull[top] = j
            hoff[top] = off
        if top < 0:
            continue
        k = 0
        for j in range(w):
            t0 = float(hoff[k])
            t1 = float(hull[k] - j)
            best = t0 * t0 + t1 * t1
            while k < top:
                u0 = float(hoff[k + 1])
                u1 = float(hull[k + 1] - j)
                nxt = u0 * u0 + u1 * u1
                if best <= nxt:
                    break
                best = nxt
                k += 1
            row_r[j], row_c[j] = hoff[k] + i, hull[k]
        for j in range(w):
            fr[i, j], fc[i, j] = row_r[j], row_c[j]
    return fr, fc


# ``_voronoi_edges`` / ``_voronoi_columns``'s outcome (``VoronoiField.grid[3]``): fewer than
# two obstacles (no edge: d_V = 1e6 everywhere), edges found, two obstacles without an edge
# cell between them (scipy's field instead), and a grid given whole (nothing to fill).
_VOR_NONE, _VOR_EDGES, _VOR_SCIPY, _VOR_FILLED = 0, 1, 2, 3
_QUARTER_PI_SQ = 0.25 * math.pi * math.pi  # (pi / 2)^2


@_jit
def _voronoi_edges(d_obs: np.ndarray, occupied_below: float) -> tuple[np.ndarray, int]:
    """The generalised Voronoi diagram's edge cells of ``_voronoi_rho_scipy`` (free cells
    whose nearest obstacle, by our labelling and feature transform, differs from a right or
    lower neighbour's: the same cells, the labels only meet in comparisons and the nearest
    sites are scipy's) and the outcome (``_VOR_NONE``, ``_VOR_EDGES``, ``_VOR_SCIPY``)."""
    h, w = d_obs.shape
    occupied = np.empty((h, w), dtype=np.bool_)
    for i in range(h):
        for j in range(w):
            occupied[i, j] = d_obs[i, j] <= occupied_below
    labels, count = _label4(occupied)
    edge = np.zeros((h, w), dtype=np.bool_)
    if count < 2:
        return edge, _VOR_NONE
    fr, fc = feature_transform(occupied)
    near = np.empty((h, w), dtype=np.int64)  # the nearest obstacle's label
    for i in range(h):
        for j in range(w):
            near[i, j] = labels[fr[i, j], fc[i, j]]
    any_edge = False
    for i in range(h):
        for j in range(w):
            here = near[i, j]
            e = j + 1 < w and here != near[i, j + 1]
            if i + 1 < h and here != near[i + 1, j]:
                e = True
            e = e and not occupied[i, j]
            edge[i, j] = e
            any_edge = any_edge or e
    return edge, (_VOR_EDGES if any_edge else _VOR_SCIPY)


@_jit
def _rho_value(d_obs: float, d_vor: float, reach_m: float, reach_sq: float,
               falloff: float) -> float:
    """rho_V of one node from its d_O and d_V (``_voronoi_rho_scipy``'s arithmetic)."""
    d_o = max(d_obs, 0.0)
    if d_o > reach_m:
        return 0.0
    t = d_o - reach_m
    return (falloff / (falloff + d_o)) * (d_vor / max(d_o + d_vor, 1e-9)) * (t * t) / reach_sq


@_jit
def _voronoi_kernel(d_obs: np.ndarray, occupied_below: float, cell_m: float, reach_m: float,
                    reach_sq: float, falloff: float) -> tuple[np.ndarray, bool]:
    """``_voronoi_rho_scipy``'s rho_V with our labelling, feature transform and distance
    transform (the same values: ``_voronoi_edges``' cells, the distances exact), and the same
    arithmetic per cell. False where two obstacles leave no edge cell (then the caller asks
    scipy)."""
    h, w = d_obs.shape
    edge, state = _voronoi_edges(d_obs, occupied_below)
    d_vor = np.full((h, w), 1e6)
    if state == _VOR_SCIPY:
        return d_vor, False
    if state == _VOR_EDGES:
        d2 = squared_edt(edge)
        for i in range(h):
            for j in range(w):
                d_vor[i, j] = math.sqrt(d2[i, j]) * cell_m
    rho = np.empty((h, w))
    for i in range(h):
        for j in range(w):
            rho[i, j] = _rho_value(d_obs[i, j], d_vor[i, j], reach_m, reach_sq, falloff)
    return rho, True


@_jit
def _voronoi_columns(d_obs: np.ndarray, occupied_below: float) -> tuple[np.ndarray, int]:
    """``_voronoi_edges``' outcome and, with edges, each cell's squared distance (cells,
    exact) to the nearest edge cell of its column (inf where the column has none): the first
    pass of the distance transform, whose second ``_rho_node`` does for the nodes it is
    asked."""
    h, w = d_obs.shape
    edge, state = _voronoi_edges(d_obs, occupied_below)
    if state != _VOR_EDGES:
        return np.empty((1, 1)), state
    g = np.empty((h, w))
    last = np.full(w, -1, dtype=np.int64)
    for i in range(h):  # the nearest edge at or above, then at or below
        for j in range(w):
            if edge[i, j]:
                last[j] = i
            g[i, j] = math.inf if last[j] < 0 else float(i - last[j])
    last[:] = -1
    for i in range(h - 1, -1, -1):
        for j in range(w):
            if edge[i, j]:
                last[j] = i
            if last[j] >= 0 and float(last[j] - i) < g[i, j]:
                g[i, j] = float(last[j] - i)
            g[i, j] *= g[i, j]
    return g, state


@_jit_bare
def _rho_node(rho: np.ndarray, i: int, j: int, d_obs: np.ndarray, gcol: np.ndarray,
              grid: np.ndarray) -> None:
    """Fill node (i, j) of the lazily filled ``rho`` (NaN until then) with
    ``_voronoi_kernel``'s value: d_V from the squared column distances ``gcol``, the squared
    distance min over columns k of gcol[i, k] + (j - k)^2 (integers, exact: the distance
    transform's value), searched outwards from column j until (j - k)^2 cannot be less.
    Without numba's reference counts (four arrays a call, once per node read)."""
    if rho[i, j] == rho[i, j] or grid[3] == _VOR_FILLED:
        return
    reach_m, reach_sq, falloff = grid[4], grid[5], grid[6]
    if max(d_obs[i, j], 0.0) > reach_m:
        rho[i, j] = 0.0
        return
    d_vor = 1e6
    if grid[3] == _VOR_EDGES:
        w = gcol.shape[1]
        best = gcol[i, j]
        for r in range(1, w):
            rr = float(r * r)
            if rr >= best:
                break
            if j - r >= 0 and gcol[i, j - r] + rr < best:
                best = gcol[i, j - r] + rr
            if j + r < w and gcol[i, j + r] + rr < best:
                best = gcol[i, j + r] + rr
        d_vor = math.sqrt(best) * grid[2]
    rho[i, j] = _rho_value(d_obs[i, j], d_vor, reach_m, reach_sq, falloff)


@_jit
def _fill_rho(rho: np.ndarray, d_obs: np.ndarray, gcol: np.ndarray, grid: np.ndarray) -> None:
    """Every node of a lazily filled ``rho``."""
    h, w = rho.shape
    for i in range(h):
        for j in range(w):
            _rho_node(rho, i, j, d_obs, gcol, grid)


@_jit
def _bilinear(grid: np.ndarray, ox: float, oy: float, cell: float, px: float,
              py: float) -> tuple[float, float, float]:
    """Bilinear value and gradient (d/dx, d/dy) of ``grid`` (nodes at ox + i cell) at a point."""
    ny, nx = grid.shape
    ix, iy, tx, ty = _bilinear_cell(nx, ny, ox, oy, cell, px, py)
    return _bilinear_at(grid, ix, iy, tx, ty, cell)


@_jit
def _bilinear_cell(nx: int, ny: int, ox: float, oy: float, cell: float, px: float,
                   py: float) -> tuple[int, int, float, float]:
    """The cell (column, row) of ``_bilinear`` and the point's place in it (0..1 each way)."""
    fx = (px - ox) / cell
    fy = (py - oy) / cell
    ix = min(max(math.floor(fx), 0), nx - 2)
    iy = min(max(math.floor(fy), 0), ny - 2)
    tx = min(max(fx - ix, 0.0), 1.0)
    ty = min(max(fy - iy, 0.0), 1.0)
    return ix, iy, tx, ty


@_jit
def _bilinear_at(grid: np.ndarray, ix: int, iy: int, tx: float, ty: float, cell: float
                 ) -> tuple[float, float, float]:
    """``_bilinear``'s value and gradient in the cell of ``_bilinear_cell``."""
    g00, g10 = grid[iy, ix], grid[iy, ix + 1]
    g01, g11 = grid[iy + 1, ix], grid[iy + 1, ix + 1]
    value = (g00 * (1 - tx) * (1 - ty) + g10 * tx * (1 - ty) + g01 * (1 - tx) * ty
             + g11 * tx * ty)
    dx = ((g10 - g00) * (1 - ty) + (g11 - g01) * ty) / cell
    dy = ((g01 - g00) * (1 - tx) + (g11 - g10) * tx) / cell
    return value, dx, dy


@_jit
def _cost_and_gradient(pts: np.ndarray, grad: np.ndarray, rho: np.ndarray, d_obs: np.ndarray,
                       gcol: np.ndarray, grid: np.ndarray, w: np.ndarray) -> float:
    """J of eq. 9 for the polyline ``pts`` (n, 2) and its gradient into ``grad`` (n, 2; zero
    at the two fixed points of each end). ``grid`` = (origin x, origin y, cell) for a whole
    ``rho``, or ``VoronoiField.grid`` for its lazily filled one (``_rho_node``, with the
    column distances ``gcol``); ``w`` = (w_p, w_o, w_kappa, w_s, d_max, kappa_target)."""
    n = pts.shape[0]
    ox, oy, cell = grid[0], grid[1], grid[2]
    wp, wo, wk, ws, d_max, k_target = w[0], w[1], w[2], w[3], w[4], w[5]
    grad[:, :] = 0.0
    cost = 0.0
    ny, nx = rho.shape
    lazy = grid.shape[0] > 3 and grid[3] != _VOR_FILLED
    skip_turns = k_target > 1e-6
    k_sq = k_target * k_target
    for i in range(n):
        # Voronoi field and obstacle terms, at every point (both grids share the nodes).
        ix, iy, tx, ty = _bilinear_cell(nx, ny, ox, oy, cell, pts[i, 0], pts[i, 1])
        if wp != 0.0:
            if lazy:
                for r in range(iy, iy + 2):
                    for c in range(ix, ix + 2):
                        if rho[r, c] != rho[r, c]:  # not filled yet
                            _rho_node(rho, r, c, d_obs, gcol, grid)
            v, gx, gy = _bilinear_at(rho, ix, iy, tx, ty, cell)
            cost += wp * v
            grad[i, 0] += wp * gx
            grad[i, 1] += wp * gy
        if wo != 0.0:
            v, gx, gy = _bilinear_at(d_obs, ix, iy, tx, ty, cell)
            short = d_max - v
            if short > 0.0:
                cost += wo * short * short
                grad[i, 0] -= 2.0 * wo * short * gx
                grad[i, 1] -= 2.0 * wo * short * gy
    for i in range(1, n - 1):
        ux = pts[i, 0] - pts[i - 1, 0]
        uy = pts[i, 1] - pts[i - 1, 1]
        vx = pts[i + 1, 0] - pts[i, 0]
        vy = pts[i + 1, 1] - pts[i, 1]
        # Smoothness: |dx_{i+1} - dx_i|^2 = |x_{i+1} - 2 x_i + x_{i-1}|^2.
        if ws != 0.0:
            sx = vx - ux
            sy = vy - uy
            cost += ws * (sx * sx + sy * sy)
            grad[i - 1, 0] += 2.0 * ws * sx
            grad[i - 1, 1] += 2.0 * ws * sy
            grad[i, 0] -= 4.0 * ws * sx
            grad[i, 1] -= 4.0 * ws * sy
            grad[i + 1, 0] += 2.0 * ws * sx
            grad[i + 1, 1] += 2.0 * ws * sy
        # Curvature: kappa_i = |turn angle between dx_i and dx_{i+1}| / |dx_i|.
        if wk != 0.0:
            cross = ux * vy - uy * vx
            dot = ux * vx + uy * vy
            # A turn of less than 90 deg is at most pi/2 sin|theta| = pi/2 |cross| / (|u| |v|):
            # where that keeps 1 % below the target (squared: 0.98; steps of 1 mm and more,
            # round-off far smaller) the term is surely zero, without hypot and atan2.
            if skip_turns and dot > 0.0:
                nu2 = ux * ux + uy * uy
                nv2 = vx * vx + vy * vy
                if (nu2 > 1e-6 and nv2 > 1e-6 and _QUARTER_PI_SQ * (cross * cross)
                        <= 0.98 * k_sq * (nu2 * nu2) * nv2):
                    continue
            nu = max(math.hypot(ux, uy), 1e-9)
            nv = max(math.hypot(vx, vy), 1e-9)
            theta = math.atan2(cross, dot)
            excess = abs(theta) / nu - k_target
            if excess > 0.0:
                cost += wk * excess * excess
                denom = (nu * nv) ** 2
                # d theta / du and d theta / dv from theta = atan2(cross, dot).
                dtu_x = (dot * vy - cross * vx) / denom
                dtu_y = (-dot * vx - cross * vy) / denom
                dtv_x = (-dot * uy - cross * ux) / denom
                dtv_y = (dot * ux - cross * uy) / denom
                sign = 1.0 if theta > 0 else (-1.0 if theta < 0 else 0.0)
                a = abs(theta) / nu ** 3
                dku_x = sign * dtu_x / nu - a * ux
                dku_y = sign * dtu_y / nu - a * uy
                dkv_x = sign * dtv_x / nu
                dkv_y = sign * dtv_y / nu
                c2 = 2.0 * wk * excess
                # u = x_i - x_{i-1}, v = x_{i+1} - x_i.
                grad[i - 1, 0] -= c2 * dku_x
                grad[i - 1, 1] -= c2 * dku_y
                grad[i, 0] += c2 * (dku_x - dkv_x)
                grad[i, 1] += c2 * (dku_y - dkv_y)
                grad[i + 1, 0] += c2 * dkv_x
                grad[i + 1, 1] += c2 * dkv_y
    grad[:2, :] = 0.0  # the end points and headings stay
    grad[n - 2:, :] = 0.0
    return cost


@_jit
def _conjugate_gradient(pts: np.ndarray, rho: np.ndarray, d_obs: np.ndarray, gcol: np.ndarray,
                        grid: np.ndarray, w: np.ndarray, iterations: int) -> np.ndarray:
    """Nonlinear conjugate gradient (Polak-Ribiere+, restarts on non-descent) with an Armijo
    backtracking line search, ``iterations`` steps at most; the first and last two points
    stay fixed (their gradient is zero). The array expressions of the formulas (sums in
    order from 0.0, as numpy's and numba's ``sum``) are loops over the points, without
    temporaries."""
    x = pts.copy()
    n = x.shape[0]
    g = np.zeros_like(x)
    f = _cost_and_gradient(x, g, rho, d_obs, gcol, grid, w)
    d = np.empty_like(x)
    for i in range(n):
        d[i, 0], d[i, 1] = -g[i, 0], -g[i, 1]
    g_new = np.zeros_like(x)
    trial = np.zeros_like(x)
    step = 1.0
    for _ in range(iterations):
        slope = 0.0
        for i in range(n):
            slope += g[i, 0] * d[i, 0]
            slope += g[i, 1] * d[i, 1]
        if slope >= 0.0:  # not a descent direction: restart along -g
            gg = 0.0
            for i in range(n):
                d[i, 0], d[i, 1] = -g[i, 0], -g[i, 1]
                gg += g[i, 0] * g[i, 0]
                gg += g[i, 1] * g[i, 1]
            slope = -gg
        if slope > -1e-12:
            break
        # Start from the last accepted step grown a little; a first step of at most 0.1 m.
        dd = 0.0
        for i in range(n):
            dd += d[i, 0] * d[i, 0]
            dd += d[i, 1] * d[i, 1]
        dn = math.sqrt(dd)
        alpha = min(2.0 * step, 0.1 / dn) if step != 1.0 else 0.1 / dn
        accepted = False
        f_trial = f
        for _ in range(20):
            for i in range(n):
                trial[i, 0] = x[i, 0] + alpha * d[i, 0]
                trial[i, 1] = x[i, 1] + alpha * d[i, 1]
            f_trial = _cost_and_gradient(trial, g_new, rho, d_obs, gcol, grid, w)
            if f_trial <= f + 1e-4 * alpha * slope:
                accepted = True
                break
            alpha *= 0.5
        if not accepted:
            break
        step = alpha
        num = 0.0
        gg = 0.0
        for i in range(n):
            for k in range(2):
                num += (g_new[i, k] - g[i, k]) * g_new[i, k]
                gg += g[i, k] * g[i, k]
        beta = max(0.0, num / max(gg, 1e-300))
        f = f_trial
        for i in range(n):
            for k in range(2):
                x[i, k] = trial[i, k]
                d[i, k] = -g_new[i, k] + beta * d[i, k]
                g[i, k] = g_new[i, k]
    return x


def _resample_index(points: FloatArray, spacing: float) -> NDArray[np.intp]:
    """Every point (pose) of the dense polyline (path) kept whose arc length passes a
    multiple of ``spacing``, the last one always: the index of the first point at or beyond
    each of ``n`` equally spaced arc lengths from 0 to the whole length (``np.linspace``'s
    values), without repeats. Compiled (``_arc_lengths_kernel``, ``_passing_index``: the
    numpy steps they replace, diff / hypot / cumsum / linspace / searchsorted / unique, are
    ``_resample_index_numpy``; the same indices, tests)."""
    pts = np.ascontiguousarray(points, dtype=float)
    s = _arc_lengths_kernel(pts)
    n = max(2, round(s[-1] / spacing) + 1)
    return np.asarray(_passing_index(s, n), dtype=np.intp)


def _resample_index_numpy(points: FloatArray, spacing: float) -> NDArray[np.intp]:
    """``_resample_index`` in numpy (its reference)."""
    d = np.diff(points[:, :2], axis=0)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(d[:, 0], d[:, 1]))])
    n = max(2, round(s[-1] / spacing) + 1)
    idx = np.unique(np.searchsorted(s, np.linspace(0.0, s[-1], n)))
    idx = np.clip(idx, 0, len(points) - 1)
    if idx[-1] != len(points) - 1:
        idx = np.append(idx, len(points) - 1)
    return np.asarray(idx, dtype=np.intp)


@_jit
def _arc_lengths_kernel(points: np.ndarray) -> np.ndarray:
    """Arc length (M,) at each point of the polyline through ``points[:, :2]`` (a running
    sum from the first point, as np.cumsum adds)."""
    m = points.shape[0]
    s = np.empty(m)
    s[0] = 0.0
    acc = 0.0
    for i in range(1, m):
        acc += math.hypot(points[i, 0] - points[i - 1, 0], points[i, 1] - points[i - 1, 1])
        s[i] = acc
    return s


@_jit
def _passing_index(s: np.ndarray, n: int) -> np.ndarray:
    """For ``n`` >= 2 arc lengths q * (s[-1] / (n - 1)) (the last one s[-1] itself), the
    first index i with s[i] >= it (np.searchsorted's left side), each index once, clipped
    into [0, M - 1], and M - 1 appended when missing."""
    m = s.shape[0]
    out = np.empty(n + 1, dtype=np.int64)
    k = 0
    total = s[-1]
    step = total / (n - 1)
    i = 0
    for q in range(n):
        target = total if q == n - 1 else q * step + 0.0
        while i < m and s[i] < target:
            i += 1
        j = min(i, m - 1)
        if k == 0 or out[k - 1] != j:
            out[k] = j
            k += 1
    if out[k - 1] != m - 1:
        out[k] = m - 1
        k += 1
    return out[:k]


def max_curvature(pts: FloatArray, directions: FloatArray | None = None) -> float:
    """Largest discrete curvature of a polyline (N, 2), 1/m: the turn |dphi_i| between two
    segments over their mean length (exact for equal chords of a circle, and not fooled by a
    short last segment). With ``directions`` (N,), cusps (direction changes) are skipped."""
    if len(pts) < 3:
        return 0.0
    seg = np.diff(pts, axis=0)
    u, v = seg[:-1], seg[1:]
    theta = np.arctan2(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0], (u * v).sum(axis=1))
    mean = 0.5 * (np.hypot(u[:, 0], u[:, 1]) + np.hypot(v[:, 0], v[:, 1]))
    kappa = np.abs(theta) / np.maximum(mean, 1e-9)
    if directions is not None:
        d = np.asarray(directions)
        kappa = kappa[d[1:-1] == d[2:]]
    return float(kappa.max()) if len(kappa) else 0.0


def smooth_path(
    raw: FloatArray, directions: FloatArray, checker: FootprintChecker, params: PlannerParams,
    wheelbase_m: float, spacing_m: float | None = None,
) -> tuple[FloatArray, FloatArray] | None:
    """The smoothed path (M, 3) and its directions (M,), or None when it collides or breaks
    the consistency contract (then the raw path is used). Each piece of one driving
    direction is smoothed separately with its end poses, the cusps, fixed, and returned as
    poses ``spacing_m`` apart (default ``params.path_spacing_m``; see ``_smooth_piece``)."""
    spacing = params.path_spacing_m(wheelbase_m) if spacing_m is None else spacing_m
    kappa_max = params.max_curvature(wheelbase_m)
    kappa_target = params.smooth_kappa_fraction * kappa_max
    raw = np.ascontiguousarray(raw, dtype=float)
    directions = np.ascontiguousarray(directions, dtype=float)
    box, cuts = _box_and_cuts(raw, directions, params.smooth_voronoi_reach_m + 1.0)
    field = VoronoiField(checker, box, params.smooth_grid_m, params.smooth_voronoi_reach_m,
                         params.smooth_voronoi_falloff)
    bounds = [0, *cuts.tolist(), len(raw) - 1]
    if len(bounds) == 2:  # one driving direction: the piece is the path
        direction = float(directions[min(len(raw) - 1, 1)])
        poses = _smooth_piece(raw, direction, field, checker, params, kappa_target,
                              kappa_max, spacing)
        return None if poses is None else (poses, np.full(len(poses), direction))
    out_pts: list[FloatArray] = []
    out_dirs: list[FloatArray] = []
    any_smoothed = False
    for a, b in itertools.pairwise(bounds):
        piece = raw[a:b + 1]
        direction = float(directions[min(b, a + 1)])
        poses = _smooth_piece(piece, direction, field, checker, params, kappa_target,
                              kappa_max, spacing)
        if poses is None:
            poses = piece  # this piece stays raw (its end poses are shared with the next)
        else:
            any_smoothed = True
        start = 0 if not out_pts else 1
        out_pts.append(poses[start:])
        out_dirs.append(np.full(len(poses) - start, direction))
    if not any_smoothed:
        return None
    return np.concatenate(out_pts, axis=0), np.concatenate(out_dirs)


@_jit
def _box_and_cuts(raw: np.ndarray, directions: np.ndarray, pad: float
                  ) -> tuple[tuple[float, float, float, float], np.ndarray]:
    """The raw poses' box grown by ``pad`` (xmin, ymin, xmax, ymax) and the indices where the
    direction changes (the cusps)."""
    x0, y0 = raw[0, 0], raw[0, 1]
    x1, y1 = x0, y0
    for i in range(1, raw.shape[0]):
        x0, x1 = min(x0, raw[i, 0]), max(x1, raw[i, 0])
        y0, y1 = min(y0, raw[i, 1]), max(y1, raw[i, 1])
    cuts = np.empty(directions.shape[0], dtype=np.int64)
    n = 0
    for i in range(1, directions.shape[0]):
        if directions[i] != directions[i - 1]:
            cuts[n] = i
            n += 1
    return (x0 - pad, y0 - pad, x1 + pad, y1 + pad), cuts[:n]


def _smooth_piece(piece: FloatArray, direction: float, field: VoronoiField,
                  checker: FootprintChecker, params: PlannerParams, kappa_target: float,
                  kappa_max: float, spacing: float) -> FloatArray | None:
    """One driving direction's piece (K, 3) smoothed, or None when no candidate keeps the
    contract and stays free (the piece then stays raw).

    The piece is cut into points every ``step_m``; the first and last stretch (to the second
    and from the last but one point) stay raw, so the piece leaves its first pose and
    reaches its last one exactly as the raw path does. Eq. 9 is minimised over the points in
    between with a fixed "ghost" point one chord behind the second point along its raw
    heading (and one ahead of the last but one): the curvature term then holds the blend
    into the raw stretches within kappa_max as well. Candidates, in order: the two-pass
    result, the first pass alone, the first pass pulled halfway and a quarter of the way back
    to the raw points (eq. 9 keeps the rear-axle points, not the footprint's corners, off the
    obstacles: cutting a corner can put the nose inside R_coll). Each becomes poses by
    ``_spline_poses`` and must pass the consistency check and the exact collision check."""
    if len(piece) < 3:
        return None
    index = _resample_index(piece, params.step_m)
    if len(index) < 4:
        return None
    for keep in (1, 2):  # raw stretches of one point step, else of two
        if len(index) >= 2 * keep + 2:
            poses = _blend_candidates(piece, index, keep, direction, field, checker, params,
                                      kappa_target, kappa_max, spacing)
            if poses is not None:
                return poses
    return None


def _blend_candidates(piece: FloatArray, index: NDArray[np.intp], keep: int, direction: float,
                      field: VoronoiField, checker: FootprintChecker, params: PlannerParams,
                      kappa_target: float, kappa_max: float, spacing: float
                      ) -> FloatArray | None:
    """The candidates of ``_smooth_piece`` with the raw path kept up to ``index[keep]`` and
    from ``index[-1 - keep]``; the first that passes, or None. Compiled but for the collision
    check: ``_candidate_points`` (both passes of eq. 9 and the four point sets) and
    ``_next_consistent`` (the first candidate from a given one whose poses keep the
    contract), then ``checker.all_free`` on those poses."""
    piece = np.ascontiguousarray(piece, dtype=float)
    candidates = _candidate_points(piece, np.ascontiguousarray(index, dtype=np.int64), keep,
                                   direction, field.rho, field.d_obs, field.gcol, field.grid,
                                   _cost_weights(params, kappa_target), params.smooth_iterations)
    k = 0
    while True:
        k, poses = _next_consistent(candidates, k, piece, int(index[keep]),
                                    int(index[-1 - keep]), direction, kappa_max, spacing)
        if k < 0:
            return None
        if checker.all_free(poses):
            return poses
        k += 1


def _cost_weights(params: PlannerParams, kappa_target: float) -> FloatArray:
    """``_cost_and_gradient``'s ``w``: (w_p, w_o, w_kappa, w_s, d_max, kappa_target)."""
    return np.array([params.smooth_weight_voronoi, params.smooth_weight_obstacle,
                     params.smooth_weight_curvature, params.smooth_weight_smoothness,
                     params.smooth_obstacle_distance_m, kappa_target])


@_jit
def _optimised(pts: np.ndarray, t_in: tuple[float, float], t_out: tuple[float, float],
               rho: np.ndarray, d_obs: np.ndarray, gcol: np.ndarray, grid: np.ndarray,
               w: np.ndarray, iterations: int) -> np.ndarray:
    """The points (N, 2) after eq. 9's minimisation (``_conjugate_gradient``) with a fixed
    ghost point one chord behind the first along ``t_in`` and one ahead of the last along
    ``t_out``; unchanged when fewer than three, or with the ghosts at most four, or no
    iterations."""
    n = pts.shape[0]
    if n < 3:
        return pts
    d0 = math.hypot(pts[1, 0] - pts[0, 0], pts[1, 1] - pts[0, 1])
    d1 = math.hypot(pts[n - 1, 0] - pts[n - 2, 0], pts[n - 1, 1] - pts[n - 2, 1])
    ghosts = np.empty((n + 2, 2))
    ghosts[0, 0] = pts[0, 0] - d0 * t_in[0]
    ghosts[0, 1] = pts[0, 1] - d0 * t_in[1]
    for i in range(n):
        ghosts[i + 1, 0], ghosts[i + 1, 1] = pts[i, 0], pts[i, 1]
    ghosts[n + 1, 0] = pts[n - 1, 0] + d1 * t_out[0]
    ghosts[n + 1, 1] = pts[n - 1, 1] + d1 * t_out[1]
    if n + 2 <= 4 or iterations == 0:
        return ghosts[1:n + 1]
    return _conjugate_gradient(ghosts, rho, d_obs, gcol, grid, w, iterations)[1:n + 1]


@_jit
def _candidate_points(piece: np.ndarray, index: np.ndarray, keep: int, direction: float,
                      rho: np.ndarray, d_obs: np.ndarray, gcol: np.ndarray, grid: np.ndarray,
                      w: np.ndarray, iterations: int
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``_smooth_piece``'s four point sets, in order: the two-pass result (the first pass's
    points with one put between each pair, minimised again), the first pass (from the raw
    points ``piece[index[keep:-keep], :2]``), and the first pass pulled halfway and a
    quarter of the way back to the raw points."""
    flip = math.pi if direction < 0 else 0.0
    a, b = index[keep], index[index.shape[0] - 1 - keep]
    t_in = (math.cos(piece[a, 2] + flip), math.sin(piece[a, 2] + flip))
    t_out = (math.cos(piece[b, 2] + flip), math.sin(piece[b, 2] + flip))
    m = index.shape[0] - 2 * keep
    inner = np.empty((m, 2))
    for i in range(m):
        inner[i, 0], inner[i, 1] = piece[index[keep + i], 0], piece[index[keep + i], 1]
    first = np.ascontiguousarray(_optimised(inner, t_in, t_out, rho, d_obs, gcol, grid, w,
                                            iterations))
    dense = np.empty((2 * m - 1, 2))  # oversampling
    for i in range(m):
        for k in range(2):
            dense[2 * i, k] = first[i, k]
            if i + 1 < m:
                dense[2 * i + 1, k] = 0.5 * (first[i, k] + first[i + 1, k])
    half = np.empty((m, 2))
    quarter = np.empty((m, 2))
    for i in range(m):
        for k in range(2):
            half[i, k] = inner[i, k] + 0.5 * (first[i, k] - inner[i, k])
            quarter[i, k] = inner[i, k] + 0.25 * (first[i, k] - inner[i, k])
    two = np.ascontiguousarray(_optimised(dense, t_in, t_out, rho, d_obs, gcol, grid, w,
                                          iterations))
    return two, first, half, quarter


@_jit
def _next_consistent(candidates: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
                     k0: int, piece: np.ndarray, a: int, b: int, direction: float,
                     kappa_max: float, spacing: float) -> tuple[int, np.ndarray]:
    """The first candidate from ``k0`` on whose poses (``_spline_poses`` with the raw poses
    up to ``piece[a]`` and from ``piece[b]``) pass ``_piece_consistent``, and its poses; -1
    when none does."""
    head, tail = piece[:a + 1], piece[b:]
    for k in range(k0, 4):
        dense, dtheta, seg = _spline_dense(candidates[k], direction, head, tail, spacing)
        poses, ok = _resample_arcs(dense, dtheta, seg, spacing, direction, True, piece[0],
                                   piece[piece.shape[0] - 1], kappa_max, spacing * 1.001)
        if ok:
            return k, poses
    return -1, np.empty((0, 3))


@_jit
def _clamped_spline(u: np.ndarray, pts: np.ndarray, t0x: float, t0y: float, t1x: float,
                    t1y: float, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions and first derivatives (M, 2) at the ascending ``grid`` (within [u[0], u[-1]])
    of the C2 cubic spline through ``pts`` (N, 2) at the knots ``u`` (N,) with the end
    slopes (t0x, t0y) and (t1x, t1y): the clamped spline of
    ``scipy.interpolate.CubicSpline(u, pts, bc_type=((1, t0), (1, t1)))`` (the same
    tridiagonal system for the knot slopes, solved by elimination, then the cubic Hermite
    pieces; equal to scipy's to round-off, tests), compiled: scipy's call costs ~0.2 ms in
    set-up alone and the smoother fits up to eight candidates per piece."""
    n = u.shape[0]
    dx = np.empty(n - 1)
    slope = np.empty((n - 1, 2))
    for i in range(n - 1):
        dx[i] = u[i + 1] - u[i]
        for k in range(2):
            slope[i, k] = (pts[i + 1, k] - pts[i, k]) / dx[i]
    # Rows 1..n-2: dx[i] s[i-1] + 2 (dx[i-1] + dx[i]) s[i] + dx[i-1] s[i+1] = b[i]; the first
    # and last rows fix s to the end slopes. Strictly diagonally dominant: no pivoting.
    diag = np.ones(n)
    upper = np.zeros(n)
    lower = np.zeros(n)
    rhs = np.empty((n, 2))
    rhs[0, 0], rhs[0, 1] = t0x, t0y
    rhs[n - 1, 0], rhs[n - 1, 1] = t1x, t1y
    for i in range(1, n - 1):
        diag[i] = 2.0 * (dx[i - 1] + dx[i])
        upper[i] = dx[i - 1]
        lower[i] = dx[i]
        for k in range(2):
            rhs[i, k] = 3.0 * (dx[i] * slope[i - 1, k] + dx[i - 1] * slope[i, k])
    for i in range(1, n):  # forward elimination
        m = lower[i] / diag[i - 1]
        diag[i] -= m * upper[i - 1]
        for k in range(2):
            rhs[i, k] -= m * rhs[i - 1, k]
    s = np.empty((n, 2))
    for k in range(2):
        s[n - 1, k] = rhs[n - 1, k] / diag[n - 1]
    for i in range(n - 2, -1, -1):
        for k in range(2):
            s[i, k] = (rhs[i, k] - upper[i] * s[i + 1, k]) / diag[i]
    c0 = np.empty((n - 1, 2))  # the cubic Hermite pieces' coefficients, once per piece
    c1 = np.empty((n - 1, 2))
    for j in range(n - 1):
        for k in range(2):
            t = (s[j, k] + s[j + 1, k] - 2.0 * slope[j, k]) / dx[j]
            c0[j, k] = t / dx[j]
            c1[j, k] = (slope[j, k] - s[j, k]) / dx[j] - t
    m_out = grid.shape[0]
    pos = np.empty((m_out, 2))
    vel = np.empty((m_out, 2))
    j = 0
    for q in range(m_out):
        x = grid[q]
        while j < n - 2 and x >= u[j + 1]:
            j += 1
        h = x - u[j]
        for k in range(2):
            a0, a1, a2 = c0[j, k], c1[j, k], s[j, k]
            pos[q, k] = ((a0 * h + a1) * h + a2) * h + pts[j, k]
            vel[q, k] = (3.0 * a0 * h + 2.0 * a1) * h + a2
    return pos, vel


def _spline_poses(pts: FloatArray, direction: float, head: FloatArray, tail: FloatArray,
                  spacing: float) -> FloatArray:
    """Poses (M, 3) every ``spacing`` (arc length, equal steps): the raw poses ``head`` (up to
    the second fixed point ``pts[0]``), the clamped cubic spline through ``pts`` and the raw
    poses ``tail`` (from the last but one fixed point ``pts[-1]``). The spline's end slopes
    lie along the raw headings there (against them when reversing), so it leaves and rejoins
    the raw path without a kink; headings along its tangent. Compiled in one call
    (``_spline_poses_kernel``; the numpy steps it replaces are in its docstring)."""
    return np.asarray(_spline_poses_kernel(
        np.ascontiguousarray(pts, dtype=float), float(direction),
        np.ascontiguousarray(head, dtype=float), np.ascontiguousarray(tail, dtype=float),
        float(spacing)))


@_jit
def _spline_poses_kernel(pts: np.ndarray, direction: float, head: np.ndarray,
                         tail: np.ndarray, spacing: float) -> np.ndarray:
    """``_spline_poses``: the points with a chord above 1e-9 m to the one before (else the
    two fixed points), their chord lengths as knots, the end slopes along the raw headings,
    the C2 clamped spline (``_clamped_spline``) at ``np.linspace(0, u[-1], n + 1)[1:]``,
    n = ceil(4 u[-1] / spacing), headings arctan2 of its derivative, the last pose the raw
    one, ``head`` + curve + ``tail[1:]`` wrapped (``_spline_dense``) and respaced
    (``_resample_piece``); the same operations as the numpy code it replaced, the same
    bits."""
    dense, dtheta, seg = _spline_dense(pts, direction, head, tail, spacing)
    dummy = np.empty(3)
    return _resample_arcs(dense, dtheta, seg, spacing, direction, False, dummy, dummy, 0.0,
                          0.0)[0]


@_jit
def _spline_dense(pts: np.ndarray, direction: float, head: np.ndarray, tail: np.ndarray,
                  spacing: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``_spline_poses_kernel``'s poses before the respacing: ``head``, the spline every
    quarter ``spacing`` and ``tail[1:]``, headings wrapped; and their heading changes and
    arc lengths (``_arcs``, computed as each pose is placed)."""
    first = head[head.shape[0] - 1]
    last = tail[0]
    flip = math.pi if direction < 0 else 0.0
    n_in = pts.shape[0]
    keep = np.empty(n_in, dtype=np.bool_)
    keep[0] = True
    count = 1
    for i in range(n_in - 1):
        keep[i + 1] = math.hypot(pts[i + 1, 0] - pts[i, 0], pts[i + 1, 1] - pts[i, 1]) > 1e-9
        if keep[i + 1]:
            count += 1
    if count < 2:
        knots = np.empty((2, 2))
        knots[0, 0], knots[0, 1] = first[0], first[1]
        knots[1, 0], knots[1, 1] = last[0], last[1]
        u = np.empty(2)
        u[0] = 0.0
        u[1] = 0.0 + max(math.hypot(knots[1, 0] - knots[0, 0], knots[1, 1] - knots[0, 1]),
                         1e-9)
    else:
        knots = np.empty((count, 2))
        u = np.empty(count)
        m = 0
        for i in range(n_in):
            if keep[i]:
                knots[m, 0], knots[m, 1] = pts[i, 0], pts[i, 1]
                m += 1
        u[0] = 0.0
        m = 0
        for i in range(n_in - 1):
            if keep[i + 1]:
                chord = math.hypot(pts[i + 1, 0] - pts[i, 0], pts[i + 1, 1] - pts[i, 1])
                u[m + 1] = u[m] + chord
                m += 1
    total = u[u.shape[0] - 1]
    n = max(2, math.ceil(4.0 * total / spacing))
    grid = np.empty(n)
    step = total / n
    for i in range(1, n + 1):
        if i == n:
            grid[i - 1] = total
        elif step == 0.0:
            grid[i - 1] = i / n * total + 0.0
        else:
            grid[i - 1] = i * step + 0.0
    pos, vel = _clamped_spline(u, knots, math.cos(first[2] + flip), math.sin(first[2] + flip),
                               math.cos(last[2] + flip), math.sin(last[2] + flip), grid)
    nh, nt = head.shape[0], tail.shape[0]
    dense = np.empty((nh + n + nt - 1, 3))
    for i in range(nh):
        dense[i, 0], dense[i, 1], dense[i, 2] = head[i, 0], head[i, 1], head[i, 2]
    for i in range(n):
        dense[nh + i, 0], dense[nh + i, 1] = pos[i, 0], pos[i, 1]
        dense[nh + i, 2] = math.atan2(vel[i, 1], vel[i, 0]) - flip
    dense[nh + n - 1, 0], dense[nh + n - 1, 1], dense[nh + n - 1, 2] = last[0], last[1], last[2]
    for i in range(1, nt):
        dense[nh + n + i - 1, 0] = tail[i, 0]
        dense[nh + n + i - 1, 1] = tail[i, 1]
        dense[nh + n + i - 1, 2] = tail[i, 2]
    m = dense.shape[0]
    dtheta = np.empty(m - 1)
    seg = np.empty(m - 1)
    dense[0, 2] = _wrap_angle(dense[0, 2])
    for i in range(1, m):
        dense[i, 2] = _wrap_angle(dense[i, 2])
        _, dtheta[i - 1], seg[i - 1] = _arc(dense[i - 1, 0], dense[i - 1, 1], dense[i - 1, 2],
                                            dense[i, 0], dense[i, 1], dense[i, 2])
    return dense, dtheta, seg


@_jit
def _resample_piece(path: np.ndarray, step_m: float, sign: float) -> np.ndarray:
    """``consistency.resample_path`` of a path of one driving direction ``sign``, compiled
    (the smoother respaces every candidate; the same formulas, equal to round-off, tests):
    equal arc lengths of at most ``step_m``, each new pose on the circle through its two
    neighbours of the input, the ends kept."""
    dummy = np.empty(3)
    return _resample_checked(path, step_m, sign, False, dummy, dummy, 0.0, 0.0)[0]


@_jit
def _resample_checked(path: np.ndarray, step_m: float, sign: float, check: bool,
                      start: np.ndarray, goal: np.ndarray, kappa_max: float, check_step: float
                      ) -> tuple[np.ndarray, bool]:
    """``_resample_piece`` and, with ``check``, ``_piece_consistent(poses, sign, start, goal,
    kappa_max, check_step)`` of its poses, each step tested as soon as its pose is placed:
    False at the first failing step (the poses then incomplete), the same verdict (the check
    is an AND over the steps and the spacing). Without ``check`` the verdict is True."""
    if path.shape[0] < 2:
        return path.copy(), not check
    _, dtheta, seg = _arcs(path)
    return _resample_arcs(path, dtheta, seg, step_m, sign, check, start, goal, kappa_max,
                          check_step)


@_jit
def _resample_arcs(path: np.ndarray, dtheta: np.ndarray, seg: np.ndarray, step_m: float,
                   sign: float, check: bool, start: np.ndarray, goal: np.ndarray,
                   kappa_max: float, check_step: float) -> tuple[np.ndarray, bool]:
    """``_resample_checked`` of a path (at least two poses) with its heading changes and arc
    lengths (``_arcs``) given."""
    n = path.shape[0]
    any_arc = False
    for i in range(n - 1):
        if seg[i] > 1e-12:
            any_arc = True
    if not any_arc:
        return path[:1].copy(), not check
    cum = np.empty(n)
    cum[0] = 0.0
    for i in range(n - 1):
        cum[i + 1] = cum[i] + seg[i]
    total = cum[n - 1]
    m = max(1, math.ceil(total / step_m - 1e-9))
    out = np.empty((m + 1, 3))
    out[0] = path[0]
    out[m] = path[n - 1]
    flip = math.pi if sign < 0 else 0.0
    if check and not (_end_ok(out[0], start) and _end_ok(out[m], goal)):
        return out, False
    lo, hi = math.inf, 0.0
    first = total / m
    delta = (total - first) / (m - 1) if m > 1 else 0.0
    j = 0
    for q in range(m - 1):
        s = q * delta + first
        while j + 1 < n and cum[j + 1] <= s:
            j += 1
        jj = min(max(j, 0), n - 2)
        if not seg[jj] > 1e-12:
            jj = min(jj + 1, n - 2)
        t = (s - cum[jj]) / max(seg[jj], 1e-12)
        turn = t * dtheta[jj]
        mid = path[jj, 2] + 0.5 * turn + (math.pi if sign < 0 else 0.0)
        half = 0.5 * abs(turn)
        if half > 1e-9:
            length = 2.0 * math.sin(half) / max(abs(dtheta[jj]) / max(seg[jj], 1e-12), 1e-12)
        else:
            length = t * seg[jj]
        out[q + 1, 0] = path[jj, 0] + length * math.cos(mid)
        out[q + 1, 1] = path[jj, 1] + length * math.sin(mid)
        out[q + 1, 2] = _wrap_angle(path[jj, 2] + turn)
        if check:
            arc = _step_arc(out, q, flip, kappa_max, check_step)
            if arc < 0.0:
                return out, False
            lo = min(lo, arc)  # steps before the last one
            hi = max(hi, arc)
    if not check:
        return out, True
    last = _step_arc(out, m - 1, flip, kappa_max, check_step)
    return out, last >= 0.0 and _evenly_spaced(m + 1, lo, hi, last)


@_jit
def _end_ok(end: np.ndarray, want: np.ndarray) -> bool:
    """``_piece_consistent``'s test of an end pose: within 1e-6 m and 1e-6 rad."""
    return not (math.hypot(end[0] - want[0], end[1] - want[1]) > 1e-6
                or abs(_wrap_angle(end[2] - want[2])) > 1e-6)


@_jit
def _step_arc(path: np.ndarray, i: int, flip: float, kappa_max: float, step_m: float
              ) -> float:
    """The arc length of the step from pose ``i`` to ``i + 1`` if it keeps
    ``_piece_consistent``'s tests (no repeated pose, curvature, chord along the mean heading,
    at most ``step_m``), else -1."""
    chord, dtheta, arc = _arc(path[i, 0], path[i, 1], path[i, 2], path[i + 1, 0],
                              path[i + 1, 1], path[i + 1, 2])
    if chord <= 1e-9:
        return -1.0  # a repeated pose
    if abs(dtheta) / max(arc, 1e-12) > kappa_max * 1.01:
        return -1.0
    motion = math.atan2(path[i + 1, 1] - path[i, 1], path[i + 1, 0] - path[i, 0])
    mean = path[i, 2] + 0.5 * dtheta + flip
    if abs(_wrap_angle(motion - mean)) * (180.0 / math.pi) > 1.0:
        return -1.0
    if arc > step_m * (1.0 + 1e-6):
        return -1.0
    return arc


@_jit
def _evenly_spaced(n: int, lo: float, hi: float, last: float) -> bool:
    """``_piece_consistent``'s spacing test of ``n`` poses: the steps before the last within
    1 % of the longest (``lo``, ``hi``), the last not longer by more than 1 %."""
    if n - 1 < 2:
        return True
    top = max(hi, 1e-12)
    return not ((hi - lo) / top > 0.01 or max(0.0, last - hi) / top > 0.01)


@_jit
def _piece_consistent(path: np.ndarray, sign: float, start: np.ndarray, goal: np.ndarray,
                      kappa_max: float, step_m: float) -> bool:
    """``consistency.check_path(path, sign, start, goal, kappa_max, step_m).ok`` for a path
    of one driving direction, compiled (the smoother's filter of its candidates; the one
    contract check, ``check_path``, still runs on the whole returned path; the same formulas,
    equal verdicts on random paths, tests)."""
    n = path.shape[0]
    if n < 2:
        return False
    if not (_end_ok(path[0], start) and _end_ok(path[n - 1], goal)):
        return False
    flip = math.pi if sign < 0 else 0.0
    lo, hi = math.inf, 0.0
    arc = 0.0
    for i in range(n - 1):
        arc = _step_arc(path, i, flip, kappa_max, step_m)
        if arc < 0.0:
            return False
        if i < n - 2:
            lo = min(lo, arc)
            hi = max(hi, arc)
    return _evenly_spaced(n, lo, hi, arc)
