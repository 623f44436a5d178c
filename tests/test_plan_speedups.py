"""The compiled / vectorised twins of the planner's per-plan glue (issue 15 item 3: set-up and
assembly time on 20 m layouts) against the plain numpy code they replace: the same bits, or
the same verdicts."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from shapely import affinity
from shapely.geometry import LineString, Point, Polygon, box

from hybrid_planner.geometry import Pose
from hybrid_planner.planning import PlannerParams, PlanningProblem, warm_up
from hybrid_planner.planning.collision import FootprintChecker
from hybrid_planner.planning.curves import CurvePath, arc_points

from ._bits import assert_same_bits, assert_same_poses


@pytest.fixture(autouse=True, scope="module")
def _warm_kernels() -> None:
    warm_up()


def _reference_sample(curve: CurvePath, start: tuple[float, float, float], step_m: float
                      ) -> tuple[np.ndarray, np.ndarray]:
    """``CurvePath.sample`` as numpy code: np.linspace per segment, then ``arc_points``."""
    x, y, yaw = start
    poses = [np.array([[x, y, yaw]])]
    dirs = [np.array([1.0 if not curve.segments or curve.segments[0][1] >= 0 else -1.0])]
    for steer, length in curve.segments:
        if abs(length) < 1e-12:
            continue
        n = max(1, math.ceil(abs(length) / step_m - 1e-9))
        pts = arc_points(x, y, yaw, np.linspace(length / n, length, n), steer / curve.radius)
        poses.append(pts)
        dirs.append(np.full(n, 1.0 if length > 0 else -1.0))
        x, y, yaw = float(pts[-1, 0]), float(pts[-1, 1]), float(pts[-1, 2])
    out = np.concatenate(poses, axis=0)
    out[:, 2] = (out[:, 2] + math.pi) % (2 * math.pi) - math.pi
    return out, np.concatenate(dirs)


_LENGTHS = st.one_of(st.just(0.0), st.just(1e-13), st.floats(-12.0, 12.0))


@settings(max_examples=300)
@given(segments=st.lists(st.tuples(st.integers(-1, 1), _LENGTHS), max_size=5),
       radius=st.floats(0.3, 20.0), start=st.tuples(*[st.floats(-100.0, 100.0)] * 3),
       step=st.sampled_from([0.25, 0.1, 0.37, 1.0]))
def test_compiled_curve_sampling_gives_the_numpy_bits(
        segments: list[tuple[int, float]], radius: float,
        start: tuple[float, float, float], step: float) -> None:
    curve = CurvePath(tuple(segments), radius)
    poses, dirs = curve.sample(start, step)
    want_poses, want_dirs = _reference_sample(curve, start, step)
    assert poses.tobytes() == want_poses.tobytes()
    assert dirs.tobytes() == want_dirs.tobytes()
    # And it is the curve: consecutive poses at most a step apart, ending at end_pose.
    if len(poses) > 1:
        assert np.hypot(*np.diff(poses[:, :2], axis=0).T).max() <= step + 1e-9
    end = curve.end_pose(start)
    assert math.hypot(poses[-1, 0] - end[0], poses[-1, 1] - end[1]) < 1e-9


def _problem() -> PlanningProblem:
    boxes = (np.array([[8.0, 4.0], [12.0, 4.0], [12.0, 16.0], [8.0, 16.0]]),
             np.array([[14.0, 1.0], [15.0, 1.0], [15.0, 2.0], [14.0, 2.0]]))
    return PlanningProblem(start=Pose(2.0, 10.0, 0.0), goal=Pose(17.0, 10.0, 0.0),
                           bounds=(0.0, 0.0, 20.0, 20.0), obstacles=boxes,
                           boundaries=(np.array([[0.0, 19.0], [20.0, 19.5]]),),
                           points=np.array([[5.0, 2.0]]))


@settings(max_examples=400)
@given(x=st.floats(-1.0, 21.0), y=st.floats(-1.0, 21.0), yaw=st.floats(-4.0, 4.0))
def test_pose_valid_agrees_with_exact_free_and_shapely(x: float, y: float, yaw: float) -> None:
    """The planner's start / goal test (compiled) gives exact_free's verdict, and both agree
    with shapely wherever the footprint is not within 1 mm of touching."""
    problem = _problem()
    params = PlannerParams()
    checker = FootprintChecker(problem, params.safety_margin_m, params.distance_resolution_m,
                               params.footprint_circles, params.boundary_margin_m)
    pose = np.array([x, y, yaw])
    got = checker.pose_valid(pose)
    assert got == bool(checker.exact_free(pose[None, :])[0])
    v = problem.vehicle

    def footprint(m: float) -> Polygon:
        fp = box(-v.rear_overhang - m, -0.5 * v.width - m, v.length - v.rear_overhang + m,
                 0.5 * v.width + m)
        return affinity.translate(affinity.rotate(fp, yaw, origin=(0, 0), use_radians=True),
                                  x, y)

    to_obstacles, to_bounds = footprint(params.safety_margin_m), footprint(
        params.boundary_margin_m)
    things = [Polygon(o) for o in problem.obstacles] + [Point(problem.points[0])]
    gap = min(min(to_obstacles.distance(t) for t in things),
              to_bounds.distance(LineString(problem.boundaries[0])))
    x0, y0, x1, y1 = problem.bounds
    b = to_bounds.bounds
    margin_to_bounds = min(b[0] - x0, b[1] - y0, x1 - b[2], y1 - b[3])
    if gap > 1e-3 and abs(margin_to_bounds) > 1e-3:
        assert got == (margin_to_bounds > 0)
    elif gap == 0.0:
        assert not got


def test_pose_valid_inside_a_polygon_is_a_collision() -> None:
    problem = PlanningProblem(start=Pose(2.0, 10.0, 0.0), goal=Pose(17.0, 10.0, 0.0),
                              bounds=(0.0, 0.0, 20.0, 20.0),
                              obstacles=(np.array([[5.0, 5.0], [15.0, 5.0], [15.0, 15.0],
                                                   [5.0, 15.0]]),))
    params = PlannerParams()
    checker = FootprintChecker(problem, params.safety_margin_m, params.distance_resolution_m,
                               params.footprint_circles, params.boundary_margin_m)
    assert not checker.pose_valid(np.array([10.0, 10.0, 0.3]))
    assert checker.pose_valid(np.array([2.0, 10.0, 0.0]))


# --- the smoother's Voronoi field: our labelling and feature transform against scipy's ---

@st.composite
def _site_grids(draw: st.DrawFn) -> np.ndarray:
    h, w = draw(st.integers(1, 30)), draw(st.integers(1, 30))
    kind = draw(st.sampled_from(["random", "points", "lattice", "walls"]))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    if kind == "random":
        sites = rng.random((h, w)) < draw(st.floats(0.001, 0.4))
    elif kind == "points":
        sites = np.zeros((h, w), dtype=bool)
        for _ in range(draw(st.integers(1, 5))):
            sites[rng.integers(0, h), rng.integers(0, w)] = True
    elif kind == "lattice":  # many equally near sites: the ties must go scipy's way
        sites = np.zeros((h, w), dtype=bool)
        sites[::max(1, h // 3), ::max(1, w // 3)] = True
    else:
        sites = np.zeros((h, w), dtype=bool)
        sites[0, :] = sites[-1, :] = True
        sites[:, 0] |= rng.random(h) < 0.5
    if not sites.any():
        sites[h // 2, w // 2] = True
    return sites


@settings(max_examples=300)
@given(sites=_site_grids())
def test_feature_transform_is_scipys(sites: np.ndarray) -> None:
    from scipy import ndimage

    from hybrid_planner.planning.smoothing import feature_transform

    _, (rows, cols) = ndimage.distance_transform_edt(~sites, return_indices=True)
    got_rows, got_cols = feature_transform(sites)
    np.testing.assert_array_equal(got_rows, rows)
    np.testing.assert_array_equal(got_cols, cols)
    # and each is a nearest site, checked by brute force
    sr, sc = np.nonzero(sites)
    for i in range(0, sites.shape[0], 3):
        for j in range(0, sites.shape[1], 3):
            best = ((sr - i) ** 2 + (sc - j) ** 2).min()
            assert (got_rows[i, j] - i) ** 2 + (got_cols[i, j] - j) ** 2 == best
            assert sites[got_rows[i, j], got_cols[i, j]]


@settings(max_examples=200)
@given(seed=st.integers(0, 2**32 - 1), h=st.integers(2, 50), w=st.integers(2, 50),
       discs=st.integers(0, 6), snap=st.booleans())
def test_voronoi_kernel_gives_scipys_field(seed: int, h: int, w: int, discs: int,
                                           snap: bool) -> None:
    """rho_V from the compiled kernel equals the scipy / numpy code bit for bit on fields of
    distances to random discs (snapped to 0.1 m like the planner's field, or not)."""
    from hybrid_planner.planning.smoothing import _voronoi_rho, _voronoi_rho_scipy

    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w] * 0.25
    d = np.full((h, w), 10.0)
    for _ in range(discs):
        cx, cy, r = rng.uniform(0, w * 0.25), rng.uniform(0, h * 0.25), rng.uniform(0.1, 2.0)
        d = np.minimum(d, np.maximum(np.hypot(xx - cx, yy - cy) - r, 0.0))
    if snap:
        d = np.round(d / 0.1) * 0.1
    want = _voronoi_rho_scipy(d, 0.25, 3.0, 0.3)
    got = _voronoi_rho(d, 0.125, 0.25, 3.0, 3.0 ** 2, 0.3)
    if got is not None:  # None only where scipy's path is taken instead
        assert got.tobytes() == want.tobytes()


