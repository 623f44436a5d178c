"""B-ORCA traffic: car-like mapping (traffic/borca.py) and closed-loop behaviour (agents.py)."""

from __future__ import annotations

import math
from typing import Any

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
from hybrid_planner.traffic.yielding import _contact_times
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


def _corridor_reference(start: np.ndarray, tip: np.ndarray, segs: np.ndarray,
                        skip: np.ndarray) -> np.ndarray:
    """The numpy original of the corridor check's distances (agents._corridor_clear)."""
    from hybrid_planner.traffic.agents import _segment_distances

    dist = _segment_distances(start[:, None, None, :], tip[:, :, None, :],
                              segs[None, None, :, 0], segs[None, None, :, 1])
    dist = np.where(skip[:, None, :], np.inf, dist)
    return np.asarray(dist.min(axis=2, initial=np.inf))


@pytest.mark.parametrize("seed", range(6))
def test_compiled_corridor_distances_equal_the_numpy_original(seed: int) -> None:
    from hybrid_planner.traffic._kernels import corridor_distances

    rng = np.random.default_rng(70 + seed)
    for _ in range(20):
        m, k, n = int(rng.integers(1, 4)), int(rng.integers(1, 19)), int(rng.integers(0, 30))
        start = rng.uniform(-5.0, 5.0, (m, 2))
        tip = start[:, None, :] + rng.uniform(-7.0, 7.0, (m, k, 2))
        segs = rng.uniform(-8.0, 8.0, (n, 2, 2))
        if n > 3:
            segs[0, 1] = segs[0, 0]  # zero length
            segs[1] = [start[0], tip[0, 0]]  # on the corridor itself
            segs[2] = [tip[0, 0], tip[0, 0] + 1.0]  # touching its tip
            segs[3] = np.round(segs[3])  # integer ends: exact crossings and parallels
        if rng.random() < 0.3:
            tip[0, 0] = start[0]  # a corridor of zero length
        skip = rng.random((m, n)) < 0.3
        fast = corridor_distances(start, tip, segs, skip)
        slow = _corridor_reference(start, tip, segs, skip)
        assert fast.tobytes() == slow.tobytes()


def test_segment_distance_known_answers() -> None:
    from hybrid_planner.traffic._kernels import segment_distance

    assert segment_distance(0, 0, 2, 2, 0, 2, 2, 0) == 0.0  # crossing
    assert segment_distance(0, 0, 1, 0, 0, 1, 1, 1) == 1.0  # parallel, 1 m apart
    assert segment_distance(0, 0, 1, 0, 4, 4, 4, 4) == 5.0  # to a point, 3-4-5
    assert segment_distance(0, 0, 2, 0, 1, 0.5, 1, 3) == 0.5  # a T short of the bar


