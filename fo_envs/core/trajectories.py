"""Reference trajectories (set-point motions) shared by the scenarios."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


def trapezoidal_velocity_profile(s_total: float, t_mov: float, alpha: float, t: float):
    """Position, velocity and acceleration of a rest-to-rest move of length ``s_total``.

    Constant acceleration for ``alpha * t_mov``, constant velocity for
    ``(1 - 2 alpha) t_mov``, constant deceleration for ``alpha * t_mov``: the
    "s-curve" of the SCARA paper (Section 4), whose velocity is a trapezoid.
    Peak velocity s / ((1 - alpha) t_mov), acceleration that / (alpha t_mov).
    ``alpha = 0`` is the constant-velocity ramp (velocity steps at both ends, taken
    right-continuous; the impulsive acceleration is reported as 0), as in the 3-PUU paper.
    """
    if not 0.0 <= alpha <= 0.5:
        raise ValueError(f"alpha must be in [0, 0.5], got {alpha!r}")
    if t_mov <= 0:
        raise ValueError(f"t_mov must be > 0, got {t_mov!r}")
    if alpha == 0.0:
        if t < 0.0:
            return 0.0, 0.0, 0.0
        if t < t_mov:
            return s_total * t / t_mov, s_total / t_mov, 0.0
        return s_total, 0.0, 0.0
    ta = alpha * t_mov
    v = s_total / ((1.0 - alpha) * t_mov)
    a = v / ta
    if t <= 0.0:
        return 0.0, 0.0, 0.0
    if t < ta:
        return 0.5 * a * t * t, a * t, a
    if t < t_mov - ta:
        return 0.5 * a * ta * ta + v * (t - ta), v, 0.0
    if t < t_mov:
        tr = t_mov - t
        return s_total - 0.5 * a * tr * tr, a * tr, -a
    return s_total, 0.0, 0.0


@dataclass(frozen=True)
class GoReturnSetpoint:
    """The set-point motion of the SCARA paper (Section 4, Figure 4).

    For each displacement ``dx`` in ``displacements``: move from ``x0`` to
    ``x0 + dx`` in ``t_mov``, stop ``t_stop``, return to ``x0`` in ``t_mov``,
    stop ``t_stop``. Each move follows ``trapezoidal_velocity_profile``.
    Total duration: ``2 * len(displacements) * (t_mov + t_stop)``.
    """

    x0: np.ndarray
    displacements: Sequence[np.ndarray]
    t_mov: float
    t_stop: float
    alpha: float

    @property
    def duration(self) -> float:
        return 2 * len(self.displacements) * (self.t_mov + self.t_stop)

    def move_intervals(self) -> list[tuple[float, float]]:
        """(start, end) of every move, in order."""
        seg = self.t_mov + self.t_stop
        return [(i * seg, i * seg + self.t_mov) for i in range(2 * len(self.displacements))]

    def rest_windows(self) -> list[tuple[float, float]]:
        """(end of a move, start of the next move or end of the episode)."""
        moves = self.move_intervals()
        starts = [s for s, _ in moves[1:]] + [self.duration]
        return [(e, s) for (_, e), s in zip(moves, starts, strict=True)]

    def profile(self, t: float) -> tuple[float, float, float]:
        """(s, sdot, sddot) of one move of unit length, ``t`` s after it starts (the paper's
        trapezoidal velocity); a subclass changes the motion law here alone."""
        return trapezoidal_velocity_profile(1.0, self.t_mov, self.alpha, t)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Set point (x, xdot, xddot) at time ``t``."""
        x0 = np.asarray(self.x0, dtype=float)
        seg = self.t_mov + self.t_stop
        k = math.floor(t / seg) if t > 0 else 0  # (math's: numpy's floor, without a numpy scalar)
        if k >= 2 * len(self.displacements):
            return x0.copy(), np.zeros_like(x0), np.zeros_like(x0)
        dx = np.asarray(self.displacements[k // 2], dtype=float)
        s, v, a = self.profile(t - k * seg)
        if k % 2 == 0:  # go
            return x0 + s * dx, v * dx, a * dx
        return x0 + (1.0 - s) * dx, -v * dx, -a * dx  # return
