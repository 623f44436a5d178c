"""No phantom motion (issue 16): the causes of the parked-car speeds of the aisle scenes, each
as a hand-made sequence of detections of a car that stands still (no range noise, so any
velocity is the tracker's own doing), and movers that must still be measured.

Causes found on the scene benchmark's seeds 1-3 (docs/perception.md, "Phantom motion"):
1. an end of the car seen for the first time inside a box grown too long (by a merge with a
   neighbour's returns) was taken as the box having moved;
2. an end seen for the first time just beyond the box (within the old 0.3 m tolerance) was
   taken as a position measurement, and the box's centre moved with it;
3. the last return before a sparsely sampled end creeps along the face as the sampling
   shifts (less than one gap between returns) and the motion test took it for motion.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybrid_planner.perception import Detection, Tracker, TrackerParams, fit_lshape
from hybrid_planner.perception.tracking import Track

ORIGIN = (2.0, -2.0)


def face(x0: float, x1: float, y: float = 3.0, step: float = 0.15) -> np.ndarray:
    """Returns along the face y = const from x0 to x1 (both ends included)."""
    n = max(2, round((x1 - x0) / step) + 1)
    xs = np.linspace(x0, x1, n)
    return np.column_stack([xs, np.full(n, y)])


def detection(points: np.ndarray, edges: list[int],
              origin: tuple[float, float] = ORIGIN) -> Detection:
    """A detection of ``points`` seen from ``origin``; ``edges``: indices of the returns that
    are silhouette edges (the sensor saw past the object beside them)."""
    pts = np.asarray(points, dtype=float)
    return Detection(box=fit_lshape(pts), points=pts, origin=origin,
                     edge_points=pts[edges].reshape(-1, 2))


def run(frames: list[Detection], dt: float = 0.1) -> list[Track]:
    tracker = Tracker(TrackerParams())
    out = []
    for k, d in enumerate(frames):
        (tr,) = tracker.update([d], k * dt)
        out.append(tr)
    return out


def assert_static(tracks: list[Track]) -> None:
    assert len({tr.id for tr in tracks}) == 1
    assert not any(tr.is_moving for tr in tracks)
    assert max(tr.speed for tr in tracks) == 0.0
    assert max(tr.motion_confidence for tr in tracks) < 1.0


def test_an_end_first_seen_inside_a_box_grown_by_a_merge_moves_the_box_not_the_velocity() -> None:
    # A car's side (y = 3, x from 0 to 4.5) whose far ends are hidden (no silhouette edge):
    # for 5 scans its detection also holds a neighbour's returns up to x = 6 (a merge), so
    # the box grows to 6 m. Then the neighbour splits off and the car's end at x = 4.5 shows
    # as a silhouette edge, 1.5 m inside the box: the box's side moves there; the car
    # stands, so its velocity stays 0 and its box ends at the end seen.
    merged = [detection(face(0.0, 6.0), []) for _ in range(5)]
    alone = [detection(p, [len(p) - 1]) for p in [face(0.0, 4.5)] * 15]
    tracks = run(merged + alone)
    assert_static(tracks)
    assert max(math.hypot(*tr.raw_velocity) for tr in tracks) < 0.05
    last = tracks[-1]
    hi = last.box.center[0] + 0.5 * last.box.length
    assert hi == pytest.approx(4.5, abs=0.11)  # within the box's growth tolerance


def test_an_end_first_seen_just_beyond_the_box_is_no_measurement_of_position() -> None:
    # The side is first seen from x = 0.2 to 4.5 (its low end hidden), then its low end
    # shows as a silhouette edge 0.2 m beyond the box: the box grows to it, its centre does
    # not read as moving.
    hidden = [detection(face(0.2, 4.5), []) for _ in range(6)]
    seen = [detection(p, [0]) for p in [face(0.0, 4.5)] * 14]
    tracks = run(hidden + seen)
    assert_static(tracks)
    assert max(math.hypot(*tr.raw_velocity) for tr in tracks) < 0.05
    last = tracks[-1]
    assert last.box.center[0] - 0.5 * last.box.length == pytest.approx(0.0, abs=0.11)


def test_a_far_end_sampled_sparsely_creeping_within_one_gap_is_not_motion() -> None:
    # A side face seen at a grazing angle: returns 0.35 m apart along it, only its far end a
    # silhouette edge (the near end hidden). As the sampling shifts, the last return creeps
    # 0.3 m towards the near end over 5 scans (0.6 m/s) and then stays: within one gap
    # between returns, which is what the end is known to; the car is never reported moving.
    frames = []
    for k in range(20):
        end = 4.5 - 0.06 * min(k, 5)
        pts = face(end - 8 * 0.35, end, step=0.35)
        frames.append(detection(pts, [len(pts) - 1]))
    assert_static(run(frames))


def test_the_position_is_measured_from_the_precisely_seen_end() -> None:
    # Seen from behind its near end: the end face (x = 0, returns all at the end) and the
    # side, whose far end is sampled 0.3 m apart (its last return 0.3 m short of the corner
    # every other scan). The near end is the anchor: the far end's jitter changes only the
    # extent, never the position (the old choice, the end nearer its predicted place,
    # flipped between the two and the 0.3 m read as motion).
    frames = []
    for k in range(20):
        far = 4.5 if k % 2 == 0 else 4.2
        side = face(0.0, far, step=0.3)
        end_face = np.column_stack([np.zeros(6), np.linspace(3.0, 4.5, 6)])
        pts = np.vstack([end_face[::-1], side])
        frames.append(detection(pts, [0, len(pts) - 1], origin=(-2.0, -2.0)))
    tracks = run(frames)
    assert_static(tracks)
    assert max(math.hypot(*tr.raw_velocity) for tr in tracks) < 0.05
    lo = [tr.box.center[0] - 0.5 * tr.box.length for tr in tracks]
    assert max(abs(x) for x in lo) < 0.02


@pytest.mark.parametrize("speed", [1.0, 2.5])
def test_a_mover_seen_the_same_way_is_measured_from_its_first_scans(speed: float) -> None:
    # A car's side moving along x with both its ends edges: the anchors of the first
    # detection make the second one a measurement already, so the velocity is within
    # 0.1 m/s after 1 s and the track moves from then on.
    frames = [detection(face(0.0 + speed * 0.1 * k, 4.5 + speed * 0.1 * k), [0, -1])
              for k in range(12)]
    tracks = run(frames)
    assert tracks[-1].is_moving
    assert tracks[-1].velocity == pytest.approx((speed, 0.0), abs=0.1)
    assert tracks[10].velocity == pytest.approx((speed, 0.0), abs=0.1)
