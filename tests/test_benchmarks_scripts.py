"""benchmarks/batched_leads.py runs (tiny counts; its timings are never asserted) and holds its one
invariant: axis 0 of N inertial axes in one MuJoCo model is the single model's axis, bit for bit."""

import importlib.util
from pathlib import Path

import pytest

from fo_envs.registry import register_all

PATH = Path(__file__).resolve().parent.parent / "benchmarks" / "batched_leads.py"


@pytest.fixture(scope="module")
def leads():
    spec = importlib.util.spec_from_file_location("batched_leads", PATH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    register_all()
    return module


def test_replicated_axes_are_the_single_axis(leads):
    out = leads.physics(4, steps=2, rounds=1)
    assert out["axis0_bit_identical"] is True
    assert out["one_axis_us"] > 0 and out["n_axes_us"] > 0


def test_controller_and_bound_report(leads):
    co = leads.controller(4, steps=2, rounds=1)
    assert set(co) == {"one_channel_us", "n_channels_us", "bit_identical_per_channel",
                       "first_differing_sample"}
    b = leads.bound("fo_envs/InertialAxis-v0", steps=3, rounds=1)
    assert b["ratio"] == pytest.approx(b["bare_physics_us"] / b["env_us"])
    assert b["bound"] == pytest.approx(b["bare_physics_us"] / b["constant_hooks_us"])


def test_main_prints_the_three_parts(leads, capsys):
    args = ["--n", "2", "--steps", "2", "--rounds", "1", "--bound", "fo_envs/InertialAxis-v0"]
    assert leads.main(args) == 0
    out = capsys.readouterr().out
    assert out.startswith("physics: ") and "\ncontroller: " in out
    assert "\nbound: fo_envs/InertialAxis-v0" in out
    with pytest.raises(SystemExit):
        leads.main(["--n", "0"])
