"""Baseline policies with Stable-Baselines3's ``PolicyPredictor`` interface.

Every policy has ``predict(obs, state=None, episode_start=None, deterministic=False)
-> (action, state)``, so one evaluation runner (``baselines.runner``) scores the
papers' classical controllers, trivial baselines and trained SB3 agents alike.

``make_policy(name_or_path, env)`` builds one:

* a classical controller name (one of ``ENVS[env_id].controllers``):
  in residual mode the zero residual (the env must have been built with
  ``controller=NAME``); in direct mode the action ``u_c / command_scale``, read in
  float64 from ``env.unwrapped.classical_command``, so both modes give the same
  trajectory;
* ``"zero"``: the zero action (in residual mode: the env's own controller);
* ``"random"``: uniform actions in [-1, 1], seeded;
* a path to an SB3 ``.zip``: the trained model; its algorithm comes from the JSON
  sidecar ``<model>.json`` written by ``agents`` (keys ``algo``, ``env_id``,
  ``env_kwargs``, ``command``, ...), otherwise SAC, TD3 and PPO are tried.

The classical policies read the command from the env they were built for, so they
serve that single env (batched observations of size 1 are accepted).
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from fo_envs.registry import ENVS

#: names of the non-classical built-in baselines
OTHER_POLICIES = ("zero", "random")
#: algorithms tried, in order, when a model has no sidecar naming its algorithm
FALLBACK_ALGOS = ("SAC", "TD3", "PPO")


@runtime_checkable
class PolicyPredictor(Protocol):
    """SB3's ``stable_baselines3.common.type_aliases.PolicyPredictor``."""

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]: ...


def _env_id(env) -> str | None:
    spec = getattr(env, "spec", None)
    return None if spec is None else spec.id


def classical_names(env) -> tuple[str, ...]:
    """The classical controllers registered for ``env`` (empty if it is not an fo_envs id)."""
    env_id = _env_id(env)
    return ENVS[env_id].controllers if env_id in ENVS else ()


def valid_names(env) -> tuple[str, ...]:
    return (*classical_names(env), *OTHER_POLICIES)


def _batch_shape(obs, env) -> tuple[int, ...]:
    """Leading batch dimensions of ``obs`` relative to the env's observation shape."""
    obs_shape = env.observation_space.shape
    if obs is None or obs_shape is None:
        return ()
    arr = np.asarray(obs)
    n = arr.ndim - len(obs_shape)
    return tuple(arr.shape[:n]) if n > 0 else ()


class ZeroPolicy:
    """The zero action; in residual mode this is the env's classical controller."""

    kind = "other"

    def __init__(self, env, name: str = "zero"):
        self.name = name
        self.env = env
        self._shape = env.action_space.shape

    def predict(self, observation, state=None, episode_start=None, deterministic=False):
        return np.zeros(_batch_shape(observation, self.env) + self._shape), state


class RandomPolicy:
    """Uniform actions in the action space, from its own seeded generator."""

    kind = "other"

    def __init__(self, env, seed: int | None = 0):
        self.name = "random"
        self.env = env
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        self._low = np.asarray(env.action_space.low, dtype=float)
        self._high = np.asarray(env.action_space.high, dtype=float)

    def predict(self, observation, state=None, episode_start=None, deterministic=False):
        shape = _batch_shape(observation, self.env) + self._low.shape
        return self.rng.uniform(self._low, self._high, size=shape), state


