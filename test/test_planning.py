# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""High-level planning (issues 3 and 8): LTL -> Büchi -> product -> least-cost lasso.

Every plan is re-checked independently of the planner: its word is fed to Spot
(:func:`ncs_ltl.planning.accepts`, parse_word + intersection), its transitions
are looked up in ``delta``, and its length (``cost="hops"``) or its (cycle
cost, prefix cost) under edge weights is compared with a brute-force
enumeration of lassos that never touches the product search.
"""

from __future__ import annotations

import itertools
import json
import random
from dataclasses import FrozenInstanceError

import numpy as np
import pytest
import spot

from ncs_ltl import cli
from ncs_ltl.abstraction.system import Abstraction, SelfLoop, Transition, load_abstraction
from ncs_ltl.errors import PlanningError
from ncs_ltl.planning import COSTS, Plan, accepts, check_formula, plan
from ncs_ltl.transition_system import TransitionSystem

PHI1 = "G(F p1 & F p2 & F p3 & F p4)"
PHI2 = "G(F p2 & F p3)"
PHI3 = "F p3 & F G p4"
REGIONS = ("R1", "R2", "R3", "R4")


def make_ts(states, labels, init, edges) -> TransitionSystem:
    return TransitionSystem(tuple(states), dict(labels), init, frozenset(edges))


@pytest.fixture
def example() -> TransitionSystem:
    """The paper's example: 4 regions, all 16 transitions (self-loops included), start R2."""
    return make_ts(REGIONS, {r: "p" + r[1] for r in REGIONS}, "R2",
                   [(a, b) for a in REGIONS for b in REGIONS])


# ----------------------------------------------------------- independent checks
def is_lasso_of(ts: TransitionSystem, prefix, cycle) -> bool:
    """The lasso rules, checked from scratch: start, delta, no stutter, closing edge."""
    w = tuple(prefix) + tuple(cycle)
    if not cycle or w[0] != ts.init:
        return False
    if any(a == b or (a, b) not in ts.edges for a, b in zip(w[:-1], w[1:])):
        return False
    if len(cycle) == 1:
        return (cycle[0], cycle[0]) in ts.edges
    return cycle[-1] != cycle[0] and (cycle[-1], cycle[0]) in ts.edges


def check_plan(ts: TransitionSystem, formula: str, p: Plan) -> None:
    assert isinstance(p, Plan)
    assert is_lasso_of(ts, p.prefix, p.cycle)
    for a, b in p.pairs:
        assert (a, b) in ts.edges
    g = ts.labels
    assert accepts(formula, [g[s] for s in p.prefix], [g[s] for s in p.cycle], ts.propositions)
    assert p.prefix_propositions == tuple(g[s] for s in p.prefix)
    assert p.cycle_propositions == tuple(g[s] for s in p.cycle)


def lassos(ts: TransitionSystem, bound: int):
    """Every lasso of at most ``bound`` symbols, shortest first, as ``(prefix, cycle)``."""
    for total in range(1, bound + 1):
        for rest in itertools.product(ts.states, repeat=total - 1):
            path = (ts.init,) + rest
            for k in range(total):
                if is_lasso_of(ts, path[:k], path[k:]):
                    yield path[:k], path[k:]


class SpotVerdicts:
    """Spot's word acceptance (:func:`accepts`), remembered per word of labels."""

    def __init__(self, ts: TransitionSystem, formula: str) -> None:
        self.ts, self.formula, self.seen = ts, formula, {}

    def __call__(self, prefix, cycle) -> bool:
        g = self.ts.labels
        word = (tuple(g[s] for s in prefix), tuple(g[s] for s in cycle))
        if word not in self.seen:
            self.seen[word] = accepts(self.formula, word[0], word[1], self.ts.propositions)
        return self.seen[word]


def brute_force_length(ts: TransitionSystem, formula: str, bound: int) -> int | None:
    """Fewest symbols of a lasso accepted by Spot, enumerating every lasso up to ``bound``."""
    ok = SpotVerdicts(ts, formula)
    return next((len(p) + len(c) for p, c in lassos(ts, bound) if ok(p, c)), None)


# ---------------------------------------------------------------- the paper
@pytest.mark.parametrize("formula, length", [(PHI1, 4), (PHI2, 2), (PHI3, 3)])
def test_paper_formulas_on_the_example(example, formula, length):
    p = plan(example, formula)
    check_plan(example, formula, p)
    assert p.length == length == brute_force_length(example, formula, length)
    assert p.regions_at(0) == "R2"


