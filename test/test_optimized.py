# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Optimised packets (ncs_ltl.control.optimized): fewer transmissions, the paper's guarantee.

Guarantees are re-checked without the controller's code: whole runs by
:func:`verify_run` (tubes, obstacles, outer set, trace, Spot), and single
packets by re-rolling their inputs with the scenario's ``A, B`` against the
tubes re-derived from the abstraction file (``_tube_sequence``) and reach-set
supports computed from the vertices of W.
"""

from __future__ import annotations

import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from ncs_ltl.config import load_scenario
from ncs_ltl.control import SelfTriggeredController
from ncs_ltl.control.optimized import OBJECTIVES, PacketOptimizer
from ncs_ltl.errors import ControlError
from ncs_ltl.geometry import Polytope
from ncs_ltl.planning import plan as make_plan
from ncs_ltl.simulation import (DISTURBANCES, PAPER_FORMULAS, _tube_sequence, simulate, transmission_lower_bound,
                                verify_run)
from test_control import PLANS, toy_abstraction  # the hand-built toys with four start samples (Remark 2)

REPO = Path(__file__).resolve().parent.parent
DATA = Path(__file__).resolve().parent / "data"
STEPS = 800


@pytest.fixture(scope="module")
def plans(paper_abstraction):
    return {name: make_plan(paper_abstraction, f) for name, f in PAPER_FORMULAS.items()}


@pytest.fixture(scope="module")
def ctrls(paper_scenario, paper_abstraction, plans):
    """``{name: (paper controller, optimised controller)}``."""
    out = {}
    for name, pl in plans.items():
        out[name] = tuple(SelfTriggeredController.from_plan(paper_abstraction, pl, paper_scenario.horizon,
                                                            scenario=paper_scenario, strategy=s)
                          for s in ("interpolation", "optimized"))
    return out


# ---------------------------------------------------------------- an independent packet check
def reach_support(A: np.ndarray, Wv: np.ndarray, H: np.ndarray, l: int) -> np.ndarray:
    """``h_{W_l}(H_i) = sum_{j<l} max_v H_i A^j v`` from the vertices of W."""
    out = np.zeros(H.shape[0])
    Aj = np.eye(A.shape[0])
    for _ in range(l):
        out += (H @ Aj @ Wv.T).max(axis=1)
        Aj = A @ Aj
    return out


def check_packet(sc, ab, plan, k: int, x: np.ndarray, inputs: np.ndarray, tol: float = 1e-9) -> None:
    """Lemma 2's premise, re-derived: ``xhat_{k+l} + W_l`` inside (a start sample of) ``X*_{k+l}``, ``l <= l*``."""
    prefix, cycle = (plan.prefix, plan.cycle) if hasattr(plan, "prefix") else plan
    tubes = _tube_sequence(sc, ab, prefix, cycle, k + len(inputs) + 1)
    A, B = sc.model.A, sc.model.B
    Wv = sc.W.vertices
    U = sc.U
    xh = np.asarray(x, dtype=float)
    for l, u in enumerate(inputs, start=1):
        assert np.all(U.H @ u <= U.b + tol), f"input {l} of the packet at k={k} is outside U"
        xh = A @ xh + B @ u
        worst = min(float(np.max(H @ xh + reach_support(A, Wv, H, l) - b)) for H, b in tubes[k + l])
        assert worst <= tol, f"k={k}: xhat_{{k+{l}}} + W_{l} leaves X*_{{k+{l}}} by {worst:.3g}"


def tube_points(ctrl: SelfTriggeredController, rng: np.random.Generator, count: int) -> list[tuple[int, np.ndarray]]:
    """Random ``(k, x)`` with ``x`` inside the tube the controller interpolates over at ``k``."""
    out = []
    while len(out) < count:
        k = int(rng.integers(0, STEPS))
        slots = ctrl.schedule.interp_slots(k)
        s = slots[int(rng.integers(len(slots)))]
        V = Polytope.from_hrep(s.H, s.b).vertices
        lam = rng.dirichlet(np.ones(V.shape[0]) * 0.5)
        x = lam @ V
        if ctrl.in_tube(k, x, tol=0.0) and np.all(s.H @ x <= s.b):
            out.append((k, x))
    return out


