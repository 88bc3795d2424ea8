"""The batched 3-PUU (fo_envs.envs.puu.batched): the native vector env's batches step N robots at once,
and every env of the batch is the single env of its seed, bit for bit, in every field of every step
(observations, rewards, flags, the whole infos, the state an env shows afterwards)."""

from __future__ import annotations

from functools import partial

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from numpy.linalg import _umath_linalg

from fo_envs.envs.puu.batched import PuuContactBatch, _dot, _matvec, reference_table
from fo_envs.envs.puu.env import PuuContactEnv
from fo_envs.registry import register_all
from tests.core.test_vector import _assert_infos_equal
from tests.envs.batched_checks import (
    bits_equal,
    check_fallback,
    run_equal_ends,
    vector_and_sync,
)

register_all()

ID = "fo_envs/PuuContact-v0"
#: short episodes (0.2 s = 40 steps) so that the runs cross several episode ends; residual actions of
#: 1.5 reach the clip at +-1, direct ones the whole command range (and a force_limit's saturation)
CASES = {
    "paper": dict(duration=0.2, t_ramp=0.1, t_stop=0.05),
    "benchmark": dict(task="benchmark"),
    "direct, saturated": dict(duration=0.15, action_mode="direct", force_limit=60.0),
    "C, velocity, noise": dict(case="C", duration=0.1, error_derivative="velocity", sensor_noise_std=1e-4,
                               controller="kdhdc"),
    "contact": dict(case="contact", duration=0.3, t_ramp=0.1, t_stop=0.05),
}


_pair = partial(vector_and_sync, ID)  # (n, autoreset mode, **keywords)


_run_equal = run_equal_ends


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_batch_equals_single_envs(case, mode, monkeypatch):
    kw = CASES[case]
    native, sync = _pair(4, mode, **kw)
    batched_steps = []
    step = PuuContactBatch.step
    monkeypatch.setattr(PuuContactBatch, "step", lambda self, a: batched_steps.append(1) or step(self, a))
    try:
        batch = native.unwrapped._batches[0].venv
        assert batch.batched is PuuContactBatch
        n_steps = 60 if case == "benchmark" else 90
        ended = _run_equal(native, sync, n_steps, seed=3)
        if case != "benchmark":  # the benchmark's episodes last 4-8 s
            assert ended >= 4, "the run should cross episode ends"
        assert len(batched_steps) >= n_steps - 6, "the batch stepped the envs (env by env only at resets)"
        if case == "contact":
            forces = native.get_attr("contact_force_trace")
            assert any(np.any(f) for trace in forces for f in trace), "the tool touched the surface"
    finally:
        native.close()
        sync.close()


def test_benchmark_episode_ends_at_different_steps():
    """The benchmark draws each env's duration: its episodes end one env at a time (seeds 11, 12, 13:
    894, 1046 and 899 steps), and the ending step's infos (metrics of the whole episode) are the single
    env's."""
    native, sync = _pair(3, task="benchmark")
    try:
        rng = np.random.default_rng(1)
        native.reset(seed=11)
        sync.reset(seed=11)
        ends = []
        for k in range(1050):
            act = rng.uniform(-1, 1, native.action_space.shape).astype(np.float32)
            ra, rb = native.step(act), sync.step(act)
            for x, y in zip(ra[:4], rb[:4], strict=True):
                bits_equal(x, y, f"step {k}")
            _assert_infos_equal(ra[4], rb[4], f"step {k}")
            if ra[3].any():
                ends.append(k)
        assert sorted(set(ends)) == [893, 898, 1045], ends
    finally:
        native.close()
        sync.close()


def test_early_terminations_and_the_optional_term():
    """A term some envs have on a step (``safety``) comes with its mask; an env ending early while the
    others go on takes the per-env path for that step only."""
    native, sync = _pair(4, duration=0.5, action_mode="direct", command_scale=300.0, max_tracking_error=0.02)
    try:
        rng = np.random.default_rng(0)
        native.reset(seed=1)
        sync.reset(seed=1)
        terminated, seen = 0, False
        for k in range(150):
            act = rng.uniform(-1, 1, native.action_space.shape).astype(np.float32)
            ra, rb = native.step(act), sync.step(act)
            bits_equal(ra[1], rb[1], f"step {k}")
            _assert_infos_equal(ra[4], rb[4], f"step {k}")
            terminated += int(ra[2].sum())
            terms = ra[4].get("reward_terms", {})
            seen |= "safety" in terms and not terms["_safety"].all()
        assert terminated >= 4 and seen
    finally:
        native.close()
        sync.close()


