"""Leads for issue 16's batched envs, measured (docs/benchmark.md, *Vector envs*; docs/scara.md and
docs/rrpr.md, *Speed*). CPU time (``time.process_time``), medians of interleaved rounds.

    python benchmarks/batched_leads.py                  # all three, the envs of the docs
    python benchmarks/batched_leads.py --rounds 3 --steps 500 --bound fo_envs/HybridForce2R-v0

1. ``physics``: N copies of the inertial axis in one MuJoCo model against one axis in its own, per
   control period, and whether axis 0's angle stays bit-identical to the single model's.
2. ``controller``: ``PDDController`` on N channels against one channel, and whether each channel's
   command and half derivative equal N one-channel controllers' bit for bit.
3. ``bound``: an env against the same env with every scenario hook a constant (each returns its
   first value), both against bare ``mj_step`` of the model: the best ratio its hooks could give.
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import mujoco
import numpy as np

from fo_envs.controllers.pdd import PDDController
from fo_envs.envs.inertial_axis.model import replicated_model
from fo_envs.registry import register_all

#: the hooks ``bound`` replaces by constants (the base class's own work stays)
HOOKS = ("_scenario_classical_command", "_scenario_obs_values", "_scenario_reward_terms",
         "_scenario_terminated", "_scenario_cost_terms", "_scenario_info", "_scenario_record",
         "_actuator_command")


def _cpu(fn, k: int) -> float:
    """CPU seconds per call of ``fn`` over ``k`` calls."""
    t = time.process_time()
    for _ in range(k):
        fn()
    return (time.process_time() - t) / k


def physics(n: int, steps: int, rounds: int) -> dict:
    env = gym.make("fo_envs/InertialAxis-v0").unwrapped
    m1, sub = env.mj_model, env.n_substeps
    mn = replicated_model(m1, n)
    d1, dn = mujoco.MjData(m1), mujoco.MjData(mn)
    d1.ctrl[:] = dn.ctrl[:] = 0.3
    one, many = [], []
    for _ in range(rounds):
        one.append(_cpu(lambda: mujoco.mj_step(m1, d1, nstep=sub), steps))
        many.append(_cpu(lambda: mujoco.mj_step(mn, dn, nstep=sub), steps))
    a, b = mujoco.MjData(m1), mujoco.MjData(mn)
    a.ctrl[:] = b.ctrl[:] = 0.7
    for _ in range(200):
        mujoco.mj_step(m1, a, nstep=sub)
        mujoco.mj_step(mn, b, nstep=sub)
    return {"one_axis_us": 1e6 * statistics.median(one), "n_axes_us": 1e6 * statistics.median(many),
            "per_axis_us": 1e6 * statistics.median(many) / n,
            "axis0_bit_identical": bool(a.qpos[0] == b.qpos[0])}


def controller(n: int, steps: int, rounds: int) -> dict:
    def make(ch):
        return PDDController(2.0, 0.3, 0.1, dt=0.005, tau_max=5.0, channels=ch)

    e1, en = np.full(1, 0.01), np.full(n, 0.01)
    c1, cn = make(1), make(n)
    one, many = [], []
    for _ in range(rounds):
        one.append(_cpu(lambda: c1.command(e1), steps))
        many.append(_cpu(lambda: cn.command(en), steps))
    rng = np.random.default_rng(0)
    big, small = make(n), [make(1) for _ in range(n)]
    first_diff = None
    for k in range(1000):
        e = rng.normal(0.0, 0.05, n)
        u = big.command(e)
        us = [s.command(e[i:i + 1])[0] for i, s in enumerate(small)]
        half = [s.last_half_derivative[0] for s in small]
        if not (np.array_equal(u, us) and np.array_equal(big.last_half_derivative, half)):
            first_diff = k
            break
    return {"one_channel_us": 1e6 * statistics.median(one), "n_channels_us": 1e6 * statistics.median(many),
            "bit_identical_per_channel": first_diff is None, "first_differing_sample": first_diff}


def _constant_hooks(cls: type) -> type:
    def constant(name, original):
        def hook(self, *args):
            cache = self.__dict__.setdefault("_constant_hook_values", {})
            if name not in cache:
                cache[name] = original(self, *args)
            v = cache[name]
            return v.copy() if isinstance(v, (np.ndarray, dict)) else v
        return hook

    return type(f"Constant{cls.__name__}", (cls,), {h: constant(h, getattr(cls, h)) for h in HOOKS})


def bound(env_id: str, steps: int, rounds: int) -> dict:
    cls = gym.spec(env_id).entry_point
    cls = gym.envs.registration.load_env_creator(cls) if isinstance(cls, str) else cls
    real, const = cls(), _constant_hooks(cls)()
    for env in (real, const):
        env.reset(seed=0)
    zero = np.zeros(real.action_space.shape)
    model, data, sub = real.mj_model, mujoco.MjData(real.mj_model), real.n_substeps

    def stepper(env):
        def step():
            *_, terminated, truncated, _ = env.step(zero)
            if terminated or truncated:
                env.reset()
        return step

    r, c, p = [], [], []
    for _ in range(rounds):
        r.append(_cpu(stepper(real), steps))
        c.append(_cpu(stepper(const), steps))
        p.append(_cpu(lambda: mujoco.mj_step(model, data, nstep=sub), steps))
    env_s, const_s, phys_s = (statistics.median(x) for x in (r, c, p))
    return {"env_us": 1e6 * env_s, "constant_hooks_us": 1e6 * const_s, "bare_physics_us": 1e6 * phys_s,
            "ratio": phys_s / env_s, "bound": phys_s / const_s}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n", type=int, default=16, help="copies / channels (default: %(default)s)")
    p.add_argument("--steps", type=int, default=1500, help="calls per round (default: %(default)s)")
    p.add_argument("--rounds", type=int, default=5, help="interleaved rounds (default: %(default)s)")
    p.add_argument("--bound", nargs="*", default=["fo_envs/ScaraTracking-v0", "fo_envs/ScaraIsoPath-v0",
                                                  "fo_envs/InertialAxis-v0"], metavar="ENV_ID",
                   help="envs for the constant-hooks bound (default: the SCARA, RRPR and inertial axis)")
    args = p.parse_args(argv)
    for name, value in (("--n", args.n), ("--steps", args.steps), ("--rounds", args.rounds)):
        if value < 1:
            p.error(f"{name} must be >= 1, got {value}")
    register_all()
    ph = physics(args.n, args.steps, args.rounds)
    print(f"physics: one axis {ph['one_axis_us']:.1f} us a control period; {args.n} axes in one model "
          f"{ph['n_axes_us']:.1f} us ({ph['per_axis_us']:.1f} us an axis); axis 0 bit-identical over 200 "
          f"periods: {ph['axis0_bit_identical']}")
    co = controller(args.n, args.steps, args.rounds)
    print(f"controller: PDD on 1 channel {co['one_channel_us']:.1f} us, on {args.n} channels "
          f"{co['n_channels_us']:.1f} us; bit-identical per channel: {co['bit_identical_per_channel']}"
          + ("" if co["first_differing_sample"] is None
             else f" (differs from sample {co['first_differing_sample']})"))
    for env_id in args.bound:
        b = bound(env_id, args.steps, args.rounds)
        print(f"bound: {env_id}: {b['env_us']:.0f} us a step, {b['constant_hooks_us']:.0f} with constant "
              f"hooks, bare physics {b['bare_physics_us']:.0f}; ratio {b['ratio']:.2f}, best with free hooks "
              f"{b['bound']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
