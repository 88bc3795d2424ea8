"""The published benchmark boards (``results/benchmark``) are exactly what ``scripts/main.sh`` writes
(``OUT_BENCH=results/benchmark``: ``baselines.runner.benchmark_plan`` over every env's classical
controllers and every published benchmark agent in results/agents/<env name>/<algo>/seed<k>/, on the
20 test seeds), with the versions pinned in constraints.txt; and one row per published policy
re-evaluates to its numbers (tolerances and their reasons: test_published's docstring)."""

import math
from collections import Counter
from pathlib import Path

import pytest

from baselines.leaderboard import aggregate, episode_seed, load_rows, row_metrics
from baselines.plots import plot_files
from baselines.runner import benchmark_plan, evaluate, file_sha256, planned_keys, row_key
from fo_envs.core.seeds import TEST_EPISODES, assert_role

ROOT = Path(__file__).resolve().parents[2]
BOARDS = ROOT / "results" / "benchmark"
RTOL, ATOL = 1e-9, 1e-12


@pytest.fixture(autouse=True)
def _at_root(monkeypatch):
    monkeypatch.chdir(ROOT)  # the rows name their models relative to the repository


def test_the_benchmark_boards_are_exactly_what_main_sh_writes():
    rows = load_rows(BOARDS)
    have = Counter(row_key(r) for r in rows)
    want = Counter(planned_keys(benchmark_plan("results/agents")))
    assert max(have.values()) == 1, "a measurement is published twice"
    missing, extra = want - have, have - want
    assert not missing and not extra, (
        f"results/benchmark differs from what scripts/main.sh writes: {len(missing)} rows missing, "
        f"{len(extra)} rows main.sh does not make (e.g. {next(iter(extra or missing))}); "
        "rebuild with: OUT_BENCH=results/benchmark bash scripts/main.sh")
    assert {p.name for p in BOARDS.glob("*.png")} == {p.name for p in plot_files(aggregate(rows), BOARDS)}
    assert [p.name for p in BOARDS.iterdir() if p.suffix != ".png"] == ["results.jsonl"]


def test_every_benchmark_board_has_the_20_test_episodes_and_a_score():
    table = aggregate(load_rows(BOARDS))
    assert table
    for board, data in table.items():
        assert data["n_episodes"] == TEST_EPISODES and not data["notes"], (board, data["notes"])
        for e in data["entries"]:
            assert e["n_episodes"] == TEST_EPISODES and e["score_iqm"] is not None, (board, e["policy"])
            if e["policy"] == data["best_classical"]:
                assert e["score_iqm"] == 0.0 and e["p_improve"] == 0.5
    for row in load_rows(BOARDS):
        assert row["task"] == "benchmark" and row["split"] == "test"
        assert_role(row["eval_seed"], "test")
        if row["policy_kind"] == "agent":
            assert row["policy_sha256"] == file_sha256(ROOT / row["policy"]), row["policy"]


def _first_rows():
    if not (BOARDS / "results.jsonl").is_file():
        return []
    first = {}
    for row in sorted(load_rows(BOARDS), key=episode_seed):
        first.setdefault((row["env_id"], row["policy"]), row)
    return list(first.values())


@pytest.mark.slow
@pytest.mark.parametrize("row", _first_rows(), ids=lambda r: f"{r['env_id']}:{Path(r['policy']).name}")
def test_a_benchmark_row_re_evaluates_to_its_numbers(row):
    (new,) = evaluate(row["env_id"], row["policy"], episodes=1, split="test", env_kwargs=row["env_kwargs"],
                      progress=False)
    assert new["eval_seed"] == row["eval_seed"] and new["conditions"] == row["conditions"]
    assert (new["length"], new["diverged"], new["cost"]) == (row["length"], row["diverged"], row["cost"])
    pairs = [("reward", new["reward"], row["reward"])]
    pairs += [(f"reward_terms.{k}", new["reward_terms"].get(k), v) for k, v in row["reward_terms"].items()]
    pairs += [(k, row_metrics(new).get(k), v) for k, v in row_metrics(row).items()
              if isinstance(v, (int, float)) and not k.endswith("_us")]  # not the solvers' wall-clock times
    bad = [f"{k}: re-evaluated {a!r}, published {b!r}" for k, a, b in pairs
           if not (a is not None and (a == b or math.isclose(a, b, rel_tol=RTOL, abs_tol=ATOL)))]
    assert not bad, f"{row['env_id']} {row['policy']}: " + "; ".join(bad[:6])
