"""The SCARA-like arm: kinematics and statics against MuJoCo and the paper, then the closed loop."""

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from fo_envs.envs.scara.env import ScaraTrackingEnv
from fo_envs.envs.scara.model import THETA_REF, ScaraArm, ScaraParams


@pytest.fixture(scope="module")
def arm():
    return ScaraArm()


def test_reference_pose_gives_paper_x_ref(arm):
    # Table 1: theta_ref = [-45, 90, 0, -45] deg -> x_ref = [0.467, 0, 0.513] m, theta = 0
    x = arm.forward_kinematics(THETA_REF)
    np.testing.assert_allclose(x, [0.467, 0.0, 0.513, 0.0], atol=5e-4)
    arm.set_joint_state(THETA_REF)
    np.testing.assert_allclose(arm.end_effector(), x, atol=1e-12)


def test_kinematics_and_jacobian_agree_with_mujoco(arm):
    rng = np.random.default_rng(0)
    for _ in range(20):
        theta = THETA_REF + rng.uniform(-0.8, 0.8, 4)
        arm.set_joint_state(theta)
        np.testing.assert_allclose(arm.end_effector(), arm.forward_kinematics(theta), atol=1e-12)
        np.testing.assert_allclose(arm.mujoco_jacobian(), arm.jacobian(theta), atol=1e-12)
        np.testing.assert_allclose(arm.inverse_kinematics(arm.forward_kinematics(theta)), theta, atol=1e-10)


def test_inverse_kinematics_out_of_reach(arm):
    with pytest.raises(ValueError, match="out of reach"):
        arm.inverse_kinematics([2.0, 0.0, 0.5, 0.0])
    with pytest.raises(ValueError, match="out of reach"):
        arm.inverse_kinematics([0.4, 0.0, -1.0, 0.0])


def test_spring_balances_gravity_at_horizontal_links():
    # eq. 13: theta3p = -(m3 lG3 + m4 lG4 + l3 (m5 + m6)) g / k3 = -15 deg with Table 1's k3
    p = ScaraParams()
    assert np.rad2deg(-p.gravity_moment * p.g / p.k3) == pytest.approx(-15.0, abs=0.01)
    arm = ScaraArm()
    assert abs(arm.gravity_compensation(THETA_REF)[2]) < 0.01  # N m


@pytest.mark.parametrize("theta3_deg", [-30.0, -10.0, 0.0, 20.0, 40.0])
def test_gravity_compensation_equals_mujoco_statics(theta3_deg):
    # Static torque MuJoCo needs at rest, through the closed chain (virtual work along the
    # loop-consistent velocity map T): tau = T^T (gravity bias - spring force) == eq. 12
    arm = ScaraArm()
    theta = THETA_REF + np.array([0.3, -0.4, np.deg2rad(theta3_deg), 0.2])
    arm.set_joint_state(theta)
    d = arm.data
    t_map = arm.loop_velocity_map()
    tau_static = t_map.T @ (d.qfrc_bias - d.qfrc_spring)
    np.testing.assert_allclose(tau_static, arm.gravity_compensation(theta), atol=1e-9)


def test_arm_holds_still_under_gravity_compensation():
    arm = ScaraArm()
    theta = THETA_REF + np.array([0.1, -0.2, 0.3, 0.0])
    arm.set_joint_state(theta)
    for _ in range(2000):  # 1 s
        arm.data.ctrl[:] = arm.gravity_compensation(arm.joint_angles())
        mujoco.mj_step(arm.model, arm.data)
    np.testing.assert_allclose(arm.joint_angles(), theta, atol=1e-6)
    assert arm.loop_closure_error() < 1e-5  # m: the four-bar stays closed


def test_payload_changes_mass_and_validates():
    arm = ScaraArm()
    total = arm.model.body_mass.sum()
    arm.set_payload(2.0)
    assert arm.model.body_mass.sum() == pytest.approx(total + 2.0)
    arm.set_payload(0.0)
    assert arm.model.body_mass.sum() == pytest.approx(total)
    with pytest.raises(ValueError, match="payload"):
        arm.set_payload(-1.0)


