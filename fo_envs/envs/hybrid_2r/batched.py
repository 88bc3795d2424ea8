"""HybridForce2R-v0 for N envs at once (``core.batched``): the native vector env's batches.

Each env keeps its own MuJoCo model and data (the tip-plate contact: a model of N arms would not
step each arm as its own model does). Half of a step is MuJoCo's 20 physics steps; the rest, in the
single env, is Python's cost of calls, small arrays and dicts around some 150 float operations: the
measurement, the reference, the two loops' filters, the command, J_c (eq. 4), the gravity
compensation and ``solve_2x2``, the reward terms and the observation. In a batch of 8 (16 envs on
2 cores) a numpy call costs about 1 us whatever its length and a float operation 0.04 us, so this
class does that arithmetic in floats, env by env, in one loop after the physics (which steps every
env's own model in one call on the batch's physics threads, ``core.mjutil.PhysicsThreads``; the base's
checks kept), with no call, array or dict per env: the same operations in
the same order as the env's hooks (the comments name them), so the same bits. Its results leave the
loop as one array of rows (the applied command and the torques, the classical command, the reward
terms and their sum, the cost terms and theirs, the contact force, the raw observation).

For the same reason ``step`` overrides the base's for the usual step (every env ready, finite
actions, no episode's last step): the action's command, the torques, the reward's sum and the cost
are made per env in that loop, not by some 25 numpy calls on arrays of N; the observation's scaling,
the finite checks and the infos (``_fast_infos``) stay the base's. Every other step is the base's
``step`` (through the ``_batch_*`` hooks, which give the same rows), and a step in which an env went
wrong its ``_finish_each``.

The env objects' state the step changes (the filters' memory, the measurement, the errors, the
metrics samples) is kept in floats per env (``_Env``) and copied back by ``_scatter``. An idle filter
channel (the position loop's x_c, the force loop's y_c, whose input is always +0.0) is skipped while
its memory is all +0.0: its output is then +0.0 and its memory stays +0.0 (every product is +-0.0,
and 0.0 + +-0.0 is +0.0), which is what computing it would give, bit for bit.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from fo_envs.controllers.hybrid_force_position import FractionalLaw, PDLaw, PILaw, _dot
from fo_envs.core.batched import BatchedScenario
from fo_envs.core.floats import clip
from fo_envs.envs.hybrid_2r.env import Measurement, solve_2x2

#: the columns of a step's result row (``_advance``): the applied command, the torques, the classical
#: command, the reward terms, the cost terms, the cost, the reward, F_c, then the raw observation
_APPLIED, _TAU, _CLASSICAL, _TERMS, _COSTS, _COST, _REWARD, _FC, _OBS = (
    slice(0, 2), slice(2, 4), slice(4, 6), 6, 10, 12, 13, 14, 15)
_TERM_NAMES = ("tracking", "effort", "contact", "force_peak")  # _scenario_reward_terms' order
_COST_NAMES = ("contact_lost", "force_limit")  # _scenario_cost_terms' order


def _zeros_plus(values) -> bool:
    """Whether every value is +0.0 (not -0.0): an idle filter channel that can be skipped."""
    return all(v == 0.0 and math.copysign(1.0, v) > 0 for v in values)


class _Env:
    """One env's constants and the state its steps change, as floats (the env's attributes)."""

    __slots__ = (
        # constants (tuples, unpacked at once): the arm and the surface frame, the reference, the
        # reward's factors, the operating point, the controller
        "kin", "ref", "rew", "op", "noise", "iq", "iv", "im", "yc_op", "sel", "com", "num", "den", "pd", "pi",
        # state: filter memory ([x_c, y_c] channels of the position law, then of the force law),
        # the loops' last outputs, the measurement, the errors, the reference and J_c at t_k
        "fx", "fy", "idle_p", "idle_f", "pd_prev", "pd_first", "pi_int", "pos_out", "force_out",
        "q1", "q2", "qd1", "qd2", "xc", "yc", "fc", "yc_true", "e_y", "e_f", "de_y", "de_f", "y_d", "f_d",
        "jac", "row", "rec", "prior", "cl", "scale", "mj",
    )


class HybridForce2RBatch(BatchedScenario):
    """N ``HybridForce2REnv`` stepped together, bit for bit as each alone."""

    in_one_process = True  # its envs' models step on the batch's threads (measured: docs/benchmark.md)

    @classmethod
    def unsupported(cls, kw):
        # every keyword of the scenario is covered (both controllers, the three joint models, both
        # pulses, both tasks, noise, any geometry); the base's action_delay is not
        return super().unsupported(kw)

    def __init__(self, envs):
        self.st = [self._constants(e) for e in envs]
        self._physics = [(e.mj_model, e.mj_data, e.n_substeps) for e in envs]
        self.fo = type(envs[0].controller.position_law) is FractionalLaw
        for e in envs:
            c = e.controller
            kinds = type(c.position_law), type(c.force_law)
            if kinds != ((FractionalLaw, FractionalLaw) if self.fo else (PDLaw, PILaw)):
                raise RuntimeError(f"the envs of a batch must have one kind of hybrid controller: {kinds}")
        self.result = None  # the step's rows (N, 15 + 19), from _advance
        self.usual_left: int | None = None  # the usual steps ahead (``step``; None: to be counted)
        super().__init__(envs)

    @staticmethod
    def _constants(env) -> _Env:
        s = _Env()
        p, arm, c = env.arm.params, env.arm, env.controller
        # gravity(): p.g * ((p.m1 + p.m2) * p.r1 * c1 + p.m2 * p.r2 * c12): the constant products first;
        # constrained_jacobian's -r1, -r2; the surface frame (n_x, n_y, t_x, t_y)
        s.kin = (p.r1, p.r2, -p.r1, -p.r2, *arm._frame, float(env.surface.theta), p.g, (p.m1 + p.m2) * p.r1,
                 p.m2 * p.r2)
        s.noise = float(env.sensor_noise_std)
        # the MuJoCo model and data, and the env's views of its data (bound once: ControlledEnv's
        # _bind_data_views) that the physics loop reads
        _, qfrc, xfrc = env._input_views
        s.mj = (env.mj_model, env.mj_data, env.n_substeps, env._warning_number, env._ctrl, *env._state_views,
                qfrc, xfrc)
        s.iq = arm._q_index
        s.iv = tuple(int(j) for j in arm._v)
        s.im = s.iq if env.joint_model == "ideal" else tuple(int(j) for j in arm._qm)
        (q1_op, q2_op), (xc_op, s.yc_op) = env.q_op.tolist(), env.xc_op.tolist()
        preload, amp = env.surface.preload, env.pulse_amplitude
        # reference(): the pulse's amplitude on y_cd or on F_cd (the other 0.0); pulse_on's sum
        s.ref = (env.pulse_start, env.pulse_start + env.pulse_length, s.yc_op, preload,
                 amp if env.pulse == "position" else 0.0, amp if env.pulse == "force" else 0.0)
        # the reward's factors as the env groups them: -w * (.) * dt, -c * dt, -f * (.) * dt
        s.rew = (env.position_scale, env.force_scale, env.effort_scale, -env.effort_weight,
                 -env.contact_penalty * env.control_dt, -env.force_penalty, env.force_limit)
        s.op = (xc_op, s.yc_op, q1_op, q2_op, preload, env.duration)
        s.sel, s.com = tuple(c._s[0] + c._s[1]), tuple(c._c[0] + c._c[1])  # S, I - S by rows
        if type(c.position_law) is FractionalLaw:
            s.num = (tuple(c.position_law._f._num), tuple(c.force_law._f._num))
            s.den = (tuple(c.position_law._f._den), tuple(c.force_law._f._den))
        else:
            s.pd = (c.position_law.kp, c.position_law.kd, c.position_law.dt)
            s.pi = (c.force_law.kp, c.force_law.ki, c.force_law.dt)
        return s

    # ---- state ------------------------------------------------------------------------
    def gather(self, i):
        super().gather(i)
        self.usual_left = None  # its step count, or its being ready, may have changed

    def _gather(self, i):
        env, s = self.envs[i], self.st[i]
        c = env.controller
        if self.fo:
            p, f = c.position_law._f, c.force_law._f
            s.fx = [list(p._x[0]), list(p._x[1]), list(f._x[0]), list(f._x[1])]
            s.fy = [list(p._y[0]), list(p._y[1]), list(f._y[0]), list(f._y[1])]
            s.idle_p = _zeros_plus(s.fx[0] + s.fy[0])
            s.idle_f = _zeros_plus(s.fx[3] + s.fy[3])
        else:
            s.pd_prev, s.pd_first = list(c.position_law._prev), c.position_law._first
            s.pi_int = list(c.force_law._int)
        s.pos_out, s.force_out = tuple(c.last_position_output.tolist()), tuple(c.last_force_output.tolist())
        m = env.measurement
        (s.q1, s.q2), (s.qd1, s.qd2) = m.joint_angles.tolist(), m.joint_velocities.tolist()
        (s.xc, s.yc), s.fc = m.constrained_position.tolist(), m.contact_force
        s.yc_true = env.arm.constrained_coordinates(*env.arm.joint_angle_values())[1]
        (s.e_y, s.e_f), (s.de_y, s.de_f) = env.measured_error.tolist(), env.error_rate.tolist()
        s.y_d, s.f_d = env.reference(env.time)
        s.jac = tuple(env._command_jacobian().ravel().tolist())
        # the row of a step that went wrong: its values are never used (the env's own _step_tail
        # ends that step from the env's state)
        s.row = (0.0,) * (_OBS - 4 + len(env.obs_names))
        s.cl, s.scale = tuple(self.classical[i].tolist()), tuple(self.scale[i].tolist())
        t, e, u = env.metrics.arrays()
        s.prior = (t, e, u, list(env.samples))
        s.rec = []  # (e_y, e_f, tau_1, tau_2, y_c - y_op, F_c) of each metrics sample from here on

    def _scatter(self, i):
        env, s = self.envs[i], self.st[i]
        c = env.controller
        if self.fo:
            p, f = c.position_law._f, c.force_law._f
            p._x, f._x = [list(s.fx[0]), list(s.fx[1])], [list(s.fx[2]), list(s.fx[3])]
            p._y, f._y = [list(s.fy[0]), list(s.fy[1])], [list(s.fy[2]), list(s.fy[3])]
        else:
            c.position_law._prev, c.position_law._first = list(s.pd_prev), s.pd_first
            c.force_law._int = list(s.pi_int)
        c.last_position_output, c.last_force_output = np.array(s.pos_out), np.array(s.force_out)
        env.measurement = Measurement(np.array([s.q1, s.q2]), np.array([s.qd1, s.qd2]),
                                      np.array([s.xc, s.yc]), s.fc)
        env.measured_error, env.error_rate = np.array([s.e_y, s.e_f]), np.array([s.de_y, s.de_f])
        # _scenario_record's samples: EpisodeMetrics.add's rows and the env's samples list
        t0, e0, u0, samples = s.prior
        k = len(t0) + len(s.rec)
        t = np.arange(k) * self.control_dt  # self.time at each sample: the step count times dt
        rec = np.array(s.rec).reshape(-1, 6)
        env.metrics.load(t, np.concatenate([e0, rec[:, 0:2]]), np.concatenate([u0, rec[:, 2:4]]))
        env.samples = samples + list(zip(t[len(t0):].tolist(), *rec[:, 4:6].T.tolist(), strict=True))

    # ---- one step ------------------------------------------------------------------------
    def step(self, actions):
        """The base's ``step`` for a step in which no env can be truncated (not the episode's last
        step) and the actions are finite, with what the base does on arrays of N done per env in the
        loop (``_advance``), in floats: the command from the action (``command_from_action``: the
        clip, the scale, the classical command added), the torques, the reward's sum (Python's, from
        0) and the cost. Any other step, and a step in which an env went wrong (a divergence, a
        non-finite result), is the base's: ``BatchedScenario.step`` itself, or its ``_finish_each``."""
        a = np.asarray(actions, dtype=float)
        n = self.n
        if self.usual_left is None:  # how many usual steps are ahead: until the first env's last step
            self.usual_left = (int((self.n_steps - self.step_count).min()) - 1
                               if self.ready.all() and self.limit is None else 0)
        if (self.usual_left <= 0 or a.shape != self.classical.shape
                or not math.isfinite(sum(a.ravel().tolist()))):  # a NaN or an inf: the base raises
            self.usual_left = None
            return super().step(actions)
        rows = zip(self.st, a.tolist(), strict=True)
        if self.residual:  # c + s clip(a): the env's own floats (core.floats.clip is np.clip's bits)
            us = [(s.cl[0] + s.scale[0] * clip(x1, 1.0), s.cl[1] + s.scale[1] * clip(x2, 1.0))
                  for s, (x1, x2) in rows]
        else:
            us = [(s.scale[0] * clip(x1, 1.0), s.scale[1] * clip(x2, 1.0)) for s, (x1, x2) in rows]
        problems = self._advance(us, self._torques(us))
        r = self.result
        self.applied = r[:, _APPLIED].copy()
        act = r[:, _TAU].copy()
        self.step_count += 1
        for i in problems:  # the env's state as it was when its step went wrong
            self.scatter(i)
        self.classical = r[:, _CLASSICAL].copy()
        terms = self._batch_reward_terms(act)
        obs = (r[:, _OBS:] / self.obs_scale).astype(np.float32)
        reward = r[:, _REWARD].copy()
        if problems or not (math.isfinite(r.sum()) and math.isfinite(obs.sum(dtype=float))):
            sane = (np.isfinite(reward) & np.isfinite(obs).all(axis=1)
                    & np.isfinite(self.classical).all(axis=1))
            self.usual_left = None
            return self._finish_each(act, problems, terms, reward, np.zeros(n, dtype=bool), obs, sane)
        self.usual_left -= 1
        return obs, reward, np.zeros(n, dtype=bool), np.zeros(n, dtype=bool), self._fast_infos(act, terms)

    def _torques(self, us: list) -> list:
        """``_actuator_command`` of each env: tau = J_c(q_k)^T f, term by term."""
        return [(j11 * f1 + j21 * f2, j12 * f1 + j22 * f2)
                for (j11, j12, j21, j22), (f1, f2) in zip((s.jac for s in self.st), us, strict=True)]

    # ---- the hooks (the base's step: the last step of an episode, unusual actions) ---------
    def _batch_actuator_command(self, u):
        self._us = u.tolist()
        self._taus = self._torques(self._us)
        return np.array(self._taus)

    def _batch_advance(self, act):
        return self._advance(self._us, self._taus)

    def _advance(self, us: list, taus: list) -> dict[int, str]:
        """The base's ``_batch_advance`` (its checks: MuJoCo's warnings, then ``_state_fine`` /
        ``_state_problem``), then, for each env whose step went well, the rest of its step in floats
        (``_env_step``); ``self.result`` gets the rows. The metrics sample at t_k is
        ``_scenario_record``'s, before the physics."""
        problems = {}
        rows = []
        isfinite, dot = math.isfinite, mujoco.mju_dot
        limit = self.envs[0]._SQUARES_WITHIN_MAXVAL
        dt = self.control_dt
        befores = []
        for s, a in zip(self.st, taus, strict=True):
            _, _, _, warnings, ctrl, *_ = s.mj
            # _scenario_record(u, t_k): the reference and the state the last measurement saw
            s.rec.append((s.y_d - s.yc_true, s.f_d - s.fc, a[0], a[1], s.yc_true - s.yc_op, s.fc))
            befores.append(warnings.tolist())
            ctrl[0], ctrl[1] = a  # two scalar stores: a third of a slice store's cost
        self.physics.step(self._physics)  # each env's own mj_step, on the batch's threads
        steps = self.step_count.tolist()
        for i, (env, s, u, a, k, before) in enumerate(zip(self.envs, self.st, us, taus, steps, befores,
                                                          strict=True)):
            _, _, _, warnings, _, qpos, qvel, f_, x_ = s.mj
            a1, a2 = a
            cause = None
            if warnings.tolist() != before:
                cause = env._warning_problem(np.array(before)[env._DIVERGENCE_WARNINGS])
            qp, qv = qpos.tolist(), qvel.tolist()
            if cause is None:  # _state_fine, on the lists read here (else _state_problem decides); the
                # control's squares from its floats (the bound's margin is far wider than any rounding)
                squares = a1 * a1 + a2 * a2 + dot(f_, f_) + dot(x_, x_)
                if not (isfinite(sum(qp) + sum(qv)) and squares <= limit):
                    cause = env._state_problem()
            if cause is None:
                s.row = self._env_step(env, s, qp, qv, a, (k + 1) * dt)
            else:
                problems[i] = cause
            rows.append((*u, *a, *s.row))
        self.result = np.array(rows)
        return problems

    def _env_step(self, env, s: _Env, qp: list, qv: list, tau: list, t: float) -> tuple:
        """One env's step after the physics, in floats: ``_scenario_classical_command`` (with
        ``_measure``, ``reference``, ``HybridController.command``, ``_command_jacobian``, ``gravity``,
        ``solve_2x2``), ``_scenario_reward_terms``, ``_scenario_cost_terms``, the contact force of
        ``_scenario_info`` and ``_scenario_obs_values``, at ``t`` (the time after the step)."""
        cos, sin = math.cos, math.sin
        dt = self.control_dt
        r1, r2, neg_r1, neg_r2, nx, ny, tx, ty, theta, g, g_a, g_b = s.kin
        i1, i2 = s.iq
        l1, l2 = qp[i1], qp[i2]
        if s.noise > 0:  # _measure: q + noise (numpy's 2-vector sum, the same as per entry)
            q1, q2 = (env.arm.joint_angles() + env.np_random.normal(0.0, s.noise, 2)).tolist()
        else:
            q1, q2 = l1, l2
        v1, v2 = s.iv
        qd1, qd2 = qv[v1], qv[v2]
        arm = env.arm  # Hybrid2RArm.contact_force: the sum of the contacts' normal forces, from 0.0
        d, res, force = arm.data, arm._contact_result, mujoco.mj_contactForce
        f = 0.0
        for j in range(d.ncon):
            force(arm.model, d, j, res)
            f += res[0]
        fc = float(f)
        # constrained_position: tip_xy, then n_x x + n_y y, t_x x + t_y y
        q12 = q1 + q2
        c1, c12 = cos(q1), cos(q12)
        x, y = r1 * c1 + r2 * c12, r1 * sin(q1) + r2 * sin(q12)
        xc, yc = nx * x + ny * y, tx * x + ty * y
        yc_true = yc if s.noise <= 0 else env.arm.constrained_coordinates(l1, l2)[1]
        # reference(t): pulse_on, then y_op + dy, the preload + df
        start, end, yc_op, preload, amp_y, amp_f = s.ref
        on = start <= t + 1e-12 < end
        y_d = yc_op + (amp_y if on else 0.0)
        f_d = preload + (amp_f if on else 0.0)
        e_y, e_f = y_d - yc, f_d - fc
        de_y, de_f = (e_y - s.e_y) / dt, (e_f - s.e_f) / dt
        # HybridController.command([0, e_y], [e_f, 0], [F_cd, 0])
        if self.fo:
            fx, fy = s.fx, s.fy
            (np_, nf), (dp, df) = s.num, s.den
            up1 = 0.0 if s.idle_p else _filter(fx, fy, 0, 0.0, np_, dp)
            up2 = _filter(fx, fy, 1, e_y, np_, dp)
            uf1 = _filter(fx, fy, 2, e_f, nf, df)
            uf2 = 0.0 if s.idle_f else _filter(fx, fy, 3, 0.0, nf, df)
        else:  # PDLaw.update_values([0, e_y]) and PILaw.update_values([e_f, 0])
            kp, kd, pdt = s.pd
            if s.pd_first:
                d1 = d2 = 0.0
            else:
                d1, d2 = (0.0 - s.pd_prev[0]) / pdt, (e_y - s.pd_prev[1]) / pdt
            s.pd_first, s.pd_prev = False, [0.0, e_y]
            up1, up2 = kp * 0.0 + kd * d1, kp * e_y + kd * d2
            kp, ki, idt = s.pi
            n1, n2 = s.pi_int[0] + e_f * idt, s.pi_int[1] + 0.0 * idt
            s.pi_int = [n1, n2]
            uf1, uf2 = kp * e_f + ki * n1, kp * 0.0 + ki * n2
        s11, s12, s21, s22 = s.sel
        c11, c12_, c21, c22 = s.com
        p1, p2 = 0.0 + (s11 * up1 + s12 * up2), 0.0 + (s21 * up1 + s22 * up2)
        s.pos_out = (p1, p2)
        s.force_out = (0.0 + (c11 * uf1 + c12_ * uf2), 0.0 + (c21 * uf1 + c22 * uf2))
        g1, g2 = f_d + uf1, 0.0 + uf2
        f1, f2 = p1 + (0.0 + (c11 * g1 + c12_ * g2)), p2 + (0.0 + (c21 * g1 + c22 * g2))
        # _command_jacobian: constrained_jacobian(q, r1, r2, theta) at the measured q
        a1 = theta - q1
        a12 = a1 - q2
        ca1, ca12, sa1, sa12 = cos(a1), cos(a12), sin(a1), sin(a12)
        j11, j12, j21, j22 = neg_r1 * ca1 - r2 * ca12, neg_r2 * ca12, r1 * sa1 + r2 * sa12, r2 * sa12
        s.jac = (j11, j12, j21, j22)
        # gravity(params, q) at the measured q, then f + J_c^-T G
        x1, x2 = solve_2x2(j11, j21, j12, j22, g * (g_a * c1 + g_b * c12), g * (g_b * c12))
        u1c, u2c = f1 + x1, f2 + x2
        # _scenario_reward_terms(tau): the true y_c (no noise), F_c, the reference at t
        position_scale, force_scale, effort_scale, neg_weight, contact_rate, neg_penalty, limit = s.rew
        u1, u2 = tau[0] / effort_scale, tau[1] / effort_scale
        tracking = -(((y_d - yc_true) / position_scale) ** 2 + ((f_d - fc) / force_scale) ** 2) * dt
        effort = neg_weight * (u1 * u1 + u2 * u2) * dt
        contact = contact_rate if fc <= 0.0 else 0.0
        peak = neg_penalty * (fc / limit - 1.0) * dt if fc > limit else 0.0
        # the state the next step and _scatter read
        s.q1, s.q2, s.qd1, s.qd2, s.xc, s.yc, s.fc, s.yc_true = q1, q2, qd1, qd2, xc, yc, fc, yc_true
        s.e_y, s.e_f, s.de_y, s.de_f, s.y_d, s.f_d = e_y, e_f, de_y, de_f, y_d, f_d
        m1, m2 = s.im
        xc_op, yc_op, q1_op, q2_op, preload, duration = s.op
        s.cl = (u1c, u2c)
        # float() of the comparisons
        lost, over, pulse = 1.0 if fc <= 0.0 else 0.0, 1.0 if fc > limit else 0.0, 1.0 if on else 0.0
        # the row: classical command, reward terms, cost terms, the cost (float(sum(...)) of the cost
        # terms), the reward (sum(terms.values()), from 0), F_c, then _scenario_obs_values
        return (u1c, u2c, tracking, effort, contact, peak, lost, over, 0.0 + lost + over,
                0.0 + tracking + effort + contact + peak, fc,
                e_y, de_y, e_f, de_f, yc - yc_op, xc - xc_op, fc, q1 - q1_op, q2 - q2_op, qd1, qd2,
                qp[m1] - l1, qp[m2] - l2, u1c, u2c, y_d - yc_op, f_d - preload, pulse, t / duration)

    def _batch_classical_command(self):
        return self.result[:, _CLASSICAL]

    def _batch_reward_terms(self, act):
        r = self.result
        return {name: (r[:, _TERMS + j], None) for j, name in enumerate(_TERM_NAMES)}

    def _batch_obs_values(self):
        return self.result[:, _OBS:]

    def _batch_cost_terms(self, act):
        r = self.result
        return {name: r[:, _COSTS + j] for j, name in enumerate(_COST_NAMES)}

    def _batch_info(self):  # _scenario_info: the measured contact force and the applied command
        return {"contact_force": self.result[:, _FC], "applied_force": self.applied.copy()}


def _filter(fx: list, fy: list, ch: int, v: float, num: tuple, den: tuple) -> float:
    """``DiscreteFilter.update_values`` of one channel: its memory ``fx[ch]``, ``fy[ch]`` updated."""
    xs = [v, *fx[ch][:-1]]
    ys = fy[ch][:-1]
    if len(num) == 5:  # FO_ORDER 4: _dot's grouping written out (from 0.0, a block of four, the rest)
        x0, x1, x2, x3, x4 = xs
        n0, n1, n2, n3, n4 = num
        y0, y1, y2, y3 = ys
        d0, d1, d2, d3 = den
        y = ((0.0 + ((n0 * x0 + n1 * x1) + (n2 * x2 + n3 * x3))) + n4 * x4
             - (0.0 + ((d0 * y0 + d1 * y1) + (d2 * y2 + d3 * y3))))
    else:
        y = _dot(num, xs) - _dot(den, ys)
    fx[ch] = xs
    fy[ch] = [y, *ys]
    return y
