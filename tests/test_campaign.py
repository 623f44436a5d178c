"""Campaigns: resume without loss or duplicates, error isolation (raise, hang, worker death),
summary consistent with the lines, the Dask path, the evaluate command.

The runners are fakes defined at module level (so that they pickle into worker processes):
they return result dicts without running the closed loop, which keeps this file fast.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pytest

from hybrid_planner.cli import main
from hybrid_planner.evaluation.campaign import (
    RESULTS_FILE,
    Task,
    execute,
    read_results,
    run_campaign,
    tasks_from_directory,
    tasks_from_generator,
)
from hybrid_planner.evaluation.summary import summarize
from hybrid_planner.planning import PlannerParams
from hybrid_planner.scenario.generate import write_generated
from hybrid_planner.sim.result import WALL_CLOCK_FIELDS

from ._paths import ROOT

# --- fake runners ---------------------------------------------------------------------------


def fake_result(scenario: Any, seed: int) -> dict[str, Any]:
    """Deterministic outcome from the scenario name: index % 5 == 3 collides, == 4 times out."""
    i = int(scenario.name[-4:])
    outcome = {3: "collision", 4: "timeout"}.get(i % 5, "reached_goal")
    return {
        "scenario": scenario.name, "environment": scenario.environment, "seed": seed,
        "outcome": outcome, "collided": outcome == "collision",
        "collision": {"time_s": 1.0, "with": "static:0"} if outcome == "collision" else None,
        "reached_goal": outcome == "reached_goal", "sim_time_s": 5.0 + i,
        "wall_time_s": 0.01, "min_clearance_m": 0.0 if outcome == "collision" else 0.1 * i,
        "replans": 2, "plan_time_s": {"count": 2}, "plan_times_s": [0.01 * i, 0.02],
        "agents": [{"id": "ego", "states": [[0.0, 1.0, 2.0, 0.0, 0.0]] * 50}],
    }


def fake_ok(scenario: Any, seed: int) -> dict[str, Any]:
    return fake_result(scenario, seed)


def fake_misbehaving(scenario: Any, seed: int) -> dict[str, Any]:
    """Index 1 raises, index 2 hangs, index 3 kills its worker; the rest are fine."""
    i = int(scenario.name[-4:])
    if i == 1:
        raise ValueError("planner exploded")
    if i == 2:
        time.sleep(60)
    if i == 3:
        os._exit(7)
    return fake_result(scenario, seed)


def fake_hard_hang(scenario: Any, seed: int) -> dict[str, Any]:
    """Index 0 hangs where an alarm cannot interrupt it (the handler is blocked)."""
    import signal

    if int(scenario.name[-4:]) == 0:
        signal.signal(signal.SIGALRM, signal.SIG_IGN)
        time.sleep(60)
    return fake_result(scenario, seed)


def fake_threaded(scenario: Any, seed: int) -> dict[str, Any]:
    """For in-process Dask workers (an os._exit would end the test run): 1 raises, 2 hangs."""
    i = int(scenario.name[-4:])
    if i == 1:
        raise ValueError("planner exploded")
    if i == 2:
        time.sleep(5)
    return fake_result(scenario, seed)


WARM_UP_S = 1.5  # a fake runner's once-per-process load, longer than the tests' time limit
_WARM_UPS = {"SlowWarmUp": 0, "SlowWarmUpThreads": 0}  # warm-ups done in this process


class SlowWarmUp:
    """A runner with a slow once-per-process load, done by ``warm_up`` or, when nobody called
    it, by the first task itself (as the closed loop loads its kernels on its first drive).
    Each record says how many warm-ups its process has done and which process it ran in."""

    def warm_up(self) -> None:
        time.sleep(WARM_UP_S)
        _WARM_UPS[type(self).__name__] += 1

    def __call__(self, scenario: Any, seed: int) -> dict[str, Any]:
        if not _WARM_UPS[type(self).__name__]:
            self.warm_up()
        rec = fake_result(scenario, seed)
        rec["warm_ups"], rec["pid"] = _WARM_UPS[type(self).__name__], os.getpid()
        return rec


class SlowWarmUpThreads(SlowWarmUp):
    """The same, counted apart (in-process Dask workers share this test process)."""

    def warm_up(self) -> None:
        super().warm_up()


def fake_hang_then_pid(scenario: Any, seed: int) -> dict[str, Any]:
    """Index 1 hangs (the alarm stops it); every other record names its process."""
    if int(scenario.name[-4:]) == 1:
        time.sleep(60)
    return {**fake_result(scenario, seed), "pid": os.getpid()}


class DyingWarmUp:
    """A runner whose warm-up kills its process."""

    def warm_up(self) -> None:
        os._exit(3)

    def __call__(self, scenario: Any, seed: int) -> dict[str, Any]:
        return fake_result(scenario, seed)


def _lines(out: Path) -> list[dict[str, Any]]:
    return [json.loads(x) for x in (out / RESULTS_FILE).read_text().splitlines()]


def _keys(records: list[Mapping[str, Any]]) -> list[tuple[str, int]]:
    return [(r["scenario"], r["seed"]) for r in records]


# --- tests ----------------------------------------------------------------------------------


def test_every_result_is_one_line_without_the_bulky_states(tmp_path: Path) -> None:
    tasks = tasks_from_generator("unstructured", 6, 1)
    run = run_campaign(tasks, tmp_path, runner=fake_ok, workers=2)
    lines = _lines(tmp_path)
    assert sorted(_keys(lines)) == sorted(t.key for t in tasks)
    assert run.ran == 6 and run.skipped == 0 and not run.missing
    assert all("agents" not in r and r["plan_times_s"] for r in lines)
    assert [r["scenario"] for r in run.records] == [t.name for t in tasks]  # task order
    assert {r["outcome"] for r in lines} == {"reached_goal", "collision", "timeout"}


def test_resume_after_a_torn_last_line_loses_nothing_and_duplicates_nothing(tmp_path: Path
                                                                            ) -> None:
    tasks = tasks_from_generator("semistructured", 7, 2)
    run_campaign(tasks[:5], tmp_path, runner=fake_ok, workers=2)
    results = tmp_path / RESULTS_FILE
    data = results.read_bytes()
    # A kill -9 in the middle of the fifth write: half a line, no newline.
    cut = data.rstrip(b"\n").rfind(b"\n") + 1
    results.write_bytes(data[: cut + (len(data) - cut) // 2])
    assert read_results(results).torn_tail

    seen: list[int] = []
    run = run_campaign(tasks, tmp_path, runner=fake_ok, workers=2,
                       on_start=lambda total, done: seen.extend([total, len(done)]))
    assert seen == [7, 4]
    assert run.torn_tail and run.skipped == 4 and run.ran == 3
    lines = _lines(tmp_path)  # every line parses: the torn one is gone
    assert sorted(_keys(lines)) == sorted(t.key for t in tasks)
    assert len(lines) == 7

    again = run_campaign(tasks, tmp_path, runner=fake_ok, workers=2)
    assert again.ran == 0 and again.skipped == 7 and len(_lines(tmp_path)) == 7


def test_a_raising_a_hanging_and_a_dying_scenario_are_errors_and_the_rest_runs(
        tmp_path: Path) -> None:
    tasks = tasks_from_generator("unstructured", 6, 3)
    run = run_campaign(tasks, tmp_path, runner=fake_misbehaving, workers=2, time_limit_s=1.0)
    by_index = {int(r["scenario"][-4:]): r for r in _lines(tmp_path)}
    assert sorted(by_index) == list(range(6))
    assert by_index[1]["outcome"] == "error" and "planner exploded" in by_index[1]["error"]
    assert by_index[2]["outcome"] == "error" and "time limit" in by_index[2]["error"]
    assert by_index[3]["outcome"] == "error" and "worker process died" in by_index[3]["error"]
    assert "exit code 7" in by_index[3]["error"]
    for i in (0, 4, 5):
        assert by_index[i]["outcome"] != "error"
    assert summarize(run.records)["errors"] == 3


def test_a_scenario_deaf_to_the_alarm_is_killed_at_the_hard_limit(tmp_path: Path) -> None:
    tasks = tasks_from_generator("unstructured", 3, 4)
    run = run_campaign(tasks, tmp_path, runner=fake_hard_hang, workers=2, time_limit_s=0.5)
    by_index = {int(r["scenario"][-4:]): r for r in run.records}
    assert by_index[0]["outcome"] == "error" and "worker killed" in by_index[0]["error"]
    assert by_index[1]["outcome"] != "error" and by_index[2]["outcome"] != "error"


def test_a_workers_warm_up_runs_once_before_its_first_task_outside_the_time_limit(
        tmp_path: Path) -> None:
    tasks = tasks_from_generator("unstructured", 6, 9)
    run = run_campaign(tasks, tmp_path, runner=SlowWarmUp(), workers=2, time_limit_s=0.5)
    records = run.records
    assert [r["outcome"] for r in records] == [fake_result(t.load(), 0)["outcome"]
                                               for t in tasks]  # no error, no time limit
    assert {r["warm_ups"] for r in records} == {1}
    assert len({r["pid"] for r in records}) <= 2  # no worker was replaced
    assert max(r["wall_time_s"] for r in records) < 0.5


def test_without_the_warm_up_the_first_task_pays_for_the_load(tmp_path: Path) -> None:
    """The test above can fail: the same load done inside the first task exceeds the limit."""
    rec = execute(tasks_from_generator("unstructured", 1, 9)[0], SlowWarmUpThreads(), 0.5)
    assert rec["outcome"] == "error" and "time limit" in rec["error"]
    _WARM_UPS["SlowWarmUpThreads"] = 0


def test_a_warm_up_that_kills_its_worker_fails_the_tasks_not_the_campaign(
        tmp_path: Path) -> None:
    tasks = tasks_from_generator("unstructured", 2, 9)
    run = run_campaign(tasks, tmp_path, runner=DyingWarmUp(), workers=1, time_limit_s=5.0)
    assert [r["outcome"] for r in run.records] == ["error", "error"]
    assert all("died while starting, 3 times in a row" in r["error"] for r in run.records)


def test_a_worker_stopped_by_the_alarm_is_replaced(tmp_path: Path) -> None:
    """The alarm may have cut anything short in that process (a numba compile: its next
    scenarios failed): the scenario after it runs in a new worker."""
    tasks = tasks_from_generator("unstructured", 4, 9)
    run = run_campaign(tasks, tmp_path, runner=fake_hang_then_pid, workers=1, time_limit_s=0.5)
    by_index = {int(r["scenario"][-4:]): r for r in run.records}
    assert by_index[1]["outcome"] == "error" and "time limit" in by_index[1]["error"]
    assert "worker killed" not in by_index[1]["error"]  # the alarm's, not the kill's
    assert by_index[0]["pid"] != by_index[2]["pid"] == by_index[3]["pid"]


def test_summary_is_consistent_with_the_lines(tmp_path: Path) -> None:
    tasks = tasks_from_generator("unstructured", 10, 5)
    run_campaign(tasks, tmp_path, runner=fake_ok, workers=2)
    lines = _lines(tmp_path)
    s = summarize(lines)
    assert s["count"] == 10
    assert s["collisions"] == sum(r["outcome"] == "collision" for r in lines) == 2  # 3, 8
    assert s["timeouts"] == 2 and s["reached_goal"] == 6 and s["errors"] == 0
    assert s["reached_goal"] + s["collisions"] + s["timeouts"] + s["stopped"] \
        + s["errors"] == s["count"]
    assert s["collision_free_rate"] == pytest.approx(0.8)
    # pooled over every plan: 0.00 .. 0.09 and ten times 0.02
    assert s["plan_time_s"]["count"] == 20
    assert s["plan_time_s"]["max"] == pytest.approx(0.09)
    assert s["plan_time_s"]["p50"] == pytest.approx(0.02)
    assert s["plans_over_real_time_limit"] == 0


def test_summary_rates_leave_errors_out() -> None:
    recs = [{"scenario": "a", "seed": 0, "outcome": "reached_goal", "plan_times_s": [0.5, 2.0]},
            {"scenario": "b", "seed": 0, "outcome": "collision", "plan_times_s": [0.1]},
            {"scenario": "c", "seed": 0, "outcome": "error", "error": "boom"}]
    s = summarize(recs)
    assert (s["count"], s["errors"], s["collisions"]) == (3, 1, 1)
    assert s["collision_free_rate"] == 0.5 and s["reached_goal_rate"] == 0.5
    assert s["plan_time_s"]["max"] == 2.0 and s["plans_over_real_time_limit"] == 1
    assert summarize([])["collision_free_rate"] is None


def test_execute_isolates_bad_input_and_non_json_results(tmp_path: Path) -> None:
    bad = Task(name="broken", text="version: 1\nenvironment: nowhere\n")
    rec = execute(bad, fake_ok)
    assert rec["outcome"] == "error" and "bounds: missing required field" in rec["error"]
    good = tasks_from_generator("unstructured", 1, 9)[0]
    rec = execute(good, lambda scenario, seed: {"outcome": "reached_goal", "x": {1, 2}})
    assert rec["outcome"] == "error" and "not JSON-ready" in rec["error"]
    rec = execute(good, lambda scenario, seed: {"outcome": "reached_goal",
                                                "min_clearance_m": float("inf")})
    assert rec["outcome"] == "reached_goal" and rec["min_clearance_m"] is None
    assert rec["scenario"] == good.name and rec["seed"] == 0
    with pytest.raises(ValueError):
        Task(name="x")  # no source at all


def test_directory_tasks_and_duplicate_names(tmp_path: Path) -> None:
    write_generated("unstructured", 3, 6, tmp_path / "dir")
    tasks = tasks_from_directory(tmp_path / "dir", seed=2)
    assert [t.seed for t in tasks] == [2, 2, 2]
    # regression: a file task carrying its text (the Dask path) is still a valid task
    remote = tasks[0].with_text()
    assert remote.text is not None and execute(remote, fake_ok)["outcome"] == "reached_goal"
    run = run_campaign(tasks, tmp_path / "out", runner=fake_ok, workers=1)
    assert [r["scenario"] for r in run.records] == [t.name for t in tasks]
    with pytest.raises(Exception, match="twice"):
        run_campaign(tasks + tasks[:1], tmp_path / "out2", runner=fake_ok, workers=1)


def test_evaluate_command_writes_results_summary_and_report(tmp_path: Path,
                                                            monkeypatch: pytest.MonkeyPatch
                                                            ) -> None:
    import hybrid_planner.commands.evaluate as cmd

    # The command builds its runner from SimulateRunner: hand it the picklable fake instead,
    # and no figure re-runs (those would need the real closed loop).
    monkeypatch.setattr("hybrid_planner.evaluation.campaign.SimulateRunner",
                        lambda figure_dir, results_dir=None, **_: fake_ok)
    monkeypatch.setattr(cmd, "_figure_maker", lambda tasks, *_: None)
    out = tmp_path / "ev"
    write_generated("semistructured", 5, 7, tmp_path / "dir")
    assert main(["evaluate", str(tmp_path / "dir"), "--out", str(out), "--workers", "2"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["count"] == 5 and summary["collisions"] == 1
    report = (out / "report.md").read_text()
    assert "| collision | 1 |" in report and "semistructured-s7-0003" in report
    assert (out / "plan_times.png").stat().st_size > 1000
    assert (out / "min_clearance.png").stat().st_size > 1000
    # bad input: one line, exit 2
    assert main(["evaluate", "--environment", "unstructured", "--out", str(out)]) == 2
    assert main(["evaluate", str(tmp_path / "nothing-here"), "--out", str(out)]) == 2


def test_dask_local_cluster_streams_into_the_same_file(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    tasks = tasks_from_generator("unstructured", 6, 8)
    run_campaign(tasks[:2], tmp_path, runner=fake_ok, workers=1)  # started locally
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        run = run_campaign(tasks, tmp_path, runner=fake_threaded, dask_client=client,
                           time_limit_s=1.0)
    assert run.skipped == 2 and run.ran == 4
    lines = _lines(tmp_path)
    assert sorted(_keys(lines)) == sorted(t.key for t in tasks)
    by_index = {int(r["scenario"][-4:]): r for r in lines}
    assert by_index[2]["outcome"] == "error" and "time limit" in by_index[2]["error"]
    assert by_index[5]["outcome"] != "error"


def test_dask_workers_warm_up_once_before_the_task_clock(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    tasks = tasks_from_generator("unstructured", 4, 9)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        run = run_campaign(tasks, tmp_path, runner=SlowWarmUpThreads(), dask_client=client,
                           time_limit_s=0.5)
    assert all(r["outcome"] != "error" for r in run.records)
    assert {r["warm_ups"] for r in run.records} == {1}  # one process, one warm-up


def _closed_loop_available() -> bool:
    try:
        import hybrid_planner.sim.loop  # noqa: F401
    except ImportError:
        return False
    return True


needs_closed_loop = pytest.mark.skipif(not _closed_loop_available(),
                                       reason="the closed loop (sim.loop) is not importable")


@pytest.mark.slow
@needs_closed_loop
@pytest.mark.parametrize("env", ["unstructured", "semistructured"])
def test_paper_validation_100_scenarios_collision_free(env: str, tmp_path: Path) -> None:
    run = run_campaign(tasks_from_generator(env, 100, 1), tmp_path, time_limit_s=120)
    s = summarize(run.records)
    assert s["errors"] == 0 and s["collisions"] == 0
    assert s["plans_over_real_time_limit"] == 0


_WALL_CLOCK = WALL_CLOCK_FIELDS


@needs_closed_loop
def test_the_default_runners_warm_up_drives_and_changes_no_later_drive(
        monkeypatch: pytest.MonkeyPatch) -> None:
    import hybrid_planner as hp
    from hybrid_planner.evaluation.campaign import SimulateRunner
    from hybrid_planner.sim import loop

    scenario = hp.load_scenario(ROOT / "examples" / "fig10_unstructured.yaml")

    def drive() -> dict[str, Any]:
        d = hp.simulate(scenario, seed=1).to_dict()
        return {k: v for k, v in d.items() if k not in _WALL_CLOCK}

    before = drive()
    driven: list[float] = []
    real = loop.simulate
    monkeypatch.setattr(loop, "_DRIVEN", False)
    monkeypatch.setattr(loop, "simulate", lambda sc, seed: driven.append(sc.duration_s)
                        or real(sc, seed=seed))
    SimulateRunner().warm_up()
    SimulateRunner().warm_up()  # once per process
    assert driven == [loop.WARM_UP_DRIVE_S] * 2 and loop._DRIVEN
    assert drive() == before


def test_save_results_keeps_each_full_result_equal_to_a_fresh_drive(tmp_path: Path) -> None:
    """--save-results: DIR/results/<scenario>-seed<N>.json.gz is the full result.json (all
    agents' states), equal to hp.simulate(...).to_dict() but for wall times; results.jsonl
    stays slim and names the file; a resumed campaign keeps it and clears a killed worker's
    temporary file."""
    import hybrid_planner as hp
    from hybrid_planner.evaluation.campaign import load_full_result

    scenarios = tmp_path / "in"
    scenarios.mkdir()
    source = ROOT / "examples" / "fig10_unstructured.yaml"
    (scenarios / source.name).write_bytes(source.read_bytes())
    out = tmp_path / "out"
    cmd = ["evaluate", str(scenarios), "--out", str(out), "--sim-seed", "2", "--save-results",
           "--workers", "1", "--no-progress"]
    assert main(cmd) == 0
    scenario = hp.load_scenario(source)
    saved_file = out / "results" / f"{scenario.name}-seed2.json.gz"
    saved = load_full_result(saved_file)
    fresh = hp.simulate(scenario, seed=2).to_dict()
    assert saved["agents"] and saved["agents"][0]["states"]
    for d in (saved, fresh):
        for key in _WALL_CLOCK:
            d.pop(key)
    assert saved == fresh
    (line,) = _lines(out)
    assert "agents" not in line and line["result_file"] == f"results/{saved_file.name}"

    stale = out / "results" / f".{saved_file.name}.999.tmp"
    stale.write_bytes(b"half a file")
    before = saved_file.read_bytes()
    assert main(cmd) == 0
    assert len(_lines(out)) == 1 and saved_file.read_bytes() == before
    assert not stale.exists()
    # Cluster workers may not share the folder: refused up front, one line.
    assert main([*cmd, "--dask", "tcp://127.0.0.1:8786"]) == 2


def test_no_plan_deadline_drives_with_expansion_budgets_only(tmp_path: Path) -> None:
    """--no-plan-deadline: the closed loop's 0.8 s and the planner's time limit lifted (plans
    end by their expansion budgets), the saved result equal to a fresh drive with the same
    settings; without the flag, the defaults."""
    import hybrid_planner as hp
    from hybrid_planner.evaluation.campaign import load_full_result, simulate_kwargs

    source = ROOT / "examples" / "fig10_unstructured.yaml"
    scenario = hp.load_scenario(source)
    assert simulate_kwargs(scenario) == {}
    kw = simulate_kwargs(scenario, plan_deadline=False)
    assert kw["params"].timing.plan_time_limit_s == 3600.0
    assert kw["planner_params"].time_limit_s == 3600.0
    # the rest as the scenario's own planner settings
    assert kw["planner_params"].replace(time_limit_s=1.0) == PlannerParams.from_overrides(
        scenario.planner_overrides).replace(time_limit_s=1.0)
    scenarios = tmp_path / "in"
    scenarios.mkdir()
    (scenarios / source.name).write_bytes(source.read_bytes())
    out = tmp_path / "out"
    assert main(["evaluate", str(scenarios), "--out", str(out), "--save-results",
                 "--no-plan-deadline", "--workers", "1", "--no-progress"]) == 0
    saved = load_full_result(out / "results" / f"{scenario.name}-seed0.json.gz")
    fresh = hp.simulate(scenario, seed=0, **kw).to_dict()
    for d in (saved, fresh):
        for key in _WALL_CLOCK:
            d.pop(key)
    assert saved == fresh and saved["outcome"] == "reached_goal"
    assert "without the wall-clock deadline" in (out / "report.md").read_text()


# --- a worker's figure and replay sent back with its record (Dask) ---------------------------


def test_store_artifacts_writes_the_files_and_strips_the_bytes(tmp_path: Path) -> None:
    from hybrid_planner.evaluation.campaign import ARTIFACTS_KEY, store_artifacts

    rec = {"scenario": "s", "seed": 0, "outcome": "stopped",
           ARTIFACTS_KEY: {"figure": ("figures/s-seed0.png", b"\x89PNG fake"),
                           "replay": ("../outside.html", b"<html>")}}
    out = store_artifacts(rec, tmp_path)
    assert ARTIFACTS_KEY not in out
    assert out["figure"] == "figures/s-seed0.png"
    assert (tmp_path / "figures" / "s-seed0.png").read_bytes() == b"\x89PNG fake"
    # a path leaving the campaign's folder is refused, noted, and nothing is written
    assert "replay" not in out and "outside" in out["replay_error"]
    assert not (tmp_path.parent / "outside.html").exists()
    json.dumps(out)  # what is left is one JSON line


def test_dask_workers_send_a_failures_figure_and_replay_back(tmp_path: Path) -> None:
    """The road_closed suite scene stops (its right answer): on Dask the worker draws its
    figure and replay and sends them with the record; the parent writes them into the
    campaign's folder and results.jsonl holds only their names."""
    distributed = pytest.importorskip("distributed")
    pytest.importorskip("matplotlib")
    from hybrid_planner.evaluation.campaign import (
        ARTIFACTS_KEY,
        SimulateRunner,
        tasks_from_directory,
    )

    folder = tmp_path / "scenes"
    folder.mkdir()
    (folder / "road_closed.yaml").write_text(
        (ROOT / "examples" / "suite" / "road_closed.yaml").read_text())
    tasks = tasks_from_directory(folder)
    out = tmp_path / "out"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        run_campaign([t.with_text() for t in tasks], out, dask_client=client,
                     runner=SimulateRunner(inline_artifacts=True, plan_deadline=False))
    (line,) = _lines(out)
    assert line["outcome"] == "stopped"
    assert ARTIFACTS_KEY not in line
    figure, replay = out / line["figure"], out / line["replay"]
    assert figure.parent.name == "figures" and figure.read_bytes()[:4] == b"\x89PNG"
    assert replay.parent.name == "replays" and b"<html" in replay.read_bytes()[:2000].lower()
    assert not list(out.glob("**/*.tmp*"))
