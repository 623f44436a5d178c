"""Perception benchmark: L-shape accuracy and time, LiDAR scan time, tracker velocity error.

Run ``python benchmarks/perception.py [--cases N] [--seed S]``; prints one JSON object.
``--baseline REV`` runs the per-scan cost and the parking-aisle scenes with the perception of
git revision REV (its ``src`` exported to a temporary folder) and with this tree's, in two worker
processes driven alternately in the same run (the machine is shared: only a comparison made at
the same time means anything), timed by thread CPU time; it prints both side by side, their
ratio, and how far the detections and tracks of the two differ.
Goals (issue 3): heading error median <= 0.5 deg and p95 <= 1.5 deg at 0.02 m range noise
with 1 deg bins, <= 0.3 ms per fit, every point inside its box; one 360-ray scan against 20
boxes and 3 vehicles <= 1 ms; velocity error of a car at 1.5 m/s after 1 s of scans
<= 0.1 m/s. Issue 16 (parking-aisle scenes, ``--only scenes`` runs just these and the per-scan
cost): merge rate <= 1 %, split rate <= 2 %, parked-track IoU median >= 0.85 and p10 >= 0.6,
no parked car reported above 0.5 m/s, mover velocity error <= 0.2 m/s one second after it is
first seen, clustering + fits + tracking <= 1 ms a scan.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hybrid_planner.geometry import FloatArray, Pose, footprint_corners, polygon_edges, ray_cast
from hybrid_planner.geometry import rectangle_corners as rect
from hybrid_planner.perception import DetectionParams, Tracker, TrackerParams, detect, fit_lshape
from hybrid_planner.sensing import LidarParams, scan, world_segments


def _stats(values: list[float], digits: int = 4) -> dict[str, float]:
    a = np.asarray(values, dtype=float)
    return {
        "median": round(float(np.median(a)), digits),
        "p95": round(float(np.percentile(a, 95)), digits),
        "max": round(float(a.max()), digits),
    }


def bench_lshape(cases: int, seed: int) -> dict[str, Any]:
    """Scans of random boxes (3-5 m x 1.4-2 m, random heading, 4-9 m away, 1 deg bins)."""
    out: dict[str, Any] = {}
    for noise in (0.0, 0.02, 0.05):
        for refine, label in ((0, "paper_grid"), (10, "refined")):
            rng = np.random.default_rng(seed)  # the same boxes for every variant
            errors, times, inside, n_pts = [], [], 0, []
            for _ in range(cases):
                length, width = rng.uniform(3, 5), rng.uniform(1.4, 2)
                yaw = rng.uniform(-math.pi, math.pi)
                dist, bearing = rng.uniform(4, 9), rng.uniform(-math.pi, math.pi)
                poly = rect(dist * math.cos(bearing), dist * math.sin(bearing), length, width, yaw)
                s = scan(Pose(0, 0, 0), polygon_edges(poly), LidarParams(noise_std_m=noise), rng)
                t0 = time.perf_counter()
                box = fit_lshape(s.points, 1.0, refine=refine)
                times.append((time.perf_counter() - t0) * 1e3)
                d = (box.yaw - yaw + math.pi / 4) % (math.pi / 2) - math.pi / 4
                errors.append(abs(math.degrees(d)))
                inside += int(box.contains(s.points, tol=1e-9).all())
                n_pts.append(s.n_points)
            out[f"noise_{noise:.2f}_{label}"] = {
                "heading_error_deg": _stats(errors, 3),
                "fit_time_ms": _stats(times, 4),
                "all_points_inside_share": inside / cases,
                "points_per_cluster_median": float(np.median(n_pts)),
            }
    return out


def bench_scan(repeats: int, seed: int) -> dict[str, Any]:
    """One 360-ray scan against 20 static boxes and 3 vehicles around the sensor."""
    rng = np.random.default_rng(seed)
    boxes = [
        rect(*rng.uniform(-10, 10, 2), rng.uniform(0.5, 4), rng.uniform(0.5, 3), rng.uniform(0, 7))
        for _ in range(20)
    ]
    cars = [
        footprint_corners(*rng.uniform(-8, 8, 2), rng.uniform(0, 7), 3.0, 1.5, 0.5)
        for _ in range(3)
    ]
    segs = world_segments(boxes, footprints=cars)
    pose = Pose(0.2, -0.1, 0.3)
    params = LidarParams(noise_std_m=0.02)
    gen = np.random.default_rng(0)
    s = scan(pose, segs, params, gen)
    det_params = DetectionParams.for_sensor(1.0, 0.02)

    def timed(fn: Any) -> list[float]:
        fn()
        out = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            fn()
            out.append((time.perf_counter() - t0) * 1e3)
        return out

    return {
        "segments": int(segs.shape[0]),
        "points": s.n_points,
        "scan_ms": _stats(timed(lambda: scan(pose, segs, params, gen))),
        "generic_ray_cast_ms": _stats(timed(lambda: ray_cast(s.origin, s.angles, segs, 10.0))),
        "detect_ms": _stats(timed(lambda: detect(s.points, det_params, origin=s.origin))),
        "detections": len(detect(s.points, det_params, origin=s.origin)),
    }


def _track_car(start: tuple[float, float], yaw: float, noise: float, seed: int) -> float:
    """Velocity error (m/s) after 1 s of 20 Hz scans of a 3 x 1.5 m car at 1.5 m/s."""
    rng = np.random.default_rng(seed)
    lidar = LidarParams(noise_std_m=noise)
    dparams = DetectionParams.for_sensor(1.0, noise)
    tracker = Tracker(TrackerParams())
    tracks: tuple[Any, ...] = ()
    for k in range(21):
        t = 0.05 * k
        x, y = start[0] + 1.5 * math.cos(yaw) * t, start[1] + 1.5 * math.sin(yaw) * t
        car = footprint_corners(x, y, yaw, 3.0, 1.5, 0.5)
        s = scan(Pose(0, 0, 0), world_segments(footprints=[car]), lidar, rng)
        tracks = tracker.update(detect(s.points, dparams, origin=s.origin), t)
    seen = [tr for tr in tracks if tr.time_since_update_s == 0]
    if not seen:
        return math.inf
    track = max(seen, key=lambda tr: tr.points.shape[0])
    truth = 1.5 * np.array([math.cos(yaw), math.sin(yaw)])
    return float(np.hypot(*(np.array(track.velocity) - truth)))


def bench_tracker(cases: int, seed: int) -> dict[str, Any]:
    out: dict[str, Any] = {
        "crossing_5m_ahead_error_mps": round(_track_car((-3.0, 5.0), 0.0, 0.02, 0), 4)
    }
    for noise in (0.0, 0.02, 0.05):
        rng = np.random.default_rng(seed)
        errors = []
        for i in range(cases):
            dist, bearing = rng.uniform(4, 8), rng.uniform(-math.pi, math.pi)
            yaw = rng.uniform(-math.pi, math.pi)
            start = (dist * math.cos(bearing), dist * math.sin(bearing))
            errors.append(_track_car(start, yaw, noise, seed + i))
        out[f"random_noise_{noise:.2f}_error_mps"] = _stats(errors, 4)
        out[f"random_noise_{noise:.2f}_share_within_0.1"] = round(
            float(np.mean(np.asarray(errors) <= 0.1)), 3
        )
    return out


# -- scene benchmark (issue 16): a parking aisle passed by the ego ---------------------------

_SCENE_DT = 0.1
_SCENE_SCANS = 30
_EGO_SPEED = 2.0


def _aisle_scene(rng: np.random.Generator) -> dict[str, Any]:
    """A parking aisle along x: one row of 3-5 parked cars nose to tail (gaps 0.4-2.0 m) on
    each side of the lane, 1-3 cars at random headings behind the rows or past their ends,
    and one car driving along the other lane at 1-3 m/s. The ego drives along y = -0.8 at
    2 m/s. Returns the parked cars' (4, 2) corners, the mover's start, heading, speed and
    size, and the ego's start."""
    from shapely.geometry import Polygon

    parked: list[FloatArray] = []
    for side in (1.0, -1.0):
        x = rng.uniform(-8.0, -2.0)
        y_edge = side * rng.uniform(2.0, 2.6)  # the row's near edge, beside the lane
        for _ in range(int(rng.integers(3, 6))):
            length, width = rng.uniform(4.0, 4.8), rng.uniform(1.7, 1.9)
            cy = y_edge + side * (0.5 * width + rng.uniform(0.0, 0.2))
            yaw = rng.uniform(-0.03, 0.03) + (0.0 if rng.random() < 0.5 else math.pi)
            parked.append(rect(x + 0.5 * length, cy, length, width, yaw))
            x += length + rng.uniform(0.4, 2.0)
    polys = [Polygon(c).buffer(0.4) for c in parked]
    lane = Polygon([(-50, -2.0), (50, -2.0), (50, 2.0), (-50, 2.0)])
    n_random = int(rng.integers(1, 4))
    placed = 0
    for _ in range(200):
        if placed == n_random:
            break
        cx, cy = rng.uniform(-6.0, 14.0), rng.choice([-1.0, 1.0]) * rng.uniform(4.5, 8.0)
        yaw = rng.uniform(-math.pi, math.pi)
        c = rect(cx, cy, rng.uniform(4.0, 4.8), rng.uniform(1.7, 1.9), yaw)
        poly = Polygon(c)
        if poly.intersects(lane):
            continue
        if any(poly.intersects(q) for q in polys):
            continue
        parked.append(c)
        polys.append(poly.buffer(0.4))
        placed += 1
    mover_speed = rng.uniform(1.0, 3.0)
    forward = rng.random() < 0.5
    mover = {
        "start": (rng.uniform(-4.0, 2.0) if forward else rng.uniform(6.0, 12.0), 0.9),
        "yaw": 0.0 if forward else math.pi,
        "speed": mover_speed,
        "length": rng.uniform(4.0, 4.8),
        "width": rng.uniform(1.7, 1.9),
    }
    return {"parked": parked, "mover": mover, "ego_start": (0.0, -0.8)}


