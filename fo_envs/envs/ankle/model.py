"""CABLEankle: kinematics, statics and the MuJoCo model (Venkata Sai Prathyush, Ceccarelli & Russo 2022).

Frame A (shank platform, fixed) has its origin at the ankle centre, z along the shank (up);
frame B is fixed to the foot platform and coincides with A at the reference pose. The foot
platform turns about the ankle as a spherical joint with ``R = Rz(alpha) Ry(phi) Rx(theta)``
(Section 3.2): phi dorsiflexion/plantarflexion, theta inversion/eversion, alpha
abduction/adduction. Cable i runs from ``a_i`` (shank) to ``R b_i`` (foot), eq. (1):
``l_i = R b_i - a_i``; its length is eq. (2).

Statics (Section 3.3, eqs. 3-7), with the unit vectors ``p_i = l_i / |l_i|`` (shank to foot)
and the tension on the foot ``-T_i p_i``::

    P^T T - F_R = F_ext,   Q^T T = M_ext   (M_R = 0: the ankle is a spherical joint)

``Q^T T = M_ext`` is 3 equations for 4 tensions: one tension is redundant. With ``n`` the
null vector of ``Q^T`` (all of one sign when the cables hold the foot in force closure),
``T = T_0 + lambda n`` (``T_0`` the least-squares solution) and ``F_R`` is affine in lambda.
We choose the lambda that gives the smallest ankle load |F_R| with every tension at least
``tension_floor`` (closed form: the unconstrained minimizer of |F_R(lambda)|, raised to the
floor if needed); ``objective="tension"`` takes the smallest tensions above the floor
instead. Why: the ankle load is the safety quantity of the paper (Section 5, Figure 11) and
the internal tension mostly compresses the ankle; the floor (2 N by default) keeps every
cable taut (assumption (i) of Section 3.2) with a margin over the internal-tension error of
the length control (about 1 N with Table 2's PID: 10 um of cable at 1e5 N/m).

Table 2's foot points as printed all lie at y = 60-75 mm and x >= 0: no set of positive
tensions holds the foot's weight at any pose of the exercise (``force_closure`` is false
everywhere). ``FOOT_POINTS["corrected"]`` restores three minus signs (b1_y, b2_y, b4_x):
every cable then crosses to the opposite side of the leg (a_1, a_2 at y = +30 mm go to
y < 0 on the foot, a_3, a_4 at y = -30 mm to y > 0) and one point lies behind the ankle.
No pattern with fewer than three changes is in force closure over the whole exercise (the
best two-sign pattern over 81 % of it); of the two three-sign patterns that are, this one
keeps force closure over more of Table 1's range of motion (91 % vs 73 % of a grid), and it
alone makes every cable cross (``sign_pattern_search`` in reproduce.py; docs/ankle.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from fo_envs.core.validation import check_choice

#: Table 2, shank platform a_i (m)
SHANK_POINTS = np.array([[20, 30, 50], [-20, 30, 50], [20, -30, 50], [-20, -30, 50]]) * 1e-3
#: Table 2, foot platform b_i (m): as printed and with the lost minus signs restored
FOOT_POINTS = {
    "corrected": np.array([[80, -75, -40], [0, -60, -40], [10, 60, -40], [-90, 60, -40]]) * 1e-3,
    "printed": np.array([[80, 75, -40], [0, 60, -40], [10, 60, -40], [90, 60, -40]]) * 1e-3,
}
GEOMETRIES = tuple(FOOT_POINTS)
#: Table 2: l_i in [20 mm, 200 mm]
CABLE_LENGTH_RANGE = (0.020, 0.200)
#: Tables 1-2: phi in [-50, 20] deg (plantarflexion 50, dorsiflexion 20), theta +/- 12, alpha +/- 10
ROM_DEG = {"phi": (-50.0, 20.0), "theta": (-12.0, 12.0), "alpha": (-10.0, 10.0)}
GRAVITY = 9.81
STATICS_OBJECTIVES = ("ankle_load", "tension")


def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a x b for (n, 3) arrays, C-ordered (np.cross and np.column_stack are slow for small
    arrays; each entry is the same two products and difference either way)."""
    out = np.empty((a.shape[0], 3))
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _cross(a, b) -> np.ndarray:
    """a x b of two 3-vectors in scalar arithmetic (the same products and differences as
    ``_cross_rows``, without its array overhead)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _rz(alpha) -> np.ndarray:
    ca, sa = np.cos(alpha), np.sin(alpha)
    return np.array([[ca, -sa, 0.0], [sa, ca, 0.0], [0.0, 0.0, 1.0]])


def _ry(phi) -> np.ndarray:
    cp, sp = np.cos(phi), np.sin(phi)
    return np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])


def _rx(theta) -> np.ndarray:
    ct, st = np.cos(theta), np.sin(theta)
    return np.array([[1.0, 0.0, 0.0], [0.0, ct, -st], [0.0, st, ct]])


#: Ry(0) and Rx(0) as ``rotation`` builds them (with their -0.0 entries), made once
_RY0, _RX0 = _ry(0.0), _rx(0.0)


def rotation(phi: float, theta: float = 0.0, alpha: float = 0.0) -> np.ndarray:
    """^{AB}R = Rz(alpha) Ry(phi) Rx(theta) (Section 3.2), angles in rad."""
    return _rz(alpha) @ _ry(phi) @ _rx(theta)


def angles_from_rotation(r: np.ndarray) -> np.ndarray:
    """(phi, theta, alpha) of R = Rz(alpha) Ry(phi) Rx(theta), |phi| < 90 deg."""
    s = r[2, 0]
    # np.clip on a scalar costs microseconds at every sample; the comparison selects the same value
    # (and leaves a NaN to np.clip, which keeps it)
    phi = -np.arcsin(s if -1.0 <= s <= 1.0 else np.clip(s, -1.0, 1.0))
    theta = np.arctan2(r[2, 1], r[2, 2])
    alpha = np.arctan2(r[1, 0], r[0, 0])
    return np.array([phi, theta, alpha])


def angular_velocity(angles, rates) -> np.ndarray:
    """omega in frame A for (phi, theta, alpha) and their rates: alpha_dot z + phi_dot Rz y
    + theta_dot Rz Ry x."""
    phi, _, alpha = angles
    dphi, dtheta, dalpha = rates
    rz = rotation(0.0, 0.0, alpha)
    rzy = rotation(phi, 0.0, alpha)
    return dalpha * np.array([0.0, 0.0, 1.0]) + dphi * rz[:, 1] + dtheta * rzy[:, 0]


def rate_matrix(angles) -> np.ndarray:
    """E with omega = E (phi_dot, theta_dot, alpha_dot) (frame A): the columns of
    ``angular_velocity`` for unit rates, (Rz y, Rz Ry x, z)."""
    phi, _, alpha = angles
    rz = _rz(alpha)
    return _rate_columns(rz @ _RY0 @ _RX0, rz @ _ry(phi) @ _RX0)  # rotation(0, 0, alpha), (phi, 0, alpha)


def rotation_and_rate_matrix(angles) -> tuple[np.ndarray, np.ndarray]:
    """(``rotation(*angles)``, ``rate_matrix(angles)``) with their common factor Rz Ry computed once
    (the same products, so the same numbers as the two calls)."""
    phi, theta, alpha = angles
    rz = _rz(alpha)
    rzy = rz @ _ry(phi)
    return rzy @ _rx(theta), _rate_columns(rz @ _RY0 @ _RX0, rzy @ _RX0)


def _rate_columns(rz: np.ndarray, rzy: np.ndarray) -> np.ndarray:
    e = np.empty((3, 3))  # C-ordered, as np.column_stack made it (the solver's input layout)
    e[:, 0], e[:, 1], e[:, 2] = rz[:, 1], rzy[:, 0], (0.0, 0.0, 1.0)
    return e


def _null_vector(qt: np.ndarray) -> np.ndarray:
    """Unit null vector of Q^T (3 x 4), signed so its sum is positive."""
    n = np.linalg.svd(qt)[2][-1]
    return n if n.sum() >= 0 else -n


@dataclass(frozen=True)
class AnkleGeometry:
    """Attachment points of Table 2 (m), with the exercise's foot mass and centre of mass."""

    shank_points: np.ndarray = field(default_factory=lambda: SHANK_POINTS.copy())
    foot_points: np.ndarray = field(default_factory=lambda: FOOT_POINTS["corrected"].copy())
    foot_mass: float = 1.0  # Section 5: "its own mass of 1 Kg"
    #: foot platform centre of mass in frame B (m); the paper is silent: the centroid of b_i
    com: np.ndarray | None = None

    @classmethod
    def named(cls, geometry: str = "corrected", **kw) -> AnkleGeometry:
        check_choice("geometry", geometry, GEOMETRIES)
        return cls(foot_points=FOOT_POINTS[geometry].copy(), **kw)

    @cached_property
    def foot_com(self) -> np.ndarray:
        """The foot's centre of mass in frame B (m): ``com``, or the centroid of the foot points
        (computed once: the fields of this frozen geometry are not meant to change)."""
        return self.foot_points.mean(axis=0) if self.com is None else np.asarray(self.com, float)

    # ---- kinematics (eqs. 1-2) --------------------------------------------------------------
    def cable_vectors(self, r: np.ndarray) -> np.ndarray:
        """^A l_i = R b_i - a_i (eq. 1), rows i = 1..4 (m)."""
        return self.foot_points @ r.T - self.shank_points

    def cable_lengths(self, r: np.ndarray) -> np.ndarray:
        """l_i of eq. (2) (m)."""
        a, b = self.shank_points, self.foot_points
        sq = (a * a).sum(1) + (b * b).sum(1) - 2.0 * np.einsum("ij,ij->i", a, b @ r.T)
        return np.sqrt(sq)

    def structure_matrices(self, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(P^T, Q^T) of eqs. (5)-(6): columns p_i and (R b_i) x p_i (3 x 4 each)."""
        arm = self.foot_points @ r.T
        # per cable, in scalar arithmetic: the same operations in the same order as the array form
        # p = vec / sqrt(sum(vec * vec, axis=1)) (numpy sums 3 terms left to right) and
        # _cross_rows(arm, p), without a dozen array operations on 4 x 3 arrays
        p_rows, q_rows = [], []
        for (x, y, z), (ax, ay, az) in zip(arm.tolist(), self.shank_points.tolist(), strict=True):
            vx, vy, vz = x - ax, y - ay, z - az
            n = math.sqrt(vx * vx + vy * vy + vz * vz)
            px, py, pz = vx / n, vy / n, vz / n
            p_rows.append((px, py, pz))
            q_rows.append((y * pz - z * py, z * px - x * pz, x * py - y * px))
        return np.array(p_rows).T, np.array(q_rows).T

    def cable_velocities(self, r: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """dl_i/dt = p_i . (omega x R b_i) = ((R b_i) x p_i) . omega (Figure 6, cable velocity block)."""
        _, qt = self.structure_matrices(r)
        return qt.T @ np.asarray(omega, float)

    def null_vector(self, r: np.ndarray) -> np.ndarray:
        """Unit null vector of Q^T (internal tension), signed so its sum is positive."""
        return _null_vector(self.structure_matrices(r)[1])

    def force_closure(self, r: np.ndarray) -> bool:
        """True if positive tensions balance any moment about the ankle: Q^T has a null vector
        with all entries of one sign (and rank 3)."""
        _, qt = self.structure_matrices(r)
        if np.linalg.matrix_rank(qt) < 3:
            return False
        return bool(np.all(_null_vector(qt) > 0))

    # ---- statics (eqs. 3-7) ------------------------------------------------------------------
    def gravity_wrench(self, r: np.ndarray, g=(0.0, 0.0, -GRAVITY)) -> tuple[np.ndarray, np.ndarray]:
        """(F_ext, M_ext about the ankle) of the foot's weight (gravity along -z of frame A)."""
        f = self.foot_mass * np.asarray(g, float)
        return f, _cross(r @ self.foot_com, f)

    def statics(self, r: np.ndarray, f_ext, m_ext, tension_floor: float = 2.0,
                objective: str = "ankle_load") -> dict:
        """Tensions T (N) and ankle reaction F_R (N, the force of the ankle on the foot) for the
        external wrench on the foot (eq. 7 with M_R = 0), all tensions >= ``tension_floor``:
        the smallest ankle load (``objective="ankle_load"``) or the smallest tensions
        (``"tension"``).

        ``feasible`` is false if no positive tensions hold the wrench (no force closure and the
        moment outside the cone of the cable moments); then T is the least-squares solution."""
        check_choice("objective", objective, STATICS_OBJECTIVES)
        pt, qt = self.structure_matrices(r)
        f_ext, m_ext = np.asarray(f_ext, float), np.asarray(m_ext, float)
        t0 = np.linalg.lstsq(qt, m_ext, rcond=None)[0]
        n = _null_vector(qt)
        feasible = bool(np.all(n > 1e-9))
        if feasible:
            lam = np.max((tension_floor - t0) / n)  # the smallest internal tension on the floor
            if objective == "ankle_load":
                a, c = pt @ t0 - f_ext, pt @ n
                lam = max(lam, -float(a @ c) / float(c @ c))
            t = t0 + lam * n
        else:
            t, feasible = self._cone_solution(qt, m_ext, tension_floor, t0)
        f_r = pt @ t - f_ext
        return {"tensions": t, "reaction": f_r, "ankle_load": float(np.linalg.norm(f_r)),
                "feasible": feasible, "moment_residual": float(np.linalg.norm(qt @ t - m_ext))}

    @staticmethod
    def _cone_solution(qt, m_ext, floor, t0):
        """Without force closure: the least-sum tensions >= floor by linear programming, if any."""
        from scipy.optimize import linprog

        res = linprog(np.ones(4), A_eq=qt, b_eq=m_ext, bounds=[(floor, None)] * 4, method="highs")
        if res.status == 0:
            return res.x, True
        return t0, False

    def min_norm_solution(self, r: np.ndarray, f_ext, m_ext) -> tuple[np.ndarray, np.ndarray]:
        """The minimum-norm solution of eq. (7) as a whole (pseudo-inverse of the 6 x 7 matrix):
        (T, F_R). Not used by the device (it allows negative tensions); kept to compare with
        the paper's loads (docs/ankle.md)."""
        pt, qt = self.structure_matrices(r)
        a = np.zeros((6, 7))
        a[:3, :4], a[:3, 4:], a[3:, :4] = pt, -np.eye(3), qt
        x = np.linalg.pinv(a) @ np.concatenate([f_ext, m_ext])
        return x[:4], x[4:]


def passive_moment(r: np.ndarray, stiffness: float) -> np.ndarray:
    """Moment (frame A) of the ankle's passive elastic stiffness about the reference pose:
    -K times the rotation vector of R (what MuJoCo's ball-joint stiffness applies)."""
    if stiffness == 0.0:
        return np.zeros(3)
    return -float(stiffness) * Rotation.from_matrix(r).as_rotvec()


# ---- MuJoCo model -------------------------------------------------------------------------------
@dataclass(frozen=True)
class DeviceParams:
    """Cables, winches and the ankle joint of the MuJoCo model (SI units)."""

    pulley_diameter: float = 0.02  # Section 5: "pulley diameter ... 0.02 m"; torque = T d / 2
    cable_stiffness: float = 1e5  # N/m, axial stiffness of a cable (about 1 mm Dyneema, 0.15 m)
    cable_damping: float = 100.0  # N s/m, axial damping of a cable
    max_tension: float = 500.0  # N, the motors' pull limit in the model (pull-only cables)
    ankle_stiffness: float = 0.0  # N m/rad, the ankle's passive stiffness (patient; see docs)
    ankle_damping: float = 0.05  # N m s/rad, the ankle's passive damping (patient; see docs)
    rom_cone_deg: float = 55.0  # MuJoCo ball-joint cone limit (deg), outside Tables 1-2's ROM
    physics_dt: float = 5e-4

    @property
    def pulley_radius(self) -> float:
        return 0.5 * self.pulley_diameter


def _fmt(v) -> str:
    return " ".join(f"{x:.9g}" for x in np.ravel(v))


def build_xml(geom: AnkleGeometry, dev: DeviceParams) -> str:
    """MJCF: the foot platform on a limited ball joint, four pull-only spatial tendons from the
    shank points to the foot points, each pulled by a winch whose cable length integrates the
    commanded cable velocity (``intvelocity``: force = -k (L - l_w) - c dL/dt, clamped to pull)."""
    a, b = geom.shank_points, geom.foot_points
    com = geom.foot_com
    lo, hi = b.min(0), b.max(0)
    half = np.maximum(0.5 * (hi - lo), 0.01)
    half[2] = 0.004
    centre = 0.5 * (hi + lo)
    m = geom.foot_mass
    inertia = m / 3.0 * np.array([half[1] ** 2 + half[2] ** 2, half[0] ** 2 + half[2] ** 2,
                                  half[0] ** 2 + half[1] ** 2])
    shank_sites = "\n".join(
        f'    <site name="a{i + 1}" pos="{_fmt(p)}" size="0.004" rgba="0.2 0.2 0.9 1"/>'
        for i, p in enumerate(a))
    foot_sites = "\n".join(
        f'      <site name="b{i + 1}" pos="{_fmt(p)}" size="0.004" rgba="0.9 0.2 0.2 1"/>'
        for i, p in enumerate(b))
    tendons = "\n".join(
        f'    <spatial name="cable{i + 1}" width="0.0025" rgba="0.85 0.35 0.1 1">'
        f'<site site="a{i + 1}"/><site site="b{i + 1}"/></spatial>' for i in range(4))
    lmin, lmax = CABLE_LENGTH_RANGE
    motors = "\n".join(
        f'    <intvelocity name="winch{i + 1}" tendon="cable{i + 1}" kp="{dev.cable_stiffness:g}" '
        f'kv="{dev.cable_damping:g}" actrange="{lmin:g} {lmax:g}" forcelimited="true" '
        f'forcerange="{-dev.max_tension:g} 0" ctrlrange="-1 1" ctrllimited="true"/>'
        for i in range(4))
    return f"""<mujoco model="cableankle">
  <compiler angle="degree"/>
  <option timestep="{dev.physics_dt:g}" gravity="0 0 {-GRAVITY}" integrator="implicitfast"/>
  <visual><global offwidth="640" offheight="480"/></visual>
  <worldbody>
    <light pos="0 -0.4 0.6" dir="0 1 -1"/>
    <camera name="side" pos="0.05 -0.45 0.05" xyaxes="1 0 0 0 0.1 1"/>
    <geom name="shank_platform" type="box" pos="0 0 0.054" size="0.03 0.04 0.004" rgba="0.6 0.6 0.8 1"
          contype="0" conaffinity="0"/>
    <geom name="shank" type="capsule" fromto="0 0 0.06 0 0 0.2" size="0.03" rgba="0.9 0.8 0.7 0.4"
          contype="0" conaffinity="0"/>
{shank_sites}
    <body name="foot" pos="0 0 0">
      <joint name="ankle" type="ball" limited="true" range="0 {dev.rom_cone_deg:g}"
             stiffness="{dev.ankle_stiffness:g}" damping="{dev.ankle_damping:g}"/>
      <inertial pos="{_fmt(com)}" mass="{m:g}" diaginertia="{_fmt(inertia)}"/>
      <geom name="foot_platform" type="box" pos="{_fmt(centre)}" size="{_fmt(half)}" rgba="0.8 0.5 0.3 1"
            contype="0" conaffinity="0" mass="0"/>
      <geom name="talus" type="sphere" size="0.012" rgba="0.9 0.9 0.9 1" contype="0" conaffinity="0"
            mass="0"/>
{foot_sites}
    </body>
  </worldbody>
  <tendon>
{tendons}
  </tendon>
  <actuator>
{motors}
  </actuator>
</mujoco>
"""


class CableAnkle:
    """The MuJoCo model with named accessors and the analytic model beside it.

    Actuator inputs are cable velocities (m/s, + pays cable out); the winch cable length
    (``act``) integrates them. Tensions are the tendon pulls (N, >= 0).
    """

    def __init__(self, geometry: AnkleGeometry | None = None, device: DeviceParams | None = None):
        self.geometry = geometry or AnkleGeometry()
        self.device = device or DeviceParams()
        self.model = mujoco.MjModel.from_xml_string(build_xml(self.geometry, self.device))
        self.data = mujoco.MjData(self.model)
        self.foot_body = self.model.body("foot").id

    # ---- state ------------------------------------------------------------------------------
    def rotation(self) -> np.ndarray:
        return self.data.xmat[self.foot_body].reshape(3, 3).copy()

    def angles(self) -> np.ndarray:
        """(phi, theta, alpha) (rad)."""
        return angles_from_rotation(self.data.xmat[self.foot_body].reshape(3, 3))

    def angular_velocity(self) -> np.ndarray:
        """omega of the foot in frame A (rad/s); MuJoCo's ball qvel is in the foot frame."""
        return self.rotation() @ self.data.qvel[:3]

    def angle_rates(self) -> np.ndarray:
        """(phi_dot, theta_dot, alpha_dot) from omega (inverse of ``angular_velocity``)."""
        return np.linalg.solve(rate_matrix(self.angles()), self.angular_velocity())

    def cable_lengths(self) -> np.ndarray:
        return self.data.ten_length[:4].copy()

    def cable_speeds(self) -> np.ndarray:
        return self.data.ten_velocity[:4].copy()

    def winch_lengths(self) -> np.ndarray:
        return self.data.act[:4].copy()

    def tensions(self) -> np.ndarray:
        """Cable tensions (N): minus the actuator forces (which can only pull)."""
        return -self.data.actuator_force[:4].copy()

    def ankle_reaction(self) -> np.ndarray:
        """F_R (N): force of the ankle (ball joint) on the foot, from MuJoCo's interaction force
        ``cfrc_int`` (needs ``mj_rnePostConstraint``)."""
        mujoco.mj_rnePostConstraint(self.model, self.data)
        return self.data.cfrc_int[self.foot_body, 3:].copy()

    def set_pose(self, angles, winch_lengths=None) -> None:
        r = rotation(*angles)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, r.ravel())
        self.data.qpos[:4] = quat
        self.data.qvel[:] = 0.0
        if winch_lengths is not None:
            self.data.act[:4] = winch_lengths
        mujoco.mj_forward(self.model, self.data)

    def set_patient_moment(self, moment) -> None:
        """External moment on the foot (N m, frame A): the patient's muscles."""
        self.data.xfrc_applied[self.foot_body, 3:] = moment

    def winch_lengths_for(self, angles, tensions) -> np.ndarray:
        """Winch cable lengths that give ``tensions`` at rest at ``angles``: l - T / k."""
        r = rotation(*angles)
        return self.geometry.cable_lengths(r) - np.asarray(tensions) / self.device.cable_stiffness

    def motor_torques(self, tensions=None) -> np.ndarray:
        """Motor torques (N m) = tension x pulley radius (the paper multiplies by the diameter)."""
        t = self.tensions() if tensions is None else np.asarray(tensions)
        return t * self.device.pulley_radius

    def external_wrench(self, angles, patient_moment, r: np.ndarray | None = None
                        ) -> tuple[np.ndarray, np.ndarray]:
        """(F_ext, M_ext) on the foot at ``angles``: weight, patient moment, passive stiffness.
        ``r``: ``rotation(*angles)`` when the caller has it already."""
        r = rotation(*angles) if r is None else r
        f, m = self.geometry.gravity_wrench(r)
        return f, m + np.asarray(patient_moment, float) + passive_moment(r, self.device.ankle_stiffness)
