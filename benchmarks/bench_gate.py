# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Benchmark of the abstraction gate (issue 13): what loading a file costs, stage by stage.

Every reader of an abstraction file (each command, the controller and plant
nodes, the report) runs :func:`ncs_ltl.abstraction.validate.check_abstraction`:
the bounded JSON parse, the schema table, the stored scenario validated as a
scenario, and the certificate. This prints the median time of each stage over
``--repeat`` loads of the example's abstraction (built here), and of the whole
``load_abstraction``; the certificate's column is what running it at every load
costs, against trusting a stored hash (no target: the choice is argued in
``ncs_ltl/abstraction/validate.py``).

Usage::

    .venv/bin/python benchmarks/bench_gate.py [--repeat 10]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the working tree, not an installed copy

from ncs_ltl import safeio  # noqa: E402
from ncs_ltl.abstraction.build import build_abstraction  # noqa: E402
from ncs_ltl.abstraction.certificate import certify_dict  # noqa: E402
from ncs_ltl.abstraction.system import load_abstraction, save_abstraction  # noqa: E402
from ncs_ltl.abstraction.validate import SCHEMA, _check_object, _consistency  # noqa: E402
from ncs_ltl.config import load_scenario, scenario_from_dict  # noqa: E402
from ncs_ltl.errors import AbstractionError  # noqa: E402


def _median(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=10)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = save_abstraction(build_abstraction(load_scenario(ROOT / "config" / "paper_example.yaml")),
                                Path(tmp) / "example.json")
        size = path.stat().st_size
        doc = safeio.load_json(path, limit=safeio.MAX_ABSTRACTION_BYTES, error=AbstractionError)
        stages = {
            "parse (bounded JSON)": lambda: safeio.load_json(
                path, limit=safeio.MAX_ABSTRACTION_BYTES, error=AbstractionError),
            "schema + consistency": lambda: _consistency(_check_object(SCHEMA, doc, "", {})),
            "stored scenario": lambda: scenario_from_dict(doc["scenario"]),
            "certificate": lambda: certify_dict(doc),
            "load_abstraction (all)": lambda: load_abstraction(path),
        }
        got = {name: _median(fn, args.repeat) for name, fn in stages.items()}
    print(f"abstraction gate on the example ({size / 1024:.0f} KiB, {len(doc['transitions'])} pairs), "
          f"median of {args.repeat}")
    print(f"{'stage':<26} {'time [ms]':>10}")
    for name, t in got.items():
        print(f"{name:<26} {1e3 * t:>10.1f}")


if __name__ == "__main__":
    main()
