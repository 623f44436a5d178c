"""The ground truth of a running simulation: what is where, who touches whom.

The sensor casts its rays against :meth:`World.segments`; collisions and clearances are
measured here against the exact geometry, independently of what the ego believes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..geometry import (
    FloatArray,
    point_segment_distance,
    points_in_polygon,
    polygon_edges,
    polyline_segments,
    segments_intersect,
)
from ..scenario.model import Scenario
from . import _kernels


@dataclass(frozen=True)
class Contact:
    """The result of one footprint check: first thing touched (or None) and the clearance."""

    with_: str | None
    clearance_m: float


class World:
    """Static geometry of a scenario, prepared once: segment arrays and their owners."""

    def __init__(self, scenario: Scenario) -> None:
        self.bounds = scenario.bounds
        static = [polygon_edges(p) for p in scenario.obstacle_polygons]
        road = [polyline_segments(b) for b in scenario.road_boundaries]
        parts = static + road
        self.static_segments: FloatArray = (
            np.concatenate(parts, axis=0) if parts else np.zeros((0, 2, 2))
        )
        self.static_polygons = scenario.obstacle_polygons
        self.road_segments: FloatArray = (
            np.concatenate(road, axis=0) if road else np.zeros((0, 2, 2))
        )
        # The static world in an R-tree (GEOS): one footprint check costs O(log n) in its
        # vertex count instead of O(n) (a 20,000-vertex outline: 0.15 s per step before).
        import shapely

        geoms = ([shapely.Polygon(p) for p in self.static_polygons]
                 + [shapely.LineString(b) for b in scenario.road_boundaries])
        self._static_labels = ([f"static:{i}" for i in range(len(self.static_polygons))]
                               + ["road"] * len(scenario.road_boundaries))
        self._static_tree = shapely.STRtree(geoms) if geoms else None
        # Bounding boxes of the static world for a first cut (``clearance_cap_m``): one per
        # obstacle polygon, one per road boundary segment (a winding road's whole box would
        # hold everything).
        boxes = [np.concatenate([np.min(np.asarray(p, float), axis=0),
                                 np.max(np.asarray(p, float), axis=0)])
                 for p in self.static_polygons]
        boxes += [np.concatenate([seg.min(axis=0), seg.max(axis=0)]) for seg in self.road_segments]
        self._static_boxes = np.array(boxes, dtype=float).reshape(-1, 4)

    def segments(self, footprints: Sequence[FloatArray]) -> FloatArray:
        """All segments of the world with the given vehicle footprints (the sensor's view)."""
        if not footprints:
            return self.static_segments
        dyn = np.concatenate([polygon_edges(f) for f in footprints], axis=0)
        return np.concatenate([self.static_segments, dyn], axis=0)

    def contact(self, footprint: FloatArray, others: Sequence[tuple[str, FloatArray]],
                clearance_cap_m: float = math.inf) -> Contact:
        """Check one footprint (4, 2) against the bounds, the static world and ``others``
        (label, footprint) vehicles. Returns the first contact label (``static:i``, ``road``,
        ``vehicle:ID``, ``bounds``) or None, and the clearance to obstacles, vehicles and road
        boundaries (0 on contact).

        ``clearance_cap_m``: for a caller that keeps only min(cap, clearance) (the run's
        minimum clearance so far; 0 when only the contact counts). When every static
        geometry's bounding box lies farther than the cap from the footprint's, the exact
        (GEOS) query is skipped: the static world can neither touch the footprint nor come
        nearer than the cap, so the label and min(cap, clearance) are those of the full check
        (the clearance returned may then exceed the true one)."""
        x0, y0, x1, y1 = self.bounds
        out_of_bounds = bool(
            footprint[:, 0].min() < x0 or footprint[:, 0].max() > x1
            or footprint[:, 1].min() < y0 or footprint[:, 1].max() > y1
        )
        hit_label: str | None = None
        clearance = math.inf
        if self._static_tree is not None and _kernels.any_box_within(
                np.array(footprint, dtype=float, order="C"), self._static_boxes,
                clearance_cap_m):
            import shapely

            # Nearest static geometry (distance 0: touching, crossing or containing either way);
            # of several at the same distance the first in scenario order.
            idx, dist = self._static_tree.query_nearest(shapely.Polygon(footprint),
                                                        return_distance=True, all_matches=True)
            clearance = float(dist[0])
            if clearance <= 0.0:
                hit_label = self._static_labels[int(np.min(idx))]
        if others and hit_label is None:
            # Every edge of every other footprint against this one, compiled (the numpy
            # reference, vehicle_contacts_reference, gives the same bits): whether it crosses
            # an edge or lies inside (a vehicle wholly inside the footprint touches no edge),
            # and its distance.
            verts = np.concatenate([fp for _, fp in others], axis=0)
            starts = np.cumsum([0] + [len(fp) for _, fp in others], dtype=np.int64)
            hit, dist_o = _kernels.footprint_contacts(
                np.array(footprint, dtype=float, order="C"),
                np.array(verts, dtype=float, order="C"), starts)
            clearance = min(clearance, float(dist_o.min()))
            if hit.any():
                hit_label = others[int(np.searchsorted(starts, int(np.argmax(hit)),
                                                       side="right")) - 1][0]
        if hit_label is not None:
            return Contact(hit_label, 0.0)
        if out_of_bounds:
            return Contact("bounds", clearance)
        return Contact(None, clearance)


def vehicle_contacts_reference(footprint: FloatArray, others: Sequence[FloatArray]
                               ) -> tuple[np.ndarray, FloatArray]:
    """The numpy version of the vehicle part of :meth:`World.contact` (per edge of
    ``others``: touching, distance), kept as the reference of the compiled kernel."""
    seg = np.concatenate([polygon_edges(fp) for fp in others], axis=0)
    edges = polygon_edges(footprint)
    hit = segments_intersect(edges, seg).any(axis=0)
    hit |= points_in_polygon(seg[:, 0, :], footprint)
    d_corner = point_segment_distance(footprint, seg).min(axis=0)
    d_end = point_segment_distance(seg.reshape(-1, 2), edges).min(axis=1)
    dist_o = np.minimum(d_corner, d_end.reshape(-1, 2).min(axis=1))
    dist_o[hit] = 0.0
    return hit, dist_o
