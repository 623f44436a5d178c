"""Drives of generated campaign scenes that failed, each a regression test of its fix.

The planner's wall-clock deadline is lifted (as in tests/test_identical_drives.py), so that a
drive is the same on a loaded machine as on an idle one; the campaigns ran with it.

- ``unstructured-s913577-0049`` (``stopped``): beside a box at 0.066 m, range noise put returns
  into every margin (and into the car); ``creep`` <-> ``safe_stop`` from 8 s to the end
  (sim/danger.py ``approached``, sim/ladder.py's start rung; tests/test_passing_close.py).
- ``semistructured-s913577-0009`` / ``-0013`` (``timeout``): at the lane-entry gate, the ego's
  nose near the lane line, the oncoming B-ORCA car stopped beside it and each waited for the
  other (sim/behaviour.py ``stalled_give_way_s``; tests/test_lane.py).
- ``semistructured-s147535-0031`` (``timeout``, the end-of-session fresh seed): the same, after
  a plan had failed (no path into the other lane any more): ``LaneView.standing_close``.
- ``unstructured-s524287-0010`` (``timeout``): stopped by the last guard turned 43 deg towards
  the bounds, a corner 0.022 m from them, closer than the start rung's tight margin allowed;
  ``stuck`` replans INVALID_START from 6 s to the end (sim/ladder.py ``start_map_margin``;
  tests/test_passing_close.py). Since the tracker's anchors (session 6) it timed out again:
  the start rung's plan (0.011 m from the map allowed) was flagged by the danger check's map
  test (0.02 m) every period; the map checks now keep to the rung's margin on its first
  metres, and the last guard follows the steering arc there (sim/loop.py ``map_margin``).
- ``unstructured-s524287-0073`` (``timeout``): near the goal, blocked by a box corner seen late,
  forward-only replans looped 20-27 m round the three boxes, twice, at the thin margin's
  creep speed; a plan with reverse allowed was 3.7 m with one cusp (sim/loop.py
  ``ClosedLoop.detour``, PredictionParams ``cusp_cost_m``).
- ``unstructured-s980061-0018`` (``stopped``, on a loaded machine): forward plans ran into the
  0.8 s deadline while the ego crept on, until it stood 0.03 m beside a static track's box;
  the start rung left that box in, every plan INVALID_START. The deadline is stood in for by
  an expansion budget (8,000, what the loaded machine's searches got), so that the test is the
  same on any machine. The start rung now leaves that box out (sim/ladder.py;
  tests/test_passing_close.py), and since ``ClosedLoop.detour`` the drive takes a reverse
  manoeuvre at 3 s instead of the loop that led there (13.2 s to the goal, 29.3 s before).
- ``unstructured-s429594-0017`` (``stopped``, this session's fresh seed, loaded machine): after
  plans that timed out, a B-ORCA car stood on the goal, tracked anew and too slow to count as
  moving; every plan INVALID_GOAL, ``safe_stop`` for 10 s, ``stopped`` 1 m short. An occupied
  goal is waited for (sim/behaviour.py ``after_plan``, ``PlanOutcome.goal_occupied``;
  tests/test_behaviour.py). Driven with an expansion budget of 6,000 in place of the deadline.
- ``unstructured-s20261224-0049`` (``timeout``, the lead's idle baseline of session 6): a
  B-ORCA car, pushed off its path round a box, stood on the ego's goal; the ego waited for the
  goal 0.7 m beside it, in the car's way, and the car waited for the ego, from 15 s to the end.
  Off a road, standing without a plan beside a vehicle that once moved and stands too, the ego
  gives way back along its trail (sim/behaviour.py ``Observation.vehicle_standing_close``,
  sim/loop.py ``ClosedLoop.trail_goals``; tests/test_behaviour.py).
- ``unstructured-s980061-0035`` (``collision``, found by a regression campaign of session 6
  without the deadline; on main 793dc89 too): yielding to a B-ORCA car that had just stopped
  (tracked as moving away for 1 s more), the ego, steering hard, ended 0.001 m beside it; the
  start rung left the car's returns and box within 0.05 m out as range noise, and the plan's
  first motion turned the ego into it. The start rung is not used when a vehicle (a track that
  moves or once moved) stands within the fallback margin of the start (sim/loop.py
  ``run_planner``, sim/ladder.py ``start_rung``; tests/test_passing_close.py): the ego waits.
- ``unstructured-s429594-0076`` (``timeout``, the same regression campaign; on main 793dc89
  too): as ``-0049``, a B-ORCA car stood on the goal and the waiting ego in its way, but the
  car was tracked anew there, too slow to count as moving: no vehicle for the ego. Waiting
  for an occupied goal, what stands on it within 1.5 m of the ego, it gives way too
  (sim/behaviour.py ``goal_wait``, ``Observation.goal_occupant_close``).
- ``semistructured-s1-0075`` (``collision``, the validation seed, since the tracker's anchors
  of session 6): giving way to an oncoming car, the ego drove a give-way planned 4 s before
  whose forward leg turned back towards the car (the plan keeps out of the traffic's next 2 s
  only); the danger check's static block 4 m ahead (the obstacle beyond the give-way's end)
  hid the car's returns in the leg's sweep (``by_traffic`` only when not blocked), the
  velocity planner saw the car only along the 1.45 m leg, up to its cusp, and nothing else
  stopped for a moving track: into the car, which B-ORCA had stopped, at 10.95 s. The ego
  now stops before any vehicle on its path that does not drive away (sim/loop.py
  ``traffic_stop``), and a give-way whose own piece runs into something is planned again from
  where the ego stands (sim/behaviour.py ``way_blocked``; tests/test_behaviour.py).
- ``unstructured-s429594-0017`` again (``timeout`` without the plan deadline since the
  tracker's anchors; reached at 31.0 s on 3788425): the B-ORCA car, lost behind the box for
  0.9 s, stopped with its body on the ego's goal and was re-tracked by the face the ego saw,
  2 m long and 0.1 m thin: the goal looked free (1.55 m^2 of the car on the goal footprint,
  none of its box) and the plan at 18.2 s was a 21 m loop round to it, driven with waits to
  the end. A track that once moved and stands is planned round by its full box
  (``Track.full_box``: 4 x 1.7 m there, IoU 0.65 with the car; sim/loop.py ``_replan``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from shapely.geometry import Polygon

from hybrid_planner.planning import PlannerParams
from hybrid_planner.scenario.generate import generate_scenario
from hybrid_planner.sim.lane import LaneParams
from hybrid_planner.sim.loop import SimParams, TimingParams, simulate

NO_DEADLINE = SimParams(timing=TimingParams(plan_time_limit_s=3600.0))


def _drive(environment: str, seed: int, index: int,  # type: ignore[no-untyped-def]
           max_expansions: int | None = None):
    scenario = generate_scenario(environment, seed, index)
    planner = PlannerParams.from_overrides(scenario.planner_overrides).replace(
        time_limit_s=3600.0)
    if max_expansions is not None:
        planner = planner.replace(max_expansions=max_expansions)
    return scenario, simulate(scenario, seed=0, params=NO_DEADLINE, planner_params=planner)


@pytest.mark.slow  # ~8 s: its mechanisms are unit-tested in tests/test_passing_close.py
def test_regression_creeping_beside_a_box_at_six_centimetres_reaches_the_goal() -> None:
    _, r = _drive("unstructured", 913577, 49)
    assert r.outcome == "reached_goal" and r.collision is None and r.min_clearance_m > 0.0
    # no more than a few creep/stop changes (there were twenty before)
    stops = [b for b in r.behaviour if b.to == "safe_stop"]
    assert len(stops) <= 3, [(b.t, b.reason) for b in r.behaviour]


@pytest.mark.parametrize(("seed", "index", "gives_way"), [
    (913577, 9, True),
    # since the tracker's anchors (issue 16, round 6) the ego waits for a gap at 2.2 s and
    # the oncoming car comes past at 10.8 s: the two never wait for each other any more
    pytest.param(913577, 13, False, marks=pytest.mark.slow),
    pytest.param(147535, 31, True, marks=pytest.mark.slow)])
def test_regression_ego_and_oncoming_car_that_wait_for_each_other_resolve(
        seed: int, index: int, gives_way: bool) -> None:
    scenario, r = _drive("semistructured", seed, index)
    assert r.outcome == "reached_goal" and r.collision is None
    given = [p for p in r.plans if p.reason == "give_way" and p.status == "FOUND"]
    assert bool(given) == gives_way
    if not gives_way:
        return
    # while it waited after giving way, the ego's footprint was inside its own lane (the
    # generator's roads are straight: the strip of half a lane either side of its path) ...
    (x0, y0), (x1, y1) = np.asarray(scenario.ego.path)[[0, -1]]
    u = np.array([x1 - x0, y1 - y0]) / math.hypot(x1 - x0, y1 - y0)
    n = np.array([-u[1], u[0]])
    half = 0.5 * scenario.road.lane_width  # type: ignore[union-attr]
    a, b = np.array([x0, y0]) - 5 * u, np.array([x1, y1]) + 5 * u
    # (the loop's own test of being in a lane: no footprint corner more than
    # LaneParams.lane_tolerance_m beyond its edge, sim/lane.out_of_lane)
    half += LaneParams().lane_tolerance_m
    lane = Polygon([a + half * n, b + half * n, b - half * n, a - half * n])
    g = scenario.ego.vehicle
    ego = r.agents[0].states
    wait = next(t.t for t in r.behaviour
                if t.reason == "gave way: waiting for the traffic to pass")
    st = ego[int(np.argmin(np.abs(ego[:, 0] - wait)))]
    assert lane.contains(Polygon(g.corners(st[1], st[2], st[3])))
    # ... and the oncoming car came past it (behind the ego along the road) before it went on
    car = next(ag for ag in r.agents if ag.id != "ego").states
    along_ego = np.interp(car[:, 0], ego[:, 0], (ego[:, 1:3] - [x0, y0]) @ u)
    assert np.any((car[:, 1:3] - [x0, y0]) @ u < along_ego)


def _bounds_clearance(scenario, states) -> float:  # type: ignore[no-untyped-def]
    """The least distance of the ego's footprint to the scenario bounds over ``states``
    (shapely)."""
    x0, y0, x1, y1 = scenario.bounds
    world = Polygon([(x0, y0), (x1, y0), (x1, y1), (x0, y1)])
    g = scenario.ego.vehicle
    assert all(world.contains(Polygon(g.corners(*st[1:4]))) for st in states)
    return min(world.exterior.distance(Polygon(g.corners(*st[1:4]))) for st in states)


@pytest.mark.slow  # ~3 s of CPU: the mechanism is unit-tested in tests/test_passing_close.py
def test_regression_stop_turned_two_centimetres_from_the_bounds_backs_out() -> None:
    scenario, r = _drive("unstructured", 524287, 10)
    assert r.outcome == "reached_goal" and r.collision is None
    # it had stood there (the last guard), then a stuck replan found a way out (since the
    # tracker's anchors, issue 16 round 6, it stops there turned 46 deg, 0.022 m from the
    # bound, and the start rung's plan drives forwards away along an arc: the map checks
    # keep to the rung's own map margin and the last guard follows the arc on its first
    # metres; before, the `map` check flagged that plan every period to the end)
    stuck = [p for p in r.plans if p.reason == "stuck"]
    assert stuck and stuck[0].status == "FOUND" and stuck[0].margin_m == 0.05
    assert not [p for p in r.plans if p.reason == "map"]
    assert _bounds_clearance(scenario, r.agents[0].states) > 0.0


def test_regression_long_forward_loop_near_the_goal_is_a_short_reverse_manoeuvre() -> None:
    scenario, r = _drive("unstructured", 524287, 73)
    assert r.outcome == "reached_goal" and r.collision is None and r.min_clearance_m > 0.0
    # (the loops drove 38.6 m and ran out of time at 40 s)
    assert r.sim_time_s < 25.0 and r.path_length_m < 20.0
    # the ego's footprint never met a box (shapely, the ground truth)
    boxes = [Polygon(o) for o in scenario.obstacle_polygons]
    g = scenario.ego.vehicle
    assert all(not Polygon(g.corners(*st[1:4])).intersects(b)
               for st in r.agents[0].states for b in boxes)
    # no more forward loops: every path followed is at most 2x its straight distance + 3 m
    # long, or has a cusp
    for path in r.paths[1:]:
        length = float(np.hypot(*np.diff(path[:, :2], axis=0).T).sum())
        straight = float(np.hypot(*(path[-1, :2] - path[0, :2])))
        assert length <= 2.0 * straight + 3.0 + 1e-6 or length < 8.0, (length, straight)


@pytest.mark.slow  # ~4 s of CPU: the mechanism is unit-tested in tests/test_passing_close.py
def test_regression_creep_to_a_track_box_after_timed_out_plans_plans_out_again() -> None:
    # (before the fix, the drive ended stopped with this budget, and with 12,000)
    _, r = _drive("unstructured", 980061, 18, max_expansions=8000)
    assert r.outcome == "reached_goal" and r.collision is None and r.min_clearance_m > 0.0
    assert not [p for p in r.plans if p.status == "INVALID_START"]


@pytest.mark.slow  # ~7 s of CPU: the transition is unit-tested in tests/test_behaviour.py
def test_regression_a_car_standing_on_the_goal_is_waited_for() -> None:
    # (before the fix, the drive ended stopped with this budget, and with 10,000)
    _, r = _drive("unstructured", 429594, 17, max_expansions=6000)
    assert r.outcome == "reached_goal" and r.collision is None and r.min_clearance_m > 0.0
    # it stood waiting (wait_for_gap) while plans found the goal occupied, never safe_stop
    # (since session 6's planner it was waiting already when the goal became occupied, so
    # no "goal occupied: waiting" transition is recorded; main 793dc89 asserted one)
    occupied = [p.t for p in r.plans if p.status == "INVALID_GOAL"]
    assert occupied and not [b for b in r.behaviour if b.to == "safe_stop"]
    assert all(any(b.t <= t and b.to == "wait_for_gap" for b in r.behaviour)
               for t in occupied)


def test_regression_ego_waiting_for_its_goal_in_the_way_of_the_car_on_it_gives_way() -> None:
    scenario, r = _drive("unstructured", 20261224, 49)
    assert r.outcome == "reached_goal" and r.collision is None
    # (since the tracker's anchors, issue 16 round 6, the car is tracked moving at 0.5-1 m/s
    # through 11-17 s and stands near the goal for 1 s at most: no standoff, no give-way
    # needed; the give-way off a road is unit-tested in tests/test_lane.py,
    # test_standing_close_off_a_road_is_the_same_test_and_the_give_way_goals_are_the_trail)
    # the car was not held for good: it left the goal and drove on to the end of its path
    # (left the scene there), or it still drives on when the ego arrives (since session 7's
    # stop before vehicles on the path the ego arrives at 33.3 s, the car at 0.8 m/s)
    car = next(a for a in r.agents if a.id == "crossing1")
    end = np.asarray(scenario.vehicles[0].path)[-1]
    assert (math.hypot(*(car.states[-1, 1:3] - end)) < 1.5 + car.length
            or car.states[-1, 4] > 0.5)
    # never touched (shapely footprints at every common step)
    assert _least_gap(scenario, r, "crossing1") > 0.0


def _least_gap(scenario: Any, r: Any, car_id: str) -> float:
    """The least distance between the ego's and the first traffic vehicle's footprints
    (shapely) over the steps both have."""
    ego = next(a for a in r.agents if a.id == "ego")
    car = next(a for a in r.agents if a.id == car_id)
    g, c = scenario.ego.vehicle, scenario.vehicles[0].vehicle
    n = min(len(ego.states), len(car.states))
    return min(Polygon(g.corners(*ego.states[i, 1:4])).distance(
        Polygon(c.corners(*car.states[i, 1:4]))) for i in range(n))


def test_regression_no_start_rung_beside_a_vehicle_so_no_turn_into_it() -> None:
    scenario, r = _drive("unstructured", 980061, 35)
    assert r.outcome == "reached_goal" and r.collision is None and r.min_clearance_m > 0.0
    # (since the tracker's anchors, issue 16 round 6, the ego yields to the car from 4.8 s
    # to 13.2 s and never comes that close: the start rung beside a vehicle is unit-tested
    # in tests/test_passing_close.py; here the drive stays collision-free)
    assert _least_gap(scenario, r, "leading1") > 0.0


def test_regression_waiting_for_the_goal_beside_a_car_tracked_anew_on_it_gives_way() -> None:
    _, r = _drive("unstructured", 429594, 76)
    assert r.outcome == "reached_goal" and r.collision is None and r.min_clearance_m > 0.0
    # (since the tracker's anchors, issue 16 round 6, the car leaves the goal while the ego
    # waits: no standoff, no give-way needed; the transition is unit-tested in
    # tests/test_behaviour.py, test_regression_waiting_for_the_goal_beside_what_stands_on_it_...)
    assert [p.t for p in r.plans if p.status == "INVALID_GOAL"]


def test_regression_a_give_way_that_turns_back_towards_the_oncoming_car_stops_and_replans() -> None:
    scenario, r = _drive("semistructured", 1, 75)
    assert r.outcome == "reached_goal" and r.collision is None and r.min_clearance_m > 0.0
    # never touched the oncoming car (shapely footprints at every common step)
    assert _least_gap(scenario, r, "oncoming1") > 0.0
    # the give-way, run into the car on its forward leg, was planned again from a standstill
    given = [p.t for p in r.plans if p.reason == "give_way" and p.status == "FOUND"]
    assert len(given) >= 2, given
    ego = r.agents[0].states
    again = ego[int(np.argmin(np.abs(ego[:, 0] - given[1]))), 4]
    assert abs(again) < 0.1


def test_regression_a_car_hidden_on_the_goal_but_its_face_is_planned_round_as_a_car() -> None:
    scenario, r = _drive("unstructured", 429594, 17)
    assert r.outcome == "reached_goal" and r.collision is None and r.min_clearance_m > 0.0
    assert _least_gap(scenario, r, "leading2") > 0.0
    # the goal was seen occupied when the car's face had become a standing track again
    # (18.2 s), instead of a 21 m loop round to the goal
    assert [p.t for p in r.plans if p.status == "INVALID_GOAL" and 18.0 <= p.t <= 19.0]
