# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The plan: an accepting lasso of the transition system of least cost (Section V.A).

The product of the transition system ``T`` with the formula's automaton ``A``
has states ``(s, q)`` and edges ``(s, q) -> (s2, q2)`` when ``(s, s2)`` is in
``delta`` and ``q -> q2`` reads the label of ``s2``; its initial states are the
``(s_init, q2)`` with ``q_init -> q2`` reading the label of ``s_init``
(IMPLEMENTATION-NOTES section 5).

A plan is a lasso ``prefix (cycle)^omega`` of regions that starts at
``s_init``, follows ``delta``, never repeats a region consecutively, and ends
either in a cycle of at least two regions or in a final stay (a cycle of one
region, through its self-loop). What is least (:func:`plan`'s ``cost``):

- ``hops``: its length ``len(prefix) + len(cycle)``, the number of symbols of
  the paper (:func:`shortest_lasso`);
- a weight per edge (``steps``: the transitions' ``L``; ``transmissions``: the
  fewest sends to cross each, stored in the abstraction): first the cost of
  the cycle, ``w(v0, v1) + ... + w(v_{c-1}, v0)`` (a stay ``(R)``: ``w(R, R)``),
  which is paid on every lap, then the cost of the prefix,
  ``w(u0, u1) + ... + w(u_{p-1}, v0)``, paid once (:func:`cheapest_lasso`).

Why not the least lasso of the product itself: the run of ``A`` on
``u v^omega`` may need several laps of ``v`` before its states repeat (on the
cycle ``(R1 R2)^omega``, ``F(p1 & F(p2 & F(p1 & F p2)))`` meets one ``p1 ... p2``
per lap), so the shortest product lasso can be longer, in regions, than the
shortest plan (there: ``R1 R2 R1 (R2)^omega``, 4 symbols, against
``(R1 R2)^omega``, 2), and a product cycle that goes round ``v`` twice costs
twice one lap of ``v``. The search here is exact, in regions and in weights,
because it searches the cycles of ``T`` and asks the automaton only whether
``v^omega`` is accepted:

- prefix: a least-cost search of the product without self-loop moves
  (Dijkstra; with unit weights the order of a breadth-first search) gives
  ``D(v0, q)``, the least cost of a prefix ``u`` that ends next to ``v0`` (not
  at it) with ``A`` in state ``q`` after reading ``u`` (``D(s_init, q_init) = 0``);
- cycle: a best-first search over cycles ``v = v0 v1 ... v_{c-1}`` of ``T``
  that tracks the relation ``R_v = {(q, q2, M)}``: a run of ``A`` reads ``v``
  from ``q`` to ``q2`` taking the acceptance sets ``M`` (maximal ``M`` only;
  ``q`` ranges over the automaton states reachable from the prefixes' ends).
  ``v^omega`` is accepted from ``q`` iff, in the graph of ``R_v`` over automaton
  states, ``q`` reaches a strongly connected component whose edges carry every
  acceptance set. Two paths that reach the same ``(v0, s, R_v)`` have the same
  futures, so only the cheaper is kept. A lower bound (the least cost of
  getting back to ``v0``, and one edge of at least the least weight for each
  region still needed to read a letter of every acceptance set not yet seen)
  prunes the search against the best plan found so far, compared as
  ``(symbols,)`` or as ``(cycle cost, prefix cost)``; since every weight is
  positive the search ends, and nothing it prunes could have been better.

The search is exponential in the worst case (distinct relations ``R_v``); on
the paper's formulas it generates a few dozen nodes, and
``benchmarks/bench_planning.py`` times 10-proposition formulas on 16 regions.
"""

from __future__ import annotations

import heapq
import math
import time
from collections import deque
from dataclasses import dataclass, field, replace
from typing import Any, Mapping, Protocol, Sequence

import numpy as np
from scipy.sparse.csgraph import shortest_path

from ..errors import PlanningError
from ..transition_system import TransitionSystem
from .ltl import LetterAutomaton, translate

INF = float("inf")

__all__ = ["COSTS", "DEFAULT_COST", "LassoSearch", "Plan", "cheapest_lasso", "check_cost", "complete_graph",
           "edge_weights", "from_start", "plan", "plan_with_automaton", "shortest_lasso"]


# ----------------------------------------------------------------- results
@dataclass(frozen=True)
class Plan:
    """An accepting plan ``prefix (cycle)^omega`` of least cost (the paper's ``s*_seq``).

    Attributes
    ----------
    formula : str
        The formula as given.
    prefix : tuple of str
        Regions visited once, in order (may be empty).
    cycle : tuple of str
        Regions repeated forever (non-empty); one region means a final stay.
        The word's first region, ``(prefix + cycle)[0]``, is ``s_init`` (or
        the start region given to :func:`plan`).
    prefix_propositions, cycle_propositions : tuple of str
        The labels ``g`` of those regions (the plan's trace).
    automaton_states, automaton_edges, acceptance_sets : int
        Size of Spot's automaton (transition-based generalized Büchi).
    product_states, product_edges : int
        Size of the reachable part of the product ``T x A``.
    search_nodes : int
        Cycle-search nodes generated.
    translate_s, search_s, time_s : float
        Time in Spot (checks and translation), in the lasso search, and in all.
    cost : str
        What the plan minimises: ``"hops"`` (symbols), ``"steps"``,
        ``"transmissions"`` or ``"custom"`` (see :func:`plan`).
    cycle_cost, prefix_cost : float
        The cycle's and the prefix's cost in that measure.
    """

    formula: str
    prefix: tuple[str, ...]
    cycle: tuple[str, ...]
    prefix_propositions: tuple[str, ...]
    cycle_propositions: tuple[str, ...]
    automaton_states: int
    automaton_edges: int
    acceptance_sets: int
    product_states: int
    product_edges: int
    search_nodes: int
    translate_s: float
    search_s: float
    time_s: float
    cost: str = "hops"
    cycle_cost: float = 0
    prefix_cost: float = 0

    @property
    def length(self) -> int:
        """Number of symbols, ``len(prefix) + len(cycle)``."""
        return len(self.prefix) + len(self.cycle)

    @property
    def is_stay(self) -> bool:
        """Whether the plan ends in a final stay (a cycle of one region)."""
        return len(self.cycle) == 1

    def regions_at(self, i: int) -> str:
        """The ``i``-th region (0-based) of the infinite word ``prefix cycle cycle ...``."""
        if i < 0:
            raise PlanningError(f"region index {i} is negative")
        if i < len(self.prefix):
            return self.prefix[i]
        return self.cycle[(i - len(self.prefix)) % len(self.cycle)]

    @property
    def pairs(self) -> tuple[tuple[str, str], ...]:
        """The transitions the plan uses, in the order first used.

        Consecutive pairs of ``prefix + cycle``, then the pair that closes the
        cycle, ``(cycle[-1], cycle[0])`` (the self-loop ``(R, R)`` of a final
        stay). After the last pair the word wraps to the cycle's first pair.
        """
        w = self.prefix + self.cycle
        return tuple(zip(w[:-1], w[1:])) + ((self.cycle[-1], self.cycle[0]),)

    @property
    def cycle_start(self) -> int:
        """Index in :attr:`pairs` of the first pair of the cycle (where the word wraps to)."""
        return len(self.prefix) if len(self.cycle) > 1 else len(self.pairs) - 1

    def word(self) -> str:
        """The plan as text, ``R2 R1 (R3 R4)^w``."""
        head = " ".join(self.prefix)
        return (head + " " if head else "") + "(" + " ".join(self.cycle) + ")^w"

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready mapping."""
        return {
            "formula": self.formula,
            "prefix": list(self.prefix), "cycle": list(self.cycle),
            "prefix_propositions": list(self.prefix_propositions),
            "cycle_propositions": list(self.cycle_propositions),
            "length": self.length,
            "pairs": [list(p) for p in self.pairs],
            "automaton": {"states": self.automaton_states, "edges": self.automaton_edges,
                          "acceptance_sets": self.acceptance_sets,
                          "acceptance": "transition-based generalized Buchi"},
            "product": {"states": self.product_states, "edges": self.product_edges},
            "search_nodes": self.search_nodes,
            "cost": {"name": self.cost, "cycle": self.cycle_cost, "prefix": self.prefix_cost},
            "time_s": {"translate": self.translate_s, "search": self.search_s, "total": self.time_s},
        }


@dataclass(frozen=True)
class LassoSearch:
    """Result of :func:`shortest_lasso`.

    Attributes
    ----------
    prefix, cycle : tuple of str or None
        The shortest lasso, or None when there is none.
    product_states, product_edges : int
        Reachable product ``T x A`` (self-loop moves included).
    search_nodes : int
        Cycle-search nodes generated.
    cycle_cost, prefix_cost : float
        What the lasso's cycle and prefix cost (edges counted once each; in
        symbols for :func:`shortest_lasso`); 0 when there is no lasso.
    """

    prefix: tuple[str, ...] | None
    cycle: tuple[str, ...] | None
    product_states: int
    product_edges: int
    search_nodes: int = field(default=0)
    cycle_cost: float = 0
    prefix_cost: float = 0


class _HasTransitionSystem(Protocol):
    def transition_system(self) -> TransitionSystem: ...


# ------------------------------------------------------------ the search
def _validate(ts: TransitionSystem) -> None:
    states = set(ts.states)
    if not ts.states:
        raise PlanningError("transition system has no states")
    if len(states) != len(ts.states):
        raise PlanningError("transition system lists a state twice")
    if ts.init not in states:
        raise PlanningError(f"transition system's initial state {ts.init!r} is not one of its states")
    missing = [s for s in ts.states if s not in ts.labels]
    if missing:
        raise PlanningError(f"transition system has no label for state(s) {', '.join(missing)}")
    bad = sorted(e for e in ts.edges if e[0] not in states or e[1] not in states)
    if bad:
        raise PlanningError(f"transition system edge {bad[0][0]}->{bad[0][1]} names an unknown state")


def _bits(x: int):
    while x:
        low = x & -x
        yield low.bit_length() - 1
        x ^= low


def shortest_lasso(ts: TransitionSystem, aut: LetterAutomaton) -> LassoSearch:
    """The shortest plan of ``ts`` whose word ``aut`` accepts: fewest symbols (the paper's objective).

    Parameters
    ----------
    ts : TransitionSystem
        States, labels (each label one of ``aut.letters``), initial state, edges.
    aut : LetterAutomaton
        The formula's automaton over single-proposition letters.

    Returns
    -------
    LassoSearch
        ``prefix``/``cycle`` are None when no plan exists.
    """
    return _search(ts, aut, None)


def cheapest_lasso(ts: TransitionSystem, aut: LetterAutomaton,
                   weights: Mapping[tuple[str, str], float]) -> LassoSearch:
    """The plan whose cycle costs least and, among those, whose prefix costs least.

    Parameters
    ----------
    ts, aut
        As for :func:`shortest_lasso`.
    weights : mapping
        ``(s, s2) -> w > 0`` for every edge of ``ts`` (self-loops included).
        A cycle ``v0 .. v_{c-1}`` costs ``w(v0, v1) + ... + w(v_{c-1}, v0)``
        (a final stay ``(R)``: ``w(R, R)``); a prefix ``u0 .. u_{p-1}`` before
        it costs ``w(u0, u1) + ... + w(u_{p-1}, v0)``.

    Returns
    -------
    LassoSearch
        With ``cycle_cost`` and ``prefix_cost``; ``prefix``/``cycle`` are None when no plan exists.
    """
    return _search(ts, aut, weights)


def _search(ts: TransitionSystem, aut: LetterAutomaton,
            weights: Mapping[tuple[str, str], float] | None) -> LassoSearch:
    """The lasso search of the module docstring: fewest symbols (``weights`` None) or least (cycle, prefix) cost."""
    _validate(ts)
    letter_of = {p: a for a, p in enumerate(aut.letters)}
    for s in ts.states:
        if ts.labels[s] not in letter_of:
            raise PlanningError(f"label {ts.labels[s]!r} of {s} is not a proposition of the automaton")
    names = list(ts.states)
    n = len(names)
    idx = {s: i for i, s in enumerate(names)}
    L = [letter_of[ts.labels[s]] for s in names]
    succ: list[list[int]] = [[] for _ in range(n)]  # moves that change region
    pred: list[list[int]] = [[] for _ in range(n)]
    loop = [False] * n
    into: list[set[int]] = [set() for _ in range(n)]  # into[v] = {s != v : (s, v) in delta}
    w: dict[tuple[int, int], float] = {}  # edge weights (1 per edge when counting symbols)
    for a, b in sorted(ts.edges, key=lambda e: (idx[e[0]], idx[e[1]])):
        i, j = idx[a], idx[b]
        w[(i, j)] = 1 if weights is None else _weight(weights, a, b)
        if i == j:
            loop[i] = True
        else:
            succ[i].append(j)
            pred[j].append(i)
            into[j].add(i)
    lexicographic = weights is not None
    w_min = min((x for (i, j), x in w.items() if i != j), default=1)
    delta = aut.delta
    Q = aut.num_states
    ALL = aut.all_sets
    init = idx[ts.init]

    # Reachable product, self-loop moves included (reported size only).
    seen_p = {(init, q2) for q2, _ in delta[aut.initial][L[init]]}
    todo = deque(seen_p)
    n_edges = 0
    while todo:
        i, q = todo.popleft()
        for j in succ[i] + ([i] if loop[i] else []):
            for q2 in {q2 for q2, _ in delta[q][L[j]]}:
                n_edges += 1
                if (j, q2) not in seen_p:
                    seen_p.add((j, q2))
                    todo.append((j, q2))

    # Prefix: least-cost paths in the product without self-loop moves (Dijkstra; with unit weights the
    # first-found order of a breadth-first search). dist[(i, q)] is the cost of the edges before i.
    parent: dict[tuple[int, int], tuple[int, int] | None] = {}
    dist: dict[tuple[int, int], float] = {}
    heap_p: list[tuple[float, int, tuple[int, int]]] = []
    tick = 0
    for q2, _ in delta[aut.initial][L[init]]:
        if (init, q2) not in dist:
            dist[(init, q2)] = 0
            parent[(init, q2)] = None
            heap_p.append((0, tick, (init, q2)))
            tick += 1
    done: set[tuple[int, int]] = set()
    while heap_p:
        d0, _, node = heapq.heappop(heap_p)
        if node in done:
            continue
        done.add(node)
        i, q = node
        for j in succ[i]:
            for q2, _ in delta[q][L[j]]:
                d2 = d0 + w[(i, j)]
                if (j, q2) not in dist or d2 < dist[(j, q2)]:
                    dist[(j, q2)] = d2
                    parent[(j, q2)] = node
                    heapq.heappush(heap_p, (d2, tick, (j, q2)))
                    tick += 1
    # D[v0][q] = (cost of the prefix, its last product node or None): the prefix ends next to v0 (not at
    # it) with the automaton in state q after reading it.
    D: list[dict[int, tuple[float, tuple[int, int] | None]]] = [{} for _ in range(n)]
    D[init][aut.initial] = (0, None)
    ends = sorted(((dist[node] + w[(node[0], v0)], node, v0) for node in dist for v0 in succ[node[0]]),
                  key=lambda e: (e[0], e[1], e[2]))
    for d, node, v0 in ends:
        q = node[1]
        if q not in D[v0]:
            D[v0][q] = (d, node)
    Dmin = [min((d for d, _ in D[v].values()), default=None) for v in range(n)]

    # Letters that can put a run in acceptance set k (for the lower bound).
    ts_letters = sorted(set(L))
    ts_letter_bits = sum(1 << a for a in ts_letters)
    set_letters = [0] * aut.num_sets
    for row in delta:
        for a, edges in enumerate(row):
            for _, m in edges:
                for k in _bits(m):
                    set_letters[k] |= 1 << a
    set_letters = [x & ts_letter_bits for x in set_letters]
    # Automaton successors over the system's letters: the rows a cycle search tracks.
    a_succ = [sorted({q2 for a in ts_letters for q2, _ in delta[q][a]}) for q in range(Q)]

    def rows_from(start: list[int]) -> tuple[int, ...]:
        """Automaton states reachable from ``start``: every run of a lap starts in one."""
        return tuple(sorted(_closure(start, a_succ)))

    def compose(R: tuple, a: int) -> tuple:
        """``R`` followed by the letter ``a``, row by row; only maximal masks are kept.

        ``R[i]`` is the tuple of ``(q2, M)`` reached from the i-th tracked row.
        """
        out = []
        for entries in R:
            if len(entries) == 1:
                q1, m = entries[0]
                nxt = delta[q1][a]
                if len(nxt) == 1:
                    out.append(((nxt[0][0], m | nxt[0][1]),))
                    continue
            ends: dict[int, list[int]] = {}
            for q1, m in entries:
                for q2, m2 in delta[q1][a]:
                    mm = m | m2
                    lst = ends.setdefault(q2, [])
                    if any(x | mm == x for x in lst):
                        continue
                    lst[:] = [x for x in lst if x | mm != mm]
                    lst.append(mm)
            out.append(tuple(sorted((q2, m) for q2, ms in ends.items() for m in ms)))
        return tuple(out)

    def marks_bound(R: tuple) -> tuple[int, int] | None:
        """Regions still needed to read a letter of every acceptance set no run has met yet, and those sets."""
        have = 0
        for entries in R:
            for _, m in entries:
                have |= m
        used, count = 0, 0
        missing = ALL & ~have
        for k in _bits(missing):
            if not set_letters[k]:
                return None
            if not set_letters[k] & used:  # pairwise disjoint letter sets each need their own region
                used |= set_letters[k]
                count += 1
        return count, missing

    # d1[a][b]: least cost of a path a -> b of at least one edge (no self-loop moves), for the detour bound.
    W_np = np.full((n, n), INF)
    for (i, j), x in w.items():
        if i != j:
            W_np[i, j] = x
    d0 = shortest_path(W_np, method="D", directed=True)  # scipy reads inf as "no edge"; 0 on the diagonal
    d1 = (W_np[:, :, None] + d0[None, :, :]).min(axis=1) if n else W_np
    holders = [np.array([r for r in range(n) if (set_letters[k] >> L[r]) & 1], dtype=int)
               for k in range(aut.num_sets)]

    def detours(v0: int) -> list[list[float]]:
        """Per acceptance set k and region s: the least cost of a detour from s through set k and back to v0.

        The detour goes from s through a region with a letter of set k (entered after s) and back to v0. A lap
        that has not met set k yet must still make such a detour.
        """
        back = np.asarray(backs[v0])
        return [(d1[:, h] + back[h]).min(axis=1).tolist() if h.size else [INF] * n for h in holders]

    def back_bound(v0: int) -> list[float]:
        """Least cost of the edges from s back to v0 (at least one edge, no self-loop): Dijkstra backwards."""
        h = [INF] * n
        heap_b = [(w[(x, v0)], x) for x in pred[v0]]
        heapq.heapify(heap_b)
        while heap_b:
            d, x = heapq.heappop(heap_b)
            if d >= h[x]:
                continue
            h[x] = d
            for y in pred[x]:
                if d + w[(y, x)] < h[y]:
                    heapq.heappush(heap_b, (d + w[(y, x)], y))
        return h

    def key(cycle_cost: float, prefix_cost: float) -> tuple:
        """What is minimised: (symbols,) or (cycle cost, prefix cost)."""
        return (cycle_cost, prefix_cost) if lexicographic else (cycle_cost + prefix_cost,)

    best: tuple = (INF,)
    best_hit: tuple[int, int, int] | None = None  # (v0, q, cycle node)
    nodes: list[tuple[int, int, tuple, float, int, int]] = []  # (v0, s, R, g, ell, parent); g: cost of the edges
    rows_of: dict[int, tuple[int, ...]] = {}
    memo_of: dict[int, dict[tuple, frozenset[int]]] = {}
    cycle_costs: dict[int, float] = {}

    def consider(node_id: int) -> None:
        """If the node's path closes a cycle, record every prefix it completes into a plan."""
        nonlocal best, best_hit
        v0, s, R, g, ell, _ = nodes[node_id]
        if ell == 1:
            if not loop[v0]:
                return
            c = w[(v0, v0)]
        elif s not in into[v0]:
            return
        else:
            c = g + w[(s, v0)]
        memo = memo_of[v0]
        acc = memo.get(R)
        if acc is None:
            acc = memo[R] = _accepting_rows(rows_of[v0], R, ALL)
        for q, (d, _) in D[v0].items():
            if q in acc and key(c, d) < best:
                best, best_hit = key(c, d), (v0, q, node_id)
                cycle_costs[node_id] = c

    def bound(v0: int, g: float, s: int, hm: tuple[int, int]) -> tuple:
        """A lower bound of ``key`` over every cycle that extends the path (and every prefix)."""
        count, missing = hm
        via = vias[v0]
        detour = max((via[k][s] for k in _bits(missing)), default=0)
        return key(g + max(backs[v0][s], (count + 1) * w_min, detour), Dmin[v0])

    heap: list[tuple[tuple, int]] = []
    best_g: dict[tuple[int, int, tuple], float] = {}
    backs: dict[int, list[float]] = {}
    vias: dict[int, list[list[float]]] = {}
    for v0 in range(n):
        if Dmin[v0] is None:
            continue
        backs[v0] = back_bound(v0)
        vias[v0] = detours(v0)
        rows_of[v0] = rows = rows_from(sorted(D[v0]))
        memo_of[v0] = {}
        R0 = compose(tuple(((q, 0),) for q in rows), L[v0])
        nodes.append((v0, v0, R0, 0, 1, -1))
        consider(len(nodes) - 1)
        hm = marks_bound(R0)
        if hm is None or backs[v0][v0] == INF:
            continue
        best_g[(v0, v0, R0)] = 0
        heapq.heappush(heap, (bound(v0, 0, v0, hm), len(nodes) - 1))
    while heap:
        f, nid = heapq.heappop(heap)
        if f >= best:
            break
        v0, s, R, g, ell, _ = nodes[nid]
        if best_g.get((v0, s, R), INF) < g:
            continue  # a cheaper path to the same search state was found later
        for j in succ[s]:
            g2 = g + w[(s, j)]
            if backs[v0][j] == INF or key(g2 + backs[v0][j], Dmin[v0]) >= best:
                continue
            R2 = compose(R, L[j])
            hm = marks_bound(R2)
            if hm is None:
                continue
            f2 = bound(v0, g2, j, hm)
            if f2 >= best:
                continue
            state = (v0, j, R2)
            if best_g.get(state, INF) <= g2:
                continue
            best_g[state] = g2
            nodes.append((v0, j, R2, g2, ell + 1, nid))
            consider(len(nodes) - 1)
            heapq.heappush(heap, (f2, len(nodes) - 1))

    if best_hit is None:
        return LassoSearch(None, None, len(seen_p), n_edges, len(nodes))
    v0, q, nid = best_hit
    c_cost = cycle_costs[nid]
    cycle: list[str] = []
    while nid >= 0:
        cycle.append(names[nodes[nid][1]])
        nid = nodes[nid][5]
    cycle.reverse()
    prefix: list[str] = []
    p_cost, pnode = D[v0][q]
    while pnode is not None:
        prefix.append(names[pnode[0]])
        pnode = parent[pnode]
    prefix.reverse()
    return LassoSearch(tuple(prefix), tuple(cycle), len(seen_p), n_edges, len(nodes),
                       cycle_cost=c_cost, prefix_cost=p_cost)


def _weight(weights: Mapping[tuple[str, str], float], a: str, b: str) -> float:
    """The weight of edge ``a -> b``: finite and positive, or one PlanningError line."""
    x = weights.get((a, b))
    if x is None:
        raise PlanningError(f"cost: no weight for the transition {a}->{b}")
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) or x <= 0:
        raise PlanningError(f"cost: the weight of {a}->{b} must be a finite positive number, got {x!r}")
    return x


def _accepting_rows(rows: tuple[int, ...], R: tuple, all_sets: int) -> frozenset[int]:
    """Automaton states from which ``v^omega`` is accepted, given ``R = R_v`` over ``rows``.

    In the graph with an edge ``q -> q2`` for each ``(q2, M)`` in ``R``'s row
    ``q``, ``v^omega`` is accepted from ``q`` iff ``q`` reaches a strongly
    connected component whose internal edges carry every acceptance set
    (generalized Büchi: one cycle of the component takes all its edges).
    """
    adj: dict[int, list[int]] = {q: [q2 for q2, _ in R[i]] for i, q in enumerate(rows)}
    comp = _tarjan(rows, adj)
    marks: dict[int, int] = {}
    for i, q in enumerate(rows):
        for q2, m in R[i]:
            if comp[q2] == comp[q]:
                marks[comp[q]] = marks.get(comp[q], 0) | m
    good = {c for c, m in marks.items() if m == all_sets}
    if not good:
        return frozenset()
    radj: dict[int, list[int]] = {q: [] for q in rows}
    for q in rows:
        for q2 in adj[q]:
            radj[q2].append(q)
    return frozenset(_closure([q for q in rows if comp[q] in good], radj))


def _closure(start: Sequence[int], adj: Sequence[Sequence[int]] | dict[int, list[int]]) -> set[int]:
    """``start`` and every node reachable from it along ``adj``."""
    seen, stack = set(start), list(start)
    while stack:
        for q2 in adj[stack.pop()]:
            if q2 not in seen:
                seen.add(q2)
                stack.append(q2)
    return seen


def _tarjan(nodes: Sequence[int], adj: dict[int, list[int]]) -> dict[int, int]:
    """Strongly connected components (Tarjan, iterative): node -> component id.

    Hand-written: the graph is tiny and built per search node, and a graph
    library's conversion would cost more than the search itself.
    """
    index: dict[int, int] = {}
    low: dict[int, int] = {}
    on_stack: set[int] = set()
    stack: list[int] = []
    comp: dict[int, int] = {}
    counter = ncomp = 0
    for root in nodes:
        if root in index:
            continue
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        work = [(root, 0)]
        while work:
            v, i = work[-1]
            succs = adj[v]
            if i < len(succs):
                work[-1] = (v, i + 1)
                w = succs[i]
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, 0))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                u = work[-1][0]
                low[u] = min(low[u], low[v])
            if low[v] == index[v]:
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp[w] = ncomp
                    if w == v:
                        break
                ncomp += 1
    return comp


