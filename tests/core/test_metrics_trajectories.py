import numpy as np
import pytest

from fo_envs.core.metrics import EpisodeMetrics, settling_time
from fo_envs.core.trajectories import GoReturnSetpoint, trapezoidal_velocity_profile


def test_trapezoid_matches_paper_numbers():
    # d = 0.15 m, t_mov = 0.3 s, alpha = 0.2: v_max = 0.625 m/s, a = 10.416 m/s^2 (Section 4)
    ts = np.linspace(0, 0.3, 3001)
    prof = np.array([trapezoidal_velocity_profile(0.15, 0.3, 0.2, t) for t in ts])
    assert prof[:, 1].max() == pytest.approx(0.625, rel=1e-9)
    assert prof[:, 2].max() == pytest.approx(10.41667, rel=1e-5)
    assert prof[-1, 0] == pytest.approx(0.15)
    # position is the integral of velocity
    assert np.trapezoid(prof[:, 1], ts) == pytest.approx(0.15, rel=1e-5)


def test_alpha_zero_is_a_constant_velocity_ramp():
    # the 3-PUU paper's reference: velocity steps, right-continuous
    assert trapezoidal_velocity_profile(0.1, 0.5, 0.0, 0.0) == (0.0, 0.2, 0.0)
    assert trapezoidal_velocity_profile(0.1, 0.5, 0.0, 0.25) == pytest.approx((0.05, 0.2, 0.0))
    assert trapezoidal_velocity_profile(0.1, 0.5, 0.0, 0.5) == (0.1, 0.0, 0.0)
    assert trapezoidal_velocity_profile(0.1, 0.5, 0.0, -0.1) == (0.0, 0.0, 0.0)


def test_go_return_setpoint_phases():
    x0 = np.array([0.5, 0.0, 0.5, 0.0])
    disp = [np.array([0.1, 0, 0, 0]), np.array([0, 0, -0.1, 0])]
    sp = GoReturnSetpoint(x0=x0, displacements=disp, t_mov=0.3, t_stop=1.0, alpha=0.2)
    assert sp.duration == pytest.approx(2 * 2 * 1.3)
    np.testing.assert_allclose(sp(0.0)[0], x0)
    np.testing.assert_allclose(sp(0.8)[0], x0 + disp[0])  # stopped at x0 + dx
    np.testing.assert_allclose(sp(2.0)[0], x0)  # returned
    np.testing.assert_allclose(sp(2.6 + 0.8)[0], x0 + disp[1])
    np.testing.assert_allclose(sp(10.0)[0], x0)
    assert len(sp.move_intervals()) == 4
    assert sp.rest_windows()[0] == pytest.approx((0.3, 1.3))
    assert sp.rest_windows()[-1][1] == pytest.approx(sp.duration)


def test_bad_profile_input():
    with pytest.raises(ValueError, match="alpha"):
        trapezoidal_velocity_profile(1.0, 0.3, 0.7, 0.1)
    with pytest.raises(ValueError, match="alpha"):
        trapezoidal_velocity_profile(1.0, 0.3, -0.1, 0.1)
    with pytest.raises(ValueError, match="t_mov"):
        trapezoidal_velocity_profile(1.0, 0.0, 0.2, 0.1)


def test_metrics_closed_forms():
    dt = 0.01
    m = EpisodeMetrics(dt, ("x", "y"), ("tau_1",))
    for k in range(100):
        m.add(k * dt, [0.002, -0.001], [3.0])
    s = m.summary()
    assert s["ise"] == pytest.approx((0.002**2 + 0.001**2) * 1.0)
    assert s["iae"] == pytest.approx(0.003)
    assert s["ice"] == pytest.approx(9.0)
    assert s["e_x_max"] == pytest.approx(0.002)
    assert s["e_y_mean"] == pytest.approx(0.001)
    assert s["iae_x"] == pytest.approx(0.002) and s["iae_y"] == pytest.approx(0.001)
    assert s["tau_1_max"] == pytest.approx(3.0)
    assert s["effort_max"] == pytest.approx(3.0)


def test_saturation_times():
    m = EpisodeMetrics(0.01, ("x",), ("tau_1", "tau_2"))
    for u in ([5.0, 1.0], [-5.0, 3.0], [4.0, 3.0], [5.0, -1.0]):
        m.add(0.0, [0.0], u)
    # tau_1 at |5| three times; tau_2 at the limit 2 around an offset of 1 (3 and -1) three times
    np.testing.assert_allclose(m.saturation_times([5.0, 2.0], offset=[0.0, 1.0]), [0.03, 0.03])


def test_settling_time():
    t = np.arange(0, 1, 0.01)
    e = np.exp(-t / 0.1)
    # exp(-t/0.1) < 0.05 from t = 0.1 ln 20 = 0.2996
    assert settling_time(t, e, 0.0, 0.05) == pytest.approx(0.30, abs=0.011)
    assert settling_time(t, np.zeros_like(t), 0.0, 0.05) == 0.0
    assert np.isnan(settling_time(t, np.ones_like(t), 0.0, 0.05))
    # window end: an excursion after t_end does not count
    e2 = e.copy()
    e2[80:] = 1.0
    assert settling_time(t, e2, 0.0, 0.05, t_end=0.75) == pytest.approx(0.30, abs=0.011)


def test_arrays_are_made_once_per_sample_set_and_read_only():
    m = EpisodeMetrics(0.1, ("x",), ("u",))
    m.add(0.0, [1.0], [2.0])
    first = m.arrays()
    assert m.arrays() is first  # the same arrays until a sample changes
    assert not any(a.flags.writeable for a in first)
    m.add(0.1, [3.0], [4.0])
    t, e, u = m.arrays()
    assert t.tolist() == [0.0, 0.1] and e.tolist() == [[1.0], [3.0]] and u.tolist() == [[2.0], [4.0]]
    m.load(np.array([0.0]), np.array([[5.0]]), np.array([[6.0]]))
    assert m.arrays()[1].tolist() == [[5.0]]
    m.reset()
    assert [a.shape for a in m.arrays()] == [(0,), (0, 1), (0, 1)]


def test_extend_holds_what_the_adds_would():
    rng = np.random.default_rng(0)
    t, e, u = np.arange(5) * 0.1, rng.normal(size=(5, 2)), rng.normal(size=(5, 3))
    one, many = EpisodeMetrics(0.1, "xy", "abc"), EpisodeMetrics(0.1, "xy", "abc")
    one.add(-0.1, [9.0, 9.0], [8.0, 8.0, 8.0])
    many.add(-0.1, [9.0, 9.0], [8.0, 8.0, 8.0])
    for row in range(5):
        one.add(t[row], e[row], u[row])
    first = many.arrays()
    many.extend(t, e, u)
    assert many.arrays() is not first and many.n_samples == one.n_samples == 6
    for a, b in zip(one.arrays(), many.arrays(), strict=True):
        assert a.dtype == b.dtype and np.array_equal(a, b)
    assert one.summary() == many.summary()
