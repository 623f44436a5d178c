"""A path with a driving direction per pose, split at its cusps into one-direction segments.

The planner's paths with reverse allowed (Reeds-Shepp, Hybrid A* with reverse primitives)
carry a direction per pose: ``PlanResult.directions[i]`` is +1 when pose ``i`` is reached
driving forwards and -1 when reached backwards. A *cusp* is a pose where that sign changes:
the vehicle stops there and drives on in the other direction. :class:`DrivingPath` splits the
poses at the cusps into :class:`DrivingSegment` s, and each segment keeps its poses in the
**travel frame**: on a reverse segment the headings are turned by pi, so that each pose's
heading points along the motion. In that frame every segment is an ordinary forward
:class:`TrackPath`, and the forward controllers apply to it unchanged (projection, front-axle
reference, first contact, curvature) -- :class:`PathTracker` maps the vehicle state into the
frame (:func:`to_travel_frame`) and the steering back (docs/control.md, "Reversing").

Projection never crosses a cusp: each segment is its own TrackPath, and the tracker moves to
the next segment only when the vehicle has stopped at the end of the current one.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from ..geometry import FloatArray, readonly, wrap_angle
from ..vehicle import VehicleState
from .path import TrackPath

__all__ = ["DrivingPath", "DrivingSegment", "PlanLike", "to_travel_frame"]


class PlanLike(Protocol):
    """A planner result: rear-axle poses (N, 3) and a direction per pose (N,)."""

    @property
    def path(self) -> ArrayLike: ...

    @property
    def directions(self) -> ArrayLike: ...


def to_travel_frame(state: VehicleState, direction: int) -> VehicleState:
    """The vehicle state seen in the travel frame of a segment of ``direction``.

    Forwards (+1) it is ``state`` itself. Backwards (-1) the heading is turned by pi and the
    speed negated (so it is >= 0 while reversing): the rear axle then moves "forwards" along
    the heading, as the real rear axle moves backwards along the real one. The steering angle
    is negated too, since the turning rate v * tan(delta) / L keeps its sign when both v and
    delta flip (d yaw / dt = (-v) * tan(-delta) / L).
    """
    if direction == 1:
        return state
    return replace(state, yaw=float(wrap_angle(state.yaw + math.pi)), speed=-state.speed,
                   steer=-state.steer)


@dataclass(frozen=True, slots=True)
class DrivingSegment:
    """One piece of a :class:`DrivingPath` driven in one direction.

    ``direction``: +1 forwards, -1 backwards. ``poses``: (K, 3) rear-axle poses [x, y, yaw]
    as planned (the real vehicle headings, read-only). ``path``: the same positions as a
    forward :class:`TrackPath` in the travel frame (headings + pi on a reverse segment).
    ``start_s`` / ``end_s``: arc lengths (m) of its ends along the whole DrivingPath.
    ``ends_at_cusp``: the vehicle reverses its direction at the end (False for the last
    segment).
    """

    direction: int
    poses: FloatArray
    path: TrackPath
    start_s: float
    end_s: float
    ends_at_cusp: bool

    @property
    def length(self) -> float:
        """Arc length of the segment (m)."""
        return self.end_s - self.start_s

    @property
    def is_reverse(self) -> bool:
        return self.direction == -1


def _infer_directions(poses: FloatArray) -> FloatArray:
    """+1 / -1 per pose from the geometry: a segment whose end headings both point against
    its chord is driven backwards. The first pose takes the first motion's sign."""
    delta = np.diff(poses[:, :2], axis=0)
    heading = np.arctan2(delta[:, 1], delta[:, 0])
    along = np.cos(poses[:-1, 2] - heading) + np.cos(poses[1:, 2] - heading)
    d = np.where(along < 0.0, -1.0, 1.0)
    return np.concatenate([d[:1], d])


