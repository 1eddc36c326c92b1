# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""``ncs-ltl plan <abstraction.json> --spec "G(F p1 & F p2)" [--cost transmissions]``: the plan for a formula."""

from __future__ import annotations

import argparse
import json

from ..abstraction.system import load_abstraction
from ..planning import COSTS, DEFAULT_COST, check_cost, plan

#: ``--cost`` help, shared by the commands that plan.
COST_HELP = (f"what the plan minimises: {', '.join(COSTS)} (default {DEFAULT_COST}: the cycle's sends per lap, "
             f"then the prefix's; hops = the paper's fewest regions; steps = the transitions' L)")


def add_cost_argument(parser: argparse.ArgumentParser) -> None:
    """``--cost`` (checked by :func:`ncs_ltl.planning.check_cost`, so a bad value is one line, exit 2)."""
    parser.add_argument("--cost", default=None, metavar="COST", help=COST_HELP)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("abstraction", help="abstraction file written by 'ncs-ltl abstract'")
    parser.add_argument("--spec", required=True,
                        help="LTL formula in Spot's syntax over the regions' propositions, "
                             "e.g. \"G(F p1 & F p2 & F p3 & F p4)\", or phi1 / phi2 / phi3 (the paper's)")
    add_cost_argument(parser)
    parser.add_argument("--json", action="store_true", help="print the plan as one JSON object")


def run(args: argparse.Namespace) -> int:
    from ..simulation import resolve_formula

    cost = check_cost(args.cost)  # before loading anything: a bad --cost is the first thing said
    ab = load_abstraction(args.abstraction)
    p = plan(ab, resolve_formula(args.spec)[1], cost)
    if args.json:
        print(json.dumps(p.to_dict(), indent=2))
        return 0
    ts = ab.transition_system()
    rows = [
        ("formula", p.formula),
        ("automaton", f"{_n(p.automaton_states, 'state')}, {_n(p.automaton_edges, 'edge')}, "
                      f"{_n(p.acceptance_sets, 'acceptance set')} (transition-based generalized Buchi)"),
        ("system", f"{len(ts.states)} regions, {len(ts.edges)} transitions, start {ts.init}"),
        ("product", f"{_n(p.product_states, 'state')}, {_n(p.product_edges, 'edge')}"),
        ("prefix", " ".join(p.prefix) or "(empty)"),
        ("", " ".join(p.prefix_propositions)),
        ("cycle", " ".join(p.cycle) + ("   (final stay)" if p.is_stay else "   (repeated forever)")),
        ("", " ".join(p.cycle_propositions)),
        ("plan", f"{p.word()}   {p.length} symbols"),
        ("cost", cost_line(p)),
        ("time", f"{p.time_s * 1e3:.1f} ms (Spot {p.translate_s * 1e3:.1f} ms, search {p.search_s * 1e3:.1f} ms)"),
    ]
    for k, v in rows:
        print(f"{k:<10} {v}")
    return 0


def cost_line(p) -> str:
    """What the plan's cycle and prefix cost, in the measure it minimised."""
    unit = {"hops": "regions", "steps": "steps", "transmissions": "sends (lower bound on the tubes)"}.get(p.cost, "")
    if p.cost == "hops":
        return f"hops: {p.length} symbols (the paper's shortest plan)"
    per = "per step of the stay" if p.is_stay else "per lap"
    return f"{p.cost}: cycle {p.cycle_cost:g} {unit} {per}, prefix {p.prefix_cost:g}"


def _n(k: int, word: str) -> str:
    return f"{k} {word}" + ("" if k == 1 else "s")
