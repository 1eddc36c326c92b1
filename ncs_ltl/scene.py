# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The scene and the run as plain data (no ROS): what Foxglove, RViz and the report's figure draw.

**The scene** (one per plan, in the fixed frame :data:`FRAME`):

- the outer set, the obstacles and the regions with their propositions;
- the tubes ``X_l = xhat_l + eps_l Z`` of the plan's transitions, every start
  sample (Remark 2), decimated to at most ``tubes_per_transition`` per sample
  (``X_0`` and ``X_L`` always among them, :func:`decimate`);
- the nominal trajectories ``xhat_0 .. xhat_L`` of those samples;
- the plan as text.

**The run**: the true trajectory (a path, one point per step), a point per
transmission at ``x_k``, the current (trigger) tube ``X*_k`` with the margin of
``x_k`` to its boundary (:class:`TubeTracker`), and the series the figure
plots over time (:func:`run_series`: ``l*``, margins, transmissions against
the lower bound of IMPLEMENTATION-NOTES section 7 and against periodic sending).

**Projection.** A state of dimension ``n > 2`` is drawn through a projection
onto two or three chosen coordinates (:func:`parse_projection`; default the
first two). Projecting selects coordinates, so every drawn vertex carries the
abstraction's own numbers (``centers[l] + eps[l] * Z_vertices[s]``, the region
and obstacle vertices), never a recomputed approximation. A projected polytope
is the convex hull of its projected vertices (Qhull picks a subset, in order).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import ConvexHull, QhullError

from .errors import ScenarioError

if TYPE_CHECKING:  # pragma: no cover
    from .abstraction.system import Abstraction
    from .config import Scenario
    from .control.self_triggered import SelfTriggeredController

FloatArray = NDArray[np.float64]

#: The one fixed frame of everything drawn (REP 105's world-fixed frame).
FRAME = "map"

#: Default number of tubes drawn per transition sample (``X_0`` and ``X_L`` included).
TUBES_PER_TRANSITION = 12

KINDS = ("outer", "obstacle", "region", "tube")

#: Colours of the regions, in scenario order (the figures and the markers use the same ones).
REGION_COLORS = ("#4daf4a", "#377eb8", "#ff7f00", "#984ea3", "#e41a1c", "#a65628", "#f781bf", "#999999")


# ---------------------------------------------------------------- projection
def parse_projection(spec: Any, n: int) -> tuple[int, ...]:
    """The 0-based coordinates a projection keeps, from ``"x1,x3"``, ``"1,3"``, ``[1, 3]`` or empty (default).

    The default is the first two coordinates (the only one, for ``n = 1``);
    otherwise two or three distinct coordinates, numbered from 1 as in the
    state names ``x1 .. xn``.

    Raises
    ------
    ScenarioError
        ``projection: ...`` (one line) for a coordinate that does not exist, a
        repeated one, or a count other than two or three.
    """
    if spec is None or (isinstance(spec, str) and not spec.strip()) or (
            not isinstance(spec, str) and hasattr(spec, "__len__") and len(spec) == 0):
        return tuple(range(min(n, 2)))
    items = [s.strip() for s in spec.split(",")] if isinstance(spec, str) else list(spec)
    axes: list[int] = []
    for item in items:
        if isinstance(item, (bool, np.bool_)):
            raise ScenarioError(f"projection: {item!r} is not a coordinate (x1 .. x{n})")
        if isinstance(item, (int, np.integer)):
            num = int(item)
        else:
            match = re.fullmatch(r"x?(\d{1,9})", str(item).strip())
            if match is None:
                raise ScenarioError(f"projection: {item!r} is not a coordinate (x1 .. x{n})")
            num = int(match.group(1))
        if not 1 <= num <= n:
            raise ScenarioError(f"projection: coordinate x{num} does not exist (the state has {n}: x1 .. x{n})")
        if num - 1 in axes:
            raise ScenarioError(f"projection: coordinate x{num} named twice")
        axes.append(num - 1)
    if n == 1 and len(axes) == 1:
        return tuple(axes)
    if len(axes) not in (2, 3):
        raise ScenarioError(f"projection: name two or three coordinates, got {len(axes)}")
    return tuple(axes)


def axis_names(axes: Sequence[int]) -> tuple[str, ...]:
    return tuple(f"x{a + 1}" for a in axes)


