"""Recorded traffic does not slow for the ego (CommonRoad's replay): a converted scene with a
recorded vehicle close behind the ego lets the ego keep up (a longer stated sensor, from which
the loop's own stopping rule stops it from that speed), and the drives of the data files are
collision-free in the converter's default mode (recorded; reactive for an interactive scenario,
whose vehicles have only initial states). Every drive is re-checked with
shapely footprints of the result's states, not with the loop's contact test."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("commonroad")
pytest.importorskip("commonroad_route_planner")

from hybrid_planner.convert.commonroad import (
    COMMONROAD_EGO,
    CommonRoadParams,
    _loop_stop_speed,
    _sensor_for,
    convert_commonroad,
    planning_problem_ids,
    read_commonroad,
)
from hybrid_planner.scenario.model import MAX_SPEED_MPS
from hybrid_planner.sim.loop import simulate

from .test_commonroad_closed_loop import recheck

CR = Path(__file__).resolve().parents[1] / "benchmarks" / "data" / "commonroad"
HENNIGSDORF = CR / "DEU_Hennigsdorf-5_2_T-1.xml"
TUTORIAL = CR / "ZAM_Tutorial-1_1_T-1.xml"


def _fastest_follower(path: Path) -> tuple[int, float]:
    """From the raw file: the recorded vehicles whose centre is at most 30 m behind the ego's
    centre along its heading, at most 1.5 lane widths beside it and heading within 30 deg of
    it at the initial time step, with the fastest speed each reaches over the first 3 s (by
    finite differences of the recorded positions)."""
    cr, problems = read_commonroad(path)
    init = problems.planning_problem_dict[min(problems.planning_problem_dict)].initial_state
    x0, y0 = (float(v) for v in init.position)
    h = float(init.orientation)
    t0 = int(init.time_step)
    widths = [float(np.mean(np.hypot(*(lt.left_vertices - lt.right_vertices).T)))
              for lt in cr.lanelet_network.lanelets]
    lateral = 1.5 * float(np.median(widths))
    best: tuple[int, float] = (-1, 0.0)
    for ob in cr.dynamic_obstacles:
        states = [ob.initial_state, *ob.prediction.trajectory.state_list]
        rows = np.array([[s.time_step, *s.position] for s in states
                         if t0 <= s.time_step <= t0 + round(3.0 / cr.dt)], dtype=float)
        first = next(s for s in states if s.time_step == t0) if len(rows) else None
        if first is None or len(rows) < 2:
            continue
        dx, dy = rows[0, 1] - x0, rows[0, 2] - y0
        lon = dx * math.cos(h) + dy * math.sin(h)
        lat = -dx * math.sin(h) + dy * math.cos(h)
        turn = abs(math.remainder(float(first.orientation) - h, math.tau))
        if -30.0 <= lon < 0.0 and abs(lat) <= lateral and turn <= math.radians(30.0):
            v = float(np.max(np.hypot(*np.diff(rows[:, 1:], axis=0).T)
                             / (np.diff(rows[:, 0]) * cr.dt)))
            if v > best[1]:
                best = (int(ob.obstacle_id), v)
    return best


def test_a_recorded_follower_makes_the_ego_keep_up_with_a_longer_sensor() -> None:
    imp = convert_commonroad(HENNIGSDORF)
    s = imp.scenario
    fid, fv = _fastest_follower(HENNIGSDORF)
    assert fid == 337 and fv > 15.0  # 12 m/s at the start, 7.5 m behind, speeding up
    keep = min(max(s.ego.speed, fv), MAX_SPEED_MPS)
    # the shortest sensor from which the loop stops the ego from that speed, and the speed the
    # loop allows with it
    assert s.sensor.range_m == _sensor_for(COMMONROAD_EGO, round(fv, 2), 100.0)
    assert s.ego.desired_speed == pytest.approx(
        min(keep, _loop_stop_speed(COMMONROAD_EGO, s.sensor.range_m)), abs=0.01)
    assert s.ego.desired_speed > s.ego.speed  # faster than its own start speed (10.5 m/s)
    assert any(n.startswith(f"sensor: range {s.sensor.range_m:g} m instead of 10: recorded "
                            "vehicle 337 follows the ego") for n in imp.notes)
    # off: the paper's sensor and its cap, as before
    off = convert_commonroad(HENNIGSDORF, None, CommonRoadParams(keep_up=False)).scenario
    assert off.sensor.range_m == 10.0 and off.ego.desired_speed < 6.6


def test_a_scene_without_a_follower_keeps_the_paper_sensor() -> None:
    f = CR / "ITA_Foggia-6_1_T-1.xml"
    assert _fastest_follower(f)[0] == -1
    imp = convert_commonroad(f)
    assert imp.scenario.sensor.range_m == 10.0
    assert imp.scenario.ego.desired_speed < 6.6
    assert not any("follows the ego" in n for n in imp.notes)


def test_a_wide_orientation_interval_takes_the_lane_heading() -> None:
    """ZAM_Tutorial: the goal's orientation interval is [-1.049, 0.951] rad on a straight lane
    heading 0: the goal heading is the lane's (0), not the interval's middle (-0.049), which
    bent the path's end and slowed the fast ego from far ahead."""
    imp = convert_commonroad(TUTORIAL)
    g = imp.scenario.ego.goal
    assert abs(g.yaw) < 1e-6
    region = imp.scenario.ego.goal_regions[0]
    assert region.yaw is not None and region.yaw[0] < g.yaw < region.yaw[1]
    assert any(n.startswith("goal: heading 0.0 deg, the lane's") for n in imp.notes)


