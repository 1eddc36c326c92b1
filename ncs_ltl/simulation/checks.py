# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The independent run check: a run's guarantees re-derived from the stored tubes and the scenario alone.

:func:`verify_run` checks a run (any array of states, e.g. the ground truth
recorded in a bag) against the abstraction and plan *without* the controller
code: tube exits per step, obstacle hits, leaving the outer set, the trace
(Definitions 1-2), its consistency with the plan's word, and Spot's verdict on
the lasso formed by the run's trace and the plan's cycle.

:func:`verify_switched_run` does the same for a run whose formula was changed
while it ran (:mod:`ncs_ltl.control.switching`), segment by segment, and
checks that every switch happened at a safe point.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..abstraction.system import Abstraction
from ..config import Scenario
from ..control.schedule import CONTAINMENT_TOL
from ..errors import ControlError
from ..geometry import Polytope, gauge_matrix
from .loop import lasso_of

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class RunCheck:
    """The guarantees of a run, re-checked from the tubes and the scenario alone.

    Attributes
    ----------
    steps : int
        Number of states checked (``x_0 .. x_{steps-1}``).
    tube_exit_steps : tuple of int
        Steps ``k`` with ``x_k`` outside every start sample of its tube ``X*_k``.
    max_tube_violation : float
        Largest ``max_i (H_i x_k - b_i)`` over the run (``<= 0``: always inside).
    obstacle_hit_steps, outer_exit_steps : tuple of int
        Steps inside an obstacle's interior / outside the outer set.
    trace : tuple of str
        The run's trace (Definitions 1-2: drop pi_0, collapse repeats), as region names.
    letters_expected : int
        Letters of the plan's word the schedule has completed by the last step.
    trace_consistent : bool
        The trace is a prefix of the plan's word and reaches ``letters_expected``.
    trace_problem : str or None
        Why it is not.
    accepted : bool or None
        Spot: does the run's trace, continued by the plan (the rest of its
        prefix or of the current cycle pass, then the cycle forever; the cycle
        alone when the trace has left the plan), satisfy the formula (None: no
        formula given).
    """

    steps: int
    tube_exit_steps: tuple[int, ...]
    max_tube_violation: float
    obstacle_hit_steps: tuple[int, ...]
    outer_exit_steps: tuple[int, ...]
    trace: tuple[str, ...]
    letters_expected: int
    trace_consistent: bool
    trace_problem: str | None
    accepted: bool | None

    @property
    def tube_exits(self) -> int:
        return len(self.tube_exit_steps)

    @property
    def obstacle_hits(self) -> int:
        return len(self.obstacle_hit_steps)

    @property
    def outer_exits(self) -> int:
        return len(self.outer_exit_steps)

    @property
    def trace_violations(self) -> int:
        """1 when the trace breaks the plan or the formula, else 0."""
        return int(not self.trace_consistent or self.accepted is False)

    @property
    def ok(self) -> bool:
        return (self.tube_exits == 0 and self.obstacle_hits == 0 and self.outer_exits == 0
                and self.trace_violations == 0)

    def problems(self, spot_rejects: str = "the run's trace", formula: str = "the formula") -> list[str]:
        """One line per failed guarantee (``spot_rejects``, ``formula``: what Spot judged, against what)."""
        out = []
        if self.tube_exits:
            out.append(f"{self.tube_exits} steps outside their tube (first k = {self.tube_exit_steps[0]})")
        if self.obstacle_hits or self.outer_exits:
            out.append(f"{self.obstacle_hits} obstacle hits, {self.outer_exits} exits of the outer set")
        if not self.trace_consistent:
            out.append(f"trace: {self.trace_problem}")
        if self.accepted is False:
            out.append(f"Spot rejects {spot_rejects} for {formula}")
        return out


def run_trace(states: ArrayLike, regions: Sequence[tuple[str, Polytope]], tol: float = 1e-9) -> tuple[str, ...]:
    """The trace of a state trajectory (Definitions 1-2) as region names.

    States in no region (label pi_0) are dropped and consecutive repeats
    collapsed; a trajectory that stays in one region ends with that region.
    """
    X = np.atleast_2d(np.asarray(states, dtype=float))
    label = np.full(X.shape[0], -1)
    for i, (_, P) in enumerate(regions):
        inside = np.all(X @ P.H.T <= P.b + tol, axis=1)
        label[inside & (label < 0)] = i
    trace: list[str] = []
    for lab in label[label >= 0]:
        name = regions[int(lab)][0]
        if not trace or trace[-1] != name:
            trace.append(name)
    return tuple(trace)


