import json

import gymnasium as gym
import numpy as np
import pytest

import fo_envs  # noqa: F401
from baselines.policies import (
    AgentPolicy,
    ClassicalPolicy,
    PolicyPredictor,
    RandomPolicy,
    ZeroPolicy,
    make_policy,
)
from fo_envs.registry import ENVS

ENV_ID = "fo_envs/ScaraTracking-v0"
# a 3 s (600-step) version of the motion, its torques within the direct mode's command_scale
SHORT = {"displacement": 0.05, "t_mov": 0.2, "t_stop": 0.05}


def run(env, policy, seed=0, max_steps=None):
    """(qpos per step, episode return, last info)."""
    obs, _ = env.reset(seed=seed)
    qpos, ret = [], 0.0
    while True:
        action, _ = policy.predict(obs, deterministic=True)
        obs, r, terminated, truncated, info = env.step(action)
        qpos.append(env.unwrapped.mj_data.qpos.copy())
        ret += r
        if terminated or truncated or (max_steps and len(qpos) >= max_steps):
            return np.array(qpos), ret, info


# ---- errors ---------------------------------------------------------------------------
def test_unknown_name_lists_valid_names():
    env = gym.make(ENV_ID)
    with pytest.raises(ValueError) as exc:
        make_policy("pid", env)
    msg = str(exc.value)
    for name in (*ENVS[ENV_ID].controllers, "zero", "random", ".zip"):
        assert name in msg


def test_classical_name_needs_matching_controller():
    env = gym.make(ENV_ID, controller="kdhd")
    with pytest.raises(ValueError, match=r"controller='kd'") as exc:
        make_policy("kd", env)
    assert "kdhd" in str(exc.value)  # says what the env runs


