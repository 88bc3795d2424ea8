"""One sweep runner for every study: gain maps, seeds, training recipes and hyperparameter search.

``fo-envs sweep CONFIG --out DIR [--backend local|ray] [--workers N] [--address ADDR]
[--search optuna --trials N]`` expands a YAML config into *trials*, runs each trial once, and writes
every trial's episodes into ``DIR/results.jsonl`` as the rows of ``fo-envs eval``
(``baselines.runner``, schema 2), each with a ``sweep`` key: ``{"name", "trial", "params"}`` (the
config's name, the trial's hash, the swept values). ``fo-envs leaderboard DIR`` reads them as it
reads any results.

A config (``sweeps/*.yaml``)::

    name: smoke                          # optional (default: the file's stem)
    studies:                             # or one study's keys at the top level
      - env_id: fo_envs/InertialAxis-v0
        env_kwargs: {duration: 0.5}      # gym.make keywords of every trial
        grid: {controller: [pd, pdd], step: [0.5, 1.25]}   # the product of these lists
        points: [{xi: 0.3, gamma: 0.8}, {xi: 0.5, gamma: 1.0}]  # and of these joint values
        policy: classical                # the trial's `controller` (default); or a policy name or model
        episodes: 1                      # reset seeds seed .. seed+episodes-1 (runner.episode_seeds)
        seed: 0                          # or split: test | validation
      - env_id: fo_envs/InertialAxis-v0  # a training trial: train, then evaluate the kept checkpoint
        train: {algo: sac, recipe: agents/hyperparams/sac.yml, steps: 2000, seeds: [0, 1]}
        split: validation
    search:                              # optional: an Optuna study instead of the grid (one study)
      trials: 20
      metric: reward                     # reward, cost, or metrics.<name> (mean over the episodes)
      mode: max                          # or min
      sampler: tpe                       # or random
      seed: 0                            # the sampler's seed
      space:
        xi: {low: 0.1, high: 1.5}        # float (log: true for a log scale)
        gamma: {low: 0.1, high: 1.9}
        n_memory: {low: 2, high: 9, type: int}
        controller: {choices: [pd, pdd]}

Trials are the product of every ``grid`` list with every ``points`` entry (and every training
seed); ``params`` are the values a trial takes from them. A trial is identified by the sha256 of
its full configuration (env id, env kwargs, policy or training recipe, episodes) and the code
version (``code_version``: a content hash of the source of ``fo_envs``, ``baselines`` and
``agents``, and the versions of the packages that decide a result); ``DIR/trials/<hash>.json``
records it when it ends (its status, error, wall time, rows). A trial already recorded as ``ok``
is skipped, so a killed sweep continues where it stopped and a finished one reruns nothing; a
changed env or controller reruns every trial; delete a trial's record to redo it. A failed trial
is recorded with its error (and retried by the next run); it never stops the others. A training
trial's ``recipe`` file is hashed by its content too.

Backends: ``local`` (default) runs the trials not yet recorded through
``fo_envs.core.parallel.run_trials`` (the process pool of ``run_plan`` and of the papers'
reproductions) with ``--workers`` processes (default: the machine's cores). ``ray`` runs
each trial as one Ray Tune trial (``tune.Tuner``, ``tune.with_resources(..., {"cpu": 1})``) with
``DIR/ray`` as Tune's storage path, on a local single-node Ray or, with ``--address``, on an
existing cluster (``pip install -e '.[ray]'``). Classical trials are deterministic, so both give
the same rows. This process alone writes DIR, as each trial ends, with a progress bar (ETA over
trials) on stderr.

Search (``search:`` or ``--search optuna --trials N``): an Optuna study over ``space`` (keys are env
keywords), scored on the validation episodes ``fo_envs.core.seeds.validation_seeds`` (never the test
seeds: a search study's ``split`` must be ``validation``, its default). On the local backend this
process asks and tells the study, stored in ``DIR/optuna.journal`` (Optuna's journal storage, so a
re-run continues the study up to ``trials`` finished trials) and the workers evaluate the asked
trials; on ray it is Ray Tune's ``OptunaSearch`` (a rerun starts a new study; the trials of both
runs count for ``best.yaml``). The best trial is written to ``DIR/best.yaml``: a
sweep config of one study with the best values in its env kwargs, on the test split, so that
``fo-envs sweep DIR/best.yaml --out DIR/test`` scores it on the test seeds.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import inspect
import itertools
import json
import math
import os
import time
import traceback
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from baselines.runner import (
    RESULTS_FILE,
    SPLITS,
    check_out_dir,
    episode_seeds,
    evaluate,
    package_versions,
    resolve_env_kwargs,
    write_rows,
)
from fo_envs.core.parallel import run_trials, worker_pool
from fo_envs.registry import ENVS

BACKENDS = ("local", "ray")
SEARCHERS = ("optuna",)
TRIALS_DIR = "trials"
BEST_FILE = "best.yaml"
OPTUNA_JOURNAL = "optuna.journal"
#: a trial's policy that means "the classical controller the trial's env kwargs name"
CLASSICAL = "classical"
_STUDY_KEYS = ("env_id", "env_kwargs", "grid", "points", "policy", "train", "episodes", "seed", "split")
_TOP_KEYS = ("name", "studies", "search")
_TRAIN_KEYS = ("algo", "recipe", "steps", "seeds", "base", "eval_freq", "reward_scale")
_SEARCH_KEYS = ("trials", "metric", "mode", "sampler", "seed", "space")
_SPACE_KEYS = ("low", "high", "log", "type", "choices")


class SweepConfigError(ValueError):
    """A config that cannot run: the message names the file, the place and what is valid."""


# ---- the config -----------------------------------------------------------------------
def _env_parameters(env_id: str) -> list[str]:
    """The keyword names of the env's constructor (what ``gym.make(env_id, **kwargs)`` accepts)."""
    import gymnasium as gym
    from gymnasium.envs.registration import load_env_creator

    import fo_envs  # noqa: F401  (registers the ids)

    creator = load_env_creator(gym.spec(env_id).entry_point)
    return [p.name for p in inspect.signature(creator).parameters.values()
            if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY) and p.name != "self"]


