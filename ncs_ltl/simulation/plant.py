# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The plant of eq. sys: ``x_{k+1} = A x_k + B u_k + w_k``."""

from __future__ import annotations

from typing import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..dynamics import LTIModel
from ..errors import ControlError, ScenarioError

FloatArray = NDArray[np.float64]


class Plant:
    """The plant ``x_{k+1} = A x_k + B u_k + w_k`` (eq. sys).

    Parameters
    ----------
    model : LTIModel
    x0 : array_like, shape (n,)
    disturbance : callable ``(k, x, u) -> w``, optional
        Zero when omitted.

    Attributes
    ----------
    k : int
        Current step.
    x : ndarray, shape (n,)
        Current state ``x_k``.
    last_w : ndarray or None
        The disturbance of the last step.
    """

    def __init__(self, model: LTIModel, x0: ArrayLike,
                 disturbance: Callable[[int, FloatArray, FloatArray], FloatArray] | None = None) -> None:
        self.A = np.asarray(model.A, dtype=float)
        self.B = np.asarray(model.B, dtype=float)
        self.x = np.array(x0, dtype=float)
        if self.x.shape != (self.A.shape[0],):
            raise ScenarioError(f"x0: expected a vector of length {self.A.shape[0]}, got shape {self.x.shape}")
        self.k = 0
        self.disturbance = disturbance
        self.last_w: FloatArray | None = None

    def step(self, u: ArrayLike) -> FloatArray:
        """Apply ``u_k`` for one step; returns ``x_{k+1}``."""
        uv = np.asarray(u, dtype=float)
        if uv.shape != (self.B.shape[1],):
            raise ControlError(f"input: expected a vector of length {self.B.shape[1]}, got shape {uv.shape}")
        w = np.zeros(self.A.shape[0]) if self.disturbance is None else self.disturbance(self.k, self.x, uv)
        self.x = self.A @ self.x + self.B @ uv + w
        self.last_w = w
        self.k += 1
        return self.x