# ---------------------------------------------------------------- closed loop
@pytest.mark.parametrize("disturbance", DISTURBANCES)
@pytest.mark.parametrize("name", list(PAPER_FORMULAS))
def test_optimized_runs_keep_every_guarantee(paper_scenario, paper_abstraction, plans, ctrls, name, disturbance):
    paper, opt = ctrls[name]
    lb = transmission_lower_bound(opt, STEPS)
    for seed in (0, 1, 2):
        r = simulate(paper_scenario, paper_abstraction, plans[name], STEPS, disturbance, seed, controller=opt)
        assert r.strategy == "optimized"
        chk = verify_run(paper_scenario, paper_abstraction, plans[name], PAPER_FORMULAS[name], r.states)
        assert chk.ok, (chk.tube_exit_steps[:5], chk.obstacle_hit_steps[:5], chk.outer_exit_steps[:5],
                        chk.trace_problem, chk.accepted)
        assert chk.max_tube_violation <= 1e-6 and r.outside_packets == 0
        U = paper_scenario.U
        assert np.all(r.inputs @ U.H.T <= U.b + 1e-9), "an applied input is outside U"
        assert np.all(r.l_star >= 1) and np.all(r.l_star <= opt.horizon)
        assert lb <= r.transmissions
        base = simulate(paper_scenario, paper_abstraction, plans[name], STEPS, disturbance, seed, controller=paper)
        assert r.transmissions <= base.transmissions


def test_optimized_reaches_the_bound_on_phi1(paper_scenario, paper_abstraction, plans, ctrls):
    """Measured: on the example every optimised packet reaches the reach-set limit; phi1's count is the bound."""
    _, opt = ctrls["phi1"]
    r = simulate(paper_scenario, paper_abstraction, plans["phi1"], STEPS, "uniform", 0, controller=opt)
    assert r.transmissions <= transmission_lower_bound(opt, STEPS) + 2


# ---------------------------------------------------------------- single packets
@pytest.mark.parametrize("name", list(PAPER_FORMULAS))
def test_packets_in_tubes_beat_the_paper_and_pass_the_trigger_test(paper_scenario, paper_abstraction, plans, ctrls,
                                                                   name):
    paper, opt = ctrls[name]
    rng = np.random.default_rng(7)
    longer = 0
    for k, x in tube_points(opt, rng, 60):
        p0 = paper.packet(k, x)
        p1 = opt.packet(k, x)
        assert p1.status == "ok" and p1.k == k
        assert p1.l_star >= max(p0.l_star, 1)
        assert p1.inputs.shape == (p1.l_star, paper_scenario.m)
        check_packet(paper_scenario, paper_abstraction, plans[name], k, x, p1.inputs)
        np.testing.assert_allclose(p1.predicted[0], x)
        longer += p1.l_star > p0.l_star
    assert longer > 0  # the optimiser is not just the paper's packet


def test_packet_rollouts_under_vertex_disturbances_stay_in_the_tubes(paper_scenario, paper_abstraction, plans,
                                                                     ctrls):
    _, opt = ctrls["phi1"]
    sc = paper_scenario
    pl = plans["phi1"]
    tubes = _tube_sequence(sc, paper_abstraction, pl.prefix, pl.cycle, STEPS + 20)
    rng = np.random.default_rng(3)
    Wv = sc.W.vertices
    for k, x in tube_points(opt, rng, 20):
        pk = opt.packet(k, x)
        for _ in range(10):
            xs = np.asarray(x, dtype=float)
            for l, u in enumerate(pk.inputs, start=1):
                xs = sc.model.A @ xs + sc.model.B @ u + Wv[rng.integers(Wv.shape[0])]
                assert min(float(np.max(H @ xs - b)) for H, b in tubes[k + l]) <= 1e-9


def test_same_state_same_packet(paper_scenario, paper_abstraction, plans, ctrls):
    _, opt = ctrls["phi2"]
    rng = np.random.default_rng(11)
    pts = tube_points(opt, rng, 15)
    first = [opt.packet(k, x) for k, x in pts]
    fresh = SelfTriggeredController.from_plan(paper_abstraction, plans["phi2"], paper_scenario.horizon,
                                              scenario=paper_scenario, strategy="optimized")
    for (k, x), a in zip(reversed(pts), reversed(first)):  # other queries in between, another instance
        for b in (opt.packet(k, x), fresh.packet(k, x)):
            assert a.next_comm_step == b.next_comm_step
            np.testing.assert_array_equal(a.inputs, b.inputs)
    r1 = simulate(paper_scenario, paper_abstraction, plans["phi2"], 300, "uniform", 5, controller=opt)
    r2 = simulate(paper_scenario, paper_abstraction, plans["phi2"], 300, "uniform", 5, strategy="optimized")
    np.testing.assert_array_equal(r1.comm_steps, r2.comm_steps)
    np.testing.assert_array_equal(r1.states, r2.states)


