#!/usr/bin/env bash
# The training run behind the leaderboard row "SAC residual on KDHDc, in contact"
# (fo_envs/PuuContact-v0, case="contact"), then its evaluation into results/leaderboard.
# The per-step reward here is about -0.4 (the SCARA's is -3e-3), hence --reward-scale 1.
#
#   scripts/train_puu_residual.sh                                  # train + evaluate
#   STEPS=2000 OUT=/tmp/puu_smoke scripts/train_puu_residual.sh    # smoke run
set -euo pipefail
cd "$(dirname "$0")/.."

STEPS="${STEPS:-60000}"
SEED="${SEED:-0}"
OUT="${OUT:-results/agents/puu_contact_kdhdc_sac}"
LEADERBOARD="${LEADERBOARD:-results/leaderboard}"

fo-envs train fo_envs/PuuContact-v0 --algo sac --base kdhdc --steps "$STEPS" --seed "$SEED" \
    --out "$OUT" --eval-freq 14000 --reward-scale 1 --env-kwarg case=contact

fo-envs eval fo_envs/PuuContact-v0 --policy "$OUT/PuuContact-v0_kdhdc_sac_seed${SEED}.zip" \
    --episodes 3 --out "$LEADERBOARD"
