# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The closed loop on the paper's example: disturbances, guarantees, traces, the lower bound, the CLI.

Every run's guarantees are re-checked by :func:`verify_run`, which uses only the
stored tubes, the scenario's polytopes and Spot (not the controller); and
:func:`verify_run` itself is shown to catch runs that break the plan.
"""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from ncs_ltl.cli import main as cli_main
from ncs_ltl.control import SelfTriggeredController
from ncs_ltl.errors import ControlError, ScenarioError
from ncs_ltl.simulation import (DISTURBANCES, PAPER_FORMULAS, Plant, make_disturbance, max_silent_steps, plan_word,
                                run_trace, simulate, transmission_lower_bound, transmission_table, verify_run)


@pytest.fixture(scope="module")
def plans(paper_abstraction):
    from ncs_ltl.planning import plan

    return {name: plan(paper_abstraction, f) for name, f in PAPER_FORMULAS.items()}


@pytest.fixture(scope="module")
def controllers(paper_scenario, paper_abstraction, plans):
    return {name: SelfTriggeredController.from_plan(paper_abstraction, p, paper_scenario.horizon,
                                                    scenario=paper_scenario) for name, p in plans.items()}


# ---------------------------------------------------------------- guarantees in closed loop
@pytest.mark.parametrize("name", list(PAPER_FORMULAS))
@pytest.mark.parametrize("disturbance", DISTURBANCES)
def test_guarantees_hold_at_every_step(paper_scenario, paper_abstraction, plans, controllers, name, disturbance):
    sc, ab = paper_scenario, paper_abstraction
    pl, ctrl = plans[name], controllers[name]
    # x0 anywhere in R_init is covered by (D.1): start from the scenario's x0, then from corners of R_init
    R0 = sc.region(ab.init).polytope
    starts = [sc.x0] + [R0.vertices[i] for i in (0, -1)]
    for seed, x0 in zip(range(4), starts + [R0.chebyshev[0]]):
        r = simulate(sc, ab, pl, 500, disturbance, seed, controller=ctrl, x0=x0)
        chk = verify_run(sc, ab, pl, PAPER_FORMULAS[name], r.states)
        assert chk.ok, (chk.tube_exit_steps[:5], chk.obstacle_hit_steps[:5], chk.trace_problem, chk.accepted)
        assert chk.tube_exits == chk.obstacle_hits == chk.outer_exits == 0 and chk.accepted is True
        assert all(s == "ok" for s in r.statuses)
        # bookkeeping: sends are k = 0 and each next_comm_step; l* >= 1; inputs in U; disturbances in W
        assert r.comm_steps[0] == 0 and np.all(r.l_star >= 1)
        np.testing.assert_array_equal(np.diff(r.comm_steps), r.l_star[:-1])
        assert np.all(sc.U.contains(r.inputs, tol=1e-9)) and np.all(sc.W.contains(r.disturbances, tol=1e-12))
        # the plant model: x_{k+1} = A x_k + B u_k + w_k
        np.testing.assert_allclose(r.states[1:], r.states[:-1] @ sc.model.A.T + r.inputs @ sc.model.B.T
                                   + r.disturbances, atol=1e-12)
        assert r.transmissions >= transmission_lower_bound(ctrl, 500)


def test_the_paper_table_has_no_violations(paper_scenario, paper_abstraction):
    rows = transmission_table(paper_scenario, paper_abstraction, list(PAPER_FORMULAS), ("uniform", "adversarial"),
                              (0, 1), steps=800)
    assert len(rows) == 6
    for r in rows:
        assert r.guarantees_hold, r
        assert r.periodic == 801
        assert r.lower_bound <= min(r.transmissions) < 801
        assert r.lower_bound_first <= min(r.first) <= 41
        assert 1 <= r.l_star[0] <= r.l_star[1] <= r.l_star[2] <= 10
    assert rows[0].paper == 121 and rows[0].paper_first == 8 and rows[4].paper == 190


def test_periodic_baseline_sends_every_step(paper_scenario, paper_abstraction, plans):
    r = simulate(paper_scenario, paper_abstraction, plans["phi2"], 800, "uniform", 3, periodic=True)
    assert r.transmissions == 801 and np.all(r.l_star == 1) and r.horizon == 1
    assert verify_run(paper_scenario, paper_abstraction, plans["phi2"], PAPER_FORMULAS["phi2"], r.states).ok


def test_same_seed_same_run_different_seed_different_run(paper_scenario, paper_abstraction, plans):
    a = simulate(paper_scenario, paper_abstraction, plans["phi1"], 300, "uniform", 5)
    b = simulate(paper_scenario, paper_abstraction, plans["phi1"], 300, "uniform", 5)
    c = simulate(paper_scenario, paper_abstraction, plans["phi1"], 300, "uniform", 6)
    np.testing.assert_array_equal(a.comm_steps, b.comm_steps)
    np.testing.assert_array_equal(a.states, b.states)
    assert not np.array_equal(a.states, c.states)


def test_a_disturbance_outside_W_is_detected(paper_scenario, paper_abstraction, plans, controllers):
    """A disturbance three times larger than W: the controller reports it, and verify_run agrees."""
    sc, ab = paper_scenario, paper_abstraction
    base = make_disturbance("uniform", sc.W, 2)
    big = lambda k, x, u: 3.0 * base(k, x, u)  # noqa: E731
    r = simulate(sc, ab, plans["phi1"], 400, big, controller=controllers["phi1"])
    chk = verify_run(sc, ab, plans["phi1"], None, r.states)
    outside = {int(k) for k, s in zip(r.comm_steps, r.statuses) if s == "outside_tube"}
    assert outside and chk.tube_exits > 0
    # every send at a step where the state is outside its tube is flagged, and only those
    exits = set(chk.tube_exit_steps)
    assert {int(k) for k in r.comm_steps if int(k) in exits} == outside
    assert np.all(r.l_star[[s == "outside_tube" for s in r.statuses]] == 1)
    assert np.all(sc.U.contains(r.inputs, tol=1e-9))


# ---------------------------------------------------------------- disturbance models
@pytest.mark.parametrize("kind", ["uniform", "vertices"])
def test_random_draws_depend_only_on_seed_and_step(paper_scenario, kind):
    W = paper_scenario.W
    d1, d2 = make_disturbance(kind, W, 9), make_disturbance(kind, W, 9)
    ks = [0, 5, 300, 1000, 5, 255, 256, 10_000]
    forward = [d1(k) for k in ks]
    backward = [d2(k) for k in reversed(ks)][::-1]
    np.testing.assert_array_equal(forward, backward)
    draws = np.array([d1(k) for k in range(2000)])
    assert np.all(W.contains(draws, tol=0.0))
    assert not np.array_equal(draws, np.array([make_disturbance(kind, W, 10)(k) for k in range(2000)]))
    if kind == "vertices":
        assert all(any(np.array_equal(w, v) for v in W.vertices) for w in draws[:50])
    else:
        # uniform on the box: mean near 0, spread near the box's (h^2/12 per axis)
        lo, hi = W.box
        np.testing.assert_allclose(draws.mean(axis=0), (lo + hi) / 2, atol=0.015)
        np.testing.assert_allclose(draws.var(axis=0), (hi - lo) ** 2 / 12, rtol=0.1)


def test_uniform_in_a_non_box_W():
    from ncs_ltl.geometry import Polytope

    W = Polytope.from_vertices([[0.1, 0], [0, 0.1], [-0.1, 0], [0, -0.1]])
    d = make_disturbance("uniform", W, 1)
    draws = np.array([d(k) for k in range(1000)])
    assert np.all(W.contains(draws, tol=0.0))
    # the four quadrants are hit about equally often
    counts = np.bincount((draws[:, 0] > 0) * 2 + (draws[:, 1] > 0), minlength=4)
    assert counts.min() > 180


def test_adversarial_disturbance_pushes_furthest_out(paper_scenario, controllers):
    sc = paper_scenario
    ctrl = controllers["phi1"]
    d = make_disturbance("adversarial", sc.W, 0, controller=ctrl)
    rng = np.random.default_rng(0)
    for k in (0, 10, 100, 176, 177, 500):
        x = sc.x0 + rng.uniform(-0.2, 0.2, 2)
        u = rng.uniform(-1, 1, 2)
        w = d(k, x, u)
        xn = sc.model.A @ x + sc.model.B @ u
        H, b = ctrl.trigger_tube(k + 1, xn)
        excess = [np.max(H @ (xn + v) - b) for v in sc.W.vertices]
        assert np.max(H @ (xn + w) - b) == pytest.approx(max(excess))
        assert any(np.array_equal(w, v) for v in sc.W.vertices)


def test_bad_disturbance_arguments(paper_scenario):
    with pytest.raises(ScenarioError, match="unknown kind"):
        make_disturbance("gaussian", paper_scenario.W, 0)
    with pytest.raises(ScenarioError, match="needs the controller"):
        make_disturbance("adversarial", paper_scenario.W, 0)
    with pytest.raises(ScenarioError, match="seed"):
        make_disturbance("uniform", paper_scenario.W, -1)


def test_plant_steps_the_model(paper_scenario):
    sc = paper_scenario
    p = Plant(sc.model, sc.x0, make_disturbance("zero", sc.W, 0))
    x1 = p.step([1.0, -1.0])
    np.testing.assert_allclose(x1, sc.model.A @ sc.x0 + sc.model.B @ np.array([1.0, -1.0]))
    assert p.k == 1 and np.array_equal(p.last_w, np.zeros(2))
    with pytest.raises(ControlError, match="input"):
        p.step([1.0])


# ---------------------------------------------------------------- traces and the run check
def test_trace_follows_definitions_1_and_2(paper_scenario):
    """The paper's example: R1 R1 R1 pi0 pi0 R2 R2 ... has trace pi1 pi2."""
    regions = [(r.name, r.polytope) for r in paper_scenario.regions]
    c = {r.name: r.polytope.chebyshev[0] for r in paper_scenario.regions}
    gap = np.array([0.0, 0.0])  # in no region (and inside obstacle O1, which the trace ignores)
    xs = [c["R1"]] * 3 + [gap] * 2 + [c["R2"]] * 4
    assert run_trace(xs, regions) == ("R1", "R2")
    xs = [c["R1"], gap, c["R1"], c["R2"], gap, c["R2"], c["R3"], c["R1"]]
    assert run_trace(xs, regions) == ("R1", "R2", "R3", "R1")
    assert run_trace([gap, gap], regions) == ()


