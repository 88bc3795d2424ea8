"""CableFailureRecovery-v0 for N envs at once (``core.batched``): the native vector env's batches.

The array forms of ``CableFailureRecoveryEnv``'s hooks, each the same arithmetic in the same order (the
comments name the hook). What stays per env:

* MuJoCo: each env keeps its model and data (the drums' dry friction is a constraint, and a crash a
  contact: one combined model would not step each env bit for bit). The physics is
  ``_advance_physics``'s: the cable law at every physics step, then ``mj_step`` of the env's own model.
  The law is each env's own (``cable_forces`` with the robot's constants). With ``jit.ENABLED`` the
  envs' physics steps run in the robot's compiled kernel (``_advance_kernel``), chunks of envs on the
  batch's physics threads, as it holds no GIL (``_advance_compiled``). Without it each robot runs its
  own plain-float loop (``CableRobot._advance_python``) env by env (``_advance_scalar``): NumPy's ~45
  calls per physics step for a law on arrays of N cost ~1 us each whatever N, more than 8 envs'
  plain-float laws (~3 us each; measured per env step, 150 against 185 us at 8 envs, even at 16-24
  envs, NumPy's ahead only from ~32). Both give the bits of ``CableRobot.advance``
  (tests/envs/test_cdpr_batched.py).
* The robot's broken cables, ``crash_time``, the episode log, the NMPC's memory and its solve times
  are kept on the env objects, as the env keeps them; a cable's break is the env's own calls. The
  dead-time queue and the crash flags are the batch's arrays (``_scatter`` gives them back). The
  paper's NMPC (n_p = 1, DAQP) builds its QP on arrays (``_nmpc``,
  stacked ``matmul`` of each env's own-shaped matrices), then each env's QP is DAQP's own solve; the
  other NMPC settings (SLSQP, a longer horizon) call each env's ``EmergencyNmpc.command``.
* The APD (``AugmentedPD.command``) is element-wise on arrays of N, its two matrix products as stacked
  ``matmul`` of each env's own A^T and pinv (each product is then the single env's gemv: the test holds
  it); with ``apd_structure_at="measured"`` A^T changes at every sample, so each env calls its own APD.

The arrays hold what the batch computes for the N envs (the measured pose, the peak forces and slack
counts, the last cable forces, the metrics samples: ``_scatter`` gives them back) and the state read
from each MuJoCo data once per step (qpos, qvel).
"""

from __future__ import annotations

import math
import time

import daqp
import numpy as np

from fo_envs.controllers.cable_statics import GRAVITY
from fo_envs.controllers.nmpc import _box, _qp_constants
from fo_envs.core import jit
from fo_envs.core.batched import BatchedScenario
from fo_envs.core.controlled_env import MJ_MAXVAL
from fo_envs.envs.cdpr.model import _advance_kernel, dead_time_steps

#: the chunks of envs a thread takes, on average, in ``_advance_compiled``: more balance the threads'
#: loads, fewer cost less in calls (each call holds the GIL for a few us)
CHUNKS_PER_THREAD = 2


