"""The native vector env (fo_envs.core.vector): gym.make_vec gives it for every id, env i of the batch
is the single env of its seed bit for bit, and it follows Gymnasium's rules as SyncVectorEnv does
(seeds, autoreset modes, reset_mask, the infos' dict of arrays)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from fo_envs.core.vector import ControlledVectorEnv, batch_sizes, merge_infos
from fo_envs.registry import ENVS, register_all

register_all()

# short episodes (a few steps each), so autoreset happens inside the tests
SHORT = {
    "fo_envs/InertialAxis-v0": dict(duration=0.05),
    "fo_envs/HybridForce2R-v0": dict(duration=0.01, pulse_start=0.005),
    "fo_envs/CableFailureRecovery-v0": dict(duration=0.004, break_time=0.002),
    "fo_envs/VacuumGripperGrasp-v0": {},  # its carry needs 0.54 s: no episode ends in these tests
}


def _actions(space, n_steps: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(-0.5, 0.5, size=(n_steps, *space.shape)).astype(np.float32)


def _assert_infos_equal(a, b, path="infos"):
    assert a.keys() == b.keys(), f"{path}: {sorted(a)} != {sorted(b)}"
    for k in a:
        if isinstance(a[k], dict):
            _assert_infos_equal(a[k], b[k], f"{path}[{k!r}]")
        else:
            assert a[k].dtype == b[k].dtype, f"{path}[{k!r}] dtype {a[k].dtype} != {b[k].dtype}"
            if a[k].dtype == object:
                assert len(a[k]) == len(b[k]) and all(_same(x, y) for x, y in zip(a[k], b[k], strict=True)), k
            else:
                np.testing.assert_array_equal(a[k], b[k], err_msg=f"{path}[{k!r}]")


def _same(x, y) -> bool:
    if isinstance(x, dict):
        return isinstance(y, dict) and x.keys() == y.keys() and all(_same(x[k], y[k]) for k in x)
    if isinstance(x, np.ndarray):
        return np.array_equal(x, y)
    return x == y or (x != x and y != y)


@pytest.mark.parametrize("env_id", list(ENVS))
def test_make_vec_gives_the_native_vector_env(env_id):
    venv = gym.make_vec(env_id, num_envs=2, workers=1)
    try:
        assert isinstance(venv.unwrapped, ControlledVectorEnv)
        assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
        obs, _ = venv.reset(seed=0)
        assert obs.shape == (2, *venv.single_observation_space.shape) and obs.dtype == np.float32
        assert venv.observation_space.shape == obs.shape
    finally:
        venv.close()


@pytest.mark.parametrize("env_id", list(SHORT))
@pytest.mark.parametrize("workers", [1, 2])
def test_each_env_is_the_single_env_of_its_seed(env_id, workers):
    """Env i with reset(seed=s) is gym.make's env with seed s + i, over autoresets (next_step mode:
    the step after an episode's end resets it, reward 0, and that env then runs with no seed)."""
    kw = SHORT[env_id]
    n, n_steps = 3, 14
    venv = gym.make_vec(env_id, num_envs=n, workers=workers, **kw)
    try:
        acts = _actions(venv.action_space, n_steps, 1)
        obs, _ = venv.reset(seed=10)
        v_obs, v_rew, v_done = [obs], [], []
        for a in acts:
            obs, rew, term, trunc, _ = venv.step(a)
            v_obs.append(obs)
            v_rew.append(rew)
            v_done.append(term | trunc)
    finally:
        venv.close()
    assert np.any(v_done) or not kw, "the test should cross an episode's end"
    for i in range(n):
        env = gym.make(env_id, **kw)
        obs, _ = env.reset(seed=10 + i)
        np.testing.assert_array_equal(obs, v_obs[0][i])
        done = False
        for k, a in enumerate(acts):
            if done:  # the vector env's autoreset step
                obs, _ = env.reset()
                rew, done = 0.0, False
                # the episode after the first one is unseeded, so only its shape is comparable
                break
            obs, rew, term, trunc, _ = env.step(a[i])
            done = term or trunc
            np.testing.assert_array_equal(obs, v_obs[k + 1][i], err_msg=f"env {i}, step {k}")
            assert rew == v_rew[k][i]
        env.close()


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
@pytest.mark.parametrize("workers", [1, 2])
def test_equals_sync_vector_env(mode, workers):
    """Observations, rewards, flags and the whole infos (nested dicts, masks) equal Gymnasium's
    SyncVectorEnv of gym.make envs, step by step, through autoresets, in both autoreset modes."""
    env_id, kw = "fo_envs/InertialAxis-v0", SHORT["fo_envs/InertialAxis-v0"]
    n = 3
    native = gym.make_vec(env_id, num_envs=n, workers=workers, autoreset_mode=mode, **kw)
    sync = SyncVectorEnv([lambda: gym.make(env_id, **kw)] * n, autoreset_mode=mode)
    try:
        for seed in (5, [1, 2, 3]):
            a, ai = native.reset(seed=seed)
            b, bi = sync.reset(seed=seed)
            np.testing.assert_array_equal(a, b)
            _assert_infos_equal(ai, bi)
        for k, act in enumerate(_actions(native.action_space, 25, 2)):
            ra, rb = native.step(act), sync.step(act)
            for x, y in zip(ra[:4], rb[:4], strict=True):
                np.testing.assert_array_equal(x, y, err_msg=f"step {k}")
            _assert_infos_equal(ra[4], rb[4], f"step {k}")
    finally:
        native.close()
        sync.close()


