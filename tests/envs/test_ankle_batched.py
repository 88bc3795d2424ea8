"""The batched ankle (fo_envs.envs.ankle.batched): the native vector env's batches step N CABLEankle envs
at once, and every env of the batch is the single env of its seed, bit for bit, in every field of every
step (observations, rewards, flags, the whole infos, the state an env shows afterwards)."""

from __future__ import annotations

from functools import partial

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from fo_envs.envs.ankle import batched as B
from fo_envs.envs.ankle.batched import CableAnkleRehabBatch
from fo_envs.envs.ankle.env import FlexionExercise, Patient
from fo_envs.envs.ankle.model import (
    AnkleGeometry,
    angles_from_rotation,
    rotation,
    rotation_and_rate_matrix,
)
from fo_envs.registry import register_all
from tests.envs.batched_checks import (
    bits_equal,
    check_fallback,
    run_equal_ends,
    step_equal,
    steps_equal,
    vector_and_sync,
)

register_all()

ID = "fo_envs/CableAnkleRehab-v0"
SHORT = FlexionExercise(amplitude_deg=-20.0, t_move=0.3, t_hold=0.2)  # 50 steps
#: short episodes (the benchmark's drawn move time is 5-12 s: at 10 Hz 52-122 steps of 100 physics steps);
#: direct mode's strong actions leave the range of motion, ending episodes early while the others go on
FAST = dict(control_dt=0.1, physics_dt=1e-3, exercise=FlexionExercise(t_hold=0.2))
CASES = {
    "paper": dict(exercise=SHORT),
    "paper, direct": dict(exercise=SHORT, action_mode="direct"),
    "benchmark": dict(task="benchmark", **FAST),
    "benchmark, direct": dict(task="benchmark", action_mode="direct", **FAST),
    "resistive, noise": dict(mode="resistive", exercise=SHORT, sensor_noise_std=2e-5),
    "cooperative, benchmark": dict(mode="cooperative", task="benchmark", **FAST),
}


_pair = partial(vector_and_sync, ID)  # (n, autoreset mode, **keywords)


