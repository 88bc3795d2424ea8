"""The leaderboard's figures (matplotlib, PNG), from ``baselines.leaderboard.aggregate``'s tables.

Per board: ``leaderboard_<board>.png``, the return against ICE (what users asked for), and
``tradeoff_<board>.png``, the scenario's error (ISE) against ICE, lower-left is better, with the
Pareto front marked; both with the 95 % bootstrap intervals of the means on both axes. Across
boards: ``summary.png``, the normalised score IQM of every policy with its interval (classical
vs agents), written when some board has a score. ``plot_files`` names what ``write_plots``
writes, so a test can hold a directory to exactly that.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

#: units of the ISE and ICE metrics per env (from each env's metrics and docs/<scenario>.md)
UNITS = {
    "fo_envs/ScaraTracking-v0": ("m^2 s", "N^2 m^2 s"),
    "fo_envs/PuuContact-v0": ("m^2 s", "N^2 s"),
    "fo_envs/InertialAxis-v0": ("rad^2 s", "N^2 m^2 s"),
    "fo_envs/ScaraIsoPath-v0": ("m^2 s", "N^2 m^2 s"),
    "fo_envs/HybridForce2R-v0": ("s, errors / position_scale and / force_scale", "N^2 m^2 s"),
    "fo_envs/VacuumGripperGrasp-v0": ("rad^2 s", "vacuum force, N^2 s"),
    "fo_envs/CableFailureRecovery-v0": ("platform velocity, m^2/s", "cable forces, N^2 s"),
    "fo_envs/CableAnkleRehab-v0": ("rad^2 s", "N^2 m^2 s"),
}
COLORS = {"classical": "tab:blue", "agent": "tab:orange", "other": "tab:gray"}
#: the summary's x axis starts at least here (scores below are marked at the edge with their value)
SUMMARY_LEFT = -2.0


def _units(env_id: str) -> tuple[str, str]:
    return UNITS.get(env_id, ("env units", "env units"))


def _file_name(prefix: str, board: str) -> str:
    name = board.split("/", 1)[-1]
    name = "".join(c if c.isalnum() or c in "-_." else "_" for c in name).strip("_")
    return f"{prefix}_{name}.png"


def plot_path(directory: str | Path, board: str) -> Path:
    """``<dir>/leaderboard_<name>.png`` (return vs ICE), ``<name>`` the board without the id's namespace."""
    return Path(directory) / _file_name("leaderboard", board)


def tradeoff_path(directory: str | Path, board: str) -> Path:
    """``<dir>/tradeoff_<name>.png`` (ISE vs ICE)."""
    return Path(directory) / _file_name("tradeoff", board)


def _has_score(table) -> bool:
    return any(e["score_iqm"] is not None for data in table.values() for e in data["entries"])


def plot_files(table: dict[str, dict[str, Any]], directory: str | Path) -> list[Path]:
    """The files ``write_plots(table, directory)`` writes."""
    out = [p for board in table for p in (plot_path(directory, board), tradeoff_path(directory, board))]
    return out + ([Path(directory) / "summary.png"] if _has_score(table) else [])


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _finite(*xs) -> bool:
    return all(x is not None and math.isfinite(x) for x in xs)


def _err(x, ci):
    """Matplotlib's asymmetric error bar [[below], [above]] from an interval."""
    if not ci or not _finite(*ci):
        return None
    return [[max(x - ci[0], 0.0)], [max(ci[1] - x, 0.0)]]


def pareto_front(points: list[tuple[float, float]]) -> list[int]:
    """Indices of the points no other point dominates (lower-or-equal in both coordinates and
    lower in one), sorted by the first coordinate."""
    front = [i for i, (x, y) in enumerate(points)
             if not any((a <= x and b <= y) and (a < x or b < y) for a, b in points)]
    return sorted(front, key=lambda i: points[i])


def _scatter(ax, entries, ykey, yci, log_ok: bool):
    """Points with 95 % CI bars; returns the plotted (entry, x, y)."""
    shown = []
    for e in entries:
        x, y = e["ice_mean"], e[ykey]
        if not _finite(x, y):
            continue
        ax.errorbar(x, y, xerr=_err(x, e["ice_ci"]), yerr=_err(y, e[yci]), fmt="o", capsize=3,
                    color=COLORS.get(e["policy_kind"], "tab:gray"), ms=5, lw=1)
        shown.append((e, x, y))
    for i, (e, x, y) in enumerate(shown):  # staggered offsets: close points keep readable labels
        ax.annotate(e["label"], (x, y), textcoords="offset points", xytext=(6, 6 - 11 * (i % 3)), fontsize=8)
    xs = [x for _, x, _ in shown]
    if log_ok and xs and min(xs) > 0 and max(xs) / min(xs) > 100:
        ax.set_xscale("log")
    return shown


def _legend(ax, kinds, extra=(), what="mean"):
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], marker="o", ls="", color=COLORS[k], label=f"{k} ({what}, 95 % CI)")
               for k in ("classical", "agent", "other") if k in kinds]
    ax.legend(handles=[*handles, *extra], fontsize=8, loc="best")


def _title(board: str, data) -> str:
    n = data["n_episodes"]
    return f"{board}\n{n} episode{'s' if n != 1 else ''}; bars: 95 % stratified bootstrap CI"


