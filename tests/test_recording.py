"""The closed loop's recorder hook (sim/recording.py): one frame per step that agrees with the
result's states, one plan frame per planner call, no effect on the drive, a compact file form
that reads back."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Point, Polygon

import hybrid_planner as hp
from hybrid_planner.sim.recording import Recording, frame_at, thin_tree

from ._paths import ROOT


@pytest.fixture(scope="module")
def fig10() -> tuple[object, object, Recording]:
    scenario = hp.load_scenario(ROOT / "examples" / "fig10_unstructured.yaml")
    rec = Recording()
    result = hp.simulate(scenario, seed=0, recorder=rec)
    return scenario, result, rec


def test_one_frame_per_step_at_the_recorded_pose(fig10: tuple) -> None:
    _, result, rec = fig10
    states = result.agents[0].states
    # a frame is taken before the world moves: frame i is the state at row i
    assert len(rec.frames) == len(states) - 1
    for i, f in enumerate(rec.frames):
        assert f.t == pytest.approx(states[i, 0])
        assert f.ego == pytest.approx(tuple(states[i, 1:5]), abs=1e-9)
    # the sensor sweeps every 0.1 s, i.e. every other 0.05 s step, starting with the first
    assert [f.sensed for f in rec.frames[:4]] == [True, False, True, False]
    # every planner call is one plan frame, with the result's plan time
    assert len(rec.plans) == result.replans
    assert [p.plan_time_s for p in rec.plans] == pytest.approx(list(result.plan_times_s))
    assert [p.t for p in rec.plans] == pytest.approx([p.t for p in result.plans])


def test_recording_does_not_change_the_drive(fig10: tuple) -> None:
    scenario, result, _ = fig10
    again = hp.simulate(scenario, seed=0)
    np.testing.assert_array_equal(again.agents[0].states, result.agents[0].states)
    assert again.outcome == result.outcome


def test_frames_hold_what_the_sensor_could_see(fig10: tuple) -> None:
    scenario, _, rec = fig10
    obstacle = Polygon(scenario.obstacle_polygons[0])
    seen_obstacle = 0
    for f in rec.sensed_frames():
        x, y = f.ego[0], f.ego[1]
        if len(f.points):
            d = np.hypot(f.points[:, 0] - x, f.points[:, 1] - y)
            assert d.max() <= scenario.sensor.range_m + 1e-6
        for tr in f.tracks:
            assert tr.corners.shape == (4, 2)
            assert tr.speed == pytest.approx(math.hypot(*tr.velocity), abs=1e-9)
        # a box whose centre lies in the parked obstacle: the obstacle was detected
        seen_obstacle += any(obstacle.buffer(0.3).contains(Point(c.mean(axis=0)))
                             for c in f.detections)
    assert seen_obstacle > 10
    # the path followed changes exactly when a plan succeeded and was taken
    assert len(rec.paths) >= 2
    assert sum(p.path is not None for p in rec.plans) >= len(rec.paths) - 1
    # the lateral error of the first step is the 1 m start offset of Fig. 10
    assert abs(rec.frames[0].lateral_error_m) == pytest.approx(1.0, abs=1e-6)


def test_file_form_reads_back(fig10: tuple, tmp_path: Path) -> None:
    _, _, rec = fig10
    back = Recording.load(rec.save(tmp_path / "recording.json.gz"))
    assert len(back.frames) == len(rec.frames)
    assert back.path_index == rec.path_index
    for a, b in zip(rec.frames, back.frames, strict=True):
        assert b.t == pytest.approx(a.t, abs=1e-6)
        assert b.ego[:3] == pytest.approx(a.ego[:3], abs=1e-4)
        assert b.points.shape == a.points.shape
        np.testing.assert_allclose(b.points, a.points, atol=6e-4)
        assert [t.id for t in b.tracks] == [t.id for t in a.tracks]
    assert [p.status for p in back.plans] == [p.status for p in rec.plans]
    for a, b in zip(rec.plans, back.plans, strict=True):
        assert (a.path is None) == (b.path is None)
        if a.tree is not None and b.tree is not None:
            assert len(b.tree) == min(len(a.tree), 1500)
    assert frame_at(back.frames, 1.0) is not None
    assert frame_at(back.frames, 1.0).t == pytest.approx(1.0)  # type: ignore[union-attr]
    assert frame_at(back.frames, -1.0) is None


def test_thin_tree_keeps_the_spread() -> None:
    tree = np.stack([np.column_stack([np.arange(5000.0), np.zeros(5000)]),
                     np.column_stack([np.arange(5000.0) + 1, np.zeros(5000)])], axis=1)
    thin = thin_tree(tree, 100)
    assert thin is not None and len(thin) == 100
    assert thin[0, 0, 0] == 0 and thin[-1, 0, 0] == 4999  # first and last expansion kept
    few = thin_tree(tree[:50], 100)
    assert few is not None and len(few) == 50
