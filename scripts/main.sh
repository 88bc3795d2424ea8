#!/usr/bin/env bash
# The main job: evaluate every scenario's classical baselines and every published residual agent,
# then print the leaderboards (intervals, normalised score) and plot them. Training is not part
# of it. Two sets of boards, each written by a process pool over (env, policy) jobs using every
# core (`python -m baselines PLAN --out DIR`, progress one line per job):
# * $OUT (default runs/leaderboard): the paper-case boards, `baselines.runner.published_plan`:
#   each env with each classical controller under the defaults (the paper's case), then each agent
#   in results/agents/*/ (a model .zip beside its JSON sidecar) under its training conditions
#   beside its base controller, or on the boards its boards.json lists. `OUT=results/leaderboard`
#   rebuilds the published ones (tests/baselines/test_published.py).
# * $OUT_BENCH (default runs/benchmark): the benchmark boards, `baselines.runner.benchmark_plan`:
#   each env's classical controllers and each published benchmark agent
#   (results/agents/<env name>/<algo>/seed<k>/, every training seed) with task="benchmark" on the
#   20 test seeds. `OUT_BENCH=results/benchmark` rebuilds the published ones
#   (tests/baselines/test_benchmark_published.py). docs/benchmark.md says what they measure.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
. scripts/setup.sh
OUT=${OUT:-runs/leaderboard}
OUT_BENCH=${OUT_BENCH:-runs/benchmark}
EPISODES=${EPISODES:-3}
JOBS=${JOBS:-$(nproc)}
fo-envs list
for dir in "$OUT" "$OUT_BENCH"; do  # each directory holds this run only
  mkdir -p "$dir"
  rm -f "$dir/results.jsonl" "$dir"/leaderboard_*.png "$dir"/tradeoff_*.png "$dir/summary.png"
done
python -m baselines paper --out "$OUT" --episodes "$EPISODES" --jobs "$JOBS"
fo-envs leaderboard "$OUT" --plot
python -m baselines benchmark --out "$OUT_BENCH" --jobs "$JOBS"
fo-envs leaderboard "$OUT_BENCH" --plot
