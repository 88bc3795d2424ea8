"""Learned residual agents (Stable-Baselines3) on top of the papers' classical controllers.

``agents.train.train`` trains one, ``agents.load.load_agent`` loads it back with
its JSON sidecar. Stable-Baselines3 and torch are the ``train`` extra; they are
imported lazily so ``import agents`` stays cheap.
"""

from agents.load import load_agent
from agents.train import ALGOS, train

__all__ = ["ALGOS", "load_agent", "train"]
