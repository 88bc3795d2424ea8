"""Training feedback between episode ends.

SB3 logs ``rollout/ep_rew_mean`` only when episodes end (every 4 episodes for SAC/TD3),
and a SCARA episode is 3120 steps, so a short run prints no reward at all.
:class:`RewardLogCallback` writes, every ``log_every`` steps, to the model's SB3 logger
(stdout and ``log.txt`` as a table, ``progress.csv`` and TensorBoard as numbers):

* ``progress/reward_per_step``: the mean of the env's own reward over those steps (the
  learner's reward divided by ``reward_scale``, so it is comparable with evaluations);
* ``progress/ep_return_mean`` and ``progress/episodes``: the mean return of all episodes
  finished so far (the Monitor's raw ``info["episode"]["r"]``) and their number;
* ``time/elapsed`` and ``time/eta`` (h:mm:ss, in the table) and ``time/elapsed_s``,
  ``time/eta_s`` (seconds, in the csv and TensorBoard).

:class:`ValidationCallback` evaluates the policy on the validation seeds every ``eval_freq``
steps and at the end, and restores the checkpoint the selection rule picks.
"""

from __future__ import annotations

import datetime
import time

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

#: table-only and numbers-only outputs of the SB3 logger
_TEXT_ONLY = ("csv", "tensorboard", "json")
_NUMBERS_ONLY = ("stdout", "log")


def _hms(seconds: float) -> str:
    return str(datetime.timedelta(seconds=round(seconds)))


class RewardLogCallback(BaseCallback):
    """Log the env's mean reward per step, the mean episode return so far, elapsed time and ETA.

    ``log_every`` (steps, > 0) sets the cadence; a last line is written at the end of
    training if the run did not end on a multiple. ``reward_scale`` is the factor the
    learner's reward was multiplied by (``agents.train.make_env``); it is divided out.
    """

    def __init__(self, log_every: int = 1000, reward_scale: float = 1.0):
        super().__init__(verbose=0)
        if isinstance(log_every, bool) or not isinstance(log_every, (int, np.integer)) or log_every <= 0:
            raise ValueError(f"log_every must be a positive integer (steps), got {log_every!r}")
        if not (np.isfinite(reward_scale) and reward_scale > 0):
            raise ValueError(f"reward_scale must be finite and > 0, got {reward_scale!r}")
        self.log_every = int(log_every)
        self.reward_scale = float(reward_scale)

    def _on_training_start(self) -> None:
        self._t0 = time.monotonic()
        self._start = self.num_timesteps
        self._total = int(self.locals["total_timesteps"])  # learn()'s target, in model.num_timesteps
        self._window_sum = 0.0
        self._window_n = 0
        self._returns: list[float] = []

    def _on_step(self) -> bool:
        rewards = np.asarray(self.locals["rewards"], dtype=np.float64) / self.reward_scale
        self._window_sum += float(rewards.sum())
        self._window_n += rewards.size
        for info in self.locals.get("infos", ()):
            if "episode" in info:  # written by Monitor at an episode's end, unscaled
                self._returns.append(float(info["episode"]["r"]))
        previous = self.num_timesteps - rewards.size
        if self.num_timesteps // self.log_every > previous // self.log_every:
            self._log()
        return True

    def _on_training_end(self) -> None:
        if self._window_n:
            self._log()

    def _log(self) -> None:
        elapsed = time.monotonic() - self._t0
        done = self.num_timesteps - self._start
        eta = elapsed / done * max(self._total - self.num_timesteps, 0) if done > 0 else float("nan")
        log = self.logger
        log.record("time/total_timesteps", self.num_timesteps)
        log.record("progress/reward_per_step", self._window_sum / self._window_n)
        log.record("progress/episodes", len(self._returns))
        if self._returns:
            log.record("progress/ep_return_mean", float(np.mean(self._returns)))
        log.record("time/elapsed", _hms(elapsed), exclude=_TEXT_ONLY)
        log.record("time/eta", _hms(eta) if np.isfinite(eta) else "n/a", exclude=_TEXT_ONLY)
        log.record("time/elapsed_s", round(elapsed, 2), exclude=_NUMBERS_ONLY)
        log.record("time/eta_s", round(eta, 2), exclude=_NUMBERS_ONLY)
        log.dump(self.num_timesteps)
        self._window_sum, self._window_n = 0.0, 0


def _policy_weights(model):
    """A copy of the policy's weights: torch's ``state_dict``, or SBX's (immutable) JAX train states."""
    import copy

    from agents import sbx_sac

    if sbx_sac.is_sbx_model(model):
        return sbx_sac.get_weights(model)
    return copy.deepcopy(model.policy.state_dict())


