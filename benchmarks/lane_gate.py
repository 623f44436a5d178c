"""The lane gate's cost (docs/closed_loop.md "The other lane"): every call of
``sim.lane.lane_view`` that the closed loop makes while driving ``--count`` generated
semistructured scenes (generator seed ``--gen-seed``, simulation seed index % 3) is recorded
(its arguments copied; the calls of one drive share their copy of the reference path, as in
the loop), then replayed ``--repeat`` times in a row; prints JSON with the CPU time
(``time.process_time``) of the replays per call (the median of the passes after the first,
which builds what each reference caches; every pass) and the CPU of the drives themselves.
To compare two trees, run it on each side by side:

    python benchmarks/lane_gate.py
    PYTHONPATH=<other tree>/src python benchmarks/lane_gate.py

The drives use no wall-clock deadline (as benchmarks/identical_results.py), so both trees
record the same calls when their drives are the same.
"""

from __future__ import annotations

import argparse
import copy
import json
import statistics
import time
from typing import Any

from hybrid_planner.planning import PlannerParams
from hybrid_planner.scenario.generate import generate_scenario
from hybrid_planner.sim import loop
from hybrid_planner.sim.loop import SimParams, TimingParams, simulate


def record(count: int, gen_seed: int) -> tuple[list[tuple[Any, ...]], float]:
    """The lane_view calls of the drives (copied arguments) and the drives' CPU time."""
    calls: list[tuple[Any, ...]] = []
    real = loop.lane_view
    memo: dict[int, Any] = {}  # one per drive: its calls share their copy of the reference

    def recording(*args: Any) -> Any:
        calls.append(copy.deepcopy(args, memo))
        return real(*args)

    def drive(i: int) -> None:
        scenario = generate_scenario("semistructured", gen_seed, i)
        planner = PlannerParams.from_overrides(scenario.planner_overrides)
        simulate(scenario, seed=i % 3,
                 params=SimParams(timing=TimingParams(plan_time_limit_s=3600.0)),
                 planner_params=planner.replace(time_limit_s=3600.0))

    drive(0)  # untimed, unrecorded: every compiled kernel loaded
    loop.lane_view = recording  # the name the loop calls
    t0 = time.process_time()
    try:
        for i in range(count):
            memo.clear()
            drive(i)
    finally:
        loop.lane_view = real
    return calls, time.process_time() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--count", type=int, default=20, help="semistructured scenes to drive")
    ap.add_argument("--gen-seed", type=int, default=5)
    ap.add_argument("--repeat", type=int, default=5, help="replay passes")
    args = ap.parse_args()
    calls, drive_cpu = record(args.count, args.gen_seed)
    passes = []
    for _ in range(args.repeat):
        t0 = time.process_time()
        for c in calls:
            loop.lane_view(*c)
        passes.append(time.process_time() - t0)
    per_call = [1e6 * t / max(len(calls), 1) for t in passes]
    print(json.dumps({"scenes": args.count, "lane_view_calls": len(calls),
                      "replay_us_per_call_median": round(statistics.median(per_call[1:]
                                                                           or per_call), 2),
                      "replay_us_per_call": [round(x, 2) for x in per_call],
                      "drives_cpu_s": round(drive_cpu, 3)}, indent=1))


if __name__ == "__main__":
    main()
