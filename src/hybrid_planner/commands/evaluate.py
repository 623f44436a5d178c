"""``hybrid-planner evaluate``: run a campaign in parallel, resumably; write the results, the
summary and the report."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import IO, Any

from ..fileio import dumps_json

MAX_TIME_LIMIT_S = 604800.0  # one week

HELP = ("run many scenarios in parallel (locally or on a Dask cluster) with a progress bar; "
        "re-running the same command resumes and skips finished scenarios")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("directory", nargs="?", metavar="DIR",
                        help="folder of scenario files (or generate them with --environment)")
    parser.add_argument("--environment", choices=("unstructured", "semistructured"),
                        help="generate the scenarios (with --count and --seed) instead of DIR")
    parser.add_argument("--count", type=int, metavar="N", help="scenarios to generate")
    parser.add_argument("--seed", type=int, metavar="S", help="generator seed")
    parser.add_argument("--sim-seed", type=int, default=0, metavar="N",
                        help="seed of every closed-loop run (default 0)")
    parser.add_argument("--out", required=True, metavar="DIR",
                        help="folder for results.jsonl, summary.json and report.md")
    parser.add_argument("--workers", type=int, metavar="K",
                        help="local processes (default: all cores)")
    parser.add_argument("--dask", metavar="ADDRESS",
                        help="run on the Dask scheduler at ADDRESS (needs the [cluster] extra)")
    parser.add_argument("--time-limit", type=float, default=120.0, metavar="SECONDS",
                        help="wall-time limit of one scenario; past it the scenario is an error "
                             "(default 120)")
    parser.add_argument("--save-results", action="store_true",
                        help="also keep every full result.json (all agents' states) as "
                             "DIR/results/<scenario>-seed<N>.json.gz")
    parser.add_argument("--no-plan-deadline", action="store_true",
                        help="plans end by their expansion budgets only, without the 0.8 s "
                             "wall-clock deadline: the same drives on a loaded machine as on an "
                             "idle one (plan times are still measured)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _tasks(args: argparse.Namespace) -> tuple[Sequence[Any], str]:
    from ..errors import InputError
    from ..evaluation.campaign import tasks_from_directory, tasks_from_generator
    from ._checks import nonnegative_int

    nonnegative_int("--sim-seed", args.sim_seed)
    generated = args.environment is not None
    if generated and args.directory is not None:
        raise InputError(f"{args.directory}: give a DIR of scenarios or --environment E "
                         "--count N --seed S, not both")
    if not generated and args.directory is None:
        raise InputError("evaluate: give a DIR of scenarios or --environment E --count N "
                         "--seed S")
    if generated:
        if args.count is None or args.seed is None:
            raise InputError("--environment needs --count N and --seed S")
        nonnegative_int("--seed", args.seed)
        return (tasks_from_generator(args.environment, args.count, args.seed, args.sim_seed),
                f"{args.count} generated {args.environment} scenarios, seed {args.seed}")
    if args.count is not None or args.seed is not None:
        raise InputError("--count and --seed go with --environment, not with DIR")
    tasks = tasks_from_directory(args.directory, args.sim_seed)
    return tasks, f"{len(tasks)} scenarios from {args.directory}"


class _Progress:
    """A rich progress bar: done/total, collisions so far, errors, ETA."""

    def __init__(self, enabled: bool) -> None:
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self.collisions = 0
        self.errors = 0
        self.bar = Progress(
            TextColumn("[bold]evaluate"), BarColumn(), MofNCompleteColumn(),
            TextColumn("collisions {task.fields[collisions]}  errors {task.fields[errors]}"),
            TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
            disable=not enabled, transient=False, console=Console(stderr=True),
        )
        self.task_id: Any = None

    def _count(self, rec: dict[str, Any]) -> None:
        self.collisions += rec.get("outcome") == "collision"
        self.errors += rec.get("outcome") == "error"

    def start(self, total: int, done: Any) -> None:
        for rec in done:
            self._count(rec)
        self.bar.start()
        self.task_id = self.bar.add_task("evaluate", total=total, completed=len(done),
                                         collisions=self.collisions, errors=self.errors)

    def advance(self, rec: dict[str, Any]) -> None:
        self._count(rec)
        self.bar.update(self.task_id, advance=1, collisions=self.collisions, errors=self.errors)

    def stop(self) -> None:
        self.bar.stop()


def _task_index(tasks: Sequence[Any]) -> dict[tuple[str, int], int]:
    """(scenario, seed) -> position in ``tasks`` (built only when a failure needs a re-run)."""
    return {t.key: i for i, t in enumerate(tasks)}


def _figure_maker(tasks: Sequence[Any], plan_deadline: bool = True) -> Any:
    """Re-runs a failed scenario to draw its figure when its worker could not (Dask workers on
    other machines); None when the figure module is not there."""
    try:
        from ..viz.figure import save_figure
    except ImportError:
        return None
    from ..evaluation.campaign import simulate_kwargs
    by_key: dict[tuple[str, int], int] = {}

    def make(record: dict[str, Any], path: Path) -> None:
        from ..sim.loop import simulate

        if not by_key:
            by_key.update(_task_index(tasks))
        task = tasks[by_key[(record["scenario"], record["seed"])]]
        scenario = task.load()
        save_figure(scenario, simulate(scenario, seed=task.seed,
                                       **simulate_kwargs(scenario, plan_deadline)), path)

    return make


def _make_replays(tasks: Sequence[Any], records: Iterable[Any], folder: Path,
                  limit: int = 50, plan_deadline: bool = True) -> Iterator[Any]:
    """Replays of the failed runs that have none (Dask workers cannot write them here): each
    costs a re-run, so at most ``limit``; a failure to make one is noted, never fatal."""
    from ..evaluation.campaign import simulate_kwargs
    from ..evaluation.html_report import replay_filename
    from ..sim.loop import simulate
    from ..sim.recording import Recording
    from ..viz.replay import save_replay

    by_key: dict[tuple[str, int], int] = {}
    made = 0
    for rec in records:
        rec = dict(rec)
        key = (rec.get("scenario"), rec.get("seed"))
        if (rec.get("outcome") not in ("reached_goal", "error") and not rec.get("replay")
                and made < limit):
            if not by_key:
                by_key.update(_task_index(tasks))
            if key not in by_key:
                yield rec
                continue
            task = tasks[by_key[key]]
            try:
                scenario = task.load()
                recording = Recording()
                result = simulate(scenario, seed=task.seed, recorder=recording,
                                  **simulate_kwargs(scenario, plan_deadline))
                folder.mkdir(parents=True, exist_ok=True)
                name = replay_filename(scenario.name, task.seed)
                save_replay(scenario, result.to_dict(), recording, folder / name)
                rec["replay"] = f"{folder.name}/{name}"
                made += 1
            except Exception as exc:
                rec["replay_error"] = f"{type(exc).__name__}: {exc}"
        yield rec


def _check_outputs(out: Path) -> None:
    """Refuse up front what would fail only after the whole campaign (a folder named like an
    output file), so that no run time is lost."""
    from ..errors import InputError
    from ..evaluation.campaign import RESULTS_FILE
    from ..evaluation.html_report import REPLAYS_DIR, REPORT_HTML
    from ..evaluation.report import FIGURES_DIR

    for name in (RESULTS_FILE, "summary.json", "report.md", REPORT_HTML):
        if (out / name).exists() and not (out / name).is_file():
            raise InputError(f"{out / name}: --out: exists and is not a file")
    for folder in (FIGURES_DIR, REPLAYS_DIR):
        if (out / folder).exists() and not (out / folder).is_dir():
            raise InputError(f"{out / folder}: --out: exists and is not a directory")


LOCK_FILE = ".evaluate.lock"


def _lock(out: Path) -> IO[bytes] | None:
    """Hold an exclusive lock on ``out`` while the campaign runs: two campaigns appending to
    one results.jsonl would run (and record) every scenario twice. The kernel drops the lock
    when the process ends, even by ``kill -9``, so a resume is never blocked by a stale lock.
    None where ``fcntl`` does not exist (not POSIX)."""
    from ..errors import InputError
    from ._checks import output_error

    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        return None
    try:
        handle = open(out / LOCK_FILE, "ab")  # held (and locked) until the campaign ends
    except OSError as exc:
        raise output_error(exc, "--out") from None
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.close()
        raise InputError(f"{out}: --out: another evaluate is running on this folder (wait for "
                         "it, or stop it and re-run to resume)") from None
    return handle


def _check_dask_address(address: str) -> None:
    """A malformed address made ``distributed.Client`` raise ValueError (an internal error);
    refuse it as a bad option before the scenarios are read. Without the extra installed the
    campaign itself says which extra to install."""
    from ..errors import InputError

    try:
        from distributed.comm.addressing import parse_address, parse_host_port
    except ImportError:
        return
    try:
        scheme, location = parse_address(address)
        if scheme in ("tcp", "tls"):
            port = parse_host_port(location)[1]
            if not 0 < port < 65536:
                raise ValueError(f"port {port} out of range")
    except ValueError as exc:
        raise InputError(f"--dask: {address!r} is not a scheduler address ({exc}); "
                         "expected e.g. tcp://HOST:8786") from None


def run(args: argparse.Namespace) -> int:
    from ..errors import InputError
    from ._checks import output_error
    from ._drive import prepare_out_dir

    if args.dask is not None:
        _check_dask_address(args.dask)
        if args.save_results:
            raise InputError("--save-results: not with --dask (the cluster's workers may not "
                             "share the --out folder)")
    tasks, what = _tasks(args)
    # Timers overflow past about 1e9 s; a week is far beyond any one drive (default 120 s).
    if not (args.time_limit > 0 and args.time_limit <= MAX_TIME_LIMIT_S):
        raise InputError(f"--time-limit: must be a number of seconds in (0, "
                         f"{MAX_TIME_LIMIT_S:g}], got {args.time_limit:g}")
    out = prepare_out_dir(args.out)
    _check_outputs(out)
    lock = _lock(out)
    try:
        return _evaluate(args, tasks, what, out)
    except KeyboardInterrupt:
        # Every finished scenario is already on disk (appended, fsync'd): say how to go on.
        sys.stderr.write(f"interrupted; finished scenarios are kept in "
                         f"{out / 'results.jsonl'}, the same command resumes\n")
        return 130
    except OSError as exc:
        if exc.filename is None:
            raise  # not a file of ours: an internal error
        raise output_error(exc, "--out") from None
    finally:
        if lock is not None:
            lock.close()


def _evaluate(args: argparse.Namespace, tasks: Sequence[Any], what: str, out: Path) -> int:
    from ..evaluation.campaign import RESULTS_DIR, SimulateRunner, run_campaign
    from ..evaluation.html_report import REPLAYS_DIR
    from ..evaluation.outputs import CampaignOutputs
    from ..evaluation.report import FIGURES_DIR
    from ..fileio import TMP_SUFFIX

    # Workers on a cluster may not see this folder: they send a failure's figure and replay
    # back with its record (inline_artifacts), and the parent writes them here.
    results_dir = None
    if args.save_results:
        results_dir = out / RESULTS_DIR
        results_dir.mkdir(exist_ok=True)
        for stale in results_dir.glob(f".*{TMP_SUFFIX}"):  # left by a killed worker
            stale.unlink(missing_ok=True)
    runner = SimulateRunner(None if args.dask else str((out / FIGURES_DIR).resolve()),
                            None if results_dir is None else str(results_dir.resolve()),
                            replay_dir=None if args.dask else str((out / REPLAYS_DIR).resolve()),
                            plan_deadline=not args.no_plan_deadline,
                            inline_artifacts=bool(args.dask))
    progress = _Progress(enabled=not args.no_progress and sys.stderr.isatty())
    t0 = time.perf_counter()
    try:
        result = run_campaign(tasks, out, runner=runner, workers=args.workers,
                              time_limit_s=args.time_limit, dask_address=args.dask,
                              on_start=progress.start, on_result=progress.advance)
    finally:
        progress.stop()
    wall = time.perf_counter() - t0
    notes = [what, f"{result.ran} run now, {result.skipped} already in results.jsonl; "
             f"wall time of this invocation {wall:.1f} s"]
    if args.no_plan_deadline:
        notes.append("plans without the wall-clock deadline (--no-plan-deadline): each search "
                     "ends by its expansion budgets")
    if result.torn_tail:
        notes.append("the last line of results.jsonl was torn (an interrupted write) and was "
                     "dropped; that scenario ran again")
    if result.bad_lines:
        # Not fatal (the rest of the file is good), but never silent: those scenarios ran again.
        n = result.bad_lines
        bad = (f"{n} line{'s' if n > 1 else ''} of results.jsonl {'are' if n > 1 else 'is'} "
               f"not {'result objects' if n > 1 else 'a result object'} and ignored")
        notes.append(bad)
        sys.stderr.write(f"{out / 'results.jsonl'}: warning: {bad}\n")
    if result.extra_records:
        notes.append(f"results.jsonl holds {result.extra_records} lines of other scenarios, "
                     "left out of this report")
    # One pass over results.jsonl (streamed, never all in memory) feeds the summary,
    # report.md and report.html together.
    outputs = CampaignOutputs(out, figure_maker=_figure_maker(tasks, not args.no_plan_deadline))
    records: Iterable[Any] = result.stream
    if args.dask:  # a failure whose worker sent no replay (an older line): make it now
        records = _make_replays(tasks, records, out / REPLAYS_DIR,
                                plan_deadline=not args.no_plan_deadline)
    try:
        for rec in records:
            outputs.add(rec)
    except BaseException:
        outputs.close()
        raise
    summary = outputs.summary()
    summary["wall_time_s"] = round(wall, 3)
    summary["resumed"] = result.skipped
    (out / "summary.json").write_text(dumps_json(summary, indent=2) + "\n", encoding="utf-8")
    outputs.finish(summary, title=f"Campaign: {what}", notes=notes)
    sys.stdout.write(
        f"{summary['count']} scenarios: {summary['reached_goal']} reached the goal, "
        f"{summary['collisions']} collisions, {summary['timeouts']} timeouts, "
        f"{summary['stopped']} stopped, {summary['errors']} errors; plan time p95 "
        f"{summary['plan_time_s']['p95']} s, max {summary['plan_time_s']['max']} s (a plan "
        f"call, all its requests: max {summary['plan_call_time_s']['max']} s); "
        f"{wall:.1f} s -> {out / 'report.md'}, {out / 'report.html'}\n")
    return 0
