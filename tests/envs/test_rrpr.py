"""RRPR SCARA (Bruzzone & Bozzini, Table II): model vs MuJoCo, the ISO path, the env."""

import mujoco
import numpy as np
import pytest

from fo_envs.envs.rrpr.env import ScaraIsoPathEnv
from fo_envs.envs.rrpr.model import RrprScara
from fo_envs.envs.rrpr.path import TABLE_II_POINTS, IsoPath, derived_points, largest_cube_side


@pytest.fixture(scope="module")
def arm():
    return RrprScara()


def _random_q(rng):
    return rng.uniform([-2.0, -2.5, 0.0, -3.0], [2.0, 2.5, 0.8, 3.0])


def test_kinematics_jacobian_inertia_match_mujoco(arm):
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = _random_q(rng)
        arm.set_joint_state(q)
        fk, mj = arm.forward_kinematics(q), arm.end_effector()
        np.testing.assert_allclose(fk[:3], mj[:3], atol=1e-12)
        assert abs((fk[3] - mj[3] + np.pi) % (2 * np.pi) - np.pi) < 1e-12
        np.testing.assert_allclose(arm.jacobian(q), arm.mujoco_jacobian(), atol=1e-12)
        np.testing.assert_allclose(arm.inertia_matrix(q), arm.mujoco_inertia_matrix(), atol=1e-12)
        qi = arm.inverse_kinematics(fk, elbow=np.sign(q[1]))
        np.testing.assert_allclose(arm.forward_kinematics(qi), fk, atol=1e-12)
        assert arm.jacobian_determinant(q) == pytest.approx(np.linalg.det(arm.jacobian(q)), abs=1e-12)


def test_equivalent_inertias_are_section_4s(arm):
    p = arm.params
    j = p.equivalent_inertias()
    np.testing.assert_allclose(j, [12.587, 2.12, 5.0, 0.005], rtol=1e-12)
    np.testing.assert_allclose(j, np.diag(arm.inertia_matrix([0.0, 0.0, 0.3, 0.0])), rtol=1e-12)


def test_gravity_compensation_is_mujoco_statics(arm):
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = _random_q(rng)
        q[2] = rng.uniform(0.1, 0.7)  # away from the stroke's ends
        arm.set_joint_state(q)
        np.testing.assert_allclose(arm.mujoco_bias(), arm.gravity(q), atol=1e-12)  # at rest: G only
    # held with tau = G for 1 s the arm does not move; with tau = 0 the quill falls
    arm.set_joint_state([0.3, 1.0, 0.4, 0.0])
    arm.data.ctrl[:] = arm.gravity()
    mujoco.mj_step(arm.model, arm.data, nstep=1000)
    np.testing.assert_allclose(arm.joint_positions(), [0.3, 1.0, 0.4, 0.0], atol=1e-9)
    arm.data.ctrl[:] = 0.0
    mujoco.mj_step(arm.model, arm.data, nstep=100)  # 0.1 s
    assert arm.joint_positions()[2] == pytest.approx(0.4 + 0.5 * 9.81 * 0.1**2, rel=1e-3)


def test_inverse_kinematics_rejects_unreachable(arm):
    with pytest.raises(ValueError, match="out of reach"):
        arm.inverse_kinematics([1.2, 0.0, 0.5, 0.0])
    with pytest.raises(ValueError, match="stroke"):
        arm.inverse_kinematics([0.6, 0.0, 0.95, 0.0])


