# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Per-task figures (issue 8, IMPLEMENTATION-NOTES section 10): laps, stays, the stay's limit.

The functions of :mod:`ncs_ltl.simulation.metrics` are checked on hand-made
runs whose figures are counted by hand, and on real closed-loop runs against
an independent recount: the trace rebuilt step by step with the scenario's
polytopes, laps found by position in the plan's word (not by the greedy
reading the metrics use), sends counted with plain loops.
"""

from __future__ import annotations

import numpy as np
import pytest

from ncs_ltl.geometry import Polytope
from ncs_ltl.simulation import (PAPER_FORMULAS, fit_by_step, lap_ends, lap_figures, plan_word, simulate,
                                stay_figures, stay_limit, summarize_laps, summarize_stays, task_figures, trace_steps,
                                transmission_lower_bound)


# ---------------------------------------------------------------- hand-made runs
def test_trace_steps_drops_pi0_and_collapses_repeats():
    letters, steps = trace_steps([-1, 0, 0, -1, 1, 1, 0, 2, -1, 2, 2])
    assert letters.tolist() == [0, 1, 0, 2] and steps.tolist() == [1, 4, 6, 7]
    letters, steps = trace_steps([-1, -1])
    assert letters.size == 0 and steps.size == 0


def test_laps_are_visits_of_each_cycle_region_in_order():
    # trace A B C A B C A B  entered at 0 10 20 30 40 50 60 70: two laps end at 20 and 50
    letters = list("ABCABCAB")
    steps = [0, 10, 20, 30, 40, 50, 60, 70]
    assert lap_ends(letters, steps, [], list("ABC")).tolist() == [20, 50]
    # a prefix P Q is read first: its visits do not count towards a lap, even of a region the cycle has
    assert lap_ends(list("PQABCAB"), [0, 5, 10, 20, 30, 40, 50], list("PQ"), list("ABC")).tolist() == [30]
    assert lap_ends(list("ABAB"), [0, 1, 2, 3], ["A"], list("BA")).tolist() == [2]
    # a cycle that visits one region twice per lap (R1 R2 R1 R3)
    assert lap_ends(list("ABACABAC"), range(8), [], list("ABAC")).tolist() == [3, 7]
    # a stray region on the way does not break the order
    assert lap_ends(list("AXBC"), [0, 1, 2, 3], [], list("ABC")).tolist() == [3]
    assert lap_ends(list("AB"), [0, 1], [], list("ABC")).size == 0


def test_lap_figures_count_from_the_end_of_one_lap_to_the_end_of_the_next():
    comm = [0, 5, 10, 11, 20, 30, 31, 40, 55, 60]
    f = lap_figures([10, 30, 55], comm)
    assert f.laps == 2 and f.steps_per_lap == (20, 25)
    assert f.transmissions_per_lap == (3, 3)  # (10, 30] holds 11, 20, 30; (30, 55] holds 31, 40, 55
    assert f.lower_bound is None
    assert lap_figures([10], comm).laps == 0 and lap_figures([], comm).laps == 0
    # the bound: a silence of up to 4 steps where fit allows; fit 1 at step 13 (a narrow tube)
    fit = np.full(56, 4)
    fit[13] = 1
    f = lap_figures([10, 30], comm, fit, 4)
    # from the free send at 10 a silence cannot reach 13 (3 steps, fit 1): the next send is at 12 at the latest;
    # from 12, step 13 is one step on (fit 1 suffices): 12 -> 16 -> 20 -> 24 -> 28, silent from 28 past 30
    # -> sends at 12, 16, 20, 24, 28: 5 in (10, 30]
    assert f.lower_bound == 5
    s = summarize_laps([lap_figures([10, 30, 55], comm), lap_figures([0, 40], [0, 8, 16, 24, 32, 40])])
    assert s.kind == "laps" and s.runs == 2 and s.laps == 3
    assert s.steps_per_lap == pytest.approx((20 + 25 + 40) / 3)
    assert s.transmissions_per_lap == (3, 3, 5) and s.transmissions_per_lap_mean == pytest.approx(11 / 3)
    assert s.steps_per_transmission == pytest.approx(85 / 11)
    assert s.lower_bound_per_lap is None  # no fit table given
    assert summarize_laps([lap_figures([5], [0])]).steps_per_lap is None


def test_stay_figures_count_the_way_there_and_the_rate_in_it():
    letters, steps = list("PQR"), [0, 30, 50]
    comm = [0, 10, 20, 30, 40, 50, 53, 56, 59, 62]
    f = stay_figures(letters, steps, list("PQ"), "R", comm, 62)
    assert f.stay_step == 50 and f.transmissions_before == 6 and f.stay_steps == 12 and f.stay_transmissions == 4
    assert f.rate_per_100 == pytest.approx(100 * 4 / 12)
    # R visited during the prefix does not start the stay
    f = stay_figures(list("RPQR"), [0, 5, 9, 20], ["R", "P", "Q"], "R", [0, 20, 23], 26)
    assert f.stay_step == 20 and f.transmissions_before == 2 and f.stay_transmissions == 1
    never = stay_figures(list("PQ"), [0, 30], list("PQ"), "R", comm, 62)
    assert never.stay_step is None and never.rate_per_100 is None
    s = summarize_stays([f, never], 3)
    assert s.kind == "stay" and s.stay_reached == 1 and s.stay_step == (20, 20, 20)
    assert s.stay_rate == pytest.approx(100 / 6) and s.stay_limit_rate == pytest.approx(100 / 3)


def test_stay_limit_in_closed_form():
    box = Polytope.from_box
    W = box([-0.1, -0.1], [0.1, 0.1])
    U = box([-5, -5], [5, 5])
    # A = I: W_j is the box of half-width 0.1 j, which fits in a 1.05 x 1.05 region while 0.2 j <= 1.05
    assert stay_limit(np.eye(2), np.eye(2), W, U, box([0, 0], [1.05, 1.05])) == 5
    # an expanding A: half-width sum_{i<j} 1.1^i 0.1 <= 1 holds up to j = 7 (0.1 (1.1^7 - 1) / 0.1 = 0.95)
    assert stay_limit(1.1 * np.eye(2), np.eye(2), W, U, box([-1, -1], [1, 1])) == 7
    # U matters: a shear moves x1 by 0.5 x2 >= 1 per step in [2, 3]^2. With |u| <= 0.5, x1 gains at least 0.5
    # a step: from x1 = 2 it is 2.5 after one step (room: [2.1, 2.9]) and 3.0 after two (room: [2.25, 2.75])
    A = np.array([[1.0, 0.5], [0.0, 1.0]])
    small = stay_limit(A, np.eye(2), W, box([-0.5, -0.5], [0.5, 0.5]), box([2, 2], [3, 3]))
    assert small == 1 < stay_limit(A, np.eye(2), W, box([-2, -2], [2, 2]), box([2, 2], [3, 3]))
    # a contraction keeps W_j bounded: silent forever (up to the cap) when the inputs can hold the state
    assert stay_limit(0.5 * np.eye(2), np.eye(2), W, box([-2, -2], [2, 2]), box([2, 2], [3, 3]), max_steps=50) == 50
    assert stay_limit(0.5 * np.eye(2), np.eye(2), W, box([-0.5, -0.5], [0.5, 0.5]), box([2, 2], [3, 3])) == 0
    # a huge region: capped
    assert stay_limit(np.eye(2), np.eye(2), W, U, box([-1e3, -1e3], [1e3, 1e3]), max_steps=40) == 40


def test_stay_limit_of_the_example_is_3(paper_scenario):
    """Notes section 10: a 1 x 1 region with W of half-width 0.15 per step: about one send per 3 steps."""
    sc = paper_scenario
    for r in sc.regions:
        assert stay_limit(sc.model.A, sc.model.B, sc.W, sc.U, r.polytope) == 3


# ---------------------------------------------------------------- real runs, recounted
def recount(scenario, prefix, cycle, states, comm):
    """Lap ends and sends per lap, the plain way: the trace step by step, laps by position in the plan's word."""
    trace, entered = [], []
    for k, x in enumerate(states):
        inside = [r.name for r in scenario.regions if np.all(r.polytope.H @ x <= r.polytope.b + 1e-9)]
        if inside and (not trace or trace[-1] != inside[0]):
            trace.append(inside[0])
            entered.append(k)
    word = plan_word(prefix, cycle, len(trace))
    assert tuple(trace) == word  # the run follows the plan (verify_run checks this too)
    head = len(plan_word(prefix, cycle, len(prefix)))  # letters of the prefix
    ends = [entered[i] for i in range(len(trace)) if i >= head and (i - head) % len(cycle) == len(cycle) - 1]
    per_lap = []
    for a, b in zip(ends, ends[1:]):
        per_lap.append(sum(1 for k in comm if a < k <= b))
    return ends, per_lap


