import itertools

import gymnasium as gym
import numpy as np
import pytest

from fo_envs.core import seeds


def test_role_ranges_are_pairwise_disjoint_and_fit_in_int32():
    for (a, ra), (b, rb) in itertools.combinations(seeds.ROLES.items(), 2):
        assert ra.stop <= rb.start or rb.stop <= ra.start, (a, b)
    assert all(r.start >= 0 and r.stop <= 2**31 for r in seeds.ROLES.values())


def test_every_function_returns_seeds_of_its_own_role():
    test = seeds.test_seeds(100)
    val = seeds.validation_seeds(100)
    train_env = [seeds.train_env_seed(s, w) for s in (0, 1, 7, seeds.TRAIN.stop - 1)
                 for w in (0, 1, seeds.MAX_WORKERS - 1)]
    assert {seeds.role_of(s) for s in test} == {"test"}
    assert {seeds.role_of(s) for s in val} == {"validation"}
    assert {seeds.role_of(s) for s in train_env} == {"train_env"}
    assert len(set(test) | set(val) | set(train_env)) == len(test) + len(val) + len(train_env)
    assert seeds.role_of(seeds.TRAIN.stop) is None  # the gap between train and train_env


def test_defaults_and_determinism():
    assert len(seeds.test_seeds()) == seeds.TEST_EPISODES >= 20
    assert len(seeds.validation_seeds()) == seeds.VALIDATION_EPISODES
    assert seeds.test_seeds() == seeds.test_seeds(seeds.TEST_EPISODES)
    # a longer list extends the shorter one: growing the test set keeps the old episodes
    assert seeds.test_seeds(50)[:20] == seeds.test_seeds(20)
    assert seeds.validation_seeds(3) == seeds.validation_seeds(10)[:3]
    assert len(set(seeds.test_seeds(1000))) == 1000


def test_train_env_seeds_never_collide_across_runs_and_workers():
    n_runs, n_workers = 50, seeds.MAX_WORKERS
    all_seeds = [seeds.train_env_seed(s, w) for s in range(n_runs) for w in range(n_workers)]
    assert len(set(all_seeds)) == n_runs * n_workers
    # worker w is worker 0's seed + w: what SB3's VecEnv.seed(s) and Gymnasium's vector reset do
    assert seeds.train_env_seed(3, 5) == seeds.train_env_seed(3) + 5
    assert seeds.train_env_seed(seeds.TRAIN.stop - 1, seeds.MAX_WORKERS - 1) == seeds.TRAIN_ENV.stop - 1


def test_distinct_roles_give_distinct_random_streams():
    # what an env draws after reset(seed=s): Gymnasium seeds np.random.default_rng(s)
    env = gym.make("CartPole-v1")
    obs = [env.reset(seed=s)[0] for s in (seeds.train_env_seed(0), seeds.validation_seeds(1)[0],
                                          seeds.test_seeds(1)[0])]
    assert not np.allclose(obs[0], obs[1]) and not np.allclose(obs[1], obs[2])
    np.testing.assert_array_equal(env.reset(seed=seeds.test_seeds(1)[0])[0], obs[2])


def test_assert_role_accepts_its_own_and_names_the_wrong_role():
    assert seeds.assert_role(seeds.test_seeds(1)[0], "test") == seeds.TEST.start
    assert seeds.assert_role(np.int64(5), "train") == 5
    with pytest.raises(ValueError, match="seed 0 is a train seed, not a test seed; test seeds are 30000"):
        seeds.assert_role(0, "test")
    with pytest.raises(ValueError, match="is a test seed, not a validation seed"):
        seeds.assert_role(seeds.test_seeds(1)[0], "validation")
    with pytest.raises(ValueError, match="is a validation seed, not a train_env seed"):
        seeds.assert_role(seeds.validation_seeds(1)[0], "train_env")
    with pytest.raises(ValueError, match="in no seed role"):
        seeds.assert_role(-1, "train")
    with pytest.raises(ValueError, match="unknown seed role 'testing'; valid: 'train', 'train_env'"):
        seeds.assert_role(0, "testing")


@pytest.mark.parametrize("bad", [1.0, "3", True, None])
def test_non_integer_seeds_are_rejected(bad):
    with pytest.raises(ValueError, match="seed must be an integer"):
        seeds.assert_role(bad, "train")
    with pytest.raises(ValueError, match="n must be an integer"):
        seeds.test_seeds(bad)


def test_bad_counts_and_workers():
    with pytest.raises(ValueError, match="n must be between 1 and"):
        seeds.test_seeds(0)
    with pytest.raises(ValueError, match="n must be between 1 and"):
        seeds.validation_seeds(len(seeds.VALIDATION) + 1)
    with pytest.raises(ValueError, match=f"worker must be between 0 and {seeds.MAX_WORKERS - 1}"):
        seeds.train_env_seed(0, seeds.MAX_WORKERS)
    with pytest.raises(ValueError, match="is a test seed, not a train seed"):
        seeds.train_env_seed(seeds.TEST.start)


def test_select_checkpoint_rule():
    assert seeds.select_checkpoint([1000, 2000, 3000], [-5.0, -3.0, -4.0]) == 2000
    # ties: the earlier checkpoint
    assert seeds.select_checkpoint([1000, 2000, 3000], [-3.0, -1.0, -1.0]) == 2000
    # the last checkpoint is a candidate
    assert seeds.select_checkpoint([1000, 2000, 3000], [-3.0, -2.0, -1.0]) == 3000
    assert seeds.select_checkpoint(np.array([10]), [7.0]) == 10


@pytest.mark.parametrize("steps, returns, msg", [
    ([], [], "steps is empty"),
    ([1, 2], [1.0], "equal length"),
    ([2, 1], [1.0, 2.0], "strictly increasing"),
    ([1, 1], [1.0, 2.0], "strictly increasing"),
    ([1.5, 2.0], [1.0, 2.0], "steps must be integers"),
    ([1, 2], [1.0, float("nan")], r"non-finite at steps \[2\]"),
])
def test_select_checkpoint_bad_input(steps, returns, msg):
    with pytest.raises(ValueError, match=msg):
        seeds.select_checkpoint(steps, returns)
