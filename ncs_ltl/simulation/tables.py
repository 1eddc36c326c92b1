"""The paper's transmission table: every formula under every disturbance model and seed, each run checked."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..abstraction.system import Abstraction
from ..config import Scenario
from ..control.self_triggered import SelfTriggeredController
from .checks import verify_run
from .loop import SimResult, simulate
from .metrics import transmission_lower_bound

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
    transmissions : tuple of int
        Transmission instants over ``k in [0, steps]``, one per seed.
    first : tuple of int
        The same over ``k in [0, first_steps]``.
    periodic : int
        Transmissions of the periodic baseline (``steps + 1``), run once per row.
    lower_bound : int
        :func:`transmission_lower_bound` over ``[0, steps]``.
    lower_bound_first : int
        The same over ``[0, first_steps]``.
    l_star : tuple of int
        ``(min, median, max)`` of ``l*`` over every packet of every seed.
    outside_packets, tube_exits, obstacle_hits, outer_exits, trace_violations : int
        Summed over the seeds and the periodic run (all must be 0).
    paper, paper_first : int or None
        The paper's counts, when it has them.
    steps, first_steps, horizon : int
    loop_time_s : float
        Median closed-loop wall time of one run.
    strategy : str
        The packet strategy of the self-triggered runs (the periodic run is the same either way).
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

    @property
    def guarantees_hold(self) -> bool:
        return (self.outside_packets == 0 and self.tube_exits == 0 and self.obstacle_hits == 0
                and self.outer_exits == 0 and self.trace_violations == 0)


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
                       strategy: str = "interpolation") -> list[TableRow]:
    """Run every formula under every disturbance model and seed, check each run, and tabulate.

    Each formula is planned once (:func:`ncs_ltl.planning.plan`) and its
    controller built once. Every run, and one periodic run per row, is checked
    by :func:`verify_run`. ``runs``, when given, receives each self-triggered
    run under ``(name, disturbance, seed)``. ``strategy`` chooses the
    self-triggered controller's packets (the paper's ``"interpolation"`` or
    ``"optimized"``); the lower bound and the periodic run do not depend on it.
    """
    from ..planning import plan as make_plan

    rows: list[TableRow] = []
    H = scenario.horizon if horizon is None else horizon
    for spec in specs:
        name, formula = resolve_formula(spec)
        pl = make_plan(abstraction, formula)
        ctrl = SelfTriggeredController.from_plan(abstraction, pl, H, scenario=scenario, strategy=strategy)
        lb = transmission_lower_bound(ctrl, steps)
        lb_first = transmission_lower_bound(ctrl, min(first_steps, steps))
        periodic_ctrl = SelfTriggeredController.from_plan(abstraction, pl, 1, scenario=scenario)
        for dist in disturbances:
            tx, first, lstars, times = [], [], [], []
            outside = exits = hits = outer = bad = 0
            for seed in seeds:
                r = simulate(scenario, abstraction, pl, steps, dist, seed, H, controller=ctrl)
                chk = verify_run(scenario, abstraction, pl, formula, r.states)
                if runs is not None:
                    runs[(name, dist, int(seed))] = r
                tx.append(r.transmissions)
                first.append(r.transmissions_until(first_steps))
                lstars.append(r.l_star)
                times.append(r.loop_time_s)
                outside += r.outside_packets
                exits, hits, outer = exits + chk.tube_exits, hits + chk.obstacle_hits, outer + chk.outer_exits
                bad += chk.trace_violations
            base = simulate(scenario, abstraction, pl, steps, dist, seeds[0] if seeds else 0, 1, periodic=True,
                            controller=periodic_ctrl)
            chk = verify_run(scenario, abstraction, pl, formula, base.states)
            outside += base.outside_packets
            exits, hits, outer = exits + chk.tube_exits, hits + chk.obstacle_hits, outer + chk.outer_exits
            bad += chk.trace_violations
            allst = np.concatenate(lstars) if lstars else np.array([1])
            rows.append(TableRow(
                name=name, formula=formula, plan=pl.word(), disturbance=dist, seeds=tuple(int(s) for s in seeds),
                transmissions=tuple(tx), first=tuple(first), periodic=base.transmissions, lower_bound=lb,
                lower_bound_first=lb_first,
                l_star=(int(allst.min()), int(np.median(allst)), int(allst.max())), outside_packets=outside,
                tube_exits=exits, obstacle_hits=hits, outer_exits=outer, trace_violations=bad,
                paper=PAPER_TRANSMISSIONS.get(name) if steps == 800 and H == 10 else None,
                paper_first=PAPER_PHI1_FIRST_40 if name == "phi1" and first_steps == 40 and H == 10 else None,
                steps=steps, first_steps=first_steps, horizon=H,
                loop_time_s=float(np.median(times)) if times else 0.0, strategy=strategy,
            ))
    return rows


def _spread(values: Sequence[int]) -> str:
    if not values:
        return "-"
    v = sorted(values)
    if v[0] == v[-1]:
        return str(v[0])
    return f"{v[0]}/{int(np.median(v))}/{v[-1]}"


def format_table(rows: Sequence[TableRow]) -> str:
    """The table as aligned text (counts over seeds as ``min/median/max``)."""
    if not rows:
        return "(no runs)"
    r0 = rows[0]
    head = ["formula", "plan", "disturbance", "seeds", f"tx[0,{r0.steps}]", "paper", "periodic", "bound",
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
    widths = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(head)]
    line = lambda cells: "  ".join(c.ljust(w) if i < 3 else c.rjust(w)  # noqa: E731
                                   for i, (c, w) in enumerate(zip(cells, widths)))
    out = [line(head), line(["-" * w for w in widths])] + [line(b) for b in body]
    return "\n".join(out)
