"""Collision checking of the whole vehicle footprint: a fast grid check and an exact one.

The fast check (Nav2 Smac, Ziegler & Stiller 2010) covers the footprint by ``n`` circles on its
axis and looks up an obstacle distance field, built once per planner call with one Euclidean
distance transform: O(1) per circle. The circles enclose the footprint grown by the margin
R_coll, so "all circles clear" proves the pose free. Poses the circles cannot clear are judged by
the exact check (footprint rectangle grown by R_coll against the polygons, the road boundaries,
the points and the bounds), so the search loses no narrow passage to the circles' bulge and
every returned path is verified exactly.
"""

from __future__ import annotations

import hashlib
import math
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..geometry import (
    FloatArray,
    footprint_corners,
)
from ..vehicle import VehicleGeometry
from . import _field, _kernels
from ._kernels import rectangles_touch
from .params import PlannerParams
from .problem import PlanningProblem

BoolArray = NDArray[np.bool_]
# Bound on how far a covering circle's centre moves between two poses of one checked motion
# (m; 0.25 m steps turning at most 0.125 rad move a circle 2.5 m ahead of the rear axle by
# ~0.4 m): the field is exact that far beyond the circles' lower-bound threshold.
_MOTION_SWEEP_M = 0.6


class DistanceField:
    """Distance (m) from each cell centre of a grid over the bounds (padded by obstacle cells)
    to the nearest obstacle cell: polygons (interiors and edges), boundaries, points and
    everything outside the bounds.

    Small grids (at most ``EAGER_CELLS`` cells) are computed at once, exactly everywhere.
    Larger ones in tiles when first looked up (``_field.py``): exact wherever the distance is
    at most ``reach_m``, capped at ``cap`` (>= ``reach_m``) elsewhere, so that the cost
    follows the cells the planner looks at, not the bounds. Every planner threshold lies below
    ``reach_m``; ``at_within`` reads values exact further out (the smoother's Voronoi field).
    """

    EAGER_CELLS = 250_000

    def __init__(self, problem: PlanningProblem, resolution_m: float, pad_cells: int = 3,
                 reach_m: float = 2.0, eager: bool | None = None, *,
                 geometry: tuple[np.ndarray, ...] | None = None) -> None:
        """``geometry``: ``geometry_arrays(problem)`` when the caller has them already."""
        x0, y0, x1, y1 = problem.bounds
        self.problem = problem
        self.resolution = resolution_m
        self.origin = (x0 - pad_cells * resolution_m, y0 - pad_cells * resolution_m)
        self.nx = math.ceil((x1 - x0) / resolution_m) + 2 * pad_cells
        self.ny = math.ceil((y1 - y0) / resolution_m) + 2 * pad_cells
        self._pad_cells = pad_cells
        self.eager = self.nx * self.ny <= self.EAGER_CELLS if eager is None else eager
        self.reach = reach_m
        tile = _field.TILE
        ntx, nty = math.ceil(self.nx / tile), math.ceil(self.ny / tile)
        # Cells a tile's window reaches beyond it: values up to reach_m are exact.
        pad = 0 if self.eager else math.ceil(reach_m / resolution_m) + 1
        self.cap = math.inf if self.eager else pad * resolution_m
        fcfg = np.array([*self.origin, resolution_m, self.nx, self.ny, ntx, nty, pad, self.cap,
                         *problem.bounds])  # F_OX ... F_Y1
        # The obstacle geometry in one compiled call (_field.build_geometry), kept for the
        # checkers that share this field (same geometry): the polygons as arrays (vertices,
        # each polygon's first vertex, edges, each edge's polygon, boxes), the road
        # boundaries' segments, every segment (the obstacle
        # edges first) with its bounding box, the obstacle vertices (polygons', then the
        # points) and their bounding box.
        xy, counts, bxy, bcounts, points = geometry or geometry_arrays(problem)
        (poly_start, edges, owner, poly_boxes, self.boundary_segments, segments, seg_boxes,
         self.obstacle_vertices, self.vertex_boxes, self.obstacle_box) = _field.build_geometry(
            xy, counts, bxy, bcounts, points)
        self.boundary_vertices = bxy
        self.polygons = (xy, poly_start, edges, owner, poly_boxes)
        self._boxes = (poly_boxes, seg_boxes, points)
        if self.eager:  # one window: no buckets needed
            self.fld: tuple[np.ndarray, ...] = _field.pack_eager(
                fcfg, xy, poly_start, segments, points, ntx * nty)
        else:
            # Each item in the bucket of every tile whose window its bounding box reaches.
            grow = (pad + 1) * resolution_m
            ox, oy = self.origin
            bcell = tile * resolution_m

            def buckets(boxes: FloatArray) -> tuple[np.ndarray, np.ndarray]:
                boxes = np.ascontiguousarray(boxes, dtype=float).reshape(-1, 4)
                grown = boxes + np.array([-grow, -grow, grow, grow])
                return _kernels.build_buckets(grown, ox, oy, bcell, ntx, nty)

            lists = (*buckets(poly_boxes), *buckets(seg_boxes),
                     *buckets(np.column_stack([points, points])))
            self.fld = _field.pack_field(fcfg, xy, poly_start, segments, points, ntx * nty,
                                         lists)
        t = time.perf_counter()
        self.timings = {"rasterise_s": 0.0, "distance_s": 0.0}  # at set-up (eager only)
        if self.eager:
            occ = _field.rasterise_all(self.fld)
            t1 = time.perf_counter()
            _field.transform_all(self.fld, occ)
            self.timings = {"rasterise_s": t1 - t, "distance_s": time.perf_counter() - t1}

    @property
    def tiles_computed(self) -> int:
        """Tiles computed so far (all of them for an eager field)."""
        return int(_field.tiles_done(self.fld))

    @property
    def tiles_total(self) -> int:
        return len(self.fld[0])

    @property
    def distance(self) -> FloatArray:
        """The whole (ny, nx) grid of stored values (computes every tile: for tests and
        figures, not for the planner)."""
        return np.asarray(_field.field_dense(self.fld))

    def at_within(self, points: FloatArray, reach_m: float) -> FloatArray:
        """``at``, but exact up to ``reach_m`` (capped there) even where this field stops
        short of it: one transform over the points' bounding box grown by ``reach_m`` (the
        smoother's Voronoi field reaches further than the planner's checks)."""
        pts = np.asarray(points, dtype=float)
        if self.eager or reach_m <= self.reach or pts.size == 0:
            return self.at(pts)
        row, col = self.cell_of(pts)
        r0, c0 = int(row.min()), int(col.min())
        h, w = int(row.max()) - r0 + 1, int(col.max()) - c0 + 1
        pad = math.ceil(reach_m / self.resolution) + 1
        # The items whose bounding box reaches the window grown by the pad.
        ox, oy, res = self.origin[0], self.origin[1], self.resolution
        lo = np.array([ox + (c0 - pad - 1) * res, oy + (r0 - pad - 1) * res])
        hi = np.array([ox + (c0 + w + pad + 1) * res, oy + (r0 + h + pad + 1) * res])
        poly_boxes, seg_boxes, points_xy = self._boxes

        def reaching(boxes: FloatArray) -> np.ndarray:
            keep = ((boxes[:, 2] >= lo[0]) & (boxes[:, 0] <= hi[0]) & (boxes[:, 3] >= lo[1])
                    & (boxes[:, 1] <= hi[1]))
            return np.nonzero(keep)[0].astype(np.int64)

        values = _field.window_values(self.fld, r0, c0, h, w, pad, reaching(poly_boxes),
                                      reaching(seg_boxes),
                                      reaching(np.column_stack([points_xy, points_xy])))
        return np.asarray(values[row - r0, col - c0])

    def cell_of(self, points: FloatArray) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """(row, column) indices of points, clipped into the grid (the rim is obstacle)."""
        col = np.floor((points[..., 0] - self.origin[0]) / self.resolution).astype(np.intp)
        row = np.floor((points[..., 1] - self.origin[1]) / self.resolution).astype(np.intp)
        np.clip(col, 0, self.nx - 1, out=col)
        np.clip(row, 0, self.ny - 1, out=row)
        return row, col

    def at(self, points: FloatArray) -> FloatArray:
        """Distance to the nearest obstacle at each point (..., 2), metres (capped at
        ``cap``)."""
        pts = np.ascontiguousarray(points, dtype=float)
        flat = pts.reshape(-1, 2)
        return np.asarray(_field.field_at_points(self.fld, flat)).reshape(pts.shape[:-1])


