"""Scenes with many objects and known answers (issue 16): cars a few decimetres apart, a car
behind another's corner, a passing ego beside parked cars, crossing and side-by-side movers.
Ownership of every return is checked against the true outlines with shapely."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import LineString, Point, Polygon

from hybrid_planner.geometry import Pose, rectangle_corners
from hybrid_planner.perception import DetectionParams, Tracker, TrackerParams, detect
from hybrid_planner.perception.tracking import Track
from hybrid_planner.sensing import LidarParams, scan, world_segments

NOISE = 0.02
LIDAR = LidarParams(noise_std_m=NOISE)
DPARAMS = DetectionParams.for_sensor(LIDAR.resolution_deg, NOISE)


def owner(points: np.ndarray, cars: list[np.ndarray], tol: float = 0.1) -> np.ndarray:
    """Index of the car outline each return lies on (-1: none within ``tol``)."""
    polys = [Polygon(c).exterior for c in cars]
    out = np.full(len(points), -1)
    for i, p in enumerate(points):
        d = [poly.distance(Point(p)) for poly in polys]
        k = int(np.argmin(d))
        if d[k] <= tol:
            out[i] = k
    return out


def detections_per_car(ego: Pose, cars: list[np.ndarray], seed: int = 0) -> tuple[list, list]:
    """For one scan: the set of cars each detection holds returns of, and the number of
    detections (with >= 2 of its returns) each car is seen in."""
    rng = np.random.default_rng(seed)
    s = scan(ego, world_segments(footprints=cars), LIDAR, rng)
    dets = detect(s.points, DPARAMS, origin=s.origin)
    holders = [set(owner(d.points, cars).tolist()) - {-1} for d in dets]
    per_car = []
    for k in range(len(cars)):
        per_car.append(sum(int((owner(d.points, cars) == k).sum() >= 2) for d in dets))
    return holders, per_car


@pytest.mark.parametrize("ego_x", [-6.0, -2.0, 2.0, 6.0])
def test_two_cars_nose_to_tail_0_4_m_apart_are_two_detections(ego_x: float) -> None:
    # A row beside the lane, 0.4 m between the cars: at 3-8 m gap(r) is 0.4-0.8 m, so the
    # Euclidean threshold alone would join them; the empty bins through the gap (or the
    # farther end face seen through it) separate them.
    a = rectangle_corners(-2.45, 3.4, 4.5, 1.8, 0.0)
    b = rectangle_corners(2.45, 3.4, 4.5, 1.8, 0.0)
    holders, per_car = detections_per_car(Pose(ego_x, 0.0, 0.0), [a, b], seed=int(ego_x) + 7)
    assert all(len(h) <= 1 for h in holders)
    assert per_car == [1, 1]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_car_behind_a_cars_corner_is_its_own_detection(seed: int) -> None:
    # The near car's corner hides part of the far car's side; the far car's returns on both
    # sides of the near car stay one detection, the near car another.
    near = rectangle_corners(5.0, 0.6, 4.0, 1.8, math.radians(35.0))
    far = rectangle_corners(8.2, 1.5, 4.5, 1.8, math.radians(95.0))
    holders, per_car = detections_per_car(Pose(0.0, 0.0, 0.0), [near, far], seed=seed)
    assert all(len(h) <= 1 for h in holders)
    assert per_car == [1, 1]


def aisle(gaps: tuple[float, ...], y_near: float = 2.2) -> list[np.ndarray]:
    """A row of 4.5 m x 1.8 m cars nose to tail from x = -8, its near side at y_near."""
    cars, x = [], -8.0
    for gap in (*gaps, 0.0):
        cars.append(rectangle_corners(x + 2.25, y_near + 0.9, 4.5, 1.8, 0.0))
        x += 4.5 + gap
    return cars


def run(cars_at, n: int, dt: float, ego_speed: float, seed: int) -> list[tuple[Track, ...]]:
    rng = np.random.default_rng(seed)
    tracker = Tracker(TrackerParams())
    out = []
    for k in range(n):
        t = k * dt
        s = scan(Pose(-4.0 + ego_speed * t, -0.8, 0.0), world_segments(footprints=cars_at(t)),
                 LIDAR, rng)
        out.append(tracker.update(detect(s.points, DPARAMS, origin=s.origin), t))
    return out


@pytest.mark.parametrize("seed", [0, 1])
def test_parked_cars_seen_from_a_passing_ego_stay_at_speed_zero(seed: int) -> None:
    cars = aisle((0.4, 1.2, 0.8))
    history = run(lambda t: cars, 30, 0.1, 2.0, seed)
    reports = [tr for tracks in history for tr in tracks if tr.time_since_update_s == 0]
    on_cars = [tr for tr in reports if (owner(tr.points, cars) >= 0).all()]
    assert len(on_cars) > 60
    assert not any(tr.is_moving for tr in on_cars)
    assert max(tr.speed for tr in on_cars) == 0.0  # reported velocity of a static track
    assert max(tr.motion_confidence for tr in on_cars) < 1.0
    # Boxes never reach into the lane beside the row (free space seen by the sensor) by
    # more than the noise and a heading error of about 1 deg over the 4.5 m side.
    for tr in on_cars:
        assert tr.box.corners()[:, 1].min() > 2.2 - 0.15


def test_parked_cars_seen_from_one_side_get_a_car_deep_box_behind_the_face() -> None:
    # The ego sees only the row's near sides (and the ends through the gaps): the hidden
    # depth grows away from the sensor to hidden_depth_m (1.7 m), so a track covers its car
    # (shapely IoU) instead of being a 0.1 m sliver along the face, and it never reaches
    # into the lane the sensor saw free.
    cars = aisle((0.4, 1.2, 0.8))
    history = run(lambda t: cars, 30, 0.1, 2.0, 5)
    polys = [Polygon(c) for c in cars]
    ious = []
    for k, tracks in enumerate(history):
        ego = np.array([-4.0 + 2.0 * 0.1 * k, -0.8])
        for tr in tracks:
            lab = owner(tr.points, cars)
            if tr.time_since_update_s > 0 or tr.hits < 5 or not (lab >= 0).all():
                continue
            car = int(lab[0])
            if np.hypot(*(cars[car] - ego).T).max() > 9.0:
                continue  # part of the car out of the sensor's 10 m range
            box = Polygon(tr.box.corners())
            ious.append(box.intersection(polys[car]).area / box.union(polys[car]).area)
            assert tr.box.corners()[:, 1].min() > 2.2 - 0.15
            assert tr.box.corners()[:, 1].max() < 2.2 + 1.8 + 0.15  # no deeper than the car
    assert len(ious) > 20
    assert min(ious) > 0.7 and float(np.median(ious)) > 0.85


def test_crossing_car_velocity_converges_within_a_second() -> None:
    speed, yaw = 1.5, math.radians(90.0)

    def cars_at(t: float) -> list[np.ndarray]:
        return [rectangle_corners(2.0, -6.0 + speed * t, 4.5, 1.8, yaw)]

    history = run(cars_at, 12, 0.1, 0.0, 3)
    seen = [tr for tr in history[-1] if tr.time_since_update_s == 0 and tr.points.shape[0] > 5]
    assert len(seen) == 1
    tr = seen[0]
    assert tr.is_moving and tr.motion_confidence >= 1.0
    truth = speed * np.array([math.cos(yaw), math.sin(yaw)])
    assert np.hypot(*(np.array(tr.velocity) - truth)) < 0.2


def test_a_car_first_seen_standing_reports_its_speed_once_it_drives_off() -> None:
    # The car stands for 2 s beside the passing ego, then drives on at 1 m/s for 3 s: the
    # track it got while standing keeps its id, stays at speed 0 while the car stands, and
    # reports the car's velocity (within 0.2 m/s) from 1.5 s after the start.
    def cars_at(t: float) -> list[np.ndarray]:
        return [rectangle_corners(2.0 + 1.0 * max(0.0, t - 2.0), 4.0, 4.5, 1.8, 0.0)]

    history = run(cars_at, 50, 0.1, 0.5, 6)
    ids = set()
    for k, tracks in enumerate(history):
        t = k * 0.1
        seen = [tr for tr in tracks if tr.time_since_update_s == 0 and tr.points.shape[0] > 5]
        assert len(seen) == 1, t
        tr = seen[0]
        ids.add(tr.id)
        if t <= 2.0:
            assert not tr.is_moving and tr.speed == 0.0
        elif t >= 3.5:
            assert tr.is_moving, t
            assert np.hypot(tr.velocity[0] - 1.0, tr.velocity[1]) < 0.2, (t, tr.velocity)
    assert len(ids) == 1


def test_association_never_swaps_two_nearby_cars() -> None:
    # Two cars side by side 0.6 m apart, one overtaking the other at 1 m/s more: every
    # track keeps to the car whose returns it started with.
    def cars_at(t: float) -> list[np.ndarray]:
        return [rectangle_corners(2.0 + 1.0 * t, 4.0, 4.5, 1.8, 0.0),
                rectangle_corners(0.0 + 2.0 * t, 6.4, 4.5, 1.8, 0.0)]

    history = run(cars_at, 30, 0.1, 0.0, 4)
    car_of: dict[int, int] = {}
    for k, tracks in enumerate(history):
        cars = cars_at(k * 0.1)
        for tr in tracks:
            if tr.time_since_update_s > 0 or tr.points.shape[0] < 3:
                continue
            lab = owner(tr.points, cars)
            assert len(set(lab.tolist()) - {-1}) <= 1
            major = int(np.bincount(lab[lab >= 0]).argmax())
            assert car_of.setdefault(tr.id, major) == major
    assert set(car_of.values()) == {0, 1}


def test_a_dropped_bin_does_not_split_a_car_when_the_sensor_has_dropout() -> None:
    car = rectangle_corners(5.0, 2.0, 4.5, 1.8, math.radians(20.0))
    s = scan(Pose(0.0, 0.0, 0.0), world_segments(footprints=[car]), LidarParams())
    keep = np.ones(s.n_points, dtype=bool)
    keep[s.n_points // 2] = False  # one bin in the middle of the car returns nothing
    pts = s.points[keep]
    assert len(detect(pts, DetectionParams.for_sensor(1.0, 0.0), origin=s.origin)) == 2
    dets = detect(pts, DetectionParams.for_sensor(1.0, 0.0, dropout=0.05), origin=s.origin)
    assert len(dets) == 1
    # Edges next to a possibly dropped (empty) bin are not trusted as the car's ends.
    assert dets[0].edge_points.shape[0] == 0


@pytest.mark.parametrize("seed", [3, 4])
def test_every_detection_box_is_the_l_shape_fit_of_its_returns_and_edges_are_its_ends(
        seed: int) -> None:
    # detect fits all pieces of a scan in one compiled call: each box must be exactly what
    # fit_lshape gives for that detection's returns, and each silhouette edge one of the
    # detection's two end returns in bearing order.
    from hybrid_planner.perception import fit_lshape

    rng = np.random.default_rng(seed)
    cars = [*aisle((0.4, 1.0, 2.0)), rectangle_corners(4.0, -5.5, 4.4, 1.8, 0.7),
            rectangle_corners(-6.0, -6.0, 0.3, 0.3, 0.0)]  # and a pole
    s = scan(Pose(-3.0, -0.5, 0.1), world_segments(footprints=cars), LIDAR, rng)
    dets = detect(s.points, DPARAMS, origin=s.origin)
    assert len(dets) >= 5
    for d in dets:
        ref = fit_lshape(d.points, DPARAMS.angle_step_deg, refine=DPARAMS.refine,
                         min_extent_m=DPARAMS.min_extent_m)
        assert d.box == ref
        rel = d.points - np.asarray(s.origin)
        bearing = np.unwrap(np.sort(np.arctan2(rel[:, 1], rel[:, 0])))
        for e in d.edge_points:
            b = math.atan2(e[1] - s.origin[1], e[0] - s.origin[0])
            ends = (bearing[0], bearing[-1]) if np.ptp(bearing) < math.pi else ()
            assert any(abs(math.remainder(b - x, 2 * math.pi)) < 1e-12 for x in ends)


def test_the_compiled_association_equals_its_plain_python_form() -> None:
    # The tracker's kernels (perception/_track_kernels.py) run as plain Python without
    # numba: both forms must give the same costs and measurements on a real update.
    from hybrid_planner.perception import _track_kernels as tk
    from hybrid_planner.perception.tracking import _detection_tables

    cars = aisle((0.4, 1.0))
    rng = np.random.default_rng(5)
    tracker = Tracker(TrackerParams())
    for i in range(6):
        s = scan(Pose(-4.0 + 0.2 * i, -0.5, 0.0), world_segments(footprints=cars), LIDAR, rng)
        dets = detect(s.points, DPARAMS, origin=s.origin)
        tracker.update(dets, 0.1 * i)
    states = tracker._states
    # every track given a young track's reach (2.5 m), so that its gate is tried too
    table = np.array([[st.x[0], st.x[1], st.length, st.width, st.yaw, float(st.structure),
                       float(st.hits), *st.anchor, 2.5] for st in states])
    args = (table, *_detection_tables(dets), 1.5, 0.3, math.cos(math.radians(40)), 3.0, 0.3,
            0.3, 0.1, 1e9, 0.5)
    cost, meas = tk.associate(*args)
    if not hasattr(tk.associate, "py_func"):
        pytest.skip("numba is not installed: the kernels are the plain Python form")
    tk_py = {name: getattr(tk, name).py_func for name in ("associate", "measure", "end_gap")}
    import unittest.mock as mock

    with mock.patch.object(tk, "measure", tk_py["measure"]), \
            mock.patch.object(tk, "end_gap", tk_py["end_gap"]):
        cost_py, meas_py = tk_py["associate"](*args)
    np.testing.assert_allclose(cost_py, cost, rtol=0, atol=1e-12)
    np.testing.assert_allclose(meas_py, meas, rtol=0, atol=1e-12)
    assert (cost < 1e9).sum() >= len(cars)  # every car's track has its detection in gate


def test_the_free_space_of_a_scan_is_its_ranges() -> None:
    # FreeSpace (built by detect from the returns alone): each bin is free up to its return,
    # an empty bin up to the sensor's range.
    cars = aisle((0.4, 1.2))
    s = scan(Pose(-3.0, -0.8, 0.3), world_segments(footprints=cars), LIDAR,
             np.random.default_rng(4))
    dets = detect(s.points, DPARAMS, origin=s.origin)
    free = dets[0].free_space
    assert free is not None and all(d.free_space is free for d in dets)
    n = free.ranges.shape[0]
    assert n == 360
    for a, r, h in zip(s.angles, s.ranges, s.hit, strict=True):
        k = round((a - free.bearing0) / free.resolution) % n
        assert abs(((free.bearing0 + k * free.resolution) - a + math.pi) % (2 * math.pi)
                   - math.pi) < 1e-9
        assert free.ranges[k] == pytest.approx(r if h else LIDAR.range_m, abs=1e-12)


@pytest.mark.parametrize("seed", [5, 6])
def test_a_partly_seen_car_gets_a_car_sized_full_box_only_in_space_the_sensor_did_not_see(
        seed: int) -> None:
    # The row's last cars reach beyond the sensor's 10 m range: the box of the part seen is
    # a piece of the car; full_box grows it to a car's size (4.0 m x 1.7 m) away from the
    # end seen, but only where no ray of the scan went through free space (checked here
    # with shapely on the scan's own rays), and it always contains the box.
    cars = aisle((0.4, 1.2, 0.8, 1.0))
    polys = [Polygon(c) for c in cars]
    rng = np.random.default_rng(seed)
    tracker = Tracker(TrackerParams())
    full_iou, box_iou, worst = [], [], 0.0
    for k in range(30):
        t = 0.1 * k
        s = scan(Pose(-4.0 + 2.0 * t, -0.8, 0.0), world_segments(footprints=cars), LIDAR, rng)
        tracks = tracker.update(detect(s.points, DPARAMS, origin=s.origin), t)
        rays = [LineString([s.origin, s.origin + ((r if h else LIDAR.range_m) - 0.1)
                            * np.array([math.cos(a), math.sin(a)])])
                for a, r, h in zip(s.angles, s.ranges, s.hit, strict=True)]
        for tr in tracks:
            lab = owner(tr.points, cars)
            if tr.time_since_update_s > 0 or tr.hits < 5 or not (lab >= 0).all():
                continue
            assert tr.full_box is not None
            full, box = Polygon(tr.full_box.corners()), Polygon(tr.box.corners())
            assert tr.full_box.contains(tr.box.corners(), tol=1e-6).all()
            extra = full.difference(box)
            worst = max(worst, max(ray.intersection(extra).length for ray in rays))
            car = polys[int(lab[0])]
            if np.hypot(*(cars[int(lab[0])] - s.origin).T).max() > LIDAR.range_m:
                full_iou.append(full.intersection(car).area / full.union(car).area)
                box_iou.append(box.intersection(car).area / box.union(car).area)
    assert worst < 1e-6
    assert len(full_iou) > 15
    assert float(np.median(full_iou)) > 0.8
    assert float(np.median(full_iou)) > float(np.median(box_iou)) + 0.05
