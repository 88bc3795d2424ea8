"""The batched cable robot (fo_envs.envs.cdpr.batched): the native vector env's batches step N robots at
once, and every env of the batch is the single env of its seed, bit for bit, in every field of every
step (observations, rewards, flags, the whole infos, the state an env shows afterwards). The NMPC's
wall-clock solve times (``solve_time_*`` of the episode's metrics) differ from run to run: they are the
only numbers left out."""

from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from fo_envs.envs.cdpr.batched import CableFailureRecoveryBatch
from fo_envs.envs.cdpr.env import CableFailureRecoveryEnv
from fo_envs.registry import register_all
from tests.core.test_vector import _assert_infos_equal
from tests.envs.batched_checks import check_fallback

register_all()

ID = "fo_envs/CableFailureRecovery-v0"
#: short episodes with the break inside them; (keywords, action range)
CASES = {
    "paper": (dict(duration=0.02, break_time=0.008), (-1.5, 1.5)),
    "benchmark": (dict(duration=0.1, task="benchmark"), (-1.5, 1.5)),  # breaks at 0.05-0.5 s
    "direct, apd": (dict(duration=0.02, break_time=0.004, action_mode="direct", controller="apd"),
                    (-1.5, 1.5)),
    "noise, measured apd, clip, pushing damper": (
        dict(duration=0.02, break_time=0.006, sensor_noise_std=1e-3, apd_structure_at="measured",
             apd_on_infeasible="clip", damper_may_push=True, broken_cable="random"), (-1.5, 1.5)),
    "nmpc horizon 3": (dict(duration=0.02, break_time=0.004, nmpc_horizon=3, nmpc_blocks=2, nmpc_w_target=1.0,
                            nmpc_w_static=1e-4), (-1.5, 1.5)),
    # the bottom cables pull hard and the top ones not at all: the platform crashes into the ground
    # (after ~160 steps)
    "crash": (dict(duration=0.1, start=(0.0, 0.03), break_time=0.01, action_mode="direct", slack_penalty=2.0),
              ((-1.2, -1.2, 0.8, 0.8), (0.1, 0.1, 1.5, 1.5))),
}


def _pair(n, mode=AutoresetMode.NEXT_STEP, **kw):
    native = gym.make_vec(ID, num_envs=n, workers=1, autoreset_mode=mode, **kw)
    sync = SyncVectorEnv([lambda: gym.make(ID, **kw)] * n, autoreset_mode=mode)
    return native, sync


def _no_clock(infos: dict) -> dict:
    """The infos without the NMPC's wall-clock solve times (and their masks)."""
    return {k: _no_clock(v) if isinstance(v, dict) else v for k, v in infos.items()
            if not k.lstrip("_").startswith("solve_time")}


def _run_equal(native, sync, n_steps, seed, low=-1.5, high=1.5, seen=None):
    rng = np.random.default_rng(seed)
    a, ai = native.reset(seed=seed)
    b, bi = sync.reset(seed=seed)
    np.testing.assert_array_equal(a, b)
    _assert_infos_equal(ai, bi)
    ended = 0
    for k in range(n_steps):
        act = rng.uniform(low, high, native.action_space.shape).astype(np.float32)
        ra, rb = native.step(act), sync.step(act)
        for x, y in zip(ra[:4], rb[:4], strict=True):
            np.testing.assert_array_equal(x, y, err_msg=f"step {k}")
        _assert_infos_equal(_no_clock(ra[4]), _no_clock(rb[4]), f"step {k}")
        ended += int((ra[2] | ra[3]).sum())
        if seen is not None:
            info = ra[4]
            seen["terminated"] |= bool(ra[2].any())
            for key in ("failed", "apd_faulted"):
                if key in info:
                    seen[key] |= bool(info[key].any())
    return ended


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_batch_equals_single_envs(case, mode):
    kw, (low, high) = CASES[case]
    n, n_steps = {"benchmark": (3, 250), "crash": (2, 250)}.get(case, (4, 90))
    native, sync = _pair(n, mode, **kw)
    seen = dict.fromkeys(("terminated", "failed", "apd_faulted"), False)
    try:
        batch = native.unwrapped._batches[0].venv
        assert batch.batched is CableFailureRecoveryBatch
        ended = _run_equal(native, sync, n_steps, seed=3, low=low, high=high, seen=seen)
        assert ended >= n, "the run should cross episode ends"
        assert seen["failed"], "a cable should break in the run"
        if case == "crash":
            assert seen["terminated"], "the platform should crash"
        if case == "direct, apd":
            assert seen["apd_faulted"], "the APD's distribution should fail"
    finally:
        native.close()
        sync.close()