def test_paper_plans_have_the_expected_shape(example):
    p1 = plan(example, PHI1)
    assert not p1.prefix and sorted(p1.cycle) == list(REGIONS)
    p2 = plan(example, PHI2)
    assert p2.prefix == () and p2.cycle == ("R2", "R3")
    p3 = plan(example, PHI3)
    assert p3.prefix == ("R2", "R3") and p3.cycle == ("R4",) and p3.is_stay
    assert p3.pairs == (("R2", "R3"), ("R3", "R4"), ("R4", "R4"))
    assert p3.pairs[p3.cycle_start] == ("R4", "R4") and p2.pairs[p2.cycle_start] == ("R2", "R3")
    assert [p3.regions_at(i) for i in range(6)] == ["R2", "R3", "R4", "R4", "R4", "R4"]
    assert [p2.regions_at(i) for i in range(5)] == ["R2", "R3", "R2", "R3", "R2"]
    assert p1.automaton_states == 1 and p1.acceptance_sets == 4
    assert p3.automaton_states >= 2 and p3.product_states >= 4


def test_plan_is_frozen_and_serialises(example):
    p = plan(example, PHI3)
    with pytest.raises(FrozenInstanceError):
        p.cycle = ("R1",)  # type: ignore[misc]
    d = json.loads(json.dumps(p.to_dict()))
    assert d["prefix"] == ["R2", "R3"] and d["cycle"] == ["R4"] and d["length"] == 3
    assert d["pairs"][-1] == ["R4", "R4"]
    with pytest.raises(PlanningError):
        p.regions_at(-1)


def test_plan_accepts_an_abstraction(tmp_path, paper_abstraction_path):
    path = save_example_abstraction(tmp_path / "ab.json", paper_abstraction_path, drop={("R3", "R4")})
    ab = load_abstraction(path)
    p = plan(ab, PHI3, "hops")
    ts = ab.transition_system()
    check_plan(ts, PHI3, p)
    assert ("R3", "R4") not in p.pairs
    assert p.length == brute_force_length(ts, PHI3, 6)
    with pytest.raises(PlanningError, match="TransitionSystem or an abstraction"):
        plan(object(), PHI3)  # type: ignore[arg-type]


# ------------------------------------------------------------- minimality
def random_ts(rng: random.Random, props: list[str]) -> TransitionSystem:
    n = rng.choice([3, 4])
    states = [f"R{i + 1}" for i in range(n)]
    labels = dict(zip(states, rng.sample(props, len(props))))
    for s in states[len(props):]:
        labels[s] = rng.choice(props + ["q"])  # a shared label, or one the formula does not mention
    edges = {(a, b) for a in states for b in states if a != b and rng.random() < 0.6}
    edges |= {(a, a) for a in states if rng.random() < 0.4}
    return make_ts(states, labels, rng.choice(states), edges)


def random_cases(rng: random.Random, props: list[str], formulas: list[str], per_formula: int = 2):
    """``(formula, system)`` pairs: random systems over ``props``, each with a 'q' region in its alphabet."""
    for formula in formulas:
        for _ in range(per_formula):
            ts = random_ts(rng, props)
            if set(ts.propositions) != set(props + ["q"]):
                # keep the alphabet of the formula check: add an unreachable 'q' region
                ts = make_ts(ts.states + ("Rq",), {**ts.labels, "Rq": "q"}, ts.init, ts.edges)
            yield formula, ts


def random_formulas(count: int, props: list[str], seed: int):
    """Stutter-invariant formulas (Spot's check) that the planner accepts as formulas."""
    out = []
    alphabet = props + ["q"]
    for f in spot.randltl(props, seed=seed, tree_size=12):
        if not spot.is_stutter_invariant(f):
            continue
        try:
            check_formula(str(f), alphabet)
        except PlanningError:
            continue
        out.append(str(f))
        if len(out) == count:
            return out
    raise AssertionError("randltl ran out")


