"""The search's chain checks (planning/_kernels.py, issue 15: the search per expansion).

A chain of poses is now checked poses first, then the motions between them, and the motions'
clearances are first bounded from below by cheap means: the verdicts must be those of the
pose-and-motion-in-turn checks (``step_free``), and the bounds must lie below the exact
distances (shapely)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely import affinity
from shapely.geometry import LineString, Point, Polygon, box

from hybrid_planner.geometry import Pose
from hybrid_planner.planning import PlannerParams, PlanningProblem, warm_up
from hybrid_planner.planning import _kernels as K
from hybrid_planner.planning._field import compute_tile
from hybrid_planner.planning.collision import FootprintChecker
from hybrid_planner.planning.curves import arc_points


@pytest.fixture(autouse=True, scope="module")
def _warm_kernels() -> None:
    warm_up()


@st.composite
def _roads(draw: st.DrawFn) -> PlanningProblem:
    """A 4-6 m road between two boundary polylines (a kink in one of them), one rotated box
    in it and sometimes a loose point: the layouts where the circles rarely decide."""
    width = draw(st.floats(4.0, 6.0))
    kink = draw(st.floats(-0.5, 0.5))
    lower = np.array([[0.0, 2.0], [10.0, 2.0 + kink], [20.0, 2.0]])
    upper = np.array([[0.0, 2.0 + width], [20.0, 2.0 + width]])
    cx, cy = draw(st.floats(6.0, 14.0)), draw(st.floats(2.5, 1.5 + width))
    turn = draw(st.floats(0.0, math.pi))
    half = draw(st.floats(0.2, 0.8))
    corners = np.array([[-half, -half], [half, -half], [half, half], [-half, half]])
    rot = np.array([[math.cos(turn), -math.sin(turn)], [math.sin(turn), math.cos(turn)]])
    obstacle = corners @ rot.T + [cx, cy]
    points = None
    if draw(st.booleans()):
        points = np.array([[draw(st.floats(1.0, 19.0)), draw(st.floats(2.2, 1.8 + width))]])
    return PlanningProblem(start=Pose(1.0, 2.0 + 0.5 * width, 0.0),
                           goal=Pose(19.0, 2.0 + 0.5 * width, 0.0),
                           bounds=(0.0, 0.0, 20.0, 4.0 + width), obstacles=(obstacle,),
                           boundaries=(lower, upper), points=points)


def _checker(problem: PlanningProblem) -> FootprintChecker:
    params = PlannerParams()
    return FootprintChecker(problem, params.safety_margin_m, params.distance_resolution_m,
                            params.footprint_circles, params.boundary_margin_m,
                            params.sweep_tolerance_m)


def _footprint(problem: PlanningProblem, pose: np.ndarray) -> Polygon:
    v = problem.vehicle
    fp = box(-v.rear_overhang, -0.5 * v.width, v.length - v.rear_overhang, 0.5 * v.width)
    return affinity.translate(affinity.rotate(fp, float(pose[2]), origin=(0, 0),
                                              use_radians=True), float(pose[0]),
                              float(pose[1]))


def _stepwise_free(checker: FootprintChecker, poses: np.ndarray) -> bool:
    """The chain checked as before: the first pose, then each pose and the motion to it in
    turn (``pose_free``, ``step_free``), stopping at the first collision."""
    ccfg, offsets, hit, fld, geo, gidx = checker.kernel_args
    cache = K.new_chain_cache(len(offsets))

    def settled(check: object, *args: object) -> int:
        while True:
            code = int(check(*args))  # type: ignore[operator]
            if code != K.NEED_TILE:
                return code
            compute_tile(fld, int(cache[K.CACHE_TILE]))

    first = (float(poses[0, 0]), float(poses[0, 1]), float(poses[0, 2]))
    if settled(K.pose_free, *first, ccfg, offsets, hit, fld, geo, gidx, cache) == K.HIT:
        return False
    while not K.begin_chain(*first, ccfg, offsets, fld, cache):
        compute_tile(fld, int(cache[K.CACHE_TILE]))
    for i in range(1, len(poses)):
        q = (float(poses[i - 1, 0]), float(poses[i - 1, 1]), float(poses[i - 1, 2]))
        p = (float(poses[i, 0]), float(poses[i, 1]), float(poses[i, 2]))
        if settled(K.step_free, *q, *p, ccfg, offsets, hit, fld, geo, gidx, cache) == K.HIT:
            return False
    return True


@settings(max_examples=300, deadline=None)
@given(problem=_roads(), x=st.floats(1.0, 15.0), frac=st.floats(0.0, 1.0),
       yaw=st.floats(-0.6, 0.6), kappa=st.floats(-0.5, 0.5), length=st.floats(0.3, 5.0),
       spacing=st.sampled_from([0.25, 0.6, 1.2]), jitter=st.floats(0.0, 0.3),
       seed=st.integers(0, 2**32 - 1))
def test_poses_first_chains_give_the_stepwise_verdict(
        problem: PlanningProblem, x: float, frac: float, yaw: float, kappa: float,
        length: float, spacing: float, jitter: float, seed: int) -> None:
    """``motion_free`` (every pose, then the motions) says what the pose-and-motion-in-turn
    chain says, on arcs through a road beside its boundaries and a box (spread and jittered:
    motions whose swept corners clip what neither end touches, halvings), and a free chain
    keeps every pose clear (shapely)."""
    checker = _checker(problem)
    y0, y1 = problem.bounds[1] + 2.0, problem.bounds[3] - 2.0
    n = max(1, math.ceil(length / spacing))
    poses = np.vstack([[x, y0 + frac * (y1 - y0), yaw],
                       arc_points(x, y0 + frac * (y1 - y0), yaw,
                                  np.linspace(length / n, length, n), kappa)])
    rng = np.random.default_rng(seed)
    poses[1:, :2] += rng.uniform(-jitter, jitter, (n, 2))
    poses[1:, 2] += rng.uniform(-jitter, jitter, n)
    got = checker.motion_free(poses)
    assert got == _stepwise_free(checker, poses)
    if got:
        things = [Polygon(o) for o in problem.obstacles] + [
            LineString(b) for b in problem.boundaries]
        if problem.points is not None:
            things += [Point(p) for p in problem.points]
        for pose in poses:
            fp = _footprint(problem, pose)
            assert min(fp.distance(t) for t in things) >= PlannerParams().boundary_margin_m - 1e-6


@settings(max_examples=400, deadline=None)
@given(problem=_roads(), x=st.floats(-1.0, 21.0), y=st.floats(-1.0, 11.0),
       yaw=st.floats(-4.0, 4.0))
def test_clearance_bounds_lie_below_the_exact_distances(
        problem: PlanningProblem, x: float, y: float, yaw: float) -> None:
    """The cheap lower bounds of a pose's clearances (obstacles; boundaries and bounds) never
    exceed the footprint's true distances (shapely) nor the compiled exact ones."""
    checker = _checker(problem)
    ccfg, _, _, _, geo, gidx = checker.kernel_args
    lo_o, lo_b = K._clearance_bounds(x, y, math.cos(yaw), math.sin(yaw), ccfg, geo, gidx)
    ex_o, ex_b = K.clearances(x, y, yaw, ccfg, geo, gidx, 1e9, 1e9)
    fp = _footprint(problem, np.array([x, y, yaw]))
    obstacles = [Polygon(o) for o in problem.obstacles]
    if problem.points is not None:
        obstacles += [Point(p) for p in problem.points]
    to_obstacles = min(fp.distance(o) for o in obstacles)
    x0, y0, x1, y1 = problem.bounds
    b = fp.bounds
    to_bounds = min(b[0] - x0, b[1] - y0, x1 - b[2], y1 - b[3])
    to_boundaries = min([fp.distance(LineString(p)) for p in problem.boundaries] + [to_bounds])
    assert lo_o <= to_obstacles + 1e-9
    assert lo_b <= to_boundaries + 1e-9
    assert lo_o <= ex_o + 1e-9
    assert lo_b <= ex_b + 1e-9


