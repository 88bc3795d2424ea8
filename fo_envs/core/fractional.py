"""Grünwald–Letnikov fractional derivatives: the one implementation every controller uses.

The finite-memory ("short-memory principle") filter of order n approximates

    D^alpha f(k Ts) ~= Ts^-alpha * sum_{j=0}^{n} w_j f((k-j) Ts)

with w_0 = 1, w_j = (1 - (alpha + 1)/j) w_{j-1}  (SCARA paper eqs. 15-16, 3-PUU paper).
Because the memory is finite, the filter's response to a constant c is
W_alpha(n) Ts^-alpha c instead of 0, which shifts the stiffness of a KDHD
controller; ``compensated_stiffness`` removes that shift (SCARA paper eq. 17).
"""

from __future__ import annotations

import numpy as np


def gl_weights(alpha: float, n: int) -> np.ndarray:
    """The n + 1 Grünwald–Letnikov weights w_0..w_n of order ``alpha``."""
    if not np.isfinite(alpha):
        raise ValueError(f"alpha must be a finite number, got {alpha!r}")
    if int(n) != n or n < 0:
        raise ValueError(f"filter order n must be an integer >= 0, got {n!r}")
    w = np.empty(int(n) + 1)
    w[0] = 1.0
    for j in range(1, int(n) + 1):
        w[j] = (1.0 - (alpha + 1.0) / j) * w[j - 1]
    return w


def gl_weight_sum(alpha: float, n: int) -> float:
    """W_alpha(n) = sum_{j=0}^{n} w_j: the finite filter's gain on a constant signal."""
    return float(gl_weights(alpha, n).sum())


def compensated_stiffness(k, hd, alpha: float, n: int, dt: float) -> np.ndarray:
    """K - W_alpha(n) / Ts^alpha * HD (SCARA paper eq. 17, 3-PUU paper eq. 24).

    Works element-wise on vectors (diagonal gains) and on matrices.
    """
    if dt <= 0:
        raise ValueError(f"sampling time must be > 0, got {dt!r}")
    return np.asarray(k, dtype=float) - gl_weight_sum(alpha, n) / dt**alpha * np.asarray(
        hd, dtype=float
    )


class FractionalDerivative:
    """Finite-memory GL derivative of order ``alpha`` over several channels at once.

    ``update(x)`` takes the newest sample (shape ``(channels,)``) and returns the
    derivative estimate at that instant. Samples before the first update are the
    ``initial`` value given to ``reset`` (zero by default, as in the GL definition
    of a function that starts at t = 0).
    """

    def __init__(self, alpha: float, n: int, dt: float, channels: int = 1):
        if dt <= 0:
            raise ValueError(f"sampling time dt must be > 0, got {dt!r}")
        if channels < 1:
            raise ValueError(f"channels must be >= 1, got {channels!r}")
        self.alpha = float(alpha)
        self.n = int(n)
        self.dt = float(dt)
        self.channels = int(channels)
        # Scaled weights, newest sample first: one dot product per update.
        self._w = gl_weights(alpha, n) / dt**alpha
        self._hist = np.zeros((self.n + 1, self.channels))  # row j = sample k - j

    @property
    def weight_sum(self) -> float:
        """W_alpha(n) (unscaled)."""
        return float(self._w.sum() * self.dt**self.alpha)

    def reset(self, initial=None) -> None:
        self._hist[:] = 0.0 if initial is None else np.asarray(initial, dtype=float)

    def update(self, x) -> np.ndarray:
        # Shift by one row (n is ~10, so this is cheaper than ring-buffer indexing).
        self._hist[1:] = self._hist[:-1]
        self._hist[0] = x
        return self._w @ self._hist
