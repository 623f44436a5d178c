"""Control stage: path representation, velocity planning (section 2.4), PID speed control and
Stanley steering (section 2.5), forwards and in reverse. See docs/control.md for the design
and the parameters.

Following a planned path with cusps::

    from hybrid_planner.control import DrivingPath, PathTracker
    tracker = PathTracker(DrivingPath(plan.path, plan.directions), geometry)
    cmd = tracker.command(state, dt, points, tracks)   # cmd.accel_mps2, cmd.steer_rad
"""

from __future__ import annotations

from .driving import DrivingPath, DrivingSegment, to_travel_frame
from .path import PathProjection, TrackPath
from .pid import PID, PIDParams
from .stanley import StanleyParams, StanleyResult, stanley_steer
from .tracker import ControlCommand, PathTracker, TrackerParams
from .velocity import (
    TrackLike,
    VelocityDecision,
    VelocityParams,
    paper_speed_profile,
    plan_velocity,
    velocity_decision,
)

__all__ = [
    "PID",
    "ControlCommand",
    "DrivingPath",
    "DrivingSegment",
    "PIDParams",
    "PathProjection",
    "PathTracker",
    "StanleyParams",
    "StanleyResult",
    "TrackLike",
    "TrackPath",
    "TrackerParams",
    "VelocityDecision",
    "VelocityParams",
    "paper_speed_profile",
    "plan_velocity",
    "stanley_steer",
    "to_travel_frame",
    "velocity_decision",
]
