#!/usr/bin/env bash
# The main job: evaluate the classical baselines and the published residual agent on every
# scenario, then print the leaderboard (reward against integral control effort) and plot it.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
. scripts/setup.sh
OUT=${OUT:-runs/leaderboard}
rm -f "$OUT/results.jsonl"
fo-envs list
for policy in kd kdhd khd; do
  fo-envs eval fo_envs/ScaraTracking-v0 --policy "$policy" --episodes 3 --out "$OUT"
done
# every published agent: a model beside its JSON sidecar (which records its env and command)
for sidecar in results/agents/*/*.json; do
  [ -e "$sidecar" ] || continue
  fo-envs eval fo_envs/ScaraTracking-v0 --policy "${sidecar%.json}.zip" --episodes 3 --out "$OUT"
done
fo-envs leaderboard "$OUT" --plot