def test_missing_model_file(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        make_policy(tmp_path / "nope.zip", gym.make(ENV_ID))


def test_policies_implement_the_protocol():
    env = gym.make(ENV_ID, controller="kd")
    for name, cls in (("kd", ClassicalPolicy), ("zero", ZeroPolicy), ("random", RandomPolicy)):
        p = make_policy(name, env)
        assert isinstance(p, cls) and isinstance(p, PolicyPredictor)
        obs, _ = env.reset(seed=0)
        action, state = p.predict(obs, state=None, episode_start=None, deterministic=False)
        assert action.shape == env.action_space.shape and state is None
        batch, _ = p.predict(obs[None])  # SB3 VecEnv-style batch of one
        assert batch.shape == (1, *env.action_space.shape)


def test_random_policy_is_seeded_and_in_bounds():
    env = gym.make(ENV_ID)
    obs, _ = env.reset(seed=0)
    a = [make_policy("random", env, seed=7).predict(obs)[0] for _ in range(2)]
    np.testing.assert_array_equal(a[0], a[1])
    b = make_policy("random", env, seed=8).predict(obs)[0]
    assert not np.array_equal(a[0], b)
    many = make_policy("random", env, seed=0).predict(np.zeros((500, *obs.shape)))[0]
    assert many.shape == (500, 4) and np.all(np.abs(many) <= 1.0)


# ---- the classical controller as a policy: residual zero == direct u_c/scale -------------
def test_zero_residual_equals_controller_in_direct_mode_full_episode():
    """kdhd, default (paper) episode: qpos at every step and the final metrics agree."""
    er = gym.make(ENV_ID, controller="kdhd")
    ed = gym.make(ENV_ID, controller="kdhd", action_mode="direct")
    q_r, ret_r, info_r = run(er, make_policy("kdhd", er))
    q_d, ret_d, info_d = run(ed, make_policy("kdhd", ed))
    assert len(q_r) == len(q_d) == ENVS[ENV_ID].max_episode_steps
    np.testing.assert_allclose(q_d[:400], q_r[:400], rtol=0, atol=1e-9)
    np.testing.assert_allclose(q_d, q_r, rtol=0, atol=1e-9)
    assert ret_d == pytest.approx(ret_r, rel=1e-9)
    m_r, m_d = info_r["metrics"], info_d["metrics"]
    assert m_r.keys() == m_d.keys()
    for k in m_r:
        assert m_d[k] == pytest.approx(m_r[k], rel=1e-9, abs=1e-12, nan_ok=True), k


@pytest.mark.parametrize("controller", ENVS[ENV_ID].controllers)
def test_zero_residual_equals_controller_in_direct_mode(controller):
    # a command_scale large enough for every controller's torques (direct mode clips at it)
    kw = {"controller": controller, "command_scale": (1e5, 1e5, 1e5, 1e3), **SHORT}
    er = gym.make(ENV_ID, **kw)
    ed = gym.make(ENV_ID, action_mode="direct", **kw)
    q_r, ret_r, _ = run(er, make_policy(controller, er), max_steps=400)
    q_d, ret_d, _ = run(ed, make_policy(controller, ed), max_steps=400)
    assert len(q_d) == len(q_r)
    np.testing.assert_allclose(q_d, q_r, rtol=0, atol=1e-9)
    assert ret_d == pytest.approx(ret_r, rel=1e-9)


def test_zero_policy_is_the_default_controller():
    env = gym.make(ENV_ID, **SHORT)
    q0, ret0, _ = run(env, make_policy("zero", env), max_steps=100)
    q1, ret1, _ = run(env, make_policy("kdhd", env), max_steps=100)
    np.testing.assert_array_equal(q0, q1)


def test_direct_classical_policy_warns_when_the_command_is_clipped():
    env = gym.make(ENV_ID, action_mode="direct", command_scale=1.0)
    with pytest.warns(RuntimeWarning, match="command_scale"):
        run(env, make_policy("kdhd", env), max_steps=5)


def test_direct_classical_policy_rejects_a_larger_batch():
    env = gym.make(ENV_ID, action_mode="direct")
    obs, _ = env.reset(seed=0)
    with pytest.raises(ValueError, match="batch"):
        make_policy("kdhd", env).predict(np.stack([obs, obs]))


# ---- trained models -------------------------------------------------------------------
@pytest.fixture(scope="module")
def td3_model(tmp_path_factory):
    sb3 = pytest.importorskip("stable_baselines3")
    d = tmp_path_factory.mktemp("models")
    kwargs = {"controller": "kd", "action_mode": "residual", **SHORT}
    env = gym.make(ENV_ID, **kwargs)
    sb3.TD3("MlpPolicy", env, policy_kwargs={"net_arch": [8]}, seed=0, device="cpu").save(d / "td3")
    (d / "td3.json").write_text(json.dumps({
        "algo": "td3", "env_id": ENV_ID, "env_kwargs": kwargs, "base": "kd",
        "command": "fo-envs train fo_envs/ScaraTracking-v0 --algo td3 --base kd",
    }))
    sb3.PPO("MlpPolicy", env, policy_kwargs={"net_arch": [8]}, seed=0, device="cpu").save(d / "bare")
    return d


def test_model_with_sidecar(td3_model):
    env = gym.make(ENV_ID, controller="kd", **SHORT)
    p = make_policy(td3_model / "td3.zip", env)
    assert isinstance(p, AgentPolicy) and p.kind == "agent"
    assert type(p.model).__name__ == "TD3"
    obs, _ = env.reset(seed=0)
    a, _ = p.predict(obs, deterministic=True)
    assert a.shape == (4,) and np.all(np.abs(a) <= 1)
    assert isinstance(make_policy(td3_model / "td3", env), AgentPolicy)  # .zip optional


def test_model_on_the_wrong_controller(td3_model):
    env = gym.make(ENV_ID, controller="kdhd")
    with pytest.raises(ValueError, match="controller='kd'"):
        make_policy(td3_model / "td3.zip", env)


def test_model_without_sidecar_falls_back(td3_model):
    env = gym.make(ENV_ID)
    p = make_policy(td3_model / "bare.zip", env)
    assert type(p.model).__name__ == "PPO" and p.sidecar == {}


# ---- slim published policies (agents.train.save_slim_policy) -------------------------------
def test_slim_policy_file_is_a_model_with_its_sidecar_beside(tmp_path):
    from baselines.policies import model_file, sidecar_path

    slim = tmp_path / "X-v0_kd_sac_seed0.policy.pt"
    assert model_file(slim) == slim
    (tmp_path / "X-v0_kd_sac_seed0.json").write_text("{}")
    assert sidecar_path(slim) == tmp_path / "X-v0_kd_sac_seed0.json"


def test_slim_loader_refuses_other_files(tmp_path):
    torch = pytest.importorskip("torch")
    from baselines.policies import SLIM_FORMAT, load_slim_policy

    other = tmp_path / "a.policy.pt"
    torch.save({"state_dict": {}}, other)
    with pytest.raises(ValueError, match="is not a slim policy file"):
        load_slim_policy(other)
    foreign = tmp_path / "b.policy.pt"
    torch.save({"format": SLIM_FORMAT, "policy_class": "os:system", "constructor": {}, "state_dict": {},
                "dropped": []}, foreign)
    with pytest.raises(ValueError, match="is not an SB3 or sb3-contrib one"):
        load_slim_policy(foreign)
    with pytest.raises(ValueError, match="does not exist"):
        load_slim_policy(tmp_path / "nope.policy.pt")