@settings(max_examples=300, deadline=None)
@given(problem=_roads(), x=st.floats(1.0, 17.0), frac=st.floats(0.0, 1.0),
       yaw=st.floats(-0.8, 0.8), step=st.floats(0.05, 0.6), turn=st.floats(-0.3, 0.3))
def test_passing_bounds_mean_passing_clearances(
        problem: PlanningProblem, x: float, frac: float, yaw: float, step: float,
        turn: float) -> None:
    """Where the lower bounds pass a motion's clearance test (with their 1e-9 m to spare),
    the exact clearances (capped as the motion check caps them) pass it too: the bounds
    never admit a motion the exact test would send to halving."""
    checker = _checker(problem)
    ccfg, _, _, _, geo, gidx = checker.kernel_args
    y = problem.bounds[1] + 2.0 + frac * (problem.bounds[3] - problem.bounds[1] - 4.0)
    a = (x, y, yaw)
    b = (x + step * math.cos(yaw), y + step * math.sin(yaw), yaw + turn)
    for pose in (a, b):  # both ends free, as in a chain
        if not K.exact_pose_free(*pose, ccfg, geo, gidx):
            return
    tol, m_obs, m_bnd = ccfg[K.C_SWEEP_TOL], ccfg[K.C_MOBS], ccfg[K.C_MBND]
    d = K.sweep_bound(*a, *b, ccfg)
    la = K._clearance_bounds(a[0], a[1], math.cos(a[2]), math.sin(a[2]), ccfg, geo, gidx)
    lb = K._clearance_bounds(b[0], b[1], math.cos(b[2]), math.sin(b[2]), ccfg, geo, gidx)
    ca = K.clearances(*a, ccfg, geo, gidx, m_obs + d, m_bnd + d)
    cb = K.clearances(*b, ccfg, geo, gidx, m_obs + d, m_bnd + d)
    if (la[0] + lb[0] - d >= 2.0 * (m_obs - tol) + K._LB_EPS
            and la[1] + lb[1] - d >= 2.0 * (m_bnd - tol) + K._LB_EPS):
        assert ca[0] + cb[0] - d >= 2.0 * (m_obs - tol)
        assert ca[1] + cb[1] - d >= 2.0 * (m_bnd - tol)


