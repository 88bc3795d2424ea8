"""``python -m baselines {paper,benchmark} --out DIR [--jobs N] [--episodes N]``: run a plan of
published boards (``baselines.runner.main``; what scripts/main.sh calls)."""

from baselines.runner import main

if __name__ == "__main__":  # the pool's worker processes import this module too
    raise SystemExit(main())
