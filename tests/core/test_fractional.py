"""The one fractional-calculus implementation against closed forms and printed coefficients."""

import math

import numpy as np
import pytest

from fo_envs.core.fractional import (
    FractionalDerivative,
    compensated_stiffness,
    gl_weight_sum,
    gl_weights,
)


def test_half_derivative_coefficients_of_pdd_half_paper():
    # scara-rrpr-pdd-half-position-control, eq. (2): the six coefficients after w_0 = 1
    printed = [1, -1 / 2, -1 / 8, -1 / 16, -5 / 128, -7 / 256, -21 / 1024]
    np.testing.assert_allclose(gl_weights(0.5, 6), printed, rtol=0, atol=1e-15)


def test_integer_orders_are_binomial_differences():
    np.testing.assert_allclose(gl_weights(1.0, 4), [1, -1, 0, 0, 0], atol=1e-15)
    np.testing.assert_allclose(gl_weights(2.0, 3), [1, -2, 1, 0], atol=1e-15)
    np.testing.assert_allclose(gl_weights(0.0, 3), [1, 0, 0, 0], atol=1e-15)


def test_weight_sum_tends_to_zero_for_positive_order():
    # sum_{j<=n} w_j = prod (1 - (alpha+1)/j) ... -> 0 as n grows for alpha > 0
    assert gl_weight_sum(0.5, 10) == pytest.approx(np.sum(gl_weights(0.5, 10)))
    assert gl_weight_sum(0.5, 10) == pytest.approx(0.17620, abs=1e-5)
    assert abs(gl_weight_sum(0.5, 10000)) < 1e-2


def _full_memory(alpha, f, t_end, dt):
    k = int(round(t_end / dt))
    filt = FractionalDerivative(alpha, n=k, dt=dt, channels=1)
    out = None
    for i in range(k + 1):
        out = filt.update([f(i * dt)])
    return float(out[0])


def test_half_derivative_of_t_closed_form():
    # D^1/2 t = 2 sqrt(t/pi); GL is first-order accurate in dt
    t, dt = 1.0, 1e-3
    assert _full_memory(0.5, lambda s: s, t, dt) == pytest.approx(2 * math.sqrt(t / math.pi), rel=2e-3)


def test_half_derivative_of_step_closed_form():
    # D^1/2 1 = 1/sqrt(pi t) for a unit step at t = 0
    t, dt = 0.5, 1e-3
    assert _full_memory(0.5, lambda s: 1.0, t, dt) == pytest.approx(1 / math.sqrt(math.pi * t), rel=2e-3)


def test_finite_memory_filter_on_constant_gives_weight_sum():
    # the steady-state bias that eq. (17) compensates
    dt, n = 0.005, 10
    filt = FractionalDerivative(0.5, n, dt, channels=3)
    for _ in range(50):
        y = filt.update([1.0, -2.0, 0.5])
    np.testing.assert_allclose(y, gl_weight_sum(0.5, n) / math.sqrt(dt) * np.array([1.0, -2.0, 0.5]))


def test_channels_are_independent_and_reset_restores_state():
    filt = FractionalDerivative(0.5, 10, 0.005, channels=2)
    single = FractionalDerivative(0.5, 10, 0.005, channels=1)
    rng = np.random.default_rng(1)
    for x in rng.normal(size=(30, 2)):
        y2 = filt.update(x)
        y1 = single.update(x[:1])
    assert y2[0] == pytest.approx(y1[0])
    filt.reset()
    assert np.all(filt.update([0.0, 0.0]) == 0.0)


def test_compensated_stiffness_eq17():
    k, hd, dt, n = 8e5, 23600.0, 0.005, 10
    expected = k - gl_weight_sum(0.5, n) / math.sqrt(dt) * hd
    assert compensated_stiffness(k, hd, 0.5, n, dt) == pytest.approx(expected)
    # with compensation, the filter's constant-error force plus K' e equals k e
    filt = FractionalDerivative(0.5, n, dt)
    for _ in range(20):
        hde = filt.update([1e-3])[0]
    assert compensated_stiffness(k, hd, 0.5, n, dt) * 1e-3 + hd * hde == pytest.approx(k * 1e-3)


@pytest.mark.parametrize(
    "bad", [dict(alpha=float("nan"), n=3), dict(alpha=0.5, n=-1), dict(alpha=0.5, n=2.5)]
)
def test_bad_weights_input(bad):
    with pytest.raises(ValueError):
        gl_weights(**bad)


def test_bad_filter_input():
    with pytest.raises(ValueError, match="dt"):
        FractionalDerivative(0.5, 10, 0.0)
    with pytest.raises(ValueError, match="channels"):
        FractionalDerivative(0.5, 10, 0.005, channels=0)
