"""The sweep runner (baselines/sweep.py): configs, resume, failures, both backends, Optuna search,
and the papers' gain maps against their reproduce loops."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from baselines import sweep
from baselines.runner import RESULTS_FILE
from baselines.sweep import SweepConfigError, expand, load_config, run_sweep
from fo_envs.core.seeds import role_of

ROOT = Path(__file__).resolve().parents[2]
SWEEPS = ROOT / "sweeps"
HAS_RAY = importlib.util.find_spec("ray") is not None
HAS_OPTUNA = importlib.util.find_spec("optuna") is not None
needs_ray = pytest.mark.skipif(not HAS_RAY, reason="Ray Tune is not installed (pip install -e '.[ray]')")
needs_optuna = pytest.mark.skipif(not HAS_OPTUNA,
                                  reason="Optuna is not installed (pip install -e '.[sweep]')")


@pytest.fixture(autouse=True)
def _fixed_code_version(monkeypatch):
    """Other work may edit the package between two runs of a test; the trial hash's code part is
    held fixed here (``test_code_version_follows_the_source`` checks the real one)."""
    monkeypatch.setattr(sweep, "code_version", lambda: {"source_sha256": "test", "versions": {}})


def _write(path: Path, config: dict) -> Path:
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    return path


#: provenance, not numbers: when the row was made and the checkout's commit (others may commit meanwhile)
PROVENANCE = ("timestamp", "git_commit", "git_dirty")


def _strip(row: dict) -> dict:
    return {k: v for k, v in row.items() if k not in PROVENANCE}


def _by_params(rows):
    return {json.dumps(r["sweep"]["params"], sort_keys=True): _strip(r) for r in rows}


def test_smoke_runs_resumes_and_redoes_a_deleted_trial(tmp_path):
    out = tmp_path / "out"
    first = run_sweep(SWEEPS / "smoke.yaml", out, workers=2, progress=False)
    assert (first["trials"], first["ran"], first["skipped"], first["failed"]) == (4, 4, 0, 0)
    rows = first["rows"]
    assert len(rows) == 4
    # each row is an eval row (schema 2) whose env kwargs carry the trial's parameters
    for row in rows:
        assert row["schema"] == 2 and row["policy_kind"] == "classical" and row["eval_seed"] == 0
        p = row["sweep"]["params"]
        assert row["controller"] == row["policy"] == p["controller"]
        assert row["env_kwargs"]["step"] == p["step"] and row["env_kwargs"]["duration"] == 0.5
    assert sorted(json.dumps(r["sweep"]["params"], sort_keys=True) for r in rows) == sorted(
        json.dumps({"controller": c, "step": s}, sort_keys=True) for c in ("pd", "pdd") for s in (0.5, 1.25))
    written = [json.loads(line) for line in (out / RESULTS_FILE).read_text().splitlines()]
    assert _by_params(written) == _by_params(rows)
    before = (out / RESULTS_FILE).read_bytes()

    again = run_sweep(SWEEPS / "smoke.yaml", out, workers=2, progress=False)
    assert (again["ran"], again["skipped"]) == (0, 4)
    assert (out / RESULTS_FILE).read_bytes() == before  # nothing rerun, nothing rewritten
    assert _by_params(again["rows"]) == _by_params(rows)

    gone = rows[1]["sweep"]["trial"]
    (out / sweep.TRIALS_DIR / f"{gone}.json").unlink()
    redo = run_sweep(SWEEPS / "smoke.yaml", out, workers=1, progress=False)
    assert (redo["ran"], redo["skipped"]) == (1, 3)
    assert (out / sweep.TRIALS_DIR / f"{gone}.json").is_file()
    written = [json.loads(line) for line in (out / RESULTS_FILE).read_text().splitlines()]
    assert len(written) == 4  # the redone trial's row replaced its old one
    assert _by_params(written) == _by_params(rows)  # deterministic: the same numbers


def test_trial_hash_holds_the_configuration_and_the_code():
    config = load_config(SWEEPS / "smoke.yaml")
    trials = expand(config)
    a = [sweep.trial_hash(t, {"source_sha256": "a"}) for t in trials]
    assert len(set(a)) == len(trials)
    again = expand(load_config(SWEEPS / "smoke.yaml"))
    assert a == [sweep.trial_hash(t, {"source_sha256": "a"}) for t in again]
    assert not set(a) & {sweep.trial_hash(t, {"source_sha256": "b"}) for t in trials}


def test_code_version_follows_the_source(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "a.py").write_text("x = 1\n")
    (pkg / "sub" / "m.xml").write_text("<mujoco/>\n")
    h0 = sweep.source_sha256([pkg])
    (pkg / "notes.md").write_text("docs do not decide a result\n")
    assert sweep.source_sha256([pkg]) == h0
    (pkg / "sub" / "m.xml").write_text("<mujoco model='x'/>\n")
    h1 = sweep.source_sha256([pkg])
    assert h1 != h0
    (pkg / "a.py").write_text("x = 2\n")
    assert sweep.source_sha256([pkg]) not in (h0, h1)


def test_a_failed_trial_is_recorded_and_the_others_run(tmp_path):
    # the PD has no half-derivative term: gamma = 0.5 fails when its env is built, in the worker
    cfg = _write(tmp_path / "c.yaml", {"env_id": "fo_envs/InertialAxis-v0",
                                       "env_kwargs": {"controller": "pd", "duration": 0.2},
                                       "grid": {"gamma": [0.0, 0.5]}, "episodes": 1, "seed": 0})
    out = tmp_path / "out"
    lines = []
    result = run_sweep(cfg, out, workers=2, progress=False, print_fn=lambda *a, **k: lines.append(a[0]))
    assert (result["ran"], result["failed"]) == (2, 1)
    assert [r["sweep"]["params"] for r in result["rows"]] == [{"gamma": 0.0}]
    records = [json.loads(p.read_text()) for p in (out / sweep.TRIALS_DIR).glob("*.json")]
    failed = [r for r in records if r["status"] == "failed"]
    assert len(failed) == 1 and failed[0]["params"] == {"gamma": 0.5}
    assert "ValueError" in failed[0]["error"] and "gamma" in failed[0]["error"]
    assert any("failed" in line and "gamma" in line for line in lines)
    retry = run_sweep(cfg, out, workers=1, progress=False, print_fn=lambda *a, **k: None)
    assert (retry["ran"], retry["skipped"], retry["failed"]) == (1, 1, 1)  # the failed one is retried


@pytest.mark.parametrize("config, match", [
    ({"env_id": "fo_envs/Nope-v0"}, "unknown env id 'fo_envs/Nope-v0'; valid: fo_envs/ScaraTracking-v0"),
    ({"env_id": "fo_envs/InertialAxis-v0", "grid": {"kp": [1.0]}}, "unknown keyword 'kp' for fo_envs/Inert"),
    ({"env_id": "fo_envs/InertialAxis-v0", "env_kwargs": {"wn2": 1}}, "unknown keyword 'wn2'.*valid: contr"),
    ({"env_id": "fo_envs/InertialAxis-v0", "grid": {"xi": []}}, r"grid.xi is empty"),
    ({"env_id": "fo_envs/InertialAxis-v0", "grid": {"xi": 0.5}}, r"grid.xi must be a list"),
    ({"env_id": "fo_envs/InertialAxis-v0", "points": []}, r"points must be a non-empty list"),
    ({"env_id": "fo_envs/InertialAxis-v0", "grid": {"xi": [1.0]}, "points": [{"xi": 1.0}]},
     "xi in both grid and points"),
    ({"env_id": "fo_envs/InertialAxis-v0", "episode": 3}, "unknown key 'episode'; valid: name, studies"),
    ({"env_id": "fo_envs/InertialAxis-v0", "episodes": 0}, r"episodes must be an integer >= 1"),
    ({"env_id": "fo_envs/InertialAxis-v0", "split": "val"}, "unknown split 'val'; valid: test, validation"),
    ({"env_id": "fo_envs/InertialAxis-v0", "split": "test", "seed": 1}, "give seed or split, not both"),
    ({"env_id": "fo_envs/InertialAxis-v0", "policy": "kdhd"}, "unknown policy 'kdhd'; valid: 'pd', 'pdd'"),
    ({"env_id": "fo_envs/InertialAxis-v0", "grid": {"controller": ["pd", "kd"]}}, "unknown policy 'kd'"),
    ({"env_id": "fo_envs/InertialAxis-v0", "train": {"algo": "dqn"}}, "unknown algo 'dqn'; valid: sac"),
    ({"env_id": "fo_envs/InertialAxis-v0", "train": {"seeds": []}}, "seeds must be a non-empty list"),
    ({"env_id": "fo_envs/InertialAxis-v0", "train": {"recipe": "nope.yml"}}, "'nope.yml' is not a file"),
    ({"studies": []}, "studies must be a non-empty list"),
    ({"env_id": "fo_envs/InertialAxis-v0", "search": {"space": {"xi": {"low": 1, "high": 0.5}}}},
     "needs finite numbers low < high"),
    ({"env_id": "fo_envs/InertialAxis-v0", "search": {"space": {}}}, "space is empty"),
    ({"env_id": "fo_envs/InertialAxis-v0", "search": {"space": {"kp": {"low": 0, "high": 1}}}},
     "unknown keyword 'kp'"),
    ({"env_id": "fo_envs/InertialAxis-v0", "split": "test",
      "search": {"space": {"xi": {"low": 0, "high": 1}}}}, "validation episodes only"),
    ({"env_id": "fo_envs/InertialAxis-v0", "grid": {"xi": [1.0]},
      "search": {"space": {"gamma": {"low": 0, "high": 1}}}}, "a search study has no grid or points"),
    ({"env_id": "fo_envs/InertialAxis-v0",
      "search": {"metric": "ise", "space": {"xi": {"low": 0, "high": 1}}}},
     "valid: reward, cost or metrics.<name>"),
])
def test_bad_configs_are_refused_naming_what_is_valid(tmp_path, config, match):
    with pytest.raises(SweepConfigError, match=match):
        load_config(_write(tmp_path / "bad.yaml", config))


def test_bad_run_arguments_are_refused(tmp_path):
    smoke = SWEEPS / "smoke.yaml"
    with pytest.raises(SweepConfigError, match="unknown backend 'slurm'; valid: local, ray"):
        run_sweep(smoke, tmp_path, backend="slurm", progress=False)
    with pytest.raises(SweepConfigError, match="--workers must be an integer >= 1, got 0"):
        run_sweep(smoke, tmp_path, workers=0, progress=False)
    with pytest.raises(SweepConfigError, match="--address joins a Ray cluster: it needs --backend ray"):
        run_sweep(smoke, tmp_path, address="auto", progress=False)
    with pytest.raises(SweepConfigError, match="--trials needs --search optuna"):
        load_config(smoke, trials=3)
    with pytest.raises(SweepConfigError, match="needs a search: section"):
        load_config(smoke, search="optuna")
    with pytest.raises(SweepConfigError, match="does not exist"):
        load_config(tmp_path / "none.yaml")
    (tmp_path / "file").write_text("")
    with pytest.raises(ValueError, match="is an existing file; it must be a directory"):
        run_sweep(smoke, tmp_path / "file", progress=False)
    assert not list(tmp_path.glob("**/results.jsonl"))


def test_cli_sweep(tmp_path, capsys):
    from fo_envs.cli import main

    assert main(["sweep", str(SWEEPS / "smoke.yaml"), "--out", str(tmp_path), "--workers", "2",
                 "--no-progress"]) == 0
    assert "sweep smoke: 4 trials run, 0 already in" in capsys.readouterr().out
    assert main(["sweep", str(SWEEPS / "smoke.yaml"), "--out", str(tmp_path), "--no-progress"]) == 0
    assert "0 trials run, 4 already in" in capsys.readouterr().out
    bad = _write(tmp_path / "bad.yaml", {"env_id": "fo_envs/InertialAxis-v0", "grid": {"xi": []}})
    with pytest.raises(SystemExit) as exc:
        main(["sweep", str(bad), "--out", str(tmp_path)])
    assert exc.value.code == 2 and "grid.xi is empty" in capsys.readouterr().err


# ---- the papers' maps: the sweep gives the reproduce loop's numbers ----------------------------
def test_scara_gain_map_config_is_figure_6_and_matches_the_reproduce_loop(tmp_path):
    from fo_envs.envs.scara import reproduce

    config = load_config(SWEEPS / "scara_gain_maps.yaml")
    trials = expand(config)
    grid = {(t["spec"]["env_kwargs"]["d_xyz"], t["spec"]["env_kwargs"]["hd_xyz"]) for t in trials}
    # reproduce.run's Figure 6 grid
    assert grid == {(float(d), float(hd)) for d in np.linspace(2000, 6000, 5)
                    for hd in np.linspace(0, 17000, 5)}
    for t in trials:  # KD at hd = 0, KDHD elsewhere
        assert t["spec"]["policy"] == ("kd" if t["spec"]["env_kwargs"]["hd_xyz"] == 0 else "kdhd")
    # a coarse version of it (both controllers), through the sweep and through reproduce.ice_ise_maps
    d_values, hd_values = [5000.0], [0.0, 8500.0]
    raw = yaml.safe_load((SWEEPS / "scara_gain_maps.yaml").read_text())
    raw["grid"]["d_xyz"] = d_values
    raw["points"] = [p for p in raw["points"] if p["hd_xyz"] in hd_values]
    result = run_sweep(_write(tmp_path / "coarse.yaml", raw), tmp_path / "out", workers=2, progress=False)
    assert result["failed"] == 0 and len(result["rows"]) == 2
    ice, ise = reproduce.ice_ise_maps(d_values, hd_values, progress=False)
    for row in result["rows"]:
        p = row["sweep"]["params"]
        i, j = d_values.index(p["d_xyz"]), hd_values.index(p["hd_xyz"])
        assert row["metrics"]["ice"] == ice[i, j] and row["metrics"]["ise"] == ise[i, j]


def test_rrpr_transpose_map_config_is_figure_10_and_matches_the_reproduce_loop(tmp_path, monkeypatch):
    from fo_envs.envs.rrpr import reproduce

    trials = expand(load_config(SWEEPS / "rrpr_jt_map.yaml"))
    got = {(t["spec"]["env_kwargs"]["khd"], t["spec"]["env_kwargs"]["kp"], t["spec"]["env_kwargs"]["kd"])
           for t in trials}
    assert got == {(float(h), float(p), float(d)) for h in reproduce.CARTESIAN_KHD_VALUES
                   for p in reproduce.MAP_KP for d in reproduce.MAP_KD}
    assert all(t["spec"]["env_kwargs"]["scheme"] == "transpose_jacobian" for t in trials)
    # a coarse version: the reproduce loop over 2 x 2 x 1 values, and the same through the sweep
    khd, kp, kd = (0.0, 50.0), np.array([200.0, 800.0]), np.array([50.0])
    monkeypatch.setattr(reproduce, "CARTESIAN_KHD_VALUES", khd)
    monkeypatch.setattr(reproduce, "MAP_KP", kp)
    monkeypatch.setattr(reproduce, "MAP_KD", kd)
    mp = reproduce.transpose_map()
    raw = yaml.safe_load((SWEEPS / "rrpr_jt_map.yaml").read_text())
    raw["points"] = [p for p in raw["points"] if p["khd"] in khd]
    raw["grid"] = {"kp": kp.tolist(), "kd": kd.tolist()}
    result = run_sweep(_write(tmp_path / "coarse.yaml", raw), tmp_path / "out", workers=2, progress=False)
    assert result["failed"] == 0 and len(result["rows"]) == 4
    for row in result["rows"]:
        p = row["sweep"]["params"]
        h, i, j = khd.index(p["khd"]), kp.tolist().index(p["kp"]), kd.tolist().index(p["kd"])
        assert row["metrics"]["e_norm_max_path"] == mp["e_max"][h][i][j]


# ---- search -------------------------------------------------------------------------------------
@needs_optuna
def test_optuna_search_on_validation_seeds_writes_the_best_trial_and_resumes(tmp_path):
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    out = tmp_path / "out"
    config = load_config(SWEEPS / "inertial_axis_pdd_search.yaml", search="optuna", trials=3)
    result = run_sweep(config, out, workers=2, progress=False)
    assert (result["ran"], result["failed"]) == (3, 0)
    rows = result["rows"]
    assert len(rows) == 3 * 5 and all(role_of(r["eval_seed"]) == "validation" for r in rows)
    assert all(r["split"] == "validation" and r["task"] == "benchmark" for r in rows)
    space = config["search"]["space"]
    for r in rows:
        for key in ("xi", "gamma"):
            assert space[key]["low"] <= r["sweep"]["params"][key] <= space[key]["high"]
            assert r["env_kwargs"][key] == r["sweep"]["params"][key]
    study = optuna.load_study(study_name=config["name"],
                              storage=JournalStorage(JournalFileBackend(str(out / sweep.OPTUNA_JOURNAL))))
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert len(complete) == 3
    # the study's values are the trials' mean validation returns; best.yaml holds the best one
    by_trial = {}
    for r in rows:
        by_trial.setdefault(r["sweep"]["trial"], []).append(r["reward"])
    assert sorted(t.value for t in complete) == pytest.approx(sorted(np.mean(v) for v in by_trial.values()),
                                                              rel=1e-12)
    best = yaml.safe_load(result["best"].read_text())
    assert best["split"] == "test"
    assert {k: best["env_kwargs"][k] for k in ("xi", "gamma")} == study.best_params
    # best.yaml is itself a sweep config: one trial on the 20 test seeds
    (trial,) = expand(load_config(result["best"]))
    assert trial["spec"]["split"] == "test" and trial["spec"]["policy"] == "pdd"
    # a second run continues the study: one more trial to reach 4
    more = run_sweep(load_config(SWEEPS / "inertial_axis_pdd_search.yaml", search="optuna", trials=4), out,
                     workers=1, progress=False)
    assert more["ran"] == 1
    assert len(optuna.load_study(study_name=config["name"], storage=JournalStorage(
        JournalFileBackend(str(out / sweep.OPTUNA_JOURNAL)))).trials) == 4


# ---- Ray Tune ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def ray_node():
    """A real single-node Ray with 2 CPUs (Ray's local mode no longer exists)."""
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


@needs_ray
@pytest.mark.slow
def test_ray_backend_gives_the_local_rows(tmp_path, ray_node):
    local = run_sweep(SWEEPS / "smoke.yaml", tmp_path / "local", workers=2, progress=False)
    on_ray = run_sweep(SWEEPS / "smoke.yaml", tmp_path / "ray", backend="ray", workers=2, progress=False)
    assert (on_ray["ran"], on_ray["failed"]) == (4, 0)
    assert _by_params(on_ray["rows"]) == _by_params(local["rows"])
    assert (tmp_path / "ray" / "ray").is_dir()  # Tune's storage path is DIR/ray
    again = run_sweep(SWEEPS / "smoke.yaml", tmp_path / "ray", backend="ray", workers=2, progress=False)
    assert (again["ran"], again["skipped"]) == (0, 4)


@needs_ray
@needs_optuna
@pytest.mark.slow
def test_ray_optuna_search(tmp_path, ray_node):
    config = load_config(SWEEPS / "inertial_axis_pdd_search.yaml", search="optuna", trials=3)
    result = run_sweep(config, tmp_path, backend="ray", workers=2, progress=False)
    assert (result["ran"], result["failed"]) == (3, 0)
    assert all(role_of(r["eval_seed"]) == "validation" for r in result["rows"])
    best = yaml.safe_load(result["best"].read_text())
    means = {}
    for r in result["rows"]:
        means.setdefault(r["sweep"]["trial"], []).append(r)
    top = max(means.values(), key=lambda rs: np.mean([r["reward"] for r in rs]))
    assert {k: best["env_kwargs"][k] for k in ("xi", "gamma")} == top[0]["sweep"]["params"]


# ---- training trials ---------------------------------------------------------------------------
@pytest.mark.slow
def test_training_trial_trains_then_evaluates_the_kept_checkpoint(tmp_path):
    pytest.importorskip("stable_baselines3")
    cfg = _write(tmp_path / "t.yaml", {"env_id": "fo_envs/InertialAxis-v0",
                                       "train": {"algo": "sac", "steps": 300, "eval_freq": 300, "seeds": [0]},
                                       "split": "validation", "episodes": 2})
    result = run_sweep(cfg, tmp_path / "out", workers=1, progress=False)
    assert result["failed"] == 0
    rows = result["rows"]
    assert len(rows) == 2 and all(r["policy_kind"] == "agent" and r["train_seed"] == 0 for r in rows)
    assert rows[0]["sweep"]["params"] == {"train_seed": 0}
    model = Path(rows[0]["policy"])
    assert model.is_file() and (model.parent / "train.log").is_file()
    assert rows[0]["env_kwargs"]["task"] == "benchmark"  # the recipe's training conditions


def test_benchmark_config_is_the_benchmark_plan_and_every_recipe():
    pytest.importorskip("agents.recipes")
    from agents.recipes import recipe_envs
    from baselines.runner import benchmark_plan

    trials = expand(load_config(SWEEPS / "benchmark.yaml"))
    classical = [t["spec"] for t in trials if not isinstance(t["spec"]["policy"], dict)]
    plan = [i for i in benchmark_plan(agents_dir="/nonexistent")
            if i["policy"] in sweep.ENVS[i["env_id"]].controllers]
    assert len(classical) == len(plan)
    for spec, item in zip(classical, plan, strict=True):
        assert (spec["env_id"], spec["policy"], spec["split"], spec["episodes"]) == (
            item["env_id"], item["policy"], item["split"], item["episodes"])
        assert spec["env_kwargs"] == {**item["env_kwargs"], "controller": item["policy"]}
    specs = [t["spec"] for t in trials]
    runs = [(s["env_id"], s["policy"]["train"]) for s in specs if isinstance(s["policy"], dict)]
    trained = sorted((env_id, train["algo"], train["seed"]) for env_id, train in runs)
    assert trained == sorted((env_id, algo, seed) for algo in ("sac", "td3", "ppo")
                             for env_id in recipe_envs(algo) for seed in range(5))
    assert all(t["spec"]["split"] == "test" for t in trials)
