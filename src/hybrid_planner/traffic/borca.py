"""The car-like part of B-ORCA: which holonomic velocities a car can follow, how well, and how.

B-ORCA (Alonso-Mora, Breitenmoser, Beardsley, Siegwart, ICRA 2012) lets a car-like vehicle
choose a holonomic velocity u by ORCA and follow it with a tracking controller; the discs are
enlarged by a bound on the tracking error, and u is restricted to the set of velocities the
controller can follow within that bound.

Tracking controller (ours). We track the velocity of a *reference point* at distance
``d_c`` ahead of the rear axle on the vehicle's axis (the footprint centre by default). With
heading h, its left normal h_perp, rear-axle speed v and yaw rate omega, that point moves at
``v h + omega d_c h_perp``; so the commands

    v = h . u,        omega = (h_perp . u) / d_c,        steer = atan(L omega / v)      (1)

make it move at exactly u (the classic off-axle point of a non-holonomic base). Any other body
point q at body offset (a, b) from the reference point (a forward, b left) then moves at

    V_q(u) = u + (h_perp . u) / d_c * (a h_perp - b h) = M_q u,                       (2)

linear in u: a constraint ``n . V_q >= c`` on that point is the half-plane
``(M_q^T n) . u >= c`` on u. This is how the ORCA half-planes of the discs covering the body
and the separating lines of its corners from static segments become half-planes on u.

Allowed velocities (the "convex polygon" of B-ORCA). (1) is realisable when the steering
stays within its limit, ``|h_perp . u| <= (d_c tan(alpha_max) / L) (h . u)``, and the speed
stays within what one step of the acceleration limits reaches,
``max(0, v - a_dec dt) <= h . u <= min(v_max, v + a_acc dt)``. Both are linear, so the set is a
convex quadrilateral (a truncated wedge around the heading).

Tracking-error bound. The controller is applied once per step with the steering held, as the
vehicle model integrates it (exact arcs): a body point then moves on an arc, not on the
straight line ``p + V_q dt`` that ORCA assumes between two decisions, and the speed ramps
instead of jumping. ``tracking_error_bound`` bounds that deviation over one step; the discs
and footprint margins are enlarged by it. Because every step re-plans from the true state,
this one-step bound is what the ORCA argument needs (each decision keeps the pair apart until
the next).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..geometry import FloatArray, readonly
from ..vehicle import VehicleGeometry, VehicleLimits


def reference_offset(geometry: VehicleGeometry) -> float:
    """Distance d_c (m) from the rear axle forward to the tracked reference point: the
    footprint centre, but at least a quarter wheelbase (eq. (1) needs d_c > 0)."""
    return max(geometry.center_offset, 0.25 * geometry.wheelbase)


@dataclass(frozen=True, slots=True)
class DiscCover:
    """Discs covering the footprint: centres on the axis at ``offsets_m`` (forward, from the
    reference point) with radius ``radius_m`` each (metres)."""

    offsets_m: FloatArray
    radius_m: float


def disc_cover(geometry: VehicleGeometry, count: int) -> DiscCover:
    """``count`` equal discs along the axis covering the ``length x width`` footprint.

    Each disc covers a slice of length L/count: radius = hypot(L / (2 count), W / 2). With the
    default 3 m x 1.5 m body and 4 discs the radius is 0.84 m, against 1.68 m for one
    enclosing disc: two cars in neighbouring 2 m lanes stay out of each other's way.
    """
    if count < 1:
        raise ValueError("count must be >= 1")
    slice_len = geometry.length / count
    shift = geometry.center_offset - reference_offset(geometry)
    centres = shift + (np.arange(count) + 0.5) * slice_len - 0.5 * geometry.length
    return DiscCover(readonly(centres), math.hypot(0.5 * slice_len, 0.5 * geometry.width))


def corner_offsets(geometry: VehicleGeometry) -> FloatArray:
    """The footprint corners (4, 2) as body offsets (a forward, b left) from the reference
    point, counter-clockwise from rear-right."""
    shift = geometry.center_offset - reference_offset(geometry)
    hl, hw = 0.5 * geometry.length, 0.5 * geometry.width
    return readonly([[shift - hl, -hw], [shift + hl, -hw], [shift + hl, hw], [shift - hl, hw]])


def steer_slope(geometry: VehicleGeometry, steer_rad: float) -> float:
    """k with ``h_perp . u = k (h . u)`` for the steering angle ``steer_rad`` (from eq. 1)."""
    return reference_offset(geometry) * math.tan(steer_rad) / geometry.wheelbase


def transform_normals(
    normals: FloatArray, heading: FloatArray, a: FloatArray, b: FloatArray, d_c: FloatArray
) -> FloatArray:
    """``M_q^T n`` of eq. (2) for M rows: a constraint ``n . V_q >= c`` on body point q becomes
    ``(M_q^T n) . u >= c`` on the reference velocity u.

    Args: normals (M, 2); heading (M,) rad; a, b (M,) body offsets of q from the reference
    point (m); d_c (M,) reference offsets (m).
    """
    n = np.asarray(normals, dtype=float).reshape(-1, 2)
    c, s = np.cos(heading), np.sin(heading)
    # lever = a h_perp - b h, with h = (c, s) and h_perp = (-s, c).
    lever_x = -a * s - b * c
    lever_y = a * c - b * s
    k = (n[:, 0] * lever_x + n[:, 1] * lever_y) / d_c
    return np.stack([n[:, 0] - k * s, n[:, 1] + k * c], axis=1)


def point_velocities(
    heading: FloatArray,
    speed: FloatArray,
    steer: FloatArray,
    wheelbase: FloatArray,
    d_c: FloatArray,
    a: FloatArray,
    b: FloatArray,
) -> FloatArray:
    """Current velocities (M, 2) in m/s of body points at offsets (a, b) from the reference
    point, from the single-track state (speed at the rear axle, steering angle)."""
    c, s = np.cos(heading), np.sin(heading)
    omega = speed * np.tan(steer) / wheelbase
    # Rear axle -> point: (d_c + a) h + b h_perp; its rotation velocity is omega times the
    # left-rotated lever, (d_c + a) h_perp - b h.
    fa = d_c + a
    vx = speed * c + omega * (-fa * s - b * c)
    vy = speed * s + omega * (fa * c - b * s)
    return np.stack([vx, vy], axis=1)


def speed_band(speed: float, limits: VehicleLimits, dt: float) -> tuple[float, float]:
    """Rear-axle speeds (m/s) reachable within one step of ``dt`` s, forward only."""
    hi = min(limits.max_speed_mps, speed + limits.max_accel_mps2 * dt)
    lo = max(0.0, speed - limits.max_decel_mps2 * dt)
    return min(lo, hi), max(hi, 0.0)


def steer_band(steer: float, limits: VehicleLimits, dt: float) -> tuple[float, float]:
    """Steering angles (rad) reachable within one step (the rate limit, when there is one)."""
    lo, hi = -limits.max_steer, limits.max_steer
    if limits.max_steer_rate_deg_s is not None:
        reach = math.radians(limits.max_steer_rate_deg_s) * dt
        lo, hi = max(lo, steer - reach), min(hi, steer + reach)
    return lo, hi


def allowed_halfplanes(
    yaw: float,
    speed: float,
    steer: float,
    geometry: VehicleGeometry,
    limits: VehicleLimits,
    dt: float,
) -> tuple[FloatArray, FloatArray, float]:
    """The allowed holonomic velocities as four half-planes ``normals . u >= offsets``.

    Returns ``(normals (4, 2), offsets (4,), radius)``: speed band (lower, upper), steering
    wedge (right, left), and the radius (m/s) of a disc that holds the whole set.
    """
    h = np.array([math.cos(yaw), math.sin(yaw)])
    hp = np.array([-h[1], h[0]])
    lo, hi = speed_band(speed, limits, dt)
    s_lo, s_hi = steer_band(steer, limits, dt)
    k_lo, k_hi = steer_slope(geometry, s_lo), steer_slope(geometry, s_hi)
    normals = np.stack([h, -h, k_hi * h - hp, hp - k_lo * h])
    offsets = np.array([lo, -hi, 0.0, 0.0])
    radius = hi * math.hypot(1.0, max(abs(k_lo), abs(k_hi))) * 1.001 + 1e-6
    return normals, offsets, radius


def tracking_error_bound(
    geometry: VehicleGeometry, limits: VehicleLimits, dt: float, speed_mps: float | None = None
) -> float:
    """Bound (m) on how far any body point strays in one step from ``p + V_q dt``.

    ``speed_mps`` is the highest rear-axle speed within the step (default: the speed limit).

    Over a step the rear-axle speed ramps from v0 to the commanded v1 (|v1 - v0| <= a dt) and
    the steering is held, so every point moves on an arc about the instantaneous centre.
    Three terms, each from a second-order expansion in dt: the speed ramp (a dt^2 / 2 along the
    motion), the arc's sag below its tangent (omega |V_q| dt^2 / 2), and the heading lag from
    the ramp (the yaw rate of eq. (1) uses v1, the model the mean speed: a tan(alpha)/L dt^2 / 2
    times the lever of the point).
    """
    c0, c1 = tracking_error_coefficients(geometry, limits)
    v = limits.max_speed_mps if speed_mps is None else abs(speed_mps)
    return 0.5 * dt * dt * (c0 + c1 * v * v)


def tracking_error_coefficients(
    geometry: VehicleGeometry, limits: VehicleLimits
) -> tuple[float, float]:
    """(c0 in m/s^2, c1 in 1/m) with ``tracking_error_bound = dt^2 / 2 (c0 + c1 v^2)``.

    With a = the larger acceleration limit, k = tan(alpha_max) / L the largest curvature and
    l the farthest footprint corner from the rear axle: speed ramp a, arc sag
    omega |V_q| = v k (v + v k l), heading lag a k l.
    """
    a_max = max(limits.max_accel_mps2, limits.max_decel_mps2)
    k = math.tan(limits.max_steer) / geometry.wheelbase  # max curvature, 1/m
    d_c = reference_offset(geometry)
    corners = corner_offsets(geometry)
    lever = float(np.max(np.hypot(corners[:, 0] + d_c, corners[:, 1])))  # from the rear axle
    return a_max * (1.0 + k * lever), k * (1.0 + k * lever)


def allowed_halfplanes_many(
    yaw: FloatArray,
    speed: FloatArray,
    steer: FloatArray,
    d_c: FloatArray,
    wheelbase: FloatArray,
    max_speed: FloatArray,
    max_accel: FloatArray,
    max_decel: FloatArray,
    max_steer: FloatArray,
    max_steer_step: FloatArray,
    dt: float,
    reverse_speed: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``allowed_halfplanes`` for A vehicles at once (arrays (A,); ``max_steer_step`` is the
    steering change reachable in one step, rad, ``inf`` without a rate limit).

    ``reverse_speed`` (A,) > 0 puts a vehicle in reverse gear: its allowed set is the mirrored
    wedge behind it, rear-axle speeds in ``[max(-reverse_speed, v - a_dec dt), min(0,
    v + a_acc dt)]`` (``vehicle.step``'s convention; eq. 1 holds for negative speeds too).

    Returns normals (A, 4, 2), offsets (A, 4) and radii (A,).
    """
    c, s = np.cos(yaw), np.sin(yaw)
    h = np.stack([c, s], axis=-1)
    hp = np.stack([-s, c], axis=-1)
    hi = np.maximum(np.minimum(max_speed, speed + max_accel * dt), 0.0)
    lo = np.minimum(np.maximum(0.0, speed - max_decel * dt), hi)
    s_lo = np.maximum(-max_steer, steer - max_steer_step)
    s_hi = np.minimum(max_steer, steer + max_steer_step)
    k_lo = d_c * np.tan(s_lo) / wheelbase
    k_hi = d_c * np.tan(s_hi) / wheelbase
    normals = np.stack([h, -h, k_hi[:, None] * h - hp, hp - k_lo[:, None] * h], axis=1)
    offsets = np.stack([lo, -hi, np.zeros_like(lo), np.zeros_like(lo)], axis=1)
    top = hi
    if reverse_speed is not None and np.any(reverse_speed > 0):
        back = reverse_speed > 0
        r_hi = np.minimum(0.0, speed + max_accel * dt)
        r_lo = np.minimum(np.maximum(-reverse_speed, speed - max_decel * dt), r_hi)
        # along <= 0: lateral = k along with k in [k_lo, k_hi], i.e. between k_hi along and
        # k_lo along.
        rev_n = np.stack([h, -h, hp - k_hi[:, None] * h, k_lo[:, None] * h - hp], axis=1)
        rev_b = np.stack([r_lo, -r_hi, np.zeros_like(lo), np.zeros_like(lo)], axis=1)
        normals = np.where(back[:, None, None], rev_n, normals)
        offsets = np.where(back[:, None], rev_b, offsets)
        top = np.where(back, np.abs(r_lo), hi)
    radius = top * np.hypot(1.0, np.maximum(np.abs(k_lo), np.abs(k_hi))) * 1.001 + 1e-6
    return normals, offsets, radius


