"""The traffic model of the closed loop: vehicles that follow their paths and avoid each other,
the ego, static obstacles and road boundaries by B-ORCA (paper section 3.1).

One call of ``TrafficModel.decide`` is one decision of every traffic vehicle from the true
states of everything (the traffic knows all, only the ego is limited to its sensor):

1. preferred velocity: towards a look-ahead point on the vehicle's own path at its desired
   speed, slowing to a stop at the path's end;
2. half-planes on the holonomic velocity u of the vehicle's reference point (see ``borca``):
   - its allowed velocities (speed band of one step, steering wedge), never relaxed;
   - static obstacles and road boundaries, responsibility 1: for every nearby segment the
     line separating it from the footprint; each footprint corner may approach that line
     by at most (gap - margin) within the obstacle horizon;
   - every other moving body (within ``neighbor_distance_m``): the ORCA half-planes of all
     pairs of the discs covering the two bodies, each mapped through the disc's own velocity
     map; responsibility 0.5 towards other traffic vehicles, ``ego_responsibility`` (1 by
     default) towards the ego and other non-cooperating bodies;
3. the linear program: the u closest to the preferred one in all half-planes; when they have
   no common point, the 3D program relaxes the vehicles' half-planes (then the static ones);
4. eq. (1) of ``borca`` turns u into acceleration and steering.

The ego does not run ORCA, so a vehicle that took only half would leave the other half to a
driver who does not know about it: by default the traffic takes the full responsibility
towards the ego, i.e. treats it as a moving obstacle that keeps its current velocity.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ..geometry import FloatArray, readonly
from ..vehicle import VehicleGeometry, VehicleLimits, VehicleState, step
from . import _kernels, borca
from .orca import halfplane_lines, solve_velocities
from .yielding import YieldParams, choose_preferred, frustrated_pairs

if TYPE_CHECKING:  # pragma: no cover
    from ..scenario.model import Scenario


@dataclass(frozen=True, slots=True)
class TrafficParams:
    """Parameters of the B-ORCA traffic (section 3.1). Times in s, distances in m."""

    time_horizon_s: float = 3.0
    """tau of the ORCA half-planes between moving bodies."""
    obstacle_time_horizon_s: float = 1.0
    """Horizon of the half-planes of static obstacles and road boundaries."""
    neighbor_distance_m: float = 12.0
    """Bodies whose reference points are farther apart are not considered."""
    obstacle_distance_m: float = 4.0
    """Static segments farther from the footprint are not considered."""
    discs_per_vehicle: int = 3
    """Discs covering each footprint along its axis (``borca.disc_cover``)."""
    vehicle_responsibility: float = 0.5
    """Share of the avoidance taken towards another traffic vehicle (reciprocal)."""
    ego_responsibility: float = 1.0
    """Share taken towards the ego and other bodies that do not run ORCA."""
    static_responsibility: float = 1.0
    """Share taken towards static obstacles and road boundaries (they take none)."""
    safety_margin_m: float = 0.05
    """Added to every disc radius and footprint, on top of the tracking-error bound."""
    lookahead_m: float = 2.0
    """Minimal distance along the path to the point the preferred velocity aims at."""
    lookahead_time_s: float = 1.0
    """The look-ahead grows with speed: max(lookahead_m, lookahead_time_s * speed)."""
    stop_decel_mps2: float = 1.0
    """Comfortable deceleration used to stop at the end of the path."""
    goal_tolerance_m: float = 0.1
    """A vehicle whose reference point is this close to its path's end wants to stand."""
    past_end_radius_m: float = 0.5
    """A vehicle past its path's end (its projection on the path is at the end) stands when
    it is this close to the end; farther off (it was pushed aside) it drives to the end."""
    rigid_disc_velocities: bool = False
    """Map each disc's ORCA half-plane through its rigid-body velocity (eq. 2 of ``borca``)
    instead of letting every disc translate with u (B-ORCA's holonomic trajectory)."""
    detour_step_deg: float = 10.0
    """When the straight line to the look-ahead point is blocked by a static segment, the
    preferred direction turns by multiples of this angle (left first) up to 90 deg until the
    corridor of the vehicle's width is free: ORCA alone stops in front of an obstacle."""
    detour_lookahead_m: float = 6.0
    """Length of the corridor checked ahead of the reference point for a detour."""
    detour_clearance_m: float = 0.4
    """Clearance beyond the half-width that the corridor of a detour must keep."""
    bounds_as_walls: bool = False
    """Treat the world bounds as boundaries too (off by default: paths may leave the world)."""
    yielding: YieldParams = field(default_factory=YieldParams)
    """Right of way (priority by id, keep right) applied to the preferred velocities, so
    that crowded encounters do not freeze (``yielding``)."""

    def __post_init__(self) -> None:
        positive = ("time_horizon_s", "obstacle_time_horizon_s", "neighbor_distance_m",
                    "obstacle_distance_m", "lookahead_m", "stop_decel_mps2", "goal_tolerance_m",
                    "past_end_radius_m",
                    "detour_step_deg", "detour_lookahead_m")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be > 0")
        if self.lookahead_time_s < 0 or self.safety_margin_m < 0:
            raise ValueError("lookahead_time_s and safety_margin_m must be >= 0")
        if self.discs_per_vehicle < 1:
            raise ValueError("discs_per_vehicle must be >= 1")
        for name in ("vehicle_responsibility", "ego_responsibility", "static_responsibility"):
            value = getattr(self, name)
            if not 0 < value <= 1:
                raise ValueError(f"{name} must lie in (0, 1]")


