"""B-ORCA traffic without deadlocks: circle swaps, oncoming pairs, a standing ego.

Every result is checked independently of the traffic module: footprints by shapely, arrival by
the footprint centre's distance to the path's end.
"""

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
    YieldParams,
    circle_swap,
    rollout,
)
from hybrid_planner.traffic.yielding import choose_preferred, frustrated_pairs
from hybrid_planner.vehicle import VehicleGeometry, VehicleState, step

GEOM = VehicleGeometry()
DT = 0.05
SWAP_STEPS = 800  # 40 s


def _polys(rows: np.ndarray) -> np.ndarray:
    return shapely.polygons(footprint_corners(rows[:, 1], rows[:, 2], rows[:, 3], GEOM.length,
                                              GEOM.width, GEOM.rear_overhang))


def _min_pair_distance(states: dict[str, np.ndarray], ids: list[str]) -> float:
    polys = {i: _polys(states[i]) for i in ids}
    return min(float(np.min(shapely.distance(polys[a], polys[b])))
               for k, a in enumerate(ids) for b in ids[k + 1:])


def _centre(rows: np.ndarray) -> np.ndarray:
    return rows[:, 1:3] + GEOM.center_offset * np.stack([np.cos(rows[:, 3]),
                                                         np.sin(rows[:, 3])], axis=1)


def _arrival_times(states: dict[str, np.ndarray], agents: list[TrafficAgent]) -> list[float]:
    out = []
    for a in agents:
        rows = states[a.id]
        near = np.nonzero(np.hypot(*(_centre(rows) - a.path[-1]).T) <= 0.5)[0]
        out.append(float(rows[near[0], 0]) if len(near) else math.inf)
    return out


def _swap(count: int, seed: int) -> list[TrafficAgent]:
    if seed == 0:
        return circle_swap(count)
    rng = np.random.default_rng(seed)
    return circle_swap(count, rotation_rad=float(rng.uniform(0, 2 * math.pi)), rng=rng,
                       speed_mps=1.5 if seed % 2 == 0 else 2.0)


def _check_swap(count: int, seed: int) -> None:
    agents = _swap(count, seed)
    out = rollout(TrafficModel(agents), SWAP_STEPS, DT)
    ids = [a.id for a in agents]
    if count > 1:
        assert _min_pair_distance(out.states, ids) > 0.0
    times = _arrival_times(out.states, agents)
    assert all(math.isfinite(t) for t in times), dict(zip(ids, times, strict=True))


# --- the freeze this layer removes ------------------------------------------------------------

def test_plain_borca_freezes_in_a_swap_of_six() -> None:
    """The reproduction: without the right-of-way layer six vehicles meeting in the middle
    stand still 6-8 m apart and nobody arrives (the behaviour issue 13 reported)."""
    agents = circle_swap(6)
    plain = TrafficParams(yielding=YieldParams(enabled=False))
    out = rollout(TrafficModel(agents, params=plain), 600, DT)
    speeds = np.array([out.states[a.id][:, 4] for a in agents])
    assert np.all(speeds[:, -200:] < 0.01)  # from 20 s to 30 s: all stand
    assert all(math.isinf(t) for t in _arrival_times(out.states, agents))


# --- circle swaps: every vehicle arrives within 40 s, no contact ------------------------------

# The default run keeps a sample (the hardest symmetric case, one perturbed one and one
# nudged by a last bit); the slow sets cover 2-8 vehicles, symmetric and with three
# perturbed seeds each, and the symmetric 6-8 nudged five ways each.
@pytest.mark.parametrize("count", [3, 8])
def test_symmetric_swap_resolves(count: int) -> None:
    _check_swap(count, 0)


def test_perturbed_swap_resolves() -> None:
    _check_swap(6, 2)


@pytest.mark.slow
@pytest.mark.parametrize("count", [2, 3, 4, 5, 6, 7, 8])
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_swaps_resolve_all_counts_and_seeds(count: int, seed: int) -> None:
    _check_swap(count, seed)