def test_outside_tube_and_bad_input_behave_like_the_paper(paper_scenario, ctrls):
    paper, opt = ctrls["phi1"]
    far = np.array([4.9, -4.9])
    p0, p1 = paper.packet(0, far), opt.packet(0, far)
    assert p1.status == p0.status == "outside_tube" and p1.l_star == 1
    np.testing.assert_array_equal(p0.inputs, p1.inputs)
    for bad in ([np.nan, 0.0], [1.0]):
        with pytest.raises(ControlError):
            opt.packet(3, bad)
    with pytest.raises(ControlError, match="step"):
        opt.packet(-1, paper_scenario.x0)


def test_strategy_and_objective_are_checked(paper_scenario, paper_abstraction, plans, ctrls):
    with pytest.raises(ControlError, match="strategy"):
        SelfTriggeredController.from_plan(paper_abstraction, plans["phi1"], 10, scenario=paper_scenario,
                                          strategy="greedy")
    with pytest.raises(ControlError, match="objective"):
        PacketOptimizer(ctrls["phi1"][0], objective="middle")
    with pytest.raises(ControlError, match="strategy"):
        simulate(paper_scenario, paper_abstraction, plans["phi1"], 10, controller=ctrls["phi1"][0],
                 strategy="optimized")


@pytest.mark.parametrize("objective", OBJECTIVES)
def test_both_objectives_and_same_length_packets_are_safe(paper_scenario, paper_abstraction, plans, objective):
    ctrl = SelfTriggeredController.from_plan(paper_abstraction, plans["phi3"], 10, scenario=paper_scenario)
    opt = PacketOptimizer(ctrl, objective=objective, keep_paper_inputs=False)
    rng = np.random.default_rng(5)
    for k, x in tube_points(ctrl, rng, 25):
        res = opt.solve(k, x)
        assert res.packet.l_star >= res.paper_l_star >= 1
        assert res.limit in ("horizon", "tubes", "paper")
        check_packet(paper_scenario, paper_abstraction, plans["phi3"], k, x, res.packet.inputs)


def test_periodic_baseline_is_unchanged(paper_scenario, paper_abstraction, plans):
    r = simulate(paper_scenario, paper_abstraction, plans["phi1"], 100, "uniform", 0, periodic=True,
                 strategy="optimized")
    assert r.transmissions == 101 and np.all(r.l_star == 1)


# ---------------------------------------------------------------- other scenarios
@pytest.mark.parametrize("toy_kind", ["multi", "diamond_hex"])
@pytest.mark.parametrize("plan_name", list(PLANS))
def test_toys_start_samples_and_simplex_tubes(toy_kind, plan_name):
    """Four start samples per pair (Remark 2: every sample choice at a junction is tried) and a diamond Z."""
    sc, ab = toy_abstraction(**({"multi": True} if toy_kind == "multi" else {"z": "diamond", "hexagon": True}))
    plan = PLANS[plan_name]
    paper = SelfTriggeredController(ab, *plan, sc.horizon, scenario=sc)
    opt = SelfTriggeredController(ab, *plan, sc.horizon, scenario=sc, strategy="optimized")
    for d in ("uniform", "adversarial"):
        r = simulate(sc, ab, plan, 300, d, 1, controller=opt)
        assert verify_run(sc, ab, plan, None, r.states).ok and r.outside_packets == 0
        assert transmission_lower_bound(opt, 300) <= r.transmissions
        assert r.transmissions <= simulate(sc, ab, plan, 300, d, 1, controller=paper).transmissions
    for k, x in tube_points(opt, np.random.default_rng(2), 15):
        assert opt.packet(k, x).l_star >= paper.packet(k, x).l_star
        check_packet(sc, ab, plan, k, x, opt.packet(k, x).inputs)


