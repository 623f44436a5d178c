"""Euclidean clustering of LiDAR returns with a range-dependent threshold.

Two returns belong to the same object when they are closer than a gap threshold that grows
with range. Neighbouring returns on one surface at range r, seen with bins of dphi, lie
r * sin(dphi) / sin(lambda - dphi) apart when the surface is inclined at lambda to the ray
(the adaptive breakpoint detector of Borges & Aldon, 2004): a far object, or a surface seen
at a grazing angle, has sparse returns and must not split, while two near objects a few
decimetres apart must stay apart. The threshold is therefore

    gap(r) = min_gap_m + r * sin(dphi) / sin(lambda - dphi) + 3 * noise_std_m,

evaluated at the larger range of the two points (conservative against splitting), and
capped at ``max_gap_m``. Clusters are the connected components of the graph of pairs closer
than their threshold (found with a k-d tree), so the result does not depend on the order
of the points: two parts of an object split by a nearer occluder rejoin when the occluder
is narrower than the gap.

A face seen almost edge-on (a car's front passing the sensor at a few degrees of
incidence) gives one or two returns spaced far more widely than any threshold that still
separates neighbouring objects. Such tiny clusters (at most ``attach_max_points`` returns)
are attached to the nearest larger cluster when that lies within ``attach_gap_m``;
otherwise they stay on their own (a thin pole).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..geometry import FloatArray
from ._kernels import scan_chain

__all__ = ["ClusterParams", "cluster_points", "gap_threshold"]


@dataclass(frozen=True, slots=True)
class ClusterParams:
    """Clustering threshold parameters (see the module docstring for gap(r)).

    ``resolution_deg`` must be the LiDAR's bin width dphi_R and ``noise_std_m`` its range
    noise; ``incidence_deg`` is lambda, the most grazing surface angle (against the ray)
    that must not split. ``min_points`` drops smaller clusters (1 keeps single returns, as a
    thin pole gives only one or two).
    """

    resolution_deg: float = 1.0
    noise_std_m: float = 0.0
    min_gap_m: float = 0.2
    incidence_deg: float = 15.0
    max_gap_m: float = 1.0
    attach_max_points: int = 2
    attach_gap_m: float = 1.0
    min_points: int = 1
    max_missing_bins: int = 0
    concave_tolerance_m: float = 0.05
    jump_min_m: float = 0.15

    def __post_init__(self) -> None:
        if not (0 < self.resolution_deg < self.incidence_deg < 90):
            raise ValueError("need 0 < resolution_deg < incidence_deg < 90")
        if not (math.isfinite(self.noise_std_m) and self.noise_std_m >= 0):
            raise ValueError("noise_std_m must be >= 0")
        if not (math.isfinite(self.min_gap_m) and self.min_gap_m > 0):
            raise ValueError("min_gap_m must be > 0")
        if not (math.isfinite(self.max_gap_m) and self.max_gap_m >= self.min_gap_m):
            raise ValueError("max_gap_m must be >= min_gap_m")
        if self.attach_max_points < 0:
            raise ValueError("attach_max_points must be >= 0")
        if not (math.isfinite(self.attach_gap_m) and self.attach_gap_m >= 0):
            raise ValueError("attach_gap_m must be >= 0")
        if self.min_points < 1:
            raise ValueError("min_points must be >= 1")
        if self.max_missing_bins < 0:
            raise ValueError("max_missing_bins must be >= 0")
        for name in ("concave_tolerance_m", "jump_min_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be >= 0")

    @property
    def concave_limit_m(self) -> float:
        """How far (m) a return may lie behind the chord of its two neighbours before the
        chain is taken as two surfaces: ``concave_tolerance_m`` plus 4 noise stds (the chord
        and the return each carry the range noise)."""
        return self.concave_tolerance_m + 4.0 * self.noise_std_m

    @property
    def gap_per_metre(self) -> float:
        """Growth of the threshold with range (m per m): sin(dphi) / sin(lambda - dphi)."""
        dphi = math.radians(self.resolution_deg)
        return math.sin(dphi) / math.sin(math.radians(self.incidence_deg) - dphi)


def gap_threshold(ranges: ArrayLike, params: ClusterParams) -> FloatArray:
    """gap(r) (m) for the ranges (m) from the sensor; see the module docstring."""
    r = np.asarray(ranges, dtype=float)
    gap = params.min_gap_m + r * params.gap_per_metre + 3.0 * params.noise_std_m
    return np.asarray(np.minimum(gap, params.max_gap_m))


def cluster_points(
    points: ArrayLike,
    params: ClusterParams | None = None,
    origin: ArrayLike | None = None,
) -> tuple[NDArray[np.int64], ...]:
    """Split the points (N, 2) into clusters; returns one index array per cluster.

    ``origin`` is the sensor position the ranges are measured from (without it, the
    threshold is ``min_gap_m`` plus the noise term, as for a point at the sensor). Clusters
    come out ordered by their first point index; indices inside a cluster ascend. Clusters
    smaller than ``min_points`` are dropped.
    """

    prm = params if params is not None else ClusterParams()
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    n = p.shape[0]
    if n == 0:
        return ()
    if origin is None:
        labels, n_labels = _euclidean_labels(p, np.zeros(n), prm)
    else:
        labels, n_labels = _scan_order_labels(p, np.asarray(origin, dtype=float).reshape(2), prm)
    labels = _attach_small(p, labels, n_labels, prm, origin)
    # Group by label (a stable sort keeps each cluster's indices ascending), then order the
    # clusters by their first point, so that the output order follows the input order.
    order = np.argsort(labels, kind="stable").astype(np.int64)
    groups = np.split(order, np.flatnonzero(np.diff(labels[order])) + 1)
    groups.sort(key=lambda g: int(g[0]))
    return tuple(g for g in groups if g.shape[0] >= prm.min_points)


def _euclidean_labels(
    p: FloatArray, ranges: FloatArray, prm: ClusterParams
) -> tuple[NDArray[np.int32], int]:
    """Connected components of the pairs closer than gap(r) (no sensor position known)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    n = p.shape[0]
    gap = gap_threshold(ranges, prm)
    pairs = cKDTree(p).query_pairs(float(gap.max()), output_type="ndarray")
    if len(pairs):
        i, j = pairs[:, 0], pairs[:, 1]
        dist = np.hypot(*(p[i] - p[j]).T)
        keep = dist <= np.maximum(gap[i], gap[j])
        i, j = i[keep], j[keep]
    else:
        i = j = np.zeros(0, dtype=np.int64)
    graph = coo_matrix((np.ones(i.shape[0]), (i, j)), shape=(n, n))
    n_labels, labels = connected_components(graph, directed=False)
    return labels.astype(np.int32), int(n_labels)


