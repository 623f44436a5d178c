"""Campaigns at scale: the summary, report.md and report.html are built by streaming
results.jsonl (same output as the whole-list computation), in one pass shared by the three,
tasks are made lazily, and the report's figures are capped per kind of failure with the rest
listed."""

from __future__ import annotations

import json
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hybrid_planner.evaluation.campaign import (
    RESULTS_FILE,
    ResultWriter,
    run_campaign,
    tasks_from_generator,
)
from hybrid_planner.evaluation.html_report import run_row, write_html_report
from hybrid_planner.evaluation.outputs import CampaignOutputs
from hybrid_planner.evaluation.report import CLEARANCE_PNG, PLAN_TIME_PNG, write_report
from hybrid_planner.evaluation.summary import REAL_TIME_LIMIT_S, summarize
from hybrid_planner.scenario.generate import scenario_name

from .test_campaign import fake_ok

OUTCOMES = ("reached_goal", "collision", "timeout", "stopped", "error", "weird")


def _reference_stats(values: Sequence[float], digits: int = 6) -> dict[str, Any]:
    # The summary as computed before streaming: one list of every value, numpy percentiles.
    if not values:
        return {"count": 0, "mean": None, "min": None, "p50": None, "p95": None, "p99": None,
                "max": None}
    a = np.asarray(values, dtype=float)
    p50, p95, p99 = np.percentile(a, [50, 95, 99])
    return {"count": int(a.size), "mean": round(float(a.mean()), digits),
            "min": round(float(a.min()), digits), "p50": round(float(p50), digits),
            "p95": round(float(p95), digits), "p99": round(float(p99), digits),
            "max": round(float(a.max()), digits)}


def _reference_summary(recs: list[Mapping[str, Any]]) -> dict[str, Any]:
    n = len(recs)
    count = {o: sum(r.get("outcome") == o for r in recs) for o in OUTCOMES[:5]}
    other = n - sum(count.values())
    ran = n - count["error"] - other
    times = [float(t) for r in recs for t in r.get("plan_times_s") or []]
    calls = [float(t) for r in recs for t in r.get("plan_call_times_s") or []]
    clear = [float(r["min_clearance_m"]) for r in recs if r.get("outcome") != "error"
             and isinstance(r.get("min_clearance_m"), (int, float))]
    walls = [float(r["wall_time_s"]) for r in recs if "wall_time_s" in r]
    envs = sorted({str(r["environment"]) for r in recs if r.get("environment")})
    out: dict[str, Any] = {
        "count": n, "reached_goal": count["reached_goal"], "collisions": count["collision"],
        "timeouts": count["timeout"], "stopped": count["stopped"],
        "errors": count["error"] + other,
        "collision_free_rate": round((ran - count["collision"]) / ran, 6) if ran else None,
        "reached_goal_rate": round(count["reached_goal"] / ran, 6) if ran else None,
        "plan_time_s": _reference_stats(times),
        "plans_over_real_time_limit": sum(t >= REAL_TIME_LIMIT_S for t in times),
        "plan_call_time_s": _reference_stats(calls),
        "plan_calls_over_real_time_limit": sum(t >= REAL_TIME_LIMIT_S for t in calls),
        "min_clearance_m": _reference_stats(clear, 4),
        "scenario_wall_time_s": _reference_stats(walls, 4), "environments": envs}
    if len(envs) > 1:
        out["by_environment"] = {
            e: {k: v for k, v in _reference_summary(
                [r for r in recs if r.get("environment") == e]).items()
                if k not in ("environments", "by_environment")} for e in envs}
    return out


def _synthetic(n: int, seed: int = 3) -> list[dict[str, Any]]:
    rng = np.random.default_rng(seed)
    recs = []
    for i in range(n):
        outcome = OUTCOMES[int(rng.integers(len(OUTCOMES)))]
        rec: dict[str, Any] = {"scenario": f"s{i:05d}", "seed": 0, "outcome": outcome,
                               "environment": ("unstructured", "semistructured")[i % 2]}
        if rng.random() < 0.9:
            rec["plan_times_s"] = [float(x) for x in rng.exponential(0.05, rng.integers(0, 6))]
            rec["plan_call_times_s"] = [float(x) for x in rng.exponential(0.1,
                                                                        rng.integers(0, 4))]
        if rng.random() < 0.8:
            rec["min_clearance_m"] = float(rng.uniform(-0.1, 2.0))
        if rng.random() < 0.9:
            rec["wall_time_s"] = float(rng.uniform(0.1, 3.0))
        if outcome == "collision":
            rec["collision"] = {"with": "static:0", "time_s": 2.0}
        if outcome == "error":
            rec["error"] = "ValueError: boom"
        recs.append(rec)
    recs[7]["plan_times_s"] = [1.5, 0.2]  # one plan over the real-time bound
    recs[9]["plan_call_times_s"] = [1.2]  # one plan call over it
    return recs


