"""``ncs-ltl plan <abstraction.json> --spec "G(F p1 & F p2)"``: the shortest plan for a formula."""

from __future__ import annotations

import argparse
import json

from ..abstraction.system import load_abstraction
from ..planning import plan


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("abstraction", help="abstraction file written by 'ncs-ltl abstract'")
    parser.add_argument("--spec", required=True,
                        help="LTL formula in Spot's syntax over the regions' propositions, "
                             "e.g. \"G(F p1 & F p2 & F p3 & F p4)\"")
    parser.add_argument("--json", action="store_true", help="print the plan as one JSON object")


def run(args: argparse.Namespace) -> int:
    ab = load_abstraction(args.abstraction)
    p = plan(ab, args.spec)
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
        ("time", f"{p.time_s * 1e3:.1f} ms (Spot {p.translate_s * 1e3:.1f} ms, search {p.search_s * 1e3:.1f} ms)"),
    ]
    for k, v in rows:
        print(f"{k:<10} {v}")
    return 0


def _n(k: int, word: str) -> str:
    return f"{k} {word}" + ("" if k == 1 else "s")
