"""Reproduction of Venkata Sai Prathyush, Ceccarelli & Russo (Actuators 2022): Section 5, Figures 7-11.

The dorsiflexion/plantarflexion exercise from 0 to -40 deg (8 s, held 2 s) in passive mode
(only the foot's 1 kg) and in active-resistive mode (0.5 N m about y), run in MuJoCo under the
cable-length PID of eq. (8) with zero residual. The paper prints no table: its numbers are
read from the text of Sections 5-6 (maximum tension below 90 N in both modes, maximum
cable-length error 2 mm, ankle load 2 -> under 8 N passive and up to 14 N resistive, with
fluctuations within 1 N of eq. 7's). Motor torques: the paper multiplies the tension by the
pulley diameter (0.02 m); the torque is tension x radius (0.01 m), both are reported.

Before that, the geometry check: the force closure of Table 2's foot points over the
exercise for all 128 patterns of lost minus signs (``sign_pattern_search``) and the share of
foot centres of mass for which the printed and corrected geometries hold the foot.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from fo_envs.core.claims import READ_TOL, claim_row, claim_text, num
from fo_envs.envs.ankle.env import CableAnkleRehabEnv
from fo_envs.envs.ankle.model import FOOT_POINTS, ROM_DEG, AnkleGeometry, rotation

EXERCISE_DEG = np.linspace(0.0, -40.0, 21)


def _rom_grid(n=(8, 5, 5)) -> list[np.ndarray]:
    axes = [np.radians(np.linspace(*ROM_DEG[k], m)) for k, m in zip(("phi", "theta", "alpha"), n,
                                                                      strict=True)]
    return [np.array(q) for q in itertools.product(*axes)]


def sign_pattern_search(rom: bool = True) -> list[dict]:
    """Every pattern of minus signs on the printed foot points' x and y (b2_x = 0: 7 signs):
    the share of the exercise (phi = 0 .. -40 deg) and of Table 1's range of motion in force
    closure, and whether the paper's two load cases have positive tensions along the exercise
    (centre of mass at the centroid of the foot points)."""
    printed = FOOT_POINTS["printed"]
    grid = _rom_grid() if rom else []
    out = []
    for sx in itertools.product((1, -1), repeat=3):  # b1_x, b3_x, b4_x
        for sy in itertools.product((1, -1), repeat=4):
            signs = np.array([[sx[0], sy[0], 1], [1, sy[1], 1], [sx[1], sy[2], 1], [sx[2], sy[3], 1]])
            g = AnkleGeometry(foot_points=printed * signs)
            ex = [rotation(np.radians(d)) for d in EXERCISE_DEG]
            fc_ex = np.mean([g.force_closure(r) for r in ex])
            fc_rom = np.mean([g.force_closure(rotation(*q)) for q in grid]) if rom else float("nan")
            feas = {}
            for case, m_y in (("passive", 0.0), ("resistive", 0.5)):
                ok = []
                for r in ex:
                    f, m = g.gravity_wrench(r)
                    ok.append(g.statics(r, f, m + np.array([0.0, m_y, 0.0]))["feasible"])
                feas[case] = bool(all(ok))
            out.append(dict(n_signs=int((signs < 0).sum()),
                            foot_points_mm=(printed * signs * 1e3).round().tolist(),
                            fc_exercise=float(fc_ex), fc_rom=float(fc_rom), **feas,
                            corrected=bool(np.allclose(printed * signs, FOOT_POINTS["corrected"]))))
    out.sort(key=lambda d: (-d["fc_exercise"], d["n_signs"], -np.nan_to_num(d["fc_rom"])))
    return out


def com_share(geometry: str, n: int = 9) -> dict:
    """Share of foot centres of mass (grid over the platform, z = -40 mm) for which positive
    tensions hold the foot along the whole exercise, passive and resistive."""
    g0 = AnkleGeometry.named(geometry)
    xs, ys = np.linspace(-0.09, 0.09, n), np.linspace(-0.075, 0.075, n)
    res = {"passive": 0, "resistive": 0}
    for x, y in itertools.product(xs, ys):
        g = AnkleGeometry(foot_points=g0.foot_points, com=np.array([x, y, -0.04]))
        for case, m_y in (("passive", 0.0), ("resistive", 0.5)):
            ok = True
            for d in EXERCISE_DEG[::4]:
                r = rotation(np.radians(d))
                f, m = g.gravity_wrench(r)
                ok &= g.statics(r, f, m + np.array([0.0, m_y, 0.0]))["feasible"]
            res[case] += int(ok)
    return {k: v / n**2 for k, v in res.items()}


def run_mode(mode: str, **kw) -> tuple[dict, dict]:
    env = CableAnkleRehabEnv(mode=mode, **kw)
    m = env.classical_episode()
    return m, env.samples()


def min_norm_loads(m_y: float) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (7)'s minimum-norm (pseudo-inverse) solution along the exercise: (|F_R|, min T)."""
    g = AnkleGeometry()
    loads, tmin = [], []
    for d in EXERCISE_DEG:
        r = rotation(np.radians(d))
        f, m = g.gravity_wrench(r)
        t, f_r = g.min_norm_solution(r, f, m + np.array([0.0, m_y, 0.0]))
        loads.append(np.linalg.norm(f_r))
        tmin.append(t.min())
    return np.array(loads), np.array(tmin)


