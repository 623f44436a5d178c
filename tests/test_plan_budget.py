"""One real-time budget per plan call of the closed loop (sim/ladder.py ``PlanBudget``).

Every stage and every retry of a plan call (the start/goal pairs of Fig. 4, the rungs of the
margin ladder, the reverse alternative to a long loop, the planner's smoothing) runs inside
what is left of one budget. Tested with a fake clock whose time only moves when a fake planner
says so (or, for the planner's own smoothing gate, jumps past the deadline at a chosen point):
no test here depends on how fast the machine is."""

from __future__ import annotations

import time
import types
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

import hybrid_planner.planning.planner as planner_module
import hybrid_planner.sim.ladder as ladder_module
from hybrid_planner.evaluation.campaign import simulate_kwargs
from hybrid_planner.geometry import Pose
from hybrid_planner.planning import (
    FailureReason,
    PlannerParams,
    PlanningProblem,
    PlanResult,
    PlanStatus,
    warm_up,
)
from hybrid_planner.scenario.generate import generate_scenario
from hybrid_planner.sim.behaviour import ReplanReason
from hybrid_planner.sim.ladder import LadderParams, MarginLadder, PlanBudget
from hybrid_planner.sim.loop import ClosedLoop


class FakeClock:
    """A clock that stands still until ``advance``."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now

    def advance(self, dt: float) -> None:
        self.now += dt


class FakePlanner:
    """Stands in for ``plan_path``: records the time limit each run got and what was left of
    the budget then, spends ``cost_s`` of the fake clock (at most its limit, as the planner
    ends at its deadline) and answers the next of ``statuses`` (the last one repeated)."""

    def __init__(self, clock: FakeClock, budget: Callable[[], PlanBudget | None],
                 cost_s: float | list[float], statuses: list[PlanStatus],
                 length_m: float = 5.0, tag: Callable[[], float] | None = None) -> None:
        self.clock, self.budget, self.statuses = clock, budget, statuses
        self.tag = tag
        self.tags: list[float] = []  # tag() at each call (the loop's time)
        self.costs = cost_s if isinstance(cost_s, list) else [cost_s]
        self.length_m = length_m
        self.calls: list[tuple[float, float | None]] = []  # (time limit, left at the call)

    def __call__(self, problem: PlanningProblem, params: PlannerParams) -> PlanResult:
        b = self.budget()
        self.calls.append((params.time_limit_s, None if b is None else b.left_s()))
        if self.tag is not None:
            self.tags.append(self.tag())
        k = len(self.calls) - 1
        cost = min(self.costs[min(k, len(self.costs) - 1)], params.time_limit_s)
        self.clock.advance(cost)
        status = self.statuses[min(k, len(self.statuses) - 1)]
        if status is PlanStatus.FOUND:
            s, g = problem.start, problem.goal
            path = np.array([[s.x, s.y, s.yaw], [g.x, g.y, g.yaw]])
            return PlanResult(status=status, path=path, directions=np.ones(2),
                              length_m=self.length_m, plan_time_s=cost)
        reason = {PlanStatus.TIMEOUT: FailureReason.DEADLINE,
                  PlanStatus.NO_PATH: FailureReason.SEARCH_EXHAUSTED}.get(status)
        return PlanResult(status=status, plan_time_s=cost, reason=reason)


def _problem() -> PlanningProblem:
    return PlanningProblem(start=Pose(2.0, 5.0, 0.0), goal=Pose(14.0, 5.0, 0.0),
                           bounds=(0.0, 0.0, 16.0, 10.0))


def test_budget_counts_down_on_its_clock_and_refuses_a_bad_limit() -> None:
    clock, cpu = FakeClock(), FakeClock()
    b = PlanBudget(0.8, clock, cpu)
    assert b.elapsed_s() == 0.0 and b.left_s() == 0.8 and b.allows(0.05)
    clock.advance(0.5)
    cpu.advance(0.2)
    assert b.elapsed_s() == pytest.approx(0.5) and b.left_s() == pytest.approx(0.3)
    assert b.cpu_s() == pytest.approx(0.2)
    clock.advance(0.26)
    assert not b.allows(0.05) and b.allows(0.0)
    clock.advance(1.0)
    assert b.left_s() == 0.0 and not b.allows(0.0)
    with pytest.raises(ValueError, match="limit_s"):
        PlanBudget(0.0)


def test_every_rung_of_the_ladder_gets_only_what_is_left(monkeypatch: pytest.MonkeyPatch
                                                         ) -> None:
    """INVALID_START, then the fallback rung, then the start rung: each run's time limit is
    what is left of the one budget; with time enough for all three, all three run."""
    clock = FakeClock()
    budget = PlanBudget(0.8, clock)
    fake = FakePlanner(clock, lambda: budget, 0.1, [PlanStatus.INVALID_START])
    monkeypatch.setattr(ladder_module, "plan_path", fake)
    out = MarginLadder(PlannerParams().replace(time_limit_s=0.8), LadderParams()).plan(
        _problem(), budget=budget)
    assert [round(c[0], 6) for c in fake.calls] == [0.8, 0.7, 0.6]
    assert all(limit <= left + 1e-12 for limit, left in fake.calls if left is not None)
    assert out.result.status is PlanStatus.INVALID_START and out.thin
    assert budget.elapsed_s() == pytest.approx(0.3)


def test_a_rung_is_not_started_once_the_budget_is_spent(monkeypatch: pytest.MonkeyPatch
                                                        ) -> None:
    clock = FakeClock()
    budget = PlanBudget(0.8, clock)
    lp = LadderParams()
    # the first run ends with less than min_budget_s left: no fallback rung
    fake = FakePlanner(clock, lambda: budget, 0.8 - lp.min_budget_s + 0.01,
                       [PlanStatus.INVALID_START])
    monkeypatch.setattr(ladder_module, "plan_path", fake)
    ladder = MarginLadder(PlannerParams().replace(time_limit_s=0.8), lp)
    out = ladder.plan(_problem(), budget=budget)
    assert len(fake.calls) == 1 and not out.thin
    # the last resort (standing long, NO_PATH) is held to the same budget
    clock2 = FakeClock()
    budget2 = PlanBudget(0.8, clock2)
    fake2 = FakePlanner(clock2, lambda: budget2, [0.5, 0.5], [PlanStatus.NO_PATH])
    monkeypatch.setattr(ladder_module, "plan_path", fake2)
    out2 = ladder.plan(_problem(), standing_s=10.0, budget=budget2)
    assert [round(c[0], 6) for c in fake2.calls] == [0.8, 0.3]
    assert out2.margin_m == lp.degraded_margin_m and budget2.left_s() == pytest.approx(0.0)
    # a spent budget: nothing runs at all, the answer says why
    out3 = ladder.plan(_problem(), standing_s=10.0, budget=budget2)
    assert len(fake2.calls) == 2 and out3.skipped
    assert out3.result.status is PlanStatus.TIMEOUT
    assert out3.result.reason is FailureReason.DEADLINE


def _loop(environment: str, seed: int, index: int, clock: FakeClock,
          **kw: Any) -> ClosedLoop:
    scenario = generate_scenario(environment, seed, index)
    loop = ClosedLoop(scenario, 0, **kw)
    loop.clock = clock
    loop.cpu_clock = clock
    return loop


def test_the_reverse_alternative_to_a_long_loop_shares_the_budget(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A long forward plan is weighed against a plan with reverse (ClosedLoop.detour): that
    retry runs in what is left of the same budget, and not at all when too little is left."""
    for first_cost, expect in ((0.3, [0.8, 0.5]), (0.78, [0.8])):
        clock = FakeClock()
        loop = _loop("unstructured", 5, 0, clock)
        fake = FakePlanner(clock, lambda loop=loop: loop.budget, [first_cost, 0.2],  # type: ignore[misc]
                           [PlanStatus.FOUND], length_m=500.0)
        monkeypatch.setattr(ladder_module, "plan_path", fake)
        loop.budget = loop.new_budget()
        start, goal = Pose(2.0, 5.0, 0.0), Pose(8.0, 5.0, 0.0)
        assert loop.detour(500.0, start, goal)
        loop.run_planner(start, goal, [], np.zeros((0, 2)), ReplanReason.BLOCKED)
        assert [round(c[0], 6) for c in fake.calls] == expect
        assert loop.budget.elapsed_s() <= 0.8 + 1e-9


