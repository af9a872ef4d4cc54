"""Scratch arrays on a kernel's stack (``bedsim.engine.stack``): shaped and laid out like
``np.empty``'s, apart from one another, reused by a loop, and only of literal sizes."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from bedsim.engine.jit import kernel
from bedsim.engine.stack import stack_matrix, stack_vector

pytestmark = pytest.mark.contract


@kernel(cache=False)
def _fill_two(k, out_vector, out_matrix, out_shape):
    a = stack_vector(27, np.int64)
    b = stack_matrix(3, 4, np.float64)
    for q in range(27):
        a[q] = q * k
    for r in range(3):
        for c in range(4):
            b[r, c] = 10.0 * r + c
    for q in range(27):
        out_vector[q] = a[q]
    for r in range(3):
        for c in range(4):
            out_matrix[r, c] = b[r, c]
    out_shape[0] = a.shape[0]
    out_shape[1] = b.shape[0]
    out_shape[2] = b.shape[1]
    out_shape[3] = b.strides[0]
    out_shape[4] = b.strides[1]
    out_shape[5] = a.strides[0]


def test_stack_arrays_hold_what_is_written_with_numpy_s_shape_and_strides():
    vector, matrix, shape = np.zeros(27, dtype=np.int64), np.zeros((3, 4)), np.zeros(6, dtype=np.int64)
    _fill_two(3, vector, matrix, shape)
    assert np.array_equal(vector, 3 * np.arange(27))
    assert np.array_equal(matrix, 10.0 * np.arange(3)[:, None] + np.arange(4)[None, :])
    like = np.empty((3, 4))
    assert list(shape) == [27, 3, 4, *like.strides, 8]


@kernel(cache=False)
def _loop_of_buffers(n):
    total = 0.0
    for k in range(n):
        a = stack_vector(512, np.float64)  # 4 KiB a pass: the stack would overflow if it grew
        a[0] = k
        a[511] = 1.0
        total += a[0] + a[511]
    return total


def test_a_loop_reuses_one_stack_buffer():
    n = 2_000_000
    assert _loop_of_buffers(n) == n * (n - 1) / 2 + n


@kernel(cache=False)
def _sized_at_run_time(n):
    a = stack_vector(n, np.float64)
    a[0] = 1.0
    return a[0]


def test_a_size_known_only_at_run_time_is_refused():
    with pytest.raises(numba.core.errors.TypingError):
        _sized_at_run_time(3)