def test_plan_word():
    assert plan_word(("R2", "R3"), ("R4",), 10) == ("R2", "R3", "R4")
    assert plan_word((), ("R2", "R1", "R3"), 7) == ("R2", "R1", "R3", "R2", "R1", "R3", "R2")
    assert plan_word(("R1", "R1"), ("R2", "R3"), 4) == ("R1", "R2", "R3", "R2")


@pytest.fixture(scope="module")
def good_run(paper_scenario, paper_abstraction, plans):
    return simulate(paper_scenario, paper_abstraction, plans["phi3"], 800, "uniform", 0)


def test_trace_check_catches_a_visit_to_another_region(paper_scenario, paper_abstraction, plans, good_run):
    sc, ab, pl = paper_scenario, paper_abstraction, plans["phi3"]
    ok = verify_run(sc, ab, pl, PAPER_FORMULAS["phi3"], good_run.states)
    assert ok.ok and ok.trace == ("R2", "R3", "R4")
    X = good_run.states.copy()
    # a detour through R1 on the way to R3: a step between leaving R2 and entering R3 (the pace sets when)
    in_r2, in_r3 = (np.asarray(sc.region(n).polytope.contains(X)) for n in ("R2", "R3"))
    k = (int(np.argmax(~in_r2)) + int(np.argmax(in_r3))) // 2
    assert not in_r2[k] and not in_r3[:k + 1].any()
    X[k] = sc.region("R1").polytope.chebyshev[0]
    bad = verify_run(sc, ab, pl, PAPER_FORMULAS["phi3"], X)
    assert not bad.trace_consistent and "letter 1" in bad.trace_problem and k in bad.tube_exit_steps
    assert bad.trace == ("R2", "R1", "R3", "R4") and not bad.ok


