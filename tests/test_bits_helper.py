"""The bit-comparison helper of the kernel tests can fail (tests/_bits.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ._bits import assert_same_bits, assert_same_poses, numpy_is_libm


def test_equal_arrays_pass_and_a_real_difference_fails() -> None:
    a = np.array([0.1, 0.2, np.nan])
    assert_same_bits(a, a.copy())
    with pytest.raises(AssertionError):
        assert_same_bits(a, a + np.array([0.0, 1e-6, 0.0]))
    with pytest.raises(AssertionError):
        assert_same_bits(a, np.array([0.1, np.nan, 0.2]))  # NaN moved


def test_yaws_a_turn_apart_are_the_same_pose_only_where_bits_may_differ() -> None:
    p = np.array([[1.0, 2.0, math.pi - 1e-15]])
    q = np.array([[1.0, 2.0, -math.pi + 1e-15]])
    if numpy_is_libm():
        with pytest.raises(AssertionError):
            assert_same_poses(p, q)
    else:
        assert_same_poses(p, q)
    with pytest.raises(AssertionError):
        assert_same_poses(p, p + np.array([[1e-6, 0.0, 0.0]]))
