# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The abstraction (paper Section IV): the example's transition system, determinism, 3-D, cover, missing pairs.

Guarantees (tube containment, D.1, D.2, invariance) are re-checked by the
independent numpy certificate, not by the builder's own flags.
"""

from __future__ import annotations

import copy
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from ncs_ltl.abstraction.build import build_abstraction
from ncs_ltl.abstraction.certificate import certify
from ncs_ltl.abstraction.system import load_abstraction, save_abstraction
from ncs_ltl.config import load_scenario, scenario_from_dict
from ncs_ltl.errors import AbstractionError, ScenarioError

REPO = Path(__file__).resolve().parent.parent
DATA = Path(__file__).resolve().parent / "data"


def test_example_has_4_states_and_16_transitions(paper_abstraction):
    ts = paper_abstraction.transition_system()
    assert ts.states == ("R1", "R2", "R3", "R4")
    assert ts.init == "R2"
    assert ts.labels == {"R1": "p1", "R2": "p2", "R3": "p3", "R4": "p4"}
    assert len(ts.edges) == 16
    assert ts.edges == frozenset((a, b) for a in ts.states for b in ts.states)


def test_example_tubes_follow_the_paper_shape(paper_abstraction, paper_scenario):
    Z = paper_scenario.Z
    for (src, dst), t in paper_abstraction.transitions.items():
        assert t.exists and t.reason is None and t.checks["D1"] and t.checks["D2"]
        for s in t.samples:
            assert s.L == t.L
            assert s.centers.shape == (t.L + 1, 2) and s.vertex_inputs.shape == (t.L, Z.vertices.shape[0], 2)
            assert s.nominal_inputs.shape == (t.L, 2) and s.margins.shape == (t.L,)
            # The nominal trajectory is dynamically feasible with inputs in speed_fraction * U.
            A, B = paper_scenario.model.A, paper_scenario.model.B
            step = s.centers[:-1] @ A.T + s.nominal_inputs @ B.T
            np.testing.assert_allclose(step, s.centers[1:], atol=1e-9)
            assert np.all(np.abs(s.nominal_inputs) <= 6.0 * paper_scenario.abstraction.speed_fraction + 1e-9)
            # Starts at the Chebyshev centre of R_i, ends near that of R_j (the QP's tolerance).
            np.testing.assert_allclose(s.centers[0], paper_scenario.region(src).polytope.chebyshev[0], atol=1e-12)
            np.testing.assert_allclose(s.centers[-1], paper_scenario.region(dst).polytope.chebyshev[0], atol=1e-3)
            # The second stage holds eps_0 at what D.1 needs (the 1 x 1 region: 0.5) and grows the others.
            assert s.eps[0] == pytest.approx(0.5, abs=1e-6)
            assert np.max(s.eps) > 0.5 and np.all(s.margins >= 0)


def test_self_loops_keep_vertex_inputs(paper_abstraction, paper_scenario):
    for name, loop in paper_abstraction.self_loops.items():
        R = paper_scenario.region(name).polytope
        assert loop.exists
        np.testing.assert_allclose(np.sort(loop.vertices, axis=0), np.sort(R.vertices, axis=0))
        assert np.all(np.abs(loop.vertex_inputs) <= 6.0 + 1e-12)


def test_saved_file_certifies(paper_abstraction_path):
    report = certify(paper_abstraction_path)
    assert report.ok, report.format()
    names = {c.name for c in report.checks}
    assert {"digest", "model", "structure", "R2->R3 vertex_map", "R2->R3 D1", "R2->R3 D2", "R4->R4 invariance"} <= names


def test_round_trip_and_other_scenario_refused(paper_abstraction_path, paper_scenario, tmp_path):
    ab = load_abstraction(paper_abstraction_path, paper_scenario)
    again = save_abstraction(ab, tmp_path / "again.json")
    assert again.read_bytes() == Path(paper_abstraction_path).read_bytes()
    raw = copy.deepcopy(paper_scenario.raw)
    raw["x0"] = [-4.2, -4.0]
    with pytest.raises(AbstractionError, match="rebuild it"):
        load_abstraction(paper_abstraction_path, scenario_from_dict(raw))


def test_same_seed_same_file_twice_in_one_process(paper_scenario, paper_abstraction_path, tmp_path):
    # The session fixture already built once in this process; build again and compare bytes.
    second = save_abstraction(build_abstraction(paper_scenario), tmp_path / "second.json")
    assert second.read_bytes() == Path(paper_abstraction_path).read_bytes()


def test_parent_process_never_imports_ompl_and_logs_stay_clean(tmp_path):
    code = (
        "import sys\n"
        "from ncs_ltl.config import load_scenario\n"
        "from ncs_ltl.abstraction.build import build_abstraction\n"
        "ab = build_abstraction(load_scenario('test/data/scenario_cover.yaml'))\n"
        "assert 'ompl' not in sys.modules, 'OMPL imported in the parent'\n"
        "print(sum(t.exists for t in ab.transitions.values()))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "2"
    assert "nanobind" not in proc.stderr and "leaked" not in proc.stderr
    assert proc.stderr.strip() == ""


def test_three_dimensional_scenario_builds_and_certifies(tmp_path):
    sc = load_scenario(DATA / "scenario_3d.yaml")
    assert (sc.n, sc.m) == (3, 3)
    ab = build_abstraction(sc)
    assert ab.Z_vertices.shape == (8, 3)
    for t in ab.transitions.values():
        assert t.exists, (t.source, t.target, t.reason, t.checks)
        assert t.samples[0].vertex_inputs.shape == (t.L, 8, 3)
    report = certify(save_abstraction(ab, tmp_path / "3d.json"))
    assert report.ok, report.format()
    # Region C is a tetrahedron given by vertices; its self-loop is reported either way, with a reason if missing.
    c_loop = ab.self_loops["C"]
    assert c_loop.exists or c_loop.reason


def test_general_polytopes_build_and_certify(tmp_path):
    # Hexagonal Z, diamond U (as rows of the LP, not bounds), triangular W, polygonal sets.
    sc = load_scenario(DATA / "scenario_polygons.yaml")
    assert sc.U.box is None and sc.Z.box is None and sc.W.box is None
    ab = build_abstraction(sc)
    assert ab.Z_vertices.shape == (6, 2)
    assert len(ab.transition_system().edges) == 9
    report = certify(save_abstraction(ab, tmp_path / "polygons.json"))
    assert report.ok, report.format()


def test_remark2_cover_when_one_tube_cannot_contain_the_region(tmp_path):
    sc = load_scenario(DATA / "scenario_cover.yaml")
    ab = build_abstraction(sc)
    t = ab.transitions[("thin", "goal")]
    assert t.exists and len(t.samples) > 1
    assert {s.L for s in t.samples} == {t.L}
    # One tube around the centre would need eps 1 but the obstacle allows 0.4.
    assert t.checks["eps0_needed"] == pytest.approx(1.0)
    report = certify(save_abstraction(ab, tmp_path / "cover.json"))
    assert report.ok, report.format()
    # With a single sample allowed, the same pair is missing because (D.1) fails.
    raw = copy.deepcopy(sc.raw)
    raw["abstraction"]["max_cover_samples"] = 1
    single = build_abstraction(scenario_from_dict(raw))
    miss = single.transitions[("thin", "goal")]
    assert not miss.exists and miss.reason == "D.1 fails" and miss.L == 0 and not miss.samples


def _walled_scenario() -> dict:
    raw = yaml.safe_load((DATA / "scenario_cover.yaml").read_text())
    raw["regions"]["goal"] = {"proposition": "pgoal", "box": [[2.5, 3.5], [-0.5, 0.5]]}
    raw["workspace"]["obstacles"] = {
        "left": {"box": [[1.5, 2.0], [-1.5, 1.5]]}, "right": {"box": [[4.0, 4.5], [-1.5, 1.5]]},
        "top": {"box": [[1.5, 4.5], [1.0, 1.5]]}, "bottom": {"box": [[1.5, 4.5], [-1.5, -1.0]]},
    }
    return raw


def test_unreachable_pairs_are_missing_with_their_reason(tmp_path):
    # A goal walled in by obstacles: no route either way, never a crash.
    ab = build_abstraction(scenario_from_dict(_walled_scenario()))
    for key in (("thin", "goal"), ("goal", "thin")):
        t = ab.transitions[key]
        assert not t.exists and t.reason == "no path"
    assert len(ab.transition_system().edges) == sum(s.exists for s in ab.self_loops.values())
    report = certify(save_abstraction(ab, tmp_path / "walled.json"))
    assert report.ok, report.format()


def test_disturbance_too_large_stops_before_any_tube_lp():
    raw = yaml.safe_load((DATA / "scenario_cover.yaml").read_text())
    raw["sets"]["W"] = {"linf": 0.5}  # the input moves the state by at most 0.4 per step
    sc = scenario_from_dict(raw)
    # Independent reason: with |B u|_inf <= 0.4 < 0.5 = h_W(e_1), no input can pull a vertex of any
    # tube back by the disturbance's reach along the first axis (A = I here).
    assert np.max(np.abs(sc.model.B) @ np.full(2, 4.0)) < 0.5
    with pytest.raises(ScenarioError, match=r"^sets\.Z: Z cannot be kept") as err:
        build_abstraction(sc)
    assert "enlarge U or shrink W" in str(err.value) and "\n" not in str(err.value)


def test_second_stage_grows_tubes_over_the_paper_objective(paper_scenario):
    # IMPLEMENTATION-NOTES section 3: max eps_0 alone says nothing about the later tubes. One given speed for
    # both (the automatic pace would choose other speeds for other tubes).
    raw = copy.deepcopy(paper_scenario.raw)
    raw["abstraction"]["nominal_speed"] = 2.0
    raw["abstraction"]["shape_nominal"] = False  # the same nominal for both (shaping moves it)
    both = build_abstraction(scenario_from_dict(raw))
    raw["abstraction"]["second_stage"] = False
    first_only = build_abstraction(scenario_from_dict(raw))
    for key, t in first_only.transitions.items():
        s1, s2 = t.samples[0], both.transitions[key].samples[0]
        assert t.exists and s1.eps[0] >= 0.5 and np.all(s1.margins == 0)
        np.testing.assert_array_equal(s1.centers, s2.centers)  # same nominal, same constraints
        assert s2.eps[1:].sum() + s2.margins.sum() >= s1.eps[1:].sum() - 1e-6


def test_cli_abstract_prints_the_table_and_writes_the_file(tmp_path, paper_abstraction_path):
    out = tmp_path / "ab.json"
    cmd = [sys.executable, "-m", "ncs_ltl.cli", "abstract", "config/paper_example.yaml", "-o", str(out)]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0].split()[:6] == ["pair", "L", "eps_0", "D.1", "D.2", "time"]
    assert sum(1 for line in lines if line.startswith("R") and "->" in line.split()[0]) == 16
    assert "transitions: 16" in proc.stdout
    assert "abstraction" in proc.stderr  # the progress bar
    d = json.loads(out.read_text())
    assert d["format"] == "ncs_ltl.abstraction/2" and len(d["transitions"]) == 12
    # Another process, the same seed: the same file as the one built in this process.
    assert out.read_bytes() == Path(paper_abstraction_path).read_bytes()


def _box_gap(a: np.ndarray, b: np.ndarray) -> float:
    """Euclidean distance between two boxes given as ``[[lo, hi], ...]`` (independent of the package)."""
    gaps = [max(0.0, bl - ah, al - bh) for (al, ah), (bl, bh) in zip(a, b)]
    return float(np.hypot(*gaps))


def test_max_transition_steps_no_speed_meets_is_the_reason_of_each_pair(paper_scenario):
    # Issue 8: a bound no speed of the automatic pace's grid meets is the reason, per pair.
    raw = copy.deepcopy(paper_scenario.raw)
    raw["abstraction"]["max_transition_steps"] = 10
    ab = build_abstraction(scenario_from_dict(raw))
    # The grid's fastest peak speed (PACE_GRID's top, in state units per step); every step moves the nominal by
    # at most that, so from R_i to R_j it needs at least gap / speed steps, more than 10 for every pair.
    from ncs_ltl.abstraction.build import PACE_GRID
    from ncs_ltl.abstraction.trajectory import auto_speed

    top = auto_speed(paper_scenario.model, paper_scenario.U, paper_scenario.abstraction.speed_fraction) \
        * 2.0 ** (max(PACE_GRID) / 4.0)
    boxes = {name: np.asarray(r["box"], dtype=float) for name, r in raw["regions"].items()}
    pairs = [(i, j) for i in boxes for j in boxes if i != j]
    for i, j in pairs:
        t = ab.transitions[(i, j)]
        assert _box_gap(boxes[i], boxes[j]) / top > 10
        assert not t.exists and t.reason.startswith("max_transition_steps (10): at "), (i, j, t.reason)
        needed = int(t.reason.rsplit("L = ", 1)[1].split()[0])
        assert needed > 10 and needed >= _box_gap(boxes[i], boxes[j]) / top
    assert all(ab.self_loops[r].exists for r in boxes)  # stays do not move: the bound spares them


def test_max_transition_steps_keeps_the_transitions_that_meet_it(paper_scenario, paper_abstraction, tmp_path):
    # A bound between the pairs' steps: what met it without the bound is still there (a faster speed is
    # searched when the automatic pace's start is too long), nothing longer is, and the file certifies.
    raw = copy.deepcopy(paper_scenario.raw)
    raw["abstraction"]["max_transition_steps"] = 60
    ab = build_abstraction(scenario_from_dict(raw))
    kept = 0
    for key, t in ab.transitions.items():
        if key[0] == key[1]:
            continue
        free = paper_abstraction.transitions[key]
        if t.exists:
            kept += 1
            assert t.L <= 60
        else:
            assert t.reason.startswith("max_transition_steps (60): "), (key, t.reason)
        if free.exists and free.L <= 60:
            assert t.exists, key
    assert 0 < kept < 12
    report = certify(save_abstraction(ab, tmp_path / "bounded.json"))
    assert report.ok, report.format()
