#!/usr/bin/env bash
# The main job: evaluate every scenario's classical baselines and every published residual
# agent, then print the leaderboard (reward against integral control effort) and plot it.
# It is the one producer of the published boards: `OUT=results/leaderboard bash scripts/main.sh`
# rebuilds results/leaderboard exactly (tests/baselines/test_published.py checks that the rows
# there are the rows this job writes, and that they re-evaluate to the same numbers).
# The evaluations are `baselines.runner.published_plan`: each env with each classical controller
# under the defaults (the paper's case), then each agent in results/agents/*/ (a model .zip beside
# its JSON sidecar) under its training conditions beside its base controller, or on the boards
# its boards.json lists.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
. scripts/setup.sh
OUT=${OUT:-runs/leaderboard}
EPISODES=${EPISODES:-3}
mkdir -p "$OUT"
rm -f "$OUT/results.jsonl" "$OUT"/leaderboard_*.png  # the directory holds this run only
fo-envs list
python - "$OUT" "$EPISODES" <<'PY'
import shlex, subprocess, sys

from baselines.runner import plan_command, published_plan

out, episodes = sys.argv[1], int(sys.argv[2])
for item in published_plan("results/agents", episodes=episodes):
    cmd = plan_command(item, out)
    print("+", shlex.join(cmd), flush=True)
    subprocess.run(cmd, check=True)
PY
fo-envs leaderboard "$OUT" --plot
