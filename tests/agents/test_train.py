"""agents.train / agents.load: a short real training run, the saved files, reload, bad input."""

from __future__ import annotations

import csv
import json
import sys

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402

import fo_envs  # noqa: E402,F401
from agents.load import load_agent  # noqa: E402
from agents.train import ALGOS, _check_inputs, train, train_model  # noqa: E402
from fo_envs.registry import ENVS  # noqa: E402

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
                                       progress=False, command="pytest short run", validation_episodes=1)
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
    model, _, _ = train_model(ENV_ID, steps=200, seed=1, out_dir=tmp_path, progress=False,
                              validation_episodes=1)
    a, _ = model.predict(_rollout_obs(100), deterministic=True)
    assert np.abs(a).max() < 0.05


def test_train_returns_path_and_is_seeded(tmp_path):
    p1 = train(ENV_ID, steps=1100, seed=3, out_dir=tmp_path / "a", progress=False, validation_episodes=1)
    p2 = train(ENV_ID, steps=1100, seed=3, out_dir=tmp_path / "b", progress=False, validation_episodes=1)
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
        ({"log_every": 0}, "log_every must be a positive integer"),
        ({"log_every": 2.5}, "log_every must be a positive integer"),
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


def test_out_dir_that_is_a_file(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(ValueError, match="exists and is not a folder"):
        train(ENV_ID, steps=10, out_dir=tmp_path / "f", progress=False)


# ---- base defaults to the env's own controller ----------------------------------------
@pytest.mark.parametrize("env_id", list(ENVS))
def test_base_defaults_to_the_envs_default_controller(env_id):
    base, kwargs = _check_inputs(env_id, "sac", None, 10, 0, None, None)
    assert base == kwargs["controller"] == ENVS[env_id].default_controller


def test_train_without_base_on_an_env_without_kdhd(tmp_path):
    path = train("fo_envs/InertialAxis-v0", steps=50, out_dir=tmp_path, progress=False)
    assert path.name == "InertialAxis-v0_pdd_sac_seed0.zip"
    side = json.loads(path.with_suffix(".json").read_text())
    assert side["base"] == side["env_kwargs"]["controller"] == "pdd"
    assert "--base pdd" in side["command"]


# ---- the reward / ETA log, progress.csv and TensorBoard ------------------------------
AXIS = "fo_envs/InertialAxis-v0"  # 200-step episodes: three in a 600-step run


@pytest.fixture(scope="module")
def logged_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("logged")
    train(AXIS, steps=600, seed=0, out_dir=out, progress=False, log_every=100)
    rows = [r for r in csv.DictReader((out / "progress.csv").open()) if r.get("progress/reward_per_step")]
    lines = (out / "monitor.csv").read_text().splitlines()[1:]  # after the JSON header
    episodes = list(csv.DictReader(lines))
    return out, rows, episodes


def test_reward_log_every_n_steps_in_progress_csv(logged_run):
    _, rows, episodes = logged_run
    assert [int(r["time/total_timesteps"]) for r in rows] == [100, 200, 300, 400, 500, 600]
    assert [int(l) for l in (e["l"] for e in episodes)] == [200, 200, 200]
    returns = [float(e["r"]) for e in episodes]
    # the per-step means are of the env's own reward (not reward_scale * r): two windows make an episode
    per_step = [float(r["progress/reward_per_step"]) for r in rows]
    for k, ret in enumerate(returns):
        assert 100 * (per_step[2 * k] + per_step[2 * k + 1]) == pytest.approx(ret, abs=1e-5)
    assert [int(r["progress/episodes"]) for r in rows] == [0, 1, 1, 2, 2, 3]
    assert rows[0]["progress/ep_return_mean"] == ""  # no episode finished yet
    for row, n in zip(rows[1::2], (1, 2, 3), strict=True):
        assert float(row["progress/ep_return_mean"]) == pytest.approx(np.mean(returns[:n]), abs=1e-6)
    elapsed = [float(r["time/elapsed_s"]) for r in rows]
    assert elapsed == sorted(elapsed) and elapsed[0] >= 0
    assert float(rows[-1]["time/eta_s"]) == 0.0
    assert all(float(r["time/eta_s"]) >= 0 for r in rows)


def test_reward_log_table_in_log_txt(logged_run):
    out, _, _ = logged_run
    text = (out / "log.txt").read_text()
    assert text.count("reward_per_step") == 6
    assert "eta" in text and "0:00:00" in text  # h:mm:ss in the table


def test_tensorboard_event_file(logged_run):
    pytest.importorskip("tensorboard", reason="the optional tensorboard extra is not installed")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    out, rows, _ = logged_run
    (event_file,) = out.glob("events.out.tfevents.*")
    acc = EventAccumulator(str(event_file))
    acc.Reload()
    scalars = acc.Scalars("progress/reward_per_step")
    assert [s.step for s in scalars] == [100, 200, 300, 400, 500, 600]
    np.testing.assert_allclose([s.value for s in scalars],
                               [float(r["progress/reward_per_step"]) for r in rows], rtol=1e-6)


def test_no_tensorboard_files_without_tensorboard(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "tensorboard", None)  # import tensorboard -> ImportError
    train(AXIS, steps=20, out_dir=tmp_path, progress=False)
    assert not list(tmp_path.glob("events.out.tfevents.*"))
    assert (tmp_path / "progress.csv").is_file()


# ---- progress bar without rich/tqdm ----------------------------------------------------
@pytest.mark.parametrize("missing", ["rich", "tqdm"])
def test_progress_bar_degrades_without_rich_or_tqdm(monkeypatch, tmp_path, capsys, missing):
    monkeypatch.setitem(sys.modules, missing, None)
    path = train(AXIS, steps=20, out_dir=tmp_path, progress=True)
    assert path.is_file()
    err = capsys.readouterr().err
    assert err.count("no progress bar (it needs tqdm and rich") == 1


# ---- a failed or interrupted run leaves no output -------------------------------------
class _RaiseAt(BaseCallback):
    def __init__(self, step: int, exc: BaseException):
        super().__init__()
        self.step, self.exc = step, exc

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.step:
            raise self.exc
        return True


def _snapshot(folder):
    return {str(p.relative_to(folder)): p.read_bytes() if p.is_file() else None for p in folder.rglob("*")}


@pytest.mark.parametrize("exc", [RuntimeError("boom"), KeyboardInterrupt()])
def test_failed_run_into_a_new_folder_leaves_nothing(tmp_path, exc):
    with pytest.raises(type(exc)):
        train(AXIS, steps=300, out_dir=tmp_path / "agents", progress=False, log_every=50,
              callbacks=[_RaiseAt(120, exc)])
    assert list(tmp_path.iterdir()) == []  # neither the folder nor its staging copy


def test_failed_run_into_an_existing_folder_leaves_it_as_it_was(tmp_path):
    out = tmp_path / "agents"
    first = train(AXIS, steps=20, out_dir=out, progress=False)
    (out / "notes.txt").write_text("mine")
    before = _snapshot(out)
    with pytest.raises(RuntimeError, match="boom"):
        train(AXIS, steps=300, out_dir=out, progress=False, callbacks=[_RaiseAt(120, RuntimeError("boom"))])
    assert _snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["agents"]
    # a run that finishes replaces its own files and keeps the others
    second = train(AXIS, steps=30, out_dir=out, progress=False)
    assert second == first and json.loads(second.with_suffix(".json").read_text())["steps"] == 30
    assert (out / "notes.txt").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["agents"]
