"""The CDPR studies (fo_envs/envs/cdpr/studies.py, docs/cdpr.md "Open discrepancies, tested"):
the mirror symmetry of the frame, and the impulse and path readings on known signals."""

import numpy as np
import pytest

from fo_envs.envs.cdpr import studies


@pytest.fixture(scope="module")
def mirrored_pair():
    """Cable 1 breaking from the paper's start and cable 2 from the mirrored start, anchors exactly
    symmetric, up to 0.1 s past cable 3's first catch (0.53 s)."""
    kw = dict(anchors=studies.SYMMETRIC_ANCHORS, duration=0.65)
    a = studies.episode(broken_cable=1, **kw)[1]
    b = studies.episode(broken_cable=2, start=studies.mirrored(studies.PAPER_START), **kw)[1]
    return a, b


def test_symmetric_frame_gives_the_mirrored_episode(mirrored_pair):
    # x -> -x with cables 1 <-> 2, 3 <-> 4: the model, the APD, the NMPC and the hold must have no
    # hidden left-right preference; only float rounding may differ (through the slack catch too)
    g = studies.mirror_gap(*mirrored_pair)
    assert g["until_s"] > 0.6
    assert g["position_m"] < 1e-9 and g["velocity_m_s"] < 1e-7
    assert g["force_N"] < 1e-5 and g["drum_rad_s"] < 1e-5


def test_mirror_gap_sees_an_unmirrored_episode(mirrored_pair):
    a, _ = mirrored_pair
    g = studies.mirror_gap(a, a)  # an asymmetric episode against itself is not its own mirror image
    assert g["position_m"] > 0.1 and g["force_N"] > 10.0


def test_impulses_finds_each_return_into_tension():
    t = np.arange(0.0, 1.0, 1e-3)
    f = np.zeros_like(t)
    f[100:300] = 50.0
    f[400:420] = np.hanning(20) * 200.0  # a 20 ms impulse peaking near 200 N
    f[600:900] = 80.0
    imp = studies.impulses(t, f, t_from=0.05)
    assert [round(i[0], 3) for i in imp] == [0.1, 0.401, 0.6]  # the first taut sample of each
    assert imp[1][1] == pytest.approx(f[400:420].max())
    assert imp[0][3] == pytest.approx(0.2, abs=2e-3)  # above half its peak for 200 ms


def test_path_ratios_on_a_straight_path():
    r = np.column_stack([np.linspace(0.0, 0.4, 50), np.linspace(0.5, 0.3, 50)])
    d = studies.path_ratios(r, (0.0, 0.5))
    assert d["net"] == pytest.approx(2.0) and d["extent"] == pytest.approx(2.0)
    assert d["travelled"] == pytest.approx(2.0)
