#!/usr/bin/env bash
# The training run behind the published leaderboard row "SAC residual on KDHD"
# (fo_envs/ScaraTracking-v0), then its 5-episode evaluation into results/leaderboard.
#
# The committed model results/agents/scara_kdhd_sac/ScaraTracking-v0_kdhd_sac_seed0.{zip,json}
# came from exactly this command (see the sidecar's "command", "git_commit", "versions").
# About 30-45 min on a shared 2-core machine (torch runs with 1 thread): 35-55 steps/s.
#
#   scripts/train_scara_residual.sh            # train + evaluate
#   STEPS=2000 OUT=/tmp/scara_smoke scripts/train_scara_residual.sh   # smoke run
set -euo pipefail
cd "$(dirname "$0")/.."

STEPS="${STEPS:-90000}"
SEED="${SEED:-0}"
OUT="${OUT:-results/agents/scara_kdhd_sac}"
LEADERBOARD="${LEADERBOARD:-results/leaderboard}"

fo-envs train fo_envs/ScaraTracking-v0 --algo sac --base kdhd --steps "$STEPS" --seed "$SEED" \
    --out "$OUT" --eval-freq 20000

fo-envs eval fo_envs/ScaraTracking-v0 --policy "$OUT/ScaraTracking-v0_kdhd_sac_seed${SEED}.zip" \
    --episodes 5 --out "$LEADERBOARD"