# --- the consistency check and the respacing: compiled arithmetic, numpy's values ---

def _numpy_arcs(path: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    d = np.diff(path[:, :2], axis=0)
    chord = np.hypot(d[:, 0], d[:, 1])
    dtheta = (np.diff(path[:, 2]) + math.pi) % (2 * math.pi) - math.pi
    half = 0.5 * np.abs(dtheta)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(half > 1e-9, half / np.sin(np.minimum(half, math.pi - 1e-9)), 1.0)
    return chord, dtheta, chord * ratio


@st.composite
def _arc_paths(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray]:
    """Paths of short arcs (some repeated poses, cusps, noisy headings)."""
    n = draw(st.integers(2, 60))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    ds = rng.uniform(0.01, 0.3, n - 1)
    kappa = rng.uniform(-0.5, 0.5, n - 1)
    dirs = np.where(rng.random(n) < draw(st.floats(0.7, 1.0)), 1.0, -1.0)
    path = np.zeros((n, 3))
    path[0] = rng.uniform(-10, 10, 3)
    for i in range(1, n):
        yaw = path[i - 1, 2] + kappa[i - 1] * ds[i - 1]
        mid = 0.5 * (yaw + path[i - 1, 2])
        path[i] = [path[i - 1, 0] + dirs[i] * ds[i - 1] * math.cos(mid),
                   path[i - 1, 1] + dirs[i] * ds[i - 1] * math.sin(mid), yaw]
    if draw(st.booleans()):
        path[rng.integers(1, n)] = path[rng.integers(0, n)]
    if draw(st.booleans()):
        path[:, 2] += rng.normal(0.0, 0.05, n)
    return path, dirs


@settings(max_examples=300)
@given(case=_arc_paths(), step=st.sampled_from([0.25, 0.1, 0.05]))
def test_compiled_resample_and_measures_give_numpy_values(
        case: tuple[np.ndarray, np.ndarray], step: float) -> None:
    from hybrid_planner.planning.consistency import (
        _measures_kernel,
        _resample_numpy,
        resample_path,
    )

    path, dirs = case
    got, got_dirs = resample_path(path, dirs, step)
    want, want_dirs = _resample_numpy(path, dirs, step)
    assert got.tobytes() == want.tobytes()
    assert got_dirs.tobytes() == want_dirs.tobytes()
    chord, dtheta, arc, kappa, off = _measures_kernel(path, dirs)
    w_chord, w_dtheta, w_arc = _numpy_arcs(path)
    for a, b in ((chord, w_chord), (dtheta, w_dtheta), (arc, w_arc)):
        assert a.tobytes() == b.tobytes()
    w_kappa = np.abs(w_dtheta) / np.maximum(w_arc, 1e-12)
    w_kappa[w_chord <= 1e-9] = 0.0
    d = np.diff(path[:, :2], axis=0)
    mean = path[:-1, 2] + 0.5 * w_dtheta + np.where(dirs[1:] < 0, math.pi, 0.0)
    w_off = np.degrees(np.abs((np.arctan2(d[:, 1], d[:, 0]) - mean + math.pi)
                              % (2 * math.pi) - math.pi))
    w_off[w_chord <= 1e-9] = 0.0
    assert kappa.tobytes() == w_kappa.tobytes()
    assert_same_bits(off, w_off)  # degrees; bit for bit unless numpy's arctan2 is not libm's


# --- the smoother's candidate poses: one compiled call, the numpy steps' bits ---

def _numpy_spline_poses(pts: np.ndarray, direction: float, head: np.ndarray,
                        tail: np.ndarray, spacing: float) -> np.ndarray:
    from hybrid_planner.planning.smoothing import _clamped_spline, _resample_piece

    first, last = head[-1], tail[0]
    flip = math.pi if direction < 0 else 0.0
    d = np.diff(pts, axis=0)
    chord = np.hypot(d[:, 0], d[:, 1])
    keep = np.concatenate([[True], chord > 1e-9])
    pts, chord = pts[keep], chord[chord > 1e-9]
    if len(pts) < 2:
        pts = np.vstack([np.asarray(first[:2]), np.asarray(last[:2])])
        chord = np.array([max(float(np.hypot(*(pts[1] - pts[0]))), 1e-9)])
    u = np.concatenate([[0.0], np.cumsum(chord)])
    t0 = [math.cos(float(first[2]) + flip), math.sin(float(first[2]) + flip)]
    t1 = [math.cos(float(last[2]) + flip), math.sin(float(last[2]) + flip)]
    n = max(2, math.ceil(4.0 * u[-1] / spacing))
    grid = np.linspace(0.0, u[-1], n + 1)[1:]
    pos, vel = _clamped_spline(u, np.ascontiguousarray(pts, dtype=float), t0[0], t0[1],
                               t1[0], t1[1], grid)
    yaw = np.arctan2(vel[:, 1], vel[:, 0]) - flip
    curve = np.column_stack([pos, yaw])
    curve[-1] = last[:3]
    dense = np.vstack([head, curve, tail[1:]])
    dense[:, 2] = (dense[:, 2] + math.pi) % (2 * math.pi) - math.pi
    return np.asarray(_resample_piece(dense, spacing, direction))


@settings(max_examples=300)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 25), direction=st.sampled_from([1.0, -1.0]),
       spacing=st.sampled_from([0.25, 0.1]), repeat=st.booleans())
