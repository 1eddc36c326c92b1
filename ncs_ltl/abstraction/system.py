# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The saved abstraction: the finite transition system with everything the controller needs.

File format (JSON, one file; ``format`` = ``"ncs_ltl.abstraction/2"``)::

    {
      "format": "ncs_ltl.abstraction/2",
      "scenario_digest": "<sha256 of the scenario mapping>",
      "scenario": {...the scenario mapping, as validated...},
      "model": {"A": [[...]], "B": [[...]]},          # discrete model used
      "Z": {"H": [[...]] (q, n), "b": [...] (q,)},     # the tube shape Z = {z : H z <= b} used
      "Z_vertices": [[...], ...] (p, n),               # z_1..z_p (tube vertex order)
      "states": ["R1", ...], "labels": {"R1": "p1", ...}, "init": "R2",
      "transitions": [ {
          "source": "R1", "target": "R2", "exists": true, "reason": null,
          "L": 57,                                     # 0 (and no samples) when missing
          "checks": {"D1": true, "D2": true, "eps0_needed": 0.5, "lp_status": "optimal",
                     "samples": 1, "cover": "single tube", "route_clearance": 0.34,
                     "route_planner": "straight" | "ompl" | "grid" | "",
                     "route_levels_tried": 1, "terminal": "R2" | "stay set of R2",
                     "slowdown": 1.0, "nominal": "ok" | "QP infeasible", ...},
          "samples": [ {                               # Remark 2: initial tubes cover R_i
              "centers": [[...]] (L+1, n), "eps": [...] (L+1,),
              "vertex_inputs": [[[...]]] (L, p, m), "nominal_inputs": [[...]] (L, m),
              "route": [[...]] (r, n), "margins": [...] (L,) } ] }, ... ],
      "self_loops": [ {"region": "R1", "exists": true, "reason": null,
                       "center": null or [...] (n,), "eps": null or float,
                       "vertices": [[...]] (q, n), "vertex_inputs": [[...]] (q, m)} ],
      # and in every transition and self-loop entry (abstraction/costs.py):
      "transmissions_lower_bound": 7,                  # int (a transition) or float (a self-loop), or null
      # and in every transition entry (the pace, abstraction/build.py):
      "nominal_speed": 3.0,                            # the nominal's peak speed, or null when missing
      "seed": 0, "package_version": "0.1.0"
    }

Tube ``l`` of a sample is ``X_l = {x : Hz (x - centers[l]) <= eps[l]}`` with
``Z = {z : Hz z <= 1}`` (``Hz = Z.H / Z.b`` row by row); its vertex ``s`` is
``centers[l] + eps[l] * Z_vertices[s]`` and ``vertex_inputs[l, s]`` is the input
``u*_{s,l}`` of Problem 1 at that vertex. All samples of one transition share the
same ``L``.

A self-loop is the stay set ``S`` of its region with the vertex inputs that keep
it robustly invariant (``A v + B u_v in S - W`` for every vertex ``v``):

- ``center`` and ``eps`` null: ``S`` is the region itself (the paper's
  self-loop, IMPLEMENTATION-NOTES section 4); ``vertices`` are the region's.
- ``center`` (shape (n,)) and ``eps`` (float > 0) given: ``S = center + eps Z``
  is an *inner stay set*, a subset of the region (section 9), used when the
  region itself is not robustly invariant; ``vertices[s] = center + eps *
  Z_vertices[s]`` (the same order as ``Z_vertices``). Every existing transition
  into that region then ends inside ``S`` (its terminal set is ``S``, not the
  region, and ``checks["terminal"]`` says so), so a stay can follow any arrival.

A missing transition has ``exists`` false and ``reason`` one of ``"no path"``
(no route with clearance in the free space), ``"no feasible nominal (<the bound
it breaks>)"``, ``"LP infeasible"``, ``"D.1 fails"``, ``"D.2 fails"``; a missing
self-loop has ``exists`` false and its reason. Floats are written with ``repr``
precision, so a save/load round trip is exact. Timings are not stored (they
live on the in-memory objects only), so that the same scenario and seed give the
same file byte for byte, whatever the number of workers.

