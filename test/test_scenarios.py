# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Scenarios beyond the example, end to end: abstraction, certificate, plan, closed-loop runs.

Every run is checked by the independent run check (:func:`ncs_ltl.simulation.verify_run`) and every
abstraction by the numpy-only certificate. Routes in clutter (a maze with 1-unit gaps), the open
example (R4 -> R2) and the clear-and-holdable pairs of the 16-region map are checked pair by pair.
"""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from ncs_ltl.abstraction.build import analyse_pair, build_abstraction
from ncs_ltl.abstraction.certificate import certify
from ncs_ltl.abstraction.invariance import self_loops
from ncs_ltl.abstraction.system import load_abstraction, save_abstraction
from ncs_ltl.config import load_scenario
from ncs_ltl.planning import plan
from ncs_ltl.simulation import simulate, verify_run

REPO = Path(__file__).resolve().parent.parent
DATA = Path(__file__).resolve().parent / "data"


def _closed_loop(sc, ab, formula, steps, disturbances=("uniform", "adversarial", "vertices")):
    p = plan(ab, formula)
    for dist in disturbances:
        run = simulate(sc, ab, p, steps=steps, disturbance=dist, seed=7)
        check = verify_run(sc, ab, p, formula, run.states)
        assert check.ok, (formula, dist, check)
        assert run.outside_packets == 0
    return p


@pytest.fixture(scope="module")
def di_built(tmp_path_factory):
    sc = load_scenario(REPO / "config" / "double_integrator_4d.yaml")
    ab = build_abstraction(sc)
    path = save_abstraction(ab, tmp_path_factory.mktemp("di") / "di.json")
    return sc, ab, path


def test_double_integrator_every_pair_and_stay(di_built):
    sc, ab, path = di_built
    missing = [(k, t.reason) for k, t in ab.transitions.items() if not t.exists]
    assert not missing
    assert all(loop.exists and loop.center is not None for loop in ab.self_loops.values())
    for t in ab.transitions.values():
        assert t.checks["terminal"] == f"stay set of {t.target}"
    report = certify(path)
    assert report.ok, report.format()
    names = {c.name for c in report.checks}
    assert {"Z", "R1->R1 inside", "R1->R1 invariance", "R1->R2 terminal"} <= names
    # Loads back (the shape recomputed from the scenario is the stored one).
    load_abstraction(path, sc)


@pytest.mark.parametrize("formula", ["G(F p1 & F p2 & F p3)", "F p2 & F G p3"])
def test_double_integrator_closed_loop_has_no_violation(di_built, formula):
    sc, ab, _ = di_built
    _closed_loop(sc, ab, formula, steps=1500)


def test_lower_bound_works_on_an_inner_stay(di_built):
    from ncs_ltl.control.self_triggered import SelfTriggeredController
    from ncs_ltl.simulation import transmission_lower_bound

    sc, ab, _ = di_built
    p = plan(ab, "F p2 & F G p3")
    run = simulate(sc, ab, p, steps=1200, disturbance="adversarial", seed=1)
    ctrl = SelfTriggeredController.from_plan(ab, p, sc.horizon, scenario=sc)
    bound = transmission_lower_bound(ctrl, 1200)
    assert 1 <= bound <= run.transmissions


def test_three_dimensional_scenario_closed_loop(tmp_path):
    sc = load_scenario(DATA / "scenario_3d.yaml")
    ab = build_abstraction(sc)
    assert certify(save_abstraction(ab, tmp_path / "3d.json")).ok
    ts = ab.transition_system()
    formula = "G(F pa & F pb)" if ("A", "B") in ts.edges and ("B", "A") in ts.edges else "F pb"
    _closed_loop(sc, ab, formula, steps=800)
    if ab.self_loops["B"].exists:
        _closed_loop(sc, ab, "F G pb", steps=600, disturbances=("uniform",))


def test_open_example_has_every_pair_including_r4_to_r2(tmp_path):
    sc = load_scenario(REPO / "config" / "open_example.yaml")
    assert [o.name for o in sc.obstacles] == ["O1"]
    ab = build_abstraction(sc)
    assert ab.transitions[("R4", "R2")].exists
    assert all(t.exists for t in ab.transitions.values()), [(k, t.reason) for k, t in ab.transitions.items()]
    assert certify(save_abstraction(ab, tmp_path / "open.json")).ok
    _closed_loop(sc, ab, "G(F p1 & F p2 & F p3 & F p4)", steps=800, disturbances=("uniform",))


def _segment_misses_box(a, b, lo, hi):
    """Whether the segment [a, b] misses the open box (lo, hi): slab test, plain numpy."""
    d = b - a
    t0, t1 = 0.0, 1.0
    for i in range(a.size):
        if abs(d[i]) < 1e-15:
            if a[i] <= lo[i] or a[i] >= hi[i]:
                return True
            continue
        u, v = sorted(((lo[i] - a[i]) / d[i], (hi[i] - a[i]) / d[i]))
        t0, t1 = max(t0, u), min(t1, v)
        if t0 >= t1:
            return True
    return False


def test_maze_route_through_one_unit_gaps(tmp_path):
    # The planner budget is too small for OMPL here: the grid search must find the way.
    sc = load_scenario(DATA / "scenario_maze.yaml")
    ab = build_abstraction(sc)
    raw = yaml.safe_load((DATA / "scenario_maze.yaml").read_text())
    walls = [np.array(w["box"], dtype=float) for w in raw["workspace"]["obstacles"].values()]
    for key in (("west", "east"), ("east", "west")):
        t = ab.transitions[key]
        assert t.exists, t.reason
        assert t.checks["route_planner"] == "grid"
        route = t.samples[0].route
        # Independently: the route avoids both walls (the straight segment does not).
        a, b = route[0], route[-1]
        assert not all(_segment_misses_box(a, b, w[:, 0], w[:, 1]) for w in walls)
        for p, q in zip(route[:-1], route[1:]):
            assert all(_segment_misses_box(p, q, w[:, 0], w[:, 1]) for w in walls)
        # It passes through both 1-unit gaps (each wall is crossed in its gap).
        for w in walls:
            xs = 0.5 * (w[0, 0] + w[0, 1])
            k = int(np.argmax((route[:-1, 0] - xs) * (route[1:, 0] - xs) <= 0))
            s = (xs - route[k, 0]) / (route[k + 1, 0] - route[k, 0])
            y = route[k, 1] + s * (route[k + 1, 1] - route[k, 1])
            assert y > w[1, 1] or y < w[1, 0]
    assert certify(save_abstraction(ab, tmp_path / "maze.json")).ok


def _clear_and_holdable(raw: dict, margin: float = 0.3, hold: float = 3.0) -> list[tuple[str, str]]:
    """Pairs of regions with a clear straight segment between their centres, centres the nominal can hold.

    The centre-to-centre segment keeps ``margin`` (inf-norm) from every obstacle, every other region and the
    outer boundary, and the nominal's input share can hold both centres (``|Ac c|_inf <= hold``, half of the
    bound 6). Plain numpy, from the scenario file alone.
    """
    Ac = np.array(raw["dynamics"]["continuous"]["A"], dtype=float)

    def box(spec):
        a = np.array(spec["box"], dtype=float)
        return a[:, 0], a[:, 1]

    regions = {k: box(v) for k, v in raw["regions"].items()}
    obstacles = [box(v) for v in raw["workspace"]["obstacles"].values()]
    olo, ohi = box(raw["workspace"]["outer"])
    centre = {k: 0.5 * (lo + hi) for k, (lo, hi) in regions.items()}
    out = []
    for a, b in itertools.permutations(regions, 2):
        p, q = centre[a], centre[b]
        if np.abs(Ac @ p).max() > hold or np.abs(Ac @ q).max() > hold:
            continue
        blocking = obstacles + [regions[r] for r in regions if r not in (a, b)]
        if all(_segment_misses_box(p, q, lo - margin, hi + margin) for lo, hi in blocking) and \
                np.all(np.minimum(p, q) - olo >= margin) and np.all(ohi - np.maximum(p, q) >= margin):
            out.append((a, b))
    return out


def test_grid16_every_clear_and_holdable_pair_has_a_transition():
    path = REPO / "config" / "grid16.yaml"
    raw = yaml.safe_load(path.read_text())
    sc = load_scenario(path)
    pairs = _clear_and_holdable(raw)
    assert len(pairs) >= 40
    names = [r.name for r in sc.regions]
    loops = self_loops(sc)
    assert all(loops[r.name].center is None for r in sc.regions if loops[r.name].exists)  # invariant regions
    failed = []
    for a, b in pairs:
        t = analyse_pair(sc, names.index(a), names.index(b), None)
        if not t.exists:
            failed.append((a, b, t.reason))
    assert not failed


def test_reasons_name_one_cause(tmp_path):
    # A goal walled in: "no path". A goal in a strong drift the nominal's input share cannot follow: the bound.
    raw = yaml.safe_load((REPO / "config" / "grid16.yaml").read_text())
    sc = load_scenario(REPO / "config" / "grid16.yaml")
    names = [r.name for r in sc.regions]
    # R4 = (7.5, -7.5): |Ac c|_inf = 7.5 > 6, beyond even the whole input bound.
    c = np.array([7.5, -7.5])
    assert np.abs(np.array(raw["dynamics"]["continuous"]["A"]) @ c).max() > 6
    t = analyse_pair(sc, names.index("R3"), names.index("R4"), None)
    assert not t.exists and t.reason.startswith("no feasible nominal (input bound"), t.reason
    json.dumps(t.checks)  # the checks stay plain data for the file


def test_grid16_regions_without_a_stay_provably_have_none():
    # A robustly invariant S inside R must, at its point s* furthest along a direction d, be pushed back:
    # d.(A - I) s* + h_W(d) <= h_{BU}(-d). When every point of R breaks this for one axis direction d
    # (linear in s: check the vertices), no stay set exists in R. Plain numpy, from the model.
    sc = load_scenario(REPO / "config" / "grid16.yaml")
    A, B = sc.model.A, sc.model.B
    loops = self_loops(sc)
    Uv = sc.U.vertices
    missing = [r for r in sc.regions if not loops[r.name].exists]
    assert {r.name for r in missing} == {"R3", "R4", "R8", "R9", "R13", "R14"}
    for r in missing:
        V = r.polytope.vertices
        proved = False
        for d in np.vstack([np.eye(2), -np.eye(2)]):
            push = float(np.max(-(Uv @ B.T) @ d))  # h_{BU}(-d)
            need = (V @ (A - np.eye(2)).T) @ d + float(np.max(sc.W.vertices @ d))
            proved |= bool(np.all(need > push))
        assert proved, r.name
