import numpy as np
import pytest
from scipy import stats as sps

from baselines import stats


def test_iqm_hand_computed():
    assert stats.iqm(np.arange(1, 9)) == 4.5  # 1..8: cut 2 from each end, mean of 3, 4, 5, 6
    assert stats.iqm([0, 1, 2, 3, 100]) == 2.0  # n = 5: cut floor(5/4) = 1 from each end
    assert stats.iqm([[4, 1], [3, 2]]) == 2.5  # a matrix is pooled: mean of 2, 3
    assert stats.iqm([7.0]) == 7.0
    # robust: the outliers sit in the cut quarters
    assert stats.iqm([-1e9, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 1e9]) == pytest.approx(5.5)


@pytest.mark.parametrize("statistic", ["mean", "iqm"])
@pytest.mark.parametrize("shape", [(5, 7), (1, 7), (1, 1)])
def test_interval_of_a_constant_is_degenerate(statistic, shape):
    iv = stats.bootstrap_interval(np.full(shape, -0.3), statistic, reps=500)
    assert iv.low == iv.estimate == iv.high
    assert iv.estimate == pytest.approx(-0.3)


def _coverage(n_runs, n_episodes, trials, rng):
    """Fraction of 95 % intervals of the mean holding the true mean, normal data."""
    hits = 0
    for t in range(trials):
        if n_runs == 1:  # episodes are the sample: iid conditions around one mean
            truth, x = 1.5, rng.normal(1.5, 2.0, size=(1, n_episodes))
        else:  # fixed episodes of different difficulty, runs are the sample
            difficulty = np.linspace(-3, 3, n_episodes)
            truth, x = difficulty.mean(), difficulty + rng.normal(0, 1.0, size=(n_runs, n_episodes))
        iv = stats.bootstrap_interval(x, "mean", reps=1000, rng=t)
        hits += iv.low <= truth <= iv.high
    return hits / trials


@pytest.mark.parametrize("n_runs, n_episodes", [(20, 5), (1, 40)])
def test_coverage_of_the_mean_interval_on_normal_data(n_runs, n_episodes):
    cover = _coverage(n_runs, n_episodes, trials=300, rng=np.random.default_rng(12345))
    assert 0.90 <= cover <= 0.99, cover


def test_interval_narrows_as_runs_grow():
    rng = np.random.default_rng(7)
    difficulty = np.linspace(-3, 3, 20)
    widths = []
    for n_runs in (4, 16, 64):
        iv = stats.bootstrap_interval(difficulty + rng.normal(size=(n_runs, 20)), "iqm", reps=2000)
        widths.append(iv.high - iv.low)
    # 1/sqrt(n): each 4x more runs halves the width
    assert widths[0] > 1.4 * widths[1] > 1.4 ** 2 * widths[2], widths


