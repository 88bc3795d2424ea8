"""The planar cable robot: cable law (eqs. 6-10), drivetrain (eq. 11), workspace, env cases."""

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import fo_envs  # noqa: F401
from fo_envs.controllers.cable_statics import GRAVITY, structure_matrix
from fo_envs.core import jit
from fo_envs.envs.cdpr import model as cdpr_model
from fo_envs.envs.cdpr.env import CableFailureRecoveryEnv
from fo_envs.envs.cdpr.model import CableRobot, CdprParams, cable_force, cable_forces, cable_stiffness
from fo_envs.envs.cdpr.workspace import static_workspace

P = CdprParams()


def test_cable_never_pushes_and_is_slack_below_rest_length():
    rng = np.random.default_rng(0)
    k = rng.uniform(5e4, 2e5, 1000)
    dl = rng.uniform(-1e-3, 1e-3, 1000)
    rate = rng.uniform(-1.0, 1.0, 1000)
    f = cable_force(k, dl, rate, P.damping)
    assert np.all(f >= 0.0)
    assert np.all(f[dl <= 0] == 0.0)  # slack at or below the rest length
    pull = (dl > 0) & (k * dl + P.damping * rate > 0)
    np.testing.assert_allclose(f[pull], k[pull] * dl[pull] + P.damping * rate[pull])
    # a negative damping force larger than the spring force gives zero, not a push
    assert cable_force(1e5, 1e-4, -1.0, P.damping) == 0.0
    assert cable_force(1e5, 1e-4, -0.1, P.damping) == pytest.approx(1e5 * 1e-4 - 7.8)


def test_stiffness_from_total_length():
    # eq. 8: at the breaking force the cable is stretched by 5.8 % of its length
    for length in (0.3, 0.63, 1.5):
        k = cable_stiffness(P, length)
        assert k == pytest.approx(P.f_break / (0.058 * length))
        assert P.f_break / k == pytest.approx(0.058 * length)
    assert cable_stiffness(P, 0.5) == pytest.approx(2 * cable_stiffness(P, 1.0))


def _scalar_law(rob, r, rd, th, thd):
    """``cable_forces`` on plain floats (the Python path): (forces, generalized forces)."""
    f, gen = [0.0] * 4, [0.0] * 6
    q, v = [*map(float, r), *map(float, th)], [*map(float, rd), *map(float, thd)]
    cable_forces(q, v, rob._cables, rob._r_d, rob._damping, rob._kc, rob._may_push, f, gen)
    return f, gen


