# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Build the abstraction of a scenario: the finite transition system of Section IV with its tubes.

Before any tube LP the shape Z is tested (:func:`~ncs_ltl.abstraction.shapes.keepability`):
a shape that no input in U keeps under W stops the build at once with one line and
the remedy. Then the self-loops (:mod:`~ncs_ltl.abstraction.invariance`; a region
that is not invariant gets an inner stay set ``S``, and every transition into it
ends in ``S``), then every ordered pair ``(R_i, R_j)``, ``i != j`` (paper Section IV-B):

1. a route in ``X_ij`` from the Chebyshev centre of ``R_i`` to that of ``R_j``
   that keeps a clearance of 80 % of the best corridor's bottleneck (measured on
   a grid), then half of it, then none: the straight segment when it keeps the
   clearance, else OMPL, else a grid search
   (:mod:`~ncs_ltl.abstraction.trajectory`; every OMPL route in its own seeded
   child process, :mod:`~ncs_ltl.abstraction.planner`). The next level is also
   tried when the nominal cannot keep the route's corridor;
2. a dynamically feasible nominal trajectory along it (OSQP, after an LP test
   of feasibility; with separating half-spaces instead of the corridor when the
   corridor is infeasible);
3. ``eps_bar_l`` at every nominal state, Problem 1 (HiGHS), (D.1); when one
   tube cannot contain ``R_i``, Remark 2's cover: ``R_i`` is split into grid
   pieces (at most ``max_cover_samples``), one start sample per piece, all with
   the same ``L``;
4. the communication-aware second stage and (D.2)
   (:mod:`~ncs_ltl.abstraction.tubes`).

A pair for which this fails is kept as a missing transition with its reason:
``"no path"`` (no route with clearance in ``X_ij``), ``"no feasible nominal
(<bound>)"`` (the bound the nominal QP breaks), ``"LP infeasible"``, ``"D.1
fails"`` or ``"D.2 fails"``. The tube steps are retried with a slower nominal
(``L`` times 1.5, then 2.25) before giving up; a nominal that breaks an input
bound is not (going slower does not reduce the drift).

Pairs are independent and run in parallel (:mod:`~ncs_ltl.abstraction.parallel`:
a process pool on every core by default, or Dask). Nothing here draws random
numbers except OMPL, seeded per route, so the same scenario and seed give the same
file, byte for byte, whatever the number of workers or the engine.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from ..config import Region, Scenario, scenario_from_dict
from ..errors import ResourceLimitError, ScenarioError
from ..geometry import Polytope, disturbance_reach_support, gauge_matrix
from ..limits import MAX_TRANSITION_STEPS
from .costs import attach_costs, fit_offsets, transition_lower_bound
from .invariance import self_loops
from .planner import planner, route_seed
from .shapes import keepability
from .system import Abstraction, SelfLoop, Transition, TubeSample
from .trajectory import (
    ClearanceGrid, FreeSpace, Nominal, Route, auto_speed, centre_route, grid_route, nominal_failure,
    nominal_trajectory, route_job, steps_for, straight_clear,
)
from .tubes import (
    TubeProblem, assemble, check_d2, cover_grids, cover_pieces, d2_caps, eps0_needed, shape_nominal,
    solve_problem1, solve_second_stage,
)

#: ``progress(done, total, label)`` is called after each unit of work.
Progress = Callable[[int, int, str], None]

#: Slow-downs of a given nominal speed tried in turn (L grows by these factors).
SLOWDOWNS = (1.0, 1.5, 2.25)

#: Automatic pace (``nominal_speed: 0``): the speeds tried per transition, ``base * 2 ** (k / 4)`` for ``k``
#: in this range, ``base`` a quarter of the nominal's input reach per step (:func:`~.trajectory.auto_speed`,
#: 0.75 per second on the example): from 0.42 base (the slowest the slow-downs reached) to 8 times base.
PACE_GRID = tuple(range(-5, 13))
#: Where the search starts: 4 x base, the distance the nominal's share of U moves the state in one step.
PACE_START = 8

# Order in which failure reasons are reported: the furthest stage reached wins.
_REASON_RANK = {"no path": 0, "no feasible nominal": 1, "LP infeasible": 2, "D.1 fails": 3, "D.2 fails": 4,
                "max_transition_steps": 5}


def _rank(reason: str) -> int:
    return _REASON_RANK[reason.split(" (")[0]]


def free_space(scenario: Scenario, i: int, j: int) -> FreeSpace:
    """``X_ij``: the free space minus every region of interest other than ``R_i`` and ``R_j``."""
    blocking = [o.polytope for o in scenario.obstacles]
    blocking += [r.polytope for k, r in enumerate(scenario.regions) if k not in (i, j)]
    return FreeSpace(scenario.Z, scenario.outer, tuple(blocking))


@dataclass(frozen=True, eq=False)
class _Attempt:
    """Outcome of one speed for one pair: tubes (with their cost), or the reason there are none."""

    samples: tuple[TubeSample, ...] | None
    reason: str | None
    checks: dict
    speed: float = 0.0  # the nominal's peak speed, state units per step
    L: int = 0
    cost: int | None = None  # fewest sends on its tubes (costs.py), when they exist