# ---------------------------------------------------------------- the API
def _as_transition_system(system: TransitionSystem | _HasTransitionSystem) -> TransitionSystem:
    if isinstance(system, TransitionSystem):
        return system
    get = getattr(system, "transition_system", None)
    if callable(get):
        ts = get()
        if isinstance(ts, TransitionSystem):
            return ts
    raise PlanningError(
        f"cannot plan over a {type(system).__name__}: pass a TransitionSystem or an abstraction")


#: The costs :func:`plan` can minimise (see there).
COSTS = ("hops", "steps", "transmissions")
#: The default for an abstraction: the mission is to spend the radio as little as possible per task.
DEFAULT_COST = "transmissions"

Cost = str | Mapping[tuple[str, str], float] | None


def check_cost(cost: Any) -> str | Mapping[tuple[str, str], float] | None:
    """``cost`` if it names a cost of :data:`COSTS` (or is a weight mapping, or None); else one PlanningError line."""
    if cost is None or isinstance(cost, Mapping):
        return cost
    if not isinstance(cost, str) or cost.strip() not in COSTS:
        shown = "empty" if isinstance(cost, str) and not cost.strip() else repr(cost)
        raise PlanningError(f"cost: expected one of {', '.join(COSTS)}, got {shown}")
    return cost.strip()


