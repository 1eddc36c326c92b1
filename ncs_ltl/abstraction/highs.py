# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""HiGHS (highspy) for the builder's LPs: one model, solved, then re-solved with other costs and bounds.

The tube LPs of one start sample share their constraint matrix (Problem 1 and
the second stage differ in costs and column bounds only), so one HiGHS model
serves all of them and each re-solve starts from the previous basis. scipy's
``linprog`` would rebuild and re-check the model on every call (about half of a
small LP's time went there, measured on the example).

Every :class:`LP` is a fresh HiGHS instance (50 us), so no solve depends on what
the process solved before: the file stays the same whatever the number of
workers.
"""

from __future__ import annotations

import highspy
import numpy as np
from numpy.typing import NDArray
from scipy import sparse

FloatArray = NDArray[np.float64]

_OPTIONS = (("output_flag", False), ("solver", "simplex"), ("simplex_strategy", 1), ("random_seed", 0))


class LP:
    """``min c'x`` s.t. ``row_lo <= A x <= row_hi``, ``col_lo <= x <= col_hi`` on HiGHS's dual simplex.

    ``presolve`` is off by default: it finds little to remove in the tube LPs
    and cost about a third of their solve time. ``devex`` prices the dual
    simplex by Devex weights instead of HiGHS's choice (dual steepest edge).
    On the tube LPs and the shaping LPs of
    :func:`~ncs_ltl.abstraction.tubes.shape_nominal` it takes up to 10 % more
    iterations, each cheaper: 15 to 20 % less time, measured on the example's
    LPs in alternating runs. Every transition of the five shipped scenarios kept
    its length and its sends.
    """

    def __init__(self, A: sparse.spmatrix, row_lo: FloatArray, row_hi: FloatArray, col_lo: FloatArray,
                 col_hi: FloatArray, cost: FloatArray | None = None, presolve: bool = False,
                 devex: bool = False) -> None:
        A = sparse.csc_matrix(A)
        self.n = A.shape[1]
        h = highspy._Highs()  # the bare core class: the wrapper's constructor prints a banner
        extra = (("presolve", "on" if presolve else "off"),)
        if devex:
            extra += (("simplex_dual_edge_weight_strategy", 1),)
        for key, val in _OPTIONS + extra:
            h.setOptionValue(key, val)
        # The array form of passModel: filling a HighsLp's fields from numpy copied them element by element
        # (3.5 ms for a shaping LP of 1,450 rows against 0.17 ms, measured on the example). The integrality
        # vector is required by this overload; all zeros (kContinuous) is a plain LP.
        h.passModel(self.n, A.shape[0], A.nnz, int(highspy.MatrixFormat.kColwise), int(highspy.ObjSense.kMinimize),
                    0.0, np.zeros(self.n) if cost is None else np.asarray(cost, dtype=float),
                    np.asarray(col_lo, dtype=float), np.asarray(col_hi, dtype=float),
                    np.asarray(row_lo, dtype=float), np.asarray(row_hi, dtype=float),
                    A.indptr.astype(np.int32), A.indices.astype(np.int32), A.data.astype(float),
                    np.zeros(self.n, dtype=np.int32))
        self._h = h
        self._all = np.arange(self.n, dtype=np.int32)
        # The bounds as last passed: getLp() would copy the whole model (matrix included) on every re-solve.
        self._row_lo = np.asarray(row_lo, dtype=float).copy()
        self._col = (np.asarray(col_lo, dtype=float).copy(), np.asarray(col_hi, dtype=float).copy())

    def solve(self, cost: FloatArray | None = None, col_lo: FloatArray | None = None,
              col_hi: FloatArray | None = None, row_hi: FloatArray | None = None) -> tuple[str, FloatArray | None]:
        """Solve, first replacing the costs, column bounds and/or row upper bounds given: ``(status, x)``.

        ``status`` is ``"optimal"``, ``"infeasible"`` or HiGHS's model status; ``x`` is None unless optimal.
        """
        h = self._h
        if row_hi is not None:
            rows = self._row_lo.size
            h.changeRowsBounds(rows, np.arange(rows, dtype=np.int32), self._row_lo, np.asarray(row_hi, dtype=float))
        if cost is not None:
            h.changeColsCost(self.n, self._all, np.asarray(cost, dtype=float))
        if col_lo is not None or col_hi is not None:
            lo = self._col[0] if col_lo is None else np.asarray(col_lo, dtype=float).copy()
            hi = self._col[1] if col_hi is None else np.asarray(col_hi, dtype=float).copy()
            self._col = (lo, hi)
            h.changeColsBounds(self.n, self._all, lo, hi)
        h.run()
        status = h.getModelStatus()
        if status == highspy.HighsModelStatus.kOptimal:
            return "optimal", np.asarray(h.getSolution().col_value, dtype=float)
        if status == highspy.HighsModelStatus.kInfeasible:
            return "infeasible", None
        return h.modelStatusToString(status), None


class OffsetLP:
    """``min t`` s.t. ``H y - t <= rhs_i`` (``y`` free) for one ``H`` and many right-hand sides.

    The "does a set fit, centred at its best point" test of the transmission costs
    (:mod:`ncs_ltl.abstraction.costs`): one HiGHS model, each right-hand side
    re-solved from the last basis (scipy's ``linprog`` rebuilt the model every
    time: 2 ms a call against about 0.1 ms, measured on the example).
    """

    def __init__(self, H: FloatArray) -> None:
        H = np.asarray(H, dtype=float)
        r, n = H.shape
        cost = np.zeros(n + 1)
        cost[-1] = 1.0
        self._lp = LP(sparse.csc_matrix(np.hstack([H, -np.ones((r, 1))])), np.full(r, -np.inf), np.zeros(r),
                      np.full(n + 1, -np.inf), np.full(n + 1, np.inf), cost)

    def min_offset(self, rhs: FloatArray) -> float:
        """The least ``t`` for this right-hand side (``inf`` when HiGHS finds none)."""
        status, x = self._lp.solve(row_hi=rhs)
        return float(x[-1]) if status == "optimal" and x is not None else float("inf")


def feasible(A: sparse.spmatrix, row_lo: FloatArray, row_hi: FloatArray, col_lo: FloatArray | None = None,
             col_hi: FloatArray | None = None) -> bool | None:
    """Whether ``row_lo <= A x <= row_hi`` (with the column bounds; free columns by default) has a point.

    With presolve, which often decides infeasibility alone. None when HiGHS
    decides neither (an iteration limit, a numerical failure).
    """
    n = A.shape[1]
    lp = LP(A, row_lo, row_hi, np.full(n, -np.inf) if col_lo is None else col_lo,
            np.full(n, np.inf) if col_hi is None else col_hi, presolve=True)
    status, _ = lp.solve()
    if status == "optimal":
        return True
    if status == "infeasible":
        return False
    return None
