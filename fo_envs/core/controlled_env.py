"""The controlled-environment base class shared by every scenario.

One env step is one control period ``control_dt``:

1. at t_k the classical controller has already computed its command u_c(k) from
   the measurement at t_k (it is part of the observation o_k);
2. the policy's action a_k is validated (NaN/inf raise ``ValueError``, values
   outside [-1, 1] are clipped) and turned into the applied command
   ``residual``: u_k = sat(u_c(k) + residual_scale * a_k)
   ``direct``:   u_k = sat(command_scale * a_k)
3. u_k is held (zero-order hold) for ``control_dt / physics_dt`` MuJoCo steps;
4. the controller measures at t_{k+1} and computes u_c(k+1) for o_{k+1}.

So in residual mode a zero action *is* the classical controller, and in direct
mode the action ``u_c / command_scale`` reproduces it (``baselines`` does that).
Subclasses provide the scenario: physics reset, the classical command, the
observation, the reward terms and the metrics.

Divergence. A step *diverges* (``info["diverged"] = True``, reward ``-divergence_penalty``,
a zero observation, ``terminated=True``; ``info["divergence"]`` says why) when any of these
happens during it:

- MuJoCo reports a bad state (mjWARN_BADQPOS/QVEL/QACC: it then resets the data by itself)
  or a bad control (mjWARN_BADCTRL: a NaN, inf or |ctrl| > 1e10 that it *discards*, zeroing
  every control), or runs out of room for contacts or constraints (mjWARN_CONTACTFULL/
  CNSTRFULL: forces dropped). Counts are read from ``data.warning`` after each step;
- the state, a force the env applies itself (``qfrc_applied``, ``xfrc_applied``) or a control
  is non-finite or beyond MuJoCo's 1e10 bound;
- the new observation, reward or classical command is non-finite (e.g. a degenerate geometry).

Tasks. ``task="paper"`` (the default) is the paper's case, exactly. ``task="benchmark"`` draws
the episode's conditions (targets, payloads, surfaces, faults, the patient...) at ``reset(seed=...)``
from the scenario's distribution (``_scenario_sample_task``, called first in ``reset`` so that the
same seed gives the same conditions whatever other randomness is on); they are in
``env.task_conditions`` and in the reset info's ``"conditions"``, never in the observation, which
holds what a real controller would know (the reference, the measured state).

Actuator delay. ``action_delay=d`` (control periods, default 0) applies at step k the command
computed at step k - d; over the first d steps the actuators hold the first command (an actuator
that starts from what it is first sent). Metrics and the effort term see the applied command.

Cost. Each step's ``info["cost"]`` counts the constraints violated on that step
(Safety-Gymnasium's convention; ``info["cost_terms"]`` names them, each 0 or 1, from
``_scenario_cost_terms``): crash, cable slack, object dropped, a load or force over its limit...
A diverged step costs 1 (``"diverged"``). The episode's metrics carry ``cost`` (the sum over the
episode), ``violated`` (cost > 0) and ``cost_terms`` (the sum of each term).

A command MuJoCo discarded is never taken as applied: the episode ends there. A state that is
non-finite right after ``reset()`` raises ``RuntimeError`` (the env cannot start), and so does
``step()`` before the first ``reset()``.

Copies. ``copy.deepcopy(env)`` is a true copy of the running episode (MuJoCo model and data,
the controller's memory, the random generator): the copy and the original, stepped with the
same actions, give identical observations. The renderer is not copied (the copy opens its own).
``pickle`` goes through ``EzPickle``: the unpickled env is a fresh one, to be ``reset()``.

The scenario contract (issue 15; docs/adding_a_scenario.md). A scenario declares on its class its
``controllers`` and ``default_controller``, its ``command_names``, its observation as a table of
``ObsField`` (``obs_fields``) and its own keywords as a table of ``Param`` (``scenario_params``);
the base's ``SHARED_PARAMS`` are the keywords every scenario takes. ``ControlledEnv.__init__``
checks every keyword against the tables, sets up ``EzPickle`` from the keywords as given, and calls
the scenario's hooks in the order written in ``ControlledEnv``'s docstring. All 8 scenarios are on
it: none writes an ``__init__``.
"""

from __future__ import annotations

import copy
import inspect
import math
import operator
from collections import deque
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle

from fo_envs.core.contract import (
    PER_ACTUATOR,
    REQUIRED,
    Keywords,
    ObsField,
    Param,
    ScenarioSetup,
    arguments_table,
    check_keywords,
    fill_docstring,
    observation_table,
)
from fo_envs.core.floats import clip
from fo_envs.core.validation import check_time_steps

