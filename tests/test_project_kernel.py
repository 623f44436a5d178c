"""TrackPath.project's compiled window search gives the numpy original's answers bit for bit
(so the speed-up changes no drive), on random paths, hints and query points."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybrid_planner.control import TrackPath


def window_reference(points: np.ndarray, s: np.ndarray, seg_dir: np.ndarray,
                     seg_len: np.ndarray, length: float, x: float, y: float, lo_s: float,
                     hi_s: float, lo_start: float, slack: float, extend: bool
                     ) -> tuple[int, float, float, float, float]:
    """The numpy original of the search, with the kernel's signature: (segment, t, foot x,
    foot y, distance)."""
    n_seg = len(seg_len)
    s0, s1 = s[:-1], s[1:]
    idx = np.nonzero((s1 >= lo_s) & (s0 <= hi_s))[0]
    if idx.size == 0:
        idx = np.array([n_seg - 1 if lo_s > length else 0])
    a, d, ln = points[idx], seg_dir[idx], seg_len[idx]
    t = (x - a[:, 0]) * d[:, 0] + (y - a[:, 1]) * d[:, 1]
    t_lo = np.maximum(lo_s - s0[idx], 0.0)
    t_hi = np.minimum(hi_s - s0[idx], ln)
    if extend:
        t_lo = np.where(idx == 0, lo_start, t_lo)
        t_hi = np.where((idx == n_seg - 1) & (hi_s >= length), np.inf, t_hi)
    else:
        t_lo = np.minimum(t_lo, t_hi)
    t = np.clip(t, t_lo, np.maximum(t_lo, t_hi))
    fx, fy = a[:, 0] + t * d[:, 0], a[:, 1] + t * d[:, 1]
    dist = np.hypot(x - fx, y - fy)
    k = int(np.argmax(dist <= dist.min() + slack))
    while k + 1 < len(idx) and dist[k + 1] < dist[k] - 1e-12:
        k += 1
    return int(idx[k]), float(t[k]), float(fx[k]), float(fy[k]), float(dist[k])


def _reference(path: TrackPath, x: float, y: float, hint: float | None, window_m: float = 5.0,
               backtrack_m: float = 0.25, branch_slack_m: float = 0.5, extend: bool = True
               ) -> tuple[int, float, float, float, float]:
    lo_s, hi_s = (-math.inf, math.inf) if hint is None else (hint - backtrack_m,
                                                             hint + window_m)
    return window_reference(path.points, path.s, path._seg_dir, path._seg_len, path.length,
                            x, y, lo_s, hi_s, -math.inf if hint is None else lo_s,
                            branch_slack_m, extend)


@pytest.mark.parametrize("seed", range(4))
def test_projection_equals_the_numpy_search(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 120))
    heading = np.cumsum(rng.normal(0.0, 0.4 if seed % 2 else 0.05, n))  # loops when bendy
    xy = np.cumsum(np.column_stack([np.cos(heading), np.sin(heading)])
                   * rng.uniform(0.05, 0.5, (n, 1)), axis=0)
    path = TrackPath(np.column_stack([xy, heading]))
    lo, hi = xy.min(axis=0) - 2.0, xy.max(axis=0) + 2.0
    for _ in range(300):
        x, y = rng.uniform(lo, hi)
        hint = None if rng.random() < 0.3 else float(rng.uniform(-1.0, path.length + 6.0))
        extend = bool(rng.random() < 0.8)
        window = float(rng.choice([5.0, 0.1, 50.0]))
        proj = path.project(x, y, hint=hint, extend=extend, window_m=window)
        i, t, fx, fy, dist = _reference(path, x, y, hint, window_m=window, extend=extend)
        assert (proj.segment, proj.s, proj.x, proj.y, proj.distance) == (
            i, float(path.s[i]) + t, fx, fy, dist)


def project_points_reference(points: np.ndarray, s: np.ndarray, seg_dir: np.ndarray,
                             seg_len: np.ndarray, p: np.ndarray, s_min: float, s_max: float
                             ) -> tuple[np.ndarray, np.ndarray]:
    """The numpy original of TrackPath.project_points, with the kernel's signature."""
    k = len(p)
    s0, s1 = s[:-1], s[1:]
    idx = np.nonzero((s1 >= s_min) & (s0 <= s_max))[0]
    if k == 0 or idx.size == 0 or s_max < s_min:
        return np.full(k, math.nan), np.full(k, math.inf)
    a = points[idx]
    d = seg_dir[idx]
    t = (p[:, None, 0] - a[None, :, 0]) * d[None, :, 0] + (
        p[:, None, 1] - a[None, :, 1]
    ) * d[None, :, 1]
    t_lo = np.maximum(s_min - s0[idx], 0.0)
    t_hi = np.minimum(s_max - s0[idx], seg_len[idx])
    t = np.clip(t, t_lo[None], t_hi[None])
    fx = a[None, :, 0] + t * d[None, :, 0]
    fy = a[None, :, 1] + t * d[None, :, 1]
    dist = np.hypot(p[:, None, 0] - fx, p[:, None, 1] - fy)
    best = np.argmin(dist, axis=1)
    rows = np.arange(k)
    return s0[idx][best] + t[rows, best], dist[rows, best]