def test_stratification_keeps_every_value_in_its_episode_column():
    n_runs, n_episodes = 6, 9
    x = 1000.0 * np.arange(n_episodes) + np.arange(n_runs)[:, None]  # value encodes (run, episode)
    samples = stats.resample(x, reps=400, rng=3)
    assert samples.shape == (400, n_runs, n_episodes)  # each column keeps n_runs values
    np.testing.assert_array_equal(samples // 1000, np.broadcast_to(np.arange(n_episodes), samples.shape))
    runs = samples % 1000
    assert runs.min() == 0 and runs.max() == n_runs - 1
    # columns are redrawn independently: the run picked in column 0 does not fix the others
    assert np.mean(runs[:, :, 0] == runs[:, :, 1]) < 0.5


def test_a_single_run_resamples_its_episodes():
    x = np.arange(10.0)[None, :]
    samples = stats.resample(x, reps=400, rng=3)
    assert samples.shape == (400, 1, 10)
    assert set(np.unique(samples)) <= set(x.ravel())
    assert np.mean(samples[:, 0, 0] != 0.0) > 0.5  # episode 0's slot holds other episodes
    iv = stats.bootstrap_interval(x, "mean", reps=2000)
    assert iv.low < 4.5 < iv.high and iv.high - iv.low > 1.0


@pytest.mark.parametrize("n_runs", [1, 5])
def test_matches_scipy_percentile_bootstrap(n_runs):
    # scipy resamples each of several samples independently: with one sample per episode
    # column that is the stratified bootstrap; with one run, the episodes are the sample
    rng = np.random.default_rng(11)
    x = np.linspace(0, 4, 8) + rng.normal(size=(n_runs, 8)) if n_runs > 1 else rng.normal(size=(1, 30))
    ours = stats.bootstrap_interval(x, "mean", reps=20_000, rng=1)
    samples = tuple(x.T) if n_runs > 1 else (x[0],)
    ref = sps.bootstrap(samples, lambda *s, axis: np.mean(np.concatenate(s, axis=axis), axis=axis),
                        method="percentile", n_resamples=20_000,
                        rng=np.random.default_rng(2)).confidence_interval
    sd = np.std(x) / np.sqrt(x.size)
    assert ours.low == pytest.approx(ref.low, abs=0.05 * sd)
    assert ours.high == pytest.approx(ref.high, abs=0.05 * sd)


def _summary(returns, reference, score_one=10.0, **kw):
    return stats.summarize(returns, reference, score_one, reps=2000, **kw)


def test_probability_of_improvement_extremes():
    ref = np.linspace(-5, -1, 20)
    for n_runs in (1, 3):
        better = _summary(np.tile(ref + 0.5, (n_runs, 1)), ref)
        worse = _summary(np.tile(ref - 0.5, (n_runs, 1)), ref)
        same = _summary(np.tile(ref, (n_runs, 1)), ref)
        assert (better["p_improve"], better["p_improve_ci"]) == (1.0, [1.0, 1.0])
        assert (worse["p_improve"], worse["p_improve_ci"]) == (0.0, [0.0, 0.0])
        assert (same["p_improve"], same["p_improve_ci"]) == (0.5, [0.5, 0.5])


def test_probability_of_improvement_is_paired_by_episode():
    # episodes of very different difficulty; the agent is a little better on every one
    rng = np.random.default_rng(5)
    ref = np.linspace(-100, 0, 20)
    agent = ref + rng.uniform(0.1, 0.5, size=(4, 20))
    paired = _summary(agent, ref)
    # unpaired (every agent value against every reference value) calls it a coin toss
    u = sps.mannwhitneyu(agent.ravel(), ref).statistic / (agent.size * ref.size)
    assert paired["p_improve"] == 1.0 and 0.4 < u < 0.6
    # the pairing is real: shuffling the reference's episodes changes the answer,
    # shuffling both the same way does not
    perm = rng.permutation(20)
    assert _summary(agent, ref[perm])["p_improve"] < 0.7
    assert _summary(agent[:, perm], ref[perm])["p_improve"] == 1.0
    # where the episodes do not differ, paired and unpaired agree
    flat_ref = np.full(20, -3.0)
    agent = rng.normal(-3.0, 1.0, size=(4, 20))
    u = sps.mannwhitneyu(agent.ravel(), flat_ref).statistic / (agent.size * flat_ref.size)
    assert _summary(agent, flat_ref)["p_improve"] == pytest.approx(u)


def test_normalised_score_zero_at_best_classical_one_at_reference():
    ref = np.linspace(-5, -1, 20)
    r1 = np.zeros(20)
    at_ref = _summary(ref[None, :], ref, r1)
    assert at_ref["score_iqm"] == 0.0 and at_ref["score_iqm_ci"] == [0.0, 0.0]
    at_one = _summary(np.tile(r1, (3, 1)), ref, r1)
    assert at_one["score_mean"] == at_one["score_iqm"] == 1.0
    half = _summary(((ref + r1) / 2)[None, :], ref, r1)
    assert half["score_mean"] == pytest.approx(0.5)
    # a scalar R_1 is the same for every episode
    assert _summary(ref[None, :] + 1.0, ref, 0.0)["score_mean"] == pytest.approx(np.mean(1.0 / -ref))


def test_summary_estimates_are_the_statistics_of_the_data():
    rng = np.random.default_rng(9)
    returns = rng.normal(-3, 1, size=(5, 20))
    ise, ice = rng.lognormal(size=(2, 5, 20))
    costs = np.zeros((5, 20))
    costs[0, :4] = 2.0  # 4 of 100 episodes violate a constraint (a cost > 0, any size)
    costs[3, 7] = 0.5
    s = _summary(returns, np.full(20, -3.0), 0.0, costs=costs, metrics={"ise": ise, "ice": ice})
    assert (s["n_train_seeds"], s["n_episodes"], s["bootstrap"]) == (5, 20, "runs")
    assert s["reward_mean"] == pytest.approx(returns.mean())
    assert s["reward_iqm"] == pytest.approx(stats.iqm(returns))
    assert s["ise_mean"] == pytest.approx(ise.mean()) and s["ice_iqm"] == pytest.approx(stats.iqm(ice))
    assert s["violation_rate"] == pytest.approx(0.05)
    for key in ("reward_mean", "reward_iqm", "ise_mean", "ise_iqm", "ice_mean", "ice_iqm", "score_mean",
                "score_iqm", "violation_rate", "p_improve"):
        low, high = s[f"{key}_ci"]
        assert low <= s[key] <= high, key
    assert "violation_rate" not in _summary(returns, np.full(20, -3.0), 0.0)
    assert _summary(returns[:1], np.full(20, -3.0), 0.0)["bootstrap"] == "episodes"


def test_summary_is_reproducible_from_its_seed():
    rng = np.random.default_rng(4)
    returns, ref = rng.normal(size=(3, 20)), rng.normal(size=20) - 1
    a, b = _summary(returns, ref, seed=1), _summary(returns, ref, seed=1)
    c = _summary(returns, ref, seed=2)
    assert a == b
    assert a["reward_mean"] == c["reward_mean"] and a["reward_mean_ci"] != c["reward_mean_ci"]


GOOD = np.zeros((2, 3))
REF = np.full(3, -1.0)


@pytest.mark.parametrize("kwargs, msg", [
    ({"returns": np.array([[0.0, np.nan, 0.0]] * 2)},
     r"returns must be finite; 2 non-finite .* index \(0, 1\)"),
    ({"returns": np.zeros(3)}, r"returns must be 2-D, shape \(n_runs, n_episodes\).*x\[None, :\]"),
    ({"returns": np.zeros((2, 3, 1))}, "returns must be 2-D"),
    ({"returns": np.zeros((2, 0))}, "returns is empty"),
    ({"returns": [["a", "b"]]}, "returns must be a numeric array"),
    ({"reference_returns": np.zeros(4)},
     r"reference_returns must hold one value per test episode, shape \(3,\)"),
    ({"reference_returns": np.array([0.0, np.inf, 0.0])}, "reference_returns must be finite"),
    ({"score_one": -1.0}, r"score_one \(R_1\) must be above .* 3 episode\(s\), the first is column 0"),
    ({"score_one": np.array([1.0, 1.0])}, "score_one must hold one value per test episode"),
    ({"costs": np.zeros((2, 4))}, r"costs has shape \(2, 4\) but returns has \(2, 3\)"),
    ({"metrics": {"ice": np.zeros((1, 3))}}, r"ice has shape \(1, 3\) but returns has \(2, 3\)"),
    ({"metrics": {"ise": np.full((2, 3), np.nan)}}, r"metrics\['ise'\] must be finite"),
    ({"episode_seeds": [1, 2, 3]}, "give both episode_seeds and reference_seeds"),
    ({"episode_seeds": [1, 2, 3], "reference_seeds": [1, 2, 4]},
     r"not run on the same episodes: 1 column\(s\) differ, the first is column 2 "
     r"\(policy seed 3, reference seed 4\)"),
    ({"episode_seeds": [1, 2], "reference_seeds": [1, 2]},
     "episode_seeds has 2 seeds but returns has 3 episodes"),
    ({"episode_seeds": [1, 1, 2], "reference_seeds": [1, 1, 2]}, "episode_seeds repeats an episode"),
    ({"reps": 0}, "reps must be an integer >= 1"),
    ({"confidence": 1.0}, "confidence must be a number strictly between 0 and 1"),
    ({"seed": -1}, "rng must be a numpy Generator or an integer seed >= 0"),
])
def test_summarize_bad_input(kwargs, msg):
    args = {"returns": GOOD, "reference_returns": REF, "score_one": 0.0, **kwargs}
    with pytest.raises(ValueError, match=msg):
        stats.summarize(args.pop("returns"), args.pop("reference_returns"), args.pop("score_one"), **args)


def test_matching_seeds_pass():
    s = stats.summarize(GOOD, REF, 0.0, episode_seeds=[5, 6, 7], reference_seeds=np.array([5, 6, 7]), reps=10)
    assert s["p_improve"] == 1.0


def test_bootstrap_and_iqm_bad_input():
    with pytest.raises(ValueError, match="unknown statistic 'median'; valid: 'mean', 'iqm'"):
        stats.bootstrap_interval(GOOD, "median")
    with pytest.raises(ValueError, match="iqm of an empty array"):
        stats.iqm([])
    with pytest.raises(ValueError, match="x must be finite"):
        stats.iqm([1.0, np.nan])
    with pytest.raises(ValueError, match="reps must be an integer >= 1"):
        stats.resample(GOOD, reps=2.5)
    with pytest.raises(ValueError, match="scores must be 2-D"):
        stats.resample(np.zeros(3), reps=2)
