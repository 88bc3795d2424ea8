"""The planar cable robot of Boumann & Bruckmann (2022): MuJoCo platform and drums, own cable law.

Section 2 and the parameter set (20): a point platform (m_p = 1 kg, P = 0) in a vertical
1 m x 1 m frame with four cables from the corners b_1 (top left), b_2 (top right), b_3
(bottom left), b_4 (bottom right); gravity along -y. MuJoCo carries

- the platform: two slide joints x, y (qpos = r_p) and a sphere that touches the frame
  (ground, walls, top) on a crash;
- the four drivetrains: hinge joints theta_i with ``armature`` J_d, viscous ``damping``
  mu_c and dry ``frictionloss`` mu_s (eq. 11), driven by a first-order filter actuator
  (``filterexact``, the PT1 of time constant T_1) whose input is the torque command after
  the dead time T_t (a queue of physics steps, T_t = 3 steps at 16 kHz).

Each cable is our own force law, evaluated at every physics step (16 kHz) and applied
through ``qfrc_applied``: a massless parallel spring-damper that never pushes (eq. 6),
stiffness from the total cable length (eqs. 7-8), length and velocity differences
(eqs. 9-10). A broken cable's force is zero (Section 5.2).

Sign conventions (docs/cdpr.md): theta_i > 0 unwinds cable (eq. 7: l_tot = theta r_d + l_0),
so the cable tension turns the drum forward, +f_i r_d, and the motor torque tau_c > 0
winds it in: J_d theta'' = f_i r_d - tau_c - mu_s sign(theta') - mu_c theta' (the paper's
eq. 11 with the angle counted in the winding sense).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from math import sqrt

import mujoco
import numpy as np

from fo_envs.controllers.cable_statics import GRAVITY, cable_vectors
from fo_envs.core import jit

PLATFORM_RADIUS = 0.02  # m, the collision sphere (the paper's platform is a point, P = 0)
FRAME = (-0.5, 0.5, 0.0, 1.0)  # x_min, x_max, y_min (the ground), y_max (m): the anchors' box


@dataclass(frozen=True)
class CdprParams:
    """Parameter set (20) of the paper (SI units)."""

    anchors: tuple = ((-0.5001, 0.4999, -0.4998, 0.5002), (1.0, 1.0, 0.0, 0.0))  # B (m)
    f_min: float = 10.0  # f_min (N)
    f_max: float = 150.0  # f_max (N)
    mass: float = 1.0  # m_p (kg)
    j_drum: float = 2.25e-4  # J_d (kg m^2)
    r_drum: float = 0.015  # r_d (m)
    f_break: float = 4000.0  # f_b (N), minimum breaking force
    stretch_at_break: float = 0.058  # 5.8 % elongation at f_b (eq. 8)
    damping: float = 78.0  # d (N s/m)
    mu_coulomb: float = 7e-4  # mu_s (N m), the sign(theta') term of eq. 11
    mu_viscous: float = 0.05  # mu_c (N m s/rad), the theta' term of eq. 11
    t_pt1: float = 4.3e-4  # T_1 (s), PT1 torque lag
    t_dead: float = 1.875e-4  # T_t (s), dead time
    l_deflection: tuple = (0.25, 0.25, 0.25, 0.25)  # l_d,i (m)
    #: False: eq. 6 (a negative damping force never exceeds the spring force, the cable never
    #: pushes); True: f = k dl + d dl' whenever dl > 0, so the damper can push (a sensitivity
    #: option: the naive reading without the paper's note)
    damper_may_push: bool = False

    @property
    def anchor_matrix(self) -> np.ndarray:
        return np.asarray(self.anchors, dtype=float)

    @property
    def n_cables(self) -> int:
        return self.anchor_matrix.shape[1]


@dataclass(frozen=True)
class SimParams:
    """How the model is simulated (Section 4.1: physics at 16 kHz)."""

    physics_dt: float = 1.0 / 16000.0  # s
    ground_timeconst: float = 2e-3  # s, soft contact of a crash (only for the look of it)
    extras: dict = field(default_factory=dict)


def cable_stiffness(p: CdprParams, l_total) -> np.ndarray:
    """k_l,i of eq. 8: f_b / (0.058 l_tot) (N/m)."""
    return p.f_break / (p.stretch_at_break * np.asarray(l_total, dtype=float))


def cable_force(k, dl, dl_rate, d, damper_may_push: bool = False) -> np.ndarray:
    """Eq. 6: f = k dl + d dl' where the cable is stretched (dl > 0) and the sum pulls
    (k dl > -d dl': a negative damping force never exceeds the spring force), else 0.
    ``damper_may_push``: drop the second condition (the sensitivity option of ``CdprParams``)."""
    k, dl, dl_rate = np.asarray(k, float), np.asarray(dl, float), np.asarray(dl_rate, float)
    f = k * dl + d * dl_rate
    return np.where((dl > 0.0) & ((f > 0.0) | damper_may_push), f, 0.0)


def build_xml(p: CdprParams, sim: SimParams) -> str:
    x0, x1, y0, y1 = FRAME
    t = 0.02  # frame bar half thickness
    drums = "".join(
        f'<body name="drum{i + 1}" pos="{bx + 0.08 * np.sign(bx)} {by + 0.08 * (1 if by > 0.5 else -1)} 0">'
        f'<joint name="theta{i + 1}" type="hinge" axis="0 0 1" armature="{p.j_drum}" '
        f'damping="{p.mu_viscous}" frictionloss="{p.mu_coulomb}"/>'
        f'<inertial pos="0 0 0" mass="1e-6" diaginertia="1e-12 1e-12 1e-12"/>'
        f'<geom type="cylinder" size="0.04 0.01" rgba="0.3 0.3 0.35 1"/>'
        f'<geom type="box" pos="0.03 0 0.012" size="0.012 0.004 0.002" rgba="0.9 0.8 0.2 1"/>'
        f'</body>'
        for i, (bx, by) in enumerate(p.anchor_matrix.T))
    acts = "".join(
        f'<general name="tau_{i + 1}" joint="theta{i + 1}" gear="-1" dyntype="filterexact" '
        f'dynprm="{p.t_pt1}" gaintype="fixed" gainprm="1" biastype="none" actlimited="false"/>'
        for i in range(p.n_cables))
    fg = f'contype="1" conaffinity="1" condim="1" solref="{sim.ground_timeconst} 1" rgba="0.5 0.5 0.55 1"'
    half_w, half_h, ym = 0.5 * (x1 - x0) + 2 * t, 0.5 * (y1 - y0), 0.5 * (y0 + y1)
    return f"""
<mujoco model="cdpr_planar">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{sim.physics_dt}" gravity="{GRAVITY[0]} {GRAVITY[1]} 0" integrator="Euler"/>
  <visual><global offwidth="640" offheight="480"/></visual>
  <default><geom contype="0" conaffinity="0"/></default>
  <worldbody>
    <light pos="0 0.5 3" dir="0 0 -1"/>
    <camera name="front" pos="0 0.5 2.0" xyaxes="1 0 0 0 1 0"/>
    <geom name="ground" type="box" pos="0 {y0 - t} 0" size="{half_w} {t} 0.03" {fg}/>
    <geom name="top" type="box" pos="0 {y1 + t} 0" size="{half_w} {t} 0.03" {fg}/>
    <geom name="left" type="box" pos="{x0 - t} {ym} 0" size="{t} {half_h} 0.03" {fg}/>
    <geom name="right" type="box" pos="{x1 + t} {ym} 0" size="{t} {half_h} 0.03" {fg}/>
    <body name="platform" pos="0 0 0">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <inertial pos="0 0 0" mass="{p.mass}" diaginertia="1e-6 1e-6 1e-6"/>
      <geom name="platform" type="sphere" size="{PLATFORM_RADIUS}" contype="1" conaffinity="1"
            condim="1" rgba="0.85 0.3 0.2 1"/>
    </body>
    {drums}
  </worldbody>
  <actuator>{acts}</actuator>
</mujoco>
"""


def cable_forces(q, v, cables, r_d, damping, kc, may_push, forces, gen) -> None:
    """Eqs. 6-10 at one physics step in scalar arithmetic, the 16 kHz hot path (NumPy's per-call
    overhead on 4-vectors costs more than the arithmetic). ``q``, ``v``: qpos and qvel ([x, y, theta_1,
    ...]); ``cables``: per cable (b_x, b_y, l_0, l_d, alive); ``kc``: f_b / 0.058. Writes the forces
    ``forces[i]`` (N) and the generalized forces ``gen`` = [F_x, F_y, f_1 r_d, ..., f_m r_d].

    Written once for both paths: plain Python calls it on lists (``CableRobot.advance``), and Numba
    compiles this very function into the kernel (``_advance_kernel``)."""
    x, y, vx, vy = q[0], q[1], v[0], v[1]
    fx = 0.0
    fy = 0.0
    for i in range(len(forces)):
        c = cables[i]
        bx, by, l0, ld, alive = c[0], c[1], c[2], c[3], c[4]
        lx = bx - x
        ly = by - y
        length = sqrt(lx * lx + ly * ly)
        ux = lx / length
        uy = ly / length
        l_tot = q[2 + i] * r_d + l0  # eq. 7
        dl = length + ld - l_tot  # eq. 9
        f = 0.0
        if dl > 0.0 and alive:
            f = kc / l_tot * dl + damping * (-(ux * vx + uy * vy) - v[2 + i] * r_d)  # eqs. 6, 8, 10
            if f < 0.0 and not may_push:  # the damper may not push (eq. 6)
                f = 0.0
        fx += f * ux
        fy += f * uy
        forces[i] = f
        gen[2 + i] = f * r_d
    gen[0] = fx
    gen[1] = fy


def dead_time_steps(pending, torque, n: int):
    """The dead time T_t as a queue of physics steps: the torque each of the next ``n`` physics steps
    drives (the waiting ``pending`` ones first, then ``torque``) and what waits after them. Arrays
    with any leading dimensions: ``pending`` (..., n_dead, m), ``torque`` (..., m) -> ((..., n, m),
    (..., n_dead, m)); the batch's N envs at once, or one robot."""
    torque = np.asarray(torque, dtype=float)
    full = np.concatenate([pending, np.repeat(torque[..., None, :], n, axis=-2)], axis=-2)
    return full[..., :n, :], full[..., n:, :]


_cable_forces = jit.njit(cable_forces)  # the compiled law (the function itself without Numba)


@jit.njit
def _advance_kernel(lo, hi, addr, cables, consts, may_push, queue,
                    peak, slack, last, inputs, crashed, qpos_out, qvel_out, warnings_before, warned) -> None:
    """``CableRobot.advance``'s physics steps for each env e in lo..hi-1 of ``addr``
    (``jit.data_addresses``; its ``law_rows``, ``law_consts`` and damper_may_push in ``cables[e]``,
    ``consts[e]``, ``may_push[e]``), in machine code: at each physics step k the cable law
    (``cable_forces``), ``qfrc_applied``, ``ctrl`` = ``queue[e, k]``, MuJoCo's ``mj_step`` and the crash
    test; the peak force and slack count per cable in ``advance``'s loop.

    Writes, per env: ``peak``, ``slack``, the last forces ``last``, the last inputs ``inputs``
    ([ctrl, qfrc_applied] as written), ``crashed`` (set, never cleared), the state after the steps
    (``qpos_out``, ``qvel_out``), MuJoCo's warning counts before them and whether one changed."""
    _, n_sub, m = queue.shape
    n_warn = warnings_before.shape[1]
    for e in range(lo, hi):
        a = addr[e]
        r_d, damping, kc = consts[e, 0], consts[e, 1], consts[e, 2]
        qpos, qvel = jit.carray(jit.as_f64(a[2]), 2 + m), jit.carray(jit.as_f64(a[3]), 2 + m)
        qfrc, ctrl = jit.carray(jit.as_f64(a[4]), 2 + m), jit.carray(jit.as_f64(a[5]), m)
        ncon = jit.carray(jit.as_i32(a[6]), 1)
        warning = jit.carray(jit.as_i32(a[7]), n_warn * jit.WARNING_STRIDE)
        for j in range(n_warn):
            warnings_before[e, j] = warning[j * jit.WARNING_STRIDE]
        f = last[e]
        for i in range(m):
            peak[e, i] = 0.0
            slack[e, i] = 0
        for k in range(n_sub):
            _cable_forces(qpos, qvel, cables[e], r_d, damping, kc, may_push[e], f, qfrc)
            for i in range(m):
                ctrl[i] = queue[e, k, i]  # every step: MuJoCo zeroes ctrl when it resets a bad state
                if f[i] > peak[e, i]:
                    peak[e, i] = f[i]
                elif f[i] <= 0.0:
                    slack[e, i] += 1
            if k == n_sub - 1:  # what this step writes (a reset of a bad state zeroes MuJoCo's copies)
                for i in range(m):
                    inputs[e, i] = ctrl[i]
                for i in range(2 + m):
                    inputs[e, m + i] = qfrc[i]
            jit.mj_step(jit.as_void(a[0]), jit.as_void(a[1]))
            if ncon[0] > 0:
                crashed[e] = True
        for i in range(2 + m):
            qpos_out[e, i] = qpos[i]
            qvel_out[e, i] = qvel[i]
        warned[e] = False
        for j in range(n_warn):
            if warning[j * jit.WARNING_STRIDE] != warnings_before[e, j]:
                warned[e] = True


class CableRobot:
    """MuJoCo wrapper of the planar CDPR, with the cable law and named accessors.

    ``advance(torque, n)`` runs ``n`` physics steps with the motor torque command ``torque``
    (N m, > 0 winds in) entering the dead-time queue; the cable forces are recomputed at
    every physics step. ``broken`` marks cables whose force is zero.
    """

    def __init__(self, params: CdprParams | None = None, sim: SimParams | None = None,
                 start=(-0.35, 0.65)):
        self.params = p = params or CdprParams()
        self.sim = sim or SimParams()
        for name in ("mass", "j_drum", "r_drum", "f_break", "stretch_at_break", "t_pt1"):
            v = getattr(p, name)
            if not np.isfinite(v) or v <= 0:
                raise ValueError(f"{name} must be finite and > 0, got {v!r}")
        for name in ("damping", "mu_coulomb", "mu_viscous", "t_dead"):
            v = getattr(p, name)
            if not np.isfinite(v) or v < 0:
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")
        if not 0 < p.f_min < p.f_max:
            raise ValueError(f"need 0 < f_min < f_max, got f_min={p.f_min}, f_max={p.f_max}")
        self.model = mujoco.MjModel.from_xml_string(build_xml(p, self.sim))
        self.data = mujoco.MjData(self.model)
        self.n_dead = int(round(p.t_dead / self.sim.physics_dt))
        self.anchors = p.anchor_matrix
        self.l_d = np.asarray(p.l_deflection, dtype=float)
        self.m = p.n_cables
        self.set_start(start)
        self.broken = np.zeros(self.m, dtype=bool)
        #: ``broken.any()`` as a plain bool (read at every control step; set with ``broken``)
        self.any_broken = False
        self._alive = np.ones(self.m)
        self._pack()
        self._queue = np.zeros((self.n_dead, self.m))  # the dead time's torques, oldest first
        self._kernel_addr = None  # jit.data_addresses of model and data (made again for a copy's)
        self.forces = np.zeros(self.m)
        self.crashed = False

    # ---- the cable model (eqs. 6-10) ---------------------------------------------
    def set_start(self, start) -> None:
        """x_P,0 of eq. 7: the pose at which the drum angles are zero (l_i,0 = |l_i(x_0)| + l_d,i)."""
        self.start = np.asarray(start, dtype=float)
        x0, x1, y0, y1 = FRAME
        if not (x0 < self.start[0] < x1 and y0 < self.start[1] < y1):
            raise ValueError(f"start pose {tuple(self.start)} m must lie inside the frame "
                             f"x in ({x0}, {x1}), y in ({y0}, {y1})")
        self.l_free0 = cable_vectors(self.anchors, self.start)[1]  # |l_i(x_0)|
        self.l0 = self.l_free0 + self.l_d  # l_i,0
        if hasattr(self, "_alive"):
            self._pack()

    def total_length(self, theta) -> np.ndarray:
        """l_i,tot of eq. 7 (m)."""
        return np.asarray(theta) * self.params.r_drum + self.l0

    def cable_state(self, r, rd, theta, thetad):
        """(forces f (N), unit vectors v (2, m), stretch dl (m)) of every cable (eqs. 6-10),
        a broken cable's force being zero."""
        p = self.params
        v, length = cable_vectors(self.anchors, r)
        l_tot = np.asarray(theta) * p.r_drum + self.l0
        dl = length + self.l_d - l_tot  # eq. 9
        dl_rate = -(v[0] * rd[0] + v[1] * rd[1]) - np.asarray(thetad) * p.r_drum  # eq. 10, l' = -v . r'
        f = cable_force(cable_stiffness(p, l_tot), dl, dl_rate, p.damping, p.damper_may_push) * self._alive
        return f, v, dl

    def break_cable(self, i: int) -> None:
        if not 0 <= i < self.m:
            raise ValueError(f"cable index must be in 0..{self.m - 1}, got {i}")
        self.broken[i] = True
        self.any_broken = True
        self._alive = (~self.broken).astype(float)
        self._pack()

    def repair(self) -> None:
        """All cables intact again (a new episode)."""
        self.broken[:] = False
        self.any_broken = False
        self._alive[:] = 1.0
        self._pack()

    def _pack(self) -> None:
        """Per-cable constants for ``cable_forces``: plain floats for the Python path, arrays for the
        kernel (``law_rows`` (m, 5), ``law_consts`` [r_d, d, f_b / 0.058])."""
        p = self.params
        self._r_d, self._damping = float(p.r_drum), float(p.damping)
        self._kc = float(p.f_break / p.stretch_at_break)
        self._may_push = bool(p.damper_may_push)
        cols = zip(self.anchors[0], self.anchors[1], self.l0, self.l_d, self._alive > 0, strict=True)
        self._cables = [(float(bx), float(by), float(l0), float(ld), bool(a)) for bx, by, l0, ld, a in cols]
        self.law_rows = np.array(self._cables, dtype=float)
        self.law_consts = np.array([self._r_d, self._damping, self._kc])
        self._may_push_row = np.array([self._may_push])

    # ---- state -------------------------------------------------------------------
    def position(self) -> np.ndarray:
        return self.data.qpos[0:2].copy()

    def velocity(self) -> np.ndarray:
        return self.data.qvel[0:2].copy()

    def drum_angles(self) -> np.ndarray:
        return self.data.qpos[2:2 + self.m].copy()

    def drum_velocities(self) -> np.ndarray:
        return self.data.qvel[2:2 + self.m].copy()

    def motor_torque(self) -> np.ndarray:
        """tau_c: the PT1's output (N m, > 0 winds in)."""
        return self.data.act[: self.m].copy()

    def measured_lengths(self) -> tuple[np.ndarray, np.ndarray]:
        """(l, l'): cable lengths and rates from the drum angles alone (Section 4.2)."""
        r = self.params.r_drum
        return self.l_free0 + self.drum_angles() * r, self.drum_velocities() * r

    def set_state(self, r, rd=(0.0, 0.0), theta=None, thetad=None, torque=None) -> None:
        """Place the platform and drums; the PT1 output and dead-time queue hold ``torque``."""
        d = self.data
        mujoco.mj_resetData(self.model, d)
        d.qpos[0:2] = r
        d.qvel[0:2] = rd
        d.qpos[2:2 + self.m] = np.zeros(self.m) if theta is None else theta
        d.qvel[2:2 + self.m] = np.zeros(self.m) if thetad is None else thetad
        tq = np.zeros(self.m) if torque is None else np.asarray(torque, dtype=float)
        d.act[: self.m] = tq
        d.ctrl[:] = tq
        self._queue = np.tile(tq, (self.n_dead, 1))
        self.repair()
        self.crashed = False
        mujoco.mj_forward(self.model, d)
        self.forces = self.cable_state(d.qpos[0:2], d.qvel[0:2], d.qpos[2:2 + self.m],
                                       d.qvel[2:2 + self.m])[0]

    # ---- time stepping -----------------------------------------------------------
    def advance(self, torque, n: int):
        """``n`` physics steps with ``torque`` (N m) entering the dead-time queue now.

        Returns (peak cable force per cable over the steps, number of steps each cable was
        slack (force 0 while intact), crashed). Crash: the platform touched the frame. With
        ``jit.ENABLED`` the steps run in ``_advance_kernel`` (the same bits: tests/envs/test_cdpr.py).
        """
        steps, self._queue = dead_time_steps(self._queue, torque, n)
        peak, slack, crashed, _ = (self._advance_compiled if jit.ENABLED else self._advance_python)(steps)
        return peak, slack, crashed

    def _advance_python(self, steps):
        """The physics steps in plain Python, ``steps`` (n, m) the torques they drive: at each the cable
        law, ``qfrc_applied``, ``ctrl``, ``mj_step`` and the crash test. Returns (peak, slack, crashed,
        the last step's inputs [ctrl, qfrc_applied] as written)."""
        m, d, model = self.m, self.data, self.model
        qpos, qvel, qfrc, ctrl = d.qpos, d.qvel, d.qfrc_applied, d.ctrl
        peak = [0.0] * m
        slack = [0] * m
        crashed = self.crashed
        step, law = mujoco.mj_step, cable_forces
        cables, r_d, damping, kc, may_push = self._cables, self._r_d, self._damping, self._kc, self._may_push
        f, gen = [0.0] * m, [0.0] * (2 + m)
        steps = steps.tolist()
        for k in range(len(steps)):
            law(qpos.tolist(), qvel.tolist(), cables, r_d, damping, kc, may_push, f, gen)
            qfrc[:] = gen
            ctrl[:] = steps[k]  # every step: MuJoCo zeroes ctrl when it resets a bad state
            for i, fi in enumerate(f):
                if fi > peak[i]:
                    peak[i] = fi
                elif fi <= 0.0:
                    slack[i] += 1
            step(model, d)
            if d.ncon > 0:
                crashed = True
        self.forces = np.array(f)
        self.crashed = crashed
        return np.array(peak), np.array(slack) * self._alive, crashed, np.array(steps[-1] + gen)

    def _advance_compiled(self, steps):
        """``_advance_python`` in ``_advance_kernel``, the same bits."""
        addr = self._kernel_addr
        if addr is None or addr[0, 1] != self.data._address or addr[0, 0] != self.model._address:
            addr = self._kernel_addr = np.array([jit.data_addresses(self.model, self.data)], dtype=np.int64)
            m, nq, n_warn = self.m, self.model.nq, len(self.data.warning)
            self._kernel_out = (np.zeros((1, m)), np.zeros((1, m), dtype=np.int64), np.zeros((1, m)),
                                np.zeros((1, 2 * m + 2)), np.zeros(1, dtype=bool), np.zeros((1, nq)),
                                np.zeros((1, nq)), np.zeros((1, n_warn), dtype=np.int32),
                                np.zeros(1, dtype=bool))
        out = self._kernel_out
        peak, slack, last, inputs, crashed = out[:5]
        crashed[0] = self.crashed
        _advance_kernel(0, 1, addr, self.law_rows[None], self.law_consts[None], self._may_push_row,
                        steps[None], *out)
        self.forces = last[0].copy()
        self.crashed = bool(crashed[0])
        return peak[0].copy(), slack[0] * self._alive, self.crashed, inputs[0].copy()

    def static_state(self, r, forces) -> np.ndarray:
        """Drum angles at which the cables, at rest with the platform at ``r``, carry ``forces``
        (inverts eqs. 6-9 with dl' = 0: dl = f / k(l_tot))."""
        p = self.params
        length = cable_vectors(self.anchors, r)[1]
        # f = f_b dl / (0.058 l_tot), l_tot = length + l_d - dl  ->  dl = c l_tot, c = 0.058 f / f_b
        c = p.stretch_at_break * np.asarray(forces, dtype=float) / p.f_break
        l_tot = (length + self.l_d) / (1.0 + c)
        return (l_tot - self.l0) / p.r_drum

    def gravity_wrench(self) -> np.ndarray:
        return self.params.mass * GRAVITY
