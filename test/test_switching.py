# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Task switches (issue 12, offline part): a new formula while the robot runs, switched at a safe point.

Every switched run is re-checked by :func:`verify_switched_run`, which uses only
the stored tubes, the scenario's polytopes and Spot (not the controller); the
safe points are also re-checked here directly against the scenario's regions
and the transitions' lengths, and the checker itself is shown to catch a switch
in the middle of a transition.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from ncs_ltl.cli import main as cli_main
from ncs_ltl.control import SelfTriggeredController, SwitchingController, SwitchRecord
from ncs_ltl.control.switching import request_status
from ncs_ltl.errors import ControlError, PlanningError
from ncs_ltl.planning import accepts, plan
from ncs_ltl.simulation import PAPER_FORMULAS, Plant, make_disturbance, simulate, verify_switched_run

PHI1, PHI2, PHI3 = PAPER_FORMULAS["phi1"], PAPER_FORMULAS["phi2"], PAPER_FORMULAS["phi3"]
STEPS = 1600
SWITCHES = [(500, PHI3), (1100, PHI2)]


@pytest.fixture(scope="module")
def phi1_plan(paper_abstraction):
    return plan(paper_abstraction, PHI1)


@pytest.fixture(scope="module")
def switched_runs(paper_scenario, paper_abstraction, phi1_plan):
    """phi1, then phi3 asked at step 500, then phi2 asked at step 1100: 1,600 steps, three seeds, two disturbances."""
    return {(d, s): simulate(paper_scenario, paper_abstraction, phi1_plan, STEPS, d, s, switches=SWITCHES)
            for d in ("uniform", "adversarial") for s in ((0, 1, 2) if d == "uniform" else (0,))}


def _in_region(scenario, name, x, tol=1e-6):
    P = scenario.region(name).polytope
    return bool(np.all(P.H @ x <= P.b + tol))


# ---------------------------------------------------------------- planning from a region
@pytest.mark.parametrize("start", ["R1", "R2", "R3", "R4"])
@pytest.mark.parametrize("name", list(PAPER_FORMULAS))
def test_plan_from_a_start_region(paper_abstraction, start, name):
    ab = paper_abstraction
    p = plan(ab, PAPER_FORMULAS[name], start=start)
    assert (p.prefix + p.cycle)[0] == start
    labels = ab.labels
    assert accepts(PAPER_FORMULAS[name], [labels[r] for r in p.prefix], [labels[r] for r in p.cycle],
                   [labels[s] for s in ab.states])
    ts = ab.transition_system()
    w = p.prefix + p.cycle
    assert all((a, b) in ts.edges for a, b in zip(w, w[1:] + (p.cycle[0],)))


def test_plan_from_a_region_refuses_what_cannot_start_there(paper_abstraction):
    with pytest.raises(PlanningError, match="start region R3") as e:
        plan(paper_abstraction, "p1 & G F p2", start="R3")
    assert "\n" not in str(e.value)
    with pytest.raises(PlanningError, match="start: 'R9' is not a region"):
        plan(paper_abstraction, PHI1, start="R9")


# ---------------------------------------------------------------- the three-segment run
def test_three_segments_switch_at_safe_points_and_keep_every_guarantee(paper_scenario, paper_abstraction,
                                                                       switched_runs):
    sc, ab = paper_scenario, paper_abstraction
    for (dist, seed), r in switched_runs.items():
        assert [rec.accepted for rec in r.switches] == [True, True]
        assert [s.formula for s in r.segments] == [PHI1, PHI3, PHI2]
        assert r.outside_packets == 0
        comm = set(r.comm_steps.tolist())
        for prev, seg, rec in zip(r.segments, r.segments[1:], r.switches):
            J, h = seg.step, seg.start
            # Safe point, checked here from the scenario and the transitions' lengths alone.
            assert J in comm, f"{dist} {seed}: switch step {J} is not a communication step"
            assert _in_region(sc, h, r.states[J])
            assert (seg.prefix + seg.cycle)[0] == h
            assert rec.step <= J and rec.took_over == J and seg.requested == rec.step
            assert rec.step == min(k for k in comm if k >= (500 if rec.request == 0 else 1100))
        chk = verify_switched_run(sc, ab, r.segments, r.states, r.comm_steps)
        assert chk.ok, chk.problems
        for s in chk.segments:
            assert s.check.tube_exits == 0 and s.check.trace_violations == 0 and s.check.accepted is True
            assert s.switch_problem is None
        assert [s.finished for s in chk.segments] == [True, True, False]
        assert sum(s.transmissions for s in chk.segments) == r.transmissions