def _mover_corners(m: dict[str, Any], t: float) -> FloatArray:
    x = m["start"][0] + m["speed"] * math.cos(m["yaw"]) * t
    y = m["start"][1] + m["speed"] * math.sin(m["yaw"]) * t
    return rect(x, y, m["length"], m["width"], m["yaw"])


def _labels(points: FloatArray, cars: list[FloatArray], tol: float = 0.1) -> NDArray[np.int64]:
    """Which car (index) each return lies on: the nearest outline within ``tol``, else -1."""
    if points.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    dist = np.full((points.shape[0], len(cars)), np.inf)
    for k, c in enumerate(cars):
        a, b = c, np.roll(c, -1, axis=0)
        ab = b - a
        ap = points[:, None, :] - a[None]
        u = np.clip((ap * ab[None]).sum(-1) / (ab * ab).sum(-1)[None], 0.0, 1.0)
        d = np.hypot(*(ap - u[..., None] * ab[None]).transpose(2, 0, 1))
        dist[:, k] = d.min(axis=1)
    lab = np.argmin(dist, axis=1)
    lab[dist[np.arange(points.shape[0]), lab] > tol] = -1
    return lab


def _majority(points: FloatArray, cars: list[FloatArray]) -> int:
    lab = _labels(points, cars)
    lab = lab[lab >= 0]
    if lab.size == 0:
        return -1
    return int(np.bincount(lab).argmax())


