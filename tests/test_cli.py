import json
import sys
import types

import pytest

import fo_envs
from fo_envs.cli import main
from fo_envs.registry import ENVS

ENV_ID = "fo_envs/ScaraTracking-v0"
SHORT = ["--env-kwarg", "displacement=0.05", "--env-kwarg", "t_mov=0.2", "--env-kwarg", "t_stop=0.05"]


def exit_code(argv):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    return exc.value.code


def test_list(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for spec in ENVS.values():
        assert spec.env_id in out and ", ".join(spec.controllers) in out and spec.paper in out


def test_eval_then_leaderboard(tmp_path, capsys):
    out_dir = tmp_path / "runs"
    argv = ["eval", ENV_ID, "--policy", "kd", "--episodes", "1", "--seed", "3", "--out", str(out_dir),
            "--no-progress", *SHORT]
    assert main(argv) == 0
    (line,) = (out_dir / "results.jsonl").read_text().splitlines()
    row = json.loads(line)
    assert row["policy"] == "kd" and row["eval_seed"] == 3 and row["length"] == 600
    assert row["env_kwargs"] == {"displacement": 0.05, "t_mov": 0.2, "t_stop": 0.05, "controller": "kd"}
    assert "kd" in capsys.readouterr().out

    assert main(["leaderboard", str(out_dir), "--plot"]) == 0
    assert "kd" in capsys.readouterr().out
    # the board carries the episode's conditions (env kwargs) in its name
    (png,) = out_dir.glob("leaderboard_ScaraTracking-v0__displacement*.png")
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_bench_json(capsys):
    assert main(["bench", ENV_ID, "--steps", "30", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data) == {"env_steps_per_s", "physics_only_steps_per_s", "ratio"}
    assert all(v > 0 for v in data.values())
    assert data["ratio"] == pytest.approx(data["env_steps_per_s"] / data["physics_only_steps_per_s"])


@pytest.mark.parametrize("command", [
    ["eval", "fo_envs/Nope-v0", "--policy", "kd"],
    ["bench", "fo_envs/Nope-v0"],
    ["train", "fo_envs/Nope-v0"],
])
def test_unknown_env_id_lists_valid_ids(command, capsys):
    assert exit_code(command) == 2
    err = capsys.readouterr().err
    assert "unknown env id 'fo_envs/Nope-v0'" in err
    assert all(env_id in err for env_id in ENVS)


@pytest.mark.parametrize("command, message", [
    (["eval", ENV_ID, "--policy", "pid"], "unknown policy 'pid'"),
    (["eval", ENV_ID, "--policy", "kd", "--env-kwarg", "payload_mass"], "key=value"),
    (["eval", ENV_ID, "--policy", "zero", "--env-kwarg", "controller=pid"], "unknown controller"),
    (["eval", ENV_ID, "--policy", "kd", "--env-kwarg", "controller=kdhd"], "controller='kdhd'"),
    (["eval", ENV_ID, "--policy", "kd", "--env-kwarg", "no_such_kwarg=1"], "no_such_kwarg"),
    (["eval", ENV_ID, "--policy", "kd", "--episodes", "0"], "--episodes"),
    (["train", ENV_ID, "--base", "pid"], "unknown --base 'pid'"),
    (["train", ENV_ID, "--algo", "dqn"], "invalid choice"),
    (["train", ENV_ID, "--log-every", "0"], "--log-every must be >= 1"),
    (["reproduce", "nope"], "unknown scenario 'nope'"),
    (["leaderboard", "/nonexistent/dir"], "does not exist"),
    ([], "required"),
])
def test_bad_input_exits_2(command, message, capsys):
    assert exit_code(command) == 2
    assert message in capsys.readouterr().err


def test_train_calls_agents(monkeypatch, tmp_path, capsys):
    calls = []

    def train(env_id, **kwargs):
        calls.append((env_id, kwargs))
        return tmp_path / "model.zip"

    monkeypatch.setitem(sys.modules, "agents.train", types.SimpleNamespace(train=train))
    argv = ["train", ENV_ID, "--algo", "td3", "--base", "kd", "--steps", "1000", "--seed", "2",
            "--out", str(tmp_path)]
    assert main(argv) == 0
    ((env_id, kwargs),) = calls
    assert env_id == ENV_ID
    assert kwargs == {"algo": "td3", "base": "kd", "steps": 1000, "seed": 2, "out_dir": str(tmp_path),
                      "env_kwargs": None, "progress": True, "log_every": 1000,
                      "command": f"fo-envs train {ENV_ID} --algo td3 --base kd --steps 1000 --seed 2 "
                                 f"--out {tmp_path}"}
    assert "model.zip" in capsys.readouterr().out


def test_reproduce_calls_fo_envs_reproduce(monkeypatch):
    calls = []
    fake = types.SimpleNamespace(SCENARIOS={"scara": "x"},
                                 run=lambda scenario, **kw: calls.append((scenario, kw)) or {})
    monkeypatch.setitem(sys.modules, "fo_envs.reproduce", fake)
    monkeypatch.setattr(fo_envs, "reproduce", fake, raising=False)
    assert main(["reproduce", "scara", "--json", "--quick", "--out", "somewhere"]) == 0
    assert calls == [("scara", {"as_json": True, "out_dir": "somewhere", "quick": True})]


def test_import_fo_envs_does_not_import_baselines_or_agents():
    import subprocess

    code = ("import sys, fo_envs, fo_envs.cli, fo_envs.bench; print(any(m.split('.')[0] in "
            "('baselines', 'agents', 'stable_baselines3') for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_train_passes_env_kwargs(monkeypatch, tmp_path):
    calls = []
    fake_train = lambda env_id, **kw: calls.append(kw) or tmp_path / "m.zip"  # noqa: E731
    monkeypatch.setitem(sys.modules, "agents.train", types.SimpleNamespace(train=fake_train))
    assert main(["train", ENV_ID, "--steps", "10", "--out", str(tmp_path),
                 "--env-kwarg", "payload_mass=0.5", "--env-kwarg", "sensor_noise_std=1e-4"]) == 0
    assert calls[0]["env_kwargs"] == {"payload_mass": 0.5, "sensor_noise_std": 1e-4}
    assert "reward_scale" not in calls[0]
    assert main(["train", ENV_ID, "--steps", "10", "--out", str(tmp_path), "--reward-scale", "2.5"]) == 0
    assert calls[1]["reward_scale"] == 2.5


def test_train_without_base_uses_the_envs_default(monkeypatch, tmp_path):
    calls = []
    fake_train = lambda env_id, **kw: calls.append(kw) or tmp_path / "m.zip"  # noqa: E731
    monkeypatch.setitem(sys.modules, "agents.train", types.SimpleNamespace(train=fake_train))
    assert main(["train", "fo_envs/InertialAxis-v0", "--steps", "10", "--out", str(tmp_path),
                 "--log-every", "7"]) == 0
    assert calls[0]["base"] == ENVS["fo_envs/InertialAxis-v0"].default_controller == "pdd"
    assert calls[0]["log_every"] == 7


def test_train_interrupted_exits_130(monkeypatch, tmp_path, capsys):
    def interrupted(env_id, **kw):
        raise KeyboardInterrupt

    monkeypatch.setitem(sys.modules, "agents.train", types.SimpleNamespace(train=interrupted))
    assert main(["train", ENV_ID, "--steps", "10", "--out", str(tmp_path / "agents")]) == 130
    assert "interrupted" in capsys.readouterr().err


def test_version(capsys):
    from importlib.metadata import version

    assert exit_code(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"fo-envs {version('fo-envs')}"


def _subparsers():
    import argparse

    from fo_envs.cli import build_parser

    (action,) = [a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    return action.choices


@pytest.mark.parametrize("command", sorted(_subparsers()))
def test_numeric_options_show_their_defaults_in_help(command, capsys):
    parser = _subparsers()[command]
    numeric = [a for a in parser._actions if a.option_strings and a.type in (int, float)]
    for action in numeric:
        assert action.help and "default" in action.help, (command, action.option_strings[0], action.help)
    assert exit_code([command, "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())  # argparse wraps the help text
    for action in numeric:
        if action.default is not None:  # shown as a number, e.g. "(default: 200000)"
            assert f"(default: {action.default})" in out, (command, action.option_strings[0])


@pytest.mark.parametrize("command", ["reproduce", "bench"])
def test_json_help_says_what_it_prints(command, capsys):
    assert exit_code([command, "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "--json print" in out and "JSON object" in out
