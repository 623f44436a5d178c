"""Geometry properties checked against shapely and against invariances."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point, Polygon

from hybrid_planner.geometry import (
    OrientedBox,
    Pose,
    convex_polygons_intersect,
    convex_polygons_intersect_many,
    footprint_corners,
    points_in_polygon,
    polygon_distance,
    polygon_edges,
    polygon_polyline_distance,
    polygon_signed_area,
    ray_cast,
    rectangle_corners,
    segments_intersect,
    segments_of,
    wrap_angle,
)

coord = st.floats(-50, 50, allow_nan=False)
size = st.floats(0.2, 8.0)
angle = st.floats(-10.0, 10.0)


@st.composite
def boxes(draw: st.DrawFn) -> np.ndarray:
    return rectangle_corners(draw(coord), draw(coord), draw(size), draw(size), draw(angle))


@given(boxes(), boxes())
def test_polygon_distance_matches_shapely_and_is_symmetric(a: np.ndarray, b: np.ndarray) -> None:
    d_ab, d_ba = polygon_distance(a, b), polygon_distance(b, a)
    assert d_ab >= 0
    assert d_ab == pytest.approx(d_ba, abs=1e-9)
    assert d_ab == pytest.approx(Polygon(a).distance(Polygon(b)), abs=1e-7)
    assert convex_polygons_intersect(a, b) == (d_ab == 0.0) or d_ab < 1e-9


@given(boxes(), st.lists(st.tuples(coord, coord), min_size=2, max_size=5))
def test_polygon_polyline_distance_matches_shapely(a: np.ndarray, line: list) -> None:
    pl = np.array(line, dtype=float)
    if np.any(np.hypot(*np.diff(pl, axis=0).T) < 1e-6):
        return
    assert polygon_polyline_distance(a, pl) == pytest.approx(
        Polygon(a).distance(LineString(pl)), abs=1e-7)


@given(coord, coord, angle, size, size, st.floats(0.0, 0.9))
def test_footprint_area_and_rear_edge(x: float, y: float, yaw: float, length: float,
                                      width: float, overhang_frac: float) -> None:
    rear = overhang_frac * length
    corners = footprint_corners(x, y, yaw, length, width, rear)
    assert abs(polygon_signed_area(corners)) == pytest.approx(length * width, rel=1e-9)
    assert polygon_signed_area(corners) > 0  # counter-clockwise
    # The rear edge's midpoint lies `rear` behind the rear axle along the heading.
    mid_rear = 0.5 * (corners[0] + corners[3])
    expect = np.array([x - rear * math.cos(yaw), y - rear * math.sin(yaw)])
    np.testing.assert_allclose(mid_rear, expect, atol=1e-9)


@given(boxes(), coord, coord, angle)
def test_distance_invariant_under_rigid_motion(a: np.ndarray, tx: float, ty: float,
                                               rot: float) -> None:
    b = a + np.array([3.0, 1.0])
    pose = Pose(tx, ty, rot)
    d0 = polygon_distance(a, b)
    d1 = polygon_distance(pose.transform_points(a), pose.transform_points(b))
    assert d1 == pytest.approx(d0, abs=1e-7)


@settings(max_examples=60)
@given(st.lists(boxes(), min_size=1, max_size=6), coord, coord)
def test_ray_cast_agrees_with_shapely(polys: list[np.ndarray], ox: float, oy: float) -> None:
    segs = segments_of(polys)
    angles = np.linspace(-math.pi, math.pi, 37, endpoint=False)
    ranges = ray_cast((ox, oy), angles, segs, max_range=200.0)
    union = [Polygon(p).exterior for p in polys]
    for ang, r in zip(angles, ranges, strict=True):
        ray = LineString([(ox, oy), (ox + 200 * math.cos(ang), oy + 200 * math.sin(ang))])
        hits = [ray.intersection(u) for u in union]
        dists = [Point(ox, oy).distance(h) for h in hits if not h.is_empty]
        # shapely's distance to the intersection set is the nearest hit along the ray
        expect = min(dists) if dists else math.inf
        if math.isinf(expect):
            assert math.isinf(r)
        else:
            assert r == pytest.approx(expect, abs=1e-6)


def test_ray_cast_nearest_surface_only() -> None:
    near = rectangle_corners(5, 0, 1, 1, 0)
    far = rectangle_corners(10, 0, 1, 1, 0)
    r = ray_cast((0, 0), [0.0, math.pi], segments_of([near, far]), max_range=20)
    assert r[0] == pytest.approx(4.5)
    assert math.isinf(r[1])
    assert math.isinf(ray_cast((0, 0), [0.0], segments_of([far]), max_range=5)[0])


@given(boxes(), st.lists(st.tuples(coord, coord), min_size=1, max_size=30))
def test_points_in_polygon_matches_shapely(a: np.ndarray, pts: list) -> None:
    p = np.array(pts)
    inside = points_in_polygon(p, a)
    poly = Polygon(a)
    for q, flag in zip(p, inside, strict=True):
        if poly.exterior.distance(Point(q)) > 1e-7:
            assert flag == poly.contains(Point(q))


def test_segments_intersect_cases() -> None:
    a = np.array([[[0, 0], [2, 2]]], float)
    b = np.array([[[0, 2], [2, 0]], [[3, 3], [4, 4]], [[1, 1], [3, 3]], [[2, 2], [5, 0]]], float)
    assert segments_intersect(a, b).tolist() == [[True, False, True, True]]


def test_oriented_box_contains_and_corners() -> None:
    box = OrientedBox((1.0, 2.0), 4.0, 2.0, math.pi / 2)
    c = box.corners()
    np.testing.assert_allclose(c[0], [2.0, 0.0], atol=1e-12)  # rear-right
    assert box.contains([[1, 2], [1, 3.99], [2, 0]]).all()
    assert not box.contains([[2.1, 2]]).any()
    assert box.area == 8.0
    assert polygon_edges(c).shape == (4, 2, 2)


@given(st.floats(-100, 100))
def test_wrap_angle_range(a: float) -> None:
    w = wrap_angle(a)
    assert -math.pi <= w < math.pi
    assert math.cos(w) == pytest.approx(math.cos(a), abs=1e-9)
    assert math.sin(w) == pytest.approx(math.sin(a), abs=1e-9)


def _same_bits(a: object, b: object) -> bool:
    """Equal bit for bit (the sign of zero too); a NaN equals a NaN of any sign or payload."""
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if x.shape != y.shape or not np.array_equal(np.isnan(x), np.isnan(y)):
        return False
    x, y = np.where(np.isnan(x), 0.0, x), np.where(np.isnan(y), 0.0, y)
    return x.tobytes() == y.tobytes()


_SPECIAL = [0.0, -0.0, math.pi, -math.pi, 2 * math.pi, -2 * math.pi, 3 * math.pi, 1e-300,
            -1e-300, 1e12, -1e12, math.nextafter(math.pi, 0.0),
            math.nextafter(-math.pi, 0.0), 0.5 * math.pi, -0.5 * math.pi]


def test_wrap_angle_of_a_float_has_the_array_paths_bits() -> None:
    # A Python float takes the scalar path, a numpy float64 (not a float's type) the array one.
    rng = np.random.default_rng(3)
    values = _SPECIAL + rng.uniform(-50.0, 50.0, 2000).tolist() + (
        np.round(rng.uniform(-20.0, 20.0, 200)) * math.pi).tolist()
    for a in values:
        assert _same_bits(wrap_angle(a), wrap_angle(np.float64(a))), a
        assert type(wrap_angle(a)) is float
    assert _same_bits(wrap_angle(np.array(values)),
                      [wrap_angle(a) for a in values])
    # (not finite: NaN either way; the array path warns, the float path does not)
    assert all(math.isnan(wrap_angle(a)) for a in (math.inf, -math.inf, math.nan))


def test_corners_of_floats_have_the_array_paths_bits() -> None:
    rng = np.random.default_rng(4)
    for _ in range(500):
        x, y = rng.uniform(-100.0, 100.0, 2).tolist()
        yaw = float(rng.choice([rng.uniform(-7.0, 7.0), 0.0, -0.0, math.pi, -math.pi / 2]))
        length, width = rng.uniform(0.1, 6.0, 2).tolist()
        over, margin = float(rng.uniform(0.0, 1.0)), float(rng.choice([0.0, 0.05]))
        fast = rectangle_corners(x, y, length, width, yaw)
        assert fast.shape == (4, 2)
        assert _same_bits(fast, rectangle_corners(np.float64(x), y, length, width, yaw))
        fast = footprint_corners(x, y, yaw, length, width, over, margin)
        assert _same_bits(fast, footprint_corners(np.float64(x), y, yaw, length, width, over,
                                                  margin))
    # a known answer: a 4 x 2 box at (1, 2) turned by 90 deg, rear-right corner first
    np.testing.assert_allclose(rectangle_corners(1.0, 2.0, 4.0, 2.0, math.pi / 2),
                               [[2.0, 0.0], [2.0, 4.0], [0.0, 4.0], [0.0, 0.0]], atol=1e-12)


def _convex(rng: np.random.Generator, n: int) -> np.ndarray:
    """A random convex polygon of n vertices, counter-clockwise (points on an ellipse)."""
    t = np.sort(rng.uniform(0.0, 2.0 * math.pi, n))
    rx, ry, rot = rng.uniform(0.3, 3.0), rng.uniform(0.3, 3.0), rng.uniform(-math.pi, math.pi)
    x, y = rx * np.cos(t), ry * np.sin(t)
    c, s = math.cos(rot), math.sin(rot)
    return np.column_stack([c * x - s * y, s * x + c * y]) + rng.uniform(-4.0, 4.0, 2)


def test_convex_polygons_intersect_many_is_every_pair_and_agrees_with_shapely() -> None:
    rng = np.random.default_rng(11)
    for n, m in ((4, 4), (3, 6), (5, 4)):
        a = np.array([_convex(rng, n) for _ in range(30)])
        b = np.array([_convex(rng, m) for _ in range(7)])
        got = convex_polygons_intersect_many(a, b)
        assert got.shape == (30, 7) and got.dtype == bool
        pairs = [[convex_polygons_intersect(p, q) for q in b] for p in a]
        assert got.tolist() == pairs
        shapely = [[Polygon(p).intersects(Polygon(q)) for q in b] for p in a]
        assert got.tolist() == shapely
        assert 0 < got.sum() < got.size  # both answers occur
    assert convex_polygons_intersect_many(np.zeros((0, 4, 2)), b).shape == (0, 7)
    assert convex_polygons_intersect_many(a, np.zeros((0, 4, 2))).shape == (30, 0)


def test_convex_polygons_intersect_many_touching_counts() -> None:
    unit = rectangle_corners(0.5, 0.5, 1.0, 1.0, 0.0)
    beside = [unit + np.array(shift) for shift in ((1.0, 0.0), (1.0 + 1e-9, 0.0), (1.0, 1.0))]
    beside.append(np.array([[1.0, 0.5], [1.5, 0.0], [2.0, 0.5], [1.5, 1.0]]))
    got = convex_polygons_intersect_many([unit], beside)
    assert got.tolist() == [[True, False, True, True]]  # an edge, apart, a corner, a vertex
    assert got.tolist() == [[Polygon(unit).intersects(Polygon(q)) for q in beside]]


def test_box_corners_have_rectangle_corners_bits() -> None:
    rng = np.random.default_rng(12)
    for _ in range(300):
        cx, cy, yaw = rng.uniform(-60.0, 60.0), rng.uniform(-60.0, 60.0), rng.uniform(-7, 7)
        length, width = rng.uniform(0.1, 8.0, 2)
        box = OrientedBox((float(cx), float(cy)), float(length), float(width), float(yaw))
        assert _same_bits(box.corners(),
                          rectangle_corners(np.array([cx]), cy, length, width, yaw)[0])
