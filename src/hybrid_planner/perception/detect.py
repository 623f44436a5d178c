"""Object detection: cluster the LiDAR returns, then fit one box per cluster (section 2.2).

A cluster longer than any vehicle (``max_length_m``) is structure, such as a wall or a road
boundary, and one box around a bent wall would cover the free space inside the bend. Such a
cluster is cut, recursively, at the return farthest from the chord between its ends (the
split step of split-and-merge line extraction) while that return lies more than
``split_tolerance_m`` off the chord; straight pieces are kept whole, as thin boxes.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..geometry import FloatArray, OrientedBox, readonly
from ._kernels import edge_ends, fit_pieces, trig_table
from ._track_kernels import free_ranges
from .clustering import ClusterParams, cluster_points
from .lshape import _box_from_extents, _grid, fit_lshape

__all__ = ["Detection", "DetectionParams", "FreeSpace", "detect"]


@dataclass(frozen=True, slots=True)
class DetectionParams:
    """Parameters of detection: clustering (``cluster``), the L-shape search step delta
    (``angle_step_deg``, paper: 1 deg) and refinement sub-steps (``refine``), the smallest box
    side (``min_extent_m``), and the splitting of long clusters (module docstring)."""

    cluster: ClusterParams = field(default_factory=ClusterParams)
    angle_step_deg: float = 1.0
    refine: int = 10
    min_extent_m: float = 0.1
    max_length_m: float = 7.0
    split_tolerance_m: float = 0.3
    edge_spacing_m: float = 0.3
    range_m: float = 10.0

    def __post_init__(self) -> None:
        if not (0 < self.angle_step_deg <= 90):
            raise ValueError("angle_step_deg must lie in (0, 90]")
        if self.refine < 0:
            raise ValueError("refine must be >= 0")
        if not (self.min_extent_m >= 0):
            raise ValueError("min_extent_m must be >= 0")
        if not (math.isfinite(self.range_m) and self.range_m > 0 and self.edge_spacing_m > 0):
            raise ValueError("range_m and edge_spacing_m must be > 0")
        if not (self.max_length_m > 0 and self.split_tolerance_m > 0):
            raise ValueError("max_length_m and split_tolerance_m must be > 0")

    @classmethod
    def for_sensor(
        cls,
        resolution_deg: float,
        noise_std_m: float = 0.0,
        dropout: float = 0.0,
        range_m: float = 10.0,
    ) -> DetectionParams:
        """Default parameters with the clustering threshold matched to a LiDAR's bin width
        (deg) and range noise (m), e.g. ``for_sensor(lidar.resolution_deg, lidar.noise_std_m)``;
        with ``dropout`` > 0 one empty bin inside an object is taken as a dropout; ``range_m``
        is the sensor's range (an empty bin next to a return near it is no edge)."""
        return cls(cluster=ClusterParams(resolution_deg=resolution_deg, noise_std_m=noise_std_m,
                                         max_missing_bins=1 if dropout > 0 else 0),
                   range_m=range_m)


@dataclass(frozen=True, slots=True, eq=False)
class FreeSpace:
    """What one scan saw free, from the sensor at ``origin``: the ray of bin k (bearing
    ``bearing0 + k * resolution`` rad, k = 0 .. n - 1 round the full circle) went through
    free space up to ``ranges[k]`` (m): its nearest return, or the sensor's range when the
    bin is empty. 0 where nothing is known (an empty bin that may be a dropout). Built by
    ``detect`` from the returns alone, so it assumes a full 360 deg field of view (as the
    silhouette edges do)."""

    origin: tuple[float, float]
    bearing0: float
    resolution: float
    ranges: FloatArray


@dataclass(frozen=True, slots=True, eq=False)
class Detection:
    """One detected object: its fitted ``box`` and the returns (K, 2) it was fitted to, and
    the sensor ``origin`` they were seen from (``None`` when unknown). ``edge_points``
    (0-2, 2) are the returns at the ends of the detection (in bearing) beyond which the
    sensor saw past the object, to free space or a farther surface: there the outline of
    the object ends (within one bin). An end next to a nearer return (an occluder), an
    empty bin that may be a dropout, or an empty bin next to a return within ``max_gap_m``
    of the sensor's range is not an edge: the object may go on behind it or out of range.
    ``free_space`` is what the whole scan saw free (the same object for every detection of
    one scan; ``None`` without a sensor origin): the tracker grows a partly seen car only
    into space the sensor did not see (``Track.full_box``)."""

    box: OrientedBox
    points: FloatArray
    origin: tuple[float, float] | None = None
    edge_points: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    free_space: FreeSpace | None = None

    @property
    def n_points(self) -> int:
        return int(self.points.shape[0])