def project(points: ArrayLike, axes: Sequence[int]) -> FloatArray:
    """Select the coordinates ``axes`` of each point: ``(q, n) -> (q, len(axes))`` (exact)."""
    P = np.atleast_2d(np.asarray(points, dtype=float))
    return P[:, list(axes)]


# ---------------------------------------------------------------- shapes
@dataclass(frozen=True, eq=False)
class Shape:
    """One projected polytope.

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    name : str
        ``"O1"``, ``"R1"``, ``"outer"``, or for a tube its transition ``"R2->R1"``.
    points : ndarray, shape (q, d)
        Its vertices after projection (the hull's, a subset of the projected
        vertices): counter-clockwise for ``d = 2``, a segment's two ends for ``d = 1``.
    triangles : ndarray of int, shape (t, 3)
        A triangulation of its surface (a fan for ``d = 2``; the hull's facets for ``d = 3``).
    edges : ndarray of int, shape (e, 2)
        Its outline: the polygon's sides, or the hull's edges without the
        diagonals of coplanar triangles.
    label : str
        A region's proposition.
    sample, step : int
        A tube's start sample and index ``l``.
    """

    kind: str
    name: str
    points: np.ndarray
    triangles: np.ndarray
    edges: np.ndarray
    label: str = ""
    sample: int = 0
    step: int = 0

    @property
    def centroid(self) -> FloatArray:
        return self.points.mean(axis=0)


def shape_of(kind: str, name: str, vertices: ArrayLike, axes: Sequence[int], **kw: Any) -> Shape:
    """The projected :class:`Shape` of the polytope with these vertices (``(q, n)``)."""
    P = project(vertices, axes)
    pts, tri, edges = hull_outline(P)
    return Shape(kind, name, pts, tri, edges, **kw)


def hull_outline(P: ArrayLike) -> tuple[FloatArray, np.ndarray, np.ndarray]:
    """``(points, triangles, edges)`` of the convex hull of ``P`` (``(q, d)``, ``d`` in 1..3).

    The points are rows of ``P`` (no arithmetic); a degenerate hull (no
    interior in ``d`` dimensions) keeps its distinct points and no triangles.
    """
    P = np.asarray(P, dtype=float)
    d = P.shape[1]
    none = np.zeros((0, 3), dtype=int)
    if d == 1:
        pts = np.array([[P[:, 0].min()], [P[:, 0].max()]])
        return pts, none, np.array([[0, 1]])
    try:
        hull = ConvexHull(P)
    except (QhullError, ValueError):
        pts = np.unique(P, axis=0)
        q = pts.shape[0]
        return pts, none, np.array([[i, i + 1] for i in range(q - 1)], dtype=int).reshape(-1, 2)
    if d == 2:
        pts = P[hull.vertices]  # counter-clockwise
        q = pts.shape[0]
        tri = np.array([[0, i, i + 1] for i in range(1, q - 1)], dtype=int).reshape(-1, 3)
        edges = np.array([[i, (i + 1) % q] for i in range(q)], dtype=int)
        return pts, tri, edges
    # d == 3: keep the hull's vertices, re-index its triangles, drop the diagonals of flat faces.
    keep = hull.vertices
    index = {int(v): i for i, v in enumerate(keep)}
    pts = P[keep]
    tri = np.array([[index[int(v)] for v in s] for s in hull.simplices], dtype=int)
    normals = np.round(hull.equations, 9)
    faces_of: dict[tuple[int, int], list[int]] = {}
    for f, s in enumerate(tri):
        for a, b in ((s[0], s[1]), (s[1], s[2]), (s[2], s[0])):
            faces_of.setdefault((min(a, b), max(a, b)), []).append(f)
    edges = [e for e, fs in faces_of.items()
             if len(fs) != 2 or not np.array_equal(normals[fs[0]], normals[fs[1]])]
    return pts, tri, np.array(sorted(edges), dtype=int).reshape(-1, 2)


def decimate(L: int, per_transition: int) -> list[int]:
    """At most ``per_transition`` indices of ``0 .. L``, evenly spread, ``0`` and ``L`` always included."""
    if per_transition < 2:
        raise ScenarioError(f"tubes_per_transition: must be at least 2, got {per_transition}")
    if L + 1 <= per_transition:
        return list(range(L + 1))
    return sorted({int(round(v)) for v in np.linspace(0, L, per_transition)})