def agent_halfplanes_reference(params: TrafficParams, ref: np.ndarray, yaw: np.ndarray,
                               speed: np.ndarray, steer: np.ndarray, wheelbase: np.ndarray,
                               d_c: np.ndarray, grow: np.ndarray, bodies: Any, n_agents: int,
                               passive: Any, dt: float) -> Any:
    """The numpy original of TrafficModel._agent_halfplanes (``self.params`` as ``params``)."""
    from hybrid_planner.traffic import borca
    from hybrid_planner.traffic.orca import orca_lines

    p = params
    n_bodies = len(ref)
    if n_bodies < 2:
        return np.zeros((0, 2)), np.zeros(0), np.zeros(0, np.int64)
    m = p.discs_per_vehicle
    offs = np.stack([b.disc_offsets for b in bodies])  # (B, m)
    rad = np.array([b.disc_radius for b in bodies]) + grow  # (B,)
    c, s = np.cos(yaw), np.sin(yaw)
    disc_pos = ref[:, None, :] + offs[..., None] * np.stack([c, s], axis=1)[:, None, :]
    zeros = np.zeros_like(offs)
    disc_vel = borca.point_velocities(
        np.repeat(yaw, m), np.repeat(speed, m), np.repeat(steer, m), np.repeat(wheelbase, m),
        np.repeat(d_c, m), offs.reshape(-1), zeros.reshape(-1)).reshape(n_bodies, m, 2)
    resp_body = np.array(
        [p.vehicle_responsibility] * n_agents
        + [o.responsibility if o.responsibility is not None else p.ego_responsibility
           for o in passive]
    )
    # Ordered pairs (i cooperating, j any other body) within the neighbour distance.
    gap = np.hypot(ref[:n_agents, None, 0] - ref[None, :, 0],
                   ref[:n_agents, None, 1] - ref[None, :, 1])
    near = gap <= p.neighbor_distance_m
    near[np.arange(n_agents), np.arange(n_agents)] = False
    ii, jj = np.nonzero(near)
    if len(ii) == 0:
        return np.zeros((0, 2)), np.zeros(0), np.zeros(0, np.int64)
    # Every disc k of i against every disc l of j.
    grid_k, grid_l = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")
    ki, li = grid_k.reshape(-1), grid_l.reshape(-1)
    pi = np.repeat(ii, m * m)
    pj = np.repeat(jj, m * m)
    pk = np.tile(ki, len(ii))
    pl = np.tile(li, len(ii))
    own_v = disc_vel[pi, pk]
    points, dirs = orca_lines(
        disc_pos[pj, pl] - disc_pos[pi, pk],
        own_v - disc_vel[pj, pl],
        rad[pi] + rad[pj],
        own_v,
        resp_body[pj],
        p.time_horizon_s,
        dt,
    )
    # Line (P, D), permitted side left: n . V >= n . P with n = (-D_y, D_x).
    n_v = np.stack([-dirs[:, 1], dirs[:, 0]], axis=1)
    b = np.einsum("ij,ij->i", n_v, points)
    if p.rigid_disc_velocities:
        n_u = borca.transform_normals(n_v, yaw[pi], offs[pi, pk], np.zeros(len(pi)), d_c[pi])
    else:
        n_u = n_v
    return n_u, b, pi.astype(np.int64)




@pytest.mark.parametrize("rigid", [False, True])
def test_compiled_agent_halfplanes_equal_the_numpy_original(rigid: bool,
                                                             monkeypatch: pytest.MonkeyPatch
                                                             ) -> None:
    """Every decision of crowded rollouts (a circle swap of 5, jittered, with an ego driving
    through; discs overlapping, standing and turning vehicles): the compiled half-planes
    are the numpy original's bit for bit, with and without the rigid-disc option."""
    from hybrid_planner.traffic.scenes import circle_swap

    compiled = TrafficModel._agent_halfplanes
    calls = [0]

    def spy(self: TrafficModel, *args: Any) -> Any:
        fast = compiled(self, *args)
        slow = agent_halfplanes_reference(self.params, *args)
        for a, b in zip(fast, slow, strict=True):
            assert np.asarray(a).dtype == np.asarray(b).dtype
            assert np.asarray(a).tobytes() == np.asarray(b).tobytes()
        calls[0] += 1
        return fast

    monkeypatch.setattr(TrafficModel, "_agent_halfplanes", spy)
    params = TrafficParams(rigid_disc_velocities=rigid)
    for seed in range(2):
        agents = circle_swap(5, radius_m=5.0, rng=np.random.default_rng(seed))
        ego = EgoObservation(VehicleState(3.0, 10.2, 0.05, 1.2, 0.2), GEOM)
        rollout(TrafficModel(agents, params=params), 60, DT, ego=ego)
    assert calls[0] == 120