def _nudged(count: int, kind: str, size: float) -> list[TrafficAgent]:
    """The symmetric swap moved by a last-bit amount, the difference another CPU's float
    arithmetic makes: ``shift`` moves every other vehicle (and its path) by ``size`` m in x,
    ``rotate`` turns the whole scene by ``size`` rad about its centre, ``yaw`` turns each
    vehicle's heading by a different multiple of ``size`` rad."""
    out = []
    c = np.array([10.0, 10.0])
    rot = np.array([[math.cos(size), -math.sin(size)], [math.sin(size), math.cos(size)]])
    for k, a in enumerate(circle_swap(count)):
        s, path = a.state, np.array(a.path)
        if kind == "shift":
            e = size if k % 2 else -size
            s, path = VehicleState(s.x + e, s.y, s.yaw, s.speed), path + np.array([e, 0.0])
        elif kind == "rotate":
            p = rot @ (np.array([s.x, s.y]) - c) + c
            s, path = VehicleState(p[0], p[1], s.yaw + size, s.speed), (path - c) @ rot.T + c
        else:
            s = VehicleState(s.x, s.y, s.yaw + size * (k - count // 2), s.speed)
        out.append(TrafficAgent(a.id, s, a.geometry, path, a.desired_speed))
    return out


def _check_agents(agents: list[TrafficAgent], steps: int = SWAP_STEPS) -> None:
    out = rollout(TrafficModel(agents), steps, DT)
    ids = [a.id for a in agents]
    assert _min_pair_distance(out.states, ids) > 0.0
    times = _arrival_times(out.states, agents)
    assert all(math.isfinite(t) for t in times), dict(zip(ids, times, strict=True))


def test_nudged_symmetric_swap_resolves() -> None:
    """The symmetric scenes are knife edges (an exact tie decides which way each pair
    turns): a last-bit difference, as another CPU gives, must not decide whether the
    vehicles arrive. The eight-vehicle swap, every other vehicle moved by 1e-9 m."""
    _check_agents(_nudged(8, "shift", 1e-9))


@pytest.mark.slow
@pytest.mark.parametrize("count", [6, 7, 8])
@pytest.mark.parametrize(("kind", "size"), [("shift", 1e-9), ("shift", -1e-12),
                                            ("rotate", 1e-12), ("rotate", -1e-9),
                                            ("yaw", 1e-12)])
def test_nudged_symmetric_swaps_resolve(count: int, kind: str, size: float) -> None:
    """Five last-bit nudges of the symmetric swaps of 6, 7 and 8 vehicles: nobody freezes,
    every vehicle arrives, no contact. Within 80 s: the arrival times are chaotic in the
    nudge (the last of 8 arrives after 29-60 s; 13 of the 15 scenes are done within 40 s)."""
    _check_agents(_nudged(count, kind, size), 2 * SWAP_STEPS)


def test_swap_is_deterministic() -> None:
    one = rollout(TrafficModel(_swap(5, 2)), 300, DT)
    two = rollout(TrafficModel(_swap(5, 2)), 300, DT)
    for key in one.states:
        assert np.array_equal(one.states[key], two.states[key])


# --- the rules, one at a time ----------------------------------------------------------------

def _one_step(preferred: np.ndarray, ref: np.ndarray, yaw: np.ndarray, velocity: np.ndarray,
              n_agents: int, rank: list[int], params: YieldParams | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
    b = len(ref)
    offs = np.tile(np.array([-1.0, 0.0, 1.0]), (b, 1))
    return choose_preferred(preferred, ref, yaw, velocity, offs, np.full(b, 0.95),
                            np.full(b, 0.75), n_agents, np.array(rank), 12.0, None,
                            params if params is not None else YieldParams())


def test_oncoming_pair_both_turn_right() -> None:
    ref = np.array([[0.0, 0.0], [10.0, 0.3]])
    pref = np.array([[1.5, 0.0], [-1.5, 0.0]])
    out, action = _one_step(pref, ref, np.array([0.0, math.pi]), pref.copy(), 2, [0, 1])
    assert list(action) == [2, 2]
    # Eastbound turns south (right), westbound north (its right).
    assert out[0, 1] < 0 and out[1, 1] > 0
    assert np.hypot(*out[0]) == pytest.approx(1.5)


def test_lower_rank_gives_way_at_a_crossing() -> None:
    """Two vehicles heading for the same point: the higher-ranked one goes, the other waits;
    swapping the ranks swaps the roles (the id order is the symmetry breaker)."""
    ref = np.array([[0.0, 0.0], [5.0, -5.0]])
    pref = np.array([[1.5, 0.0], [0.0, 1.5]])
    yaw = np.array([0.0, math.pi / 2])
    out, action = _one_step(pref, ref, yaw, pref.copy(), 2, [0, 1])
    assert list(action) == [0, 1] and np.all(out[1] == 0.0) and np.all(out[0] == pref[0])
    out, action = _one_step(pref, ref, yaw, pref.copy(), 2, [1, 0])
    assert list(action) == [1, 0] and np.all(out[0] == 0.0)


def test_nobody_waits_for_traffic_that_passes_behind() -> None:
    ref = np.array([[0.0, 0.0], [-4.0, -5.0]])
    pref = np.array([[1.5, 0.0], [0.0, 1.5]])
    _, action = _one_step(pref, ref, np.array([0.0, math.pi / 2]), pref.copy(), 2, [1, 0])
    assert list(action) == [0, 0]


def test_gives_way_to_the_ego_only_when_asked_and_never_to_a_standing_one() -> None:
    ref = np.array([[0.0, 0.0], [5.0, -5.0]])
    pref = np.array([[1.5, 0.0]])
    yaw = np.array([0.0, math.pi / 2])
    moving, standing = np.array([[1.5, 0.0], [0.0, 1.5]]), np.array([[1.5, 0.0], [0.0, 0.0]])
    _, action = _one_step(pref, ref, yaw, moving, 1, [0])
    assert list(action) == [0]  # default: ORCA (full responsibility) handles the ego
    asked = YieldParams(give_way_to_ego=True)
    _, action = _one_step(pref, ref, yaw, moving, 1, [0], asked)
    assert list(action) == [1]
    _, action = _one_step(pref, ref, yaw, standing, 1, [0], asked)
    assert list(action) == [0]


def test_frustrated_pair_lower_rank_gives_way() -> None:
    """Two vehicles side by side (2.2 m apart, heading east), each wanting to turn across the
    other (the left one to the right, the right one to the left), each refused its turn by
    ORCA for 2 s: the lower-ranked one gives way to the other, whichever side it drives on;
    not before the 2 s, and nobody gives way to a standing vehicle."""
    ref = np.array([[0.0, 2.2], [0.0, 0.0]])
    yaw = np.zeros(2)
    pref = 1.0 * np.array([[math.cos(-1.0), math.sin(-1.0)], [math.cos(1.0), math.sin(1.0)]])
    chosen = np.array([[0.6, 0.0], [0.6, 0.0]])  # ORCA: straight on
    speed = np.array([0.6, 0.6])
    vel = np.array([[0.6, 0.0], [0.6, 0.0]])
    offs = np.tile(np.array([-1.0, 0.0, 1.0]), (2, 1))
    rad = np.full(2, 0.95)
    wedge = np.full(2, math.atan(0.5))

    def call(rank: list[int], memory: float, spd: np.ndarray = speed
             ) -> tuple[np.ndarray, np.ndarray]:
        v = vel * (spd / speed)[:, None]
        return frustrated_pairs(pref, chosen, spd, ref, yaw, v, offs, rad, 2, np.array(rank),
                                12.0, wedge, np.full(2, memory), 0.05, YieldParams())

    memory, give_way = call([0, 1], 0.0)
    assert list(give_way) == [-1, -1] and np.allclose(memory, 0.05)
    memory, give_way = call([0, 1], 2.0)
    assert list(give_way) == [-1, 0] and np.all(memory == 0.0)
    _, give_way = call([1, 0], 2.0)
    assert list(give_way) == [1, -1]
    # A vehicle whose ORCA velocity is its preferred one, within its turn, is not refused.
    free = np.array([[math.cos(-math.atan(0.5)), math.sin(-math.atan(0.5))],
                     [math.cos(math.atan(0.5)), math.sin(math.atan(0.5))]])
    memory, give_way = frustrated_pairs(pref, free, speed, ref, yaw, vel, offs, rad, 2,
                                        np.array([0, 1]), 12.0, wedge, np.full(2, 2.0), 0.05,
                                        YieldParams())
    assert list(give_way) == [-1, -1] and np.all(memory == 0.0)
    # The higher-ranked one stands: waiting for it would not help; nobody gives way.
    _, give_way = call([0, 1], 2.0, np.array([0.0, 0.6]))
    assert list(give_way) == [-1, -1]


def test_disabled_layer_changes_nothing() -> None:
    agents = circle_swap(4)
    plain = TrafficModel(agents, params=TrafficParams(yielding=YieldParams(enabled=False)))
    decision = plain.plan(plain.initial_states(), None, DT)
    states = plain.initial_states()
    assert np.allclose(decision.preferred[0], 1.5 * np.array([-1.0, 0.0]), atol=1e-9)
    assert set(decision.ids) == set(states)


def test_params_validate() -> None:
    with pytest.raises(ValueError):
        YieldParams(horizon_s=0.0)
    with pytest.raises(ValueError):
        YieldParams(wait_horizon_s=1.0)  # shorter than the horizon
    with pytest.raises(ValueError):
        YieldParams(keep_right_deg=95.0)


# --- a missed goal, a nose-to-nose pair ------------------------------------------------------

def test_missed_goal_is_reached_not_circled() -> None:
    """A vehicle that passes 1.5 m beside its path's end comes back and stands there (it
    used to circle round it at its tightest turn for ever)."""
    agent = TrafficAgent("a", VehicleState(10.0, 11.5, 0.0, 2.0), GEOM,
                         np.array([[0.0, 10.0], [11.0, 10.0]]), 2.0)
    out = rollout(TrafficModel([agent]), 300, DT)
    rows = out.states["a"]
    assert rows[-1, 4] == 0.0
    assert float(np.hypot(*(_centre(rows)[-1] - agent.path[-1]))) <= 0.5


def test_nose_to_nose_pair_backs_out() -> None:
    """Two cars stand nose to nose at an angle (a state a six-vehicle swap ran into), each
    wanting to go past the other: no forward velocity is safe for either, so ORCA alone
    leaves them there; with the layer one backs up and both arrive."""
    def car(name: str, x: float, y: float, yaw: float, goal: tuple[float, float]
            ) -> TrafficAgent:
        centre = np.array([x, y]) + GEOM.center_offset * np.array([math.cos(yaw),
                                                                   math.sin(yaw)])
        return TrafficAgent(name, VehicleState(x, y, yaw, 0.0), GEOM,
                            np.stack([centre, np.array(goal)]), 2.0)

    a = car("a", 7.83, 11.26, 0.32, (17.0, 10.5))
    b = car("b", 13.09, 12.32, 2.75, (3.0, 9.5))
    d0 = float(shapely.distance(shapely.Polygon(GEOM.corners(7.83, 11.26, 0.32)),
                                shapely.Polygon(GEOM.corners(13.09, 12.32, 2.75))))
    assert d0 < 0.6  # they start close, noses facing
    plain = rollout(TrafficModel([a, b], params=TrafficParams(
        yielding=YieldParams(enabled=False))), 600, DT)
    assert not any(math.isfinite(t) for t in _arrival_times(plain.states, [a, b]))
    out = rollout(TrafficModel([a, b]), 600, DT)
    assert _min_pair_distance(out.states, ["a", "b"]) > 0.0
    assert all(math.isfinite(t) for t in _arrival_times(out.states, [a, b]))
    assert any(np.min(out.states[k][:, 4]) < 0.0 for k in ("a", "b"))  # someone reversed


# --- the ego: non-cooperating, standing in the way -------------------------------------------

def test_traffic_gets_round_an_ego_standing_in_its_way() -> None:
    """head_on.yaml style: the ego stands on the oncoming vehicle's path in an open area; the
    vehicle drives round it and reaches its path's end."""
    agent = TrafficAgent("t", VehicleState(24.0, 10.0, math.pi, 1.0), GEOM,
                         np.array([[23.0, 10.0], [3.0, 10.0]]), 1.0)
    ego = EgoObservation(VehicleState(8.0, 10.0, 0.0, 0.0), GEOM)
    out = rollout(TrafficModel([agent]), 800, DT, ego=ego)
    d = float(np.min(shapely.distance(_polys(out.states["t"]), _polys(out.states["ego"]))))
    assert d > 0.0
    assert math.isfinite(_arrival_times(out.states, [agent])[0])


def test_traffic_waits_for_an_ego_blocking_the_lane_then_goes_when_it_backs_off() -> None:
    """blocked_lane_oncoming.yaml style: the ego has pulled into the oncoming lane (between
    road boundaries) to pass a parked box and stands there; no room to pass, so the vehicle
    stops short of it; once the ego backs off into its own lane, the vehicle goes on and
    reaches its path's end. No contact with the ego, the box or the boundaries."""
    bounds = [np.array([[0.0, 8.0], [30.0, 8.0]]), np.array([[0.0, 12.0], [30.0, 12.0]])]
    box = np.array([[10.75, 8.3], [13.25, 8.3], [13.25, 9.7], [10.75, 9.7]])
    agent = TrafficAgent("t", VehicleState(24.0, 11.0, math.pi, 1.5), GEOM,
                         np.array([[23.0, 11.0], [2.0, 11.0]]), 1.5)

    def ego_at(t: float) -> VehicleState:
        # Stands for 10 s, then backs off over 5 s into its own lane (y = 9) behind the box.
        f = min(max((t - 10.0) / 5.0, 0.0), 1.0)
        speed = -1.0 if 0.0 < f < 1.0 else 0.0
        return VehicleState(11.0 - 5.0 * f, 10.6 - 1.6 * f, 0.0, speed)

    model = TrafficModel([agent], static_polygons=[box], boundaries=bounds)
    states = model.initial_states()
    rows_t, rows_e = [], []
    for k in range(1200):
        t = k * DT
        ego_state = ego_at(t)
        controls = model.decide(states, EgoObservation(ego_state, GEOM), DT)
        states = {"t": step(states["t"], *controls["t"], DT, GEOM, agent.limits)}
        s = states["t"]
        rows_t.append([t + DT, s.x, s.y, s.yaw, s.speed])
        e = ego_at(t + DT)
        rows_e.append([t + DT, e.x, e.y, e.yaw, e.speed])
    rt, re = np.array(rows_t), np.array(rows_e)
    pt, pe = _polys(rt), _polys(re)
    assert float(np.min(shapely.distance(pt, pe))) > 0.0
    assert float(np.min(shapely.distance(pt, shapely.Polygon(box)))) > 0.0
    for line in shapely.linestrings(bounds):
        assert float(np.min(shapely.distance(pt, line))) > 0.0
    # While the ego blocks the lane the vehicle is held up (it stays east of the ego) ...
    during = rt[:, 0] < 10.0
    assert np.all(_centre(rt)[during, 0] > 13.0)
    # ... and after the ego has backed off it passes and arrives.
    assert math.isfinite(_arrival_times({"t": rt}, [agent])[0])