def test_before_the_switch_the_run_is_the_old_plans(paper_scenario, paper_abstraction, phi1_plan, switched_runs):
    """Up to the switch step the states are those of the run without any request (the same inputs)."""
    plain = simulate(paper_scenario, paper_abstraction, phi1_plan, STEPS, "uniform", 0)
    r = switched_runs[("uniform", 0)]
    J = r.segments[1].step
    assert np.array_equal(plain.states[:J + 1], r.states[:J + 1])
    assert np.array_equal(plain.inputs[:J], r.inputs[:J])


def test_packets_are_only_ever_shortened_before_the_switch(paper_scenario, paper_abstraction, phi1_plan,
                                                           switched_runs):
    """Each packet of the old plan is the plain controller's, or a prefix of it ending at the junction."""
    r = switched_runs[("uniform", 0)]
    J = r.segments[1].step
    plain = SelfTriggeredController.from_plan(paper_abstraction, phi1_plan, 10, scenario=paper_scenario)
    cut = 0
    for k, ls in zip(r.comm_steps, r.l_star):
        if k >= J:
            break
        pk = plain.packet(int(k), r.states[k])
        assert ls <= pk.l_star
        np.testing.assert_array_equal(r.inputs[k:k + ls], pk.inputs[:ls])
        cut += int(ls < pk.l_star)
        if ls < pk.l_star:
            assert k + ls == J  # ended early exactly at the junction into the new start region
    assert cut <= 1


def test_new_plan_step_index_restarts_at_the_switch(paper_scenario, paper_abstraction, phi1_plan):
    ctrl = SwitchingController.from_plan(paper_abstraction, phi1_plan, 10, scenario=paper_scenario)
    r = simulate(paper_scenario, paper_abstraction, phi1_plan, 900, "uniform", 0, controller=ctrl,
                 switches=[(500, PHI3)])
    seg = r.segments[1]
    pk = ctrl.packet(seg.step, r.states[seg.step])
    assert pk.segment == 1 and pk.pair == 0 and pk.step == 0 and pk.k == seg.step
    fresh = SelfTriggeredController(paper_abstraction, seg.prefix, seg.cycle, 10, scenario=paper_scenario,
                                    start=seg.start)
    k2 = int(r.comm_steps[r.comm_steps > seg.step][0])
    a, b = ctrl.packet(k2, r.states[k2]), fresh.packet(k2 - seg.step, r.states[k2])
    np.testing.assert_array_equal(a.inputs, b.inputs)
    assert a.next_comm_step - k2 == b.l_star


def test_switch_in_a_final_stay_is_immediate(paper_scenario, paper_abstraction):
    p3 = plan(paper_abstraction, PHI3)
    r = simulate(paper_scenario, paper_abstraction, p3, 1400, "uniform", 0, switches=[(1000, PHI2)])
    rec = r.switches[0]
    assert rec.accepted and rec.start == p3.cycle[0] and rec.took_over == rec.step
    assert verify_switched_run(paper_scenario, paper_abstraction, r.segments, r.states, r.comm_steps).ok


def test_switch_at_the_start_is_immediate(paper_scenario, paper_abstraction, phi1_plan):
    r = simulate(paper_scenario, paper_abstraction, phi1_plan, 600, "uniform", 0, switches=[(0, PHI3)])
    assert r.switches[0].took_over == 0 and r.segments[1].start == paper_abstraction.init
    assert [s.step for s in r.segments] == [0, 0]  # the first plan never answered
    chk = verify_switched_run(paper_scenario, paper_abstraction, r.segments, r.states, r.comm_steps)
    assert chk.ok and chk.segments[0].transmissions == 0