def _row(quantity, unit, paper, ours, claim="info", tol=None, note=""):
    """A claim row; the case is the mode, the quantity's prefix ("passive: ...")."""
    case = quantity.split(":")[0].split(",")[0]
    return claim_row(case, quantity, unit, paper, ours, claim, tol, note=note)


def table(results: dict) -> list[dict]:
    """Sections 5-6's statements as claims: "less than 90 N" and "within 1 N" are bounds; the
    plain numbers (1-2 digits, read off Figures 9-11) are values within ``READ_TOL``."""
    rows = []
    for mode in ("passive", "resistive"):
        m, s = results[mode]
        rows.append(_row(f"{mode}: max cable tension", "N", 90.0, m["tension_max"], "upper_bound",
                         note="paper: less than 90 N"))
        rows.append(_row(f"{mode}: max motor torque (T x radius)", "N m", 1.8, m["motor_torque_max"],
                         "upper_bound", note="paper bound: 90 N x 0.02 m"))
        rows.append(_row(f"{mode}: max motor torque (T x diameter, as the paper)", "N m", 1.8,
                         2 * m["motor_torque_max"], "upper_bound", note="paper bound: 90 N x 0.02 m"))
        rows.append(_row(f"{mode}: max cable-length error", "mm", 2.0, 1e3 * m["cable_length_error_max"],
                         "value", READ_TOL, note="paper: 'a maximum error of 2 mm'"))
        rows.append(_row(f"{mode}: max |ankle load - eq. 7|", "N", 1.0, m["ankle_load_dev_max"],
                         "upper_bound",
                         note="paper: fluctuations within 1 N"))
        rows.append(_row(f"{mode}: min cable tension", "N", 0.0, m["tension_min"], "lower_bound",
                         note="paper: all > 0"))
    _, sp = results["passive"]
    _, sr = results["resistive"]
    rows.append(_row("passive: ankle load at 0 deg", "N", 2.0, sp["ankle_load"][0], "value", READ_TOL,
                     note="paper: 'goes from 2 N'"))
    rows.append(_row("passive: ankle load at -40 deg", "N", 8.0, sp["ankle_load"][-1], "upper_bound",
                     note="paper: 'to less than 8 N'"))
    rows.append(_row("passive: max ankle load", "N", 8.0, sp["ankle_load"].max(), "upper_bound",
                     note="paper: below 8 N"))
    rows.append(_row("resistive: ankle load at 0 deg", "N", None, sr["ankle_load"][0]))
    rows.append(_row("resistive: ankle load at -40 deg", "N", 14.0, sr["ankle_load"][-1], "value", READ_TOL,
                     note="paper: the load rises to 14 N"))
    rows.append(_row("resistive: max ankle load", "N", 14.0, sr["ankle_load"].max(), "upper_bound",
                     note="paper: 'a load up to 14 N'"))
    for mode in ("passive", "resistive"):
        m, s = results[f"{mode}_pid_only"]
        note = (f"eq. 8 alone: angle error {np.degrees(m['e_max']):.2f} deg, min tension "
                f"{m['tension_min']:.2f} N" + (f", leaves the ROM at {s['t'][-1]:.2f} s" if m["rom_violation"]
                                                else ""))
        rows.append(_row(f"{mode}, no feed-forward: max cable-length error", "mm", 2.0,
                         1e3 * m["cable_length_error_max"], "value", READ_TOL, note=note))
    for label, m_y in (("passive", 0.0), ("resistive", 0.5)):
        loads, tmin = min_norm_loads(m_y)
        note = f"at 0 deg {loads[0]:.2f} N; min tension {tmin.min():.2f} N (negative: slack)"
        quantity = f"{label}, eq. 7 pseudo-inverse: ankle load 0 -> -40 deg (at -40)"
        if m_y == 0:
            rows.append(_row(quantity, "N", 8.0, loads[-1], "upper_bound", note=note))
        else:
            rows.append(_row(quantity, "N", 14.0, loads[-1], "value", READ_TOL, note=note))
    return rows


