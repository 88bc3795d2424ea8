"""The Tables I-II study (fo_envs/envs/hybrid_2r/studies.py): properties of its readings, its
scores and its orderings, never the paper's numbers."""

import numpy as np
import pytest

from fo_envs.envs.hybrid_2r import studies as S
from fo_envs.envs.hybrid_2r.env import HybridForce2REnv


def test_our_readings_are_the_envs_metrics():
    """The "[ours]" reading of every index is exactly what the env reports, on the same run."""
    env = HybridForce2REnv(controller="pdpi", joint_model="backlash", pulse="position",
                           pulse_start=S.PULSE_START, pulse_length=0.2, duration=0.5)
    m = env.classical_episode()
    rd = S.readings(*S.response(np.array(env.samples), "position"), 0.1, 0.2)
    for q in S.QUANTITIES:
        assert next(iter(rd[q].values())) == m[f"y_{q}"], q


def _second_order(zeta=0.4, wn=60.0, amp=0.1, dt=1e-3, t_on=S.PULSE_START, length=1.0):
    """A pulse on [t_on, t_on + length) through a 2nd-order system: two shifted step responses."""
    t = np.arange(0.0, t_on + length + S.AFTER, dt)
    wd = wn * np.sqrt(1 - zeta**2)
    phi = np.arccos(zeta)

    def step(t0):
        s = np.clip(t - t0, 0.0, None)
        return np.where(t >= t0, 1 - np.exp(-zeta * wn * s) * np.sin(wd * s + phi) / np.sin(phi), 0.0)

    return t, amp * (step(t_on) - step(t_on + length)), wd, phi


def test_readings_on_an_analytic_second_order_step():
    """PO, peak time and rise time of a sampled 2nd-order step agree with their closed forms
    (PO = exp(-zeta pi / sqrt(1 - zeta^2)), T_p = pi / w_d, T_r(0-100 %) = (pi - acos zeta) / w_d)."""
    zeta, amp, dt = 0.4, 0.1, 1e-3
    t, y, wd, phi = _second_order(zeta=zeta, amp=amp, dt=dt)
    rd = S.readings(t, y, amp, 1.0)
    po = 100 * np.exp(-zeta * np.pi / np.sqrt(1 - zeta**2))
    assert rd["po_pct"]["(peak - final) / final [ours]"] == pytest.approx(po, rel=1e-3)
    # settled by the pulse's end: both normalisations agree
    assert rd["po_pct"]["(peak - A) / A"] == pytest.approx(rd["po_pct"]["(peak - final) / final [ours]"],
                                                           rel=1e-6)
    assert abs(rd["t_peak"]["global maximum [ours]"] - np.pi / wd) <= dt
    assert abs(rd["t_peak"]["first local peak"] - np.pi / wd) <= dt
    assert abs(rd["settling_time"]["rise time 0-100 %"] - (np.pi - phi) / wd) <= dt
    ts = rd["settling_time"]
    assert ts["2 % band, first entry"] <= ts["2 % band, for good [ours]"]
    assert ts["5 % band, for good"] <= ts["2 % band, for good [ours]"]
    # after the pulse the response decays back to 0 within the record
    assert rd["e_ss"]["|r| at record end (after the pulse)"] < 1e-3 * amp


def test_a_cut_window_has_no_after_pulse_readings():
    """Cutting a 1 s pulse's record at 0.5 s leaves no "after the pulse" data (it was still on)."""
    t, y, *_ = _second_order()
    rd = S.readings(t, y, 0.1, 0.5, run_length=1.0)
    assert np.isnan(rd["e_ss"]["|r| at record end (after the pulse)"])
    assert np.isnan(rd["e_ss"]["A - |r| at record end"])
    assert np.isfinite(rd["e_ss"]["|A - final| at pulse end [ours]"])


def test_one_factor_is_scale_invariant():
    """Scaling ours by c divides the best factor by c and keeps the count; proportional data
    are all explained by one factor."""
    rng = np.random.default_rng(0)
    paper = rng.uniform(0.01, 1.0, 6)
    ours = paper * rng.lognormal(0.0, 1.0, 6)
    f, n = S.one_factor(paper, ours)
    f2, n2 = S.one_factor(paper, ours * 1000.0)
    assert n2 == n and f2 == pytest.approx(f / 1000.0, rel=1e-12)
    assert S.one_factor(paper, paper / 57.3) == (pytest.approx(57.3), 6)
    assert S.one_factor(paper, np.full(6, np.nan)) == (pytest.approx(np.nan, nan_ok=True), 0)


def test_orderings_of_the_paper_itself_and_swapped():
    """The paper's own values hold all its direction claims; FO and PID swapped hold none."""
    paper = {(p, jm, c): v for p, tab in S.PAPER.items() for (jm, c), v in tab.items()}
    o = S.orderings(paper)
    assert o["claims"] + o["ties"] == 24 and o["held"] == o["claims"] > 0
    swapped = {(p, jm, {"fo": "pdpi", "pdpi": "fo"}[c]): v for (p, jm, c), v in paper.items()}
    assert S.orderings(swapped)["held"] == 0


def test_smoothed_pulse_is_a_continuous_first_order_lag():
    """The study's smoothed pulse is continuous at the pulse's ends and reaches the amplitude."""
    env = S.SmoothPulseEnv(controller="fo", joint_model="ideal", pulse="position",
                           pulse_start=0.1, pulse_length=0.2, duration=0.4)
    env.reset(seed=0)
    y0 = env.reference(0.0)[0]
    eps = 1e-9
    for edge in (0.1, 0.3):
        assert env.reference(edge - eps)[0] == pytest.approx(env.reference(edge + eps)[0], abs=1e-6)
    assert env.reference(0.1 + 10 * env.tau)[0] - y0 == pytest.approx(0.1 * (1 - np.exp(-10)), rel=1e-9)
