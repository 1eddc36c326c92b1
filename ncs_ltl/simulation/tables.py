# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The transmission tables: every formula under every disturbance model and seed, each run checked.

Two kinds of figures, in this order (issue 8): what a task costs (per lap of
the plan's cycle, or the way to a final stay and the rate in it;
:mod:`.metrics`), then the paper's count over the window ``k in [0, 800]``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Sequence

import numpy as np

from ..abstraction.system import Abstraction
from ..config import Scenario
from ..control.self_triggered import SelfTriggeredController
from .checks import verify_run
from .loop import SimResult, simulate
from .metrics import TaskSummary, fewest_sends, fit_by_step, stay_limit_of, summarize, task_figures

#: The paper's window: transmissions are counted over ``k in [0, PAPER_WINDOW]``.
PAPER_WINDOW = 800

#: Paper, Section VI: transmissions over k in [0, 800] (H = 10).
PAPER_TRANSMISSIONS = {"phi1": 121, "phi2": 141, "phi3": 190}
PAPER_PHI1_FIRST_40 = 8
PAPER_PERIODIC = 801

#: The paper's three formulas (Section VI).
PAPER_FORMULAS = {
    "phi1": "G(F p1 & F p2 & F p3 & F p4)",
    "phi2": "G(F p2 & F p3)",
    "phi3": "F p3 & F G p4",
}


