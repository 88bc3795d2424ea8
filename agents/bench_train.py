"""Training speed of the SAC residual learner, measured side by side in one run on one machine.

Three measurements (not tests: tests never assert speed). Each prints JSON lines.

``python -m agents.bench_train fo_envs/ScaraTracking-v0 fo_envs/InertialAxis-v0 --steps 1000``
    ``before`` (``agents.train.DEFAULT_HYPERPARAMETERS["sac"]``, what the first published agents
    were trained with: net_arch [256, 256], one gradient step per env step) against ``after``
    (the env's entry in ``agents/hyperparams/sac.yml``).

``python -m agents.bench_train ENV ... --variants recipe threads2 sbx ...``
    The env's recipe against variants of it (:data:`VARIANTS`: torch threads, ``torch.compile``,
    batch size, SB3's ``optimize_memory_usage``, 2 envs per learner, the JAX learner SBX, ...),
    each for the same ``--steps`` env steps. ``Pendulum-v1`` (Gymnasium's, with the first fo_envs
    id's recipe) is the learner's own ceiling: its env step costs ~40 us, so its steps/s is what
    the learner alone can do.

``python -m agents.bench_train ENV --breakdown``
    Where one SB3 SAC gradient step's time goes (:func:`timed_gradient_step`: replay-buffer
    sampling, actor, entropy coefficient, critic target, critic, optimiser steps, polyak update).

Every measurement runs in a fresh interpreter (so torch's and XLA's thread settings and
``torch.compile``'s caches do not leak between variants), builds the model, passes
``learning_starts`` (untimed), then times ``--steps`` env steps of ``learn``. The variants are
interleaved (a, b, c, a, b, c, ...) ``--repeats`` times and the medians reported, with the load
average before and after, since the machine is shared and its load changes.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import statistics
import time
from typing import Any

#: the learner's own ceiling: an env whose step costs almost nothing
CEILING_ENV = "Pendulum-v1"

#: variants of a recipe (``hp`` overrides its hyperparameters); each keeps the recipe's update-to-data
#: ratio (gradient steps per env transition) unless its name says otherwise
VARIANTS: dict[str, dict[str, Any]] = {
    "recipe": {},
    "threads2": {"torch_threads": 2},
    "compile": {"compile": True},
    "batch128": {"hp": {"batch_size": 128}},
    "batch512": {"hp": {"batch_size": 512}},
    "memory": {"hp": {"optimize_memory_usage": True,
                      "replay_buffer_kwargs": {"handle_timeout_termination": False}}},
    # 2 envs per learner: each call collects 2 transitions, then 1 gradient step (same ratio)
    "n_envs2": {"n_envs": 2, "hp": {"train_freq": 1}},
    # 4 gradient steps every 8 env steps (same ratio, fewer collect/train switches)
    "train_freq8": {"hp": {"train_freq": 8, "gradient_steps": 4}},
    "sbx": {"learner": "sbx"},  # SBX's SAC (JAX), XLA on one thread
    "sbx_threads2": {"learner": "sbx", "torch_threads": 2},
    # SBX's train jits the whole loop of gradient steps: more steps per call amortise the dispatch
    "sbx_train_freq8": {"learner": "sbx", "hp": {"train_freq": 8, "gradient_steps": 4}},
}


_JOB_KEYS = ("torch_threads", "compile", "n_envs", "learner")


def load_average() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def recipe_hyperparameters(env_id: str) -> tuple[dict, dict]:
    """``(hyperparameters, env kwargs)`` of ``env_id``'s SAC recipe (the project's defaults filled in)."""
    from agents.recipes import load_recipe
    from agents.train import DEFAULT_HYPERPARAMETERS

    recipe = load_recipe("sac", env_id)
    return {**DEFAULT_HYPERPARAMETERS["sac"], **recipe.hyperparameters}, dict(recipe.env_kwargs)


def _set_threads(n: int) -> None:
    """torch's and XLA's intra-op threads (XLA reads its flags when jax is first imported)."""
    import torch

    torch.set_num_threads(n)
    if n == 1:
        os.environ["XLA_FLAGS"] = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
    else:
        os.environ.pop("XLA_FLAGS", None)


def make_bench_env(env_id: str, env_kwargs: dict, reward_scale: float, n_envs: int = 1):
    """The training env of ``agents.train`` (or Pendulum-v1 as it is), ``n_envs`` copies in one process."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv

    from agents.train import _check_inputs, make_env

    if env_id == CEILING_ENV:
        def factory():
            return gym.make(CEILING_ENV)
    else:
        _, kwargs = _check_inputs(env_id, "sac", None, 1, 0, env_kwargs, None)

        def factory():
            return make_env(env_id, kwargs, None, reward_scale)
    return DummyVecEnv([factory] * n_envs)