def controls_from_velocity(
    u: FloatArray,
    yaw: FloatArray,
    speed: FloatArray,
    steer: FloatArray,
    wheelbase: FloatArray,
    d_c: FloatArray,
    max_accel: FloatArray,
    max_decel: FloatArray,
    max_steer: FloatArray,
    dt: float,
    reverse: np.ndarray | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Accelerations (m/s^2) and steering angles (rad) that follow the reference velocities
    ``u`` (N, 2) by eq. (1), within the limits. At a standstill command the steering is held.
    Vehicles with ``reverse`` (N,) True follow u backwards (negative speed); the others
    never command a negative speed."""
    uu = np.asarray(u, dtype=float).reshape(-1, 2)
    c, s = np.cos(yaw), np.sin(yaw)
    along = uu[:, 0] * c + uu[:, 1] * s
    lateral = -uu[:, 0] * s + uu[:, 1] * c
    if reverse is None:
        target = np.maximum(along, 0.0)
    else:
        target = np.where(reverse, np.minimum(along, 0.0), np.maximum(along, 0.0))
    # The model's convention (``vehicle.step``): speed may rise by max_accel dt and fall by
    # max_decel dt per step, in either gear.
    accel = np.clip((target - speed) / dt, -max_decel, max_accel)
    moving = np.abs(target) > 1e-6
    safe = np.where(moving, target, 1.0)
    steer_cmd = np.where(moving, np.arctan(wheelbase * lateral / (d_c * safe)), steer)
    return accel, np.clip(steer_cmd, -max_steer, max_steer)
