"""Velocity planning (the paper's section 2.4) with three additions of ours.

The paper: d_x is the distance from the ego's front axle, along the path, to the nearest
object within the lateral range d_y of the path. The desired speed is

    v_des = 0                                     for d_x < d_x1,
    v_des = v_pref * (d_x - d_x1) / (d_x2 - d_x1)  for d_x1 <= d_x <= d_x2,
    v_des = v_pref                                for d_x > d_x2.

Beyond the paper (the closed loop needs them; each can be switched off by its parameter):

* a tracked object that moves along the path (``tracks``, objects with ``.box`` and
  ``.velocity``) is followed rather than stopped for: its along-path speed u >= 0 is added to
  the ramp, v = min(v_pref, ramp(d_x) + u), so the ramp sets the *closing* speed and the gap
  settles at d_x1 instead of the ego stopping behind a car that drives away;
* a curvature limit v <= sqrt(a_lat / |kappa|), previewed ahead with a comfortable
  deceleration so the ego is already slow when it reaches the bend;
* a smooth stop at the goal: v <= sqrt(2 a_goal r), r the arc length left from the rear axle
  (the goal pose is a rear-axle pose) to ``goal_s``.

The result is the smallest of these limits, never negative.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike

from ..geometry import OrientedBox
from ..vehicle import VehicleGeometry, VehicleState
from ._project_kernel import curvature_speed, outline_points
from .driving import to_travel_frame
from .path import TrackPath

__all__ = [
    "TrackLike",
    "VelocityDecision",
    "VelocityParams",
    "paper_speed_profile",
    "plan_velocity",
    "velocity_decision",
]


class TrackLike(Protocol):
    """Any tracked object: an oriented box and a world-frame velocity (vx, vy) in m/s."""

    @property
    def box(self) -> OrientedBox: ...

    @property
    def velocity(self) -> Any: ...


@dataclass(frozen=True, slots=True)
class VelocityParams:
    """Velocity-planner settings. The paper gives no values; ours and their reasons:

    ``preferred_speed_mps`` (v_pref): 2.0, the paper's scenes drive at about 2 m/s; the closed
    loop passes the scenario's ``desired_speed`` instead.
    ``stop_distance_m`` (d_x1): 1.5. Measured from the front axle, the ego's body reaches
    0.5 m beyond it (front overhang), so 1.5 m leaves 1 m of free space at a standstill,
    enough for the PID's lag and the detector's box error.
    ``full_speed_distance_m`` (d_x2): 5.0. The ramp's slope v_pref / (d_x2 - d_x1) = 0.57 1/s
    is a gap time constant of 1.75 s: at 2 m/s the approach needs at most ~1.2 m/s^2 of
    braking, well inside the 4 m/s^2 limit, and starts inside the 10 m sensor range.
    ``lateral_range_m`` (d_y): 1.0 = half the ego width (0.75) + 0.25 m. Larger values make
    the ego stop for the very obstacle a detour passes at a planner clearance of ~0.3 m.
    ``max_lateral_accel_mps2``: 1.5, a comfortable bound; on the tightest Hybrid A* arc
    (kappa = tan 45 deg / 2 m = 0.5 1/m) it allows 1.7 m/s.
    ``min_curve_speed_mps``: 0.5, so a sharp corner of a waypoint polyline (huge vertex
    curvature) slows the ego to a crawl without stopping it.
    ``preview_decel_mps2``: 1.0, the deceleration assumed when previewing a bend ahead.
    ``goal_decel_mps2``: 0.8, the constant deceleration of the stop at the goal.
    ``min_moving_speed_mps``: 0.1: an object-limited speed below it is 0. The ramp reaches
    zero only at d_x1, so without this the ego would creep towards d_x1 forever (exponential
    approach); with it the ego halts about 0.1 / slope = 0.18 m before d_x1.
    ``look_ahead_m``: 10.0 (>= d_x2), how far along the path objects are looked for: the
    sensor's range. Only objects within d_x2 change v_des, but the nearest one's d_x is
    reported up to here.
    ``track_margin_m``: 0.3, obstacle points within this of a tracked box belong to that
    track (so the box's along-path speed applies to them, not a standstill).
    ``use_track_speed``: follow objects that move along the path (see module docstring).
    ``max_reverse_speed_mps``: 1.0, the speed limit while reversing (issue 13: "for example
    1 m/s"); a driver backs up at walking pace, and at 1 m/s the stop at a cusp needs only
    0.63 m at ``goal_decel_mps2``. :class:`PathTracker` applies it on reverse segments of a
    :class:`DrivingPath`; forward driving never reads it.
    """

    preferred_speed_mps: float = 2.0
    stop_distance_m: float = 1.5
    full_speed_distance_m: float = 5.0
    lateral_range_m: float = 1.0
    max_lateral_accel_mps2: float = 1.5
    min_curve_speed_mps: float = 0.5
    preview_decel_mps2: float = 1.0
    goal_decel_mps2: float = 0.8
    min_moving_speed_mps: float = 0.1
    look_ahead_m: float = 10.0
    track_margin_m: float = 0.3
    use_track_speed: bool = True
    max_reverse_speed_mps: float = 1.0

    def __post_init__(self) -> None:
        if not self.preferred_speed_mps >= 0:
            raise ValueError("preferred_speed_mps: must be >= 0")
        if not (math.isfinite(self.max_reverse_speed_mps) and self.max_reverse_speed_mps > 0):
            raise ValueError("max_reverse_speed_mps: must be finite and > 0")
        if not 0 <= self.stop_distance_m < self.full_speed_distance_m:
            raise ValueError("stop_distance_m/full_speed_distance_m: need 0 <= d_x1 < d_x2")
        if not self.look_ahead_m >= self.full_speed_distance_m:
            raise ValueError("look_ahead_m: must be >= full_speed_distance_m")
        if not self.lateral_range_m > 0:
            raise ValueError("lateral_range_m: must be > 0")
        for name in ("max_lateral_accel_mps2", "preview_decel_mps2", "goal_decel_mps2"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be > 0")
        for name in ("min_curve_speed_mps", "min_moving_speed_mps", "track_margin_m"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name}: must be >= 0")

    @property
    def ramp_slope_per_s(self) -> float:
        """v_pref / (d_x2 - d_x1): how fast the desired speed grows with the gap (1/s)."""
        return self.preferred_speed_mps / (self.full_speed_distance_m - self.stop_distance_m)


@dataclass(frozen=True, slots=True)
class VelocityDecision:
    """The desired speed and why. ``speed_mps``: v_des (m/s, a magnitude). ``limit``: which
    rule set it (``"preferred"``, ``"reverse"``, ``"object"``, ``"curvature"``, ``"goal"``;
    :class:`PathTracker` adds ``"steer"``: standing at a cusp while the wheels turn).
    ``object_distance_m``: d_x to the nearest object within d_y (m, ``inf`` if none within
    look-ahead).
    ``object_speed_mps``: that object's along-path speed used (m/s, 0 for static points).
    ``front_s_m``: arc length of the front axle's foot point (m), a hint for the next call.
    ``accel_mps2``: how fast v_des itself changes as the ego moves on at its current speed
    (m/s^2, <= 0 while a stop profile is active): a feed-forward for :meth:`PID.update`, which
    otherwise lags a decelerating profile by a / kp and overruns the stop."""

    speed_mps: float
    limit: str
    object_distance_m: float
    object_speed_mps: float
    front_s_m: float
    accel_mps2: float = 0.0


def paper_speed_profile(d_x: float, params: VelocityParams, v_pref: float | None = None) -> float:
    """The three sections of section 2.4 for a static object at gap ``d_x`` (m) -> m/s."""
    v = params.preferred_speed_mps if v_pref is None else v_pref
    d1, d2 = params.stop_distance_m, params.full_speed_distance_m
    if d_x < d1:
        return 0.0
    if d_x >= d2:
        return v
    return v * (d_x - d1) / (d2 - d1)


def _curvature_limit(
    path: TrackPath, s_from: float, s_to: float, s_front: float, params: VelocityParams
) -> float:
    """Speed allowed now so that every bend in [s_from, s_to] is taken within the lateral
    acceleration bound, braking at ``preview_decel_mps2`` towards bends ahead of s_front."""
    ss, kk = path.curvature_between(s_from, s_to)
    # (compiled, _project_kernel.curvature_speed: per vertex
    #  v_bend = max(sqrt(a_lat / max(k, 1e-12)), v_min), v_now = sqrt(v_bend^2 + 2 a ahead),
    #  the smallest v_now; numpy's arithmetic, the same bits, tests/test_control.py)
    return float(curvature_speed(np.ascontiguousarray(ss, dtype=float),
                                 np.ascontiguousarray(kk, dtype=float),
                                 float(params.max_lateral_accel_mps2),
                                 float(params.min_curve_speed_mps), float(s_front),
                                 2.0 * params.preview_decel_mps2))


def velocity_decision(
    state: VehicleState,
    geometry: VehicleGeometry,
    path: TrackPath,
    obstacle_points: ArrayLike | None = None,
    tracks: Iterable[TrackLike] = (),
    params: VelocityParams | None = None,
    *,
    goal_s: float | None = None,
    preferred_speed_mps: float | None = None,
    hint_s: float | None = None,
    direction: int = 1,
    rear_s_m: float | None = None,
) -> VelocityDecision:
    """Desired speed for the ego at ``state`` on ``path`` (section 2.4, plus our limits).

    ``obstacle_points``: (K, 2) detected points in the world frame (m). ``tracks``: tracked
    objects (``.box``: OrientedBox, ``.velocity``: (vx, vy) m/s). ``goal_s``: arc length of
    the goal along ``path`` (default its end). ``preferred_speed_mps`` overrides v_pref of
    ``params``. ``hint_s``: the front axle's arc length from the last call (see
    :meth:`TrackPath.project`); pass it back from ``front_s_m`` on paths that loop.
    ``direction``: -1 to drive ``path`` backwards; ``path`` is then the travel-frame path of a
    reverse segment (``DrivingSegment.path``, headings along the motion). The state is seen
    in that frame (heading + pi, speed negated), d_x is measured from the *rear* axle (the
    leading axle now, its bumper ``rear_overhang`` behind it) along the path behind the car,
    the goal distance is the rear axle's own, v_pref is capped at
    ``params.max_reverse_speed_mps`` (``limit`` then says ``"reverse"``), and ``front_s_m``
    is the rear axle's arc length. The returned speed is a magnitude (>= 0) either way.
    ``rear_s_m``: the rear axle's own arc length on ``path`` when the caller has projected it
    (m); the goal distance then uses it instead of the estimate s_front - L, which is short
    on a bend (:class:`PathTracker` passes it on paths with cusps, where the stop at a cusp
    must be exact).
    """
    p = params if params is not None else VelocityParams()
    v_pref = p.preferred_speed_mps if preferred_speed_mps is None else float(preferred_speed_mps)
    if not v_pref >= 0:
        raise ValueError("preferred_speed_mps: must be >= 0")
    if direction not in (1, -1):
        raise ValueError("direction: must be +1 or -1")
    wb = geometry.wheelbase
    lead = wb
    speed, limit = v_pref, "preferred"
    if direction == -1:
        state = to_travel_frame(state, -1)
        lead = 0.0
        if p.max_reverse_speed_mps < v_pref:
            v_pref = speed = p.max_reverse_speed_mps
            limit = "reverse"
    fx = state.x + lead * math.cos(state.yaw)
    fy = state.y + lead * math.sin(state.yaw)
    front = path.project(fx, fy, hint_s)
    s_front = front.s
    s_end = s_front + p.look_ahead_m

    d_obj, u_obj = math.inf, 0.0

    # ---- objects: static points and tracked boxes, each becomes (d_x, along-path speed)
    pts = np.zeros((0, 2)) if obstacle_points is None else np.asarray(obstacle_points, float)
    pts = pts.reshape(-1, 2)
    track_list: Sequence[TrackLike] = list(tracks)
    candidates: list[tuple[float, float]] = []
    for tr in track_list:
        box = tr.box
        if len(pts):
            grown = OrientedBox(box.center, box.length + 2 * p.track_margin_m,
                                box.width + 2 * p.track_margin_m, box.yaw)
            pts = pts[~grown.contains(pts)]
        # (the box's outline every 0.25 m, geometry.box_outline's points, compiled)
        s_hit = path.first_contact(outline_points(box.corners(), 0.25), p.lateral_range_m,
                                   s_front, s_end)
        s_first = float(s_hit.min()) if s_hit.size else math.inf
        if not math.isfinite(s_first):
            continue
        u = 0.0
        if p.use_track_speed:
            vel = np.asarray(tr.velocity, dtype=float).reshape(2)
            yaw = path.yaw_at(s_first)
            u = max(float(vel[0] * math.cos(yaw) + vel[1] * math.sin(yaw)), 0.0)
        candidates.append((s_first - s_front, u))
    if len(pts):
        s_hit = path.first_contact(pts, p.lateral_range_m, s_front, s_end)
        s_first = float(s_hit.min())
        if math.isfinite(s_first):
            candidates.append((s_first - s_front, 0.0))
    v_ego = max(state.speed, 0.0)
    slope = v_pref / (p.full_speed_distance_m - p.stop_distance_m)
    accel = 0.0
    for d_x, u in candidates:
        if d_x < p.stop_distance_m:
            v_obj = 0.0
        else:
            v_obj = min(v_pref, paper_speed_profile(d_x, p, v_pref) + u)
        if v_obj < p.min_moving_speed_mps:
            v_obj = 0.0
        if d_x < d_obj:
            d_obj, u_obj = d_x, u
        if v_obj < speed:
            speed, limit = v_obj, "object"
            # On the ramp, d(v_des)/dt = slope * d(d_x)/dt = -slope * (v - u).
            on_ramp = 0.0 < v_obj < v_pref and d_x < p.full_speed_distance_m
            accel = -slope * max(v_ego - u, 0.0) if on_ramp else 0.0

    # ---- curvature, from the trailing axle (about s_front - L) to where braking would start
    s_rear = s_front - lead
    preview = v_pref**2 / (2.0 * p.preview_decel_mps2)
    v_curve = _curvature_limit(path, max(s_front - wb, 0.0), s_front + preview, s_front, p)
    if v_curve < speed:
        speed, limit = v_curve, "curvature"
        accel = 0.0

    # ---- smooth stop: the goal is a rear-axle pose
    g = path.length if goal_s is None else float(goal_s)
    remaining = max(g - (s_rear if rear_s_m is None else float(rear_s_m)), 0.0)
    v_goal = math.sqrt(2.0 * p.goal_decel_mps2 * remaining)
    if v_goal < speed:
        speed, limit = v_goal, "goal"
        # v = sqrt(2 a r) gives dv/dt = -a * v_ego / v_des; capped where v_des -> 0.
        accel = -p.goal_decel_mps2 * min(v_ego / max(v_goal, 1e-6), 2.0) if v_goal > 0 else 0.0

    return VelocityDecision(
        speed_mps=max(float(speed), 0.0),
        limit=limit,
        object_distance_m=d_obj,
        object_speed_mps=u_obj,
        front_s_m=s_front,
        accel_mps2=accel,
    )


def plan_velocity(
    state: VehicleState,
    geometry: VehicleGeometry,
    path: TrackPath,
    obstacle_points: ArrayLike | None = None,
    tracks: Iterable[TrackLike] = (),
    params: VelocityParams | None = None,
    *,
    goal_s: float | None = None,
    preferred_speed_mps: float | None = None,
    hint_s: float | None = None,
    direction: int = 1,
) -> float:
    """v_des in m/s: :func:`velocity_decision` without the explanation."""
    return velocity_decision(
        state, geometry, path, obstacle_points, tracks, params,
        goal_s=goal_s, preferred_speed_mps=preferred_speed_mps, hint_s=hint_s,
        direction=direction,
    ).speed_mps
