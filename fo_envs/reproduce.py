"""`fo-envs reproduce SCENARIO`: each paper's case with the paper's numbers beside ours.

Results go to stdout (``--json``: one JSON document, nothing else); progress goes to stderr:
what is running, the scenarios' tqdm bars, the time taken, and MuJoCo's own warnings, which
MuJoCo would print to stdout. Those are caught here and reported in words on stderr: a
warning means a case diverged (the env ends that episode with ``diverged``), and the
scenario says which case it was (e.g. the unstable corner of the SCARA gain grid).
"""

from __future__ import annotations

import importlib
import json
import sys
import time
from pathlib import Path

import mujoco

from fo_envs.core.validation import check_choice

#: scenario name -> module with ``run(as_json, out_dir, quick) -> dict``
SCENARIOS = {
    "scara": "fo_envs.envs.scara.reproduce",
    "inertial_axis": "fo_envs.envs.inertial_axis.reproduce",
    "puu": "fo_envs.envs.puu.reproduce",
    "hybrid": "fo_envs.envs.hybrid_2r.reproduce",
    "rrpr": "fo_envs.envs.rrpr.reproduce",
    "cdpr": "fo_envs.envs.cdpr.reproduce",
    "vacuum": "fo_envs.envs.vacuum.reproduce",
    "ankle": "fo_envs.envs.ankle.reproduce",
}


def note(message: str) -> None:
    """A progress line on stderr (stdout holds the results only)."""
    print(message, file=sys.stderr, flush=True)


def run(scenario: str, as_json: bool = False, out_dir: str | Path = "runs/reproduce",
        quick: bool = False) -> dict:
    check_choice("scenario", scenario, tuple(SCENARIOS))
    note(f"reproduce {scenario}: running the paper's case{' (quick)' if quick else ''}; progress on stderr")
    caught: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(caught.append)  # MuJoCo prints to stdout otherwise
    t0 = time.perf_counter()
    try:
        module = importlib.import_module(SCENARIOS[scenario])
        result = module.run(as_json=as_json, out_dir=out_dir, quick=quick)
    finally:
        mujoco.set_mju_user_warning(previous)
    if caught:
        note(f"reproduce {scenario}: MuJoCo warned {len(caught)} time(s) that a simulation became "
             f"unstable (first: {caught[0].strip()!r}); each such episode ended as diverged and "
             "its case is reported as such above, not as a result")
    note(f"reproduce {scenario}: done in {time.perf_counter() - t0:.1f} s")
    if as_json:
        print(json.dumps(result, allow_nan=True))
    return result
