"""The cheaper forms in ``ControlledEnv.step`` (issue 16) give what the array forms they replace
gave, bit for bit: the command from an action (per-entry float arithmetic instead of numpy's
clip/scale/saturate on arrays), the finite-sum screens (Python's sum instead of numpy's reduction)
and the sum-of-squares state screen (MuJoCo's dot instead of numpy's)."""

import math

import mujoco
import numpy as np
import pytest
from gymnasium import spaces
from test_step_checks import ScreenEnv

from fo_envs.core.controlled_env import MJ_MAXVAL, ControlledEnv

# values where a form could differ: signed zeros, the clip bounds and just past them, huge, tiny
BEYOND = np.nextafter(MJ_MAXVAL, np.inf)  # the smallest value beyond MuJoCo's bound
SPECIAL = [0.0, -0.0, 1.0, -1.0, np.nextafter(1.0, 2.0), np.nextafter(-1.0, -2.0), 0.5, -0.75,
           1e300, -1e300, 5e-324, -5e-324, 3.0, -3.0]


def array_command(env: ControlledEnv, action) -> np.ndarray:
    """The array form ``command_from_action`` had before (commit db6abd7), validation left out."""
    a = np.asarray(action, dtype=float)
    a = np.minimum(np.maximum(a, -1.0), 1.0)
    if env.action_mode == "residual":
        u = env.classical_command + env.residual_scale * a
    else:
        u = env.command_scale * a
    if env.command_limit is not None:
        u = np.minimum(np.maximum(u, -env.command_limit), env.command_limit)
    return u


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("m", [1, 2, 5])
@pytest.mark.parametrize("mode", ["residual", "direct"])
@pytest.mark.parametrize("limited", [False, True])
def test_command_from_action_equals_the_array_form(m, mode, limited):
    env = ScreenEnv()
    env.action_space = spaces.Box(-1.0, 1.0, shape=(m,), dtype=np.float32)
    env.command_names = tuple(f"u{i}" for i in range(m))
    env.action_mode = mode
    rng = np.random.default_rng(m)
    special = np.array(SPECIAL)
    for trial in range(400):
        env.residual_scale = rng.choice([0.1, 1.0, 3.7, 1e-3]) * rng.uniform(0.5, 2.0, m)
        env.command_scale = rng.choice([0.1, 1.0, 12.5]) * rng.uniform(0.5, 2.0, m)
        env.command_limit = rng.uniform(0.05, 5.0, m) if limited else None
        classical = rng.normal(scale=rng.choice([0.01, 1.0, 10.0]), size=m)
        if trial % 3 == 0:
            classical[rng.integers(m)] = rng.choice(special)
        if limited and trial % 7 == 0:  # exactly at a limit, either side
            classical[0] = rng.choice([-1.0, 1.0]) * env.command_limit[0]
        env.classical_command = classical
        action = rng.uniform(-2.0, 2.0, m)
        if trial % 2 == 0:
            action[rng.integers(m)] = rng.choice(special)
        with np.errstate(over="ignore"):
            as_float32 = action.astype(np.float32)  # as a policy gives it (1e300 becomes inf: left out)
        for a in (action, action.tolist(), *([as_float32] if np.isfinite(as_float32).all() else [])):
            got = env.command_from_action(a)
            assert same_bits(got, array_command(env, a)), (a, classical)


def test_command_from_action_keeps_a_non_finite_classical_command():
    """A NaN or inf classical command (the step that found it diverged) gives the array form's NaN/inf."""
    env = ScreenEnv()
    env.command_limit = np.array([2.0])
    for c in (np.nan, np.inf, -np.inf):
        env.classical_command = np.array([c])
        for a in (0.0, 0.5, -3.0):
            got, want = env.command_from_action([a]), array_command(env, [a])
            assert same_bits(got, want), (c, a, got, want)


def test_command_from_action_gives_a_new_float64_array():
    env = ScreenEnv()
    env.reset(seed=0)
    a, b = env.command_from_action([0.3]), env.command_from_action([0.3])
    assert a is not b and a.dtype == np.float64 and a.shape == (1,)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_message(bad):
    env = ScreenEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must be finite \(no NaN or inf\), got \[" + str(bad)):
        env.step(np.array([bad]))


def test_float32_sum_screen_equals_the_reduction():
    """For a float32 observation, Python's float sum and numpy's float64 reduction are finite for the
    same arrays (neither can overflow: each entry is below 3.5e38), i.e. iff every entry is finite."""
    rng = np.random.default_rng(0)
    big = np.finfo(np.float32).max
    for _ in range(2000):
        obs = (rng.uniform(-1.0, 1.0, size=rng.integers(1, 40)) * rng.choice([1.0, 1e30, float(big)]))
        obs = obs.astype(np.float32)
        if rng.random() < 0.5:
            obs[rng.integers(obs.size)] = rng.choice([np.nan, np.inf, -np.inf, big, -big])
        screen = math.isfinite(sum(obs.tolist()))
        with np.errstate(invalid="ignore"):
            reduction = math.isfinite(np.add.reduce(obs, dtype=np.float64))
        assert screen == reduction == bool(np.isfinite(obs).all())


def test_float64_sum_screen_passes_only_finite_arrays():
    """The classical command's screen: a finite Python sum means every entry is finite (a huge but
    finite command may overflow the sum: the exact check then decides)."""
    rng = np.random.default_rng(1)
    for _ in range(2000):
        c = rng.normal(scale=rng.choice([1.0, 1e300, 1e308]), size=rng.integers(1, 8))
        if rng.random() < 0.5:
            c[rng.integers(c.size)] = rng.choice([np.nan, np.inf, -np.inf])
        if math.isfinite(sum(c.tolist())):  # (1e308-scale entries may overflow it: then not finite)
            assert np.isfinite(c).all()


def test_mujoco_dot_screen_passes_only_what_the_exact_check_passes():
    """MuJoCo's dot of a vector with itself is finite and within the bound only if every entry is
    finite and within MJ_MAXVAL, as numpy's was (its rounding differs: it is a screen, not a value)."""
    rng = np.random.default_rng(2)
    bound = ControlledEnv._SQUARES_WITHIN_MAXVAL
    for _ in range(3000):
        x = rng.normal(scale=rng.choice([1.0, 1e9, 1e10, 1e154, 1e200]), size=rng.integers(0, 30))
        if x.size and rng.random() < 0.3:
            x[rng.integers(x.size)] = rng.choice([np.nan, np.inf, -np.inf, MJ_MAXVAL, BEYOND])
        d = mujoco.mju_dot(x, x)
        if math.isfinite(d) and d <= bound:
            assert (np.abs(x) <= MJ_MAXVAL).all()
        with np.errstate(over="ignore", invalid="ignore"):
            assert math.isfinite(d) == math.isfinite(np.dot(x, x))
