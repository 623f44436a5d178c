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
from dataclasses import dataclass

import numpy as np

from ..geometry import FloatArray, readonly
from . import _search_kernel as K
from ._kernels import _jit
from .collision import FootprintChecker
from .curves import CurvePath
from .heuristic import HolonomicHeuristic
from .params import PlannerParams
from .primitives import Primitive, primitives_for
from .problem import FailureReason, PlanningProblem, PlanStatus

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
    goal: Pose3 = (problem.goal.x, problem.goal.y, problem.goal.yaw)
    start: Pose3 = (problem.start.x, problem.start.y, problem.start.yaw)
    cell = params.cell_size_m
    bins = params.heading_bins
    bx0, by0, bx1, by1 = problem.bounds
    ncol = math.ceil((bx1 - bx0) / cell) + 1
    nrow = math.ceil((by1 - by0) / cell) + 1
    collision_step = params.collision_step_m
    cap_expansions = params.max_expansions if max_expansions is None else max_expansions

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
    key = (id(prims), params.reverse_cost, params.steer_cost_m, params.max_steer)
    cached = _KERNEL_TABLES.get(key)
    if cached is None or cached[0] is not prims:
        if len(_KERNEL_TABLES) >= _TABLES_SIZE:
            _KERNEL_TABLES.clear()
        cached = (prims, _prim_arrays(prims, params))
        _KERNEL_TABLES[key] = cached
    table = cached[1]

    cap = 1024
    st = np.zeros(K.T_SIZE, dtype=np.int64)
    nodes = np.empty((cap, 4))
    links = np.empty((cap, 2), dtype=np.int64)
    hf = np.empty((cap, 2))
    hn = np.empty(cap, dtype=np.int64)
    order = np.empty(cap, dtype=np.int64)
    # The closed set and best g per cell (x, y, heading bin): a table twice as long as the
    # node arrays, so its memory follows the search, not the bounds.
    hkeys, hg, hclosed = K.new_cell_table(2 * cap)
    hdist = holonomic.kernel
    K.search_init(st, nodes, links, hf, hn, hkeys, hg, scfg, icfg, hdist)

    shot = np.zeros((5, 2))  # the kernel's last analytic word: (steer, signed length m) rows

    def kernel_curve(n_segments: int, r: float = radius) -> CurvePath:
        return CurvePath(tuple((int(shot[i, 0]), float(shot[i, 1]))
                               for i in range(n_segments)), r)

    def try_analytic(pose: Pose3, r: float = radius) -> CurvePath | None:
        """The analytic curve of radius ``r`` to the goal, built and checked compiled (as the
        kernel's own shots are), or None where it collides."""
        if params.reverse:
            n = K.reeds_shepp_word(*pose, *goal, r, shot)
        else:
            word = K.dubins_word(*pose, *goal, r)
            for i in range(3):
                shot[i, 0], shot[i, 1] = word[i], word[3 + i]
            n = 3
        if n < 0 or not K.curve_free(*pose, shot, n, r, collision_step, *kargs):
            return None
        return kernel_curve(n, r)

    kappa_max = params.max_curvature(problem.vehicle.wheelbase)

    def snap_motion(node: int) -> FloatArray | None:
        par = int(links[node, 0])
        parent = (float(nodes[par, 0]), float(nodes[par, 1]), float(nodes[par, 2]))
        motion = bend_onto(parent, goal, prims[int(links[node, 1])], kappa_max,
                           collision_step)
        if motion is None or not checker.motion_free(np.vstack([nodes[par, :3], motion])):
            return None
        return motion

    snapped: FloatArray | None = None
    status = PlanStatus.NO_PATH
    reason: FailureReason | None = FailureReason.SEARCH_EXHAUSTED
    final_node, final_curve = -1, None
    kargs = checker.kernel_args
    # goal_region_end: the best node inside the goal region from which nothing ends exactly
    # at the goal, and the expansion count when the first was met. The search goes on for
    # _REGION_GRACE expansions for an exact end, then (or when it ends) settles for it.
    region_node, region_error, region_since = -1, math.inf, 0
    while True:
        steps = _STEPS
        if region_node >= 0:
            steps = max(1, min(_STEPS, region_since + _REGION_GRACE - int(st[K.T_EXPANDED])))
        code = K.search_run(st, nodes, links, hf, hn, hkeys, hg, hclosed, order, scfg, icfg,
                            hdist, *table, *kargs, shot, steps)
        if code == K.WANT_SHOT:
            node = int(st[K.T_PENDING])
            pose = (float(nodes[node, 0]), float(nodes[node, 1]), float(nodes[node, 2]))
            # The kernel checked the curve (its word is in ``shot``); None: blocked.
            curve = kernel_curve(int(st[K.T_SHOT_SEGMENTS])) if st[K.T_SHOT_FREE] else None
            if curve is not None:
                final_node, final_curve = node, curve
                status, reason = PlanStatus.FOUND, None
                break
            if st[K.T_IN_GOAL]:
                # Inside the goal region the shortest curve may swing the nose out (a lane):
                # gentler curves of 2, 4 and 8 times the turning radius are still drivable.
                # From the node itself, or instead of its last motion, from its parent.
                parent_node = int(links[node, 0])
                froms = [node] if parent_node < 0 else [node, parent_node]
                for source in froms:
                    at = (float(nodes[source, 0]), float(nodes[source, 1]),
                          float(nodes[source, 2]))
                    for factor in _GENTLE_RADII:
                        curve = try_analytic(at, factor * radius)
                        if curve is not None:
                            break
                    if curve is not None:
                        break
                if curve is not None:
                    final_node, final_curve = source, curve
                    status, reason = PlanStatus.FOUND, None
                    break
            if st[K.T_IN_GOAL] and links[node, 0] >= 0:
                motion = snap_motion(node)
                if motion is not None:
                    final_node, snapped = node, motion
                    status, reason = PlanStatus.FOUND, None
                    break
            if st[K.T_IN_GOAL] and params.goal_region_end:
                # No drivable motion ends exactly at the goal from here: the path may end at
                # this node, inside the goal region (R_Acc, theta_Acc), where it really is.
                error = (math.hypot(goal[0] - pose[0], goal[1] - pose[1]) / max(
                    params.goal_tolerance_m, 1e-9) + abs(math.remainder(
                        goal[2] - pose[2], _TWO_PI)) / max(params.goal_tolerance, 1e-9))
                if region_node < 0:
                    region_since = int(st[K.T_EXPANDED])
                if error < region_error:
                    region_node, region_error = node, error
        elif code == K.FULL:
            cap *= 2
            nodes = _grown(nodes, cap)
            links = _grown(links, cap)
            hf = _grown(hf, cap)
            hn = _grown(hn, cap)
            order = _grown(order, cap)
            hkeys, hg, hclosed = K.grown_cell_table(hkeys, hg, hclosed, 2 * cap)
        ended = code in (K.EXHAUSTED, K.CAPPED) or time.perf_counter() > deadline
        if region_node >= 0 and (ended or st[K.T_EXPANDED] >= region_since + _REGION_GRACE):
            final_node = region_node
            status, reason = PlanStatus.FOUND, None
            break
        if code == K.EXHAUSTED:
            break
        if code == K.CAPPED:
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
_GENTLE_RADII = (2.0, 4.0, 8.0)  # analytic curves tried from the goal region, x R
_REGION_GRACE = 64  # expansions that may still find an exact end (goal_region_end)


