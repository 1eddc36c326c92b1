# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The tube schedule and the self-triggered controller (Algorithm 1).

Most tests run on small hand-built abstractions whose tubes are written down
in closed form here (so they do not depend on the abstraction builder) and
re-checked against Problem 1's constraints; the rest run on the paper's example.
Guarantees are re-checked independently: open-loop rollouts of a packet's
inputs under disturbance sequences at the vertices of W, against tubes taken
straight from the abstraction.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from ncs_ltl.abstraction.costs import attach_costs
from ncs_ltl.abstraction.system import (Abstraction, SelfLoop, Transition, TubeSample, load_abstraction,
                                        save_abstraction)
from ncs_ltl.config import scenario_from_dict
from ncs_ltl.control import CONTAINMENT_TOL, SelfTriggeredController, build_schedule
from ncs_ltl.errors import ControlError
from ncs_ltl.geometry import gauge_matrix
from ncs_ltl.simulation import _tube_sequence

# ---------------------------------------------------------------- toy abstractions
HEXAGON = [[2.5 + 0.6 * np.cos(a), 3.5 + 0.6 * np.sin(a)] for a in np.arange(6) * np.pi / 3]


def toy_raw(z: str = "box", hexagon: bool = False) -> dict:
    """A 2-D plant with three regions; Z a box or a diamond; R3 a box or a hexagon."""
    return {
        "name": f"toy_{z}{'_hex' if hexagon else ''}",
        "dynamics": {"discrete": {"A": [[1.0, 0.02], [0.0, 1.0]], "B": [[1.0, 0.0], [0.2, 1.0]]}, "period": 0.1},
        "sets": {"U": {"linf": 2.0}, "W": {"linf": 0.05},
                 "Z": {"linf": 1.0} if z == "box" else {"vertices": [[1, 0], [0, 1], [-1, 0], [0, -1]]}},
        "workspace": {"outer": {"box": [[-1, 6], [-1, 5]]},
                      "obstacles": {"O1": {"box": [[2.2, 2.8], [1.3, 1.8]]}}},
        "regions": {
            "R1": {"proposition": "p1", "box": [[0, 1], [0, 1]]},
            "R2": {"proposition": "p2", "box": [[4, 5], [0, 1]]},
            "R3": {"proposition": "p3", "vertices": HEXAGON} if hexagon else {"proposition": "p3",
                                                                              "box": [[2, 3], [3, 4]]},
        },
        "x0": [0.3, 0.6],
        "horizon": 10,
    }


def _straight_tubes(sc, c0, c1, eps0, epsL, L, Zv, hW, kappa=0.7) -> TubeSample:
    """Tubes along a straight line whose vertex inputs send vertex s to ``c_{l+1} + kappa eps_l z_s``."""
    A, B = sc.model.A, sc.model.B
    Binv = np.linalg.inv(B)
    centers = c0 + (c1 - c0) * (np.arange(L + 1) / L)[:, None]
    eps = np.empty(L + 1)
    eps[0] = eps0
    for l in range(L):
        eps[l + 1] = epsL if l + 1 == L else max(kappa * eps[l] + hW + 0.01, min(eps0, 0.45))
    VI = np.array([[Binv @ (centers[l + 1] + kappa * eps[l] * z - A @ (centers[l] + eps[l] * z)) for z in Zv]
                   for l in range(L)])
    nominal = np.array([Binv @ (centers[l + 1] - A @ centers[l]) for l in range(L)])
    return TubeSample(centers, eps, VI, nominal, np.array([c0, c1]), np.zeros(L))


