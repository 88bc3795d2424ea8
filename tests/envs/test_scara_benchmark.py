"""ScaraTracking-v0's benchmark task, actuator delay and cost (issue 13): the paper task unchanged."""

import hashlib

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from fo_envs.core.seeds import test_seeds
from fo_envs.envs.scara import env as scara_env
from fo_envs.envs.scara.env import ScaraTrackingEnv


def rollout(env, seed, n=None, action=None):
    """Observations (as one hash-able array), rewards and the last info of an episode's first n steps."""
    obs, info0 = env.reset(seed=seed)
    a = np.zeros(4) if action is None else np.asarray(action, dtype=float)
    out, rewards = [obs], []
    while True:
        obs, r, term, trunc, info = env.step(a)
        out.append(obs)
        rewards.append(r)
        if term or trunc or (n is not None and len(rewards) >= n):
            break
    return info0, np.array(out), np.array(rewards), info


def digest(arr) -> str:
    return hashlib.sha256(np.ascontiguousarray(arr).tobytes()).hexdigest()


def test_paper_task_is_the_default_episode_and_costs_nothing():
    _, obs_a, rew_a, info_a = rollout(ScaraTrackingEnv(), 0)
    info0, obs_b, rew_b, info_b = rollout(ScaraTrackingEnv(task="paper", action_delay=0), 0)
    assert info0["conditions"] == {}
    assert digest(obs_a) == digest(obs_b) and digest(rew_a) == digest(rew_b)
    assert len(rew_a) == 3120
    # the paper's motion never nears the 5 cm error limit and no torque is bounded
    assert info_a["metrics"]["cost"] == 0 and info_a["metrics"]["violated"] is False
    assert info_a["metrics"]["cost_terms"] == {"tracking_limit": 0.0, "saturation": 0.0}
    assert info_a["metrics"]["ise"] == info_b["metrics"]["ise"]


def test_same_seed_same_episode_and_the_model_is_restored_between_episodes():
    env = ScaraTrackingEnv(task="benchmark")
    a0, obs_a, rew_a, _ = rollout(env, 300_000_000, n=400)
    b0, _, _, _ = rollout(env, 300_000_001, n=50)  # another payload and start pose in between
    c0, obs_c, rew_c, _ = rollout(env, 300_000_000, n=400)
    assert a0["conditions"] == c0["conditions"] != b0["conditions"]
    np.testing.assert_array_equal(obs_a, obs_c)
    np.testing.assert_array_equal(rew_a, rew_c)
    assert env.payload == c0["conditions"]["payload"]  # set afresh, not added to the last episode's


def test_conditions_stay_inside_the_documented_ranges():
    env = ScaraTrackingEnv(task="benchmark")
    seen = {k: [] for k in ("t_mov", "t_stop", "accel_fraction", "payload", "length")}
    for seed in range(200):
        _, info = env.reset(seed=seed)
        c = info["conditions"]
        centre = np.array([c["centre_x"], c["centre_y"], c["centre_z"]])
        assert np.all(np.abs(centre - env.x_ref[:3]) <= scara_env.BENCHMARK_CENTRE_OFFSET)
        for i in range(1, 7):
            d = np.array([c[f"dx_{i}"], c[f"dy_{i}"], c[f"dz_{i}"]])
            seen["length"].append(np.linalg.norm(d))
            # the whole straight move stays in the safe workspace
            assert all(env.in_safe_workspace(centre + s * d) for s in np.linspace(0, 1, 21))
        for k in ("t_mov", "t_stop", "accel_fraction", "payload"):
            seen[k].append(c[k])
        assert env.n_steps == round(12 * (c["t_mov"] + c["t_stop"]) / env.control_dt)
        np.testing.assert_allclose(env.arm.forward_kinematics(env.arm.joint_angles())[:3], centre, atol=1e-12)
    ranges = {"t_mov": scara_env.BENCHMARK_T_MOV, "t_stop": scara_env.BENCHMARK_T_STOP,
              "accel_fraction": scara_env.BENCHMARK_ACCEL_FRACTION, "payload": scara_env.BENCHMARK_PAYLOAD,
              "length": scara_env.BENCHMARK_DISPLACEMENT}
    for k, (lo, hi) in ranges.items():
        v = np.array(seen[k])
        assert lo <= v.min() and v.max() <= hi, k
        assert v.max() - v.min() > 0.8 * (hi - lo), k  # the draws cover the range


def test_the_observation_holds_no_hidden_parameter():
    """The payload is hidden: two episodes that differ only by it start from the same
    observation, and then differ through the physics alone."""
    envs = []
    for payload in (0.0, 3.0):
        env = ScaraTrackingEnv(task="benchmark")
        draw = env._scenario_sample_task
        env._scenario_sample_task = lambda rng, p=payload, draw=draw: {**draw(rng), "payload": p}
        envs.append(env)
    (o_light, _), (o_heavy, _) = envs[0].reset(seed=4), envs[1].reset(seed=4)
    assert o_light.shape == o_heavy.shape == envs[0].observation_space.shape == (31,)
    np.testing.assert_array_equal(o_light, o_heavy)
    for _ in range(40):
        o_light = envs[0].step(np.zeros(4))[0]
        o_heavy = envs[1].step(np.zeros(4))[0]
    assert not np.array_equal(o_light, o_heavy)