def _check_keys(where: str, given: Mapping, valid, what: str = "key") -> None:
    for key in given:
        if key not in valid:
            raise SweepConfigError(f"{where}: unknown {what} {key!r}; valid: {', '.join(map(str, valid))}")


def _int(where: str, value, low: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or (low is not None and value < low):
        bound = "" if low is None else f" >= {low}"
        raise SweepConfigError(f"{where} must be an integer{bound}, got {value!r}")
    return value


def _mapping(where: str, value) -> dict:
    if value is None:
        return {}
    if not isinstance(value, Mapping) or not all(isinstance(k, str) for k in value):
        raise SweepConfigError(f"{where} must be a mapping of names to values, got {value!r}")
    return dict(value)


def _check_env_keys(where: str, env_id: str, keys) -> None:
    valid = _env_parameters(env_id)
    for key in keys:
        if key not in valid:
            raise SweepConfigError(f"{where}: unknown keyword {key!r} for {env_id}; "
                                   f"valid: {', '.join(valid)}")


def _study(where: str, raw) -> dict[str, Any]:
    """One study, checked: env id, keywords, grid, points, policy or training recipe, episodes."""
    if not isinstance(raw, Mapping):
        raise SweepConfigError(f"{where} must be a mapping with at least env_id, got {raw!r}")
    _check_keys(where, raw, _STUDY_KEYS)
    env_id = raw.get("env_id")
    if env_id not in ENVS:
        raise SweepConfigError(f"{where}: unknown env id {env_id!r}; valid: {', '.join(ENVS)}")
    env_kwargs = _mapping(f"{where}.env_kwargs", raw.get("env_kwargs"))
    grid = _mapping(f"{where}.grid", raw.get("grid"))
    for key, values in grid.items():
        if not isinstance(values, list):
            raise SweepConfigError(f"{where}.grid.{key} must be a list of values, got {values!r}")
        if not values:
            raise SweepConfigError(f"{where}.grid.{key} is empty: give at least one value")
    points = raw.get("points")
    if points is not None:
        if not isinstance(points, list) or not points:
            raise SweepConfigError(f"{where}.points must be a non-empty list of mappings, got {points!r}")
        points = [_mapping(f"{where}.points[{i}]", p) for i, p in enumerate(points)]
        if any(not p for p in points):
            raise SweepConfigError(f"{where}.points: an entry is empty; give each point at least one value")
    swept = [*grid, *{k for p in points or () for k in p}]
    both = sorted(set(grid) & {k for p in points or () for k in p})
    if both:
        raise SweepConfigError(f"{where}: {', '.join(both)} in both grid and points; sweep a keyword in one")
    _check_env_keys(where, env_id, [*env_kwargs, *swept])
    episodes, seed, split = raw.get("episodes"), raw.get("seed"), raw.get("split")
    if episodes is not None:
        _int(f"{where}.episodes", episodes, 1)
    if seed is not None:
        _int(f"{where}.seed", seed, 0)
    if split is not None and split not in SPLITS:
        raise SweepConfigError(f"{where}.split: unknown split {split!r}; valid: {', '.join(SPLITS)}")
    if split is not None and seed is not None:
        raise SweepConfigError(f"{where}: give seed or split, not both")
    train = raw.get("train")
    policy = raw.get("policy", CLASSICAL if train is None else None)
    if train is not None:
        if "policy" in raw:
            raise SweepConfigError(f"{where}: give policy or train, not both "
                                   f"(a training trial evaluates what it trains)")
        train = _train(f"{where}.train", train)
    elif not isinstance(policy, str) or not policy:
        raise SweepConfigError(f"{where}.policy must be {CLASSICAL!r}, a policy name or a model path, "
                               f"got {policy!r}")
    return {"env_id": env_id, "env_kwargs": env_kwargs, "grid": grid, "points": points or [{}],
            "policy": policy, "train": train, "episodes": episodes, "seed": seed, "split": split}


def _train(where: str, raw) -> dict[str, Any]:
    from agents.recipes import ALGOS  # the one upward import: training trials need the agents layer

    train = _mapping(where, raw)
    _check_keys(where, train, _TRAIN_KEYS)
    algo = train.get("algo", "sac")
    if algo not in ALGOS:
        raise SweepConfigError(f"{where}.algo: unknown algo {algo!r}; valid: {', '.join(ALGOS)}")
    seeds = train.get("seeds", [0])
    if not isinstance(seeds, list) or not seeds:
        raise SweepConfigError(f"{where}.seeds must be a non-empty list of training seeds (0..9999), "
                               f"got {seeds!r}")
    for s in seeds:
        if _int(f"{where}.seeds", s, 0) > 9999:
            raise SweepConfigError(f"{where}.seeds: {s} is not a training seed (0..9999)")
    if train.get("steps") is not None:
        _int(f"{where}.steps", train["steps"], 1)
    if train.get("recipe") is not None:
        recipe = Path(train["recipe"])
        if not recipe.is_file():
            raise SweepConfigError(f"{where}.recipe: {str(recipe)!r} is not a file (paths are relative to "
                                   f"the current directory)")
        train["recipe"] = recipe.as_posix()
        train["recipe_sha256"] = hashlib.sha256(recipe.read_bytes()).hexdigest()  # in the trial's hash
    return {**train, "algo": algo, "seeds": seeds}


def _search(where: str, raw) -> dict[str, Any]:
    search = _mapping(where, raw)
    _check_keys(where, search, _SEARCH_KEYS)
    search.setdefault("trials", 20)
    _int(f"{where}.trials", search["trials"], 1)
    metric = search.setdefault("metric", "reward")
    if metric not in ("reward", "cost") and not (isinstance(metric, str) and metric.startswith("metrics.")):
        raise SweepConfigError(f"{where}.metric: {metric!r}; valid: reward, cost or metrics.<name> "
                               f"(a key of the rows' metrics, e.g. metrics.ise)")
    if search.setdefault("mode", "max") not in ("max", "min"):
        raise SweepConfigError(f"{where}.mode: {search['mode']!r}; valid: max, min")
    if search.setdefault("sampler", "tpe") not in ("tpe", "random"):
        raise SweepConfigError(f"{where}.sampler: {search['sampler']!r}; valid: tpe, random")
    _int(f"{where}.seed", search.setdefault("seed", 0), 0)
    space = _mapping(f"{where}.space", search.get("space"))
    if not space:
        raise SweepConfigError(f"{where}.space is empty: name at least one env keyword to search")
    for key, dist in space.items():
        w = f"{where}.space.{key}"
        dist = _mapping(w, dist)
        _check_keys(w, dist, _SPACE_KEYS)
        if "choices" in dist:
            if not isinstance(dist["choices"], list) or not dist["choices"]:
                raise SweepConfigError(f"{w}.choices must be a non-empty list, got {dist['choices']!r}")
            continue
        kind = dist.get("type", "float")
        if kind not in ("float", "int"):
            raise SweepConfigError(f"{w}.type: {kind!r}; valid: float, int")
        low, high = dist.get("low"), dist.get("high")
        ok = all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                 for v in (low, high))
        if not ok or low >= high:
            raise SweepConfigError(f"{w} needs finite numbers low < high, got low={low!r}, high={high!r}")
        if dist.get("log") and low <= 0:
            raise SweepConfigError(f"{w}: log: true needs low > 0, got {low!r}")
        space[key] = dist
    search["space"] = space
    return search


