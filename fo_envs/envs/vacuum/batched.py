"""VacuumGripperGrasp-v0 for N envs at once (``core.batched``): the native vector env's batches.

The array forms of ``VacuumGripperGraspEnv``'s hooks and of its simulation's control period
(``model.VacuumGripperSim.advance``), each the same arithmetic in the same order (the comments name
the hook). What the single env's step costs, and what the batch does with it:

* The per-physics-step force law (``VacuumGripperSim._apply_vacuum``: the cups' offsets, the seals,
  the slip window, the vacuum wrench, then the hinge's servo) is most of the step in Python (20
  physics steps a control period, ~75 us of Python each). The batch computes it once per physics step for the
  N envs on arrays of N: the 3 x 3 products are NumPy's stacked ``@`` (one BLAS call per matrix of
  the stack, as the env's own ``@`` on its matrix) and the cups' gaps ``einsum`` over the stack
  (tests/envs/test_vacuum_batched.py holds both bit for bit against the env's own calls).
* Each env keeps its own MuJoCo model and data (the pads' contacts: one combined model would not be
  bit-identical): ``mj_step(m, d)`` per env per physics step, its frames copied into the batch's
  arrays before each physics step, the wrench and the servo's torque written back.
* The MVF (a Clarabel SOCP, ~1.5 solves a step; the env asks for it three times a step) stays each
  env's own problem: a solver over N problems at once would not give Clarabel's bits. The batch
  computes the N right-hand sides on arrays (``planar_state_loads`` then ``equilibrium_rhs``, the
  test holds their bytes) and reads each problem's cache of its last solve (``MVFProblem.
  solve_rhs``'s, the same data giving the same bits), calling ``solve_rhs`` on a miss. The solves and
  the physics steps are what a step costs now (about 0.25 and 0.35 ms of its ~1 ms in a batch of 8).
* The classical controller (``MVFShortestTimeController.command``: the law's alpha while it runs,
  then the PD on the target) and the reward, observation and cost terms are element-wise.

The simulation's Python state (the planned hinge angle, the seals, the slip and its window, the
loss time) lives in the batch's arrays between steps; the MuJoCo state always lives in each env's
own data. ``case="prism"`` (Section 5's frame loads per physics step) steps env by env.
"""

from __future__ import annotations

from collections import deque

import mujoco
import numpy as np

from fo_envs.core.batched import BatchedScenario
from fo_envs.core.floats import square_as_pow
from fo_envs.envs.vacuum.env import VacuumMeasurement
from fo_envs.envs.vacuum.mvf import GRAVITY


