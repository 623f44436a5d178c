"""The planner's set-up (issue 15 item 3): the distance field (whole grid or lazy tiles), the
lazily settled holonomic heuristic and the car-centre passage test, each against an
independent reference (scipy / shapely), and plans that do not depend on which field mode
ran."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from shapely import contains_xy
from shapely.geometry import Polygon

import hybrid_planner as hp
from hybrid_planner.geometry import Pose, polygon_edges, polyline_segments
from hybrid_planner.planning import PlannerParams, PlanningProblem, plan_path, warm_up
from hybrid_planner.planning.api import params_for, problem_from_scenario
from hybrid_planner.planning.collision import (
    DistanceField,
    FootprintChecker,
    cached_field,
    clear_field_cache,
)
from hybrid_planner.planning.heuristic import HolonomicHeuristic, centre_passage

from ._paths import data_files

PEER = data_files("peer", "[bcd]_*.yaml", at_least=3)


@pytest.fixture(autouse=True, scope="module")
def _warm_kernels() -> None:
    warm_up()


def reference_occupancy(problem: PlanningProblem, res: float, pad: int = 3) -> np.ndarray:
    """The occupancy grid as documented, built independently: cells whose centre lies outside
    the bounds or inside a polygon (shapely), cells an edge or boundary crosses (sampled every
    quarter cell), cells holding a point."""
    x0, y0, x1, y1 = problem.bounds
    nx = math.ceil((x1 - x0) / res) + 2 * pad
    ny = math.ceil((y1 - y0) / res) + 2 * pad
    ox, oy = x0 - pad * res, y0 - pad * res
    cx = ox + (np.arange(nx) + 0.5) * res
    cy = oy + (np.arange(ny) + 0.5) * res
    gx, gy = np.meshgrid(cx, cy)
    occ = (gx < x0) | (gx > x1) | (gy < y0) | (gy > y1)
    segs = [polyline_segments(b) for b in problem.boundaries]
    for p in problem.obstacles:
        occ |= contains_xy(Polygon(p), gx, gy)
        segs.append(polygon_edges(p))
    for seg in segs:
        for (ax, ay), (bx, by) in seg:
            n = max(2, math.ceil(math.hypot(bx - ax, by - ay) / (0.25 * res)) + 1)
            t = np.arange(n) / (n - 1)
            c = np.clip(np.floor((ax + t * (bx - ax) - ox) / res).astype(int), 0, nx - 1)
            r = np.clip(np.floor((ay + t * (by - ay) - oy) / res).astype(int), 0, ny - 1)
            occ[r, c] = True
    if problem.points is not None:
        for px, py in problem.points:
            occ[min(max(math.floor((py - oy) / res), 0), ny - 1),
                min(max(math.floor((px - ox) / res), 0), nx - 1)] = True
    return occ


def box(cx: float, cy: float, w: float, h: float, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    pts = np.array([[-w, -h], [w, -h], [w, h], [-w, h]]) * 0.5
    return pts @ np.array([[c, s], [-s, c]]) + [cx, cy]


@st.composite
def layouts(draw: st.DrawFn) -> PlanningProblem:
    w = draw(st.floats(4.0, 14.0))
    h = draw(st.floats(4.0, 14.0))
    coord = st.tuples(st.floats(-1.0, w + 1.0), st.floats(-1.0, h + 1.0))
    boxes = tuple(box(*draw(coord), draw(st.floats(0.05, 3.0)), draw(st.floats(0.05, 3.0)),
                      draw(st.floats(-math.pi, math.pi)))
                  for _ in range(draw(st.integers(0, 4))))
    lines = tuple(np.array(draw(st.lists(coord, min_size=2, max_size=4)))
                  for _ in range(draw(st.integers(0, 2))))
    pts = draw(st.lists(coord, max_size=6))
    return PlanningProblem(start=Pose(1.0, 1.0, 0.0), goal=Pose(w - 1.0, h - 1.0, 0.0),
                           bounds=(0.0, 0.0, w, h), obstacles=boxes, boundaries=lines,
                           points=np.array(pts) if pts else None)


@settings(max_examples=40, deadline=None)
@given(layouts(), st.sampled_from([0.1, 0.25]))
def test_whole_grid_field_is_the_exact_edt_of_the_documented_grid(
        problem: PlanningProblem, res: float) -> None:
    occ = reference_occupancy(problem, res)
    expect = ndimage.distance_transform_edt(~occ) * res
    field = DistanceField(problem, res, eager=True)
    assert field.tiles_computed == field.tiles_total
    np.testing.assert_array_equal(field.distance, expect)


@settings(max_examples=40, deadline=None)
@given(layouts(), st.sampled_from([0.1, 0.25]), st.floats(0.3, 3.0), st.randoms())
def test_lazy_tiles_equal_the_whole_grid_below_their_cap(
        problem: PlanningProblem, res: float, reach: float, rnd: object) -> None:
    whole = DistanceField(problem, res, eager=True)
    lazy = DistanceField(problem, res, reach_m=reach, eager=False)
    assert lazy.cap >= reach and lazy.tiles_computed == 0
    # Looked up point by point in random order, tiles computed as they are first needed.
    x0, y0, x1, y1 = problem.bounds
    rng = np.random.default_rng(abs(hash(rnd)) % 2**32)
    pts = rng.uniform([x0 - 1, y0 - 1], [x1 + 1, y1 + 1], size=(200, 2))
    got = np.array([lazy.at(p[None, :])[0] for p in pts])
    assert 0 < lazy.tiles_computed <= lazy.tiles_total
    np.testing.assert_array_equal(got, np.minimum(whole.at(pts), lazy.cap))
    np.testing.assert_array_equal(lazy.distance, np.minimum(whole.distance, lazy.cap))
    # Further out through one window over the points (the smoother's Voronoi field).
    near = pts[:50] * 0.3 + 0.35 * np.array([x0 + x1, y0 + y1])
    further = lazy.at_within(near, reach + 1.0)
    cap = (math.ceil((reach + 1.0) / res) + 1) * res
    np.testing.assert_array_equal(further, np.minimum(whole.at(near), cap))


def reference_holonomic(problem: PlanningProblem, field: DistanceField, cell: float,
                        margin: float) -> np.ndarray:
    """All cells' shortest 8-connected distances from the goal cell (scipy's Dijkstra) over
    the cells the docs call free."""
    x0, y0, x1, y1 = problem.bounds
    nx, ny = max(1, math.ceil((x1 - x0) / cell)), max(1, math.ceil((y1 - y0) / cell))
    gx, gy = np.meshgrid(x0 + (np.arange(nx) + 0.5) * cell, y0 + (np.arange(ny) + 0.5) * cell)
    v = problem.vehicle
    inner = min(0.5 * v.width, v.rear_overhang, v.length - v.rear_overhang) + margin
    free = field.at(np.stack([gx, gy], axis=-1)) >= inner - cell * math.sqrt(0.5) \
        - 2 * field.resolution
    g = (min(ny - 1, int((problem.goal.y - y0) / cell)),
         min(nx - 1, int((problem.goal.x - x0) / cell)))
    free[g] = True
    rows, cols, w = [], [], []
    idx = np.arange(nx * ny).reshape(ny, nx)
    for dr, dc in [(0, 1), (1, 0), (1, 1), (1, -1)]:
        a = idx[max(0, -dr):ny - max(0, dr), max(0, -dc):nx - max(0, dc)]
        b = idx[max(0, dr):ny + min(0, dr) or None, max(0, dc):nx + min(0, dc) or None]
        ok = free.ravel()[a] & free.ravel()[b]
        rows += [a[ok]]
        cols += [b[ok]]
        w += [np.full(ok.sum(), cell * (math.sqrt(2) if dr and dc else 1.0))]
    graph = coo_matrix((np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))),
                       shape=(nx * ny, nx * ny))
    return np.asarray(dijkstra(graph, directed=False, indices=g[0] * nx + g[1])).reshape(ny, nx)


@settings(max_examples=40, deadline=None)
@given(layouts(), st.booleans())
def test_lazy_holonomic_heuristic_equals_a_full_dijkstra(problem: PlanningProblem,
                                                         eager: bool) -> None:
    field = DistanceField(problem, 0.1, reach_m=2.0, eager=eager)
    expect = reference_holonomic(problem, field, 0.5, 0.2)
    h = HolonomicHeuristic(problem, field, 0.5, 0.2)
    # Queried in a scattered order, each resuming the reverse search as far as it needs.
    x0, y0, _, _ = problem.bounds
    order = np.random.default_rng(1).permutation(expect.size)
    got = np.empty(expect.size)
    for i in order:
        r, c = divmod(int(i), expect.shape[1])
        got[i] = h(x0 + (c + 0.5) * 0.5, y0 + (r + 0.5) * 0.5)
    got = got.reshape(expect.shape)
    np.testing.assert_array_equal(np.isinf(got), np.isinf(expect))
    finite = np.isfinite(expect)
    np.testing.assert_allclose(got[finite], expect[finite], rtol=0, atol=1e-9)
    assert h(x0 - 1.0, y0) == math.inf  # off the grid


@settings(max_examples=40, deadline=None)
@given(layouts(), st.booleans(), st.floats(0.0, 1.0))
def test_passage_flood_agrees_with_connected_components(problem: PlanningProblem,
                                                        eager: bool, tol: float) -> None:
    field = DistanceField(problem, 0.1, reach_m=2.5, eager=eager)
    whole = DistanceField(problem, 0.1, eager=True).distance
    v = problem.vehicle
    radius = 0.5 * min(v.length, v.width) + 0.2
    shift = 0.5 * v.length - v.rear_overhang
    ends = np.array([[p.x + shift * math.cos(p.yaw), p.y + shift * math.sin(p.yaw)]
                     for p in (problem.start, problem.goal)])
    row, col = field.cell_of(ends)
    expect = "open"
    for thr, verdict in ((radius - math.sqrt(2) * 0.1, "no"), (radius + 0.5 * tol, "narrow")):
        labels, _ = ndimage.label(whole >= thr, structure=np.ones((3, 3), dtype=bool))
        a, b = labels[row[0], col[0]], labels[row[1], col[1]]
        if a == 0 or a != b:
            expect = verdict
            break
    assert centre_passage(problem, field, 0.2, tol) == expect


@settings(max_examples=60, deadline=None)
@given(layouts(), st.floats(0.0, 1.5), st.randoms())
def test_flood_connects_exactly_the_labelled_components(problem: PlanningProblem,
                                                        threshold: float, rnd: object) -> None:
    """``_field.connected`` (the bucket-queue flood) between random pairs of cells, lazy and
    whole fields, against scipy's 8-connected labelling of the cells at the threshold."""
    from hybrid_planner.planning import _field

    whole = DistanceField(problem, 0.1, eager=True)
    lazy = DistanceField(problem, 0.1, reach_m=2.0, eager=False)
    dense = whole.distance
    labels, _ = ndimage.label(dense >= threshold, structure=np.ones((3, 3), dtype=bool))
    rng = np.random.default_rng(abs(hash(rnd)) % 2**32)
    ny, nx = dense.shape
    for r0, c0, r1, c1 in rng.integers(0, [ny, nx, ny, nx], size=(12, 4)):
        a, b = labels[r0, c0], labels[r1, c1]
        expect = bool(a != 0 and a == b)
        assert _field.connected(whole.fld, threshold, r0, c0, r1, c1) is expect
        if threshold <= lazy.reach:  # the lazy field is exact up to its reach
            assert _field.connected(lazy.fld, threshold, r0, c0, r1, c1) is expect


