"""The kinematic single-track ("bicycle") model at the rear axle.

The geometry is the one the paper uses for its motion primitives (eqs. 6-8): with wheelbase
L and steering angle alpha, a rear-axle arc of length d turns the heading by
beta = d / L * tan(alpha), on a circle of radius R = d / beta = L / tan(alpha). For inputs held
constant over a step the model is integrated exactly along that arc, so a full circle closes
on itself and a straight line stays straight, whatever the step size.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .geometry import FloatArray, footprint_corners, wrap_angle


@dataclass(frozen=True, slots=True)
class VehicleGeometry:
    """Footprint and wheelbase. The footprint's rear edge lies ``rear_overhang`` behind the
    rear axle (interface). Metres."""

    length: float = 3.0
    width: float = 1.5
    wheelbase: float = 2.0
    rear_overhang: float = 0.5

    def __post_init__(self) -> None:
        for name in ("length", "width", "wheelbase"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be > 0")
        if not (math.isfinite(self.rear_overhang) and 0 <= self.rear_overhang < self.length):
            raise ValueError("rear_overhang must lie in [0, length)")

    @property
    def front_overhang(self) -> float:
        """Footprint ahead of the front axle (may be negative for a short body)."""
        return self.length - self.rear_overhang - self.wheelbase

    @property
    def center_offset(self) -> float:
        """Distance from the rear axle forward to the footprint centre."""
        return 0.5 * self.length - self.rear_overhang

    @property
    def circumradius(self) -> float:
        """Radius of the smallest circle around the footprint centre holding the footprint."""
        return 0.5 * math.hypot(self.length, self.width)

    def corners(self, x: float, y: float, yaw: float, margin: float = 0.0) -> FloatArray:
        """Footprint corners (4, 2) of the rear-axle pose (x, y, yaw)."""
        return footprint_corners(x, y, yaw, self.length, self.width, self.rear_overhang, margin)


@dataclass(frozen=True, slots=True)
class VehicleLimits:
    """Actuator limits of the single-track model. The paper's steering limit is 45 deg."""

    max_steer_deg: float = 45.0
    max_accel_mps2: float = 2.0
    max_decel_mps2: float = 4.0
    max_speed_mps: float = 10.0
    max_reverse_speed_mps: float = 0.0
    max_steer_rate_deg_s: float | None = None  # None: steering follows its command at once

    def __post_init__(self) -> None:
        if not 0 < self.max_steer_deg < 90:
            raise ValueError("max_steer_deg must lie in (0, 90)")
        if self.max_accel_mps2 <= 0 or self.max_decel_mps2 <= 0:
            raise ValueError("acceleration limits must be > 0")
        if self.max_speed_mps <= 0 or self.max_reverse_speed_mps < 0:
            raise ValueError("speed limits must be > 0 (reverse >= 0)")
        if self.max_steer_rate_deg_s is not None and self.max_steer_rate_deg_s <= 0:
            raise ValueError("max_steer_rate_deg_s must be > 0 or None")

    @property
    def max_steer(self) -> float:
        return math.radians(self.max_steer_deg)


@dataclass(frozen=True, slots=True)
class VehicleState:
    """Rear-axle pose (x, y in m, yaw in rad), speed (m/s, negative when reversing) and the
    steering angle currently applied (rad)."""

    x: float
    y: float
    yaw: float
    speed: float = 0.0
    steer: float = 0.0

    def as_array(self) -> FloatArray:
        return np.array([self.x, self.y, self.yaw, self.speed], dtype=float)


@dataclass(frozen=True, slots=True)
class ModelNoise:
    """Model uncertainty (the scenario's ``uncertainty``): Gaussian noise added to the steering
    the vehicle actually applies and to the speed it actually reaches, drawn per step."""

    steering_noise_deg: float = 0.0
    speed_noise_mps: float = 0.0

    @property
    def active(self) -> bool:
        return self.steering_noise_deg > 0 or self.speed_noise_mps > 0


