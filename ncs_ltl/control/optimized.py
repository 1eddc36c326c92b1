# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
r"""Optimised packets: the same trigger test as Algorithm 1, fewer transmissions.

The paper's controller (:mod:`ncs_ltl.control.self_triggered`) fixes the
open-loop inputs by vertex interpolation in the tubes and then reads off the
next transmission step ``l*`` from the trigger test (eq. nextcom). Here the
inputs are chosen *for* the trigger test instead: at a transmission step ``k``
with ``x_k`` in its tube, for a number of silent steps ``l'``

.. math::

    \hat x_{k+l} = A^l x_k + \sum_{j<l} A^{l-1-j} B u_{k+j}, \qquad
    H^{(l)} \hat x_{k+l} \le b^{(l)} - S^{(l)}_l - \delta \quad (l = 1..l'),
    \qquad u_{k+j} \in U,

with ``X*_{k+l} = {x : H^{(l)} x <= b^{(l)}}`` the same tube schedule and
``S^{(l)}_l = h_{W_l}(H^{(l)})`` the same precomputed reach-set supports
(``TubeSlot.b_reach``). This is linear in the inputs; it is solved as the LP

.. math::

    \max_{u, t} \; t \quad \text{s.t. the rows above, with } + t \text{ on the
    rows of step } l' \; (\text{``final''}) \text{ or of every step (``all'')},

which is feasible in the sense of the trigger test exactly when ``t* >= 0``;
the optimum also lands ``\hat x_{k+l'}`` as deep as possible in
``X*_{k+l'} - W_{l'}``. Feasibility is monotone in ``l'`` (the rows of ``l'``
are a subset of those of ``l' + 1``), so the largest feasible ``l' <= H`` is
found by bisection above the paper's ``l*``, which is known to pass.

Why the guarantee is the paper's: the inputs are re-rolled exactly and the
trigger test of eq. nextcom is re-checked on them (to ``TRIGGER_TOL``, at
``l = 1`` too); Lemma 2 then gives ``x_{k+l} in X*_{k+l}`` for ``l <= l*``
whatever the disturbance in ``W``. If the optimised packet does not pass, or
is not longer than the paper's, the paper's packet is sent, so ``l*`` is never
smaller than the paper's and at the next transmission the state is again in
its tube, where vertex interpolation (Lemma 1, ``l* >= 1``) is available. The
junction and stay rules are untouched: the tubes ``X*_{k+l}`` are read from the
same schedule. The controller stays a pure function of ``(k, x_k)``.

With several start samples (Remark 2) the tube after a junction depends on
the sample followed; every choice at the junctions inside the horizon is
tried (at most :data:`MAX_CHAINS` sequences), the paper's choice first.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence

import highspy
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .schedule import TRIGGER_TOL, TubeSlot
from .packet import STATUS_OK, Packet

if TYPE_CHECKING:  # pragma: no cover
    from .self_triggered import SelfTriggeredController

FloatArray = NDArray[np.float64]

#: Strategies of :class:`~ncs_ltl.control.self_triggered.SelfTriggeredController`.
STRATEGIES = ("interpolation", "optimized")

#: Landing objectives: margin on the last silent step only, or on every silent step.
OBJECTIVES = ("final", "all")

#: Every row of the LP is tightened by this much, so that a solution HiGHS meets only to
#: its primal feasibility tolerance (1e-7) still passes the exact re-check.
LP_TIGHTEN = 2e-7

#: Most tube sequences (start-sample choices at junctions, Remark 2) tried per packet.
MAX_CHAINS = 8

_INF = highspy.kHighsInf


@dataclass(frozen=True, eq=False)
class OptimizedPacket:
    """An optimised packet and how it was found.

    Attributes
    ----------
    packet : Packet
        What is sent (the paper's packet when optimising gave nothing longer).
    paper_l_star : int
        ``l*`` of the paper's vertex-interpolation packet at the same ``(k, x)``.
    optimized : bool
        Whether ``packet`` carries the LP's inputs (else the paper's).
    margin : float
        The LP's landing margin ``t*`` of the packet sent (``nan`` when the paper's is sent).
    lps : int
        LPs solved.
    limit : str
        What stopped ``l*``: ``"horizon"`` (``l* = H``), ``"tubes"`` (no inputs in
        ``U`` pass the trigger test at ``l* + 1``), ``"paper"`` (the paper's packet
        was sent: outside its tube, ``H = 1`` or nothing better found).
    time_s : float
        Wall time of the whole packet, the paper's packet included (seconds).
    """

    packet: Packet
    paper_l_star: int
    optimized: bool
    margin: float
    lps: int
    limit: str
    time_s: float


class PacketOptimizer:
    """Longest-silence packets over a controller's tube schedule.

    Parameters
    ----------
    controller : SelfTriggeredController
        The paper's controller (its schedule, model and interpolation packet are used).
    objective : str
        ``"final"`` (default): among inputs that reach the longest silence, the
        one landing deepest in the tube of the last silent step; ``"all"``: the
        largest margin common to every silent step.
    keep_paper_inputs : bool
        When the LP cannot beat the paper's ``l*``, send the paper's packet
        (default) rather than the LP's inputs with the same ``l*``.
    """

    def __init__(self, controller: "SelfTriggeredController", objective: str = "final",
                 keep_paper_inputs: bool = True) -> None:
        if objective not in OBJECTIVES:
            from ..errors import ControlError

            raise ControlError(f"objective: expected one of {', '.join(OBJECTIVES)}, got {objective!r}")
        self.ctrl = controller
        self.objective = objective
        self.keep_paper_inputs = bool(keep_paper_inputs)
        A, B = controller.A, controller.B
        n, m = controller.n, controller.m
        H = controller.horizon
        self.n, self.m, self.H = n, m, H
        # A^l and Gamma_l = [A^{l-1} B, ..., A B, B, 0 ...] so that xhat_l = A^l x + Gamma_l u.
        self._Apow = [np.eye(n)]
        for _ in range(H):
            self._Apow.append(A @ self._Apow[-1])
        self._Gam = np.zeros((H + 1, n, H * m))
        for l in range(1, H + 1):
            for j in range(l):
                self._Gam[l, :, j * m:(j + 1) * m] = self._Apow[l - 1 - j] @ B
        U = controller.schedule.U
        self._U_box = U.box
        self._U_H, self._U_b = U.H, U.b
        # The bare core class: the Python wrapper's constructor prints a banner to stdout before any
        # option can be set, which would pollute the CLI's output.
        self._h = highspy._Highs()
        for key, val in (("output_flag", False), ("presolve", "off"), ("solver", "simplex"),
                         ("random_seed", 0)):
            self._h.setOptionValue(key, val)
        self._z_need: list[float] | None = None  # e_l = min{t : Hz c + S_l <= t}, shared by every tube c + eps Z
        self._region_fit: dict[int, int] = {}  # id(region slot) -> largest l with W_l fitting in it

    # ------------------------------------------------------------ an upper bound on l*
    def _min_offset(self, H: FloatArray, r: FloatArray) -> float:
        """``min t`` with ``H c <= r + t`` for some ``c`` (``<= 0``: ``{x : H x <= r}`` is not empty)."""
        rows, n = H.shape
        t, _ = self._run_lp(np.hstack([H, -np.ones((rows, 1))]), r, np.full(n, -_INF), np.full(n, _INF),
                            cap=(-1e6, 1e6), sense=1.0)
        return t

    def _fit(self, slot: TubeSlot) -> int:
        """Largest ``l <= H`` with ``W_l`` fitting somewhere in ``slot`` (the reach set, centred anywhere).

        No inputs can pass the trigger test at ``l`` beyond it; the fit is monotone in
        ``l`` because ``W_{l+1}`` contains a translate of ``W_l``.
        """
        if slot.eps is not None:
            if self._z_need is None:
                Hz = slot.H
                S = slot.b[None, :] - slot.b_reach  # the same S_z for every tube (only b differs)
                self._z_need = [-np.inf] + [self._min_offset(Hz, -S[l]) for l in range(1, self.H + 1)]
            need = self._z_need
            return max([l for l in range(1, self.H + 1) if slot.eps >= need[l] - 1e-12] or [0])
        key = id(slot)
        if key not in self._region_fit:
            self._region_fit[key] = max([l for l in range(1, self.H + 1)
                                         if self._min_offset(slot.H, slot.b_reach[l]) <= 1e-12] or [0])
        return self._region_fit[key]

    def upper_bound(self, slots: Sequence[TubeSlot]) -> int:
        """Largest ``l' <= H`` with ``W_l`` fitting in ``slots[l - 1]`` for every ``l <= l'``."""
        for l in range(1, self.H + 1):
            if self._fit(slots[l - 1]) < l:
                return l - 1
        return self.H

    # ------------------------------------------------------------ tube sequences
    def _chains(self, kk: int, j: int, m_sel: int, paper: Packet) -> list[list[TubeSlot]]:
        """Trigger tubes ``X*_{k+1} .. X*_{k+H}`` for each choice of start samples at junctions.

        The first sequence is the one the paper's prediction follows (as far as it goes).
        """
        c = self.ctrl
        preds = paper.predicted
        chains: list[tuple[list[TubeSlot], int, int, int]] = [([], kk, j, m_sel)]
        for l in range(1, self.H + 1):
            grown = []
            for slots, kk_l, j_l, m_l in chains:
                kk2 = c._next[kk_l]
                if c._junction[kk2]:
                    tslot = c._pairs[j_l][m_l][c._pair_L[j_l]]
                    j2 = c._pair_at[kk2]
                    new = c._pairs[j2]
                    order = list(range(len(new)))
                    if len(new) > 1 and l < preds.shape[0]:
                        first = c._first_containing([s[0] for s in new], preds[l])
                        if first > 0:
                            order.remove(first)
                            order.insert(0, first)
                    if l == self.H:
                        order = order[:1]  # the sample after the last step is never used
                    for m2 in order:
                        grown.append((slots + [tslot], kk2, j2, m2))
                else:
                    tslot = c._pairs[j_l][m_l][c._step_at[kk2]]
                    grown.append((slots + [tslot], kk2, j_l, m_l))
            chains = grown[:MAX_CHAINS]
        return [ch[0] for ch in chains]

    # ------------------------------------------------------------ the LP
    def _solve(self, x: FloatArray, slots: Sequence[TubeSlot], lp: int) -> tuple[float, FloatArray | None]:
        """``(t*, inputs)`` of the LP for ``lp`` silent steps over the tubes ``slots`` (see the module docstring)."""
        m = self.m
        nu = lp * m
        rows, rhs, tcol = [], [], []
        for l in range(1, lp + 1):
            s = slots[l - 1]
            rows.append(s.H @ self._Gam[l, :, :nu])
            rhs.append(s.b_reach[l] - s.H @ (self._Apow[l] @ x) - LP_TIGHTEN)
            tcol.append(np.full(s.H.shape[0], 1.0 if (self.objective == "all" or l == lp) else 0.0))
        M = np.vstack(rows)
        r = np.concatenate(rhs)
        tc = np.concatenate(tcol)
        if self._U_box is not None:
            lo_u = np.tile(self._U_box[0], lp)
            hi_u = np.tile(self._U_box[1], lp)
        else:
            lo_u = np.full(nu, -_INF)
            hi_u = np.full(nu, _INF)
            Uh = np.kron(np.eye(lp), self._U_H)
            M = np.vstack([M, Uh])
            r = np.concatenate([r, np.tile(self._U_b - LP_TIGHTEN, lp)])
            tc = np.concatenate([tc, np.zeros(Uh.shape[0])])
        t, sol = self._run_lp(np.hstack([M, tc[:, None]]), r, lo_u, hi_u, cap=(-_INF, 1e3), sense=-1.0)
        if sol is None:
            return -np.inf, None
        return t, sol.reshape(lp, m)

    def _run_lp(self, A_full: FloatArray, r: FloatArray, lo: FloatArray, hi: FloatArray, cap: tuple[float, float],
                sense: float) -> tuple[float, FloatArray | None]:
        """Optimise ``sense * t`` (the last column) over ``A_full [v; t] <= r``, ``lo <= v <= hi``: ``(t*, v*)``."""
        nc = A_full.shape[1]
        cols = np.nonzero(A_full.T)  # column-wise (column, row) pairs, sorted by column
        lpm = highspy.HighsLp()
        lpm.num_col_ = nc
        lpm.num_row_ = A_full.shape[0]
        cost = np.zeros(nc)
        cost[-1] = sense
        lpm.col_cost_ = cost
        lpm.col_lower_ = np.concatenate([lo, [cap[0]]])
        lpm.col_upper_ = np.concatenate([hi, [cap[1]]])
        lpm.row_lower_ = np.full(A_full.shape[0], -_INF)
        lpm.row_upper_ = r
        lpm.a_matrix_.format_ = highspy.MatrixFormat.kColwise
        lpm.a_matrix_.start_ = np.searchsorted(cols[0], np.arange(nc + 1)).astype(np.int32)
        lpm.a_matrix_.index_ = cols[1].astype(np.int32)
        lpm.a_matrix_.value_ = A_full.T[cols]
        h = self._h
        h.passModel(lpm)
        h.run()
        if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
            return (np.inf if sense > 0 else -np.inf), None
        sol = np.asarray(h.getSolution().col_value, dtype=float)
        return float(sol[-1]), sol[:-1]

    def _rollout(self, x: FloatArray, slots: Sequence[TubeSlot], inputs: FloatArray) -> FloatArray | None:
        """Exact prediction under ``inputs``, or None if the trigger test fails at some step or ``u`` leaves U."""
        if self._U_box is not None:
            inputs = np.clip(inputs, self._U_box[0], self._U_box[1])
        elif np.any(inputs @ self._U_H.T > self._U_b):
            return None
        A, B = self.ctrl.A, self.ctrl.B
        xh = x
        preds = [x]
        for l in range(1, inputs.shape[0] + 1):
            xh = A @ xh + B @ inputs[l - 1]
            s = slots[l - 1]
            if (s.H @ xh - s.b_reach[l]).max() > TRIGGER_TOL:  # eq. nextcom, l = 1 included
                return None
            preds.append(xh)
        return np.array(preds)

    # ------------------------------------------------------------ packets
    def solve(self, k: int, x: ArrayLike) -> OptimizedPacket:
        """The optimised packet for the state ``x`` measured at step ``k``, with how it was found.

        Raises
        ------
        ControlError
            For the same bad inputs as the paper's controller.
        """
        t0 = time.perf_counter()
        c = self.ctrl
        paper = c.interpolation_packet(k, x)
        lp0 = paper.l_star
        if paper.status != STATUS_OK or self.H == 1 or (lp0 >= self.H and self.keep_paper_inputs):
            limit = "horizon" if (paper.status == STATUS_OK and lp0 >= self.H) else "paper"
            return OptimizedPacket(paper, lp0, False, float("nan"), 0, limit, time.perf_counter() - t0)
        xv = np.asarray(paper.predicted[0], dtype=float)
        kk = c.schedule.index(paper.k)
        chains = self._chains(kk, paper.pair, paper.sample, paper)
        best: tuple[int, float, FloatArray, FloatArray] | None = None
        n_lp = 0
        best_l = lp0 if self.keep_paper_inputs else lp0 - 1  # an optimised packet must beat this
        for slots in chains:
            lo = best_l  # an optimised packet must be longer than this
            hi = self.upper_bound(slots)  # the reach set outgrows a tube after it, whatever the inputs
            found = None
            mid = hi  # the bound is usually reached: try it first, then bisect below it
            while lo < hi:
                t, u = self._solve(xv, slots, mid)
                n_lp += 1
                preds = self._rollout(xv, slots, u) if (u is not None and t >= 0.0) else None
                if preds is not None:  # feasibility is monotone in l': everything up to mid passes too
                    lo = mid
                    found = (mid, t, u, preds)
                else:
                    hi = mid - 1
                mid = (lo + hi + 1) // 2
            if found is not None and found[0] > best_l:
                best_l = found[0]
                best = found
            if best_l >= self.H:
                break
        if best is None:
            limit = "horizon" if lp0 >= self.H else "tubes"
            return OptimizedPacket(paper, lp0, False, float("nan"), n_lp, limit, time.perf_counter() - t0)
        lstar, t, u, preds = best
        if self._U_box is not None:
            u = np.clip(u, self._U_box[0], self._U_box[1])
        pk = Packet(k=paper.k, inputs=np.array(u), next_comm_step=paper.k + lstar, status=STATUS_OK,
                    predicted=preds, violation=paper.violation, pair=paper.pair, step=paper.step,
                    sample=paper.sample)
        limit = "horizon" if lstar >= self.H else "tubes"
        return OptimizedPacket(pk, lp0, True, t, n_lp, limit, time.perf_counter() - t0)

    def packet(self, k: int, x: ArrayLike) -> Packet:
        """The optimised packet (see :meth:`solve`)."""
        return self.solve(k, x).packet