def test_the_cost_applies_to_the_new_plan(paper_scenario, paper_abstraction, phi1_plan):
    for cost in ("hops", "steps", "transmissions"):
        ctrl = SwitchingController.from_plan(paper_abstraction, phi1_plan, 10, scenario=paper_scenario, cost=cost)
        ctrl.packet(0, paper_scenario.x0)
        rec = ctrl.request(PHI2, ctrl.next_step)
        want = plan(paper_abstraction, PHI2, cost, start=rec.start)
        assert (rec.prefix, rec.cycle, rec.cost) == (want.prefix, want.cycle, cost)


def test_optimized_packets_switch_safely_too(paper_scenario, paper_abstraction, phi1_plan):
    r = simulate(paper_scenario, paper_abstraction, phi1_plan, 1200, "uniform", 3, strategy="optimized",
                 switches=[(300, PHI3), (900, PHI2)])
    assert [rec.took_over is not None for rec in r.switches] == [True, True]
    chk = verify_switched_run(paper_scenario, paper_abstraction, r.segments, r.states, r.comm_steps)
    assert chk.ok, chk.problems


# ---------------------------------------------------------------- refusals
def heading_at(sc, ab, first_plan, k):
    """The region the robot is heading to when a request is decided at step ``k`` (a probe request says)."""
    probe = SwitchingController.from_plan(ab, first_plan, 10, scenario=sc)
    probe.packet(0, sc.x0)
    return probe.request(PHI2, k).start


BAD = [
    ("p1 & (", "does not parse"),
    ("G F p9", "unknown proposition"),
    ("F G p1 & F G p2", "unsatisfiable"),
    ("G <another region>", "no plan"),  # 'always in a region' the robot is not heading to: no word from there
    ("F p3 & X p4", "not stutter-invariant"),
    ("", "empty"),
    (None, "must be a string"),
    (42, "must be a string"),
]


@pytest.mark.parametrize("formula, reason", BAD)
def test_bad_formulas_are_refused_with_a_one_line_reason(paper_scenario, paper_abstraction, phi1_plan, formula,
                                                         reason):
    ctrl = SwitchingController.from_plan(paper_abstraction, phi1_plan, 10, scenario=paper_scenario)
    plain = SelfTriggeredController.from_plan(paper_abstraction, phi1_plan, 10, scenario=paper_scenario)
    x = paper_scenario.x0
    ctrl.packet(0, x)
    k = 500
    if formula == "G <another region>":
        h = heading_at(paper_scenario, paper_abstraction, phi1_plan, k)
        formula = "G " + next(paper_abstraction.labels[r] for r in paper_abstraction.states if r != h)
    rec = ctrl.request(formula, k)
    assert not rec.accepted and reason in rec.reason and "\n" not in rec.reason
    assert ctrl.pending is None and len(ctrl.segments) == 1
    a, b = ctrl.packet(k, x), plain.packet(k, x)
    np.testing.assert_array_equal(a.inputs, b.inputs)
    assert a.next_comm_step == b.next_comm_step


def test_unsatisfiable_on_the_abstraction_is_refused(paper_scenario, paper_abstraction):
    """Without R4's self-loop, 'stay in R4' has no plan on the abstraction (it has one on words)."""
    ab = paper_abstraction
    loops = dict(ab.self_loops)
    loops["R4"] = dataclasses.replace(loops["R4"], exists=False, reason="removed for the test")
    ab2 = dataclasses.replace(ab, self_loops=loops)
    ctrl = SwitchingController.from_plan(ab2, plan(ab2, PHI1), 10, scenario=paper_scenario)
    rec = ctrl.request("F G p4")
    assert not rec.accepted and "no plan" in rec.reason and "R4->R4" in rec.reason and "\n" not in rec.reason


def test_a_refused_formula_leaves_the_run_bit_identical(paper_scenario, paper_abstraction, phi1_plan):
    sc, ab = paper_scenario, paper_abstraction
    plain = simulate(sc, ab, phi1_plan, STEPS, "uniform", 0)
    # 'Always in a region' the robot is not heading to at 1200 has no plan (where it heads depends on the tubes).
    h = heading_at(sc, ab, phi1_plan, 1200)
    always = "G " + next(ab.labels[r] for r in ab.states if r != h)
    bad = [(100, "p1 & ("), (500, "G F p9"), (800, "F p3 & X p4"), (900, "F G p1 & F G p2"), (1200, always)]
    r = simulate(sc, ab, phi1_plan, STEPS, "uniform", 0, switches=bad)
    assert [rec.accepted for rec in r.switches] == [False] * 5
    assert len(r.segments) == 1
    for f in ("states", "inputs", "disturbances", "comm_steps", "l_star"):
        assert np.array_equal(getattr(plain, f), getattr(r, f)), f
    assert plain.statuses == r.statuses


