"""CableAnkleRehab-v0: the three modes, the safety limits, bad input."""

import numpy as np
import pytest

from fo_envs.envs.ankle.env import CableAnkleRehabEnv, FlexionExercise, Patient

SHORT = FlexionExercise(amplitude_deg=-40.0, t_move=2.0, t_hold=0.5)


def _episode(env, action=None, seed=0):
    env.reset(seed=seed)
    a = np.zeros(4) if action is None else action
    total, terms = 0.0, {}
    while True:
        _, r, term, trunc, info = env.step(a)
        total += r
        for k, v in info["reward_terms"].items():
            terms[k] = terms.get(k, 0.0) + v
        if term or trunc:
            return info, total, terms, term


def test_passive_follows_the_exercise_with_taut_cables():
    env = CableAnkleRehabEnv(mode="passive", exercise=SHORT)
    info, _, _, term = _episode(env)
    m = info["metrics"]
    assert not term and not info["diverged"]
    assert np.degrees(m["e_max"]) < 0.1  # PID + cable-velocity feed-forward
    assert 0.0 < m["tension_min"] and m["tension_max"] < 90.0
    s = env.samples()
    assert np.degrees(s["angles"][-1, 0]) == pytest.approx(-40.0, abs=0.1)
    # MuJoCo's ankle load stays near eq. (7)'s at the reference (Section 5: within 1 N)
    assert m["ankle_load_dev_max"] < 1.0
    # the paper's limits hold: no cost (taut cables, load and tensions below their limits, in the ROM)
    assert m["cost"] == 0 and not m["violated"]
    assert set(m["cost_terms"]) == {"ankle_load", "tension_limit", "slack", "rom"}


def test_resistive_loads_the_ankle_more_than_passive():
    p = _episode(CableAnkleRehabEnv(mode="passive", exercise=SHORT))[0]["metrics"]
    r = _episode(CableAnkleRehabEnv(mode="resistive", exercise=SHORT))[0]["metrics"]
    assert r["ankle_load_mean"] > 2 * p["ankle_load_mean"]
    assert r["tension_max"] > p["tension_max"] and r["tension_max"] < 90.0
    assert r["ice"] > p["ice"]


def test_cooperative_follows_the_patient_intention():
    env = CableAnkleRehabEnv(mode="cooperative", exercise=SHORT)
    info, _, _, term = _episode(env)
    assert not term
    s = env.samples()
    assert s["reference"][-1, 0] < np.radians(-20.0)  # the admittance moved toward the exercise
    # without the patient's moment the cooperative device does not move
    still = CableAnkleRehabEnv(mode="cooperative", exercise=SHORT, patient=Patient())
    _episode(still)
    assert np.abs(still.samples()["angles"]).max() < np.radians(1.0)


def test_ankle_load_over_limit_is_penalized_and_timed():
    env = CableAnkleRehabEnv(mode="resistive", exercise=SHORT, ankle_load_limit=10.0)
    info, _, terms, _ = _episode(env)
    assert terms["ankle_load"] < 0.0 and info["metrics"]["time_over_limit"] > 0.0
    assert info["metrics"]["cost_terms"]["ankle_load"] > 0
    ok = CableAnkleRehabEnv(mode="resistive", exercise=SHORT)
    info, _, terms, _ = _episode(ok)
    assert terms["ankle_load"] == 0.0 and info["metrics"]["time_over_limit"] == 0.0
    assert info["metrics"]["cost"] == 0


def test_tension_over_limit_is_penalized():
    env = CableAnkleRehabEnv(mode="resistive", exercise=SHORT, tension_limit=15.0)
    info, _, terms, _ = _episode(env)
    assert terms["tension"] < 0.0
    cost = info["metrics"]["cost_terms"]
    assert cost["tension_limit"] > 0 and cost["ankle_load"] == 0