def test_one_plan_call_of_the_loop_ends_inside_its_budget(monkeypatch: pytest.MonkeyPatch
                                                          ) -> None:
    """A semistructured drive whose every plan fails after 0.3 s (fake clock): Fig. 4's
    start/goal pairs of one call are tried only while the budget lasts, each with what is left;
    every call's recorded wall time is within the 0.8 s. Without the deadline
    (``evaluate --no-plan-deadline``: expansion budgets only) the same call tries every pair."""
    def drive(**kw: Any) -> tuple[ClosedLoop, FakePlanner]:
        clock = FakeClock()
        loop = _loop("semistructured", 5, 0, clock, **kw)
        fake = FakePlanner(clock, lambda: loop.budget, 0.3, [PlanStatus.NO_PATH],
                           tag=lambda: loop.t)
        monkeypatch.setattr(ladder_module, "plan_path", fake)
        loop.n_steps = round(6.0 / loop.dt)
        loop.run()
        return loop, fake

    loop, fake = drive()
    assert loop.call_times and max(loop.call_times) <= 0.8 + 1e-9
    assert all(limit <= left + 1e-12 for limit, left in fake.calls if left is not None)
    # planner runs per call: 0.3 + 0.3 + the 0.2 left, then nothing more starts
    runs = np.unique(fake.tags, return_counts=True)[1]
    assert runs.max() == 3
    per_call = np.unique([p.t for p in loop.plans], return_counts=True)[1]
    res = loop.result()
    assert len(res.plan_call_times_s) == len(res.plan_call_cpu_s) == len(loop.call_times)
    d = res.to_dict(include_states=False)
    assert d["plan_call_time_s"]["max"] <= 0.8 and len(d["plan_call_cpu_s"]) == len(per_call)

    sc = generate_scenario("semistructured", 5, 0)
    loose, fake_loose = drive(**{k: v for k, v in simulate_kwargs(sc, plan_deadline=False)
                                 .items() if k in ("params", "planner_params")})
    assert loose.new_budget().limit_s == 3600.0
    assert np.unique(fake_loose.tags, return_counts=True)[1].max() > 3


