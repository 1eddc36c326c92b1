# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Trajectory generation (paper Section IV-B-1): an OMPL route, then a feasible nominal trajectory.

Two adapters live here, one per outside library:

- **OMPL** plans a geometric route in the free space ``X_ij`` (outer polytope
  minus obstacles minus the regions other than ``R_i``, ``R_j``) that keeps a
  clearance ``c`` from every blocking set, measured in the Z-gauge (so the route
  is the centre line of tubes of size at least ``c``). The clearance level is
  the bottleneck of the best corridor, found beforehand on a grid.
- **OSQP** turns the route into a dynamically feasible nominal trajectory
  ``xhat_{k+1} = A xhat_k + B uhat_k`` with ``uhat_k`` in the shrunk input set
  ``speed_fraction * U``, ``xhat_0`` the start, ``xhat_L`` the goal, tracking a
  smooth time-parametrisation of the route and staying in a corridor around it.

Determinism. OMPL's random seed can be set only once per process and a
time-bounded planner is not reproducible. Every route (each clearance level of
each pair) is therefore planned in its own child process forked from a clean
zygote, seeded from the scenario's seed and the pair alone
(:mod:`~ncs_ltl.abstraction.planner`), with planners bounded by iterations
(:data:`ATTEMPTS`; the straight segment when it is clear needs no planner),
exact motion checks (a segment-versus-polytope test instead of sampling) and
``PathSimplifier.simplifyMax``. So a route never depends on which other routes
the same process planned, and the file is the same for any number of workers.

Routes in clutter. The clearance levels of a pair are tried in turn (80 % of the
grid's bottleneck less half a cell, half of it, then 0); at each level OMPL is tried
(the scenario's planner, then RRT-Connect with a larger budget) and, when it finds
nothing, a shortest path on the clearance grid (:func:`grid_route`), which finds
a passage whenever the grid resolves one. Sampling planners miss a narrow gap
within any fixed budget with positive probability; the grid search does not, and
it costs one Dijkstra on a sparse graph of at most 20,000 cells.

Centring (setting ``centre_routes``). A shortened route hugs its inflated
obstacles, so it passes a gap off its middle and the tubes around it are
smaller than the gap allows; :func:`centre_route` moves it towards the middle of
the passages, up to the pair's bottleneck clearance (a sequential LP on
linearised distances, every segment checked exactly afterwards).
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage, sparse

from ..config import AbstractionSettings
from ..dynamics import LTIModel
from ..errors import ResourceLimitError
from ..limits import MAX_TRANSITION_STEPS
from ..geometry import Polytope, distance_to_blocking, gauge_matrix, inner_distance
from .highs import feasible

FloatArray = NDArray[np.float64]


# ---------------------------------------------------------------- free space X_ij
@dataclass(frozen=True, eq=False)
class FreeSpace:
    """The free space ``X_ij`` seen from tubes of shape ``Z``.

    Attributes
    ----------
    Z : Polytope
        Tube shape (origin in its interior).
    outer : Polytope
        Outer polytope of the workspace.
    blocking : tuple of Polytope
        Obstacles and the regions of interest other than ``R_i``, ``R_j``.
    """

    Z: Polytope
    outer: Polytope
    blocking: tuple[Polytope, ...]

    def clearance(self, X: FloatArray) -> FloatArray:
        """``eps_bar(x) = max{eps : x + eps Z in X_ij}`` for each row of ``X`` (paper eq. barvarepsilon).

        The smallest Z-gauge distance to a blocking set or to the complement of
        the outer polytope; negative when ``x`` is outside the outer polytope,
        zero inside a blocking set.
        """
        X = np.atleast_2d(np.asarray(X, dtype=float))
        out = inner_distance(X, self.Z, self.outer)
        for P in self.blocking:
            out = np.minimum(out, distance_to_blocking(X, self.Z, P))
        return out

    def inflated(self, c: float) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """Sets of points whose tube ``x + c Z`` leaves ``X_ij``, as stacked H-representations.

        Returns ``(H, b, starts, Ho, bo)``: ``x`` is blocked when for some set
        ``g`` all rows ``starts[g] <= r < starts[g+1]`` give ``H_r x < b_r``
        (``x`` inside the blocking set grown by ``-c Z``), or when some row of
        ``Ho x <= bo`` (the outer polytope shrunk by ``c Z``) fails.
        """
        Hs, bs, starts = [], [], []
        negZ = Polytope.from_hrep(-self.Z.H, self.Z.b)
        for P in self.blocking:
            G = P if c <= 0 else P.minkowski_sum(negZ.scaled(c))
            starts.append(sum(h.shape[0] for h in Hs))
            Hs.append(G.H)
            bs.append(G.b)
        n = self.outer.dim
        H = np.vstack(Hs) if Hs else np.zeros((0, n))
        b = np.concatenate(bs) if bs else np.zeros(0)
        bo = self.outer.b - max(c, 0.0) * self.Z.support(self.outer.H)
        return H, b, np.asarray(starts, dtype=np.int64), self.outer.H.copy(), bo


class ClearanceGrid:
    """Clearances of the workspace on a grid, computed once per build and shared by all pairs.

    A face-connected grid over the outer polytope's bounding box (about
    ``max_cells`` points) holds the Z-gauge clearance from the outer boundary
    and the obstacles, and separately from each region of interest, so that the
    clearance in any ``X_ij`` is one ``minimum`` away.
    """

    def __init__(self, Z: Polytope, outer: Polytope, obstacles: Sequence[Polytope], regions: Sequence[Polytope],
                 max_cells: int = 20000) -> None:
        V = outer.vertices
        self.lo, self.hi = V.min(axis=0), V.max(axis=0)
        n = self.lo.size
        self.per_axis = int(np.clip(round(max_cells ** (1.0 / n)), 8, 200))
        axes = [np.linspace(self.lo[i], self.hi[i], self.per_axis) for i in range(n)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, n)
        shape = (self.per_axis,) * n
        # A lower bound of the clearance is enough for choosing a clearance level.
        base = inner_distance(grid, Z, outer)
        for P in obstacles:
            base = np.minimum(base, distance_to_blocking(grid, Z, P, exact=False))
        self.base = base.reshape(shape)
        self.regions = [distance_to_blocking(grid, Z, P, exact=False).reshape(shape) for P in regions]
        self.step = (self.hi - self.lo) / (self.per_axis - 1)
        # One grid cell in Z-gauge units: the grid's estimate may be off by about this much.
        self.cell_gauge = float(np.max(np.abs(gauge_matrix(Z)) @ self.step))

    def clearance_for(self, keep: Sequence[int]) -> FloatArray:
        """Grid clearance in ``X_ij`` (every region blocks except those in ``keep``)."""
        clear = self.base
        for k, R in enumerate(self.regions):
            if k not in keep:
                clear = np.minimum(clear, R)
        return clear

    def _index(self, x: FloatArray) -> tuple[int, ...]:
        return tuple(np.clip(np.rint((x - self.lo) / self.step).astype(int), 0, self.per_axis - 1))

    def bottleneck(self, keep: Sequence[int], start: FloatArray, goal: FloatArray) -> float:
        """Largest ``c`` for which ``start`` and ``goal`` are joined on the grid by points of clearance ``>= c``.

        ``keep`` are the indices of the regions that do not block (``i`` and
        ``j``). Bisection on ``c`` with :func:`scipy.ndimage.label`; 0 when the
        two are not joined at any positive clearance.
        """
        clear = self.clearance_for(keep)
        i_s, i_g = self._index(start), self._index(goal)
        top = float(min(clear[i_s], clear[i_g]))
        if top <= 0:
            return 0.0

        def joined(c: float) -> bool:
            labels, _ = ndimage.label(clear >= c)
            return bool(labels[i_s] != 0 and labels[i_s] == labels[i_g])

        if joined(top):
            return top
        if not joined(1e-9):
            return 0.0
        low, high = 0.0, top
        for _ in range(12):
            mid = 0.5 * (low + high)
            if joined(mid):
                low = mid
            else:
                high = mid
        return low


# ---------------------------------------------------------------- routes (OMPL, in a child process)
@dataclass(frozen=True, eq=False)
class RouteJob:
    """One route query for the planner child.

    Attributes
    ----------
    start, goal : ndarray, shape (n,)
    lo, hi : ndarray, shape (n,)
        State-space bounds (bounding box of the outer polytope).
    clearances : tuple of float
        Clearance levels tried in order, each with its inflated sets.
    sets : tuple
        For each clearance, ``FreeSpace.inflated(c)``.
    """

    start: FloatArray
    goal: FloatArray
    lo: FloatArray
    hi: FloatArray
    clearances: tuple[float, ...]
    sets: tuple[tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray], ...]
    bottleneck: float = 0.0


