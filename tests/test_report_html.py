"""report.html of a campaign: a real `evaluate` links its failing run to a replay that opens;
in headless Chromium the table sorts and filters, offline and without console errors."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import pytest

from hybrid_planner.cli import main
from hybrid_planner.evaluation.html_report import run_row, write_html_report
from hybrid_planner.evaluation.report import write_report
from hybrid_planner.evaluation.summary import summarize

from ._browser import (
    browser,  # noqa: F401  (fixture)
    console_problems,
    open_page,
    requested_urls,
)
from ._paths import ROOT


def _record(name: str, outcome: str, clearance: float | None, p95: float, seed: int = 0
            ) -> dict[str, Any]:
    return {"scenario": name, "seed": seed, "environment": "unstructured", "outcome": outcome,
            "collided": outcome == "collision", "reached_goal": outcome == "reached_goal",
            "collision": {"time_s": 3.5, "with": "static:0"} if outcome == "collision" else None,
            "stop_reason": "no_path" if outcome == "stopped" else None,
            "sim_time_s": 10.0, "min_clearance_m": clearance, "replans": 2,
            "plan_time_s": {"count": 2, "mean": p95 / 2, "p50": p95 / 2, "p95": p95, "max": p95},
            "plan_times_s": [p95 / 2, p95]}


RECORDS = [_record("alpha", "reached_goal", 0.40, 0.020),
           _record("bravo", "collision", 0.0, 0.300),
           _record("charlie", "reached_goal", 0.15, 0.050),
           _record("delta", "stopped", 1.20, 0.120),
           _record("echo", "timeout", None, 0.010),
           _record("foxtrot", "reached_goal", 0.90, 0.900)]


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("report")
    summary = summarize(RECORDS)
    write_report(out, RECORDS, summary)
    write_html_report(out, RECORDS, summary, title="synthetic", notes=["a note"])
    return out


@pytest.fixture(scope="module")
def campaign(tmp_path_factory: pytest.TempPathFactory) -> Path:
    scenarios = tmp_path_factory.mktemp("scenarios")
    for name in ("crossing.yaml", "wall.yaml"):
        shutil.copy(ROOT / "examples" / "suite" / name, scenarios / name)
    out = tmp_path_factory.mktemp("campaign")
    assert main(["evaluate", str(scenarios), "--out", str(out), "--workers", "1",
                 "--no-progress"]) == 0
    return out


def test_failing_runs_link_a_replay_that_exists(campaign: Path) -> None:
    records = [json.loads(line) for line in (campaign / "results.jsonl").read_text().splitlines()]
    by_name = {r["scenario"]: r for r in records}
    assert by_name["wall"]["outcome"] != "reached_goal"
    assert by_name["wall"]["replay"] == "replays/wall-seed0.html"
    replay = campaign / "replays" / "wall-seed0.html"
    assert replay.is_file()
    # 23 plans with large trees in 13.4 s: thinned, the page stays far below a few MB for 40 s
    assert replay.stat().st_size < 3e6 * by_name["wall"]["sim_time_s"] / 40.0
    assert "replay" not in by_name["crossing"]  # replays are kept for failures only
    page = (campaign / "report.html").read_text()
    assert "replays/wall-seed0.html" in page
    assert run_row(by_name["wall"], campaign)["replay"] == "replays/wall-seed0.html"
    # a row whose replay file is gone does not link it
    assert run_row(by_name["wall"], campaign / "elsewhere")["replay"] is None


def test_report_loads_offline_and_opens_the_replay(browser: Any, campaign: Path) -> None:  # noqa: F811
    from selenium.webdriver.common.by import By

    open_page(browser, (campaign / "report.html").as_uri())
    assert console_problems(browser) == []
    assert requested_urls(browser) == [(campaign / "report.html").as_uri()]
    rows = browser.find_elements(By.CSS_SELECTOR, "#runs tbody tr")
    assert len(rows) == 2
    link = browser.find_element(By.LINK_TEXT, "replay")
    link.click()
    assert browser.current_url == (campaign / "replays" / "wall-seed0.html").as_uri()
    assert browser.execute_script("return window.replay.state().drawn.ego") == 1
    assert console_problems(browser) == []


def _visible(driver: Any) -> list[str]:
    return [s.split(":")[0] for s in driver.execute_script(
        "return window.report.visibleScenarios()")]


def test_table_sorts_and_filters(browser: Any, synthetic: Path) -> None:  # noqa: F811
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select

    open_page(browser, (synthetic / "report.html").as_uri())
    assert console_problems(browser) == []
    assert _visible(browser) == [r["scenario"] for r in RECORDS]
    header = browser.find_element(By.CSS_SELECTOR, "#runs th[data-key='min_clearance_m']")
    header.click()
    with_value = sorted((r for r in RECORDS if r["min_clearance_m"] is not None),
                        key=lambda r: r["min_clearance_m"])
    expected = [r["scenario"] for r in with_value] + ["echo"]  # no value sorts last
    assert _visible(browser) == expected
    header.click()
    assert _visible(browser) == [r["scenario"] for r in reversed(with_value)] + ["echo"]
    browser.find_element(By.CSS_SELECTOR, "#runs th[data-key='plan_p95_ms']").click()
    assert _visible(browser) == [r["scenario"] for r in
                                 sorted(RECORDS, key=lambda r: r["plan_time_s"]["p95"])]
    Select(browser.find_element(By.ID, "outcome-filter")).select_by_value("reached_goal")
    assert sorted(_visible(browser)) == ["alpha", "charlie", "foxtrot"]
    box = browser.find_element(By.ID, "filter")
    box.send_keys("char")
    assert _visible(browser) == ["charlie"]
    Select(browser.find_element(By.ID, "outcome-filter")).select_by_value("")
    box.clear()
    box.send_keys("static:0")  # the collision's detail
    assert _visible(browser) == ["bravo"]
    assert "1 of 6 shown" in browser.find_element(By.ID, "shown").text
    # the plots are inline images
    imgs = browser.find_elements(By.CSS_SELECTOR, ".plots img")
    assert len(imgs) == 2
    assert all(i.get_attribute("src").startswith("data:image/png;base64,") for i in imgs)
    assert all(browser.execute_script("return arguments[0].naturalWidth", i) > 100
               for i in imgs)
