"""Figures of a run that do not depend on how it was produced: the lower bound of IMPLEMENTATION-NOTES section 7.

Shared by the offline tables and the report of a recorded bag.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linprog

from ..control.self_triggered import SelfTriggeredController

FloatArray = NDArray[np.float64]


# ---------------------------------------------------------------- lower bound (notes section 7)
def _min_fit_offset(H: FloatArray, b: FloatArray | None, S: FloatArray) -> float:
    """``min t`` with ``H c + S <= b + t`` (or ``<= t`` when ``b`` is None) for some ``c``: one LP."""
    r, n = H.shape
    c = np.zeros(n + 1)
    c[-1] = 1.0
    A_ub = np.hstack([H, -np.ones((r, 1))])
    rhs = (np.zeros(r) if b is None else b) - S
    res = linprog(c, A_ub=A_ub, b_ub=rhs, bounds=[(None, None)] * (n + 1), method="highs")
    if res.status != 0:
        return np.inf
    return float(res.x[-1])


def max_silent_steps(controller: SelfTriggeredController) -> np.ndarray:
    """Per table step ``kk``: the largest ``j <= H`` with the reach set ``W_j`` fitting (centred anywhere)
    in the trigger tube at ``kk`` (some start sample).

    A tube ``c + eps Z`` admits ``W_j`` iff ``eps >= e_j = min{t : Hz c + S_j <= t}``,
    so one LP per ``j`` serves every tube; a region needs one LP per ``j``.
    """
    sch = controller.schedule
    H = sch.horizon
    z_need: list[float] | None = None
    region_fit: dict[int, int] = {}
    out = np.zeros(sch.table_len, dtype=int)
    for kk in range(sch.table_len):
        best = 1  # W_1 = W fits in every tube of a valid abstraction (Problem 1's constraint)
        for slot in sch.trigger_slots(kk):
            S = slot.b[None, :] - slot.b_reach  # (H + 1, r)
            if slot.eps is not None:
                if z_need is None:
                    z_need = [_min_fit_offset(slot.H, None, S[j]) for j in range(H + 1)]
                fit = max([j for j in range(1, H + 1) if slot.eps >= z_need[j] - 1e-12], default=1)
            else:
                key = id(slot)
                if key not in region_fit:
                    region_fit[key] = max([j for j in range(1, H + 1)
                                           if _min_fit_offset(slot.H, slot.b, S[j]) <= 1e-12], default=1)
                fit = region_fit[key]
            best = max(best, fit)
        out[kk] = best
    return out


def transmission_lower_bound(controller: SelfTriggeredController, steps: int) -> int:
    """Fewest transmissions over ``k in [0, steps]`` any scheme with horizon ``H`` needs on these tubes.

    No scheme can stay silent for ``l`` steps after sending at ``k`` unless the
    reach set ``W_j`` fits in the tube at ``k + j`` for every ``j <= l``, even
    when centred at the best point (IMPLEMENTATION-NOTES section 7). The fewest
    sends under that rule is a dynamic program over ``k`` (backwards).
    """
    sch = controller.schedule
    fit_tab = max_silent_steps(controller)
    fit = np.array([fit_tab[sch.index(k)] for k in range(steps + 1)])
    H = sch.horizon
    INF = 1 << 30
    f = np.full(steps + H + 2, 0, dtype=np.int64)  # f[k] = sends in [k, steps] given a send at k; 0 past the end
    for k in range(steps, -1, -1):
        best = INF
        for l in range(1, H + 1):
            if k + l <= steps and fit[k + l] < l:
                break  # the reach set outgrows the tube at k + l: silent for l (or more) steps is impossible
            best = min(best, f[k + l] if k + l <= steps else 0)
            if k + l > steps:
                break
        f[k] = 1 + best
    return int(f[0])

