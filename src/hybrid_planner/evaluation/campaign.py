"""Campaigns: many scenarios run in parallel, each result appended to ``results.jsonl`` as it
finishes, resumable after Ctrl-C or ``kill -9``.

The unit of work is a :class:`Task` (a scenario file, its text, or a generated scenario, plus
the simulation seed); its key ``(scenario name, seed)`` identifies its line in the results.
The function that runs one scenario is injectable (``runner(scenario, seed) -> dict``, a
module-level function so that it pickles); the default is the closed loop
:func:`hybrid_planner.sim.loop.simulate`, imported lazily. A runner may also have a
``warm_up()`` (no arguments, no result): every worker process calls it once, before it takes
its first task, so that the per-task time limit never counts what a process loads once (the
default runner's loads the closed loop's compiled kernels: :func:`hybrid_planner.sim.loop.warm_up`).

Fault isolation. Locally every worker is a process of its own (``forkserver`` or ``spawn``,
never ``fork``: a forked copy of a parent holding threads and locks can hang). The parent hands
each worker one task at a time, so it always knows which scenario a worker held: a scenario
that raises is recorded with ``outcome: error`` and its message; one that runs past the time
limit is stopped by an alarm in the worker (soft) or by killing the worker (hard, when the
scenario does not return to Python), and that worker is replaced either way; a worker that
dies (a signal, ``os._exit``) is recorded as an error of the scenario it held and replaced,
and the campaign goes on.

Durability. Only the parent writes the file: one JSON object per line, written with one
``write`` call, flushed and ``os.fsync``'d before the next. A kill can therefore tear at most
the last line; on resume a last line without its newline (or not valid JSON) is cut off and
that scenario runs again, so nothing is lost and nothing is duplicated.
"""

from __future__ import annotations

import gzip
import json
import math
import multiprocessing
import os
import signal
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import TYPE_CHECKING, Any, overload

from ..errors import InputError
from ..fileio import atomic_write_bytes, dumps_json

if TYPE_CHECKING:  # pragma: no cover
    from ..scenario.model import Scenario

Record = dict[str, Any]
Runner = Callable[["Scenario", int], Mapping[str, Any]]
RESULTS_FILE = "results.jsonl"
RESULTS_DIR = "results"  # evaluate --save-results: one full result per run, gzip JSON
SCENARIO_SUFFIXES = (".yaml", ".yml", ".json")
# Fields of a result too bulky for one line per scenario (every agent's state every dt_s).
BULKY_FIELDS = ("agents",)
# A record's files made by a worker that cannot write into the campaign's folder (a Dask
# worker on another machine): {"figure" | "replay": (path relative to the folder, bytes)}.
# run_campaign writes them there and names them in the record; never in results.jsonl.
ARTIFACTS_KEY = "_artifacts"


@dataclass(frozen=True)
class Task:
    """One scenario to run with one simulation seed.

    One source: ``path`` (a scenario file the worker reads), ``text`` (the file's content,
    for workers that do not share the file system; ``path`` then only names it) or ``generate``
    (``(environment, generator seed, index)`` of :mod:`hybrid_planner.scenario.generate`).
    """

    name: str
    seed: int = 0
    environment: str | None = None
    path: str | None = None
    text: str | None = None
    generate: tuple[str, int, int] | None = None

    def __post_init__(self) -> None:
        if (self.generate is None) == (self.path is None and self.text is None):
            raise ValueError("Task: give a file (path and/or its text) or generate, not both")

    @property
    def key(self) -> tuple[str, int]:
        return (self.name, self.seed)

    def load(self) -> Scenario:
        """The scenario (reads, parses or generates it; raises ScenarioError if invalid)."""
        if self.generate is not None:
            from ..scenario.generate import generate_scenario

            env, gen_seed, index = self.generate
            return generate_scenario(env, gen_seed, index)
        from ..scenario.io import load_scenario, loads_scenario

        if self.text is not None:
            source = self.path or self.name
            return loads_scenario(self.text, source, as_json=source.lower().endswith(".json"))
        assert self.path is not None
        return load_scenario(self.path)

    def with_text(self) -> Task:
        """The same task carrying its file's content (for remote workers)."""
        if self.path is None or self.text is not None:
            return self
        return replace(self, text=Path(self.path).read_text(encoding="utf-8"))


def key_of(record: Mapping[str, Any]) -> tuple[str, int] | None:
    """The (scenario, seed) key of a result line, or None if the line has none."""
    name, seed = record.get("scenario"), record.get("seed")
    if not isinstance(name, str) or isinstance(seed, bool) or not isinstance(seed, int):
        return None
    return (name, seed)