def test_leaving_the_range_of_motion_terminates_with_penalty():
    rom = {"phi": (-30.0, 20.0), "theta": (-12.0, 12.0), "alpha": (-10.0, 10.0)}
    env = CableAnkleRehabEnv(exercise=SHORT, rom_deg=rom)
    info, _, terms, term = _episode(env)
    assert term and info["rom_violation"] and terms["rom"] == -env.rom_penalty
    assert info["metrics"]["rom_violation"] and info["cost_terms"]["rom"] == 1.0
    env = CableAnkleRehabEnv(exercise=SHORT, rom_deg=rom, terminate_on_rom=False)
    info, _, terms, term = _episode(env)
    assert not term and terms["rom"] == -env.rom_penalty  # penalized once


def test_residual_zero_equals_direct_classical_command():
    a = CableAnkleRehabEnv(exercise=SHORT)
    b = CableAnkleRehabEnv(exercise=SHORT, action_mode="direct")
    a.reset(seed=0)
    b.reset(seed=0)
    for _ in range(50):
        oa, *_ = a.step(np.zeros(4))
        ob, *_ = b.step(b.classical_command / b.command_scale)
        np.testing.assert_allclose(oa, ob, rtol=1e-6, atol=1e-6)


def test_printed_geometry_is_available_and_slacks_in_resistive_mode():
    env = CableAnkleRehabEnv(geometry="printed", mode="resistive", exercise=SHORT)
    info, *_ = _episode(env)
    assert info["metrics"]["tension_min"] == 0.0  # no positive tensions hold 0.5 N m
    assert info["metrics"]["cost_terms"]["slack"] > 0


@pytest.mark.parametrize("kwargs, match", [
    ({"mode": "assistive"}, "valid: 'passive', 'resistive', 'cooperative'"),
    ({"geometry": "mirror"}, "valid: 'corrected', 'printed'"),
    ({"ankle_load_limit": 0.0}, "ankle_load_limit"),
    ({"tension_floor": -1.0}, "tension_floor"),
    ({"rom_deg": {"phi": (-50, 20)}}, "rom_deg"),
    ({"rom_deg": {"phi": (10, 20), "theta": (-12, 12), "alpha": (-10, 10)}}, "lower < 0 < upper"),
])
def test_bad_input_is_explained(kwargs, match):
    with pytest.raises(ValueError, match=match):
        CableAnkleRehabEnv(**kwargs)


def test_spasm_and_tremor_disturb_the_foot():
    calm = _episode(CableAnkleRehabEnv(exercise=SHORT))[0]["metrics"]
    spasm = CableAnkleRehabEnv(exercise=SHORT, patient=Patient(spasm_time=1.0, spasm_moment=1.5))
    m = _episode(spasm)[0]["metrics"]
    s = spasm.samples()
    during = (s["t"] >= 1.0) & (s["t"] < 1.3)
    np.testing.assert_allclose(s["patient_moment"][during, 1], 1.5)
    assert np.all(s["patient_moment"][~during, 1] == 0.0)
    assert m["ankle_load_max"] > calm["ankle_load_max"] + 5.0 and m["e_max"] > calm["e_max"]
    tremor = CableAnkleRehabEnv(exercise=SHORT, patient=Patient(tremor_amplitude=0.2, tremor_hz=5.0))
    _episode(tremor)
    assert np.abs(tremor.samples()["patient_moment"][:, 1]).max() == pytest.approx(0.2, rel=0.05)


# ---- the benchmark task, the options and the cost (issue 13) ---------------------------------------
def _rollout(env, seed, actions):
    obs, info = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        obs, _, term, trunc, _ = env.step(a)
        out.append(obs)
        if term or trunc:
            break
    return info, np.array(out)


def test_paper_task_keyword_and_zero_delay_give_the_default_episode():
    acts = [np.full(4, 0.5 * np.sin(0.3 * k)) for k in range(80)]
    _, ref = _rollout(CableAnkleRehabEnv(exercise=SHORT), 0, acts)
    info, same = _rollout(CableAnkleRehabEnv(exercise=SHORT, task="paper", action_delay=0), 0, acts)
    np.testing.assert_array_equal(ref, same)
    assert info["conditions"] == {}
    _, delayed = _rollout(CableAnkleRehabEnv(exercise=SHORT, action_delay=1), 0, acts)
    assert not np.array_equal(ref, delayed)