def _chord_range(a: FloatArray, c: FloatArray, bearing: FloatArray, o: FloatArray) -> FloatArray:
    """Range from ``o`` along the rays at ``bearing`` to the chords a-c (inf when parallel)."""
    d = np.stack([np.cos(bearing), np.sin(bearing)], axis=-1)
    e = c - a
    den = d[..., 0] * e[..., 1] - d[..., 1] * e[..., 0]
    w = a - o
    num = w[..., 0] * e[..., 1] - w[..., 1] * e[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(np.abs(den) > 1e-12, num / np.where(den == 0, 1.0, den), np.inf)
    return np.asarray(t)


def _scan_order_labels(
    p: FloatArray, o: FloatArray, prm: ClusterParams
) -> tuple[NDArray[np.int32], int]:
    """Segments of the scan as a chain in bearing order (module docstring, "Depth and
    occlusion")."""
    n = p.shape[0]
    rel = p - o
    rng = np.hypot(rel[:, 0], rel[:, 1])
    bearing = np.arctan2(rel[:, 1], rel[:, 0])
    order = np.argsort(bearing, kind="stable")
    b = bearing[order]
    if n > 1:
        gaps = np.diff(np.concatenate([b, b[:1] + 2 * math.pi]))
        start = (int(np.argmax(gaps)) + 1) % n
        order = np.concatenate((order[start:], order[:start]))
    q, r, b = p[order], rng[order], bearing[order]
    labels_sorted = np.zeros(n, dtype=np.int32)
    if n == 1:
        return labels_sorted, 1
    # The links, the concave cuts and the occlusion bridges: one compiled pass over the
    # chain (perception/_kernels.py), with the numbers of the array form
    # (``_scan_order_labels_array``, kept for the test that the two agree).
    dist = np.hypot(*np.diff(q, axis=0).T)
    run = scan_chain(q, r, b, np.cos(b), np.sin(b), dist, float(o[0]), float(o[1]),
                     math.radians(prm.resolution_deg), prm.max_missing_bins, prm.min_gap_m,
                     prm.gap_per_metre, 3.0 * prm.noise_std_m, prm.max_gap_m,
                     prm.concave_limit_m, prm.jump_min_m)
    labels_sorted = run
    labels = np.empty(n, dtype=np.int32)
    labels[order] = labels_sorted
    uniq, inverse = np.unique(labels, return_inverse=True)
    return inverse.astype(np.int32), int(uniq.shape[0])


def _scan_order_labels_array(
    p: FloatArray, o: FloatArray, prm: ClusterParams
) -> tuple[NDArray[np.int32], int]:
    """``_scan_order_labels`` in numpy arrays and a Python loop (the form the compiled
    ``_kernels.scan_chain`` follows; kept for the test that the two agree)."""
    n = p.shape[0]
    rel = p - o
    rng = np.hypot(rel[:, 0], rel[:, 1])
    bearing = np.arctan2(rel[:, 1], rel[:, 0])
    order = np.argsort(bearing, kind="stable")
    b = bearing[order]
    if n > 1:
        gaps = np.diff(np.concatenate([b, b[:1] + 2 * math.pi]))
        start = (int(np.argmax(gaps)) + 1) % n
        order = np.concatenate((order[start:], order[:start]))
    q, r, b = p[order], rng[order], bearing[order]
    labels_sorted = np.zeros(n, dtype=np.int32)
    if n == 1:
        return labels_sorted, 1
    res = math.radians(prm.resolution_deg)
    step = np.mod(np.diff(b), 2 * math.pi)
    missing = np.rint(step / res).astype(np.int64) - 1
    dist = np.hypot(*np.diff(q, axis=0).T)
    rmax = np.maximum(r[:-1], r[1:])
    gap = gap_threshold(rmax, prm)
    link = (missing <= prm.max_missing_bins) & (dist <= gap)
    # A return lying behind the chord of its two neighbours is where a nearer surface hides
    # a farther one: cut the link with the larger range jump there.
    if n > 2:
        behind = r[1:-1] - _chord_range(q[:-2], q[2:], b[1:-1], o)
        jump_prev = np.abs(r[1:-1] - r[:-2])
        jump_next = np.abs(r[2:] - r[1:-1])
        concave = (behind > prm.concave_limit_m) & link[:-1] & link[1:]
        concave &= np.maximum(jump_prev, jump_next) > prm.jump_min_m
        k = np.flatnonzero(concave)
        cut_prev = jump_prev[k] >= jump_next[k]
        link[k[cut_prev]] = False
        link[k[~cut_prev] + 1] = False
    run = np.concatenate([[0], np.cumsum(~link)]).astype(np.int32)
    n_runs = int(run[-1]) + 1
    run = _bridge_occlusions(q, r, b, o, run, n_runs, prm)
    labels_sorted = run
    labels = np.empty(n, dtype=np.int32)
    labels[order] = labels_sorted
    uniq, inverse = np.unique(labels, return_inverse=True)
    return inverse.astype(np.int32), int(uniq.shape[0])


def _bridge_occlusions(
    q: FloatArray,
    r: FloatArray,
    b: FloatArray,
    o: FloatArray,
    run: NDArray[np.int32],
    n_runs: int,
    prm: ClusterParams,
) -> NDArray[np.int32]:
    """Join the end of a run to the start of a later one across returns that all lie in
    front of the chord between them (an occluder), when the two ends are closer than
    gap(r) and no bin in between is empty: one object seen on both sides of a narrow
    nearer one. Runs in between stay separate objects."""
    if n_runs < 3:
        return run
    starts = np.flatnonzero(np.concatenate([[True], run[1:] != run[:-1]]))
    ends = np.concatenate([starts[1:] - 1, [run.shape[0] - 1]])
    res = math.radians(prm.resolution_deg)
    parent = list(range(n_runs))

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    max_gap = prm.max_gap_m
    for i in range(n_runs - 2):
        e = int(ends[i])
        for j in range(i + 2, n_runs):
            s = int(starts[j])
            d = math.hypot(*(q[s] - q[e]))
            if float(np.mod(b[s] - b[e], 2 * math.pi)) * min(r[e], r[s]) > max_gap + 1e-9:
                break  # farther round than any gap
            if d > float(gap_threshold(max(r[e], r[s]), prm)):
                continue
            bins = round(float(np.mod(b[s] - b[e], 2 * math.pi)) / res) - 1
            between = slice(e + 1, s)
            if bins > (s - e - 1) + prm.max_missing_bins:
                continue  # rays between them saw nothing: free space
            chord = _chord_range(q[e][None], q[s][None], b[between], o)
            if np.all(r[between] < chord - prm.concave_limit_m):
                parent[find(j)] = find(i)
                break
    roots = np.array([find(x) for x in range(n_runs)], dtype=np.int32)
    return roots[run]


def _attach_small(
    p: FloatArray,
    labels: NDArray[np.int32],
    n_labels: int,
    prm: ClusterParams,
    origin: ArrayLike | None = None,
) -> NDArray[np.int32]:
    """Merge clusters of at most ``attach_max_points`` returns into the nearest cluster with
    more returns when one lies within ``attach_gap_m`` (grazing faces, module docstring).
    With a sensor position, only a cluster whose return lies in the neighbouring bin
    qualifies, and only when the small one lies farther away (a face receding from the
    sensor): a far object's stray return never joins a nearer one across free space."""
    sizes = np.bincount(labels, minlength=n_labels)
    small = np.flatnonzero(sizes <= prm.attach_max_points)
    large_pts = np.flatnonzero(sizes[labels] > prm.attach_max_points)
    if small.size == 0 or large_pts.size == 0 or prm.attach_gap_m <= 0:
        return labels
    out = labels.copy()
    if origin is not None:
        o = np.asarray(origin, dtype=float).reshape(2)
        rel = p - o
        rng = np.hypot(rel[:, 0], rel[:, 1])
        bearing = np.arctan2(rel[:, 1], rel[:, 0])
        res = math.radians(prm.resolution_deg)
    for lab in small:
        members = np.flatnonzero(labels == lab)
        cand = large_pts
        if origin is not None:
            step = np.abs(np.mod(bearing[members, None] - bearing[None, cand] + math.pi,
                                 2 * math.pi) - math.pi)
            ok = (step <= (1.5 + prm.max_missing_bins) * res) & (
                rng[members, None] > rng[None, cand])
            keep = ok.any(axis=0)
            cand = cand[keep]
            if cand.size == 0:
                continue
        d = np.hypot(p[members, None, 0] - p[None, cand, 0], p[members, None, 1] - p[None, cand, 1])
        k = np.unravel_index(int(np.argmin(d)), d.shape)
        if d[k] <= prm.attach_gap_m:
            out[members] = labels[cand[k[1]]]
    return out
