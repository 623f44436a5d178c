"""``plan_path``: one planner call, from the set-up of the grids to the smoothed path."""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import numpy as np

from ..geometry import FloatArray, readonly
from .collision import FootprintChecker
from .consistency import check_path, resample_path
from .heuristic import HolonomicHeuristic, centre_passage, passage_reach
from .params import PlannerParams
from .problem import FailureReason, PassRecord, PlanningProblem, PlanResult, PlanStatus
from .search import assemble_path, run_search

_RESPACE_SLACK_M = 0.1  # margin given up for the respaced poses (docs/planner.md)


def path_length(path: FloatArray) -> float:
    """Length (m) of the polyline through the path's positions."""
    if len(path) < 2:
        return 0.0
    return float(np.hypot(*np.diff(np.asarray(path)[:, :2], axis=0).T).sum())


def plan_path(problem: PlanningProblem, params: PlannerParams | None = None) -> PlanResult:
    """Plan a collision-free path for ``problem`` with the modified Hybrid A* (section 2.3)
    and smooth it (eq. 9). Never raises for an unsolvable problem: the status says why."""
    params = params or PlannerParams()
    t_start = time.perf_counter()
    deadline = t_start + params.time_limit_s
    timings: dict[str, float] = {}

    def finish(status: PlanStatus, reason: FailureReason | None = None, **kw: Any) -> PlanResult:
        total = time.perf_counter() - t_start
        return PlanResult(status=status, plan_time_s=total, timings=timings,
                          message="" if reason is None else reason.text, reason=reason, **kw)

    def fail(reason: FailureReason, **kw: Any) -> PlanResult:
        return finish(reason.status, reason, **kw)

    # The field holds obstacles and boundaries alike: only the smaller margin is sure.
    margin = min(params.safety_margin_m, params.boundary_margin_m)
    checker = FootprintChecker(problem, params.safety_margin_m, params.distance_resolution_m,
                               params.footprint_circles, params.boundary_margin_m,
                               params.sweep_tolerance_m,
                               reach_m=passage_reach(problem, margin,
                                                     params.narrow_gap_tolerance_m))
    timings["setup_rasterise_s"] = checker.field.timings["rasterise_s"]
    timings["setup_distance_s"] = checker.field.timings["distance_s"]
    start_ok = checker.pose_valid(problem.start.as_array())
    goal_ok = checker.pose_valid(problem.goal.as_array())
    timings["setup_field_s"] = time.perf_counter() - t_start
    if not start_ok:
        return fail(FailureReason.START_COLLIDES)
    if not goal_ok:
        return fail(FailureReason.GOAL_COLLIDES)

    t = time.perf_counter()
    holonomic = HolonomicHeuristic(problem, checker.field, params.heuristic_cell_m, margin)
    if math.isinf(holonomic(problem.start.x, problem.start.y)):
        timings["setup_heuristic_s"] = timings["setup_holonomic_s"] = time.perf_counter() - t
        return fail(FailureReason.HEURISTIC_PROOF)
    t1 = time.perf_counter()
    timings["setup_holonomic_s"] = t1 - t
    passage = centre_passage(problem, checker.field, margin, params.narrow_gap_tolerance_m)
    timings["setup_passage_s"] = time.perf_counter() - t1
    timings["setup_heuristic_s"] = time.perf_counter() - t
    if passage == "no":
        return fail(FailureReason.PASSAGE_PROOF)

    t = time.perf_counter()
    cap = params.max_expansions
    levels = params.search_levels()
    first_cap, first_deadline = cap, deadline
    if len(levels) > 1:
        first_cap = max(1, math.ceil(params.fallback_share * cap))
        first_deadline = t_start + params.fallback_share * params.time_limit_s
    search_params = params
    outcome = run_search(problem, params, checker, holonomic, first_deadline, first_cap)
    passes = [PassRecord(0, params.cell_size_m, outcome.expanded, outcome.reason)]
    expanded = outcome.expanded
    found_by = 0
    # The finer passes share what is left of both budgets, each taking all that remains when
    # it starts (a pass that exhausts its closed set hands the rest on to the next one), at
    # most its level's expansion_share of max_expansions.
    fallback_cap = cap - expanded
    narrow_binds = False
    if passage == "narrow":
        # Probably impassable (every route squeezes through a gap the car barely fits): the
        # finer passes get a small budget, so that a NO_PATH in the closed loop stays fast.
        narrow_cap = max(1, math.ceil(params.narrow_gap_share * cap))
        narrow_binds = narrow_cap < fallback_cap
        fallback_cap = min(fallback_cap, narrow_cap)
    fallback_used = 0
    stopped_by: FailureReason | None = None  # a budget that ended the passes before the last
    for level, level_params in enumerate(levels[1:], start=1):
        if outcome.status is PlanStatus.FOUND:
            break
        left = fallback_cap - fallback_used
        share_cap = max(1, math.ceil(params.fallback_levels[level - 1].expansion_share * cap))
        by_share = share_cap < left
        left = min(left, share_cap)
        if time.perf_counter() >= deadline:
            stopped_by = FailureReason.DEADLINE
            break
        if left <= 0:
            stopped_by = (FailureReason.NARROW_GAP_BUDGET if narrow_binds
                          else FailureReason.EXPANSION_CAP)
            break
        # The paper's primitives (40 deg per 1.42 m arc, 1 m cells) cannot thread every
        # passage, e.g. a lane change in a 4 m road: try the finer sets in the time left.
        if level == 1:
            timings["search_first_pass_s"] = time.perf_counter() - t
        search_params = level_params
        outcome = run_search(problem, search_params, checker, holonomic, deadline, left)
        expanded += outcome.expanded
        fallback_used += outcome.expanded
        passes.append(PassRecord(level, search_params.cell_size_m, outcome.expanded,
                                 outcome.reason))
        found_by = level if outcome.status is PlanStatus.FOUND else 0
        if outcome.reason is FailureReason.EXPANSION_CAP and narrow_binds and not by_share:
            outcome = dataclasses.replace(outcome, reason=FailureReason.NARROW_GAP_BUDGET)
    timings["search_s"] = time.perf_counter() - t
    debug: dict[str, Any] = {"expanded_nodes": expanded, "tree": outcome.tree,
                             "closed": outcome.closed, "fallback": found_by > 0,
                             "fallback_pass": found_by, "passes": tuple(passes)}
    wheelbase = problem.vehicle.wheelbase
    manoeuvre = False
    if outcome.status is not PlanStatus.FOUND:
        # NO_PATH only when the last pass exhausted its search space and no pass was left
        # untried for want of budget; a budget that ran out first is TIMEOUT with its reason.
        reason = stopped_by or outcome.reason or FailureReason.SEARCH_EXHAUSTED
        via = None
        if params.goal_manoeuvre and params.reverse and time.perf_counter() < deadline:
            t = time.perf_counter()
            via = _via_goal_manoeuvre(problem, params, checker, deadline, cap - expanded)
            timings["manoeuvre_s"] = time.perf_counter() - t
        if via is None:
            return fail(reason, **debug)
        raw, directions, more, passes_via = via
        manoeuvre = True
        expanded += more
        debug.update(expanded_nodes=expanded, passes=tuple(passes) + passes_via)
    else:
        raw, directions = assemble_path(outcome, search_params, wheelbase)

    spacing = params.path_spacing_m(wheelbase)
    kappa_max = params.max_curvature(wheelbase)
    start_pose = problem.start.as_array()

    def consistent(p: FloatArray, d: FloatArray) -> bool:
        return check_path(p, d, start_pose, goal_pose, kappa_max,
                          params.collision_step_m).ok

    # The path ends at the goal, or (goal_region_end) at the node inside the goal region it
    # reached: the contract holds for the pose it really ends at.
    goal_pose = raw[-1].copy()
    goal_error_m = math.hypot(raw[-1, 0] - problem.goal.x, raw[-1, 1] - problem.goal.y)
    goal_error_deg = abs(math.degrees(math.remainder(raw[-1, 2] - problem.goal.yaw, math.tau)))
    if goal_error_m < 1e-9 and goal_error_deg < 1e-7:
        goal_error_m = goal_error_deg = 0.0
    # Equal steps along the arcs; the new poses lie between checked ones (where a turning
    # car's corner may come ~0.01 m closer than at either), so check them again with that.
    even, even_dirs = resample_path(raw, directions, spacing)
    if checker.motion_free_within(even, _RESPACE_SLACK_M):
        raw, directions = even, even_dirs
    path, smoothed = raw, False
    # Smoothing only inside the deadline: a path found as the time ran out is given raw (it
    # is collision-free and consistent as it is), so that no stage runs on past the deadline.
    if params.smoothing and len(raw) > 4 and time.perf_counter() < deadline:
        from .smoothing import smooth_path

        t = time.perf_counter()
        candidate = smooth_path(raw, directions, checker, search_params, wheelbase, spacing)
        if candidate is not None and consistent(*candidate):
            (path, directions), smoothed = candidate, True
        timings["smoothing_s"] = time.perf_counter() - t
    return finish(
        PlanStatus.FOUND,
        path=readonly(path),
        directions=readonly(directions),
        length_m=path_length(path),
        raw_path=readonly(raw),
        smoothed=smoothed,
        consistent=smoothed or consistent(path, directions),
        goal_error_m=goal_error_m,
        goal_error_deg=goal_error_deg,
        manoeuvre=manoeuvre,
        **debug,
    )


