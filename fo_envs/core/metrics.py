"""Episode metrics in SI units: the one place where ISE, IAE, ICE and friends are computed.

Samples arrive at the control rate (every ``control_dt``); integrals are
rectangle sums over those samples (the actuator effort is held constant over a
control period, so ICE is exact; the errors are sampled, see the scenario docs).

    ISE = int |e|^2 dt          (SCARA paper eq. 19, translational coordinates)
    ICE = sum_i int tau_i^2 dt  (SCARA paper eq. 18)
    IAE = int sum_i |e_i| dt
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def percent_change(value: float, reference: float) -> float:
    """100 (value - reference) / reference; nan for a zero reference (reproduction tables)."""
    return 100.0 * (value - reference) / reference if reference != 0 else float("nan")


def settling_time(
    t: np.ndarray, err: np.ndarray, t_start: float, band: float, t_end: float = np.inf
) -> float:
    """Time after ``t_start`` at which ``|err|`` (max over channels) enters ``band`` for good.

    Only samples in [t_start, t_end) count. Returns 0 if the error never leaves the
    band there and ``nan`` if it is still outside at the last sample of the window.
    """
    t = np.asarray(t, dtype=float)
    e = np.abs(np.asarray(err, dtype=float))
    if e.ndim > 1:
        e = e.max(axis=1)
    window = (t >= t_start) & (t < t_end)
    t, e = t[window], e[window]
    if t.size == 0:
        return float("nan")
    outside = np.nonzero(e > band)[0]
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    if last == t.size - 1:
        return float("nan")
    return float(t[last + 1] - t_start)


class EpisodeMetrics:
    """Accumulates one episode's errors and actuator efforts sampled every ``dt``.

    ``error_names`` name the error channels (e.g. ``("x", "y", "z")``) and
    ``effort_names`` the actuators (``("tau_1", ...)``); per-channel keys are
    ``e_<name>_max``, ``e_<name>_mean`` and ``<effort>_max``.
    """

    def __init__(self, dt: float, error_names: Sequence[str], effort_names: Sequence[str]):
        self.dt = float(dt)
        self.error_names = tuple(error_names)
        self.effort_names = tuple(effort_names)
        self.reset()

    def reset(self) -> None:
        self._t: list[float] = []
        self._e: list[np.ndarray] = []
        self._u: list[np.ndarray] = []
        self._arrays: tuple | None = None  # arrays()'s, until a sample changes

    def add(self, t: float, error, effort) -> None:
        self._t.append(float(t))
        self._e.append(np.array(error, dtype=float))
        self._u.append(np.array(effort, dtype=float))
        self._arrays = None

    def extend(self, t, errors, efforts) -> None:
        """Append these samples (arrays of shape (k,), (k, n_err), (k, n_eff)): what k calls of ``add``
        with their rows would hold, at a fraction of the cost (a batched env gives an episode's
        samples back at once: 1,400 ``add`` calls cost the 3-PUU ~4 ms an env)."""
        self._t.extend(np.asarray(t, dtype=float).tolist())
        self._e.extend(np.array(errors, dtype=float))
        self._u.extend(np.array(efforts, dtype=float))
        self._arrays = None

    def load(self, t, errors, efforts) -> None:
        """Replace the samples by these (arrays of shape (N,), (N, n_err), (N, n_eff)): what N calls
        of ``add`` with their rows would hold (the batched envs keep their samples in arrays)."""
        self._t = np.asarray(t, dtype=float).tolist()
        self._e = list(np.array(errors, dtype=float))  # its rows (of one copy)
        self._u = list(np.array(efforts, dtype=float))
        self._arrays = None

    @property
    def n_samples(self) -> int:
        return len(self._t)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t, errors, efforts) as arrays of shape (N,), (N, n_err), (N, n_eff), read-only: made once
        until a sample is added (an episode's last step asked for them 5 times, 3 ms of its 4.9 ms on
        the 3-PUU's 1,400 samples)."""
        if self._arrays is None:
            ne, nu = len(self.error_names), len(self.effort_names)
            if not self._t:
                arrays = (np.zeros(0), np.zeros((0, ne)), np.zeros((0, nu)))
            else:
                arrays = (np.array(self._t), np.array(self._e), np.array(self._u))
            for a in arrays:
                a.flags.writeable = False
            self._arrays = arrays
        return self._arrays

    def summary(
        self,
        settle_windows: Sequence[tuple[float, float]] = (),
        settle_band: float | None = None,
    ) -> dict:
        """The episode's metrics (SI units).

        ``settle_windows``: (start, end) pairs, start being an instant at which the
        reference stops moving and end the next instant it moves again; the
        reported ``settling_time`` is the longest settling into ``settle_band``
        over the windows (nan if the error does not settle within one).
        """
        t, e, u = self.arrays()
        dt = self.dt
        ae = np.abs(e)
        au = np.abs(u)
        n = max(len(t), 1)
        out: dict = {
            "duration": float(len(t) * dt),
            "ise": float((e**2).sum() * dt),
            "iae": float(ae.sum() * dt),
            "ice": float((u**2).sum() * dt),
            "e_max": float(ae.max()) if ae.size else 0.0,
            "e_mean": float(ae.sum(axis=0).max() / n) if ae.size else 0.0,
            "effort_max": float(au.max()) if au.size else 0.0,
        }
        for i, name in enumerate(self.error_names):
            out[f"e_{name}_max"] = float(ae[:, i].max()) if len(t) else 0.0
            out[f"e_{name}_mean"] = float(ae[:, i].mean()) if len(t) else 0.0
            out[f"iae_{name}"] = float(ae[:, i].sum() * dt)
        for i, name in enumerate(self.effort_names):
            out[f"{name}_max"] = float(au[:, i].max()) if len(t) else 0.0
        if settle_band is not None:
            times = [settling_time(t, e, a, settle_band, b) for a, b in settle_windows]
            out["settling_time"] = float(np.max(times)) if times else float("nan")
        return out

    def saturation_times(self, limit, offset=0.0, rtol: float = 1e-9) -> np.ndarray:
        """Time (s) each effort channel spent at its limit: |effort - offset| >= limit (1 - rtol)
        (``offset``: a part of the command outside the saturated controller, e.g. gravity)."""
        _, _, u = self.arrays()
        threshold = np.asarray(limit, dtype=float) * (1.0 - rtol)
        at_limit = np.abs(u - np.asarray(offset, dtype=float)) >= threshold
        return at_limit.sum(axis=0) * self.dt

    def settling_times(self, name: str, windows: Sequence[tuple[float, float]], band: float) -> list[float]:
        """Settling time of error channel ``name`` alone into ``band`` in each (start, end) window."""
        t, e, _ = self.arrays()
        i = self.error_names.index(name)
        return [settling_time(t, e[:, i], a, band, b) for a, b in windows]
