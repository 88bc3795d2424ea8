"""The evaluation runner: one function scores classical controllers and trained agents alike.

``evaluate(env_id, policy)`` runs episodes with seeds ``seed, seed+1, ...`` and
returns one row (a dict) per episode; with ``out_dir`` the rows are appended as
JSON lines to ``<out_dir>/results.jsonl``. The env is built

* for a classical controller name: with ``controller=name``;
* for a trained model: with the ``env_kwargs`` of its sidecar (the env it was
  trained on);
* for ``zero`` / ``random``: with the defaults;

and ``env_kwargs`` given here are applied on top (e.g. ``payload_mass=0.5`` to
test a policy off its training conditions).

Row keys: ``env_id, policy, policy_kind, controller, action_mode, seed, reward,
length, diverged``, every entry of the last step's ``info["metrics"]`` (flattened,
floats; non-finite values are written as ``null`` to keep the file valid JSON),
``env_kwargs, command`` (the command that produced the model, from its sidecar),
``versions, git_commit, git_dirty, timestamp``.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import subprocess
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import fo_envs  # noqa: F401  (registers the ids)
from baselines.policies import (
    OTHER_POLICIES,
    load_sidecar,
    make_policy,
    model_file,
    sidecar_env_kwargs,
)
from fo_envs.registry import env_spec

RESULTS_FILE = "results.jsonl"
_VERSIONED = ("fo-envs", "gymnasium", "mujoco", "numpy", "stable-baselines3")
#: row keys written by the runner itself (a metric with one of these names is prefixed "metric_")
ROW_KEYS = (
    "env_id", "policy", "policy_kind", "controller", "action_mode", "seed", "reward", "length",
    "diverged", "env_kwargs", "command", "versions", "git_commit", "git_dirty", "timestamp",
)


def package_versions() -> dict[str, str]:
    """Installed versions of the packages that decide a result (absent ones are skipped)."""
    out = {}
    for name in _VERSIONED:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pass
    return out


def git_state() -> tuple[str, bool | None]:
    """(short commit, dirty) of the checkout fo_envs is imported from, ("unknown", None) if none."""
    where = Path(fo_envs.__file__).resolve().parent
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=where, capture_output=True, text=True,
            timeout=10, check=True,
        ).stdout.strip()
        status = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"], cwd=where, capture_output=True,
            text=True, timeout=10, check=True,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return "unknown", None
    return (commit or "unknown"), bool(status.strip())


def _to_float(v) -> float | None:
    f = float(v)
    return f if math.isfinite(f) else None


def flatten_metrics(metrics: Mapping[str, Any], prefix: str = "") -> dict[str, float | None]:
    """Nested metrics as flat ``{name: float}`` (``a: {b: 1}`` -> ``a_b``; arrays -> ``name_i``)."""
    out: dict[str, float | None] = {}
    for key, value in metrics.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten_metrics(value, prefix=f"{name}_"))
        elif isinstance(value, (bool, np.bool_)):
            out[name] = float(value)
        elif np.ndim(value) == 0:
            try:
                out[name] = _to_float(value)
            except (TypeError, ValueError):
                continue  # not a number (e.g. a label): not a metric
        else:
            for i, v in enumerate(np.ravel(value)):
                out[f"{name}_{i}"] = _to_float(v)
    return out


def _jsonable(value):
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return [_jsonable(v) for v in value.tolist()]
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return _to_float(value)
    return value


def resolve_env_kwargs(
    env_id: str, policy_name_or_path: str | Path, env_kwargs: Mapping[str, Any] | None = None
) -> tuple[dict[str, Any], dict[str, Any]]:
    """(env kwargs to build ``env_id`` with for this policy, the model's sidecar or ``{}``)."""
    spec = env_spec(env_id)
    user = dict(env_kwargs or {})
    name = str(policy_name_or_path)
    if name in spec.controllers:
        if "controller" in user and user["controller"] != name:
            raise ValueError(
                f"policy {name!r} runs the env with controller={name!r}, "
                f"but env_kwargs ask for controller={user['controller']!r}"
            )
        return {**user, "controller": name}, {}
    if name in OTHER_POLICIES:
        return user, {}
    path = model_file(policy_name_or_path)
    if path is None:
        valid = ", ".join(map(repr, (*spec.controllers, *OTHER_POLICIES)))
        raise ValueError(
            f"unknown policy {name!r}; valid: {valid} or a path to a Stable-Baselines3 model (.zip)"
        )
    if not path.is_file():
        raise ValueError(f"model file {path} does not exist")
    sidecar = load_sidecar(path)
    trained_on = sidecar.get("env_id")
    if trained_on and trained_on != env_id:
        raise ValueError(f"model {path} was trained on {trained_on!r}, not {env_id!r}")
    trained = sidecar_env_kwargs(sidecar)
    for key in ("controller", "action_mode"):  # the residual is only meaningful on its own base
        if key in trained and key in user and user[key] != trained[key]:
            raise ValueError(
                f"model {path} was trained with {key}={trained[key]!r}; "
                f"env_kwargs cannot change it to {user[key]!r}"
            )
    return {**trained, **user}, sidecar


def run_episode(env, policy, seed: int, deterministic: bool = True) -> dict[str, Any]:
    """One episode from ``env.reset(seed=seed)``: return, length, divergence and metrics."""
    obs, info = env.reset(seed=seed)
    state, episode_start = None, np.ones((1,), dtype=bool)
    total, length, diverged = 0.0, 0, False
    while True:
        action, state = policy.predict(obs, state=state, episode_start=episode_start,
                                       deterministic=deterministic)
        obs, reward, terminated, truncated, info = env.step(action)
        episode_start = np.zeros((1,), dtype=bool)
        total += float(reward)
        length += 1
        diverged = diverged or bool(info.get("diverged", False))
        if terminated or truncated:
            break
    return {"reward": total, "length": length, "diverged": diverged, "metrics": info.get("metrics", {})}


def evaluate(
    env_id: str,
    policy_name_or_path: str | Path,
    episodes: int = 5,
    seed: int = 0,
    env_kwargs: Mapping[str, Any] | None = None,
    out_dir: str | Path | None = None,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Score a policy over ``episodes`` episodes (seeds ``seed .. seed+episodes-1``).

    Returns the rows (see the module docstring); with ``out_dir`` also appends
    them to ``<out_dir>/results.jsonl`` (one JSON object per line).
    """
    if int(episodes) < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes!r}")
    kwargs, sidecar = resolve_env_kwargs(env_id, policy_name_or_path, env_kwargs)
    env = gym.make(env_id, **kwargs)
    try:
        policy = make_policy(policy_name_or_path, env, seed=seed)
        base = env.unwrapped
        common = {
            "env_id": env_id,
            "policy": policy.name,
            "policy_kind": policy.kind,
            "controller": getattr(base, "controller_name", None),
            "action_mode": getattr(base, "action_mode", None),
        }
        commit, dirty = git_state()
        provenance = {
            "env_kwargs": _jsonable(kwargs),
            "command": sidecar.get("command"),
            "versions": package_versions(),
            "git_commit": commit,
            "git_dirty": dirty,
        }
        seeds = range(int(seed), int(seed) + int(episodes))
        if progress:
            from tqdm.auto import tqdm

            seeds = tqdm(seeds, desc=f"{env_id} {policy.name}", unit="ep")
        rows = []
        for s in seeds:
            ep = run_episode(env, policy, s)
            row = {**common, "seed": s, "reward": ep["reward"], "length": ep["length"],
                   "diverged": ep["diverged"]}
            for k, v in flatten_metrics(ep["metrics"]).items():
                row[f"metric_{k}" if k in ROW_KEYS else k] = v
            row.update(provenance)
            row["timestamp"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
            rows.append(row)
            if progress:
                seeds.set_postfix(reward=f"{ep['reward']:.4g}")
    finally:
        env.close()
    if out_dir is not None:
        write_rows(rows, Path(out_dir) / RESULTS_FILE)
    return rows


def write_rows(rows: list[dict[str, Any]], path: str | Path) -> Path:
    """Append rows as JSON lines (strict JSON: NaN/inf become null)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("a") as f:
        for row in rows:
            f.write(json.dumps(_jsonable(row), allow_nan=False) + "\n")
    return path