def test_general_polytopes_u_as_rows(tmp_path):
    """Hexagonal Z, diamond U (rows of the LP, not bounds), triangular W."""
    from ncs_ltl.abstraction.build import build_abstraction

    sc = load_scenario(DATA / "scenario_polygons.yaml")
    assert sc.U.box is None
    ab = build_abstraction(sc)
    formula = "G(" + " & ".join(f"F {p}" for p in sc.propositions) + ")"
    pl = make_plan(ab, formula)
    opt = SelfTriggeredController.from_plan(ab, pl, sc.horizon, scenario=sc, strategy="optimized")
    for d in ("uniform", "adversarial"):
        r = simulate(sc, ab, pl, 300, d, 0, controller=opt)
        assert verify_run(sc, ab, pl, formula, r.states).ok
        assert np.all(r.inputs @ sc.U.H.T <= sc.U.b + 1e-9)
    for k, x in tube_points(opt, np.random.default_rng(4), 10):
        check_packet(sc, ab, pl, k, x, opt.packet(k, x).inputs)


# ---------------------------------------------------------------- the paper's scheme is untouched
#: The last commit of ncs_ltl/control/self_triggered.py before the strategy option was added.
BEFORE = "667f388"


def _controller_before() -> type | None:
    try:
        src = subprocess.run(["git", "-C", str(REPO), "show", f"{BEFORE}:ncs_ltl/control/self_triggered.py"],
                             capture_output=True, text=True, check=True, timeout=20).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    name = "ncs_ltl.control._self_triggered_before"
    mod = types.ModuleType(name)
    mod.__package__ = "ncs_ltl.control"
    sys.modules[name] = mod  # dataclasses look their module up while the class is being made
    try:
        exec(compile(src, "self_triggered_before.py", "exec"), mod.__dict__)  # noqa: S102 - the file's own history
    finally:
        del sys.modules[name]
    return mod.SelfTriggeredController


@pytest.mark.parametrize("name", list(PAPER_FORMULAS))
def test_default_strategy_is_the_paper_scheme_packet_for_packet(paper_scenario, paper_abstraction, plans, name):
    """The default controller gives exactly the packets of the code before the strategy option existed."""
    Before = _controller_before()
    if Before is None:
        pytest.skip("git history not available")
    old = Before(paper_abstraction, plans[name].prefix, plans[name].cycle, paper_scenario.horizon,
                 scenario=paper_scenario)
    new = SelfTriggeredController.from_plan(paper_abstraction, plans[name], paper_scenario.horizon,
                                            scenario=paper_scenario)
    assert new.strategy == "interpolation" and new.optimizer is None
    for d in ("uniform", "adversarial"):
        r = simulate(paper_scenario, paper_abstraction, plans[name], STEPS, d, 0, controller=new)
        for k in r.comm_steps:
            a, b = old.packet(int(k), r.states[k]), new.packet(int(k), r.states[k])
            assert a.next_comm_step == b.next_comm_step and a.status == b.status
            np.testing.assert_array_equal(a.inputs, b.inputs)
            np.testing.assert_array_equal(a.predicted, b.predicted)


def test_cli_strategy_option(paper_abstraction_path, paper_example_path, capsys):
    from ncs_ltl.cli import main

    rc = main(["simulate", str(paper_example_path), "--abstraction", str(paper_abstraction_path), "--spec", "phi1",
               "--steps", "200", "--strategy", "optimized"])
    out = capsys.readouterr().out
    assert rc == 0 and "optimized packets" in out and "phi1" in out
    assert "Running HiGHS" not in out  # no solver banner on the command's output


def test_the_packet_check_rejects_one_step_more(paper_scenario, paper_abstraction, plans, ctrls):
    """Where the LP says no inputs reach ``l* + 1``, the independent check fails for any appended input."""
    _, opt = ctrls["phi3"]
    sc = paper_scenario
    lo, hi = sc.U.box
    tried = 0
    for k, x in tube_points(opt, np.random.default_rng(9), 40):
        res = opt.optimizer.solve(k, x)
        if res.limit != "tubes" or res.packet.l_star >= opt.horizon:
            continue
        for u in (np.zeros(sc.m), lo, hi, np.array([lo[0], hi[1]])):
            longer = np.vstack([res.packet.inputs, u])
            with pytest.raises(AssertionError, match="leaves"):
                check_packet(sc, paper_abstraction, plans["phi3"], k, x, longer)
            tried += 1
    assert tried > 0
