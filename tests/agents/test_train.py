"""agents.train / agents.load: a short real training run, the saved files, reload, bad input."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import fo_envs  # noqa: E402,F401
from agents.load import load_agent  # noqa: E402
from agents.train import ALGOS, train, train_model  # noqa: E402

ENV_ID = "fo_envs/ScaraTracking-v0"
SIDECAR_KEYS = {"algo", "env_id", "base", "env_kwargs", "steps", "seed", "command", "hyperparameters",
                "versions", "wall_time_s"}


def _rollout_obs(n=300, seed=0):
    env = gym.make(ENV_ID, controller="kdhd")
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(n - 1):
        obs, *_ = env.step(np.zeros(4, dtype=np.float32))
        out.append(obs)
    env.close()
    return np.stack(out)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("agent")
    model, path, sidecar = train_model(ENV_ID, algo="sac", base="kdhd", steps=2500, seed=0, out_dir=out,
                                       progress=False, command="pytest short run")
    return model, path, sidecar


def test_files_and_sidecar(trained):
    _, path, _ = trained
    assert path.suffix == ".zip" and path.is_file()
    side = json.loads(path.with_suffix(".json").read_text())
    assert SIDECAR_KEYS <= set(side)
    assert side["algo"] == "sac" and side["env_id"] == ENV_ID and side["base"] == "kdhd"
    assert side["env_kwargs"]["controller"] == "kdhd"
    assert side["env_kwargs"]["action_mode"] == "residual"
    assert side["steps"] == 2500 and side["seed"] == 0
    assert side["command"] == "pytest short run"
    assert side["hyperparameters"]["gamma"] == pytest.approx(0.98)
    assert {"stable-baselines3", "torch", "gymnasium", "mujoco"} <= set(side["versions"])
    assert (path.parent / "progress.csv").is_file()
    assert (path.parent / "monitor.csv").is_file()


def test_reload_gives_identical_finite_bounded_actions(trained):
    model, path, _ = trained
    loaded, side = load_agent(path)
    assert side["algo"] == "sac"
    obs = _rollout_obs()
    a_mem, _ = model.predict(obs, deterministic=True)
    a_load, _ = loaded.predict(obs, deterministic=True)
    assert a_load.shape == (len(obs), 4)
    assert np.all(np.isfinite(a_load))
    assert np.all(np.abs(a_load) <= 1.0)
    np.testing.assert_array_equal(a_mem, a_load)
    # the same model is found from the sidecar's path too
    again, _ = load_agent(path.with_suffix(".json"))
    np.testing.assert_array_equal(again.predict(obs, deterministic=True)[0], a_load)


def test_policy_starts_near_zero_residual(tmp_path):
    # steps below learning_starts: no gradient step, so this is the initial policy
    model, _, _ = train_model(ENV_ID, steps=200, seed=1, out_dir=tmp_path, progress=False)
    a, _ = model.predict(_rollout_obs(100), deterministic=True)
    assert np.abs(a).max() < 0.05


def test_train_returns_path_and_is_seeded(tmp_path):
    p1 = train(ENV_ID, steps=1100, seed=3, out_dir=tmp_path / "a", progress=False)
    p2 = train(ENV_ID, steps=1100, seed=3, out_dir=tmp_path / "b", progress=False)
    assert p1.name == p2.name == "ScaraTracking-v0_kdhd_sac_seed3.zip"
    side = json.loads(p1.with_suffix(".json").read_text())
    assert side["command"].startswith("fo-envs train fo_envs/ScaraTracking-v0 --algo sac --base kdhd")
    obs = _rollout_obs(50)
    a1 = load_agent(p1)[0].predict(obs, deterministic=True)[0]
    a2 = load_agent(p2)[0].predict(obs, deterministic=True)[0]
    np.testing.assert_allclose(a1, a2, atol=1e-6)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"algo": "dqn"}, "valid: " + ", ".join(ALGOS)),
        ({"steps": 0}, "steps must be a positive integer"),
        ({"steps": -5}, "steps must be a positive integer"),
        ({"base": "pid"}, "valid: kd, kdhd, khd"),
        ({"env_kwargs": {"action_mode": "direct"}}, "valid: 'residual'"),
        ({"env_kwargs": {"controller": "kd"}}, "valid: 'kdhd'"),
        ({"eval_freq": 0}, "eval_freq"),
        ({"reward_scale": 0.0}, "reward_scale"),
        ({"reward_scale": float("nan")}, "reward_scale"),
    ],
)
def test_bad_input(tmp_path, kwargs, match):
    with pytest.raises(ValueError, match=match):
        train(ENV_ID, out_dir=tmp_path, progress=False, **kwargs)


def test_unknown_env_id(tmp_path):
    with pytest.raises(ValueError, match="ScaraTracking-v0"):
        train("fo_envs/Nope-v0", out_dir=tmp_path)


def test_load_missing(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_agent(tmp_path / "nothing.zip")
