"""Reproduction of Bruzzone, Fanghella & Basso 2022: Table 3 (case A), the paper's KDHD-vs-KD
averages, and the steady states of cases B and C (KD, KDHD, KDHDc beside F/k).

Every number comes from running ``PuuContactEnv`` with zero residual (the classical
controller), metrics sampled at every 0.5 ms physics step.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fo_envs.core.claims import IDENTITY_TOL, TABLE_TOL, claim_row, claim_text, num
from fo_envs.core.fractional import gl_weight_sum
from fo_envs.core.metrics import percent_change
from fo_envs.envs.puu.env import PuuContactEnv

#: Table 3 quantities: name -> (metrics key, unit, factor from SI)
QUANTITIES = {
    **{f"tau_{i}_max": (f"tau_{i}_max", "N", 1.0) for i in (1, 2, 3)},
    "e_tot": ("e_tot", "N^2 s", 1.0),
    **{f"e_{c}_max": (f"e_{c}_max", "mm", 1e3) for c in "xyz"},
    **{f"iae_{c}": (f"iae_{c}", "mm s", 1e3) for c in "xyz"},
    **{f"t_s_{c}": (f"t_s_{c}", "s", 1.0) for c in "xyz"},
}
_T3 = """\
I 0.5 KD 25.48 17.38 34.74 422.78 8.6 9.1 12.8 5.9 6.3 11.7 0.2415 0.2555 0.2760
I 0.5 KDHD 19.48 15.43 28.52 470.35 8.3 8.8 11.9 5.4 5.7 9.9 0.1980 0.2100 0.3925
II 0.5 KD 31.36 21.19 42.29 470.86 7.6 8.0 11.2 5.5 5.7 10.0 0.2450 0.2590 0.2950
II 0.5 KDHD 23.06 18.25 33.77 557.19 7.3 7.7 10.4 4.2 4.5 7.2 0.1700 0.1800 0.2960
III 0.5 KD 37.36 25.15 49.89 533.46 6.8 7.2 10.1 5.3 5.5 8.9 0.2465 0.2615 0.3145
III 0.5 KDHD 27.47 21.67 40.23 640.80 6.3 6.7 9.0 3.1 3.3 5.3 0.1425 0.1520 0.1520
I 1 KD 12.35 8.34 16.28 95.94 4.1 4.4 6.1 3.1 3.3 5.8 0.2050 0.2200 0.2380
I 1 KDHD 9.71 7.72 14.39 122.15 4.2 4.4 6.0 2.9 3.1 5.2 0.1640 0.1755 0.1825
II 1 KD 15.26 10.25 20.12 105.05 3.6 3.8 5.5 2.9 3.0 5.1 0.1915 0.2080 0.2330
II 1 KDHD 11.49 9.12 16.86 140.73 3.7 3.9 5.2 2.2 2.3 3.8 0.1365 0.1475 0.1515
III 1 KD 18.18 12.23 23.99 117.16 3.2 3.4 4.9 2.8 2.9 4.8 0.1755 0.1925 0.2285
III 1 KDHD 13.69 10.84 20.09 160.68 3.2 3.4 4.5 1.6 1.7 2.8 0.1110 0.1205 0.1270"""
#: Table 3 of the paper: (comparison, t_ramp, controller) -> {quantity: value}
PAPER_TABLE_3 = {
    (r[0], float(r[1]), r[2]): dict(zip(QUANTITIES, map(float, r[3:]), strict=True))
    for r in (line.split() for line in _T3.splitlines())
}
#: Section 5.2: average change of KDHD against KD over the six cases (and axes/motors), %
PAPER_AVERAGES = {"iae": -25.0, "tau_max": -17.6, "t_s": -25.8, "e_tot": 24.7, "e_max": -3.4}
_AVG_GROUPS = {
    "iae": [f"iae_{c}" for c in "xyz"], "tau_max": [f"tau_{i}_max" for i in (1, 2, 3)],
    "t_s": [f"t_s_{c}" for c in "xyz"], "e_tot": ["e_tot"], "e_max": [f"e_{c}_max" for c in "xyz"],
}
#: rows we find inconsistent with the rest of Table 3 and do not fit (docs/puu.md)
NOTES = {
    ("0.5", "KD"): "KD at t_ramp = 0.5 s: the paper's peak forces, E_tot, maximum errors and "
                   "settling times are 2-12 % off ours (IAE matches) while every t_ramp = 1 s KD row "
                   "and every KDHD row match to ~1 %; inconsistent with the rest of Table 3",
}


def _label(comparison: str, t_ramp: float, ctrl: str) -> str:
    return f"A {comparison} t_ramp={t_ramp:g} {ctrl}"


def run_episode(controller: str, **env_kwargs) -> tuple[dict, PuuContactEnv]:
    """One episode with zero residual; returns (metrics in SI, the env)."""
    kw = dict(metrics_every_substep=True)
    kw.update(env_kwargs)
    env = PuuContactEnv(controller=controller, **kw)
    return env.classical_episode(), env



def table_3(quick: bool = False, **env_kwargs) -> tuple[list[dict], dict]:
    """Table 3's rows beside the paper's; ``quick``: the t_ramp = 1 s rows of comparison I only."""
    rows, ours = [], {}
    keys = [k for k in PAPER_TABLE_3 if not quick or (k[0] == "I" and k[1] == 1.0)]
    for cmp_, t_ramp, ctrl in keys:
        m, _ = run_episode(ctrl.lower(), comparison=cmp_, t_ramp=t_ramp, **env_kwargs)
        ours[(cmp_, t_ramp, ctrl)] = {}
        for q, (key, unit, factor) in QUANTITIES.items():
            val = float("nan") if m["diverged"] else m[key] * factor
            ours[(cmp_, t_ramp, ctrl)][q] = val
            paper = PAPER_TABLE_3[(cmp_, t_ramp, ctrl)][q]
            # Table 3 prints 2-5 significant digits
            rows.append(claim_row(_label(cmp_, t_ramp, ctrl), q, unit, paper, val, "value", TABLE_TOL,
                                  note=NOTES.get((f"{t_ramp:g}", ctrl), "")))
    return rows, ours


def average_rows(avg_ours: dict) -> list[dict]:
    """Section 5.2's averages as what they claim: the sign of KDHD's change against KD (its
    numbers are means over Table 3 that the table itself does not reproduce, docs/puu.md)."""
    return [claim_row("KDHD vs KD, mean over the cases", f"{g} change", "%", float(np.sign(v)), avg_ours[g],
                      "direction", note=f"Section 5.2: {v:+.1f} % on average")
            for g, v in PAPER_AVERAGES.items()]


def averages(table: dict) -> dict:
    """Mean change (%) of KDHD against KD over the cases in ``table`` and the group's entries."""
    out = {}
    pairs = [(k, (k[0], k[1], "KDHD")) for k in table if k[2] == "KD" and (k[0], k[1], "KDHD") in table]
    for g, qs in _AVG_GROUPS.items():
        vals = [percent_change(table[b][q], table[a][q]) for a, b in pairs for q in qs]
        out[g] = float(np.mean(vals)) if vals else float("nan")
    return out


