"""InertialAxis-v0 for N envs at once (``core.batched``): the native vector env's batches.

The array forms of ``InertialAxisEnv``'s hooks, each the same arithmetic in the same order (the
comments name the hook). The N rotors are one MuJoCo model (``model.replicated_model``): one
``mj_step`` moves them all, each exactly as its own model would. The PD / PDD^1/2 is
``PDDController.command`` on N channels written out: the half derivative's sum of 7 products
left to right is what the one-channel filter's product gives (tests/envs/test_inertial_axis_batched.py).
"""

from __future__ import annotations

import mujoco
import numpy as np

from fo_envs.core.batched import BatchedScenario
from fo_envs.core.floats import square_as_pow
from fo_envs.core.mjutil import physics_clock
from fo_envs.envs.inertial_axis.env import OVERSHOOT_LIMIT
from fo_envs.envs.inertial_axis.model import replicated_model


class InertialAxisBatch(BatchedScenario):
    """N ``InertialAxisEnv`` stepped together, bit for bit as each alone."""

    in_one_process = True  # one MuJoCo model steps the batch: no pickling, no pipe (docs/benchmark.md)

    @classmethod
    def fits(cls, envs):
        """The rotors share one model: forces a user applied on an env's own data (which the env never
        does itself, and a reset clears) would not reach it, so such envs step alone."""
        if any(e.mj_data.qfrc_applied.any() or e.mj_data.xfrc_applied.any() for e in envs):
            return "applied forces on an env's own MuJoCo data"
        return None

    def __init__(self, envs):
        e0 = envs[0]
        n = len(envs)
        self.model = replicated_model(e0.mj_model, n)
        self.data = mujoco.MjData(self.model)
        self.sub = e0.n_substeps
        col = lambda name: np.array([getattr(e, name) for e in envs])  # noqa: E731
        self.theta_scale, self.wn, self.tau_max = col("theta_scale"), col("wn"), col("tau_max")
        self.max_tracking_error, self.duration = col("max_tracking_error"), col("duration")
        self.effort_weight = col("effort_weight")
        self.noisy = any(e.sensor_noise_std > 0 for e in envs)
        self.rows = np.arange(n)
        self.obs = np.empty((n, len(e0.obs_fields)))
        c0 = e0.controller
        self.kp, self.kd, self.khd = (np.array([getattr(e.controller, k)[0] for e in envs])
                                      for k in ("kp", "kd", "khd"))
        self.w = c0._half._w.tolist()  # the scaled GL weights, newest sample first
        self.hist = np.zeros((len(self.w), n))  # row j: e at sample k - j
        self.e_prev, self.d, self.half, self.unsat = (np.zeros(n) for _ in range(4))
        self.measured, self.theta_r = np.zeros(n), np.zeros(n)
        steps = int(max(e.n_steps for e in envs))
        self.clock = physics_clock(steps * self.sub, e0.physics_dt)
        self.rec_e = np.zeros((n, steps))
        self.rec_u = np.zeros_like(self.rec_e)
        self.info_columns = {"xi": col("xi"), "gamma": col("gamma"), "gain_set": col("gain_set")}
        super().__init__(envs)

    # ---- state ------------------------------------------------------------------------
    def _gather(self, i):
        env = self.envs[i]
        inertia = env.mj_model.body_inertia[env.axis._body]
        if not np.array_equal(self.model.body_inertia[i + 1], inertia):  # task="benchmark" draws J
            self.model.body_inertia[i + 1] = inertia
            mujoco.mj_setConst(self.model, mujoco.MjData(self.model))  # its own data: it resets qpos
        self.data.qpos[i], self.data.qvel[i] = env.axis.angle(), env.axis.velocity()
        self.data.ctrl[i] = env.mj_data.ctrl[0]
        c = env.controller
        self.hist[:, i] = c._half._hist[:, 0]
        self.e_prev[i] = c._e_prev[0]
        self.d[i], self.half[i], self.unsat[i] = (c.last_derivative[0], c.last_half_derivative[0],
                                                  c.last_unsaturated[0])
        self.measured[i], self.theta_r[i] = env.measured_error, env.theta_r
        _, e, u = env.metrics.arrays()
        self.rec_e[i, :len(e)], self.rec_u[i, :len(u)] = e[:, 0], u[:, 0]

    def _scatter(self, i):
        env = self.envs[i]
        d = env.mj_data
        d.qpos[0], d.qvel[0], d.ctrl[0] = self.data.qpos[i], self.data.qvel[i], self.data.ctrl[i]
        d.time = self.clock[int(self.step_count[i]) * self.sub]  # MuJoCo's clock of the env's own data
        mujoco.mj_forward(env.mj_model, d)
        c = env.controller
        c._half._hist[:, 0] = self.hist[:, i]
        c._e_prev = [float(self.e_prev[i])]
        c.last_derivative, c.last_half_derivative, c.last_unsaturated = (
            np.array([v[i]]) for v in (self.d, self.half, self.unsat))
        env.measured_error = float(self.measured[i])
        k = int(self.step_count[i])
        env.metrics.load(np.arange(k) * self.control_dt, self.rec_e[i, :k, None], self.rec_u[i, :k, None])

    # ---- the hooks ----------------------------------------------------------------------
    def _batch_record(self, act, t):  # _scenario_record: e = theta_r - theta, before the step
        self.rec_e[self.rows, self.step_count] = self.theta_r - self.data.qpos
        self.rec_u[self.rows, self.step_count] = act[:, 0]

    def _batch_advance(self, act):
        self._batch_record(act, None)
        self.data.ctrl[:] = act[:, 0]
        before = self.data.warning.number.tolist()
        mujoco.mj_step(self.model, self.data, nstep=self.sub)
        if self.data.warning.number.tolist() != before:  # cannot happen: a saturated torque on a rotor
            raise RuntimeError("MuJoCo warned in the batched inertial axis (the rotors share one model, so "
                               "the env it came from is unknown): step these envs with workers and no batch")
        bad = ~(np.isfinite(self.data.qpos) & np.isfinite(self.data.qvel))
        return {int(i): "non-finite MuJoCo state (qpos/qvel)" for i in np.flatnonzero(bad)}

    def _batch_classical_command(self):  # _scenario_classical_command, then PDDController.command
        theta = self.data.qpos.copy()
        if self.noisy:
            for i, env in enumerate(self.envs):
                if env.sensor_noise_std > 0 and i not in self.failed:  # the single env draws none then
                    theta[i] += float(env.np_random.normal(0.0, env.sensor_noise_std))
        e = self.measured = self.theta_r - theta
        self.hist[1:] = self.hist[:-1]
        self.hist[0] = e
        half = self.w[0] * self.hist[0]
        for j in range(1, len(self.w)):
            half = half + self.w[j] * self.hist[j]
        self.half = half
        self.d = (e - self.e_prev) / self.envs[0].controller.dt
        self.e_prev = e
        self.unsat = self.kp * e + self.kd * self.d + self.khd * half
        # floats.clip per channel, as the controller saturates (np.clip's bits)
        return np.minimum(np.maximum(self.unsat, -self.tau_max), self.tau_max)[:, None]

    def _true_error(self):
        return self.theta_r - self.data.qpos

    def _batch_reward_terms(self, act):
        e = self._true_error()
        nd_dt = self.wn * self.control_dt
        # the env squares floats: pow's rounding, not x * x's
        out = {"tracking": (-square_as_pow(e / self.theta_scale) * nd_dt, None),
               "effort": (-self.effort_weight * square_as_pow(act[:, 0] / self.tau_max) * nd_dt, None)}
        over = np.abs(e) > self.max_tracking_error
        if over.any():
            out["safety"] = (np.full(self.n, -100.0), over)
        return out

    def _batch_terminated(self):
        return np.abs(self._true_error()) > self.max_tracking_error

    def _batch_obs_values(self):
        out = self.obs  # obs_fields' order; the base divides it into a new array
        out[:, 0], out[:, 1], out[:, 2], out[:, 3] = self.measured, self.d, self.half, self.data.qpos
        out[:, 4], out[:, 5], out[:, 6] = self.data.qvel, self.theta_r, self.classical[:, 0]
        out[:, 7] = self.step_count * self.control_dt / self.duration
        return out

    def _batch_cost_terms(self, act):
        e = self._true_error()
        sign = np.where(self.theta_r > 0, 1.0, -1.0)
        return {"overshoot": (-e * sign > OVERSHOOT_LIMIT * np.abs(self.theta_r)).astype(float),
                "tracking_limit": (np.abs(e) > self.max_tracking_error).astype(float)}

    def _batch_info(self):
        return {"theta_r": self.theta_r.copy(), **{k: v.copy() for k, v in self.info_columns.items()}}