def test_a_parked_car_beside_the_route_keeps_the_goal_on_the_route() -> None:
    """ZAM_Tutorial-1_2 is 1_1 with a parked car in the next lane: the goal is placed on the
    route as in 1_1 (before: at the centroid of the lane-long region, 98 m instead of 196 m
    along, which the fast ego had to brake for)."""
    a = convert_commonroad(TUTORIAL).scenario.ego.goal
    b_imp = convert_commonroad(CR / "ZAM_Tutorial-1_2_T-1.xml")
    b = b_imp.scenario.ego.goal
    assert len(b_imp.scenario.static_obstacles) == 1
    assert (b.x, b.y, b.yaw) == pytest.approx((a.x, a.y, a.yaw), abs=1e-6)


def _drive(path: Path, pid: int) -> tuple[str, float]:
    s = convert_commonroad(path, pid).scenario
    r = simulate(s, seed=0)
    return r.outcome, recheck(s, r)


@pytest.mark.parametrize("name", ["DEU_Hennigsdorf-5_2_T-1", "ZAM_Tutorial-1_1_T-1"])
def test_rear_ended_before_now_keeps_up(name: str) -> None:
    """Regressions: the ego slowed to its 10 m sensor's 6.5 m/s and a recorded follower drove
    into it (Hennigsdorf at 0.85 s, the tutorial at 1.45 s). Keeping up, it reaches its goal
    and no footprint ever touches another's."""
    outcome, least = _drive(CR / f"{name}.xml", planning_problem_ids(CR / f"{name}.xml")[0])
    assert outcome == "reached_goal"
    assert least > 0.0


def test_backnang_looks_along_the_junction_while_it_keeps_up() -> None:
    """Regression (DEU_Backnang-9_1_T-1, recorded): the ego turns left across two oncoming
    lanes with its recorded follower cr329 10 m behind (6-8.4 m/s, never slowing). With the
    17 m sensor the junction gate stopped it at its stop line to look, and cr329 drove into
    it at 2.85 s. Standing at that stop line is a collision whatever the braking (cr329's
    recorded footprint reaches it at 3.15 s). The converter now states the sensor from which
    the gate looks while the ego rolls on (sim.junction.look_range_m): no stop, no contact."""
    from shapely.geometry import Polygon

    from hybrid_planner.geometry import footprint_corners
    from hybrid_planner.sim.junction import JunctionParams, look_range_m
    from hybrid_planner.sim.loop import ClosedLoop

    f = CR / "DEU_Backnang-9_1_T-1.xml"
    imp = convert_commonroad(f)
    s = imp.scenario
    loop = ClosedLoop(s, 0)
    assert loop.junction is not None
    q = loop.junction.passages[0]
    assert any(q.right_of_way)
    need = look_range_m(q, min(s.ego.speed, s.ego.desired_speed), s.ego.desired_speed,
                        JunctionParams())
    assert 17.0 < need <= s.sensor.range_m == math.ceil(need)
    assert any(n.startswith(f"sensor: range {s.sensor.range_m:g} m instead of 17: the ego "
                            "keeps up with recorded vehicle 329") for n in imp.notes)
    # the stop the gate made with the 17 m sensor: cr329's recorded footprint (from the
    # scenario's trajectory) reaches the ego standing at the stop line
    cr329 = next(v for v in s.vehicles if v.id == "cr329")
    assert cr329.trajectory is not None
    x, y = loop.reference.point_at(q.stop_s)
    standing = Polygon(s.ego.vehicle.corners(x, y, loop.reference.yaw_at(q.stop_s)))
    g = cr329.vehicle
    assert any(Polygon(footprint_corners(float(r[1]), float(r[2]), float(r[3]), g.length,
                                         g.width, g.rear_overhang)).intersects(standing)
               for r in cr329.trajectory)
    r = simulate(s, seed=0)
    assert r.outcome == "reached_goal"
    assert recheck(s, r) > 0.5
    ego = r.agents[0].states
    assert ego[ego[:, 0] < 3.3, 4].min() > 4.0  # rolls on while cr329 is recorded


