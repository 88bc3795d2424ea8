"""The 2R arm against a compliant surface: MuJoCo model plus the paper's analytic dynamics.

Fonseca Ferreira & Tenreiro Machado, "Fractional-Order Hybrid Control of Robotic
Manipulators", ICAR 2003 (eqs. 1-3, 7, 8). The arm moves in a vertical plane (gravity
along -y, eq. 2c), the masses are points at the link ends (the form of eq. 2a), and the
tip presses on a plate that moves along the surface normal with mass M, damping B and
stiffness K (eq. 3).

Joint models (``joint_model``):

- ``"ideal"``: rigid transmissions; the motor and gear inertias J_im + J_ig sit on the
  joint as MuJoCo ``armature``, which is exactly eq. 2a's diagonal terms.
- ``"backlash"``: a motor DOF q_im with J_im + J_ig (the motor side) and the link on
  the other side of a clearance h (eq. 7). The clearance is a limited fixed tendon
  q_im - q_i in [-h/2, h/2]; its impact is a stiff spring-damper whose damping ratio
  gives the coefficient of restitution epsilon (``impact_damping_ratio``).
- ``"flexible"``: a motor DOF with J_m = J_im + J_ig, viscous damping B_m on the motor
  velocity and a transmission spring K_m (q_m - q) (eq. 8a-b), as a fixed tendon.

In both non-ideal models the motor *and* gear inertias are on the motor side, so the
ideal model is their limit (h -> 0, K_m -> infinity) and the link side is eq. 2a without
the J terms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import mujoco
import numpy as np

from fo_envs.core.validation import check_choice

JOINT_MODELS = ("ideal", "backlash", "flexible")
TIP_RADIUS = 0.01  # m, the sphere at the tip that touches the plate
PLATE_HALF_THICKNESS = 0.1  # m


@dataclass(frozen=True)
class Arm2RParams:
    """Section 2 of the paper (SI units)."""

    m1: float = 0.5  # m_1 (kg), point mass at the end of link 1
    m2: float = 6.25  # m_2 (kg), point mass at the end of link 2
    r1: float = 1.0  # r_1 (m)
    r2: float = 0.8  # r_2 (m)
    j_motor: tuple[float, float] = (1.0, 1.0)  # J_1m, J_2m (kg m^2)
    j_gear: tuple[float, float] = (4.0, 4.0)  # J_1g, J_2g (kg m^2)
    g: float = 9.81  # m/s^2

    @property
    def j_motor_side(self) -> np.ndarray:
        """J_im + J_ig: the inertias on the motor side of the transmission (kg m^2)."""
        return np.asarray(self.j_motor, dtype=float) + np.asarray(self.j_gear, dtype=float)


@dataclass(frozen=True)
class JointParams:
    """Non-ideal transmissions (Section 4)."""

    backlash: float = 1.8e-4  # h_i, total clearance (rad)
    restitution: float = 0.8  # epsilon_i of eq. 7
    km: float = 2e6  # K_mi (N m/rad)
    bm: float = 1e4  # B_mi (N m s/rad)


@dataclass(frozen=True)
class Surface:
    """The constraint surface of eq. 3: F_c = M x_c'' + B x_c' + K x_c.

    ``theta`` is the surface angle of Figure 1 (pi/2: a vertical wall, the force
    direction x_c along world +x, the position direction y_c along world +y).
    ``preload`` (N) is the nominal contact force: the surface's rest position is placed so
    that the tip sits at the operating point when it pushes with the preload.
    """

    theta: float = np.pi / 2  # theta (rad)
    mass: float = 1e-3  # M (kg); the paper prints 1e3, see docs/hybrid_2r.md
    damping: float = 1.0  # B (N s/m)
    stiffness: float = 1e2  # K (N/m)
    preload: float = 1.0  # F_cd at the operating point (N); not in the paper
    operating_point: tuple[float, float] = (1.0, 1.0)  # {x, y} (m)

    def validate(self) -> None:
        for name in ("mass", "stiffness", "preload"):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0:
                raise ValueError(f"surface {name} must be finite and > 0, got {v!r}")
        if not np.isfinite(self.damping) or self.damping < 0:
            raise ValueError(f"surface damping must be finite and >= 0, got {self.damping!r}")
        if not np.isfinite(self.theta):
            raise ValueError(f"surface theta must be finite, got {self.theta!r}")

    @property
    def normal(self) -> np.ndarray:
        """Unit vector of x_c (into the surface), world frame."""
        return np.array([np.sin(self.theta), -np.cos(self.theta)])

    @property
    def tangent(self) -> np.ndarray:
        """Unit vector of y_c (along the surface), world frame."""
        return np.array([np.cos(self.theta), np.sin(self.theta)])


# ---- analytic model (eqs. 2a-d) -------------------------------------------------------
def inertia_matrix(p: Arm2RParams, q, with_drives: bool = True) -> np.ndarray:
    """H(q) of eq. 2a; ``with_drives=False`` drops J_im + J_ig (the link side of eq. 8b)."""
    c2 = np.cos(q[1])
    a = p.m2 * p.r1 * p.r2 * c2
    h = np.array([
        [(p.m1 + p.m2) * p.r1**2 + p.m2 * p.r2**2 + 2 * a, p.m2 * p.r2**2 + a],
        [p.m2 * p.r2**2 + a, p.m2 * p.r2**2],
    ])
    if with_drives:
        h += np.diag(p.j_motor_side)
    return h


def coriolis(p: Arm2RParams, q, qd) -> np.ndarray:
    """C(q, qdot) of eq. 2b (a vector)."""
    b = p.m2 * p.r1 * p.r2 * np.sin(q[1])
    return np.array([-b * qd[1] ** 2 - 2 * b * qd[0] * qd[1], b * qd[0] ** 2])


# The per-step functions below (gravity, forward_kinematics, tip_xy) take the two link angles
# and use math's sin/cos on floats: the same operations in the same order as numpy's element-wise
# ones, so the same bits (the episode hashes of tests/envs/test_hybrid_2r_contract.py hold it), at a
# tenth of the cost on 2-vectors (docs/hybrid_2r.md, "Speed").
def gravity(p: Arm2RParams, q) -> np.ndarray:
    """G(q) of eq. 2c, for the link angles q = (q_1, q_2) (rad)."""
    c1, c12 = math.cos(q[0]), math.cos(q[0] + q[1])
    return np.array([p.g * ((p.m1 + p.m2) * p.r1 * c1 + p.m2 * p.r2 * c12), p.g * (p.m2 * p.r2 * c12)])


def jacobian(p: Arm2RParams, q) -> np.ndarray:
    """J(q), the transpose of eq. 2d (whose "C_11" we read as C_1 = cos q1)."""
    s1, c1 = np.sin(q[0]), np.cos(q[0])
    s12, c12 = np.sin(q[0] + q[1]), np.cos(q[0] + q[1])
    return np.array([
        [-p.r1 * s1 - p.r2 * s12, -p.r2 * s12],
        [p.r1 * c1 + p.r2 * c12, p.r2 * c12],
    ])


def forward_kinematics(p: Arm2RParams, q) -> np.ndarray:
    """Tip position [x, y] (m) for the link angles q = (q_1, q_2) (rad)."""
    return np.array(tip_xy(p, q[0], q[1]))


def tip_xy(p: Arm2RParams, q1: float, q2: float) -> tuple[float, float]:
    """``forward_kinematics`` as a pair of floats."""
    q12 = q1 + q2
    return p.r1 * math.cos(q1) + p.r2 * math.cos(q12), p.r1 * math.sin(q1) + p.r2 * math.sin(q12)


def inverse_kinematics(p: Arm2RParams, xy, elbow: float = 1.0) -> np.ndarray:
    """q for the tip at ``xy``; ``elbow=+1`` takes q2 > 0."""
    x, y = xy
    c2 = (x * x + y * y - p.r1**2 - p.r2**2) / (2 * p.r1 * p.r2)
    if abs(c2) > 1:
        raise ValueError(f"tip position {tuple(xy)} m is out of reach (r1 + r2 = {p.r1 + p.r2} m)")
    q2 = elbow * np.arccos(c2)
    q1 = np.arctan2(y, x) - np.arctan2(p.r2 * np.sin(q2), p.r1 + p.r2 * np.cos(q2))
    return np.array([q1, q2])


def surface_coordinates(surface: Surface, xy) -> np.ndarray:
    """[x_c, y_c] of a world point: x_c along the normal (into the surface), y_c along it."""
    xy = np.asarray(xy, dtype=float)
    return np.array([surface.normal @ xy, surface.tangent @ xy])


# ---- MuJoCo ---------------------------------------------------------------------------
def plate_centre(surface: Surface, offset: float = 0.0) -> np.ndarray:
    """World [x, y] of the plate's centre when the surface is at rest (x_c = 0): its face then
    sits so that the tip at the operating point pushes it by preload / K, moved ``offset`` (m)
    further along the normal (a surface that is not where the controller expects it)."""
    op = np.asarray(surface.operating_point, dtype=float)
    rest = surface.preload / surface.stiffness
    face = op + (TIP_RADIUS - rest + offset) * surface.normal  # plate face at x_c = 0
    return face + PLATE_HALF_THICKNESS * surface.normal


def restitution_damping_ratio(epsilon: float) -> float:
    """Damping ratio of a linear spring-damper impact whose restitution is ``epsilon``:
    epsilon = exp(-zeta pi / sqrt(1 - zeta^2))."""
    if not 0 < epsilon <= 1:
        raise ValueError(f"restitution epsilon must be in (0, 1], got {epsilon!r}")
    ln = -np.log(epsilon)
    return float(ln / np.sqrt(np.pi**2 + ln**2))


#: MuJoCo's one-sided, discretized impact (about 12 physics steps) bounces more than the
#: linear spring-damper: with 1.18 x the linear-theory damping ratio the measured
#: restitution of a backlash impact is 0.80 (0.79-0.81 for relative speeds of 5e-3 to
#: 0.15 rad/s, ``tests/envs/test_hybrid_2r.py``), calibrated at epsilon = 0.8.
IMPACT_ZETA_CALIBRATION = 1.18


@dataclass(frozen=True)
class SimParams:
    """How the model is simulated (not from the paper)."""

    physics_dt: float = 5e-5  # s
    contact_timeconst: float = 5e-4  # s, tip-plate contact (stiff next to the surface)
    impact_timeconst: float = 2.5e-3  # s, backlash impact: stiffness (tc zeta)^-2, ~0.6 ms long
    #: None: the linear-theory ratio times IMPACT_ZETA_CALIBRATION, which gives epsilon
    impact_damping_ratio: float | None = None


def build_xml(arm: Arm2RParams, joints: JointParams, surface: Surface, joint_model: str,
              sim: SimParams) -> str:
    check_choice("joint_model", joint_model, JOINT_MODELS)
    jm = arm.j_motor_side
    ideal = joint_model == "ideal"
    arm_arm = (f'armature="{jm[0]}"', f'armature="{jm[1]}"') if ideal else ("", "")
    n = surface.normal
    centre = plate_centre(surface)
    zrot = float(np.arctan2(n[1], n[0]))

    def motor(i: int, pos: str) -> str:
        damping = f'damping="{joints.bm}"' if joint_model == "flexible" else ""
        return (f'<body name="motor{i}" pos="{pos}"><inertial pos="0 0 0" mass="1e-6" '
                f'diaginertia="1e-9 1e-9 1e-9"/><joint name="qm{i}" type="hinge" axis="0 0 1" '
                f'armature="{jm[i - 1]}" {damping}/></body>')

    motor1 = "" if ideal else motor(1, "0 0 0")
    motor2 = "" if ideal else motor(2, "0 0 0")
    if ideal:
        tendons = ""
        act_joints = ("q1", "q2")
    else:
        act_joints = ("qm1", "qm2")
        if joint_model == "flexible":
            attrs = f'stiffness="{joints.km}" springlength="0"'
        else:
            zeta = sim.impact_damping_ratio or (
                IMPACT_ZETA_CALIBRATION * restitution_damping_ratio(joints.restitution))
            hh = joints.backlash / 2
            attrs = (f'limited="true" range="{-hh} {hh}" solreflimit="{sim.impact_timeconst} {zeta}" '
                     f'solimplimit="0.99 0.99 1e-6" margin="0"')
        tendons = "<tendon>" + "".join(
            f'<fixed name="trans{i}" {attrs}><joint joint="qm{i}" coef="1"/>'
            f'<joint joint="q{i}" coef="-1"/></fixed>' for i in (1, 2)) + "</tendon>"
    actuators = "".join(
        f'<motor name="tau_{i + 1}" joint="{j}" gear="1"/>' for i, j in enumerate(act_joints))
    return f"""
