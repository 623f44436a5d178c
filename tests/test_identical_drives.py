"""A sample of benchmarks/identical_results.py as a test: a closed-loop drive with the
compiled per-step kernels equals the same drive with their numpy originals patched in (the
footprint tests of the danger check, the vehicle contacts of the ground truth, the path
projection, its many-point projection and first contact, the LiDAR's ray cast, the
traffic's detour corridors, ORCA half-planes and preferred velocities, the road filter of
the returns), field by field, state by state, frame by frame."""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import hybrid_planner as hp
from hybrid_planner.control import path as control_path
from hybrid_planner.planning import PlannerParams
from hybrid_planner.sensing import _kernels as lidar_kernels
from hybrid_planner.sim import danger, world
from hybrid_planner.sim.loop import SimParams, TimingParams
from hybrid_planner.sim.result import WALL_CLOCK_FIELDS
from hybrid_planner.traffic import TrafficModel
from hybrid_planner.traffic import _kernels as traffic_kernels
from hybrid_planner.traffic import agents as traffic_agents

from .test_lidar import cast_rays_reference
from .test_project_kernel import (
    first_contact_reference,
    project_points_reference,
    window_reference,
)
from .test_traffic import (
    _corridor_reference,
    agent_halfplanes_reference,
    preferred_many_reference,
)

ROOT = Path(__file__).resolve().parents[1]


def _matrix(poses: np.ndarray, points: np.ndarray, lo: float, hi: float, hw: float
            ) -> np.ndarray:
    """danger._inside's (poses, points) matrix with the kernels' box bounds."""
    c = np.cos(poses[:, 2])[:, None]
    s = np.sin(poses[:, 2])[:, None]
    dx = points[None, :, 0] - poses[:, 0:1]
    dy = points[None, :, 1] - poses[:, 1:2]
    u = c * dx + s * dy
    v = -s * dx + c * dy
    return np.asarray((u >= lo) & (u <= hi) & (np.abs(v) <= hw))


def _any_pose(poses: np.ndarray, c: np.ndarray, s: np.ndarray, points: np.ndarray,
              lo: float, hi: float, hw: float) -> np.ndarray:
    return np.asarray(_matrix(poses, points, lo, hi, hw).any(axis=0))


def _first_pose(poses: np.ndarray, c: np.ndarray, s: np.ndarray, points: np.ndarray,
                lo: float, hi: float, hw: float) -> int:
    rows = np.flatnonzero(_matrix(poses, points, lo, hi, hw).any(axis=1))
    return int(rows[0]) if len(rows) else -1


def _contacts(fp: np.ndarray, verts: np.ndarray, starts: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    others = [verts[a:b] for a, b in itertools.pairwise(starts)]
    return world.vehicle_contacts_reference(fp, others)


def _cast(ox: float, oy: float, start: float, step: float, n: int, seg: np.ndarray,
          r_max: float) -> np.ndarray:
    return cast_rays_reference(np.array([ox, oy]), start, step, n, seg, r_max)


def _road_filter(points: np.ndarray, segs: np.ndarray, reach: float) -> np.ndarray:
    from hybrid_planner.geometry import points_min_distance

    return np.asarray(points_min_distance(points, segs) <= reach)


def _halfplanes(self: TrafficModel, *args: Any) -> Any:
    return agent_halfplanes_reference(self.params, *args)


def _numpy_kernels(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(danger._kernels, "inside_any_pose", _any_pose)
    monkeypatch.setattr(danger._kernels, "first_pose_holding", _first_pose)
    monkeypatch.setattr(world._kernels, "footprint_contacts", _contacts)
    monkeypatch.setattr(control_path, "project_window", window_reference)
    monkeypatch.setattr(control_path, "project_points_window", project_points_reference)
    monkeypatch.setattr(control_path, "first_contact_window", first_contact_reference)
    monkeypatch.setattr(lidar_kernels, "cast_rays_kernel", _cast)
    monkeypatch.setattr(traffic_kernels, "corridor_distances", _corridor_reference)
    monkeypatch.setattr(TrafficModel, "_agent_halfplanes", _halfplanes)
    monkeypatch.setattr(world._kernels, "within_of_segments", _road_filter)
    monkeypatch.setattr(traffic_agents, "_preferred_many", preferred_many_reference)


def _fingerprint(scenario: hp.Scenario) -> tuple[dict[str, Any], list[np.ndarray]]:
    r = hp.simulate(scenario, seed=1,
                    params=SimParams(timing=TimingParams(plan_time_limit_s=3600.0)),
                    planner_params=PlannerParams.from_overrides(
                        scenario.planner_overrides).replace(time_limit_s=3600.0))
    d = r.to_dict()
    for k in WALL_CLOCK_FIELDS:
        d.pop(k)
    d["plans"] = [(p.t, p.reason, p.status, p.expanded_nodes, p.start, p.goal, p.margin_m)
                  for p in r.plans]
    arrays = [np.asarray(fr.scan_points) for fr in r.frames] + list(r.paths)
    return d, arrays


@pytest.mark.parametrize("name", ["suite/crossing.yaml", "suite/lane_obstacle.yaml"])
def test_compiled_kernels_drive_as_the_numpy_originals(name: str,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    scenario = hp.load_scenario(ROOT / "examples" / name)
    fast, fast_arrays = _fingerprint(scenario)
    with monkeypatch.context() as m:
        _numpy_kernels(m)
        slow, slow_arrays = _fingerprint(scenario)
    assert fast == slow
    assert len(fast_arrays) == len(slow_arrays)
    for a, b in zip(fast_arrays, slow_arrays, strict=True):
        np.testing.assert_array_equal(a, b)
