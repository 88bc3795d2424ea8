"""The envs in SB3's SubprocVecEnv (worker processes started by "spawn" / "forkserver").

A fresh worker has not imported ``fo_envs``, so the id must carry its module,
``gym.make("fo_envs:fo_envs/ScaraTracking-v0")``, which imports ``fo_envs`` (and so
registers the ids) in the worker. A worker must see the same episode as the env made
in this process with the same seed.
"""

from __future__ import annotations

import multiprocessing

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.env_util import make_vec_env  # noqa: E402
from stable_baselines3.common.vec_env import SubprocVecEnv  # noqa: E402

import fo_envs  # noqa: E402,F401

ENV_ID = "fo_envs/ScaraTracking-v0"
STEPS = 40


def _single_env_obs(seed: int, actions: np.ndarray) -> np.ndarray:
    env = gym.make(ENV_ID)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        obs, *_ = env.step(a)
        out.append(obs)
    env.close()
    return np.stack(out)


def test_subproc_vec_env_matches_the_single_env():
    # SB3's own default: forkserver where it exists (Linux, macOS), else spawn; never fork, so the
    # workers start without this process's registry
    start_method = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"
    seed = 5
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(STEPS, 2, 4)).astype(np.float32)  # a different residual per worker
    vec = make_vec_env(f"fo_envs:{ENV_ID}", n_envs=2, seed=seed, vec_env_cls=SubprocVecEnv,
                       vec_env_kwargs={"start_method": start_method})
    try:
        obs = [vec.reset()]
        for a in actions:
            o, _, dones, _ = vec.step(a)
            assert not dones.any()  # the episode is 3120 steps
            obs.append(o)
    finally:
        vec.close()
    obs = np.stack(obs)  # (steps + 1, n_envs, obs_dim)
    for i in range(2):  # make_vec_env seeds worker i with seed + i
        np.testing.assert_array_equal(obs[:, i], _single_env_obs(seed + i, actions[:, i]))
