"""The batched vacuum gripper (fo_envs.envs.vacuum.batched): the native vector env's batches step N
grippers at once, and every env of the batch is the single env of its seed, bit for bit, in every
field of every step (observations, rewards, flags, the whole infos, the state an env shows afterwards)."""

from __future__ import annotations

from functools import partial

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from fo_envs.envs.vacuum.batched import VacuumGripperGraspBatch
from fo_envs.envs.vacuum.env import VacuumGripperGraspEnv
from fo_envs.envs.vacuum.mvf import equilibrium_rhs
from fo_envs.envs.vacuum.trajectory import planar_state_loads
from fo_envs.registry import register_all
from tests.core.test_vector import _assert_infos_equal
from tests.envs.batched_checks import check_fallback, episodes_ended, run_equal, vector_and_sync

register_all()

ID = "fo_envs/VacuumGripperGrasp-v0"
#: short episodes (the box's carry takes 0.54 s, the trapezoid's 0.51 s); the direct mode's random
#: vacuum drops the object, so some episodes terminate early while the others go on
CASES = {
    "paper": dict(duration=0.6),
    "benchmark": dict(duration=0.7, task="benchmark"),
    "direct": dict(duration=0.6, action_mode="direct"),
    "trapezoid, noise": dict(duration=0.6, case="trapezoid", sensor_noise_std=1e-3),
}


_pair = partial(vector_and_sync, ID)  # (n, autoreset mode, **keywords)


def _run_equal(native, sync, n_steps, seed, scale=1.5):
    """Step both with the same random actions (beyond [-1, 1]: the clip, and F_v at the cup's
    capacity); every field equal. Returns (episode ends, early terminations, steps with a seal lost)."""
    results = run_equal(native, sync, n_steps, seed, -scale, scale)
    terminated = sum(int(r[2].sum()) for r in results)
    seal_lost = sum(int((r[4].get("cost_terms", {}).get("seal_lost", 0.0) > 0).sum()) for r in results)
    return episodes_ended(results), terminated, seal_lost


@pytest.mark.parametrize(("case", "mode"), [(c, AutoresetMode.NEXT_STEP) for c in CASES]
                         + [(c, AutoresetMode.SAME_STEP) for c in ("paper", "benchmark", "direct")])
def test_batch_equals_single_envs(case, mode):
    native, sync = _pair(3, mode, **CASES[case])
    try:
        batch = native.unwrapped._batches[0].venv
        assert batch.batched is VacuumGripperGraspBatch
        ended, terminated, seal_lost = _run_equal(native, sync, 130, seed=3)
        assert ended >= 6, "the run should cross episode ends"
        if case == "direct":  # the object lost (the loss term, dropped), seals lost before
            assert terminated >= 1 and seal_lost >= 1
    finally:
        native.close()
        sync.close()


def _assert_state_equal(native, sync):
    for name in ("time", "theta_f", "classical_command", "applied_command", "_cost_total", "_cost_sums",
                 "samples", "move_time"):
        for x, y in zip(native.get_attr(name), sync.get_attr(name), strict=True):
            np.testing.assert_array_equal(x, y, err_msg=name)
    for x, y in zip(native.get_attr("measurement"), sync.get_attr("measurement"), strict=True):
        for p, q in zip(x, y, strict=True):
            np.testing.assert_array_equal(p, q)
            assert type(p) is type(q)
    for x, y in zip(native.get_attr("mj_data"), sync.get_attr("mj_data"), strict=True):
        for name in ("qpos", "qvel", "ctrl", "xfrc_applied", "xpos", "xmat"):
            np.testing.assert_array_equal(getattr(x, name), getattr(y, name), err_msg=name)
        assert x.time == y.time
    for x, y in zip(native.get_attr("sim"), sync.get_attr("sim"), strict=True):
        for name in ("theta_d", "omega_d", "sealed", "slip", "slip_rate", "lost_time", "onset_time",
                     "_n_sealed", "_normal_sum", "_pxn_sum"):
            np.testing.assert_array_equal(getattr(x, name), getattr(y, name), err_msg=name)
            assert type(getattr(x, name)) is type(getattr(y, name)), name
        assert list(x._tang_hist) == list(y._tang_hist) and x._tang_hist.maxlen == y._tang_hist.maxlen
    for x, y in zip(native.call("_episode_metrics"), sync.call("_episode_metrics"), strict=True):
        assert x.keys() == y.keys()
        for k in x:
            np.testing.assert_array_equal(x[k], y[k], err_msg=k)


