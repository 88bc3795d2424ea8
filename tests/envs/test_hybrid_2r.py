"""The 2R hybrid position/force scenario: physics layer by layer, then the env."""

import mujoco
import numpy as np
import pytest

from fo_envs.envs.hybrid_2r.env import HybridForce2REnv, step_response_metrics
from fo_envs.envs.hybrid_2r.model import (
    Arm2RParams,
    Hybrid2RArm,
    coriolis,
    gravity,
    inertia_matrix,
    jacobian,
)


def _full_mass(arm):
    m = np.zeros((arm.model.nv, arm.model.nv))
    mujoco.mj_fullM(arm.model, arm.data, m)
    return m


@pytest.mark.parametrize("joint_model", ["ideal", "flexible"])
def test_dynamics_match_eqs_2a_to_2d(joint_model):
    arm = Hybrid2RArm(joint_model)
    p = arm.params
    rng = np.random.default_rng(0)
    i = arm._v
    for _ in range(5):
        q, qd = rng.uniform(-2, 2, 2), rng.uniform(-2, 2, 2)
        arm.set_state(q, qd, x_c=-1.0)  # surface pushed away: no contact
        assert arm.data.ncon == 0
        h = inertia_matrix(p, q, with_drives=joint_model == "ideal")
        # the link points carry 1e-6 kg m^2 of rotational inertia (MuJoCo needs some)
        np.testing.assert_allclose(_full_mass(arm)[np.ix_(i, i)], h, atol=1e-5)
        # (the motors' 1e-6 kg bodies add up to 1e-5 N m of gravity)
        np.testing.assert_allclose(arm.data.qfrc_bias[i], coriolis(p, q, qd) + gravity(p, q), atol=1e-4)
        jp = np.zeros((3, arm.model.nv))
        mujoco.mj_jacSite(arm.model, arm.data, jp, None, arm._site)
        np.testing.assert_allclose(jp[:2][:, i], jacobian(p, q), atol=1e-12)  # eq. 2d transposed
        np.testing.assert_allclose(arm.tip_position(), arm.forward_kinematics(q), atol=1e-12)
    if joint_model == "flexible":  # the motor side carries J_im + J_ig
        m = _full_mass(arm)
        np.testing.assert_allclose(np.diag(m)[arm._vm], p.j_motor_side, rtol=1e-6)


def _impact(v0):
    """Motor 1 hits the link across the clearance (no gravity); velocities before, after."""
    arm = Hybrid2RArm("backlash", arm=Arm2RParams(g=0.0))
    h = arm.joints.backlash
    arm.set_state(arm.q_op, motor_offset=(h / 2 - 1e-8, 0.0), x_c=-1.0)
    arm.data.qvel[arm._vm[0]] = v0
    mujoco.mj_forward(arm.model, arm.data)
    m0, v_before = _full_mass(arm), arm.data.qvel.copy()
    started = False
    for _ in range(1000):
        mujoco.mj_step(arm.model, arm.data)
        started |= arm.data.nefc > 0
        if started and arm.data.nefc == 0:
            break
    return arm, m0, v_before, _full_mass(arm), arm.data.qvel.copy()


@pytest.mark.parametrize("v0", [0.005, 0.05, 0.15])
def test_momentum_through_a_backlash_impact(v0):
    arm, m0, vb, m1, va = _impact(v0)
    im, il = arm._vm[0], arm._v[0]
    p0, p1 = m0 @ vb, m1 @ va
    # the impulse acts on the motor-link pair only: their momenta sum is conserved
    assert p1[im] + p1[il] == pytest.approx(p0[im] + p0[il], rel=1e-7)
    # Newton's law: relative velocity reversed and scaled by epsilon = 0.8
    eps = -(va[im] - va[il]) / (vb[im] - vb[il])
    assert eps == pytest.approx(0.8, abs=0.02)
    # eq. 7 with J_ii the link's effective inertia seen by the impulse
    j_m = arm.params.j_motor_side[0]
    d = np.zeros(arm.model.nv)
    d[im], d[il] = 1.0, -1.0
    j_l = 1.0 / (d @ np.linalg.solve(m0, d) - 1.0 / j_m)
    e = 0.8
    qm_after = (vb[il] * j_l * (1 + e) + vb[im] * (j_m - e * j_l)) / (j_l + j_m)  # eq. 7b
    assert va[im] == pytest.approx(qm_after, abs=0.02 * v0)