def edge_weights(system: Any, cost: Cost) -> tuple[str, Mapping[tuple[str, str], float] | None]:
    """The name of the cost and the edge weights it gives on ``system`` (None: count symbols).

    - ``"hops"``: None, the paper's shortest plan (fewest symbols);
    - ``"steps"``: a transition weighs its ``L``, a self-loop 1 (one step of a stay);
    - ``"transmissions"``: the ``transmissions_lower_bound`` stored for every
      transition and self-loop (:mod:`ncs_ltl.abstraction.costs`);
    - a mapping ``(s, s2) -> w``: those weights (``"custom"``);
    - None: ``"transmissions"`` for an abstraction, ``"hops"`` for a bare
      transition system (which has no costs).
    """
    cost = check_cost(cost)
    transitions = getattr(system, "transitions", None)
    loops = getattr(system, "self_loops", None)
    has_tubes = isinstance(transitions, Mapping) and isinstance(loops, Mapping)
    if cost is None:
        cost = DEFAULT_COST if has_tubes else "hops"
    if isinstance(cost, Mapping):
        return "custom", cost
    if cost == "hops":
        return cost, None
    if not has_tubes:
        raise PlanningError(f"cost: {cost!r} needs an abstraction (a bare transition system has no "
                            f"{'L' if cost == 'steps' else 'stored costs'}); plan it with cost 'hops'")
    out: dict[tuple[str, str], float] = {}
    for (a, b), t in transitions.items():
        if t.exists:
            out[(a, b)] = t.L if cost == "steps" else t.transmissions_lower_bound
    for r, loop in loops.items():
        if loop.exists:
            out[(r, r)] = 1 if cost == "steps" else loop.transmissions_lower_bound
    if any(v is None for v in out.values()):
        raise PlanningError("cost: 'transmissions': the abstraction stores no transmission costs (a file "
                            "written before they were): rebuild it with 'ncs-ltl abstract', or plan with "
                            "cost 'hops' or 'steps'")
    return cost, out


