# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Scenario files: load, validate, and turn into frozen dataclasses.

A scenario is a YAML mapping (see ``config/paper_example.yaml`` and the README):

.. code-block:: yaml

    name: paper_example
    dynamics: {continuous: {A: [[...]], B: [[...]]}, period: 0.05}   # or {discrete: {A, B}}
    sets: {U: <polytope>, W: <polytope>, Z: <polytope> | auto | {lqr: {Q: [[...]], R: [[...]]}}}
    workspace: {outer: <polytope>, obstacles: {O1: <polytope>, ...}}
    regions: {R1: {proposition: p1, <polytope keys>}, ...}
    x0: [-4, -4]
    horizon: 10
    abstraction: {seed: 0, planner: rrtstar, ...}

A ``<polytope>`` is one of ``{box: [[lo, hi], ...]}`` (one interval per axis),
``{linf: r}`` (the box ``[-r, r]^n``), ``{H: [[...]], b: [...]}`` or
``{vertices: [[...], ...]}``. Every problem is reported as one
:class:`~ncs_ltl.errors.ScenarioError` naming the field.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import warnings
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from . import limits, safeio
from .dynamics import LTIModel, zero_order_hold
from .errors import GeometryError, ScenarioError
from .geometry import Polytope

_TOP_KEYS = {"name", "description", "dynamics", "sets", "workspace", "regions", "x0", "horizon", "abstraction"}
_POLY_KEYS = {"box", "linf", "H", "b", "vertices"}
_PROP_RE = re.compile(r"^[a-z_][a-z0-9_]*$")
# Words Spot reads as operators or constants, which cannot name a proposition.
_RESERVED = {"true", "false", "xor", "and", "or", "not", "implies", "equiv",
             "u", "r", "w", "m", "x", "f", "g", "e", "a"}


@dataclass(frozen=True)
class AbstractionSettings:
    """Knobs of the abstraction (Section IV). All have defaults.

    Attributes
    ----------
    seed : int
        Seed for OMPL and every other random choice; same seed, same file (>= 0).
    planner : str
        ``"rrtstar"``, ``"rrt"`` or ``"rrtconnect"`` (OMPL geometric planners);
        the path is then shortened with OMPL's ``PathSimplifier.simplifyMax``.
    planner_time : float
        Seconds per route for a wall-clock guard on the planner process (it
        stops the build with an error after ``30 + 10 * planner_time`` seconds
        per route). Routes are bounded by iterations, not by time, so that the
        same seed gives the same routes; this value never changes a route.
    planner_iterations : int
        Iteration budget per route attempt: RRT* runs rounds of this many
        iterations until a round ends with a solution (its path is known only
        when a round returns); RRT and RRTConnect stop at their first exact
        solution. All give up after 20 times this many.
    speed_fraction : float
        Fraction of the input bound the nominal trajectory may use (the rest
        is left to the tube's vertex inputs to reject disturbances); it also
        sets the nominal's peak speed.
    nominal_speed : float
        Peak speed of the nominal trajectory in state units per second (per
        step for a discrete model given without a period), the same for every
        transition (slowed down when its tubes fail). 0, the default, is the
        automatic pace: per transition, the speed that needs the fewest sends on
        its own tubes, over a grid of multiples of ``speed_fraction / 4`` of the
        per-step displacement ``B U`` (0.75 per second on the example; see
        ``ncs_ltl/abstraction/build.py``).
    max_transition_steps : int
        Most steps ``L`` of one transition (0: no bound beyond the package's
        limit); speeds that need more are not used, and a pair that no speed
        within it joins is missing with that reason.
    max_cover_samples : int
        Most start samples tried per pair for Remark 2's cover of ``R_i``.
    second_stage : bool
        Communication-aware second stage (IMPLEMENTATION-NOTES section 3): among
        the solutions of Problem 1 that pass (D.1), hold ``eps_0`` at what (D.1)
        needs and maximise ``tube_weight * sum_{l>=1} eps_l +
        margin_weight * sum_l d_l``, with margins ``d_{l+1} >= 0`` by which the
        vertex inputs land inside ``X_{l+1} - W``. ``False`` keeps the paper's
        objective (maximise ``eps_0``) alone.
    centre_routes : bool
        Move each route towards the middle of the passages it crosses, up to the
        pair's bottleneck clearance (``ncs_ltl/abstraction/trajectory.py``,
        ``centre_route``): a planner's shortened path hugs its inflated
        obstacles, and the tubes around it are smaller than the gap allows.
    shape_nominal : bool
        Try each single-tube transition again on a nominal shaped for silence:
        one LP moves the nominal together with its tubes so that the steps'
        sends at best (``1 / j`` for a tube that fits ``j`` silent steps) are
        fewest (``ncs_ltl/abstraction/tubes.py``, ``shape_nominal``); the
        tubes on it are then solved and checked as on any nominal and kept
        only when they need fewer sends. It costs one LP of about twice the
        tube LP's size per speed the automatic pace tries.
    tube_weight : float
        Weight of the tube sizes in the second stage's objective.
    margin_weight : float
        Weight of the landing margins in the second stage's objective.
    z_max_facets : int
        Most facets of a computed tube shape (``sets.Z: auto`` or ``{lqr: ...}``);
        at least ``n + 1``.
    z_max_vertices : int
        Most vertices of a computed tube shape (the tube LP has ``L p m`` input
        variables for ``p`` vertices, and the controller triangulates them).
    """

    seed: int = 0
    planner: str = "rrtstar"
    planner_time: float = 0.05
    planner_iterations: int = 300
    speed_fraction: float = 0.5
    nominal_speed: float = 0.0
    max_transition_steps: int = 0
    max_cover_samples: int = 9
    second_stage: bool = True
    centre_routes: bool = True
    shape_nominal: bool = True
    tube_weight: float = 1.0
    margin_weight: float = 1.0
    z_max_facets: int = 32
    z_max_vertices: int = 64


