#!/usr/bin/env bash
# Set-up command 1: install everything, then run the main job on the built-in example.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/bootstrap.sh
exec .venv/bin/ncs-ltl demo --out out/demo "$@"