class GeneratedTasks(Sequence[Task]):
    """The tasks of generated scenarios 0..count-1, made when asked for (a 100,000-scenario
    campaign holds no list of tasks); each worker generates its own scenario."""

    def __init__(self, environment: str, count: int, gen_seed: int, seed: int = 0) -> None:
        self.environment, self.size, self.gen_seed, self.seed = (environment, count,
                                                                  gen_seed, seed)

    def __len__(self) -> int:
        return self.size

    def _task(self, i: int) -> Task:
        from ..scenario.generate import scenario_name

        env, gen = self.environment, self.gen_seed
        return Task(name=scenario_name(env, gen, i), seed=self.seed, environment=env,
                    generate=(env, gen, i))

    @overload
    def __getitem__(self, index: int) -> Task: ...

    @overload
    def __getitem__(self, index: slice) -> list[Task]: ...

    def __getitem__(self, index: int | slice) -> Task | list[Task]:
        if isinstance(index, slice):
            return [self._task(i) for i in range(*index.indices(self.size))]
        if index < 0:
            index += self.size
        if not 0 <= index < self.size:
            raise IndexError(index)
        return self._task(index)

    def __iter__(self) -> Iterator[Task]:
        return (self._task(i) for i in range(self.size))


def tasks_from_generator(environment: str, count: int, gen_seed: int, seed: int = 0
                         ) -> GeneratedTasks:
    """Tasks for generated scenarios 0..count-1 (a lazy sequence; each worker generates its
    own scenario)."""
    if count < 1:
        raise InputError(f"--count: must be >= 1, got {count}")
    return GeneratedTasks(environment, count, gen_seed, seed)


def tasks_from_directory(directory: str | Path, seed: int = 0) -> list[Task]:
    """Tasks for every scenario file (``*.yaml``, ``*.yml``, ``*.json``) of ``directory``,
    sorted by file name. Every file is validated here, so that a bad file is reported before
    the campaign starts (ScenarioError) rather than as one error line among thousands."""
    from ..scenario.io import load_scenario

    d = Path(directory)
    if not d.is_dir():
        raise InputError(f"{directory}: not a directory of scenario files")
    files = sorted(p for p in d.iterdir() if p.suffix.lower() in SCENARIO_SUFFIXES
                   and p.is_file())
    if not files:
        raise InputError(f"{directory}: no scenario files (*.yaml, *.yml, *.json)")
    tasks: list[Task] = []
    seen: dict[str, Path] = {}
    for p in files:
        scenario = load_scenario(p)
        if scenario.name in seen:
            raise InputError(f"{p}: name: scenario name {scenario.name!r} also used by "
                             f"{seen[scenario.name]} (results are keyed by name)")
        seen[scenario.name] = p
        tasks.append(Task(name=scenario.name, seed=seed, environment=scenario.environment,
                          path=str(p.resolve())))
    return tasks


# --- running one scenario (inside a worker) --------------------------------------------------


def figure_filename(name: str, seed: int) -> str:
    """File name of a scenario's figure in a campaign's ``figures/`` folder."""
    return f"{name}-seed{seed}.png"


def result_filename(name: str, seed: int) -> str:
    """File name of a scenario's full result in a campaign's ``results/`` folder."""
    return f"{name}-seed{seed}.json.gz"


def save_full_result(path: str | Path, result: Mapping[str, Any]) -> None:
    """Write a full ``result.json`` object gzip-compressed, atomically (a killed worker leaves
    no half file under ``path``; a re-run overwrites it whole)."""
    data = dumps_json(_plain(result), separators=(",", ":")).encode("utf-8")
    atomic_write_bytes(path, gzip.compress(data, compresslevel=6, mtime=0))


def load_full_result(path: str | Path) -> Any:
    """Read a file of :func:`save_full_result`: the ``result.json`` object."""
    return json.loads(gzip.decompress(Path(path).read_bytes()).decode("utf-8"))


NO_DEADLINE_S = 3600.0  # the largest time_limit_s PlannerParams takes: no deadline at all


def simulate_kwargs(scenario: Scenario, plan_deadline: bool = True) -> dict[str, Any]:
    """Keyword arguments of ``simulate`` for a campaign's drive: none by default; without the
    plan deadline, the closed loop's 0.8 s (``TimingParams.plan_time_limit_s``) and the
    planner's ``time_limit_s`` are lifted, so that every search ends by its expansion budgets
    alone (``max_expansions``, the ladder's reverse and optional budgets) and a drive is the
    same on a loaded machine as on an idle one (the plans' wall times are still measured)."""
    if plan_deadline:
        return {}
    from ..planning import PlannerParams
    from ..sim.loop import SimParams, TimingParams

    planner = PlannerParams.from_overrides(scenario.planner_overrides)
    return {"params": SimParams(timing=TimingParams(plan_time_limit_s=NO_DEADLINE_S)),
            "planner_params": planner.replace(time_limit_s=NO_DEADLINE_S)}


