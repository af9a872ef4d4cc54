"""The numba policy of ``bedsim.engine.jit``: every kernel is built the same way."""

from __future__ import annotations

import pytest

from bedsim.engine.jit import kernel

pytestmark = pytest.mark.contract


def _products(a, b, out):
    for i in range(a.shape[0]):
        out[i] = a[i] * b[i]


def test_kernels_refuse_fastmath():
    with pytest.raises(ValueError, match="fastmath"):
        kernel(fastmath=True)(_products)