@dataclass(frozen=True)
class NamedSet:
    name: str
    polytope: Polytope


@dataclass(frozen=True)
class Region:
    """A region of interest ``R_i`` with its atomic proposition ``pi_i``."""

    name: str
    proposition: str
    polytope: Polytope


@dataclass(frozen=True)
class Scenario:
    """A validated scenario.

    Attributes
    ----------
    model : LTIModel
        Discrete-time model (after zero-order hold when given in continuous time).
    U, W, Z : Polytope
        Input set, per-step disturbance set, tube shape (all contain 0 inside).
    outer : Polytope
        Outer polytope of the free space ``X`` (``X = outer minus obstacles``).
    obstacles : tuple of NamedSet
    regions : tuple of Region
        Disjoint regions of interest, in file order.
    x0 : ndarray, shape (n,)
    horizon : int
        Prediction horizon ``H`` of Algorithm 1.
    raw : dict
        The mapping the scenario was built from (stored in abstraction files).
    digest : str
        SHA-256 of the canonical JSON of ``raw``.
    """

    name: str
    model: LTIModel
    U: Polytope
    W: Polytope
    Z: Polytope
    outer: Polytope
    obstacles: tuple[NamedSet, ...]
    regions: tuple[Region, ...]
    x0: np.ndarray
    horizon: int
    abstraction: AbstractionSettings
    raw: dict = field(repr=False)
    digest: str = ""

    @property
    def n(self) -> int:
        return self.model.n

    @property
    def m(self) -> int:
        return self.model.m

    @property
    def propositions(self) -> tuple[str, ...]:
        return tuple(r.proposition for r in self.regions)

    def region(self, name: str) -> Region:
        for r in self.regions:
            if r.name == name:
                return r
        raise ScenarioError(f"unknown region {name!r}")

    @property
    def init_region(self) -> Region:
        for r in self.regions:
            if r.polytope.contains(self.x0):
                return r
        raise ScenarioError("x0: not inside any region")  # unreachable after validation