def static_halfplanes_reference(model: TrafficModel, ref: np.ndarray, yaw: np.ndarray,
                                d_c: np.ndarray, grow: np.ndarray, bodies: Any) -> Any:
    """The numpy original of TrafficModel._static_halfplanes (``self`` as ``model``)."""
    from hybrid_planner.traffic.agents import _closest_on_segments

    self = model
    p = self.params
    n_agents = len(ref)
    segs = self.segments
    if len(segs) == 0 or n_agents == 0:
        return np.zeros((0, 2)), np.zeros(0), np.zeros(0, np.int64)
    corners_body = np.stack([b.corners for b in bodies])
    c, s = np.cos(yaw), np.sin(yaw)
    a_b, b_b = corners_body[..., 0], corners_body[..., 1]  # (N, 4)
    cw = np.stack([ref[:, None, 0] + a_b * c[:, None] - b_b * s[:, None],
                   ref[:, None, 1] + a_b * s[:, None] + b_b * c[:, None]], axis=-1)
    seg_a = segs[:, 0]
    seg_e = segs[:, 1] - segs[:, 0]
    # Coarse cut by the reference point's distance to each segment.
    reach = p.obstacle_distance_m + np.array([b.reach for b in bodies])
    foot = _closest_on_segments(ref[:, None, :], seg_a[None], seg_e[None])  # (N, S, 2)
    coarse = np.hypot(*(foot - ref[:, None, :]).transpose(2, 0, 1))
    ia, js = np.nonzero(coarse <= reach[:, None])
    if len(ia) == 0:
        return np.zeros((0, 2)), np.zeros(0), np.zeros(0, np.int64)
    corners = cw[ia]  # (P, 4, 2)
    sa, se = seg_a[js], seg_e[js]  # (P, 2)
    # Corner -> segment.
    on_seg = _closest_on_segments(corners, sa[:, None], se[:, None])  # (P, 4, 2)
    d1 = np.hypot(*(on_seg - corners).transpose(2, 0, 1))  # (P, 4)
    # Segment end -> footprint edge.
    ends = np.stack([sa, sa + se], axis=1)  # (P, 2, 2)
    edge_a = corners
    edge_e = np.roll(corners, -1, axis=1) - corners
    on_edge = _closest_on_segments(ends[:, :, None, :], edge_a[:, None], edge_e[:, None])
    d2 = np.hypot(*(on_edge - ends[:, :, None, :]).transpose(3, 0, 1, 2))  # (P, 2, 4)
    k1 = np.argmin(d1, axis=1)
    best1 = d1[np.arange(len(ia)), k1]
    flat2 = d2.reshape(len(ia), -1)
    k2 = np.argmin(flat2, axis=1)
    best2 = flat2[np.arange(len(ia)), k2]
    rows = np.arange(len(ia))
    use1 = best1 <= best2
    fp_pt = np.where(use1[:, None], corners[rows, k1],
                     on_edge.reshape(len(ia), -1, 2)[rows, k2])
    sg_pt = np.where(use1[:, None], on_seg[rows, k1],
                     np.repeat(ends, 4, axis=1)[rows, k2])
    dist = np.minimum(best1, best2)
    sep = sg_pt - fp_pt
    norm = np.hypot(sep[:, 0], sep[:, 1])
    # Touching or overlapping already: fall back to the segment's normal facing away
    # from the reference point.
    seg_n = np.stack([-se[:, 1], se[:, 0]], axis=1)
    seg_n /= np.maximum(np.hypot(seg_n[:, 0], seg_n[:, 1]), 1e-12)[:, None]
    side = np.einsum("ij,ij->i", sa - ref[ia], seg_n)
    seg_n = np.where((side < 0)[:, None], -seg_n, seg_n)
    n_unit = np.where((norm > 1e-9)[:, None], sep / np.maximum(norm, 1e-12)[:, None], seg_n)
    near = dist <= p.obstacle_distance_m
    ia, n_unit, sg_pt, corners = ia[near], n_unit[near], sg_pt[near], corners[near]
    if len(ia) == 0:
        return np.zeros((0, 2)), np.zeros(0), np.zeros(0, np.int64)
    gaps = np.einsum("pj,pkj->pk", n_unit, sg_pt[:, None, :] - corners)  # (P, 4)
    rate = 1.0 / (p.static_responsibility * p.obstacle_time_horizon_s)
    bound = (gaps - grow[ia][:, None]) * rate  # n . V_q <= bound
    # Only corners that could reach the line within the horizon matter.
    rel = gaps <= p.obstacle_distance_m
    pi, ki = np.nonzero(rel)
    owner = ia[pi]
    normals_v = -n_unit[pi]  # (-n) . V_q >= -bound
    normals_u = borca.transform_normals(
        normals_v, yaw[owner], a_b[owner, ki], b_b[owner, ki], d_c[owner])
    return normals_u, -bound[pi, ki], owner.astype(np.int64)