class ClassicalPolicy:
    """A paper's classical controller as a policy for the env it was built for.

    Residual mode: the zero residual (the env applies its controller ``name``).
    Direct mode: ``classical_command / command_scale`` (float64), which the env
    scales back to the classical torque (before the same saturation). A command
    beyond ``command_scale`` cannot be expressed (the action is clipped to [-1, 1]);
    the policy then warns once (``RuntimeWarning``).
    """

    kind = "classical"

    def __init__(self, env, name: str):
        base = env.unwrapped
        actual = getattr(base, "controller_name", None)
        if actual != name:
            env_id = _env_id(env) or type(base).__name__
            raise ValueError(
                f"policy {name!r} needs the env built with controller={name!r}, but this env "
                f"runs controller={actual!r}; build it with gym.make({env_id!r}, controller={name!r})"
                f" (baselines.runner.evaluate does this for you)"
            )
        self.name = name
        self.env = env
        self.action_mode = base.action_mode
        self._warned = False

    def predict(self, observation, state=None, episode_start=None, deterministic=False):
        batch = _batch_shape(observation, self.env)
        base = self.env.unwrapped
        if self.action_mode == "residual":
            return np.zeros(batch + self.env.action_space.shape), state
        if int(np.prod(batch)) > 1:
            raise ValueError(
                f"the {self.name!r} policy reads the command of one env; got a batch of {batch} observations"
            )
        action = np.asarray(base.classical_command, dtype=np.float64) / base.command_scale
        if not self._warned and np.any(np.abs(action) > 1.0):
            self._warned = True
            warnings.warn(
                f"the {self.name!r} command {base.classical_command.tolist()} exceeds command_scale "
                f"{base.command_scale.tolist()}: direct mode clips it, so this run departs from the "
                f"residual-mode controller (raise command_scale to avoid this)",
                RuntimeWarning, stacklevel=2,
            )
        return action.reshape(batch + action.shape), state


class AgentPolicy:
    """A trained Stable-Baselines3 model; ``sidecar`` is its JSON metadata (or ``{}``)."""

    kind = "agent"

    def __init__(self, model, path: Path, sidecar: dict[str, Any]):
        self.model = model
        self.path = Path(path)
        self.name = str(path)
        self.sidecar = sidecar

    def predict(self, observation, state=None, episode_start=None, deterministic=False):
        return self.model.predict(
            observation, state=state, episode_start=episode_start, deterministic=deterministic
        )


# ---- models -------------------------------------------------------------------------
def model_file(name_or_path: str | Path) -> Path | None:
    """The SB3 zip ``name_or_path`` refers to (``.zip`` optional), or the slim policy file
    ``<model>.policy.pt`` itself; None if it is not a model."""
    p = Path(name_or_path)
    if p.suffix == ".zip" or p.name.endswith(SLIM_SUFFIX):
        return p
    if p.with_name(p.name + ".zip").is_file():
        return p.with_name(p.name + ".zip")
    return None


def sidecar_path(model_path: str | Path) -> Path:
    """``<model>.json`` beside ``<model>.zip`` (``<model>.zip.json`` is accepted too)."""
    p = Path(model_path)
    candidates = [p.with_suffix(".json"), p.with_name(p.name + ".json")]
    if p.name.endswith(SLIM_SUFFIX):  # <model>.policy.pt -> <model>.json
        candidates.insert(0, p.with_name(p.name[: -len(SLIM_SUFFIX)] + ".json"))
    for c in candidates:
        if c.is_file():
            return c
    return candidates[0]


def load_sidecar(model_path: str | Path) -> dict[str, Any]:
    """The model's JSON sidecar as a dict, ``{}`` if there is none."""
    path = sidecar_path(model_path)
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"model sidecar {path} is not valid JSON: {exc}") from exc
    if not isinstance(data, dict):
        raise ValueError(f"model sidecar {path} must hold a JSON object, got {type(data).__name__}")
    return data


def sidecar_env_kwargs(sidecar: dict[str, Any]) -> dict[str, Any]:
    """The env kwargs a model was trained with (``base`` fills in ``controller`` if missing)."""
    kwargs = dict(sidecar.get("env_kwargs") or {})
    if "controller" not in kwargs and sidecar.get("base"):
        kwargs["controller"] = sidecar["base"]
    return kwargs


