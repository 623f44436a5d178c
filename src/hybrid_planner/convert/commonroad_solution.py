"""The ego's driven trajectory as a CommonRoad solution, and the official solution checker.

A solution names the vehicle model and type its trajectory is checked with. We write the
kinematic single-track model (``KS``) of vehicle type 2 (BMW 320i, the ego the converter
assumes): states ``position`` (the **centre** of the vehicle: CommonRoad's reference point; our
poses are rear-axle poses, moved forward by ``b`` = 1.4227 m along the heading),
``orientation``, ``velocity`` (signed, negative when reversing) and ``steering_angle`` (from
the curvature of the driven path, ``atan(wheelbase * dyaw / ds)``), one state per CommonRoad
time step ``dt`` from the planning problem's initial time step. The closed loop runs at its own
``dt_s`` (0.05 s); its states are interpolated at the file's steps. The solution ends at the
first state that meets the CommonRoad goal (``goal.is_reached``: position region, orientation,
speed and time window), as a CommonRoad solution does (with at least two states: the checker
cannot check one). A converted scene whose goal has positions carries it as
``ego.goal_regions``, and the loop ends the drive at that first state itself; for a time-only
goal the loop drives on to its goal pose and stops there.

When the drive ends at the goal before the goal's time window opens, the ego brakes straight
ahead at 4 m/s^2 to a standstill and stands there until it does: a CommonRoad goal is met only
inside its time window. This is said in the returned notes.

``check_solution`` runs ``commonroad_dc.feasibility.solution_checker.valid_solution`` (collision
with the recorded obstacles, staying on the lanelets, reaching the goal, starting at the
initial state, dynamic feasibility) on the planning problems the solution has.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..geometry import FloatArray
from .commonroad import COMMONROAD_EGO, _quiet, read_commonroad

VEHICLE_MODEL = "KS"
VEHICLE_TYPE = "BMW_320i"  # CommonRoad vehicle type 2
COST_FUNCTION = "SM1"
STOP_DECEL_MPS2 = 4.0  # the ego's braking (VehicleLimits.max_decel_mps2) after the drive


def _require_dc(source: str) -> None:
    try:
        import commonroad_dc  # noqa: F401
    except ImportError:
        raise InputError(f"{source}: checking a CommonRoad solution needs the optional package "
                         "commonroad-drivability-checker (pip install "
                         "'hybrid-planner[commonroad]')") from None


def resample(states: FloatArray, dt: float, t_until: float | None = None) -> FloatArray:
    """Rows [t, x, y, yaw, speed] (rear axle, any step) at every multiple of ``dt`` up to the
    last time (or ``t_until``, standing at the last pose with speed 0 after the drive)."""
    s = np.asarray(states, dtype=float)
    t_end = float(s[-1, 0])
    n = math.floor(t_end / dt + 1e-6) + 1
    t = np.arange(n) * dt
    yaw = np.unwrap(s[:, 3])
    out = np.column_stack([t, np.interp(t, s[:, 0], s[:, 1]), np.interp(t, s[:, 0], s[:, 2]),
                           np.interp(t, s[:, 0], yaw), np.interp(t, s[:, 0], s[:, 4])])
    if t_until is not None and t_until > t[-1] + 1e-9:
        # brake straight ahead at STOP_DECEL to a standstill, then stand
        extra = math.ceil((t_until - t[-1]) / dt - 1e-6)
        rows = [out[-1].copy()]
        for _ in range(extra):
            tt, x, y, yaw, v = rows[-1]
            v1 = math.copysign(max(abs(v) - STOP_DECEL_MPS2 * dt, 0.0), v)
            d = 0.5 * (v + v1) * dt
            rows.append(np.array([tt + dt, x + d * math.cos(yaw), y + d * math.sin(yaw), yaw,
                                  v1]))
        out = np.vstack([out, *rows[1:]])
    return out


def steering_angles(rows: FloatArray, wheelbase: float, max_steer: float) -> FloatArray:
    """Steering angle at each row from the yaw change to the next row over the distance
    driven (the last row repeats the one before; standing rows hold the previous angle)."""
    n = len(rows)
    out = np.zeros(n)
    for k in range(n - 1):
        ds = math.hypot(rows[k + 1, 1] - rows[k, 1], rows[k + 1, 2] - rows[k, 2])
        if ds < 1e-3:
            out[k] = out[k - 1] if k > 0 else 0.0
            continue
        direction = 1.0 if rows[k, 4] + rows[k + 1, 4] >= 0.0 else -1.0
        kappa = (rows[k + 1, 3] - rows[k, 3]) / (direction * ds)
        out[k] = float(np.clip(math.atan(wheelbase * kappa), -max_steer, max_steer))
    if n >= 2:
        out[-1] = out[-2]
    return out


@dataclass(frozen=True)
class WrittenSolution:
    path: Path
    planning_problem_id: int
    states: int
    notes: tuple[str, ...]
    #: the fastest change of the written steering angle between consecutive states (rad/s);
    #: the checker bounds the steering rate only within each transition (from the state's
    #: own angle), so this tells whether the angles as a sequence keep KS's 0.4 rad/s
    max_steer_rate_rad_s: float = 0.0


def write_solution(scenario_file: str | Path, planning_problem_id: int, ego_states: FloatArray,
                   out: str | Path) -> WrittenSolution:
    """Write the ego's driven states (rows [t, x, y, yaw, speed], rear axle, t from the
    problem's initial time) as a CommonRoad KS / BMW_320i solution file."""
    source = str(scenario_file)
    cr, problems = read_commonroad(scenario_file)  # one line naming the extra when it is missing
    from commonroad.common.solution import (
        CommonRoadSolutionWriter,
        CostFunction,
        PlanningProblemSolution,
        Solution,
        VehicleModel,
        VehicleType,
    )
    from commonroad.scenario.state import KSState
    from commonroad.scenario.trajectory import Trajectory

    problem = problems.planning_problem_dict.get(planning_problem_id)
    if problem is None:
        raise InputError(f"{source}: has no planning problem {planning_problem_id}")
    dt = float(cr.dt)
    t0 = int(getattr(problem.initial_state, "time_step", 0) or 0)
    notes: list[str] = []
    t_until = None
    for g in problem.goal.state_list:
        ts = getattr(g, "time_step", None)
        if ts is not None and hasattr(ts, "start"):
            first = (int(ts.start) - t0) * dt
            if float(ego_states[-1, 0]) < first - 1e-9:
                t_until = first if t_until is None else min(t_until, first)
    if t_until is not None:
        notes.append(f"solution: the drive ends at {ego_states[-1, 0]:.1f} s; the ego then brakes "
                     f"to a stop and stands until the goal's time window opens at "
                     f"{t_until:.1f} s")
    rows = resample(ego_states, dt, t_until)
    # The checker compares orientations as numbers: continue from the initial state's branch.
    init_yaw = float(problem.initial_state.orientation)
    rows[:, 3] += 2.0 * math.pi * round((init_yaw - rows[0, 3]) / (2.0 * math.pi))
    v = COMMONROAD_EGO
    b = v.center_offset
    steer = steering_angles(rows, v.wheelbase, 1.066)  # type 2's steering limit (rad)
    states = []
    for k, (_t, x, y, yaw, speed) in enumerate(rows):
        states.append(KSState(
            position=np.array([x + b * math.cos(yaw), y + b * math.sin(yaw)]),
            orientation=float(yaw), velocity=float(speed), steering_angle=float(steer[k]),
            time_step=t0 + k))
    # A CommonRoad solution ends where it meets the goal: cut at the first state that does
    # (the loop drives on to its own goal pose and stops there).
    with _quiet():
        k_goal = next((k for k, st in enumerate(states) if problem.goal.is_reached(st)), None)
    # A trajectory has at least two states: the checker cannot check a single one (a goal
    # whose time window holds the initial time step is met by the initial state itself).
    k_end = None if k_goal is None else max(k_goal, 1)
    if k_end is not None and k_end + 1 < len(states):
        assert k_goal is not None
        notes.append(f"solution: ends at time step {t0 + k_end}; it first meets the CommonRoad "
                     f"goal at time step {t0 + k_goal}"
                     + (" (one more state: the checker needs two)" if k_end > k_goal else "")
                     + f" ({(len(states) - k_end - 1) * dt:.1f} s of the drive after it left "
                     "out)")
        states = states[:k_end + 1]
    angles = np.array([st.steering_angle for st in states], dtype=float)
    rate = float(np.abs(np.diff(angles)).max() / dt) if len(angles) > 1 else 0.0
    trajectory = Trajectory(initial_time_step=t0, state_list=states)
    pps = PlanningProblemSolution(
        planning_problem_id=planning_problem_id, vehicle_model=VehicleModel[VEHICLE_MODEL],
        vehicle_type=VehicleType[VEHICLE_TYPE], cost_function=CostFunction[COST_FUNCTION],
        trajectory=trajectory)
    solution = Solution(cr.scenario_id, [pps])
    out_path = Path(out)
    with _quiet():
        text = CommonRoadSolutionWriter(solution).dump()
    from ..fileio import atomic_write_text

    try:
        atomic_write_text(out_path, text)
    except OSError as exc:
        raise InputError(f"{out_path}: cannot write the solution ({exc.strerror})") from None
    return WrittenSolution(out_path, planning_problem_id, len(states), tuple(notes), rate)


