"""The per-step forms chosen for speed in the PDD controllers and the InertialAxis / ScaraIsoPath envs
(issue 16) give the same bits as the numpy forms they replace (the episodes' hashes check the paths
the contract tests run; these check the forms on many random inputs, NaN and inf included)."""

import numpy as np
import pytest

from fo_envs.controllers import position_schemes
from fo_envs.controllers.pdd import PDDController
from fo_envs.controllers.position_schemes import RrprPositionController, _solve
from fo_envs.core.floats import clip
from fo_envs.envs.rrpr.model import RrprScara

RNG = np.random.default_rng(20240616)


def _samples(n, size, scale=1.0):
    x = RNG.normal(size=(n, size)) * scale * RNG.choice([1e-6, 1e-2, 1.0, 1e3], size=(n, size))
    return x


def _same(a, b):
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b), strict=True)


def test_clip_is_np_clip():
    x = np.concatenate([_samples(2000, 1).ravel(), [np.nan, np.inf, -np.inf, 0.0, -0.0, 3.0, -3.0]])
    for limit in (3.0, 1e-3, 1e300):
        got = np.array([clip(v, limit) for v in x.tolist()])
        _same(got, np.clip(x, -limit, limit))
        assert np.array_equal(np.signbit(got), np.signbit(np.clip(x, -limit, limit)))


def _array_command(ctrl: PDDController, e: np.ndarray, half: np.ndarray, e_prev: np.ndarray):
    """The pre-speed array arithmetic of ``PDDController.command`` (after the filter's update):
    (D^1 e, u before saturation, the saturated u)."""
    d = (e - e_prev) / ctrl.dt
    u = ctrl.kp * e + ctrl.kd * d + ctrl.khd * half
    return d, u, (u if ctrl.tau_max is None else np.clip(u, -ctrl.tau_max, ctrl.tau_max))


@pytest.mark.parametrize("channels", [1, 4, 60])  # 60: the batched closed-form loop's size
@pytest.mark.parametrize("tau_max", [None, 0.5])
def test_controller_float_form_is_the_array_form(channels, tau_max):
    """``command``'s per-channel floats against the array form on the same inputs, step by step."""
    kw = dict(kp=RNG.uniform(0, 900, channels), kd=RNG.uniform(0, 200, channels),
              khd=RNG.uniform(0, 100, channels), dt=0.01, tau_max=tau_max, channels=channels)
    fast, ref = PDDController(**kw), PDDController(**kw)
    errors = _samples(400, channels, 0.01)
    errors[100, 0], errors[200, -1], errors[300, 0] = np.nan, np.inf, -0.0
    e_prev = np.zeros(channels)
    for e in errors:
        got = fast.command(e.copy())
        half = ref._half.update(e.copy())
        d, u, sat = _array_command(ref, e, half, e_prev)
        e_prev = e.copy()
        _same(got, sat)
        _same(fast.last_derivative, d)
        _same(fast.last_half_derivative, half)
        _same(fast.last_unsaturated, u)


def test_controller_takes_one_error_for_every_channel():
    a, b = PDDController(2.0, 0.5, 0.3, channels=3), PDDController(2.0, 0.5, 0.3, channels=3)
    _same(a.command(0.25), b.command(np.full(3, 0.25)))


def test_solve_is_np_linalg_solve():
    for a, b in zip(RNG.normal(size=(3000, 4, 4)), _samples(3000, 4), strict=True):
        _same(_solve(a, b), np.linalg.solve(a, b))
    with pytest.raises(np.linalg.LinAlgError):
        _solve(np.zeros((4, 4)), np.ones(4))


def test_solve_without_the_gufunc_falls_back(monkeypatch):
    monkeypatch.setattr(position_schemes, "_solve1", None)
    a, b = np.eye(4) * 2.0, np.ones(4)
    _same(_solve(a, b), np.linalg.solve(a, b))


def test_scheme_gravity_default_adds_zeros():
    c = RrprPositionController("joint", 1.0, 0.0, 0.0, tau_max=10.0, dt=0.01)
    out = c.command(joint_error=np.array([-0.0, 1.0, -0.0, 0.0]))
    _same(out, np.array([-0.0, 1.0, -0.0, 0.0]) + np.zeros(4))
    assert not np.signbit(out).any()


def test_kinematics_is_the_numpy_scalar_forms():
    """RrprScara.kinematics (behind forward_kinematics and jacobian) against the former numpy-scalar
    forms of x(q) and J(q), bit for bit."""
    arm = RrprScara()
    p = arm.params
    for q in RNG.uniform(-4, 4, size=(3000, 4)):
        q1, q2, q3, q4 = q
        s1, c1, s12, c12 = np.sin(q1), np.cos(q1), np.sin(q1 + q2), np.cos(q1 + q2)
        x_ref = np.array([p.l1 * np.cos(q1) + p.l2 * np.cos(q1 + q2),
                          p.l1 * np.sin(q1) + p.l2 * np.sin(q1 + q2), p.l0 - p.l3 - q3, q1 + q2 + q4])
        jac_ref = np.array([[-p.l1 * s1 - p.l2 * s12, -p.l2 * s12, 0.0, 0.0],
                            [p.l1 * c1 + p.l2 * c12, p.l2 * c12, 0.0, 0.0],
                            [0.0, 0.0, -1.0, 0.0], [1.0, 1.0, 0.0, 1.0]])
        x, jac = arm.kinematics(q)
        _same(x, x_ref)
        _same(jac, jac_ref)
        _same(arm.forward_kinematics(q), x_ref)
        _same(arm.jacobian(q), jac_ref)


def test_reward_float_forms_are_the_numpy_forms():
    """ScaraIsoPathEnv's reward: np.sum of four squares is the left-to-right ``sum`` of x * x, the
    saturation count is np.abs(...) >= limit summed, e @ e is e.dot(e)."""
    tau_max = np.array([120.0, 30.0, 150.0, 0.2])
    g = np.array([0.0, 0.0, -49.05, 0.0])
    lim = tau_max * (1.0 - 1e-9)
    for cmd in _samples(5000, 4, 50.0):
        rel = [c - gi for c, gi in zip(cmd.tolist(), g.tolist(), strict=True)]
        effort = sum([x * x for x in [r / t for r, t in zip(rel, tau_max.tolist(), strict=True)]])
        assert effort == float(np.sum(((cmd - g) / tau_max) ** 2))
        count = sum([abs(r) >= m for r, m in zip(rel, lim.tolist(), strict=True)])
        assert count == (np.abs(cmd - g) >= tau_max * (1.0 - 1e-9)).sum()
    for e in _samples(5000, 3, 0.01):
        assert float(e.dot(e)) == float(e @ e)
        assert np.sqrt(float(e.dot(e))) == np.linalg.norm(e)