def _plots(out: Path, results: dict) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []

    def save(fig, name):
        fig.tight_layout()
        path = out / name
        fig.savefig(path, dpi=100)
        plt.close(fig)
        files.append(str(path))

    modes = ("passive", "resistive")
    for fig_no, key, ylabel, scale in ((7, "tensions", "cable tension (N)", 1.0),
                                       (8, "torques", "motor torque (N m)", 0.01)):
        fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
        for ax, mode in zip(axes, modes, strict=True):
            _, s = results[mode]
            for i in range(4):
                ax.plot(s["t"], s["tensions"][:, i] * scale, label=f"cable {i + 1}")
                ax.plot(s["t"], s["tensions_ideal"][:, i] * scale, "k:", lw=0.8)
            ax.set_title(f"Figure {fig_no}{'ab'[modes.index(mode)]}: {mode} (dotted: eq. 7)")
            ax.set_xlabel("t (s)")
            ax.set_ylabel(ylabel)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        save(fig, f"ankle_fig{fig_no}_{key}.png")
    _, s = results["passive"]
    t = s["t"]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for i in range(4):
        axes[0].plot(t, 1e3 * s["cable_lengths_desired"][:, i], "--", color=f"C{i}", label=f"desired {i + 1}")
        axes[0].plot(t, 1e3 * s["cable_lengths"][:, i], color=f"C{i}", lw=0.8, label=f"computed {i + 1}")
        axes[1].plot(t, 1e6 * (s["cable_lengths"][:, i] - s["cable_lengths_desired"][:, i]), color=f"C{i}",
                     label=f"cable {i + 1}")
    axes[0].set_ylabel("cable length (mm)")
    axes[1].set_ylabel("computed - desired (um)")
    axes[0].set_title("Figure 9: cable lengths (passive)")
    axes[1].set_title("cable-length error")
    for ax in axes:
        ax.set_xlabel("t (s)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    save(fig, "ankle_fig9_cable_lengths.png")
    fig, ax = plt.subplots(figsize=(7, 4))
    dt = t[1] - t[0]
    for i in range(4):
        ax.plot(t, 1e3 * np.gradient(s["cable_lengths_desired"][:, i], dt), "--", color=f"C{i}",
                label=f"desired {i + 1}")
        ax.plot(t, 1e3 * np.gradient(s["cable_lengths"][:, i], dt), color=f"C{i}", lw=0.8,
                label=f"computed {i + 1}")
    ax.set_title("Figure 10: cable velocities (passive)")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("cable velocity (mm/s)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    save(fig, "ankle_fig10_cable_velocities.png")
    fig, ax = plt.subplots(figsize=(7, 4))
    for mode, c in zip(modes, ("C0", "C3"), strict=True):
        _, s = results[mode]
        ax.plot(np.degrees(s["reference"][:, 0]), s["ankle_load_ideal"], "--", color=c,
                label=f"{mode}: eq. 7")
        ax.plot(np.degrees(s["angles"][:, 0]), s["ankle_load"], color=c, lw=0.8, label=f"{mode}: MuJoCo")
    ax.invert_xaxis()
    ax.set_xlabel("phi (deg)")
    ax.set_ylabel("ankle load |F_R| (N)")
    ax.set_title("Figure 11: ankle load, desired (eq. 7) and computed")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    save(fig, "ankle_fig11_ankle_load.png")
    return files


def run(as_json: bool = False, out_dir: str | Path = "runs/reproduce", quick: bool = False) -> dict:
    """Section 5 beside the paper; the geometry check; PNGs of Figures 7-11 unless ``quick``."""
    patterns = sign_pattern_search(rom=not quick)
    shares = {g: com_share(g, n=5 if quick else 9) for g in ("printed", "corrected")}
    results = {mode: run_mode(mode) for mode in ("passive", "resistive", "cooperative")}
    for mode in ("passive", "resistive"):  # eq. (8) alone, without Figure 6's cable-velocity block
        results[f"{mode}_pid_only"] = run_mode(mode, feedforward=False)
    rows = table(results)
    corrected = next(p for p in patterns if p["corrected"])
    printed = next(p for p in patterns if p["n_signs"] == 0)
    coop = results["cooperative"][0]
    result = {"scenario": "ankle", "rows": rows,
              "geometry": {"corrected": corrected, "printed": printed, "top_patterns": patterns[:6],
                           "com_share": shares},
              "cooperative": {k: coop[k] for k in ("e_max", "exercise_error_max", "ankle_load_max",
                                                    "tension_max", "tension_min", "ice")},
              "metrics": {mode: {k: v for k, v in results[mode][0].items() if not k.startswith("iae_")}
                          for mode in results}}
    if not quick:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        result["figures"] = _plots(out, results)
    if not as_json:
        print("Geometry check (Table 2's foot points; share of the exercise / ROM in force closure; "
              "positive tensions along the exercise, passive / resistive):")
        for p in [printed, *patterns[:6]]:
            tag = "printed" if p["n_signs"] == 0 else ("corrected" if p["corrected"] else "")
            print(f"  {tag:9s} signs {p['n_signs']}  fc exercise {p['fc_exercise']:4.2f}  fc ROM "
                  f"{p['fc_rom']:4.2f}  passive {p['passive']!s:5s}  resistive {p['resistive']!s:5s}  "
                  f"b = {p['foot_points_mm']}")
        print("  share of foot centres of mass held along the exercise: " + "; ".join(
            f"{g}: passive {v['passive']:.2f}, resistive {v['resistive']:.2f}" for g, v in shares.items()))
        print("\nSection 5 beside ours (0 to -40 deg in 8 s + 2 s; zero residual; corrected geometry)")
        print(f"{'quantity':62s} {'unit':4s} {'paper':>7s} {'ours':>9s} {'diff %':>8s}  {'claim':17s} note")
        for r in rows:
            print(f"{r['quantity']:62s} {r['unit']:4s} {num(r['paper'], '.3g'):>7s} {r['ours']:9.4g} "
                  f"{num(r['diff_pct'], '8.1f', ''):>8s}  {claim_text(r):17s} {r['note']}")
        print(f"\ncooperative (not simulated in the paper): max tracking error of its own reference "
              f"{np.degrees(coop['e_max']):.3f} deg, lag behind the exercise "
              f"{np.degrees(coop['exercise_error_max']):.2f} deg, max ankle load "
              f"{coop['ankle_load_max']:.1f} N, "
              f"tensions {coop['tension_min']:.2f}-{coop['tension_max']:.1f} N")
        if not quick:
            print(f"PNG: {', '.join(result['figures'])}")
    return result
