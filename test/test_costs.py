# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Stored transmission costs (issue 8): each transition's fewest sends on its own tubes.

Checked against a brute-force count of send sets, against hand-made tubes
whose reach-set fits are known in closed form, against an independent recount
on the built example (reach-set widths from plain numpy, the count as a
shortest path in a graph of steps), and through the certificate, which must
fail when a stored cost does not match the tubes.
"""

from __future__ import annotations

import itertools
import json
import random
from pathlib import Path

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import shortest_path

from ncs_ltl.abstraction.certificate import certify
from ncs_ltl.abstraction.costs import fewest_sends, fit_offsets, region_silence, transition_lower_bound
from ncs_ltl.geometry import Polytope, disturbance_reach_support, gauge_matrix


def brute_sends(fit, horizon: int, send_at_end: bool) -> int:
    """Fewest sends over 0..N given a send at 0: every send set tried, the silence rule checked directly."""
    N = len(fit) - 1
    best = None
    inner = list(range(1, N + 1))
    for r in range(0, N + 1):
        for chosen in itertools.combinations(inner, r):
            sends = [0, *chosen]
            if send_at_end and sends[-1] != N:
                continue
            ok = True
            for a, b in zip(sends, sends[1:] + [None]):
                # silent steps a+1 .. b-1, and the next send at b (or after N, when b is None) is at most H on
                # and passes the trigger test: so fit[a + j] >= j up to b (up to N past the last send)
                last = N if b is None else b
                if (N + 1 if b is None else b) - a > horizon:
                    ok = False
                for j in range(1, last - a + 1):
                    if fit[a + j] < j:
                        ok = False
            if ok and (best is None or len(sends) < best):
                best = len(sends)
        if best is not None:
            return best
    raise AssertionError("no send set")


def test_fewest_sends_against_brute_force():
    rng = random.Random(4)
    for _ in range(300):
        N = rng.randint(0, 9)
        H = rng.randint(1, 4)
        fit = [0] + [rng.randint(1, 5) for _ in range(N)]
        for end in (False, True):
            assert fewest_sends(fit, H, send_at_end=end) == brute_sends(fit, H, end), (fit, H, end)


def hand_made():
    """A = I, W = [-0.1, 0.1]^2, Z the unit box: W_j is the box of half-width 0.1 j, so e_j = 0.1 j."""
    A = np.eye(2)
    W = Polytope.from_box([-0.1, -0.1], [0.1, 0.1])
    Z = Polytope.from_box([-1, -1], [1, 1])
    Hz = gauge_matrix(Z)
    return A, W, Hz


def test_fit_offsets_in_closed_form():
    A, W, Hz = hand_made()
    e = fit_offsets(Hz, disturbance_reach_support(A, W, Hz, 10))
    np.testing.assert_allclose(e, 0.1 * np.arange(11), atol=1e-9)


def test_transition_cost_on_hand_made_tubes():
    A, W, Hz = hand_made()
    e = fit_offsets(Hz, disturbance_reach_support(A, W, Hz, 4))
    # eps 0.45 admits W_1..W_4 (H = 4): silent 4 steps at a time; steps 1..8 -> sends at 0 and 4, arrive at 8
    assert transition_lower_bound([np.full(9, 0.45)], e, 4) == 2
    # a bottleneck of size 0.15 at step 3 admits W_1 only: a send at 2 (or 3 itself)... by hand: 0, 2, 3, 7
    eps = np.array([0.45, 0.45, 0.45, 0.15, 0.45, 0.45, 0.45, 0.45, 0.45])
    # silence ending at step 3 must have started at 2; from 3, four steps reach 7, then one more to 8
    assert transition_lower_bound([eps], e, 4) == brute_sends([0] + [4 if x > 0.4 else 1 for x in eps[1:]], 4,
                                                              True) - 1 == 3
    # Remark 2: a second sample that is wide at step 3 lifts the bottleneck (the best sample counts)
    assert transition_lower_bound([eps, np.full(9, 0.45)], e, 4) == 2
    # a region [0, 1]^2 admits the box of half-width 0.1 j while 0.2 j <= 1: silence 5 (H = 10)
    R = Polytope.from_box([0, 0], [1, 1])
    assert region_silence(R.H, R.b, disturbance_reach_support(A, W, R.H, 10)) == 5
    assert region_silence(R.H, R.b, disturbance_reach_support(A, W, R.H, 3)) == 3  # capped at H


def _widths(A, w, l):
    """Per-axis full widths of W_l for the box W = [-w, w]^n: sum_j 2 w |A^j| row sums (independent of geometry)."""
    return sum(2 * w * np.abs(np.linalg.matrix_power(A, j)).sum(axis=1) for j in range(l))


def test_stored_costs_match_an_independent_recount(paper_scenario, paper_abstraction):
    """The example: box Z and W, so W_j fits in c + eps Z iff eps >= half its widest width; count by shortest path."""
    sc, ab = paper_scenario, paper_abstraction
    H = sc.horizon
    half = np.array([0.0] + [_widths(sc.model.A, 0.15, j).max() / 2 for j in range(1, H + 1)])
    for (a, b), t in ab.transitions.items():
        assert t.exists and isinstance(t.transmissions_lower_bound, int)
        eps = np.max(np.stack([s.eps for s in t.samples]), axis=0)  # one sample here; the best one in general
        fit = [max([j for j in range(1, H + 1) if e >= half[j] - 1e-9], default=1) for e in eps]
        # graph of steps 0..L: an edge k -> k + l for every allowed silence; sends = edges on a shortest path
        L = t.L
        rows, cols = [], []
        for k in range(L):
            for l in range(1, H + 1):
                if k + l > L or fit[k + l] < l:
                    break
                rows.append(k)
                cols.append(k + l)
        G = csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(L + 1, L + 1))
        assert t.transmissions_lower_bound == int(shortest_path(G, indices=0, unweighted=True)[L]), (a, b)
    # stays: the reach set outgrows a 1 x 1 region after 3 steps (notes section 7)
    fits = max(j for j in range(1, H + 1) if _widths(sc.model.A, 0.15, j).max() <= 1.0)
    assert fits == 3
    assert all(loop.transmissions_lower_bound == pytest.approx(1 / fits) for loop in ab.self_loops.values())


def test_plan_by_transmissions_costs_its_stored_cycle(paper_abstraction):
    from ncs_ltl.planning import plan

    ab = paper_abstraction
    for formula in ("G(F p1 & F p2 & F p3 & F p4)", "G(F p2 & F p3)"):
        p = plan(ab, formula)  # the default cost: transmissions
        assert p.cost == "transmissions"
        cyc = p.cycle + (p.cycle[0],)
        assert p.cycle_cost == sum(ab.transitions[e].transmissions_lower_bound for e in zip(cyc[:-1], cyc[1:]))
        hop = plan(ab, formula, "hops")
        hcyc = hop.cycle + (hop.cycle[0],)
        assert p.cycle_cost <= sum(ab.transitions[e].transmissions_lower_bound for e in zip(hcyc[:-1], hcyc[1:]))


# ---------------------------------------------------------------- the certificate
@pytest.fixture()
def doc(paper_abstraction_path) -> dict:
    return json.loads(Path(paper_abstraction_path).read_text())


def _certify(tmp_path: Path, d: dict):
    p = tmp_path / "cost.json"
    p.write_text(json.dumps(d))
    return certify(p)


def test_certificate_checks_every_stored_cost(paper_abstraction_path):
    report = certify(paper_abstraction_path)
    names = {c.name for c in report.checks}
    assert report.ok
    assert {"R1->R2 cost", "R4->R3 cost", "R1->R1 cost", "R4->R4 cost"} <= names


@pytest.mark.parametrize("change", [1, -1, None])
def test_a_stored_cost_that_does_not_match_the_tubes_fails(doc, tmp_path, change):
    t = next(t for t in doc["transitions"] if t["source"] == "R2" and t["target"] == "R3")
    t["transmissions_lower_bound"] = None if change is None else t["transmissions_lower_bound"] + change
    report = _certify(tmp_path, doc)
    assert not report.ok and {c.name for c in report.failures} == {"R2->R3 cost"}


def test_a_stored_stay_cost_that_does_not_match_fails(doc, tmp_path):
    loop = next(s for s in doc["self_loops"] if s["region"] == "R4")
    loop["transmissions_lower_bound"] = 0.25  # claims a silence of 4 steps in R4
    report = _certify(tmp_path, doc)
    assert not report.ok and {c.name for c in report.failures} == {"R4->R4 cost"}


def test_enlarged_tubes_change_the_cost_the_certificate_expects(doc, tmp_path):
    """Tubes made wider (inputs left alone) fail the vertex map, and the stored cost no longer matches them."""
    t = next(t for t in doc["transitions"] if t["source"] == "R1" and t["target"] == "R2")
    s = t["samples"][0]
    s["eps"] = [e * 3 for e in s["eps"]]
    report = _certify(tmp_path, doc)
    failed = {c.name for c in report.failures}
    assert "R1->R2 cost" in failed and "R1->R2 vertex_map" in failed
