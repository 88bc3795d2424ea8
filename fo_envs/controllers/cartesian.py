"""Cartesian-space impedance / position control: KD, KDHD (with stiffness compensation), KHD.

    KD    tau = J^T (K e + D e^(1)) + tau_g                              (SCARA eq. 11)
    KDHD  tau = J^T ((K - W(n)/Ts^1/2 HD) e + D e^(1) + HD e^(1/2)) + tau_g  (eqs. 14, 17)
    KHD   KDHD with D = 0 on the translational coordinates

with e = x_d - x(theta) in external coordinates. The half-derivative is the
finite-memory Grünwald–Letnikov filter of ``fo_envs.core.fractional`` (eqs. 15-16).
The controller is pure: it receives the error, its derivative, the Jacobian and
the gravity torque from the caller (the env reads them from its model).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fo_envs.core.fractional import FractionalDerivative, compensated_stiffness
from fo_envs.core.validation import check_choice

ERROR_DERIVATIVES = ("velocity", "backward")


@dataclass(frozen=True)
class ImpedanceGains:
    """Diagonal stiffness, damping and half-derivative damping in external coordinates."""

    k: tuple[float, ...]  # K diagonal (N/m for translations, N m/rad for rotations)
    d: tuple[float, ...]  # D diagonal (N s/m, N m s/rad)
    hd: tuple[float, ...]  # HD diagonal (N s^1/2/m, N m s^1/2/rad)
    compensate: bool = True  # apply eq. 17's stiffness compensation when HD != 0


class CartesianImpedanceController:
    """KD / KDHD / KHD in external coordinates, sampled every ``dt``.

    ``error_derivative``: ``"velocity"`` uses e^(1) = xdot_d - J(theta) thetadot from
    the measured joint velocities; ``"backward"`` uses (e_k - e_{k-1}) / Ts.
    """

    def __init__(
        self,
        gains: ImpedanceGains,
        dt: float,
        n: int = 10,
        error_derivative: str = "velocity",
    ):
        check_choice("error_derivative", error_derivative, ERROR_DERIVATIVES)
        k, d, hd = (np.asarray(v, dtype=float) for v in (gains.k, gains.d, gains.hd))
        if not (k.shape == d.shape == hd.shape):
            raise ValueError(f"k, d, hd must have the same length, got {k.shape}, {d.shape}, {hd.shape}")
        self.gains = gains
        self.dt = float(dt)
        self.n = int(n)
        self.error_derivative = error_derivative
        self.k = compensated_stiffness(k, hd, 0.5, n, dt) if gains.compensate else k
        self.d = d
        self.hd = hd
        self._half = FractionalDerivative(0.5, n, dt, channels=k.size)
        self._e_prev = np.zeros(k.size)
        self.last_half_derivative = np.zeros(k.size)  # e^(1/2) at the latest sample

    def reset(self, e0=None) -> None:
        """Forget the past; samples before t = 0 are ``e0`` (zero by default)."""
        e0 = np.zeros(self.k.size) if e0 is None else np.asarray(e0, dtype=float)
        self._half.reset(e0)
        self._e_prev = e0.copy()
        self.last_half_derivative = np.zeros(self.k.size)

    def wrench(self, e: np.ndarray, e_dot: np.ndarray | None = None) -> np.ndarray:
        """Generalized force in external coordinates for error ``e`` at this sample."""
        if self.error_derivative == "backward" or e_dot is None:
            e_dot = (e - self._e_prev) / self.dt
        self._e_prev = np.array(e, dtype=float)
        # the half derivative is kept up to date even when HD = 0: it is observed by policies
        self.last_half_derivative = self._half.update(e)
        return self.k * e + self.d * e_dot + self.hd * self.last_half_derivative

    def command(self, e, e_dot, jacobian: np.ndarray, tau_gravity: np.ndarray) -> np.ndarray:
        """Joint torques tau = J^T F + tau_g."""
        return jacobian.T @ self.wrench(e, e_dot) + tau_gravity


# ---- the SCARA paper's gains (Section 5) ------------------------------------------
SCARA_CONTROLLERS = ("kd", "kdhd", "khd")

#: The printed k_xyz = 8e5 N/m and hd_theta = 2.4e4 N m s^1/2/rad make the 5 ms loop
#: unstable (spectral radius 1.19-1.26 for the three controllers, and ~120 for hd_theta)
#: and cannot give Table 2's errors; 8e4 and 24 (two exponent slips) reproduce Table 2's
#: relative columns and Figures 6-7. Evidence in docs/scara.md.
SCARA_K_XYZ_PRINTED = 8e5
SCARA_K_XYZ_DEFAULT = 8e4
SCARA_HD_THETA_PRINTED = 2.4e4
SCARA_HD_THETA_DEFAULT = 24.0


def scara_gains(
    name: str,
    d_xyz: float | None = None,
    hd_xyz: float | None = None,
    hd_theta: float | None = None,
    k_xyz: float = SCARA_K_XYZ_DEFAULT,
    k_theta: float = 5e2,
) -> ImpedanceGains:
    """Gains of the SCARA paper for ``"kd"``, ``"kdhd"`` or ``"khd"``.

    Defaults (Section 5, Table 2): KD d_xyz = 5000 N s/m, d_theta = 7.5 N m s/rad;
    KDHD d_xyz = 2500, hd_xyz = 23600 N s^1/2/m, d_theta = 3.75, hd_theta as
    ``SCARA_HD_THETA_DEFAULT``; KHD d_xyz = 0, hd_xyz = 47200 (the end of the iso-ICE
    line, eq. 20) with KDHD's rotational gains. Stiffness ``SCARA_K_XYZ_DEFAULT`` N/m
    (printed: 8e5) and 500 N m/rad.
    """
    check_choice("controller", name, SCARA_CONTROLLERS)
    defaults = {
        "kd": (5000.0, 0.0, 7.5, 0.0),
        "kdhd": (2500.0, 23600.0, 3.75, SCARA_HD_THETA_DEFAULT),
        "khd": (0.0, 47200.0, 3.75, SCARA_HD_THETA_DEFAULT),
    }[name]
    d0, hd0, d_th, hd_th0 = defaults
    d = d0 if d_xyz is None else float(d_xyz)
    hd = hd0 if hd_xyz is None else float(hd_xyz)
    hd_th = hd_th0 if hd_theta is None else float(hd_theta)
    if name == "kd" and (hd != 0.0 or hd_th != 0.0):
        raise ValueError("controller 'kd' has no half-derivative term; use 'kdhd' to set hd_xyz/hd_theta")
    for label, v in (("d_xyz", d), ("hd_xyz", hd), ("hd_theta", hd_th)):
        if not np.isfinite(v) or v < 0:
            raise ValueError(f"{label} must be finite and >= 0, got {v!r}")
    for label, v in (("k_xyz", k_xyz), ("k_theta", k_theta)):
        if not np.isfinite(v) or v <= 0:
            raise ValueError(f"{label} must be finite and > 0, got {v!r}")
    return ImpedanceGains(
        k=(k_xyz, k_xyz, k_xyz, k_theta),
        d=(d, d, d, d_th),
        hd=(hd, hd, hd, hd_th),
        compensate=name != "kd",
    )
