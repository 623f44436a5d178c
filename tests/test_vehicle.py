"""The single-track model: golden values and limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hybrid_planner.vehicle import (
    ModelNoise,
    VehicleGeometry,
    VehicleLimits,
    VehicleState,
    arc_pose,
    step,
)

GEOM = VehicleGeometry()
LIMITS = VehicleLimits()


def drive(state: VehicleState, accel: float, steer: float, dt: float, n: int,
          limits: VehicleLimits = LIMITS) -> VehicleState:
    for _ in range(n):
        state = step(state, accel, steer, dt, GEOM, limits)
    return state


def test_straight_line_constant_speed() -> None:
    s = drive(VehicleState(1.0, 2.0, 0.3, speed=2.0), 0.0, 0.0, 0.05, 100)
    assert s.x == pytest.approx(1.0 + 10.0 * math.cos(0.3))
    assert s.y == pytest.approx(2.0 + 10.0 * math.sin(0.3))
    assert s.yaw == pytest.approx(0.3)
    assert s.speed == 2.0


@pytest.mark.parametrize("steer_deg", [10.0, 30.0, -45.0])
@pytest.mark.parametrize("dt", [0.01, 0.05, 0.37])
def test_full_circle_of_radius_L_over_tan(steer_deg: float, dt: float) -> None:
    steer = math.radians(steer_deg)
    radius = GEOM.wheelbase / math.tan(abs(steer))
    v = 2.0
    period = 2 * math.pi * radius / v
    n = round(period / dt)
    dt_exact = period / n
    s0 = VehicleState(0.0, 0.0, 0.0, speed=v)
    s = s0
    xs, ys = [], []
    for _ in range(n):
        s = step(s, 0.0, steer, dt_exact, GEOM, LIMITS)
        xs.append(s.x)
        ys.append(s.y)
    assert s.x == pytest.approx(0.0, abs=1e-9) and s.y == pytest.approx(0.0, abs=1e-9)
    assert math.cos(s.yaw) == pytest.approx(1.0)
    cy = math.copysign(radius, steer)  # the circle's centre is left (+y) for a left turn
    np.testing.assert_allclose(np.hypot(np.array(xs), np.array(ys) - cy), radius, rtol=1e-9)


def test_steering_and_acceleration_are_clipped() -> None:
    s = step(VehicleState(0, 0, 0, speed=1.0), 100.0, 2.0, 0.1, GEOM, LIMITS)
    assert s.steer == pytest.approx(math.radians(45))
    assert s.speed == pytest.approx(1.0 + LIMITS.max_accel_mps2 * 0.1)


def test_speed_limit() -> None:
    s = drive(VehicleState(0, 0, 0, speed=9.9), 2.0, 0.0, 0.1, 10)
    assert s.speed == LIMITS.max_speed_mps


def test_braking_stops_and_does_not_reverse() -> None:
    s = drive(VehicleState(0, 0, 0, speed=1.0), -4.0, 0.0, 0.1, 10)
    assert s.speed == 0.0
    # stopping distance v^2 / (2 a) = 0.125 m
    assert s.x == pytest.approx(0.125)


def test_steering_rate_limit() -> None:
    limits = VehicleLimits(max_steer_rate_deg_s=30.0)
    s = step(VehicleState(0, 0, 0, speed=1.0), 0.0, math.radians(40), 0.5, GEOM, limits)
    assert s.steer == pytest.approx(math.radians(15))


def test_noise_is_seeded_and_bounded() -> None:
    noise = ModelNoise(steering_noise_deg=2.0, speed_noise_mps=0.1)
    runs = []
    for _ in range(2):
        rng = np.random.default_rng(7)
        s = VehicleState(0, 0, 0, speed=2.0)
        for _ in range(50):
            s = step(s, 0.0, 0.0, 0.05, GEOM, LIMITS, noise, rng)
        runs.append(s)
    assert runs[0] == runs[1]
    assert runs[0].y != 0.0  # the noise did something
    assert abs(runs[0].steer) <= LIMITS.max_steer


def test_speed_noise_lets_a_car_start_backwards_and_never_turns_the_motion() -> None:
    """Regression: with speed noise, a car at rest commanded backwards was clamped to 0 (the
    clamp assumed forward motion) and could never reverse."""
    noise = ModelNoise(speed_noise_mps=0.1)
    limits = VehicleLimits(max_reverse_speed_mps=2.0)
    rng = np.random.default_rng(3)
    s = VehicleState(0.0, 0.0, 0.0, 0.0)
    speeds = []
    for _ in range(60):
        s = step(s, -1.0, 0.0, 0.05, GEOM, limits, noise, rng)
        speeds.append(s.speed)
    assert max(speeds) <= 0.0
    assert s.speed < -1.0 and s.x < -1.0


@given(st.floats(-5, 5), st.floats(0.01, 3), st.floats(-1.5, 1.5), st.floats(-math.pi, math.pi))
def test_arc_pose_chord_length(distance: float, radius: float, sign: float, yaw: float) -> None:
    k = math.copysign(1.0 / radius, sign)
    x, y, _ = arc_pose(0.0, 0.0, yaw, distance, k)
    chord = 2 * radius * abs(math.sin(distance * k / 2))
    assert math.hypot(x, y) == pytest.approx(chord, abs=1e-9)


def test_geometry_validation() -> None:
    with pytest.raises(ValueError):
        VehicleGeometry(length=0)
    with pytest.raises(ValueError):
        VehicleGeometry(rear_overhang=3.0)
    assert GEOM.front_overhang == pytest.approx(0.5)
    assert GEOM.center_offset == pytest.approx(1.0)


def test_a_reversing_car_brakes_at_max_decel_and_speeds_up_at_max_accel() -> None:
    """Regression: the clip [-max_decel, +max_accel] was applied to d speed / dt whatever the
    direction, so a reversing car braked at only 2 m/s^2 (it rolled 0.25 m instead of 0.125 m
    from 1 m/s) and sped up backwards at 4 m/s^2."""
    limits = VehicleLimits(max_reverse_speed_mps=2.0)
    g = VehicleGeometry()
    braking = step(VehicleState(0.0, 0.0, 0.0, -1.0), 10.0, 0.0, 0.1, g, limits)
    assert braking.speed == pytest.approx(-1.0 + limits.max_decel_mps2 * 0.1)
    starting = step(VehicleState(0.0, 0.0, 0.0, 0.0), -10.0, 0.0, 0.1, g, limits)
    assert starting.speed == pytest.approx(-limits.max_accel_mps2 * 0.1)
    faster = step(VehicleState(0.0, 0.0, 0.0, -0.5), -10.0, 0.0, 0.1, g, limits)
    assert faster.speed == pytest.approx(-0.5 - limits.max_accel_mps2 * 0.1)
    # forwards as before
    assert step(VehicleState(0.0, 0.0, 0.0, 1.0), -10.0, 0.0, 0.1, g, limits).speed \
        == pytest.approx(1.0 - limits.max_decel_mps2 * 0.1)
    # stopping distance from 1 m/s backwards: v^2 / (2 * 4)
    state, x0 = VehicleState(0.0, 0.0, 0.0, -1.0), 0.0
    while state.speed < 0.0:
        state = step(state, 10.0, 0.0, 0.05, g, limits)
    assert x0 - state.x == pytest.approx(1.0 / (2 * limits.max_decel_mps2), abs=1e-9)


def test_scalar_clip_has_numpys_bits() -> None:
    import itertools

    from hybrid_planner.vehicle import _clip

    special = [-0.0, 0.0, -1.0, 1.0, 0.5, math.nan, math.inf, -math.inf]
    rng = np.random.default_rng(5)
    triples = list(itertools.product(special, repeat=3)) + [
        tuple(v) for v in rng.uniform(-3.0, 3.0, (500, 3)).tolist()]
    for x, lo, hi in triples:  # lo > hi and NaN bounds included
        ours, theirs = _clip(x, lo, hi), float(np.clip(x, lo, hi))
        assert type(ours) is float
        assert np.float64(ours).tobytes() == np.float64(theirs).tobytes(), (x, lo, hi)
