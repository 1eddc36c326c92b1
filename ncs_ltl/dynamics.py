# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""LTI model and its zero-order-hold discretisation (IMPLEMENTATION-NOTES section 1)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import expm


@dataclass(frozen=True, eq=False)
class LTIModel:
    """Discrete model ``x_{k+1} = A x_k + B u_k + w_k``.

    Attributes
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    period : float
        Sampling period in seconds (0 when the model was given in discrete time).
    """

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    period: float = 0.0

    @property
    def n(self) -> int:
        return int(self.A.shape[0])

    @property
    def m(self) -> int:
        return int(self.B.shape[1])

    def step(self, x: ArrayLike, u: ArrayLike, w: ArrayLike | None = None) -> NDArray[np.float64]:
        xn = self.A @ np.asarray(x, dtype=float) + self.B @ np.asarray(u, dtype=float)
        return xn if w is None else xn + np.asarray(w, dtype=float)


def zero_order_hold(Ac: ArrayLike, Bc: ArrayLike, period: float) -> LTIModel:
    """Exact ZOH: ``A = e^{Ac h}``, ``B = (int_0^h e^{Ac s} ds) Bc``, by one ``expm`` of the block matrix."""
    Acm = np.asarray(Ac, dtype=float)
    Bcm = np.asarray(Bc, dtype=float)
    n, m = Bcm.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = Acm
    M[:n, n:] = Bcm
    E = expm(M * period)
    return LTIModel(E[:n, :n].copy(), E[:n, n:].copy(), float(period))


def lqr_gain(model: LTIModel, Q: ArrayLike, R: ArrayLike) -> NDArray[np.float64]:
    """Discrete LQR feedback ``u = K x`` of ``model`` for the weights ``Q`` (n x n) and ``R`` (m x m).

    ``K = -(R + B' P B)^{-1} B' P A`` with ``P`` the stabilising solution of the
    discrete algebraic Riccati equation (``scipy.linalg.solve_discrete_are``).

    Raises
    ------
    ValueError
        When the Riccati equation has no stabilising solution (``(A, B)`` not
        stabilisable or ``(A, Q)`` not detectable) or ``A + B K`` is not stable.
    """
    from scipy.linalg import solve_discrete_are

    A, B = model.A, model.B
    Qm, Rm = np.asarray(Q, dtype=float), np.asarray(R, dtype=float)
    try:
        P = solve_discrete_are(A, B, Qm, Rm)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise ValueError(f"the Riccati equation has no stabilising solution ({exc})") from None
    K = -np.linalg.solve(Rm + B.T @ P @ B, B.T @ P @ A)
    if not np.all(np.isfinite(K)) or np.max(np.abs(np.linalg.eigvals(A + B @ K))) >= 1.0:
        raise ValueError("the LQR feedback does not stabilise the model ((A, B) not stabilisable?)")
    return K
