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

from ..control import PathTracker, TrackPath, VelocityParams
from ..control import TrackerParams as ControlParams
from ..geometry import FloatArray, Pose, points_min_distance, wrap_angle
from ..perception import DetectionParams, Track, Tracker, TrackerParams, detect
from ..planning import PlannerParams, PlanningProblem, PlanStatus, plan_path, warm_up
from ..scenario.model import Scenario
from ..sensing import LidarParams, scan
from ..traffic import EgoObservation, TrafficModel, model_from_scenario
from ..vehicle import VehicleLimits, VehicleState, step
from .recording import Frame as StepFrame
from .recording import PlanFrame, Recorder, TrackView, track_view
from .result import AgentTrack, Frame, PlanRecord, SimResult
from .world import World

# (start, goal, obstacle polygons, obstacle points, reason) -> path (M, 3) or None
PlannerCall = Callable[[Pose, Pose, list[FloatArray], FloatArray, str], FloatArray | None]


@dataclass(frozen=True)
class SimParams:
    """Settings of the closed loop (the paper leaves them open; docs/closed_loop.md)."""

    plan_period_s: float = 0.2  # how often the ego checks whether it must replan
    plan_time_limit_s: float = 0.8  # wall-clock budget of one plan (paper: real time is 1 s)
    sensor_period_s: float = 0.1  # one LiDAR sweep per period (10 Hz, a spinning LiDAR)
    lookahead_m: float = 12.0  # how far ahead along the path danger is checked
    block_margin_m: float = 0.05  # footprint margin of the danger check (< planner's R_coll)
    hard_margin_m: float = 0.02  # inside this the path is blocked for real (d_y of the speed)
    creep_speed_mps: float = 0.5  # speed along a path blocked only within block_margin_m
    thin_slow_m: float = 5.0  # ... and along the first metres of a path planned with a thin margin
    deviation_replan_m: float = 1.0  # lateral error that forces a replan from the current pose
    # Reached: within the planner's R_Acc of the goal (written once, in PlannerParams), and
    # within twice its theta_Acc in heading (tracking adds heading error to the plan's)
    goal_tolerance_m: float = PlannerParams().goal_tolerance_m
    goal_tolerance_deg: float = 2.0 * PlannerParams().goal_tolerance_deg
    stop_speed_mps: float = 0.05
    stopped_after_s: float = 10.0  # standing still without a clear path this long -> stopped
    prediction_horizon_s: float = 4.0  # moving tracks are swept this far ahead for planning
    max_prediction_horizon_s: float = 10.0  # the longest sweep (semistructured detours)
    semistructured_offset_m: float = 6.0  # d_s = d_g of Fig. 4: room for a lane change
    path_step_m: float = 0.25  # resolution of the sampled path for the danger check
    road_filter_m: float = 0.2  # returns this close to a known road boundary are the road
    fallback_margin_m: float = 0.05  # planner margin when the start is too close for R_coll
    degraded_margin_m: float = 0.15  # planner margin of the second try when R_coll finds no path
    degraded_after_s: float = 2.0  # ... tried only once the ego has stood still this long
    moving_margin_m: float = 0.3  # returns this close to a moving track's box belong to it
    yield_before_replan_s: float = 2.5  # blocked only by traffic: wait this long, then replan
    traffic_plan_expansions: int = 1500  # budget of such an optional replan (expansions, not
    # wall time, so that a run stays reproducible on a busy machine)
    track_settle_s: float = 0.6  # a plan waits until new tracks nearby have a velocity
    arrival_tolerance_m: float = 0.6  # a traffic vehicle this close to its path's end leaves
    moving_confirm_m: float = 1.5  # a track is moving once it has moved this far (not jitter)
    stuck_replan_s: float = 3.0  # held before an object this long: plan again
    max_detour_ratio: float = 2.0  # a replan around traffic may be at most this much longer
    record_frames: bool = True

    def __post_init__(self) -> None:
        if self.plan_period_s <= 0 or self.lookahead_m <= 0:
            raise ValueError("plan_period_s and lookahead_m must be > 0")


