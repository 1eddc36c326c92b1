# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Figures of a run that do not depend on how it was produced: what it cost per task, and the lower bound.

Shared by the offline tables, the benchmarks and the report of a recorded bag
(pure functions over arrays: states, trace letters and steps, send steps):

- the lower bound of IMPLEMENTATION-NOTES section 7 (:func:`transmission_lower_bound`);
- per-task figures, section 10: for a plan whose cycle has two or more
  regions, laps counted on the run's trace (:func:`lap_ends`,
  :func:`lap_figures`); for a final stay, the way there and the rate in it
  (:func:`stay_figures`) beside the stay's limit (:func:`stay_limit`);
  :func:`task_figures` does either from a run's states, and
  :func:`summarize_laps` / :func:`summarize_stays` pool runs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import linprog

from ..abstraction.costs import fewest_sends, fit_offsets, region_silence, tube_fit
from ..control.self_triggered import SelfTriggeredController
from ..geometry import Polytope, disturbance_reach_support

FloatArray = NDArray[np.float64]


# ---------------------------------------------------------------- lower bound (notes section 7)
def max_silent_steps(controller: SelfTriggeredController) -> np.ndarray:
    """Per table step ``kk``: the largest ``j <= H`` with the reach set ``W_j`` fitting in a trigger tube at ``kk``.

    ``W_j`` may be centred anywhere, in the tube of some start sample.

    A tube ``c + eps Z`` admits ``W_j`` iff ``eps >= e_j`` (:func:`ncs_ltl.abstraction.costs.fit_offsets`,
    one LP per ``j`` for every tube); a region needs one LP per ``j``. The same rule gives the stored
    per-transition costs (:mod:`ncs_ltl.abstraction.costs`).
    """
    sch = controller.schedule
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


# ---------------------------------------------------------------- per-task figures (notes section 10)
def region_labels(states: ArrayLike, regions: Sequence[tuple[FloatArray, FloatArray]], tol: float = 1e-9) -> np.ndarray:
    """Per state, the index of the (first) region ``{x : H x <= b}`` that holds it, or -1 (label pi_0)."""
    X = np.atleast_2d(np.asarray(states, dtype=float))
    label = np.full(X.shape[0], -1, dtype=int)
    for i, (H, b) in enumerate(regions):
        inside = np.all(X @ np.asarray(H).T <= np.asarray(b) + tol, axis=1)
        label[inside & (label < 0)] = i
    return label


