# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Figures and tables of a run with task switches (:mod:`ncs_ltl.control.switching`).

Pure functions over plain data (the run's states and send steps, the switch
records, the segments checked by :func:`~ncs_ltl.simulation.checks.verify_switched_run`),
so the offline ``ncs-ltl simulate --switch`` and the report of a recorded bag
print the same tables; and the switch history of a networked run read back
from its controllers' announcements (:func:`recorded_switches`,
:func:`segments_of`), for the report and for a restarted controller.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike

from ..control.switching import Segment, SwitchRecord, request_status
from ..errors import ControlError
from .checks import SwitchedRunCheck
from .metrics import LapFigures, stay_limit_of, task_figures
from .tables import aligned


#: Controller announcements that carry one switch record (``values["record"]``).
RECORD_EVENTS = ("switch_request", "switch")


def recorded_switches(infos: Sequence[tuple[str, str, Any]],
                      controllers: Sequence[str]) -> tuple[list[SwitchRecord], list[str]]:
    """The switch history of a networked run, from its own controllers' announcements.

    Parameters
    ----------
    infos : sequence of (node, event, values)
        The run's announcements (those bound to its run id; ``RecordedRun.infos``).
    controllers : sequence of str
        The controller instances the run's plant paired with: announcements of
        any other controller (an impostor, a standby never paired, another run's)
        are never taken as this run's switches.

    Every record is taken from each place it was announced: ``switch_request``
    (when it was decided), ``switch`` (when its plan took over, with
    ``took_over``), and the ``switches`` list of the controller's ``ready``,
    ``resume`` and ``done`` (a restarted controller's holds the records it
    restored). Copies of one record must agree (``took_over`` may be missing
    from the earlier ones).

    Returns
    -------
    records : list of SwitchRecord
        In the order of their number.
    problems : list of str
        One line each: a malformed record, copies that disagree, a number missing.
    """
    own = set(controllers)
    by_number: dict[int, SwitchRecord] = {}
    problems: list[str] = []

    def take(raw: Any, where: str) -> None:
        try:
            rec = SwitchRecord.from_dict(raw)
        except ControlError as exc:
            problems.append(f"{where}: {exc}")
            return
        seen = by_number.get(rec.request)
        if seen is None:
            by_number[rec.request] = rec
            return
        a, b = _identity(seen), _identity(rec)
        if a != b:
            problems.append(f"{where}: record {rec.request} differs from an earlier copy")
        elif seen.took_over is None and rec.took_over is not None:
            by_number[rec.request] = rec
        elif rec.took_over is not None and rec.took_over != seen.took_over:
            problems.append(f"{where}: record {rec.request} took over at k = {rec.took_over}, an earlier copy says "
                            f"{seen.took_over}")

    for node, event, values in infos:
        if node != "controller" or not isinstance(values, dict) or values.get("instance") not in own:
            continue
        where = f"controller {values.get('instance')} {event}"
        if event in RECORD_EVENTS and "record" in values:
            take(values["record"], where)
        listed = values.get("switches")
        if isinstance(listed, list):
            for raw in listed:
                take(raw, where)
        elif listed is not None:
            problems.append(f"{where}: switches is not a list")
    records = [by_number[i] for i in sorted(by_number)]
    missing = sorted(set(range(len(records) and records[-1].request + 1)) - set(by_number))
    if missing:
        problems.append(f"switch record {missing[0]} is missing (records 0..{records[-1].request} were numbered)")
    return records, problems


def _identity(rec: SwitchRecord) -> tuple:
    return (rec.formula, rec.step, rec.accepted, rec.reason, rec.start, rec.prefix, rec.cycle, rec.cost)


def segments_of(formula: str | None, prefix: Sequence[str], cycle: Sequence[str],
                records: Sequence[SwitchRecord]) -> list[Segment]:
    """The plans a run followed: its first plan from step 0, then the plan of every record that took over.

    The same segments a :class:`~ncs_ltl.control.switching.SwitchingController`
    reports, rebuilt from the records alone (what
    :func:`~ncs_ltl.simulation.checks.verify_switched_run` checks).
    """
    prefix, cycle = tuple(prefix), tuple(cycle)
    out = [Segment(0, 0, formula, prefix, cycle, (prefix + cycle)[0] if cycle else "")]
    for rec in sorted((r for r in records if r.took_over is not None), key=lambda r: (r.took_over, r.request)):
        out.append(Segment(len(out), int(rec.took_over), rec.formula, rec.prefix, rec.cycle, rec.start or "",
                           rec.request, rec.step))
    return out


