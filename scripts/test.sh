#!/usr/bin/env bash
# Set-up command 2: install everything, then run the test suite.
# The test files run side by side on three workers (pytest-xdist; a file's tests stay together, so its
# module fixtures are built once); pass -n 0 to run them one after another. The tests marked `alone`
# (kill -9 of DDS participants at random moments) run afterwards with nothing beside them: on two cores
# shared with two other test workers, Fast DDS's discovery of a restarted node was starved past a minute.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/bootstrap.sh
status=0
.venv/bin/python -m pytest -q -n 3 --dist loadfile -m "not alone" "$@" || status=$?
alone=0
.venv/bin/python -m pytest -q -m alone "$@" || alone=$?
if [ "$alone" -eq 5 ]; then alone=0; fi  # 5: nothing of the selection is marked alone
if [ "$status" -eq 5 ]; then status=0; fi
if [ "$status" -ne 0 ]; then exit "$status"; fi
exit "$alone"
