"""High-level planning (Section V.A): LTL formula -> Büchi automaton -> product -> shortest lasso.

:func:`plan` returns the shortest plan ``prefix (cycle)^omega`` of regions of
a transition system whose trace satisfies a formula; :func:`accepts` is the
independent check, by Spot, that a word satisfies a formula. Only
:mod:`ncs_ltl.planning.ltl` imports Spot.
"""

from .ltl import LetterAutomaton, accepts, check_formula, translate
from .product import LassoSearch, Plan, complete_graph, plan, plan_with_automaton, shortest_lasso

__all__ = [
    "LassoSearch", "LetterAutomaton", "Plan", "accepts", "check_formula", "complete_graph",
    "plan", "plan_with_automaton", "shortest_lasso", "translate",
]
