# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""``ncs-ltl abstract SCENARIO -o FILE``: build the transition system (tubes) and save it.

A progress bar runs on stderr while the abstraction is built; then a table with
one row per transition (pair, L, eps_0, D.1, D.2, time) and the totals goes to
stdout.

Pairs are computed in parallel: ``--workers N`` processes (default: every core)
in a process pool; ``--engine dask`` runs them on a Dask ``LocalCluster`` of N
workers instead, and ``--scheduler tcp://host:8786`` on an existing Dask cluster
(it implies ``--engine dask``). The file is the same whatever the choice.
Nothing is written unless the build completes (the file is written to a
temporary name and renamed).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..abstraction.system import Abstraction


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", type=Path, help="scenario YAML file (e.g. config/paper_example.yaml)")
    parser.add_argument("-o", "--output", type=Path, required=True, help="abstraction file to write (JSON)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="worker processes for the pairs (default: every core)")
    parser.add_argument("--engine", choices=("process", "dask"), default="process",
                        help="process pool (default) or Dask (a LocalCluster unless --scheduler is given)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="Dask scheduler address, e.g. tcp://host:8786 (implies --engine dask)")


def run(args: argparse.Namespace) -> int:
    from ..abstraction.build import build_abstraction
    from ..abstraction.system import save_abstraction
    from ..config import load_scenario
    from ..errors import ClusterError

    if args.workers is not None and args.workers < 1:
        raise ClusterError(f"--workers: must be at least 1, got {args.workers}")
    scenario = load_scenario(args.scenario)
    bar = None
    if not args.no_progress:
        from tqdm import tqdm

        bar = tqdm(total=1, desc="abstraction", unit="step", file=sys.stderr, leave=False, dynamic_ncols=True)

    def progress(done: int, total: int, label: str) -> None:
        if bar is not None:
            bar.total = total
            bar.set_postfix_str(label, refresh=False)
            bar.update(done - bar.n)

    try:
        ab = build_abstraction(scenario, progress=progress, workers=args.workers, engine=args.engine,
                               scheduler=args.scheduler)
    finally:
        if bar is not None:
            bar.close()
    path = save_abstraction(ab, args.output)
    print(format_table(ab))
    print(f"wrote {path}")
    return 0


def format_table(ab: Abstraction) -> str:
    """The transition table: pair, L, eps_0, D.1, D.2, time; missing transitions with their reason; totals.

    A pair's time is its own work (route, nominal QP, LPs, checks) in the worker
    that computed it; with several workers the pairs' times add up to more than
    the whole build.
    """
    rows = [("pair", "L", "eps_0", "D.1", "D.2", "time [s]", "note")]

    def yes(flag: object) -> str:
        return "yes" if flag else "no"

    for t in ab.transitions.values():
        c = t.checks
        eps0 = "-" if not t.samples else f"{min(float(s.eps[0]) for s in t.samples):.3f}"
        note = t.reason or (f"{len(t.samples)} samples" if len(t.samples) > 1 else "")
        rows.append((f"{t.source}->{t.target}", str(t.L) if t.exists else "-", eps0,
                     yes(c.get("D1")), yes(c.get("D2")), f"{t.time_s:.3f}", note))
    for s in ab.self_loops.values():
        note = (f"self-loop (inner stay set, eps {s.eps:.3f})" if s.exists and s.center is not None
                else "self-loop (invariant)" if s.exists else f"no self-loop: {s.reason}")
        rows.append((f"{s.region}->{s.region}", "-", "-", "-", "-", "-", note))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(r, widths)).rstrip() for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    n_pairs = sum(t.exists for t in ab.transitions.values())
    n_loops = sum(s.exists for s in ab.self_loops.values())
    pair_time = sum(t.time_s for t in ab.transitions.values())
    lines.append("")
    lines.append(
        f"states: {len(ab.states)}  transitions: {n_pairs + n_loops} "
        f"({n_pairs} of {len(ab.transitions)} pairs, {n_loops} of {len(ab.self_loops)} self-loops)  "
        f"pairs: {pair_time:.3f} s  total build: {ab.build_time_s:.3f} s")
    return "\n".join(lines)
