"""Interval statistics of the benchmark: IQM, stratified bootstrap intervals, scores.

These are the definitions the leaderboard cites. The data of one (env, policy) is a
score matrix ``x`` of shape ``(n_runs, n_episodes)``: row ``i`` is one training seed of
an agent (a classical controller is deterministic and has one row), column ``j`` is the
test episode with seed ``fo_envs.core.seeds.test_seeds()[j]``, the same episode for every
policy of the env. The method follows Agarwal et al., "Deep Reinforcement Learning at
the Edge of the Statistical Precipice" (NeurIPS 2021), whose library rliable is archived;
this is a small NumPy implementation of the parts the leaderboard needs.

* **IQM** (interquartile mean, :func:`iqm`): the mean of the middle 50 % of all
  ``n_runs * n_episodes`` values pooled, ``scipy.stats.trim_mean(x, 0.25)``. When the
  count ``n`` is not a multiple of 4, ``floor(n / 4)`` values are cut from each end (so a
  little more than the middle half is averaged), as in rliable. Robust to a few
  outlying runs or episodes, less noisy than the median.
* **Stratified bootstrap** (:func:`resample`, :func:`bootstrap_interval`): the test
  episodes are the strata. With ``n_runs > 1``, one bootstrap sample redraws, *in each
  episode column independently*, ``n_runs`` runs with replacement, so every column keeps
  its count and every value stays in its own episode (rliable's
  ``StratifiedBootstrap``). The interval then describes the variation over training seeds
  on this fixed set of test episodes; it does not resample the episodes, which are
  the benchmark's fixed definition.
  With ``n_runs == 1`` (a classical controller, or an agent with one training seed) the
  run resampling would return the data itself every time and the interval would have
  zero width, so the episodes are resampled instead: one bootstrap sample draws
  ``n_episodes`` columns with replacement. That interval describes the variation over
  episode conditions, a different (usually wider) source of uncertainty than the
  seed variation of a multi-run agent; ``summarize`` reports which one was used
  (``"bootstrap": "runs"`` or ``"episodes"``).
* **Interval**: the percentile interval, the ``(1 - confidence) / 2`` and
  ``(1 + confidence) / 2`` quantiles (linear interpolation) of the statistic over
  ``reps`` bootstrap samples; 95 % and 10,000 samples by default. Resampling draws from
  ``np.random.default_rng(seed)``, so a summary is reproducible bit for bit; every
  statistic of one summary is computed on the same resampled indices (each starts from
  the same seed), so reward, score and improvement intervals are drawn on the same
  bootstrap samples.
* **Normalised score** of an episode: ``(R - R_0) / (R_1 - R_0)``, where ``R_0`` is the
  return of the best classical controller on that same episode (score 0; one controller
  per env, chosen by the caller, e.g. the highest mean test return) and ``R_1`` is
  the reference return that scores 1, given by the caller per env (a scalar, or one
  value per episode; it must exceed ``R_0`` on every episode).
* **Probability of improvement**: ``P(R > R_0)`` on the same test episode, ties counted
  1/2: the mean over runs and episodes of ``w_ij = [R_ij > R_0j] + 0.5 [R_ij == R_0j]``.
  Paired: an agent is compared with the classical controller on the episode it was run
  on, never with another episode, so easy and hard episodes do not blur the comparison.
  Its interval is the stratified bootstrap of ``w`` (the pairs travel together). This is
  rliable's probability of improvement with the test episodes as its tasks and the
  deterministic classical controller as a one-run opponent.
* **Violation rate**: the fraction of (run, episode) pairs whose episode cost (the sum
  of ``info["cost"]``) is above 0, with the same bootstrap.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.stats import trim_mean

#: default coverage of the intervals
CONFIDENCE = 0.95
#: default number of bootstrap samples
REPS = 10_000
# bootstrap samples drawn at once: bounds memory at _CHUNK * n_runs * n_episodes values
_CHUNK = 1_000


@dataclass(frozen=True)
class Interval:
    """A point estimate (of the data itself) and its bootstrap interval [low, high]."""

    estimate: float
    low: float
    high: float

    @property
    def ci(self) -> list[float]:
        """``[low, high]``, as written in the leaderboard's JSON."""
        return [self.low, self.high]


def _rows_mean(samples: np.ndarray) -> np.ndarray:
    return samples.mean(axis=1)


def _rows_iqm(samples: np.ndarray) -> np.ndarray:
    return trim_mean(samples, 0.25, axis=1)


# statistic name -> function of a (reps, n_values) array, one bootstrap sample per row
STATISTICS = {"mean": _rows_mean, "iqm": _rows_iqm}


def _finite(name: str, x: np.ndarray) -> np.ndarray:
    bad = np.argwhere(~np.isfinite(x))
    if bad.size:
        raise ValueError(
            f"{name} must be finite; {len(bad)} non-finite value(s), the first at index "
            f"{tuple(int(i) for i in bad[0])}: {x[tuple(bad[0])]}"
        )
    return x


