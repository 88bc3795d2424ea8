"""PettingZoo version of the cable-failure scenario: API test, agents leave when their cable breaks."""

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from fo_envs.envs.cdpr.env import CableFailureRecoveryEnv
from fo_envs.multiagent.cdpr import AGENTS, CableFailureParallelEnv


def test_parallel_api():
    # 1000 cycles = 0.5 s: cable 1 breaks at 0.25 s, so its agent leaves during the test
    parallel_api_test(CableFailureParallelEnv(duration=0.6), num_cycles=1000)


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