def detect(
    points: ArrayLike,
    params: DetectionParams | None = None,
    origin: ArrayLike | None = None,
) -> tuple[Detection, ...]:
    """Cluster the world-frame returns (N, 2) seen from the sensor at ``origin`` and fit one
    box per cluster. No points give no detections; non-finite points raise ``ValueError``."""
    prm = params if params is not None else DetectionParams()
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    if p.shape[0] == 0:
        return ()
    if not np.isfinite(p).all():
        raise ValueError("points must be finite")
    o = None if origin is None else np.asarray(origin, dtype=float).reshape(2)
    o_t = None if o is None else (float(o[0]), float(o[1]))
    pieces: list[NDArray[np.int64]] = []
    for members in cluster_points(p, prm.cluster, o):
        pieces.extend(_split(p, members, o, prm))
    # The fits and the silhouette edges of all pieces in one compiled call each
    # (perception/_kernels.py), with the numbers fit_lshape and _Edges compute.
    idx = np.concatenate(pieces)
    starts = np.zeros(len(pieces) + 1, dtype=np.int64)
    np.cumsum([piece.shape[0] for piece in pieces], out=starts[1:])
    coarse, offsets = _grid(float(prm.angle_step_deg), prm.refine)
    fits = fit_pieces(p, idx, starts, coarse, _coarse_trig(float(prm.angle_step_deg)), offsets)
    edges = _Edges(p, o, prm) if o is not None else None
    ends = edges.ends(idx, starts) if edges is not None else None
    free = edges.free_space() if edges is not None else None
    out: list[Detection] = []
    for k, piece in enumerate(pieces):
        pts = p[piece]  # a new array: made read-only in place
        pts.setflags(write=False)
        box = _box(fits[k], pts, prm)
        edge = _NO_EDGES
        if ends is not None and (ends[k, 0] >= 0 or ends[k, 1] >= 0):
            edge = p[ends[k][ends[k] >= 0]]
            edge.setflags(write=False)
        out.append(Detection(box=box, points=pts, origin=o_t, edge_points=edge,
                             free_space=free))
    return tuple(out)


_NO_EDGES = readonly(np.zeros((0, 2)))


@functools.lru_cache(maxsize=16)
def _coarse_trig(angle_step_deg: float) -> FloatArray:
    """cos and sin of the coarse search angles (``lshape._grid``), computed once."""
    return readonly(trig_table(_grid(angle_step_deg, 0)[0]))


def _box(fit: FloatArray, pts: FloatArray, prm: DetectionParams) -> OrientedBox:
    """The box of one piece from its row of ``fit_pieces``: the box ``fit_lshape`` gives."""
    status = fit[0]
    if status == 2.0:
        mean = fit[6:8]
        return _box_from_extents(float(fit[1]), (float(fit[2]), float(fit[3])),
                                 (float(fit[4]), float(fit[5])), mean, prm.min_extent_m)
    if status == 0.0:
        return OrientedBox((float(fit[6]), float(fit[7])), prm.min_extent_m, prm.min_extent_m,
                           0.0)
    # two points, or (nearly) collinear ones: fit_lshape decides with an SVD
    return fit_lshape(pts, prm.angle_step_deg, refine=prm.refine, min_extent_m=prm.min_extent_m)