def _matrix(name: str, x) -> np.ndarray:
    """``x`` as a finite float array of shape (n_runs, n_episodes), or a ValueError."""
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric array of shape (n_runs, n_episodes): {exc}") from None
    if a.ndim != 2:
        raise ValueError(
            f"{name} must be 2-D, shape (n_runs, n_episodes): one row per training seed, one column "
            f"per test episode (a classical controller is one row: x[None, :]); got shape {a.shape}"
        )
    if a.size == 0:
        raise ValueError(f"{name} is empty (shape {a.shape}); need at least one run and one episode")
    return _finite(name, a)


def _generator(rng) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, (int, np.integer)) and not isinstance(rng, bool) and rng >= 0:
        return np.random.default_rng(int(rng))
    raise ValueError(f"rng must be a numpy Generator or an integer seed >= 0, got {rng!r}")


def _check_reps(reps) -> int:
    if isinstance(reps, bool) or not isinstance(reps, (int, np.integer)) or reps < 1:
        raise ValueError(f"reps must be an integer >= 1, got {reps!r}")
    return int(reps)


def _check_confidence(confidence) -> float:
    if (isinstance(confidence, bool) or not isinstance(confidence, (int, float, np.floating))
            or not 0 < confidence < 1):
        raise ValueError(f"confidence must be a number strictly between 0 and 1, got {confidence!r}")
    return float(confidence)


def iqm(x) -> float:
    """Interquartile mean of all values of ``x`` pooled: ``scipy.stats.trim_mean(x, 0.25)``.

    The mean of the middle 50 % (``floor(n / 4)`` values cut from each end). ``x`` is any
    non-empty array of finite numbers, e.g. a (n_runs, n_episodes) score matrix.
    """
    try:
        a = np.asarray(x, dtype=float).ravel()
    except (TypeError, ValueError) as exc:
        raise ValueError(f"iqm needs a numeric array: {exc}") from None
    if a.size == 0:
        raise ValueError("iqm of an empty array is undefined; need at least one value")
    return float(trim_mean(_finite("x", a), 0.25))


def resample(scores, reps: int, rng=0) -> np.ndarray:
    """``reps`` stratified bootstrap samples of ``scores``, shape (reps, n_runs, n_episodes).

    ``n_runs > 1``: in each episode column independently, ``n_runs`` runs drawn with
    replacement (sample ``[r, :, j]`` holds only values of column ``j``). ``n_runs == 1``:
    ``n_episodes`` episodes drawn with replacement (sample ``[r, 0, :]``), because
    resampling a single run would always return the data itself. ``rng``: a numpy
    Generator or an integer seed.
    """
    x = _matrix("scores", scores)
    reps = _check_reps(reps)
    gen = _generator(rng)
    n_runs, n_episodes = x.shape
    if n_runs == 1:
        return x[0, gen.integers(0, n_episodes, size=(reps, n_episodes))][:, None, :]
    runs = gen.integers(0, n_runs, size=(reps, n_runs, n_episodes))
    return x[runs, np.arange(n_episodes)]


def bootstrap_interval(scores, statistic: str = "mean", reps: int = REPS, confidence: float = CONFIDENCE,
                       rng=0) -> Interval:
    """Point estimate and percentile interval of ``statistic`` (``"mean"`` or ``"iqm"``).

    The estimate is the statistic of all values of ``scores`` (n_runs, n_episodes) pooled;
    the interval is the ``confidence`` percentile interval of the same statistic over
    ``reps`` stratified bootstrap samples (:func:`resample`: runs within each episode, or
    episodes when there is one run).
    """
    if statistic not in STATISTICS:
        raise ValueError(f"unknown statistic {statistic!r}; valid: {', '.join(map(repr, STATISTICS))}")
    confidence = _check_confidence(confidence)
    x = _matrix("scores", scores)
    reps = _check_reps(reps)
    f = STATISTICS[statistic]
    gen = _generator(rng)
    values = np.empty(reps)
    for start in range(0, reps, _CHUNK):
        n = min(_CHUNK, reps - start)
        values[start:start + n] = f(resample(x, n, gen).reshape(n, -1))
    tail = 100 * (1 - confidence) / 2
    low, high = np.percentile(values, [tail, 100 - tail])
    return Interval(float(f(x.reshape(1, -1))[0]), float(low), float(high))


def _episode_vector(name: str, x, n_episodes: int) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim == 0:
        a = np.full(n_episodes, float(a))
    if a.shape != (n_episodes,):
        raise ValueError(
            f"{name} must hold one value per test episode, shape ({n_episodes},) like the columns of "
            f"returns; got shape {a.shape}"
        )
    return _finite(name, a)