def plot_reward(board: str, data: dict[str, Any], path: str | Path) -> Path:
    """Return against ICE (means with 95 % CIs), one labelled point per policy."""
    plt = _pyplot()
    entries = data["entries"]
    _, ice_unit = _units(entries[0]["env_id"]) if entries else ("", "")
    fig, ax = plt.subplots(figsize=(8, 5.5))
    try:
        _scatter(ax, entries, "reward_mean", "reward_mean_ci", log_ok=True)
        _legend(ax, {e["policy_kind"] for e in entries})
        ax.set_xlabel(f"ICE, integral of squared actuator efforts ({ice_unit})")
        ax.set_ylabel("episode return (reward units; higher is better)")
        ax.set_title(_title(board, data), fontsize=10)
        ax.grid(True, alpha=0.3)
        fig.tight_layout()
        fig.savefig(path, dpi=120)
    finally:
        plt.close(fig)
    return Path(path)


def plot_tradeoff(board: str, data: dict[str, Any], path: str | Path) -> Path:
    """ISE against ICE (means with 95 % CIs on both axes), the Pareto front (lower-left) marked."""
    plt = _pyplot()
    from matplotlib.lines import Line2D

    entries = data["entries"]
    ise_unit, ice_unit = _units(entries[0]["env_id"]) if entries else ("", "")
    fig, ax = plt.subplots(figsize=(8, 5.5))
    try:
        shown = _scatter(ax, entries, "ise_mean", "ise_ci", log_ok=True)
        ys = [y for _, _, y in shown]
        if ys and min(ys) > 0 and max(ys) / min(ys) > 100:
            ax.set_yscale("log")
        front = pareto_front([(x, y) for _, x, y in shown])
        if front:
            fx, fy = [shown[i][1] for i in front], [shown[i][2] for i in front]
            ax.step(fx, fy, where="post", color="tab:green", lw=1.5, alpha=0.7, zorder=0)
            ax.scatter(fx, fy, s=160, facecolors="none", edgecolors="tab:green", lw=1.5, zorder=3)
        extra = [Line2D([], [], marker="o", ms=11, mfc="none", mec="tab:green", color="tab:green",
                        label="Pareto front (no policy has both lower ISE and lower ICE)")]
        _legend(ax, {e["policy_kind"] for e in entries}, extra)
        ax.set_xlabel(f"ICE, integral of squared actuator efforts ({ice_unit}; lower is better)")
        ax.set_ylabel(f"ISE, integral of squared error ({ise_unit}; lower is better)")
        ax.set_title(_title(board, data), fontsize=10)
        ax.grid(True, alpha=0.3)
        fig.tight_layout()
        fig.savefig(path, dpi=120)
    finally:
        plt.close(fig)
    return Path(path)


def plot_summary(table: dict[str, dict[str, Any]], path: str | Path) -> Path:
    """Normalised score IQM with its 95 % CI, per board (one row each) and policy: 0 is the best
    classical controller, 1 its non-effort penalties removed at its effort."""
    plt = _pyplot()
    boards = [b for b, d in table.items() if any(e["score_iqm"] is not None for e in d["entries"])]
    fig, ax = plt.subplots(figsize=(9, 1.2 + 0.9 * len(boards)))
    try:
        kinds = set()
        scores = [e["score_iqm"] for b in boards for e in table[b]["entries"] if _finite(e["score_iqm"])]
        # the interesting range is around [0, 1]; a far worse controller (e.g. one that crashes, -100) is
        # drawn at the left edge with its value, so that it does not squash that range
        lo, hi = max(min(scores) - 0.2, SUMMARY_LEFT), max(max(scores) + 0.2, 1.3)
        for row, board in enumerate(reversed(boards)):
            scored = [e for e in table[board]["entries"] if _finite(e["score_iqm"])]
            for k, e in enumerate(scored):
                y = row + (k - (len(scored) - 1) / 2) * min(0.6 / max(len(scored) - 1, 1), 0.2)
                x, color = e["score_iqm"], COLORS.get(e["policy_kind"], "tab:gray")
                kinds.add(e["policy_kind"])
                if x < lo:
                    ax.plot(lo, y, marker="<", color=color, ms=6, clip_on=False)
                    ax.annotate(f"{e['label']} ({x:.3g}, off scale)", (lo, y), textcoords="offset points",
                                xytext=(6, 3), fontsize=7)
                    continue
                ax.errorbar(x, y, xerr=_err(x, e["score_ci"]), fmt="o", capsize=3, ms=5, color=color)
                ax.annotate(e["label"], (x, y), textcoords="offset points", xytext=(5, 3), fontsize=7)
        ax.set_xlim(lo, hi)
        zero = ax.axvline(0.0, color="k", lw=0.8, ls="--", label="0: the best classical controller")
        one = ax.axvline(1.0, color="k", lw=0.8, ls=":",
                         label="1: its non-effort penalties removed at its effort")
        ax.set_yticks(range(len(boards)), [b.split("/", 1)[-1] for b in reversed(boards)], fontsize=8)
        ax.set_ylim(-0.6, len(boards) - 0.4)
        ax.set_xlabel("normalised score (dimensionless), IQM over training seeds x test episodes", fontsize=9)
        ax.set_title("benchmark summary: normalised score per env; bars: 95 % stratified bootstrap CI",
                     fontsize=10)
        _legend(ax, kinds, [zero, one], what="score IQM")
        ax.grid(True, axis="x", alpha=0.3)
        fig.tight_layout()
        fig.savefig(path, dpi=120)
    finally:
        plt.close(fig)
    return Path(path)


def write_plots(table: dict[str, dict[str, Any]], directory: str | Path) -> list[Path]:
    """Every figure of ``table`` into ``directory`` (``plot_files`` lists them); returns the paths."""
    out = []
    for board, data in table.items():
        out.append(plot_reward(board, data, plot_path(directory, board)))
        out.append(plot_tradeoff(board, data, tradeoff_path(directory, board)))
    if _has_score(table):
        out.append(plot_summary(table, Path(directory) / "summary.png"))
    return out
