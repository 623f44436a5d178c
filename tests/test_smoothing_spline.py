"""The smoother's compiled clamped spline (``smoothing._clamped_spline``) against scipy's
``CubicSpline`` with the same end slopes, which it replaced (issue 15: scipy's call cost
~0.2 ms each, up to eight per piece)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import CubicSpline

from hybrid_planner.planning.smoothing import _clamped_spline


@settings(max_examples=200, deadline=None)
@given(st.integers(2, 40), st.integers(0, 2**31 - 1), st.floats(-3.0, 3.0),
       st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(-3.0, 3.0))
def test_clamped_spline_equals_scipy(n: int, seed: int, t0x: float, t0y: float, t1x: float,
                                     t1y: float) -> None:
    rng = np.random.default_rng(seed)
    u = np.concatenate([[0.0], np.cumsum(rng.uniform(0.01, 2.0, n - 1))])
    pts = rng.uniform(-10.0, 10.0, (n, 2))
    grid = np.sort(np.concatenate([rng.uniform(0.0, u[-1], 30), u, [u[-1]]]))
    spline = CubicSpline(u, pts, bc_type=((1, np.array([t0x, t0y])),
                                          (1, np.array([t1x, t1y]))))
    pos, vel = _clamped_spline(u, pts, t0x, t0y, t1x, t1y, grid)
    scale = 1.0 + np.abs(spline(grid)).max()
    np.testing.assert_allclose(pos, spline(grid), rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(vel, spline(grid, 1), rtol=0,
                               atol=1e-9 * (1.0 + np.abs(spline(grid, 1)).max()))
    # It interpolates and keeps the end slopes (independently of scipy).
    at_knots, _ = _clamped_spline(u, pts, t0x, t0y, t1x, t1y, u)
    np.testing.assert_allclose(at_knots, pts, rtol=0, atol=1e-9 * scale)
    _, ends = _clamped_spline(u, pts, t0x, t0y, t1x, t1y, np.array([0.0, u[-1]]))
    np.testing.assert_allclose(ends, [[t0x, t0y], [t1x, t1y]], rtol=0, atol=1e-9)


def _arc_path(rng: np.random.Generator, sign: float, noise: float) -> np.ndarray:
    """Poses along arcs of random curvature (|kappa| <= 0.6), unevenly spaced, driven with
    ``sign``, positions and headings disturbed by ``noise``."""
    n = int(rng.integers(2, 60))
    ds = rng.uniform(0.0, 0.3, n - 1) * (rng.random(n - 1) > 0.05)  # some repeated poses
    kappa = np.repeat(rng.uniform(-0.6, 0.6, 6), -(-(n - 1) // 6))[:n - 1]
    pose = np.array([rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-4, 4)])
    out = [pose.copy()]
    for step, k in zip(ds, kappa, strict=True):
        yaw = pose[2]
        if abs(k) < 1e-9:
            pose = pose + np.array([sign * step * np.cos(yaw), sign * step * np.sin(yaw), 0.0])
        else:
            new = yaw + sign * k * step
            pose = np.array([pose[0] + (np.sin(new) - np.sin(yaw)) / k,
                             pose[1] - (np.cos(new) - np.cos(yaw)) / k, new])
        out.append(pose.copy())
    path = np.array(out)
    path += rng.normal(0.0, noise, path.shape) * (rng.random(path.shape) < 0.3)
    path[:, 2] = (path[:, 2] + np.pi) % (2 * np.pi) - np.pi
    return path


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 2**31 - 1), st.sampled_from([1.0, -1.0]),
       st.sampled_from([0.0, 1e-4, 1e-3, 1e-2]))
def test_compiled_respacing_and_check_equal_the_contract_functions(seed: int, sign: float,
                                                                   noise: float) -> None:
    """The smoother's compiled ``_resample_piece`` / ``_piece_consistent`` against
    ``consistency.resample_path`` / ``check_path`` (the one contract check) on random paths of
    one direction: the same poses to round-off, the same verdicts (on the raw paths, which
    often fail, and on their respaced versions, which often pass)."""
    from hybrid_planner.planning.consistency import check_path, resample_path
    from hybrid_planner.planning.smoothing import _piece_consistent, _resample_piece

    rng = np.random.default_rng(seed)
    path = _arc_path(rng, sign, noise)
    dirs = np.full(len(path), sign)
    step = float(rng.choice([0.125, 0.25]))
    ref, _ = resample_path(path, dirs, step)
    got = _resample_piece(path, step, sign)
    assert got.shape == ref.shape
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9)
    for candidate in (path, ref):
        for start, goal in ((candidate[0], candidate[-1]), (candidate[0], candidate[0])):
            want = check_path(candidate, np.full(len(candidate), sign), start, goal, 0.5,
                              step * 1.001).ok
            assert _piece_consistent(candidate, sign, start, goal, 0.5, step * 1.001) == want
