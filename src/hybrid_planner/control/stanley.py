"""Stanley steering (Thrun et al. 2006; the paper's section 2.5, Fig. 8: lateral control).

    delta = dtheta + atan(k * e / (k_soft + v)),   clipped to +-alpha_max (``VehicleLimits``),

with dtheta the heading of the reference at the foot point of the *front axle* minus the
vehicle heading, and e the cross-track error of the front axle (sign chosen so the term
steers back). The planned paths are rear-axle paths, so the reference is the curve the front
axle traces when the rear axle follows the plan (:meth:`TrackPath.front_axle_path`): on a
circle, a front axle on that curve with dtheta = delta is exactly the kinematic steady state
of the planned rear-axle circle, so no curvature feed-forward is needed and the rear axle
does not cut the bends.
For small errors the front-axle error decays as de/dt = -v k e / (k_soft + v): a time
constant of (k_soft + v) / (k v) seconds, i.e. (k_soft + v) / k metres of travel.

Reversing (``direction=-1``): the same law in the travel frame (heading + pi, speed -v,
steering -delta), on the segment's travel-frame path (:class:`DrivingSegment`). The point it
measures e at is then the *virtual axle* L behind the rear axle, the mirror image of the
front axle: it moves in direction (heading + pi) + (-delta), exactly as a front axle moves in
direction heading + delta, so the error dynamics, the decay length and the kinematic steady
state above carry over unchanged (docs/control.md, "Reversing", has the derivation and why
the rear axle itself is a poor reference).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

from ..geometry import wrap_angle
from ..vehicle import VehicleGeometry, VehicleLimits, VehicleState
from .driving import to_travel_frame
from .path import PathProjection, TrackPath

__all__ = ["StanleyParams", "StanleyResult", "stanley_steer"]

_DEFAULT_LIMITS = VehicleLimits()


@dataclass(frozen=True, slots=True)
class StanleyParams:
    """Stanley settings. The paper gives no values; ours and their reasons:

    ``gain_per_s`` (k): 2.5. The small-error decay takes (k_soft + v) / k = 1.0 m of travel
    per time constant at 2 m/s: the paper's 1 m offset start falls below 0.1 m (ln 10 = 2.3
    time constants plus the turn-in) within about 5 m, inside the 8 m goal. Much higher
    gains overshoot at the 0.05 s control step.
    ``softening_mps`` (k_soft): 0.5 m/s. It keeps the law finite at a standstill; small
    enough that at 2 m/s the gain is still mostly k / v, large enough that at creeping speed
    the steering does not slam for a few centimetres of error.
    The steering limit is not a Stanley setting: the command is clipped to the vehicle's
    own ``VehicleLimits.max_steer`` (the one place the paper's alpha_max is written).
    ``window_m``: 5.0, how far ahead of the last foot point the projection searches
    (:meth:`TrackPath.project`); at 10 m/s and 0.05 s that is ten steps of travel.
    """

    gain_per_s: float = 2.5
    softening_mps: float = 0.5
    window_m: float = 5.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.gain_per_s) and self.gain_per_s >= 0):
            raise ValueError("gain_per_s: must be finite and >= 0")
        if not self.softening_mps > 0:
            raise ValueError("softening_mps: must be > 0")
        if not self.window_m > 0:
            raise ValueError("window_m: must be > 0")


@dataclass(frozen=True, slots=True)
class StanleyResult:
    """``steer_rad``: the command (rad, positive left, within the vehicle's +-max_steer).
    ``lateral_error_m``: signed cross-track error of the front axle against the front-axle
    reference (m, positive when the axle is left of it) -- the e of the control law.
    ``rear_lateral_error_m``: signed distance of the rear axle from the planned (rear-axle)
    path (m): what the ego body really deviates by; report this as the tracking error.
    ``heading_error_rad``: reference heading minus vehicle heading.
    ``front_s_m``: arc length of the front axle's foot point on the front-axle reference
    (m), the next call's ``hint_s``. ``path_s_m``: the matching arc length on the planned
    path (m), e.g. for the velocity planner's hint. ``projection``: the front foot point.

    Unpacks as ``steer, lateral_error = stanley_steer(...)`` (steer_rad and
    rear_lateral_error_m), for a loop that needs only those two."""

    steer_rad: float
    lateral_error_m: float
    rear_lateral_error_m: float
    heading_error_rad: float
    front_s_m: float
    path_s_m: float
    projection: PathProjection

    def __iter__(self) -> Iterator[float]:
        return iter((self.steer_rad, self.rear_lateral_error_m))


def stanley_steer(
    state: VehicleState,
    geometry: VehicleGeometry,
    path: TrackPath,
    params: StanleyParams | None = None,
    *,
    hint_s: float | None = None,
    limits: VehicleLimits | None = None,
    direction: int = 1,
) -> StanleyResult:
    """Steering command for the ego at ``state`` (rear-axle pose) to follow ``path``.

    ``path`` is the planned rear-axle path; Stanley follows its front-axle reference.
    ``hint_s``: ``front_s_m`` of the previous call; without it the whole reference is
    searched, which is right only for the first call on a new path. ``limits``: the vehicle's
    actuator limits (default ``VehicleLimits()``); the command stays within +-max_steer.
    ``direction``: -1 to drive ``path`` backwards. ``path`` is then the travel-frame path of
    a reverse segment (``DrivingSegment.path``: headings along the motion, i.e. the vehicle
    headings + pi); the returned ``steer_rad`` is the real steering command, the errors and
    ``heading_error_rad`` are those of the travel frame (lateral: positive left of the
    direction of travel), and ``lateral_error_m`` belongs to the virtual axle L behind the
    rear axle.
    """
    if direction not in (1, -1):
        raise ValueError("direction: must be +1 or -1")
    if direction == -1:
        res = stanley_steer(to_travel_frame(state, -1), geometry, path, params, hint_s=hint_s,
                            limits=limits)
        return StanleyResult(-res.steer_rad, res.lateral_error_m, res.rear_lateral_error_m,
                             res.heading_error_rad, res.front_s_m, res.path_s_m,
                             res.projection)
    p = params if params is not None else StanleyParams()
    wb = geometry.wheelbase
    fx = state.x + wb * math.cos(state.yaw)
    fy = state.y + wb * math.sin(state.yaw)
    ref = path.front_axle_path(wb)
    proj = ref.project(fx, fy, hint_s, window_m=p.window_m)
    heading_error = float(wrap_angle(proj.yaw - state.yaw))
    speed = abs(state.speed)
    # e > 0 means left of the path, so the correction steers right (negative).
    correction = math.atan2(-p.gain_per_s * proj.lateral, p.softening_mps + speed)
    steer = float(wrap_angle(heading_error + correction))
    max_steer = (limits if limits is not None else _DEFAULT_LIMITS).max_steer
    steer = min(max(steer, -max_steer), max_steer)
    path_s = path.front_to_path_s(wb, proj.s)
    # The rear axle's foot lies near the pose matched to the front foot; a narrow window
    # there keeps it on the same pass of a path that loops.
    rear = path.project(state.x, state.y, path_s, window_m=1.0, backtrack_m=1.0)
    return StanleyResult(
        steer_rad=steer,
        lateral_error_m=proj.lateral,
        rear_lateral_error_m=rear.lateral,
        heading_error_rad=heading_error,
        front_s_m=proj.s,
        path_s_m=path_s,
        projection=proj,
    )
