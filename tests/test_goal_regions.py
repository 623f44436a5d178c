"""``ego.goal_regions``: a goal stated as regions (a CommonRoad goal: the vehicle centre in a
polygon, heading, speed and time intervals). The closed loop ends when the ego meets one, and
stops in it when the region asks for a standstill; without regions nothing changes."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from hybrid_planner.errors import ScenarioError
from hybrid_planner.scenario import GoalRegion
from hybrid_planner.scenario.io import load_scenario, scenario_from_dict, write_scenario
from hybrid_planner.sim.loop import simulate
from hybrid_planner.vehicle import VehicleGeometry

CAR = VehicleGeometry(length=4.0, width=1.8, wheelbase=2.5, rear_overhang=0.8)  # centre 1.2 m


def _box(cx: float, cy: float, half_x: float, half_y: float) -> list[list[float]]:
    return [[cx - half_x, cy - half_y], [cx + half_x, cy - half_y], [cx + half_x, cy + half_y],
            [cx - half_x, cy + half_y]]


def test_the_centre_of_the_footprint_must_be_inside_not_the_rear_axle() -> None:
    g = GoalRegion(np.array(_box(11.2, 0.0, 0.1, 0.1)))
    assert g.holds(0.0, 10.0, 0.0, 0.0, 0.0, CAR)  # rear axle 10 -> centre 11.2
    assert not g.holds(0.0, 11.2, 0.0, 0.0, 0.0, CAR)
    # facing the other way, the centre lies 1.2 m behind... ahead of the axle towards -x
    assert GoalRegion(np.array(_box(8.8, 0.0, 0.1, 0.1))).holds(0.0, 10.0, 0.0, math.pi, 0.0,
                                                                 CAR)


def test_heading_interval_across_pi_speed_sign_time_and_check_steps() -> None:
    poly = np.array(_box(0.0, 0.0, 50.0, 50.0))
    across = GoalRegion(poly, yaw=(math.pi - 0.01, math.pi + 0.01))
    assert across.holds(0.0, 0.0, 0.0, -math.pi + 0.005, 0.0, CAR)  # wrapped
    assert across.holds(0.0, 0.0, 0.0, math.pi - 0.005, 0.0, CAR)
    assert not across.holds(0.0, 0.0, 0.0, math.pi - 0.02, 0.0, CAR)
    standstill = GoalRegion(poly, speed=(0.0, 0.0))
    assert standstill.holds(0.0, 0.0, 0.0, 0.0, 0.0, CAR)
    assert not standstill.holds(0.0, 0.0, 0.0, 0.0, -0.01, CAR)  # reversing is negative
    window = GoalRegion(poly, time_s=(3.0, 3.1), check_every_s=0.1)
    assert window.holds(3.0, 0.0, 0.0, 0.0, 5.0, CAR) and window.holds(3.1, 0, 0, 0, 5.0, CAR)
    assert not window.holds(2.9, 0.0, 0.0, 0.0, 5.0, CAR)
    assert not window.holds(3.05, 0.0, 0.0, 0.0, 5.0, CAR)  # between the checked steps


def _doc(regions: list[dict[str, Any]] | None, duration: float = 20.0) -> dict[str, Any]:
    ego: dict[str, Any] = {"pose": {"x": 2.0, "y": 10.0, "yaw_deg": 0.0}, "speed": 0.0,
                           "desired_speed": 2.0, "path": [[2, 10], [30, 10]],
                           "goal": {"x": 22.0, "y": 10.0, "yaw_deg": 0.0},
                           "vehicle": {"length": 4.0, "width": 1.8, "wheelbase": 2.5,
                                       "rear_overhang": 0.8}}
    if regions is not None:
        ego["goal_regions"] = regions
    return {"version": 1, "name": "region", "environment": "unstructured",
            "bounds": [0, 0, 40, 20], "duration_s": duration, "dt_s": 0.05, "ego": ego}


STANDSTILL = {"polygon": _box(23.2, 10.0, 3.0, 0.3), "yaw_deg": [-1.0, 1.0],
              "speed": [0.0, 0.0], "check_every_s": 0.1}


def test_goal_regions_round_trip_and_bad_values_name_the_field(tmp_path: Path) -> None:
    s = scenario_from_dict(_doc([STANDSTILL, {"polygon": _box(5, 5, 1, 1), "time_s": [1, 2]}]),
                           "x")
    assert len(s.ego.goal_regions) == 2 and s.ego.goal_regions[0].speed == (0.0, 0.0)
    write_scenario(s, tmp_path / "s.yaml")
    again = load_scenario(tmp_path / "s.yaml")
    assert again == s and again.to_dict() == s.to_dict()
    assert "goal_regions" not in scenario_from_dict(_doc(None), "x").to_dict()["ego"]
    for bad, field in (({"polygon": [[0, 0], [1, 0]]}, r"goal_regions\[0\]\.polygon"),
                       ({"polygon": _box(5, 5, 1, 1), "speed": [1, 0]},
                        r"goal_regions\[0\]\.speed"),
                       ({"polygon": _box(5, 5, 1, 1), "yaw_deg": 3},
                        r"goal_regions\[0\]\.yaw_deg"),
                       ({"polygon": _box(5, 5, 1, 1), "check_every_s": 0},
                        r"goal_regions\[0\]\.check_every_s"),
                       ({"polygon": _box(5, 5, 1, 1), "colour": 1}, r"goal_regions\[0\]\.colour")):
        with pytest.raises(ScenarioError, match=field):
            scenario_from_dict(_doc([bad]), "x")


def _final(regions: list[dict[str, Any]] | None, duration: float = 20.0) -> Any:
    s = scenario_from_dict(_doc(regions, duration), "x")
    r = simulate(s, seed=0)
    return s, r, next(a for a in r.agents if a.id == "ego").states


def test_a_standstill_region_is_met_standing_inside_it() -> None:
    s, r, states = _final([STANDSTILL])
    assert r.outcome == "reached_goal" and r.collision is None
    t, x, y, yaw, v = states[-1][:5]
    assert v == 0.0  # exactly standing, as a CommonRoad standstill goal asks
    assert abs(math.remainder(yaw, 2 * math.pi)) <= math.radians(1.0)
    c = s.ego.vehicle.center_offset
    assert Polygon(STANDSTILL["polygon"]).contains(Point(x + c * math.cos(yaw),
                                                         y + c * math.sin(yaw)))
    assert abs(t / 0.1 - round(t / 0.1)) < 1e-6  # at a checked step
    # the pose tolerance alone (0.5 m, 20 deg) ends the drive earlier, still moving
    _, old, old_states = _final(None)
    assert old.outcome == "reached_goal" and old_states[-1][4] > 0.05


def test_a_region_is_reached_only_inside_its_time_window() -> None:
    late = dict(STANDSTILL, time_s=[16.0, 16.5])
    _, r, states = _final([late])
    assert r.outcome == "reached_goal"
    assert 16.0 - 1e-9 <= r.sim_time_s <= 16.5 + 1e-9
    # it arrived early and stood (at the goal pose) until the window opened
    assert np.all(np.abs(states[states[:, 0] > 14.0][:, 4]) < 1e-9)
    _, never, _ = _final([dict(STANDSTILL, time_s=[30.0, 31.0])], duration=25.0)
    assert never.outcome == "timeout"
