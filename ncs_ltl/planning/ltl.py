# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""LTL formulas through Spot: checks, translation to a Büchi automaton, word acceptance.

This is the only module of the package that imports ``spot`` (the ``spottl``
package). Everything it hands out is package-owned data: the planner in
:mod:`ncs_ltl.planning.product` never sees a Spot object.

Alphabet. A region carries exactly one proposition (Section II, ``g``), so the
letters of a trace are single propositions. A letter ``p3`` over the
propositions ``p1..p4`` is the full assignment ``p3 & !p1 & !p2 & !p4``
(IMPLEMENTATION-NOTES section 5); a bare ``p3`` would leave the others free.

Automaton. Spot translates a formula into a *transition-based generalized Büchi*
automaton (TGBA): acceptance marks sit on edges, and a run is accepting when it
takes an edge of every acceptance set infinitely often. It is the smallest
Büchi-type automaton Spot builds (``G(F p1 & ... & F pk)`` has one state and k
sets, where a degeneralized Büchi automaton needs k states), and the lasso
search handles the sets directly.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import lru_cache
from typing import Sequence

import spot
import buddy  # noqa: E402,I001  (Spot's BDD library; importable once spot is imported)

from ..errors import PlanningError

__all__ = ["LetterAutomaton", "accepts", "check_formula", "translate"]


@dataclass(frozen=True)
class LetterAutomaton:
    """A TGBA read over single-proposition letters.

    Attributes
    ----------
    formula : str
        The formula as Spot prints it (normalised).
    letters : tuple of str
        The alphabet: letter ``a`` is "proposition ``letters[a]`` holds, no other".
    num_states : int
        Automaton states ``0 .. num_states-1``.
    initial : int
        The initial state.
    num_sets : int
        Number of acceptance sets ``k``; masks are ints in ``[0, 2**k)``. With
        ``k = 0`` every infinite run is accepting (a safety formula).
    delta : tuple
        ``delta[q][a]`` is a tuple of ``(q2, mask)``: the edges from ``q`` that
        read letter ``a``, with the acceptance sets they belong to.
    spot_states, spot_edges : int
        Size of Spot's automaton (over all valuations, before the letter view).
    translate_s : float
        Time spent in the checks and in Spot's translation.
    """

    formula: str
    letters: tuple[str, ...]
    num_states: int
    initial: int
    num_sets: int
    delta: tuple[tuple[tuple[tuple[int, int], ...], ...], ...]
    spot_states: int
    spot_edges: int
    translate_s: float

    @property
    def all_sets(self) -> int:
        """The mask with every acceptance set."""
        return (1 << self.num_sets) - 1

    @property
    def num_letter_edges(self) -> int:
        """Edges of the letter view, one per (state, letter, successor, mask)."""
        return sum(len(e) for row in self.delta for e in row)


# ------------------------------------------------------------------ formulas
_F = spot.formula


def _parse(formula: str) -> "spot.formula":
    """Parse a formula in Spot's syntax; a syntax error becomes one PlanningError line."""
    if not isinstance(formula, str):
        raise PlanningError(f"formula must be a string, not {type(formula).__name__}")
    text = formula.strip()
    try:
        f = spot.formula(text)
    except SyntaxError as exc:
        raise PlanningError(f"formula {text!r} does not parse: {_first_parse_error(str(exc))}") from None
    if not f.is_ltl_formula():
        raise PlanningError(
            f"formula {text!r} uses PSL/SERE operators; write plain LTL (G, F, U, R, W, M, &, |, !, ->, <->)")
    return f


def _first_parse_error(text: str) -> str:
    """The first of Spot's parse diagnostics, with its column (1-based).

    Spot's Python binding only offers the diagnostics as text: blocks of
    ``>>> <formula>`` / a caret line / a message.
    """
    lines = [ln for ln in text.splitlines() if ln.strip()]
    for i in range(len(lines) - 2):
        if lines[i].startswith(">>> ") and "^" in lines[i + 1]:
            col = lines[i + 1].index("^") - 4 + 1
            return f"{lines[i + 2].strip()} at column {max(col, 1)}"
    return " ".join(ln.strip() for ln in lines) or "syntax error"


