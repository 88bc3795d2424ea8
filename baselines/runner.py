"""The evaluation runner: one function scores classical controllers and trained agents alike.

``evaluate(env_id, policy)`` runs episodes and returns one row (a dict) per episode; with
``out_dir`` the rows are written as JSON lines to ``<out_dir>/results.jsonl``, replacing the rows
already there that measure the same thing (``row_key``), so that evaluating twice never counts a
seed twice. The episodes are the reset seeds ``seed, seed+1, ...``, or with ``split="test"`` the
benchmark's test episodes ``fo_envs.core.seeds.test_seeds(n)`` (the default for
``task="benchmark"``: a benchmark board is scored on the test seeds only). The env is built

* for a classical controller name: with ``controller=name``;
* for a trained model: with the ``env_kwargs`` of its sidecar (the env it was
  trained on);
* for ``zero`` / ``random``: with the defaults;

and ``env_kwargs`` given here (and ``task``) are applied on top (e.g. ``payload_mass=0.5`` to
test a policy off its training conditions).

Row keys (schema 2; ``ROW_KEYS``): ``schema, env_id, task, split`` (``"test"``, or null for
plain seeds), ``policy, policy_kind`` (``"classical"``, ``"agent"``, or ``"other"`` for
zero/random), ``algo, train_seed`` (from a model's sidecar; null for the others),
``policy_sha256`` (a model file's content hash), ``policy_seed`` (the ``random`` policy's
generator seed), ``controller, action_mode, eval_seed`` (the episode's reset seed), ``reward,
cost`` (the sum of ``info["cost"]``), ``length, diverged``, ``conditions`` (the reset info's:
what ``task="benchmark"`` drew), ``reward_terms`` (each reward term summed over the episode; the
normalised score needs the effort term), ``metrics`` (the last step's ``info["metrics"]``
flattened to floats; non-finite values are written as ``null`` to keep the file valid JSON),
``env_kwargs, command`` (the command that produced the model, from its sidecar), ``versions,
git_commit, git_dirty, timestamp``.

Rows of schema 1 (no ``schema`` key: ``seed`` for the episode, the metrics at the top level, no
reward terms) are still read: ``baselines.leaderboard.episode_seed`` and ``row_metrics``.

``run_plan`` runs a list of (env, policy) evaluations in a process pool (``published_plan``: the
paper-case boards; ``benchmark_plan``: the benchmark boards), which ``scripts/main.sh`` calls.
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
from baselines.leaderboard import env_defaults, episode_seed
from baselines.policies import (
    OTHER_POLICIES,
    AgentPolicy,
    RandomPolicy,
    load_sidecar,
    make_policy,
    model_file,
    sidecar_env_kwargs,
)
from fo_envs.core.parallel import worker_pool  # the one process pool (run_plan, baselines.sweep)
from fo_envs.core.seeds import TEST_EPISODES, VALIDATION_EPISODES, test_seeds, validation_seeds
from fo_envs.registry import env_spec

RESULTS_FILE = "results.jsonl"
#: the packages whose versions decide a result (constraints.txt pins them for the published rows)
_VERSIONED = ("fo-envs", "gymnasium", "mujoco", "numpy", "scipy", "stable-baselines3", "torch", "pettingzoo",
              "daqp", "clarabel", "cvxpy")
#: the layout of the rows ``evaluate`` writes (rows without ``schema`` are schema 1)
ROW_SCHEMA = 2
#: row keys written by the runner itself
ROW_KEYS = (
    "schema", "env_id", "task", "split", "policy", "policy_kind", "algo", "train_seed", "policy_sha256",
    "policy_seed", "controller", "action_mode", "eval_seed", "reward", "cost", "length", "diverged",
    "conditions", "reward_terms", "metrics", "env_kwargs", "command", "versions", "git_commit",
    "git_dirty", "timestamp",
)
#: named sets of episodes: ``split`` -> the reset seeds of its first n episodes (``validation``:
#: checkpoint choice and hyperparameter search only, ``baselines.sweep``; ``test``: the boards)
SPLITS = {"test": test_seeds, "validation": validation_seeds}
#: episodes of a split when ``episodes`` is not given
SPLIT_EPISODES = {"test": TEST_EPISODES, "validation": VALIDATION_EPISODES}
#: episodes of a plain (seed-numbered) evaluation when ``episodes`` is not given
DEFAULT_EPISODES = 5
#: the row keys that make two rows the same measurement (see ``row_key``; the episode's seed last)
IDENTITY_KEYS = ("env_id", "policy", "policy_sha256", "policy_seed", "env_kwargs")


def row_key(row: Mapping[str, Any]) -> str:
    """What a row measures: env, policy (a model's file and content hash; the random policy's
    generator seed, since its episodes depend on it), the env kwargs and the episode seed.
    Versions, commit and time are left out on purpose: re-running a measurement with another
    build replaces the old row instead of pooling both. A schema-1 row's ``seed`` and a
    schema-2 row's ``eval_seed`` fill the same place, so the two schemas' keys compare."""
    return json.dumps([*(row.get(k) for k in IDENTITY_KEYS), episode_seed(row)], sort_keys=True)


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
    """One episode from ``env.reset(seed=seed)``: return, cost, length, divergence, metrics, the
    reset info's conditions and each reward term summed over the episode."""
    obs, info = env.reset(seed=seed)
    conditions = info.get("conditions", {})
    state, episode_start = None, np.ones((1,), dtype=bool)
    total, cost, length, diverged = 0.0, 0.0, 0, False
    terms: dict[str, float] = {}
    while True:
        action, state = policy.predict(obs, state=state, episode_start=episode_start,
                                       deterministic=deterministic)
        obs, reward, terminated, truncated, info = env.step(action)
        episode_start = np.zeros((1,), dtype=bool)
        total += float(reward)
        cost += float(info.get("cost", 0.0))
        for k, v in info.get("reward_terms", {}).items():
            terms[k] = terms.get(k, 0.0) + float(v)
        length += 1
        diverged = diverged or bool(info.get("diverged", False))
        if terminated or truncated:
            break
    return {"reward": total, "cost": cost, "length": length, "diverged": diverged,
            "metrics": info.get("metrics", {}), "conditions": conditions, "reward_terms": terms}


