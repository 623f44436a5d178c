"""What the inspection outputs cost: a `simulate --no-animation` run without them (closed
loop, result.json, figure.png) against the same run with the recorder, recording.json.gz,
replay.html and drive.mcap (`simulate --mcap`). Runs alternate (plain, full, plain, full ...)
in one process and the medians are compared, so that a busy machine slows both alike.
Prints JSON: per scenario the medians, the added fraction (total with / total without - 1),
the outputs' own fraction (their writing time / total without), each output's time and size.

    python benchmarks/inspect_outputs.py [--repeat N] [FILE ...]
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import hybrid_planner as hp
from hybrid_planner.commands._drive import write_json_atomic
from hybrid_planner.planning import warm_up
from hybrid_planner.sim.recording import Recording
from hybrid_planner.viz.figure import save_figure
from hybrid_planner.viz.mcap import save_mcap
from hybrid_planner.viz.replay import save_replay

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ("examples/fig10_unstructured.yaml", "examples/suite/blocked_lane_oncoming.yaml",
           "examples/suite/wall.yaml")


def plain_run(scenario: hp.Scenario, out: Path) -> dict[str, float]:
    t0 = time.perf_counter()
    result = hp.simulate(scenario, seed=0)
    t1 = time.perf_counter()
    write_json_atomic(out / "result.json", result.to_dict())
    save_figure(scenario, result, out / "figure.png")
    t2 = time.perf_counter()
    return {"total": t2 - t0, "simulate": t1 - t0, "result_and_figure": t2 - t1}


def full_run(scenario: hp.Scenario, out: Path) -> dict[str, float]:
    t0 = time.perf_counter()
    rec = Recording()
    result = hp.simulate(scenario, seed=0, recorder=rec)
    t1 = time.perf_counter()
    data = result.to_dict()
    write_json_atomic(out / "result.json", data)
    save_figure(scenario, result, out / "figure.png")
    t2 = time.perf_counter()
    rec.save(out / "recording.json.gz")
    t3 = time.perf_counter()
    save_replay(scenario, data, rec, out / "replay.html")
    t4 = time.perf_counter()
    save_mcap(scenario, data, rec, out / "drive.mcap")
    t5 = time.perf_counter()
    return {"total": t5 - t0, "simulate": t1 - t0, "result_and_figure": t2 - t1,
            "recording": t3 - t2, "replay_html": t4 - t3, "mcap": t5 - t4,
            "sim_time_s": result.sim_time_s}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("files", nargs="*", type=Path)
    ap.add_argument("--repeat", type=int, default=3, help="runs of each kind per scenario")
    args = ap.parse_args()
    files = args.files or [ROOT / f for f in DEFAULT]
    warm_up()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        for f in files:
            scenario = hp.load_scenario(f)
            plain_run(scenario, out)  # first-call imports (matplotlib, foxglove) untimed
            full_run(scenario, out)
            plains, fulls = [], []
            for _ in range(max(1, args.repeat)):
                plains.append(plain_run(scenario, out))
                fulls.append(full_run(scenario, out))

            def med(runs: list[dict[str, float]], key: str) -> float:
                return statistics.median(r[key] for r in runs)

            p, q = med(plains, "total"), med(fulls, "total")
            rows.append({
                "scenario": scenario.name, "sim_time_s": fulls[0]["sim_time_s"],
                "plain_s": round(p, 3), "with_outputs_s": round(q, 3),
                "added_fraction": round((q - p) / p, 3),
                # the outputs' own time (recording saved, replay.html, drive.mcap) against the
                # plain run: the part of added_fraction that machine load does not blur
                "outputs_fraction": round((med(fulls, "recording") + med(fulls, "replay_html")
                                           + med(fulls, "mcap")) / p, 3),
                "simulate_plain_s": round(med(plains, "simulate"), 3),
                "simulate_recording_s": round(med(fulls, "simulate"), 3),
                "recording_save_s": round(med(fulls, "recording"), 3),
                "replay_html_s": round(med(fulls, "replay_html"), 3),
                "mcap_s": round(med(fulls, "mcap"), 3),
                "bytes": {name: (out / name).stat().st_size for name in
                          ("result.json", "recording.json.gz", "replay.html", "drive.mcap")},
            })
    added = [r["added_fraction"] for r in rows]
    own = [r["outputs_fraction"] for r in rows]
    print(json.dumps({"repeat": args.repeat, "scenarios": rows,
                      "added_fraction_max": max(added),
                      "added_fraction_median": statistics.median(added),
                      "outputs_fraction_max": max(own)}, indent=1))


if __name__ == "__main__":
    main()
