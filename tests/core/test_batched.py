"""fo_envs.core.batched: the batched scenarios' shared parts (each scenario's own test,
tests/envs/test_<name>_batched.py, holds its batch equal to the single envs bit for bit)."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest

from fo_envs.core.batched import BatchedScenario, ColumnInfos, batched_class
from fo_envs.core.vector import stack_infos
from fo_envs.registry import ENVS, register_all
from tests.core.test_vector import _assert_infos_equal

register_all()


@pytest.mark.parametrize("env_id", list(ENVS))
def test_every_scenario_has_a_batched_class_the_vector_env_uses(env_id):
    spec = ENVS[env_id]
    cls = spec.env_class
    batch = batched_class(cls, cls().keywords)
    assert batch is not None and issubclass(batch, BatchedScenario)
    assert batch.unsupported(cls(action_delay=1).keywords), "action_delay steps env by env"
    venv = gym.make_vec(env_id, num_envs=2, workers=1)
    try:
        assert venv.unwrapped.batched == batch.__name__
    finally:
        venv.close()
    venv = gym.make_vec(env_id, num_envs=2, workers=1, action_delay=1)
    try:
        assert venv.unwrapped.batched is None
    finally:
        venv.close()


def _per_env_infos(n, rng):
    """Infos as the single envs give them on a step where none ended (floats, ints, bools, an
    optional term some envs have, nested dicts)."""
    out = []
    for i in range(n):
        terms = {"tracking": float(rng.normal()), "effort": float(rng.normal())}
        if i % 2:
            terms["safety"] = -100.0
        out.append({"time": 0.01 * i, "diverged": False, "reward_terms": terms, "cost": 1.0,
                    "cost_terms": {"a": 1.0, "b": 0.0}, "gain_set": 3, "xi": float(rng.normal())})
    return out


def _columns(infos):
    n = len(infos)
    col = lambda f: np.array([f(x) for x in infos])  # noqa: E731
    present = np.array(["safety" in x["reward_terms"] for x in infos])
    leaves = [(("time",), col(lambda x: x["time"])), (("diverged",), col(lambda x: x["diverged"])),
              (("reward_terms", "tracking"), col(lambda x: x["reward_terms"]["tracking"])),
              (("reward_terms", "effort"), col(lambda x: x["reward_terms"]["effort"])),
              (("reward_terms", "safety"), np.where(present, -100.0, 0.0)),
              (("reward_terms", "_safety"), present),
              (("cost",), col(lambda x: x["cost"])),
              (("cost_terms", "a"), col(lambda x: x["cost_terms"]["a"])),
              (("cost_terms", "b"), col(lambda x: x["cost_terms"]["b"])),
              (("gain_set",), col(lambda x: x["gain_set"])), (("xi",), col(lambda x: x["xi"]))]
    return ColumnInfos(n, leaves)


def test_column_infos_are_stack_infos_and_join_and_pickle():
    rng = np.random.default_rng(0)
    a, b = _per_env_infos(3, rng), _per_env_infos(4, rng)
    ca, cb = _columns(a), _columns(b)
    _assert_infos_equal(ca.to_dict(), stack_infos(a))
    joined = ColumnInfos.join([ca, cb])
    _assert_infos_equal(joined.to_dict(), stack_infos(a + b))
    # through a pipe the leaves travel stacked per dtype: the same dict comes out
    _assert_infos_equal(pickle.loads(pickle.dumps(joined)).to_dict(), stack_infos(a + b))
    # batches whose leaves differ are not joined (the vector env then merges their dicts)
    other = ColumnInfos(2, [(("time",), np.zeros(2))])
    assert ColumnInfos.join([ca, other]) is None


def test_a_subclass_with_a_step_hook_of_its_own_steps_env_by_env():
    from fo_envs.envs.inertial_axis.env import InertialAxisEnv

    class OwnReward(InertialAxisEnv):
        def _scenario_reward_terms(self, command):
            return {"zero": 0.0}

    class SameSteps(InertialAxisEnv):
        def _scenario_metrics(self):  # per env, in the env objects: the batch still fits
            return {**super()._scenario_metrics(), "extra": 1.0}

    assert batched_class(OwnReward, OwnReward().keywords) is None
    assert batched_class(SameSteps, SameSteps().keywords) is not None


def _no_clock(infos: dict) -> dict:
    """The infos without wall-clock solve times (the cable robot's NMPC)."""
    return {k: _no_clock(v) if isinstance(v, dict) else v for k, v in infos.items()
            if not k.lstrip("_").startswith("solve_time")}


@pytest.mark.parametrize("env_id", list(ENVS))
def test_an_env_that_diverges_draws_no_noise(env_id):
    """An env whose physics goes wrong ends its episode without its controller running, so without a
    noise draw (the single env's step stops there): its next, unseeded episode then draws the same
    noise as the single env's. The divergence here is an absurd force a user applies to a body on both
    sides (a batch whose envs share one model steps such envs alone: ``fits``)."""
    from tests.envs.batched_checks import step_equal, vector_and_sync

    native, sync = vector_and_sync(env_id, 3, sensor_noise_std=1e-4)
    try:
        native.reset(seed=2)
        sync.reset(seed=2)
        zero = np.zeros(native.action_space.shape, np.float32)
        for k in range(3):
            step_equal(native, sync, zero, f"step {k}", _no_clock)
        for venv in (native, sync):
            venv.get_attr("mj_data")[1].xfrc_applied[1, 0] = 1e11  # beyond MuJoCo's bound: diverges
        result = step_equal(native, sync, zero, "diverging step", _no_clock)
        assert result[2][1] and result[4]["diverged"][1] and not result[4]["diverged"][[0, 2]].any()
        for k in range(12):  # env 1's next episode (unseeded: its generator goes on) and the others
            step_equal(native, sync, zero, f"after {k}", _no_clock)
    finally:
        native.close()
        sync.close()
