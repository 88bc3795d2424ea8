"""Train a residual agent on top of a classical controller.

``train("fo_envs/ScaraTracking-v0", algo="sac", base="kdhd", steps=200_000)``
builds the env with ``controller=base, action_mode="residual"`` (``base`` defaults
to the env's own default controller, ``ENVS[env_id].default_controller``): the agent's
action in [-1, 1]^m is scaled by ``residual_scale`` and *added* to the classical
command, so the zero action is the classical controller exactly.

Why SAC by default
------------------
* The actions are continuous torques, so DQN-style methods are out; SAC, TD3
  and PPO are the candidates.
* An episode is 3120 steps of a 10-substep MuJoCo simulation plus the
  controller: not free, and the machine is small. Off-policy methods (SAC,
  TD3) reuse every transition many times from a replay buffer; PPO throws its
  rollouts away after a few epochs and typically needs 5-10x more samples on
  continuous control.
* A residual policy must *start* at the zero residual, so that the first
  episodes are the classical controller plus small exploration rather than
  random torques. SAC's deterministic action is ``tanh(mu(s))``: we shrink the
  last layer of ``mu`` (``init_scale``) so it starts at ~0, and start the
  exploration at a small standard deviation (``log_std_init``, the bias of the
  log-std head) instead of SB3's std ~ 1 (which is noise spanning the whole
  +-residual_scale range, i.e. +-20 N m on the SCARA). The automatic entropy
  tuning then adapts the noise, which TD3's fixed Gaussian noise cannot.
  TD3 and PPO are available through ``algo=``; the same near-zero init is
  applied to their actor output (and PPO's ``log_std_init``). ``algo="sbx_sac"`` is the
  same SAC in JAX (SBX, the ``jax`` extra; :mod:`agents.sbx_sac`), with the same recipes
  and init, several times faster on this CPU (docs/benchmark.md, "Training speed").
* Reward scale: the SCARA per-step reward is ~-2e-3 (the episode sums to
  -ISE/1 mm^2 - ICE/(100 N m)^2 ~ -6.5), tiny next to SAC's entropy bonus. The
  learner sees ``reward_scale * r`` (per env in the recipe files, where every entry must state
  it: 10^k so that the default controller's mean per-step reward on the benchmark task scales
  into [0.1, 1); 100 for the SCARA, 1e5 for the ankle, so no one value can be a default); the
  Monitor logs and all evaluations use the env's own reward.
* gamma: a residual torque changes the tracking error within the closed-loop
  time constants of the controller (tens of ms), not over the 15.6 s episode,
  so the credit-assignment horizon is short. ``gamma=0.98`` (horizon ~50 steps
  = 0.25 s) keeps the critic's targets well conditioned; gamma near 1 with
  3120-step episodes would make the values large and slow to learn for no gain.

Recipes: the defaults of a run (steps, base, env kwargs, reward scale, eval_freq and the
hyperparameters) come from the env's entry in ``agents/hyperparams/<algo>.yml``
(:mod:`agents.recipes`); arguments given to :func:`train` override them. The sidecar
records the recipe file, the entry and its hash.

Checkpoint selection (the rule in :mod:`fo_envs.core.seeds`): every ``eval_freq`` steps and
at the end, the policy plays the validation episodes ``validation_seeds(validation_episodes)``
deterministically (:class:`agents.callbacks.ValidationCallback`); the saved model is the
checkpoint with the highest mean validation return, and the sidecar's ``validation`` entry
lists every checkpoint's returns, the one selected and why. No test seed is ever used.

Outputs, in ``out_dir``: ``<name>.zip`` (the full SB3 model of the selected checkpoint:
policy, critics, optimisers; for resuming and inspection, git-ignored under results/),
``<name>.policy.pt`` (the slim published model: the actor's weights and the spaces, what
evaluation needs, loaded by ``baselines.policies.make_policy``), ``<name>.json`` (the
sidecar: algo, env_id, base, env_kwargs, steps, seed, command, recipe, hyperparameters,
validation, versions, wall time), ``progress.csv`` and ``log.txt`` (SB3 logger: csv +
stdout), ``monitor.csv`` (per-episode raw reward and length) and TensorBoard event files when
``tensorboard`` is installed (the ``tensorboard`` extra; ``tensorboard --logdir <out_dir>``).
``name`` is ``<env name>_<base>_<algo>_seed<seed>``.

Every ``log_every`` steps (default 1000) :class:`agents.callbacks.RewardLogCallback`
logs the env's mean reward per step, the mean return of the episodes finished so far,
the elapsed time and the ETA (SB3 itself logs only at episode ends, and an episode
can be thousands of steps).

A run writes into a hidden staging folder beside ``out_dir``
(``.<out_dir name>.partial-XXXX``) and moves its files into ``out_dir`` only when it has
finished, so a failed or interrupted run leaves ``out_dir`` as it was (and no
half-written folder that looks like a result); the staging folder is removed.

Seeding: ``seed`` is a training seed (``fo_envs.core.seeds.TRAIN``, 0..9999): it seeds the
model (torch, numpy, random) and the action space; the training env's resets start from
``train_env_seed(seed, 0)`` (worker ``w`` of a vector env: ``train_env_seed(seed, w)``) and
continue its own generator; torch runs with one thread (set in ``train``, recorded in the
sidecar). SB3 does not promise bit-identical training across machines or
library versions, only on the same setup.
"""