_BEND_KNOTS = 5  # curvature knots of a bent last motion


@_jit
def _bent(params: np.ndarray, n: int) -> np.ndarray:
    """Poses (n + 1, 3) from the origin (heading 0) along the curve whose curvature is
    piecewise linear between ``params[:-1]`` (equally spaced knots) over the signed length
    ``params[-1]`` (negative: driven backwards); trapezoid rule (compiled: Newton calls it
    a few dozen times per bend)."""
    length = params[-1]
    m = len(params) - 1
    out = np.zeros((n + 1, 3))
    ds = length / n
    kprev = params[0]
    for i in range(1, n + 1):
        t = i / n * (m - 1)  # position among the knots
        j = min(int(t), m - 2)
        f = t - j
        k = params[j] * (1.0 - f) + params[j + 1] * f
        theta = out[i - 1, 2] + 0.5 * (kprev + k) * ds
        out[i, 0] = out[i - 1, 0] + 0.5 * (math.cos(out[i - 1, 2]) + math.cos(theta)) * ds
        out[i, 1] = out[i - 1, 1] + 0.5 * (math.sin(out[i - 1, 2]) + math.sin(theta)) * ds
        out[i, 2] = theta
        kprev = k
    return out


@_jit
def _bent_end(params: np.ndarray, n: int, moved: int, delta: float
              ) -> tuple[float, float, float]:
    """The last pose of ``_bent(params, n)`` with ``delta`` added to ``params[moved]``
    (-1: none), bit for bit (the same operations in the same order), without its array or a
    copy of the parameters; the cosine and sine of each heading once."""
    m = len(params) - 1
    length = params[m] + delta if moved == m else params[m]
    ds = length / n
    kprev = params[0] + delta if moved == 0 else params[0]
    x = y = th = 0.0
    c0, s0 = 1.0, 0.0  # cos, sin of the heading 0.0
    for i in range(1, n + 1):
        t = i / n * (m - 1)  # position among the knots
        j = min(int(t), m - 2)
        f = t - j
        a = params[j] + delta if moved == j else params[j]
        b = params[j + 1] + delta if moved == j + 1 else params[j + 1]
        k = a * (1.0 - f) + b * f
        theta = th + 0.5 * (kprev + k) * ds
        c1 = math.cos(theta)
        s1 = math.sin(theta)
        x = x + 0.5 * (c0 + c1) * ds
        y = y + 0.5 * (s0 + s1) * ds
        th = theta
        c0, s0 = c1, s1
        kprev = k
    return x, y, th


