"""Kinematic consistency of a path: the contract every path the planner returns keeps.

A path is a sequence of rear-axle poses (M, 3) with one driving direction per pose (+1
forwards, -1 backwards: the motion that reaches the pose; the first pose takes the first
motion's). It is *consistent* with a car of curvature limit kappa_max when

* it starts exactly at the start pose and ends exactly at the goal pose (positions and
  headings within 1e-6);
* between any two consecutive poses the heading change over the arc length is within
  kappa_max (``kappa_tolerance``, 1 %), the arc being the circle through both poses;
* the chord between them lies within ``chord_tolerance_deg`` (1 deg) of their mean heading,
  or of its opposite where the direction is -1 (so the car moves the way it points, and the
  stated direction is the driven one);
* consecutive poses are at most ``step_m`` apart (arc length) and, within each piece of one
  direction, equally spaced (to ``spacing_tolerance``, 1 %; the last step of a piece may be
  shorter only by rounding);
* cusps are explicit: a piece ends on the pose where the direction changes.

``check_path`` tests it; ``resample_path`` spaces a path of arcs uniformly (exactly along the
arc through each pair of poses). Both are plain numpy, independent of the search.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..geometry import FloatArray

_TWO_PI = 2.0 * math.pi


def _wrap(a: FloatArray) -> FloatArray:
    return np.asarray((a + math.pi) % _TWO_PI - math.pi)


def _arc_lengths(path: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Chord lengths (M-1,), heading changes (M-1,) and arc lengths (M-1,) of the circle
    through each pair of consecutive poses (the chord for a straight pair)."""
    d = np.diff(path[:, :2], axis=0)
    chord = np.hypot(d[:, 0], d[:, 1])
    dtheta = _wrap(np.diff(path[:, 2]))
    half = 0.5 * np.abs(dtheta)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(half > 1e-9, half / np.sin(np.minimum(half, math.pi - 1e-9)), 1.0)
    return chord, dtheta, chord * ratio


@dataclass(frozen=True)
class PathCheck:
    """The result of :func:`check_path`: ``violations`` (empty when consistent) and the worst
    values found (curvature 1/m, chord angle deg, largest spacing m, spacing spread)."""

    violations: tuple[str, ...]
    max_curvature: float
    max_chord_deg: float
    max_spacing_m: float
    max_spacing_spread: float

    @property
    def ok(self) -> bool:
        return not self.violations


def check_path(path: FloatArray, directions: FloatArray, start: FloatArray, goal: FloatArray,
               kappa_max: float, step_m: float, kappa_tolerance: float = 0.01,
               chord_tolerance_deg: float = 1.0, spacing_tolerance: float = 0.01,
               end_tolerance: float = 1e-6) -> PathCheck:
    """Check the contract of the module docstring for ``path`` (M, 3) with ``directions``
    (M,) from ``start`` to ``goal`` ([x, y, yaw] each)."""
    path = np.asarray(path, dtype=float).reshape(-1, 3)
    dirs = np.asarray(directions, dtype=float).reshape(-1)
    bad: list[str] = []
    if len(path) < 2:
        return PathCheck(("fewer than two poses",), 0.0, 0.0, 0.0, 0.0)
    if len(dirs) != len(path):
        bad.append(f"{len(dirs)} directions for {len(path)} poses")
        dirs = np.resize(dirs, len(path)) if len(dirs) else np.ones(len(path))
    if not np.isin(dirs, (-1.0, 1.0)).all():
        bad.append("directions must be +1 or -1")
    for name, pose, want in (("start", path[0], start), ("goal", path[-1], goal)):
        want = np.asarray(want, dtype=float)
        off = math.hypot(pose[0] - want[0], pose[1] - want[1])
        turn = abs(float(_wrap(np.array(pose[2] - want[2]))))
        if off > end_tolerance or turn > end_tolerance:
            bad.append(f"{name}: path ends {off:.3g} m / {math.degrees(turn):.3g} deg off")
    chord, dtheta, arc = _arc_lengths(path)
    if (chord <= 1e-9).any():
        bad.append(f"repeated pose at index {int(np.argmax(chord <= 1e-9)) + 1}")
    kappa = np.abs(dtheta) / np.maximum(arc, 1e-12)
    kappa[chord <= 1e-9] = 0.0
    k_worst = float(kappa.max())
    if k_worst > kappa_max * (1.0 + kappa_tolerance):
        i = int(np.argmax(kappa))
        bad.append(f"curvature {k_worst:.3f} 1/m > {kappa_max:.3f} between poses {i} and "
                   f"{i + 1}")
    d = np.diff(path[:, :2], axis=0)
    motion = np.arctan2(d[:, 1], d[:, 0])
    mean = path[:-1, 2] + 0.5 * dtheta + np.where(dirs[1:] < 0, math.pi, 0.0)
    off_deg = np.degrees(np.abs(_wrap(motion - mean)))
    off_deg[chord <= 1e-9] = 0.0
    c_worst = float(off_deg.max())
    if c_worst > chord_tolerance_deg:
        i = int(np.argmax(off_deg))
        bad.append(f"chord {c_worst:.2f} deg off the heading between poses {i} and {i + 1}")
    s_worst = float(arc.max())
    if s_worst > step_m * (1.0 + 1e-6):
        bad.append(f"spacing {s_worst:.4f} m > {step_m:g} m")
    spread = 0.0
    cuts = np.nonzero(dirs[2:] != dirs[1:-1])[0] + 1  # pose index of each cusp
    for a, b in zip([0, *cuts.tolist()], [*cuts.tolist(), len(path) - 1], strict=True):
        steps = arc[a:b]
        if len(steps) >= 2:
            inner = steps[:-1]  # the last step may be the remainder of a rounding
            spread = max(spread, float((inner.max() - inner.min()) / max(inner.max(), 1e-12)),
                         float(max(0.0, steps[-1] - inner.max()) / max(inner.max(), 1e-12)))
    if spread > spacing_tolerance:
        bad.append(f"spacing not uniform within a piece (spread {100 * spread:.1f} %)")
    return PathCheck(tuple(bad), k_worst, c_worst, s_worst, spread)


