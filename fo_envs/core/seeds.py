"""Seed roles of the benchmark, in one place: training, training envs, validation, test.

Every seed the benchmark uses belongs to exactly one role, and the roles are fixed,
disjoint integer ranges far apart, so a seed's role can be read off the number itself
(:func:`role_of`) and checked where it is used (:func:`assert_role`):

- ``train``: ``0 .. 9_999``. An agent's model seed (torch, numpy, random): the
  "training seed" of a run, ``train_seed`` in the results.
- ``train_env``: ``100_000_000 .. 109_999_999``. Env resets while training, derived from
  the training seed: :func:`train_env_seed`.
- ``validation``: ``200_000_000 .. 299_999_999``. Episodes for checkpoint selection and
  early stopping only: :func:`validation_seeds`.
- ``test``: ``300_000_000 .. 399_999_999``. The leaderboard's episodes only (fixed, the
  same for every policy of every env): :func:`test_seeds`.

Why ranges and not hashes: disjointness is then structural (no two roles can ever
produce the same integer), a number in a results file tells its role at a glance, and
small training seeds keep the model names (``..._seed0``) as they are. The gaps between
the ranges leave room to grow a range without moving another. Every value is below
2**31, so any library that stores a seed in a signed 32-bit integer accepts it.

Distinct seeds give independent episodes: Gymnasium turns ``reset(seed=s)`` into
``np.random.default_rng(s)`` (a ``SeedSequence`` hash of ``s``), so the conditions drawn
by test seed 300_000_000 share nothing with those drawn by validation seed 200_000_000
or training-env seed 100_000_000. Training episodes after the first reset continue the
training env's own generator stream; they never replay a validation or test seed.

Training-env seeds: ``train_env_seed(train_seed, worker) = 100_000_000 +
train_seed * MAX_WORKERS + worker``. Worker ``w`` of a vectorised env gets
``train_env_seed(train_seed, 0) + w``, which is what Stable-Baselines3's
``VecEnv.seed(s)`` and Gymnasium's vector ``reset(seed=s)`` already do with one integer,
so seeding the vector env with ``train_env_seed(train_seed)`` gives every worker its own
seed inside the training seed's block (for ``MAX_WORKERS`` workers at most). Two
training seeds never share an env seed, so parallel runs see different episodes.

Checkpoint selection rule (the one rule every agent row of the leaderboard follows):

1. During training, every ``K`` environment steps (``eval_freq`` of the run's recipe)
   and once more at the end of training, the current policy is evaluated
   deterministically on the episodes ``validation_seeds(VALIDATION_EPISODES)`` (the same
   episodes for every checkpoint, every training seed and every algorithm).
2. The checkpoint kept is the one with the highest mean validation return
   (:func:`select_checkpoint`); on a tie the earlier checkpoint wins (fewer steps, and
   the choice does not depend on floating-point noise in later evaluations). The last
   checkpoint is a candidate like any other, so a run that is still improving keeps its
   final policy.
3. Early stopping, if a recipe uses it, looks at the same validation returns only.
4. No test seed is ever used for training, selection or stopping; test episodes are run
   once, on the selected checkpoint, for the leaderboard.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

#: training seeds of the agents (the model's seed)
TRAIN = range(0, 10_000)
#: how many parallel env workers one training seed may use (each gets its own env seed)
MAX_WORKERS = 1_000
#: env reset seeds during training: one block of MAX_WORKERS seeds per training seed
TRAIN_ENV = range(100_000_000, 100_000_000 + len(TRAIN) * MAX_WORKERS)
#: episodes for checkpoint selection and early stopping only
VALIDATION = range(200_000_000, 300_000_000)
#: the leaderboard's episodes only
TEST = range(300_000_000, 400_000_000)

ROLES: dict[str, range] = {"train": TRAIN, "train_env": TRAIN_ENV, "validation": VALIDATION, "test": TEST}

#: test episodes per env on the leaderboard (issue 13: at least 20)
TEST_EPISODES = 20
#: validation episodes per checkpoint evaluation
VALIDATION_EPISODES = 5


def _check_int(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer, got {value!r} ({type(value).__name__})")
    return int(value)


def _check_count(n, role: str) -> int:
    n = _check_int("n", n)
    size = len(ROLES[role])
    if not 1 <= n <= size:
        raise ValueError(f"n must be between 1 and {size} ({role} seeds available), got {n}")
    return n


def _range_text(role: str) -> str:
    r = ROLES[role]
    return f"{r.start}..{r.stop - 1}"


def role_of(seed) -> str | None:
    """The role whose range holds ``seed`` (``"train"``, ``"train_env"``, ...), None if none."""
    seed = _check_int("seed", seed)
    for role, r in ROLES.items():
        if seed in r:
            return role
    return None


def assert_role(seed, role: str) -> int:
    """Return ``seed`` as an int if it belongs to ``role``, else raise a ValueError.

    The error names the role the seed does belong to (if any) and the valid range, e.g.
    ``assert_role(0, "test")`` says that 0 is a training seed and that test seeds are
    300000000..399999999. Use it wherever a seed enters with a role (the leaderboard's
    evaluation asserts ``"test"``, checkpoint selection ``"validation"``).
    """
    if role not in ROLES:
        raise ValueError(f"unknown seed role {role!r}; valid: {', '.join(map(repr, ROLES))}")
    seed = _check_int("seed", seed)
    actual = role_of(seed)
    if actual != role:
        what = f"a {actual} seed" if actual is not None else "in no seed role"
        raise ValueError(
            f"seed {seed} is {what}, not a {role} seed; {role} seeds are {_range_text(role)} "
            f"(fo_envs.core.seeds)"
        )
    return seed


def test_seeds(n: int = TEST_EPISODES) -> list[int]:
    """The first ``n`` test seeds: the leaderboard's episodes (default TEST_EPISODES = 20).

    Fixed: the same list for every policy of every env, so policies are compared on the
    same episodes (the strata of :mod:`baselines.stats`). A larger ``n`` extends the list,
    it never changes its first entries.
    """
    return list(TEST[: _check_count(n, "test")])


# not a pytest test, despite the name
test_seeds.__test__ = False


def validation_seeds(n: int = VALIDATION_EPISODES) -> list[int]:
    """The first ``n`` validation seeds: checkpoint selection and early stopping only."""
    return list(VALIDATION[: _check_count(n, "validation")])


def train_env_seed(train_seed: int, worker: int = 0) -> int:
    """The env reset seed of ``worker`` (0-based) in the run with training seed ``train_seed``.

    ``TRAIN_ENV.start + train_seed * MAX_WORKERS + worker``: one block of ``MAX_WORKERS``
    seeds per training seed, so no two runs and no two workers share a seed.
    """
    train_seed = assert_role(train_seed, "train")
    worker = _check_int("worker", worker)
    if not 0 <= worker < MAX_WORKERS:
        raise ValueError(f"worker must be between 0 and {MAX_WORKERS - 1}, got {worker}")
    return TRAIN_ENV.start + train_seed * MAX_WORKERS + worker


def select_checkpoint(steps: Sequence[int], mean_returns: Sequence[float]) -> int:
    """The step of the checkpoint the selection rule keeps (see the module docstring).

    ``steps[i]`` is the training step of checkpoint ``i`` (strictly increasing, the last
    checkpoint included) and ``mean_returns[i]`` its mean return over the validation
    episodes. Returns the step with the highest mean validation return; on a tie, the
    earliest of the tied steps.
    """
    steps_a = np.asarray(steps)
    returns = np.asarray(mean_returns, dtype=float)
    if steps_a.ndim != 1 or returns.ndim != 1 or len(steps_a) != len(returns):
        raise ValueError(
            f"steps and mean_returns must be 1-D and of equal length, got shapes {steps_a.shape} "
            f"and {returns.shape}"
        )
    if len(steps_a) == 0:
        raise ValueError("no checkpoints to select from (steps is empty)")
    if not np.issubdtype(steps_a.dtype, np.integer):
        raise ValueError(f"steps must be integers, got {steps_a.dtype}")
    if np.any(np.diff(steps_a) <= 0):
        raise ValueError(f"steps must be strictly increasing, got {steps_a.tolist()}")
    bad = np.flatnonzero(~np.isfinite(returns))
    if bad.size:
        raise ValueError(
            f"mean_returns must be finite; non-finite at steps {steps_a[bad].tolist()}: "
            f"{returns[bad].tolist()}"
        )
    # np.argmax returns the first maximum: the earliest checkpoint wins a tie
    return int(steps_a[int(np.argmax(returns))])
