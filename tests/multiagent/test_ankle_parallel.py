"""The two-agent CABLEankle ParallelEnv (device + patient muscles)."""

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from fo_envs.envs.ankle.env import CableAnkleRehabEnv, FlexionExercise
from fo_envs.multiagent.ankle import CableAnkleDevicePatientEnv

SHORT = FlexionExercise(t_move=1.0, t_hold=0.5)


@pytest.mark.parametrize("mode", ["cooperative", "resistive"])
def test_parallel_api(mode):
    parallel_api_test(CableAnkleDevicePatientEnv(mode=mode, exercise=SHORT), num_cycles=200)


def test_zero_patient_and_device_equal_the_single_agent_env_without_patient():
    from fo_envs.envs.ankle.env import Patient

    ma = CableAnkleDevicePatientEnv(mode="resistive", exercise=SHORT)
    sa = CableAnkleRehabEnv(mode="resistive", exercise=SHORT, patient=Patient())
    sa.resistance_moment = ma.env.resistance_moment.copy()
    obs, _ = ma.reset(seed=0, options={"patient_moment": np.zeros(3)})
    o, _ = sa.reset(seed=0)
    np.testing.assert_array_equal(obs["device"], o)
    for _ in range(60):
        obs, rew, *_ = ma.step({"device": np.zeros(4), "patient": np.zeros(3)})
        o, r, *_ = sa.step(np.zeros(4))
        np.testing.assert_array_equal(obs["device"], o)
        assert rew["device"] == r


def test_patient_pushing_is_the_resistive_case():
    """The patient agent pushing 0.5 N m about y is the paper's resistive case."""
    ma = CableAnkleDevicePatientEnv(mode="resistive", exercise=SHORT)
    sa = CableAnkleRehabEnv(mode="resistive", exercise=SHORT)
    obs, _ = ma.reset(seed=0)
    sa.reset(seed=0)
    for _ in range(60):
        obs, rew, *_ = ma.step({"device": np.zeros(4), "patient": np.array([0.0, 1.0, 0.0])})
        o, r, *_ = sa.step(np.zeros(4))
    np.testing.assert_allclose(obs["patient"], o, rtol=1e-9, atol=1e-9)
    assert rew["patient"] > -1e-3  # the prescribed resistance, on the exercise


def test_bad_patient_action():
    ma = CableAnkleDevicePatientEnv(exercise=SHORT)
    ma.reset(seed=0)
    with pytest.raises(ValueError, match="patient action must have shape"):
        ma.step({"device": np.zeros(4), "patient": np.zeros(2)})
    with pytest.raises(ValueError, match="finite"):
        ma.step({"device": np.zeros(4), "patient": np.full(3, np.nan)})
    with pytest.raises(ValueError, match="missing"):
        ma.step({"device": np.zeros(4)})


def test_missing_and_unknown_agents_are_the_same_clear_error():
    ma = CableAnkleDevicePatientEnv(exercise=SHORT)
    with pytest.raises(RuntimeError, match=r"call reset\(\)"):
        ma.step({"device": np.zeros(4), "patient": np.zeros(3)})
    ma.reset(seed=0)
    with pytest.raises(ValueError, match=r"live agents \['device', 'patient'\].*missing: \['patient'\]"):
        ma.step({"device": np.zeros(4)})
    # a misspelt agent was silently ignored
    with pytest.raises(ValueError, match=r"not live \(unknown or departed\): \['patinet'\]"):
        ma.step({"device": np.zeros(4), "patient": np.zeros(3), "patinet": np.ones(3)})
    with pytest.raises(ValueError, match=r"missing: \['patient'\]; not live .*\['patinet'\]"):
        ma.step({"device": np.zeros(4), "patinet": np.ones(3)})
    with pytest.raises(ValueError, match="must be a dict"):
        ma.step([np.zeros(4), np.zeros(3)])


@pytest.mark.parametrize("mode", ["cooperative", "resistive"])
def test_benchmark_task_draws_the_exercise_and_plant_and_keeps_the_patient_agent(mode):
    """task='benchmark' passes through: the exercise and the plant are drawn by seed; the patient
    agent stays the muscles (no drawn moment profile on top of it)."""
    par = CableAnkleDevicePatientEnv(mode=mode, exercise=SHORT, task="benchmark")
    _, infos = par.reset(seed=300_000_000)
    cond = infos["device"]["conditions"]
    assert set(cond) == {"amplitude_deg", "t_move", "foot_mass", "ankle_stiffness"}
    assert par.env.exercise.t_move == cond["t_move"] and par.env.exercise.t_hold == SHORT.t_hold
    assert par.reset(seed=300_000_000)[1]["patient"]["conditions"] == cond
    assert par.env.patient(1.0, 0.0, -0.5).tolist() == [0.0, 0.0, 0.0]  # no drawn moment
    parallel_api_test(par, num_cycles=100)
