"""The checks every batched scenario's test makes (tests/envs/test_<name>_batched.py): the native vector
env, whose batches the scenario's batched class steps, against Gymnasium's SyncVectorEnv of the single
envs, every field of every step equal to the bit."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from tests.core.test_vector import _assert_infos_equal


def vector_and_sync(env_id: str, n: int, autoreset=AutoresetMode.NEXT_STEP, **kw):
    """``gym.make_vec(env_id)`` in one process (its batch is the batched class's) and the
    ``SyncVectorEnv`` of ``n`` ``gym.make`` envs, both with the keywords ``kw``."""
    native = gym.make_vec(env_id, num_envs=n, workers=1, autoreset_mode=autoreset, **kw)
    sync = SyncVectorEnv([lambda: gym.make(env_id, **kw)] * n, autoreset_mode=autoreset)
    return native, sync


def bits_equal(x, y, msg: str) -> None:
    """The same array to the bit: dtype, shape and bytes (``assert_array_equal`` takes -0.0 for 0.0)."""
    x, y = np.asarray(x), np.asarray(y)
    if x.dtype != y.dtype or x.shape != y.shape or x.tobytes() != y.tobytes():
        np.testing.assert_array_equal(x, y, err_msg=msg)  # says where
        assert x.dtype == y.dtype and x.shape == y.shape, f"{msg}: {x.dtype}{x.shape} != {y.dtype}{y.shape}"
        raise AssertionError(f"{msg}: equal values, other bits (a signed zero?)")


def step_equal(native, sync, act, msg: str, infos=None):
    """One step of both with ``act``: observations, rewards and flags to the bit, the infos equal
    (after ``infos``, which may drop what cannot be equal, e.g. wall-clock times); the native result."""
    ra, rb = native.step(act), sync.step(act)
    for x, y in zip(ra[:4], rb[:4], strict=True):
        bits_equal(x, y, msg)
    _assert_infos_equal(*((ra[4], rb[4]) if infos is None else (infos(ra[4]), infos(rb[4]))), msg)
    return ra


def run_equal(native, sync, n_steps: int, seed: int, low: float = -1.5, high: float = 1.5, infos=None):
    """Reset both with ``seed``, then ``n_steps`` steps of the same random actions in [low, high)
    (beyond [-1, 1]: clipped, and the actuators at their limits), every field equal; the native
    steps' results."""
    a, ai = native.reset(seed=seed)
    b, bi = sync.reset(seed=seed)
    bits_equal(a, b, "reset")
    _assert_infos_equal(ai, bi)
    return steps_equal(native, sync, n_steps, np.random.default_rng(seed), low, high, infos)


def steps_equal(native, sync, n_steps: int, rng, low: float = -1.0, high: float = 1.0, infos=None):
    """``n_steps`` steps of both, on from where they are, with the same actions drawn from ``rng`` in
    [low, high), each ``step_equal``; the native steps' results."""
    return [step_equal(native, sync, rng.uniform(low, high, native.action_space.shape).astype(np.float32),
                       f"step {k}", infos) for k in range(n_steps)]


def episodes_ended(results) -> int:
    """How many episodes ended over ``run_equal``'s steps."""
    return sum(int((r[2] | r[3]).sum()) for r in results)


def check_fallback(env_id: str, batch_class: type, uncovered: list[dict], n_steps: int, infos=None,
                   **short) -> None:
    """The scenario's batched class covers its defaults and the benchmark task; each keyword set in
    ``uncovered`` steps env by env (``unsupported`` says why), and such a vector env (``action_delay``,
    with the keywords ``short``) still equals the single envs over ``n_steps`` steps (``infos``:
    as for ``step_equal``)."""
    from fo_envs.core.batched import batched_class
    from fo_envs.registry import ENVS

    env_class = ENVS[env_id].env_class
    assert batched_class(env_class, env_class().keywords) is batch_class
    assert batched_class(env_class, env_class(task="benchmark").keywords) is batch_class
    for kw in uncovered:
        keywords = env_class(**kw).keywords
        assert batched_class(env_class, keywords) is None, kw
        assert batch_class.unsupported(keywords), kw
    native, sync = vector_and_sync(env_id, 2, action_delay=2, **short)
    try:
        assert native.unwrapped.batched is None
        run_equal(native, sync, n_steps, seed=0, infos=infos)
    finally:
        native.close()
        sync.close()


def run_equal_ends(native, sync, n_steps: int, seed: int, scale: float = 1.5) -> int:
    """``run_equal`` with actions in [-scale, scale); how many episodes ended."""
    return episodes_ended(run_equal(native, sync, n_steps, seed, -scale, scale))