@dataclass(frozen=True)
class SimulateRunner:
    """The default runner: the closed loop, as the ``result.json`` object.

    With ``figure_dir`` set, a run that did not reach its goal draws its figure there while
    the full result is still in memory (``figure`` in the record then names it); a failing
    figure is noted (``figure_error``), never an error of the scenario. With ``results_dir``
    set, every run's full result (all agents' states) is kept there as
    :func:`result_filename` (``result_file`` in the record names it). With ``replay_dir``
    set, a run that did not reach its goal also writes its ``replay.html`` there (``replay``
    in the record names it; a failure is noted as ``replay_error``). With ``plan_deadline``
    False, the plans have no wall-clock deadline (:func:`simulate_kwargs`). With
    ``inline_artifacts`` (Dask: the workers may not share the campaign's folder), a run that
    did not reach its goal draws its figure and replay in a temporary folder of the worker and
    returns their bytes under :data:`ARTIFACTS_KEY`; :func:`run_campaign` writes them into the
    campaign's folder, so the parent never re-runs a failure to draw it.
    """

    figure_dir: str | None = None
    results_dir: str | None = None
    replay_dir: str | None = None
    plan_deadline: bool = True
    inline_artifacts: bool = False

    def __call__(self, scenario: Scenario, seed: int) -> Record:
        if self.inline_artifacts:
            return self._with_artifacts(scenario, seed)
        from ..sim.loop import simulate
        from ..sim.recording import Recording

        recording = Recording() if self.replay_dir is not None else None
        result = simulate(scenario, seed=seed, recorder=recording,
                          **simulate_kwargs(scenario, self.plan_deadline))
        if self.results_dir is not None:
            folder = Path(self.results_dir)
            folder.mkdir(parents=True, exist_ok=True)
            save_full_result(folder / result_filename(scenario.name, seed), result.to_dict())
        try:
            rec = dict(result.to_dict(include_states=False))
        except TypeError:
            rec = dict(result.to_dict())
        if self.results_dir is not None:
            rec["result_file"] = (f"{Path(self.results_dir).name}/"
                                  f"{result_filename(scenario.name, seed)}")
        if self.figure_dir is not None and rec.get("outcome") != "reached_goal":
            name = figure_filename(scenario.name, seed)
            try:
                from ..viz.figure import save_figure

                Path(self.figure_dir).mkdir(parents=True, exist_ok=True)
                save_figure(scenario, result, Path(self.figure_dir) / name)
                rec["figure"] = f"{Path(self.figure_dir).name}/{name}"
            except Exception as exc:
                rec["figure_error"] = f"{type(exc).__name__}: {exc}"
        if self.replay_dir is not None and rec.get("outcome") != "reached_goal":
            try:
                from ..viz.replay import save_replay
                from .html_report import replay_filename

                name = replay_filename(scenario.name, seed)
                Path(self.replay_dir).mkdir(parents=True, exist_ok=True)
                save_replay(scenario, result.to_dict(), recording, Path(self.replay_dir) / name)
                rec["replay"] = f"{Path(self.replay_dir).name}/{name}"
            except Exception as exc:
                rec["replay_error"] = f"{type(exc).__name__}: {exc}"
        return rec

    def warm_up(self) -> None:
        """Load the closed loop's compiled kernels (:func:`hybrid_planner.sim.loop.warm_up`):
        a worker calls it before its first task, outside the task's time limit."""
        from ..sim.loop import warm_up

        warm_up()

    def _with_artifacts(self, scenario: Scenario, seed: int) -> Record:
        import tempfile

        from .html_report import REPLAYS_DIR
        from .report import FIGURES_DIR

        with tempfile.TemporaryDirectory(prefix="hybrid-planner-") as tmp:
            inner = replace(self, figure_dir=str(Path(tmp) / FIGURES_DIR),
                            replay_dir=str(Path(tmp) / REPLAYS_DIR), inline_artifacts=False)
            rec = inner(scenario, seed)
            files = {kind: (str(rec[kind]), (Path(tmp) / str(rec[kind])).read_bytes())
                     for kind in ("figure", "replay") if rec.get(kind)}
        if files:
            rec[ARTIFACTS_KEY] = files
        return rec


