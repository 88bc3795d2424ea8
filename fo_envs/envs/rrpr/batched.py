"""ScaraIsoPath-v0 for N envs at once (``core.batched``): the native vector env's batches.

The array forms of ``ScaraIsoPathEnv``'s hooks, each the same arithmetic in the same order (the
comments name the hook).

Physics. The N arms are also one MuJoCo model (``combined_model``: each arm its own tree, with its
env's payload), whose one ``mj_step`` moves each arm exactly as its own model would, at about half
the cost, as long as no constraint is active: the only one is the quill's joint limit (its end
stops), and with it active the solver's rows of all arms are solved together and the bits differ.
So the combined model has no joint limits, and an arm whose quill may reach an end stop within the
period (a bound on its reach from its velocity and its force), or whose own model the combined
model does not reproduce, is stepped in its own model for that period and its state copied over.
An env's own data holds its state whenever the env is read (``_scatter`` steps the last substep
again in its own model, so that every derived quantity is the single env's too).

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

import copy
import functools

import mujoco
import numpy as np

from fo_envs.controllers.position_schemes import _solve, _solve1
from fo_envs.core.batched import BatchedScenario
from fo_envs.core.controlled_env import MJ_MAXVAL
from fo_envs.core.mjutil import physics_clock
from fo_envs.envs.rrpr.env import _E_SCALE, RrprSample
from fo_envs.envs.rrpr.model import Q3_RANGE, XML_PATH

#: ``_scenario_reward_terms``' divisor, as the env computes it (Python's ``**``: pow)
_E_SCALE_SQ = _E_SCALE**2


@functools.cache
def _gemv_by_columns(n: int) -> bool:
    """Whether ``w @ H`` with H (7, 4 n) gives in each column block what ``w @ h`` gives on that (7, 4)
    block alone (PDDController's half derivative), on random data here (the kernel's own rounding)."""
    rng = np.random.default_rng(0)
    if n > 1:
        for _ in range(50):
            w, h = rng.normal(size=7), rng.normal(size=(7, n, 4))
            full = (w @ h.reshape(7, 4 * n)).reshape(n, 4)
            if not all(np.array_equal(full[i], w @ np.ascontiguousarray(h[:, i])) for i in range(n)):
                return False
    return True


@functools.cache
def _template(n: int) -> mujoco.MjModel:
    """n copies of rrpr.xml's arm in one model, each its own tree, without joint limits (the quill's end
    stops: an arm near one is stepped in its own model)."""
    spec = mujoco.MjSpec()
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.timestep = 0.001
    for i in range(n):
        arm = mujoco.MjSpec.from_file(str(XML_PATH))
        for joint in arm.joints:
            joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        spec.worldbody.add_frame().attach_body(arm.body("link1"), f"arm{i}_", "")
    return spec.compile()


def combined_model(envs) -> tuple[mujoco.MjModel, np.ndarray]:
    """The envs' arms in one model (``_template``: arm i's qpos, qvel, ctrl at 4 i .. 4 i + 3, its site E
    the i-th), each with its env's payload, time step and gravity; and for each env whether its own model
    is one the combined model's arm does not reproduce (any other change: it is then stepped alone)."""
    n = len(envs)
    model = copy.deepcopy(_template(n))
    e0 = envs[0].mj_model
    model.opt.timestep, model.opt.gravity[:] = e0.opt.timestep, e0.opt.gravity
    alone = np.zeros(n, dtype=bool)
    for i, env in enumerate(envs):
        own = env.mj_model
        b = slice(1 + 4 * i, 5 + 4 * i)
        for name in ("body_mass", "body_ipos", "body_inertia"):  # the payload
            getattr(model, name)[b] = getattr(own, name)[1:]
        alone[i] = not _reproduces(model, own, i)
    mujoco.mj_setConst(model, mujoco.MjData(model))
    return model, alone


#: the fields of a body, joint and dof, actuator, site that the combined model's arm must share with
#: an env's own model (the quill's limit is checked against the pristine model)
_SAME = {"body": ("mass", "ipos", "inertia", "iquat", "pos", "quat"),
         "jnt": ("pos", "axis", "stiffness", "range"), "dof": ("damping", "armature", "frictionloss"),
         "actuator": ("gear", "gainprm", "biasprm", "ctrlrange", "ctrllimited", "forcerange", "forcelimited"),
         "site": ("pos",)}
