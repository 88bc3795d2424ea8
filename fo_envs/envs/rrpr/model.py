"""The RRPR SCARA of Bruzzone & Bozzini (Table II): MuJoCo model plus the analytic model.

Internal coordinates q = [q1, q2, q3, q4] (q3 the prismatic quill, positive downwards, m),
external x = [x, y, z, theta] of point E with theta = q1 + q2 + q4 (Section 3):

    x = l1 cos q1 + l2 cos(q1 + q2),  y = l1 sin q1 + l2 sin(q1 + q2),
    z = l0 - l3 - q3,                 theta = q1 + q2 + q4.

The analytic kinematics, Jacobian, inverse kinematics, inertia matrix H(q) and gravity
vector G(q) are public (the controllers and users build on them) and checked against
MuJoCo in tests/envs/test_rrpr.py.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from fo_envs.core.mjutil import site_jacobian_xyz_yaw, site_xyz_yaw

XML_PATH = Path(__file__).with_name("rrpr.xml")
JOINTS = ("q1", "q2", "q3", "q4")
#: the stroke of the prismatic joint 3 (m); the paper gives none (docs/rrpr.md)
Q3_RANGE = (0.0, 0.8)
#: radius (m) of the solid sphere a payload is modelled as, centred on point E
PAYLOAD_RADIUS = 0.05


@dataclass(frozen=True)
class RrprParams:
    """Table II of the paper (SI units)."""

    l0: float = 1.0  # l0, length of link 0: height of links 1-2 (m)
    l1: float = 0.5  # l1, length of link 1 (m)
    l2: float = 0.5  # l2, length of link 2 (m)
    l3: float = 0.1  # l3, length of link 4: joint 4 to point E (m)
    lG1: float = 0.25  # l_G1 (m)
    lG2: float = 0.25  # l_G2 (m)
    m1: float = 20.0  # m1 (kg)
    m2: float = 10.0  # m2 (kg)
    m3: float = 3.5  # m3 (kg)
    m4: float = 1.5  # m4 (kg)
    IG1: float = 0.467  # I_G1, vertical axis (kg m^2)
    IG2: float = 0.230  # I_G2 (kg m^2)
    IG3: float = 0.010  # I_G3 (kg m^2)
    IG4: float = 0.005  # I_G4 (kg m^2)
    g: float = 9.81  # gravity (m/s^2)

    def equivalent_inertias(self) -> np.ndarray:
        """Section 4's constant inertias per actuator (kg m^2, kg for joint 3):
        1: links 1-4 about axis 1 with q2 = q4 = 0; 2: links 2-4 about axis 2 (q4 = 0);
        3: the translating mass m3 + m4; 4: link 4. Equal to H(q)'s diagonal at q2 = 0."""
        m34 = self.m3 + self.m4
        j2 = self.IG2 + self.m2 * self.lG2**2 + self.IG3 + self.IG4 + m34 * self.l2**2
        j1 = (self.IG1 + self.m1 * self.lG1**2 + self.IG2 + self.m2 * (self.l1 + self.lG2) ** 2
              + self.IG3 + self.IG4 + m34 * (self.l1 + self.l2) ** 2)
        return np.array([j1, j2, m34, self.IG4])