def test_spline_poses_kernel_gives_the_numpy_bits(seed: int, n: int, direction: float,
                                                  spacing: float, repeat: bool) -> None:
    from hybrid_planner.planning.smoothing import _spline_poses

    rng = np.random.default_rng(seed)
    pts = np.cumsum(rng.uniform(0.2, 1.0, (n, 2)), axis=0)
    if repeat and n > 1:
        pts[rng.integers(1, n)] = pts[0]
    head = np.column_stack([pts[0] - [[0.5, 0.1], [0.0, 0.0]], [0.3, 0.4]])
    tail = np.column_stack([pts[-1] + [[0.0, 0.0], [0.4, 0.6]], [0.9, 1.0]])
    got = _spline_poses(pts, direction, head, tail, spacing)
    want = _numpy_spline_poses(pts, direction, head, tail, spacing)
    assert_same_poses(got, want)  # bit for bit unless numpy's arctan2 is not libm's here


# --- the bent last motion's solver: one compiled call ---

@settings(max_examples=400)
@given(length0=st.sampled_from([1.424, 0.75, 0.5, -1.424, -0.75]),
       turn=st.floats(-0.7, 0.7), along=st.floats(0.8, 1.1), across=st.floats(-0.4, 0.4),
       dyaw=st.floats(-0.4, 0.4), kappa_max=st.sampled_from([0.5, 0.36, 0.25]))