def test_trace_check_catches_a_run_that_stops_before_a_region(paper_scenario, paper_abstraction, plans):
    sc, ab, pl = paper_scenario, paper_abstraction, plans["phi3"]
    X = np.tile(sc.x0, (700, 1))  # never leaves R2
    bad = verify_run(sc, ab, pl, PAPER_FORMULAS["phi3"], X)
    assert bad.trace == ("R2",) and bad.letters_expected == 3 and not bad.trace_consistent
    assert "reached 3" in bad.trace_problem and bad.tube_exits > 0
    # Spot judges the trace continued by the plan (R2, then R3, then R4 forever): the formula is not the
    # problem, the run's lag is; it counts as a trace violation all the same.
    assert bad.accepted is True and bad.trace_violations == 1


def test_spot_rejects_a_trace_that_skips_a_region(paper_scenario, paper_abstraction, plans):
    sc, ab, pl = paper_scenario, paper_abstraction, plans["phi3"]
    c = {r.name: r.polytope.chebyshev[0] for r in sc.regions}
    X = np.array([c["R2"]] * 5 + [c["R4"]] * 5)  # R2 straight to R4: F p3 fails
    chk = verify_run(sc, ab, pl, PAPER_FORMULAS["phi3"], X)
    assert chk.trace == ("R2", "R4") and chk.accepted is False and not chk.trace_consistent


