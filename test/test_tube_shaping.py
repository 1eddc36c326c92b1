# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Tubes shaped for silence: second-stage tubes, shaped nominals, centred routes, the shaping cost.

The second stage's tubes are the largest of their nominal, the shaped nominal is a nominal, centred
routes keep their clearance, and the cost the shaping LP minimises interpolates 1 / j.

Each property is checked by separate means (separate LPs, the exact distance on dense samples, the
recursion of the dynamics), not by re-reading the builder's flags.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from ncs_ltl.abstraction.build import PairContext, free_space
from ncs_ltl.abstraction.costs import fit_offsets
from ncs_ltl.abstraction.trajectory import _segment_ok, centre_route, route_job
from ncs_ltl.abstraction.tubes import (
    TubeProblem, assemble, d2_caps, eps0_needed, silence_cost, solve_second_stage,
)
from ncs_ltl.config import scenario_from_dict
from ncs_ltl.geometry import disturbance_reach_support, gauge_matrix


@pytest.fixture(scope="module")
def plain_abstraction(paper_scenario):
    """The example built without shaping and without centring (the nominals of the QP along OMPL's routes)."""
    from ncs_ltl.abstraction.build import build_abstraction

    raw = copy.deepcopy(paper_scenario.raw)
    raw["abstraction"].update(shape_nominal=False, centre_routes=False)
    return build_abstraction(scenario_from_dict(raw))


def _index(scenario, name: str) -> int:
    return [r.name for r in scenario.regions].index(name)


@pytest.mark.parametrize("pair", [("R2", "R3"), ("R3", "R2"), ("R2", "R1")])
def test_second_stage_tubes_are_the_largest_on_their_nominal(paper_scenario, plain_abstraction, pair):
    # On a fixed nominal, each tube size alone maximised (one LP per step, the same constraints and
    # bounds) is never above what the second stage gives: its tubes are the greatest element, so no
    # other objective of the second stage could make any tube larger (the nominal must change instead).
    sc = paper_scenario
    i, j = _index(sc, pair[0]), _index(sc, pair[1])
    Ri, Rj = sc.regions[i], sc.regions[j]
    centers = plain_abstraction.transitions[pair].samples[0].centers
    free = free_space(sc, i, j)
    Hz = gauge_matrix(sc.Z)
    tp = TubeProblem(sc.model.A, sc.model.B, Hz, sc.Z.vertices, sc.W.support(Hz), sc.U, Rj.polytope, centers,
                     free.clearance(centers))
    asm = assemble(tp)
    need = eps0_needed(centers[0], Ri.polytope.vertices, Hz) + 1e-7
    caps = d2_caps(centers, sc.Z, Ri.polytope, Rj.polytope)
    s = sc.abstraction
    second = solve_second_stage(tp, asm, need, caps, s.tube_weight, s.margin_weight)
    assert second.ok
    hi = np.minimum(tp.eps_bar, caps)
    lo = np.zeros(tp.L + 1)
    lo[0] = hi[0] = need
    for l in np.linspace(1, tp.L, 8).astype(int):
        c = np.zeros(asm.n_var)
        c[l] = -1.0
        alone = assemble(tp).solve(c, lo, hi, free_margins=True)
        assert alone.ok
        assert second.eps[l] >= alone.eps[l] - 1e-6, (l, second.eps[l], alone.eps[l])


def test_shaped_nominals_are_nominals_with_clear_tubes(paper_scenario, paper_abstraction):
    # The default build shapes some nominals; every nominal (shaped or not) is a trajectory of the model
    # from the start, with inputs in the nominal's share of U, and every tube keeps clear of X_ij by the
    # exact distance.
    sc = paper_scenario
    A, B = sc.model.A, sc.model.B
    f = sc.abstraction.speed_fraction
    shaped = 0
    for (a, b), t in paper_abstraction.transitions.items():
        if not t.exists:
            continue
        shaped += bool(t.checks.get("nominal_shaped"))
        free = free_space(sc, _index(sc, a), _index(sc, b))
        for smp in t.samples:
            x, u = smp.centers, smp.nominal_inputs
            np.testing.assert_allclose(x[1:], x[:-1] @ A.T + u @ B.T, atol=1e-9)
            assert np.all(u @ sc.U.H.T <= f * sc.U.b + 1e-9)
            assert np.all(smp.eps[1:] <= free.clearance(x[1:]) + 1e-7)
    assert shaped >= 6  # measured: 10 of the 12 pairs


def test_centred_route_keeps_its_clearance_and_widens_the_gap(paper_scenario, plain_abstraction):
    # R2 -> R3 passes the unit gap between O2 and O1 (clearance at most 0.5 in the Z-gauge). OMPL's
    # shortened route hugs its inflated obstacles; the centred one keeps the route's clearance level
    # everywhere (exact distance on dense samples of every segment) and passes the gap near its middle.
    sc = paper_scenario
    i, j = _index(sc, "R2"), _index(sc, "R3")
    free = free_space(sc, i, j)
    route = plain_abstraction.transitions[("R2", "R3")].samples[0].route
    ctx = PairContext(sc)
    centres = ctx.centres
    job = route_job(free, centres[i], centres[j], ctx.grid.bottleneck((i, j), centres[i], centres[j]),
                    ctx.grid.cell_gauge, float(ctx.fit[1]))
    level = int(np.argmin(np.abs(np.array(job.clearances) - plain_abstraction.transitions[("R2", "R3")]
                                 .checks["route_clearance"])))
    c = job.clearances[level]
    out = centre_route(route, free, min(job.bottleneck, float(ctx.fit[-1])), job.sets[level])
    np.testing.assert_array_equal(out[0], route[0])
    np.testing.assert_array_equal(out[-1], route[-1])

    def dense(r):
        t = np.linspace(0.0, 1.0, 200)[:, None]
        return np.vstack([a + t * (b - a) for a, b in zip(r[:-1], r[1:])])

    before, after = free.clearance(dense(route)).min(), free.clearance(dense(out)).min()
    assert after >= c - 1e-9
    assert before < 0.4 and after > 0.44, (before, after)  # measured: 0.372 and 0.449
    assert all(_segment_ok(a, b, *job.sets[level]) for a, b in zip(out[:-1], out[1:]))


def test_silence_cost_interpolates_one_over_j_and_is_convex(paper_scenario):
    sc = paper_scenario
    Hz = gauge_matrix(sc.Z)
    e = fit_offsets(Hz, disturbance_reach_support(sc.model.A, sc.W, Hz, sc.horizon))
    slopes, widths = silence_cost(e)
    np.testing.assert_allclose(widths, np.diff(e[1:]))
    values = 1.0 + np.concatenate([[0.0], np.cumsum(slopes * widths)])
    np.testing.assert_allclose(values, 1.0 / np.arange(1, sc.horizon + 1))
    assert np.all(slopes < 0) and np.all(np.diff(slopes) > 0)


def test_switches_off_restore_the_unshaped_build(plain_abstraction):
    assert not any(t.checks.get("nominal_shaped") for t in plain_abstraction.transitions.values() if t.exists)
