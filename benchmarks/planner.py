"""Planner benchmark: plan time, expansions, length and clearance per layout, the comparison
with PythonRobotics' published timings, the weight sweep, the fallback and narrow-gap cases,
the closed loop's plan times, and the compile / cache-load time of the numba kernels. Prints
one JSON object.

    python benchmarks/planner.py [--repeats 3] [--generated 20] [--plot] [--no-compile]
                                 [--only all|layouts|worlds|cpu] [--worlds 20 50 100 200 400]
                                 [--pythonrobotics DIR]

Timings are wall clock (``time_s``, per step in ``steps_s``) and this thread's CPU time
(``cpu_s``: what a plan costs on an idle core when the machine is shared; compare ratios
within one run). ``world_scaling`` plans across square worlds with one 2 m box per
100 m^2 (``scattered_world``). ``--only cpu``: only the thread CPU time of whole plans on
the 20 m x 20 m layouts (and the PythonRobotics ratios), quick enough to run alternately with
an older tree (``PYTHONPATH=/tmp/old/src python benchmarks/planner.py --only cpu``) so that
both are measured under the same load. ``--plot`` writes
docs/img/planner_weight_sweep.png (matplotlib is used here only).

``--pythonrobotics DIR`` (a checkout of PythonRobotics, which is not a package: its Hybrid A*
is imported from ``DIR/PathPlanning/HybridAStar``) times its planner on the peer layouts b, c,
d in the same run as ours, alternating call by call, in the same clock (this thread's CPU
time), with the settings of the stored timings (``PR_SETTINGS``, benchmarks/data/README.md)
and reports both medians and their ratio (``python_robotics_side_by_side``). Nothing of
PythonRobotics is copied here: the option drives the user's own files.
"""

from __future__ import annotations

import argparse
import hashlib
import itertools
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

import hybrid_planner as hp
from hybrid_planner.planning import PlannerParams, plan_path, warm_up
from hybrid_planner.planning.api import params_for, problem_from_scenario
from hybrid_planner.planning.collision import clear_field_cache
from hybrid_planner.scenario.generate import generate_scenarios

ROOT = Path(__file__).resolve().parents[1]
PEER = ROOT / "benchmarks" / "data" / "peer"
# PythonRobotics' Hybrid A*, paper-like settings: (time s, length m), benchmarks/data/README.md
PYTHON_ROBOTICS = {"b_center_rect": (0.042, 18.73), "c_parking_uturn": (0.097, 32.62),
                   "d_parking_slot": (0.055, 10.33)}
WEIGHTS = (1.0, 1.2, 1.5, 2.0, 3.0, 5.0)
# The setup of the stored timings ("paper-like", benchmarks/data/README.md): 1 m cells, 45 deg
# maximum steering and 5 steering values (its planner adds straight ahead, forwards and in
# reverse); its other settings as shipped (15 deg heading bins, 0.1 m motion resolution, its
# costs). Its car is set to the layout's vehicle (3.0 m x 1.6 m, 2.5 m ahead of the rear
# axle, wheelbase 2 m for b, c, d). The obstacles reach it as points (its only input): every
# polygon edge, boundary and side of the bounds sampled every PR_POINT_SPACING_M.
PR_SETTINGS = {"XY_GRID_RESOLUTION": 1.0, "N_STEER": 5, "MAX_STEER_DEG": 45.0}
PR_POINT_SPACING_M = 0.1
PR_LAYOUTS = ("b_center_rect", "c_parking_uturn", "d_parking_slot")