@dataclass(frozen=True)
class Verdict:
    """The checker's answer: ``valid``, which planning problems it checked (of how many the
    file has) and, when invalid, its reason (the checker's exception, one line)."""

    valid: bool
    checked: tuple[int, ...]
    problems_in_file: int
    reason: str = ""
    #: when invalid, each of valid_solution's checks run on its own, in CHECKS' order:
    #: True passed, False failed, None could not run (the checker raised)
    checks: tuple[tuple[str, bool | None], ...] = ()

    @property
    def failed(self) -> tuple[str, ...]:
        """The checks that failed or could not run."""
        return tuple(name for name, ok in self.checks if ok is not True)


#: valid_solution's checks by what they mean (commonroad_dc's function in brackets)
CHECKS = ("goal reached (goal_reached)", "starts at the initial state "
          "(starts_at_correct_state)", "no collision with the obstacles (obstacle_collision)",
          "stays on the lanelets (boundary_collision)", "feasible for the vehicle model "
          "(solution_feasible)")


def check_solution(scenario_file: str | Path, solution_file: str | Path) -> Verdict:
    """Run CommonRoad's ``valid_solution`` on a solution file for the planning problems it
    solves (the others of the file are left out of the set, so that a file with several
    problems can be checked one drive at a time)."""
    ssrc = str(solution_file)
    _require_dc(ssrc)
    from commonroad.common.solution import CommonRoadSolutionReader

    cr, problems = read_commonroad(scenario_file)
    p = Path(solution_file)
    if not p.is_file():
        raise InputError(f"{ssrc}: no such file")
    try:
        with _quiet():
            solution = CommonRoadSolutionReader.open(str(p))
    except Exception as exc:
        text = str(exc).splitlines()[0][:160] if str(exc) else ""
        raise InputError(f"{ssrc}: not a readable CommonRoad solution ({type(exc).__name__}"
                         f"{': ' + text if text else ''})") from None
    ids = [int(i) for i in solution.planning_problem_ids]
    table = problems.planning_problem_dict
    missing = [i for i in ids if i not in table]
    if not ids or missing:
        raise InputError(f"{ssrc}: planning_problem {missing[0] if missing else '?'}: not in "
                         f"{scenario_file} (it has {', '.join(map(str, sorted(table)))})")
    if str(solution.scenario_id) != str(cr.scenario_id):
        raise InputError(f"{ssrc}: benchmark_id: {solution.scenario_id} is not the scenario "
                         f"{cr.scenario_id} of {scenario_file}")
    # The checker's triangulation (the triangle package) can crash the interpreter on some
    # maps: run it in a child process and report a crash as such.
    import json
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", __name__, str(scenario_file), str(p)],
                          capture_output=True, text=True, check=False)
    if proc.returncode != 0 or not proc.stdout.strip():
        why = (f"signal {-proc.returncode}" if proc.returncode < 0 else
               (proc.stderr.strip().splitlines() or ["no answer"])[-1][:200])
        raise InputError(f"{ssrc}: CommonRoad's solution checker crashed on this scenario "
                         f"({why})")
    answer = json.loads(proc.stdout.strip().splitlines()[-1])
    checks = tuple((name, None if ok is None else bool(ok))
                   for name, ok in zip(CHECKS, answer.get("checks", []), strict=False))
    return Verdict(bool(answer["valid"]), tuple(ids), len(table), str(answer["reason"]),
                   checks)


