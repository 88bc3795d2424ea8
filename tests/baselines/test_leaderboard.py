import json
import math

import numpy as np
import pytest

from baselines.leaderboard import aggregate, board_name, format_table, leaderboard, load_rows, plot_path

A, B = "fo_envs/ScaraTracking-v0", "fo_envs/Other-v0"
B1, B2 = f"{B} [a=1]", f"{B} [a=2]"  # one board per condition


def row(env_id, policy, reward, ise, ice, e_max, effort_max, kind="classical", env_kwargs=None):
    return {"env_id": env_id, "policy": policy, "policy_kind": kind, "reward": reward, "ise": ise,
            "ice": ice, "e_max": e_max, "effort_max": effort_max, "diverged": False,
            "env_kwargs": env_kwargs or {"controller": policy}}


ROWS = [
    row(A, "kd", -5.0, 1e-7, 4e4, 8e-4, 200.0),
    row(A, "kd", -7.0, 3e-7, 6e4, 1.2e-3, 220.0),
    row(A, "kdhd", -4.0, 2e-7, 5e4, 9e-4, 240.0),
    row(A, "kdhd", -4.0, 2e-7, 5e4, None, 240.0),  # a null metric is left out of its mean
    row(A, "kdhd", -4.0, 2e-7, 5e4, 9e-4, 240.0),
    row(A, "runs/m.zip", -3.0, 1e-7, 7e4, 7e-4, 250.0, kind="agent"),
    row(B, "zero", -10.0, 1.0, 2.0, 3e-3, 4.0, kind="other", env_kwargs={"a": 1}),
    row(B, "zero", -20.0, 1.0, 2.0, 3e-3, 4.0, kind="other", env_kwargs={"a": 2}),
    row(B, "zero", -30.0, 1.0, 2.0, 3e-3, 4.0, kind="other", env_kwargs={"a": 2, "action_mode": "direct"}),
]


@pytest.fixture
def results(tmp_path):
    (tmp_path / "sub").mkdir()
    with open(tmp_path / "a.jsonl", "w") as f:
        for r in ROWS[:4]:
            f.write(json.dumps(r) + "\n")
        f.write("\n")
    with open(tmp_path / "sub" / "b.jsonl", "w") as f:
        for r in ROWS[4:]:
            f.write(json.dumps(r) + "\n")
    return tmp_path


def test_aggregate_mean_std_and_order():
    table = aggregate(ROWS)
    assert list(table) == [B1, B2, A]  # boards sorted by name
    a = table[A]
    assert [e["policy"] for e in a] == ["runs/m.zip", "kdhd", "kd"]  # best mean reward first
    kd = a[2]
    assert kd["episodes"] == 2
    assert kd["reward_mean"] == pytest.approx(-6.0) and kd["reward_std"] == pytest.approx(1.0)  # ddof=0
    assert kd["ise_mean"] == pytest.approx(2e-7) and kd["ice_std"] == pytest.approx(np.std([4e4, 6e4]))
    assert kd["e_max_mean"] == pytest.approx(1e-3) and kd["effort_max_mean"] == pytest.approx(210.0)
    kdhd = a[1]
    assert kdhd["episodes"] == 3 and kdhd["reward_std"] == 0.0
    assert kdhd["e_max_mean"] == pytest.approx(9e-4)  # mean over the two non-null values
    assert a[0]["policy_kind"] == "agent" and not a[0]["mixed_env_kwargs"]
    (zero1,) = table[B1]
    assert zero1["reward_mean"] == pytest.approx(-10.0) and not zero1["mixed_env_kwargs"]
    (zero2,) = table[B2]  # same conditions, different action modes: pooled and flagged
    assert zero2["reward_mean"] == pytest.approx(-25.0) and zero2["mixed_env_kwargs"]


def test_board_name_ignores_policy_kwargs():
    assert board_name(row(A, "kd", 0, 0, 0, 0, 0)) == A
    kwargs = {"controller": "kdhd", "case": "contact", "action_mode": "residual"}
    assert board_name(row(A, "m", 0, 0, 0, 0, 0, env_kwargs=kwargs)) == f"{A} [case=contact]"


def test_load_rows_recursive_and_tolerant(results):
    (results / "bad.jsonl").write_text('{"env_id": "x"\n')
    with pytest.warns(UserWarning, match="malformed"):
        rows = load_rows(results)
    assert len(rows) == len(ROWS)
    with pytest.raises(ValueError, match="does not exist"):
        load_rows(results / "missing")


def test_leaderboard_prints_returns_and_plots(results, capsys):
    table = leaderboard(results, plot=True)
    assert table == aggregate(ROWS)
    out = capsys.readouterr().out
    assert A in out and B1 in out and "kdhd" in out and "-6 ± 1" in out
    assert plot_path(results, A).name == "leaderboard_ScaraTracking-v0.png"
    assert plot_path(results, B1).name == "leaderboard_Other-v0__a_1.png"
    for board in (A, B1, B2):
        assert plot_path(results, board).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_table_in_si_and_marks_pooled_kwargs():
    table = aggregate(ROWS)
    text = format_table(A, table[A])
    kd_line = next(line for line in text.splitlines() if line.startswith("kd "))
    assert " 0.001 " in f"{kd_line} " and "2e-07" in kd_line  # e_max 1e-3 (SI), ISE 2e-7
    assert "*" in format_table(B2, table[B2])
    assert math.isnan(aggregate([row(A, "x", -1.0, None, None, None, None)])[A][0]["ise_mean"])