from __future__ import annotations

import json
import os
import platform
import secrets
import shlex
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

ALGOS = ("sac", "td3", "ppo", "sbx_sac")  # sbx_sac: SBX's SAC in JAX (the jax extra; agents.sbx_sac)

#: hyperparameters per algorithm that do not depend on the env, used where a recipe entry leaves them
#: out; the keys that are not SB3 constructor arguments are ``init_scale`` and ``log_std_init`` /
#: ``action_noise_std``. What depends on the env (``reward_scale``, set by its reward's size; PPO's
#: ``n_steps`` and ``batch_size``, set by its episode length) has no fallback here: every recipe entry
#: states it (``agents.recipes.REQUIRED_KEYS``), as an rl-zoo3 entry does, and a missing one is an error
#: naming the file, the env and the key, never another env's value.
DEFAULT_HYPERPARAMETERS: dict[str, dict[str, Any]] = {
    "sac": {
        "learning_rate": 3e-4,
        "buffer_size": 300_000,
        "learning_starts": 1_000,
        "batch_size": 256,
        "tau": 0.005,
        "gamma": 0.98,
        "train_freq": 1,
        "gradient_steps": 1,
        "ent_coef": "auto_0.01",
        "target_entropy": "auto",
        "net_arch": [256, 256],
        "log_std_init": -2.5,
        "init_scale": 0.01,
    },
    "td3": {
        "learning_rate": 1e-3,
        "buffer_size": 300_000,
        "learning_starts": 1_000,
        "batch_size": 256,
        "tau": 0.005,
        "gamma": 0.98,
        "train_freq": 1,
        "gradient_steps": 1,
        "policy_delay": 2,
        "target_policy_noise": 0.05,
        "target_noise_clip": 0.1,
        "action_noise_std": 0.1,
        "net_arch": [256, 256],
        "init_scale": 0.01,
    },
    "ppo": {
        "learning_rate": 3e-4,
        "n_epochs": 10,
        "gamma": 0.98,
        "gae_lambda": 0.95,
        "clip_range": 0.2,
        "ent_coef": 0.0,
        "net_arch": [256, 256],
        "log_std_init": -2.0,
        "init_scale": 0.01,
    },
}

#: SBX's SAC: the same algorithm and the same hyperparameters as SB3's (agents.sbx_sac)
DEFAULT_HYPERPARAMETERS["sbx_sac"] = dict(DEFAULT_HYPERPARAMETERS["sac"])

TORCH_THREADS = 1