def test_equilibrium_before_the_pulse():
    for jm in ("ideal", "backlash", "flexible"):
        env = HybridForce2REnv(joint_model=jm, controller="pdpi", duration=0.09, pulse_start=0.08)
        env.reset(seed=0)
        for _ in range(79):
            _, _, _, _, info = env.step(np.zeros(2))
        assert info["contact_force"] == pytest.approx(1.0, rel=1e-2)
        assert abs(env.arm.tip_position() - np.array([1.0, 1.0])).max() < 1e-4


def _response(joint_model, t_probe=0.3):
    env = HybridForce2REnv(joint_model=joint_model, controller="pdpi", duration=t_probe,
                           pulse_start=0.0)
    env.reset(seed=0)
    while True:
        _, _, term, trunc, _ = env.step(np.zeros(2))
        if term or trunc:
            break
    return env.arm.constrained_position(env.arm.joint_angles())[1] - env.xc_op[1]


def test_flexible_joints_respond_slower_than_ideal():
    ideal, flexible = _response("ideal"), _response("flexible")
    assert ideal > 0.09  # within 10 % of the 0.1 m pulse after 0.3 s
    assert flexible < 0.5 * ideal


def test_step_response_metrics():
    t = np.arange(0, 2, 1e-3)
    r = np.where(t < 0.5, 0.0, 1.0 - np.exp(-(t - 0.5) / 0.1) * np.cos(20 * (t - 0.5)))
    m = step_response_metrics(t, r, 0.5, 1.9, 1.0)
    assert m["e_ss"] < 1e-5
    assert m["t_peak"] == pytest.approx((np.pi - np.arctan(0.5)) / 20, abs=2e-3)
    assert 10 < m["po_pct"] < 25
    assert 0.3 < m["settling_time"] < 0.5


def test_direct_mode_reproduces_the_controller():
    kw = dict(controller="pdpi", pulse="force", duration=0.3)
    a, b = HybridForce2REnv(**kw), HybridForce2REnv(action_mode="direct", **kw)
    oa, _ = a.reset(seed=0)
    ob, _ = b.reset(seed=0)
    for _ in range(300):
        np.testing.assert_allclose(oa, ob, atol=1e-4)
        oa, *_ = a.step(np.zeros(2))
        ob, *_ = b.step(b.classical_command / b.command_scale)


@pytest.mark.parametrize("kwargs, match", [
    (dict(joint_model="gearless"), "valid: 'ideal', 'backlash', 'flexible'"),
    (dict(pulse="ramp"), "valid: 'position', 'force'"),
    (dict(surface_stiffness=-1.0), "stiffness"),
    (dict(surface_mass=float("nan")), "mass"),
    (dict(backlash=0.0), "backlash"),
    (dict(restitution=1.5), "restitution"),
    (dict(pulse_length=0.0), "pulse_length"),
])
def test_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        HybridForce2REnv(**kwargs)


def test_nan_action_rejected():
    env = HybridForce2REnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.0]))


def test_reproduce_schema_and_directions():
    from fo_envs.envs.hybrid_2r.reproduce import run

    res = run(as_json=True, quick=True)
    assert res["scenario"] == "hybrid"
    assert len(res["rows"]) == 48
    for r in res["rows"]:
        assert {"case", "quantity", "unit", "paper", "ours", "diff_pct"} <= set(r)
        assert not r["diverged"]
    ours = {(r["case"], r["quantity"]): r["ours"] for r in res["rows"]}
    # the paper's claim that holds in our model: with flexible joints FO leaves a smaller
    # position error than PD/PI at the end of the pulse
    assert ours[("flexible FO", "position e_ss")] < ours[("flexible PID", "position e_ss")]


def test_sine_response_tracks_at_low_frequency():
    from fo_envs.envs.hybrid_2r.reproduce import sine_response

    y, f = sine_response("ideal", "pdpi", "position", 10.0)
    assert abs(y) == pytest.approx(1.0, abs=0.15)  # |Y_c / Y_cd| ~ 1 well inside the bandwidth
    y, f = sine_response("ideal", "pdpi", "force", 10.0)
    assert abs(f) == pytest.approx(1.0, abs=0.1)
