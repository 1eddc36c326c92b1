"""The shortest plan: an accepting lasso of the transition system (Section V.A).

The product of the transition system ``T`` with the formula's automaton ``A``
has states ``(s, q)`` and edges ``(s, q) -> (s2, q2)`` when ``(s, s2)`` is in
``delta`` and ``q -> q2`` reads the label of ``s2``; its initial states are the
``(s_init, q2)`` with ``q_init -> q2`` reading the label of ``s_init``
(IMPLEMENTATION-NOTES section 5).

A plan is a lasso ``prefix (cycle)^omega`` of regions that starts at
``s_init``, follows ``delta``, never repeats a region consecutively, and ends
either in a cycle of at least two regions or in a final stay (a cycle of one
region, through its self-loop). Its length is ``len(prefix) + len(cycle)``,
the number of symbols of the paper; :func:`plan` returns one of least length.

Why not the shortest lasso of the product itself: the run of ``A`` on
``u v^omega`` may need several laps of ``v`` before its states repeat (on the
cycle ``(R1 R2)^omega``, ``F(p1 & F(p2 & F(p1 & F p2)))`` meets one ``p1 ... p2``
per lap), so the shortest product lasso can be longer, in regions, than the
shortest plan (there: ``R1 R2 R1 (R2)^omega``, 4 symbols, against
``(R1 R2)^omega``, 2). The search here is exact in regions:

- prefix: breadth-first search of the product without self-loop moves gives
  ``D(v0, q)``, the fewest regions ``u`` that end next to ``v0`` (not at it)
  with ``A`` in state ``q`` after reading ``u`` (``D(s_init, q_init) = 0``);
- cycle: a best-first search over cycles ``v = v0 v1 ... v_{c-1}`` of ``T``
  that tracks the relation ``R_v = {(q, q2, M)}``: a run of ``A`` reads ``v``
  from ``q`` to ``q2`` taking the acceptance sets ``M`` (maximal ``M`` only;
  ``q`` ranges over the automaton states reachable from the prefixes' ends).
  ``v^omega`` is accepted from ``q`` iff, in the graph of ``R_v`` over automaton
  states, ``q`` reaches a strongly connected component whose edges carry every
  acceptance set. A lower bound (regions still needed to get back next to
  ``v0``, and to read a letter for each acceptance set not yet seen) prunes the
  search against the best ``D(v0, q) + c`` found so far.

The search is exponential in the worst case (distinct relations ``R_v``); on
the paper's formulas it generates a few dozen nodes, and
``benchmarks/bench_planning.py`` times 10-proposition formulas on 16 regions.
"""

from __future__ import annotations

import heapq
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Protocol, Sequence

from ..errors import PlanningError
from ..transition_system import TransitionSystem
from .ltl import LetterAutomaton, translate

INF = float("inf")

__all__ = ["LassoSearch", "Plan", "complete_graph", "plan", "plan_with_automaton", "shortest_lasso"]