def plan(system: TransitionSystem | _HasTransitionSystem, formula: str, cost: Cost = None,
         start: str | None = None) -> Plan:
    """Plan an LTL formula over a transition system: the accepting lasso of least cost.

    Parameters
    ----------
    system : TransitionSystem or Abstraction
        Anything with ``.transition_system()`` (a loaded abstraction) works too.
    formula : str
        LTL in Spot's syntax over the system's propositions, stutter-invariant.
    start : str, optional
        The region the plan starts from (the word's first letter; its label is
        the first letter the formula reads). Default: ``s_init``. A task switch
        re-plans from the region the robot is heading to
        (:mod:`ncs_ltl.control.switching`).
    cost : {"hops", "steps", "transmissions"}, mapping or None
        What the plan minimises (:func:`edge_weights` gives the weights):

        - ``"hops"``: the paper's shortest plan, fewest symbols
          ``len(prefix) + len(cycle)``;
        - ``"steps"``, ``"transmissions"`` (or a weight mapping): the lasso whose
          cycle costs least (its transitions' ``L``, or the fewest sends any
          horizon-H scheme needs to cross them), and among those the one whose
          prefix costs least.

        The default (None) is ``"transmissions"`` for an abstraction: the
        mission is to satisfy the formula with the radio used as little as
        possible per completed task, and a plan's cycle is the task repeated
        forever, so the cycle's sends come first and the prefix (paid once)
        second. A bare transition system has no costs: ``"hops"``.

    Returns
    -------
    Plan

    Raises
    ------
    PlanningError
        The formula is rejected (see :func:`ncs_ltl.planning.ltl.check_formula`),
        the cost is unknown (or stored nowhere), or no plan exists on this
        system; the message then names the transitions that the shortest plan
        over the complete graph would need.
    """
    t0 = time.perf_counter()
    ts = from_start(_as_transition_system(system), start)
    _validate(ts)
    name, weights = edge_weights(system, cost)
    aut = translate(formula, ts.propositions)
    return plan_with_automaton(ts, formula, aut, t0=t0, weights=weights, cost_name=name,
                               start_named=start is not None)


