"""The published boards (``results/leaderboard``) are exactly what ``scripts/main.sh`` writes, with
the pinned stack of ``constraints.txt``, and every published row re-evaluates to its number.

Tolerance of the re-evaluation: relative 1e-9 (absolute 1e-12 near zero) on the return and on
every metric (but wall-clock solve times), lengths and divergence exact. With the versions of
``constraints.txt`` an episode is
the same sequence of floating-point operations, so on the CPU the rows were made on it agrees to
the last bit; 1e-9 leaves room only for the CPU itself: MuJoCo, numpy's BLAS and torch choose
SIMD kernels at run time (AVX2, AVX-512, NEON) whose sums round differently, and contact or
cable-slack episodes can amplify a last-bit difference. A failure with the pinned versions on
another CPU is that; a failure with other versions means: install with ``-c constraints.txt``.
"""

import json
import math
import os
from collections import Counter
from importlib import metadata
from pathlib import Path

import pytest

from baselines.leaderboard import aggregate, board_name, episode_seed, load_rows, row_metrics
from baselines.plots import plot_files
from baselines.runner import evaluate, file_sha256, planned_keys, published_plan, row_key

ROOT = Path(__file__).resolve().parents[2]
BOARDS = ROOT / "results" / "leaderboard"
RTOL, ATOL = 1e-9, 1e-12


def _pins() -> dict[str, str]:
    pins = {}
    for line in (ROOT / "constraints.txt").read_text().splitlines():
        name, sep, version = line.split("#")[0].strip().partition("==")
        if sep:
            pins[name.lower().replace("_", "-")] = version
    return pins


def _installed(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def _same_version(a: str | None, b: str | None) -> bool:
    return a is not None and b is not None and a.split("+")[0] == b.split("+")[0]


def _stack_note() -> str:
    """Installed vs pinned versions, for a failure message."""
    pins = _pins()
    off = [f"{n} {_installed(n)} (pinned {v})" for n, v in pins.items()
           if not _same_version(_installed(n), v)]
    if not off:
        return "installed versions match constraints.txt (a different CPU? see this module's docstring)"
    return ("installed versions differ from constraints.txt: " + ", ".join(off)
            + "; install with: pip install -c constraints.txt -e '.[train]'")


@pytest.fixture(autouse=True)
def _at_root(monkeypatch):
    monkeypatch.chdir(ROOT)  # the published rows name their models relative to the repository


def _rows():
    return load_rows(BOARDS)


def test_the_boards_are_exactly_what_main_sh_writes():
    rows = _rows()
    have = Counter(row_key(r) for r in rows)
    want = Counter(planned_keys(published_plan("results/agents")))  # paths as main.sh names them
    assert max(have.values()) == 1, "a measurement is published twice"
    missing, extra = want - have, have - want
    assert not missing and not extra, (
        f"results/leaderboard differs from what scripts/main.sh writes: {len(missing)} rows missing, "
        f"{len(extra)} rows main.sh does not make (e.g. {next(iter(extra or missing))}); "
        "rebuild with: OUT=results/leaderboard bash scripts/main.sh")
    pngs = {p.name for p in BOARDS.glob("*.png")}
    assert pngs == {p.name for p in plot_files(aggregate(rows), BOARDS)}
    assert [p.name for p in BOARDS.iterdir() if p.suffix not in (".png",)] == ["results.jsonl"]


def test_the_published_rows_were_made_with_the_pinned_versions():
    pins = _pins()
    for row in _rows():
        for name, version in row["versions"].items():
            if name in pins:
                assert _same_version(version, pins[name]), (
                    f"{row['env_id']} {row['policy']} seed {episode_seed(row)}: made with {name} {version}, "
                    f"constraints.txt pins {pins[name]}")


def test_the_published_models_are_the_evaluated_ones():
    for row in _rows():
        if row["policy_kind"] == "agent":
            assert row.get("policy_sha256") == file_sha256(ROOT / row["policy"]), row["policy"]


def _first_rows():
    """One row per published (board, policy): the one with the lowest seed."""
    if not (BOARDS / "results.jsonl").is_file():
        return []
    first = {}
    for row in sorted(load_rows(BOARDS), key=episode_seed):
        first.setdefault((board_name(row), row["policy"]), row)
    return list(first.values())


@pytest.mark.slow
@pytest.mark.parametrize("row", _first_rows(),
                         ids=lambda r: f"{board_name(r)}:{os.path.basename(r['policy'])}:{episode_seed(r)}")
def test_a_published_row_re_evaluates_to_its_number(row):
    (new,) = evaluate(row["env_id"], row["policy"], episodes=1, seed=episode_seed(row),
                      env_kwargs=row["env_kwargs"], progress=False)
    assert (new["length"], new["diverged"]) == (row["length"], row["diverged"])
    # every metric but the solver's wall-clock times (``*_us``), which measure the machine, not the episode;
    # metrics the row's schema had (the published rows may predate the cost metrics)
    old, now = row_metrics(row), {**row_metrics(new), "reward": new["reward"]}
    numbers = [k for k, v in old.items() if isinstance(v, (int, float)) and not k.endswith("_us")]
    assert "reward" not in numbers and len(numbers) >= 5
    bad = []
    for k in ["reward", *numbers]:
        a, b = now.get(k), row[k] if k == "reward" else old[k]
        if not (a is not None and (a == b or math.isclose(a, b, rel_tol=RTOL, abs_tol=ATOL))):
            bad.append(f"{k}: re-evaluated {a!r}, published {b!r}")
    where = f"{row['env_id']} {row['policy']} seed {episode_seed(row)} ({json.dumps(row['env_kwargs'])})"
    assert not bad, (f"{where} moved beyond rel {RTOL}: " + "; ".join(bad[:6]) + f". {_stack_note()}")