class RrprScara:
    """MuJoCo wrapper with named accessors and the analytic model (dm_control's Physics role)."""

    def __init__(self, params: RrprParams | None = None, xml_path: Path = XML_PATH):
        self.params = params or RrprParams()
        self.model = mujoco.MjModel.from_xml_path(str(xml_path))
        self.data = mujoco.MjData(self.model)
        jid = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in JOINTS]
        self._qadr = np.array([self.model.jnt_qposadr[j] for j in jid])
        self._vadr = np.array([self.model.jnt_dofadr[j] for j in jid])
        # the joints' entries of qpos / qvel as a slice when consecutive (they are in rrpr.xml): a
        # sliced copy is cheaper than a fancy-indexed one, and holds the same values
        self._qsel, self._vsel = (slice(int(a[0]), int(a[0]) + 4) if np.array_equal(a, a[0] + np.arange(4))
                                  else a for a in (self._qadr, self._vadr))
        self._site_e = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "E")
        self._link4 = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "link4")
        # link 4 as Table II has it, to restore exactly when the payload is removed
        self._link4_default = (float(self.model.body_mass[self._link4]),
                               self.model.body_ipos[self._link4].copy(),
                               self.model.body_inertia[self._link4].copy())
        self.payload = 0.0

    def set_payload(self, mass: float) -> None:
        """Carry ``mass`` (kg) at point E, a solid sphere of radius PAYLOAD_RADIUS, in the MuJoCo
        model only (link 4's mass, centre of mass and inertia); the analytic model (``params``)
        stays Table II's, as a controller's model that does not know the payload. 0 restores
        link 4 exactly."""
        if not (np.isfinite(mass) and mass >= 0):
            raise ValueError(f"payload mass must be finite and >= 0 kg, got {mass!r}")
        b = self._link4
        m4, c4, i4 = self._link4_default
        if mass == 0:
            self.model.body_mass[b], self.model.body_ipos[b], self.model.body_inertia[b] = m4, c4, i4
        else:
            e = self.model.site_pos[self._site_e]  # point E in link 4's frame
            m = m4 + mass
            com = (m4 * c4 + mass * e) / m
            d4, dp = c4 - com, e - com
            parallel = lambda mi, d: mi * (d @ d - d**2)  # noqa: E731 (diagonal of the shift term)
            sphere = 0.4 * mass * PAYLOAD_RADIUS**2
            self.model.body_mass[b] = m
            self.model.body_ipos[b] = com
            self.model.body_inertia[b] = i4 + parallel(m4, d4) + sphere + parallel(mass, dp)
        mujoco.mj_setConst(self.model, self.data)
        self.payload = float(mass)

    # ---- analytic model -----------------------------------------------------------
    def forward_kinematics(self, q) -> np.ndarray:
        """x = [x, y, z, theta] of point E."""
        return self.kinematics(q)[0]

    def jacobian(self, q) -> np.ndarray:
        """J(q) with xdot = J qdot."""
        return self.kinematics(q)[1]

    def kinematics(self, q) -> tuple[np.ndarray, np.ndarray]:
        """(x(q), J(q)) from one evaluation of the sines and cosines both use (numpy's), the rest in
        Python floats: the controller needs both at each sample, and on four angles each numpy call
        costs more than its arithmetic. The same IEEE operations in the same order as the former
        numpy-scalar forms, so the same bits (tests/envs/test_pdd_speed_invariants.py)."""
        p = self.params
        q1, q2, q3, q4 = q
        q12 = q1 + q2
        s1, c1, s12, c12 = (float(v) for v in (np.sin(q1), np.cos(q1), np.sin(q12), np.cos(q12)))
        q3, q4, q12 = float(q3), float(q4), float(q12)
        x = np.array([p.l1 * c1 + p.l2 * c12, p.l1 * s1 + p.l2 * s12, p.l0 - p.l3 - q3, q12 + q4])
        jac = np.array([
            [-p.l1 * s1 - p.l2 * s12, -p.l2 * s12, 0.0, 0.0],
            [p.l1 * c1 + p.l2 * c12, p.l2 * c12, 0.0, 0.0],
            [0.0, 0.0, -1.0, 0.0],
            [1.0, 1.0, 0.0, 1.0],
        ])
        return x, jac

    def jacobian_determinant(self, q) -> float:
        """det J = l1 l2 sin q2 (singular with the arm stretched or folded)."""
        p = self.params
        return float(-p.l1 * p.l2 * np.sin(q[1]))

    def inverse_kinematics(self, x, elbow: float = 1.0) -> np.ndarray:
        """q for external coordinates x; ``elbow`` = +1 for q2 > 0, -1 for q2 < 0."""
        p = self.params
        px, py, pz, th = x
        c2 = (px * px + py * py - p.l1**2 - p.l2**2) / (2.0 * p.l1 * p.l2)
        if abs(c2) > 1.0:
            raise ValueError(f"(x, y) = ({px:.4g}, {py:.4g}) m is out of reach "
                             f"(radius {np.hypot(px, py):.4g} m > l1 + l2 = {p.l1 + p.l2} m)")
        q2 = np.sign(elbow) * np.arccos(c2)
        q1 = np.arctan2(py, px) - np.arctan2(p.l2 * np.sin(q2), p.l1 + p.l2 * np.cos(q2))
        q3 = p.l0 - p.l3 - pz
        lo, hi = Q3_RANGE
        if not lo <= q3 <= hi:
            raise ValueError(f"z = {pz:.4g} m is outside the stroke: q3 = {q3:.4g} m not in [{lo}, {hi}] m")
        return np.array([q1, q2, q3, th - q1 - q2])

    def inertia_matrix(self, q) -> np.ndarray:
        """H(q) (eq. 9): links 3 and 4 on the axis at the tip of link 2."""
        p = self.params
        c2 = np.cos(q[1])
        m34 = p.m3 + p.m4
        i34 = p.IG3 + p.IG4
        h22 = p.IG2 + p.m2 * p.lG2**2 + i34 + m34 * p.l2**2
        h12 = h22 + (p.m2 * p.lG2 + m34 * p.l2) * p.l1 * c2
        h11 = (p.IG1 + p.m1 * p.lG1**2 + h22 + (p.m2 + m34) * p.l1**2
               + 2.0 * (p.m2 * p.lG2 + m34 * p.l2) * p.l1 * c2)
        h = np.zeros((4, 4))
        h[0, 0], h[0, 1], h[1, 0], h[1, 1] = h11, h12, h12, h22
        h[2, 2] = m34
        h[0, 3] = h[3, 0] = h[1, 3] = h[3, 1] = h[3, 3] = p.IG4
        return h

    def gravity(self, q=None) -> np.ndarray:
        """G(q) of eq. 9: only the quill is loaded, G3 = -(m3 + m4) g (q3 points down).
        The exact compensation is tau = G(q)."""
        p = self.params
        return np.array([0.0, 0.0, -(p.m3 + p.m4) * p.g, 0.0])

    # ---- MuJoCo accessors -----------------------------------------------------------
    def joint_positions(self) -> np.ndarray:
        return self.data.qpos[self._qsel].copy()

    def joint_velocities(self) -> np.ndarray:
        return self.data.qvel[self._vsel].copy()

    def set_joint_state(self, q, qdot=(0.0, 0.0, 0.0, 0.0)) -> None:
        self.data.qpos[self._qadr] = np.asarray(q, dtype=float)
        self.data.qvel[self._vadr] = np.asarray(qdot, dtype=float)
        mujoco.mj_forward(self.model, self.data)

    def end_effector(self) -> np.ndarray:
        """[x, y, z, theta] of point E as MuJoCo places it (site ``E``)."""
        return site_xyz_yaw(self.data, self._site_e)

    def end_effector_position(self) -> np.ndarray:
        return self.data.site_xpos[self._site_e].copy()

    def mujoco_jacobian(self) -> np.ndarray:
        """d[x, y, z, theta]/dq from MuJoCo (mj_jacSite)."""
        return site_jacobian_xyz_yaw(self.model, self.data, self._site_e)[:, self._vadr]

    def mujoco_inertia_matrix(self) -> np.ndarray:
        full = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, self.data, full)
        return full[np.ix_(self._vadr, self._vadr)]

    def mujoco_bias(self) -> np.ndarray:
        """C(q, qdot) + G(q) as MuJoCo computes it (qfrc_bias)."""
        return self.data.qfrc_bias[self._vadr].copy()