def _valid_solution(scenario_file: str, solution_file: str) -> dict[str, Any]:
    """valid_solution on the planning problems the solution has (in this process)."""
    from commonroad.common.solution import CommonRoadSolutionReader
    from commonroad.planning.planning_problem import PlanningProblemSet
    from commonroad_dc.feasibility.solution_checker import valid_solution

    cr, problems = read_commonroad(scenario_file)
    with _quiet():
        solution = CommonRoadSolutionReader.open(solution_file)
    table = problems.planning_problem_dict
    subset = PlanningProblemSet([table[int(i)] for i in solution.planning_problem_ids])
    try:
        with _quiet():
            ok, _results = valid_solution(cr, subset, solution)
        reason = "" if ok else "infeasible for the vehicle model"
    except Exception as exc:  # the checker raises its verdict as exceptions
        ok = False
        reason = f"{type(exc).__name__}: {' '.join(str(exc).split())[:300]}"
    return {"valid": bool(ok), "reason": reason,
            "checks": [] if ok else _each_check(cr, subset, solution)}


def _each_check(cr: Any, subset: Any, solution: Any) -> list[bool | None]:
    """valid_solution's checks one by one (it stops at the first that raises): True passed,
    False failed, None raised something other than its verdict."""
    from commonroad_dc.feasibility import solution_checker as sc

    calls = (lambda: sc.goal_reached(cr, subset, solution),
             lambda: sc.starts_at_correct_state(solution, subset),
             lambda: not sc.obstacle_collision(cr, subset, solution),
             lambda: not sc.boundary_collision(cr, subset, solution),
             lambda: all(r[0] for r in sc.solution_feasible(solution, cr.dt, subset).values()))
    out: list[bool | None] = []
    for call in calls:
        try:
            with _quiet():
                out.append(bool(call()))
        except sc.SolutionCheckerException:
            out.append(False)  # the verdict, raised
        except Exception:
            out.append(None)
    return out


def solution_vehicle() -> dict[str, Any]:
    return {"vehicle_model": VEHICLE_MODEL, "vehicle_type": VEHICLE_TYPE,
            "cost_function": COST_FUNCTION}


if __name__ == "__main__":  # the child process of check_solution
    import json
    import sys

    print(json.dumps(_valid_solution(sys.argv[1], sys.argv[2])))
