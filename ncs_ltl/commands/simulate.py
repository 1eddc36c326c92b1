# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""``ncs-ltl simulate <scenario.yaml> --spec "..."``: Algorithm 1 in closed loop, and the transmission tables.

Builds the abstraction (or loads ``--abstraction``), plans the formula (with
``--cost``), runs the self-triggered controller and the periodic baseline
under the chosen disturbance model and seeds, checks every run independently
(tubes, obstacles, trace, Spot) and prints the per-task figures (per lap of
the plan's cycle, or the way to the final stay and the rate in it), then the
paper's count over ``k in [0, 800]``. ``--all`` runs the paper's three
formulas under uniform and adversarial disturbance. ``--strategy optimized``
replaces the paper's vertex-interpolation packets by LP-chosen ones under the
same trigger test (:mod:`ncs_ltl.control.optimized`).

``--switch "STEP:FORMULA"`` (repeatable; ``phi1``/``phi2``/``phi3`` accepted)
changes the formula while the run goes on (:mod:`ncs_ltl.control.switching`):
the request is decided at the first communication step at or after STEP,
re-planned from the region the robot is heading to, and switched at the
first communication step inside it. The run is then checked segment by
segment (:func:`ncs_ltl.simulation.verify_switched_run`) and printed as the
requests (accepted, refused with the reason, superseded) and the segments
(plan, per-task figures, transmissions, safe switch, tube exits, trace).
"""

from __future__ import annotations

import argparse
import json
import sys

from .. import limits
from ..abstraction.system import load_abstraction
from ..config import load_scenario
from ..errors import ScenarioError
from ..planning import check_cost
from ..simulation import DISTURBANCES, PAPER_FORMULAS, PAPER_WINDOW, format_table, transmission_table
from .plan import add_cost_argument

#: Default run length: long enough for several laps of the example's plans at its default speed.
DEFAULT_STEPS = 4000


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", help="scenario YAML, e.g. config/paper_example.yaml")
    what = parser.add_mutually_exclusive_group(required=True)
    what.add_argument("--spec", help="LTL formula over the regions' propositions, or phi1 / phi2 / phi3 "
                                     "(the paper's: " + "; ".join(f"{k} = {v}" for k, v in PAPER_FORMULAS.items())
                                     + ")")
    what.add_argument("--all", action="store_true",
                      help="the paper's three formulas under uniform and adversarial disturbance")
    parser.add_argument("--abstraction", help="abstraction file written by 'ncs-ltl abstract' (built when omitted)")
    parser.add_argument("--steps", type=int, default=DEFAULT_STEPS,
                        help=f"simulate k in [0, STEPS] (default {DEFAULT_STEPS}: several laps; the paper's counts "
                             f"use k in [0, {PAPER_WINDOW}])")
    parser.add_argument("--disturbance", default=None, choices=DISTURBANCES,
                        help="disturbance model (default uniform; --all: uniform and adversarial)")
    parser.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    parser.add_argument("--seeds", type=int, default=None,
                        help="number of consecutive seeds (default 1; --all: 5)")
    parser.add_argument("--horizon", type=int, default=None, help="prediction horizon H (default: the scenario's)")
    parser.add_argument("--strategy", default="interpolation", choices=("interpolation", "optimized"),
                        help="packets by the paper's vertex interpolation (default) or chosen by an LP for the "
                             "longest silence under the same trigger test")
    parser.add_argument("--switch", action="append", default=[], metavar="STEP:FORMULA",
                        help="change the formula while the run goes on (repeatable): decided at the first "
                             "communication step at or after STEP, switched at the first communication step in the "
                             "region the robot is heading to; e.g. --switch '400:F p3 & F G p4' or --switch 900:phi2")
    add_cost_argument(parser)
    parser.add_argument("--plot", help="write the run's figure (PNG/PDF/SVG) to this path")
    parser.add_argument("--json", help="also write the table as JSON to this path")
    add_foxglove_arguments(parser)


# ---------------------------------------------------------------- --foxglove (issue 11)
def add_foxglove_arguments(parser: argparse.ArgumentParser) -> None:
    """``--foxglove``: the run live in Foxglove over foxglove-sdk's WebSocket server, and its bag."""
    g = parser.add_argument_group("live view (Foxglove, no ROS needed)")
    g.add_argument("--foxglove", nargs="?", type=int, const=8765, default=None, metavar="PORT",
                   help="stream the first run live over a Foxglove WebSocket server on PORT (default 8765; 0 = any "
                        "free port) with the networked system's topics and ROS 2 schemas, and write its bag")
    g.add_argument("--foxglove-host", default="127.0.0.1", help="address to serve on (default 127.0.0.1)")
    g.add_argument("--foxglove-bag", default="out/foxglove_bag",
                   help="the bag written beside the stream (default out/foxglove_bag; an existing bag is replaced)")
    g.add_argument("--projection", default="",
                   help="for n > 2: the two or three coordinates drawn, e.g. x1,x3 (default the first two)")
    g.add_argument("--rate", type=float, default=1.0,
                   help="real-time factor of the stream (default 1: one step per sampling period; 0: no pacing)")
    g.add_argument("--wait-client", type=float, default=None, metavar="SECONDS",
                   help="wait this long for a client to subscribe before the run starts (default: until one "
                        "does; 0: start at once)")
    g.add_argument("--linger", type=float, default=0.0, metavar="SECONDS",
                   help="keep serving this long after the last step (default 0)")


def check_foxglove_arguments(args: argparse.Namespace, n: int) -> tuple[int, ...] | None:
    """The projection of ``--foxglove`` (one-line errors, exit 2), or None without ``--foxglove``."""
    from ..scene import parse_projection

    axes = parse_projection(args.projection, n)  # also checked without --foxglove: a bad value is an error
    if args.foxglove is None:
        return None
    if args.all:
        raise ScenarioError("--foxglove: streams one run; give --spec, not --all")
    if not 0 <= args.foxglove <= 65535:
        raise ScenarioError(f"--foxglove: port must be in 0..65535, got {args.foxglove}")
    if args.rate < 0:
        raise ScenarioError(f"--rate: must be non-negative, got {args.rate:g}")
    if args.wait_client is not None and args.wait_client < 0:
        raise ScenarioError(f"--wait-client: must be non-negative, got {args.wait_client:g}")
    return axes


def stream_foxglove(args: argparse.Namespace, scenario, abstraction, row, run, axes: tuple[int, ...]) -> None:
    """Play the run to the bag and the Foxglove WebSocket server (:func:`ncs_ltl.ros.live.stream_run`)."""
    from ..ros.live import stream_run

    summary = stream_run(scenario, abstraction, run, args.foxglove_bag, formula=row.formula, axes=axes,
                         port=args.foxglove, host=args.foxglove_host, rate=args.rate, wait_client=args.wait_client,
                         linger=args.linger, say=lambda line: print(line, flush=True))
    print(f"foxglove: streamed {sum(summary.counts.values())} messages in {summary.wall_time_s:.2f} s to "
          f"{summary.clients} client(s); bag: {summary.bag}", flush=True)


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
    cost = check_cost(args.cost)
    switches = parse_switches(args.switch)
    if switches and args.all:
        raise ScenarioError("--switch: needs --spec (the formula the run starts with), not --all")
    scenario = load_scenario(args.scenario)
    foxglove_axes = check_foxglove_arguments(args, scenario.n)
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
    if switches:
        return run_switched(args, scenario, abstraction, switches, disturbances, seeds, cost)
    runs: dict = {}
    rows = transmission_table(scenario, abstraction, specs, disturbances, seeds, args.steps, args.horizon,
                              runs=runs, strategy=args.strategy, cost=cost)
    H = rows[0].horizon
    print(f"{scenario.name}: {args.strategy} packets, H = {H}, plans by {rows[0].cost}, k in [0, {args.steps}], "
          f"seeds {seeds[0]}..{seeds[-1]}; counts over seeds as min/median/max; 'bound' = fewest sends any "
          f"horizon-{H} scheme needs on these tubes; outside/exits/hits/trace violations summed over all runs "
          f"(must be 0)")
    print(format_table(rows))
    if args.json:
        from pathlib import Path

        Path(args.json).write_text(json.dumps([r.to_dict() for r in rows], indent=2))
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
    if foxglove_axes is not None:
        first = rows[0]
        stream_foxglove(args, scenario, abstraction, first, runs[(first.name, disturbances[0], seeds[0])],
                        foxglove_axes)
    return 0 if all(r.guarantees_hold for r in rows) else 1


def parse_switches(texts: list[str]) -> list[tuple[int, str]]:
    """``["400:F p3 & F G p4", "900:phi2"]`` -> ``[(400, "F p3 & F G p4"), (900, "G(F p2 & F p3)")]``."""
    from ..simulation import resolve_formula

    out = []
    for text in texts:
        step, sep, formula = text.partition(":")
        try:
            k = int(step.strip())
        except ValueError:
            k = -1
        if not sep or k < 0 or not formula.strip():
            raise ScenarioError(f"--switch: expected STEP:FORMULA with STEP a non-negative integer (e.g. "
                                f"'400:F p3 & F G p4'), got {text!r}")
        out.append((k, resolve_formula(formula)[1]))
    return out


def run_switched(args: argparse.Namespace, scenario, abstraction, switches: list[tuple[int, str]],
                 disturbances: list[str], seeds: list[int], cost) -> int:
    """One run per disturbance and seed with the task switches, each checked segment by segment."""
    from ..control.switching import request_status
    from ..planning import plan
    from ..simulation import resolve_formula, simulate, verify_switched_run
    from ..simulation.switches import format_request_table, format_segment_table, segment_rows

    name, formula = resolve_formula(args.spec)
    first = plan(abstraction, formula, cost)
    order = sorted(switches, key=lambda r: r[0])
    ok = True
    out = []
    result = None
    for dist in disturbances:
        for seed in seeds:
            r = simulate(scenario, abstraction, first, args.steps, dist, seed, args.horizon, strategy=args.strategy,
                         switches=order, cost=cost)
            chk = verify_switched_run(scenario, abstraction, r.segments, r.states, r.comm_steps)
            rows = segment_rows(scenario, chk, r.states, r.comm_steps)
            run_ok = chk.ok and r.outside_packets == 0
            ok = ok and run_ok
            result = result or r
            print(f"{scenario.name}: {name} then {len(order)} request(s), {args.strategy} packets, H = {r.horizon}, "
                  f"k in [0, {args.steps}], disturbance {dist}, seed {seed}: {r.transmissions} transmissions, "
                  f"{r.outside_packets} packets outside their tube; "
                  + ("every segment checked OK" if run_ok else "CHECK FAILED"))
            print(format_request_table(r.switches, [s for s, _ in order]))
            undecided = order[len(r.switches):]
            for s, f in undecided:
                print(f"not decided (the run ended first): {s}:{f}")
            print(format_segment_table(rows))
            print()
            status = request_status(r.switches)
            out.append({"disturbance": dist, "seed": seed, "transmissions": r.transmissions, "ok": run_ok,
                        "requests": [{**rec.to_dict(), "asked": order[i][0], "status": status[i]}
                                     for i, rec in enumerate(r.switches)],
                        "segments": [{**row.__dict__, "steps": row.steps, "to_switch": row.to_switch}
                                     for row in rows],
                        "problems": list(chk.problems)})
    if args.json:
        from pathlib import Path

        Path(args.json).write_text(json.dumps(out, indent=2))
    if args.plot and result is not None:
        from ..plotting import run_figure

        path = run_figure(scenario, abstraction, result, args.plot,
                          title=f"{name} with {len(order)} switch request(s), {disturbances[0]}, seed {seeds[0]}")
        print(f"figure: {path}")
    return 0 if ok else 1
