#!/usr/bin/env bash
# The training run behind the leaderboard row "SAC residual on PDD^1/2" on the ISO path
# (fo_envs/ScaraIsoPath-v0, inverse-Jacobian scheme, gain set f, 0.25 m/s), then its
# evaluation into results/leaderboard. The per-step reward here is about -2e-4 (the
# SCARA-like arm's is -3e-3), hence --reward-scale 1000.
#
#   scripts/train_rrpr_residual.sh                                 # train + evaluate
#   STEPS=2000 OUT=/tmp/rrpr_smoke scripts/train_rrpr_residual.sh   # smoke run
set -euo pipefail
cd "$(dirname "$0")/.."

STEPS="${STEPS:-60000}"
SEED="${SEED:-0}"
OUT="${OUT:-results/agents/rrpr_iso_pdd_sac}"
LEADERBOARD="${LEADERBOARD:-results/leaderboard}"

fo-envs train fo_envs/ScaraIsoPath-v0 --algo sac --base pdd --steps "$STEPS" --seed "$SEED" \
    --out "$OUT" --eval-freq 11660 --reward-scale 1000

fo-envs eval fo_envs/ScaraIsoPath-v0 --policy "$OUT/ScaraIsoPath-v0_pdd_sac_seed${SEED}.zip" \
    --episodes 3 --out "$LEADERBOARD"
