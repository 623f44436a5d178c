"""Replayed (recorded) vehicles: as recorded, or reactive.

A scenario vehicle with a ``trajectory`` (a CommonRoad recording) is replayed by the closed
loop. The scenario's ``replay`` field says how (docs/scenarios.md):

- ``recorded`` (the default): every state is the recording's at that time. The vehicle does
  not see the ego: when the ego drives differently from the recorded ego (slower, because it
  may not outdrive its sensor), a recorded follower drives into it. This is CommonRoad's own
  benchmark setting (non-reactive obstacles).
- ``reactive``: the vehicle keeps its recorded *path* (the poses it passed, by arc length),
  but its progress along it is governed by the Intelligent Driver Model (Treiber, Hennecke
  and Helbing 2000) with respect to whatever lies on that path ahead of it: the ego and the
  other vehicles (nuPlan's "reactive agents" and CommonRoad-interactive offer the same). The
  recording plays the free-road driver: while nothing is in the way the vehicle is *in step*
  and its states are the recording's, bit for bit; when the IDM's interaction term asks for
  less than the recording's acceleration it falls behind its recording and drives by the IDM,
  never ahead of the recording (the recorded position is a leader it closes up to, with no
  gap) and at most at the fastest speed it was recorded at; once it has caught up it is in
  step again. It leaves the scene at the end of its recorded path.

Pure: values in, values out (``ReactiveReplay.step`` takes the states of everything at ``t``
and returns the replayed vehicles' states at ``t + dt``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..geometry import FloatArray, wrap_angle
from ..vehicle import VehicleGeometry, VehicleState
from .danger import first_contact_s

RECORDED = "recorded"
REACTIVE = "reactive"
REPLAY_MODES = (RECORDED, REACTIVE)


@dataclass(frozen=True)
class ReplayParams:
    """The IDM of a reactive replayed vehicle (Treiber and Kesting's city-traffic values:
    T 1.0 s, s0 2 m, a 1.0 m/s^2, b 1.5 m/s^2, delta 4), its emergency braking limit (a car
    on dry asphalt: 8 m/s^2), and how it looks ahead: its footprint along its recorded path,
    grown by ``lateral_margin_m``, every ``path_step_m``, over at least ``min_lookahead_m``
    and ``lookahead_s`` at its speed."""

    time_headway_s: float = 1.0
    min_gap_m: float = 2.0
    max_accel_mps2: float = 1.0
    comfort_decel_mps2: float = 1.5
    exponent: float = 4.0
    max_decel_mps2: float = 8.0
    lateral_margin_m: float = 0.3
    path_step_m: float = 0.25
    min_lookahead_m: float = 20.0
    lookahead_s: float = 5.0
    in_step_m: float = 0.05  # this close behind its recorded position it is in step again
    negligible_mps2: float = 0.1  # an interaction term above -this leaves the recording be
    crossing_horizon_s: float = 3.0  # crossing traffic predicted this far (constant velocity)
    crossing_step_s: float = 0.25
    crossing_window_s: float = 1.0
    crossing_min_speed_mps: float = 0.5
    crossing_min_angle_deg: float = 45.0  # a body moving closer than this to the vehicle's
    # heading moves along with it (a leader or a follower), it does not cross its path

    def __post_init__(self) -> None:
        for name in ("time_headway_s", "max_accel_mps2", "comfort_decel_mps2", "exponent",
                     "max_decel_mps2", "path_step_m", "min_lookahead_m", "lookahead_s",
                     "in_step_m", "negligible_mps2", "crossing_horizon_s", "crossing_step_s",
                     "crossing_window_s", "crossing_min_speed_mps", "crossing_min_angle_deg"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be > 0, got {getattr(self, name)!r}")
        for name in ("min_gap_m", "lateral_margin_m"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name}: must be >= 0, got {getattr(self, name)!r}")
        if not self.max_decel_mps2 >= self.comfort_decel_mps2:
            raise ValueError("max_decel_mps2: must be >= comfort_decel_mps2")


def interp_trajectory(traj: FloatArray, t: float) -> tuple[float, float, float, float]:
    """Pose and speed of a recorded trajectory at time ``t`` (held at its ends; speed 0 after
    its end)."""
    ts = traj[:, 0]
    if t <= ts[0]:
        i = 0
    elif t >= ts[-1]:
        return float(traj[-1, 1]), float(traj[-1, 2]), float(traj[-1, 3]), 0.0
    else:
        i = int(np.searchsorted(ts, t) - 1)
    j = min(i + 1, len(ts) - 1)
    span = ts[j] - ts[i]
    a = 0.0 if span <= 0 else (t - ts[i]) / span
    x = traj[i, 1] + a * (traj[j, 1] - traj[i, 1])
    y = traj[i, 2] + a * (traj[j, 2] - traj[i, 2])
    yaw = traj[i, 3] + a * wrap_angle(traj[j, 3] - traj[i, 3])
    v = math.hypot(traj[j, 1] - traj[i, 1], traj[j, 2] - traj[i, 2]) / span if span > 0 else 0.0
    return float(x), float(y), float(wrap_angle(yaw)), float(v)


class RecordedPath:
    """A recorded trajectory as a path by arc length ``s`` (the distance driven since its
    first state) and as a progress ``s(t)`` of the recording."""

    def __init__(self, traj: FloatArray) -> None:
        self.traj = traj = np.asarray(traj, dtype=float)
        steps = np.hypot(np.diff(traj[:, 1]), np.diff(traj[:, 2]))
        self.s_of_state = np.concatenate([[0.0], np.cumsum(steps)])
        keep = np.concatenate([[True], steps > 1e-6])  # the path: states that moved on
        self.s = self.s_of_state[keep]
        self.xy = traj[keep, 1:3]
        self.yaw = np.unwrap(traj[keep, 3])
        self.length = float(self.s[-1])
        self.max_speed = float(max(np.max(steps / np.maximum(np.diff(traj[:, 0]), 1e-9),
                                          initial=0.0), 1.0))

    def progress(self, t: float) -> float:
        """The recording's arc length at time ``t``."""
        return float(np.interp(t, self.traj[:, 0], self.s_of_state))

    def poses(self, s: FloatArray) -> FloatArray:
        """(M, 3) poses at arc lengths ``s`` (clipped to the path)."""
        s = np.clip(s, 0.0, self.length)
        if len(self.s) == 1:
            return np.tile([self.xy[0, 0], self.xy[0, 1], self.yaw[0]], (len(s), 1))
        return np.column_stack([np.interp(s, self.s, self.xy[:, 0]),
                                np.interp(s, self.s, self.xy[:, 1]),
                                np.interp(s, self.s, self.yaw)])