simulate_runner = SimulateRunner()


def store_artifacts(rec: Record, out_dir: Path) -> Record:
    """Write the files a worker returned under :data:`ARTIFACTS_KEY` into ``out_dir`` (each at
    its relative path, which must stay inside it) and name them in the record; a file that
    cannot be written is noted (``figure_error``, ``replay_error``), never an error of the
    scenario. The record is returned without the bytes."""
    files = rec.pop(ARTIFACTS_KEY, None)
    if not isinstance(files, Mapping):
        return rec
    for kind, item in files.items():
        try:
            rel, data = item
            rel_path = Path(str(rel))
            if rel_path.is_absolute() or ".." in rel_path.parts or not isinstance(data, bytes):
                raise ValueError(f"not a file of the campaign's folder: {rel!r}")
            path = out_dir / rel_path
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(path, data)
            rec[str(kind)] = rel_path.as_posix()
        except (OSError, ValueError, TypeError) as exc:
            rec.pop(str(kind), None)
            rec[f"{kind}_error"] = f"{type(exc).__name__}: {exc}"
    return rec


class TimeLimitExceeded(Exception):
    """Raised inside a worker when a scenario runs past its time limit."""


TIME_LIMIT_ERROR = "exceeded the time limit"  # how the error of a scenario stopped there begins


def _plain(value: Any) -> Any:
    """JSON-ready plain values: numpy scalars and arrays unwrapped, NaN and infinity None."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):
        return _plain(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if value is None or isinstance(value, (str, int, float, bool)):
        return value
    raise TypeError(f"result field of type {type(value).__name__} is not JSON-ready")


def error_record(task: Task, message: str, wall_time_s: float | None = None) -> Record:
    """The result line of a scenario that raised, hung or lost its worker."""
    rec: Record = {"scenario": task.name, "environment": task.environment, "seed": task.seed,
                   "outcome": "error", "error": " ".join(message.split()) or "error",
                   "collided": False, "reached_goal": False}
    if wall_time_s is not None:
        rec["wall_time_s"] = round(wall_time_s, 4)
    return rec


def compact_result(result: Mapping[str, Any]) -> Record:
    """A result without its bulky per-step fields (:data:`BULKY_FIELDS`), as plain values."""
    return {k: _plain(v) for k, v in result.items() if k not in BULKY_FIELDS}


_WARMED_UP: set[tuple[str, str]] = set()  # the runners' warm-ups done in this process
_WARM_UP_LOCK = threading.Lock()


def warm_up_runner(runner: Runner) -> None:
    """Call ``runner.warm_up()`` if the runner has one, once per process for each warm-up
    (the campaign's workers call it before they take a task; Dask worker threads wait for
    the one that runs it). A warm-up that raises is not retried: the tasks then load what
    they need themselves, and report their own errors."""
    warm = getattr(runner, "warm_up", None)
    if not callable(warm):
        return
    key = (str(getattr(warm, "__module__", "")),
           str(getattr(warm, "__qualname__", type(runner).__qualname__)))
    with _WARM_UP_LOCK:
        if key in _WARMED_UP:
            return
        try:
            warm()
        except Exception:
            pass
        _WARMED_UP.add(key)


def _call_with_limit(runner: Runner, scenario: Scenario, seed: int,
                     time_limit_s: float | None) -> Mapping[str, Any]:
    if time_limit_s is None:
        return runner(scenario, seed)
    if threading.current_thread() is threading.main_thread() and hasattr(signal, "setitimer"):
        def on_alarm(signum: int, frame: Any) -> None:
            raise TimeLimitExceeded

        previous = signal.signal(signal.SIGALRM, on_alarm)
        signal.setitimer(signal.ITIMER_REAL, time_limit_s)
        try:
            return runner(scenario, seed)
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
            signal.signal(signal.SIGALRM, previous)
    # Not the main thread (a Dask worker thread): no alarms there, so wait for a helper
    # thread. A thread cannot be killed; past the limit its result is abandoned.
    box: dict[str, Any] = {}

    def target() -> None:
        try:
            box["result"] = runner(scenario, seed)
        except BaseException as exc:  # handed to the waiting thread
            box["error"] = exc

    th = threading.Thread(target=target, daemon=True, name="hybrid-planner-scenario")
    th.start()
    th.join(time_limit_s)
    if th.is_alive():
        raise TimeLimitExceeded
    if "error" in box:
        raise box["error"]
    return box["result"]


def execute(task: Task, runner: Runner = simulate_runner,
            time_limit_s: float | None = None) -> Record:
    """Run one task and return its result line; never raises for a failing scenario."""
    t0 = time.perf_counter()
    try:
        scenario = task.load()
        result = _call_with_limit(runner, scenario, task.seed, time_limit_s)
        if not isinstance(result, Mapping):
            raise TypeError(f"the runner returned {type(result).__name__}, not a mapping")
        artifacts = result.get(ARTIFACTS_KEY)  # bytes for the parent, not for the line
        rec = compact_result({k: v for k, v in result.items() if k != ARTIFACTS_KEY})
        dumps_json(rec)
        if artifacts is not None:
            rec[ARTIFACTS_KEY] = artifacts
    except TimeLimitExceeded:
        return error_record(task, f"{TIME_LIMIT_ERROR} of {time_limit_s:g} s",
                            time.perf_counter() - t0)
    except Exception as exc:
        return error_record(task, f"{type(exc).__name__}: {exc}", time.perf_counter() - t0)
    rec["scenario"], rec["seed"] = task.name, task.seed
    if task.environment is not None:
        rec.setdefault("environment", task.environment)
    rec.setdefault("wall_time_s", round(time.perf_counter() - t0, 4))
    return rec


# --- the results file --------------------------------------------------------------------------


@dataclass(frozen=True)
class ResultsFile:
    """What a ``results.jsonl`` holds: the parsed records in file order, whether its last
    line was torn (and cut off), and how many other lines could not be read."""

    records: tuple[Record, ...]
    torn_tail: bool = False
    bad_lines: int = 0


def read_results(path: str | Path, repair: bool = False) -> ResultsFile:
    """Read a results file. A last line without its newline is a write a kill interrupted:
    it is ignored and, with ``repair``, cut off the file so that appends start on a clean line.
    A missing file reads as empty."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        return ResultsFile(())
    torn = bool(data) and not data.endswith(b"\n")
    keep = data.rfind(b"\n") + 1 if torn else len(data)
    records: list[Record] = []
    bad = 0
    for line in data[:keep].splitlines():
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except ValueError:
            bad += 1
            continue
        if isinstance(rec, dict) and key_of(rec) is not None:
            records.append(rec)
        else:
            bad += 1
    if torn and repair:
        with open(p, "r+b") as f:
            f.truncate(keep)
            f.flush()
            os.fsync(f.fileno())
    return ResultsFile(tuple(records), torn, bad)


