"""Batched scenarios: one step of N envs of a scenario computed with numpy on arrays of N (issue 16,
item 3), for the native vector env (``core.vector``).

A batch of the vector env is N env objects. Stepped one by one, each pays Python's cost of its
controller, reward, observation and info; a scenario with a ``batched`` class (its dotted name on
the env class) has that work done once for the N envs instead, on arrays:

* the command from the action (the base's ``command_from_action``: clip, scale, add, saturate);
* the scenario's physics, its classical command, reward terms, termination, observation and cost
  terms (the ``_batch_*`` hooks a subclass writes, the array forms of the env's ``_scenario_*``);
* the infos, built as Gymnasium's dict of arrays directly.

Bit for bit. Env i of the batch gives exactly the single env's trajectory for its seed, every
field of every step (tests/core/test_batched.py and each scenario's batched test hold it). The
hooks use the same IEEE operations in the same order as the env's own (element-wise numpy on
arrays of N is the per-entry arithmetic; a sum of a few terms is written out left to right, as
the env computes it), and calls whose rounding depends on the array's shape (a BLAS product over
several channels) are made per env on the env's own arrays.

The env objects hold the state between steps. The batch copies it into its arrays when it is built
(``_gather``) and back into the env objects (``_scatter``) before anything reads them: an episode's
end (the env's own ``_step_tail`` then finishes that step: cost, info, metrics, so the two cannot
differ), a divergence, a reset, ``call``/``get_attr``/``set_attr``/``render``. The vector env builds
a new batch after anything that could change an env. Keywords a batched scenario does not cover
(``unsupported``) step env by env, as before.
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence

import numpy as np

from fo_envs.core.contract import Keywords
from fo_envs.core.controlled_env import ControlledEnv
from fo_envs.core.mjutil import PhysicsThreads


def batched_class(env_class: type[ControlledEnv], keywords: Keywords) -> type[BatchedScenario] | None:
    """The scenario's batched class for these keywords, or None (no batched class, or keywords it
    does not cover: the batch then steps env by env)."""
    name = getattr(env_class, "batched", None)
    if name is None:
        return None
    module, _, attr = name.partition(":")
    cls = getattr(importlib.import_module(module), attr)
    # a subclass inherits ``batched``: with a hook of its own the batch would not be its env
    owner = next(c for c in env_class.__mro__ if "batched" in c.__dict__)
    if any(getattr(env_class, h) is not getattr(owner, h) for h in (*STEP_HOOKS, *cls.mirrored)
           if hasattr(owner, h)):
        return None
    return None if cls.unsupported(keywords) is not None else cls


#: the env's step methods every batched class mirrors: a subclass that overrides one steps env by env
#: (its reset and metrics run in the env objects themselves); a batched class names the scenario's
#: own methods it mirrors too (``BatchedScenario.mirrored``)
STEP_HOOKS = ("step", "command_from_action", "_advance_physics", "_actuator_command", "_observation",
              "_scenario_classical_command", "_scenario_reward_terms", "_scenario_terminated",
              "_scenario_obs_values", "_scenario_cost_terms", "_scenario_info", "_scenario_record",
              "_step_tail")


class BatchedScenario:
    """N envs of one scenario, one class and the same keywords, stepped together.

    A subclass writes the array forms of its scenario's hooks (``_batch_*``) and the copies of its
    state between the env objects and its arrays (``_gather``, ``_scatter``)."""

    #: the scenario's own methods (beyond ``STEP_HOOKS``) whose array forms the class is: an env
    #: subclass that overrides one steps env by env (``batched_class``)
    mirrored: tuple[str, ...] = ()

    #: True when N envs of this class step faster in one process than split over a worker process
    #: per core: its physics on threads (``physics``, MuJoCo releases the GIL in ``mj_step``) or one
    #: model for all, and no pickling or pipe; the vector env's default layout then (``core.vector``;
    #: measured per scenario, docs/benchmark.md, "Vector envs")
    in_one_process: bool = False

    #: the threads its envs' models step on (``core.mjutil.PhysicsThreads``): the vector env gives its
    #: batch's; by default this thread alone
    physics: PhysicsThreads = PhysicsThreads(1)

    @classmethod
    def unsupported(cls, kw: Keywords) -> str | None:
        """Why these keywords step env by env (None: the batch covers them). The base covers no
        ``action_delay`` and no per-physics-step metrics; a subclass adds its own."""
        if kw.action_delay:
            return "action_delay > 0"
        if kw.get("metrics_every_substep"):
            return "metrics_every_substep"
        return None

    @classmethod
    def fits(cls, envs: Sequence[ControlledEnv]) -> str | None:
        """Why these envs, as they are now, step env by env (None: the batch can step them). Asked
        whenever a batch is to be built (after a reset or anything that could change an env), e.g.
        for what a user set on an env's own MuJoCo data that a shared model would not see."""
        return None

    def __init__(self, envs: Sequence[ControlledEnv]):
        self.envs = list(envs)
        self.n = n = len(self.envs)
        e0 = self.envs[0]
        self.residual = e0.action_mode == "residual"
        self.scale = np.stack([e.residual_scale if self.residual else e.command_scale for e in self.envs])
        self.limit = None if e0.command_limit is None else np.stack([e.command_limit for e in self.envs])
        self.obs_scale = np.stack([e._obs_scale for e in self.envs])
        self.control_dt = e0.control_dt
        self.n_steps = np.array([e.n_steps for e in self.envs])
        self.step_count = np.zeros(n, dtype=np.int64)
        m = len(e0.command_names)
        self.classical = np.zeros((n, m))
        self.applied = np.zeros((n, m))
        self.cost_total = np.zeros(n)
        self.cost_sums: dict[str, np.ndarray] = {}
        #: the cost terms each env has sums of, in the order it first had them (the single env's keys: an
        #: env whose first step diverged has only "diverged", the others never have it)
        self.cost_keys: list[tuple[str, ...]] = [()] * n
        self._keys_complete: tuple[str, ...] | None = None  # every env's keys hold these terms
        self.ready = np.zeros(n, dtype=bool)  # reset, and not ended since
        self.failed: dict[int, str] = {}
        for i in range(n):
            self.gather(i)

    # ---- state: env objects <-> arrays ------------------------------------------------
    def gather(self, i: int) -> None:
        """Env i's state (as its own step left it, or its reset) into the arrays."""
        env = self.envs[i]
        self.ready[i] = not env._needs_reset
        self.step_count[i] = env._step_count
        self.classical[i] = env.classical_command
        self.applied[i] = env.applied_command
        self.cost_total[i] = env._cost_total
        self.cost_keys[i] = tuple(env._cost_sums)
        self._keys_complete = None
        for k in set(self.cost_sums) | set(env._cost_sums):
            self.cost_sums.setdefault(k, np.zeros(self.n))[i] = env._cost_sums.get(k, 0.0)
        if self.ready[i]:
            self._gather(i)

    def scatter(self, i: int) -> None:
        """The arrays' state of env i back into env i."""
        if not self.ready[i]:
            return
        env = self.envs[i]
        env._step_count = int(self.step_count[i])
        env.classical_command = self.classical[i].copy()
        env.applied_command = self.applied[i].copy()
        env._cost_total = float(self.cost_total[i])
        env._cost_sums = {k: float(self.cost_sums[k][i]) for k in self.cost_keys[i]}
        self._scatter(i)

    def scatter_all(self) -> None:
        for i in range(self.n):
            self.scatter(i)

    # ---- one step of every env ----------------------------------------------------------
    def step(self, actions):
        """Step every env (each must be ready). Returns ``(obs, rewards, terminated, truncated,
        infos)``: infos is the dict of arrays when no env ended (the usual step), else the list of
        each env's own info dict (then every env was finished by its own ``_step_tail``)."""
        if not self.ready.all():
            i = int(np.flatnonzero(~self.ready)[0])
            self.envs[i]._require_reset()  # raises its own error
            raise RuntimeError(f"env {i} of the batch has ended its episode: reset it before stepping")
        a = np.asarray(actions, dtype=float)
        n, m = self.classical.shape
        if a.shape != (n, m) or not np.isfinite(a).all():  # the env's own error for its row
            bad = [i for i in range(n) if a[i].shape != (m,) or not np.isfinite(a[i]).all()]
            self.envs[bad[0] if bad else 0].command_from_action(actions[bad[0] if bad else 0])
        # ControlledEnv.command_from_action, element-wise: clip to [-1, 1], scale, add, saturate
        # np.clip's bits (NaN kept, -0.0 kept) at a third of its cost on these small arrays
        x = np.minimum(np.maximum(a, -1.0), 1.0)
        u = self.classical + self.scale * x if self.residual else self.scale * x
        if self.limit is not None:
            u = np.minimum(np.maximum(u, -self.limit), self.limit)
        self.applied = u
        act = self._batch_actuator_command(u)
        problems = self._batch_advance(act)  # {env: cause} of a bad physics step
        #: this step's envs whose physics went wrong: the later hooks compute their rows (discarded)
        #: but must not draw noise or touch an env's caches for them, as the single env does not run them
        self.failed = problems
        self.step_count += 1
        for i in problems:  # the env's state as it was when its step went wrong
            self.scatter(i)
        self.classical = self._batch_classical_command()
        terms = self._batch_reward_terms(act)
        terminated = np.asarray(self._batch_terminated(), dtype=bool)
        obs = (self._batch_obs_values() / self.obs_scale).astype(np.float32)
        reward = np.zeros(n)  # Python's sum of the terms, left to right from 0
        for values, present in terms.values():
            reward = reward + (values if present is None else np.where(present, values, 0.0))
        # a finite sum has only finite entries (a non-finite one may be an overflow: then row by row)
        if np.isfinite(reward.sum() + obs.sum(dtype=float) + self.classical.sum()):
            sane = np.ones(n, dtype=bool)
        else:
            sane = (np.isfinite(reward) & np.isfinite(obs).all(axis=1)
                    & np.isfinite(self.classical).all(axis=1))
        truncated = ~terminated & (self.step_count >= self.n_steps)
        if not problems and sane.all() and not (terminated | truncated).any():
            return obs, reward, terminated, truncated, self._fast_infos(act, terms)
        return self._finish_each(act, problems, terms, reward, terminated, obs, sane)

    def _fast_infos(self, act: np.ndarray, terms: dict) -> ColumnInfos:
        """The step's infos, when no env ended, as the columns of what ``stack_infos`` of each env's
        info gives (every mask all True but an optional reward term's)."""
        n = self.n
        cost_terms = self._batch_cost_terms(act)
        cost = np.zeros(n)  # float(sum(cost_terms.values())), left to right from 0
        leaves = [(("time",), self.step_count * self.control_dt),
                  (("diverged",), np.zeros(n, dtype=np.bool_))]
        for k, (values, present) in terms.items():
            if present is None:
                leaves.append((("reward_terms", k), values))
            elif present.any():
                leaves += [(("reward_terms", k), np.where(present, values, 0.0)),
                           (("reward_terms", f"_{k}"), present.copy())]
        leaves.append((("cost",), cost))
        for k, v in cost_terms.items():
            v = np.asarray(v, dtype=float)
            cost += v  # in place: the leaf above is this sum
            self.cost_sums[k] = self.cost_sums.get(k, np.zeros(n)) + v
            leaves.append((("cost_terms", k), v))
        self.cost_total = self.cost_total + cost
        names = tuple(cost_terms)
        if self._keys_complete != names:  # every env has now summed these terms (new ones last)
            self.cost_keys = [(*keys, *(k for k in names if k not in keys)) for keys in self.cost_keys]
            self._keys_complete = names
        leaves += [((k,), v) for k, v in self._batch_info().items()]
        return ColumnInfos(n, leaves)

    def _finish_each(self, act, problems: dict, terms: dict, reward, terminated, obs, sane):
        """A step in which some env ended: each env finishes it in its own ``_step_tail``."""
        out_obs, infos = [], []
        rewards = np.zeros(self.n)
        term, trunc = np.zeros(self.n, dtype=bool), np.zeros(self.n, dtype=bool)
        for i, env in enumerate(self.envs):
            u = act[i].copy()
            if i in problems:  # scattered before the controller ran
                result = env._step_tail(u, problems[i], None, None, None, None)
            else:
                self.scatter(i)
                t = {k: float(v[i]) for k, (v, present) in terms.items() if present is None or present[i]}
                o = obs[i].copy()
                cause = None if sane[i] else env._nonfinite_problem(o, t, env.classical_command)
                if cause is None:
                    result = env._step_tail(u, None, t, float(reward[i]), bool(terminated[i]), o)
                else:
                    result = env._step_tail(u, cause, None, None, None, None)
            o, rewards[i], term[i], trunc[i], info = result
            out_obs.append(o)
            infos.append(info)
            self.gather(i)
            if term[i] or trunc[i]:
                self.ready[i] = False  # until it is reset
        return np.stack(out_obs), rewards, term, trunc, infos

    # ---- the scenario's array hooks (the env's own, for N envs) -----------------------------
    def _gather(self, i: int) -> None:
        """Copy env i's scenario state (controller memory, measurement, physics if the batch has its
        own model, metrics) into the arrays."""
        raise NotImplementedError

    def _scatter(self, i: int) -> None:
        """Copy the arrays' scenario state of env i back into env i (the inverse of ``_gather``)."""
        raise NotImplementedError

    def _batch_actuator_command(self, u: np.ndarray) -> np.ndarray:
        """``_actuator_command`` of each row. Default: the identity."""
        return u

    def _batch_advance(self, act: np.ndarray) -> dict[int, str]:
        """``_advance_physics`` of each env with its metrics sample; return {env: cause} for each env
        whose physics went wrong (the base's checks: MuJoCo's warnings, a non-finite state or input).
        Default: the base's ``_advance_physics`` (the metrics sample at t_k, then the command held
        over the period) of each env's own MuJoCo model, the samples through ``_batch_record``."""
        self._batch_record(act, self.step_count * self.control_dt)
        return self._step_own_models(act)

    def _step_own_models(self, act: np.ndarray) -> dict[int, str]:
        """Hold each row of ``act`` on its env's own MuJoCo model over a control period, with the base's
        checks after it (a changed warning counter, then a non-finite state or input: the env's own
        ``_warning_problem`` and ``_state_problem`` say why); return {env: cause}."""
        problems = {}
        befores = []
        for env, u in zip(self.envs, act, strict=True):
            befores.append(env._warning_number.tolist())
            env._ctrl[:] = u
        self.physics.step([(env.mj_model, env.mj_data, env.n_substeps) for env in self.envs])
        for i, (env, before) in enumerate(zip(self.envs, befores, strict=True)):
            cause = None
            if env._warning_number.tolist() != before:
                cause = env._warning_problem(np.array(before)[env._DIVERGENCE_WARNINGS])
            if cause is None and not env._state_fine():
                cause = env._state_problem()
            if cause is not None:
                problems[i] = cause
        return problems

    def _batch_record(self, act: np.ndarray, t: np.ndarray) -> None:
        """``_scenario_record`` of each env at its time ``t[i]``, before the physics step."""
        raise NotImplementedError

    def _batch_classical_command(self) -> np.ndarray:
        raise NotImplementedError

    def _batch_reward_terms(self, act: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray | None]]:
        """{term: (values, present)}: ``present`` None when every env has the term, else the envs
        whose ``_scenario_reward_terms`` give it (in the env's order of terms)."""
        raise NotImplementedError

    def _batch_terminated(self) -> np.ndarray:
        return np.zeros(self.n, dtype=bool)

    def _batch_obs_values(self) -> np.ndarray:
        """The raw observation (``_scenario_obs_values`` in ``obs_fields`` order), shape (N, n_obs)."""
        raise NotImplementedError

    def _batch_cost_terms(self, act: np.ndarray) -> dict[str, np.ndarray]:
        raise NotImplementedError

    def _batch_info(self) -> dict[str, np.ndarray]:
        """``_scenario_info`` of every env, as arrays of the dtypes ``stack_infos`` gives them."""
        return {}