def load_config(path: str | Path, search: str | None = None, trials: int | None = None) -> dict[str, Any]:
    """The checked config: ``{"name", "file", "studies": [...], "search": {...} | None}``.
    ``search``/``trials`` are the command line's ``--search optuna --trials N`` (over the file's
    ``search:`` section). Raises ``SweepConfigError`` naming what is wrong and what is valid."""
    try:
        import yaml
    except ImportError as exc:
        raise SweepConfigError(f"fo-envs sweep reads YAML: pip install -e '.[sweep]' ({exc})") from exc

    path = Path(path)
    if not path.is_file():
        raise SweepConfigError(f"sweep config {str(path)!r} does not exist")
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise SweepConfigError(f"sweep config {path} is not valid YAML: {exc}") from exc
    if not isinstance(raw, Mapping):
        raise SweepConfigError(f"sweep config {path} must be a mapping (name, studies, search), got "
                               f"{type(raw).__name__}")
    where = str(path)
    if "studies" in raw:
        _check_keys(where, raw, _TOP_KEYS)
        studies = raw["studies"]
        if not isinstance(studies, list) or not studies:
            raise SweepConfigError(f"{where}: studies must be a non-empty list of studies")
    else:
        _check_keys(where, raw, (*_TOP_KEYS, *_STUDY_KEYS))
        studies = [{k: v for k, v in raw.items() if k in _STUDY_KEYS}]
    name = raw.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise SweepConfigError(f"{where}.name must be a non-empty string, got {name!r}")
    config = {"name": name, "file": str(path),
              "studies": [_study(f"{where}: studies[{i}]", s) for i, s in enumerate(studies)], "search": None}
    if search is not None and search not in SEARCHERS:
        raise SweepConfigError(f"--search: unknown searcher {search!r}; valid: {', '.join(SEARCHERS)}")
    if search is None and trials is not None:
        raise SweepConfigError("--trials needs --search optuna (or a search: section in the config)")
    if raw.get("search") is not None or search is not None:
        if raw.get("search") is None:
            raise SweepConfigError(f"--search optuna needs a search: section with a space in {where}")
        s = _search(f"{where}: search", raw["search"])
        if trials is not None:
            s["trials"] = _int("--trials", trials, 1)
        _check_search_study(where, config["studies"], s)
        try:
            import optuna  # noqa: F401  (both backends search with it)
        except ImportError as exc:
            raise SweepConfigError(f"a search needs Optuna: pip install -e '.[sweep]' ({exc})") from exc
        config["search"] = s
    # a bad policy or keyword value fails here, before any trial runs
    for trial in expand(config):
        _resolve(trial)
    return config


