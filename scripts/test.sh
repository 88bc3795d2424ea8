#!/usr/bin/env bash
# Set up (if needed) and run the whole test suite, slow tests included, plus the linter.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
. scripts/setup.sh
ruff check .
python -m pytest -q "$@"
