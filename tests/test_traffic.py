"""B-ORCA traffic: car-like mapping (traffic/borca.py) and closed-loop behaviour (agents.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from hybrid_planner.geometry import footprint_corners
from hybrid_planner.traffic import (
    EgoObservation,
    TrafficAgent,
    TrafficModel,
    TrafficParams,
    borca,
    rollout,
)
from hybrid_planner.vehicle import VehicleGeometry, VehicleLimits, VehicleState, step

GEOM = VehicleGeometry()
DT = 0.05


def _agent(name: str, start: tuple[float, float], end: tuple[float, float],
           speed: float = 1.5) -> TrafficAgent:
    """A vehicle whose reference point (footprint centre) starts at ``start``."""
    s, e = np.array(start, float), np.array(end, float)
    yaw = math.atan2(*(e - s)[::-1])
    rear = s - GEOM.center_offset * np.array([math.cos(yaw), math.sin(yaw)])
    return TrafficAgent(name, VehicleState(rear[0], rear[1], yaw, speed), GEOM,
                        np.stack([s, e]), speed)


def _polys(rows: np.ndarray) -> np.ndarray:
    return shapely.polygons(footprint_corners(rows[:, 1], rows[:, 2], rows[:, 3], GEOM.length,
                                              GEOM.width, GEOM.rear_overhang))


def _min_pair_distance(states: dict[str, np.ndarray]) -> float:
    ids = list(states)
    polys = {i: _polys(states[i]) for i in ids}
    return min(float(np.min(shapely.distance(polys[a], polys[b])))
               for k, a in enumerate(ids) for b in ids[k + 1:])


def _centre(rows: np.ndarray) -> np.ndarray:
    off = GEOM.center_offset
    return rows[:, 1:3] + off * np.stack([np.cos(rows[:, 3]), np.sin(rows[:, 3])], axis=1)


# --- borca: the car-like mapping -------------------------------------------------------------

def test_controls_move_reference_point_at_u() -> None:
    """Eq. (1): the commanded speed and steering make the reference point move at u."""
    rng = np.random.default_rng(0)
    lim = VehicleLimits()
    d_c = borca.reference_offset(GEOM)
    for _ in range(50):
        yaw, v = rng.uniform(-3, 3), rng.uniform(0.5, 2.0)
        h, hp = np.array([math.cos(yaw), math.sin(yaw)]), np.array([-math.sin(yaw), math.cos(yaw)])
        along = v + rng.uniform(-0.1, 0.1)
        u = along * h + rng.uniform(-0.4, 0.4) * along * hp
        accel, steer = borca.controls_from_velocity(
            u[None], np.array([yaw]), np.array([v]), np.array([0.0]), np.array([2.0]),
            np.array([d_c]), np.array([2.0]), np.array([4.0]), np.array([lim.max_steer]), DT)
        v1 = v + accel[0] * DT
        vel = borca.point_velocities(np.array([yaw]), np.array([v1]), steer, np.array([2.0]),
                                     np.array([d_c]), np.zeros(1), np.zeros(1))[0]
        assert vel == pytest.approx(u, abs=1e-9)


def test_allowed_set_respects_limits() -> None:
    """Every velocity in the allowed polygon maps to speed and steering within the limits."""
    lim = VehicleLimits(max_steer_rate_deg_s=90.0)
    rng = np.random.default_rng(1)
    for _ in range(30):
        yaw, v, s0 = rng.uniform(-3, 3), rng.uniform(0, 3), rng.uniform(-0.5, 0.5)
        normals, offsets, _ = borca.allowed_halfplanes(yaw, v, s0, GEOM, lim, DT)
        h0 = np.array([math.cos(yaw), math.sin(yaw)])
        along = rng.uniform(v - 0.5, v + 0.5, 400)
        lateral = rng.uniform(-0.7, 0.7, 400) * along
        cand = along[:, None] * h0 + lateral[:, None] * np.array([-h0[1], h0[0]])
        inside = cand[(cand @ normals.T >= offsets - 1e-12).all(axis=1)]
        assert len(inside) > 0
        d_c = borca.reference_offset(GEOM)
        n = len(inside)
        accel, steer = borca.controls_from_velocity(
            inside, np.full(n, yaw), np.full(n, v), np.full(n, s0), np.full(n, 2.0),
            np.full(n, d_c), np.full(n, 2.0), np.full(n, 4.0), np.full(n, lim.max_steer), DT)
        h = np.array([math.cos(yaw), math.sin(yaw)])
        # The speed is reached exactly within the acceleration limits ...
        assert np.allclose(v + accel * DT, inside @ h, atol=1e-9)
        # ... and the steering within its limit and rate.
        assert np.all(np.abs(steer) <= lim.max_steer + 1e-12)
        assert np.all(np.abs(steer - s0) <= math.radians(90.0) * DT + 1e-9)


def test_tracking_error_bound_holds_for_one_step() -> None:
    """A body point strays from p + V_q dt by less than the bound (exact arc integration)."""
    rng = np.random.default_rng(2)
    lim = VehicleLimits(max_speed_mps=3.0)
    bound = borca.tracking_error_bound(GEOM, lim, DT)
    d_c = borca.reference_offset(GEOM)
    corners = borca.corner_offsets(GEOM)
    worst = 0.0
    for _ in range(300):
        state = VehicleState(0.0, 0.0, rng.uniform(-3, 3), rng.uniform(0, 3.0), 0.0)
        normals, offsets, radius = borca.allowed_halfplanes(
            state.yaw, state.speed, state.steer, GEOM, lim, DT)
        cand = rng.uniform(-radius, radius, (50, 2))
        cand = cand[(cand @ normals.T >= offsets).all(axis=1)]
        for u in cand[:3]:
            accel, steer = borca.controls_from_velocity(
                u[None], np.array([state.yaw]), np.array([state.speed]), np.zeros(1),
                np.array([2.0]), np.array([d_c]), np.array([2.0]), np.array([4.0]),
                np.array([lim.max_steer]), DT)
            new = step(state, float(accel[0]), float(steer[0]), DT, GEOM, lim)
            vel = borca.point_velocities(
                np.full(4, state.yaw), np.full(4, state.speed + accel[0] * DT),
                np.full(4, steer[0]), np.full(4, 2.0), np.full(4, d_c), corners[:, 0],
                corners[:, 1])
            before = footprint_corners(state.x, state.y, state.yaw, 3.0, 1.5, 0.5)
            after = footprint_corners(new.x, new.y, new.yaw, 3.0, 1.5, 0.5)
            # corner order of footprint_corners matches corner_offsets (CCW from rear-right)
            worst = max(worst, float(np.max(np.hypot(*(after - before - vel * DT).T))))
    assert worst <= bound


# --- closed-loop behaviour ------------------------------------------------------------------

def test_head_on_pair_passes_keeping_right() -> None:
    """Both keep right: the eastbound car passes south of the westbound one."""
    a = _agent("a", (2.0, 10.0), (18.0, 10.0))
    b = _agent("b", (18.0, 10.0), (2.0, 10.0))
    out = rollout(TrafficModel([a, b]), 300, DT)
    assert _min_pair_distance(out.states) > 0.0
    ca, cb = _centre(out.states["a"]), _centre(out.states["b"])
    dev_a = np.abs(ca[:, 1] - 10.0).max()
    dev_b = np.abs(cb[:, 1] - 10.0).max()
    # Together they open at least the width of a car, and both move aside.
    assert dev_a + dev_b >= 1.5
    assert min(dev_a, dev_b) >= 0.3
    meet = int(np.argmin(np.abs(ca[:, 0] - cb[:, 0])))
    assert ca[meet, 1] < cb[meet, 1] - 1.5  # left side to left side
    # They pass: each ends beyond the other's start side.
    assert ca[-1, 0] > 15.0 and cb[-1, 0] < 5.0


def test_four_vehicles_at_a_crossing() -> None:
    agents = [
        _agent("e", (3.0, 10.0), (18.0, 10.0)),
        _agent("w", (17.0, 10.0), (2.0, 10.0)),
        _agent("n", (10.0, 17.0), (10.0, 2.0)),
        _agent("s", (10.0, 3.0), (10.0, 18.0)),
    ]
    out = rollout(TrafficModel(agents), 400, DT)
    assert _min_pair_distance(out.states) > 0.0
    # Nobody is stuck for good: every vehicle got past the centre.
    for a in agents:
        c = _centre(out.states[a.id])
        progress = np.dot(c[-1] - a.path[0], a.path[1] - a.path[0]) / 15.0
        assert progress > 0.6, a.id


def test_vehicle_passes_static_box_on_its_path() -> None:
    box = np.array([[9.0, 9.4], [11.0, 9.4], [11.0, 10.6], [9.0, 10.6]])
    agent = _agent("a", (2.0, 10.0), (18.0, 10.0))
    out = rollout(TrafficModel([agent], static_polygons=[box]), 300, DT)
    polys = _polys(out.states["a"])
    assert float(np.min(shapely.distance(polys, shapely.polygons(box)))) > 0.0
    assert _centre(out.states["a"])[-1, 0] > 15.0  # went around it, did not just stop


def test_vehicle_follows_lane_between_boundaries() -> None:
    lanes = [np.array([[0.0, 9.0], [20.0, 9.0]]), np.array([[0.0, 11.0], [20.0, 11.0]])]
    agent = _agent("a", (2.0, 10.0), (18.0, 10.0), 2.0)
    out = rollout(TrafficModel([agent], boundaries=lanes), 200, DT)
    polys = _polys(out.states["a"])
    for line in shapely.linestrings(lanes):
        assert float(np.min(shapely.distance(polys, line))) > 0.0
    c = _centre(out.states["a"])
    assert np.abs(c[:, 1] - 10.0).max() < 0.1
    assert c[-1, 0] > 17.0


def test_vehicle_yields_to_non_cooperating_ego() -> None:
    """The ego drives straight through; the traffic takes the full responsibility."""
    agent = _agent("a", (10.0, 3.0), (10.0, 18.0))
    ego = EgoObservation(VehicleState(3.0, 10.0, 0.0, 1.5), GEOM)
    out = rollout(TrafficModel([agent]), 300, DT, ego=ego)
    assert _min_pair_distance(out.states) > 0.0
    # The ego really did not move aside.
    assert np.allclose(out.states["ego"][:, 2], 10.0)


def test_controls_within_limits_and_stop_at_path_end() -> None:
    lim = VehicleLimits(max_speed_mps=2.0, max_steer_rate_deg_s=60.0)
    agents = [TrafficAgent("a", VehicleState(2.0, 10.0, 0.0, 0.0), GEOM,
                           np.array([[3.0, 10.0], [12.0, 10.0]]), 3.0, lim),
              TrafficAgent("b", VehicleState(12.0, 4.0, math.pi / 2, 0.0), GEOM,
                           np.array([[12.0, 5.0], [9.0, 16.0]]), 3.0, lim)]
    model = TrafficModel(agents)
    states = model.initial_states()
    # b crosses a's path and gives way to it (a ranks first), then drives round it.
    for _ in range(600):
        controls = model.decide(states, None, DT)
        for a in agents:
            c = controls[a.id]
            assert -lim.max_decel_mps2 <= c.accel <= lim.max_accel_mps2
            assert abs(c.steer) <= lim.max_steer + 1e-12
            assert abs(c.steer - states[a.id].steer) <= math.radians(60.0) * DT + 1e-9
        states = {a.id: step(states[a.id], *controls[a.id], DT, a.geometry, a.limits)
                  for a in agents}
        for s in states.values():
            assert 0.0 <= s.speed <= lim.max_speed_mps + 1e-9
    for a in agents:
        s = states[a.id]
        centre = np.array([s.x, s.y]) + GEOM.center_offset * np.array([math.cos(s.yaw),
                                                                        math.sin(s.yaw)])
        assert s.speed == 0.0
        assert np.hypot(*(centre - a.path[-1])) < 0.3


def test_params_validate() -> None:
    with pytest.raises(ValueError):
        TrafficParams(vehicle_responsibility=0.0)
    with pytest.raises(ValueError):
        TrafficParams(time_horizon_s=-1.0)
    with pytest.raises(ValueError):
        TrafficModel([_agent("a", (0, 0), (1, 0)), _agent("a", (5, 5), (6, 5))])