def _check_search_study(where: str, studies: list[dict], search: dict) -> None:
    if len(studies) != 1:
        raise SweepConfigError(f"{where}: a search needs exactly one study (its base trial), "
                               f"got {len(studies)}")
    study = studies[0]
    if study["grid"] or study["points"] != [{}]:
        raise SweepConfigError(f"{where}: a search study has no grid or points; its space is search.space")
    if study["train"] is not None:
        raise SweepConfigError(f"{where}: searches run over env keywords of a classical or given policy, "
                               f"not over training trials")
    if study["seed"] is not None or study["split"] not in (None, "validation"):
        raise SweepConfigError(f"{where}: a search is scored on the validation episodes only (split: "
                               f"validation, the default); never the test seeds or plain seeds")
    study["split"] = "validation"
    _check_env_keys(f"{where}: search.space", study["env_id"], search["space"])


# ---- trials ---------------------------------------------------------------------------
#: the packages whose source decides a trial's rows (``code_version`` hashes their files)
CODE_PACKAGES = ("fo_envs", "baselines", "agents")
_CODE_SUFFIXES = (".py", ".xml", ".yml")


def source_sha256(roots=None) -> str:
    """sha256 over the source files (``.py``, MuJoCo ``.xml``, recipe ``.yml``) of the packages in
    ``roots`` (default: the installed ``CODE_PACKAGES``), with their relative paths."""
    import importlib

    if roots is None:
        roots = [Path(importlib.import_module(name).__file__).resolve().parent for name in CODE_PACKAGES]
    h = hashlib.sha256()
    for root in map(Path, roots):
        for path in sorted(p for p in root.rglob("*") if p.suffix in _CODE_SUFFIXES and p.is_file()):
            h.update(f"{root.name}/{path.relative_to(root).as_posix()}\0".encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def code_version() -> dict[str, Any]:
    """What a trial's hash holds besides its configuration: the content hash of the code that decides
    a result (``source_sha256``: uncommitted edits count, commits of docs or tests do not) and the
    versions of the packages that decide a result (``baselines.runner.package_versions``)."""
    return {"source_sha256": source_sha256(), "versions": package_versions()}


def trial_hash(trial: Mapping[str, Any], code: Mapping[str, Any]) -> str:
    """sha256 of the trial's configuration (its ``spec``) and ``code`` (``code_version()``)."""
    text = json.dumps({"spec": trial["spec"], "code": code}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def make_trial(study: Mapping[str, Any], params: Mapping[str, Any], name: str,
               train_seed: int | None = None) -> dict[str, Any]:
    """One trial: ``spec`` (what it runs, hashed) and ``params`` (the swept values) and the
    config's ``name``."""
    env_kwargs = {**study["env_kwargs"], **params}
    if study["train"] is not None:
        train = {k: v for k, v in study["train"].items() if k != "seeds"}
        policy: Any = {"train": {**train, "seed": train_seed}}
    elif study["policy"] == CLASSICAL:
        policy = env_kwargs.get("controller", ENVS[study["env_id"]].default_controller)
    else:
        policy = study["policy"]
    spec = {"env_id": study["env_id"], "env_kwargs": env_kwargs, "policy": policy,
            "episodes": study["episodes"], "seed": study["seed"], "split": study["split"]}
    return {"name": name, "spec": spec,
            "params": {**params, **({} if train_seed is None else {"train_seed": train_seed})}}


def expand(config: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Every trial of a grid config, in the order of its studies, grid (the product, the first key
    outermost), points and training seeds. A search config gives its one base trial."""
    trials = []
    for study in config["studies"]:
        keys = list(study["grid"])
        for combo in itertools.product(*(study["grid"][k] for k in keys)):
            for point in study["points"]:
                params = {**dict(zip(keys, combo, strict=True)), **point}
                seeds = study["train"]["seeds"] if study["train"] is not None else [None]
                trials += [make_trial(study, params, config["name"], s) for s in seeds]
    return trials


def _resolve(trial: Mapping[str, Any]) -> None:
    spec = trial["spec"]
    where = f"trial {trial['params'] or spec['env_kwargs']} of {spec['env_id']}"
    try:
        if not isinstance(spec["policy"], dict):
            kwargs, _ = resolve_env_kwargs(spec["env_id"], spec["policy"], spec["env_kwargs"])
        else:
            kwargs = spec["env_kwargs"]
        episode_seeds(spec["episodes"], spec["seed"], spec["split"], kwargs.get("task", "paper"))
    except ValueError as exc:
        raise SweepConfigError(f"{where}: {exc}") from exc


def run_trial(trial: Mapping[str, Any], out_dir: str | None = None) -> dict[str, Any]:
    """Run one trial (in a worker); never raises. Returns ``{"hash", "status" ("ok"/"failed"),
    "error", "wall_s", "rows"}``; the rows carry the ``sweep`` key. A training trial trains into
    ``<out_dir>/agents/<hash>/`` and evaluates the kept checkpoint."""
    t0 = time.perf_counter()
    spec = trial["spec"]
    try:
        policy = spec["policy"]
        if isinstance(policy, dict):
            from agents.train import train  # the one upward import: training trials need the agents layer

            t = {k: v for k, v in policy["train"].items() if k != "recipe_sha256"}
            where = Path(out_dir or ".") / "agents" / trial["hash"][:16]
            where.mkdir(parents=True, exist_ok=True)
            # SB3's table and the reward log go to <where>/train.log, not into the sweep's progress bar
            with (where / "train.log").open("w", buffering=1) as log, contextlib.redirect_stdout(log), \
                    contextlib.redirect_stderr(log):
                policy = train(spec["env_id"], algo=t.pop("algo"), seed=t.pop("seed"), out_dir=where,
                               env_kwargs=spec["env_kwargs"], progress=False, **t)
        rows = evaluate(spec["env_id"], policy, episodes=spec["episodes"], seed=spec["seed"],
                        split=spec["split"], env_kwargs=spec["env_kwargs"], progress=False)
        tag = {"name": trial["name"], "trial": trial["hash"], "params": trial["params"]}
        rows = [{**row, "sweep": tag} for row in rows]
        return {"hash": trial["hash"], "status": "ok", "error": None,
                "wall_s": time.perf_counter() - t0, "rows": rows}
    except Exception as exc:  # noqa: BLE001 - recorded; the other trials go on
        return {"hash": trial["hash"], "status": "failed",
                "error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc(),
                "wall_s": time.perf_counter() - t0, "rows": []}


def objective(rows: list[Mapping[str, Any]], metric: str) -> float:
    """The mean of ``metric`` (``reward``, ``cost`` or ``metrics.<name>``) over the rows; NaN if a
    row lacks it or it is not finite (the trial then counts as failed)."""
    values = []
    for row in rows:
        v = row["metrics"].get(metric.split(".", 1)[1]) if metric.startswith("metrics.") else row.get(metric)
        values.append(float("nan") if v is None else float(v))
    return float(sum(values) / len(values)) if values and all(map(math.isfinite, values)) else float("nan")


# ---- the record in DIR -----------------------------------------------------------------
def _record_path(out: Path, digest: str) -> Path:
    return out / TRIALS_DIR / f"{digest}.json"


def load_record(out: str | Path, digest: str) -> dict[str, Any] | None:
    path = _record_path(Path(out), digest)
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None  # absent, or half-written by a killed run: the trial runs again


def _save(out: Path, trial: Mapping[str, Any], result: Mapping[str, Any]) -> None:
    """The trial's rows into results.jsonl, then its record (written last and renamed: a record
    exists only for a trial whose rows are in)."""
    if result["rows"]:
        write_rows(list(result["rows"]), out / RESULTS_FILE)
    path = _record_path(out, result["hash"])
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps({**result, "spec": trial["spec"], "params": trial["params"],
                               "name": trial["name"]}, allow_nan=False, default=str))
    os.replace(tmp, path)


# ---- backends -------------------------------------------------------------------------
def _run_local(trials, workers, out, handle) -> None:
    # the bar is run_sweep's (it counts the skipped trials too); each trial is saved as it ends
    run_trials(functools.partial(run_trial, out_dir=str(out)), trials, jobs=workers, progress=False,
               on_result=lambda i, result: handle(trials[i], result))


def _ray_init(workers: int, address: str | None):
    try:
        import ray
        from ray import tune
    except ImportError as exc:
        raise SweepConfigError(f"--backend ray needs Ray Tune: pip install -e '.[ray]' ({exc})") from exc
    if not ray.is_initialized():
        if address is None:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, log_to_driver=False)
    return ray, tune


def _ray_trial_of(config: Mapping[str, Any], trials: list[dict], search: Mapping[str, Any] | None,
                  code: Mapping[str, Any]) -> dict[str, Any]:
    """The trial a Tune config stands for: ``trials[i]`` of a grid, or the base trial with the
    values Tune's searcher asked for."""
    if search is None:
        return trials[config["i"]]
    trial = make_search_trial(trials[0], config)
    trial["hash"] = trial_hash(trial, code)
    return trial


def _ray_trainable(config, trials, search, code, out_dir):
    """One Tune trial: one sweep trial, reported once (its result as JSON, and the objective)."""
    from ray import tune

    trial = _ray_trial_of(config, trials, search, code)
    result = run_trial(trial, out_dir)
    value = objective(result["rows"], search["metric"]) if search is not None else 0.0
    tune.report({"result_json": json.dumps({"trial": trial, "result": result}, default=str),
                 "objective": value})


def _ray_callback(tune, handle, sweep_trials, search, code):
    class _Collect(tune.Callback):
        """Writes each trial into DIR as it ends (in this process), so a killed sweep keeps them."""

        def on_trial_result(self, iteration, trials, trial, result, **info):  # Tune passes keywords
            data = json.loads(result["result_json"])
            handle(data["trial"], data["result"])

        def on_trial_error(self, iteration, trials, trial, **info):  # a worker that died, not a raise
            t = _ray_trial_of(trial.config, sweep_trials, search, code)
            handle(t, {"hash": t["hash"], "status": "failed", "error": f"Ray trial {trial.trial_id} failed "
                       f"(see {trial.error_file})", "wall_s": None, "rows": []})

    return _Collect()


def _run_ray(trials, workers, out, handle, code, address=None, search=None) -> None:
    """The trials (a search: its base trial) as Ray Tune trials, one CPU each."""
    ray, tune = _ray_init(workers, address)
    trainable = tune.with_parameters(_ray_trainable, trials=trials, search=search, code=code,
                                     out_dir=str(out))
    trainable = tune.with_resources(trainable, {"cpu": 1})
    if search is None:
        param_space = {"i": tune.grid_search(list(range(len(trials))))}
        tune_config = tune.TuneConfig(max_concurrent_trials=workers)
    else:
        from ray.tune.search.optuna import OptunaSearch

        param_space = {}
        searcher = OptunaSearch(space=_optuna_space(search["space"]), metric="objective",
                                mode=search["mode"], sampler=_sampler(search))
        tune_config = tune.TuneConfig(search_alg=searcher, num_samples=search["trials"],
                                      max_concurrent_trials=workers)
    run_config = tune.RunConfig(storage_path=str((out / "ray").resolve()), name=trials[0]["name"],
                                callbacks=[_ray_callback(tune, handle, trials, search, code)], verbose=0)
    tune.Tuner(trainable, param_space=param_space, tune_config=tune_config, run_config=run_config).fit()


# ---- search ---------------------------------------------------------------------------
def _optuna_space(space: Mapping[str, Any]) -> dict[str, Any]:
    from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution

    out = {}
    for key, d in space.items():
        if "choices" in d:
            out[key] = CategoricalDistribution(d["choices"])
        elif d.get("type") == "int":
            out[key] = IntDistribution(int(d["low"]), int(d["high"]), log=bool(d.get("log")))
        else:
            out[key] = FloatDistribution(float(d["low"]), float(d["high"]), log=bool(d.get("log")))
    return out


def _sampler(search: Mapping[str, Any], offset: int = 0):
    """The study's sampler, seeded with the config's seed plus ``offset`` (the trials a resumed study
    holds already: the same seed would propose its first values again)."""
    import optuna

    seed = search["seed"] + offset
    if search["sampler"] == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    return optuna.samplers.TPESampler(seed=seed)


def make_search_trial(base: Mapping[str, Any], params: Mapping[str, Any]) -> dict[str, Any]:
    """The base trial with the searched values in its env kwargs."""
    spec = {**base["spec"], "env_kwargs": {**base["spec"]["env_kwargs"], **params}}
    if base["spec"]["policy"] in ENVS[spec["env_id"]].controllers and "controller" in params:
        spec["policy"] = params["controller"]  # the classical controller follows the searched one
    return {"name": base["name"], "spec": spec, "params": dict(params)}


def _search_local(base, search, workers, out, handle, code) -> None:
    """Ask-and-tell: this process owns the study (stored in DIR, so a re-run continues it); the
    pool evaluates the asked trials, ``workers`` at a time."""
    from concurrent.futures import FIRST_COMPLETED, wait

    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    storage = JournalStorage(JournalFileBackend(str(out / OPTUNA_JOURNAL)))
    study = optuna.create_study(study_name=base["name"], storage=storage, load_if_exists=True,
                                direction="maximize" if search["mode"] == "max" else "minimize",
                                sampler=_sampler(search))
    if study.trials:
        study.sampler = _sampler(search, offset=len(study.trials))
    state = optuna.trial.TrialState
    for t in study.trials:  # asked by a run that was killed: fail it (not counted), ask its values again
        if t.state == state.RUNNING:
            study.tell(t.number, state=state.FAIL)
            study.enqueue_trial(t.params)
    # the finished trials: complete ones, and failed ones that ran (``_tell`` records their error)
    finished = sum(t.state == state.COMPLETE or (t.state == state.FAIL and "error" in t.user_attrs)
                   for t in study.trials)
    space = _optuna_space(search["space"])
    todo = max(search["trials"] - finished, 0)
    with worker_pool(workers, todo) as pool:
        inflight: dict = {}
        asked = 0
        while asked < todo or inflight:
            while asked < todo and len(inflight) < workers:
                ot = study.ask(space)
                asked += 1
                trial = make_search_trial(base, ot.params)
                trial["hash"] = trial_hash(trial, code)
                record = load_record(out, trial["hash"])
                if record is not None and record["status"] == "ok":  # the same values, already run
                    handle(trial, record, skipped=True)
                    _tell(study, ot, record, search)
                    continue
                inflight[pool.submit(run_trial, trial, str(out))] = (ot, trial)
            if not inflight:
                continue
            done, _ = wait(inflight, return_when=FIRST_COMPLETED)
            for future in done:
                ot, trial = inflight.pop(future)
                result = future.result()
                handle(trial, result)
                _tell(study, ot, result, search)


def _tell(study, ot, result, search) -> None:
    import optuna

    value = objective(result["rows"], search["metric"]) if result["status"] == "ok" else float("nan")
    ot.set_user_attr("trial_hash", result["hash"])
    if math.isfinite(value):
        study.tell(ot, value)
    else:
        ot.set_user_attr("error", result.get("error") or f"{search['metric']} is not finite")
        study.tell(ot, state=optuna.trial.TrialState.FAIL)


def write_best(out: Path, base: Mapping[str, Any], search: Mapping[str, Any],
               results: list[tuple[dict, dict]]) -> Path | None:
    """``DIR/best.yaml``: the best trial as a sweep config (its values in the env kwargs, the test
    split), from this sweep's trials and those recorded in DIR for the same base."""
    import yaml

    scored = []
    for trial, result in results:
        value = objective(result["rows"], search["metric"]) if result["status"] == "ok" else float("nan")
        if math.isfinite(value):
            scored.append((value, trial))
    if not scored:
        return None
    value, best = (max if search["mode"] == "max" else min)(scored, key=lambda vt: vt[0])
    spec = best["spec"]
    study = {"env_id": spec["env_id"], "env_kwargs": spec["env_kwargs"], "split": "test"}
    if spec["policy"] not in ENVS[spec["env_id"]].controllers:
        study["policy"] = spec["policy"]
    path = out / BEST_FILE
    header = (f"# best of {len(scored)} scored trials of the search {base['name']!r}: {search['metric']} = "
              f"{value:.6g} ({search['mode']}) as the mean over the validation episodes\n"
              f"# (fo_envs.core.seeds.validation_seeds); trial {best['hash']}, values {best['params']}.\n"
              f"# Score it on the test seeds: fo-envs sweep {path} --out <DIR>\n")
    path.write_text(header + yaml.safe_dump({"name": f"{base['name']}_best", **study}, sort_keys=False))
    return path


# ---- the driver -----------------------------------------------------------------------
def run_sweep(config: Mapping[str, Any] | str | Path, out_dir: str | Path, backend: str = "local",
              workers: int | None = None, address: str | None = None, progress: bool = True,
              print_fn: Callable[..., None] = print) -> dict[str, Any]:
    """Run a sweep (see the module docstring) into ``out_dir``; returns ``{"trials", "ran",
    "skipped", "failed", "rows", "best"}`` (rows of every trial of the config, the skipped ones' from
    their records, in trial order; ``best``: the path of ``best.yaml`` after a search)."""
    if not isinstance(config, Mapping):
        config = load_config(config)
    if backend not in BACKENDS:
        raise SweepConfigError(f"unknown backend {backend!r}; valid: {', '.join(BACKENDS)}")
    workers = (os.cpu_count() or 1) if workers is None else workers
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise SweepConfigError(f"--workers must be an integer >= 1, got {workers!r}")
    if address is not None and backend != "ray":
        raise SweepConfigError("--address joins a Ray cluster: it needs --backend ray")
    out = check_out_dir(out_dir).parent
    code = code_version()
    search = config["search"]
    trials = expand(config)
    for t in trials:
        t["hash"] = trial_hash(t, code)
    done: dict[str, tuple[dict, dict]] = {}
    todo = []
    for t in trials:
        record = load_record(out, t["hash"])
        if search is None and record is not None and record.get("status") == "ok":
            done[t["hash"]] = (t, record)
        elif search is None:
            todo.append(t)
    total = search["trials"] if search is not None else len(trials)
    failed, ran = [], []
    from tqdm.auto import tqdm

    bar = tqdm(total=total, initial=len(done), desc=f"sweep {config['name']}", unit="trial",
               disable=not progress)

    def handle(trial, result, skipped=False):
        if not skipped:
            _save(out, trial, result)
            ran.append(trial["hash"])
        done[trial["hash"]] = (trial, result)
        if result["status"] != "ok":
            failed.append((trial, result))
            print_fn(f"trial {trial['hash'][:12]} {trial['params']} failed: {result['error']}", flush=True)
        bar.update(1)
        bar.set_postfix(failed=len(failed))

    if done and search is None:
        print_fn(f"{len(done)} of {len(trials)} trials already in {out} (skipped)", flush=True)
    try:
        if search is None and todo:
            if backend == "local":
                _run_local(todo, workers, out, handle)
            else:
                _run_ray(todo, workers, out, handle, code, address=address)
        elif search is not None:
            base = trials[0]
            if backend == "local":
                _search_local(base, search, workers, out, handle, code)
            else:
                _run_ray([base], workers, out, handle, code, address=address, search=search)
    finally:
        bar.close()
    best = None
    if search is not None:
        base = trials[0]
        recorded = []
        for path in sorted((out / TRIALS_DIR).glob("*.json")):
            rec = load_record(out, path.stem)
            if rec and rec.get("name") == config["name"] and rec["spec"]["env_id"] == base["spec"]["env_id"]:
                recorded.append(({"name": rec["name"], "spec": rec["spec"], "params": rec["params"],
                                  "hash": rec["hash"]}, rec))
        best = write_best(out, base, search, recorded)
    order = list(done) if search is not None else [t["hash"] for t in trials]
    rows = [row for h in order if h in done for row in done[h][1]["rows"]]
    return {"trials": len(order), "ran": len(ran), "skipped": len(order) - len(ran), "failed": len(failed),
            "rows": rows, "best": best}