def load_model(path: str | Path, sidecar: dict[str, Any] | None = None):
    """Load an SB3 model, with the sidecar's ``algo`` or else by trying SAC, TD3, PPO."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"model file {path} does not exist")
    try:
        import stable_baselines3 as sb3
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError(
            "loading a trained model needs stable-baselines3: pip install 'fo-envs[train]'"
        ) from exc
    sidecar = load_sidecar(path) if sidecar is None else sidecar
    algo = sidecar.get("algo")
    if algo == "sbx_sac":  # SBX's SAC in JAX (agents.sbx_sac); its slim .policy.pt needs no JAX
        try:
            import sbx
        except ImportError as exc:
            raise ImportError(f"{path} is an SBX model: pip install 'fo-envs[jax]', or evaluate its slim "
                              f"{SLIM_SUFFIX} file, which needs no JAX") from exc
        return sbx.SAC.load(path)
    if algo:
        cls = getattr(sb3, str(algo).upper(), None)
        if cls is None:
            raise ValueError(f"model sidecar names unknown SB3 algorithm {algo!r} ({sidecar_path(path)})")
        return cls.load(path, device="cpu")
    errors = []
    for name in FALLBACK_ALGOS:
        try:
            return getattr(sb3, name).load(path, device="cpu")
        except Exception as exc:  # noqa: BLE001 - the wrong class fails in many ways
            errors.append(f"{name}: {type(exc).__name__}: {exc}")
    raise ValueError(
        f"could not load {path} as any of {', '.join(FALLBACK_ALGOS)} (no sidecar naming its algo):\n  "
        + "\n  ".join(errors)
    )


#: a slim published model (``agents.train.save_slim_policy``): the policy without its critics
SLIM_SUFFIX = ".policy.pt"
SLIM_FORMAT = "fo-envs slim SB3 policy v1"
#: a slim JAX (SBX) policy: the actor's dense layers as numpy arrays, evaluated with numpy alone
SLIM_MLP_FORMAT = "fo-envs slim MLP policy v1"


class MLPPolicy:
    """A squashed-Gaussian actor's deterministic action in numpy: ``tanh(mean(obs))`` through ReLU
    layers, rescaled to the action space (SB3's ``unscale_action``), as SBX's ``predict`` does.

    Built from a ``SLIM_MLP_FORMAT`` file (``agents.train.save_slim_policy`` of an SBX model); the
    layers are ``(kernel (in, out), bias)`` in float32. Equal to SBX's own ``predict`` to float32
    rounding (XLA and numpy sum the products in different orders).
    """

    def __init__(self, layers, observation_space, action_space, activation: str = "relu",
                 output: str = "tanh"):
        if activation != "relu" or output != "tanh":
            raise ValueError(f"MLPPolicy knows activation 'relu' and output 'tanh', got {activation!r}, "
                             f"{output!r}")
        self.layers = [(np.asarray(w, dtype=np.float32), np.asarray(b, dtype=np.float32)) for w, b in layers]
        self.observation_space = observation_space
        self.action_space = action_space

    def predict(self, observation, state=None, episode_start=None, deterministic=False):
        obs = np.asarray(observation, dtype=np.float32)
        shape = self.observation_space.shape
        single = obs.shape == shape
        x = obs.reshape(-1, int(np.prod(shape)))
        for w, b in self.layers[:-1]:
            x = np.maximum(x @ w + b, 0.0)
        w, b = self.layers[-1]
        a = np.clip(np.tanh(x @ w + b), -1.0, 1.0)
        low, high = self.action_space.low, self.action_space.high
        a = (low + 0.5 * (a + 1.0) * (high - low)).astype(self.action_space.dtype)
        return (a[0] if single else a.reshape(-1, *self.action_space.shape)), state


def load_slim_policy(path: str | Path, device: str = "cpu"):
    """The SB3 policy of a slim file, ready for ``predict`` (eval mode); an :class:`MLPPolicy` for a
    ``SLIM_MLP_FORMAT`` file (an SBX model's).

    The file holds the policy's class (an SB3 or sb3-contrib one), its constructor arguments
    and its weights without the critics; the class is rebuilt and the weights loaded, so
    ``predict`` is SB3's own and equals the full model's ``predict`` exactly. Any missing
    weight that is not one the file says it dropped is an error.
    """
    import importlib

    try:
        import torch
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError("loading a trained policy needs torch: pip install 'fo-envs[train]'") from exc
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"policy file {path} does not exist")
    # SB3's own files are pickles too (BasePolicy.load uses weights_only=False): the spaces and classes
    saved = torch.load(path, map_location=device, weights_only=False)
    if isinstance(saved, dict) and saved.get("format") == SLIM_MLP_FORMAT:
        return MLPPolicy(saved["layers"], saved["observation_space"], saved["action_space"],
                         saved["activation"], saved["output"])
    if not isinstance(saved, dict) or saved.get("format") != SLIM_FORMAT:
        raise ValueError(f"{path} is not a slim policy file (format {SLIM_FORMAT!r} or {SLIM_MLP_FORMAT!r}, "
                         "from agents.train)")
    module, _, qualname = saved["policy_class"].partition(":")
    if module.split(".")[0] not in ("stable_baselines3", "sb3_contrib"):
        raise ValueError(f"{path}: policy class {saved['policy_class']!r} is not an SB3 or sb3-contrib one")
    policy = getattr(importlib.import_module(module), qualname)(**saved["constructor"])
    missing, unexpected = policy.load_state_dict(saved["state_dict"], strict=False)
    dropped = tuple(saved["dropped"])
    bad = [k for k in missing if not k.startswith(dropped)]
    if bad or unexpected:
        raise ValueError(f"{path}: weights do not fit {qualname}: missing {bad}, unexpected {unexpected}")
    policy.to(device)
    policy.set_training_mode(False)
    return policy


def _check_model_env(policy: AgentPolicy, env) -> None:
    model = policy.model
    for what in ("observation_space", "action_space"):
        want, got = getattr(model, what), getattr(env, what)
        if want.shape != got.shape:
            raise ValueError(
                f"model {policy.path} was trained with {what} of shape {want.shape}, "
                f"but the env has {got.shape}"
            )
    base = env.unwrapped
    expected = sidecar_env_kwargs(policy.sidecar)
    for key in ("controller", "action_mode"):
        attr = "controller_name" if key == "controller" else key
        if key in expected and hasattr(base, attr) and getattr(base, attr) != expected[key]:
            raise ValueError(
                f"model {policy.path} was trained with {key}={expected[key]!r} but the env has "
                f"{key}={getattr(base, attr)!r}; build the env with the sidecar's env_kwargs "
                f"{expected} (baselines.runner.evaluate does this for you)"
            )


# ---- factory ----------------------------------------------------------------------
def make_policy(name_or_path: str | Path, env, *, seed: int | None = 0):
    """The policy ``name_or_path`` for ``env`` (see the module docstring).

    ``seed`` seeds the ``"random"`` policy. Raises ``ValueError`` for unknown names,
    a classical name the env is not built with, or a model that does not fit the env.
    """
    name = str(name_or_path)
    if name in classical_names(env):
        return ClassicalPolicy(env, name)
    if name == "zero":
        return ZeroPolicy(env)
    if name == "random":
        return RandomPolicy(env, seed=seed)
    path = model_file(name_or_path)
    if path is not None:
        if not path.is_file():
            raise ValueError(f"model file {path} does not exist")
        sidecar = load_sidecar(path)
        slim = path.name.endswith(SLIM_SUFFIX)
        policy = AgentPolicy(load_slim_policy(path) if slim else load_model(path, sidecar), path, sidecar)
        _check_model_env(policy, env)
        return policy
    raise ValueError(
        f"unknown policy {name!r}; valid: {', '.join(map(repr, valid_names(env)))} "
        f"or a path to a Stable-Baselines3 model (.zip)"
    )


def policy_kind(name_or_path: str | Path, env_id: str) -> str:
    """``"classical"``, ``"agent"`` or ``"other"`` for a policy name used with ``env_id``."""
    name = str(name_or_path)
    if env_id in ENVS and name in ENVS[env_id].controllers:
        return "classical"
    if name in OTHER_POLICIES:
        return "other"
    return "agent" if model_file(name_or_path) is not None else "other"