def _env_spec(env_id: str):
    from fo_envs.registry import ENVS

    if env_id not in ENVS:
        raise ValueError(f"unknown env id {env_id!r}; valid: {', '.join(ENVS)}")
    return ENVS[env_id]


def _check_inputs(env_id: str, algo: str, base: str | None, steps, seed, env_kwargs, eval_freq):
    """Validate the arguments; return ``(base, env kwargs)`` with ``base`` resolved to the env's default."""
    spec = _env_spec(env_id)
    if base is None:
        base = spec.default_controller
    if algo not in ALGOS:
        raise ValueError(f"unknown algo {algo!r}; valid: {', '.join(ALGOS)}")
    if base not in spec.controllers:
        raise ValueError(
            f"base {base!r} is not a controller of {env_id}; valid: {', '.join(spec.controllers)}"
        )
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps <= 0:
        raise ValueError(f"steps must be a positive integer, got {steps!r}")
    from fo_envs.core.seeds import assert_role

    assert_role(seed, "train")  # the model seed of a run; env resets get train_env_seed(seed, worker)
    if eval_freq is not None and (
        isinstance(eval_freq, bool) or not isinstance(eval_freq, (int, np.integer)) or eval_freq <= 0
    ):
        raise ValueError(f"eval_freq must be None or a positive integer, got {eval_freq!r}")
    env_kwargs = dict(env_kwargs or {})
    for key, want in (("controller", base), ("action_mode", "residual")):
        if key in env_kwargs and env_kwargs[key] != want:
            raise ValueError(
                f"env_kwargs[{key!r}]={env_kwargs[key]!r} conflicts with training a residual agent on "
                f"base={base!r}; valid: {want!r} (or leave it out)"
            )
    return base, {**env_kwargs, "controller": base, "action_mode": "residual"}


def model_name(env_id: str, algo: str, base: str, seed: int) -> str:
    """``fo_envs/ScaraTracking-v0`` -> ``ScaraTracking-v0_kdhd_sac_seed0``."""
    return f"{env_id.split('/')[-1]}_{base}_{algo}_seed{seed}"


def make_env(env_id: str, env_kwargs: dict, monitor_file: str | None = None, reward_scale: float = 1.0,
             n_envs: int = 1):
    """The training env: ``gym.make`` -> ``Monitor`` (raw reward) -> reward scaling for the learner.

    With ``n_envs`` > 1, the native vector env of ``n_envs`` (``gym.make_vec``, fo_envs.core.vector;
    its workers started by forkserver, as SB3's SubprocVecEnv's are: a forked torch or JAX is not
    safe) in SB3's VecEnv (agents.vec_env) -> ``VecMonitor`` (raw reward) -> reward scaling."""
    from stable_baselines3.common.monitor import Monitor

    import fo_envs  # noqa: F401  (registers the ids)

    if n_envs > 1:
        import multiprocessing

        from stable_baselines3.common.vec_env import VecMonitor

        from agents.vec_env import NativeVecEnv, ScaledRewardVecEnv

        method = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"
        venv = gym.make_vec(env_id, num_envs=n_envs, autoreset_mode="SameStep", context=method, **env_kwargs)
        vec = VecMonitor(NativeVecEnv(venv), filename=monitor_file)
        return ScaledRewardVecEnv(vec, reward_scale) if reward_scale != 1.0 else vec
    env = Monitor(gym.make(env_id, **env_kwargs), filename=monitor_file, info_keywords=())
    if reward_scale != 1.0:
        env = gym.wrappers.TransformReward(env, _Scale(reward_scale))
    return env


class _Scale:
    """Picklable ``r -> k * r``."""

    def __init__(self, k: float):
        self.k = float(k)

    def __call__(self, r):
        return self.k * r


