# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""``ncs-ltl sweep <scenario> --spec phi1 --speeds 0.75,1.5,2,3,5``: the front of energy against time per task.

For each nominal speed the scenario's ``abstraction.nominal_speed`` is
overridden (0 = automatic) and the abstraction rebuilt (``build_abstraction``,
as ``ncs-ltl abstract`` would); the formula is planned (``--cost``) and run
with both packet strategies (the paper's interpolation and the optimised
packets) over the seeds, every run checked independently. The front: for a
plan with laps, transmissions per lap against steps per lap; for a final stay,
transmissions until the stay begins against the steps until then (and the
rate in the stay). A point is on the front when no other point of the same
strategy is at least as good in both and better in one. ``--plot`` draws it.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Sequence

from ..errors import NcsLtlError, ScenarioError
from .plan import add_cost_argument

STRATEGIES = ("interpolation", "optimized")


@dataclass(frozen=True)
class FrontPoint:
    """One (speed, strategy) of a sweep: its per-task figures, or why there are none.

    ``x`` is steps per lap (or until the stay), ``y`` transmissions per lap
    (or until the stay), both over the seeds (means; medians for a stay).
    """

    speed: float
    strategy: str
    plan: str | None
    kind: str | None
    x: float | None
    y: float | None
    y_spread: tuple[int, int, int] | None
    lower_bound: float | None
    steps_per_transmission: float | None
    stay_rate: float | None
    stay_limit_rate: float | None
    laps: int
    guarantees_hold: bool | None
    error: str | None = None
    on_front: bool = False


def parse_speeds(text: str) -> list[float]:
    """``"0.75,1.5,2"`` -> ``[0.75, 1.5, 2.0]``: finite, non-negative (0 = automatic), at least one; else one line."""
    items = [t.strip() for t in str(text).split(",")]
    if not text or not text.strip() or any(not t for t in items):
        raise ScenarioError(f"--speeds: expected a comma-separated list of speeds, got {text!r}")
    out = []
    for t in items:
        try:
            v = float(t)
        except ValueError:
            raise ScenarioError(f"--speeds: {t!r} is not a number") from None
        if not math.isfinite(v):
            raise ScenarioError(f"--speeds: {t!r} is not finite")
        if v < 0:
            raise ScenarioError(f"--speeds: {t!r} is negative (0 = automatic; speeds are in state units per second)")
        out.append(v)
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", help="scenario YAML, e.g. config/paper_example.yaml")
    parser.add_argument("--spec", required=True, help="LTL formula, or phi1 / phi2 / phi3 (the paper's)")
    parser.add_argument("--speeds", required=True,
                        help="nominal speeds to try, comma-separated, state units per second (0 = automatic)")
    parser.add_argument("--steps", type=int, default=4000, help="simulate k in [0, STEPS] (default 4000)")
    parser.add_argument("--seeds", type=int, default=5, help="seeds 0 .. SEEDS-1 (default 5)")
    parser.add_argument("--disturbance", default="uniform", help="disturbance model (default uniform)")
    parser.add_argument("--horizon", type=int, default=None, help="prediction horizon H (default: the scenario's)")
    add_cost_argument(parser)
    parser.add_argument("--plot", help="write the front (PNG/PDF/SVG) to this path")
    parser.add_argument("--json", help="also write the points as JSON to this path")


def sweep(scenario: Any, spec: str, speeds: Sequence[float], *, steps: int = 4000, seeds: Sequence[int] = range(5),
          disturbance: str = "uniform", horizon: int | None = None, cost: Any = None,
          progress: Any = None) -> list[FrontPoint]:
    """Rebuild, plan and simulate per speed and strategy (see the module docstring); the front is marked."""
    from ..abstraction.build import build_abstraction
    from ..config import scenario_from_dict
    from ..simulation import transmission_table

    points: list[FrontPoint] = []
    for v in speeds:
        raw = json.loads(json.dumps(scenario.raw))
        raw.setdefault("abstraction", {})["nominal_speed"] = float(v)
        sc = scenario_from_dict(raw)
        if progress is not None:
            progress(f"nominal_speed {v:g}: building the abstraction")
        ab = build_abstraction(sc)
        for strategy in STRATEGIES:
            try:
                row = transmission_table(sc, ab, [spec], [disturbance], list(seeds), steps, horizon,
                                         strategy=strategy, cost=cost)[0]
            except NcsLtlError as exc:  # e.g. a transition the plan needs is missing at this speed
                points.append(FrontPoint(v, strategy, None, None, None, None, None, None, None, None, None, 0, None,
                                         error=str(exc)))
                continue
            t = row.task
            if t.kind == "laps":
                x, y, spread = t.steps_per_lap, t.transmissions_per_lap_mean, t.transmissions_per_lap
            else:
                x = None if t.stay_step is None else float(t.stay_step[1])
                y = None if t.transmissions_before is None else float(t.transmissions_before[1])
                spread = t.transmissions_before
            points.append(FrontPoint(v, strategy, row.plan, t.kind, x, y, spread, t.lower_bound_per_lap,
                                     t.steps_per_transmission, t.stay_rate, t.stay_limit_rate, t.laps,
                                     row.guarantees_hold))
    return mark_front(points)


