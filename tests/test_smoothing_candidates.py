"""The smoother's compiled candidate chain (``smoothing._candidate_points``,
``_next_consistent``, ``_resample_checked``, ``_conjugate_gradient``) against the array
code it replaced (round 8: the same bits), and the fused respacing and check against the
contract check ``consistency.check_path``."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from hybrid_planner.planning.consistency import check_path
from hybrid_planner.planning.smoothing import (
    _candidate_points,
    _conjugate_gradient,
    _cost_and_gradient,
    _next_consistent,
    _resample_checked,
    _resample_index,
    _resample_piece,
    _spline_poses,
)

from .test_smoothing_spline import _arc_path

_NO_COLUMNS = np.empty((1, 1))  # a whole rho grid: no column distances needed


def _in_order(a: np.ndarray) -> float:
    """The sum of ``a``'s elements one after the other from 0.0 (numpy's ``sum`` adds
    pairwise; numba's, which the compiled code replaced, in order)."""
    total = 0.0
    for v in a.ravel():
        total += float(v)
    return total


def _array_cg(pts: np.ndarray, rho: np.ndarray, d_obs: np.ndarray, grid: np.ndarray,
              w: np.ndarray, iterations: int) -> np.ndarray:
    """Polak-Ribiere+ CG with Armijo backtracking written with array expressions (the
    compiled code before round 8)."""
    x = pts.copy()
    g = np.zeros_like(x)
    f = _cost_and_gradient(x, g, rho, d_obs, _NO_COLUMNS, grid, w)
    d = -g
    g_new = np.zeros_like(x)
    step = 1.0
    for _ in range(iterations):
        slope = _in_order(g * d)
        if slope >= 0.0:
            d = -g
            slope = -_in_order(g * g)
        if slope > -1e-12:
            break
        dn = math.sqrt(_in_order(d * d))
        alpha = min(2.0 * step, 0.1 / dn) if step != 1.0 else 0.1 / dn
        tries = 0
        while True:  # Armijo: halve until the decrease is enough, 20 tries at most
            trial = x + alpha * d
            f_trial = _cost_and_gradient(trial, g_new, rho, d_obs, _NO_COLUMNS, grid, w)
            tries += 1
            if f_trial <= f + 1e-4 * alpha * slope or tries == 20:
                break
            alpha *= 0.5
        if f_trial > f + 1e-4 * alpha * slope:
            break
        step = alpha
        beta = max(0.0, _in_order((g_new - g) * g_new) / max(_in_order(g * g), 1e-300))
        x = trial.copy()
        f = f_trial
        d = -g_new + beta * d
        g = g_new.copy()
    return x


def _fields(rng: np.random.Generator, pts: np.ndarray) -> tuple[np.ndarray, ...]:
    """Random rho and d_obs grids (0.25 m) over the points' box grown by 2 m, and the grid
    (origin x, origin y, cell)."""
    lo = pts[:, :2].min(axis=0) - 2.0
    shape = tuple(int(v) for v in np.ceil((np.ptp(pts[:, :2], axis=0) + 4.0) / 0.25)[::-1] + 1)
    rho = rng.random(shape) ** 2
    d_obs = 3.0 * rng.random(shape)
    return rho, d_obs, np.array([lo[0], lo[1], 0.25])


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(3, 40), st.integers(0, 12),
       st.sampled_from([0.05, 0.3, 2.0]))
def test_conjugate_gradient_gives_the_array_forms_bits(seed: int, n: int, iterations: int,
                                                       kappa_target: float) -> None:
    rng = np.random.default_rng(seed)
    pts = np.cumsum(rng.uniform(0.05, 0.4, (n, 2)), axis=0)
    rho, d_obs, grid = _fields(rng, pts)
    w = np.array([1.0, rng.choice([0.0, 1.0]), 1.0, rng.choice([0.0, 1.0]), 1.0, kappa_target])
    got = _conjugate_gradient(pts, rho, d_obs, _NO_COLUMNS, grid, w, iterations)
    want = _array_cg(pts, rho, d_obs, grid, w, iterations)
    assert got.tobytes() == want.tobytes()
    assert got[:2].tobytes() == pts[:2].tobytes() and got[-2:].tobytes() == pts[-2:].tobytes()


