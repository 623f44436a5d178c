"""Campaign scale: the parent's peak memory and time for the summary/report path of
``evaluate`` (resume scan of results.jsonl, summary.json, report.md, report.html) on
synthetic result lines, at two campaign sizes. Each measurement runs in a fresh process.
Modes: ``one_pass`` is what ``evaluate`` does (the scan, then ONE pass over the file feeding
the summary, report.md and report.html: evaluation.outputs.CampaignOutputs);
``separate_passes`` streams the file once per output (summarize, write_report,
write_html_report: what it did before); ``in_memory`` first loads every record into a list
(before that). Prints JSON; the load average is given because the machine may be shared.

    python benchmarks/campaign_scale.py [--sizes 1000 10000]

``--evaluate pool|dask`` measures the whole ``hybrid-planner evaluate`` command instead, in a
fresh process per size: generated tasks handed out lazily, the local process pool (2
workers) or a Dask cluster (a ``dask scheduler`` and a ``dask worker`` started as separate
processes here, the command connecting with ``--dask``, as on a real cluster), every line
appended to results.jsonl, then the one streamed pass for summary.json, report.md and
report.html. The parent's peak RSS (``VmHWM``: the evaluating process only, never the
workers) and its wall times are printed. ``--runner canned`` (the default) replaces only
what a worker computes: each task's scenario is still generated in the worker, then a record
of a real drive (recorded beforehand, ``--templates`` of them per environment, driven for
real by this script) is returned with the task's name and seed, and one task in 100 drives
a real failure (the suite's road_closed scene, under the task's name, figure and replay
made by the worker); the parent's side is the command's own code. ``--runner real`` drives
every scenario (slow: about 0.12 s of CPU each): run it at 1,000 to see that the canned
parent matches the real one.

    python benchmarks/campaign_scale.py --evaluate pool --sizes 1000 10000
    python benchmarks/campaign_scale.py --evaluate dask --sizes 1000 10000
    python benchmarks/campaign_scale.py --evaluate pool --runner real --sizes 1000
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from hybrid_planner.evaluation.campaign import RESULTS_FILE, ResultWriter, tasks_from_generator
from hybrid_planner.evaluation.campaign import SimulateRunner as RealRunner

ROOT = Path(__file__).resolve().parents[1]

MODES = ("one_pass", "separate_passes", "in_memory")


def _write_lines(folder: Path, n: int) -> int:
    """n result lines shaped like real ones (about 1.5 kB each); returns the file size."""
    rng = np.random.default_rng(0)
    with ResultWriter(folder / RESULTS_FILE) as w:
        for t in tasks_from_generator("unstructured", n, 1):
            outcome = ("reached_goal",) * 17 + ("collision", "timeout", "stopped")
            o = outcome[int(rng.integers(len(outcome)))]
            times = [round(float(x), 6) for x in rng.exponential(0.004, 20)]
            w.append({"scenario": t.name, "seed": 0, "environment": "unstructured",
                      "outcome": o, "collided": o == "collision",
                      "reached_goal": o == "reached_goal",
                      "collision": ({"with": "static:0", "time_s": 3.1} if o == "collision"
                                    else None),
                      "sim_time_s": 9.1, "wall_time_s": round(float(rng.uniform(0.3, 1.5)), 4),
                      "min_clearance_m": round(float(rng.uniform(0, 1.5)), 4), "replans": 4,
                      "plan_time_s": {"count": 20, "p50": 0.003, "p95": 0.01, "max": 0.02},
                      "plan_times_s": times,
                      "behaviour": [{"time_s": 0.05 * i, "state": "follow", "reason": "path_clear"}
                                    for i in range(10)]})
    return (folder / RESULTS_FILE).stat().st_size


def _child(folder: str, n: int, mode: str) -> None:
    import matplotlib  # noqa: F401  (imported before the baseline: a fixed cost)

    from hybrid_planner.evaluation.campaign import run_campaign
    from hybrid_planner.evaluation.html_report import write_html_report
    from hybrid_planner.evaluation.outputs import CampaignOutputs
    from hybrid_planner.evaluation.report import write_report
    from hybrid_planner.evaluation.summary import summarize

    base = _peak_rss_mb()
    t0 = time.perf_counter()
    run = run_campaign(tasks_from_generator("unstructured", n, 1), folder)
    assert run.skipped == n and run.ran == 0
    if mode == "one_pass":
        outputs = CampaignOutputs(folder)
        for r in run.stream:
            outputs.add(r)
        summary = outputs.summary()
        outputs.finish(summary)
    else:
        records = list(run.stream) if mode == "in_memory" else run.stream
        summary = summarize(records)
        write_report(folder, records, summary)
        write_html_report(folder, records, summary)
    wall = time.perf_counter() - t0
    peak = _peak_rss_mb()
    print(json.dumps({"baseline_rss_mb": base, "peak_rss_mb": peak,
                      "report_time_s": round(wall, 2), "count": summary["count"]}))


def _peak_rss_mb() -> float:
    """This process's peak resident set (VmHWM), MB."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return round(int(line.split()[1]) / 1024, 1)
    return round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)


