"""Leaderboards from the runner's JSON lines: one table (and plot) per env.

``leaderboard(dir)`` loads every ``*.jsonl`` under ``dir`` (recursively), groups
the rows by ``(env_id, policy)`` and returns, per env, one entry per policy sorted
by mean episode return (best first). Means and standard deviations are over
episodes (population std, ``ddof=0``, as SB3's ``evaluate_policy``); metrics that
are missing or null in a row are left out of that metric's mean.

Rows for one policy recorded with different ``env_kwargs`` are still one group;
such a group is flagged (``mixed_env_kwargs``, a ``*`` in the table) — keep
different conditions in different directories to compare them.
"""

from __future__ import annotations

import functools
import inspect
import json
import math
import warnings
from collections import defaultdict
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

#: metrics aggregated besides the reward (each gets ``<name>_mean`` and ``<name>_std``)
METRICS = ("ise", "ice", "e_max", "effort_max")


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def row_problem(row: Any) -> str | None:
    """Why a decoded line cannot be a row (``None`` if it can). The runner writes non-finite
    numbers as ``null``, so ``null`` is a missing value, not an error."""
    if not isinstance(row, dict):
        return f"a JSON {type(row).__name__}, not an object"
    for key in ("env_id", "policy"):
        if not isinstance(row.get(key), str):
            return f"{key} must be a string, got {row.get(key)!r}"
    for key in ("reward", *METRICS):
        if row.get(key) is not None and not _is_number(row[key]):
            return f"{key} must be a number or null, got {row[key]!r}"
    if "seed" in row and not (isinstance(row["seed"], int) and not isinstance(row["seed"], bool)):
        return f"seed must be an integer, got {row['seed']!r}"
    if row.get("env_kwargs") is not None and not isinstance(row["env_kwargs"], dict):
        return f"env_kwargs must be an object, got {row['env_kwargs']!r}"
    return None


def load_rows(directory: str | Path) -> list[dict[str, Any]]:
    """All rows of all ``*.jsonl`` files under ``directory``. A line that is not UTF-8, not
    JSON, or whose fields have the wrong types (``row_problem``) is skipped with a warning
    naming its file and line, so one bad line never hides the rest of a board."""
    directory = Path(directory)
    if not directory.is_dir():
        raise ValueError(f"results directory {directory} does not exist")
    rows = []
    for path in sorted(directory.rglob("*.jsonl")):
        for lineno, raw in enumerate(path.read_bytes().splitlines(), start=1):
            if not raw.strip():
                continue
            try:
                row = json.loads(raw.decode("utf-8"))
            except UnicodeDecodeError as exc:
                problem = f"not UTF-8 (byte {raw[exc.start]:#04x} at column {exc.start + 1})"
            except json.JSONDecodeError as exc:
                problem = f"malformed JSON ({exc})"
            else:
                problem = row_problem(row)
            if problem is None:
                rows.append(row)
            else:
                warnings.warn(f"{path}:{lineno}: skipping the line: {problem}", stacklevel=2)
    return rows


def _mean_std(values: Iterable[Any]) -> tuple[float, float]:
    vals = [float(v) for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))]
    if not vals:
        return float("nan"), float("nan")
    arr = np.asarray(vals)
    return float(arr.mean()), float(arr.std())


#: env kwargs that say which policy acts, not under which conditions
_POLICY_KWARGS = ("controller", "action_mode")


@functools.cache
def env_defaults(env_id: str) -> dict[str, Any]:
    """The keyword defaults of a registered env's constructor, as JSON values (``{}`` for an id
    gymnasium does not know, e.g. rows of an env that was since removed)."""
    import gymnasium as gym
    from gymnasium.envs.registration import load_env_creator

    import fo_envs  # noqa: F401  (registers the ids)

    try:
        creator = load_env_creator(gym.spec(env_id).entry_point)
        params = inspect.signature(creator).parameters.values()
    except (gym.error.Error, ImportError, AttributeError, TypeError, ValueError):
        return {}
    return {p.name: json.loads(json.dumps(p.default)) for p in params
            if p.default is not inspect.Parameter.empty and _json_value(p.default)}


def _json_value(v) -> bool:
    try:
        json.dumps(v, allow_nan=False)
    except (TypeError, ValueError):
        return False
    return True


def board_name(row: dict[str, Any]) -> str:
    """The board a row belongs to: its env id, plus the conditions it ran under (the env
    kwargs other than the controller and action mode, and other than those equal to the env's
    own defaults, so that the paper's case named explicitly is the paper's case), so that only
    like is compared."""
    defaults = env_defaults(row["env_id"])
    cond = {k: v for k, v in (row.get("env_kwargs") or {}).items()
            if k not in _POLICY_KWARGS and not (k in defaults and defaults[k] == v)}
    if not cond:
        return row["env_id"]
    return f"{row['env_id']} [" + ", ".join(f"{k}={v}" for k, v in sorted(cond.items())) + "]"


