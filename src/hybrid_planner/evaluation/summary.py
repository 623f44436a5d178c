"""``summary.json`` of a campaign: outcome counts, rates and plan-time percentiles.

Rates are taken over the scenarios that ran to an outcome (``count - errors``): a scenario that
crashed or hung says nothing about collisions, and counting it as collision-free would flatter
the planner. Plan-time percentiles pool every plan of every scenario (``plan_times_s`` of each
result line), linear interpolation between order statistics (numpy's default); plan-call
percentiles pool every plan call of the closed loop (``plan_call_times_s``: all the requests,
rungs and retries of one call, which share one real-time budget).
"""

from __future__ import annotations

from array import array
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

OUTCOMES = ("reached_goal", "collision", "timeout", "stopped", "error")
REAL_TIME_LIMIT_S = 1.0  # the paper's real-time bound on one plan


def plan_times(record: Mapping[str, Any], key: str = "plan_times_s") -> list[float]:
    """Every plan time (s) of one result line (``key``: ``plan_call_times_s`` for the plan
    calls); empty if it holds none."""
    values = record.get(key)
    if not isinstance(values, list):
        return []
    return [float(v) for v in values if isinstance(v, (int, float)) and not isinstance(v, bool)]


def _stats(values: Sequence[float] | np.ndarray, digits: int = 6) -> dict[str, Any]:
    if len(values) == 0:
        return {"count": 0, "mean": None, "min": None, "p50": None, "p95": None, "p99": None,
                "max": None}
    a = np.asarray(values, dtype=float)
    p50, p95, p99 = np.percentile(a, [50, 95, 99])
    return {"count": int(a.size), "mean": round(float(a.mean()), digits),
            "min": round(float(a.min()), digits),
            "p50": round(float(p50), digits), "p95": round(float(p95), digits),
            "p99": round(float(p99), digits), "max": round(float(a.max()), digits)}


def _rate(part: int, whole: int) -> float | None:
    return round(part / whole, 6) if whole else None


class SummaryBuilder:
    """:func:`summarize` one record at a time (a campaign's ``results.jsonl`` streamed): it
    keeps the counts and, for the exact percentiles, one float per plan and two per scenario
    (clearance, wall time), never the records themselves."""

    def __init__(self) -> None:
        self.counts = dict.fromkeys(OUTCOMES, 0)
        self.other = 0
        self.n = 0
        self.times = array("d")
        self.calls = array("d")
        self.clearances = array("d")
        self.walls = array("d")
        self.by_env: dict[str, SummaryBuilder] = {}

    def add(self, r: Mapping[str, Any], _nested: bool = False) -> None:
        """Count one result line."""
        outcome = r.get("outcome")
        if outcome in self.counts:
            self.counts[str(outcome)] += 1
        else:
            self.other += 1
        self.n += 1
        self.times.extend(plan_times(r))
        self.calls.extend(plan_times(r, "plan_call_times_s"))
        if r.get("outcome") != "error" and isinstance(r.get("min_clearance_m"), (int, float)):
            self.clearances.append(float(r["min_clearance_m"]))
        if isinstance(r.get("wall_time_s"), (int, float)):
            self.walls.append(float(r["wall_time_s"]))
        env = r.get("environment")
        if env and not _nested:
            self.by_env.setdefault(str(env), SummaryBuilder()).add(r, _nested=True)

    def result(self) -> dict[str, Any]:
        """The summary of every line added so far."""
        counts, n = self.counts, self.n
        ran = n - counts["error"] - self.other
        times = np.frombuffer(self.times, dtype=float)
        calls = np.frombuffer(self.calls, dtype=float)
        envs = sorted(self.by_env)
        out: dict[str, Any] = {
            "count": n,
            "reached_goal": counts["reached_goal"],
            "collisions": counts["collision"],
            "timeouts": counts["timeout"],
            "stopped": counts["stopped"],
            "errors": counts["error"] + self.other,
            "collision_free_rate": _rate(ran - counts["collision"], ran),
            "reached_goal_rate": _rate(counts["reached_goal"], ran),
            "plan_time_s": _stats(times),
            "plans_over_real_time_limit": int(np.count_nonzero(times >= REAL_TIME_LIMIT_S)),
            "plan_call_time_s": _stats(calls),
            "plan_calls_over_real_time_limit": int(np.count_nonzero(
                calls >= REAL_TIME_LIMIT_S)),
            "min_clearance_m": _stats(np.frombuffer(self.clearances, dtype=float), 4),
            "scenario_wall_time_s": _stats(np.frombuffer(self.walls, dtype=float), 4),
            "environments": envs,
        }
        if len(envs) > 1:
            out["by_environment"] = {
                env: {k: v for k, v in self.by_env[env].result().items()
                      if k not in ("environments", "by_environment")}
                for env in envs
            }
        return out


def summarize(records: Iterable[Mapping[str, Any]]) -> dict[str, Any]:
    """The summary of result lines (one per scenario), read once and not kept."""
    builder = SummaryBuilder()
    for r in records:
        builder.add(r)
    return builder.result()
