"""Scalar forms of NumPy's element-wise operations, bit for bit, for per-step code on a handful of
entries (where each NumPy call costs more than its arithmetic; issue 16)."""

from __future__ import annotations

import numpy as np


def clip(x: float, limit: float) -> float:
    """``np.clip(x, -limit, limit)`` of one float (limit > 0), bit for bit: NaN stays NaN (neither
    comparison holds), and x is returned itself when inside (a -0.0 stays -0.0), as np.clip does.
    Cheaper than ``min(max(x, -limit), limit)`` (two builtin calls)."""
    return -limit if x < -limit else limit if x > limit else x


def square_as_pow(x):
    """``v ** 2`` of each entry of the array ``x`` as Python (or a NumPy scalar) computes it: the C
    library's ``pow``, which rounds differently from ``v * v`` in about 1 case in 1,000. NumPy's
    ``x ** 2`` on an array is ``x * x``; ``np.power`` with an array of exponents calls ``pow`` per
    entry (tests/core/test_floats.py holds both). The batched envs (``core.batched``) use it where the
    env squares a float."""
    x = np.asarray(x, dtype=float)
    return np.power(x, np.full(x.shape, 2.0))
