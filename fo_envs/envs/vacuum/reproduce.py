"""Reproduction of Maggi, Mantriota & Reina (2022): Cases I-III and Section 5.

Every number is the MVF of the SOCP of Section 3.3 (``MVFProblem``, Clarabel through its
own API, structure built once per grasp), sampled every ``DT`` and at both sides of every
jump of the acceleration law. ``ours`` uses eq. 10 as Newton-Euler (p = P - G);
``ours_literal_eq10`` uses the paper's r_{G,P} = G - P (the torque term's sign flipped);
docs/vacuum.md discusses which numbers support which. The solve time per instant is
measured against the same problem through CVXPY (compiled once, the right-hand side a
Parameter) in the same run.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from fo_envs.core.claims import EXACT, READ_TOL, TABLE_TOL, claim_row, claim_text, holds
from fo_envs.core.metrics import percent_change
from fo_envs.envs.vacuum.cases import (
    case_grasp,
    planar_profile,
    prism_grasps,
    trapezoid_wrap_grasp,
    warehouse_profile,
)
from fo_envs.envs.vacuum.geometry import PHALANX_LENGTH
from fo_envs.envs.vacuum.mvf import CvxpyMVFProblem, MVFProblem, equilibrium_rhs
from fo_envs.envs.vacuum.trajectory import PiecewiseAccelerationLaw, planar_loads, sample_times

DT = 0.002  # s, grid spacing (the jumps are added on top)
HOLD = 0.1  # s, the static holds before and after the 1 s rotations of Figures 6, 8, 10
THETA_F = np.pi / 2
PAPER_RANKING = "3 ~ 4 < 5 < 2 < 1"


def _law(duration: float, hold: float = 0.0) -> PiecewiseAccelerationLaw:
    return PiecewiseAccelerationLaw(0.0, THETA_F, duration, t_start=hold)


def _profile(case: str, mu: float, duration: float, hold: float = 0.0, torque_sign: float = 1.0,
             radius: float = 4 * PHALANX_LENGTH, dt: float | None = None):
    # "trapezoid_wrap": Case II as it fits the faces (the simulation's and the env's pose)
    grasp, r = trapezoid_wrap_grasp() if case == "trapezoid_wrap" else case_grasp(case, radius=radius)
    prob = MVFProblem(grasp, mu, torque_sign)
    law = _law(duration, hold)
    step = dt if dt is not None else min(DT, duration / 300)
    t_end = duration + 2 * hold if hold > 0 else duration
    return planar_profile(prob, law, r, t_end, step), law


def _row(case, quantity, unit, paper, ours, literal, tol=TABLE_TOL, note=""):
    """A value claim on ours (eq. 10 as Newton-Euler), with the literal reading's number beside.
    Section 4 quotes its MVFs to 3-4 significant digits (``TABLE_TOL``) unless said otherwise."""
    return claim_row(case, quantity, unit, paper, ours, "value", tol, note=note,
                     ours_literal_eq10=float(literal), diff_literal_pct=percent_change(float(literal), paper),
                     holds_literal_eq10=holds("value", paper, float(literal), tol))


def ranking_row(peaks: dict, paper_ranking: str = PAPER_RANKING) -> dict:
    """Section 5's ranking of the grasp locations by peak MVF as a claim: the share of the
    paper's strict pairwise orders ("a < b"; "~" is a tie, no order) that ours keeps."""
    levels = [[int(x) for x in level.split("~")] for level in paper_ranking.split("<")]
    pairs = [(a, b) for i, low in enumerate(levels) for high in levels[i + 1:] for a in low for b in high]
    kept = sum(peaks[a] < peaks[b] for a, b in pairs)
    ours = " < ".join(map(str, sorted(peaks, key=peaks.get)))
    return claim_row("Section 5 prism", "paper's pairwise orders of peak MVF kept", "%", 100.0,
                     100.0 * kept / len(pairs), "value", EXACT,
                     note=f"ranking ours {ours}, paper {paper_ranking} ({kept} of {len(pairs)} orders)")


def _both(fn):
    return fn(1.0), fn(-1.0)