def _numpy_candidates(piece: np.ndarray, index: np.ndarray, keep: int, direction: float,
                      rho: np.ndarray, d_obs: np.ndarray, grid: np.ndarray, w: np.ndarray,
                      iterations: int) -> list[np.ndarray]:
    """The four point sets as the Python code before round 8 made them."""
    flip = math.pi if direction < 0 else 0.0
    a, b = int(index[keep]), int(index[-1 - keep])
    t_in = np.array([math.cos(piece[a, 2] + flip), math.sin(piece[a, 2] + flip)])
    t_out = np.array([math.cos(piece[b, 2] + flip), math.sin(piece[b, 2] + flip)])
    inner = piece[index[keep:len(index) - keep], :2]

    def optimised(pts: np.ndarray) -> np.ndarray:
        if len(pts) < 3:
            return pts
        d0 = float(np.hypot(*(pts[1] - pts[0])))
        d1 = float(np.hypot(*(pts[-1] - pts[-2])))
        ghosts = np.vstack([pts[0] - d0 * t_in, pts, pts[-1] + d1 * t_out])
        if len(ghosts) <= 4 or iterations == 0:
            return pts
        return np.asarray(_conjugate_gradient(ghosts, rho, d_obs, _NO_COLUMNS, grid,
                                                 w, iterations))[1:-1]

    first = optimised(inner)
    dense = np.empty((2 * len(first) - 1, 2))
    dense[0::2], dense[1::2] = first, 0.5 * (first[:-1] + first[1:])
    return [optimised(dense), first, inner + 0.5 * (first - inner),
            inner + 0.25 * (first - inner)]


def _piece(rng: np.random.Generator, sign: float) -> np.ndarray:
    path = _arc_path(rng, sign, 0.0)
    while len(path) < 8:
        path = _arc_path(rng, sign, 0.0)
    return path


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**31 - 1), st.sampled_from([1.0, -1.0]), st.sampled_from([1, 2]),
       st.sampled_from([0, 3, 10]))
def test_candidate_points_give_the_numpy_steps_bits(seed: int, sign: float, keep: int,
                                                    iterations: int) -> None:
    rng = np.random.default_rng(seed)
    piece = _piece(rng, sign)
    index = _resample_index(piece, float(rng.choice([0.2, 0.5])))
    if len(index) < 2 * keep + 2:
        return
    rho, d_obs, grid = _fields(rng, piece)
    w = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 0.3])
    got = _candidate_points(piece, index.astype(np.int64), keep, sign, rho, d_obs, _NO_COLUMNS,
                            grid, w, iterations)
    want = _numpy_candidates(piece, index, keep, sign, rho, d_obs, grid, w, iterations)
    assert len(got) == 4
    for g, x in zip(got, want, strict=True):
        assert g.shape == x.shape and g.tobytes() == np.ascontiguousarray(x).tobytes()


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**31 - 1), st.sampled_from([1.0, -1.0]), st.integers(0, 3),
       st.sampled_from([2.0, 1.0, 0.6]), st.sampled_from([0.0, 0.01, 0.1]))
