"""The README's train line, run for real: the installed ``fo-envs`` console script trains, then scores it.

Issue 12: the CLI test mocks ``agents.train.train``, so CI never ran the real command (it
crashed on a missing ``rich``). This runs the installed entry point as a subprocess, as a
user would, with a tiny number of steps.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

ENV_ID = "fo_envs/ScaraTracking-v0"
NAME = "ScaraTracking-v0_kdhd_sac_seed0"


def _console_script() -> str:
    """The ``fo-envs`` script installed beside this interpreter (the project's [project.scripts])."""
    script = shutil.which("fo-envs", path=str(Path(sys.executable).parent))
    if script is None:
        pytest.fail(f"no fo-envs console script beside {sys.executable}: install the project "
                    "(pip install -e '.[train,dev]')")
    return script


def _run(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    return subprocess.run([_console_script(), *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=600)


def test_installed_script_version(tmp_path):
    proc = _run("--version", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"fo-envs {version('fo-envs')}"


@pytest.mark.slow
def test_readme_train_line_then_eval(tmp_path):
    # the README's line, with --steps 300 instead of 200000 (below SAC's learning_starts: no update)
    proc = _run("train", ENV_ID, "--algo", "sac", "--base", "kdhd", "--steps", "300", "--out", "runs/agents",
                "--log-every", "100", cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    out = tmp_path / "runs" / "agents"
    assert f"saved runs/agents/{NAME}.zip" in proc.stdout
    assert proc.stdout.count("reward_per_step") == 3  # the reward log, every 100 steps
    assert (out / f"{NAME}.zip").is_file()
    side = json.loads((out / f"{NAME}.json").read_text())
    assert side["env_id"] == ENV_ID and side["base"] == "kdhd" and side["steps"] == 300
    assert side["command"].startswith(f"fo-envs train {ENV_ID} --algo sac --base kdhd --steps 300")
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == ["agents"]  # no staging folder left

    proc = _run("eval", ENV_ID, "--policy", f"runs/agents/{NAME}.zip", "--episodes", "1",
                "--out", "runs/eval", "--no-progress", cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    (line,) = (tmp_path / "runs" / "eval" / "results.jsonl").read_text().splitlines()
    row = json.loads(line)
    assert row["policy"] == f"runs/agents/{NAME}.zip" and row["policy_kind"] == "agent"
    assert row["controller"] == "kdhd" and row["action_mode"] == "residual"
    # the recipe trains on task="benchmark", whose episode lengths vary
    assert row["length"] > 0 and not row["diverged"] and math.isfinite(row["reward"])
    assert f"runs/agents/{NAME}.zip" in proc.stdout


def test_installed_script_trains_on_the_native_vector_env(tmp_path):
    """`fo-envs train --n-envs 2` through the console script (its workers start by forkserver from
    a real __main__), and a bad --n-envs is a usage error."""
    proc = _run("train", "fo_envs/InertialAxis-v0", "--steps", "400", "--eval-freq", "400", "--n-envs", "2",
                "--out", "runs/agents", cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    side = json.loads((tmp_path / "runs" / "agents" / "InertialAxis-v0_pdd_sac_seed0.json").read_text())
    assert side["n_envs"] == 2 and "--n-envs 2" in side["command"]
    bad = _run("train", "fo_envs/InertialAxis-v0", "--n-envs", "0", cwd=tmp_path)
    assert bad.returncode == 2 and "--n-envs must be >= 1, got 0" in bad.stderr