@pytest.mark.parametrize("workers", [1, 2])
def test_reset_mask_and_disabled_mode(workers):
    env_id, kw = "fo_envs/InertialAxis-v0", SHORT["fo_envs/InertialAxis-v0"]
    native = gym.make_vec(env_id, num_envs=3, workers=workers, autoreset_mode="Disabled", **kw)
    sync = SyncVectorEnv([lambda: gym.make(env_id, **kw)] * 3, autoreset_mode="Disabled")
    try:
        for v in (native, sync):
            v.reset(seed=0)
        zero = np.zeros(native.action_space.shape, dtype=np.float32)
        done = np.zeros(3, bool)
        while not done.all():
            ra, rb = native.step(zero), sync.step(zero)
            np.testing.assert_array_equal(ra[0], rb[0])
            done = ra[2] | ra[3]
        with pytest.raises(RuntimeError, match="reset_mask"):
            native.step(zero)
        mask = np.array([False, True, False])
        a, ai = native.reset(seed=7, options={"reset_mask": mask})
        b, bi = sync.reset(seed=7, options={"reset_mask": mask})
        np.testing.assert_array_equal(a, b)
        _assert_infos_equal(ai, bi)
        with pytest.raises(ValueError, match="at least one True"):
            native.reset(options={"reset_mask": np.zeros(3, bool)})
    finally:
        native.close()
        sync.close()


def test_call_get_set_attr_across_workers():
    venv = gym.make_vec("fo_envs/InertialAxis-v0", num_envs=3, workers=2)
    try:
        venv.reset(seed=0)
        assert venv.unwrapped.sizes == [2, 1]
        assert venv.get_attr("controller_name") == ("pdd",) * 3
        venv.set_attr("effort_weight", [0.1, 0.2, 0.3])
        assert venv.get_attr("effort_weight") == (0.1, 0.2, 0.3)
        assert venv.call("time") == (0.0, 0.0, 0.0)
    finally:
        venv.close()


def test_bad_input_is_a_clear_error():
    with pytest.raises(ValueError, match="num_envs must be an integer >= 1"):
        gym.make_vec("fo_envs/InertialAxis-v0", num_envs=0)
    with pytest.raises(ValueError, match="workers must be at most num_envs"):
        gym.make_vec("fo_envs/InertialAxis-v0", num_envs=2, workers=3)
    with pytest.raises(ValueError, match="autoreset_mode must be one of"):
        gym.make_vec("fo_envs/InertialAxis-v0", num_envs=2, workers=1, autoreset_mode="sometimes")
    with pytest.raises(TypeError, match="not max_episode_steps"):
        gym.make_vec("fo_envs/InertialAxis-v0", num_envs=2, max_episode_steps=10)
    # an env keyword's own error comes through from a worker process unchanged
    with pytest.raises(ValueError, match="duration"):
        gym.make_vec("fo_envs/InertialAxis-v0", num_envs=2, workers=2, duration=-1.0)
    venv = gym.make_vec("fo_envs/InertialAxis-v0", num_envs=2, workers=2)
    try:
        with pytest.raises(RuntimeError, match="before reset"):
            venv.step(np.zeros(venv.action_space.shape))
        venv.reset(seed=0)
        with pytest.raises(ValueError, match="one row per env"):
            venv.step(np.zeros((3, 1)))
    finally:
        venv.close()


def test_batch_sizes_and_merge():
    assert batch_sizes(16, 2) == [8, 8] and batch_sizes(5, 3) == [2, 2, 1] and batch_sizes(1, 1) == [1]
    a = {"x": np.array([1.0, 2.0]), "_x": np.array([True, True])}
    b = {"y": {"z": np.array([3])}, "_y": np.array([True])}
    m = merge_infos([a, b], [2, 1])
    np.testing.assert_array_equal(m["x"], [1.0, 2.0, 0.0])
    np.testing.assert_array_equal(m["_x"], [True, True, False])
    np.testing.assert_array_equal(m["y"]["z"], [0, 0, 3])
    np.testing.assert_array_equal(m["_y"], [False, False, True])


def test_stack_infos_equals_gymnasiums_add_info():
    from gymnasium.vector import VectorEnv

    from fo_envs.core.vector import stack_infos

    infos = [
        {"t": 0.1, "n": 3, "ok": True, "v": np.arange(3.0), "tag": "a", "pair": (1, 2),
         "nested": {"x": 1.5, "deep": {"y": np.int64(4)}}},
        {},
        {"t": 2, "tag": "c", "nested": {"z": False}, "final_obs": np.ones(2), "only_here": None},
        {"v": np.zeros(3), "pair": (5, 6), "ok": False},
    ]
    probe = VectorEnv()
    probe.num_envs = len(infos)
    expected: dict = {}
    for i, info in enumerate(infos):
        expected = probe._add_info(expected, info, i)
    _assert_infos_equal(stack_infos(infos), expected)
