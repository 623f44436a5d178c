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

# Peer c keeps its raw path: no smoothed candidate blends into its full-lock start within
# kappa_max (docs/planner.md).
PEER = data_files("peer", "[bd]_*.yaml", at_least=2)


def _bending_energy(poses: np.ndarray) -> float:
    """Sum of kappa^2 ds, kappa from the heading change between consecutive poses."""
    ds = np.hypot(*np.diff(poses[:, :2], axis=0).T)
    kappa = np.diff(np.unwrap(poses[:, 2])) / ds
    return float((kappa ** 2 * ds).sum())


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
    # Smoother: less bending energy (both paths are spaced alike, 0.125 m).
    assert _bending_energy(smoothed) < 0.9 * _bending_energy(raw.path)


@pytest.fixture(autouse=True, scope="module")
def _warm_kernels() -> None:
    # The first call after a code change compiles the kernels (~10 s): not inside a deadline.
    warm_up()


def test_smoothed_result_is_flagged_and_raw_kept() -> None:
    problem = problem_from_scenario(hp.load_scenario(PEER[0]))
    result = plan_path(problem, PlannerParams())
    assert result.smoothed
    assert len(result.raw_path) > 0 and not np.array_equal(result.raw_path, result.path)