def test_compiled_bend_solver_keeps_its_contract(length0: float, turn: float, along: float,
                                                  across: float, dyaw: float,
                                                  kappa_max: float) -> None:
    """What ``bend_onto`` relies on, checked on the curve itself (``_bent``, trapezoid
    rule): an accepted bend ends on the goal (the target in the parent's frame), keeps
    kappa_max at every knot and its length within [L / 2, 2 L], driven the primitive's way;
    a bend whose primitive already ends there is accepted as it is. (Against the numpy loop
    it replaces: the same verdicts on 4,000 random bends and the same curve within 1.1e-8,
    docs/planner.md round 6; every fingerprinted plan bit-identical.)"""
    from hybrid_planner.planning.search import _bend_solve, _bent

    u0 = np.append(np.full(5, turn), length0)
    target = np.array([length0 * along, across, dyaw])
    got, ok = _bend_solve(u0.copy(), target, length0, kappa_max, 16)
    if ok:
        assert np.abs(_bent(got, 16)[-1] - target).max() < 1e-8
        assert np.abs(got[:-1]).max() <= kappa_max * (1 + 1e-6)
        assert 0.5 * abs(length0) <= got[-1] * math.copysign(1.0, length0) <= 2 * abs(length0)
    if abs(turn) <= kappa_max:  # the primitive's own end as the target: nothing to bend
        same, ok_same = _bend_solve(u0.copy(), _bent(u0, 16)[-1], length0, kappa_max, 16)
        assert ok_same and same.tobytes() == u0.tobytes()