def test_model_masses_are_table_1():
    arm = ScaraArm()
    p = arm.params
    for body, mass in [("link1", p.m1), ("link2", p.m2), ("link3", p.m3), ("link4", p.m4),
                       ("link5", p.m5), ("link6", p.m6)]:
        bid = mujoco.mj_name2id(arm.model, mujoco.mjtObj.mjOBJ_BODY, body)
        assert arm.model.body_mass[bid] == pytest.approx(mass)
    j3 = mujoco.mj_name2id(arm.model, mujoco.mjtObj.mjOBJ_JOINT, "theta3")
    assert arm.model.jnt_stiffness[j3] == pytest.approx(p.k3)
    assert arm.model.qpos_spring[arm.model.jnt_qposadr[j3]] == pytest.approx(p.theta3p)


def test_zero_residual_is_the_classical_controller():
    # residual mode with a = 0 applies exactly the controller's own command
    env = gym.make("fo_envs/ScaraTracking-v0", controller="kdhd")
    env.reset(seed=0)
    u = env.unwrapped
    for _ in range(100):
        expected = u.classical_command.copy()
        env.step(np.zeros(4))
        np.testing.assert_array_equal(u.applied_command, expected)


def test_residual_scale_and_torque_limit():
    env = gym.make("fo_envs/ScaraTracking-v0", torque_limit=(50.0, 50.0, 50.0, 1.0))
    env.reset(seed=0)
    u = env.unwrapped
    for _ in range(60):
        c = u.classical_command.copy()
        env.step(np.ones(4))
        np.testing.assert_allclose(u.applied_command, np.clip(c + u.residual_scale, -u.command_limit,
                                                              u.command_limit))


def test_diverging_simulation_ends_episode_without_crash():
    # the printed stiffness with a backward-difference derivative makes the 5 ms loop
    # unstable (docs/scara.md)
    env = gym.make("fo_envs/ScaraTracking-v0", controller="kd", error_derivative="backward",
                   k_xyz=8e5, max_tracking_error=1e9)
    env.reset(seed=0)
    for _ in range(3120):
        _, r, term, trunc, info = env.step(np.zeros(4))
        if term or trunc:
            break
    assert term and info["diverged"]
    assert np.isfinite(r) and "metrics" in info


def test_tracking_error_limit_terminates():
    env = gym.make("fo_envs/ScaraTracking-v0", max_tracking_error=1e-4)
    env.reset(seed=0)
    for _ in range(3120):
        _, r, term, trunc, info = env.step(np.zeros(4))
        if term or trunc:
            break
    assert term and not info["diverged"] and info["reward_terms"]["safety"] == -100.0


def test_payload_randomization_is_seeded():
    env = gym.make("fo_envs/ScaraTracking-v0", payload_mass_range=(0.0, 2.0))
    _, _ = env.reset(seed=5)
    p1 = env.unwrapped.payload
    env.reset(seed=5)
    assert env.unwrapped.payload == p1 and 0.0 <= p1 <= 2.0
    env.reset(seed=6)
    assert env.unwrapped.payload != p1


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(controller="pd"), "valid: 'kd', 'kdhd', 'khd'"),
        (dict(error_derivative="central"), "error_derivative"),
        (dict(physics_dt=0.003), "whole multiple"),
        (dict(residual_scale=(1.0, -1.0, 1.0, 1.0)), "residual_scale"),
        (dict(payload_mass=-2.0), "payload_mass"),
        (dict(payload_mass_range=(2.0, 1.0)), "payload_mass_range"),
        (dict(render_mode="human"), "render_mode"),
        (dict(controller="kd", hd_xyz=1000.0), "no half-derivative"),
    ],
)
def test_bad_env_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ScaraTrackingEnv(**kwargs)
