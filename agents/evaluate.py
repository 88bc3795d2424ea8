"""Score a trained residual agent beside its zero-residual base controller.

``compare(path, episodes=5)`` runs the agent (deterministic) and the base
controller (the same env, action 0, i.e. the classical controller exactly) on
seeds 0..episodes-1 and returns per-episode ISE, ICE, reward and the means.
The default SCARA episode has no randomness, so the seeds only matter with
randomization kwargs (``extra_env_kwargs``, e.g. ``payload_mass_range``).

    python -m agents.evaluate results/agents/scara_kdhd_sac/ScaraTracking-v0_kdhd_sac_seed0.zip
"""

from __future__ import annotations

import argparse
import json

import gymnasium as gym
import numpy as np

KEYS = ("reward", "ise", "ice", "iae", "e_max", "effort_max")


def run_episode(env, model=None, seed: int = 0) -> dict:
    """One episode; ``model=None`` is the zero residual. Returns reward, metrics and diverged."""
    obs, _ = env.reset(seed=seed)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    total, done, info = 0.0, False, {}
    while not done:
        action = zero if model is None else model.predict(obs, deterministic=True)[0]
        obs, r, term, trunc, info = env.step(action)
        total += r
        done = term or trunc
    return {"reward": total, **info.get("metrics", {}), "diverged": bool(info.get("diverged", False)),
            "terminated": bool(term)}


def compare(path, episodes: int = 5, extra_env_kwargs: dict | None = None) -> dict:
    import fo_envs  # noqa: F401
    from agents.load import load_agent

    model, side = load_agent(path)
    kwargs = {**side["env_kwargs"], **(extra_env_kwargs or {})}
    env = gym.make(side["env_id"], **kwargs)
    rows = {"agent": [], "base": []}
    for seed in range(episodes):
        rows["agent"].append(run_episode(env, model, seed))
        rows["base"].append(run_episode(env, None, seed))
    env.close()
    means = {who: {k: float(np.mean([r[k] for r in rs])) for k in KEYS} for who, rs in rows.items()}
    stds = {who: {k: float(np.std([r[k] for r in rs])) for k in KEYS} for who, rs in rows.items()}
    return {"model": str(path), "env_id": side["env_id"], "base": side["base"], "env_kwargs": kwargs,
            "episodes": episodes, "mean": means, "std": stds, "episodes_detail": rows}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model")
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--env-kwargs", type=json.loads, default=None, help='JSON, e.g. \'{"payload_mass": 1}\'')
    ap.add_argument("--out", default=None, help="write the result as JSON here")
    args = ap.parse_args(argv)
    res = compare(args.model, args.episodes, args.env_kwargs)
    print(f"{'':6s} " + " ".join(f"{k:>12s}" for k in KEYS))
    for who in ("base", "agent"):
        print(f"{who:6s} " + " ".join(f"{res['mean'][who][k]:12.5g}" for k in KEYS))
    a, b = res["mean"]["agent"], res["mean"]["base"]
    print(f"ISE {100 * (a['ise'] / b['ise'] - 1):+.2f} %, ICE {100 * (a['ice'] / b['ice'] - 1):+.2f} %, "
          f"reward {a['reward'] - b['reward']:+.4f}")
    if args.out:
        with open(args.out, "w") as f:
            json.dump(res, f, indent=2, default=float)


if __name__ == "__main__":
    main()