def _overreach(box: Any, truth: Any) -> float:
    """How far (m) the track's box reaches beyond the true outline: the largest distance of
    a box corner outside the car (0 when the box lies inside it)."""
    from shapely.geometry import Point

    return max(truth.exterior.distance(Point(c)) if not truth.contains(Point(c)) else 0.0
               for c in box.corners())


def _long_axis(corners: FloatArray) -> FloatArray:
    """Unit vector along a car's longer side."""
    e1, e2 = corners[1] - corners[0], corners[3] - corners[0]
    e = e1 if np.hypot(*e1) >= np.hypot(*e2) else e2
    return np.asarray(e / np.hypot(*e), dtype=float)


def _car_length(corners: FloatArray) -> float:
    e1, e2 = corners[1] - corners[0], corners[3] - corners[0]
    return float(max(np.hypot(*e1), np.hypot(*e2)))


def _seen_free(box: Any, s: Any, range_m: float) -> float:
    """How far (m) ``box`` reaches into space the scan ``s`` saw free: the largest depth
    by which a ray of the scan passes through the box before its return (or, with no
    return, before the sensor's range), over the rays (0 when none does)."""
    c, sn = math.cos(box.yaw), math.sin(box.yaw)
    o = np.asarray(s.origin, dtype=float)
    rel = o - np.asarray(box.center)
    ou, ov = rel[0] * c + rel[1] * sn, -rel[0] * sn + rel[1] * c
    th = s.angles
    du, dv = np.cos(th) * c + np.sin(th) * sn, -np.cos(th) * sn + np.sin(th) * c
    free = np.where(s.hit, s.ranges, range_m)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1u, t2u = (-0.5 * box.length - ou) / du, (0.5 * box.length - ou) / du
        t1v, t2v = (-0.5 * box.width - ov) / dv, (0.5 * box.width - ov) / dv
    t_in = np.maximum(np.minimum(t1u, t2u), np.minimum(t1v, t2v))
    t_out = np.minimum(np.maximum(t1u, t2u), np.maximum(t1v, t2v))
    ok = (t_in <= t_out) & (t_out > 0)
    depth = np.minimum(free, t_out) - np.maximum(t_in, 0.0)
    depth = np.where(ok, depth, 0.0)
    return float(max(0.0, np.nanmax(depth))) if depth.size else 0.0


