"""Headless Chromium for the HTML tests: Debian's ``chromium`` and ``chromium-driver``
(``.ci/run`` installs them), driven by selenium with the system chromedriver, so that selenium
never downloads a driver (``SE_AVOID_STATS=true``: and never sends statistics)."""

from __future__ import annotations

import base64
import io
import json
import os
import shutil
from collections.abc import Iterator
from typing import Any

import pytest

BROWSERS = ("chromium", "chromium-browser", "google-chrome")


def _missing() -> str | None:
    if not any(shutil.which(b) for b in BROWSERS):
        return "no chromium on PATH"
    if shutil.which("chromedriver") is None:
        return "no chromedriver on PATH"
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install -e '.[test]')"
    return None


@pytest.fixture(scope="session")
def browser() -> Iterator[Any]:
    why = _missing()
    if why is not None:
        pytest.skip(f"BROWSER TESTS SKIPPED: {why}; install Debian's chromium and "
                    "chromium-driver (apt-get install -y chromium chromium-driver; .ci/run "
                    "does this)")
    os.environ["SE_AVOID_STATS"] = "true"
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = next(shutil.which(b) for b in BROWSERS if shutil.which(b))  # type: ignore[assignment]
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                "--window-size=1280,860", "--force-device-scale-factor=1",
                "--no-first-run", "--disable-extensions", "--disable-background-networking"):
        opts.add_argument(arg)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    driver = webdriver.Chrome(options=opts,
                              service=Service(executable_path=shutil.which("chromedriver")))
    try:
        yield driver
    finally:
        driver.quit()


def open_page(driver: Any, url: str) -> None:
    """Load ``url`` with the logs of earlier pages drained."""
    driver.get_log("browser")
    driver.get_log("performance")
    driver.get(url)


def console_problems(driver: Any) -> list[str]:
    return [f"{e['level']}: {e['message']}" for e in driver.get_log("browser")
            if e["level"] in ("SEVERE", "WARNING")]


def requested_urls(driver: Any) -> list[str]:
    """Every URL the page asked for since it was opened (DevTools' network events), less the
    ``data:`` URLs of inline images (decoded in place, never fetched)."""
    urls = []
    for entry in driver.get_log("performance"):
        msg = json.loads(entry["message"])["message"]
        if msg["method"] == "Network.requestWillBeSent":
            url = msg["params"]["request"]["url"]
            if not url.startswith("data:"):
                urls.append(url)
    return urls


def screenshot_stats(driver: Any) -> tuple[int, float]:
    """(distinct colours, fraction of pixels that are not the most common colour)."""
    from PIL import Image

    png = base64.b64decode(driver.get_screenshot_as_base64())
    img = Image.open(io.BytesIO(png)).convert("RGB")
    colours = img.getcolors(maxcolors=1 << 24) or []
    total = img.width * img.height
    top = max(c for c, _ in colours)
    return len(colours), 1.0 - top / total


def canvas_pixel(driver: Any, x: float, y: float) -> tuple[int, int, int]:
    """The canvas pixel at CSS position (x, y) of the page's view canvas."""
    rgb = driver.execute_script(
        "const c = document.getElementById('view'); const d = window.devicePixelRatio || 1;"
        "const p = c.getContext('2d').getImageData(Math.round(arguments[0] * d),"
        " Math.round(arguments[1] * d), 1, 1).data; return [p[0], p[1], p[2]];", x, y)
    return int(rgb[0]), int(rgb[1]), int(rgb[2])
