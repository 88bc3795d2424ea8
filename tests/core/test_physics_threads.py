"""core.mjutil.PhysicsThreads: many models' mj_step on threads, each the plain call's bits."""

import multiprocessing as mp

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import fo_envs  # noqa: F401  (registers the ids)
from fo_envs.core.mjutil import PhysicsThreads


def _models(env_id: str, n: int):
    """n envs' own models and data, reset with seeds 0..n-1 and stepped apart a little."""
    envs = [gym.make(env_id).unwrapped for _ in range(n)]
    for i, env in enumerate(envs):
        env.reset(seed=i)
        for _ in range(i % 3):
            env.step(env.action_space.sample())
    return envs


def _copies(envs):
    out = []
    for env in envs:
        d = mujoco.MjData(env.mj_model)
        mujoco.mj_copyData(d, env.mj_model, env.mj_data)
        out.append((env.mj_model, d, env.n_substeps))
    return out


@pytest.mark.parametrize("threads", [1, 2, 3])
@pytest.mark.parametrize("env_id", ["fo_envs/PuuContact-v0", "fo_envs/HybridForce2R-v0"])
def test_threads_step_each_model_as_the_plain_loop(env_id, threads):
    envs = _models(env_id, 5)
    threaded, plain = _copies(envs), _copies(envs)
    physics = PhysicsThreads(threads)
    rng = np.random.default_rng(0)
    try:
        for _ in range(20):
            for (_, a, _), (_, b, _) in zip(threaded, plain, strict=True):
                a.ctrl[:] = b.ctrl[:] = rng.normal(0.0, 1.0, a.ctrl.shape)
            physics.step(threaded)
            for m, d, nstep in plain:
                mujoco.mj_step(m, d, nstep)
    finally:
        physics.close()
    for (_, a, _), (_, b, _) in zip(threaded, plain, strict=True):
        for name in ("qpos", "qvel", "qacc", "qacc_warmstart", "site_xpos", "efc_force"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
        assert a.time == b.time and a.ncon == b.ncon


class _Boom:
    """Not an MjModel: mj_step raises TypeError on it, in whichever thread steps it."""


def test_an_error_in_a_helper_is_raised_after_every_part():
    envs = _models("fo_envs/InertialAxis-v0", 2)
    work = _copies(envs)
    physics = PhysicsThreads(2)
    try:
        t0 = work[0][1].time
        with pytest.raises(TypeError):
            physics.step([work[0], (_Boom(), work[1][1], 1)])  # the helper's part fails
        assert work[0][1].time > t0  # this thread's part was stepped
        physics.step(work)  # the helpers still serve
    finally:
        physics.close()


def test_a_call_after_an_interrupted_one_takes_its_stale_answers_first():
    envs = _models("fo_envs/InertialAxis-v0", 3)
    work, plain = _copies(envs), _copies(envs)
    physics = PhysicsThreads(2)
    try:
        physics.step(work)  # the helpers run
        # as a Ctrl-C in the wait would leave it: a helper's answer (here an error) not yet taken
        physics._done.put(RuntimeError("the interrupted call's"))
        physics._pending = 1
        physics.step(work)  # neither raises the stale error nor returns before its own helper
        for m, d, nstep in plain:
            mujoco.mj_step(m, d, nstep)
            mujoco.mj_step(m, d, nstep)
        for (_, a, _), (_, b, _) in zip(work, plain, strict=True):
            assert np.array_equal(a.qpos, b.qpos) and a.time == b.time
        assert physics._pending == 0
    finally:
        physics.close()


def _step_in_child(physics, work, queue):
    physics.step(work)
    queue.put(work[0][1].time)


def test_a_forked_child_gets_its_own_helpers():
    envs = _models("fo_envs/InertialAxis-v0", 2)
    work = _copies(envs)
    physics = PhysicsThreads(2)
    try:
        physics.step(work)  # the parent's helper runs
        ctx = mp.get_context("fork")
        queue = ctx.Queue()
        child = ctx.Process(target=_step_in_child, args=(physics, work, queue))
        child.start()
        t_child = queue.get(timeout=60)
        child.join(timeout=60)
        assert child.exitcode == 0
        assert t_child > work[0][1].time  # the child stepped its own copy, with helpers of its own
    finally:
        physics.close()


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2"])
def test_refuses_a_bad_thread_count(bad):
    with pytest.raises(ValueError, match="threads must be an integer >= 1"):
        PhysicsThreads(bad)


@pytest.mark.parametrize("threads", [1, 2, 3])
def test_map_calls_fn_once_for_each_item(threads):
    """``map``: every item once, whichever thread takes it. An error stops its thread and is raised
    when the others are done (one thread: the plain loop, which stops there)."""
    seen = []
    physics = PhysicsThreads(threads)
    physics.map(seen.append, list(range(40)))  # list.append is atomic under the GIL
    assert sorted(seen) == list(range(40))

    def fail_on_7(item):
        if item == 7:
            raise ValueError("item 7")
        seen.append(item)
    seen.clear()
    with pytest.raises(ValueError, match="item 7"):
        physics.map(fail_on_7, list(range(20)))
    assert sorted(seen) == (list(range(7)) if threads == 1 else [i for i in range(20) if i != 7])
    physics.close()
