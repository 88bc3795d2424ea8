"""``--algo sbx_sac`` (SBX's SAC in JAX, the jax extra) end to end: it trains from its recipe, starts at the
zero residual, keeps the checkpoint chosen on the validation seeds, writes a slim policy that evaluates
with numpy alone (no JAX), and ``fo-envs train`` / ``fo-envs eval`` run it as they run SB3's SAC."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("sbx", reason="SBX is the jax extra: pip install -c constraints.txt -e '.[train,jax]'")

import fo_envs  # noqa: E402,F401
from agents.load import load_agent  # noqa: E402
from agents.recipes import load_recipe, recipe_envs  # noqa: E402
from agents.train import DEFAULT_HYPERPARAMETERS, _build_model, make_env, train_model  # noqa: E402
from baselines.policies import SLIM_SUFFIX, MLPPolicy, make_policy, sidecar_env_kwargs  # noqa: E402

ENV_ID = "fo_envs/InertialAxis-v0"
NAME = "InertialAxis-v0_pdd_sbx_sac_seed0"


def _obs(n=200, seed=200_000_000):
    env = gym.make(ENV_ID, task="benchmark", controller="pdd")
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(n - 1):
        obs, _, term, trunc, _ = env.step(np.zeros(1, dtype=np.float32))
        if term or trunc:
            break
        out.append(obs)
    return np.stack(out)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("sbx")
    # 1000 steps before learning_starts, 500 gradient steps after (train_freq 2); validation at 1000 and 2000
    model, path, sidecar = train_model(ENV_ID, algo="sbx_sac", steps=2000, seed=0, out_dir=out,
                                       progress=False, eval_freq=1000, validation_episodes=2, log_every=1000)
    return model, path, sidecar


def test_recipes_match_sac():
    assert recipe_envs("sbx_sac") == recipe_envs("sac")
    for env_id in recipe_envs("sac"):
        assert load_recipe("sbx_sac", env_id).entry == load_recipe("sac", env_id).entry


def test_starts_at_the_zero_residual():
    hp = DEFAULT_HYPERPARAMETERS["sbx_sac"]
    model = _build_model("sbx_sac", make_env(ENV_ID, {"controller": "pdd", "task": "benchmark"}), hp, 0)
    action, _ = model.predict(_obs(50), deterministic=True)
    assert np.abs(action).max() < 0.05  # init_scale 0.01 on the mean head: ~ the classical controller
    params = model.policy.actor_state.params["params"]
    assert np.allclose(np.asarray(params["Dense_3"]["bias"]), hp["log_std_init"])  # the exploration's std


def test_files_sidecar_and_selected_checkpoint(trained):
    model, path, side = trained
    assert side["algo"] == "sbx_sac" and side["base"] == "pdd" and side["steps"] == 2000
    assert side["versions"]["sbx-rl"] != "not installed" and side["versions"]["jax"] != "not installed"
    assert side["recipe"]["file"] == "agents/hyperparams/sbx_sac.yml"
    assert [c["step"] for c in side["validation"]["checkpoints"]] == [1000, 2000]
    # the model returned (and saved) is the selected checkpoint: replaying it gives its validation returns
    env = make_env(ENV_ID, side["env_kwargs"])
    best = next(c for c in side["validation"]["checkpoints"] if c["step"] == side["selected_step"])
    for seed, want in zip(side["validation"]["seeds"], best["returns"], strict=True):
        obs, _ = env.reset(seed=seed)
        total, done = 0.0, False
        while not done:
            obs, r, term, trunc, _ = env.step(model.predict(obs, deterministic=True)[0])
            total, done = total + float(r), term or trunc
        assert total == pytest.approx(want, rel=1e-9, abs=1e-12)
    reloaded, side2 = load_agent(path)
    obs = _obs()
    assert side2 == side
    np.testing.assert_array_equal(reloaded.predict(obs, deterministic=True)[0],
                                  model.predict(obs, deterministic=True)[0])


def test_slim_policy_is_numpy_and_equals_sbx(trained):
    model, path, _ = trained
    slim = path.with_name(NAME + SLIM_SUFFIX)
    assert slim.is_file() and slim.stat().st_size < 200_000
    env = gym.make(ENV_ID, **sidecar_env_kwargs(json.loads(path.with_suffix(".json").read_text())))
    policy = make_policy(slim, env)
    assert isinstance(policy.model, MLPPolicy)
    obs = _obs()
    want = model.predict(obs, deterministic=True)[0]
    got = policy.predict(obs, deterministic=True)[0]
    assert got.shape == want.shape == (len(obs), 1)
    assert np.abs(want).max() > 1e-4  # trained: not the all-zero start, so the layers are really compared
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6)  # float32 rounding (XLA vs numpy)
    single = policy.predict(obs[0])[0]
    assert single.shape == (1,) and np.allclose(single, got[0])


def test_slim_policy_evaluates_without_jax(trained):
    _, path, _ = trained
    code = (
        "import sys; sys.modules['jax'] = None; sys.modules['sbx'] = None; sys.modules['flax'] = None\n"
        "import gymnasium as gym, numpy as np, fo_envs\n"
        "from baselines.policies import make_policy\n"
        f"env = gym.make({ENV_ID!r}, task='benchmark', controller='pdd')\n"
        f"p = make_policy({str(path.with_name(NAME + SLIM_SUFFIX))!r}, env)\n"
        "obs, _ = env.reset(seed=0); a, _ = p.predict(obs, deterministic=True)\n"
        "assert 'jax' not in {m.split('.')[0] for m in sys.modules if sys.modules[m] is not None}\n"
        "print(a.shape, type(p.model).__name__)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")})
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip() == "(1,) MLPPolicy"


@pytest.mark.slow
def test_cli_train_then_eval(tmp_path):
    fo = [sys.executable, "-m", "fo_envs.cli"]
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    proc = subprocess.run([*fo, "train", ENV_ID, "--algo", "sbx_sac", "--steps", "1200", "--eval-freq", "600",
                           "--out", "agents", "--log-every", "600"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    side = json.loads((tmp_path / "agents" / f"{NAME}.json").read_text())
    assert side["algo"] == "sbx_sac" and side["steps"] == 1200 and "--algo sbx_sac" in side["command"]
    proc = subprocess.run([*fo, "eval", ENV_ID, "--policy", f"agents/{NAME}{SLIM_SUFFIX}", "--task",
                           "benchmark", "--episodes", "1", "--out", "eval", "--no-progress"], cwd=tmp_path,
                          env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    (line,) = (tmp_path / "eval" / "results.jsonl").read_text().splitlines()
    row = json.loads(line)
    assert row["policy_kind"] == "agent" and row["controller"] == "pdd" and math.isfinite(row["reward"])
