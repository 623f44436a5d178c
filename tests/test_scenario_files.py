"""Scenario files: every example loads, round trips, and every class of bad input is refused
with one line naming the file and the field (exit 2 from the CLI)."""

from __future__ import annotations

import copy
import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

import hybrid_planner as hp
from hybrid_planner.cli import main
from hybrid_planner.scenario.io import read_document, write_scenario

from ._paths import EXAMPLES, ROOT


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
@pytest.mark.parametrize("suffix", [".yaml", ".json"])
def test_every_example_validates_and_round_trips(path: Path, suffix: str, tmp_path: Path
                                                ) -> None:
    first = hp.load_scenario(path)
    out = tmp_path / f"again{suffix}"
    write_scenario(first, out)
    assert main(["validate", "-q", str(out)]) == 0
    second = hp.load_scenario(out)
    assert second == first
    assert second.to_dict() == first.to_dict()
    # and a second cycle is byte-identical
    out2 = tmp_path / f"third{suffix}"
    write_scenario(second, out2)
    assert out2.read_bytes() == out.read_bytes()


def test_demo_scenario_is_the_fig10_example() -> None:
    demo = ROOT / "src" / "hybrid_planner" / "data" / "demo.yaml"
    assert demo.read_text() == (ROOT / "examples" / "fig10_unstructured.yaml").read_text()


def test_defaults_filled_in(tmp_path: Path) -> None:
    f = tmp_path / "min.yaml"
    f.write_text(
        "version: 1\nenvironment: unstructured\nbounds: [0, 0, 20, 20]\n"
        "ego: {pose: {x: 1, y: 10}, path: [[1, 10], [10, 10], [10, 15]]}\n"
    )
    s = hp.load_scenario(f)
    assert s.name == "min"
    assert s.ego.goal.x == 10 and s.ego.goal.y == 15
    assert math.isclose(s.ego.goal.yaw, math.pi / 2)
    assert s.sensor.range_m == 10 and s.sensor.fov_deg == 360 and s.sensor.resolution_deg == 1
    assert s.ego.vehicle.length == 3.0 and s.ego.vehicle.rear_overhang == 0.5
    assert s.dt_s == 0.05


def _base() -> dict[str, Any]:
    data = read_document(ROOT / "examples" / "fig10_unstructured.yaml")
    assert isinstance(data, dict)
    return data


def _set(doc: dict[str, Any], dotted: str, value: Any) -> dict[str, Any]:
    doc = copy.deepcopy(doc)
    node: Any = doc
    parts = dotted.split(".")
    for part in parts[:-1]:
        node = node[int(part)] if isinstance(node, list) else node[part]
    last = parts[-1]
    if value is _DELETE:
        del node[last]
    elif isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value
    return doc


_DELETE = object()

# (case id, dotted field to change, new value, the field the message must name)
INVALID_FIELDS = [
    ("missing-required", "ego.path", _DELETE, "ego.path"),
    ("missing-bounds", "bounds", _DELETE, "bounds"),
    ("unknown-key", "ego.colour", "red", "ego.colour"),
    ("unknown-top-key", "weather", "rain", "weather"),
    ("wrong-type", "ego.desired_speed", "fast", "ego.desired_speed"),
    ("wrong-type-bool", "dt_s", True, "dt_s"),
    ("nan", "ego.pose.x", float("nan"), "ego.pose.x"),
    ("infinity", "static_obstacles.0.length", float("inf"), "static_obstacles[0].length"),
    ("size-zero", "static_obstacles.0.width", 0, "static_obstacles[0].width"),
    ("size-negative", "ego.vehicle.length", -3, "ego.vehicle.length"),
    ("speed-too-high", "ego.desired_speed", 35, "ego.desired_speed"),
    ("speed-negative", "vehicles.0.speed", -1, "vehicles[0].speed"),
    ("inverted-bounds", "bounds", [20, 0, 0, 20], "bounds"),
    ("one-waypoint", "ego.path", [[1, 10]], "ego.path"),
    ("waypoint-outside", "ego.path", [[1, 10], [25, 10]], "ego.path[1]"),
    ("pose-outside", "vehicles.0.pose", {"x": 13, "y": -5, "yaw_deg": 90}, "vehicles[0].pose"),
    ("goal-outside", "ego.goal", {"x": 30, "y": 10}, "ego.goal"),
    ("semistructured-no-road", "environment", "semistructured", "road"),
    ("duplicate-id", "vehicles", [
        {"id": "a", "pose": {"x": 13, "y": 1, "yaw_deg": 90}, "path": [[13, 1], [13, 18]]},
        {"id": "a", "pose": {"x": 17, "y": 1, "yaw_deg": 90}, "path": [[17, 1], [17, 18]]},
    ], "vehicles[1].id"),
    ("bad-version", "version", 7, "version"),
    ("start-in-obstacle", "static_obstacles.0.x", 2.0, "ego.pose"),
    ("start-outside-bounds", "ego.pose", {"x": 0.2, "y": 10, "yaw_deg": 0}, "ego.pose"),
    ("vehicle-in-obstacle", "vehicles.0.pose", {"x": 7.5, "y": 9, "yaw_deg": 90},
     "vehicles[0].pose"),
    ("dt-zero", "dt_s", 0, "dt_s"),
    ("dt-negative", "dt_s", -0.1, "dt_s"),
    ("bad-obstacle-type", "static_obstacles.0.type", "circle", "static_obstacles[0].type"),
    ("self-intersecting-polygon", "static_obstacles.0",
     {"type": "polygon", "points": [[4, 4], [6, 6], [6, 4], [4, 6]]}, "static_obstacles[0].points"),
    ("unknown-planner-key", "planner", {"wieght": 2}, "planner.wieght"),
    # regressions from the QA pass: inputs that used to crash or hang a later command
    ("name-with-slash", "name", "../../etc/x", "name"),
    ("number-too-large", "ego.pose.x", 10**400, "ego.pose.x"),
    ("dt-too-small", "dt_s", 1e-9, "dt_s"),
    ("too-many-steps", "duration_s", 86400, "duration_s"),
    ("resolution-too-fine", "sensor", {"resolution_deg": 1e-6}, "sensor.resolution_deg"),
    ("world-too-large", "bounds", [0, 0, 1e7, 1e7], "bounds"),
    ("wheelbase-longer-than-car", "ego.vehicle.wheelbase", 3.5, "ego.vehicle.wheelbase"),
    ("planner-grid-too-fine", "planner", {"cell_size_m": 0.001}, "planner.cell_size_m"),
    ("planner-smoothing-endless", "planner", {"smooth_iterations": 10**9},
     "planner.smooth_iterations"),
    ("bad-planner-value", "planner", {"weight": 0.5}, "planner.weight"),
]


