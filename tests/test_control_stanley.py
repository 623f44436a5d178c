"""Stanley steering closed-loop on the single-track model: straight, circle, S-curve."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybrid_planner.control import PID, StanleyParams, TrackPath, stanley_steer
from hybrid_planner.vehicle import VehicleGeometry, VehicleLimits, VehicleState, step

GEOM = VehicleGeometry()
LIMITS = VehicleLimits()
DT = 0.05


def drive(
    path: TrackPath, state: VehicleState, speed: float, distance: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closed loop at a PID-held speed; returns travelled distance, rear and front errors."""
    pid, hint = PID(), None
    travelled, rear, front = [], [], []
    done = 0.0
    while done < distance:
        res = stanley_steer(state, GEOM, path, hint_s=hint)
        hint = res.front_s_m
        travelled.append(done)
        rear.append(res.rear_lateral_error_m)
        front.append(res.lateral_error_m)
        accel = pid.update(speed, state.speed, DT)
        new = step(state, accel, res.steer_rad, DT, GEOM, LIMITS)
        done += math.hypot(new.x - state.x, new.y - state.y)
        state = new
    return np.array(travelled), np.abs(rear), np.abs(front)


def test_offset_start_on_a_straight_path_converges_within_8_m() -> None:
    path = TrackPath([[0, 0], [60, 0]])
    travelled, rear, front = drive(path, VehicleState(0.0, 1.0, 0.0, 2.0), 2.0, 25.0)
    assert rear[0] == pytest.approx(1.0)
    for err in (rear, front):
        late = travelled >= 8.0
        assert err[late].max() < 0.1
    # No overshoot to the other side worth the name, and it stays converged.
    assert rear[travelled > 15.0].max() < 0.01


def test_circle_is_tracked_at_its_kinematic_steady_state() -> None:
    radius = 4.0
    th = np.linspace(0.0, 2 * math.pi, 721)
    circle = TrackPath(np.column_stack([radius * np.sin(th), radius * (1 - np.cos(th)), th]))
    travelled, rear, _ = drive(circle, VehicleState(0.0, 0.0, 0.0, 1.5), 1.5, 20.0)
    assert rear[travelled > 3.0].max() < 0.03
    # Steady-state steering is the kinematic angle atan(L / R).
    last = stanley_steer(VehicleState(0.0, 0.0, 0.0, 1.5), GEOM, circle)
    assert last.steer_rad == pytest.approx(math.atan(GEOM.wheelbase / radius), abs=2e-3)


def s_curve() -> TrackPath:
    x = np.arange(0.0, 40.0, 0.2)
    y = 2.0 * np.sin(2 * math.pi * x / 20.0)  # peak curvature 2 (2 pi / 20)^2 = 0.197 1/m
    yaw = np.arctan2(np.gradient(y), np.gradient(x))
    return TrackPath(np.column_stack([x, y, yaw]))


def test_s_curve_rms_and_max_rear_axle_error() -> None:
    path = s_curve()
    _, rear, _ = drive(path, VehicleState(0.0, 0.0, float(path.yaw[0]), 2.0), 2.0, 40.0)
    assert math.sqrt(float(np.mean(rear**2))) < 0.1
    assert rear.max() < 0.3


def test_sign_conventions_and_clipping() -> None:
    path = TrackPath([[0, 0], [20, 0]])
    left = stanley_steer(VehicleState(0.0, 0.5, 0.0, 1.0), GEOM, path)
    assert left.lateral_error_m == pytest.approx(0.5) and left.steer_rad < 0
    right = stanley_steer(VehicleState(0.0, -0.5, 0.0, 1.0), GEOM, path)
    assert right.steer_rad == pytest.approx(-left.steer_rad)
    # k e / (k_soft + v) with k = 2.5, e = 0.5, v = 1: atan(1.25 / 1.5)
    assert left.steer_rad == pytest.approx(-math.atan(2.5 * 0.5 / 1.5))
    heading = stanley_steer(VehicleState(0.0, 0.0, 0.3, 1.0), GEOM, path)
    assert heading.heading_error_rad == pytest.approx(-0.3)
    far = stanley_steer(VehicleState(0.0, 8.0, 0.0, 0.0), GEOM, path)
    assert far.steer_rad == pytest.approx(-math.radians(45.0))
    # The clip is the vehicle's own limit, not a Stanley setting.
    tight = VehicleLimits(max_steer_deg=30.0)
    assert stanley_steer(VehicleState(0.0, -8.0, 0.0, 0.0), GEOM, path, limits=tight).steer_rad == (
        pytest.approx(math.radians(30.0))
    )


def test_invalid_params_are_rejected() -> None:
    for kwargs in ({"gain_per_s": -1.0}, {"softening_mps": 0.0}, {"window_m": 0.0}):
        with pytest.raises(ValueError):
            StanleyParams(**kwargs)


def test_result_unpacks_to_steer_and_rear_lateral_error() -> None:
    path = TrackPath([[0, 0], [20, 0]])
    res = stanley_steer(VehicleState(3.0, 0.4, 0.0, 1.0), GEOM, path)
    steer, lateral = res
    assert (steer, lateral) == (res.steer_rad, res.rear_lateral_error_m)
    assert lateral == pytest.approx(0.4)