def scan_results(path: str | Path, repair: bool = False
                 ) -> Iterator[tuple[int, Record | None]]:
    """Stream a results file line by line: ``(byte offset, record)`` per non-blank line,
    ``record`` None for a line that is not a result object. A torn last line (no newline) is
    not yielded and, with ``repair``, cut off the file once the scan reaches it."""
    p = Path(path)
    try:
        f = open(p, "rb")
    except FileNotFoundError:
        return
    offset = 0
    torn_at: int | None = None
    with f:
        for line in f:
            here, offset = offset, offset + len(line)
            if not line.endswith(b"\n"):
                torn_at = here
                break
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
            except ValueError:
                yield here, None
                continue
            yield here, rec if isinstance(rec, dict) and key_of(rec) is not None else None
    if torn_at is not None and repair:
        with open(p, "r+b") as g:
            g.truncate(torn_at)
            g.flush()
            os.fsync(g.fileno())


def read_line_at(path: str | Path, offset: int) -> Record:
    """The record on the line that starts at byte ``offset`` of a results file."""
    with open(path, "rb") as f:
        f.seek(offset)
        rec: Record = json.loads(f.readline())
    return rec


class RecordStream:
    """The records of some keys of a results file in the keys' order, re-read from the file
    on every iteration (nothing but one byte offset per key is kept in memory)."""

    def __init__(self, path: str | Path, keys: Iterable[tuple[str, int]],
                 offsets: Mapping[tuple[str, int], int]) -> None:
        self.path = Path(path)
        self._keys = keys
        self._offsets = offsets

    def __len__(self) -> int:
        return sum(1 for k in self._keys if k in self._offsets)

    def __iter__(self) -> Iterator[Record]:
        if not self._offsets:  # nothing recorded (the file may not exist yet)
            return
        with open(self.path, "rb") as f:
            for k in self._keys:
                off = self._offsets.get(k)
                if off is not None:
                    f.seek(off)
                    yield json.loads(f.readline())