def test_iso_path_geometry():
    a = largest_cube_side(0.5, 0.5)
    assert np.hypot(0.25 + a, a / 2) == pytest.approx(1.0)
    pts = derived_points(0.5, 0.5, z_centre=0.476)
    for k, v in TABLE_II_POINTS.items():
        np.testing.assert_allclose(pts[k], v, atol=1.5e-3)  # Table II to its printed digits
    p = IsoPath(0.25)
    ab, bc = p.lengths[:2]
    assert ab / bc == pytest.approx(np.sqrt(2), rel=2e-3)  # a rectangle, not a square
    np.testing.assert_allclose(p.vertices[0], p.vertices[-1])
    assert p.t_move == pytest.approx(p.length / 0.25)
    # the listed order A'C'B'D' runs both diagonals: they cross at the centre
    lst = IsoPath(0.25, order="listed")
    mid = lambda i: 0.5 * (lst.vertices[i] + lst.vertices[i + 1])  # noqa: E731
    np.testing.assert_allclose(mid(0), mid(2), atol=1e-12)
    pos, vel = p(1.0)
    assert np.linalg.norm(vel) == pytest.approx(0.25)
    np.testing.assert_allclose(pos, p.vertices[0] + vel * 1.0)


def test_default_episode_metrics():
    env = ScaraIsoPathEnv()
    m = env.classical_episode()
    assert not m["diverged"]
    for key in ("e_norm_max", "e_norm_rms", "ice", "tau_1_max", "tau_3_sat_time", "saturation_time",
                "settling_time"):
        assert np.isfinite(m[key])
    assert 0 < m["e_norm_rms"] <= m["e_norm_max"] < 0.05
    assert m["tau_3_max"] <= env.actuator_limit[2] + 1e-9
    assert m["tau_4_max"] <= env.tau_max[3] + 1e-9


@pytest.mark.parametrize("kwargs, match", [
    (dict(scheme="cartesian"), "scheme"),
    (dict(controller="pid"), "controller"),
    (dict(gain_set="g"), "gain_set"),
    (dict(controller="pd", gain_set="f"), "PD is gain set 'a'"),
    (dict(controller="pdd", gain_set="a"), "gain set 'a' is the PD"),
    (dict(kp=500.0), "transpose-Jacobian"),
    (dict(scheme="transpose_jacobian", controller="pd", khd=10.0), "Khd = 0"),
    (dict(scheme="transpose_jacobian", kp=-1.0), "kp must be"),
    (dict(speed=0.0), "speed"),
    (dict(path_order="zigzag"), "path_order"),
    (dict(elbow=0.5), "elbow"),
    (dict(xi=-1.0), "xi overrides"),
    (dict(scheme="transpose_jacobian", xi=0.9), "xi overrides"),
    (dict(max_tracking_error=0.0), "max_tracking_error"),
])
def test_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ScaraIsoPathEnv(**kwargs)


def test_zero_residual_equals_controller_as_direct_policy():
    res = ScaraIsoPathEnv(scheme="joint")
    dire = ScaraIsoPathEnv(scheme="joint", action_mode="direct")
    o1, _ = res.reset(seed=0)
    o2, _ = dire.reset(seed=0)
    for _ in range(300):
        a = dire.classical_command / dire.command_scale
        o1, *_ = res.step(np.zeros(4))
        o2, *_ = dire.step(a)
    np.testing.assert_allclose(o1, o2, atol=1e-5)


def test_reproduce_table_iii_and_schema():
    """Table III's xi by the no-overshoot criterion at wn T = 0.1, sigma = 0.5: within 3 %."""
    from fo_envs.envs.rrpr.reproduce import table_iii

    rows = table_iii()
    assert [r["case"][9] for r in rows] == list("abcdef")
    for r in rows:
        assert set(r) >= {"case", "quantity", "unit", "paper", "ours", "diff_pct"}
        assert abs(r["diff_pct"]) < 3.0, r


def test_reproduce_quick_run(tmp_path):
    from fo_envs.reproduce import run

    res = run("rrpr", as_json=False, out_dir=tmp_path, quick=True)
    assert res["scenario"] == "rrpr"
    claims = [r for r in res["rows"] if "holds" in r]
    assert len(claims) == 2 and all(r["holds"] for r in claims)  # Figures 8-9 at both speeds
    jvi = [r for r in res["rows"] if r["case"].startswith("joint")]
    assert jvi and all(abs(r["diff_pct"]) < 1.0 for r in jvi)
    assert (tmp_path / "rrpr_tracking_error.png").exists()