def case_rows(quick: bool = False) -> tuple[list[dict], dict]:
    rows, curves = [], {}
    slow_dt = 0.05 if quick else 0.01
    # Case I (Figure 5, mu = 0.6): T = 0.6 s and 30 s; the hold at rest.
    fast = _both(lambda s: _profile("box", 0.6, 0.6, torque_sign=s)[0])
    rows.append(_row("I box", "peak MVF, T = 0.6 s", "N", 28.82, fast[0].peak, fast[1].peak))
    slow = _both(lambda s: _profile("box", 0.6, 30.0, torque_sign=s, dt=slow_dt)[0])
    rows.append(_row("I box", "peak MVF, T = 30 s", "N", 15.89, slow[0].peak, slow[1].peak))
    rows.append(_row("I box", "angle of that peak", "deg", 59.0,  # "59 deg": 2 digits off Figure 5
                     np.degrees(slow[0].theta[slow[0].peak_index]),
                     np.degrees(slow[1].theta[slow[1].peak_index]), READ_TOL))
    rows.append(_row("I box", "static hold at 90 deg", "N", 13.6, fast[0].fv[-1], fast[1].fv[-1]))
    # Case I, Figure 6: 1 s rotation with 0.1 s holds, mu = 0.2, 0.6, 1.
    for mu, paper in ((0.2, 42.8), (0.6, 18.5), (1.0, 14.8)):
        p = _both(lambda s, mu=mu: _profile("box", mu, 1.0, HOLD, torque_sign=s)[0])
        curves[("box", mu)] = p[0]
        rows.append(_row("I box", f"peak MVF, mu = {mu}, T = 1 s", "N", paper, p[0].peak, p[1].peak))
    # Case II (Figure 7, mu = 0.6): T = 0.6, 1.2, 30 s; the hold. Both poses: the one the
    # numbers support and the one that fits the trapezoid's faces (docs/vacuum.md).
    for pose, label in (("trapezoid", "II trapezoid"), ("trapezoid_wrap", "II wrap pose")):
        for duration, paper in ((0.6, 25.3), (1.2, 15.4), (30.0, 12.2)):
            p = _both(lambda s, d=duration, pose=pose: _profile(pose, 0.6, d, torque_sign=s,
                                                                dt=slow_dt if d > 10 else None)[0])
            rows.append(_row(label, f"peak MVF, T = {duration} s", "N", paper, p[0].peak, p[1].peak))
            if duration == 0.6:
                rows.append(_row(label, "static hold at 90 deg", "N", 4.0, p[0].fv[-1], p[1].fv[-1],
                                 READ_TOL, "paper: 'an MVF of 4 N'"))  # 1 digit, off Figure 7
        if pose == "trapezoid":
            for mu in (0.2, 0.6, 1.0):
                curves[("trapezoid", mu)] = _profile("trapezoid", mu, 1.0, HOLD)[0]
    # Case III (Figure 10, mu = 0.6): MVF at the end of the acceleration, 1 s + holds.
    for k, paper in ((6, 32.6), (4, 24.6), (3, 21.2)):
        def end_of_accel(s, k=k):
            prof, law = _profile("sphere", 0.6, 1.0, HOLD, torque_sign=s, radius=k * PHALANX_LENGTH)
            i = int(np.nonzero(np.isclose(prof.t, law.jump_times[1]))[0][0])  # left limit
            return prof, float(prof.fv[i])
        (p_ne, v_ne), (_, v_lit) = end_of_accel(1.0), end_of_accel(-1.0)
        curves[("sphere", k)] = p_ne
        rows.append(_row("III sphere", f"MVF at end of acceleration, R = {k}L", "N", paper, v_ne, v_lit))
    return rows, curves


def warehouse(quick: bool = False) -> dict:
    out = {}
    for loc, grasp in prism_grasps().items():
        t, fv = warehouse_profile(MVFProblem(grasp, 0.6), dt=0.02 if quick else 0.005)
        out[loc] = (t, fv)
    peaks = {loc: float(np.max(fv)) for loc, (_, fv) in out.items()}
    order = sorted(peaks, key=peaks.get)
    return {"peaks": peaks, "ranking": " < ".join(map(str, order)), "paper_ranking": PAPER_RANKING,
            "curves": out}


def solve_times(n: int = 300) -> dict:
    """Seconds per MVF solve along Case I (T = 0.6 s): Clarabel direct (data update only)
    vs CVXPY compiled once with a Parameter (same Clarabel underneath), same run."""
    grasp, r = case_grasp("box")
    law = _law(0.6)
    ts, sides = sample_times(0.6, 0.6 / n, law.jump_times)
    rhs = [equilibrium_rhs(grasp, *planar_loads(law, t, s, r)) for t, s in zip(ts, sides, strict=True)]
    t0 = time.perf_counter()
    direct = MVFProblem(grasp, 0.6)
    setup_direct = time.perf_counter() - t0
    t0 = time.perf_counter()
    cv = CvxpyMVFProblem(grasp, 0.6)
    setup_cvxpy = time.perf_counter() - t0
    t0 = time.perf_counter()
    fd = [direct.solve_rhs(b).fv for b in rhs]
    per_direct = (time.perf_counter() - t0) / len(rhs)
    t0 = time.perf_counter()
    fc = [cv.solve_rhs(b) for b in rhs]
    per_cvxpy = (time.perf_counter() - t0) / len(rhs)
    return {"n_solves": len(rhs), "clarabel_direct_s": per_direct, "cvxpy_param_s": per_cvxpy,
            "setup_direct_s": setup_direct, "setup_cvxpy_s": setup_cvxpy,
            "max_abs_diff_N": float(np.max(np.abs(np.array(fd) - np.array(fc))))}