class ColumnInfos:
    """A batch's infos of a step in which no env ended: Gymnasium's dict of arrays as its leaves (each
    a key path and an array of a row per env), every ``_key`` mask all True unless a leaf ``_key``
    gives it. The native vector env joins the batches' leaves and builds the dict once
    (``to_dict``); through a pipe the leaves travel as one stacked array per dtype and shape.
    Measured on the inertial axis's batches of 8: pickling, loading and merging the dicts of ~30
    small arrays cost ~250 us a step, against a batch's step of ~350 us."""

    __slots__ = ("n", "paths", "arrays")

    def __init__(self, n: int, leaves: list[tuple[tuple[str, ...], np.ndarray]]):
        self.n = n
        self.paths = tuple(p for p, _ in leaves)
        self.arrays = [a for _, a in leaves]

    def __getstate__(self):
        members: dict[tuple, list] = {}
        index = []
        for a in self.arrays:
            group = members.setdefault((a.dtype.str, a.shape[1:]), [])
            index.append(((a.dtype.str, a.shape[1:]), len(group)))
            group.append(a)
        return self.n, self.paths, index, {k: np.stack(v) for k, v in members.items()}

    def __setstate__(self, state):
        self.n, self.paths, index, groups = state
        self.arrays = [groups[k][j] for k, j in index]

    @classmethod
    def join(cls, parts: list[ColumnInfos]) -> ColumnInfos | None:
        """The infos of the batches side by side (None if their leaves differ)."""
        if len(parts) == 1:
            return parts[0]
        first = parts[0]
        if any(p.paths != first.paths for p in parts[1:]):
            return None
        out = cls.__new__(cls)
        out.n, out.paths = sum(p.n for p in parts), first.paths
        out.arrays = [np.concatenate(column) for column in zip(*(p.arrays for p in parts), strict=True)]
        return out

    def to_dict(self) -> dict:
        ones = np.ones(self.n, dtype=np.bool_)
        out = {}
        for path, a in zip(self.paths, self.arrays, strict=True):
            node = out
            for name in path[:-1]:
                if name not in node:
                    node[name], node[f"_{name}"] = {}, ones.copy()
                node = node[name]
            last = path[-1]
            node[last] = a
            if last[0] != "_":  # an explicit mask (its leaf follows the value's) replaces this one
                node[f"_{last}"] = ones.copy()
        return out
