"""The compiled / vectorised twins of the planner's per-plan glue (issue 15 item 3: set-up and
assembly time on 20 m layouts) against the plain numpy code they replace: the same bits, or
the same verdicts."""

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
from hybrid_planner.planning.collision import FootprintChecker
from hybrid_planner.planning.curves import CurvePath, arc_points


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
