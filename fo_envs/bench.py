"""``fo-envs bench``: env steps per second against bare MuJoCo physics on the same model.

``run(env_id, steps)`` times ``steps`` env steps (residual mode, zero action,
through ``gym.make`` so the wrappers count, resets included when an episode
ends), then ``steps`` bare ``mujoco.mj_step(model, data, nstep=n_substeps)``
calls on the env's own ``mj_model``/``mj_data`` (one env step's worth of physics
each). ``ratio = env_steps_per_s / physics_only_steps_per_s`` is the share of the
bare physics speed the env keeps (1 = no overhead). Both loops are warmed up first.

``run_all(steps)`` (``fo-envs bench --all``) measures every registered env the same way, one after
the other in one process, and prints a table; with ``--json``, one JSON object per env and line (with
its ``env`` id and ``substeps``) on stdout, the table on stderr. Progress goes to stderr.
"""

from __future__ import annotations

import json
import sys
import time

import gymnasium as gym
import mujoco
import numpy as np

from fo_envs.registry import ENVS, register_all

DEFAULT_ENV = "fo_envs/ScaraTracking-v0"


def _time_env(env, steps: int) -> float:
    zero = np.zeros(env.action_space.shape)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(zero)
        if terminated or truncated:
            env.reset()
    return time.perf_counter() - t0


def _time_physics(model, data, n_substeps: int, steps: int) -> float:
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data, nstep=n_substeps)
    return time.perf_counter() - t0


def _check_steps(steps) -> int:
    steps = int(steps)
    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    return steps


def measure(env_id: str = DEFAULT_ENV, steps: int = 3000) -> tuple[dict[str, float], int]:
    """Time one env; returns (``{"env_steps_per_s", "physics_only_steps_per_s", "ratio"}``,
    the physics steps per env step)."""
    steps = _check_steps(steps)
    register_all()
    env = gym.make(env_id, action_mode="residual")
    try:
        env.reset(seed=0)
        warm = max(10, min(steps // 10, 200))
        _time_env(env, warm)
        env.reset(seed=0)
        env_s = _time_env(env, steps)

        base = env.unwrapped
        model, data, n_sub = base.mj_model, base.mj_data, int(base.n_substeps)
        # hold the first classical command (unless the env drives its actuators per physics
        # step from a command of another size, e.g. the vacuum gripper: then ctrl stays 0)
        same = base.classical_command.shape == data.ctrl.shape
        env.reset(seed=0)
        if same:
            data.ctrl[:] = base.classical_command
        _time_physics(model, data, n_sub, warm)
        env.reset(seed=0)
        if same:
            data.ctrl[:] = base.classical_command
        phys_s = _time_physics(model, data, n_sub, steps)
    finally:
        env.close()
    env_rate = steps / env_s
    phys_rate = steps / phys_s
    return {"env_steps_per_s": env_rate, "physics_only_steps_per_s": phys_rate,
            "ratio": env_rate / phys_rate}, n_sub


def run(env_id: str = DEFAULT_ENV, steps: int = 3000, as_json: bool = False) -> dict[str, float]:
    """Measure and print; returns ``{"env_steps_per_s", "physics_only_steps_per_s", "ratio"}``."""
    result, n_sub = measure(env_id, steps)
    env_rate, phys_rate = result["env_steps_per_s"], result["physics_only_steps_per_s"]
    if as_json:
        print(json.dumps(result))
    else:
        print(
            f"{env_id}: {env_rate:,.0f} env steps/s (residual, zero action) vs "
            f"{phys_rate:,.0f} steps/s of bare mj_step(nstep={n_sub}); "
            f"ratio {result['ratio']:.2f} over {steps} steps"
        )
    return result


def run_all(steps: int = 3000, as_json: bool = False, env_ids=None) -> list[dict]:
    """Measure every registered env (or ``env_ids``) in one run; print a table, or with ``as_json``
    one JSON object per env and line; returns the rows (``{"env", "env_steps_per_s",
    "physics_only_steps_per_s", "ratio", "substeps"}``)."""
    steps = _check_steps(steps)
    ids = list(ENVS) if env_ids is None else list(env_ids)
    unknown = [i for i in ids if i not in ENVS]
    if unknown:
        raise ValueError(f"unknown env id(s) {unknown}; valid: {', '.join(ENVS)}")
    rows = []
    for k, env_id in enumerate(ids, 1):
        print(f"[{k}/{len(ids)}] {env_id}: {steps} env steps, then {steps} bare physics steps ...",
              file=sys.stderr, flush=True)
        result, n_sub = measure(env_id, steps)
        row = {"env": env_id, **result, "substeps": n_sub}
        rows.append(row)
        if as_json:
            print(json.dumps(row), flush=True)
    # the table also with --json, on stderr: stdout stays one JSON object per line
    print(format_table(rows, steps), file=sys.stderr if as_json else sys.stdout)
    return rows


def format_table(rows: list[dict], steps: int) -> str:
    """The Markdown table of ``run_all``'s rows."""
    lines = [f"env steps/s (residual, zero action) against bare mj_step(nstep=substeps) of the env's own "
             f"model, {steps} steps each, one run:", "",
             "| env | env steps/s | bare physics steps/s | ratio | substeps |", "|---|---|---|---|---|"]
    lines += [f"| {r['env']} | {r['env_steps_per_s']:,.0f} | {r['physics_only_steps_per_s']:,.0f} | "
              f"{r['ratio']:.3f} | {r['substeps']} |" for r in rows]
    return "\n".join(lines)