def resample_path(path: FloatArray, directions: FloatArray, step_m: float
                  ) -> tuple[FloatArray, FloatArray]:
    """The path respaced at equal arc lengths of at most ``step_m`` within each piece of one
    direction, each new pose on the circle through its two neighbours of the input (exact for
    a path of arcs sampled on every arc's ends: primitives, Dubins and Reeds-Shepp curves).
    Piece ends (start, cusps, goal) are kept as they are."""
    path = np.asarray(path, dtype=float).reshape(-1, 3)
    dirs = np.asarray(directions, dtype=float).reshape(-1)
    if len(path) < 2:
        return path.copy(), dirs.copy()
    _, dtheta, arc = _arc_lengths(path)
    cuts = np.nonzero(dirs[2:] != dirs[1:-1])[0] + 1
    out_p: list[FloatArray] = [path[:1]]
    out_d: list[FloatArray] = [dirs[:1]]
    for a, b in zip([0, *cuts.tolist()], [*cuts.tolist(), len(path) - 1], strict=True):
        seg = arc[a:b]
        keep = seg > 1e-12
        if not keep.any():
            continue
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        total = float(cum[-1])
        n = max(1, math.ceil(total / step_m - 1e-9))
        s = np.linspace(total / n, total, n)[:-1]
        j = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
        j = np.where(seg[j] > 1e-12, j, np.clip(j + 1, 0, len(seg) - 1))
        t = (s - cum[j]) / np.maximum(seg[j], 1e-12)
        p = path[a + j]
        sign = float(dirs[a + 1])
        # Along the circle through p and its successor: travel t * arc, turning t * dtheta.
        turn = t * dtheta[a + j]
        mid = p[:, 2] + 0.5 * turn + (math.pi if sign < 0 else 0.0)
        half = 0.5 * np.abs(turn)
        with np.errstate(divide="ignore", invalid="ignore"):
            length = np.where(half > 1e-9, 2.0 * np.sin(half) / np.maximum(
                np.abs(dtheta[a + j]) / np.maximum(seg[j], 1e-12), 1e-12), t * seg[j])
        new = np.column_stack([p[:, 0] + length * np.cos(mid), p[:, 1] + length * np.sin(mid),
                               _wrap(p[:, 2] + turn)])
        out_p.extend([new, path[b:b + 1]])
        out_d.append(np.full(len(new) + 1, sign))
    return np.concatenate(out_p, axis=0), np.concatenate(out_d)