def first_contact_reference(points: np.ndarray, s: np.ndarray, seg_dir: np.ndarray,
                            seg_len: np.ndarray, p: np.ndarray, r: float, s_min: float,
                            s_max: float) -> np.ndarray:
    """The numpy original of TrackPath.first_contact, with the kernel's signature."""
    k = len(p)
    out = np.full(k, math.inf)
    s0, s1 = s[:-1], s[1:]
    idx = np.nonzero((s1 >= s_min) & (s0 <= s_max))[0]
    if k == 0 or idx.size == 0 or s_max < s_min:
        return out
    a = points[idx]
    ends = np.vstack([a, points[idx + 1]])
    lo, hi = ends.min(axis=0) - r, ends.max(axis=0) + r
    near = np.nonzero(np.all((p >= lo) & (p <= hi), axis=1))[0]
    if near.size == 0:
        return out
    q = p[near]
    d = seg_dir[idx]
    wx = q[:, None, 0] - a[None, :, 0]
    wy = q[:, None, 1] - a[None, :, 1]
    along = wx * d[None, :, 0] + wy * d[None, :, 1]
    t_lo = np.maximum(s_min - s0[idx], 0.0)[None]
    t_hi = np.minimum(s_max - s0[idx], seg_len[idx])[None]
    t = np.clip(along, t_lo, t_hi)
    ex = wx - t * d[None, :, 0]
    ey = wy - t * d[None, :, 1]
    ok = ex * ex + ey * ey <= r * r
    ok &= ~((along < t_lo - 1e-9) & (s0[idx] < s_min)[None])
    ok &= ~((along > t_hi + 1e-9) & (s1[idx] > s_max)[None])
    s_hit = np.where(ok, s0[idx][None] + t, math.inf)
    out[near] = np.min(s_hit, axis=1)
    return out


def _random_path(rng: np.random.Generator, poses: bool) -> TrackPath:
    n = int(rng.integers(2, 80))
    heading = np.cumsum(rng.normal(0.0, float(rng.choice([0.05, 0.5])), n))
    xy = np.cumsum(np.column_stack([np.cos(heading), np.sin(heading)])
                   * rng.uniform(0.05, 0.5, (n, 1)), axis=0)
    # some vertices on a coarse grid: points exactly on vertices and on the segments' lines
    if rng.random() < 0.5:
        xy = np.round(xy * 4.0) / 4.0
        keep = np.r_[True, np.hypot(*np.diff(xy, axis=0).T) > 0]
        xy, heading = xy[keep], heading[keep]
        if len(xy) < 2:
            xy = np.array([[0.0, 0.0], [1.0, 0.0]])
            heading = np.zeros(2)
    if poses and len(xy) > 2:
        seg = np.arctan2(*np.diff(xy, axis=0).T[::-1])
        return TrackPath(np.column_stack([xy, np.r_[seg, seg[-1]]]))
    return TrackPath(xy)


def _queries(rng: np.random.Generator, path: TrackPath) -> np.ndarray:
    lo, hi = path.points.min(axis=0) - 3.0, path.points.max(axis=0) + 3.0
    k = int(rng.choice([0, 1, 7, 200]))
    q = rng.uniform(lo, hi, (k, 2))
    if k:
        # exactly on vertices, on the quarter grid, and duplicates (ties between segments)
        m = min(k, len(path.points))
        q[:m] = path.points[rng.integers(0, len(path.points), m)]
        q[m:2 * m] = np.round(q[m:2 * m] * 4.0) / 4.0
    return q


def _window(rng: np.random.Generator, path: TrackPath) -> tuple[float, float]:
    kind = rng.integers(0, 5)
    if kind == 0:
        return -math.inf, math.inf
    if kind == 1:  # on vertices exactly
        a, b = sorted(rng.choice(path.s, 2))
        return float(a), float(b)
    if kind == 2:  # empty or reversed
        return float(path.length + 1.0), float(rng.uniform(-1.0, path.length))
    a, b = sorted(rng.uniform(-1.0, path.length + 1.0, 2))
    return float(a), float(b)