def test_minimality_against_brute_force():
    props = ["p1", "p2", "p3"]
    rng = random.Random(3)
    bound = 6
    formulas = random_formulas(60, props, seed=11)
    compared = planned = 0
    for formula, ts in random_cases(rng, props, formulas):
        brute = brute_force_length(ts, formula, bound)
        try:
            p = plan(ts, formula)
        except PlanningError as exc:
            assert "no plan" in str(exc), str(exc)
            assert brute is None, (formula, ts, brute)
            compared += 1
            continue
        check_plan(ts, formula, p)
        planned += 1
        if p.length <= bound:
            assert brute == p.length, (formula, ts, p.word(), brute)
        else:
            assert brute is None, (formula, ts, p.word(), brute)
        compared += 1
    assert compared == 2 * len(formulas) >= 100 and planned >= 40


def test_shortest_in_regions_not_in_product_laps():
    """The run on (R1 R2)^w needs two laps to meet F(p1 & F(p2 & F(p1 & F p2))): still 2 symbols."""
    states = ("R1", "R2")
    ts = make_ts(states, {"R1": "p1", "R2": "p2"}, "R1",
                 [(a, b) for a in states for b in states])
    formula = "F(p1 & F(p2 & F(p1 & F p2)))"
    p = plan(ts, formula)
    check_plan(ts, formula, p)
    assert p.length == 2 == brute_force_length(ts, formula, 4)
    assert p.prefix == () and p.cycle == ("R1", "R2")


def test_self_loop_only_as_final_stay():
    """R1 -> R1 may not be used to wait inside the prefix; the stay at the end is fine."""
    ts = make_ts(("R1", "R2", "R3"), {"R1": "p1", "R2": "p2", "R3": "p3"}, "R1",
                 [("R1", "R1"), ("R1", "R2"), ("R2", "R3"), ("R3", "R1"), ("R2", "R2")])
    formula = "F G p2"
    p = plan(ts, formula)
    check_plan(ts, formula, p)
    assert p.prefix == ("R1",) and p.cycle == ("R2",)
    formula = "G F p1 & G F p3"
    p = plan(ts, formula)
    check_plan(ts, formula, p)
    assert p.cycle == ("R1", "R2", "R3") and p.length == brute_force_length(ts, formula, 4)


# ------------------------------------------------------ weighted plans (issue 8)
def lasso_costs(weights, prefix, cycle) -> tuple[float, float]:
    """(cycle cost, prefix cost) of a lasso, straight from the definition."""
    w = tuple(prefix) + tuple(cycle)
    pre = sum(weights[(a, b)] for a, b in zip(w[:len(prefix)], w[1:len(prefix) + 1]))
    cyc = tuple(cycle) + (cycle[0],)
    return sum(weights[(a, b)] for a, b in zip(cyc[:-1], cyc[1:])), pre


def brute_force_cheapest(ts: TransitionSystem, formula: str, weights, bound: int):
    """Least (cycle cost, prefix cost) of a lasso accepted by Spot, over every lasso of at most ``bound`` symbols."""
    ok = SpotVerdicts(ts, formula)
    best = None
    for prefix, cycle in lassos(ts, bound):
        key = lasso_costs(weights, prefix, cycle)
        if (best is None or key < best[0]) and ok(prefix, cycle):
            best = (key, prefix, cycle)
    return best


def random_weights(rng: random.Random, ts: TransitionSystem) -> dict:
    """Integer weights 1..7 (a stay 1..3): long cheap cycles and short dear ones both occur."""
    return {(a, b): rng.randint(1, 3) if a == b else rng.randint(1, 7) for a, b in ts.edges}


def test_weighted_minimality_against_brute_force():
    """The least cycle cost, then the least prefix cost, against every lasso up to 6 symbols (Spot decides)."""
    props = ["p1", "p2", "p3"]
    rng = random.Random(8)
    bound = 6
    formulas = random_formulas(50, props, seed=23)
    compared = planned = differs = 0
    for formula, ts in random_cases(rng, props, formulas):
        weights = random_weights(rng, ts)
        brute = brute_force_cheapest(ts, formula, weights, bound)
        try:
            p = plan(ts, formula, weights)
        except PlanningError as exc:
            assert "no plan" in str(exc), str(exc)
            assert brute is None, (formula, ts, brute)
            compared += 1
            continue
        check_plan(ts, formula, p)
        planned += 1
        key = lasso_costs(weights, p.prefix, p.cycle)
        assert key == (p.cycle_cost, p.prefix_cost) and p.cost == "custom"
        # nothing the enumeration finds beats the plan; when the plan is short enough to be enumerated,
        # it is the enumeration's best
        if brute is None:
            assert p.length > bound, (formula, ts, weights, p.word())
            compared += 1
            continue
        assert key <= brute[0], (formula, ts, weights, p.word(), key, brute)
        if p.length <= bound:
            assert key == brute[0], (formula, ts, weights, p.word(), key, brute)
        differs += key != lasso_costs(weights, *_hop_plan(ts, formula))
        compared += 1
    assert compared == 2 * len(formulas) and planned >= 40 and differs >= 10, (compared, planned, differs)


