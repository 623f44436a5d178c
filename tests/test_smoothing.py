"""Smoothing (eq. 9): keeps the ends, stays collision-free, lowers the curvature variation."""

from __future__ import annotations

import numpy as np
import pytest

import hybrid_planner as hp
from hybrid_planner.planning import PlannerParams, plan_path, warm_up
from hybrid_planner.planning.api import problem_from_scenario
from hybrid_planner.planning.collision import FootprintChecker
from hybrid_planner.planning.smoothing import smooth_path

from ._paths import data_files

PEER = data_files("peer", "[bc]_*.yaml", at_least=2)


def _curvature_variation(pts: np.ndarray) -> float:
    seg = np.diff(pts, axis=0)
    u, v = seg[:-1], seg[1:]
    theta = np.arctan2(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0], (u * v).sum(axis=1))
    kappa = theta / (0.5 * (np.hypot(*u.T) + np.hypot(*v.T)))
    return float(np.abs(np.diff(kappa)).sum())


@pytest.mark.parametrize("path", PEER, ids=[p.stem for p in PEER])
def test_smoothing_keeps_ends_is_free_and_smoother(path) -> None:
    problem = problem_from_scenario(hp.load_scenario(path))
    params = PlannerParams()
    raw = plan_path(problem, params.replace(smoothing=False))
    assert raw.found
    checker = FootprintChecker(problem, params.safety_margin_m, params.distance_resolution_m,
                               params.footprint_circles, params.boundary_margin_m)
    out = smooth_path(np.asarray(raw.path), np.asarray(raw.directions), checker, params,
                      problem.vehicle.wheelbase)
    assert out is not None
    smoothed, dirs = out
    assert np.allclose(smoothed[0], raw.path[0]) and np.allclose(smoothed[-1], raw.path[-1])
    assert len(dirs) == len(smoothed)
    assert checker.poses_free(smoothed).all()
    # Compare at the same spacing: the raw path resampled like the smoother's input.
    step = np.hypot(*np.diff(smoothed[:, :2], axis=0).T).mean()
    idx = np.unique(np.linspace(0, len(raw.path) - 1,
                                max(3, int(raw.length_m / step) + 1)).round().astype(int))
    assert _curvature_variation(smoothed[:, :2]) < _curvature_variation(raw.path[idx, :2])



@pytest.fixture(autouse=True, scope="module")
def _warm_kernels() -> None:
    # The first call after a code change compiles the kernels (~10 s): not inside a deadline.
    warm_up()


def test_smoothed_result_is_flagged_and_raw_kept() -> None:
    problem = problem_from_scenario(hp.load_scenario(PEER[0]))
    result = plan_path(problem, PlannerParams())
    assert result.smoothed
    assert len(result.raw_path) > 0 and not np.array_equal(result.raw_path, result.path)
