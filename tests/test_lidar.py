"""The simulated LiDAR: exact nearest returns, occlusion, field of view, noise and dropout."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybrid_planner.geometry import Pose, polygon_edges, ray_cast, rectangle_corners
from hybrid_planner.scenario.model import SensorSpec
from hybrid_planner.sensing import LidarParams, scan, world_segments


def box(cx: float, cy: float, length: float, width: float, yaw: float = 0.0) -> np.ndarray:
    return rectangle_corners(cx, cy, length, width, yaw)


def test_empty_world_returns_nothing() -> None:
    s = scan(Pose(0, 0, 0), np.zeros((0, 2, 2)))
    assert s.n_points == 0
    assert s.points.shape == (0, 2)
    assert np.all(np.isinf(s.ranges))
    assert s.angles.shape == (360,)


def test_wall_ranges_are_exact() -> None:
    wall = np.array([[[5.0, -20.0], [5.0, 20.0]]])
    s = scan(Pose(0, 0, 0), wall)
    # Bin centres are at -179.5, ..., 179.5 deg; every ray within acos(5/10) of +x hits.
    expected = 5.0 / np.cos(s.angles)
    front = np.abs(s.angles) < math.acos(0.5) - 1e-9
    assert np.array_equal(s.hit, front)
    np.testing.assert_allclose(s.ranges[front], expected[front], rtol=0, atol=1e-12)
    np.testing.assert_allclose(s.points[:, 0], 5.0, atol=1e-12)


def test_nearest_surface_only_object_behind_is_hidden() -> None:
    near = box(4.0, 0.0, 1.0, 3.0)
    far = box(8.0, 0.0, 1.0, 1.0)  # entirely in the shadow of ``near``
    s = scan(Pose(0, 0, 0), world_segments([near, far]))
    assert s.n_points > 0
    assert np.all(s.points[:, 0] <= 3.5 + 1e-9)  # only the near box's facing side
    alone = scan(Pose(0, 0, 0), world_segments([far]))
    assert np.any(alone.points[:, 0] >= 7.5 - 1e-9)  # it is seen when nothing hides it


def test_out_of_range_object_is_not_seen() -> None:
    s = scan(Pose(0, 0, 0), world_segments([box(12.0, 0.0, 2.0, 2.0)]), LidarParams(range_m=10))
    assert s.n_points == 0
    s = scan(Pose(0, 0, 0), world_segments([box(12.0, 0.0, 2.0, 2.0)]), LidarParams(range_m=12))
    assert s.n_points > 0
    assert np.all(s.ranges[s.hit] <= 12.0)


def test_mount_offset_and_pose_place_the_origin() -> None:
    p = LidarParams(mount_x_m=1.0, mount_y_m=0.5)
    s = scan(Pose(2.0, 3.0, math.pi / 2), np.zeros((0, 2, 2)), p)
    np.testing.assert_allclose(s.origin, [1.5, 4.0], atol=1e-12)
    assert s.yaw == pytest.approx(math.pi / 2)


def test_limited_field_of_view_sees_only_ahead() -> None:
    ring = world_segments([box(0.0, 0.0, 8.0, 8.0)])  # the sensor stands inside a square room
    p = LidarParams(fov_deg=90.0, resolution_deg=1.0)
    s = scan(Pose(0, 0, 0.3), ring, p)
    assert s.angles.shape == (90,)
    assert s.n_points == 90
    rel = (np.arctan2(s.points[:, 1], s.points[:, 0]) - 0.3 + math.pi) % (2 * math.pi) - math.pi
    assert np.all(np.abs(rel) <= math.radians(45) + 1e-9)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    fov=st.sampled_from([360.0, 270.0, 100.0, 33.3]),
    res=st.sampled_from([1.0, 0.5, 0.7, 3.0]),
)
def test_matches_the_generic_ray_caster(seed: int, fov: float, res: float) -> None:
    rng = np.random.default_rng(seed)
    polys = [
        box(*rng.uniform(-10, 10, 2), rng.uniform(0.1, 4), rng.uniform(0.1, 3), rng.uniform(0, 7))
        for _ in range(12)
    ]
    road = [np.array([[-20.0, -3.0], [20.0, -3.0]]), np.array([[-20.0, 3.0], [0, 3.0], [20, 5]])]
    segs = world_segments(polys, road)
    pose = Pose(*rng.uniform(-3, 3, 2), rng.uniform(-7, 7))
    p = LidarParams(fov_deg=fov, resolution_deg=res)
    s = scan(pose, segs, p)
    ref = ray_cast(s.origin, s.angles, segs, p.range_m)
    assert np.array_equal(np.isfinite(ref), s.hit)
    np.testing.assert_allclose(s.ranges[s.hit], ref[s.hit], atol=1e-9)


def test_noise_is_seeded_and_has_the_requested_spread() -> None:
    wall = np.array([[[5.0, -20.0], [5.0, 20.0]]])
    p = LidarParams(noise_std_m=0.05)
    a = scan(Pose(0, 0, 0), wall, p, np.random.default_rng(3))
    b = scan(Pose(0, 0, 0), wall, p, np.random.default_rng(3))
    clean = scan(Pose(0, 0, 0), wall)
    np.testing.assert_array_equal(a.ranges, b.ranges)
    err = a.ranges[a.hit] - clean.ranges[clean.hit]
    assert 0.03 < float(np.std(err)) < 0.07
    with pytest.raises(ValueError, match="Generator"):
        scan(Pose(0, 0, 0), wall, p)


def test_dropout_removes_about_the_requested_share() -> None:
    ring = world_segments([box(0.0, 0.0, 8.0, 8.0)])
    s = scan(Pose(0, 0, 0), ring, LidarParams(dropout=0.3), np.random.default_rng(0))
    assert 0.2 < 1 - s.n_points / 360 < 0.4
    assert np.all(np.isinf(s.ranges[~s.hit]))


def test_scan_arrays_are_read_only_and_inputs_untouched() -> None:
    segs = polygon_edges(box(5.0, 0.0, 2.0, 2.0))
    before = segs.copy()
    s = scan(Pose(0, 0, 0), segs)
    assert not s.points.flags.writeable and not s.ranges.flags.writeable
    np.testing.assert_array_equal(segs, before)


def test_params_from_scenario_spec_and_validation() -> None:
    spec = SensorSpec(range_m=8, fov_deg=180, resolution_deg=0.5, noise_std_m=0.02, mount_x=1.0)
    p = LidarParams.from_spec(spec)
    assert (p.range_m, p.fov_deg, p.resolution_deg, p.noise_std_m, p.mount_x_m) == (
        8.0,
        180.0,
        0.5,
        0.02,
        1.0,
    )
    assert p.n_bins == 360
    for bad in ({"range_m": 0}, {"fov_deg": 400}, {"resolution_deg": -1}, {"dropout": 1.0}):
        with pytest.raises(ValueError):
            LidarParams(**bad)  # type: ignore[arg-type]


def cast_rays_reference(origin: np.ndarray, start_angle: float, step: float, n_bins: int,
                        segments: np.ndarray, max_range: float) -> np.ndarray:
    """The numpy original of ``lidar.cast_rays`` (the compiled kernel must give its bits)."""
    ox, oy = float(np.asarray(origin)[0]), float(np.asarray(origin)[1])
    out = np.full(n_bins, math.inf)
    seg = np.asarray(segments, dtype=float).reshape(-1, 2, 2)
    if seg.shape[0] == 0 or n_bins == 0:
        return out
    ax = seg[:, 0, 0] - ox
    ay = seg[:, 0, 1] - oy
    bx = seg[:, 1, 0] - ox
    by = seg[:, 1, 1] - oy
    ex = bx - ax
    ey = by - ay
    # Distance from the sensor to each segment: keep only those that can be hit in range.
    ee = ex * ex + ey * ey
    u0 = np.clip(-(ax * ex + ay * ey) / np.where(ee > 0, ee, 1.0), 0.0, 1.0)
    near = np.hypot(ax + u0 * ex, ay + u0 * ey) <= max_range
    if not near.any():
        return out
    ax, ay, bx, by, ex, ey = ax[near], ay[near], bx[near], by[near], ex[near], ey[near]
    # Angular window of each segment, as bin coordinates: a segment that does not pass
    # through the sensor subtends less than pi, so the shorter arc a -> b is the window.
    alpha_a = np.arctan2(ay, ax)
    delta = (np.arctan2(by, bx) - alpha_a + math.pi) % (2 * math.pi) - math.pi
    lo = (alpha_a + np.minimum(delta, 0.0) - start_angle) % (2 * math.pi)
    width = np.abs(delta)
    first = np.ceil(lo / step - 0.5).astype(np.int64) - 1
    last = np.floor((lo + width) / step - 0.5).astype(np.int64) + 1
    # The same window one turn earlier catches a window that wraps past 2 pi.
    first2 = np.ceil((lo - 2 * math.pi) / step - 0.5).astype(np.int64) - 1
    last2 = np.floor((lo + width - 2 * math.pi) / step - 0.5).astype(np.int64) + 1
    lo_i = np.concatenate([np.maximum(first, 0), np.maximum(first2, 0)])
    hi_i = np.concatenate([np.minimum(last, n_bins - 1), np.minimum(last2, n_bins - 1)])
    counts = np.maximum(hi_i - lo_i + 1, 0)
    total = int(counts.sum())
    if total == 0:
        return out
    m = ax.shape[0]
    seg_idx = np.repeat(np.concatenate([np.arange(m), np.arange(m)]), counts)
    # Bin index of every pair: lo of its window plus its rank inside the window.
    offsets = np.cumsum(counts) - counts
    bins = np.repeat(lo_i - offsets, counts) + np.arange(total)
    ang = start_angle + (bins + 0.5) * step
    dx = np.cos(ang)
    dy = np.sin(ang)
    pax, pay, pex, pey = ax[seg_idx], ay[seg_idx], ex[seg_idx], ey[seg_idx]
    denom = pex * dy - pey * dx
    ok = np.abs(denom) > 1e-12
    inv = 1.0 / np.where(ok, denom, 1.0)
    t = (pex * pay - pey * pax) * inv
    u = (dx * pay - dy * pax) * inv
    ok &= (t >= 0.0) & (u >= -1e-12) & (u <= 1.0 + 1e-12) & (t <= max_range)
    np.minimum.at(out, bins[ok], t[ok])
    return out


def _random_world(rng: np.random.Generator) -> np.ndarray:
    """Boxes, long walls, segments through or ending at the sensor (at the origin), on the
    sensor's bin boundaries and beyond the range, and degenerate (zero-length) segments."""
    parts = [polygon_edges(box(*rng.uniform(-12.0, 12.0, 2), *rng.uniform(0.2, 5.0, 2),
                               float(rng.uniform(-4.0, 4.0))))
             for _ in range(int(rng.integers(0, 8)))]
    extra = rng.uniform(-15.0, 15.0, (int(rng.integers(0, 10)), 2, 2))
    if len(extra):
        extra[0, 0] = 0.0  # an end on the sensor
    if len(extra) > 1:
        extra[1, 1] = extra[1, 0]  # zero length
    if len(extra) > 2:
        extra[2] = [[-5.0, 0.0], [5.0, 0.0]]  # through the sensor, along a bin boundary
    if len(extra) > 3:
        ang = np.radians(np.round(rng.uniform(-180.0, 180.0, 2)))  # ends on bin boundaries
        extra[3] = np.column_stack([np.cos(ang), np.sin(ang)]) * rng.uniform(1.0, 9.0)
    parts.append(extra.reshape(-1, 2, 2))
    return np.concatenate(parts, axis=0)


@pytest.mark.parametrize("seed", range(8))
def test_compiled_cast_equals_the_numpy_original(seed: int) -> None:
    from hybrid_planner.sensing.lidar import cast_rays

    rng = np.random.default_rng(40 + seed)
    for _ in range(25):
        seg = _random_world(rng)
        fov = float(rng.choice([360.0, 270.0, 90.0, 1.0]))
        n = max(1, round(fov / float(rng.choice([1.0, 0.25, 3.0]))))
        step = math.radians(fov / n)
        start = float(rng.choice([rng.uniform(-7.0, 7.0), -math.pi, 0.0]))
        origin = np.array([0.0, 0.0]) if rng.random() < 0.5 else rng.uniform(-1.0, 1.0, 2)
        r_max = float(rng.choice([10.0, 3.0, 100.0]))
        fast = cast_rays(origin, start, step, n, seg, r_max)
        slow = cast_rays_reference(origin, start, step, n, seg, r_max)
        assert fast.tobytes() == slow.tobytes()
        assert np.isfinite(fast).any() or not np.isfinite(slow).any()
    empty = cast_rays((0.0, 0.0), 0.0, 0.1, 5, np.zeros((0, 2, 2)), 10.0)
    assert empty.tolist() == [math.inf] * 5