# ---------------------------------------------------------------- the scene
@dataclass(frozen=True, eq=False)
class Nominal:
    """The nominal trajectory ``xhat_0 .. xhat_L`` of one start sample of a transition, projected."""

    name: str
    sample: int
    points: np.ndarray


@dataclass(frozen=True, eq=False)
class Scene:
    """Everything static that is drawn for a plan (see the module docstring).

    Attributes
    ----------
    frame : str
    axes : tuple of int
        The coordinates kept by the projection (0-based).
    outer : Shape or None
    obstacles, regions, tubes : tuple of Shape
    nominals : tuple of Nominal
    plan_text : str
    tube_steps : dict
        ``(transition name, sample) -> the indices l drawn`` (:func:`decimate`).
    """

    frame: str
    axes: tuple[int, ...]
    outer: Shape | None
    obstacles: tuple[Shape, ...]
    regions: tuple[Shape, ...]
    tubes: tuple[Shape, ...]
    nominals: tuple[Nominal, ...]
    plan_text: str
    tube_steps: dict[tuple[str, int], tuple[int, ...]] = field(default_factory=dict)

    @property
    def dim(self) -> int:
        return len(self.axes)

    @property
    def axis_names(self) -> tuple[str, ...]:
        return axis_names(self.axes)

    def shapes(self) -> tuple[Shape, ...]:
        return ((self.outer,) if self.outer is not None else ()) + self.obstacles + self.regions + self.tubes

    def bounds(self) -> tuple[FloatArray, FloatArray]:
        """Lower and upper corner of everything drawn (the outer set when present)."""
        P = self.outer.points if self.outer is not None else np.vstack([s.points for s in self.shapes()])
        return P.min(axis=0), P.max(axis=0)


def plan_text(prefix: Sequence[str], cycle: Sequence[str], formula: str = "") -> str:
    """``"plan: R2 (R1 R4 R3)^w"`` (and the formula, when given)."""
    word = " ".join(prefix) + (" " if prefix else "") + "(" + " ".join(cycle) + ")^w"
    return f"plan: {word}" + (f"   formula: {formula}" if formula else "")


def plan_transitions(prefix: Sequence[str], cycle: Sequence[str]) -> list[tuple[str, str]]:
    """The distinct transitions (``i != j``) the plan crosses, in order of first use."""
    from .control.schedule import plan_pairs

    pre, cyc = plan_pairs(prefix, cycle)
    return list(dict.fromkeys(p for p in pre + cyc if p[0] != p[1]))


def build_scene(scenario: "Scenario", abstraction: "Abstraction", prefix: Sequence[str], cycle: Sequence[str], *,
                axes: Sequence[int] | None = None, formula: str = "",
                tubes_per_transition: int = TUBES_PER_TRANSITION) -> Scene:
    """The :class:`Scene` of a plan (``prefix (cycle)^omega``) over an abstraction.

    ``axes`` comes from :func:`parse_projection` (default the first two coordinates).

    Raises
    ------
    ScenarioError
        For a plan crossing a transition the abstraction does not have, or a bad ``tubes_per_transition``.
    """
    ws = workspace_scene(scenario, axes)
    axes = ws.axes
    Zv = np.asarray(abstraction.Z_vertices, dtype=float)
    tubes: list[Shape] = []
    nominals: list[Nominal] = []
    steps: dict[tuple[str, int], tuple[int, ...]] = {}
    for src, dst in plan_transitions(prefix, cycle):
        t = abstraction.transitions.get((src, dst))
        if t is None or not t.exists:
            raise ScenarioError(f"plan: crosses {src} -> {dst}, which the abstraction does not have")
        name = f"{src}->{dst}"
        for si, s in enumerate(t.samples):
            idx = decimate(s.L, tubes_per_transition)
            steps[(name, si)] = tuple(idx)
            for l in idx:
                tubes.append(shape_of("tube", name, s.centers[l] + s.eps[l] * Zv, axes, sample=si, step=l))
            nominals.append(Nominal(name, si, project(s.centers, axes)))
    return Scene(FRAME, axes, ws.outer, ws.obstacles, ws.regions, tuple(tubes), tuple(nominals),
                 plan_text(prefix, cycle, formula), steps)