def test_next_consistent_is_the_first_candidate_the_contract_passes(
        seed: int, sign: float, k0: int, kappa_max: float, jitter: float) -> None:
    """The first candidate from ``k0`` whose ``_spline_poses`` ``check_path`` accepts (start
    and goal the piece's ends), with those poses bit for bit; -1 when none."""
    rng = np.random.default_rng(seed)
    piece = _piece(rng, sign)
    index = _resample_index(piece, 0.4)
    if len(index) < 4:
        return
    a, b = int(index[1]), int(index[-2])
    inner = piece[index[1:-1], :2]
    candidates = tuple(np.ascontiguousarray(inner + rng.normal(0.0, jitter * k, inner.shape))
                       for k in range(4))
    spacing = float(rng.choice([0.1, 0.125]))
    k, poses = _next_consistent(candidates, k0, piece, a, b, sign, kappa_max, spacing)
    want_k, want = -1, None
    for j in range(k0, 4):
        p = _spline_poses(candidates[j], sign, piece[:a + 1], piece[b:], spacing)
        if check_path(p, np.full(len(p), sign), piece[0], piece[-1], kappa_max,
                      spacing * 1.001).ok:
            want_k, want = j, p
            break
    assert k == want_k
    if want is not None:
        assert poses.tobytes() == want.tobytes()


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 2**31 - 1), st.sampled_from([1.0, -1.0]),
       st.sampled_from([0.0, 1e-3, 1e-2]), st.booleans())
def test_fused_respacing_and_check_keep_the_contract_verdict(seed: int, sign: float,
                                                             noise: float, wrong_goal: bool
                                                             ) -> None:
    """``_resample_checked`` with the check: ``check_path``'s verdict on the respaced poses
    of ``_resample_piece`` (which it returns, bit for bit, when they pass); without it the
    poses alone."""
    rng = np.random.default_rng(seed)
    path = _arc_path(rng, sign, noise)
    step = float(rng.choice([0.125, 0.25]))
    ref = _resample_piece(path, step, sign)
    start, goal = path[0], path[0] if wrong_goal else path[-1]
    kappa_max = float(rng.choice([0.5, 0.62]))
    poses, ok = _resample_checked(path, step, sign, True, start, goal, kappa_max, step * 1.001)
    want = len(ref) >= 2 and check_path(ref, np.full(len(ref), sign), start, goal, kappa_max,
                                        step * 1.001).ok
    assert ok == want
    if ok:
        assert poses.tobytes() == ref.tobytes()
    plain, plain_ok = _resample_checked(path, step, sign, False, start, goal, 0.0, 0.0)
    assert plain_ok and plain.tobytes() == ref.tobytes()


class _Checker:
    """What ``VoronoiField`` reads of a checker: ``field.at_within`` (here the exact
    distances to discs)."""

    def __init__(self, discs: list[tuple[float, float, float]], snap: bool) -> None:
        self.field = self
        self.discs, self.snap = discs, snap

    def at_within(self, nodes: np.ndarray, reach: float) -> np.ndarray:
        d = np.full(nodes.shape[:-1], 10.0)
        for cx, cy, r in self.discs:
            d = np.minimum(d, np.maximum(np.hypot(nodes[..., 0] - cx, nodes[..., 1] - cy) - r,
                                         0.0))
        return np.round(d / 0.1) * 0.1 if self.snap else d


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(0, 6), st.booleans(),
       st.sampled_from([3.0, 1.0]))
def test_lazily_filled_voronoi_field_is_the_whole_grids(seed: int, discs: int, snap: bool,
                                                        reach: float) -> None:
    """``VoronoiField``'s rho_V, filled node by node as the optimisation reads it, is the
    whole grid of ``_voronoi_rho`` (itself scipy's field bit for bit,
    tests/test_plan_speedups.py), and the optimisation on it is the one on the whole grid."""
    from hybrid_planner.planning.smoothing import VoronoiField, _voronoi_rho, _voronoi_rho_scipy

    rng = np.random.default_rng(seed)
    checker = _Checker([(rng.uniform(0, 12), rng.uniform(0, 8), rng.uniform(0.1, 2.0))
                        for _ in range(discs)], snap)
    field = VoronoiField(checker, (0.0, 0.0, float(rng.uniform(6, 12)), 8.0), 0.25,  # type: ignore[arg-type]
                         reach, 0.3)
    whole = _voronoi_rho(field.d_obs, 0.125, 0.25, reach, reach ** 2, 0.3)
    if whole is None:
        whole = _voronoi_rho_scipy(field.d_obs, 0.25, reach, 0.3)
    pts = np.cumsum(rng.uniform(0.05, 0.4, (int(rng.integers(5, 30)), 2)), axis=0)
    w = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 0.3])
    got = _conjugate_gradient(pts, field.rho, field.d_obs, field.gcol, field.grid, w, 10)
    want = _conjugate_gradient(pts, whole, field.d_obs, _NO_COLUMNS, field.grid[:3], w, 10)
    assert got.tobytes() == want.tobytes()
    read = ~np.isnan(field.rho)
    assert field.rho[read].tobytes() == whole[read].tobytes()
    assert field.filled_rho().tobytes() == whole.tobytes()


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(1, 40), st.floats(-50.0, 50.0),
       st.floats(-50.0, 50.0), st.sampled_from([0.25, 0.1, 0.3]))
