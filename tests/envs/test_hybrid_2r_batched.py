"""The batched 2R arm (fo_envs.envs.hybrid_2r.batched): the native vector env's batches step N arms at
once, and every env of the batch is the single env of its seed, bit for bit, in every field of every
step (observations, rewards, flags, the whole infos, the state an env shows afterwards)."""

from __future__ import annotations

from functools import partial

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from fo_envs.envs.hybrid_2r.batched import HybridForce2RBatch
from fo_envs.registry import register_all
from tests.envs.batched_checks import (
    check_fallback,
    run_equal_ends,
    step_equal,
    steps_equal,
    vector_and_sync,
)

register_all()

ID = "fo_envs/HybridForce2R-v0"
#: short episodes (60-80 steps) with the pulse inside them; actions up to 1.5 reach the clip at 1
#: (residual 1000 N: the tip leaves the surface and hits it again, the contact and force terms on)
SHORT = dict(duration=0.06, pulse_start=0.02, pulse_length=0.02)
CASES = {
    "paper": SHORT,
    "benchmark": dict(SHORT, task="benchmark"),
    "direct, force pulse, backlash": dict(SHORT, action_mode="direct", pulse="force", joint_model="backlash"),
    "benchmark, pd/pi, flexible, noise": dict(duration=0.08, pulse_start=0.01, task="benchmark",
                                               controller="pdpi", joint_model="flexible",
                                               sensor_noise_std=1e-4, pulse="force"),
}


_pair = partial(vector_and_sync, ID)  # (n, autoreset mode, **keywords)


_run_equal = run_equal_ends


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_batch_equals_single_envs(case, mode):
    native, sync = _pair(3, mode, **CASES[case])
    try:
        batch = native.unwrapped._batches[0].venv
        assert batch.batched is HybridForce2RBatch
        ended = _run_equal(native, sync, 170, seed=3)
        assert ended >= 6, "the run should cross episode ends"
        assert batch._stepper is not None, "the batch stepped the envs"
    finally:
        native.close()
        sync.close()


def test_contact_lost_and_force_peaks_are_seen():
    """Strong actions make the contact and force-peak terms and both cost terms take both values (so
    the runs compare them on and off)."""
    native, sync = _pair(3, **SHORT)
    try:
        rng = np.random.default_rng(5)
        native.reset(seed=5)
        sync.reset(seed=5)
        seen = {"contact": set(), "force_peak": set(), "contact_lost": set(), "force_limit": set()}
        for k in range(120):
            act = rng.uniform(-1.5, 1.5, native.action_space.shape).astype(np.float32)
            info = step_equal(native, sync, act, f"step {k}")[4]
            terms = info.get("reward_terms", {})
            costs = info.get("cost_terms", {})
            for name in ("contact", "force_peak"):
                seen[name] |= {bool(v != 0.0) for v in terms.get(name, ())}
            for name in ("contact_lost", "force_limit"):
                seen[name] |= {bool(v) for v in costs.get(name, ())}
        assert all(v == {False, True} for v in seen.values()), seen
    finally:
        native.close()
        sync.close()


def test_divergences_end_some_envs_while_the_others_go_on():
    """Torques beyond MuJoCo's bound (a huge command_scale): some envs diverge on a step (MuJoCo's
    warning, or the state check), each finished by its own _step_tail, while the others step on. An
    episode whose first step diverges sums "diverged" only, and the others never get it (the cost
    terms each env has summed are its own: the episode's metrics compare them)."""
    native, sync = _pair(4, duration=0.05, pulse_start=0.01, action_mode="direct", command_scale=1e10)
    try:
        rng = np.random.default_rng(2)
        native.reset(seed=2)
        sync.reset(seed=2)
        mixed = 0
        for k in range(80):
            act = (rng.uniform(-1.0, 1.0, native.action_space.shape) * (rng.uniform(size=(4, 1)) < 0.1)
                   ).astype(np.float32)
            info = step_equal(native, sync, act, f"step {k}")[4]
            diverged = info["diverged"][info["_diverged"]]
            mixed += int(diverged.any() and not diverged.all())
        assert mixed >= 2
    finally:
        native.close()
        sync.close()