def trace_steps(labels: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """The trace of a labelled run (Definitions 1-2: drop -1, collapse repeats) and the step each letter begins.

    Returns ``(letters, steps)``: ``letters[i]`` is entered at step ``steps[i]``
    (its first step after a different region, or after pi_0 from another one).
    """
    lab = np.asarray(labels, dtype=int)
    ks = np.flatnonzero(lab >= 0)
    seen = lab[ks]
    keep = np.ones(seen.shape[0], dtype=bool)
    keep[1:] = seen[1:] != seen[:-1]
    return seen[keep], ks[keep]


def _after_prefix(letters: Sequence, prefix: Sequence) -> int:
    """Index of the first trace letter after the plan's prefix has been visited in order (greedy)."""
    i = 0
    for j, a in enumerate(letters):
        if i == len(prefix):
            return j
        if a == prefix[i]:
            i += 1
    return len(letters) if i == len(prefix) else len(letters) + 1


def lap_ends(letters: Sequence, steps: ArrayLike, prefix: Sequence, cycle: Sequence) -> np.ndarray:
    """Steps at which the run completes a lap of ``cycle``: each cycle region visited once, in order.

    The trace (``letters`` entered at ``steps``) is read greedily: first the
    prefix, then the cycle over and over; a lap ends at the step its last
    region is entered. ``letters``, ``prefix`` and ``cycle`` use one alphabet
    (region names or indices).
    """
    ks = np.asarray(steps, dtype=int)
    out: list[int] = []
    i = 0
    for j in range(_after_prefix(letters, prefix), len(letters)):
        if letters[j] == cycle[i]:
            i += 1
            if i == len(cycle):
                out.append(int(ks[j]))
                i = 0
    return np.array(out, dtype=int)


@dataclass(frozen=True)
class LapFigures:
    """What one run spent per lap of its plan's cycle (IMPLEMENTATION-NOTES section 10).

    Attributes
    ----------
    lap_ends : tuple of int
        Steps at which laps were completed (the first one ends the unfinished
        first lap, which includes the prefix and the start).
    steps_per_lap, transmissions_per_lap : tuple of int
        Of each whole lap: from the end of one lap (excluded) to the end of
        the next (included).
    lower_bound : int or None
        Fewest sends any horizon-H scheme needs over the same whole laps on
        the same tubes (with the state known at the first lap end), when the
        run's fit table was given.
    """

    lap_ends: tuple[int, ...]
    steps_per_lap: tuple[int, ...]
    transmissions_per_lap: tuple[int, ...]
    lower_bound: int | None = None

    @property
    def laps(self) -> int:
        """Completed whole laps."""
        return len(self.steps_per_lap)


def lap_figures(ends: ArrayLike, comm_steps: ArrayLike, fit: ArrayLike | None = None,
                horizon: int | None = None) -> LapFigures:
    """Per whole lap: its steps and transmissions; with ``fit`` and ``horizon``, the lower bound over the laps.

    ``fit`` gives, per step ``k``, the longest silence that may end at ``k`` (:func:`fit_by_step`).
    """
    e = np.asarray(ends, dtype=int)
    c = np.sort(np.asarray(comm_steps, dtype=int))
    counts = np.searchsorted(c, e, side="right")  # sends in [0, end]
    lb = None
    if fit is not None and e.size >= 2:
        f = np.asarray(fit, dtype=int)
        lb = fewest_sends(f[e[0]:e[-1] + 1], int(horizon)) - 1  # sends in (e0, eN]; the one at e0 is free
    return LapFigures(tuple(int(x) for x in e), tuple(int(x) for x in np.diff(e)),
                      tuple(int(x) for x in np.diff(counts)), lb)


@dataclass(frozen=True)
class StayFigures:
    """What one run spent on the way to its final stay and in it (IMPLEMENTATION-NOTES section 10).

    Attributes
    ----------
    stay_step : int or None
        First step the state is in the stay region after the prefix (None: never, in this run).
    transmissions_before : int or None
        Sends at steps ``k <= stay_step``.
    stay_steps, stay_transmissions : int
        Steps after ``stay_step`` to the end of the run, and the sends among them.
    """

    stay_step: int | None
    transmissions_before: int | None
    stay_steps: int
    stay_transmissions: int

    @property
    def rate_per_100(self) -> float | None:
        """Sends per 100 steps in the stay."""
        return 100.0 * self.stay_transmissions / self.stay_steps if self.stay_steps else None


def stay_figures(letters: Sequence, steps: ArrayLike, prefix: Sequence, region: object, comm_steps: ArrayLike,
                 last_step: int) -> StayFigures:
    """The stay's figures of a run whose trace is ``letters`` entered at ``steps`` (``last_step``: its end)."""
    ks = np.asarray(steps, dtype=int)
    c = np.asarray(comm_steps, dtype=int)
    for j in range(_after_prefix(letters, prefix), len(letters)):
        if letters[j] == region:
            k = int(ks[j])
            return StayFigures(k, int(np.count_nonzero(c <= k)), int(last_step) - k,
                               int(np.count_nonzero((c > k) & (c <= last_step))))
    return StayFigures(None, None, 0, 0)


def stay_limit(A: ArrayLike, B: ArrayLike, W: Polytope, U: Polytope, region: Polytope, max_steps: int = 256) -> int:
    """The longest silence any scheme can keep inside a region (IMPLEMENTATION-NOTES section 10).

    The largest ``l`` such that some ``x`` in ``R`` and inputs ``u_0 .. u_{l-1}`` in ``U``
    keep the open-loop reach sets inside ``R`` at every step ``j <= l``:

        H_R (A^j x + sum_{i<j} A^{j-1-i} B u_i) + h_{W_j}(H_R) <= b_R,   j = 0 .. l,

    a feasibility LP per ``l`` (HiGHS), found by doubling then bisection
    (feasible for ``l`` implies feasible for ``l - 1``). At least 1 when ``R - W``
    is reachable at all (else 0); capped at ``max_steps``. On the example (a
    1 x 1 region, W of half-width 0.15 per step) it is 3: a stay sends at least
    once every 3 steps, 33.3 per 100.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    Hr, br = region.H, region.b
    n, m = B.shape
    S = disturbance_reach_support(A, W, Hr, max_steps)

    def feasible(l: int) -> bool:
        r = Hr.shape[0]
        rows = []
        rhs = []
        Aj = np.eye(n)
        powers = [np.eye(n)]
        for _ in range(l):
            powers.append(A @ powers[-1])
        for j in range(l + 1):
            Aj = powers[j]
            row = np.zeros((r, n + l * m))
            row[:, :n] = Hr @ Aj
            for i in range(j):
                row[:, n + i * m:n + (i + 1) * m] = Hr @ powers[j - 1 - i] @ B
            rows.append(row)
            rhs.append(br - S[j])
        ru = U.H.shape[0]
        for i in range(l):
            row = np.zeros((ru, n + l * m))
            row[:, n + i * m:n + (i + 1) * m] = U.H
            rows.append(row)
            rhs.append(U.b)
        res = linprog(np.zeros(n + l * m), A_ub=np.vstack(rows), b_ub=np.concatenate(rhs),
                      bounds=[(None, None)] * (n + l * m), method="highs")
        return res.status == 0

    if not feasible(1):
        return 0
    lo, hi = 1, 2
    while hi <= max_steps and feasible(hi):
        lo, hi = hi, 2 * hi
    hi = min(hi, max_steps + 1)
    while hi - lo > 1:  # feasible(lo), not feasible(hi) (or hi past the cap)
        mid = (lo + hi) // 2
        if feasible(mid):
            lo = mid
        else:
            hi = mid
    return lo


# ---------------------------------------------------------------- over runs
def _spread(values: Sequence[int]) -> tuple[int, int, int] | None:
    if not len(values):
        return None
    v = np.sort(np.asarray(values))
    return int(v[0]), int(np.median(v)), int(v[-1])


@dataclass(frozen=True)
class TaskSummary:
    """Per-task figures of a set of runs of one plan (several seeds): laps, or a final stay.

    Attributes
    ----------
    kind : str
        ``"laps"`` (a cycle of two or more regions) or ``"stay"``.
    runs : int
    laps : int
        Whole laps over all runs.
    steps_per_lap : float or None
        Steps of the whole laps over their number.
    transmissions_per_lap : tuple of int or None
        ``(min, median, max)`` over every whole lap of every run.
    transmissions_per_lap_mean : float or None
    lower_bound_per_lap : float or None
        The runs' lower bounds over their whole laps, over their number.
    steps_per_transmission : float or None
        Steps of the whole laps over their sends (the periodic scheme: 1).
    stay_step, transmissions_before : tuple of int or None
        ``(min, median, max)`` over the runs that reached the stay.
    stay_reached : int
        Runs that reached the stay.
    stay_rate : float or None
        Sends per 100 steps in the stay, over all runs.
    stay_limit : int or None
        :func:`stay_limit` of the stay region; ``100 / stay_limit`` sends per 100
        steps is the least any scheme can do there.
    """

    kind: str
    runs: int
    laps: int = 0
    steps_per_lap: float | None = None
    transmissions_per_lap: tuple[int, int, int] | None = None
    transmissions_per_lap_mean: float | None = None
    lower_bound_per_lap: float | None = None
    steps_per_transmission: float | None = None
    stay_step: tuple[int, int, int] | None = None
    transmissions_before: tuple[int, int, int] | None = None
    stay_reached: int = 0
    stay_rate: float | None = None
    stay_limit: int | None = None

    @property
    def stay_limit_rate(self) -> float | None:
        """The stay's limit in sends per 100 steps."""
        return 100.0 / self.stay_limit if self.stay_limit else None


def summarize_laps(figs: Sequence[LapFigures]) -> TaskSummary:
    """Pool :class:`LapFigures` of several runs (laps and seeds together)."""
    steps = [s for f in figs for s in f.steps_per_lap]
    tx = [t for f in figs for t in f.transmissions_per_lap]
    laps = len(steps)
    lbs = [f.lower_bound for f in figs if f.laps]
    return TaskSummary(
        kind="laps", runs=len(figs), laps=laps, steps_per_lap=sum(steps) / laps if laps else None,
        transmissions_per_lap=_spread(tx), transmissions_per_lap_mean=sum(tx) / laps if laps else None,
        lower_bound_per_lap=(sum(lbs) / laps if laps and all(b is not None for b in lbs) else None),
        steps_per_transmission=sum(steps) / sum(tx) if laps and sum(tx) else None)


def summarize_stays(figs: Sequence[StayFigures], limit: int | None) -> TaskSummary:
    """Pool :class:`StayFigures` of several runs; ``limit`` is the region's :func:`stay_limit`."""
    reached = [f for f in figs if f.stay_step is not None]
    steps = sum(f.stay_steps for f in reached)
    return TaskSummary(
        kind="stay", runs=len(figs), stay_step=_spread([f.stay_step for f in reached]),
        transmissions_before=_spread([f.transmissions_before for f in reached]), stay_reached=len(reached),
        stay_rate=100.0 * sum(f.stay_transmissions for f in reached) / steps if steps else None, stay_limit=limit)


def task_figures(regions: Sequence[tuple[str, Polytope]], prefix: Sequence[str], cycle: Sequence[str],
                 states: ArrayLike, comm_steps: ArrayLike, fit: ArrayLike | None = None,
                 horizon: int | None = None) -> LapFigures | StayFigures:
    """The per-task figures of one run: :class:`LapFigures` or :class:`StayFigures`.

    :class:`LapFigures` for a cycle of two or more regions, else :class:`StayFigures` (the run's trace from
    its states; ``regions`` as ``(name, polytope)``).
    """
    names = [r for r, _ in regions]
    letters, steps = trace_steps(region_labels(states, [(P.H, P.b) for _, P in regions]))
    word = [names[int(i)] for i in letters]
    last = np.atleast_2d(np.asarray(states)).shape[0] - 1
    if len(set(cycle)) > 1:
        return lap_figures(lap_ends(word, steps, list(prefix), list(cycle)), comm_steps, fit, horizon)
    return stay_figures(word, steps, list(prefix), cycle[0], comm_steps, last)


def stay_limit_of(scenario, cycle: Sequence[str]) -> int | None:
    """:func:`stay_limit` of a plan's final stay region (None when the cycle has two or more regions)."""
    if len(set(cycle)) > 1:
        return None
    return stay_limit(scenario.model.A, scenario.model.B, scenario.W, scenario.U, scenario.region(cycle[0]).polytope)


def summarize(figs: Sequence[LapFigures | StayFigures], limit: int | None = None) -> TaskSummary:
    """:func:`summarize_laps` or :func:`summarize_stays` (with the stay's ``limit``), by the figures' kind."""
    if figs and all(isinstance(f, LapFigures) for f in figs):
        return summarize_laps(figs)
    return summarize_stays(figs, limit)  # type: ignore[arg-type]
