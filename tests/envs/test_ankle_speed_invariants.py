"""CableAnkleRehab-v0's faster step (issue 16) computes the same numbers: the caches return what a fresh
computation gives, the scalar forms equal the array forms they replace bit for bit, and the public
accessors still hand out copies. (The episodes themselves are held by test_ankle_contract.py's hashes;
speed is measured by ``fo-envs bench``, never here.)"""

import copy

import numpy as np
import pytest

from fo_envs.envs.ankle import model as M
from fo_envs.envs.ankle.env import CableAnkleRehabEnv, FlexionExercise, _Memo

SHORT = FlexionExercise(amplitude_deg=-30.0, t_move=0.6, t_hold=0.2)


def _episode(env, seed, actions=None, steps=None):
    """Observations, rewards, infos' tensions, the metrics and samples of an episode (its first
    ``steps``, or all of it)."""
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = [obs]
    while True:
        obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, 4) if actions == "random" else np.zeros(4))
        out += [obs, np.float64(r), info["tensions"]]
        if term or trunc or len(out) > 3 * (steps or np.inf):
            return out, env._scenario_metrics(), env.samples()


def _same(a, b):
    (o1, m1, s1), (o2, m2, s2) = a, b
    assert len(o1) == len(o2) and all(np.array_equal(x, y) for x, y in zip(o1, o2, strict=True))
    assert m1.keys() == m2.keys() and all(m1[k] == m2[k] or (m1[k] != m1[k] and m2[k] != m2[k]) for k in m1)
    assert all(np.array_equal(s1[k], s2[k]) for k in s1)


@pytest.mark.parametrize("mode", ["passive", "resistive", "cooperative"])
def test_episodes_after_others_equal_a_fresh_envs(mode):
    """The caches are kept over episodes (the paper task plans the same poses again): an episode run
    after others is the one a fresh env runs."""
    env = CableAnkleRehabEnv(mode=mode, exercise=SHORT)
    first = _episode(env, 0)
    _episode(env, 1, "random")
    _same(_episode(env, 0), first)
    _same(_episode(CableAnkleRehabEnv(mode=mode, exercise=SHORT), 0), first)


def test_benchmark_episodes_in_any_order_equal_fresh_ones():
    """Each benchmark episode has its own exercise: the reference cache is emptied for it."""
    kw = dict(task="benchmark", mode="resistive", exercise=FlexionExercise(t_hold=0.2))
    env = CableAnkleRehabEnv(**kw)
    a3, a4 = _episode(env, 3, steps=150), _episode(env, 4, steps=150)
    _same(_episode(env, 3, steps=150), a3)
    for seed, after_others in ((3, a3), (4, a4)):
        _same(_episode(CableAnkleRehabEnv(**kw), seed, steps=150), after_others)


def test_cached_plans_are_the_fresh_computation():
    env = CableAnkleRehabEnv(exercise=SHORT)
    env.reset(seed=0)
    for _ in range(30):
        env.step(np.zeros(4))
    assert len(env._plan_memo) > 0 and len(env._pose_memo) > 0
    for (qb, mb, floor), plan in list(env._plan_memo.items())[:10]:
        q, m = np.frombuffer(qb), np.frombuffer(mb)
        f, m_ext = env.ankle.external_wrench(q, m)
        fresh = env.geometry.statics(M.rotation(*q), f, m_ext, floor)
        assert plan.keys() == fresh.keys()
        assert all(np.array_equal(plan[k], fresh[k]) for k in plan)
    for qb, lengths in list(env._pose_memo.items())[:10]:
        assert np.array_equal(lengths, env.geometry.cable_lengths(M.rotation(*np.frombuffer(qb))))


def test_a_changed_tension_floor_is_planned_afresh():
    env = CableAnkleRehabEnv(exercise=SHORT)
    env.reset(seed=0)
    q = env.reference()
    before = env.planned_statics(q, np.zeros(3))["tensions"]
    env.tension_floor = 5.0
    after = env.planned_statics(q, np.zeros(3))["tensions"]
    assert after.min() >= 5.0 - 1e-9 and not np.array_equal(before, after)


def test_accessors_hand_out_copies():
    env = CableAnkleRehabEnv(exercise=SHORT)
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.zeros(4))
    ref, lengths = env.reference(), env.desired_cable_lengths()
    q_ex, qd_ex = env.exercise_reference(env.time)
    plan = env.planned_statics(ref, np.zeros(3))
    handed = (ref, lengths, q_ex, qd_ex, plan["tensions"], plan["reaction"])
    kept = [a.copy() for a in handed]
    for a in handed:
        a += 1.0  # a caller changing what it was given
    again = env.planned_statics(kept[0], np.zeros(3))
    for got, want in zip((env.reference(), env.desired_cable_lengths(), *env.exercise_reference(env.time),
                          again["tensions"], again["reaction"]), kept, strict=True):
        np.testing.assert_array_equal(got, want)


