"""Interactive CommonRoad scenarios (DEU_Dresden-49_2_I-1: a traffic simulation moves the
vehicles, the file holds only their initial states): a vehicle with a speed drives on along
its lane (``convert.commonroad._drive_on``), stops behind what stands in its way, and the
scene's replay is reactive. Checked with shapely footprints and finite differences of the
written trajectories, not with the converter's own tests."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("commonroad")
pytest.importorskip("commonroad_route_planner")

from shapely.geometry import Point, Polygon
from shapely.ops import unary_union

import hybrid_planner.convert.commonroad as conv
from hybrid_planner.sim.loop import simulate
from hybrid_planner.vehicle import VehicleGeometry

from ._paths import ROOT
from .test_commonroad_closed_loop import recheck

DRESDEN = ROOT / "benchmarks" / "data" / "commonroad" / "DEU_Dresden-49_2_I-1.cr.xml"
G = VehicleGeometry(length=4.5, width=1.8, wheelbase=2.7, rear_overhang=0.9)


def _two_lanelets() -> conv._Lanes:
    """Lanelet 1 from x = 0 to 50 along y = 0 (3.5 m wide), then lanelet 2 to x = 150."""
    def lane(x0: float, x1: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x = np.linspace(x0, x1, 11)
        return (np.column_stack([x, np.zeros_like(x)]), np.column_stack([x, np.full_like(x, 1.75)]),
                np.column_stack([x, np.full_like(x, -1.75)]))
    (c1, l1, r1), (c2, l2, r2) = lane(0.0, 50.0), lane(50.0, 150.0)
    poly = {i: Polygon(np.vstack([le, ri[::-1]])) for i, le, ri in ((1, l1, r1), (2, l2, r2))}
    return conv._Lanes((1, 2), {1: c1, 2: c2}, {1: l1, 2: l2}, {1: r1, 2: r2}, {1: (2,), 2: ()},
                  {1: True, 2: True}, {1: True, 2: True}, poly)


def _init(x: float, y: float, yaw: float, v: float) -> SimpleNamespace:
    return SimpleNamespace(position=np.array([x, y]), orientation=yaw, velocity=v, time_step=0)


def _rear(st: SimpleNamespace) -> tuple[float, float, float]:
    c = G.center_offset
    x, y = st.position
    return x - c * math.cos(st.orientation), y - c * math.sin(st.orientation), st.orientation


def test_a_vehicle_drives_on_along_its_lane_and_its_successor() -> None:
    lanes = _two_lanelets()
    states = conv._drive_on(lanes, _init(10.0, 0.4, 0.0, 8.0), G, [], 0, 0.1, 10.0, 0.5)
    assert len(states) == 100  # every step up to 10 s
    xy = np.array([s.position for s in states])
    assert xy[-1, 0] == pytest.approx(10.0 + 80.0, abs=1e-6)  # 8 m/s for 10 s, into lanelet 2
    assert np.allclose(xy[:, 1], 0.4)  # its offset from the centreline kept: no jump
    assert np.allclose(np.hypot(*np.diff(xy, axis=0).T) / 0.1, 8.0)
    assert all(s.orientation == pytest.approx(0.0) for s in states)
    # slower than the threshold, against its lane, or off the lanelets: it does not drive on
    assert conv._drive_on(lanes, _init(10.0, 0.0, 0.0, 0.3), G, [], 0, 0.1, 10.0, 0.5) == []
    assert conv._drive_on(lanes, _init(10.0, 0.0, math.pi, 8.0), G, [], 0, 0.1, 10.0, 0.5) == []
    assert conv._drive_on(lanes, _init(10.0, 9.0, 0.0, 8.0), G, [], 0, 0.1, 10.0, 0.5) == []
    # at the end of the network it leaves
    assert len(conv._drive_on(lanes, _init(140.0, 0.0, 0.0, 8.0), G, [], 0, 0.1, 10.0, 0.5)) < 20


def test_it_stops_behind_what_stands_in_its_way() -> None:
    lanes = _two_lanelets()
    parked = Polygon([(60.0, -0.9), (64.5, -0.9), (64.5, 0.9), (60.0, 0.9)])  # on its lane
    states = conv._drive_on(lanes, _init(10.0, 0.0, 0.0, 8.0), G, [parked], 0, 0.1, 20.0, 0.5)
    fps = [Polygon(G.corners(*_rear(s))) for s in states]
    assert not any(fp.intersects(parked) for fp in fps)
    assert 1.5 <= fps[-1].distance(parked) <= 2.5  # stands about 2 m behind it
    v = np.hypot(*np.diff(np.array([s.position for s in states]), axis=0).T) / 0.1
    assert v[:20].min() == pytest.approx(8.0)  # at its speed, then braking
    assert v[-5:].max() < 1e-9 and np.diff(v).min() > -1.5 * 0.1 - 1e-6  # at 1.5 m/s^2
    # what stands beside its lane does not stop it
    beside = Polygon([(60.0, 3.0), (64.5, 3.0), (64.5, 4.8), (60.0, 4.8)])
    assert len(conv._drive_on(lanes, _init(10.0, 0.0, 0.0, 8.0), G, [beside], 0, 0.1, 10.0, 0.5)) \
        == 100


def test_dresden_drives_on_reactive_and_reaches_its_goal_region() -> None:
    """Regression: the 18 moving vehicles of DEU_Dresden (only initial states) were static
    boxes, a street of parked cars the ego had to pass through the other lane; it timed out
    (its goal window 14.9-15.0 s). Driving on along their lanes (reactive replay): the ego
    follows the car ahead and reaches its goal region in the window, no contact."""
    cr, _ = conv.read_commonroad(DRESDEN)
    assert all(getattr(getattr(ob, "prediction", None), "trajectory", None) is None
               for ob in cr.dynamic_obstacles)  # an interactive scenario
    imp = conv.convert_commonroad(DRESDEN)
    s = imp.scenario
    assert s.replay == "reactive"
    assert any("drive on along their lanes" in n and "reactive" in n for n in imp.notes)
    area = unary_union([Polygon(np.vstack([lt.left_vertices, lt.right_vertices[::-1]]))
                        .buffer(0) for lt in cr.lanelet_network.lanelets]).buffer(0.05)
    init = {f"cr{int(ob.obstacle_id)}": ob.initial_state for ob in cr.dynamic_obstacles}
    assert len(s.vehicles) >= 8
    for v in s.vehicles:
        tr = np.asarray(v.trajectory)
        speed = np.hypot(*np.diff(tr[:, 1:3], axis=0).T) / np.diff(tr[:, 0])
        # at its initial speed along the centreline (its offset from it kept: a little faster
        # on the outside of a bend), never more
        assert speed.max() <= 1.05 * float(init[v.id].velocity)
        # its centre stays on the lanelets
        c = v.vehicle.center_offset
        assert all(area.contains(Point(x + c * math.cos(h), y + c * math.sin(h)))
                   for _, x, y, h in tr)
    # off: parked as before, and recorded
    off = conv.convert_commonroad(DRESDEN, None, conv.CommonRoadParams(drive_on=False)).scenario
    assert off.replay == "recorded" and len(off.vehicles) == 0
    r = simulate(s, seed=0)
    assert r.outcome == "reached_goal" and 14.9 - 1e-6 <= r.sim_time_s <= 15.0 + 1e-6
    assert recheck(s, r) > 0.0


def test_convert_writes_reactive_for_an_interactive_file_unless_told(tmp_path: Path) -> None:
    from hybrid_planner.cli import main
    from hybrid_planner.scenario import load_scenario

    out = tmp_path / "d.yaml"
    assert main(["convert", "commonroad", str(DRESDEN), "--out", str(out)]) == 0
    assert load_scenario(out).replay == "reactive" and "replay: reactive" in out.read_text()
    assert main(["convert", "commonroad", str(DRESDEN), "--out", str(out), "--replay",
                 "recorded"]) == 0
    back = load_scenario(out)
    assert back.replay == "recorded" and len(back.vehicles) >= 8  # still driving on