def _versions(algo: str = "sac") -> dict[str, str]:
    import importlib.metadata as md

    out = {"python": platform.python_version()}
    extra = ("sbx-rl", "jax", "flax") if algo == "sbx_sac" else ()
    for pkg in ("fo-envs", "stable-baselines3", "torch", "gymnasium", "mujoco", "numpy", *extra):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def _git_commit() -> str | None:
    """The fo-envs checkout's commit (with ``+dirty`` if it has local changes), or None."""
    import subprocess

    root = Path(__file__).resolve().parent.parent
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                             timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return sha + ("+dirty" if dirty else "")


def _shrink_output_layers(model, algo: str, init_scale: float, log_std_init: float | None) -> None:
    """Start the policy at the zero residual: shrink the actor's output layer, set the initial std."""
    import torch

    with torch.no_grad():
        if algo == "sac":
            layers = [model.actor.mu]
            model.actor.log_std.weight.mul_(init_scale)
            model.actor.log_std.bias.fill_(log_std_init)
        elif algo == "td3":
            mu = model.actor.mu
            layers = [m for m in mu if isinstance(m, torch.nn.Linear)][-1:]
            model.actor_target.load_state_dict(model.actor.state_dict())
        else:  # ppo: action_net is the mean; log_std is set through policy_kwargs
            layers = [model.policy.action_net]
        for layer in layers:
            layer.weight.mul_(init_scale)
            layer.bias.zero_()
        if algo == "td3":
            model.actor_target.load_state_dict(model.actor.state_dict())


def _build_model(algo: str, env, hp: dict, seed: int):
    import stable_baselines3 as sb3
    from stable_baselines3.common.noise import NormalActionNoise

    if algo == "sbx_sac":
        from agents import sbx_sac

        return sbx_sac.build(env, hp, seed)
    hp = dict(hp)
    hp.pop("reward_scale", None)  # scales the env's reward (make_env), not a learner argument
    init_scale = hp.pop("init_scale")
    net_arch = hp.pop("net_arch")
    policy_kwargs: dict[str, Any] = {"net_arch": net_arch}
    log_std_init = None
    if algo == "sac":
        log_std_init = hp.pop("log_std_init")
        model = sb3.SAC("MlpPolicy", env, policy_kwargs=policy_kwargs, seed=seed, verbose=1, **hp)
    elif algo == "td3":
        m = env.action_space.shape[0]
        std = hp.pop("action_noise_std")
        noise = NormalActionNoise(np.zeros(m), std * np.ones(m))
        model = sb3.TD3("MlpPolicy", env, policy_kwargs=policy_kwargs, action_noise=noise, seed=seed,
                        verbose=1, **hp)
    else:
        policy_kwargs["log_std_init"] = hp.pop("log_std_init")
        model = sb3.PPO("MlpPolicy", env, policy_kwargs=policy_kwargs, seed=seed, verbose=1, **hp)
    _shrink_output_layers(model, algo, init_scale, log_std_init)
    return model


def reconstruct_command(env_id, algo, base, steps, seed, out_dir, eval_freq=None, env_kwargs=None,
                        reward_scale=None, recipe=None, n_envs=1) -> str:
    """The ``fo-envs train`` line equivalent to a ``train(...)`` call (every resolved value spelt out)."""
    parts = ["fo-envs", "train", env_id, "--algo", algo, "--base", base, "--steps", str(steps),
             "--seed", str(seed), "--out", str(out_dir)]
    if recipe is not None:
        parts += ["--recipe", str(recipe)]
    if eval_freq is not None:
        parts += ["--eval-freq", str(eval_freq)]
    if reward_scale is not None:
        parts += ["--reward-scale", str(reward_scale)]
    if n_envs != 1:
        parts += ["--n-envs", str(n_envs)]
    for key, value in (env_kwargs or {}).items():
        if key not in ("controller", "action_mode"):  # set by --base and residual mode
            parts += ["--env-kwarg", f"{key}={value!r}"]
    return shlex.join(parts)


#: what the slim policy file drops, per SB3 policy class: everything evaluation does not use
CRITIC_PREFIXES = {
    "SACPolicy": ("critic.", "critic_target."),
    "TD3Policy": ("critic.", "critic_target.", "actor_target."),
    "ActorCriticPolicy": ("value_net.", "mlp_extractor.value_net.", "vf_features_extractor."),
}


