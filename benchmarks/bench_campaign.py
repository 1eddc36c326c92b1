# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Benchmark of the campaign (issue 9 item 6): the engines, a campaign of 10,000 runs, the hostile models.

Measures runs per second on each engine, a campaign of 10,000 runs, and what the hostile disturbance models
cost against ``adversarial``.

Prints three tables, all on the example (``config/paper_example.yaml``, its
abstraction built once; plans by the default cost), the default campaign
(formulas phi1, phi2, phi3; disturbance models uniform, vertices, adversarial,
blocking, slack, lookahead; the paper's packets; random starts in the initial
region; run lengths of 2 whole laps besides the first, unfinished one, or 400
steps in a final stay; every run checked by ``verify_run`` and its ``w_k``
re-derived against W):

1. **engines**: the same campaign of ``--engine-runs`` runs (default 600) in
   one process, on the process pool of 2 workers (the default engine) and on a
   Dask ``LocalCluster`` of 2 workers (its start included, and given apart),
   each ``--repeats`` times in turn, the best kept: wall time, runs per second,
   the speed-up over one process, the processor time of all workers, and
   whether the figures are those of one process, run for run;
2. **10,000 runs** on the default engine: wall time and runs per second
   against the issue's target (at most 10 minutes on this machine), the
   processor time of all workers (and over the workers: the wall time on cores
   of their own), the violations summed over every run (must be 0), then the
   campaign's summary table as ``ncs-ltl campaign`` prints it;