@dataclass
class _EgoMemory:
    path: TrackPath
    path_poses: FloatArray
    s: float = 0.0
    traffic_block_since: float | None = None
    held_since: float | None = None  # standing still, held by the velocity planner
    still_since: float | None = None  # standing still, for whatever reason
    creep: bool = False  # the path is tighter than the margin but free: follow it slowly
    thin_until_s: float = -math.inf  # a path cleared with a thin margin is driven slowly
    # up to this arc length (m), through the tight part near its start
    no_path: bool = False
    last_try_t: float = -math.inf
    paths: list[FloatArray] = field(default_factory=list)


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


def _points_in_swept_footprint(poses: FloatArray, points: FloatArray, length: float,
                               width: float, rear: float, margin: float) -> bool:
    """Whether any point lies inside the footprint (grown by ``margin``) at any of ``poses``."""
    if len(points) == 0 or len(poses) == 0:
        return False
    c = np.cos(poses[:, 2])[:, None]
    s = np.sin(poses[:, 2])[:, None]
    dx = points[None, :, 0] - poses[:, 0:1]
    dy = points[None, :, 1] - poses[:, 1:2]
    u = c * dx + s * dy
    v = -s * dx + c * dy
    inside = (u >= -rear - margin) & (u <= length - rear + margin) & (np.abs(v) <= 0.5 * width
                                                                        + margin)
    return bool(inside.any())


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


def _confirm_motion(tracks: tuple[Track, ...], first_seen: dict[int, tuple[float, float]],
                    distance_m: float) -> tuple[Track, ...]:
    """Tracks whose motion is confirmed: a track counts as moving (for the danger check, the
    planner's sweep and the velocity planner alike) only once its box has moved ``distance_m``
    from where it was first seen. A static object whose L-shape box shifts as the
    ego sees new faces of it can look like a slow mover, and the velocity planner would follow
    such a phantom into the object; a real vehicle confirms itself within a second or two."""
    out = []
    for tr in tracks:
        start = first_seen.setdefault(tr.id, tr.box.center)
        moved = math.hypot(tr.box.center[0] - start[0], tr.box.center[1] - start[1])
        if tr.is_moving and moved < distance_m:
            tr = replace(tr, is_moving=False, velocity=(0.0, 0.0), speed=0.0)
        out.append(tr)
    return tuple(out)


def _interp_trajectory(traj: FloatArray, t: float) -> tuple[float, float, float, float]:
    """Pose and speed of a recorded trajectory at time ``t`` (held at its ends)."""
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


def simulate(scenario: Scenario, seed: int = 0, params: SimParams | None = None,
             planner_params: PlannerParams | None = None,
             recorder: Recorder | None = None) -> SimResult:
    """Run the closed loop on ``scenario`` until the goal, a collision, a standstill without a
    path (``stopped``) or ``duration_s`` (``timeout``). Deterministic for (scenario, seed),
    wall times aside. ``recorder`` (e.g. :class:`~hybrid_planner.sim.recording.Recording`)
    is handed every step and every plan (sim/recording.py); it does not change the drive."""
    return ClosedLoop(scenario, seed, params, planner_params, recorder).run()