_OPT = ("timestep", "integrator", "gravity", "wind", "magnetic", "density", "viscosity", "disableflags",
        "enableflags")


@functools.cache
def _pristine() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(XML_PATH))


def _reproduces(model: mujoco.MjModel, own: mujoco.MjModel, i: int) -> bool:
    first = {"body": 1 + 4 * i, "jnt": 4 * i, "dof": 4 * i, "actuator": 4 * i, "site": i}
    size = {"body": 4, "jnt": 4, "dof": 4, "actuator": 4, "site": 1}
    if (own.nbody, own.njnt, own.nu, own.nsite) != (5, 4, 4, 1):
        return False
    for kind, names in _SAME.items():
        rows, skip = slice(first[kind], first[kind] + size[kind]), 1 if kind == "body" else 0
        for name in names:
            if not np.array_equal(getattr(model, f"{kind}_{name}")[rows],
                                  getattr(own, f"{kind}_{name}")[skip:skip + size[kind]]):
                return False
    if any(not np.array_equal(getattr(model.opt, k), getattr(own.opt, k)) for k in _OPT):
        return False
    p = _pristine()
    return all(np.array_equal(getattr(own, k), getattr(p, k))
               for k in ("jnt_limited", "jnt_margin", "jnt_range"))


class ScaraIsoPathBatch(BatchedScenario):
    """N ``ScaraIsoPathEnv`` stepped together, bit for bit as each alone."""

    in_one_process = True  # one MuJoCo model steps the batch: no pickling, no pipe (docs/benchmark.md)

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
        self.by_columns = _gemv_by_columns(n)
        # MuJoCo's memory each env's step reads (live views, valid while each env's mj_data is)
        self.views = [(e._ctrl, e._warning_number, e.mj_data.qpos[e.arm._qsel],
                       e.mj_data.qvel[e.arm._vsel], e.mj_data.site_xpos[e.arm._site_e]) for e in envs]
        steps = int(max(max(e.n_steps for e in envs), 1))
        # the arms in one model; the quill's stroke and mass
        self.model, self.alone = combined_model(envs)
        self.data = mujoco.MjData(self.model)
        self.sub = e0.n_substeps
        self.stroke = tuple(float(v) for v in _pristine().jnt_range[2])  # an arm with another is alone
        self.m_quill = self.model.body_mass[3::4] + self.model.body_mass[4::4]  # links 3 and 4 of each arm
        self.gravity = float(np.abs(self.model.opt.gravity).sum())
        self.fresh = np.ones(n, dtype=bool)  # env i's own data holds its state
        # MuJoCo's clock after j physics steps from 0: an arm's own data time, set when it is stepped
        # alone again
        self.clock = physics_clock(steps * self.sub, e0.physics_dt)
        self.last_start = None  # the combined data at the start of the last substep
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
        self.rec_e, self.rec_u = np.zeros((n, steps, 3)), np.zeros((n, steps, 4))
        self.info_columns = {k: np.array([getattr(e, k) for e in envs], dtype=object)
                             for k in ("scheme", "gain_set")}
        super().__init__(envs)

    # ---- state ------------------------------------------------------------------------
    def _gather(self, i):
        env = self.envs[i]
        d = env.mj_data
        self.qt[i], self.qv[i], self.site[i] = self.views[i][2:]
        rows = slice(4 * i, 4 * i + 4)
        self.data.qpos[rows], self.data.qvel[rows] = self.qt[i], self.qv[i]
        self.data.qacc_warmstart[rows] = d.qacc_warmstart
        self.fresh[i] = True
        # the inputs no step of this env writes (the batch is rebuilt after anything that could); the
        # combined model has none: an env with some is stepped alone
        dot = mujoco.mju_dot
        f, x = d.qfrc_applied, d.xfrc_applied.ravel()
        self.inputs_fine[i] = dot(f, f) + dot(x, x) <= 0.5 * MJ_MAXVAL**2
        if f.any() or x.any():
            self.alone[i] = True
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
        d = env.mj_data
        if not self.fresh[i]:
            # the last substep again, in its own model from the combined model's state before it: its
            # state and every derived quantity (of that substep's stages) are then the single env's
            rows = slice(4 * i, 4 * i + 4)
            q, v, w = self.last_start
            d.qpos[:], d.qvel[:], d.qacc_warmstart[:] = q[rows], v[rows], w[rows]
            d.ctrl[:] = self.data.ctrl[rows]
            d.time = self.clock[int(self.step_count[i]) * self.sub - 1]
            mujoco.mj_step(env.mj_model, d)
            self.fresh[i] = True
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
        """The base's ``_advance_physics`` (the env does not override it) of every arm: those whose quill
        stays clear of its end stops over the period in the combined model, the others in their own
        (then the state is copied into the combined model), with ``ControlledEnv.step``'s checks: MuJoCo's
        warnings, then the state and inputs (``_state_fine``'s sound pre-check on the arrays;
        ``_state_problem`` decides when it fails). A warning of the combined model, or a non-finite arm
        in it, is not attributed: those arms' periods are stepped again in their own models."""
        self._batch_record(act, None)
        d, n = self.data, self.n
        q0, v0, w0 = d.qpos.copy(), d.qvel.copy(), d.qacc_warmstart.copy()
        # the quill's reach over the period, from |qacc_3| <= |tau_3| / m + |g| (its axis is the revolute
        # axes' direction: no coupling in M, no velocity term; m the mass of links 3 and 4), doubled
        dt = self.control_dt
        reach = dt * (np.abs(v0[2::4]) + dt * (2.0 * (np.abs(act[:, 2]) / self.m_quill + self.gravity) + 1.0))
        lo, hi = self.stroke
        alone = self.alone | ~((q0[2::4] - reach > lo + 1e-9) & (q0[2::4] + reach < hi - 1e-9))
        problems = {}
        if not alone.all():
            before = d.warning.number.tolist()
            d.ctrl[:] = act.ravel()
            if self.sub > 1:
                mujoco.mj_step(self.model, d, nstep=self.sub - 1)
            self.last_start = (d.qpos.copy(), d.qvel.copy(), d.qacc_warmstart.copy())  # for _scatter
            mujoco.mj_step(self.model, d)
            if d.warning.number.tolist() != before:
                alone = np.ones(n, dtype=bool)  # MuJoCo may have reset the combined data: restore it
                d.qpos[:], d.qvel[:], d.qacc_warmstart[:] = q0, v0, w0
            else:
                qt, qv = d.qpos.reshape(n, 4), d.qvel.reshape(n, 4)
                alone |= ~(np.isfinite(qt).all(axis=1) & np.isfinite(qv).all(axis=1))
        site = d.site_xpos.copy()
        for i in np.flatnonzero(alone).tolist():
            env = self.envs[i]
            ctrl, warnings, qpos, qvel, site_e = self.views[i]
            rows = slice(4 * i, 4 * i + 4)
            od = env.mj_data
            if not self.fresh[i]:  # its own data holds an older state: the period's start
                qpos[:], qvel[:], od.qacc_warmstart[:] = q0[rows], v0[rows], w0[rows]
                od.time = self.clock[int(self.step_count[i]) * self.sub]
            before = warnings.tolist()
            ctrl[:] = act[i]
            mujoco.mj_step(env.mj_model, od, nstep=env.n_substeps)
            d.qpos[rows], d.qvel[rows], d.qacc_warmstart[rows] = qpos, qvel, od.qacc_warmstart
            site[i] = site_e
            if warnings.tolist() != before:
                cause = env._warning_problem(np.array(before)[env._DIVERGENCE_WARNINGS])
                if cause is not None:
                    problems[i] = cause
        self.fresh = alone  # the arms stepped alone: their own data holds the state
        self.qt, self.qv, self.site = d.qpos.reshape(n, 4).copy(), d.qvel.reshape(n, 4).copy(), site
        # |ctrl| <= command_limit (the applied command was clipped at it), the other inputs as gathered
        fine = (np.isfinite(self.qt).all(axis=1) & np.isfinite(self.qv).all(axis=1) & self.inputs_fine
                & ((act * act).sum(axis=1) <= 0.5 * MJ_MAXVAL**2))
        for i in np.flatnonzero(~fine).tolist():
            if i not in problems:  # an arm that is not fine was stepped alone (above)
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
                if env.sensor_noise_std > 0 and i not in self.failed:  # the single env draws none then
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
                # (an env whose physics went wrong has no command: its row is left at zero)
                e = np.stack([np.zeros(4) if i in self.failed else _solve(jac[i], me[i]) for i in range(n)])
        elif self.scheme == "joint":
            e = np.stack([np.zeros(4) if i in self.failed
                          else env.arm.inverse_kinematics(x_d[i], env.elbow) - q[i]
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