def toy_abstraction(z: str = "box", hexagon: bool = False, multi: bool = False, missing=(), no_loop=()):
    """``(scenario, abstraction)`` of the toy; ``multi``: four start samples (Remark 2) out of each box region."""
    sc = scenario_from_dict(toy_raw(z, hexagon))
    Hz = gauge_matrix(sc.Z)
    hW = float(sc.W.support(Hz).max())
    Zv = sc.Z.vertices
    cent = {r.name: r.polytope.chebyshev[0] for r in sc.regions}
    cover = {r.name: float(np.max((r.polytope.vertices - cent[r.name]) @ Hz.T)) for r in sc.regions}
    inner = {r.name: float(np.min((r.polytope.b - r.polytope.H @ cent[r.name]) / sc.Z.support(r.polytope.H)))
             for r in sc.regions}
    transitions = {}
    for ri, rj in itertools.permutations(sc.regions, 2):
        key = (ri.name, rj.name)
        if key in missing:
            transitions[key] = Transition(ri.name, rj.name, False, "toy: left out", 0, ())
            continue
        L = 25
        if multi and ri.polytope.box is not None:
            lo, hi = ri.polytope.box
            quarter = (hi - lo) / 4
            starts = [lo + quarter * np.array([a, b]) for a in (1, 3) for b in (1, 3)]
            corners = np.array([[dx, dy] for dx in (-1, 1) for dy in (-1, 1)]) * quarter
            e0 = float(np.max(corners @ Hz.T))
            samples = [_straight_tubes(sc, s0, cent[rj.name], e0, inner[rj.name], L, Zv, hW) for s0 in starts]
        else:
            samples = [_straight_tubes(sc, cent[ri.name], cent[rj.name], cover[ri.name], inner[rj.name], L, Zv, hW)]
        transitions[key] = Transition(ri.name, rj.name, True, None, L, tuple(samples), {"toy": True})
    loops = {}
    Binv = np.linalg.inv(sc.model.B)
    for r in sc.regions:
        V = r.polytope.vertices
        c = cent[r.name]
        UV = np.array([Binv @ (c + 0.5 * (v - c) - sc.model.A @ v) for v in V])
        loops[r.name] = SelfLoop(r.name, r.name not in no_loop, "toy: left out" if r.name in no_loop else None,
                                 V, UV)
    transitions, loops = attach_costs(sc, transitions, loops)  # stored costs, as a build writes them
    ab = Abstraction(scenario_digest=sc.digest, scenario_raw=sc.raw, A=sc.model.A, B=sc.model.B, Z_vertices=Zv,
                     states=tuple(r.name for r in sc.regions), labels={r.name: r.proposition for r in sc.regions},
                     init="R1", transitions=transitions, self_loops=loops)
    return sc, ab


TOYS = {"box": {}, "multi": {"multi": True}, "diamond_hex": {"z": "diamond", "hexagon": True}}
PLANS = {"cycle": (("R1",), ("R2", "R3")), "all": ((), ("R1", "R2", "R3")), "stay": (("R1", "R2"), ("R3",))}


@pytest.fixture(scope="module", params=list(TOYS))
def toy(request):
    return toy_abstraction(**TOYS[request.param])


def test_toy_tubes_satisfy_problem_1(toy):
    """The hand-built tubes are a valid abstraction: constraints (constraint), (constraint_u), terminal, D.1, X_ij."""
    sc, ab = toy
    Hz = gauge_matrix(sc.Z)
    hW = sc.W.support(Hz)
    regions = {r.name: r.polytope for r in sc.regions}
    for (i, j), t in ab.transitions.items():
        starts = []
        for s in t.samples:
            for l in range(t.L):
                X = s.centers[l] + s.eps[l] * ab.Z_vertices
                nxt = X @ ab.A.T + s.vertex_inputs[l] @ ab.B.T
                assert np.all((nxt - s.centers[l + 1]) @ Hz.T <= s.eps[l + 1] - hW + 1e-12)
                assert np.all(sc.U.contains(s.vertex_inputs[l]))
            for l in range(t.L + 1):
                X = s.centers[l] + s.eps[l] * ab.Z_vertices
                assert np.all(sc.outer.contains(X))
                tube = sc.Z.scaled(s.eps[l]).translate(s.centers[l])
                assert not any(tube.intersects(o.polytope) for o in sc.obstacles)
                assert not any(tube.intersects(regions[r]) for r in regions if r not in (i, j))
            assert np.all(regions[j].contains(s.centers[-1] + s.eps[-1] * ab.Z_vertices))
            starts.append((s.centers[0], s.eps[0]))
        # D.1 / Remark 2: every vertex and the centre of R_i lie in some initial tube.
        for v in np.vstack([regions[i].vertices, regions[i].chebyshev[0]]):
            assert any(np.all(Hz @ (v - c) <= e + 1e-12) for c, e in starts)
    for name, loop in ab.self_loops.items():
        R = regions[name]
        nxt = loop.vertices @ ab.A.T + loop.vertex_inputs @ ab.B.T
        assert np.all(R.pontryagin(sc.W).contains(nxt)) and np.all(sc.U.contains(loop.vertex_inputs))