def _via_goal_manoeuvre(problem: PlanningProblem, params: PlannerParams,
                        checker: FootprintChecker, deadline: float, expansions_left: int
                        ) -> tuple[FloatArray, FloatArray, int, tuple[PassRecord, ...]] | None:
    """A path that ends by leaving the goal's pocket backwards in time: the escape from the
    goal (``manoeuvre.escape_path``), driven the other way, after a search from the start to
    its outer end (the levels in turn, in the budget left). Returns the raw path, its
    directions, the expansions and the passes; None when either part fails."""
    from ..geometry import Pose
    from .manoeuvre import escape_path, reversed_path, sample_pieces

    wheelbase = problem.vehicle.wheelbase
    goal = problem.goal.as_array()
    pieces = escape_path(goal, checker, params.min_turning_radius(wheelbase),
                         params.manoeuvre_cells, params.manoeuvre_curves)
    if not pieces:
        return None
    out, out_dirs = sample_pieces(goal, pieces, params.collision_step_m)
    outer = out[-1]
    sub = dataclasses.replace(problem, goal=Pose(float(outer[0]), float(outer[1]),
                                                 float(outer[2])))
    holonomic = HolonomicHeuristic(sub, checker.field, params.heuristic_cell_m,
                                   min(params.safety_margin_m, params.boundary_margin_m))
    if math.isinf(holonomic(sub.start.x, sub.start.y)):
        return None
    expanded = 0
    passes: list[PassRecord] = []
    for level, level_params in enumerate(params.search_levels()):
        left = expansions_left - expanded
        if left <= 0 or time.perf_counter() >= deadline:
            return None
        outcome = run_search(sub, level_params, checker, holonomic, deadline, left)
        expanded += outcome.expanded
        passes.append(PassRecord(level, level_params.cell_size_m, outcome.expanded,
                                 outcome.reason))
        if outcome.status is PlanStatus.FOUND:
            break
    else:
        return None
    head, head_dirs = assemble_path(outcome, level_params, wheelbase)
    tail, tail_dirs = reversed_path(out, out_dirs)
    raw = np.concatenate([head, tail[1:]])
    directions = np.concatenate([head_dirs, tail_dirs[1:]])
    return raw, directions, expanded, tuple(passes)