def plan_word(prefix: Sequence[str], cycle: Sequence[str], length: int) -> tuple[str, ...]:
    """The first ``length`` letters of the collapsed word ``prefix (cycle)^omega``.

    Consecutive repeats are collapsed (a final stay ``(R,)`` contributes ``R``
    once), so this is the trace the plan promises.
    """
    out: list[str] = []
    for r in prefix:
        if not out or out[-1] != r:
            out.append(r)
    if len(set(cycle)) == 1:
        if not out or out[-1] != cycle[0]:
            out.append(cycle[0])
        return tuple(out[:length])
    i = 0
    while len(out) < length:
        r = cycle[i % len(cycle)]
        if not out or out[-1] != r:
            out.append(r)
        i += 1
    return tuple(out[:length])


def _tube_sequence(scenario: Scenario, abstraction: Abstraction, prefix: Sequence[str], cycle: Sequence[str],
                   n_steps: int) -> list[list[tuple[FloatArray, FloatArray]]]:
    """``X*_0 .. X*_{n_steps-1}`` by eq. optimal_polytopes, written out plainly from the stored tubes.

    ``X*_0`` is the first pair's ``X_0``; each pair then contributes its
    ``X_1 .. X_L`` (so ``X_L`` is the tube at the junction); a stay ``(R, R)``
    contributes its stay set once (``R``, or the inner set ``center + eps Z``
    of its self-loop). Each entry lists one ``(H, b)`` per start sample.
    """
    Hz = gauge_matrix(scenario.Z)
    word = list(prefix) + list(cycle)
    pairs = [(word[i], word[i + 1]) for i in range(len(prefix))]
    cyc = [(cycle[i], cycle[(i + 1) % len(cycle)]) for i in range(len(cycle))]
    regions = {r.name: r.polytope for r in scenario.regions}

    def tubes(pair: tuple[str, str]) -> list[list[tuple[FloatArray, FloatArray]]]:
        a, b = pair
        if a == b:
            loop = abstraction.self_loops[a]
            if getattr(loop, "center", None) is not None:  # an inner stay set center + eps Z
                S = (Hz, loop.eps + Hz @ loop.center)
                return [[S], [S]]
            R = regions[a]
            return [[(R.H, R.b)], [(R.H, R.b)]]
        t = abstraction.transitions[pair]
        return [[(Hz, s.eps[l] + Hz @ s.centers[l]) for s in t.samples] for l in range(t.L + 1)]

    seq: list[list[tuple[FloatArray, FloatArray]]] = []
    first = True
    j = 0
    while len(seq) < n_steps:
        pair = pairs[j] if j < len(pairs) else cyc[(j - len(pairs)) % len(cyc)]
        tl = tubes(pair)
        if first:
            seq.append(tl[0])
            first = False
        seq.extend(tl[1:])
        j += 1
    return seq[:n_steps]


def _letters_expected(abstraction: Abstraction, prefix: Sequence[str], cycle: Sequence[str], last_k: int) -> int:
    word = list(prefix) + list(cycle)
    pairs = [(word[i], word[i + 1]) for i in range(len(prefix))]
    cyc = [(cycle[i], cycle[(i + 1) % len(cycle)]) for i in range(len(cycle))]
    count, t, j = 1, 0, 0
    while True:
        a, b = pairs[j] if j < len(pairs) else cyc[(j - len(pairs)) % len(cyc)]
        if a == b:
            if j >= len(pairs) and len(cyc) == 1:
                return count  # the final stay adds no letter
            t += 1
            if t > last_k:
                return count
        else:
            t += abstraction.transitions[(a, b)].L
            if t > last_k:
                return count
            count += 1
        j += 1


def _continuation(prefix: Sequence[str], cycle: Sequence[str], trace: Sequence[str]) -> tuple[str, ...]:
    """What the plan still has to visit before its cycle starts again, after a run's ``trace``.

    When the trace is a prefix of the plan's word, the rest of the prefix (or
    of the current pass through the cycle), so that ``trace + continuation +
    cycle^omega`` is the word the run is on; otherwise nothing (the lasso is
    the trace followed by the cycle).
    """
    head = [r for i, r in enumerate(prefix) if i == 0 or prefix[i - 1] != r]  # the collapsed prefix
    word = plan_word(prefix, cycle, len(trace))
    if tuple(trace) != word[:len(trace)]:
        return ()
    n = len(trace)
    if n <= len(head):
        return tuple(head[n:])
    if len(set(cycle)) == 1:
        return ()
    # letters of the cycle already read in the current pass (the collapsed word repeats the cycle exactly,
    # except that its first letter merges into the prefix's last when they are equal)
    start = len(head) - (1 if head and head[-1] == cycle[0] else 0)
    done = (n - start) % len(cycle)
    return tuple(cycle[done:]) if done else ()


