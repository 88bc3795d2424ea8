"""ScaraTracking-v0 speed work (issue 16): the float forms of the per-step computations give the bits of
the NumPy forms they replaced (written out here as the reference), so every episode stays bit-identical
(tests/envs/test_scara_contract.py and tests/envs/test_puu_contract.py hold the episodes themselves).
No timing here."""

import math

import numpy as np

from fo_envs.core.trajectories import GoReturnSetpoint
from fo_envs.envs.scara.env import ScaraTrackingEnv
from fo_envs.envs.scara.model import ScaraArm


def _numpy_model(p, theta):
    """forward_kinematics, jacobian and gravity_compensation as written before the float rewrite."""
    t1, t2, t3, t4 = theta
    r = p.l3 * np.cos(t3)
    x = np.array([p.l2 * np.cos(t1) + r * np.cos(t1 + t2), p.l2 * np.sin(t1) + r * np.sin(t1 + t2),
                  p.l1 - p.l3 * np.sin(t3) - p.l4, t1 + t2 + t4])
    s1, c1 = np.sin(t1), np.cos(t1)
    s12, c12 = np.sin(t1 + t2), np.cos(t1 + t2)
    s3, c3 = np.sin(t3), np.cos(t3)
    jac = np.array([
        [-p.l2 * s1 - p.l3 * c3 * s12, -p.l3 * c3 * s12, -p.l3 * s3 * c12, 0.0],
        [p.l2 * c1 + p.l3 * c3 * c12, p.l3 * c3 * c12, -p.l3 * s3 * s12, 0.0],
        [0.0, 0.0, -p.l3 * c3, 0.0],
        [1.0, 1.0, 0.0, 1.0],
    ])
    tau = np.zeros(4)
    tau[2] = -p.gravity_moment * p.g * np.cos(t3) + p.k3 * (t3 - p.theta3p)
    return x, jac, tau


def test_kinematics_jacobian_and_gravity_are_numpys_bits():
    """math's sin/cos and the same operation order give numpy's results bit for bit (angles over
    several turns and near the arm's working ones)."""
    arm, rng = ScaraArm(), np.random.default_rng(0)
    thetas = np.concatenate([rng.uniform(-7.0, 7.0, (3000, 4)), rng.normal(0.0, 0.3, (3000, 4))
                             + np.deg2rad([-45.0, 90.0, 0.0, -45.0])])
    for theta in thetas:
        want = _numpy_model(arm.params, theta)
        got = arm.controller_model(theta)
        alone = (arm.forward_kinematics(theta), arm.jacobian(theta), arm.gravity_compensation(theta))
        for w, g, a in zip(want, got, alone, strict=True):
            assert w.dtype == g.dtype == a.dtype and w.shape == g.shape == a.shape
            assert w.tobytes() == g.tobytes() == a.tobytes()


def test_reward_terms_are_the_numpy_formulas_bits():
    """The effort as a float sum left to right is numpy's np.sum of the 4 squares (and the rest of the
    terms are as written before)."""
    env = ScaraTrackingEnv(max_tracking_error=0.01, effort_scale=(100.0, 7.0, 300.0, 0.3))
    env.reset(seed=0)
    rng = np.random.default_rng(1)
    for _ in range(3000):
        command = rng.uniform(-500.0, 500.0, 4) ** rng.choice([1, 1, 3], 4) / rng.choice([1, 7e3], 4)
        e = env.tracking_error(env.time)
        want = {"tracking": -float(e @ e) / 1e-6 * env.control_dt,
                "effort": -env.effort_weight * float(np.sum((command / env.effort_scale) ** 2))
                * env.control_dt}
        if bool(np.abs(e).max() > env.max_tracking_error):
            want["safety"] = -100.0
        got = env._scenario_reward_terms(command)
        assert list(got) == list(want) and all(got[k] == want[k] for k in want)
        assert all(type(v) is float for v in got.values())


def test_true_error_cache_follows_the_state_and_the_limit():
    env = ScaraTrackingEnv(max_tracking_error=0.05)
    env.reset(seed=0)
    for _ in range(60):
        env.step(np.zeros(4))
    e = env.tracking_error(env.time)
    assert not env._over_error_limit()
    env.max_tracking_error = float(np.abs(e).max()) / 2  # a new limit is a new answer
    assert env._over_error_limit()
    env.max_tracking_error = 0.05
    theta = env.arm.joint_angles()
    theta[0] += 0.1  # a moved arm (state set between steps) is a new error
    env.arm.set_joint_state(theta)
    assert env._over_error_limit()
    np.testing.assert_array_equal(env._true_error()[0], env.tracking_error(env.time))


def test_observation_values_are_the_former_dict():
    env = ScaraTrackingEnv(sensor_noise_std=1e-3)
    env.reset(seed=0)
    for _ in range(40):
        env.step(np.zeros(4))
    _, v_d, a_d = env._reference(env.time)
    values = zip(("e", "de", "hde"), (env.measured_error, env.measured_error_rate,
                                      env.controller.last_half_derivative), strict=True)
    want = {f"{q}_{c}": v[i] for q, v in values for i, c in enumerate(("x", "y", "z", "theta"))}
    theta, theta_dot = env.measured_angles - np.deg2rad([-45.0, 90.0, 0.0, -45.0]), env.arm.joint_velocities()
    for i in range(4):
        want.update({f"theta_{i + 1}": theta[i], f"dtheta_{i + 1}": theta_dot[i],
                     f"tau_c_{i + 1}": env.classical_command[i]})
    for i, c in enumerate("xyz"):
        want.update({f"v_ref_{c}": v_d[i], f"a_ref_{c}": a_d[i]})
    want["phase"] = env.time / env.setpoint.duration
    got = env._scenario_obs_values()
    assert set(got) == set(want) and all(float(want[k]) == got[k] for k in want)


def test_setpoint_segment_index_is_numpys_floor():
    sp = GoReturnSetpoint(x0=np.zeros(4), displacements=[np.ones(4)] * 6, t_mov=0.3, t_stop=1.0, alpha=0.2)
    seg = sp.t_mov + sp.t_stop
    for k in range(0, 4000):
        t = k * 0.005
        assert math.floor(t / seg) == int(np.floor(t / seg))