@dataclass(frozen=True, eq=False)
class Route:
    """A planned route: waypoints from start to goal, or ``None`` with the reason.

    Attributes
    ----------
    waypoints : ndarray, shape (r, n), or None
    clearance : float
        Clearance level (Z-gauge) the route was planned with.
    iterations : int
        Planner iterations used in the successful attempt (all attempts when failed).
    time_s : float
        Planning time (child processes and grid search).
    planner : str
        ``"ompl"`` or ``"grid"`` (:func:`grid_route`); empty when there is no route.
    """

    waypoints: FloatArray | None
    clearance: float
    iterations: int
    time_s: float = 0.0
    planner: str = ""


def segment_clear(a: FloatArray, b: FloatArray, H: FloatArray, bvec: FloatArray, starts: FloatArray,
                  tol: float = 1e-9) -> bool:
    """Whether the segment ``[a, b]`` misses the interior of every set ``{H_g x < b_g}`` (Cyrus-Beck clipping).

    For each set, the parameters ``t in [0, 1]`` with ``H_r (a + t (b - a)) < b_r``
    for all its rows form one interval; the segment is clear when every
    interval is empty. Exact, and vectorised over all rows of all sets.
    """
    if starts.size == 0:
        return True
    # Called for every motion OMPL checks: few numpy calls (no errstate, method forms), same arithmetic.
    return _clipped_clear(bvec - H @ a, H @ (b - a), starts, tol)


def _deep_midpoint(v1: FloatArray, v2: FloatArray, starts: FloatArray, tol: float) -> bool:
    """Whether the midpoint of a segment lies deep inside one of the sets: then :func:`segment_clear` is False.

    ``v1``, ``v2`` are the rows ``H x - b`` at the segment's ends. Rows are affine, so the midpoint's rows
    are ``(v1 + v2) / 2``. When every row of one set is below ``-mu`` there, with ``mu`` above ``1e-7`` and
    above ``10 tol D`` (``D = max |v2 - v1|``, the rows' change along the segment), each row keeps the
    segment inside for ``|t - 1/2| < mu / D``, so the clipping interval of that set is longer than ``tol``
    and the clipping test finds the segment blocked. Most motions that RRT* proposes and the clipping test
    refuses are caught so, several times faster (measured on 40 grid16 routes: 24,000 of 31,900); False
    says nothing, and the exact test decides.
    """
    low = np.minimum.reduce(np.maximum.reduceat(v1 + v2, starts))  # twice the deepest set's largest row
    return bool(low < -2e-7 and -low > 20.0 * tol * np.maximum.reduce(np.abs(v2 - v1)))


def _clipped_clear(num: FloatArray, den: FloatArray, starts: FloatArray, tol: float) -> bool:
    """The clipping test of :func:`segment_clear` on ``num = b - H a``, ``den = H (b - a)``.

    One segment (vectors over the rows) or several (columns, one per segment): every interval empty.
    """
    neg, pos = den < -1e-15, den > 1e-15
    t = np.divide(num, den, out=np.zeros_like(num), where=neg | pos)
    lo = np.where(neg, t, -np.inf)
    lo[~(neg | pos) & (num <= tol)] = np.inf  # parallel row with a outside
    hi = np.where(pos, t, np.inf)
    t_lo = np.maximum.reduceat(lo, starts, axis=0)
    t_hi = np.minimum.reduceat(hi, starts, axis=0)
    return bool((np.minimum(t_hi, 1.0) - np.maximum(t_lo, 0.0) <= tol).all())


#: OMPL attempts per clearance level: (planner, iteration budget in units of planner_iterations).
#: The scenario's planner first; then RRT-Connect with a budget four times larger.
ATTEMPTS = ((None, 20), ("rrtconnect", 80))


