# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""``ncs-ltl campaign <scenario.yaml> --runs N``: many closed-loop runs on every core, each checked, summarised.

Runs seeds x formulas x disturbance models (x packet strategies) on the
engine the abstraction uses (:mod:`ncs_ltl.parallel_runs`: a process pool on
every core by default, ``--workers N``; Dask with ``--engine dask`` for a
``LocalCluster`` or ``--scheduler tcp://host:8786``). Every run is checked by
the independent run check (:func:`ncs_ltl.simulation.verify_run`) and its
disturbances re-derived from the states against W. The summary table has one
row per formula x disturbance x strategy: the per-task figures (transmissions
per lap, or the way to the final stay and the rate in it) as
min/median/max/p99, their cost against the ``adversarial`` model, and every
guarantee counter summed (all must be 0). ``--plot`` draws the histogram of
transmissions per lap, ``--json`` writes everything for machines.

A run lasts long enough for ``--laps`` whole laps (default 2, besides the
first, unfinished one) or, for a plan ending in a stay, ``--stay-steps`` steps
in the stay (default 400); ``--steps`` sets one length for all. Nothing is
written unless the campaign completes (files go to a temporary name and are
renamed).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

from ..errors import ClusterError, NcsLtlError, ScenarioError
from ..simulation.campaign import (DEFAULT_DISTURBANCES, DEFAULT_LAPS, DEFAULT_STAY_STEPS, STARTS, STRATEGIES)
from ..simulation.disturbance import DISTURBANCES
from ..simulation.tables import PAPER_FORMULAS
from .plan import add_cost_argument


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", help="scenario YAML, e.g. config/paper_example.yaml")
    parser.add_argument("--runs", type=int, required=True, metavar="N",
                        help="number of runs, spread over the cells formula x disturbance x strategy, seed after seed")
    parser.add_argument("--spec", action="append", default=None, metavar="FORMULA",
                        help="LTL formula, or phi1 / phi2 / phi3 (repeatable; default: the paper's three)")
    parser.add_argument("--disturbance", default=",".join(DEFAULT_DISTURBANCES), metavar="LIST",
                        help=f"comma-separated disturbance models among {', '.join(DISTURBANCES)} (default: "
                             f"{','.join(DEFAULT_DISTURBANCES)})")
    parser.add_argument("--strategy", default="interpolation", metavar="LIST",
                        help=f"comma-separated packet strategies among {', '.join(STRATEGIES)} (default interpolation)")
    parser.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    parser.add_argument("--laps", type=int, default=DEFAULT_LAPS,
                        help=f"whole laps per run besides the first, unfinished one (default {DEFAULT_LAPS})")
    parser.add_argument("--stay-steps", type=int, default=DEFAULT_STAY_STEPS,
                        help=f"steps in a final stay per run (default {DEFAULT_STAY_STEPS})")
    parser.add_argument("--steps", type=int, default=None,
                        help="one run length k in [0, STEPS] for every formula (default: from --laps / --stay-steps)")
    parser.add_argument("--start", choices=STARTS, default="random",
                        help="x0 of each run: drawn uniformly in the initial region from the seed (default), or the "
                             "scenario's x0")
    parser.add_argument("--horizon", type=int, default=None, help="prediction horizon H (default: the scenario's)")
    add_cost_argument(parser)
    parser.add_argument("--abstraction", help="abstraction file written by 'ncs-ltl abstract' (built when omitted)")
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="worker processes (default: every core; 1 runs in this process)")
    parser.add_argument("--engine", choices=("process", "dask"), default="process",
                        help="process pool (default) or Dask (a LocalCluster unless --scheduler is given)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="Dask scheduler address, e.g. tcp://host:8786 (implies --engine dask)")
    parser.add_argument("--chunk", type=int, default=None, metavar="RUNS",
                        help="runs per task (default: about eight tasks per worker, at most 64 runs each)")
    parser.add_argument("--plot", help="write the histogram of transmissions per lap (PNG/PDF/SVG) to this path")
    parser.add_argument("--json", help="write the summary and every run's figures as JSON to this path")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def _list(text: str, what: str) -> list[str]:
    items = [t.strip() for t in text.split(",") if t.strip()]
    if not items:
        example = "uniform" if what == "disturbance" else "interpolation"
        raise ScenarioError(f"--{what}: give at least one, e.g. --{what} {example}")
    return items


def check_arguments(args: argparse.Namespace) -> tuple[list[str], list[str]]:
    """The one-line errors of the arguments alone, before anything is loaded."""
    from .. import limits
    from ..planning import check_cost

    if args.runs < 1:
        raise ScenarioError(f"--runs: must be at least 1, got {args.runs}")
    if args.workers is not None and args.workers < 1:
        raise ClusterError(f"--workers: must be at least 1, got {args.workers}")
    if args.chunk is not None and args.chunk < 1:
        raise ScenarioError(f"--chunk: must be at least 1, got {args.chunk}")
    if args.horizon is not None and not 1 <= args.horizon <= limits.MAX_HORIZON:
        raise ScenarioError(f"--horizon: must be an integer in [1, {limits.MAX_HORIZON}], got {args.horizon}")
    disturbances = _list(args.disturbance, "disturbance")
    for d in disturbances:
        if d not in DISTURBANCES:
            raise ScenarioError(f"--disturbance: unknown model {d!r} (expected one of {', '.join(DISTURBANCES)})")
    strategies = _list(args.strategy, "strategy")
    for s in strategies:
        if s not in STRATEGIES:
            raise ScenarioError(f"--strategy: unknown strategy {s!r} (expected one of {', '.join(STRATEGIES)})")
    check_cost(args.cost)
    for path in (args.json, args.plot):
        if path and Path(path).is_dir():
            raise ScenarioError(f"{path}: is a directory, not a file to write")
    return disturbances, strategies


def _write_atomically(path: str, write) -> Path:
    """``write(tmp_path)`` to a temporary file beside ``path``, then rename it to ``path``."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.stem}.", suffix=out.suffix, dir=out.parent)
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return out


def run(args: argparse.Namespace) -> int:
    from ..abstraction.system import load_abstraction
    from ..config import load_scenario
    from ..parallel_runs import check_engine, dask_client
    from ..planning import check_cost
    from ..simulation.campaign import (format_campaign_table, histogram_panels, plan_campaign, run_campaign,
                                       summarize_campaign)

    disturbances, strategies = check_arguments(args)
    workers, engine = check_engine(args.workers, args.engine, args.scheduler)
    scenario = load_scenario(args.scenario)
    client = cluster = None
    if engine == "dask":  # first: a scheduler that does not answer is said before anything is computed
        client, cluster = dask_client(args.scheduler, workers)
    try:
        if args.abstraction:
            abstraction = load_abstraction(args.abstraction, scenario)
        else:
            from ..abstraction.build import build_abstraction

            print(f"building the abstraction of {scenario.name} ...", file=sys.stderr)
            abstraction = build_abstraction(scenario, workers=workers, engine=engine,
                                            scheduler=client.scheduler.address if client is not None else None)
        specs = args.spec or list(PAPER_FORMULAS)
        campaign = plan_campaign(scenario, abstraction, specs, args.runs, disturbances=disturbances,
                                 strategies=strategies, seed=args.seed, steps=args.steps, laps=args.laps,
                                 stay_steps=args.stay_steps, horizon=args.horizon, cost=check_cost(args.cost),
                                 start=args.start)
        bar = None
        if not args.no_progress:
            from tqdm import tqdm

            bar = tqdm(total=len(campaign.runs), desc="campaign", unit="run", file=sys.stderr, leave=False,
                       dynamic_ncols=True)
        try:
            result = run_campaign(campaign, workers=workers, engine=engine, scheduler=args.scheduler,
                                  chunk_size=args.chunk, client=client,
                                  progress=(lambda done, total: bar.update(done - bar.n)) if bar else None)
        finally:
            if bar is not None:
                bar.close()
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()

    rows = summarize_campaign(campaign, result.runs)
    lengths = "; ".join(
        f"{p.name} {p.steps} steps ("
        + (f"{p.laps} whole laps" if p.laps is not None else f"{p.stay_steps} in the stay") + ")"
        for p in campaign.plans.values())
    where = args.scheduler or ("a Dask LocalCluster" if result.engine == "dask" else "a process pool")
    print(f"{scenario.name}: {len(result.runs)} runs, H = {campaign.horizon}, start {args.start}, seeds from "
          f"{args.seed}; run lengths: {lengths}; figures as min/median/max/p99; counters summed over the runs "
          f"(must be 0)")
    print(format_campaign_table(rows))
    print(f"{len(result.runs)} runs in {result.wall_time_s:.1f} s: {result.runs_per_s:.2f} runs/s on {where} "
          f"({result.workers} workers, {result.chunks} chunks, {result.cpu_time_s:.1f} s of processor time); "
          f"violations: {result.violations}")
    if args.json:
        doc = {"scenario": scenario.name, "engine": result.engine, "workers": result.workers,
               "chunks": result.chunks, "wall_time_s": result.wall_time_s, "runs_per_s": result.runs_per_s,
               "cpu_time_s": result.cpu_time_s,
               "violations": result.violations,
               "plans": {n: {**p.__dict__} for n, p in campaign.plans.items()},
               "rows": [r.to_dict() for r in rows], "runs": [f.to_dict() for f in result.runs]}
        out = _write_atomically(args.json, lambda tmp: Path(tmp).write_text(json.dumps(doc, indent=1)))
        print(f"json: {out}")
    if args.plot:
        from ..plotting import histogram_figure

        title = f"{scenario.name}: {len(result.runs)} runs, {', '.join(campaign.disturbances)}"
        try:
            out = _write_atomically(args.plot, lambda tmp: histogram_figure(histogram_panels(campaign, result.runs),
                                                                            tmp, title=title))
        except OSError as exc:
            raise NcsLtlError(f"{args.plot}: cannot write the figure ({exc})") from None
        print(f"figure: {out}")
    return 0 if result.violations == 0 else 1
