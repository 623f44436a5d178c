"""The junction gate: the ego yields where its route crosses other lanes.

A converted CommonRoad scene knows where the ego's route crosses another lane of the
junction (``ego.crossings``: the zone, and the lanes that lead into it). Along the reference
path each zone is an interval of the ego's (rear-axle) arc length, from where its footprint
first touches the zone to where it last does; zones that overlap, or that follow one
another closer than the car's length, are one *passage*, crossed in one go. Before each
passage lies its stop line (``stop_margin_m`` before the footprint would touch the first
zone). At the stop line the ego decides GO or STOP, as Autoware's intersection module does:

- STOP while a tracked vehicle on one of the lanes leading in (its centre within
  ``lane_half_width_m`` of the lane, heading along it) is predicted (constant speed along
  the lane) in a zone of the passage within ``gap_s`` of the time the ego is (the ego
  accelerating from its speed at ``crossing_accel_mps2`` up to its desired speed), or while
  a vehicle that does not move along the ego's route stands or moves inside a zone.
- A passage with a lane whose traffic goes first (``Crossing.right_of_way``: oncoming
  traffic the ego turns left across, or a yield or stop sign on its own lane) that the ego
  cannot see far enough to rule out an arrival while it crosses (a vehicle at
  ``crossing_speed_mps`` covers more than the sensor's range in the time the ego needs from
  the stop line, at the speed it has when it decides, to leave the last zone whose traffic
  goes first: :func:`look_range_m`) is a stop: the ego stands at the stop line and looks
  for ``look_s`` before it goes. A sensor that reaches that far lets the ego look while it
  rolls on (a recorded follower that does not slow drove into an ego that stopped where
  the recorded car did not: the converter states such a sensor then). Where
  the ego has the right of way it yields only to what it tracks (a stop there, where the
  recorded traffic did not expect one, had a recorded follower drive into it).
- Hysteresis: after a STOP it goes only once nothing has been in conflict for
  ``clear_for_s``. Past the stop line with GO (or when it could not stop before the passage
  any more) it is committed: it crosses.

While a passage is held, the ego's speed is limited to the speed from which it stops at the
stop line (``sim/danger.py``'s braking model). Pure: :func:`passages` on values, and
:class:`JunctionGate` keeps the per-passage decision from step to step.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..geometry import FloatArray, wrap_angle
from ..perception import Track
from ..scenario.model import Crossing
from ..vehicle import VehicleGeometry


@dataclass(frozen=True)
class JunctionParams:
    enabled: bool = True
    stop_margin_m: float = 0.5  # the stop line this far before the footprint meets the zone
    lane_half_width_m: float = 2.0  # a track centre this close to a lane's centreline is on it
    heading_tolerance_deg: float = 45.0  # ... heading along it within this (when moving)
    gap_s: float = 1.5  # a vehicle in the zone this close in time to the ego: conflict
    clear_for_s: float = 0.6  # nothing in conflict this long before GO after a STOP
    look_s: float = 2.0  # standing at the stop line this long before crossing unseen lanes
    crossing_accel_mps2: float = 1.0  # the ego's acceleration through the passage
    crossing_speed_mps: float = 13.9  # what the ego assumes traffic drives (50 km/h)
    standing_mps: float = 0.5  # slower than this a vehicle stands (does not arrive)
    join_gap_m: float = 1.0  # zones closer than the car's length + this: one passage
    step_m: float = 0.25  # resolution along the reference
    approach_decel_mps2: float = 1.5  # the held ego slows for the stop line at this, and
    # brakes harder (up to the vehicle's limit) only when it is late

    def __post_init__(self) -> None:
        for name in ("lane_half_width_m", "heading_tolerance_deg", "crossing_accel_mps2",
                     "crossing_speed_mps", "standing_mps", "step_m", "approach_decel_mps2"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be > 0, got {getattr(self, name)!r}")
        for name in ("stop_margin_m", "gap_s", "clear_for_s", "look_s", "join_gap_m"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name}: must be >= 0, got {getattr(self, name)!r}")


@dataclass(frozen=True, eq=False)
class Lane:
    """A lane leading into a zone: its centreline, arc lengths, and the arc lengths where it
    enters and leaves the zone."""

    points: FloatArray
    s: FloatArray
    s_in: float
    s_out: float


@dataclass(frozen=True, eq=False)
class Passage:
    """Zones crossed in one go: the ego's arc lengths (rear axle, along the reference) of each
    zone ``(s_in, s_out)``, their polygons and lanes, and the stop line."""

    stop_s: float
    spans: tuple[tuple[float, float], ...]
    zones: tuple[FloatArray, ...]
    lanes: tuple[tuple[Lane, ...], ...]
    right_of_way: tuple[bool, ...] = ()  # per zone: its lane's traffic goes first

    @property
    def s_in(self) -> float:
        return min(a for a, _ in self.spans)

    @property
    def s_out(self) -> float:
        return max(b for _, b in self.spans)


def _lane(points: FloatArray, zone: object) -> Lane | None:
    from shapely.geometry import LineString

    pts = np.asarray(points, dtype=float)
    if len(pts) < 2:
        return None
    line = LineString(pts)
    inter = line.intersection(zone)
    if inter.is_empty:
        return None
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    bounds = [line.project(_pt(c)) for c in _coords(inter)]
    return Lane(pts, s, float(min(bounds)), float(max(bounds)))


def _pt(c: tuple[float, float]):  # type: ignore[no-untyped-def]
    from shapely.geometry import Point

    return Point(c)


def _coords(geom: object) -> list[tuple[float, float]]:
    if hasattr(geom, "geoms"):
        return [c for g in geom.geoms for c in _coords(g)]
    return [tuple(c) for c in geom.coords]  # type: ignore[attr-defined]


def passages(reference: FloatArray, crossings: Sequence[Crossing], geom: VehicleGeometry,
             p: JunctionParams) -> tuple[Passage, ...]:
    """The passages along ``reference`` ((M, 3) rear-axle poses) of the ``crossings``."""
    from shapely.geometry import Polygon

    ref = np.asarray(reference, dtype=float)
    s_ref = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(ref[:, :2], axis=0).T))])
    found: list[tuple[float, float, FloatArray, tuple[Lane, ...], bool]] = []
    for c in crossings:
        zone = Polygon(c.zone)
        if not zone.is_valid:
            zone = zone.buffer(0)
        hits = [k for k in range(len(ref)) if Polygon(geom.corners(
            float(ref[k, 0]), float(ref[k, 1]), float(ref[k, 2]))).intersects(zone)]
        if not hits:
            continue
        lanes = tuple(ln for ln in (_lane(q, zone) for q in c.lanes) if ln is not None)
        found.append((float(s_ref[hits[0]]), float(s_ref[hits[-1]]), np.asarray(c.zone),
                      lanes, c.right_of_way))
    found.sort(key=lambda z: z[0])
    out: list[Passage] = []
    group: list[tuple[float, float, FloatArray, tuple[Lane, ...], bool]] = []

    def close() -> None:
        if group:
            s_in = min(z[0] for z in group)
            out.append(Passage(s_in - p.stop_margin_m, tuple((z[0], z[1]) for z in group),
                               tuple(z[2] for z in group), tuple(z[3] for z in group),
                               tuple(z[4] for z in group)))

    for z in found:
        if group and z[0] > max(g[1] for g in group) + geom.length + p.join_gap_m:
            close()
            group = []
        group.append(z)
    close()
    return tuple(out)


def approach_speed(d_m: float, p: JunctionParams) -> float:
    """The speed from which the ego stops within ``d_m`` at ``approach_decel_mps2``."""
    return math.sqrt(2.0 * p.approach_decel_mps2 * max(d_m, 0.0))


def hold_accel(v: float, d_m: float, max_decel_mps2: float, p: JunctionParams
               ) -> float | None:
    """The acceleration cap that stops the ego (speed ``v``) within ``d_m``: None while the
    approach speed is braking enough, else the deceleration it needs (at most the vehicle's
    limit), 0 standing at the line."""
    if v <= 0.0:
        return 0.0 if d_m <= 0.3 else None
    if d_m <= 0.05:
        return -max_decel_mps2
    need = v * v / (2.0 * d_m)
    return -min(need, max_decel_mps2) if need >= p.approach_decel_mps2 else None


def travel_time(d: float, v0: float, v_max: float, a: float) -> float:
    """Time to cover ``d`` (m) from speed ``v0`` accelerating at ``a`` up to ``v_max``."""
    if d <= 0:
        return 0.0
    v0 = max(v0, 0.0)
    v_max = max(v_max, v0, 0.1)
    d_ramp = (v_max**2 - v0**2) / (2.0 * a)
    if d <= d_ramp:
        return (-v0 + math.sqrt(v0 * v0 + 2.0 * a * d)) / a
    return (v_max - v0) / a + (d - d_ramp) / v_max


def look_range_m(q: Passage, v_from: float, v_desired: float, p: JunctionParams) -> float:
    """How far (m) the ego must see along the lanes that go first to cross ``q`` without
    stopping to look: what a vehicle at ``crossing_speed_mps`` covers while the ego goes from
    the stop line to the end of the last zone whose traffic goes first, from ``v_from``
    (at most ``v_desired``) accelerating at ``crossing_accel_mps2`` up to ``v_desired``.
    0 when no zone's traffic goes first."""
    ends = [b for (_, b), first in zip(q.spans, q.right_of_way, strict=False) if first]
    if not ends:
        return 0.0
    t = travel_time(max(ends) - q.stop_s, min(max(v_from, 0.0), v_desired), v_desired,
                    p.crossing_accel_mps2)
    return p.crossing_speed_mps * t


