"""PuuContact-v0 for N envs at once (``core.batched``): the native vector env's batches.

The array forms of ``PuuContactEnv``'s hooks and of the ``PuuRobot`` / ``CartesianImpedanceController``
functions they call, each the same arithmetic in the same order (the comments name the function).
Each env keeps its own MuJoCo model and data (the closed chain's weld equalities and the surface's
contacts make one combined model differ from N models): the batch steps each with ``mj_step``, all
in one call on its physics threads (``core.mjutil.PhysicsThreads``).

The linear algebra is one NumPy call for the N envs where that call is the env's own call per env:
``lstsq`` (the forward kinematics' 2 x 3 system) and ``inv`` (J_p^-1) are gufuncs that call LAPACK
once per matrix; the stacked ``matmul`` of (N, 3, 3) @ (N, 3, 1) and of the GL weights @ (N, n + 1, 3)
calls per matrix the BLAS gemv the env's single product calls, on the same shapes and layouts; and
``np.vecdot``'s loop is numpy's dot of two vectors, the env's ``a @ b`` of 3-vectors
(tests/envs/test_puu_batched.py holds each against the env's form).
The reference x_d(t), v_d(t) of every step of the episode is computed once per batch, element-wise
as ``GoReturnSetpoint.__call__`` computes it for one t.

The metrics samples (error, effort net of gravity compensation, platform, contact force) are kept as
one entry per batch step; ``_scatter`` hands env i the samples it has not seen yet (``metrics.add``
and the traces' ``append``, what the env's ``_scenario_record`` does), so an episode's end costs the
samples of that episode once, not once per scatter.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.linalg import _umath_linalg

from fo_envs.core.batched import BatchedScenario
from fo_envs.core.controlled_env import MJ_MAXVAL
from fo_envs.envs.puu.env import PuuMeasurement, PuuTruth


def reference_table(x0, dx, t_mov: float, t_stop: float, t) -> tuple[np.ndarray, np.ndarray]:
    """``GoReturnSetpoint(x0, [dx], t_mov, t_stop, alpha=0)(t)``'s position and velocity for each
    time of the array ``t``, element-wise in the same operations (shapes (len(t), 3))."""
    t = np.asarray(t, dtype=float)
    x0, dx = np.asarray(x0, dtype=float), np.asarray(dx, dtype=float)
    seg = t_mov + t_stop
    k = np.where(t > 0, np.floor(t / seg), 0.0)  # math.floor(t / seg) if t > 0 else 0
    tt = t - k * seg
    # trapezoidal_velocity_profile(1.0, t_mov, 0.0, tt): 0 before, the ramp, then 1
    s = np.where(tt < 0.0, 0.0, np.where(tt < t_mov, 1.0 * tt / t_mov, 1.0))
    v = np.where((tt < 0.0) | (tt >= t_mov), 0.0, 1.0 / t_mov)
    go = (k % 2 == 0)[:, None]
    x = np.where(go, x0 + s[:, None] * dx, x0 + (1.0 - s)[:, None] * dx)
    xdot = np.where(go, v[:, None] * dx, -v[:, None] * dx)
    done = (k >= 2)[:, None]  # after the return: x0 itself and zeros
    return np.where(done, x0, x), np.where(done, 0.0, xdot)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row i: ``a[i] @ b[i]`` of 3-vectors, the env's ``float(a @ b)``: ``np.vecdot``'s loop is numpy's
    dot of two vectors, the one ``@`` of two 1-D arrays calls."""
    return np.vecdot(a, b)


# the ufuncs' reductions themselves (the array methods add a Python call around them)
_any = np.logical_or.reduce


def _total(x):
    """The sum of every entry (a finite total has only finite entries: the cheap test, then the exact)."""
    return np.add.reduce(x, axis=None)


def _largest(x):
    return np.maximum.reduce(x, axis=None)


