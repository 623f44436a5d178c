"""PID speed controller (the paper's section 2.5, Fig. 8: longitudinal control).

The command is an acceleration (m/s^2) for :func:`hybrid_planner.vehicle.step`:

    a = clip(kp * e + ki * I + kd * dv_f/dt, -max_decel, +max_accel),  e = v_des - v,

with two details that matter on a vehicle whose acceleration saturates:

* anti-windup by conditional integration: the integral I only grows when the output is not
  saturated, or when the error would pull it out of saturation; it is also bounded by
  ``integral_limit``. Without it, a 0 -> 2 m/s step at the 2 m/s^2 limit would build up an
  integral that overshoots the target by far more than 10 %;
* the derivative acts on the measured speed, low-pass filtered, not on the error, so a step in
  v_des gives no derivative kick.

At a standstill with a non-positive target the plant cannot go slower (no reverse), so the
integral is reset and a holding brake is commanded: otherwise a negative integral built up
while standing would delay the next start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["PID", "PIDParams"]


@dataclass(frozen=True, slots=True)
class PIDParams:
    """Gains and limits. The plant (speed under a commanded acceleration) is an integrator,
    so a P-term alone already gives a first-order response without steady-state error; our
    choice and its reasons:

    ``kp_per_s``: 2.0, a 0.5 s time constant: fast next to the velocity planner's 1.75 s gap
    time constant, yet a 2 m/s error asks for 4 m/s^2, i.e. full braking.
    ``ki_per_s2``: 0.5, small against kp^2 / 4 = 1 so the closed loop stays well damped: the
    0 -> 2 m/s step overshoots by 3.8 % and is within 5 % after 1.35 s (ki = 1 gives 6 % and
    3.2 s, ki = 0.3 a longer tail); it removes a steady speed offset from noise or a bias.
    ``kd``: 0.0 (dimensionless): the integrator plant needs no damping, and a derivative of a
    noisy measured speed would pass the noise to the pedal.
    ``derivative_tau_s``: 0.1, the filter on the measured-speed derivative when kd > 0.
    ``max_accel_mps2`` / ``max_decel_mps2``: 2.0 / 4.0, the defaults of ``VehicleLimits``.
    ``integral_limit_m``: 2.0, |I| (m: the integral of a speed error) bound on top of the
    conditional integration.
    ``standstill_mps``: 0.05; below it, with a target <= 0, the ego is held.
    ``hold_decel_mps2``: 1.0, the holding brake then.
    """

    kp_per_s: float = 2.0
    ki_per_s2: float = 0.5
    kd: float = 0.0
    derivative_tau_s: float = 0.1
    max_accel_mps2: float = 2.0
    max_decel_mps2: float = 4.0
    integral_limit_m: float = 2.0
    standstill_mps: float = 0.05
    hold_decel_mps2: float = 1.0

    def __post_init__(self) -> None:
        for name in ("kp_per_s", "ki_per_s2", "kd", "derivative_tau_s", "integral_limit_m",
                     "standstill_mps", "hold_decel_mps2"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name}: must be finite and >= 0")
        if not (self.max_accel_mps2 > 0 and self.max_decel_mps2 > 0):
            raise ValueError("max_accel_mps2/max_decel_mps2: must be > 0")


class PID:
    """A PID controller with explicit state: ``integral`` (m), ``filtered_rate`` (m/s^2) and
    ``last_measurement`` (m/s, None before the first update). :meth:`reset` clears it.
    ``holding`` tells that the last update was the standstill hold (its output is then the
    holding brake, which on a plant that can reverse must act against the motion, not
    backwards: :class:`PathTracker` applies it so)."""

    __slots__ = ("filtered_rate", "holding", "integral", "last_measurement", "last_output",
                 "params")

    def __init__(self, params: PIDParams | None = None) -> None:
        self.params = params if params is not None else PIDParams()
        self.integral = 0.0
        self.filtered_rate = 0.0
        self.last_measurement: float | None = None
        self.last_output = 0.0
        self.holding = False

    def reset(self) -> None:
        self.integral = 0.0
        self.filtered_rate = 0.0
        self.last_measurement = None
        self.last_output = 0.0
        self.holding = False

    def update(
        self, target: float, measured: float, dt: float, feedforward_mps2: float = 0.0,
        upper_mps2: float | None = None,
    ) -> float:
        """Acceleration command (m/s^2) driving ``measured`` speed (m/s) to ``target`` (m/s)
        over the step ``dt`` (s); clipped to [-max_decel, +max_accel]. ``feedforward_mps2``
        is added before clipping: the rate of change of the target itself (e.g.
        ``VelocityDecision.accel_mps2``), so a ramped target is followed without lag.
        ``upper_mps2``: a further upper bound for this step only (a speed governor: the
        acceleration that reaches a hard speed limit within the step). When it cuts the
        output, the integral is lowered (never raised) to the value at which the output
        equals the bound (back-calculation), so no wind-up is left to push later."""
        if not dt > 0:
            raise ValueError("dt: must be > 0")
        p = self.params
        error = target - measured

        if target <= 0.0 and measured <= p.standstill_mps:
            self.integral = 0.0
            self.filtered_rate = 0.0
            self.last_measurement = measured
            self.last_output = -min(p.hold_decel_mps2, p.max_decel_mps2)
            self.holding = True
            return self.last_output
        self.holding = False

        if self.last_measurement is None or p.kd == 0.0:
            rate = 0.0
        else:
            raw = (measured - self.last_measurement) / dt
            alpha = dt / (p.derivative_tau_s + dt)
            rate = self.filtered_rate + alpha * (raw - self.filtered_rate)
        self.filtered_rate = rate
        self.last_measurement = measured

        base = p.kp_per_s * error - p.kd * rate + feedforward_mps2
        trial_integral = self.integral + error * dt
        trial_integral = min(max(trial_integral, -p.integral_limit_m), p.integral_limit_m)
        unclipped = base + p.ki_per_s2 * trial_integral
        out = min(max(unclipped, -p.max_decel_mps2), p.max_accel_mps2)
        saturated = out != unclipped
        # Conditional integration: keep the new integral unless the output is saturated and
        # the error pushes further into the same limit.
        if not saturated or (unclipped > out and error < 0) or (unclipped < out and error > 0):
            self.integral = trial_integral
        out = min(max(base + p.ki_per_s2 * self.integral, -p.max_decel_mps2), p.max_accel_mps2)
        if upper_mps2 is not None and out > upper_mps2:
            out = max(float(upper_mps2), -p.max_decel_mps2)
            if p.ki_per_s2 > 0:
                back = (out - base) / p.ki_per_s2
                self.integral = max(min(self.integral, back), -p.integral_limit_m)
        self.last_output = out
        return out
