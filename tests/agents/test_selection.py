"""A short real training run through a recipe: seeds with roles, checkpoint selection on the
validation seeds, the slim policy; the multi-seed driver; ``fo-envs train`` with a recipe."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import fo_envs  # noqa: E402,F401
from agents.multiseed import run_dir, train_seeds  # noqa: E402
from agents.train import train, train_model  # noqa: E402
from baselines.policies import AgentPolicy, make_policy  # noqa: E402
from fo_envs.core import seeds as seedmod  # noqa: E402
from fo_envs.core.controlled_env import ControlledEnv  # noqa: E402
from fo_envs.core.seeds import role_of, train_env_seed, validation_seeds  # noqa: E402

AXIS = "fo_envs/InertialAxis-v0"  # 200-step episodes
RECIPE = """\
fo_envs/InertialAxis-v0:
  n_timesteps: 700
  policy: MlpPolicy
  policy_kwargs: {net_arch: [32, 32]}
  learning_starts: 100
  train_freq: 2
  gradient_steps: 1
  reward_scale: 100
  eval_freq: 300
  env_kwargs: {task: benchmark}
"""


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """700 steps from a recipe file, with a spy on every reset seed of every ControlledEnv."""
    folder = tmp_path_factory.mktemp("selection")
    recipe = folder / "sac.yml"
    recipe.write_text(RECIPE)
    seen = []
    original = ControlledEnv.reset

    def spy(self, *, seed=None, options=None):
        seen.append(seed)
        return original(self, seed=seed, options=options)

    mp = pytest.MonkeyPatch()
    mp.setattr(ControlledEnv, "reset", spy)
    try:
        model, path, sidecar = train_model(AXIS, seed=3, out_dir=folder / "out", progress=False,
                                           recipe=recipe, validation_episodes=2)
    finally:
        mp.undo()
    return model, path, sidecar, seen, recipe


def test_recipe_values_used_and_recorded(run):
    model, path, side, _, recipe = run
    assert side["steps"] == 700 and side["env_kwargs"]["task"] == "benchmark"
    assert side["hyperparameters"]["reward_scale"] == 100 and side["hyperparameters"]["net_arch"] == [32, 32]
    assert side["hyperparameters"]["train_freq"] == 2 and model.train_freq.frequency == 2
    assert side["recipe"]["file"] == str(recipe) and side["recipe"]["entry"] == AXIS
    assert len(side["recipe"]["sha256"]) == 64 and side["recipe"]["content"]["n_timesteps"] == 700
    assert f"--recipe {recipe}" in side["command"]
    assert json.loads(path.with_suffix(".json").read_text()) == json.loads(json.dumps(side, default=str))


def test_no_test_seed_is_touched_and_roles_hold(run):
    _, _, side, seen, _ = run
    seeded = [s for s in seen if s is not None]
    assert all(role_of(s) != "test" for s in seeded)
    # the first training reset uses the run's train_env seed; later episodes continue its stream
    assert seeded[0] == train_env_seed(3, 0) == side["train_env_seed"]
    assert [s for s in seeded if role_of(s) == "train_env"] == [train_env_seed(3, 0)]
    # every evaluation (steps 300, 600 and the end, 700) plays exactly the validation seeds, in order
    val = [s for s in seeded if role_of(s) == "validation"]
    assert val == validation_seeds(2) * 3
    assert set(map(role_of, seeded)) == {"train_env", "validation"}


def test_checkpoint_selected_by_the_rule(run):
    model, path, side, _, _ = run
    val = side["validation"]
    assert val["seeds"] == validation_seeds(2)
    assert [c["step"] for c in val["checkpoints"]] == [300, 600, 700]
    means = [c["mean_return"] for c in val["checkpoints"]]
    for c in val["checkpoints"]:
        assert c["mean_return"] == pytest.approx(np.mean(c["returns"])) and len(c["returns"]) == 2
    assert val["selected_step"] == side["selected_step"] == seedmod.select_checkpoint([300, 600, 700], means)
    assert "highest mean validation return" in val["why"]
    # the saved model is the selected checkpoint: replaying the validation episodes gives its returns
    best = next(c for c in val["checkpoints"] if c["step"] == val["selected_step"])
    policy = make_policy(path, _env(side))
    assert _returns(policy, side, validation_seeds(2)) == pytest.approx(best["returns"], abs=1e-12)


def _env(side):
    return gym.make(AXIS, **side["env_kwargs"])


def _returns(policy, side, seeds):
    env = _env(side)
    out = []
    for s in seeds:
        obs, _ = env.reset(seed=s)
        total, done = 0.0, False
        while not done:
            obs, r, te, tr, _ = env.step(policy.predict(obs, deterministic=True)[0])
            total += r
            done = te or tr
        out.append(total)
    return out


def test_slim_policy_acts_exactly_as_the_full_model(run):
    model, path, side, _, _ = run
    slim = path.with_name(side["policy"])
    assert slim.name.endswith(".policy.pt") and slim.stat().st_size < path.stat().st_size / 3
    assert slim.stat().st_size < 1_000_000
    env = _env(side)
    policy = make_policy(slim, env)
    assert isinstance(policy, AgentPolicy) and policy.sidecar["name"] == side["name"]
    obs = np.stack([env.reset(seed=s)[0] for s in validation_seeds(3)] + [env.observation_space.sample()
                                                                         for _ in range(50)])
    actions = policy.predict(obs, deterministic=True)[0]
    np.testing.assert_array_equal(actions, model.predict(obs, deterministic=True)[0])
    np.testing.assert_array_equal(actions, make_policy(path, env).predict(obs, deterministic=True)[0])


def test_train_seed_must_be_a_training_seed(tmp_path):
    with pytest.raises(ValueError, match="300000000 is a test seed, not a train seed; train seeds are 0"):
        train(AXIS, steps=10, seed=300_000_000, out_dir=tmp_path, progress=False)
    with pytest.raises(ValueError, match="seed -1 is in no seed role"):
        train(AXIS, steps=10, seed=-1, out_dir=tmp_path, progress=False)


# ---- the multi-seed driver --------------------------------------------------------------
def test_two_seeds_two_jobs_and_a_failed_seed_does_not_stop_the_others(tmp_path):
    recipe = tmp_path / "sac.yml"
    recipe.write_text(RECIPE.replace("n_timesteps: 700", "n_timesteps: 120").replace("eval_freq: 300",
                                                                                     "eval_freq: 60"))
    lines = []
    results = train_seeds(AXIS, "sac", seeds=[0, 1], jobs=2, out_root=tmp_path / "out", print_fn=lines.append,
                          recipe=str(recipe), validation_episodes=1)
    assert [r["seed"] for r in results] == [0, 1] and all(r["status"] == "ok" for r in results)
    for k in (0, 1):
        folder = run_dir(tmp_path / "out", AXIS, "sac", k)
        assert folder == tmp_path / "out" / "InertialAxis-v0" / "sac" / f"seed{k}"
        side = json.loads((folder / f"InertialAxis-v0_pdd_sac_seed{k}.json").read_text())
        assert side["seed"] == k and [c["step"] for c in side["validation"]["checkpoints"]] == [60, 120]
        assert (folder / f"InertialAxis-v0_pdd_sac_seed{k}.policy.pt").is_file()
        assert (folder.parent / f"seed{k}.log").read_text().count("reward_per_step") >= 1
    assert "2 of 2 seeds trained" in lines[-1]
    assert sum("done in" in line for line in lines) == 2
    # a seed whose run raises (its out folder is a file) is reported; the other seed still trains
    blocked = run_dir(tmp_path / "bad", AXIS, "sac", 4)
    blocked.parent.mkdir(parents=True)
    blocked.write_text("in the way")
    mixed = train_seeds(AXIS, "sac", seeds=[4, 5], jobs=1, out_root=tmp_path / "bad", print_fn=lines.append,
                        recipe=str(recipe), validation_episodes=1)
    assert [r["status"] for r in mixed] == ["failed", "ok"]
    assert "exists and is not a folder" in mixed[0]["error"] and "1 of 2 seeds trained" in lines[-1]
    assert "FAILED" in lines[-1] and (run_dir(tmp_path / "bad", AXIS, "sac", 5)).is_dir()


def test_driver_bad_input(tmp_path):
    with pytest.raises(ValueError, match="seed 200000000 is a validation seed, not a train seed"):
        train_seeds(AXIS, seeds=[200_000_000], out_root=tmp_path)
    with pytest.raises(ValueError, match="distinct"):
        train_seeds(AXIS, seeds=[1, 1], out_root=tmp_path)
    with pytest.raises(ValueError, match="jobs must be a positive integer"):
        train_seeds(AXIS, seeds=[1], jobs=0, out_root=tmp_path)
    with pytest.raises(ValueError, match="no entry for 'fo_envs/PuuContact-v0'"):
        train_seeds("fo_envs/PuuContact-v0", "td3", seeds=[1], out_root=tmp_path)
    assert not any(tmp_path.iterdir())


# ---- the CLI ------------------------------------------------------------------------------
def test_cli_train_uses_the_recipe_and_flags_override(tmp_path, capsys):
    from fo_envs.cli import main

    recipe = tmp_path / "sac.yml"
    recipe.write_text(RECIPE)
    assert main(["train", AXIS, "--recipe", str(recipe), "--steps", "150", "--eval-freq", "100",
                 "--out", str(tmp_path / "one"), "--log-every", "50"]) == 0
    side = json.loads((tmp_path / "one" / "InertialAxis-v0_pdd_sac_seed0.json").read_text())
    assert side["steps"] == 150 and side["hyperparameters"]["eval_freq"] == 100  # the flags
    assert side["hyperparameters"]["net_arch"] == [32, 32] and side["env_kwargs"]["task"] == "benchmark"
    assert side["recipe"]["file"] == str(recipe)
    assert "selected the checkpoint at step" in capsys.readouterr().out
    # --seeds: one folder per seed under OUT, and the summary
    assert main(["train", AXIS, "--recipe", str(recipe), "--steps", "60", "--seeds", "7", "8", "--jobs", "2",
                 "--out", str(tmp_path / "many")]) == 0
    out = capsys.readouterr().out
    assert "2 of 2 seeds trained" in out
    for k in (7, 8):
        assert (tmp_path / "many" / "InertialAxis-v0" / "sac" / f"seed{k}" /
                f"InertialAxis-v0_pdd_sac_seed{k}.policy.pt").is_file()


def test_cli_bad_recipe_is_a_usage_error(tmp_path, capsys):
    from fo_envs.cli import main

    recipe = tmp_path / "sac.yml"
    recipe.write_text("fo_envs/InertialAxis-v0: {n_timesteps: 10, policy: MlpPolicy, batch: 3}\n")
    with pytest.raises(SystemExit) as info:
        main(["train", AXIS, "--recipe", str(recipe), "--out", str(tmp_path / "x")])
    assert info.value.code == 2
    assert "unknown key 'batch' for sac" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("algo, extra", [("td3", "  learning_starts: 20\n  action_noise_std: 0.1\n"),
                                         ("ppo", "  n_steps: 64\n  batch_size: 32\n  n_epochs: 1\n")])
def test_slim_td3_and_ppo_policies_act_as_the_full_model(tmp_path, algo, extra):
    recipe = tmp_path / f"{algo}.yml"
    recipe.write_text(f"{AXIS}:\n  n_timesteps: 128\n  policy: MlpPolicy\n"
                      f"  policy_kwargs: {{net_arch: [16, 16]}}\n  reward_scale: 100\n{extra}")
    model, path, side = train_model(AXIS, algo=algo, out_dir=tmp_path / "out", progress=False, recipe=recipe,
                                    validation_episodes=1)
    env = _env(side)
    obs = np.stack([env.observation_space.sample() for _ in range(100)])
    slim = make_policy(path.with_name(side["policy"]), env)
    expected = model.predict(obs, deterministic=True)[0]
    np.testing.assert_array_equal(slim.predict(obs, deterministic=True)[0], expected)
