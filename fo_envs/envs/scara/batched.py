"""ScaraTracking-v0 for N envs at once (``core.batched``): the native vector env's batches.

The array forms of ``ScaraTrackingEnv``'s hooks, each the same arithmetic in the same order (the
comments name the hook). Each env keeps its own MuJoCo model and data: the arm's four-bar is closed
by an equality constraint, whose solver is not bit-identical once several arms share one model, so
``_batch_advance`` steps each env's own (``n_substeps`` RK4 steps), all in one call on the batch's
physics threads (``core.mjutil.PhysicsThreads``), and makes the base's checks. The rest is numpy on
arrays of N:

* the set point (``GoReturnSetpoint.__call__``): its scalar part (the segment, the set point's own
  ``profile``) per env in Python floats, the vectors on arrays; one call for all when every env has
  the same motion at the same instant (the paper task), its values kept by instant from one batch
  (episode) to the next (``_MOTIONS``: a pure function of the motion and the instant);
* the analytic model (``ScaraArm.controller_model``) with ``np.sin``/``np.cos``, which give libm's
  ``math.sin``/``math.cos`` on this project's numpy (tests/envs/test_scara_batched.py holds it);
* the three BLAS products of the controller (``jac @ thetadot``, the GL filter ``w @ hist`` on 4
  channels, ``jac.T @ F``) as stacked ``np.matmul``, which makes the env's own gemv call on each env's
  (4, 4) or (n + 1, 4) block: a sum written out left to right is *not* the gemv's rounding (the test
  holds both facts);
* the sums of 3 and 4 squares (the tracking and effort terms) as ``np.add.reduce`` along the short
  axis, which numpy adds left to right, as Python's ``sum`` and ddot do (tested too);
* the reward, termination, observation, cost and info.

The metrics samples are kept in arrays and given back to each env's ``EpisodeMetrics`` in
``_scatter``, appending only the samples the env does not hold yet (any env's episode end scatters
every env of the batch: loading each whole episode again would cost milliseconds).

Within one batch every env steps at once, so their step counts stay as they were at its build; the
hooks use a plain index when they are all equal (the usual case).

Subclasses of the env (the vector env takes the batched class from the class attribute, which they
inherit): a measurement of their own (``_sensed_joint_angles``, e.g. ``scara.studies.StudyScara``'s
encoder and filter) is asked of each env; one that overrides any other hook mirrored here (the
base's ``STEP_HOOKS`` and ``mirrored``) steps env by env (``core.batched.batched_class``).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from fo_envs.core.batched import BatchedScenario
from fo_envs.core.controlled_env import ControlledEnv
from fo_envs.core.trajectories import GoReturnSetpoint
from fo_envs.envs.scara.env import ScaraTrackingEnv
from fo_envs.envs.scara.model import THETA_REF

#: the set points of the motions every env of a batch follows (the paper task's), by instant, kept
#: across batches (a batch lives one episode); a few motions at most
_MOTIONS: dict[tuple, dict[float, tuple]] = {}


class ScaraTrackingBatch(BatchedScenario):
    """N ``ScaraTrackingEnv`` stepped together, bit for bit as each alone."""

    in_one_process = True  # its envs' models step on the batch's threads (measured: docs/benchmark.md)

    @classmethod
    def unsupported(cls, kw):
        """The base's (``action_delay``, ``metrics_every_substep``: they step env by env). Every one of
        the scenario's own keywords is covered: the controllers and error derivatives, any filter
        order, ``torque_limit`` (its saturation cost), ``sensor_noise_std`` (drawn from each env's
        generator, in env order), the payloads and both tasks (at reset, which the envs do)."""
        return super().unsupported(kw)

    #: the env's own methods whose array forms this class is, beyond the base's ``STEP_HOOKS``: an env
    #: subclass that overrides one (but ``_sensed_joint_angles``) steps env by env
    mirrored = ("_delayed", "_saturated", "_reference", "tracking_error", "_true_error", "_over_error_limit")

    def __init__(self, envs):
        e0 = envs[0]
        n = len(envs)
        classes = {type(e) for e in envs}
        # a measurement of the subclass's own (its _sensed_joint_angles) is asked of each env
        own = ScaraTrackingEnv._sensed_joint_angles
        self.own_sensing = all(c._sensed_joint_angles is own for c in classes)
        self._rows = np.arange(n)
        col = lambda name: np.array([getattr(e, name) for e in envs], dtype=float)  # noqa: E731
        self.max_tracking_error, self._neg_effort_weight = col("max_tracking_error"), -col("effort_weight")
        self.payload = col("payload")
        self.noisy = any(e.sensor_noise_std > 0 for e in envs)
        self.effort_scale = np.stack([e.effort_scale for e in envs])
        self.command_limit = e0.command_limit  # the saturation cost's (None: no saturation)
        p = e0.arm.params  # the arm's constants, as ScaraArm's formulas use them
        self.l1, self.l4 = p.l1, p.l4
        self.gm_g, self.k3, self.theta3p = -p.gravity_moment * p.g, p.k3, p.theta3p
        self._p1_coef = np.array([p.l2, p.l3])[:, None]  # on (c1, c3) and (s1, s3)
        self.qadr, self.vadr = e0.arm._qadr, e0.arm._vadr
        # each env's model and data, and live views of its MuJoCo arrays bound once (each
        # ``data.<name>`` builds a new array object)
        self._physics = [(e.mj_model, e.mj_data, e.n_substeps) for e in envs]
        self._ctrls = [e._ctrl for e in envs]
        self._warnings = [e._warning_number for e in envs]
        self._warnings_before = np.concatenate(self._warnings).tolist()
        self._site_xpos = [e.mj_data.site_xpos[e.arm._site_e] for e in envs]
        # qpos, qvel, the site E and the inputs ControlledEnv._state_fine sums (ctrl, qfrc_applied,
        # xfrc_applied), env after env: _batch_advance copies them in one call
        self._views = [*(e.mj_data.qpos for e in envs), *(e.mj_data.qvel for e in envs), *self._site_xpos,
                       *(v for e in envs for v in e._input_views)]
        self._sizes = (e0.mj_model.nq, e0.mj_model.nv, sum(v.size for v in e0._input_views))
        # the controller's gains and filter (CartesianImpedanceController with diagonal gains; its
        # period, filter and error derivative are the keywords', the same for the batch)
        c0 = e0.controller
        gains = (np.stack([getattr(e.controller, g) for e in envs]) for g in ("k", "d", "hd"))
        self.k, self.d, self.hd = gains
        self.ctrl_dt = c0.dt
        self.backward = c0.error_derivative == "backward"
        self.w = c0._half._w.copy()  # the scaled GL weights, newest sample first
        self.hist = np.zeros((n, len(self.w), 4))  # env i's block: its FractionalDerivative._hist
        self.e_prev, self.half = np.zeros((n, 4)), np.zeros((n, 4))
        # the measurement at the latest sample (the env's measured_* attributes)
        self.theta, self.theta_dot = np.zeros((n, 4)), np.zeros((n, 4))
        self.e, self.e_rate = np.zeros((n, 4)), np.zeros((n, 4))
        self._jac_rows = np.array([16, 13, 14, 21, 17, 4, 15, 21, 21, 21, 9, 21, 22, 22, 21, 22])
        self._angle_rows = np.array([*self.qadr, self.qadr[0], self.qadr[2], self.qadr[0]])
        self._sensing_per_env = self.noisy or not self.own_sensing
        self.tau_g = np.zeros((n, 4))
        self._views_cc = self._classical_views(n)
        self.x_d, self.v_d, self.a_d = np.zeros((n, 4)), np.zeros((n, 4)), np.zeros((n, 4))
        self.qd = np.zeros((n, e0.mj_model.nv))
        self.q = np.zeros((n, e0.mj_model.nq))
        self.xe, self.e_true = np.zeros((n, 3)), np.zeros((n, 3))  # the site; x_d[:3] - the site
        self._set_motions([e.setpoint for e in envs])
        size = int(max(e.n_steps for e in envs))
        self.rec_e, self.rec_u = np.zeros((size, n, 3)), np.zeros((size, n, 4))  # row k: sample k
        self._synced = [None] * n  # (env's metrics object, how many of its samples are the arrays')
        super().__init__(envs)
        # one step count for all (the usual case): plain indices into the samples
        self._k = int(self.step_count[0]) if (self.step_count == self.step_count[0]).all() else None

    def _set_motions(self, sps) -> None:
        """Each env's set point, for ``_reference``: its segments, its moves as arrays (None: a set
        point of another kind, called per env), and whether they are all one motion."""
        n = self.n = len(sps)
        self.duration = np.array([sp.duration for sp in sps], dtype=float)
        plain = all(isinstance(sp, GoReturnSetpoint) and type(sp).__call__ is GoReturnSetpoint.__call__
                    for sp in sps) and len({len(sp.displacements) for sp in sps}) == 1
        self._setpoints = sps if plain else None
        self._one_motion = None
        if not plain:
            return
        self.x0 = np.stack([np.asarray(sp.x0, dtype=float) for sp in sps])
        self.moves = np.stack([np.stack([np.asarray(dx, dtype=float) for dx in sp.displacements])
                               for sp in sps])
        self._seg = [sp.t_mov + sp.t_stop for sp in sps]
        self._n_segments = [2 * len(sp.displacements) for sp in sps]
        # one motion: the same class and the same bits of every number (a -0.0 is not 0.0)
        numbers = np.concatenate([self.x0, self.moves.reshape(n, -1),
                                  [[sp.t_mov, sp.t_stop, sp.alpha] for sp in sps]], axis=1).view(np.uint64)
        if len({type(sp) for sp in sps}) == 1 and (numbers == numbers[0]).all():
            self._one_motion = sps[0]
            # its set points by instant, kept from one batch (episode) to the next: a pure function
            key = (type(sps[0]), numbers[0].tobytes())
            if key not in _MOTIONS and len(_MOTIONS) >= 4:
                del _MOTIONS[next(iter(_MOTIONS))]
            self._motion_refs = _MOTIONS.setdefault(key, {})

    # ---- state ------------------------------------------------------------------------
    def _gather(self, i):
        env = self.envs[i]
        c = env.controller
        self.hist[i] = c._half._hist
        self.e_prev[i], self.half[i] = c._e_prev, c.last_half_derivative
        self.theta[i], self.theta_dot[i] = env.measured_angles, env.measured_velocities
        self.e[i], self.e_rate[i] = env.measured_error, env.measured_error_rate
        self.x_d[i], self.v_d[i], self.a_d[i] = env._reference(env.time)
        self.xe[i] = self._site_xpos[i]
        self.e_true[i] = self.x_d[i, :3] - self.xe[i]  # tracking_error(time)
        self.payload[i] = env.payload
        synced, k = self._synced[i], env.metrics.n_samples
        if synced is None or synced[0] is not env.metrics or synced[1] != k:
            _, e, u = env.metrics.arrays()
            self.rec_e[:k, i], self.rec_u[:k, i] = e, u
            self._synced[i] = (env.metrics, k)

    def _scatter(self, i):
        env = self.envs[i]
        c = env.controller
        c._half._hist[:] = self.hist[i]
        c._e_prev = self.e_prev[i].copy()
        c.last_half_derivative = self.half[i].copy()
        env.measured_angles, env.measured_velocities = self.theta[i].copy(), self.theta_dot[i].copy()
        env.measured_error, env.measured_error_rate = self.e[i].copy(), self.e_rate[i].copy()
        # the samples recorded since the env last held them (EpisodeMetrics.add's rows), else all
        k, m, synced = int(self.step_count[i]), env.metrics, self._synced[i]
        if synced is not None and synced[0] is m and m.n_samples == synced[1] <= k:
            j = np.arange(synced[1], k)
            m.extend(j * self.control_dt, self.rec_e[synced[1]:k, i], self.rec_u[synced[1]:k, i])
        else:
            m.load(np.arange(k) * self.control_dt, self.rec_e[:k, i], self.rec_u[:k, i])
        self._synced[i] = (m, k)

    # ---- the hooks ----------------------------------------------------------------------
    def _batch_record(self, act, t):
        # _scenario_record(u, t): tracking_error(t), the error the last reward measured at this instant
        if self._k is not None:
            self.rec_e[self._k], self.rec_u[self._k] = self.e_true, act
        else:
            k, rows = self.step_count, self._rows
            self.rec_e[k, rows], self.rec_u[k, rows] = self.e_true, act

    def _batch_advance(self, act):
        """The base's ``_batch_advance`` (the env's ``_advance_physics`` and ``step``'s checks) with
        its per-env checks made on the N envs' arrays at once: a changed warning counter, then the
        cheap test of ``ControlledEnv._state_fine`` (a finite sum of qpos and qvel, a sum of squares
        of the inputs within ``_SQUARES_WITHIN_MAXVAL``; over all envs: when it fails, env by env);
        an env that fails one gets the env's own verdict (``_warning_problem``, ``_state_problem``).
        Then the state the hooks read, from each env's data."""
        self._batch_record(act, None)
        # the counters as the last step left them (only MuJoCo's steps change them within a batch)
        before = self._warnings_before
        for ctrl, u in zip(self._ctrls, act, strict=True):
            ctrl[:] = u
        self.physics.step(self._physics)
        after = self._warnings_before = np.concatenate(self._warnings).tolist()
        if self._k is not None:
            self._k += 1
        # one copy of every env's qpos, qvel, site and inputs (ControlledEnv._input_views), then views
        n, (nq, nv, ni) = self.n, self._sizes
        values = np.concatenate(self._views)
        self.q, self.qd = values[:n * nq].reshape(n, nq), values[n * nq:n * (nq + nv)].reshape(n, nv)
        self.xe = values[n * (nq + nv):n * (nq + nv + 3)].reshape(n, 3)
        checked = values[:n * (nq + nv)], values[n * (nq + nv + 3):]
        problems = {}
        # every env at once: a sum of squares within the bound has every entry finite, and within it
        dot, limit = mujoco.mju_dot, ControlledEnv._SQUARES_WITHIN_MAXVAL
        if after == before and dot(checked[0], checked[0]) + dot(checked[1], checked[1]) <= limit:
            return problems
        # env by env: _state_fine's test, then the env's own verdicts
        q, qd, inputs = self.q, self.qd, checked[1].reshape(n, ni)
        fine = np.isfinite(q.sum(axis=1) + qd.sum(axis=1)) & ((inputs * inputs).sum(axis=1) <= limit)
        w = len(self._warnings[0])
        for i in range(n):
            env, cause = self.envs[i], None
            if after[i * w:(i + 1) * w] != before[i * w:(i + 1) * w]:
                cause = env._warning_problem(np.array(before[i * w:(i + 1) * w])[env._DIVERGENCE_WARNINGS])
            if cause is None and not fine[i]:
                cause = env._state_problem()
            if cause is not None:
                problems[i] = cause
        return problems

    def _reference(self):
        """(x_d, v_d, a_d) at each env's time: ``GoReturnSetpoint.__call__`` (its segment and its
        ``profile`` in Python floats, per env or once for one motion; then the vectors)."""
        if self._one_motion is not None and self._k is not None:  # the same call for every env
            ti = self._k * self.control_dt  # (ControlledEnv.time)
            ref = self._motion_refs.get(ti)
            if ref is None:
                ref = self._motion_refs[ti] = self._one_motion(ti)
            self.x_d[:], self.v_d[:], self.a_d[:] = ref
            return self.x_d, self.v_d, self.a_d
        t = self.step_count * self.control_dt
        if self._setpoints is None:  # a set point of another kind: its own call
            refs = [env.setpoint(ti) for env, ti in zip(self.envs, t.tolist(), strict=True)]
            return tuple(np.stack([np.asarray(r[j], dtype=float) for r in refs]) for j in range(3))
        sva, move, done = [], [], []
        for i, (sp, ti) in enumerate(zip(self._setpoints, t.tolist(), strict=True)):
            seg = self._seg[i]
            k = math.floor(ti / seg) if ti > 0 else 0
            if k >= self._n_segments[i]:
                done.append(i)
                sva.append((0.0, 0.0, 0.0))
                move.append(0)
                continue
            si, vi, ai = sp.profile(ti - k * seg)
            # go: x0 + s dx, v dx, a dx; return: x0 + (1 - s) dx, -v dx, -a dx (the same products)
            sva.append((si, vi, ai) if k % 2 == 0 else (1.0 - si, -vi, -ai))
            move.append(k // 2)
        s, v, a = np.array(sva).T[:, :, None]
        dx = self.moves[self._rows, move]
        x, xd, xdd = self.x0 + s * dx, v * dx, a * dx
        for i in done:  # past the motion: x0 at rest
            x[i], xd[i], xdd[i] = self.x0[i], 0.0, 0.0
        return x, xd, xdd

    def _batch_classical_command(self):
        # _scenario_classical_command: the sensed angles, the set point, the model, the controller
        v = self._views_cc
        qa = np.take(self.q.T, self._angle_rows, axis=0, out=v["qa"])  # theta_1..4, t1, t3, t1
        th = v["theta"]
        if self._sensing_per_env:
            if not self.own_sensing:  # a subclass's measurement: each env's own (not one that diverged)
                for i, env in enumerate(self.envs):
                    if i not in self.failed:
                        th[:, i] = env._sensed_joint_angles()
            else:  # _sensed_joint_angles: each env's own generator (not an env that diverged)
                for i, env in enumerate(self.envs):
                    if env.sensor_noise_std > 0 and i not in self.failed:
                        th[:, i] = th[:, i] + env.np_random.normal(0.0, env.sensor_noise_std, 4)
            qa[4:] = th[0::2][[0, 1, 0]]
        x_d, v_d, _ = self.x_d, self.v_d, self.a_d = self._reference()
        # ScaraArm._trig, _forward, _jacobian, _gravity, term by term in their order, on rows of N,
        # into the pool of rows: p = (l2 c1, l3 c3, l2 s1, l3 s3) (0-3), (l3 c3 c12, l3 c3 s12,
        # l3 s3 c12, l3 s3 s12) (4-7), -p (8-15), J_00 (16), x, y, z, theta (17-20), 0, 1
        ang = v["ang"]
        ang[0, 2] += th[1]  # t1 + t2 (the sum is exact to swap): t1, t3, t12
        np.cos(ang, out=v["cos"])
        np.sin(ang, out=v["sin"])  # trig: (c1, c3, c12), (s1, s3, s12)
        np.multiply(self._p1_coef, v["cs13"], out=v["p1"])
        np.multiply(v["r_ls3"], v["cs12"], out=v["p2"])
        np.negative(v["p"], out=v["-p"])  # a product with a negated factor is the negated product
        np.subtract(v["-l2s1"], v["l3c3s12"], out=v["j00"])  # -l2 s1 - l3 c3 s12
        # _forward: x = l2 c1 + l3 c3 c12, y = l2 s1 + l3 c3 s12, z = l1 - l3 s3 - l4, theta = t12 + t4
        np.add(v["l2cs1"], v["rcs12"], out=v["xy"])
        np.subtract(np.subtract(self.l1, v["l3s3"], out=v["z"]), self.l4, out=v["z"])
        np.add(ang[0, 2], th[3], out=v["theta_e"])
        # _jacobian's entries in each env's own (4, 4) layout: (J_00, -l3 c3 s12, -l3 s3 c12, 0 /
        # l2 c1 + l3 c3 c12 (x), l3 c3 c12, -l3 s3 s12, 0 / 0, 0, -l3 c3, 0 / 1, 1, 0, 1)
        np.take(v["poolT"], self._jac_rows, axis=1, out=v["jac16"])
        jac = v["jac"]
        np.add(self.gm_g * v["c3"], self.k3 * (th[2] - self.theta3p), out=v["tau_g3"])
        theta_dot = self.qd.take(self.vadr, axis=1)
        self.theta, self.theta_dot = th.T.copy(), theta_dot
        e = self.e = x_d - v["x"]
        # jac @ theta_dot: the stacked product is the env's gemv per env (not a left-to-right sum)
        self.e_rate = v_d - np.matmul(jac, theta_dot[:, :, None])[:, :, 0]
        # CartesianImpedanceController.wrench, then command = jac.T @ F + tau_g
        e_dot = (e - self.e_prev) / self.ctrl_dt if self.backward else self.e_rate
        self.e_prev = e
        hist = self.hist
        hist[:, 1:] = hist[:, :-1]  # FractionalDerivative.update: shift, the newest first, w @ hist
        hist[:, 0] = e
        half = self.half = np.matmul(self.w, hist)
        force = self.k * e + self.d * e_dot + self.hd * half
        return np.matmul(v["jac.T"], force[:, :, None])[:, :, 0] + self.tau_g

    def _classical_views(self, n: int) -> dict:
        """The buffers ``_batch_classical_command`` writes and the views of them it reads, made once."""
        qa = np.zeros((7, n))  # theta_1..4, then t1, t3 and t1 + t2
        trig = np.zeros((2, 1, 3, n))  # (c1, c3, c12), (s1, s3, s12)
        pool = np.zeros((23, n))
        pool[22] = 1.0
        p1, p2 = pool[0:4].reshape(2, 2, n), pool[4:8].reshape(2, 2, n)
        jac16 = np.zeros((n, 16))
        jac = jac16.reshape(n, 4, 4)
        return {"qa": qa, "theta": qa[:4], "ang": qa[4:].reshape(1, 3, n), "cos": trig[0], "sin": trig[1],
                "cs13": trig[:, 0, :2], "cs12": trig[:, 0, 2][None], "c3": trig[0, 0, 1],
                "p1": p1, "p2": p2, "r_ls3": p1[:, 1][:, None], "p": pool[0:8], "-p": pool[8:16],
                "-l2s1": pool[10], "l3c3s12": pool[5], "j00": pool[16], "l2cs1": pool[0:4:2],
                "rcs12": pool[4:6], "xy": pool[17:19], "l3s3": pool[3], "z": pool[19], "theta_e": pool[20],
                "poolT": pool.T, "x": pool.T[:, 17:21], "jac16": jac16, "jac": jac,
                "jac.T": np.swapaxes(jac, 1, 2), "tau_g3": self.tau_g[:, 2]}

    def _batch_reward_terms(self, act):
        # _true_error: tracking_error(time) and whether it exceeds max_tracking_error on an axis
        e = self.e_true = self.x_d[:, :3] - self.xe
        over = self._over = np.maximum.reduce(np.abs(e), axis=1) > self.max_tracking_error
        # _scenario_reward_terms: e @ e (ddot: left to right on 3 entries), the effort's squares x * x
        # (not pow) summed left to right from 0; -a / b is a / -b and -w * x is (-w) * x, exactly
        q = act / self.effort_scale
        out = {"tracking": (np.add.reduce(e * e, axis=1) / -1e-6 * self.control_dt, None),
               "effort": (self._neg_effort_weight * np.add.reduce(q * q, axis=1) * self.control_dt, None)}
        if np.count_nonzero(over):
            out["safety"] = (np.full(self.n, -100.0), over)
        return out

    def _batch_terminated(self):
        return self._over

    def _batch_obs_values(self):
        # _scenario_obs_values, in _OBS_KEYS' order
        t = self.step_count * self.control_dt if self._k is None else self._k * self.control_dt
        phase = (t / self.duration)[:, None]
        return np.concatenate([self.e, self.e_rate, self.half, self.theta - THETA_REF, self.theta_dot,
                               self.classical, self.v_d[:, :3], self.a_d[:, :3], phase], axis=1)

    def _batch_cost_terms(self, act):
        # _scenario_cost_terms: over the error limit; a torque at torque_limit (ControlledEnv._saturated)
        if self.command_limit is None:
            saturated = np.zeros(self.n)
        else:
            saturated = (np.abs(act) >= self.command_limit).any(axis=1).astype(float)
        return {"tracking_limit": self._over.astype(float), "saturation": saturated}

    def _batch_info(self):
        return {"payload": self.payload.copy()}