@dataclass(frozen=True)
class SegmentRow:
    """One segment of a switched run, as tabulated.

    Attributes
    ----------
    index, step : int
        The segment and its first step; it runs until ``stop`` (excluded).
    stop : int
        The next switch step, or the run's last step + 1.
    formula, plan, start : str
    requested : int or None
        The step its request was decided at (None for the first plan).
    transmissions : int
        Sends in ``[step, stop)``.
    task : str
        Per-task figures of the segment (laps of its cycle, or its final stay).
    tube_exits, trace_violations : int
    switch_ok : bool
        The switch into it was at a safe point (always true for the first).
    problems : tuple of str
    """

    index: int
    step: int
    stop: int
    formula: str
    plan: str
    start: str
    requested: int | None
    transmissions: int
    task: str
    tube_exits: int
    trace_violations: int
    switch_ok: bool
    problems: tuple[str, ...]

    @property
    def steps(self) -> int:
        return self.stop - self.step

    @property
    def to_switch(self) -> int | None:
        """Steps from the decision of its request to the switch."""
        return None if self.requested is None else self.step - self.requested


def _task_text(scenario: Any, prefix: Sequence[str], cycle: Sequence[str], X: np.ndarray, comm: np.ndarray,
               step: int) -> str:
    regions = [(r.name, r.polytope) for r in scenario.regions]
    fig = task_figures(regions, prefix, cycle, X, comm)
    if isinstance(fig, LapFigures):
        if not fig.laps:
            return f"{fig.laps} whole laps"
        return (f"{fig.laps} whole lap{'s' if fig.laps != 1 else ''}, {np.mean(fig.steps_per_lap):.0f} steps/lap, "
                f"{np.mean(fig.transmissions_per_lap):.1f} tx/lap")
    if fig.stay_step is None:
        return f"stay in {cycle[0]} not reached"
    limit = stay_limit_of(scenario, cycle)
    rate = "-" if fig.rate_per_100 is None else f"{fig.rate_per_100:.1f}"
    return (f"stay in {cycle[0]} from k = {fig.stay_step + step}, {rate} tx/100"
            + (f" (limit {100 / limit:.1f})" if limit else ""))


def segment_rows(scenario: Any, check: SwitchedRunCheck, states: ArrayLike, comm_steps: ArrayLike) -> list[SegmentRow]:
    """The rows of :func:`format_segment_table` for a checked switched run."""
    X = np.asarray(states, dtype=float)
    comm = np.sort(np.asarray(comm_steps, dtype=int))
    rows = []
    for i, s in enumerate(check.segments):
        stop = check.segments[i + 1].step if i + 1 < len(check.segments) else X.shape[0]
        local = comm[(comm >= s.step) & (comm < stop)] - s.step
        word = (" ".join(s.prefix) + " " if s.prefix else "") + "(" + " ".join(s.cycle) + ")^w"
        rows.append(SegmentRow(
            index=s.index, step=s.step, stop=stop, formula=s.formula or "-", plan=word, start=(s.prefix + s.cycle)[0],
            requested=s.requested, transmissions=int(local.shape[0]),
            task=_task_text(scenario, s.prefix, s.cycle, X[s.step:s.end + 1], local, s.step),
            tube_exits=s.check.tube_exits, trace_violations=s.check.trace_violations,
            switch_ok=s.switch_problem is None,
            problems=tuple(([s.switch_problem] if s.switch_problem else [])
                           + s.check.problems("the plan's word" if s.finished else "the run's trace"))))
    return rows


def format_segment_table(rows: Sequence[SegmentRow]) -> str:
    """One line per segment: its plan, its per-task figures, when it ran, what it sent and its checks."""
    head = ["seg", "formula", "plan", "per task", "k from", "to", "decided", "to switch", "safe switch", "tx",
            "tx/100", "tube exits", "trace viol."]
    body = [[str(r.index), r.formula, r.plan, r.task, str(r.step), str(r.stop - 1),
             "-" if r.requested is None else str(r.requested), "-" if r.to_switch is None else str(r.to_switch),
             "-" if r.index == 0 else ("yes" if r.switch_ok else "NO"), str(r.transmissions),
             f"{100.0 * r.transmissions / r.steps:.1f}" if r.steps else "-", str(r.tube_exits),
             str(r.trace_violations)] for r in rows]
    out = aligned(head, body, left=4)
    problems = [f"segment {r.index}: {p}" for r in rows for p in r.problems]
    return out + ("\n" + "\n".join(problems) if problems else "")


def format_request_table(records: Sequence[SwitchRecord], asked: Sequence[int] | None = None) -> str:
    """One line per request (when it was asked and decided, the verdict, the new plan), then the refusals' reasons."""
    if not records:
        return "(no requests)"
    status = request_status(records)
    head = ["req", "formula", "verdict", "from", "plan", "asked k", "decided k", "switch k", "decide ms"]
    body = [[str(rec.request), rec.formula, st, rec.start or "-", rec.word() or "-",
             str(asked[i]) if asked is not None and i < len(asked) else "-", str(rec.step),
             "-" if rec.took_over is None else str(rec.took_over), f"{rec.decide_s * 1e3:.1f}"]
            for i, (rec, st) in enumerate(zip(records, status))]
    reasons = [f"request {rec.request} refused: {rec.reason}" for rec in records if not rec.accepted]
    return aligned(head, body, left=5) + ("\n" + "\n".join(reasons) if reasons else "")