class CableFailureRecoveryBatch(BatchedScenario):
    """N ``CableFailureRecoveryEnv`` stepped together, bit for bit as each alone."""

    def __init__(self, envs):
        e0 = envs[0]
        n = len(envs)
        p = e0.robot.params
        self.sub = e0.n_substeps
        self.r_d, self.f_max, self.f_min = p.r_drum, p.f_max, p.f_min
        self.nmpc_mode = e0.controller_name == "nmpc"
        #: the paper's NMPC (n_p = 1, DAQP): its QP on arrays (``_nmpc``); else each env's own command
        self.nmpc_qp = e0.nmpc.settings.solver == "daqp" and e0.nmpc.settings.horizon == 1
        col = lambda name: np.array([getattr(e, name) for e in envs], dtype=float)  # noqa: E731
        self.outside_penalty, self.slack_penalty = col("outside_penalty"), col("slack_penalty")
        self.force_penalty, self.crash_penalty = col("force_penalty"), col("crash_penalty")
        self.effort_weight, self.duration = col("effort_weight"), col("duration")
        self.noise = [e.sensor_noise_std for e in envs]
        self.noisy = [i for i, std in enumerate(self.noise) if std > 0]
        self.nominal_start = np.stack([e.nominal_start for e in envs])
        # per env, set at its reset (read again in _gather)
        self.t_break_eps = np.zeros(n)  # t_break - 1e-12, the break test's threshold
        self.break_at = np.zeros(n)  # the same, inf once broken
        self.t_break = np.zeros(n)
        self.broken = np.zeros((n, 4), dtype=bool)
        self.broke = np.zeros(n, dtype=bool)  # the env's ``failed``: a cable has broken
        self.crashed = np.zeros(n, dtype=bool)
        self.faulted = np.zeros(n, dtype=bool)
        self.xfrc_zero = np.zeros(n, dtype=bool)
        self.any_broke = self.any_crashed = self.any_faulted = False  # broke.any() etc., kept as bools
        self.measured = np.zeros((n, 2))
        self.qpos, self.qvel = np.zeros((n, 6)), np.zeros((n, 6))
        self.forces, self.peak, self.slack = np.zeros((n, 4)), np.zeros((n, 4)), np.zeros((n, 4))
        # the APD (structure_at="desired"): each env's A^T and pinv at its held pose, A^T f_m, the
        # feed-forward m_p (r_D'' - g), the gains, the measured lengths' offsets
        apd0 = e0.apd
        self.apd_each = apd0.structure_at != "desired"
        self.apd_clip = apd0.on_infeasible == "clip"
        self.kp, self.kd = apd0.gains.kp, apd0.gains.kd
        self.fm = np.full(4, 0.5 * (apd0.f_min + apd0.f_max))
        self.apd_lo, self.apd_hi = apd0.f_min - 1e-9, apd0.f_max + 1e-9
        self.at, self.pinv = np.zeros((n, 2, 4)), np.zeros((n, 4, 2))
        self.at_fm, self.w_ff = np.zeros((n, 2)), np.zeros((n, 2))
        self.l_free0 = np.zeros((n, 4))
        # the SEW tests (Workspace.contains): the grid of every env's pre- and post-failure SEW
        ws = e0.workspace_pre
        self.grid0 = np.array([ws.xs[0], ws.ys[0]])
        self.grid_step = np.array([ws.xs[1] - ws.xs[0], ws.ys[1] - ws.ys[0]])
        self.grid_size = np.array([ws.xs.size, ws.ys.size])
        self.inside = np.zeros((2, n, ws.ys.size, ws.xs.size), dtype=bool)  # [pre, post]
        # the cable law's constants (CableRobot._pack) per env, for the array form
        self.alive_f = np.zeros((n, 4))  # CableRobot._alive: 1.0 for an intact cable
        self.n_max = int(max(e.n_steps for e in envs))
        self.rec_v = np.zeros((n, self.n_max, 2))
        self.rec_u = np.zeros((n, self.n_max, 4))
        self.rows = np.arange(n)
        self.obs = np.zeros((n, len(e0.obs_fields)))
        self.sew = np.zeros(n, dtype=bool)
        self.outside_dt = -self.outside_penalty * e0.control_dt  # -outside_penalty * dt
        self.slack_den = np.zeros(n, dtype=np.int64)  # n_substeps * the number of intact cables
        self.per_cable = np.zeros((3, n, 4))  # the reward's sums over the cables (_batch_reward_terms)
        # the compiled kernel's (jit.ENABLED): each env's addresses, law rows and constants, its outputs
        m = e0.robot.m
        self.k_addr = jit.addresses(envs) if jit.ENABLED else None
        self.k_rows = np.zeros((n, m, 5))  # CableRobot.law_rows, set in _robot_flags
        self.k_consts = np.stack([e.robot.law_consts for e in envs])
        self.k_may_push = np.array([e.robot._may_push for e in envs])
        self.k_peak, self.k_last, self.inputs = np.zeros((n, m)), np.zeros((n, m)), np.zeros((n, 2 * m + 2))
        n_warn = len(e0.mj_data.warning)
        self.warnings_before, self.warned = np.zeros((n, n_warn), dtype=np.int32), np.zeros(n, dtype=bool)
        self.pending = np.zeros((n, e0.robot.n_dead, m))  # the dead-time queue (model.dead_time_steps)
        super().__init__(envs)

    # ---- state ------------------------------------------------------------------------
    def _gather(self, i):
        env = self.envs[i]
        rob = env.robot
        ws_pre, ws_post = env.workspace_pre, env.workspace_post
        for ws in (ws_pre, ws_post):  # one grid for all (static_workspace's defaults)
            if not (np.array_equal(self.grid0, [ws.xs[0], ws.ys[0]]) and np.array_equal(
                    self.grid_step, [ws.xs[1] - ws.xs[0], ws.ys[1] - ws.ys[0]])
                    and np.array_equal(self.grid_size, [ws.xs.size, ws.ys.size])):
                raise ValueError("the batched CDPR needs the same SEW grid in every env")
        self.inside[0, i], self.inside[1, i] = ws_pre.inside, ws_post.inside
        self.t_break[i] = env.t_break
        self.t_break_eps[i] = env.t_break - 1e-12
        self._robot_flags(i)
        self.crashed[i] = rob.crashed
        self.faulted[i] = env.apd.faulted
        self.any_faulted = bool(self.faulted.any())
        self.xfrc_zero[i] = not env.mj_data.xfrc_applied.any()  # nothing in a step sets it
        self.measured[i] = env.measured_position
        self.qpos[i], self.qvel[i] = env.mj_data.qpos, env.mj_data.qvel
        self.forces[i], self.peak[i], self.slack[i] = rob.forces, env.peak_forces, env.slack_steps
        self.pending[i] = rob._queue
        if not self.apd_each:
            at, pinv = env.apd._structure(np.asarray(env.r_des, dtype=float))  # the APD's own cache
            self.at[i], self.pinv[i] = at, pinv
            self.at_fm[i] = at @ self.fm  # AugmentedPD.command's A^T f_m: the same product every sample
            self.w_ff[i] = env.apd.mass * (np.asarray((0.0, 0.0), dtype=float) - GRAVITY)
        self.l_free0[i] = rob.l_free0
        _, v, u = env.metrics.arrays()
        self.rec_v[i, :len(v)], self.rec_u[i, :len(u)] = v, u

    def _robot_flags(self, i):
        """The broken cables of env i and the cable law's constants (``CableRobot._pack``)."""
        rob = self.envs[i].robot
        self.broken[i] = rob.broken
        self.broke[i] = rob.any_broken
        self.any_broke = bool(self.broke.any())
        self.break_at[i] = np.inf if rob.any_broken else self.t_break_eps[i]  # the break test's threshold
        self.slack_den[i] = self.sub * sum(not b for b in rob.broken.tolist())
        self.alive_f[i] = rob._alive
        self.k_rows[i] = rob.law_rows

    def _scatter(self, i):
        env = self.envs[i]
        env.measured_position = self.measured[i].copy()
        env.peak_forces, env.slack_steps = self.peak[i].copy(), self.slack[i].copy()
        env.robot.forces = self.forces[i].copy()
        env.robot._queue = self.pending[i].copy()
        k = int(self.step_count[i])
        env.metrics.load(np.arange(k) * self.control_dt, self.rec_v[i, :k], self.rec_u[i, :k])

    # ---- the hooks ----------------------------------------------------------------------
    def _batch_actuator_command(self, u):  # _actuator_command: clip to [0, f_max]; the broken drive idles
        f = u.clip(0.0, self.f_max)  # np.clip
        if self.nmpc_mode and self.any_broke:
            f = np.where(self.broken, 0.0, f)
        return f

    def _batch_record(self, act, t):  # _scenario_record: the velocity before the step, the command
        k = self.step_count
        self.rec_v[self.rows, k] = self.qvel[:, 0:2]
        self.rec_u[self.rows, k] = act

    def _batch_advance(self, act):
        """``_advance_physics`` of every env: the metrics sample, ``CableRobot.advance`` (the cable law
        at every physics step, then the env's own ``mj_step``), the crash time, the log row; the
        base's divergence checks per env."""
        self._batch_record(act, None)
        queue, self.pending = dead_time_steps(self.pending, act * self.r_d, self.sub)  # u * r_drum
        if jit.ENABLED:
            self._advance_compiled(queue)
        else:
            self._advance_scalar(queue)
        t1 = self.step_count * self.control_dt + self.control_dt  # t0 + control_dt
        q, v = self.qpos, self.qvel
        # ControlledEnv._state_fine's shortcut for the N envs: a state and inputs (ctrl, qfrc_applied
        # as the last physics step set them, xfrc_applied never set) finite and within MuJoCo's bound
        # leave ``_state_problem`` nothing to find; the others are checked by it, as the env does
        fine = (np.isfinite(q).all(axis=1) & np.isfinite(v).all(axis=1)
                & (np.abs(self.inputs) <= MJ_MAXVAL).all(axis=1) & self.xfrc_zero)
        problems = {}
        self.any_crashed = bool(self.crashed.any())
        # the envs with something to look at: a crash (its time, once), a MuJoCo warning, a state to check
        for i in np.flatnonzero(self.crashed | self.warned | ~fine).tolist():
            env = self.envs[i]
            if self.crashed[i]:
                env.robot.crashed = True
                if not math.isfinite(env.crash_time):
                    env.crash_time = float(t1[i])
            cause = None
            if self.warned[i]:
                cause = env._warning_problem(self.warnings_before[i][env._DIVERGENCE_WARNINGS])
            if cause is None and not fine[i]:
                cause = env._state_problem()
            if cause is not None:
                problems[i] = cause
        # the log rows (_advance_physics): t, r, v, peak f, slack, theta', theta, f
        rows = np.concatenate([t1[:, None], q[:, 0:2], v[:, 0:2], self.peak, self.slack, v[:, 2:6], q[:, 2:6],
                               self.forces], axis=1).tolist()
        for env, row in zip(self.envs, rows, strict=True):
            env._log.append(row)
        return problems

    def _advance_scalar(self, queue):
        """Without ``jit``: each robot's own physics steps in plain Python (``_advance_python``), env
        by env; the batch's arrays from their results."""
        before = [e._warning_number.tolist() for e in self.envs]
        for i, env in enumerate(self.envs):
            self.peak[i], self.slack[i], self.crashed[i], self.inputs[i] = env.robot._advance_python(queue[i])
            self.forces[i] = env.robot.forces
            self.qpos[i], self.qvel[i] = env._state_views
        self.warnings_before = np.array(before)
        self.warned = (np.array([e._warning_number for e in self.envs]) != self.warnings_before).any(axis=1)

    def _advance_compiled(self, queue):
        """The envs' physics steps in ``_advance_kernel``, on the batch's threads (``self.physics``):
        it holds no GIL, so each thread runs the kernel of its next chunk of envs. The kernel writes
        the batch's arrays: the state, the peaks, slack counts and last forces, the inputs, the crash
        flags and MuJoCo's warning counts before the step."""
        slack = np.zeros(self.slack.shape, dtype=np.int64)
        args = (self.k_addr, self.k_rows, self.k_consts, self.k_may_push, queue, self.k_peak, slack,
                self.k_last, self.inputs, self.crashed, self.qpos, self.qvel, self.warnings_before,
                self.warned)
        n = self.n
        size = -(-n // (CHUNKS_PER_THREAD * self.physics.threads))
        self.physics.map(lambda lo: _advance_kernel(lo, min(lo + size, n), *args), list(range(0, n, size)))
        self.peak, self.slack, self.forces = self.k_peak.copy(), slack * self.alive_f, self.k_last.copy()

    def _batch_classical_command(self):  # _scenario_classical_command
        n = self.n
        t = self.step_count * self.control_dt
        q, v = self.qpos, self.qvel
        skip = self.failed  # the base's: this step's diverged envs compute no command, draw no noise
        # the break (rare): the env's own calls, in its order
        breaking = t >= self.break_at
        for i in np.flatnonzero(breaking).tolist() if True in breaking.tolist() else ():
            if i in skip:
                continue
            env = self.envs[i]
            rob = env.robot
            rob.break_cable(env.cable)
            if self.nmpc_mode:
                keep = [c for c in range(4) if c != env.cable]
                target = (env.workspace_post.nearest_inside(rob.position())
                          if env.nmpc.settings.horizon > 1 else None)
                last = self.classical[i] if t[i] > 0 else env.hold_forces
                env.nmpc.start(keep, last[keep], target=target)
            self._robot_flags(i)
        r_meas = q[:, 0:2].copy()  # the pose measurement
        noisy = [i for i in self.noisy if i not in skip] if skip else self.noisy
        for i in noisy:
            r_meas[i] += self.envs[i].np_random.normal(0.0, self.noise[i], 2)
        self.measured = r_meas
        f = np.zeros((n, 4))
        some_nmpc = self.nmpc_mode and self.any_broke
        nmpc = self.broke if some_nmpc else np.zeros(n, dtype=bool)
        apd = ~nmpc
        if some_nmpc:
            idx = [i for i in np.flatnonzero(nmpc).tolist() if i not in skip]
            if self.nmpc_qp:
                self._nmpc(idx, r_meas, v, f)
            for i in idx if not self.nmpc_qp else ():  # SLSQP, a longer horizon: each env's own
                env = self.envs[i]
                t0 = time.perf_counter_ns()
                fs = env.nmpc.command(r_meas[i], v[i, 0:2])
                env.solve_times_ns.append(time.perf_counter_ns() - t0)
                f[i, env.nmpc.active] = fs
        if not some_nmpc or not self.broke.all():  # some env on the APD
            r = self.r_d
            l_meas = self.l_free0 + q[:, 2:6] * r  # CableRobot.measured_lengths
            ld_meas = v[:, 2:6] * r
            for i in noisy:  # the drum encoders' lengths
                if apd[i]:
                    l_meas[i] = l_meas[i] + self.envs[i].np_random.normal(0.0, self.noise[i], 4)
            f_apd = self._apd(l_meas, ld_meas, t, apd, skip)
            f = f_apd if not some_nmpc else np.where(apd[:, None], f_apd, f)
        self.sew = self._in_sew()  # in_sew() of the new measurement: the reward and the observation read it
        return f

    def _nmpc(self, idx, r_meas, v, f):
        """``EmergencyNmpc.command`` of the envs ``idx`` (n_p = 1, DAQP), their commands into ``f``: the
        QP of eqs. 17-18 (``structure_matrix``, ``one_step_qp``) on arrays of the envs, each product a
        stacked ``matmul`` of the env's own-shaped matrices (the same gemm and gemv as the env's: the
        test holds it), then each env's DAQP solve (``EmergencyNmpc._solve``). An env's solve time is
        its solve and its share of the QP's construction."""
        if not idx:
            return
        t0 = time.perf_counter_ns()
        envs = [self.envs[i] for i in idx]
        s = envs[0].nmpc.settings
        lv = np.stack([e.nmpc._anchors_active for e in envs]) - r_meas[idx][:, :, None]  # cable_vectors
        sq = lv * lv
        at = lv / np.sqrt(sq[:, 0] + sq[:, 1])[:, None]
        qd, r1_eye, g_dt = _qp_constants(tuple(s.q), s.r1, s.dt, at.shape[2])
        b = (s.dt / envs[0].nmpc.mass) * at
        c = v[idx, 0:2] + g_dt
        bq = b.transpose(0, 2, 1) * qd  # B^T Q
        f_prev = np.stack([e.nmpc.f_prev for e in envs])
        h_mat = 2.0 * (np.matmul(bq, b) + r1_eye)
        h_vec = 2.0 * (np.matmul(bq, c[:, :, None])[:, :, 0] - s.r1 * f_prev)
        a_none, up, lo, sense = _box(h_vec.shape[1], s.f_min, s.f_max)
        share = (time.perf_counter_ns() - t0) // len(idx)
        for k, (i, env) in enumerate(zip(idx, envs, strict=True)):
            t1 = time.perf_counter_ns()
            nm = env.nmpc
            x, _, exitflag, _ = daqp.solve(h_mat[k], h_vec[k], a_none, up, lo, sense,
                                           primal_start=np.asarray(nm.f_prev))
            nm.last_exitflag = int(exitflag)
            if exitflag < 1:  # as EmergencyNmpc._solve
                raise RuntimeError(f"DAQP failed on the NMPC QP (exitflag {exitflag})")
            nm.f_prev = fs = np.asarray(x, dtype=float)
            env.solve_times_ns.append(time.perf_counter_ns() - t1 + share)
            f[i, nm.active] = fs

    def _apd(self, l_meas, ld_meas, t, apd, skip):
        """``AugmentedPD.command`` of the envs in ``apd`` (the others' rows are not used)."""
        n = self.n
        zero = np.zeros(4)
        if self.apd_each:
            f = np.zeros((n, 4))
            for i in np.flatnonzero(apd).tolist():
                if i in skip:
                    continue
                env = self.envs[i]
                f[i] = env.apd.command(l_meas[i], ld_meas[i], env.r_des, env.robot.l_free0, zero,
                                       r_meas=self.measured[i], t=float(t[i]))
                self.faulted[i] = env.apd.faulted
                self.any_faulted |= env.apd.faulted
            return f
        # kp (l - l_D) + kd (l' - l_D'), l_D' = 0 (x - 0.0 is x, bit for bit)
        f_pd = self.kp * (l_meas - self.l_free0) + self.kd * ld_meas
        w = np.matmul(self.at, f_pd[:, :, None])[:, :, 0] + self.w_ff  # at @ f_pd + m (a_D - g)
        f = self.fm + np.matmul(self.pinv, (w - self.at_fm)[:, :, None])[:, :, 0]
        ok = ((f >= self.apd_lo) & (f <= self.apd_hi)).all(axis=1)
        if self.any_faulted:  # a faulted APD commands zero
            f = np.where(self.faulted[:, None], 0.0, f)
            ok |= self.faulted
        bad = apd & ~ok
        if True in bad.tolist():
            if self.apd_clip:
                f = np.where(bad[:, None], np.clip(f, self.f_min, self.f_max), f)
            else:
                for i in np.flatnonzero(bad).tolist():
                    if i in skip:
                        continue
                    apd_i = self.envs[i].apd
                    apd_i.faulted, apd_i.fault_time = True, float(t[i])
                    self.faulted[i] = self.any_faulted = True
                f = np.where(bad[:, None], 0.0, f)
        return f

    def _in_sew(self):  # in_sew: Workspace.contains of the measured pose, in the current SEW
        ij = np.rint((self.measured - self.grid0) / self.grid_step)  # int(round(...)): half to even
        ok = ((ij >= 0) & (ij < self.grid_size)).all(axis=1)
        k = np.where(ok[:, None], ij, 0).astype(np.intp)
        return ok & self.inside[self.broke.view(np.int8), self.rows, k[:, 1], k[:, 0]]

    def _batch_reward_terms(self, act):  # _scenario_reward_terms
        dt = self.control_dt
        # Python's sums from 0 over the cables, left to right, of the slack counts, the peaks over f_max
        # and the squared commands, the three at once: rows of ``per_cable``. ``slack`` sums the cables
        # intact now (a cable that broke at this step's sample may have been slack over its physics
        # steps): a broken cable's count is replaced by 0.0, and adding 0.0 to a sum of counts changes
        # nothing; 0 + x is x for each first term (none is -0.0)
        per_cable = self.per_cable
        per_cable[0] = self.slack
        if self.any_broke:
            np.copyto(per_cable[0], 0.0, where=self.broken)
        p = per_cable[1]
        np.divide(self.peak, self.f_max, out=p)
        p -= 1.0
        np.copyto(p, 0.0, where=0.0 > p)  # max(p, 0.0)
        c = per_cable[2]
        np.divide(act, self.f_max, out=c)
        c *= c
        sums = per_cable[:, :, 0] + per_cable[:, :, 1]
        sums += per_cable[:, :, 2]
        sums += per_cable[:, :, 3]
        slack, peak, effort = sums
        if self.any_broke:
            v = self.qvel
            vv = v[:, 0] * v[:, 0] + v[:, 1] * v[:, 1]  # v @ v on 2 entries
            motion = np.where(self.broke, -vv * dt, 0.0)
            outside = np.where(self.broke & ~self.sew, self.outside_dt, 0.0)
        else:
            motion, outside = np.zeros(self.n), np.zeros(self.n)
        return {
            "motion": (motion, None),
            "outside": (outside, None),
            "slack": (-self.slack_penalty * slack / self.slack_den * dt, None),
            "force_peak": (-self.force_penalty * peak * dt, None),
            "effort": (-self.effort_weight * effort * dt, None),
            "crash": (np.where(self.crashed, -self.crash_penalty, 0.0) if self.any_crashed
                      else np.zeros(self.n), None),
        }

    def _batch_terminated(self):
        return self.crashed.copy()

    def _batch_obs_values(self):  # _scenario_obs_values, in obs_fields order
        t = self.step_count * self.control_dt
        v = self.qvel
        out = self.obs  # the base divides it into a new array
        out[:, 0:2] = self.measured - self.nominal_start
        out[:, 2:4], out[:, 4:8], out[:, 8:12] = v[:, 0:2], self.forces, v[:, 2:6]
        out[:, 12:16], out[:, 16:20], out[:, 20] = self.classical, self.broken, self.sew
        since = t - self.t_break
        out[:, 21] = np.where(self.broke & (since > 0.0), since, 0.0)  # max(0.0, ...) if failed else 0.0
        out[:, 22] = np.hypot(v[:, 0], v[:, 1])
        out[:, 23] = t / self.duration
        return out

    def _batch_cost_terms(self, act):  # _scenario_cost_terms
        return {"crash": self.crashed.astype(float),
                "slack": ((self.slack > 0) & ~self.broken).any(axis=1).astype(float),
                "force_limit": (self.peak > self.f_max).any(axis=1).astype(float)}

    def _batch_info(self):  # _scenario_info
        return {"crash": self.crashed.copy(), "failed": self.broke.copy(),
                "cable_forces": self.forces.copy(), "apd_faulted": self.faulted.copy()}
