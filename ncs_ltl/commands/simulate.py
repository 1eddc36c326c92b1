"""``ncs-ltl simulate <scenario.yaml> --spec "..."``: Algorithm 1 in closed loop, and the paper's table.

Builds the abstraction (or loads ``--abstraction``), plans the formula, runs
the self-triggered controller and the periodic baseline under the chosen
disturbance model and seeds, checks every run independently (tubes, obstacles,
trace, Spot) and prints the transmission table. ``--all`` runs the paper's
three formulas under uniform and adversarial disturbance. ``--strategy
optimized`` replaces the paper's vertex-interpolation packets by LP-chosen ones
under the same trigger test (:mod:`ncs_ltl.control.optimized`).
"""

from __future__ import annotations

import argparse
import json
import sys

from .. import limits
from ..abstraction.system import load_abstraction
from ..config import load_scenario
from ..errors import ScenarioError
from ..simulation import DISTURBANCES, PAPER_FORMULAS, format_table, transmission_table


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", help="scenario YAML, e.g. config/paper_example.yaml")
    what = parser.add_mutually_exclusive_group(required=True)
    what.add_argument("--spec", help="LTL formula over the regions' propositions, or phi1 / phi2 / phi3 "
                                     "(the paper's: " + "; ".join(f"{k} = {v}" for k, v in PAPER_FORMULAS.items())
                                     + ")")
    what.add_argument("--all", action="store_true",
                      help="the paper's three formulas under uniform and adversarial disturbance")
    parser.add_argument("--abstraction", help="abstraction file written by 'ncs-ltl abstract' (built when omitted)")
    parser.add_argument("--steps", type=int, default=800, help="simulate k in [0, STEPS] (default 800)")
    parser.add_argument("--disturbance", default=None, choices=DISTURBANCES,
                        help="disturbance model (default uniform; --all: uniform and adversarial)")
    parser.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    parser.add_argument("--seeds", type=int, default=None,
                        help="number of consecutive seeds (default 1; --all: 5)")
    parser.add_argument("--horizon", type=int, default=None, help="prediction horizon H (default: the scenario's)")
    parser.add_argument("--strategy", default="interpolation", choices=("interpolation", "optimized"),
                        help="packets by the paper's vertex interpolation (default) or chosen by an LP for the "
                             "longest silence under the same trigger test")
    parser.add_argument("--plot", help="write the run's figure (PNG/PDF/SVG) to this path")
    parser.add_argument("--json", help="also write the table as JSON to this path")


def run(args: argparse.Namespace) -> int:
    if args.steps < 1:
        raise ScenarioError(f"--steps: must be at least 1, got {args.steps}")
    n_seeds = args.seeds if args.seeds is not None else (5 if args.all else 1)
    if n_seeds < 1:
        raise ScenarioError(f"--seeds: must be at least 1, got {n_seeds}")
    if args.seed < 0:
        raise ScenarioError(f"--seed: must be non-negative, got {args.seed}")
    if args.horizon is not None and not 1 <= args.horizon <= limits.MAX_HORIZON:
        raise ScenarioError(f"--horizon: must be an integer in [1, {limits.MAX_HORIZON}], got {args.horizon}")
    scenario = load_scenario(args.scenario)
    n_specs, n_dists = (3, 2) if args.all else (1, 1)  # every run is kept for the table and the figures
    runs = n_specs * n_dists * (n_seeds + 1)
    limits.require_memory(f"--steps {args.steps} x {n_seeds} seeds",
                          limits.simulation_bytes(args.steps, scenario.n, scenario.m, runs))
    if args.abstraction:
        abstraction = load_abstraction(args.abstraction, scenario)
    else:
        from ..abstraction.build import build_abstraction

        print(f"building the abstraction of {scenario.name} ...", file=sys.stderr)
        abstraction = build_abstraction(scenario)
    specs = list(PAPER_FORMULAS) if args.all else [args.spec]
    if args.disturbance is not None:
        disturbances = [args.disturbance]
    else:
        disturbances = ["uniform", "adversarial"] if args.all else ["uniform"]
    seeds = list(range(args.seed, args.seed + n_seeds))
    runs: dict = {}
    rows = transmission_table(scenario, abstraction, specs, disturbances, seeds, args.steps, args.horizon,
                              runs=runs, strategy=args.strategy)
    H = rows[0].horizon
    print(f"{scenario.name}: {args.strategy} packets, H = {H}, k in [0, {args.steps}], seeds {seeds[0]}..{seeds[-1]}; "
          f"counts over seeds as min/median/max; 'bound' = fewest sends any horizon-{H} scheme needs on these "
          f"tubes; outside/exits/hits/trace violations summed over all runs (must be 0)")
    print(format_table(rows))
    if args.json:
        from pathlib import Path

        Path(args.json).write_text(json.dumps([r.__dict__ for r in rows], indent=2, default=list))
    if args.plot:
        from ..plotting import paper_figure, run_figure

        first = rows[0]
        if args.all:
            chosen = {r.name: runs[(r.name, disturbances[0], seeds[0])] for r in rows
                      if r.disturbance == disturbances[0]}
            out = paper_figure(scenario, abstraction, chosen, args.plot)
        else:
            out = run_figure(scenario, abstraction, runs[(first.name, disturbances[0], seeds[0])], args.plot,
                             title=f"{first.name}: {first.formula}, {disturbances[0]} disturbance, seed {seeds[0]}")
        print(f"figure: {out}")
    return 0 if all(r.guarantees_hold for r in rows) else 1