def save_slim_policy(model, path: str | Path) -> Path:
    """Write the part of ``model`` that evaluation needs: the policy's class and constructor
    arguments (spaces, net sizes) and its weights without the critics (and TD3's target actor).

    An SBX model (``agents.sbx_sac``) is written as its actor's layers in numpy
    (``SLIM_MLP_FORMAT``), which the loader evaluates with numpy alone.

    About a third of the full zip's policy and none of its optimiser states; the loader
    (``baselines.policies.load_slim_policy``) rebuilds the policy class and loads these
    weights, so its ``predict`` is SB3's own and equals ``model.predict`` exactly.
    """
    import torch

    from agents import sbx_sac
    from baselines.policies import SLIM_FORMAT, SLIM_MLP_FORMAT  # the slim file's loader lives there

    path = Path(path)
    if sbx_sac.is_sbx_model(model):  # numpy arrays: evaluation needs neither JAX nor SBX
        learner = f"{type(model).__module__}:{type(model).__name__}"
        torch.save({"format": SLIM_MLP_FORMAT, "learner": learner, **sbx_sac.slim_state(model)}, path)
        return path
    policy = model.policy
    cls = type(policy)
    if cls.__name__ not in CRITIC_PREFIXES:
        known = ", ".join(CRITIC_PREFIXES)
        raise ValueError(f"no slim format for SB3 policy class {cls.__name__}; known: {known}")
    dropped = CRITIC_PREFIXES[cls.__name__]
    state = {k: v.detach().clone() for k, v in policy.state_dict().items() if not k.startswith(dropped)}
    torch.save({"format": SLIM_FORMAT, "policy_class": f"{cls.__module__}:{cls.__qualname__}",
                "constructor": policy._get_constructor_parameters(), "state_dict": state,
                "dropped": list(dropped)}, path)
    return path


def train(
    env_id: str,
    algo: str = "sac",
    base: str | None = None,
    steps: int | None = None,
    seed: int = 0,
    out_dir: str | Path = "runs/agents",
    env_kwargs: dict | None = None,
    progress: bool = True,
    command: str | None = None,
    eval_freq: int | None = None,
    reward_scale: float | None = None,
    log_every: int = 1000,
    callbacks: list | None = None,
    recipe: str | Path | None = None,
    validation_episodes: int | None = None,
    n_envs: int = 1,
) -> Path:
    """Train a residual ``algo`` agent in ``env_id``; return the path of the saved ``.zip``.

    The defaults come from the env's entry in the ``algo`` recipe file (``recipe``, default
    ``agents/hyperparams/<algo>.yml``): ``steps`` (the entry's ``n_timesteps``), ``base`` (the
    classical controller under the residual; else the env's default controller),
    ``eval_freq``, ``reward_scale`` and the hyperparameters. ``env_kwargs`` are merged over the
    entry's and passed to ``gym.make`` (``controller=base`` and ``action_mode="residual"``
    are added; conflicting values raise ``ValueError``). ``seed`` is a training seed (0..9999).
    Validation (checkpoint selection) runs every ``eval_freq`` steps and at the end on
    ``validation_seeds(validation_episodes)`` (default ``VALIDATION_EPISODES``, the published
    rule); the saved model is the selected checkpoint. ``command`` is recorded in the sidecar
    (default: the equivalent ``fo-envs train`` line). The learner sees ``reward_scale * r``.
    ``progress`` shows SB3's progress bar (it needs ``tqdm`` and ``rich``; without them the
    run goes on without a bar and says so in one line). ``log_every`` (steps) sets the
    cadence of the reward / ETA log. ``callbacks`` are extra SB3 callbacks, run after the
    built-in ones. ``n_envs`` > 1 trains on that many envs at once, in the native vector env
    (``make_env``); env w of them starts from the run's training-env seed + w.
    """
    return train_model(env_id, algo, base, steps, seed, out_dir, env_kwargs, progress, command, eval_freq,
                       reward_scale, log_every, callbacks, recipe, validation_episodes, n_envs=n_envs)[1]