def _clearance(problem: Any, path: np.ndarray) -> float:
    """Exact smallest distance (m) between the footprint along the path and any obstacle or
    boundary (shapely)."""
    from shapely import affinity
    from shapely.geometry import LineString, Polygon, box
    from shapely.ops import unary_union

    things = [Polygon(p) for p in problem.obstacles] + [LineString(b) for b in problem.boundaries]
    if not things:
        return float("inf")
    world = unary_union(things)
    v = problem.vehicle
    base = box(-v.rear_overhang, -0.5 * v.width, v.length - v.rear_overhang, 0.5 * v.width)
    best = float("inf")
    for x, y, yaw in path[:: max(1, len(path) // 200)]:
        fp = affinity.translate(affinity.rotate(base, yaw, origin=(0, 0), use_radians=True), x, y)
        best = min(best, fp.distance(world))
    return best


STEPS = {"rasterise": "setup_rasterise_s", "distance_field": "setup_distance_s",
         "checker": "setup_field_s", "heuristic": "setup_holonomic_s",
         "passage": "setup_passage_s", "search": "search_s", "smooth": "smoothing_s"}


def _run(problem: Any, params: PlannerParams, repeats: int) -> dict[str, Any]:
    """Median over ``repeats`` plans: wall time, this thread's CPU time (what the plan costs
    on an idle core when the machine is shared) and each step's wall time (``steps_s``:
    rasterise and distance_field are the whole-grid field at set-up, 0 when it is computed
    in tiles as the search looks; checker is the whole checker set-up including them)."""
    times, cpu, results = [], [], []
    for _ in range(repeats):
        clear_field_cache()  # cold plans: no field of an earlier repeat reused
        c = time.thread_time()
        result = plan_path(problem, params)
        cpu.append(time.thread_time() - c)
        times.append(result.plan_time_s)
        results.append(result)
    result = results[-1]
    steps = {name: round(statistics.median(r.timings.get(key, 0.0) for r in results), 6)
             for name, key in STEPS.items()}
    steps["total"] = round(statistics.median(times), 6)
    out: dict[str, Any] = {"status": result.status.value, "time_s": statistics.median(times),
                           "cpu_s": statistics.median(cpu), "steps_s": steps,
                           "expanded_nodes": result.expanded_nodes,
                           "fallback": result.fallback,
                           "fallback_pass": result.fallback_pass}
    if result.found:
        out["length_m"] = round(result.length_m, 3)
        out["direction_changes"] = result.direction_changes
        out["smoothed"] = result.smoothed
        out["consistent"] = result.consistent
        out["path_sha1"] = hashlib.sha1(np.ascontiguousarray(result.path).tobytes()).hexdigest()
        out["timings_s"] = {k: round(v, 5) for k, v in result.timings.items()}
    return out


def scattered_world(side: float, seed: int = 0) -> Any:
    """A square world of ``side`` m with one 2 m box per 100 m^2 (uniform, none within 5 m of
    start or goal) and the route across it, from (2, side / 2) to (side - 4, side / 2)."""
    from hybrid_planner.geometry import Pose
    from hybrid_planner.planning import PlanningProblem

    rng = np.random.default_rng(seed)
    start, goal = Pose(2.0, side / 2, 0.0), Pose(side - 4.0, side / 2, 0.0)
    boxes: list[np.ndarray] = []
    while len(boxes) < round(side * side / 100.0):
        cx, cy = rng.uniform(1.0, side - 1.0, 2)
        if min(math.hypot(cx - p.x, cy - p.y) for p in (start, goal)) >= 5.0:
            boxes.append(np.array([[cx - 1, cy - 1], [cx + 1, cy - 1], [cx + 1, cy + 1],
                                   [cx - 1, cy + 1]]))
    return PlanningProblem(start=start, goal=goal, bounds=(0.0, 0.0, side, side),
                           obstacles=tuple(boxes))


def _world_scaling(sides: list[float], repeats: int) -> dict[str, Any]:
    """Cost against the world's size: the scattered worlds with the default parameters but a
    10 s deadline (a shared machine's wall clock must not turn a found path into a TIMEOUT:
    the times are what is measured; ``path_sha1`` shows the path is the same)."""
    return {f"{side:g}m": _run(scattered_world(side), PlannerParams(time_limit_s=10.0),
                               repeats) for side in sides}


def _summary(values: list[float]) -> dict[str, float]:
    if not values:
        return {}
    a = np.asarray(values)
    return {"p50": float(np.percentile(a, 50)), "p95": float(np.percentile(a, 95)),
            "max": float(a.max()), "count": len(values)}


def _compile_times() -> dict[str, float]:
    """Seconds to import the planner and run ``warm_up`` in a fresh interpreter: with an empty
    numba cache (everything compiled) and again with that cache filled (loaded)."""
    code = ("import time; t = time.perf_counter(); "
            "from hybrid_planner.planning import warm_up; t1 = time.perf_counter(); warm_up(); "
            "print(t1 - t, time.perf_counter() - t1)")
    out: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for label in ("cold_cache", "warm_cache"):
            res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                                 text=True, check=True)
            imp, warm = (float(v) for v in res.stdout.split())
            out[f"import_s_{label}"] = round(imp, 3)
            out[f"warm_up_s_{label}"] = round(warm, 3)
    return out


def _closed_loop() -> dict[str, Any]:
    """Outcome and plan times of the closed loop on the round-2 regression scenarios."""
    rows = {}
    for rel in ("examples/fig10_unstructured.yaml", "examples/fig11_semistructured.yaml",
                "examples/suite/lane_obstacle.yaml", "examples/suite/wall.yaml"):
        res = hp.simulate(hp.load_scenario(ROOT / rel)).to_dict()
        rows[Path(rel).stem] = {"outcome": res["outcome"], "replans": res["replans"],
                                "plan_time_s": res["plan_time_s"]}
    return rows


def _narrow_cases(repeats: int) -> dict[str, Any]:
    """One-shot plans where the paper's primitives fail or a gap is about the car's width."""
    from hybrid_planner.geometry import Pose
    from hybrid_planner.planning import PlanningProblem

    def wall(gap: float, centre: float) -> Any:
        low = np.array([[9, 0], [10, 0], [10, centre - gap / 2], [9, centre - gap / 2]])
        high = np.array([[9, centre + gap / 2], [10, centre + gap / 2], [10, 20], [9, 20]])
        return PlanningProblem(start=Pose(2.0, 10.0, 0.0), goal=Pose(16.0, 10.0, 0.0),
                               bounds=(0, 0, 20, 20), obstacles=(low.astype(float),
                                                                 high.astype(float)))

    lane = problem_from_scenario(hp.load_scenario(ROOT / "examples/suite/lane_obstacle.yaml"))
    cases = {"lane_obstacle": lane, "wall_gap_1.3m": wall(1.3, 10.0),
             "wall_gap_1.95m_offset": wall(1.95, 14.0), "wall_gap_2.1m_offset": wall(2.1, 14.0)}
    out = {}
    for name, problem in cases.items():
        out[name] = {"default": _run(problem, PlannerParams(), repeats),
                     "no_fallback": _run(problem, PlannerParams(fallback=False), repeats)}
    return out


def _semistructured_completeness(count: int) -> dict[str, Any]:
    """One-shot plans on generated semistructured layouts (seeds 0 and 2): how many each pass
    set finds, forward only, and with reversing allowed (docs/planner.md, round 3)."""
    scenarios = [sc for seed in (0, 2) for sc in generate_scenarios(
        "semistructured", count if seed == 0 else 3 * count, seed=seed)]
    configs: dict[str, dict[str, Any]] = {
        "paper_set_only": {"fallback": False},
        "one_finer_pass": {"fallback_passes": 1},
        "two_finer_passes (default)": {},
        "reverse": {"reverse": True},
    }
    out: dict[str, Any] = {"layouts": len(scenarios)}
    for label, overrides in configs.items():
        rows = [plan_path(problem_from_scenario(sc), params_for(sc, **overrides))
                for sc in scenarios]
        times = [r.plan_time_s for r in rows]
        out[label] = {"found": sum(r.found for r in rows), "time_s": _summary(times),
                      "by_pass": [sum(1 for r in rows if r.found and r.fallback_pass == k)
                                  for k in range(3)],
                      "missed": [sc.name for sc, r in zip(scenarios, rows, strict=True)
                                 if not r.found]}
    return out


def _cpu_only(layouts: dict[str, Any], repeats: int) -> dict[str, Any]:
    """Median thread CPU time (s) of whole plans (``plan_path``, smoothing included, the
    distance-field cache cleared before each) on the 20 m x 20 m layouts (the generated ones
    and peer b, c, d), their median, and PythonRobotics' published time over ours."""
    names = [n for n in layouts if n.split("_")[0] in ("b", "c", "d") or "-s" in n]
    rows: dict[str, Any] = {}
    for name in names:
        sc = layouts[name]
        problem, params = problem_from_scenario(sc), params_for(sc)
        cpu = []
        for _ in range(repeats):
            clear_field_cache()
            c = time.thread_time()
            result = plan_path(problem, params)
            cpu.append(time.thread_time() - c)
        rows[name] = {"cpu_s": statistics.median(cpu), "status": result.status.value,
                      "expanded_nodes": result.expanded_nodes,
                      "path_sha1": hashlib.sha1(np.ascontiguousarray(
                          result.path).tobytes()).hexdigest() if result.found else None}
    return {"per_layout": rows,
            "median_cpu_s": statistics.median(r["cpu_s"] for r in rows.values()),
            "python_robotics_over_ours_cpu": {
                name: round(pr_time / rows[name]["cpu_s"], 2)
                for name, (pr_time, _) in PYTHON_ROBOTICS.items() if name in rows}}


def _obstacle_points(problem: Any, spacing: float) -> tuple[list[float], list[float]]:
    """The problem's obstacles as the points PythonRobotics takes: the sides of the bounds,
    every polygon edge and boundary segment sampled every ``spacing`` m (each edge from its
    first end, the closing vertex left to the next edge), and the problem's points."""
    x0, y0, x1, y1 = problem.bounds
    chains = [(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]), True)]
    chains += [(np.asarray(p, dtype=float), True) for p in problem.obstacles]
    chains += [(np.asarray(b, dtype=float), False) for b in problem.boundaries]
    ox: list[float] = []
    oy: list[float] = []
    for ring, closed in chains:
        ends = np.vstack([ring, ring[:1]]) if closed else ring
        for a, b in itertools.pairwise(ends):
            n = max(1, math.ceil(float(np.hypot(*(b - a))) / spacing))
            for t in np.arange(n) / n:
                ox.append(float(a[0] + t * (b[0] - a[0])))
                oy.append(float(a[1] + t * (b[1] - a[1])))
        if not closed:
            ox.append(float(ends[-1, 0]))
            oy.append(float(ends[-1, 1]))
    if problem.points is not None:
        for x, y in np.asarray(problem.points, dtype=float):
            ox.append(float(x))
            oy.append(float(y))
    return ox, oy