@pytest.mark.parametrize("seed", range(3))
def test_compiled_static_halfplanes_equal_the_numpy_original(seed: int,
                                                              monkeypatch: pytest.MonkeyPatch
                                                              ) -> None:
    """Every decision of rollouts among static obstacles (boxes, a sliver, a zero-length edge,
    road boundaries and the world's walls; vehicles touching and overlapping them): the
    compiled static half-planes are the numpy original's bit for bit."""
    from hybrid_planner.traffic.scenes import circle_swap

    compiled = TrafficModel._static_halfplanes
    calls, rows = [0], [0]

    def spy(self: TrafficModel, *args: Any) -> Any:
        fast = compiled(self, *args)
        slow = static_halfplanes_reference(self, *args)
        for a, b in zip(fast, slow, strict=True):
            assert np.asarray(a).dtype == np.asarray(b).dtype
            assert np.asarray(a).shape == np.asarray(b).shape
            assert np.asarray(a).tobytes() == np.asarray(b).tobytes()
        calls[0] += 1
        rows[0] += len(fast[1])
        return fast

    monkeypatch.setattr(TrafficModel, "_static_halfplanes", spy)
    rng = np.random.default_rng(90 + seed)
    polys = []
    for _ in range(4):
        cx, cy = rng.uniform(6.0, 14.0, 2)
        w, h = rng.uniform(0.3, 1.5, 2)
        a = rng.uniform(-math.pi, math.pi)
        box = np.array([[-w, -h], [w, -h], [w, h], [-w, h]])
        rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
        polys.append(box @ rot.T + [cx, cy])
    polys.append(np.array([[10.0, 10.0], [10.0, 10.0], [11.0, 10.02]]))  # zero edge, sliver
    boundaries = [np.array([[0.0, 3.5], [20.0, 3.5]]), np.array([[0.0, 16.5], [9.0, 16.0],
                                                                 [20.0, 16.5]])]
    agents = circle_swap(5, radius_m=6.0, rng=rng)
    model = TrafficModel(agents, polys, boundaries, (0.0, 0.0, 20.0, 20.0),
                         TrafficParams(bounds_as_walls=True))
    ego = EgoObservation(VehicleState(3.0, 10.2, 0.05, 1.2, 0.2), GEOM)
    rollout(model, 80, DT, ego=ego)
    assert calls[0] == 80
    assert rows[0] > 0


