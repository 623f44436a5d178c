"""Compiled core of :func:`hybrid_planner.sensing.lidar.cast_rays` (numba, cached on disk).

The numpy version (kept as ``lidar.cast_rays_reference``) builds every (segment, bin) pair
of the segments' angular windows as arrays, about 30 array operations a sweep on arrays of a
few thousand pairs. Here the same pairs are visited in the same order (the windows of all
segments, then the windows one turn earlier) with the same arithmetic term by term (no fused
multiply-add: numba compiles without fast-math; ``%`` is Python's, which is numpy's
remainder; cos, sin, atan2 and hypot from the C library, as numpy's), and each bin keeps the
minimum by numpy's rule, so the ranges are the same bit for bit (tests/test_lidar.py). The
cosine and sine of a bin's ray are computed once per sweep, when a pair first needs them.
Plain Python when numba is missing.
"""

from __future__ import annotations

import math

import numpy as np

from hybrid_planner.planning._compile import _jit, np_max, np_min

_TWO_PI = 2 * math.pi


@_jit
def cast_rays_kernel(ox: float, oy: float, start_angle: float, step: float, n_bins: int,
                     seg: np.ndarray, max_range: float) -> np.ndarray:
    """Range along each bin's ray (inf: nothing in range); ``seg`` (M, 2, 2)."""
    out = np.full(n_bins, np.inf)
    m_all = seg.shape[0]
    if m_all == 0 or n_bins == 0:
        return out
    # Segments that can be hit in range, relative to the sensor.
    ax = np.empty(m_all)
    ay = np.empty(m_all)
    ex = np.empty(m_all)
    ey = np.empty(m_all)
    lo_i = np.empty(2 * m_all, dtype=np.int64)
    hi_i = np.empty(2 * m_all, dtype=np.int64)
    m = 0
    for k in range(m_all):
        sax = seg[k, 0, 0] - ox
        say = seg[k, 0, 1] - oy
        sbx = seg[k, 1, 0] - ox
        sby = seg[k, 1, 1] - oy
        sex = sbx - sax
        sey = sby - say
        ee = sex * sex + sey * sey
        u0 = -(sax * sex + say * sey) / (ee if ee > 0 else 1.0)
        u0 = np_min(np_max(u0, 0.0), 1.0)
        if not math.hypot(sax + u0 * sex, say + u0 * sey) <= max_range:
            continue
        ax[m], ay[m], ex[m], ey[m] = sax, say, sex, sey
        # Angular window as bin coordinates (the shorter arc a -> b), and one turn earlier.
        alpha_a = math.atan2(say, sax)
        delta = (math.atan2(sby, sbx) - alpha_a + math.pi) % _TWO_PI - math.pi
        lo = (alpha_a + np_min(delta, 0.0) - start_angle) % _TWO_PI
        width = abs(delta)
        first = np.int64(math.ceil(lo / step - 0.5)) - 1
        last = np.int64(math.floor((lo + width) / step - 0.5)) + 1
        first2 = np.int64(math.ceil((lo - _TWO_PI) / step - 0.5)) - 1
        last2 = np.int64(math.floor((lo + width - _TWO_PI) / step - 0.5)) + 1
        lo_i[m] = max(first, 0)
        hi_i[m] = min(last, n_bins - 1)
        lo_i[m_all + m] = max(first2, 0)
        hi_i[m_all + m] = min(last2, n_bins - 1)
        m += 1
    cos_b = np.empty(n_bins)
    sin_b = np.empty(n_bins)
    have = np.zeros(n_bins, dtype=np.bool_)
    for w in range(2):
        for j in range(m):
            row = w * m_all + j
            pax, pay, pex, pey = ax[j], ay[j], ex[j], ey[j]
            for b in range(lo_i[row], hi_i[row] + 1):
                if not have[b]:
                    ang = start_angle + (b + 0.5) * step
                    cos_b[b] = math.cos(ang)
                    sin_b[b] = math.sin(ang)
                    have[b] = True
                dx, dy = cos_b[b], sin_b[b]
                denom = pex * dy - pey * dx
                if not abs(denom) > 1e-12:
                    continue
                inv = 1.0 / denom
                t = (pex * pay - pey * pax) * inv
                u = (dx * pay - dy * pax) * inv
                if t >= 0.0 and u >= -1e-12 and u <= 1.0 + 1e-12 and t <= max_range:
                    out[b] = np_min(out[b], t)
    return out