_FIELD_CACHE: dict[bytes, DistanceField] = {}
_FIELD_CACHE_SIZE = 4


def geometry_arrays(problem: PlanningProblem) -> tuple[np.ndarray, ...]:
    """The obstacle geometry as flat arrays: the polygons' vertices one polygon after the
    other (K, 2) and each one's vertex count, the same for the road boundaries, and the points
    (Q, 2; none: (0, 2)). Fresh contiguous float / int64 arrays."""
    obstacles, boundaries = problem.obstacles, problem.boundaries
    points = _contiguous(problem.points) if problem.points is not None \
        and len(problem.points) else np.zeros((0, 2))
    return (_concat(obstacles), np.array([len(o) for o in obstacles], dtype=np.int64),
            _concat(boundaries), np.array([len(b) for b in boundaries], dtype=np.int64),
            points)


def geometry_key(problem: PlanningProblem, resolution_m: float,
                 geometry: tuple[np.ndarray, ...] | None = None) -> bytes:
    """A digest of everything a distance field depends on: the bounds, the resolution and
    every obstacle, boundary and point (not the start, goal, vehicle or margins), from
    ``geometry_arrays`` (``geometry``, when the caller has them): the counts fix where each
    polygon's and polyline's vertices end, the points' count where they start."""
    xy, counts, bxy, bcounts, points = geometry or geometry_arrays(problem)
    return hashlib.blake2b(b"".join((
        np.asarray([*problem.bounds, resolution_m], dtype=float).tobytes(),
        len(counts).to_bytes(8, "little"), counts.tobytes(), xy.tobytes(),
        len(bcounts).to_bytes(8, "little"), bcounts.tobytes(), bxy.tobytes(),
        len(points).to_bytes(8, "little"), points.tobytes())), digest_size=20).digest()


