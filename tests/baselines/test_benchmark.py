"""Benchmark rows (task="benchmark" on the test seeds), the benchmark plan and its process pool."""

import json
import shutil

import pytest

from baselines.leaderboard import aggregate, load_rows
from baselines.runner import (
    RESULTS_FILE,
    benchmark_plan,
    episode_seeds,
    evaluate,
    planned_keys,
    row_key,
    run_plan,
    write_rows,
)
from fo_envs.cli import main
from fo_envs.core.seeds import assert_role, test_seeds

AXIS = "fo_envs/InertialAxis-v0"  # 200 steps an episode: the fast env
VOLATILE = ("timestamp",)


def _stable(row):
    return {k: v for k, v in row.items() if k not in VOLATILE}


def test_benchmark_rows_are_on_the_test_seeds_with_their_conditions_and_terms(tmp_path):
    rows = evaluate(AXIS, "pdd", episodes=3, task="benchmark", out_dir=tmp_path, progress=False)
    assert [r["eval_seed"] for r in rows] == test_seeds(3)
    for r in rows:
        assert_role(r["eval_seed"], "test")
        assert r["task"] == "benchmark" and r["split"] == "test" and r["env_kwargs"]["task"] == "benchmark"
        assert r["policy_kind"] == "classical" and r["algo"] is None and r["train_seed"] is None
        assert set(r["conditions"]) == {"step", "inertia"}  # what the reset info said was drawn
        assert r["reward"] == pytest.approx(sum(r["reward_terms"].values()), rel=1e-12)
        assert r["reward_terms"]["effort"] < 0 and r["cost"] == r["metrics"]["cost"]
    assert len({r["conditions"]["step"] for r in rows}) == 3  # each test seed draws its own episode
    (line,) = [json.loads(x) for x in (tmp_path / RESULTS_FILE).read_text().splitlines()][:1]
    assert line["eval_seed"] == test_seeds(1)[0]


def test_the_benchmark_defaults_to_20_test_episodes_and_refuses_a_seed_with_a_split():
    assert episode_seeds(task="benchmark") == (test_seeds(20), "test")
    assert episode_seeds(5, task="benchmark") == (test_seeds(5), "test")
    assert episode_seeds(2, seed=7, task="benchmark") == ([7, 8], None)  # explicit seeds: no split
    assert episode_seeds(task="paper") == (list(range(5)), None)
    with pytest.raises(ValueError, match="give a seed or a split, not both"):
        episode_seeds(2, seed=0, split="test")
    with pytest.raises(ValueError, match="unknown split 'val'; valid: 'test'"):
        episode_seeds(2, split="val")
    with pytest.raises(ValueError, match="task='benchmark' but env_kwargs ask for task='paper'"):
        evaluate(AXIS, "pd", episodes=1, task="benchmark", env_kwargs={"task": "paper"}, progress=False)


def test_schema_1_and_2_keys_of_the_same_measurement_are_equal(tmp_path):
    v1 = {"env_id": "x", "policy": "p", "seed": 3, "reward": 1.0, "env_kwargs": {}}
    v2 = {"schema": 2, "env_id": "x", "policy": "p", "eval_seed": 3, "reward": 2.0, "env_kwargs": {}}
    assert row_key(v1) == row_key(v2)
    path = tmp_path / RESULTS_FILE
    write_rows([v1], path)
    assert write_rows([v2], path) == 1 and [r["reward"] for r in load_rows(tmp_path)] == [2.0]


