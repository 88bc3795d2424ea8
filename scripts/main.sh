#!/usr/bin/env bash
# The main job: evaluate every scenario's classical baselines and every published residual
# agent, then print the leaderboard (reward against integral control effort) and plot it.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
. scripts/setup.sh
OUT=${OUT:-runs/leaderboard}
EPISODES=${EPISODES:-3}
rm -f "$OUT/results.jsonl"
fo-envs list
# each registered env with each of its classical controllers
python -c 'import fo_envs; [print(i, c) for i, s in fo_envs.ENVS.items() for c in s.controllers]' |
while read -r env_id controller; do
  fo-envs eval "$env_id" --policy "$controller" --episodes "$EPISODES" --out "$OUT"
done
# every published agent: a model beside its JSON sidecar (which records its env and command)
for sidecar in results/agents/*/*.json; do
  [ -e "$sidecar" ] || continue
  env_id=$(python -c 'import json, sys; print(json.load(open(sys.argv[1]))["env_id"])' "$sidecar")
  fo-envs eval "$env_id" --policy "${sidecar%.json}.zip" --episodes "$EPISODES" --out "$OUT"
done
fo-envs leaderboard "$OUT" --plot