class ResultWriter:
    """Appends one record per line; each line is on disk (fsync) before ``append`` returns."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._f = open(self.path, "ab")

    def append(self, record: Mapping[str, Any]) -> int:
        """Append one line; returns the byte offset where it starts."""
        line = dumps_json(_plain(record), separators=(",", ":")) + "\n"
        offset = self._f.seek(0, os.SEEK_END)
        self._f.write(line.encode("utf-8"))
        self._f.flush()
        os.fsync(self._f.fileno())
        return offset

    def close(self) -> None:
        self._f.close()

    def __enter__(self) -> ResultWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# --- the campaign ------------------------------------------------------------------------------


@dataclass(frozen=True)
class CampaignRun:
    """What :func:`run_campaign` did: every task's record (from the file or new, in task
    order; ``stream`` re-reads them from the file one at a time, ``records`` loads them all),
    how many were already there, how many ran now, and repairs of the file."""

    stream: RecordStream
    skipped: int
    ran: int
    torn_tail: bool = False
    bad_lines: int = 0
    extra_records: int = 0  # lines of the file that belong to no task of this campaign
    wall_time_s: float = 0.0
    missing: tuple[tuple[str, int], ...] = field(default=())

    @property
    def records(self) -> tuple[Record, ...]:
        """Every task's record, all in memory (small campaigns; at scale iterate ``stream``)."""
        return tuple(self.stream)


OnStart = Callable[[int, RecordStream], None]
OnResult = Callable[[Record], None]


