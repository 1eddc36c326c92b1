"""Build the abstraction of a scenario: the finite transition system of Section IV with its tubes.

For every ordered pair ``(R_i, R_j)``, ``i != j`` (paper Section IV-B):

1. an OMPL route in ``X_ij`` from the Chebyshev centre of ``R_i`` to that of
   ``R_j`` that keeps a clearance of 80 % of the best corridor's bottleneck
   (measured on a grid), so that tubes along it can be large
   (:mod:`~ncs_ltl.abstraction.trajectory`; all routes of a build are planned in
   one forked child process, see there);
2. a dynamically feasible nominal trajectory along it (OSQP);
3. ``eps_bar_l`` at every nominal state, Problem 1 (HiGHS), (D.1); when one
   tube cannot contain ``R_i``, Remark 2's cover: ``R_i`` is split into grid
   pieces (at most ``max_cover_samples``), one start sample per piece, all with
   the same ``L``;
4. the communication-aware second stage and (D.2)
   (:mod:`~ncs_ltl.abstraction.tubes`).

A pair for which this fails is kept as a missing transition with its reason:
``"no route"`` (no OMPL route or no feasible nominal trajectory along it),
``"LP infeasible"``, ``"D.1 fails"`` or ``"D.2 fails"``. Each step is retried
with a slower nominal (``L`` times 1.5, then 2.25) before giving up. Self-loops
come from :mod:`~ncs_ltl.abstraction.invariance`.

Nothing here draws random numbers except OMPL (seeded), so the same scenario and
seed give the same file, byte for byte.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..config import Region, Scenario
from ..geometry import gauge_matrix
from .costs import attach_costs
from .invariance import self_loops
from .system import Abstraction, Transition, TubeSample
from .trajectory import (
    ClearanceGrid, FreeSpace, Nominal, Route, nominal_trajectory, plan_routes, route_job, steps_for,
)
from .tubes import (
    TubeProblem, assemble, check_d2, cover_grids, cover_pieces, d2_caps, eps0_needed, solve_problem1,
    solve_second_stage,
)

#: ``progress(done, total, label)`` is called after each unit of work.
Progress = Callable[[int, int, str], None]

#: Slow-downs of the nominal trajectory tried in turn (L grows by these factors).
SLOWDOWNS = (1.0, 1.5, 2.25)

# Order in which failure reasons are reported: the furthest stage reached wins.
_REASON_RANK = {"no route": 0, "LP infeasible": 1, "D.1 fails": 2, "D.2 fails": 3}


def free_space(scenario: Scenario, i: int, j: int) -> FreeSpace:
    """``X_ij``: the free space minus every region of interest other than ``R_i`` and ``R_j``."""
    blocking = [o.polytope for o in scenario.obstacles]
    blocking += [r.polytope for k, r in enumerate(scenario.regions) if k not in (i, j)]
    return FreeSpace(scenario.Z, scenario.outer, tuple(blocking))


@dataclass(frozen=True, eq=False)
class _Attempt:
    """Outcome of one slow-down level for one pair."""

    samples: tuple[TubeSample, ...] | None
    reason: str | None
    checks: dict


def build_abstraction(scenario: Scenario, progress: Progress | None = None) -> Abstraction:
    """Compute the transition system of ``scenario`` with its tubes and vertex inputs.

    Parameters
    ----------
    scenario : Scenario
        A validated scenario.
    progress : callable, optional
        ``progress(done, total, label)``, called after the route queries are set
        up and after each pair and each self-loop.

    Returns
    -------
    Abstraction
        Every ordered pair as a :class:`Transition` (``exists`` with its reason
        when not), every region's :class:`SelfLoop`.
    """
    t_start = time.perf_counter()
    regions = scenario.regions
    N = len(regions)
    pairs = [(i, j) for i in range(N) for j in range(N) if i != j]
    total = 1 + len(pairs) + N
    done = 0

    def tick(label: str) -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, total, label)

    centres = [r.polytope.chebyshev[0] for r in regions]
    spaces = {(i, j): free_space(scenario, i, j) for (i, j) in pairs}
    t_jobs = time.perf_counter()
    grid = ClearanceGrid(scenario.Z, scenario.outer, [o.polytope for o in scenario.obstacles],
                         [r.polytope for r in regions])
    jobs = [route_job(spaces[(i, j)], centres[i], centres[j], grid.bottleneck((i, j), centres[i], centres[j]),
                      grid.cell_gauge) for (i, j) in pairs]
    share = (time.perf_counter() - t_jobs) / max(len(pairs), 1)  # grid and route queries, per pair
    tick("route queries")

    # Routes arrive while the pairs are analysed: the planner child and this process overlap.
    transitions: dict[tuple[str, str], Transition] = {}
    for (i, j), route in zip(pairs, plan_routes(jobs, scenario.abstraction)):
        t0 = time.perf_counter()
        tr = _analyse_pair(scenario, regions[i], regions[j], spaces[(i, j)], route)
        elapsed = time.perf_counter() - t0 + route.time_s + share
        transitions[(tr.source, tr.target)] = Transition(
            tr.source, tr.target, tr.exists, tr.reason, tr.L, tr.samples, tr.checks, time_s=elapsed)
        tick(f"{tr.source}->{tr.target}")

    loops = {}
    for name, loop in self_loops(scenario).items():
        loops[name] = loop
        tick(f"{name}->{name}")

    transitions, loops = attach_costs(scenario, transitions, loops)  # costs.py: sends to cross each one
    return Abstraction(
        scenario_digest=scenario.digest,
        scenario_raw=scenario.raw,
        A=scenario.model.A.copy(),
        B=scenario.model.B.copy(),
        Z_vertices=scenario.Z.vertices.copy(),
        states=tuple(r.name for r in regions),
        labels={r.name: r.proposition for r in regions},
        init=scenario.init_region.name,
        transitions=transitions,
        self_loops=loops,
        seed=scenario.abstraction.seed,
        build_time_s=time.perf_counter() - t_start,
    )


# ---------------------------------------------------------------- one pair
def _analyse_pair(scenario: Scenario, Ri: Region, Rj: Region, free: FreeSpace, route: Route) -> Transition:
    checks: dict = {
        "route_clearance": route.clearance,
        "planner_iterations": route.iterations,
    }
    if route.waypoints is None:
        checks.update(D1=False, D2=False)
        return Transition(Ri.name, Rj.name, False, "no route", 0, (), checks)
    best: _Attempt | None = None
    for slowdown in SLOWDOWNS:
        attempt = _attempt(scenario, Ri, Rj, free, route.waypoints, slowdown)
        if attempt.samples is not None:
            checks.update(attempt.checks)
            L = attempt.samples[0].L
            return Transition(Ri.name, Rj.name, True, None, L, attempt.samples, checks)
        if best is None or _REASON_RANK[attempt.reason] > _REASON_RANK[best.reason]:  # type: ignore[index]
            best = attempt
    assert best is not None
    checks.update(best.checks)
    return Transition(Ri.name, Rj.name, False, best.reason, 0, (), checks)


@dataclass(frozen=True, eq=False)
class _SampleResult:
    """Tubes of one start sample, or the reason there are none."""

    sample: TubeSample | None
    reason: str | None
    eps0: float | None  # Problem 1's optimal eps_0 when the first stage was solved
    lp_status: str


def _solve_sample(scenario: Scenario, Ri: Region, Rj: Region, tp: TubeProblem, need: float, nom: Nominal,
                  route: np.ndarray) -> _SampleResult:
    """Tubes for one nominal trajectory that pass (D.1) for ``need`` and (D.2), or the first failing reason.

    With the second stage on, its LP is tried first with ``eps_0`` held at
    ``need`` and (D.2) caps from the geometry alone (:func:`d2_caps`): when
    it is feasible, Problem 1 is feasible with ``eps_0 >= need``, i.e. (D.1)
    holds, and one LP did it all. Otherwise (or with the second stage off)
    Problem 1 is solved as written, (D.1) is tested on its optimum, and the
    second stage follows with caps from that optimum.
    """
    s = scenario.abstraction
    Z = scenario.Z
    asm = assemble(tp)
    if s.second_stage and tp.eps_bar[0] >= need:
        caps = d2_caps(tp.centers, Z, Ri.polytope, Rj.polytope)
        direct = solve_second_stage(tp, asm, _hold(need, float(tp.eps_bar[0])), caps, s.tube_weight,
                                    s.margin_weight)
        if direct.ok and check_d2(tp.centers, direct.eps, Z, Ri.polytope, Rj.polytope):
            return _SampleResult(_sample(tp, direct, nom, route), None, None, direct.status)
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
             slowdown: float) -> _Attempt:
    s = scenario.abstraction
    Hz = gauge_matrix(scenario.Z)
    Zv = scenario.Z.vertices
    hW = scenario.W.support(Hz)
    speed = _speed_per_step(scenario)
    base = {"slowdown": slowdown}

    def problem(nom: Nominal) -> TubeProblem:
        return TubeProblem(scenario.model.A, scenario.model.B, Hz, Zv, hW, scenario.U, Rj.polytope,
                           nom.centers, free.clearance(nom.centers))

    # --- one sample from the Chebyshev centre.
    start = route[0]
    L = steps_for(route, scenario.model, scenario.U, s.speed_fraction, slowdown, speed)
    nom = nominal_trajectory(scenario.model, scenario.U, free, route, start, route[-1], L, s.speed_fraction)
    if nom is None:
        return _Attempt(None, "no route", {**base, "nominal": "QP infeasible", "D1": False, "D2": False})
    need = eps0_needed(start, Ri.polytope.vertices, Hz)
    res = _solve_sample(scenario, Ri, Rj, problem(nom), need, nom, route)
    checks = {**base, "nominal": "ok", "lp_status": res.lp_status, "eps0_needed": need, "samples": 1}
    if res.eps0 is not None:
        checks["eps0"] = res.eps0
    if res.sample is not None:
        return _Attempt((res.sample,), None, {**checks, "D1": True, "D2": True, "cover": "single tube"})
    if res.reason != "D.1 fails":
        return _Attempt(None, res.reason, {**checks, "D1": res.reason == "D.2 fails", "D2": False})

    # --- Remark 2: grid pieces of R_i, one start sample each, all with the same L.
    reason, cover_checks = "D.1 fails", {**checks, "D1": False, "D2": False}
    for shape in cover_grids(Ri.polytope, scenario.Z, s.max_cover_samples):
        pieces = cover_pieces(Ri.polytope, shape)
        sample_routes = [np.vstack([pc.start, route]) for pc in pieces]  # piece centre -> R_i centre -> route
        L = max(steps_for(r, scenario.model, scenario.U, s.speed_fraction, slowdown, speed) for r in sample_routes)
        samples: list[TubeSample] = []
        for pc, r in zip(pieces, sample_routes):
            nom_m = nominal_trajectory(scenario.model, scenario.U, free, r, pc.start, r[-1], L, s.speed_fraction)
            if nom_m is None:
                break
            res_m = _solve_sample(scenario, Ri, Rj, problem(nom_m), eps0_needed(pc.start, pc.vertices, Hz), nom_m, r)
            if res_m.sample is None:
                if res_m.reason == "D.2 fails":
                    reason = "D.2 fails"
                break
            samples.append(res_m.sample)
        else:
            return _Attempt(tuple(samples), None, {
                **checks, "samples": len(samples), "D1": True, "D2": True,
                "cover": f"{'x'.join(map(str, shape))} grid pieces of {Ri.name}"})
    return _Attempt(None, reason, cover_checks)


def _speed_per_step(scenario: Scenario) -> float:
    """``nominal_speed`` in state units per step (per second times the period; 0 = automatic)."""
    v = scenario.abstraction.nominal_speed
    period = scenario.model.period
    return v * period if period > 0 else v


def _hold(need: float, eps0_max: float) -> float:
    """``eps_0`` of the second stage: what (D.1) needs, with a hair of slack where ``eps0_max`` allows it."""
    return float(min(need + 1e-7, eps0_max))
