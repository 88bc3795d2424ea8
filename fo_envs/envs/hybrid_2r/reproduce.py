"""Reproduction of Fonseca Ferreira & Tenreiro Machado (ICAR 2003): Tables I and II.

Every number comes from running ``HybridForce2REnv`` with zero residual (the classical
controller): a rectangular pulse of 0.1 m on the position reference (Table I) or of
0.1 N on the force reference (Table II), for the ideal, backlash and flexible joints,
under the FO and the PD/PI ("PID" in the tables) hybrid controllers.

The pulse length is not in the paper; Table I's longest settling time is 3.0 s, so the
pulse lasts ``PULSE_LENGTH`` = 4 s (1 s with ``quick``, enough for the ideal and
backlash joints only). The frequency responses of Figures 6-10 are not reproduced yet.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fo_envs.core.metrics import percent_change
from fo_envs.envs.hybrid_2r.env import SETTLING_FRACTION, HybridForce2REnv

PULSE_START = 0.1  # s
PULSE_LENGTH = 4.0  # s
QUICK_PULSE_LENGTH = 1.0  # s

#: Tables I (position pulse) and II (force pulse): PO (%), e_ss, T_p (s), T_s (s).
#: The tables' "PID" is the PD/PI pair of Section 4.
PAPER = {
    "position": {
        ("ideal", "pdpi"): (23.48, 99e-3, 0.122, 0.013),
        ("ideal", "fo"): (18.98, 79e-3, 0.033, 0.018),
        ("backlash", "pdpi"): (0.37, 2.1e-3, 0.383, 0.080),
        ("backlash", "fo"): (0.36, 1.4e-4, 0.302, 0.118),
        ("flexible", "pdpi"): (2.28, 3.9e-3, 0.403, 1.502),
        ("flexible", "fo"): (1.80, 1.4e-3, 0.302, 3.004),
    },
    "force": {
        ("ideal", "pdpi"): (22.04, 1.3e-3, 0.083, 0.091),
        ("ideal", "fo"): (29.54, 1.3e-3, 0.089, 0.093),
        ("backlash", "pdpi"): (5.98, 9.9e-2, 0.402, 0.405),
        ("backlash", "fo"): (0.86, 9.9e-2, 0.079, 0.043),
        ("flexible", "pdpi"): (3.28, 9.9e-2, 0.602, 0.602),
        ("flexible", "fo"): (1.82, 9.9e-2, 0.450, 0.450),
    },
}
QUANTITIES = ("po_pct", "e_ss", "t_peak", "settling_time")
_LABEL = {"pdpi": "PID", "fo": "FO"}


def run_case(joint_model: str, controller: str, pulse: str, pulse_length: float = PULSE_LENGTH,
             **env_kwargs) -> dict:
    """One pulse experiment with zero residual; returns the episode's metrics (SI)."""
    env = HybridForce2REnv(controller=controller, joint_model=joint_model, pulse=pulse,
                           pulse_start=PULSE_START, pulse_length=pulse_length,
                           duration=PULSE_START + pulse_length + 0.5, **env_kwargs)
    return env.classical_episode()


def tables(quick: bool = False, **env_kwargs) -> tuple[list[dict], list[dict]]:
    """Tables I-II beside ours (rows), and what the paper does not report (extra)."""
    length = QUICK_PULSE_LENGTH if quick else PULSE_LENGTH
    rows, extra = [], []
    for pulse, table in (("position", "I"), ("force", "II")):
        loop, unit = ("y", "m") if pulse == "position" else ("f", "N")
        for (jm, ctrl), paper in PAPER[pulse].items():
            m = run_case(jm, ctrl, pulse, length, **env_kwargs)
            case = f"{jm} {_LABEL[ctrl]}"
            for q, p in zip(QUANTITIES, paper, strict=True):
                ours = float("nan") if m["diverged"] else m[f"{loop}_{q}"]
                rows.append(dict(
                    table=table, case=case, quantity=f"{pulse} {q}",
                    unit={"po_pct": "%", "e_ss": unit}.get(q, "s"), paper=p, ours=ours,
                    diff_pct=percent_change(ours, p), diverged=m["diverged"]))
            other = "f" if loop == "y" else "y"
            extra.append(dict(
                table=table, case=case, contact_loss_time=m["contact_loss_time"],
                force_max=m["force_max"], coupling_max=m[f"{other}_dev_max"], ice=m["ice"],
                effort_max=m["effort_max"], diverged=m["diverged"]))
    return rows, extra


def _print(rows, extra, length):
    print(f"Tables I-II, paper beside ours (pulse of 0.1 m / 0.1 N for {length:g} s; settling band "
          f"{100 * SETTLING_FRACTION:g} % of the pulse around the final value; zero residual)")
    print(f"{'table':5s} {'case':14s} {'quantity':24s} {'unit':4s} {'paper':>10s} {'ours':>10s} "
          f"{'diff %':>9s}")
    for r in rows:
        print(f"{r['table']:5s} {r['case']:14s} {r['quantity']:24s} {r['unit']:4s} "
              f"{r['paper']:10.4g} {r['ours']:10.4g} {r['diff_pct']:9.1f}"
              + ("  (diverged)" if r["diverged"] else ""))
    print("\nNot in the paper: contact lost (s), peak force (N), largest deviation of the other loop "
          "(N or m), ICE (N^2 m^2 s), peak torque (N m)")
    for e in extra:
        print(f"{e['table']:5s} {e['case']:14s} contact lost {e['contact_loss_time']:6.3f}  F_max "
              f"{e['force_max']:7.3f}  coupling {e['coupling_max']:9.3g}  ICE {e['ice']:10.4g}  "
              f"tau_max {e['effort_max']:9.4g}")


def run(as_json: bool = False, out_dir: str | Path = "runs/reproduce", quick: bool = False,
        **env_kwargs) -> dict:
    """Tables I-II beside the paper's (``out_dir`` is unused until Figures 6-10 are done)."""
    rows, extra = tables(quick=quick, **env_kwargs)
    length = QUICK_PULSE_LENGTH if quick else PULSE_LENGTH
    result = {"scenario": "hybrid", "rows": rows, "extra": extra,
              "pulse_length": length, "settling_band_fraction": SETTLING_FRACTION}
    if not as_json:
        _print(rows, extra, length)
        agree = [r for r in rows if np.isfinite(r["diff_pct"]) and abs(r["diff_pct"]) <= 25]
        print(f"\n{len(agree)} of {len(rows)} entries within 25 % of the paper's.")
    return result
