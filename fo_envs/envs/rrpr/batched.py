"""ScaraIsoPath-v0 for N envs at once (``core.batched``): the native vector env's batches.

The array forms of ``ScaraIsoPathEnv``'s hooks, each the same arithmetic in the same order (the
comments name the hook). Each env keeps its own MuJoCo model and data (a payload is a per-env
model change, and the quill's end stop is a joint-limit constraint: one combined model is not
bit-identical once a constraint is active); the batch reads their state after each step.

What is not element-wise, and how each is kept bit for bit (tests/envs/test_rrpr_batched.py
holds each on this machine's numpy and OpenBLAS):

* ``np.sin`` / ``np.cos`` of an array of N are those of each numpy scalar ``RrprScara.kinematics``
  takes; ``error.dot(error)`` of a 3-vector is ``(e0 e0 + e1 e1) + e2 e2``;
* the inverse Jacobian's ``_solve`` (LAPACK dgesv through ``_umath_linalg.solve1``) of a stack of N
  4 x 4 systems is the gufunc's own loop over them, each the single call;
* the half derivative ``w @ hist`` (a BLAS gemv on the env's (7, 4) history) is one gemv on the N
  histories side by side, (7, 4 N): each output column is the one-env product's (the kernel's
  rounding per column does not depend on the number of columns: ``_gemv_by_columns`` checks it
  once per process on random data, and the batch calls the per-env product otherwise);
* the transpose Jacobian's ``jac.T @ u`` and the joint scheme's inverse kinematics are the env's
  own calls per env.
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np

from fo_envs.controllers.position_schemes import _solve, _solve1
from fo_envs.core.batched import BatchedScenario
from fo_envs.core.controlled_env import MJ_MAXVAL
from fo_envs.envs.rrpr.env import _E_SCALE, RrprSample
from fo_envs.envs.rrpr.model import Q3_RANGE

#: ``_scenario_reward_terms``' divisor, as the env computes it (Python's ``**``: pow)
_E_SCALE_SQ = _E_SCALE**2


@functools.cache
def _gemv_by_columns() -> bool:
    """Whether ``w @ H`` with H (7, 4 N) gives in each column block what ``w @ h`` gives on that (7, 4)
    block alone (PDDController's half derivative), on random data here (the kernel's own rounding)."""
    rng = np.random.default_rng(0)
    for n in (2, 3, 5, 8, 16):
        for _ in range(20):
            w, h = rng.normal(size=7), rng.normal(size=(7, n, 4))
            full = (w @ h.reshape(7, 4 * n)).reshape(n, 4)
            if not all(np.array_equal(full[i], w @ np.ascontiguousarray(h[:, i])) for i in range(n)):
                return False
    return True


class ScaraIsoPathBatch(BatchedScenario):
    """N ``ScaraIsoPathEnv`` stepped together, bit for bit as each alone."""

    @classmethod
    def unsupported(cls, kw):
        # the base's: action_delay, metrics_every_substep (a sample per physics step re-reads MuJoCo's
        # site between substeps: ``_scenario_record`` without a sample)
        return super().unsupported(kw)

    def __init__(self, envs):
        e0 = envs[0]
        n = len(envs)
        self.scheme = e0.scheme
        p = e0.arm.params
        self.l0, self.l1, self.l2, self.l3 = p.l0, p.l1, p.l2, p.l3
        self.theta_d = e0.theta_d
        self.max_err = np.array([e.max_tracking_error for e in envs])
        self.effort_weight = np.array([e.effort_weight for e in envs])
        self.saturation_weight = np.array([e.saturation_weight for e in envs])
        self.noise_std = np.array([e.sensor_noise_std for e in envs])
        self.g = np.stack([e.compensation_torque for e in envs])  # G the controller adds
        self.tau_max = np.stack([e.tau_max for e in envs])
        self.sat_limit = np.stack([np.array(e._saturation_limit) for e in envs])  # _pdd_saturated's
        self.q_start = np.stack([e.q_start for e in envs])
        pdds = [e.controller.pdd for e in envs]
        self.kp, self.kd, self.khd = (np.stack([getattr(c, k) for c in pdds]) for k in ("kp", "kd", "khd"))
        self.pdd_dt = pdds[0].dt
        self.w = pdds[0]._half._w
        self.by_columns = _gemv_by_columns()
        # MuJoCo's memory each env's step reads (live views, valid while each env's mj_data is)
        self.views = [(e._ctrl, e._warning_number, e.mj_data.qpos[e.arm._qsel],
                       e.mj_data.qvel[e.arm._vsel], e.mj_data.site_xpos[e.arm._site_e]) for e in envs]
        # the arrays of the state (gathered per env)
        self.qt, self.qv, self.site = np.zeros((n, 4)), np.zeros((n, 4)), np.zeros((n, 3))
        self.q = np.zeros((n, 4))  # measured_joint_positions
        self.x_d, self.v_d, self.me = np.zeros((n, 4)), np.zeros((n, 4)), np.zeros((n, 4))
        self.err, self.sq, self.norm = np.zeros((n, 3)), np.zeros(n), np.zeros(n)
        self.sample_t = np.zeros(n)
        self.hist = np.zeros((len(self.w), n, 4))  # row j: the PDD input at sample k - j
        self.e, self.e_prev, self.d, self.half = (np.zeros((n, 4)) for _ in range(4))
        self.pdd_unsat, self.unsat = np.zeros((n, 4)), np.zeros((n, 4))
        self.inputs_fine = np.ones(n, dtype=bool)
        # each env's path (the benchmark draws its speed and order at reset): vertices, directions
        self.vertices, self.directions = np.zeros((n, 5, 3)), np.zeros((n, 4, 3))
        self.t_vertex, self.speed = np.zeros((n, 5)), np.zeros(n)
        self.t_move, self.duration = np.zeros(n), np.zeros(n)
        steps = int(max(max(e.n_steps for e in envs), 1))
        self.rec_e, self.rec_u = np.zeros((n, steps, 3)), np.zeros((n, steps, 4))
        self.info_columns = {k: np.array([getattr(e, k) for e in envs], dtype=object)
                             for k in ("scheme", "gain_set")}
        super().__init__(envs)

    # ---- state ------------------------------------------------------------------------
    def _gather(self, i):
        env = self.envs[i]
        d = env.mj_data
        self.qt[i], self.qv[i], self.site[i] = self.views[i][2:]
        # the inputs no step of this env writes (the batch is rebuilt after anything that could)
        dot = mujoco.mju_dot
        f, x = d.qfrc_applied, d.xfrc_applied.ravel()
        self.inputs_fine[i] = dot(f, f) + dot(x, x) <= 0.5 * MJ_MAXVAL**2
        path = env.path  # A' and four segments, in either order
        self.vertices[i], self.directions[i], self.t_vertex[i] = path.vertices, path.directions, path.t_vertex
        self.speed[i], self.t_move[i], self.duration[i] = path.speed, path.t_move, path.duration
        self.q[i] = env.measured_joint_positions
        s = env.sample
        self.sample_t[i] = s.t
        self.x_d[i], self.v_d[i], self.me[i], self.err[i] = s.x_d, s.v_d, s.measured_error, s.error
        self.sq[i], self.norm[i] = s.error_sq, s.error_norm
        c = env.controller
        self.hist[:, i] = c.pdd._half._hist
        self.e[i], self.unsat[i] = c.last_error, c.last_unsaturated
        self.e_prev[i] = c.pdd._e_prev
        self.d[i], self.half[i], self.pdd_unsat[i] = (c.pdd.last_derivative, c.pdd.last_half_derivative,
                                                      c.pdd.last_unsaturated)
        _, e, u = env.metrics.arrays()
        self.rec_e[i, :len(e)], self.rec_u[i, :len(u)] = e, u

    def _scatter(self, i):
        env = self.envs[i]
        env.measured_joint_positions = self.q[i].copy()
        env.sample = RrprSample(t=float(self.sample_t[i]), x_d=self.x_d[i].copy(), v_d=self.v_d[i].copy(),
                                measured_error=self.me[i].copy(), error=self.err[i].copy(),
                                error_norm=float(self.norm[i]), error_sq=float(self.sq[i]))
        c = env.controller
        c.pdd._half._hist[:] = self.hist[:, i]
        c.pdd._e_prev = self.e_prev[i].tolist()
        c.pdd.last_derivative, c.pdd.last_half_derivative = self.d[i].copy(), self.half[i].copy()
        c.pdd.last_unsaturated = self.pdd_unsat[i].copy()
        c.last_error = self.e[i].copy()
        # the joint schemes' controller shares the PDD's array (RrprPositionController.command)
        c.last_unsaturated = (self.unsat[i].copy() if self.scheme == "transpose_jacobian"
                              else c.pdd.last_unsaturated)
        k = int(self.step_count[i])
        env.metrics.load(np.arange(k) * self.control_dt, self.rec_e[i, :k], self.rec_u[i, :k])

    # ---- the hooks ----------------------------------------------------------------------
    def _batch_record(self, act, t):
        # _scenario_record: the sample of t_k (the latest classical command's) and the command
        rows = np.arange(self.n)
        self.rec_e[rows, self.step_count] = self.err
        self.rec_u[rows, self.step_count] = act

    def _batch_advance(self, act):
        """The base's ``_advance_physics`` of each env's own model (the env does not override it), with
        ``ControlledEnv.step``'s checks: MuJoCo's warnings, then the state and inputs (``_state_fine``'s
        sound pre-check on the arrays; ``_state_problem`` decides when it fails)."""
        self._batch_record(act, None)
        problems = {}
        qt, qv, site = self.qt, self.qv, self.site
        for i, (env, views) in enumerate(zip(self.envs, self.views, strict=True)):
            ctrl, warnings, qpos, qvel, site_e = views
            before = warnings.tolist()
            ctrl[:] = act[i]
            mujoco.mj_step(env.mj_model, env.mj_data, nstep=env.n_substeps)
            if warnings.tolist() != before:
                cause = env._warning_problem(np.array(before)[env._DIVERGENCE_WARNINGS])
                if cause is not None:
                    problems[i] = cause
                    continue
            qt[i], qv[i], site[i] = qpos, qvel, site_e
        # |ctrl| <= command_limit (the applied command was clipped at it), the other inputs as gathered
        fine = (np.isfinite(qt).all(axis=1) & np.isfinite(qv).all(axis=1) & self.inputs_fine
                & ((act * act).sum(axis=1) <= 0.5 * MJ_MAXVAL**2))
        for i in np.flatnonzero(~fine).tolist():
            if i not in problems:
                cause = self.envs[i]._state_problem()
                if cause is not None:
                    problems[i] = cause
        return problems

    def _reference(self, t):
        """``IsoPath.__call__`` of each env's path at its t (``_path_at``); t > 0 in a step."""
        rows = np.arange(self.n)
        seg = np.minimum((self.t_vertex <= t[:, None]).sum(axis=1) - 1, 3)  # searchsorted, side="right"
        d = self.directions[rows, seg]
        pos = self.vertices[rows, seg] + (self.speed * (t - self.t_vertex[rows, seg]))[:, None] * d
        vel = self.speed[:, None] * d
        done = (t >= self.t_move)[:, None]
        if done.any():
            pos = np.where(done, self.vertices[:, -1], pos)
            vel = np.where(done, 0.0, vel)
        return pos, vel

    def _batch_classical_command(self):  # _scenario_classical_command
        n = self.n
        q = self.qt.copy()
        if self.noise_std.any():
            for i, env in enumerate(self.envs):
                if env.sensor_noise_std > 0:
                    q[i] = q[i] + env.np_random.normal(0.0, env.sensor_noise_std, 4)
        self.q = q
        t = self.step_count * self.control_dt
        self.sample_t = t
        pos, vel = self._reference(t)
        x_d = np.empty((n, 4))
        x_d[:, :3], x_d[:, 3] = pos, self.theta_d
        v_d = np.zeros((n, 4))
        v_d[:, :3] = vel
        self.x_d, self.v_d = x_d, v_d
        # RrprScara.kinematics: one set of sines, the rest element-wise in its order
        q1, q2, q3, q4 = q.T
        q12 = q1 + q2
        s1, c1, s12, c12 = np.sin(q1), np.cos(q1), np.sin(q12), np.cos(q12)
        l1, l2 = self.l1, self.l2
        x0 = l1 * c1 + l2 * c12
        me = np.empty((n, 4))  # measured_error = x_d - x(q)
        me[:, 0] = x_d[:, 0] - x0
        me[:, 1] = x_d[:, 1] - (l1 * s1 + l2 * s12)
        me[:, 2] = x_d[:, 2] - (self.l0 - self.l3 - q3)
        me[:, 3] = x_d[:, 3] - (q12 + q4)
        self.me = me
        jac = np.zeros((n, 4, 4))
        jac[:, 0, 0], jac[:, 0, 1] = -l1 * s1 - l2 * s12, -l2 * s12
        jac[:, 1, 0], jac[:, 1, 1] = x0, l2 * c12
        jac[:, 2, 2] = -1.0
        jac[:, 3, :] = (1.0, 1.0, 0.0, 1.0)
        # tracking_error(t): the true error of MuJoCo's site E; |e|^2 as error.dot(error)
        err = pos - self.site
        self.err = err
        self.sq = sq = err[:, 0] * err[:, 0] + err[:, 1] * err[:, 1] + err[:, 2] * err[:, 2]
        self.norm = np.sqrt(sq)
        # RrprPositionController.command: the PDD's input
        if self.scheme == "inverse_jacobian":
            with np.errstate(invalid="ignore"):  # _solve's: a singular case is decided below
                e = _solve1(jac, me, signature="dd->d") if _solve1 is not None else None
            if e is None or not np.isfinite(e).all():
                e = np.stack([_solve(jac[i], me[i]) for i in range(n)])
        elif self.scheme == "joint":
            e = np.stack([env.arm.inverse_kinematics(x_d[i], env.elbow) - q[i]
                          for i, env in enumerate(self.envs)])
        else:
            e = me.copy()
        self.e = e
        # PDDController.command: D^1/2 (the filter's gemv), D^1, Kp e + Kd D^1 e + Khd D^1/2 e
        h = self.hist
        h[1:] = h[:-1]
        h[0] = e
        if self.by_columns:
            half = (self.w @ h.reshape(len(self.w), 4 * n)).reshape(n, 4)
        else:
            half = np.stack([self.w @ np.ascontiguousarray(h[:, i]) for i in range(n)])
        self.half = half
        self.d = d = (e - self.e_prev) / self.pdd_dt
        self.e_prev = e
        self.pdd_unsat = u = self.kp * e + self.kd * d + self.khd * half
        if self.scheme == "transpose_jacobian":  # no saturation in the PDD; J^T u, then clipped
            u = np.stack([jac[i].T @ u[i] for i in range(n)])
        self.unsat = u
        return np.clip(u, -self.tau_max, self.tau_max) + self.g

    def _batch_reward_terms(self, act):  # _scenario_reward_terms
        dt = self.control_dt
        r = (act - self.g) / self.tau_max
        sq = r * r
        effort = sq[:, 0] + sq[:, 1] + sq[:, 2] + sq[:, 3]
        saturated = (np.abs(act - self.g) >= self.sat_limit).sum(axis=1).astype(float)
        out = {"tracking": (-self.sq / _E_SCALE_SQ * dt, None),
               "effort": (-self.effort_weight * effort * dt, None),
               "saturation": (-self.saturation_weight * saturated * dt, None)}
        over = self.norm > self.max_err
        if over.any():
            out["safety"] = (np.full(self.n, -100.0), over)
        return out

    def _batch_terminated(self):
        return self.norm > self.max_err

    def _batch_obs_values(self):  # _scenario_obs_values, in obs_fields order
        phase = (self.step_count * self.control_dt) / self.duration
        return np.concatenate([self.me, self.e, self.d, self.half, self.q - self.q_start, self.qv,
                               self.classical, self.v_d[:, :3], phase[:, None]], axis=1)

    def _batch_cost_terms(self, act):  # _scenario_cost_terms
        lo, hi = Q3_RANGE
        q3 = self.qt[:, 2]
        return {"tracking_limit": (self.norm > self.max_err).astype(float),
                "stroke_limit": (~((lo < q3) & (q3 < hi))).astype(float)}

    def _batch_info(self):  # _scenario_info
        return {**{k: v.copy() for k, v in self.info_columns.items()}, "speed": self.speed.copy()}

