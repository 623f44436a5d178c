"""The danger check of the closed loop: is the path ahead free of what the ego has seen and
of what it knows (the map)? How fast may it go so that it can stop inside what it has seen?

Pure geometry on values: the path's poses ahead, the LiDAR returns, the tracks, points along
the known road boundaries and the scenario bounds. Static things are judged by their returns
(as the velocity planner judges them: a static track's box, grown from several views, would
outgrow the object); returns near a moving track's box belong to that track and count as
traffic. The map blocks a path only where the footprint (grown by the hard margin) actually
crosses it: lanes are often only a little wider than the car."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..geometry import FloatArray
from ..perception import Track
from ..vehicle import VehicleGeometry
from . import _kernels
from .behaviour import Danger


@dataclass(frozen=True)
class DangerParams:
    """``lookahead_m``: how far along the path danger is checked (a bit beyond the 10 m
    sensor). ``block_margin_m``: footprint margin of the check (below the planner's R_coll, so
    a fresh detour is not blocked at once). ``hard_margin_m``: inside this the path is blocked
    for real (the velocity planner's d_y). ``path_step_m``: resolution of sampled paths."""

    lookahead_m: float = 12.0
    block_margin_m: float = 0.05
    hard_margin_m: float = 0.02
    path_step_m: float = 0.25
    # Never outdrive the sensor: the ego can always stop, braking at braking_mps2 after a
    # reaction of reaction_s (one planning period), stop_buffer_m short of the first return
    # or map crossing on its path, and of the end of its sensor's range along the path.
    braking_mps2: float = 3.0  # 3/4 of the vehicle's 4 m/s^2: room for the PID's lag
    reaction_s: float = 0.2
    stop_buffer_m: float = 0.5
    map_step_m: float = 0.1  # spacing of the points sampled along the known map
    # A moving track that drives away along the ego's way at least this fast is followed (the
    # velocity planner's d_x ramp plus its speed); before any other (standing, crossing,
    # oncoming) the ego can always stop as before a static return (sim/loop.py traffic_stop).
    receding_speed_mps: float = 0.5

    def __post_init__(self) -> None:
        for name in ("lookahead_m", "path_step_m", "braking_mps2", "map_step_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be > 0, got {getattr(self, name)!r}")
        for name in ("reaction_s", "stop_buffer_m", "receding_speed_mps"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name}: must be >= 0, got {getattr(self, name)!r}")
        if not 0 <= self.hard_margin_m < self.block_margin_m:
            raise ValueError("hard_margin_m/block_margin_m: need 0 <= hard < block margin")


def _inside(poses: FloatArray, points: FloatArray, length: float, width: float,
            rear: float, margin: float) -> np.ndarray:
    """(poses, points) mask: point j inside the footprint at pose i, grown by ``margin``.
    The reference of the compiled kernels (sim/_kernels.py), which give the same answers."""
    c = np.cos(poses[:, 2])[:, None]
    s = np.sin(poses[:, 2])[:, None]
    dx = points[None, :, 0] - poses[:, 0:1]
    dy = points[None, :, 1] - poses[:, 1:2]
    u = c * dx + s * dy
    v = -s * dx + c * dy
    return np.asarray((u >= -rear - margin) & (u <= length - rear + margin)
                      & (np.abs(v) <= 0.5 * width + margin))


def _prepared(poses: FloatArray, points: FloatArray
              ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Writable contiguous float copies for the kernels (one compiled variant, whatever
    the caller's arrays), and the poses' cosines and sines (numpy's, as _inside takes them)."""
    poses = np.array(poses, dtype=float, order="C")
    points = np.array(points, dtype=float, order="C")
    yaw = poses[:, 2]
    return poses, np.cos(yaw), np.sin(yaw), points


def swept_mask(poses: FloatArray, points: FloatArray, length: float, width: float,
               rear: float, margin: float) -> np.ndarray:
    """Mask of the points inside the footprint (grown by ``margin``) at any of ``poses``."""
    if len(points) == 0 or len(poses) == 0:
        return np.zeros(len(points), dtype=bool)
    # (compiled: the same answer as _inside(...).any(axis=0), without the full matrix)
    poses, c, s, points = _prepared(poses, points)
    return np.asarray(_kernels.inside_any_pose(poses, c, s, points, -rear - margin,
                                               length - rear + margin, 0.5 * width + margin))


def points_in_swept_footprint(poses: FloatArray, points: FloatArray, length: float,
                              width: float, rear: float, margin: float) -> bool:
    """Whether any point lies inside the footprint (grown by ``margin``) at any of ``poses``."""
    if len(points) == 0 or len(poses) == 0:
        return False
    poses, c, s, points = _prepared(poses, points)
    return _kernels.first_pose_holding(poses, c, s, points, -rear - margin,
                                       length - rear + margin, 0.5 * width + margin) >= 0


def box_distance(poses: FloatArray, points: FloatArray, length: float, width: float,
                 rear: float) -> FloatArray:
    """(poses, points) how far each point lies outside the footprint at each pose (m; <= 0
    inside): max(lo - u, u - hi, |v| - hw) in the pose's frame. A point is inside the
    footprint grown by ``margin`` exactly when this is <= ``margin`` (as in ``_inside``)."""
    c = np.cos(poses[:, 2])[:, None]
    s = np.sin(poses[:, 2])[:, None]
    dx = points[None, :, 0] - poses[:, 0:1]
    dy = points[None, :, 1] - poses[:, 1:2]
    u = c * dx + s * dy
    v = -s * dx + c * dy
    return np.asarray(np.maximum(np.maximum(-rear - u, u - (length - rear)),
                                 np.abs(v) - 0.5 * width))


def approached(now: FloatArray, ahead: FloatArray, points: FloatArray, geom: VehicleGeometry,
               margin: float, tolerance_m: float = 0.005) -> np.ndarray:
    """Mask of the ``points`` that following ``ahead`` (poses from the ego onwards) may bring
    the footprint within ``margin`` of *closer than it already is* at the pose ``now``.

    A return that lies within the margin of the footprint where the ego already is, and that
    no pose ahead comes closer to (by more than ``tolerance_m``), is the side of something the
    ego passes at the distance it already keeps: with LiDAR range noise of a few centimetres
    such returns scatter into any margin of a few centimetres (or into the car itself, which
    no real return can be), scan after scan. They say nothing about the way ahead, and taken
    for obstacles they stopped the ego beside what it was passing for good (a path followed at
    0.066 m from a box, ``creep`` <-> ``safe_stop`` until the end). Every other point is kept:
    farther than the margin now, or one the path goes into."""
    if len(points) == 0:
        return np.ones(0, dtype=bool)
    g = geom
    # (compiled: box_distance's values at ``now`` and their minimum over ``ahead``, point by
    # point, instead of the (poses x points) matrix; the same mask, tests/test_sim_kernels.py)
    now = np.asarray(now, dtype=float).reshape(1, 3)
    ahead, c, s, points = _prepared(np.asarray(ahead, dtype=float).reshape(-1, 3), points)
    return np.asarray(_kernels.approached_mask(
        float(now[0, 0]), float(now[0, 1]), float(np.cos(now[:, 2])[0]),
        float(np.sin(now[:, 2])[0]), ahead, c, s, points, -g.rear_overhang,
        g.length - g.rear_overhang, 0.5 * g.width, float(margin), float(tolerance_m)))


def moving_returns(points: FloatArray, tracks: Sequence[Track], track_margin_m: float
                   ) -> np.ndarray:
    """Mask of the returns that belong to a moving track (within ``track_margin_m`` of its box)."""
    moving = np.zeros(len(points), dtype=bool)
    for tr in tracks:
        if tr.is_moving:
            moving |= tr.box.contains(points, tol=track_margin_m)
    return moving


def assess(ahead: FloatArray, points: FloatArray, tracks: Sequence[Track],
           geom: VehicleGeometry, p: DangerParams, track_margin_m: float,
           map_points: FloatArray | None = None, now: int | None = None,
           map_margin_m: float | None = None, s_ahead: FloatArray | None = None) -> Danger:
    """The :class:`Danger` of following the poses ``ahead`` among ``points`` and ``tracks``,
    and across the known ``map_points``. ``now``: the index in ``ahead`` of the path's pose
    where the ego is; static returns that the path does not bring closer than they already
    are there are not danger (:func:`approached`). ``map_margin_m``: the margin towards the
    map instead of ``hard_margin_m`` when smaller (the first metres of a start rung's plan,
    which keeps only that much from the map: sim/ladder.py). ``s_ahead``: the arc lengths of
    ``ahead`` (with ``now``: ``hard_ahead_m`` and ``traffic_ahead_m`` are measured along them
    from the ego's pose; without them both stay ``inf``)."""
    moving = moving_returns(points, tracks, track_margin_m)
    static_pts = points[~moving]
    if now is not None and len(static_pts) and len(ahead):
        static_pts = static_pts[approached(ahead[now], ahead[now:], static_pts, geom,
                                           p.block_margin_m)]
    g = geom
    to_map = p.hard_margin_m if map_margin_m is None else min(p.hard_margin_m, map_margin_m)
    crosses_map = map_points is not None and points_in_swept_footprint(
        ahead, map_points, g.length, g.width, g.rear_overhang, to_map)
    blocked = crosses_map or points_in_swept_footprint(
        ahead, static_pts, g.length, g.width, g.rear_overhang, p.block_margin_m)
    # Blocked only within the margin (not inside the footprint itself): the path is still
    # free, just tighter than wanted.
    hard = blocked and (crosses_map or points_in_swept_footprint(
        ahead, static_pts, g.length, g.width, g.rear_overhang, p.hard_margin_m))
    traffic = points_in_swept_footprint(ahead, points[moving], g.length, g.width,
                                        g.rear_overhang, p.block_margin_m)
    hard_ahead_m = traffic_ahead_m = math.inf
    if s_ahead is not None and now is not None and len(ahead):
        # how far ahead: from the ego's pose on, along the path (a static block 4 m ahead,
        # beyond where a give-way ends, and a car in the way of the give-way itself are
        # different things: semistructured-s1-0075)
        rest, s_rest = ahead[now:], np.asarray(s_ahead[now:], dtype=float) - s_ahead[now]
        if hard:
            hard_ahead_m = first_contact_s(rest, s_rest, static_pts, g, p.hard_margin_m)
            if crosses_map and map_points is not None:
                hard_ahead_m = min(hard_ahead_m, first_contact_s(rest, s_rest, map_points,
                                                                 g, to_map))
        if traffic:
            traffic_ahead_m = first_contact_s(rest, s_rest, points[moving], g,
                                              p.block_margin_m)
    return Danger(blocked=blocked, hard=hard, by_traffic=traffic and not blocked,
                  crosses_map=crosses_map, hard_ahead_m=hard_ahead_m,
                  traffic_ahead_m=traffic_ahead_m)


def first_contact_s(poses: FloatArray, s_values: FloatArray, points: FloatArray,
                    geom: VehicleGeometry, margin: float) -> float:
    """Arc length of the first of ``poses`` (at ``s_values``) whose footprint, grown by
    ``margin``, holds one of ``points`` (``inf`` when none does)."""
    if len(points) == 0 or len(poses) == 0:
        return float("inf")
    g = geom
    # (compiled: the first row of _inside(...).any(axis=1) that holds, found row by row)
    poses, c, s, points = _prepared(poses, points)
    first = _kernels.first_pose_holding(poses, c, s, points, -g.rear_overhang - margin,
                                        g.length - g.rear_overhang + margin,
                                        0.5 * g.width + margin)
    return float(s_values[first]) if first >= 0 else float("inf")


def stopping_speed(free_m: float, p: DangerParams) -> float:
    """The highest speed from which the ego stops within ``free_m`` (m) less the buffer:
    v * reaction + v^2 / (2 braking) = free - buffer."""
    d = free_m - p.stop_buffer_m
    if d <= 0:
        return 0.0
    if not np.isfinite(d):
        return float("inf")
    a, t = p.braking_mps2, p.reaction_s
    return float(-a * t + np.sqrt((a * t) ** 2 + 2.0 * a * d))


def sample_polylines(lines: Sequence[FloatArray], step_m: float) -> FloatArray:
    """Points every ``step_m`` (or closer) along polylines (N, 2) (for the known map)."""
    out = []
    for line in lines:
        pts = np.asarray(line, dtype=float)
        for a, b in itertools.pairwise(pts):
            n = max(1, int(np.ceil(np.hypot(*(b - a)) / step_m)))
            out.append(a + (b - a) * (np.arange(n)[:, None] / n))
        if len(pts):
            out.append(pts[-1:])
    return np.concatenate(out, axis=0) if out else np.zeros((0, 2))


def contact_ahead(pose: tuple[float, float, float], direction: int, distance_m: float,
                  points: FloatArray, geom: VehicleGeometry, step_m: float = 0.05) -> bool:
    """Whether the footprint, moved straight on by up to ``distance_m`` in ``direction``
    (+1 forwards, -1 backwards) from ``pose``, touches one of ``points``: the last guard
    against motion the path does not foresee (overshooting a cusp, rolling on noise)."""
    if len(points) == 0 or direction == 0:
        return False
    x, y, yaw = pose
    n = max(1, int(np.ceil(distance_m / step_m)))
    g = geom
    # The poses direction * linspace(0, distance, n + 1) straight on; a return inside the car
    # itself that the motion does not go into is range noise off something beside it (no
    # real return lies inside the car): not a reason to brake (``approached`` with margin 0).
    # Compiled in one pass (sim/_kernels.straight_contact, the same arithmetic; the numpy
    # composition it replaces is in tests/test_sim_kernels.py).
    return bool(_kernels.straight_contact(
        float(x), float(y), float(yaw), float(np.cos(yaw)), float(np.sin(yaw)),
        float(direction), float(distance_m), n, np.array(points, dtype=float, order="C"),
        -g.rear_overhang - 0.0, g.length - g.rear_overhang + 0.0, 0.5 * g.width + 0.0, 0.005))


def arc_contact(pose: tuple[float, float, float], direction: int, distance_m: float,
                steer_rad: float, points: FloatArray, geom: VehicleGeometry,
                step_m: float = 0.05) -> bool:
    """Whether the footprint, moved by up to ``distance_m`` in ``direction`` (+1 forwards, -1
    backwards) from ``pose`` along the arc of the steering angle ``steer_rad`` (the bicycle
    model's curvature tan(steer) / wheelbase, rear axle), touches one of ``points``: the last
    guard against the known map, which a car in a turn does not drive straight into."""
    if len(points) == 0 or direction == 0:
        return False
    kappa = math.tan(steer_rad) / geom.wheelbase
    if abs(kappa) < 1e-6:
        return contact_ahead(pose, direction, distance_m, points, geom, step_m)
    x, y, yaw = pose
    n = max(1, int(np.ceil(distance_m / step_m)))
    d = direction * np.linspace(0.0, distance_m, n + 1)
    h = yaw + kappa * d
    poses = np.column_stack([x + (np.sin(h) - math.sin(yaw)) / kappa,
                             y - (np.cos(h) - math.cos(yaw)) / kappa, h])
    return bool(np.isfinite(first_contact_s(poses, np.abs(d), points, geom, 0.0)))
