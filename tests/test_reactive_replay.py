"""``replay: reactive`` (sim/replay.py): a replayed vehicle keeps its recorded path, its
progress along it governed by the IDM w.r.t. the ego and the vehicles ahead; with nothing in
the way it is its recording, bit for bit."""

from __future__ import annotations

import copy
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from shapely.geometry import LineString, Point, Polygon

from hybrid_planner.errors import ScenarioError
from hybrid_planner.scenario.io import load_scenario, scenario_from_dict, write_scenario
from hybrid_planner.sim.fault import REAR_ENDED, collision_fault
from hybrid_planner.sim.loop import simulate
from hybrid_planner.sim.replay import (
    Body,
    ReactiveReplay,
    RecordedPath,
    ReplayParams,
    interp_trajectory,
)
from hybrid_planner.vehicle import VehicleGeometry

CAR = {"length": 4.0, "width": 1.8, "wheelbase": 2.6, "rear_overhang": 0.9}
GEOM = VehicleGeometry(**CAR)


def _doc(trajectory: list[list[float]], replay: str | None, lane_y: float = 10.0
         ) -> dict[str, Any]:
    """A straight 60 m road; the ego starts at x = 20 at 1 m/s (desired 1 m/s); one replayed
    car along y = ``lane_y`` (tests/test_fault.py's scene)."""
    x0 = trajectory[0][1]
    doc: dict[str, Any] = {
        "version": 1, "name": "reactive", "environment": "unstructured",
        "bounds": [0, 0, 60, 20], "duration_s": 6.0, "dt_s": 0.05,
        "ego": {"pose": {"x": 20.0, "y": 10.0, "yaw_deg": 0.0}, "speed": 1.0,
                "desired_speed": 1.0, "path": [[20, 10], [55, 10]], "vehicle": CAR},
        "vehicles": [{"id": "rec", "pose": {"x": x0, "y": lane_y, "yaw_deg": 0.0},
                      "path": [[x0, lane_y], [trajectory[-1][1], lane_y]],
                      "vehicle": CAR, "trajectory": trajectory}],
    }
    if replay is not None:
        doc["replay"] = replay
    return doc


# from 12 m behind at 8 m/s, in the ego's lane: rear-ends the ego when recorded
REAR = [[0.0, 8.0, 10.0, 0.0], [5.0, 48.0, 10.0, 0.0]]


def test_the_field_round_trips_and_is_not_written_when_unset(tmp_path: Path) -> None:
    s = scenario_from_dict(_doc(REAR, "reactive"), "x")
    assert s.replay == "reactive"
    out = tmp_path / "s.yaml"
    write_scenario(s, out)
    assert load_scenario(out) == s and "replay: reactive" in out.read_text()
    plain = scenario_from_dict(_doc(REAR, None), "x")
    assert plain.replay == "recorded" and "replay" not in plain.to_dict()
    assert scenario_from_dict(_doc(REAR, "recorded"), "x") == plain


@pytest.mark.parametrize("value", ["idm", 1, None, ["reactive"]])
def test_a_bad_mode_names_the_field(value: Any) -> None:
    doc = _doc(REAR, "reactive")
    doc["replay"] = value
    with pytest.raises(ScenarioError, match=r"^f\.yaml: replay: must be one of recorded, "
                                            r"reactive, got "):
        scenario_from_dict(doc, "f.yaml")


def test_the_replay_params_are_validated() -> None:
    with pytest.raises(ValueError, match="time_headway_s"):
        ReplayParams(time_headway_s=0.0)
    with pytest.raises(ValueError, match="max_decel_mps2"):
        ReplayParams(max_decel_mps2=1.0)
    with pytest.raises(ValueError, match="min_gap_m"):
        ReplayParams(min_gap_m=-1.0)