ACTION_MODES = ("residual", "direct")
#: ``task`` values: the paper's case, or conditions drawn per episode from the scenario's distribution
TASKS = ("paper", "benchmark")

#: The keywords every scenario takes (all 8 share them). A scenario gives the defaults marked
#: REQUIRED (and may restate a meaning or a bound) by listing ``SHARED[name].replace(...)`` in its
#: ``scenario_params``; the others keep these defaults.
SHARED_PARAMS: tuple[Param, ...] = (
    Param("action_mode", str, "residual", "`residual`: the action in [-1, 1] times residual_scale is "
          "added to the classical command; `direct`: the action times command_scale is the command",
          choices=ACTION_MODES),
    Param("control_dt", float, REQUIRED, "the controller's sampling period, one env step", unit="s", gt=0),
    Param("physics_dt", float, REQUIRED, "MuJoCo's time step; control_dt must be a whole multiple of it",
          unit="s", gt=0),
    Param("residual_scale", float, REQUIRED, "command added per unit of residual action",
          gt=0, shape=PER_ACTUATOR),
    Param("command_scale", float, REQUIRED, "command per unit of direct action", gt=0, shape=PER_ACTUATOR),
    Param("effort_weight", float, REQUIRED, "weight of the effort term of the reward", ge=0),
    Param("sensor_noise_std", float, 0.0, "standard deviation of the Gaussian noise on what the "
          "controller measures (drawn from the env's np_random)", ge=0),
    Param("task", str, "paper", "`paper`: the paper's case; `benchmark`: conditions drawn at "
          "reset(seed=...)", choices=TASKS),
    Param("action_delay", int, 0, "control periods between a command and its application", ge=0),
    Param("render_mode", str, None, "`rgb_array`: render() returns an image", choices=("rgb_array",),
          optional=True),
)
SHARED = {p.name: p for p in SHARED_PARAMS}

#: MuJoCo's bound on a value it accepts (mjMAXVAL): a larger control is discarded (mjWARN_BADCTRL)
MJ_MAXVAL = 1e10

#: MuJoCo warnings after which the step is not to be trusted: a bad state that MuJoCo reset by
#: itself, a control it discarded, contacts or constraints it dropped for lack of room
DIVERGENCE_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADCTRL,
    mujoco.mjtWarning.mjWARN_CONTACTFULL,
    mujoco.mjtWarning.mjWARN_CNSTRFULL,
)