# ----------------------------------------------------------------- results
@dataclass(frozen=True)
class Plan:
    """A shortest accepting plan ``prefix (cycle)^omega`` (the paper's ``s*_seq``).

    Attributes
    ----------
    formula : str
        The formula as given.
    prefix : tuple of str
        Regions visited once, in order (may be empty).
    cycle : tuple of str
        Regions repeated forever (non-empty); one region means a final stay.
        The word's first region, ``(prefix + cycle)[0]``, is ``s_init``.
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
    """

    prefix: tuple[str, ...] | None
    cycle: tuple[str, ...] | None
    product_states: int
    product_edges: int
    search_nodes: int = field(default=0)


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
    """The shortest plan of ``ts`` whose word ``aut`` accepts (see the module docstring).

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
    for a, b in sorted(ts.edges, key=lambda e: (idx[e[0]], idx[e[1]])):
        i, j = idx[a], idx[b]
        if i == j:
            loop[i] = True
        else:
            succ[i].append(j)
            pred[j].append(i)
            into[j].add(i)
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

    # Prefix: BFS of the product without self-loop moves. dist counts regions.
    parent: dict[tuple[int, int], tuple[int, int] | None] = {}
    dist: dict[tuple[int, int], int] = {}
    todo = deque()
    for q2, _ in delta[aut.initial][L[init]]:
        if (init, q2) not in dist:
            dist[(init, q2)] = 1
            parent[(init, q2)] = None
            todo.append((init, q2))
    while todo:
        node = todo.popleft()
        i, q = node
        for j in succ[i]:
            for q2, _ in delta[q][L[j]]:
                if (j, q2) not in dist:
                    dist[(j, q2)] = dist[node] + 1
                    parent[(j, q2)] = node
                    todo.append((j, q2))
    # D[v0][q] = (regions of the prefix, its last product node or None).
    D: list[dict[int, tuple[int, tuple[int, int] | None]]] = [{} for _ in range(n)]
    D[init][aut.initial] = (0, None)
    for node in sorted(dist, key=lambda k: (dist[k], k)):
        i, q = node
        for v0 in succ[i]:
            if q not in D[v0]:
                D[v0][q] = (dist[node], node)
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

    def marks_bound(R: tuple) -> int | None:
        """Regions still needed to read a letter of every acceptance set no run has met yet."""
        have = 0
        for entries in R:
            for _, m in entries:
                have |= m
        used, count = 0, 0
        for k in _bits(ALL & ~have):
            if not set_letters[k]:
                return None
            if not set_letters[k] & used:  # pairwise disjoint letter sets each need their own region
                used |= set_letters[k]
                count += 1
        return count

    def back_bound(v0: int) -> list[float]:
        """Regions to append after s so that the last one is next to v0 (and not v0)."""
        h = [INF] * n
        todo = deque()
        for x in pred[v0]:
            h[x] = 0
            todo.append(x)
        while todo:
            x = todo.popleft()
            for y in pred[x]:
                if h[y] == INF:
                    h[y] = h[x] + 1
                    todo.append(y)
        return h

    best = INF
    best_hit: tuple[int, int, int] | None = None  # (v0, q, cycle node)
    nodes: list[tuple[int, int, tuple, int, int]] = []  # (v0, s, R, ell, parent)
    rows_of: dict[int, tuple[int, ...]] = {}
    memo_of: dict[int, dict[tuple, frozenset[int]]] = {}

    def consider(node_id: int) -> None:
        """If the node's path closes a cycle, record every prefix it completes into a plan."""
        nonlocal best, best_hit
        v0, s, R, ell, _ = nodes[node_id]
        if ell == 1:
            if not loop[v0]:
                return
        elif s not in into[v0]:
            return
        memo = memo_of[v0]
        acc = memo.get(R)
        if acc is None:
            acc = memo[R] = _accepting_rows(rows_of[v0], R, ALL)
        for q, (d, _) in D[v0].items():
            if q in acc and d + ell < best:
                best, best_hit = d + ell, (v0, q, node_id)

    heap: list[tuple[float, int]] = []
    best_ell: dict[tuple[int, int, tuple], int] = {}
    backs: dict[int, list[float]] = {}
    for v0 in range(n):
        if Dmin[v0] is None:
            continue
        backs[v0] = back_bound(v0)
        rows_of[v0] = rows = rows_from(sorted(D[v0]))
        memo_of[v0] = {}
        R0 = compose(tuple(((q, 0),) for q in rows), L[v0])
        nodes.append((v0, v0, R0, 1, -1))
        consider(len(nodes) - 1)
        hm, hb = marks_bound(R0), backs[v0][v0]
        if hm is None or hb == INF:
            continue
        best_ell[(v0, v0, R0)] = 1
        heapq.heappush(heap, (Dmin[v0] + 1 + max(hm, hb), len(nodes) - 1))
    while heap:
        f, nid = heapq.heappop(heap)
        if f >= best:
            break
        v0, s, R, ell, _ = nodes[nid]
        if best_ell.get((v0, s, R), 0) < ell:
            continue  # a shorter path to the same search state was found later
        for j in succ[s]:
            hb = backs[v0][j]
            if hb == INF or Dmin[v0] + ell + 1 + hb >= best:
                continue
            R2 = compose(R, L[j])
            hm = marks_bound(R2)
            if hm is None:
                continue
            f2 = Dmin[v0] + ell + 1 + max(hm, hb)
            if f2 >= best:
                continue
            key = (v0, j, R2)
            if best_ell.get(key, ell + 2) <= ell + 1:
                continue
            best_ell[key] = ell + 1
            nodes.append((v0, j, R2, ell + 1, nid))
            consider(len(nodes) - 1)
            heapq.heappush(heap, (f2, len(nodes) - 1))

    if best_hit is None:
        return LassoSearch(None, None, len(seen_p), n_edges, len(nodes))
    v0, q, nid = best_hit
    cycle: list[str] = []
    while nid >= 0:
        cycle.append(names[nodes[nid][1]])
        nid = nodes[nid][4]
    cycle.reverse()
    prefix: list[str] = []
    pnode = D[v0][q][1]
    while pnode is not None:
        prefix.append(names[pnode[0]])
        pnode = parent[pnode]
    prefix.reverse()
    return LassoSearch(tuple(prefix), tuple(cycle), len(seen_p), n_edges, len(nodes))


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


