"""``fo-envs bench --all``: every registered env measured in one run, one JSON object per env and line,
and a table. The output's shape is tested on a few steps; speed never is."""

import json
import os

import pytest

from fo_envs import bench
from fo_envs.cli import main
from fo_envs.registry import ENVS

KEYS = {"env", "env_steps_per_s", "physics_only_steps_per_s", "ratio", "substeps"}
TWO = ["fo_envs/InertialAxis-v0", "fo_envs/CableAnkleRehab-v0"]


def _check_row(row, env_id):
    assert set(row) == KEYS and row["env"] == env_id
    assert row["env_steps_per_s"] > 0 and row["physics_only_steps_per_s"] > 0
    assert row["ratio"] == pytest.approx(row["env_steps_per_s"] / row["physics_only_steps_per_s"])
    assert isinstance(row["substeps"], int) and row["substeps"] >= 1


def test_run_all_rows_and_table(capsys):
    rows = bench.run_all(steps=3, env_ids=TWO)
    captured = capsys.readouterr()
    assert [r["env"] for r in rows] == TWO
    for row, env_id in zip(rows, TWO, strict=True):
        _check_row(row, env_id)
    table = captured.out.strip().splitlines()
    assert "| env | env steps/s | bare physics steps/s | ratio | substeps |" in table
    body = [line for line in table if line.startswith("| fo_envs/")]
    assert [line.split(" | ")[0][2:] for line in body] == TWO
    assert "[1/2] fo_envs/InertialAxis-v0" in captured.err and "[2/2]" in captured.err  # progress


def test_run_all_json_is_one_object_per_env_and_line(capsys):
    rows = bench.run_all(steps=3, as_json=True, env_ids=TWO)
    captured = capsys.readouterr()
    lines = captured.out.strip().splitlines()
    assert [json.loads(line) for line in lines] == rows  # stdout: JSON lines only
    assert "| fo_envs/CableAnkleRehab-v0 |" in captured.err  # the table goes to stderr


def test_cli_bench_all_measures_every_registered_env(capsys):
    assert main(["bench", "--all", "--steps", "2", "--json"]) == 0
    rows = [json.loads(line) for line in capsys.readouterr().out.strip().splitlines()]
    assert [r["env"] for r in rows] == list(ENVS)
    for row in rows:
        _check_row(row, row["env"])


@pytest.mark.parametrize(("kwargs", "error", "match"), [
    (dict(steps=0), ValueError, r"steps must be >= 1, got 0"),
    (dict(steps=2, env_ids=["fo_envs/Nope-v0"]), ValueError,
     r"unknown env id\(s\) \['fo_envs/Nope-v0'\]; valid: fo_envs/"),
])
def test_run_all_refuses_bad_input(kwargs, error, match):
    with pytest.raises(error, match=match):
        bench.run_all(**kwargs)


def test_cli_refuses_an_env_id_with_all(capsys):
    with pytest.raises(SystemExit) as e:
        main(["bench", "fo_envs/InertialAxis-v0", "--all"])
    assert e.value.code == 2
    assert "give an ENV_ID or --all, not both" in capsys.readouterr().err


VECTOR_KEYS = {"env", "num_envs", "rounds", "batched", "workers", "threads", "env_steps_per_s",
               "vector_env_steps_per_s",
               "speedup", "other_workers", "other_threads", "other_env_steps_per_s", "speedup_other"}


def test_run_vector_rows_json_and_table(capsys):
    rows = bench.run_vector(3, steps=6, as_json=True, env_ids=TWO, rounds=2)
    captured = capsys.readouterr()
    assert [json.loads(line) for line in captured.out.strip().splitlines()] == rows
    for row, env_id in zip(rows, TWO, strict=True):
        assert set(row) == VECTOR_KEYS and row["env"] == env_id and row["num_envs"] == 3
        assert row["rounds"] == 2
        # the median of 2 rounds' ratios lies between them, the rates' medians too: both positive
        assert row["speedup"] > 0 and row["speedup_other"] > 0
        # the other layout: one process if the default has workers, else a process per core
        assert (row["workers"] == 1) != (row["other_workers"] == 1) or os.cpu_count() == 1
    assert "| fo_envs/CableAnkleRehab-v0 | 3 |" in captured.err


def test_one_round_speedup_is_the_ratio_of_its_rates():
    row = bench.measure_vector("fo_envs/InertialAxis-v0", 2, 5, rounds=1)
    assert row["speedup"] == pytest.approx(row["vector_env_steps_per_s"] / row["env_steps_per_s"])
    assert row["speedup_other"] == pytest.approx(row["other_env_steps_per_s"] / row["env_steps_per_s"])
    cores = min(os.cpu_count(), 2)  # the other layout: one process, or a process per core
    assert (row["workers"], row["other_workers"]) in ((1, cores), (cores, 1))


def test_cli_bench_vector(capsys):
    assert main(["bench", "fo_envs/InertialAxis-v0", "--vector", "2", "--steps", "4"]) == 0
    assert "| fo_envs/InertialAxis-v0 | 2 |" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["bench", "--vector", "0"])
    with pytest.raises(ValueError, match="num_envs must be an integer >= 1"):
        bench.measure_vector("fo_envs/InertialAxis-v0", 0, 4)
    with pytest.raises(ValueError, match="rounds must be an integer >= 1"):
        bench.measure_vector("fo_envs/InertialAxis-v0", 2, 4, rounds=0)
    with pytest.raises(SystemExit):
        main(["bench", "--vector", "2", "--rounds", "0"])
