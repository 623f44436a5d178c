"""Closed-loop benchmark: every example and suite scenario (no figures, no animation), its
outcome, clearance, plan times, the real-time factor (simulated seconds per second) and the
time per step of each stage of the loop. Prints JSON.

    python benchmarks/closed_loop.py [--repeat N] [--no-stages] [--cprofile N] [FILE ...]
    python benchmarks/closed_loop.py --generated N [--gen-seed S]

Two kinds of runs per scenario:

* **timed** (``--repeat`` of them, median): plain ``hybrid_planner.simulate``. The real-time
  factor is given against wall time (``real_time_factor``) and against the process's CPU time
  (``real_time_factor_cpu``): on a shared machine the wall time counts the other users'
  load, the CPU time does not.
* **staged** (one, unless ``--no-stages``): the same drive with timing wrappers round the
  ``ClosedLoop`` stage methods (installed on the class by this script; the library has no
  timing code) and round ``TrafficModel.decide``. Stages, in CPU milliseconds per step of
  ``dt_s``: ``sense`` (LiDAR + road filter; every sensor period), ``perceive`` (detection,
  tracking), ``behave`` (danger check and behaviour layer) and ``plan`` (the planner calls
  inside it), ``control`` (locate + velocity planning + PID/Stanley + last guard),
  ``traffic`` (B-ORCA decisions), ``integrate`` (vehicle models, replay, bookkeeping; the
  traffic excluded) and ``judge`` (ground-truth contacts and clearance).

``--generated N`` instead drives the first N generated scenes of each environment
(``generate`` seed ``--gen-seed``, default 1, the validation campaigns'; simulation seed 0 as
``evaluate`` uses) in this one process and prints the CPU seconds per scenario and the
scenarios per second per core (CPU time, so a loaded machine does not count), per
environment, and the CPU time of 2 x N scenarios divided by two: the wall time of the two
campaigns on two workers of an otherwise idle 2-core machine, worker start-up aside.

``--cprofile N`` adds the N functions of the largest own time over all staged runs.
The staged and the timed drives must give the same result (checked: outcome, time, path
length), so the wrappers change nothing but the clock.
"""

from __future__ import annotations

import argparse
import cProfile
import functools
import json
import os
import pstats
import statistics
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

import hybrid_planner as hp
from hybrid_planner.planning import warm_up
from hybrid_planner.sim.loop import ClosedLoop
from hybrid_planner.traffic import TrafficModel

ROOT = Path(__file__).resolve().parents[1]
STAGES = ("sense", "perceive", "behave", "plan", "control", "traffic", "integrate", "judge")
# (class, method, stage): the stage a method's time is booked to. Nested stages (plan in
# behave, traffic in integrate) are subtracted from the outer one.
_WRAPPED: tuple[tuple[type, str, str], ...] = (
    (ClosedLoop, "sense", "sense"),
    (ClosedLoop, "perceive", "perceive"),
    (ClosedLoop, "behave", "behave"),
    (ClosedLoop, "run_planner", "plan"),
    (ClosedLoop, "locate", "control"),
    (ClosedLoop, "control", "control"),
    (ClosedLoop, "integrate", "integrate"),
    (ClosedLoop, "judge", "judge"),
    (TrafficModel, "decide", "traffic"),
)


class StageClock:
    """Own CPU time (thread_time) per stage; a nested stage's time is not the outer one's."""

    def __init__(self) -> None:
        self.own: dict[str, float] = dict.fromkeys(STAGES, 0.0)
        self._stack: list[list[Any]] = []  # [stage, start, time of nested stages]

    def wrap(self, stage: str, func: Callable[..., Any]) -> Callable[..., Any]:
        clock = time.thread_time

        @functools.wraps(func)
        def timed(*args: Any, **kwargs: Any) -> Any:
            frame = [stage, clock(), 0.0]
            self._stack.append(frame)
            try:
                return func(*args, **kwargs)
            finally:
                self._stack.pop()
                spent = clock() - frame[1]
                self.own[stage] += spent - frame[2]
                if self._stack:
                    self._stack[-1][2] += spent
        return timed