def plan_with_automaton(ts: TransitionSystem, formula: str, aut: LetterAutomaton,
                        t0: float | None = None, weights: Mapping[tuple[str, str], float] | None = None,
                        cost_name: str | None = None, start_named: bool = False) -> Plan:
    """:func:`plan` with an automaton already translated (to re-plan without Spot).

    ``start_named``: ``ts.init`` is a start region given to :func:`plan` (messages say so).

    ``weights`` None counts symbols (``"hops"``); otherwise see :func:`cheapest_lasso`.
    """
    t1 = time.perf_counter()
    res = shortest_lasso(ts, aut) if weights is None else cheapest_lasso(ts, aut, weights)
    t2 = time.perf_counter()
    total = (t2 - t0) if t0 is not None else aut.translate_s + (t2 - t1)
    if res.cycle is None:
        raise PlanningError(_no_plan_message(ts, formula, aut, start_named))
    g = ts.labels
    return Plan(
        formula=formula.strip(), prefix=res.prefix, cycle=res.cycle,
        prefix_propositions=tuple(g[s] for s in res.prefix),
        cycle_propositions=tuple(g[s] for s in res.cycle),
        automaton_states=aut.spot_states, automaton_edges=aut.spot_edges, acceptance_sets=aut.num_sets,
        product_states=res.product_states, product_edges=res.product_edges, search_nodes=res.search_nodes,
        translate_s=aut.translate_s, search_s=t2 - t1, time_s=total,
        cost=cost_name or ("hops" if weights is None else "custom"), cycle_cost=res.cycle_cost,
        prefix_cost=res.prefix_cost)


