"""Planning stage: the modified Hybrid A* of Nantabut & Abel (section 2.3) and its smoother.

    from hybrid_planner.planning import PlanningProblem, PlannerParams, plan_path
    result = plan_path(PlanningProblem(start, goal, vehicle, bounds, obstacles), PlannerParams())
"""

from .params import PlannerParams, SearchLevel
from .planner import plan_path, warm_up
from .problem import FailureReason, PassRecord, PlanningProblem, PlanResult, PlanStatus

__all__ = ["FailureReason", "PassRecord", "PlanResult", "PlanStatus", "PlannerParams",
           "PlanningProblem", "SearchLevel", "plan_path", "warm_up"]
