"""The closed loop's success rate on generated scenes, in the default test run.

20 generated scenes of each environment (generator seed 0, indices 0-19), each driven with
simulation seed index % 3 (so three simulation seeds between them), through the campaign
runner on two workers, without the plans' wall-clock deadline (``SimulateRunner(
plan_deadline=False)``, what ``evaluate --no-plan-deadline`` drives): every search ends by
its expansion budgets, so the drives are the same under any load, and the floors can be
what the loop reaches (with the 0.8 s deadline they had to stay one under: on the shared
machine the same drive could end differently under a different load). Asserted: no
collision, no error, and the reached-goal floors. Lower them only for a reason you write
down.

Measured without the deadline (session 5, main ce6163d plus --no-plan-deadline, at a load
average of 16): unstructured 20 of 20, semistructured 20 of 20.

Measured (docs/closed_loop.md, "Success rate"): unstructured 20 of 20 reached, semistructured
19 of 20 (semistructured-s0-0006, seed 0, a timeout waiting for an oncoming car) before the
other-lane gate landed; that drive reaches its goal since.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

import pytest

from hybrid_planner.evaluation.campaign import (
    SimulateRunner,
    Task,
    run_campaign,
    tasks_from_generator,
)

SCENES = 20
GEN_SEED = 0
SIM_SEEDS = 3
# Reached-goal floors (of SCENES): the deterministic drives' measurement.
FLOOR = {"unstructured": 20, "semistructured": 20}


def _tasks() -> list[Task]:
    tasks = []
    for env in FLOOR:
        for i, t in enumerate(tasks_from_generator(env, SCENES, GEN_SEED)):
            tasks.append(Task(name=t.name, seed=i % SIM_SEEDS, environment=env,
                              generate=t.generate))
    return tasks


@pytest.fixture(scope="module")
def records(tmp_path_factory: pytest.TempPathFactory) -> list[dict[str, Any]]:
    out: Path = tmp_path_factory.mktemp("success-rate")
    run = run_campaign(_tasks(), out, runner=SimulateRunner(plan_deadline=False), workers=2,
                       time_limit_s=300)
    return [dict(r) for r in run.records]


def test_generated_scenes_are_collision_free_and_reach_the_goal_floor(
        records: list[dict[str, Any]]) -> None:
    assert len(records) == 2 * SCENES
    assert {r["seed"] for r in records} == set(range(SIM_SEEDS))
    assert not [r for r in records if r["outcome"] == "error"], "a drive raised or hung"
    collided = sorted((r["scenario"], r["seed"]) for r in records if r["outcome"] == "collision")
    assert not collided, f"collisions: {collided}"
    reached = Counter(r["environment"] for r in records if r["outcome"] == "reached_goal")
    for env, floor in FLOOR.items():
        assert reached[env] >= floor, (env, reached[env], floor)



MORE = 100  # scenes 0..MORE-1 of each environment; the default run drives the first SCENES


@pytest.mark.slow  # 85 s on two workers at a load of 6 (slow tests are not run on CI)
def test_a_hundred_scenes_of_each_environment_are_collision_free_and_reach_the_goal(
        tmp_path: Path) -> None:
    """Scenes SCENES..MORE-1 of the same generator seed, simulation seed 0 (what ``evaluate``
    drives), without the deadline. Measured (session 7): all 80 + 80 reach their goal, no
    collision, on main 65a0610 and with the fixes since. It would not have caught the
    validation seed's semistructured-s1-0075 collision (one drive of 200 there; scenes 0-99
    of this seed were all collision-free before its fix too): a guard of the rate over more
    drives, not of that bug, whose own regression test is in test_campaign_regressions.py."""
    tasks = [t for env in FLOOR
             for t in list(tasks_from_generator(env, MORE, GEN_SEED))[SCENES:]]
    assert len(tasks) == 2 * (MORE - SCENES)
    run = run_campaign(tasks, tmp_path, runner=SimulateRunner(plan_deadline=False),
                       workers=2, time_limit_s=300)
    recs = [dict(r) for r in run.records]
    assert not [r for r in recs if r["outcome"] == "error"], "a drive raised or hung"
    collided = sorted(r["scenario"] for r in recs if r["outcome"] == "collision")
    assert not collided, f"collisions: {collided}"
    missed = sorted((r["scenario"], r["outcome"]) for r in recs
                    if r["outcome"] != "reached_goal")
    assert not missed, missed