def bench_scenes(n_seeds: int, seed: int, tparams: TrackerParams | None = None) -> dict[str, Any]:
    """Parking-aisle scenes (see ``_aisle_scene``): 1 deg / 10 m LiDAR with 0.02 m range
    noise, 30 scans 0.1 s apart, the default detection and the tracker with ``tparams``
    (default parameters when None)."""
    from shapely.geometry import Polygon

    lidar = LidarParams(noise_std_m=0.02)
    dparams = DetectionParams.for_sensor(lidar.resolution_deg, lidar.noise_std_m)
    n_dets = n_merged = n_visible = n_split = n_stray = 0
    ious: list[float] = []
    box_ious: list[float] = []
    box_overreach: list[float] = []
    seen_free: list[float] = []
    box_seen_free: list[float] = []
    seen_share: list[float] = []
    low_info: list[tuple[float, float, bool, float]] = []
    overreach: list[float] = []
    parked_speeds: list[float] = []
    parked_confidence: list[float] = []  # the motion test's statistic over its threshold
    parked_raw: list[float] = []  # the filter's speed (reported only once moving)
    parked_moving = 0
    mover_errors: list[float] = []
    mover_speed_errors: list[float] = []
    mover_missing = 0
    times: list[float] = []
    n_points: list[int] = []
    n_objects: list[int] = []
    for k in range(n_seeds):
        rng = np.random.default_rng(seed * 1000 + k)
        scene = _aisle_scene(rng)
        parked = scene["parked"]
        mover = scene["mover"]
        truth = [Polygon(c) for c in parked]
        tracker = Tracker(tparams if tparams is not None else TrackerParams())
        seen_span: dict[int, tuple[float, float]] = {}  # each car's returns so far, along it
        mover_first: float | None = None
        mover_done = False
        for i in range(_SCENE_SCANS):
            t = i * _SCENE_DT
            cars = [*parked, _mover_corners(mover, t)]
            ego = Pose(scene["ego_start"][0] + _EGO_SPEED * t, scene["ego_start"][1], 0.0)
            s = scan(ego, world_segments(footprints=cars), lidar, rng)
            t0 = time.perf_counter()
            dets = detect(s.points, dparams, origin=s.origin)
            tracks = tracker.update(dets, t)
            times.append((time.perf_counter() - t0) * 1e3)
            n_points.append(s.n_points)
            n_objects.append(len(dets))
            labels = _labels(s.points, cars)
            for lab in np.unique(labels[(labels >= 0) & (labels < len(parked))]).tolist():
                along = _long_axis(parked[lab])
                q = s.points[labels == lab] @ along
                lo, hi = seen_span.get(lab, (math.inf, -math.inf))
                seen_span[lab] = (min(lo, float(q.min())), max(hi, float(q.max())))
            point_label = {tuple(p): int(lab) for p, lab in zip(s.points, labels, strict=True)}
            # Merges: detections holding returns of two or more cars.
            parts_of: dict[int, list[int]] = {}
            for det in dets:
                det_labels = np.array([point_label.get(tuple(p), -1) for p in det.points])
                labs = set(det_labels.tolist()) - {-1}
                n_dets += 1
                n_merged += int(len(labs) > 1)
                for lab in labs:
                    parts_of.setdefault(lab, []).append(int((det_labels == lab).sum()))
            # Splits: visible cars (>= 3 returns) whose returns fall into two detections of
            # at least 2 of its returns each; a lone return apart (a grazing face) is a stray.
            counts = np.bincount(labels[labels >= 0], minlength=len(cars))
            for lab in np.flatnonzero(counts >= 3):
                parts = parts_of.get(int(lab), [])
                n_visible += 1
                n_split += int(sum(x >= 2 for x in parts) > 1)
                n_stray += int(len(parts) > 1 and min(parts) == 1)
            mover_label = len(cars) - 1
            if mover_first is None and counts[mover_label] >= 3:
                mover_first = t
            for tr in tracks:
                if tr.time_since_update_s > 0:
                    continue
                lab = _majority(np.asarray(tr.points), cars)
                if lab < 0:
                    continue
                if lab < len(parked):
                    parked_speeds.append(tr.speed)
                    parked_moving += int(tr.is_moving)
                    parked_confidence.append(getattr(tr, "motion_confidence", 0.0))
                    parked_raw.append(math.hypot(*getattr(tr, "raw_velocity", (0.0, 0.0))))
                    if tr.hits >= 5:
                        full = getattr(tr, "full_box", None) or tr.box  # older: no full_box
                        seen = Polygon(tr.box.corners())
                        box_ious.append(seen.intersection(truth[lab]).area
                                        / seen.union(truth[lab]).area)
                        span = seen_span[lab]
                        seen_share.append((span[1] - span[0]) / _car_length(parked[lab]))
                        box_overreach.append(_overreach(tr.box, truth[lab]))
                        box_seen_free.append(_seen_free(tr.box, s, lidar.range_m))
                        poly = Polygon(full.corners())
                        inter = poly.intersection(truth[lab]).area
                        ious.append(inter / poly.union(truth[lab]).area)
                        overreach.append(_overreach(full, truth[lab]))
                        seen_free.append(_seen_free(full, s, lidar.range_m))
                        # What a low IoU comes from: the share of the box on its car (an
                        # association error puts the box beside it), a box thinner than
                        # any car (depth not seen), a car reaching beyond the sensor's range.
                        far = float(np.hypot(*(parked[lab] - np.array([ego.x, ego.y])).T).max())
                        low_info.append((inter / poly.area, full.width, far > lidar.range_m,
                                         full.length))
            if mover_first is not None and not mover_done and t >= mover_first + 1.0 - 1e-9:
                mover_done = True
                on_mover = [tr for tr in tracks if tr.time_since_update_s == 0
                            and _majority(np.asarray(tr.points), cars) == mover_label]
                if not on_mover:
                    mover_missing += 1
                    continue
                tr = max(on_mover, key=lambda x: x.points.shape[0])
                v = mover["speed"] * np.array([math.cos(mover["yaw"]), math.sin(mover["yaw"])])
                mover_errors.append(float(np.hypot(*(np.array(tr.velocity) - v))))
                mover_speed_errors.append(abs(tr.speed - mover["speed"]))
    speeds = np.asarray(parked_speeds)
    info = np.asarray(low_info, dtype=float).reshape(-1, 4)
    low = np.asarray(ious) < 0.6
    box_low = np.asarray(box_ious) < 0.6
    share = np.asarray(seen_share)
    beyond = info[:, 2] > 0.5
    return {
        "scenes": n_seeds,
        "scans": n_seeds * _SCENE_SCANS,
        "detections": n_dets,
        "merge_rate": round(n_merged / max(n_dets, 1), 4),
        "visible_cars": n_visible,
        "split_rate": round(n_split / max(n_visible, 1), 4),
        "stray_return_rate": round(n_stray / max(n_visible, 1), 4),
        "parked_track_iou": {
            "reports": len(ious),
            "median": round(float(np.median(ious)), 3),
            "p10": round(float(np.percentile(ious, 10)), 3),
        },
        "parked_track_overreach_m": _stats(overreach, 3),
        "parked_track_seen_free_m": _stats(seen_free, 3),
        "parked_track_box_iou": {
            "median": round(float(np.median(box_ious)), 3),
            "p10": round(float(np.percentile(box_ious, 10)), 3),
        },
        "parked_track_box_overreach_m": _stats(box_overreach, 3),
        "parked_track_box_seen_free_m": _stats(box_seen_free, 3),
        "parked_track_box_iou_below_0.6": {
            "share": round(float(box_low.mean()), 3),
            # How much of its car's length all returns on it so far span: what any box made
            # of the returns alone could know.
            "car_length_seen_share_median": round(float(np.median(share[box_low])), 3),
            "car_length_seen_under_60_pct_share": round(float(np.mean(share[box_low] < 0.6)),
                                                        3),
        },
        "parked_track_iou_below_0.6": {
            "share": round(float(low.mean()), 3),
            "box_on_its_car_median": round(float(np.median(info[low, 0])), 3),
            "low_and_box_under_80_pct_on_its_car_share_of_all": round(
                float(np.mean(low & (info[:, 0] < 0.8))), 3),
            "thinner_than_0.5m_share": round(float(np.mean(info[low, 1] < 0.5)), 3),
            "car_beyond_range_share": round(float(np.mean(beyond[low])), 3),
            "car_beyond_range_share_of_all": round(float(np.mean(beyond)), 3),
            "box_length_median_m": round(float(np.median(info[low, 3])), 2),
        },
        "parked_reports": int(speeds.size),
        "parked_max_speed_mps": round(float(speeds.max()), 3),
        "parked_share_above_0.5_mps": round(float(np.mean(speeds > 0.5)), 4),
        "parked_reported_moving": parked_moving,
        "parked_max_motion_confidence": round(float(max(parked_confidence)), 3),
        "parked_filter_speed_mps": _stats(parked_raw, 3),
        "mover_velocity_error_after_1s_mps": _stats(mover_errors, 3),
        "mover_speed_error_after_1s_mps": _stats(mover_speed_errors, 3),
        "movers_without_track_after_1s": mover_missing,
        "per_scan_ms": _stats(times, 3),
        "points_per_scan_median": float(np.median(n_points)),
        "detections_per_scan_median": float(np.median(n_objects)),
    }


