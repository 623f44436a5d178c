"""The path a controller tracks: a polyline of poses with arc length, heading and curvature.

The controllers of the paper's section 2.5 (Stanley on the front axle, the velocity planner
of section 2.4 measuring d_x along the path) all need one operation: "where on the path is
this point?". Answering it with a plain global nearest-point search fails on the paths the
closed loop produces: a Hybrid A* detour or a parking manoeuvre may pass close to itself,
and a global search then jumps between the two passes and the steering flips. So
:meth:`TrackPath.project` takes a ``hint`` (the arc length found last time) and searches only
a window ahead of it, preferring the earliest pass that is nearly as close as the closest.

Arc length ``s`` is measured along the polyline from its first vertex, in metres. Headings
are radians from +x, counter-clockwise; the curvature is signed (1/m, positive to the left).
Only forward paths are represented: a pose whose heading points against its polyline segment
(a reversing piece) is rejected.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from ..geometry import FloatArray, readonly, wrap_angle
from ._project_kernel import first_contact_window, project_points_window, project_window

__all__ = ["PathProjection", "TrackPath"]

# Consecutive vertices closer than this are one vertex: a zero-length segment has no heading.
_DUPLICATE_M = 1e-9


@dataclass(frozen=True, slots=True)
class PathProjection:
    """Where a query point lies relative to the path.

    ``s``: arc length of the foot point (m); it may lie before 0 or beyond ``length`` when the
    query was allowed to extend the end segments (``extend=True``). ``x, y``: foot point (m).
    ``yaw``: path heading there (rad). ``curvature``: signed path curvature there (1/m).
    ``lateral``: signed offset of the query point from the path (m, positive to the left of
    the direction of travel). ``distance``: unsigned distance to the foot point (m).
    ``segment``: index of the segment holding the foot point.
    """

    s: float
    x: float
    y: float
    yaw: float
    curvature: float
    lateral: float
    distance: float
    segment: int


class _Lists(NamedTuple):
    """A TrackPath's arrays as Python lists (the same floats)."""

    s: list[float]
    seg_len: list[float]
    yaw0: list[float]
    yaw1: list[float]
    seg_curv: list[float]
    curv: list[float]
    xy: list[list[float]]
    seg_dir: list[list[float]]


