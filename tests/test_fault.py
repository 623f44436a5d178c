"""``sim/fault.py``: a replayed car that drives into the ego from behind is told apart from a
collision the ego causes (the rule, on closed-loop drives and on an edited result)."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from hybrid_planner.geometry import footprint_corners
from hybrid_planner.scenario.io import scenario_from_dict
from hybrid_planner.sim.fault import EGO, REAR_ENDED, FaultParams, collision_fault
from hybrid_planner.sim.loop import simulate

CAR = {"length": 4.0, "width": 1.8, "wheelbase": 2.6, "rear_overhang": 0.9}


def _doc(trajectory: list[list[float]], pose: tuple[float, float, float]) -> dict[str, Any]:
    """A straight 60 m road; the ego starts at x = 20 at 1 m/s (desired 1 m/s); one replayed
    car that does not react."""
    return {
        "version": 1, "name": "fault", "environment": "unstructured",
        "bounds": [0, 0, 60, 20], "duration_s": 4.0, "dt_s": 0.05,
        "ego": {"pose": {"x": 20.0, "y": 10.0, "yaw_deg": 0.0}, "speed": 1.0,
                "desired_speed": 1.0, "path": [[20, 10], [55, 10]], "vehicle": CAR},
        "vehicles": [{"id": "rec", "pose": {"x": pose[0], "y": pose[1], "yaw_deg": pose[2]},
                      "path": [[pose[0], pose[1]], [trajectory[-1][1], trajectory[-1][2]]],
                      "vehicle": CAR, "trajectory": trajectory}],
    }


def _rear_end() -> tuple[Any, Any]:
    # from 12 m behind at 8 m/s, in the ego's lane
    s = scenario_from_dict(_doc([[0.0, 8.0, 10.0, 0.0], [5.0, 48.0, 10.0, 0.0]],
                                (8.0, 10.0, 0.0)), "x")
    return s, simulate(s, seed=0)


def test_a_faster_recorded_follower_rear_ends_the_ego() -> None:
    s, r = _rear_end()
    assert r.collision is not None and r.collision["with"] == "vehicle:rec"
    assert collision_fault(r, s) == REAR_ENDED


def test_a_head_on_contact_is_the_egos() -> None:
    # oncoming in the ego's lane at 6 m/s: contact at the ego's front
    s = scenario_from_dict(_doc([[0.0, 50.0, 10.0, np.pi], [5.0, 20.0, 10.0, np.pi]],
                                (50.0, 10.0, 180.0)), "x")
    r = simulate(s, seed=0)
    assert r.collision is not None and r.collision["with"] == "vehicle:rec"
    assert collision_fault(r, s) == EGO


def test_a_cut_in_and_reversing_are_the_egos() -> None:
    s, r = _rear_end()
    ego = next(a for a in r.agents if a.id == "ego")
    t = float(r.collision["time_s"])
    # the same contact, but one second before the ego was 4 m to the side: it cut in
    cut = ego.states.copy()
    cut[cut[:, 0] <= t - 0.5, 2] += 4.0
    edited = replace(r, agents=tuple(replace(a, states=cut) if a.id == "ego" else a
                                     for a in r.agents))
    assert collision_fault(edited, s) == EGO
    # the same contact while the ego reverses
    back = ego.states.copy()
    back[:, 4] = -0.5
    edited = replace(r, agents=tuple(replace(a, states=back) if a.id == "ego" else a
                                     for a in r.agents))
    assert collision_fault(edited, s) == EGO
    # no collision: no fault
    assert collision_fault(replace(r, collision=None), s) is None


def _arc(s: np.ndarray, radius: float) -> np.ndarray:
    """Rear-axle poses at arc lengths ``s`` of a left circle of ``radius`` from (0, 0, 0)."""
    phi = s / radius
    return np.column_stack([radius * np.sin(phi), radius * (1.0 - np.cos(phi)), phi])


def _edited(r: Any, ego_rows: np.ndarray, other_rows: np.ndarray) -> Any:
    """The drive ``r`` with the two tracks replaced and the collision at their first contact
    (found with shapely)."""
    from shapely.geometry import Polygon

    ego, other = r.agents[0], r.agents[1]
    g = CAR
    t_hit = None
    for e, o in zip(ego_rows, other_rows, strict=True):
        pe = Polygon(footprint_corners(e[1], e[2], e[3], g["length"], g["width"],
                                       g["rear_overhang"]))
        po = Polygon(footprint_corners(o[1], o[2], o[3], g["length"], g["width"],
                                       g["rear_overhang"]))
        if pe.intersects(po):
            t_hit = float(e[0])
            break
    assert t_hit is not None
    keep = ego_rows[:, 0] <= t_hit + 1e-9
    return replace(r, agents=(replace(ego, states=ego_rows[keep]),
                              replace(other, states=other_rows[keep])),
                   collision={"time_s": t_hit, "with": "vehicle:rec"})


def test_a_follower_on_the_egos_track_in_a_tight_turn_rear_ends_it() -> None:
    """Regression (DEU_Flensburg): in a tight turn the ego is further round than the car
    behind it, so the two head 30-40 deg apart at the contact; the car drives along the ego's
    own track and hits its rear: rear-ended, not the ego's."""
    s, r = _rear_end()
    t = np.arange(0.0, 4.0, 0.05)
    ego_pose = _arc(12.0 + 2.0 * t, 6.0)
    car_pose = _arc(6.0 * t, 6.0)
    ego_rows = np.column_stack([t, ego_pose, np.full_like(t, 2.0)])
    car_rows = np.column_stack([t, car_pose, np.full_like(t, 6.0)])
    edited = _edited(r, ego_rows, car_rows)
    t_hit = float(edited.collision["time_s"])
    k = round(t_hit / 0.05)
    assert math.degrees(ego_rows[k, 3] - car_rows[k, 3]) > 30.0  # beyond the same-heading rule
    assert collision_fault(edited, s) == REAR_ENDED
    # without the track rule (the rule before): the ego's
    assert collision_fault(edited, s, FaultParams(track_s=0.0)) == EGO
