"""Inputs that cost: big polygons are checked in O(n log n), and past the documented limits a
file is refused with one line naming the field (exit 2), never after minutes or an OOM kill."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import shapely

import hybrid_planner as hp
import hybrid_planner.scenario.io as io
from hybrid_planner.cli import main
from hybrid_planner.errors import ScenarioError
from hybrid_planner.scenario.io import scenario_from_dict


def star(n: int, cx: float = 50.0, cy: float = 50.0, r: float = 20.0) -> list[list[float]]:
    """A simple star-shaped polygon of ``n`` vertices (radius wobbling by +-1 m)."""
    k = np.arange(n)
    rad = r + np.sin(7.3 * k)
    a = 2 * math.pi * k / n
    return np.round(np.column_stack([cx + rad * np.cos(a), cy + rad * np.sin(a)]), 6).tolist()


def doc(**extra: Any) -> dict[str, Any]:
    return {"version": 1, "name": "big", "environment": "unstructured",
            "bounds": [0, 0, 100, 100],
            "ego": {"pose": {"x": 5, "y": 50}, "path": [[5, 50], [95, 50]]}, **extra}


def write(tmp_path: Path, d: dict[str, Any], name: str = "big.json") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(d))
    return path


def one_line_exit_2(path: Path, capsys: pytest.CaptureFixture[str]) -> str:
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(str(path))
    return err


def test_a_20000_vertex_polygon_is_read_and_planned_around(tmp_path: Path) -> None:
    outline = star(20_000)
    path = write(tmp_path, doc(static_obstacles=[{"type": "polygon", "points": outline}]))
    assert main(["validate", "-q", str(path)]) == 0
    scenario = hp.load_scenario(path)
    assert len(scenario.static_obstacles[0].points) == 20_000
    # The ego's straight path runs through the polygon: the plan goes around it.
    result = hp.plan(scenario, time_limit_s=600.0)  # the expansion cap decides, not the clock
    assert result.found
    body = shapely.Polygon(outline)
    line = shapely.LineString(result.path[:, :2])
    assert line.distance(body) > 0.5  # the rear axle stays off it (the body is checked below)
    vehicle = scenario.ego.vehicle
    assert all(not shapely.Polygon(vehicle.corners(x, y, yaw)).intersects(body)
               for x, y, yaw in result.path[::4])


def test_a_self_crossing_20000_vertex_polygon_is_refused(tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]
                                                          ) -> None:
    outline = star(20_000)
    outline[100], outline[101] = outline[101], outline[100]  # two neighbours swapped: a bow tie
    path = write(tmp_path, doc(static_obstacles=[{"type": "polygon", "points": outline}]))
    err = one_line_exit_2(path, capsys)
    assert "static_obstacles[0].points: polygon edges cross near" in err


def test_a_polygon_past_the_vertex_limit_is_refused(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    n = io.MAX_POLYGON_VERTICES + 1
    path = write(tmp_path, doc(static_obstacles=[{"type": "polygon", "points": star(n)}]))
    err = one_line_exit_2(path, capsys)
    assert f"static_obstacles[0].points: has {n:,} vertices; at most" in err


@pytest.mark.parametrize(("field", "extra"), [
    ("static_obstacles", lambda: {"static_obstacles": [
        {"type": "box", "x": 50, "y": 80, "length": 0.1, "width": 0.1}] * (io.MAX_OBSTACLES + 1)}),
    ("static_obstacles[2].points", lambda: {"static_obstacles": [
        {"type": "polygon", "points": star(io.MAX_POLYGON_VERTICES, 20 * k + 10, 85, 3)}
        for k in range(4)]}),
    ("ego.path", lambda: {"ego": {"pose": {"x": 5, "y": 50}, "path": [
        [5 + 90 * k / io.MAX_PATH_WAYPOINTS, 50] for k in range(io.MAX_PATH_WAYPOINTS + 1)]}}),
    ("vehicles", lambda: {"vehicles": [
        {"id": f"v{k}", "pose": {"x": 50, "y": 10}, "path": [[50, 10], [50, 90]]}
        for k in range(io.MAX_VEHICLES + 1)]}),
    ("vehicles[0].trajectory", lambda: {"vehicles": [
        {"id": "r", "pose": {"x": 50, "y": 10}, "path": [[50, 10], [50, 90]],
         "trajectory": [[0.01 * k, 50, 10, 90] for k in range(io.MAX_TRAJECTORY_STATES + 1)]}]}),
    ("name", lambda: {"name": "n" * (io.MAX_NAME_CHARS + 1)}),
])
def test_counts_past_their_limits_are_refused_naming_the_field(field: str, extra: Any) -> None:
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(doc(**extra()), "big.json")
    assert str(info.value).startswith(f"big.json: {field}: ")
    assert "at most" in str(info.value)


def test_a_file_past_the_size_limit_is_refused_before_it_is_read(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    big_yaml = tmp_path / "big.yaml"
    big_yaml.write_text("version: 1\n" + "#" * io.MAX_YAML_BYTES + "\n")
    assert "may have at most 1 MB (write larger scenes as JSON" in one_line_exit_2(big_yaml,
                                                                                   capsys)
    # The JSON limit is 50 MB: shown here on a lowered limit, the same code path.
    monkeypatch.setattr(io, "MAX_FILE_BYTES", 1000)
    padded = write(tmp_path, doc())
    padded.write_text(padded.read_text() + " " * 1000)
    assert "a JSON scenario file may have at most" in one_line_exit_2(padded, capsys)