def from_start(ts: TransitionSystem, start: str | None) -> TransitionSystem:
    """``ts`` with ``start`` as its initial state (``ts`` itself when ``start`` is None)."""
    if start is None or start == ts.init:
        return ts
    if not isinstance(start, str) or start not in ts.states:
        raise PlanningError(f"start: {start!r} is not a region of the transition system ({', '.join(ts.states)})")
    return replace(ts, init=start)


def complete_graph(ts: TransitionSystem) -> TransitionSystem:
    """The same states and labels with every transition and every self-loop."""
    return TransitionSystem(ts.states, dict(ts.labels), ts.init,
                            frozenset((a, b) for a in ts.states for b in ts.states))


def _no_plan_message(ts: TransitionSystem, formula: str, aut: LetterAutomaton, start_named: bool = False) -> str:
    text = formula.strip()
    where = "start region" if start_named else "initial region"
    full = shortest_lasso(complete_graph(ts), aut)
    if full.cycle is None:
        return (f"no plan for {text!r}: no word that starts in the {where} {ts.init} "
                f"({ts.labels[ts.init]}) satisfies it, whatever the transitions")
    w = full.prefix + full.cycle
    pairs = list(zip(w[:-1], w[1:])) + [(full.cycle[-1], full.cycle[0])]
    missing = list(dict.fromkeys(p for p in pairs if p not in ts.edges))
    word = (" ".join(full.prefix) + " " if full.prefix else "") + "(" + " ".join(full.cycle) + ")^w"
    frm = f" from {ts.init}" if start_named else ""
    return (f"no plan for {text!r} on this transition system{frm}: the shortest plan with every transition, "
            f"{word}, needs {', '.join(f'{a}->{b}' for a, b in missing)}, missing from the abstraction")