def default_workers() -> int:
    """Every core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def run_campaign(tasks: Sequence[Task], out_dir: str | Path, *, runner: Runner = simulate_runner,
                 workers: int | None = None, time_limit_s: float | None = None,
                 dask_address: str | None = None, dask_client: Any = None,
                 start_method: str | None = None, on_start: OnStart | None = None,
                 on_result: OnResult | None = None) -> CampaignRun:
    """Run every task not yet in ``out_dir/results.jsonl`` and append its record there.

    ``workers`` local processes (default: every core), or the Dask cluster at
    ``dask_address`` (or an existing ``distributed.Client``), which needs the ``[cluster]``
    extra. ``time_limit_s`` bounds each scenario's wall time (s). ``on_start(total, done)`` is
    called once with the records already in the file, ``on_result(record)`` after each new
    line is on disk (for progress bars; the campaign itself prints nothing).
    """
    if workers is not None and workers < 1:
        raise InputError(f"--workers: must be >= 1, got {workers}")
    if time_limit_s is not None and not time_limit_s > 0:
        raise InputError(f"--time-limit: must be > 0, got {time_limit_s:g}")
    wanted: set[tuple[str, int]] = set()
    for t in tasks:
        if t.key in wanted:
            raise InputError(f"scenario {t.key[0]!r} with seed {t.key[1]} appears twice in "
                             "the campaign")
        wanted.add(t.key)
    keys = _Keys(tasks)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / RESULTS_FILE
    t0 = time.perf_counter()
    # Only one byte offset per finished key is kept, never the records.
    offsets: dict[tuple[str, int], int] = {}
    extra = bad = 0
    torn = path.is_file() and path.stat().st_size > 0 and not _ends_with_newline(path)
    for offset, rec in scan_results(path, repair=True):
        k = None if rec is None else key_of(rec)
        if k is None:
            bad += 1
        elif k in wanted:
            offsets.setdefault(k, offset)
        else:
            extra += 1
    skipped = len(offsets)
    if on_start is not None:
        on_start(len(tasks), RecordStream(path, keys, dict(offsets)))
    with ResultWriter(path) as writer:
        def emit(rec: Record) -> None:
            rec = store_artifacts(rec, out)
            offset = writer.append(rec)
            k = key_of(rec)
            if k is not None:
                offsets[k] = offset
            if on_result is not None:
                on_result(rec)

        todo = (t for t in tasks if t.key not in offsets)
        if skipped < len(wanted):
            if dask_address is not None or dask_client is not None:
                _run_dask(todo, runner, time_limit_s, emit, dask_address, dask_client)
            else:
                n = min(workers or default_workers(), len(wanted) - skipped)
                _run_local(todo, runner, time_limit_s, emit, n, start_method)
    return CampaignRun(
        stream=RecordStream(path, keys, offsets), skipped=skipped, ran=len(offsets) - skipped,
        torn_tail=torn, bad_lines=bad, extra_records=extra,
        wall_time_s=time.perf_counter() - t0,
        missing=tuple(k for k in keys if k not in offsets),
    )


def _ends_with_newline(path: Path) -> bool:
    with open(path, "rb") as f:
        f.seek(-1, os.SEEK_END)
        return f.read(1) == b"\n"


class _Keys(Sequence[tuple[str, int]]):
    """The keys of a task sequence, computed when asked for (no list of them is kept)."""

    def __init__(self, tasks: Sequence[Task]) -> None:
        self._tasks = tasks

    def __len__(self) -> int:
        return len(self._tasks)

    @overload
    def __getitem__(self, index: int) -> tuple[str, int]: ...

    @overload
    def __getitem__(self, index: slice) -> list[tuple[str, int]]: ...

    def __getitem__(self, index: int | slice) -> tuple[str, int] | list[tuple[str, int]]:
        if isinstance(index, slice):
            return [t.key for t in self._tasks[index]]
        return self._tasks[index].key

    def __iter__(self) -> Iterator[tuple[str, int]]:
        return (t.key for t in self._tasks)


# --- local process pool ------------------------------------------------------------------------


class _Peekable:
    """A queue over an iterator: the next task is looked at before it is taken, and tasks are
    drawn from the iterator only when a worker is free for them."""

    def __init__(self, items: Iterable[Task]) -> None:
        self._it = iter(items)
        self._head: deque[Task] = deque(maxlen=1)

    def __bool__(self) -> bool:
        if not self._head:
            for item in self._it:
                self._head.append(item)
                break
        return bool(self._head)

    def __getitem__(self, index: int) -> Task:
        if index != 0 or not self:
            raise IndexError(index)
        return self._head[0]

    def popleft(self) -> Task:
        if not self:
            raise IndexError("empty")
        return self._head.popleft()


_READY = "ready"
START_DEATHS_PER_ERROR = 3  # workers dead while starting, in a row, that fail the next task


def _worker_main(conn: Connection, runner: Runner, time_limit_s: float | None) -> None:
    # Ctrl-C belongs to the parent, which stops the workers itself; a worker that saw it too
    # would die mid-scenario and be misreported as a crash.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    warm_up_runner(runner)
    try:
        conn.send(_READY)  # started, imported, warmed up: the parent's clock may begin
    except OSError:
        return
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        record = execute(task, runner, time_limit_s)
        try:
            conn.send(record)
        except OSError:  # the parent is gone (killed): nobody to report to
            return


class _Worker:
    def __init__(self, ctx: Any, runner: Runner, time_limit_s: float | None) -> None:
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker_main, args=(child, runner, time_limit_s),
                                daemon=True, name="hybrid-planner-worker")
        self.proc.start()
        child.close()
        self.task: Task | None = None
        self.deadline = math.inf
        self.ready = False

    def check_ready(self) -> bool:
        """Whether the worker has reported ready (without waiting); raises OSError if it died
        while starting. A worker's start (spawn, imports, the runner's warm-up: seconds on a
        loaded machine, minutes on a cold numba cache) is no task's: the hard limit is the
        scenario's, so its clock starts only once the worker is ready, and the parent goes on
        serving the other workers meanwhile."""
        if self.ready:
            return True
        try:
            if not self.conn.poll():
                if not self.proc.is_alive():
                    raise OSError("worker died while starting")
                return False
            if self.conn.recv() != _READY:
                raise OSError("worker sent something before it was ready")
        except EOFError as exc:  # died while starting
            raise OSError("worker died while starting") from exc
        self.ready = True
        return True

    def give(self, task: Task, hard_limit_s: float | None) -> None:
        self.task = task
        self.deadline = time.monotonic() + hard_limit_s if hard_limit_s else math.inf
        self.conn.send(task)

    def stop(self, kill: bool = False) -> None:
        if self.proc.is_alive():
            if kill:
                self.proc.kill()
            else:
                try:
                    self.conn.send(None)
                except OSError:
                    pass
        self.proc.join(timeout=2.0 if not kill else 5.0)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join(timeout=5.0)
        self.conn.close()


def _death_message(exitcode: int | None) -> str:
    if exitcode is not None and exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        return f"worker process died ({name})"
    return f"worker process died (exit code {exitcode})"


def _context(start_method: str | None) -> Any:
    methods = multiprocessing.get_all_start_methods()
    method = start_method or ("forkserver" if "forkserver" in methods else "spawn")
    if method == "fork":
        raise InputError("start method 'fork' is not supported (use forkserver or spawn)")
    ctx = multiprocessing.get_context(method)
    if method == "forkserver":
        # Workers fork from a server that already imported the heavy modules: a replacement
        # worker starts in milliseconds.
        ctx.set_forkserver_preload(["hybrid_planner.evaluation.campaign", "numpy"])
    return ctx


def _run_local(todo: Iterator[Task], runner: Runner, time_limit_s: float | None,
               emit: Callable[[Record], None], n_workers: int, start_method: str | None) -> None:
    ctx = _context(start_method)
    # The worker's own alarm fires at the limit; the kill is the backstop for a scenario
    # stuck outside Python (a C loop that never returns to the interpreter).
    hard = None if time_limit_s is None else time_limit_s + max(2.0, 0.25 * time_limit_s)
    pending = _Peekable(todo)
    pool = [_Worker(ctx, runner, time_limit_s) for _ in range(n_workers)]
    start_deaths = 0  # workers in a row that died before they were ready
    try:
        while True:
            for i, w in enumerate(pool):
                if w.task is None and pending:
                    try:
                        if w.check_ready():
                            start_deaths = 0
                            w.give(pending[0], hard)
                            pending.popleft()
                    except OSError:  # died while starting or idle: replace it, the task
                        w.stop(kill=True)  # stays queued
                        pool[i] = _Worker(ctx, runner, time_limit_s)
                        if not w.ready:
                            start_deaths += 1
                    if start_deaths >= START_DEATHS_PER_ERROR and pending:
                        # (a runner's warm-up that kills its process): no endless restarts
                        start_deaths = 0
                        emit(error_record(pending.popleft(), "worker process died while "
                                          f"starting, {START_DEATHS_PER_ERROR} times in a row"))
            busy = [w for w in pool if w.task is not None]
            starting = [w for w in pool if not w.ready] if pending else []
            if not busy and not starting:
                break
            timeout = min((w.deadline for w in busy), default=math.inf) - time.monotonic()
            waited = busy + starting
            wait([w.conn for w in waited] + [w.proc.sentinel for w in waited],
                 timeout=None if math.isinf(timeout) else max(0.0, timeout))
            for w in busy:
                task = w.task
                assert task is not None
                rec: Record | None = None
                replace_worker = False
                try:
                    if w.conn.poll():
                        rec = w.conn.recv()
                except (EOFError, OSError):
                    pass
                if rec is None:
                    if not w.proc.is_alive():
                        w.proc.join()
                        rec = error_record(task, _death_message(w.proc.exitcode))
                        replace_worker = True
                    elif time.monotonic() >= w.deadline:
                        rec = error_record(task, f"{TIME_LIMIT_ERROR} of {time_limit_s:g} s"
                                           " (worker killed)", hard)
                        replace_worker = True
                    else:
                        continue
                elif rec.get("outcome") == "error" and str(rec.get("error", "")).startswith(
                        TIME_LIMIT_ERROR):
                    # stopped by the alarm wherever it ran (inside numba's compiler, halfway
                    # through filling a cache): what the process holds may be broken (a
                    # compile cut short failed the worker's next scenarios), so a new one
                    replace_worker = True
                w.task = None
                emit(rec)
                if replace_worker:
                    w.stop(kill=True)
                    pool[pool.index(w)] = _Worker(ctx, runner, time_limit_s)
    finally:
        for w in pool:
            w.stop(kill=w.task is not None)


# --- Dask ----------------------------------------------------------------------------------------


def _execute_warm(task: Task, runner: Runner, time_limit_s: float | None) -> Record:
    """:func:`execute` on a Dask worker: the runner's warm-up first (once per worker process),
    before the task's clock starts."""
    warm_up_runner(runner)
    return execute(task, runner, time_limit_s)


