"""The 3-PUU robot: kinematics, Jacobian and statics against MuJoCo, then the closed loop."""

import mujoco
import numpy as np
import pytest

from fo_envs.envs.puu.model import XML_PATH, PuuParams, PuuRobot, build_xml


@pytest.fixture(scope="module")
def robot():
    return PuuRobot()


def _random_poses(n, seed=0):
    rng = np.random.default_rng(seed)
    x_home = PuuRobot().x_home
    return [x_home + rng.uniform([-0.12, -0.12, -0.15], [0.12, 0.12, 0.15]) for _ in range(n)]


def test_shipped_xml_is_the_generated_one():
    assert XML_PATH.read_text() == build_xml()


def test_model_masses_are_table_1(robot):
    p = PuuParams()
    m = robot.model
    mass = lambda name: m.body_mass[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)]  # noqa: E731
    for i in (1, 2, 3):
        assert mass(f"slider_{i}") == pytest.approx(p.m_s)
        assert mass(f"leg_{i}") == pytest.approx(p.m_l)
    assert mass("platform") + mass("cross_2") + mass("cross_3") == pytest.approx(p.m_mp)
    assert m.body_mass.sum() == pytest.approx(p.m_mp + 3 * (p.m_l + p.m_s))
    assert m.nv == 15 and m.neq == 2  # 15 joints, two 6-equation welds: 3 DOF


def test_kinematics_and_jacobian_agree_with_mujoco(robot):
    for x in _random_poses(20):
        robot.set_platform_position(x)
        np.testing.assert_allclose(robot.platform_position(), x, atol=1e-12)
        np.testing.assert_allclose(robot.platform_rotation(), np.eye(3), atol=1e-12)
        assert robot.loop_closure_error() < 1e-12
        q = robot.inverse_kinematics(x)
        np.testing.assert_allclose(robot.slider_positions(), q, atol=1e-12)
        np.testing.assert_allclose(robot.forward_kinematics(q), x, atol=1e-12)
        # MuJoCo's dx/dq through the loop closure is J_p^-1 (eq. 7: qdot = J_p xdot)
        np.testing.assert_allclose(robot.mujoco_jacobian() @ robot.jacobian(x), np.eye(3), atol=1e-10)


def test_jacobian_is_the_derivative_of_inverse_kinematics(robot):
    for x in _random_poses(5, seed=1):
        h = 1e-6
        num = np.column_stack([(robot.inverse_kinematics(x + h * e) - robot.inverse_kinematics(x - h * e))
                               / (2 * h) for e in np.eye(3)])
        np.testing.assert_allclose(robot.jacobian(x), num, atol=1e-8)


def test_out_of_reach(robot):
    with pytest.raises(ValueError, match="out of reach"):
        robot.inverse_kinematics([0.9, 0.0, 0.6])


def test_gravity_compensation_equals_mujoco_statics(robot):
    for x in _random_poses(10, seed=2):
        robot.set_platform_position(x)
        np.testing.assert_allclose(robot.static_forces(), robot.gravity_compensation(x), atol=1e-9)


def test_robot_holds_still_under_gravity_compensation():
    robot = PuuRobot()
    x = robot.x_home + np.array([0.05, -0.03, 0.02])
    robot.set_platform_position(x)
    for _ in range(2000):  # 1 s at 0.5 ms
        robot.data.ctrl[:] = robot.gravity_compensation(robot.forward_kinematics(robot.slider_positions()))
        mujoco.mj_step(robot.model, robot.data)
    np.testing.assert_allclose(robot.platform_position(), x, atol=1e-6)
    assert robot.loop_closure_error() < 1e-6
    np.testing.assert_allclose(robot.platform_rotation(), np.eye(3), atol=1e-6)


def test_platform_stays_translational_in_fast_motion():
    # a stiff Cartesian PD drives 0.1 m, 10 rad/s sinusoids on all three axes
    robot = PuuRobot()
    robot.set_platform_position(robot.x_home)
    worst_rot = worst_fk = 0.0
    for k in range(1000):
        x = robot.forward_kinematics(robot.slider_positions())
        xd = robot.x_home + 0.1 * np.sin(10 * k * 5e-4)
        xdot = robot.mujoco_jacobian() @ robot.slider_velocities()
        f = 2e4 * (xd - x) - 300 * xdot
        robot.data.ctrl[:] = np.linalg.inv(robot.jacobian(x)).T @ f + robot.gravity_compensation(x)
        mujoco.mj_step(robot.model, robot.data)
        worst_rot = max(worst_rot, np.abs(robot.platform_rotation() - np.eye(3)).max())
        worst_fk = max(worst_fk, np.abs(robot.forward_kinematics(robot.slider_positions())
                                        - robot.platform_position()).max())
    assert worst_rot < 1e-5  # rad
    assert worst_fk < 1e-6  # m: the analytic model sees what MuJoCo does
