# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""``ncs-ltl demo``: the main job, the whole pipeline on the built-in example.

1. build the abstraction of ``config/paper_example.yaml`` and save it;
2. re-check the saved file with the numpy-only certificate;
3. plan the paper's three formulas (Spot), by ``--cost`` (default: fewest
   transmissions per lap), beside the paper's shortest plans;
4. simulate each formula offline (Algorithm 1 and the periodic baseline), check
   every run independently, print the per-task figures (per lap of the cycle,
   or the way to the final stay and its rate), then the paper's table over
   ``k in [0, 800]``, and draw the figures;
5. run the networked system (recorder, controller and plant as separate ROS 2
   processes, lockstep) for phi1, record every message to a bag, and report on
   the bag alone (with its per-task figures): the transmissions must equal the
   offline run's.

Everything is written under ``--out`` (default ``out/demo``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..errors import NcsLtlError, ScenarioError
from .plan import add_cost_argument, cost_line
from .simulate import DEFAULT_STEPS

EXAMPLE = "paper_example.yaml"


def example_scenario_path() -> Path:
    """The built-in example: the source tree's ``config/`` or the installed ``share/ncs_ltl/config/``."""
    candidates = [Path(__file__).resolve().parents[2] / "config" / EXAMPLE,
                  Path(sys.prefix) / "share" / "ncs_ltl" / "config" / EXAMPLE]
    try:
        from ament_index_python.packages import get_package_share_directory

        candidates.append(Path(get_package_share_directory("ncs_ltl")) / "config" / EXAMPLE)
    except Exception:  # noqa: BLE001 - no ament index (AMENT_PREFIX_PATH unset) is fine here
        pass
    for c in candidates:
        if c.is_file():
            return c
    raise ScenarioError(f"the built-in example {EXAMPLE} was not found (looked in {', '.join(map(str, candidates))})")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder (default out/demo)")
    parser.add_argument("--scenario", type=Path, default=None, help="scenario YAML (default: the built-in example)")
    parser.add_argument("--steps", type=int, default=DEFAULT_STEPS,
                        help=f"closed-loop steps k in [0, STEPS] (default {DEFAULT_STEPS}: several laps; the paper's "
                             f"table counts k in [0, 800])")
    add_cost_argument(parser)
    parser.add_argument("--seed", type=int, default=0, help="disturbance seed (default 0)")
    parser.add_argument("--no-network", action="store_true", help="skip the networked ROS 2 run")


def _section(title: str) -> None:
    print(f"\n== {title} ==", flush=True)


def run(args: argparse.Namespace) -> int:
    from ..abstraction.build import build_abstraction
    from ..abstraction.certificate import certify
    from ..abstraction.system import save_abstraction
    from ..config import load_scenario
    from ..planning import check_cost, plan
    from ..plotting import paper_figure, run_figure
    from ..simulation import PAPER_FORMULAS, format_table, transmission_table
    from .abstract import format_table as abstraction_table

    if args.steps < 1:
        raise ScenarioError(f"--steps: must be at least 1, got {args.steps}")
    cost = check_cost(args.cost)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    scenario_path = args.scenario or example_scenario_path()
    scenario = load_scenario(scenario_path)
    ok = True

    _section(f"1. abstraction of {scenario_path}")
    t0 = time.perf_counter()
    abstraction = build_abstraction(scenario)
    ab_path = save_abstraction(abstraction, out / "abstraction.json")
    print(abstraction_table(abstraction))
    print(f"built in {time.perf_counter() - t0:.2f} s; wrote {ab_path}")

    _section("2. certificate (numpy-only re-check of the saved file)")
    cert = certify(ab_path)
    failed = [c for c in cert.checks if not c.ok]
    print(f"{len(cert.checks) - len(failed)} of {len(cert.checks)} checks pass")
    for c in failed:
        print(f"  FAILED {c}")
    ok &= cert.ok

    _section("3. plans (LTL -> Büchi automaton -> product -> least-cost lasso)")
    plans = {}
    for name, formula in PAPER_FORMULAS.items():
        p = plans[name] = plan(abstraction, formula, cost)
        hop = plan(abstraction, formula, "hops")
        print(f"{name} = {formula}: {p.word()}  {cost_line(p)}  (automaton: {p.automaton_states} states; "
              f"{p.time_s * 1e3:.1f} ms)" + ("" if hop.word() == p.word() else f"; the paper's shortest: {hop.word()}"))

    _section(f"4. closed loop offline, k in [0, {args.steps}], uniform disturbance, seed {args.seed}")
    runs: dict = {}
    rows = transmission_table(scenario, abstraction, list(PAPER_FORMULAS), ["uniform"], [args.seed], args.steps,
                              runs=runs, plans=plans)
    print(format_table(rows))
    ok &= all(r.guarantees_hold for r in rows)
    print("\nbeyond the paper: optimised packets (an LP picks the open-loop inputs for the longest silence "
          "under the same trigger test and tubes; same guarantee)")
    opt_rows = transmission_table(scenario, abstraction, list(PAPER_FORMULAS), ["uniform"], [args.seed], args.steps,
                                  strategy="optimized", plans=plans)
    print(format_table(opt_rows))
    ok &= all(r.guarantees_hold for r in opt_rows)
    figures = out / "figures"
    chosen = {r.name: runs[(r.name, "uniform", args.seed)] for r in rows}
    print(f"figure: {paper_figure(scenario, abstraction, chosen, figures / 'paper_figure.png')}")
    for name, result in chosen.items():
        fig = run_figure(scenario, abstraction, result, figures / f"{name}_run.png",
                         title=f"{name}: {PAPER_FORMULAS[name]}, uniform disturbance, seed {args.seed}")
        print(f"figure: {fig}")

    if not args.no_network:
        ok &= _networked(args, out, ab_path, chosen["phi1"], plans["phi1"].cost)

    _section("done")
    print(f"everything is in {out}/" + ("" if ok else "  (SOME CHECKS FAILED: see above)"))
    return 0 if ok else 1


def _networked(args: argparse.Namespace, out: Path, ab_path: Path, offline, cost: str) -> bool:
    """Run phi1 over ROS 2 (three processes, lockstep), then report on the bag alone."""
    from ..ros.bag import load_run
    from ..ros.network import run_network
    from . import report

    _section(f"5. networked run: recorder, controller, plant as ROS 2 processes (phi1, {args.steps} steps, lockstep)")
    bag = out / "bag"
    net = run_network(ab_path, "phi1", steps=args.steps, seed=args.seed, disturbance="uniform", bag=bag,
                      logdir=out / "logs", overwrite=True, extra_params={"controller": {"cost": cost}})
    print(f"bag: {net.bag}  logs: {net.logdir}")
    _section("6. report on the bag alone (ncs-ltl report)")
    status = report.run(argparse.Namespace(bag=str(net.bag), figure=str(out / "figures" / "bag_report.png"),
                                           abstraction=None, no_figure=False, json=False))
    sent = load_run(net.bag).transmissions
    same = sent == offline.transmissions
    print(f"transmissions over the network: {sent}; offline simulation with the same seed: "
          f"{offline.transmissions} -> {'equal' if same else 'DIFFERENT'}")
    if not same:
        raise NcsLtlError("the networked run and the offline simulation disagree")
    return status == 0