class ClosedLoop:
    """One run of the closed loop. ``run()`` steps it to its end; each step is
    :meth:`sense` (at the sensor rate), :meth:`locate`, :meth:`decide` (at the planning rate),
    :meth:`steer`, :meth:`move_traffic_and_ego` and :meth:`judge` (ground truth)."""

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
        warm_up()  # a once-per-process load of compiled kernels: neither wall nor plan time
        self.wall0 = time.perf_counter()
        self.dt = dt = scenario.dt_s
        self.n_steps = math.floor(scenario.duration_s / dt + 1e-9)
        ss = np.random.SeedSequence([self.seed, int(scenario.uncertainty.seed)])
        self.rng_sensor, self.rng_ego, _rng_traffic = (np.random.default_rng(s)
                                                       for s in ss.spawn(3))

        self.world = World(scenario)
        self.ego_geom = ego_geom = scenario.ego.vehicle
        self.limits = VehicleLimits()
        self.noise = scenario.uncertainty.model_noise
        self.lidar = LidarParams.from_spec(scenario.sensor)
        self.det_params = DetectionParams.for_sensor(self.lidar.resolution_deg,
                                                     self.lidar.noise_std_m)
        self.tracker = Tracker(TrackerParams())
        base = planner_params or PlannerParams.from_overrides(scenario.planner_overrides)
        # The closed loop drives forward only, and keeps every plan inside the paper's 1 s
        # bound (the search checks its deadline between expansions, so leave it some slack).
        self.base_planner = base.replace(
            reverse=False, time_limit_s=min(base.time_limit_s, p.plan_time_limit_s))
        self.semi = scenario.environment == "semistructured" and scenario.road is not None
        self.boundaries = scenario.road_boundaries if self.semi else ()
        self.goal = goal = scenario.ego.goal

        ref_poses = _densify(np.asarray(scenario.ego.path), p.path_step_m)
        # the reference path ends at the goal pose
        ref_poses = np.concatenate([ref_poses[:-1], [[goal.x, goal.y, goal.yaw]]], axis=0)
        self.reference = TrackPath(ref_poses)
        self.mem = _EgoMemory(path=self.reference, path_poses=ref_poses, paths=[ref_poses])
        # d_y of the velocity planner: half width + hard_margin_m, narrower than the danger
        # check's corridor and the planner's clearance R_coll, so that a detour that passes an
        # obstacle at R_coll does not make the ego stop for it.
        self.control = PathTracker(self.reference, ego_geom, ControlParams(
            velocity=VelocityParams(preferred_speed_mps=scenario.ego.desired_speed,
                                    lateral_range_m=0.5 * ego_geom.width + p.hard_margin_m)))

        self.ego = VehicleState(scenario.ego.pose.x, scenario.ego.pose.y, scenario.ego.pose.yaw,
                                scenario.ego.speed)
        # Traffic: B-ORCA agents, and replayed recorded trajectories.
        self.scripted = {v.id: v for v in scenario.vehicles if v.trajectory is not None}
        self.traffic = (model_from_scenario(scenario)
                        if len(self.scripted) < len(scenario.vehicles) else None)
        self.states: dict[str, VehicleState] = {
            a.id: a.state for a in (self.traffic.agents if self.traffic is not None else ())}
        for vid, v in self.scripted.items():
            assert v.trajectory is not None
            x, y, yaw, sp = _interp_trajectory(v.trajectory, 0.0)
            self.states[vid] = VehicleState(x, y, yaw, sp)
        self.geoms = {v.id: v.vehicle for v in scenario.vehicles}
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
        self.traffic_contacts: list[dict[str, object]] = []
        self.touched_pairs: set[tuple[str, str]] = set()
        self.min_clear = math.inf
        self.max_lat = 0.0
        self.driven = 0.0
        self.outcome = "timeout"
        self.collision: dict[str, object] | None = None
        self.standing_since: float | None = None
        self.plan_every = max(1, round(p.plan_period_s / dt))
        self.sense_every = max(1, round(p.sensor_period_s / dt))
        self.t = 0.0
        # A replayed (recorded) vehicle leaves the scene after its last recorded state, as
        # CommonRoad's obstacles do; its states end there too.
        self.ends = {vid: float(v.trajectory[-1, 0]) for vid, v in self.scripted.items()
                     if v.trajectory is not None}
        # A B-ORCA vehicle that has reached the end of its path leaves the scene too (as a
        # traffic simulator removes a vehicle at the end of its route), instead of standing.
        self.gone: set[str] = set()
        self.thin = False  # whether the last plan had to use a thinner margin than R_coll
        self.first_seen: dict[int, tuple[float, float]] = {}
        self.pts: FloatArray = np.zeros((0, 2))
        self.tracks: tuple[Track, ...] = ()
        self.proj = self.mem.path.project(e.x, e.y)

    # ---------------------------------------------------------------- helpers
    def present(self, vid: str, when: float) -> bool:
        return vid not in self.gone and (vid not in self.ends or when <= self.ends[vid] + 1e-9) \
            and when >= self.appear.get(vid, 0.0) - 1e-9

    def footprints(self) -> list[tuple[str, FloatArray]]:
        s = self.states
        return [(f"vehicle:{vid}", self.geoms[vid].corners(s[vid].x, s[vid].y, s[vid].yaw))
                for vid in self.order if self.present(vid, self.t)]

    def run_planner(self, start: Pose, goal_pose: Pose, obstacles: list[FloatArray],
                    points: FloatArray, reason: str) -> FloatArray | None:
        """One planning call (with its margin retries) from ``start`` to ``goal_pose``."""
        p, mem, t = self.p, self.mem, self.t
        prm = self.base_planner
        if reason == "traffic":
            prm = prm.replace(max_expansions=min(prm.max_expansions, p.traffic_plan_expansions))
        problem = PlanningProblem(start=start, goal=goal_pose, vehicle=self.ego_geom,
                                  bounds=self.scenario.bounds, obstacles=tuple(obstacles),
                                  boundaries=tuple(self.boundaries), points=points)
        res = plan_path(problem, prm)
        total = res.plan_time_s
        left = prm.time_limit_s - total
        self.thin = False
        if res.status == PlanStatus.INVALID_START and prm.safety_margin_m > p.fallback_margin_m \
                and left > 0.05:
            # the ego is already closer to something than R_coll: plan out with a thin margin,
            # within what is left of the same real-time budget
            res = plan_path(problem, prm.replace(safety_margin_m=p.fallback_margin_m,
                                                 time_limit_s=left))
            total += res.plan_time_s
            self.thin = True
        elif res.status in (PlanStatus.NO_PATH, PlanStatus.TIMEOUT) and reason != "traffic" \
                and prm.safety_margin_m > p.degraded_margin_m and left > 0.05 \
                and mem.still_since is not None and t - mem.still_since >= p.degraded_after_s:
            # Standing before a gap that R_coll closes: a last resort with a thinner margin
            # (the car still keeps degraded_margin_m), inside the same budget.
            res = plan_path(problem, prm.replace(safety_margin_m=p.degraded_margin_m,
                                                 time_limit_s=left))
            total += res.plan_time_s
            self.thin = True
        self.plan_times.append(total)
        self.plans.append(PlanRecord(t, reason, res.status.name, total, res.expanded_nodes,
                                     (start.x, start.y, start.yaw),
                                     (goal_pose.x, goal_pose.y, goal_pose.yaw),
                                     res.tree, res.closed))
        if self.recorder is not None:
            self.recorder.on_plan(PlanFrame(t, reason, res.status.name, total,
                                            res.expanded_nodes, self.plans[-1].start,
                                            self.plans[-1].goal,
                                            np.asarray(res.path) if res.found else None, res.tree))
        return np.asarray(res.path) if res.found else None

    # ---------------------------------------------------------------- one step
    def run(self) -> SimResult:
        """Step to the goal, a collision, a standstill without a path, or the time limit."""
        for k in range(1, self.n_steps + 1):
            sensed = (k - 1) % self.sense_every == 0
            if sensed:
                self.sense()
            self.locate()
            if (k - 1) % self.plan_every == 0:
                self.decide()
            accel, steer = self.steer()
            if self.recorder is not None:
                self.record(sensed, accel, steer)
            self.move_traffic_and_ego(k, accel, steer)
            if self.judge():
                break
        else:
            if self.mem.no_path and abs(self.ego.speed) < self.p.stop_speed_mps:
                self.outcome = "stopped"
        return self.result()

    def sense(self) -> None:
        """LiDAR against the world as it is at the start of the step, detection, tracking."""
        p, ego = self.p, self.ego
        others = self.footprints()
        segs = self.world.segments([fp for _, fp in others])
        sc = scan(Pose(ego.x, ego.y, ego.yaw), segs, self.lidar, self.rng_sensor)
        pts = sc.points
        if self.semi and len(pts) and len(self.world.road_segments):
            near_road = points_min_distance(pts, self.world.road_segments) <= p.road_filter_m
            pts = pts[~near_road]
        self.pts = pts
        dets = detect(pts, self.det_params, origin=sc.origin)
        self.tracks = _confirm_motion(self.tracker.update(dets, self.t), self.first_seen,
                                      p.moving_confirm_m)
        if self.recorder is not None:
            self.dets = tuple(d.box.corners() for d in dets)

    def record(self, sensed: bool, accel: float, steer: float) -> None:
        """Hand the recorder what the ego saw and decided at this step (sim/recording.py)."""
        assert self.recorder is not None
        e = self.ego
        if sensed:
            self.track_views = tuple(track_view(tr) for tr in self.tracks)
        self.recorder.on_step(StepFrame(
            self.t, (e.x, e.y, e.yaw, e.speed), steer, accel, float(self.proj.lateral), sensed,
            self.pts, self.dets, self.track_views, self.mem.path_poses))

    def locate(self) -> None:
        """Where the ego is on the path it follows."""
        self.proj = self.mem.path.project(self.ego.x, self.ego.y, hint=self.mem.s)
        self.mem.s = self.proj.s

    def decide(self) -> None:
        """The danger check, and a replan when needed (see the module docstring)."""
        p, mem, t, ego, g = self.p, self.mem, self.t, self.ego, self.ego_geom
        pts, tracks = self.pts, self.tracks
        ahead = mem.path_poses[(mem.path.s >= mem.s - 0.5) & (mem.path.s <= mem.s + p.lookahead_m)]
        moving = np.zeros(len(pts), dtype=bool)
        for tr in tracks:
            if tr.is_moving:
                moving |= tr.box.contains(pts, tol=p.moving_margin_m)
        # Static things are checked by their returns (as the velocity planner sees them); a
        # static track's box, grown from several views, would outgrow the object.
        static_pts = pts[~moving]
        blocked = _points_in_swept_footprint(ahead, static_pts, g.length, g.width,
                                             g.rear_overhang, p.block_margin_m)
        # Blocked only within the margin (not inside the footprint itself): the path is still
        # free, just tighter than wanted. If no better plan is found, creep along it.
        hard = blocked and _points_in_swept_footprint(ahead, static_pts, g.length, g.width,
                                                      g.rear_overhang, p.hard_margin_m)
        by_traffic = not blocked and _points_in_swept_footprint(
            ahead, pts[moving], g.length, g.width, g.rear_overhang, p.block_margin_m)
        if by_traffic:
            if mem.traffic_block_since is None:
                mem.traffic_block_since = t
        else:
            mem.traffic_block_since = None
        reason = None
        if blocked:
            reason = "blocked"
        elif (by_traffic and mem.traffic_block_since is not None
              and t - mem.traffic_block_since >= p.yield_before_replan_s):
            # the velocity planner made the ego yield; traffic still blocks: go around it
            reason = "traffic"
        elif abs(self.proj.lateral) > p.deviation_replan_m:
            reason = "deviation"
        elif mem.no_path and t - mem.last_try_t >= 0.5:
            reason = "retry"
        elif mem.held_since is not None and t - mem.held_since >= p.stuck_replan_s \
                and t - mem.last_try_t >= p.stuck_replan_s:
            reason = "stuck"  # standing in front of an object the checks let through
        if reason is not None and (mem.no_path or mem.creep) and t - mem.last_try_t < 0.5:
            reason = None  # a failed plan is retried at 2 Hz, not every period
        if reason is not None and any(
                tr.age_s < p.track_settle_s
                and math.hypot(tr.box.center[0] - ego.x, tr.box.center[1] - ego.y)
                < p.lookahead_m for tr in tracks):
            reason = None  # moving or not? a plan around a new track waits a scan or two
        if reason is None:
            if not blocked:
                mem.no_path = mem.creep = False
            return
        mem.last_try_t = t
        new_path = _replan(self.scenario, p, ego, tracks, pts, self.reference, self.semi,
                           self.goal, self.run_planner, reason)
        if reason == "traffic":
            mem.traffic_block_since = t  # yield again before the next attempt
            remaining = max(mem.path.length - mem.s, 1.0)
            if new_path is not None and (TrackPath(new_path).length
                                         > p.max_detour_ratio * remaining + 3.0):
                new_path = None  # a long way round: keep yielding instead
        if new_path is not None:
            mem.path = TrackPath(new_path)
            mem.path_poses = new_path
            mem.paths.append(new_path)
            mem.no_path = False
            self.control.set_path(mem.path)
            self.proj = mem.path.project(ego.x, ego.y)
            mem.s = self.proj.s
            mem.creep = False
            # a path cleared only with a thin margin is driven slowly through its tight start:
            # tracking errors at speed would eat the margin
            mem.thin_until_s = mem.s + p.thin_slow_m if self.thin else -math.inf
        elif reason == "blocked" and not hard:
            mem.creep, mem.no_path = True, False
        elif reason in ("blocked", "retry", "deviation"):
            mem.no_path = True

    def steer(self) -> tuple[float, float]:
        """Velocity planning, PID and Stanley: (acceleration, steering) for this step."""
        p, mem, t, ego = self.p, self.mem, self.t, self.ego
        movers = [tr for tr in self.tracks if tr.is_moving]
        v_pref = 0.0 if mem.no_path else self.scenario.ego.desired_speed
        if mem.creep or mem.s < mem.thin_until_s:
            v_pref = min(v_pref, p.creep_speed_mps)
        cmd = self.control.command(ego, self.dt, self.pts, movers, preferred_speed_mps=v_pref)
        if abs(ego.speed) < p.stop_speed_mps:
            mem.still_since = t if mem.still_since is None else mem.still_since
        else:
            mem.still_since = None
        if cmd.velocity.limit == "object" and abs(ego.speed) < p.stop_speed_mps:
            mem.held_since = t if mem.held_since is None else mem.held_since
        else:
            mem.held_since = None
        self.max_lat = max(self.max_lat, abs(cmd.lateral_error_m))
        return cmd.accel_mps2, cmd.steer_rad

    def move_traffic_and_ego(self, k: int, accel: float, steer: float) -> None:
        """The traffic decides (full knowledge), then every agent integrates one step."""
        p, dt, states, geoms, limits = self.p, self.dt, self.states, self.geoms, self.limits
        controls: dict[str, tuple[float, float]] = {}
        if self.traffic is not None:
            replayed = [EgoObservation(states[vid], geoms[vid], id=vid) for vid in self.scripted
                        if self.present(vid, self.t)]
            controls = {vid: (c[0], c[1]) for vid, c in self.traffic.decide(
                states, EgoObservation(self.ego, self.ego_geom), dt, others=replayed).items()}
        self.t = t = k * dt
        new_ego = step(self.ego, accel, steer, dt, self.ego_geom, limits, self.noise,
                       self.rng_ego)
        self.driven += math.hypot(new_ego.x - self.ego.x, new_ego.y - self.ego.y)
        self.ego = ego = new_ego
        for vid in self.order:
            if vid in self.gone:
                continue
            if vid in self.scripted:
                traj = self.scripted[vid].trajectory
                assert traj is not None
                x, y, yaw, sp = _interp_trajectory(traj, t)
                states[vid] = VehicleState(x, y, yaw, sp)
            else:
                a_cmd, s_cmd = controls.get(vid, (-limits.max_decel_mps2, 0.0))
                states[vid] = step(states[vid], a_cmd, s_cmd, dt, geoms[vid], limits)
        if self.traffic is not None:
            self._retire_arrived_traffic()
        self.rows["ego"].append([t, ego.x, ego.y, ego.yaw, ego.speed])
        for vid in self.order:
            if self.present(vid, t):
                st = states[vid]
                self.rows[vid].append([t, st.x, st.y, st.yaw, st.speed])
        if p.record_frames:
            self.frames.append(Frame(t, self.pts, tuple(tr.box.corners() for tr in self.tracks),
                                     len(self.mem.paths) - 1))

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
        p, mem, t, ego, goal = self.p, self.mem, self.t, self.ego, self.goal
        others = self.footprints()
        ego_fp = self.ego_geom.corners(ego.x, ego.y, ego.yaw)
        contact = self.world.contact(ego_fp, others)
        self.min_clear = min(self.min_clear, contact.clearance_m)
        for i, (label, fp) in enumerate(others):
            neighbours = [o for j, o in enumerate(others) if j != i]
            neighbours.append(("ego", ego_fp))
            c = self.world.contact(fp, neighbours)
            if c.with_ is not None and c.with_ != "ego":
                pair = (label, c.with_)
                if pair not in self.touched_pairs:
                    self.touched_pairs.add(pair)
                    self.traffic_contacts.append({"time_s": round(t, 6), "vehicle": label[8:],
                                                  "with": c.with_})
        if contact.with_ is not None:
            self.outcome = "collision"
            self.collision = {"time_s": round(t, 6), "with": contact.with_}
            return True
        dgoal = math.hypot(ego.x - goal.x, ego.y - goal.y)
        if dgoal <= p.goal_tolerance_m and abs(wrap_angle(ego.yaw - goal.yaw)) <= math.radians(
                p.goal_tolerance_deg):
            self.outcome = "reached_goal"
            return True
        if abs(ego.speed) < p.stop_speed_mps and mem.no_path:
            self.standing_since = t if self.standing_since is None else self.standing_since
            if t - self.standing_since >= p.stopped_after_s:
                self.outcome = "stopped"
                return True
        else:
            self.standing_since = None
        return False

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
            plan_times_s=tuple(self.plan_times), path_length_m=self.driven,
            max_lateral_error_m=self.max_lat, agents=tuple(agents), plans=tuple(self.plans),
            paths=tuple(self.mem.paths), frames=tuple(self.frames),
            traffic_contacts=tuple(self.traffic_contacts),
        )