def test_state_seen_between_steps_and_set_attr():
    """Mid-episode, an env's attributes (MuJoCo state, the simulation's seals and slip window, the
    measurement, the samples and metrics) are the single env's; set_attr changes what the next steps
    compute, as it does for the single envs."""
    native, sync = _pair(3, duration=0.8, action_mode="direct")
    try:
        _run_equal(native, sync, 37, seed=4, scale=1.0)
        _assert_state_equal(native, sync)
        native.set_attr("effort_weight", [0.5, 1.0, 2.0])
        sync.set_attr("effort_weight", [0.5, 1.0, 2.0])
        native.set_attr("loss_penalty", [10.0, 20.0, 30.0])
        sync.set_attr("loss_penalty", [10.0, 20.0, 30.0])
        rng = np.random.default_rng(9)
        for k in range(60):  # through the episode's end, from the changed state
            act = rng.uniform(-1.2, 1.2, native.action_space.shape).astype(np.float32)
            ra, rb = native.step(act), sync.step(act)
            np.testing.assert_array_equal(ra[0], rb[0], err_msg=f"step {k}")
            np.testing.assert_array_equal(ra[1], rb[1], err_msg=f"step {k}")
            _assert_infos_equal(ra[4], rb[4], f"step {k}")
            if k == 20:
                _assert_state_equal(native, sync)
    finally:
        native.close()
        sync.close()


def test_a_diverging_env_ends_alone():
    """An env whose object's state goes non-finite mid-episode (MuJoCo warns and resets it) ends on a
    divergence while the others go on, the whole run as the single envs' (its controller not asked)."""
    native, sync = _pair(3, duration=0.6, sensor_noise_std=1e-3)
    try:
        _run_equal(native, sync, 10, seed=2)
        for venv in (native, sync):
            venv.get_attr("mj_data")[1].qvel[4] = np.nan  # the object's, not the hinge's
        rng = np.random.default_rng(5)
        diverged = 0
        for k in range(60):
            act = rng.uniform(-1, 1, native.action_space.shape).astype(np.float32)
            ra, rb = native.step(act), sync.step(act)
            for x, y in zip(ra[:4], rb[:4], strict=True):
                np.testing.assert_array_equal(x, y, err_msg=f"step {k}")
            _assert_infos_equal(ra[4], rb[4], f"step {k}")
            diverged += int(ra[4].get("diverged", np.zeros(3, bool)).sum())
        assert diverged == 1
        _assert_state_equal(native, sync)
    finally:
        native.close()
        sync.close()


