"""replay.html in headless Chromium: loads offline without console errors or requests, the
slider moves the ego to the recorded pose, layer toggles hide their layer, hover and click
show details, play advances, the screenshot is not blank."""

from __future__ import annotations

import gzip
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hybrid_planner.cli import main

from ._browser import (
    browser,  # noqa: F401  (fixture)
    canvas_pixel,
    console_problems,
    open_page,
    requested_urls,
    screenshot_stats,
)
from ._paths import ROOT

FIG10 = ROOT / "examples" / "fig10_unstructured.yaml"
EGO_RGB = (31, 78, 156)
LIDAR_RGB = (220, 20, 60)


@pytest.fixture(scope="module")
def drive(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("replay")
    assert main(["simulate", str(FIG10), "--out", str(out), "--no-animation"]) == 0
    return out


@pytest.fixture
def page(browser: Any, drive: Path) -> Any:  # noqa: F811
    open_page(browser, (drive / "replay.html").as_uri())
    return browser


def _ego_centre(row: list[float], length: float, rear: float) -> tuple[float, float]:
    off = 0.5 * length - rear
    return row[1] + off * math.cos(row[3]), row[2] + off * math.sin(row[3])


def _close(a: tuple[int, int, int], b: tuple[int, int, int], tol: int = 12) -> bool:
    return all(abs(x - y) <= tol for x, y in zip(a, b, strict=True))


def test_loads_offline_without_console_errors(page: Any, drive: Path) -> None:
    state = page.execute_script("return window.replay.state()")
    assert state["step"] == 0 and state["drawn"]["ego"] == 1
    assert console_problems(page) == []
    assert requested_urls(page) == [(drive / "replay.html").as_uri()]
    assert page.execute_script("return performance.getEntriesByType('resource').length") == 0


def test_slider_moves_the_ego_to_the_recorded_pose(page: Any, drive: Path) -> None:
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    ego = json.loads((drive / "result.json").read_text())["agents"][0]
    states = ego["states"]
    slider = page.find_element(By.ID, "slider")
    slider.click()  # a click lands the thumb somewhere; Home and arrows set it exactly
    slider.send_keys(Keys.HOME)
    for _ in range(60):
        slider.send_keys(Keys.ARROW_RIGHT)
    state = page.execute_script("return window.replay.state()")
    assert state["step"] == 60
    assert page.find_element(By.ID, "clock").text == f"t = {states[60][0]:.2f} s"
    for k, there in ((60, True), (0, False)):
        cx, cy = _ego_centre(states[k], ego["length"], ego["rear_overhang"])
        sx, sy = page.execute_script("return window.replay.toScreen(arguments[0], arguments[1])",
                                     cx, cy)
        assert _close(canvas_pixel(page, sx, sy), EGO_RGB) is there, k
    slider.send_keys(Keys.END)
    assert page.execute_script("return window.replay.state().step") == len(states) - 1


def test_layer_toggle_hides_the_lidar_returns(page: Any, drive: Path) -> None:
    from selenium.webdriver.common.by import By

    with gzip.open(drive / "recording.json.gz", "rt") as fh:
        scan = json.load(fh)["scans"][20]
    page.execute_script(f"window.replay.setStep({scan['step']})")
    pts = np.asarray(scan["points"]).reshape(-1, 2)
    screen = [page.execute_script("return window.replay.toScreen(arguments[0], arguments[1])",
                                  float(x), float(y)) for x, y in pts]

    def lidar_pixels() -> int:
        return sum(_close(canvas_pixel(page, sx, sy), LIDAR_RGB, 30) for sx, sy in screen)

    before = lidar_pixels()
    assert before >= 0.8 * len(pts)
    page.find_element(By.ID, "layer-lidar").click()
    state = page.execute_script("return window.replay.state()")
    assert state["visible"]["lidar"] is False and state["drawn"]["lidar"] == 0
    assert lidar_pixels() == 0
    assert state["drawn"]["tracks"] > 0  # the other layers are still there
    page.find_element(By.ID, "layer-lidar").click()
    assert lidar_pixels() == before


def test_click_on_a_track_shows_its_id_speed_and_box(page: Any, drive: Path) -> None:
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    with gzip.open(drive / "recording.json.gz", "rt") as fh:
        scans = json.load(fh)["scans"]
    scan = next(s for s in scans[5:] if s["tracks"])
    tr = scan["tracks"][0]
    page.execute_script(f"window.replay.setStep({scan['step']})")
    for layer in ("lidar", "detections", "plan"):  # nothing drawn above the track
        page.find_element(By.ID, f"layer-{layer}").click()
    cx, cy = np.asarray(tr["corners"]).mean(axis=0)
    sx, sy = page.execute_script("return window.replay.toScreen(arguments[0], arguments[1])",
                                 float(cx), float(cy))
    canvas = page.find_element(By.ID, "view")
    w, h = canvas.size["width"], canvas.size["height"]
    ActionChains(page).move_to_element_with_offset(canvas, int(sx - w / 2),
                                                   int(sy - h / 2)).perform()
    tip = page.find_element(By.ID, "tip")
    assert tip.is_displayed() and f"track #{tr['id']}" in tip.text
    ActionChains(page).click().perform()
    details = page.find_element(By.ID, "details").text
    assert f"track #{tr['id']}" in details
    assert f"speed: {tr['speed']:.2f} m/s" in details
    assert f"box: {tr['length']:.2f} x {tr['width']:.2f} m" in details


def test_plan_details_and_play(page: Any, drive: Path) -> None:
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    with gzip.open(drive / "recording.json.gz", "rt") as fh:
        plan = json.load(fh)["plans"][0]
    result = json.loads((drive / "result.json").read_text())
    step = next(i for i, r in enumerate(result["agents"][0]["states"]) if r[0] >= plan["t"])
    page.execute_script(f"window.replay.setStep({step})")
    now = page.find_element(By.ID, "now").text
    assert f"last plan: {plan['status']} ({plan['reason']})" in now
    page.execute_script("window.replay.setStep(0)")
    page.find_element(By.ID, "play").click()
    WebDriverWait(page, 20).until(
        lambda d: d.execute_script("return window.replay.state().step") > 5)
    page.find_element(By.ID, "play").click()
    assert page.execute_script("return window.replay.state().playing") is False


def test_screenshot_is_not_blank(page: Any) -> None:
    page.execute_script("window.replay.setStep(100)")
    colours, busy = screenshot_stats(page)
    assert colours > 30 and busy > 0.05