def workspace_scene(scenario: "Scenario", axes: Sequence[int] | None = None) -> Scene:
    """The scene of the workspace alone: the outer set, the obstacles and the regions (no plan)."""
    axes = tuple(parse_projection(None, scenario.n) if axes is None else axes)
    outer = shape_of("outer", "outer", scenario.outer.vertices, axes)
    obstacles = tuple(shape_of("obstacle", o.name, o.polytope.vertices, axes) for o in scenario.obstacles)
    regions = tuple(shape_of("region", r.name, r.polytope.vertices, axes, label=r.proposition)
                    for r in scenario.regions)
    return Scene(FRAME, axes, outer, obstacles, regions, (), (), "")


# ---------------------------------------------------------------- the run
class TubeTracker:
    """The current (trigger) tube ``X*_k`` of a run and the margin of ``x_k`` to its boundary.

    The tube is the one Algorithm 1 tests at step ``k`` (IMPLEMENTATION-NOTES
    section 6: at a junction the pair's ``X_L``; in a stay the region). With
    several start samples, the first whose tube holds ``x_k`` (else the least
    violated), as :meth:`SelfTriggeredController.trigger_tube` picks it.
    :meth:`at` costs a few microseconds (a plant calls it every step); the
    projected :class:`Shape` of a tube is built only when asked for
    (:meth:`shape`) and then cached.

    Parameters
    ----------
    controller : SelfTriggeredController
        Built for the run's plan (its schedule and abstraction are all that is used).
    axes : sequence of int
        The projection.
    start : int
        The run's step at which the plan starts (0; a plan switched to at step
        ``s`` is followed from ``s``: its schedule's step ``k - s``).
    """

    def __init__(self, controller: "SelfTriggeredController", axes: Sequence[int], start: int = 0) -> None:
        self.schedule = controller.schedule
        self.start = int(start)
        self.Zv = np.asarray(controller.abstraction.Z_vertices, dtype=float)
        self.axes = tuple(axes)
        self._shapes: dict[int, Shape] = {}
        self._norms: dict[int, tuple[FloatArray, FloatArray]] = {}  # id(H) -> (H, its row norms)
        self._unit_shape: Shape | None = None
        self._last: int | None = None

    def _slot(self, k: int, x: FloatArray) -> Any:
        slots = self.schedule.trigger_slots(k - self.start)
        if len(slots) == 1:
            return slots[0]
        viol = [float(np.max(s.H @ x - s.b)) for s in slots]
        for s, v in zip(slots, viol):
            if v <= 1e-6:
                return s
        return slots[int(np.argmin(viol))]

    def margin(self, k: int, x: ArrayLike) -> float:
        """Euclidean distance of ``x`` to the boundary of ``X*_k``, negative outside (by the facet planes)."""
        xv = np.asarray(x, dtype=float)
        return self._margin(self._slot(k, xv), xv)

    def _margin(self, slot: Any, x: FloatArray) -> float:
        # The row norms per H (the tubes of a plan share a few H arrays; each step is a new slot).
        H = slot.H
        got = self._norms.get(id(H))
        if got is None or got[0] is not H:
            got = self._norms[id(H)] = (H, np.sqrt(np.einsum("ij,ij->i", H, H)))
        return float(((slot.b - H @ x) / got[1]).min())

    def shape(self, slot: Any) -> Shape:
        """The projected shape of a tube slot (built once).

        A tube ``c + eps Z`` is the unit shape's outline (``Z`` projected, its hull computed once) scaled by
        ``eps`` and moved to ``c``: the same points as its own hull, without a hull per tube.
        """
        key = id(slot)
        if key not in self._shapes:
            if slot.center is not None and slot.eps > 0:
                if self._unit_shape is None:
                    self._unit_shape = shape_of("tube", "", self.Zv, self.axes)
                u = self._unit_shape
                c = np.asarray(slot.center, dtype=float)[list(self.axes)]
                self._shapes[key] = Shape("tube", str(slot.label), c + float(slot.eps) * u.points, u.triangles,
                                          u.edges)
            elif slot.center is not None:
                self._shapes[key] = shape_of("tube", str(slot.label), slot.center + slot.eps * self.Zv, self.axes)
            else:
                from .geometry import Polytope

                V = Polytope.from_hrep(slot.H, slot.b).vertices
                self._shapes[key] = shape_of("tube", str(slot.label), V, self.axes)
        return self._shapes[key]

    def at(self, k: int, x: ArrayLike) -> tuple[Any, float, bool]:
        """``(the slot of X*_k, margin of x, whether the tube changed since the last call)``; :meth:`shape` draws it."""
        xv = np.asarray(x, dtype=float)
        slot = self._slot(k, xv)
        changed = id(slot) != self._last
        self._last = id(slot)
        return slot, self._margin(slot, xv), changed


