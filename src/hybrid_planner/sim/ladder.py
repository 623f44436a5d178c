"""The margin ladder: one planning request, tried with R_coll and then with thinner margins.

The planner keeps ``safety_margin_m`` (R_coll) around the footprint. Two situations need less:
the ego already stands closer than R_coll to something (the start is invalid: plan out with
``fallback_margin_m``), or it has stood still for ``degraded_after_s`` before a gap that R_coll
closes (a last resort with ``degraded_margin_m``). A start still invalid at the fallback
margin is retried once more with the returns that lie within that margin of the ego's own
footprint left out (the ego stands there untouched: LiDAR range noise off what it stands
beside scatters returns into any margin of a few centimetres, and no plan could ever start),
the boxes within that margin of it left out too (their farther returns stay), and
``tight_start_margin_m`` towards the bounds and road boundaries (known exactly; less where
the start itself is closer, :func:`start_map_margin`); every other return and every box
keeps the fallback margin. Every rung runs inside what is
left of the same real-time budget (:class:`PlanBudget`, one for a whole plan call of the
loop: every request, rung and retry of it). :meth:`MarginLadder.plan` returns the planner's
answer, the margin that gave it and the total planning time."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from ..geometry import polygon_distance, polygon_polyline_distance
from ..planning import (
    FailureReason,
    PlannerParams,
    PlanningProblem,
    PlanResult,
    PlanStatus,
    plan_path,
)
from .danger import box_distance


def start_map_margin(problem: PlanningProblem, margin: float) -> float:
    """The margin towards the bounds and road boundaries that the start itself keeps: at most
    ``margin``, and at most half the start footprint's clearance to them (the planner grows
    the footprint's corners by the margin along both of its axes, up to margin * sqrt(2) along
    a diagonal). A stop that the last guard ends 0.022 m from the bounds, the car turned by
    43 deg, is no valid start at 0.02 m (unstructured-s524287-0010: every plan from there was
    INVALID_START for the rest of the drive)."""
    st, g = problem.start, problem.vehicle
    fp = g.corners(st.x, st.y, st.yaw)
    x0, y0, x1, y1 = problem.bounds
    clear = float(min((fp[:, 0] - x0).min(), (x1 - fp[:, 0]).min(), (fp[:, 1] - y0).min(),
                      (y1 - fp[:, 1]).min()))
    for line in problem.boundaries:
        clear = min(clear, polygon_polyline_distance(fp, line))
    return margin if clear <= 0.0 else min(margin, 0.5 * clear)


class PlanBudget:
    """The real-time budget of one plan call of the loop, shared by everything the call does:
    every planning request (the start/goal pairs of Fig. 4, the give-way goals), every rung
    of the ladder and every retry (the reverse alternative to a long loop). It starts when
    made; each planner run gets at most what is left (the planner checks it between search
    steps and before smoothing), and nothing new starts with ``min_s`` or less left.
    ``clock`` (wall, default ``time.perf_counter``, the planner's own) and ``cpu_clock``
    (default ``time.process_time``) can be replaced, e.g. by a fake clock in tests."""

    def __init__(self, limit_s: float, clock: Callable[[], float] = time.perf_counter,
                 cpu_clock: Callable[[], float] = time.process_time) -> None:
        if not limit_s > 0:
            raise ValueError(f"limit_s: must be > 0, got {limit_s!r}")
        self.limit_s, self.clock, self.cpu_clock = float(limit_s), clock, cpu_clock
        self.t0, self.cpu0 = clock(), cpu_clock()

    def elapsed_s(self) -> float:
        """Wall time since the budget started."""
        return self.clock() - self.t0

    def cpu_s(self) -> float:
        """CPU time of this process since the budget started."""
        return self.cpu_clock() - self.cpu0

    def left_s(self) -> float:
        """Wall time left (0 once spent)."""
        return max(self.limit_s - self.elapsed_s(), 0.0)

    def allows(self, min_s: float) -> bool:
        """Whether more than ``min_s`` is left: enough to start one more stage."""
        return self.left_s() > min_s


def spent(margin_m: float) -> LadderResult:
    """The answer of a request that the budget did not leave time to start."""
    reason = FailureReason.DEADLINE
    return LadderResult(PlanResult(status=reason.status, reason=reason, message=reason.text),
                        margin_m, 0.0, False, skipped=True)


@dataclass(frozen=True)
class LadderParams:
    """``fallback_margin_m``: 0.05, the margin when the start is too close for R_coll.
    ``degraded_margin_m``: 0.15, the last resort's margin (0.1 met a collision at speed).
    ``degraded_after_s``: 2.0, tried only once the ego has stood still this long.
    ``optional_expansions``: 1500, the budget of an optional plan (a way round traffic the ego
    could also wait for): expansions, not wall time, so that a run stays reproducible on a busy
    machine. ``reverse_expansions``: 2000, the budget of a plan with reverse allowed (a manoeuvre
    out of a dead end is short: the suite's need at most a few hundred; a search that cannot
    find one would otherwise spend the whole wall-clock budget at every retry, and a count keeps
    the run reproducible). ``min_budget_s``: 0.05, a rung is tried only with at least this much
    time left."""

    fallback_margin_m: float = 0.05
    degraded_margin_m: float = 0.15
    degraded_after_s: float = 2.0
    optional_expansions: int = 1500
    reverse_expansions: int = 2000
    min_budget_s: float = 0.05
    tight_start_margin_m: float = 0.02  # towards the bounds and road boundaries (exact, known)
    # for a start still invalid at the fallback margin

    def __post_init__(self) -> None:
        if not 0 < self.fallback_margin_m <= self.degraded_margin_m:
            raise ValueError("fallback_margin_m/degraded_margin_m: need 0 < fallback <= degraded")
        if not self.degraded_after_s >= 0 or not self.min_budget_s >= 0:
            raise ValueError("degraded_after_s/min_budget_s: must be >= 0")
        if self.optional_expansions < 1 or self.reverse_expansions < 1:
            raise ValueError("optional_expansions/reverse_expansions: must be >= 1")
        if not 0 < self.tight_start_margin_m <= self.fallback_margin_m:
            raise ValueError("tight_start_margin_m: need 0 < tight_start_margin_m <= "
                             "fallback_margin_m")


@dataclass(frozen=True)
class LadderResult:
    result: PlanResult
    margin_m: float  # the margin of the rung that gave ``result``
    plan_time_s: float  # of all rungs tried
    thin: bool  # the margin is thinner than R_coll
    skipped: bool = False  # not planned at all: the budget was spent (``spent``)
    # the margin towards the bounds and road boundaries of the start rung that gave
    # ``result`` (None: the planner's own, every other rung)
    map_margin_m: float | None = None


class MarginLadder:
    """R_coll first, then the thin rungs (see the module docstring)."""

    def __init__(self, base: PlannerParams, p: LadderParams) -> None:
        if not p.degraded_margin_m < base.safety_margin_m and base.safety_margin_m > 0:
            # a ladder whose rungs are not thinner than R_coll would retry the same plan
            raise ValueError(f"degraded_margin_m ({p.degraded_margin_m}) must be < the "
                             f"planner's safety_margin_m ({base.safety_margin_m})")
        self.base, self.p = base, p

    def plan(self, problem: PlanningProblem, optional: bool = False,
             standing_s: float = 0.0, reverse: bool = False,
             budget: PlanBudget | None = None, start_rung: bool = True) -> LadderResult:
        """Plan ``problem``; ``optional`` plans get a small expansion budget and no last resort;
        ``standing_s`` is how long the ego has stood still; ``reverse`` allows reverse
        driving (Reeds-Shepp, the planner's reverse costs) on every rung; ``budget`` is the
        plan call's real-time budget (a new one of the base's ``time_limit_s`` when None):
        every rung gets at most what is left of it, and none starts with ``min_budget_s``
        or less left (then the answer is ``spent``). ``start_rung`` False: no start rung
        (the loop's call when a vehicle stands within the fallback margin of the start: what
        lies there is no range noise off a thing the ego stands beside untouched)."""
        p, prm = self.p, self.base
        if budget is None:
            budget = PlanBudget(prm.time_limit_s)
        if reverse:
            prm = prm.replace(reverse=True,
                              max_expansions=min(prm.max_expansions, p.reverse_expansions))
        if optional:
            prm = prm.replace(max_expansions=min(prm.max_expansions, p.optional_expansions))

        def run(pr: PlanningProblem, rung_params: PlannerParams) -> PlanResult:
            # at most what is left (the planner's limit has a floor of 1 ms)
            limit = max(min(rung_params.time_limit_s, budget.left_s()), 1e-3)
            return plan_path(pr, rung_params.replace(time_limit_s=limit))

        if not budget.allows(p.min_budget_s):
            return spent(prm.safety_margin_m)
        res = run(problem, prm)
        total, margin = res.plan_time_s, prm.safety_margin_m
        rung: float | None = None
        if res.status == PlanStatus.INVALID_START and margin > p.fallback_margin_m \
                and budget.allows(p.min_budget_s):
            rung = p.fallback_margin_m
        elif res.status in (PlanStatus.NO_PATH, PlanStatus.TIMEOUT) and not optional \
                and margin > p.degraded_margin_m and budget.allows(p.min_budget_s) \
                and standing_s >= p.degraded_after_s:
            rung = p.degraded_margin_m
        if rung is None:
            return LadderResult(res, margin, total, False)
        res = run(problem, prm.replace(safety_margin_m=rung))
        total += res.plan_time_s
        if res.status == PlanStatus.INVALID_START and rung == p.fallback_margin_m \
                and start_rung and budget.allows(p.min_budget_s):
            # Still too close at the fallback margin, where the ego stands untouched: to
            # returns within it (range noise off what it stands beside scatters them into any
            # margin of a few cm), or to the bounds / a road boundary (known exactly). Out of
            # there with those returns left out and the tight margin towards the map; every
            # other return, and every box, keeps the fallback margin (module docstring).
            st, g = problem.start, problem.vehicle
            pts = None if problem.points is None else np.asarray(problem.points, dtype=float)
            if pts is not None and len(pts):
                d = box_distance(np.array([[st.x, st.y, st.yaw]]), pts, g.length, g.width,
                                 g.rear_overhang)[0]
                pts = pts[d > rung]
            fp = g.corners(st.x, st.y, st.yaw)
            # A box (a static track's, grown from several views) that the ego stands within
            # the margin of is left out too; its returns beyond the margin stay
            # (unstructured-s980061-0018: a creep ended 0.05 m from a track box, every plan
            # from there INVALID_START).
            obstacles = tuple(o for o in problem.obstacles if polygon_distance(o, fp) > rung)
            map_margin = start_map_margin(problem, min(prm.boundary_margin_m,
                                                       p.tight_start_margin_m))
            res = run(replace(problem, points=pts, obstacles=obstacles),
                      prm.replace(safety_margin_m=rung, boundary_margin_m=map_margin))
            total += res.plan_time_s
            return LadderResult(res, rung, total, True, map_margin_m=map_margin)
        return LadderResult(res, rung, total, True)
