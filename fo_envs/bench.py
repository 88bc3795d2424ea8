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

``measure_vector(env_id, num_envs, steps)`` (``fo-envs bench --vector N``, with or without ``--all``)
times the native vector env (``gym.make_vec(id, num_envs=N)``, fo_envs.core.vector) over ``steps``
batch steps (each of its N envs runs ``steps`` steps, autoreset included, as the one env does: an env
that caches per episode, e.g. the ankle's plans, is compared at the same point of its episodes)
against one ``gym.make`` env over ``steps`` steps, in the same run:
``speedup = vector_env_steps_per_s / env_steps_per_s``, in the vector env's default layout and in
the other one (one process with its physics on threads against a worker process per core), in
interleaved rounds (``--rounds``, default 3: medians).
"""

from __future__ import annotations

import json
import sys
import time

import gymnasium as gym
import mujoco
import numpy as np

from fo_envs.core.parallel import default_jobs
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


def _time_vector(venv, batch_steps: int) -> float:
    zero = np.zeros(venv.action_space.shape)
    t0 = time.perf_counter()
    for _ in range(batch_steps):
        venv.step(zero)
    return time.perf_counter() - t0


def measure_vector(env_id: str = DEFAULT_ENV, num_envs: int = 16, steps: int = 3000,
                   rounds: int = 3) -> dict[str, float]:
    """Time the native vector env of ``num_envs`` against one env, ``steps`` env steps each, in its
    default layout and in the other one (a default of one process, its physics on threads, against
    a worker process per core; a default of processes against one process), in ``rounds``
    interleaved rounds (one env, the default layout, the other, again), each rate the median of
    its rounds and each speedup the median of the rounds' own: this machine's speed drifts within
    seconds, and a ratio of two rates timed apart drifts with it. Returns ``{"num_envs", "rounds",
    "batched", "workers", "threads", "env_steps_per_s", "vector_env_steps_per_s", "speedup",
    "other_workers", "other_threads", "other_env_steps_per_s", "speedup_other"}``: ``workers`` the
    processes (this one included), ``threads`` each one's physics threads (``core.vector``);
    ``batched``: whether the scenario's batched class steps its batches (``core.batched``), else env
    by env."""
    steps = _check_steps(steps)
    if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
        raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
    if isinstance(rounds, bool) or not isinstance(rounds, int) or rounds < 1:
        raise ValueError(f"rounds must be an integer >= 1, got {rounds!r}")
    register_all()
    warm = max(10, min(steps // 10, 200))
    env = gym.make(env_id, action_mode="residual")
    venvs = []
    try:
        env.reset(seed=0)
        _time_env(env, warm)
        env.reset(seed=0)
        default = gym.make_vec(env_id, num_envs=num_envs, action_mode="residual")
        venvs.append(default)
        layout = default.unwrapped
        other_workers = min(default_jobs(), num_envs) if layout.workers == 1 else 1
        venvs.append(gym.make_vec(env_id, num_envs=num_envs, action_mode="residual", workers=other_workers))
        for venv in venvs:
            venv.reset(seed=0)
            _time_vector(venv, warm)  # the one env's warm-up
            venv.reset(seed=0)
        rates = {"single": [], "vector": [], "other": []}
        for _ in range(rounds):
            rates["single"].append(steps / _time_env(env, steps))
            for key, venv in zip(("vector", "other"), venvs, strict=True):
                rates[key].append(num_envs * steps / _time_vector(venv, steps))
        other = venvs[1].unwrapped
        row = {"num_envs": num_envs, "rounds": rounds, "batched": layout.batched is not None,
               "workers": layout.workers, "threads": layout.threads, "other_workers": other.workers,
               "other_threads": other.threads}
    finally:
        env.close()
        for venv in venvs:
            venv.close()
    single = np.array(rates["single"])
    row["env_steps_per_s"] = float(np.median(single))
    for key, prefix, speedup in (("vector", "vector_", "speedup"), ("other", "other_", "speedup_other")):
        row[f"{prefix}env_steps_per_s"] = float(np.median(rates[key]))
        row[speedup] = float(np.median(np.array(rates[key]) / single))
    return row


def run_vector(num_envs: int, steps: int = 3000, as_json: bool = False, env_ids=None,
               rounds: int = 3) -> list[dict]:
    """``measure_vector`` for ``env_ids`` (default: every registered env) in one run; prints a table,
    or with ``as_json`` one JSON object per env and line (the table then on stderr)."""
    steps = _check_steps(steps)
    return _run_each(env_ids, as_json, f"{steps} steps of one env, then of {num_envs} in the native vector "
                     f"env (its default layout, then the other one), {rounds} interleaved rounds",
                     lambda env_id: measure_vector(env_id, num_envs, steps, rounds),
                     lambda rows: format_vector_table(rows, steps))


def _layout(workers: int, threads: int) -> str:
    """'1 process x 2 threads', '2 processes': the processes and each one's physics threads."""
    text = f"{workers} process{'es' if workers > 1 else ''}"
    return text + (f" x {threads} threads" if threads > 1 else "")


def _compiled() -> str:
    """Whether the compiled laws run (``core.jit``): the cable robot's speed depends on it."""
    from fo_envs.core import jit
    return "compiled laws (fo_envs.core.jit): " + ("on" if jit.ENABLED else f"off, {jit.REASON}")


def format_vector_table(rows: list[dict], steps: int) -> str:
    """The Markdown table of ``run_vector``'s rows."""
    rounds = rows[0]["rounds"] if rows else 1
    lines = [f"native vector env (gym.make_vec) against one gym.make env, {steps} steps of every env "
             f"(residual, zero action), one run, medians of {rounds} interleaved rounds; {_compiled()}:", "",
             "| env | N | batched | one env steps/s | vector env steps/s (default layout) | speedup "
             "| other layout: steps/s | speedup |", "|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['env']} | {r['num_envs']} | {'yes' if r['batched'] else 'no'} "
              f"| {r['env_steps_per_s']:,.0f} "
              f"| {r['vector_env_steps_per_s']:,.0f} ({_layout(r['workers'], r['threads'])}) "
              f"| {r['speedup']:.2f}x "
              f"| {r['other_env_steps_per_s']:,.0f} ({_layout(r['other_workers'], r['other_threads'])}) "
              f"| {r['speedup_other']:.2f}x |"
              for r in rows]
    return "\n".join(lines)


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

    def row(env_id: str) -> dict:
        result, n_sub = measure(env_id, steps)
        return {**result, "substeps": n_sub}

    return _run_each(env_ids, as_json, f"{steps} env steps, then {steps} bare physics steps", row,
                     lambda rows: format_table(rows, steps))


def _run_each(env_ids, as_json: bool, what: str, measure_row, table) -> list[dict]:
    """``measure_row(env_id)`` for every id of ``env_ids`` (default: every registered env) in one run,
    after a progress line (``what``) on stderr; prints ``table(rows)``, or with ``as_json`` one JSON
    object per env and line on stdout and the table on stderr (stdout stays JSON lines)."""
    ids = list(ENVS) if env_ids is None else list(env_ids)
    unknown = [i for i in ids if i not in ENVS]
    if unknown:
        raise ValueError(f"unknown env id(s) {unknown}; valid: {', '.join(ENVS)}")
    rows = []
    for k, env_id in enumerate(ids, 1):
        print(f"[{k}/{len(ids)}] {env_id}: {what} ...", file=sys.stderr, flush=True)
        rows.append({"env": env_id, **measure_row(env_id)})
        if as_json:
            print(json.dumps(rows[-1]), flush=True)
    print(table(rows), file=sys.stderr if as_json else sys.stdout)
    return rows


def format_table(rows: list[dict], steps: int) -> str:
    """The Markdown table of ``run_all``'s rows."""
    lines = [f"env steps/s (residual, zero action) against bare mj_step(nstep=substeps) of the env's own "
             f"model, {steps} steps each, one run; {_compiled()}:", "",
             "| env | env steps/s | bare physics steps/s | ratio | substeps |", "|---|---|---|---|---|"]
    lines += [f"| {r['env']} | {r['env_steps_per_s']:,.0f} | {r['physics_only_steps_per_s']:,.0f} | "
              f"{r['ratio']:.3f} | {r['substeps']} |" for r in rows]
    return "\n".join(lines)