@pytest.mark.parametrize("name", ["phi1", "phi2"])
@pytest.mark.parametrize("cost", ["hops", "transmissions"])
def test_lap_figures_of_real_runs_match_a_recount(paper_scenario, paper_abstraction, name, cost):
    from ncs_ltl.control import SelfTriggeredController
    from ncs_ltl.planning import plan

    sc, ab = paper_scenario, paper_abstraction
    pl = plan(ab, PAPER_FORMULAS[name], cost)
    ctrl = SelfTriggeredController.from_plan(ab, pl, sc.horizon, scenario=sc)
    steps = 2500
    fit = fit_by_step(ctrl, steps)
    regions = [(r.name, r.polytope) for r in sc.regions]
    for seed, dist in ((0, "uniform"), (1, "adversarial")):
        r = simulate(sc, ab, pl, steps, dist, seed, controller=ctrl)
        f = task_figures(regions, pl.prefix, pl.cycle, r.states, r.comm_steps, fit, sc.horizon)
        ends, per_lap = recount(sc, pl.prefix, pl.cycle, r.states, r.comm_steps.tolist())
        assert list(f.lap_ends) == ends and list(f.transmissions_per_lap) == per_lap and f.laps >= 1
        assert list(f.steps_per_lap) == list(np.diff(ends))
        # the bound over the whole laps is below what the run sent there, and within one send per junction of
        # the stored costs of the cycle's transitions, lap for lap
        assert f.lower_bound <= sum(per_lap)
        cyc = pl.cycle + (pl.cycle[0],)
        stored = sum(ab.transitions[p].transmissions_lower_bound for p in zip(cyc[:-1], cyc[1:]))
        assert stored * f.laps >= f.lower_bound >= (stored - len(pl.cycle)) * f.laps - 1
        # the same bound from the window's own dynamic program: [0, end] minus [0, start] cannot beat it by much
        assert f.lower_bound >= transmission_lower_bound(ctrl, ends[-1]) - transmission_lower_bound(ctrl, ends[0]) - 1
        # periodic: one send per step
        p = simulate(sc, ab, pl, steps, dist, seed, periodic=True)
        fp = summarize_laps([task_figures(regions, pl.prefix, pl.cycle, p.states, p.comm_steps)])
        assert fp.steps_per_transmission == 1.0


def test_stay_figures_of_a_real_run_match_a_recount(paper_scenario, paper_abstraction):
    from ncs_ltl.planning import plan

    sc, ab = paper_scenario, paper_abstraction
    pl = plan(ab, PAPER_FORMULAS["phi3"])
    r = simulate(sc, ab, pl, 1500, "uniform", 2)
    f = task_figures([(x.name, x.polytope) for x in sc.regions], pl.prefix, pl.cycle, r.states, r.comm_steps)
    R4 = sc.region("R4").polytope
    first = next(k for k, x in enumerate(r.states) if np.all(R4.H @ x <= R4.b + 1e-9))
    comm = r.comm_steps.tolist()
    assert f.stay_step == first and f.transmissions_before == sum(1 for k in comm if k <= first)
    assert f.stay_transmissions == sum(1 for k in comm if k > first) and f.stay_steps == 1500 - first
    # no scheme can do better than the limit for long: the rate is at least the limit's, less the tubes' head start
    limit = stay_limit(sc.model.A, sc.model.B, sc.W, sc.U, R4)
    assert f.rate_per_100 >= 100 / limit * (1 - 0.05)