def cached_field(problem: PlanningProblem, resolution_m: float,
                 reach_m: float) -> DistanceField:
    """The distance field of ``problem``'s obstacle set, reused while it does not change (the
    closed loop's margin ladder plans the same obstacles several times; a plan with the same
    obstacles but another start, goal or margin shares it): at most ``_FIELD_CACHE_SIZE``
    fields, the least recently used dropped. A cached field exact to a smaller reach is
    replaced. Its tiles, once computed, are the same for every plan on that geometry."""
    geometry = geometry_arrays(problem)
    key = geometry_key(problem, resolution_m, geometry)
    field = _FIELD_CACHE.pop(key, None)
    if field is None or field.reach < reach_m:
        field = DistanceField(problem, resolution_m, reach_m=reach_m, geometry=geometry)
    else:
        field.timings = {"rasterise_s": 0.0, "distance_s": 0.0}  # nothing computed now
    _FIELD_CACHE[key] = field  # most recently used last
    while len(_FIELD_CACHE) > _FIELD_CACHE_SIZE:
        del _FIELD_CACHE[next(iter(_FIELD_CACHE))]
    return field


def clear_field_cache() -> None:
    """Forget every cached distance field (benchmarks time cold plans)."""
    _FIELD_CACHE.clear()


class FootprintChecker:
    """Whether rear-axle poses keep the footprint, grown by ``margin_m``, clear of everything
    in the problem and inside its bounds."""

    def __init__(self, problem: PlanningProblem, margin_m: float, resolution_m: float,
                 circles: int, boundary_margin_m: float | None = None,
                 sweep_tolerance_m: float = PlannerParams().sweep_tolerance_m,
                 reach_m: float = 0.0) -> None:
        self.problem = problem
        self.vehicle: VehicleGeometry = problem.vehicle
        self.margin = margin_m
        # Road boundaries and the bounds may get a smaller margin than obstacles: a 1.5 m car
        # in the paper's 2 m lane keeps only 0.25 m to each boundary.
        self.boundary_margin = margin_m if boundary_margin_m is None else boundary_margin_m
        m_min, m_max = min(margin_m, self.boundary_margin), max(margin_m, self.boundary_margin)
        v = self.vehicle
        seg = v.length / circles
        # Circle centres on the axis, measured forward from the rear axle (m).
        self.offsets = np.array([-v.rear_overhang + seg * (i + 0.5) for i in range(circles)])
        radius = math.hypot(0.5 * seg, 0.5 * v.width)
        # A query point may lie up to half a cell diagonal from the cell centre whose distance
        # the field stores.
        self.circle_radius = radius
        self.clear_distance = radius + m_max + resolution_m * math.sqrt(0.5)
        # Exact up to every threshold of the checks, so that no decision depends on whether
        # the field was computed whole or in tiles: the circles' free / hit tests, their lower
        # bound over a motion between two poses (interval_free: (d_a + d_b - D) / 2 - radius
        # - a cell diagonal against the larger margin, D < 1 m between checked poses) and the
        # caller's (reach_m: the passage test, the heuristic).
        lower_bound = m_max + radius + resolution_m * math.sqrt(2.0) + _MOTION_SWEEP_M
        self.field = cached_field(problem, resolution_m,
                                  max(self.clear_distance, lower_bound, reach_m) + resolution_m)
        # Below these (per circle) the pose surely collides: the footprint holds the disc of
        # radius min(width / 2, distance to the nearer end) around each centre, and the true
        # distance exceeds the stored one by at most a cell diagonal.
        diag = resolution_m * math.sqrt(2.0)
        self.hit_distance = np.array([
            min(0.5 * v.width, min(o + v.rear_overhang, v.length - v.rear_overhang - o)) + m_min
            - diag for o in self.offsets.tolist()])
        field = self.field  # the same obstacles: its arrays, no copies
        _, _, obstacle_edges, edge_owner, _ = field.polygons
        self._obstacle_segments = obstacle_edges
        self._boundary_segments = field.boundary_segments
        self._obstacle_vertices = field.obstacle_vertices
        self._boundary_vertices = field.boundary_vertices
        # Even-odd point-in-polygon for all polygons at once: edge endpoints and each edge's
        # polygon, by which the crossings are counted (memory O(edges), not edges x polygons).
        self._poly_edges = self._obstacle_segments
        self._edge_owner = edge_owner
        self._n_polygons = len(problem.obstacles)
        # Between two checked poses the swept footprint may give up this much clearance
        # (_kernels.interval_free); the circles bound the clearance from below.
        self.sweep_tolerance = sweep_tolerance_m
        # Obstacle vertices and edges in 1 m buckets over the bounds, so that the exact check
        # tests only those under the footprint's bounding box.
        x0, y0, x1, y1 = problem.bounds
        bcell = 1.0
        nbx, nby = max(1, math.ceil((x1 - x0) / bcell)), max(1, math.ceil((y1 - y0) / bcell))
        # The bounding box of every obstacle edge and vertex, grown by 1e-9 m; with no
        # obstacle (+inf, -inf) a box no footprint meets.
        ob = field.obstacle_box
        # The same data for the compiled checks (_kernels.pose_free / motion_free), C_* order.
        ccfg = np.zeros(_kernels.C_SIZE)
        ccfg[:_kernels.C_OY1 + 1] = [
            self.clear_distance, *field.origin, resolution_m, v.length, v.width,
            v.rear_overhang, self.margin, self.boundary_margin, *problem.bounds, x0, y0, bcell,
            nbx, nby, sweep_tolerance_m, radius + resolution_m * math.sqrt(2.0),
            ob[0] - 1e-9, ob[1] - 1e-9, ob[2] + 1e-9, ob[3] + 1e-9]
        segs = self._obstacle_segments
        verts = self._obstacle_vertices
        seg_boxes = field._boxes[1][:len(segs)]  # the field's, obstacle edges first
        seg_start, seg_items = _kernels.build_buckets(seg_boxes, x0, y0, bcell, nbx, nby)
        vert_start, vert_items = _kernels.build_buckets(field.vertex_boxes, x0, y0, bcell,
                                                        nbx, nby)
        # (ccfg, offsets, hit_distance, field, geo, gidx): the geometry as two flat arrays
        # (_kernels.pack_geometry: fewer array arguments make each compiled call cheaper).
        self.kernel_args: tuple[Any, ...] = (
            ccfg, self.offsets, self.hit_distance, field.fld,
            *_kernels.pack_geometry(segs, verts, self._boundary_segments,
                                    self._boundary_vertices, seg_start, seg_items,
                                    vert_start, vert_items))

    # --- the fast check ---
    def circle_centres(self, poses: FloatArray) -> FloatArray:
        """Circle centres (N, n, 2) of rear-axle poses (N, 3)."""
        c, s = np.cos(poses[:, 2:3]), np.sin(poses[:, 2:3])
        return np.stack([poses[:, 0:1] + c * self.offsets, poses[:, 1:2] + s * self.offsets],
                        axis=-1)

    def surely_free(self, poses: FloatArray) -> BoolArray:
        """(N,) True where the circles prove the pose free (False: collision or unsure)."""
        d = self.field.at(self.circle_centres(poses))
        return np.asarray((d > self.clear_distance).all(axis=1))

    def classify(self, poses: FloatArray) -> tuple[BoolArray, BoolArray]:
        """(free, hit) for poses (N, 3): circles prove the pose free / in collision; poses
        that are neither need the exact check."""
        d = self.field.at(self.circle_centres(poses))
        return (np.asarray((d > self.clear_distance).all(axis=1)),
                np.asarray((d < self.hit_distance).any(axis=1)))

    def motion_free(self, poses: FloatArray) -> bool:
        """Whether every pose of a motion (N, 3) is free (exact answer, fast in open space)."""
        poses = np.ascontiguousarray(poses, dtype=float).reshape(-1, 3)
        return bool(_kernels.motion_free(poses, *self.kernel_args))

    def motion_free_within(self, poses: FloatArray, slack_m: float) -> bool:
        """``motion_free`` with both margins ``slack_m`` smaller: for poses put between poses
        this checker has passed (a respaced path), where a turning car's corner can come a
        little closer than at either (docs/planner.md)."""
        poses = np.ascontiguousarray(poses, dtype=float).reshape(-1, 3)
        ccfg, offsets, hit, *rest = self.kernel_args
        ccfg = ccfg.copy()
        ccfg[_kernels.C_MOBS] = max(0.0, ccfg[_kernels.C_MOBS] - slack_m)
        ccfg[_kernels.C_MBND] = max(0.0, ccfg[_kernels.C_MBND] - slack_m)
        return bool(_kernels.motion_free(poses, ccfg, offsets, hit - slack_m, *rest))

    def pose_valid(self, pose: FloatArray) -> bool:
        """Whether one rear-axle pose (3,) is free: the compiled check (circles, then the exact
        rectangle test; a footprint wholly inside a polygon has its circles' centres on
        occupied cells, so it is hit), and, where that finds a collision, ``exact_free``'s
        verdict (the planner's start and goal test: ~5 us instead of ~0.3 ms of numpy)."""
        pose = np.ascontiguousarray(pose, dtype=float).reshape(1, 3)
        if self.motion_free(pose):
            return True
        return bool(self.exact_free(pose)[0])

    def poses_free(self, poses: FloatArray) -> BoolArray:
        """(N,) exact answer: circles first, the exact check for the poses they cannot clear."""
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        free = self.surely_free(poses)
        unsure = np.nonzero(~free)[0]
        if len(unsure):
            free[unsure] = self.exact_free(poses[unsure])
        return free

    def all_free(self, poses: FloatArray) -> bool:
        """Whether every pose (N, 3) of a continuous motion from a valid pose is free."""
        return self.motion_free(poses)

    # --- the exact check ---
    def exact_free(self, poses: FloatArray, check_inside: bool = True) -> BoolArray:
        """(N,) whether each footprint rectangle, grown by the margin (the boundary margin
        towards road boundaries and the bounds), stays inside the bounds and touches no
        polygon, boundary or point: edge crossings and vertex containment, and, with
        ``check_inside``, a footprint wholly inside a polygon."""
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        n = len(poses)
        if n == 0:
            return np.ones(0, dtype=bool)
        v = self.vehicle
        mb = self.boundary_margin
        bc = footprint_corners(poses[:, 0], poses[:, 1], poses[:, 2], v.length, v.width,
                               v.rear_overhang, mb).reshape(n, 4, 2)
        x0, y0, x1, y1 = self.problem.bounds
        free = ((bc[..., 0] >= x0) & (bc[..., 0] <= x1)
                & (bc[..., 1] >= y0) & (bc[..., 1] <= y1)).all(axis=1)
        free &= ~self._touches(poses, bc, mb, self._boundary_segments, self._boundary_vertices)
        if len(self._obstacle_segments) or len(self._obstacle_vertices):
            oc = bc if self.margin == mb else footprint_corners(
                poses[:, 0], poses[:, 1], poses[:, 2], v.length, v.width, v.rear_overhang,
                self.margin).reshape(n, 4, 2)
            free &= ~self._touches(poses, oc, self.margin, self._obstacle_segments,
                                   self._obstacle_vertices)
            if check_inside and len(self._poly_edges):
                free &= ~self._inside_polygons(oc[:, 0])
        return free

    def _touches(self, poses: FloatArray, corners: FloatArray, margin: float,
                 segments: FloatArray, vertices: FloatArray) -> BoolArray:
        del corners  # the compiled kernel works in each footprint's own frame
        if not len(segments) and not len(vertices):
            return np.zeros(len(poses), dtype=bool)
        v = self.vehicle
        return np.asarray(rectangles_touch(
            np.ascontiguousarray(poses, dtype=float), v.length, v.width, v.rear_overhang,
            margin, segments, vertices))

    def _inside_polygons(self, points: FloatArray) -> BoolArray:
        e = self._poly_edges
        x, y = points[:, 0:1], points[:, 1:2]
        x1, y1, x2, y2 = e[:, 0, 0], e[:, 0, 1], e[:, 1, 0], e[:, 1, 1]
        straddle = (y1 > y) != (y2 > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xi = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
        rows, cols = np.nonzero(straddle & (x < xi))
        crossings = np.zeros((len(points), self._n_polygons), dtype=np.int64)
        np.add.at(crossings, (rows, self._edge_owner[cols]), 1)
        return np.asarray((crossings % 2 == 1).any(axis=1))

    def clearance(self, poses: FloatArray) -> float:
        """Smallest distance field value under the footprint circles minus their radius, m
        (a grid estimate of the footprint's clearance, for reports)."""
        d = self.field.at(self.circle_centres(np.asarray(poses, float).reshape(-1, 3)))
        return float(d.min() - self.circle_radius)


def _concat(arrays: tuple[FloatArray, ...]) -> FloatArray:
    """The (N, 2) arrays one after the other, as a fresh contiguous float array."""
    if not arrays:
        return np.zeros((0, 2))
    return np.concatenate(arrays, axis=0, dtype=float)


def _contiguous(a: FloatArray) -> FloatArray:
    return np.array(a, dtype=float, order="C", copy=True)