def test_streamed_summary_equals_the_whole_list_summary(tmp_path: Path) -> None:
    recs = _synthetic(400)
    with ResultWriter(tmp_path / RESULTS_FILE) as w:
        for r in recs:
            w.append(r)
    run = run_campaign([], tmp_path)  # no tasks: nothing runs, the file is only scanned
    assert run.ran == 0 and run.extra_records == 400
    expected = _reference_summary(recs)
    assert expected["plans_over_real_time_limit"] >= 1 and "by_environment" in expected
    assert summarize(iter(recs)) == expected  # a generator: read once, nothing kept
    lines = (json.loads(x) for x in (tmp_path / RESULTS_FILE).read_text().splitlines())
    assert summarize(lines) == expected


def test_campaign_stream_reads_back_task_order_and_resumes(tmp_path: Path) -> None:
    tasks = tasks_from_generator("unstructured", 9, 4)
    assert len(tasks) == 9 and tasks[-1].name == scenario_name("unstructured", 4, 8)
    assert [t.name for t in tasks[2:4]] == [scenario_name("unstructured", 4, i) for i in (2, 3)]
    first = run_campaign(tasks[:5], tmp_path, runner=fake_ok, workers=2)
    second = run_campaign(tasks, tmp_path, runner=fake_ok, workers=2)
    assert (first.ran, second.skipped, second.ran) == (5, 5, 4)
    records = list(second.stream)
    assert [r["scenario"] for r in records] == [t.name for t in tasks]  # task order
    assert list(second.stream) == records  # re-iterable: read again from the file
    by_line = {r["scenario"]: r for r in map(json.loads,
                                             (tmp_path / RESULTS_FILE).read_text().splitlines())}
    assert records == [by_line[t.name] for t in tasks]
    assert summarize(second.stream) == _reference_summary(records)


def _failure(name: str, outcome: str, figure: str | None = None) -> dict[str, Any]:
    rec: dict[str, Any] = {"scenario": name, "seed": 0, "outcome": outcome, "sim_time_s": 4.0,
                           "plan_times_s": [0.01], "min_clearance_m": 0.3}
    if outcome == "collision":
        rec["collision"] = {"with": "vehicle:1", "time_s": 1.25}
    if figure:
        rec["figure"] = figure
    return rec


def test_report_figures_are_capped_per_kind_and_the_rest_listed(tmp_path: Path) -> None:
    (tmp_path / "figures").mkdir()
    for i in range(6):
        (tmp_path / "figures" / f"c{i}.png").write_bytes(b"png")
    recs = ([_failure(f"c{i}", "collision", f"figures/c{i}.png") for i in range(6)]
            + [_failure(f"t{i}", "timeout") for i in range(3)]
            + [_failure("ok", "reached_goal"), _failure("e", "error")])
    made: list[str] = []

    def maker(record: Mapping[str, Any], path: Path) -> None:
        made.append(str(record["scenario"]))
        path.write_bytes(b"png")

    text = write_report(tmp_path, recs, summarize(recs), figure_maker=maker,
                        max_figures=2).read_text()
    sections = re.findall(r"^### (\w+) \(seed 0\)", text, re.M)
    assert sections == ["c0", "c1", "t0", "t1"]  # the first 2 of each kind, in order
    assert made == ["t0", "t1"]  # only shown timeouts without a worker's figure are re-run
    assert "![c1](figures/c1.png)" in text and "![t1](figures/t1-seed0.png)" in text
    assert "### 5 more (past the first 2 of each kind)" in text
    rows = re.findall(r"^\| (\w+) \| 0 \| (\w+) \| (.*) \| (.*) \|$", text, re.M)
    listed = [(name, kind, link) for name, kind, _, link in rows if kind != "error"]
    assert listed == [("c2", "collision", "[figure](figures/c2.png)"),
                      ("c3", "collision", "[figure](figures/c3.png)"),
                      ("c4", "collision", "[figure](figures/c4.png)"),
                      ("c5", "collision", "[figure](figures/c5.png)"),
                      ("t2", "timeout", "-")]
    assert "with vehicle:1 at t = 1.25 s" in text
    assert text.index("## Errors") > text.index("5 more") and "| e | 0 | " in text
    assert "![ok]" not in text and "| ok |" not in text
    # Under the cap nothing is listed: every failure has its section.
    small = write_report(tmp_path / "small", recs, summarize(recs), max_figures=6).read_text()
    assert len(re.findall(r"^### \w+ \(seed 0\)", small, re.M)) == 9 and "more" not in small


