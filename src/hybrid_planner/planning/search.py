"""The modified Hybrid A* search (paper section 2.3, eqs. 5-8).

Nodes carry continuous rear-axle poses; the closed set is keyed on (cell x, cell y, heading
bin). The open list pops the smallest f = g + w h (eq. 5; the paper's "largest" is a slip), with
h = max(Dubins or Reeds-Shepp length without obstacles, holonomic Dijkstra length with
obstacles). Successors come from the precomputed primitive table, rotated into the parent's
frame. On a schedule (more often near the goal, at the latest every ``analytic_interval_max``
expansions: the paper's N_I,max) and whenever a node reaches the goal region (R_Acc,
theta_Acc), the analytic curve to the goal is tried; unlike the paper we accept it only when it
is collision-free, so a found path always ends exactly at the goal pose. When that curve fails
from a node inside the goal region (a forward-only Dubins curve needs a loop for a small lateral
offset), the paper's rule applies: the last node is set to the goal, its motion bent onto it and
checked.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..geometry import FloatArray, readonly
from . import _search_kernel as K
from .collision import FootprintChecker
from .curves import CurvePath
from .dubins import dubins_path
from .heuristic import HolonomicHeuristic
from .params import PlannerParams
from .primitives import Primitive, primitives_for
from .problem import FailureReason, PlanningProblem, PlanStatus
from .reeds_shepp import reeds_shepp_path
from .smoothing import max_curvature

_TWO_PI = 2.0 * math.pi

Pose3 = tuple[float, float, float]


@dataclass(frozen=True, eq=False)
class SearchOutcome:
    """What the search found: the node chain (poses (N, 3), primitive index per node, -1 for
    the start) and the analytic curve from its last node to the goal, or a failure status."""

    status: PlanStatus
    node_poses: FloatArray
    node_primitives: tuple[int, ...]
    curve: CurvePath | None
    expanded: int
    # The paper's rule when the analytic curve fails inside the goal region: the last node is
    # set to the goal and its motion (K, 3) bent linearly onto it (at most R_Acc, theta_Acc).
    snapped_motion: FloatArray | None
    tree: FloatArray
    closed: FloatArray
    reason: FailureReason | None = None  # how a failed search ended
    primitives: tuple[Primitive, ...] = ()  # the table the node chain refers to


def run_search(
    problem: PlanningProblem,
    params: PlannerParams,
    checker: FootprintChecker,
    holonomic: HolonomicHeuristic,
    deadline: float,
    max_expansions: int | None = None,
) -> SearchOutcome:
    """Weighted Hybrid A* from ``problem.start`` to ``problem.goal`` (both already valid).

    The loop itself is compiled (``_search_kernel.search_run``); it comes back here for the
    analytic expansions, to read the clock every ``_STEPS`` expansions, and to grow its arrays.
    ``max_expansions`` overrides ``params.max_expansions`` (a fallback pass gets what is left).
    """
    prims = primitives_for(params, problem.vehicle.wheelbase)
    radius = params.min_turning_radius(problem.vehicle.wheelbase)
    analytic: Callable[[Pose3, Pose3, float], CurvePath]
    analytic = reeds_shepp_path if params.reverse else dubins_path
    goal: Pose3 = (problem.goal.x, problem.goal.y, problem.goal.yaw)
    start: Pose3 = (problem.start.x, problem.start.y, problem.start.yaw)
    cell = params.cell_size_m
    bins = params.heading_bins
    bx0, by0, bx1, by1 = problem.bounds
    ncol = math.ceil((bx1 - bx0) / cell) + 1
    nrow = math.ceil((by1 - by0) / cell) + 1
    collision_step = params.collision_step_m
    cap_expansions = params.max_expansions if max_expansions is None else max_expansions
    kappa_limit = params.max_curvature(problem.vehicle.wheelbase) * (1.0 + 1e-6)

    scfg = np.zeros(K.S_SIZE)
    scfg[K.S_WEIGHT] = params.weight
    scfg[K.S_CELL] = cell
    scfg[K.S_BX0], scfg[K.S_BY0] = bx0, by0
    scfg[K.S_GX], scfg[K.S_GY], scfg[K.S_GYAW] = goal
    scfg[K.S_SX], scfg[K.S_SY], scfg[K.S_SYAW] = start
    scfg[K.S_GOAL_TOL2] = params.goal_tolerance_m ** 2
    scfg[K.S_GOAL_TOL] = params.goal_tolerance
    scfg[K.S_RADIUS] = radius
    scfg[K.S_DIR_CHANGE] = params.direction_change_cost_m
    scfg[K.S_STEER_CHANGE] = params.steer_change_cost_m
    scfg[K.S_MAX_STEER] = params.max_steer
    scfg[K.S_STEP] = params.step_m
    scfg[K.S_HX0], scfg[K.S_HY0] = holonomic.origin
    scfg[K.S_HCELL] = holonomic.cell
    scfg[K.S_HSLACK] = holonomic.cell * math.sqrt(0.5)  # h is the cell centre's
    scfg[K.S_COLLISION_STEP] = collision_step
    icfg = np.zeros(K.I_SIZE, dtype=np.int64)
    icfg[K.I_BINS], icfg[K.I_NCOL], icfg[K.I_NROW] = bins, ncol, nrow
    icfg[K.I_REVERSE] = int(params.reverse)
    icfg[K.I_INTERVAL] = params.analytic_interval_max
    icfg[K.I_MAX_EXPANSIONS] = cap_expansions
    table = _prim_arrays(prims, params)

    cap = 1024
    st = np.zeros(K.T_SIZE, dtype=np.int64)
    nodes = np.empty((cap, 4))
    links = np.empty((cap, 2), dtype=np.int64)
    hf = np.empty((cap, 2))
    hn = np.empty(cap, dtype=np.int64)
    order = np.empty(cap, dtype=np.int64)
    n_keys = ncol * nrow * bins
    closed = np.zeros(n_keys, dtype=np.bool_)
    best_g = np.full(n_keys, np.inf)
    hdist = holonomic.distance
    K.search_init(st, nodes, links, hf, hn, best_g, scfg, icfg, hdist)

    def try_analytic(pose: Pose3) -> CurvePath | None:
        curve = analytic(pose, goal, radius)
        poses, _ = curve.sample(pose, collision_step)
        return curve if checker.motion_free(poses) else None

    def snap_motion(node: int) -> FloatArray | None:
        par = int(links[node, 0])
        px, py, pyaw = nodes[par, :3]
        local = prims[int(links[node, 1])].samples
        c, s = math.cos(pyaw), math.sin(pyaw)
        world = np.stack([px + c * local[:, 0] - s * local[:, 1],
                          py + s * local[:, 0] + c * local[:, 1], pyaw + local[:, 2]], axis=1)
        err = np.array([goal[0] - nodes[node, 0], goal[1] - nodes[node, 1],
                        (goal[2] - nodes[node, 2] + math.pi) % _TWO_PI - math.pi])
        world += np.linspace(1.0 / len(world), 1.0, len(world))[:, None] * err
        # The bent motion must stay drivable: at most kappa_max (discrete curvature).
        # A point one step behind the parent along its heading measures the kink there too.
        sign = prims[int(links[node, 1])].direction * collision_step
        back = nodes[par, :2] - sign * np.array([math.cos(pyaw), math.sin(pyaw)])
        if max_curvature(np.vstack([back, nodes[par, :2], world[:, :2]])) > kappa_limit:
            return None
        return world if checker.motion_free(world) else None

    snapped: FloatArray | None = None
    status = PlanStatus.NO_PATH
    reason: FailureReason | None = FailureReason.SEARCH_EXHAUSTED
    final_node, final_curve = -1, None
    kargs = checker.kernel_args
    while True:
        code = K.search_run(st, nodes, links, hf, hn, closed, best_g, order, scfg, icfg, hdist,
                            *table, *kargs, _STEPS)
        if code == K.WANT_SHOT:
            node = int(st[K.T_PENDING])
            pose = (float(nodes[node, 0]), float(nodes[node, 1]), float(nodes[node, 2]))
            if params.reverse or st[K.T_SHOT_FREE]:
                curve = try_analytic(pose)
            else:
                curve = None  # the kernel found the Dubins curve blocked
            if curve is not None:
                final_node, final_curve = node, curve
                status, reason = PlanStatus.FOUND, None
                break
            if st[K.T_IN_GOAL] and links[node, 0] >= 0:
                motion = snap_motion(node)
                if motion is not None:
                    final_node, snapped = node, motion
                    status, reason = PlanStatus.FOUND, None
                    break
        elif code == K.FULL:
            cap *= 2
            nodes = _grown(nodes, cap)
            links = _grown(links, cap)
            hf = _grown(hf, cap)
            hn = _grown(hn, cap)
            order = _grown(order, cap)
        elif code == K.EXHAUSTED:
            break
        elif code == K.CAPPED:
            status, reason = PlanStatus.TIMEOUT, FailureReason.EXPANSION_CAP
            break
        if time.perf_counter() > deadline:
            status, reason = PlanStatus.TIMEOUT, FailureReason.DEADLINE
            break

    n_nodes = int(st[K.T_NODES])
    expanded = int(st[K.T_EXPANDED])
    all_poses = nodes[:n_nodes, :3].copy()
    par = links[:n_nodes, 0]
    child = np.nonzero(par >= 0)[0]
    tree = np.stack([all_poses[par[child], :2], all_poses[child, :2]], axis=1)
    closed_poses = all_poses[order[:expanded]]
    chain: list[int] = []
    if final_node >= 0:
        n = final_node
        while n >= 0:
            chain.append(n)
            n = int(links[n, 0])
        chain.reverse()
    return SearchOutcome(
        status=status,
        node_poses=readonly(all_poses[chain] if chain else np.zeros((0, 3))),
        node_primitives=tuple(int(links[n, 1]) for n in chain),
        curve=final_curve,
        expanded=expanded,
        snapped_motion=None if snapped is None else readonly(snapped),
        tree=readonly(tree.reshape(-1, 2, 2)),
        closed=readonly(closed_poses.reshape(-1, 3)),
        reason=reason,
        primitives=prims,
    )


_STEPS = 256  # expansions between two looks at the clock (~1 ms)


def _grown(a: np.ndarray, cap: int) -> np.ndarray:
    out = np.empty((cap, *a.shape[1:]), dtype=a.dtype)
    out[:len(a)] = a
    return out


def _prim_arrays(prims: tuple[Primitive, ...], params: PlannerParams) -> tuple[np.ndarray, ...]:
    """The primitive table as the kernel's arrays: ends (P, 3), costs (P,), directions (P,),
    steering angles (P,), samples (P, K, 3)."""
    end = np.array([[p.dx, p.dy, p.dyaw] for p in prims])
    cost = np.array([p.length_m * (params.reverse_cost if p.direction < 0 else 1.0)
                     + params.steer_cost_m * abs(p.steer) / params.max_steer for p in prims])
    direction = np.array([p.direction for p in prims], dtype=np.int64)
    steer = np.array([p.steer for p in prims])
    samples = np.ascontiguousarray(np.stack([p.samples for p in prims]))
    return end, cost, direction, steer, samples


def assemble_path(
    outcome: SearchOutcome, params: PlannerParams, wheelbase_m: float
) -> tuple[FloatArray, FloatArray]:
    """The dense raw path (M, 3) and directions (M,): every primitive's samples along the node
    chain, then the analytic curve sampled at ``collision_step_m``, ending exactly at the goal."""
    prims = outcome.primitives or primitives_for(params, wheelbase_m)
    first = outcome.node_poses[0]
    poses = [first[None, :]]
    dirs = [np.zeros(1)]
    motions = list(zip(outcome.node_poses[:-1], outcome.node_primitives[1:], strict=True))
    for i, (pose, prim_index) in enumerate(motions):
        prim = prims[prim_index]
        if outcome.snapped_motion is not None and i == len(motions) - 1:
            poses.append(np.asarray(outcome.snapped_motion))
            dirs.append(np.full(len(outcome.snapped_motion), float(prim.direction)))
            continue
        x, y, yaw = pose
        c, s = math.cos(yaw), math.sin(yaw)
        local = prim.samples
        poses.append(np.stack([x + c * local[:, 0] - s * local[:, 1],
                               y + s * local[:, 0] + c * local[:, 1],
                               yaw + local[:, 2]], axis=1))
        dirs.append(np.full(len(local), float(prim.direction)))
    if outcome.curve is not None:
        last = outcome.node_poses[-1]
        cp, cd = outcome.curve.sample((float(last[0]), float(last[1]), float(last[2])),
                                      params.collision_step_m)
        poses.append(cp[1:])
        dirs.append(cd[1:])
    path = np.concatenate(poses, axis=0)
    path[:, 2] = (path[:, 2] + math.pi) % _TWO_PI - math.pi
    directions = np.concatenate(dirs)
    directions[0] = directions[1] if len(directions) > 1 else 1.0
    # Drop repeated poses (an analytic curve from the goal itself has zero length).
    keep = np.ones(len(path), dtype=bool)
    keep[1:] = np.hypot(*np.diff(path[:, :2], axis=0).T) > 1e-9
    keep[1:] |= np.abs(np.diff(path[:, 2])) > 1e-9
    return path[keep], directions[keep]
