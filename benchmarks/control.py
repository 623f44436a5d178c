"""Control benchmarks (issues 5 and 13): closed-loop figures on the single-track model, forwards
and in reverse (paths with cusps), and call times.

Run ``python benchmarks/control.py``; it prints one JSON object (``--tpcap-all`` adds every
TPCAP case planned with reverse allowed and driven closed loop, a few minutes more). Each
case gives its measured values, the goal and whether it is met. The plant is
``hybrid_planner.vehicle.step`` at dt = 0.05 s with the default limits (45 deg steering,
+2 / -4 m/s^2).
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from hybrid_planner.control import (
    PID,
    DrivingPath,
    PathTracker,
    TrackerParams,
    TrackPath,
    VelocityParams,
    plan_velocity,
    stanley_steer,
    to_travel_frame,
)
from hybrid_planner.geometry import OrientedBox, Pose, wrap_angle
from hybrid_planner.vehicle import ModelNoise, VehicleGeometry, VehicleLimits, VehicleState, step

GEOM = VehicleGeometry()
LIMITS = VehicleLimits()
DT = 0.05


def track_at_speed(
    path: TrackPath,
    state: VehicleState,
    speed: float,
    noise: ModelNoise | None = None,
    seed: int = 0,
) -> dict[str, np.ndarray]:
    """Stanley + PID at a constant target speed to the end of ``path``."""
    rng = np.random.default_rng(seed)
    pid, hint = PID(), None
    travelled, rear, front = [], [], []
    done = 0.0
    for _ in range(20_000):
        res = stanley_steer(state, GEOM, path, hint_s=hint)
        hint = res.front_s_m
        if res.path_s_m >= path.length - 1e-3:
            break
        travelled.append(done)
        rear.append(res.rear_lateral_error_m)
        front.append(res.lateral_error_m)
        accel = pid.update(speed, state.speed, DT)
        new = step(state, accel, res.steer_rad, DT, GEOM, LIMITS, noise, rng)
        done += math.hypot(new.x - state.x, new.y - state.y)
        state = new
    return {"travelled": np.array(travelled), "rear": np.array(rear), "front": np.array(front)}


def settle_distance(travelled: np.ndarray, err: np.ndarray, tol: float) -> float:
    bad = np.nonzero(np.abs(err) >= tol)[0]
    if len(bad) == 0:
        return 0.0
    if bad[-1] + 1 >= len(travelled):
        return math.inf
    return float(travelled[bad[-1] + 1])


def case_offset_start() -> dict[str, Any]:
    path = TrackPath([[0, 0], [40, 0]])
    run = track_at_speed(path, VehicleState(0.0, 1.0, 0.0, 2.0), 2.0)
    rear_d = settle_distance(run["travelled"], run["rear"], 0.1)
    front_d = settle_distance(run["travelled"], run["front"], 0.1)
    return {
        "what": "ego 1 m left of a straight path at 2 m/s",
        "rear_axle_below_0.1m_after_m": round(rear_d, 3),
        "front_axle_below_0.1m_after_m": round(front_d, 3),
        "overshoot_m": round(float(max(0.0, -run["rear"].min())), 4),
        "goal": "lateral error < 0.1 m within 8 m of travel",
        "met": bool(rear_d <= 8.0 and front_d <= 8.0),
    }


def representative_detour() -> np.ndarray:
    """Lane offset of 2 m over 8 m (cosine), 4 m alongside, back over 8 m."""
    x = np.arange(0.0, 40.0, 0.1)
    y = np.zeros_like(x)
    x0, ramp, hold, off = 6.0, 8.0, 4.0, 2.0
    up = (x >= x0) & (x < x0 + ramp)
    y[up] = 0.5 * off * (1 - np.cos(math.pi * (x[up] - x0) / ramp))
    y[(x >= x0 + ramp) & (x < x0 + ramp + hold)] = off
    x1 = x0 + ramp + hold
    down = (x >= x1) & (x < x1 + ramp)
    y[down] = 0.5 * off * (1 + np.cos(math.pi * (x[down] - x1) / ramp))
    yaw = np.arctan2(np.gradient(y), np.gradient(x))
    return np.column_stack([x, y, yaw])


def hybrid_astar_detour() -> tuple[np.ndarray | None, str]:
    """The paper's Fig. 10 situation planned by our Hybrid A*: smoothed if smoothing is
    available on this checkout, else the raw search path (and say so)."""
    try:
        from hybrid_planner.planning.params import PlannerParams
        from hybrid_planner.planning.planner import plan_path
        from hybrid_planner.planning.problem import PlanningProblem
    except ImportError as exc:  # pragma: no cover - depends on the checkout
        return None, f"planner unavailable: {exc}"
    box = OrientedBox((12.0, 10.0), 4.0, 2.0, 0.0)
    problem = PlanningProblem(start=Pose(1.0, 10.0, 0.0), goal=Pose(24.0, 10.0, 0.0),
                              bounds=(0.0, 0.0, 30.0, 20.0), obstacles=(box.corners(),))
    for smoothing in (True, False):
        try:
            result = plan_path(problem, PlannerParams(smoothing=smoothing))
        except ImportError:
            continue
        if result.found:
            kind = "smoothed" if result.smoothed else "raw (unsmoothed)"
            return np.asarray(result.path), f"Hybrid A* {kind}, {len(result.path)} poses"
    return None, "planner found no path"


def detour_case(poses: np.ndarray, label: str, noise: ModelNoise | None = None) -> dict[str, Any]:
    path = TrackPath(poses)
    start = VehicleState(float(poses[0, 0]), float(poses[0, 1]), float(poses[0, 2]), 2.0)
    run = track_at_speed(path, start, 2.0, noise)
    rear = run["rear"]
    rms = math.sqrt(float(np.mean(rear**2)))
    return {
        "path": label,
        "max_abs_curvature_per_m": round(float(np.abs(path.curvature).max()), 4),
        "rms_lateral_error_m": round(rms, 4),
        "max_lateral_error_m": round(float(np.abs(rear).max()), 4),
        "max_front_axle_error_m": round(float(np.abs(run["front"]).max()), 4),
        "goal": "RMS <= 0.1 m, max <= 0.3 m at 2 m/s",
        "met": bool(rms <= 0.1 and float(np.abs(rear).max()) <= 0.3),
    }


def case_speed_step() -> dict[str, Any]:
    pid = PID()
    state = VehicleState(0.0, 0.0, 0.0, 0.0)
    speeds = []
    for _ in range(300):
        state = step(state, pid.update(2.0, state.speed, DT), 0.0, DT, GEOM, LIMITS)
        speeds.append(state.speed)
    v = np.array(speeds)
    overshoot = float(v.max() / 2.0 - 1.0)
    outside = np.nonzero(np.abs(v - 2.0) > 0.1)[0]
    settle = float((outside[-1] + 1) * DT) if len(outside) else 0.0
    return {
        "what": "PID speed step 0 -> 2 m/s",
        "overshoot_pct": round(100 * overshoot, 2),
        "settle_5pct_s": round(settle, 3),
        "rise_10_90_s": round(float((np.argmax(v >= 1.8) - np.argmax(v >= 0.2)) * DT), 3),
        "goal": "settles within 5 %, overshoot <= 10 %",
        "met": bool(overshoot <= 0.10 and abs(v[-1] - 2.0) < 0.1),
    }


def case_standing_object() -> dict[str, Any]:
    path = TrackPath([[0, 0], [40, 0]])
    box = OrientedBox((20.0, 0.0), 2.0, 1.5, 0.0)
    face = np.column_stack([np.full(7, 19.0), np.linspace(-0.75, 0.75, 7)])
    tracker = PathTracker(path, GEOM)
    state = VehicleState(0.0, 0.0, 0.0, 2.0)
    t_stop = math.nan
    for i in range(600):
        cmd = tracker.command(state, DT, face)
        state = step(state, cmd.accel_mps2, cmd.steer_rad, DT, GEOM, LIMITS)
        if state.speed == 0.0 and math.isnan(t_stop):
            t_stop = (i + 1) * DT
    gap = box.center[0] - 0.5 * box.length - (state.x + GEOM.wheelbase)
    d_x1 = VelocityParams().stop_distance_m
    return {
        "what": "standing object on a straight path, approach at 2 m/s",
        "gap_front_axle_m": round(gap, 3),
        "gap_bumper_m": round(gap - GEOM.front_overhang, 3),
        "d_x1_m": d_x1,
        "stopped_after_s": round(t_stop, 2),
        "goal": "stops before it at a gap >= d_x1",
        "met": bool(state.speed == 0.0 and gap >= d_x1),
    }


def case_goal_stop() -> dict[str, Any]:
    tracker = PathTracker(TrackPath([[0, 0], [15, 0]]), GEOM)
    state = VehicleState(0.0, 0.0, 0.0, 0.0)
    for _ in range(600):
        cmd = tracker.command(state, DT)
        state = step(state, cmd.accel_mps2, cmd.steer_rad, DT, GEOM, LIMITS)
    return {"what": "smooth stop at the end of a 15 m path from rest",
            "final_rear_axle_error_m": round(state.x - 15.0, 4), "final_speed_mps": state.speed}


def case_short_goal_stop() -> list[dict[str, Any]]:
    """The forward-only goal stop on a short path, where the PID's integral from the run-up is
    still there at the goal (kept as it was; paths with cusps drop it on the stop profile)."""
    out = []
    for speed in (1.0, 2.0):
        tracker = PathTracker(TrackPath([[0, 0], [3.05, 0]]), GEOM)
        state = VehicleState(0.0, 0.0, 0.0, 0.0)
        for _ in range(600):
            cmd = tracker.command(state, DT, preferred_speed_mps=speed)
            state = step(state, cmd.accel_mps2, cmd.steer_rad, DT, GEOM, LIMITS)
        out.append({"what": f"forward-only goal stop, 3.05 m path from rest at {speed} m/s",
                    "final_rear_axle_error_m": round(state.x - 3.05, 4)})
    return out


def call_times() -> dict[str, float]:
    poses = representative_detour()
    path = TrackPath(poses)
    state = VehicleState(10.0, 0.5, 0.1, 2.0)
    rng = np.random.default_rng(0)
    points = np.column_stack([rng.uniform(0, 40, 360), rng.uniform(-5, 5, 360)])
    out: dict[str, float] = {}
    for name, fn in {
        "project_us": lambda: path.project(12.0, 1.0, 10.0),
        "stanley_steer_us": lambda: stanley_steer(state, GEOM, path, hint_s=10.0),
        "plan_velocity_360_points_us": lambda: plan_velocity(
            state, GEOM, path, points, hint_s=12.0),
    }.items():
        fn()
        n = 300
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        out[name] = round(1e6 * (time.perf_counter() - t0) / n, 1)
    return out


# ------------------------------------------------------------------------------- reverse
REVERSE_LIMITS = VehicleLimits(max_reverse_speed_mps=3.0)  # above the controller's 1 m/s


def reverse_offset(law: str, speed: float) -> dict[str, Any]:
    """Backing along a straight line from 0.8 m beside it. ``virtual``: our law (Stanley at
    the virtual axle L behind the rear axle, in the travel frame); ``rear_axle``: Stanley at
    the rear axle itself with the heading flipped, for comparison."""
    xs = np.linspace(0.0, -40.0, 161)
    path = DrivingPath(np.column_stack([xs, 0 * xs, 0 * xs]))
    seg = path.segments[0].path
    state = VehicleState(0.0, 0.8, 0.0, 0.0)
    tracker, pid = PathTracker(path, GEOM), PID()
    errs, dist, done = [], [], 0.0
    while done < 30.0:
        t = to_travel_frame(state, -1)
        if law == "rear_axle":
            pr = seg.project(t.x, t.y)
            e = pr.lateral
            delta = float(wrap_angle(pr.yaw - t.yaw)) + math.atan2(-2.5 * e, 0.5 + t.speed)
            steer = -min(max(delta, -math.pi / 4), math.pi / 4)
        else:
            cmd = tracker.command(state, DT, preferred_speed_mps=speed, goal_s=1e9)
            e, steer = cmd.lateral_error_m, cmd.steer_rad
        errs.append(e)
        dist.append(done)
        new = step(state, -pid.update(speed, t.speed, DT), steer, DT, GEOM, REVERSE_LIMITS)
        done += math.hypot(new.x - state.x, new.y - state.y)
        state = new
    err, travelled = np.array(errs) * np.sign(errs[0]), np.array(dist)
    return {"law": law, "speed_mps": speed,
            "overshoot_m": round(float(max(0.0, -err.min())), 4),
            "below_0.1m_after_m": round(settle_distance(travelled, err, 0.1), 3),
            "max_error_after_20m_m": round(float(np.abs(err[travelled > 20.0]).max()), 4)}


def drive_driving_path(path: DrivingPath, start: VehicleState, geom: VehicleGeometry,
                       v_pref: float, limits: VehicleLimits = REVERSE_LIMITS,
                       noise: ModelNoise | None = None,
                       params: TrackerParams | None = None) -> dict[str, Any]:
    """The tracker on the vehicle model along ``path`` until it stands at the goal."""
    tracker = PathTracker(path, geom, params, limits=limits)
    rng = np.random.default_rng(0)
    state, rows = start, []
    for _ in range(int(300 / DT)):
        cmd = tracker.command(state, DT, preferred_speed_mps=v_pref)
        rows.append((state.x, state.y, state.yaw, state.speed, cmd.segment,
                     cmd.lateral_error_m, cmd.distance_to_cusp_m))
        last = cmd.segment == len(path.segments) - 1
        if (last and cmd.velocity.limit == "goal" and cmd.target_speed_mps == 0.0
                and state.speed == 0.0):
            break
        state = step(state, cmd.accel_mps2, cmd.steer_rad, DT, geom, limits, noise, rng)
    a = np.array(rows)
    seg_idx = a[:, 4].astype(int)
    segments = []
    for k, seg in enumerate(path.segments):
        m = seg_idx == k
        lat = a[m, 5]
        row: dict[str, Any] = {
            "direction": seg.direction, "length_m": round(seg.length, 3),
            "rms_lateral_error_m": round(math.sqrt(float(np.mean(lat**2))), 4),
            "max_lateral_error_m": round(float(np.abs(lat).max()), 4),
            "max_abs_speed_mps": round(float(np.abs(a[m, 3]).max()), 4)}
        if seg.ends_at_cusp:
            first_next = int(np.argmax(seg_idx == k + 1))
            cusp = seg.poses[-1]
            row["speed_at_cusp_mps"] = round(float(a[first_next, 3]), 4)
            row["cusp_position_error_m"] = round(
                math.hypot(a[first_next, 0] - cusp[0], a[first_next, 1] - cusp[1]), 4)
            # along the path: > 0 past the cusp, < 0 short of it (the step before the switch)
            row["cusp_overshoot_m"] = round(-float(a[first_next - 1, 6]), 4)
        segments.append(row)
    goal = path.poses[-1]
    rev = np.isin(seg_idx, [k for k, s in enumerate(path.segments) if s.direction == -1])
    return {
        "segments": segments,
        "goal_position_error_m": round(math.hypot(state.x - goal[0], state.y - goal[1]), 4),
        "goal_heading_error_deg": round(math.degrees(abs(wrap_angle(state.yaw - goal[2]))), 3),
        "max_reverse_speed_mps": round(float(np.abs(a[rev, 3]).max()) if rev.any() else 0.0, 4),
        "direction_changes": tracker.direction_changes,
        "driven_s": round(len(a) * DT, 2),
        "poses": a[:, :3],
    }


def reverse_case(name: str, path: DrivingPath, start: VehicleState, geom: VehicleGeometry,
                 v_pref: float, obstacles: list[np.ndarray],
                 limits: VehicleLimits = REVERSE_LIMITS,
                 noise: ModelNoise | None = None,
                 params: TrackerParams | None = None) -> dict[str, Any]:
    import shapely
    from shapely.geometry import Polygon

    run = drive_driving_path(path, start, geom, v_pref, limits, noise, params)
    poses = run.pop("poses")
    collided = False
    if obstacles:
        feet = shapely.polygons(geom.corners(poses[:, 0], poses[:, 1], poses[:, 2]))
        walls = shapely.union_all([Polygon(p) for p in obstacles])
        collided = bool(np.any(shapely.intersects(feet, walls)))
    rev = [s for s in run["segments"] if s["direction"] == -1]
    met = (run["goal_position_error_m"] <= 0.15 and run["goal_heading_error_deg"] <= 3.0
           and run["max_reverse_speed_mps"] <= VelocityParams().max_reverse_speed_mps + 1e-9
           and all(abs(s.get("speed_at_cusp_mps", 0.0)) <= 0.01 for s in run["segments"])
           and all(abs(s.get("cusp_overshoot_m", 0.0)) <= 0.01 for s in run["segments"])
           and all(s["max_lateral_error_m"] <= 0.3 for s in run["segments"]) and not collided)
    if noise is not None:
        # Speed noise is added to the plant's speed after the controller: the reverse bound
        # and the final (forward, unchanged) goal stop are measured, not goals here.
        return {"path": name, "word": repr(path), **run, "goal": "(measured only)",
                "met": None}
    return {"path": name, "word": repr(path), **run, "footprint_collision": collided,
            "goal": "goal within 0.15 m / 3 deg, standing within 0.01 m of every cusp, "
                    "reverse <= 1 m/s, "
                    "max lateral error <= 0.3 m per segment, no collision",
            "met": bool(met), "reverse_rms_lateral_error_m": [s["rms_lateral_error_m"]
                                                             for s in rev]}


def reverse_cases() -> dict[str, Any]:
    from hybrid_planner.convert.tpcap import convert_tpcap
    from hybrid_planner.planning.api import plan
    from hybrid_planner.planning.curves import CurvePath
    from hybrid_planner.planning.planner import warm_up
    from hybrid_planner.planning.reeds_shepp import reeds_shepp_path

    out: dict[str, Any] = {
        "offset_start": [reverse_offset(law, v) for v in (0.5, 1.0)
                         for law in ("virtual", "rear_axle")]}
    radius = 4.0
    th = np.linspace(0.0, -1.5 * math.pi, 541)
    circle = DrivingPath(np.column_stack([radius * np.sin(th), radius * (1 - np.cos(th)), th]))
    run = drive_driving_path(circle, VehicleState(0.0, 0.0, 0.0, 0.0), GEOM, 1.0)
    run.pop("poses")
    out["circle_r4_backwards"] = {k: run[k] for k in ("segments", "goal_position_error_m")}
    r_rs = 1.5 * GEOM.wheelbase
    curve: CurvePath = reeds_shepp_path((0.0, 0.0, 0.0), (0.0, 1.0, math.pi), r_rs)
    poses, dirs = curve.sample((0.0, 0.0, 0.0), 0.1)
    turn = DrivingPath(poses, dirs)
    rate_limited = VehicleLimits(max_reverse_speed_mps=3.0, max_steer_rate_deg_s=45.0)
    rest = VehicleState(0.0, 0.0, 0.0, 0.0)
    label = f"Reeds-Shepp turn-around {curve.word}, R = {r_rs} m"
    cases = [
        reverse_case(label, turn, rest, GEOM, 1.5, []),
        reverse_case(label + ", model noise 1 deg / 0.05 m/s", turn, rest, GEOM, 1.5, [],
                     noise=ModelNoise(steering_noise_deg=1.0, speed_noise_mps=0.05)),
        reverse_case(label + ", steering rate 45 deg/s", turn, rest, GEOM, 1.5, [],
                     rate_limited),
        reverse_case(label + ", steering rate 45 deg/s, no wait at the cusps", turn, rest,
                     GEOM, 1.5, [], rate_limited,
                     params=TrackerParams(cusp_steer_tolerance_deg=90.0)),
    ]
    warm_up()
    root = Path(__file__).resolve().parent / "data" / "tpcap"
    for name in ("Case2", "Case3"):
        scenario = convert_tpcap(root / f"{name}.csv")
        result = plan(scenario, reverse=True, time_limit_s=10.0)
        if not result.found:
            cases.append({"path": f"TPCAP {name}", "planned": result.status.value})
            continue
        s = scenario.ego.pose
        cases.append(reverse_case(f"TPCAP {name} (Hybrid A*, reverse allowed)",
                                  DrivingPath.from_plan(result),
                                  VehicleState(s.x, s.y, s.yaw, 0.0), scenario.ego.vehicle,
                                  scenario.ego.desired_speed,
                                  list(scenario.obstacle_polygons)))
    out["paths_with_cusps"] = cases
    return out


def plan_curvature(path: DrivingPath, wheelbase: float) -> dict[str, float]:
    """The largest |d yaw / d s| between consecutive planned poses, against the vehicle's
    tan(45 deg) / L: a plan above it cannot be followed exactly by any controller."""
    worst = 0.0
    for seg in path.segments:
        poses = np.asarray(seg.poses)
        ds = np.hypot(*np.diff(poses[:, :2], axis=0).T)
        dyaw = np.abs(np.asarray(wrap_angle(np.diff(poses[:, 2]))))
        ok = ds > 1e-6
        if ok.any():
            worst = max(worst, float((dyaw[ok] / ds[ok]).max()))
    return {"plan_max_curvature_per_m": round(worst, 3),
            "vehicle_max_curvature_per_m": round(1.0 / wheelbase, 3)}


def reverse_tpcap_all(time_limit_s: float = 10.0) -> list[dict[str, Any]]:
    """Every TPCAP case planned with reverse allowed (``time_limit_s`` per plan) and driven
    closed loop: ``--tpcap-all`` (a few minutes)."""
    from hybrid_planner.convert.tpcap import convert_tpcap
    from hybrid_planner.planning.api import plan
    from hybrid_planner.planning.planner import warm_up

    warm_up()
    root = Path(__file__).resolve().parent / "data" / "tpcap"
    rows: list[dict[str, Any]] = []
    for i in range(1, 21):
        scenario = convert_tpcap(root / f"Case{i}.csv")
        result = plan(scenario, reverse=True, time_limit_s=time_limit_s)
        if not result.found:
            rows.append({"path": f"TPCAP Case{i}", "planned": result.status.value})
            continue
        s = scenario.ego.pose
        path = DrivingPath.from_plan(result)
        row = reverse_case(f"TPCAP Case{i}", path, VehicleState(s.x, s.y, s.yaw, 0.0),
                           scenario.ego.vehicle, scenario.ego.desired_speed,
                           list(scenario.obstacle_polygons))
        row.update(plan_curvature(path, scenario.ego.vehicle.wheelbase))
        rows.append(row)
    return rows


def main() -> int:
    astar, label = hybrid_astar_detour()
    detours = [detour_case(representative_detour(), "representative: 2 m offset over 8 m")]
    if astar is not None:
        detours.insert(0, detour_case(astar, label))
    noisy = detour_case(representative_detour(), "representative, noise 1 deg / 0.05 m/s",
                        ModelNoise(steering_noise_deg=1.0, speed_noise_mps=0.05))
    report = {
        "offset_start": case_offset_start(),
        "detour": detours,
        "detour_with_model_noise": noisy,
        "speed_step": case_speed_step(),
        "standing_object": case_standing_object(),
        "goal_stop": case_goal_stop(),
        "goal_stop_short_path": case_short_goal_stop(),
        "call_times": call_times(),
        "reverse": reverse_cases(),
    }
    if astar is None:
        report["detour_note"] = label
    if "--tpcap-all" in sys.argv[1:]:
        report["reverse_tpcap_all"] = reverse_tpcap_all()
    json.dump(report, sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