def warm_up() -> None:
    """Load the compiled kernels (numba's disk cache; compiled on the very first run) and the
    lazily imported modules by planning a tiny problem forwards and in reverse, so that no
    timed planner call pays for them. Costs ~0.3 s once per process (see docs/planner.md)."""
    from ..geometry import Pose

    box = np.array([[6.0, 1.0], [7.0, 1.0], [7.0, 2.0], [6.0, 2.0]])
    problem = PlanningProblem(start=Pose(1.0, 4.0, 0.0), goal=Pose(9.0, 4.5, 0.0),
                              bounds=(0.0, 0.0, 12.0, 8.0), obstacles=(box,),
                              boundaries=(np.array([[0.0, 7.9], [12.0, 7.9]]),),
                              points=np.array([[11.0, 1.0]]))
    for reverse in (False, True):
        plan_path(problem, PlannerParams(reverse=reverse, time_limit_s=600.0))
    from .manoeuvre import escape_path

    params = PlannerParams(reverse=True)
    checker = FootprintChecker(problem, params.safety_margin_m, params.distance_resolution_m,
                               params.footprint_circles, params.boundary_margin_m,
                               params.sweep_tolerance_m)
    escape_path(problem.goal.as_array(), checker, 2.0, 8, 2)  # the manoeuvre's kernel
    checker.exact_free(problem.start.as_array())  # pose_valid's verdict on a colliding start
    from .collision import DistanceField

    # A field in lazy tiles (worlds over 250,000 cells) read further than its reach: the
    # smoother's window transform (``at_within``: _field.window_values).
    lazy = DistanceField(problem, params.distance_resolution_m, reach_m=1.0, eager=False)
    lazy.at_within(problem.start.as_array()[None, :2], 2.5)
    from .search import _bend_solve, _bent

    knots = np.array([0.4, 0.4, 0.4, 0.4, 0.4, 1.0])  # the bent last motion's kernels, with
    _bend_solve(knots, np.array([0.9, 0.3, 0.45]), 1.0, 0.2, 4)  # the curvature trading
    _bent(knots, 4)  # and its poses (bend_onto calls it from Python: ~3-15 ms to load)
    from . import _search_kernel as K

    # The goal region's gentler curves, built and checked from Python (search.try_analytic).
    shot = np.zeros((5, 2))
    word = K.dubins_word(1.0, 4.0, 0.0, 9.0, 4.5, 0.0, 2.0)
    for i in range(3):
        shot[i, 0], shot[i, 1] = word[i], word[3 + i]
    K.curve_free(1.0, 4.0, 0.0, shot, 3, 2.0, params.collision_step_m, *checker.kernel_args)
    n_rs = K.reeds_shepp_word(1.0, 4.0, 0.0, 9.0, 4.5, 0.0, 2.0, shot)
    K.curve_free(1.0, 4.0, 0.0, shot, max(n_rs, 0), 2.0, params.collision_step_m,
                 *checker.kernel_args)
    K.grown_cell_table(*K.new_cell_table(8), 16)  # a search that outgrows its node arrays
    from .smoothing import _clamped_spline, _piece_consistent, _resample_piece

    _clamped_spline(np.array([0.0, 1.0, 2.0]), np.zeros((3, 2)), 1.0, 0.0, 1.0, 0.0,
                    np.array([0.5, 2.0]))  # the smoother's spline, respacing and check
    line = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    _piece_consistent(_resample_piece(line, 0.25, 1.0), 1.0, line[0], line[1], 0.5, 0.25)
