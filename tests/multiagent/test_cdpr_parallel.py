"""PettingZoo version of the cable-failure scenario: API test, agents leave when their cable breaks."""

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from fo_envs.core.contract import UnknownOptionWarning
from fo_envs.envs.cdpr.env import CableFailureRecoveryEnv
from fo_envs.multiagent.cdpr import AGENTS, CableFailureParallelEnv


def test_parallel_api():
    """PettingZoo's ``parallel_api_test``, unmodified. Its first call, ``reset(options={"options": 1})``,
    checks that reset takes options: the unknown key is ignored with a warning naming it."""
    env = CableFailureParallelEnv(duration=0.6)
    # 1000 cycles = 0.5 s: cable 1 breaks at 0.25 s, so its agent leaves during the test
    with pytest.warns(UnknownOptionWarning, match=r"^CableFailureParallelEnv.reset\(\) ignores an unknown "
                                                  r"reset option 'options'; valid: none$"):
        parallel_api_test(env, num_cycles=1000)


def test_broken_cable_agent_leaves_and_zero_actions_match_single_agent():
    par = CableFailureParallelEnv(duration=0.3, break_time=0.1, broken_cable=3)
    single = CableFailureRecoveryEnv(duration=0.3, break_time=0.1, broken_cable=3)
    obs, _ = par.reset(seed=0)
    s_obs, _ = single.reset(seed=0)
    assert set(obs) == set(AGENTS)
    left_at = None
    k = 0
    while par.agents:
        obs, rew, term, trunc, _ = par.step({a: np.zeros(1) for a in par.agents})
        s_obs, s_rew, *_ = single.step(np.zeros(4))
        k += 1
        for a, o in obs.items():
            np.testing.assert_array_equal(o[:-4], s_obs)
            assert rew[a] == s_rew
        if term.get("winch_3") and left_at is None:
            left_at = k
            assert "winch_3" not in par.agents and len(par.agents) == 3
    assert left_at == 200  # the step that ends at t = 0.1 s = 200 dt, when the cable breaks
    assert all(trunc.values())


def test_missing_and_unknown_agents_are_the_same_clear_error():
    """A live winch without an action was silently given a zero residual; now, like a misspelt or
    departed agent, it is a ValueError naming the agents given, the live ones and the difference."""
    par = CableFailureParallelEnv(duration=0.05, break_time=0.002, broken_cable=2)
    with pytest.raises(RuntimeError, match=r"call reset\(\)"):
        par.step({a: np.zeros(1) for a in AGENTS})
    par.reset(seed=0)
    some = {a: np.zeros(1) for a in AGENTS[:3]}
    with pytest.raises(ValueError, match=r"live agents \['winch_1', 'winch_2', 'winch_3', 'winch_4'\]"
                                         r".*missing: \['winch_4'\]"):
        par.step(some)
    with pytest.raises(ValueError, match=r"not live \(unknown or departed\): \['winch_5'\]"):
        par.step({**some, "winch_4": np.zeros(1), "winch_5": np.zeros(1)})
    while "winch_2" in par.agents:  # cable 2 breaks at 2 ms: its agent leaves
        par.step({a: np.zeros(1) for a in par.agents})
    with pytest.raises(ValueError, match=r"departed\): \['winch_2'\]"):
        par.step({a: np.zeros(1) for a in AGENTS})
    par.step({a: np.zeros(1) for a in par.agents})  # the three live winches go on


def test_benchmark_task_the_drawn_cable_agent_leaves():
    par = CableFailureParallelEnv(task="benchmark", duration=0.6)
    seen = set()
    for seed in (300_000_000, 300_000_002, 300_000_003):  # cables 3, 4 and 2 break (test seeds)
        _, infos = par.reset(seed=seed)
        cond = infos["winch_1"]["conditions"]
        seen.add(cond["broken_cable"])
        leaver = f"winch_{cond['broken_cable']}"
        k = 0
        while leaver in par.agents:
            _, _, term, _, _ = par.step({a: np.zeros(1) for a in par.agents})
            k += 1
        assert term[leaver] and len(par.agents) == 3
        assert k == int(np.ceil(cond["break_time"] / 5e-4 - 1e-9))  # the step that ends after the break
    assert len(seen) == 3


def test_keywords_and_options_are_checked_by_the_single_envs_declarations_naming_this_env():
    """The parallel env takes the single env's keywords, keyword-only, through the same declarations:
    an unknown one names CableFailureParallelEnv (and the closest spelling), a bad value names the
    keyword as given, and an unknown reset option (it declares none) is ignored with a warning."""
    import inspect

    assert inspect.signature(CableFailureParallelEnv) == inspect.signature(CableFailureRecoveryEnv)
    with pytest.raises(TypeError, match=r"CableFailureParallelEnv got an unknown keyword argument "
                                        r"'breaktime' \(did you mean 'break_time'\?\)"):
        CableFailureParallelEnv(breaktime=0.1)
    with pytest.raises(TypeError):
        CableFailureParallelEnv("rgb_array")  # keyword-only (render_mode was positional)
    for kw, err, match in ((dict(duration=float("nan")), ValueError, "duration must be finite and > 0 s"),
                           (dict(residual_scale=(1.0, 2.0)), ValueError, "residual_scale must be 4 values"),
                           (dict(broken_cable=True), TypeError, "broken_cable must be 1, 2, 3, 4, 'random'"),
                           (dict(render_mode="human"), ValueError, "unknown render_mode 'human'"),
                           (dict(nmpc_horizon=2, nmpc_blocks=3), ValueError, "nmpc_blocks .* nmpc_horizon")):
        with pytest.raises(err, match=match):
            CableFailureParallelEnv(**kw)
    par = CableFailureParallelEnv(duration=0.01, render_mode="rgb_array")
    assert par.render_mode == "rgb_array" and par.env.keywords.duration == 0.01
    with pytest.warns(UnknownOptionWarning, match=r"CableFailureParallelEnv.reset\(\) ignores an unknown "
                                                  r"reset option 'broken_cable'; valid: none"):
        warned, _ = par.reset(seed=0, options={"broken_cable": 2})
    np.testing.assert_array_equal(warned["winch_1"], par.reset(seed=0)[0]["winch_1"])  # not applied
    assert par.env.keywords.broken_cable == 1
    with pytest.raises(TypeError, match="unknown reset option 'broken_cable'"):  # the Gymnasium env: refused
        par.env.reset(seed=0, options={"broken_cable": 2})
    with pytest.raises(ValueError, match="reset options must be a dict or None"):
        par.reset(seed=0, options="broken_cable=2")
    obs, _ = par.reset(seed=0, options={})
    assert set(obs) == set(AGENTS)
