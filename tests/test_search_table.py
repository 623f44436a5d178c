"""The search's closed set and best g per cell (issue 15): a hash table sized by the search,
not a flat array over the bounds x heading bins (93 MB at 400 m, 577 MB of best g alone at
1000 m)."""

from __future__ import annotations

import math
import time
import tracemalloc

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from hybrid_planner.geometry import Pose
from hybrid_planner.planning import PlannerParams, PlanningProblem, PlanStatus, warm_up
from hybrid_planner.planning import _search_kernel as K
from hybrid_planner.planning.collision import FootprintChecker
from hybrid_planner.planning.heuristic import HolonomicHeuristic
from hybrid_planner.planning.search import run_search


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 10**9), st.floats(0.0, 100.0),
                          st.booleans()), min_size=1, max_size=300),
       st.integers(9, 11))
def test_cell_table_keeps_every_entry_like_a_dict(entries: list[tuple[int, float, bool]],
                                                  bits: int) -> None:
    """Inserted through ``_slot`` as the search does (the smaller g kept, closed once set),
    the table holds exactly what a dict holds, and so does the grown table."""
    n = 1 << bits  # at least twice the entries, as the search keeps it
    keys, g, closed = K.new_cell_table(n)
    ref: dict[int, list[float | bool]] = {}
    for key, value, close in entries:
        j = K._slot(keys, key)
        if keys[j] != key:
            keys[j], g[j] = key, math.inf
        g[j] = min(g[j], value)
        closed[j] = closed[j] or close
        old = ref.setdefault(key, [math.inf, False])
        old[0] = min(float(old[0]), value)
        old[1] = bool(old[1]) or close

    def contents(keys: np.ndarray, g: np.ndarray, closed: np.ndarray
                 ) -> dict[int, list[float | bool]]:
        return {int(k): [float(v), bool(c)] for k, v, c in zip(keys, g, closed, strict=True)
                if k >= 0}

    assert contents(keys, g, closed) == ref
    for key in ref:
        j = K._slot(keys, key)
        assert keys[j] == key
    assert contents(*K.grown_cell_table(keys, g, closed, 2 * n)) == ref
    missing = max(ref) + 1
    assert keys[K._slot(keys, missing)] == -1


def test_search_memory_follows_the_search_not_the_bounds() -> None:
    """A short plan in a 1000 m x 1000 m world: the search allocates a few MB (numpy,
    traced), where the flat closed set and best g over the bounds took ~650 MB."""
    warm_up()
    box = np.array([[508.0, 498.0], [510.0, 498.0], [510.0, 500.5], [508.0, 500.5]])
    problem = PlanningProblem(start=Pose(500.0, 500.0, 0.0), goal=Pose(518.0, 500.0, 0.0),
                              bounds=(0.0, 0.0, 1000.0, 1000.0), obstacles=(box,))
    params = PlannerParams(time_limit_s=600.0)
    margin = min(params.safety_margin_m, params.boundary_margin_m)
    checker = FootprintChecker(problem, params.safety_margin_m, params.distance_resolution_m,
                               params.footprint_circles, params.boundary_margin_m,
                               params.sweep_tolerance_m)
    holonomic = HolonomicHeuristic(problem, checker.field, params.heuristic_cell_m, margin)
    assert math.isfinite(holonomic(500.0, 500.0))
    tracemalloc.start()
    try:
        outcome = run_search(problem, params, checker, holonomic, time.perf_counter() + 600.0)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert outcome.status is PlanStatus.FOUND
    assert outcome.expanded > 1  # the box is in the way: a real search, not one shot
    assert peak < 20e6, f"search allocated {peak / 1e6:.0f} MB"
