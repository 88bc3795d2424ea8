"""The evaluation runner: one function scores classical controllers and trained agents alike.

``evaluate(env_id, policy)`` runs episodes with seeds ``seed, seed+1, ...`` and
returns one row (a dict) per episode; with ``out_dir`` the rows are written as
JSON lines to ``<out_dir>/results.jsonl``, replacing the rows already there that measure the
same thing (``row_key``), so that evaluating twice never counts a seed twice. The env is built

* for a classical controller name: with ``controller=name``;
* for a trained model: with the ``env_kwargs`` of its sidecar (the env it was
  trained on);
* for ``zero`` / ``random``: with the defaults;

and ``env_kwargs`` given here are applied on top (e.g. ``payload_mass=0.5`` to
test a policy off its training conditions).

Row keys: ``env_id, policy, policy_kind, policy_sha256`` (a model file's content hash),
``policy_seed`` (the ``random`` policy's generator seed), ``controller, action_mode, seed, reward,
length, diverged``, every entry of the last step's ``info["metrics"]`` (flattened,
floats; non-finite values are written as ``null`` to keep the file valid JSON),
``env_kwargs, command`` (the command that produced the model, from its sidecar),
``versions, git_commit, git_dirty, timestamp``.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import math
import os
import subprocess
import tempfile
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import fo_envs  # noqa: F401  (registers the ids)
from baselines.policies import (
    OTHER_POLICIES,
    AgentPolicy,
    RandomPolicy,
    load_sidecar,
    make_policy,
    model_file,
    sidecar_env_kwargs,
)
from fo_envs.registry import env_spec

RESULTS_FILE = "results.jsonl"
#: the packages whose versions decide a result (constraints.txt pins them for the published rows)
_VERSIONED = ("fo-envs", "gymnasium", "mujoco", "numpy", "scipy", "stable-baselines3", "torch", "pettingzoo",
              "daqp", "clarabel", "cvxpy")
#: row keys written by the runner itself (a metric with one of these names is prefixed "metric_")
ROW_KEYS = (
    "env_id", "policy", "policy_kind", "policy_sha256", "policy_seed", "controller", "action_mode",
    "seed", "reward", "length", "diverged", "env_kwargs", "command", "versions", "git_commit",
    "git_dirty", "timestamp",
)
#: the row keys that make two rows the same measurement (see ``row_key``)
IDENTITY_KEYS = ("env_id", "policy", "policy_sha256", "policy_seed", "env_kwargs", "seed")


def row_key(row: Mapping[str, Any]) -> str:
    """What a row measures: env, policy (a model's file and content hash; the random policy's
    generator seed, since its episodes depend on it), the env kwargs and the episode seed.
    Versions, commit and time are left out on purpose: re-running a measurement with another
    build replaces the old row instead of pooling both."""
    return json.dumps([row.get(k) for k in IDENTITY_KEYS], sort_keys=True)


def file_sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    with Path(path).open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def check_out_dir(out_dir: str | Path) -> Path:
    """``<out_dir>/results.jsonl``, after checking that it can be written (the directory is
    created); raises ``ValueError`` naming the problem. Called before any episode runs, so that
    a bad ``out_dir`` never costs an evaluation."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out/out_dir {str(out)!r} is an existing file; it must be a directory "
                         f"(the rows go to {str(out / RESULTS_FILE)!r})")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"cannot create the results directory {str(out)!r}: {exc.strerror or exc}") from exc
    path = out / RESULTS_FILE
    if path.exists() and not path.is_file():
        raise ValueError(f"{str(path)!r} exists and is not a file; remove it or choose another directory")
    if not os.access(out, os.W_OK | os.X_OK) or (path.exists() and not os.access(path, os.R_OK | os.W_OK)):
        raise ValueError(f"the results directory {str(out)!r} is not writable")
    return path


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

    Returns the rows (see the module docstring); with ``out_dir`` also writes them to
    ``<out_dir>/results.jsonl`` (one JSON object per line; see ``write_rows``), after checking
    before the first episode that the file can be written.
    """
    if int(episodes) < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes!r}")
    results_path = None if out_dir is None else check_out_dir(out_dir)
    kwargs, sidecar = resolve_env_kwargs(env_id, policy_name_or_path, env_kwargs)
    env = gym.make(env_id, **kwargs)
    try:
        policy = make_policy(policy_name_or_path, env, seed=seed)
        base = env.unwrapped
        common = {
            "env_id": env_id,
            "policy": policy.name,
            "policy_kind": policy.kind,
            "policy_sha256": file_sha256(policy.path) if isinstance(policy, AgentPolicy) else None,
            "policy_seed": policy.seed if isinstance(policy, RandomPolicy) else None,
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
    if results_path is not None:
        write_rows(rows, results_path)
    return rows


def write_rows(rows: list[dict[str, Any]], path: str | Path) -> int:
    """Write rows as JSON lines (strict JSON: NaN/inf become null) into ``path``, replacing the
    lines there with the same ``row_key``; other lines, unreadable ones included, are kept as
    they are. The file is rewritten through a temporary file and renamed, so an interrupted
    write never leaves half a file. Returns the number of rows replaced."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    new = [json.dumps(_jsonable(row), allow_nan=False) for row in rows]
    keys = {row_key(json.loads(line)) for line in new}
    kept, replaced = [], 0
    if path.exists():
        for line in path.read_bytes().decode("utf-8", errors="surrogateescape").splitlines():
            try:
                old = json.loads(line)
            except ValueError:
                old = None
            if isinstance(old, dict) and row_key(old) in keys:
                replaced += 1
            elif line.strip():
                kept.append(line)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", errors="surrogateescape") as f:
            f.writelines(line + "\n" for line in [*kept, *new])
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return replaced