def aggregate(rows: Iterable[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    """``{board: [entry, ...]}``, entries sorted by ``reward_mean`` descending. A board is
    an env id plus the conditions of its rows (``board_name``).

    An entry has ``policy, policy_kind, episodes, reward_mean, reward_std,
    <metric>_mean, <metric>_std`` for each of ``METRICS``, ``diverged`` (count) and
    ``mixed_env_kwargs``.
    """
    groups: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for row in rows:
        groups[(board_name(row), str(row["policy"]))].append(row)
    table: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for (env_id, policy), rs in groups.items():
        entry: dict[str, Any] = {
            "policy": policy,
            "policy_kind": rs[0].get("policy_kind", "other"),
            "episodes": len(rs),
        }
        entry["reward_mean"], entry["reward_std"] = _mean_std(r.get("reward") for r in rs)
        for m in METRICS:
            entry[f"{m}_mean"], entry[f"{m}_std"] = _mean_std(r.get(m) for r in rs)
        entry["diverged"] = sum(bool(r.get("diverged")) for r in rs)
        kwargs = {json.dumps(r.get("env_kwargs"), sort_keys=True) for r in rs}
        entry["mixed_env_kwargs"] = len(kwargs) > 1
        entry["command"] = next((r["command"] for r in rs if r.get("command")), None)
        table[env_id].append(entry)
    for entries in table.values():
        entries.sort(key=lambda e: (-e["reward_mean"] if math.isfinite(e["reward_mean"]) else math.inf,
                                    e["policy"]))
    return dict(sorted(table.items()))


def _fmt(x: float, spec: str = ".4g") -> str:
    return "-" if x is None or not math.isfinite(x) else format(x, spec)


def format_table(env_id: str, entries: list[dict[str, Any]]) -> str:
    """A plain-text table for one env."""
    header = ["policy", "episodes", "reward (mean ± std)", "ISE", "ICE",
              "e_max (SI)", "effort_max"]
    lines = []
    for e in entries:
        mark = " *" if e["mixed_env_kwargs"] else ""
        div = f" ({e['diverged']} diverged)" if e["diverged"] else ""
        lines.append([
            f"{e['policy']}{mark}",
            f"{e['episodes']}{div}",
            f"{_fmt(e['reward_mean'], '.6g')} ± {_fmt(e['reward_std'], '.3g')}",
            _fmt(e["ise_mean"]),
            _fmt(e["ice_mean"]),
            _fmt(e["e_max_mean"]),  # the env's own unit (m, rad, ...)
            _fmt(e["effort_max_mean"]),
        ])
    widths = [max(len(str(c)) for c in col) for col in zip(header, *lines, strict=False)]

    def fmt_row(cells):
        return "  ".join(str(c).ljust(w) for c, w in zip(cells, widths, strict=True)).rstrip()

    out = [env_id, fmt_row(header), fmt_row(["-" * w for w in widths])]
    out += [fmt_row(r) for r in lines]
    if any(e["mixed_env_kwargs"] for e in entries):
        out.append("* rows recorded with different env_kwargs are pooled")
    for e in entries:
        if e.get("command"):
            out.append(f"{e['policy']} was trained by: {e['command']}")
    return "\n".join(out)


def plot_path(directory: str | Path, env_id: str) -> Path:
    """``<dir>/leaderboard_<name>.png``, ``<name>`` being the board without the id's namespace."""
    name = env_id.split("/", 1)[-1]
    name = "".join(c if c.isalnum() or c in "-_." else "_" for c in name).strip("_")
    return Path(directory) / f"leaderboard_{name}.png"


def plot_env(env_id: str, entries: list[dict[str, Any]], path: str | Path) -> Path:
    """Reward vs ICE, with error bars (std over episodes), one labelled point per policy."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colors = {"classical": "tab:blue", "agent": "tab:orange", "other": "tab:gray"}
    fig, ax = plt.subplots(figsize=(7, 5))
    try:
        xs = []
        for i, e in enumerate(entries):
            x, y = e["ice_mean"], e["reward_mean"]
            if not (math.isfinite(x) and math.isfinite(y)):
                continue
            xs.append(x)
            ax.errorbar(x, y, xerr=e["ice_std"], yerr=e["reward_std"], fmt="o", capsize=3,
                        color=colors.get(e["policy_kind"], "tab:gray"))
            label = e["policy"] if len(e["policy"]) <= 30 else "…" + e["policy"][-29:]
            # staggered offsets so that close points keep readable labels
            ax.annotate(label, (x, y), textcoords="offset points", xytext=(6, 6 - 11 * (i % 3)),
                        fontsize=8)
        if xs and min(xs) > 0 and max(xs) / min(xs) > 100:
            ax.set_xscale("log")
        ax.set_xlabel("ICE (integral of squared actuator efforts)")
        ax.set_ylabel("episode return")
        ax.set_title(env_id)
        ax.grid(True, alpha=0.3)
        fig.tight_layout()
        path = Path(path)
        fig.savefig(path, dpi=120)
    finally:
        plt.close(fig)
    return path


def leaderboard(directory: str | Path, plot: bool = False, echo: bool = True) -> dict[str, list[dict]]:
    """Aggregate ``directory``'s results, print one table per env (``echo``), and with
    ``plot`` write ``leaderboard_<env>.png`` into ``directory``. Returns the tables."""
    table = aggregate(load_rows(directory))
    if echo:
        if not table:
            print(f"no results (*.jsonl) under {directory}")
        for env_id, entries in table.items():
            print(format_table(env_id, entries))
            print()
    if plot:
        for env_id, entries in table.items():
            p = plot_env(env_id, entries, plot_path(directory, env_id))
            if echo:
                print(f"wrote {p}")
    return table