def _plots(out: Path, curves: dict, wh: dict, quick: bool) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    # Figures 5 and 7: MVF vs angle for several T (mu = 0.6)
    for fig, case in ((5, "box"), (7, "trapezoid")):
        f, ax = plt.subplots(figsize=(7, 4))
        for duration in (0.6, 1.2, 3.0, 30.0):
            p, _ = _profile(case, 0.6, duration, dt=0.05 if duration > 10 else None)
            ax.plot(np.degrees(p.theta), p.fv, label=f"T = {duration} s")
        ax.set(xlabel="theta_z (deg)", ylabel="MVF (N)", title=f"Figure {fig}: {case}, mu = 0.6")
        ax.axhline(34, ls=":", c="k", lw=0.8, label="30 mm cup (34 N)")
        ax.legend()
        files.append(str(out / f"vacuum_fig{fig}_{case}_mvf_vs_angle.png"))
        f.savefig(files[-1], dpi=110, bbox_inches="tight")
        plt.close(f)
    # Figures 6, 8, 10: MVF vs time and theta(t)
    for fig, case, keys, lab in ((6, "box", (0.2, 0.6, 1.0), "mu"), (8, "trapezoid", (0.2, 0.6, 1.0), "mu"),
                                 (10, "sphere", (6, 4, 3), "R/L")):
        f, (a1, a2) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True, height_ratios=(2, 1))
        for k in keys:
            p = curves[(case, k)]
            a1.plot(p.t, p.fv, label=f"{lab} = {k}")
        a1.axhline(34, ls=":", c="k", lw=0.8)
        a1.axhline(56, ls="--", c="k", lw=0.8)
        a1.set(ylabel="MVF (N)", title=f"Figure {fig}: {case}, 1 s rotation, 0.1 s holds")
        a1.legend()
        p = curves[(case, keys[0])]
        a2.plot(p.t, np.degrees(p.theta))
        a2.set(xlabel="t (s)", ylabel="theta_z (deg)")
        files.append(str(out / f"vacuum_fig{fig}_{case}_mvf_vs_time.png"))
        f.savefig(files[-1], dpi=110, bbox_inches="tight")
        plt.close(f)
    f, ax = plt.subplots(figsize=(7, 4))
    for loc, (t, fv) in wh["curves"].items():
        ax.plot(t, fv, label=f"location {loc}")
    ax.set(xlabel="t (s)", ylabel="MVF (N)", title="Figure 12 (our reconstruction of Table 1 and Figure 11)")
    ax.legend()
    files.append(str(out / "vacuum_fig12_warehouse.png"))
    f.savefig(files[-1], dpi=110, bbox_inches="tight")
    plt.close(f)
    return files


def run(as_json: bool = False, out_dir: str | Path = "runs/reproduce", quick: bool = False) -> dict:
    steps = tqdm(total=4, desc="reproduce vacuum")  # on stderr: stdout holds the results
    rows, curves = case_rows(quick)
    steps.update()
    wh = warehouse(quick)
    steps.update()
    st = solve_times(100 if quick else 600)
    steps.update()
    files = []
    if not quick:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        files = _plots(out, curves, wh, quick)
    steps.update()
    steps.close()
    rows.append(ranking_row(wh["peaks"]))
    result = {"scenario": "vacuum", "rows": rows,
              "warehouse": {"peaks": wh["peaks"], "ranking": wh["ranking"],
                            "paper_ranking": wh["paper_ranking"]},
              "solve_time": st, "figures": files}
    if not as_json:
        print(f"{'case':15s} {'quantity':42s} {'paper':>7s} {'ours':>7s} {'diff%':>7s} "
              f"{'literal':>8s} {'diff%':>7s}  claim (ours)")
        for r in rows:
            lit = (f"{r['ours_literal_eq10']:8.2f} {r['diff_literal_pct']:7.1f}" if "ours_literal_eq10" in r
                   else f"{'':8s} {'':7s}")
            print(f"{r['case']:15s} {r['quantity']:42s} {r['paper']:7.2f} {r['ours']:7.2f} "
                  f"{r['diff_pct']:7.1f} {lit}  {claim_text(r)}")
        print("\nSection 5 peak MVF by location (N): "
              + ", ".join(f"{k}: {v:.1f}" for k, v in wh["peaks"].items()))
        print(f"ranking ours: {wh['ranking']}   paper: {wh['paper_ranking']}")
        print(f"\nsolve time per instant ({st['n_solves']} solves): Clarabel direct "
              f"{1e3 * st['clarabel_direct_s']:.3f} ms, CVXPY (Parameter, compiled once) "
              f"{1e3 * st['cvxpy_param_s']:.3f} ms; setup {1e3 * st['setup_direct_s']:.2f} ms vs "
              f"{1e3 * st['setup_cvxpy_s']:.1f} ms; max |diff| {st['max_abs_diff_N']:.2e} N")
        for f in files:
            print("wrote", f)
    return result
