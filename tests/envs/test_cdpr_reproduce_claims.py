"""How the CDPR reproduction reads the paper's claims (issue 17; docs/cdpr.md, "Open
discrepancies, tested"): timing maxima on CPU time, the APD's drum speed while falling, the
10-iteration variant's impulse as a direction."""

import numpy as np
import pytest

from fo_envs.envs.cdpr import reproduce, studies


def _timing(wall_max_us: float, cpu_max_us: float) -> dict:
    one = {"mean_us": 300.0, "p99_us": 900.0, "max_us": wall_max_us, "min_us": 20.0, "n": 10,
           "over_budget": 3, "cpu_mean_us": 250.0, "cpu_p99_us": 800.0, "cpu_max_us": cpu_max_us}
    return {"daqp": dict(one), "slsqp": dict(one),
            "slsqp10": dict(one, cost_above_daqp_max=3.4e-5, cost_above_daqp_mean=1e-7)}


def test_timing_maxima_are_claimed_on_cpu_time_with_the_wall_time_beside():
    # a loaded machine: the wall maximum over the paper's 25 ms, the CPU maximum far below it
    rows = {r["quantity"]: r for r in reproduce.timing_rows(_timing(32_300.0, 380.0), (14.2, 9.0, 7.5))}
    for solver in ("DAQP", "SLSQP"):
        cpu, wall = rows[f"NMPC cycle max, CPU ({solver})"], rows[f"NMPC cycle max, wall ({solver})"]
        assert cpu["claim"] == "upper_bound" and cpu["paper"] == 25.0
        assert cpu["ours"] == pytest.approx(0.38) and cpu["holds"] is True
        assert "thread_time_ns" in cpu["note"] and "dedicated machine" in cpu["note"]
        assert wall["claim"] == "info" and wall["ours"] == pytest.approx(32.3) and wall["holds"] is None
        assert "load average 14.2 / 9.0 / 7.5" in wall["note"]
    # a CPU time over the bound fails the claim
    over = {r["quantity"]: r for r in reproduce.timing_rows(_timing(30_000.0, 26_000.0), (0.5, 0.5, 0.5))}
    assert over["NMPC cycle max, CPU (DAQP)"]["holds"] is False


@pytest.mark.parametrize("d3, holds", [(17.0, True), (-0.38, False)])
def test_ten_iteration_impulse_is_a_direction_with_its_size_and_cost_gap_beside(d3, holds):
    base = {"f_peak_3": 262.9, "crash": 0.0, "time_to_stop": 1.655, "break_time": 0.25}
    m10 = dict(base, f_peak_3=262.9 + d3)
    rows = {r["quantity"]: r for r in reproduce.slsqp10_rows(m10, base, _timing(1.0, 1.0))}
    claim = rows["cable 3 peak higher than default NMPC's"]
    assert claim["claim"] == "direction" and claim["paper"] == 1.0 and claim["holds"] is holds
    size = rows["cable 3 peak minus default NMPC's"]
    assert size["claim"] == "info" and size["ours"] == pytest.approx(d3)
    assert "max 3.4e-05" in size["note"] and "roughly 30 N" in size["note"]


def _drum_log():
    t = np.arange(0.0, 1.0, 1e-3)
    dtheta = np.zeros((t.size, 4))
    dtheta[:, 0] = np.where((t > 0.25) & (t < 0.5), 31.0, 0.0)  # the free drum while falling
    dtheta[(t > 0.55) & (t < 0.56), 1] = -47.0  # a spike after the catch
    return {"t": t, "dtheta": dtheta}


def test_drum_speed_while_falling_stops_at_the_catch():
    d = studies.drum_speeds(_drum_log(), 0.25, 0.54)
    assert max(v["peak_falling"] for v in d.values()) == 31.0
    assert max(v["peak"] for v in d.values()) == 47.0
    # no catch (nan from first_catch): the whole post-failure episode is the fall
    d = studies.drum_speeds(_drum_log(), 0.25, float("nan"))
    assert max(v["peak_falling"] for v in d.values()) == 47.0
