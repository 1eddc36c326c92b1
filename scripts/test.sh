#!/usr/bin/env bash
# Set-up command 2: install everything, then run the test suite.
# The test files run side by side on three workers (pytest-xdist; a file's tests stay together, so its
# module fixtures are built once); pass -n 0 to run them one after another.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/bootstrap.sh
exec .venv/bin/python -m pytest -q -n 3 --dist loadfile "$@"