def _state_equal(native, sync):
    for name in ("time", "classical_command", "applied_command", "_cost_total", "_cost_sums",
                 "platform_trace", "contact_force_trace"):
        for x, y in zip(native.get_attr(name), sync.get_attr(name), strict=True):
            if isinstance(x, dict):
                assert x == y, name
            else:
                bits_equal(np.array(x), np.array(y), name)
    for name in ("measurement", "truth"):
        for x, y in zip(native.get_attr(name), sync.get_attr(name), strict=True):
            assert type(x) is type(y)
            for p, q in zip(x, y, strict=True):
                bits_equal(np.asarray(p), np.asarray(q), name)
    for x, y in zip(native.get_attr("controller"), sync.get_attr("controller"), strict=True):
        bits_equal(x._half._hist, y._half._hist, "hist")
        bits_equal(x._e_prev, y._e_prev, "e_prev")
        bits_equal(x.last_half_derivative, y.last_half_derivative, "half")
    for x, y in zip(native.get_attr("mj_data"), sync.get_attr("mj_data"), strict=True):
        bits_equal(x.qpos, y.qpos, "qpos")
        bits_equal(x.qvel, y.qvel, "qvel")
        assert x.time == y.time
    for x, y in zip(native.get_attr("metrics"), sync.get_attr("metrics"), strict=True):
        for p, q in zip(x.arrays(), y.arrays(), strict=True):
            bits_equal(p, q, "metrics")


def test_state_seen_between_steps_and_set_attr():
    """Mid-episode, an env's attributes (MuJoCo state, controller memory, measurement, truth, metrics)
    are the single env's; set_attr changes what the next steps compute, as it does for the single envs."""
    native, sync = _pair(3, case="contact", duration=0.4, t_ramp=0.1, t_stop=0.1)
    try:
        _run_equal(native, sync, 37, seed=4)
        _state_equal(native, sync)
        native.set_attr("effort_weight", [0.5, 1.0, 2.0])
        sync.set_attr("effort_weight", [0.5, 1.0, 2.0])
        rng = np.random.default_rng(9)
        for k in range(100):  # through the episode's end, from the changed state
            act = rng.uniform(-1, 1, native.action_space.shape).astype(np.float32)
            ra, rb = native.step(act), sync.step(act)
            bits_equal(ra[1], rb[1], f"step {k}")
            _assert_infos_equal(ra[4], rb[4], f"step {k}")
            if k == 20:
                _state_equal(native, sync)
    finally:
        native.close()
        sync.close()


def test_keywords_it_does_not_cover_step_env_by_env():
    check_fallback(ID, PuuContactBatch, [dict(action_delay=1), dict(metrics_every_substep=True)], 25,
                   duration=0.05)


def test_stacked_linear_algebra_is_the_envs_per_env_call():
    """The one-call forms the batch uses give each row exactly what the env's call on that row gives:
    lstsq's and inv's gufuncs (LAPACK per matrix), and the stacked matmul (BLAS's dot and gemv per row),
    on values of the sizes the robot sees."""
    rng = np.random.default_rng(0)
    n = 3000

    def draw(shape):
        return rng.normal(size=shape) * 10.0 ** rng.integers(-4, 3, size=shape)

    a, b = draw((n, 3)), draw((n, 3))
    bits_equal(_dot(a, b), np.array([float(p @ q) for p, q in zip(a, b, strict=True)]), "dot")
    m = draw((n, 3, 3))
    bits_equal(_matvec(m, a), np.array([p @ q for p, q in zip(m, a, strict=True)]), "gemv")
    bits_equal(_matvec(m.transpose(0, 2, 1), a), np.array([p.T @ q for p, q in zip(m, a, strict=True)]),
                "gemv of the transpose")
    w, hist = draw(11), draw((n, 11, 3))
    bits_equal(np.matmul(w, hist), np.array([w @ h for h in hist]), "w @ hist")
    jac = np.ones((n, 3, 3))
    jac[:, :, :2] = rng.normal(size=(n, 3, 2)) * 0.5
    bits_equal(np.linalg.inv(jac), np.array([np.linalg.inv(j) for j in jac]), "inv")
    lhs, rhs = draw((n, 2, 3)), draw((n, 2))
    got = _umath_linalg.lstsq(lhs, rhs[:, :, None], np.finfo(float).eps * 3, signature="ddd->ddid")[0]
    bits_equal(got[:, :, 0], np.array([np.linalg.lstsq(p, q, rcond=None)[0] for p, q in zip(lhs, rhs,
                                                                                             strict=True)]),
                "lstsq")
    # the sums of 3 and 2 entries along the last axis are the 1-D sums
    bits_equal(a.sum(axis=1), np.array([r.sum() for r in a]), "sum")
    c = draw((n, 3, 2))
    bits_equal(c.sum(axis=2), np.array([r.sum(axis=1) for r in c]), "sum of 2")


def test_reference_table_is_the_setpoint():
    for seed in range(5):
        env = PuuContactEnv(task="benchmark")
        env.reset(seed=seed)
        ref = env.reference
        t = np.arange(env.n_steps + 5) * env.control_dt
        x, v = reference_table(ref.x0, ref.displacements[0], ref.t_mov, ref.t_stop, t)
        for k, tk in enumerate(t.tolist()):
            xk, vk, _ = ref(tk)
            bits_equal(x[k], xk, f"x_d at {tk}")
            bits_equal(v[k], vk, f"v_d at {tk}")