def _controller_state(c):
    """The controller's memory, as one float64 array (its bits are compared, so -0.0 != 0.0)."""
    law_p, law_f = c.position_law, c.force_law
    if hasattr(law_p, "_f"):
        parts = [law_p._f._x, law_p._f._y, law_f._f._x, law_f._f._y]
    else:
        parts = [law_p._prev, [float(law_p._first)], law_f._int]
    parts += [c.last_position_output, c.last_force_output]
    return np.concatenate([np.ravel(np.asarray(p, dtype=float)) for p in parts])


def _assert_same_state(native, sync):
    for name in ("time", "_cost_total", "_cost_sums", "samples"):
        for x, y in zip(native.get_attr(name), sync.get_attr(name), strict=True):
            assert type(x) is type(y) and x == y, name
    for name in ("measured_error", "error_rate", "classical_command", "applied_command"):
        for x, y in zip(native.get_attr(name), sync.get_attr(name), strict=True):
            assert x.dtype == y.dtype, name
            np.testing.assert_array_equal(x, y, err_msg=name)
    for x, y in zip(native.get_attr("measurement"), sync.get_attr("measurement"), strict=True):
        for p, q in zip(x, y, strict=True):
            assert type(p) is type(q)
            np.testing.assert_array_equal(p, q)
    for x, y in zip(native.get_attr("controller"), sync.get_attr("controller"), strict=True):
        bits = _controller_state(x).view(np.int64), _controller_state(y).view(np.int64)
        np.testing.assert_array_equal(*bits)
    for x, y in zip(native.get_attr("mj_data"), sync.get_attr("mj_data"), strict=True):
        np.testing.assert_array_equal(x.qpos, y.qpos)
        np.testing.assert_array_equal(x.qvel, y.qvel)
        np.testing.assert_array_equal(x.efc_force, y.efc_force)
        assert x.time == y.time
    for x, y in zip(native.get_attr("metrics"), sync.get_attr("metrics"), strict=True):
        for p, q in zip(x.arrays(), y.arrays(), strict=True):
            np.testing.assert_array_equal(p, q)


@pytest.mark.parametrize("case", ["paper", "benchmark, pd/pi, flexible, noise"])
def test_state_seen_between_steps_and_set_attr(case):
    """Mid-episode, an env's attributes (MuJoCo state, controller memory, measurement, metrics) are the
    single env's; set_attr changes what the next steps compute, as it does for the single envs."""
    kw = dict(CASES[case], duration=0.12)
    native, sync = _pair(3, **kw)
    try:
        _run_equal(native, sync, 37, seed=4)
        _assert_same_state(native, sync)
        for name, values in (("effort_weight", [0.5, 1.0, 2.0]), ("force_limit", [0.5, 1.0, 3.0])):
            native.set_attr(name, values)
            sync.set_attr(name, values)
        rng = np.random.default_rng(9)
        steps_equal(native, sync, 60, rng)  # on from the changed state; the state again after more steps
        _assert_same_state(native, sync)
        steps_equal(native, sync, 40, rng)  # through the episode's end
    finally:
        native.close()
        sync.close()


def test_keywords_it_does_not_cover_step_env_by_env():
    check_fallback(ID, HybridForce2RBatch, [dict(action_delay=1)], 70,
                   **SHORT)


def test_a_bad_action_raises_the_single_envs_error():
    native, sync = _pair(2, **SHORT)
    try:
        native.reset(seed=0)
        sync.reset(seed=0)
        bad = np.array([[0.0, 0.0], [np.nan, 0.0]], dtype=np.float32)
        for venv in (native, sync):
            with pytest.raises(ValueError, match="finite"):
                venv.step(bad)
        with pytest.raises(ValueError, match="shape"):
            native.step(np.zeros((2, 3), dtype=np.float32))
    finally:
        native.close()
        sync.close()