def test_the_recorded_follower_brakes_for_the_ego_instead_of_rear_ending_it() -> None:
    recorded = scenario_from_dict(_doc(REAR, None), "x")
    r0 = simulate(recorded, seed=0)
    assert r0.collision is not None and collision_fault(r0, recorded) == REAR_ENDED
    reactive = replace(recorded, replay="reactive")
    r = simulate(reactive, seed=0)
    assert r.collision is None and r.outcome != "collision"
    ego, car = r.agents[0].states, r.agents[1].states
    assert len(car) == len(ego)  # present the whole drive: it never drove its whole path
    line = LineString([(8.0, 10.0), (48.0, 10.0)])
    gaps = []
    for e, c in zip(ego, car, strict=True):
        # checked with shapely: the car stays on its recorded path, heading along it, and
        # behind the ego by at least the IDM's minimum gap less a little
        assert line.distance(Point(c[1], c[2])) < 1e-9 and abs(c[3]) < 1e-9
        fe = Polygon(GEOM.corners(e[1], e[2], e[3]))
        fc = Polygon(GEOM.corners(c[1], c[2], c[3]))
        gaps.append(fe.distance(fc))
        # never ahead of its recording
        assert c[1] <= interp_trajectory(np.asarray(REAR), c[0])[0] + 1e-9
        assert c[4] >= 0.0
    assert min(gaps) > 1.5
    # it ends up following the ego at about the ego's speed, the IDM's gap s0 + v T apart
    assert abs(car[-1, 4] - ego[-1, 4]) < 0.3
    assert 2.0 < gaps[-1] < 2.0 + 1.0 * ego[-1, 4] + 1.5
    # and the recorded car was in step with its recording before it met the ego
    assert np.allclose(car[0, 1:3], r0.agents[1].states[0, 1:3])


def test_with_nothing_in_the_way_the_reactive_replay_is_the_recording() -> None:
    # the same car 6 m to the side of the ego's lane: nothing on its path
    side = [[t, x, 16.0, yaw] for t, x, _, yaw in REAR]
    recorded = scenario_from_dict(_doc(side, None, lane_y=16.0), "x")
    a = simulate(recorded, seed=0)
    b = simulate(replace(recorded, replay="reactive"), seed=0)
    for ta, tb in zip(a.agents, b.agents, strict=True):
        assert ta.id == tb.id and np.array_equal(ta.states, tb.states)
    assert a.outcome == b.outcome


def _straight(t_end: float, x_end: float, v0_at: float = 0.0) -> RecordedPath:
    ts = np.arange(0.0, t_end + 1e-9, 0.1)
    xs = x_end * ts / t_end
    return RecordedPath(np.column_stack([ts, xs, np.zeros_like(ts), np.zeros_like(ts)]))


def test_a_standing_body_on_the_path_stops_the_car_short_of_it_and_it_catches_up_after() -> None:
    path = _straight(10.0, 100.0)  # 10 m/s
    rr = ReactiveReplay({"a": (path, GEOM)})
    rr.start("a", 0.0)
    block = Body(GEOM.corners(40.0, 0.0, 0.0), 0.0, 0.0)  # a standing car 40 m ahead
    t, dt, xs, vs = 0.0, 0.05, [], []
    while t < 13.0 - 1e-9:
        bodies = {"b": block} if t < 9.0 else {}  # it leaves at 9 s
        st = rr.step(t, t + dt, ["a"], bodies)["a"]
        t += dt
        xs.append(st.x)
        vs.append(st.speed)
        assert st.x <= 100.0 * min(t, 10.0) / 10.0 + 1e-9  # never ahead of its recording
    xs_a, vs_a = np.asarray(xs), np.asarray(vs)
    before = xs_a[: round(9.0 / dt)]
    # stood short of the standing car: front bumper >= 1.5 m behind its rear (shapely)
    fb = Polygon(GEOM.corners(float(before.max()), 0.0, 0.0))
    assert fb.distance(Polygon(block.corners)) >= 1.5
    assert vs_a[round(8.5 / dt)] < 0.05  # standing (the IDM closes up in ~8 s)
    # decelerations within the limit
    assert np.min(np.diff(vs_a) / dt) >= -ReplayParams().max_decel_mps2 - 1e-9
    # after the block left it accelerated again at no more than its IDM acceleration
    assert vs_a[-1] > 2.0 and np.max(np.diff(vs_a) / dt) <= ReplayParams().max_accel_mps2 + 1e-9
    assert "a" in rr.lagging_since and not rr.progress["a"].in_step