def _every_problem() -> list[tuple[str, int]]:
    out = []
    for f in sorted(CR.glob("*.xml")):
        try:
            ids = planning_problem_ids(f)
        except Exception:
            continue
        out += [(f.stem, pid) for pid in ids]
    assert len(out) >= 30
    return out


@pytest.mark.slow
@pytest.mark.parametrize(("name", "pid"), _every_problem())
def test_every_data_file_drives_collision_free(name: str, pid: int) -> None:
    """The #13 goal: every CommonRoad file of the data folder, converted with the defaults
    (recorded replay; reactive for the interactive DEU_Dresden) and driven closed loop, without
    contact (shapely re-check)."""
    from hybrid_planner.errors import InputError

    try:
        outcome, least = _drive(CR / f"{name}.xml", pid)
    except InputError as exc:
        pytest.skip(f"not converted: {exc}")
    assert outcome != "collision" and least > 0.0


def test_the_last_guard_follows_the_steering_arc() -> None:
    """sim.danger.arc_contact: a car turning left at 0.3 rad of steering, with a kerb point
    straight ahead of its nose but outside the arc it drives: the straight guard brakes for
    it, the arc guard does not; a point on the arc stops both kinds of motion along it."""
    from hybrid_planner.sim.danger import arc_contact, contact_ahead

    g = COMMONROAD_EGO
    steer = 0.3
    kappa = math.tan(steer) / g.wheelbase  # the bicycle model's curvature at the rear axle
    reach = 6.0
    front = g.length - g.rear_overhang
    kerb = np.array([[front + 4.0, -0.6]])  # straight ahead, right of the left-turning nose
    assert contact_ahead((0.0, 0.0, 0.0), 1, reach, kerb, g)
    assert not arc_contact((0.0, 0.0, 0.0), 1, reach, steer, kerb, g)
    # a point where the nose will be after 4 m along the arc (rear axle on the circle)
    d = 4.0
    h = kappa * d
    rx, ry = math.sin(h) / kappa, (1.0 - math.cos(h)) / kappa
    on_arc = np.array([[rx + front * math.cos(h), ry + front * math.sin(h)]])
    assert arc_contact((0.0, 0.0, 0.0), 1, reach, steer, on_arc, g)
    assert not arc_contact((0.0, 0.0, 0.0), 1, 2.0, steer, on_arc, g)  # not within 2 m
    # no steering: the straight guard's answer
    for pts in (kerb, on_arc):
        assert arc_contact((0.0, 0.0, 0.0), 1, reach, 0.0, pts, g) == contact_ahead(
            (0.0, 0.0, 0.0), 1, reach, pts, g)


def test_the_goal_stop_of_a_fast_drive_is_no_longer_than_the_default_from_10_m_s() -> None:
    from dataclasses import replace as _replace

    from hybrid_planner.control import VelocityParams
    from hybrid_planner.sim.loop import ClosedLoop

    s = convert_commonroad(CR / "ITA_Foggia-6_1_T-1.xml").scenario
    default = VelocityParams().goal_decel_mps2
    for v, want in ((6.53, default), (10.0, default), (15.0, default * 2.25), (23.4, 3.0)):
        loop = ClosedLoop(_replace(s, ego=_replace(s.ego, desired_speed=v)), 0)
        got = loop.velocity_params.goal_decel_mps2
        assert got == pytest.approx(want)
        # the stop from the desired speed takes at most the default's from 10 m/s (62.5 m),
        # or braking at the danger check's 3 m/s^2
        assert v * v / (2 * got) <= 62.5 + 1e-9 or got == pytest.approx(3.0)


def test_flensburg_turn_no_longer_crawls_into_the_recorded_follower() -> None:
    """Regression (DEU_Flensburg, recorded): the last guard extrapolated the ego straight on
    into the kerb of a tight left turn, braking it on and off at 0.6-1.3 m/s; the recorded
    car behind, following its track, drove into it at 7.4 s. With the guard along the
    steering arc (known map, while on the converted reference) no footprint touches
    another's. (It still misses its goal's 9.9-10.0 s window: the turn at the velocity
    planner's 1.5 m/s^2 of lateral acceleration.)"""
    f = CR / "DEU_Flensburg-31_1_T-1.xml"
    s = convert_commonroad(f).scenario
    r = simulate(s, seed=0)
    assert r.collision is None and r.outcome != "collision"
    assert recheck(s, r) > 0.0
    ego = r.agents[0].states
    turn = ego[(ego[:, 0] > 3.0) & (ego[:, 0] < 6.5)]
    assert turn[:, 4].min() > 2.0  # through the turn without the crawl