def episode_seeds(episodes: int | None = None, seed: int | None = None, split: str | None = None,
                  task: str = "paper") -> tuple[list[int], str | None]:
    """(the reset seeds of an evaluation, its split). ``split`` names a set of episodes
    (``SPLITS``: ``"test"`` = ``test_seeds(n)``, n = ``episodes`` or ``TEST_EPISODES``;
    ``"validation"`` = ``validation_seeds(n)``, n = ``episodes`` or ``VALIDATION_EPISODES``);
    without it the seeds are ``seed .. seed+episodes-1`` (defaults 0 and ``DEFAULT_EPISODES``).
    ``task="benchmark"`` without a ``seed`` uses the test split: a benchmark board is scored on
    the test episodes only."""
    if split is None and seed is None and task == "benchmark":
        split = "test"
    if episodes is not None and (isinstance(episodes, bool) or int(episodes) < 1):
        raise ValueError(f"episodes must be >= 1, got {episodes!r}")
    if split is not None:
        if split not in SPLITS:
            raise ValueError(f"unknown split {split!r}; valid: {', '.join(map(repr, SPLITS))}")
        if seed is not None:
            raise ValueError(f"give a seed or a split, not both: split {split!r} fixes the episodes' seeds "
                             f"(got seed={seed!r})")
        return SPLITS[split](SPLIT_EPISODES[split] if episodes is None else int(episodes)), split
    first, n = int(seed or 0), DEFAULT_EPISODES if episodes is None else int(episodes)
    return list(range(first, first + n)), None


def _with_task(env_kwargs: Mapping[str, Any] | None, task: str | None) -> dict[str, Any]:
    kwargs = dict(env_kwargs or {})
    if task is None:
        return kwargs
    if "task" in kwargs and kwargs["task"] != task:
        raise ValueError(f"task={task!r} but env_kwargs ask for task={kwargs['task']!r}")
    return {**kwargs, "task": task}


