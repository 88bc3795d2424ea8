"""`fo-envs reproduce`: progress and MuJoCo's warnings on stderr, in words; stdout holds the results."""

import json
import sys
import types

import mujoco
import numpy as np

from fo_envs import reproduce

XML = """<mujoco><worldbody><body><joint name="x" type="slide"/><geom size="0.1"/></body></worldbody>
<actuator><motor joint="x"/></actuator></mujoco>"""


def _toy_scenario(monkeypatch):
    """A scenario whose run makes MuJoCo warn (a discarded control), as an unstable case does."""
    def run(as_json, out_dir, quick):
        m = mujoco.MjModel.from_xml_string(XML)
        d = mujoco.MjData(m)
        d.ctrl[:] = 1e11
        mujoco.mj_step(m, d)
        return {"scenario": "toy", "value": 1.5}

    monkeypatch.setitem(sys.modules, "toy_reproduce", types.SimpleNamespace(run=run))
    monkeypatch.setitem(reproduce.SCENARIOS, "toy", "toy_reproduce")


def test_json_stays_pure_and_mujoco_warnings_are_reported_in_words(monkeypatch, capfd):
    _toy_scenario(monkeypatch)
    before = mujoco.get_mju_user_warning()
    reproduce.run("toy", as_json=True)
    out, err = capfd.readouterr()
    assert json.loads(out) == {"scenario": "toy", "value": 1.5}  # nothing else on stdout
    assert "reproduce toy: running" in err and "done in" in err
    assert "MuJoCo warned 1 time(s)" in err and "CTRL" in err and "diverged" in err
    assert mujoco.get_mju_user_warning() is before  # the handler is restored


def test_scara_unstable_corner_is_named():
    """The corner d = 6000, hd = 17000 of Figure 6 diverges (docs/scara.md)."""
    from fo_envs.envs.scara.reproduce import ice_ise_maps

    ice, ise = ice_ise_maps(np.array([6000.0]), np.array([17000.0]), progress=False)
    assert np.isnan(ice[0, 0]) and np.isnan(ise[0, 0])


def test_scara_report_unstable_words(capsys):
    from fo_envs.envs.scara.reproduce import report_unstable

    report_unstable("Figure 6 grid", [(6000.0, 17000.0)])
    report_unstable("Figure 7 line", [])
    out, err = capsys.readouterr()
    assert out == ""
    assert "Figure 6 grid" in err and "(d_xyz = 6000, hd_xyz = 17000)" in err and "docs/scara.md" in err
    assert "Figure 7" not in err
