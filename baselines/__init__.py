"""Baseline policies, the evaluation runner, results and leaderboards.

``baselines.policies.make_policy`` builds a policy (classical controller, ``zero``,
``random`` or a trained SB3 model) with SB3's ``predict`` interface;
``baselines.runner.evaluate`` scores it into JSON lines;
``baselines.leaderboard.leaderboard`` turns those into tables and plots.
"""

from baselines.policies import PolicyPredictor, make_policy
from baselines.runner import evaluate

__all__ = ["PolicyPredictor", "evaluate", "make_policy"]
