"""The planner's finer fallback pass, the car-centre passage proof, and the
compiled kernels against their reference implementations."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hybrid_planner as hp
from hybrid_planner.geometry import Pose, points_in_polygon
from hybrid_planner.planning import (
    FailureReason,
    PlannerParams,
    PlanningProblem,
    PlanStatus,
    SearchLevel,
    _field,
    _search_kernel,
    plan_path,
    warm_up,
)
from hybrid_planner.planning.api import problem_from_scenario
from hybrid_planner.planning.dubins import dubins_length
from hybrid_planner.planning.reeds_shepp import reeds_shepp_length
from hybrid_planner.planning.smoothing import _cost_and_gradient

from ._paths import EXAMPLES, data_file
from .test_planning import assert_valid_path

LANE = next(p for p in EXAMPLES if p.stem == "lane_obstacle")


@pytest.fixture(autouse=True, scope="module")
def _warm_kernels() -> None:
    warm_up()


def test_lane_change_in_a_4m_road_needs_the_fallback() -> None:
    # Regression (issue 4, round 2): 2 m lanes, a box in the ego lane. The paper's primitives
    # turn 40 deg per 1.42 m arc and exhaust after a few expansions; the finer pass succeeds.
    problem = problem_from_scenario(hp.load_scenario(LANE))
    coarse = plan_path(problem, PlannerParams(fallback=False))
    assert coarse.status is PlanStatus.NO_PATH
    params = PlannerParams()
    result = plan_path(problem, params)
    assert result.found and result.fallback
    assert (result.directions == 1).all()
    assert "search_first_pass_s" in result.timings
    assert_valid_path(problem, result, params.fallback_params(), check_curvature=False)


def test_tpcap_case20_is_solved_by_the_fallback() -> None:
    # Regression: the start lies in a narrow pocket; every coarse successor collides.
    from hybrid_planner.convert.tpcap import convert_tpcap

    scenario = convert_tpcap(data_file("tpcap", "Case20.csv"))
    params = {"safety_margin_m": 0.1, "time_limit_s": 10.0, "max_expansions": 400_000}
    result = hp.plan(scenario, **params)
    assert result.found and result.fallback
    assert math.hypot(result.path[-1, 0] - scenario.ego.goal.x,
                      result.path[-1, 1] - scenario.ego.goal.y) < 1e-6


def _wall_with_gap(gap_m: float, centre_y: float = 10.0) -> PlanningProblem:
    # A wall across x = 9..10 with one gap of gap_m centred on centre_y.
    low = np.array([[9, 0], [10, 0], [10, centre_y - gap_m / 2], [9, centre_y - gap_m / 2]],
                   float)
    high = np.array([[9, centre_y + gap_m / 2], [10, centre_y + gap_m / 2], [10, 20],
                     [9, 20]], float)
    return PlanningProblem(start=Pose(2.0, 10.0, 0.0), goal=Pose(16.0, 10.0, 0.0),
                           bounds=(0, 0, 20, 20), obstacles=(low, high))


def test_gap_narrower_than_the_car_is_no_path_without_search() -> None:
    # The 1.5 m car cannot pass a 1.3 m gap; the rear-axle grid alone would let it through.
    result = plan_path(_wall_with_gap(1.3))
    assert result.status is PlanStatus.NO_PATH
    assert result.reason is FailureReason.PASSAGE_PROOF
    assert result.expanded_nodes == 0 and result.passes == ()


def test_gap_barely_wider_than_the_car_gets_the_narrow_budget() -> None:
    # 1.95 m, 4 m off the straight line: the car and its margins fit, but only entering the
    # gap straight; the finer pass gets narrow_gap_share of the budget, not all that is left.
    params = PlannerParams()
    result = plan_path(_wall_with_gap(1.95, centre_y=14.0), params)
    # A budget, not a proof: TIMEOUT with the narrow-gap reason.
    assert result.status is PlanStatus.TIMEOUT
    assert result.reason is FailureReason.NARROW_GAP_BUDGET
    assert result.to_dict()["reason"] == "narrow_gap_budget"
    assert result.expanded_nodes <= math.ceil(params.fallback_share * params.max_expansions) \
        + math.ceil(params.narrow_gap_share * params.max_expansions)


def test_straight_through_a_narrow_gap_is_found() -> None:
    params = PlannerParams()
    problem = _wall_with_gap(1.95)
    result = plan_path(problem, params)
    assert result.found
    assert_valid_path(problem, result, params)


def test_offset_gap_is_found_by_the_fallback_and_valid() -> None:
    params = PlannerParams()
    problem = _wall_with_gap(2.1, centre_y=14.0)
    result = plan_path(problem, params)
    assert result.found and result.fallback
    assert_valid_path(problem, result, params.fallback_params())


def test_fallback_params_and_validation() -> None:
    fine = PlannerParams().fallback_params()
    assert (fine.cell_size_m, fine.step_m, fine.n_steer, fine.fallback) == (0.5, 0.75, 9, False)
    with pytest.raises(ValueError, match=r"^fallback_step_m:"):
        PlannerParams.from_overrides({"fallback_cell_size_m": 0.6})
    with pytest.raises(ValueError, match=r"^fallback_share:"):
        PlannerParams.from_overrides({"fallback_share": 1.0})
    with pytest.raises(ValueError, match=r"^fallback_n_steer:"):
        PlannerParams.from_overrides({"fallback_n_steer": 4})
    with pytest.raises(ValueError, match=r"^step_m:"):
        SearchLevel(cell_size_m=0.6, step_m=0.75, n_steer=9)
    with pytest.raises(ValueError, match=r"^fallback_levels\[1\]\.n_steer:"):
        PlannerParams.from_overrides({"fallback_levels": [
            {"cell_size_m": 0.5, "step_m": 0.75, "n_steer": 9},
            {"cell_size_m": 0.25, "step_m": 0.5, "n_steer": 14}]})
    with pytest.raises(ValueError, match=r"^fallback_levels\[0\]\.share:"):
        PlannerParams.from_overrides({"fallback_levels": [{"cell_size_m": 0.5, "step_m": 0.75,
                                                           "n_steer": 9, "share": 0.5}]})


def test_legacy_fallback_keys_map_onto_the_levels() -> None:
    # Scenario files of earlier releases name the levels by flat keys; they still load and
    # mean the same search.
    old = PlannerParams.from_overrides({"fallback_cell_size_m": 0.4, "fallback_step_m": 0.6,
                                        "fallback2_share": 0.1, "fallback_passes": 2})
    assert old.fallback_levels == (SearchLevel(0.4, 0.6, 9),
                                   SearchLevel(0.25, 0.5, 15, expansion_share=0.1))
    assert PlannerParams.from_overrides({"fallback_passes": 1}).fallback_levels == (
        PlannerParams().fallback_levels[0],)
    new = PlannerParams.from_overrides({"fallback_levels": [
        {"cell_size_m": 0.4, "step_m": 0.6, "n_steer": 9},
        {"cell_size_m": 0.25, "step_m": 0.5, "n_steer": 15, "expansion_share": 0.1}]})
    assert new == old
    with pytest.raises(ValueError, match=r"^fallback_passes:"):
        PlannerParams.from_overrides({"fallback_passes": 3})


# --- compiled kernels against the reference implementations ---

_pose = st.tuples(st.floats(-10, 10), st.floats(-10, 10), st.floats(-7, 7))


@settings(max_examples=300, deadline=None)
@given(_pose, _pose, st.floats(0.5, 4.0))
def test_compiled_curve_lengths_match(a, b, radius) -> None:
    assert _search_kernel.dubins_length(*a, *b, radius) == pytest.approx(
        dubins_length(a, b, radius), abs=1e-9)
    assert _search_kernel.reeds_shepp_length(*a, *b, radius) == pytest.approx(
        reeds_shepp_length(a, b, radius), abs=1e-9)


@settings(max_examples=100, deadline=None)
@given(_pose, _pose)
def test_compiled_dubins_word_is_the_python_curve(a, b) -> None:
    from hybrid_planner.planning.dubins import dubins_path

    w = _search_kernel.dubins_word(*a, *b, 2.0)
    curve = dubins_path(a, b, 2.0)
    assert [s for s, _ in curve.segments] == [int(v) for v in w[:3]]
    assert [length for _, length in curve.segments] == pytest.approx(list(w[3:]), abs=1e-9)


@settings(max_examples=300, deadline=None)
@given(_pose, _pose, st.floats(0.5, 4.0))
def test_compiled_reeds_shepp_word_reaches_the_goal_at_the_shortest_length(a, b, radius
                                                                            ) -> None:
    # The analytic shot with reverse is built from the compiled word: it must drive from a
    # exactly to b (sampled by the Python curve code) and be as short as the Python curve.
    from hybrid_planner.planning.curves import CurvePath

    word = np.zeros((5, 2))
    n = _search_kernel.reeds_shepp_word(*a, *b, radius, word)
    assert 0 <= n <= 5  # 0: a and b are the same pose
    curve = CurvePath(tuple((int(word[i, 0]), float(word[i, 1])) for i in range(n)), radius)
    assert curve.length == pytest.approx(reeds_shepp_length(a, b, radius), abs=1e-9)
    end = curve.sample(a, 0.25)[0][-1]
    assert math.hypot(end[0] - b[0], end[1] - b[1]) < 1e-6
    assert abs(math.remainder(end[2] - b[2], math.tau)) < 1e-6


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(st.floats(0.5, 9.5), st.floats(0.5, 9.5)), min_size=3, max_size=8))
def test_polygon_fill_matches_points_in_polygon(vertices) -> None:
    poly = np.array(vertices, float)
    # A 10 m x 10 m grid of 0.1 m cells whose bounds hold every cell centre: only the
    # polygon's interior is marked (the holonomic Dijkstra: tests/test_setup_fields.py).
    fcfg = np.zeros(_field.F_SIZE)
    fcfg[_field.F_RES], fcfg[_field.F_NX], fcfg[_field.F_NY] = 0.1, 100, 100
    fcfg[_field.F_X0:_field.F_Y1 + 1] = (0.0, 0.0, 10.0, 10.0)
    empty = np.zeros(0, dtype=np.int64)
    occ = _field._rasterise(fcfg, poly, np.array([0, len(poly)]), np.zeros((0, 2, 2)),
                            np.zeros((0, 2)), np.array([0]), empty, empty, 0, 0, 100, 100)
    centres = (np.stack(np.meshgrid(np.arange(100), np.arange(100)), axis=-1) + 0.5) * 0.1
    ref = points_in_polygon(centres.reshape(-1, 2), poly).reshape(100, 100)
    assert np.array_equal(occ, ref)


def test_smoother_gradient_is_the_derivative() -> None:
    rng = np.random.default_rng(1)
    rho, d_obs = rng.random((30, 30)), 2.0 * rng.random((30, 30))
    grid = np.array([0.0, 0.0, 0.25])
    w = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 0.2])  # kappa target low: the term is active
    pts = np.cumsum(rng.random((12, 2)) * 0.4, axis=0) + 0.5
    grad = np.zeros_like(pts)
    f0 = _cost_and_gradient(pts, grad, rho, d_obs, np.empty((1, 1)), grid, w)
    eps = 1e-7
    for i in range(2, 10):
        for j in range(2):
            q = pts.copy()
            q[i, j] += eps
            numeric = (_cost_and_gradient(q, np.zeros_like(q), rho, d_obs, np.empty((1, 1)),
                                           grid, w) - f0) / eps
            assert numeric == pytest.approx(grad[i, j], rel=1e-4, abs=1e-3)
    assert not grad[:2].any() and not grad[-2:].any()  # the ends stay fixed