def test_compiled_set_up_gives_numpys_values(seed: int, n: int, x0: float, y0: float,
                                             cell: float) -> None:
    """The smoother's box, cusps and grid nodes as the numpy expressions they replaced."""
    from hybrid_planner.planning.smoothing import _box_and_cuts, _grid_nodes

    rng = np.random.default_rng(seed)
    raw = rng.uniform(-20.0, 20.0, (n, 3))
    dirs = np.where(rng.random(n) < 0.7, 1.0, -1.0)
    box, cuts = _box_and_cuts(raw, dirs, 4.0)
    assert box == (float(raw[:, 0].min() - 4.0), float(raw[:, 1].min() - 4.0),
                   float(raw[:, 0].max() + 4.0), float(raw[:, 1].max() + 4.0))
    assert cuts.tolist() == (np.nonzero(dirs[1:] != dirs[:-1])[0] + 1).tolist()
    nx, ny = int(rng.integers(2, 30)), int(rng.integers(2, 30))
    want = np.empty((ny, nx, 2))
    want[:, :, 0] = (x0 + np.arange(nx) * cell)[None, :]
    want[:, :, 1] = (y0 + np.arange(ny) * cell)[:, None]
    assert _grid_nodes(x0, y0, cell, nx, ny).tobytes() == want.tobytes()


def _python_cost(pts: np.ndarray, rho: np.ndarray, d_obs: np.ndarray, grid: np.ndarray,
                 w: np.ndarray) -> tuple[float, np.ndarray]:
    """J of eq. 9 and its gradient in plain Python, every turn through atan2 (the compiled
    cost skips atan2 where a bound proves the curvature term zero)."""
    n = len(pts)
    ox, oy, cell = grid[:3]
    wp, wo, wk, ws, d_max, k_target = w
    grad = np.zeros_like(pts)
    cost = 0.0
    ny, nx = rho.shape
    for i in range(n):
        fx, fy = (pts[i, 0] - ox) / cell, (pts[i, 1] - oy) / cell
        ix, iy = min(max(math.floor(fx), 0), nx - 2), min(max(math.floor(fy), 0), ny - 2)
        tx, ty = min(max(fx - ix, 0.0), 1.0), min(max(fy - iy, 0.0), 1.0)
        for g in (rho, d_obs):
            g00, g10, g01, g11 = g[iy, ix], g[iy, ix + 1], g[iy + 1, ix], g[iy + 1, ix + 1]
            v = (g00 * (1 - tx) * (1 - ty) + g10 * tx * (1 - ty) + g01 * (1 - tx) * ty
                 + g11 * tx * ty)
            gx = ((g10 - g00) * (1 - ty) + (g11 - g01) * ty) / cell
            gy = ((g01 - g00) * (1 - tx) + (g11 - g10) * tx) / cell
            if g is rho:
                cost += wp * v
                grad[i] += (wp * gx, wp * gy)
            elif d_max - v > 0.0:
                short = d_max - v
                cost += wo * short * short
                grad[i] -= (2.0 * wo * short * gx, 2.0 * wo * short * gy)
    for i in range(1, n - 1):
        ux, uy = pts[i] - pts[i - 1]
        vx, vy = pts[i + 1] - pts[i]
        sx, sy = vx - ux, vy - uy
        cost += ws * (sx * sx + sy * sy)
        grad[i - 1] += (2.0 * ws * sx, 2.0 * ws * sy)
        grad[i] -= (4.0 * ws * sx, 4.0 * ws * sy)
        grad[i + 1] += (2.0 * ws * sx, 2.0 * ws * sy)
        nu = max(float(np.hypot(ux, uy)), 1e-9)  # libm's hypot, as numba (not CPython's)
        nv = max(float(np.hypot(vx, vy)), 1e-9)
        cross, dot = ux * vy - uy * vx, ux * vx + uy * vy
        theta = math.atan2(cross, dot)
        excess = abs(theta) / nu - k_target
        if excess > 0.0:
            cost += wk * excess * excess
            denom = (nu * nv) * (nu * nv)  # numba's ** 2 and ** 3: products
            dtu = ((dot * vy - cross * vx) / denom, (-dot * vx - cross * vy) / denom)
            dtv = ((-dot * uy - cross * ux) / denom, (dot * ux - cross * uy) / denom)
            sign = 1.0 if theta > 0 else (-1.0 if theta < 0 else 0.0)
            a = abs(theta) / (nu * (nu * nu))
            dku = (sign * dtu[0] / nu - a * ux, sign * dtu[1] / nu - a * uy)
            dkv = (sign * dtv[0] / nu, sign * dtv[1] / nu)
            c2 = 2.0 * wk * excess
            grad[i - 1] -= (c2 * dku[0], c2 * dku[1])
            grad[i] += (c2 * (dku[0] - dkv[0]), c2 * (dku[1] - dkv[1]))
            grad[i + 1] += (c2 * dkv[0], c2 * dkv[1])
    grad[:2] = 0.0
    grad[n - 2:] = 0.0
    return cost, grad


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(3, 40), st.sampled_from([0.05, 0.3, 0.45, 2.0]),
       st.sampled_from([0.0, 0.05, 0.5, 2.0]), st.sampled_from([1e-4, 0.02, 0.3]))