def build_learner(env, hp: dict, learner: str = "sb3", compile_nets: bool = False, seed: int = 0):
    """The SAC model of ``agents.train`` (``learner="sb3"``) or SBX's SAC with the same hyperparameters."""
    if learner == "sb3":
        from agents.train import _build_model

        model = _build_model("sac", env, hp, seed)
        if compile_nets:
            _compile_sac(model)
    elif learner == "sbx":
        import sbx

        hp = dict(hp)
        for key in ("reward_scale", "init_scale"):
            hp.pop(key)
        policy_kwargs = {"net_arch": hp.pop("net_arch"), "log_std_init": hp.pop("log_std_init")}
        model = sbx.SAC("MlpPolicy", env, policy_kwargs=policy_kwargs, seed=seed, **hp)
    else:
        raise ValueError(f"unknown learner {learner!r}; valid: 'sb3', 'sbx'")
    model.verbose = 0
    return model


def _compile_sac(model) -> None:
    """``torch.compile`` the MLPs of SB3's SAC (actor trunk and heads, every critic and target critic)."""
    import torch

    # one graph per call pattern (batch 1 or 256, grad or no_grad, inputs that require grad or not)
    torch._dynamo.config.recompile_limit = 64
    actor = model.actor
    for name in ("latent_pi", "mu", "log_std"):
        setattr(actor, name, torch.compile(getattr(actor, name)))
    for critic in (model.critic, model.critic_target):
        for i, q in enumerate(critic.q_networks):
            critic.q_networks[i] = torch.compile(q)


def _measure(job: dict) -> dict:
    """One measurement (run in a fresh interpreter): steps/s and the share of time in ``model.train``."""
    _set_threads(job.get("torch_threads", 1))
    hp = {**job["hp"], **job.get("hp_override", {})}
    env = make_bench_env(job["env_id"], job["env_kwargs"], hp["reward_scale"], job.get("n_envs", 1))
    model = build_learner(env, hp, job.get("learner", "sb3"), job.get("compile", False))
    # past learning_starts, and a few hundred training steps (jit / torch.compile warm-up), untimed
    model.learn(hp["learning_starts"] + job["warmup"])
    in_train = [0.0]
    original = model.train

    def timed_train(*args, **kw):
        t = time.perf_counter()
        original(*args, **kw)
        in_train[0] += time.perf_counter() - t

    model.train = timed_train
    updates = model._n_updates
    t0 = time.perf_counter()
    model.learn(job["steps"], reset_num_timesteps=False)
    wall = time.perf_counter() - t0
    env.close()
    return {"steps_per_s": job["steps"] / wall, "train_share": in_train[0] / wall,
            "gradient_steps": model._n_updates - updates}


def _run_isolated(jobs: list[dict], progress=None) -> list[dict]:
    """Each job in its own fresh (spawned) interpreter, one after the other."""
    ctx = multiprocessing.get_context("spawn")
    out = []
    for i, job in enumerate(jobs):
        with ctx.Pool(1) as pool:
            out.append(pool.apply(_measure, (job,)))
        if progress is not None:
            progress(i + 1, len(jobs), job, out[-1])
    return out


def _print_progress(done, total, job, result):
    import sys

    print(f"  [{done}/{total}] {job['env_id']} {job['variant']}: {result['steps_per_s']:.1f} steps/s, "
          f"train share {result['train_share']:.2f}", file=sys.stderr, flush=True)


def compare(env_ids: list[str], variants: list[str], steps: int = 1000, repeats: int = 3,
            warmup: int = 200, progress=_print_progress) -> list[dict]:
    """Median steps/s of each (env, variant), interleaved; one dict per env id.

    ``Pendulum-v1`` among ``env_ids`` runs with the recipe of the first fo_envs id (reward scale 1).
    """
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        raise ValueError(f"unknown variants {unknown}; valid: {', '.join(VARIANTS)}")
    fo_ids = [e for e in env_ids if e != CEILING_ENV]
    if not fo_ids:
        raise ValueError(f"give at least one fo_envs id beside {CEILING_ENV} (its recipe is used for both)")
    recipes = {e: recipe_hyperparameters(e) for e in fo_ids}
    hp0, _ = recipes[fo_ids[0]]
    recipes[CEILING_ENV] = ({**hp0, "reward_scale": 1.0}, {})
    jobs = []
    for _ in range(repeats):
        for env_id in env_ids:
            hp, env_kwargs = recipes[env_id]
            for name in variants:
                v = VARIANTS[name]
                jobs.append({"env_id": env_id, "variant": name, "hp": hp, "env_kwargs": env_kwargs,
                             "hp_override": v.get("hp", {}), "steps": steps, "warmup": warmup,
                             **{k: v[k] for k in _JOB_KEYS if k in v}})
    load_before = load_average()
    results = _run_isolated(jobs, progress)
    load_after = load_average()
    out = []
    for env_id in env_ids:
        row: dict[str, Any] = {"env_id": env_id, "steps": steps, "repeats": repeats,
                               "load_average_before": load_before, "load_average_after": load_after}
        base = None
        for name in variants:
            rs = [r for j, r in zip(jobs, results, strict=True)
                  if j["env_id"] == env_id and j["variant"] == name]
            sps = statistics.median(r["steps_per_s"] for r in rs)
            base = sps if base is None else base
            row[name] = {"steps_per_s": round(sps, 1), "all": [round(r["steps_per_s"], 1) for r in rs],
                         "train_share": round(statistics.median(r["train_share"] for r in rs), 3),
                         "gradient_steps_per_step": round(rs[0]["gradient_steps"] / steps, 3),
                         "vs_first": round(sps / base, 2)}
        out.append(row)
    return out