# ---------------------------------------------------------------- schedule
def test_schedule_follows_pairs_with_the_junction_rule():
    sc, ab = toy_abstraction()
    sch = build_schedule(ab, ("R1",), ("R2", "R3"), 10, sc)
    L = 25
    assert sch.cycle_start == L and sch.period == 2 * L and sch.table_start == L + 1
    assert [(p.source, p.target) for p in sch.pairs] == [("R1", "R2"), ("R2", "R3"), ("R3", "R2")]
    t12, t23, t32 = (ab.transitions[p] for p in [("R1", "R2"), ("R2", "R3"), ("R3", "R2")])
    Hz = gauge_matrix(sc.Z)

    def same(slot, sample, l):
        return np.allclose(slot.b, sample.eps[l] + Hz @ sample.centers[l]) and np.array_equal(slot.H, Hz)

    # inside a pair: X_l for both; at the junction: trigger on X_L, interpolate on the next X_0.
    assert same(sch.trigger_slots(3)[0], t12.samples[0], 3) and same(sch.interp_slots(3)[0], t12.samples[0], 3)
    assert same(sch.trigger_slots(L)[0], t12.samples[0], L) and same(sch.interp_slots(L)[0], t23.samples[0], 0)
    assert np.array_equal(sch.interp_slots(L)[0].vertex_inputs, t23.samples[0].vertex_inputs[0])
    assert same(sch.trigger_slots(2 * L)[0], t23.samples[0], L) and same(sch.interp_slots(2 * L)[0], t32.samples[0], 0)
    # the cycle wraps: the junction back to R2 -> R3 triggers on the last cycle pair's X_L
    assert same(sch.trigger_slots(3 * L)[0], t32.samples[0], L) and same(sch.interp_slots(3 * L)[0], t23.samples[0], 0)
    for k in range(L, 12 * L, 7):
        assert sch.index(k + sch.period) == sch.index(k) or k < sch.table_start
        assert sch.locate(k + 4 * sch.period) == sch.locate(k)


def test_schedule_matches_the_plain_tube_sequence(toy):
    """The controller's tables agree with eq. optimal_polytopes written out step by step."""
    sc, ab = toy
    for prefix, cycle in PLANS.values():
        sch = build_schedule(ab, prefix, cycle, 10, sc)
        plain = _tube_sequence(sc, ab, prefix, cycle, 400)
        for k in range(400):
            mine = sch.trigger_slots(k)
            assert len(mine) == len(plain[k])
            for slot, (H, b) in zip(mine, plain[k]):
                assert np.allclose(slot.H, H) and np.allclose(slot.b, b)


def test_final_stay_uses_the_region_and_its_vertex_inputs():
    sc, ab = toy_abstraction()
    sch = build_schedule(ab, ("R1", "R2"), ("R3",), 10, sc)
    R3 = sc.region("R3").polytope
    assert sch.trigger_slots(50)[0].eps is not None  # the junction into the stay triggers on R2 -> R3's X_L
    for k in (50, 51, 77, 10_000):
        for slot in (sch.trigger_slots(k) if k > 50 else ()) + sch.interp_slots(k):
            assert slot.eps is None
            assert np.allclose(slot.b, R3.b) and np.allclose(slot.H, R3.H)
            assert np.array_equal(slot.vertex_inputs, ab.self_loops["R3"].vertex_inputs)
    assert sch.period == 1


# ---------------------------------------------------------------- interpolation weights
@pytest.mark.parametrize("name", list(TOYS))
def test_vertex_weights_are_convex_and_reproduce_the_state(name):
    sc, ab = toy_abstraction(**TOYS[name])
    sch = build_schedule(ab, ("R1", "R2"), ("R3",), 10, sc)
    rng = np.random.default_rng(7)
    slots = [sch.interp_slots(k)[m] for k in (0, 5, 25, 49, 50, 60) for m in range(len(sch.interp_slots(k)))]
    for slot in slots:
        if slot.center is not None:
            V = slot.center + slot.eps * ab.Z_vertices
        else:
            V = ab.self_loops["R3"].vertices
        for _ in range(30):
            x = rng.dirichlet(np.ones(V.shape[0])) @ V
            lam = slot.weights(x)
            assert np.all(lam >= -1e-12) and abs(lam.sum() - 1) < 1e-12
            np.testing.assert_allclose(lam @ V, x, atol=1e-9)
            if slot.is_box:
                np.testing.assert_allclose(slot.box_weights_unclipped(x), lam, atol=1e-12)


