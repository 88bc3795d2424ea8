"""The batched SCARA on the ISO path (fo_envs.envs.rrpr.batched): the native vector env's batches step N
arms at once, and every env of the batch is the single env of its seed, bit for bit, in every field of
every step (observations, rewards, flags, the whole infos, the state an env shows afterwards)."""

from __future__ import annotations

from functools import partial

import mujoco
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from fo_envs.controllers.position_schemes import _solve1
from fo_envs.envs.rrpr import batched as rrpr_batched
from fo_envs.envs.rrpr.batched import ScaraIsoPathBatch, _gemv_by_columns
from fo_envs.envs.rrpr.env import ScaraIsoPathEnv
from fo_envs.registry import register_all
from tests.core.test_vector import _assert_infos_equal
from tests.envs.batched_checks import (
    check_fallback,
    run_equal_ends,
    steps_equal,
    vector_and_sync,
)

register_all()

ID = "fo_envs/ScaraIsoPath-v0"
#: short episodes (a fast path, a short rest); tracking limits that end some episodes early. The direct
#: cases' random torques reach the actuator limits and the quill's end stops (stroke_limit)
CASES = {
    "paper": dict(speed=2.0, t_rest=0.05),  # the PDD^1/2 loses the path: early terminations
    "paper, to the end": dict(speed=1.5, t_rest=0.05, controller="pd"),
    "paper, direct": dict(speed=2.0, t_rest=0.05, action_mode="direct", max_tracking_error=1.5),
    "benchmark": dict(task="benchmark", t_rest=0.05, max_tracking_error=0.012),
    "benchmark, direct": dict(task="benchmark", t_rest=0.05, action_mode="direct", max_tracking_error=1.5),
    "joint, noise": dict(speed=2.0, t_rest=0.05, scheme="joint", sensor_noise_std=1e-4),
    "transpose, no gravity": dict(speed=2.0, t_rest=0.05, scheme="transpose_jacobian", gravity=False),
}


_pair = partial(vector_and_sync, ID)  # (n, autoreset mode, **keywords)


_run_equal = run_equal_ends


@pytest.fixture
def batched_steps(monkeypatch):
    """Counts the steps the batch made with its arrays (the fast path: no env ended), and the arms'
    periods in the combined model and alone (in their own models)."""
    count = [0, 0, 0]
    fast, advance = ScaraIsoPathBatch._fast_infos, ScaraIsoPathBatch._batch_advance

    def counted(self, *args):
        count[0] += 1
        return fast(self, *args)

    def periods(self, act):
        problems = advance(self, act)
        count[1] += int((~self.fresh).sum())
        count[2] += int(self.fresh.sum())
        return problems

    monkeypatch.setattr(ScaraIsoPathBatch, "_fast_infos", counted)
    monkeypatch.setattr(ScaraIsoPathBatch, "_batch_advance", periods)
    return count


#: what of an env's MuJoCo data is compared (its state, and what the last substep derived from it)
DATA_FIELDS = ("qpos", "qvel", "qacc", "qacc_warmstart", "ctrl", "site_xpos", "xpos", "xquat", "qfrc_bias",
               "actuator_force")


def _assert_data_equal(native, sync):
    for x, y in zip(native.get_attr("mj_data"), sync.get_attr("mj_data"), strict=True):
        for name in DATA_FIELDS:
            np.testing.assert_array_equal(getattr(x, name), getattr(y, name), err_msg=name)
        assert x.time == y.time


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_batch_equals_single_envs(case, mode, batched_steps):
    kw = CASES[case]
    native, sync = _pair(3, mode, **kw)
    try:
        assert native.unwrapped._batches[0].venv.batched is ScaraIsoPathBatch
        ended = _run_equal(native, sync, 200, seed=3)
        assert ended >= 2, "the run should cross episode ends"
        assert batched_steps[0] >= 60, "the batch stepped the envs"
    finally:
        native.close()
        sync.close()


