# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""High-level planning (Section V.A): LTL formula -> Büchi automaton -> product -> least-cost lasso.

:func:`plan` returns the plan ``prefix (cycle)^omega`` of regions of a
transition system whose trace satisfies a formula and whose cost (``hops``:
the paper's fewest symbols; ``steps``; ``transmissions``, the default for an
abstraction) is least; :func:`accepts` is the
independent check, by Spot, that a word satisfies a formula. Only
:mod:`ncs_ltl.planning.ltl` imports Spot.
"""

from .ltl import LetterAutomaton, accepts, check_formula, translate
from .product import (
    COSTS, DEFAULT_COST, LassoSearch, Plan, cheapest_lasso, check_cost, complete_graph, edge_weights, from_start,
    plan, plan_with_automaton, shortest_lasso,
)

__all__ = [
    "COSTS", "DEFAULT_COST", "LassoSearch", "LetterAutomaton", "Plan", "accepts", "cheapest_lasso", "check_cost",
    "check_formula", "complete_graph", "edge_weights", "from_start", "plan", "plan_with_automaton", "shortest_lasso",
    "translate",
]