def arc_pose(
    x: float, y: float, yaw: float, distance: float, curvature: float
) -> tuple[float, float, float]:
    """Exact pose after travelling ``distance`` (signed) on a circle of ``curvature`` (1/m)."""
    dyaw = distance * curvature
    if abs(dyaw) < 1e-9:
        # Second-order expansion keeps the straight-line limit smooth.
        mid = yaw + 0.5 * dyaw
        return (x + distance * math.cos(mid), y + distance * math.sin(mid), wrap_angle(yaw + dyaw))
    new_yaw = yaw + dyaw
    nx = x + (math.sin(new_yaw) - math.sin(yaw)) / curvature
    ny = y - (math.cos(new_yaw) - math.cos(yaw)) / curvature
    return (nx, ny, wrap_angle(new_yaw))


def _clip(x: float, lo: float, hi: float) -> float:
    """``float(np.clip(x, lo, hi))`` for Python floats, the same bits (NaN, -0.0 and all;
    tests/test_vehicle.py), without numpy's overhead for a scalar (~15 us)."""
    m = x if (x >= lo or x != x) else lo
    return float(m if (m <= hi or m != m) else hi)


def step(
    state: VehicleState,
    accel: float,
    steer_command: float,
    dt: float,
    geometry: VehicleGeometry,
    limits: VehicleLimits,
    noise: ModelNoise | None = None,
    rng: np.random.Generator | None = None,
) -> VehicleState:
    """Advance the single-track model by ``dt`` seconds.

    The acceleration is clipped to the limits, the steering command to +-max_steer (and, if
    set, moved towards the command at most at the steering rate). Over the step the steering is
    constant, so the rear axle moves on an exact arc of curvature tan(steer) / L for the
    distance covered by the (clipped, never sign-changing) speed profile. With ``noise`` and an
    ``rng``, Gaussian noise perturbs the applied steering and the reached speed.
    """
    if dt <= 0:
        raise ValueError("dt must be > 0")
    max_steer = limits.max_steer
    target = _clip(float(steer_command), -max_steer, max_steer)
    if limits.max_steer_rate_deg_s is not None:
        max_delta = math.radians(limits.max_steer_rate_deg_s) * dt
        target = state.steer + _clip(target - state.steer, -max_delta, max_delta)
    applied = target
    if noise is not None and rng is not None and noise.steering_noise_deg > 0:
        noise_rad = float(rng.normal(0.0, math.radians(noise.steering_noise_deg)))
        applied = _clip(applied + noise_rad, -max_steer, max_steer)

    v0 = state.speed
    # Braking is bounded by max_decel and speeding up by max_accel in either direction of
    # travel: backwards (moving, or starting from rest with a < 0) the signs swap, so that a
    # reversing car brakes at 4 m/s^2, not 2, and does not speed up backwards at 4.
    if v0 < 0.0 or (v0 == 0.0 and accel < 0.0):
        a = _clip(float(accel), -limits.max_accel_mps2, limits.max_decel_mps2)
    else:
        a = _clip(float(accel), -limits.max_decel_mps2, limits.max_accel_mps2)
    v_min, v_max = -limits.max_reverse_speed_mps, limits.max_speed_mps
    v1 = v0 + a * dt
    # The speed does not pass through zero within one step (a brake stops, it does not reverse).
    if (v0 > 0 and v1 < 0) or (v0 < 0 and v1 > 0):
        t_zero = abs(v0 / a) if a != 0 else dt
        distance = 0.5 * v0 * t_zero
        v1 = 0.0
    else:
        # A start faster than the limit (a converted recording) brakes down to it at most at
        # max_decel, instead of jumping to it.
        v1 = _clip(v1, min(v_min, v0), max(v_max, v0 - limits.max_decel_mps2 * dt)
                   if v0 > v_max else v_max)
        distance = 0.5 * (v0 + v1) * dt
    if noise is not None and rng is not None and noise.speed_noise_mps > 0 and v1 != 0.0:
        nominal = v1
        v1 = _clip(v1 + float(rng.normal(0.0, noise.speed_noise_mps)), v_min, v_max)
        # Noise never turns the motion round: it keeps the sign of the noiseless speed (so
        # a car starting backwards from rest does start backwards).
        v1 = max(v1, 0.0) if nominal > 0 else min(v1, 0.0)
    curvature = math.tan(applied) / geometry.wheelbase
    x, y, yaw = arc_pose(state.x, state.y, state.yaw, distance, curvature)
    return replace(state, x=x, y=y, yaw=yaw, speed=v1, steer=target)