def bench(env_id: str, steps: int = 1000, repeats: int = 2) -> dict:
    """``before`` (the project's defaults) against ``after`` (the env's recipe), interleaved."""
    from agents.train import DEFAULT_HYPERPARAMETERS

    after, env_kwargs = recipe_hyperparameters(env_id)
    before = {**DEFAULT_HYPERPARAMETERS["sac"], "reward_scale": after["reward_scale"]}
    for hp in (before, after):
        hp["learning_starts"] = 300  # shorter untimed warm-up; does not change the timed steps' cost
    jobs = [{"env_id": env_id, "variant": name, "hp": hp, "env_kwargs": env_kwargs, "steps": steps,
             "warmup": 1}
            for _ in range(repeats) for name, hp in (("before", before), ("after", after))]
    results = _run_isolated(jobs)
    out = {"env_id": env_id, "steps": steps, "repeats": repeats}
    for name in ("before", "after"):
        rs = [r for j, r in zip(jobs, results, strict=True) if j["variant"] == name]
        out[f"{name}_steps_per_s"] = round(statistics.median(r["steps_per_s"] for r in rs), 1)
        out[f"{name}_gradient_share"] = round(statistics.median(r["train_share"] for r in rs), 3)
    out["speedup"] = round(out["after_steps_per_s"] / out["before_steps_per_s"], 2)
    out["after_settings"] = {k: after[k] for k in ("net_arch", "train_freq", "gradient_steps", "batch_size")}
    return out


# ---- where one gradient step goes ------------------------------------------------------------
#: the parts of :func:`timed_gradient_step`, in the order SB3's ``SAC.train`` runs them
PARTS = ("sample", "actor", "entropy", "critic_target", "critic_forward", "critic_backward", "critic_step",
         "actor_loss", "actor_backward", "actor_step", "polyak", "other")


def timed_gradient_step(model, times: dict[str, float]) -> None:
    """One gradient step of SB3's ``SAC.train`` (stable-baselines3 2.9, ``sac/sac.py``), the same
    operations in the same order, each part's seconds added to ``times`` (keys :data:`PARTS`).

    A test holds it equal to ``model.train(1, batch_size)``: same parameters afterwards, bit for bit.
    """
    import torch as th
    import torch.nn.functional as F
    from stable_baselines3.common.utils import polyak_update

    clock = time.perf_counter
    t = clock()
    model.policy.set_training_mode(True)
    optimizers = [model.actor.optimizer, model.critic.optimizer]
    if model.ent_coef_optimizer is not None:
        optimizers += [model.ent_coef_optimizer]
    model._update_learning_rate(optimizers)

    def lap(part):
        nonlocal t
        now = clock()
        times[part] = times.get(part, 0.0) + now - t
        t = now

    lap("other")
    data = model.replay_buffer.sample(model.batch_size, env=model._vec_normalize_env)
    discounts = data.discounts if data.discounts is not None else model.gamma
    lap("sample")
    actions_pi, log_prob = model.actor.action_log_prob(data.observations)
    log_prob = log_prob.reshape(-1, 1)
    lap("actor")
    if model.ent_coef_optimizer is not None:
        ent_coef = th.exp(model.log_ent_coef.detach())
        ent_coef_loss = -(model.log_ent_coef * (log_prob + model.target_entropy).detach()).mean()
        ent_coef_loss.item()
        ent_coef.item()
        model.ent_coef_optimizer.zero_grad()
        ent_coef_loss.backward()
        model.ent_coef_optimizer.step()
    else:
        ent_coef = model.ent_coef_tensor
    lap("entropy")
    with th.no_grad():
        next_actions, next_log_prob = model.actor.action_log_prob(data.next_observations)
        next_q = th.cat(model.critic_target(data.next_observations, next_actions), dim=1)
        next_q, _ = th.min(next_q, dim=1, keepdim=True)
        next_q = next_q - ent_coef * next_log_prob.reshape(-1, 1)
        target_q = data.rewards + (1 - data.dones) * discounts * next_q
    lap("critic_target")
    current_q = model.critic(data.observations, data.actions)
    critic_loss = 0.5 * sum(F.mse_loss(q, target_q) for q in current_q)
    critic_loss.item()
    lap("critic_forward")
    model.critic.optimizer.zero_grad()
    critic_loss.backward()
    lap("critic_backward")
    model.critic.optimizer.step()
    lap("critic_step")
    q_pi = th.cat(model.critic(data.observations, actions_pi), dim=1)
    min_q_pi, _ = th.min(q_pi, dim=1, keepdim=True)
    actor_loss = (ent_coef * log_prob - min_q_pi).mean()
    actor_loss.item()
    lap("actor_loss")
    model.actor.optimizer.zero_grad()
    actor_loss.backward()
    lap("actor_backward")
    model.actor.optimizer.step()
    lap("actor_step")
    if 0 % model.target_update_interval == 0:  # gradient_step 0 of this call, as in SAC.train
        polyak_update(model.critic.parameters(), model.critic_target.parameters(), model.tau)
        polyak_update(model.batch_norm_stats, model.batch_norm_stats_target, 1.0)
    lap("polyak")
    model._n_updates += 1