@settings(max_examples=300, deadline=None)
@given(x=st.floats(6.0, 14.0), y=st.floats(4.0, 6.0), yaw=st.floats(-math.pi, math.pi),
       turn=st.floats(0.5, 1.4), left=st.booleans(), steps=st.integers(1, 3),
       at=st.floats(0.2, 0.8), radius=st.floats(1.5, 4.0), side=st.floats(-0.25, 0.25))
def test_poses_first_pivots_give_the_stepwise_verdict(
        x: float, y: float, yaw: float, turn: float, left: bool, steps: int, at: float,
        radius: float, side: float) -> None:
    """Turns on the spot in ``steps`` motions past a loose point placed where the footprint
    sweeps between the poses (often outside every pose's footprint): ``motion_free`` gives
    the stepwise verdict, blocked or not."""
    turn = turn if left else -turn
    mid = yaw + at * turn
    point = np.array([[x + radius * math.cos(mid + side), y + radius * math.sin(mid + side)]])
    problem = PlanningProblem(start=Pose(1.0, 5.0, 0.0), goal=Pose(19.0, 5.0, 0.0),
                              bounds=(0.0, 0.0, 20.0, 10.0), points=point,
                              boundaries=(np.array([[0.0, 1.0], [20.0, 1.0]]),))
    checker = _checker(problem)
    poses = np.array([[x, y, yaw + k * turn / steps] for k in range(steps + 1)])
    assert checker.motion_free(poses) == _stepwise_free(checker, poses)


@settings(max_examples=400, deadline=None)
@given(problem=_roads(), x=st.floats(-1.0, 21.0), y=st.floats(0.5, 9.5),
       yaw=st.floats(-4.0, 4.0))