def check_tube_shape(scenario: Scenario) -> None:
    """Fail fast: raise :class:`ScenarioError` (one line, with the remedy) when no tube of shape Z can be kept.

    One small LP (:func:`~ncs_ltl.abstraction.shapes.keepability`) before any tube
    LP. When it fails, tubes of this shape can only grow along any trajectory, and
    all but the shortest transitions must fail.
    """
    keep = keepability(scenario.model, scenario.Z, scenario.U, scenario.W)
    if keep.ok:
        return
    spec = scenario.raw["sets"]["Z"]
    what = "the computed tube shape" if spec == "auto" or (isinstance(spec, dict) and "lqr" in spec) else "Z"
    remedy = "give Z: auto (a shape from an LQR feedback, see the README)"
    if what == "Z":
        from .shapes import ShapeError, auto_shape

        V = [r.polytope.vertices for r in scenario.regions]
        ref = np.mean([0.5 * (v.max(axis=0) - v.min(axis=0)) for v in V], axis=0)
        try:
            auto = auto_shape(scenario.model, scenario.U, scenario.W, scenario.outer, ref)
            auto_ok = keepability(scenario.model, auto.Z, scenario.U, scenario.W).ok
        except ShapeError:
            auto_ok = False
        if not auto_ok:
            remedy = "no LQR shape can be kept either: the input cannot reject W (enlarge U or shrink W)"
    else:
        remedy = "the input cannot reject W with this feedback (enlarge U, shrink W, or try other LQR weights)"
    raise ScenarioError(f"sets.Z: {what} cannot be kept under A, B, U and W (no tube size eps and vertex inputs "
                        f"in U map eps Z into eps Z - W), so tubes can only grow; {remedy}")


def build_abstraction(scenario: Scenario, progress: Progress | None = None, *, workers: int | None = None,
                      engine: str = "process", scheduler: str | None = None) -> Abstraction:
    """Compute the transition system of ``scenario`` with its tubes and vertex inputs.

    Parameters
    ----------
    scenario : Scenario
        A validated scenario.
    progress : callable, optional
        ``progress(done, total, label)``, called after each self-loop and after each pair.
    workers : int, optional
        Processes that compute pairs (default: every core, ``os.cpu_count()``; 1
        computes them in this process).
    engine : str
        ``"process"`` (a process pool, the default) or ``"dask"`` (Dask
        distributed: the cluster at ``scheduler``, or a LocalCluster of
        ``workers`` processes). See :mod:`~ncs_ltl.abstraction.parallel`.
    scheduler : str, optional
        Address of a Dask scheduler (``tcp://host:8786``); implies ``engine="dask"``.

    Returns
    -------
    Abstraction
        Every ordered pair as a :class:`Transition` (``exists`` with its reason
        when not), every region's :class:`SelfLoop`. The same for any ``workers``
        and ``engine``.

    Raises
    ------
    ScenarioError
        When Z cannot be kept at all (:func:`check_tube_shape`).
    """
    from .parallel import default_workers
    from .planner import started

    t_start = time.perf_counter()
    check_tube_shape(scenario)
    local = 0 if (engine == "dask" or scheduler is not None) else (workers or default_workers())
    with started(local):  # the planners' OMPL imports overlap the self-loops; none outlives the build
        return _build(scenario, progress, workers, engine, scheduler, t_start)


def _build(scenario: Scenario, progress: Progress | None, workers: int | None, engine: str, scheduler: str | None,
           t_start: float) -> Abstraction:
    from .parallel import run_pairs

    regions = scenario.regions
    N = len(regions)
    pairs = [(i, j) for i in range(N) for j in range(N) if i != j]
    total = len(pairs) + N
    done = 0

    def tick(label: str) -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, total, label)

    loops: dict[str, SelfLoop] = {}
    for name, loop in self_loops(scenario).items():
        loops[name] = loop
        tick(f"{name}->{name}")
    terminals = [_terminal(scenario, loops[r.name]) for r in regions]

    results = run_pairs(scenario, pairs, terminals, workers=workers, engine=engine, scheduler=scheduler,
                        on_result=lambda tr: tick(f"{tr.source}->{tr.target}"))
    transitions = {(tr.source, tr.target): tr for tr in results}
    Z = scenario.Z
    # costs.py: sends to cross each one (the workers computed the transitions' on the same offsets)
    transitions, loops = attach_costs(scenario, transitions, loops, keep=True)
    return Abstraction(
        scenario_digest=scenario.digest,
        scenario_raw=scenario.raw,
        A=scenario.model.A.copy(),
        B=scenario.model.B.copy(),
        Z_vertices=Z.vertices.copy(),
        states=tuple(r.name for r in regions),
        labels={r.name: r.proposition for r in regions},
        init=scenario.init_region.name,
        transitions=transitions,
        self_loops=loops,
        seed=scenario.abstraction.seed,
        build_time_s=time.perf_counter() - t_start,
        Z_H=Z.H.copy(),
        Z_b=Z.b.copy(),
    )


def _terminal(scenario: Scenario, loop: SelfLoop) -> tuple[np.ndarray, np.ndarray] | None:
    """``(H, b)`` of the inner stay set of a region (the terminal set of every transition into it), or None."""
    if not (loop.exists and loop.inner):
        return None
    Hz = gauge_matrix(scenario.Z)
    return Hz, loop.eps + Hz @ loop.center