def _write_templates(path: Path, count: int) -> None:
    """``count`` real drives per environment (generate seed 424242, simulation seed 0),
    their records as ``evaluate`` writes them (without the worker's figure fields)."""
    from hybrid_planner.evaluation.campaign import SimulateRunner, tasks_from_generator

    runner = SimulateRunner()
    out: dict[str, list[dict[str, Any]]] = {}
    for env in ("unstructured", "semistructured"):
        out[env] = [runner(t.load(), t.seed) for t in tasks_from_generator(env, count, 424242)]
    path.write_text(json.dumps(out), encoding="utf-8")


TEMPLATES_ENV = "HYBRID_PLANNER_CANNED_RECORDS"
FAILURE_EVERY = 100  # one task in 100 answers with a failure (about the campaigns' rate)


class CannedRunner:
    """What a worker returns in ``--runner canned``: a real drive's record (from the file that
    ``$HYBRID_PLANNER_CANNED_RECORDS`` names, read once per worker) renamed for the task, the
    scenario having been generated by the worker as always. One task in FAILURE_EVERY is a
    real failure instead: the suite's road_closed scene (it stops, as it should) under the
    task's name, driven by the real runner with this runner's arguments, so its figure and
    replay are made where a real campaign makes them (the pool's workers write them, Dask's
    send them back) and the report's failure sections cost what they cost. Takes
    SimulateRunner's arguments."""

    _records: dict[str, list[dict[str, Any]]] | None = None

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.args = args  # for the real runner of a failure, made in the worker
        self.kwargs = kwargs

    def __call__(self, scenario: Any, seed: int) -> dict[str, Any]:
        if CannedRunner._records is None:
            CannedRunner._records = json.loads(
                Path(os.environ[TEMPLATES_ENV]).read_text(encoding="utf-8"))
        environment = scenario.name.split("-", 1)[0]  # generated names: ENV-sSEED-NNNN
        number = int(scenario.name.rsplit("-", 1)[-1])
        if number % FAILURE_EVERY == FAILURE_EVERY - 1:
            # A real failure, driven, drawn and replayed as the worker would, under the
            # task's name.
            from dataclasses import replace

            from hybrid_planner.scenario import load_scenario

            failing = load_scenario(ROOT / "examples" / "suite" / "road_closed.yaml")
            real = RealRunner(*self.args, **self.kwargs)
            rec = dict(real(replace(failing, name=scenario.name), seed))
            rec["environment"] = environment
            return rec
        records = CannedRunner._records[environment]
        rec = dict(records[number % len(records)])
        rec["environment"] = environment
        rec["scenario"] = scenario.name
        rec["seed"] = seed
        return rec