``checks`` is informative (a flat mapping of strings, numbers, booleans); only
``D1``/``D2`` are read back (by the command's table). ``"Z"`` is null only in
files written from hand-built abstractions without a stored shape.

Format history: ``/1`` had no ``"Z"`` entry, no ``center``/``eps`` in
self-loops (every stay set was its region) and no stored transmission costs;
such files are refused (rebuild them with ``ncs-ltl abstract``). ``/2`` adds
``"Z"`` (object with ``"H"``: list of q lists of n floats, ``"b"``: list of q
floats, every ``b > 0``) and, per self-loop,
``"center"`` (null or list of n floats) and ``"eps"`` (null or float > 0), both
null or both given.

``transmissions_lower_bound`` (:mod:`ncs_ltl.abstraction.costs`): for a
transition, an int, the fewest sends any scheme with the scenario's horizon
``H`` needs at steps ``0 .. L-1`` of its tubes (a send at entry, silence up to
``X_L``); for a self-loop, a float, ``1 / l`` sends per step of a stay, with
``l <= H`` the stay set's longest silence; null when the entry does not exist
(or the file predates the field). The planner's ``cost="transmissions"`` reads
it; the certificate recomputes it.

``nominal_speed`` (a transition; :mod:`ncs_ltl.abstraction.build`): the peak
speed of its nominal trajectory in the units of the scenario's
``abstraction.nominal_speed`` (per second; per step for a model without a
period), from which ``L`` follows (``L = max(2, ceil(|route| / (0.8 v)))`` per
sample, the largest over the samples); with the automatic pace it is the speed
the build chose for that transition (fewest sends on its tubes), otherwise the
given speed or its slow-down. Null when the transition is missing (or the file
predates the field). The certificate checks that it gives the stored ``L``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__, safeio
from ..config import Scenario
from ..errors import AbstractionError
from ..transition_system import TransitionSystem
from .validate import FORMAT, check_abstraction


@dataclass(frozen=True, eq=False)
class TubeSample:
    """One tube sequence (one start sample) of a transition.

    Attributes
    ----------
    centers : ndarray, shape (L+1, n)
        Nominal states ``xhat_0 .. xhat_L``.
    eps : ndarray, shape (L+1,)
        Tube sizes ``eps_0 .. eps_L``.
    vertex_inputs : ndarray, shape (L, p, m)
        ``u*_{s,l}`` for tube ``l`` and Z-vertex ``s``.
    nominal_inputs : ndarray, shape (L, m)
        ``uhat_0 .. uhat_{L-1}``.
    route : ndarray, shape (r, n)
        The OMPL route the nominal trajectory follows.
    margins : ndarray, shape (L,)
        Second-stage margins ``d_{l+1} >= 0`` (zeros when not used).
    """

    centers: np.ndarray
    eps: np.ndarray
    vertex_inputs: np.ndarray
    nominal_inputs: np.ndarray
    route: np.ndarray
    margins: np.ndarray

    @property
    def L(self) -> int:
        return int(self.eps.shape[0] - 1)


@dataclass(frozen=True, eq=False)
class Transition:
    """Reachability result for an ordered pair ``(R_i, R_j)``, ``i != j``."""

    source: str
    target: str
    exists: bool
    reason: str | None
    L: int
    samples: tuple[TubeSample, ...]
    checks: dict[str, Any] = field(default_factory=dict)
    time_s: float = 0.0
    transmissions_lower_bound: int | None = None  # abstraction/costs.py
    nominal_speed: float | None = None  # the nominal's peak speed (the pace chosen by the build)


@dataclass(frozen=True, eq=False)
class SelfLoop:
    """Robust invariance of a region or of an inner stay set (IMPLEMENTATION-NOTES sections 4 and 9).

    Attributes
    ----------
    vertices : ndarray, shape (q, n)
        Vertices of the stay set ``S``.
    vertex_inputs : ndarray, shape (q, m)
    center : ndarray, shape (n,), or None
        With ``eps``: ``S = center + eps Z`` inside the region; None: ``S`` is the region.
    eps : float or None
    """

    region: str
    exists: bool
    reason: str | None
    vertices: np.ndarray  # (q, n)
    vertex_inputs: np.ndarray  # (q, m)
    transmissions_lower_bound: float | None = None  # abstraction/costs.py: sends per step of a stay
    center: np.ndarray | None = None
    eps: float | None = None

    @property
    def inner(self) -> bool:
        """Whether the stay set is an inner set ``center + eps Z`` rather than the region."""
        return self.center is not None


@dataclass(frozen=True, eq=False)
class Abstraction:
    """The finite transition system of Section IV with its tubes."""

    scenario_digest: str
    scenario_raw: dict
    A: np.ndarray
    B: np.ndarray
    Z_vertices: np.ndarray
    states: tuple[str, ...]
    labels: dict[str, str]
    init: str
    transitions: dict[tuple[str, str], Transition]
    self_loops: dict[str, SelfLoop]
    seed: int = 0
    build_time_s: float = 0.0
    Z_H: np.ndarray | None = None  # (q, n); None for a format-1 file (then the scenario's Z)
    Z_b: np.ndarray | None = None  # (q,)

    def transition_system(self) -> TransitionSystem:
        """The symbolic part (states, labels, initial state, existing edges)."""
        edges = {k for k, t in self.transitions.items() if t.exists}
        edges |= {(r, r) for r, s in self.self_loops.items() if s.exists}
        return TransitionSystem(self.states, dict(self.labels), self.init, frozenset(edges))

    def check_scenario(self, scenario: Scenario) -> None:
        """Refuse to serve a scenario other than the one this abstraction was built from."""
        if scenario.digest != self.scenario_digest:
            raise AbstractionError(
                f"abstraction was built for scenario {self.scenario_digest[:12]}, "
                f"not for {scenario.name!r} ({scenario.digest[:12]}): rebuild it with 'ncs-ltl abstract'"
            )
        same_z = _same_rows(scenario.Z.vertices, self.Z_vertices)
        if self.Z_H is not None and self.Z_b is not None:
            same_z = same_z and _same_rows(np.column_stack([scenario.Z.H, scenario.Z.b]),
                                           np.column_stack([self.Z_H, self.Z_b]))
        if not same_z:
            raise AbstractionError("the tube shape Z computed from the scenario differs from the one stored in the "
                                   "abstraction (another numerical library?): rebuild it with 'ncs-ltl abstract'")


def _same_rows(P: np.ndarray, Q: np.ndarray, tol: float = 1e-9) -> bool:
    """The same set of rows, in any order (to ``tol``)."""
    P, Q = np.atleast_2d(np.asarray(P, dtype=float)), np.atleast_2d(np.asarray(Q, dtype=float))
    if P.shape != Q.shape:
        return False
    return all(np.min(np.abs(Q - r).max(axis=1)) <= tol for r in P) and all(
        np.min(np.abs(P - r).max(axis=1)) <= tol for r in Q)


# ---------------------------------------------------------------- save / load
def _arr(a: np.ndarray) -> Any:
    return np.asarray(a, dtype=float).tolist()


def to_json_dict(ab: Abstraction) -> dict:
    return {
        "format": FORMAT,
        "package_version": __version__,
        "scenario_digest": ab.scenario_digest,
        "scenario": ab.scenario_raw,
        "model": {"A": _arr(ab.A), "B": _arr(ab.B)},
        "Z": None if ab.Z_H is None else {"H": _arr(ab.Z_H), "b": _arr(ab.Z_b)},
        "Z_vertices": _arr(ab.Z_vertices),
        "states": list(ab.states),
        "labels": dict(ab.labels),
        "init": ab.init,
        "transitions": [
            {
                "source": t.source, "target": t.target, "exists": t.exists, "reason": t.reason,
                "L": t.L, "checks": t.checks,
                "samples": [
                    {
                        "centers": _arr(s.centers), "eps": _arr(s.eps),
                        "vertex_inputs": _arr(s.vertex_inputs), "nominal_inputs": _arr(s.nominal_inputs),
                        "route": _arr(s.route), "margins": _arr(s.margins),
                    }
                    for s in t.samples
                ],
                "transmissions_lower_bound": t.transmissions_lower_bound,
                "nominal_speed": t.nominal_speed,
            }
            for t in ab.transitions.values()
        ],
        "self_loops": [
            {"region": s.region, "exists": s.exists, "reason": s.reason,
             "center": None if s.center is None else _arr(s.center), "eps": None if s.eps is None else float(s.eps),
             "vertices": _arr(s.vertices), "vertex_inputs": _arr(s.vertex_inputs),
             "transmissions_lower_bound": s.transmissions_lower_bound}
            for s in ab.self_loops.values()
        ],
        "seed": ab.seed,
    }


def save_abstraction(ab: Abstraction, path: str | Path) -> Path:
    """Write the abstraction as one JSON file (written to a temporary name, then renamed)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(p.name + ".tmp")
    tmp.write_text(json.dumps(to_json_dict(ab), indent=None, separators=(",", ":")))
    tmp.replace(p)
    return p


def load_abstraction(path: str | Path, scenario: Scenario | None = None) -> Abstraction:
    """Read an abstraction file; with ``scenario``, refuse a file built for another one."""
    p = Path(path)
    d = safeio.load_json(p, limit=safeio.MAX_ABSTRACTION_BYTES, error=AbstractionError, what="abstraction file")
    try:
        ab = from_json_dict(d)
    except AbstractionError as exc:
        raise AbstractionError(f"{p}: {exc}") from None
    if scenario is not None:
        ab.check_scenario(scenario)
    return ab


def from_json_dict(d: Any) -> Abstraction:
    """The abstraction of a parsed file, after the gate of :mod:`.validate` (schema, consistency, certificate)."""
    check_abstraction(d)
    try:
        f = lambda x: np.asarray(x, dtype=float)  # noqa: E731
        transitions: dict[tuple[str, str], Transition] = {}
        for t in d["transitions"]:
            samples = tuple(
                TubeSample(f(s["centers"]), f(s["eps"]), f(s["vertex_inputs"]), f(s["nominal_inputs"]),
                           f(s["route"]), f(s["margins"]))
                for s in t["samples"]
            )
            transitions[(t["source"], t["target"])] = Transition(
                t["source"], t["target"], bool(t["exists"]), t["reason"], int(t["L"]), samples,
                dict(t["checks"]), float(t.get("time_s", 0.0)),
                transmissions_lower_bound=_cost(t.get("transmissions_lower_bound"), int),
                nominal_speed=_cost(t.get("nominal_speed"), float))
        loops = {
            s["region"]: SelfLoop(s["region"], bool(s["exists"]), s["reason"], f(s["vertices"]), f(s["vertex_inputs"]),
                                  _cost(s.get("transmissions_lower_bound"), float),
                                  None if s.get("center") is None else f(s["center"]),
                                  None if s.get("eps") is None else float(s["eps"]))
            for s in d["self_loops"]
        }
        z = d.get("Z")
        return Abstraction(
            scenario_digest=str(d["scenario_digest"]), scenario_raw=dict(d["scenario"]),
            A=f(d["model"]["A"]), B=f(d["model"]["B"]), Z_vertices=f(d["Z_vertices"]),
            states=tuple(d["states"]), labels=dict(d["labels"]), init=str(d["init"]),
            transitions=transitions, self_loops=loops, seed=int(d.get("seed", 0)),
            build_time_s=float(d.get("build_time_s", 0.0)),
            Z_H=None if z is None else f(z["H"]), Z_b=None if z is None else f(z["b"]),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise AbstractionError(f"abstraction file is incomplete or malformed ({type(exc).__name__}: {exc})") from None


def _cost(value: Any, kind: type) -> Any:
    """A stored ``transmissions_lower_bound`` (None when absent); abstraction/costs.py."""
    return None if value is None else kind(value)