@settings(max_examples=400)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 120),
       spacing=st.sampled_from([1.424, 0.75, 0.5, 0.25, 0.1]), repeat=st.booleans(),
       scale=st.sampled_from([0.01, 0.125, 0.25, 1.0]))
def test_compiled_resample_index_gives_numpys_indices(seed: int, n: int, spacing: float,
                                                      repeat: bool, scale: float) -> None:
    from hybrid_planner.planning.smoothing import _resample_index, _resample_index_numpy

    rng = np.random.default_rng(seed)
    steps = rng.uniform(0.0, 2.0 * scale, size=(n - 1, 2))
    if repeat:  # repeated points (zero-length steps) and exact multiples of the spacing
        steps[rng.random(n - 1) < 0.2] = 0.0
        steps[rng.random(n - 1) < 0.2] = [spacing, 0.0]
    pts = np.vstack([[0.0, 0.0], np.cumsum(steps, axis=0)])
    pts = np.column_stack([pts, rng.uniform(-3.0, 3.0, n)])  # poses: the heading is ignored
    got = _resample_index(pts, spacing)
    want = _resample_index_numpy(pts, spacing)
    assert got.dtype == want.dtype and got.tobytes() == want.tobytes()


def _numpy_check_path(path: np.ndarray, dirs: np.ndarray, start: np.ndarray, goal: np.ndarray,
                      kappa_max: float, step_m: float) -> tuple[tuple[str, ...], float, float,
                                                                float, float]:
    """``check_path``'s verdicts and worst values as numpy reductions of the same measures
    (the code until this release), default tolerances."""
    from hybrid_planner.planning.consistency import _measures_kernel, _wrap

    bad: list[str] = []
    if not ((dirs == 1.0) | (dirs == -1.0)).all():
        bad.append("directions must be +1 or -1")
    for name, pose, want in (("start", path[0], start), ("goal", path[-1], goal)):
        off = math.hypot(pose[0] - want[0], pose[1] - want[1])
        turn = abs(float(_wrap(np.array(pose[2] - want[2]))))
        if off > 1e-6 or turn > 1e-6:
            bad.append(f"{name}: path ends {off:.3g} m / {math.degrees(turn):.3g} deg off")
    chord, _, arc, kappa, off_deg = _measures_kernel(path, dirs)
    if (chord <= 1e-9).any():
        bad.append(f"repeated pose at index {int(np.argmax(chord <= 1e-9)) + 1}")
    k_worst = float(kappa.max())
    if k_worst > kappa_max * 1.01:
        i = int(np.argmax(kappa))
        bad.append(f"curvature {k_worst:.3f} 1/m > {kappa_max:.3f} between poses {i} and "
                   f"{i + 1}")
    c_worst = float(off_deg.max())
    if c_worst > 1.0:
        i = int(np.argmax(off_deg))
        bad.append(f"chord {c_worst:.2f} deg off the heading between poses {i} and {i + 1}")
    s_worst = float(arc.max())
    if s_worst > step_m * (1.0 + 1e-6):
        bad.append(f"spacing {s_worst:.4f} m > {step_m:g} m")
    spread = 0.0
    cuts = np.nonzero(dirs[2:] != dirs[1:-1])[0] + 1
    for a, b in zip([0, *cuts.tolist()], [*cuts.tolist(), len(path) - 1], strict=True):
        steps = arc[a:b]
        if len(steps) >= 2:
            inner = steps[:-1]
            spread = max(spread, float((inner.max() - inner.min()) / max(inner.max(), 1e-12)),
                         float(max(0.0, steps[-1] - inner.max()) / max(inner.max(), 1e-12)))
    if spread > 0.01:
        bad.append(f"spacing not uniform within a piece (spread {100 * spread:.1f} %)")
    return tuple(bad), k_worst, c_worst, s_worst, spread