def _letter(p: str, props: Sequence[str]) -> "spot.formula":
    """The full assignment 'p holds and no other proposition does'."""
    return _F.And([_F.ap(p)] + [_F.Not(_F.ap(o)) for o in props if o != p])


def _one_hot(props: Sequence[str]) -> "spot.formula":
    """``G(exactly one of props)``: the words a trace can be."""
    return _F.G(_F.Or([_letter(p, props) for p in props]))


def _check_propositions(props: Sequence[str]) -> tuple[str, ...]:
    props = tuple(dict.fromkeys(props))
    if not props:
        raise PlanningError("no propositions: the transition system has no labelled region")
    for p in props:
        if not isinstance(p, str) or not p:
            raise PlanningError(f"proposition {p!r} is not a non-empty string")
    return props


def _translate_tgba(f: "spot.formula") -> "spot.twa_graph":
    """The planning automaton.

    Spot's 'medium' effort: on random formulas its automata are within about 1% of 'high' in states, at a
    fraction of the time (re-planning online).
    """
    return spot.translate(f, "GeneralizedBuchi", "small", "medium")


def _translate_check(f: "spot.formula") -> "spot.twa_graph":
    """An automaton used only for an emptiness test: any size, least effort."""
    return spot.translate(f, "GeneralizedBuchi", "any", "low")


def check_formula(formula: str, propositions: Sequence[str]) -> str:
    """Check that a formula can be planned for over single-proposition letters.

    Parameters
    ----------
    formula : str
        LTL in Spot's syntax (``G``, ``F``, ``U``, ``R``, ``&``, ``|``, ``!``, ``->``).
    propositions : sequence of str
        The alphabet (the transition system's propositions).

    Returns
    -------
    str
        The formula as Spot prints it.

    Raises
    ------
    PlanningError
        One line for: a formula that does not parse (with the column), PSL
        operators, a proposition not in ``propositions``, a formula that is not
        stutter-invariant, a formula no one-proposition word satisfies, or one
        that every such word satisfies.
    """
    props = _check_propositions(propositions)
    f = _parse(formula)
    _check_formula_parsed(formula.strip(), f, props)
    return str(f)


def _unknown_propositions(f: "spot.formula", props: Sequence[str]) -> list[str]:
    """The formula's propositions that are not in ``props``, sorted."""
    return sorted(n for n in (str(a.ap_name()) for a in spot.atomic_prop_collect(f)) if n not in props)


def _check_formula_parsed(text: str, f: "spot.formula", props: tuple[str, ...]) -> "spot.twa_graph":
    """Run the checks of :func:`check_formula`; return Spot's TGBA of ``f``."""
    unknown = _unknown_propositions(f, props)
    if unknown:
        raise PlanningError(
            f"formula {text!r} uses unknown proposition(s) {', '.join(unknown)}; "
            f"the transition system's propositions are {', '.join(props)}")
    if not spot.is_stutter_invariant(f):
        raise PlanningError(
            f"formula {text!r} is not stutter-invariant: a trace drops repeated regions "
            f"(paper, Definitions 1-2), so X (next) and other stutter-sensitive operators "
            f"have no meaning there; rewrite it without them")
    aut = _translate_tgba(f)
    if f.is_ff() or aut.is_empty():
        raise PlanningError(f"formula {text!r} is unsatisfiable: no word, hence no plan, satisfies it")
    neg = _translate_check(_F.Not(f))
    if f.is_tt() or neg.is_empty():
        raise PlanningError(f"formula {text!r} is trivially true: every word satisfies it, there is nothing to plan")
    one_hot = _translate_check(_one_hot(props))
    alphabet = f"words where exactly one of {', '.join(props)} holds at a time"
    if spot.product(aut, one_hot).is_empty():
        raise PlanningError(
            f"formula {text!r} is unsatisfiable on {alphabet} (each region carries one proposition)")
    if spot.product(neg, one_hot).is_empty():
        raise PlanningError(
            f"formula {text!r} is trivially true on {alphabet}: every plan satisfies it, there is nothing to plan")
    return aut


