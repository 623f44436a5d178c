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
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import Polygon

from hybrid_planner.planning import PlannerParams
from hybrid_planner.scenario.generate import generate_scenario
from hybrid_planner.sim.loop import SimParams, TimingParams, simulate

NO_DEADLINE = SimParams(timing=TimingParams(plan_time_limit_s=3600.0))


def _drive(environment: str, seed: int, index: int):  # type: ignore[no-untyped-def]
    scenario = generate_scenario(environment, seed, index)
    planner = PlannerParams.from_overrides(scenario.planner_overrides).replace(
        time_limit_s=3600.0)
    return scenario, simulate(scenario, seed=0, params=NO_DEADLINE, planner_params=planner)


@pytest.mark.slow  # ~8 s: its mechanisms are unit-tested in tests/test_passing_close.py
def test_regression_creeping_beside_a_box_at_six_centimetres_reaches_the_goal() -> None:
    _, r = _drive("unstructured", 913577, 49)
    assert r.outcome == "reached_goal" and r.collision is None and r.min_clearance_m > 0.0
    # no more than a few creep/stop changes (there were twenty before)
    stops = [b for b in r.behaviour if b.to == "safe_stop"]
    assert len(stops) <= 3, [(b.t, b.reason) for b in r.behaviour]


@pytest.mark.parametrize(("seed", "index"), [(913577, 9),
                                             pytest.param(913577, 13, marks=pytest.mark.slow),
                                             pytest.param(147535, 31, marks=pytest.mark.slow)])
def test_regression_ego_and_oncoming_car_that_wait_for_each_other_resolve(seed: int,
                                                                          index: int) -> None:
    scenario, r = _drive("semistructured", seed, index)
    assert r.outcome == "reached_goal" and r.collision is None
    assert [p for p in r.plans if p.reason == "give_way" and p.status == "FOUND"]
    # while it waited after giving way, the ego's footprint was inside its own lane (the
    # generator's roads are straight: the strip of half a lane either side of its path) ...
    (x0, y0), (x1, y1) = np.asarray(scenario.ego.path)[[0, -1]]
    u = np.array([x1 - x0, y1 - y0]) / math.hypot(x1 - x0, y1 - y0)
    n = np.array([-u[1], u[0]])
    half = 0.5 * scenario.road.lane_width  # type: ignore[union-attr]
    a, b = np.array([x0, y0]) - 5 * u, np.array([x1, y1]) + 5 * u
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