def steady_states(**env_kwargs) -> list[dict]:
    """Cases B and C (comparison II): steady displacement of KD, KDHD, KDHDc beside F/k.

    The paper's claim is KD = KDHDc = F/k ("paper" column); for KDHD the reference is the
    shift W_{1/2}(n) predicts, K_eff = K + W_{1/2}(n)/sqrt(Ts) HD.
    """
    rows = []
    for case in ("B", "C"):
        for ctrl in ("kd", "kdhd", "kdhdc"):
            m, env = run_episode(ctrl, case=case, comparison="II", **env_kwargs)
            k, _, hd = env.gains.matrices()
            w = gl_weight_sum(0.5, env.controller.n) / np.sqrt(env.control_dt)
            if ctrl == "kdhd":
                ref, what = np.linalg.solve(k + w * hd, env.external_force), "F/(K + W/sqrt(Ts) HD)"
            else:
                ref, what = env.commanded_displacement, "F/k (K^-1 F)"
            for i, c in enumerate("xyz"):
                ours = float("nan") if m["diverged"] else m[f"x_ss_{c}"] * 1e3
                # an identity of the statics (Section 5.2, eq. 24): exact in the paper
                rows.append(claim_row(f"{case} {ctrl.upper()}", f"x_ss_{c}", "mm", float(ref[i] * 1e3), ours,
                                      "value", IDENTITY_TOL, note=f"reference: {what}", reference=what,
                                      commanded_mm=float(env.commanded_displacement[i] * 1e3)))
    return rows


def contact_rows(**env_kwargs) -> list[dict]:
    """Beyond the paper: pressing on a 5e4 N/m surface (case "contact", comparison II).

    The reference goes 5 cm down, the surface is 2 cm below the tool, k_z = 1e3 N/m; the
    reference column is the force the commanded impedance gives at the measured position,
    n . K (x - x_d), averaged over the end of the hold.
    """
    rows = []
    for ctrl in ("kd", "kdhd", "kdhdc"):
        m, _ = run_episode(ctrl, case="contact", comparison="II", metrics_every_substep=False, **env_kwargs)
        ref = m["contact_force_impedance_hold"]
        rows.append(claim_row(f"contact {ctrl.upper()}", "contact_force_hold", "N", None,
                              m["contact_force_hold"], "info",
                              note=f"beyond the paper; the commanded impedance n . K (x - x_d): {ref:.3f} N",
                              impedance_force=ref, contact_force_max=m["contact_force_max"]))
    return rows


