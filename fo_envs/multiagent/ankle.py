"""CABLEankle as a two-agent PettingZoo ``ParallelEnv``: the device and the patient's muscles.

Both agents act on the same plant (``CableAnkleRehabEnv``, the same model, exercise and
safety limits):

* ``"device"``: the single-agent env's action, a residual on the four cable velocities
  (``residual_scale`` m/s per unit) added to the cable-length PID (eq. 8).
* ``"patient"``: the muscles' moment about the ankle, frame A, ``patient_scale`` N m per
  unit on (x, y, z) (default (0.2, 0.5, 0.2) N m: 0.5 N m about y is the paper's resistive
  moment). It adds to the env's patient profile (none by default).

Both observe the single-agent observation (27 entries, ``obs_names``). Rewards:

* device: the single-agent reward (exercise tracking, the prescribed resistance in resistive
  mode, motor effort, ankle-load / tension / range-of-motion penalties);
* patient: ``-|e_angles / 1 deg|^2 dt`` (the patient also wants to follow the exercise)
  ``- effort_weight |m / patient_scale|^2 dt``, and in resistive mode
  ``-((m_y - M_res) / 0.5 N m)^2 dt`` (the patient is asked to push with M_res against the
  device) in place of the effort term; the ROM penalty is shared.

Cooperative training: ``mode="cooperative"`` (the device's admittance follows the patient's
moment); resistive training: ``mode="resistive"``.

Keywords: ``CableAnkleRehabEnv.params`` (defaults ``mode="cooperative"`` and ``patient=Patient()``:
no moment profile under the agent's) and ``patient_scale``, ``patient_effort_weight``
(``CableAnkleDevicePatientEnv.params``), keyword-only, checked at construction by the same
declarations; reset option ``patient_moment`` (``reset_options``). An error names the keyword as
given and this class. As PettingZoo's API allows (its ``parallel_api_test`` calls
``reset(options={"options": 1})``), a reset option this env does not declare is ignored with an
``UnknownOptionWarning`` (``fo_envs.core.contract``) naming it, its closest valid spelling and the
valid ones; ``patient_moment`` itself is checked as strictly as a keyword.
"""

from __future__ import annotations

import inspect

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from fo_envs.core.contract import Param, check_keywords
from fo_envs.core.validation import check_agent_actions
from fo_envs.envs.ankle.env import PAPER_RESISTIVE_MOMENT, CableAnkleRehabEnv, Patient

_DEG = np.pi / 180.0
#: this env's own keywords
OWN_PARAMS = (
    Param("patient_scale", float, (0.2, 0.5, 0.2), "the patient agent's moment per unit of action on x, "
          "y, z (frame A); 0.5 N m about y is the paper's resistive moment", unit="N m", gt=0,
          shape=3, broadcast=True),
    Param("patient_effort_weight", float, 0.1, "weight of the patient's effort term (not in resistive "
          "mode)", ge=0),
)
#: the single-agent env's keywords, with this env's defaults (the patient agent is the muscles)
ENV_PARAMS = tuple(
    p.replace(default="cooperative") if p.name == "mode"
    else p.replace(default=Patient(), meaning="the muscles' moment profile under the patient agent's "
                   "(N m, frame A); default: none") if p.name == "patient"
    else p for p in CableAnkleRehabEnv.params)