# ---------------------------------------------------------------- a flood of requests
def test_a_flood_leaves_at_most_one_pending_switch_the_last_accepted(paper_scenario, paper_abstraction, phi1_plan):
    ctrl = SwitchingController.from_plan(paper_abstraction, phi1_plan, 10, scenario=paper_scenario)
    rng = np.random.default_rng(0)
    pool = [PHI2, PHI3, "G(F p1 & F p3)", "F p4 & F G p1", "p1 & (", "G F p9", "F p3 & X p4"]
    x = paper_scenario.x0
    ctrl.packet(0, x)
    last_accepted = None
    for i in range(100):
        rec = ctrl.request(pool[rng.integers(len(pool))], ctrl.next_step)
        last_accepted = rec if rec.accepted else last_accepted
        status = request_status(ctrl.history)
        assert status.count("pending") <= 1
        assert ctrl.pending == last_accepted
    assert len(ctrl.history) == 100 and len(ctrl.segments) == 1
    # The run goes on: only the last accepted request ever takes over.
    plant = Plant(paper_scenario.model, x, make_disturbance("uniform", paper_scenario.W, 0))
    while plant.k < 900 and len(ctrl.segments) == 1:
        for u in ctrl.packet(plant.k, plant.x).inputs:
            plant.step(u)
    status = request_status(ctrl.history)
    assert status.count("switched") == 1 and status.count("pending") == 0
    assert ctrl.history[status.index("switched")].request == last_accepted.request
    assert all(s in ("refused", "superseded", "switched") for s in status)


def test_a_flood_over_many_steps_in_the_offline_loop(paper_scenario, paper_abstraction, phi1_plan):
    """100 requests, one per step from 400 on: every switch is safe.

    Each request that took over was the last accepted one when it did.
    """
    sc, ab = paper_scenario, paper_abstraction
    pool = [PHI2, PHI3, "G F p9", PHI1]
    flood = [(400 + i, pool[i % len(pool)]) for i in range(100)]
    r = simulate(sc, ab, plan(ab, PHI1), 1200, "uniform", 0, switches=flood)
    assert len(r.switches) == 100
    for rec in r.switches:
        if rec.took_over is not None:
            decided = [o for o in r.switches if o.accepted and o.step <= rec.took_over]
            assert decided[-1].request == rec.request
    assert request_status(r.switches).count("pending") <= 1
    chk = verify_switched_run(sc, ab, r.segments, r.states, r.comm_steps)
    assert chk.ok, chk.problems


# ---------------------------------------------------------------- replay
def test_a_controller_given_the_history_answers_identically(paper_scenario, paper_abstraction, phi1_plan,
                                                            switched_runs):
    r = switched_runs[("uniform", 1)]
    records = json.loads(json.dumps([rec.to_dict() for rec in r.switches]))  # as announced
    again = SwitchingController.from_plan(paper_abstraction, phi1_plan, 10, scenario=paper_scenario,
                                          history=records)
    assert again.segments == r.segments
    for k, ls in zip(r.comm_steps, r.l_star):
        pk = again.packet(int(k), r.states[k])
        assert pk.next_comm_step - k == ls
        n = min(ls, STEPS - k)
        np.testing.assert_array_equal(pk.inputs[:n], r.inputs[k:k + n])


