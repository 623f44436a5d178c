"""Values written once: every consumer derives them from one place, so they cannot drift."""

from __future__ import annotations

import math
import subprocess
import sys
from typing import Any

import pytest

from hybrid_planner.control import PathTracker, TrackPath
from hybrid_planner.planning import PlannerParams
from hybrid_planner.scenario.io import scenario_from_dict
from hybrid_planner.scenario.model import (
    Ego,
    Scenario,
    SensorSpec,
    TrafficVehicle,
    Uncertainty,
    field_default,
)
from hybrid_planner.sensing.lidar import LidarParams
from hybrid_planner.vehicle import VehicleLimits, VehicleState


def test_planner_steering_limit_is_the_vehicles() -> None:
    assert PlannerParams().max_steer == pytest.approx(VehicleLimits().max_steer)


def test_a_planner_steering_beyond_the_vehicles_limit_is_refused() -> None:
    from hybrid_planner.errors import ScenarioError

    limit = VehicleLimits().max_steer_deg
    ok = scenario_from_dict({**MINIMAL, "planner": {"max_steer_deg": limit - 5}}, "s.yaml")
    assert ok.planner_overrides == {"max_steer_deg": limit - 5}
    with pytest.raises(ScenarioError, match=r"^s\.yaml: planner\.max_steer_deg: must not exceed"):
        scenario_from_dict({**MINIMAL, "planner": {"max_steer_deg": limit + 5}}, "s.yaml")


def test_tracker_steers_within_the_limits_it_is_given() -> None:
    path = TrackPath([[0, 0], [20, 0]])
    far_right = VehicleState(0.0, -8.0, 0.0, 0.0)
    for deg in (20.0, 30.0, 45.0):
        tracker = PathTracker(path, limits=VehicleLimits(max_steer_deg=deg))
        cmd = tracker.command(far_right, 0.05)
        assert cmd.steer_rad == pytest.approx(math.radians(deg))


MINIMAL = {
    "version": 1, "environment": "unstructured", "bounds": [0, 0, 20, 20],
    "ego": {"pose": {"x": 2, "y": 10}, "path": [[2, 10], [15, 10]]},
    "vehicles": [{"id": "v", "pose": {"x": 10, "y": 3}, "path": [[10, 3], [10, 17]]}],
}


@pytest.mark.parametrize(("cls", "name", "value", "get"), [
    (Scenario, "duration_s", 42.0, lambda s: s.duration_s),
    (Scenario, "dt_s", 0.04, lambda s: s.dt_s),
    (Ego, "speed", 0.7, lambda s: s.ego.speed),
    (Ego, "desired_speed", 1.7, lambda s: s.ego.desired_speed),
    (TrafficVehicle, "speed", 0.3, lambda s: s.vehicles[0].speed),
    (TrafficVehicle, "desired_speed", 1.1, lambda s: s.vehicles[0].desired_speed),
    (Uncertainty, "seed", 9, lambda s: s.uncertainty.seed),
    (Uncertainty, "speed_noise_mps", 0.2, lambda s: s.uncertainty.speed_noise_mps),
])
def test_the_reader_fills_a_missing_key_with_the_model_default(
        cls: type, name: str, value: Any, get: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    """Change a model default and the reader follows: the default is written only there."""
    assert get(scenario_from_dict(MINIMAL)) == field_default(cls, name)
    monkeypatch.setattr(cls.__dataclass_fields__[name], "default", value)  # type: ignore[attr-defined]
    assert get(scenario_from_dict(MINIMAL)) == value


def test_the_scenario_sensor_defaults_are_the_lidars() -> None:
    assert LidarParams.from_spec(SensorSpec()) == LidarParams()
    assert scenario_from_dict(MINIMAL).sensor == SensorSpec()


def _modules_after(code: str) -> set[str]:
    proc = subprocess.run([sys.executable, "-c", f"{code}\nimport sys\nprint(*sys.modules)"],
                          capture_output=True, text=True, check=True)
    return set(proc.stdout.split())


def test_planning_never_imports_the_scenario_layer() -> None:
    """The layering that breaks the old scenario <-> planning cycle: the scenario reader may use
    planning.params; no planning module may import hybrid_planner.scenario."""
    loaded = _modules_after("import hybrid_planner.planning.api, hybrid_planner.planning.planner,"
                            " hybrid_planner.planning.smoothing")
    assert "hybrid_planner.planning.search" in loaded
    assert not {m for m in loaded if m.startswith("hybrid_planner.scenario")}


def test_reading_a_scenario_does_not_load_the_compiled_search() -> None:
    loaded = _modules_after("import hybrid_planner.scenario.io")
    assert "hybrid_planner.planning.params" in loaded
    assert "hybrid_planner.planning.search" not in loaded and "numba" not in loaded

