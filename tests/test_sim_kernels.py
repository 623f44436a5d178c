"""The compiled per-step kernels give the answers of their numpy references bit for bit, so
that a speed-up changes no drive (same result.json for the same scenario and seed)."""

from __future__ import annotations

import numpy as np
import pytest

from hybrid_planner.geometry import rectangle_corners
from hybrid_planner.sim._kernels import footprint_contacts
from hybrid_planner.sim.danger import (
    _inside,
    first_contact_s,
    points_in_swept_footprint,
    swept_mask,
)
from hybrid_planner.sim.world import vehicle_contacts_reference
from hybrid_planner.vehicle import VehicleGeometry

GEOM = VehicleGeometry()


def _cloud(rng: np.random.Generator, poses: np.ndarray, n: int, margin: float) -> np.ndarray:
    """Points around the poses, many of them exactly on or a hair off a footprint edge."""
    g = GEOM
    i = rng.integers(len(poses), size=n)
    u = rng.choice([-g.rear_overhang - margin, g.length - g.rear_overhang + margin],
                   size=n) * rng.choice([1.0, 1.0 + 1e-16, 1.0 - 1e-16, 0.9, 1.2], size=n)
    v = rng.uniform(-1.5, 1.5, n)
    edge = rng.random(n) < 0.3
    v[edge] = rng.choice([-1.0, 1.0], size=edge.sum()) * (0.5 * g.width + margin)
    anywhere = rng.random(n) < 0.3
    u[anywhere] = rng.uniform(-2.0, 4.0, anywhere.sum())
    c, s = np.cos(poses[i, 2]), np.sin(poses[i, 2])
    pts = np.column_stack([poses[i, 0] + c * u - s * v, poses[i, 1] + s * u + c * v])
    far = rng.uniform(-5, 25, (n // 4, 2))
    return np.concatenate([pts, far])


@pytest.mark.parametrize("seed", range(6))
def test_footprint_kernels_equal_the_numpy_matrix(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n_poses = int(rng.integers(1, 60))
    xy = np.cumsum(rng.normal(0.0, 0.25, (n_poses, 2)), axis=0) + 10.0
    poses = np.column_stack([xy, rng.uniform(-np.pi, np.pi, n_poses)])
    g = GEOM
    for margin in (0.0, 0.02, 0.05):
        pts = _cloud(rng, poses, 400, margin)
        ref = _inside(poses, pts, g.length, g.width, g.rear_overhang, margin)
        assert ref.any() and not ref.all()  # the cloud tests both answers
        np.testing.assert_array_equal(
            swept_mask(poses, pts, g.length, g.width, g.rear_overhang, margin), ref.any(axis=0))
        assert points_in_swept_footprint(poses, pts, g.length, g.width, g.rear_overhang,
                                         margin) == bool(ref.any())
        s_values = np.arange(n_poses) * 0.25
        rows = np.flatnonzero(ref.any(axis=1))
        expect = float(s_values[rows[0]]) if len(rows) else float("inf")
        assert first_contact_s(poses, s_values, pts, g, margin) == expect
        # only the points no footprint holds: no contact at all
        free = pts[~ref.any(axis=0)]
        assert not points_in_swept_footprint(poses, free, g.length, g.width, g.rear_overhang,
                                             margin)
        assert first_contact_s(poses, s_values, free, g, margin) == float("inf")


def test_vehicle_contacts_equal_the_numpy_reference() -> None:
    rng = np.random.default_rng(11)
    touching = 0
    for trial in range(3000):
        def box() -> np.ndarray:
            return rectangle_corners(*rng.uniform(0, 10, 2), rng.uniform(1, 5),
                                     rng.uniform(0.5, 2), rng.uniform(-4, 4))
        fp = box()
        others = [box() for _ in range(int(rng.integers(1, 4)))]
        if trial % 4 == 0:  # the same box, shifted by nothing or a hair: edges on edges
            others[0] = fp + rng.choice([0.0, 1e-13, 1e-9])
        if trial % 4 == 1:  # wholly inside
            others[0] = 0.25 * (fp - fp.mean(axis=0)) + fp.mean(axis=0)
        hit, dist = vehicle_contacts_reference(fp, others)
        starts = np.cumsum([0] + [len(o) for o in others], dtype=np.int64)
        hit2, dist2 = footprint_contacts(fp, np.concatenate(others), starts)
        np.testing.assert_array_equal(hit2, hit)
        np.testing.assert_array_equal(dist2, dist)
        touching += bool(hit.any())
    assert 1000 < touching < 2900  # both answers well tested


@pytest.mark.parametrize("seed", range(5))
def test_road_filter_keeps_the_points_points_min_distance_keeps(seed: int) -> None:
    """The semistructured road filter (points within road_filter_m of a road boundary) is
    compiled: the same mask as geometry.points_min_distance(...) <= r, also for points at the
    threshold distance exactly, on the segments' ends and lines, and zero-length segments."""
    from hybrid_planner.geometry import points_min_distance
    from hybrid_planner.sim._kernels import within_of_segments

    rng = np.random.default_rng(300 + seed)
    for _ in range(30):
        segs = rng.uniform(-10.0, 10.0, (int(rng.integers(1, 12)), 2, 2))
        segs[0] = [[-5.0, 0.0], [5.0, 0.0]]  # a horizontal boundary
        if len(segs) > 1:
            segs[1, 1] = segs[1, 0]  # a point
        pts = rng.uniform(-12.0, 12.0, (int(rng.integers(0, 300)), 2))
        r = float(rng.choice([0.3, 0.25, 1.0]))
        if len(pts) > 4:
            pts[:4] = [[0.0, r], [0.0, -r], [-5.0 - r, 0.0], [5.0, 0.0]]  # at r exactly, ends
        expect = points_min_distance(pts, segs) <= r
        assert within_of_segments(pts, segs, r).tolist() == expect.tolist()
    # known answers: 0.3 m off the horizontal boundary counts at r = 0.3, 0.31 m does not
    segs = np.array([[[-5.0, 0.0], [5.0, 0.0]]])
    assert within_of_segments(np.array([[1.0, 0.3], [1.0, 0.31], [5.2, 0.0]]), segs,
                              0.3).tolist() == [True, False, True]


def _approached_reference(now: np.ndarray, ahead: np.ndarray, points: np.ndarray,
                          margin: float, tolerance_m: float = 0.005) -> np.ndarray:
    """The numpy original of danger.approached (two box_distance matrices)."""
    from hybrid_planner.sim.danger import box_distance

    g = GEOM
    keep = np.ones(len(points), dtype=bool)
    if len(points) == 0:
        return keep
    d_now = box_distance(np.asarray(now, dtype=float).reshape(1, 3), points, g.length,
                         g.width, g.rear_overhang)[0]
    near = np.flatnonzero(d_now <= margin)
    if len(near) == 0 or len(ahead) == 0:
        return keep
    d_ahead = box_distance(np.asarray(ahead, dtype=float), points[near], g.length, g.width,
                           g.rear_overhang).min(axis=0)
    keep[near] = d_ahead < d_now[near] - tolerance_m
    return keep


@pytest.mark.parametrize("seed", range(6))
def test_approached_equals_the_numpy_original(seed: int) -> None:
    """The compiled approached (passed_close, the last guard, the danger check) gives the
    mask of the two box_distance matrices on clouds on and a hair off the footprint's edges,
    for a path that turns away, one that goes straight on, and no path at all."""
    from hybrid_planner.sim.danger import approached

    rng = np.random.default_rng(40 + seed)
    n_poses = int(rng.integers(1, 50))
    yaw0 = rng.uniform(-np.pi, np.pi)
    turn = rng.choice([0.0, rng.normal(0.0, 0.05)])
    yaw = yaw0 + turn * np.arange(n_poses)
    xy = 10.0 + np.cumsum(0.25 * np.column_stack([np.cos(yaw), np.sin(yaw)]), axis=0)
    poses = np.column_stack([xy, yaw])
    kept = dropped = 0
    for margin in (0.0, 0.02, 0.05):
        pts = _cloud(rng, poses[:1], 300, margin)
        for ahead in (poses, poses[:0], poses[: max(1, n_poses // 2)]):
            for tol in (0.005, 0.0):
                ref = _approached_reference(poses[0], ahead, pts, margin, tol)
                got = approached(poses[0], ahead, pts, GEOM, margin, tol)
                assert got.dtype == np.bool_
                np.testing.assert_array_equal(got, ref)
                kept, dropped = kept + int(ref.sum()), dropped + int((~ref).sum())
    assert approached(poses[0], poses, np.zeros((0, 2)), GEOM, 0.05).shape == (0,)
    assert kept > 0 and dropped > 0  # both answers tested


def test_l1_within_equals_the_numpy_mask() -> None:
    """The known map's points near the ego (ClosedLoop.near_map): the compiled mask is numpy's
    ``|x - x_e| + |y - y_e| <= r``, points exactly on the diamond's edge included."""
    from hybrid_planner.sim._kernels import l1_within

    rng = np.random.default_rng(3)
    pts = np.concatenate([rng.uniform(-20.0, 40.0, (2000, 2)),
                          np.round(rng.uniform(-5.0, 25.0, (500, 2)), 1)])
    for x, y, r in ((10.0, 10.0, 19.5), (0.1, 0.2, 3.0), (7.3, -2.0, 0.0), (10.0, 10.0, 5.0)):
        ref = np.abs(pts[:, 0] - x) + np.abs(pts[:, 1] - y) <= r
        np.testing.assert_array_equal(l1_within(pts, x, y, r), ref)
    ref = np.abs(pts[:, 0] - 10.0) + np.abs(pts[:, 1] - 10.0) <= 5.0
    assert ref.any() and not ref.all()


def _contact_ahead_reference(pose: tuple[float, float, float], direction: int,
                             distance_m: float, points: np.ndarray,
                             step_m: float = 0.05) -> bool:
    """The numpy original of danger.contact_ahead (linspace poses, approached, the swept
    footprint)."""
    if len(points) == 0 or direction == 0:
        return False
    x, y, yaw = pose
    n = max(1, int(np.ceil(distance_m / step_m)))
    d = direction * np.linspace(0.0, distance_m, n + 1)
    poses = np.column_stack([x + d * np.cos(yaw), y + d * np.sin(yaw), np.full(n + 1, yaw)])
    g = GEOM
    points = points[_approached_reference(poses[0], poses, points, 0.0)]
    return points_in_swept_footprint(poses, points, g.length, g.width, g.rear_overhang, 0.0)


@pytest.mark.parametrize("seed", range(6))
def test_contact_ahead_equals_the_numpy_original(seed: int) -> None:
    """The last guard (compiled in one pass) answers as the linspace poses, approached and the
    swept footprint did: forwards and backwards, zero and long reaches, returns inside the car
    (noise), on its edges and just ahead of it."""
    from hybrid_planner.sim.danger import contact_ahead

    rng = np.random.default_rng(60 + seed)
    answers = set()
    for _ in range(60):
        pose = (float(rng.uniform(0, 20)), float(rng.uniform(0, 20)),
                float(rng.uniform(-np.pi, np.pi)))
        direction = int(rng.choice([-1, 1]))
        distance = float(rng.choice([0.0, 0.05, 0.3, rng.uniform(0.0, 3.0)]))
        x, y, yaw = pose
        line = np.array([[x + direction * t * np.cos(yaw), y + direction * t * np.sin(yaw), yaw]
                         for t in (0.0, 0.5 * distance, distance + 0.2)])
        pts = _cloud(rng, line, int(rng.integers(0, 80)), 0.0)
        got = contact_ahead(pose, direction, distance, pts, GEOM)
        assert got == _contact_ahead_reference(pose, direction, distance, pts)
        answers.add(got)
    assert answers == {True, False}
