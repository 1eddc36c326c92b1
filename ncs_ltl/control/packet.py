# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The packet the controller sends for a state ``x_k`` (Algorithm 1, step 5), shared by both packet strategies."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

STATUS_OK = "ok"
STATUS_OUTSIDE = "outside_tube"


@dataclass(frozen=True, eq=False)
class Packet:
    """What the controller sends back for the state ``x_k``.

    Attributes
    ----------
    k : int
        The transmission step.
    inputs : ndarray, shape (l*, m)
        ``u_k .. u_{k+l*-1}``, applied open loop.
    next_comm_step : int
        ``k + l*``: when the plant sends its state next.
    status : str
        ``"ok"``, or ``"outside_tube"`` when ``x_k`` is not in its tube ``X*_k``
        (then ``l* = 1`` and the input steers back, see the module docstring).
    predicted : ndarray, shape (l* + 1, n)
        ``xhat_k .. xhat_{k+l*}`` (``xhat_k = x_k``).
    violation : float
        ``max_i (H_i x_k - b_i)`` over the rows of ``X*_k`` (best start sample):
        ``<= 0`` inside the tube.
    pair : int
        Index into ``Schedule.pairs`` of the plan pair followed at ``k``.
    step : int
        Step inside that pair.
    sample : int
        Start sample (Remark 2) interpolated at ``k``; -1 when none contains ``x_k``.
    reason : str or None
        Why the status is not ``"ok"``.
    segment : int
        Which plan of a switched run answered (0: the first plan; see
        :mod:`ncs_ltl.control.switching`); ``pair``, ``step`` and ``sample``
        refer to that plan's schedule.
    """

    k: int
    inputs: np.ndarray
    next_comm_step: int
    status: str
    predicted: np.ndarray
    violation: float
    pair: int
    step: int
    sample: int
    reason: str | None = None
    segment: int = 0

    @property
    def l_star(self) -> int:
        """Steps until the next transmission (``>= 1``)."""
        return self.next_comm_step - self.k
