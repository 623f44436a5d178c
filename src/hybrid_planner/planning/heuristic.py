"""The holonomic-with-obstacles heuristic: a 2D Dijkstra "flow field" from the goal.

The paper (section 2.3, after Dolgov et al. 2008) takes h = max(non-holonomic length without
obstacles, holonomic length with obstacles). The second is the shortest 8-connected grid path
from each cell to the goal cell over the cells the rear axle can occupy. A cell is blocked only
where no rear-axle position in it can be valid: the footprint contains the disc of radius
r = min(width / 2, rear_overhang, length - rear_overhang) around the rear axle, so a valid rear
axle lies at least r + R_coll from every obstacle. Blocking by that bound, less the cell's
half diagonal and the field's own error, keeps the field an optimistic estimate, and an
infinite value at the start proves the goal unreachable (NO_PATH without a search).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..geometry import FloatArray
from . import _field
from .collision import DistanceField
from .problem import PlanningProblem


class HolonomicHeuristic:
    """Shortest obstacle-avoiding distances (m) from each cell to the goal, computed as the
    search asks for them (reverse resumable A* towards the start, ``_field.holo_value``)."""

    def __init__(self, problem: PlanningProblem, field: DistanceField, cell_m: float,
                 margin_m: float) -> None:
        x0, y0, x1, y1 = problem.bounds
        self.cell = cell_m
        self.origin = (x0, y0)
        self.nx = max(1, math.ceil((x1 - x0) / cell_m))
        self.ny = max(1, math.ceil((y1 - y0) / cell_m))
        v = problem.vehicle
        inner = min(0.5 * v.width, v.rear_overhang, v.length - v.rear_overhang) + margin_m
        slack = cell_m * math.sqrt(0.5) + 2.0 * field.resolution
        if inner - slack > field.reach:
            raise ValueError("distance field reach below the heuristic's threshold")
        hcfg = np.zeros(_field.H_SIZE)
        hcfg[_field.H_OX], hcfg[_field.H_OY] = self.origin
        hcfg[_field.H_CELL] = cell_m
        hcfg[_field.H_INNER] = inner - slack  # free where the field at the centre reaches it
        hst = np.zeros(_field.HS_SIZE, dtype=np.int64)
        hst[_field.HS_NX], hst[_field.HS_NY] = self.nx, self.ny
        hst[_field.HS_TARGET_R], hst[_field.HS_TARGET_C] = self.cell_index(problem.start.x,
                                                                           problem.start.y)
        self.kernel: tuple[Any, ...] = _field.pack_holonomic(field.fld, hcfg, hst)
        goal_rc = self.cell_index(problem.goal.x, problem.goal.y)
        _field.holo_start(self.kernel, goal_rc[0], goal_rc[1])  # the goal was validated

    @property
    def cells_closed(self) -> int:
        """Cells whose distance the reverse search has settled so far."""
        return int(_field.holo_closed(self.kernel))

    @property
    def distance(self) -> FloatArray:
        """The whole (ny, nx) grid of distances (settles every cell: for tests and figures)."""
        out = np.empty((self.ny, self.nx))
        for r in range(self.ny):
            for c in range(self.nx):
                out[r, c] = _field.holo_value(self.kernel, r, c)
        return out

    def cell_index(self, x: float, y: float) -> tuple[int, int]:
        col = min(self.nx - 1, max(0, int((x - self.origin[0]) / self.cell)))
        row = min(self.ny - 1, max(0, int((y - self.origin[1]) / self.cell)))
        return row, col

    def __call__(self, x: float, y: float) -> float:
        """Holonomic distance (m) to the goal from the cell holding (x, y); inf: unreachable."""
        col = math.floor((x - self.origin[0]) / self.cell)
        row = math.floor((y - self.origin[1]) / self.cell)
        return float(_field.holo_value(self.kernel, row, col))


def passage_reach(problem: PlanningProblem, margin_m: float, tolerance_m: float) -> float:
    """The largest distance-field value ``centre_passage`` compares with (m)."""
    return 0.5 * min(problem.vehicle.length, problem.vehicle.width) + margin_m \
        + 0.5 * tolerance_m


def centre_passage(problem: PlanningProblem, field: DistanceField, margin_m: float,
                   tolerance_m: float) -> str:
    """Whether the car's centre can travel from the start to the goal: "no" (proved
    impossible), "narrow" (only through gaps at most ``tolerance_m`` wider than the car and
    its margins, or within the grid's error of that) or "open".

    The footprint holds the disc of radius r = min(length, width) / 2 around its centre, so
    along any valid motion the centre keeps r + margin from everything: a gap narrower than
    the car plus both margins cannot be passed, whichever way the car turns (the rear-axle
    grid of ``HolonomicHeuristic`` only knows the smaller disc around the rear axle). On the
    distance field's cell centres a continuous centre path runs through 8-connected cells
    whose stored distance is at least r + margin - sqrt(2) res (the query point and the
    obstacle point each lie up to half a cell diagonal from their cell centres): if no such
    chain links the start's cell to the goal's, the goal is unreachable. With the threshold
    raised by ``tolerance_m / 2`` instead the test is no proof, but a "no" there means every
    route squeezes through a gap the car fits only with less than ``tolerance_m`` to spare.
    Each test is a best-first flood from the start's cell that stops at the goal's
    (``_field.connected``), so an open world costs about the cells along the way.
    """
    v = problem.vehicle
    radius = 0.5 * min(v.length, v.width) + margin_m
    shift = 0.5 * v.length - v.rear_overhang
    proof, wide = radius - math.sqrt(2.0) * field.resolution, radius + 0.5 * tolerance_m
    if max(proof, wide) > field.reach:
        raise ValueError("distance field reach below the passage test's threshold")
    # The cells of the car's centre at the start and at the goal (``field.cell_of`` of the
    # two points in scalar arithmetic: the same operations, without ~9 us of numpy calls).
    ox, oy, res = field.origin[0], field.origin[1], field.resolution
    cells: list[int] = []
    for pose in (problem.start, problem.goal):
        cx = pose.x + shift * math.cos(pose.yaw)
        cy = pose.y + shift * math.sin(pose.yaw)
        cells += (min(max(math.floor((cy - oy) / res), 0), field.ny - 1),
                  min(max(math.floor((cx - ox) / res), 0), field.nx - 1))
    # The cells clearing the wider threshold are a subset of those clearing the proof's
    # (the tolerance is >= 0, PlannerParams): a chain at the wider one is one at both, so an
    # open world costs one flood; otherwise the proof's threshold decides "narrow" or "no".
    if _field.connected(field.fld, wide, *cells):
        return "open"
    return "narrow" if _field.connected(field.fld, proof, *cells) else "no"