<mujoco model="hybrid_2r">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{sim.physics_dt}" gravity="0 {-arm.g} 0" integrator="implicitfast"
          cone="pyramidal"/>
  <visual><global offwidth="640" offheight="480"/></visual>
  <default><geom contype="0" conaffinity="0" rgba="0.6 0.6 0.7 1"/></default>
  <worldbody>
    <light pos="0.7 0.5 4" dir="0 0 -1"/>
    <camera name="overview" pos="0.7 0.6 3.6" xyaxes="1 0 0 0 1 0"/>
    <geom name="base" type="cylinder" size="0.06 0.02" rgba="0.3 0.3 0.3 1"/>
    {motor1}
    <body name="link1" pos="0 0 0">
      <joint name="q1" type="hinge" axis="0 0 1" {arm_arm[0]}/>
      <inertial pos="{arm.r1} 0 0" mass="{arm.m1}" diaginertia="1e-6 1e-6 1e-6"/>
      <geom type="capsule" fromto="0 0 0 {arm.r1} 0 0" size="0.025"/>
      <body name="link2" pos="{arm.r1} 0 0">
        {motor2}
        <joint name="q2" type="hinge" axis="0 0 1" {arm_arm[1]}/>
        <inertial pos="{arm.r2} 0 0" mass="{arm.m2}" diaginertia="1e-6 1e-6 1e-6"/>
        <geom type="capsule" fromto="0 0 0 {arm.r2} 0 0" size="0.02" rgba="0.5 0.6 0.8 1"/>
        <site name="tip" pos="{arm.r2} 0 0" size="0.005"/>
        <geom name="tip" type="sphere" pos="{arm.r2} 0 0" size="{TIP_RADIUS}" contype="1"
              conaffinity="1" condim="1" solref="{sim.contact_timeconst} 1"
              solimp="0.99 0.99 1e-6" rgba="0.9 0.3 0.2 1"/>
      </body>
    </body>
    <body name="plate" pos="{centre[0]} {centre[1]} 0" euler="0 0 {zrot}" gravcomp="1">
      <joint name="x_c" type="slide" axis="1 0 0" stiffness="{surface.stiffness}"
             damping="{surface.damping}" springref="0"/>
      <inertial pos="0 0 0" mass="{surface.mass}" diaginertia="1e-9 1e-9 1e-9"/>
      <geom name="plate" type="box" size="{PLATE_HALF_THICKNESS} 0.6 0.05" contype="1"
            conaffinity="1" condim="1" solref="{sim.contact_timeconst} 1"
            solimp="0.99 0.99 1e-6" rgba="0.3 0.7 0.4 0.6"/>
    </body>
  </worldbody>
  {tendons}
  <actuator>{actuators}</actuator>