def test_force_law_on_arrays_is_the_sims_own():
    """The batch's force law of a physics step (``_apply_vacuum``: the cups' offsets by stacked ``@``
    and ``einsum``, the seals, the slip window, the wrench) against each env's
    ``VacuumGripperSim._apply_vacuum`` on the same frames: random poses, so seals are lost too."""
    envs = [VacuumGripperGraspEnv(case=case) for case in ("sphere", "sphere", "sphere", "sphere")]
    for i, env in enumerate(envs):
        env.reset(seed=i)
    batch = VacuumGripperGraspBatch(envs)
    rng = np.random.default_rng(0)
    n, g, o = batch.n, batch.g, batch.o
    for k in range(60):
        rot = np.linalg.qr(rng.normal(size=(2 * n, 3, 3)))[0]
        batch.xmat[:, g], batch.xmat[:, o] = rot[:n].reshape(n, 9), rot[n:].reshape(n, 9)
        batch.xpos[:, g] = rng.normal(0.0, 1.0, (n, 3))
        # small offsets from the nominal pose early on, larger later (seals then go)
        batch.xpos[:, o] = batch.xpos[:, g] + rng.normal(0.0, 0.001 * (1 + k), (n, 3))
        if k < 30:  # the object's frame the gripper's, nearly
            batch.xmat[:, o] = batch.xmat[:, g]
        batch.xipos[:, o] = batch.xpos[:, o] + rng.normal(0.0, 1e-3, (n, 3))
        fv = rng.uniform(0.0, 40.0, n)
        wrench = batch._apply_vacuum(fv)
        gap_b, tang_b, _ = batch._cup_offsets()
        for i, env in enumerate(envs):
            sim = env.sim
            xfrc = np.zeros(6)
            frames = (batch.xmat[i, g].reshape(3, 3).copy(), batch.xmat[i, o].reshape(3, 3).copy(),
                      batch.xpos[i, g].copy(), batch.xpos[i, o].copy(), batch.xipos[i, o].copy(), xfrc)
            gap, tang = sim._cup_offsets(*frames[:4], sim.g_home + sim.grasp.points)
            np.testing.assert_array_equal(gap_b[i], gap)
            np.testing.assert_array_equal(tang_b[i], tang)
            sim._apply_vacuum(float(fv[i]), frames, sim.g_home + sim.grasp.points)
            np.testing.assert_array_equal(wrench[i], xfrc)
            np.testing.assert_array_equal(batch.sealed[i], sim.sealed)
            assert batch.n_sealed[i] == sim._n_sealed
            np.testing.assert_array_equal(batch.normal_sum[i], sim._normal_sum)
            np.testing.assert_array_equal(batch.pxn_sum[i], sim._pxn_sum)
            assert batch.slip[i] == sim.slip and batch.slip_rate[i] == sim.slip_rate
            h = list(sim._tang_hist)
            assert batch.hist[i, batch.hist_len - len(h):].tolist() == h
    assert not batch.sealed.all(), "the random poses should break seals"


def test_mvf_data_on_arrays_is_the_envs_own():
    """The right-hand sides the batch hands each env's MVF problem (``_rhs``) are the bytes of the
    env's own ``planar_state_loads`` then ``equilibrium_rhs`` (the problem's cache is keyed by them),
    for the nominal problem and the object really carried (task="benchmark": its mass drawn), at
    random states and at rest (zeros, and negative zeros)."""
    envs = [VacuumGripperGraspEnv(task="benchmark", case=case) for case in ("box", "trapezoid", "box")]
    for i, env in enumerate(envs):
        env.reset(seed=i)
    batch = VacuumGripperGraspBatch(envs)
    assert all(p is not e.problem for p, e in zip(batch.mvf_problems["object"], envs, strict=True))
    rng = np.random.default_rng(1)
    for k in range(300):
        size = batch.n
        th, w, a = rng.uniform(-3, 3, size), rng.normal(0, 5, size), rng.normal(0, 50, size)
        if k % 3 == 0:
            w[rng.random(size) < 0.5], a[rng.random(size) < 0.5] = 0.0, -0.0
        batch.qpos0[:], batch.qvel0[:] = th, w
        batch._state_loads()
        for which in ("nominal", "object"):
            b = batch._rhs(a, which)
            for i, problem in enumerate(batch.mvf_problems[which]):
                loads = planar_state_loads(float(th[i]), float(w[i]), float(a[i]), envs[i].radius)
                ref = equilibrium_rhs(problem.grasp, *loads, problem.torque_sign)
                assert b[i].tobytes() == ref.tobytes(), (k, which, i)


def test_keywords_it_does_not_cover_step_env_by_env():
    check_fallback(ID, VacuumGripperGraspBatch, [dict(action_delay=1), dict(case="prism")], 20,
                   duration=0.6)
