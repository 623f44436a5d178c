"""A car seen end-on (only its rear or front face) driving away from or towards a standing
ego (s6cr's CommonRoad collisions, issue 16's "speed within 0.2 m/s after 1 s"): the face
moves by speed x scan period between scans, beyond the overlap gate of a new track whose
velocity prior is 0. A young track takes such a detection (displaced along one of its axes,
the same extents, within what a plausible speed allows), so the car is one track from its
first scans; one-to-one assignment keeps two cars side by side apart. Real scans of
rectangles (sensing.scan) and detections (perception.detect); which car each track holds is
checked from its returns with shapely."""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from hybrid_planner.geometry import Pose, rectangle_corners
from hybrid_planner.perception import DetectionParams, Tracker, TrackerParams, detect
from hybrid_planner.perception.tracking import Track
from hybrid_planner.sensing import LidarParams, scan, world_segments

NOISE = 0.02
LIDAR = LidarParams(range_m=80.0, resolution_deg=0.5, noise_std_m=NOISE)
DPARAMS = DetectionParams.for_sensor(LIDAR.resolution_deg, NOISE)
DT = 0.1


def owners(points: np.ndarray, cars: list[np.ndarray], tol: float = 0.15) -> set[int]:
    """The cars (indices) whose outline some of ``points`` lie on."""
    rings = [Polygon(c).exterior for c in cars]
    out = set()
    for p in points:
        d = [r.distance(Point(p)) for r in rings]
        k = int(np.argmin(d))
        if d[k] <= tol:
            out.add(k)
    return out


def drive(cars: list[tuple[float, float, float]], scans: int = 13, seed: int = 0,
          params: TrackerParams | None = None
          ) -> list[list[tuple[Track, set[int]]]]:
    """Cars (x0, y, vx) of 4.5 x 1.8 m heading along x, scanned from a standing ego at the
    origin every DT; per scan, the tracks updated in it with the cars their returns lie on."""
    rng = np.random.default_rng(seed)
    tracker = Tracker(params if params is not None else TrackerParams())
    out = []
    for k in range(scans):
        t = k * DT
        boxes = [rectangle_corners(x0 + v * t, y, 4.5, 1.8, 0.0) for x0, y, v in cars]
        s = scan(Pose(0.0, 0.0, 0.0), world_segments(footprints=boxes), LIDAR, rng)
        tracks = tracker.update(detect(s.points, DPARAMS, origin=s.origin), t)
        out.append([(tr, owners(tr.points, boxes)) for tr in tracks
                    if tr.time_since_update_s == 0.0])
    return out


@pytest.mark.parametrize("speed", [5.0, 10.0, 20.0, -5.0, -10.0, -20.0])
def test_a_car_seen_end_on_is_one_track_with_its_speed_after_one_second(speed: float) -> None:
    # Driving away from 10 m (its rear face seen) or towards the ego from 40 m (its front).
    x0 = 10.0 if speed > 0 else 40.0
    scans = drive([(x0, 0.0, speed)])
    for k, tracks in enumerate(scans):
        assert len(tracks) == 1  # one detection, one track: the face, never a new track
        tr, on = tracks[0]
        assert on == {0}
        assert tr.id == 1
        assert tr.hits == k + 1
    last = scans[10][0][0]  # 1 s after first seen
    assert last.is_moving
    assert last.velocity[0] == pytest.approx(speed, abs=0.2)
    assert last.speed == pytest.approx(abs(speed), abs=0.2)
    # Across the motion the face's ends are sampled one bin (range x 0.5 deg) coarse and the
    # sampling error drifts slowly as the range changes: up to 0.42 m/s of lateral velocity
    # on 3 seeds x 6 speeds (docs/perception.md, known limits).
    assert abs(last.velocity[1]) < 0.5
    assert all(tr.is_moving and tr.speed == pytest.approx(abs(speed), abs=0.2)
               for (tr, _), in scans[10:])


def test_without_the_young_reach_every_scan_of_a_fast_face_started_a_new_track() -> None:
    # The failure this guards against (young_max_speed_mps = 0 turns the reach off): at
    # 10 m/s the face moves 1 m per scan, beyond gate_margin_m of a track predicted at v = 0.
    off = TrackerParams(young_max_speed_mps=0.0)
    scans = drive([(10.0, 0.0, 10.0)], scans=6, params=off)
    assert [tracks[0][0].id for tracks in scans] == [1, 2, 3, 4, 5, 6]
    assert not any(tracks[0][0].is_moving for tracks in scans)


@pytest.mark.parametrize("cars", [
    [(10.0, 0.0, 10.0), (10.0, 3.5, 10.0)],    # side by side, the same speed
    [(10.0, 0.0, 20.0), (10.0, -3.5, 20.0)],
    [(10.0, 0.0, 10.0), (12.0, 3.5, 15.0)],    # one overtaking the other
    [(40.0, 0.0, -20.0), (40.0, 3.5, -20.0)],  # both coming towards the ego
    [(30.0, 0.0, -10.0), (10.0, 3.5, 10.0)],   # passing each other
    [(10.0, 0.0, 10.0), (10.0, 2.2, 10.0)],    # 0.4 m apart
])
def test_two_cars_side_by_side_end_on_are_never_swapped(
        cars: list[tuple[float, float, float]]) -> None:
    scans = drive(cars)
    held: dict[int, set[int]] = {}
    for tracks in scans:
        for tr, on in tracks:
            held.setdefault(tr.id, set()).update(on)
    assert all(len(on) <= 1 for on in held.values())  # no track ever holds both cars
    # The car straight ahead (seen end-on) is one track from its first scan, moving at its
    # speed after 1 s.
    ahead = [[tr for tr, on in tracks if on == {0}] for tracks in scans]
    assert all(len(t) == 1 and t[0].id == ahead[0][0].id for t in ahead)
    assert ahead[10][0].is_moving
    assert ahead[10][0].velocity[0] == pytest.approx(cars[0][2], abs=0.2)


def test_a_young_track_takes_a_displaced_face_only_along_its_axes() -> None:
    # A face seen once at x = 10, then a face of the same size 1 m ahead: the same track; 1 m
    # ahead and 1 m aside (diagonal to its axes: no car drives like that): a new track; and
    # one that is 1.5 m wider: a new track.
    from hybrid_planner.perception import Detection, fit_lshape

    def face(x: float, y: float, w: float = 1.8) -> Detection:
        pts = np.column_stack([np.full(13, x), np.linspace(y - 0.5 * w, y + 0.5 * w, 13)])
        return Detection(box=fit_lshape(pts), points=pts, origin=(0.0, 0.0),
                         edge_points=pts[[0, -1]])

    for second, same in ((face(11.0, 0.0), True), (face(11.0, 1.0), False),
                         (face(11.0, 0.0, w=3.3), False)):
        tracker = Tracker(TrackerParams())
        (first,) = tracker.update([face(10.0, 0.0)], 0.0)
        tracks = tracker.update([second], 0.1)
        now = [tr.id for tr in tracks if tr.time_since_update_s == 0.0]
        assert (now == [first.id]) is same