TRAFFIC_LIMITS = VehicleLimits(max_reverse_speed_mps=1.0)
"""Default limits of a traffic vehicle: the ego's defaults, and it may back up at 1 m/s (it
does so only to get out of a deadlock, ``YieldParams.escape_*``)."""


@dataclass(frozen=True, eq=False)
class TrafficAgent:
    """A traffic vehicle: id, initial state, footprint, the path (N, 2) its reference point
    (the footprint centre, ``borca.reference_offset``) follows, desired speed (m/s), limits."""

    id: str
    state: VehicleState
    geometry: VehicleGeometry = field(default_factory=VehicleGeometry)
    path: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    desired_speed: float = 1.5
    limits: VehicleLimits = field(default_factory=lambda: TRAFFIC_LIMITS)

    def __post_init__(self) -> None:
        path = np.asarray(self.path, dtype=float).reshape(-1, 2)
        if len(path) < 1 or not np.all(np.isfinite(path)):
            raise ValueError(f"traffic vehicle {self.id!r}: path needs >= 1 finite point")
        if not (math.isfinite(self.desired_speed) and self.desired_speed >= 0):
            raise ValueError(f"traffic vehicle {self.id!r}: desired_speed must be >= 0")
        object.__setattr__(self, "path", readonly(path))


@dataclass(frozen=True, slots=True)
class EgoObservation:
    """A moving body that does not run ORCA (the ego, or a scripted vehicle): its true state
    and footprint. ``responsibility`` overrides ``TrafficParams.ego_responsibility``."""

    state: VehicleState
    geometry: VehicleGeometry = field(default_factory=VehicleGeometry)
    id: str = "ego"
    responsibility: float | None = None


_PASSIVE_LIMITS = VehicleLimits()


class TrafficControl(NamedTuple):
    """One vehicle's command for ``vehicle.step``: acceleration (m/s^2), steering (rad)."""

    accel: float
    steer: float


@dataclass(frozen=True, eq=False)
class TrafficDecision:
    """Everything one decision computed, in the order of ``TrafficModel.agents``.

    ``velocities`` and ``preferred`` (A, 2) are the chosen and preferred reference-point
    velocities (m/s); ``status`` (A,) 0 when every half-plane held, 1 when the vehicles'
    half-planes had to be relaxed, 2 when static ones were relaxed too; ``line_count`` (A,).
    """

    ids: tuple[str, ...]
    controls: dict[str, TrafficControl]
    velocities: FloatArray
    preferred: FloatArray
    status: np.ndarray
    line_count: np.ndarray


@dataclass(frozen=True, eq=False)
class _Path:
    points: FloatArray  # (N, 2)
    starts: FloatArray  # (S, 2) segment starts
    vectors: FloatArray  # (S, 2)
    lengths: FloatArray  # (S,)
    cumulative: FloatArray  # (S,) arc length at each segment start
    total: float


def _prepare_path(points: FloatArray) -> _Path:
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(p) == 1:
        p = np.vstack([p, p])
    vec = np.diff(p, axis=0)
    lengths = np.hypot(vec[:, 0], vec[:, 1])
    cumulative = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
    return _Path(readonly(p), readonly(p[:-1]), readonly(vec), readonly(lengths),
                 readonly(cumulative), float(lengths.sum()))


def _path_point(path: _Path, s: float) -> FloatArray:
    s = min(max(s, 0.0), path.total)
    i = int(np.searchsorted(path.cumulative, s, side="right") - 1)
    i = min(max(i, 0), len(path.lengths) - 1)
    frac = 0.0 if path.lengths[i] <= 0 else (s - path.cumulative[i]) / path.lengths[i]
    return np.asarray(path.starts[i] + min(frac, 1.0) * path.vectors[i])


def preferred_velocity(
    path: _Path, point: FloatArray, speed: float, desired_speed: float, params: TrafficParams
) -> FloatArray:
    """Velocity (2,) in m/s towards the look-ahead point on the path, at the desired speed,
    slowed so that the vehicle can stop at the path's end with ``stop_decel_mps2``."""
    rel = point[None, :] - path.starts
    ll = np.where(path.lengths > 0, path.lengths**2, 1.0)
    t = np.clip(np.einsum("ij,ij->i", rel, path.vectors) / ll, 0.0, 1.0)
    foot = path.starts + t[:, None] * path.vectors
    dist = np.hypot(*(point[None, :] - foot).T)
    i = int(np.argmin(dist))
    s_here = float(path.cumulative[i] + t[i] * path.lengths[i])
    remaining = path.total - s_here
    end = np.asarray(path.points[-1])
    to_end = float(np.hypot(*(end - point)))
    # At (or past) the end of its path a vehicle wants to stand still.
    if to_end <= params.goal_tolerance_m or (
            remaining <= params.goal_tolerance_m and to_end <= params.past_end_radius_m):
        return np.zeros(2)
    lookahead = max(params.lookahead_m, params.lookahead_time_s * speed)
    target = _path_point(path, s_here + lookahead)
    direction = target - point
    norm = float(np.hypot(*direction))
    if norm < 1e-9:
        return np.zeros(2)
    stop_speed = math.sqrt(2.0 * params.stop_decel_mps2 * max(remaining, to_end))
    return direction / norm * min(desired_speed, stop_speed)


@dataclass(frozen=True, eq=False)
class _Body:
    """Per (footprint, limits) constants, computed once."""

    d_c: float
    disc_offsets: FloatArray
    disc_radius: float
    corners: FloatArray
    err_c0: float
    err_c1: float
    reach: float  # circumradius about the reference point, m