def _evaluate_child(environment: str, n: int, out: str, dask: str | None, runner: str,
                    templates: str) -> None:
    """One ``evaluate`` of n generated scenarios, in this fresh process; prints JSON."""
    import hybrid_planner.evaluation.campaign as campaign
    from hybrid_planner.cli import main as cli

    if runner == "canned":
        os.environ[TEMPLATES_ENV] = templates
        campaign.SimulateRunner = CannedRunner  # type: ignore[misc]
    argv = ["evaluate", "--environment", environment, "--count", str(n), "--seed", "1",
            "--out", out, "--no-progress"]
    argv += ["--dask", dask] if dask else ["--workers", "2"]
    t0 = time.perf_counter()
    rc = cli(argv)
    total = time.perf_counter() - t0
    summary = json.loads((Path(out) / "summary.json").read_text(encoding="utf-8"))
    print(json.dumps({"rc": rc, "peak_rss_mb": _peak_rss_mb(), "wall_s": round(total, 2),
                      "run_wall_s": summary["wall_time_s"],
                      "after_runs_s": round(total - summary["wall_time_s"], 2),
                      "count": summary["count"], "reached_goal": summary["reached_goal"],
                      "results_jsonl_mb": round((Path(out) / RESULTS_FILE).stat().st_size
                                                / 2**20, 1)}))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _evaluate_runs(engine: str, sizes: list[int], runner: str, templates_per_env: int,
                   environment: str) -> dict[str, Any]:
    rows = []
    procs: list[subprocess.Popen[bytes]] = []
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as d:
        templates = Path(d) / "templates.json"
        if runner == "canned":
            subprocess.run([sys.executable, __file__, "--templates-child", str(templates),
                            str(templates_per_env)], check=True)
            os.environ[TEMPLATES_ENV] = str(templates)  # for the Dask workers started below
        address = None
        try:
            if engine == "dask":
                port = _free_port()
                address = f"tcp://127.0.0.1:{port}"
                env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
                procs.append(subprocess.Popen(
                    [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host",
                     "127.0.0.1", "--port", str(port), "--dashboard-address", ":0"],
                    env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
                procs.append(subprocess.Popen(
                    [sys.executable, "-m", "distributed.cli.dask_worker", address,
                     "--nworkers", "2", "--nthreads", "1", "--no-dashboard"],
                    env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
                _wait_for_workers(address, 2)
            for n in sizes:
                out = Path(d) / f"run{n}"
                child = subprocess.run(
                    [sys.executable, __file__, "--evaluate-child", environment, str(n),
                     str(out), address or "", runner, str(templates)],
                    capture_output=True, text=True)
                if child.returncode != 0:
                    sys.exit(f"evaluate of {n} failed:\n{child.stdout[-2000:]}"
                             f"{child.stderr[-4000:]}")
                res = child.stdout
                rows.append({"scenarios": n, **json.loads(res.strip().splitlines()[-1])})
                shutil.rmtree(out, ignore_errors=True)
        finally:
            for p in procs[::-1]:
                p.terminate()
                p.wait(timeout=30)
    by = {r["scenarios"]: r for r in rows}
    lo, hi = min(sizes), max(sizes)
    return {"engine": engine, "runner": runner, "environment": environment, "runs": rows,
            f"peak_rss_ratio_{hi}_vs_{lo}": round(by[hi]["peak_rss_mb"] / by[lo]["peak_rss_mb"],
                                                  2),
            "load_average_1min": {"start": round(load0, 2),
                                  "end": round(os.getloadavg()[0], 2)},
            "cores": os.cpu_count()}


def _wait_for_workers(address: str, n: int, timeout_s: float = 60.0) -> None:
    from distributed import Client

    with Client(address, timeout="30s") as client:
        client.wait_for_workers(n, timeout=timeout_s)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000])
    ap.add_argument("--evaluate", choices=("pool", "dask"),
                    help="measure the whole evaluate command on this engine")
    ap.add_argument("--runner", choices=("canned", "real"), default="canned")
    ap.add_argument("--templates", type=int, default=10,
                    help="real drives per environment behind the canned records")
    ap.add_argument("--environment", choices=("unstructured", "semistructured"),
                    default="unstructured")
    ap.add_argument("--child", nargs=3, help=argparse.SUPPRESS)
    ap.add_argument("--templates-child", nargs=2, help=argparse.SUPPRESS)
    ap.add_argument("--evaluate-child", nargs=6, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        _child(args.child[0], int(args.child[1]), args.child[2])
        return
    if args.templates_child:
        _write_templates(Path(args.templates_child[0]), int(args.templates_child[1]))
        return
    if args.evaluate_child:
        env, n, out, dask, runner, templates = args.evaluate_child
        _evaluate_child(env, int(n), out, dask or None, runner, templates)
        return
    if args.evaluate:
        print(json.dumps(_evaluate_runs(args.evaluate, args.sizes, args.runner, args.templates,
                                        args.environment), indent=2))
        return
    rows = []
    load0 = os.getloadavg()[0]
    for n in args.sizes:
        with tempfile.TemporaryDirectory() as d:
            size = _write_lines(Path(d), n)
            for mode in MODES:
                out = subprocess.run([sys.executable, __file__, "--child", d, str(n), mode],
                                     check=True, capture_output=True, text=True).stdout
                rows.append({"scenarios": n, "mode": mode, "results_jsonl_mb":
                             round(size / 2**20, 1), **json.loads(out)})
    by = {(r["mode"], r["scenarios"]): r["peak_rss_mb"] for r in rows}
    lo, hi = min(args.sizes), max(args.sizes)
    ratios = {m: round(by[(m, hi)] / by[(m, lo)], 2) for m in MODES}
    print(json.dumps({"runs": rows, f"peak_rss_ratio_{hi}_vs_{lo}": ratios,
                      "load_average_1min": {"start": round(load0, 2),
                                            "end": round(os.getloadavg()[0], 2)},
                      "cores": os.cpu_count()}, indent=2))


if __name__ == "__main__":
    main()
