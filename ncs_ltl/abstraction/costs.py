# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""What a transition costs in transmissions: the fewest sends any horizon-H scheme needs to cross it.

The rule is the lower bound of IMPLEMENTATION-NOTES section 7, applied to one
transition's own tubes. After a send at step ``k`` no scheme with horizon
``H`` can stay silent for ``l`` steps unless, for every ``j <= l``, the
disturbance reach set ``W_j = W + A W + ... + A^{j-1} W`` fits in the tube at
``k + j`` even when centred at the best point. With ``Z = {z : Hz z <= 1}``
the tube ``c + eps Z`` admits ``W_j`` iff ``eps >= e_j``, where

    e_j = min_y max_i (Hz_i y + h_{W_j}(Hz_i))                     (one LP per j)

does not depend on the tube's centre, so ``fit_l = max{j <= H : eps_l >= e_j}``
is the longest silence that can end at tube ``l`` (at least 1: Problem 1 makes
room for ``W_1 = W`` in every tube). A region ``{x : H x <= b}`` (a final stay)
admits ``W_j`` iff ``min_y max_i (H_i y + h_{W_j}(H_i) - b_i) <= 0``.

The fewest sends under that rule is a small dynamic program over the steps
(:func:`fewest_sends`). For a transition with tubes ``X_0 .. X_L`` the
convention is the schedule's (IMPLEMENTATION-NOTES section 6):

- entry: a send at the pair's step 0 (its junction, where the state is known
  exactly), counted;
- exit: the silence may run up to step ``L`` (the tube ``X_L``, inside the
  target, is the trigger tube of the junction), where the next transition's
  first send takes over; that send is not counted here;
- ``fit_l`` over Remark 2's start samples is the best sample's, as in the
  run's lower bound (:func:`ncs_ltl.simulation.metrics.max_silent_steps`);
- ``H`` is the scenario's horizon.

So the cost counts the sends at steps ``0 .. L-1``. The sum over a plan's
cycle is never below the lower bound of a lap on the same tubes, and exceeds
it by at most one send per junction (a silence that crosses a junction is
split there). A self-loop is the stay's tube, the region itself: its cost is
per step of the stay, ``1 / l`` with ``l`` the region's longest silence
(at most ``H``), the fewest sends per step any scheme keeps there.

