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


def test_board_name_leaves_out_conditions_equal_to_the_defaults():
    cdpr = "fo_envs/CableFailureRecovery-v0"
    paper = {"break_time_range": None, "start_range": 0.0, "duration": 4.0, "controller": "nmpc"}
    assert board_name(row(cdpr, "m", 0, 0, 0, 0, 0, env_kwargs=paper)) == cdpr
    other = {**paper, "duration": 2.5, "break_time_range": [0.05, 0.5]}
    assert board_name(row(cdpr, "m", 0, 0, 0, 0, 0, env_kwargs=other)) == (
        f"{cdpr} [break_time_range=[0.05, 0.5], duration=2.5]")


GOOD = json.dumps(ROWS[0])


@pytest.mark.parametrize("bad, problem", [
    (json.dumps({**ROWS[0], "reward": "-5.0"}).encode(), "reward must be a number"),
    (json.dumps({**ROWS[0], "reward": True}).encode(), "reward must be a number"),
    (json.dumps({**ROWS[0], "env_id": None}).encode(), "env_id must be a string"),
    (json.dumps({**ROWS[0], "policy": 3}).encode(), "policy must be a string"),
    (json.dumps({**ROWS[0], "ise": [1.0]}).encode(), "ise must be a number"),
    (json.dumps({**ROWS[0], "ice": "big"}).encode(), "ice must be a number"),
    (json.dumps({**ROWS[0], "seed": "0"}).encode(), "seed must be an integer"),
    (json.dumps({**ROWS[0], "env_kwargs": ["a"]}).encode(), "env_kwargs must be an object"),
    (GOOD.encode()[:-1] + b', "note": "\xff"}', "not UTF-8 (byte 0xff"),
    (b"[1, 2]", "a JSON list"),
    (b'{"env_id": "x"', "malformed JSON"),
])
def test_a_badly_typed_line_is_skipped_with_file_and_line(tmp_path, capsys, bad, problem):
    path = tmp_path / "r.jsonl"
    path.write_bytes(b"\n".join([GOOD.encode(), bad, json.dumps(ROWS[2]).encode()]) + b"\n")
    with pytest.warns(UserWarning, match="skipping") as record:
        table = leaderboard(tmp_path)
    (w,) = record
    assert str(w.message).startswith(f"{path}:2: ") and problem in str(w.message)
    assert sorted(e["policy"] for e in table[A]) == ["kd", "kdhd"]  # the rest of the board
    assert "kdhd" in capsys.readouterr().out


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