def plan_one(ob, og, job: RouteJob, settings: AbstractionSettings, level: int):  # pragma: no cover - planner child
    """One clearance level of ``job`` with OMPL: ``(waypoints or None, clearance, iterations)``.

    The scenario's planner with its budget first (RRT* in rounds of
    ``planner_iterations`` until it has a path, at most 20 rounds; RRT and
    RRT-Connect until their first exact solution, at most 20 times
    ``planner_iterations``), then RRT-Connect with four times that budget.
    """
    n = job.start.size
    total_iterations = 0
    c = job.clearances[level]
    H, b, starts, Ho, bo = job.sets[level]
    tol = 1e-9

    bo_tol = bo + tol

    def point_rows(x: FloatArray) -> tuple[bool, FloatArray | None, FloatArray | None]:
        """Whether ``x`` is valid, its rows ``H x - b`` and which are above ``tol`` (None without blocking sets)."""
        # ufunc reductions called directly: ndarray.any() and .all() go through a Python wrapper each, about
        # a microsecond a call, and these run for every state the planner samples.
        outside = np.logical_or.reduce(Ho @ x > bo_tol)
        if starts.size == 0:
            return not outside, None, None
        v = H @ x - b
        if outside:
            return False, v, v > tol
        # Inside a grown blocking set when every row of that set is strictly negative.
        return bool(np.minimum.reduce(np.maximum.reduceat(v, starts)) >= -tol), v, v > tol

    def valid_point(x: FloatArray) -> bool:
        return point_rows(x)[0]

    if not (valid_point(job.start) and valid_point(job.goal)):
        return None, float(c), 0
    # A state's coordinates as a tuple (the cache key): itemgetter indexes the state as the generator
    # tuple(s[i] for i in range(n)) did, in a fifth of its time (about 180,000 keys for 40 grid16 routes).
    key_of = operator.itemgetter(*range(n)) if n > 1 else (lambda s: (s[0],))
    for name, rounds in ATTEMPTS:
        name = name or settings.planner
        space = ob.RealVectorStateSpace(n)
        bounds = ob.RealVectorBounds(n)
        for i in range(n):
            bounds.setLow(i, float(job.lo[i]))
            bounds.setHigh(i, float(job.hi[i]))
        space.setBounds(bounds)
        si = ob.SpaceInformation(space)

        # Every state and motion RRT* and the simplifier check is a Python call (measured on the 16-region
        # map: nearly all of a plan's time), and RRT* asks about the same tree states again and again. So a
        # state's answer and its rows H x - b are remembered per exact coordinates; and a motion whose two
        # ends lie beyond one facet of every blocking set (both rows of that facet positive) misses them
        # all, which is what segment_clear would find (each such row's interval is empty), without it.
        points: dict[tuple, tuple[bool, FloatArray | None, FloatArray | None]] = {}

        def rows_at(key: tuple) -> tuple[bool, FloatArray | None, FloatArray | None]:
            got = points.get(key)
            if got is None:
                got = points[key] = point_rows(np.array(key))
            return got

        class Motion(ob.MotionValidator):
            # Exact segment test instead of OMPL's sampling along the segment: one numpy
            # call per motion, and no corner of an inflated obstacle is ever cut.
            def checkMotion(self, s1, s2) -> bool:
                k1, k2 = key_of(s1), key_of(s2)
                ok2, v2, out2 = rows_at(k2)
                if not ok2:
                    return False
                if v2 is None:
                    return True
                _, v1, out1 = rows_at(k1)
                if np.logical_and.reduce(np.logical_or.reduceat(out1 & out2, starts)):
                    return True
                if _deep_midpoint(v1, v2, starts, tol):
                    return False
                return segment_clear(np.array(k1), np.array(k2), H, b, starts)

        si.setStateValidityChecker(lambda state: rows_at(key_of(state))[0])
        motion = Motion(si)
        si.setMotionValidator(motion)
        si.setup()
        s, g = space.allocState(), space.allocState()
        for i in range(n):
            s[i] = float(job.start[i])
            g[i] = float(job.goal[i])
        pdef = ob.ProblemDefinition(si)
        pdef.setStartAndGoalStates(s, g)
        planner = {"rrtconnect": og.RRTConnect, "rrt": og.RRT, "rrtstar": og.RRTstar}[name](si)
        planner.setProblemDefinition(pdef)
        planner.setup()
        count = [0]
        anytime = name == "rrtstar"
        budget = rounds * settings.planner_iterations
        limit = [settings.planner_iterations if anytime else budget]

        def stop(count=count, pdef=pdef, limit=limit, anytime=anytime) -> bool:
            count[0] += 1
            return count[0] > limit[0] or (not anytime and pdef.hasExactSolution())

        planner.solve(ob.PlannerTerminationCondition(stop))
        # RRT* reports its path only when solve() returns: run it in rounds of
        # planner_iterations (each round continues the same tree) until it has one.
        while anytime and not pdef.hasExactSolution() and limit[0] < budget:
            limit[0] += settings.planner_iterations
            planner.solve(ob.PlannerTerminationCondition(stop))
        total_iterations += count[0]
        if not pdef.hasExactSolution():
            continue
        path = pdef.getSolutionPath()
        og.PathSimplifier(si).simplifyMax(path)
        W = np.array([[path.getState(k)[i] for i in range(n)] for k in range(path.getStateCount())])
        W[0], W[-1] = job.start, job.goal
        return W.tolist(), float(c), int(total_iterations)
    return None, float(c), int(total_iterations)


