"""What the official solution checker tests, and why no loading-bay solution can pass it.

``valid_solution`` (commonroad-drivability-checker) refuses a trajectory when any of its
states' footprints (BMW 320i, 4.508 m x 1.61 m, centred on the state's position) touches the
road boundary that ``solution_checker._construct_boundary_checker`` builds: the triangles of
``boundary.construction.construct(scenario, ['section_triangles', 'triangulation'])``, i.e.
the convex hull of the lanelets and a ring of points 1 m outside them, less the lanelets. The
states are checked at the file's time steps only (no swept volume between them).

In ``ZAM_Loading_Bay-1_1_T.xml`` that boundary is one ring round the three lanelets (the
access road) at least 0.68 m wide, every start lies inside it and every goal region outside
it (the bays, 20 m off the road). So a trajectory reaching a goal has two consecutive states,
the first inside the ring, the second outside, neither touching it: the two footprints lie at
least the ring's width apart. The tests below show that no step of the kinematic single-track
model the checker accepts moves a footprint that far: the largest is its top speed times dt
(plus the checker's 2 cm tolerance), and the gap it leaves between the two footprints is at
most 0.63 m. So no solution of these 12 problems can be valid, however it is driven.

The checker itself compares only the position and the orientation of each state with the
model's simulation from the state before (2 cm, 0.03 rad): the written speed of a state is not
compared with what the step before could reach. A file that wrote a speed its car never had
(above the 50.8 m/s the model can reach) could jump the ring; ``write_solution`` writes the
driven speeds, and the last test shows that hole, so that nobody mistakes a pass for a drive.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import pytest

from ._paths import DATA

pytest.importorskip("commonroad_dc")
pytest.importorskip("triangle")

from commonroad.common.solution import VehicleModel, VehicleType
from commonroad.geometry.shape import Circle, Rectangle
from commonroad.scenario.state import KSState
from commonroad_dc.boundary import construction
from commonroad_dc.collision.collision_detection.pycrcc_collision_dispatch import (
    create_collision_object,
)
from commonroad_dc.feasibility import feasibility_checker, solution_checker
from commonroad_dc.feasibility.vehicle_dynamics import (
    VehicleDynamics,
    VehicleParameterMapping,
)
from shapely.geometry import Point
from shapely.geometry import Polygon as ShapelyPolygon
from shapely.ops import unary_union

from hybrid_planner.convert.commonroad import read_commonroad

BAY = DATA / "commonroad" / "ZAM_Loading_Bay-1_1_T.xml"
PARAMS = VehicleParameterMapping.from_vehicle_type(VehicleType.BMW_320i)
Ring = tuple[Any, Any, Any, Any]  # the boundary, its hole, the scenario, the problems
E_POS, E_YAW = 0.02, 0.03  # feasibility_checker's default tolerances (m per axis, rad)


def _rect(x: float, y: float, yaw: float) -> ShapelyPolygon:
    c, s = math.cos(yaw), math.sin(yaw)
    hl, hw = 0.5 * PARAMS.l, 0.5 * PARAMS.w
    return ShapelyPolygon([(x + c * a - s * b, y + s * a + c * b)
                           for a, b in ((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw))])


@pytest.fixture(scope="module")
def ring() -> Ring:
    cr, problems = read_commonroad(BAY)
    built = construction.construct(cr, ["section_triangles", "triangulation"])
    band = unary_union([ShapelyPolygon(np.array(t.vertices()))
                        for t in built["triangulation"].unpack()])
    return band, ShapelyPolygon(band.interiors[0]), cr, problems


def test_the_boundary_is_a_ring_round_the_road_with_the_goals_outside(ring: Ring) -> None:
    band, hole, cr, problems = ring
    # one polygon with one hole, and the hole is the road: every lanelet lies in it
    assert band.geom_type == "Polygon" and len(band.interiors) == 1
    for lanelet in cr.lanelet_network.lanelets:
        assert hole.buffer(1e-6).contains(lanelet.polygon.shapely_object)
    outside = ShapelyPolygon(band.exterior)
    checker = solution_checker._construct_boundary_checker(cr)
    for pid, pp in problems.planning_problem_dict.items():
        st = pp.initial_state
        start = _rect(*st.position, st.orientation)
        assert hole.contains(start) and not start.intersects(band), pid
        for g in pp.goal.state_list:
            region = g.position.shapely_object
            assert not region.intersects(outside), pid  # the goal lies outside the ring
            # ... where a car stands free of the checker's own boundary: the goal is not
            # refused for itself, only the way there is
            c = region.representative_point()
            box = Rectangle(PARAMS.l, PARAMS.w, np.array([c.x, c.y]),
                            float(g.orientation.start))
            assert not checker.collide(create_collision_object(box)), pid
    # the checker's collision object is this ring: a point on it collides, one off it not
    for p in (band.representative_point(), hole.representative_point()):
        hit = checker.collide(create_collision_object(Circle(1e-3, np.array([p.x, p.y]))))
        assert hit == band.contains(Point(p.x, p.y))


def test_no_kinematic_step_crosses_the_ring(ring: Ring) -> None:
    band = ring[0]
    width = band.exterior.distance(band.interiors[0])  # the ring's narrowest crossing
    assert width == pytest.approx(0.683, abs=1e-3)
    dt = 0.1
    # The largest step the checker accepts: from a state at the model's top speed (the
    # acceleration is cut to 0 there, so no reachable state is faster), plus its position
    # tolerance. KS moves its reference point along its heading: the chord of the step lies
    # between the two headings; its heading turns at most a_max / v per second (friction
    # circle, and the steering limit) at the speed of the step, plus the orientation tolerance.
    v_max, a_max = PARAMS.longitudinal.v_max, PARAMS.longitudinal.a_max
    tol = math.hypot(E_POS, E_POS)
    d_max = v_max * dt + tol
    worst = 0.0
    for d, chord, turn in itertools.product(np.linspace(0.0, d_max, 120),
                                            np.linspace(-1.0, 1.0, 5),
                                            np.linspace(-1.0, 1.0, 5)):
        v = max(d - tol, 1e-6) / dt
        yaw_rate = min(a_max / v, v * math.tan(PARAMS.steering.max) / (PARAMS.a + PARAMS.b))
        d_turn = yaw_rate * dt + E_YAW
        a = chord * d_turn + math.asin(min(tol / max(d, 1e-9), 1.0))
        r0 = _rect(0.0, 0.0, 0.0)
        r1 = _rect(d * math.cos(a), d * math.sin(a), turn * d_turn)
        worst = max(worst, r0.distance(r1))
    # two footprints one step apart are never the ring's width apart: one of them touches it
    assert worst < width - 0.05
    assert worst == pytest.approx(d_max - PARAMS.l, abs=0.05)


def test_the_checker_does_not_compare_written_speeds() -> None:
    """A step of 5.2 m in 0.1 s passes when the state before it claims 52 m/s (faster than the
    model can reach), though the state before that drove at 1.5 m/s and could reach 2.65 m/s:
    the written speed of a state is not compared with the model's."""
    ks = VehicleDynamics.from_model(VehicleModel.KS, VehicleType.BMW_320i)

    def state(x: float, v: float, k: int) -> KSState:
        return KSState(position=np.array([x, 0.0]), orientation=0.0, velocity=v,
                       steering_angle=0.0, time_step=k)

    a_max, dt = PARAMS.longitudinal.a_max, 0.1
    x1 = 1.5 * dt + 0.5 * a_max * dt**2  # full throttle from 1.5 m/s
    slow, fast = state(0.0, 1.5, 0), state(x1, 52.0, 1)
    ok, _ = feasibility_checker.state_transition_feasibility(slow, fast, ks, dt)
    assert ok  # 1.5 m/s -> "52 m/s" in one step: accepted, the speed is not compared
    ok, _ = feasibility_checker.state_transition_feasibility(fast, state(x1 + 5.2, 52.0, 2), ks,
                                                             dt)
    assert ok  # and from there 5.2 m in one step
    honest = state(x1, 1.5 + a_max * dt, 1)
    ok, _ = feasibility_checker.state_transition_feasibility(slow, honest, ks, dt)
    assert ok
    ok, _ = feasibility_checker.state_transition_feasibility(honest, state(x1 + 5.2, 52.0, 2),
                                                             ks, dt)
    assert not ok  # the same 5.2 m from the speed the car had: refused