@dataclass(frozen=True)
class TableRow:
    """One line of the transmission table: a formula under one disturbance model over several seeds.

    Attributes
    ----------
    name, formula, plan : str
        ``"phi1"``, the LTL formula, the plan's word.
    disturbance : str
    seeds : tuple of int
    task : TaskSummary
        The per-task figures over the seeds (laps of the cycle, or the final
        stay): what the runs cost per completed task.
    transmissions : tuple of int
        Transmission instants over ``k in [0, window]``, one per seed.
    first : tuple of int
        The same over ``k in [0, first_steps]``.
    periodic : int
        Transmissions of the periodic baseline over the window (``window + 1``), run once per row.
    lower_bound : int
        :func:`transmission_lower_bound` over ``[0, window]``.
    lower_bound_first : int
        The same over ``[0, first_steps]``.
    l_star : tuple of int
        ``(min, median, max)`` of ``l*`` over every packet of every seed.
    outside_packets, tube_exits, obstacle_hits, outer_exits, trace_violations : int
        Summed over the seeds and the periodic run (all must be 0).
    paper, paper_first : int or None
        The paper's counts, when it has them.
    steps, first_steps, horizon : int
        ``steps``: the length of each run (``k in [0, steps]``).
    loop_time_s : float
        Median closed-loop wall time of one run.
    strategy : str
        The packet strategy of the self-triggered runs (the periodic run is the same either way).
    window : int
        The window of ``transmissions``: ``min(steps, 800)`` unless asked otherwise.
    cost : str
        What the plan minimised (:func:`ncs_ltl.planning.plan`).
    periodic_task : TaskSummary or None
        The per-task figures of the periodic run (steps per transmission 1).
    """

    name: str
    formula: str
    plan: str
    disturbance: str
    seeds: tuple[int, ...]
    transmissions: tuple[int, ...]
    first: tuple[int, ...]
    periodic: int
    lower_bound: int
    lower_bound_first: int
    l_star: tuple[int, int, int]
    outside_packets: int
    tube_exits: int
    obstacle_hits: int
    outer_exits: int
    trace_violations: int
    paper: int | None
    paper_first: int | None
    steps: int
    first_steps: int
    horizon: int
    loop_time_s: float
    strategy: str = "interpolation"
    task: TaskSummary | None = None
    window: int = PAPER_WINDOW
    cost: str = "hops"
    periodic_task: TaskSummary | None = None

    @property
    def guarantees_hold(self) -> bool:
        return (self.outside_packets == 0 and self.tube_exits == 0 and self.obstacle_hits == 0
                and self.outer_exits == 0 and self.trace_violations == 0)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready mapping (the per-task figures nested, with the stay's limit per 100 steps)."""
        d = asdict(self)
        for key in ("task", "periodic_task"):
            t = getattr(self, key)
            if t is not None:
                d[key]["stay_limit_rate"] = t.stay_limit_rate
        d["guarantees_hold"] = self.guarantees_hold
        return d


def resolve_formula(spec: str) -> tuple[str, str]:
    """``("phi1", formula)`` for a paper formula name, ``(spec, spec)`` for a formula."""
    key = spec.strip()
    if key in PAPER_FORMULAS:
        return key, PAPER_FORMULAS[key]
    for name, f in PAPER_FORMULAS.items():
        if key.replace(" ", "") == f.replace(" ", ""):
            return name, f
    return key, key


def transmission_table(scenario: Scenario, abstraction: Abstraction, specs: Sequence[str],
                       disturbances: Sequence[str] = ("uniform", "adversarial"), seeds: Sequence[int] = (0, 1, 2),
                       steps: int = 800, horizon: int | None = None, first_steps: int = 40,
                       runs: dict[tuple[str, str, int], SimResult] | None = None,
                       strategy: str = "interpolation", cost: Any = None, window: int | None = None,
                       plans: dict[str, Any] | None = None) -> list[TableRow]:
    """Run every formula under every disturbance model and seed, check each run, and tabulate.

    Each formula is planned once (:func:`ncs_ltl.planning.plan` with ``cost``;
    ``plans`` may give the plan per name instead) and its controller built
    once. Every run, and one periodic run per row, is checked by
    :func:`verify_run`. ``runs``, when given, receives each self-triggered run
    under ``(name, disturbance, seed)``. ``strategy`` chooses the
    self-triggered controller's packets (the paper's ``"interpolation"`` or
    ``"optimized"``); the lower bound and the periodic run do not depend on it.
    The per-task figures use the whole runs (``k in [0, steps]``); the paper's
    counts the window ``k in [0, window]`` (``min(steps, 800)`` by default).
    """
    from ..planning import plan as make_plan

    rows: list[TableRow] = []
    H = scenario.horizon if horizon is None else horizon
    win = min(steps, PAPER_WINDOW) if window is None else min(int(window), steps)
    regions = [(r.name, r.polytope) for r in scenario.regions]
    for spec in specs:
        name, formula = resolve_formula(spec)
        pl = plans[name] if plans is not None and name in plans else make_plan(abstraction, formula, cost)
        ctrl = SelfTriggeredController.from_plan(abstraction, pl, H, scenario=scenario, strategy=strategy)
        fit = fit_by_step(ctrl, steps)
        lb = fewest_sends(fit[:win + 1], H)
        lb_first = fewest_sends(fit[:min(first_steps, steps) + 1], H)
        periodic_ctrl = SelfTriggeredController.from_plan(abstraction, pl, 1, scenario=scenario)
        limit = stay_limit_of(scenario, pl.cycle)
        for dist in disturbances:
            tx, first, lstars, times, figs = [], [], [], [], []
            outside = exits = hits = outer = bad = 0
            for seed in seeds:
                r = simulate(scenario, abstraction, pl, steps, dist, seed, H, controller=ctrl)
                chk = verify_run(scenario, abstraction, pl, formula, r.states)
                if runs is not None:
                    runs[(name, dist, int(seed))] = r
                tx.append(r.transmissions_until(win))
                first.append(r.transmissions_until(first_steps))
                figs.append(task_figures(regions, pl.prefix, pl.cycle, r.states, r.comm_steps, fit, H))
                lstars.append(r.l_star)
                times.append(r.loop_time_s)
                outside += r.outside_packets
                exits, hits, outer = exits + chk.tube_exits, hits + chk.obstacle_hits, outer + chk.outer_exits
                bad += chk.trace_violations
            base = simulate(scenario, abstraction, pl, steps, dist, seeds[0] if seeds else 0, 1, periodic=True,
                            controller=periodic_ctrl)
            chk = verify_run(scenario, abstraction, pl, formula, base.states)
            base_fig = task_figures(regions, pl.prefix, pl.cycle, base.states, base.comm_steps)
            outside += base.outside_packets
            exits, hits, outer = exits + chk.tube_exits, hits + chk.obstacle_hits, outer + chk.outer_exits
            bad += chk.trace_violations
            allst = np.concatenate(lstars) if lstars else np.array([1])
            task, periodic_task = summarize(figs, limit), summarize([base_fig], limit)
            rows.append(TableRow(
                name=name, formula=formula, plan=pl.word(), disturbance=dist, seeds=tuple(int(s) for s in seeds),
                transmissions=tuple(tx), first=tuple(first), periodic=base.transmissions_until(win), lower_bound=lb,
                lower_bound_first=lb_first,
                l_star=(int(allst.min()), int(np.median(allst)), int(allst.max())), outside_packets=outside,
                tube_exits=exits, obstacle_hits=hits, outer_exits=outer, trace_violations=bad,
                paper=PAPER_TRANSMISSIONS.get(name) if win == PAPER_WINDOW and H == 10 else None,
                paper_first=PAPER_PHI1_FIRST_40 if name == "phi1" and first_steps == 40 and H == 10 else None,
                steps=steps, first_steps=first_steps, horizon=H,
                loop_time_s=float(np.median(times)) if times else 0.0, strategy=strategy,
                task=task, window=win, cost=pl.cost, periodic_task=periodic_task,
            ))
    return rows


def _spread(values: Sequence[int]) -> str:
    if not values:
        return "-"
    v = sorted(values)
    if v[0] == v[-1]:
        return str(v[0])
    return f"{v[0]}/{int(np.median(v))}/{v[-1]}"


def aligned(head: Sequence[str], body: Sequence[Sequence[str]], left: int = 3) -> str:
    """Rows of cells as aligned text: the first ``left`` columns flush left, the others flush right."""
    widths = [max(len(h), *(len(b[i]) for b in body)) if body else len(h) for i, h in enumerate(head)]
    line = lambda cells: "  ".join(c.ljust(w) if i < left else c.rjust(w)  # noqa: E731
                                   for i, (c, w) in enumerate(zip(cells, widths))).rstrip()
    return "\n".join([line(head), line(["-" * w for w in widths])] + [line(b) for b in body])


def _num(x: float | None, spec: str = ".1f") -> str:
    return "-" if x is None else format(x, spec)


def _triple(t: tuple[int, int, int] | None) -> str:
    if t is None:
        return "-"
    return str(t[0]) if t[0] == t[2] else "/".join(map(str, t))


def format_task_table(rows: Sequence[TableRow]) -> str:
    """The per-task figures: one table for plans with laps, one for plans ending in a stay.

    Laps (IMPLEMENTATION-NOTES section 10): completed whole laps over all seeds, steps per lap,
    transmissions per lap (min/median/max over laps and seeds, and the mean), the lower bound per
    lap on the same tubes, and steps per transmission over the whole laps (periodic: 1). Stays:
    the step the stay begins and the sends until then (min/median/max over seeds), the sends per
    100 steps in the stay, and the stay's limit (the least any scheme can send there).
    """
    out = []
    lap_rows = [r for r in rows if r.task is not None and r.task.kind == "laps"]
    stay_rows = [r for r in rows if r.task is not None and r.task.kind == "stay"]
    if lap_rows:
        head = ["formula", "plan", "disturbance", "cost", "seeds", "laps", "steps/lap", "tx/lap min/med/max",
                "tx/lap", "bound/lap", "steps/tx"]
        body = [[r.name, r.plan, r.disturbance, r.cost, str(len(r.seeds)), str(r.task.laps),
                 _num(r.task.steps_per_lap, ".0f"), _triple(r.task.transmissions_per_lap),
                 _num(r.task.transmissions_per_lap_mean), _num(r.task.lower_bound_per_lap),
                 _num(r.task.steps_per_transmission, ".2f")] for r in lap_rows]
        out.append(aligned(head, body, left=4))
    if stay_rows:
        head = ["formula", "plan", "disturbance", "cost", "seeds", "reached", "stay from k", "tx before",
                "tx/100 in stay", "limit/100", "limit (steps)"]
        body = [[r.name, r.plan, r.disturbance, r.cost, str(len(r.seeds)), str(r.task.stay_reached),
                 _triple(r.task.stay_step), _triple(r.task.transmissions_before), _num(r.task.stay_rate),
                 _num(r.task.stay_limit_rate), str(r.task.stay_limit)] for r in stay_rows]
        out.append(aligned(head, body, left=4))
    return "\n\n".join(out) if out else "(no per-task figures)"


def describe_task(task: TaskSummary | None, stay_region: str = "") -> str:
    """One line of per-task figures (for reports): laps of the cycle, or the way to the stay and the rate in it."""
    if task is None:
        return "-"
    if task.kind == "laps":
        if not task.laps:
            return "no whole lap of the cycle completed in this run (the first, unfinished one is not counted)"
        return (f"{task.laps} whole lap{'s' if task.laps != 1 else ''}, {task.steps_per_lap:.0f} steps/lap, "
                f"{task.transmissions_per_lap_mean:.1f} transmissions/lap (min/median/max "
                f"{_triple(task.transmissions_per_lap)}), lower bound {_num(task.lower_bound_per_lap)}/lap, "
                f"{_num(task.steps_per_transmission, '.2f')} steps per transmission (periodic: 1)")
    where = f" in {stay_region}" if stay_region else ""
    limit = (f" (limit {task.stay_limit_rate:.1f}: no scheme stays silent more than {task.stay_limit} steps"
             f"{where})") if task.stay_limit else ""
    if not task.stay_reached:
        return f"the final stay{where} was not reached in this run"
    return (f"final stay{where} from k = {_triple(task.stay_step)} after {_triple(task.transmissions_before)} "
            f"transmissions; {_num(task.stay_rate)} transmissions per 100 steps in the stay{limit}")


def format_window_table(rows: Sequence[TableRow]) -> str:
    """The paper's table: transmissions over the window ``k in [0, window]``.

    Counts over seeds are given as ``min/median/max``.
    """
    if not rows:
        return "(no runs)"
    r0 = rows[0]
    head = ["formula", "plan", "disturbance", "seeds", f"tx[0,{r0.window}]", "paper", "periodic", "bound",
            f"tx[0,{r0.first_steps}]", "paper", "bound", "l* min/med/max", "outside", "tube exits", "obstacle hits",
            "outer exits", "trace viol.", "loop ms"]
    body = []
    for r in rows:
        body.append([
            r.name, r.plan, r.disturbance, str(len(r.seeds)), _spread(r.transmissions),
            "-" if r.paper is None else str(r.paper), str(r.periodic), str(r.lower_bound), _spread(r.first),
            "-" if r.paper_first is None else str(r.paper_first), str(r.lower_bound_first),
            "/".join(map(str, r.l_star)), str(r.outside_packets), str(r.tube_exits), str(r.obstacle_hits),
            str(r.outer_exits), str(r.trace_violations), f"{r.loop_time_s * 1e3:.1f}",
        ])
    return aligned(head, body)


def format_table(rows: Sequence[TableRow]) -> str:
    """Both tables as text: the per-task figures first, then the paper's window counts."""
    if not rows:
        return "(no runs)"
    r0 = rows[0]
    return (f"per task (whole runs, k in [0, {r0.steps}]):\n{format_task_table(rows)}\n\n"
            f"the paper's window k in [0, {r0.window}], guarantees over every run:\n{format_window_table(rows)}")