def test_deepcopy_starts_with_empty_caches_and_continues_alike():
    env = CableAnkleRehabEnv(exercise=SHORT)
    env.reset(seed=0)
    for _ in range(10):
        env.step(np.zeros(4))
    twin = copy.deepcopy(env)
    assert len(twin._plan_memo) == len(twin._pose_memo) == len(twin._exercise_memo) == 0
    rng = np.random.default_rng(0)
    for _ in range(20):
        a = rng.uniform(-1, 1, 4)
        o1, r1, *_ = env.step(a)
        o2, r2, *_ = twin.step(a)
        assert np.array_equal(o1, o2) and r1 == r2


def test_memo_is_bounded_and_bound_to_its_owners():
    memo = _Memo(limit=3)
    for k in range(3):
        memo.put(k, k)
    memo.put(3, 3)  # past the limit: emptied first
    assert dict(memo) == {3: 3}
    a, b = object(), object()
    memo.bind(a)
    assert len(memo) == 0
    memo.put(1, 1)
    memo.bind(a)
    assert dict(memo) == {1: 1}  # same owner: kept
    memo.bind(b)
    assert len(memo) == 0


def _angles(rng, n):
    q = rng.uniform(-1.0, 1.0, (n, 3)) * [1.2, 0.5, 0.5]
    q[: n // 8] = 0.0  # exact zeros (the exercise's start) and negative zeros
    q[n // 8: n // 4] = -0.0
    q[n // 4: n // 4 + 20, 1:] = 0.0
    return q


def test_rotation_and_rate_matrix_is_the_two_calls_bit_for_bit():
    for q in _angles(np.random.default_rng(0), 2000):
        r, e = M.rotation_and_rate_matrix(q)
        r0, e0 = M.rotation(*q), M.rate_matrix(q)
        assert r.tobytes() == r0.tobytes() and e.tobytes() == e0.tobytes()  # signs of zeros too
        assert e.flags.c_contiguous


def _structure_array_form(geom, r):
    """structure_matrices as the array expressions it had before (np.column_stack cross products)."""
    arm = geom.foot_points @ r.T
    vec = arm - geom.shank_points
    p = vec / np.sqrt((vec * vec).sum(axis=1, keepdims=True))
    cross = np.column_stack([arm[:, 1] * p[:, 2] - arm[:, 2] * p[:, 1],
                             arm[:, 2] * p[:, 0] - arm[:, 0] * p[:, 2],
                             arm[:, 0] * p[:, 1] - arm[:, 1] * p[:, 0]])
    return p.T, cross.T


@pytest.mark.parametrize("geometry", M.GEOMETRIES)
def test_structure_matrices_equal_the_array_form_bit_for_bit(geometry):
    geom = M.AnkleGeometry.named(geometry)
    for q in _angles(np.random.default_rng(1), 1000):
        r = M.rotation(*q)
        for got, ref in zip(geom.structure_matrices(r), _structure_array_form(geom, r), strict=True):
            assert got.tobytes(order="A") == ref.tobytes(order="A")
            assert got.flags.f_contiguous == ref.flags.f_contiguous  # the layout the matmuls see


def test_cross_and_gravity_wrench_equal_the_row_form():
    rng = np.random.default_rng(2)
    geom = M.AnkleGeometry()
    for _ in range(500):
        a, b = rng.normal(size=3), rng.normal(size=3)
        assert M._cross(a, b).tobytes() == M._cross_rows(a[None, :], b[None, :])[0].tobytes()
    r = M.rotation(-0.4, 0.1, 0.05)
    f, m = geom.gravity_wrench(r)
    com = geom.foot_points.mean(axis=0)
    assert m.tobytes() == M._cross_rows((r @ com)[None, :], f[None, :])[0].tobytes()


def test_angles_from_rotation_clips_like_np_clip_and_keeps_nan():
    r = np.eye(3)
    r[2, 0] = 1.0 + 1e-15  # rounding past the unit circle: clipped to -90 deg
    assert M.angles_from_rotation(r)[0] == -np.arcsin(1.0)
    r[2, 0] = np.nan
    assert np.isnan(M.angles_from_rotation(r)[0])


def test_safety_sample_uses_numpy_max_min_semantics():
    env = CableAnkleRehabEnv(exercise=SHORT)
    env.reset(seed=0)
    q = env.safety.angles
    s = env._safety_sample(q, np.array([3.0, np.nan, 1.0, 2.0]))
    assert np.isnan(s.tension_max) and np.isnan(s.tension_min)
    s = env._safety_sample(q, np.array([3.0, 5.0, 1.0, 2.0]))
    assert (s.tension_max, s.tension_min) == (5.0, 1.0)
    assert np.array_equal(env.safety.angles, env.ankle.angles())
    assert np.array_equal(env.safety.tensions, env.ankle.tensions())
