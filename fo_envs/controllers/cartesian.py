"""Cartesian-space impedance / position control: KD, KDHD (with stiffness compensation), KHD.

    KD    tau = J^T (K e + D e^(1)) + tau_g                              (SCARA eq. 11)
    KDHD  tau = J^T ((K - W(n)/Ts^1/2 HD) e + D e^(1) + HD e^(1/2)) + tau_g  (eqs. 14, 17)
    KHD   KDHD with D = 0 on the translational coordinates

For a parallel robot (3-PUU paper eqs. 6, 10, 24) pass ``jacobian = J_p^-1`` to
``command``: J_p^-T = (J_p^-1)^T. Gains may be given in a principal frame P and rotated
into the world frame W, K = R^T K^P R with R = R_W^P (3-PUU eqs. 8, 9, 11).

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
    """Stiffness, damping and half-derivative damping in external coordinates.

    ``k``, ``d``, ``hd`` are the diagonals in the principal frame P. With ``rotation``
    None, P is the world frame and the gains act element-wise. Otherwise ``rotation``
    is R_W^P (rows: P's axes in W), and K = R^T diag(k) R, D and HD likewise
    (3-PUU eqs. 8, 9, 11); then the compensation is the matrix K - W/Ts^1/2 HD (eq. 24).
    """

    k: tuple[float, ...]  # K diagonal (N/m for translations, N m/rad for rotations)
    d: tuple[float, ...]  # D diagonal (N s/m, N m s/rad)
    hd: tuple[float, ...]  # HD diagonal (N s^1/2/m, N m s^1/2/rad)
    compensate: bool = True  # apply eq. 17's stiffness compensation when HD != 0
    rotation: tuple[tuple[float, ...], ...] | None = None  # R_W^P, or None (P = W)

    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(K, D, HD) as full matrices in the world frame (eqs. 8, 9, 11)."""
        k, d, hd = (np.diag(np.asarray(v, dtype=float)) for v in (self.k, self.d, self.hd))
        if self.rotation is None:
            return k, d, hd
        r = np.asarray(self.rotation, dtype=float)
        if r.shape != k.shape or not np.allclose(r @ r.T, np.eye(len(k)), atol=1e-9):
            raise ValueError(f"rotation must be a {k.shape} rotation matrix, got {r.tolist()}")
        return r.T @ k @ r, r.T @ d @ r, r.T @ hd @ r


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
        if gains.rotation is not None:  # full matrices in the world frame
            k, d, hd = gains.matrices()
        self.k = compensated_stiffness(k, hd, 0.5, n, dt) if gains.compensate else k
        self.d = d
        self.hd = hd
        self.full_matrices = gains.rotation is not None
        m = len(gains.k)
        self.channels = m
        self._half = FractionalDerivative(0.5, n, dt, channels=m)
        self._e_prev = np.zeros(m)
        self.last_half_derivative = np.zeros(m)  # e^(1/2) at the latest sample

    def reset(self, e0=None) -> None:
        """Forget the past; samples before t = 0 are ``e0`` (zero by default)."""
        e0 = np.zeros(self.channels) if e0 is None else np.asarray(e0, dtype=float)
        self._half.reset(e0)
        self._e_prev = e0.copy()
        self.last_half_derivative = np.zeros(self.channels)

    def wrench(self, e: np.ndarray, e_dot: np.ndarray | None = None) -> np.ndarray:
        """Generalized force in external coordinates for error ``e`` at this sample."""
        if self.error_derivative == "backward" or e_dot is None:
            e_dot = (e - self._e_prev) / self.dt
        self._e_prev = np.array(e, dtype=float)
        # the half derivative is kept up to date even when HD = 0: it is observed by policies
        self.last_half_derivative = self._half.update(e)
        if self.full_matrices:
            return self.k @ e + self.d @ e_dot + self.hd @ self.last_half_derivative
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


# ---- the 3-PUU paper's gains (Section 5, Tables 2-3, eqs. 15-22, 25) ---------------
PUU_CONTROLLERS = ("kd", "kdhd", "kdhdc")

#: Table 2: comparison -> (zeta_KD, zeta_KDHD, psi_KDHD)
PUU_COMPARISONS = {"I": (0.8, 0.46, 0.7990), "II": (1.0, 0.45, 1.4266), "III": (1.2, 0.48, 2.1510)}


def nondimensional_damping(k, m: float, zeta: float, psi: float = 0.0):
    """d = 2 zeta sqrt(k m) (eqs. 17, 21) and hd = psi k^3/4 m^1/4 (eq. 22).

    Eq. 22 is printed as hd = psi^3/4 m^1/4, which is not in N s^1/2/m. Scaling time by
    sqrt(m/k) in m s^2 + hd s^1/2 + d s + k makes psi = hd / (k^3/4 m^1/4) the
    nondimensional half-derivative gain, as zeta is for d (docs/puu.md).
    """
    k = np.asarray(k, dtype=float)
    return 2.0 * zeta * np.sqrt(k * m), psi * k**0.75 * m**0.25


def puu_gains(
    name: str,
    comparison: str = "I",
    k=(1e3, 1e3, 1e3),
    m: float = 5.0,
    rotation=None,
) -> ImpedanceGains:
    """Gains of the 3-PUU paper for ``"kd"``, ``"kdhd"`` or ``"kdhdc"``.

    ``k``: the stiffness diagonal in the principal frame (N/m); damping from Table 2's
    (zeta, psi) of ``comparison`` per axis with the platform mass ``m`` (eqs. 17, 21,
    22); ``rotation``: R_W^P (eq. 25 for case C) or None. KD has no half-derivative
    term; KDHD is eq. 10 (uncompensated), KDHDc eq. 24.
    """
    check_choice("controller", name, PUU_CONTROLLERS)
    check_choice("comparison", comparison, tuple(PUU_COMPARISONS))
    k = np.broadcast_to(np.asarray(k, dtype=float), (3,))
    if not np.all(np.isfinite(k)) or np.any(k <= 0):
        raise ValueError(f"stiffness k must be finite and > 0 N/m on each axis, got {k.tolist()}")
    if not np.isfinite(m) or m <= 0:
        raise ValueError(f"mass m must be finite and > 0 kg, got {m!r}")
    zeta_kd, zeta_kdhd, psi = PUU_COMPARISONS[comparison]
    if name == "kd":
        d, hd = nondimensional_damping(k, m, zeta_kd)
        hd = np.zeros(3)
    else:
        d, hd = nondimensional_damping(k, m, zeta_kdhd, psi)
    rot = None if rotation is None else tuple(map(tuple, np.asarray(rotation, dtype=float)))
    return ImpedanceGains(k=tuple(k), d=tuple(d), hd=tuple(hd), compensate=name == "kdhdc", rotation=rot)


def rotation_z(angle_rad: float) -> np.ndarray:
    """R_W^P for a principal frame rotated by ``angle`` about z (eq. 25 at 45 deg)."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