def load_python_robotics(checkout: Path) -> Any:
    """PythonRobotics' Hybrid A* module from a checkout (``DIR/PathPlanning/HybridAStar``,
    whose files import each other by plain module names, so that folder goes on the path)."""
    import importlib

    folder = Path(checkout) / "PathPlanning" / "HybridAStar"
    if not (folder / "hybrid_a_star.py").is_file():
        raise FileNotFoundError(f"{folder / 'hybrid_a_star.py'}: no PythonRobotics Hybrid A* "
                                "there (--pythonrobotics takes the checkout's root)")
    sys.path.insert(0, str(folder))
    return importlib.import_module("hybrid_a_star")


def _configure_python_robotics(module: Any, vehicle: Any) -> None:
    """PR_SETTINGS and the layout's car in the module globals the planner reads (its
    ``car`` module's geometry, and ``move``'s wheelbase, a default argument)."""
    import importlib

    car = importlib.import_module("car")
    steer = math.radians(PR_SETTINGS["MAX_STEER_DEG"])
    front, rear = vehicle.length - vehicle.rear_overhang, vehicle.rear_overhang
    car.WB, car.W, car.LF, car.LB, car.MAX_STEER = (vehicle.wheelbase, vehicle.width, front,
                                                    rear, steer)
    car.BUBBLE_DIST = 0.5 * (front - rear)
    car.BUBBLE_R = math.hypot(0.5 * (front + rear), 0.5 * vehicle.width)
    car.VRX = [front, front, -rear, -rear, front]
    car.VRY = [vehicle.width / 2, -vehicle.width / 2, -vehicle.width / 2, vehicle.width / 2,
               vehicle.width / 2]
    car.move.__defaults__ = (vehicle.wheelbase,)
    module.WB, module.MAX_STEER, module.BUBBLE_R = car.WB, steer, car.BUBBLE_R
    module.XY_GRID_RESOLUTION = PR_SETTINGS["XY_GRID_RESOLUTION"]
    module.N_STEER = PR_SETTINGS["N_STEER"]
    module.show_animation = False