def _replan(scenario: Scenario, p: SimParams, ego: VehicleState, tracks: tuple, pts: FloatArray,
            reference: TrackPath, semi: bool, goal: Pose, run_planner: PlannerCall,
            reason: str) -> FloatArray | None:
    """Start/goal selection (Fig. 4) and the planner call; returns the new path to follow."""
    planner = run_planner

    def obstacles_for(horizon_s: float) -> list[FloatArray]:
        out = []
        for tr in tracks:
            if tr.is_moving:
                corners = _swept_box(tr.box.corners(), tuple(tr.velocity), horizon_s)
            else:
                corners = tr.box.corners()
            out.append(corners)
        return out

    start = Pose(ego.x, ego.y, ego.yaw)
    if not semi:
        obstacles = obstacles_for(p.prediction_horizon_s)
        return planner(start, goal, obstacles, pts, reason)
    # Semistructured (Fig. 4): project obstacle points within d_R onto the reference path.
    ego_proj = reference.project(ego.x, ego.y)
    if len(pts) == 0:
        return None
    d_r = scenario.sensor.range_m
    near = pts[np.hypot(pts[:, 0] - ego.x, pts[:, 1] - ego.y) <= d_r]
    if len(near) == 0:
        return None
    s_proj = reference.project_points(near)
    s_vals = np.asarray(s_proj[0] if isinstance(s_proj, tuple) else s_proj, dtype=float)
    ahead = s_vals[s_vals >= ego_proj.s - 1.0]
    if len(ahead) == 0:
        return None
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
            return np.concatenate([prefix, piece, suffix], axis=0)
        if goal_pose is goal and k == len(starts) - 1:
            break
    return None


def reference_poses(path: TrackPath) -> FloatArray:
    """(M, 3) poses of a TrackPath."""
    return np.column_stack([path.points, path.yaw])