def _hop_plan(ts, formula):
    p = plan(ts, formula, "hops")
    return p.prefix, p.cycle


def test_weighted_plan_counts_one_lap_of_the_cycle():
    """The automaton needs two laps of (R1 R2) before its state repeats: the cycle still costs one lap."""
    states = ("R1", "R2")
    ts = make_ts(states, {"R1": "p1", "R2": "p2"}, "R1", [("R1", "R2"), ("R2", "R1")])
    formula = "F(p1 & F(p2 & F(p1 & F p2)))"
    weights = {("R1", "R2"): 5, ("R2", "R1"): 7}
    p = plan(ts, formula, weights)
    check_plan(ts, formula, p)
    assert p.prefix == () and p.cycle == ("R1", "R2") and (p.cycle_cost, p.prefix_cost) == (12, 0)
    assert brute_force_cheapest(ts, formula, weights, 6)[0] == (12, 0)
    # with a cheap stay in R2 the cycle comes first: the stay wins, with the prefix that meets the formula
    ts = make_ts(states, ts.labels, "R1", set(ts.edges) | {("R2", "R2")})
    p = plan(ts, formula, {**weights, ("R2", "R2"): 1})
    check_plan(ts, formula, p)
    assert p.prefix == ("R1", "R2", "R1") and p.cycle == ("R2",) and (p.cycle_cost, p.prefix_cost) == (1, 17)


def test_cycle_cost_comes_before_prefix_cost():
    """A dear way into a cheap cycle beats a cheap way into a dear one (the cycle is paid every lap)."""
    ts = make_ts(("R1", "R2", "R3"), {"R1": "p1", "R2": "p2", "R3": "p3"}, "R1",
                 [("R1", "R2"), ("R2", "R1"), ("R1", "R3"), ("R3", "R1"), ("R2", "R3"), ("R3", "R2")])
    formula = "G F p2 & G F p3"
    weights = {("R1", "R2"): 1, ("R2", "R1"): 1, ("R1", "R3"): 1, ("R3", "R1"): 1, ("R2", "R3"): 9,
               ("R3", "R2"): 1}
    p = plan(ts, formula, weights)
    check_plan(ts, formula, p)
    # (R2 R3) costs 10 a lap; (R3 R2 R1)... costs 3; hops alone takes a 2-region cycle
    assert (p.cycle_cost, p.prefix_cost) == brute_force_cheapest(ts, formula, weights, 6)[0] == (3, 0)
    assert len(plan(ts, formula, "hops").cycle) == 2


def test_steps_and_transmissions_costs_on_a_stored_abstraction():
    ab = toy_abstraction()
    ts = ab.transition_system()
    for cost, per_edge in (("steps", FILE_L), ("transmissions", FILE_TX)):
        p = plan(ab, PHI1, cost)
        check_plan(ts, PHI1, p)
        assert p.cost == cost and p.cycle == ("R2", "R3", "R4", "R1")
        assert p.cycle_cost == sum(per_edge.values())
    assert plan(ab, PHI1).cost == "transmissions"  # the default on an abstraction
    stay = plan(ab, PHI3, "transmissions")
    assert stay.cycle == ("R4",) and stay.cycle_cost == pytest.approx(1 / 3) and stay.prefix_cost == 10 + 10
    assert plan(ts, PHI1).cost == "hops"  # a bare transition system has no costs
    old = toy_abstraction(stored_costs=False)  # an abstraction without stored costs: steps only
    with pytest.raises(PlanningError, match="stores no transmission costs"):
        plan(old, PHI1, "transmissions")
    assert plan(old, PHI1, "steps").cycle_cost == sum(FILE_L.values())
    with pytest.raises(PlanningError, match="needs an abstraction"):
        plan(ts, PHI1, "steps")
    for bad in ("", "Steps", 3, "fuel"):
        with pytest.raises(PlanningError, match="cost: expected one of hops, steps, transmissions"):
            plan(ab, PHI1, bad)  # type: ignore[arg-type]
    for w in (0, -1, float("nan"), float("inf"), "1"):
        weights = {e: 1 for e in ts.edges}
        weights[("R1", "R2")] = w
        with pytest.raises(PlanningError, match="R1->R2 must be a finite positive number"):
            plan(ts, PHI1, weights)
    with pytest.raises(PlanningError, match="no weight for the transition"):
        plan(ts, PHI1, {("R1", "R2"): 1})
    assert COSTS == ("hops", "steps", "transmissions")


