import json
import math

import pytest

from baselines import runner
from baselines.leaderboard import aggregate, load_rows
from baselines.runner import RESULTS_FILE, evaluate, flatten_metrics, write_rows
from fo_envs.cli import main

ENV_ID = "fo_envs/ScaraTracking-v0"
SHORT = {"displacement": 0.05, "t_mov": 0.2, "t_stop": 0.05}  # 600 steps
REQUIRED = {
    "schema", "env_id", "task", "split", "policy", "policy_kind", "algo", "train_seed", "eval_seed",
    "reward", "cost", "length", "diverged", "conditions", "reward_terms", "metrics", "env_kwargs", "command",
    "versions", "git_commit", "timestamp",
}
METRICS = {"ise", "ice", "iae", "e_max", "e_x_max", "effort_max", "tau_1_max", "cost", "violated"}


def _strict(line):
    def no_nan(x):
        raise AssertionError(f"non-JSON constant {x}")

    return json.loads(line, parse_constant=no_nan)


def test_rows_and_jsonl(tmp_path):
    rows = evaluate(ENV_ID, "kd", episodes=2, seed=5, env_kwargs=SHORT, out_dir=tmp_path, progress=False)
    lines = (tmp_path / RESULTS_FILE).read_text().splitlines()
    assert len(rows) == len(lines) == 2
    for row, line in zip(rows, lines, strict=True):
        data = _strict(line)
        assert REQUIRED <= data.keys() and METRICS <= data["metrics"].keys()
        assert data["schema"] == 2 and data["task"] == "paper" and data["split"] is None
        assert data["algo"] is None and data["train_seed"] is None and data["conditions"] == {}
        assert data["env_id"] == ENV_ID and data["policy"] == "kd" and data["policy_kind"] == "classical"
        assert data["env_kwargs"] == {**SHORT, "controller": "kd"}
        assert data["controller"] == "kd" and data["action_mode"] == "residual"
        assert data["command"] is None
        assert {"fo-envs", "gymnasium", "mujoco", "numpy"} <= data["versions"].keys()
        assert isinstance(data["git_commit"], str) and data["git_commit"]
        assert data["length"] == 600 and data["diverged"] is False
        for k in ("ise", "ice", "e_max", "tau_1_max"):
            assert isinstance(data["metrics"][k], float) and data["metrics"][k] >= 0
        assert data["reward"] == pytest.approx(row["reward"])
        assert data["reward"] == pytest.approx(sum(data["reward_terms"].values()), rel=1e-12)
        assert set(data["reward_terms"]) >= {"tracking", "effort"} and data["cost"] == data["metrics"]["cost"]
    assert [r["eval_seed"] for r in rows] == [5, 6]
    evaluate(ENV_ID, "zero", episodes=1, env_kwargs=SHORT, out_dir=tmp_path, progress=False)
    assert len((tmp_path / RESULTS_FILE).read_text().splitlines()) == 3  # appended


def test_same_seed_same_reward():
    kw = {**SHORT, "payload_mass_range": (0.0, 2.0)}  # the seed draws the payload

    def ret(seed):
        return evaluate(ENV_ID, "random", episodes=1, seed=seed, env_kwargs=kw, progress=False)[0]["reward"]

    assert ret(3) == ret(3)
    assert ret(3) != ret(4)


def test_classical_name_sets_the_controller():
    row = evaluate(ENV_ID, "kdhd", episodes=1, env_kwargs=SHORT, progress=False)[0]
    assert row["controller"] == "kdhd" and row["env_kwargs"]["controller"] == "kdhd"
    with pytest.raises(ValueError, match="controller"):
        evaluate(ENV_ID, "kd", episodes=1, env_kwargs={"controller": "kdhd"}, progress=False)


def test_bad_inputs():
    with pytest.raises(ValueError, match="unknown policy"):
        evaluate(ENV_ID, "nope", episodes=1, progress=False)
    with pytest.raises(ValueError, match="unknown env id"):
        evaluate("fo_envs/Nope-v0", "zero", episodes=1, progress=False)
    with pytest.raises(ValueError, match="episodes"):
        evaluate(ENV_ID, "zero", episodes=0, progress=False)


def test_model_rows_use_the_sidecar(tmp_path):
    sb3 = pytest.importorskip("stable_baselines3")
    import gymnasium as gym

    kw = {"controller": "kd", "action_mode": "residual", **SHORT}
    sb3.TD3("MlpPolicy", gym.make(ENV_ID, **kw), policy_kwargs={"net_arch": [8]}, seed=0,
            device="cpu").save(tmp_path / "m")
    cmd = "fo-envs train fo_envs/ScaraTracking-v0 --algo td3 --base kd --steps 10"
    (tmp_path / "m.json").write_text(json.dumps({"algo": "td3", "env_id": ENV_ID, "env_kwargs": kw,
                                                  "command": cmd}))
    row = evaluate(ENV_ID, tmp_path / "m.zip", episodes=1, progress=False)[0]
    assert row["policy_kind"] == "agent" and row["policy"] == str(tmp_path / "m.zip")
    assert row["policy_sha256"] == runner.file_sha256(tmp_path / "m.zip") and len(row["policy_sha256"]) == 64
    assert row["command"] == cmd and row["controller"] == "kd" and row["env_kwargs"] == kw
    assert row["algo"] == "td3" and row["train_seed"] is None  # the sidecar names no seed
    with pytest.raises(ValueError, match="trained with controller='kd'"):
        evaluate(ENV_ID, tmp_path / "m.zip", episodes=1, progress=False, env_kwargs={"controller": "kdhd"})
    # other env kwargs may change, e.g. to test off the training conditions
    row = evaluate(ENV_ID, tmp_path / "m.zip", episodes=1, progress=False,
                   env_kwargs={"payload_mass": 0.5})[0]
    assert row["env_kwargs"] == {**kw, "payload_mass": 0.5}


