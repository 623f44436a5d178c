"""The planner's finest search pass for forward-only lane changes, its budget
share, and its parameters."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybrid_planner.geometry import Pose
from hybrid_planner.planning import (
    FailureReason,
    PlannerParams,
    PlanningProblem,
    PlanStatus,
    plan_path,
    warm_up,
)
from hybrid_planner.planning.api import problem_from_scenario
from hybrid_planner.scenario.io import loads_scenario

from .test_planning import assert_valid_path

# Generated semistructured layout s0-0005 (issue 4, round 3), written out so that a change of
# the generator cannot move it: two 2 m lanes, the ego drives south in the western one, a
# small box 9 m ahead in its lane, the goal 5.6 m past the box back in the same lane.
LANE_CHANGE_BACK = """
version: 1
name: lane-change-back
environment: semistructured
bounds: [0, 0, 20, 20]
ego:
  pose: {x: 9.299, y: 18.5, yaw_deg: -90}
  desired_speed: 2.0
  path: [[9.299, 18.5], [9.299, 3.0]]
static_obstacles:
  - {type: box, x: 9.033, y: 9.17, length: 0.998, width: 0.932, yaw_deg: -98.5}
road:
  lane_width: 2.0
  boundaries: [[[8.299, 20], [8.299, 0]], [[12.299, 20], [12.299, 0]]]
"""


@pytest.fixture(autouse=True, scope="module")
def _warm_kernels() -> None:
    warm_up()


def test_lane_change_and_back_ends_inside_the_goal_region() -> None:
    # Regression: back in the 2 m lane the car may point only a few degrees across it (its
    # 2.5 m nose swings out). Round 3's finest pass reached the goal only by the paper's
    # snap, which moved the car sideways into it; no drivable forward motion of the three
    # primitive sets ends exactly there (all three passes exhaust), and the path now ends at
    # the node it reached inside R_Acc / theta_Acc (the 0.5 m pass finds it).
    problem = problem_from_scenario(loads_scenario(LANE_CHANGE_BACK, "lane.yaml"))
    params = PlannerParams()
    exact = plan_path(problem, params.replace(goal_region_end=False))
    assert exact.status is PlanStatus.NO_PATH
    assert exact.reason is FailureReason.SEARCH_EXHAUSTED
    assert [p.level for p in exact.passes] == [0, 1, 2]
    result = plan_path(problem, params)
    assert result.found and result.fallback and result.fallback_pass >= 1
    assert 0 < result.goal_error_m <= params.goal_tolerance_m
    assert (result.directions == 1).all()
    assert_valid_path(problem, result, params.fallback_params(result.fallback_pass),
                      check_curvature=False)


def test_the_finest_pass_keeps_to_its_share() -> None:
    # A goal facing out of a 2.6 m dead-end corridor: a forward-only car cannot turn in it,
    # yet the car fits, so nothing proves NO_PATH before the search. The two coarser passes
    # exhaust; the 0.25 m pass would flood the open 20 m x 20 m around it, and stops at
    # its level's expansion_share of max_expansions: a budget, so TIMEOUT, not NO_PATH.
    walls = (np.array([[12, 11.3], [19.5, 11.3], [19.5, 12.3], [12, 12.3]], float),
             np.array([[12, 7.7], [19.5, 7.7], [19.5, 8.7], [12, 8.7]], float),
             np.array([[19.5, 7.7], [20, 7.7], [20, 12.3], [19.5, 12.3]], float))
    problem = PlanningProblem(start=Pose(2.0, 10.0, 0.0), goal=Pose(16.0, 10.0, math.pi),
                              bounds=(0, 0, 20, 20), obstacles=walls)
    params = PlannerParams(max_expansions=400_000, time_limit_s=30.0)
    two_passes = plan_path(problem, params.replace(fallback_levels=params.fallback_levels[:1]))
    assert two_passes.status is PlanStatus.NO_PATH
    assert two_passes.reason is FailureReason.SEARCH_EXHAUSTED
    result = plan_path(problem, params)
    assert result.status is PlanStatus.TIMEOUT
    assert result.reason is FailureReason.EXPANSION_CAP
    share = math.ceil(params.fallback_levels[1].expansion_share * params.max_expansions)
    assert result.expanded_nodes == two_passes.expanded_nodes + share
    assert [(p.level, p.ended) for p in result.passes] == [
        (0, FailureReason.SEARCH_EXHAUSTED), (1, FailureReason.SEARCH_EXHAUSTED),
        (2, FailureReason.EXPANSION_CAP)]
    assert result.passes[2].expanded == share


def test_search_levels_and_validation() -> None:
    params = PlannerParams()
    levels = params.search_levels()
    assert [(p.cell_size_m, p.step_m, p.n_steer) for p in levels] == [
        (1.0, math.sqrt(2.0) + 0.01, 5), (0.5, 0.75, 9), (0.25, 0.5, 15)]
    assert not any(p.fallback for p in levels[1:])
    assert len(params.replace(fallback_levels=params.fallback_levels[:1]).search_levels()) == 2
    assert params.replace(fallback=False).search_levels() == (params.replace(fallback=False),)
    with pytest.raises(ValueError, match=r"^fallback_passes:"):
        PlannerParams.from_overrides({"fallback_passes": 3})
    with pytest.raises(ValueError, match=r"^fallback2_step_m:"):
        PlannerParams.from_overrides({"fallback2_cell_size_m": 0.4})
    with pytest.raises(ValueError, match=r"^fallback2_n_steer:"):
        PlannerParams.from_overrides({"fallback2_n_steer": 8})
    with pytest.raises(ValueError, match=r"^fallback2_share:"):
        PlannerParams.from_overrides({"fallback2_share": 0.0})
    with pytest.raises(ValueError, match=r"^level:"):
        params.fallback_params(3)