def test_the_planner_does_not_smooth_past_its_deadline(monkeypatch: pytest.MonkeyPatch) -> None:
    """plan_path's last long stage, smoothing, starts only inside the deadline: a path found
    as the time runs out is returned raw (still collision-free and consistent). The planner's
    clock is made to jump past the deadline as the search returns."""
    warm_up()
    box = np.array([[6.0, 3.0], [8.0, 3.0], [8.0, 5.5], [6.0, 5.5]])
    problem = PlanningProblem(start=Pose(1.0, 4.0, 0.0), goal=Pose(13.0, 4.5, 0.0),
                              bounds=(0.0, 0.0, 20.0, 10.0), obstacles=(box,))
    params = PlannerParams(time_limit_s=600.0)
    on_time = planner_module.plan_path(problem, params)
    assert on_time.found and on_time.smoothed and "smoothing_s" in on_time.timings

    jump = {"s": 0.0}
    shim = types.SimpleNamespace(perf_counter=lambda: time.perf_counter() + jump["s"])
    real_search = planner_module.run_search

    def search_then_late(*args: Any, **kw: Any) -> Any:
        out = real_search(*args, **kw)
        jump["s"] = 1000.0  # the search ended right at the deadline
        return out

    monkeypatch.setattr(planner_module, "time", shim)
    monkeypatch.setattr(planner_module, "run_search", search_then_late)
    late = planner_module.plan_path(problem, params)
    assert late.found and not late.smoothed and "smoothing_s" not in late.timings
    assert late.consistent
    np.testing.assert_array_equal(late.path, late.raw_path)