def _set_policy_weights(model, weights) -> None:
    from agents import sbx_sac

    if sbx_sac.is_sbx_model(model):
        sbx_sac.set_weights(model, weights)
    else:
        model.policy.load_state_dict(weights)


class ValidationCallback(BaseCallback):
    """Checkpoint selection on the validation episodes (the rule of :mod:`fo_envs.core.seeds`).

    Every ``eval_freq`` steps and once more at the end of training (unless the last
    evaluation was at that very step) the current policy plays the episodes
    ``reset(seed=s)`` for every ``s`` in ``seeds`` (validation seeds only, checked),
    deterministically, in ``eval_env`` (the env's own reward, not the learner's scaled one).
    Each evaluation keeps a copy of the policy's weights; :meth:`restore_selected` loads the
    checkpoint :func:`~fo_envs.core.seeds.select_checkpoint` picks into the model and
    :meth:`record` says which and why. ``validation/mean_return`` goes to the SB3 logger.
    """

    def __init__(self, eval_env, eval_freq: int | None, seeds):
        super().__init__(verbose=0)
        from fo_envs.core.seeds import assert_role

        bad_freq = (isinstance(eval_freq, bool) or not isinstance(eval_freq, (int, np.integer))
                    or eval_freq <= 0)
        if eval_freq is not None and bad_freq:
            raise ValueError(f"eval_freq must be None or a positive integer (steps), got {eval_freq!r}")
        self.seeds = [assert_role(s, "validation") for s in seeds]
        if not self.seeds:
            raise ValueError("ValidationCallback needs at least one validation seed")
        self.eval_env = eval_env
        self.eval_freq = None if eval_freq is None else int(eval_freq)
        self.checkpoints: list[dict] = []  # step, returns, mean_return (JSON-ready)
        self._weights: list[dict] = []

    def _on_step(self) -> bool:
        if self.eval_freq is not None:
            previous = self.num_timesteps - self.training_env.num_envs
            if self.num_timesteps // self.eval_freq > previous // self.eval_freq:
                self.evaluate()
        return True

    def _on_training_end(self) -> None:
        if not self.checkpoints or self.checkpoints[-1]["step"] != self.num_timesteps:
            self.evaluate()

    def evaluate(self) -> float:
        returns = []
        for seed in self.seeds:
            obs, _ = self.eval_env.reset(seed=seed)
            total, done = 0.0, False
            while not done:
                action, _ = self.model.predict(obs, deterministic=True)
                obs, reward, terminated, truncated, _ = self.eval_env.step(action)
                total += float(reward)
                done = terminated or truncated
            returns.append(total)
        mean = float(np.mean(returns))
        self.checkpoints.append({"step": int(self.num_timesteps), "mean_return": mean, "returns": returns})
        self._weights.append(_policy_weights(self.model))
        self.logger.record("validation/mean_return", mean)
        self.logger.record("validation/episodes", len(returns))
        return mean

    def selected_step(self) -> int:
        from fo_envs.core.seeds import select_checkpoint

        steps = [c["step"] for c in self.checkpoints]
        return select_checkpoint(steps, [c["mean_return"] for c in self.checkpoints])

    def restore_selected(self) -> int:
        """Load the selected checkpoint's weights into the model; return its step."""
        step = self.selected_step()
        index = [c["step"] for c in self.checkpoints].index(step)
        _set_policy_weights(self.model, self._weights[index])
        return step

    def record(self) -> dict:
        """The sidecar's ``validation`` entry: seeds, every checkpoint's returns, the choice and why."""
        step = self.selected_step()
        best = next(c for c in self.checkpoints if c["step"] == step)
        last = self.checkpoints[-1]
        n = len(self.seeds)
        why = (f"highest mean validation return ({best['mean_return']:.6g} over {n} episode{'s' * (n != 1)}) "
               f"of {len(self.checkpoints)} checkpoint{'s' * (len(self.checkpoints) != 1)}")
        if step != last["step"]:
            why += f"; the last one (step {last['step']}) had {last['mean_return']:.6g}"
        return {
            "seeds": self.seeds,
            "eval_freq": self.eval_freq,
            "rule": "fo_envs.core.seeds.select_checkpoint: highest mean validation return, the earliest "
                    "checkpoint on a tie; the last checkpoint is a candidate",
            "checkpoints": self.checkpoints,
            "selected_step": step,
            "why": why,
        }
