"""The junction gate (sim/junction.py): passages along the reference, GO/STOP for tracked
vehicles on the lanes that cross the route, stop-and-look where crossing traffic goes first,
hysteresis and commitment; the scenario field ``ego.crossings``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybrid_planner.geometry import OrientedBox
from hybrid_planner.perception import Track
from hybrid_planner.scenario.model import Crossing
from hybrid_planner.sim.junction import (
    JunctionGate,
    JunctionParams,
    conflicts,
    hold_accel,
    look_range_m,
    passages,
    travel_time,
)
from hybrid_planner.vehicle import VehicleGeometry

G = VehicleGeometry()
P = JunctionParams()
FRONT = G.length - G.rear_overhang


def _reference(length: float = 60.0) -> np.ndarray:
    x = np.arange(0.0, length + 1e-9, 0.25)
    return np.column_stack([x, np.zeros_like(x), np.zeros_like(x)])


def _square(x0: float, x1: float, y0: float = -2.0, y1: float = 2.0) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)


def _northbound(x: float) -> np.ndarray:
    """A lane from the south up through y = 2 (the zone's far side)."""
    return np.column_stack([np.full(50, x), np.linspace(-40.0, 2.0, 50)])


def _track(x: float, y: float, yaw: float, speed: float, tid: int = 1) -> Track:
    v = (speed * math.cos(yaw), speed * math.sin(yaw))
    return Track(id=tid, box=OrientedBox((x, y), 4.5, 1.8, yaw), velocity=v, speed=speed,
                 is_moving=speed > 0.1, age_s=2.0, hits=20, time_since_update_s=0.0,
                 points=np.zeros((0, 2)))


def test_a_zone_is_the_arc_lengths_where_the_footprint_touches_it() -> None:
    (q,) = passages(_reference(), [Crossing(_square(20.0, 24.0), (_northbound(22.0),))], G, P)
    (a, b), = q.spans
    # first touch: the front reaches x = 20; last: the rear leaves x = 24
    assert a == pytest.approx(20.0 - FRONT, abs=0.25)
    assert b == pytest.approx(24.0 + G.rear_overhang, abs=0.25)
    assert q.stop_s == pytest.approx(a - P.stop_margin_m)
    (lane,) = q.lanes[0]
    assert lane.s_in == pytest.approx(38.0, abs=0.05) and lane.s_out == pytest.approx(42.0)


def test_zones_close_together_are_one_passage_and_far_apart_two() -> None:
    lane = (_northbound(22.0),)
    near = [Crossing(_square(20.0, 24.0), lane), Crossing(_square(26.0, 29.0), lane)]
    far = [Crossing(_square(20.0, 24.0), lane), Crossing(_square(45.0, 48.0), lane)]
    assert len(passages(_reference(), near, G, P)) == 1
    two = passages(_reference(), far, G, P)
    assert len(two) == 2 and two[0].s_out < two[1].stop_s
    # a zone the reference never comes near is no passage
    assert passages(_reference(), [Crossing(_square(20.0, 24.0, 10.0, 14.0), lane)], G,
                    P) == ()


def test_travel_time_known_answers() -> None:
    assert travel_time(0.0, 3.0, 5.0, 1.0) == 0.0
    assert travel_time(10.0, 5.0, 5.0, 1.0) == pytest.approx(2.0)
    assert travel_time(2.0, 0.0, 5.0, 1.0) == pytest.approx(2.0)  # 1/2 a t^2 = 2
    assert travel_time(12.5 + 10.0, 0.0, 5.0, 1.0) == pytest.approx(5.0 + 2.0)


def test_who_is_in_conflict() -> None:
    (q,) = passages(_reference(), [Crossing(_square(20.0, 24.0), (_northbound(22.0),))], G, P)
    yaw = (0.0,)
    ego = dict(s_ego=10.0, v_ego=5.0, v_desired=5.0, route_yaw=yaw, p=P)
    north = math.pi / 2
    # arriving from the south at 8 m/s while the ego gets there: conflict
    assert conflicts(q, [_track(22.0, -12.0, north, 8.0)], **ego)
    # far away: it arrives long after the ego has crossed
    assert not conflicts(q, [_track(22.0, -38.0, north, 2.0)], **ego)
    # standing on its lane (waiting at its own line): not arriving
    assert not conflicts(q, [_track(22.0, -8.0, north, 0.0)], **ego)
    # past the zone already / moving away from it
    assert not conflicts(q, [_track(22.0, 7.0, north, 8.0)], **ego)
    assert not conflicts(q, [_track(22.0, -12.0, -north, 8.0)], **ego)
    # off the lane (a parallel road 6 m away)
    assert not conflicts(q, [_track(28.5, -12.0, north, 8.0)], **ego)
    # in the zone: crossing, or standing in it, is a conflict; a leader driving along the
    # ego's route through it is not
    assert conflicts(q, [_track(22.0, 0.0, north, 3.0)], **ego)
    assert conflicts(q, [_track(22.0, 0.0, north, 0.0)], **ego)
    assert not conflicts(q, [_track(22.0, 0.0, 0.0, 5.0)], **ego)
    # the ego past the zone: nothing matters
    assert not conflicts(q, [_track(22.0, -12.0, north, 8.0)], **{**ego, "s_ego": 40.0})


def _gate(right_of_way: bool, sensor_m: float = 10.0) -> JunctionGate:
    c = Crossing(_square(20.0, 24.0), (_northbound(22.0),), right_of_way=right_of_way)
    return JunctionGate.of(_reference(), [c], G, sensor_m, P)


def test_where_the_ego_goes_first_it_yields_only_to_what_it_tracks() -> None:
    gate = _gate(right_of_way=False)
    q = gate.passages[0]
    assert gate.update(0.0, 5.0, 5.0, 5.0, [], 4.0) == math.inf  # GO: nothing in view
    car = _track(22.0, -12.0, math.pi / 2, 8.0)
    gate = _gate(right_of_way=False)
    assert gate.update(0.0, 5.0, 5.0, 5.0, [car], 4.0) == pytest.approx(q.stop_s)
    # hysteresis: the car gone, it still holds for clear_for_s, then goes
    assert gate.update(0.1, 5.5, 4.5, 5.0, [], 4.0) == pytest.approx(q.stop_s)
    assert gate.update(0.1 + P.clear_for_s + 1e-6, 6.0, 4.0, 5.0, [], 4.0) == math.inf
    # past the stop line with GO it is committed: a car appearing now does not stop it
    assert gate.update(1.0, q.stop_s + 0.5, 4.0, 5.0, [], 4.0) == math.inf
    assert gate.update(1.1, q.stop_s + 0.9, 4.0, 5.0, [car], 4.0) == math.inf


def test_where_crossing_traffic_goes_first_it_stops_and_looks() -> None:
    gate = _gate(right_of_way=True)
    q = gate.passages[0]
    # nothing in view, but a car at 50 km/h could arrive unseen while it crosses: it stops
    assert gate.update(0.0, 5.0, 5.0, 5.0, [], 4.0) == pytest.approx(q.stop_s)
    at = q.stop_s - 0.6
    assert gate.update(2.0, at, 0.0, 5.0, [], 4.0) == pytest.approx(q.stop_s)  # standing
    assert gate.update(2.0 + P.look_s - 0.05, at, 0.0, 5.0, [], 4.0) < math.inf
    assert gate.update(2.0 + P.look_s + 1e-6, at, 0.0, 5.0, [], 4.0) == math.inf  # looked
    # a sensor that sees far enough needs no stop
    assert _gate(right_of_way=True, sensor_m=500.0).update(0.0, 5.0, 5.0, 5.0, [], 4.0) \
        == math.inf


def test_a_sensor_that_sees_the_crossing_at_speed_lets_it_look_while_rolling() -> None:
    """The look range: what a car at 50 km/h covers while the ego goes from the stop line to
    the end of the last zone whose traffic goes first. The zone x = 20..24 spans the rear
    axle from 20 - FRONT (nose at the zone) to 24 + rear overhang (tail out of it): 7.5 m
    after the stop line (0.5 m before the first touch)."""
    gate = _gate(right_of_way=True)
    q = gate.passages[0]
    d = (24.0 + G.rear_overhang) - (20.0 - FRONT - P.stop_margin_m)
    at_5 = P.crossing_speed_mps * d / 5.0  # crossing at 5 m/s: 20.9 m
    from_rest = P.crossing_speed_mps * math.sqrt(2.0 * d / P.crossing_accel_mps2)  # 53.8 m
    assert look_range_m(q, 5.0, 5.0, P) == pytest.approx(at_5, abs=0.5)
    assert look_range_m(q, 0.0, 5.0, P) == pytest.approx(from_rest, abs=1.0)
    assert look_range_m(q, 9.0, 5.0, P) == look_range_m(q, 5.0, 5.0, P)  # at most v_desired
    # a 25 m sensor: at 5 m/s it rolls on (GO); deciding from a standstill it stops to look
    assert _gate(True, 25.0).update(0.0, 5.0, 5.0, 5.0, [], 4.0) == math.inf
    assert _gate(True, 25.0).update(0.0, 5.0, 0.0, 5.0, [], 4.0) == pytest.approx(q.stop_s)
    # held (from a standstill) and then rolling at 5 m/s before the line: looked, it goes
    held = _gate(True, 25.0)
    assert held.update(0.0, 5.0, 0.0, 5.0, [], 4.0) < math.inf
    assert held.update(P.clear_for_s + 0.01, 8.0, 5.0, 5.0, [], 4.0) == math.inf
    # only the zones whose traffic goes first count: a second zone behind it, whose traffic
    # the ego goes before, does not lengthen the look
    lane = (_northbound(22.0),)
    both = passages(_reference(), [Crossing(_square(20.0, 24.0), lane, right_of_way=True),
                                   Crossing(_square(26.0, 29.0), lane)], G, P)[0]
    assert look_range_m(both, 5.0, 5.0, P) == pytest.approx(look_range_m(q, 5.0, 5.0, P))
    none = passages(_reference(), [Crossing(_square(20.0, 24.0), lane)], G, P)[0]
    assert look_range_m(none, 0.0, 5.0, P) == 0.0


def test_a_passage_it_can_no_longer_stop_before_is_crossed() -> None:
    gate = _gate(right_of_way=True)
    q = gate.passages[0]
    # 1 m before the line at 8 m/s (8 m to stop at 4 m/s^2): committed, not a panic stop
    assert gate.update(0.0, q.stop_s - 1.0, 8.0, 8.0, [], 4.0) == math.inf
    assert gate.holds[0].committed


def test_hold_accel_stops_at_the_line() -> None:
    assert hold_accel(5.0, 20.0, 4.0, P) is None  # far: the approach speed is enough
    assert hold_accel(5.0, 5.0, 4.0, P) == pytest.approx(-2.5)  # v^2 / 2d
    assert hold_accel(8.0, 2.0, 4.0, P) == -4.0  # late: the vehicle's limit
    assert hold_accel(0.0, 0.1, 4.0, P) == 0.0  # standing at the line: stays
    assert hold_accel(0.0, 3.0, 4.0, P) is None  # standing short of it: may roll up


def test_params_are_validated() -> None:
    with pytest.raises(ValueError, match="gap_s"):
        JunctionParams(gap_s=-1.0)
    with pytest.raises(ValueError, match="crossing_speed_mps"):
        JunctionParams(crossing_speed_mps=0.0)


def test_crossings_round_trip_through_the_file_format() -> None:
    from hybrid_planner.errors import ScenarioError
    from hybrid_planner.scenario import load_scenario
    from hybrid_planner.scenario.io import scenario_from_dict

    from ._paths import ROOT

    s = load_scenario(ROOT / "examples" / "fig11_semistructured.yaml")
    d = s.to_dict()
    assert "crossings" not in d["ego"]  # not written when empty
    d["ego"]["crossings"] = [{"zone": [[5, -1], [8, -1], [8, 1], [5, 1]],
                              "lanes": [[[6.5, -20], [6.5, 1]]], "right_of_way": True}]
    back = scenario_from_dict(d, "x.yaml")
    (c,) = back.ego.crossings
    assert c.right_of_way and c.zone.shape == (4, 2) and c.lanes[0].shape == (2, 2)
    assert scenario_from_dict(back.to_dict(), "x.yaml") == back
    d["ego"]["crossings"][0]["right_of_way"] = "yes"
    with pytest.raises(ScenarioError, match=r"ego.crossings\[0\].right_of_way"):
        scenario_from_dict(d, "x.yaml")
    del d["ego"]["crossings"][0]["zone"]
    with pytest.raises(ScenarioError, match=r"ego.crossings\[0\]"):
        scenario_from_dict(d, "x.yaml")
