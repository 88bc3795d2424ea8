"""CableAnkleRehab-v0 for N envs at once (``core.batched``): the native vector env's batches.

The array forms of ``CableAnkleRehabEnv``'s hooks, each the same arithmetic in the same order (the
comments name the hook). Each env keeps its own MuJoCo model and data (the ball joint's cone limit
is a constraint: one model of N feet would not step each foot as its own model does), stepped with
its own ``mj_step``; the batch writes the patient's moment (the env's ``step``) and the command into
each env's data and reads the state back from views made once.

The device's kinematics and statics (eqs. 2, 5-7) are small matrix products, solves and an SVD:
NumPy's stacked ``matmul``, its stacked einsum and its stacked LAPACK gufuncs (``solve``, ``svd``,
``lstsq``) call, for each item of the stack, the very BLAS/LAPACK routine with the very shapes and
strides the env's unstacked call makes, so each row is the env's result bit for bit (the strides
matter: BLAS takes another path, with other rounding, on another layout; each array handed to a
product is made with the env's layout). tests/envs/test_ankle_batched.py holds them against
``rotation``, ``structure_matrices``, ``cable_lengths``, ``statics``. The scalar arithmetic the env
writes out in Python floats (``structure_matrices``' cables, ``_cross``, the PID, a ``Patient``) is
the same IEEE operations element-wise. What stays per env: the exercise and a patient that is not a
``Patient`` (any callable), the lookups in the env's caches (plans and cable lengths of poses seen
before; new ones are computed stacked and put there, as the env's call would), a plan without force
closure (the env's linear program), a passive stiffness's moment (SciPy), MuJoCo's
``mj_rnePostConstraint`` (the ankle reaction), the sensor noise from the env's generator.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from fo_envs.core.batched import BatchedScenario
from fo_envs.core.floats import square_as_pow
from fo_envs.envs.ankle.env import _DEG, CableMeasurement, Patient, SafetySample
from fo_envs.envs.ankle.model import _RX0, _RY0, passive_moment

_Z = np.array([0.0, 0.0, 1.0])
#: the cross product's index pattern: (a x b)_j = a_next(j) b_prev(j) - a_prev(j) b_next(j)
_NEXT, _PREV = [1, 2, 0], [2, 0, 1]
#: the samples' columns (``_scenario_record``): t, q, q_ref, T, T ideal, load, load ideal, l, l_des, m, u
N_SAMPLE = 32


#: what a row left out (an env whose physics went wrong) gets
_NO_PLAN = {"tensions": np.zeros(4), "ankle_load": 0.0}
_NO_LENGTHS = np.zeros(4)


def _row_bytes(x: np.ndarray) -> list[bytes]:
    """``x[i].tobytes()`` of each row of a float array (N, k): slices of one ``tobytes``."""
    x = np.ascontiguousarray(x, dtype=float)
    b, w = x.tobytes(), x.shape[1] * 8
    return [b[j:j + w] for j in range(0, len(b), w)]


# ---- the model's functions on stacks of poses (model.py), row by row the same numbers -----------
def _rot(c, s, which: str) -> np.ndarray:
    """``model._rz`` / ``_ry`` / ``_rx`` of K angles, from their cosines and sines: (K, 3, 3)."""
    k = c.shape[0]
    out = np.zeros((k, 3, 3))
    if which == "z":
        out[:, 0, 0], out[:, 0, 1], out[:, 1, 0], out[:, 1, 1], out[:, 2, 2] = c, -s, s, c, 1.0
    elif which == "y":
        out[:, 0, 0], out[:, 0, 2], out[:, 1, 1], out[:, 2, 0], out[:, 2, 2] = c, s, 1.0, -s, c
    else:
        out[:, 0, 0], out[:, 1, 1], out[:, 1, 2], out[:, 2, 1], out[:, 2, 2] = 1.0, c, -s, s, c
    return out


def rotations(q: np.ndarray, rate: bool = False):
    """``rotation(*q[i])`` for each row (K, 3) of angles, and with ``rate`` also
    ``rotation_and_rate_matrix``'s E: the same products (Rz Ry) Rx, each a stacked matmul."""
    phi, theta, alpha = q[:, 0], q[:, 1], q[:, 2]
    rz = _rot(np.cos(alpha), np.sin(alpha), "z")
    rzy = rz @ _rot(np.cos(phi), np.sin(phi), "y")
    r = rzy @ _rot(np.cos(theta), np.sin(theta), "x")
    if not rate:
        return r
    e = np.empty_like(r)  # model._rate_columns(rz @ _RY0 @ _RX0, rzy @ _RX0)
    e[:, :, 0], e[:, :, 1], e[:, :, 2] = (rz @ _RY0 @ _RX0)[:, :, 1], (rzy @ _RX0)[:, :, 0], _Z
    return r, e