def scenario_digest(raw: Mapping[str, Any]) -> str:
    """SHA-256 of the canonical JSON of a scenario mapping."""
    return hashlib.sha256(json.dumps(raw, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario YAML file (bounded and strict: see :mod:`ncs_ltl.safeio`)."""
    p = Path(path)
    raw = safeio.load_yaml(p, limit=safeio.MAX_SCENARIO_BYTES, error=ScenarioError, what="scenario file")
    try:
        return scenario_from_dict(raw)
    except ScenarioError as exc:
        raise ScenarioError(f"{p}: {exc}") from None


def scenario_from_dict(raw: Any) -> Scenario:
    """Validate a scenario mapping (as loaded from YAML) and build a :class:`Scenario`."""
    if not isinstance(raw, dict):
        raise ScenarioError("the scenario must be a mapping")
    if safeio.nesting_depth(raw) > safeio.MAX_DEPTH:
        raise ScenarioError(f"the scenario is nested more than {safeio.MAX_DEPTH} levels deep")
    try:
        raw = json.loads(json.dumps(raw))  # a plain, detached copy (and rejects non-JSON values)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"the scenario holds a value that is not plain data ({exc})") from None
    _no_unknown(raw, _TOP_KEYS, "")
    for key in ("dynamics", "sets", "workspace", "regions", "x0"):
        if key not in raw:
            raise ScenarioError(f"{key}: missing")

    model = _dynamics(raw["dynamics"])
    n, m = model.n, model.m

    sets = _mapping(raw["sets"], "sets")
    _no_unknown(sets, {"U", "W", "Z"}, "sets.")
    for key in ("U", "W", "Z"):
        if key not in sets:
            raise ScenarioError(f"sets.{key}: missing")
    U = _polytope(sets["U"], "sets.U", m)
    W = _polytope(sets["W"], "sets.W", n)
    z_weights = _tube_shape_spec(sets["Z"], n, m)  # Z: auto / {lqr: ...} is computed once the regions are known
    Z = _polytope(sets["Z"], "sets.Z", n) if z_weights is None else U
    for key, P in (("U", U), ("W", W), ("Z", Z)):
        if np.any(P.b <= 1e-12):
            raise ScenarioError(f"sets.{key}: must contain the origin in its interior")

    ws = _mapping(raw["workspace"], "workspace")
    _no_unknown(ws, {"outer", "obstacles"}, "workspace.")
    if "outer" not in ws:
        raise ScenarioError("workspace.outer: missing")
    outer = _polytope(ws["outer"], "workspace.outer", n)
    obstacles = tuple(
        NamedSet(str(k), _polytope(v, f"workspace.obstacles.{k}", n))
        for k, v in _mapping(ws.get("obstacles") or {}, "workspace.obstacles").items()
    )

    regs = _mapping(raw["regions"], "regions")
    if not regs:
        raise ScenarioError("regions: at least one region of interest is needed")
    if len(regs) > limits.MAX_REGIONS or len(obstacles) > limits.MAX_OBSTACLES:
        raise ScenarioError(f"regions, workspace.obstacles: at most {limits.MAX_REGIONS} regions and "
                            f"{limits.MAX_OBSTACLES} obstacles, got {len(regs)} and {len(obstacles)}")
    regions: list[Region] = []
    for i, (name, spec) in enumerate(regs.items(), start=1):
        spec = _mapping(spec, f"regions.{name}")
        prop = spec.get("proposition", f"p{i}")
        if not isinstance(prop, str) or not _PROP_RE.match(prop) or prop in _RESERVED:
            raise ScenarioError(
                f"regions.{name}.proposition: {prop!r} is not a valid proposition name "
                "(lower-case letters, digits and _, not a Spot keyword)"
            )
        poly_spec = {k: v for k, v in spec.items() if k != "proposition"}
        regions.append(Region(str(name), prop, _polytope(poly_spec, f"regions.{name}", n)))
    props = [r.proposition for r in regions]
    if len(set(props)) != len(props):
        raise ScenarioError("regions: two regions share a proposition name")

    for r in regions:
        if not r.polytope.is_subset_of(outer):
            raise ScenarioError(f"regions.{r.name}: lies (partly) outside workspace.outer")
        for o in obstacles:
            if r.polytope.intersects(o.polytope):
                raise ScenarioError(f"regions.{r.name}: overlaps obstacle {o.name}")
    for i, r in enumerate(regions):
        for s in regions[i + 1:]:
            if _touch(r.polytope, s.polytope):
                raise ScenarioError(f"regions.{r.name}: overlaps region {s.name} (regions must be disjoint)")

    x0 = _vector(raw["x0"], "x0", n)
    if not any(r.polytope.contains(x0) for r in regions):
        raise ScenarioError(f"x0: {x0.tolist()} is not inside any region of interest")

    horizon = raw.get("horizon", 10)
    if not isinstance(horizon, int) or isinstance(horizon, bool) or not 1 <= horizon <= limits.MAX_HORIZON:
        raise ScenarioError(f"horizon: must be an integer in [1, {limits.MAX_HORIZON}], got {horizon!r}")

    settings = _settings(raw.get("abstraction") or {})
    limits.check_reach(model.A, model.B, U, outer, model.period, settings.speed_fraction, settings.nominal_speed)
    if settings.z_max_facets < n + 1:
        raise ScenarioError(f"abstraction.z_max_facets: must be at least n + 1 = {n + 1} (a bounded polytope "
                            f"in {n} dimensions), got {settings.z_max_facets}")
    if z_weights is not None:
        Z = _computed_tube_shape(z_weights, model, U, W, outer, regions, settings)
    name = raw.get("name", "scenario")
    if not isinstance(name, str):
        raise ScenarioError("name: must be a string")
    return Scenario(
        name=name, model=model, U=U, W=W, Z=Z, outer=outer, obstacles=obstacles,
        regions=tuple(regions), x0=x0, horizon=horizon, abstraction=settings,
        raw=raw, digest=scenario_digest(raw),
    )


# ---------------------------------------------------------------- pieces
def _no_unknown(d: Mapping[str, Any], allowed: set[str], prefix: str) -> None:
    for key in d:
        if key not in allowed:
            raise ScenarioError(f"{prefix}{key}: unknown key (expected one of {', '.join(sorted(allowed))})")


def _mapping(value: Any, where: str) -> dict:
    if not isinstance(value, dict):
        raise ScenarioError(f"{where}: must be a mapping")
    return value


def _number_array(value: Any, where: str) -> np.ndarray:
    try:
        arr = safeio.number_array(value, max_abs=limits.MAX_ABS_VALUE)  # no "1.5" or true taken for a number
    except ValueError as exc:
        raise ScenarioError(f"{where}: {exc}") from None
    if arr.size == 0:
        raise ScenarioError(f"{where}: is empty")
    return arr


def _positive_number(value: Any) -> bool:
    return safeio.is_number(value) and math.isfinite(value) and 0 < value <= limits.MAX_ABS_VALUE


def _matrix(value: Any, where: str, rows: int | None = None, cols: int | None = None) -> np.ndarray:
    arr = _number_array(value, where)
    if arr.ndim != 2:
        raise ScenarioError(f"{where}: must be a matrix (list of rows), got {arr.ndim}-D")
    if arr.shape[0] > limits.MAX_POLYTOPE_ROWS:
        raise ScenarioError(f"{where}: {arr.shape[0]} rows, more than the {limits.MAX_POLYTOPE_ROWS} allowed")
    if rows is not None and arr.shape[0] != rows:
        raise ScenarioError(f"{where}: expected {rows} rows, got {arr.shape[0]}")
    if cols is not None and arr.shape[1] != cols:
        raise ScenarioError(f"{where}: expected {cols} columns, got {arr.shape[1]}")
    return arr


def _vector(value: Any, where: str, size: int) -> np.ndarray:
    arr = _number_array(value, where)
    if arr.ndim != 1 or arr.size != size:
        raise ScenarioError(f"{where}: expected a vector of length {size}, got shape {arr.shape}")
    return arr


def _dynamics(value: Any) -> LTIModel:
    d = _mapping(value, "dynamics")
    _no_unknown(d, {"continuous", "discrete", "period"}, "dynamics.")
    if ("continuous" in d) == ("discrete" in d):
        raise ScenarioError("dynamics: give exactly one of 'continuous' or 'discrete'")
    kind = "continuous" if "continuous" in d else "discrete"
    ab = _mapping(d[kind], f"dynamics.{kind}")
    _no_unknown(ab, {"A", "B"}, f"dynamics.{kind}.")
    for key in ("A", "B"):
        if key not in ab:
            raise ScenarioError(f"dynamics.{kind}.{key}: missing")
    A = _matrix(ab["A"], f"dynamics.{kind}.A")
    if A.shape[0] != A.shape[1]:
        raise ScenarioError(f"dynamics.{kind}.A: must be square, got {A.shape[0]}x{A.shape[1]}")
    B = _matrix(ab["B"], f"dynamics.{kind}.B", rows=A.shape[0])
    if A.shape[0] > limits.MAX_STATE_DIM or B.shape[1] > limits.MAX_INPUT_DIM:
        raise ScenarioError(f"dynamics.{kind}: {A.shape[0]} states and {B.shape[1]} inputs; at most "
                            f"{limits.MAX_STATE_DIM} and {limits.MAX_INPUT_DIM} are supported")
    if kind == "discrete":
        period = d.get("period", 0.0)
        if not (period == 0 or _positive_number(period)):
            raise ScenarioError(f"dynamics.period: must be a non-negative number (at most {limits.MAX_ABS_VALUE:g}), "
                                f"got {period!r}")
        limits.check_discretisation(A, B, "dynamics.discrete")
        return LTIModel(A, B, float(period))
    period = d.get("period")
    if not _positive_number(period):
        raise ScenarioError(f"dynamics.period: a positive sampling period (at most {limits.MAX_ABS_VALUE:g} s) is "
                            f"needed for a continuous model, got {period!r}")
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # an overflowing expm is refused just below, not printed
        model = zero_order_hold(A, B, float(period))
    limits.check_discretisation(model.A, model.B, "dynamics")
    return model


def _polytope(value: Any, where: str, dim: int) -> Polytope:
    d = _mapping(value, where)
    _no_unknown(d, _POLY_KEYS, f"{where}.")
    given = [k for k in ("box", "linf", "vertices") if k in d] + (["H/b"] if ("H" in d or "b" in d) else [])
    if len(given) != 1:
        raise ScenarioError(f"{where}: give exactly one of box, linf, H and b, vertices")
    try:
        if "box" in d:
            iv = _matrix(d["box"], f"{where}.box", rows=dim, cols=2)
            P = Polytope.from_box(iv[:, 0], iv[:, 1])
        elif "linf" in d:
            r = d["linf"]
            if not _positive_number(r):
                raise ScenarioError(f"{where}.linf: must be a positive number (at most {limits.MAX_ABS_VALUE:g}), "
                                    f"got {r!r}")
            P = Polytope.from_box(-float(r) * np.ones(dim), float(r) * np.ones(dim))
        elif "vertices" in d:
            P = Polytope.from_vertices(_matrix(d["vertices"], f"{where}.vertices", cols=dim))
        else:
            if "H" not in d or "b" not in d:
                raise ScenarioError(f"{where}: H and b go together")
            H = _matrix(d["H"], f"{where}.H", cols=dim)
            b = _number_array(d["b"], f"{where}.b")
            if b.ndim != 1 or b.size != H.shape[0]:
                raise ScenarioError(f"{where}.b: expected {H.shape[0]} entries, got shape {b.shape}")
            P = Polytope.from_hrep(H, b)
        P.check_bounded_with_interior()
        P.vertices  # noqa: B018 - computed now so that a bad polytope fails here, not later
        limits.check_polytope_size(P.H.shape[0], P.vertices.shape[0], dim, where)
    except GeometryError as exc:
        raise ScenarioError(f"{where}: {exc}") from None
    return P


def _tube_shape_spec(value: Any, n: int, m: int) -> tuple[np.ndarray, np.ndarray] | tuple[()] | None:
    """``sets.Z``: ``None`` for a polytope, ``()`` for ``auto``, ``(Q, R)`` for ``{lqr: {Q: .., R: ..}}``."""
    if value == "auto":
        return ()
    if not (isinstance(value, dict) and "lqr" in value):
        if isinstance(value, str):
            raise ScenarioError(f"sets.Z: {value!r} is not a polytope; give a polytope, 'auto' or {{lqr: {{Q, R}}}}")
        return None
    _no_unknown(value, {"lqr"}, "sets.Z.")
    w = _mapping(value["lqr"], "sets.Z.lqr")
    _no_unknown(w, {"Q", "R"}, "sets.Z.lqr.")
    out = []
    for key, size, need in (("Q", n, "positive semi-definite"), ("R", m, "positive definite")):
        if key not in w:
            raise ScenarioError(f"sets.Z.lqr.{key}: missing")
        M = _matrix(w[key], f"sets.Z.lqr.{key}", rows=size, cols=size)
        if not np.allclose(M, M.T, rtol=1e-12, atol=1e-12):
            raise ScenarioError(f"sets.Z.lqr.{key}: must be symmetric")
        low = float(np.min(np.linalg.eigvalsh(M)))
        if low < -1e-12 * max(1.0, float(np.max(np.abs(M)))) or (key == "R" and low <= 0):
            raise ScenarioError(f"sets.Z.lqr.{key}: must be {need} (smallest eigenvalue {low:.3g})")
        out.append(M)
    return out[0], out[1]


def _computed_tube_shape(weights, model: LTIModel, U: Polytope, W: Polytope, outer: Polytope,
                         regions: list, settings: "AbstractionSettings") -> Polytope:
    """``Z: auto`` or ``Z: {lqr: ...}``: the λ-contractive shape of an LQR feedback (abstraction/shapes.py)."""
    from .abstraction.shapes import ShapeError, cached_shape

    V = [r.polytope.vertices for r in regions]
    reference = np.mean([0.5 * (v.max(axis=0) - v.min(axis=0)) for v in V], axis=0)
    try:
        return cached_shape(weights, model, U, W, outer, reference, settings.z_max_facets, settings.z_max_vertices)
    except ShapeError as exc:
        raise ScenarioError(f"sets.Z: {exc}") from None


def _touch(P: Polytope, Q: Polytope) -> bool:
    """True when two polytopes share at least a boundary point (closed sets intersect)."""
    from scipy.optimize import linprog

    A = np.vstack([P.H, Q.H])
    b = np.concatenate([P.b, Q.b])
    res = linprog(np.zeros(P.dim), A_ub=A, b_ub=b, bounds=[(None, None)] * P.dim, method="highs")
    return bool(res.status == 0)


def _settings(value: Any) -> AbstractionSettings:
    d = _mapping(value, "abstraction")
    known = {f.name: f for f in fields(AbstractionSettings)}
    _no_unknown(d, set(known), "abstraction.")
    kwargs: dict[str, Any] = {}
    for key, v in d.items():
        default = known[key].default
        if isinstance(default, bool):
            ok = isinstance(v, bool)
        elif isinstance(v, bool):
            ok = False  # YAML true/false is not a number
        elif isinstance(default, float):
            ok = isinstance(v, (int, float))
        else:
            ok = isinstance(v, type(default))
        if not ok:
            raise ScenarioError(f"abstraction.{key}: expected {type(default).__name__}, got {v!r}")
        kwargs[key] = float(v) if isinstance(default, float) else v
    s = AbstractionSettings(**kwargs)
    if not 0 <= s.seed <= limits.MAX_SEED:
        raise ScenarioError(f"abstraction.seed: must be an integer in [0, {limits.MAX_SEED}]")
    for key, top in (("planner_iterations", limits.MAX_PLANNER_ITERATIONS), ("planner_time", limits.MAX_PLANNER_TIME),
                     ("max_cover_samples", limits.MAX_COVER_SAMPLES), ("nominal_speed", limits.MAX_ABS_VALUE),
                     ("tube_weight", limits.MAX_ABS_VALUE), ("margin_weight", limits.MAX_ABS_VALUE)):
        if getattr(s, key) > top:
            raise ScenarioError(f"abstraction.{key}: at most {top:g}, got {getattr(s, key)!r}")
    if s.planner not in ("rrtstar", "rrt", "rrtconnect"):
        raise ScenarioError(f"abstraction.planner: expected 'rrtstar', 'rrt' or 'rrtconnect', got {s.planner!r}")
    if not math.isfinite(s.planner_time) or s.planner_time <= 0:
        raise ScenarioError("abstraction.planner_time: must be positive")
    if s.planner_iterations < 1:
        raise ScenarioError("abstraction.planner_iterations: must be at least 1")
    for key in ("tube_weight", "margin_weight", "nominal_speed"):
        if not math.isfinite(getattr(s, key)) or getattr(s, key) < 0:
            raise ScenarioError(f"abstraction.{key}: must be a non-negative number")
    if not 0 < s.speed_fraction <= 1:
        raise ScenarioError("abstraction.speed_fraction: must be in (0, 1]")
    if s.max_cover_samples < 1:
        raise ScenarioError("abstraction.max_cover_samples: must be at least 1")
    if s.max_transition_steps not in (0,) and not 2 <= s.max_transition_steps <= limits.MAX_TRANSITION_STEPS:
        raise ScenarioError(f"abstraction.max_transition_steps: must be 0 (no bound) or a number of steps "
                            f"from 2 to {limits.MAX_TRANSITION_STEPS}, got {s.max_transition_steps}")
    if s.z_max_vertices < 2:
        raise ScenarioError("abstraction.z_max_vertices: must be at least 2")
    return s