def test_flatten_metrics():
    flat = flatten_metrics({"a": 1, "b": {"c": 2.5, "d": float("nan")}, "v": [1, 2], "ok": True, "s": "x"})
    assert flat == {"a": 1.0, "b_c": 2.5, "b_d": None, "v_0": 1.0, "v_1": 2.0, "ok": 1.0}
    assert not any(isinstance(v, float) and math.isnan(v) for v in flat.values())


def _seeds(directory):
    return sorted((r["policy"], r["eval_seed"]) for r in load_rows(directory))


def test_evaluating_twice_counts_each_seed_once(tmp_path):
    evaluate(ENV_ID, "kd", episodes=3, seed=0, env_kwargs=SHORT, out_dir=tmp_path, progress=False)
    evaluate(ENV_ID, "kd", episodes=3, seed=0, env_kwargs=SHORT, out_dir=tmp_path, progress=False)
    assert _seeds(tmp_path) == [("kd", 0), ("kd", 1), ("kd", 2)]
    evaluate(ENV_ID, "kd", episodes=2, seed=2, env_kwargs=SHORT, out_dir=tmp_path, progress=False)
    assert _seeds(tmp_path) == [("kd", s) for s in range(4)]
    (entry,) = aggregate(load_rows(tmp_path))[f"{ENV_ID} [" + ", ".join(
        f"{k}={v}" for k, v in sorted(SHORT.items())) + "]"]["entries"]
    assert entry["n_episodes"] == 4
    # other conditions are another measurement: kept beside, never replaced
    evaluate(ENV_ID, "kd", episodes=1, seed=0, env_kwargs={**SHORT, "t_stop": 0.1}, out_dir=tmp_path,
             progress=False)
    assert len(load_rows(tmp_path)) == 5


def test_random_rows_are_keyed_by_the_generator_seed(tmp_path):
    # the random policy's episode 1 depends on where its generator started: not the same measurement
    a = evaluate(ENV_ID, "random", episodes=2, seed=0, env_kwargs=SHORT, out_dir=tmp_path, progress=False)
    b = evaluate(ENV_ID, "random", episodes=1, seed=1, env_kwargs=SHORT, out_dir=tmp_path, progress=False)
    assert a[1]["eval_seed"] == b[0]["eval_seed"] == 1 and a[1]["reward"] != b[0]["reward"]
    assert [r["policy_seed"] for r in load_rows(tmp_path)] == [0, 0, 1]


def test_write_rows_keeps_other_lines_as_they_are(tmp_path):
    path = tmp_path / RESULTS_FILE
    path.write_bytes(b'not json\n{"env_id": "x", "policy": "p", "seed": 0, "reward": 1}\n\xff\n')
    replaced = write_rows([{"env_id": "x", "policy": "p", "seed": 0, "reward": 2.0}], path)
    assert replaced == 1
    assert path.read_bytes().splitlines() == [b"not json", b"\xff",
                                              b'{"env_id": "x", "policy": "p", "seed": 0, "reward": 2.0}']
    assert [p.name for p in tmp_path.iterdir()] == [RESULTS_FILE]  # no temporary file left


def _no_episodes(monkeypatch):
    def fail(*args, **kwargs):
        raise AssertionError("an episode ran before the output was checked")

    monkeypatch.setattr(runner, "run_episode", fail)


@pytest.mark.parametrize("where", ["file", "under_a_file", "results_is_a_dir"])
def test_bad_out_fails_before_any_episode(tmp_path, monkeypatch, capsys, where):
    _no_episodes(monkeypatch)
    (tmp_path / "f").write_text("x")
    out, message = {
        "file": (tmp_path / "f", "is an existing file"),
        "under_a_file": (tmp_path / "f" / "sub", "cannot create the results directory"),
        "results_is_a_dir": (tmp_path / "d", "is not a file"),
    }[where]
    (tmp_path / "d" / RESULTS_FILE).mkdir(parents=True)
    with pytest.raises(ValueError, match=message):
        evaluate(ENV_ID, "kd", episodes=1, env_kwargs=SHORT, out_dir=out, progress=False)
    with pytest.raises(SystemExit) as exc:
        main(["eval", ENV_ID, "--policy", "kd", "--episodes", "1", "--out", str(out), "--no-progress"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