@contextmanager
def staged(clock: StageClock) -> Iterator[None]:
    """Install the timing wrappers on the classes for the duration of the block."""
    saved = [(cls, name, cls.__dict__[name]) for cls, name, _ in _WRAPPED]
    try:
        for cls, name, stage in _WRAPPED:
            setattr(cls, name, clock.wrap(stage, cls.__dict__[name]))
        yield
    finally:
        for cls, name, original in saved:
            setattr(cls, name, original)


def _steps(result: hp.SimResult) -> int:
    ego = next(a for a in result.agents if a.id == "ego")
    return max(1, len(ego.states) - 1)


def _same(a: hp.SimResult, b: hp.SimResult) -> bool:
    return (a.outcome == b.outcome and a.sim_time_s == b.sim_time_s
            and a.path_length_m == b.path_length_m and a.min_clearance_m == b.min_clearance_m)


def generated(count: int, gen_seed: int) -> None:
    """CPU time per generated scenario, per environment (see the module's doc)."""
    from hybrid_planner.scenario.generate import generate_scenario

    load0 = os.getloadavg()
    out: dict[str, Any] = {}
    total_cpu = 0.0
    for env in ("unstructured", "semistructured"):
        cpus, sims, outcomes = [], [], {}
        for i in range(count):
            scenario = generate_scenario(env, gen_seed, i)
            c0 = time.process_time()
            r = hp.simulate(scenario, seed=0)
            cpus.append(time.process_time() - c0)
            sims.append(r.sim_time_s)
            outcomes[r.outcome.value] = outcomes.get(r.outcome.value, 0) + 1
        total_cpu += sum(cpus)
        out[env] = {"scenarios": count, "outcomes": outcomes,
                    "cpu_s_per_scenario": round(statistics.mean(cpus), 3),
                    "scenarios_per_s_per_core": round(count / sum(cpus), 2),
                    "median_real_time_factor_cpu": round(statistics.median(
                        s / c for s, c in zip(sims, cpus, strict=True)), 1)}
    out["both"] = {"cpu_s": round(total_cpu, 1),
                   "cpu_s_over_two_workers": round(total_cpu / 2, 1),
                   "load_average_1min": {"start": round(load0[0], 2),
                                         "end": round(os.getloadavg()[0], 2)},
                   "cores": os.cpu_count()}
    print(json.dumps(out, indent=1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("files", nargs="*", type=Path,
                    help="scenario files (default: examples/*.yaml and examples/suite/*.yaml)")
    ap.add_argument("--repeat", type=int, default=1, help="timed runs per scenario (median)")
    ap.add_argument("--no-stages", action="store_true", help="skip the staged run")
    ap.add_argument("--cprofile", type=int, default=0, metavar="N",
                    help="also print the N functions of largest own time (staged runs)")
    ap.add_argument("--generated", type=int, default=0, metavar="N",
                    help="drive N generated scenes per environment instead (CPU per scenario)")
    ap.add_argument("--gen-seed", type=int, default=1)
    args = ap.parse_args()
    if args.cprofile and args.no_stages:
        ap.error("--cprofile profiles the staged runs: it cannot be used with --no-stages")
    warm_up()
    if args.generated:
        generated(args.generated, args.gen_seed)
        return
    files = args.files or sorted((ROOT / "examples").rglob("*.yaml"))
    load0 = os.getloadavg()
    rows = []
    all_plans: list[float] = []
    stage_sum: dict[str, float] = dict.fromkeys(STAGES, 0.0)
    total_steps = 0
    profiler = cProfile.Profile() if args.cprofile else None
    for f in files:
        scenario = hp.load_scenario(f)
        walls, cpus = [], []
        for _ in range(max(1, args.repeat)):
            c0 = time.process_time()
            result = hp.simulate(scenario, seed=0)
            cpus.append(time.process_time() - c0)
            walls.append(result.wall_time_s)
        wall, cpu = statistics.median(walls), statistics.median(cpus)
        plans = list(result.plan_times_s)
        all_plans += plans
        row: dict[str, Any] = {
            "scenario": scenario.name,
            "outcome": result.outcome.value,
            "collision": result.collision,
            "min_clearance_m": round(result.min_clearance_m, 3),
            "sim_time_s": round(result.sim_time_s, 2),
            "steps": _steps(result),
            "wall_time_s": round(wall, 3),
            "cpu_time_s": round(cpu, 3),
            "real_time_factor": round(result.sim_time_s / wall, 1),
            "real_time_factor_cpu": round(result.sim_time_s / cpu, 1),
            "plans": len(plans),
            "plan_p50_ms": round(1e3 * float(np.median(plans)), 2) if plans else None,
            "plan_max_ms": round(1e3 * max(plans), 2) if plans else None,
            "max_lateral_error_m": round(result.max_lateral_error_m, 3),
        }
        if not args.no_stages:
            clock = StageClock()
            with staged(clock):
                if profiler is not None:
                    profiler.enable()
                again = hp.simulate(scenario, seed=0)
                if profiler is not None:
                    profiler.disable()
            if not _same(result, again):
                raise SystemExit(f"{f}: the staged run differs from the timed one")
            n = _steps(again)
            total_steps += n
            for k, v in clock.own.items():
                stage_sum[k] += v
            row["stages_ms_per_step"] = {k: round(1e3 * v / n, 3) for k, v in clock.own.items()}
        rows.append(row)
        print(f"{scenario.name}: {result.outcome.value}", file=sys.stderr)
    sim = sum(r["sim_time_s"] for r in rows)
    wall = sum(r["wall_time_s"] for r in rows)
    cpu = sum(r["cpu_time_s"] for r in rows)
    a = np.asarray(all_plans) if all_plans else np.zeros(1)
    overall: dict[str, Any] = {
        "reached_goal": sum(r["outcome"] == "reached_goal" for r in rows),
        "collisions": sum(r["outcome"] == "collision" for r in rows),
        "count": len(rows),
        "real_time_factor": round(sim / wall, 1),
        "real_time_factor_cpu": round(sim / cpu, 1),
        "median_real_time_factor": statistics.median(r["real_time_factor"] for r in rows),
        "median_real_time_factor_cpu": statistics.median(r["real_time_factor_cpu"]
                                                         for r in rows),
        "plan_time_ms": {"p50": round(1e3 * float(np.percentile(a, 50)), 2),
                         "p95": round(1e3 * float(np.percentile(a, 95)), 2),
                         "max": round(1e3 * float(a.max()), 2), "count": len(all_plans)},
        "load_average_1min": {"start": round(load0[0], 2),
                              "end": round(os.getloadavg()[0], 2)},
        "cores": os.cpu_count(),
    }
    if total_steps:
        overall["stages_ms_per_step"] = {k: round(1e3 * v / total_steps, 3)
                                         for k, v in stage_sum.items()}
        overall["steps"] = total_steps
    out: dict[str, Any] = {"scenarios": rows, "overall": overall}
    if profiler is not None:
        st = pstats.Stats(profiler)
        stats: dict[Any, Any] = st.stats  # type: ignore[attr-defined]
        top = sorted(stats.items(), key=lambda kv: kv[1][2], reverse=True)[:args.cprofile]
        out["cprofile_own_s"] = [
            {"function": f"{Path(fn[0]).name}:{fn[1]}:{fn[2]}", "calls": v[1],
             "own_s": round(v[2], 4), "cumulative_s": round(v[3], 4)} for fn, v in top]
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
