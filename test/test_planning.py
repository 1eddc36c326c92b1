"""High-level planning (issue 3): LTL -> Büchi -> product -> shortest lasso.

Every plan is re-checked independently of the planner: its word is fed to Spot
(:func:`ncs_ltl.planning.accepts`, parse_word + intersection), its transitions
are looked up in ``delta``, and its length is compared with a brute-force
enumeration of lassos that never touches the product search.
"""

from __future__ import annotations

import itertools
import json
import random
from dataclasses import FrozenInstanceError

import pytest
import spot

from ncs_ltl import cli
from ncs_ltl.abstraction.system import load_abstraction
from ncs_ltl.errors import PlanningError
from ncs_ltl.planning import Plan, accepts, check_formula, plan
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


def brute_force_length(ts: TransitionSystem, formula: str, bound: int) -> int | None:
    """Fewest symbols of a lasso accepted by Spot, enumerating every lasso up to ``bound``."""
    g, props = ts.labels, ts.propositions
    verdict: dict[tuple, bool] = {}
    for total in range(1, bound + 1):
        for rest in itertools.product(ts.states, repeat=total - 1):
            path = (ts.init,) + rest
            for k in range(total):
                prefix, cycle = path[:k], path[k:]
                if not is_lasso_of(ts, prefix, cycle):
                    continue
                word = (tuple(g[s] for s in prefix), tuple(g[s] for s in cycle))
                if word not in verdict:
                    verdict[word] = accepts(formula, word[0], word[1], props)
                if verdict[word]:
                    return total
    return None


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
    p = plan(ab, PHI3)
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
    for formula in formulas:
        for _ in range(2):
            ts = random_ts(rng, props)
            if set(ts.propositions) != set(props + ["q"]):
                # keep the alphabet of the formula check: add an unreachable 'q' region
                ts = make_ts(ts.states + ("Rq",), {**ts.labels, "Rq": "q"}, ts.init, ts.edges)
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
    assert cli.main(["plan", str(path), "--spec", PHI3]) == 0
    out = capsys.readouterr().out
    assert "R2 R3 (R4)^w" in out and "p2 p3" in out and "automaton" in out and "3 symbols" in out
    assert cli.main(["plan", str(path), "--spec", PHI1, "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["length"] == 4 and d["automaton"]["states"] == 1
    ts = load_abstraction(path).transition_system()
    assert is_lasso_of(ts, d["prefix"], d["cycle"])
    assert accepts(PHI1, d["prefix_propositions"], d["cycle_propositions"], ts.propositions)


@pytest.mark.parametrize("spec", ["X p3", "F p3 & ", "F p8", "G(p1 | p2 | p3 | p4)"])
def test_cli_bad_spec_is_one_line_exit_2(tmp_path, capsys, spec, paper_abstraction_path):
    path = save_example_abstraction(tmp_path / "ab.json", paper_abstraction_path)
    assert cli.main(["plan", str(path), "--spec", spec]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ncs-ltl: error: ") and err.count("\n") == 1


def test_cli_no_plan_and_missing_file(tmp_path, capsys, paper_abstraction_path):
    path = save_example_abstraction(tmp_path / "ab.json", paper_abstraction_path,
                                    drop={("R3", "R4"), ("R4", "R4"), ("R1", "R4"), ("R2", "R4")})
    assert cli.main(["plan", str(path), "--spec", PHI3]) == 2
    err = capsys.readouterr().err
    assert "no plan" in err and err.count("\n") == 1
    assert cli.main(["plan", str(tmp_path / "nope.json"), "--spec", PHI3]) == 2
    assert "no such abstraction file" in capsys.readouterr().err


@pytest.mark.parametrize("formula", [PHI1, PHI2, PHI3])
def test_cli_on_the_built_example_abstraction(paper_abstraction_path, capsys, formula):
    """The three formulas over the abstraction the pipeline really builds (session fixture)."""
    assert cli.main(["plan", str(paper_abstraction_path), "--spec", formula, "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    ts = load_abstraction(paper_abstraction_path).transition_system()
    assert is_lasso_of(ts, d["prefix"], d["cycle"])
    g = ts.labels
    assert accepts(formula, [g[s] for s in d["prefix"]], [g[s] for s in d["cycle"]], ts.propositions)
    assert d["length"] == brute_force_length(ts, formula, d["length"])
