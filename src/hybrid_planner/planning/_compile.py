"""``_jit``: numba's ``njit(cache=True, nogil=True)`` when numba is installed, else the plain
Python function (same results, much slower). One place, so that the kernel modules can import
each other's compiled functions.

``_jit_bare``: the same without numba's reference counting (``_nrt=False``), for the hot
checks that only read and write arrays they are given. numba counts a reference (an atomic
increment and decrement) for every array argument of every call that is not inlined; a pose
check takes ~16 arrays and calls two more such functions, so in the search those counts took
about two thirds of the compiled time (measured with ``perf``: ``NRT_incref`` /
``NRT_decref`` were 22 % of a planner process). A bare function must not create or return
arrays (numba refuses to compile one that does) and may call only functions that do not
either: whatever needs an allocation (a lazily computed distance tile) is signalled back to
a counted caller (``_kernels.NEED_TILE``)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

try:  # pragma: no cover - the import path depends on the environment
    from numba import njit as _njit

    def _jit(fn: Callable[..., Any]) -> Callable[..., Any]:
        return _njit(cache=True, nogil=True)(fn)

    _BARE: dict[str, Any] = {"_nrt": False}  # not in numba's typed signature

    def _jit_bare(fn: Callable[..., Any]) -> Callable[..., Any]:
        return _njit(cache=True, nogil=True, **_BARE)(fn)

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    def _jit(fn: Callable[..., Any]) -> Callable[..., Any]:
        return fn

    def _jit_bare(fn: Callable[..., Any]) -> Callable[..., Any]:
        return fn

    HAVE_NUMBA = False


# numpy's element-wise maximum / minimum (and so np.clip) on two floats, for kernels that must
# give the bits of the numpy code they replace: NaN propagates, and of two equal values (0.0
# and -0.0) the second is returned. Python's max/min return the first.
@_jit
def np_max(a: float, b: float) -> float:
    if a != a:
        return a
    return a if a > b else b


@_jit
def np_min(a: float, b: float) -> float:
    if a != a:
        return a
    return a if a < b else b
