"""A goal region whose time window needs more speed than the paper's 10 m LiDAR allows
(DEU_Muc: 81 m ahead by 5.0 s, from 14 m/s): the converted scene states a longer sensor, the
ego never outdrives it, and the drive meets the goal with a solution the checker accepts."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point, Polygon

from hybrid_planner.scenario.model import BoxObstacle
from hybrid_planner.sim.danger import DangerParams

from ._paths import DATA

pytest.importorskip("commonroad")

from hybrid_planner.convert.commonroad import (
    COMMONROAD_EGO,
    CommonRoadParams,
    _ease,
    _loop_stop_speed,
    _sensor_for,
    convert_commonroad,
)

MUC = DATA / "commonroad" / "DEU_Muc-4_2_T-1.xml"
FOGGIA = DATA / "commonroad" / "ITA_Foggia-6_1_T-1.xml"


def _curvature(p: np.ndarray) -> np.ndarray:
    d = np.diff(p, axis=0)
    seg = np.hypot(d[:, 0], d[:, 1])
    turn = np.angle(np.exp(1j * np.diff(np.arctan2(d[:, 1], d[:, 0]))))
    return np.asarray(turn / (0.5 * (seg[1:] + seg[:-1])))


@settings(max_examples=60, deadline=None)
@given(st.floats(0.5, 25.0))
def test_the_stated_sensor_is_the_shortest_that_stops_the_ego(v: float) -> None:
    r = _sensor_for(COMMONROAD_EGO, v, 1000.0)
    assert _loop_stop_speed(COMMONROAD_EGO, r) >= v - 1e-9  # it stops from v within it
    assert _loop_stop_speed(COMMONROAD_EGO, r - 1.0) < v  # one metre less would not
    # the loop's own rule, by hand: reach = range - front of the car from the rear axle
    reach = r - (COMMONROAD_EGO.length - COMMONROAD_EGO.rear_overhang)
    d = DangerParams()
    assert v * d.reaction_s + v * v / (2 * d.braking_mps2) <= reach - d.stop_buffer_m + 1e-9
    assert _sensor_for(COMMONROAD_EGO, v, 20.0) <= 20.0


def test_easing_keeps_the_ends_and_straight_lines_and_smooths_a_jog() -> None:
    x = np.arange(0.0, 200.0, 0.25)
    straight = np.column_stack([x, 0.5 * x])
    eased = _ease(straight, 9.0)
    assert np.allclose(eased[0], straight[0]) and np.allclose(eased[-1], straight[-1], atol=0.3)
    assert max(LineString(straight).distance(Point(q)) for q in eased) < 1e-9
    # a 1 m sideways step over 4 m (Muc's route planner lane change)
    jog = np.column_stack([x, np.clip((x - 100.0) / 4.0, 0.0, 1.0)])
    assert np.abs(_curvature(jog)).max() > 0.2
    smooth = _ease(jog, 9.0)
    assert np.abs(_curvature(smooth)).max() < 1.5 / 17.0**2  # 1.5 m/s^2 at 17 m/s
    assert max(LineString(jog).distance(Point(q)) for q in smooth) < 0.55


def test_a_time_window_beyond_the_10_m_sensor_states_a_longer_one() -> None:
    imp = convert_commonroad(MUC)
    s = imp.scenario
    v = s.ego.desired_speed
    # the goal needs 1.2 x 81 m / 5 s = 20 m/s: the shortest sensor from which the loop stops
    # the ego from it (75 m, under the 100 m at most), and that speed
    assert s.sensor.range_m == _sensor_for(COMMONROAD_EGO, 20.0, 100.0) == 75.0
    assert _loop_stop_speed(COMMONROAD_EGO, 75.0) >= v
    assert 19.9 < v <= 20.05
    assert any(n.startswith("sensor: range 75 m instead of 10") for n in imp.notes)
    assert any(n.startswith("reference path: the route eased") for n in imp.notes)
    # the eased path bends no sharper than 1.5 m/s^2 at that speed over the first 100 m,
    # where the route planner's lane change bent at 0.24 1/m (slowing the ego to 2 m/s)
    p = np.asarray(s.ego.path)
    s_along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
    window = (s_along[1:-1] > 10.0) & (s_along[1:-1] < 150.0)
    assert np.abs(_curvature(p))[window].max() < 1.5 / 15.0**2
    # a scene whose goal the 10 m sensor serves (and without a recorded follower) keeps it,
    # and its route
    other = convert_commonroad(FOGGIA)
    assert other.scenario.sensor.range_m == 10.0
    assert not any(n.startswith(("sensor:", "reference path: the route eased"))
                   for n in other.notes)
    # no raise at all when none is allowed
    kept = convert_commonroad(MUC, None, CommonRoadParams(max_sensor_range_m=10.0)).scenario
    assert kept.sensor.range_m == 10.0 and kept.ego.desired_speed < 7.0


@pytest.mark.slow
def test_the_fast_drive_meets_the_goal_and_the_checker_accepts_it(tmp_path: Path) -> None:
    pytest.importorskip("commonroad_dc")
    from hybrid_planner.convert.commonroad_solution import check_solution, write_solution
    from hybrid_planner.sim.loop import simulate

    s = convert_commonroad(MUC).scenario
    r = simulate(s, seed=0)
    assert r.outcome == "reached_goal" and r.collision is None
    ego = next(a for a in r.agents if a.id == "ego")
    assert ego.states[-1, 0] == pytest.approx(5.0, abs=0.051)  # the window: time step 50
    assert ego.states[:, 4].max() > 16.0  # faster than the 10 m/s default limit
    # never faster than it stops within its sensor (the loop's rule, from the rear axle)
    assert ego.states[:, 4].max() <= _loop_stop_speed(COMMONROAD_EGO, s.sensor.range_m) + 0.05
    # the recorded cars, re-checked with shapely footprints at every state
    for agent in r.agents:
        if agent.id == "ego":
            continue
        for row in agent.states:
            k = int(np.argmin(np.abs(ego.states[:, 0] - row[0])))
            if abs(ego.states[k, 0] - row[0]) > 1e-6:
                continue
            ex, ey, eyaw = ego.states[k, 1:4]
            mine = Polygon(s.ego.vehicle.corners(ex, ey, eyaw))
            c, sn = math.cos(row[3]), math.sin(row[3])
            back, front = -agent.rear_overhang, agent.length - agent.rear_overhang
            hw = 0.5 * agent.width
            theirs = Polygon([(row[1] + c * a - sn * b, row[2] + sn * a + c * b)
                              for a, b in ((front, hw), (back, hw), (back, -hw), (front, -hw))])
            assert not mine.intersects(theirs)
    w = write_solution(MUC, 1, ego.states, tmp_path / "muc.xml")
    v = check_solution(MUC, tmp_path / "muc.xml")
    assert v.valid, v.reason
    assert w.states == 51


@pytest.mark.slow
def test_a_standing_obstacle_far_ahead_slows_the_fast_ego_in_time() -> None:
    """With the 75 m sensor the ego drives at up to 20 m/s: a box on its path 70 m ahead
    (braking from 20 m/s at the car's 4 m/s^2 takes 50 m) must never be closer than the ego
    can still stop from, and is passed without contact."""
    from hybrid_planner.sim.loop import simulate

    s = convert_commonroad(MUC).scenario
    line = LineString(np.asarray(s.ego.path))
    q0, q1 = line.interpolate(70.0), line.interpolate(70.5)
    box = BoxObstacle(q0.x, q0.y, 4.5, 1.8, math.atan2(q1.y - q0.y, q1.x - q0.x))
    s = replace(s, vehicles=(), static_obstacles=(box,), duration_s=20.0)
    r = simulate(s, seed=0)
    assert r.collision is None
    ego = next(a for a in r.agents if a.id == "ego")
    assert ego.states[:, 4].max() > 15.0
    target = Polygon(box.polygon)
    passed = False
    for _, x, y, yaw, v in ego.states:
        fp = Polygon(s.ego.vehicle.corners(x, y, yaw))
        gap = fp.distance(target)  # shapely footprints, independent of the loop
        assert gap > 0.1
        passed |= line.project(Point(x, y)) > 75.0
        if not passed and line.distance(Point(x, y)) < 0.1:  # on its lane, behind the box
            assert v * v / (2.0 * 4.0) < gap  # it could always still stop short of the box
    assert passed  # and then went round it