def _print(rows, avg_paper_table, avg_ours, ss, avg_rows):
    print("Table 3 (case A), paper beside ours; forces in N, E_tot in N^2 s, errors in mm, IAE in mm s,")
    print("settling time to within 2 % (2 mm) after phase 1, in s")
    print(f"{'case':24s} {'quantity':10s} {'unit':6s} {'paper':>9s} {'ours':>9s} {'diff %':>7s}  claim")
    for r in rows:
        flag = "  *" if r["note"] else ""
        print(f"{r['case']:24s} {r['quantity']:10s} {r['unit']:6s} {r['paper']:9.4g} {r['ours']:9.4g} "
              f"{num(r['diff_pct'], '7.1f', ''):>7s}  {claim_text(r)}{flag}")
    if any(r["note"] for r in rows):
        print("* " + next(r["note"] for r in rows if r["note"]))
    print("\nKDHD against KD, average change (%): paper's text | from the paper's Table 3 | ours | claim")
    for (g, v), r in zip(PAPER_AVERAGES.items(), avg_rows, strict=True):
        print(f"  {g:8s} {v:7.1f} | {avg_paper_table[g]:7.1f} | {avg_ours[g]:7.1f} | {claim_text(r)}")
    print("\nCases B and C (comparison II): steady-state displacement (mm)")
    print(f"{'case':10s} {'axis':6s} {'reference':>10s} {'ours':>10s} {'diff %':>8s}  {'claim':16s} "
          "reference is")
    for r in ss:
        print(f"{r['case']:10s} {r['quantity']:6s} {r['paper']:10.4f} {r['ours']:10.4f} "
              f"{num(r['diff_pct'], '8.3f', ''):>8s}  {claim_text(r):16s} {r['reference']}")


def _plot(out: Path, **env_kwargs) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    runs = {c: run_episode(c, **env_kwargs)[1] for c in ("kd", "kdhd")}
    fig, axes = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    for c, env in runs.items():
        t, e, u = env.metrics.arrays()
        pos = np.array(env.platform_trace) - env.robot.x_home
        for i, ax_name in enumerate("xyz"):
            axes[0].plot(t, pos[:, i], label=f"{ax_name}, {c.upper()}", ls="-" if c == "kd" else "--")
            axes[1].plot(t, u[:, i], label=f"tau_{i + 1}, {c.upper()}", ls="-" if c == "kd" else "--")
    axes[0].set_ylabel("external coordinates - home (m)")
    axes[1].set_ylabel("motor force - gravity comp. (N)")
    axes[1].set_xlabel("t (s)")
    for ax in axes:
        ax.legend(fontsize=7, ncol=2)
    axes[0].set_title("Case A, comparison I, t_ramp = 0.5 s, k = 1e3 N/m (Figures 4-5)")
    fig.tight_layout()
    p = out / "puu_fig4_5_case_a.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    paths.append(str(p))
    for case, fig_no in (("B", 8), ("C", 10)):
        fig, ax = plt.subplots(figsize=(8, 4))
        for c, ls in (("kd", "-"), ("kdhd", ":"), ("kdhdc", "--")):
            _, env = run_episode(c, case=case, comparison="II", **env_kwargs)
            t, e, _ = env.metrics.arrays()
            for i, ax_name in enumerate("xyz"):
                ax.plot(t, -e[:, i] * 1e3, ls=ls, color=f"C{i}", label=f"{ax_name}, {c.upper()}")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("displacement (mm)")
        ax.set_yscale("symlog", linthresh=1.0)
        ax.set_title(f"Case {case}, comparison II (Figure {fig_no})")
        ax.legend(fontsize=7, ncol=3)
        fig.tight_layout()
        p = out / f"puu_fig{fig_no}_case_{case.lower()}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(str(p))
    return paths


def run(as_json: bool = False, out_dir: str | Path = "runs/reproduce", quick: bool = False,
        **env_kwargs) -> dict:
    """Table 3 beside the paper's, the averages and cases B/C; unless ``quick``, also PNGs."""
    rows, ours = table_3(quick=quick, **env_kwargs)
    ss = steady_states(**env_kwargs)
    contact = contact_rows(**env_kwargs)
    paper_keys = [k for k in PAPER_TABLE_3 if k in ours]
    avg_paper_table = averages({k: PAPER_TABLE_3[k] for k in paper_keys})
    avg_ours = averages(ours)
    avg_rows = average_rows(avg_ours)
    result: dict = {
        "scenario": "puu", "rows": rows + avg_rows + ss + contact,
        "averages": {"paper_text": PAPER_AVERAGES, "paper_table": avg_paper_table, "ours": avg_ours},
    }
    if not as_json:
        _print(rows, avg_paper_table, avg_ours, ss, avg_rows)
        print("\nBeyond the paper: pressing on a compliant surface (5e4 N/m), comparison II, force (N)")
        print(f"{'case':14s} {'impedance':>10s} {'ours':>10s} {'diff %':>8s} {'peak':>8s}")
        for r in contact:
            print(f"{r['case']:14s} {r['impedance_force']:10.3f} {r['ours']:10.3f} "
                  f"{percent_change(r['ours'], r['impedance_force']):8.2f} {r['contact_force_max']:8.1f}")
    if not quick:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        result["plots"] = _plot(out, **env_kwargs)
        if not as_json:
            print("plots: " + ", ".join(result["plots"]))
    return result
