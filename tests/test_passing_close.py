"""Returns beside what the ego already passes close by (issue 13, unstructured-s913577-0049).

A path followed 0.066 m beside a box: LiDAR range noise (sigma ~0.05 m) scattered returns into
the 0.05 m danger margin, the 0.02 m hard margin and into the car itself, scan after scan. The
danger check, the sensor speed limit, the velocity planner's corridor and the last guard each
took them for obstacles on the path, and every plan from there was INVALID_START even at the
fallback margin: ``creep`` <-> ``safe_stop`` twenty times, then ``stopped``. The fix (sim/danger.py
``approached``; sim/ladder.py's start rung) is checked here geometrically, against shapely
footprints (the drive itself: tests/test_campaign_regressions.py)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from shapely.geometry import Point, Polygon

from hybrid_planner.geometry import Pose
from hybrid_planner.planning import PlannerParams, PlanningProblem, PlanStatus, plan_path, warm_up
from hybrid_planner.sim.danger import (
    DangerParams,
    approached,
    assess,
    box_distance,
    contact_ahead,
    sample_polylines,
)
from hybrid_planner.sim.ladder import LadderParams, MarginLadder, start_map_margin
from hybrid_planner.vehicle import VehicleGeometry

G = VehicleGeometry()  # 3 m x 1.5 m, rear axle 0.5 m from the rear


def _straight(n: int = 49, length: float = 12.0) -> np.ndarray:
    s = np.linspace(0.0, length, n)
    return np.column_stack([s, np.zeros(n), np.zeros(n)])


def _grown(pose: np.ndarray, margin: float) -> Polygon:
    """The footprint at ``pose`` grown by ``margin`` (a mitred buffer of a box is the box)."""
    return Polygon(G.corners(*pose)).buffer(margin, join_style=2)


def test_box_distance_is_the_grown_footprint_test() -> None:
    rng = np.random.default_rng(4)
    poses = np.column_stack([rng.uniform(-2, 2, 5), rng.uniform(-2, 2, 5),
                             rng.uniform(-np.pi, np.pi, 5)])
    pts = rng.uniform(-5, 5, (400, 2))
    d = box_distance(poses, pts, G.length, G.width, G.rear_overhang)
    for i, pose in enumerate(poses):
        for margin in (0.0, 0.05, 0.3):
            fp = _grown(pose, margin)
            inside = np.array([fp.buffer(1e-9).contains(Point(p)) for p in pts])
            outside = np.array([not fp.buffer(-1e-9).contains(Point(p)) for p in pts])
            assert np.all(inside[d[i] <= margin - 1e-7])
            assert np.all(outside[d[i] > margin + 1e-7])
        # beside a side (not past a corner) it is the Euclidean distance to the footprint
        fp = Polygon(G.corners(*pose))
        c, s = np.cos(pose[2]), np.sin(pose[2])
        u = c * (pts[:, 0] - pose[0]) + s * (pts[:, 1] - pose[1])
        side = (u > -G.rear_overhang) & (u < G.length - G.rear_overhang) & (d[i] > 0)
        dist = np.array([fp.distance(Point(p)) for p in pts[side]])
        assert np.allclose(d[i][side], dist, atol=1e-9)


def test_returns_beside_a_parallel_path_are_not_approached() -> None:
    poses = _straight()
    # returns 0.01 m outside the left side, inside it, and 0.04 m outside (all within the
    # 0.05 m margin of the footprint where the ego is), along its length
    beside = np.array([[x, 0.75 + dv] for x in np.linspace(-0.4, 2.4, 8)
                       for dv in (0.01, -0.01, 0.04)])
    assert not approached(poses[0], poses, beside, G, 0.05).any()
    # a path that turns towards them approaches those beside the front half (the rear, which
    # swings out to the other side on a turn, leaves those beside it behind)
    turn = poses.copy()
    turn[:, 1] = 0.01 * turn[:, 0] ** 2
    turn[:, 2] = np.arctan(0.02 * turn[:, 0])
    got = approached(turn[0], turn, beside, G, 0.05)
    assert got[beside[:, 0] >= 1.0].all() and not got[beside[:, 0] < 0.5].any()
    # a return in front of the car, or farther than the margin, is always kept
    front = np.array([[2.52, 0.0], [5.0, 0.2], [1.0, 0.9]])
    assert approached(poses[0], poses, front, G, 0.05).all()
    # ... and the shapely view of the same: the parallel path never comes closer to them
    now = _grown(poses[0], 0.0)
    for p in beside:
        d_now = now.exterior.distance(Point(p)) * (1 if not now.contains(Point(p)) else -1)
        d_min = min(Polygon(G.corners(*q)).exterior.distance(Point(p))
                    * (1 if not Polygon(G.corners(*q)).contains(Point(p)) else -1)
                    for q in poses)
        assert d_min >= d_now - 1e-9


def test_danger_check_ignores_noise_off_what_the_ego_already_passes() -> None:
    poses = _straight()
    rng = np.random.default_rng(0)
    # a box side 0.066 m beside the car (1.6 m of it, as long as the car is beside it), seen
    # with 0.05 m range noise: the drive's scene
    side = np.column_stack([np.linspace(0.5, 2.1, 40), np.full(40, 0.816)])
    noisy = side + np.column_stack([np.zeros(40), rng.normal(0, 0.05, 40)])
    p = DangerParams()
    before = assess(poses, noisy, (), G, p, 0.3)  # what the loop saw before the fix
    assert before.blocked and before.hard
    after = assess(poses, noisy, (), G, p, 0.3, now=0)
    assert not after.blocked and not after.hard
    # a path that turns into the same box is blocked, for real
    turn = poses.copy()
    turn[:, 1] = 0.02 * turn[:, 0] ** 2
    turn[:, 2] = np.arctan(0.04 * turn[:, 0])
    d = assess(turn, side, (), G, p, 0.3, now=0)
    assert d.blocked and d.hard
    # and a box ahead of the car, as before
    ahead = side + np.array([5.0, -0.5])
    d = assess(poses, ahead, (), G, p, 0.3, now=0)
    assert d.blocked and d.hard


def test_last_guard_does_not_brake_for_a_return_inside_the_car_beside_it() -> None:
    """Regression: a noisy return inside the car's side made the straight-on guard brake at
    every step (no real return lies inside the car); one ahead of the front still brakes."""
    inside_side = np.array([[1.0, 0.74]])
    assert not contact_ahead((0.0, 0.0, 0.0), 1, 0.6, inside_side, G)
    assert contact_ahead((0.0, 0.0, 0.0), 1, 0.6, np.array([[2.49, 0.0]]), G)
    assert contact_ahead((0.0, 0.0, 0.0), 1, 0.6, np.array([[2.9, 0.3]]), G)


def test_ladder_plans_out_of_a_start_within_the_fallback_margin_of_noisy_returns() -> None:
    """Regression: returns 0.01-0.04 m beside the car (its true distance 0.066 m, the rest
    noise) made every plan INVALID_START, R_coll and the 0.05 m fallback alike."""
    warm_up()
    rng = np.random.default_rng(1)
    xs = np.linspace(2.5, 4.5, 30)  # beside the front half of the car (2.5 m long box)
    wall = np.column_stack([xs, 10.0 + 0.75 + 0.066 + rng.normal(0, 0.03, len(xs))])
    wall[::7, 1] = 10.0 + 0.75 + 0.02  # a few scattered into the fallback margin
    prob = PlanningProblem(start=Pose(2.0, 10.0, 0.0), goal=Pose(15.0, 8.0, 0.0),
                           bounds=(0, 0, 20, 20), points=wall)
    base = PlannerParams().replace(time_limit_s=0.8)
    old = plan_path(prob, base.replace(safety_margin_m=LadderParams().fallback_margin_m))
    assert old.status is PlanStatus.INVALID_START
    out = MarginLadder(base, LadderParams()).plan(prob)
    assert out.result.found and out.thin and out.margin_m == LadderParams().fallback_margin_m
    # the path keeps the fallback margin from every return farther than it from the start
    path = np.asarray(out.result.path)
    far = wall[box_distance(np.array([[2.0, 10.0, 0.0]]), wall, G.length, G.width,
                            G.rear_overhang)[0] > LadderParams().fallback_margin_m]
    d = box_distance(path, far, G.length, G.width, G.rear_overhang)
    assert d.min() > LadderParams().fallback_margin_m - 1e-6
    # and it never goes closer to the left-out ones than the start is (shapely, true wall)
    true_wall = Polygon([(2.5, 10.816), (4.5, 10.816), (4.5, 12), (2.5, 12)])
    assert min(Polygon(G.corners(*q)).distance(true_wall) for q in path) > 0.0


def test_ladder_backs_out_of_a_stop_three_centimetres_from_the_bounds() -> None:
    """Regression (unstructured-s777013-0041): the last guard stopped the car with a corner
    0.03 m from the bounds; the bounds keep 0.05 m at every rung, so every plan from there
    was INVALID_START for the rest of the drive. The start rung keeps the tight 0.02 m towards
    the (exactly known) bounds and, reverse allowed, backs out."""
    warm_up()
    # facing the top bound, the front bumper 0.03 m from it; the goal below
    start = Pose(10.0, 20.0 - 0.03 - (G.length - G.rear_overhang), np.pi / 2)
    prob = PlanningProblem(start=start, goal=Pose(10.0, 5.0, -np.pi / 2), bounds=(0, 0, 20, 20))
    base = PlannerParams().replace(time_limit_s=0.8)
    fallback = LadderParams().fallback_margin_m
    old = plan_path(prob, base.replace(safety_margin_m=fallback, reverse=True))
    assert old.status is PlanStatus.INVALID_START
    out = MarginLadder(base, LadderParams()).plan(prob, reverse=True)
    assert out.result.found and out.thin
    path = np.asarray(out.result.path)
    assert np.any(np.asarray(out.result.directions) < 0)  # it backs out first
    world = Polygon([(0, 0), (20, 0), (20, 20), (0, 20)])
    # every pose inside the bounds, at least the tight margin from them (shapely)
    tight = LadderParams().tight_start_margin_m
    for q in path:
        fp = Polygon(G.corners(*q))
        assert world.contains(fp) and world.exterior.distance(fp) >= tight - 1e-3


def test_ladder_backs_out_of_a_turned_stop_closer_to_the_bounds_than_the_tight_margin() -> None:
    """Regression (unstructured-s524287-0010): the last guard stopped the car turned 43 deg
    towards the right bound, its corner 0.022 m from it. The tight rung grows the footprint's
    corners by 0.02 m along both axes (0.028 m across the bound), so that start was invalid
    at every rung, and the ego stood from 6 s to the end. The start rung's margin towards the
    map is at most half the clearance the start keeps (``start_map_margin``)."""
    warm_up()
    yaw = 0.746
    corner = G.corners(0.0, 0.0, yaw)[:, 0].max()  # the right-most corner at x = 0
    start = Pose(20.0 - 0.022 - corner, 6.3, yaw)
    assert abs(20.0 - G.corners(start.x, start.y, yaw)[:, 0].max() - 0.022) < 1e-9
    prob = PlanningProblem(start=start, goal=Pose(13.2, 17.0, 1.49), bounds=(0, 0, 20, 20))
    base = PlannerParams().replace(time_limit_s=0.8)
    lp = LadderParams()
    old = plan_path(prob, base.replace(safety_margin_m=lp.fallback_margin_m, reverse=True,
                                       boundary_margin_m=lp.tight_start_margin_m))
    assert old.status is PlanStatus.INVALID_START
    assert abs(start_map_margin(prob, lp.tight_start_margin_m) - 0.011) < 1e-9
    out = MarginLadder(base, lp).plan(prob, reverse=True)
    assert out.result.found and out.thin
    # the answer says how close to the map it was allowed to come (the loop's map checks
    # keep to that on the plan's first metres: test_map_checks_keep_a_start_rungs_margin)
    assert out.map_margin_m is not None and abs(out.map_margin_m - 0.011) < 1e-9
    assert np.any(np.asarray(out.result.directions) < 0)  # it backs away from the bound
    world = Polygon([(0, 0), (20, 0), (20, 20), (0, 20)])
    for q in np.asarray(out.result.path):
        fp = Polygon(G.corners(*q))
        assert world.contains(fp) and world.exterior.distance(fp) >= 0.011 - 1e-3


def test_ladder_plans_out_of_a_start_within_the_fallback_margin_of_a_track_box() -> None:
    """Regression (unstructured-s980061-0018, on a loaded machine): forward plans timed out
    while the ego crept on, until it stood 0.03 m beside a static track's box (grown from
    several views, a little larger than the object); the start rung left out the returns
    within the margin but not the box, so every plan was INVALID_START and the drive ended
    ``stopped``. The box is left out too; its returns farther than the margin still hold the
    path off the object (shapely, the true box)."""
    warm_up()
    start = Pose(2.0, 10.0, 0.0)
    y0 = 10.0 + 0.5 * G.width + 0.03  # the track box's near side, 0.03 m beside the car
    box = np.array([[1.0, y0], [6.0, y0], [6.0, y0 + 1.0], [1.0, y0 + 1.0]])
    # the object's returns: its near side (0.05 m inside the track box), its front
    xs = np.linspace(1.2, 5.8, 24)
    pts = np.concatenate([np.column_stack([xs, np.full(len(xs), y0 + 0.05)]),
                          np.column_stack([np.full(6, 5.8), np.linspace(y0 + 0.1, y0 + 0.9, 6)])])
    prob = PlanningProblem(start=start, goal=Pose(15.0, 12.5, 0.0), bounds=(0, 0, 20, 20),
                           obstacles=(box,), points=pts)
    base = PlannerParams().replace(time_limit_s=0.8)
    lp = LadderParams()
    old = plan_path(replace(prob, points=pts[box_distance(
        np.array([[2.0, 10.0, 0.0]]), pts, G.length, G.width, G.rear_overhang)[0]
        > lp.fallback_margin_m]), base.replace(safety_margin_m=lp.fallback_margin_m))
    assert old.status is PlanStatus.INVALID_START  # the box alone makes it so
    out = MarginLadder(base, lp).plan(prob)
    assert out.result.found and out.thin and out.margin_m == lp.fallback_margin_m
    true_box = Polygon([(1.2, y0 + 0.05), (5.8, y0 + 0.05), (5.8, y0 + 0.95), (1.2, y0 + 0.95)])
    assert min(Polygon(G.corners(*q)).distance(true_box) for q in np.asarray(out.result.path)) \
        > 0.0
    # ... but never when what stands there is a vehicle (the loop then asks without the
    # start rung: unstructured-s980061-0035 turned into a B-ORCA car 0.001 m beside it)
    no_rung = MarginLadder(base, lp).plan(prob, start_rung=False)
    assert no_rung.result.status is PlanStatus.INVALID_START
    assert no_rung.margin_m == lp.fallback_margin_m


def test_map_checks_keep_a_start_rungs_margin() -> None:
    """A straight path 0.015 m beside the bounds crosses the map at the danger check's hard
    margin (0.02 m), not at a start rung's 0.011 m (unstructured-s524287-0010: the plan out
    of a stop 0.022 m from the bounds was flagged, re-planned and flagged every period)."""
    p = DangerParams()
    y = 20.0 - 0.5 * G.width - 0.015  # the footprint's side 0.015 m from y = 20
    ahead = np.array([[2.0 + 0.1 * k, y, 0.0] for k in range(40)])
    frame = sample_polylines([np.array([[0.0, 20.0], [30.0, 20.0]])], 0.1)
    d = assess(ahead, np.zeros((0, 2)), (), G, p, 0.3, frame, now=0)
    assert d.crosses_map and d.hard
    relieved = assess(ahead, np.zeros((0, 2)), (), G, p, 0.3, frame, now=0, map_margin_m=0.011)
    assert not relieved.crosses_map and not relieved.blocked
    # a larger map margin than the hard one changes nothing
    assert assess(ahead, np.zeros((0, 2)), (), G, p, 0.3, frame, now=0,
                  map_margin_m=0.5).crosses_map