class TrackPath:
    """A forward path for tracking, built from poses ``(N, 3)`` [x, y, yaw] or points ``(N, 2)``.

    With points, the heading of each segment is the polyline's own direction (piecewise
    constant, exact for a sparse waypoint path) and the curvature at a vertex is the turning
    angle over the mean length of the adjacent segments. With poses (a Hybrid A* or smoothed
    path), the heading is interpolated linearly in ``s`` between the given vertex headings and
    the curvature is the central difference ``d yaw / d s``. Consecutive duplicate vertices are
    dropped; at least two distinct vertices are required. The arrays are read-only copies.
    """

    __slots__ = (
        "_from_points",
        "_front_cache",
        "_lists",
        "_seg_curv",
        "_seg_dir",
        "_seg_len",
        "_seg_yaw0",
        "_seg_yaw1",
        "curvature",
        "length",
        "points",
        "s",
        "yaw",
    )

    points: FloatArray
    s: FloatArray
    yaw: FloatArray
    curvature: FloatArray
    length: float

    def __init__(self, poses: ArrayLike) -> None:
        data = np.array(poses, dtype=float, copy=True)
        if data.ndim != 2 or data.shape[1] not in (2, 3):
            raise ValueError("path: expected an (N, 2) or (N, 3) array")
        if not np.all(np.isfinite(data)):
            raise ValueError("path: values must be finite")
        keep = np.ones(len(data), dtype=bool)
        if len(data) > 1:
            step = np.hypot(*np.diff(data[:, :2], axis=0).T)
            keep[1:] = step > _DUPLICATE_M
        data = data[keep]
        if len(data) < 2:
            raise ValueError("path: needs at least two distinct points")

        xy = data[:, :2]
        delta = np.diff(xy, axis=0)
        seg_len = np.hypot(delta[:, 0], delta[:, 1])
        seg_heading = np.arctan2(delta[:, 1], delta[:, 0])
        s = np.concatenate([[0.0], np.cumsum(seg_len)])

        if data.shape[1] == 3:
            yaw = np.asarray(wrap_angle(data[:, 2]), dtype=float)
            # A pose facing against its segment is a reversing piece: Stanley as written here
            # (front-axle error, forward speed) would steer it the wrong way, so refuse it.
            along = np.cos(yaw[:-1] - seg_heading) + np.cos(yaw[1:] - seg_heading)
            if np.any(along <= 0.0):
                raise ValueError("path: poses point against the path direction (reversing)")
            yaw0 = yaw[:-1]
            yaw1 = yaw0 + np.asarray(wrap_angle(yaw[1:] - yaw[:-1]))
            seg_curv = (yaw1 - yaw0) / seg_len
            curv = np.empty(len(yaw))
            if len(yaw) == 2:
                curv[:] = seg_curv[0]
            else:
                curv[1:-1] = np.asarray(wrap_angle(yaw[2:] - yaw[:-2])) / (s[2:] - s[:-2])
                curv[0], curv[-1] = seg_curv[0], seg_curv[-1]
        else:
            yaw = np.concatenate([seg_heading, seg_heading[-1:]])
            yaw0 = yaw1 = seg_heading
            curv = np.zeros(len(xy))
            if len(xy) > 2:
                turn = np.asarray(wrap_angle(seg_heading[1:] - seg_heading[:-1]))
                curv[1:-1] = turn / (0.5 * (seg_len[1:] + seg_len[:-1]))
            # Within a straight segment the curvature is zero; the turns sit at the vertices.
            seg_curv = np.zeros(len(seg_len))

        self.points = readonly(xy)
        self.s = readonly(s)
        self.yaw = readonly(yaw)
        self.curvature = readonly(curv)
        self.length = float(s[-1])
        self._seg_len = readonly(seg_len)
        self._seg_dir = readonly(delta / seg_len[:, None])
        self._seg_yaw0 = readonly(yaw0)
        self._seg_yaw1 = readonly(yaw1)
        self._seg_curv = readonly(seg_curv)
        self._from_points = data.shape[1] == 2
        self._front_cache: dict[float, tuple[TrackPath, FloatArray]] = {}
        # The same values as Python lists, for the scalar look-ups of every step (indexing
        # a list is ~10x cheaper than a numpy array and gives the same floats).
        self._lists = _Lists(s.tolist(), seg_len.tolist(), yaw0.tolist(), yaw1.tolist(),
                             seg_curv.tolist(), curv.tolist(), xy.tolist(),
                             self._seg_dir.tolist())

    def __len__(self) -> int:
        return len(self.points)

    def __repr__(self) -> str:
        return f"TrackPath(n={len(self.points)}, length={self.length:.2f} m)"

    # ------------------------------------------------------------------ sampling by arc length
    def _locate(self, s: float) -> tuple[int, float]:
        """Segment index and fraction t in [0, 1] for arc length ``s`` (clamped to the path)."""
        s = min(max(s, 0.0), self.length)
        lists = self._lists
        # bisect_right on the sorted list is numpy's searchsorted(side="right")
        i = bisect.bisect_right(lists.s, s) - 1
        i = min(max(i, 0), len(lists.seg_len) - 1)
        return i, (s - lists.s[i]) / lists.seg_len[i]

    def _yaw_at(self, i: int, t: float) -> float:
        y0, y1 = self._lists.yaw0[i], self._lists.yaw1[i]
        return float(wrap_angle(y0 + t * (y1 - y0)))

    def _curvature_at(self, i: int, t: float) -> float:
        lists = self._lists
        if lists.seg_curv[i] != 0.0:
            return lists.seg_curv[i]
        # Points input: report the vertex curvature of the nearer vertex, so a corner shows.
        return lists.curv[i] if t < 0.5 else lists.curv[i + 1]

    def point_at(self, s: float) -> tuple[float, float]:
        """Position (m) at arc length ``s`` (m), clamped to [0, length]."""
        i, t = self._locate(s)
        lists = self._lists
        step = t * lists.seg_len[i]
        (px, py), (dx, dy) = lists.xy[i], lists.seg_dir[i]
        return px + step * dx, py + step * dy

    def yaw_at(self, s: float) -> float:
        """Path heading (rad) at arc length ``s`` (m), clamped to [0, length]."""
        return self._yaw_at(*self._locate(s))

    def curvature_at(self, s: float) -> float:
        """Signed curvature (1/m) at arc length ``s`` (m), clamped to [0, length]."""
        return self._curvature_at(*self._locate(s))

    def curvature_between(self, s0: float, s1: float) -> tuple[FloatArray, FloatArray]:
        """Arc lengths and |curvature| of the vertices with s in [s0, s1], plus both ends."""
        lo, hi = min(s0, s1), max(s0, s1)
        if lo == lo and hi == hi:
            # s increases strictly: the vertices in [lo, hi] are one slice
            inside: slice | np.ndarray = slice(bisect.bisect_left(self._lists.s, lo),
                                               bisect.bisect_right(self._lists.s, hi))
        else:
            inside = (self.s >= lo) & (self.s <= hi)
        ss = np.concatenate([[lo], self.s[inside], [hi]])
        kk = np.concatenate(
            [[abs(self.curvature_at(lo))], np.abs(self.curvature[inside]),
             [abs(self.curvature_at(hi))]]
        )
        return ss, kk

    # ------------------------------------------------------------------ front-axle reference
    def _front(self, wheelbase: float) -> tuple[TrackPath, FloatArray]:
        key = float(wheelbase)
        hit = self._front_cache.get(key)
        if hit is not None:
            return hit
        if not key > 0:
            raise ValueError("wheelbase: must be > 0")
        xy = np.asarray(self.points)
        n = len(xy)
        # Vertex headings of the vehicle: given poses keep theirs; for points, the chord of the
        # neighbours (exact on a uniformly sampled circle, the segment itself on a straight).
        if n > 2:
            chord = xy[2:] - xy[:-2]
            mid = np.arctan2(chord[:, 1], chord[:, 0])
        else:
            mid = np.zeros(0)
        heading = np.array(self.yaw, dtype=float)
        if self._from_points:
            heading[1:-1] = mid
        front = xy + key * np.stack([np.cos(heading), np.sin(heading)], axis=1)
        keep = np.ones(n, dtype=bool)
        keep[1:] = np.hypot(*np.diff(front, axis=0).T) > 1e-6
        front, heading, src_s = front[keep], heading[keep], np.asarray(self.s)[keep]
        if len(front) < 2:
            raise ValueError("path: too short for a front-axle reference")
        # Heading of the front-axle curve: the chord of the neighbours again inside, and at the
        # ends the kinematic relation tan(delta) = L * kappa of the rear-axle path.
        fyaw = np.empty(len(front))
        if len(front) > 2:
            fchord = front[2:] - front[:-2]
            fyaw[1:-1] = np.arctan2(fchord[:, 1], fchord[:, 0])
        k0 = float(self._seg_curv[0])
        k1 = float(self._seg_curv[-1])
        fyaw[0] = heading[0] + math.atan(key * k0)
        fyaw[-1] = heading[-1] + math.atan(key * k1)
        result = (TrackPath(np.column_stack([front, fyaw])), readonly(src_s))
        self._front_cache[key] = result
        return result

    def front_axle_path(self, wheelbase: float) -> TrackPath:
        """The curve the front axle traces when the rear axle follows this path (m).

        Each vertex moves ``wheelbase`` forward along the vehicle heading. Stanley tracks this
        curve, not the rear-axle path itself: with the front axle on it, the kinematic steady
        state on a circle of rear radius R is a front radius sqrt(R^2 + L^2), so the rear axle
        lands back on the planned path instead of cutting every bend by R - sqrt(R^2 - L^2).
        Cached per wheelbase.
        """
        return self._front(wheelbase)[0]

    def front_to_path_s(self, wheelbase: float, front_s: float) -> float:
        """Arc length on this (rear-axle) path of the pose whose front axle is at ``front_s``
        on :meth:`front_axle_path` (m); vertices correspond one to one."""
        front, src = self._front(wheelbase)
        return float(np.interp(front_s, front.s, src))

    # ------------------------------------------------------------------------- projection
    def project(
        self,
        x: float,
        y: float,
        hint: float | None = None,
        *,
        window_m: float = 5.0,
        backtrack_m: float = 0.25,
        branch_slack_m: float = 0.5,
        extend: bool = True,
    ) -> PathProjection:
        """Foot point of (x, y) on the path.

        Without ``hint`` the whole path is searched. With ``hint`` (an arc length, m, usually
        the previous result) only ``[hint - backtrack_m, hint + window_m]`` is searched, so the
        result moves forward smoothly and cannot jump back to an earlier pass of a path that
        loops near itself, nor to a far branch. Within the searched part, the earliest foot
        point whose distance is within ``branch_slack_m`` of the smallest is taken and then
        followed downhill to its local minimum: when two passes are both close, the one that
        comes first along the path wins. With ``extend``, the first and last segments are
        continued beyond the ends, so a vehicle past the goal still gets a signed lateral
        error and an ``s`` greater than ``length``.
        """
        if window_m <= 0 or backtrack_m < 0 or branch_slack_m < 0:
            raise ValueError("project: window_m must be > 0, backtrack_m and slack >= 0")
        if hint is None:
            lo_s, hi_s = -math.inf, math.inf
        else:
            lo_s, hi_s = hint - backtrack_m, hint + window_m
        # Compiled (control/_project_kernel.py; tests/test_project_kernel.py holds the numpy
        # original and checks that both give the same bits).
        i, tk, fx, fy, dist = project_window(
            self.points, self.s, self._seg_dir, self._seg_len, self.length, float(x),
            float(y), lo_s, hi_s, -math.inf if hint is None else lo_s, branch_slack_m, extend)
        lists = self._lists
        frac = min(max(tk / lists.seg_len[i], 0.0), 1.0)
        yaw = self._yaw_at(i, frac)
        ux, uy = lists.seg_dir[i]
        px, py = x - fx, y - fy
        lateral = ux * py - uy * px
        return PathProjection(
            s=lists.s[i] + tk,
            x=fx,
            y=fy,
            yaw=yaw,
            curvature=self._curvature_at(i, frac),
            lateral=float(lateral),
            distance=dist,
            segment=i,
        )

    def project_points(
        self, points: ArrayLike, s_min: float = -math.inf, s_max: float = math.inf
    ) -> tuple[FloatArray, FloatArray]:
        """Vectorised projection of many points onto the part of the path with s in
        [s_min, s_max] (no extension beyond the ends).

        Returns ``(s, distance)`` per point, both ``(K,)``; ``inf`` distance when the range
        is empty. Used by the velocity planner for obstacle points, where the question is
        "how far along the path does this point come within d_y", not which pass the ego is on.
        """
        # Compiled (control/_project_kernel.py; tests/test_project_kernel.py holds the numpy
        # original and checks that both give the same bits). A writable C-ordered copy: one
        # compiled variant whatever the caller passes.
        p = np.array(points, dtype=float, copy=True).reshape(-1, 2)
        return project_points_window(self.points, self.s, self._seg_dir, self._seg_len, p,
                                     float(s_min), float(s_max))

    def first_contact(
        self, points: ArrayLike, lateral_range_m: float, s_min: float, s_max: float
    ) -> FloatArray:
        """For each point, the smallest arc length s in [s_min, s_max] of a foot point on the
        path within ``lateral_range_m`` of it (m); ``inf`` where there is none.

        This is the paper's d_x of section 2.4 before subtracting the ego's own s: the object
        projected onto the path, counted when its lateral offset is at most d_y. Of several
        passes of the path near the point, the first one counts, since the ego meets it first.
        A point whose foot would lie behind ``s_min`` (beside or behind the ego) or beyond
        ``s_max`` is not counted.
        """
        p = np.array(points, dtype=float, copy=True).reshape(-1, 2)
        return first_contact_window(self.points, self.s, self._seg_dir, self._seg_len, p,
                                    float(lateral_range_m), float(s_min), float(s_max))