@dataclass(frozen=True, eq=False)
class RunSeries:
    """What the figure plots over time for one run (``N`` = last step).

    Attributes
    ----------
    comm_steps : ndarray of int
        Distinct transmission steps, sorted.
    l_star : ndarray of int
        ``l*`` of the packet at each of ``comm_steps`` (-1 where unknown).
    margin : ndarray, shape (N + 1,)
        Distance of ``x_k`` to the boundary of its trigger tube (negative outside).
    sent : ndarray of int, shape (N + 1,)
        Transmissions over ``[0, k]``.
    lower_bound : ndarray of int, shape (N + 1,)
        Fewest transmissions over ``[0, k]`` any horizon-``H`` scheme needs on these tubes
        (:func:`lower_bound_curve`).
    """

    comm_steps: np.ndarray
    l_star: np.ndarray
    margin: np.ndarray
    sent: np.ndarray
    lower_bound: np.ndarray

    @property
    def steps(self) -> int:
        return int(self.margin.shape[0] - 1)

    @property
    def periodic(self) -> np.ndarray:
        return np.arange(1, self.steps + 2)


def lower_bound_curve(fit: ArrayLike, horizon: int) -> np.ndarray:
    """For every ``K``: the fewest sends over ``[0, K]`` given a send at 0, under the fit rule of notes section 7.

    ``fit[k]`` is the longest silence that may end at ``k`` (as in
    :func:`ncs_ltl.abstraction.costs.fewest_sends`, whose backward program
    gives the value at ``K = N`` alone). Here a forward program gives every
    ``K`` at once: ``g[k]`` = fewest sends over ``[0, k]`` with a send at ``k``,
    ``g[k] = 1 + min g[k - l]`` over silences ``l <= H`` that may end at ``k``;
    the bound at ``K`` is the least ``g[k0]`` from which steps ``k0+1 .. K`` may
    stay silent (``K - k0 < H``).
    """
    f = np.asarray(fit, dtype=int)
    N = f.shape[0] - 1
    H = int(horizon)
    big = 1 << 30
    # reach[a]: the longest silence (<= H) after a send at a, i.e. the largest j with fit[a + i] >= i for i <= j.
    reach = np.zeros(N + 1, dtype=int)
    for a in range(N + 1):
        j = 0
        while j < H and a + j + 1 <= N and f[a + j + 1] >= j + 1:
            j += 1
        reach[a] = j
    g = np.full(N + 1, big, dtype=np.int64)
    g[0] = 1
    for k in range(1, N + 1):
        cands = [g[k - l] for l in range(1, min(H, k) + 1) if reach[k - l] >= l]
        g[k] = 1 + min(cands) if cands else big
    out = np.empty(N + 1, dtype=np.int64)
    for K in range(N + 1):
        out[K] = min(g[K - j] for j in range(0, min(H - 1, K) + 1) if reach[K - j] >= j)
    return out


def run_series(controller: "SelfTriggeredController", states: ArrayLike, comm_steps: ArrayLike,
               l_star: ArrayLike | None = None) -> RunSeries:
    """The :class:`RunSeries` of a run: states ``x_0 .. x_N``, its transmission steps and their ``l*``."""
    from .simulation.metrics import fit_by_step

    X = np.asarray(states, dtype=float)
    N = X.shape[0] - 1
    ks = np.array(sorted({int(k) for k in np.asarray(comm_steps, dtype=int).tolist()}), dtype=int)
    ls = np.full(ks.shape[0], -1, dtype=int) if l_star is None else np.asarray(l_star, dtype=int)
    if ls.shape != ks.shape:
        raise ScenarioError(f"run: {ls.shape[0]} values of l* for {ks.shape[0]} transmissions")
    tracker = TubeTracker(controller, range(X.shape[1]))
    margin = np.array([tracker.margin(k, X[k]) for k in range(N + 1)])
    sent = np.zeros(N + 1, dtype=int)
    np.add.at(sent, ks[ks <= N], 1)
    bound = lower_bound_curve(fit_by_step(controller, N), controller.horizon)
    return RunSeries(ks, ls, margin, np.cumsum(sent), bound)