@pytest.mark.parametrize("mode", ["passive", "resistive", "cooperative"])
def test_benchmark_conditions_in_range_and_by_seed(mode):
    from fo_envs.envs.ankle import env as ankle_env

    env = CableAnkleRehabEnv(mode=mode, task="benchmark")
    ranges = {"amplitude_deg": ankle_env.BENCHMARK_AMPLITUDE_DEG, "t_move": ankle_env.BENCHMARK_T_MOVE,
              "foot_mass": ankle_env.BENCHMARK_FOOT_MASS, "ankle_stiffness": ankle_env.BENCHMARK_STIFFNESS,
              "tremor_amplitude": ankle_env.BENCHMARK_TREMOR, "tremor_hz": ankle_env.BENCHMARK_TREMOR_HZ,
              **{"passive": {"tone": ankle_env.BENCHMARK_TONE},
                 "resistive": {"push_share": ankle_env.BENCHMARK_PUSH_SHARE},
                 "cooperative": {"intent_gain": ankle_env.BENCHMARK_INTENT_GAIN}}[mode]}
    for s in range(200):
        c = env._scenario_sample_task(np.random.default_rng(s))
        assert set(c) == set(ranges)
        for k, (lo, hi) in ranges.items():
            assert lo <= c[k] <= hi, (k, c[k])
    acts = [np.zeros(4)] * 20
    a, obs_a = _rollout(env, 300_000_000, acts)
    b, obs_b = _rollout(env, 300_000_000, acts)
    c, _ = _rollout(env, 300_000_001, acts)
    assert a["conditions"] == b["conditions"] != c["conditions"]
    np.testing.assert_array_equal(obs_a, obs_b)
    # applied to the plant and the episode, and set again (or back to the defaults) on every reset
    cond, m = c["conditions"], env.mj_model
    assert m.body_mass[env.ankle.foot_body] == cond["foot_mass"]
    assert m.jnt_stiffness[env._ankle_joint] == cond["ankle_stiffness"]
    assert env.n_steps == round((cond["t_move"] + 2.0) / 0.01) and env.exercise.t_move == cond["t_move"]
    env.task = "paper"
    env.reset(seed=0)
    paper = CableAnkleRehabEnv(mode=mode)
    assert m.body_mass[env.ankle.foot_body] == paper.mj_model.body_mass[paper.ankle.foot_body] == 1.0
    assert m.jnt_stiffness[env._ankle_joint] == 0.0 and env.n_steps == paper.n_steps == 1000
    assert env.patient == paper.patient and env.exercise == paper.exercise


def test_benchmark_observation_holds_no_hidden_parameter():
    """Patients that differ only in stiffness and tremor start with the same observation (at
    phi = 0 neither acts): the observation carries measurements, not the parameters."""
    base = {"amplitude_deg": -30.0, "t_move": 6.0, "foot_mass": 1.0, "tremor_hz": 5.0, "tone": 0.1}
    runs = []
    for k, tremor in ((0.0, 0.0), (0.1, 0.05)):
        env = CableAnkleRehabEnv(task="benchmark")
        cond = {**base, "ankle_stiffness": k, "tremor_amplitude": tremor}
        env._scenario_sample_task = lambda rng, c=cond: c
        runs.append(_rollout(env, 0, [np.zeros(4)] * 30)[1])
    assert runs[0].shape == (31, 27)
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    assert not np.array_equal(runs[0][-1], runs[1][-1])  # then the patient acts on what is measured


def test_benchmark_task_needs_a_flexion_exercise():
    with pytest.raises(ValueError, match="exercise must be None or a FlexionExercise"):
        CableAnkleRehabEnv(task="benchmark", exercise=lambda t: (np.zeros(3), np.zeros(3)))


def test_check_env_on_the_benchmark_task():
    from gymnasium.utils.env_checker import check_env

    check_env(CableAnkleRehabEnv(task="benchmark"), skip_render_check=True)


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["passive", "resistive", "cooperative"])
def test_pid_does_not_diverge_on_the_test_seeds(mode):
    from fo_envs.core.seeds import test_seeds

    env = CableAnkleRehabEnv(mode=mode, task="benchmark")
    for seed in test_seeds(20):
        m = env.classical_episode(seed)
        assert not m["diverged"] and not m["rom_violation"], (seed, env.task_conditions)
