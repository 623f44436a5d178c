"""Benchmark of the B-ORCA traffic (issue 6): contact-freedom and speed. Prints JSON.

1. ``encounters``: random encounters of 2-6 vehicles (head-on, crossing, overtaking) in a
   20 m x 20 m world; minimum footprint distance between any two vehicles over each run.
   Goal: no contact in any.
2. ``ego``: a non-cooperating ego drives straight through crossing traffic; the minimum
   distance to it with the default full responsibility and with 0.5.
3. ``lane``: vehicles on a 2 m lane between road boundaries: the minimum distance to the
   boundaries and the largest lateral deviation.
4. ``step_time``: one ``TrafficModel.decide`` for 10 vehicles (goal <= 1 ms), median and p95.
5. ``swaps``: 2-8 vehicles on a circle of 7 m swap sides through its middle (``circle_swap``;
   seed 0 exactly symmetric, the others rotated and perturbed), 40 s each, with the
   right-of-way layer and without it: success (every vehicle within 0.5 m of its goal),
   time until the last one arrives, minimum footprint distance (shapely), contacts.

Usage: ``python benchmarks/traffic.py [--runs 100] [--seed 0] [--steps 300] [--swap-seeds 3]``
(``--only swaps`` runs one part; ``--give-way-to-ego`` for the ego part).
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np
import shapely

from hybrid_planner.geometry import footprint_corners
from hybrid_planner.traffic import (
    HAVE_NUMBA,
    EgoObservation,
    TrafficAgent,
    TrafficModel,
    TrafficParams,
    YieldParams,
    circle_swap,
    rollout,
)
from hybrid_planner.vehicle import VehicleGeometry, VehicleState

GEOM = VehicleGeometry()
DT = 0.05


def _agent(name: str, start: np.ndarray, end: np.ndarray, speed: float) -> TrafficAgent:
    """A vehicle whose reference point (footprint centre) starts at ``start``."""
    d = end - start
    yaw = math.atan2(d[1], d[0])
    off = GEOM.center_offset
    rear = start - off * np.array([math.cos(yaw), math.sin(yaw)])
    return TrafficAgent(name, VehicleState(float(rear[0]), float(rear[1]), yaw, speed),
                        GEOM, np.stack([start, end]), speed)


def _footprint(rows: np.ndarray) -> np.ndarray:
    return footprint_corners(rows[:, 1], rows[:, 2], rows[:, 3], GEOM.length, GEOM.width,
                             GEOM.rear_overhang)


def _separated(agents: list[TrafficAgent], clearance: float = 0.3) -> bool:
    polys = shapely.polygons([GEOM.corners(a.state.x, a.state.y, a.state.yaw) for a in agents])
    for i in range(len(agents)):
        if np.any(shapely.distance(polys[i], polys[i + 1:]) < clearance):
            return False
    return True


def encounter(kind: str, count: int, rng: np.random.Generator) -> list[TrafficAgent]:
    """Random vehicles of one encounter type in [0, 20]^2, footprints apart at the start."""
    centre = np.array([10.0, 10.0])
    for _ in range(200):
        agents: list[TrafficAgent] = []
        base = offset = lateral = 0.0
        for k in range(count):
            speed = float(rng.uniform(1.0, 2.5))
            if kind == "crossing":
                ang = rng.uniform(-math.pi, math.pi)
                r = rng.uniform(6.0, 8.5)
                start = centre + r * np.array([math.cos(ang), math.sin(ang)])
                end = centre - 8.5 * np.array([math.cos(ang), math.sin(ang)])
                end += rng.normal(0.0, 0.5, 2)
            elif kind == "head-on":
                # Pairs on one line in opposite directions; lines of pairs cross at random.
                if k % 2 == 0:
                    base = rng.uniform(-math.pi, math.pi)
                    offset = rng.uniform(-3.0, 3.0)
                    lateral = rng.normal(0.0, 0.3)
                else:
                    base += math.pi
                    offset = -offset
                    lateral = -lateral + rng.normal(0.0, 0.3)
                u = np.array([math.cos(base), math.sin(base)])
                n = np.array([-u[1], u[0]])
                start = centre - 8.0 * u + (offset + lateral) * n
                end = centre + 8.0 * u + (offset + lateral) * n
            else:  # overtaking: one heading, different speeds, behind each other
                base = agents[0].state.yaw if agents else rng.uniform(-math.pi, math.pi)
                u = np.array([math.cos(base), math.sin(base)])
                n = np.array([-u[1], u[0]])
                along = -8.0 + 4.5 * k + rng.uniform(0.0, 1.0)
                lateral = rng.normal(0.0, 0.4)
                start = centre + along * u + lateral * n
                end = centre + 9.0 * u + lateral * n
                speed = float(2.5 - 0.35 * k + rng.uniform(-0.1, 0.1))
            agents.append(_agent(f"v{k}", start, end, speed))
        if _separated(agents):
            return agents
    raise RuntimeError("could not place the vehicles")


def min_distance(states: dict[str, np.ndarray], ids: list[str]) -> float:
    polys = {i: shapely.polygons(_footprint(states[i])) for i in ids}
    best = math.inf
    for a in range(len(ids)):
        for b in range(a + 1, len(ids)):
            best = min(best, float(np.min(shapely.distance(polys[ids[a]], polys[ids[b]]))))
    return best


def _stats(values: list[float]) -> dict[str, float]:
    v = np.array(values)
    return {"min": float(v.min()), "p05": float(np.percentile(v, 5)),
            "p50": float(np.median(v)), "mean": float(v.mean()), "max": float(v.max())}


def bench_encounters(runs: int, seed: int, steps: int) -> dict[str, object]:
    rng = np.random.default_rng(seed)
    kinds = ("head-on", "crossing", "overtaking")
    dists: list[float] = []
    by_kind: dict[str, list[float]] = {k: [] for k in kinds}
    relaxed = 0
    arrived = 0
    total = 0
    for r in range(runs):
        kind = kinds[r % 3]
        count = int(rng.integers(2, 7))
        agents = encounter(kind, count, rng)
        model = TrafficModel(agents, bounds=(0, 0, 20, 20))
        out = rollout(model, steps, DT)
        d = min_distance(out.states, [a.id for a in agents])
        dists.append(d)
        by_kind[kind].append(d)
        relaxed += int(np.count_nonzero(out.status))
        for a in agents:
            total += 1
            end = a.path[-1]
            last = out.states[a.id][-1]
            ref = last[1:3] + GEOM.center_offset * np.array([math.cos(last[3]), math.sin(last[3])])
            arrived += int(np.hypot(*(ref - end)) < 0.5)
    return {
        "runs": runs, "steps": steps, "dt_s": DT,
        "contacts": int(sum(d <= 0.0 for d in dists)),
        "min_footprint_distance_m": _stats(dists),
        "by_kind_min_m": {k: float(min(v)) for k, v in by_kind.items() if v},
        "relaxed_decisions": relaxed,
        "vehicles_at_path_end": f"{arrived}/{total}",
    }


def bench_ego(runs: int, seed: int, steps: int, give_way: bool = False) -> dict[str, object]:
    out: dict[str, object] = {}
    for resp in (1.0, 0.5):
        rng = np.random.default_rng(seed + 1)
        dists = []
        for _ in range(runs):
            agents = encounter("crossing", int(rng.integers(1, 4)), rng)
            ang = rng.uniform(-math.pi, math.pi)
            start = 10.0 + 9.0 * np.array([math.cos(ang), math.sin(ang)])
            yaw = ang + math.pi + rng.normal(0.0, 0.1)
            ego = EgoObservation(VehicleState(float(start[0]), float(start[1]), yaw, 1.5), GEOM)
            if not _separated([*agents, TrafficAgent("ego", ego.state, GEOM, np.zeros((1, 2)))]):
                continue
            model = TrafficModel(agents, params=TrafficParams(
                ego_responsibility=resp, yielding=YieldParams(give_way_to_ego=give_way)))
            res = rollout(model, steps, DT, ego=ego)
            ego_poly = shapely.polygons(_footprint(res.states["ego"]))
            d = min(float(np.min(shapely.distance(ego_poly,
                                                   shapely.polygons(_footprint(res.states[a.id])))))
                    for a in agents)
            dists.append(d)
        out[f"responsibility_{resp}"] = {"runs": len(dists),
                                         "contacts": int(sum(d <= 0 for d in dists)),
                                         "min_distance_to_ego_m": _stats(dists)}
    return out


def lane_setup(count: int, rng: np.random.Generator) -> tuple[list[TrafficAgent], list[np.ndarray]]:
    """Two 2 m lanes along x (y in [8, 10] and [10, 12]) with boundaries at 8, 10, 12 m:
    vehicles in both directions, one lane each."""
    bounds = [np.array([[0.0, y], [20.0, y]]) for y in (8.0, 10.0, 12.0)]
    agents = []
    for k in range(count):
        east = k % 2 == 0
        y = 9.0 if east else 11.0
        x0 = 1.5 + 5.0 * (k // 2) + rng.uniform(0, 0.5)
        start = np.array([x0 if east else 20.0 - x0, y])
        end = start + np.array([10.0 if east else -10.0, 0.0])
        agents.append(_agent(f"l{k}", start, end, float(rng.uniform(1.0, 2.0))))
    return agents, bounds


def bench_lane(seed: int, steps: int) -> dict[str, object]:
    rng = np.random.default_rng(seed + 2)
    agents, bounds = lane_setup(6, rng)
    model = TrafficModel(agents, boundaries=bounds)
    res = rollout(model, steps, DT)
    lines = shapely.linestrings(bounds)
    dmin = math.inf
    dev = 0.0
    for a in agents:
        polys = shapely.polygons(_footprint(res.states[a.id]))
        for line in lines:
            dmin = min(dmin, float(np.min(shapely.distance(polys, line))))
        rows = res.states[a.id]
        ref_y = rows[:, 2] + GEOM.center_offset * np.sin(rows[:, 3])
        dev = max(dev, float(np.max(np.abs(ref_y - a.path[0, 1]))))
    progress = [float(abs(res.states[a.id][-1, 1] - res.states[a.id][0, 1])) for a in agents]
    return {"vehicles": len(agents), "min_distance_to_boundaries_m": dmin,
            "max_lateral_deviation_m": dev, "min_progress_m": min(progress),
            "relaxed_decisions": int(np.count_nonzero(res.status))}


def bench_step_time(seed: int, repeats: int = 300) -> dict[str, object]:
    rng = np.random.default_rng(seed + 3)
    agents = encounter("crossing", 10, rng)
    boxes = [np.array([[3.0, 3.0], [5.0, 3.0], [5.0, 4.0], [3.0, 4.0]]),
             np.array([[15.0, 15.0], [17.0, 15.0], [17.0, 17.0], [15.0, 17.0]])]
    # Two parked boxes off the paths' crossing, one road boundary along the bottom edge.
    edge = [np.array([[0.0, 0.2], [20.0, 0.2]])]
    model = TrafficModel(agents, boxes, edge, (0, 0, 20, 20))
    states = model.initial_states()
    ego = EgoObservation(VehicleState(1.0, 1.0, 0.5, 1.5), GEOM)
    model.decide(states, ego, DT)  # compile / warm up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        model.decide(states, ego, DT)
        times.append(time.perf_counter() - t0)
    decision = model.plan(states, ego, DT)
    t = np.array(times) * 1e3
    return {"vehicles": 10, "numba": HAVE_NUMBA, "median_ms": float(np.median(t)),
            "p95_ms": float(np.percentile(t, 95)), "goal_ms": 1.0,
            "lines_per_vehicle_mean": float(decision.line_count.mean())}


def swap_scene(count: int, seed: int) -> list[TrafficAgent]:
    """Seed 0: the symmetric circle; others: rotated at random, perturbed, speed 1.5 or 2."""
    if seed == 0:
        return circle_swap(count)
    rng = np.random.default_rng(seed)
    return circle_swap(count, rotation_rad=float(rng.uniform(0, 2 * math.pi)), rng=rng,
                       speed_mps=1.5 if seed % 2 == 0 else 2.0)


def arrival_times(states: dict[str, np.ndarray], agents: list[TrafficAgent],
                  tolerance_m: float = 0.5) -> list[float]:
    """First time (s) each vehicle's footprint centre is within ``tolerance_m`` of its goal
    (``inf`` if never)."""
    out = []
    for a in agents:
        rows = states[a.id]
        centre = rows[:, 1:3] + GEOM.center_offset * np.stack([np.cos(rows[:, 3]),
                                                               np.sin(rows[:, 3])], axis=1)
        near = np.nonzero(np.hypot(*(centre - a.path[-1]).T) <= tolerance_m)[0]
        out.append(float(rows[near[0], 0]) if len(near) else math.inf)
    return out


def bench_swaps(seeds: int, steps: int = 800) -> dict[str, object]:
    out: dict[str, object] = {"duration_s": steps * DT, "seeds": seeds}
    for label, params in (("right_of_way", TrafficParams()),
                          ("plain_borca", TrafficParams(yielding=YieldParams(enabled=False)))):
        rows = []
        for count in range(2, 9):
            for seed in range(seeds):
                agents = swap_scene(count, seed)
                res = rollout(TrafficModel(agents, params=params), steps, DT)
                times = arrival_times(res.states, agents)
                d = min_distance(res.states, [a.id for a in agents])
                rows.append({"vehicles": count, "seed": seed, "success": bool(
                    np.all(np.isfinite(times))), "arrived": int(np.sum(np.isfinite(times))),
                    "resolve_s": max(times), "min_distance_m": d})
        ok = [r for r in rows if r["success"]]
        out[label] = {
            "runs": len(rows), "success": len(ok),
            "success_by_count": {str(n): sum(r["success"] for r in rows if r["vehicles"] == n)
                                 for n in range(2, 9)},
            "vehicles_arrived": f"{sum(int(r['arrived']) for r in rows)}/"
                                f"{sum(int(r['vehicles']) for r in rows)}",
            "contacts": int(sum(float(r["min_distance_m"]) <= 0.0 for r in rows)),
            "min_distance_m": float(min(float(r["min_distance_m"]) for r in rows)),
            "resolve_s_of_successes": _stats([float(r["resolve_s"]) for r in ok]) if ok else {},
            "failed": [f"{r['vehicles']}/seed{r['seed']}" for r in rows if not r["success"]],
        }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--swap-seeds", type=int, default=3)
    parser.add_argument("--give-way-to-ego", action="store_true",
                        help="the traffic gives way to the ego (YieldParams.give_way_to_ego)")
    parser.add_argument("--only", choices=("step_time", "encounters", "ego", "lane", "swaps"))
    args = parser.parse_args()
    t0 = time.perf_counter()
    parts = {
        "step_time": lambda: bench_step_time(args.seed),
        "encounters": lambda: bench_encounters(args.runs, args.seed, args.steps),
        "ego": lambda: bench_ego(max(args.runs // 4, 5), args.seed, args.steps,
                                 args.give_way_to_ego),
        "lane": lambda: bench_lane(args.seed, args.steps),
        "swaps": lambda: bench_swaps(args.swap_seeds),
    }
    result: dict[str, object] = {name: run() for name, run in parts.items()
                                 if args.only in (None, name)}
    result["wall_time_s"] = time.perf_counter() - t0
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