def test_apd_and_nmpc_products_equal_the_single_envs():
    """The array forms whose bits are not evident: the APD's stacked products of each env's A^T and
    pinv against ``AugmentedPD.command`` (gemv on the env's arrays), and the NMPC's stacked QP against
    ``EmergencyNmpc.command`` (gemm and gemv on the env's arrays)."""
    envs = [CableFailureRecoveryEnv(duration=0.01, start=(x, 0.6)) for x in (-0.35, 0.0, 0.2, 0.3)]
    for i, env in enumerate(envs):
        env.reset(seed=i)
    envs[2].robot.break_cable(1)
    batch = CableFailureRecoveryBatch(envs)
    rng = np.random.default_rng(0)
    zero = np.zeros(4)
    apd = np.ones(4, dtype=bool)
    feasible = 0
    for _ in range(300):
        theta = rng.normal(0.0, 0.05, (4, 4))
        l_meas = batch.l_free0 + theta * batch.r_d
        ld_meas = rng.normal(0.0, 0.3, (4, 4))
        got = batch._apd(l_meas, ld_meas, np.zeros(4), apd, {})
        for i, env in enumerate(envs):
            env.apd.faulted = False
            ref = env.apd.command(l_meas[i], ld_meas[i], env.r_des, env.robot.l_free0, zero, t=0.0)
            if env.apd.faulted:  # the batch faulted it too: zero
                assert batch.faulted[i] and not got[i].any()
            else:
                assert got[i].tolist() == ref.tolist()
                feasible += 1
        batch.faulted[:] = False
    assert 300 < feasible < 1200  # both outcomes
    # the NMPC's QP (n_p = 1) on arrays, then each env's DAQP solve, against EmergencyNmpc.command
    for i, env in enumerate(envs):
        env.nmpc.start([c for c in range(4) if c != i], np.array([40.0, 60.0, 80.0]))
    refs = [copy.deepcopy(env.nmpc) for env in envs]
    for _ in range(100):
        r_meas = rng.uniform([-0.45, 0.05], [0.45, 0.95], (4, 2))
        v = rng.normal(0.0, 1.0, (4, 6)) * 10.0 ** rng.uniform(-3, 1, (4, 1))
        f = np.zeros((4, 4))
        batch._nmpc([0, 1, 2, 3], r_meas, v, f)
        for i, (env, ref) in enumerate(zip(envs, refs, strict=True)):
            expected = ref.command(r_meas[i], v[i, 0:2])
            assert f[i, ref.active].tolist() == expected.tolist() and f[i, i] == 0.0
            assert env.nmpc.f_prev.tolist() == ref.f_prev.tolist()


def test_a_cable_slack_as_it_breaks_is_not_in_the_slack_term():
    """The slack term sums the cables intact after the step's break (``_scenario_reward_terms`` reads
    the broken cables after the classical command broke one): a cable slack over the physics steps just
    before it breaks is left out of it (and of the slack cost)."""
    kw = dict(duration=0.03, break_time=37 * 5e-4, broken_cable=4, action_mode="direct")
    native, sync = _pair(2, **kw)
    try:
        native.reset(seed=0)
        sync.reset(seed=0)
        rng = np.random.default_rng(0)  # cable 4 goes slack at step 36, as it breaks
        seen = False
        for k in range(60):
            act = np.tile(rng.uniform(-1.5, 1.5, 4), (2, 1))
            ra, rb = native.step(act), sync.step(act)
            for x, y in zip(ra[:4], rb[:4], strict=True):
                np.testing.assert_array_equal(x, y, err_msg=f"step {k}")
            _assert_infos_equal(_no_clock(ra[4]), _no_clock(rb[4]), f"step {k}")
            slack, broken = sync.get_attr("slack_steps")[0], sync.get_attr("robot")[0].broken
            seen |= bool(slack[3] > 0 and broken[3])
        assert seen
    finally:
        native.close()
        sync.close()


