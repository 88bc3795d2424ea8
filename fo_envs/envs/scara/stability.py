"""Stability of the sampled Cartesian loop, linearized at the reference pose.

The evidence behind the default gains (docs/scara.md): with the arm's Cartesian mass
Lambda = J^-T M J^-1 at theta_ref, the closed loop over one control period is
s_{k+1} = A s_k with s = (x, xdot, x_{k-1}, ..., x_{k-n}); its spectral radius tells
whether KD / KDHD / KHD are stable at Ts = 5 ms for each way of computing the error
derivative (set point held at zero: regulation about the pose).
"""

from __future__ import annotations

import mujoco
import numpy as np
import scipy.linalg

from fo_envs.controllers.cartesian import ImpedanceGains
from fo_envs.core.fractional import compensated_stiffness, gl_weights
from fo_envs.envs.scara.model import THETA_REF, ScaraArm

#: "backward" and "velocity" are the controller's sampled options; "continuous" applies K and
#: D in continuous time with only the half-derivative sampled (a Simscape-like reading).
LOOP_DERIVATIVES = ("backward", "velocity", "continuous")


def cartesian_mass(arm: ScaraArm | None = None, theta=THETA_REF) -> np.ndarray:
    """Lambda = J^-T M_red J^-1 (kg, kg m^2), M_red the joint mass matrix through the four-bar."""
    arm = arm or ScaraArm()
    arm.set_joint_state(theta)
    m, d = arm.model, arm.data
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    t_map = arm.loop_velocity_map()
    j_inv = np.linalg.inv(arm.jacobian(theta))
    return j_inv.T @ (t_map.T @ full @ t_map) @ j_inv


def sampled_loop_matrix(lam: np.ndarray, gains: ImpedanceGains, dt: float, n: int,
                        derivative: str) -> np.ndarray:
    """One-period transition matrix of the linearized loop (ZOH on the sampled terms)."""
    if derivative not in LOOP_DERIVATIVES:
        raise ValueError(f"unknown derivative {derivative!r}; valid: {', '.join(LOOP_DERIVATIVES)}")
    k, d, hd = (np.asarray(v, dtype=float) for v in (gains.k, gains.d, gains.hd))
    k_eff = compensated_stiffness(k, hd, 0.5, n, dt) if gains.compensate else k
    m = k.size
    lam_inv = np.linalg.inv(lam)
    z, eye = np.zeros((m, m)), np.eye(m)
    if derivative == "continuous":
        a_c = np.block([[z, eye], [-lam_inv @ np.diag(k_eff), -lam_inv @ np.diag(d)]])
    else:
        a_c = np.block([[z, eye], [z, z]])
    b_c = np.vstack([z, lam_inv])
    e = scipy.linalg.expm(np.block([[a_c, b_c], [np.zeros((m, 3 * m))]]) * dt)
    a_d, b_d = e[: 2 * m, : 2 * m], e[: 2 * m, 2 * m:]
    size = 2 * m + m * n
    gain = np.zeros((m, size))  # sampled force u_k = gain @ s_k, with e = -x
    w = gl_weights(0.5, n) / np.sqrt(dt)
    gain[:, :m] -= np.diag(hd) * w[0]
    for j in range(1, n + 1):
        gain[:, 2 * m + m * (j - 1): 2 * m + m * j] -= np.diag(hd) * w[j]
    if derivative != "continuous":
        gain[:, :m] -= np.diag(k_eff)
        if derivative == "backward":
            gain[:, :m] -= np.diag(d) / dt
            gain[:, 2 * m: 3 * m] += np.diag(d) / dt
        else:
            gain[:, m: 2 * m] -= np.diag(d)
    a = np.zeros((size, size))
    a[: 2 * m, : 2 * m] = a_d
    a[: 2 * m] += b_d @ gain
    a[2 * m: 3 * m, :m] = eye  # x_{k} becomes x_{k-1}
    for j in range(2, n + 1):
        a[2 * m + m * (j - 1): 2 * m + m * j, 2 * m + m * (j - 2): 2 * m + m * (j - 1)] = eye
    return a


def spectral_radius(gains: ImpedanceGains, derivative: str, dt: float = 0.005, n: int = 10,
                    lam: np.ndarray | None = None) -> float:
    """max |eigenvalue| of the sampled loop; < 1 means stable about theta_ref."""
    lam = cartesian_mass() if lam is None else lam
    return float(np.abs(np.linalg.eigvals(sampled_loop_matrix(lam, gains, dt, n, derivative))).max())