class CableAnkleDevicePatientEnv(ParallelEnv):
    """Two agents on CABLEankle: ``device`` (cable-velocity residual) and ``patient`` (muscle moment)."""

    metadata = {"name": "cable_ankle_device_patient_v0", "render_modes": ["rgb_array"]}
    #: every keyword: the single-agent env's (``ENV_PARAMS``), then this env's (``OWN_PARAMS``)
    params = (*ENV_PARAMS, *OWN_PARAMS)
    #: the keys ``reset(options=...)`` takes
    reset_options = (
        Param("patient_moment", float, None, "the patient's moment before its first action (frame A); None: "
              "the prescribed resistance in resistive mode, else zero", unit="N m", shape=3, optional=True),
    )
    __signature__ = inspect.Signature([inspect.Parameter(p.name, inspect.Parameter.KEYWORD_ONLY,
                                                         default=p.default, annotation=p.type_name())
                                       for p in params])

    def __init__(self, **kwargs):
        # checked here first, so that an error names this class and its keywords are known names
        kw = check_keywords(self.params, kwargs, owner=type(self).__name__,
                            n_actuators=len(CableAnkleRehabEnv.command_names))
        own_names = {p.name for p in OWN_PARAMS}
        env_kwargs = {"mode": "cooperative", "patient": Patient(),  # the patient agent is the muscles
                      **{k: v for k, v in kwargs.items() if k not in own_names}}
        self.env = CableAnkleRehabEnv(**env_kwargs)
        mode, render_mode = kw.mode, kw.render_mode
        scale = np.broadcast_to(np.asarray(kw.patient_scale, float), (3,)).copy()
        patient_effort_weight = kw.patient_effort_weight
        self.metadata = {**type(self).metadata, "render_fps": self.env.metadata["render_fps"]}  # 1/control_dt
        if mode == "resistive":  # the device plans its tensions for the prescribed resistance
            self.env.resistance_moment = np.array([0.0, PAPER_RESISTIVE_MOMENT, 0.0])
        self.mode = mode
        self.patient_scale = scale
        self.patient_effort_weight = float(patient_effort_weight)
        self.render_mode = render_mode
        self.possible_agents = ["device", "patient"]
        self.agents: list[str] = []
        self.obs_names = self.env.obs_names
        self._obs_space = self.env.observation_space
        self._act_spaces = {"device": self.env.action_space,
                            "patient": spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)}

    def observation_space(self, agent):
        return self._obs_space

    def action_space(self, agent):
        return self._act_spaces[agent]

    def reset(self, seed=None, options=None):
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"reset options must be a dict or None, got {type(options).__name__}")
        opts = check_keywords(self.reset_options, options or {}, what="reset option",
                              owner=f"{type(self).__name__}.reset()", n_actuators=3, unknown="warn")
        self.agents = list(self.possible_agents)
        # the patient's moment before its first action: in resistive mode the prescribed push by
        # default, so the device starts in equilibrium with it
        m0 = self.env.resistance_moment if opts.patient_moment is None else opts.patient_moment
        self.env.extra_patient_moment = np.asarray(m0, float).copy()
        obs, info = self.env.reset(seed=seed)
        for agent in self.agents:
            self._act_spaces[agent].seed(None if seed is None else seed + (agent == "patient"))
        return {a: obs.copy() for a in self.agents}, {a: dict(info) for a in self.agents}

    def _check(self, agent, action) -> np.ndarray:
        a = np.asarray(action, dtype=float)
        if a.shape != self._act_spaces[agent].shape:
            raise ValueError(f"{agent} action must have shape {self._act_spaces[agent].shape}, got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{agent} action must be finite (no NaN or inf), got {a.tolist()}")
        return np.clip(a, -1.0, 1.0)

    def step(self, actions):
        if not self.agents:
            raise RuntimeError("step() with no live agents (before reset() or after the end): call reset()")
        check_agent_actions(actions, self.agents)  # a missing and a misspelt agent alike
        a_dev = self._check("device", actions["device"])
        m = self.patient_scale * self._check("patient", actions["patient"])
        self.env.extra_patient_moment = m
        obs, r_dev, term, trunc, info = self.env.step(a_dev)
        dt = self.env.control_dt
        q = self.env.ankle.angles()
        e = (self.env.exercise_reference(self.env.time)[0] - q) / _DEG
        r_pat = -float(e @ e) * dt + info["reward_terms"].get("rom", 0.0)
        if self.mode == "resistive":
            r_pat -= ((m[1] - PAPER_RESISTIVE_MOMENT) / 0.5) ** 2 * dt
        else:
            r_pat -= self.patient_effort_weight * float(np.sum((m / self.patient_scale) ** 2)) * dt
        info = {**info, "patient_moment": m.copy()}
        out = ({a: obs.copy() for a in self.agents}, {"device": float(r_dev), "patient": float(r_pat)},
               {a: bool(term) for a in self.agents}, {a: bool(trunc) for a in self.agents},
               {a: dict(info) for a in self.agents})
        if term or trunc:
            self.agents = []
        return out

    def render(self):
        return self.env.render()

    def close(self):
        self.env.close()
