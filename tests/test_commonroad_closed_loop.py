"""The CommonRoad files of the data folder driven closed loop: regressions of the collisions
found there (docs/benchmarks.md, "CommonRoad closed loop"), each drive re-checked
independently of the loop (shapely footprints of every state of every agent)."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("commonroad")
pytest.importorskip("commonroad_route_planner")

from shapely.geometry import LineString, Polygon

from hybrid_planner.convert.commonroad import convert_commonroad, read_commonroad
from hybrid_planner.scenario.model import Scenario
from hybrid_planner.sim.loop import simulate
from hybrid_planner.sim.result import SimResult

CR = Path(__file__).resolve().parents[1] / "benchmarks" / "data" / "commonroad"


def recheck(s: Scenario, r: SimResult) -> float:
    """The least distance (m) between the ego's footprint and any other agent's at the same
    time, from the states of the result (not the loop's own contact test)."""
    ego = r.agents[0]
    g = s.ego.vehicle
    least = math.inf
    for other in r.agents[1:]:
        times = {round(t, 6): k for k, t in enumerate(other.states[:, 0])}
        for row in ego.states:
            k = times.get(round(row[0], 6))
            if k is None:
                continue
            o = other.states[k]
            fe = Polygon(g.corners(row[1], row[2], row[3]))
            fo = Polygon(footprint(other, o))
            least = min(least, fe.distance(fo))
    return least


def footprint(track: object, row: np.ndarray) -> np.ndarray:
    from hybrid_planner.geometry import footprint_corners

    return footprint_corners(float(row[1]), float(row[2]), float(row[3]),
                             track.length, track.width, track.rear_overhang)  # type: ignore[attr-defined]


def test_wervik_left_turn_waits_for_the_oncoming_car() -> None:
    """Regression (BEL_Wervik, recorded replay): the route turns left across the lane of an
    oncoming recorded car (lanelet 5132) that the 10 m sensor sees about 1 s before it is
    there. Before the junction gate the ego drove into the turn and the car hit it at 2.6 s.
    Now the converted scene knows the crossed lane (right of way: oncoming), the ego stops at
    the line, the car comes into view and passes, then the ego turns; no contact."""
    f = CR / "BEL_Wervik-4_1_T-1.xml"
    imp = convert_commonroad(f, 1)
    s = imp.scenario
    assert s.replay == "recorded"
    cr, _ = read_commonroad(f)
    oncoming = next(lt for lt in cr.lanelet_network.lanelets if lt.lanelet_id == 5132)
    lane_poly = Polygon(np.vstack([oncoming.left_vertices, oncoming.right_vertices[::-1]]))
    # the converter found the oncoming lane's zone and gave it the right of way
    assert any(c.right_of_way and Polygon(c.zone).intersection(lane_poly).area > 5.0
               for c in s.ego.crossings)
    r = simulate(s, seed=0)
    assert r.collision is None and r.outcome == "reached_goal"
    assert recheck(s, r) > 0.3
    ego = r.agents[0].states
    car = next(a for a in r.agents if a.id == "cr317")
    g = s.ego.vehicle
    # while the car was inside the oncoming lane's junction part, the ego's footprint was
    # outside it (it waited), and it entered only after the car had left
    zone = next(Polygon(c.zone) for c in s.ego.crossings
                if Polygon(c.zone).intersection(lane_poly).area > 5.0)
    in_zone = [row[0] for row in car.states if Polygon(footprint(car, row)).intersects(zone)]
    assert in_zone
    for row in ego:
        if in_zone[0] - 0.5 <= row[0] <= in_zone[-1] + 0.5:
            assert not Polygon(g.corners(row[1], row[2], row[3])).intersects(zone), row[0]
    t_enter = next(row[0] for row in ego
                   if Polygon(g.corners(row[1], row[2], row[3])).intersects(zone))
    assert t_enter > in_zone[-1]
    # it stood at the line (a stop, not a crawl through the zone)
    before = ego[ego[:, 0] < t_enter]
    assert before[:, 4].min() < 0.05


def test_without_the_gate_the_wervik_turn_collides() -> None:
    """The regression above can fail: the same drive with the junction gate off meets the
    oncoming car (the ego's fault by sim/fault.py)."""
    from hybrid_planner.sim.fault import EGO, collision_fault
    from hybrid_planner.sim.loop import SimParams

    s = convert_commonroad(CR / "BEL_Wervik-4_1_T-1.xml", 1).scenario
    p = SimParams()
    r = simulate(replace(s, duration_s=4.0), seed=0,
                 params=replace(p, junction=replace(p.junction, enabled=False)))
    assert r.collision is not None and r.collision["with"] == "vehicle:cr317"
    assert collision_fault(r, s) == EGO


@pytest.mark.slow
def test_wervik_reactive_still_collision_free() -> None:
    """Reactive replay: the oncoming car brakes for the ego's intent, arrives later, comes
    into view while the ego stands at the line (a 1 s look was too short here: the ego went
    as the car came into view, the two met in the junction and the drive timed out)."""
    s = convert_commonroad(CR / "BEL_Wervik-4_1_T-1.xml", 1).scenario
    r = simulate(replace(s, replay="reactive"), seed=0)
    assert r.collision is None and r.outcome == "reached_goal"
    assert recheck(s, r) > 0.3


def test_every_crossing_zone_lies_on_the_route_and_its_lanes_lead_into_it() -> None:
    """Every crossing zone of Wervik lies on the reference path (the car's corridor), and
    each of its lanes runs through the zone and ends beside its far side (the lane's
    centreline where the zone's farthest point projects onto it)."""
    from shapely.geometry import Point

    s = convert_commonroad(CR / "BEL_Wervik-4_1_T-1.xml", 1).scenario
    ref = LineString(s.ego.path)
    corridor = ref.buffer(0.5 * s.ego.vehicle.width + 0.5)
    assert s.ego.crossings
    for c in s.ego.crossings:
        zone = Polygon(c.zone)
        assert zone.intersects(corridor)
        assert c.lanes
        for lane in c.lanes:
            line = LineString(lane)
            assert line.intersects(zone)
            assert zone.distance(Point(lane[-1])) < 2.0
            assert line.length > 20.0  # it reaches back before the zone