def choose_preferred_reference(preferred: np.ndarray, ref: np.ndarray, yaw: np.ndarray,
                               velocity: np.ndarray, disc_offsets: np.ndarray,
                               disc_radius: np.ndarray, half_width: np.ndarray, n_agents: int,
                               rank: np.ndarray, neighbor_distance_m: float, right_clear: Any,
                               params: Any) -> Any:
    """The numpy original of yielding.choose_preferred."""
    out = np.array(preferred, dtype=float, copy=True)
    action = np.zeros(n_agents, np.int64)
    if not params.enabled or n_agents == 0 or len(ref) < 2:
        return out, action
    na, nb = n_agents, len(ref)
    sp = np.hypot(preferred[:, 0], preferred[:, 1])
    go = sp > 1e-9
    h = np.where(go[:, None], preferred / np.where(go, sp, 1.0)[:, None], 0.0)
    g_speed = np.hypot(velocity[:, 0], velocity[:, 1])
    rel = ref[None, :, :] - ref[:na, None, :]  # (A, B, 2)
    gap = np.hypot(rel[..., 0], rel[..., 1])
    near = (gap <= neighbor_distance_m) & (g_speed >= params.standing_speed_mps)[None, :]
    near &= go[:, None]
    near[np.arange(na), np.arange(na)] = False
    # Keep right: an oncoming body ahead, not yet clearly on the vehicle's left. Where the
    # others head: the vehicles by their own preferred velocities (also while they stand,
    # blocked), the passive bodies by their velocities.
    intent = np.concatenate([preferred, velocity[na:]])
    i_speed = np.hypot(intent[:, 0], intent[:, 1])
    along = np.einsum("abj,aj->ab", rel, h)
    lateral = rel[..., 1] * h[:, None, 0] - rel[..., 0] * h[:, None, 1]
    opposite = np.einsum("bj,aj->ab", intent, h) < -0.5 * i_speed[None, :]
    lane = half_width[:na, None] + half_width[None, :] + params.pass_clearance_m
    reach = (sp[:, None] + i_speed[None, :]) * params.horizon_s
    meets = (gap <= neighbor_distance_m) & go[:, None] & (i_speed > 1e-9)[None, :]
    meets[np.arange(na), np.arange(na)] = False
    oncoming = meets & opposite & (along > 0) & (along <= reach) & (np.abs(lateral) < lane)
    keep = np.nonzero(oncoming.any(axis=1))[0]
    if len(keep):
        base = np.arctan2(preferred[keep, 1], preferred[keep, 0])
        right = base - math.radians(params.keep_right_deg)
        if right_clear is not None:
            free = right_clear(keep, right)
            keep, right = keep[free], right[free]
        out[keep] = sp[keep, None] * np.stack([np.cos(right), np.sin(right)], axis=1)
        action[keep] = 2
    # Give way: to higher-ranked vehicles (and the passive bodies, if asked), when waiting
    # lets them pass (judged further ahead: waiting must not merely postpone the meeting).
    order = np.concatenate([np.asarray(rank),
                            np.full(nb - na, -1 if params.give_way_to_ego else na)])
    higher = near & (order[None, :] < np.asarray(rank)[:, None])
    if not higher.any():
        return out, action
    heading = np.stack([np.cos(yaw), np.sin(yaw)], axis=1)
    discs = ref[:, None, :] + disc_offsets[..., None] * heading[:, None, :]  # (B, m, 2)
    radius = disc_radius + 0.5 * params.clearance_m
    t_go = _contact_times(discs, radius, na, out, velocity, params.horizon_s)
    t_wait = _contact_times(discs, radius, na, np.zeros((na, 2)), velocity,
                            params.wait_horizon_s)
    conflict = higher & np.isfinite(t_go)
    wait = conflict.any(axis=1) & ~np.any(conflict & np.isfinite(t_wait), axis=1)
    out[wait] = 0.0
    action[wait] = 1
    return out, action