def test_a_short_run_is_judged_with_the_plan_continuing_it(paper_scenario, paper_abstraction, plans, good_run):
    """A run cut before the plan's cycle is reached is still accepted: its trace continues with the plan."""
    sc, ab, pl = paper_scenario, paper_abstraction, plans["phi3"]
    cut = verify_run(sc, ab, pl, PAPER_FORMULAS["phi3"], good_run.states[:60])
    assert cut.ok and len(cut.trace) < len(pl.prefix) + 1


def test_obstacle_and_outer_exits_are_caught(paper_scenario, paper_abstraction, plans, good_run):
    sc, ab, pl = paper_scenario, paper_abstraction, plans["phi3"]
    X = good_run.states.copy()
    X[50] = [0.0, 0.0]  # inside O1
    X[60] = [9.0, 9.0]  # outside the outer box
    chk = verify_run(sc, ab, pl, None, X)
    assert chk.obstacle_hit_steps == (50,) and chk.outer_exit_steps == (60,) and chk.accepted is None
    assert {50, 60} <= set(chk.tube_exit_steps) and not chk.ok


def test_verify_run_bad_input(paper_scenario, paper_abstraction, plans):
    sc, ab = paper_scenario, paper_abstraction
    with pytest.raises(ControlError, match="shape"):
        verify_run(sc, ab, plans["phi1"], None, np.zeros((10, 3)))
    with pytest.raises(ControlError, match="NaN"):
        verify_run(sc, ab, plans["phi1"], None, np.full((10, 2), np.nan))
    with pytest.raises(ControlError, match="not a state"):
        verify_run(sc, ab, (("R2",), ("R9",)), None, np.zeros((10, 2)))


# ---------------------------------------------------------------- the lower bound
def test_lower_bound_in_a_final_stay_is_every_third_step(paper_scenario, controllers):
    """Notes section 7: in a 1 x 1 region with W = 0.15 the reach set outgrows the region after 3 steps."""
    sc = paper_scenario
    ctrl = controllers["phi3"]
    sch = ctrl.schedule
    stay = sch.index(10_000)
    assert sch.pairs[sch.pair_at[stay]].is_stay
    # independent: widths of W_l along each axis, sum_j |A^j| rows times W's half-width
    A = sc.model.A
    width = [sum(2 * 0.15 * np.abs(np.linalg.matrix_power(A, j)).sum(axis=1) for j in range(l)).max()
             for l in range(1, 11)]
    fits = max(l for l, w in zip(range(1, 11), width) if w <= 1.0)
    assert fits == 3 and max_silent_steps(ctrl)[stay] == fits
    # so 300 steps of stay need at least 100 sends
    assert transmission_lower_bound(ctrl, 2000) - transmission_lower_bound(ctrl, 1700) >= 100


def test_lower_bound_is_below_every_run(paper_scenario, paper_abstraction, plans, controllers):
    for name in PAPER_FORMULAS:
        lb = transmission_lower_bound(controllers[name], 300)
        for dist, seed in itertools.product(("uniform", "adversarial", "zero"), (0,)):
            r = simulate(paper_scenario, paper_abstraction, plans[name], 300, dist, seed, controller=controllers[name])
            assert lb <= r.transmissions