def evaluate(
    env_id: str,
    policy_name_or_path: str | Path,
    episodes: int | None = None,
    seed: int | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
    out_dir: str | Path | None = None,
    progress: bool = True,
    task: str | None = None,
    split: str | None = None,
) -> list[dict[str, Any]]:
    """Score a policy over ``episodes`` episodes (see ``episode_seeds`` for which ones).

    ``task`` is the env's ``task`` keyword (``"paper"`` or ``"benchmark"``; a model's sidecar may
    set it). Returns the rows (see the module docstring); with ``out_dir`` also writes them to
    ``<out_dir>/results.jsonl`` (one JSON object per line; see ``write_rows``), after checking
    before the first episode that the file can be written.
    """
    results_path = None if out_dir is None else check_out_dir(out_dir)
    kwargs, sidecar = resolve_env_kwargs(env_id, policy_name_or_path, _with_task(env_kwargs, task))
    seeds, split = episode_seeds(episodes, seed, split,
                                 kwargs.get("task", env_defaults(env_id).get("task", "paper")))
    env = gym.make(env_id, **kwargs)
    try:
        policy = make_policy(policy_name_or_path, env, seed=seeds[0])
        base = env.unwrapped
        agent = isinstance(policy, AgentPolicy)
        common = {
            "schema": ROW_SCHEMA,
            "env_id": env_id,
            "task": getattr(base, "task", None),
            "split": split,
            "policy": policy.name,
            "policy_kind": policy.kind,
            "algo": sidecar.get("algo") if agent else None,
            "train_seed": sidecar.get("seed") if agent else None,
            "policy_sha256": file_sha256(policy.path) if agent else None,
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
        if progress:
            from tqdm.auto import tqdm

            seeds = tqdm(seeds, desc=f"{env_id} {policy.name}", unit="ep")
        rows = []
        for s in seeds:
            ep = run_episode(env, policy, s)
            rows.append({
                **common, "eval_seed": s, "reward": ep["reward"], "cost": ep["cost"],
                "length": ep["length"], "diverged": ep["diverged"],
                "conditions": _jsonable(ep["conditions"]), "reward_terms": _jsonable(ep["reward_terms"]),
                "metrics": flatten_metrics(ep["metrics"]), **provenance,
                "timestamp": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            })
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


def benchmark_plan(agents_dir: str | Path = "results/agents", episodes: int = TEST_EPISODES
                   ) -> list[dict[str, Any]]:
    """Every evaluation behind the benchmark boards: each registered env that has a benchmark task
    with each of its classical controllers, then every published benchmark agent, each training
    seed, all with ``task="benchmark"`` on the test episodes ``test_seeds(episodes)``.

    A published benchmark agent is a sidecar ``<agents_dir>/<env name>/<algo>/seed<k>/<name>.json``
    (``agents.multiseed``'s layout) whose ``env_kwargs`` have ``task: benchmark``; it is evaluated
    from its slim policy file (the sidecar's ``policy``), else its ``model`` zip. Items as
    ``published_plan``'s, with ``split: "test"`` and ``seed: None``."""
    def item(env_id, policy):
        return {"env_id": env_id, "policy": policy, "episodes": int(episodes), "seed": None,
                "split": "test", "env_kwargs": {"task": "benchmark"}}

    plan = [item(env_id, c) for env_id, spec in fo_envs.ENVS.items()
            if "task" in env_defaults(env_id) for c in spec.controllers]
    for side in sorted(Path(agents_dir).glob("*/*/seed*/*.json")):
        sidecar = load_sidecar(side)
        if (sidecar.get("env_kwargs") or {}).get("task") != "benchmark" or "env_id" not in sidecar:
            continue  # not a benchmark agent
        model = next((side.parent / sidecar[k] for k in ("policy", "model")
                      if sidecar.get(k) and (side.parent / sidecar[k]).is_file()), None)
        if model is None:
            raise ValueError(f"benchmark agent {side}: neither its policy file {sidecar.get('policy')!r} nor "
                             f"its model {sidecar.get('model')!r} is in {side.parent}")
        plan.append(item(sidecar["env_id"], model.as_posix()))
    return plan


def _run_item(item: Mapping[str, Any]) -> tuple[list[dict[str, Any]], float]:
    """One plan item, in a worker: its rows and the wall time (s)."""
    import time

    t0 = time.perf_counter()
    rows = evaluate(item["env_id"], item["policy"], episodes=item["episodes"], seed=item.get("seed"),
                    split=item.get("split"), env_kwargs=item["env_kwargs"], progress=False)
    return rows, time.perf_counter() - t0


def run_plan(plan: list[Mapping[str, Any]], out_dir: str | Path, jobs: int = 2,
             print_fn=print) -> list[dict[str, Any]]:
    """Run the plan's (env, policy) evaluations in ``jobs`` worker processes and write every row
    into ``<out_dir>/results.jsonl`` (this process alone writes, as each job ends, so rows of
    finished jobs survive an interruption). Prints one progress line per finished job. Returns
    the rows in plan order; an episode's row does not depend on ``jobs`` or on the order the jobs
    end in (each job builds its own env and policy)."""
    import time
    from concurrent.futures import as_completed

    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs must be an integer >= 1, got {jobs!r}")
    path = check_out_dir(out_dir)
    for item in plan:  # a bad item fails here, before any episode
        resolve_env_kwargs(item["env_id"], item["policy"], item["env_kwargs"])
    results: list[list[dict[str, Any]] | None] = [None] * len(plan)
    t0 = time.perf_counter()
    with worker_pool(jobs, len(plan)) as pool:
        futures = {pool.submit(_run_item, item): i for i, item in enumerate(plan)}
        for done, future in enumerate(as_completed(futures), start=1):
            i = futures[future]
            rows, wall = future.result()
            write_rows(rows, path)
            results[i] = rows
            item = plan[i]
            print_fn(f"[{done}/{len(plan)}] {item['env_id']} {item['policy']}: {len(rows)} episodes in "
                     f"{wall:.1f} s ({time.perf_counter() - t0:.0f} s elapsed)", flush=True)
    return [row for rows in results for row in rows or []]


def planned_keys(plan: list[Mapping[str, Any]]) -> list[str]:
    """The ``row_key`` of every row the plan writes (without running it)."""
    keys = []
    for item in plan:
        kwargs, _ = resolve_env_kwargs(item["env_id"], item["policy"], item["env_kwargs"])
        classical = item["policy"] in env_spec(item["env_id"]).controllers
        path = None if classical or item["policy"] in OTHER_POLICIES else model_file(item["policy"])
        seeds, _ = episode_seeds(item["episodes"], item.get("seed"), item.get("split"),
                                 kwargs.get("task", "paper"))
        base = {
            "env_id": item["env_id"], "policy": str(item["policy"]),
            "policy_sha256": file_sha256(path) if path is not None else None,
            "policy_seed": seeds[0] if item["policy"] == "random" else None,
            "env_kwargs": _jsonable(kwargs),
        }
        keys += [row_key({**base, "eval_seed": s}) for s in seeds]
    return keys


def main(argv: list[str] | None = None) -> int:
    """``python -m baselines {paper,benchmark} --out DIR [--jobs N] [--episodes N]``: run
    ``published_plan`` (the paper-case boards) or ``benchmark_plan`` into DIR (what scripts/main.sh
    calls: ``baselines/__main__.py``, a module the worker processes can import, not a script on stdin)."""
    import argparse
    import time

    parser = argparse.ArgumentParser(prog="python -m baselines", description=main.__doc__)
    parser.add_argument("plan", choices=("paper", "benchmark"))
    parser.add_argument("--out", required=True, metavar="DIR")
    parser.add_argument("--agents", default="results/agents", metavar="DIR",
                        help="published agents (default: %(default)s)")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                        help="worker processes (default: the number of cores, %(default)s)")
    parser.add_argument("--episodes", type=int, default=None,
                        help=f"episodes per policy (default: paper 3, benchmark {TEST_EPISODES})")
    args = parser.parse_args(argv)
    if args.plan == "paper":
        plan = published_plan(args.agents, episodes=args.episodes or 3)
    else:
        plan = benchmark_plan(args.agents, episodes=args.episodes or TEST_EPISODES)
    t0 = time.perf_counter()
    try:
        rows = run_plan(plan, args.out, jobs=args.jobs)
    except ValueError as exc:
        parser.error(str(exc))
    print(f"{args.plan} plan: {len(plan)} evaluations, {len(rows)} rows into {args.out}/{RESULTS_FILE} "
          f"in {time.perf_counter() - t0:.0f} s with {args.jobs} jobs", flush=True)
    return 0