@pytest.mark.parametrize("seed", range(12))
def test_project_points_and_first_contact_equal_the_numpy_originals(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    path = _random_path(rng, poses=bool(seed % 2))
    args = (path.points, path.s, path._seg_dir, path._seg_len)
    for _ in range(40):
        q = _queries(rng, path)
        s_min, s_max = _window(rng, path)
        s_k, d_k = path.project_points(q, s_min, s_max)
        s_r, d_r = project_points_reference(*args, q, s_min, s_max)
        np.testing.assert_array_equal(s_k, s_r)
        np.testing.assert_array_equal(d_k, d_r)
        assert np.signbit(s_k).tolist() == np.signbit(s_r).tolist()
        r = float(rng.choice([0.0, 0.25, 1.0, 3.0]))
        f_k = path.first_contact(q, r, s_min, s_max)
        np.testing.assert_array_equal(f_k, first_contact_reference(*args, q, r, s_min, s_max))


def test_project_points_known_answers() -> None:
    path = TrackPath([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]])
    s, d = path.project_points([[1.0, 1.0], [3.0, 1.0], [-1.0, 0.0], [2.0, 0.0]])
    # (1, 1): 1 m from both segments (s 1 and s 3): the first one; beyond the start: s 0
    np.testing.assert_allclose(s, [1.0, 3.0, 0.0, 2.0])
    np.testing.assert_allclose(d, [1.0, 1.0, 1.0, 0.0])
    s, d = path.project_points([[1.0, 1.0]], 2.5, 4.0)  # the window: the second leg only
    np.testing.assert_allclose((s[0], d[0]), (3.0, 1.0))
    s, d = path.project_points([[1.0, 0.0]], 2.5, 4.0)  # its foot clamped to the window start
    np.testing.assert_allclose((s[0], d[0]), (2.5, math.hypot(1.0, 0.5)))
    s, d = path.project_points([[1.0, 1.0]], 5.0, 6.0)  # beyond the end: empty
    assert math.isnan(s[0]) and d[0] == math.inf
    assert path.project_points(np.zeros((0, 2)))[0].shape == (0,)