def python_robotics_side_by_side(checkout: Path, layouts: dict[str, Any],
                                 repeats: int) -> dict[str, Any]:
    """PythonRobotics' Hybrid A* and ours on the peer layouts b, c, d, alternating call by
    call (each layout: ours cold, then its planner, ``repeats`` times), both in this thread's
    CPU time: the medians, PythonRobotics' over ours, its expansions (calls of its analytic
    expansion, one per node expanded) and the path lengths."""
    import contextlib
    import io

    module = load_python_robotics(checkout)
    expansions = [0]
    analytic = module.update_node_with_analytic_expansion

    def counted(*args: Any) -> Any:
        expansions[0] += 1
        return analytic(*args)

    module.update_node_with_analytic_expansion = counted
    rows: dict[str, Any] = {}
    try:
        for name in PR_LAYOUTS:
            if name not in layouts:
                continue
            sc = layouts[name]
            problem, params = problem_from_scenario(sc), params_for(sc)
            _configure_python_robotics(module, problem.vehicle)
            ox, oy = _obstacle_points(problem, PR_POINT_SPACING_M)
            s, g = problem.start, problem.goal
            ours, theirs = [], []
            result = pr_path = None
            for _ in range(repeats):
                clear_field_cache()
                c = time.thread_time()
                result = plan_path(problem, params)
                ours.append(time.thread_time() - c)
                expansions[0] = 0
                with contextlib.redirect_stdout(io.StringIO()):  # it prints "path found"
                    c = time.thread_time()
                    pr_path = module.hybrid_a_star_planning(
                        [s.x, s.y, s.yaw], [g.x, g.y, g.yaw], list(ox), list(oy),
                        PR_SETTINGS["XY_GRID_RESOLUTION"], module.YAW_GRID_RESOLUTION)
                    theirs.append(time.thread_time() - c)
            xs = np.asarray(getattr(pr_path, "x_list", []), dtype=float)
            ys = np.asarray(getattr(pr_path, "y_list", []), dtype=float)
            pr_len = float(np.hypot(np.diff(xs), np.diff(ys)).sum()) if len(xs) > 1 else None
            ours_s, theirs_s = statistics.median(ours), statistics.median(theirs)
            rows[name] = {
                "ours_cpu_s": round(ours_s, 6), "python_robotics_cpu_s": round(theirs_s, 6),
                "python_robotics_over_ours": round(theirs_s / ours_s, 2),
                "ours_status": result.status.value if result else None,
                "ours_length_m": round(result.length_m, 3) if result and result.found
                else None,
                "python_robotics_length_m": None if pr_len is None else round(pr_len, 3),
                "python_robotics_expansions": expansions[0],
                "python_robotics_stored_time_s": PYTHON_ROBOTICS[name][0],
            }
    finally:
        module.update_node_with_analytic_expansion = analytic
    return {"checkout": str(checkout), "settings": dict(PR_SETTINGS),
            "point_spacing_m": PR_POINT_SPACING_M, "repeats": repeats, "clock": "thread CPU",
            "per_layout": rows}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--generated", type=int, default=20, help="generated 20 x 20 m layouts")
    ap.add_argument("--plot", action="store_true")
    ap.add_argument("--no-compile", action="store_true",
                    help="skip the (~10 s) measurement of numba's compile time")
    ap.add_argument("--worlds", type=float, nargs="*", default=[20, 50, 100, 200, 400],
                    help="sides (m) of the scattered worlds of the scaling case")
    ap.add_argument("--only", choices=("all", "layouts", "worlds", "cpu"), default="all",
                    help="layouts: the per-layout table and the PythonRobotics comparison; "
                         "cpu: whole-plan CPU time on the 20 m layouts only")
    ap.add_argument("--pythonrobotics", type=Path, metavar="DIR",
                    help="a PythonRobotics checkout: time its Hybrid A* on peer b, c, d "
                         "alternating with ours (python_robotics_side_by_side)")
    args = ap.parse_args()
    if args.pythonrobotics is not None and not (
            args.pythonrobotics / "PathPlanning" / "HybridAStar" / "hybrid_a_star.py").is_file():
        print(f"{args.pythonrobotics}: --pythonrobotics: no "
              "PathPlanning/HybridAStar/hybrid_a_star.py there", file=sys.stderr)
        return 2
    kernels = {} if args.no_compile or args.only != "all" else _compile_times()
    t0 = time.perf_counter()
    warm_up()
    kernels["warm_up_in_process_s"] = round(time.perf_counter() - t0, 3)
    if args.only == "worlds":
        json.dump({"world_scaling": _world_scaling(args.worlds, args.repeats)}, sys.stdout,
                  indent=1)
        sys.stdout.write("\n")
        return 0

    layouts: dict[str, Any] = {}
    for path in (sorted((ROOT / "examples").glob("*.yaml")) if args.only == "all" else []) \
            + sorted(PEER.glob("*.yaml")):
        layouts[path.stem] = hp.load_scenario(path)
    generated = {}
    for env in ("unstructured", "semistructured"):
        for sc in generate_scenarios(env, args.generated // 2, seed=0):
            generated[sc.name] = sc
    layouts.update(generated)
    side_by_side = {} if args.pythonrobotics is None else {
        "python_robotics_side_by_side": python_robotics_side_by_side(
            args.pythonrobotics, layouts, args.repeats)}
    if args.only == "cpu":
        json.dump({**_cpu_only(layouts, args.repeats), **side_by_side}, sys.stdout, indent=1)
        sys.stdout.write("\n")
        return 0

    per_layout: dict[str, Any] = {}
    for name, sc in layouts.items():
        problem = problem_from_scenario(sc)
        params = params_for(sc)
        full = _run(problem, params, args.repeats)
        search = _run(problem, params.replace(smoothing=False), args.repeats)
        entry = {"full": full, "search_only": search}
        if full["status"] == "FOUND":
            entry["clearance_m"] = round(_clearance(problem, np.asarray(
                plan_path(problem, params).path)), 3)
        per_layout[name] = entry

    def stats_of(names: list[str], key: str, field: str = "time_s") -> dict[str, float]:
        return _summary([per_layout[n][key][field] for n in names])

    def steps_of(names: list[str]) -> dict[str, float]:
        """Median of each step over the layouts (full plans)."""
        return {step: float(np.median([per_layout[n]["full"]["steps_s"][step]
                                       for n in names]))
                for step in (*STEPS, "total")}

    gen_names = list(generated)
    twenty = gen_names + [n for n in per_layout if n.split("_")[0] in ("b", "c", "d")]
    comparison = {}
    for name, (pr_time, pr_len) in PYTHON_ROBOTICS.items():
        e = per_layout.get(name)
        if e is None:
            continue
        comparison[name] = {
            "python_robotics_time_s": pr_time, "python_robotics_length_m": pr_len,
            "ours_full_time_s": e["full"]["time_s"], "ours_search_only_time_s":
                e["search_only"]["time_s"], "ours_full_cpu_s": e["full"]["cpu_s"],
            "ours_length_m": e["full"].get("length_m"),
            "speedup_full": round(pr_time / e["full"]["time_s"], 2),
            "speedup_full_cpu": round(pr_time / e["full"]["cpu_s"], 2),
            "speedup_search_only": round(pr_time / e["search_only"]["time_s"], 2),
            "length_ratio": round(e["full"].get("length_m", float("nan")) / pr_len, 3),
        }

    twenty_summary = {"layouts": len(twenty), "full": stats_of(twenty, "full"),
                      "full_cpu": stats_of(twenty, "full", "cpu_s"),
                      "search_only": stats_of(twenty, "search_only"),
                      "steps_s_median": steps_of(twenty)}
    if args.only == "layouts":
        json.dump({"kernels": kernels, "per_layout": per_layout, "all_20m": twenty_summary,
                   "python_robotics": comparison, **side_by_side}, sys.stdout, indent=1)
        sys.stdout.write("\n")
        return 0

    sweep_names = [n for n in ("b_center_rect", "c_parking_uturn", "d_parking_slot")
                   if n in layouts] + gen_names[:10]
    sweep = []
    for w in WEIGHTS:
        rows = []
        for name in sweep_names:
            sc = layouts[name]
            params = params_for(sc, weight=w, smoothing=False)
            rows.append(_run(problem_from_scenario(sc), params, 1))
        found = [r for r in rows if r["status"] == "FOUND"]
        sweep.append({
            "weight": w, "found": len(found), "of": len(rows),
            "expansions_mean": float(np.mean([r["expanded_nodes"] for r in rows])),
            "time_s_median": float(np.median([r["time_s"] for r in rows])),
            "time_s_mean": float(np.mean([r["time_s"] for r in rows])),
            "length_m_mean_found": float(np.mean([r["length_m"] for r in found]))
            if found else None,
        })

    # Per-expansion cost on the large demo layout (search only, no smoothing).
    demo = per_layout.get("a_demo_60m", {}).get("search_only", {})
    if demo.get("expanded_nodes"):
        kernels["search_us_per_expansion_demo_60m"] = round(
            1e6 * demo["timings_s"]["search_s"] / demo["expanded_nodes"], 2) \
            if "timings_s" in demo else None

    out = {
        "kernels": kernels,
        "closed_loop": _closed_loop(),
        "narrow_passages": _narrow_cases(args.repeats),
        "semistructured_one_shot": _semistructured_completeness(args.generated // 2),
        "per_layout": per_layout,
        "generated_20m": {"full": stats_of(gen_names, "full"),
                          "search_only": stats_of(gen_names, "search_only")},
        "all_20m": twenty_summary,
        "python_robotics": comparison,
        "world_scaling": _world_scaling(args.worlds, args.repeats),
        "weight_sweep": {"layouts": sweep_names, "rows": sweep},
        **side_by_side,
    }
    json.dump(out, sys.stdout, indent=1)
    sys.stdout.write("\n")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, 3, figsize=(11, 3.2))
        ws = [r["weight"] for r in sweep]
        for ax, key, label in zip(axes, ("expansions_mean", "time_s_mean",
                                         "length_m_mean_found"),
                                  ("mean expansions", "mean plan time (s)",
                                   "mean length of found paths (m)"), strict=True):
            ax.plot(ws, [r[key] for r in sweep], "o-")
            ax.set_xlabel("weight w")
            ax.set_title(label, fontsize=9)
            ax.grid(alpha=0.3)
        fig.tight_layout()
        img = ROOT / "docs" / "img" / "planner_weight_sweep.png"
        img.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(img, dpi=110)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
