"""Position control of the RRPR SCARA by PD / PDD^1/2 (Bruzzone & Bozzini, Sections 3-4).

Three schemes, all built on ``fo_envs.controllers.pdd.PDDController`` (eqs. 2-3):

    joint              tau = sat(PDD(q_d - q)) + G,     q_d = IK(x_d)           (Figure 4)
    inverse_jacobian   tau = sat(PDD(J(q)^-1 (x_d - x(q)))) + G                   (Figure 5)
    transpose_jacobian tau = sat(J(q)^T PDD_cart(x_d - x(q))) + G                 (Figure 6)

``sat`` clips each actuator at tau_max. The first two use the decoupled tuning of Section 4:
each actuator is a 1/(J_i s^2) axis with Section 4's constant inertia J_i, Kp_i = J_i wn^2
(eq. 5), Kd_i = 2 xi J_i wn, Khd_i = gamma J_i wn^1.5 (eqs. 7-8), tau_max_i = J_i alpha_max
(eq. 6; a_max = alpha_max (l1 + l2) for the prismatic joint 3). The paper's numbers (Table
III's (xi, gamma), wn, alpha_max, T and Figure 10's Cartesian gains) are the scenario's:
``fo_envs.envs.rrpr.gains``. The transpose-Jacobian scheme has homogeneous Cartesian gains Kp, Kd, Khd on
x, y, z (Figure 10) and rotational gains that do not matter on a constant-orientation path.
G is the gravity vector (exact compensation) or zero. The controller is pure: the caller
passes errors, the Jacobian and G from its model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fo_envs.controllers.pdd import HALF_DERIVATIVE_ORDER, PDDController, PDDGains
from fo_envs.core.floats import clip
from fo_envs.core.validation import check_choice

SCHEMES = ("joint", "inverse_jacobian", "transpose_jacobian")

try:  # np.linalg.solve's own gufunc (see ``_solve``); a numpy without it uses np.linalg.solve
    from numpy.linalg._umath_linalg import solve1 as _solve1
except ImportError:  # pragma: no cover
    _solve1 = None
#: G when the caller gives none (read-only: shared by every controller)
_ZERO4 = np.zeros(4)
_ZERO4.flags.writeable = False


@dataclass(frozen=True)
class JointTuning:
    """Per-actuator gains and saturation (SI: N m/rad or N/m, ...)."""

    kp: np.ndarray
    kd: np.ndarray
    khd: np.ndarray
    tau_max: np.ndarray
    xi: float
    gamma: float


def decoupled_tuning(inertias, xi: float, gamma: float, wn: float, alpha_max: float,
                     reach: float = 1.0) -> JointTuning:
    """Section 4's tuning for (``xi``, ``gamma``): ``inertias`` are the four constant inertias
    (kg m^2, kg for joint 3), Kp, Kd, Khd by eqs. 5, 7, 8 at ``wn`` (rad/s), tau_max by eq. 6
    from ``alpha_max`` (rad/s^2); ``reach`` = l1 + l2 (m) turns alpha_max into joint 3's a_max."""
    j = np.asarray(inertias, dtype=float)
    if j.shape != (4,) or not np.all(np.isfinite(j)) or np.any(j <= 0):
        raise ValueError(f"inertias must be 4 finite values > 0, got {inertias!r}")
    for name, v in (("alpha_max", alpha_max), ("reach", reach)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be finite and > 0, got {v!r}")
    xi, gamma = float(xi), float(gamma)
    g = [PDDGains.from_nondimensional(float(ji), wn, xi, gamma) for ji in j]
    acc = np.array([alpha_max, alpha_max, alpha_max * reach, alpha_max])
    return JointTuning(kp=np.array([x.kp for x in g]), kd=np.array([x.kd for x in g]),
                       khd=np.array([x.khd for x in g]), tau_max=j * acc, xi=xi, gamma=gamma)


class RrprPositionController:
    """PD / PDD^1/2 in one of ``SCHEMES``, sampled every ``dt``, saturated at ``tau_max``.

    ``kp, kd, khd`` are joint gains (``joint``, ``inverse_jacobian``) or Cartesian gains
    over [x, y, z, theta] (``transpose_jacobian``). Call ``command`` once per sample.
    """

    def __init__(self, scheme: str, kp, kd, khd, tau_max, dt: float,
                 n: int = HALF_DERIVATIVE_ORDER):
        check_choice("scheme", scheme, SCHEMES)
        self.scheme = scheme
        self.tau_max = np.broadcast_to(np.asarray(tau_max, dtype=float), (4,)).copy()
        if not np.all(np.isfinite(self.tau_max)) or np.any(self.tau_max <= 0):
            raise ValueError(f"tau_max must be finite and > 0 on each actuator, got {tau_max!r}")
        # the joint schemes saturate inside the PDD (Figure 1); the transpose scheme after J^T
        inner = None if scheme == "transpose_jacobian" else self.tau_max
        self.pdd = PDDController(kp, kd, khd, dt=dt, tau_max=inner, channels=4, n=n)
        self.tau_max.flags.writeable = False  # ``command`` clips at its floats:
        self._tau_max = self.tau_max.tolist()
        self.dt = float(dt)
        self.last_error = np.zeros(4)  # the PDD's input at the latest sample
        self.last_unsaturated = np.zeros(4)  # joint command before saturation (without G)

    def reset(self, e0=None) -> None:
        self.pdd.reset(e0)
        self.last_error = np.zeros(4)
        self.last_unsaturated = np.zeros(4)

    @property
    def last_derivative(self) -> np.ndarray:
        return self.pdd.last_derivative

    @property
    def last_half_derivative(self) -> np.ndarray:
        return self.pdd.last_half_derivative

    def command(self, *, joint_error=None, cartesian_error=None, jacobian=None,
                tau_gravity=None) -> np.ndarray:
        """Joint torques/forces. ``joint``: needs ``joint_error`` = q_d - q; the Jacobian
        schemes need ``cartesian_error`` = x_d - x(q) and ``jacobian`` = J(q)."""
        if self.scheme == "joint":
            if joint_error is None:
                raise ValueError("scheme 'joint' needs joint_error = q_d - q")
            e = np.asarray(joint_error, dtype=float)
        else:
            if cartesian_error is None or jacobian is None:
                raise ValueError(f"scheme {self.scheme!r} needs cartesian_error and jacobian")
            e_x = np.asarray(cartesian_error, dtype=float)
            jac = np.asarray(jacobian, dtype=float)
            e = _solve(jac, e_x) if self.scheme == "inverse_jacobian" else e_x
        self.last_error = e
        u = self.pdd.command(e)
        if self.scheme == "transpose_jacobian":
            u = jac.T @ u
            self.last_unsaturated = u
            # np.clip(u, -tau_max, tau_max) per entry in floats, for speed (same bits: floats.clip)
            u = np.array([clip(x, t) for x, t in zip(u.tolist(), self._tau_max, strict=True)])
        else:
            self.last_unsaturated = self.pdd.last_unsaturated
        return u + (_ZERO4 if tau_gravity is None else np.asarray(tau_gravity, dtype=float))


def _solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.linalg.solve(a, b)`` for one matrix and one vector, without its Python wrapper: the
    same LAPACK gufunc (``_umath_linalg.solve1``, dgesv), so the same bits, at about a quarter of
    the cost (tests/envs/test_pdd_speed_invariants.py). A singular or non-finite case goes back
    to ``np.linalg.solve``, which raises ``LinAlgError`` as before."""
    if _solve1 is None:
        return np.linalg.solve(a, b)
    with np.errstate(invalid="ignore"):  # the flag a singular matrix raises; decided below
        x = _solve1(a, b, signature="dd->d")
    return x if all(map(math.isfinite, x.tolist())) else np.linalg.solve(a, b)