# ---------------------------------------------------------------- packets
def _rollout_in_tubes(sc, ab, plan, x, pk, n_sequences=40, seed=0):
    """Apply the packet's inputs open loop under sequences of W's vertices: every state must stay in its tube.

    All the disturbance sequences for short packets, random ones otherwise; the tubes are taken straight from
    the abstraction.
    """
    tubes = _tube_sequence(sc, ab, plan[0], plan[1], pk.next_comm_step + 1)
    V = sc.W.vertices
    l = pk.l_star
    if V.shape[0] ** l <= 256:
        seqs = itertools.product(range(V.shape[0]), repeat=l)
    else:
        rng = np.random.default_rng(seed)
        seqs = [tuple(rng.integers(V.shape[0], size=l)) for _ in range(n_sequences)]
    worst = -np.inf
    for seq in seqs:
        xs = x.copy()
        for j, (u, wi) in enumerate(zip(pk.inputs, seq)):
            xs = ab.A @ xs + ab.B @ u + V[wi]
            worst = max(worst, min(float(np.max(H @ xs - b)) for H, b in tubes[pk.k + j + 1]))
    return worst


def _states_in_tubes(sc, ab, plan, k, count, rng):
    """Random states in the tube X*_k (any start sample), by rejection from the tube's bounding box."""
    from ncs_ltl.geometry import Polytope

    tubes = _tube_sequence(sc, ab, plan[0], plan[1], k + 1)[k]
    out = []
    while len(out) < count:
        H, b = tubes[int(rng.integers(len(tubes)))]
        V = Polytope.from_hrep(H, b).vertices
        lo, hi = V.min(axis=0), V.max(axis=0)
        x = lo + rng.random(lo.size) * (hi - lo)
        if np.all(H @ x <= b):
            out.append(x)
    return out


@pytest.mark.parametrize("plan_name", list(PLANS))
def test_packets_keep_the_state_in_its_tubes(toy, plan_name):
    """Lemma 2, re-checked: from any x_k in X*_k the inputs keep every disturbed state in X*_{k+l}, l <= l*."""
    sc, ab = toy
    plan = PLANS[plan_name]
    ctrl = SelfTriggeredController(ab, *plan, 10, scenario=sc)
    rng = np.random.default_rng(hash(plan_name) % 2**32)
    for k in (0, 3, 24, 25, 26, 49, 50, 51, 74, 75, 120):
        for x in _states_in_tubes(sc, ab, plan, k, 4, rng):
            pk = ctrl.packet(k, x)
            assert pk.status == "ok", pk.reason
            assert 1 <= pk.l_star <= 10 and pk.next_comm_step == k + pk.l_star
            assert pk.inputs.shape == (pk.l_star, 2) and pk.predicted.shape == (pk.l_star + 1, 2)
            assert np.all(sc.U.contains(pk.inputs, tol=1e-9))
            assert _rollout_in_tubes(sc, ab, plan, x, pk) <= 1e-9


def test_l_star_is_the_largest_safe_silence():
    """eq. nextcom: a longer horizon only extends the packet, and one step beyond l* the reach set leaves the tube.

    The reach set is checked by support sums computed here.
    """
    sc, ab = toy_abstraction()
    plan = PLANS["cycle"]
    ctrl = SelfTriggeredController(ab, *plan, 10, scenario=sc)
    longer = SelfTriggeredController(ab, *plan, 30, scenario=sc)
    tubes = _tube_sequence(sc, ab, *plan, 200)
    rng = np.random.default_rng(3)
    checked = 0
    for k in range(0, 150, 7):
        for x in _states_in_tubes(sc, ab, plan, k, 2, rng):
            pk, pk30 = ctrl.packet(k, x), longer.packet(k, x)
            assert pk.l_star == min(pk30.l_star, 10)
            np.testing.assert_allclose(pk30.inputs[:pk.l_star], pk.inputs)
            if pk30.l_star == 30:
                continue
            l = pk30.l_star + 1
            slot = longer.schedule.interp_slots(k + l - 1)[0]
            xn = ab.A @ pk30.predicted[-1] + ab.B @ (slot.weights(pk30.predicted[-1]) @ slot.vertex_inputs)
            H, b = tubes[k + l][0]
            S = sum(sc.W.support(H @ np.linalg.matrix_power(ab.A, j)) for j in range(l))
            assert np.any(H @ xn + S > b - 1e-12)
            checked += 1
    assert checked > 10


