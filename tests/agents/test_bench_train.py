"""agents.bench_train: the timed gradient step is SB3's own, and every variant keeps the recipe's
update-to-data ratio (so steps/s compare like with like). No speed is asserted."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch  # noqa: E402

from agents.bench_train import (  # noqa: E402
    CEILING_ENV,
    PARTS,
    VARIANTS,
    _measure,
    build_learner,
    compare,
    make_bench_env,
    recipe_hyperparameters,
    timed_gradient_step,
)

ENV_ID = "fo_envs/InertialAxis-v0"


def _model():
    hp, _ = recipe_hyperparameters(ENV_ID)
    hp = {**hp, "learning_starts": 300, "batch_size": 64, "reward_scale": 1.0}
    model = build_learner(make_bench_env(CEILING_ENV, {}, 1.0), hp, seed=3)
    model.learn(310)  # 10 gradient steps past learning_starts: the optimisers have state
    return model


def test_timed_gradient_step_is_sb3s_train():
    a, b = _model(), _model()
    for p, q in zip(a.policy.parameters(), b.policy.parameters(), strict=True):
        assert torch.equal(p, q)
    times: dict[str, float] = {}
    for step in range(3):
        np.random.seed(step)  # the replay buffer samples with numpy's global generator
        torch.manual_seed(step)  # the actor samples its actions with torch's
        a.train(1, a.batch_size)
        np.random.seed(step)
        torch.manual_seed(step)
        timed_gradient_step(b, times)
    for (name, p), q in zip(a.policy.named_parameters(), b.policy.parameters(), strict=True):
        assert torch.equal(p, q), name
    assert torch.equal(a.log_ent_coef, b.log_ent_coef)
    assert a._n_updates == b._n_updates
    assert set(times) == set(PARTS) and all(v > 0 for v in times.values())


def test_measure_counts_gradient_steps_per_transition():
    hp, _ = recipe_hyperparameters(ENV_ID)
    hp = {**hp, "learning_starts": 100, "reward_scale": 1.0, "batch_size": 32}
    job = {"env_id": CEILING_ENV, "env_kwargs": {}, "hp": hp, "steps": 40, "warmup": 4}
    for name in ("recipe", "n_envs2", "train_freq8"):
        v = VARIANTS[name]
        r = _measure({**job, "hp_override": v.get("hp", {}), **{k: v[k] for k in ("n_envs",) if k in v}})
        assert r["gradient_steps"] == 20, name  # the recipe's one gradient step per 2 transitions
        assert r["steps_per_s"] > 0 and 0 < r["train_share"] < 1


def test_compare_rejects_unknown_variant_and_needs_a_recipe():
    with pytest.raises(ValueError, match="unknown variants.*valid: recipe"):
        compare([ENV_ID], ["recipe", "fast"])
    with pytest.raises(ValueError, match="at least one fo_envs id"):
        compare([CEILING_ENV], ["recipe"])