def train_model(
    env_id: str,
    algo: str = "sac",
    base: str | None = None,
    steps: int | None = None,
    seed: int = 0,
    out_dir: str | Path = "runs/agents",
    env_kwargs: dict | None = None,
    progress: bool = True,
    command: str | None = None,
    eval_freq: int | None = None,
    reward_scale: float | None = None,
    log_every: int = 1000,
    callbacks: list | None = None,
    recipe: str | Path | None = None,
    validation_episodes: int | None = None,
    n_envs: int = 1,
):
    """As :func:`train`, but return ``(model, zip_path, sidecar)`` with the in-memory model (the selected
    checkpoint)."""
    from agents.recipes import load_recipe
    from fo_envs.core.seeds import VALIDATION_EPISODES, train_env_seed, validation_seeds

    if reward_scale is not None and not (np.isfinite(reward_scale) and reward_scale > 0):
        raise ValueError(f"reward_scale must be finite and > 0, got {reward_scale!r}")
    if isinstance(log_every, bool) or not isinstance(log_every, (int, np.integer)) or log_every <= 0:
        raise ValueError(f"log_every must be a positive integer (steps), got {log_every!r}")
    if isinstance(n_envs, bool) or not isinstance(n_envs, (int, np.integer)) or n_envs < 1:
        raise ValueError(f"n_envs must be a positive integer (envs trained on at once), got {n_envs!r}")
    algo = algo.lower() if isinstance(algo, str) else algo
    if algo not in ALGOS:
        raise ValueError(f"unknown algo {algo!r}; valid: {', '.join(ALGOS)}")
    _env_spec(env_id)
    rec = load_recipe(algo, env_id, recipe)
    base = base if base is not None else rec.base
    steps = steps if steps is not None else rec.n_timesteps
    eval_freq = eval_freq if eval_freq is not None else rec.eval_freq
    merged_kwargs = {**rec.env_kwargs, **(env_kwargs or {})}
    base, full_kwargs = _check_inputs(env_id, algo, base, steps, seed, merged_kwargs, eval_freq)
    n_val = VALIDATION_EPISODES if validation_episodes is None else validation_episodes
    val_seeds = validation_seeds(n_val)
    steps, seed = int(steps), int(seed)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"out_dir {str(out)!r} exists and is not a folder; valid: a new or existing folder")

    import torch
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.logger import configure

    from agents.callbacks import RewardLogCallback, ValidationCallback

    torch.set_num_threads(TORCH_THREADS)
    if algo == "sbx_sac":
        from agents.sbx_sac import require_sbx

        require_sbx()  # before anything runs: a clear error if the jax extra is missing
    name = model_name(env_id, algo, base, seed)
    hp = {**DEFAULT_HYPERPARAMETERS[algo], **rec.hyperparameters}
    if reward_scale is not None:
        hp["reward_scale"] = float(reward_scale)
    if progress and not _progress_bar_available():
        print("fo-envs train: no progress bar (it needs tqdm and rich: pip install 'fo-envs[train]'); "
              f"the reward log still comes every {log_every} steps", file=sys.stderr)
        progress = False
    formats = ["stdout", "csv", "log"] + (["tensorboard"] if _tensorboard_available() else [])

    stage = _staging_dir(out)
    env = eval_env = model = None
    try:
        env = make_env(env_id, full_kwargs, str(stage / "monitor.csv"), hp["reward_scale"], int(n_envs))
        model = _build_model(algo, env, hp, seed)
        # SB3 seeded the env with the model seed; training episodes start from the run's own
        # train_env seed instead (worker w of the VecEnv gets train_env_seed(seed, 0) + w)
        model.env.seed(train_env_seed(seed, 0))
        model.set_logger(configure(str(stage), formats))
        print(f"training into {stage} (moved to {out} when the run has finished)"
              + ("; TensorBoard: tensorboard --logdir " + str(out) if "tensorboard" in formats else ""))
        eval_env = make_env(env_id, full_kwargs)
        validation = ValidationCallback(eval_env, eval_freq, val_seeds)
        run_callbacks = [RewardLogCallback(log_every, hp["reward_scale"]), validation, *(callbacks or ())]
        commit = _git_commit()
        t0 = time.time()
        model.learn(total_timesteps=steps, callback=CallbackList(run_callbacks), progress_bar=progress)
        wall = time.time() - t0
        selected = validation.restore_selected()
        print(f"selected the checkpoint at step {selected}: {validation.record()['why']}")

        from baselines.policies import SLIM_SUFFIX

        model.save(stage / f"{name}.zip")
        save_slim_policy(model, stage / f"{name}{SLIM_SUFFIX}")
        default_recipe = recipe is None
        sidecar = {
            "name": name,
            "algo": algo,
            "env_id": env_id,
            "base": base,
            "env_kwargs": full_kwargs,
            "steps": steps,
            "seed": seed,
            "train_env_seed": train_env_seed(seed, 0),
            "command": command if command is not None else reconstruct_command(
                env_id, algo, base, steps, seed, out_dir, eval_freq, full_kwargs, hp["reward_scale"],
                None if default_recipe else rec.file, int(n_envs)),
            "n_envs": int(n_envs),
            "recipe": rec.record(),
            "hyperparameters": {**hp, "policy": "MlpPolicy", "eval_freq": eval_freq},
            "validation": validation.record(),
            "selected_step": selected,
            "versions": _versions(algo),
            "git_commit": commit,
            "torch_threads": TORCH_THREADS,
            "wall_time_s": round(wall, 2),
            "steps_per_s": round(steps / wall, 2) if wall > 0 else None,
            "model": f"{name}.zip",
            "policy": f"{name}{SLIM_SUFFIX}",
        }
        (stage / f"{name}.json").write_text(json.dumps(sidecar, indent=2, default=str) + "\n")
    except BaseException:  # an error or Ctrl-C: nothing of this run stays behind
        _close(env, eval_env, model)
        shutil.rmtree(stage, ignore_errors=True)
        raise
    _close(env, eval_env, model)  # flush monitor.csv, progress.csv and the event files before the move
    _move_into(stage, out)
    return model, out / f"{name}.zip", sidecar


