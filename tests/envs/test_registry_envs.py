"""Properties every registered environment must have (parametrized over the registry)."""

import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import fo_envs
from fo_envs.registry import ENVS

ENV_IDS = list(ENVS)


def _rollout(env, n, action_fn, seed=0):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(n):
        obs, r, term, trunc, info = env.step(action_fn())
        out.append(obs)
        if term or trunc:
            break
    return np.array(out)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_check_env(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_obs_names_and_spaces(env_id):
    env = gym.make(env_id)
    u = env.unwrapped
    assert len(u.obs_names) == env.observation_space.shape[0]
    assert len(set(u.obs_names)) == len(u.obs_names)
    assert env.observation_space.dtype == np.float32
    assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_same_seed_same_episode(env_id):
    kwargs = {"sensor_noise_std": 1e-4} if "sensor_noise_std" in _kwargs(env_id) else {}
    a = gym.make(env_id, **kwargs)
    b = gym.make(env_id, **kwargs)
    rng_a, rng_b = np.random.default_rng(3), np.random.default_rng(3)
    ta = _rollout(a, 200, lambda: rng_a.uniform(-1, 1, a.action_space.shape), seed=7)
    tb = _rollout(b, 200, lambda: rng_b.uniform(-1, 1, b.action_space.shape), seed=7)
    np.testing.assert_array_equal(ta, tb)


def _kwargs(env_id):
    import inspect

    return inspect.signature(type(gym.make(env_id).unwrapped)).parameters  # the contract's, or __init__'s


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_reward_terms_sum_to_reward(env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(50):
        _, r, term, trunc, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
        assert isinstance(r, float)
        assert r == pytest.approx(sum(info["reward_terms"].values()))


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_bad_actions(env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    n = env.action_space.shape[0]
    with pytest.raises(ValueError, match="finite"):
        env.step(np.full(n, np.nan))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.full(n, np.inf))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(n + 1))


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_out_of_range_actions_are_clipped(env_id):
    a, b = gym.make(env_id), gym.make(env_id)
    n = a.action_space.shape[0]
    ta = _rollout(a, 30, lambda: np.full(n, 5.0))
    tb = _rollout(b, 30, lambda: np.full(n, 1.0))
    np.testing.assert_array_equal(ta, tb)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_unknown_controller_lists_valid(env_id):
    valid = ENVS[env_id].controllers
    with pytest.raises(ValueError, match=f"valid: {valid[0]!r}"):
        gym.make(env_id, controller="no_such_controller")
    with pytest.raises(ValueError, match="action_mode"):
        gym.make(env_id, action_mode="sideways")


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_env_pickles(env_id):
    env = gym.make(env_id, controller=ENVS[env_id].controllers[0])
    clone = pickle.loads(pickle.dumps(env.unwrapped))
    assert clone.controller_name == ENVS[env_id].controllers[0]
    obs1, _ = clone.reset(seed=1)
    obs2, _ = env.reset(seed=1)
    np.testing.assert_array_equal(obs1, obs2)


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_full_episode_has_metrics(env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    n = 0
    while True:
        _, _, term, trunc, info = env.step(np.zeros(env.action_space.shape))
        n += 1
        if term or trunc:
            break
    assert trunc and not term and n == ENVS[env_id].max_episode_steps
    m = info["metrics"]
    for key in ("ise", "ice", "iae", "e_max", "e_mean", "effort_max", "settling_time"):
        assert key in m and np.isfinite(m[key])
    assert not info["diverged"]


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_render_rgb_array(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert img.std() > 0  # not a blank frame
    env.close()


def test_registry_matches_package():
    assert fo_envs.ENVS is ENVS
    for env_id, spec in ENVS.items():
        # no TimeLimit: the env ends its own episode; the spec gives the default's length
        assert gym.spec(env_id).max_episode_steps is None
        assert gym.spec(env_id).kwargs == dict(spec.kwargs)  # an older version's old defaults, or none
        assert gym.make(env_id).unwrapped.n_steps == spec.max_episode_steps
        assert spec.default_controller in spec.controllers


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_docstring_version_history_names_the_registered_version(env_id):
    """Gymnasium's rule, ours too (docs/adding_a_scenario.md, Versions): the class behind
    ``fo_envs/Name-vN`` has a Version History section with an entry for vN."""
    import inspect
    import re

    version = re.fullmatch(r"fo_envs/\w+-v(\d+)", env_id).group(1)
    doc = inspect.getdoc(ENVS[env_id].env_class) or ""
    assert "## Version History" in doc, f"{env_id}: no Version History in the class docstring"
    history = doc.split("## Version History", 1)[1].split("\n## ", 1)[0]
    assert re.search(rf"^[*-] v{version}\b", history, re.M), f"{env_id}: no entry for v{version}:\n{history}"


def test_an_episode_longer_than_the_default_is_not_cut_short():
    env = gym.make("fo_envs/HybridForce2R-v0", duration=2.5)  # the default is 2 s
    env.reset(seed=0)
    n, trunc = 0, False
    while not trunc:
        _, _, term, trunc, _ = env.step(np.zeros(2))
        assert not term
        n += 1
    assert n == 2500


# ---- the benchmark contract (issue 13), for every registered id ---------------------------------
from fo_envs.core.controlled_env import ControlledEnv  # noqa: E402


def _benchmark_rollout(env, seed, n=30):
    """The reset conditions and (observation, reward, cost) of the first ``n`` zero-residual steps."""
    obs, info = env.reset(seed=seed)
    out = [np.append(obs, [0.0, 0.0])]
    for _ in range(n):
        obs, r, term, trunc, step = env.step(np.zeros(env.action_space.shape))
        out.append(np.append(obs, [r, step["cost"]]))
        if term or trunc:
            break
    return info["conditions"], np.array(out)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_every_env_declares_its_benchmark_and_its_constraints(env_id):
    cls = type(gym.make(env_id).unwrapped)
    assert cls._scenario_sample_task is not ControlledEnv._scenario_sample_task
    assert cls._scenario_cost_terms is not ControlledEnv._scenario_cost_terms


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_benchmark_conditions_vary_by_seed_and_repeat_for_a_seed(env_id):
    env = gym.make(env_id, task="benchmark")
    a, obs_a = _benchmark_rollout(env, 300_000_000)
    b, obs_b = _benchmark_rollout(env, 300_000_000)
    c, _ = _benchmark_rollout(env, 300_000_001)
    assert a and a == b and a != c  # drawn, repeated for the same seed, different for another
    np.testing.assert_array_equal(obs_a, obs_b)
    env.close()
    # the paper task draws nothing and is the default episode
    default, obs_d = _benchmark_rollout(gym.make(env_id), 0)
    paper, obs_p = _benchmark_rollout(gym.make(env_id, task="paper"), 0)
    assert default == paper == {}
    np.testing.assert_array_equal(obs_d, obs_p)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_action_delay_changes_the_episode_and_zero_delay_does_not(env_id):
    def run(**kw):
        env = gym.make(env_id, **kw)
        env.reset(seed=0)
        out = []
        for k in range(40):  # a varying residual, so that a delayed command differs from the current one
            obs, r, term, trunc, _ = env.step(np.full(env.action_space.shape, 0.3 * np.sin(0.3 * k)))
            out.append(np.append(obs, r))
            if term or trunc:
                break
        env.close()
        return np.array(out)

    base = run()
    np.testing.assert_array_equal(base, run(action_delay=0))
    assert not np.array_equal(base, run(action_delay=2))
