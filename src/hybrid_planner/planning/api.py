"""``plan(scenario)``: the one-shot plan of ``hybrid-planner plan`` and ``hp.plan``."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .params import PlannerParams
from .planner import plan_path
from .problem import PlanningProblem, PlanResult

if TYPE_CHECKING:  # pragma: no cover (planning never imports the scenario layer)
    from ..scenario.model import Scenario


def problem_from_scenario(scenario: Scenario) -> PlanningProblem:
    """From the ego pose to the ego goal, every static obstacle, road boundary and the bounds
    known (no sensor, no traffic)."""
    return PlanningProblem(
        start=scenario.ego.pose,
        goal=scenario.ego.goal,
        vehicle=scenario.ego.vehicle,
        bounds=scenario.bounds,
        obstacles=tuple(scenario.obstacle_polygons),
        boundaries=tuple(scenario.road_boundaries),
    )


def params_for(scenario: Scenario, weight: float | None = None, reverse: bool | None = None,
               **overrides: Any) -> PlannerParams:
    """The scenario's ``planner:`` overrides, then the keyword ones (``ValueError('KEY: ...')``
    for a bad value)."""
    merged = dict(scenario.planner_overrides)
    if weight is not None:
        merged["weight"] = weight
    if reverse is not None:
        merged["reverse"] = reverse
    merged.update(overrides)
    return PlannerParams.from_overrides(merged)


def plan(scenario: Scenario, weight: float | None = None, reverse: bool | None = None,
         **overrides: Any) -> PlanResult:
    """One-shot plan for ``scenario``; ``result.to_dict()`` is the ``plan --json`` object."""
    return plan_path(problem_from_scenario(scenario), params_for(scenario, weight, reverse,
                                                                 **overrides))