def conflicts(passage: Passage, tracks: Sequence[Track], s_ego: float, v_ego: float,
              v_desired: float, route_yaw: Sequence[float], p: JunctionParams) -> bool:
    """Whether a tracked vehicle meets the ego in one of the passage's zones (the rule in the
    module docstring). ``route_yaw``: the reference's heading in each zone (a vehicle moving
    that way moves with the ego: a leader, not crossing traffic)."""
    from shapely.geometry import Polygon

    tol = math.radians(p.heading_tolerance_deg)
    for k, ((a, b), zone_pts, lanes) in enumerate(zip(passage.spans, passage.zones,
                                                      passage.lanes, strict=True)):
        if s_ego > b:
            continue  # this zone is behind the ego
        t_in = travel_time(a - s_ego, v_ego, v_desired, p.crossing_accel_mps2)
        t_out = travel_time(b - s_ego, v_ego, v_desired, p.crossing_accel_mps2)
        zone = Polygon(zone_pts)
        for tr in tracks:
            cx, cy = tr.box.center
            v = float(tr.speed)
            heading = math.atan2(tr.velocity[1], tr.velocity[0]) if v >= p.standing_mps \
                else None
            if Polygon(tr.box.corners()).intersects(zone):
                along = heading is not None and abs(wrap_angle(heading - route_yaw[k])) < tol
                if not along:
                    return True  # in the zone, not driving along the ego's route
                continue
            if heading is None:
                continue  # standing outside the zone: not arriving
            half = 0.5 * tr.box.length
            for ln in lanes:
                d = np.hypot(ln.points[:, 0] - cx, ln.points[:, 1] - cy)
                j = int(np.argmin(d))
                if d[j] > p.lane_half_width_m + 0.5 * float(np.max(np.diff(ln.s), initial=0.0)):
                    continue
                jj = min(j, len(ln.points) - 2)
                lane_yaw = math.atan2(ln.points[jj + 1, 1] - ln.points[jj, 1],
                                      ln.points[jj + 1, 0] - ln.points[jj, 0])
                if abs(wrap_angle(heading - lane_yaw)) > tol:
                    continue
                s_tr = float(ln.s[j])
                if s_tr - half > ln.s_out:
                    continue  # past the zone
                a_in = max(ln.s_in - (s_tr + half), 0.0) / v
                a_out = (ln.s_out - (s_tr - half)) / v
                if a_in < t_out + p.gap_s and a_out + p.gap_s > t_in:
                    return True
    return False


