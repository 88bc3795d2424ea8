"""Stable-Baselines3's ``VecEnv`` over fo_envs' native vector env (``fo-envs train --n-envs N``).

``NativeVecEnv(gym.make_vec(id, num_envs=N, autoreset_mode="SameStep"))`` is what SB3's
``DummyVecEnv`` of N ``gym.make`` envs is, in SB3's conventions, with the envs stepped in batches by
worker processes (fo_envs.core.vector):

- ``step_wait`` returns ``(obs, rewards, dones, infos)``; an env whose episode ended has been reset
  already (Gymnasium's same-step autoreset is SB3's), its info holds ``terminal_observation`` and
  ``TimeLimit.truncated`` (truncated and not terminated) beside the env's own final info;
- ``seed(s)`` makes the next ``reset`` seed env i with ``s + i``, as SB3's VecEnvs do;
- each env's info is the env's own dict, taken out of Gymnasium's dict of arrays.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvWrapper

from fo_envs.core.vector import ControlledVectorEnv


def env_info(infos: dict, i: int) -> dict:
    """Env ``i``'s own info dict out of Gymnasium's dict of arrays (a key whose ``_key`` mask is
    False for env i was not in its dict, so it is left out)."""
    out = {}
    for key, value in infos.items():
        if key.startswith("_") and key[1:] in infos:
            continue
        mask = infos.get(f"_{key}")
        if mask is not None and not mask[i]:
            continue
        out[key] = env_info(value, i) if isinstance(value, dict) else _item(value[i])
    return out


def env_infos(infos: dict, n: int) -> list[dict]:
    """``[env_info(infos, i) for i in range(n)]``, each array read once for the n envs (``tolist``
    gives the Python values ``_item`` gives one by one): measured 43 us against 115 us for the
    8 envs of a SCARA batch."""
    out = [{} for _ in range(n)]
    for key, value in infos.items():
        if key.startswith("_") and key[1:] in infos:
            continue
        mask = infos.get(f"_{key}")
        if isinstance(value, dict):
            values = env_infos(value, n)
        elif value.ndim == 1 and value.dtype != object:
            values = value.tolist()
        else:  # rows of a 2-D array, or objects: as env_info gives them
            values = [_item(value[i]) for i in range(n)]
        if mask is None or mask.all():
            for d, v in zip(out, values, strict=True):
                d[key] = v
        else:
            for d, v, present in zip(out, values, mask.tolist(), strict=True):
                if present:
                    d[key] = v
    return out


def _item(x):
    """A NumPy scalar as the Python value the env gave (an array entry or object stays as it is)."""
    return x.item() if isinstance(x, np.generic) else x


class NativeVecEnv(VecEnv):
    """SB3's VecEnv interface to a :class:`ControlledVectorEnv` in same-step autoreset mode."""

    def __init__(self, venv):
        base = venv.unwrapped
        if not isinstance(base, ControlledVectorEnv):
            raise TypeError("NativeVecEnv wraps fo_envs' ControlledVectorEnv (gym.make_vec of an fo_envs "
                            f"id), got {type(base).__name__}")
        if base.autoreset_mode != AutoresetMode.SAME_STEP:
            raise ValueError("NativeVecEnv needs the vector env in same-step autoreset mode (SB3's): "
                             "gym.make_vec(..., autoreset_mode='SameStep'), got "
                             f"{base.autoreset_mode.value!r}")
        self.venv = base
        self._actions = None
        super().__init__(base.num_envs, base.single_observation_space, base.single_action_space)

    def reset(self):
        options = self._options[0] if self._options else {}
        if any(o != options for o in self._options):
            raise ValueError("NativeVecEnv passes one reset options dict to every env; got different ones: "
                             f"{self._options}")
        seeds = self._seeds if any(s is not None for s in self._seeds) else None
        obs, infos = self.venv.reset(seed=seeds, options=options or None)
        self.reset_infos = [env_info(infos, i) for i in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        obs, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        dones = terminated | truncated
        if not dones.any():  # the usual step: every env's info read at once
            out = env_infos(infos, self.num_envs)
            for info in out:
                info["TimeLimit.truncated"] = False
            return obs, rewards.astype(np.float32), dones, out
        out = []
        for i in range(self.num_envs):
            if dones[i]:  # the step's own info, then the reset's in reset_infos (as DummyVecEnv)
                info = env_info(infos["final_info"], i)
                info["terminal_observation"] = infos["final_obs"][i]
                self.reset_infos[i] = {k: v for k, v in env_info(infos, i).items()
                                       if k not in ("final_obs", "final_info")}
            else:
                info = env_info(infos, i)
            info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            out.append(info)
        return obs, rewards.astype(np.float32), dones, out

    def close(self) -> None:
        self.venv.close()

    def _indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, (int, np.integer)):
            return [int(indices)]
        return [int(i) for i in indices]

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        values = self.venv.get_attr(attr_name)
        return [values[i] for i in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        values = list(self.venv.get_attr(attr_name))
        for i in self._indices(indices):
            values[i] = value
        self.venv.set_attr(attr_name, values)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        return self.venv.call_at(self._indices(indices), method_name, *method_args, **method_kwargs)

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._indices(indices))  # the batch's envs are the env classes, unwrapped

    def get_images(self) -> Sequence[np.ndarray | None]:
        return list(self.venv.render())


class ScaledRewardVecEnv(VecEnvWrapper):
    """The learner's reward ``k * r`` (after ``VecMonitor``, which logs the env's own reward): the
    vector form of ``agents.train``'s ``TransformReward`` for one env."""

    def __init__(self, venv: VecEnv, k: float):
        super().__init__(venv)
        self.k = float(k)

    def reset(self):
        return self.venv.reset()

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        return obs, (self.k * rewards).astype(np.float32), dones, infos
