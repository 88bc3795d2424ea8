"""Renders show the robot (parametrized over the registry): not a black void, the robot moves
between frames, the render rate is the control rate, and rendering never changes an episode."""

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import fo_envs  # noqa: F401
from fo_envs.multiagent.ankle import CableAnkleDevicePatientEnv
from fo_envs.multiagent.cdpr import CableFailureParallelEnv
from fo_envs.registry import ENVS

ENV_IDS = list(ENVS)


def assert_not_a_void(img, env):
    assert img.shape == (env.render_height, env.render_width, 3) and img.dtype == np.uint8
    pixels = img.reshape(-1, 3)
    # the old renders were a few objects on black: now a backdrop is behind everything
    assert np.mean(np.all(pixels < 8, axis=1)) < 0.01, "black background pixels"
    assert len(np.unique(pixels, axis=0)) > 300, "too few colours: shading is missing"
    # the robot stands out from the backdrop: many pixels far from the image's median colour
    far = np.abs(pixels.astype(int) - np.median(pixels, axis=0)).sum(axis=1) > 60
    assert far.mean() > 0.01


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_render_shows_the_robot_moving(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    u = env.unwrapped
    env.reset(seed=0)
    first = env.render()
    assert_not_a_void(first, u)
    zero = np.zeros(env.action_space.shape)
    moved = []  # frames at 1/5 .. 4/5 of the episode (the SCARA comes back to its start between moves)
    for k in range(1, u.n_steps * 4 // 5 + 1):
        env.step(zero)
        if k % (u.n_steps // 5) == 0:
            later = env.render()
            assert_not_a_void(later, u)
            moved.append(np.any(np.abs(first.astype(int) - later.astype(int)) > 10, axis=2).mean())
    assert max(moved) > 2e-3, f"the robot did not move on screen (changed pixel fractions {moved})"
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_render_fps_is_the_control_rate(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    assert env.metadata["render_fps"] == pytest.approx(1.0 / env.unwrapped.control_dt, rel=1e-12)
    assert env.metadata["render_modes"] == ["rgb_array"]
    env.close()


def test_render_fps_follows_the_control_period_per_instance():
    slow = gym.make("fo_envs/ScaraTracking-v0", control_dt=0.01, physics_dt=0.001)
    fast = gym.make("fo_envs/ScaraTracking-v0")
    assert slow.metadata["render_fps"] == pytest.approx(100.0)
    assert fast.metadata["render_fps"] == pytest.approx(200.0)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_rendering_does_not_change_the_episode(env_id):
    plain = gym.make(env_id)
    drawn = gym.make(env_id, render_mode="rgb_array")
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.3, 0.3, size=(15, *plain.action_space.shape))
    o1, _ = plain.reset(seed=1)
    o2, _ = drawn.reset(seed=1)
    drawn.render()
    for a in actions:
        o1, r1, *_ = plain.step(a)
        o2, r2, *_ = drawn.step(a)
        drawn.render()
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2
    np.testing.assert_array_equal(plain.unwrapped.mj_data.qpos, drawn.unwrapped.mj_data.qpos)
    drawn.close()


def _extras(env) -> int:
    """How many geoms the env's render hook adds to the scene."""
    r = mujoco.Renderer(env.mj_model, 48, 64)
    r.update_scene(env.mj_data, camera=env._render_camera())
    before = r.scene.ngeom
    env._render_scene_extras(r.scene)
    n = r.scene.ngeom - before
    r.close()
    return n


def test_cable_robot_draws_its_cables_and_the_broken_one_as_a_stub():
    env = gym.make("fo_envs/CableFailureRecovery-v0", break_time=0.01, duration=0.05).unwrapped
    env.reset(seed=0)
    assert _extras(env) == 4  # one capsule per cable, from its anchor to the platform
    r = mujoco.Renderer(env.mj_model, 48, 64)
    r.update_scene(env.mj_data)
    env._render_scene_extras(r.scene)
    platform = env.mj_data.xpos[env.mj_model.body("platform").id]
    lengths = [r.scene.geoms[r.scene.ngeom - 4 + i].size[2] * 2 for i in range(4)]
    anchors = np.c_[env.robot.anchors.T, np.zeros(4)]
    np.testing.assert_allclose(lengths, np.linalg.norm(anchors - platform, axis=1), rtol=1e-5)
    while not env.robot.broken.any():
        env.step(np.zeros(env.action_space.shape))
    r.update_scene(env.mj_data)
    env._render_scene_extras(r.scene)
    k = int(np.flatnonzero(env.robot.broken)[0])
    stub = r.scene.geoms[r.scene.ngeom - 4 + k]
    assert stub.size[2] * 2 == pytest.approx(0.1, rel=1e-5) and stub.rgba[0] > 0.8  # short, red
    r.close()


@pytest.mark.parametrize("case", ["box", "sphere", "prism"])
def test_vacuum_gripper_draws_a_cup_and_a_finger_per_contact(case):
    env = gym.make("fo_envs/VacuumGripperGrasp-v0", case=case).unwrapped
    env.reset(seed=0)
    assert _extras(env) == 2 * env.sim.grasp.n_cups


@pytest.mark.parametrize("make", [lambda: CableFailureParallelEnv(render_mode="rgb_array", duration=0.05),
                                  lambda: CableAnkleDevicePatientEnv(render_mode="rgb_array")])
def test_pettingzoo_envs_render_the_robot_at_the_control_rate(make):
    par = make()
    par.reset(seed=0)
    assert par.metadata["render_fps"] == pytest.approx(1.0 / par.env.control_dt)
    assert_not_a_void(par.render(), par.env)
    par.close()
