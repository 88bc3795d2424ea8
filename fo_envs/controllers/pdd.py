"""Discrete PD and PDD^1/2 position control with output saturation (Bruzzone & Bozzini, Section 2).

    u_k   = Kp e_k + Kd D^1 e_k + Khd D^1/2 e_k,       tau_k = sat(u_k, tau_max)
    D^1   = (1 - z^-1) / T                                          (eq. 3)
    D^1/2 = T^-1/2 (1 - 1/2 z^-1 - 1/8 z^-2 - ... - 21/1024 z^-6)     (eq. 2, 7 coefficients)

with e = theta_r - theta sampled every T (zero-order hold). For the purely inertial axis
1/(J s^2) the gains are written with the natural frequency wn and the nondimensional
coefficients xi and gamma:

    Kp = J wn^2 (eq. 5),  Kd = 2 xi sqrt(J Kp) = 2 xi J wn (eq. 7),
    Khd = gamma Kp^3/4 J^1/4 = gamma J wn^3/2 (eq. 8),  tau_max = J alpha_max (eq. 6).

The half derivative is ``fo_envs.core.fractional.FractionalDerivative`` with n = 6. The
controller is pure: it receives the error and returns the torque.

``step_response`` is the closed-form discrete-time simulation of that loop (the ZOH
discretization of 1/(J s^2) is exact), and ``tune_xi`` finds, for a given gamma, the
smallest xi whose step response has no overshoot (the paper's criterion), by a scan and
SciPy's ``brentq``. Both work in nondimensional units: time in 1/wn, angle in units of
the step, torque in J wn^2 step; the loop then depends only on wn T and on the
saturation level ``sigma = alpha_max / (wn^2 step)`` (= tau_max / (Kp step), the ratio
of the torque limit to the proportional torque of the initial error).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from fo_envs.core.floats import clip
from fo_envs.core.fractional import FractionalDerivative, gl_weight_sum

#: eq. 2: the half derivative truncated to z^-6, i.e. 7 coefficients w_0..w_6
HALF_DERIVATIVE_ORDER = 6

PDD_CONTROLLERS = ("pd", "pdd")

#: default overshoot tolerance of the no-overshoot criterion, as a fraction of the step. A
#: tolerance is needed: exactly zero overshoot is never reached without saturation and
#: only asymptotically with it (docs/inertial_axis.md); xi grows as the tolerance shrinks.
OVERSHOOT_TOL = 1e-6
#: the paper's settling band (Section 2: "settling time to within 2%")
SETTLING_BAND = 0.02


@dataclass(frozen=True)
class PDDGains:
    """Gains of one axis (SI): Kp (N m/rad), Kd (N m s/rad), Khd (N m s^1/2/rad)."""

    kp: float
    kd: float
    khd: float = 0.0

    @classmethod
    def from_nondimensional(cls, inertia: float, wn: float, xi: float, gamma: float) -> PDDGains:
        """eqs. 5, 7, 8: Kp = J wn^2, Kd = 2 xi J wn, Khd = gamma J wn^1.5."""
        for name, v in (("inertia J", inertia), ("wn", wn)):
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be finite and > 0, got {v!r}")
        for name, v in (("xi", xi), ("gamma", gamma)):
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")
        kp = inertia * wn**2
        return cls(kp=kp, kd=2.0 * xi * np.sqrt(inertia * kp), khd=gamma * kp**0.75 * inertia**0.25)

    def nondimensional(self, inertia: float) -> tuple[float, float]:
        """(xi, gamma) of eqs. 7-8 for an axis of inertia J."""
        return (self.kd / (2.0 * np.sqrt(inertia * self.kp)),
                self.khd / (self.kp**0.75 * inertia**0.25))


class PDDController:
    """Discrete PD / PDD^1/2 on ``channels`` independent axes (eqs. 2-3), sampled every ``dt``.

    ``kp``, ``kd``, ``khd`` broadcast to ``(channels,)``; ``tau_max`` (None: no saturation)
    is the output saturation. Samples before the first ``command`` are ``e0`` (see
    ``reset``; zero by default: the axis was at rest on its reference before the step).
    """

    def __init__(self, kp, kd, khd=0.0, dt: float = 0.01, tau_max=None, channels: int = 1,
                 n: int = HALF_DERIVATIVE_ORDER):
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"sampling time dt must be finite and > 0, got {dt!r}")
        shape = (int(channels),)
        self.kp, self.kd, self.khd = (np.broadcast_to(np.asarray(v, dtype=float), shape).copy()
                                      for v in (kp, kd, khd))
        for name, v in (("kp", self.kp), ("kd", self.kd), ("khd", self.khd)):
            if not np.all(np.isfinite(v)) or np.any(v < 0):
                raise ValueError(f"{name} must be finite and >= 0, got {v.tolist()}")
        self.tau_max = None if tau_max is None else np.broadcast_to(
            np.asarray(tau_max, dtype=float), shape).copy()
        if self.tau_max is not None and (not np.all(np.isfinite(self.tau_max)) or np.any(self.tau_max <= 0)):
            raise ValueError(f"tau_max must be finite and > 0 (or None), got {tau_max!r}")
        self.dt = float(dt)
        self.channels = shape[0]
        self._half = FractionalDerivative(0.5, n, dt, channels=self.channels)
        # the gains and the limit as floats, for ``command``'s per-channel arithmetic (the arrays are
        # read-only so that the two cannot differ)
        for v in (self.kp, self.kd, self.khd, self.tau_max):
            if v is not None:
                v.flags.writeable = False
        self._kp, self._kd, self._khd = self.kp.tolist(), self.kd.tolist(), self.khd.tolist()
        self._tau_max = None if self.tau_max is None else self.tau_max.tolist()
        self.reset()

    @classmethod
    def from_gains(cls, gains: PDDGains, dt: float, tau_max=None, n: int = HALF_DERIVATIVE_ORDER):
        return cls(gains.kp, gains.kd, gains.khd, dt=dt, tau_max=tau_max, n=n)

    @property
    def weight_sum(self) -> float:
        """W_1/2(n): the truncated filter gives W/sqrt(T) e on a constant error e."""
        return self._half.weight_sum

    def reset(self, e0=None) -> None:
        e0 = np.zeros(self.channels) if e0 is None else np.broadcast_to(
            np.asarray(e0, dtype=float), (self.channels,)).copy()
        self._half.reset(e0)
        self._e_prev = e0.tolist()  # the previous sample, as floats (``command``)
        self.last_derivative = np.zeros(self.channels)  # D^1 e at the latest sample
        self.last_half_derivative = np.zeros(self.channels)  # D^1/2 e at the latest sample
        self.last_unsaturated = np.zeros(self.channels)  # u_k before saturation

    def command(self, e) -> np.ndarray:
        """Torque for the error sample ``e`` (shape ``(channels,)``), saturated at tau_max."""
        e = np.asarray(e, dtype=float)
        if e.shape != (self.channels,):  # e.g. one error for every channel
            e = np.broadcast_to(e, (self.channels,))
        # D^1/2 e stays the filter's BLAS dot product (its rounding is the filter's own)
        self.last_half_derivative = half = self._half.update(e)
        # The rest per channel in Python floats, for speed (an env has 1-4 channels, and each numpy
        # call on them costs more than the arithmetic): the same IEEE operations in the same order as
        # the array forms, so the same bits (tests/envs/test_pdd_speed_invariants.py):
        #   D^1 e = (e - e_prev) / T,  u = Kp e + Kd D^1 e + Khd D^1/2 e  (left to right),
        #   sat(u) = np.clip(u, -tau_max, tau_max) (``clip``).
        # The batched closed-form loop (``step_response``, up to ~100 channels) runs this too: on
        # 60 channels it cost 10 ms more than the array form over a whole response.
        e_now, dt = e.tolist(), self.dt
        d = [(x - p) / dt for x, p in zip(e_now, self._e_prev, strict=True)]
        self._e_prev = e_now
        u = [kp * x + kd * dx + khd * hx for kp, kd, khd, x, dx, hx
             in zip(self._kp, self._kd, self._khd, e_now, d, half.tolist(), strict=True)]
        self.last_derivative = np.array(d)
        self.last_unsaturated = np.array(u)
        if self._tau_max is None:
            return self.last_unsaturated
        return np.array([clip(x, t) for x, t in zip(u, self._tau_max, strict=True)])


# ---- the closed-form discrete loop on 1/(J s^2) ------------------------------------------


@dataclass
class StepResponse:
    """A nondimensional step response: time in 1/wn, angle in units of the step."""

    t: np.ndarray  # fine time grid, shape (N,)
    theta: np.ndarray  # theta(t) on that grid, shape (N, batch)
    t_samples: np.ndarray  # control instants k T
    theta_samples: np.ndarray  # theta(k T), shape (K + 1, batch)
    omega_samples: np.ndarray  # dtheta/dt (k T)
    tau: np.ndarray  # torque held over [k T, (k+1) T), shape (K, batch)
    peak: np.ndarray  # exact max of theta(t) (continuous time, between samples too)

    @property
    def overshoot(self) -> np.ndarray:
        """max(theta) - 1 where positive (fraction of the step)."""
        return np.maximum(self.peak - 1.0, 0.0)

    def settling_time(self, band: float = SETTLING_BAND) -> np.ndarray:
        """Time (in 1/wn) after which |1 - theta| <= band for good (nan if never)."""
        from fo_envs.core.metrics import settling_time

        return np.array([settling_time(self.t, 1.0 - self.theta[:, i], 0.0, band)
                         for i in range(self.theta.shape[1])])


def step_response(xi, gamma, wn_t: float, sigma: float | None, duration: float = 40.0,
                  oversample: int = 10, n: int = HALF_DERIVATIVE_ORDER) -> StepResponse:
    """Unit step of theta_r at t = 0 on 1/(J s^2) at rest, under sampled PD / PDD^1/2.

    ``xi`` and ``gamma`` broadcast to a batch (one simulation per element); ``wn_t`` is
    wn T; ``sigma`` = alpha_max / (wn^2 step) is the saturation level (None: none);
    ``duration`` in 1/wn. The plant is integrated exactly over each hold interval
    (constant torque: theta is a quadratic in time); ``theta`` is also returned at
    ``oversample`` points per interval, and ``peak`` is its exact maximum.
    """
    if not (np.isfinite(wn_t) and wn_t > 0):
        raise ValueError(f"wn T must be finite and > 0, got {wn_t!r}")
    if sigma is not None and not (np.isfinite(sigma) and sigma > 0):
        raise ValueError(f"saturation level sigma must be finite and > 0 (or None), got {sigma!r}")
    xi, gamma = np.broadcast_arrays(np.atleast_1d(np.asarray(xi, dtype=float)),
                                    np.atleast_1d(np.asarray(gamma, dtype=float)))
    h = float(wn_t)
    ctrl = PDDController(1.0, 2.0 * xi, gamma, dt=h, tau_max=sigma, channels=xi.size, n=n)
    k_steps = int(np.ceil(duration / h))
    m = xi.size
    th = np.zeros((k_steps + 1, m))
    om = np.zeros((k_steps + 1, m))
    tau = np.zeros((k_steps, m))
    peak = np.zeros(m)
    for k in range(k_steps):
        a = ctrl.command(1.0 - th[k])
        tau[k] = a
        th[k + 1] = th[k] + om[k] * h + 0.5 * a * h * h
        om[k + 1] = om[k] + a * h
        # interior extremum of the quadratic where the velocity crosses zero
        with np.errstate(divide="ignore", invalid="ignore"):
            s = -om[k] / a
            interior = np.where((a != 0) & (s > 0) & (s < h), th[k] - 0.5 * om[k] ** 2 / a, -np.inf)
        peak = np.maximum(peak, np.maximum(th[k + 1], interior))
    s = np.arange(oversample) * (h / oversample)
    fine = (th[:-1, None, :] + om[:-1, None, :] * s[None, :, None]
            + 0.5 * tau[:, None, :] * (s**2)[None, :, None]).reshape(-1, m)
    t_fine = (np.arange(k_steps)[:, None] * h + s[None, :]).reshape(-1)
    return StepResponse(
        t=np.append(t_fine, k_steps * h), theta=np.vstack([fine, th[-1:]]),
        t_samples=np.arange(k_steps + 1) * h, theta_samples=th, omega_samples=om, tau=tau, peak=peak,
    )


def tune_xi(gamma: float, wn_t: float, sigma: float | None, tol: float = OVERSHOOT_TOL,
            xi_max: float = 10.0, duration: float = 40.0, n: int = HALF_DERIVATIVE_ORDER,
            xtol: float = 1e-5) -> float:
    """The smallest xi whose unit step response overshoots by at most ``tol`` (the paper's
    criterion, with a numerical tolerance; fraction of the step).

    A scan over xi in (0, xi_max] (one batched simulation) finds the first xi that meets
    the criterion; ``scipy.optimize.brentq`` then locates the boundary between it and the
    previous scan point on f(xi) = overshoot(xi) - tol. Returns ``nan`` if no xi up to
    ``xi_max`` meets it.
    """
    if not (np.isfinite(gamma) and gamma >= 0):
        raise ValueError(f"gamma must be finite and >= 0, got {gamma!r}")
    if not (np.isfinite(tol) and tol > 0):
        raise ValueError(f"overshoot tolerance must be finite and > 0 (fraction of the step), got {tol!r}")
    grid = np.linspace(0.0, xi_max, 101)[1:]
    over = step_response(grid, gamma, wn_t, sigma, duration, oversample=1, n=n).overshoot
    ok = np.nonzero(over <= tol)[0]
    if ok.size == 0:
        return float("nan")
    i = int(ok[0])
    if i == 0:
        lo = 0.0
        if step_response(lo, gamma, wn_t, sigma, duration, 1, n).overshoot[0] <= tol:
            return 0.0
    else:
        lo = float(grid[i - 1])

    def f(x: float) -> float:
        return float(step_response(x, gamma, wn_t, sigma, duration, 1, n).overshoot[0] - tol)

    hi = float(grid[i])
    x = float(brentq(f, lo, hi, xtol=xtol))
    while f(x) > 0 and x < hi:  # brentq's root may sit up to xtol on the overshooting side
        x = min(x + xtol, hi)
    return x


def closed_loop_stiffness_ratio(gamma: float, wn_t: float, n: int = HALF_DERIVATIVE_ORDER) -> float:
    """(Kp + Khd W_1/2(n)/sqrt(T)) / Kp = 1 + gamma W(n) / sqrt(wn T): the truncated filter's
    extra static stiffness (eq. 2 has no compensation for it; W_1/2(6) = 0.2256)."""
    return 1.0 + gamma * gl_weight_sum(0.5, n) / np.sqrt(wn_t)