def _matvec(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Row i: ``m[i] @ v[i]`` (m (N, 3, 3) or one (3, 3)), the env's ``matrix @ vector`` (gemv per row)."""
    return np.matmul(m, v[:, :, None])[:, :, 0]


class PuuContactBatch(BatchedScenario):
    """N ``PuuContactEnv`` stepped together, bit for bit as each alone."""

    in_one_process = True  # its envs' models step on the batch's threads (measured: docs/benchmark.md)

    @classmethod
    def unsupported(cls, kw):
        """The base's (``action_delay``, ``metrics_every_substep``): every keyword of the env's own is
        covered (cases, comparisons, controllers, both error derivatives, principal rotations as full
        matrices, sensor noise from each env's generator, the contact surface's force per env, force
        limits, leg models, geometries, both tasks)."""
        return super().unsupported(kw)

    def __init__(self, envs):
        e0 = envs[0]
        n = len(envs)
        r0, c0 = e0.robot, e0.controller
        self.sub = e0.n_substeps
        # each env's model, data and the views of its arrays, bound once (each ``mj_data.<name>`` builds
        # a new array object)
        self.mj = [(e.mj_model, e.mj_data, e._warning_number, e._ctrl) for e in envs]
        self._physics = [(e.mj_model, e.mj_data, self.sub) for e in envs]
        self._qpos = [e.mj_data.qpos for e in envs]
        self._qvel = [e.mj_data.qvel for e in envs]
        self._site_xpos = [e.mj_data.site_xpos for e in envs]
        self.qadr, self.vadr, self.site = r0._qadr, r0._vadr, r0._site
        self.q_home, self.x_home, self.sign = r0.q_home, r0.x_home, r0._sign
        p = r0.params
        self.l2 = p.l**2  # PuuRobot._s and forward_kinematics: self.params.l**2
        m_l = 1e-3 if p.leg_model == "massless" else p.m_l  # gravity_compensation's two constants
        self.g_slider, self.g_platform = p.g * (p.m_s + m_l / 2), p.g * (p.m_mp + 1.5 * m_l)
        # forward_kinematics' constants: the sphere centres' xy (C_i - r u_i), the xy columns of
        # a = 2 (centres[1:] - centres[0]) and of a_0 x a_1, each entry as the env computes it
        self.c = c = r0._c
        a_xy = 2.0 * (c[1:] - c[0])
        (a00, a01), (a10, a11) = a_xy.tolist()
        self.a = np.empty((n, 2, 3))
        self.a[:, :, :2] = a_xy
        self.cross_1, self.cross_2 = np.array([a01, a10]), np.array([a11, a00])
        self.cross_z = np.full((n, 1), a00 * a11 - a01 * a10)
        self.cxy = c[:, 0] * c[:, 0] + c[:, 1] * c[:, 1]
        self.centre_0 = np.empty((n, 3))
        self.centre_0[:, :2] = c[0]
        self.rcond = np.finfo(float).eps * 3  # lstsq's rcond=None for a 2 x 3 system: eps * max(m, n)
        self.jac = np.ones((n, 3, 3))  # jacobian's third column
        self.surface = e0.surface is not None
        col = lambda name: np.array([getattr(e, name) for e in envs])  # noqa: E731
        self.neg_effort_weight, self.neg_peak_weight = -col("effort_weight"), -col("peak_weight")
        self.zeros = np.zeros(n)
        self.effort_scale = col("effort_scale")[:, None]
        self.force_peak_limit = col("force_peak_limit")[:, None]
        self.max_tracking_error, self.duration = col("max_tracking_error"), col("duration")
        self.noisy = bool(col("sensor_noise_std").any())
        self.commanded_displacement = col("commanded_displacement")
        self.case = np.array([e.case for e in envs], dtype=object)
        # the controller (CartesianImpedanceController.wrench)
        self.backward = c0.error_derivative == "backward"
        self.full = c0.full_matrices
        self.ctrl_dt = c0.dt
        self.k, self.d, self.hd = (np.array([getattr(e.controller, name) for e in envs])
                                   for name in ("k", "d", "hd"))
        self.w = c0._half._w
        self.hist = np.zeros((n, len(self.w), 3))
        # the reference of every step of each env's episode (its x_d(t), v_d(t) at t = k control_dt)
        steps = np.arange(int(max(e.n_steps for e in envs)) + 1) * e0.control_dt
        self.ref_table = np.zeros((n, len(steps), 6))  # x_d, v_d
        for i, e in enumerate(envs):
            ref = e.reference
            if len(ref.displacements) != 1 or ref.alpha != 0.0:  # the env builds no other (a guard)
                raise ValueError("the batched 3-PUU takes the env's one go-return move at constant velocity")
            x_d, v_d = reference_table(ref.x0, ref.displacements[0], ref.t_mov, ref.t_stop, steps)
            self.ref_table[i, :, :3], self.ref_table[i, :, 3:] = x_d, v_d
        self.rows = np.arange(n)
        # the latest sample's measurement and truth (PuuMeasurement, PuuTruth), one row per env
        z = lambda: np.zeros((n, 3))  # noqa: E731
        self.x, self.xdot, self.e, self.de, self.tau_g, self.x_d, self.v_d = (z() for _ in range(7))
        self.m_t, self.truth_t = np.zeros(n), np.zeros(n)
        self.error, self.platform, self.contact_force = z(), z(), z()
        self.limit_exceeded = np.zeros(n, dtype=bool)
        self.e_prev, self.half = z(), z()
        self.inputs_fine = np.ones(n, dtype=bool)  # qfrc_applied, xfrc_applied within MuJoCo's bound
        self.inputs_ok = True  # all of them
        #: one entry per batch step: (t, error, effort net of tau_g, platform, contact force), (N,)/(N, 3)
        self.log: list[tuple] = []
        self.synced = np.zeros(n, dtype=np.int64)  # env i's metrics hold the log's entries before this
        self._columns_key, self._columns = None, []  # _log_columns's, for the key (start, end)
        super().__init__(envs)

    # ---- state ------------------------------------------------------------------------
    def _gather(self, i):
        env = self.envs[i]
        c, m, s = env.controller, env.measurement, env.truth
        self.hist[i] = c._half._hist
        self.e_prev[i], self.half[i] = c._e_prev, c.last_half_derivative
        self.x[i], self.xdot[i], self.e[i], self.de[i], self.tau_g[i] = m.x, m.xdot, m.e, m.de, m.tau_g
        self.x_d[i], self.v_d[i], self.m_t[i] = m.x_d, m.v_d, m.t
        self.truth_t[i], self.error[i], self.platform[i] = s.t, s.error, s.platform
        self.contact_force[i], self.limit_exceeded[i] = s.contact_force, s.limit_exceeded
        d = env.mj_data
        self.inputs_fine[i] = bool((np.abs(d.qfrc_applied) <= MJ_MAXVAL).all()
                                   and (np.abs(d.xfrc_applied) <= MJ_MAXVAL).all())
        self.inputs_ok = bool(self.inputs_fine.all())
        self.synced[i] = len(self.log)  # the env holds its samples so far (the batch scattered them)

    def _scatter(self, i):
        env = self.envs[i]
        c = env.controller
        c._half._hist[:] = self.hist[i]
        c._e_prev, c.last_half_derivative = self.e_prev[i].copy(), self.half[i].copy()
        row = lambda a: a[i].copy()  # noqa: E731
        env.measurement = PuuMeasurement(x=row(self.x), xdot=row(self.xdot), e=row(self.e), de=row(self.de),
                                         tau_g=row(self.tau_g), t=float(self.m_t[i]), x_d=row(self.x_d),
                                         v_d=row(self.v_d))
        env.truth = PuuTruth(t=float(self.truth_t[i]), error=row(self.error), platform=row(self.platform),
                             contact_force=row(self.contact_force),
                             limit_exceeded=bool(self.limit_exceeded[i]))
        start = int(self.synced[i])
        if start < len(self.log):  # _scenario_record's samples since the env last held them
            t, error, effort, platform, force = self._log_columns(start)
            env.metrics.extend(t[:, i], error[:, i], effort[:, i])
            env.platform_trace.extend(platform[:, i].copy())  # each row its own sample
            env.contact_force_trace.extend(force[:, i].copy())
        self.synced[i] = len(self.log)

    def _log_columns(self, start: int) -> list[np.ndarray]:
        """The log's entries from ``start`` on, each field stacked over them: t (k, N), then (k, N, 3)
        each; made once for every env that scatters them (an episode's end scatters all N)."""
        key = (start, len(self.log))
        if self._columns_key != key:
            self._columns = [np.array(column) for column in zip(*self.log[start:], strict=True)]
            self._columns_key = key
        return self._columns

    # ---- the hooks ----------------------------------------------------------------------
    def _batch_record(self, act, t):
        # _scenario_record at t_k: the truth of the latest sample, the effort net of its tau_g
        self.log.append((t, self.error, act - self.tau_g, self.platform, self.contact_force))

    def _batch_advance(self, act):
        """The base's ``_advance_physics`` and divergence checks of each env (``ControlledEnv.step``):
        MuJoCo's warnings, then ``_state_problem``'s tests, on the stacked state."""
        self._batch_record(act, self.step_count * self.control_dt)
        problems = {}
        befores = []
        for (_, _, warn, ctrl), u in zip(self.mj, act, strict=True):
            befores.append(warn.tolist())
            ctrl[:] = u
        self.physics.step(self._physics)  # each env's own mj_step, on the batch's threads
        for i, ((_, _, warn, _), before) in enumerate(zip(self.mj, befores, strict=True)):
            if warn.tolist() != before:
                cause = self.envs[i]._warning_problem(np.array(before)[self.envs[i]._DIVERGENCE_WARNINGS])
                if cause is not None:
                    problems[i] = cause
        self._q_all, self._v_all = q_all, v_all = np.array(self._qpos), np.array(self._qvel)
        # _state_problem's tests: a finite sum has only finite entries (else row by row, exactly), and
        # the inputs within MuJoCo's bound (ctrl is the command; the applied forces were checked when
        # gathered: MuJoCo does not change them)
        if not (math.isfinite(_total(q_all) + _total(v_all)) and _largest(np.abs(act)) <= MJ_MAXVAL
                and self.inputs_ok):
            fine = (np.isfinite(q_all).all(axis=1) & np.isfinite(v_all).all(axis=1)
                    & (np.abs(act) <= MJ_MAXVAL).all(axis=1) & self.inputs_fine)
            for i in np.flatnonzero(~fine).tolist():
                if i not in problems:
                    cause = self.envs[i]._state_problem()
                    if cause is not None:
                        problems[i] = cause
        return problems

    def _batch_classical_command(self):
        """``_scenario_classical_command`` of every env, then ``CartesianImpedanceController.command``."""
        q_all, v_all = self._q_all, self._v_all
        if self.failed:  # their steps end diverged (their state comes back from the env): benign rows
            bad = list(self.failed)
            q_all, v_all = q_all.copy(), v_all.copy()
            q_all[bad], v_all[bad] = 0.0, 0.0
        q = q_all[:, self.qadr] + self.q_home  # slider_positions
        qdot = v_all[:, self.vadr]  # slider_velocities
        if self.noisy:  # the encoders' reading, from each env's generator
            for i, env in enumerate(self.envs):
                if env.sensor_noise_std > 0 and i not in self.failed:  # the single env draws none then
                    q[i] = q[i] + env.np_random.normal(0.0, env.sensor_noise_std, 3)
        x = self._forward_kinematics(q)
        # jacobian(x): _s(x) (h2 = (x[:2] - c)^2 summed), then (x[:2] - c) / s, the third column 1
        dxy = x[:, None, :2] - self.c
        h2 = np.add.reduce(dxy * dxy, axis=2)
        if not _largest(h2) < self.l2:  # out of reach (or NaN): the env's own outcome
            self._per_env(q)
        s = np.sqrt(self.l2 - h2)
        if self.sign < 0:  # self._sign * sqrt(...): the sign times it is exact
            s = -s
        jac = self.jac
        jac[:, :, :2] = dxy / s[:, :, None]
        jac_inv = _umath_linalg.inv(jac, signature="d->d")  # np.linalg.inv's gufunc, per matrix
        t = self.step_count * self.control_dt
        ref = self.ref_table[self.rows, self.step_count]  # _reference_at(t): x_d, v_d
        x_d, v_d = ref[:, :3], ref[:, 3:]
        xdot = _matvec(jac_inv, qdot)
        e, de = x_d - x, v_d - xdot
        tau_g = self.g_slider + self.g_platform * jac_inv[:, 2, :]  # gravity_compensation: J_p^-T[:, 2]
        self.x, self.xdot, self.e, self.de, self.tau_g, self.x_d, self.v_d, self.m_t = (
            x, xdot, e, de, tau_g, x_d, v_d, t)
        # PuuTruth: MuJoCo's platform, the true error, the contact force
        self.platform = platform = np.array(self._site_xpos)[:, self.site]
        self.error = error = x_d - platform
        self.truth_t = t
        if self.surface:
            self.contact_force = np.array([env.robot.contact_force() for env in self.envs])
        self.limit_exceeded = np.maximum.reduce(np.abs(error), axis=1) > self.max_tracking_error
        # CartesianImpedanceController.wrench, then J^T F + tau_g
        e_dot = (e - self.e_prev) / self.ctrl_dt if self.backward else de
        self.e_prev = e
        hist = self.hist
        hist[:, 1:] = hist[:, :-1]
        hist[:, 0] = e
        self.half = half = np.matmul(self.w, hist)  # FractionalDerivative.update: w @ hist per env
        if self.full:
            f = _matvec(self.k, e) + _matvec(self.d, e_dot) + _matvec(self.hd, half)
        else:
            f = self.k * e + self.d * e_dot + self.hd * half
        command = _matvec(jac_inv.transpose(0, 2, 1), f) + tau_g
        if not math.isfinite(_total(command)):  # a singular J_p (inv's NaN), an overflow: row by row
            self._per_env(q)
        return command

    def _per_env(self, q):
        """The env's own kinematics on each row: raise what the single env raises (a pose out of reach,
        LAPACK's errors), else nothing (the batch's values are the env's)."""
        for i, env in enumerate(self.envs):
            if i not in self.failed:
                x_i = env.robot.forward_kinematics(q[i])
                np.linalg.inv(env.robot.jacobian(x_i))

    def _forward_kinematics(self, q):
        """``PuuRobot.forward_kinematics`` of each row of q: the intersection of three spheres. The
        sphere centres' xy are constants: the entries of a, b and a_0 x a_1 that depend on them alone
        are computed once (``__init__``), by the same operations."""
        a2 = 2.0 * (q[:, 1:] - q[:, :1])  # a[:, 2] = 2 (q_i - q_0)
        self.a[:, :, 2] = a2
        r = self.cxy + q * q  # (centres ** 2).sum(axis=1): (x^2 + y^2) + q^2
        b = r[:, 1:] - r[:, :1]
        # np.linalg.lstsq(a, b, rcond=None) per env: its gufunc, with its rcond (eps * max(m, n))
        x0 = _umath_linalg.lstsq(self.a, b[:, :, None], self.rcond, signature="ddd->ddid")[0][:, :, 0]
        # a_0 x a_1: (a01 a12 - a02 a11, a02 a10 - a00 a12, a00 a11 - a01 a10), the last a constant
        n = np.concatenate((a2[:, ::-1] * self.cross_1 - a2 * self.cross_2, self.cross_z), axis=1)
        n = n / np.sqrt(_dot(n, n))[:, None]
        centre_0 = self.centre_0
        centre_0[:, 2] = q[:, 0]
        w = x0 - centre_0
        bq = _dot(2.0 * n, w)
        cq = _dot(w, w) - self.l2
        disc = bq * bq - 4.0 * cq
        if not np.minimum.reduce(disc, axis=None) >= 0:  # cannot be assembled (or NaN): the env's own outcome
            self._per_env(q)
        root = np.sqrt(disc)
        minus_b = -bq
        up, down = (minus_b + root) / 2.0, (minus_b - root) / 2.0  # high: x0 + up n, low: x0 + down n
        x0z, nz = x0[:, 2], n[:, 2]
        high_z, low_z = x0z + up * nz, x0z + down * nz
        # low if sign * low_z > sign * high_z (the sign is +-1: the product is exact)
        take_low = low_z > high_z if self.sign > 0 else low_z < high_z
        return x0 + np.where(take_low, down, up)[:, None] * n

    def _batch_reward_terms(self, act):
        # _scenario_reward_terms: x_imp - x with x_imp = x_d + K^-1 (F_applied + F_contact)
        dev = self.error + self.commanded_displacement
        fc = self.contact_force
        if self.surface and fc.any():
            extra = np.zeros((self.n, 3))  # 0.0 where no contact: the env adds 0.0 then
            for i in np.flatnonzero(fc.any(axis=1)).tolist():
                extra[i] = self.envs[i].compliance_matrix @ fc[i]
            dev = dev + extra
        # else the env adds 0.0 (a -0.0 becomes 0.0): dev @ dev has the same bits without it
        self.net_force = net_force = act - self.tau_g
        net = net_force / self.effort_scale
        over = np.maximum(0.0, np.abs(net_force) - self.force_peak_limit) / self.effort_scale
        dt = self.control_dt
        # -a / b * dt: the negation is exact, so (-a) / b == a / -b; -w * a * dt with -w an array
        out = {"impedance": (_dot(dev, dev) / -1e-6 * dt, None),
               "effort": (self.neg_effort_weight * _dot(net, net) * dt, None),
               "force_peak": (self.neg_peak_weight * np.add.reduce(over, axis=1) * dt, None)}
        if _any(self.limit_exceeded):
            out["safety"] = (np.full(self.n, -100.0), self.limit_exceeded)
        return out

    def _batch_terminated(self):
        return self.limit_exceeded

    def _batch_obs_values(self):
        # _scenario_obs_values: the vectors in _OBS_VECTOR_NAMES' order, then the phase
        return np.concatenate((self.e, self.de, self.half, self.x - self.x_home, self.xdot,
                               self.classical - self.tau_g, self.v_d,
                               (self.m_t / self.duration)[:, None]), axis=1)

    def _batch_cost_terms(self, act):
        # _scenario_cost_terms (the net force is the reward's: the same command and tau_g)
        over = np.maximum.reduce(np.abs(self.net_force), axis=1) > self.force_peak_limit[:, 0]
        saturated = (self.zeros if self.limit is None
                     else (np.abs(act) >= self.limit).any(axis=1).astype(float))
        return {"tracking_limit": self.limit_exceeded.astype(float), "force_peak": over.astype(float),
                "saturation": saturated}

    def _batch_info(self):
        info = {"case": self.case.copy()}
        if self.surface:
            info["contact_force"] = self.contact_force.copy()
        return info