def test_the_end_stops_and_the_optional_term(batched_steps):
    """Random direct torques push the quill onto its end stops (a joint-limit constraint in MuJoCo,
    ``stroke_limit`` in the cost) on batched steps; ``safety``, a term some envs have on a step, comes
    with its mask, and an env ending early while the others go on takes the per-env path for that
    step only."""
    native, sync = _pair(4, **CASES["paper, direct"])
    try:
        rng = np.random.default_rng(0)
        native.reset(seed=1)
        sync.reset(seed=1)
        stroke = safety = 0
        for k in range(150):
            act = rng.uniform(-2, 2, native.action_space.shape).astype(np.float32)
            ra, rb = native.step(act), sync.step(act)
            np.testing.assert_array_equal(ra[0], rb[0], err_msg=f"step {k}")
            np.testing.assert_array_equal(ra[1], rb[1], err_msg=f"step {k}")
            _assert_infos_equal(ra[4], rb[4], f"step {k}")
            if "cost_terms" in ra[4] and not (ra[2] | ra[3]).any():
                stroke += int(ra[4]["cost_terms"].get("stroke_limit", np.zeros(1)).sum())
            if k % 10 == 3:  # the arms as the single envs' (some in the combined model, some alone)
                _assert_data_equal(native, sync)
        assert stroke >= 10, "the quill should sit on an end stop on batched steps"
        combined, alone = batched_steps[1:]
        assert combined >= 50 and alone >= 50, "both ways of stepping an arm should be used"
        native.close()
        sync.close()
        native, sync = _pair(4, **CASES["paper"])
        native.reset(seed=2)
        sync.reset(seed=2)
        for k in range(120):
            act = rng.uniform(-1, 1, native.action_space.shape).astype(np.float32)
            ra, rb = native.step(act), sync.step(act)
            np.testing.assert_array_equal(ra[1], rb[1], err_msg=f"step {k}")
            _assert_infos_equal(ra[4], rb[4], f"step {k}")
            terms = ra[4].get("reward_terms", {})
            safety += int("safety" in terms and not terms["_safety"].all())
        assert safety
    finally:
        native.close()
        sync.close()


def test_state_seen_between_steps_and_set_attr():
    """Mid-episode, an env's attributes (MuJoCo state, controller memory, the latest sample, metrics)
    are the single env's; set_attr changes what the next steps compute, as it does for the single
    envs."""
    native, sync = _pair(3, task="benchmark", t_rest=0.05)
    try:
        _run_equal(native, sync, 37, seed=4)
        for name in ("time", "measured_joint_positions", "classical_command", "applied_command",
                     "_cost_total", "n_steps"):
            for x, y in zip(native.get_attr(name), sync.get_attr(name), strict=True):
                np.testing.assert_array_equal(x, y, err_msg=name)
        for x, y in zip(native.get_attr("sample"), sync.get_attr("sample"), strict=True):
            assert x._fields == y._fields
            for f, p, q in zip(x._fields, x, y, strict=True):
                np.testing.assert_array_equal(p, q, err_msg=f)
                assert type(p) is type(q), f
        for x, y in zip(native.get_attr("controller"), sync.get_attr("controller"), strict=True):
            for a in ("last_error", "last_unsaturated", "last_derivative", "last_half_derivative"):
                np.testing.assert_array_equal(getattr(x, a), getattr(y, a), err_msg=a)
            np.testing.assert_array_equal(x.pdd._half._hist, y.pdd._half._hist)
            np.testing.assert_array_equal(x.pdd.last_unsaturated, y.pdd.last_unsaturated)
            assert x.pdd._e_prev == y.pdd._e_prev
        _assert_data_equal(native, sync)
        for x, y in zip(native.get_attr("metrics"), sync.get_attr("metrics"), strict=True):
            for p, q in zip(x.arrays(), y.arrays(), strict=True):
                np.testing.assert_array_equal(p, q)
        for name, values in (("effort_weight", [0.5, 1.0, 2.0]), ("max_tracking_error", [0.01, 0.2, 0.013])):
            native.set_attr(name, values)
            sync.set_attr(name, values)
        steps_equal(native, sync, 80, np.random.default_rng(9))  # from the changed state, past episode ends
    finally:
        native.close()
        sync.close()