@pytest.mark.parametrize("give_way_to_ego", [False, True])
def test_compiled_choose_preferred_equals_the_numpy_original(
        give_way_to_ego: bool, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every decision of crowded rollouts (circle swaps of 4 and 6 with an ego driving
    through, and an oncoming pair on a line): the compiled right-of-way rules give the numpy
    original's preferred velocities and actions bit for bit; both rules fire."""
    from hybrid_planner.traffic import agents as agents_module
    from hybrid_planner.traffic.scenes import circle_swap
    from hybrid_planner.traffic.yielding import YieldParams, choose_preferred

    seen = {0: 0, 1: 0, 2: 0}

    def spy(*args: Any) -> Any:
        fast = choose_preferred(*args)
        slow = choose_preferred_reference(*args)
        for a, b in zip(fast, slow, strict=True):
            assert np.asarray(a).dtype == np.asarray(b).dtype
            assert np.asarray(a).tobytes() == np.asarray(b).tobytes()
        for k in seen:
            seen[k] += int(np.sum(fast[1] == k))
        return fast

    monkeypatch.setattr(agents_module, "choose_preferred", spy)
    params = TrafficParams(yielding=YieldParams(give_way_to_ego=give_way_to_ego))
    for seed, n in ((0, 4), (1, 6)):
        agents = circle_swap(n, radius_m=6.0, rng=np.random.default_rng(seed))
        ego = EgoObservation(VehicleState(3.0, 10.2, 0.05, 1.2, 0.2), GEOM)
        rollout(TrafficModel(agents, params=params), 70, DT, ego=ego)
    line = [_agent("a", (2.0, 10.0), (18.0, 10.3)), _agent("b", (18.0, 10.0), (2.0, 9.8))]
    rollout(TrafficModel(line, params=params), 70, DT)
    assert seen[1] > 0 and seen[2] > 0


def preferred_many_reference(starts: np.ndarray, vectors: np.ndarray, lengths: np.ndarray,
                             cumulative: np.ndarray, total: np.ndarray, ends: np.ndarray,
                             point: np.ndarray, speed: np.ndarray, desired: np.ndarray,
                             params: TrafficParams) -> np.ndarray:
    """The numpy original of agents._preferred_many."""
    rel = point[:, None, :] - starts  # (A, S, 2)
    ll = np.where(lengths > 0, lengths**2, 1.0)
    t = np.clip(np.einsum("asj,asj->as", rel, vectors) / ll, 0.0, 1.0)
    foot = starts + t[..., None] * vectors
    dist = np.hypot(point[:, None, 0] - foot[..., 0], point[:, None, 1] - foot[..., 1])
    rows = np.arange(len(point))
    i = np.argmin(dist, axis=1)
    s_here = cumulative[rows, i] + t[rows, i] * lengths[rows, i]
    remaining = total - s_here
    to_end = np.hypot(ends[:, 0] - point[:, 0], ends[:, 1] - point[:, 1])
    stand = (to_end <= params.goal_tolerance_m) | (
        (remaining <= params.goal_tolerance_m) & (to_end <= params.past_end_radius_m))
    s_t = np.minimum(s_here + np.maximum(params.lookahead_m, params.lookahead_time_s * speed),
                     total)
    j = np.maximum(np.sum(cumulative <= s_t[:, None], axis=1) - 1, 0)
    seg_len = np.where(lengths[rows, j] > 0, lengths[rows, j], 1.0)
    frac = np.clip((s_t - cumulative[rows, j]) / seg_len, 0.0, 1.0)
    target = starts[rows, j] + frac[:, None] * vectors[rows, j]
    direction = target - point
    norm = np.hypot(direction[:, 0], direction[:, 1])
    stand |= norm < 1e-9
    speed_pref = np.minimum(desired, np.sqrt(2.0 * params.stop_decel_mps2
                                             * np.maximum(remaining, to_end)))
    scale = np.where(stand, 0.0, speed_pref / np.where(norm > 1e-9, norm, 1.0))
    return np.asarray(direction * scale[:, None])


def test_compiled_preferred_velocities_equal_the_numpy_original(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Every decision of crowded rollouts (circle swaps of 5 with an ego: vehicles reaching
    and passing their paths' ends, standing, pushed aside) and of paths of different lengths
    (padded): the compiled preferred velocities are the numpy original's bit for bit."""
    from hybrid_planner.traffic import agents as agents_mod
    from hybrid_planner.traffic.scenes import circle_swap

    compiled = agents_mod._preferred_many
    calls = [0]

    def spy(*args: Any) -> Any:
        fast = compiled(*args)
        slow = preferred_many_reference(*args)
        assert fast.dtype == slow.dtype and fast.tobytes() == slow.tobytes()
        calls[0] += 1
        return fast

    monkeypatch.setattr(agents_mod, "_preferred_many", spy)
    for seed in range(2):
        agents = circle_swap(5, radius_m=4.0, rng=np.random.default_rng(seed))
        ego = EgoObservation(VehicleState(3.0, 10.2, 0.05, 1.2, 0.2), GEOM)
        rollout(TrafficModel(agents, params=TrafficParams()), 150, DT, ego=ego)
    long = TrafficAgent("long", VehicleState(0.0, 0.0, 0.0, 1.0), GEOM,
                        np.array([[1.0, 0.0], [3.0, 0.0], [3.0, 0.0], [5.0, 2.0], [5.0, 4.0]]),
                        1.5)
    short = _agent("short", (0.0, 6.0), (4.0, 6.0))
    rollout(TrafficModel([long, short]), 120, DT)
    assert calls[0] == 420
