"""The distance field's set-up kernels (``_field.py``) against independent references: the
squared Euclidean transform against scipy's on random grids (straight and into the tiles),
the compiled geometry packing against numpy's stacking of the same geometry, and the
checker's configuration vector entry by entry."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy import ndimage

from hybrid_planner.geometry import Pose, polygon_edges, polyline_segments
from hybrid_planner.planning import PlanningProblem, _field, _kernels
from hybrid_planner.planning.collision import DistanceField, FootprintChecker, clear_field_cache

from .test_setup_fields import layouts


def _grids(max_side: int) -> st.SearchStrategy[np.ndarray]:
    """Boolean grids of 1..max_side x 1..max_side cells, sparse to dense, empty and full."""
    shape = st.tuples(st.integers(1, max_side), st.integers(1, max_side))
    return shape.flatmap(lambda s: st.one_of(
        arrays(np.bool_, s),
        st.builds(lambda seed, p: np.random.default_rng(seed).random(s) < p,
                  st.integers(0, 2**32 - 1), st.sampled_from([0.0, 0.002, 0.02, 0.1, 0.5]))))


@settings(max_examples=300, deadline=None)
@given(_grids(70))
@example(np.ones((3, 4), dtype=bool))
@example(np.eye(5, dtype=bool))
def test_squared_edt_equals_scipys_on_random_grids(occ: np.ndarray) -> None:
    full_rows = occ.copy()
    full_rows[::3] = True  # rows wholly occupied (the rim, a boundary along a row)
    for grid in (occ, full_rows):
        d2 = _field.squared_edt(grid)
        assert d2.shape == grid.shape and d2.dtype == np.float64
        if not grid.any():
            assert (d2 == 1e300).all()  # no occupied cell: "infinitely" far
            continue
        expect = ndimage.distance_transform_edt(~grid) ** 2
        # Both exact: scipy's squared float distances round to the integers we store.
        np.testing.assert_array_equal(d2, np.round(expect))


@settings(max_examples=60, deadline=None)
@given(_grids(150), st.sampled_from([0.1, 0.25]))
def test_the_transform_into_tiles_gives_scipys_metres(occ: np.ndarray, res: float) -> None:
    """``transform_all`` writes each row's sqrt(d2) * res into the (ntiles, TILE, TILE)
    tiles: across tile borders and for grids that are no multiple of TILE."""
    ny, nx = occ.shape
    ntx, nty = math.ceil(nx / _field.TILE), math.ceil(ny / _field.TILE)
    fcfg = np.zeros(_field.F_SIZE)
    fcfg[_field.F_RES], fcfg[_field.F_NX], fcfg[_field.F_NY] = res, nx, ny
    fcfg[_field.F_NTX], fcfg[_field.F_NTY], fcfg[_field.F_CAP] = ntx, nty, math.inf
    fld = _field.pack_eager(fcfg, np.zeros((0, 2)), np.zeros(1, dtype=np.int64),
                            np.zeros((0, 2, 2)), np.zeros((0, 2)), ntx * nty)
    _field.transform_all(fld, occ)
    assert _field.tiles_done(fld) == ntx * nty
    got = _field.field_dense(fld)
    if not occ.any():
        assert (got == 1e300).all()
    else:
        np.testing.assert_array_equal(got, ndimage.distance_transform_edt(~occ) * res)


def _stacked(parts: list[np.ndarray], shape: tuple[int, ...]) -> np.ndarray:
    parts = [p for p in parts if len(p)]
    return np.concatenate(parts) if parts else np.zeros(shape)


@settings(max_examples=80, deadline=None)
@given(layouts())
def test_the_compiled_geometry_equals_numpys_stacking(problem: PlanningProblem) -> None:
    field = DistanceField(problem, 0.1, eager=True)
    polys = problem.obstacles
    xy, start, edges, owner, boxes = field.polygons
    np.testing.assert_array_equal(xy, _stacked(list(polys), (0, 2)))
    np.testing.assert_array_equal(start, np.cumsum([0] + [len(p) for p in polys]))
    np.testing.assert_array_equal(edges, _stacked([polygon_edges(p) for p in polys], (0, 2, 2)))
    np.testing.assert_array_equal(owner, np.repeat(np.arange(len(polys)),
                                                   [len(p) for p in polys]))
    np.testing.assert_array_equal(boxes, np.array(
        [[*p.min(axis=0), *p.max(axis=0)] for p in polys]).reshape(-1, 4))
    bsegs = _stacked([polyline_segments(b) for b in problem.boundaries], (0, 2, 2))
    np.testing.assert_array_equal(field.boundary_segments, bsegs)
    np.testing.assert_array_equal(field.boundary_vertices,
                                  _stacked(list(problem.boundaries), (0, 2)))
    segments = _stacked([edges, bsegs], (0, 2, 2))
    seg_boxes = np.column_stack([segments.min(axis=1), segments.max(axis=1)]) \
        if len(segments) else np.zeros((0, 4))
    np.testing.assert_array_equal(field._boxes[1], seg_boxes)
    points = np.zeros((0, 2)) if problem.points is None else problem.points
    verts = _stacked([xy, points], (0, 2))
    np.testing.assert_array_equal(field.obstacle_vertices, verts)
    np.testing.assert_array_equal(field.vertex_boxes, np.column_stack([verts, verts]))
    every = np.vstack([seg_boxes[:len(edges)], np.column_stack([verts, verts])])
    expect_box = [*every[:, :2].min(axis=0), *every[:, 2:].max(axis=0)] if len(every) \
        else [math.inf, math.inf, -math.inf, -math.inf]
    np.testing.assert_array_equal(field.obstacle_box, expect_box)
    # The packed field: the same three arrays as pack_field with empty bucket lists.
    ntiles = len(field.fld[0])
    none = (np.zeros(ntiles + 1, dtype=np.int64), np.zeros(0, dtype=np.int64))
    expect = _field.pack_field(field.fld[1][:_field.F_SIZE], xy, start, segments, points,
                               ntiles, none * 3)
    np.testing.assert_array_equal(field.fld[1], expect[1])
    flags = slice(_field.I_SIZE, _field.I_SIZE + ntiles)  # every tile computed (eager)
    assert (field.fld[2][flags] == 1).all()
    got = field.fld[2].copy()
    got[flags] = 0
    np.testing.assert_array_equal(got, expect[2])


def test_the_field_configuration_entries() -> None:
    box = np.array([[6.0, 1.0], [7.0, 1.0], [7.0, 2.0], [6.0, 2.0]])
    problem = PlanningProblem(start=Pose(1.0, 4.0, 0.0), goal=Pose(9.0, 4.5, 0.0),
                              bounds=(-1.0, 0.5, 12.0, 8.25), obstacles=(box,),
                              boundaries=(np.array([[0.0, 7.9], [12.0, 7.9]]),),
                              points=np.array([[11.0, 1.0], [-0.5, 6.0]]))
    clear_field_cache()
    checker = FootprintChecker(problem, 0.3, 0.1, 4, boundary_margin_m=0.1,
                               sweep_tolerance_m=0.02)
    field = checker.field
    fcfg = field.fld[1][:_field.F_SIZE]
    assert fcfg[_field.F_OX] == -1.0 - 3 * 0.1 and fcfg[_field.F_OY] == 0.5 - 3 * 0.1
    assert fcfg[_field.F_RES] == 0.1
    assert (fcfg[_field.F_NX], fcfg[_field.F_NY]) == (field.nx, field.ny) == (136, 84)
    assert (fcfg[_field.F_NTX], fcfg[_field.F_NTY]) == (3, 2)
    assert fcfg[_field.F_PAD] == 0 and fcfg[_field.F_CAP] == math.inf
    assert list(fcfg[_field.F_X0:_field.F_Y1 + 1]) == [-1.0, 0.5, 12.0, 8.25]
    c = checker.kernel_args[0]
    v = problem.vehicle
    assert c.shape == (_kernels.C_SIZE,)
    assert c[_kernels.C_CLEAR] == checker.clear_distance
    assert (c[_kernels.C_FX0], c[_kernels.C_FY0]) == field.origin
    assert c[_kernels.C_RES] == 0.1
    assert (c[_kernels.C_LENGTH], c[_kernels.C_WIDTH], c[_kernels.C_REAR]) == (
        v.length, v.width, v.rear_overhang)
    assert (c[_kernels.C_MOBS], c[_kernels.C_MBND]) == (0.3, 0.1)
    assert list(c[_kernels.C_X0:_kernels.C_Y1 + 1]) == [-1.0, 0.5, 12.0, 8.25]
    assert (c[_kernels.C_BX0], c[_kernels.C_BY0], c[_kernels.C_BCELL]) == (-1.0, 0.5, 1.0)
    assert (c[_kernels.C_BNX], c[_kernels.C_BNY]) == (13, 8)
    assert c[_kernels.C_SWEEP_TOL] == 0.02
    assert c[_kernels.C_LB_OFFSET] == checker.circle_radius + 0.1 * math.sqrt(2.0)
    # The obstacles' box (the polygon and both points, not the boundary), grown by 1e-9.
    assert list(c[_kernels.C_OX0:_kernels.C_OY1 + 1]) == [
        -0.5 - 1e-9, 1.0 - 1e-9, 11.0 + 1e-9, 6.0 + 1e-9]
    assert (c[_kernels.C_OY1 + 1:] == 0.0).all()


def test_the_geometry_key_tells_apart_what_the_field_tells_apart() -> None:
    """The cache key of a field: equal for equal geometry, different whenever the same
    coordinates are grouped otherwise (polygons split differently, a polygon's vertices as
    points or as a boundary) or anything moves, or the resolution or the bounds change."""
    from hybrid_planner.planning.collision import geometry_key

    sq = np.array([[1.0, 1.0], [2.0, 1.0], [2.0, 2.0], [1.0, 2.0]])
    tri = np.array([[4.0, 4.0], [5.0, 4.0], [4.5, 5.0]])
    both = np.vstack([sq, tri])
    start, goal = Pose(0.5, 0.5, 0.0), Pose(6.0, 6.0, 0.0)

    def key(res: float = 0.1, bounds: tuple[float, ...] = (0.0, 0.0, 8.0, 8.0),
            **geometry: object) -> bytes:
        return geometry_key(PlanningProblem(start=start, goal=goal, bounds=bounds,
                                            **geometry), res)  # type: ignore[arg-type]

    base = key(obstacles=(sq, tri))
    assert key(obstacles=(sq.copy(), tri.copy())) == base
    # another start, goal or vehicle: the same field
    assert geometry_key(PlanningProblem(start=goal, goal=start, bounds=(0.0, 0.0, 8.0, 8.0),
                                        obstacles=(sq, tri)), 0.1) == base
    others = [key(obstacles=(both,)),  # one heptagon, the same vertices
              key(obstacles=(tri, sq)),
              key(obstacles=(sq,), points=tri),
              key(obstacles=(sq,), boundaries=(tri,)),
              key(boundaries=(sq, tri)),
              key(obstacles=(sq, tri + np.array([0.0, 1e-9]))),
              key(res=0.25, obstacles=(sq, tri)),
              key(bounds=(0.0, 0.0, 8.0, 9.0), obstacles=(sq, tri)),
              key(obstacles=(sq, tri), points=np.zeros((1, 2)))]
    assert len({base, *others}) == len(others) + 1
    assert key(obstacles=(sq, tri), points=np.zeros((0, 2))) == base  # no points = none


def test_warm_up_compiles_every_field_kernel_a_plan_uses() -> None:
    """After ``planning.warm_up`` a plan compiles no ``_field`` kernel (a compile inside a
    budgeted plan eats its deadline on a cold numba cache): the peer layouts, among them a
    60 m world whose field is computed in lazy tiles and read by the smoother's window."""
    import pytest

    import hybrid_planner as hp
    from hybrid_planner.planning import plan_path, warm_up
    from hybrid_planner.planning.api import params_for, problem_from_scenario

    from ._paths import data_files

    if not _kernels.HAVE_NUMBA:
        pytest.skip("numba not installed: nothing is compiled")
    warm_up()
    kernels = {name: getattr(_field, name) for name in dir(_field)
               if hasattr(getattr(_field, name), "signatures")}
    before = {name: len(k.signatures) for name, k in kernels.items()}
    clear_field_cache()
    for path in data_files("peer", "*.yaml", at_least=4):
        sc = hp.load_scenario(path)
        assert plan_path(problem_from_scenario(sc), params_for(sc)).found
    assert {name: len(k.signatures) for name, k in kernels.items()} == before