def test_first_contact_known_answers() -> None:
    path = TrackPath([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    # (1, 1) is 1 m from all three legs: within 1 m the first pass counts (s = 1)
    np.testing.assert_allclose(path.first_contact([[1.0, 1.0]], 1.0, 0.0, 6.0), [1.0])
    # within 0.9 m of nothing
    assert path.first_contact([[1.0, 1.0]], 0.9, 0.0, 6.0)[0] == math.inf
    # the first leg behind s_min: the point's foot would lie behind, the second leg counts
    np.testing.assert_allclose(path.first_contact([[1.0, 1.0]], 1.0, 2.5, 6.0), [3.0])
    # a point behind the window start (beside the ego) is not counted
    assert path.first_contact([[0.5, 0.2]], 1.0, 1.0, 6.0)[0] == math.inf
    # and one beyond its end neither
    assert path.first_contact([[1.9, 0.0]], 0.5, 0.0, 1.0)[0] == math.inf


def _locate_reference(path: TrackPath, s: float) -> tuple[int, float]:
    s = min(max(s, 0.0), path.length)
    i = int(np.searchsorted(path.s, s, side="right")) - 1
    i = min(max(i, 0), len(path._seg_len) - 1)
    return i, (s - float(path.s[i])) / float(path._seg_len[i])


@pytest.mark.parametrize("seed", range(6))
def test_scalar_lookups_equal_the_array_originals(seed: int) -> None:
    """point_at, yaw_at, curvature_at and curvature_between read Python lists: the same
    floats as the numpy originals (searchsorted, the boolean mask) at vertices, between them,
    before the start and past the end."""
    from hybrid_planner.geometry import wrap_angle

    rng = np.random.default_rng(200 + seed)
    path = _random_path(rng, poses=bool(seed % 2))
    queries = np.concatenate([path.s, rng.uniform(-1.0, path.length + 1.0, 100),
                              [-0.0, 0.0, path.length, math.inf, -math.inf]])
    for s in queries.tolist():
        i, t = _locate_reference(path, s)
        assert path._locate(s) == (i, t)
        p = path.points[i] + t * float(path._seg_len[i]) * path._seg_dir[i]
        assert path.point_at(s) == (float(p[0]), float(p[1]))
        y0, y1 = float(path._seg_yaw0[i]), float(path._seg_yaw1[i])
        assert path.yaw_at(s) == float(wrap_angle(np.float64(y0 + t * (y1 - y0))))
        k = float(path._seg_curv[i]) if float(path._seg_curv[i]) != 0.0 else float(
            path.curvature[i] if t < 0.5 else path.curvature[i + 1])
        assert path.curvature_at(s) == k
    for _ in range(50):
        s0, s1 = rng.choice(queries[np.isfinite(queries)], 2).tolist()
        ss, kk = path.curvature_between(s0, s1)
        lo, hi = min(s0, s1), max(s0, s1)
        mask = (path.s >= lo) & (path.s <= hi)
        assert ss.tolist() == [lo, *path.s[mask].tolist(), hi]
        assert kk.tolist() == [abs(path.curvature_at(lo)), *np.abs(path.curvature[mask]).tolist(),
                               abs(path.curvature_at(hi))]


def curvature_limit_reference(ss: np.ndarray, kk: np.ndarray, max_lateral_accel: float,
                              min_curve_speed: float, s_front: float, preview_decel: float
                              ) -> float:
    """The numpy original of velocity._curvature_limit after curvature_between."""
    with np.errstate(divide="ignore"):
        v_bend = np.sqrt(max_lateral_accel / np.maximum(kk, 1e-12))
    v_bend = np.maximum(v_bend, min_curve_speed)
    ahead = np.maximum(ss - s_front, 0.0)
    v_now = np.sqrt(v_bend**2 + 2.0 * preview_decel * ahead)
    return float(v_now.min())


@pytest.mark.parametrize("seed", range(4))
def test_curvature_speed_equals_the_numpy_original(seed: int) -> None:
    """The velocity planner's bend limit (compiled) on random vertices: straight ones
    (curvature 0), sharp ones, vertices behind and ahead of the front axle."""
    from hybrid_planner.control._project_kernel import curvature_speed

    rng = np.random.default_rng(20 + seed)
    for _ in range(200):
        n = int(rng.integers(2, 40))
        ss = np.sort(rng.uniform(-2.0, 15.0, n))
        kk = np.abs(rng.normal(0.0, 0.5, n)) * (rng.random(n) < 0.7)
        s_front = float(rng.uniform(-1.0, 10.0))
        a, v_min, dec = float(rng.uniform(0.5, 3.0)), float(rng.uniform(0.2, 1.0)), 1.0
        ref = curvature_limit_reference(ss, kk, a, v_min, s_front, dec)
        got = curvature_speed(ss, kk, a, v_min, s_front, 2.0 * dec)
        assert np.float64(got).tobytes() == np.float64(ref).tobytes()


def test_curvature_limit_known_answer() -> None:
    """A circle of radius 2 m at 1 m/s^2 lateral: sqrt(2) m/s in the bend; a straight path
    is limited only by the floor of the vertices ahead (none): sqrt(a / 1e-12) is huge."""
    from hybrid_planner.control.velocity import VelocityParams, _curvature_limit

    theta = np.linspace(0.0, math.pi, 200)
    circle = np.column_stack([2.0 * np.sin(theta), 2.0 - 2.0 * np.cos(theta), theta])
    p = VelocityParams(max_lateral_accel_mps2=1.0, min_curve_speed_mps=0.3)
    got = _curvature_limit(TrackPath(circle), 1.0, 3.0, 1.0, p)
    assert abs(got - math.sqrt(2.0)) < 0.02
    line = np.column_stack([np.linspace(0, 10, 11), np.zeros(11), np.zeros(11)])
    assert _curvature_limit(TrackPath(line), 1.0, 3.0, 1.0, p) > 1e5


@pytest.mark.parametrize("seed", range(4))
def test_outline_points_equal_box_outline(seed: int) -> None:
    """The velocity planner's box outline (compiled) is geometry.box_outline's, point for
    point: boxes of every size (edges shorter than the spacing, exact multiples of it)."""
    from hybrid_planner.control._project_kernel import outline_points
    from hybrid_planner.geometry import OrientedBox, box_outline

    rng = np.random.default_rng(30 + seed)
    for _ in range(200):
        length = float(rng.choice([0.1, 0.25, 0.5, 1.0, rng.uniform(0.05, 6.0)]))
        width = float(rng.choice([0.25, 1.5, rng.uniform(0.05, 3.0)]))
        box = OrientedBox((float(rng.uniform(-20, 20)), float(rng.uniform(-20, 20))), length,
                          width, float(rng.uniform(-math.pi, math.pi)))
        ref = box_outline(box)
        got = outline_points(box.corners(), 0.25)
        assert got.shape == ref.shape
        assert got.tobytes() == ref.tobytes()