def _same(a: hp.PlanResult, b: hp.PlanResult) -> None:
    assert a.status is b.status and a.expanded_nodes == b.expanded_nodes
    assert a.reason is b.reason
    if a.found:
        np.testing.assert_array_equal(a.path, b.path)
        np.testing.assert_array_equal(a.raw_path, b.raw_path)


@pytest.mark.parametrize("path", PEER, ids=lambda p: p.stem)
def test_plans_do_not_depend_on_the_field_mode(path: object,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    sc = hp.load_scenario(path)
    problem = problem_from_scenario(sc)
    runs = [params_for(sc), params_for(sc, reverse=True)]
    whole = [plan_path(problem, params) for params in runs]
    assert all(r.found for r in whole)
    monkeypatch.setattr(DistanceField, "EAGER_CELLS", 0)  # every field in lazy tiles
    clear_field_cache()  # else the whole-grid field of the same obstacles is reused
    for params, expect in zip(runs, whole, strict=True):
        _same(expect, plan_path(problem, params))


def scattered_world(side: float, seed: int = 0) -> PlanningProblem:
    """A square world with one 2 m box per 100 m^2 (none within 5 m of start or goal) and
    the route across it (the scaling case of benchmarks/planner.py)."""
    rng = np.random.default_rng(seed)
    start, goal = Pose(2.0, side / 2, 0.0), Pose(side - 4.0, side / 2, 0.0)
    boxes: list[np.ndarray] = []
    while len(boxes) < round(side * side / 100.0):
        cx, cy = rng.uniform(1.0, side - 1.0, 2)
        if min(math.hypot(cx - p.x, cy - p.y) for p in (start, goal)) >= 5.0:
            boxes.append(box(cx, cy, 2.0, 2.0, 0.0))
    return PlanningProblem(start=start, goal=goal, bounds=(0.0, 0.0, side, side),
                           obstacles=tuple(boxes))


def test_a_large_world_computes_only_the_tiles_the_search_needs(
        monkeypatch: pytest.MonkeyPatch) -> None:
    problem = scattered_world(100.0)
    params = PlannerParams(time_limit_s=600.0)
    clear_field_cache()
    field = DistanceField(problem, 0.1, reach_m=1.6)
    assert not field.eager and field.tiles_computed == 0
    assert field.at(np.array([[50.0, 50.0]]))[0] >= 0.0
    assert field.tiles_computed == 1
    lazy = plan_path(problem, params)
    assert lazy.found and lazy.consistent
    monkeypatch.setattr(DistanceField, "EAGER_CELLS", 10**9)  # one whole-grid transform
    clear_field_cache()
    _same(lazy, plan_path(problem, params))


def test_the_field_is_reused_while_the_obstacles_stay_and_replaced_when_they_change() -> None:
    clear_field_cache()
    problem = scattered_world(60.0, seed=3)  # lazy tiles: the cache keeps computed tiles
    params = PlannerParams(time_limit_s=600.0)
    fresh = plan_path(problem, params)
    assert fresh.found
    again = plan_path(problem, params)  # the same obstacle set: the cached field
    _same(fresh, again)
    checker = FootprintChecker(problem, 0.2, 0.1, 4)
    assert checker.field is cached_field(problem, 0.1, checker.field.reach)
    assert checker.field.tiles_computed > 0  # tiles of the earlier plans, kept
    # Another margin (the closed loop's ladder) or another goal: the same field.
    assert FootprintChecker(problem, 0.1, 0.1, 4).field is checker.field
    moved = dataclasses.replace(problem, goal=Pose(40.0, 20.0, 0.5))
    assert FootprintChecker(moved, 0.2, 0.1, 4).field is checker.field
    # One box moved by 1 cm: a new field, and the plan equals one without any cache.
    boxes = list(problem.obstacles)
    boxes[0] = boxes[0] + np.array([0.01, 0.0])
    changed = dataclasses.replace(problem, obstacles=tuple(boxes))
    assert FootprintChecker(changed, 0.2, 0.1, 4).field is not checker.field
    cached = plan_path(changed, params)
    clear_field_cache()
    _same(cached, plan_path(changed, params))
    # Equal values, whichever plan computed a tile first.
    pts = np.random.default_rng(0).uniform(0.0, 60.0, size=(500, 2))
    clear_field_cache()
    np.testing.assert_array_equal(checker.field.at(pts),
                                  DistanceField(problem, 0.1, reach_m=checker.field.reach,
                                                eager=False).at(pts))