@pytest.mark.parametrize("restart", [450, 600, 1000, 1300])
def test_a_restarted_controller_continues_the_run_exactly(paper_scenario, paper_abstraction, phi1_plan,
                                                          switched_runs, restart):
    """Restart at a communication step with only the records known by then: the rest of the run is the same."""
    sc, ab = paper_scenario, paper_abstraction
    r = switched_runs[("uniform", 0)]
    T = int(r.comm_steps[r.comm_steps >= restart][0])
    known = [dataclasses.replace(rec, took_over=rec.took_over if (rec.took_over or 10**9) < T else None)
             for rec in r.switches if rec.step < T]
    ctrl = SwitchingController.from_plan(ab, phi1_plan, 10, scenario=sc, history=known)
    later = [(rec.step, rec.formula) for rec in r.switches if rec.step >= T]
    dist = make_disturbance("uniform", sc.W, 0)
    plant = Plant(sc.model, r.states[T], dist)
    plant.k = T
    X = [r.states[T]]
    todo = list(later)
    while plant.k < STEPS:
        while todo and todo[0][0] <= plant.k:
            ctrl.request(todo.pop(0)[1], plant.k)
        pk = ctrl.packet(plant.k, plant.x)
        for u in pk.inputs:
            if plant.k >= STEPS:
                break
            X.append(plant.step(u))
    assert np.array_equal(np.array(X), r.states[T:])
    assert ctrl.segments == r.segments


def test_switch_records_round_trip_and_malformed_ones_are_one_line(switched_runs):
    for rec in switched_runs[("uniform", 0)].switches:
        assert SwitchRecord.from_dict(json.loads(json.dumps(rec.to_dict()))) == rec
    for bad in ({}, {"request": 0, "formula": "F p1", "step": -1, "accepted": True},
                {"request": 0, "formula": "F p1", "step": 3, "accepted": "yes"},
                {"request": 0, "formula": "F p1", "step": 3, "accepted": True},
                {"request": 0, "formula": "F p1", "step": 3, "accepted": False, "took_over": 5}, [1, 2]):
        with pytest.raises(ControlError) as e:
            SwitchRecord.from_dict(bad)
        assert "\n" not in str(e.value)


def test_an_inconsistent_history_is_refused(paper_scenario, paper_abstraction, phi1_plan, switched_runs):
    recs = switched_runs[("uniform", 0)].switches
    elsewhere = next(r for r in paper_abstraction.states if r != recs[0].start)
    with pytest.raises(ControlError, match="heading to"):
        SwitchingController.from_plan(paper_abstraction, phi1_plan, 10, scenario=paper_scenario,
                                      history=[dataclasses.replace(recs[0], start=elsewhere)])
    with pytest.raises(ControlError, match="before the previous one"):
        SwitchingController.from_plan(paper_abstraction, phi1_plan, 10, scenario=paper_scenario,
                                      history=[dataclasses.replace(recs[0], took_over=None),
                                               dataclasses.replace(recs[0], request=5, step=100, took_over=None)])
    with pytest.raises(ControlError, match="a later request had replaced it"):
        SwitchingController.from_plan(paper_abstraction, phi1_plan, 10, scenario=paper_scenario,
                                      history=[recs[0], dataclasses.replace(recs[0], request=1, took_over=None)])


def test_a_request_in_the_past_is_an_error(paper_scenario, paper_abstraction, phi1_plan):
    ctrl = SwitchingController.from_plan(paper_abstraction, phi1_plan, 10, scenario=paper_scenario)
    pk = ctrl.packet(0, paper_scenario.x0)
    assert ctrl.next_step == pk.next_comm_step
    with pytest.raises(ControlError, match="in the past"):
        ctrl.request(PHI3, 0)


# ---------------------------------------------------------------- the checker catches bad switches
def test_the_segment_check_catches_an_unsafe_switch(paper_scenario, paper_abstraction, switched_runs):
    sc, ab = paper_scenario, paper_abstraction
    r = switched_runs[("uniform", 0)]
    J = r.segments[1].step
    moved = [r.segments[0], dataclasses.replace(r.segments[1], step=J - 60), r.segments[2]]
    chk = verify_switched_run(sc, ab, moved, r.states, r.comm_steps)
    assert not chk.ok and "inside a transition" in chk.segments[1].switch_problem
    # The same switch step, but not a communication step (drop it from the sends).
    comm = r.comm_steps[r.comm_steps != J]
    chk = verify_switched_run(sc, ab, r.segments, r.states, comm)
    assert "not a communication step" in chk.segments[1].switch_problem
    # A plan that was never followed: its tubes and trace fail.
    wrong = [r.segments[0], dataclasses.replace(r.segments[1], prefix=(), cycle=("R3", "R2")), r.segments[2]]
    chk = verify_switched_run(sc, ab, wrong, r.states, r.comm_steps)
    assert chk.segments[1].check.tube_exits > 0 and not chk.ok