# ------------------------------------------------------ missing transitions
def test_missing_transition_is_avoided(example):
    edges = set(example.edges) - {("R3", "R4")}
    ts = make_ts(example.states, example.labels, example.init, edges)
    p = plan(ts, PHI3)
    check_plan(ts, PHI3, p)
    assert ("R3", "R4") not in p.pairs
    assert p.length == brute_force_length(ts, PHI3, 6) == 4
    edges -= {("R4", "R4")}
    ts = make_ts(example.states, example.labels, example.init, edges)
    with pytest.raises(PlanningError) as err:
        plan(ts, PHI3)
    msg = str(err.value)
    assert "no plan" in msg and "R4->R4" in msg and "\n" not in msg
    assert brute_force_length(ts, PHI3, 6) is None


def test_no_plan_names_the_missing_transitions(example):
    ts = make_ts(example.states, example.labels, "R2", [("R2", "R1"), ("R1", "R2"), ("R1", "R1")])
    with pytest.raises(PlanningError, match=r"no plan .* needs R2->R3, R3->R4, R4->R4") as err:
        plan(ts, PHI3)
    assert "\n" not in str(err.value)
    with pytest.raises(PlanningError, match="starts in the initial region R2"):
        plan(example, "p1 & G F p3")


# ------------------------------------------------------------- bad input
@pytest.mark.parametrize("formula, match", [
    ("G(F p1 & ", r"does not parse: .* at column \d+"),
    ("F p3 ) ", r"does not parse: .*closing parenthesis at column 6"),
    ("", "does not parse"),
    ("F p5 & G F p1", "unknown proposition.*p5"),
    ("G(F p1 & X p2)", "not stutter-invariant.*Definitions 1-2"),
    ("X p1", "not stutter-invariant"),
    ("F p1 & G !p1", "unsatisfiable"),
    ("false", "unsatisfiable"),
    ("F(p1 & p2)", "unsatisfiable on words where exactly one"),
    ("true", "trivially true"),
    ("G F p1 | !G F p1", "trivially true"),
    ("G(p1 | p2 | p3 | p4)", "trivially true on words where exactly one"),
    ("{p1;p2}[]-> p3", "PSL"),
])
def test_bad_formulas_give_one_line(example, formula, match):
    with pytest.raises(PlanningError, match=match) as err:
        plan(example, formula)
    assert "\n" not in str(err.value)


def test_bad_transition_systems(example):
    with pytest.raises(PlanningError, match="initial state 'R9'"):
        plan(make_ts(REGIONS, example.labels, "R9", example.edges), PHI1)
    with pytest.raises(PlanningError, match="no label for state"):
        plan(make_ts(REGIONS, {"R1": "p1"}, "R1", example.edges), "F p1")
    with pytest.raises(PlanningError, match="unknown state"):
        plan(make_ts(REGIONS, example.labels, "R2", set(example.edges) | {("R2", "R7")}), PHI1)
    with pytest.raises(PlanningError, match="must be a string"):
        plan(example, None)  # type: ignore[arg-type]


# ----------------------------------------------------------------- accepts
def test_accepts_writes_full_assignments():
    props = ["p1", "p2", "p3", "p4"]
    # with bare letters, 'p2; cycle{p3}' would pass: p4 left free (IMPLEMENTATION-NOTES 5)
    assert not accepts(PHI3, ["p2"], ["p3"], props)
    assert accepts(PHI3, ["p2", "p3"], ["p4"], props)
    assert accepts(PHI1, [], ["p1", "p2", "p3", "p4"], props)
    assert not accepts(PHI1, [], ["p1", "p2", "p3"], props)
    assert accepts("G !p4", ["p1"], ["p2", "p3"], props)
    with pytest.raises(PlanningError, match="empty cycle"):
        accepts(PHI3, ["p1"], [], props)
    with pytest.raises(PlanningError, match="letter 'p7'"):
        accepts(PHI3, ["p7"], ["p4"], props)
    with pytest.raises(PlanningError, match="not among the word's propositions"):
        accepts("F p9", [], ["p1"], props)


