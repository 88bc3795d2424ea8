import json
import math

import pytest

from baselines.runner import RESULTS_FILE, evaluate, flatten_metrics

ENV_ID = "fo_envs/ScaraTracking-v0"
SHORT = {"displacement": 0.05, "t_mov": 0.2, "t_stop": 0.05}  # 600 steps
REQUIRED = {
    "env_id", "policy", "policy_kind", "seed", "reward", "length", "diverged", "env_kwargs",
    "command", "versions", "git_commit", "timestamp",
    "ise", "ice", "iae", "e_max", "e_x_max", "effort_max", "tau_1_max",
}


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
        assert REQUIRED <= data.keys()
        assert data["env_id"] == ENV_ID and data["policy"] == "kd" and data["policy_kind"] == "classical"
        assert data["env_kwargs"] == {**SHORT, "controller": "kd"}
        assert data["controller"] == "kd" and data["action_mode"] == "residual"
        assert data["command"] is None
        assert {"fo-envs", "gymnasium", "mujoco", "numpy"} <= data["versions"].keys()
        assert isinstance(data["git_commit"], str) and data["git_commit"]
        assert data["length"] == 600 and data["diverged"] is False
        for k in ("ise", "ice", "e_max", "tau_1_max"):
            assert isinstance(data[k], float) and data[k] >= 0
        assert data["reward"] == pytest.approx(row["reward"])
    assert [r["seed"] for r in rows] == [5, 6]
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
    assert row["command"] == cmd and row["controller"] == "kd" and row["env_kwargs"] == kw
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