def breakdown(env_id: str, n: int = 500, repeats: int = 3) -> dict:
    """Median microseconds of each part of one gradient step over ``repeats`` runs of ``n`` steps, beside
    SB3's own ``model.train(1)`` timed alternately on the same model (their totals should agree)."""
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(1) as pool:
        return pool.apply(_breakdown, (env_id, n, repeats))


def _breakdown(env_id: str, n: int, repeats: int) -> dict:
    _set_threads(1)
    fo_id = env_id if env_id != CEILING_ENV else "fo_envs/InertialAxis-v0"
    hp, env_kwargs = recipe_hyperparameters(fo_id)
    env = make_bench_env(env_id, env_kwargs, hp["reward_scale"] if env_id != CEILING_ENV else 1.0)
    model = build_learner(env, hp)
    model.learn(hp["learning_starts"] + 200)
    runs, sb3_runs = [], []
    for _ in range(repeats):
        times: dict[str, float] = {}
        t0 = time.perf_counter()
        for _ in range(n):
            timed_gradient_step(model, times)
        total = time.perf_counter() - t0
        runs.append({**{k: 1e6 * v / n for k, v in times.items()}, "total": 1e6 * total / n})
        t0 = time.perf_counter()
        model.train(n, model.batch_size)  # SB3's own loop: n gradient steps
        sb3_runs.append(1e6 * (time.perf_counter() - t0) / n)
    env.close()
    med = {k: round(statistics.median(r[k] for r in runs), 1) for k in (*PARTS, "total")}
    share = {k: round(med[k] / med["total"], 3) for k in PARTS}
    return {"env_id": env_id, "gradient_steps": n, "repeats": repeats, "load_average": load_average(),
            "net_arch": hp["net_arch"], "batch_size": hp["batch_size"], "us_per_gradient_step": med,
            "share": share, "sb3_train_us_per_gradient_step": round(statistics.median(sb3_runs), 1)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m agents.bench_train", description=__doc__.split("\n")[0])
    parser.add_argument("env_ids", nargs="+", metavar="ENV_ID",
                        help=f"fo_envs ids (SAC recipes in agents/hyperparams/sac.yml) or {CEILING_ENV}")
    parser.add_argument("--steps", type=int, default=1000,
                        help="timed env steps (with --breakdown: gradient steps) per run (default: 1000)")
    parser.add_argument("--repeats", type=int, default=2, help="interleaved repeats (default: 2)")
    parser.add_argument("--variants", nargs="+", choices=list(VARIANTS), metavar="NAME",
                        help=f"compare the recipe's variants: {', '.join(VARIANTS)}")
    parser.add_argument("--breakdown", action="store_true",
                        help="where one SB3 SAC gradient step's time goes (microseconds per part)")
    args = parser.parse_args(argv)
    if args.steps <= 0 or args.repeats <= 0:
        parser.error(f"--steps and --repeats must be positive, got {args.steps} and {args.repeats}")
    if args.breakdown:
        for env_id in args.env_ids:
            print(json.dumps(breakdown(env_id, args.steps, args.repeats)), flush=True)
    elif args.variants:
        for row in compare(args.env_ids, args.variants, args.steps, args.repeats):
            print(json.dumps(row), flush=True)
    else:
        for env_id in args.env_ids:
            print(json.dumps(bench(env_id, args.steps, args.repeats)), flush=True)
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