@_jit
def _bent_jacobian(params: np.ndarray, n: int, end: np.ndarray) -> np.ndarray:
    """Forward differences (3, len(params)) of the end pose of ``_bent(params, n)`` (whose
    value is ``end``), each parameter moved by 1e-7: the Jacobian of the bend's Newton steps
    in one compiled call (the same arithmetic as one ``_bent`` call per column)."""
    m = len(params)
    jac = np.empty((3, m))
    for j in range(m):
        e = _bent_end(params, n, j, 1e-7)
        for i in range(3):
            jac[i, j] = (e[i] - end[i]) / 1e-7
    return jac


@_jit
def _bent_last(params: np.ndarray, n: int) -> np.ndarray:
    """``_bent(params, n)[-1]`` (``_bent_end``)."""
    x, y, th = _bent_end(params, n, -1, 0.0)
    return np.array([x, y, th])


def bend_onto(parent: Pose3, goal: Pose3, primitive: Primitive, kappa_max: float,
              step_m: float) -> FloatArray | None:
    """The paper's rule for a node inside the goal region whose analytic curve fails: its
    motion from ``parent`` is bent to end exactly at ``goal``. Where the paper shifts the
    primitive's poses linearly (so that the car would move sideways), this bends the
    primitive's arc into a curve of piecewise linear curvature (``_BEND_KNOTS`` knots, length
    L) that ends at the goal: Gauss-Newton steps of least norm from the primitive (its
    curvature at every knot, its length), so the nearest such curve. A drivable motion whose
    headings follow its tangent: poses (K, 3) at most ``step_m / 4`` apart, or None when it
    does not converge, the length leaves [L / 2, 2 L] or the curvature exceeds ``kappa_max``."""
    c, s = math.cos(parent[2]), math.sin(parent[2])
    dx, dy = goal[0] - parent[0], goal[1] - parent[1]
    target = np.array([c * dx + s * dy, -s * dx + c * dy,
                       (goal[2] - parent[2] + math.pi) % _TWO_PI - math.pi])
    length0 = primitive.direction * primitive.length_m
    u = np.append(np.full(_BEND_KNOTS, primitive.dyaw / length0), length0)
    n = 16
    u, ok = _bend_solve(u, target, length0, kappa_max, n)
    if not ok:
        return None
    m = max(4 * n, math.ceil(abs(u[-1]) / (0.25 * step_m)))
    local = _bent(u, m)[1:]
    world = np.column_stack([parent[0] + c * local[:, 0] - s * local[:, 1],
                             parent[1] + s * local[:, 0] + c * local[:, 1],
                             parent[2] + local[:, 2]])
    world[-1] = goal
    return world