def _run_cli(path: Path, capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    code = main(["validate", str(path)])
    err = capsys.readouterr().err
    return code, err


@pytest.mark.parametrize(("case", "field", "value", "named"), INVALID_FIELDS,
                         ids=[c[0] for c in INVALID_FIELDS])
def test_invalid_field_is_refused(case: str, field: str, value: Any, named: str,
                                  tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    doc = _set(_base(), field, value)
    # JSON keeps NaN/infinity literal tokens, YAML writes .nan/.inf: test both readers.
    for suffix in (".yaml", ".json"):
        path = tmp_path / f"{case}{suffix}"
        if suffix == ".json":
            path.write_text(json.dumps(doc))
        else:
            path.write_text(yaml.safe_dump(doc))
        with pytest.raises(hp.ScenarioError) as info:
            hp.load_scenario(path)
        assert str(path) in str(info.value)
        assert f": {named}: " in str(info.value), str(info.value)
        code, err = _run_cli(path, capsys)
        assert code == 2
        assert err.count("\n") == 1 and err.endswith("\n"), err
        assert str(path) in err and named in err
        assert "Traceback" not in err


def test_road_boundary_crossing_start(tmp_path: Path) -> None:
    fig11 = read_document(ROOT / "examples" / "fig11_semistructured.yaml")
    doc = _set(fig11, "ego.pose", {"x": 2, "y": 8.2, "yaw_deg": 0})
    path = tmp_path / "across.yaml"
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(hp.ScenarioError, match=r"across\.yaml: ego\.pose: .*road\.boundaries\[0\]"):
        hp.load_scenario(path)


RAW_FILES = [
    ("empty", b"", "empty"),
    ("whitespace", b"  \n\n", "empty"),
    ("binary", bytes(range(256)), "not a text file"),
    ("not-utf8", b"version: 1\nname: \xff\xfe\n", "not a text file"),
    ("trailing-garbage", b"version: 1\nenvironment: unstructured\n}}} ]]\n", "not valid YAML"),
    ("two-documents", b"version: 1\n---\nversion: 1\n", "not valid YAML"),
    ("top-level-list", b"- 1\n- 2\n", "must be a mapping"),
    ("duplicate-key", b"version: 1\nversion: 1\n", "duplicate key 'version'"),
    ("tabs", b"version: 1\n\tname: x\n", "not valid YAML"),
]


@pytest.mark.parametrize(("case", "content", "message"), RAW_FILES, ids=[c[0] for c in RAW_FILES])
def test_unreadable_file_is_refused(case: str, content: bytes, message: str, tmp_path: Path,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / f"{case}.yaml"
    path.write_bytes(content)
    with pytest.raises(hp.ScenarioError, match=message):
        hp.load_scenario(path)
    code, err = _run_cli(path, capsys)
    assert code == 2 and err.count("\n") == 1 and str(path) in err


@pytest.mark.parametrize(("content", "message"), [
    ('{"version": 1, "version": 1}', "duplicate key"),
    ('{"version": 1} trailing', "not valid JSON"),
    ('{"version": NaN}', "version: must be an integer"),
])
def test_bad_json(content: str, message: str, tmp_path: Path) -> None:
    path = tmp_path / "bad.json"
    path.write_text(content)
    with pytest.raises(hp.ScenarioError, match=message):
        hp.load_scenario(path)


def test_missing_file_and_directory(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", str(tmp_path / "nope.yaml")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["validate", str(tmp_path)]) == 2
    assert "directory" in capsys.readouterr().err


def test_cli_subprocess_one_line_no_traceback(tmp_path: Path) -> None:
    path = tmp_path / "lot.yaml"
    path.write_text(yaml.safe_dump(_set(_base(), "ego.path", [[1, 10]])))
    proc = subprocess.run([sys.executable, "-m", "hybrid_planner", "validate", str(path)],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 2
    assert proc.stderr == f"{path}: ego.path: needs at least 2 waypoints, got 1\n"


def test_cli_bad_option_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["validate", "--no-such-option", "x.yaml"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--no-such-option" in err
