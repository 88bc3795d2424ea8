"""Tables I-II of Fonseca Ferreira & Tenreiro Machado (2003), tested once more (issue 17, item 3).

The paper names its four time-response indices (PO%, e_ss, T_p, T_s) but defines none of
them, gives no units, no pulse length and no time window. Ours (``step_response_metrics``)
fail all 48 entries. Here each index is recomputed under the likeliest other readings, on
the same simulated responses, and every reading is scored against a whole column of the
table at once:

- ``direct``: entries within 10 % / 25 % of the paper's;
- ``one factor``: the largest number of a column's entries that a single constant factor
  (a unit, a normalisation) brings within 25 % of the paper's. A reading that explains a
  column by one factor is a finding; a factor that fits one or two entries is not.

The time window is a reading too: the responses are causal, so the indices over a pulse
of length L <= 4 s are those of the 4 s run cut at t_on + L (no new run needed).

``orderings`` counts the direction claims the tables make: in each table, joint model and
index, which of FO and PID has the smaller value, and whether ours has the same.

``python -m fo_envs.envs.hybrid_2r.studies`` runs the 12 cases (about 1-2 min) and prints it all.
"""

from __future__ import annotations

import sys
from collections.abc import Callable

import numpy as np

from fo_envs.envs.hybrid_2r.env import HybridForce2REnv, step_response_metrics
from fo_envs.envs.hybrid_2r.reproduce import PAPER, PULSE_LENGTH, PULSE_START, QUANTITIES

#: seconds of record kept after the pulse ends (as in reproduce.run_case)
AFTER = 0.5
#: pulse lengths (s) tried as the tables' time window; 4 s is ours
WINDOWS = (4.0, 2.0, 1.0, 0.5, 0.3)
#: relative tolerance of the "one factor" score and of the direct count
TOL_25, TOL_10 = 0.25, 0.10


class SmoothPulseEnv(HybridForce2REnv):
    """The env with the rectangular pulse passed through a first-order lag of ``tau`` seconds
    (exact step response 1 - exp(-t / tau)). A study only: it tests whether the derivative
    kick of the rectangular pulse (Kd/Ts x 0.1 m for the PD, K Ts^-1/2 x 0.1 m for the FO,
    which throws the tip off the surface) explains Table I; a derivative on the measurement
    instead of on the error, a common unstated implementation, removes the kick alike."""

    tau = 0.01

    def reference(self, t: float) -> tuple[float, float]:
        y, f = super().reference(t)
        s = t - self.pulse_start
        if s < 0:
            return y, f
        # the lag's response to the pulse: rises while on, decays after
        length = self.pulse_length
        if s < length:
            g = 1 - np.exp(-s / self.tau)
        else:
            g = (1 - np.exp(-length / self.tau)) * np.exp(-(s - length) / self.tau)
        dy = self.pulse_amplitude * g if self.pulse == "position" else 0.0
        df = self.pulse_amplitude * g if self.pulse == "force" else 0.0
        return float(self.xc_op[1] + dy), float(self.surface.preload + df)


def simulate(progress: Callable[[str], None] | None = None, pulses=("position", "force"),
             pulse_length: float = PULSE_LENGTH, tau: float | None = None) -> dict:
    """The pulse responses of Tables I-II with zero residual, as in ``fo-envs reproduce
    hybrid`` (or with the pulse smoothed by a lag ``tau``, ``SmoothPulseEnv``):
    {(pulse, joint_model, controller): array of rows (t, y_c - y_c0, F_c)}."""
    out = {}
    n = 6 * len(pulses)
    for pulse in pulses:
        for jm, ctrl in PAPER[pulse]:
            cls = HybridForce2REnv if tau is None else type("Smooth", (SmoothPulseEnv,), {"tau": tau})
            env = cls(controller=ctrl, joint_model=jm, pulse=pulse, pulse_start=PULSE_START,
                      pulse_length=pulse_length, duration=PULSE_START + pulse_length + AFTER)
            env.classical_episode()
            out[(pulse, jm, ctrl)] = np.array(env.samples)
            if progress:
                lag = "" if tau is None else f", pulse smoothed by tau = {tau:g} s"
                progress(f"simulated {pulse} pulse, {jm} joints, {ctrl}{lag} ({len(out)}/{n})")
    return out