@_jit
def _bend_solve(u: np.ndarray, target: np.ndarray, length0: float, kappa_max: float,
                n: int) -> tuple[np.ndarray, bool]:
    """``bend_onto``'s parameters (knot curvatures, length) from the primitive's ``u``:
    least-norm Gauss-Newton steps (LAPACK's gelsd, as numpy's lstsq) onto ``target`` (the
    goal in the parent's frame), then, where a knot is too sharp, curvature traded between
    the knots along the constraints' null space (descent on the sum of kappa^8, a smooth
    stand-in for the largest), each step followed by projections back onto the goal with the
    step's pseudo-inverse. False: no convergence, the length left [L / 2, 2 L] or the
    curvature stays above ``kappa_max``. Compiled in one call (it was ~20 numpy calls per
    step: 0.15-0.9 ms a bend)."""
    lo, hi = 0.5 * abs(length0), 2.0 * abs(length0)
    sign = 1.0 if length0 > 0 else -1.0
    rcond = np.finfo(np.float64).eps * max(3, u.shape[0])  # numpy's lstsq default
    done = False
    for _ in range(15):
        end = _bent_last(u, n)
        r = end - target
        if np.abs(r).max() < 1e-10:
            done = True
            break
        jac = _bent_jacobian(u, n, end)
        u = u - np.linalg.lstsq(jac, r, rcond)[0]
        if not (lo <= u[-1] * sign <= hi):
            return u, False
    if not done:
        return u, False
    if np.abs(u[:-1]).max() > 2.0 * kappa_max:
        return u, False  # far too sharp: not worth the trading below
    m = u.shape[0]
    for _ in range(20):
        if np.abs(u[:-1]).max() <= kappa_max * (1.0 + 1e-6):
            break
        end = _bent_last(u, n)
        jac = _bent_jacobian(u, n, end)
        pinv = np.linalg.pinv(jac)  # once: the projections below reuse this Jacobian
        grad = np.zeros(m)
        grad[:-1] = (u[:-1] / kappa_max) ** 7
        step = (np.eye(m) - pinv @ jac) @ grad
        norm = np.abs(step[:-1]).max()
        if norm < 1e-12:
            return u, False
        u = u - 0.1 * kappa_max * step / norm
        for _ in range(5):
            r = _bent_last(u, n) - target
            if np.abs(r).max() < 1e-10:
                break
            u = u - pinv @ r
        if np.abs(_bent_last(u, n) - target).max() > 1e-8:
            return u, False
        if not (lo <= u[-1] * sign <= hi):
            return u, False
    return u, bool(np.abs(u[:-1]).max() <= kappa_max * (1.0 + 1e-6))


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
    chain, then the analytic curve sampled at ``collision_step_m``, ending exactly at the goal.
    The motions are rotated into their nodes' frames, stacked, wrapped and freed of repeated
    poses in one compiled call (``_assemble_kernel``: the same products and sums per sample as
    the numpy steps it replaced, which cost ~50 us of small calls per plan)."""
    prims = outcome.primitives or primitives_for(params, wheelbase_m)
    samples, prim_dirs = _prim_samples(prims)
    indices = list(outcome.node_primitives[1:])
    snapped = outcome.snapped_motion is not None and len(indices) > 0
    rotated = indices[:-1] if snapped else indices
    # Writable copies: a read-only array would be another compiled signature (compiled on
    # first use, inside a timed plan).
    motion = np.array(outcome.snapped_motion, dtype=float) if snapped else _NO_POSES
    motion_dir = float(prims[indices[-1]].direction) if snapped else 0.0
    curve, curve_dirs = _NO_POSES, _NO_DIRS
    if outcome.curve is not None:
        last = outcome.node_poses[-1]
        curve, curve_dirs = outcome.curve.sample(
            (float(last[0]), float(last[1]), float(last[2])), params.collision_step_m)
    path, directions = _assemble_kernel(
        np.array(outcome.node_poses, dtype=float), np.asarray(rotated, dtype=np.int64),
        samples, prim_dirs, motion, motion_dir, np.array(curve, dtype=float),
        np.array(curve_dirs, dtype=float))
    return np.asarray(path), np.asarray(directions)


_NO_POSES = np.zeros((0, 3))
_NO_DIRS = np.zeros(0)


@_jit
def _assemble_kernel(nodes: np.ndarray, rotated: np.ndarray, samples: np.ndarray,
                     prim_dirs: np.ndarray, motion: np.ndarray, motion_dir: float,
                     curve: np.ndarray, curve_dirs: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """``assemble_path``'s arithmetic: the first node, the samples (P, K, 3) of primitive
    ``rotated[i]`` rotated into node i's frame (x + c u - s v, y + s u + c v, yaw + psi), the
    bent last motion, the curve's poses after its first; headings wrapped to [-pi, pi); the
    first direction the second's; the poses that repeat the one before (< 1e-9 m and
    < 1e-9 rad) dropped."""
    n_rot = rotated.shape[0]
    k = samples.shape[1]
    n_curve = max(curve.shape[0] - 1, 0)
    total = 1 + n_rot * k + motion.shape[0] + n_curve
    path = np.empty((total, 3))
    dirs = np.empty(total)
    path[0, 0], path[0, 1], path[0, 2] = nodes[0, 0], nodes[0, 1], nodes[0, 2]
    dirs[0] = 0.0
    m = 1
    for i in range(n_rot):
        x, y, yaw = nodes[i, 0], nodes[i, 1], nodes[i, 2]
        c = math.cos(yaw)
        s = math.sin(yaw)
        p = rotated[i]
        for j in range(k):
            u = samples[p, j, 0]
            v = samples[p, j, 1]
            path[m, 0] = x + c * u - s * v
            path[m, 1] = y + s * u + c * v
            path[m, 2] = yaw + samples[p, j, 2]
            dirs[m] = prim_dirs[p]
            m += 1
    for i in range(motion.shape[0]):
        path[m, 0], path[m, 1], path[m, 2] = motion[i, 0], motion[i, 1], motion[i, 2]
        dirs[m] = motion_dir
        m += 1
    for i in range(1, curve.shape[0]):
        path[m, 0], path[m, 1], path[m, 2] = curve[i, 0], curve[i, 1], curve[i, 2]
        dirs[m] = curve_dirs[i]
        m += 1
    for i in range(total):
        path[i, 2] = (path[i, 2] + math.pi) % _TWO_PI - math.pi
    dirs[0] = dirs[1] if total > 1 else 1.0
    keep = np.ones(total, dtype=np.bool_)
    count = 1
    for i in range(1, total):
        keep[i] = (math.hypot(path[i, 0] - path[i - 1, 0], path[i, 1] - path[i - 1, 1]) > 1e-9
                   or abs(path[i, 2] - path[i - 1, 2]) > 1e-9)
        if keep[i]:
            count += 1
    out = np.empty((count, 3))
    out_dirs = np.empty(count)
    m = 0
    for i in range(total):
        if keep[i]:
            out[m, 0], out[m, 1], out[m, 2] = path[i, 0], path[i, 1], path[i, 2]
            out_dirs[m] = dirs[i]
            m += 1
    return out, out_dirs


# Per primitive table (the lru-cached tuple of ``primitive_table``, kept alive here so that
# its id stays its own): the stacked samples (P, K, 3) and directions (P,) of
# ``assemble_path``, and the kernel arrays of ``_prim_arrays`` per cost setting.
_TABLES: dict[int, tuple[tuple[Primitive, ...], FloatArray, FloatArray]] = {}
_KERNEL_TABLES: dict[tuple[int, float, float, float], tuple[tuple[Primitive, ...],
                                                          tuple[np.ndarray, ...]]] = {}
_TABLES_SIZE = 64


def _prim_samples(prims: tuple[Primitive, ...]) -> tuple[FloatArray, FloatArray]:
    got = _TABLES.get(id(prims))
    if got is None or got[0] is not prims:
        if len(_TABLES) >= _TABLES_SIZE:
            _TABLES.clear()
        got = (prims, np.stack([p.samples for p in prims]),
               np.array([float(p.direction) for p in prims]))
        _TABLES[id(prims)] = got
    return got[1], got[2]
