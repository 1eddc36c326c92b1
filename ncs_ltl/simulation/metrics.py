"""Figures of a run that do not depend on how it was produced: the lower bound of IMPLEMENTATION-NOTES section 7.

Shared by the offline tables and the report of a recorded bag.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..abstraction.costs import fewest_sends, fit_offsets, region_silence, tube_fit
from ..control.self_triggered import SelfTriggeredController

FloatArray = NDArray[np.float64]


# ---------------------------------------------------------------- lower bound (notes section 7)
def max_silent_steps(controller: SelfTriggeredController) -> np.ndarray:
    """Per table step ``kk``: the largest ``j <= H`` with the reach set ``W_j`` fitting (centred anywhere)
    in the trigger tube at ``kk`` (some start sample).

    A tube ``c + eps Z`` admits ``W_j`` iff ``eps >= e_j`` (:func:`ncs_ltl.abstraction.costs.fit_offsets`,
    one LP per ``j`` for every tube); a region needs one LP per ``j``. The same rule gives the stored
    per-transition costs (:mod:`ncs_ltl.abstraction.costs`).
    """
    sch = controller.schedule
    H = sch.horizon
    e: np.ndarray | None = None
    region_fit: dict[int, int] = {}
    out = np.zeros(sch.table_len, dtype=int)
    for kk in range(sch.table_len):
        best = 1  # W_1 = W fits in every tube of a valid abstraction (Problem 1's constraint)
        for slot in sch.trigger_slots(kk):
            S = slot.b[None, :] - slot.b_reach  # (H + 1, r)
            if slot.eps is not None:
                if e is None:
                    e = fit_offsets(slot.H, S)
                fit = int(tube_fit(np.array([slot.eps]), e)[0])
            else:
                key = id(slot)
                if key not in region_fit:
                    region_fit[key] = region_silence(slot.H, slot.b, S)
                fit = region_fit[key]
            best = max(best, fit)
        out[kk] = best
    return out


def fit_by_step(controller: SelfTriggeredController, steps: int) -> np.ndarray:
    """:func:`max_silent_steps` for every ``k in [0, steps]`` (the schedule's table unrolled)."""
    sch = controller.schedule
    fit_tab = max_silent_steps(controller)
    return np.array([fit_tab[sch.index(k)] for k in range(steps + 1)], dtype=int)


def transmission_lower_bound(controller: SelfTriggeredController, steps: int) -> int:
    """Fewest transmissions over ``k in [0, steps]`` any scheme with horizon ``H`` needs on these tubes.

    No scheme can stay silent for ``l`` steps after sending at ``k`` unless the
    reach set ``W_j`` fits in the tube at ``k + j`` for every ``j <= l``, even
    when centred at the best point (IMPLEMENTATION-NOTES section 7). The fewest
    sends under that rule is a dynamic program over ``k``
    (:func:`ncs_ltl.abstraction.costs.fewest_sends`).
    """
    return fewest_sends(fit_by_step(controller, steps), controller.schedule.horizon)