@settings(max_examples=400)
@given(case=_arc_paths(), step=st.sampled_from([0.25, 0.1, 0.05]),
       kappa_max=st.sampled_from([0.5, 0.36, 0.2]), bad_sign=st.booleans(),
       even=st.booleans())
def test_check_path_reductions_give_numpys_verdicts(case: tuple[np.ndarray, np.ndarray],
                                                    step: float, kappa_max: float,
                                                    bad_sign: bool, even: bool) -> None:
    from hybrid_planner.planning.consistency import check_path, resample_path

    path, dirs = case
    if even:  # respaced: mostly consistent paths, so that both verdicts occur
        path, dirs = resample_path(path, dirs, step)
    assume(len(path) >= 2)  # else "fewer than two poses", before any reduction
    dirs = dirs.copy()
    if bad_sign:
        dirs[len(dirs) // 2] = 0.5
    got = check_path(path, dirs, path[0], path[-1] + [0.0, 1e-7 if bad_sign else 0.0, 0.0],
                     kappa_max, step)
    want = _numpy_check_path(path, dirs, path[0],
                             path[-1] + [0.0, 1e-7 if bad_sign else 0.0, 0.0], kappa_max, step)
    assert (got.violations, got.max_curvature, got.max_chord_deg, got.max_spacing_m,
            got.max_spacing_spread) == want