def grid_route(job: RouteJob, level: int, grid: "ClearanceGrid", keep: Sequence[int]) -> FloatArray | None:
    """A route at clearance level ``level`` by a shortest path on the clearance grid, or ``None``.

    The fallback when OMPL finds nothing (a narrow passage that random sampling
    misses within its budget). Cells whose grid clearance (a lower bound) is at
    least the level plus half a grid cell are joined to their neighbours (8 in the
    plane, the 2n faces otherwise) with Euclidean edge lengths; Dijkstra
    (``scipy.sparse.csgraph``) from the cell nearest the start to the cell nearest
    the goal; the cell path is shortened greedily (from each kept point, the
    farthest later point whose segment is clear) and every segment of the result
    is checked exactly (:func:`segment_clear` against the inflated sets, and the
    shrunk outer polytope), so the route is valid whatever the grid's accuracy.
    Complete up to the grid's resolution: a passage at least two cells wider than
    the tubes it must carry is found.
    """
    from scipy.sparse import csgraph

    c = job.clearances[level]
    H, b, starts, Ho, bo = job.sets[level]
    clear = grid.clearance_for(keep)
    ok = clear >= c + 0.5 * grid.cell_gauge
    flat = ok.reshape(-1)
    shape = ok.shape
    n = len(shape)
    idx = np.flatnonzero(flat)
    if idx.size == 0:
        return None
    coords = np.stack(np.unravel_index(idx, shape), axis=1)
    pos = grid.lo + coords * grid.step
    # Nearest usable cells to start and goal whose connecting segment is exactly clear.

    def anchor(x: FloatArray) -> int | None:
        order = np.argsort(np.linalg.norm(pos - x, axis=1), kind="stable")[:64]
        for k in order:
            if _segment_ok(x, pos[k], H, b, starts, Ho, bo):
                return int(k)
        return None

    a_s, a_g = anchor(job.start), anchor(job.goal)
    if a_s is None or a_g is None:
        return None
    lookup = np.full(flat.size, -1, dtype=np.int64)
    lookup[idx] = np.arange(idx.size)
    if n == 2:
        offsets = [np.array(o) for o in ((0, 1), (1, 0), (1, 1), (1, -1))]
    else:
        offsets = [np.eye(n, dtype=int)[d] for d in range(n)]
    rows, cols, w = [], [], []
    for o in offsets:
        nb = coords + o
        inside = np.all((nb >= 0) & (nb < np.array(shape)), axis=1)
        lin = np.ravel_multi_index(nb[inside].T, shape)
        tgt = lookup[lin]
        good = tgt >= 0
        src = np.flatnonzero(inside)[good]
        rows.append(src)
        cols.append(tgt[good])
        w.append(np.full(src.size, float(np.linalg.norm(o * grid.step))))
    G = sparse.csr_matrix((np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(idx.size, idx.size))
    dist, pred = csgraph.dijkstra(G, directed=False, indices=a_s, return_predecessors=True)
    if not np.isfinite(dist[a_g]):
        return None
    chain = [a_g]
    while chain[-1] != a_s:
        chain.append(int(pred[chain[-1]]))
    pts = np.vstack([job.start, pos[chain[::-1]], job.goal])
    # Greedy shortcut with exact segment checks.
    out = [pts[0]]
    k = 0
    while k < len(pts) - 1:
        nxt = k + 1
        for t in range(len(pts) - 1, k + 1, -1):
            if _segment_ok(pts[k], pts[t], H, b, starts, Ho, bo):
                nxt = t
                break
        if not _segment_ok(pts[k], pts[nxt], H, b, starts, Ho, bo):
            return None
        out.append(pts[nxt])
        k = nxt
    return np.array(out)


def polyline_clear(P: FloatArray, H: FloatArray, bvec: FloatArray, starts: FloatArray, Ho: FloatArray,
                   bo: FloatArray, tol: float = 1e-9) -> bool:
    """Whether every segment ``[P_k, P_{k+1}]`` passes :func:`_segment_ok`: all segments in one pass.

    :func:`segment_clear`'s clipping with the segments as columns (a route of a few hundred points cost a
    few hundred calls of a dozen numpy operations each, measured on the 16-region map).
    """
    P = np.asarray(P, dtype=float)
    if np.any(P @ Ho.T > bo[None, :] + tol):  # the shrunk outer polytope is convex: its points suffice
        return False
    if starts.size == 0 or P.shape[0] < 2:
        return True
    a, d = P[:-1], np.diff(P, axis=0)
    return _clipped_clear(bvec[:, None] - H @ a.T, H @ d.T, starts, tol)  # (rows, segments)


def straight_clear(job: RouteJob, level: int) -> bool:
    """Whether the straight segment from start to goal keeps the clearance of ``level`` (exact test)."""
    return _segment_ok(job.start, job.goal, *job.sets[level])


def _segment_ok(a: FloatArray, b_: FloatArray, H, b, starts, Ho, bo, tol: float = 1e-9) -> bool:
    # The shrunk outer polytope is convex: both ends inside means the segment is.
    if np.any(Ho @ a > bo + tol) or np.any(Ho @ b_ > bo + tol):
        return False
    return segment_clear(a, b_, H, b, starts)


def route_job(free: FreeSpace, start: FloatArray, goal: FloatArray, bottleneck: float, cell_gauge: float,
              least: float = 0.0) -> RouteJob:
    """The route query from ``start`` to ``goal`` in ``free``, with its ladder of clearance levels.

    The first level is 80 % of the grid's bottleneck clearance less half a grid
    cell (the grid's estimate may be off by that much); then half of it; then
    ``least``, the least clearance any tube needs: every tube after the first
    holds the image of its predecessor plus W, so it is at least ``e_1 =
    min{e : W fits in e Z}`` wide (:mod:`~ncs_ltl.abstraction.costs`), and a
    route that comes closer than that to a blocking set carries no tubes
    (measured on the 16-region map: every pair tried on the old last level,
    no clearance at all, ended "LP infeasible"). Levels at or below ``least``
    are dropped.
    """
    V = free.outer.vertices
    lo, hi = V.min(axis=0), V.max(axis=0)
    first = max(0.8 * (bottleneck - 0.5 * cell_gauge), 0.0)
    least = max(float(least), 0.0)
    ladder = [c for c in (first, 0.5 * first) if c > least] + [least]
    levels = tuple(dict.fromkeys(round(c, 12) for c in ladder))
    return RouteJob(start, goal, lo, hi, levels, tuple(free.inflated(c) for c in levels), float(bottleneck))


# ---------------------------------------------------------------- nominal trajectory (OSQP)
@dataclass(frozen=True, eq=False)
class Nominal:
    """A dynamically feasible nominal trajectory.

    Attributes
    ----------
    centers : ndarray, shape (L+1, n)
        ``xhat_0 .. xhat_L``: forward simulation of ``inputs`` from ``xhat_0``
        (``xhat_L`` equals the goal to the QP's tolerance).
    inputs : ndarray, shape (L, m)
        ``uhat_0 .. uhat_{L-1}`` in ``speed_fraction * U``.
    reference : ndarray, shape (L+1, n)
        The time-parametrised route the QP tracked.
    """

    centers: FloatArray
    inputs: FloatArray
    reference: FloatArray

    @property
    def L(self) -> int:
        return int(self.inputs.shape[0])


def route_length(route: FloatArray) -> float:
    """Euclidean length of a polyline, shape (r, n)."""
    return float(np.linalg.norm(np.diff(route, axis=0), axis=1).sum())


#: Fraction of the horizon spent accelerating (and again decelerating) in the reference.
RAMP_FRACTION = 0.2


def reference_points(route: FloatArray, L: int) -> FloatArray:
    """``L + 1`` points along ``route`` with a trapezoidal speed profile, at rest at both ends.

    The speed ramps up linearly over the first ``RAMP_FRACTION`` of the steps,
    cruises, and ramps down over the last ``RAMP_FRACTION``; the peak speed is
    ``S / ((1 - RAMP_FRACTION) L)`` per step for a route of length ``S``.
    """
    seg = np.linalg.norm(np.diff(route, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    S = cum[-1]
    if S <= 0:
        return np.repeat(route[:1], L + 1, axis=0)
    r = RAMP_FRACTION
    tau = np.arange(L + 1) / L
    # Normalised arc length of the trapezoid: quadratic, linear, quadratic; s(0) = 0, s(1) = 1.
    s = np.where(tau < r, tau ** 2 / (2 * r),
                 np.where(tau <= 1 - r, tau - r / 2, 1 - r - (1 - tau) ** 2 / (2 * r)))
    s = S * s / (1 - r)
    return np.column_stack([np.interp(s, cum, route[:, i]) for i in range(route.shape[1])])


def auto_speed(model: LTIModel, U: Polytope, speed_fraction: float) -> float:
    """The automatic base speed (state units per step): ``speed_fraction / 4`` of the per-step reach of the input.

    The reach is the mean of the support of ``B U`` along the 2n axis directions
    (the rest of the nominal's share of the input is left to the drift ``A x``).
    The automatic pace of the build tries multiples of it.
    """
    n = model.n
    dirs = np.vstack([np.eye(n), -np.eye(n)])
    reach = float(np.mean(U.support(dirs @ model.B)))
    return max(0.25 * speed_fraction * reach, 1e-9)


def steps_for(route: FloatArray, model: LTIModel, U: Polytope, speed_fraction: float, slowdown: float = 1.0,
              speed: float = 0.0) -> int:
    """Horizon ``L`` for a route from the nominal's peak speed.

    The peak speed is ``speed`` (state units per step) when positive; otherwise
    :func:`auto_speed` (a slow nominal leaves the vertex inputs room to keep the
    tubes large). It is divided by ``slowdown``.
    """
    v_peak = (speed if speed > 0 else auto_speed(model, U, speed_fraction)) / slowdown
    steps = route_length(route) / ((1 - RAMP_FRACTION) * v_peak)
    if not steps <= MAX_TRANSITION_STEPS:  # checked before any (L+1) x n array of the nominal is allocated
        raise ResourceLimitError(f"transition: the nominal would need {steps:.3g} steps, more than the "
                                 f"{MAX_TRANSITION_STEPS} allowed (ncs_ltl.limits.MAX_TRANSITION_STEPS)")
    return max(int(math.ceil(steps)), 2)


def nominal_trajectory(
    model: LTIModel,
    U: Polytope,
    free: FreeSpace,
    route: FloatArray,
    start: FloatArray,
    goal: FloatArray,
    L: int,
    speed_fraction: float,
    corridor: float = 0.5,
    separating: bool = False,
    feasibility_only: bool = False,
    report: dict | None = None,
    lp_first: bool = False,
    ends: Sequence[str] = ("start", "goal"),
    probe: bool = False,
) -> Nominal | bool | None:
    r"""Feasible nominal trajectory along ``route`` by one QP on OSQP, or ``None`` if infeasible.

    .. math::

        \min_{x, u}\ \sum_{k=0}^{L} \|x_k - r_k\|^2 + \rho \sum_{k} \|u_{k+1} - u_k\|^2
        + \rho_0 \sum_k \|u_k\|^2

        \text{s.t. } x_0 = \text{start},\ x_L = \text{goal},\ x_{k+1} = A x_k + B u_k,\
        H_U u_k \le f\, b_U,\ H_z (x_k - r_k) \le \theta\, \bar\varepsilon(r_k)\ (0 < k < L)

    with ``r_k`` the route's reference points, ``f = speed_fraction`` and
    ``theta = corridor``: every ``x_k`` stays within a fraction of its reference
    point's clearance, so ``x_k`` is in ``X_ij`` with clearance at least
    ``(1 - theta) eps_bar(r_k)``.

    With ``separating=True`` the corridor is replaced by one half-space per
    blocking set and step, which keeps ``x_k`` at least ``(1 - theta)`` of
    ``r_k``'s own distance to that set on the far side of a separating
    hyperplane (:func:`separating_rows`): the same clearance guarantee, a larger
    feasible set. A second-order system needs it: its route holds the velocity
    at 0 while the nominal must move, and the Z-gauge ball around ``r_k``
    bounds the velocity, whereas a half-space separating the position from an
    obstacle (which spans every velocity) does not. The builder tries it when
    the plain corridor is infeasible.

    Before any QP, the first and the last :data:`END_STEPS` steps (of the
    ``ends`` named) are tested alone (:func:`_end_feasible`, an LP of a few
    dozen variables each): a nominal that cannot leave its start, or reach its
    goal, within the corridor is refused at once, and ``report["end"]`` (when
    ``report`` is given) says which end, ``"start"`` or ``"goal"``. With ``lp_first`` the LPs that decide
    feasibility come before any OSQP run (for an instance that is likely
    infeasible: the builder's separating-plane retry). With ``probe`` (a
    speed the automatic pace only tries) the coarse LP relaxation comes before
    OSQP, and OSQP's own certificate of primal infeasibility is taken as it is,
    without the LPs that would confirm it.
    """
    import osqp

    A, B = model.A, model.B
    n, m = model.n, model.m
    ref = reference_points(route, L)
    ref[0], ref[-1] = start, goal
    Hz = gauge_matrix(free.Z)
    clear = np.maximum(free.clearance(ref), 0.0)

    nx, nu = (L + 1) * n, L * m
    N = nx + nu
    # Cost 1/2 z' P z + q' z: P = diag(2 I, 2 (rho D'D + rho0 I)), D the first difference of the inputs.
    # Every matrix is assembled from index arithmetic into one COO matrix: a chain of sparse products
    # (kron, hstack) cost several times the solve on short transitions.
    rho, rho0 = 1e-2, 1e-4
    P = _nominal_cost(L, n, m, rho, rho0)
    q = np.concatenate([-2 * ref.reshape(-1), np.zeros(nu)])
    coo = _Coo()
    # Dynamics, rows k n + a: x_{k+1} - A x_k - B u_k = 0.
    k_, a_ = np.divmod(np.arange(L * n), n)
    coo.add(k_ * n + a_, (k_ + 1) * n + a_, np.ones(L * n))
    coo.add(np.repeat(k_ * n + a_, n), (k_[:, None] * n + np.arange(n)[None, :]).reshape(-1),
            -np.tile(A.reshape(-1), L))
    coo.add(np.repeat(k_ * n + a_, m), nx + (k_[:, None] * m + np.arange(m)[None, :]).reshape(-1),
            -np.tile(B.reshape(-1), L))
    # Endpoints x_0 = start, x_L = goal.
    coo.add(L * n + np.arange(n), np.arange(n), np.ones(n))
    coo.add(L * n + n + np.arange(n), L * n + np.arange(n), np.ones(n))
    n_eq = L * n + 2 * n
    # Inputs in f U.
    ku = U.H.shape[0]
    k_, r_ = np.divmod(np.arange(L * ku), ku)
    coo.add(n_eq + np.repeat(k_ * ku + r_, m), nx + (k_[:, None] * m + np.arange(m)[None, :]).reshape(-1),
            np.tile(U.H.reshape(-1), L))
    u_hi = np.tile(speed_fraction * U.b, L)
    # Corridor around interior reference points (over the states only).
    inner = np.arange(1, L)
    qz = Hz.shape[0]
    if corridor == np.inf:  # the diagnosis of nominal_failure: no corridor at all
        A_cx, c_hi = sparse.csr_matrix((0, nx)), np.zeros(0)
    elif separating:
        A_cx, c_hi = separating_rows(free, ref, inner, 1.0 - corridor)
    else:
        cr = np.arange(inner.size * qz)
        k_, r_ = inner[cr // qz], cr % qz
        A_cx = sparse.csr_matrix((np.tile(Hz.reshape(-1), inner.size),
                                  (np.repeat(cr, n), (k_[:, None] * n + np.arange(n)[None, :]).reshape(-1))),
                                 shape=(cr.size, nx))
        c_hi = (ref[inner] @ Hz.T + corridor * clear[inner, None]).reshape(-1)
    if L > 2 * END_STEPS and corridor != np.inf:
        for end, (k0, k1) in (("start", (0, END_STEPS)), ("goal", (L - END_STEPS, L))):
            point = start if k0 == 0 else goal
            if end in ends and not _end_feasible(A, B, U, speed_fraction, L, k0, k1, point, A_cx, c_hi):
                if report is not None:
                    report["end"] = end
                return None
    cx = A_cx.tocoo()
    coo.add(n_eq + L * ku + cx.row, cx.col, cx.data)
    Acon = coo.csc((n_eq + L * ku + c_hi.size, N))
    lo = np.concatenate([np.zeros(L * n), start, goal, np.full(u_hi.size, -np.inf), np.full(c_hi.size, -np.inf)])
    hi = np.concatenate([np.zeros(L * n), start, goal, u_hi, c_hi])
    solved = (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE)

    def run_osqp(max_iter: int):
        solver = osqp.OSQP()
        # 1e-5 with polishing: the states are simulated from the inputs anyway, and the goal is met to
        # about 1e-6 (measured on the example; 1e-6 took twice the iterations).
        solver.setup(P, q, Acon, lo, hi, verbose=False, eps_abs=1e-5, eps_rel=1e-5, max_iter=max_iter,
                     polishing=True, scaling=10)
        return solver.solve(raise_error=False)

    # OSQP solves a feasible instance in a few hundred iterations (measured: 4 ms for L = 250) but
    # proves infeasibility only slowly (0.9 s at its cap for L = 1000). So: a short OSQP run first;
    # if it does not solve, LPs on HiGHS decide feasibility (the constraints are linear), a coarse
    # relaxation first (every K-th step, :func:`_coarse_feasible`: infeasible there means
    # infeasible here), then the full one; only a feasible instance gets OSQP's full budget.
    def coarse() -> bool:
        return _coarse_feasible(A, B, U, speed_fraction, L, start, goal, A_cx, c_hi, Hz)

    # A probe (a speed the automatic pace only tries) asks the coarse relaxation first: OSQP's
    # certificate of infeasibility took 140 ms a probe on the 16-region map at the automatic pace
    # (1,395 of them, 195 s of a 260 s one-worker build). A probe the relaxation lets through gets the
    # same short OSQP run as before, so its nominal is the one it was. (The full LP as well, before
    # every probe or before those with separating planes, made open_example's build slower: proving
    # a large instance feasible, or infeasible, costs it more than OSQP.)
    early = probe and not (feasibility_only or lp_first)
    if early and not coarse():
        return None
    res = None if (feasibility_only or lp_first) else run_osqp(QUICK_ITERATIONS)
    if probe and res is not None and res.info.status_val == osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE:
        return None
    if res is None or res.info.status_val not in solved:
        if not early and not coarse():
            return None
        if feasible(Acon, lo, hi) is not True:
            return None
        if feasibility_only:
            return True
        res = run_osqp(40000)
        if res.info.status_val not in solved:
            return None
    z = np.asarray(res.x, dtype=float)
    if not np.all(np.isfinite(z)):
        return None
    u = z[nx:].reshape(L, m)
    # Clip to f U (OSQP meets constraints to its tolerance) by scaling each input back into the set.
    scale = np.max(u @ U.H.T / (speed_fraction * U.b)[None, :], axis=1)
    u = u / np.maximum(scale, 1.0)[:, None]
    x = np.empty((L + 1, n))
    x[0] = start
    for k in range(L):  # the recursion is inherently sequential
        x[k + 1] = A @ x[k] + B @ u[k]
    return Nominal(centers=x, inputs=u, reference=ref)


class _Coo:
    """Triplets of a sparse matrix, gathered block by block and assembled once."""

    def __init__(self) -> None:
        self.rows: list[np.ndarray] = []
        self.cols: list[np.ndarray] = []
        self.vals: list[np.ndarray] = []

    def add(self, rows, cols, vals) -> None:
        self.rows.append(np.asarray(rows, dtype=np.int64))
        self.cols.append(np.asarray(cols, dtype=np.int64))
        self.vals.append(np.asarray(vals, dtype=float))

    def csc(self, shape: tuple[int, int]) -> sparse.csc_matrix:
        if not self.rows:
            return sparse.csc_matrix(shape)
        return sparse.csc_matrix((np.concatenate(self.vals), (np.concatenate(self.rows), np.concatenate(self.cols))),
                                 shape=shape)


def _nominal_cost(L: int, n: int, m: int, rho: float, rho0: float) -> sparse.csc_matrix:
    """``P = diag(2 I_{(L+1) n}, 2 (rho D'D + rho0 I_{L m}))`` with ``D`` the first difference of the inputs."""
    nx, nu = (L + 1) * n, L * m
    coo = _Coo()
    coo.add(np.arange(nx), np.arange(nx), np.full(nx, 2.0))
    k = np.arange(L)
    deg = np.where((k == 0) | (k == L - 1), 1.0, 2.0) if L > 1 else np.zeros(L)  # diagonal of D'D per input
    diag = 2 * (rho * np.repeat(deg, m) + rho0)
    coo.add(nx + np.arange(nu), nx + np.arange(nu), diag)
    if L > 1:
        i = nx + np.arange((L - 1) * m)
        coo.add(i, i + m, np.full(i.size, -2 * rho))
        coo.add(i + m, i, np.full(i.size, -2 * rho))
    return coo.csc((nx + nu, nx + nu))


#: OSQP iterations of the first, short run of the nominal QP.
QUICK_ITERATIONS = 4000
#: Steps at each end of a nominal tested alone before its QP (:func:`_end_feasible`).
END_STEPS = 30


def _end_feasible(A: FloatArray, B: FloatArray, U: Polytope, f: float, L: int, k0: int, k1: int,
                  fixed: FloatArray, corridor: sparse.csr_matrix, c_hi: FloatArray) -> bool:
    """Whether the steps ``k0 .. k1`` of the nominal alone admit states and inputs in ``f U`` in the corridor.

    The start is fixed when ``k0 = 0``, else the goal at ``k1 = L``; the corridor rows are those of the
    steps ``k0 .. k1``.

    A relaxation (the other steps' constraints dropped): False proves the whole
    nominal infeasible. On the 16-region map it decides most infeasible pairs,
    whose drift at an end exceeds the nominal's share of U, in about a
    millisecond (the full problem needs an OSQP run and two LPs).
    """
    n, m = B.shape
    K = k1 - k0
    nx = (K + 1) * n
    coo = _Coo()
    k_, a_ = np.divmod(np.arange(K * n), n)  # rows k n + a: x_{k+1} - A x_k - B u_k = 0 (local steps)
    coo.add(k_ * n + a_, (k_ + 1) * n + a_, np.ones(K * n))
    coo.add(np.repeat(k_ * n + a_, n), (k_[:, None] * n + np.arange(n)[None, :]).reshape(-1),
            -np.tile(A.reshape(-1), K))
    coo.add(np.repeat(k_ * n + a_, m), nx + (k_[:, None] * m + np.arange(m)[None, :]).reshape(-1),
            -np.tile(B.reshape(-1), K))
    at = 0 if k0 == 0 else K
    coo.add(K * n + np.arange(n), at * n + np.arange(n), np.ones(n))
    ku = U.H.shape[0]
    k_, r_ = np.divmod(np.arange(K * ku), ku)
    base = K * n + n
    coo.add(base + np.repeat(k_ * ku + r_, m), nx + (k_[:, None] * m + np.arange(m)[None, :]).reshape(-1),
            np.tile(U.H.reshape(-1), K))
    base += K * ku
    C = corridor.tocsr()[:, k0 * n:(k1 + 1) * n]  # rows of other steps become empty
    keep = np.flatnonzero(np.diff(C.indptr) > 0)
    Ck = C[keep].tocoo()
    coo.add(base + Ck.row, Ck.col, Ck.data)
    A_all = coo.csc((base + keep.size, nx + K * m))
    lo = np.concatenate([np.zeros(K * n), fixed, np.full(K * ku + keep.size, -np.inf)])
    hi = np.concatenate([np.zeros(K * n), fixed, np.tile(f * U.b, K), c_hi[keep]])
    return feasible(A_all, lo, hi) is not False


#: Steps of the coarse relaxation of the nominal's feasibility (about this many coarse steps).
COARSE_STEPS = 40


def _coarse_feasible(A: FloatArray, B: FloatArray, U: Polytope, f: float, L: int, start: FloatArray,
                     goal: FloatArray, corridor: sparse.csr_matrix, c_hi: FloatArray, Hz: FloatArray) -> bool:
    r"""A relaxation of the nominal's constraints on every K-th step; False proves the full problem infeasible.

    With ``K = ceil(L / COARSE_STEPS)`` and coarse steps ``t_0 = 0, K, 2K, .., L``,
    the states ``x_{t_i}`` of any feasible nominal satisfy
    ``x_{t_{i+1}} = A^g x_{t_i} + v_i`` with ``g = t_{i+1} - t_i`` and
    ``v_i = sum_{j<g} A^{g-1-j} B u_{t_i + j}`` in ``P_g = (+)_{j<g} A^j B (f U)``,
    whose support in any direction ``d`` is ``sum_{j<g} f h_U(B' A^j' d)``; keeping
    only the directions ``D`` (the axes and the rows of ``Hz``, both signs) and
    only the corridor rows of the coarse steps enlarges the feasible set. So an
    infeasible coarse LP (a few dozen steps) proves the full one (``L`` steps)
    infeasible, in a fraction of its time.
    """
    n = A.shape[0]
    K = int(math.ceil(L / COARSE_STEPS))
    if K <= 1:
        return True
    T = list(range(0, L, K)) + [L]
    M = len(T) - 1
    gaps = [T[i + 1] - T[i] for i in range(M)]
    D = np.vstack([np.eye(n), -np.eye(n), Hz, -Hz])
    Uv = U.vertices
    power: dict[int, FloatArray] = {}
    supp: dict[int, FloatArray] = {}
    Aj = np.eye(n)
    acc = np.zeros(D.shape[0])
    for j in range(max(gaps)):
        acc = acc + f * ((D @ Aj @ B) @ Uv.T).max(axis=1)  # h_{f U}(B' A^j' d) for every d
        Aj = A @ Aj
        if j + 1 in gaps:
            power[j + 1], supp[j + 1] = Aj.copy(), acc.copy()
    nxc, nv = (M + 1) * n, M * n
    eye = sparse.eye(n, format="csr")
    # Rows i*n..(i+1)*n-1: -A^g x_i + x_{i+1} - v_i = 0, assembled as one COO matrix.
    r0 = np.arange(M)[:, None, None] * n + np.arange(n)[None, :, None]  # (M, n, 1) row of each block row
    Ablk = np.stack([-power[g] for g in gaps])  # (M, n, n)
    rr = np.concatenate([np.broadcast_to(r0, (M, n, n)).reshape(-1), np.arange(M * n), np.arange(M * n)])
    cc = np.concatenate([(np.arange(M)[:, None, None] * n + np.arange(n)[None, None, :]).repeat(n, axis=1).reshape(-1),
                         n + np.arange(M * n), nxc + np.arange(M * n)])
    vv = np.concatenate([Ablk.reshape(-1), np.ones(M * n), -np.ones(M * n)])
    rows = [sparse.csr_matrix((vv, (rr, cc)), shape=(M * n, nxc + nv))]
    E0 = sparse.hstack([eye, sparse.csr_matrix((n, nxc + nv - n))])
    EL = sparse.hstack([sparse.csr_matrix((n, nxc - n)), eye, sparse.csr_matrix((n, nv))])
    A_eq = sparse.vstack(rows + [E0, EL], format="csr")
    b_eq = np.concatenate([np.zeros(M * n), start, goal])
    A_v = sparse.hstack([sparse.csr_matrix((M * D.shape[0], nxc)), sparse.kron(sparse.eye(M), sparse.csr_matrix(D))])
    b_v = np.concatenate([supp[g] for g in gaps])
    # Corridor rows of the coarse interior steps, their columns moved to the coarse states.
    C = corridor.tocsr()
    nz = C.indptr[1:] > C.indptr[:-1]
    step_of_row = np.full(C.shape[0], -1)
    step_of_row[nz] = C.indices[C.indptr[:-1][nz]] // n
    coarse_index = {t: i for i, t in enumerate(T)}
    keep = np.array([t in coarse_index and 0 < t < L for t in step_of_row], dtype=bool)
    blocks = [A_v]
    rhs = [b_v]
    if np.any(keep):
        Ck = C[keep].tocoo()
        cols = np.array([coarse_index[c // n] * n + c % n for c in Ck.col])
        blocks.append(sparse.csr_matrix((Ck.data, (Ck.row, cols)), shape=(int(keep.sum()), nxc + nv)))
        rhs.append(c_hi[keep])
    A_ub = sparse.vstack(blocks, format="csr")
    b_ub = np.concatenate(rhs)
    return feasible(sparse.vstack([A_eq, A_ub], format="csc"), np.concatenate([b_eq, np.full(b_ub.size, -np.inf)]),
                    np.concatenate([b_eq, b_ub])) is not False


def separating_rows(free: FreeSpace, ref: FloatArray, steps: NDArray[np.int64], keep: float
                    ) -> tuple[sparse.csr_matrix, FloatArray]:
    """Half-spaces ``a . x_k <= beta`` that keep each ``x_k`` (``k`` in ``steps``) clear of each blocking set.

    For a blocking polytope ``P`` at distance ``d`` (Z-gauge) from ``r_k``, the
    separating axis achieving ``d`` (a facet normal of ``P``, or of ``Z``;
    :func:`~ncs_ltl.geometry.distance_to_blocking`) gives the half-space on whose
    far side ``x_k + keep * d * Z`` stays; for the outer polytope, each facet keeps
    ``x_k + keep * d_out * Z`` inside. Returns the rows over the stacked states
    ``x_0 .. x_L`` and their right-hand sides.
    """
    Z = free.Z
    Hz = gauge_matrix(Z)
    n = ref.shape[1]
    R = ref[steps]
    r_idx, c_idx, vals, rhs = [], [], [], []
    row = 0

    def add(k_steps: NDArray[np.int64], A_rows: FloatArray, b_rows: FloatArray) -> None:
        nonlocal row
        cnt = k_steps.size
        r_idx.append(np.repeat(np.arange(row, row + cnt), n))
        c_idx.append((k_steps[:, None] * n + np.arange(n)[None, :]).reshape(-1))
        vals.append(A_rows.reshape(-1))
        rhs.append(b_rows)
        row += cnt

    for P in free.blocking:
        from_p = (R @ P.H.T - P.b[None, :]) / Z.support(-P.H)[None, :]  # (K, kp)
        from_z = -(R @ Hz.T) - P.support(-Hz)[None, :]  # (K, q)
        ip, iz = from_p.argmax(axis=1), from_z.argmax(axis=1)
        dp, dz = from_p.max(axis=1), from_z.max(axis=1)
        use_p = dp >= dz
        d = np.maximum(np.maximum(dp, dz), 0.0)
        k1 = steps[use_p]
        # -H_i x <= -b_i - keep d h_Z(-H_i)
        a1 = -P.H[ip[use_p]]
        b1 = -P.b[ip[use_p]] - keep * d[use_p] * Z.support(-P.H)[ip[use_p]]
        add(k1, a1, b1)
        k2 = steps[~use_p]
        # Hz_k x <= -h_P(-Hz_k) - keep d
        a2 = Hz[iz[~use_p]]
        b2 = -P.support(-Hz)[iz[~use_p]] - keep * d[~use_p]
        add(k2, a2, b2)
    Ho, bo = free.outer.H, free.outer.b
    hz_o = Z.support(Ho)
    d_out = np.maximum(inner_distance(R, Z, free.outer), 0.0)
    for f in range(Ho.shape[0]):
        add(steps, np.broadcast_to(Ho[f], (steps.size, n)), bo[f] - keep * d_out * hz_o[f])
    L1 = ref.shape[0]
    M = sparse.csr_matrix((np.concatenate(vals), (np.concatenate(r_idx), np.concatenate(c_idx))),
                          shape=(row, L1 * n))
    return M, np.concatenate(rhs)


def _joins(model: LTIModel, U: Polytope, start: FloatArray, goal: FloatArray, L: int, fraction: float) -> bool:
    """A certificate that inputs in ``fraction * U`` join ``start`` to ``goal`` in ``L`` steps (False: no verdict).

    The least-norm inputs ``u = G^+ (goal - A^L start)``, with ``G = [A^{L-1} B, ..., A B, B]``, when they
    meet the equation and lie inside ``fraction * U`` with a margin: then the relaxed QP of
    :func:`nominal_failure` is feasible, and its LP need not run. Most failed nominals of a large map fail
    on the corridor alone, where small inputs join the ends (measured on the 16-region map: the diagnosis
    took 3.6 s of a 30 s build on LPs).
    """
    A, B = model.A, model.B
    n, m = model.n, model.m
    blocks = np.empty((L, n, m))
    P = np.array(B, dtype=float)
    for k in range(L - 1, -1, -1):  # blocks[k] = A^(L-1-k) B
        blocks[k] = P
        P = A @ P
    G = blocks.transpose(1, 0, 2).reshape(n, L * m)
    d = np.asarray(goal, dtype=float) - np.linalg.matrix_power(A, L) @ np.asarray(start, dtype=float)
    u = np.linalg.lstsq(G, d, rcond=None)[0]
    if not np.all(np.isfinite(u)) or np.max(np.abs(G @ u - d)) > 1e-9 * max(1.0, float(np.max(np.abs(d)))):
        return False
    return bool(np.max(u.reshape(L, m) @ U.H.T - fraction * U.b[None, :]) < -1e-9)


def nominal_failure(model: LTIModel, U: Polytope, free: FreeSpace, route: FloatArray, start: FloatArray,
                    goal: FloatArray, L: int, speed_fraction: float) -> str:
    """Which bound a failed nominal QP breaks, by relaxing one bound at a time.

    ``"corridor"`` when the QP is feasible without the corridor around the route,
    ``"input bound speed_fraction * U"`` when it needs more than the nominal's
    share of U, else ``"input bound U in L steps"`` (no input sequence in U
    joins start and goal in L steps).
    """
    if _joins(model, U, start, goal, L, speed_fraction) or nominal_trajectory(
            model, U, free, route, start, goal, L, speed_fraction, corridor=np.inf, feasibility_only=True):
        return "corridor: the nominal cannot keep half the route's clearance"
    if _joins(model, U, start, goal, L, 1.0) or nominal_trajectory(
            model, U, free, route, start, goal, L, 1.0, corridor=np.inf, feasibility_only=True):
        return f"input bound speed_fraction * U = {speed_fraction:g} U"
    return f"input bound U: no input sequence joins start and goal in L = {L} steps"


# ---------------------------------------------------------------- centring a route in narrow passages
#: Spacing of the points a route is resampled at before centring, in widths of Z (Z-gauge units).
CENTRE_SPACING = 0.1
#: Most displacement of a point per centring round (Z-gauge units), and the rounds.
CENTRE_STEP = 0.1
CENTRE_ROUNDS = 2
#: Weight of the route's bending (sum of |second differences|, 1-norm) against the clearance gained.
CENTRE_BEND = 1.0


def _distance_pieces(Z: Polytope, P: Polytope) -> tuple[FloatArray, FloatArray]:
    """``(G, g)`` with ``max_r (G_r x - g_r)`` the separating-axis lower bound of the Z-gauge distance to ``P``.

    The same pieces as :func:`~ncs_ltl.geometry.distance_to_blocking` with ``exact=False`` (facets of ``P``,
    then of ``Z``): each is linear, so each bounds the distance from below everywhere.
    """
    Hz = gauge_matrix(Z)
    hz = Z.support(-P.H)
    G = np.vstack([P.H / hz[:, None], -Hz])
    g = np.concatenate([P.b / hz, P.support(-Hz)])
    return G, g


def centre_route(route: FloatArray, free: FreeSpace, enough: float, sets) -> FloatArray:
    """The route moved towards the middle of the passages it crosses, or ``route`` itself.

    A route from OMPL's simplifier (or a grid path after shortcutting) hugs its inflated obstacles, so it
    passes a gap off its middle, and the tubes around it (bounded by ``eps_bar`` of the nominal's
    centres) are smaller there than the gap allows. On the example the direct route R2 -> R3 crossed the
    unit gap between O2 and O1 at clearance 0.37 instead of 0.5: tubes of 0.31 to 0.39, two silent steps,
    where 0.5 allows three.

    The route is resampled at :data:`CENTRE_SPACING`; then, in a few rounds (a sequential LP, on
    HiGHS), each interior point ``q_k = p_k + y_k`` (``|y_k|_inf <= CENTRE_STEP``) maximises
    ``sum_k min(t_k, enough) - CENTRE_BEND * sum_k |q_{k+1} - 2 q_k + q_{k-1}|_1``, where ``t_k`` is
    below the linearisation at ``p_k`` of each blocking set's distance (convex, so its tangent bounds it
    from below: ``t_k`` never overstates the clearance) and below the inner distance to the outer
    polytope's facets (linear), and ``t_k`` keeps at least ``min(clearance(p_k), enough)``. ``enough``
    is the tube size beyond which clearance buys nothing (the one that already fits ``H`` silent
    steps). Every segment of the result is then checked exactly at the route's clearance level
    (``sets``, :meth:`FreeSpace.inflated`); if one fails, the route is returned unchanged.
    """
    from .highs import LP

    R = np.asarray(route, dtype=float)
    Hz = gauge_matrix(free.Z)
    seg = np.max(np.abs(np.diff(R, axis=0) @ Hz.T), axis=1)  # segment lengths in the Z-gauge
    pts = [R[:1]]
    for a, b, s in zip(R[:-1], R[1:], seg):
        k = max(int(math.ceil(s / CENTRE_SPACING)), 1)
        pts.append(a[None, :] + (b - a)[None, :] * (np.arange(1, k + 1) / k)[:, None])
    P = np.vstack(pts)
    K, n = P.shape
    if K < 3:
        return R
    pieces = [_distance_pieces(free.Z, Q) for Q in free.blocking]
    Ho, bo = free.outer.H, free.outer.b
    ho = free.Z.support(Ho)
    inner = np.arange(1, K - 1)
    M = inner.size
    # Variables: y (M n) | t (M) | b (K-2 points' second differences, n each: |.|_1 bounds).
    ny, nt = M * n, M
    nb = M * n
    nvar = ny + nt + nb
    for _ in range(CENTRE_ROUNDS):
        X = P[inner]
        clear = inner_distance(X, free.Z, free.outer)
        rows, cols, vals, rhs = [], [], [], []
        r = 0

        def add(k_idx, coef_y, coef_t, b_rhs):
            # coef_y (cnt, n) on y_k, coef_t (cnt,) on t_k: coef_y . y_k + coef_t t_k <= b_rhs
            nonlocal r
            cnt = k_idx.size
            rr = np.arange(r, r + cnt)
            rows.extend([np.repeat(rr, n), rr])
            cols.extend([(k_idx[:, None] * n + np.arange(n)[None, :]).reshape(-1), ny + k_idx])
            vals.extend([coef_y.reshape(-1), coef_t])
            rhs.append(b_rhs)
            r += cnt

        idx = np.arange(M)
        # Outer facets: t_k <= (bo_f - Ho_f (p_k + y_k)) / ho_f.
        for f in range(Ho.shape[0]):
            add(idx, np.broadcast_to(Ho[f] / ho[f], (M, n)), np.ones(M), (bo[f] - X @ Ho[f]) / ho[f])
        for G, g in pieces:
            val = X @ G.T - g[None, :]
            act = val.argmax(axis=1)
            d = val.max(axis=1)
            clear = np.minimum(clear, np.maximum(d, 0.0))
            near = np.flatnonzero(d < enough + 2 * CENTRE_STEP)
            if near.size:  # t_k <= G_r (p_k + y_k) - g_r for the active piece r
                add(near, -G[act[near]], np.ones(near.size), d[near])
        # Second differences: |q_{k+1} - 2 q_k + q_{k-1}| <= b_k per coordinate, q = p + y (y = 0 at the ends).
        for sign in (1.0, -1.0):
            for a in range(n):
                base = P[inner + 1, a] - 2 * P[inner, a] + P[inner - 1, a]
                rr = np.arange(r, r + M)
                for off, w in ((-1, 1.0), (0, -2.0), (1, 1.0)):
                    j = idx + off
                    ok = (j >= 0) & (j < M)
                    rows.append(rr[ok])
                    cols.append(j[ok] * n + a)
                    vals.append(np.full(int(ok.sum()), sign * w))
                rows.append(rr)
                cols.append(ny + nt + idx * n + a)
                vals.append(-np.ones(M))
                rhs.append(-sign * base)
                r += M
        A = sparse.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(r, nvar))
        c = np.concatenate([np.zeros(ny), -np.ones(nt), np.full(nb, CENTRE_BEND)])
        t_lo = np.minimum(np.maximum(clear, 0.0), enough)
        col_lo = np.concatenate([np.full(ny, -CENTRE_STEP), t_lo, np.zeros(nb)])
        col_hi = np.concatenate([np.full(ny, CENTRE_STEP), np.full(nt, enough), np.full(nb, np.inf)])
        b_ub = np.concatenate(rhs)
        # highs.LP rather than scipy's linprog: HiGHS without linprog's checks and copies of the model (about
        # half of these LPs' time on the 16-region map). Measured: the same routes on four shipped scenarios;
        # on the 16-region map four of them moved by at most 0.036, every transition with the same sends.
        _, x = LP(A, np.full(b_ub.size, -np.inf), b_ub, col_lo, col_hi, c, presolve=True).solve()
        if x is None:
            break
        P = P.copy()
        P[inner] += x[:ny].reshape(M, n)
    if not polyline_clear(P, *sets):
        return R
    return P