def response(samples: np.ndarray, pulse: str) -> tuple[np.ndarray, np.ndarray]:
    """(time, deviation of the pulsed loop from its last pre-pulse value), as the env's metrics."""
    t = samples[:, 0]
    col = 1 if pulse == "position" else 2
    r = samples[:, col] - samples[t < PULSE_START][-1, col]
    return t, r


def _settle(t, r, final, band, first=False):
    """Time at which |r - final| enters ``band``: for good, or the first time (``first``)."""
    out = np.abs(r - final) > band
    if first:
        inside = np.nonzero(~out)[0]
        return float(t[inside[0]]) if inside.size else float("nan")
    idx = np.nonzero(out)[0]
    if idx.size == 0:
        return 0.0
    return float(t[idx[-1] + 1]) if idx[-1] + 1 < t.size else float("nan")


def _rise(t, r, final, lo, hi):
    """Time from ``lo`` to ``hi`` of the final value (first crossings)."""
    if final <= 0:
        return float("nan")
    a, b = np.nonzero(r >= lo * final)[0], np.nonzero(r >= hi * final)[0]
    return float(t[b[0]] - t[a[0]]) if a.size and b.size else float("nan")


def _first_peak(t, r):
    """Time of the first local maximum above half the running maximum (the first overshoot)."""
    k = np.nonzero((r[1:-1] >= r[:-2]) & (r[1:-1] > r[2:]) & (r[1:-1] > 0.5 * r.max()))[0]
    return float(t[k[0] + 1]) if k.size else float(t[int(np.argmax(r))])


def readings(t, r, amplitude: float, length: float, t_on: float = PULSE_START,
             run_length: float | None = None) -> dict[str, dict[str, float]]:
    """Each index under each reading, for a pulse of ``amplitude`` over [t_on, t_on + ``length``)
    and the record up to ``AFTER`` s after it (``r``: the pulsed loop's deviation). The first
    reading of each index is ours, the env's own ``step_response_metrics``; times are from t_on.
    ``run_length`` is the pulse length simulated (default ``length``): a shorter ``length`` cuts
    the record, and the readings after the pulse's end are then nan (the pulse was still on)."""
    a = abs(amplitude)
    t_off = t_on + length
    ours = step_response_metrics(t, r, t_on, t_off, amplitude)
    w = (t >= t_on) & (t < t_off)
    tw, rw = t[w] - t_on, r[w] * np.sign(amplitude)
    final, peak = rw[-1], rw.max()
    cut = run_length is not None and length < run_length
    after = np.zeros(0) if cut else r[(t >= t_off) & (t < t_off + AFTER)] * np.sign(amplitude)
    return {
        "po_pct": {
            "(peak - final) / final [ours]": ours["po_pct"],
            "(peak - A) / A": 100 * max(peak - a, 0.0) / a,
        },
        "e_ss": {
            "|A - final| at pulse end [ours]": ours["e_ss"],
            "|A - mean of last 10 % of pulse|": abs(a - rw[int(0.9 * rw.size):].mean()),
            "|r| at record end (after the pulse)": abs(after[-1]) if after.size else np.nan,
            "A - |r| at record end": a - abs(after[-1]) if after.size else np.nan,
        },
        "t_peak": {
            "global maximum [ours]": ours["t_peak"],
            "first local peak": _first_peak(tw, rw),
        },
        "settling_time": {
            "2 % band, for good [ours]": ours["settling_time"],
            "5 % band, for good": _settle(tw, rw, final, 0.05 * a),
            "2 % band, first entry": _settle(tw, rw, final, 0.02 * a, first=True),
            "rise time 10-90 %": _rise(tw, rw, final, 0.1, 0.9),
            "rise time 0-100 %": _rise(tw, rw, final, 0.0, 1.0),
        },
    }