def test_controller_is_a_pure_function_and_restarts_identically(tmp_path):
    sc, ab = toy_abstraction(multi=True)
    path = save_abstraction(ab, tmp_path / "toy.json")
    a = SelfTriggeredController(ab, *PLANS["cycle"], 10)
    rng = np.random.default_rng(11)
    queries = [(int(k), x) for k in rng.integers(0, 500, size=20)
               for x in _states_in_tubes(sc, ab, PLANS["cycle"], int(k), 2, rng)]
    first = [a.packet(k, x) for k, x in queries]
    a.packet(3, sc.x0 + 10)  # an outside-tube query in between changes nothing
    b = SelfTriggeredController(load_abstraction(path, sc), *PLANS["cycle"], 10)
    for (k, x), p in zip(queries, first):
        for q in (a.packet(k, x), b.packet(k, x)):
            assert (q.k, q.next_comm_step, q.status, q.sample, q.pair, q.step) == (p.k, p.next_comm_step, p.status,
                                                                                   p.sample, p.pair, p.step)
            assert np.array_equal(q.inputs, p.inputs) and np.array_equal(q.predicted, p.predicted)


def test_start_sample_is_the_first_whose_tube_holds_the_state():
    sc, ab = toy_abstraction(multi=True)
    ctrl = SelfTriggeredController(ab, *PLANS["cycle"], 10, scenario=sc)
    samples = ab.transitions[("R1", "R2")].samples
    Hz = gauge_matrix(sc.Z)
    for x in ([0.1, 0.1], [0.9, 0.1], [0.1, 0.9], [0.9, 0.9], [0.5, 0.5], [0.3, 0.6]):
        pk = ctrl.packet(0, x)
        first = next(i for i, s in enumerate(samples) if np.all(Hz @ (np.array(x) - s.centers[0]) <= s.eps[0] + 1e-6))
        assert pk.status == "ok" and pk.sample == first


def test_periodic_controller_sends_every_step():
    sc, ab = toy_abstraction()
    ctrl = SelfTriggeredController(ab, *PLANS["all"], 1, scenario=sc)
    rng = np.random.default_rng(5)
    for k in range(0, 200, 9):
        for x in _states_in_tubes(sc, ab, PLANS["all"], k, 2, rng):
            assert ctrl.packet(k, x).l_star == 1


def test_outside_tube_is_reported_and_steered_back():
    sc, ab = toy_abstraction()
    plan = PLANS["cycle"]
    ctrl = SelfTriggeredController(ab, *plan, 10, scenario=sc)
    tubes = _tube_sequence(sc, ab, *plan, 40)
    x = np.array([1.4, 0.5])  # just right of R1, outside X*_0 = R1's cover
    pk = ctrl.packet(0, x)
    assert pk.status == "outside_tube" and pk.l_star == 1 and pk.violation > CONTAINMENT_TOL
    assert "outside its tube" in pk.reason
    assert np.all(sc.U.contains(pk.inputs, tol=1e-9))
    # the input reaches X*_1 minus W: every disturbance lands in X*_1
    H, b = tubes[1][0]
    xn = ab.A @ x + ab.B @ pk.inputs[0]
    assert np.all(H @ xn + sc.W.support(H) <= b + 1e-7)
    # far away: no input reaches, but it gets closer
    far = np.array([4.0, 4.5])
    pk = ctrl.packet(10, far)
    H, b = tubes[11][0]
    before = np.max(H @ (ab.A @ far) - b)
    after = np.max(H @ (ab.A @ far + ab.B @ pk.inputs[0]) - b)
    assert pk.status == "outside_tube" and after < before and np.all(sc.U.contains(pk.inputs, tol=1e-9))


def test_trigger_tube_and_in_tube():
    sc, ab = toy_abstraction(multi=True)
    ctrl = SelfTriggeredController(ab, *PLANS["cycle"], 10, scenario=sc)
    H, b = ctrl.trigger_tube(0, [0.9, 0.9])
    assert np.all(H @ np.array([0.9, 0.9]) <= b + 1e-12)
    assert ctrl.in_tube(0, [0.9, 0.9]) and not ctrl.in_tube(0, [3.0, 3.0])
    assert ctrl.period == 50


# ---------------------------------------------------------------- bad input
@pytest.fixture(scope="module")
def toy_ctrl():
    sc, ab = toy_abstraction()
    return sc, ab, SelfTriggeredController(ab, *PLANS["cycle"], 10, scenario=sc)


