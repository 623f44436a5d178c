"""Who hit whom in a collision with a replayed (recorded) vehicle.

Replayed vehicles (a scenario vehicle with a ``trajectory``, as converted from a CommonRoad
recording) follow their recording and do not react to the ego: when the ego drives slower
than the recorded car did, the recorded follower drives into it from behind. This module
tells those collisions apart from the ones the ego causes, by a fixed rule on the ground truth
(poses, footprints and speeds of the result; nothing the ego perceived):

A collision is **rear-ended by a replayed vehicle** when, at the collision time,

1. the other party is a replayed vehicle;
2. the ego is not reversing (speed >= -0.05 m/s);
3. the contact is at the ego's rear: the centroid of the overlap of the two footprints lies
   behind the ego's footprint centre by more than a quarter of the ego's length;
4. both head the same way (within 30 deg), or the other follows the ego's own track: within
   the last ``track_s`` (10 s) the ego's rear axle passed within ``track_m`` (1 m) of where the
   other's is now, heading within 30 deg of the other's heading (a follower in a turn: the ego
   is further round the turn than the car behind it);
5. the other is closing in: its speed along the ego's heading exceeds the ego's speed;
6. the ego did not cut in: ``cut_in_s`` (1 s) before, the ego's footprint already lay in
   the corridor the other's footprint swept from then to the contact.

Every other collision is the ego's. The rule is applied by ``benchmarks/commonroad.py``; it
changes no drive (the loop still ends a drive at its first contact).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..geometry import footprint_corners
from ..scenario.model import Scenario
from .result import AgentTrack, SimResult

REAR_ENDED = "rear-ended by a replayed vehicle"
EGO = "ego"


@dataclass(frozen=True)
class FaultParams:
    rear_fraction: float = 0.25
    same_heading_deg: float = 30.0
    cut_in_s: float = 1.0
    reverse_mps: float = 0.05
    track_s: float = 10.0
    track_m: float = 1.0


def _state_at(track: AgentTrack, t: float) -> np.ndarray:
    s = track.states
    k = int(np.argmin(np.abs(s[:, 0] - t)))
    return np.asarray(s[k], dtype=float)


def _polygon(track: AgentTrack, row: np.ndarray):  # type: ignore[no-untyped-def]
    from shapely.geometry import Polygon

    return Polygon(footprint_corners(float(row[1]), float(row[2]), float(row[3]), track.length,
                                     track.width, track.rear_overhang))


def _on_track(ego: AgentTrack, other: np.ndarray, t: float, p: FaultParams) -> bool:
    """Whether the other (state row ``other``) is where the ego drove within the last
    ``track_s`` before ``t``, heading as the ego did there."""
    rows = ego.states[(ego.states[:, 0] >= t - p.track_s) & (ego.states[:, 0] < t)]
    if len(rows) == 0:
        return False
    near = np.hypot(rows[:, 1] - other[1], rows[:, 2] - other[2]) <= p.track_m
    turn = np.abs(np.remainder(rows[:, 3] - other[3] + math.pi, math.tau) - math.pi)
    return bool(np.any(near & (turn <= math.radians(p.same_heading_deg))))


def collision_fault(result: SimResult, scenario: Scenario,
                    params: FaultParams | None = None) -> str | None:
    """``REAR_ENDED`` or ``EGO`` for a drive that ended in a collision (None otherwise)."""
    if result.collision is None:
        return None
    p = params or FaultParams()
    with_ = str(result.collision.get("with", ""))
    vid = with_.split(":", 1)[1] if with_.startswith("vehicle:") else None
    replayed = {v.id for v in scenario.vehicles if v.trajectory is not None}
    if vid is None or vid not in replayed:
        return EGO  # 1: a static obstacle, the road, or a reacting vehicle
    tracks = {a.id: a for a in result.agents}
    ego, other = tracks["ego"], tracks.get(vid)
    if other is None:
        return EGO
    t = float(result.collision["time_s"])
    e, o = _state_at(ego, t), _state_at(other, t)
    if e[4] < -p.reverse_mps:
        return EGO  # 2
    ep, op = _polygon(ego, e), _polygon(other, o)
    overlap = ep.intersection(op)
    if overlap.is_empty:
        overlap = ep.buffer(0.05).intersection(op.buffer(0.05))
    if overlap.is_empty:
        return EGO
    c = ep.centroid
    ux, uy = math.cos(e[3]), math.sin(e[3])
    behind = (overlap.centroid.x - c.x) * ux + (overlap.centroid.y - c.y) * uy
    if not behind < -p.rear_fraction * ego.length:
        return EGO  # 3
    if abs(math.remainder(o[3] - e[3], math.tau)) > math.radians(p.same_heading_deg) \
            and not _on_track(ego, o, t, p):
        return EGO  # 4
    if not o[4] * math.cos(o[3] - e[3]) > e[4]:
        return EGO  # 5
    from shapely.ops import unary_union

    t0 = t - p.cut_in_s
    rows = other.states[(other.states[:, 0] >= t0 - 1e-9) & (other.states[:, 0] <= t + 1e-9)]
    if len(rows) and ego.states[0, 0] <= t0 + 1e-9:
        corridor = unary_union([_polygon(other, r) for r in rows])
        if not _polygon(ego, _state_at(ego, t0)).intersects(corridor):
            return EGO  # 6: the ego moved into the other's way within the last second
    return REAR_ENDED
