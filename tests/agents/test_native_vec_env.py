"""SB3's VecEnv over the native vector env (agents.vec_env): what SB3's DummyVecEnv of gym.make envs
gives, step for step (observations, rewards, dones, terminal observations, the timeout flag, each
env's info), and `fo-envs train --n-envs` trains through it."""

from __future__ import annotations

import csv
import json

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

import fo_envs  # noqa: E402,F401
from agents.train import train  # noqa: E402
from agents.vec_env import NativeVecEnv, env_info, env_infos  # noqa: E402

AXIS = "fo_envs/InertialAxis-v0"
SHORT = dict(duration=0.05)  # 10-step episodes


def _same(a, b) -> bool:
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(a, b, equal_nan=a.dtype.kind == "f")
    return a == b or (a != a and b != b)  # NaN (e.g. a settling time never reached) equals NaN


@pytest.mark.parametrize("workers", [1, 2])
def test_native_vec_env_equals_dummy_vec_env(workers):
    n = 3
    native = NativeVecEnv(gym.make_vec(AXIS, num_envs=n, workers=workers, autoreset_mode="SameStep", **SHORT))
    dummy = DummyVecEnv([lambda: gym.make(AXIS, **SHORT)] * n)
    try:
        for v in (native, dummy):
            v.seed(11)
        np.testing.assert_array_equal(native.reset(), dummy.reset())
        assert all(_same(a, b) for a, b in zip(native.reset_infos, dummy.reset_infos, strict=True))
        rng = np.random.default_rng(0)
        ended = 0
        for k in range(25):
            act = rng.uniform(-1, 1, size=(n, 1)).astype(np.float32)
            native.step_async(act)
            dummy.step_async(act)
            (oa, ra, da, ia), (ob, rb, db, ib) = native.step_wait(), dummy.step_wait()
            np.testing.assert_array_equal(oa, ob, err_msg=f"step {k}")
            np.testing.assert_array_equal(ra, rb)
            assert ra.dtype == rb.dtype
            np.testing.assert_array_equal(da, db)
            for i in range(n):
                assert _same(ia[i], ib[i]), (k, i, sorted(ia[i]), sorted(ib[i]))
            assert all(_same(a, b) for a, b in zip(native.reset_infos, dummy.reset_infos, strict=True))
            ended += int(da.sum())
        assert ended >= n  # every env crossed an episode's end (a truncation: TimeLimit.truncated)
        assert native.get_attr("controller_name", [1]) == ["pdd"]
        assert native.env_method("classical_episode", 0, indices=[2])[0].keys() == \
            dummy.env_method("classical_episode", 0, indices=[2])[0].keys()
        assert native.env_is_wrapped(gym.Wrapper) == [False] * n
    finally:
        native.close()
        dummy.close()


def test_native_vec_env_refuses_other_modes():
    venv = gym.make_vec(AXIS, num_envs=2, workers=1)
    with pytest.raises(ValueError, match="same-step autoreset"):
        NativeVecEnv(venv)
    venv.close()
    with pytest.raises(TypeError, match="ControlledVectorEnv"):
        NativeVecEnv(gym.vector.SyncVectorEnv([lambda: gym.make(AXIS)]))


def test_env_info_takes_one_env_out_of_the_dict_of_arrays():
    infos = {"a": np.array([1.0, 2.0]), "_a": np.array([True, False]),
             "b": {"c": np.array([3, 4]), "_c": np.array([True, True])}, "_b": np.array([False, True])}
    assert env_info(infos, 0) == {"a": 1.0}
    assert env_info(infos, 1) == {"b": {"c": 4}}
    assert env_infos(infos, 2) == [{"a": 1.0}, {"b": {"c": 4}}]


def test_env_infos_is_env_info_of_every_env():
    """The usual step's conversion (every array read once) gives each env's dict as env_info does:
    the same keys (a masked-out key left out), values and Python types, rows of 2-D arrays, objects."""
    from fo_envs.core.vector import stack_infos

    per_env = [{"time": 0.01 * i, "diverged": False, "gain_set": i,
                "terms": {"a": float(i), **({"b": -1.0} if i % 2 else {})}, "vec": np.arange(3.0) + i,
                "name": f"env{i}"} for i in range(5)]
    stacked = stack_infos(per_env)
    got = env_infos(stacked, 5)
    for i, info in enumerate(got):
        want = env_info(stacked, i)
        assert info.keys() == want.keys() and info["terms"] == want["terms"]
        for k in ("time", "diverged", "gain_set", "name"):
            assert info[k] == want[k] and type(info[k]) is type(want[k]), k
        np.testing.assert_array_equal(info["vec"], want["vec"])
        assert info == {**per_env[i], "vec": info["vec"]}


def test_train_with_n_envs(tmp_path):
    path = train(AXIS, steps=400, seed=0, out_dir=tmp_path, progress=False, n_envs=2, eval_freq=200,
                 validation_episodes=1)
    side = json.loads(path.with_suffix(".json").read_text())
    assert side["n_envs"] == 2 and "--n-envs 2" in side["command"]
    lines = (tmp_path / "monitor.csv").read_text().splitlines()[1:]
    episodes = list(csv.DictReader(lines))
    assert len(episodes) == 2  # 400 steps on 2 envs: one 200-step episode each
    assert all(int(e["l"]) == 200 for e in episodes)
    with pytest.raises(ValueError, match="n_envs must be a positive integer"):
        train(AXIS, steps=10, out_dir=tmp_path / "x", progress=False, n_envs=0)
