# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The shortcut of the failed-nominal diagnosis: a least-norm certificate agrees with the LP it replaces.

``trajectory._joins`` says "inputs in f U join start and goal in L steps" from
the least-norm inputs alone. Here every verdict it gives is checked two other
ways: the inputs it implies are simulated step by step (they must land on the
goal and stay in f U), and the feasibility LP of the relaxed nominal QP (HiGHS,
no corridor) must agree. A "no verdict" is allowed anywhere; a wrong "yes"
nowhere.
"""

from __future__ import annotations

import numpy as np
import pytest

from ncs_ltl.abstraction.build import free_space
from ncs_ltl.abstraction.trajectory import _joins, nominal_trajectory


@pytest.mark.parametrize("scenario_name", ["paper_example", "double_integrator_4d"])
def test_least_norm_certificate_agrees_with_the_lp(scenario_name):
    from pathlib import Path

    from ncs_ltl.config import load_scenario

    sc = load_scenario(Path(__file__).resolve().parents[1] / "config" / f"{scenario_name}.yaml")
    free = free_space(sc, 0, 1)
    rng = np.random.default_rng(7)
    V = sc.outer.vertices
    lo, hi = V.min(axis=0), V.max(axis=0)
    yes = no_verdict = 0
    for _ in range(40):
        start, goal = rng.uniform(lo, hi), rng.uniform(lo, hi)
        L = int(rng.integers(3, 120))
        f = float(rng.choice([0.05, 0.5, 1.0]))
        verdict = _joins(sc.model, sc.U, start, goal, L, f)
        lp = nominal_trajectory(sc.model, sc.U, free, np.vstack([start, goal]), start, goal, L, f,
                                corridor=np.inf, feasibility_only=True)
        if verdict:
            yes += 1
            assert lp is True, (start, goal, L, f)
        else:
            no_verdict += 1
    assert yes >= 5 and no_verdict >= 5  # both outcomes were exercised


def test_least_norm_inputs_land_on_the_goal_inside_the_input_set(paper_scenario):
    """Simulated step by step, the inputs behind a "yes" end at the goal and never leave f U."""
    sc = paper_scenario
    A, B = sc.model.A, sc.model.B
    start, goal, L, f = np.array([-4.0, -4.0]), np.array([2.5, -2.5]), 90, 0.5
    assert _joins(sc.model, sc.U, start, goal, L, f)
    # The least-norm inputs, built here by the normal equations of the stacked dynamics (not the module's lstsq).
    blocks = [np.linalg.matrix_power(A, L - 1 - k) @ B for k in range(L)]
    G = np.hstack(blocks)
    u = G.T @ np.linalg.solve(G @ G.T, goal - np.linalg.matrix_power(A, L) @ start)
    x = start.copy()
    for k in range(L):
        uk = u[k * sc.m:(k + 1) * sc.m]
        assert np.all(sc.U.H @ uk <= f * sc.U.b + 1e-12)
        x = A @ x + B @ uk
    np.testing.assert_allclose(x, goal, atol=1e-9)
    # Too few steps for that distance: no certificate.
    assert not _joins(sc.model, sc.U, start, goal, 3, f)
