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
from ._compile import _jit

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


# The per-pose arithmetic of ``check_path`` and ``resample_path`` compiled (the planner runs
# both on every path it returns: ~0.3 ms each of small numpy calls on a 20 m path). Each is
# the numpy expression above it written per element, in the same order, so the values are the
# same bits (tests); the verdicts and messages stay in the Python code below.

@_jit
def _wrap1(a: float) -> float:
    # The remainder only where a + pi lies outside (0, 2 pi): inside, Python's returns it
    # unchanged (the same bits, without the call into numba's helper).
    t = a + math.pi
    if not 0.0 < t < _TWO_PI:
        t = t % _TWO_PI
    return t - math.pi


@_jit
def _arc(x0: float, y0: float, h0: float, x1: float, y1: float, h1: float
         ) -> tuple[float, float, float]:
    """``_arc_lengths`` of one pair of poses: chord, heading change, arc length."""
    chord = math.hypot(x1 - x0, y1 - y0)
    dtheta = _wrap1(h1 - h0)
    half = 0.5 * abs(dtheta)
    ratio = half / math.sin(min(half, math.pi - 1e-9)) if half > 1e-9 else 1.0
    return chord, dtheta, chord * ratio


@_jit
def _arcs_kernel(path: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``_arc_lengths``."""
    m = path.shape[0] - 1
    chord = np.empty(m)
    dtheta = np.empty(m)
    arc = np.empty(m)
    for i in range(m):
        chord[i], dtheta[i], arc[i] = _arc(path[i, 0], path[i, 1], path[i, 2], path[i + 1, 0],
                                           path[i + 1, 1], path[i + 1, 2])
    return chord, dtheta, arc


@_jit
def _measures_kernel(path: np.ndarray, dirs: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``check_path``'s arrays: chords, heading changes, arcs, curvatures (0 at a repeated
    pose) and chord angles off the mean heading (deg, 0 at a repeated pose)."""
    chord, dtheta, arc = _arcs_kernel(path)
    m = chord.shape[0]
    kappa = np.empty(m)
    off = np.empty(m)
    for i in range(m):
        if chord[i] <= 1e-9:
            kappa[i] = 0.0
            off[i] = 0.0
            continue
        kappa[i] = abs(dtheta[i]) / max(arc[i], 1e-12)
        motion = math.atan2(path[i + 1, 1] - path[i, 1], path[i + 1, 0] - path[i, 0])
        mean = path[i, 2] + 0.5 * dtheta[i] + (math.pi if dirs[i + 1] < 0 else 0.0)
        off[i] = abs(_wrap1(motion - mean)) * (180.0 / math.pi)
    return chord, dtheta, arc, kappa, off


@_jit
def _largest(a: np.ndarray, lo: int, hi: int) -> tuple[float, int]:
    """``a[lo:hi].max()`` and the offset of its first occurrence (``argmax``), NaN
    propagating as numpy's do."""
    best, arg = a[lo], 0
    for i in range(lo + 1, hi):
        if best != best:
            break
        if a[i] > best or a[i] != a[i]:
            best, arg = a[i], i - lo
    return best, arg


@_jit
def _smallest(a: np.ndarray, lo: int, hi: int) -> float:
    """``a[lo:hi].min()``, NaN propagating."""
    best = a[lo]
    for i in range(lo + 1, hi):
        if best != best:
            break
        if a[i] < best or a[i] != a[i]:
            best = a[i]
    return best


@_jit
def _summary_kernel(chord: np.ndarray, arc: np.ndarray, kappa: np.ndarray, off: np.ndarray,
                    dirs: np.ndarray) -> tuple[bool, int, float, int, float, int, float, float]:
    """``check_path``'s reductions of ``_measures_kernel``'s arrays in one call, each the
    numpy expression it replaces (in the comments), NaN included: whether every direction
    is +1 or -1, the first repeated pose's step (-1: none), the worst curvature, chord angle
    and spacing (with the first step where the first two occur) and the spacing spread
    within the pieces of one direction."""
    m = chord.shape[0]
    signs_ok = True  # ((dirs == 1.0) | (dirs == -1.0)).all()
    for i in range(dirs.shape[0]):
        if dirs[i] != 1.0 and dirs[i] != -1.0:
            signs_ok = False
    repeat = -1  # np.argmax(chord <= 1e-9) where any
    for i in range(m):
        if chord[i] <= 1e-9:
            repeat = i
            break
    k_worst, k_arg = _largest(kappa, 0, m)
    c_worst, c_arg = _largest(off, 0, m)
    s_worst, _ = _largest(arc, 0, m)
    spread = 0.0
    a = 0
    for cut in range(1, m + 1):  # pieces [a, b) of arc between cusps (pose b's direction)
        if cut < m and dirs[cut + 1] == dirs[cut]:
            continue
        b = cut
        if b - a >= 2:  # the last step may be the remainder of a rounding
            top, _ = _largest(arc, a, b - 1)
            low = _smallest(arc, a, b - 1)
            x = (top - low) / max(top, 1e-12)
            y = max(0.0, arc[b - 1] - top) / max(top, 1e-12)
            if x > spread:  # Python's max(spread, x, y): the first of the largest
                spread = x
            if y > spread:
                spread = y
        a = b
    return signs_ok, repeat, k_worst, k_arg, c_worst, c_arg, s_worst, spread


@_jit
def _resample_kernel(path: np.ndarray, dirs: np.ndarray, step_m: float
                     ) -> tuple[np.ndarray, np.ndarray]:
    """``resample_path`` for a path of at least two poses."""
    n_pose = path.shape[0]
    _, dtheta, arc = _arcs_kernel(path)
    cuts = [0]
    for i in range(1, n_pose - 1):
        if dirs[i + 1] != dirs[i]:
            cuts.append(i)
    cuts.append(n_pose - 1)
    total_out = 1
    for c in range(len(cuts) - 1):
        a, b = cuts[c], cuts[c + 1]
        total = 0.0
        any_arc = False
        for i in range(a, b):
            total += arc[i]
            any_arc = any_arc or arc[i] > 1e-12
        if any_arc:
            total_out += max(1, math.ceil(total / step_m - 1e-9))
    out = np.empty((total_out, 3))
    out_d = np.empty(total_out)
    out[0] = path[0]
    out_d[0] = dirs[0]
    m = 1
    for c in range(len(cuts) - 1):
        a, b = cuts[c], cuts[c + 1]
        k = b - a
        any_arc = False
        for i in range(a, b):
            any_arc = any_arc or arc[i] > 1e-12
        if not any_arc:
            continue
        cum = np.empty(k + 1)
        cum[0] = 0.0
        for i in range(k):
            cum[i + 1] = cum[i] + arc[a + i]
        total = cum[k]
        n = max(1, math.ceil(total / step_m - 1e-9))
        sign = dirs[a + 1]
        first = total / n
        step = (total - first) / (n - 1) if n > 1 else 0.0
        j = 0
        for q in range(n - 1):
            s = q * step + first  # np.linspace(total / n, total, n)[:-1]
            while j < k + 1 and cum[j] <= s:  # searchsorted(cum, s, "right")
                j += 1
            jj = min(max(j - 1, 0), k - 1)
            if not arc[a + jj] > 1e-12:
                jj = min(max(jj + 1, 0), k - 1)
            seg = arc[a + jj]
            t = (s - cum[jj]) / max(seg, 1e-12)
            turn = t * dtheta[a + jj]
            p = path[a + jj]
            mid = p[2] + 0.5 * turn + (math.pi if sign < 0 else 0.0)
            half = 0.5 * abs(turn)
            if half > 1e-9:
                length = 2.0 * math.sin(half) / max(abs(dtheta[a + jj]) / max(seg, 1e-12),
                                                     1e-12)
            else:
                length = t * seg
            out[m, 0] = p[0] + length * math.cos(mid)
            out[m, 1] = p[1] + length * math.sin(mid)
            out[m, 2] = _wrap1(p[2] + turn)
            out_d[m] = sign
            m += 1
        out[m] = path[b]
        out_d[m] = sign
        m += 1
    return out, out_d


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
    chord, _, arc, kappa, off_deg = _measures_kernel(np.ascontiguousarray(path),
                                                     np.ascontiguousarray(dirs))
    signs_ok, repeat, k_worst, k_arg, c_worst, c_arg, s_worst, spread = _summary_kernel(
        chord, arc, kappa, off_deg, np.ascontiguousarray(dirs))
    if not signs_ok:
        bad.append("directions must be +1 or -1")
    for name, pose, want in (("start", path[0], start), ("goal", path[-1], goal)):
        want = np.asarray(want, dtype=float)
        off = math.hypot(pose[0] - want[0], pose[1] - want[1])
        turn = abs(float(_wrap(np.array(pose[2] - want[2]))))
        if off > end_tolerance or turn > end_tolerance:
            bad.append(f"{name}: path ends {off:.3g} m / {math.degrees(turn):.3g} deg off")
    if repeat >= 0:
        bad.append(f"repeated pose at index {repeat + 1}")
    if k_worst > kappa_max * (1.0 + kappa_tolerance):
        bad.append(f"curvature {k_worst:.3f} 1/m > {kappa_max:.3f} between poses {k_arg} "
                   f"and {k_arg + 1}")
    if c_worst > chord_tolerance_deg:
        bad.append(f"chord {c_worst:.2f} deg off the heading between poses {c_arg} and "
                   f"{c_arg + 1}")
    if s_worst > step_m * (1.0 + 1e-6):
        bad.append(f"spacing {s_worst:.4f} m > {step_m:g} m")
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
    if len(dirs) == len(path):
        out, out_d = _resample_kernel(np.ascontiguousarray(path), np.ascontiguousarray(dirs),
                                      float(step_m))
        return np.asarray(out), np.asarray(out_d)
    return _resample_numpy(path, dirs, step_m)


def _resample_numpy(path: FloatArray, dirs: FloatArray, step_m: float
                    ) -> tuple[FloatArray, FloatArray]:
    """``resample_path`` in numpy (the reference of ``_resample_kernel``)."""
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
