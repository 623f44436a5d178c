"""The closed loop of the paper's Fig. 1, one step of ``dt_s`` at a time.

Every step: the ego senses (LiDAR against the ground truth), clusters, fits L-shape boxes and
tracks them; at the planning rate it checks for danger (detected points inside the swept
footprint of the path ahead), selects start and goal (Fig. 4) and replans with the Hybrid A*
when needed; it plans its speed (section 2.4) and steers (PID + Stanley, section 2.5). Then the
traffic decides by B-ORCA (section 3.1), every agent integrates, and collisions are checked
against the ground truth. The ego knows only its sensor's view, plus the road in
semistructured scenes; the traffic knows everything.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from ..control import DrivingPath, PathTracker, TrackPath, VelocityParams
from ..control import TrackerParams as ControlParams
from ..geometry import (
    FloatArray,
    Pose,
    convex_polygons_intersect,
    polygon_distance,
    wrap_angle,
)
from ..perception import DetectionParams, Track, Tracker, TrackerParams, detect
from ..planning import PlannerParams, PlanningProblem, PlanResult
from ..planning import warm_up as warm_up_planner
from ..scenario.model import GoalRegion, Scenario
from ..sensing import LidarParams, scan
from ..traffic import (
    EgoObservation,
    TrafficModel,
    TrafficParams,
    YieldParams,
    model_from_scenario,
)
from ..vehicle import VehicleLimits, VehicleState, step
from . import _kernels
from ._kernels import warm_up as warm_up_loop
from .behaviour import (
    Behaviour,
    BehaviourParams,
    BehaviourState,
    LaneView,
    Observation,
    PlanOutcome,
    ReplanReason,
    StopReason,
    Transition,
    after_control,
    after_plan,
    behave,
    is_stopped,
    preferred_speed,
    standing_for,
)
from .danger import (
    DangerParams,
    approached,
    arc_contact,
    assess,
    contact_ahead,
    first_contact_s,
    moving_returns,
    sample_polylines,
    stopping_speed,
    swept_mask,
)
from .junction import JunctionGate, JunctionParams, approach_speed, hold_accel
from .ladder import LadderParams, LadderResult, MarginLadder, PlanBudget, spent
from .lane import LaneParams, give_way_goals, lane_view, plan_give_way, standing_close
from .recording import Frame as StepFrame
from .recording import PlanFrame, Recorder, TrackView, track_view
from .replay import REACTIVE, Body, ReactiveReplay, RecordedPath, ReplayParams, interp_trajectory
from .result import AgentTrack, Frame, Outcome, PlanRecord, SimResult, direction_changes
from .world import World

_WARMED = False  # the planner's and the loop's kernels are loaded (ClosedLoop, once)
_DRIVEN = False  # warm_up drove its scenes (once per process)
WARM_UP_DRIVE_S = 2.0  # how long warm_up drives each environment's first generated scene


def _load_kernels() -> None:
    global _WARMED
    if not _WARMED:
        warm_up_planner()
        warm_up_loop()
        _WARMED = True


def warm_up() -> None:
    """Load every compiled kernel a drive uses (numba's disk cache; compiled on the very first
    run), once per process, for callers that time whole drives (a campaign's per-task time
    limit): the planner's and the loop step's, as the first ClosedLoop of a process does, and
    those that load on a drive's first steps (the perception's, the tracker's, B-ORCA's),
    with the argument types the loop passes, by driving the first generated scene of each
    environment for :data:`WARM_UP_DRIVE_S`. Changes no later drive."""
    global _DRIVEN
    _load_kernels()
    if _DRIVEN:
        return
    from ..scenario.generate import generate_scenario

    for environment in ("unstructured", "semistructured"):
        scenario = generate_scenario(environment, 0, 0)
        simulate(replace(scenario, duration_s=WARM_UP_DRIVE_S), seed=0)
    _DRIVEN = True


def _check(obj: object, positive: tuple[str, ...] = (), non_negative: tuple[str, ...] = ()
           ) -> None:
    for name in positive:
        if not getattr(obj, name) > 0:
            raise ValueError(f"{name}: must be > 0, got {getattr(obj, name)!r}")
    for name in non_negative:
        if not getattr(obj, name) >= 0:
            raise ValueError(f"{name}: must be >= 0, got {getattr(obj, name)!r}")


@dataclass(frozen=True)
class TimingParams:
    """``plan_period_s``: how often the ego checks whether it must replan (5 Hz);
    ``plan_time_limit_s``: wall-clock budget of one plan (the paper's real time is 1 s);
    ``sensor_period_s``: one LiDAR sweep per period (a 10 Hz spinning LiDAR)."""

    plan_period_s: float = 0.2
    plan_time_limit_s: float = 0.8
    sensor_period_s: float = 0.1

    def __post_init__(self) -> None:
        _check(self, positive=("plan_period_s", "plan_time_limit_s", "sensor_period_s"))


@dataclass(frozen=True)
class PredictionParams:
    """Start/goal selection and the obstacles given to the planner (docs/closed_loop.md)."""

    prediction_horizon_s: float = 4.0  # moving tracks are swept this far ahead for planning
    max_prediction_horizon_s: float = 10.0  # the longest sweep (semistructured detours)
    semistructured_offset_m: float = 6.0  # d_s = d_g of Fig. 4: room for a lane change
    max_detour_ratio: float = 2.0  # a replan around traffic may be at most this much longer
    # A forward plan longer than max_detour_ratio x the straight distance + 3 m (a loop, e.g.
    # round a box to come at the goal from the other side) is weighed against a plan with
    # reverse allowed; that one is taken when its length plus cusp_cost_m per change of
    # direction is shorter (unstructured-s524287-0073: 25.6 m round three boxes against
    # 3.7 m with one cusp, and the drive timed out).
    cusp_cost_m: float = 3.0

    def __post_init__(self) -> None:
        _check(self, positive=("prediction_horizon_s", "semistructured_offset_m",
                               "max_detour_ratio"), non_negative=("cusp_cost_m",))
        if not self.max_prediction_horizon_s >= self.prediction_horizon_s:
            raise ValueError("max_prediction_horizon_s: must be >= prediction_horizon_s")


@dataclass(frozen=True)
class PerceptionUseParams:
    """How the loop uses what perception gives: ``road_filter_m``, returns this close to a
    known road boundary are the road. Whether a track moves is the tracker's own motion test
    (``Track.is_moving``, docs/perception.md)."""

    road_filter_m: float = 0.2

    def __post_init__(self) -> None:
        _check(self, non_negative=("road_filter_m",))


@dataclass(frozen=True)
class EndParams:
    """When a drive ends: the goal tolerances, and what counts as standing still. Reached:
    within the planner's R_Acc of the goal (written once, in PlannerParams), and within twice
    its theta_Acc in heading (tracking adds heading error to the plan's)."""

    goal_tolerance_m: float = PlannerParams().goal_tolerance_m
    goal_tolerance_deg: float = 2.0 * PlannerParams().goal_tolerance_deg
    stop_speed_mps: float = 0.05

    def __post_init__(self) -> None:
        _check(self, positive=("goal_tolerance_m", "goal_tolerance_deg", "stop_speed_mps"))


@dataclass(frozen=True)
class SimParams:
    """Settings of the closed loop, grouped by concern (the paper leaves them open;
    docs/closed_loop.md). Obstacle returns within the velocity planner's ``track_margin_m``
    of a moving track's box belong to that track, for the danger check as for the speed."""

    timing: TimingParams = field(default_factory=TimingParams)
    danger: DangerParams = field(default_factory=DangerParams)
    behaviour: BehaviourParams = field(default_factory=BehaviourParams)
    ladder: LadderParams = field(default_factory=LadderParams)
    prediction: PredictionParams = field(default_factory=PredictionParams)
    perception: PerceptionUseParams = field(default_factory=PerceptionUseParams)
    end: EndParams = field(default_factory=EndParams)
    lane: LaneParams = field(default_factory=LaneParams)  # the other lane (sim/lane.py)
    replay: ReplayParams = field(default_factory=ReplayParams)  # reactive replay (sim/replay.py)
    junction: JunctionParams = field(default_factory=JunctionParams)  # sim/junction.py
    arrival_tolerance_m: float = 0.6  # a traffic vehicle this close to its path's end leaves
    record_frames: bool = True

    def __post_init__(self) -> None:
        _check(self, positive=("arrival_tolerance_m",))
        if not self.ladder.fallback_margin_m >= self.danger.block_margin_m:
            # a path planned out with the fallback margin would be blocked at once
            raise ValueError("ladder.fallback_margin_m: must be >= danger.block_margin_m")


def _densify(points: FloatArray, step_m: float) -> FloatArray:
    """A polyline of waypoints as (M, 3) poses every ``step_m`` metres (yaw of each segment)."""
    out = []
    for a, b in itertools.pairwise(points):
        d = float(np.hypot(*(b - a)))
        n = max(1, math.ceil(d / step_m))
        yaw = math.atan2(b[1] - a[1], b[0] - a[0])
        for i in range(n):
            p = a + (b - a) * (i / n)
            out.append((p[0], p[1], yaw))
    last = points[-1] - points[-2]
    out.append((points[-1, 0], points[-1, 1], math.atan2(last[1], last[0])))
    return np.asarray(out, dtype=float)


def reference_to_goal(waypoints: FloatArray, goal: Pose, step_m: float) -> FloatArray:
    """The reference path as (M, 3) poses every ``step_m``, ending at the goal: at the goal
    pose, or at its position only when the goal faces back along the path (the ego then plans
    a manoeuvre into it at the end, reason ``goal``). Poses the goal does not lie ahead of are
    dropped, so a goal short of the last waypoint (or beside it) ends the path where it is
    instead of making it turn back on itself (which the tracker refuses)."""
    poses = _densify(waypoints, step_m)
    ahead = ((goal.x - poses[:, 0]) * np.cos(poses[:, 2])
             + (goal.y - poses[:, 1]) * np.sin(poses[:, 2]))
    keep = np.nonzero(ahead > 1e-3)[0]
    # the poses up to the last one behind the goal (the path may pass it and come back)
    kept = poses[: keep[-1] + 1] if len(keep) else poses[:1]
    chord = math.atan2(goal.y - kept[-1, 1], goal.x - kept[-1, 0])
    if math.hypot(goal.y - kept[-1, 1], goal.x - kept[-1, 0]) < 1e-6:
        chord = float(kept[-1, 2])
    if math.cos(chord - kept[-1, 2]) <= 0.0:
        # the goal lies behind the path's very start: a straight reference towards it
        kept = np.array([[kept[0, 0], kept[0, 1], chord]])
    end_yaw = goal.yaw if math.cos(goal.yaw - chord) > 0.0 else chord
    return np.concatenate([kept, [[goal.x, goal.y, end_yaw]]], axis=0)


def _swept_box(corners: FloatArray, velocity: tuple[float, float], horizon_s: float) -> FloatArray:
    """Convex hull of a box and the same box moved by ``velocity * horizon_s``."""
    from scipy.spatial import ConvexHull

    shift = np.asarray(velocity, dtype=float) * horizon_s
    pts = np.concatenate([corners, corners + shift], axis=0)
    try:
        hull = ConvexHull(pts)
    except Exception:  # degenerate (flat) boxes: keep the box itself
        return corners
    return np.asarray(pts[hull.vertices])


def simulate(scenario: Scenario, seed: int = 0, params: SimParams | None = None,
             planner_params: PlannerParams | None = None,
             recorder: Recorder | None = None) -> SimResult:
    """Run the closed loop on ``scenario`` until the goal, a collision, a standstill with no
    way left (``stopped``) or ``duration_s`` (``timeout``). Deterministic for (scenario, seed),
    wall times aside. ``recorder`` (e.g. :class:`~hybrid_planner.sim.recording.Recording`)
    is handed every step and every plan (sim/recording.py); it does not change the drive."""
    return ClosedLoop(scenario, seed, params, planner_params, recorder).run()


class _Following:
    """The path the ego follows, and where it is on it (``s`` arc length, ``lateral`` error).
    A forward path is one TrackPath (projected with a hint, as always); a path with reverse
    segments (cusps) is a DrivingPath, located on the segment the tracker drives."""

    def __init__(self, poses: FloatArray, directions: FloatArray | None = None) -> None:
        self.poses = poses = np.asarray(poses, dtype=float)
        steps = np.hypot(*np.diff(poses[:, :2], axis=0).T)
        self.s_values = np.concatenate([[0.0], np.cumsum(steps)])
        self.reverse = directions is not None and bool(np.any(directions[1:] < 0))
        self.path: TrackPath | None = None
        if self.reverse:
            self.driving = DrivingPath(poses, directions)
            # a cusp's arc length: the manoeuvre is over past the last one
            self.last_cusp_s = self.driving.cusp_s[-1] if self.driving.cusp_s else 0.0
        else:
            self.path = TrackPath(poses)
            self.s_values = np.asarray(self.path.s)  # (the same, duplicates dropped)
            self.poses = poses[np.concatenate([[True], steps > 1e-9])] \
                if len(self.s_values) != len(poses) else poses
            self.driving = DrivingPath.forward(self.path)
            self.last_cusp_s = 0.0
        self.length = self.driving.length
        self.s = 0.0
        self.lateral = 0.0

    @property
    def follow_path(self) -> TrackPath | DrivingPath:
        """What the tracker follows."""
        return self.path if self.path is not None else self.driving

    def locate(self, x: float, y: float, segment: int, hint: bool = True) -> None:
        if self.path is not None:
            proj = self.path.project(x, y, hint=self.s) if hint else self.path.project(x, y)
            self.s, self.lateral = proj.s, proj.lateral
            return
        seg = self.driving.segments[min(segment, len(self.driving.segments) - 1)]
        proj = seg.path.project(x, y)
        self.s, self.lateral = seg.start_s + proj.s, proj.lateral


class ClosedLoop:
    """One run of the closed loop. ``run()`` steps it to its end; each step is
    :meth:`sense` and :meth:`perceive` (at the sensor rate), :meth:`behave` (the danger check,
    the behaviour layer of ``sim/behaviour.py`` and its plans, at the planning rate),
    :meth:`control`, :meth:`integrate` (traffic and ego) and :meth:`judge` (ground truth)."""

    def __init__(self, scenario: Scenario, seed: int = 0, params: SimParams | None = None,
                 planner_params: PlannerParams | None = None,
                 recorder: Recorder | None = None) -> None:
        if int(seed) != seed or seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        p = self.p = params or SimParams()
        self.recorder = recorder  # sim/recording.py: sees every step and plan, changes nothing
        self.dets: tuple[FloatArray, ...] = ()  # corners of the last sweep's boxes
        self.track_views: tuple[TrackView, ...] = ()
        self.scenario, self.seed = scenario, int(seed)
        # A once-per-process load of compiled kernels: neither wall nor plan time (the
        # planner's is a tiny plan each way, ~5-10 ms, once per process, not per drive).
        _load_kernels()
        self.wall0 = time.perf_counter()
        self.dt = dt = scenario.dt_s
        self.n_steps = math.floor(scenario.duration_s / dt + 1e-9)
        ss = np.random.SeedSequence([self.seed, int(scenario.uncertainty.seed)])
        self.rng_sensor, self.rng_ego, _rng_traffic = (np.random.default_rng(s)
                                                       for s in ss.spawn(3))

        self.world = World(scenario)
        self.ego_geom = ego_geom = scenario.ego.vehicle
        self.limits = VehicleLimits(
            max_reverse_speed_mps=VelocityParams().max_reverse_speed_mps)
        # the ego's own: with the scenario's steering rate (None, the default: instant), and
        # as fast as its desired speed when that is above the 10 m/s default (a converted
        # road scene; the velocity planner never asks for more than the desired speed)
        self.ego_limits = replace(
            self.limits, max_steer_rate_deg_s=scenario.ego.max_steer_rate_deg_s,
            max_speed_mps=max(self.limits.max_speed_mps, scenario.ego.desired_speed))
        self.noise = scenario.uncertainty.model_noise
        self.lidar = LidarParams.from_spec(scenario.sensor)
        self.det_params = DetectionParams.for_sensor(
            self.lidar.resolution_deg, self.lidar.noise_std_m, dropout=self.lidar.dropout,
            range_m=self.lidar.range_m)
        self.tracker = Tracker(TrackerParams())
        base = planner_params or PlannerParams.from_overrides(scenario.planner_overrides)
        if not p.danger.block_margin_m < base.safety_margin_m:
            raise ValueError(f"danger.block_margin_m ({p.danger.block_margin_m}) must be < the "
                             f"planner's safety_margin_m ({base.safety_margin_m})")
        # The closed loop drives forward only, and keeps every plan inside the paper's 1 s
        # bound (the search checks its deadline between expansions, so leave it some slack).
        self.ladder = MarginLadder(base.replace(
            reverse=False, time_limit_s=min(base.time_limit_s, p.timing.plan_time_limit_s)),
            p.ladder)
        self.semi = scenario.environment == "semistructured" and scenario.road is not None
        self.boundaries = scenario.road_boundaries if self.semi else ()
        # the own lane: half its width either side of the reference path (sim/lane.py)
        self.half_lane = (0.5 * scenario.road.lane_width if self.semi and p.lane.enabled
                          and scenario.road is not None else None)
        self.goal = goal = scenario.ego.goal
        # The known map, as points: road boundaries (semistructured) and the scenario bounds.
        x0, y0, x1, y1 = scenario.bounds
        frame = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]], dtype=float)
        self.map_pts = sample_polylines([*self.boundaries, frame], p.danger.map_step_m)
        self._near_map: tuple[VehicleState | None, FloatArray] = (None, self.map_pts)
        self._ahead: tuple[object, float, FloatArray, FloatArray] = (None, math.nan,
                                                                   self.map_pts, self.map_pts)
        # how far along its path the ego's sensor sees from the rear axle's point of view
        self.sensor_reach_m = (scenario.sensor.range_m + self.lidar.mount_x_m
                               - (ego_geom.length - ego_geom.rear_overhang))

        ref_poses = reference_to_goal(np.asarray(scenario.ego.path), goal, p.danger.path_step_m)
        self.reference = TrackPath(ref_poses)
        self.follow = _Following(ref_poses)
        self.paths: list[FloatArray] = [ref_poses]
        # whether the ego still follows the scenario's reference (checked against the known
        # map by the converter), not yet a planned path: the last guard then follows the arc of
        # the steering for the map (control())
        self.on_reference = True
        # where the route crosses other lanes (a converted junction): GO/STOP at each
        # passage's stop line (sim/junction.py), on the reference's arc length
        self.junction = JunctionGate.of(ref_poses, scenario.ego.crossings, ego_geom,
                                        scenario.sensor.range_m, p.junction) \
            if scenario.ego.crossings and p.junction.enabled else None
        self.junction_stop = math.inf
        self.s_ref = self.reference.project(scenario.ego.pose.x, scenario.ego.pose.y).s
        # The goal stop of a drive faster than the 10 m/s default takes no longer than the
        # default's from 10 m/s (62.5 m at 0.8 m/s^2), braking at most as the danger check
        # does: unchanged up to 10 m/s (a converted road scene at 23 m/s would otherwise
        # start braking for its goal 330 m ahead, in front of the recorded traffic).
        a0, v0 = VelocityParams().goal_decel_mps2, self.limits.max_speed_mps
        goal_decel = min(max(a0, a0 * (scenario.ego.desired_speed / v0) ** 2),
                         max(p.danger.braking_mps2, a0))
        # d_y of the velocity planner: half width + hard_margin_m, narrower than the danger
        # check's corridor and the planner's clearance R_coll, so that a detour that passes an
        # obstacle at R_coll does not make the ego stop for it.
        self.velocity_params = VelocityParams(
            preferred_speed_mps=scenario.ego.desired_speed,
            lateral_range_m=0.5 * ego_geom.width + p.danger.hard_margin_m,
            goal_decel_mps2=goal_decel)
        self.control_tracker = PathTracker(self.reference, ego_geom,
                                           ControlParams(velocity=self.velocity_params))
        self.state = BehaviourState()
        self.allow_reverse = False  # the behaviour layer allows reverse manoeuvres
        self.transitions: list[Transition] = []

        self.ego = VehicleState(scenario.ego.pose.x, scenario.ego.pose.y, scenario.ego.pose.yaw,
                                scenario.ego.speed)
        # Traffic: B-ORCA agents, and replayed recorded trajectories.
        self.scripted = {v.id: v for v in scenario.vehicles if v.trajectory is not None}
        # Optionally (off by default, docs/closed_loop.md) the traffic on a road gives way to
        # the ego where waiting lets it pass (the ego backing out of the traffic's lane).
        traffic_params = (TrafficParams(yielding=YieldParams(give_way_to_ego=True))
                          if self.half_lane is not None and p.lane.traffic_gives_way else None)
        self.traffic = (model_from_scenario(scenario, traffic_params)
                        if len(self.scripted) < len(scenario.vehicles) else None)
        self.states: dict[str, VehicleState] = {
            a.id: a.state for a in (self.traffic.agents if self.traffic is not None else ())}
        for vid, v in self.scripted.items():
            assert v.trajectory is not None
            x, y, yaw, sp = interp_trajectory(v.trajectory, 0.0)
            self.states[vid] = VehicleState(x, y, yaw, sp)
        self.geoms = {v.id: v.vehicle for v in scenario.vehicles}
        # replay: reactive, the recorded path at the IDM's pace (sim/replay.py); else recorded
        self.reactive = ReactiveReplay(
            {vid: (RecordedPath(v.trajectory), v.vehicle) for vid, v in self.scripted.items()
             if v.trajectory is not None}, p.replay) \
            if scenario.replay == REACTIVE and self.scripted else None
        if self.traffic is not None:
            # B-ORCA's compiled kernels load (or, on a cold cache, compile) on the first
            # decision: make it here, untimed, like the planner's warm_up (decide is pure)
            t_warm = time.perf_counter()
            self.traffic.decide(self.states, EgoObservation(self.ego, ego_geom), dt)
            self.wall0 += time.perf_counter() - t_warm
        self.order = [v.id for v in scenario.vehicles]

        e = self.ego
        self.rows: dict[str, list[list[float]]] = {"ego": [[0.0, e.x, e.y, e.yaw, e.speed]]}
        # A replayed vehicle may enter later (appear_s): absent, and without states, until then.
        self.appear = {v.id: v.appear_s for v in scenario.vehicles if v.appear_s > 0.0}
        for vid in self.order:
            st = self.states[vid]
            self.rows[vid] = [[0.0, st.x, st.y, st.yaw, st.speed]] if vid not in self.appear \
                else []
        self.frames: list[Frame] = []
        self.plans: list[PlanRecord] = []
        self.plan_times: list[float] = []
        # One real-time budget per plan call of the loop (behave's plan: every request,
        # rung and retry of it); its wall and CPU times, one entry per call
        self.budget: PlanBudget | None = None
        self.clock: Callable[[], float] = time.perf_counter  # (tests put a fake clock here)
        self.cpu_clock: Callable[[], float] = time.process_time
        self.call_times: list[float] = []
        self.last_ladder: LadderResult | None = None  # of the last planning request
        # (arc length up to which, margin): a start rung's plan keeps only this margin from
        # the map on its first thin_slow_m; the map checks keep to it there
        self.map_relief: tuple[float, float] | None = None
        self.call_cpu: list[float] = []
        self.traffic_contacts: list[dict[str, object]] = []
        self.touched_pairs: set[tuple[str, str]] = set()
        self.min_clear = math.inf
        self.max_lat = 0.0
        self.driven = 0.0
        self.outcome = Outcome.TIMEOUT
        self.stop_reason: StopReason | None = None
        self.collision: dict[str, object] | None = None
        self.standing_since: float | None = None
        self.plan_every = max(1, round(p.timing.plan_period_s / dt))
        self.sense_every = max(1, round(p.timing.sensor_period_s / dt))
        self.t = 0.0
        # A replayed (recorded) vehicle leaves the scene after its last recorded state, as
        # CommonRoad's obstacles do; its states end there too.
        self.ends = {vid: float(v.trajectory[-1, 0]) for vid, v in self.scripted.items()
                     if v.trajectory is not None and self.reactive is None}
        if self.reactive is not None:
            # a reactive vehicle leaves at the end of its recorded path, whenever it gets there
            for vid in self.scripted:
                if vid not in self.appear:
                    self.states[vid] = self.reactive.start(vid, 0.0)
        # A B-ORCA vehicle that has reached the end of its path leaves the scene too (as a
        # traffic simulator removes a vehicle at the end of its route), instead of standing.
        self.gone: set[str] = set()
        self.ever_moved: set[int] = set()  # tracks once confirmed moving (vehicles)
        self.pts: FloatArray = np.zeros((0, 2))
        self.static_pts: FloatArray = np.zeros((0, 2))  # returns of no moving track
        self.tracks: tuple[Track, ...] = ()
        self.follow.locate(e.x, e.y, 0, hint=False)

    # ---------------------------------------------------------------- helpers
    def present(self, vid: str, when: float) -> bool:
        return vid not in self.gone and (vid not in self.ends or when <= self.ends[vid] + 1e-9) \
            and when >= self.appear.get(vid, 0.0) - 1e-9

    def footprints(self) -> list[tuple[str, FloatArray]]:
        s = self.states
        return [(f"vehicle:{vid}", self.geoms[vid].corners(s[vid].x, s[vid].y, s[vid].yaw))
                for vid in self.order if self.present(vid, self.t)]

    def run_planner(self, start: Pose, goal_pose: Pose, obstacles: list[FloatArray],
                    points: FloatArray, reason: ReplanReason) -> LadderResult:
        """One planning request (the margin ladder) from ``start`` to ``goal_pose``."""
        problem = PlanningProblem(start=start, goal=goal_pose, vehicle=self.ego_geom,
                                  bounds=self.scenario.bounds, obstacles=tuple(obstacles),
                                  boundaries=tuple(self.boundaries), points=points)
        optional, standing = reason is ReplanReason.TRAFFIC, standing_for(self.state, self.t)
        budget = self.budget if self.budget is not None else self.new_budget()
        min_s = self.p.ladder.min_budget_s
        if not budget.allows(min_s):
            # the plan call's budget is spent: no request is started (none is recorded)
            return spent(self.ladder.base.safety_margin_m)
        # the start rung leaves out what lies within the fallback margin of the start as range
        # noise off what the ego stands beside: never a vehicle (unstructured-s980061-0035:
        # 0.001 m beside a B-ORCA car that had just stopped, a plan that left its returns
        # and box out turned the ego into it)
        fp = self.ego_geom.corners(start.x, start.y, start.yaw)
        vehicle_close = any(
            (tr.is_moving or tr.id in self.ever_moved)
            and polygon_distance(tr.box.corners(), fp) <= self.p.ladder.fallback_margin_m
            for tr in self.tracks)
        out = self.ladder.plan(problem, optional=optional, standing_s=standing,
                               reverse=self.allow_reverse, budget=budget,
                               start_rung=not vehicle_close)
        if out.result.found and not self.allow_reverse and not optional \
                and budget.allows(min_s) and self.detour(out.result.length_m, start, goal_pose):
            # a long loop forwards: a manoeuvre with reverse may be the shorter way (planned
            # in what is left of the same real-time budget)
            alt = self.ladder.plan(problem, standing_s=standing, reverse=True, budget=budget,
                                   start_rung=not vehicle_close)
            took = alt.result.found and self.manoeuvre_cost(alt.result) < out.result.length_m
            out = replace(alt if took else out, plan_time_s=out.plan_time_s + alt.plan_time_s)
        res = out.result
        self.last_ladder = out
        self.plan_times.append(out.plan_time_s)
        self.plans.append(PlanRecord(self.t, reason.value, res.status.name, out.plan_time_s,
                                     res.expanded_nodes, (start.x, start.y, start.yaw),
                                     (goal_pose.x, goal_pose.y, goal_pose.yaw),
                                     res.tree, res.closed, out.margin_m))
        if self.recorder is not None:
            self.recorder.on_plan(PlanFrame(self.t, reason.value, res.status.name,
                                            out.plan_time_s, res.expanded_nodes,
                                            self.plans[-1].start, self.plans[-1].goal,
                                            np.asarray(res.path) if res.found else None, res.tree))
        return out

    def new_budget(self) -> PlanBudget:
        """A real-time budget for one plan call: the loop's ``plan_time_limit_s`` (or the
        planner's own ``time_limit_s`` when that is shorter), on the loop's clocks."""
        return PlanBudget(self.ladder.base.time_limit_s, self.clock, self.cpu_clock)

    def detour(self, length_m: float, start: Pose, goal: Pose) -> bool:
        """Whether a forward path of ``length_m`` from ``start`` to ``goal`` is a long way
        round (PredictionParams ``max_detour_ratio``)."""
        straight = math.hypot(goal.x - start.x, goal.y - start.y)
        return length_m > self.p.prediction.max_detour_ratio * straight + 3.0

    def manoeuvre_cost(self, res: PlanResult) -> float:
        """A path's length plus ``cusp_cost_m`` for each change of driving direction."""
        d = np.asarray(res.directions, dtype=float)[1:]  # (the motion reaching each pose)
        cusps = int(np.count_nonzero(d[1:] != d[:-1]))
        return float(res.length_m) + self.p.prediction.cusp_cost_m * cusps

    # ---------------------------------------------------------------- one step
    def run(self) -> SimResult:
        """Step to the goal, a collision, a standstill with no way left, or the time limit."""
        for k in range(1, self.n_steps + 1):
            sensed = (k - 1) % self.sense_every == 0
            if sensed:
                self.sense()
                self.perceive()
            self.locate()
            if (k - 1) % self.plan_every == 0:
                self.behave()
            accel, steer = self.control()
            if self.recorder is not None:
                self.record(sensed, accel, steer)
            self.integrate(k, accel, steer)
            if self.judge():
                break
        else:
            if self.state.mode is Behaviour.SAFE_STOP and abs(self.ego.speed) \
                    < self.p.end.stop_speed_mps and not self.waiting_in_region():
                self.outcome, self.stop_reason = Outcome.STOPPED, self.state.stop_cause
        return self.result()

    def sense(self) -> None:
        """LiDAR against the world as it is at the start of the step; returns on a known road
        boundary are the road, not obstacles."""
        p, ego = self.p, self.ego
        others = self.footprints()
        segs = self.world.segments([fp for _, fp in others])
        sc = scan(Pose(ego.x, ego.y, ego.yaw), segs, self.lidar, self.rng_sensor)
        pts = sc.points
        if self.semi and len(pts) and len(self.world.road_segments):
            # (compiled: the points that points_min_distance(...) <= r keeps, the same bits)
            near_road = _kernels.within_of_segments(
                np.array(pts, dtype=float, order="C"),
                np.array(self.world.road_segments, dtype=float, order="C"),
                float(p.perception.road_filter_m))
            pts = pts[~near_road]
        self.pts, self.scan_origin = pts, sc.origin

    def perceive(self) -> None:
        """Detection and tracking of the returns (motion: the tracker's own test)."""
        dets = detect(self.pts, self.det_params, origin=self.scan_origin)
        self.tracks = self.tracker.update(dets, self.t)
        self.ever_moved.update(tr.id for tr in self.tracks if tr.is_moving)
        moving = moving_returns(self.pts, self.tracks, self.velocity_params.track_margin_m)
        self.static_pts = self.pts[~moving]
        if self.recorder is not None:
            self.dets = tuple(d.box.corners() for d in dets)

    def record(self, sensed: bool, accel: float, steer: float) -> None:
        """Hand the recorder what the ego saw and decided at this step (sim/recording.py)."""
        assert self.recorder is not None
        e = self.ego
        if sensed:
            self.track_views = tuple(track_view(tr) for tr in self.tracks)
        self.recorder.on_step(StepFrame(
            self.t, (e.x, e.y, e.yaw, e.speed), steer, accel, float(self.follow.lateral), sensed,
            self.pts, self.dets, self.track_views, self.follow.poses,
            self.state.mode.value))

    def locate(self) -> None:
        """Where the ego is on the path it follows."""
        self.follow.locate(self.ego.x, self.ego.y, self.control_tracker.segment_index)

    def near_map(self) -> FloatArray:
        """The known map's points within reach of the path ahead."""
        e, reach = self.ego, self.p.danger.lookahead_m + self.ego_geom.length
        if self._near_map[0] is not e:  # once per step (asked up to four times)
            m = self.map_pts
            # (compiled: the mask |x - x_e| + |y - y_e| <= 1.5 reach, the same arithmetic)
            self._near_map = (e, m[_kernels.l1_within(m, e.x, e.y, 1.5 * reach)])
        return self._near_map[1]

    def ahead(self) -> tuple[FloatArray, FloatArray]:
        """Poses (and their arc lengths) of the path being followed, over the look-ahead
        (read-only arrays: computed once per path and position, asked up to five times a
        step)."""
        f = self.follow
        cached = self._ahead
        if cached[0] is f and cached[1] == f.s:
            return cached[2], cached[3]
        sel = (f.s_values >= f.s - 0.5) & (f.s_values <= f.s + self.p.danger.lookahead_m)
        poses, s_vals = f.poses[sel], f.s_values[sel]
        poses.flags.writeable = s_vals.flags.writeable = False
        self._ahead = (f, f.s, poses, s_vals)
        return poses, s_vals

    def now_index(self, s_vals: FloatArray) -> int | None:
        """Index (in ``ahead()``'s arc lengths) of the path's pose nearest the ego."""
        if len(s_vals) == 0:
            return None
        return int(np.argmin(np.abs(s_vals - self.follow.s)))

    def passed_close(self, pts: FloatArray, margin: float) -> FloatArray:
        """``pts`` without the returns within ``margin`` of the footprint where the ego is
        that the path ahead does not bring closer (sim/danger.py ``approached``)."""
        poses, s_vals = self.ahead()
        i = self.now_index(s_vals)
        if i is None or len(pts) == 0:
            return pts
        return pts[approached(poses[i], poses[i:], pts, self.ego_geom, margin)]

    def facing_away(self) -> bool:
        """Whether the ego faces more than 90 deg away from the forward path it follows (the
        dead-end start: facing a wall, the path behind it). Such a path is not driven
        forwards; the behaviour layer plans a manoeuvre with reverse onto it."""
        f = self.follow
        if f.path is None:
            return False  # a manoeuvre's DrivingPath: the tracker drives each direction
        return math.cos(self.ego.yaw - f.path.yaw_at(f.s)) < 0.0

    def sensor_speed_limit(self) -> float:
        """Never outdrive the sensor: the speed from which the ego stops before the first
        static return or map crossing on its path and before the end of its sensor's reach
        along the path (sim/danger.py)."""
        # over the sensor's reach when that is longer than the danger look-ahead (a sensor
        # longer than the paper's 10 m): what it sees that far ahead limits the speed too
        f = self.follow
        sel = (f.s_values >= f.s - 0.5) & (f.s_values <= f.s + max(
            self.p.danger.lookahead_m, self.sensor_reach_m + 0.5))
        poses, s_vals = f.poses[sel], f.s_values[sel]
        front = s_vals >= self.follow.s
        pts = self.passed_close(np.concatenate([self.static_pts, self.near_map()], axis=0),
                                0.0)
        contact = first_contact_s(poses[front], s_vals[front], pts, self.ego_geom, 0.0)
        free = min(contact - self.follow.s, self.sensor_reach_m)
        return stopping_speed(free, self.p.danger)

    def traffic_stop(self) -> tuple[float, float]:
        """Never drive into a vehicle: for the returns of each moving track that does not
        drive away along the ego's way (``DangerParams.receding_speed_mps``), the speed from
        which the ego stops before them (as :meth:`sensor_speed_limit` for static returns),
        and the free distance along the path to the nearest of them: (speed limit, free
        distance), (inf, inf) when none is on the path. The velocity planner sees a track
        only along the segment being driven, up to its cusp: a give-way's forward leg that
        turned back towards an oncoming car ended 0.5 m short of the car's box, the car's side
        beyond the cusp but inside the front corner's sweep (semistructured-s1-0075 ran into
        it). (Not the distance the vehicle closes meanwhile: where the velocity planner sees
        it, it stops the ego 1 m short anyway; a limit that braked for an oncoming car from
        4 m on changed drives the traffic then ran into: unstructured-s980061-0016.)"""
        e, p, f = self.ego, self.p.danger, self.follow
        movers = [tr for tr in self.tracks if tr.is_moving]
        if not movers:
            return math.inf, math.inf
        sel = (f.s_values >= f.s) & (f.s_values <= f.s + p.lookahead_m)
        poses, s_vals = f.poses[sel], f.s_values[sel]
        if len(poses) == 0:
            return math.inf, math.inf
        way = (float(np.sign(e.speed)) if abs(e.speed) > 1e-3
               else float(self.control_tracker.segment.direction))
        tx, ty = way * math.cos(e.yaw), way * math.sin(e.yaw)
        tol = self.velocity_params.track_margin_m
        # the returns of every track that does not drive away along the ego's motion (one
        # contact test for all of them: the first contact with their union is the nearest)
        own = np.zeros(len(self.pts), dtype=bool)
        for tr in movers:
            vx, vy = (float(v) for v in tr.velocity)
            if vx * tx + vy * ty < p.receding_speed_mps:  # else followed (velocity planner)
                own |= tr.box.contains(self.pts, tol=tol)
        if not own.any():
            return math.inf, math.inf
        contact = first_contact_s(poses, s_vals, self.passed_close(self.pts[own], 0.0),
                                  self.ego_geom, 0.0)
        if not math.isfinite(contact):
            return math.inf, math.inf
        return stopping_speed(contact - f.s, p), contact - f.s

    def observe(self) -> Observation:
        """The behaviour layer's view of this period: the danger assessment of the path ahead
        and what is in view."""
        p, f, ego = self.p, self.follow, self.ego
        ahead, s_ahead = self.ahead()
        danger = assess(ahead, self.pts, self.tracks, self.ego_geom, p.danger,
                        self.velocity_params.track_margin_m, self.near_map(),
                        now=self.now_index(s_ahead), map_margin_m=self.map_margin(),
                        s_ahead=s_ahead)
        settle = p.behaviour.track_settle_s
        settled = not any(
            tr.age_s < settle and math.hypot(tr.box.center[0] - ego.x, tr.box.center[1] - ego.y)
            < p.danger.lookahead_m for tr in self.tracks)
        traffic = any(tr.is_moving or tr.id in self.ever_moved for tr in self.tracks)
        at_end = (f.s >= f.length - p.end.goal_tolerance_m
                  and abs(ego.speed) < p.end.stop_speed_mps)
        lane, close, occupant = LaneView(), False, False
        if self.half_lane is None:
            close = standing_close((ego.x, ego.y, ego.yaw), self.ego_geom, self.tracks,
                                   self.ever_moved, p.lane)
            # read only while waiting for an occupied goal (behaviour.behave: goal_wait, which
            # only after_plan changes): ~5 ms of polygon distances a period otherwise
            occupant = self.state.goal_wait and self.goal_occupant_close()
        else:
            poses, s_vals = self.ahead()
            lane = lane_view(poses, s_vals, (ego.x, ego.y, ego.yaw), f.s, self.reference,
                             self.half_lane, self.ego_geom, self.tracks, self.ever_moved,
                             self.scenario.ego.desired_speed,
                             (float(self.scan_origin[0]), float(self.scan_origin[1])),
                             self.lidar.range_m, self.lidar.resolution_rad, self.pts, p.lane)
        return Observation(t=self.t, s_m=f.s, lateral_error_m=f.lateral,
                           speed_mps=ego.speed, danger=danger, tracks_settled=settled,
                           traffic_in_view=traffic, at_path_end=at_end, lane=lane,
                           facing_away=self.facing_away(),
                           junction_hold=self.junction_stop < math.inf,
                           vehicle_standing_close=close, goal_occupant_close=occupant)

    def behave(self) -> None:
        """The behaviour layer at the planning rate, and the plan it asks for."""
        p, f, ego = self.p, self.follow, self.ego
        obs = self.observe()
        self.state, action, changes = behave(self.state, obs, p.behaviour)
        self.transitions.extend(changes)
        if action.replan is None:
            return
        reason = action.replan
        self.allow_reverse = action.reverse
        pts = self.pts
        known = np.zeros((0, 2))
        if obs.danger.crosses_map:
            # the known map blocks the path: its points in the way are obstacles for the
            # start/goal selection (Fig. 4) as returns would be
            ahead, _ = self.ahead()
            m = self.near_map()
            g = self.ego_geom
            in_way = swept_mask(ahead, m, g.length, g.width, g.rear_overhang,
                                p.danger.block_margin_m)
            known = m[in_way]
        give_way_s = 0.0
        # one budget for the whole call: every request of it (Fig. 4's start/goal pairs, the
        # give-way goals), every rung and retry
        self.budget = budget = self.new_budget()
        n_plans = len(self.plans)
        try:
            if reason is ReplanReason.GIVE_WAY:
                planned, give_way_s = self.give_way(in_lane=not obs.lane.in_other_lane)
            else:
                planned = _replan(self.scenario, p.prediction, ego, self.tracks, pts,
                                  self.reference, self.semi, self.goal, self.run_planner,
                                  reason, known, frozenset(self.ever_moved))
        finally:
            self.budget = None
        if len(self.plans) > n_plans:
            self.call_times.append(budget.elapsed_s())
            self.call_cpu.append(budget.cpu_s())
        thin, refused = self.last_thin, False
        new: _Following | None = None
        if planned is not None:
            try:
                new = _Following(planned[:, :3], planned[:, 3])
            except ValueError:
                new = None  # a path the tracker cannot drive (degenerate piece): no plan
        if reason is ReplanReason.TRAFFIC and new is not None:
            remaining = max(f.length - f.s, 1.0)
            if new.length > p.prediction.max_detour_ratio * remaining + 3.0:
                new, refused = None, True  # a long way round: keep yielding instead
        if new is not None:
            self.follow = f = new
            self.paths.append(new.poses)
            lr = self.last_ladder
            # a start rung's plan out of a stop near the map keeps less than the hard margin
            # from it on its first metres: the map checks keep to that there, or they flag it,
            # re-plan, flag it, every period (unstructured-s524287-0010, a stop 0.022 m from
            # the bounds: the plan passes them at 0.017 m, with 0.011 m allowed)
            self.map_relief = (new.s + p.behaviour.thin_slow_m, lr.map_margin_m) \
                if lr is not None and lr.map_margin_m is not None else None
            self.on_reference = False
            self.control_tracker.set_path(f.follow_path)
            f.locate(ego.x, ego.y, 0, hint=False)
        last = self.plans[-1] if self.plans else None
        goal = self.goal
        occupied = (new is None and last is not None and last.status == "INVALID_GOAL"
                    and last.goal == (goal.x, goal.y, goal.yaw))
        outcome = PlanOutcome(found=new is not None, thin=thin, s_m=f.s, refused=refused,
                              manoeuvre_until_s=f.last_cusp_s if new is not None else 0.0,
                              give_way_until_s=give_way_s if new is not None else 0.0,
                              goal_occupied=occupied)
        self.state, changes = after_plan(self.state, obs, outcome, p.behaviour)
        self.transitions.extend(changes)

    def goal_occupant_close(self) -> bool:
        """Whether a standing track's box within the planner's margin of the goal footprint
        (what makes the goal INVALID_GOAL) lies within ``goal_occupant_range_m`` of the ego's
        footprint."""
        g, goal, e = self.ego_geom, self.goal, self.ego
        at_goal = g.corners(goal.x, goal.y, goal.yaw)
        fp = g.corners(e.x, e.y, e.yaw)
        margin = self.ladder.base.safety_margin_m
        reach = self.p.behaviour.goal_occupant_range_m
        return any(not tr.is_moving and polygon_distance(tr.box.corners(), at_goal) <= margin
                   and polygon_distance(tr.box.corners(), fp) <= reach for tr in self.tracks)

    def give_way(self, in_lane: bool = False) -> tuple[FloatArray | None, float]:
        """A plan (reverse allowed) back into the own lane, out of the way of the traffic
        that meets the ego in the other lane (sim/lane.py), and where on it that is done.
        ``in_lane``: the ego is still in its own lane, before the other lane, and the vehicle
        it waits for stands too: back along the lane (``give_way_goals``)."""
        p, ego = self.p, self.ego
        if self.half_lane is None:
            goals = self.trail_goals()
        else:
            vehicles = [tr for tr in self.tracks if tr.is_moving or tr.id in self.ever_moved]
            own = self.static_pts
            for tr in vehicles:  # a standing vehicle's returns are not the obstacle passed
                own = own[~tr.box.contains(own, tol=self.velocity_params.track_margin_m)]
            goals = give_way_goals(self.reference, self.reference.project(ego.x, ego.y).s,
                                   own, self.half_lane, self.ego_geom, p.danger.lookahead_m,
                                   p.lane, in_lane=in_lane)
        obstacles = [_swept_box(tr.box.corners(), tr.velocity,
                                p.lane.give_way_horizon_s) if tr.is_moving
                     else tr.box.corners() for tr in self.tracks]

        def planner(start: Pose, goal: Pose, obs: list[FloatArray], pts: FloatArray
                    ) -> tuple[FloatArray, FloatArray] | None:
            res = self.run_planner(start, goal, obs, pts, ReplanReason.GIVE_WAY).result
            if not res.found:
                return None
            path, dirs = np.asarray(res.path), np.asarray(res.directions, dtype=float)
            return path, dirs if len(dirs) == len(path) else np.ones(len(path))

        if self.half_lane is None:
            # off a road: the give-way piece alone; at its end the ego waits, then plans on
            for goal, _ in goals:
                piece = planner(Pose(ego.x, ego.y, ego.yaw), goal, obstacles, self.pts)
                if piece is not None:
                    path, dirs = piece
                    return (np.column_stack([path, dirs]),
                            float(np.hypot(*np.diff(path[:, :2], axis=0).T).sum()))
            return None, 0.0
        got = plan_give_way(self.reference, Pose(ego.x, ego.y, ego.yaw), goals, obstacles,
                            self.pts, planner)
        return (None, 0.0) if got is None else got

    def trail_goals(self) -> list[tuple[Pose, float]]:
        """Give-way goals off a road: poses of the ego's own trail (where it drove, so free
        of static objects when it passed) two, three and one ``lane.give_way_step_m`` behind
        where it stands, along the trail, each with its distance back."""
        rows = np.asarray(self.rows["ego"], dtype=float)[::-1, 1:4]  # newest first
        back = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(rows[:, :2], axis=0).T))])
        step = self.p.lane.give_way_step_m
        out = []
        for k in (2, 3, 1):
            i = int(np.searchsorted(back, k * step))
            if i < len(rows):
                x, y, yaw = rows[i]
                out.append((Pose(float(x), float(y), float(yaw)), k * step))
        return out

    def map_margin(self) -> float | None:
        """The margin towards the map on the first metres of a start rung's plan (None: the
        danger check's own hard margin)."""
        relief = self.map_relief
        return relief[1] if relief is not None and self.follow.s < relief[0] else None

    @property
    def last_thin(self) -> bool:
        """Whether the last plan needed a margin thinner than R_coll."""
        margin = self.plans[-1].margin_m if self.plans else None
        return margin is not None and margin < self.ladder.base.safety_margin_m

    def control(self) -> tuple[float, float]:
        """Velocity planning, PID and Stanley: (acceleration, steering) for this step."""
        p, t, ego = self.p, self.t, self.ego
        movers = [tr for tr in self.tracks if tr.is_moving]
        gate = self.state.gate_s
        traffic_limit, traffic_free = self.traffic_stop()
        v_pref = min(preferred_speed(self.state, self.follow.s,
                                     self.scenario.ego.desired_speed, p.behaviour,
                                     stopping_speed(gate - self.follow.s, p.danger)
                                     if gate < math.inf else math.inf),
                     self.sensor_speed_limit(), traffic_limit)
        if self.junction is not None:
            # the junction gate: up to the stop line of a passage held (STOP), not past it
            self.s_ref = self.reference.project(ego.x, ego.y, hint=self.s_ref).s
            self.junction_stop = self.junction.update(
                t, self.s_ref, ego.speed, self.scenario.ego.desired_speed, self.tracks,
                self.limits.max_decel_mps2)
            if self.junction_stop < math.inf:
                v_pref = min(v_pref, approach_speed(self.junction_stop - self.s_ref - 0.3,
                                                    p.junction))
        if self.facing_away():
            v_pref = 0.0  # never forwards along a path the ego faces away from
        # (returns beside the car that the path keeps its distance to are range noise, as
        # for the danger check: the velocity planner's corridor would hold the ego for them)
        obstacle_pts = self.passed_close(self.pts, p.danger.hard_margin_m)
        if self.semi:
            # where the known map crosses the path, the velocity planner stops for it as for
            # an object (its lateral range d_y keeps the lane's own boundaries out)
            ahead, _ = self.ahead()
            m = self.near_map()
            g = self.ego_geom
            relief = self.map_margin()
            crossing = m[swept_mask(ahead, m, g.length, g.width, g.rear_overhang,
                                    p.danger.hard_margin_m if relief is None
                                    else min(relief, p.danger.hard_margin_m))]
            if len(crossing):
                obstacle_pts = np.concatenate([obstacle_pts, crossing], axis=0)
        cmd = self.control_tracker.command(ego, self.dt, obstacle_pts, movers,
                                           preferred_speed_mps=v_pref)
        standing = abs(ego.speed) < p.end.stop_speed_mps
        self.state = after_control(self.state, t, standing, cmd.velocity.limit == "object")
        self.max_lat = max(self.max_lat, abs(cmd.lateral_error_m))
        accel = cmd.accel_mps2
        # The last guard: the motion the car is in (or starting) must not reach a static
        # return or the known map within its braking distance, path or no path.
        v = ego.speed
        moving = int(np.sign(v)) if abs(v) > 1e-3 else int(np.sign(accel))
        if moving != 0:
            reach = v * v / (2.0 * self.limits.max_decel_mps2) + abs(v) * self.dt + 0.05
            # The known map along the arc of the steering while the ego drives forwards on the
            # scenario's reference: a car in a tight turn does not drive straight into the
            # kerb (DEU_Flensburg crawled so). Static returns, reversing and planned paths keep
            # the straight motion: on a planned detour the straight guard is what holds the
            # ego back before it commits further into the other lane
            # (tests/test_closed_loop.py, the oncoming car that appears mid-pass). The arc too
            # on the first metres of a start rung's plan out of a stop at the map (driven at
            # the creep speed): the car turned towards the bound it stopped 0.022 m from turns
            # away from it along the plan, which the straight guard took for driving into it
            # (unstructured-s524287-0010 stood there to the end).
            pose = (ego.x, ego.y, ego.yaw)
            arc = cmd.steer_rad if moving > 0 and (self.on_reference
                                                   or self.map_margin() is not None) else 0.0
            if contact_ahead(pose, moving, reach, self.static_pts, self.ego_geom) or \
                    arc_contact(pose, moving, reach, arc, self.near_map(), self.ego_geom):
                accel = -float(np.sign(v)) * self.limits.max_decel_mps2 if abs(v) > 1e-3 \
                    else 0.0
        if abs(v) > traffic_limit:
            # Faster than it may be to stop before a vehicle on its path: brake at least so
            # as to stand stop_buffer_m short of it (at full braking once inside that); the
            # PID alone, which follows the lowered v_pref at its own pace, crawled on into
            # the car (semistructured-s1-0075).
            room = traffic_free - p.danger.stop_buffer_m
            need = v * v / (2.0 * room) if room > 1e-6 else self.limits.max_decel_mps2
            brake = min(need, self.limits.max_decel_mps2)
            accel = min(accel, -brake) if v > 0 else max(accel, brake)
        if self.junction_stop < math.inf:
            cap = hold_accel(v, self.junction_stop - self.s_ref, self.limits.max_decel_mps2,
                             p.junction)
            if cap is not None:
                accel = min(accel, cap)
        if self.goal_hold():
            # In a goal region in all but its speed, which asks for a standstill: stop here
            # (a CommonRoad standstill goal) rather than drive on to the goal pose.
            accel = -float(np.sign(v)) * self.limits.max_decel_mps2  # 0 when standing
        return accel, cmd.steer_rad

    def waiting_in_region(self) -> bool:
        """Whether the ego stands in one of the goal regions (position and heading) before
        its time window opens: waiting for it, not stuck."""
        ego = self.ego
        return any(g.time_s is not None and self.t < g.time_s[0] and GoalRegion(
            g.polygon, g.yaw).holds(self.t, ego.x, ego.y, ego.yaw, 0.0, self.ego_geom)
            for g in self.scenario.ego.goal_regions)

    def goal_hold(self) -> bool:
        """Whether the ego is in one of the goal regions in position, heading and time, and
        that region's speed interval holds 0 and either the ego stands or its speed is out of
        the interval (then it brakes to a stop there)."""
        ego = self.ego
        for g in self.scenario.ego.goal_regions:
            if g.speed is None or not g.speed[0] <= 0.0 <= g.speed[1] or (
                    ego.speed != 0.0 and g.speed[0] <= ego.speed <= g.speed[1]):
                continue  # (standing, it stays; at a speed the region holds, it drives on)
            if GoalRegion(g.polygon, g.yaw, time_s=g.time_s).holds(
                    self.t, ego.x, ego.y, ego.yaw, 0.0, self.ego_geom):
                return True
        return False

    def integrate(self, k: int, accel: float, steer: float) -> None:
        """The traffic decides (full knowledge), then every agent integrates one step."""
        p, dt, states, geoms, limits = self.p, self.dt, self.states, self.geoms, self.limits
        controls: dict[str, tuple[float, float]] = {}
        if self.traffic is not None:
            replayed = [EgoObservation(states[vid], geoms[vid], id=vid) for vid in self.scripted
                        if self.present(vid, self.t)]
            controls = {vid: (c[0], c[1]) for vid, c in self.traffic.decide(
                states, EgoObservation(self.ego, self.ego_geom), dt, others=replayed).items()}
        moved = self.replay_reactive(k * dt) if self.reactive is not None else {}
        self.t = t = k * dt
        new_ego = step(self.ego, accel, steer, dt, self.ego_geom, self.ego_limits, self.noise,
                       self.rng_ego)
        self.driven += math.hypot(new_ego.x - self.ego.x, new_ego.y - self.ego.y)
        self.ego = ego = new_ego
        for vid in self.order:
            if vid in self.gone:
                continue
            if vid in moved:
                states[vid] = moved[vid]
            elif self.reactive is not None and vid in self.scripted:
                if vid not in self.reactive.progress and t >= self.appear.get(vid, 0.0) - 1e-9:
                    states[vid] = self.reactive.start(vid, t)  # enters now, in step
            elif vid in self.scripted:
                traj = self.scripted[vid].trajectory
                assert traj is not None
                x, y, yaw, sp = interp_trajectory(traj, t)
                states[vid] = VehicleState(x, y, yaw, sp)
            else:
                a_cmd, s_cmd = controls.get(vid, (-limits.max_decel_mps2, 0.0))
                states[vid] = step(states[vid], a_cmd, s_cmd, dt, geoms[vid], limits)
        if self.traffic is not None:
            self._retire_arrived_traffic()
        if self.reactive is not None:
            self.gone.update(vid for vid in self.reactive.progress
                             if self.reactive.finished(vid, t))
        self.rows["ego"].append([t, ego.x, ego.y, ego.yaw, ego.speed])
        for vid in self.order:
            if self.present(vid, t):
                st = states[vid]
                self.rows[vid].append([t, st.x, st.y, st.yaw, st.speed])
        if p.record_frames:
            self.frames.append(Frame(t, self.pts, tuple(tr.box.corners() for tr in self.tracks),
                                     len(self.paths) - 1, self.state.mode.value))

    def replay_reactive(self, t1: float) -> dict[str, VehicleState]:
        """The reactive replayed vehicles' states at ``t1``, from everything at ``self.t``."""
        assert self.reactive is not None
        r, t, states = self.reactive, self.t, self.states
        bodies = {vid: Body(self.geoms[vid].corners(st.x, st.y, st.yaw),
                            st.speed * math.cos(st.yaw), st.speed * math.sin(st.yaw))
                  for vid in self.order if self.present(vid, t)
                  for st in (states[vid],)}
        e = self.ego
        bodies["ego"] = Body(self.ego_geom.corners(e.x, e.y, e.yaw), e.speed * math.cos(e.yaw),
                             e.speed * math.sin(e.yaw), self.ego_future(r.p))
        moving = [vid for vid in self.order if vid in r.progress and self.present(vid, t)]
        return r.step(t, t1, moving, bodies)

    def ego_future(self, rp: ReplayParams) -> tuple[FloatArray, ...] | None:
        """The ego's footprints ahead along the path it follows at its speed, every
        ``crossing_step_s`` over ``crossing_horizon_s`` (what the traffic sees of its intent,
        as a driver sees a turn signal); None while it reverses or stands."""
        f, v = self.follow, self.ego.speed
        if v < rp.crossing_min_speed_mps or f.reverse:
            return None
        taus = np.arange(rp.crossing_step_s, rp.crossing_horizon_s + 1e-9, rp.crossing_step_s)
        s = np.minimum(f.s + v * taus, f.s_values[-1])
        k = np.clip(np.searchsorted(f.s_values, s), 0, len(f.poses) - 1)
        g = self.ego_geom
        return tuple(g.corners(float(q[0]), float(q[1]), float(q[2])) for q in f.poses[k])

    def _retire_arrived_traffic(self) -> None:
        assert self.traffic is not None
        p, arrived = self.p, []
        for agent in self.traffic.agents:
            st, g = self.states[agent.id], agent.geometry
            cx = st.x + g.center_offset * math.cos(st.yaw)
            cy = st.y + g.center_offset * math.sin(st.yaw)
            end = agent.path[-1]
            # within its tolerance, or standing within half its length of the end (a path that
            # ends at the world's edge cannot be reached by the footprint centre)
            d_end = math.hypot(cx - end[0], cy - end[1])
            if d_end < p.arrival_tolerance_m or (d_end < 0.5 * g.length + p.arrival_tolerance_m
                                                 and abs(st.speed) < 0.3):
                arrived.append(agent.id)
        if arrived:
            self.gone.update(arrived)
            rest = [a for a in self.traffic.agents if a.id not in self.gone]
            sc = self.scenario
            self.traffic = TrafficModel(rest, sc.obstacle_polygons, list(sc.road_boundaries),
                                        sc.bounds, self.traffic.params) if rest else None

    def judge(self) -> bool:
        """Collisions and clearance against the ground truth; True when the run is over."""
        end, t, ego = self.p.end, self.t, self.ego
        others = self.footprints()
        ego_fp = self.ego_geom.corners(ego.x, ego.y, ego.yaw)
        # (only the minimum clearance is kept, and only the traffic's contacts: the static
        # world is queried exactly where it could change them, World.contact's cap)
        contact = self.world.contact(ego_fp, others, clearance_cap_m=self.min_clear)
        self.min_clear = min(self.min_clear, contact.clearance_m)
        for i, (label, fp) in enumerate(others):
            neighbours = [o for j, o in enumerate(others) if j != i]
            neighbours.append(("ego", ego_fp))
            c = self.world.contact(fp, neighbours, clearance_cap_m=0.0)
            if c.with_ is not None and c.with_ != "ego":
                pair = (label, c.with_)
                if pair not in self.touched_pairs:
                    self.touched_pairs.add(pair)
                    self.traffic_contacts.append({"time_s": round(t, 6), "vehicle": label[8:],
                                                  "with": c.with_})
        if contact.with_ is not None:
            self.outcome = Outcome.COLLISION
            self.collision = {"time_s": round(t, 6), "with": contact.with_}
            return True
        if self.reached():
            self.outcome = Outcome.REACHED_GOAL
            self.transitions.append(Transition(t, self.state.mode, Behaviour.ARRIVED,
                                               "goal reached"))
            self.state = replace(self.state, mode=Behaviour.ARRIVED, since_t=t)
            return True
        if abs(ego.speed) < end.stop_speed_mps and self.state.no_path \
                and not self.waiting_in_region():
            self.standing_since = t if self.standing_since is None else self.standing_since
            if is_stopped(self.state, t, self.standing_since, self.p.behaviour):
                self.outcome, self.stop_reason = Outcome.STOPPED, self.state.stop_cause
                return True
        else:
            self.standing_since = None
        return False

    def reached(self) -> bool:
        """The goal test: in one of the scenario's goal regions (position, heading, speed,
        time; e.g. a CommonRoad goal) when it has any, else within the tolerances of ``goal``."""
        end, ego, goal = self.p.end, self.ego, self.goal
        regions = self.scenario.ego.goal_regions
        if regions:
            return any(g.holds(self.t, ego.x, ego.y, ego.yaw, ego.speed, self.ego_geom)
                       for g in regions)
        return (math.hypot(ego.x - goal.x, ego.y - goal.y) <= end.goal_tolerance_m
                and abs(wrap_angle(ego.yaw - goal.yaw)) <= math.radians(end.goal_tolerance_deg))

    def result(self) -> SimResult:
        g = self.ego_geom
        agents = [AgentTrack("ego", g.length, g.width, g.rear_overhang,
                             np.asarray(self.rows["ego"]))]
        for vid in self.order:
            gv = self.geoms[vid]
            if not self.rows[vid]:
                continue  # appears after the end of the run
            agents.append(AgentTrack(vid, gv.length, gv.width, gv.rear_overhang,
                                     np.asarray(self.rows[vid])))
        sc = self.scenario
        return SimResult(
            scenario=sc.name, environment=sc.environment, seed=self.seed,
            outcome=self.outcome, collision=self.collision, sim_time_s=self.t,
            wall_time_s=time.perf_counter() - self.wall0, min_clearance_m=self.min_clear,
            plan_times_s=tuple(self.plan_times), plan_call_times_s=tuple(self.call_times),
            plan_call_cpu_s=tuple(self.call_cpu), path_length_m=self.driven,
            max_lateral_error_m=self.max_lat, agents=tuple(agents), plans=tuple(self.plans),
            paths=tuple(self.paths), frames=tuple(self.frames),
            traffic_contacts=tuple(self.traffic_contacts), stop_reason=self.stop_reason,
            behaviour=tuple(self.transitions),
            direction_changes=direction_changes(agents[0].states[:, 4],
                                                self.p.end.stop_speed_mps),
        )


