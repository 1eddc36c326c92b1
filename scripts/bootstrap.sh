#!/usr/bin/env bash
# Create .venv (Python 3.11) and install ncs_ltl with every dependency from the package index.
# The install is a snapshot of the tree (not editable: the ament index and lib/ncs_ltl are installed as colcon
# would), so it is redone whenever a file that goes into it changed; an unchanged tree skips it.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
  .venv/bin/python -m pip install --quiet --upgrade pip
fi
stamp=.venv/.ncs_ltl-tree.sha256
tree=$(find ncs_ltl config foxglove launch resource scripts security setup.py setup.cfg package.xml LICENSE \
         -type f -not -path '*/__pycache__/*' -print0 | LC_ALL=C sort -z | xargs -0 sha256sum | sha256sum)
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$tree" ]; then
  exit 0
fi
rm -f "$stamp"
.venv/bin/python -m pip install --quiet '.[ros,test]'
echo "$tree" > "$stamp"