def test_two_lagging_cars_crossing_do_not_wait_for_each_other_for_ever() -> None:
    """A crossing where both are behind their recordings and on each other's path: the one
    nearer the meeting point goes first, the other waits, both get through."""
    ts = np.arange(0.0, 20.0 + 1e-9, 0.1)
    east = np.column_stack([ts, -30.0 + 3.0 * ts, np.zeros_like(ts), np.zeros_like(ts)])
    north = np.column_stack([ts, np.zeros_like(ts), -31.0 + 3.0 * ts,
                             np.full_like(ts, math.pi / 2)])
    rr = ReactiveReplay({"e": (RecordedPath(east), GEOM), "n": (RecordedPath(north), GEOM)})
    states = {"e": rr.start("e", 0.0), "n": rr.start("n", 0.0)}
    # both fell behind their recordings (say behind the ego earlier), by 3 m and 2 m: now
    # both are 33 m before the crossing at their top speed (so they cannot catch up)
    for vid, lag in (("e", 3.0), ("n", 2.0)):
        rr.progress[vid].in_step = False
        rr.progress[vid].s -= lag
    first = {}
    t, dt = 0.0, 0.05
    while t < 30.0:
        bodies = {vid: Body(GEOM.corners(st.x, st.y, st.yaw), st.speed * math.cos(st.yaw),
                            st.speed * math.sin(st.yaw)) for vid, st in states.items()}
        live = [vid for vid in ("e", "n") if not rr.finished(vid, t)]
        states.update(rr.step(t, t + dt, live, bodies))
        t += dt
        a, b = (Polygon(GEOM.corners(s.x, s.y, s.yaw)) for s in (states["e"], states["n"]))
        assert not a.intersects(b)
        if states["e"].x > 0.0:
            first.setdefault("e", t)
        if states["n"].y > 0.0:
            first.setdefault("n", t)
    assert states["e"].x > 20.0 and states["n"].y > 20.0
    # the one that met the other nearer the meeting point went first
    assert first["e"] < first["n"] - 1.0


def test_a_late_vehicle_enters_in_step_with_its_recording() -> None:
    doc = _doc([[0.0, 2.0, 16.0, 0.0], [2.0, 10.0, 16.0, 0.0], [6.0, 38.0, 16.0, 0.0]],
               "reactive", lane_y=16.0)
    doc = copy.deepcopy(doc)
    doc["vehicles"][0]["appear_s"] = 1.0
    s = scenario_from_dict(doc, "x")
    r = simulate(s, seed=0)
    car = r.agents[1].states
    assert car[0, 0] == pytest.approx(1.0)
    traj = s.vehicles[0].trajectory
    assert traj is not None
    for row in car:
        x, y, _, _ = interp_trajectory(traj, float(row[0]))
        assert row[1] == pytest.approx(x) and row[2] == pytest.approx(y)


def test_a_follower_close_behind_is_no_leader() -> None:
    """Regression (DEU_Backnang, reactive): the footprint grown by the lateral margin reaches
    behind the car's rear too; the ego 0.2 m behind the recorded car made it brake at
    8 m/s^2, and the ego drove into it."""
    path = _straight(10.0, 100.0)
    rr = ReactiveReplay({"a": (path, GEOM)})
    rr.start("a", 0.0)
    # the ego's front 0.2 m behind the car's rear (rear at -0.9), both at 10 m/s
    behind = Body(GEOM.corners(-0.9 - 0.2 - 3.1, 0.0, 0.0), 10.0, 0.0)
    assert rr.gap("a", behind)[0] == math.inf
    # the same body 10 m ahead is a leader (gap less the 0.3 m margin, sampled every 0.25 m)
    ahead = Body(GEOM.corners(13.1 + 0.9, 0.0, 0.0), 10.0, 0.0)
    gap, along = rr.gap("a", ahead)
    assert gap == pytest.approx(10.0 - 0.3, abs=0.26) and along == pytest.approx(10.0)
    st = rr.step(0.0, 0.05, ["a"], {"ego": behind})["a"]
    assert rr.progress["a"].in_step and st.x == pytest.approx(0.5)