def test_streamed_html_holds_the_same_data_as_one_json_document(tmp_path: Path) -> None:
    recs = _synthetic(50)
    summary = summarize(recs)
    page = write_html_report(tmp_path, iter(recs), summary, title="t <x>",
                             notes=["n"]).read_text()
    expected = json.dumps({"title": "t <x>", "notes": ["n"], "summary": summary,
                           "runs": [run_row(r, tmp_path) for r in recs]},
                          separators=(",", ":"), default=lambda v: None)
    assert expected.replace("<", "\\u003c") in page


@pytest.mark.parametrize("count", [1, 3])
def test_generated_tasks_are_those_of_a_list(count: int) -> None:
    tasks = tasks_from_generator("semistructured", count, 2, seed=5)
    listed = list(tasks)
    assert [t.key for t in listed] == [(scenario_name("semistructured", 2, i), 5)
                                       for i in range(count)]
    assert [t.generate for t in listed] == [("semistructured", 2, i) for i in range(count)]
    assert tasks[-1] == listed[-1]
    with pytest.raises(IndexError):
        tasks[count]


def test_one_pass_writes_the_files_of_the_separate_passes(tmp_path: Path) -> None:
    recs = _synthetic(300)
    for i, r in enumerate(recs[:40]):
        if r["outcome"] not in ("reached_goal", "error"):
            r["figure"] = f"figures/{r['scenario']}.png"
            if i % 2:  # half of them on disk: linked; the others listed without a link
                (tmp_path / "one" / "figures").mkdir(parents=True, exist_ok=True)
                (tmp_path / "one" / r["figure"]).write_bytes(b"png")
                (tmp_path / "three" / "figures").mkdir(parents=True, exist_ok=True)
                (tmp_path / "three" / r["figure"]).write_bytes(b"png")
    passes = 0

    def once() -> Any:  # the records, readable once only
        nonlocal passes
        passes += 1
        yield from recs

    outputs = CampaignOutputs(tmp_path / "one", max_figures=3)
    for r in once():
        outputs.add(r)
    summary = outputs.summary()
    assert summary == summarize(recs)
    summary["wall_time_s"] = 1.5  # fields evaluate adds after the pass
    md, page = outputs.finish(summary, title="T", notes=["a", "b"])
    assert passes == 1
    three = tmp_path / "three"
    md3 = write_report(three, recs, summary, title="T", notes=["a", "b"], max_figures=3)
    page3 = write_html_report(three, recs, summary, title="T", notes=["a", "b"])
    text = md.read_text()
    assert text == md3.read_text()
    assert "more (past the first 3 of each kind)" in text and "## Errors" in text
    assert "[figure](figures/" in text  # a listed failure's figure on disk is linked
    assert page.read_text() == page3.read_text()
    for png in (PLAN_TIME_PNG, CLEARANCE_PNG):
        assert (tmp_path / "one" / png).stat().st_size > 0


def test_the_scale_benchmark_measures_the_evaluate_command_on_the_pool() -> None:
    """benchmarks/campaign_scale.py --evaluate pool: the whole command at two sizes, every
    scenario answered (the canned records renamed per task), the parent's memory printed."""
    import json
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    out = subprocess.run(
        [sys.executable, str(root / "benchmarks" / "campaign_scale.py"), "--evaluate", "pool",
         "--sizes", "12", "30", "--templates", "1"],
        check=True, capture_output=True, text=True, timeout=600).stdout
    report = json.loads(out)
    assert [r["scenarios"] for r in report["runs"]] == [12, 30]
    for r in report["runs"]:
        assert r["rc"] == 0 and r["count"] == r["scenarios"]
        assert r["peak_rss_mb"] > 10
        assert r["run_wall_s"] <= r["wall_s"]
    assert report["peak_rss_ratio_30_vs_12"] > 0