def translate(formula: str, propositions: Sequence[str]) -> LetterAutomaton:
    """Check a formula and translate it into a TGBA read over single-proposition letters.

    Parameters
    ----------
    formula : str
        LTL in Spot's syntax, over (a subset of) ``propositions``.
    propositions : sequence of str
        The letters; duplicates are dropped, order kept.

    Returns
    -------
    LetterAutomaton

    Raises
    ------
    PlanningError
        See :func:`check_formula`.
    """
    t0 = time.perf_counter()
    props = _check_propositions(propositions)
    f = _parse(formula)
    aut = _check_formula_parsed(formula.strip(), f, props)
    if not aut.acc().is_generalized_buchi() and not aut.acc().is_t():
        # 'GeneralizedBuchi' always yields Inf(0)&...&Inf(k-1) or t; guard the assumption.
        raise PlanningError(f"formula {formula.strip()!r}: Spot returned acceptance {aut.get_acceptance()}, "
                            "not generalized Büchi")
    bdict = aut.get_dict()
    # Letters restricted to the automaton's propositions: a proposition the
    # formula does not mention reads as 'all of the formula's propositions false'.
    letters = [spot.formula_to_bdd(_letter(p, props), bdict, aut) for p in props]
    n = aut.num_states()
    rows: list[list[list[tuple[int, int]]]] = [[[] for _ in props] for _ in range(n)]
    for e in aut.edges():
        mask = 0
        for s in e.acc.sets():
            mask |= 1 << int(s)
        for a, letter in enumerate(letters):
            if (e.cond & letter) != buddy.bddfalse:
                rows[e.src][a].append((int(e.dst), mask))
    delta = tuple(tuple(tuple(sorted(set(c))) for c in row) for row in rows)
    result = LetterAutomaton(
        formula=str(f), letters=props, num_states=n, initial=int(aut.get_init_state_number()),
        num_sets=int(aut.num_sets()), delta=delta, spot_states=n, spot_edges=int(aut.num_edges()),
        translate_s=time.perf_counter() - t0)
    return result


# ----------------------------------------------------------- word acceptance
@lru_cache(maxsize=64)
def _automata(formula: str, props: tuple[str, ...]) -> tuple["spot.twa_graph", "spot.twa_graph"]:
    """Spot's automata for the formula and for its negation (Spot's default translation)."""
    f = _parse(formula)
    unknown = _unknown_propositions(f, props)
    if unknown:
        raise PlanningError(
            f"formula {formula.strip()!r} uses proposition(s) {', '.join(unknown)} "
            f"not among the word's propositions {', '.join(props)}")
    return spot.translate(f), spot.translate(_F.Not(f))


def accepts(formula: str, prefix: Sequence[str], cycle: Sequence[str], propositions: Sequence[str]) -> bool:
    """Whether the word ``prefix (cycle)^omega`` satisfies the formula, decided by Spot.

    Each letter is written to Spot as a full assignment over ``propositions``
    (``p3 & !p1 & !p2 & !p4``), the word is read by ``spot.parse_word`` and the
    answer is Spot's intersection test of the word with the formula's
    automaton. The automaton of the negation must give the opposite answer;
    this is checked too. Nothing of the planner is used.

    Parameters
    ----------
    formula : str
        LTL in Spot's syntax.
    prefix, cycle : sequence of str
        Letters (proposition names); ``cycle`` must not be empty.
    propositions : sequence of str
        Every proposition of the alphabet; must include the formula's.

    Returns
    -------
    bool

    Raises
    ------
    PlanningError
        The formula does not parse, uses a proposition not in ``propositions``,
        the cycle is empty, or a letter is not a proposition.
    """
    props = _check_propositions(propositions)
    prefix, cycle = list(prefix), list(cycle)
    if not cycle:
        raise PlanningError("word has an empty cycle: an infinite word needs at least one repeated letter")
    for p in prefix + cycle:
        if p not in props:
            raise PlanningError(f"word letter {p!r} is not one of the propositions {', '.join(props)}")
    aut, neg = _automata(formula.strip() if isinstance(formula, str) else formula, props)
    lit = lambda p: str(_letter(p, props))  # noqa: E731
    text = "; ".join([lit(p) for p in prefix] + ["cycle{" + "; ".join(lit(p) for p in cycle) + "}"])
    word = spot.parse_word(text, aut.get_dict())
    yes = bool(aut.intersects(word))
    if yes == bool(neg.intersects(word)):
        raise PlanningError(f"Spot disagrees with itself on formula {formula!r} and word {text!r}")
    return yes