@dataclass(frozen=True)
class Body:
    """Something a reactive vehicle may meet on its path: footprint corners (4, 2) and
    velocity (m/s, world frame); ``future``, when known, its footprint corners at
    ``crossing_step_s``, 2 x ``crossing_step_s``, ... (else it moves at constant velocity)."""

    corners: FloatArray
    vx: float
    vy: float
    future: tuple[FloatArray, ...] | None = None


@dataclass
class _Progress:
    s: float
    v: float
    in_step: bool = True
    end_t: float | None = None  # when, behind its recording, it reached its path's end


def _outline(corners: FloatArray, step_m: float) -> FloatArray:
    """Points along a footprint's edges, at most ``step_m`` apart."""
    out = []
    for a, b in zip(corners, np.roll(corners, -1, axis=0), strict=True):
        n = max(1, math.ceil(math.hypot(*(b - a)) / step_m))
        out.append(a + (b - a) * (np.arange(n)[:, None] / n))
    return np.concatenate(out, axis=0)


class ReactiveReplay:
    """The reactive replay of the vehicles ``paths`` (id -> RecordedPath, geometry)."""

    def __init__(self, paths: Mapping[str, tuple[RecordedPath, VehicleGeometry]],
                 params: ReplayParams | None = None) -> None:
        self.p = params or ReplayParams()
        self.paths = dict(paths)
        self.progress: dict[str, _Progress] = {}
        self.lagging_since: dict[str, float] = {}  # first time each fell behind its recording

    def start(self, vid: str, t: float) -> VehicleState:
        """The vehicle enters (at its first state or its appearance time), in step."""
        path, _ = self.paths[vid]
        x, y, yaw, v = interp_trajectory(path.traj, t)
        self.progress[vid] = _Progress(path.progress(t), v)
        return VehicleState(x, y, yaw, v)

    def finished(self, vid: str, t: float) -> bool:
        """Whether the vehicle has left by ``t``: after its last recorded state (in step), or
        after it reached the end of its recorded path (behind its recording)."""
        path, _ = self.paths[vid]
        pr = self.progress.get(vid)
        if pr is None:
            return False
        end = float(path.traj[-1, 0]) if pr.in_step else pr.end_t
        return end is not None and t > end + 1e-9

    def gap(self, vid: str, body: Body) -> tuple[float, float]:
        """(gap, speed along the path) of ``body`` ahead of vehicle ``vid``: how far the
        vehicle's footprint (grown by the lateral margin) moves along its recorded path before
        it touches the body (inf when not within the look-ahead). A moving body that is not
        on the path now but crosses it within ``crossing_horizon_s`` (at constant velocity, or
        along its ``future``), and is still there when the vehicle could get there (at most
        ``crossing_window_s`` earlier), is a standing obstacle where it first crosses: the IDM
        alone follows, it does not see crossing traffic."""
        p, (path, g), pr = self.p, self.paths[vid], self.progress[vid]
        reach = max(p.min_lookahead_m, p.lookahead_s * max(pr.v, 0.0))
        s_vals = pr.s + np.arange(0.0, reach + p.path_step_m, p.path_step_m)
        s_vals = s_vals[s_vals <= path.length + 1e-9]
        if len(s_vals) == 0:
            return math.inf, 0.0
        poses = path.poses(s_vals)
        c = body.corners.mean(axis=0)
        speed = math.hypot(body.vx, body.vy)
        radius = (reach + g.length + float(np.max(np.hypot(*(body.corners - c).T)))
                  + speed * p.crossing_horizon_s)
        if math.hypot(c[0] - poses[0, 0], c[1] - poses[0, 1]) > radius:
            return math.inf, 0.0
        x0, y0, yaw0 = poses[0]
        middle = 0.5 * g.length - g.rear_overhang

        def ahead_of_middle(pts: FloatArray) -> FloatArray:
            """Only what lies ahead of the vehicle's middle: the grown footprint reaches
            behind its rear too, and a follower close behind is no leader."""
            u = (pts[:, 0] - x0) * math.cos(yaw0) + (pts[:, 1] - y0) * math.sin(yaw0)
            return pts[u > middle]

        full = _outline(body.corners, 0.25)
        outline = ahead_of_middle(full)
        hit = first_contact_s(poses, s_vals, outline, g, p.lateral_margin_m) \
            if len(outline) else math.inf
        if math.isfinite(hit):
            yaw = float(path.poses(np.array([hit]))[0, 2])
            along = body.vx * math.cos(yaw) + body.vy * math.sin(yaw)
            return hit - pr.s, max(along, 0.0)
        if speed < p.crossing_min_speed_mps or (
                body.vx * math.cos(yaw0) + body.vy * math.sin(yaw0) > speed * math.cos(
                    math.radians(p.crossing_min_angle_deg))):
            return math.inf, 0.0  # standing, or moving along with the vehicle: not crossing
        shift = np.array([body.vx, body.vy])
        taus = np.arange(p.crossing_step_s, p.crossing_horizon_s + 1e-9, p.crossing_step_s)
        nearest = math.inf
        for k, tau in enumerate(taus):
            if body.future is not None:
                if k >= len(body.future):
                    break
                ahead = _outline(body.future[k], 0.25)
            else:
                ahead = full + tau * shift
            ahead = ahead_of_middle(ahead)
            hit = first_contact_s(poses, s_vals, ahead, g, p.lateral_margin_m) \
                if len(ahead) else math.inf
            if not math.isfinite(hit):
                continue
            d = hit - pr.s  # when the vehicle gets there, speeding up at most at max_accel
            v, a = max(pr.v, 0.0), p.max_accel_mps2
            t_me = (-v + math.sqrt(v * v + 2.0 * a * d)) / a
            if tau >= t_me - p.crossing_window_s:  # it is (still) there when the vehicle is
                nearest = min(nearest, d)
        return nearest, 0.0

    def idm_interaction(self, v: float, gap: float, v_lead: float, min_gap: float,
                        headway: float) -> float:
        """The IDM's interaction term -a (s*/s)^2 (m/s^2, <= 0)."""
        p = self.p
        s_star = min_gap + max(0.0, v * headway + v * (v - v_lead)
                               / (2.0 * math.sqrt(p.max_accel_mps2 * p.comfort_decel_mps2)))
        return -p.max_accel_mps2 * (s_star / max(gap, 0.05)) ** 2

    def step(self, t: float, t1: float, present: Sequence[str],
             bodies: Mapping[str, Body]) -> dict[str, VehicleState]:
        """The states at ``t1`` (> ``t``) of the replayed vehicles ``present`` at ``t``, each
        reacting to the ``bodies`` (every vehicle and the ego, by id, at ``t``) on its path.
        A vehicle in step with its recording does not react to another replayed vehicle in
        step (the recording already holds how the two met), only to the rest."""
        p, dt = self.p, t1 - t
        replayed = set(self.paths)
        leads: dict[str, dict[str, tuple[float, float]]] = {}
        for vid in present:
            leads[vid] = {}
            mine = self.progress[vid]
            for oid, body in bodies.items():
                if oid == vid:
                    continue
                other = self.progress.get(oid) if oid in replayed else None
                if mine.in_step and other is not None and other.in_step:
                    continue
                gap, along = self.gap(vid, body)
                if math.isfinite(gap):
                    leads[vid][oid] = (gap, along)
        # Two replayed vehicles on each other's path (a crossing, once one fell behind its
        # recording): the one nearer the meeting point goes, the other waits (ties: by id).
        for vid in present:
            for oid in list(leads[vid]):
                theirs = leads.get(oid, {}).get(vid)
                if theirs is not None and (leads[vid][oid][0], vid) < (theirs[0], oid):
                    del leads[vid][oid]
        out: dict[str, VehicleState] = {}
        for vid in present:
            path, _ = self.paths[vid]
            pr = self.progress[vid]
            interaction = min((self.idm_interaction(pr.v, gap, along, p.min_gap_m,
                                                    p.time_headway_s)
                               for gap, along in leads[vid].values()), default=0.0)
            s_rec = path.progress(t1)
            free_road = interaction > -p.negligible_mps2
            if pr.in_step:
                if free_road:  # nothing in the way: the recording
                    out[vid] = self._in_step(vid, t1, s_rec)
                    continue
                accel = (interp_trajectory(path.traj, t1)[3] - pr.v) / dt + interaction
                self.lagging_since.setdefault(vid, t)
            else:
                # behind its recording: the IDM, its recorded position a leader it closes
                # up to without a gap, its free speed the fastest it was recorded at
                ghost = self.idm_interaction(pr.v, path.progress(t) - pr.s,
                                             interp_trajectory(path.traj, t)[3], 0.0, 0.0)
                free = p.max_accel_mps2 * (1.0 - (pr.v / path.max_speed) ** p.exponent)
                accel = free + min(ghost, interaction)
            accel = float(np.clip(accel, -p.max_decel_mps2, p.max_accel_mps2))
            v1 = max(0.0, pr.v + accel * dt)
            s1 = pr.s + 0.5 * (pr.v + v1) * dt
            if s1 >= s_rec - p.in_step_m and free_road:
                out[vid] = self._in_step(vid, t1, s_rec)  # caught up
                continue
            s1 = min(s1, s_rec)
            self.progress[vid] = _Progress(s1, v1, in_step=False, end_t=pr.end_t if
                                           pr.end_t is not None or s1 < path.length - 1e-6
                                           else t1)
            x, y, yaw = path.poses(np.array([s1]))[0]
            out[vid] = VehicleState(float(x), float(y), float(wrap_angle(yaw)), v1)
        return out

    def _in_step(self, vid: str, t: float, s_rec: float) -> VehicleState:
        path, _ = self.paths[vid]
        x, y, yaw, v = interp_trajectory(path.traj, t)
        self.progress[vid] = _Progress(s_rec, v)
        return VehicleState(x, y, yaw, v)
