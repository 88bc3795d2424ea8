"""Scalar forms of NumPy's element-wise operations, bit for bit, for per-step code on a handful of
entries (where each NumPy call costs more than its arithmetic; issue 16)."""

from __future__ import annotations


def clip(x: float, limit: float) -> float:
    """``np.clip(x, -limit, limit)`` of one float (limit > 0), bit for bit: NaN stays NaN (neither
    comparison holds), and x is returned itself when inside (a -0.0 stays -0.0), as np.clip does.
    Cheaper than ``min(max(x, -limit), limit)`` (two builtin calls)."""
    return -limit if x < -limit else limit if x > limit else x