def bench_ring(repeats: int, seed: int) -> dict[str, Any]:
    """Per-scan cost with a full scan: 10 parked cars on a ring 8.8 m around an ego driving
    slowly inside it (about 300 returns, 10 objects with 0.6-0.8 m gaps); clustering, fits and
    tracking."""
    rng = np.random.default_rng(seed)
    cars = []
    for k in range(10):
        a = 2 * math.pi * k / 10 + rng.uniform(-0.02, 0.02)
        cars.append(rect(8.8 * math.cos(a), 8.8 * math.sin(a), 4.2, 1.8, a + 0.5 * math.pi))
    segs = world_segments(footprints=cars)
    lidar = LidarParams(noise_std_m=0.02)
    dparams = DetectionParams.for_sensor(lidar.resolution_deg, lidar.noise_std_m)
    scans = [scan(Pose(0.02 * i, 0.0, 0.0), segs, lidar, rng) for i in range(30)]
    times: list[float] = []
    cpu: list[float] = []
    detect_cpu: list[float] = []
    for rep in range(max(1, repeats // 30)):
        tracker = Tracker(TrackerParams())
        for i, s in enumerate(scans):
            t0, c0 = time.perf_counter(), time.thread_time()
            dets = detect(s.points, dparams, origin=s.origin)
            c1 = time.thread_time()
            tracker.update(dets, 0.1 * i)
            if rep or i:  # the very first call pays for imports (and numba's cache load)
                times.append((time.perf_counter() - t0) * 1e3)
                cpu.append((time.thread_time() - c0) * 1e3)
                detect_cpu.append((c1 - c0) * 1e3)
    n_dets = len(detect(scans[0].points, dparams, origin=scans[0].origin))
    return {
        "points": scans[0].n_points,
        "detections": n_dets,
        "per_scan_ms": _stats(times, 3),
        # CPU time of this thread: on a shared machine the wall time above includes
        # waiting for a core.
        "per_scan_cpu_ms": _stats(cpu, 3),
        "detect_cpu_ms": _stats(detect_cpu, 3),
    }


def scene_outputs(n_seeds: int, seed: int) -> list[list[list[float]]]:
    """What perception reports on the parking-aisle scenes, scan by scan: each detection's
    box (cx, cy, length, width, yaw) and each track's id, box, velocity and ``is_moving``;
    for comparing two versions of the code."""
    lidar = LidarParams(noise_std_m=0.02)
    dparams = DetectionParams.for_sensor(lidar.resolution_deg, lidar.noise_std_m)
    out: list[list[list[float]]] = []
    for k in range(n_seeds):
        rng = np.random.default_rng(seed * 1000 + k)
        scene = _aisle_scene(rng)
        tracker = Tracker(TrackerParams())
        for i in range(_SCENE_SCANS):
            t = i * _SCENE_DT
            cars = [*scene["parked"], _mover_corners(scene["mover"], t)]
            ego = Pose(scene["ego_start"][0] + _EGO_SPEED * t, scene["ego_start"][1], 0.0)
            s = scan(ego, world_segments(footprints=cars), lidar, rng)
            dets = detect(s.points, dparams, origin=s.origin)
            tracks = tracker.update(dets, t)
            row: list[float] = []
            for d in dets:
                row += [*d.box.center, d.box.length, d.box.width, d.box.yaw]
            rows = [row]
            for tr in tracks:
                rows.append([float(tr.id), *tr.box.center, tr.box.length, tr.box.width,
                             tr.box.yaw, *tr.velocity, float(tr.is_moving)])
            out.append(rows)
    return out


def _worker() -> None:
    """Serve requests (one JSON line each) from the parent of ``--baseline``."""
    for line in sys.stdin:
        req = json.loads(line)
        if req["what"] == "ring":
            res: Any = bench_ring(req["repeats"], req["seed"])
        elif req["what"] == "scenes":
            res = bench_scenes(req["scenes"], req["seed"])
        else:
            res = scene_outputs(req["scenes"], req["seed"])
        sys.stdout.write(json.dumps(res) + "\n")
        sys.stdout.flush()


def _compare(rev: str, args: argparse.Namespace) -> dict[str, Any]:
    """The per-scan cost and the scene benchmark of revision ``rev`` and of this tree,
    alternately in two worker processes (module docstring)."""
    root = Path(__file__).resolve().parent.parent
    tmp = tempfile.TemporaryDirectory(prefix="perception-baseline-")
    got = subprocess.run(["git", "-C", str(root), "archive", rev, "src"], capture_output=True)
    if got.returncode != 0:
        tmp.cleanup()
        sys.stderr.write(f"benchmarks/perception.py: --baseline {rev}: not a revision of "
                         f"{root} with a src folder\n")
        raise SystemExit(2)
    archive = got.stdout
    subprocess.run(["tar", "-x", "-C", tmp.name], input=archive, check=True)
    workers = {}
    for name, src in (("baseline", Path(tmp.name) / "src"), ("current", root / "src")):
        env = dict(os.environ, PYTHONPATH=str(src))
        workers[name] = subprocess.Popen([sys.executable, __file__, "--worker"], env=env,
                                         stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                         text=True)

    def ask(name: str, req: dict[str, Any]) -> Any:
        w = workers[name]
        assert w.stdin is not None and w.stdout is not None
        w.stdin.write(json.dumps(req) + "\n")
        w.stdin.flush()
        return json.loads(w.stdout.readline())

    names = ("baseline", "current")
    ring: dict[str, list[float]] = {n: [] for n in names}
    det_cpu: dict[str, list[float]] = {n: [] for n in names}
    for n in names:  # warm-up: imports and numba's cache
        ask(n, {"what": "ring", "repeats": 30, "seed": args.seed})
    rounds = max(1, args.repeats // 60)
    for r in range(rounds):
        for n in (names if r % 2 == 0 else names[::-1]):
            res = ask(n, {"what": "ring", "repeats": 60, "seed": args.seed})
            ring[n].append(res["per_scan_cpu_ms"]["median"])
            det_cpu[n].append(res["detect_cpu_ms"]["median"])
    scenes = {n: ask(n, {"what": "scenes", "scenes": args.scenes, "seed": args.seed})
              for n in names}
    outs = {n: ask(n, {"what": "outputs", "scenes": args.scenes, "seed": args.seed})
            for n in names}
    for w in workers.values():
        assert w.stdin is not None
        w.stdin.close()
        w.wait()
    tmp.cleanup()
    same_shape = all(len(a) == len(b) and all(len(x) == len(y) for x, y in zip(a, b, strict=True))
                     for a, b in zip(outs["baseline"], outs["current"], strict=True))
    scans_equal = sum(a == b for a, b in zip(outs["baseline"], outs["current"], strict=True))
    dets_equal = sum(a[0] == b[0] for a, b in zip(outs["baseline"], outs["current"], strict=True))
    diff = 0.0
    if same_shape:
        for a, b in zip(outs["baseline"], outs["current"], strict=True):
            for x, y in zip(a, b, strict=True):
                if x:
                    diff = max(diff, float(np.max(np.abs(np.subtract(x, y)))))
    med = {n: float(np.median(ring[n])) for n in names}
    return {
        "baseline": rev,
        "ring_per_scan_cpu_ms_median_of_rounds": {n: round(med[n], 3) for n in names},
        "ring_detect_cpu_ms_median_of_rounds": {
            n: round(float(np.median(det_cpu[n])), 3) for n in names},
        "ring_rounds": rounds,
        "speed_up": round(med["baseline"] / med["current"], 2),
        "scenes": {n: {k: v for k, v in scenes[n].items() if k != "per_scan_ms"}
                   for n in names},
        "outputs": {
            "scans": len(outs["current"]),
            "scans_identical": int(scans_equal),
            "scans_with_identical_detections": int(dets_equal),
            "same_detections_and_tracks": bool(same_shape),
            "largest_difference": diff if same_shape else None,
        },
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=400, help="random boxes per L-shape variant")
    parser.add_argument("--tracks", type=int, default=40, help="random cars per noise level")
    parser.add_argument("--repeats", type=int, default=500, help="timed scans")
    parser.add_argument("--scenes", type=int, default=20, help="parking-aisle scenes (seeds)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--only", choices=("all", "scenes"), default="all",
                        help="'scenes': only the parking-aisle scenes and the per-scan cost")
    parser.add_argument("--baseline", metavar="REV",
                        help="compare with git revision REV side by side (module docstring)")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        _worker()
        return
    if args.baseline:
        print(json.dumps(_compare(args.baseline, args), indent=2))
        return
    t0 = time.perf_counter()
    result: dict[str, Any] = {
        "machine": {"python": platform.python_version(), "numpy": np.__version__},
    }
    if args.only == "all":
        result["lshape"] = bench_lshape(args.cases, args.seed)
        result["scan"] = bench_scan(args.repeats, args.seed)
        result["tracker"] = bench_tracker(args.tracks, args.seed)
    result["scenes"] = bench_scenes(args.scenes, args.seed)
    prior = bench_scenes(args.scenes, args.seed, TrackerParams(hidden_depth_m=0.0))
    result["scenes_without_hidden_depth"] = {
        k: prior[k] for k in ("parked_track_iou", "parked_track_iou_below_0.6",
                              "parked_track_overreach_m",
                              "parked_max_speed_mps", "parked_reported_moving")
    }
    result["ring_cost"] = bench_ring(args.repeats, args.seed)
    result["wall_time_s"] = round(time.perf_counter() - t0, 1)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