def one_factor(paper, ours, tol: float = TOL_25) -> tuple[float, int]:
    """The single factor c that brings the most entries c * ours within ``tol`` of paper, and
    that count. Candidates are the entries' own ratios paper / ours (the best c is one of them
    up to the tolerance); non-finite or zero entries never count."""
    p, o = np.asarray(paper, float), np.asarray(ours, float)
    ok = np.isfinite(o) & (o != 0) & (p != 0)
    if not ok.any():
        return float("nan"), 0
    ratios = p[ok] / o[ok]
    best_c, best_n, best_spread = float("nan"), 0, np.inf
    for c in ratios:
        # within tol of c in log space (symmetric); ties go to the tightest cluster, so that
        # the answer does not depend on the units ours are in
        d = np.abs(np.log(ratios / c))
        inside = d <= np.log1p(tol)
        n, spread = int(inside.sum()), float(d[inside].sum())
        if n > best_n or (n == best_n and spread < best_spread):
            best_c, best_n, best_spread = float(c), n, spread
    return best_c, best_n


def within(paper, ours, tol: float) -> int:
    """How many entries of ``ours`` lie within relative ``tol`` of the paper's."""
    p, o = np.asarray(paper, float), np.asarray(ours, float)
    return int(np.sum(np.isfinite(o) & (np.abs(o - p) <= tol * np.abs(p))))


def score(samples: dict, windows=WINDOWS) -> list[dict]:
    """Every (table, index, reading, window) scored against the paper's six entries."""
    rows = []
    for pulse in ("position", "force"):
        cases = list(PAPER[pulse])
        for length in windows:
            per_case = [readings(*response(samples[(pulse, jm, c)], pulse), 0.1, length,
                                 run_length=PULSE_LENGTH)
                        for jm, c in cases]
            for qi, q in enumerate(QUANTITIES):
                paper = [PAPER[pulse][case][qi] for case in cases]
                for name in per_case[0][q]:
                    ours = [pc[q][name] for pc in per_case]
                    c, n = one_factor(paper, ours)
                    rows.append(dict(table="I" if pulse == "position" else "II", quantity=q,
                                     reading=name, window=length, ours=ours, paper=paper,
                                     within_10=within(paper, ours, TOL_10),
                                     within_25=within(paper, ours, TOL_25), factor=c, factor_n=n))
    return rows


def window_totals(rows: list[dict]) -> dict:
    """Per window length, the whole table's hits within 25 % (and 10 %) under our readings, and
    with the best reading chosen per column (the most a single window can explain)."""
    out = {}
    for length in dict.fromkeys(r["window"] for r in rows):
        rs = [r for r in rows if r["window"] == length]
        ours = [r for r in rs if r["reading"].endswith("[ours]")]
        cols = {(r["table"], r["quantity"]) for r in rs}
        best = sum(max(r["within_25"] for r in rs if (r["table"], r["quantity"]) == c) for c in cols)
        out[length] = {"ours_25": sum(r["within_25"] for r in ours),
                       "ours_10": sum(r["within_10"] for r in ours), "best_25": best}
    return out


def orderings(values: dict) -> dict:
    """Direction claims: for each table, joint model and index, the sign of FO - PID.

    ``values[(pulse, jm, ctrl)]`` is the tuple (PO, e_ss, T_p, T_s), ours. The paper's ties
    (equal printed values) make no claim. Returns the counts and the pairs."""
    pairs = []
    for pulse in ("position", "force"):
        for jm in ("ideal", "backlash", "flexible"):
            for qi, q in enumerate(QUANTITIES):
                p = np.sign(PAPER[pulse][(jm, "fo")][qi] - PAPER[pulse][(jm, "pdpi")][qi])
                o = np.sign(values[(pulse, jm, "fo")][qi] - values[(pulse, jm, "pdpi")][qi])
                if not np.isfinite(o):
                    o = np.nan
                pairs.append(dict(pulse=pulse, joint=jm, quantity=q, paper=int(p),
                                  ours=None if np.isnan(o) else int(o)))
    claims = [p for p in pairs if p["paper"] != 0]
    held = [p for p in claims if p["ours"] == p["paper"]]
    return {"pairs": pairs, "claims": len(claims), "held": len(held),
            "ties": len(pairs) - len(claims)}


def our_values(samples: dict, length: float = PULSE_LENGTH) -> dict:
    """Ours under our own readings (the first of each index): {(pulse, jm, ctrl): 4-tuple}."""
    out = {}
    for key, s in samples.items():
        rd = readings(*response(s, key[0]), 0.1, length)
        out[key] = tuple(next(iter(rd[q].values())) for q in QUANTITIES)
    return out


