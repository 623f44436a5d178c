"""Traffic stage: vehicles that follow their paths and avoid each other, the ego, static
obstacles and road boundaries with B-ORCA (paper section 3.1; see docs/traffic.md).

    from hybrid_planner.traffic import TrafficAgent, TrafficModel, EgoObservation
    model = TrafficModel(agents, static_polygons, boundaries, bounds, TrafficParams())
    controls = model.decide(states, EgoObservation(ego_state, ego_geometry), dt)
    # controls[id] = TrafficControl(accel, steer): feed to vehicle.step
"""

from .agents import (
    EgoObservation,
    Rollout,
    TrafficAgent,
    TrafficControl,
    TrafficDecision,
    TrafficModel,
    TrafficParams,
    model_from_scenario,
    preferred_velocity,
    rollout,
)
from .orca import HAVE_NUMBA, orca_lines, solve_velocities, solve_velocity
from .scenes import circle_swap
from .yielding import YieldParams

__all__ = [
    "HAVE_NUMBA",
    "EgoObservation",
    "Rollout",
    "TrafficAgent",
    "TrafficControl",
    "TrafficDecision",
    "TrafficModel",
    "TrafficParams",
    "YieldParams",
    "circle_swap",
    "model_from_scenario",
    "orca_lines",
    "preferred_velocity",
    "rollout",
    "solve_velocities",
    "solve_velocity",
]