def test_segment_check_bad_input(paper_scenario, paper_abstraction, switched_runs):
    r = switched_runs[("uniform", 0)]
    with pytest.raises(ControlError, match="none given"):
        verify_switched_run(paper_scenario, paper_abstraction, [], r.states)
    with pytest.raises(ControlError, match="not after"):
        verify_switched_run(paper_scenario, paper_abstraction, [r.segments[0], r.segments[2], r.segments[1]],
                            r.states)
    with pytest.raises(ControlError, match="needs a step"):
        verify_switched_run(paper_scenario, paper_abstraction, [{"cycle": ["R2"]}], r.states)


# ---------------------------------------------------------------- the CLI
def test_cli_simulate_with_switches(paper_abstraction_path, paper_example_path, tmp_path, capsys):
    out_json = tmp_path / "s.json"
    rc = cli_main(["simulate", str(paper_example_path), "--abstraction", str(paper_abstraction_path), "--spec", "phi1",
                   "--steps", "1600", "--switch", "500:phi3", "--switch", "1100:G(F p2 & F p3)",
                   "--switch", "700:G F p9", "--json", str(out_json)])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert "every segment checked OK" in out and "refused" in out and "unknown proposition" in out
    d = json.loads(out_json.read_text())[0]
    assert [q["status"] for q in d["requests"]] == ["switched", "refused", "switched"]
    assert [q["asked"] for q in d["requests"]] == [500, 700, 1100]
    assert len(d["segments"]) == 3 and d["ok"]
    assert sum(s["transmissions"] for s in d["segments"]) == d["transmissions"]


@pytest.mark.parametrize("extra, match", [
    (["--spec", "phi1", "--switch", "abc"], "--switch: expected STEP:FORMULA"),
    (["--spec", "phi1", "--switch=-3:phi2"], "--switch: expected STEP:FORMULA"),
    (["--spec", "phi1", "--switch", "40:"], "--switch: expected STEP:FORMULA"),
    (["--all", "--switch", "40:phi2"], "--switch: needs --spec"),
])
def test_cli_switch_errors_are_one_line(paper_abstraction_path, paper_example_path, capsys, extra, match):
    rc = cli_main(["simulate", str(paper_example_path), "--abstraction", str(paper_abstraction_path)] + extra)
    err = capsys.readouterr().err
    assert rc == 2 and match in err and err.count("\n") == 1


# ---------------------------------------------------------------- a plan given with the request (the plan parameter)
def test_a_given_plan_is_checked_and_followed(paper_scenario, paper_abstraction, phi1_plan, switched_runs):
    sc, ab = paper_scenario, paper_abstraction
    r = switched_runs[("uniform", 0)]
    rec = r.switches[0]  # decided at 500
    h = rec.start  # the region the robot is heading to then
    good = plan(ab, PHI2, "hops", start=h)
    wrong = next(x for x in ab.states if x != h)
    lacking = next(x for x in ab.states if x not in (h, "R2", "R3"))  # a lap without R2 or without R3
    for given, why in [(((wrong,), ("R2", "R3")), f"heading to {h}"),
                       (((), (h, lacking)), "does not satisfy"),
                       (((), (h, "R9")), "not a state"),
                       (((), ()), "cycle is empty"),
                       (f"{h} R2", "expected (prefix, cycle)")]:
        ctrl = SwitchingController.from_plan(ab, phi1_plan, 10, scenario=sc)
        got = ctrl.request(PHI2, rec.step, plan=given)
        assert got.start == h
        assert not got.accepted and why in got.reason and "\n" not in got.reason, (given, got.reason)
        assert ctrl.pending is None
    run = simulate(sc, ab, phi1_plan, STEPS, "uniform", 0, switches=[(500, PHI2, (good.prefix, good.cycle))])
    rec2 = run.switches[0]
    assert rec2.accepted and rec2.cost == "given" and (rec2.prefix, rec2.cycle) == (good.prefix, good.cycle)
    assert rec2.as_request() == (rec2.step, PHI2, (good.prefix, good.cycle))
    again = simulate(sc, ab, phi1_plan, STEPS, "uniform", 0, switches=[rec2.as_request()])
    assert np.array_equal(again.states, run.states)
    assert verify_switched_run(sc, ab, run.segments, run.states, run.comm_steps).ok
