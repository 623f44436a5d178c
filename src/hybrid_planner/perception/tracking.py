"""Tracked objects: boxes associated from scan to scan, with velocities (beyond the paper).

The velocity planner needs the speed of an object moving along the path, and the closed
loop needs to tell moving vehicles from parked ones; single scans give neither. Each track
runs a constant-velocity Kalman filter on its box centre, state (x, y, vx, vy) in m and m/s,
with white-acceleration process noise (std ``accel_std_mps2``) and a position measurement
(std ``measurement_std_m``).

The measured centre is not the centre of the fitted box. A car seen on one side gives a thin
box whose centre lies on the visible side, and the visible part changes as the car or the
ego moves, or as occluders pass in front of it; taken as is, that would read as motion.
Each detection is therefore measured per axis of the track (u along its heading, v across):
an end of the object is seen on an axis where a face towards the sensor shows there, or a
silhouette edge of the detection (``Detection.edge_points``: the sensor saw past the object
there) lies there. Each axis has an anchor: one end, from which the centre is measured
(half the track's extent from it; with both ends seen the extent is corrected afterwards as
a shift away from the anchor). The anchor stays while the detections show that end; when
they stop (or before any was chosen, or when the other end is seen at least twice as
precisely while the anchor's sampling gap exceeds ``measurement_std_m``), an end the
detection shows becomes the anchor (the more precisely seen one) and the box is re-anchored
instead of measured: the side of that end moves to it (the box grows to an end beyond it,
shrinks to one inside it) and the position on that axis restarts (its covariance reset to
the measurement noise), the velocity untouched. A newly seen end, or a switch to the other
end while the extent is known only to a tolerance, would otherwise read as motion. How
precisely an end is seen is the gap from its outermost return to the next one inward on
the axis (the bin width at that range over the face's incidence; about 0 for a face at the
end): its variance gap^2 / 12 is added to the measurement's. An axis on which the object
runs into occluders at both ends gets no position measurement at all. After the update, the
box grows to cover every return and its centre moves with the growth, without touching the
velocity: growing knowledge of the size never reads as motion. A side never seen from its
far end, on an object with a face of at least ``hidden_min_face_m`` (a car's long side), is
given ``hidden_depth_m`` (a car's width), grown away from the sensor into the space the face
hides (0 turns this off).

Association is one-to-one (Hungarian) within three gates: the centre distance
(``gate_m``), box overlap (some returns within ``gate_margin_m`` of the predicted box, so
a track never reaches over to a neighbour's returns) and, for confirmed tracks and
detections of 5 or more returns, the heading modulo 90 deg (``gate_heading_deg``). A
detection outside every gate starts a new track: a jump is never given to a track as
velocity. A young track (fewer than ``min_hits_confirmed`` detections, not moving, a face of
at least ``young_min_face_m``) knows nothing of its velocity yet (a new one predicts with
v = 0), so a car seen end-on, whose face moves by its speed x dt between scans, would leave
those gates every scan; such a track also takes a detection beyond them whose measured
centre lies within ``gate_m`` plus its reach (``_reach``: ``young_max_speed_mps`` x dt,
then ``young_gate_sigmas`` standard deviations of its velocity x dt) along one of its axes
and within ``gate_margin_m`` across it, with its extents within ``young_shape_tol_m``, at
the cost of a pair sharing no return with the box (any pair within the gates wins).

Motion needs evidence: the measured centres of the last ``motion_window_s`` are fitted with
straight lines, over the whole window and over each half (the fits' scatter at least the
motion noise and the ends' sampling variance). A track is moving when both halves move the
same way, the fitted speed exceeds ``moving_speed_mps`` by ``motion_t_min`` standard errors,
the filter speed exceeds it too and is ``motion_filter_sigmas`` of its own standard
deviations clear of zero, and the track has ``min_hits_moving`` detections; ``velocity``
is reported only for moving tracks ((0, 0) otherwise, the filter estimate is
``raw_velocity``).

Headings are stable: a detection's yaw (known modulo 90 deg) is turned by the multiple of
90 deg closest to the track's heading and then smoothed. Once a track moves, its length axis
is the one nearest its velocity (a car first seen from behind gets its axes swapped) and
its heading points along the velocity. ``is_moving`` switches off below
``static_speed_mps`` (hysteresis against noise). A track that misses scans for
longer than ``max_missed_s`` is dropped, one with fewer than ``min_hits_confirmed``
detections at its first miss. Objects longer than ``max_length_m`` (walls, road
boundaries) are structure: their box is the latest detection and their velocity is zero,
because the part of a wall in view slides along with the ego.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..geometry import FloatArray, OrientedBox, readonly
from . import _track_kernels as _tk
from .detect import Detection

__all__ = ["Track", "Tracker", "TrackerParams"]

_HALF_PI = 0.5 * math.pi
_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True, slots=True)
class TrackerParams:
    """Tracker parameters (see the module docstring). ``gate_m`` is the largest distance
    between a track's predicted centre and a detection's measured centre for them to be
    associated; ``initial_speed_std_mps`` the prior std of a new track's velocity;
    ``heading_gain`` the weight of a new heading measurement in the smoothed heading."""

    gate_m: float = 1.5
    accel_std_mps2: float = 0.5
    measurement_std_m: float = 0.1
    initial_speed_std_mps: float = 3.0
    max_missed_s: float = 0.5
    moving_speed_mps: float = 0.5
    static_speed_mps: float = 0.25
    min_hits_moving: int = 5
    max_length_m: float = 7.0
    thin_m: float = 0.3
    full_side_tolerance_m: float = 0.3
    min_hits_confirmed: int = 3
    heading_gain: float = 0.3
    gate_margin_m: float = 0.3
    gate_heading_deg: float = 20.0
    motion_window_s: float = 1.0
    motion_min_span_s: float = 0.4
    motion_noise_m: float = 0.05
    motion_t_min: float = 4.0
    motion_filter_sigmas: float = 3.0
    hidden_depth_m: float = 1.7
    hidden_min_face_m: float = 2.5
    car_length_m: float = 4.0
    car_width_m: float = 1.7
    car_min_face_m: float = 1.0
    free_margin_m: float = 0.1
    young_max_speed_mps: float = 25.0
    young_gate_sigmas: float = 3.0
    young_shape_tol_m: float = 0.5
    young_min_face_m: float = 0.5

    def __post_init__(self) -> None:
        for name in (
            "gate_m",
            "accel_std_mps2",
            "measurement_std_m",
            "initial_speed_std_mps",
            "moving_speed_mps",
            "max_length_m",
            "thin_m",
            "full_side_tolerance_m",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be > 0")
        if not (math.isfinite(self.max_missed_s) and self.max_missed_s >= 0):
            raise ValueError("max_missed_s must be >= 0")
        if not (0 <= self.static_speed_mps <= self.moving_speed_mps):
            raise ValueError("need 0 <= static_speed_mps <= moving_speed_mps")
        if self.min_hits_confirmed < 1:
            raise ValueError("min_hits_confirmed must be >= 1")
        if self.min_hits_moving < 1:
            raise ValueError("min_hits_moving must be >= 1")
        if not (0 < self.heading_gain <= 1):
            raise ValueError("heading_gain must lie in (0, 1]")
        for name in ("gate_margin_m", "motion_noise_m", "motion_t_min", "motion_filter_sigmas",
                     "hidden_depth_m",
                     "hidden_min_face_m", "car_length_m", "car_width_m", "car_min_face_m",
                     "free_margin_m", "young_max_speed_mps", "young_gate_sigmas",
                     "young_shape_tol_m", "young_min_face_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be >= 0")
        if not (0 < self.gate_heading_deg <= 45):
            raise ValueError("gate_heading_deg must lie in (0, 45]")
        if not (0 < self.motion_min_span_s <= self.motion_window_s):
            raise ValueError("need 0 < motion_min_span_s <= motion_window_s")


@dataclass(frozen=True, slots=True, eq=False)
class Track:
    """A tracked object at the time of the last update.

    ``box`` is the full-extent box (largest extent seen, heading smoothed), ``velocity``
    (vx, vy) in m/s and ``speed`` its norm; ``age_s`` the time since the track was created,
    ``hits`` the number of detections it absorbed, ``time_since_update_s`` how long it has
    been coasting (0 when seen in the latest scan); ``points`` the returns of its latest
    detection; ``is_structure`` marks objects longer than any vehicle (velocity 0).
    ``velocity`` is the filter's estimate once the motion test has confirmed the track as
    moving (``is_moving``) and (0, 0) otherwise; ``raw_velocity`` is the filter's estimate
    at all times. ``motion_confidence`` is the motion test's statistic divided by its
    threshold (>= 1 when the measured centres show consistent motion; module docstring).
    """

    id: int
    box: OrientedBox
    velocity: tuple[float, float]
    speed: float
    is_moving: bool
    age_s: float
    hits: int
    time_since_update_s: float
    points: FloatArray
    is_structure: bool = False
    raw_velocity: tuple[float, float] = (0.0, 0.0)
    motion_confidence: float = 0.0
    full_box: OrientedBox | None = None

    @property
    def age(self) -> float:
        """Alias of ``age_s`` (s)."""
        return self.age_s


@dataclass(slots=True)
class _State:
    """Mutable per-track filter state, private to the tracker."""

    id: int
    x: FloatArray  # (4,) x, y, vx, vy
    P: FloatArray  # (4, 4)
    length: float  # along yaw
    width: float
    yaw: float
    born_t: float
    last_t: float
    hits: int
    moving: bool
    structure: bool
    points: FloatArray
    hist_t: FloatArray  # (K,) times of the motion window
    hist_c: FloatArray  # (K, 3) measured centres of the motion window, sampling variance
    confidence: float = 0.0
    # per axis (u, v): whether both ends have ever been seen (the hidden depth's test)
    both_ends: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(2, dtype=bool))
    # which ends (u low, u high, v low, v high) the last detection showed (1.0: seen)
    ends_real: FloatArray = field(default_factory=lambda: np.zeros(4))
    # per axis (u, v): the end the position is measured from (0 low, 1 high, -1 none)
    anchor: FloatArray = field(default_factory=lambda: np.full(2, -1.0))
    # per axis (u, v): whether one detection ever showed both ends (the full box's test)
    seen_both: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(2, dtype=bool))
    # the full box (Track.full_box): centre offset along u and v from the box's, extents
    full: tuple[float, float, float, float] | None = None


def _wrap(a: float) -> float:
    """``geometry.wrap_angle`` of one float (the same float operations, without numpy)."""
    return (a + math.pi) % _TWO_PI - math.pi


class Tracker:
    """Multi-object tracker; call :meth:`update` once per scan with non-decreasing times."""

    def __init__(self, params: TrackerParams | None = None) -> None:
        self.params = params if params is not None else TrackerParams()
        self._states: list[_State] = []
        self._next_id = 1
        self._t: float | None = None
        self._transition_cache: tuple[float, FloatArray, FloatArray] | None = None

    @property
    def tracks(self) -> tuple[Track, ...]:
        """The live tracks as of the last update."""
        t = self._t if self._t is not None else 0.0
        return tuple(self._export(s, t) for s in self._states)

    def update(self, detections: Sequence[Detection], t: float) -> tuple[Track, ...]:
        """Predict every track to time ``t`` (s), associate the detections (one-to-one,
        minimal total distance within the gate), update, create tracks for unmatched
        detections, drop stale tracks; returns all live tracks (coasting ones included)."""
        prm = self.params
        if not math.isfinite(t):
            raise ValueError("t must be finite")
        if self._t is not None and t < self._t - 1e-12:
            raise ValueError("tracker times must not decrease")
        dt = 0.0 if self._t is None else max(0.0, t - self._t)
        self._t = t
        if dt > 0 and self._states:
            F, Q = self._transition(dt)
            for s in self._states:
                s.x, s.P = _tk.predict(s.x, s.P, F, Q)
        dets = list(detections)
        matched = np.zeros(len(dets), dtype=bool)
        if self._states and dets:
            # One compiled call for the gates, measurements and costs of every pair
            # (perception/_track_kernels.py).
            big = 1e9
            table = np.empty((len(self._states), _tk.T_SIZE))
            for i, s in enumerate(self._states):
                table[i, :_tk.T_ANCHOR] = (s.x[0], s.x[1], s.length, s.width, s.yaw,
                                           float(s.structure), float(s.hits))
                table[i, _tk.T_ANCHOR:_tk.T_REACH] = s.anchor
                table[i, _tk.T_REACH] = self._reach(s, t - s.last_t)
            det_table, pts, pstart, edges, estart = _detection_tables(dets)
            cost, meas = _tk.associate(
                table, det_table, pts, pstart, edges, estart, prm.gate_m, prm.gate_margin_m,
                math.cos(2.0 * math.radians(prm.gate_heading_deg)),
                float(prm.min_hits_confirmed), prm.thin_m, prm.full_side_tolerance_m,
                prm.measurement_std_m, big, prm.young_shape_tol_m)
            from scipy.optimize import linear_sum_assignment

            rows, cols = linear_sum_assignment(cost)
            for i, j in zip(rows.tolist(), cols.tolist(), strict=True):
                if cost[i, j] >= big:
                    continue
                self._correct(self._states[i], dets[j], meas[i, j], t)
                matched[j] = True
        for k, det in enumerate(dets):
            if not matched[k]:
                self._states.append(self._new_state(det, t))
        # A track that has not been confirmed (one stray return, a grazing face) is dropped
        # at its first miss instead of coasting with whatever velocity it picked up.
        self._states = [
            s
            for s in self._states
            if t - s.last_t <= prm.max_missed_s + 1e-9
            and (s.last_t == t or s.hits >= prm.min_hits_confirmed)
        ]
        return tuple(self._export(s, t) for s in self._states)

    def _reach(self, s: _State, dt: float) -> float:
        """How far (m) beyond the gates a young track (fewer than ``min_hits_confirmed``
        detections, not structure) may find its object ``dt`` after its last update: a
        track seen once knows nothing of its velocity (its prior is 0), so up to
        ``young_max_speed_mps`` x dt; after that ``young_gate_sigmas`` standard deviations
        of its velocity estimate (the larger axis of the covariance) x dt, at most that."""
        prm = self.params
        if (s.structure or s.moving or s.hits >= prm.min_hits_confirmed or dt <= 0.0
                or max(s.length, s.width) < prm.young_min_face_m):
            return 0.0
        if s.hits <= 1:
            return prm.young_max_speed_mps * dt
        a, b, d = float(s.P[2, 2]), float(s.P[2, 3]), float(s.P[3, 3])
        big = 0.5 * (a + d) + math.sqrt(0.25 * (a - d) ** 2 + b * b)
        return min(prm.young_max_speed_mps, prm.young_gate_sigmas * math.sqrt(big)) * dt

    # -- filter -----------------------------------------------------------------------------

    def _transition(self, dt: float) -> tuple[FloatArray, FloatArray]:
        """The constant-velocity transition F and its white-acceleration noise Q over ``dt``
        (the same for every track of one update: built once)."""
        cached = self._transition_cache
        if cached is not None and cached[0] == dt:
            return cached[1], cached[2]
        F = np.eye(4)
        F[0, 2] = F[1, 3] = dt
        q = self.params.accel_std_mps2**2
        # White-acceleration noise of the constant-velocity model, per axis.
        q11, q12, q22 = q * dt**4 / 4, q * dt**3 / 2, q * dt**2
        Q = np.array(
            [[q11, 0, q12, 0], [0, q11, 0, q12], [q12, 0, q22, 0], [0, q12, 0, q22]], dtype=float
        )
        self._transition_cache = (dt, F, Q)
        return F, Q

    def _correct(self, s: _State, det: Detection, m: FloatArray, t: float) -> None:
        """Update a track with its detection, measured in its axes (``m``, a row of
        ``_track_kernels.associate``)."""
        prm = self.params
        if m[_tk.M_EXTENT] > prm.max_length_m or s.structure:
            s.structure = True
            self._adopt(s, det, t)
            return
        o = det.origin
        # The Kalman update per measured axis, the box grown over the returns and by the
        # hidden depth, the motion window (a compiled loop: perception/_track_kernels.py).
        s.length, s.width, s.hist_t, s.hist_c, stat = _tk.correct(
            s.x, s.P, m, prm.measurement_std_m**2, prm.measurement_std_m, prm.hidden_depth_m,
            prm.hidden_min_face_m, o is not None, o[0] if o is not None else 0.0,
            o[1] if o is not None else 0.0, s.both_ends, s.hist_t, s.hist_c, t,
            prm.motion_window_s, prm.motion_min_span_s, prm.moving_speed_mps,
            prm.motion_noise_m)
        s.ends_real = m[_tk.M_ENDS:_tk.M_ENDS + 4]
        s.anchor = m[_tk.M_ANCHOR:_tk.M_ANCHOR + 2]
        s.yaw = _wrap(s.yaw + prm.heading_gain * _wrap(float(m[_tk.M_YAW]) - s.yaw))
        s.last_t = t
        s.hits += 1
        s.points = det.points
        s.confidence = self._confidence(stat, s)
        s.seen_both |= m[_tk.M_BOTH:_tk.M_BOTH + 2] != 0.0
        free = det.free_space
        if free is not None and prm.car_length_m > 0:
            s.full = _tk.full_extent(
                float(s.x[0]), float(s.x[1]), s.yaw, s.length, s.width, s.seen_both,
                s.ends_real, free.origin[0], free.origin[1], free.ranges, free.bearing0,
                free.resolution, prm.car_length_m, prm.car_width_m, prm.hidden_min_face_m,
                prm.car_min_face_m, prm.free_margin_m)
        else:
            s.full = None
        self._classify(s)

    def _confidence(self, stat: float, s: _State) -> float:
        """The motion test's statistic over its threshold (module docstring; the fits are
        compiled: ``_kernels.motion_statistic``): moving needs the same motion in both halves
        of the window (a parked car's centre jumps once when a new face shows, it does not
        drift) and a fitted speed above ``moving_speed_mps`` that is ``motion_t_min``
        standard errors clear of zero (0 when a condition fails or the window is short);
        and the filter's own speed ``motion_filter_sigmas`` of its standard deviations
        (along the velocity, from the covariance) clear of zero. The smaller of the two
        ratios."""
        if stat <= 0.0:
            return 0.0
        prm = self.params
        t_min = prm.motion_t_min
        window = stat / t_min if t_min > 0 else math.inf
        vx, vy = float(s.x[2]), float(s.x[3])
        speed = math.hypot(vx, vy)
        if prm.motion_filter_sigmas <= 0 or speed <= 0.0:
            return window if prm.motion_filter_sigmas <= 0 else 0.0
        ux, uy = vx / speed, vy / speed
        var = (ux * (s.P[2, 2] * ux + s.P[2, 3] * uy) + uy * (s.P[3, 2] * ux + s.P[3, 3] * uy))
        filt = speed / (prm.motion_filter_sigmas * math.sqrt(max(var, 1e-18)))
        return min(window, filt)

    def _classify(self, s: _State) -> None:
        prm = self.params
        speed = math.hypot(s.x[2], s.x[3])
        if s.moving:
            s.moving = speed > prm.static_speed_mps
        else:
            s.moving = (
                speed > prm.moving_speed_mps
                and s.hits >= prm.min_hits_moving
                and s.confidence >= 1.0
            )
        if s.moving:
            heading = math.atan2(s.x[3], s.x[2])
            off = abs(_wrap(heading - s.yaw))
            if 0.25 * math.pi < off < 0.75 * math.pi:
                # The length axis of a vehicle is the one it moves along.
                s.length, s.width = s.width, s.length
                s.yaw = _wrap(s.yaw + _HALF_PI)
                s.seen_both = s.seen_both[::-1].copy()
                # the new u is the old v, the new v the old -u (its low end the old high)
                au, av = s.anchor
                s.anchor = np.array([av, 1.0 - au if au >= 0 else -1.0])
                eu_lo, eu_hi, ev_lo, ev_hi = s.ends_real
                s.ends_real = np.array([ev_lo, ev_hi, eu_hi, eu_lo])
                if s.full is not None:  # the new u is the old v, the new v the old -u
                    du, dv, fu, fv = s.full
                    s.full = (dv, -du, fv, fu)
            if abs(_wrap(heading - s.yaw)) > _HALF_PI:
                # Point the heading along the motion (a box is symmetric under a half turn).
                s.yaw = _wrap(s.yaw + math.pi)
                s.anchor = np.where(s.anchor >= 0, 1.0 - s.anchor, -1.0)
                s.ends_real = s.ends_real[[1, 0, 3, 2]].copy()
                if s.full is not None:
                    du, dv, fu, fv = s.full
                    s.full = (-du, -dv, fu, fv)

    def _adopt(self, s: _State, det: Detection, t: float) -> None:
        """Structure: the latest detection, standing still."""
        b = det.box
        s.x = np.array([b.center[0], b.center[1], 0.0, 0.0])
        s.P = np.diag([self.params.measurement_std_m**2] * 2 + [1e-6, 1e-6])
        s.length, s.width, s.yaw = b.length, b.width, b.yaw
        s.last_t = t
        s.hits += 1
        s.points = det.points
        s.moving = False

    def _new_state(self, det: Detection, t: float) -> _State:
        prm = self.params
        b = det.box
        s = _State(
            id=self._next_id,
            x=np.array([b.center[0], b.center[1], 0.0, 0.0]),
            P=np.diag([prm.measurement_std_m**2] * 2 + [prm.initial_speed_std_mps**2] * 2),
            length=b.length,
            width=b.width,
            yaw=b.yaw,
            born_t=t,
            last_t=t,
            hits=1,
            moving=False,
            structure=b.length > prm.max_length_m,
            points=det.points,
            hist_t=np.array([t], dtype=float),
            hist_c=np.array([[b.center[0], b.center[1], 0.0]], dtype=float),
        )
        if s.structure:
            s.P[2:, 2:] = np.diag([1e-6, 1e-6])
        elif det.origin is not None and det.points.shape[0] > 0:
            # The anchors (module docstring) are the ends this first detection shows, so
            # that the next one is already a measurement of position.
            row = np.empty(_tk.M_SIZE)
            d_table, pts, _, edges, _ = _detection_tables([det])
            _tk.measure(float(s.x[0]), float(s.x[1]), s.length, s.width, s.yaw, s.anchor,
                        d_table[0], pts, edges, prm.thin_m, prm.full_side_tolerance_m,
                        prm.measurement_std_m, row)
            s.anchor = row[_tk.M_ANCHOR:_tk.M_ANCHOR + 2].copy()
            s.ends_real = row[_tk.M_ENDS:_tk.M_ENDS + 4].copy()
            # The box's anchored sides on the ends (the fitted box may be wider than its
            # returns: ``min_extent_m`` widens it to both sides).
            c, sn = math.cos(s.yaw), math.sin(s.yaw)
            for a, (ax, ay) in enumerate(((c, sn), (-sn, c))):
                target = row[_tk.M_TARGET + 2 * a]
                if not math.isnan(target):
                    f = target - (ax * s.x[0] + ay * s.x[1])
                    s.x[0] += f * ax
                    s.x[1] += f * ay
                    s.hist_c[0, :2] += (f * ax, f * ay)
                    if a == 0:
                        s.length = float(row[_tk.M_TARGET + 1])
                    else:
                        s.width = float(row[_tk.M_TARGET + 3])
        self._next_id += 1
        return s

    def _export(self, s: _State, t: float) -> Track:
        raw = (0.0, 0.0) if s.structure else (float(s.x[2]), float(s.x[3]))
        vx, vy = raw if s.moving else (0.0, 0.0)
        box = OrientedBox((float(s.x[0]), float(s.x[1])), s.length, s.width, s.yaw)
        full = box
        if s.full is not None and not s.structure:
            du, dv, fu, fv = s.full
            if du != 0.0 or dv != 0.0 or fu != s.length or fv != s.width:
                c, sn = math.cos(s.yaw), math.sin(s.yaw)
                full = OrientedBox((float(s.x[0]) + du * c - dv * sn,
                                    float(s.x[1]) + du * sn + dv * c), fu, fv, s.yaw)
        return Track(
            id=s.id,
            box=box,
            velocity=(vx, vy),
            speed=math.hypot(vx, vy),
            is_moving=s.moving,
            age_s=t - s.born_t,
            hits=s.hits,
            time_since_update_s=t - s.last_t,
            points=s.points if not s.points.flags.writeable else readonly(s.points),
            is_structure=s.structure,
            raw_velocity=raw,
            motion_confidence=s.confidence,
            full_box=full,
        )


def _detection_tables(dets: Sequence[Detection]) -> tuple[FloatArray, FloatArray, NDArray[
        np.int64], FloatArray, NDArray[np.int64]]:
    """The detections as the arrays of ``_track_kernels.associate``: one row per detection
    (columns ``D_*``), all returns and all silhouette edges concatenated, with the index of
    each detection's first one."""
    n = len(dets)
    table = np.zeros((n, _tk.D_SIZE))
    counts = np.empty(n, dtype=np.int64)
    e_counts = np.empty(n, dtype=np.int64)
    for j, det in enumerate(dets):
        b, o = det.box, det.origin
        table[j, :5] = (b.center[0], b.center[1], b.length, b.width, b.yaw)
        if o is not None:
            table[j, 5:] = (1.0, o[0], o[1])
        counts[j] = det.points.shape[0]
        e_counts[j] = det.edge_points.shape[0]
    pstart = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(counts, out=pstart[1:])
    estart = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(e_counts, out=estart[1:])
    pts = np.concatenate([np.asarray(d.points, dtype=float).reshape(-1, 2) for d in dets])
    edges = (np.concatenate([np.asarray(d.edge_points, dtype=float).reshape(-1, 2)
                             for d in dets]) if estart[-1] else np.zeros((0, 2)))
    return table, pts, pstart, edges, estart
