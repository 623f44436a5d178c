"""CommonRoad benchmarks (need the optional commonroad extra).

``python benchmarks/commonroad.py [--file X.xml] [--figures DIR] [--set KEY=VALUE ...]``: plan
the loading-bay planning problems (12) one-shot and verify each path; one JSON row per problem:
status, plan time, length, direction changes, clearance and the exact shapely check of
``benchmarks/tpcap.py``.

``python benchmarks/commonroad.py --closed-loop [--file X.xml ...] [--steer-rate DEG_S]``:
every planning problem of
every CommonRoad file in the data folder (default): convert it; measure the road boundary
lying inside the union of the lanelets (shrunk by 0.1 m) and the reference path's points off
the lanelets (m); drive the closed loop (seed 0; each scene's own replay mode unless
``--replay`` sets one for all); write the ego's trajectory as a CommonRoad
solution and run the official checker (valid_solution) on it. One JSON row per problem and a
summary. A collision is counted in ``collisions`` and split by ``collision_fault``
(``hybrid_planner.sim.fault``): ``rear_ended_by_replayed`` (a recorded car that does not react
drove into the ego from behind) or ``ego_collisions`` (every other). ``max_steer_rate_rad_s``:
the fastest change of the written steering angle between two solution states (KS allows 0.4).
An invalid solution's row names the checks that failed (``failed_checks``: each of
valid_solution's checks run on its own); the summary counts the reached drives refused by
each combination (``reached_but_refused_by``).
"""

from __future__ import annotations

import argparse
import collections
import importlib.util
import json
import statistics
import sys
from pathlib import Path
from typing import Any

import numpy as np

# This file's name shadows the commonroad package when run as a script (its folder comes first
# on sys.path): drop the folder and load the shared helpers of tpcap.py by path instead.
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]
_spec = importlib.util.spec_from_file_location("_tpcap_benchmark", _HERE / "tpcap.py")
assert _spec is not None and _spec.loader is not None
_tpcap = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_tpcap)
_value, direction_changes, draw = _tpcap._value, _tpcap.direction_changes, _tpcap.draw
plan_case, verify = _tpcap.plan_case, _tpcap.verify

ROOT = Path(__file__).resolve().parents[1]
BAY = ROOT / "benchmarks" / "data" / "commonroad" / "ZAM_Loading_Bay-1_1_T.xml"

SETTINGS: dict[str, Any] = {"reverse": True, "safety_margin_m": 0.1, "time_limit_s": 10.0,
                            "max_expansions": 400_000}


DATA = ROOT / "benchmarks" / "data" / "commonroad"


