"""The outcome of one closed-loop run, and its ``result.json`` form (interface)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np

from ..geometry import FloatArray
from .behaviour import StopReason, Transition


class Outcome(StrEnum):
    """How a drive ended (``outcome`` of ``result.json``; the values are the interface's)."""

    REACHED_GOAL = "reached_goal"
    COLLISION = "collision"
    TIMEOUT = "timeout"  # duration_s ran out (also while waiting for traffic)
    STOPPED = "stopped"  # standing, safe, no way left with what is known (``stop_reason``)


# The fields of result.json that hold wall-clock (or CPU) times: all else is the same for a
# (scenario, seed) on any machine when the plans run without the deadline
WALL_CLOCK_FIELDS = ("wall_time_s", "plan_time_s", "plan_times_s", "plan_call_time_s",
                     "plan_call_times_s", "plan_call_cpu_s")


def direction_changes(speeds: FloatArray, stop_speed_mps: float) -> int:
    """How often the driving direction changes (forwards <-> backwards) over a speed series;
    speeds within ``stop_speed_mps`` of 0 are standing and do not count as a direction."""
    signs = np.sign(np.asarray(speeds, dtype=float))
    signs = signs[np.abs(np.asarray(speeds, dtype=float)) >= stop_speed_mps]
    return int(np.count_nonzero(signs[1:] != signs[:-1])) if len(signs) > 1 else 0


def stats(values: list[float]) -> dict[str, float | int]:
    """count, mean, p50, p95, max of a list of durations (zeros when empty)."""
    if not values:
        return {"count": 0, "mean": 0.0, "p50": 0.0, "p95": 0.0, "max": 0.0}
    a = np.asarray(values, dtype=float)
    return {
        "count": len(values),
        "mean": float(a.mean()),
        "p50": float(np.percentile(a, 50)),
        "p95": float(np.percentile(a, 95)),
        "max": float(a.max()),
    }


@dataclass(frozen=True)
class AgentTrack:
    """Every state of one agent: rows [t, x, y, yaw, speed] (s, m, m, rad, m/s), rear axle."""

    id: str
    length: float
    width: float
    rear_overhang: float
    states: FloatArray

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "length": self.length,
            "width": self.width,
            "rear_overhang": self.rear_overhang,
            "states": [[round(float(v), 6) for v in row] for row in self.states],
        }


@dataclass(frozen=True)
class Frame:
    """What the ego saw and believed at one step (for figures and the animation)."""

    t: float
    scan_points: FloatArray  # (N, 2) LiDAR hits
    boxes: tuple[FloatArray, ...]  # detected L-shape boxes, (4, 2) corners each
    path_index: int  # index into SimResult.paths of the path being followed
    behaviour: str = "follow"  # the ego's Behaviour at that step


@dataclass(frozen=True)
class PlanRecord:
    """One call of the planner during the run."""

    t: float
    reason: str  # a ReplanReason value
    status: str
    plan_time_s: float
    expanded_nodes: int
    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    tree: Any = None  # the planner's search tree, for figures
    closed: Any = None
    margin_m: float | None = None  # the planner margin that gave the answer (margin ladder)


@dataclass(frozen=True)
class SimResult:
    """Everything a run produced. ``to_dict()`` is the ``result.json`` object."""

    scenario: str
    environment: str
    seed: int
    outcome: Outcome
    collision: dict[str, Any] | None
    sim_time_s: float
    wall_time_s: float
    min_clearance_m: float
    plan_times_s: tuple[float, ...]
    path_length_m: float
    max_lateral_error_m: float
    agents: tuple[AgentTrack, ...]
    plans: tuple[PlanRecord, ...] = ()
    paths: tuple[FloatArray, ...] = ()  # every path the ego followed, (M, 3) poses
    frames: tuple[Frame, ...] = field(default=(), repr=False)
    traffic_contacts: tuple[dict[str, Any], ...] = ()
    stop_reason: StopReason | None = None  # why, when outcome is STOPPED
    behaviour: tuple[Transition, ...] = ()  # every change of the ego's Behaviour
    direction_changes: int = 0  # changes of driving direction of the ego
    # one entry per plan call of the loop (all its requests, rungs and retries, one shared
    # real-time budget): wall and CPU time; plan_times_s has one entry per request
    plan_call_times_s: tuple[float, ...] = ()
    plan_call_cpu_s: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "outcome", Outcome(self.outcome))

    @property
    def collided(self) -> bool:
        return self.outcome is Outcome.COLLISION

    @property
    def reached_goal(self) -> bool:
        return self.outcome is Outcome.REACHED_GOAL

    @property
    def replans(self) -> int:
        return len(self.plan_times_s)

    def to_dict(self, include_states: bool = True) -> dict[str, Any]:
        clearance = self.min_clearance_m
        out: dict[str, Any] = {
            "scenario": self.scenario,
            "environment": self.environment,
            "seed": self.seed,
            "outcome": self.outcome.value,
            "stop_reason": None if self.stop_reason is None else self.stop_reason.value,
            "collided": self.collided,
            "collision": self.collision,
            "reached_goal": self.reached_goal,
            "sim_time_s": round(self.sim_time_s, 6),
            "wall_time_s": round(self.wall_time_s, 6),
            "min_clearance_m": round(clearance, 6) if math.isfinite(clearance) else None,
            "replans": self.replans,
            "plan_time_s": stats(list(self.plan_times_s)),
            "plan_times_s": [round(t, 6) for t in self.plan_times_s],
            "plan_call_time_s": stats(list(self.plan_call_times_s)),
            "plan_call_times_s": [round(t, 6) for t in self.plan_call_times_s],
            "plan_call_cpu_s": [round(t, 6) for t in self.plan_call_cpu_s],
            "path_length_m": round(self.path_length_m, 6),
            "max_lateral_error_m": round(self.max_lateral_error_m, 6),
            "traffic_contacts": list(self.traffic_contacts),
            "behaviour": [tr.to_dict() for tr in self.behaviour],
            "direction_changes": self.direction_changes,
        }
        if include_states:
            out["agents"] = [a.to_dict() for a in self.agents]
        return out