:func:`attach_costs` is called once at the end of the build and stores the
costs in the file (``transmissions_lower_bound`` of each transition and
self-loop); :mod:`ncs_ltl.abstraction.certificate` recomputes them by its own
means.
"""

from __future__ import annotations

import dataclasses
from typing import Sequence

import numpy as np
from numpy.typing import NDArray
from ..geometry import Polytope, disturbance_reach_support, gauge_matrix
from .highs import OffsetLP

FloatArray = NDArray[np.float64]

#: Slack of the "W_j fits in the tube" test (the LPs are solved to about 1e-9).
FIT_TOL = 1e-12

__all__ = ["FIT_TOL", "attach_costs", "fewest_sends", "fit_offsets", "region_silence", "transition_fit",
           "transition_lower_bound"]


def fit_offsets(Hz: FloatArray, S: FloatArray) -> FloatArray:
    """``e_j`` for ``j = 0 .. H`` (see the module docstring): ``c + eps Z`` admits ``W_j`` iff ``eps >= e_j``.

    ``S`` has shape (H + 1, rows of Hz) with ``S[j, i] = h_{W_j}(Hz_i)``.
    """
    lp = OffsetLP(Hz)  # one model for every j: only the right-hand side changes
    return np.array([0.0] + [lp.min_offset(-S[j]) for j in range(1, S.shape[0])])


def tube_fit(eps: FloatArray, e: FloatArray) -> np.ndarray:
    """Per tube size ``eps_l``: the largest ``j <= H`` with ``eps_l >= e_j`` (at least 1)."""
    H = e.shape[0] - 1
    ok = np.asarray(eps, dtype=float)[:, None] >= e[None, 1:] - FIT_TOL  # (tubes, H)
    # W_j grows with j, so the fitting j are 1..fit: count the leading run of True.
    run = np.cumprod(ok, axis=1).sum(axis=1)
    return np.maximum(run, 1).astype(int) if H > 0 else np.ones(ok.shape[0], dtype=int)


def region_silence(H: FloatArray, b: FloatArray, S: FloatArray) -> int:
    """The largest ``j <= H`` with ``W_j`` fitting (centred at the best point) in ``{x : H x <= b}``, at least 1.

    ``S[j, i] = h_{W_j}(H_i)``, shape (H + 1, rows).
    """
    best = 1
    lp = OffsetLP(H)
    for j in range(1, S.shape[0]):
        if lp.min_offset(b - S[j]) > FIT_TOL:
            break
        best = j
    return best


def fewest_sends(fit: Sequence[int] | np.ndarray, horizon: int, *, send_at_end: bool = False) -> int:
    """Fewest sends over steps ``0 .. N`` (``N = len(fit) - 1``) given a send at step 0, counted.

    ``fit[k]`` (``k >= 1``) is the longest silence that may end at step ``k``:
    after a send at ``k0`` the steps ``k0 + 1 .. k0 + l`` can all be silent
    only if ``fit[k0 + j] >= j`` for every ``j <= l``, and ``l <= horizon``.
    With ``send_at_end`` a send at ``N`` is required (and counted); otherwise
    the last silence may run past ``N``. A backward dynamic program.
    """
    f_in = np.asarray(fit, dtype=int)
    N = f_in.shape[0] - 1
    if N < 0:
        return 0
    big = 1 << 30
    f = np.zeros(N + horizon + 2, dtype=np.int64)  # f[k] = sends in [k, N] given a send at k
    f[N] = 1
    for k in range(N - 1, -1, -1):
        best = big
        for l in range(1, horizon + 1):
            if k + l > N:
                if not send_at_end:
                    best = 0  # silent to the end of the window
                break
            if f_in[k + l] < l:
                break  # the reach set outgrows the tube at k + l: no silence of l steps or more
            best = min(best, int(f[k + l]))
        f[k] = 1 + best
    return int(f[0])


def transition_fit(eps_samples: Sequence[FloatArray], e: FloatArray) -> np.ndarray:
    """``fit_l`` for ``l = 0 .. L`` of a transition: the best start sample's (Remark 2)."""
    return np.max(np.stack([tube_fit(eps, e) for eps in eps_samples]), axis=0)


def transition_lower_bound(eps_samples: Sequence[FloatArray], e: FloatArray, horizon: int) -> int:
    """Fewest sends at steps ``0 .. L-1`` to cross a transition (module docstring: entry and exit)."""
    fit = transition_fit(eps_samples, e)
    return fewest_sends(fit, horizon, send_at_end=True) - 1


def attach_costs(scenario, transitions: dict, loops: dict, keep: bool = False) -> tuple[dict, dict]:
    """The build's transitions and self-loops with ``transmissions_lower_bound`` filled in.

    Transitions: :func:`transition_lower_bound` on their tubes (with ``keep``,
    the cost a transition already carries: the builder's workers computed it
    with the same function and offsets); missing ones get None. Self-loops:
    ``1 / region_silence`` of the stay set (the region, or its inner set)
    (sends per step of the stay); missing ones get None. ``H`` is
    ``scenario.horizon``.
    """
    H = int(scenario.horizon)
    Hz = gauge_matrix(scenario.Z)
    A = scenario.model.A
    e = fit_offsets(Hz, disturbance_reach_support(A, scenario.W, Hz, H))
    out_t = {}
    for key, t in transitions.items():
        if keep and t.exists and t.transmissions_lower_bound is not None:
            out_t[key] = t
            continue
        cost = transition_lower_bound([s.eps for s in t.samples], e, H) if t.exists and t.samples else None
        out_t[key] = dataclasses.replace(t, transmissions_lower_bound=cost)
    out_l = {}
    for name, loop in loops.items():
        cost = None
        if loop.exists:
            if loop.inner:  # the stay keeps the inner set S = center + eps Z (abstraction/invariance.py)
                Hs, bs = Hz, loop.eps + Hz @ loop.center
            else:
                R: Polytope = scenario.region(name).polytope
                Hs, bs = R.H, R.b
            cost = 1.0 / region_silence(Hs, bs, disturbance_reach_support(A, scenario.W, Hs, H))
        out_l[name] = dataclasses.replace(loop, transmissions_lower_bound=cost)
    return out_t, out_l
