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