def mark_front(points: Sequence[FrontPoint]) -> list[FrontPoint]:
    """The points no other point of the same strategy dominates (at most as many steps and sends, fewer in one)."""
    from dataclasses import replace

    out = []
    for p in points:
        if p.x is None or p.y is None:
            out.append(p)
            continue
        beaten = any(q is not p and q.strategy == p.strategy and q.x is not None and q.y is not None
                     and q.x <= p.x and q.y <= p.y and (q.x < p.x or q.y < p.y) for q in points)
        out.append(replace(p, on_front=not beaten))
    return out


def format_front(points: Sequence[FrontPoint]) -> str:
    from ..simulation.tables import aligned

    stay = any(p.kind == "stay" for p in points)
    head = (["speed", "strategy", "plan"]
            + (["steps to stay", "tx to stay min/med/max", "tx/100 in stay", "limit/100"] if stay else
               ["laps", "steps/lap", "tx/lap min/med/max", "tx/lap", "bound/lap", "steps/tx"])
            + ["front", "guarantees"])
    body = []
    num = lambda x, f=".1f": "-" if x is None else format(x, f)  # noqa: E731
    for p in points:
        speed = "auto" if p.speed == 0 else f"{p.speed:g}"
        if p.error is not None:
            body.append([speed, p.strategy, f"({_short(p.error)})"] + ["-"] * (len(head) - 3))
            continue
        trip = "-" if p.y_spread is None else "/".join(map(str, p.y_spread))
        figs = ([num(p.x, ".0f"), trip, num(p.stay_rate), num(p.stay_limit_rate)] if stay else
                [str(p.laps), num(p.x, ".0f"), trip, num(p.y), num(p.lower_bound),
                 num(p.steps_per_transmission, ".2f")])
        body.append([speed, p.strategy, p.plan or "-"] + figs
                    + ["yes" if p.on_front else "", "ok" if p.guarantees_hold else "VIOLATED"])
    return aligned(head, body)


def _short(error: str) -> str:
    """A planning failure in a few words for the table (the JSON keeps it whole)."""
    if "no plan" in error and "needs " in error:
        return "no plan: needs " + error.split("needs ", 1)[1].replace(", missing from the abstraction", "")
    return error if len(error) <= 60 else error[:57] + "..."


def run(args: argparse.Namespace) -> int:
    from ..config import load_scenario
    from ..planning import check_cost, check_formula
    from ..simulation import DISTURBANCES, resolve_formula

    speeds = parse_speeds(args.speeds)
    cost = check_cost(args.cost)
    if args.steps < 1:
        raise ScenarioError(f"--steps: must be at least 1, got {args.steps}")
    if args.seeds < 1:
        raise ScenarioError(f"--seeds: must be at least 1, got {args.seeds}")
    if args.horizon is not None and args.horizon < 1:
        raise ScenarioError(f"--horizon: must be a positive integer, got {args.horizon}")
    if args.disturbance not in DISTURBANCES:
        raise ScenarioError(f"--disturbance: expected one of {', '.join(DISTURBANCES)}, got {args.disturbance!r}")
    scenario = load_scenario(args.scenario)
    name, formula = resolve_formula(args.spec)
    check_formula(formula, scenario.propositions)  # a bad formula is said once, before any build
    points = sweep(scenario, formula, speeds, steps=args.steps, seeds=range(args.seeds), disturbance=args.disturbance,
                   horizon=args.horizon, cost=cost, progress=lambda msg: print(msg, file=sys.stderr, flush=True))
    kind = next((p.kind for p in points if p.kind), "laps")
    what = ("transmissions per lap against steps per lap" if kind == "laps"
            else "transmissions until the final stay against the steps until it begins")
    print(f"{scenario.name}: {name} = {formula}; {what}; {args.disturbance} disturbance, seeds 0..{args.seeds - 1}, "
          f"k in [0, {args.steps}], plans by {cost or 'the default cost'}; 'front': no other speed of the same "
          f"strategy is as good in both")
    print(format_front(points))
    if args.json:
        Path(args.json).write_text(json.dumps([asdict(p) for p in points], indent=2))
    if args.plot:
        from ..plotting import front_figure

        print(f"figure: {front_figure(points, args.plot, title=f'{scenario.name}: {name} = {formula}')}")
    ok = all(p.guarantees_hold is not False for p in points) and any(p.error is None for p in points)
    return 0 if ok else 1
