# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Benchmark of high-level planning (issue 3): formula -> TGBA -> product -> shortest plan.

Prints one table: the paper's three formulas on the example's transition
system (4 regions, all 16 transitions; target well under 50 ms each), and
10-proposition formulas on a 16-region transition system (a 4 x 4 grid of
regions, transitions between side neighbours and self-loops; target < 1 s).
The last row is a stress case without a target: ``F p1 & ... & F p10`` has
a 1024-state automaton (one state per subset of visited propositions), so
Spot's translation alone takes seconds.

Times are the median over ``--repeat`` runs of :func:`ncs_ltl.planning.plan`,
which includes Spot's checks and translation ("Spot") and the lasso search.
Each case runs twice: ``hops`` (the paper's fewest symbols) and weighted
(``w``: the least cycle cost, then the least prefix cost; on the example the
stored ``transmissions`` costs of its built abstraction, on the grid seeded
integer weights 1..9 per transition), with the same targets.

Usage::

    .venv/bin/python benchmarks/bench_planning.py [--repeat 20]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the working tree, not an installed copy

from ncs_ltl.planning import accepts, plan  # noqa: E402
from ncs_ltl.transition_system import TransitionSystem  # noqa: E402

PHI = {
    "phi1": "G(F p1 & F p2 & F p3 & F p4)",
    "phi2": "G(F p2 & F p3)",
    "phi3": "F p3 & F G p4",
}
GF10 = "G(" + " & ".join(f"F p{i}" for i in range(1, 11)) + ")"
MIXED10 = "(!p5 U p6) & G(F p1 & F p2 & F p3) & G !p4 & F(p7 & F(p8 & F p9)) & G(p10 -> F p1)"
CHAIN10 = "F(p10 & F(p7 & F(p3 & F p1))) & G !p6 & G F p2 & G(p4 -> F p5) & F G !p8 & F p9"
REACH10 = " & ".join(f"F p{i}" for i in range(1, 11))


def example() -> TransitionSystem:
    r = ("R1", "R2", "R3", "R4")
    return TransitionSystem(r, {s: "p" + s[1] for s in r}, "R2", frozenset((a, b) for a in r for b in r))


def grid16() -> TransitionSystem:
    names = tuple(f"R{i + 1}" for i in range(16))
    edges = set()
    for i in range(16):
        row, col = divmod(i, 4)
        edges.add((names[i], names[i]))
        for dr, dc in ((0, 1), (1, 0), (0, -1), (-1, 0)):
            if 0 <= row + dr < 4 and 0 <= col + dc < 4:
                edges.add((names[i], names[(row + dr) * 4 + col + dc]))
    return TransitionSystem(names, {s: f"p{i + 1}" for i, s in enumerate(names)}, "R1", frozenset(edges))


def grid_weights(ts: TransitionSystem, seed: int = 0) -> dict:
    """Seeded integer weights 1..9 per transition (a stay 1..3)."""
    import random

    rng = random.Random(seed)
    return {e: rng.randint(1, 3) if e[0] == e[1] else rng.randint(1, 9) for e in sorted(ts.edges)}


def example_costs() -> dict:
    """The stored transmission costs of the built example abstraction."""
    from ncs_ltl.abstraction.build import build_abstraction
    from ncs_ltl.config import load_scenario
    from ncs_ltl.planning import edge_weights

    return dict(edge_weights(build_abstraction(load_scenario(ROOT / "config" / "paper_example.yaml")),
                             "transmissions")[1])


def measure(name: str, ts: TransitionSystem, formula: str, repeat: int, target_ms: float | None,
            weights: dict | None = None) -> list[str]:
    times, spot_t, search_t = [], [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        p = plan(ts, formula, "hops" if weights is None else weights)
        times.append(time.perf_counter() - t0)
        spot_t.append(p.translate_s)
        search_t.append(p.search_s)
    g = ts.labels
    ok = accepts(formula, [g[s] for s in p.prefix], [g[s] for s in p.cycle], ts.propositions)
    total = statistics.median(times) * 1e3
    verdict = "-" if target_ms is None else ("ok" if total < target_ms else "MISSED")
    word = p.word()
    return [name + ("" if weights is None else " (w)"), f"{len(ts.states)}/{len(ts.edges)}",
            f"{p.automaton_states}/{p.automaton_edges}/{p.acceptance_sets}",
            f"{p.product_states}/{p.product_edges}", str(p.search_nodes), str(p.length),
            "-" if weights is None else f"{p.cycle_cost:g}/{p.prefix_cost:g}",
            word if len(word) <= 46 else word[:43] + "...", "yes" if ok else "NO",
            f"{statistics.median(spot_t) * 1e3:.1f}", f"{statistics.median(search_t) * 1e3:.1f}",
            f"{total:.1f}", "-" if target_ms is None else f"< {target_ms:g}", verdict]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=20, help="runs per case (median reported)")
    ap.add_argument("--no-stress", action="store_true", help="skip the 1024-state stress case")
    args = ap.parse_args(argv)
    ex, grid = example(), grid16()
    ex_w, grid_w = example_costs(), grid_weights(grid)
    rows = [["case", "T states/edges", "aut st/edges/sets", "product st/edges", "nodes", "len", "cost cyc/pre",
             "plan", "Spot ok", "Spot ms", "search ms", "total ms", "target", ""]]
    for w_ex, w_grid in ((None, None), (ex_w, grid_w)):
        for name, f in PHI.items():
            rows.append(measure(f"{name} example", ex, f, args.repeat, 50, w_ex))
        rows.append(measure("G(F p1..F p10) grid16", grid, GF10, args.repeat, 1000, w_grid))
        rows.append(measure("mixed-10 grid16", grid, MIXED10, args.repeat, 1000, w_grid))
        rows.append(measure("chain-10 grid16", grid, CHAIN10, max(1, args.repeat // 4), 1000, w_grid))
    if not args.no_stress:
        rows.append(measure("F p1&..&F p10 grid16", grid, REACH10, 1, None))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    for k, r in enumerate(rows):
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip())
        if k == 0:
            print("  ".join("-" * w for w in widths))
    print(f"\nmixed-10 = {MIXED10}\nchain-10 = {CHAIN10}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