# --------------------------------------------------------------------- CLI
#: Stored costs of the example-like toy below: cheap one way round (R1 R2 R3 R4), dear the other.
FILE_L = {("R1", "R2"): 100, ("R2", "R3"): 100, ("R3", "R4"): 100, ("R4", "R1"): 100}
FILE_TX = {("R1", "R2"): 10, ("R2", "R3"): 10, ("R3", "R4"): 10, ("R4", "R1"): 10}


def toy_abstraction(drop=frozenset(), stored_costs=True):
    """An in-memory abstraction with the example's transition system and made-up costs (no tubes).

    Its transitions have ``L`` (from FILE_L, else 300) and, with ``stored_costs``, a stored
    ``transmissions_lower_bound`` (from FILE_TX, else 50; a stay 1/3 per step). It is never saved:
    the abstraction gate refuses a file without tubes or scenario (the CLI tests use the real file).
    """
    trans = {(a, b): Transition(a, b, (a, b) not in drop, None if (a, b) not in drop else "test",
                                FILE_L.get((a, b), 300), (),
                                transmissions_lower_bound=FILE_TX.get((a, b), 50) if stored_costs else None)
             for a in REGIONS for b in REGIONS if a != b}
    loops = {r: SelfLoop(r, (r, r) not in drop, None, np.zeros((0, 2)), np.zeros((0, 2)),
                         1 / 3 if stored_costs else None) for r in REGIONS}
    return Abstraction("0" * 64, {}, np.eye(2), np.eye(2), np.zeros((4, 2)), REGIONS,
                       {r: "p" + r[1] for r in REGIONS}, "R2", trans, loops)


def save_example_abstraction(path, source, drop=frozenset()):
    """The example's abstraction file (``source``) with the pairs and self-loops in ``drop`` marked missing.

    A real, certified file: the abstraction gate refuses a file without tubes or scenario.
    """
    doc = json.loads(source.read_text())
    for t in doc["transitions"]:
        if (t["source"], t["target"]) in drop:
            t.update(exists=False, reason="dropped by the test", L=0, samples=[])
    for s in doc["self_loops"]:
        if (s["region"], s["region"]) in drop:
            s.update(exists=False, reason="dropped by the test")
    path.write_text(json.dumps(doc))
    return path


