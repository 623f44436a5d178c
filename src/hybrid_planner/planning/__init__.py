"""Planning stage: the modified Hybrid A* of Nantabut & Abel (section 2.3) and its smoother.

    from hybrid_planner.planning import PlanningProblem, PlannerParams, plan_path
    result = plan_path(PlanningProblem(start, goal, vehicle, bounds, obstacles), PlannerParams())

The names are imported on first use: ``planning.params`` (which the scenario reader needs to
check a file's ``planner:`` section) loads without the compiled search. No module of this
package imports ``hybrid_planner.scenario`` at run time, so the scenario layer may import it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

__all__ = ["FailureReason", "PassRecord", "PlanResult", "PlanStatus", "PlannerParams",
           "PlanningProblem", "SearchLevel", "plan_path", "warm_up"]

_LAZY = {
    "PlannerParams": "params",
    "SearchLevel": "params",
    "FailureReason": "problem",
    "PassRecord": "problem",
    "plan_path": "planner",
    "warm_up": "planner",
    "PlanningProblem": "problem",
    "PlanResult": "problem",
    "PlanStatus": "problem",
}

if TYPE_CHECKING:  # pragma: no cover
    from .params import PlannerParams, SearchLevel
    from .planner import plan_path, warm_up
    from .problem import FailureReason, PassRecord, PlanningProblem, PlanResult, PlanStatus


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
