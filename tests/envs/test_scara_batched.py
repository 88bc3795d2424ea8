"""The batched SCARA (fo_envs.envs.scara.batched): the native vector env's batches step N arms at once,
and every env of the batch is the single env of its seed, bit for bit, in every field of every step
(observations, rewards, flags, the whole infos, the state an env shows afterwards); and the numpy
facts the batch relies on for that."""

from __future__ import annotations

import math
from functools import partial

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from fo_envs.core.trajectories import GoReturnSetpoint
from fo_envs.core.vector import ControlledVectorEnv
from fo_envs.envs.scara.batched import ScaraTrackingBatch
from fo_envs.envs.scara.env import ScaraTrackingEnv
from fo_envs.envs.scara.studies import StudyScara
from fo_envs.registry import register_all
from tests.core.test_vector import _assert_infos_equal
from tests.envs.batched_checks import (
    bits_equal,
    check_fallback,
    episodes_ended,
    run_equal,
    step_equal,
    vector_and_sync,
)

register_all()

ID = "fo_envs/ScaraTracking-v0"
#: (keywords, steps, whether episodes end in them): short motions (12 (t_mov + t_stop) = 0.72 s, 144
#: steps) so that the runs cross the truncation; the benchmark draws its own motions (9.6-19.2 s), so
#: early ends there come from a tight error limit, strong direct actions or an unstable loop
CASES = {
    "paper": (dict(t_mov=0.03, t_stop=0.03), 160, True),
    "benchmark": (dict(task="benchmark"), 100, False),
    "benchmark, 10 ms loop, early ends": (dict(task="benchmark", control_dt=0.01, max_tracking_error=0.01),
                                          80, True),
    "benchmark, direct, early ends": (dict(task="benchmark", action_mode="direct", max_tracking_error=0.02),
                                      80, True),
    "kd, velocity, ramp, noise, torque limit, payloads": (dict(
        t_mov=0.03, t_stop=0.03, accel_fraction=0.0, controller="kd", error_derivative="velocity",
        sensor_noise_std=1e-3, torque_limit=(100.0, 100.0, 100.0, 5.0), payload_mass_range=(0.0, 2.0)),
        160, True),
    "khd, divergences, noise": (dict(control_dt=0.02, max_tracking_error=1e6, controller="khd",
                                     sensor_noise_std=1e-3, filter_order=3), 60, True),
}


_pair = partial(vector_and_sync, ID)  # (n, autoreset mode, **keywords)


def _run_equal(native, sync, n_steps, seed, scale=1.5):
    """Step both with the same random actions (beyond [-1, 1]: clipped); return how many episodes
    ended, the info keys seen and how many env steps had a torque at ``torque_limit``."""
    results = run_equal(native, sync, n_steps, seed, -scale, scale)
    seen, saturated = set(), 0.0
    for r in results:
        for info in (r[4], r[4].get("final_info", {})):  # (an ending step's, in SameStep mode)
            seen |= set(info) | set(info.get("reward_terms", {}))
        saturated += float(np.sum(r[4].get("cost_terms", {}).get("saturation", 0.0)))
    return episodes_ended(results), seen, saturated


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_batch_equals_single_envs(case, mode):
    kw, steps, ends = CASES[case]
    native, sync = _pair(4, mode, **kw)
    try:
        batch = native.unwrapped._batches[0].venv
        assert batch.batched is ScaraTrackingBatch
        ended, seen, saturated = _run_equal(native, sync, steps, seed=3)
        assert ended >= 4 if ends else ended == 0, ended
        assert batch._stepper is not None or ended, "the batch stepped the envs"
        if case.startswith("khd"):
            assert "divergence" in seen
        if "early" in case:
            assert "safety" in seen
        assert (saturated > 0) == ("torque limit" in case), saturated  # the actuator limit is reached
    finally:
        native.close()
        sync.close()