def test_cli_plan_prints_the_plan(tmp_path, capsys, paper_abstraction_path):
    path = save_example_abstraction(tmp_path / "ab.json", paper_abstraction_path)
    assert cli.main(["plan", str(path), "--spec", PHI3, "--cost", "hops"]) == 0
    out = capsys.readouterr().out
    assert "R2 R3 (R4)^w" in out and "p2 p3" in out and "automaton" in out and "3 symbols" in out
    assert cli.main(["plan", str(path), "--spec", PHI1, "--json", "--cost", "hops"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["length"] == 4 and d["automaton"]["states"] == 1 and d["cost"]["name"] == "hops"
    ts = load_abstraction(path).transition_system()
    assert is_lasso_of(ts, d["prefix"], d["cycle"])
    assert accepts(PHI1, d["prefix_propositions"], d["cycle_propositions"], ts.propositions)


@pytest.mark.parametrize("spec", ["X p3", "F p3 & ", "F p8", "G(p1 | p2 | p3 | p4)"])
def test_cli_bad_spec_is_one_line_exit_2(tmp_path, capsys, spec, paper_abstraction_path):
    path = save_example_abstraction(tmp_path / "ab.json", paper_abstraction_path)
    assert cli.main(["plan", str(path), "--spec", spec]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ncs-ltl: error: ") and err.count("\n") == 1


def test_cli_plan_accepts_paper_formula_names_and_costs(tmp_path, capsys, paper_abstraction_path):
    """phi1/phi2/phi3 name the paper's formulas here too; --cost picks what is least (default transmissions)."""
    path = save_example_abstraction(tmp_path / "ab.json", paper_abstraction_path)
    doc = json.loads(path.read_text())
    stored = {(t["source"], t["target"]): t["transmissions_lower_bound"] for t in doc["transitions"] if t["exists"]}
    lengths = {(t["source"], t["target"]): t["L"] for t in doc["transitions"] if t["exists"]}
    assert cli.main(["plan", str(path), "--spec", "phi1", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    cyc = d["cycle"]
    lap = list(zip(cyc, cyc[1:] + cyc[:1]))
    assert d["formula"] == PHI1 and d["cost"]["name"] == "transmissions"
    assert d["cost"]["cycle"] == pytest.approx(sum(stored[p] for p in lap))
    assert cli.main(["plan", str(path), "--spec", "phi1", "--json", "--cost", "hops"]) == 0
    hop = json.loads(capsys.readouterr().out)["cycle"]
    assert d["cost"]["cycle"] <= sum(stored[p] for p in zip(hop, hop[1:] + hop[:1]))  # never dearer than hops
    assert cli.main(["plan", str(path), "--spec", "phi3", "--cost", "steps", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["cycle"] == ["R4"] and d["cost"]["name"] == "steps"
    w = d["prefix"] + d["cycle"]
    assert d["cost"]["prefix"] == sum(lengths[p] for p in zip(w, w[1:]))


@pytest.mark.parametrize("cost", ["", "energy", "Hops", " "])
def test_cli_bad_cost_is_one_line_exit_2(tmp_path, capsys, cost, paper_abstraction_path):
    path = save_example_abstraction(tmp_path / "ab.json", paper_abstraction_path)
    assert cli.main(["plan", str(path), "--spec", "phi1", "--cost", cost]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ncs-ltl: error: cost: expected one of hops, steps, transmissions") and err.count("\n") == 1


def test_cli_no_plan_and_missing_file(tmp_path, capsys, paper_abstraction_path):
    path = save_example_abstraction(tmp_path / "ab.json", paper_abstraction_path,
                                    drop={("R3", "R4"), ("R4", "R4"), ("R1", "R4"), ("R2", "R4")})
    assert cli.main(["plan", str(path), "--spec", PHI3, "--cost", "hops"]) == 2
    err = capsys.readouterr().err
    assert "no plan" in err and err.count("\n") == 1
    assert cli.main(["plan", str(tmp_path / "nope.json"), "--spec", PHI3]) == 2
    assert "no such abstraction file" in capsys.readouterr().err


@pytest.mark.parametrize("formula", [PHI1, PHI2, PHI3])
def test_cli_on_the_built_example_abstraction(paper_abstraction_path, capsys, formula):
    """The three formulas over the abstraction the pipeline really builds (session fixture)."""
    assert cli.main(["plan", str(paper_abstraction_path), "--spec", formula, "--json", "--cost", "hops"]) == 0
    d = json.loads(capsys.readouterr().out)
    ts = load_abstraction(paper_abstraction_path).transition_system()
    assert is_lasso_of(ts, d["prefix"], d["cycle"])
    g = ts.labels
    assert accepts(formula, [g[s] for s in d["prefix"]], [g[s] for s in d["cycle"]], ts.propositions)
    assert d["length"] == brute_force_length(ts, formula, d["length"])


def test_plans_from_a_start_region_against_brute_force():
    """plan(..., start=s) is the least plan of the same system started in s, against every lasso from s.

    Issue 12: re-planning while the robot runs. Checked in symbols and in weights, against the enumeration of
    every lasso from s.
    """
    from ncs_ltl.planning import from_start

    props = ["p1", "p2", "p3"]
    rng = random.Random(12)
    bound = 6
    formulas = random_formulas(30, props, seed=31)
    compared = 0
    for formula, ts in random_cases(rng, props, formulas):
        start = rng.choice(ts.states)
        moved = from_start(ts, start)
        weights = random_weights(rng, ts)
        for cost in (None, weights):
            brute = (brute_force_length(moved, formula, bound) if cost is None
                     else brute_force_cheapest(moved, formula, weights, bound))
            try:
                p = plan(ts, formula, cost, start=start)
            except PlanningError as exc:
                assert "no plan" in str(exc) and "\n" not in str(exc), str(exc)
                assert brute is None, (formula, ts, start, brute)
                compared += 1
                continue
            assert (p.prefix + p.cycle)[0] == start
            check_plan(moved, formula, p)
            if cost is None:
                assert brute == p.length if p.length <= bound else brute is None, (formula, ts, start, p.word())
            elif brute is not None:
                key = lasso_costs(weights, p.prefix, p.cycle)
                assert key <= brute[0] and (p.length > bound or key == brute[0]), (formula, ts, start, p.word())
            compared += 1
    assert compared == 4 * len(formulas)
