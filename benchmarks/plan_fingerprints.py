"""Same problem, same plan: the planner's results on a fixed set of problems, to compare a tree
before and after a change that must not change any plan (a speed-up).

    python benchmarks/plan_fingerprints.py --write before.npz      # on the old tree
    python benchmarks/plan_fingerprints.py --check before.npz      # on the new tree

The problems: every example and suite file, the peer layouts a-d, the 20 generated 20 m
layouts of ``benchmarks/planner.py`` (seed 0), 10 generated ones planned with reverse (seed 3),
the scattered worlds of 20, 50, 100 and 200 m, and the 20 TPCAP cases through
``convert_tpcap`` and ``api.plan`` (``--no-tpcap`` leaves them out). Each is planned cold (the
field cache cleared) with a long deadline (30 s; TPCAP 600 s), so that the machine's load
cannot change a plan. Saved per problem: status, expansions, smoothed and consistent flags and
the fallback pass, the raw path, the returned path and its directions. ``--check`` prints one
JSON object (the problems and arrays that differ, the largest difference) and exits 1 if any
array differs.
"""

from __future__ import annotations

import argparse
import json
import sys
import zlib
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))


def _problems() -> dict[str, tuple[Any, Any]]:
    import hybrid_planner as hp
    from hybrid_planner.planning import PlannerParams
    from hybrid_planner.planning.api import params_for, problem_from_scenario
    from hybrid_planner.scenario.generate import generate_scenarios
    from planner import scattered_world  # benchmarks/planner.py

    out: dict[str, tuple[Any, Any]] = {}
    files = sorted((ROOT / "examples").rglob("*.yaml")) + sorted(
        (ROOT / "benchmarks" / "data" / "peer").glob("*.yaml"))
    for path in files:
        sc = hp.load_scenario(path)
        out[path.stem] = (problem_from_scenario(sc), params_for(sc, time_limit_s=30.0))
    for env in ("unstructured", "semistructured"):
        for sc in generate_scenarios(env, 10, seed=0):
            out[sc.name] = (problem_from_scenario(sc), params_for(sc, time_limit_s=30.0))
        for sc in generate_scenarios(env, 5, seed=3):
            out[sc.name + "-reverse"] = (problem_from_scenario(sc),
                                         params_for(sc, time_limit_s=30.0, reverse=True))
    for side in (20, 50, 100, 200):
        out[f"world{side}m"] = (scattered_world(side), PlannerParams(time_limit_s=30.0))
    return out


def _record(out: dict[str, np.ndarray], name: str, result: Any) -> None:
    out[f"{name}|meta"] = np.array([zlib.crc32(result.status.value.encode()),
                                    result.expanded_nodes, result.smoothed, result.consistent,
                                    result.fallback_pass], dtype=float)
    if result.found:
        out[f"{name}|path"] = np.asarray(result.path, dtype=float)
        out[f"{name}|raw"] = np.asarray(result.raw_path, dtype=float)
        out[f"{name}|directions"] = np.asarray(result.directions, dtype=float)


def fingerprints(tpcap: bool = True) -> dict[str, np.ndarray]:
    from hybrid_planner.planning import plan_path, warm_up
    from hybrid_planner.planning.collision import clear_field_cache

    warm_up()
    out: dict[str, np.ndarray] = {}
    for name, (problem, params) in _problems().items():
        clear_field_cache()
        _record(out, name, plan_path(problem, params))
    if tpcap:
        from hybrid_planner.convert.tpcap import convert_tpcap
        from hybrid_planner.planning.api import plan

        for number in range(1, 21):
            clear_field_cache()
            scenario = convert_tpcap(ROOT / "benchmarks" / "data" / "tpcap" / f"Case{number}.csv")
            _record(out, f"tpcap-Case{number}", plan(scenario, time_limit_s=600.0))
    return out


def compare(before: dict[str, np.ndarray], after: dict[str, np.ndarray]) -> dict[str, Any]:
    differ: list[str] = []
    worst = 0.0
    for key in sorted(set(before) | set(after)):
        a, b = before.get(key), after.get(key)
        if a is None or b is None or a.shape != b.shape:
            differ.append(key)
            continue
        if a.tobytes() != b.tobytes():
            differ.append(key)
            worst = max(worst, float(np.nanmax(np.abs(a - b))))
    return {"arrays": len(set(before) | set(after)), "different": differ,
            "largest_difference": worst}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--write", type=Path, metavar="FILE.npz")
    group.add_argument("--check", type=Path, metavar="FILE.npz")
    parser.add_argument("--no-tpcap", action="store_true")
    args = parser.parse_args(argv)
    now = fingerprints(tpcap=not args.no_tpcap)
    if args.write:
        np.savez(args.write, **now)  # type: ignore[arg-type]
        print(json.dumps({"written": str(args.write), "arrays": len(now)}))
        return 0
    with np.load(args.check) as saved:
        before = {key: saved[key] for key in saved.files}
    report = compare(before, now)
    print(json.dumps(report, indent=1))
    return 1 if report["different"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