</mujoco>
"""


class Hybrid2RArm:
    """MuJoCo wrapper with named accessors and the analytic model the controllers use."""

    def __init__(self, joint_model: str = "ideal", arm: Arm2RParams | None = None,
                 joints: JointParams | None = None, surface: Surface | None = None,
                 sim: SimParams | None = None):
        check_choice("joint_model", joint_model, JOINT_MODELS)
        self.joint_model = joint_model
        self.params = arm or Arm2RParams()
        self.joints = joints or JointParams()
        self.surface = surface or Surface()
        self.surface.validate()
        self.sim = sim or SimParams()
        for name in ("backlash", "km", "bm"):
            v = getattr(self.joints, name)
            if not np.isfinite(v) or v <= 0:
                raise ValueError(f"joint {name} must be finite and > 0, got {v!r}")
        restitution_damping_ratio(self.joints.restitution)  # validates epsilon
        self.model = mujoco.MjModel.from_xml_string(
            build_xml(self.params, self.joints, self.surface, joint_model, self.sim))
        self.data = mujoco.MjData(self.model)
        m = self.model

        def adr(name):
            j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            return m.jnt_qposadr[j], m.jnt_dofadr[j]

        self._q = np.array([adr("q1")[0], adr("q2")[0]])
        self._v = np.array([adr("q1")[1], adr("q2")[1]])
        self._qp, self._vp = adr("x_c")
        if joint_model != "ideal":
            self._qm = np.array([adr("qm1")[0], adr("qm2")[0]])
            self._vm = np.array([adr("qm1")[1], adr("qm2")[1]])
        self._plate_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "plate")
        self._plate_joint = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "x_c")
        self._trans = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, f"trans{i}") for i in (1, 2)]
        #: how far the surface sits beyond where its parameters put it (m, along the normal)
        self.surface_offset = 0.0
        self._tip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "tip")
        self._plate = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "plate")
        self._site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tip")
        # Only the tip and the plate collide (build_xml gives no other geom a contype or conaffinity),
        # so every contact is theirs and contact_force needs no geom check per contact
        collide = np.nonzero(m.geom_contype | m.geom_conaffinity)[0]
        assert sorted(collide.tolist()) == sorted((self._tip, self._plate)), collide
        self._contact_result = np.zeros(6)
        self._q_index = tuple(int(i) for i in self._q)
        #: the surface frame as floats (n_x, n_y, t_x, t_y): normal, then tangent (theta is fixed)
        self._frame = (*self.surface.normal.tolist(), *self.surface.tangent.tolist())
        self.q_op = inverse_kinematics(self.params, self.surface.operating_point)

    # ---- parameters changed after construction ---------------------------------------
    def set_surface(self, surface: Surface, offset: float = 0.0) -> None:
        """Give the MuJoCo plate ``surface``'s M, B, K, its rest position shifted ``offset`` (m)
        along the normal; the angle, the preload and the operating point must be the model's
        (they set the geometry). Call ``set_state`` after it."""
        surface.validate()
        if (surface.theta, surface.preload, surface.operating_point) != (
                self.surface.theta, self.surface.preload, self.surface.operating_point):
            raise ValueError("set_surface changes M, B, K and the offset only; theta, preload and the "
                             "operating point are fixed when the model is built")
        if not np.isfinite(offset):
            raise ValueError(f"surface offset must be finite, got {offset!r}")
        m = self.model
        m.jnt_stiffness[self._plate_joint] = surface.stiffness
        m.dof_damping[m.jnt_dofadr[self._plate_joint]] = surface.damping
        m.body_mass[self._plate_body] = surface.mass
        m.body_pos[self._plate_body, :2] = plate_centre(surface, offset)
        self.surface, self.surface_offset = surface, float(offset)

    def set_backlash(self, backlash: float) -> None:
        """Set the clearance h (rad, total) of both joints of the backlash model."""
        if self.joint_model != "backlash":
            raise ValueError(f"set_backlash needs joint_model='backlash', this arm is {self.joint_model!r}")
        if not (np.isfinite(backlash) and backlash > 0):
            raise ValueError(f"joint backlash must be finite and > 0, got {backlash!r}")
        for t in self._trans:
            self.model.tendon_range[t] = (-backlash / 2, backlash / 2)
        self.joints = replace(self.joints, backlash=float(backlash))

    # ---- analytic model ----------------------------------------------------------
    def inertia_matrix(self, q) -> np.ndarray:
        return inertia_matrix(self.params, q, with_drives=self.joint_model == "ideal")

    def gravity(self, q) -> np.ndarray:
        return gravity(self.params, q)

    def jacobian(self, q) -> np.ndarray:
        return jacobian(self.params, q)

    def forward_kinematics(self, q) -> np.ndarray:
        return forward_kinematics(self.params, q)

    def constrained_position(self, q) -> np.ndarray:
        """[x_c, y_c] of the tip in the surface frame (m)."""
        return np.array(self.constrained_coordinates(q[0], q[1]))

    def constrained_coordinates(self, q1: float, q2: float) -> tuple[float, float]:
        """``constrained_position`` as a pair of floats: ``surface_coordinates`` of ``tip_xy``, the
        same products and sums (n_x x + n_y y, t_x x + t_y y), so the same bits."""
        x, y = tip_xy(self.params, q1, q2)
        nx, ny, tx, ty = self._frame
        return nx * x + ny * y, tx * x + ty * y

    # ---- state -----------------------------------------------------------------
    def joint_angles(self) -> np.ndarray:
        return self.data.qpos[self._q]  # a copy (an index array)

    def joint_angle_values(self) -> tuple[float, float]:
        """``joint_angles`` as a pair of floats."""
        qpos = self.data.qpos
        i1, i2 = self._q_index
        return float(qpos[i1]), float(qpos[i2])

    def joint_velocities(self) -> np.ndarray:
        return self.data.qvel[self._v]  # a copy (an index array)

    def motor_angles(self) -> np.ndarray:
        """Motor-side angles q_m (equal to q for the ideal model)."""
        if self.joint_model == "ideal":
            return self.joint_angles()
        return self.data.qpos[self._qm]  # a copy (an index array)

    def motor_velocities(self) -> np.ndarray:
        if self.joint_model == "ideal":
            return self.joint_velocities()
        return self.data.qvel[self._vm]

    def surface_displacement(self) -> float:
        """x_c of eq. 3: how far the surface has been pushed from rest (m)."""
        return float(self.data.qpos[self._qp])

    def tip_position(self) -> np.ndarray:
        """[x, y] of the tip as MuJoCo places it (m)."""
        return self.data.site_xpos[self._site][:2].copy()

    def contact_force(self) -> float:
        """Normal force F_c (N) between tip and surface; 0 when they are apart."""
        d, res = self.data, self._contact_result
        f = 0.0
        for i in range(d.ncon):  # all tip-plate contacts (see __init__)
            mujoco.mj_contactForce(self.model, d, i, res)
            f += res[0]
        return float(f)

    def set_state(self, q, qd=(0.0, 0.0), motor_offset=(0.0, 0.0), x_c: float | None = None) -> None:
        """Put the arm at ``q`` (motors at q + ``motor_offset``), the surface at ``x_c``
        (default: touching the tip at ``q``'s operating point, pushed by the preload less what
        ``surface_offset`` takes away: preload / K - offset)."""
        d = self.data
        q = np.asarray(q, dtype=float)
        d.qpos[self._q] = q
        d.qvel[self._v] = qd
        if self.joint_model != "ideal":
            d.qpos[self._qm] = q + np.asarray(motor_offset, dtype=float)
            d.qvel[self._vm] = qd
        if x_c is None:
            x_c = self.surface.preload / self.surface.stiffness - self.surface_offset
        d.qpos[self._qp] = x_c
        d.qvel[self._vp] = 0.0
        mujoco.mj_forward(self.model, d)

    def static_offset(self, tau) -> np.ndarray:
        """Motor-minus-link angle that carries joint torque ``tau`` in equilibrium."""
        tau = np.asarray(tau, dtype=float)
        if self.joint_model == "flexible":
            return tau / self.joints.km
        if self.joint_model == "backlash":
            return np.sign(tau) * self.joints.backlash / 2
        return np.zeros(2)