def test_early_ends_and_the_optional_term():
    """A term some envs have on a step (``safety``) comes with its mask; envs ending at different steps
    leave the batch with different step counts, each env's metrics synced piece by piece."""
    native, sync = _pair(4, **CASES["benchmark, direct, early ends"][0])
    try:
        rng = np.random.default_rng(0)
        native.reset(seed=1)
        sync.reset(seed=1)
        partial = unequal = False
        venv = native.unwrapped._batches[0].venv
        for k in range(120):
            act = rng.uniform(-1, 1, native.action_space.shape).astype(np.float32)
            ra, rb = native.step(act), sync.step(act)
            np.testing.assert_array_equal(ra[1], rb[1], err_msg=f"step {k}")
            _assert_infos_equal(ra[4], rb[4], f"step {k}")
            terms = ra[4].get("reward_terms", {})
            partial |= "safety" in terms and not terms["_safety"].all()
            unequal |= venv._stepper is not None and venv._stepper._k is None
        assert partial
        assert unequal, "some batch should have held envs at different steps"
    finally:
        native.close()
        sync.close()


STATE = ("time", "measured_error", "measured_error_rate", "measured_angles", "measured_velocities",
         "classical_command", "applied_command", "_cost_total", "_cost_sums", "payload", "n_steps")


def _assert_state_equal(native, sync):
    for name in STATE:
        for x, y in zip(native.get_attr(name), sync.get_attr(name), strict=True):
            if isinstance(x, dict):
                assert x == y, name
            else:
                bits_equal(x, y, name)
    for x, y in zip(native.get_attr("controller"), sync.get_attr("controller"), strict=True):
        for name in ("_e_prev", "last_half_derivative"):
            bits_equal(getattr(x, name), getattr(y, name), name)
        bits_equal(x._half._hist, y._half._hist, "hist")
    for x, y in zip(native.get_attr("mj_data"), sync.get_attr("mj_data"), strict=True):
        for name in ("qpos", "qvel", "ctrl", "site_xpos"):
            bits_equal(getattr(x, name), getattr(y, name), name)
        assert x.time == y.time
    for x, y in zip(native.get_attr("metrics"), sync.get_attr("metrics"), strict=True):
        assert x.n_samples == y.n_samples
        for p, q in zip(x.arrays(), y.arrays(), strict=True):
            bits_equal(p, q, "metrics")


@pytest.mark.parametrize("kw", [dict(t_mov=0.05, t_stop=0.05), dict(task="benchmark")])
def test_state_seen_between_steps_and_set_attr(kw):
    """Mid-episode, an env's attributes (MuJoCo state, controller memory, measurement, metrics) are
    the single env's; set_attr changes what the next steps compute, as it does for the single envs."""
    native, sync = _pair(3, **kw)
    try:
        _run_equal(native, sync, 37, seed=4)
        _assert_state_equal(native, sync)
        _run_equal_more(native, sync, 23, seed=5)
        _assert_state_equal(native, sync)  # twice: the metrics of a batch built after the first look
        for name, values in (("effort_weight", [0.5, 1.0, 2.0]), ("max_tracking_error", [0.05, 1e-3, 0.05])):
            native.set_attr(name, values)
            sync.set_attr(name, values)
        _run_equal_more(native, sync, 200 if "task" not in kw else 60, seed=9)  # through episode ends
        _assert_state_equal(native, sync)
    finally:
        native.close()
        sync.close()


def _run_equal_more(native, sync, n_steps, seed):
    rng = np.random.default_rng(seed)
    for k in range(n_steps):
        step_equal(native, sync, rng.uniform(-1.2, 1.2, native.action_space.shape).astype(np.float32),
                   f"step {k}")


class _Circle(GoReturnSetpoint):
    """A set point of another kind (its own ``__call__``): the batch asks each env's."""

    def __call__(self, t):
        x, v, a = super().__call__(t)
        w = 2.0 * math.pi
        return x + 0.01 * np.array([math.cos(w * t), math.sin(w * t), 0.0, 0.0]), v, a


def test_a_set_point_of_another_kind():
    native, sync = _pair(2, t_mov=0.05, t_stop=0.05)
    try:
        _run_equal(native, sync, 5, seed=2)
        sp = sync.envs[0].unwrapped.setpoint  # (get_attr would call it)
        circle = _Circle(x0=sp.x0, displacements=sp.displacements, t_mov=sp.t_mov, t_stop=sp.t_stop,
                         alpha=sp.alpha)
        native.set_attr("setpoint", [circle, circle])
        sync.set_attr("setpoint", [circle, circle])
        _run_equal_more(native, sync, 40, seed=3)
        assert native.unwrapped._batches[0].venv._stepper._setpoints is None
    finally:
        native.close()
        sync.close()


