"""Clustering of LiDAR returns and detection: empty scans, touching and far objects,
grazing faces, order invariance, splitting of long bent structure."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybrid_planner.geometry import Pose, rectangle_corners
from hybrid_planner.perception import (
    ClusterParams,
    DetectionParams,
    cluster_points,
    detect,
    gap_threshold,
)
from hybrid_planner.sensing import LidarParams, scan, world_segments


def scan_of(polys: list[np.ndarray], polylines: tuple[np.ndarray, ...] = (), res: float = 1.0):
    return scan(Pose(0, 0, 0), world_segments(polys, polylines), LidarParams(resolution_deg=res))


def test_empty_scan_gives_no_objects() -> None:
    assert cluster_points(np.zeros((0, 2))) == ()
    assert detect(np.zeros((0, 2))) == ()
    s = scan_of([])
    assert detect(s.points, DetectionParams(), origin=s.origin) == ()


def test_threshold_grows_with_range_and_is_capped() -> None:
    p = ClusterParams()
    g = gap_threshold([0.0, 2.0, 5.0, 9.0, 100.0], p)
    assert g[0] == pytest.approx(p.min_gap_m)
    assert np.all(np.diff(g) >= 0)
    assert g[-1] == pytest.approx(p.max_gap_m)
    # gap(r) = min_gap + r sin(dphi) / sin(lambda - dphi): 0.2 + 5 * 0.01745 / 0.2419.
    assert g[2] == pytest.approx(0.2 + 5 * math.sin(math.radians(1)) / math.sin(math.radians(14)))
    noisy = gap_threshold([5.0], ClusterParams(noise_std_m=0.05))
    assert noisy[0] == pytest.approx(g[2] + 0.15)


def test_two_parked_cars_side_by_side_stay_apart() -> None:
    # Two cars side by side 0.6 m apart, fronts 3.3 m ahead: gap(3.3 m) = 0.44 m < 0.6 m.
    a = rectangle_corners(4.8, -1.05, 3.0, 1.5, 0.0)
    b = rectangle_corners(4.8, 1.05, 3.0, 1.5, 0.0)
    s = scan_of([a, b])
    clusters = cluster_points(s.points, ClusterParams(), s.origin)
    # No cluster mixes the cars; single grazing returns deep in the gap may stand alone.
    for c in clusters:
        y = s.points[c, 1]
        assert np.all(y < 0) or np.all(y > 0)
    big = [c for c in clusters if len(c) > 2]
    assert len(big) == 2
    dets = detect(s.points, DetectionParams(), origin=s.origin)
    assert not any(d.box.contains(np.array([[3.3, 0.0]]))[0] for d in dets)


def test_touching_objects_form_one_cluster() -> None:
    # Distance alone cannot separate objects that touch: one cluster, one box around both.
    a = rectangle_corners(5.0, -0.75, 2.0, 1.5, 0.0)
    b = rectangle_corners(5.0, 0.75, 2.0, 1.5, 0.0)
    s = scan_of([a, b])
    dets = detect(s.points, DetectionParams(), origin=s.origin)
    assert len(dets) == 1
    assert dets[0].box.contains(s.points).all()


def test_far_object_seen_obliquely_does_not_split() -> None:
    # A car 9.1 m away (bearing 9.5 deg) whose sides meet the rays at 20 deg and more:
    # neighbouring returns up to 0.46 m apart, below gap(9 m) = 0.85 m.
    for yaw_deg in (30.0, 45.0, 70.0, 150.0):
        car = rectangle_corners(9.0, 1.5, 4.0, 1.8, math.radians(yaw_deg))
        s = scan_of([car])
        assert s.n_points >= 3
        dets = detect(s.points, DetectionParams(), origin=s.origin)
        assert len(dets) == 1, yaw_deg


def test_clusters_do_not_depend_on_point_order() -> None:
    polys = [
        rectangle_corners(4.0, 2.0, 2.0, 1.0, 0.3),
        rectangle_corners(-3.0, 4.0, 3.0, 2.0, 1.0),
        rectangle_corners(0.0, -6.0, 1.0, 1.0, 0.0),
    ]
    s = scan_of(polys)
    base = cluster_points(s.points, ClusterParams(), s.origin)
    perm = np.random.default_rng(0).permutation(s.n_points)
    shuffled = cluster_points(s.points[perm], ClusterParams(), s.origin)
    as_sets = lambda cl, idx: sorted(tuple(sorted(idx[c].tolist())) for c in cl)  # noqa: E731
    assert as_sets(base, np.arange(s.n_points)) == as_sets(shuffled, perm)
    assert len(base) >= 3


def test_grazing_return_joins_its_object_but_a_lone_pole_stays() -> None:
    face = np.stack([np.linspace(4.0, 6.0, 20), np.full(20, 3.0)], axis=1)
    # In the next bin beyond the end of the face (bearing 25.6 deg), farther away and 0.8 m
    # off it: more than gap(7.5 m) = 0.74 m, so only the attachment joins it.
    grazing = 7.497 * np.array([[math.cos(math.radians(25.6)), math.sin(math.radians(25.6))]])
    pole = np.array([[8.0, -2.0]])
    pts = np.concatenate([face, grazing, pole])
    clusters = cluster_points(pts, ClusterParams(), origin=(0.0, 0.0))
    sizes = sorted(len(c) for c in clusters)
    assert sizes == [1, 21]
    off = cluster_points(pts, ClusterParams(attach_max_points=0), origin=(0.0, 0.0))
    assert sorted(len(c) for c in off) == [1, 1, 20]


def test_min_points_drops_small_clusters() -> None:
    pts = np.array([[0.0, 5.0], [0.1, 5.0], [5.0, 0.0]])
    assert len(cluster_points(pts, ClusterParams(min_points=2, attach_max_points=0))) == 1


def test_bent_wall_is_split_into_straight_thin_boxes() -> None:
    # An L-shaped road boundary around the sensor: one box would cover the free corner.
    wall = np.array([[-6.0, 4.0], [5.0, 4.0], [5.0, -6.0]])
    s = scan_of([], (wall,), res=1.0)
    dets = detect(s.points, DetectionParams(), origin=s.origin)
    assert len(dets) == 2
    assert all(d.box.width < 0.2 for d in dets)
    assert not any(d.box.contains(np.array([[3.0, 2.0]]))[0] for d in dets)
    # Every return is covered by some box.
    covered = np.zeros(s.n_points, dtype=bool)
    for d in dets:
        covered |= d.box.contains(s.points, tol=1e-9)
    assert covered.all()


def test_detection_params_follow_the_sensor() -> None:
    p = DetectionParams.for_sensor(0.5, 0.02)
    assert p.cluster.resolution_deg == 0.5 and p.cluster.noise_std_m == 0.02
    with pytest.raises(ValueError):
        ClusterParams(resolution_deg=20.0)


def test_the_compiled_scan_chain_equals_its_array_form() -> None:
    # clustering._scan_order_labels runs the links, concave cuts and occlusion bridges in
    # one compiled pass (_kernels.scan_chain); the array form it follows must give the
    # same segments on scans with occluders, gaps, noise and dropout.
    from hybrid_planner.perception import clustering as C

    rng = np.random.default_rng(11)
    for k in range(12):
        boxes = [rectangle_corners(*rng.uniform(-9, 9, 2), rng.uniform(0.2, 4.5),
                                   rng.uniform(0.2, 2.0), rng.uniform(0, math.pi))
                 for _ in range(int(rng.integers(3, 12)))]
        lidar = LidarParams(noise_std_m=0.02 * (k % 3), dropout=0.05 * (k % 2))
        s = scan(Pose(0.0, 0.0, 0.0), world_segments(footprints=boxes), lidar, rng)
        prm = ClusterParams(noise_std_m=lidar.noise_std_m, max_missing_bins=k % 2)
        o = np.asarray(s.origin, dtype=float)
        got, n_got = C._scan_order_labels(s.points, o, prm)
        want, n_want = C._scan_order_labels_array(s.points, o, prm)
        assert n_got == n_want and np.array_equal(got, want)
        if k == 0:
            assert n_got >= 3  # several objects, so the bridges were tried
