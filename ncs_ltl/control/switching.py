# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
r"""Task switches: a new formula while the robot runs, re-planned on the same abstraction, switched safely.

The abstraction holds every certified transition, so a new formula needs only
a new plan (no new tubes). :class:`SwitchingController` holds the plan being
followed, the plans followed before it (the *segments* of the run) and at most
one *pending* switch, and still answers :meth:`~SwitchingController.packet`
``(k, x)`` like :class:`~ncs_ltl.control.self_triggered.SelfTriggeredController`.

Requests
--------
:meth:`~SwitchingController.request` decides a request at once. It is
*decided at* a communication step ``c`` (by default the controller's next
communication step, the ``next_comm_step`` of its last packet; the offline
loop passes the first communication step at or after the step the user
asked for): the request is visible to the controller from ``c`` on, and
nothing it answered before ``c`` changes. At ``c`` the robot is on a pair
``(R_a, R_b)`` of the current plan, at step ``l`` of it:

- the *start region* ``h`` of the new plan is the region the robot is heading
  to: ``R_b``, the target of the transition it is on (``l >= 1``), or the
  region it is in when ``l = 0`` (a junction, where ``x_c`` lies in the
  previous pair's ``X_L`` inside ``R_a``; the start of a plan; a stay, whose
  pair is ``(R, R)``);
- the new plan is :func:`ncs_ltl.planning.plan` of the formula from ``h``, with
  the controller's cost (default ``"transmissions"``, the energy-aware one);
- a request is **refused** with a one-line reason when its formula does not
  parse, names an unknown proposition, is not stutter-invariant, is
  unsatisfiable or trivially true on one-proposition words, or has no plan
  from ``h``; a refused request changes nothing (every packet stays
  bit-identical to a run without it);
- an accepted request becomes the *pending* switch, replacing any pending one
  (a flood of requests leaves at most one pending switch: the last accepted).

The switch
----------
The pending switch with start region ``h`` takes effect at the first
communication step ``J >= c`` at which the current plan's schedule is at
step 0 of a pair whose source is ``h`` (the junction where the tube of the
transition into ``h`` ends, or a step of a stay in ``h``) and ``x_J`` lies in
``R_h`` and in the new plan's first trigger tube (which holds ``R_h``, see
below; the test guards a stay set smaller than its region). From ``J`` on the
new plan answers; its step index restarts at ``J`` (its schedule's step 0 is
``J``). In a final stay in ``h`` every step
qualifies, so the switch is immediate (``J = c``); when ``c`` is a junction
into ``h`` it is immediate too; otherwise ``J`` is the end of the transition
the robot is on (``J - c < L``).

So that such a junction is a communication step, a packet of the current plan
sent at ``k >= c`` whose silence would run past a junction into ``h``, i.e.
``k < J' < k + l*`` for some such ``J'``, is **ended early** at the first one:
its inputs are the first ``J' - k`` of the packet and its next communication
step is ``J'``. Nothing else of the packet changes.

Why this keeps the guarantees. The trigger test (eq. nextcom) gives
``l* = max{l' <= H : xhat_{k+l} + W_l ⊆ X*_{k+l} for every l <= l'}``; the
condition for ``l' = J' - k <= l*`` is part of the condition for ``l*``, so it
holds too (a shorter silence, never a longer one; this holds as well for the
optimised packets, whose inputs are checked by an exact roll-out at every
``l <= l*``). With ``w`` in ``W`` the state under the first ``J' - k`` inputs is
in ``xhat_{k+l} + W_l ⊆ X*_{k+l}`` for ``l = 1 .. J' - k``: in particular
``x_{J'}`` lies in ``X*_{J'}``, which at a junction into ``h`` is the previous
pair's ``X_L ⊆ R_h`` (constraint (D.2) of the tube) and in a stay is ``R_h``
itself. So the plant transmits at ``J'`` from inside ``R_h``; the old plan's
tubes were followed up to the end of a certified transition (none is left
half-way) and the old segment's trace ends with ``h``. At the switch step ``J``
the new plan's first trigger tube ``X'*_0`` is the union of the start samples'
``X_0`` of its first pair ``(h, .)``, which cover ``R_h`` (Remark 2, (D.1)),
or ``R_h`` for a stay: ``x_J`` is in it, which is all Lemma 1 and the
guarantee of Algorithm 1 need of an initial state. From ``J`` on the run is
the new plan's run from ``x_J``: tube containment for every ``k >= J`` and a
trace that is the new plan's word from ``h``.

If ``x_J`` is not in ``R_h`` or that tube (a disturbance outside ``W`` or a
wrong model broke the guarantee first), the switch waits for the next arrival
of the current plan in ``h`` (the cuts go on forcing a transmission there).

A request may also give its plan (``plan=(prefix, cycle)``, the controller
node's plan parameter): it is accepted when it starts in ``h``, uses the
abstraction's transitions and satisfies the formula (Spot), and then switches
the same way.

Replay
------
A packet is a pure function of ``(k, x_k)`` and the *switch history*, the
:class:`SwitchRecord` of every accepted request (the step it was decided at,
its start region and plan, and the step it took over, if it did): the active
plan at ``k`` is the last one that took over at or before ``k``, the pending
one the last accepted after it that was decided at or before ``k``. A
controller built with ``history=`` the records answers every step exactly as
the one that made them (refused records may be given too; they change
nothing). A switch happens only at a step at or after the last one answered
(steps go forward, resends repeat the same step).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any, Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..abstraction.system import Abstraction
from ..config import Scenario
from ..errors import ControlError, NcsLtlError
from .packet import Packet
from .schedule import CONTAINMENT_TOL, _scenario_of, build_schedule
from .self_triggered import SelfTriggeredController

FloatArray = NDArray[np.float64]

__all__ = ["Segment", "SwitchRecord", "SwitchingController", "request_status"]

#: Plans kept per (formula, start region): a flood of the same requests re-plans once.
PLAN_CACHE_SIZE = 64


def request_status(records: Sequence[SwitchRecord]) -> tuple[str, ...]:
    """Per record, its status: ``"refused"``, ``"switched"``, ``"pending"`` or ``"superseded"``.

    ``"switched"``: its plan took over; ``"pending"``: the last accepted, waiting for its switch;
    ``"superseded"``: accepted, then replaced by a later accepted request.
    """
    last = max((i for i, r in enumerate(records) if r.accepted), default=-1)
    return tuple("refused" if not r.accepted else "switched" if r.took_over is not None
                 else "pending" if i == last else "superseded" for i, r in enumerate(records))


def _word(prefix: Sequence[str], cycle: Sequence[str]) -> str:
    return (" ".join(prefix) + " " if prefix else "") + "(" + " ".join(cycle) + ")^w"


def _names(value: Any, where: str) -> tuple[str, ...]:
    if isinstance(value, str) or not isinstance(value, (list, tuple)):
        raise ControlError(f"{where}: expected a list of region names, got {value!r}")
    return tuple(str(r) for r in value)


def _opt_int(value: Any, where: str) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ControlError(f"{where}: expected a non-negative integer, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class SwitchRecord:
    """One request to change the formula, as decided (and announced).

    Attributes
    ----------
    request : int
        Number of the request (0-based, in the order they were made).
    formula : str
        The formula asked for (as given, stripped).
    step : int
        The communication step it was decided at: it is visible to the
        controller from that step on.
    accepted : bool
    reason : str or None
        Why it was refused (one line).
    start : str or None
        The region the new plan starts from (the robot's heading region at ``step``).
    prefix, cycle : tuple of str
        The new plan (accepted requests), starting in ``start``.
    cost : str or None
        What the new plan minimises (``"given"``: a plan given with the request, not planned).
    took_over : int or None
        The step at which the new plan took over (None: pending, superseded or refused).
    decide_s : float
        Wall time from the request to its decision (re-plan and schedule); not part of a replay.
    """

    request: int
    formula: str
    step: int
    accepted: bool
    reason: str | None = None
    start: str | None = None
    prefix: tuple[str, ...] = ()
    cycle: tuple[str, ...] = ()
    cost: str | None = None
    took_over: int | None = None
    decide_s: float = 0.0

    def word(self) -> str:
        """The new plan as text, ``R3 (R4)^w`` (empty for a refusal)."""
        return _word(self.prefix, self.cycle) if self.accepted else ""

    def as_request(self) -> tuple:
        """What an offline run is given to decide this request the same way.

        ``(step, formula)``, or ``(step, formula, (prefix, cycle))`` for a given plan
        (:func:`ncs_ltl.simulation.simulate`'s ``switches``).
        """
        if self.cost == "given":
            return (self.step, self.formula, (self.prefix, self.cycle))
        return (self.step, self.formula)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready mapping (what is announced; :meth:`from_dict` reads it back)."""
        return {"request": self.request, "formula": self.formula, "step": self.step, "accepted": self.accepted,
                "reason": self.reason, "start": self.start, "prefix": list(self.prefix), "cycle": list(self.cycle),
                "cost": self.cost, "took_over": self.took_over, "decide_s": self.decide_s}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "SwitchRecord":
        """Read an announced record back; one ControlError line when it is malformed."""
        if not isinstance(d, Mapping):
            raise ControlError(f"switch record: expected a mapping, got {type(d).__name__}")
        try:
            accepted = d["accepted"]
            if not isinstance(accepted, bool):
                raise ControlError(f"switch record: 'accepted' must be true or false, got {accepted!r}")
            rec = cls(request=_opt_int(d["request"], "switch record: request"), formula=str(d["formula"]),
                      step=_opt_int(d["step"], "switch record: step"), accepted=accepted,
                      reason=None if d.get("reason") is None else str(d["reason"]),
                      start=None if d.get("start") is None else str(d["start"]),
                      prefix=_names(d.get("prefix", []), "switch record: prefix"),
                      cycle=_names(d.get("cycle", []), "switch record: cycle"),
                      cost=None if d.get("cost") is None else str(d["cost"]),
                      took_over=_opt_int(d.get("took_over"), "switch record: took_over"),
                      decide_s=float(d.get("decide_s", 0.0)))
        except KeyError as exc:
            raise ControlError(f"switch record: missing field {exc.args[0]!r}") from None
        except (TypeError, ValueError):
            raise ControlError("switch record: a field has the wrong type") from None
        if rec.request is None or rec.step is None:
            raise ControlError("switch record: request and step must be given")
        if rec.accepted and (rec.start is None or not rec.cycle):
            raise ControlError(f"switch record {rec.request}: accepted without a start region and a plan")
        if rec.took_over is not None and (not rec.accepted or rec.took_over < rec.step):
            raise ControlError(f"switch record {rec.request}: took over at {rec.took_over}, "
                               f"but it was {'refused' if not rec.accepted else f'decided at {rec.step}'}")
        return rec


@dataclass(frozen=True)
class Segment:
    """A stretch of a run under one plan: from ``step`` until the next segment's ``step``.

    Attributes
    ----------
    index : int
        0 for the first plan, then one per switch.
    step : int
        First step of the segment (the switch step; 0 for the first plan).
        The plan's own step index is ``k - step``.
    formula : str or None
        The formula of the plan (None when the first plan was given without one).
    prefix, cycle : tuple of str
        The plan, starting in ``start``.
    start : str
        Its first region.
    request : int or None
        The request that started it (None for the first plan).
    requested : int or None
        The step that request was decided at (``step - requested``: steps from
        acceptance to the switch).
    """

    index: int
    step: int
    formula: str | None
    prefix: tuple[str, ...]
    cycle: tuple[str, ...]
    start: str
    request: int | None = None
    requested: int | None = None

    def word(self) -> str:
        """The plan as text, ``R3 (R4)^w``."""
        return _word(self.prefix, self.cycle)

    def to_dict(self) -> dict[str, Any]:
        return {"index": self.index, "step": self.step, "formula": self.formula, "prefix": list(self.prefix),
                "cycle": list(self.cycle), "start": self.start, "request": self.request,
                "requested": self.requested}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Segment":
        """Read a segment back (e.g. from a controller's announcement); one ControlError line when malformed."""
        if not isinstance(d, Mapping):
            raise ControlError(f"segment: expected a mapping, got {type(d).__name__}")
        try:
            prefix = _names(d.get("prefix", []), "segment: prefix")
            cycle = _names(d["cycle"], "segment: cycle")
            if not cycle:
                raise ControlError("segment: the cycle is empty")
            return cls(index=_opt_int(d.get("index", 0), "segment: index") or 0,
                       step=_opt_int(d["step"], "segment: step"),
                       formula=None if d.get("formula") is None else str(d["formula"]),
                       prefix=prefix, cycle=cycle, start=str(d.get("start") or (prefix + cycle)[0]),
                       request=_opt_int(d.get("request"), "segment: request"),
                       requested=_opt_int(d.get("requested"), "segment: requested"))
        except KeyError as exc:
            raise ControlError(f"segment: missing field {exc.args[0]!r}") from None


class _Active:
    """A segment with its controller and, per start region, where its schedule arrives there."""

    __slots__ = ("segment", "ctrl", "_arrivals")

    def __init__(self, segment: Segment, ctrl: SelfTriggeredController) -> None:
        self.segment = segment
        self.ctrl = ctrl
        self._arrivals: dict[str, list[bool]] = {}

    def arrivals(self, region: str) -> list[bool]:
        """Per table index: step 0 of a pair whose source is ``region`` (a junction into it, a stay step in it)."""
        got = self._arrivals.get(region)
        if got is None:
            sch = self.ctrl.schedule
            src = np.array([p.source == region for p in sch.pairs], dtype=bool)
            got = self._arrivals[region] = (src[sch.pair_at] & (sch.step_at == 0)).tolist()
        return got

    def heading(self, local: int) -> str:
        """The region the robot is heading to at the plan's step ``local`` (see the module docstring)."""
        sch = self.ctrl.schedule
        kk = sch.index(local)
        pair = sch.pairs[int(sch.pair_at[kk])]
        return pair.source if int(sch.step_at[kk]) == 0 else pair.target


class SwitchingController:
    """Algorithm 1 over a plan that a request may replace while the robot runs (see the module docstring).

    Parameters
    ----------
    abstraction : Abstraction
    prefix, cycle : sequence of str
        The first plan (from the abstraction's initial region).
    horizon : int
        Prediction horizon ``H``.
    formula : str, optional
        The first plan's formula (recorded in its segment).
    scenario : Scenario, optional
        The abstraction's scenario (rebuilt from the abstraction when omitted).
    strategy : str
        Packet strategy of every plan (``"interpolation"`` or ``"optimized"``).
    cost : str or mapping, optional
        What a new plan minimises (:func:`ncs_ltl.planning.plan`; default
        ``"transmissions"`` on an abstraction).
    history : sequence of SwitchRecord or mapping
        Records of an earlier controller (:attr:`history`), to answer exactly as it did.
    precompute : bool
        Build the tubes of every transition and self-loop now (default), so
        that a request costs only the re-plan and the new schedule's tables;
        otherwise a request builds the tubes of the pairs not yet used (about
        6 ms per transition of the example). The cost: on the example about
        0.1 s and 7 MB, on a 16-region system of 233 transitions about 1 s and
        95 MB.

    Raises
    ------
    ControlError
        When the first plan does not belong to the abstraction, or the history is inconsistent.
    PlanningError
        When the cost is unknown.
    """

    def __init__(self, abstraction: Abstraction, prefix: Sequence[str], cycle: Sequence[str], horizon: int, *,
                 formula: str | None = None, scenario: Scenario | None = None, strategy: str = "interpolation",
                 cost: Any = None, history: Sequence[SwitchRecord | Mapping[str, Any]] = (),
                 precompute: bool = True) -> None:
        from ..planning import check_cost

        self.abstraction = abstraction
        self.scenario = _scenario_of(abstraction, scenario)
        self.cost = check_cost(cost)
        self._pair_cache: dict = {}
        if precompute:
            every = [p for p, t in abstraction.transitions.items() if t.exists]
            every += [(r, r) for r, loop in abstraction.self_loops.items() if loop.exists]
            build_schedule(abstraction, prefix, cycle, horizon, self.scenario, pair_cache=self._pair_cache,
                           extra_pairs=every)
        first = SelfTriggeredController(abstraction, prefix, cycle, horizon, scenario=self.scenario,
                                        strategy=strategy, pair_cache=self._pair_cache)
        sch = first.schedule
        self.strategy = first.strategy
        self.horizon = first.horizon
        self.A, self.B, self.n, self.m = first.A, first.B, first.n, first.m
        self._regions = {r.name: (r.polytope.H, r.polytope.b) for r in self.scenario.regions}
        self._active = [_Active(Segment(0, 0, formula, sch.prefix, sch.cycle, (sch.prefix + sch.cycle)[0]), first)]
        self._records: list[SwitchRecord] = []
        self._accepted: list[int] = []  # positions in _records of the accepted requests
        self._pending_ctrl: dict[int, SelfTriggeredController] = {}  # request -> controller, until it takes over
        self._plans: dict[tuple[str, str], Any] = {}  # (formula, start) -> Plan or the refusal's reason
        self._last_k = -1  # the last step answered: switches happen only at or after it
        #: The next communication step (the last packet's ``next_comm_step``): where a request is decided by default.
        self.next_step = 0
        self._restore(history)

    @classmethod
    def from_plan(cls, abstraction: Abstraction, plan: Any, horizon: int, **kwargs: Any) -> "SwitchingController":
        """Build from a planner result (its formula is the first segment's)."""
        try:
            prefix, cycle = plan.prefix, plan.cycle
        except AttributeError:
            raise ControlError("plan: expected an object with 'prefix' and 'cycle' (a planning.Plan)") from None
        kwargs.setdefault("formula", getattr(plan, "formula", None))
        return cls(abstraction, prefix, cycle, horizon, **kwargs)

    # ------------------------------------------------------------ what it holds
    @property
    def history(self) -> tuple[SwitchRecord, ...]:
        """Every request so far, in order, as decided (``took_over`` filled in when it took over)."""
        return tuple(self._records)

    @property
    def segments(self) -> tuple[Segment, ...]:
        """The plans followed so far, the current one last."""
        return tuple(a.segment for a in self._active)

    @property
    def pending(self) -> SwitchRecord | None:
        """The accepted request waiting for its switch (at most one: the last accepted), or None."""
        rec = self._last_accepted()
        return rec if rec is not None and rec.took_over is None else None

    @property
    def controller(self) -> SelfTriggeredController:
        """The current plan's controller (its step index is ``k - segments[-1].step``)."""
        return self._active[-1].ctrl

    @property
    def schedule(self) -> Any:
        """The current plan's schedule."""
        return self._active[-1].ctrl.schedule

    def status(self) -> tuple[str, ...]:
        """:func:`request_status` of :attr:`history`."""
        return request_status(self._records)

    def describe_switch(self, index: int) -> dict[str, Any]:
        """What to announce when segment ``index`` took over: the step, the request, the old and the new plan."""
        if not 1 <= index < len(self._active):
            raise ControlError(f"switch: no segment {index} started by a switch")
        new, old = self._active[index].segment, self._active[index - 1].segment
        return {"step": new.step, "request": new.request, "requested": new.requested, "start": new.start,
                "new": new.to_dict(), "old": old.to_dict()}

    # ------------------------------------------------------------ requests
    def request(self, formula: Any, step: int | None = None, *, plan: Any = None) -> SwitchRecord:
        """Decide a request to follow ``formula`` at once: accept it (the pending switch) or refuse it.

        Parameters
        ----------
        formula : str
            LTL in Spot's syntax (names such as ``phi1`` are resolved by the callers).
        step : int, optional
            The communication step it is decided at (default :attr:`next_step`, the
            controller's next communication step); not before :attr:`next_step`.
        plan : (prefix, cycle), optional
            A plan to follow instead of planning the formula (a plan file): it must
            start in the region the robot is heading to, use transitions of the
            abstraction, and satisfy the formula (Spot); its record's cost is ``"given"``.

        Returns
        -------
        SwitchRecord
            ``accepted`` with the new plan, or refused with ``reason``.

        Raises
        ------
        ControlError
            Only for a bad ``step`` (a refusal is a record, not an exception).
        """
        t0 = time.perf_counter()
        c = self.next_step if step is None else self._check_step(step)
        if c < self.next_step:
            raise ControlError(f"step: a request at step {c} is in the past (the next communication step is "
                               f"{self.next_step})")
        number = len(self._records)
        active = self._active[self._segment_index_at(c)]
        h = active.heading(c - active.segment.step)
        text = formula.strip() if isinstance(formula, str) else formula
        try:
            if plan is None:
                got = self._plan_from(text, h)
                prefix, cycle, cost = got.prefix, got.cycle, got.cost
            else:
                (prefix, cycle), cost = self._given_plan(text, plan, h), "given"
            ctrl = self._controller_for(prefix, cycle, h)
        except NcsLtlError as exc:
            rec = SwitchRecord(number, str(text), c, False, reason=str(exc), start=h,
                               decide_s=time.perf_counter() - t0)
        else:
            prev = self.pending
            if prev is not None:
                self._pending_ctrl.pop(prev.request, None)  # superseded: only its start region still matters
            self._pending_ctrl[number] = ctrl
            active.arrivals(h)  # the cut table, built now rather than in the next packet
            rec = SwitchRecord(number, text, c, True, start=h, prefix=tuple(prefix), cycle=tuple(cycle),
                               cost=cost, decide_s=time.perf_counter() - t0)
        self._append(rec)
        return rec

    def refuse(self, formula: Any, reason: str, step: int | None = None) -> SwitchRecord:
        """Record a request refused before it reached the planner (a plan file that cannot be read, say).

        It is numbered and kept in :attr:`history` like the refusals of
        :meth:`request`, and changes nothing (every packet stays as without it).
        """
        c = self.next_step if step is None else self._check_step(step)
        if c < self.next_step:
            raise ControlError(f"step: a request at step {c} is in the past (the next communication step is "
                               f"{self.next_step})")
        active = self._active[self._segment_index_at(c)]
        rec = SwitchRecord(len(self._records), " ".join(str(formula).split()), c, False,
                           reason=" ".join(str(reason).split()) or "refused",
                           start=active.heading(c - active.segment.step))
        self._append(rec)
        return rec

    def restore(self, history: Sequence[SwitchRecord | Mapping[str, Any]]) -> None:
        """Give a controller that has neither answered nor decided anything the records of an earlier one.

        The same as building it with ``history=`` (a restarted controller node
        learns the history only once it has joined the run).

        Raises
        ------
        ControlError
            When this controller has answered a packet or decided a request already, or the history is inconsistent.
        """
        if self._records or self._last_k >= 0 or len(self._active) > 1:
            raise ControlError("history: this controller has already answered or decided requests")
        self._restore(history)

    def reset(self) -> None:
        """Forget every request and switch: the first plan from step 0 again (a node paired with another run)."""
        del self._active[1:]
        self._records.clear()
        self._accepted.clear()
        self._pending_ctrl.clear()
        self._last_k = -1
        self.next_step = 0

    def _plan_from(self, formula: Any, start: str) -> Any:
        from ..errors import PlanningError
        from ..planning import plan

        if not isinstance(formula, str):
            raise PlanningError(f"formula must be a string, not {type(formula).__name__}")
        if not formula:
            raise PlanningError("formula is empty")
        key = (formula, start)
        got = self._plans.get(key)
        if got is None:
            try:
                got = plan(self.abstraction, formula, self.cost, start=start)
            except PlanningError as exc:
                got = str(exc)
            if len(self._plans) >= PLAN_CACHE_SIZE:
                self._plans.pop(next(iter(self._plans)))
            self._plans[key] = got
        if isinstance(got, str):
            raise PlanningError(got)
        return got

    def _given_plan(self, formula: Any, plan: Any, start: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """A given plan, checked: it starts in ``start`` and its word satisfies the formula (Spot)."""
        from ..errors import PlanningError
        from ..planning.ltl import accepts, check_formula

        try:
            prefix, cycle = plan
        except (TypeError, ValueError):
            raise ControlError("plan: expected (prefix, cycle)") from None
        prefix, cycle = _names(prefix, "plan prefix"), _names(cycle, "plan cycle")
        if not cycle:
            raise ControlError("plan: the cycle is empty")
        if (prefix + cycle)[0] != start:
            raise ControlError(f"plan: starts in {(prefix + cycle)[0]}, but the robot is heading to {start}, "
                               f"where a new plan must start")
        if not isinstance(formula, str) or not formula:
            raise PlanningError("formula: a given plan needs the formula it satisfies")
        ab = self.abstraction
        props = [ab.labels[r] for r in ab.states]
        check_formula(formula, props)
        unknown = [r for r in prefix + cycle if r not in ab.labels]
        if unknown:
            raise ControlError(f"plan: region {unknown[0]!r} is not a state of the abstraction")
        if not accepts(formula, [ab.labels[r] for r in prefix], [ab.labels[r] for r in cycle], props):
            raise PlanningError(f"plan {_word(prefix, cycle)} does not satisfy {formula!r}")
        return prefix, cycle

    def _controller_for(self, prefix: Sequence[str], cycle: Sequence[str], start: str) -> SelfTriggeredController:
        ctrl = SelfTriggeredController(self.abstraction, prefix, cycle, self.horizon, scenario=self.scenario,
                                       strategy=self.strategy, start=start, pair_cache=self._pair_cache)
        old = self._active[-1].ctrl.optimizer
        if ctrl.optimizer is not None and old is not None:
            # The same tubes (shared slots) and the same W: reuse the fit tables the old LPs found.
            ctrl.optimizer._z_need = old._z_need
            ctrl.optimizer._region_fit = old._region_fit
        return ctrl

    def _restore(self, history: Sequence[SwitchRecord | Mapping[str, Any]]) -> None:
        """Replay the records of an earlier controller: decisions in order, each switch once the run is past it.

        At a step, requests are decided before the packet (and its switch), so a
        switch at ``T`` is applied before the first record decided after ``T``.
        """
        waiting: list[tuple[SwitchRecord, int]] = []
        for item in history:
            rec = item if isinstance(item, SwitchRecord) else SwitchRecord.from_dict(item)
            while waiting and waiting[0][1] < rec.step:
                self._take_over(*waiting.pop(0))
            if self._records and rec.request <= self._records[-1].request:
                raise ControlError(f"history: record {rec.request} comes after record {self._records[-1].request}")
            if self._records and rec.step < self._records[-1].step:
                raise ControlError(f"history: record {rec.request} was decided at step {rec.step}, before the "
                                   f"previous one ({self._records[-1].step})")
            if rec.accepted:
                active = self._active[self._segment_index_at(rec.step)]
                h = active.heading(rec.step - active.segment.step)
                if rec.start != h:
                    raise ControlError(f"history: record {rec.request} starts in {rec.start}, but at step "
                                       f"{rec.step} the robot was heading to {h}")
                prev = self.pending
                if prev is not None:
                    self._pending_ctrl.pop(prev.request, None)
                self._pending_ctrl[rec.request] = self._controller_for(rec.prefix, rec.cycle, rec.start)
                active.arrivals(h)
            self._append(replace(rec, took_over=None))
            if rec.took_over is not None:
                waiting.append((self._records[-1], rec.took_over))
            self.next_step = max(self.next_step, rec.step)
        for rec, k in waiting:
            self._take_over(rec, k)
        if len(self._active) > 1:
            self._last_k = self._active[-1].segment.step
            self.next_step = max(self.next_step, self._last_k)

    # ------------------------------------------------------------ where a step is
    def _segment_index_at(self, k: int) -> int:
        for i in range(len(self._active) - 1, 0, -1):
            if self._active[i].segment.step <= k:
                return i
        return 0

    def _append(self, rec: SwitchRecord) -> None:
        if rec.accepted:
            self._accepted.append(len(self._records))
        self._records.append(rec)

    def _last_accepted(self) -> SwitchRecord | None:
        return self._records[self._accepted[-1]] if self._accepted else None

    def _pending_at(self, k: int, seg: int) -> SwitchRecord | None:
        """The switch pending at step ``k`` under segment ``seg``: the last accepted request after it, decided by k."""
        after = self._active[seg].segment.request
        for pos in reversed(self._accepted):
            rec = self._records[pos]
            if after is not None and rec.request <= after:
                return None
            if rec.step <= k:
                return rec
        return None

    def _take_over(self, rec: SwitchRecord, k: int) -> int:
        ctrl = self._pending_ctrl.pop(rec.request, None)
        if ctrl is None:
            raise ControlError(f"history: request {rec.request} took over at step {k}, but a later request "
                               f"had replaced it")
        if k < self._active[-1].segment.step or k < rec.step:
            raise ControlError(f"history: request {rec.request} took over at step {k}, before it could")
        pos = next(i for i in reversed(self._accepted) if self._records[i].request == rec.request)
        self._records[pos] = replace(rec, took_over=k)
        self._active.append(_Active(Segment(len(self._active), k, rec.formula, rec.prefix, rec.cycle, rec.start,
                                            rec.request, rec.step), ctrl))
        return len(self._active) - 1

    # ------------------------------------------------------------ validation (the plain controller's rules)
    def _check_step(self, k: Any) -> int:
        return self._active[0].ctrl._check_step(k)

    # ------------------------------------------------------------ Algorithm 1 with switches
    def packet(self, k: int, x: ArrayLike) -> Packet:
        """The packet for the state ``x`` measured at step ``k`` (see the module docstring).

        Takes a pending switch over when ``k`` is a safe point; ends a packet of
        the current plan early at the first junction into the pending switch's
        start region. ``Packet.segment`` says which plan answered.

        Raises
        ------
        ControlError
            For the same bad inputs as :meth:`SelfTriggeredController.packet`.
        """
        base = self._active[0].ctrl
        k = base._check_step(k)
        x = base._check_state(x)
        seg = self._segment_index_at(k)
        pend = self._pending_at(k, seg)
        if pend is not None and pend.took_over is None and k >= self._last_k and self._safe(seg, pend, k, x):
            seg = self._take_over(pend, k)
            pend = None
        active = self._active[seg]
        s0 = active.segment.step
        pk = active.ctrl.packet(k - s0, x)
        lstar = pk.l_star
        if pend is not None and lstar > 1:
            arrive = active.arrivals(pend.start)
            sch = active.ctrl.schedule
            for j in range(1, lstar):
                if arrive[sch.index(k - s0 + j)]:
                    lstar = j  # a shorter silence passes the same trigger test (module docstring)
                    break
        out = replace(pk, k=k, next_comm_step=k + lstar, inputs=pk.inputs[:lstar], predicted=pk.predicted[:lstar + 1],
                      segment=seg)
        if k >= self._last_k:
            self._last_k = k
            self.next_step = out.next_comm_step
        return out

    def _safe(self, seg: int, pend: SwitchRecord, k: int, x: FloatArray) -> bool:
        """Whether ``k`` is a safe point for the pending plan from ``h``.

        A safe point is step 0 of a pair from ``h`` in the current plan, with ``x`` in ``R_h`` and in the new
        plan's first trigger tube ``X'*_0``.
        """
        active = self._active[seg]
        if not active.arrivals(pend.start)[active.ctrl.schedule.index(k - active.segment.step)]:
            return False
        H, b = self._regions[pend.start]
        return bool(np.all(H @ x <= b + CONTAINMENT_TOL)) and self._pending_ctrl[pend.request].in_tube(0, x)

    # ------------------------------------------------------------ what the disturbance models ask
    def trigger_tube(self, k: int, x: ArrayLike | None = None) -> tuple[FloatArray, FloatArray]:
        """``X*_k`` of the plan active at step ``k`` (as far as the switches are known)."""
        k = self._check_step(k)
        active = self._active[self._segment_index_at(k)]
        return active.ctrl.trigger_tube(k - active.segment.step, x)

    def in_tube(self, k: int, x: ArrayLike, tol: float = CONTAINMENT_TOL) -> bool:
        """Whether ``x`` lies in the trigger tube ``X*_k`` of the plan active at step ``k``."""
        k = self._check_step(k)
        active = self._active[self._segment_index_at(k)]
        return active.ctrl.in_tube(k - active.segment.step, x, tol)

    @property
    def period(self) -> int:
        """Steps per cycle of the current plan."""
        return self._active[-1].ctrl.period