def test_cli_eval_benchmark(tmp_path, capsys):
    argv = ["eval", AXIS, "--policy", "pd", "--task", "benchmark", "--episodes", "2", "--out", str(tmp_path),
            "--no-progress"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert f"{AXIS} [task=benchmark]" in out and "fewer than the benchmark's 20" in out
    assert [r["eval_seed"] for r in load_rows(tmp_path)] == test_seeds(2)
    with pytest.raises(SystemExit):
        main([*argv, "--seed", "1", "--split", "test"])
    assert "give a seed or a split, not both" in capsys.readouterr().err


def _fake_agent(root, env_id, seed):
    """A published benchmark agent in agents.multiseed's layout, as a tiny TD3 zip (untrained)."""
    sb3 = pytest.importorskip("stable_baselines3")
    import gymnasium as gym

    kw = {"task": "benchmark", "controller": "pdd", "action_mode": "residual"}
    out = root / env_id.split("/")[-1] / "td3" / f"seed{seed}"
    out.mkdir(parents=True)
    name = f"InertialAxis-v0_pdd_td3_seed{seed}"
    sb3.TD3("MlpPolicy", gym.make(env_id, **kw), policy_kwargs={"net_arch": [8]}, seed=seed,
            device="cpu").save(out / name)
    (out / f"{name}.json").write_text(json.dumps({
        "algo": "td3", "env_id": env_id, "base": "pdd", "env_kwargs": kw, "seed": seed,
        "model": f"{name}.zip", "policy": f"{name}.policy.pt", "command": f"fo-envs train --seed {seed}"}))
    return out / f"{name}.zip"  # no slim file here: the plan falls back to the zip


def test_benchmark_plan_has_every_classical_controller_and_every_agent_seed(tmp_path):
    import fo_envs

    models = [_fake_agent(tmp_path, AXIS, k) for k in (0, 1)]
    (tmp_path / "InertialAxis-v0" / "td3" / "seed9").mkdir()
    (tmp_path / "InertialAxis-v0" / "td3" / "seed9" / "paper.json").write_text(
        json.dumps({"env_id": AXIS, "env_kwargs": {}}))  # a paper-task agent: not on the benchmark
    plan = benchmark_plan(tmp_path, episodes=2)
    classical = [(i["env_id"], i["policy"]) for i in plan
                 if i["policy"] in fo_envs.ENVS[i["env_id"]].controllers]
    assert classical == [(e, c) for e, s in fo_envs.ENVS.items() for c in s.controllers]
    agents = [i for i in plan if (i["env_id"], i["policy"]) not in classical]
    assert [i["policy"] for i in agents] == [m.as_posix() for m in models]
    assert all(i["split"] == "test" and i["episodes"] == 2 and i["env_kwargs"] == {"task": "benchmark"}
               for i in plan)


def test_the_plan_runs_two_jobs_at_once_and_gives_the_serial_rows(tmp_path):
    models = [_fake_agent(tmp_path / "agents", AXIS, k) for k in (0, 1)]
    plan = [i for i in benchmark_plan(tmp_path / "agents", episodes=2) if i["env_id"] == AXIS]
    assert len(plan) == 4  # pd, pdd, two agent seeds
    lines = []
    parallel = run_plan(plan, tmp_path / "par", jobs=2, print_fn=lambda *a, **k: lines.append(a[0]))
    assert len(lines) == 4 and lines[-1].startswith("[4/4] ")
    serial = [row for i in plan for row in evaluate(i["env_id"], i["policy"], episodes=2, split="test",
                                                    env_kwargs=i["env_kwargs"], progress=False)]
    assert [_stable(r) for r in parallel] == [_stable(r) for r in serial]
    assert sorted(map(row_key, load_rows(tmp_path / "par"))) == sorted(planned_keys(plan))
    agent_rows = [r for r in parallel if r["policy_kind"] == "agent"]
    assert sorted({(r["train_seed"], r["algo"]) for r in agent_rows}) == [(0, "td3"), (1, "td3")]
    # the two seeds are one policy on the board, with both training seeds
    data = aggregate(load_rows(tmp_path / "par"))[f"{AXIS} [task=benchmark]"]
    (agent,) = [e for e in data["entries"] if e["policy_kind"] == "agent"]
    assert agent["policy"] == models[0].parent.parent.as_posix() and agent["n_train_seeds"] == 2
    assert agent["n_episodes"] == 2 and agent["score_iqm"] is not None
    shutil.rmtree(tmp_path / "agents")


def test_run_plan_checks_its_items_before_any_episode(tmp_path):
    with pytest.raises(ValueError, match="unknown policy"):
        run_plan([{"env_id": AXIS, "policy": "nope", "episodes": 1, "seed": 0, "env_kwargs": {}}], tmp_path)
    with pytest.raises(ValueError, match="jobs must be an integer >= 1"):
        run_plan([], tmp_path, jobs=0)


def test_a_trained_agent_is_picked_up_from_its_slim_policy_file(tmp_path):
    pytest.importorskip("stable_baselines3")
    from agents.multiseed import run_dir
    from agents.train import train

    out = run_dir(tmp_path, AXIS, "sac", 2)
    # the recipe's env_kwargs: task=benchmark
    train(AXIS, algo="sac", seed=2, steps=300, out_dir=out, progress=False, eval_freq=300,
          validation_episodes=1, log_every=300)
    (item,) = [i for i in benchmark_plan(tmp_path, episodes=1) if i["policy"] not in ("pd", "pdd")
               and i["env_id"] == AXIS]
    assert item["policy"].endswith(".policy.pt")  # the slim file, what results/agents publishes
    (row,) = evaluate(item["env_id"], item["policy"], episodes=1, split="test", env_kwargs=item["env_kwargs"],
                      progress=False)
    assert (row["policy_kind"], row["algo"], row["train_seed"]) == ("agent", "sac", 2)
    assert row["task"] == "benchmark"
    assert row["eval_seed"] == test_seeds(1)[0] and row["controller"] == "pdd"
