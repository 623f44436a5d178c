"""Plan the CommonRoad loading-bay planning problems (12) one-shot and verify each path.

Run: ``python benchmarks/commonroad.py [--file X.xml] [--figures DIR] [--set KEY=VALUE ...]``
(needs the optional commonroad-io). Prints one JSON object with one row per planning problem:
status, plan time, length, direction changes, clearance and the exact shapely check of
``benchmarks/tpcap.py``.
"""

from __future__ import annotations

import argparse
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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--file", type=Path, default=BAY)
    parser.add_argument("--figures", type=Path, default=None, metavar="DIR")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args(argv)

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
