"""The SCARA discrepancy studies (fo_envs/envs/scara/studies.py): each variant does what it says."""

import numpy as np
import pytest

from fo_envs.envs.scara.env import ScaraTrackingEnv
from fo_envs.envs.scara.studies import CycloidalGoReturn, StudyScara, score

SHORT = dict(t_stop=0.2)  # the paper's moves, shorter rests: 6 s episodes


def _episode(env):
    m = env.classical_episode()
    t, e, u = env.metrics.arrays()
    return m, e, u


def test_study_measurement_path_is_the_envs_own():
    """A vanishing encoder step takes the study's own measurement path, which must give the env's
    episode to round-off (so a variant's effect is the variant's, not a re-implementation's)."""
    _, e0, u0 = _episode(ScaraTrackingEnv(controller="khd", **SHORT))
    _, e1, u1 = _episode(StudyScara(controller="khd", encoder_step=1e-15, **SHORT))
    np.testing.assert_allclose(e1, e0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(u1, u0, rtol=1e-9, atol=1e-9)


def test_encoder_and_filter_measurements():
    env = StudyScara(encoder_step=1e-3)
    theta = np.random.default_rng(0).uniform(-1, 1, (50, 4))
    seen = np.array([env.measure(th) for th in theta])
    assert np.abs(seen - theta).max() <= 0.5e-3 + 1e-15
    np.testing.assert_allclose(seen / 1e-3, np.round(seen / 1e-3), atol=1e-9)
    env = StudyScara(angle_filter_tau=0.01)  # first order: a step is followed as 1 - r^k
    env.measure(np.zeros(4))
    r = 0.01 / (0.01 + env.control_dt)
    for k in range(1, 6):
        np.testing.assert_allclose(env.measure(np.ones(4)), 1 - r**k, rtol=1e-12)
    with pytest.raises(ValueError, match="encoder_step"):
        StudyScara(encoder_step=-1.0)
    with pytest.raises(ValueError, match="setpoint_profile"):
        StudyScara(setpoint_profile="quintic")


def test_cycloidal_profile_is_consistent():
    """Position, velocity and acceleration are each other's derivatives; rest at the ends."""
    sp = CycloidalGoReturn(np.zeros(4), [np.array([0.15, 0.0, 0.0, 0.0])], 0.3, 1.0, 0.2)
    h = 1e-6
    for t in np.linspace(0.01, 0.29, 15):
        x, v, a = sp(t)
        np.testing.assert_allclose((sp(t + h)[0] - sp(t - h)[0]) / (2 * h), v, atol=1e-6)
        np.testing.assert_allclose((sp(t + h)[1] - sp(t - h)[1]) / (2 * h), a, atol=1e-4)
    np.testing.assert_allclose(sp(0.3)[0][0], 0.15, atol=1e-12)
    np.testing.assert_allclose(sp(0.3)[1], 0.0, atol=1e-12)
    np.testing.assert_allclose(sp(1.3 + 0.3)[0], 0.0, atol=1e-12)  # back at the start


def test_link6_offset_mirror_symmetry():
    """Link 6's c.o.m. moved off the joint-4 axis by +c or -c: the rotation is coupled in (tau_4 no
    longer zero), mirror-symmetrically (the same peak |tau_4| to 1 %), and the translation barely
    feels it (the parallelogram carries link 6 without rotating it)."""
    m0, _, _ = _episode(StudyScara(controller="kd", **SHORT))
    mp, _, up = _episode(StudyScara(controller="kd", link6_com_offset=0.02, **SHORT))
    assert m0["tau_4_max"] < 1e-9
    assert mp["tau_4_max"] > 0.1
    env = StudyScara(controller="kd", **SHORT)
    env.arm._ipos6 = env.arm._ipos6 + np.array([-0.02, 0.0, 0.0])
    mn, _, un = _episode(env)
    assert mn["tau_4_max"] == pytest.approx(mp["tau_4_max"], rel=0.01)
    assert np.abs(up[:, 3] + un[:, 3]).max() < 0.01 * mp["tau_4_max"]
    assert mp["e_max"] == pytest.approx(m0["e_max"], rel=0.01)


def test_rotor_inertia_adds_to_the_joint_mass_matrix():
    """joint_armature adds exactly its value to joints 1-3's diagonal of the mass matrix, and it
    survives reset (which resets the payload and calls mj_setConst)."""
    import mujoco

    def diag(env):
        env.reset(seed=0)
        m = np.zeros((env.arm.model.nv, env.arm.model.nv))
        mujoco.mj_fullM(env.arm.model, env.arm.data, m)
        return np.diag(m)[env.arm._vadr]

    added = diag(StudyScara(joint_armature=0.5)) - diag(StudyScara())
    np.testing.assert_allclose(added, [0.5, 0.5, 0.5, 0.0], atol=1e-12)


def test_score_of_a_diverged_variant():
    assert score({"KD": {"diverged": False}, "KHD": {"diverged": True}}) == {"diverged": ["KHD"]}