def _replan(scenario: Scenario, p: PredictionParams, ego: VehicleState, tracks: tuple,
            pts: FloatArray, reference: TrackPath, semi: bool, goal: Pose,
            run_planner: Callable[..., LadderResult], reason: ReplanReason,
            known: FloatArray | None = None, vehicles: frozenset[int] = frozenset()
            ) -> FloatArray | None:
    """Start/goal selection (Fig. 4) and the planner call; returns the new path to follow.
    ``vehicles``: ids of the tracks that moved once (a standing one is a vehicle: its full
    box, completed into the space the sensor did not see, is the obstacle)."""

    def planner(start: Pose, goal: Pose, obstacles: list[FloatArray], points: FloatArray,
                why: ReplanReason) -> FloatArray | None:
        res = run_planner(start, goal, obstacles, points, why).result
        if not res.found:
            return None
        path, dirs = np.asarray(res.path), np.asarray(res.directions, dtype=float)
        if len(dirs) != len(path):
            dirs = np.ones(len(path))
        return np.column_stack([path, dirs])

    ego_fp = scenario.ego.vehicle.corners(ego.x, ego.y, ego.yaw)

    def obstacles_for(horizon_s: float) -> list[FloatArray]:
        out = []
        for tr in tracks:
            if tr.is_moving:
                corners = _swept_box(tr.box.corners(), tuple(tr.velocity), horizon_s)
            else:
                corners = tr.box.corners()
                if tr.id in vehicles and tr.full_box is not None:
                    # a vehicle that stands: as much of a car as the sensor could not see
                    # behind what it saw of it (Track.full_box, grown only into space not
                    # seen free), never over the ego itself (unstructured-s429594-0017: a car
                    # re-tracked by its 0.1 m-thin face, its body on the goal, hidden)
                    full = tr.full_box.corners()
                    if not convex_polygons_intersect(full, ego_fp):
                        corners = full
                if convex_polygons_intersect(corners, ego_fp):
                    # a static box over the ego's own footprint is no solid object but the
                    # hull of a concave cluster round it (the walls of a bay the ego stands
                    # in): its returns, among the points, are what is there
                    continue
            out.append(corners)
        return out

    start = Pose(ego.x, ego.y, ego.yaw)
    def rejoin() -> FloatArray | None:
        """From the ego pose onto the reference d_g ahead of it (then 3 m and 6 m further),
        joined to the rest of it; the goal itself near the reference's end."""
        obstacles = obstacles_for(p.prediction_horizon_s)
        ref = np.asarray(reference_poses(reference))
        s_ego = reference.project(ego.x, ego.y).s
        for extra in (0.0, 3.0, 6.0):
            s_goal = s_ego + p.semistructured_offset_m + extra
            if s_goal >= reference.length - 0.5:
                return planner(start, goal, obstacles, pts, reason)
            gx, gy = reference.point_at(s_goal)
            piece = planner(start, Pose(gx, gy, reference.yaw_at(s_goal)), obstacles, pts,
                            reason)
            if piece is not None:
                suffix = ref[reference.s > s_goal + 0.1]
                return np.concatenate([piece, np.hstack([suffix, np.ones((len(suffix), 1))])])
        return None

    if semi and reason is ReplanReason.HEADING:
        # facing away from the road's direction: a manoeuvre onto the reference ahead
        return rejoin()
    if not semi or reason is ReplanReason.GOAL:
        # (the end of the path short of the goal: straight to the goal pose)
        obstacles = obstacles_for(p.prediction_horizon_s)
        return planner(start, goal, obstacles, pts, reason)
    # Semistructured (Fig. 4): project obstacle points within d_R onto the reference path.
    ego_proj = reference.project(ego.x, ego.y)
    d_r = scenario.sensor.range_m
    near = pts[np.hypot(pts[:, 0] - ego.x, pts[:, 1] - ego.y) <= d_r]
    if known is not None and len(known):
        near = np.concatenate([near, known], axis=0)  # the map in the way, at any distance
    s_proj = reference.project_points(near) if len(near) else np.zeros(0)
    s_vals = np.asarray(s_proj[0] if isinstance(s_proj, tuple) else s_proj, dtype=float)
    ahead = s_vals[s_vals >= ego_proj.s - 1.0]
    if len(ahead) == 0:
        # Nothing to go round ahead on the reference (what holds the ego is beside or behind
        # it, e.g. stuck in the middle of a manoeuvre): back onto the reference. This used
        # to return no plan without asking the planner, and the ego stood for ever.
        return rejoin()
    s_near, s_far = float(ahead.min()), float(ahead.max())
    d_sg = p.semistructured_offset_m
    # Oncoming traffic is swept over the time the ego spends beside the obstacle, so that the
    # ego does not start round it into a lane that an oncoming vehicle will reach first.
    v_ego = max(scenario.ego.desired_speed, 0.5)
    horizon = min(max(p.prediction_horizon_s, (s_far - s_near + 2 * d_sg) / v_ego),
                  p.max_prediction_horizon_s)
    obstacles = obstacles_for(horizon)
    # Fig. 4's start d_s before the nearest projection (or the ego pose if that lies behind
    # it), and its goal d_g after the farthest. When that plan fails, the goal moves on by 3 m,
    # then the start moves back to the ego pose (more room to change lanes) with the goal
    # d_g, +3 m and +6 m after the farthest projection.
    poses = np.asarray(reference_poses(reference))
    starts: list[tuple[Pose, FloatArray]] = []
    s_start = s_near - d_sg
    if s_start > ego_proj.s + 0.5:
        x, y = reference.point_at(s_start)
        sel = (reference.s > ego_proj.s) & (reference.s < s_start)
        starts.append((Pose(x, y, reference.yaw_at(s_start)), poses[sel]))
    starts.append((start, np.zeros((0, 3))))
    tried = [(0, 0.0), (0, 3.0)] + [(len(starts) - 1, e) for e in (0.0, 3.0, 6.0)]
    for k, extra in dict.fromkeys(tried):
        start_pose, prefix = starts[k]
        s_goal = s_far + d_sg + extra
        if s_goal >= reference.length - 0.5:
            goal_pose, suffix = goal, np.zeros((0, 3))
        else:
            gx, gy = reference.point_at(s_goal)
            goal_pose = Pose(gx, gy, reference.yaw_at(s_goal))
            suffix = poses[reference.s > s_goal]
        piece = planner(start_pose, goal_pose, obstacles, pts, reason)
        if piece is not None:
            if len(prefix):
                piece[0, 3] = 1.0  # the start of the piece is reached forwards
            # A plan may end inside the goal region rather than on it (the planner's
            # goal_region_end): the reference resumes only ahead of where the plan ends.
            end = piece[-1]
            ahead = ((suffix[:, 0] - end[0]) * math.cos(end[2])
                     + (suffix[:, 1] - end[1]) * math.sin(end[2]))
            suffix = suffix[ahead > 0.1]
            ones = np.ones((len(prefix), 1)), np.ones((len(suffix), 1))
            return np.concatenate([np.hstack([prefix, ones[0]]), piece,
                                   np.hstack([suffix, ones[1]])], axis=0)
        if goal_pose is goal and k == len(starts) - 1:
            break
    return None


def reference_poses(path: TrackPath) -> FloatArray:
    """(M, 3) poses of a TrackPath."""
    return np.column_stack([path.points, path.yaw])