_run_equal = run_equal_ends


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("autoreset", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_batch_equals_single_envs(case, autoreset):
    native, sync = _pair(3, autoreset, **CASES[case])
    try:
        batch = native.unwrapped._batches[0].venv
        assert batch.batched is CableAnkleRehabBatch
        ended = _run_equal(native, sync, 110, seed=3)
        assert ended >= 2, "the run should cross episode ends"
    finally:
        native.close()
        sync.close()


def _push(t, phi, phi_exercise):
    """A patient that is not a ``Patient`` (the env calls it; so does the batch, per env)."""
    return [0.0, 0.2 + 0.1 * np.sin(7.0 * t) + 0.5 * (phi_exercise - phi), 0.0]


#: keywords whose work the batch hands to each env: the printed geometry's poses without force closure
#: (the plan's linear program), a passive stiffness (SciPy's rotation vector), a patient with every
#: disturbance, no feed-forward, a narrower range of motion that does not end the episode
RARER = {
    "printed geometry": dict(geometry="printed", exercise=SHORT),
    "stiffness, no feed-forward": dict(ankle_stiffness=0.2, feedforward=False, terminate_on_rom=False,
                                       exercise=SHORT, action_mode="direct"),
    "a patient function": dict(patient=_push, exercise=SHORT, mode="resistive"),
    "patient, rom": dict(patient=Patient(moment=(0.01, 0.1, 0.0), intent_gain=2.0, tremor_amplitude=0.05,
                                         spasm_time=0.1, spasm_moment=0.3), exercise=SHORT,
                         rom_deg={"phi": (-30, 10), "theta": (-5, 5), "alpha": (-5, 5)}),
}


@pytest.mark.parametrize("case", list(RARER))
def test_rarer_keywords(case):
    native, sync = _pair(3, **RARER[case])
    try:
        assert native.unwrapped._batches[0].venv.batched is CableAnkleRehabBatch
        assert _run_equal(native, sync, 60, seed=5) >= 2
    finally:
        native.close()
        sync.close()


def test_direct_actions_reach_the_limits_and_end_early():
    """Direct mode at full action: the commands sit on ``command_limit``; episodes end early (out of the
    range of motion) while the other envs go on, each ending step finished by the env itself."""
    native, sync = _pair(3, **CASES["paper, direct"])
    try:
        rng = np.random.default_rng(1)
        native.reset(seed=2)
        sync.reset(seed=2)
        early = saturated = 0
        for k in range(120):
            act = np.sign(rng.normal(size=native.action_space.shape)).astype(np.float32) * 3
            ra = step_equal(native, sync, act, f"step {k}")
            early += int(ra[2].sum())
            applied = np.array(native.get_attr("applied_command")) if k % 20 == 0 else None
            if applied is not None:
                saturated += int((np.abs(applied) == 0.05).any())  # command_scale at full action
        assert early >= 2 and saturated
    finally:
        native.close()
        sync.close()


def _assert_state_equal(native, sync):
    for name in ("time", "classical_command", "applied_command", "_cost_total", "_cost_sums", "rom_exit_time",
                 "_t_plan_prev", "_m_plan", "reference", "desired_cable_lengths"):
        for x, y in zip(native.get_attr(name), sync.get_attr(name), strict=True):
            if callable(x):
                x, y = x(), y()
            if isinstance(x, dict):
                assert x == y, name
            else:
                bits_equal(np.asarray(x, dtype=float) if x is not None else np.nan,
                            np.asarray(y, dtype=float) if y is not None else np.nan, name)
    for name in ("measurement", "safety"):
        for x, y in zip(native.get_attr(name), sync.get_attr(name), strict=True):
            assert type(x) is type(y)
            for f in x._fields:
                a, b = getattr(x, f), getattr(y, f)
                assert type(a) is type(b), (name, f)
                bits_equal(a, b, f"{name}.{f}")
    for x, y in zip(native.get_attr("pid"), sync.get_attr("pid"), strict=True):
        bits_equal(x.integral, y.integral, "pid.integral")
        bits_equal(x._prev, y._prev, "pid._prev")
    for x, y in zip(native.get_attr("admittance"), sync.get_attr("admittance"), strict=True):
        bits_equal(x.q, y.q, "admittance.q")
        bits_equal(x.rate, y.rate, "admittance.rate")
    for x, y in zip(native.get_attr("mj_data"), sync.get_attr("mj_data"), strict=True):
        for f in ("qpos", "qvel", "act", "ctrl", "xfrc_applied", "cfrc_int", "actuator_force"):
            bits_equal(getattr(x, f), getattr(y, f), f"mj_data.{f}")
        assert x.time == y.time
    for x, y in zip(native.get_attr("metrics"), sync.get_attr("metrics"), strict=True):
        for p, q in zip(x.arrays(), y.arrays(), strict=True):
            bits_equal(p, q, "metrics")
    for x, y in zip(native.call("samples"), sync.call("samples"), strict=True):
        assert x.keys() == y.keys()
        for k in x:
            bits_equal(x[k], y[k], f"samples[{k!r}]")


@pytest.mark.parametrize("case", ["paper", "cooperative, benchmark"])
def test_state_seen_between_steps_and_set_attr(case):
    """Mid-episode, an env's attributes (MuJoCo state, the PID's and the plan's memory, the latest
    measurement, metrics and samples) are the single env's; set_attr changes what the next steps
    compute, as it does for the single envs."""
    native, sync = _pair(3, **CASES[case])
    try:
        _run_equal(native, sync, 23, seed=4, scale=0.5)
        _assert_state_equal(native, sync)
        for venv in (native, sync):
            venv.set_attr("effort_weight", [0.5, 1.0, 2.0])
            venv.set_attr("extra_patient_moment", [np.zeros(3), np.array([0.0, 0.3, 0.0]), np.zeros(3)])
        rng = np.random.default_rng(9)  # through an episode's end, from the changed state
        steps_equal(native, sync, 12, rng)
        _assert_state_equal(native, sync)
        steps_equal(native, sync, 28, rng)
    finally:
        native.close()
        sync.close()


def test_a_diverging_env_ends_alone():
    """A patient moment beyond MuJoCo's bound on one env: that env's step diverges (the base's check,
    per env), the others go on, every field as the single envs give it."""
    native, sync = _pair(3, exercise=SHORT)
    try:
        _run_equal(native, sync, 5, seed=0)
        for venv in (native, sync):
            venv.set_attr("extra_patient_moment", [np.zeros(3), np.array([0.0, 1e11, 0.0]), np.zeros(3)])
        ra = step_equal(native, sync, np.zeros(native.action_space.shape, np.float32), "diverging step")
        assert ra[2].tolist() == [False, True, False] and ra[4]["diverged"][1]
        for venv in (native, sync):
            venv.set_attr("extra_patient_moment", [np.zeros(3)] * 3)
        for k in range(10):
            step_equal(native, sync, np.zeros(native.action_space.shape, np.float32), f"step {k}")
    finally:
        native.close()
        sync.close()


def test_keywords_it_does_not_cover_step_env_by_env():
    check_fallback(ID, CableAnkleRehabBatch, [dict(action_delay=1)], 60,
                   exercise=SHORT)


def test_stacked_model_functions_are_the_models_row_by_row():
    """The stacked kinematics and statics against the model's own functions, on random poses and
    moments (every entry's bits): stacked matmul and LAPACK gufuncs make the env's call per item."""
    rng = np.random.default_rng(0)
    geom = AnkleGeometry.named("corrected")
    k = 300
    q = np.radians(rng.uniform([-50, -12, -10], [20, 12, 10], (k, 3)))
    m = rng.normal(0.0, 0.3, (k, 3))
    r, e = B.rotations(q, rate=True)
    for i in range(k):
        ri, ei = rotation_and_rate_matrix(q[i])
        bits_equal(r[i], ri, "rotation_and_rate_matrix")
        bits_equal(r[i], rotation(*q[i]), "rotation")
        bits_equal(e[i], ei, "rate matrix")
    bits_equal(B.angles_from_rotations(r), np.array([angles_from_rotation(x) for x in r]), "angles")
    foot, shank = np.stack([geom.foot_points] * k), np.stack([geom.shank_points] * k)
    a, b = geom.shank_points, geom.foot_points
    const = np.stack([(a * a).sum(1) + (b * b).sum(1)] * k)
    lengths = np.array([geom.cable_lengths(x) for x in r])
    bits_equal(B.cable_lengths(const, shank, foot, r), lengths, "cable_lengths")
    pt, qt = B.structure_matrices(foot, shank, r)
    f, mm = B.external_wrenches(np.stack([geom.foot_com] * k), np.full(k, geom.foot_mass), np.zeros(k), r, m)
    out, feasible = B.statics(pt, qt, f, mm, np.full(k, 2.0))
    assert feasible.sum() > k // 2
    for i in range(k):
        p1, q1 = geom.structure_matrices(r[i])
        bits_equal(pt[i], p1, "P^T")
        assert pt[i].strides == p1.strides and qt[i].strides == q1.strides  # BLAS's path on them
        bits_equal(qt[i], q1, "Q^T")
        f1, m1 = geom.gravity_wrench(r[i])
        bits_equal(f[i], f1, "F_ext")
        bits_equal(mm[i], m1 + m[i] + np.zeros(3), "M_ext")
        if feasible[i]:
            ref = geom.statics(r[i], f1, m1 + m[i] + np.zeros(3), 2.0)
            assert ref["feasible"]
            for key in ("tensions", "reaction", "ankle_load", "moment_residual"):
                bits_equal(out[key][i], ref[key], key)