def plan(system: TransitionSystem | _HasTransitionSystem, formula: str) -> Plan:
    """Plan an LTL formula over a transition system: the shortest accepting lasso.

    Parameters
    ----------
    system : TransitionSystem or Abstraction
        Anything with ``.transition_system()`` (a loaded abstraction) works too.
    formula : str
        LTL in Spot's syntax over the system's propositions, stutter-invariant.

    Returns
    -------
    Plan

    Raises
    ------
    PlanningError
        The formula is rejected (see :func:`ncs_ltl.planning.ltl.check_formula`),
        or no plan exists on this system; the message then names the
        transitions that the shortest plan over the complete graph would need.
    """
    t0 = time.perf_counter()
    ts = _as_transition_system(system)
    _validate(ts)
    aut = translate(formula, ts.propositions)
    return plan_with_automaton(ts, formula, aut, t0=t0)


def plan_with_automaton(ts: TransitionSystem, formula: str, aut: LetterAutomaton,
                        t0: float | None = None) -> Plan:
    """:func:`plan` with an automaton already translated (to re-plan without Spot)."""
    t1 = time.perf_counter()
    res = shortest_lasso(ts, aut)
    t2 = time.perf_counter()
    total = (t2 - t0) if t0 is not None else aut.translate_s + (t2 - t1)
    if res.cycle is None:
        raise PlanningError(_no_plan_message(ts, formula, aut))
    g = ts.labels
    return Plan(
        formula=formula.strip(), prefix=res.prefix, cycle=res.cycle,
        prefix_propositions=tuple(g[s] for s in res.prefix),
        cycle_propositions=tuple(g[s] for s in res.cycle),
        automaton_states=aut.spot_states, automaton_edges=aut.spot_edges, acceptance_sets=aut.num_sets,
        product_states=res.product_states, product_edges=res.product_edges, search_nodes=res.search_nodes,
        translate_s=aut.translate_s, search_s=t2 - t1, time_s=total)


def complete_graph(ts: TransitionSystem) -> TransitionSystem:
    """The same states and labels with every transition and every self-loop."""
    return TransitionSystem(ts.states, dict(ts.labels), ts.init,
                            frozenset((a, b) for a in ts.states for b in ts.states))


def _no_plan_message(ts: TransitionSystem, formula: str, aut: LetterAutomaton) -> str:
    text = formula.strip()
    full = shortest_lasso(complete_graph(ts), aut)
    if full.cycle is None:
        return (f"no plan for {text!r}: no word that starts in the initial region {ts.init} "
                f"({ts.labels[ts.init]}) satisfies it, whatever the transitions")
    w = full.prefix + full.cycle
    pairs = list(zip(w[:-1], w[1:])) + [(full.cycle[-1], full.cycle[0])]
    missing = list(dict.fromkeys(p for p in pairs if p not in ts.edges))
    word = (" ".join(full.prefix) + " " if full.prefix else "") + "(" + " ".join(full.cycle) + ")^w"
    return (f"no plan for {text!r} on this transition system: the shortest plan with every transition, "
            f"{word}, needs {', '.join(f'{a}->{b}' for a, b in missing)}, missing from the abstraction")
