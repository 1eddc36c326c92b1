# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Algorithm 1: the self-triggered low-level controller (paper Section V.B).

At a transmission step ``k`` the plant sends ``x_k``; the controller predicts
``xhat_k = x_k``, ``xhat_{k+l+1} = A xhat_{k+l} + B u_{k+l}`` with
``u_{k+l} = sum_s lambda_s u*_{s,k+l}`` (eq. com_input: ``lambda`` are convex
weights of ``xhat_{k+l}`` over the vertices of its tube), and sends
``u_k .. u_{k+l*-1}`` with the next transmission step ``k + l*``, where
(eq. nextcom, IMPLEMENTATION-NOTES section 7)

    l* = max{ l' <= H : H_i xhat_{k+l} + sum_{j<l} h_W((A^j)^T H_i) <= b_i
              for every row i of X*_{k+l} and every l <= l' }.

The controller is a pure function of ``(k, x_k)``: it keeps no history, so a
restarted controller that loads the same abstraction and plan answers exactly
as before. Everything per step is tabulated when it is built (see
:mod:`ncs_ltl.control.schedule`); a packet costs a few small numpy operations
per predicted step.

A measured state outside its tube (a disturbance outside W, a wrong model) is
reported as ``status="outside_tube"``; the controller then sends one input
(``l* = 1``) that steers back towards the next tube: the solution of the LP

    min_{u, t} t   s.t.   H_i (A x + B u) - t <= b_i - h_W(H_i)  (X*_{k+1} minus W),
                          u in U,

which is ``t <= 0`` exactly when the next tube can be reached robustly.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import linprog

from ..abstraction.system import Abstraction
from ..config import Scenario
from ..errors import ControlError
from .packet import STATUS_OK, STATUS_OUTSIDE, Packet
from .schedule import CONTAINMENT_TOL, TRIGGER_TOL, Schedule, TubeSlot, build_schedule

if TYPE_CHECKING:  # pragma: no cover
    from .optimized import PacketOptimizer

FloatArray = NDArray[np.float64]

__all__ = ["STATUS_OK", "STATUS_OUTSIDE", "Packet", "SelfTriggeredController"]


class SelfTriggeredController:
    """Algorithm 1 over a plan's tube schedule.

    Parameters
    ----------
    abstraction : Abstraction
    prefix, cycle : sequence of str
        The plan ``prefix (cycle)^omega`` (region names; the first one is the
        abstraction's initial region; a cycle of one region is a final stay).
    horizon : int
        Prediction horizon ``H`` (``H = 1`` gives the periodic scheme).
    scenario : Scenario, optional
        The abstraction's scenario, when the caller has it (otherwise rebuilt
        from the scenario stored in the abstraction).
    strategy : str
        ``"interpolation"`` (default): the paper's packets (vertex
        interpolation); ``"optimized"``: inputs chosen by an LP for the longest
        silence under the same trigger test (:mod:`ncs_ltl.control.optimized`).
    start, pair_cache
        A plan that starts in another region than the initial one, and tubes
        shared with other controllers (see
        :func:`~ncs_ltl.control.schedule.build_schedule`; used by task switches).

    Raises
    ------
    ControlError
        When the plan does not belong to the abstraction or the horizon is invalid.
    """

    def __init__(self, abstraction: Abstraction, prefix: Sequence[str], cycle: Sequence[str], horizon: int,
                 *, scenario: Scenario | None = None, strategy: str = "interpolation", start: str | None = None,
                 pair_cache: dict | None = None) -> None:
        if strategy not in ("interpolation", "optimized"):
            raise ControlError(f"strategy: expected 'interpolation' or 'optimized', got {strategy!r}")
        self.strategy = strategy
        self.abstraction = abstraction
        self.schedule: Schedule = build_schedule(abstraction, prefix, cycle, horizon, scenario, start=start,
                                                 pair_cache=pair_cache)
        self.horizon = self.schedule.horizon
        self.A = np.asarray(abstraction.A, dtype=float)
        self.B = np.asarray(abstraction.B, dtype=float)
        self.n, self.m = self.B.shape
        sch = self.schedule
        # Plain Python tables: list indexing is cheaper than numpy scalar indexing per step.
        self._pairs = [p.slots for p in sch.pairs]
        self._pair_L = [p.L for p in sch.pairs]
        self._pair_at = sch.pair_at.tolist()
        self._step_at = sch.step_at.tolist()
        self._junction = sch.junction_at.tolist()
        self._prev_pair = sch.prev_pair_at.tolist()
        self._next = [sch.next_index(kk) for kk in range(sch.table_len)]
        self._hW = {}  # id(H) -> h_W(H rows), for the fallback LP
        self.optimizer: PacketOptimizer | None = None
        if strategy == "optimized":
            from . import optimized  # imported here: HiGHS is loaded only by controllers that use it

            self.optimizer = optimized.PacketOptimizer(self)

    # ------------------------------------------------------------ construction helpers
    @classmethod
    def from_plan(cls, abstraction: Abstraction, plan: Any, horizon: int, *,
                  scenario: Scenario | None = None, strategy: str = "interpolation") -> "SelfTriggeredController":
        """Build from a planner result with ``prefix`` and ``cycle`` attributes."""
        try:
            prefix, cycle = plan.prefix, plan.cycle
        except AttributeError:
            raise ControlError("plan: expected an object with 'prefix' and 'cycle' (a planning.Plan)") from None
        return cls(abstraction, prefix, cycle, horizon, scenario=scenario, strategy=strategy)

    @property
    def period(self) -> int:
        """Steps per cycle of the plan."""
        return self.schedule.period

    # ------------------------------------------------------------ validation
    def _check_step(self, k: Any) -> int:
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)):
            raise ControlError(f"step: expected a non-negative integer time step, got {k!r}")
        if k < 0:
            raise ControlError(f"step: {int(k)} is before the start of the plan (steps start at 0)")
        return int(k)

    def _check_state(self, x: ArrayLike) -> FloatArray:
        try:
            arr = np.array(x, dtype=float)
        except (TypeError, ValueError):
            raise ControlError("state: not a numeric vector") from None
        if arr.shape != (self.n,):
            raise ControlError(f"state: expected a vector of length {self.n}, got shape {arr.shape}")
        if not math.isfinite(arr.sum()):  # one reduction: any NaN or inf makes the sum non-finite
            raise ControlError(f"state: contains NaN or infinite values ({arr.tolist()})")
        return arr

    # ------------------------------------------------------------ tubes
    def _first_containing(self, slots: Sequence[TubeSlot], x: FloatArray) -> int:
        for i, s in enumerate(slots):
            if np.all(s.H @ x <= s.b + CONTAINMENT_TOL):
                return i
        return -1

    def trigger_tube(self, k: int, x: ArrayLike | None = None) -> tuple[FloatArray, FloatArray]:
        """H-representation ``(H, b)`` of the trigger tube ``X*_k``.

        With several start samples (Remark 2) the tube depends on which one is
        followed: given ``x``, the first sample whose tube contains it (or, if
        none does, the least violated one); without ``x``, the first sample.
        """
        k = self._check_step(k)
        slots = self.schedule.trigger_slots(k)
        if x is None or len(slots) == 1:
            s = slots[0]
        else:
            xv = self._check_state(x)
            i = self._first_containing(slots, xv)
            s = slots[i] if i >= 0 else min(slots, key=lambda t: t.violation(xv))
        return s.H, s.b

    def in_tube(self, k: int, x: ArrayLike, tol: float = CONTAINMENT_TOL) -> bool:
        """Whether ``x`` lies in (some start sample of) the trigger tube ``X*_k``."""
        k = self._check_step(k)
        xv = self._check_state(x)
        return any(np.all(s.H @ xv <= s.b + tol) for s in self.schedule.trigger_slots(k))

    # ------------------------------------------------------------ Algorithm 1
    def packet(self, k: int, x: ArrayLike) -> Packet:
        """Inputs and next transmission step for the state ``x`` measured at step ``k``.

        The paper's packet (:meth:`interpolation_packet`), or the optimised one
        when the controller was built with ``strategy="optimized"``.

        Raises
        ------
        ControlError
            For a state of the wrong size, NaN or infinite entries, or a step
            that is not a non-negative integer.
        """
        if self.optimizer is not None:
            return self.optimizer.packet(k, x)
        return self.interpolation_packet(k, x)

    def interpolation_packet(self, k: int, x: ArrayLike) -> Packet:
        """Algorithm 1's packet (vertex interpolation, eq. com_input) for ``x`` measured at step ``k``.

        Parameters
        ----------
        k : int
            Time step (``>= 0``) at which the plant sent ``x``.
        x : array_like, shape (n,)

        Raises
        ------
        ControlError
            For a state of the wrong size, NaN or infinite entries, or a step
            that is not a non-negative integer.
        """
        k = self._check_step(k)
        x = self._check_state(x)
        sch = self.schedule
        kk = sch.index(k)
        j = self._pair_at[kk]
        step = self._step_at[kk]
        samples = self._pairs[j]

        # Trigger test at l = 0: is x_k in its tube X*_k?
        if self._junction[kk]:
            prev = self._pairs[self._prev_pair[kk]]
            Lp = self._pair_L[self._prev_pair[kk]]
            trig = [s[Lp] for s in prev]
        else:
            trig = [s[step] for s in samples]
        violation = min(float(np.max(s.H @ x - s.b)) for s in trig)
        m_sel = self._first_containing([s[step] for s in samples], x) if len(samples) > 1 else (
            0 if np.all(samples[0][step].H @ x <= samples[0][step].b + CONTAINMENT_TOL) else -1)
        if violation > CONTAINMENT_TOL or m_sel < 0:
            why = ("x_k is outside its tube X*_k" if violation > CONTAINMENT_TOL
                   else "x_k is outside every start tube of the next pair")
            return self._recover(k, kk, x, violation, j, step, m_sel, why)

        A, m = self.A, self.m
        H = self.horizon
        slot = samples[m_sel][step]
        # x_k may sit within CONTAINMENT_TOL outside the tube: the clipped weights keep u_k in U.
        lam = slot.weights(x)
        xh = x
        inputs = []
        preds = [x]
        kk_l = kk
        j_l = j
        m_l = m_sel
        for l in range(1, H + 1):
            ue = lam @ slot.vertex_effect  # [u_{k+l-1}, B u_{k+l-1}] (eq. com_input)
            xn = A @ xh + ue[m:]  # eq. com_state
            kk_l = self._next[kk_l]
            if self._junction[kk_l]:
                tslot = self._pairs[j_l][m_l][self._pair_L[j_l]]
                j_l = self._pair_at[kk_l]
                new = self._pairs[j_l]
                m_l = 0 if len(new) == 1 else self._first_containing([s[0] for s in new], xn)
                nslot = new[m_l][0] if m_l >= 0 else None
            else:
                tslot = nslot = self._pairs[j_l][m_l][self._step_at[kk_l]]
            # l = 1 holds by Lemma 1 (Remark: l* >= 1); test l >= 2 (eq. nextcom).
            if l >= 2 and (tslot.H @ xn - tslot.b_reach[l]).max() > TRIGGER_TOL:
                break
            inputs.append(ue[:m])
            preds.append(xn)
            if nslot is None or l == H:  # no start tube of the next pair holds the prediction: stop here
                break
            xh = xn
            slot = nslot
            # Lemma 1: xhat lies in its tube (minus W), so the box weights need no clipping.
            lam = slot.box_weights_unclipped(xh) if slot.is_box else slot.weights(xh)
        lstar = len(inputs)
        return Packet(k=k, inputs=np.array(inputs), next_comm_step=k + lstar, status=STATUS_OK,
                      predicted=np.array(preds), violation=violation, pair=j, step=step, sample=m_sel)

    def _recover(self, k: int, kk: int, x: FloatArray, violation: float, j: int, step: int, m_sel: int,
                 why: str) -> Packet:
        """``l* = 1`` and the input that steers ``A x + B u`` deepest into ``X*_{k+1} minus W``."""
        nxt = self._next[kk]
        if self._junction[nxt]:
            targets = [s[self._pair_L[j]] for s in self._pairs[j]]
        else:
            targets = [s[self._step_at[nxt]] for s in self._pairs[self._pair_at[nxt]]]
        best_u, best_t = np.zeros(self.m), np.inf
        for s in targets:
            u, t = self._steer(x, s)
            if t < best_t:
                best_u, best_t = u, t
        xn = self.A @ x + self.B @ best_u
        return Packet(k=k, inputs=best_u[None, :], next_comm_step=k + 1, status=STATUS_OUTSIDE,
                      predicted=np.vstack([x, xn]), violation=violation, pair=j, step=step, sample=m_sel,
                      reason=f"{why} (by {violation:.3g}); sending every step and steering back")

    def _steer(self, x: FloatArray, slot: TubeSlot) -> tuple[FloatArray, float]:
        U = self.schedule.U
        key = id(slot.H)
        if key not in self._hW:
            self._hW[key] = self.schedule.W.support(slot.H)
        rhs = slot.b - self._hW[key] - slot.H @ (self.A @ x)
        HB = slot.H @ self.B
        m = self.m
        c = np.zeros(m + 1)
        c[-1] = 1.0
        A_ub = np.vstack([np.hstack([HB, -np.ones((HB.shape[0], 1))]),
                          np.hstack([U.H, np.zeros((U.H.shape[0], 1))])])
        b_ub = np.concatenate([rhs, U.b])
        try:
            res = linprog(c, A_ub=A_ub, b_ub=b_ub, bounds=[(None, None)] * (m + 1), method="highs")
        except (ValueError, RuntimeError):
            return np.zeros(m), np.inf
        if res.status != 0 or res.x is None:
            return np.zeros(m), np.inf  # 0 is in U: a safe input when the LP gives nothing
        return res.x[:m].copy(), float(res.x[-1])