def _arrivals(abstraction: Abstraction, prefix: Sequence[str], cycle: Sequence[str],
              n_steps: int) -> dict[int, str]:
    """Steps ``< n_steps`` of the plan's own step index where it is at the end of a pair, with the region reached.

    Step 0 (its first region), every junction (the end of a transition's
    ``L`` steps into the next region) and every step of a stay (the region).
    Written from the transitions' ``L`` alone, without the schedule.
    """
    word = list(prefix) + list(cycle)
    pairs = [(word[i], word[i + 1]) for i in range(len(prefix))]
    cyc = [(cycle[i], cycle[(i + 1) % len(cycle)]) for i in range(len(cycle))]
    out = {0: word[0]}
    t, j = 0, 0
    while t < n_steps:
        a, b = pairs[j] if j < len(pairs) else cyc[(j - len(pairs)) % len(cyc)]
        t += 1 if a == b else abstraction.transitions[(a, b)].L
        out[t] = b
        j += 1
    return {k: r for k, r in out.items() if k < n_steps}


def verify_run(scenario: Scenario, abstraction: Abstraction, plan: Any, formula: str | None,
               states: ArrayLike, *, tol: float = CONTAINMENT_TOL) -> RunCheck:
    """Check a run ``x_0 .. x_{N-1}`` against the plan's tubes, the workspace and the formula.

    Independent of the controller: it re-derives the tube sequence from the
    stored tubes with plain numpy and uses only the scenario's polytopes and
    Spot (through :func:`ncs_ltl.planning.ltl.accepts`).

    Parameters
    ----------
    scenario, abstraction
    plan : planning.Plan or (prefix, cycle)
    formula : str or None
        The LTL formula the plan was made for; ``None`` skips Spot's check.
    states : array_like, shape (N, n)
        The states from ``k = 0`` on (simulated, or the ground truth recorded in a bag).
    tol : float
        Slack of the tube and workspace tests (state units).
    """
    return _check_plan(scenario, abstraction, lasso_of(plan), formula, _states(scenario, states), tol=tol)


def _states(scenario: Scenario, states: ArrayLike) -> FloatArray:
    X = np.asarray(states, dtype=float)
    if X.ndim != 2 or X.shape[1] != scenario.n or X.shape[0] == 0:
        raise ControlError(f"states: expected an array of shape (N, {scenario.n}), got {X.shape}")
    if not np.all(np.isfinite(X)):
        raise ControlError("states: contains NaN or infinite values")
    return X


def _check_plan(scenario: Scenario, abstraction: Abstraction, lasso: tuple[tuple[str, ...], tuple[str, ...]],
                formula: str | None, X: FloatArray, *, tol: float = CONTAINMENT_TOL, offset: int = 0,
                finished: bool = False) -> RunCheck:
    """:func:`verify_run` on states ``X`` from the plan's step 0.

    The plan's step 0 is step ``offset`` of the run; steps are reported in the run's numbering.
    ``finished``: the plan was given up at the last state (a task switch), so Spot judges the plan's word
    (which the trace must have followed) instead of the trace continued by the plan.
    """
    prefix, cycle = lasso
    for r in prefix + cycle:
        if r not in abstraction.states:
            raise ControlError(f"plan: region {r!r} is not a state of the abstraction")
    word_pairs = [(a, b) for a, b in zip(prefix + cycle, (prefix + cycle)[1:]) if a != b]
    word_pairs += [(cycle[-1], cycle[0])] if cycle[-1] != cycle[0] else []
    for p in word_pairs:
        if p not in abstraction.transitions or not abstraction.transitions[p].exists:
            raise ControlError(f"plan: needs the transition {p[0]} -> {p[1]}, which the abstraction does not have")
    N = X.shape[0]

    # Tube containment, step by step (any start sample of Remark 2 will do).
    tubes = _tube_sequence(scenario, abstraction, prefix, cycle, N)
    viol = np.array([min(float(np.max(H @ x - b)) for H, b in cands) for x, cands in zip(X, tubes)])
    tube_exits = tuple(int(k) + offset for k in np.flatnonzero(viol > tol))

    hits = np.zeros(N, dtype=bool)
    for o in scenario.obstacles:
        hits |= np.all(X @ o.polytope.H.T < o.polytope.b - tol, axis=1)  # strictly inside
    outer = np.any(X @ scenario.outer.H.T > scenario.outer.b + tol, axis=1)

    regions = [(r.name, r.polytope) for r in scenario.regions]
    trace = run_trace(X, regions)
    expected = _letters_expected(abstraction, prefix, cycle, N - 1)
    word = plan_word(prefix, cycle, max(len(trace), expected))
    problem = None
    for i, r in enumerate(trace):
        if i >= len(word) or word[i] != r:
            problem = (f"letter {i} of the run's trace is {r}, the plan's word has "
                       f"{word[i] if i < len(word) else 'nothing more'}")
            break
    if problem is None and len(trace) < expected:
        problem = (f"the run's trace has {len(trace)} letters, but the plan had reached "
                   f"{expected} ({' '.join(word[:expected])}) by step {N - 1}")

    accepted = None
    if formula is not None:
        from ..planning.ltl import accepts

        labels = abstraction.labels
        head = list(prefix) if finished else list(trace + _continuation(prefix, cycle, trace))
        accepted = bool(accepts(formula, [labels[r] for r in head], [labels[r] for r in cycle],
                                scenario.propositions))
    return RunCheck(
        steps=N, tube_exit_steps=tube_exits, max_tube_violation=float(viol.max()),
        obstacle_hit_steps=tuple(int(k) + offset for k in np.flatnonzero(hits)),
        outer_exit_steps=tuple(int(k) + offset for k in np.flatnonzero(outer)), trace=trace,
        letters_expected=expected, trace_consistent=problem is None, trace_problem=problem, accepted=accepted,
    )


