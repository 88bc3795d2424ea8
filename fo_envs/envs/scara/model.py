"""The RRFbR SCARA-like arm: MuJoCo model plus the paper's analytic kinematics and statics.

Bruzzone & Nodehi, "Application of Half-Derivative Damping to Cartesian Space
Position Control of a SCARA-like Manipulator", Robotics 11 (2022) 152.
Internal coordinates theta = [theta1..theta4] (eq. 1), external x = [x, y, z, theta] (eq. 2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from fo_envs.core.mjutil import site_jacobian_xyz_yaw, site_xyz_yaw

XML_PATH = Path(__file__).with_name("scara.xml")


@dataclass(frozen=True)
class ScaraParams:
    """Table 1 of the paper (SI units)."""

    l1: float = 0.900  # l1, length of link 0 (m)
    l2: float = 0.330  # l2, length of link 1 (m)
    l3: float = 0.330  # l3, length of links 3 and 4 (m)
    l4: float = 0.387  # l4, vertical distance between link 1 and point E (m)
    lG1: float = 0.165  # l_G1, c.o.m. of link 1 (m)
    lG3: float = 0.165  # l_G3, c.o.m. of link 3 (m)
    lG4: float = 0.165  # l_G4, c.o.m. of link 4 (m)
    m1: float = 10.0  # m1 (kg)
    m2: float = 5.0  # m2 (kg)
    m3: float = 5.0  # m3 (kg)
    m4: float = 5.0  # m4 (kg)
    m5: float = 12.0  # m5 (kg)
    m6: float = 3.0  # m6 (kg)
    k3: float = 247.3  # k3, balancing spring stiffness (N m/rad)
    theta3p: float = np.deg2rad(-15.0)  # theta_3p, spring neutral position (rad)
    g: float = 9.81  # gravity (m/s^2)

    @property
    def gravity_moment(self) -> float:
        """m3 lG3 + m4 lG4 + l3 (m5 + m6) in kg m (eqs. 12-13)."""
        return self.m3 * self.lG3 + self.m4 * self.lG4 + self.l3 * (self.m5 + self.m6)


#: theta_ref of Table 1: the arm semi-bent, links 3 and 4 horizontal (rad)
THETA_REF = np.deg2rad([-45.0, 90.0, 0.0, -45.0])

ACTUATED_JOINTS = ("theta1", "theta2", "theta3", "theta4")


class ScaraArm:
    """MuJoCo wrapper with named accessors and the analytic model the controllers use.

    ``payload`` (kg) is a point mass added to the end-effector (link 6); the
    analytic gravity compensation (eq. 12) keeps the nominal masses, as a
    controller that does not know the payload would.
    """

    def __init__(self, params: ScaraParams | None = None, xml_path: Path = XML_PATH):
        self.params = params or ScaraParams()
        self.model = mujoco.MjModel.from_xml_path(str(xml_path))
        self.data = mujoco.MjData(self.model)
        jid = {n: mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in
               (*ACTUATED_JOINTS, "link5_hinge", "link4_hinge")}
        self._qadr = np.array([self.model.jnt_qposadr[jid[n]] for n in ACTUATED_JOINTS])
        self._vadr = np.array([self.model.jnt_dofadr[jid[n]] for n in ACTUATED_JOINTS])
        self._q_link5 = self.model.jnt_qposadr[jid["link5_hinge"]]
        self._q_link4 = self.model.jnt_qposadr[jid["link4_hinge"]]
        self._v_link5 = self.model.jnt_dofadr[jid["link5_hinge"]]
        self._v_link4 = self.model.jnt_dofadr[jid["link4_hinge"]]
        self._site_e = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "E")
        self._body6 = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "link6")
        self._mass6 = float(self.model.body_mass[self._body6])
        self._inertia6 = self.model.body_inertia[self._body6].copy()
        self._ipos6 = self.model.body_ipos[self._body6].copy()

    # ---- analytic model (eqs. 3-7, 12) ----------------------------------------
    # In Python floats with math's sin and cos, for speed (on 4 angles each numpy call costs more than
    # its arithmetic): the expressions of the former numpy forms, term by term in the same order, so the
    # same bits (tests/envs/test_scara_speed_invariants.py holds them against those forms).
    @staticmethod
    def _trig(theta) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """((t1, t3, t4, t1 + t2), (s1, c1, s12, c12, s3, c3)): the angles and the sines and cosines
        the model uses, once."""
        t1, t2, t3, t4 = np.asarray(theta, dtype=float).tolist()
        t12 = t1 + t2
        return ((t1, t3, t4, t12),
                (math.sin(t1), math.cos(t1), math.sin(t12), math.cos(t12), math.sin(t3), math.cos(t3)))

    def _forward(self, angles, trig) -> np.ndarray:
        p = self.params
        _, _, t4, t12 = angles
        s1, c1, s12, c12, s3, c3 = trig
        r = p.l3 * c3
        return np.array([p.l2 * c1 + r * c12, p.l2 * s1 + r * s12, p.l1 - p.l3 * s3 - p.l4, t12 + t4])

    def _jacobian(self, trig) -> np.ndarray:
        p = self.params
        s1, c1, s12, c12, s3, c3 = trig
        return np.array([
            [-p.l2 * s1 - p.l3 * c3 * s12, -p.l3 * c3 * s12, -p.l3 * s3 * c12, 0.0],
            [p.l2 * c1 + p.l3 * c3 * c12, p.l3 * c3 * c12, -p.l3 * s3 * s12, 0.0],
            [0.0, 0.0, -p.l3 * c3, 0.0],
            [1.0, 1.0, 0.0, 1.0],
        ])

    def _gravity(self, t3: float, c3: float) -> np.ndarray:
        p = self.params
        return np.array([0.0, 0.0, -p.gravity_moment * p.g * c3 + p.k3 * (t3 - p.theta3p), 0.0])

    def forward_kinematics(self, theta) -> np.ndarray:
        """x = [x, y, z, theta] of point E (eqs. 3-6)."""
        return self._forward(*self._trig(theta))

    def jacobian(self, theta) -> np.ndarray:
        """J(theta) with xdot = J thetadot (eq. 7)."""
        return self._jacobian(self._trig(theta)[1])

    def gravity_compensation(self, theta) -> np.ndarray:
        """tau_g (eq. 12): only joint 3 is loaded by gravity and by the spring."""
        angles, trig = self._trig(theta)
        return self._gravity(angles[1], trig[5])

    def controller_model(self, theta) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(forward_kinematics, jacobian, gravity_compensation) at ``theta``, the three from one
        evaluation of the sines and cosines: what the controller needs at each sample."""
        angles, trig = self._trig(theta)
        return self._forward(angles, trig), self._jacobian(trig), self._gravity(angles[1], trig[5])

    def inverse_kinematics(self, x) -> np.ndarray:
        """theta for external coordinates x, elbow branch of THETA_REF (theta2 > 0)."""
        p = self.params
        px, py, pz, th = x
        s3 = (p.l1 - p.l4 - pz) / p.l3
        if abs(s3) > 1:
            raise ValueError(f"z = {pz} m is out of reach (|sin theta3| = {abs(s3):.3f} > 1)")
        t3 = np.arcsin(s3)
        r = p.l3 * np.cos(t3)
        c2 = (px * px + py * py - p.l2**2 - r * r) / (2 * p.l2 * r)
        if abs(c2) > 1:
            raise ValueError(f"(x, y) = ({px}, {py}) m is out of reach")
        t2 = np.arccos(c2)
        t1 = np.arctan2(py, px) - np.arctan2(r * np.sin(t2), p.l2 + r * np.cos(t2))
        return np.array([t1, t2, t3, th - t1 - t2])

    # ---- MuJoCo accessors -------------------------------------------------------
    # (an index array makes numpy copy: the result is the caller's own)
    def joint_angles(self) -> np.ndarray:
        return self.data.qpos[self._qadr]

    def joint_velocities(self) -> np.ndarray:
        return self.data.qvel[self._vadr]

    def set_joint_state(self, theta, theta_dot=(0.0, 0.0, 0.0, 0.0)) -> None:
        """Put the arm at ``theta`` with the passive four-bar joints closing the loop."""
        theta = np.asarray(theta, dtype=float)
        theta_dot = np.asarray(theta_dot, dtype=float)
        self.data.qpos[self._qadr] = theta
        self.data.qvel[self._vadr] = theta_dot
        # parallelogram: link 5 keeps link 2's attitude, link 4 stays parallel to link 3
        self.data.qpos[self._q_link5] = -theta[2]
        self.data.qpos[self._q_link4] = theta[2]
        self.data.qvel[self._v_link5] = -theta_dot[2]
        self.data.qvel[self._v_link4] = theta_dot[2]
        mujoco.mj_forward(self.model, self.data)

    def end_effector(self) -> np.ndarray:
        """[x, y, z, theta] of point E as MuJoCo places it (site ``E``)."""
        return site_xyz_yaw(self.data, self._site_e)

    def end_effector_position(self) -> np.ndarray:
        """[x, y, z] of point E (m) as MuJoCo places it."""
        return self.data.site_xpos[self._site_e].copy()

    def mujoco_jacobian(self) -> np.ndarray:
        """d[x, y, z, theta]/d theta from MuJoCo, through the four-bar's loop-closure."""
        return site_jacobian_xyz_yaw(self.model, self.data, self._site_e) @ self.loop_velocity_map()

    def loop_velocity_map(self) -> np.ndarray:
        """T (nv x 4) with qvel = T thetadot: the actuated joints' velocities through the
        closed four-bar (link 5 counter-rotates, link 4 follows link 3)."""
        t_map = np.zeros((self.model.nv, 4))
        t_map[self._vadr, range(4)] = 1.0
        t_map[self._v_link5, 2] = -1.0
        t_map[self._v_link4, 2] = 1.0
        return t_map

    def set_payload(self, mass: float) -> None:
        """Add a point mass (kg) at link 6's centre of mass."""
        if not np.isfinite(mass) or mass < 0:
            raise ValueError(f"payload mass must be finite and >= 0 kg, got {mass!r}")
        self.model.body_mass[self._body6] = self._mass6 + mass
        self.model.body_inertia[self._body6] = self._inertia6  # a point mass on the c.o.m.
        self.model.body_ipos[self._body6] = self._ipos6
        mujoco.mj_setConst(self.model, self.data)

    def loop_closure_error(self) -> float:
        """Distance (m) between the two points the four-bar constraint pins together."""
        return float(np.linalg.norm(self.data.efc_pos[: 3])) if self.data.nefc else 0.0