@lru_cache(maxsize=256)
def _body(geometry: VehicleGeometry, limits: VehicleLimits, discs: int) -> _Body:
    cover = borca.disc_cover(geometry, discs)
    corners = borca.corner_offsets(geometry)
    c0, c1 = borca.tracking_error_coefficients(geometry, limits)
    reach = float(np.max(np.hypot(corners[:, 0], corners[:, 1])))
    return _Body(borca.reference_offset(geometry), cover.offsets_m, cover.radius_m, corners,
                 c0, c1, reach)


def _preferred_many(
    starts: FloatArray,
    vectors: FloatArray,
    lengths: FloatArray,
    cumulative: FloatArray,
    total: FloatArray,
    ends: FloatArray,
    point: FloatArray,
    speed: FloatArray,
    desired: FloatArray,
    params: TrafficParams,
) -> FloatArray:
    """``preferred_velocity`` for A vehicles whose paths are padded to S segments (padding
    repeats the last segment; its cumulative length is ``inf``). Compiled
    (traffic/_kernels.py); the numpy original is in tests/test_traffic.py, which checks that
    both give the same bits."""
    def c_array(a: FloatArray) -> FloatArray:
        return np.array(a, dtype=float, order="C")

    return np.asarray(_kernels.preferred_many(
        c_array(starts), c_array(vectors), c_array(lengths), c_array(cumulative),
        c_array(total), c_array(ends), c_array(point), c_array(speed), c_array(desired),
        float(params.goal_tolerance_m), float(params.past_end_radius_m),
        float(params.lookahead_m), float(params.lookahead_time_s),
        float(params.stop_decel_mps2)))


def _turn_forward(preferred: FloatArray, yaw: FloatArray, max_turn: float) -> FloatArray:
    """Preferred velocities more than ``max_turn`` (rad) off the heading, turned to that
    angle on their side: a car cannot follow a velocity behind it (the allowed set is a
    forward wedge, the closest point to such a velocity is standing still), but it can drive
    a turn towards it."""
    ang = np.arctan2(preferred[:, 1], preferred[:, 0])
    off = (ang - yaw + math.pi) % (2 * math.pi) - math.pi
    speed = np.hypot(preferred[:, 0], preferred[:, 1])
    wide = (np.abs(off) > max_turn) & (speed > 1e-9)
    if not wide.any():
        return preferred
    new = yaw + np.sign(off) * max_turn
    out = preferred.copy()
    out[wide] = speed[wide, None] * np.stack([np.cos(new[wide]), np.sin(new[wide])], axis=1)
    return out


def _no_orbit(preferred: FloatArray, raw: FloatArray, ref: FloatArray, ends: FloatArray,
              wheelbase: FloatArray, max_steer: FloatArray) -> FloatArray:
    """Drive straight on while the path's end lies inside the vehicle's tightest turning
    circle on its side: turning towards it would only circle round it for ever (a car that
    missed its goal by a metre); straight on, it soon lies outside and can be reached."""
    x, y, yaw = raw[:, 0], raw[:, 1], raw[:, 2]
    h = np.stack([np.cos(yaw), np.sin(yaw)], axis=1)
    hp = np.stack([-h[:, 1], h[:, 0]], axis=1)
    to_end = ends - ref
    side = np.sign(np.einsum("ij,ij->i", hp, to_end))
    radius = wheelbase / np.tan(max_steer)  # rear axle
    centre = np.stack([x, y], axis=1) + (side * radius)[:, None] * hp
    d_end = np.hypot(*(ends - centre).T)
    reach = np.hypot(radius, np.hypot(*(ref - np.stack([x, y], axis=1)).T))
    speed = np.hypot(preferred[:, 0], preferred[:, 1])
    orbit = (d_end < reach) & (speed > 1e-9) & (np.hypot(*to_end.T) < 2.0 * reach)
    if not orbit.any():
        return preferred
    out = preferred.copy()
    out[orbit] = speed[orbit, None] * h[orbit]
    return out


def _segment_distances(a0: FloatArray, a1: FloatArray, b0: FloatArray, b1: FloatArray
                       ) -> FloatArray:
    """Distances between segments a0-a1 and b0-b1 (broadcast), 0 where they cross. (The
    corridor check uses its compiled form, ``_kernels.corridor_distances``; this stays as
    its reference.)"""
    ea, eb = a1 - a0, b1 - b0

    def pd(pt: FloatArray, s0: FloatArray, e: FloatArray) -> FloatArray:
        q = _closest_on_segments(pt, s0, e)
        return np.asarray(np.hypot(q[..., 0] - pt[..., 0], q[..., 1] - pt[..., 1]))

    d = np.minimum(np.minimum(pd(a0, b0, eb), pd(a1, b0, eb)),
                   np.minimum(pd(b0, a0, ea), pd(b1, a0, ea)))

    def cross(u: FloatArray, v: FloatArray) -> FloatArray:
        return np.asarray(u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0])

    d1, d2 = cross(ea, b0 - a0), cross(ea, b1 - a0)
    d3, d4 = cross(eb, a0 - b0), cross(eb, a1 - b0)
    crossing = (d1 * d2 < 0) & (d3 * d4 < 0)
    return np.asarray(np.where(crossing, 0.0, d))


def _closest_on_segments(points: FloatArray, seg_a: FloatArray, seg_e: FloatArray
                         ) -> FloatArray:
    """Closest points (..., 2) on segments a + t e (broadcast against ``points``)."""
    ee = np.einsum("...j,...j->...", seg_e, seg_e)
    ee = np.where(ee > 0, ee, 1.0)
    t = np.clip(np.einsum("...j,...j->...", points - seg_a, seg_e) / ee, 0.0, 1.0)
    return np.asarray(seg_a + t[..., None] * seg_e)