def test_keywords_it_does_not_cover_step_env_by_env():
    check_fallback(ID, ScaraIsoPathBatch, [dict(action_delay=1), dict(metrics_every_substep=True)], 20,
                   speed=2.0, t_rest=0.05)


def test_an_arm_the_combined_model_does_not_reproduce_steps_alone(batched_steps):
    """An env whose own model was changed (here a joint's damping, through get_attr) is stepped in its
    own model, the others in the combined one: every env stays the single env."""
    native, sync = _pair(3, **CASES["benchmark"])
    try:
        _run_equal(native, sync, 5, seed=6)
        for venv in (native, sync):
            venv.get_attr("mj_model")[1].dof_damping[0] = 2.0
        rng = np.random.default_rng(1)
        for k in range(40):
            act = rng.uniform(-1, 1, native.action_space.shape).astype(np.float32)
            ra, rb = native.step(act), sync.step(act)
            for x, y in zip(ra[:4], rb[:4], strict=True):
                np.testing.assert_array_equal(x, y, err_msg=f"step {k}")
            _assert_infos_equal(ra[4], rb[4], f"step {k}")
        envs = native.unwrapped._batches[0].venv.envs
        assert ScaraIsoPathBatch(envs).alone.tolist() == [False, True, False]
        _assert_data_equal(native, sync)
    finally:
        native.close()
        sync.close()


def test_the_array_forms_are_the_single_calls():
    """What the batch computes on arrays of N where the env calls numpy on one env's values (the module
    docstring's list), on this machine's numpy and BLAS: the same bits."""
    rng = np.random.default_rng(0)
    q = rng.uniform(-4.0, 4.0, (500, 8))
    for f in (np.sin, np.cos):  # kinematics: on numpy scalars
        assert np.array_equal(f(q), np.vectorize(lambda v, f=f: float(f(np.float64(v))))(q))
    e = rng.normal(0.0, 0.01, (2000, 3))  # error.dot(error)
    assert np.array_equal(e[:, 0] * e[:, 0] + e[:, 1] * e[:, 1] + e[:, 2] * e[:, 2], [v.dot(v) for v in e])
    jac, b = rng.normal(size=(500, 4, 4)), rng.normal(size=(500, 4))  # _solve's gufunc on a stack
    assert np.array_equal(_solve1(jac, b, signature="dd->d"),
                          [_solve1(j, v, signature="dd->d") for j, v in zip(jac, b, strict=True)])
    for n in (2, 3, 4, 7, 8, 16):
        assert _gemv_by_columns(n), "the gemv on N histories differs here: the batch goes per env"
    env = ScaraIsoPathEnv()
    w = env.controller.pdd._half._w
    h = rng.normal(0.0, 0.01, (7, 8, 4))
    np.testing.assert_array_equal((w @ h.reshape(7, 32)).reshape(8, 4),
                                  [w @ np.ascontiguousarray(h[:, i]) for i in range(8)])
    assert rrpr_batched._E_SCALE_SQ == 0.01**2
    envs = [ScaraIsoPathEnv(physics_dt=0.0007, control_dt=0.0028) for _ in range(2)]
    for e in envs:
        e.reset(seed=0)
    clock = ScaraIsoPathBatch(envs).clock  # MuJoCo's time after j steps
    data = mujoco.MjData(envs[0].mj_model)
    for j in range(min(len(clock), 1001)):
        assert clock[j] == data.time, j
        mujoco.mj_step(envs[0].mj_model, data)
