"""One vehicle's controllers in one object: velocity planner -> PID, and Stanley.

The closed loop could call :func:`plan_velocity`, :meth:`PID.update` and
:func:`stanley_steer` itself; this object only keeps the state that has to survive between
steps (the PID's integral, the two projection hints) so the loop cannot forget to pass it
back. Its state is explicit: ``path``, ``pid``, ``stanley_hint_s``, ``velocity_hint_s``.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

from numpy.typing import ArrayLike

from ..vehicle import VehicleGeometry, VehicleLimits, VehicleState
from .path import TrackPath
from .pid import PID, PIDParams
from .stanley import StanleyParams, stanley_steer
from .velocity import TrackLike, VelocityDecision, VelocityParams, velocity_decision

__all__ = ["ControlCommand", "PathTracker", "TrackerParams"]


@dataclass(frozen=True, slots=True)
class TrackerParams:
    """The three stages' parameters together."""

    velocity: VelocityParams = field(default_factory=VelocityParams)
    pid: PIDParams = field(default_factory=PIDParams)
    stanley: StanleyParams = field(default_factory=StanleyParams)


@dataclass(frozen=True, slots=True)
class ControlCommand:
    """One step's output. ``accel_mps2`` and ``steer_rad`` go to ``vehicle.step``;
    ``target_speed_mps`` is v_des; ``lateral_error_m`` is the rear axle's signed offset from
    the path (m, the tracking error to report); ``front_lateral_error_m`` the Stanley e;
    ``path_s_m`` the progress along the path (m); ``velocity`` why v_des is what it is."""

    accel_mps2: float
    steer_rad: float
    target_speed_mps: float
    lateral_error_m: float
    front_lateral_error_m: float
    path_s_m: float
    velocity: VelocityDecision


def _forward(old: float | None, new: float) -> float:
    return new if old is None else max(old, new)


class PathTracker:
    """Velocity planning, PID and Stanley for one vehicle on one path at a time."""

    __slots__ = ("geometry", "limits", "params", "path", "pid", "stanley_hint_s", "velocity_hint_s")

    def __init__(
        self,
        path: TrackPath,
        geometry: VehicleGeometry | None = None,
        params: TrackerParams | None = None,
        limits: VehicleLimits | None = None,
    ) -> None:
        self.geometry = geometry if geometry is not None else VehicleGeometry()
        self.limits = limits if limits is not None else VehicleLimits()
        self.params = params if params is not None else TrackerParams()
        self.path = path
        self.pid = PID(self.params.pid)
        self.stanley_hint_s: float | None = None
        self.velocity_hint_s: float | None = None

    def set_path(self, path: TrackPath) -> None:
        """Follow a new path (a replan). The PID keeps its state, as the speed is continuous;
        the projection hints restart, so the first projection on the new path is global."""
        self.path = path
        self.stanley_hint_s = None
        self.velocity_hint_s = None

    def command(
        self,
        state: VehicleState,
        dt: float,
        obstacle_points: ArrayLike | None = None,
        tracks: Iterable[TrackLike] = (),
        *,
        goal_s: float | None = None,
        preferred_speed_mps: float | None = None,
    ) -> ControlCommand:
        """Acceleration and steering for the next ``dt`` seconds."""
        vel = velocity_decision(
            state, self.geometry, self.path, obstacle_points, tracks, self.params.velocity,
            goal_s=goal_s, preferred_speed_mps=preferred_speed_mps, hint_s=self.velocity_hint_s,
        )
        steer = stanley_steer(
            state, self.geometry, self.path, self.params.stanley, hint_s=self.stanley_hint_s,
            limits=self.limits,
        )
        # Hints only move forward: a standing vehicle's jitter must not walk them back.
        self.velocity_hint_s = _forward(self.velocity_hint_s, vel.front_s_m)
        self.stanley_hint_s = _forward(self.stanley_hint_s, steer.front_s_m)
        accel = self.pid.update(vel.speed_mps, state.speed, dt, vel.accel_mps2)
        return ControlCommand(
            accel_mps2=accel,
            steer_rad=steer.steer_rad,
            target_speed_mps=vel.speed_mps,
            lateral_error_m=steer.rear_lateral_error_m,
            front_lateral_error_m=steer.lateral_error_m,
            path_s_m=steer.path_s_m,
            velocity=vel,
        )