def test_cost_skips_atan2_only_where_the_curvature_term_is_zero(
        seed: int, n: int, kappa_target: float, turn: float, step: float) -> None:
    """The compiled J and gradient are the plain formulas' bits on polylines whose turns
    run from straight to sharp (some just under and over the target), steps down to 0.1 mm."""
    rng = np.random.default_rng(seed)
    heading = np.cumsum(rng.normal(0.0, turn * step, n)) + rng.uniform(-3, 3)
    if rng.random() < 0.3:  # turns of exactly the target curvature, within round-off
        heading = np.arange(n) * kappa_target * step * rng.choice([0.99, 1.0, 1.01])
    lengths = step * rng.uniform(0.5, 1.5, n)
    pts = np.cumsum(np.column_stack([lengths * np.cos(heading), lengths * np.sin(heading)]),
                    axis=0) + 2.0
    rho, d_obs, grid = _fields(rng, pts)
    w = np.array([1.0, 1.0, 1.0, 1.0, 1.0, kappa_target])
    grad = np.zeros_like(pts)
    cost = _cost_and_gradient(pts, grad, rho, d_obs, _NO_COLUMNS, grid, w)
    want_cost, want_grad = _python_cost(pts, rho, d_obs, grid, w)
    assert cost == want_cost or (math.isnan(cost) and math.isnan(want_cost))
    assert grad.tobytes() == want_grad.tobytes()


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(1, 40), st.integers(1, 40),
       st.sampled_from([0.05, 0.3, 0.55, 0.9]))
def test_labelling_is_scipys(seed: int, h: int, w: int, fill: float) -> None:
    """``_label4`` by runs: scipy.ndimage.label's 4-connected labels and count exactly."""
    from scipy import ndimage

    from hybrid_planner.planning.smoothing import _label4

    occ = np.random.default_rng(seed).random((h, w)) < fill
    labels, count = _label4(occ)
    want, want_count = ndimage.label(occ)
    assert count == want_count
    np.testing.assert_array_equal(labels, want)