# ---------------------------------------------------------------- runs with task switches
@dataclass(frozen=True)
class SegmentCheck:
    """One segment of a switched run (one plan, from its switch step to the next), checked on its own.

    Attributes
    ----------
    index : int
    step, end : int
        First and last step checked: a finished segment is checked up to and
        including the next switch step (where its last tube must still hold the
        state), the last one to the end of the run.
    formula : str or None
    prefix, cycle : tuple of str
        The plan followed (it starts in the segment's start region).
    finished : bool
        A later switch ended it.
    check : RunCheck
        Tubes (the plan's, from its own step 0 at ``step``), workspace, trace
        (of the states ``step .. end``) against the plan's word, and Spot: the
        last segment's trace continued by its plan, a finished segment's plan
        word (which its trace must have followed).
    transmissions : int or None
        Communication steps in ``[step, next switch step)`` (the last segment:
        to the end), when the run's communication steps were given.
    switch_problem : str or None
        Segments after the first: why the switch into it was not at a safe point.
    requested : int or None
        The step its request was decided at, when given.
    """

    index: int
    step: int
    end: int
    formula: str | None
    prefix: tuple[str, ...]
    cycle: tuple[str, ...]
    finished: bool
    check: RunCheck
    transmissions: int | None
    switch_problem: str | None = None
    requested: int | None = None

    @property
    def ok(self) -> bool:
        return self.check.ok and self.switch_problem is None


@dataclass(frozen=True)
class SwitchedRunCheck:
    """:func:`verify_switched_run`: every segment's check and the run's totals."""

    segments: tuple[SegmentCheck, ...]
    steps: int

    @property
    def tube_exits(self) -> int:
        return sum(s.check.tube_exits for s in self.segments)

    @property
    def trace_violations(self) -> int:
        return sum(s.check.trace_violations for s in self.segments)

    @property
    def obstacle_hits(self) -> int:
        return len({k for s in self.segments for k in s.check.obstacle_hit_steps})

    @property
    def outer_exits(self) -> int:
        return len({k for s in self.segments for k in s.check.outer_exit_steps})

    @property
    def unsafe_switches(self) -> int:
        return sum(s.switch_problem is not None for s in self.segments)

    @property
    def ok(self) -> bool:
        return all(s.ok for s in self.segments)

    @property
    def problems(self) -> tuple[str, ...]:
        """One line per thing that failed, naming the segment."""
        out = []
        for s in self.segments:
            where = f"segment {s.index} (from k = {s.step}, {s.formula!r})"
            lines = ([s.switch_problem] if s.switch_problem else []) + s.check.problems(
                "the plan's word" if s.finished else "the run's trace")
            out.extend(f"{where}: {line}" for line in lines)
        return tuple(out)


def _segment_fields(seg: Any, i: int) -> tuple[int, str | None, tuple[str, ...], tuple[str, ...], int | None]:
    """``(step, formula, prefix, cycle, requested)`` of a segment given as a mapping or an object."""
    get = seg.get if isinstance(seg, Mapping) else (lambda name, default=None: getattr(seg, name, default))
    step, prefix, cycle = get("step"), get("prefix", ()), get("cycle")
    if isinstance(step, bool) or not isinstance(step, (int, np.integer)) or step < 0 or cycle is None:
        raise ControlError(f"segment {i}: needs a step (a non-negative integer) and a plan (prefix, cycle)")
    formula, requested = get("formula"), get("requested")
    return (int(step), None if formula is None else str(formula), tuple(prefix), tuple(cycle),
            None if requested is None else int(requested))


