"""Paths made of circular arcs and straight lines at a fixed turning radius.

Dubins and Reeds-Shepp curves are both sequences of segments, each a turn left (L), a
straight (S) or a turn right (R) driven forwards (length > 0) or backwards (length < 0). This
module holds that common representation and samples it exactly, arc by arc.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from ..geometry import FloatArray
from ._compile import _jit

LEFT, STRAIGHT, RIGHT = 1, 0, -1
_NAMES = {LEFT: "L", STRAIGHT: "S", RIGHT: "R"}


def mod2pi(angle: float) -> float:
    """Angle mapped to [0, 2 pi)."""
    return angle % (2.0 * math.pi)


def arc_points(
    x: float, y: float, yaw: float, distances: FloatArray, curvature: float
) -> FloatArray:
    """Exact poses (N, 3) after travelling each signed distance on a circle of ``curvature``."""
    if abs(curvature) < 1e-12:
        c, s = math.cos(yaw), math.sin(yaw)
        return np.stack(
            [x + distances * c, y + distances * s, np.full(distances.shape, yaw)], axis=1
        )
    yaws = yaw + curvature * distances
    px = x + (np.sin(yaws) - math.sin(yaw)) / curvature
    py = y - (np.cos(yaws) - math.cos(yaw)) / curvature
    return np.stack([px, py, yaws], axis=1)


@dataclass(frozen=True)
class CurvePath:
    """Segments ``(steer, length_m)``: steer +1 left, 0 straight, -1 right; the length is signed
    (negative when driven backwards). ``radius`` is the turning radius in metres."""

    segments: tuple[tuple[int, float], ...]
    radius: float

    @property
    def length(self) -> float:
        """Total length driven, metres (backwards counts positively)."""
        return float(sum(abs(seg[1]) for seg in self.segments))

    @property
    def word(self) -> str:
        return "".join(
            _NAMES[steer] + ("-" if length < 0 else "+") for steer, length in self.segments
        )

    @property
    def direction_changes(self) -> int:
        signs = [1 if length > 0 else -1 for _, length in self.segments if abs(length) > 1e-9]
        return sum(1 for a, b in itertools.pairwise(signs) if a != b)

    def end_pose(self, start: tuple[float, float, float]) -> tuple[float, float, float]:
        x, y, yaw = start
        for steer, length in self.segments:
            p = arc_points(x, y, yaw, np.array([length]), steer / self.radius)[0]
            x, y, yaw = float(p[0]), float(p[1]), float(p[2])
        return (x, y, yaw)

    def sample(
        self, start: tuple[float, float, float], step_m: float
    ) -> tuple[FloatArray, FloatArray]:
        """Poses (N, 3) every at most ``step_m`` metres from ``start`` (included) to the end
        (included, exact), and the driving direction (N,) (+1 forwards, -1 backwards) of the
        motion that reaches each pose (the first pose takes the first segment's): each
        segment's signed distances as ``np.linspace(length / n, length, n)`` gives them, its
        poses by ``arc_points``, compiled (``_sample_segments``: the same operations, the
        same bits; tests)."""
        segs = np.array(self.segments, dtype=float).reshape(-1, 2)
        return _sample_segments(float(start[0]), float(start[1]), float(start[2]), segs,
                                float(self.radius), float(step_m))


@_jit
def _sample_segments(x: float, y: float, yaw: float, segs: np.ndarray, radius: float,
                     step_m: float) -> tuple[np.ndarray, np.ndarray]:
    """``CurvePath.sample`` of the segments ``segs`` (k, 2: steer, signed length)."""
    total = 1
    for i in range(segs.shape[0]):
        length = segs[i, 1]
        if abs(length) >= 1e-12:
            total += max(1, math.ceil(abs(length) / step_m - 1e-9))
    out = np.empty((total, 3))
    dirs = np.empty(total)
    out[0, 0], out[0, 1], out[0, 2] = x, y, yaw
    dirs[0] = 1.0 if segs.shape[0] == 0 or segs[0, 1] >= 0 else -1.0
    m = 1
    for i in range(segs.shape[0]):
        length = segs[i, 1]
        if abs(length) < 1e-12:
            continue
        n = max(1, math.ceil(abs(length) / step_m - 1e-9))
        first = length / n
        delta = (length - first) / (n - 1) if n > 1 else 0.0
        curvature = segs[i, 0] / radius
        c0, s0 = math.cos(yaw), math.sin(yaw)
        sign = 1.0 if length > 0 else -1.0
        for q in range(n):
            d = length if q == n - 1 else q * delta + first  # np.linspace's values
            if abs(curvature) < 1e-12:
                out[m, 0] = x + d * c0
                out[m, 1] = y + d * s0
                out[m, 2] = yaw
            else:
                a = yaw + curvature * d
                out[m, 0] = x + (math.sin(a) - s0) / curvature
                out[m, 1] = y - (math.cos(a) - c0) / curvature
                out[m, 2] = a
            dirs[m] = sign
            m += 1
        x, y, yaw = out[m - 1, 0], out[m - 1, 1], out[m - 1, 2]
    for i in range(total):
        out[i, 2] = (out[i, 2] + math.pi) % (2 * math.pi) - math.pi
    return out, dirs


def to_local(
    start: tuple[float, float, float], goal: tuple[float, float, float], radius: float
) -> tuple[float, float, float]:
    """The goal in the start's frame, positions divided by the turning radius."""
    dx, dy = goal[0] - start[0], goal[1] - start[1]
    c, s = math.cos(start[2]), math.sin(start[2])
    return ((c * dx + s * dy) / radius, (-s * dx + c * dy) / radius, goal[2] - start[2])