@dataclass
class _Hold:
    stop: bool = False  # held (STOP) until decided GO
    decided: bool = False  # the first decision made (a passage to look at starts held)
    committed: bool = False
    clear_since: float | None = None
    standing_since: float | None = None


@dataclass
class JunctionGate:
    """The per-passage GO/STOP decision of a drive (see the module docstring)."""

    passages: tuple[Passage, ...]
    route_yaw: tuple[tuple[float, ...], ...]
    sensor_range_m: float
    p: JunctionParams = field(default_factory=JunctionParams)
    holds: list[_Hold] = field(default_factory=list)

    @classmethod
    def of(cls, reference: FloatArray, crossings: Sequence[Crossing], geom: VehicleGeometry,
           sensor_range_m: float, p: JunctionParams) -> JunctionGate:
        ref = np.asarray(reference, dtype=float)
        s_ref = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(ref[:, :2], axis=0).T))])
        ps = passages(ref, crossings, geom, p)
        yaws = tuple(tuple(float(ref[min(int(np.searchsorted(s_ref, 0.5 * (a + b))),
                                         len(ref) - 1), 2]) for a, b in q.spans) for q in ps)
        return cls(ps, yaws, sensor_range_m, p, [_Hold() for _ in ps])

    def unseen(self, q: Passage, v_desired: float, v_ego: float = 0.0) -> bool:
        """Whether traffic that goes first could arrive unseen while the ego crosses ``q``
        from its stop line at its speed ``v_ego`` (:func:`look_range_m`)."""
        return any(q.right_of_way) and look_range_m(q, v_ego, v_desired, self.p) \
            > self.sensor_range_m

    def update(self, t: float, s_ego: float, v_ego: float, v_desired: float,
               tracks: Sequence[Track], max_decel_mps2: float) -> float:
        """Decide each passage ahead at time ``t``; returns the arc length (along the
        reference) to stop at, ``inf`` when none is held."""
        p = self.p
        if not p.enabled:
            return math.inf
        for q, yaw, h in zip(self.passages, self.route_yaw, self.holds, strict=True):
            if h.committed or s_ego > q.s_out:
                h.committed = True
                continue
            if not h.stop and s_ego > q.stop_s:
                h.committed = True  # past the stop line with GO: crossing
                continue
            if not h.decided:
                h.stop, h.decided = self.unseen(q, v_desired, v_ego), True
            standing = abs(v_ego) < 0.05 and q.stop_s - 1.5 <= s_ego
            h.standing_since = (h.standing_since if h.standing_since is not None else t) \
                if standing else None
            conflict = conflicts(q, tracks, s_ego, v_ego, v_desired, yaw, p)
            if conflict:
                h.stop, h.clear_since = True, None
            else:
                h.clear_since = h.clear_since if h.clear_since is not None else t
                looked = not self.unseen(q, v_desired, v_ego) or (
                    h.standing_since is not None and t - h.standing_since >= p.look_s)
                if h.stop and looked and t - h.clear_since >= p.clear_for_s:
                    h.stop = False
            if h.stop:
                # held: stop at the line, or at the first zone if past the line already; a
                # passage it can no longer stop before is crossed (committed)
                target = q.stop_s if s_ego <= q.stop_s else q.s_in - 0.05
                if v_ego * v_ego / (2.0 * max_decel_mps2) > target - s_ego + 0.05:
                    h.committed = True
                    continue
                return target
            return math.inf  # the next passage decides once this one is crossed
        return math.inf

    def holding(self) -> bool:
        return any(h.stop and not h.committed for h in self.holds)