class VacuumGripperGraspBatch(BatchedScenario):
    """N planar ``VacuumGripperGraspEnv`` (box, trapezoid, sphere) stepped together, bit for bit as
    each alone."""

    @classmethod
    def unsupported(cls, kw):
        base = super().unsupported(kw)
        if base is not None:
            return base
        if kw.case == "prism":  # its frame loads per physics step (VacuumGripperSim._apply_frame_loads)
            return "case='prism' (the warehouse path's frame loads are not batched)"
        return None

    def __init__(self, envs):
        e0 = envs[0]
        n = len(envs)
        sim0 = e0.sim
        s = sim0.sim  # SimParams: the same keywords, so the same for every env of the batch
        self.sub, self.dt = e0.n_substeps, s.physics_dt
        self.dt2 = s.physics_dt**2  # VacuumGripperSim.advance: Python's pow of a float
        self.gi, self.kp, self.kv = s.gripper_inertia, s.servo_kp, s.servo_kv
        self.seal_gap, self.slip_limit, self.slip_speed = s.seal_gap, s.slip_limit, s.slip_speed
        self.k = k = sim0.grasp.n_cups
        self.hist_len = sim0._tang_hist.maxlen
        self.span_full = (self.hist_len - 1) * self.dt  # _apply_vacuum's span of a full window
        self.g, self.o = sim0._grip, sim0._obj
        col = lambda name: np.array([getattr(e, name) for e in envs], dtype=float)  # noqa: E731
        self.capacity, self.duration = col("capacity"), col("duration")
        self.goal_weight, self.effort_weight = col("goal_weight"), col("effort_weight")
        self.loss_penalty, self.noise_std = col("loss_penalty"), col("sensor_noise_std")
        # the cups in the object frame and in the gripper frame (VacuumGripperSim.advance's cups_g)
        self.points = np.stack([e.sim.grasp.points for e in envs])
        self.normals = np.stack([e.sim.grasp.normals for e in envs])
        self.cups_g = np.stack([e.sim.g_home + e.sim.grasp.points for e in envs])
        # views into each env's own MjData, bound once (each ``data.<name>`` builds a new array)
        self.views = [(e.mj_data.xmat, e.mj_data.xpos, e.mj_data.xipos, e.mj_data.qpos, e.mj_data.qvel)
                      for e in envs]
        self.writes = [(e.mj_data.xfrc_applied[self.o], e.mj_data.ctrl, e.mj_model, e.mj_data) for e in envs]
        nb = e0.mj_model.nbody
        self.xmat, self.xpos, self.xipos = np.zeros((n, nb, 9)), np.zeros((n, nb, 3)), np.zeros((n, nb, 3))
        self.qpos0, self.qvel0 = np.zeros(n), np.zeros(n)
        # the simulation's state (VacuumGripperSim.reset's fields)
        self.theta_d, self.omega_d = np.zeros(n), np.zeros(n)
        self.sealed = np.ones((n, k), dtype=bool)
        self.n_sealed = np.full(n, k, dtype=np.int64)
        self.normal_sum, self.pxn_sum = np.zeros((n, 3)), np.zeros((n, 3))
        self.slip, self.slip_rate = np.zeros(n), np.zeros(n)
        self.lost_time, self.onset_time = np.full(n, np.nan), np.full(n, np.nan)
        self.hist = np.zeros((n, self.hist_len))  # the slip window, right-aligned: its last hist_n[i] entries
        self.hist_n = np.zeros(n, dtype=np.int64)
        self.hist_full = False  # every env's window full
        # the env's measurement (VacuumMeasurement: q[0], alpha[0], mvf) and the law of its episode
        self.meas_q, self.meas_alpha, self.meas_mvf = np.zeros(n), np.zeros(n), np.zeros(n)
        self.theta_f = np.zeros(n)
        self.samples = np.zeros((n, int(max(e.n_steps for e in envs)), 5))  # the env's ``samples``
        self.radius = col("radius")
        # planar_state_loads's terms of the joint state (-sin, -cos, w ** 2): once per state
        self.neg_sin, self.neg_cos, self.w2 = np.zeros(n), np.zeros(n), np.zeros(n)
        # the MVF problems (the controller's nominal one, the object really carried) and their data
        self.mvf_problems = {"nominal": [None] * n, "object": [None] * n}
        self.mvf_data = {w: (np.zeros((n, 3, 3)), np.zeros(n), np.zeros(n)) for w in self.mvf_problems}
        # the controller's law (MVFShortestTimeController, one leg) and its PD, per env
        self.law = {k: np.zeros(n) for k in ("t_start", "end", "duration", "t1", "t2", "alpha_a", "alpha_d",
                                              "theta_i", "theta_f", "kp", "kd", "fv")}
        super().__init__(envs)

    # ---- state ------------------------------------------------------------------------
    def _gather(self, i):
        env = self.envs[i]
        sim = env.sim
        self.theta_d[i], self.omega_d[i] = sim.theta_d[0], sim.omega_d[0]
        self.sealed[i] = sim.sealed
        self.n_sealed[i] = sim._n_sealed
        self.normal_sum[i], self.pxn_sum[i] = sim._normal_sum, sim._pxn_sum
        self.slip[i], self.slip_rate[i] = sim.slip, sim.slip_rate
        self.lost_time[i], self.onset_time[i] = sim.lost_time, sim.onset_time
        h = list(sim._tang_hist)
        self.hist_n[i] = len(h)
        self.hist_full = bool((self.hist_n == self.hist_len).all())
        self.hist[i] = 0.0
        if h:
            self.hist[i, self.hist_len - len(h):] = h
        m = env.measurement
        self.meas_q[i], self.meas_alpha[i], self.meas_mvf[i] = m.q[0], m.alpha[0], m.mvf
        self.theta_f[i] = env.theta_f  # task="benchmark" draws it per episode
        if env.samples:
            self.samples[i, :len(env.samples)] = env.samples
        for which, problem in (("nominal", env.problem), ("object", env.object_problem)):
            self.mvf_problems[which][i] = problem
            inertia, mass, sign = self.mvf_data[which]
            inertia[i], mass[i], sign[i] = problem.grasp.inertia, problem.grasp.mass, problem.torque_sign
        c = env.controller  # task="benchmark" replans it per episode
        leg = c.legs[0]
        for k, v in (("t_start", leg.t_start), ("end", leg.t_start + leg.duration),
                     ("duration", leg.duration), ("t1", leg.t1), ("t2", leg.t2), ("alpha_a", leg.alpha_a),
                     ("alpha_d", leg.alpha_d), ("theta_i", leg.theta_i), ("theta_f", leg.theta_f),
                     ("kp", c.kp), ("kd", c.kd), ("fv", c.capacity)):
            self.law[k][i] = v
        self._read(i)
        self._state_loads(i)

    def _scatter(self, i):
        env = self.envs[i]
        sim = env.sim
        sim.theta_d, sim.omega_d = np.array([self.theta_d[i]]), np.array([self.omega_d[i]])
        sim.sealed = self.sealed[i].copy()
        sim._n_sealed = int(self.n_sealed[i])
        sim._normal_sum, sim._pxn_sum = self.normal_sum[i].copy(), self.pxn_sum[i].copy()
        sim.slip, sim.slip_rate = float(self.slip[i]), float(self.slip_rate[i])
        sim.lost_time, sim.onset_time = float(self.lost_time[i]), float(self.onset_time[i])
        sim._tang_hist = deque(self.hist[i, self.hist_len - int(self.hist_n[i]):].tolist(),
                               maxlen=self.hist_len)
        env.measurement = VacuumMeasurement(np.array([self.meas_q[i]]), np.array([self.meas_alpha[i]]),
                                            float(self.meas_mvf[i]))
        env.samples = [tuple(r) for r in self.samples[i, :int(self.step_count[i])].tolist()]

    def _read(self, i):
        """Env i's MuJoCo frames and hinge state, as its data holds them now."""
        xm, xp, xi, qp, qv = self.views[i]
        self.xmat[i], self.xpos[i], self.xipos[i] = xm, xp, xi
        self.qpos0[i], self.qvel0[i] = qp[0], qv[0]

    def _read_all(self):
        xmat, xpos, xipos, qpos0, qvel0 = self.xmat, self.xpos, self.xipos, self.qpos0, self.qvel0
        for i, (xm, xp, xi, qp, qv) in enumerate(self.views):
            xmat[i], xpos[i], xipos[i] = xm, xp, xi
            qpos0[i], qvel0[i] = qp[0], qv[0]

    def _state_loads(self, rows=None):
        """planar_state_loads's terms of the joint state now, of every env (or the envs ``rows``):
        -sin(theta), -cos(theta) (NumPy's sin of each float, as the env's, entry by entry) and w ** 2
        (Python's pow)."""
        rows = np.arange(self.n) if rows is None else np.atleast_1d(rows)
        th = self.qpos0[rows].tolist()
        self.neg_sin[rows] = [-np.sin(v) for v in th]
        self.neg_cos[rows] = [-np.cos(v) for v in th]
        self.w2[rows] = square_as_pow(self.qvel0[rows])

    def _rhs(self, alpha, which):
        """The right-hand side of eqs. 9-10 (N, 6) that ``VacuumGripperGraspEnv._mvf(alpha, problem)``
        solves for, at the joint state now, for the nominal problem or the object's:
        ``planar_state_loads`` then ``equilibrium_rhs``, element-wise the same operations (the zeros
        of the loads' vectors multiplied as the env's are, for the signs of zeros), ``i_g @ v`` a
        stacked gemv per env as the env's own."""
        inertia, mass, sign = self.mvf_data[which]
        n, w = self.n, self.qvel0
        b = np.empty((n, 6))
        # accel - gravity: [a r, w^2 r, 0] - GRAVITY [-sin, -cos, 0]; times the mass
        b[:, 0] = mass * (alpha * self.radius - GRAVITY * self.neg_sin)
        b[:, 1] = mass * (self.w2 * self.radius - GRAVITY * self.neg_cos)
        b[:, 2] = mass * (0.0 - GRAVITY * 0.0)
        v = np.zeros((n, 3, 1))
        v[:, 2, 0] = alpha
        i_alpha = (inertia @ v)[:, :, 0]
        v[:, 2, 0] = w
        i_omega = (inertia @ v)[:, :, 0]
        # torque = i_g alpha + cross3(omega, i_g omega), omega = [0, 0, w]
        b[:, 3] = i_alpha[:, 0] + (0.0 * i_omega[:, 2] - w * i_omega[:, 1])
        b[:, 4] = i_alpha[:, 1] + (w * i_omega[:, 0] - 0.0 * i_omega[:, 2])
        b[:, 5] = i_alpha[:, 2] + (0.0 * i_omega[:, 1] - 0.0 * i_omega[:, 0])
        b[:, 3:] *= sign[:, None]
        return b

    def _mvfs(self, alpha, which, skip=()):
        """``VacuumGripperGraspEnv._mvf(alpha, problem)`` of every env (``_rhs``), each by its own
        problem: its last solve's answer when the data are the same bits (``MVFProblem.solve_rhs``'s
        cache, read directly: the env's many asks at one state cost no wrapper), else its ``solve_rhs``."""
        b = self._rhs(alpha, which)
        out = np.empty(self.n)
        for i, (problem, row) in enumerate(zip(self.mvf_problems[which], b, strict=True)):
            if i in skip:  # a diverged env's: not asked for
                out[i] = np.nan
                continue
            last = problem._last
            if last is not None and last[0] == row.tobytes():
                out[i] = last[1].fv
            else:
                out[i] = problem.solve_rhs(row.copy()).fv
        return out

    # ---- the simulation's control period (VacuumGripperSim.advance, planar) -------------------
    def _cup_offsets(self):
        """``VacuumGripperSim._cup_offsets`` of every env from the frames read: (gap, tang), (N, K)."""
        rg = self.xmat[:, self.g].reshape(-1, 3, 3)
        ro = self.xmat[:, self.o].reshape(-1, 3, 3)
        rgt = rg.transpose(0, 2, 1)
        r_rel = rgt @ ro  # one gemm per env, as rg.T @ ro
        pos = (rgt @ (self.xpos[:, self.o] - self.xpos[:, self.g])[:, :, None])[:, :, 0]  # a gemv per env
        d = (self.cups_g - pos[:, None, :]) @ r_rel - self.points
        gap = np.einsum("nij,nij->ni", d, self.normals)
        t = d - gap[:, :, None] * self.normals
        return gap, np.sqrt(np.add.reduce(t * t, axis=2)), ro

    def _apply_vacuum(self, fv):
        """``VacuumGripperSim._apply_vacuum`` of every env: the seals, the slip window, the slip, and
        the vacuum's wrench on the object (N, 6)."""
        gap, tang, ro = self._cup_offsets()
        holds = gap <= self.seal_gap
        if not holds.all():  # a seal lost somewhere: its sums, with the env's own code
            self.sealed &= holds
            for i in np.flatnonzero(np.count_nonzero(self.sealed, axis=1) != self.n_sealed):
                sim, sealed = self.envs[i].sim, self.sealed[i]
                self.n_sealed[i] = int(np.count_nonzero(sealed))
                self.normal_sum[i] = sim.grasp.normals[sealed].sum(axis=0)
                self.pxn_sum[i] = sim._pxn[sealed].sum(axis=0)
        # the window: hist.append(float(np.add.reduce(tang)) / len(tang)); a full one drops its oldest
        self.hist[:, :-1] = self.hist[:, 1:]
        self.hist[:, -1] = np.add.reduce(tang, axis=1) / self.k
        if self.hist_full:  # every window full: the usual case, after an episode's first 10 ms
            self.slip_rate = (self.hist[:, -1] - self.hist[:, 0]) / self.span_full
        else:
            self.hist_n = np.minimum(self.hist_n + 1, self.hist_len)
            full = self.hist_n == self.hist_len
            self.slip_rate = np.where(full, (self.hist[:, -1] - self.hist[:, 0]) / self.span_full, 0.0)
            self.hist_full = bool(full.all())
        most = np.maximum.reduce(tang, axis=1)
        self.slip = np.where(most > self.slip, most, self.slip)  # Python's max(slip, most)
        wrench = np.empty((self.n, 6))
        f = wrench[:, :3] = fv[:, None] * (ro @ self.normal_sum[:, :, None])[:, :, 0]
        a = self.xpos[:, self.o] - self.xipos[:, self.o]  # offset; then mvf.cross3(offset, f_tot)
        wrench[:, 3] = a[:, 1] * f[:, 2] - a[:, 2] * f[:, 1]
        wrench[:, 4] = a[:, 2] * f[:, 0] - a[:, 0] * f[:, 2]
        wrench[:, 5] = a[:, 0] * f[:, 1] - a[:, 1] * f[:, 0]
        wrench[:, 3:] += fv[:, None] * (ro @ self.pxn_sum[:, :, None])[:, :, 0]  # a sum of two: either order
        return wrench

    def _batch_advance(self, act):
        """``VacuumGripperGraspEnv._advance_physics`` of every env: the MVF of the object carried at the
        start (``_mvfs``), the control period's physics steps (``VacuumGripperSim.advance``: the force
        law on arrays of N, then ``mj_step`` of each env's own model), the MVF at the end, the sample;
        with the base's divergence checks per env (``ControlledEnv.step``'s)."""
        n, dt, envs = self.n, self.dt, self.envs
        fv_sample = fv = np.clip(act[:, 1], 0.0, self.capacity)  # _vacuum
        alpha = act[:, 0].copy()  # the action's alpha drives the hinge
        t0 = self.step_count * self.control_dt
        e0 = self.theta_f - self.qpos0  # _error, at the period's start
        mvf_start = self._mvfs(alpha, "object")
        before = [env._warning_number.tolist() for env in envs]
        # VacuumGripperSim.advance: fv = max(float(fv), 0.0); theta_d integrates the held alpha exactly
        fv = np.where(0.0 > fv, 0.0, fv)
        th_acc, om_inc = 0.5 * alpha * self.dt2, alpha * dt
        gi, kp, kv = self.gi, self.kp, self.kv
        writes = self.writes
        for i in range(self.sub):
            wrench = self._apply_vacuum(fv)
            ctrl = gi * (alpha + kp * (self.theta_d - self.qpos0) + kv * (self.omega_d - self.qvel0))
            for (xfrc, c, m, d), w, u in zip(writes, wrench, ctrl.tolist(), strict=True):
                xfrc[:] = w
                c[0] = u
                mujoco.mj_step(m, d)
            self._read_all()
            self.theta_d = self.theta_d + self.omega_d * dt + th_acc
            self.omega_d = self.omega_d + om_inc
            # the slip's onset and the loss, at t0 + i dt + dt (computed only when some env needs it)
            onset = (self.slip_rate > self.slip_speed) | (self.n_sealed < self.k)
            if onset.any():
                self.onset_time = np.where(onset & ~np.isfinite(self.onset_time), t0 + i * dt + dt,
                                           self.onset_time)
            lost = (self.slip > self.slip_limit) | (self.n_sealed == 0)
            if lost.any():
                self.lost_time = np.where(lost & ~np.isfinite(self.lost_time), t0 + i * dt + dt,
                                          self.lost_time)
        # the MVF at the period's end; the sample keeps the larger end (Python's max, a NaN kept first)
        self._state_loads()
        mvf_end = self._mvfs(alpha, "object")
        rows = np.arange(n)
        k = self.step_count
        self.samples[rows, k] = np.stack([t0, e0, alpha, fv_sample,
                                          np.where(mvf_end > mvf_start, mvf_end, mvf_start)], axis=1)
        problems = {}
        for i, env in enumerate(envs):  # the base's checks (ControlledEnv.step), per env
            cause = None
            if env._warning_number.tolist() != before[i]:
                cause = env._warning_problem(np.array(before[i])[env._DIVERGENCE_WARNINGS])
            if cause is None and not env._state_fine():
                cause = env._state_problem()
            if cause is not None:
                problems[i] = cause
        return problems

    def _batch_record(self, act, t):  # _scenario_record: the samples are taken in _batch_advance
        pass

    # ---- the hooks ----------------------------------------------------------------------
    def _batch_classical_command(self):
        """``_scenario_classical_command`` (planar): the measured angle, ``MVFShortestTimeController.
        command`` (the law's alpha while its leg runs, else the PD on the target) and the nominal MVF."""
        t = self.step_count * self.control_dt  # env.time
        q = self.qpos0.copy()  # _measure: the env's own draw where it has noise
        for i in np.flatnonzero(self.noise_std > 0):
            if i not in self.failed:  # ended by its divergence (scattered): no controller, no draw
                q[i] = self.envs[i]._measure()[0]
        c = self.law
        running = (c["t_start"] - 1e-9 <= t) & (t < c["end"] - 1e-9)
        tau = t - c["t_start"] + 1e-12  # PiecewiseAccelerationLaw.alpha(t, "right")
        law = np.where((tau < 0) | (tau >= c["duration"]), 0.0,
                       np.where(tau < c["t1"], c["alpha_a"], np.where(tau < c["t2"], 0.0, c["alpha_d"])))
        target = np.where(t >= c["end"] - 1e-9, c["theta_f"], c["theta_i"])
        alpha = np.where(running, law, c["kp"] * (target - q) - c["kd"] * self.qvel0)
        self.meas_q, self.meas_alpha = q, alpha
        self.meas_mvf = self._mvfs(alpha, "nominal", skip=self.failed)
        return np.stack([alpha, c["fv"]], axis=1)

    def _lost(self):
        return np.isfinite(self.lost_time)

    def _lost_this_step(self):
        time = self.step_count * self.control_dt
        return self._lost() & (self.lost_time > time - self.control_dt + 0.5 * self.dt)

    def _batch_reward_terms(self, act):
        dt = self.control_dt
        fv = np.clip(act[:, 1], 0.0, self.capacity)
        # the env squares a float: pow's rounding, not x * x's
        return {"goal": (-self.goal_weight * np.abs(self.theta_f - self.qpos0) / self.theta_f * dt, None),
                "vacuum": (-self.effort_weight * square_as_pow(fv / self.capacity) * dt, None),
                "loss": (np.where(self._lost_this_step(), -self.loss_penalty, 0.0), None)}

    def _batch_terminated(self):
        return self._lost()

    def _batch_obs_values(self):
        gap, _, _ = self._cup_offsets()
        cap, mvf, tf = self.capacity, self.meas_mvf, self.theta_f
        t = self.step_count * self.control_dt
        values = np.stack([self.meas_q / tf, self.qvel0, (tf - self.meas_q) / tf, t / self.duration,
                           np.clip(self.applied[:, 1], 0.0, cap), mvf, cap - mvf, self.slip,
                           np.maximum.reduce(gap, axis=1), np.count_nonzero(self.sealed, axis=1) / self.k,
                           self.classical[:, 0], self.classical[:, 1]], axis=1)
        return np.where(np.isnan(values), 0.0, values)  # an infeasible MVF is NaN

    def _batch_cost_terms(self, act):
        return {"dropped": self._lost_this_step().astype(float),
                "seal_lost": (self.n_sealed < self.k).astype(float)}

    def _batch_info(self):
        return {"lost": self._lost(), "slip": self.slip.copy(), "mvf": self.meas_mvf.copy()}