def test_reference_entries_of_the_observation_stay_of_order_one():
    env = ScaraTrackingEnv(task="benchmark")
    i_v, i_a = env.obs_names.index("v_ref_x"), env.obs_names.index("a_ref_x")
    peak_v = peak_a = 0.0
    for seed in range(10):
        env.reset(seed=seed)
        sp = env.setpoint
        for t in np.arange(0.0, sp.duration, env.control_dt):
            _, v, a = sp(t)
            peak_v, peak_a = max(peak_v, np.abs(v).max()), max(peak_a, np.abs(a).max())
    scale = env._obs_scale
    assert 0.3 < peak_v / scale[i_v] <= 1.0 and 0.3 < peak_a / scale[i_a] <= 1.0


def test_cost_terms_fire_on_their_violations():
    # tracking_limit: a 0.1 mm limit is crossed on the first move (and ends the episode)
    _, _, _, info = rollout(ScaraTrackingEnv(max_tracking_error=1e-4), 0)
    assert info["cost_terms"]["tracking_limit"] == 1.0
    assert info["metrics"]["cost_terms"]["tracking_limit"] == 1
    # saturation: a 50 N m bound on the first three joints is reached by the full positive residual
    env = ScaraTrackingEnv(torque_limit=(50.0, 50.0, 50.0, 1.0))
    env.reset(seed=0)
    fired = []
    for _ in range(100):
        fired.append(env.step(np.ones(4))[4]["cost_terms"]["saturation"])
        assert fired[-1] == float(np.any(np.abs(env.applied_command) >= env.command_limit))
    assert sum(fired) > 10
    # ... and not by the classical controller within a bound it stays under (peaks 195 N m)
    _, _, _, info = rollout(ScaraTrackingEnv(torque_limit=(400.0, 400.0, 400.0, 10.0)), 0, n=400)
    assert info["cost_terms"] == {"tracking_limit": 0.0, "saturation": 0.0}


def test_action_delay_changes_the_episode_and_zero_does_not():
    _, base, _, _ = rollout(ScaraTrackingEnv(task="benchmark"), 300_000_002, n=200)
    _, zero, _, _ = rollout(ScaraTrackingEnv(task="benchmark", action_delay=0), 300_000_002, n=200)
    _, one, _, _ = rollout(ScaraTrackingEnv(task="benchmark", action_delay=1), 300_000_002, n=200)
    np.testing.assert_array_equal(base, zero)
    assert not np.array_equal(base, one)


def test_sensor_noise_is_seeded_and_leaves_the_conditions_alone():
    quiet = rollout(ScaraTrackingEnv(task="benchmark"), 300_000_003, n=50)
    noisy = rollout(ScaraTrackingEnv(task="benchmark", sensor_noise_std=1e-4), 300_000_003, n=50)
    again = rollout(ScaraTrackingEnv(task="benchmark", sensor_noise_std=1e-4), 300_000_003, n=50)
    assert quiet[0]["conditions"] == noisy[0]["conditions"]
    assert not np.array_equal(quiet[1], noisy[1])
    np.testing.assert_array_equal(noisy[1], again[1])


def test_check_env_on_the_benchmark_task():
    check_env(ScaraTrackingEnv(task="benchmark"), skip_render_check=True)


@pytest.mark.parametrize("kwargs, match", [
    (dict(t_mov=0.5), "t_mov"),
    (dict(displacement=0.1, t_stop=2.0), "displacement, t_stop"),
    (dict(payload_mass_range=(0.0, 1.0)), "payload_mass_range"),
    (dict(task="bench"), "task"),
    (dict(action_delay=-1), "action_delay"),
])
def test_benchmark_keywords_that_conflict_are_clear_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ScaraTrackingEnv(**{"task": "benchmark", **kwargs})


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["kd", "kdhd", "khd"])
def test_classical_controllers_hold_on_the_test_episodes(controller):
    env = ScaraTrackingEnv(controller=controller, task="benchmark")
    for seed in test_seeds(20):
        m = env.classical_episode(seed)
        assert not m["diverged"] and m["cost"] == 0, seed
        assert m["e_max"] < 5e-3, seed  # the paper's case (3.1-3.3 mm) is the hardest motion


def test_pickle_keeps_the_new_keywords():
    """EzPickle rebuilds from the constructor's arguments in order: the new ones must be among them."""
    import pickle

    env = ScaraTrackingEnv(task="benchmark", action_delay=2, sensor_noise_std=1e-5)
    env = pickle.loads(pickle.dumps(env))
    assert (env.task, env.action_delay, env.sensor_noise_std) == ("benchmark", 2, 1e-5)
