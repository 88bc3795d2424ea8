"""PettingZoo ``ParallelEnv`` of the cable-failure scenario: one agent per winch.

Agents ``winch_1`` .. ``winch_4`` each act on their own cable: the action (Box(-1, 1, (1,)))
is that cable's entry of ``CableFailureRecoveryEnv``'s action (in residual mode a residual
force of ``residual_scale`` N on the classical command f_D,i). They share the plant, the
reward (the single-agent env's, team reward) and the observation: the single-agent
observation (24 entries, ``obs_names``) followed by a one-hot of the agent's own cable (4).

When a cable breaks its agent is terminated on that step and leaves ``agents``; the
others go on. A crash terminates everyone; the time limit truncates everyone. ``step`` takes
an action for every live agent and no other: a missing or unknown (or departed) agent is a
``ValueError`` naming both sets.

Keywords and reset options are the single-agent env's (``CableFailureRecoveryEnv.params``,
``reset_options``: none), keyword-only, checked by the same declarations; an error names the
keyword as given and this class. As PettingZoo's API allows (its ``parallel_api_test`` calls
``reset(options={"options": 1})``), a reset option this env does not declare is ignored with an
``UnknownOptionWarning`` (``fo_envs.core.contract``) naming it, its closest valid spelling and the
valid ones; the single-agent env, a Gymnasium env, refuses it (``TypeError``).
"""

from __future__ import annotations

import inspect

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from fo_envs.core.contract import check_keywords
from fo_envs.core.validation import check_agent_actions
from fo_envs.envs.cdpr.env import CableFailureRecoveryEnv

AGENTS = ("winch_1", "winch_2", "winch_3", "winch_4")


class CableFailureParallelEnv(ParallelEnv):
    """Four winch agents on the planar cable robot; keyword arguments go to the single-agent env."""

    metadata = {"name": "cable_failure_recovery_v0", "render_modes": ["rgb_array"], "is_parallelizable": True}
    #: the single-agent env's keywords (keyword-only, same defaults)
    __signature__ = inspect.signature(CableFailureRecoveryEnv)

    def __init__(self, **env_kwargs):
        # checked here first, so that an unknown name is reported as this class's keyword
        check_keywords(CableFailureRecoveryEnv.params, env_kwargs, owner=type(self).__name__,
                       n_actuators=len(AGENTS))
        self.env = CableFailureRecoveryEnv(**env_kwargs)
        self.metadata = {**type(self).metadata, "render_fps": self.env.metadata["render_fps"]}  # 1/control_dt
        self.render_mode = self.env.render_mode
        self.possible_agents = list(AGENTS)
        self.agents: list[str] = []
        self._eye = np.eye(len(AGENTS), dtype=np.float32)
        n_obs = self.env.observation_space.shape[0] + len(AGENTS)
        self._obs_space = {a: spaces.Box(-np.inf, np.inf, shape=(n_obs,), dtype=np.float32) for a in AGENTS}
        self._act_space = {a: spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32) for a in AGENTS}
        self.obs_names = (*self.env.obs_names, *(f"own_{i + 1}" for i in range(len(AGENTS))))

    def observation_space(self, agent):  # the same object on every call (PettingZoo's rule)
        return self._obs_space[agent]

    def action_space(self, agent):
        return self._act_space[agent]

    def _observations(self, obs: np.ndarray) -> dict:
        return {a: np.concatenate([obs, self._eye[AGENTS.index(a)]]).astype(np.float32) for a in self.agents}

    def reset(self, seed: int | None = None, options: dict | None = None):
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"reset options must be a dict or None, got {type(options).__name__}")
        # the single env's options (none), reported as this env's; unknown ones warned of, not passed on
        known = {p.name for p in CableFailureRecoveryEnv.reset_options}
        check_keywords(CableFailureRecoveryEnv.reset_options, options or {}, what="reset option",
                       owner=f"{type(self).__name__}.reset()", n_actuators=len(AGENTS), unknown="warn")
        passed = {k: v for k, v in (options or {}).items() if k in known}
        obs, info = self.env.reset(seed=seed, options=passed)
        self.agents = list(AGENTS)
        return self._observations(obs), {a: dict(info) for a in self.agents}

    def step(self, actions: dict):
        if not self.agents:
            raise RuntimeError("step() with no live agents (before reset() or after the end): call reset()")
        check_agent_actions(actions, self.agents)  # every live winch acts: no silent zero residual
        a = np.zeros(len(AGENTS))  # a broken cable's entry (its agent has left)
        for agent, act in actions.items():
            act = np.asarray(act, dtype=float).reshape(-1)
            if act.shape != (1,):
                raise ValueError(f"action of {agent} must have shape (1,), got {act.shape}")
            a[AGENTS.index(agent)] = act[0]
        obs, reward, terminated, truncated, info = self.env.step(a)
        live = list(self.agents)
        broken = {AGENTS[i] for i in np.nonzero(self.env.robot.broken)[0]}
        obs_d = {ag: np.concatenate([obs, self._eye[AGENTS.index(ag)]]).astype(np.float32) for ag in live}
        rew = dict.fromkeys(live, float(reward))
        term = {ag: bool(terminated or ag in broken) for ag in live}
        trunc = {ag: bool(truncated) for ag in live}
        infos = {ag: dict(info) for ag in live}
        self.agents = [ag for ag in live if not (term[ag] or trunc[ag])]
        return obs_d, rew, term, trunc, infos

    def render(self):
        return self.env.render()

    def close(self):
        self.env.close()