class DrivingPath:
    """Rear-axle poses (N, 3) with a direction per pose, split into segments at the cusps.

    ``directions`` (N,): +1 / -1, the motion that *reaches* each pose (the planner's
    ``PlanResult.directions`` convention; the first entry is ignored). Without it, the
    directions are inferred from the geometry (a pose whose heading points against its chord
    is reached backwards), so a Reeds-Shepp sample or ``plan --json`` output can be passed as
    it is. A pose where the direction changes is a cusp; it ends one segment and starts the
    next. Consecutive duplicate positions are dropped inside each segment; a segment shorter
    than 1 mm (a cusp repeated by the planner) is merged away. Raises ``ValueError`` when a
    segment's headings contradict its direction (then TrackPath rejects it) or the input is
    malformed.

    Attributes: ``poses`` (N, 3) and ``directions`` (N,) as given (read-only), ``s`` (N,)
    the arc length of each pose along the whole path (m; e.g. ``poses[(s >= s0) & (s <= s1)]``
    is the stretch a danger check sweeps, in the real headings, cusps included),
    ``segments``, ``cusp_s`` (arc lengths of the cusps) and ``length`` (m). A segment's
    ``start_s`` / ``end_s`` are on the same ``s``, and ``ControlCommand.path_s_m`` too.

    Usage::

        plan = hp.plan(scenario, reverse=True)
        path = DrivingPath(plan.path, plan.directions)      # or DrivingPath.from_plan(plan)
        tracker = PathTracker(path, geometry)                # or tracker.set_path(path)
        cmd = tracker.command(state, dt, points, tracks)
        cmd.accel_mps2, cmd.steer_rad        # to vehicle.step; the plant must allow reverse
        cmd.direction, cmd.segment, cmd.distance_to_cusp_m, cmd.direction_changed
    """

    __slots__ = ("cusp_s", "directions", "length", "poses", "s", "segments")

    poses: FloatArray
    directions: FloatArray
    s: FloatArray
    segments: tuple[DrivingSegment, ...]
    cusp_s: tuple[float, ...]
    length: float

    def __init__(self, poses: ArrayLike, directions: ArrayLike | None = None) -> None:
        data = np.array(poses, dtype=float, copy=True)
        if data.ndim != 2 or data.shape[1] != 3 or len(data) < 2:
            raise ValueError("path: expected an (N, 3) array of poses, N >= 2")
        if not np.all(np.isfinite(data)):
            raise ValueError("path: values must be finite")
        if directions is None:
            dirs = _infer_directions(data)
        else:
            dirs = np.array(directions, dtype=float, copy=True).reshape(-1)
            if len(dirs) != len(data):
                raise ValueError("directions: need one per pose")
            if not np.all(np.isin(dirs[1:], (-1.0, 1.0))):
                raise ValueError("directions: values must be +1 or -1")
            dirs[0] = dirs[1]
        # Cut at every pose c where the motion reaching c+1 differs from the one reaching c.
        cuts = (np.nonzero(dirs[2:] != dirs[1:-1])[0] + 1).tolist()
        bounds = [0, *cuts, len(data) - 1]
        s_raw = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(data[:, :2], axis=0).T))])
        pieces: list[tuple[int, FloatArray, int]] = []
        for a, b in itertools.pairwise(bounds):
            piece = data[a:b + 1]
            step = np.hypot(*np.diff(piece[:, :2], axis=0).T)
            if float(step.sum()) < 1e-3:
                continue
            sign = int(dirs[a + 1])
            if pieces and pieces[-1][0] == sign:
                # A dropped tiny piece between two of the same direction: join them.
                pieces[-1] = (sign, np.vstack([pieces[-1][1], piece[1:]]), pieces[-1][2])
            else:
                pieces.append((sign, piece, a))
        if not pieces:
            raise ValueError("path: needs at least two distinct points")
        segments: list[DrivingSegment] = []
        for k, (sign, piece, first) in enumerate(pieces):
            start = float(s_raw[first])
            travel = piece.copy()
            if sign == -1:
                travel[:, 2] = np.asarray(wrap_angle(travel[:, 2] + math.pi))
            try:
                track = TrackPath(travel)
            except ValueError as exc:
                kind = "reverse" if sign == -1 else "forward"
                raise ValueError(f"path: {kind} segment {k}: {exc}") from None
            segments.append(DrivingSegment(
                direction=sign, poses=readonly(piece), path=track, start_s=start,
                end_s=start + track.length, ends_at_cusp=k < len(pieces) - 1))
        self.poses = readonly(data)
        self.directions = readonly(dirs)
        self.segments = tuple(segments)
        self.cusp_s = tuple(seg.end_s for seg in segments[:-1])
        self.s = readonly(s_raw)
        self.length = float(segments[-1].end_s)

    @classmethod
    def from_plan(cls, plan: PlanLike) -> DrivingPath:
        """From anything with ``.path`` (N, 3) and ``.directions`` (N,), e.g. a PlanResult;
        directions of another length (a plan without them) are inferred from the poses."""
        path = np.asarray(plan.path)
        dirs = np.asarray(plan.directions)
        return cls(path, dirs if len(dirs) == len(path) else None)

    @classmethod
    def forward(cls, path: TrackPath) -> DrivingPath:
        """A forward-only TrackPath as one segment, the same TrackPath object inside (so a
        tracker following it behaves exactly as on the TrackPath itself)."""
        self = cls.__new__(cls)
        poses = np.column_stack([np.asarray(path.points), np.asarray(path.yaw)])
        self.poses = readonly(poses)
        self.s = path.s
        self.directions = readonly(np.ones(len(poses)))
        self.segments = (DrivingSegment(direction=1, poses=readonly(poses), path=path,
                                        start_s=0.0, end_s=path.length, ends_at_cusp=False),)
        self.cusp_s = ()
        self.length = path.length
        return self

    def __len__(self) -> int:
        return len(self.segments)

    def __repr__(self) -> str:
        word = "".join("+" if seg.direction == 1 else "-" for seg in self.segments)
        return f"DrivingPath(segments={word}, length={self.length:.2f} m)"

    @property
    def direction_changes(self) -> int:
        """Number of cusps."""
        return len(self.cusp_s)

    @property
    def is_forward_only(self) -> bool:
        return len(self.segments) == 1 and self.segments[0].direction == 1

    def segment_index_at(self, s: float) -> int:
        """Index of the segment holding arc length ``s`` (m); a cusp belongs to the segment it
        ends."""
        for k, seg in enumerate(self.segments):
            if s <= seg.end_s:
                return k
        return len(self.segments) - 1
