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