def closed_loop(files: list[Path], out_dir: Path, sensor_range_m: float | None = None,
                steer_rate_deg_s: float | None = None, replay: str | None = None) -> int:
    from shapely.geometry import LineString, Point

    from hybrid_planner.convert.commonroad import (
        CommonRoadParams,
        convert_commonroad,
        drivable_area,
        planning_problem_ids,
        read_commonroad,
    )
    from hybrid_planner.convert.commonroad_solution import check_solution, write_solution
    from hybrid_planner.errors import InputError
    from hybrid_planner.sim.fault import EGO, REAR_ENDED, collision_fault
    from hybrid_planner.sim.loop import simulate

    rows: list[dict[str, Any]] = []
    out_dir.mkdir(parents=True, exist_ok=True)
    for f in files:
        try:
            ids = planning_problem_ids(f)
        except InputError as exc:
            rows.append({"file": f.name, "skipped": str(exc)})
            continue
        cr, problems = read_commonroad(f)
        area = drivable_area(cr.lanelet_network) if cr.lanelet_network.lanelets else None
        for pid in ids:
            row: dict[str, Any] = {"file": f.name, "planning_problem": pid}
            try:
                imp = convert_commonroad(f, pid, CommonRoadParams() if sensor_range_m is None
                                         else CommonRoadParams(sensor_range_m=sensor_range_m))
            except InputError as exc:
                row["skipped"] = str(exc).split(": ", 1)[-1]
                rows.append(row)
                continue
            s = imp.scenario
            if steer_rate_deg_s is not None:
                from dataclasses import replace

                s = replace(s, ego=replace(s.ego, max_steer_rate_deg_s=steer_rate_deg_s))
            if replay is not None and replay != s.replay:
                from dataclasses import replace

                s = replace(s, replay=replay)
            goal = problems.planning_problem_dict[pid].goal.state_list
            row["has_goal_region"] = any(getattr(g, "position", None) is not None for g in goal)
            if area is not None:
                inner = area.buffer(-0.1)
                row["boundary_m"] = round(sum(LineString(b).length for b in s.road_boundaries), 1)
                row["boundary_inside_lanelets_m"] = round(sum(
                    LineString(b).intersection(inner).length for b in s.road_boundaries), 3)
                row["path_off_lanelets_m"] = round(max(
                    area.distance(Point(q)) for q in s.ego.path), 3)
            result = simulate(s, seed=0)
            row.update(outcome=result.outcome, collision=result.collision,
                       sim_time_s=round(result.sim_time_s, 2),
                       wall_time_s=round(result.wall_time_s, 1), vehicles=len(s.vehicles),
                       late_vehicles=sum(v.appear_s > 0 for v in s.vehicles),
                       desired_speed=s.ego.desired_speed, sensor_range_m=s.sensor.range_m,
                       replay=s.replay)
            if result.collision is not None:
                row["collision_fault"] = collision_fault(result, s)
            ego = next(a for a in result.agents if a.id == "ego")
            sol = out_dir / f"{f.stem}-pp{pid}.solution.xml"
            written = write_solution(f, pid, ego.states, sol)
            row["max_steer_rate_rad_s"] = round(written.max_steer_rate_rad_s, 3)
            verdict = check_solution(f, sol)
            row["solution_valid"] = verdict.valid
            if not verdict.valid:
                row["solution_reason"] = verdict.reason[:200]
                row["failed_checks"] = [name.split(" (")[0] for name in verdict.failed]
            rows.append(row)
            sys.stderr.write(f"{f.name} pp{pid}: {row['outcome']} valid={verdict.valid}\n")
    done = [r for r in rows if "outcome" in r]
    region = [r for r in done if r["has_goal_region"]]
    reached = [r for r in done if r["outcome"] == "reached_goal"]
    summary = {
        "replay": replay or "the scenes' own", "files": len(files), "problems": len(done),
        "reactive_scenes": [f"{r['file']} pp{r['planning_problem']}" for r in done
                            if r["replay"] == "reactive"],
        "skipped": [f"{r['file']} pp{r.get('planning_problem', '')}" for r in rows
                    if "skipped" in r],
        "boundary_inside_lanelets_m_max": max((r.get("boundary_inside_lanelets_m", 0.0)
                                               for r in done), default=0.0),
        "path_off_lanelets_m_max": max((r.get("path_off_lanelets_m", 0.0) for r in done),
                                       default=0.0),
        "collisions": sum(r["outcome"] == "collision" for r in done),
        "ego_collisions": sum(r.get("collision_fault") == EGO for r in done),
        "rear_ended_by_replayed": sum(r.get("collision_fault") == REAR_ENDED for r in done),
        "reached_goal": len(reached),
        "goal_region_problems": len(region),
        "goal_region_reached": sum(r["outcome"] == "reached_goal" for r in region),
        "reached_and_valid": sum(r["solution_valid"] for r in reached),
        # the reached drives refused, by the checks that failed (or could not run)
        "reached_but_refused_by": dict(sorted(collections.Counter(
            " + ".join(r.get("failed_checks", ["?"])) for r in reached
            if not r["solution_valid"]).items())),
        "valid_solutions": sum(r["solution_valid"] for r in done),
        "max_steer_rate_rad_s": max((r["max_steer_rate_rad_s"] for r in reached), default=0.0),
    }
    json.dump({"rows": rows, "summary": summary}, sys.stdout, indent=1)
    sys.stdout.write("\n")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--closed-loop", action="store_true")
    parser.add_argument("--solutions", type=Path, default=Path("out/commonroad-solutions"),
                        metavar="DIR", help="--closed-loop: where the solution files go")
    parser.add_argument("--file", type=Path, default=None, action="append")
    parser.add_argument("--sensor-range", type=float, default=None, metavar="M",
                        help="--closed-loop: CommonRoadParams.sensor_range_m (default 10)")
    parser.add_argument("--steer-rate", type=float, default=None, metavar="DEG_S",
                        help="--closed-loop: the ego's ego.max_steer_rate_deg_s (default none; "
                             "KS's 0.4 rad/s is 22.9)")
    parser.add_argument("--replay", choices=("recorded", "reactive"), default=None,
                        help="--closed-loop: the replay mode of every scene (docs/scenarios.md): "
                             "recorded vehicles as recorded, or reactive (IDM); default: each "
                             "converted scene's own (reactive for an interactive scenario, "
                             "whose vehicles have only an initial state)")
    parser.add_argument("--figures", type=Path, default=None, metavar="DIR")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args(argv)
    if args.closed_loop:
        return closed_loop(args.file or sorted(DATA.glob("*.xml")), args.solutions,
                           args.sensor_range, args.steer_rate, args.replay)
    args.file = args.file[0] if args.file else BAY

    from hybrid_planner.convert.commonroad import convert_commonroad, planning_problem_ids

    settings = dict(SETTINGS)
    for item in args.set:
        key, _, value = item.partition("=")
        settings[key] = _value(value)
    rows = []
    for pid in planning_problem_ids(args.file):
        scenario = convert_commonroad(args.file, pid).scenario
        result = plan_case(scenario, settings)
        row: dict[str, Any] = {"planning_problem": pid, "status": result.status.value,
                               "solved": False,
                               "plan_time_s": round(float(result.plan_time_s), 4),
                               "expanded_nodes": int(result.expanded_nodes)}
        path = np.asarray(result.path, float) if result.found else None
        if path is not None and len(path) >= 2:
            check = verify(scenario, path)
            row.update(length_m=round(float(result.length_m), 3),
                       direction_changes=int(result.direction_changes),
                       direction_changes_geometric=direction_changes(path), **check)
            row["solved"] = bool(check["collision_free"] and check["goal_error_m"] < 1e-3)
        if getattr(result, "message", ""):
            row["message"] = result.message
        rows.append(row)
        sys.stderr.write(f"pp{pid}: {row['status']} {row['plan_time_s']:.3f} s\n")
        if args.figures is not None:
            dirs = np.asarray(result.directions) if result.found else None
            draw(scenario, path, dirs, f"{scenario.name}: {row['status']}, "
                 f"{row['plan_time_s']:.2f} s", args.figures / f"commonroad_pp{pid}.png")
    times = [r["plan_time_s"] for r in rows]
    summary = {"problems": len(rows), "solved": sum(r["solved"] for r in rows),
               "median_plan_time_s": round(statistics.median(times), 4) if times else None,
               "max_plan_time_s": round(max(times), 4) if times else None}
    json.dump({"file": args.file.name, "settings": settings, "rows": rows, "summary": summary},
              sys.stdout, indent=1)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
