"""The ground truth that judges every run: contacts and clearances against shapely."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from shapely.geometry import LineString, Polygon

from hybrid_planner.geometry import rectangle_corners
from hybrid_planner.scenario import loads_scenario
from hybrid_planner.sim.world import World
from hybrid_planner.vehicle import VehicleGeometry

SCENE = """
version: 1
environment: semistructured
bounds: [0, 0, 30, 20]
ego: {pose: {x: 2, y: 9, yaw_deg: 0}, path: [[2, 9], [25, 9]]}
static_obstacles:
  - {type: box, x: 12, y: 9, length: 2, width: 1.2, yaw_deg: 10}
  - {type: polygon, points: [[20, 3], [24, 3], [22, 6]]}
road: {lane_width: 2.0, boundaries: [[[0, 8], [30, 8]], [[0, 12], [30, 12]]]}
"""
GEOM = VehicleGeometry()


@pytest.fixture(scope="module")
def world() -> World:
    return World(loads_scenario(SCENE))


def test_free_pose_has_the_exact_clearance(world: World) -> None:
    fp = GEOM.corners(2.0, 10.0, 0.0)
    c = world.contact(fp, [])
    assert c.with_ is None
    shapes = [Polygon(rectangle_corners(12, 9, 2, 1.2, math.radians(10))),
              Polygon([[20, 3], [24, 3], [22, 6]]),
              LineString([[0, 8], [30, 8]]), LineString([[0, 12], [30, 12]])]
    expect = min(Polygon(fp).distance(s) for s in shapes)
    assert c.clearance_m == pytest.approx(expect, abs=1e-9)


@pytest.mark.parametrize(("pose", "label"), [
    ((10.0, 9.0, 0.0), "static:0"),  # nose into the box
    ((19.0, 3.5, 0.0), "static:1"),  # into the triangle
    ((5.0, 11.5, 0.0), "road"),  # across the upper boundary
    ((28.5, 15.0, 0.0), "bounds"),  # past the world's right edge, nothing else near
])
def test_each_kind_of_contact_is_named(world: World, pose: tuple[float, float, float],
                                       label: str) -> None:
    c = world.contact(GEOM.corners(*pose), [])
    assert c.with_ == label
    if label != "bounds":
        assert c.clearance_m == 0.0


def test_vehicle_contact_and_obstacle_inside_footprint(world: World) -> None:
    other = GEOM.corners(4.0, 15.0, 0.5)
    assert world.contact(GEOM.corners(3.0, 15.0, 0.0), [("vehicle:a", other)]).with_ \
        == "vehicle:a"
    # a tiny obstacle wholly inside the footprint touches no edge but is a contact
    tiny = World(loads_scenario(SCENE.replace(
        "  - {type: polygon, points: [[20, 3], [24, 3], [22, 6]]}",
        "  - {type: box, x: 5, y: 15, length: 0.2, width: 0.2}")))
    assert tiny.contact(GEOM.corners(4.0, 15.0, 0.0), []).with_ == "static:1"


@given(st.floats(1.0, 26.0), st.floats(13.0, 18.0), st.floats(-math.pi, math.pi),
       st.floats(1.0, 26.0), st.floats(13.0, 18.0), st.floats(-math.pi, math.pi))
def test_vehicle_clearance_matches_shapely(x: float, y: float, yaw: float, ox: float, oy: float,
                                           oyaw: float) -> None:
    world = World(loads_scenario(SCENE))
    fp = GEOM.corners(x, y, yaw)
    other = GEOM.corners(ox, oy, oyaw)
    c = world.contact(fp, [("vehicle:b", other)])
    shapes = [Polygon(other), LineString([[0, 12], [30, 12]]), LineString([[0, 8], [30, 8]]),
              Polygon(rectangle_corners(12, 9, 2, 1.2, math.radians(10))),
              Polygon([[20, 3], [24, 3], [22, 6]])]
    d = [Polygon(fp).distance(s) for s in shapes]
    if min(d) > 1e-9:
        assert c.clearance_m == pytest.approx(min(d), abs=1e-7)
        x0, y0, x1, y1 = world.bounds
        inside = fp[:, 0].min() >= x0 and fp[:, 0].max() <= x1 and fp[:, 1].min() >= y0 \
            and fp[:, 1].max() <= y1
        assert c.with_ == (None if inside else "bounds")
    else:
        assert c.with_ is not None and c.with_ != "bounds"
        assert c.clearance_m == 0.0
    assert np.isfinite(c.clearance_m)


WINDING = """
version: 1
environment: semistructured
bounds: [0, 0, 30, 30]
ego: {pose: {x: 2, y: 2, yaw_deg: 0}, path: [[2, 2], [25, 2]]}
static_obstacles:
  - {type: box, x: 12, y: 14, length: 2, width: 1.2, yaw_deg: 10}
  - {type: polygon, points: [[3, 3], [27, 3], [27, 27], [3, 27]]}
  - {type: box, x: 15, y: 15, length: 0.4, width: 0.4, yaw_deg: 0}
road: {lane_width: 2.0, boundaries: [[[0, 1], [29, 1], [29, 29], [1, 29], [1, 5]]]}
"""


@pytest.mark.parametrize("scene", [SCENE, WINDING], ids=["straight_road", "winding_road"])
def test_the_clearance_cap_changes_neither_contact_nor_kept_clearance(scene: str) -> None:
    """With a cap, the label and min(cap, clearance) equal the full check's, for poses near,
    touching, inside (a footprint wholly inside an obstacle, an obstacle wholly inside the
    footprint) and far from the static world, beside a winding road whose box holds
    everything; and the cap does skip the exact query where it may."""
    world = World(loads_scenario(scene))
    rng = np.random.default_rng(9)
    skipped = 0
    for _ in range(400):
        x, y = rng.uniform(-1.0, 31.0, 2)
        fp = GEOM.corners(float(x), float(y), float(rng.uniform(-math.pi, math.pi)))
        full = world.contact(fp, [])
        for cap in (0.0, 0.05, 0.3, 1.0, full.clearance_m, math.inf):
            capped = world.contact(fp, [], clearance_cap_m=cap)
            assert capped.with_ == full.with_
            assert min(cap, capped.clearance_m) == min(cap, full.clearance_m)
            skipped += capped.clearance_m != full.clearance_m
    assert skipped > 0
    if scene is WINDING:  # over the small box, inside the big polygon: a contact
        inside = world.contact(GEOM.corners(14.0, 15.0, 0.0), [], clearance_cap_m=0.0)
        assert inside.with_ == "static:1"