class _OtherReward(ScaraTrackingEnv):
    """A subclass with a hook of its own the batch has no array form of."""

    def _scenario_reward_terms(self, command):
        return {**super()._scenario_reward_terms(command), "bonus": 0.5}


@pytest.mark.parametrize("env_class, kw", [
    (StudyScara, dict(encoder_step=1e-4, angle_filter_tau=0.01, setpoint_profile="cycloidal",
                      link6_com_offset=0.01, t_mov=0.03, t_stop=0.03)),
    (_OtherReward, dict(t_mov=0.03, t_stop=0.03)),
])
@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_subclasses_of_the_env(env_class, kw, mode):
    """A subclass's own measurement (the studies' encoder and filter) is asked of each env; a
    subclass with other hooks of its own has each env step itself."""
    native = ControlledVectorEnv(env_class, 3, workers=1, autoreset_mode=mode, **kw)
    sync = SyncVectorEnv([lambda: env_class(**kw)] * 3, autoreset_mode=mode)
    try:
        ended, seen, _ = _run_equal(native, sync, 150, seed=6)
        assert ended >= 3
        native.reset(seed=1)
        assert (native.batched is None) == (env_class is _OtherReward), native.batched
        stepper = ScaraTrackingBatch(native._batches[0].venv.envs)
        assert stepper.own_sensing == (env_class is _OtherReward)
    finally:
        native.close()
        sync.close()


def test_keywords_it_does_not_cover_step_env_by_env():
    check_fallback(ID, ScaraTrackingBatch, [dict(action_delay=1), dict(metrics_every_substep=True)], 100,
                   t_mov=0.02, t_stop=0.02)


# ---- the numpy facts the batch's bits rest on --------------------------------------------------
def test_sin_and_cos_are_libm():
    """np.sin / np.cos of a float64 array are math.sin / math.cos entry by entry (ScaraArm._trig's)."""
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.uniform(-4.0, 4.0, 100_000), rng.normal(0.0, 1e-3, 1000)]).reshape(4, -1)
    for f, g in ((np.sin, math.sin), (np.cos, math.cos)):
        assert f(x).ravel().tolist() == [g(v) for v in x.ravel().tolist()]


@pytest.mark.parametrize("n", [1, 2, 5, 8])
def test_stacked_products_are_each_envs_gemv(n):
    """np.matmul on a stack makes each env's own 2-D product (jac @ thetadot, jac.T @ F, the GL filter
    w @ hist on 4 channels), and those differ from a sum written out left to right."""
    rng = np.random.default_rng(n)
    differ = 0
    for _ in range(300):
        jac, v = rng.normal(size=(n, 4, 4)), rng.normal(size=(n, 4))
        hist = rng.normal(size=(n, 11, 4))
        w = rng.normal(size=11)
        jac_v = np.matmul(jac, v[:, :, None])[:, :, 0]
        jac_t_v = np.matmul(np.swapaxes(jac, 1, 2), v[:, :, None])[:, :, 0]
        for i in range(n):
            j = np.array(jac[i].tolist())  # an env's own array
            bits_equal(jac_v[i], j @ v[i], "jac @ v")
            bits_equal(jac_t_v[i], j.T @ v[i], "jac.T @ v")
            differ += (sum(j[0, c] * v[i, c] for c in range(4)) != (j @ v[i])[0])
        for order in (10, 3, 0):
            ws, h = w[:order + 1], hist[:, :order + 1]
            half = np.matmul(ws, h)
            for i in range(n):
                bits_equal(half[i], ws @ np.array(h[i].tolist()), f"w @ hist, n = {order}")
    assert differ > 0, "the stacked product is needed: a left-to-right sum would not do"


def test_sums_of_three_and_four_squares_are_left_to_right():
    """np.add.reduce along a short axis adds left to right: e @ e (ddot) on 3 entries and Python's
    ``sum`` of the 4 effort squares."""
    rng = np.random.default_rng(1)
    e = rng.normal(size=(20_000, 3)) * rng.uniform(1e-6, 1e-1, (20_000, 1))
    q = rng.normal(size=(20_000, 4)) * rng.uniform(1e-3, 10.0, (20_000, 1))
    assert np.add.reduce(e * e, axis=1).tolist() == [float(r @ r) for r in e]
    assert np.add.reduce(q * q, axis=1).tolist() == [sum([x * x for x in r]) for r in q.tolist()]