def test_a_crossing_car_waits_for_the_ego_instead_of_driving_into_its_side() -> None:
    """A recorded car crosses the ego's road (north, at x = 30) at 5 m/s, timed to meet the
    ego: recorded, it drives into the ego's side (the ego's collision by the fault rule);
    reactive, it sees the ego coming along its path and waits, then goes on."""
    ts = np.arange(0.0, 10.0 + 1e-9, 0.5)
    traj = [[float(t), 30.0, float(-11.0 + 5.0 * t), 90.0] for t in ts]
    doc = _doc([[0.0, 2.0, 2.0, 0.0], [1.0, 3.0, 2.0, 0.0]], None)
    doc["bounds"] = [0, -15, 60, 45]
    doc["duration_s"] = 12.0
    doc["ego"]["speed"], doc["ego"]["desired_speed"] = 2.0, 2.0
    doc["vehicles"][0].update(pose={"x": 30.0, "y": -11.0, "yaw_deg": 90.0},
                              path=[[30.0, -11.0], [30.0, 39.0]], trajectory=traj)
    recorded = scenario_from_dict(doc, "x")
    r0 = simulate(recorded, seed=0)
    assert r0.collision is not None and r0.collision["with"] == "vehicle:rec"
    r = simulate(replace(recorded, replay="reactive"), seed=0)
    assert r.collision is None
    ego, car = r.agents[0].states, r.agents[1].states
    line = LineString([(30.0, -11.0), (30.0, 39.0)])
    for c in car:
        assert line.distance(Point(c[1], c[2])) < 1e-9  # on its recorded path
    # it stood while the ego passed, and went on past the road afterwards
    assert car[:, 4].min() < 0.05 and car[-1, 2] > 14.0
    for e, c in zip(ego, car, strict=False):
        fe = Polygon(GEOM.corners(e[1], e[2], e[3]))
        assert fe.distance(Polygon(GEOM.corners(c[1], c[2], c[3]))) > 0.5


def test_the_oncoming_car_at_wervik_sees_the_ego_turn_across_its_lane() -> None:
    """Regression (BEL_Wervik, reactive): the ego turns left across the lane of an oncoming
    recorded car. Predicted at constant velocity the ego runs beside that lane, so the car saw
    it only once it was on its path, braked at 8 m/s^2 and still hit it; the ego's footprints
    along the path it follows (its intent) let the car wait in time."""
    pytest.importorskip("commonroad")
    from hybrid_planner.convert.commonroad import CommonRoadParams, convert_commonroad

    data = Path(__file__).resolve().parents[1] / "benchmarks" / "data" / "commonroad"
    from hybrid_planner.sim.loop import SimParams

    s = convert_commonroad(data / "BEL_Wervik-4_1_T-1.xml", 1, CommonRoadParams()).scenario
    # without the junction gate (sim/junction.py): the ego turns first, the car must wait
    p = SimParams()
    r = simulate(replace(s, replay="reactive", duration_s=8.0), seed=0,
                 params=replace(p, junction=replace(p.junction, enabled=False)))
    assert r.collision is None
    car = next(a for a in r.agents if a.id == "cr317").states
    assert car[:, 4].min() < 0.05  # it waited


def test_convert_commonroad_writes_the_replay_mode(tmp_path: Path) -> None:
    pytest.importorskip("commonroad")
    from hybrid_planner.cli import main

    data = Path(__file__).resolve().parents[1] / "benchmarks" / "data" / "commonroad"
    out = tmp_path / "t.yaml"
    assert main(["convert", "commonroad", str(data / "ZAM_Tutorial-1_1_T-1.xml"), "--out",
                 str(out), "--replay", "reactive"]) == 0
    s = load_scenario(out)
    assert s.replay == "reactive" and s.vehicles
    assert main(["convert", "commonroad", str(data / "ZAM_Tutorial-1_1_T-1.xml"), "--out",
                 str(out)]) == 0
    assert load_scenario(out).replay == "recorded" and "replay" not in out.read_text()


def test_a_reactive_drive_is_deterministic() -> None:
    s = replace(scenario_from_dict(_doc(REAR, "reactive"), "x"), duration_s=4.0)
    a, b = simulate(s, seed=3), simulate(s, seed=3)
    assert a.outcome == b.outcome
    for ta, tb in zip(a.agents, b.agents, strict=True):
        assert np.array_equal(ta.states, tb.states)