# ---- the published boards -------------------------------------------------------------
#: the file in an agent's directory that lists the boards it is published on (see ``published_plan``)
BOARDS_FILE = "boards.json"


def _agent_boards(sidecar: Mapping[str, Any], boards_file: Path) -> list[dict[str, Any]]:
    """An agent's boards: its ``boards.json`` if there is one, else its training conditions
    (the sidecar's env kwargs) with every classical controller of the env beside it when they
    are not the defaults (under the defaults they are on the env's default board already)."""
    if boards_file.is_file():
        boards = json.loads(boards_file.read_text())
        if not isinstance(boards, list) or not all(isinstance(b, dict) for b in boards):
            raise ValueError(f"{boards_file} must hold a JSON list of objects (one per board)")
        return boards
    trained = sidecar_env_kwargs(dict(sidecar))
    cond = {k: v for k, v in trained.items() if k not in ("controller", "action_mode")}
    classical = list(env_spec(sidecar["env_id"]).controllers) if cond else []
    return [{"env_kwargs": cond, "policies": ["agent", *classical]}]


def published_plan(agents_dir: str | Path = "results/agents", episodes: int = 3) -> list[dict[str, Any]]:
    """Every evaluation behind the published boards, in the order ``scripts/main.sh`` runs them:
    each registered env with each of its classical controllers under the defaults (the paper's
    case), then each published agent (a ``.zip`` beside its JSON sidecar under ``agents_dir``)
    on its boards. A ``boards.json`` beside an agent lists its boards when its training
    conditions are not where it is judged (e.g. the cable robot's agent trains on 2.5 s
    episodes and is judged on the paper's 4 s case): a list of ``{"env_kwargs": {...},
    "policies": ["agent", <classical name>, ...], "episodes": N, "seed": S}`` (``episodes`` and
    ``seed`` optional). Each item: ``env_id, policy, episodes, seed, env_kwargs`` (the
    ``--env-kwarg`` values; the runner applies them over a model's sidecar)."""
    plan = [{"env_id": env_id, "policy": c, "episodes": episodes, "seed": 0, "env_kwargs": {}}
            for env_id, spec in fo_envs.ENVS.items() for c in spec.controllers]
    for model in sorted(Path(agents_dir).glob("*/*.zip")):
        sidecar = load_sidecar(model)
        if not sidecar:
            continue  # not a published agent (e.g. a checkpoint without a sidecar)
        for board in _agent_boards(sidecar, model.parent / BOARDS_FILE):
            for policy in board.get("policies", ["agent"]):
                plan.append({
                    "env_id": sidecar["env_id"],
                    "policy": str(model) if policy == "agent" else policy,
                    "episodes": int(board.get("episodes", episodes)),
                    "seed": int(board.get("seed", 0)),
                    "env_kwargs": dict(board.get("env_kwargs") or {}),
                })
    return plan


def plan_command(item: Mapping[str, Any], out_dir: str | Path) -> list[str]:
    """The ``fo-envs eval`` command line of one ``published_plan`` item."""
    cmd = ["fo-envs", "eval", item["env_id"], "--policy", str(item["policy"]),
           "--episodes", str(item["episodes"]), "--seed", str(item["seed"]), "--out", str(out_dir),
           "--no-progress"]
    return cmd + [f"--env-kwarg={k}={json.dumps(v)}" for k, v in item["env_kwargs"].items()]


def planned_keys(plan: list[Mapping[str, Any]]) -> list[str]:
    """The ``row_key`` of every row the plan writes (without running it)."""
    keys = []
    for item in plan:
        kwargs, _ = resolve_env_kwargs(item["env_id"], item["policy"], item["env_kwargs"])
        classical = item["policy"] in env_spec(item["env_id"]).controllers
        path = None if classical else model_file(item["policy"])
        base = {
            "env_id": item["env_id"], "policy": str(item["policy"]),
            "policy_sha256": file_sha256(path) if path is not None else None,
            "policy_seed": item["seed"] if item["policy"] == "random" else None,
            "env_kwargs": _jsonable(kwargs),
        }
        keys += [row_key({**base, "seed": s}) for s in range(item["seed"], item["seed"] + item["episodes"])]
    return keys