class _Standing(NamedTuple):
    """Footprint edges (S, 2, 2) of standing bodies, the body (S,) of each edge and that
    body's footprint centre (S, 2)."""

    edges: FloatArray
    owner: np.ndarray
    centre: FloatArray


class TrafficModel:
    """B-ORCA traffic over fixed agents and static geometry; ``decide`` is called every step.

    Args:
        agents: the cooperating traffic vehicles.
        static_polygons: obstacle polygons (K, 2); every edge is a segment of responsibility 1.
        boundaries: road boundary polylines (N, 2), the same.
        bounds: (xmin, ymin, xmax, ymax) of the world, walls only with ``bounds_as_walls``.
        params: the stage's parameters.
    """

    def __init__(
        self,
        agents: Sequence[TrafficAgent],
        static_polygons: Sequence[FloatArray] = (),
        boundaries: Sequence[FloatArray] = (),
        bounds: tuple[float, float, float, float] | None = None,
        params: TrafficParams | None = None,
    ) -> None:
        self.params = params if params is not None else TrafficParams()
        self.agents: tuple[TrafficAgent, ...] = tuple(agents)
        ids = [a.id for a in self.agents]
        if len(set(ids)) != len(ids):
            raise ValueError("traffic agent ids must be unique")
        self._paths = tuple(_prepare_path(a.path) for a in self.agents)
        n_seg = max((len(pp.lengths) for pp in self._paths), default=1)

        def pad(arr: FloatArray, inf: bool = False) -> FloatArray:
            extra = np.repeat(arr[-1:], n_seg - len(arr), axis=0)
            if inf:
                extra = np.full_like(extra, np.inf)
            return np.concatenate([arr, extra])

        self._p_starts = np.stack([pad(pp.starts) for pp in self._paths]) if self.agents \
            else np.zeros((0, 1, 2))
        self._p_vectors = np.stack([pad(pp.vectors) for pp in self._paths]) if self.agents \
            else np.zeros((0, 1, 2))
        self._p_lengths = np.stack([pad(pp.lengths) for pp in self._paths]) if self.agents \
            else np.zeros((0, 1))
        self._p_cumulative = np.stack([pad(pp.cumulative, True) for pp in self._paths]) \
            if self.agents else np.zeros((0, 1))
        self._p_total = np.array([pp.total for pp in self._paths])
        self._p_ends = np.array([pp.points[-1] for pp in self._paths]).reshape(-1, 2)
        self._desired = np.array([a.desired_speed for a in self.agents])
        self._half_width = np.array([0.5 * a.geometry.width for a in self.agents])
        self._half_length = np.array([0.5 * a.geometry.length for a in self.agents])
        lims = [a.limits for a in self.agents]
        self._max_speed = np.array([lim.max_speed_mps for lim in lims])
        self._max_accel = np.array([lim.max_accel_mps2 for lim in lims])
        self._max_decel = np.array([lim.max_decel_mps2 for lim in lims])
        self._max_steer = np.array([lim.max_steer for lim in lims])
        self._steer_rate = np.array([
            math.radians(lim.max_steer_rate_deg_s) if lim.max_steer_rate_deg_s is not None
            else math.inf for lim in lims])
        segs: list[FloatArray] = []
        for poly in static_polygons:
            p = np.asarray(poly, dtype=float).reshape(-1, 2)
            if len(p) >= 2:
                segs.append(np.stack([p, np.roll(p, -1, axis=0)], axis=1))
        for line in boundaries:
            p = np.asarray(line, dtype=float).reshape(-1, 2)
            if len(p) >= 2:
                segs.append(np.stack([p[:-1], p[1:]], axis=1))
        if self.params.bounds_as_walls and bounds is not None:
            x0, y0, x1, y1 = bounds
            box = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)
            segs.append(np.stack([box, np.roll(box, -1, axis=0)], axis=1))
        self.segments = readonly(np.concatenate(segs) if segs else np.zeros((0, 2, 2)))
        self.bounds = bounds
        y = self.params.yielding
        # Memory of the deadlock escape: seconds stood while blocked, seconds of back-up left.
        self._blocked_s = np.zeros(len(self.agents))
        self._escape_s = np.zeros(len(self.agents))
        # Memory of frustrated pairs: seconds each vehicle has been refused its way, seconds
        # left that it gives way to a frustrated one, and to which (-1: none).
        self._frustrated_s = np.zeros(len(self.agents))
        self._give_way_s = np.zeros(len(self.agents))
        self._give_way_to = np.full(len(self.agents), -1, np.int64)
        d_ref = np.array([borca.reference_offset(a.geometry) for a in self.agents])
        wheel = np.array([a.geometry.wheelbase for a in self.agents])
        self._wedge = np.arctan(d_ref * np.tan(self._max_steer) / wheel)
        self._escape_time_s = y.escape_time_s
        self._escape_speed = np.array([min(y.escape_speed_mps, lim.max_reverse_speed_mps)
                                       for lim in lims])
        # Order of way: the sorted ids (a deterministic symmetry breaker); rank 0 goes first.
        self._rank = np.argsort(np.argsort(np.array(ids, dtype=object), kind="stable"),
                                kind="stable").astype(np.int64)

    def initial_states(self) -> dict[str, VehicleState]:
        return {a.id: a.state for a in self.agents}

    def decide(
        self,
        states: Mapping[str, VehicleState],
        ego: EgoObservation | None = None,
        dt: float = 0.05,
        others: Sequence[EgoObservation] = (),
    ) -> dict[str, TrafficControl]:
        """Controls (accel m/s^2, steer rad) of every traffic vehicle for the next ``dt`` s.

        ``states`` holds the true state of every agent (missing ones: their initial state);
        ``ego`` and ``others`` are moving bodies that do not take part in ORCA.
        """
        return self.plan(states, ego, dt, others).controls

    def plan(
        self,
        states: Mapping[str, VehicleState],
        ego: EgoObservation | None = None,
        dt: float = 0.05,
        others: Sequence[EgoObservation] = (),
    ) -> TrafficDecision:
        """``decide`` with everything it computed (``TrafficDecision``)."""
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError("dt must be > 0")
        p = self.params
        n_agents = len(self.agents)
        ids = tuple(a.id for a in self.agents)
        if n_agents == 0:
            empty = np.zeros((0, 2))
            return TrafficDecision(ids, {}, empty, empty, np.zeros(0, np.int64),
                                   np.zeros(0, np.int64))
        passive = ([ego] if ego is not None else []) + list(others)
        st = [states.get(a.id, a.state) for a in self.agents] + [o.state for o in passive]
        geoms = [a.geometry for a in self.agents] + [o.geometry for o in passive]
        # The limits of a passive body only size its tracking-error margin.
        bodies = [_body(a.geometry, a.limits, p.discs_per_vehicle) for a in self.agents] + [
            _body(o.geometry, _PASSIVE_LIMITS, p.discs_per_vehicle) for o in passive]
        raw = np.array([(s.x, s.y, s.yaw, s.speed, s.steer) for s in st], dtype=float)
        x, y, yaw, speed, steer = raw.T
        wheelbase = np.array([g.wheelbase for g in geoms])
        d_c = np.array([b.d_c for b in bodies])
        cos_h, sin_h = np.cos(yaw), np.sin(yaw)
        ref = np.stack([x + d_c * cos_h, y + d_c * sin_h], axis=1)

        # Enlargement of every footprint: the one-step tracking error plus the margin.
        v_step = np.abs(speed) + np.concatenate(
            [self._max_accel, np.full(len(passive), _PASSIVE_LIMITS.max_accel_mps2)]) * dt
        grow = 0.5 * dt * dt * (np.array([b.err_c0 for b in bodies])
                                + np.array([b.err_c1 for b in bodies]) * v_step**2)
        grow += p.safety_margin_m

        # --- allowed velocities (never relaxed) --------------------------------------------
        na = n_agents
        # Backing out of a deadlock (``yielding.escape_*``): reverse gear for a while.
        backing = self._escape_s > 0
        allowed, allowed_b2, radius = borca.allowed_halfplanes_many(
            yaw[:na], speed[:na], steer[:na], d_c[:na], wheelbase[:na], self._max_speed,
            self._max_accel, self._max_decel, self._max_steer, self._steer_rate * dt, dt,
            np.where(backing, self._escape_speed, 0.0))
        allowed_n = allowed.reshape(-1, 2)
        allowed_b = allowed_b2.reshape(-1)
        allowed_owner = np.repeat(np.arange(n_agents), 4)

        # --- static segments: separating line of footprint and segment ---------------------
        static_n, static_b, static_owner = self._static_halfplanes(
            ref[:na], yaw[:na], d_c[:na], grow[:na], bodies[:na])

        # --- moving bodies: ORCA of every disc pair ----------------------------------------
        agent_n, agent_b, agent_owner = self._agent_halfplanes(
            ref, yaw, speed, steer, wheelbase, d_c, grow, bodies, n_agents, passive, dt)

        # --- preferred velocities ----------------------------------------------------------
        preferred = _preferred_many(
            self._p_starts, self._p_vectors, self._p_lengths, self._p_cumulative, self._p_total,
            self._p_ends, ref[:na], speed[:na], self._desired, p)
        if p.yielding.enabled:
            preferred = _turn_forward(preferred, yaw[:na], math.radians(p.yielding.max_turn_deg))
            preferred = _no_orbit(preferred, raw[:na], ref[:na], self._p_ends, wheelbase[:na],
                                  self._max_steer)
        standing = self._standing_segments(raw, geoms) if p.yielding.enabled else None
        preferred = self._detour(preferred, ref[:na], yaw[:na], standing)
        if p.yielding.enabled:
            vel = borca.point_velocities(yaw, speed, steer, wheelbase, d_c, np.zeros(len(yaw)),
                                         np.zeros(len(yaw)))
            offs = np.stack([b.disc_offsets for b in bodies])
            rad = np.array([b.disc_radius for b in bodies]) + grow

            def right_clear(agents: np.ndarray, ang: FloatArray) -> np.ndarray:
                return self._corridor_clear(agents, ang[:, None], ref[:na], standing)[:, 0]

            preferred, _ = choose_preferred(
                preferred, ref, yaw, vel, offs, rad, np.array([0.5 * g.width for g in geoms]),
                na, self._rank, p.neighbor_distance_m, right_clear, p.yielding)
            # Giving way to a frustrated vehicle (``yielding.frustrated_pairs``): stand.
            wanted = preferred
            preferred = np.where((self._give_way_s > 0)[:, None], 0.0, preferred)

        if backing.any():
            heading = np.stack([np.cos(yaw[:na]), np.sin(yaw[:na])], axis=1)
            preferred = np.where(backing[:, None], -self._escape_speed[:, None] * heading,
                                 preferred)

        # --- stack per agent: allowed, static, vehicles; then the linear programs ----------
        normals = np.concatenate([allowed_n, static_n, agent_n])
        offsets = np.concatenate([allowed_b, static_b, agent_b])
        owner = np.concatenate([allowed_owner, static_owner, agent_owner])
        category = np.concatenate([np.zeros(len(allowed_b), np.int64),
                                   np.ones(len(static_b), np.int64),
                                   np.full(len(agent_b), 2, np.int64)])
        pts, dirs, valid = halfplane_lines(normals, offsets)
        # A constraint independent of u (a zero normal) cannot be helped; keep the others.
        keep = valid | (category == 0)
        order = np.lexsort((category[keep], owner[keep]))
        pts, dirs = pts[keep][order], dirs[keep][order]
        owner_k, cat_k = owner[keep][order], category[keep][order]
        counts = np.bincount(owner_k, minlength=n_agents)
        offsets_idx = np.concatenate([[0], np.cumsum(counts)])
        n_keep = np.full(n_agents, 4, np.int64)
        n_hard = n_keep + np.bincount(owner_k[cat_k == 1], minlength=n_agents)
        u, status = solve_velocities(pts, dirs, offsets_idx, n_keep, n_hard, radius, preferred)

        accel, steer_cmd = borca.controls_from_velocity(
            u, yaw[:na], speed[:na], steer[:na], wheelbase[:na], d_c[:na], self._max_accel,
            self._max_decel, self._max_steer, dt, backing)
        if p.yielding.enabled:
            self._remember_blocking(preferred, u, speed[:na], backing, dt)
            self._remember_frustration(wanted, u, speed[:na], ref, yaw, vel, offs, rad, dt)
        controls = {
            a.id: TrafficControl(float(accel[i]), float(steer_cmd[i]))
            for i, a in enumerate(self.agents)
        }
        return TrafficDecision(ids, controls, readonly(u), readonly(preferred),
                               readonly(status, np.int64), readonly(counts, np.int64))

    def _remember_frustration(self, wanted: FloatArray, u: FloatArray, speed: FloatArray,
                              ref: FloatArray, yaw: FloatArray, vel: FloatArray,
                              offs: FloatArray, rad: FloatArray, dt: float) -> None:
        """Count how long each vehicle has been refused its way and start the give-way of
        the lower-ranked vehicle of a frustrated pair (``yielding.frustrated_pairs``)."""
        y = self.params.yielding
        self._give_way_s = np.maximum(self._give_way_s - dt, 0.0)
        self._give_way_to = np.where(self._give_way_s > 0, self._give_way_to, -1)
        # A vehicle that gives way or backs up is not refused anything.
        busy = (self._give_way_s > 0) | (self._escape_s > 0)
        self._frustrated_s, give_way = frustrated_pairs(
            np.where(busy[:, None], 0.0, wanted), u, speed, ref, yaw, vel, offs, rad,
            len(self.agents), self._rank, self.params.neighbor_distance_m, self._wedge,
            self._frustrated_s, dt, y)
        start = give_way >= 0
        self._give_way_s = np.where(start, y.frustrated_give_way_s, self._give_way_s)
        self._give_way_to = np.where(start, give_way, self._give_way_to)

    def _remember_blocking(self, preferred: FloatArray, u: FloatArray, speed: FloatArray,
                           backing: np.ndarray, dt: float) -> None:
        """Count how long each vehicle has stood although it wants to go (its preferred
        velocity is not zero, so it does not give way) and ORCA lets it not move. After
        ``escape_after_s`` it backs up for ``escape_time_s``: a car whose nose is against
        another car cannot turn away from it forwards. A back-up ends early when the
        vehicle cannot move backwards either."""
        y = self.params.yielding
        want = np.hypot(preferred[:, 0], preferred[:, 1]) > y.blocked_pref_mps
        still = np.hypot(u[:, 0], u[:, 1]) < y.blocked_speed_mps
        stuck = want & still & (np.abs(speed) < y.blocked_speed_mps) & ~backing
        self._blocked_s = np.where(stuck, self._blocked_s + dt, 0.0)
        start = (self._blocked_s >= y.escape_after_s) & (self._escape_speed > 0)
        self._escape_s = np.where(backing, self._escape_s - dt, self._escape_s)
        began = self._escape_time_s - self._escape_s
        # Backing but not moving once it could have started: blocked behind too.
        stopped = backing & still & (began > y.escape_start_s)
        self._escape_s = np.where(stopped, 0.0, self._escape_s)
        self._escape_s = np.where(start, self._escape_time_s, self._escape_s)
        self._blocked_s = np.where(start, 0.0, self._blocked_s)

    def _standing_segments(self, raw: FloatArray, geoms: Sequence[VehicleGeometry]
                           ) -> _Standing | None:
        """The bodies that stand (slower than ``yielding.standing_speed_mps``): obstacles to
        drive round, like the static ones."""
        slow = np.nonzero(np.abs(raw[:, 3]) < self.params.yielding.standing_speed_mps)[0]
        if len(slow) == 0:
            return None
        edges, centres = [], []
        for b in slow.tolist():
            g = geoms[b]
            c = g.corners(raw[b, 0], raw[b, 1], raw[b, 2])
            edges.append(np.stack([c, np.roll(c, -1, axis=0)], axis=1))
            centres.append(np.repeat(c.mean(axis=0)[None], 4, axis=0))
        return _Standing(np.concatenate(edges), np.repeat(slow, 4), np.concatenate(centres))

    def _detour(self, preferred: FloatArray, ref: FloatArray, yaw: FloatArray,
                standing: _Standing | None = None) -> FloatArray:
        """Turn blocked preferred velocities towards the free corridor closest to the
        vehicle's heading (so that a detour, once begun, keeps its side). ``standing``: the
        edges of standing bodies and their owners, obstacles too (not for their owner)."""
        p = self.params
        segs = self.segments
        speed = np.hypot(preferred[:, 0], preferred[:, 1])
        moving = np.nonzero(speed > 1e-9)[0]
        if (len(segs) == 0 and standing is None) or len(moving) == 0:
            return preferred

        def clear_of(agents: np.ndarray, ang: FloatArray) -> np.ndarray:
            return self._corridor_clear(agents, ang, ref, standing)

        base_all = np.arctan2(preferred[:, 1], preferred[:, 0])
        # The straight corridor first, for every moving vehicle; the fan only where blocked.
        blocked = moving[~clear_of(moving, base_all[moving][:, None])[:, 0]]
        if len(blocked) == 0:
            return preferred
        steps = int(90.0 // p.detour_step_deg)
        k = np.arange(1, steps + 1)
        angles = np.radians(p.detour_step_deg) * np.stack([k, -k], axis=1).reshape(-1)
        ang = base_all[blocked][:, None] + angles[None, :]
        clear = clear_of(blocked, ang)
        if standing is not None:
            # Standing bodies (mostly waiting ones, soon gone) are driven round only by a
            # small turn; a wider one takes the vehicle far off its path for nothing.
            wide = np.abs(angles) > math.radians(p.yielding.standing_max_turn_deg)
            # A wide turn only where a static obstacle blocks the straight way.
            by_static = ~self._corridor_clear(blocked, base_all[blocked][:, None], ref)[:, 0]
            clear[:, wide] &= by_static[:, None]
        out = preferred.copy()
        for row, agent in enumerate(blocked):
            free = np.nonzero(clear[row])[0]
            # Nothing free: keep the path's direction, ORCA will stop the vehicle safely.
            if len(free):
                turn = np.abs((ang[row, free] - yaw[agent] + math.pi) % (2 * math.pi) - math.pi)
                a = ang[row, free[int(np.argmin(turn))]]
                out[agent] = speed[agent] * np.array([math.cos(a), math.sin(a)])
        return out

    def _corridor_clear(self, agents: np.ndarray, ang: FloatArray, ref: FloatArray,
                        standing: _Standing | None = None) -> np.ndarray:
        """(M, K) whether the corridors of the vehicles ``agents`` (M,) from their reference
        points towards the headings ``ang`` (M, K) are free of static segments (and of the
        edges of standing bodies other than the vehicle itself)."""
        p = self.params
        need = self._half_width[agents] + p.detour_clearance_m
        start = ref[agents][:, None, :]
        unit = np.stack([np.cos(ang), np.sin(ang)], axis=-1)
        half = self._half_length[agents][:, None, None]
        segs = self.segments
        tip = start + (p.detour_lookahead_m + half) * unit
        # Compiled (traffic/_kernels.py): the minimum over the segments of
        # _segment_distances(start, tip, segment), the same bits (tests/test_traffic.py).
        start2 = np.array(start[:, 0, :], dtype=float, order="C")
        dist_min = _kernels.corridor_distances(
            start2, np.array(tip, dtype=float, order="C"), np.array(segs, dtype=float),
            np.zeros((len(start2), len(segs)), dtype=np.bool_))
        clear = dist_min >= need[:, None]
        if standing is not None:
            # Standing vehicles only within a shorter corridor: most of them wait and will
            # leave, a long detour round them would carry the vehicle far off its path.
            segs, owner, centre = standing
            tip = start + (p.yielding.standing_lookahead_m + half) * unit
            # Not for the vehicle itself, nor for a body that stands at the vehicle's path's
            # end: driving round it leads nowhere; ORCA stops the vehicle in front of it
            # until it leaves.
            ends = self._p_ends[np.asarray(agents)]
            at_end = np.hypot(ends[:, None, 0] - centre[None, :, 0],
                              ends[:, None, 1] - centre[None, :, 1]) \
                <= p.yielding.goal_occupied_m
            skip = (owner[None, :] == np.asarray(agents)[:, None]) | at_end
            dist_min = _kernels.corridor_distances(
                start2, np.array(tip, dtype=float, order="C"), np.array(segs, dtype=float),
                np.array(skip, dtype=np.bool_, order="C"))
            clear &= dist_min >= need[:, None]
        return np.asarray(clear)

    def _static_halfplanes(
        self,
        ref: FloatArray,
        yaw: FloatArray,
        d_c: FloatArray,
        grow: FloatArray,
        bodies: Sequence[_Body],
    ) -> tuple[FloatArray, FloatArray, np.ndarray]:
        """Half-planes on u that keep every footprint corner behind the line separating the
        footprint from each nearby segment (responsibility ``static_responsibility``).

        For disjoint convex sets the closest pair defines a separating line; the segment lies
        beyond it and the footprint (the hull of its corners) stays on its side as long as
        each corner q moves with ``n . V_q <= (gap_q - grow) / (resp * tau_obs)``.

        Compiled (traffic/_kernels.py ``static_halfplanes``: the coarse cut by the reference
        point's distance, the closest pair of footprint and segment, the corners near the
        line); the numpy original is in tests/test_traffic.py, which checks that both give
        the same bits.
        """
        p = self.params
        n_agents = len(ref)
        segs = self.segments
        if len(segs) == 0 or n_agents == 0:
            return np.zeros((0, 2)), np.zeros(0), np.zeros(0, np.int64)
        corners_body = np.stack([b.corners for b in bodies])
        reach = p.obstacle_distance_m + np.array([b.reach for b in bodies])
        rate = 1.0 / (p.static_responsibility * p.obstacle_time_horizon_s)

        def c_array(a: FloatArray) -> FloatArray:
            return np.array(a, dtype=float, order="C")

        normals_v, offsets, owner, corner = _kernels.static_halfplanes(
            c_array(ref), np.cos(yaw), np.sin(yaw), c_array(corners_body), c_array(segs),
            reach, c_array(grow), float(p.obstacle_distance_m), float(rate))
        if len(owner) == 0:
            return np.zeros((0, 2)), np.zeros(0), np.zeros(0, np.int64)
        normals_u = borca.transform_normals(
            normals_v, yaw[owner], corners_body[owner, corner, 0],
            corners_body[owner, corner, 1], d_c[owner])
        return normals_u, offsets, owner

    def _agent_halfplanes(
        self,
        ref: FloatArray,
        yaw: FloatArray,
        speed: FloatArray,
        steer: FloatArray,
        wheelbase: FloatArray,
        d_c: FloatArray,
        grow: FloatArray,
        bodies: Sequence[_Body],
        n_agents: int,
        passive: Sequence[EgoObservation],
        dt: float,
    ) -> tuple[FloatArray, FloatArray, np.ndarray]:
        """ORCA half-planes on u from every disc pair of every nearby pair of bodies.

        Compiled (traffic/_kernels.py ``agent_halfplanes``: positions and velocities of the
        discs, the pairs within ``neighbor_distance_m``, ``orca.orca_lines`` of each); the
        numpy original is in tests/test_traffic.py, which checks that both give the same bits.
        """
        p = self.params
        n_bodies = len(ref)
        if n_bodies < 2:
            return np.zeros((0, 2)), np.zeros(0), np.zeros(0, np.int64)
        offs = np.stack([b.disc_offsets for b in bodies])  # (B, m)
        rad = np.array([b.disc_radius for b in bodies]) + grow  # (B,)
        resp_body = np.array(
            [p.vehicle_responsibility] * n_agents
            + [o.responsibility if o.responsibility is not None else p.ego_responsibility
               for o in passive]
        )

        def c_array(a: FloatArray) -> FloatArray:
            return np.array(a, dtype=float, order="C")

        n_v, b, owner, disc = _kernels.agent_halfplanes(
            c_array(ref), c_array(yaw), c_array(speed), c_array(np.tan(steer)), c_array(wheelbase),
            c_array(d_c), c_array(offs), c_array(rad), c_array(resp_body), int(n_agents),
            float(p.neighbor_distance_m), float(p.time_horizon_s), float(dt))
        if p.rigid_disc_velocities:
            n_u = borca.transform_normals(n_v, yaw[owner], offs[owner, disc],
                                          np.zeros(len(owner)), d_c[owner])
        else:
            n_u = n_v
        return n_u, b, owner


def model_from_scenario(scenario: Scenario, params: TrafficParams | None = None) -> TrafficModel:
    """The traffic of a scenario: every vehicle without a scripted ``trajectory`` is an agent
    whose reference point (the footprint centre) follows the vehicle's path; vehicles with a
    ``trajectory`` are left to the caller (pass them to ``decide`` as ``others``)."""
    agents = []
    for v in scenario.vehicles:
        if getattr(v, "trajectory", None) is not None:
            continue
        state = VehicleState(v.pose.x, v.pose.y, v.pose.yaw, v.speed, 0.0)
        agents.append(TrafficAgent(v.id, state, v.vehicle, v.path, v.desired_speed))
    return TrafficModel(
        agents,
        static_polygons=list(scenario.obstacle_polygons),
        boundaries=list(scenario.road_boundaries),
        bounds=tuple(scenario.bounds),  # type: ignore[arg-type]
        params=params,
    )


@dataclass(frozen=True, eq=False)
class Rollout:
    """States over time of a traffic-only run: ``states[id]`` (T+1, 5) rows of
    [t, x, y, yaw, speed] (rear axle), the same for the ego when there is one; ``status``
    (T, A) of every decision."""

    states: dict[str, FloatArray]
    status: np.ndarray


def rollout(
    model: TrafficModel,
    steps: int,
    dt: float,
    ego: EgoObservation | None = None,
    ego_policy: Callable[[float, VehicleState], tuple[float, float]] | None = None,
) -> Rollout:
    """Run the traffic alone for ``steps`` steps of ``dt`` s: every vehicle decides, then all
    integrate with ``vehicle.step``. The ego (optional) does not avoid anyone: it follows
    ``ego_policy(t, state) -> (accel, steer)`` (default: keep speed and steering)."""
    states = model.initial_states()
    ego_state = ego.state if ego is not None else None
    rows: dict[str, list[list[float]]] = {a.id: [] for a in model.agents}
    ego_rows: list[list[float]] = []
    status = np.zeros((steps, len(model.agents)), np.int64)

    def record(t: float) -> None:
        for a in model.agents:
            s = states[a.id]
            rows[a.id].append([t, s.x, s.y, s.yaw, s.speed])
        if ego_state is not None:
            ego_rows.append([t, ego_state.x, ego_state.y, ego_state.yaw, ego_state.speed])

    record(0.0)
    for k in range(steps):
        obs = None
        if ego is not None and ego_state is not None:
            obs = EgoObservation(ego_state, ego.geometry, ego.id, ego.responsibility)
        decision = model.plan(states, obs, dt)
        status[k] = decision.status
        states = {
            a.id: step(states[a.id], *decision.controls[a.id], dt, a.geometry, a.limits)
            for a in model.agents
        }
        if ego is not None and ego_state is not None:
            accel, steer = ego_policy(k * dt, ego_state) if ego_policy else (0.0, ego_state.steer)
            ego_state = step(ego_state, accel, steer, dt, ego.geometry, VehicleLimits())
        record((k + 1) * dt)
    out = {key: readonly(val) for key, val in rows.items()}
    if ego is not None:
        out[ego.id] = readonly(ego_rows)
    return Rollout(out, readonly(status, np.int64))