def _run_dask(todo: Iterator[Task], runner: Runner, time_limit_s: float | None,
              emit: Callable[[Record], None], address: str | None, client: Any) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise InputError("--dask needs the cluster extra: pip install "
                         "'hybrid-planner[cluster]'") from None
    own = client is None
    if own:
        try:
            client = Client(address, timeout="30s")
        except OSError as exc:
            raise InputError(f"--dask: cannot reach the scheduler at {address}: {exc}") from None
    try:
        threads = sum(client.nthreads().values()) or 1
        window = max(8, 4 * threads)  # a bounded number in flight: 100,000 tasks stay cheap
        queue = _Peekable(t.with_text() if t.path is not None else t for t in todo)
        futures: dict[Any, Task] = {}
        ac = as_completed()

        def submit() -> None:
            task = queue.popleft()
            fut = client.submit(_execute_warm, task, runner, time_limit_s, pure=False,
                                key=f"hybrid-planner-{task.name}-{task.seed}-{os.urandom(4).hex()}")
            futures[fut] = task
            ac.add(fut)

        for _ in range(window):
            if not queue:
                break
            submit()
        for fut in ac:
            task = futures.pop(fut)
            try:
                rec = fut.result()
            except Exception as exc:  # KilledWorker after repeated worker deaths, cancellation
                rec = error_record(task, f"dask task failed: {type(exc).__name__}: {exc}")
            fut.release()
            emit(rec)
            if queue:
                submit()
    finally:
        if own:
            client.close()