def test_scalar_hot_path_equals_vectorized_law():
    rob = CableRobot()
    rng = np.random.default_rng(1)
    for _ in range(200):
        r = rng.uniform([-0.45, 0.05], [0.45, 0.95])
        rd = rng.uniform(-2, 2, 2)
        th = rng.uniform(-20, 20, 4)
        thd = rng.uniform(-50, 50, 4)
        f_vec, v, _ = rob.cable_state(r, rd, th, thd)
        f_sc, gen = _scalar_law(rob, r, rd, th, thd)
        np.testing.assert_allclose(f_sc, f_vec, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(gen[:2], v @ f_vec, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(gen[2:], f_vec * P.r_drum, rtol=1e-12, atol=1e-12)


def test_static_state_inverts_the_cable_law_and_broken_cable_is_zero():
    rob = CableRobot()
    r = np.array([0.1, 0.4])
    f = np.array([30.0, 60.0, 90.0, 120.0])
    th = rob.static_state(r, f)
    np.testing.assert_allclose(rob.cable_state(r, np.zeros(2), th, np.zeros(4))[0], f, rtol=1e-10)
    rob.break_cable(0)
    f_after = rob.cable_state(r, np.zeros(2), th, np.zeros(4))[0]
    assert f_after[0] == 0.0 and np.allclose(f_after[1:], f[1:])
    with pytest.raises(ValueError, match="cable index"):
        rob.break_cable(4)


def test_damper_may_push_option_is_the_only_difference():
    push = CableRobot(CdprParams(damper_may_push=True))
    ref = CableRobot()
    r, th = np.array([0.0, 0.5]), ref.static_state(np.array([0.0, 0.5]), np.full(4, 20.0))
    for rig in (push, ref):
        rig.set_start(ref.start)
    thd = np.array([0.0, 0.0, 0.0, 30.0])  # drum 4 unwinds fast: its damper wants to push
    f_ref = ref.cable_state(r, np.zeros(2), th, thd)[0]
    f_push = push.cable_state(r, np.zeros(2), th, thd)[0]
    assert f_ref[3] == 0.0 and f_push[3] < 0.0
    np.testing.assert_allclose(f_ref[:3], f_push[:3])
    f_sc = _scalar_law(push, r, (0.0, 0.0), th, thd)[0]
    np.testing.assert_allclose(f_sc, f_push, rtol=1e-12)


needs_jit = pytest.mark.skipif(not jit.ENABLED, reason=f"the compiled path is off: {jit.REASON}")


@needs_jit
@pytest.mark.parametrize("params", [CdprParams(), CdprParams(damper_may_push=True)],
                         ids=["paper", "pushing damper"])
def test_compiled_law_is_the_python_law_bit_for_bit(params):
    rob = CableRobot(params)
    rob.break_cable(2)
    rng = np.random.default_rng(4)
    for _ in range(300):
        q = np.concatenate([rng.uniform([-0.45, 0.05], [0.45, 0.95]), rng.uniform(-20, 20, 4)])
        v = np.concatenate([rng.uniform(-2, 2, 2), rng.uniform(-50, 50, 4)])
        f, gen = np.zeros(4), np.zeros(6)
        cdpr_model._cable_forces(q, v, rob.law_rows, *rob.law_consts, rob._may_push, f, gen)
        f_py, gen_py = _scalar_law(rob, q[:2], v[:2], q[2:], v[2:])
        np.testing.assert_array_equal(f, f_py)
        np.testing.assert_array_equal(gen, gen_py)


def _robot_state(rob, out):
    d = rob.data
    return [d.qpos.copy(), d.qvel.copy(), d.act.copy(), d.ctrl.copy(), d.qfrc_applied.copy(), d.time,
            rob.forces.copy(), [w.number for w in d.warning], *out]


@needs_jit
@pytest.mark.parametrize("case", ["hold, then a break", "crash", "pushing damper", "bad state"])
def test_compiled_advance_is_the_python_advance_bit_for_bit(case, monkeypatch):
    """``CableRobot.advance`` in ``_advance_kernel`` and in plain Python: the same state, forces, peaks,
    slack counts, crash flag and MuJoCo warnings after every control step."""
    params = CdprParams(damper_may_push=case == "pushing damper")
    robots = [CableRobot(params), CableRobot(params)]
    rng = np.random.default_rng(7)
    torques = rng.uniform(0.1, 1.5, (120, 4))
    if case == "crash":  # the bottom cables wind in hard, the top ones not at all: into the ground
        torques = np.tile([0.0, 0.0, 2.2, 2.2], (120, 1))
    for rob in robots:
        rob.set_state((0.0, 0.3) if case == "crash" else rob.start, torque=torques[0])
    crashed = []
    for k, tq in enumerate(torques):
        states = []
        for compiled, rob in zip((True, False), robots, strict=True):
            if case == "hold, then a break" and k == 40:
                rob.break_cable(1)
            if case == "bad state" and k == 60:
                rob.data.qvel[2] = 1e12  # MuJoCo warns and resets the data
            monkeypatch.setattr(jit, "ENABLED", compiled)
            states.append(_robot_state(rob, rob.advance(tq, 8)))
        for a, b in zip(*states, strict=True):
            np.testing.assert_array_equal(a, b)
        crashed.append(states[0][-1])
    if case == "crash":
        assert any(crashed) and not crashed[0]
    if case == "bad state":
        assert robots[0].data.warning[mujoco.mjtWarning.mjWARN_BADQVEL].number == 1


def test_drive_pt1_and_dead_time():
    # a free drum (cable slack): the motor torque is the PT1 of the command, T_t = 3 steps late
    rob = CableRobot()
    rob.set_state(rob.start, theta=np.full(4, 50.0))  # cables far slack
    tau = 0.5
    n_dead = rob.n_dead
    assert n_dead == 3  # 1.875e-4 s at 16 kHz
    rob.advance(np.full(4, tau), n_dead)
    np.testing.assert_allclose(rob.motor_torque(), 0.0, atol=1e-15)
    rob.advance(np.full(4, tau), 5)
    dt = rob.sim.physics_dt
    np.testing.assert_allclose(rob.motor_torque(), tau * (1 - np.exp(-5 * dt / P.t_pt1)), rtol=1e-9)
    # long run: the drum winds in at the viscous limit tau / mu_c (minus Coulomb friction)
    for _ in range(400):
        rob.advance(np.full(4, tau), 8)
    np.testing.assert_allclose(rob.drum_velocities(), -(tau - P.mu_coulomb) / P.mu_viscous, rtol=2e-3)


def test_hold_pose_is_a_force_balance():
    env = CableFailureRecoveryEnv(break_time=3.9, duration=0.25)
    env.reset(seed=0)
    rob = env.robot
    f = rob.forces
    at = structure_matrix(P.anchor_matrix, rob.position())
    np.testing.assert_allclose(at @ f + P.mass * GRAVITY, 0.0, atol=1e-6)
    assert np.all((f >= P.f_min) & (f <= P.f_max))
    for _ in range(500):
        env.step(np.zeros(4))
    assert np.linalg.norm(rob.position() - env.nominal_start) < 1e-3  # held within the cable stretch
    assert np.linalg.norm(rob.velocity()) < 1e-3


def test_workspace_is_about_halved_after_failure():
    pre = static_workspace(P)
    post = static_workspace(P, broken=(0,))
    ratio = post.area_fraction / pre.area_fraction
    assert 0.4 < ratio < 0.6  # the paper: "approximately halved" (Section 5.1); ours 0.51
    assert pre.contains((-0.35, 0.65)) and not post.contains((-0.35, 0.65))  # Section 5.2
    # the closed form is conservative: each of its poses passes the exact (LP) test. (Losing a
    # cable can *add* poses with f_min > 0 -- its minimum pull is gone -- so no subset test.)
    for broken in ((), (0,)):
        exact = static_workspace(P, broken=broken, n=21, method="exact")
        assert np.all(static_workspace(P, broken=broken, n=21).inside <= exact.inside)
    with pytest.raises(ValueError, match="method"):
        static_workspace(P, method="guess")


def test_paper_case_apd_crashes_nmpc_does_not():
    apd = gym.make("fo_envs/CableFailureRecovery-v0", controller="apd").unwrapped
    m_apd = apd.classical_episode(seed=0)
    assert m_apd["crash"] == 1.0
    assert 1.5 < m_apd["apd_fault_time"] < 3.0  # the paper: the distribution fails at about 2.25 s
    nmpc = gym.make("fo_envs/CableFailureRecovery-v0").unwrapped
    m = nmpc.classical_episode(seed=0)
    assert m["crash"] == 0.0 and not m["diverged"]
    assert 1.0 < m["time_to_stop"] < 3.0  # the paper: stopped after about 2 s
    assert m["final_in_sew"] == 1.0
    assert m["f_peak_over_fmax"] > 0  # measured impulses exceed f_max (paper: by 20 N and 50 N)
    # the cost: no crash, but the slack cables and the impulses of Section 5.4; the APD crashes once
    terms = m["cost_terms"]
    assert terms["crash"] == 0 and terms["slack"] > 0 and terms["force_limit"] > 0
    assert m["violated"] and m["cost"] == sum(m["cost_terms"].values())
    assert m_apd["cost_terms"]["crash"] == 1.0
    for key in ("f_peak_1", "slack_time_4", "vx_max", "vy_min", "path_length", "solve_time_mean_us"):
        assert np.isfinite(m[key])


def test_randomized_breaks_follow_the_seed():
    kw = dict(break_time_range=(0.1, 0.3), broken_cable="random", start_range=0.02, duration=0.5)

    def first(seed):
        env = CableFailureRecoveryEnv(**kw)
        env.reset(seed=seed)
        return env.t_break, env.cable, env.robot.position()

    a, b, c = first(5), first(5), first(6)
    # a new start after an episode with a broken cable: the equilibrium uses all four cables
    env = CableFailureRecoveryEnv(start_range=0.03, break_time=0.01, duration=0.05)
    for seed in (1, 2):
        env.reset(seed=seed)
        for _ in range(100):
            env.step(np.zeros(4))
        assert env.robot.broken[0]
    assert a[0] == b[0] and a[1] == b[1] and np.array_equal(a[2], b[2])
    assert (a[0], a[1]) != (c[0], c[1]) or not np.array_equal(a[2], c[2])


@pytest.mark.parametrize("kwargs, match", [
    (dict(broken_cable=5), "broken_cable"),
    (dict(break_time_range=(0.3, 0.1)), "break_time_range"),
    (dict(start=(0.7, 0.5)), "inside the frame"),
    (dict(duration=-1.0), "duration"),
    (dict(apd_structure_at="somewhere"), "structure_at"),
    (dict(nmpc_horizon=0), "horizon"),
])
def test_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        CableFailureRecoveryEnv(**kwargs)


def test_start_outside_workspace_is_refused():
    env = CableFailureRecoveryEnv(start=(-0.49, 0.5))
    with pytest.raises(ValueError, match="pre-failure workspace"):
        env.reset(seed=0)


def test_quick_reproduction_schema(tmp_path):
    from fo_envs.envs.cdpr import reproduce

    res = reproduce.run(as_json=True, out_dir=tmp_path, quick=True)
    assert res["scenario"] == "cdpr"
    rows = {(r["case"], r["quantity"]): r for r in res["rows"]}
    for r in res["rows"]:
        assert {"quantity", "paper", "ours", "diff_pct", "unit"} <= set(r)
    assert rows[("apd", "crash")]["ours"] == 1.0 and rows[("nmpc", "crash")]["ours"] == 0.0
    t = res["timing"]
    assert set(t) == {"daqp", "slsqp", "slsqp10"}
    assert t["slsqp"]["cost_above_daqp_max"] > -1e-9  # SLSQP never beats the exact optimum
    assert t["daqp"]["n"] == 600
    for solver, name in (("daqp", "DAQP"), ("slsqp", "SLSQP")):  # the bounds read the CPU time
        assert rows[("timing", f"NMPC cycle max, CPU ({name})")]["ours"] == t[solver]["cpu_max_us"] * 1e-3
        assert rows[("timing", f"NMPC cycle max, wall ({name})")]["ours"] == t[solver]["max_us"] * 1e-3
    falling = rows[("apd", "drum speed max while falling (before the first catch)")]
    assert 0 < falling["ours"] <= rows[("apd", "drum speed max")]["ours"]


# ---- the benchmark task, the options and the cost (issue 13) ---------------------------------------
SHORT = dict(duration=0.3, break_time=0.1)


def _rollout(env, seed, actions):
    obs, info = env.reset(seed=seed)
    out, costs = [obs], []
    for a in actions:
        obs, _, term, trunc, step_info = env.step(a)
        out.append(obs)
        costs.append(step_info["cost_terms"])
        if term or trunc:
            break
    return info, np.array(out), costs


def test_paper_task_keyword_and_zero_delay_give_the_default_episode():
    acts = [np.full(4, 0.3 * np.sin(k)) for k in range(300)]
    _, ref, _ = _rollout(CableFailureRecoveryEnv(**SHORT), 0, acts)
    info, same, _ = _rollout(CableFailureRecoveryEnv(task="paper", action_delay=0, **SHORT), 0, acts)
    np.testing.assert_array_equal(ref, same)
    assert info["conditions"] == {}
    _, delayed, _ = _rollout(CableFailureRecoveryEnv(action_delay=1, **SHORT), 0, acts)
    assert not np.array_equal(ref, delayed)


def test_benchmark_conditions_in_range_and_by_seed():
    env = CableFailureRecoveryEnv(task="benchmark", duration=0.6)
    draws = [env._scenario_sample_task(np.random.default_rng(s)) for s in range(200)]
    from fo_envs.envs.cdpr import env as cdpr_env

    (x_lo, x_hi), (y_lo, y_hi) = cdpr_env.BENCHMARK_START_BOX
    for c in draws:
        assert x_lo <= c["start_x"] <= x_hi and y_lo <= c["start_y"] <= y_hi
        assert env.workspace_pre.contains((c["start_x"], c["start_y"]))
        assert c["broken_cable"] in (1, 2, 3, 4)
        assert cdpr_env.BENCHMARK_BREAK_TIME[0] <= c["break_time"] <= cdpr_env.BENCHMARK_BREAK_TIME[1]
        assert cdpr_env.BENCHMARK_MASS[0] <= c["platform_mass"] <= cdpr_env.BENCHMARK_MASS[1]
    assert {c["broken_cable"] for c in draws} == {1, 2, 3, 4}
    acts = [np.zeros(4)] * 60
    a, obs_a, _ = _rollout(env, 300_000_000, acts)
    b, obs_b, _ = _rollout(env, 300_000_000, acts)
    c, _, _ = _rollout(env, 300_000_001, acts)
    assert a["conditions"] == b["conditions"] != c["conditions"]
    np.testing.assert_array_equal(obs_a, obs_b)
    # the drawn mass is the plant's, and it is set again on every reset
    assert env.mj_model.body_mass[env._platform_body] == c["conditions"]["platform_mass"]
    rob = env.robot
    env.reset(seed=300_000_000)
    mass = a["conditions"]["platform_mass"]
    assert env.mj_model.body_mass[env._platform_body] == mass
    at = structure_matrix(P.anchor_matrix, rob.position())
    np.testing.assert_allclose(at @ rob.forces + mass * GRAVITY, 0.0, atol=1e-6)  # held at rest
    assert CableFailureRecoveryEnv().mj_model.body_mass[env._platform_body] == P.mass


def test_benchmark_observation_hides_which_cable_breaks_and_when():
    """Two episodes that differ only in the cable that will break and when observe the same until
    the first break; the shape is the paper's."""
    cond = {"start_x": 0.1, "start_y": 0.6, "platform_mass": 1.2}
    envs = []
    for cable, t_break in ((2, 0.02), (4, 0.04)):
        env = CableFailureRecoveryEnv(task="benchmark", duration=0.05)
        env._scenario_sample_task = lambda rng, c={**cond, "broken_cable": cable, "break_time": t_break}: c
        envs.append(env)
    runs = [_rollout(env, 0, [np.zeros(4)] * 100)[1] for env in envs]
    assert runs[0].shape[1] == 24
    k = int(round(0.02 / 5e-4))
    np.testing.assert_array_equal(runs[0][:k], runs[1][:k])
    assert not np.array_equal(runs[0][k + 1], runs[1][k + 1])  # the break is then observed


def test_cost_terms_fire_on_their_violations():
    # the APD's hold before the break: no constraint violated
    _, _, costs = _rollout(CableFailureRecoveryEnv(duration=0.1, break_time=0.5), 0, [np.zeros(4)] * 200)
    assert set(costs[0]) == {"crash", "slack", "force_limit"}
    assert all(sum(c.values()) == 0 for c in costs)
    # no drive torque: the cables go slack; full torque: the forces pass f_max
    direct = CableFailureRecoveryEnv(action_mode="direct", duration=0.05, break_time=0.5)
    assert any(c["slack"] for c in _rollout(direct, 0, [np.zeros(4)] * 100)[2])
    assert any(c["force_limit"] for c in _rollout(direct, 0, [np.ones(4)] * 100)[2])
    # the platform on the ground: a crash
    env = CableFailureRecoveryEnv(duration=0.05)
    env.reset(seed=0)
    env.robot.set_state(np.array([0.0, 0.01]))
    _, _, term, _, info = env.step(np.zeros(4))
    assert term and info["cost_terms"]["crash"] == 1.0 and info["metrics"]["violated"]


def test_sensor_noise_changes_the_measurement_only_when_on():
    quiet = _rollout(CableFailureRecoveryEnv(**SHORT), 0, [np.zeros(4)] * 30)[1]
    noisy = CableFailureRecoveryEnv(sensor_noise_std=1e-4, **SHORT)
    a = _rollout(noisy, 0, [np.zeros(4)] * 30)[1]
    b = _rollout(noisy, 0, [np.zeros(4)] * 30)[1]
    np.testing.assert_array_equal(a, b)  # drawn from the env's seeded generator
    assert not np.array_equal(a, quiet)
    assert np.abs(a[:, :2] - quiet[:, :2]).max() < 0.01  # 0.1 mm of noise on the pose (/ 0.5 m)
    with pytest.raises(ValueError, match="sensor_noise_std"):
        CableFailureRecoveryEnv(sensor_noise_std=-1.0)


def test_check_env_on_the_benchmark_task():
    from gymnasium.utils.env_checker import check_env

    check_env(CableFailureRecoveryEnv(task="benchmark", duration=0.6), skip_render_check=True)


@pytest.mark.slow
def test_nmpc_never_crashes_or_diverges_on_the_test_seeds():
    from fo_envs.core.seeds import test_seeds

    env = CableFailureRecoveryEnv(task="benchmark")
    for seed in test_seeds(20):
        m = env.classical_episode(seed)
        assert not m["diverged"] and m["crash"] == 0.0, (seed, env.task_conditions)