def test_state_seen_between_steps_and_set_attr():
    """Mid-episode, an env's attributes (MuJoCo state, the robot, the controllers' memory, metrics, log)
    are the single env's; set_attr changes what the next steps compute, as it does for the single envs."""
    kw = dict(duration=0.06, break_time=0.01, sensor_noise_std=1e-4)
    native, sync = _pair(3, **kw)
    try:
        _run_equal(native, sync, 37, seed=4)  # past the break (step 20)
        for name in ("time", "measured_position", "classical_command", "applied_command", "_cost_total",
                     "_cost_sums", "peak_forces", "slack_steps", "crash_time", "hold_forces", "failed"):
            for x, y in zip(native.get_attr(name), sync.get_attr(name), strict=True):
                if isinstance(x, dict):
                    assert x == y, name
                else:
                    np.testing.assert_array_equal(x, y, err_msg=name)
        for x, y in zip(native.get_attr("robot"), sync.get_attr("robot"), strict=True):
            np.testing.assert_array_equal(x._queue, y._queue)
            assert x.crashed == y.crashed
            np.testing.assert_array_equal(x.forces, y.forces)
            np.testing.assert_array_equal(x.broken, y.broken)
        for x, y in zip(native.get_attr("nmpc"), sync.get_attr("nmpc"), strict=True):
            np.testing.assert_array_equal(x.f_prev, y.f_prev)
            np.testing.assert_array_equal(x.active, y.active)
        for x, y in zip(native.get_attr("apd"), sync.get_attr("apd"), strict=True):
            assert x.faulted == y.faulted
        for x, y in zip(native.get_attr("mj_data"), sync.get_attr("mj_data"), strict=True):
            for field in ("qpos", "qvel", "act", "ctrl", "qfrc_applied", "qacc_warmstart"):
                np.testing.assert_array_equal(getattr(x, field), getattr(y, field), err_msg=field)
            assert x.time == y.time
        for x, y in zip(native.get_attr("metrics"), sync.get_attr("metrics"), strict=True):
            for p, q in zip(x.arrays(), y.arrays(), strict=True):
                np.testing.assert_array_equal(p, q)
        for x, y in zip(native.call("episode_log"), sync.call("episode_log"), strict=True):
            assert x.keys() == y.keys() and all(np.array_equal(x[k], y[k]) for k in x)
        for x, y in zip(native.get_attr("solve_times_ns"), sync.get_attr("solve_times_ns"), strict=True):
            assert len(x) == len(y) > 0
        for name, values in (("effort_weight", [0.5, 1.0, 2.0]), ("slack_penalty", [3.0, 0.0, 1.0])):
            native.set_attr(name, values)
            sync.set_attr(name, values)
        rng = np.random.default_rng(9)
        for k in range(100):  # through the episode's end, from the changed state
            act = rng.uniform(-1, 1, native.action_space.shape).astype(np.float32)
            ra, rb = native.step(act), sync.step(act)
            np.testing.assert_array_equal(ra[0], rb[0], err_msg=f"step {k}")
            np.testing.assert_array_equal(ra[1], rb[1], err_msg=f"step {k}")
            _assert_infos_equal(_no_clock(ra[4]), _no_clock(rb[4]), f"step {k}")
    finally:
        native.close()
        sync.close()


@pytest.mark.filterwarnings("ignore:invalid value encountered")  # NumPy warns of -inf * 0, Python not
def test_a_diverging_env_ends_alone_and_draws_no_noise():
    """An env whose physics goes wrong (MuJoCo resets a velocity beyond its bound) or whose reward is
    not finite ends its episode as the single env does (``_step_tail``); it draws no sensor noise that
    step (its next, unseeded, episode would differ), and the others go on in the batch."""
    kw = dict(duration=0.05, break_time=0.01, sensor_noise_std=1e-4)
    native, sync = _pair(3, **kw)
    try:
        _run_equal(native, sync, 5, seed=2)
        for venv in (native, sync):
            venv.get_attr("mj_data")[1].qvel[0] = 2e10  # MuJoCo's mjWARN_BADQVEL: it resets the state
            venv.set_attr("slack_penalty", [1.0, 1.0, float("inf")])  # -inf * 0 slack: a NaN reward
        rng = np.random.default_rng(1)
        diverged = 0
        for k in range(120):  # through the autoresets (unseeded: the noise draws so far decide them)
            act = rng.uniform(-1, 1, native.action_space.shape).astype(np.float32)
            ra, rb = native.step(act), sync.step(act)
            for x, y in zip(ra[:4], rb[:4], strict=True):
                np.testing.assert_array_equal(x, y, err_msg=f"step {k}")
            _assert_infos_equal(_no_clock(ra[4]), _no_clock(rb[4]), f"step {k}")
            if "divergence" in ra[4]:
                diverged += int(ra[4]["_divergence"].sum())
        assert diverged >= 2
    finally:
        native.close()
        sync.close()


def test_keywords_it_does_not_cover_step_env_by_env():
    check_fallback(ID, CableFailureRecoveryBatch, [dict(action_delay=1)], 30, infos=_no_clock,
                   duration=0.01, break_time=0.004)
