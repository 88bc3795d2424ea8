"""The two-agent CABLEankle ParallelEnv (device + patient muscles)."""

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from fo_envs.core.contract import UnknownOptionWarning
from fo_envs.envs.ankle.env import CableAnkleRehabEnv, FlexionExercise, Patient
from fo_envs.multiagent.ankle import CableAnkleDevicePatientEnv

SHORT = FlexionExercise(t_move=1.0, t_hold=0.5)


def _api_test(env, num_cycles):
    """PettingZoo's ``parallel_api_test``, unmodified. Its first call, ``reset(options={"options": 1})``,
    checks that reset takes options: the unknown key is ignored with a warning naming it."""
    with pytest.warns(UnknownOptionWarning, match=r"CableAnkleDevicePatientEnv.reset\(\) ignores an unknown "
                                                  r"reset option 'options'; valid: patient_moment"):
        parallel_api_test(env, num_cycles=num_cycles)


@pytest.mark.parametrize("mode", ["cooperative", "resistive"])
def test_parallel_api(mode):
    _api_test(CableAnkleDevicePatientEnv(mode=mode, exercise=SHORT), num_cycles=200)


def test_zero_patient_and_device_equal_the_single_agent_env_without_patient():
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
    _api_test(par, num_cycles=100)


# ---- keywords and reset options: the contract's declarations (issue 15) -----------------------------
@pytest.mark.parametrize("kwargs, error, match", [
    (dict(patient_scale=(0.2, float("nan"), 0.2)), ValueError, r"patient_scale must be finite and > 0"),
    (dict(patient_scale=(0.2, 0.5)), ValueError,
     r"^patient_scale must be 3 values or one, each finite and > 0 N m, got \(0.2, 0.5\) \(2 values\)$"),
    (dict(patient_scale=0.0), ValueError, r"patient_scale must be finite and > 0"),
    (dict(patient_scale="0.5"), TypeError, r"patient_scale must be a sequence of 3 values"),
    (dict(patient_effort_weight=-1.0), ValueError, r"patient_effort_weight must be finite and >= 0"),
    (dict(patient_effort_weight=True), TypeError, r"patient_effort_weight must be a real number"),
    # the single-agent env's keywords, checked here by the same declarations
    (dict(mode="assistive"), ValueError, r"mode.*valid: 'passive', 'resistive', 'cooperative'"),
    (dict(kp=float("inf")), ValueError, r"kp must be finite and >= 0"),
    (dict(residual_scale=(0.01, 0.01)), ValueError, r"residual_scale must be 4 values"),
    (dict(patient="x"), TypeError, r"patient must be a Callable, or None, got 'x'"),
    (dict(patient_scal=0.3), TypeError, r"CableAnkleDevicePatientEnv got an unknown keyword argument "
                                        r"'patient_scal' \(did you mean 'patient_scale'\?\)"),
    (dict(controler="pid"), TypeError, r"CableAnkleDevicePatientEnv got an unknown keyword argument "
                                       r"'controler' \(did you mean 'controller'\?\)"),
])
def test_bad_keywords_are_refused_at_construction_naming_them(kwargs, error, match):
    with pytest.raises(error, match=match):
        CableAnkleDevicePatientEnv(**kwargs)


def test_keywords_are_declared_and_keyword_only():
    import inspect

    from fo_envs.multiagent.ankle import OWN_PARAMS

    sig = inspect.signature(CableAnkleDevicePatientEnv)
    assert all(p.kind is inspect.Parameter.KEYWORD_ONLY for p in sig.parameters.values())
    assert set(sig.parameters) == {p.name for p in CableAnkleRehabEnv.params} | {p.name for p in OWN_PARAMS}
    assert sig.parameters["mode"].default == "cooperative" and sig.parameters["patient"].default == Patient()
    with pytest.raises(TypeError):
        CableAnkleDevicePatientEnv("resistive")
    env = CableAnkleDevicePatientEnv(patient_scale=0.3, exercise=SHORT)  # one value for x, y, z
    assert env.patient_scale.tolist() == [0.3, 0.3, 0.3] and env.env.mode == "cooperative"


@pytest.mark.parametrize("options, error, match", [
    ({"patient_moment": [0.0, 0.5]}, ValueError,
     r"^patient_moment must be 3 values each finite in N m, or None, got \[0.0, 0.5\] \(2 values\)$"),
    ({"patient_moment": [0.0, float("nan"), 0.0]}, ValueError, r"patient_moment must be finite"),
    ({"patient_moment": 0.5}, TypeError, r"patient_moment must be a sequence of 3 values"),
    ([0.0, 0.5, 0.0], ValueError, r"reset options must be a dict or None"),
])
def test_reset_options_are_checked(options, error, match):
    env = CableAnkleDevicePatientEnv(mode="resistive", exercise=SHORT)
    with pytest.raises(error, match=match):
        env.reset(seed=0, options=options)
    env.reset(seed=0, options={"patient_moment": (0.0, 0.3, 0.0)})
    assert env.env.extra_patient_moment.tolist() == [0.0, 0.3, 0.0]
    env.reset(seed=0)  # the default: the prescribed resistance
    assert env.env.extra_patient_moment.tolist() == [0.0, 0.5, 0.0]


def test_an_unknown_reset_option_is_ignored_with_a_warning_naming_it_and_the_closest_one():
    """PettingZoo lets reset take options an env does not know (its API test passes one): a
    misspelt key is not applied, and the warning says so and what was meant."""
    env = CableAnkleDevicePatientEnv(mode="resistive", exercise=SHORT)
    with pytest.warns(UnknownOptionWarning, match=r"^CableAnkleDevicePatientEnv.reset\(\) ignores an unknown "
                      r"reset option 'patient_momnet' \(did you mean 'patient_moment'\?\); "
                      r"valid: patient_moment$"):
        obs, _ = env.reset(seed=0, options={"patient_momnet": [0.0, 0.3, 0.0]})
    assert env.env.extra_patient_moment.tolist() == [0.0, 0.5, 0.0]  # the default, not the misspelt one
    np.testing.assert_array_equal(obs["device"], env.reset(seed=0)[0]["device"])
    with pytest.raises(ValueError, match="patient_moment must be finite"):  # a known one is still checked
        env.reset(seed=0, options={"patient_moment": [0.0, float("nan"), 0.0]})