def _progress_bar_available() -> bool:
    """SB3's progress bar is ``tqdm.rich``: both packages must import."""
    try:
        import rich  # noqa: F401
        import tqdm  # noqa: F401
    except ImportError:
        return False
    return True


def _tensorboard_available() -> bool:
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        return False
    return True


def _staging_dir(out: Path) -> Path:
    """A fresh hidden folder beside ``out`` (same filesystem, so the final move is a rename)."""
    target = out.resolve()
    target.parent.mkdir(parents=True, exist_ok=True)
    # not tempfile.mkdtemp: its 0700 mode would become out_dir's on the rename; mkdir honours the umask
    stage = target.parent / f".{target.name}.partial-{os.getpid()}-{secrets.token_hex(4)}"
    stage.mkdir()
    return stage


def _close(env, eval_env, model) -> None:
    for e in (env, eval_env):
        if e is not None:
            e.close()
    logger = getattr(model, "logger", None)  # None if the model failed before set_logger
    if logger is not None:
        logger.close()


def _move_into(src: Path, dst: Path) -> None:
    """Move ``src``'s contents into ``dst`` and remove ``src``: same-named files are replaced,
    folders merged (a rerun into a published folder updates it); a new ``dst`` is one rename."""
    if not dst.exists():
        os.replace(src, dst)
        return
    for item in sorted(src.iterdir()):
        target = dst / item.name
        if item.is_dir() and target.is_dir():
            _move_into(item, target)
        else:
            os.replace(item, target)
    src.rmdir()