# ---------------------------------------------------------------- one pair, in any process
class PairContext:
    """What every pair of one scenario shares in one process: the scenario, the clearance grid, the centres."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.centres = [r.polytope.chebyshev[0] for r in scenario.regions]
        self.grid = ClearanceGrid(scenario.Z, scenario.outer, [o.polytope for o in scenario.obstacles],
                                  [r.polytope for r in scenario.regions])
        Hz = gauge_matrix(scenario.Z)  # costs.py: which reach sets W_j fit in a tube of size eps
        self.fit = fit_offsets(Hz, disturbance_reach_support(scenario.model.A, scenario.W, Hz, scenario.horizon))


_CONTEXTS: dict[str, PairContext] = {}


def pair_context(scenario_or_raw: Scenario | dict) -> PairContext:
    """The :class:`PairContext` of a scenario in this process (built once per scenario digest)."""
    if isinstance(scenario_or_raw, Scenario):
        sc = scenario_or_raw
        key = sc.digest
    else:
        from ..config import scenario_digest

        key = scenario_digest(scenario_or_raw)
        sc = None
    if key not in _CONTEXTS:
        _CONTEXTS.clear()  # one scenario at a time is enough
        _CONTEXTS[key] = PairContext(sc if sc is not None else scenario_from_dict(scenario_or_raw))
    return _CONTEXTS[key]


class PairRoutes:
    """The routes of the unordered pair ``{R_i, R_j}``, level by level, each planned once when first needed.

    ``X_ij = X_ji``, so one route serves both directions: it is planned from the
    region of lower index (seeded from that ordered pair and the level) and
    reversed for the other direction. So the route of a pair depends on the
    pair alone, whichever direction asks first and whichever process plans it.
    """

    def __init__(self, sc: Scenario, ctx: "PairContext", i: int, j: int) -> None:
        self.sc, self.ctx = sc, ctx
        self.a, self.b = min(i, j), max(i, j)
        self.free = free_space(sc, self.a, self.b)
        ca, cb = ctx.centres[self.a], ctx.centres[self.b]
        self.job = route_job(self.free, ca, cb, ctx.grid.bottleneck((self.a, self.b), ca, cb), ctx.grid.cell_gauge,
                             float(ctx.fit[1]))
        self._levels: dict[int, Route] = {}

    @property
    def levels(self) -> int:
        return len(self.job.clearances)

    def route(self, level: int, i: int) -> Route:
        """The route at ``level`` from ``R_i`` (one end of the pair) to the other."""
        if level not in self._levels:
            self._levels[level] = _route(self.sc, self.ctx, self.job, self.a, self.b, level)
        r = self._levels[level]
        if i == self.a or r.waypoints is None:
            return r
        return dataclasses.replace(r, waypoints=r.waypoints[::-1].copy(), time_s=0.0)


def analyse_pair(scenario_or_raw: Scenario | dict, i: int, j: int,
                 terminal: tuple[np.ndarray, np.ndarray] | None, routes: PairRoutes | None = None) -> Transition:
    """Route, nominal, pace, tubes and checks of the pair ``(R_i, R_j)``.

    ``terminal`` is the inner stay set of ``R_j`` (its H-representation), or None
    when the transition ends in ``R_j`` itself. ``routes`` (of the unordered
    pair) lets both directions share their routes (:func:`analyse_pairs`); the
    result is the same without.
    """
    t0 = time.perf_counter()
    ctx = pair_context(scenario_or_raw)
    sc = ctx.scenario
    Ri, Rj = sc.regions[i], sc.regions[j]
    routes = PairRoutes(sc, ctx, i, j) if routes is None else routes
    free = routes.free
    target = Rj.polytope if terminal is None else Polytope.from_hrep(*terminal)
    best: Transition | None = None
    tried = 0
    for level in range(routes.levels):
        route = routes.route(level, i)
        if route.waypoints is None:
            continue
        tried += 1
        tr = _analyse_pair(sc, ctx, Ri, Rj, free, route, target, terminal is not None)
        if tr.exists:
            best = tr
            break
        if best is None or _rank(tr.reason) > _rank(best.reason):  # type: ignore[arg-type]
            best = tr
        # A route with less clearance can pass where the wide one bent too sharply or into too strong a
        # drift for the nominal's corridor; nothing else is helped by hugging the obstacles (measured on
        # the 16-region map: LP infeasibility got no better on the lower levels, at 2 to 5 s a pair).
        # Nor is a nominal that cannot leave (or reach) a centre that its input share cannot hold: every
        # route starts and ends at rest there.
        if not tr.reason.startswith("no feasible nominal (corridor") or "unholdable_end" in tr.checks:  # type: ignore
            break
    if best is not None and not best.exists and i > routes.a and best.reason.startswith(  # type: ignore[union-attr]
            "no feasible nominal (corridor") and "unholdable_end" not in best.checks:
        # The shared route was planned from the other end; a route planned from this one (its own seed) bends
        # otherwise, and a nominal that could not keep the corridor on the first may keep it on this one
        # (seen on the 16-region map: R8 -> R1 and R8 -> R2, out of a strong drift).
        own = _own_route(sc, ctx, i, j)
        if own is not None:
            tried += 1
            tr = _analyse_pair(sc, ctx, Ri, Rj, free, own, target, terminal is not None)
            if tr.exists or _rank(tr.reason) > _rank(best.reason):  # type: ignore[arg-type]
                best = tr
    if best is None:
        checks = {"route_clearance": 0.0, "route_planner": "", "D1": False, "D2": False,
                  "terminal": f"stay set of {Rj.name}" if terminal is not None else Rj.name}
        best = Transition(Ri.name, Rj.name, False, "no path", 0, (), checks)
    checks = {**best.checks, "route_levels_tried": tried}
    return dataclasses.replace(best, checks=checks, time_s=time.perf_counter() - t0)


def analyse_pairs(scenario_or_raw: Scenario | dict, i: int, j: int, directions: Sequence[tuple[int, int]],
                  terminals: Sequence[tuple[np.ndarray, np.ndarray] | None]) -> list[Transition]:
    """:func:`analyse_pair` for the given directions of the unordered pair ``{i, j}``, sharing its routes.

    The directions are ``(i, j)``, ``(j, i)`` or both; ``terminals[k]`` is the stay set of the target of
    ``directions[k]``. The unit of work of every engine.
    """
    ctx = pair_context(scenario_or_raw)
    routes = PairRoutes(ctx.scenario, ctx, i, j)
    return [analyse_pair(ctx.scenario, a, b, term, routes) for (a, b), term in zip(directions, terminals)]


def _own_route(sc: Scenario, ctx: PairContext, i: int, j: int) -> Route | None:
    """The first-level route planned from ``R_i`` (seeded from ``(i, j)``), when a planner is needed at all."""
    free = free_space(sc, i, j)
    ci, cj = ctx.centres[i], ctx.centres[j]
    job = route_job(free, ci, cj, ctx.grid.bottleneck((i, j), ci, cj), ctx.grid.cell_gauge, float(ctx.fit[1]))
    if straight_clear(job, 0):  # the same segment as the shared route's
        return None
    r = _route(sc, ctx, job, i, j, 0)
    return r if r.waypoints is not None else None


def _route(sc: Scenario, ctx: PairContext, job, i: int, j: int, level: int) -> Route:
    """The route at one clearance level: the straight segment, else OMPL, else the grid search.

    The straight segment when it keeps the clearance, else OMPL (seeded per pair and level), else the grid
    search (module docstring).
    """
    r = _planned_route(sc, ctx, job, i, j, level)
    if r.waypoints is None or not sc.abstraction.centre_routes:
        return r
    # Towards the middle of the passages (trajectory.centre_route): a wider gap, larger tubes.
    free = free_space(sc, i, j)
    return dataclasses.replace(r, waypoints=centre_route(r.waypoints, free, _enough(ctx, job), job.sets[level]))


def _enough(ctx: PairContext, job) -> float:
    """How much clearance :func:`~.trajectory.centre_route` seeks: the pair's bottleneck, at most ``e_H``.

    A passage narrower than the route needs limits the tubes anyway (they cannot shrink much while the
    nominal moves), and beyond ``e_H`` (the tube that fits ``H`` silent steps) clearance buys nothing;
    seeking more would only bend the route longer.
    """
    return float(min(job.bottleneck, ctx.fit[-1]))


def _planned_route(sc: Scenario, ctx: PairContext, job, i: int, j: int, level: int) -> Route:
    s = sc.abstraction
    c = float(job.clearances[level])
    if straight_clear(job, level):  # what a planner and its simplifier end with in open space
        return Route(np.vstack([job.start, job.goal]), c, 0, 0.0, "straight")
    guard = 30.0 + 10.0 * s.planner_time
    w, _, it, t = planner().plan(job, level, s, route_seed(s.seed, i, j) + level, guard)
    if w is not None:
        return Route(np.asarray(w, dtype=float), c, it, t, "ompl")
    t0 = time.perf_counter()
    g = grid_route(job, level, ctx.grid, (i, j))
    t += time.perf_counter() - t0
    if g is not None:
        return Route(g, c, it, t, "grid")
    return Route(None, c, it, t, "")


def _analyse_pair(scenario: Scenario, ctx: PairContext, Ri: Region, Rj: Region, free: FreeSpace, route: Route,
                  target: Polytope, inner: bool) -> Transition:
    """Nominal, tubes and checks along one route, at the given speed or with the automatic pace.

    At the given speed (slowed down when the tubes fail), or, with the automatic pace, at the speed that
    needs the fewest sends (:func:`_pace`).
    """
    checks: dict = {
        "route_clearance": route.clearance,
        "route_planner": route.planner,
        "terminal": f"stay set of {Rj.name}" if inner else Rj.name,
    }

    def evaluate(speed: float, diagnose: bool, cover: bool = True) -> _Attempt:
        a = _attempt(scenario, Ri, Rj, free, route.waypoints, speed, target, diagnose, float(ctx.fit[1]), cover,
                     ctx.fit)
        if a.samples is None:
            return a
        cost = transition_lower_bound([smp.eps for smp in a.samples], ctx.fit, int(scenario.horizon))
        return dataclasses.replace(a, cost=cost)

    if scenario.abstraction.nominal_speed > 0:
        chosen, failed = _given_speed(scenario, evaluate)
    else:
        chosen, failed = _pace(scenario, evaluate, checks)
    if chosen is not None:
        checks.update(chosen.checks)
        return Transition(Ri.name, Rj.name, True, None, chosen.L, chosen.samples, checks,
                          transmissions_lower_bound=chosen.cost, nominal_speed=_user_speed(scenario, chosen.speed))
    checks.update(failed.checks)
    return Transition(Ri.name, Rj.name, False, failed.reason, 0, (), checks)


def _given_speed(scenario: Scenario, evaluate) -> tuple[_Attempt | None, _Attempt]:
    """``abstraction.nominal_speed`` given: that speed, then the slow-downs while the tubes fail."""
    best: _Attempt | None = None
    v = _speed_per_step(scenario)
    for slowdown in SLOWDOWNS:
        attempt = evaluate(v / slowdown, True)
        attempt = dataclasses.replace(attempt, checks={**attempt.checks, "slowdown": slowdown})
        if attempt.samples is not None:
            return attempt, attempt
        if best is None or _rank(attempt.reason) > _rank(best.reason):  # type: ignore[arg-type]
            best = attempt
        if attempt.reason.startswith(("no feasible nominal", "max_transition_steps")) or \
                str(attempt.checks.get("lp_status", "")).startswith("infeasible (clearance"):  # type: ignore
            # Too much input for the nominal (drift, distance) is not helped by going slower, and a
            # corridor the nominal cannot keep is tried again on a route with less clearance (the caller);
            # slower is longer; and a slower nominal on the same route passes as close to the same obstacle.
            break
    assert best is not None
    return None, best


def _pace(scenario: Scenario, evaluate, checks: dict) -> tuple[_Attempt | None, _Attempt]:
    """The automatic pace: the speed of :data:`PACE_GRID` whose tubes need the fewest sends (ties: fewer steps).

    A hill climb on the grid (the sends of a transition fall as its nominal gets faster, until the vertex
    inputs have too little of U left to keep its tubes large, then rise; measured on the example, every pair
    has one minimum): from :data:`PACE_START`, faster while no worse, else slower while better; when the
    start fails, slower until one works (faster, when it needs more than ``max_transition_steps``).
    A failed speed costs one nominal QP and at most two LPs; its
    diagnosis (which bound the nominal breaks) is made only for the reason reported.

    The climb uses single tubes only; Remark 2's cover (several start samples, each with its own nominal
    and LPs: up to ten times the work) is tried in a second climb when no speed gives a single tube that
    contains ``R_i`` (on the example the covers a fast nominal needed cost more sends than the single
    tubes of slower ones).
    """
    base = auto_speed(scenario.model, scenario.U, scenario.abstraction.speed_fraction)
    speeds = [base * 2.0 ** (k / 4.0) for k in PACE_GRID]
    cur, seen = _climb(len(speeds), PACE_GRID.index(PACE_START), lambda idx: evaluate(speeds[idx], False, False))
    if cur is None and any(a.reason == "D.1 fails" for a in seen.values()):
        cur, seen = _climb(len(speeds), PACE_GRID.index(PACE_START), lambda idx: evaluate(speeds[idx], False, True))
    tried = " ".join(f"{_user_speed(scenario, speeds[k]):.3g}:{'-' if a.cost is None else a.cost}"
                     for k, a in sorted(seen.items()))
    checks["pace"] = f"automatic; speed:sends tried {tried}"
    if cur is not None:
        return cur, cur
    return None, _pace_failure(scenario, seen, speeds, lambda v: evaluate(v, True, True))


def _climb(n: int, start: int, evaluate: Callable[[int], _Attempt]) -> tuple[_Attempt | None, dict[int, _Attempt]]:
    """The hill climb of :func:`_pace` over speeds ``0 .. n-1`` (slow to fast): the best attempt and all tried."""
    seen: dict[int, _Attempt] = {}

    def at(idx: int) -> _Attempt:
        if idx not in seen:
            seen[idx] = evaluate(idx)
        return seen[idx]

    def better(a: _Attempt, b: _Attempt | None) -> bool:
        return a.samples is not None and (b is None or (a.cost, a.L) < (b.cost, b.L))

    i = start
    cur: _Attempt | None = at(i)
    if cur.samples is None and cur.reason.startswith("max_transition_steps"):  # type: ignore[union-attr]
        cur = None
        while i + 1 < n and cur is None:  # faster until one works (max_transition_steps: slower is longer)
            i += 1
            a = at(i)
            if a.samples is not None:
                cur = a
            elif a.reason.startswith("no feasible nominal"):  # type: ignore[union-attr]
                break  # faster needs more input still
        step = 1
    elif cur.samples is None:
        cur = None
        while i > 0 and cur is None:  # slower until one works (a slower speed that is too long stops it)
            i -= 1
            a = at(i)
            if a.samples is not None:
                cur = a
            elif a.reason.startswith("max_transition_steps") or "unholdable_end" in a.checks:  # type: ignore
                break  # longer, or slower still at a centre the nominal cannot hold
        step = -1
    else:
        step = 1 if i + 1 < n and better(at(i + 1), cur) else -1
        if step == 1:
            i, cur = i + 1, at(i + 1)
    if cur is not None:
        while 0 <= i + step < n and better(at(i + step), cur):
            i += step
            cur = at(i)
    return cur, seen


def _pace_failure(scenario: Scenario, seen: dict[int, _Attempt], speeds: list[float],
                  exact: Callable[[float], _Attempt] | None = None) -> _Attempt:
    """The reason no speed of the grid gives a transition: the furthest stage reached, diagnosed; or the bound."""
    bound = scenario.abstraction.max_transition_steps
    too_long = [a for a in seen.values() if a.reason.startswith("max_transition_steps")]  # type: ignore[union-attr]
    tried = [a for a in seen.values() if a not in too_long]
    worst = None
    for a in tried:
        if worst is None or _rank(a.reason) > _rank(worst.reason):  # type: ignore[arg-type]
            worst = a
    if worst is not None and exact is not None:
        worst = exact(worst.speed)  # the reason reported, found without the probes' shortcuts
    if not too_long:
        assert worst is not None
        return worst
    if worst is None:
        return min(too_long, key=lambda a: a.L)
    slowest = max(a.speed for a in tried)
    why = f"max_transition_steps ({bound}): slower than {_user_speed(scenario, slowest):.3g} the transition " \
          f"needs more steps, and at the speeds that meet it: {worst.reason}"
    return dataclasses.replace(worst, reason=why)


@dataclass(frozen=True, eq=False)
class _SampleResult:
    """Tubes of one start sample, or the reason there are none."""

    sample: TubeSample | None
    reason: str | None
    eps0: float | None  # Problem 1's optimal eps_0 when the first stage was solved
    lp_status: str


def _solve_sample(scenario: Scenario, Ri: Region, Rj: Region, tp: TubeProblem, need: float, nom: Nominal,
                  route: np.ndarray, min_tube: float = 0.0, probe: bool = False) -> _SampleResult:
    """Tubes for one nominal trajectory that pass (D.1) for ``need`` and (D.2), or the first failing reason.

    With the second stage on, its LP is tried first with ``eps_0`` held at
    ``need`` and (D.2) caps from the geometry alone (:func:`d2_caps`): when
    it is feasible, Problem 1 is feasible with ``eps_0 >= need``, i.e. (D.1)
    holds, and one LP did it all. Otherwise (or with the second stage off)
    Problem 1 is solved as written, (D.1) is tested on its optimum, and the
    second stage follows with caps from that optimum. With ``probe`` (a speed
    the automatic pace only tries) a failed first LP ends it as ``"D.1
    fails"`` (on the example the two-stage path never rescued a probe whose
    one-LP path failed); the reason reported for a missing transition is
    recomputed without it.
    """
    s = scenario.abstraction
    Z = scenario.Z
    if np.any(tp.eps_bar[1:] < min_tube - 1e-9):
        # Every tube X_l (l >= 1) holds the image of X_{l-1} plus W, so eps_l >= e_1 = min{e : W fits in e Z}
        # (costs.py), while eps_l <= eps_bar_l: a nominal that passes closer than e_1 to a blocking set has
        # no tubes, and the LPs need not prove it (on a route that hugs an obstacle they took seconds).
        return _SampleResult(None, "LP infeasible", None, "infeasible (clearance below the disturbance's reach)")
    asm = assemble(tp)
    if s.second_stage and tp.eps_bar[0] >= need:
        caps = d2_caps(tp.centers, Z, Ri.polytope, Rj.polytope)
        direct = solve_second_stage(tp, asm, _hold(need, float(tp.eps_bar[0])), caps, s.tube_weight,
                                    s.margin_weight)
        if direct.ok and check_d2(tp.centers, direct.eps, Z, Ri.polytope, Rj.polytope):
            return _SampleResult(_sample(tp, direct, nom, route), None, None, direct.status)
        if probe:
            return _SampleResult(None, "D.1 fails", None, f"probe: {direct.status} with eps_0 held at (D.1)'s need")
    first = solve_problem1(tp, asm)
    if not first.ok:
        return _SampleResult(None, "LP infeasible", None, first.status)
    eps0 = float(first.eps[0])
    if eps0 < need:
        return _SampleResult(None, "D.1 fails", eps0, first.status)
    final = first
    if s.second_stage:
        caps = d2_caps(tp.centers, Z, Ri.polytope, Rj.polytope, eps=first.eps)
        second = solve_second_stage(tp, asm, _hold(need, eps0), caps, s.tube_weight, s.margin_weight)
        if second.ok:
            final = second
    if not check_d2(tp.centers, final.eps, Z, Ri.polytope, Rj.polytope):
        return _SampleResult(None, "D.2 fails", eps0, first.status)
    return _SampleResult(_sample(tp, final, nom, route), None, eps0, first.status)


def _sample(tp: TubeProblem, sol, nom: Nominal, route: np.ndarray) -> TubeSample:
    return TubeSample(
        centers=tp.centers.copy(), eps=sol.eps.copy(), vertex_inputs=sol.vertex_inputs.copy(),
        nominal_inputs=nom.inputs.copy(), route=np.asarray(route, dtype=float).copy(), margins=sol.margins.copy())


def _attempt(scenario: Scenario, Ri: Region, Rj: Region, free: FreeSpace, route: np.ndarray,
             speed: float, target: Polytope, diagnose: bool = True, min_tube: float = 0.0,
             cover: bool = True, fit: np.ndarray | None = None) -> _Attempt:
    """Nominal and tubes at one peak speed (state units per step), one sample or (with ``cover``) Remark 2's cover.

    With ``diagnose`` false (a probe of the automatic pace) a nominal that fails is reported as ``"no
    feasible nominal"`` without naming the bound it breaks (two more LPs), OSQP's certificate of
    infeasibility is trusted, and a failed first tube LP ends the sample (see :func:`_solve_sample`).
    With ``fit`` (the offsets ``e_j``) and ``abstraction.shape_nominal`` a single tube is tried again on a
    nominal shaped for silence (:func:`_shaped`).
    """
    s = scenario.abstraction
    Hz = gauge_matrix(scenario.Z)
    Zv = scenario.Z.vertices
    hW = scenario.W.support(Hz)
    base = {"nominal_speed": _user_speed(scenario, speed)}
    bound = s.max_transition_steps

    def steps(r: np.ndarray) -> int | None:
        """``L`` for route ``r`` at this speed, or None beyond max_transition_steps (or the package's limit)."""
        try:
            L = steps_for(r, scenario.model, scenario.U, s.speed_fraction, 1.0, speed)
        except ResourceLimitError:
            return None
        return L if not bound or L <= bound else None

    def too_long(r: np.ndarray) -> _Attempt:
        try:
            L = steps_for(r, scenario.model, scenario.U, s.speed_fraction, 1.0, speed)
        except ResourceLimitError:
            L = MAX_TRANSITION_STEPS + 1
        limit = bound or MAX_TRANSITION_STEPS
        return _Attempt(None, f"max_transition_steps ({limit}): at {_user_speed(scenario, speed):.3g} the "
                        f"transition needs L = {L} steps", {**base, "D1": False, "D2": False}, speed, L)

    def problem(nom: Nominal) -> TubeProblem:
        return TubeProblem(scenario.model.A, scenario.model.B, Hz, Zv, hW, scenario.U, target,
                           nom.centers, free.clearance(nom.centers))

    # --- one sample from the Chebyshev centre.
    start = route[0]
    L = steps(route)
    if L is None:
        return too_long(route)
    report: dict = {}
    ends = [e for e, c in (("start", route[0]), ("goal", route[-1])) if not _holdable(scenario, c)]
    nom = _nominal(scenario, free, route, start, route[-1], L, report, ends, probe=not diagnose)
    if nom is None:
        failed = {**base, "nominal": "QP infeasible", "D1": False, "D2": False}
        end = report.get("end")
        if end is not None:
            failed["nominal_end"] = end  # it cannot even leave its start (reach its goal) within the corridor
        where = ""
        if end is not None:  # tested only at a centre that cannot be held
            region = Ri if end == "start" else Rj
            where = f" near {region.name}, whose centre the nominal's share of U cannot hold against the drift"
            failed["unholdable_end"] = region.name

        if not diagnose:
            return _Attempt(None, "no feasible nominal", failed, speed, L)
        why = nominal_failure(scenario.model, scenario.U, free, route, start, route[-1], L, s.speed_fraction)
        return _Attempt(None, f"no feasible nominal ({why}{where if why.startswith('corridor') else ''})", failed,
                        speed, L)
    need = eps0_needed(start, Ri.polytope.vertices, Hz)
    res = _solve_sample(scenario, Ri, Rj, problem(nom), need, nom, route, min_tube, probe=not diagnose)
    checks = {**base, "nominal": "ok", "lp_status": res.lp_status, "eps0_needed": need, "samples": 1}
    if res.eps0 is not None:
        checks["eps0"] = res.eps0
    if res.sample is not None:
        sample = res.sample
        if fit is not None and s.shape_nominal:
            sample, checks["nominal_shaped"] = _shaped(scenario, Ri, Rj, free, problem, need, nom, route, min_tube,
                                                       sample, fit, not diagnose)
        return _Attempt((sample,), None, {**checks, "D1": True, "D2": True, "cover": "single tube"}, speed, L)
    if res.reason != "D.1 fails" or not cover:
        return _Attempt(None, res.reason, {**checks, "D1": res.reason == "D.2 fails", "D2": False}, speed, L)

    # --- Remark 2: grid pieces of R_i, one start sample each, all with the same L.
    reason, cover_checks = "D.1 fails", {**checks, "D1": False, "D2": False}
    for shape in cover_grids(Ri.polytope, scenario.Z, s.max_cover_samples):
        pieces = cover_pieces(Ri.polytope, shape)
        sample_routes = [np.vstack([pc.start, route]) for pc in pieces]  # piece centre -> R_i centre -> route
        lengths = [steps(r) for r in sample_routes]
        if any(x is None for x in lengths):
            continue
        L = max(lengths)  # type: ignore[type-var]
        samples: list[TubeSample] = []
        for pc, r in zip(pieces, sample_routes):
            nom_m = _nominal(scenario, free, r, pc.start, r[-1], L)
            if nom_m is None:
                break
            res_m = _solve_sample(scenario, Ri, Rj, problem(nom_m), eps0_needed(pc.start, pc.vertices, Hz), nom_m, r,
                                  min_tube)
            if res_m.sample is None:
                if res_m.reason == "D.2 fails":
                    reason = "D.2 fails"
                break
            samples.append(res_m.sample)
        else:
            return _Attempt(tuple(samples), None, {
                **checks, "samples": len(samples), "D1": True, "D2": True,
                "cover": f"{'x'.join(map(str, shape))} grid pieces of {Ri.name}"}, speed, L)
    return _Attempt(None, reason, cover_checks, speed, L)


def _shaped(scenario: Scenario, Ri: Region, Rj: Region, free: FreeSpace, problem, need: float, nom: Nominal,
            route: np.ndarray, min_tube: float, sample: TubeSample, fit: np.ndarray, probe: bool
            ) -> tuple[TubeSample, bool]:
    """The tubes on :func:`~.tubes.shape_nominal`'s nominal when they need fewer sends, else ``sample``.

    ``(sample, shaped)``. The shaped nominal goes through :func:`_solve_sample` like any other (Problem 1,
    (D.1), (D.2), the second stage, the exact clearance); ``fit`` are the offsets ``e_j`` of costs.py.
    """
    H = int(scenario.horizon)
    f = scenario.abstraction.speed_fraction
    shaped = shape_nominal(problem(nom), scenario.Z, scenario.U.scaled(f), free.blocking, free.outer,
                           _hold(need, need + 1.0), fit)
    if shaped is None:
        return sample, False
    centres, inputs = shaped
    nom2 = Nominal(centers=centres, inputs=inputs, reference=nom.reference)
    res = _solve_sample(scenario, Ri, Rj, problem(nom2), need, nom2, route, min_tube, probe=probe)
    if res.sample is None:
        return sample, False
    if transition_lower_bound([res.sample.eps], fit, H) < transition_lower_bound([sample.eps], fit, H):
        return res.sample, True
    return sample, False


def _nominal(scenario: Scenario, free: FreeSpace, route: np.ndarray, start: np.ndarray, goal: np.ndarray,
             L: int, report: dict | None = None, ends: Sequence[str] = (), probe: bool = False) -> Nominal | None:
    """The nominal QP with the corridor around the route, else with separating half-spaces (see there).

    ``ends``: the ends (``"start"``, ``"goal"``) whose first or last steps are tested alone before the QP
    (those at a centre the nominal's input share cannot hold, where it fails most). ``report["end"]``: the
    end at which both fail already, when they do. ``probe``: a speed the automatic pace tries, where OSQP's
    certificate of infeasibility is trusted (a failed probe then costs two short OSQP runs, not six LPs).
    """
    f = scenario.abstraction.speed_fraction
    first: dict = {}
    nom = nominal_trajectory(scenario.model, scenario.U, free, route, start, goal, L, f, report=first, ends=ends,
                             probe=probe)
    if nom is None:
        second: dict = {}
        nom = nominal_trajectory(scenario.model, scenario.U, free, route, start, goal, L, f, separating=True,
                                 report=second, lp_first=not probe, ends=ends, probe=probe)
        if nom is None and report is not None and first.get("end") is not None and first.get("end") == \
                second.get("end"):
            report["end"] = first["end"]
    return nom


_HOLDABLE: dict[tuple, bool] = {}


def _holdable(scenario: Scenario, c: np.ndarray) -> bool:
    """Whether some input in ``speed_fraction * U`` holds the state at ``c``: ``(I - A) c = B u``.

    One small LP, remembered per scenario and point: the ends of every route are the regions' centres.
    """
    from .highs import feasible

    key = (scenario.digest, np.asarray(c, dtype=float).tobytes())
    if key in _HOLDABLE:
        return _HOLDABLE[key]
    if len(_HOLDABLE) > 4096:
        _HOLDABLE.clear()
    A, B = scenario.model.A, scenario.model.B
    U, f = scenario.U, scenario.abstraction.speed_fraction
    need = c - A @ c
    M = np.vstack([B, U.H])
    lo = np.concatenate([need, np.full(U.H.shape[0], -np.inf)])
    hi = np.concatenate([need, f * U.b])
    _HOLDABLE[key] = ok = feasible(M, lo, hi) is not False
    return ok


def _speed_per_step(scenario: Scenario) -> float:
    """``nominal_speed`` in state units per step (per second times the period; 0 = automatic)."""
    v = scenario.abstraction.nominal_speed
    period = scenario.model.period
    return v * period if period > 0 else v


def _user_speed(scenario: Scenario, speed: float) -> float:
    """A speed per step in the units of ``nominal_speed`` (per second; per step without a period)."""
    period = scenario.model.period
    return float(speed / period) if period > 0 else float(speed)


def _hold(need: float, eps0_max: float) -> float:
    """``eps_0`` of the second stage: what (D.1) needs, with a hair of slack where ``eps0_max`` allows it."""
    return float(min(need + 1e-7, eps0_max))