def smoothing_study(progress=None, tau: float = 0.01, length: float = 1.0) -> dict:
    """Table I with the pulse smoothed by a lag ``tau`` against the rectangular pulse, both over
    a ``length`` s pulse: our indices, the contact-loss time (s) and Table I's FO-vs-PID
    orderings held (of the paper's 12)."""
    out = {}
    for name, t in (("rectangular", None), (f"lag tau = {tau:g} s", tau)):
        sm = simulate(progress, pulses=("position",), pulse_length=length, tau=t)
        vals = our_values(sm, length)
        o = orderings({**vals, **{("force", jm, c): (0.0,) * 4 for jm, c in PAPER["force"]}})
        held = sum(p["ours"] == p["paper"] for p in o["pairs"] if p["pulse"] == "position")
        out[name] = {"values": vals, "orderings_held": held,
                     "contact_loss_time": {k: float((s[:, 2] <= 0).sum() * (s[1, 0] - s[0, 0]))
                                           for k, s in sm.items()}}
    return out


def main() -> None:
    def progress(msg):
        print(msg, file=sys.stderr, flush=True)

    samples = simulate(progress)
    rows = score(samples)
    print("Each reading against a whole column (6 entries): direct hits within 10 % / 25 %, and the "
          "single factor that brings most entries within 25 % (factor, count)")
    print(f"{'table':5s} {'index':13s} {'reading':38s} {'L (s)':>5s} {'10%':>3s} {'25%':>3s} "
          f"{'factor':>9s} {'n':>2s}")
    for r in rows:
        print(f"{r['table']:5s} {r['quantity']:13s} {r['reading']:38s} {r['window']:5g} {r['within_10']:3d} "
              f"{r['within_25']:3d} {r['factor']:9.3g} {r['factor_n']:2d}")
    best = {}
    for r in rows:
        k = (r["table"], r["quantity"])
        if k not in best or (r["within_25"], r["factor_n"]) > (best[k]["within_25"], best[k]["factor_n"]):
            best[k] = r
    print("\nBest reading per column (most direct hits within 25 %):")
    for (tab, q), r in best.items():
        print(f"  Table {tab} {q:13s}: {r['reading']} (L = {r['window']:g} s): "
              f"{r['within_25']}/6 within 25 %, "
              f"one factor {r['factor']:.3g} for {r['factor_n']}/6; ours "
              + ", ".join(f"{x:.3g}" for x in r["ours"]))
    print(f"  total best-reading hits: {sum(r['within_25'] for r in best.values())}/48 within 25 %, "
          f"{sum(r['within_10'] for r in best.values())}/48 within 10 %")
    print("\nOne window for the whole table (all 48 entries): our readings; the best reading per column")
    for length, t in window_totals(rows).items():
        print(f"  L = {length:g} s: ours {t['ours_25']}/48 within 25 % ({t['ours_10']} within 10 %); "
              f"best reading per column {t['best_25']}/48 within 25 %")
    for length in (PULSE_LENGTH, 1.0):
        o = orderings(our_values(samples, length))
        print(f"\nOrderings FO vs PID (pulse window {length:g} s): {o['held']} of {o['claims']} direction "
              f"claims hold ({o['ties']} paper ties make none)")
        for p in o["pairs"]:
            if p["paper"] != 0:
                mark = "holds" if p["ours"] == p["paper"] else "fails"
                print(f"  {p['pulse']:8s} {p['joint']:8s} {p['quantity']:13s} FO "
                      f"{'<' if p['paper'] < 0 else '>'} PID in the paper: {mark}")
    sm = smoothing_study(progress)
    print("\nTable I, rectangular pulse against a pulse smoothed by a first-order lag (1 s pulse): "
          "PO %, e_ss (m), T_p (s), T_s (s); contact lost (s)")
    for name, r in sm.items():
        print(f"  {name}: Table I orderings held {r['orderings_held']} of 12")
        for k, v in r["values"].items():
            print(f"    {k[1]:8s} {k[2]:4s} " + " ".join(f"{x:9.3g}" for x in v)
                  + f"   contact lost {r['contact_loss_time'][k]:.3f}   paper "
                  + " ".join(f"{x:g}" for x in PAPER["position"][k[1:]]))


if __name__ == "__main__":
    main()
