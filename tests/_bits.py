"""Bit-for-bit comparisons of compiled kernels with their numpy originals, where they can hold.

The kernels (numba) compute transcendental functions with the C library (libm). numpy uses
the same results on most machines, but on CPUs with AVX-512 it evaluates some of them
(``arctan2``, ``arctan``, ``tan``, ``exp``, ``log``) with its own SIMD routines, which may
differ from libm in the last bit (seen: 330 of 4,096 random ``arctan2`` values, by at most
4.4e-16 rad; ``sin``, ``cos``, ``sqrt`` and ``hypot`` agree). So a test that compares a kernel
with numpy bit for bit asks for the same bits where numpy's functions are libm's on this
machine, and otherwise for agreement within ``atol`` (far below any tolerance of the
planner), NaNs in the same places.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np


@cache
def numpy_is_libm() -> bool:
    """Whether numpy's transcendental functions give libm's bits on this machine (checked on
    4,096 random arguments each)."""
    rng = np.random.default_rng(0)
    x = rng.uniform(-10.0, 10.0, 4096)
    y = rng.uniform(-10.0, 10.0, 4096)
    pairs = (
        (np.arctan2(y, x), [math.atan2(a, b) for a, b in zip(y, x, strict=True)]),
        (np.arctan(x), [math.atan(v) for v in x]),
        (np.tan(x), [math.tan(v) for v in x]),
        (np.exp(x), [math.exp(v) for v in x]),
        (np.log(np.abs(x)), [math.log(abs(v)) for v in x]),
        (np.sin(x), [math.sin(v) for v in x]),
        (np.cos(x), [math.cos(v) for v in x]),
    )
    return all(got.tobytes() == np.asarray(want).tobytes() for got, want in pairs)


def assert_same_bits(got: np.ndarray, want: np.ndarray, atol: float = 1e-9) -> None:
    """``got`` is ``want`` bit for bit where numpy computes as libm does; elsewhere the same
    shape, dtype and NaN positions, and values within ``atol``."""
    got, want = np.asarray(got), np.asarray(want)
    if numpy_is_libm():
        assert got.tobytes() == want.tobytes()
        return
    assert got.shape == want.shape and got.dtype == want.dtype
    if got.dtype.kind in "fc":
        assert np.array_equal(np.isnan(got), np.isnan(want))
        np.testing.assert_allclose(got, want, rtol=0.0, atol=atol, equal_nan=True)
    else:
        assert got.tobytes() == want.tobytes()


def assert_same_poses(got: np.ndarray, want: np.ndarray, atol: float = 1e-9) -> None:
    """:func:`assert_same_bits` for rows of (x, y, yaw, ...): the yaw column is compared
    modulo 2 pi where bits may differ (a last-bit difference can send a yaw wrapped into
    [-pi, pi) from one end of the interval to the other)."""
    got, want = np.asarray(got), np.asarray(want)
    if numpy_is_libm():
        assert got.tobytes() == want.tobytes()
        return
    assert got.shape == want.shape and got.dtype == want.dtype
    yaw_gap = (got[:, 2] - want[:, 2] + math.pi) % (2.0 * math.pi) - math.pi
    assert float(np.max(np.abs(yaw_gap), initial=0.0)) <= atol
    others = np.delete(np.arange(got.shape[1]), 2)
    assert_same_bits(np.ascontiguousarray(got[:, others]), np.ascontiguousarray(want[:, others]),
                     atol)
