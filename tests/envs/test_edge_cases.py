"""Inputs and states that must give an error or a flagged divergence, never a wrong answer
(parametrized over the registry): step before reset, copies, time steps, durations."""

import copy
import pickle

import gymnasium as gym
import numpy as np
import pytest

import fo_envs  # noqa: F401  (registers the ids)
from fo_envs.registry import ENVS

ENV_IDS = list(ENVS)
#: the cable robot's copy is also taken after its cable broke (the emergency NMPC's memory)
COPY_CASES = [(i, {}) for i in ENV_IDS] + [("fo_envs/CableFailureRecovery-v0", {"break_time": 0.004})]


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_step_before_reset_is_a_clear_error(env_id):
    env = gym.make(env_id).unwrapped
    with pytest.raises(RuntimeError, match=r"call reset\(\) first"):
        env.step(np.zeros(env.action_space.shape))


@pytest.mark.parametrize(("env_id", "kwargs"), COPY_CASES)
def test_deepcopy_continues_the_running_episode(env_id, kwargs):
    """copy.deepcopy of a running env is its state: both, stepped alike, stay identical."""
    env = gym.make(env_id, **kwargs)
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    shape = env.action_space.shape
    for _ in range(12):
        env.step(rng.uniform(-0.5, 0.5, shape))
    twin = copy.deepcopy(env)
    assert twin.unwrapped.mj_data is not env.unwrapped.mj_data
    assert twin.unwrapped.time == env.unwrapped.time > 0
    for _ in range(15):
        a = rng.uniform(-0.5, 0.5, shape)
        o1, r1, te1, tr1, _ = env.step(a)
        o2, r2, te2, tr2, _ = twin.step(a)
        np.testing.assert_array_equal(o1, o2)
        assert (r1, te1, tr1) == (r2, te2, tr2)
    # the copy is independent: stepping it alone leaves the original where it was
    t = env.unwrapped.time
    twin.step(np.zeros(shape))
    assert env.unwrapped.time == t


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_unpickled_env_is_fresh_and_must_be_reset(env_id):
    env = gym.make(env_id).unwrapped
    env.reset(seed=0)
    env.step(np.zeros(env.action_space.shape))
    fresh = pickle.loads(pickle.dumps(env))
    with pytest.raises(RuntimeError, match=r"call reset\(\) first"):
        fresh.step(np.zeros(env.action_space.shape))
    o1, _ = fresh.reset(seed=0)
    o2, _ = env.reset(seed=0)
    np.testing.assert_array_equal(o1, o2)


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("name", ["control_dt", "physics_dt"])
@pytest.mark.parametrize("value", [0.0, -0.001, float("nan"), float("inf")])
def test_bad_time_step_is_a_value_error_naming_it(env_id, name, value):
    """Checked before the model or controller divides by it (was ZeroDivisionError/OverflowError)."""
    with pytest.raises(ValueError, match=f"{name} must be finite and > 0"):
        gym.make(env_id, **{name: value})


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_time_steps_that_are_not_multiples_are_refused(env_id):
    u = gym.make(env_id).unwrapped
    with pytest.raises(ValueError, match="whole multiple"):
        gym.make(env_id, control_dt=u.control_dt, physics_dt=u.control_dt * 0.7)


@pytest.mark.parametrize("value", [0.0, -1.0, float("nan"), float("inf")])
@pytest.mark.parametrize(("env_id", "name"), [
    ("fo_envs/ScaraTracking-v0", "t_stop"), ("fo_envs/ScaraTracking-v0", "t_mov"),
    ("fo_envs/PuuContact-v0", "t_ramp"), ("fo_envs/PuuContact-v0", "t_stop"),
    ("fo_envs/PuuContact-v0", "duration"), ("fo_envs/InertialAxis-v0", "duration"),
    ("fo_envs/ScaraIsoPath-v0", "t_rest"), ("fo_envs/HybridForce2R-v0", "duration"),
    ("fo_envs/HybridForce2R-v0", "pulse_length"), ("fo_envs/VacuumGripperGrasp-v0", "duration"),
    ("fo_envs/CableFailureRecovery-v0", "duration"),
])
def test_bad_duration_is_a_value_error_naming_it(env_id, name, value):
    with pytest.raises(ValueError, match=f"{name} must be finite and > 0"):
        gym.make(env_id, **{name: value})


@pytest.mark.parametrize("kw", [dict(t_move=0.0), dict(t_move=float("inf")), dict(t_hold=-1.0),
                                dict(t_hold=float("nan")), dict(amplitude_deg=float("nan"))])
def test_ankle_exercise_times_are_checked(kw):
    from fo_envs.envs.ankle.env import FlexionExercise

    with pytest.raises(ValueError, match=next(iter(kw))):
        FlexionExercise(**kw)


def test_episode_shorter_than_one_control_period_is_refused():
    with pytest.raises(ValueError, match="at least one control period"):
        gym.make("fo_envs/InertialAxis-v0", duration=0.001)



@pytest.mark.parametrize("angles", [(0, 0, 0), (0, 0, 120), (360, 0, 120), (1e9, 0, 0)])
def test_puu_base_angles_that_make_the_robot_singular_are_refused(angles):
    """Two B_i at the same place: singular home Jacobian (NaN observations from reset on before)."""
    with pytest.raises(ValueError, match="Jacobian is singular at the home pose"):
        gym.make("fo_envs/PuuContact-v0", base_angles_deg=angles)


def test_puu_base_angles_must_be_three_finite_numbers():
    with pytest.raises(ValueError, match="base_angles_deg must be finite, 3 values"):
        gym.make("fo_envs/PuuContact-v0", base_angles_deg=(float("nan"), 120, 0))
    with pytest.raises(ValueError, match="base_angles_deg must be 3 values"):
        gym.make("fo_envs/PuuContact-v0", base_angles_deg=(240, 120))


def test_puu_distinct_base_angles_start_finite():
    env = gym.make("fo_envs/PuuContact-v0", base_angles_deg=(0.0, 120.0, 240.0))
    obs, _ = env.reset(seed=0)
    assert np.isfinite(obs).all()


def test_deepcopy_does_not_share_the_renderer():
    env = gym.make("fo_envs/InertialAxis-v0", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    twin = copy.deepcopy(env)
    assert twin.unwrapped._renderer is None  # the copy opens its own on its first render
    assert twin.render().shape == frame.shape
    assert env.unwrapped._renderer is not twin.unwrapped._renderer
    twin.close()
    assert env.render().shape == frame.shape  # closing the copy leaves the original's renderer
