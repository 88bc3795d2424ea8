#!/usr/bin/env bash
# Set up a fresh machine for fo-envs: headless-rendering libraries, a virtualenv in .venv,
# the CPU build of PyTorch (pinned first, so no CUDA build is pulled), then the project with
# its train, dev and optional-engine extras (tensorboard, video, ray, zoo, jax, jit), so that their tests run.
# Sourced by scripts/main.sh and scripts/test.sh; safe to run again (it skips what is there).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

# MuJoCo renders headless through EGL (tests render rgb_array frames).
if ! ldconfig -p 2>/dev/null | grep -q 'libEGL.so.1'; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libegl1 libegl-mesa0 >/dev/null
  else
    echo "warning: libEGL not found; install libegl1 and libegl-mesa0 for rendering" >&2
  fi
fi

PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
# shellcheck disable=SC1091
. .venv/bin/activate
if ! python -c 'import torch, sys; sys.exit(0 if torch.__version__.startswith("2.13.0") else 1)' 2>/dev/null; then
  pip install -q --upgrade pip
  pip install -q torch==2.13.0
fi
# -c constraints.txt: the exact versions the published results were made with (see that file)
pip install -q -c constraints.txt -e '.[train,dev,tensorboard,video,ray,zoo,jax,jit]'
export MUJOCO_GL=${MUJOCO_GL:-egl}
