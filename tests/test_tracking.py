"""Tracked objects: closed-loop scans of moving and parked cars through LiDAR, detection
and the tracker."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybrid_planner.geometry import OrientedBox, Pose, footprint_corners
from hybrid_planner.perception import Detection, DetectionParams, Tracker, TrackerParams, detect
from hybrid_planner.perception.tracking import Track
from hybrid_planner.sensing import LidarParams, scan, world_segments

DT = 0.05


def drive(
    car_start: tuple[float, float],
    car_yaw: float,
    car_speed: float,
    ego_start: tuple[float, float] = (0.0, 0.0),
    ego_speed: float = 0.0,
    duration_s: float = 1.0,
    noise: float = 0.02,
    seed: int = 0,
) -> list[tuple[Track, ...]]:
    """Scan a 3 m x 1.5 m car (rear-axle start, heading, speed) from an ego driving along
    +x; returns the tracker output of every scan."""
    rng = np.random.default_rng(seed)
    lidar = LidarParams(noise_std_m=noise)
    params = DetectionParams.for_sensor(lidar.resolution_deg, noise)
    tracker = Tracker(TrackerParams())
    history = []
    for k in range(round(duration_s / DT) + 1):
        t = k * DT
        x = car_start[0] + car_speed * math.cos(car_yaw) * t
        y = car_start[1] + car_speed * math.sin(car_yaw) * t
        car = footprint_corners(x, y, car_yaw, 3.0, 1.5, 0.5)
        ego = Pose(ego_start[0] + ego_speed * t, ego_start[1], 0.0)
        s = scan(ego, world_segments(footprints=[car]), lidar, rng)
        history.append(tracker.update(detect(s.points, params, origin=s.origin), t))
    return history


def car_track(tracks: tuple[Track, ...]) -> Track:
    """The seen track with the most returns (the car, not a stray grazing return)."""
    seen = [t for t in tracks if t.time_since_update_s == 0]
    return max(seen, key=lambda t: t.points.shape[0])


@pytest.mark.parametrize(
    ("start", "yaw_deg", "seed"),
    [((-3.0, 5.0), 0.0, 0), ((6.0, -3.0), 90.0, 1), ((4.0, 4.0), 200.0, 2)],
)
def test_converges_on_a_constant_velocity_target(
    start: tuple[float, float], yaw_deg: float, seed: int
) -> None:
    yaw = math.radians(yaw_deg)
    history = drive(start, yaw, 1.5, seed=seed)
    track = car_track(history[-1])
    truth = 1.5 * np.array([math.cos(yaw), math.sin(yaw)])
    assert np.hypot(*(np.array(track.velocity) - truth)) < 0.15
    assert track.is_moving
    assert track.speed == pytest.approx(1.5, abs=0.15)
    # The heading points along the motion and the length axis is the one it moves along.
    assert abs(math.remainder(track.box.yaw - yaw, 2 * math.pi)) < math.radians(5)
    assert track.box.length == pytest.approx(3.0, abs=0.2)
    # One id for the car through the whole run.
    ids = {car_track(h).id for h in history}
    assert len(ids) == 1


def test_parked_car_stays_static_while_the_ego_drives_past() -> None:
    history = drive((2.0, 3.0), 0.0, 0.0, ego_start=(-4.0, 0.0), ego_speed=2.0, duration_s=4.0)
    tracks = [car_track(h) for h in history]
    assert len({t.id for t in tracks}) == 1
    assert not any(t.is_moving for t in tracks)
    assert max(t.speed for t in tracks[10:]) < 0.25  # after the first 0.5 s
    # Seen on one side only for most of the drive, the box keeps the largest extent seen
    # and a steady heading.
    last = tracks[-1]
    assert last.box.length == pytest.approx(3.0, abs=0.15)
    yaws = np.array([t.box.yaw for t in tracks[10:]])
    assert np.max(np.abs(np.remainder(yaws + math.pi / 2, math.pi) - math.pi / 2)) < math.radians(3)


def det(x: float, y: float, length: float = 3.0, width: float = 1.5, yaw: float = 0.0) -> Detection:
    box = OrientedBox((x, y), length, width, yaw)
    return Detection(box=box, points=box.corners(), origin=None)


def test_stale_tracks_are_dropped_and_empty_updates_work() -> None:
    tracker = Tracker(TrackerParams(max_missed_s=0.5))
    assert tracker.update([], 0.0) == ()
    for k in range(5):
        tracker.update([det(5.0, 0.0)], 0.1 * k)
    coasting = tracker.update([], 0.7)
    assert len(coasting) == 1 and coasting[0].time_since_update_s == pytest.approx(0.3)
    assert tracker.update([], 1.0) == ()


def test_a_detection_without_returns_starts_its_own_track_and_breaks_nothing() -> None:
    # A Detection built by hand may carry no returns: it cannot be measured, so it joins no
    # track (no division by its zero returns) and starts one of its own.
    tracker = Tracker(TrackerParams())
    for k in range(3):
        tracker.update([det(5.0, 0.0)], 0.1 * k)
    empty = Detection(box=OrientedBox((5.0, 0.0), 3.0, 1.5, 0.0), points=np.zeros((0, 2)))
    tracks = tracker.update([det(5.0, 0.0), empty], 0.3)
    assert len(tracks) == 2
    first = min(tracks, key=lambda tr: tr.id)
    assert first.hits == 4 and first.time_since_update_s == 0.0


def test_unconfirmed_track_is_dropped_at_its_first_miss() -> None:
    tracker = Tracker()
    tracker.update([det(5.0, 0.0, 0.1, 0.1)], 0.0)
    assert tracker.update([], 0.05) == ()


def test_association_keeps_ids_apart_for_two_objects() -> None:
    tracker = Tracker()
    first = None
    for k in range(10):
        t = 0.1 * k
        tracks = tracker.update([det(5.0 + 1.0 * t, 0.0), det(-5.0, 3.0 - 1.0 * t)], t)
        ids = {(round(tr.box.center[0]) > 0): tr.id for tr in tracks}
        first = first or ids
        assert ids == first
    by_side = {tr.box.center[0] > 0: tr for tr in tracks}
    assert by_side[True].velocity == pytest.approx((1.0, 0.0), abs=0.1)
    assert by_side[False].velocity == pytest.approx((0.0, -1.0), abs=0.1)


def test_long_structure_has_no_velocity() -> None:
    tracker = Tracker()
    for k in range(10):
        # The visible part of a wall slides along with the ego: it must not read as motion.
        tracks = tracker.update([det(2.0 + 0.1 * k, 4.0, length=12.0, width=0.1)], 0.05 * k)
    assert len(tracks) == 1
    assert tracks[0].is_structure and tracks[0].velocity == (0.0, 0.0)
    assert not tracks[0].is_moving


def test_time_must_not_go_back() -> None:
    tracker = Tracker()
    tracker.update([], 1.0)
    with pytest.raises(ValueError):
        tracker.update([], 0.5)
    with pytest.raises(ValueError):
        TrackerParams(static_speed_mps=1.0, moving_speed_mps=0.5)


def test_full_extent_grows_a_face_to_a_car_away_from_its_seen_end_within_unseen_space() -> None:
    # A thin face along x from x = 2 to x = 4 at y = 3 (a car's side seen from the origin),
    # its low end seen (a silhouette edge), the high end not; nothing known of the free
    # space: the car grows to 4.0 m along the face away from the seen end and 1.7 m deep
    # away from the sensor.
    from hybrid_planner.perception import _track_kernels as tk

    unknown = np.zeros(360)
    ends = np.array([1.0, 0.0, 1.0, 0.0])  # u low, u high, v low (the face), v high
    du, dv, eu, ev = tk.full_extent(3.0, 3.05, 0.0, 2.0, 0.1, np.zeros(2, dtype=bool), ends,
                                    0.0, 0.0, unknown, 0.0, math.radians(1.0), 4.0, 1.7, 2.5,
                                    1.0, 0.1)
    assert (eu, ev) == pytest.approx((4.0, 1.7))
    assert (3.0 + du - 0.5 * eu, 3.05 + dv - 0.5 * ev) == pytest.approx((2.0, 3.0))
    # Seen from (3, 0), in front of the face, the sensor saw free space up to 10 m wherever
    # it did not hit the face: the face goes on along x only up to the next ray beside it
    # (about 0.05 m on), the depth behind it (in its shadow) grows in full.
    free = np.full(360, 10.0)
    for k in range(360):
        a = math.radians(k)
        if math.sin(a) > 1e-9:
            x = 3.0 + 3.0 / math.tan(a)
            if 2.0 <= x <= 4.0:
                free[k] = math.hypot(x - 3.0, 3.0)
    du, dv, eu, ev = tk.full_extent(3.0, 3.05, 0.0, 2.0, 0.1, np.zeros(2, dtype=bool), ends,
                                    3.0, 0.0, free, 0.0, math.radians(1.0), 4.0, 1.7, 2.5,
                                    1.0, 0.1)
    assert 2.0 <= eu < 2.1 and ev == pytest.approx(1.7)
    assert (3.0 + du - 0.5 * eu, 3.05 + dv - 0.5 * ev) == pytest.approx((2.0, 3.0))
    # Seen from the origin, beside the face's near end: a car 1.7 m deep there would have
    # shown its end face to the rays that passed beside the face, so the depth stops where
    # the first of them (beyond free_margin_m of the face's end) passes behind the face.
    free0 = np.full(360, 10.0)
    for k in range(360):
        a = math.radians(k)
        if math.sin(a) > 1e-9 and 2.0 <= 3.0 / math.tan(a) <= 4.0:
            free0[k] = 3.0 / math.sin(a)
    _, _, eu, ev = tk.full_extent(3.0, 3.05, 0.0, 2.0, 0.1, np.zeros(2, dtype=bool), ends,
                                  0.0, 0.0, free0, 0.0, math.radians(1.0), 4.0, 1.7, 2.5,
                                  1.0, 0.1)
    assert ev < 0.4
    # Both ends of both axes seen: the box stands as measured.
    assert tk.full_extent(3.0, 3.9, 0.0, 2.0, 1.8, np.ones(2, dtype=bool), ends, 0.0, 0.0,
                          unknown, 0.0, math.radians(1.0), 4.0, 1.7, 2.5, 1.0,
                          0.1) == (0.0, 0.0, 2.0, 1.8)
    # ... unless a side so "measured" is narrower than any car (car_min_face_m): the 2.0 m
    # face seen whole is then a car's end, and the car's length goes on behind it.
    du, dv, eu, ev = tk.full_extent(3.0, 3.05, 0.0, 2.0, 0.1, np.ones(2, dtype=bool), ends,
                                    0.0, 0.0, unknown, 0.0, math.radians(1.0), 4.0, 1.7, 2.5,
                                    1.0, 0.1)
    assert (eu, ev) == pytest.approx((2.0, 4.0))
    assert 3.05 + dv - 0.5 * ev == pytest.approx(3.0)
