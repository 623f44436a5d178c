"""Same scenario and seed, same result: fingerprints of closed-loop runs, to compare a tree
before and after a change that must not change any drive (a speed-up).

    python benchmarks/identical_results.py --write before.json      # on the old tree
    python benchmarks/identical_results.py --check before.json      # on the new tree

The runs: every example and suite scenario (seed 0), and ``--generated`` (default 30) scenes
of each environment from ``generate`` (``--gen-seed``, default 5), driven with seed index % 3.
A fingerprint is the ``result.json`` object without its wall-clock fields (``wall_time_s``,
``plan_time_s``, ``plan_times_s``, ``plan_call_time_s``, ``plan_call_times_s``,
``plan_call_cpu_s``), plus what ``result.json`` leaves out: every plan's
record (reason, status, expansions, start, goal, margin) and every step's LiDAR points,
track boxes, path index and behaviour, hashed (sha256 of the exact float bytes).

The planner's wall-clock deadline (0.8 s a plan) is the one budget that depends on the
machine: on a loaded machine a plan that finishes in 0.3 s alone times out, and the drive
changes (the same tree, run twice at a load of 10, gave 5 of 74 different drives). So the
drives run without it (``plan_time_limit_s`` and the planner's ``time_limit_s`` at 3600 s,
their largest; the plans are bounded by their expansion budgets, as everywhere else), unless
``--deadline`` is given. ``--check`` prints the scenarios whose fingerprint differs, with
the first differing fields, as JSON, and exits 1 if any does. ``--workers`` runs the drives
in a process pool.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
# (sim/result.py WALL_CLOCK_FIELDS, written out: a tree from before they existed is compared
# too, and a field it lacks is skipped)
WALL_FIELDS = ("wall_time_s", "plan_time_s", "plan_times_s", "plan_call_time_s",
               "plan_call_times_s", "plan_call_cpu_s")


def _digest(arrays: list[Any]) -> str:
    h = hashlib.sha256()
    for a in arrays:
        arr = np.ascontiguousarray(np.asarray(a, dtype=float))
        h.update(str(arr.shape).encode())
        h.update(arr.tobytes())
    return h.hexdigest()


def fingerprint(task: tuple[str, str, int, int, int, bool]) -> tuple[str, dict[str, Any]]:
    """(key, fingerprint) of one drive; ``task`` is (kind, file or environment, gen seed,
    index, sim seed, keep the planner's deadline)."""
    import hybrid_planner as hp
    from hybrid_planner.planning import PlannerParams
    from hybrid_planner.scenario.generate import generate_scenario
    from hybrid_planner.sim.loop import SimParams, TimingParams

    kind, what, gen_seed, index, seed, deadline = task
    if kind == "file":
        scenario = hp.load_scenario(what)
    else:
        scenario = generate_scenario(what, gen_seed, index)
    if deadline:
        r = hp.simulate(scenario, seed=seed)
    else:
        r = hp.simulate(scenario, seed=seed,
                        params=SimParams(timing=TimingParams(plan_time_limit_s=3600.0)),
                        planner_params=PlannerParams.from_overrides(
                            scenario.planner_overrides).replace(time_limit_s=3600.0))
    d = r.to_dict(include_states=True)
    for k in WALL_FIELDS:
        d.pop(k, None)
    agents = d.pop("agents")
    d["agents_sha256"] = hashlib.sha256(json.dumps(agents, sort_keys=True).encode()).hexdigest()
    d["plans"] = [[p.t, p.reason, p.status, p.expanded_nodes, list(p.start), list(p.goal),
                   p.margin_m] for p in r.plans]
    d["paths_sha256"] = _digest(list(r.paths))
    frames = []
    for fr in r.frames:
        frames.append(np.asarray(fr.scan_points, dtype=float))
        frames.extend(np.asarray(c, dtype=float) for c in fr.boxes)
        frames.append(np.asarray([fr.t, fr.path_index], dtype=float))
    d["frames_sha256"] = _digest(frames)
    d["modes"] = hashlib.sha256("".join(fr.behaviour for fr in r.frames).encode()).hexdigest()
    return f"{scenario.name}@{seed}", d


def tasks(generated: int, gen_seed: int, deadline: bool = False
          ) -> list[tuple[str, str, int, int, int, bool]]:
    out = [("file", str(f), 0, 0, 0, deadline)
           for f in sorted((ROOT / "examples").rglob("*.yaml"))]
    for env in ("unstructured", "semistructured"):
        out += [("generated", env, gen_seed, i, i % 3, deadline) for i in range(generated)]
    return out


def _first_differences(a: dict[str, Any], b: dict[str, Any], limit: int = 4) -> list[str]:
    keys = sorted(set(a) | set(b))
    return [k for k in keys if a.get(k) != b.get(k)][:limit]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--write", type=Path, metavar="FILE")
    mode.add_argument("--check", type=Path, metavar="FILE")
    ap.add_argument("--generated", type=int, default=30, help="scenes per environment")
    ap.add_argument("--gen-seed", type=int, default=5)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--deadline", action="store_true",
                    help="keep the planner's wall-clock deadline (reproducible only alone)")
    ap.add_argument("--save", type=Path, metavar="FILE", help="with --check: also write the "
                    "new fingerprints")
    args = ap.parse_args()
    todo = tasks(args.generated, args.gen_seed, args.deadline)
    if args.workers > 1:
        with ProcessPoolExecutor(args.workers) as pool:
            got = dict(pool.map(fingerprint, todo, chunksize=1))
    else:
        got = dict(map(fingerprint, todo))
    if args.write is not None:
        args.write.write_text(json.dumps(got, indent=1, sort_keys=True))
        print(json.dumps({"written": str(args.write), "runs": len(got)}))
        return 0
    if args.save is not None:
        args.save.write_text(json.dumps(got, indent=1, sort_keys=True))
    ref = json.loads(args.check.read_text())
    differ = {k: _first_differences(ref[k], got[k]) for k in got
              if k in ref and json.loads(json.dumps(got[k])) != ref[k]}
    missing = sorted(set(ref) ^ set(got))
    print(json.dumps({"runs": len(got), "identical": len(got) - len(differ) - len(
        [k for k in got if k not in ref]), "differ": differ, "not_in_both": missing}, indent=1))
    return 1 if differ or missing else 0


if __name__ == "__main__":
    sys.exit(main())