def _check_seeds(episode_seeds, reference_seeds, n_episodes: int) -> None:
    """The policy's and the reference's episodes must be the same episodes, in the same order."""
    if episode_seeds is None and reference_seeds is None:
        return
    if episode_seeds is None or reference_seeds is None:
        raise ValueError("give both episode_seeds and reference_seeds (to check the pairing) or neither")
    ours, theirs = list(episode_seeds), list(reference_seeds)
    for name, s in (("episode_seeds", ours), ("reference_seeds", theirs)):
        if len(s) != n_episodes:
            raise ValueError(f"{name} has {len(s)} seeds but returns has {n_episodes} episodes (columns)")
        if len(set(s)) != len(s):
            raise ValueError(f"{name} repeats an episode: {s}")
    diff = [j for j, (a, b) in enumerate(zip(ours, theirs, strict=True)) if a != b]
    if diff:
        j = diff[0]
        raise ValueError(
            f"the policy and the reference were not run on the same episodes: {len(diff)} column(s) "
            f"differ, the first is column {j} (policy seed {ours[j]}, reference seed {theirs[j]})"
        )


def summarize(
    returns,
    reference_returns,
    score_one,
    *,
    costs=None,
    metrics: Mapping[str, object] | None = None,
    episode_seeds: Sequence[int] | None = None,
    reference_seeds: Sequence[int] | None = None,
    reps: int = REPS,
    confidence: float = CONFIDENCE,
    seed: int = 0,
) -> dict:
    """The leaderboard's statistics of one (env, policy), with ``confidence`` intervals.

    Arguments (``n_runs`` training seeds, one row each; ``n_episodes`` test episodes, one
    column each, in the same order everywhere):

    - ``returns``: episode returns, shape (n_runs, n_episodes).
    - ``reference_returns``: the best classical controller's return on each of the same
      episodes, shape (n_episodes,): the score-0 reference ``R_0`` and the opponent of the
      probability of improvement.
    - ``score_one``: ``R_1``, the return that scores 1 (a scalar or one value per
      episode, above ``R_0`` on every episode).
    - ``costs``: optional episode costs (sum of ``info["cost"]``) or violation flags, shape
      (n_runs, n_episodes); an episode with cost > 0 is a violation.
    - ``metrics``: optional name -> (n_runs, n_episodes) array, e.g. ``{"ise": ...,
      "ice": ...}``; each gets its mean and IQM.
    - ``episode_seeds``, ``reference_seeds``: optional reset seeds of the columns of
      ``returns`` and ``reference_returns``; when given they must be equal, so the pairing
      of the score and of the probability of improvement is checked, not assumed.
    - ``reps``, ``confidence``, ``seed``: bootstrap samples, coverage, and the seed every
      statistic's resampling starts from.

    Returns a dict of floats and ``[low, high]`` lists: ``n_train_seeds``, ``n_episodes``,
    ``bootstrap`` (``"runs"``, or ``"episodes"`` for a single run: see the module
    docstring), ``reps``, ``confidence``; ``reward_mean``, ``reward_mean_ci``,
    ``reward_iqm``, ``reward_iqm_ci``; the same four for every metric (``ise_mean``, ...,
    ``ice_iqm_ci``) and for the normalised score (``score_mean``, ..., ``score_iqm_ci``);
    ``violation_rate`` and ``violation_rate_ci`` (with ``costs``); ``p_improve`` and
    ``p_improve_ci``.
    """
    reps, confidence = _check_reps(reps), _check_confidence(confidence)
    _generator(seed)  # a bad seed fails here, before any work
    r = _matrix("returns", returns)
    n_runs, n_episodes = r.shape
    r0 = _episode_vector("reference_returns", reference_returns, n_episodes)
    r1 = _episode_vector("score_one", score_one, n_episodes)
    _check_seeds(episode_seeds, reference_seeds, n_episodes)
    span = r1 - r0
    low = np.flatnonzero(span <= 0)
    if low.size:
        j = low[0]
        raise ValueError(
            f"score_one (R_1) must be above the best classical return (R_0) on every episode, so that "
            f"score 1 is better than score 0; it is not on {low.size} episode(s), the first is column {j} "
            f"(R_1 = {r1[j]}, R_0 = {r0[j]})"
        )
    others = {}
    if costs is not None:
        others["costs"] = _matrix("costs", costs)
    for name, m in (metrics or {}).items():
        others[name] = _matrix(f"metrics[{name!r}]", m)
    for name, m in others.items():
        if m.shape != r.shape:
            raise ValueError(
                f"{name} has shape {m.shape} but returns has {r.shape}: every input needs the same runs "
                f"and test episodes"
            )

    out: dict = {"n_train_seeds": n_runs, "n_episodes": n_episodes,
                 "bootstrap": "episodes" if n_runs == 1 else "runs", "reps": reps,
                 "confidence": confidence}

    def put(key: str, x: np.ndarray, statistic: str) -> None:
        iv = bootstrap_interval(x, statistic, reps, confidence, rng=seed)
        out[key], out[f"{key}_ci"] = iv.estimate, iv.ci

    for key, x in (("reward", r), *((k, v) for k, v in others.items() if k != "costs"),
                   ("score", (r - r0) / span)):
        put(f"{key}_mean", x, "mean")
        put(f"{key}_iqm", x, "iqm")
    if "costs" in others:
        put("violation_rate", (others["costs"] > 0).astype(float), "mean")
    put("p_improve", (r > r0).astype(float) + 0.5 * (r == r0), "mean")
    return out