def test_exact_pose_check_agrees_with_shapely_beside_boundaries(
        problem: PlanningProblem, x: float, y: float, yaw: float) -> None:
    """The exact pose check (boundary segments first rejected by their lines) says what
    shapely says of the footprint grown by each margin, wherever it is not within 1 mm of
    touching."""
    checker = _checker(problem)
    ccfg, _, _, _, geo, gidx = checker.kernel_args
    got = K.exact_pose_free(x, y, yaw, ccfg, geo, gidx)
    v = problem.vehicle
    params = PlannerParams()

    def grown(m: float) -> Polygon:
        fp = box(-v.rear_overhang - m, -0.5 * v.width - m, v.length - v.rear_overhang + m,
                 0.5 * v.width + m)
        return affinity.translate(affinity.rotate(fp, yaw, origin=(0, 0), use_radians=True),
                                  x, y)

    to_obstacles, to_boundaries = grown(params.safety_margin_m), grown(params.boundary_margin_m)
    obstacles = [Polygon(o) for o in problem.obstacles]
    if problem.points is not None:
        obstacles += [Point(p) for p in problem.points]
    gap = min(min(to_obstacles.distance(o) for o in obstacles),
              min(to_boundaries.distance(LineString(b)) for b in problem.boundaries))
    x0, y0, x1, y1 = problem.bounds
    b = to_boundaries.bounds
    inside = min(b[0] - x0, b[1] - y0, x1 - b[2], y1 - b[3])
    if gap > 1e-3 and abs(inside) > 1e-3:
        assert got == (inside > 0)
    elif gap == 0.0 and not to_obstacles.within(obstacles[0]):
        assert not got


@settings(max_examples=300, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(3, 8), n=st.integers(2, 40),
       length=st.floats(0.2, 3.0), backwards=st.booleans())
def test_bend_end_pose_gives_the_bent_curves_bits(seed: int, m: int, n: int, length: float,
                                                  backwards: bool) -> None:
    """The bend's Newton steps use the end pose without the curve's array: the bits of
    ``_bent(params, n)[-1]``, with and without a moved parameter."""
    from hybrid_planner.planning import search as S

    rng = np.random.default_rng(seed)
    params = np.append(rng.uniform(-0.8, 0.8, m - 1), -length if backwards else length)
    assert np.array_equal(S._bent_last(params, n), S._bent(params, n)[-1])
    for j in range(m):
        moved = params.copy()
        moved[j] += 1e-7
        assert np.array_equal(np.array(S._bent_end(params, n, j, 1e-7)), S._bent(moved, n)[-1])


def test_warm_up_loads_the_bends_python_side_kernel() -> None:
    """``bend_onto`` calls ``_bent`` from Python: warm_up must have loaded it, or the first
    bend of a process pays for loading it (milliseconds) inside a plan's budget."""
    from hybrid_planner.planning import search as S

    assert S._bent.signatures  # compiled or loaded by the module fixture's warm_up()


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(0, 6), scale=st.floats(-3.0, 3.0),
       point=st.booleans())
def test_boundary_lines_give_the_numpy_bits(seed: int, n: int, scale: float,
                                            point: bool) -> None:
    """The boundary segments' lines (compiled, in pack_geometry) against the numpy code they
    replaced: unit normals (zero for a segment of no length) and offsets, bit for bit."""
    rng = np.random.default_rng(seed)
    bs = rng.normal(size=(n, 2, 2)) * 10.0 ** scale
    if n and point:
        bs[0, 1] = bs[0, 0]
    d = bs[:, 1] - bs[:, 0]
    norm = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2)
    safe = np.where(norm > 0.0, norm, 1.0)
    nx = np.where(norm > 0.0, -d[:, 1] / safe, 0.0)
    ny = np.where(norm > 0.0, d[:, 0] / safe, 0.0)
    expect = np.column_stack([nx, ny, nx * bs[:, 0, 0] + ny * bs[:, 0, 1]]).ravel()
    got = K._boundary_lines(np.ascontiguousarray(bs.ravel()))
    assert got.tobytes() == expect.tobytes()