def angles_from_rotations(r: np.ndarray) -> np.ndarray:
    """``angles_from_rotation`` of each (3, 3) of r (K, 3, 3): (K, 3). The env's scalar comparison
    selects what np.clip gives (a NaN kept)."""
    out = np.empty((r.shape[0], 3))
    out[:, 0] = -np.arcsin(np.clip(r[:, 2, 0], -1.0, 1.0))
    out[:, 1] = np.arctan2(r[:, 2, 1], r[:, 2, 2])
    out[:, 2] = np.arctan2(r[:, 1, 0], r[:, 0, 0])
    return out


def _mv(a: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``a[i] @ v[i]`` of each row: the env's matrix-vector products (a gemv per item)."""
    return (a @ v[:, :, None])[:, :, 0]


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a[i] @ b[i]`` (= ``a[i].dot(b[i])``) of 3- or 4-vectors: a BLAS dot per item."""
    return (a[:, None, :] @ b[:, :, None])[:, 0, 0]


def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``model._cross`` of each row: the same products and differences."""
    out = np.empty(a.shape)  # C-ordered (see structure_matrices)
    np.subtract(a[:, _NEXT] * b[:, _PREV], a[:, _PREV] * b[:, _NEXT], out=out)
    return out


def _solve(e: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.linalg.solve(e[i], b[i])`` of each row (its gufunc for a vector right-hand side, stacked)."""
    with np.errstate(call=_singular, invalid="call", over="ignore", divide="ignore", under="ignore"):
        return np.linalg._umath_linalg.solve1(e, b, signature="dd->d")


def _singular(err, flag):
    raise np.linalg.LinAlgError("Singular matrix")


def cable_lengths(const: np.ndarray, shank: np.ndarray, foot: np.ndarray, r: np.ndarray) -> np.ndarray:
    """``AnkleGeometry.cable_lengths`` of each row: (K, 4). ``const`` is each geometry's
    ``(a * a).sum(1) + (b * b).sum(1)`` (computed on the env's own arrays); the stacked einsum sums
    each row's 3 products as the env's einsum does (not left to right: the test holds it)."""
    return np.sqrt(const - 2.0 * np.einsum("kij,kij->ki", shank, foot @ r.transpose(0, 2, 1)))


def structure_matrices(foot: np.ndarray, shank: np.ndarray, r: np.ndarray):
    """``AnkleGeometry.structure_matrices`` of each row: (P^T, Q^T), (K, 3, 4) each, each item with
    the env's strides (the transpose of a C-ordered (4, 3)), so that later products on them are
    the env's calls. ``foot``, ``shank``: (K, 4, 3)."""
    arm = foot @ r.transpose(0, 2, 1)
    v = arm - shank
    sq = v * v
    p = v / np.sqrt(sq[:, :, 0] + sq[:, :, 1] + sq[:, :, 2])[:, :, None]  # C-ordered, as v
    # (y pz - z py, z px - x pz, x py - y px) of each cable, written into a C-ordered array: the
    # layout of a product of fancy-indexed operands is not, and BLAS's path (so its rounding) on
    # Q^T depends on the strides
    q = np.empty(v.shape)
    np.subtract(arm[:, :, _NEXT] * p[:, :, _PREV], arm[:, :, _PREV] * p[:, :, _NEXT], out=q)
    return p.transpose(0, 2, 1), q.transpose(0, 2, 1)


def external_wrenches(com, mass, stiffness, r, moment):
    """``CableAnkle.external_wrench`` of each row (weight, patient moment, passive stiffness):
    (F_ext, M_ext), (K, 3) each. ``stiffness`` (K,) is the device's; a non-zero one is the env's
    ``passive_moment`` (SciPy's rotation vector) of that row."""
    f = mass[:, None] * np.array([0.0, 0.0, -9.81])  # gravity_wrench: foot_mass * g
    m = _cross_rows(_mv(r, com), f)
    passive = np.zeros(m.shape)
    if stiffness.any():
        for i in np.flatnonzero(stiffness != 0.0):
            passive[i] = passive_moment(r[i], float(stiffness[i]))
    return f, m + moment + passive


def _lstsq_failed(err, flag):
    raise np.linalg.LinAlgError("SVD did not converge in Linear Least Squares")


def statics(pt, qt, f_ext, m_ext, floor):
    """``AnkleGeometry.statics`` (objective ``ankle_load``) of each row: a dict of arrays as the env's
    dict of each row holds, and ``feasible`` (K,): the rows without force closure are the env's own
    call (its linear program), which the caller makes."""
    rcond = np.finfo(float).eps * 4  # lstsq's default for a 3 x 4 matrix
    # np.linalg.lstsq's own call (its errors as it raises them)
    with np.errstate(call=_lstsq_failed, invalid="call", over="ignore", divide="ignore", under="ignore"):
        t0 = np.linalg._umath_linalg.lstsq(qt, m_ext[:, :, None], rcond, signature="ddd->ddid")[0][:, :, 0]
        t0 = t0.copy()
    n = np.linalg.svd(qt)[2][:, -1]  # _null_vector, its sign by the sum (4 terms left to right)
    s = n[:, 0] + n[:, 1] + n[:, 2] + n[:, 3]
    n = np.where((s >= 0)[:, None], n, -n)
    feasible = (n > 1e-9).all(axis=1)
    lam = np.max((floor[:, None] - t0) / n, axis=1)
    a, c = _mv(pt, t0) - f_ext, _mv(pt, n)
    x = -_dot(a, c) / _dot(c, c)
    lam = np.where(x > lam, x, lam)  # Python's max(lam, x): lam unless x is larger
    t = t0 + lam[:, None] * n
    f_r = _mv(pt, t) - f_ext
    res = _mv(qt, t) - m_ext
    return {"tensions": t, "reaction": f_r, "ankle_load": np.sqrt(_dot(f_r, f_r)),
            "moment_residual": np.sqrt(_dot(res, res))}, feasible


class CableAnkleRehabBatch(BatchedScenario):
    """N ``CableAnkleRehabEnv`` stepped together, bit for bit as each alone."""

    def __init__(self, envs):
        e0 = envs[0]
        n = len(envs)
        col = lambda f: np.array([f(e) for e in envs])  # noqa: E731
        self.mode = e0.mode
        self.foot = col(lambda e: e.geometry.foot_points)
        self.shank = col(lambda e: e.geometry.shank_points)
        self.com = col(lambda e: e.geometry.foot_com)
        sq = lambda a: (a * a).sum(1)  # noqa: E731
        self.len_const = col(lambda e: sq(e.geometry.shank_points) + sq(e.geometry.foot_points))
        self.mass = col(lambda e: e.geometry.foot_mass)
        self.stiffness = col(lambda e: e.device.ankle_stiffness)
        self.cable_k = col(lambda e: e.device.cable_stiffness)
        self.radius = col(lambda e: e.device.pulley_radius)
        self.floor = col(lambda e: e.tension_floor)
        self.kp, self.ki, self.kd = (col(lambda e, k=k: getattr(e.pid, k)) for k in ("kp", "ki", "kd"))
        self.pid_dt = col(lambda e: e.pid.dt)
        self.feedforward = e0.feedforward
        self.resistance = col(lambda e: e.resistance_moment)
        self.rom_lo, self.rom_hi = col(lambda e: e.rom[:, 0]), col(lambda e: e.rom[:, 1])
        self.load_limit = col(lambda e: e.ankle_load_limit)
        self.tension_limit = col(lambda e: e.tension_limit)
        self.limit_penalty, self.rom_penalty = col(lambda e: e.limit_penalty), col(lambda e: e.rom_penalty)
        self.effort_weight = col(lambda e: e.effort_weight)
        self.terminate_on_rom = col(lambda e: e.terminate_on_rom)
        self.noise = col(lambda e: e.sensor_noise_std)
        self.noise_rows = np.flatnonzero(self.noise > 0).tolist()
        ad = [e.admittance for e in envs]
        self.adm_deadband, self.adm_damping = col(lambda e: e.admittance.deadband), col(
            lambda e: e.admittance.damping)
        self.adm_lower = np.array([np.broadcast_to(np.asarray(a.lower, float), 3) for a in ad])
        self.adm_upper = np.array([np.broadcast_to(np.asarray(a.upper, float), 3) for a in ad])
        self.adm_dt = col(lambda e: e.admittance.dt)
        # views of each env's MuJoCo data, made once (each ``data.<name>`` builds a new array)
        self.views = []
        for e in envs:
            d, foot = e.ankle.data, e.ankle.foot_body
            self.views.append((d.xmat[foot], d.qvel[:3], d.ten_length[:4], d.actuator_force[:4],
                               d.xfrc_applied[foot, 3:], d.cfrc_int[foot, 3:]))
        # the controller's memory and the latest sample (see _gather)
        self.integral, self.prev, self.t_plan_prev = np.zeros((n, 4)), np.zeros((n, 4)), np.zeros((n, 4))
        self.has_prev = np.zeros(n, dtype=bool)
        self.m_plan, self.adm_q, self.adm_rate = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
        self.rom_exit = np.full(n, np.nan)
        self.has_rom_exit = np.zeros(n, dtype=bool)
        self.m_angles, self.m_rates = np.zeros((n, 3)), np.zeros((n, 3))
        self.m_lengths, self.m_tensions = np.zeros((n, 4)), np.zeros((n, 4))
        self.m_load, self.m_moment_a, self.m_moment = np.zeros(n), np.zeros((n, 3)), np.zeros((n, 3))
        self.s_load, self.s_tmax, self.s_tmin = np.zeros(n), np.zeros(n), np.zeros(n)
        self.s_out = np.zeros(n, dtype=bool)
        self.s_angles, self.s_tensions = np.zeros((n, 3)), np.zeros((n, 4))
        self.q_ref_now = np.zeros((n, 3))
        self.l_ref_now = np.zeros((n, 4))
        self.duration = np.zeros(n)
        cap = int(max(e.n_steps for e in envs))
        self.rec_e, self.rec_u = np.zeros((n, cap, 3)), np.zeros((n, cap, 4))
        self.rec_s = np.zeros((n, cap, N_SAMPLE))
        # the patient (a ``Patient``'s fields; ``p_custom``: another callable, called per env)
        self.p_custom, self.p_intent, self.p_tremor, self.p_spasm = (
            np.zeros(n, dtype=bool) for _ in range(4))
        self.p_moment, self.extra = np.zeros((n, 3)), np.zeros((n, 3))
        self.p_gain, self.p_imax, self.p_amp, self.p_hz, self.p_st, self.p_sd, self.p_sm = (
            np.zeros(n) for _ in range(7))
        super().__init__(envs)

    # ---- state ------------------------------------------------------------------------
    def _grow(self, cap: int) -> None:
        if cap > self.rec_e.shape[1]:
            pad = lambda a: np.concatenate([a, np.zeros((a.shape[0], cap - a.shape[1], a.shape[2]))], 1)  # noqa: E731
            self.rec_e, self.rec_u, self.rec_s = pad(self.rec_e), pad(self.rec_u), pad(self.rec_s)

    def _gather(self, i):
        env = self.envs[i]
        self._grow(env.n_steps)
        p = env.pid
        self.integral[i] = p.integral
        self.has_prev[i] = p._prev is not None
        self.prev[i] = 0.0 if p._prev is None else p._prev
        self.t_plan_prev[i] = env._t_plan_prev
        self.m_plan[i] = env._m_plan
        self.adm_q[i], self.adm_rate[i] = env.admittance.q, env.admittance.rate
        self.has_rom_exit[i] = env.rom_exit_time is not None
        self.rom_exit[i] = np.nan if env.rom_exit_time is None else env.rom_exit_time
        m, s = env.measurement, env.safety
        self.m_angles[i], self.m_rates[i], self.m_lengths[i], self.m_tensions[i] = (
            m.angles, m.rates, m.lengths, m.tensions)
        self.m_load[i], self.m_moment_a[i], self.m_moment[i] = m.ankle_load, m.moment_frame_a, m.moment
        self.s_load[i], self.s_tmax[i], self.s_tmin[i], self.s_out[i] = (
            s.ankle_load, s.tension_max, s.tension_min, s.out_of_rom)
        self.s_angles[i], self.s_tensions[i] = s.angles, s.tensions
        self.duration[i] = env.duration
        p = env.patient  # this episode's (the benchmark draws one at reset)
        self.p_custom[i] = type(p) is not Patient
        if not self.p_custom[i]:
            self.p_moment[i], self.p_gain[i], self.p_imax[i] = p.moment, p.intent_gain, p.intent_max
            self.p_intent[i], self.p_tremor[i] = bool(p.intent_gain), bool(p.tremor_amplitude)
            self.p_amp[i], self.p_hz[i] = p.tremor_amplitude, p.tremor_hz
            self.p_spasm[i] = p.spasm_time is not None
            self.p_st[i] = 0.0 if p.spasm_time is None else p.spasm_time
            self.p_sd[i], self.p_sm[i] = p.spasm_duration, p.spasm_moment
        self.extra[i] = env.extra_patient_moment
        _, e, u = env.metrics.arrays()
        k = len(e)
        self.rec_e[i, :k], self.rec_u[i, :k] = e, u
        if k:
            self.rec_s[i, :k] = np.array(env._samples)

    def _scatter(self, i):
        env = self.envs[i]
        p = env.pid
        p.integral = self.integral[i].copy()
        p._prev = self.prev[i].copy() if self.has_prev[i] else None
        env._t_plan_prev = self.t_plan_prev[i].copy()
        env._m_plan = self.m_plan[i].copy()
        env.admittance.q, env.admittance.rate = self.adm_q[i].copy(), self.adm_rate[i].copy()
        env.rom_exit_time = float(self.rom_exit[i]) if self.has_rom_exit[i] else None
        env.measurement = CableMeasurement(
            angles=self.m_angles[i].copy(), rates=self.m_rates[i].copy(), lengths=self.m_lengths[i].copy(),
            tensions=self.m_tensions[i].copy(), ankle_load=float(self.m_load[i]),
            moment_frame_a=self.m_moment_a[i].copy(), moment=self.m_moment[i].copy())
        env.safety = SafetySample(
            ankle_load=float(self.s_load[i]), tension_max=float(self.s_tmax[i]),
            tension_min=float(self.s_tmin[i]), out_of_rom=bool(self.s_out[i]),
            angles=self.s_angles[i].copy(), tensions=self.s_tensions[i].copy())
        k = int(self.step_count[i])
        env.metrics.load(np.arange(k) * self.control_dt, self.rec_e[i, :k], self.rec_u[i, :k])
        env._samples = list(self.rec_s[i, :k].copy())

    # ---- per env: what only the env computes -----------------------------------------------
    def _times(self, steps) -> list[float]:
        """``env.time`` of each env at these step counts (an int times control_dt, as Python does)."""
        dt = self.control_dt
        return [k * dt for k in steps.tolist()]

    def _references(self, t: list[float]) -> np.ndarray:
        """``_reference_now()`` of each env at its time t (the admittance's, in cooperative mode)."""
        if self.mode == "cooperative":
            return self.adm_q.copy()
        return np.array([env._exercise_at(ti)[0] for env, ti in zip(self.envs, t, strict=True)])

    def _plans(self, rows, q: np.ndarray, m: np.ndarray) -> tuple:
        """``_planned(q[i], m[i])`` of the envs ``rows``: (tensions, ankle loads). A plan in the env's
        cache is taken from it; the others are computed stacked (``statics``) and put in the cache,
        as the env's call would; a pose without force closure is the env's own call."""
        plans, missing, keys = [_NO_PLAN] * self.n, [], {}
        qb, mb = _row_bytes(q), _row_bytes(m)  # q[i].tobytes(), m[i].tobytes()
        for i in rows:
            env = self.envs[i]
            key = (qb[i], mb[i], env.tension_floor)
            hit = env._plan_memo.get(key)
            if hit is None:
                missing.append(i)
                keys[i] = key
            else:
                plans[i] = hit
        if missing:
            idx = np.array(missing)
            ri = rotations(q[idx])
            pt, qt = structure_matrices(self.foot[idx], self.shank[idx], ri)
            f, mm = external_wrenches(self.com[idx], self.mass[idx], self.stiffness[idx], ri, m[idx])
            out, feasible = statics(pt, qt, f, mm, self.floor[idx])
            for j, i in enumerate(missing):
                env = self.envs[i]
                if feasible[j]:
                    plan = {"tensions": out["tensions"][j].copy(), "reaction": out["reaction"][j].copy(),
                            "ankle_load": float(out["ankle_load"][j]), "feasible": True,
                            "moment_residual": float(out["moment_residual"][j])}
                    env._plan_memo.put(keys[i], plan)
                else:  # the linear program of _cone_solution: the env's own call
                    plan = env._planned(q[i], m[i])
                plans[i] = plan
        return np.array([p["tensions"] for p in plans]), np.array([p["ankle_load"] for p in plans])

    def _pose_lengths(self, rows, q: np.ndarray) -> np.ndarray:
        """``_pose_lengths(q[i])`` of each env: from its cache, else computed stacked and put in it."""
        out, missing = [_NO_LENGTHS] * self.n, []
        qb = _row_bytes(q)
        for i in rows:
            hit = self.envs[i]._pose_memo.get(qb[i])
            if hit is None:
                missing.append(i)
            else:
                out[i] = hit
        if missing:
            idx = np.array(missing)
            lengths = cable_lengths(self.len_const[idx], self.shank[idx], self.foot[idx], rotations(q[idx]))
            for j, i in enumerate(missing):
                out[i] = lengths[j].copy()
                self.envs[i]._pose_memo.put(qb[i], out[i])
        return np.array(out)

    def _patient_moments(self, t: list[float], phi: np.ndarray, phi_ex: np.ndarray) -> np.ndarray:
        """``patient_moment(t)`` of each env: ``Patient.__call__`` on arrays (each disturbance added
        only where the env's patient has it, as its ``if`` does), a patient of another kind the env's
        own call; plus ``extra_patient_moment``."""
        m = self.p_moment.copy()
        m1 = m[:, 1]
        if self.p_intent.any():
            x = np.clip(self.p_gain * (phi_ex - phi), -self.p_imax, self.p_imax)
            m1 = np.where(self.p_intent, m1 + x, m1)
        tt = np.array(t)
        if self.p_tremor.any():  # 2 pi f t, left to right as the env writes it
            m1 = np.where(self.p_tremor, m1 + self.p_amp * np.sin(2 * np.pi * self.p_hz * tt), m1)
        if self.p_spasm.any():
            on = self.p_spasm & (self.p_st <= tt) & (tt < self.p_st + self.p_sd)
            m1 = np.where(on, m1 + self.p_sm, m1)
        m[:, 1] = m1
        if self.p_custom.any():
            for i in np.flatnonzero(self.p_custom).tolist():
                m[i] = self.envs[i].patient(t[i], phi[i], phi_ex[i])
        return m + self.extra

    def _reactions(self, rows) -> np.ndarray:
        """``ankle.ankle_reaction()`` of each env: MuJoCo's mj_rnePostConstraint on its data."""
        out = np.zeros((self.n, 3))
        for i in rows:
            env = self.envs[i]
            mujoco.mj_rnePostConstraint(env.mj_model, env.mj_data)
            out[i] = self.views[i][5]
        return out

    # ---- the hooks ----------------------------------------------------------------------
    def _batch_advance(self, act):
        """The env's ``step`` (the patient's moment at t_k, held over the period), then the base's
        ``_advance_physics`` (the sample at t_k, then ``mj_step`` of the control period) of each env,
        with the base's divergence checks per env."""
        n, rows = self.n, range(self.n)
        t = self._times(self.step_count)
        xmat = np.array([v[0] for v in self.views]).reshape(n, 3, 3)
        q = angles_from_rotations(xmat)  # ankle.angles()
        q_ex = np.array([env._exercise_at(ti)[0] for env, ti in zip(self.envs, t, strict=True)])
        m_pat = self._patient_moments(t, q[:, 0], q_ex[:, 0])
        for i in rows:
            self.views[i][4][:] = m_pat[i]  # ankle.set_patient_moment(patient_moment(t))
        # _scenario_record(u, t_k)
        q_ref = self.adm_q.copy() if self.mode == "cooperative" else q_ex  # _reference_now()
        tensions = -np.array([v[3] for v in self.views])
        f_r = self._reactions(rows)
        ideal_t, ideal_load = self._plans(rows, q_ref, m_pat)
        k, at = self.step_count, np.arange(n)
        self.rec_e[at, k] = q_ref - q
        self.rec_u[at, k] = tensions * self.radius[:, None]  # motor_torques
        self.rec_s[at, k] = np.concatenate([
            np.array(t)[:, None], q, q_ref, tensions, ideal_t, np.sqrt(_dot(f_r, f_r))[:, None],
            ideal_load[:, None], np.array([v[2] for v in self.views]), self._pose_lengths(rows, q_ref), m_pat,
            act], axis=1)
        return self._step_own_models(act)

    def _batch_classical_command(self):
        """``_scenario_classical_command``: ``_measure``, ``_safety_sample``, the reference (the
        exercise, or the admittance in cooperative mode), the plan and the PID of eq. (8). The envs
        whose physics went wrong (already finished) are left out of every per-env call."""
        n = self.n
        rows = [i for i in range(n) if i not in self.failed]
        t = self._times(self.step_count)
        dt = self.control_dt
        xmat = np.array([v[0] for v in self.views]).reshape(n, 3, 3)
        qvel = np.array([v[1] for v in self.views])
        if self.failed:  # harmless numbers for the rows whose results are not used
            bad = list(self.failed)
            xmat[bad], qvel[bad] = np.eye(3), 0.0
        # _measure
        q = angles_from_rotations(xmat)
        omega = _mv(xmat, qvel)
        lengths = np.array([v[2] for v in self.views])
        for i in self.noise_rows:
            if i not in self.failed:
                env = self.envs[i]
                lengths[i] = lengths[i] + env.np_random.normal(0.0, env.sensor_noise_std, 4)
        tensions = -np.array([v[3] for v in self.views])
        r, e = rotations(q, rate=True)
        pt, qt = structure_matrices(self.foot, self.shank, r)
        f_w, m_model = external_wrenches(self.com, self.mass, self.stiffness, r, np.zeros((n, 3)))
        m_a = _mv(qt, tensions) - m_model
        f_r = _mv(pt, tensions) - f_w
        e_bad = e
        if self.failed:
            e_bad = e.copy()
            e_bad[list(self.failed)] = np.eye(3)
        self.m_angles, self.m_lengths, self.m_tensions = q, lengths, tensions
        self.m_rates = _solve(e_bad, omega)
        self.m_load = np.sqrt(_dot(f_r, f_r))
        self.m_moment_a, self.m_moment = m_a, _mv(e.transpose(0, 2, 1), m_a)
        # _safety_sample (the true angles and tensions; NaN angles are inside)
        fr = self._reactions(rows)
        self.s_load = np.sqrt(_dot(fr, fr))
        self.s_out = ((q < self.rom_lo) | (q > self.rom_hi)).any(axis=1)
        # Python's max and min of each env's 4 tensions, as the env takes them (the first of equal
        # values: 0.0 or -0.0); numpy's, which propagate a NaN, if there is one
        tl = tensions.tolist()
        if math.isnan(sum(map(sum, tl))):
            tmax = [float(np.max(x)) if math.isnan(sum(x)) else max(x) for x in tl]
            tmin = [float(np.min(x)) if math.isnan(sum(x)) else min(x) for x in tl]
        else:
            tmax, tmin = list(map(max, tl)), list(map(min, tl))
        self.s_tmax, self.s_tmin = np.array(tmax), np.array(tmin)
        self.s_angles, self.s_tensions = q, tensions
        if self.s_out.any():  # rom_exit_time: the first sample out of the range of motion
            self.rom_exit = np.where(self.s_out & ~self.has_rom_exit, np.array(t), self.rom_exit)
            self.has_rom_exit = self.has_rom_exit | self.s_out
        if self.mode == "cooperative":  # AdmittanceReference.update, then the low-passed moment
            mm = self.m_moment
            mm = np.sign(mm) * np.maximum(np.abs(mm) - self.adm_deadband[:, None], 0.0)
            rate = mm / self.adm_damping[:, None]
            q_new = np.clip(self.adm_q + rate * self.adm_dt[:, None], self.adm_lower, self.adm_upper)
            self.adm_rate = (q_new - self.adm_q) / self.adm_dt[:, None]
            self.adm_q = q_new
            q_ref = q_new.copy()
            q_next = q_ref + self.adm_rate * dt
            w = dt / (0.05 + dt)
            self.m_plan = (1 - w) * self.m_plan + w * m_a
            m_plan = self.m_plan
        else:
            q_ref = self._references(t)
            q_next = self._references([ti + dt for ti in t])
            m_plan = self.resistance
        self.q_ref_now = q_ref
        l_des, l_next = self._pose_lengths(rows, q_ref), self._pose_lengths(rows, q_next)
        self.l_ref_now = l_des
        t_next, _ = self._plans(rows, q_next, m_plan)
        stretch = (t_next - self.t_plan_prev) / self.cable_k[:, None]
        self.t_plan_prev = t_next
        # CableLengthPID.command
        err = l_des - lengths
        de = (err - self.prev) / self.pid_dt[:, None]
        if not self.has_prev.all():  # the first sample after a reset: no derivative
            de = np.where(self.has_prev[:, None], de, 0.0)
        self.prev, self.has_prev = err, np.ones(n, dtype=bool)
        u = self.kp[:, None] * err + self.ki[:, None] * self.integral + self.kd[:, None] * de
        self.integral = self.integral + err * self.pid_dt[:, None]
        if self.feedforward:
            u = u + (l_next - l_des - stretch) / dt
        return u

    def _batch_reward_terms(self, act):
        dt = self.control_dt
        e = (self.q_ref_now - self.s_angles) / _DEG
        x = self.s_tensions * self.radius[:, None] / 0.5  # motor_torques(s.tensions) / 0.5
        effort = x[:, 0] * x[:, 0] + x[:, 1] * x[:, 1] + x[:, 2] * x[:, 2] + x[:, 3] * x[:, 3]
        w = self.limit_penalty
        load = -w * (self.s_load / self.load_limit - 1.0) * dt
        tension = -w * (self.s_tmax / self.tension_limit - 1.0) * dt
        terms = {
            "tracking": (-_dot(e, e) * dt, None),
            "effort": (-self.effort_weight * effort * dt, None),
            "ankle_load": (np.where(self.s_load > self.load_limit, load, 0.0), None),
            "tension": (np.where(self.s_tmax > self.tension_limit, tension, 0.0), None),
        }
        if self.mode == "resistive":  # a NumPy scalar's ** 2: pow
            terms["resistance"] = (-square_as_pow((self.m_moment[:, 0] - self.resistance[:, 1]) / 0.5) * dt,
                                   None)
        now = self.step_count * dt
        terms["rom"] = (np.where(self.has_rom_exit & (self.rom_exit == now), -self.rom_penalty, 0.0), None)
        return terms

    def _batch_terminated(self):
        return self.terminate_on_rom & self.has_rom_exit

    def _batch_obs_values(self):
        m, q_ref = self, self.q_ref_now
        t = self.step_count * self.control_dt
        return np.concatenate([q_ref - m.m_angles, m.m_angles, m.m_rates, self.l_ref_now - m.m_lengths,
                               m.m_tensions, self.classical, m.m_load[:, None], m.m_moment, q_ref[:, :1],
                               (t / self.duration)[:, None]], axis=1)

    def _batch_cost_terms(self, act):
        return {"ankle_load": (self.s_load > self.load_limit).astype(float),
                "tension_limit": (self.s_tmax > self.tension_limit).astype(float),
                "slack": (self.s_tmin <= 0.0).astype(float),
                "rom": self.s_out.astype(float)}

    def _batch_info(self):
        return {"ankle_load": self.s_load.copy(), "tension_max": self.s_tmax.copy(),
                "rom_violation": self.has_rom_exit.copy(), "tensions": self.s_tensions.copy()}
