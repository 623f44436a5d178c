"""Values written once: every consumer derives them from one place, so they cannot drift."""

from __future__ import annotations

import math

import pytest

from hybrid_planner.control import PathTracker, TrackPath
from hybrid_planner.planning import PlannerParams
from hybrid_planner.vehicle import VehicleLimits, VehicleState


def test_planner_steering_limit_is_the_vehicles() -> None:
    assert PlannerParams().max_steer == pytest.approx(VehicleLimits().max_steer)


def test_tracker_steers_within_the_limits_it_is_given() -> None:
    path = TrackPath([[0, 0], [20, 0]])
    far_right = VehicleState(0.0, -8.0, 0.0, 0.0)
    for deg in (20.0, 30.0, 45.0):
        tracker = PathTracker(path, limits=VehicleLimits(max_steer_deg=deg))
        cmd = tracker.command(far_right, 0.05)
        assert cmd.steer_rad == pytest.approx(math.radians(deg))