3. **hostile models**: from the 10,000 runs, each model's mean transmissions
   per lap (final stay: sends per 100 steps in the stay) against
   ``adversarial``'s; then the issue's case, phi1 on the hop-shortest plan over
   the paper's window k in [0, 800] from the scenario's x0: sends under each
   model, max over ``--window-seeds`` seeds (the issue saw 310 for a hostile
   tester's models against 303 for ``adversarial``, on the tubes of the time).

Usage::

    .venv/bin/python benchmarks/bench_campaign.py [--runs 10000] [--engine-runs 600] [--no-engines]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the working tree, not an installed copy

from ncs_ltl.abstraction.build import build_abstraction  # noqa: E402
from ncs_ltl.config import load_scenario  # noqa: E402
from ncs_ltl.planning import plan  # noqa: E402
from ncs_ltl.simulation import PAPER_FORMULAS, simulate, verify_run  # noqa: E402
from ncs_ltl.simulation.campaign import (DEFAULT_DISTURBANCES, format_campaign_table, plan_campaign,  # noqa: E402
                                         run_campaign, summarize_campaign)
from ncs_ltl.simulation.tables import aligned  # noqa: E402

TARGET_S = 600.0


def _timed(camp, kwargs):
    """``(result, wall)``; a Dask LocalCluster's start counts in the wall time (and is returned apart)."""
    if kwargs.get("engine") != "dask":
        res = run_campaign(camp, **kwargs)
        return res, res.wall_time_s, 0.0
    from ncs_ltl.parallel_runs import dask_client

    t0 = time.perf_counter()
    client, cluster = dask_client(None, kwargs["workers"])
    start = time.perf_counter() - t0
    try:
        res = run_campaign(camp, client=client, workers=kwargs["workers"])
    finally:
        client.close()
        cluster.close()
    return res, res.wall_time_s + start, start


def engines_table(sc, ab, runs: int, repeats: int) -> str:
    """Each engine ``repeats`` times, the engines in turn (the machine's load changes as it goes); the best time."""
    camp = plan_campaign(sc, ab, list(PAPER_FORMULAS), runs)
    engines = [("in this process", {"workers": 1}), ("process pool (default)", {"workers": 2}),
               ("Dask LocalCluster", {"workers": 2, "engine": "dask"})]
    best: dict[str, tuple] = {}
    for _ in range(repeats):
        for label, kwargs in engines:
            res, wall, start = _timed(camp, kwargs)
            if label not in best or wall < best[label][1]:
                best[label] = (res, wall, start)
    base, base_wall, _ = best["in this process"]
    rows = []
    for label, _ in engines:
        res, wall, start = best[label]
        extra = f" (cluster start {start:.1f} s)" if start else ""
        rows.append([label + extra, str(res.workers), str(len(res.runs)), str(res.chunks), f"{wall:.1f}",
                     f"{len(res.runs) / wall:.2f}", f"{base_wall / wall:.2f}x", f"{res.cpu_time_s:.1f}",
                     "yes" if res.runs == base.runs else "NO", str(res.violations)])
    head = ["engine", "workers", "runs", "chunks", f"wall [s], best of {repeats}", "runs/s", "speed-up",
            "CPU [s]", "same figures", "violations"]
    return aligned(head, rows, left=1)


def window_table(sc, ab, seeds: int) -> str:
    p = plan(ab, PAPER_FORMULAS["phi1"], "hops")
    rows = []
    for kind in ("adversarial", "blocking", "slack", "lookahead"):
        sends, ok = [], True
        for seed in range(seeds):
            r = simulate(sc, ab, p, 800, kind, seed)
            ok = ok and verify_run(sc, ab, p, PAPER_FORMULAS["phi1"], r.states).ok and r.outside_packets == 0
            sends.append(r.transmissions)
        rows.append([kind, p.word(), str(seeds), f"{min(sends)}/{max(sends)}", "yes" if ok else "NO"])
    return aligned(["disturbance", "plan (hops)", "seeds", "tx[0,800] min/max", "checked OK"], rows, left=2)


def hostile_table(rows) -> str:
    body = []
    for r in rows:
        if r.disturbance in ("uniform", "vertices"):
            continue
        mean = r.tx_per_lap_mean if r.kind == "laps" else r.stay_rate_mean
        what = "tx per lap" if r.kind == "laps" else "tx per 100 steps in the stay"
        body.append([r.name, r.word, r.disturbance, what, f"{mean:.1f}" if mean is not None else "-",
                     "-" if r.vs_adversarial is None else f"{100 * (r.vs_adversarial - 1):+.2f}%",
                     str(r.violations)])
    return aligned(["formula", "plan", "disturbance", "figure", "mean", "vs adversarial", "violations"], body, left=4)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10_000)
    ap.add_argument("--engine-runs", type=int, default=600)
    ap.add_argument("--window-seeds", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=3, help="runs of each engine in table 1 (the best is kept)")
    ap.add_argument("--no-engines", action="store_true")
    args = ap.parse_args(argv)

    sc = load_scenario(ROOT / "config" / "paper_example.yaml")
    ab = build_abstraction(sc)
    print(f"example: {len(ab.states)} regions; default campaign: {', '.join(PAPER_FORMULAS)} x "
          f"{', '.join(DEFAULT_DISTURBANCES)}, the paper's packets, random starts (machine shared: times are upper "
          "bounds)\n")
    if not args.no_engines:
        print(f"1. engines, {args.engine_runs} runs:")
        print(engines_table(sc, ab, args.engine_runs, args.repeats))
        print()
    camp = plan_campaign(sc, ab, list(PAPER_FORMULAS), args.runs)
    lengths = ", ".join(f"{p.name} {p.steps} steps ({p.laps} whole laps)" if p.laps is not None else
                        f"{p.name} {p.steps} steps ({p.stay_steps} in the stay)" for p in camp.plans.values())
    load0 = os.getloadavg()[0]
    res = run_campaign(camp, progress=None)
    load1 = os.getloadavg()[0]
    verdict = "ok" if res.wall_time_s <= TARGET_S and res.violations == 0 else "MISSED"
    print(f"2. {len(res.runs)} runs on the default engine ({res.engine}, {res.workers} workers, {res.chunks} chunks); "
          f"run lengths {lengths}; load average {load0:.1f} before, {load1:.1f} after:")
    print(aligned(["runs", "wall [s]", "runs/s", "CPU [s], all workers", "CPU per run [ms]", "CPU / workers [s]",
                   "violations", "target"],
                  [[str(len(res.runs)), f"{res.wall_time_s:.1f}", f"{res.runs_per_s:.2f}", f"{res.cpu_time_s:.1f}",
                    f"{1e3 * res.cpu_time_s / len(res.runs):.1f}", f"{res.cpu_time_s / res.workers:.1f}",
                    str(res.violations), f"<= {TARGET_S:.0f} s, 0 violations: {verdict}"]], left=0))
    print("   (CPU / workers: the wall time the same runs need when every worker has a core to itself)")
    rows = summarize_campaign(camp, res.runs)
    print()
    print(format_campaign_table(rows))
    print()
    print("3. hostile models against adversarial (from the runs of table 2):")
    print(hostile_table(rows))
    print()
    print(f"   the issue's case: phi1, hop-shortest plan, k in [0, 800], from x0, {args.window_seeds} seeds:")
    print(window_table(sc, ab, args.window_seeds))
    return 0 if res.violations == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