class ControlledEnv(gym.Env, EzPickle):
    """Base class: two clocks, action modes, validation, metrics and divergence checks.

    A scenario on the contract declares data (``controllers``, ``default_controller``,
    ``command_names``, ``obs_fields``, ``scenario_params``, ``reset_options``) and implements the
    ``_scenario_*`` hooks; it writes no ``__init__``. The base calls the hooks in this order, and
    only in it (tests/core/test_contract.py holds it):

    construction ``Env(**kwargs)``
        1. every keyword checked against ``params`` (its ``Param``: type, bounds, choices, length;
           an unknown name is refused), then ``control_dt`` a whole multiple of ``physics_dt``;
        2. ``_scenario_check(kw)``: the relations between keywords the table cannot state;
        3. ``EzPickle`` set up from the keywords as given;
        4. ``_scenario_build(kw) -> ScenarioSetup``: the model, the controller, the episode length,
           the actuators' scales and limit, the observation scales; then the spaces and clocks.
    ``reset(seed, options)``
        1. the options checked against ``reset_options``;
        2. ``_scenario_sample_task(rng)`` (``task="benchmark"`` only), then ``mj_resetData``;
        3. ``_scenario_reset(options)``, then ``mj_forward``;
        4. ``_scenario_classical_command()`` (the measurement at t_0 and u_c(0));
        5. ``_scenario_obs_values()`` (the observation, built from ``obs_fields``).
    ``step(action)``
        1. the command from the action (``command_from_action``), delayed, ``_actuator_command``;
        2. ``_advance_physics(u, t)``, which calls ``_scenario_record(u, t)`` at each metrics sample;
        3. ``_scenario_classical_command()`` (the measurement at t_k+1 and u_c(k+1));
        4. ``_scenario_reward_terms(u)``, 5. ``_scenario_terminated()``, 6. ``_scenario_obs_values()``,
           7. ``_scenario_cost_terms(u)``, 8. ``_scenario_info()``; 9. at the episode's end
           ``_scenario_metrics()``.

    A hook reads the state (MuJoCo's data, the controller, the public attributes the base keeps:
    ``classical_command``, ``applied_command``, ``task_conditions``, ``time``) or the public,
    documented attributes its scenario sets (e.g. the measurement the controller saw); no hook
    leaves a hidden attribute for a later one.
    """

    #: the classical controllers (keyword ``controller``) and the default; the registry reads them
    controllers: tuple[str, ...] = ()
    default_controller: str = ""
    #: the actuator commands (the action's entries), in order
    command_names: tuple[str, ...] = ()
    #: the observation, entry by entry, in order: ``obs_names`` and the scales come from it
    obs_fields: tuple[ObsField, ...] = ()
    #: the scenario's keywords, and the shared ones it gives a default (``SHARED[name].replace``)
    scenario_params: tuple[Param, ...] = ()
    #: the keys ``reset(options=...)`` takes
    reset_options: tuple[Param, ...] = ()
    #: ``"module:Class"`` of the scenario's ``core.batched.BatchedScenario``: N envs stepped at once in
    #: the native vector env (None: its batches step env by env)
    batched: str | None = None
    #: every keyword: ``controller``, then ``scenario_params``, then the other ``SHARED_PARAMS``
    #: (set for each scenario on the contract when its class is created)
    params: tuple[Param, ...] = ()

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if not cls.controllers:  # declares nothing (an abstract class): its __init__ refuses
            return
        own = {p.name for p in cls.scenario_params}
        controller = Param("controller", str, cls.default_controller,
                           "the classical controller (the base of the residual)", choices=cls.controllers)
        cls.params = (controller, *cls.scenario_params, *(p for p in SHARED_PARAMS if p.name not in own))
        names = [p.name for p in cls.params]
        if len(set(names)) != len(names):
            raise TypeError(f"{cls.__name__} declares a keyword twice: {sorted(names)}")
        for p in cls.params:  # a declaration that refuses its own default is a bug in the table
            if p.default is REQUIRED:
                raise TypeError(f"{cls.__name__} must give {p.name} a default "
                                f"(SHARED[{p.name!r}].replace(default=...) in scenario_params)")
            p.check(p.default, len(cls.command_names))
        cls.__signature__ = inspect.Signature([
            inspect.Parameter(p.name, inspect.Parameter.KEYWORD_ONLY, default=p.default,
                              annotation=p.type_name()) for p in cls.params])
        cls.__doc__ = fill_docstring(cls.__doc__, {"[[ARGUMENTS]]": arguments_table(cls.params),
                                                   "[[OBSERVATION]]": observation_table(cls.obs_fields)})

    def __init__(self, **kwargs):
        cls = type(self)
        if not cls.params:
            raise TypeError(f"{cls.__name__} declares no controllers: a scenario on the contract "
                            "declares controllers, command_names, obs_fields and scenario_params")
        m = len(cls.command_names)
        kw = check_keywords(cls.params, kwargs, owner=cls.__name__, n_actuators=m)
        # the one relation every scenario has (each keyword alone passed its Param)
        _, _, self.n_substeps = check_time_steps(kw.control_dt, kw.physics_dt)
        self._scenario_check(kw)
        EzPickle.__init__(self, **kwargs)
        self.keywords = kw
        self.controller_name = kw.controller
        self.effort_weight = kw.effort_weight
        self.sensor_noise_std = kw.sensor_noise_std
        setup = self._scenario_build(kw)
        self._check_setup(setup)
        self.mj_model, self.mj_data = setup.model, setup.data
        self.control_dt = float(kw.control_dt)
        self.physics_dt = float(kw.physics_dt)
        self.n_steps = int(setup.n_steps)
        self.action_mode = kw.action_mode
        self.task = kw.task
        self.task_conditions: dict[str, Any] = {}
        self.action_delay = int(kw.action_delay)
        self._pending_commands: deque | None = None
        self._cost_total = 0.0
        self._cost_sums: dict[str, float] = {}
        self.command_names = cls.command_names
        # the scenario's resolved scales and limit (its keywords, or values derived from them)
        self.residual_scale = self._per_actuator(setup.residual_scale, m)
        self.command_scale = self._per_actuator(setup.command_scale, m)
        limit = setup.command_limit
        self.command_limit = None if limit is None else self._per_actuator(limit, m)
        self.obs_names = tuple(f.name for f in cls.obs_fields)
        self._obs_scale = np.array([setup.obs_scales[f.scale] for f in cls.obs_fields])
        # the values in obs_fields order, as one tuple (itemgetter of one name gives a bare value)
        getter = operator.itemgetter(*self.obs_names)
        self._obs_getter = getter if len(self.obs_names) > 1 else (lambda values: (getter(values),))
        self.render_mode = kw.render_mode
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / self.control_dt}
        self.metrics_every_substep = bool(setup.metrics_every_substep)
        self.mj_model.opt.timestep = self.physics_dt
        self._bind_data_views()
        self.action_space = spaces.Box(-1.0, 1.0, shape=(m,), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(len(self.obs_names),), dtype=np.float32)
        self._renderer = None
        self._step_count = 0
        self._needs_reset = True  # step() before the first reset() is an error, not an AttributeError
        self.classical_command = np.zeros(m)
        self.applied_command = np.zeros(m)

    @staticmethod
    def _per_actuator(value, m: int) -> np.ndarray:
        """``value`` (one number, or one per actuator; checked by its ``Param``) as an array of m."""
        return np.broadcast_to(np.asarray(value, dtype=float), (m,)).copy()

    def _check_setup(self, setup: ScenarioSetup) -> None:
        """What ``_scenario_build`` returned is complete: an episode of >= 1 step (a scenario's
        ``_scenario_check`` refuses a duration shorter than a control period; this is the guard for
        one that does not) and a value for every observation scale its ``obs_fields`` name."""
        if int(setup.n_steps) < 1:
            raise ValueError(f"the episode must last at least one control period "
                             f"({self.keywords.control_dt} s); its duration gives {setup.n_steps} steps")
        missing = sorted({f.scale for f in self.obs_fields} - set(setup.obs_scales))
        if missing:
            raise TypeError(f"{type(self).__name__}._scenario_build gives no value for the observation "
                            f"scales {missing} (obs_fields name them)")

    #: ``render_fps`` is set per instance: 1 / control_dt (one frame per env step plays at real time;
    #: baselines.video keeps every k-th frame for a lighter video)
    metadata = {"render_modes": ["rgb_array"]}

    #: reward given on the step a simulation diverges (the episode then terminates)
    divergence_penalty: float = 100.0

    # ---- time -------------------------------------------------------------------
    @property
    def metrics_dt(self) -> float:
        """Spacing of the metrics samples (s)."""
        return self.physics_dt if self.metrics_every_substep else self.control_dt

    @property
    def time(self) -> float:
        """Time since reset (s), a whole number of control periods."""
        return self._step_count * self.control_dt

    # ---- gymnasium API ----------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"reset options must be a dict or None, got {type(options).__name__}")
        # the options are declared, and checked like the keywords
        options = check_keywords(self.reset_options, options or {}, what="reset option",
                                 owner=f"{type(self).__name__}.reset()", n_actuators=len(self.command_names))
        super().reset(seed=seed)
        self._needs_reset = True  # until this reset has succeeded
        self._step_count = 0
        self._pending_commands = None
        self._cost_total, self._cost_sums = 0.0, {}
        # drawn first, so that the same seed gives the same conditions whatever else draws later
        self.task_conditions = (dict(self._scenario_sample_task(self.np_random))
                                if self.task == "benchmark" else {})
        mujoco.mj_resetData(self.mj_model, self.mj_data)
        self._scenario_reset(options)
        mujoco.mj_forward(self.mj_model, self.mj_data)
        self.classical_command = self._scenario_classical_command()
        self.applied_command = np.zeros_like(self.classical_command)
        obs = self._observation()
        bad = self._state_problem() or self._nonfinite_problem(obs, {}, self.classical_command)
        if bad is not None:
            raise RuntimeError(f"{type(self).__name__} cannot start: {bad} right after reset(); "
                               "check the keyword arguments (a degenerate geometry or parameter)")
        self._needs_reset = False
        return obs, {"time": 0.0, "conditions": dict(self.task_conditions)}

    def command_from_action(self, action) -> np.ndarray:
        """The actuator command the env applies for ``action`` (validates and clips)."""
        a = np.asarray(action, dtype=float)
        if a.shape != self.action_space.shape:
            raise ValueError(
                f"action must have shape {self.action_space.shape} "
                f"({', '.join(self.command_names)}), got shape {a.shape}"
            )
        a = a.tolist()
        if not all(map(math.isfinite, a)):
            raise ValueError(f"action must be finite (no NaN or inf), got {a}")
        # Per entry in Python floats, for speed (an action has a handful of entries, and each numpy
        # call on them costs more than the arithmetic): the same IEEE operations in the same order as
        # the array form, so the same bits (``clip`` is np.clip's, a NaN kept). The action is clipped
        # to [-1, 1] (documented), then scaled.
        if self.action_mode == "residual":
            u = [c + s * clip(x, 1.0) for c, s, x in
                 zip(self.classical_command.tolist(), self.residual_scale.tolist(), a, strict=True)]
        else:
            u = [s * clip(x, 1.0) for s, x in zip(self.command_scale.tolist(), a, strict=True)]
        if self.command_limit is not None:  # u has m entries (the zip above is strict), as the limit
            u = [clip(x, lim) for x, lim in zip(u, self.command_limit.tolist(), strict=False)]
        return np.array(u)

    def step(self, action):
        self._require_reset()
        self.applied_command = self._delayed(self.command_from_action(action))
        u = self._actuator_command(self.applied_command)  # what the actuators receive (and metrics see)
        warnings_before = self._warning_number.tolist()
        self._advance_physics(u, self.time)
        self._step_count += 1
        # the exact checks run only when a cheap one (a changed counter, a non-finite sum) fails
        cause = None
        if self._warning_number.tolist() != warnings_before:
            cause = self._warning_problem(np.array(warnings_before)[self._DIVERGENCE_WARNINGS])
        if cause is None and not self._state_fine():
            cause = self._state_problem()
        if cause is None:
            self.classical_command = self._scenario_classical_command()
            terms = self._scenario_reward_terms(u)
            terminated = self._scenario_terminated()
            obs = self._observation()
            reward = sum(terms.values())
            # a sum is finite only if every entry is (NaN and inf propagate; the float32 observation
            # summed in float64 cannot overflow); a non-finite one may be an overflow: then decide exactly.
            # Python's sum of the values as floats: cheaper than a numpy reduction on a short array
            if not (math.isfinite(reward) and math.isfinite(sum(obs.tolist()))
                    and math.isfinite(sum(self.classical_command.tolist()))):
                cause = self._nonfinite_problem(obs, terms, self.classical_command)
        if cause is not None:
            terms = reward = terminated = obs = None
        return self._step_tail(u, cause, terms, reward, terminated, obs)

    def _step_tail(self, u: np.ndarray, cause: str | None, terms, reward, terminated, obs):
        """The rest of ``step`` once the step's outcome is known: the divergence outcome (if ``cause``),
        the cost, the info, the episode's metrics at its end. ``terms``, ``reward``, ``terminated`` and
        ``obs`` are the scenario's (ignored on divergence). The batched envs (``core.batched``) finish
        an ending step of each env here too, so the two cannot differ."""
        info: dict[str, Any] = {"time": self.time, "diverged": cause is not None}
        if cause is not None:
            terms = {"divergence": -self.divergence_penalty}
            reward = -self.divergence_penalty
            terminated = True
            obs = np.zeros(self.observation_space.shape, dtype=np.float32)
            info["divergence"] = cause
            cost_terms = {"diverged": 1.0}
        else:
            cost_terms = {k: float(v) for k, v in self._scenario_cost_terms(u).items()}
        truncated = (not terminated) and self._step_count >= self.n_steps
        info["reward_terms"] = terms
        info["cost"] = float(sum(cost_terms.values()))
        info["cost_terms"] = cost_terms
        self._cost_total += info["cost"]
        for k, v in cost_terms.items():
            self._cost_sums[k] = self._cost_sums.get(k, 0.0) + v
        info.update(self._scenario_info())
        if terminated or truncated:
            info["metrics"] = self._episode_metrics()
        return obs, float(reward), bool(terminated), bool(truncated), info

    def _episode_metrics(self) -> dict:
        """The episode's metrics at its end: the scenario's, with the cost's totals."""
        return {**self._scenario_metrics(), "cost": self._cost_total, "violated": self._cost_total > 0,
                "cost_terms": dict(self._cost_sums)}

    def _delayed(self, command: np.ndarray) -> np.ndarray:
        """The command the actuators get this step: ``command`` itself, or with ``action_delay=d``
        the one computed d steps ago (the first command over the first d steps)."""
        if self.action_delay == 0:
            return command
        if self._pending_commands is None:
            self._pending_commands = deque([command] * self.action_delay)
        self._pending_commands.append(command)
        return self._pending_commands.popleft()

    def _saturated(self, command: np.ndarray) -> bool:
        """Whether some actuator's applied command is at ``command_limit`` (False without one): the
        ``saturation`` cost term of the scenarios whose papers or keywords bound the actuators."""
        return self.command_limit is not None and bool(np.any(np.abs(command) >= self.command_limit))

    def _require_reset(self) -> None:
        """Raise if the env has not been reset (fresh, unpickled, or its last reset failed)."""
        if self._needs_reset:
            raise RuntimeError(f"{type(self).__name__}.step() before reset(): call reset() first")

    def classical_episode(self, seed: int | None = 0) -> dict:
        """Run one whole episode with the zero residual (the classical controller) and return
        its metrics, with ``diverged`` true if it diverged or terminated early. Residual mode only."""
        if self.action_mode != "residual":
            raise ValueError("classical_episode needs action_mode='residual' (the zero residual)")
        self.reset(seed=seed)
        zero = np.zeros(self.action_space.shape)
        while True:
            _, _, terminated, truncated, info = self.step(zero)
            if terminated or truncated:
                break
        return {**info["metrics"], "diverged": bool(info["diverged"] or terminated)}

    _DIVERGENCE_WARNINGS = np.array([int(w) for w in DIVERGENCE_WARNINGS])

    def _warning_counts(self) -> np.ndarray:
        """MuJoCo's counts of the DIVERGENCE_WARNINGS (reset to zero by ``mj_resetData``)."""
        return self.mj_data.warning.number[self._DIVERGENCE_WARNINGS].copy()

    def _warning_problem(self, before: np.ndarray) -> str | None:
        """The MuJoCo warnings that fired since ``before``, in words, or None."""
        fired = np.nonzero(self._warning_counts() > before)[0]
        if fired.size == 0:
            return None
        names = [mujoco.mjtWarning(int(self._DIVERGENCE_WARNINGS[i])).name for i in fired]
        return f"MuJoCo warning {', '.join(names)} (MuJoCo reset the state or discarded a command)"

    #: below this sum of squares every entry is within MJ_MAXVAL (each square is at most the sum),
    #: with a margin far wider than the sum's rounding
    _SQUARES_WITHIN_MAXVAL = 0.99 * MJ_MAXVAL**2

    def _bind_data_views(self) -> None:
        """Views of the ``mj_data`` arrays ``step`` checks, made once (each ``mj_data.<name>`` builds a
        new array object): live views of MuJoCo's memory, valid while ``mj_data`` is."""
        d = self.mj_data
        self._warning_number = d.warning.number
        self._ctrl = d.ctrl  # written by ``_advance_physics`` every step
        self._state_views = (d.qpos, d.qvel)
        self._input_views = (self._ctrl, d.qfrc_applied, d.xfrc_applied.ravel())

    _DATA_VIEWS = ("_warning_number", "_ctrl", "_state_views", "_input_views")

    def _state_fine(self) -> bool:
        """True only if ``_state_problem()`` would find nothing: a finite sum (of the state) or sum of
        squares (of the inputs) has no NaN or inf in it, and a sum of squares below
        ``_SQUARES_WITHIN_MAXVAL`` no entry beyond MJ_MAXVAL. False when unsure (a huge but finite
        state, or something wrong): then ``_state_problem`` decides. A sum overflows only beyond 1e300
        and squares beyond 1e154, where MuJoCo has already flagged the state, or an input is beyond
        MJ_MAXVAL (then a divergence anyway)."""
        q, v = self._state_views
        # Python's sum of the short qpos/qvel lists, and MuJoCo's own dot product for the inputs
        # (xfrc_applied is 6 per body): each cheaper than a call to np.dot on these sizes
        if not math.isfinite(sum(q.tolist()) + sum(v.tolist())):
            return False
        dot = mujoco.mju_dot
        c, f, x = self._input_views
        return dot(c, c) + dot(f, f) + dot(x, x) <= self._SQUARES_WITHIN_MAXVAL

    def _state_problem(self) -> str | None:
        """A non-finite state, or a control or applied force that is non-finite or beyond MuJoCo's
        bound (it would discard the control, or integrate an absurd force), in words, or None."""
        d = self.mj_data
        if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            return "non-finite MuJoCo state (qpos/qvel)"
        for name in ("ctrl", "qfrc_applied", "xfrc_applied"):
            v = getattr(d, name)
            if v.size and not (np.abs(v) <= MJ_MAXVAL).all():  # also False for NaN
                return f"non-finite or huge (> {MJ_MAXVAL:g}) data.{name}"
        return None

    @staticmethod
    def _nonfinite_problem(obs, terms: dict, classical) -> str | None:
        """Which of observation, reward terms and classical command is non-finite, or None."""
        if not np.isfinite(obs).all():
            return "non-finite observation"
        if not all(np.isfinite(v) for v in terms.values()):
            return "non-finite reward"
        if not np.isfinite(classical).all():
            return "non-finite classical command"
        return None

    def __deepcopy__(self, memo):
        """A true copy of the running env (see the module docstring); the renderer is not copied.

        Without this, ``EzPickle``'s ``__getstate__`` would make ``deepcopy`` build a fresh,
        un-reset env from the constructor arguments."""
        new = type(self).__new__(type(self))
        memo[id(self)] = new
        for k, v in self.__dict__.items():
            if k not in self._DATA_VIEWS:  # a copied view would be a frozen array, not the copy's data
                new.__dict__[k] = None if k == "_renderer" else copy.deepcopy(v, memo)
        if "mj_data" in new.__dict__:
            new._bind_data_views()
        return new

    # ---- rendering ----------------------------------------------------------------
    #: size (pixels) of the images ``render()`` returns (the models' offscreen buffers are 640 x 480)
    render_width: int = 640
    render_height: int = 480
    #: colour of the backdrop drawn behind the robot (RGBA): no image is a black void
    render_backdrop_rgba: tuple[float, float, float, float] = (0.72, 0.78, 0.85, 1.0)

    def render(self):
        """An RGB image (``render_height`` x ``render_width`` x 3, uint8) of the current state from
        the scenario's camera, in front of a backdrop, with the scenario's extra drawings.

        Everything drawn here is added to the renderer's scene, never to the MuJoCo model, so
        rendering cannot change the physics."""
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.mj_model, self.render_height, self.render_width)
        self._renderer.update_scene(self.mj_data, camera=self._render_camera())
        scene = self._renderer.scene
        self._render_scene_extras(scene)
        self._add_backdrop(scene)
        return self._renderer.render()

    def _render_scene_extras(self, scene: mujoco.MjvScene) -> None:
        """Hook: draw what the MuJoCo model does not show (e.g. cables whose forces are computed
        in Python) into ``scene`` after ``update_scene``, with ``_scene_add``. Default: nothing."""

    @staticmethod
    def _scene_add(scene: mujoco.MjvScene, kind: mujoco.mjtGeom, rgba, *, size=(0.0, 0.0, 0.0),
                   pos=(0.0, 0.0, 0.0), mat=None, start=None, end=None, width: float = 0.0) -> None:
        """Append one visual-only geom to ``scene``: ``kind`` at ``pos`` (rotation ``mat``, 3 x 3),
        or, given ``start`` and ``end``, a connector of that ``width`` (capsule, cylinder, line,
        ...) between the two points. Ignored when the scene is full."""
        if scene.ngeom >= scene.maxgeom:
            return
        g = scene.geoms[scene.ngeom]
        rot = np.eye(3) if mat is None else np.asarray(mat, dtype=float)
        mujoco.mjv_initGeom(g, int(kind), np.asarray(size, dtype=float), np.asarray(pos, dtype=float),
                            rot.ravel(), np.asarray(rgba, dtype=np.float32))
        if start is not None:
            mujoco.mjv_connector(g, int(kind), float(width), np.asarray(start, dtype=float),
                                 np.asarray(end, dtype=float))
        scene.ngeom += 1

    def _add_backdrop(self, scene: mujoco.MjvScene) -> None:
        """A plane facing the camera just behind the farthest thing in the scene, wider than the
        view: the table under a top-down view (shadows fall close to what casts them), the wall
        behind an oblique one (beyond its floor). In the scene only, not in the MuJoCo model."""
        cams = scene.camera
        eye = 0.5 * (np.asarray(cams[0].pos, dtype=float) + np.asarray(cams[1].pos, dtype=float))
        fwd = np.asarray(cams[0].forward, dtype=float)
        up = np.asarray(cams[0].up, dtype=float)
        right = np.cross(fwd, up)
        depth = 0.0
        for i in range(scene.ngeom):  # far side of each geom's bounding sphere (a plane: its extent)
            g = scene.geoms[i]
            size = g.size[:2] if g.type == mujoco.mjtGeom.mjGEOM_PLANE else g.size
            depth = max(depth, float(np.dot(g.pos - eye, fwd) + np.linalg.norm(size)))
        depth += 0.02 * float(self.mj_model.stat.extent)
        near = float(cams[0].frustum_near)
        half_h = max(abs(cams[0].frustum_top), abs(cams[0].frustum_bottom)) * depth / near
        half_w = max(half_h * self.render_width / self.render_height, cams[0].frustum_width * depth / near)
        self._scene_add(scene, mujoco.mjtGeom.mjGEOM_PLANE, self.render_backdrop_rgba,
                        size=(2.0 * half_w, 2.0 * half_h, 1.0), pos=eye + depth * fwd,
                        mat=np.column_stack([right, up, -fwd]))  # its normal faces the camera
        backdrop = scene.geoms[scene.ngeom - 1]
        backdrop.specular, backdrop.shininess = 0.0, 0.0  # matte: no glare from the model's lights

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ---- hooks for scenarios ----------------------------------------------------
    def _advance_physics(self, u: np.ndarray, t0: float) -> None:
        """Hold ``u`` on MuJoCo's actuators over one control period starting at ``t0``, with
        the metrics samples. A scenario whose own force law must be evaluated at every physics
        step (e.g. cables) overrides this and calls ``_scenario_record`` itself."""
        self._ctrl[:] = u  # mj_data.ctrl, through the view bound once (see _bind_data_views)
        if self.metrics_every_substep:  # slower: one metrics sample per physics step
            for i in range(self.n_substeps):
                self._scenario_record(u, t0 + i * self.physics_dt)
                mujoco.mj_step(self.mj_model, self.mj_data)
        else:  # one sample at t_k; the command is held over [t_k, t_k+1)
            self._scenario_record(u, t0)
            mujoco.mj_step(self.mj_model, self.mj_data, nstep=self.n_substeps)

    def _render_camera(self):
        return -1

    def _actuator_command(self, command: np.ndarray) -> np.ndarray:
        """MuJoCo's actuator inputs for a command in the controller's space (identity unless
        the controller commands, e.g., Cartesian forces); held over the control period."""
        return command

    def _scenario_check(self, kw: Keywords) -> None:
        """Raise ``ValueError`` naming the keywords whose values do not fit together (each one
        alone has passed its ``Param``). Called before anything is built. Default: none."""

    def _scenario_build(self, kw: Keywords) -> ScenarioSetup:
        """Build the model, the controller and whatever the scenario keeps, from the checked
        keywords; return what the base needs (``ScenarioSetup``)."""
        raise NotImplementedError

    def _scenario_obs_values(self) -> Mapping[str, float]:
        """The raw value (in its ``ObsField.unit``) of every observation entry, by name."""
        raise NotImplementedError

    def _scenario_reset(self, options: dict) -> None:
        raise NotImplementedError

    def _scenario_classical_command(self) -> np.ndarray:
        """Measure at the current instant and return the classical controller's command."""
        raise NotImplementedError

    def _observation(self) -> np.ndarray:
        """The observation: ``_scenario_obs_values()`` in ``obs_fields`` order, each divided by its
        scale (float32)."""
        values = self._scenario_obs_values()
        if self._step_count == 0 and set(values) != set(self.obs_names):  # once per episode
            raise TypeError(f"{type(self).__name__}._scenario_obs_values gives {sorted(values)}; "
                            f"obs_fields declare {sorted(self.obs_names)}")
        raw = np.array(self._obs_getter(values))
        return (raw / self._obs_scale).astype(np.float32)

    def _scenario_record(self, command: np.ndarray, t: float) -> None:
        """Add one metrics sample at time ``t`` (the state in mj_data is at ``t``)."""
        raise NotImplementedError

    def _scenario_reward_terms(self, command: np.ndarray) -> dict[str, float]:
        raise NotImplementedError

    def _scenario_terminated(self) -> bool:
        return False

    def _scenario_sample_task(self, rng: np.random.Generator) -> dict[str, Any]:
        """``task="benchmark"``: draw this episode's conditions from ``rng`` (called first in
        ``reset``, before ``_scenario_reset``, which applies ``self.task_conditions``). Return
        plain floats/ints/strings (they go into the reset info and the results rows)."""
        raise NotImplementedError(f"{type(self).__name__} has no benchmark task distribution")

    def _scenario_cost_terms(self, command: np.ndarray) -> dict[str, float]:
        """The constraints violated on this step, each 0.0 or 1.0 by name (``info["cost_terms"]``),
        from the state after the step. Every registered scenario declares its own (a registry test
        holds that); the base has none, so a scenario without constraints costs 0."""
        return {}

    def _scenario_info(self) -> dict:
        return {}

    def _scenario_metrics(self) -> dict:
        raise NotImplementedError
