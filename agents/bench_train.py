"""Training speed, before and after the recipes' speed settings, in the same run on the same machine.

``python -m agents.bench_train fo_envs/ScaraTracking-v0 fo_envs/InertialAxis-v0 --steps 1000``

For each env and each of two settings it builds a SAC residual model, lets it pass
``learning_starts`` (untimed), then times ``--steps`` steps of ``learn`` and the share of that
time spent in SAC's gradient steps (``model.train``; the rest is the env step, the action and
the replay buffer):

* ``before``: ``agents.train.DEFAULT_HYPERPARAMETERS["sac"]`` (what the published agents
  were trained with: net_arch [256, 256], one gradient step per env step);
* ``after``: the env's entry in ``agents/hyperparams/sac.yml``.

The two are interleaved (before, after, before, after, ...) ``--repeats`` times and the
median reported, since the machine is shared and its load changes. Prints one JSON line
per env. Not a test: tests never assert speed.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time


def _measure(env_id: str, hp: dict, steps: int, env_kwargs: dict) -> tuple[float, float]:
    import torch

    from agents.train import TORCH_THREADS, _build_model, _check_inputs, make_env

    torch.set_num_threads(TORCH_THREADS)
    _, kwargs = _check_inputs(env_id, "sac", None, steps, 0, env_kwargs, None)
    env = make_env(env_id, kwargs, None, hp["reward_scale"])
    model = _build_model("sac", env, hp, 0)
    model.verbose = 0
    model.learn(hp["learning_starts"] + 1)  # past learning_starts: every timed step is a training step
    in_train = [0.0]
    original = model.train

    def timed_train(*args, **kw):
        t = time.perf_counter()
        original(*args, **kw)
        in_train[0] += time.perf_counter() - t

    model.train = timed_train
    t0 = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    wall = time.perf_counter() - t0
    env.close()
    return steps / wall, in_train[0] / wall


def bench(env_id: str, steps: int = 1000, repeats: int = 2) -> dict:
    from agents.recipes import load_recipe
    from agents.train import DEFAULT_HYPERPARAMETERS

    recipe = load_recipe("sac", env_id)
    after = {**DEFAULT_HYPERPARAMETERS["sac"], **recipe.hyperparameters}
    before = {**DEFAULT_HYPERPARAMETERS["sac"], "reward_scale": after["reward_scale"]}
    for hp in (before, after):
        hp["learning_starts"] = 300  # shorter untimed warm-up; does not change the timed steps' cost
    runs: dict[str, list] = {"before": [], "after": []}
    for _ in range(repeats):
        for name, hp in (("before", before), ("after", after)):
            runs[name].append(_measure(env_id, hp, steps, recipe.env_kwargs))
    out = {"env_id": env_id, "steps": steps, "repeats": repeats}
    for name, values in runs.items():
        out[f"{name}_steps_per_s"] = round(statistics.median(v[0] for v in values), 1)
        out[f"{name}_gradient_share"] = round(statistics.median(v[1] for v in values), 3)
    out["speedup"] = round(out["after_steps_per_s"] / out["before_steps_per_s"], 2)
    out["after_settings"] = {k: after[k] for k in ("net_arch", "train_freq", "gradient_steps", "batch_size")}
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m agents.bench_train", description=__doc__.split("\n")[0])
    parser.add_argument("env_ids", nargs="+", metavar="ENV_ID")
    parser.add_argument("--steps", type=int, default=1000, help="timed steps per measurement (default: 1000)")
    parser.add_argument("--repeats", type=int, default=2, help="interleaved repeats (default: 2)")
    args = parser.parse_args(argv)
    for env_id in args.env_ids:
        print(json.dumps(bench(env_id, args.steps, args.repeats)), flush=True)
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
