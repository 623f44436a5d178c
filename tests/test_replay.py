"""replay.html without a browser: the demo leaves one, its data holds the drive, and text from
the scenario file cannot break out of the page's script."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

import hybrid_planner as hp
from hybrid_planner.cli import main
from hybrid_planner.sim.recording import Recording
from hybrid_planner.viz.replay import MAX_TREE_SEGMENTS, replay_html

from ._paths import ROOT


def _data(page: str) -> dict:
    m = re.search(r'<script id="replay-data" type="application/json">(.*?)</script>', page,
                  re.S)
    assert m is not None
    return json.loads(m.group(1))


def test_demo_leaves_a_self_contained_replay(tmp_path: Path) -> None:
    assert main(["demo", "--out", str(tmp_path), "--no-animation"]) == 0
    page = (tmp_path / "replay.html").read_text(encoding="utf-8")
    # nothing is fetched: no src=, no href= to anything, no URL scheme but data:
    assert not re.search(r"\b(src|href)\s*=", page)
    assert not re.search(r"https?://", page)
    data = _data(page)
    result = json.loads((tmp_path / "result.json").read_text())
    assert data["meta"]["outcome"] == result["outcome"]
    assert len(data["agents"]) == len(result["agents"])
    assert len(data["agents"][0]["states"]) == len(result["agents"][0]["states"])
    assert len(data["steps"]) == len(data["agents"][0]["states"]) - 1
    assert len(data["plans"]) == result["replans"]
    assert all(p["tree"] is None or len(p["tree"]) <= 4 * MAX_TREE_SEGMENTS
               for p in data["plans"])


def test_script_text_in_a_name_cannot_break_the_page() -> None:
    from hybrid_planner.scenario.io import loads_scenario

    text = (ROOT / "examples" / "suite" / "crossing.yaml").read_text()
    text = re.sub(r"^name: .*$", 'name: "x<!--<script>alert(1)"', text, count=1, flags=re.M)
    scenario = loads_scenario(text, source="odd.yaml")
    rec = Recording()
    result = hp.simulate(scenario, seed=0, recorder=rec)
    page = replay_html(scenario, result.to_dict(), rec)
    assert page.count("<script") == 2 and page.count("</script>") == 2
    assert "<!--" not in page
    assert _data(page)["meta"]["scenario"] == scenario.name
    assert "<title>x&lt;!--&lt;script&gt;" in page


@pytest.mark.parametrize("recorded", [True, False])
def test_replay_without_recording_still_has_the_world(recorded: bool) -> None:
    scenario = hp.load_scenario(ROOT / "examples" / "suite" / "crossing.yaml")
    rec = Recording()
    result = hp.simulate(scenario, seed=0, recorder=rec)
    data = _data(replay_html(scenario, result.to_dict(), rec if recorded else None))
    assert data["recorded"] is recorded
    assert len(data["world"]["obstacles"]) == len(scenario.obstacle_polygons)
    assert bool(data["scans"]) is recorded