@pytest.mark.parametrize("x, match", [
    ([0.3], "length 2"), ([0.3, 0.6, 0.0], "length 2"), ([[0.3, 0.6]], "length 2"), ([np.nan, 0.6], "NaN"),
    ([0.3, np.inf], "NaN or infinite"), (["a", "b"], "numeric"), (None, "length 2"),
])
def test_bad_state_raises(toy_ctrl, x, match):
    _, _, ctrl = toy_ctrl
    with pytest.raises(ControlError, match=match):
        ctrl.packet(0, x)


@pytest.mark.parametrize("k", [-1, 1.5, "3", True, None])
def test_bad_step_raises(toy_ctrl, k):
    _, _, ctrl = toy_ctrl
    with pytest.raises(ControlError, match="step"):
        ctrl.packet(k, [0.3, 0.6])


def test_far_steps_are_inside_the_plan(toy_ctrl):
    sc, ab, ctrl = toy_ctrl
    big = 10**12 + 26
    assert ctrl.schedule.locate(big) == ctrl.schedule.locate(26 + (big - 26) % ctrl.period)


@pytest.mark.parametrize("kwargs, prefix, cycle, match", [
    ({}, ("R1",), ("R9", "R3"), "R9.*not a state"),
    ({}, ("R2",), ("R3",), "initial region is 'R1'"),
    ({}, ("R1",), (), "cycle: is empty"),
    ({}, "R1", ("R2",), "string"),
    ({"missing": [("R2", "R3")]}, ("R1",), ("R2", "R3"), "transition R2 -> R3.*toy: left out"),
    ({"no_loop": ["R3"]}, ("R1", "R2"), ("R3",), "self-loop"),
    ({}, ("R1", "R1"), ("R2", "R3"), None),  # a one-step stay in R1 is allowed (self-loop exists)
])
def test_plan_and_abstraction_that_do_not_belong_together(kwargs, prefix, cycle, match):
    sc, ab = toy_abstraction(**kwargs)
    if match is None:
        SelfTriggeredController(ab, prefix, cycle, 10, scenario=sc)
        return
    with pytest.raises(ControlError, match=match):
        SelfTriggeredController(ab, prefix, cycle, 10, scenario=sc)


@pytest.mark.parametrize("h", [0, -2, 2.5, True])
def test_bad_horizon(h):
    sc, ab = toy_abstraction()
    with pytest.raises(ControlError, match="horizon"):
        SelfTriggeredController(ab, *PLANS["cycle"], h, scenario=sc)


def test_from_plan_needs_a_plan():
    sc, ab = toy_abstraction()
    with pytest.raises(ControlError, match="prefix"):
        SelfTriggeredController.from_plan(ab, "R1 R2", 10)


def test_scenario_of_another_abstraction_is_refused():
    sc, ab = toy_abstraction()
    other, _ = toy_abstraction(z="diamond")
    with pytest.raises(ControlError, match="built for scenario"):
        SelfTriggeredController(ab, *PLANS["cycle"], 10, scenario=other)


# ---------------------------------------------------------------- the paper's example
@pytest.fixture(scope="module")
def paper_plans(paper_abstraction):
    from ncs_ltl.planning import plan
    from ncs_ltl.simulation import PAPER_FORMULAS

    return {name: plan(paper_abstraction, f) for name, f in PAPER_FORMULAS.items()}


@pytest.mark.parametrize("name", ["phi1", "phi2", "phi3"])
def test_paper_packets_in_U_and_safe(paper_scenario, paper_abstraction, paper_plans, name):
    sc, ab = paper_scenario, paper_abstraction
    pl = paper_plans[name]
    plan = (pl.prefix, pl.cycle)
    ctrl = SelfTriggeredController.from_plan(ab, pl, sc.horizon, scenario=sc)
    rng = np.random.default_rng(17)
    for k in rng.integers(0, 1500, size=25):
        for x in _states_in_tubes(sc, ab, plan, int(k), 2, rng):
            pk = ctrl.packet(int(k), x)
            assert pk.status == "ok" and 1 <= pk.l_star <= sc.horizon
            assert np.all(sc.U.contains(pk.inputs, tol=1e-9))
            assert _rollout_in_tubes(sc, ab, plan, x, pk, n_sequences=20) <= 1e-7
