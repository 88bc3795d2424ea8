"""fo_envs.core.parallel: the one trial runner (reproductions' grids, fo-envs sweep, run_plan)."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import mujoco
import pytest

from fo_envs.core.parallel import default_jobs, run_trials

XML = """<mujoco><worldbody><body><joint name="x" type="slide"/><geom size="0.1"/></body></worldbody>
<actuator><motor joint="x"/></actuator></mujoco>"""


def _trial(x: int) -> tuple[int, int]:
    """x squared and the jobs a pool would get here; an odd x makes MuJoCo warn (a bad control),
    as an unstable gain point does."""
    if x % 2:
        m = mujoco.MjModel.from_xml_string(XML)
        d = mujoco.MjData(m)
        d.ctrl[:] = 1e11
        mujoco.mj_step(m, d)
    return x * x, default_jobs()


def _fails_at_two(x: int) -> int:
    if x == 2:
        raise ValueError(f"trial {x} is bad")
    return x


def test_results_in_trial_order_warnings_forwarded_and_no_nested_pools(capfd):
    trials = [3, 0, 1, 2, 5]
    caught: list[str] = []
    ended: list[int] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(caught.append)
    try:
        here = run_trials(_trial, trials, jobs=1, progress=False)
        n_here = len(caught)
        pooled = run_trials(_trial, trials, jobs=2, desc="toy grid",
                            on_result=lambda i, r: ended.append(i))
    finally:
        mujoco.set_mju_user_warning(previous)
    # the trials' order, whichever worker ends first; the same values as in this process
    assert [r[0] for r in pooled] == [r[0] for r in here] == [9, 0, 1, 4, 25]
    assert sorted(ended) == [0, 1, 2, 3, 4]
    # the three odd trials warned in the workers; their warnings reached this process's handler
    assert n_here == 3 and len(caught) == 6 and all("CTRL" in w for w in caught[3:])
    # inside a worker a pool gets one job (no nested pools); here, the cores
    assert {r[1] for r in pooled} == {1} and default_jobs() == (os.cpu_count() or 1)
    out, err = capfd.readouterr()
    assert out == ""  # results only on stdout: neither MuJoCo's warnings nor the bar
    assert "toy grid" in err and "5/5" in err


def test_warnings_without_a_handler_go_to_stderr(capfd):
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(None)
    try:
        assert run_trials(_trial, [1, 3], jobs=2, progress=False) == [(1, 1), (9, 1)]
    finally:
        mujoco.set_mju_user_warning(previous)
    out, err = capfd.readouterr()
    assert out == "" and err.count("MuJoCo warning (in a worker process)") == 2


def test_a_failing_trial_raises_here():
    with pytest.raises(ValueError, match="trial 2 is bad"):
        run_trials(_fails_at_two, range(4), jobs=2, progress=False)
    with pytest.raises(ValueError, match="trial 2 is bad"):
        run_trials(_fails_at_two, range(4), jobs=1, progress=False)


@pytest.mark.parametrize("jobs", [0, -1, 1.5, True, "2"])
def test_bad_jobs_are_refused(jobs):
    with pytest.raises(ValueError, match=re.escape(f"jobs must be an integer >= 1, got {jobs!r}")):
        run_trials(_fails_at_two, [0], jobs=jobs)


def test_a_script_without_a_main_guard_gets_a_clear_error(tmp_path):
    """Workers start by forkserver/spawn and import the main module again: a script that runs trials
    at its top level makes them die; the error says why and what to do."""
    script = tmp_path / "grid.py"
    script.write_text("from fo_envs.core.parallel import check_jobs, run_trials\n"
                      "print(run_trials(check_jobs, [1, 2, 3], jobs=2, progress=False))\n")
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=600)
    assert done.returncode != 0
    assert "RuntimeError: a worker process died" in done.stderr
    assert "if __name__ == '__main__':" in done.stderr and "jobs=1" in done.stderr