class _Edges:
    """Which ends of a detection are silhouette edges (see ``Detection.edge_points``)."""

    def __init__(self, p: FloatArray, o: FloatArray, prm: DetectionParams) -> None:
        rel = p - o
        self.p = p
        self.o = o
        self.prm = prm
        self.bearing = np.arctan2(rel[:, 1], rel[:, 0])
        self.range = np.hypot(rel[:, 0], rel[:, 1])
        self.res = math.radians(prm.cluster.resolution_deg)

    def free_space(self) -> FreeSpace | None:
        """The scan's free space (``FreeSpace``): bins counted from the first return's
        bearing (every return lies on its bin's ray); ``None`` when the bin width does not
        divide the full circle."""
        res_deg = self.prm.cluster.resolution_deg
        n = round(360.0 / res_deg)
        if n < 1 or abs(n * res_deg - 360.0) > 1e-6 or self.bearing.shape[0] == 0:
            return None
        b0 = float(self.bearing[0])
        unknown = self.prm.cluster.max_missing_bins > 0  # an empty bin may be a dropout
        ranges = free_ranges(self.bearing, self.range, b0, self.res, n,
                             0.0 if unknown else self.prm.range_m)
        ranges.setflags(write=False)
        return FreeSpace((float(self.o[0]), float(self.o[1])), b0, self.res, ranges)

    def ends(self, idx: NDArray[np.int64], starts: NDArray[np.int64]) -> NDArray[np.int64]:
        """For each piece ``p[idx[starts[k]:starts[k + 1]]]``: the index of its first and of
        its last return (in bearing) where that end is an edge, else -1. An end whose
        neighbouring bin saw past it (to nothing or to a farther surface) is an edge; not
        when the returns there are sparse (a grazing face), when a nearer return is in that
        bin (occluded), when the bin may be a dropout, or when the end lies near the end
        of the sensor's range (a compiled loop: ``_kernels.edge_ends``)."""
        c = self.prm.cluster
        return edge_ends(self.p, float(self.o[0]), float(self.o[1]), self.bearing, self.range,
                         idx, starts, self.res, c.concave_limit_m, self.prm.edge_spacing_m,
                         c.max_missing_bins > 0, self.prm.range_m - c.max_gap_m)


def _ordered(points: FloatArray, idx: NDArray[np.int64], origin: FloatArray | None
             ) -> NDArray[np.int64]:
    """The indices ``idx`` of a cluster in scan order: by bearing from the sensor, starting
    after the widest angular gap (so a cluster across the +-pi seam stays in one run);
    without an origin, along the principal axis."""
    pts = points[idx]
    if origin is None:
        q = pts - pts.mean(axis=0)
        _, _, vt = np.linalg.svd(q, full_matrices=False)
        return idx[np.argsort(q @ vt[0], kind="stable")]
    bearing = np.arctan2(pts[:, 1] - origin[1], pts[:, 0] - origin[0])
    order = np.argsort(bearing, kind="stable")
    b = bearing[order]
    gaps = np.diff(np.concatenate([b, b[:1] + 2 * math.pi]))
    start = (int(np.argmax(gaps)) + 1) % len(b)
    return idx[np.concatenate((order[start:], order[:start]))]


def _split(
    p: FloatArray, members: NDArray[np.int64], origin: FloatArray | None, prm: DetectionParams
) -> list[NDArray[np.int64]]:
    """The cluster ``p[members]`` as pieces (index arrays): whole, or cut where it is
    longer than a vehicle and bent (module docstring)."""
    if members.shape[0] < 3:
        return [members]
    cluster = p[members]
    extent = cluster.max(axis=0) - cluster.min(axis=0)
    if math.hypot(*extent) <= prm.max_length_m:
        return [members]
    pieces: list[NDArray[np.int64]] = []
    stack = [_ordered(p, members, origin)]
    while stack:
        run_idx = stack.pop()
        run = p[run_idx]
        a, b = run[0], run[-1]
        chord = b - a
        norm = math.hypot(*chord)
        if run.shape[0] < 3 or norm <= 1e-9:
            pieces.append(run_idx)
            continue
        off = np.abs(chord[0] * (run[:, 1] - a[1]) - chord[1] * (run[:, 0] - a[0])) / norm
        k = int(np.argmax(off))
        run_extent = run.max(axis=0) - run.min(axis=0)
        if off[k] <= prm.split_tolerance_m or math.hypot(*run_extent) <= prm.max_length_m:
            pieces.append(run_idx)
            continue
        # The corner return goes to both halves, so each straight piece reaches the corner.
        stack.append(run_idx[k:])
        stack.append(run_idx[: k + 1])
    return pieces