def verify_switched_run(scenario: Scenario, abstraction: Abstraction, segments: Sequence[Any], states: ArrayLike,
                        comm_steps: ArrayLike | None = None, *, tol: float = CONTAINMENT_TOL) -> SwitchedRunCheck:
    """Check a run whose plan was switched while it ran, segment by segment, from the stored tubes alone.

    Parameters
    ----------
    scenario, abstraction
    segments : sequence
        The plans in the order they took over, each a mapping or an object with
        ``step`` (the switch step; 0 for the first), ``prefix``, ``cycle``
        (starting in the segment's start region), ``formula`` (None skips Spot)
        and optionally ``requested`` (the step its request was decided at):
        ``SimResult.segments``, or the controller's switch announcements.
    states : array_like, shape (N, n)
        The run's states from ``k = 0``.
    comm_steps : array_like of int, optional
        The steps at which the plant sent its state (transmissions per segment,
        and that each switch step is one).

    Each segment's tube sequence starts at its switch step with its plan's
    ``X*_0`` (:func:`_tube_sequence`); a finished segment is checked up to and
    including the next switch step. A switch from plan P to plan P' at step
    ``J`` is safe when ``J`` is, in P's own step index, the end of a pair of P
    that reaches P''s first region ``h`` (:func:`_arrivals`: a junction, or a
    stay in ``h``), ``x_J`` lies in ``R_h``, ``J`` is a communication step and
    ``J`` is not before the request was decided.
    """
    X = _states(scenario, states)
    N = X.shape[0]
    segs = [_segment_fields(sg, i) for i, sg in enumerate(segments)]
    if not segs:
        raise ControlError("segments: none given (a run has at least its first plan)")
    if segs[0][0] != 0:
        raise ControlError(f"segment 0: starts at step {segs[0][0]}, not 0")
    for i in range(1, len(segs)):
        # Equal steps: a plan replaced before it answered (a request decided at its first step, e.g. k = 0).
        if segs[i][0] < segs[i - 1][0] or (segs[i][0] == segs[i - 1][0] and i + 1 < len(segs)
                                           and segs[i + 1][0] == segs[i][0]):
            raise ControlError(f"segment {i}: starts at step {segs[i][0]}, not after segment {i - 1} "
                               f"({segs[i - 1][0]})")
    if segs[-1][0] >= N:
        raise ControlError(f"segment {len(segs) - 1}: starts at step {segs[-1][0]}, after the run's last state")
    comm = None if comm_steps is None else np.sort(np.asarray(comm_steps, dtype=int))
    regions = {r.name: r.polytope for r in scenario.regions}
    out = []
    for i, (step, formula, prefix, cycle, requested) in enumerate(segs):
        finished = i + 1 < len(segs)
        end = segs[i + 1][0] if finished else N - 1
        chk = _check_plan(scenario, abstraction, (prefix, cycle), formula, X[step:end + 1], tol=tol, offset=step,
                          finished=finished)
        tx = None
        if comm is not None:
            stop = end if finished else N  # the switch step's packet is the new plan's
            tx = int(np.count_nonzero((comm >= step) & (comm < stop)))
        problem = None
        if i > 0:
            p_step, _, p_prefix, p_cycle, _ = segs[i - 1]
            h = (prefix + cycle)[0]
            reached = _arrivals(abstraction, p_prefix, p_cycle, step - p_step + 1).get(step - p_step)
            if h not in regions:
                problem = f"its plan starts in {h!r}, not a region of the scenario"
            elif reached != h:
                problem = (f"the switch at k = {step} is not where the previous plan reaches {h} "
                           f"(its step {step - p_step} is " + (f"the end of a pair into {reached})" if reached
                                                               else "inside a transition)"))
            elif not np.all(regions[h].H @ X[step] <= regions[h].b + tol):
                problem = f"x at the switch step k = {step} is not in its start region {h}"
            elif comm is not None and not np.any(comm == step):
                problem = f"the switch step k = {step} is not a communication step"
            elif requested is not None and requested > step:
                problem = f"the switch at k = {step} is before its request was decided (k = {requested})"
        out.append(SegmentCheck(index=i, step=step, end=end, formula=formula, prefix=prefix, cycle=cycle,
                                finished=finished, check=chk, transmissions=tx, switch_problem=problem,
                                requested=requested))
    return SwitchedRunCheck(segments=tuple(out), steps=N)
