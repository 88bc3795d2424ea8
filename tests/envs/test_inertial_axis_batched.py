"""The batched inertial axis (fo_envs.envs.inertial_axis.batched): the native vector env's batches step
N axes at once, and every env of the batch is the single env of its seed, bit for bit, in every field
of every step (observations, rewards, flags, the whole infos, the state an env shows afterwards)."""

from __future__ import annotations

from functools import partial

import mujoco
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from fo_envs.core.mjutil import physics_clock
from fo_envs.envs.inertial_axis.batched import InertialAxisBatch
from fo_envs.envs.inertial_axis.env import InertialAxisEnv
from fo_envs.envs.inertial_axis.model import replicated_model
from fo_envs.registry import register_all
from tests.core.test_vector import _assert_infos_equal
from tests.envs.batched_checks import (
    check_fallback,
    run_equal_ends,
    steps_equal,
    vector_and_sync,
)

register_all()

ID = "fo_envs/InertialAxis-v0"
#: short episodes; a tight tracking limit and strong actions so some episodes terminate early
CASES = {
    "paper": dict(duration=0.2),
    "benchmark": dict(duration=0.2, task="benchmark"),
    "noise, early ends": dict(duration=0.3, sensor_noise_std=1e-3, action_mode="direct",
                              max_tracking_error=1.3),
    "direct, pd": dict(duration=0.1, action_mode="direct", controller="pd"),
}


_pair = partial(vector_and_sync, ID)  # (n, autoreset mode, **keywords)


_run_equal = run_equal_ends


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_batch_equals_single_envs(case, mode):
    native, sync = _pair(5, mode, **CASES[case])
    try:
        batch = native.unwrapped._batches[0].venv
        assert batch.batched is InertialAxisBatch
        ended = _run_equal(native, sync, 150, seed=3)
        assert ended >= 5, "the run should cross episode ends"
        assert batch._stepper is not None or ended, "the batch stepped the envs"
    finally:
        native.close()
        sync.close()


def test_early_terminations_and_the_optional_term():
    """A term some envs have on a step (``safety``) comes with its mask; an env ending early while the
    others go on takes the per-env path for that step only."""
    native, sync = _pair(4, **CASES["noise, early ends"])
    try:
        rng = np.random.default_rng(0)
        native.reset(seed=1)
        sync.reset(seed=1)
        seen = False
        for k in range(200):
            act = rng.uniform(-3, 3, native.action_space.shape).astype(np.float32)
            ra, rb = native.step(act), sync.step(act)
            np.testing.assert_array_equal(ra[1], rb[1], err_msg=f"step {k}")
            _assert_infos_equal(ra[4], rb[4], f"step {k}")
            terms = ra[4].get("reward_terms", {})
            seen |= "safety" in terms and not terms["_safety"].all()
        assert seen
    finally:
        native.close()
        sync.close()


def test_state_seen_between_steps_and_set_attr():
    """Mid-episode, an env's attributes (MuJoCo state, controller memory, metrics) are the single
    env's; set_attr changes what the next steps compute, as it does for the single envs."""
    native, sync = _pair(3, duration=0.5)
    try:
        _run_equal(native, sync, 37, seed=4)
        for name in ("time", "measured_error", "classical_command", "applied_command", "_cost_total"):
            for x, y in zip(native.get_attr(name), sync.get_attr(name), strict=True):
                np.testing.assert_array_equal(x, y, err_msg=name)
        for x, y in zip(native.get_attr("controller"), sync.get_attr("controller"), strict=True):
            np.testing.assert_array_equal(x._half._hist, y._half._hist)
            np.testing.assert_array_equal(x.last_half_derivative, y.last_half_derivative)
        for x, y in zip(native.get_attr("mj_data"), sync.get_attr("mj_data"), strict=True):
            np.testing.assert_array_equal(x.qpos, y.qpos)
            np.testing.assert_array_equal(x.qvel, y.qvel)
            assert x.time == y.time
        for x, y in zip(native.get_attr("metrics"), sync.get_attr("metrics"), strict=True):
            for p, q in zip(x.arrays(), y.arrays(), strict=True):
                np.testing.assert_array_equal(p, q)
        native.set_attr("effort_weight", [0.5, 1.0, 2.0])
        sync.set_attr("effort_weight", [0.5, 1.0, 2.0])
        steps_equal(native, sync, 120, np.random.default_rng(9))  # through the episode's end, from the change
    finally:
        native.close()
        sync.close()


def test_keywords_it_does_not_cover_step_env_by_env():
    check_fallback(ID, InertialAxisBatch, [dict(action_delay=1), dict(metrics_every_substep=True)], 20,
                   duration=0.05)


def test_replicated_model_steps_each_rotor_as_its_own_model():
    env = InertialAxisEnv()
    single = env.mj_model
    many = replicated_model(single, 4)
    assert many.opt.timestep == single.opt.timestep and many.opt.integrator == single.opt.integrator
    one, all_ = mujoco.MjData(single), mujoco.MjData(many)
    rng = np.random.default_rng(0)
    for _ in range(300):
        u = rng.normal(0.0, 20.0, 4)
        one.ctrl[0] = u[2]
        all_.ctrl[:] = u
        mujoco.mj_step(single, one, nstep=10)
        mujoco.mj_step(many, all_, nstep=10)
    assert one.qpos[0] == all_.qpos[2] and one.qvel[0] == all_.qvel[2]
    assert one.time == physics_clock(3000, single.opt.timestep)[3000]
