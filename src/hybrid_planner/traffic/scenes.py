"""Traffic-only test scenes: vehicles that swap sides of a circle through its middle.

The classic stress test of reciprocal collision avoidance (van den Berg et al. 2011): ``n``
vehicles evenly spread on a circle, each heading for the opposite point, so that all of them
meet in the middle at once. Used by the tests and ``benchmarks/traffic.py``.
"""

from __future__ import annotations

import math

import numpy as np

from ..vehicle import VehicleGeometry, VehicleState
from .agents import TrafficAgent


def circle_swap(
    count: int,
    radius_m: float = 7.0,
    centre: tuple[float, float] = (10.0, 10.0),
    speed_mps: float = 1.5,
    rotation_rad: float = 0.0,
    rng: np.random.Generator | None = None,
    angle_jitter_rad: float = 0.05,
    goal_jitter_m: float = 0.3,
    geometry: VehicleGeometry | None = None,
) -> list[TrafficAgent]:
    """``count`` vehicles ``v0``, ``v1``, ... standing on a circle, each with a straight path
    from its footprint centre to the opposite point at ``speed_mps``.

    With ``rng`` the positions on the circle are perturbed by ``angle_jitter_rad`` (normal,
    one sigma) and the goals by ``goal_jitter_m``; without it the scene is exactly symmetric.
    """
    if count < 1:
        raise ValueError("count must be >= 1")
    if not (math.isfinite(radius_m) and radius_m > 0):
        raise ValueError("radius_m must be > 0")
    geom = geometry if geometry is not None else VehicleGeometry()
    c = np.asarray(centre, dtype=float)
    agents = []
    for k in range(count):
        ang = rotation_rad + 2.0 * math.pi * k / count
        if rng is not None:
            ang += float(rng.normal(0.0, angle_jitter_rad))
        radial = np.array([math.cos(ang), math.sin(ang)])
        start = c + radius_m * radial
        goal = c - radius_m * radial
        if rng is not None:
            goal = goal + rng.normal(0.0, goal_jitter_m, 2)
        yaw = math.atan2(goal[1] - start[1], goal[0] - start[0])
        rear = start - geom.center_offset * np.array([math.cos(yaw), math.sin(yaw)])
        agents.append(TrafficAgent(f"v{k}", VehicleState(float(rear[0]), float(rear[1]), yaw,
                                                         0.0),
                                   geom, np.stack([start, goal]), speed_mps))
    return agents