# ---------------------------------------------------------------- the command and the figures
def test_cli_simulate_prints_the_table_and_plots(paper_abstraction_path, paper_example_path, tmp_path, capsys):
    png = tmp_path / "run.png"
    rc = cli_main(["simulate", str(paper_example_path), "--abstraction", str(paper_abstraction_path),
                   "--spec", "G(F p1 & F p2 & F p3 & F p4)", "--steps", "800", "--disturbance", "uniform",
                   "--seed", "0", "--plot", str(png)])
    out = capsys.readouterr().out
    assert rc == 0
    assert "phi1" in out and "tx[0,800]" in out and "121" in out and "801" in out
    assert png.stat().st_size > 10_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_simulate_all(paper_abstraction_path, paper_example_path, tmp_path, capsys):
    rc = cli_main(["simulate", str(paper_example_path), "--abstraction", str(paper_abstraction_path), "--all",
                   "--seeds", "2", "--steps", "300", "--plot", str(tmp_path / "all.png"), "--json",
                   str(tmp_path / "t.json")])
    out = capsys.readouterr().out
    assert rc == 0
    lines = [ln for ln in out.splitlines() if ln.startswith("phi")]
    # each row twice: its per-task figures first, then the paper's window counts
    assert len(lines) == 12 and sum("adversarial" in ln for ln in lines) == 6
    assert out.index("per task") < out.index("steps/lap") < out.index("tx/100 in stay") < out.index("tx[0,300]")
    assert (tmp_path / "all.png").exists() and (tmp_path / "t.json").exists()
    rows = json.loads((tmp_path / "t.json").read_text())
    assert [r["task"]["kind"] for r in rows] == ["laps", "laps", "laps", "laps", "stay", "stay"]
    assert rows[4]["task"]["stay_limit"] == 3 and rows[4]["task"]["stay_limit_rate"] == pytest.approx(100 / 3)
    assert all(r["guarantees_hold"] and r["cost"] == "transmissions" and r["window"] == 300 for r in rows)


def test_cli_simulate_per_task_figures_and_cost(paper_abstraction_path, paper_example_path, tmp_path, capsys):
    """phi2 over 1,200 steps: whole laps of (R2 R3), counted per lap; --cost hops plans the paper's way."""
    js = tmp_path / "t.json"
    rc = cli_main(["simulate", str(paper_example_path), "--abstraction", str(paper_abstraction_path),
                   "--spec", "phi2", "--steps", "1200", "--cost", "hops", "--json", str(js)])
    assert rc == 0
    out = capsys.readouterr().out
    assert "plans by hops" in out and "tx/lap" in out and "steps/tx" in out
    row = json.loads(js.read_text())[0]
    task = row["task"]
    assert row["cost"] == "hops" and task["kind"] == "laps" and task["laps"] >= 1
    lo, med, hi = task["transmissions_per_lap"]
    assert task["lower_bound_per_lap"] <= lo <= med <= hi
    assert task["steps_per_transmission"] == pytest.approx(task["steps_per_lap"] / task["transmissions_per_lap_mean"])
    assert row["periodic_task"]["steps_per_transmission"] == 1.0


@pytest.mark.parametrize("extra, match", [
    (["--spec", "G F p9"], "p9"),
    (["--spec", "X p1"], "stutter"),
    (["--spec", "phi1", "--steps", "0"], "--steps"),
    (["--spec", "phi1", "--horizon", "0"], "--horizon"),
    (["--spec", "phi1", "--cost", "fuel"], "cost: expected one of hops, steps, transmissions"),
    (["--spec", "phi1", "--cost", ""], "cost: expected one of hops, steps, transmissions, got empty"),
])
def test_cli_simulate_errors_are_one_line(paper_abstraction_path, paper_example_path, capsys, extra, match):
    rc = cli_main(["simulate", str(paper_example_path), "--abstraction", str(paper_abstraction_path)] + extra)
    err = capsys.readouterr().err
    assert rc == 2 and match in err and len(err.strip().splitlines()) == 1


def test_plot_functions_on_3d_projection(tmp_path):
    """Plots project the first two coordinates; nothing else in a figure needs n = 2."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ncs_ltl.plotting import plot_trajectory

    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    X = np.random.default_rng(0).normal(size=(50, 3))
    plot_trajectory(ax, X, [0, 10, 20], 30)
    fig.savefig(tmp_path / "t.png")
    assert (tmp_path / "t.png").stat().st_size > 1000
