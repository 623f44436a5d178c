"""``vehicles[].appear_s``: a replayed vehicle that enters the scene during the drive."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import pytest

from hybrid_planner.errors import ScenarioError
from hybrid_planner.scenario.io import load_scenario, scenario_from_dict, write_scenario
from hybrid_planner.sim.loop import simulate


def _doc(appear_s: float | None) -> dict[str, Any]:
    # The replayed car stands on the ego's start at t = 0, jumps 15 m aside by t = 2 s and
    # drives away: only a late appearance makes this a valid scene.
    vehicle: dict[str, Any] = {
        "id": "late", "pose": {"x": 30.0, "y": 15.0, "yaw_deg": 0.0}, "path": [[30, 15], [38, 15]],
        "vehicle": {"length": 3.0, "width": 1.5, "wheelbase": 2.0, "rear_overhang": 0.5},
        "trajectory": [[0.0, 2.0, 5.0, 0.0], [2.0, 30.0, 15.0, 0.0], [6.0, 38.0, 15.0, 0.0]],
    }
    if appear_s is not None:
        vehicle["appear_s"] = appear_s
    else:  # the pose is the state at the appearance, here the start
        vehicle["pose"] = {"x": 2.0, "y": 5.0, "yaw_deg": 0.0}
    return {
        "version": 1, "name": "appear", "environment": "unstructured",
        "bounds": [0, 0, 45, 20], "duration_s": 4.0, "dt_s": 0.05,
        "ego": {"pose": {"x": 2.0, "y": 5.0, "yaw_deg": 0.0}, "speed": 0.0,
                "desired_speed": 1.0, "path": [[2, 5], [12, 5]],
                "vehicle": {"length": 3.0, "width": 1.5, "wheelbase": 2.0,
                            "rear_overhang": 0.5}},
        "vehicles": [vehicle],
    }


def test_appearance_time_round_trips(tmp_path: Path) -> None:
    s = scenario_from_dict(_doc(2.0), "x")
    assert s.vehicles[0].appear_s == 2.0
    assert s.to_dict()["vehicles"][0]["appear_s"] == 2.0
    out = tmp_path / "s.yaml"
    write_scenario(s, out)
    back = load_scenario(out)
    assert back == s and back.vehicles[0].appear_s == 2.0
    # the default (0) is not written, so older files stay byte-identical
    doc = _doc(0.0)
    doc["vehicles"][0]["trajectory"][0][1:3] = [20.0, 15.0]  # no longer on the ego at t = 0
    assert "appear_s" not in scenario_from_dict(doc, "x").to_dict()["vehicles"][0]


def test_without_a_late_appearance_the_start_collision_is_refused() -> None:
    with pytest.raises(ScenarioError, match=r"vehicles\[0\]\.pose: footprint starts on ego"):
        scenario_from_dict(_doc(None), "x")


@pytest.mark.parametrize(("change", "message"), [
    ({"appear_s": 7.0}, r"vehicles\[0\]\.appear_s: must lie within the trajectory's times"),
    ({"appear_s": -1.0}, r"vehicles\[0\]\.appear_s"),
    ({"trajectory": None}, r"vehicles\[0\]\.appear_s: only a replayed vehicle"),
])
def test_bad_appearance_times_are_refused(change: dict[str, Any], message: str) -> None:
    doc = copy.deepcopy(_doc(2.0))
    v = doc["vehicles"][0]
    for key, value in change.items():
        if value is None:
            del v[key]
        else:
            v[key] = value
    with pytest.raises(ScenarioError, match=message):
        scenario_from_dict(doc, "x")


def test_the_loop_leaves_the_vehicle_out_until_it_appears() -> None:
    s = scenario_from_dict(_doc(2.0), "x")
    r = simulate(s, seed=0)
    assert r.collision is None
    track = next(a for a in r.agents if a.id == "late")
    # its first recorded state is at its appearance, on its trajectory there
    assert track.states[0, 0] == pytest.approx(2.0, abs=0.051)
    assert track.states[0, 1] >= 30.0 - 1e-9 and track.states[0, 2] == pytest.approx(15.0)
    assert track.states[:, 0].min() >= 2.0 - 1e-9
