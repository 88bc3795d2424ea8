"""rl-zoo3 interop: ``python -m rl_zoo3.train --algo sac --env fo_envs/ScaraTracking-v0 --gym-packages
fo_envs`` trains on our env from our recipe's entry (docs/scaling.md).

rl-zoo3 passes every key of an entry it does not know to the algorithm's constructor, so the
project's own keys (agents/hyperparams/sac.yml: reward_scale, init_scale, log_std_init, base,
eval_freq) make ``SAC.__init__`` raise; the entry without them (the rest is rl-zoo3's format:
n_timesteps, policy, policy_kwargs as a mapping, SB3 arguments, env_kwargs) trains."""

from __future__ import annotations

import subprocess
import sys

import pytest
import yaml

pytest.importorskip("rl_zoo3", reason="rl-zoo3 is not installed (pip install -e '.[zoo]')")

ENV_ID = "fo_envs/ScaraTracking-v0"
#: keys of our recipes that are not rl-zoo3's or SB3's (agents/recipes.py)
OWN_KEYS = ("reward_scale", "init_scale", "log_std_init", "action_noise_std", "base", "eval_freq")


@pytest.mark.slow
def test_rl_zoo3_trains_on_our_env_from_our_recipe_entry(tmp_path):
    from stable_baselines3 import SAC

    from agents.recipes import read_recipes, recipe_file

    entry = read_recipes(recipe_file("sac"))[ENV_ID]
    assert set(OWN_KEYS) & set(entry), "the recipe no longer has own keys: drop the conversion"
    zoo_entry = {k: v for k, v in entry.items() if k not in OWN_KEYS}
    conf = tmp_path / "sac.yml"
    conf.write_text(yaml.safe_dump({ENV_ID: zoo_entry}))
    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", "sac", "--env", ENV_ID,
           "--gym-packages", "fo_envs", "-conf", str(conf), "-n", "300", "--eval-freq", "-1",
           "--seed", "0", "-f", str(tmp_path / "logs")]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1200, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    (model,) = (tmp_path / "logs" / "sac").glob("*/fo_envs-ScaraTracking-v0.zip")
    # the model acts on our env: its spaces are the env's (residual mode, the recipe's env_kwargs)
    import gymnasium as gym

    import fo_envs  # noqa: F401  (registers the ids)

    env = gym.make(ENV_ID, **zoo_entry["env_kwargs"])
    agent = SAC.load(model, device="cpu")
    assert agent.observation_space == env.observation_space and agent.action_space == env.action_space
    obs, _ = env.reset(seed=0)
    action, _ = agent.predict(obs, deterministic=True)
    assert env.action_space.contains(action)
    env.close()
