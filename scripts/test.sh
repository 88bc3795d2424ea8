#!/usr/bin/env bash
# Set up (if needed) and run the whole test suite, slow tests included, plus the linter.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
. scripts/setup.sh
ruff check .
# every core (pytest-xdist); a file's tests stay in one worker (--dist loadfile), so module
# fixtures and the Ray tests' one cluster are set up once
python -m pytest -q -n auto --dist loadfile "$@"
