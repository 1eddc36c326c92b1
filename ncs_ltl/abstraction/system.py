"""The saved abstraction: the finite transition system with everything the controller needs.

File format (JSON, one file; ``format`` = ``"ncs_ltl.abstraction/1"``)::

    {
      "format": "ncs_ltl.abstraction/1",
      "scenario_digest": "<sha256 of the scenario mapping>",
      "scenario": {...the scenario mapping, as validated...},
      "model": {"A": [[...]], "B": [[...]]},          # discrete model used
      "Z_vertices": [[...], ...],                      # z_1..z_p (tube vertex order)
      "states": ["R1", ...], "labels": {"R1": "p1", ...}, "init": "R2",
      "transitions": [ {
          "source": "R1", "target": "R2", "exists": true, "reason": null,
          "L": 57,                                     # 0 (and no samples) when missing
          "checks": {"D1": true, "D2": true, "eps0_needed": 0.5, "lp_status": "optimal",
                     "samples": 1, "cover": "single tube", "route_clearance": 0.34, ...},
          "samples": [ {                               # Remark 2: initial tubes cover R_i
              "centers": [[...]] (L+1, n), "eps": [...] (L+1,),
              "vertex_inputs": [[[...]]] (L, p, m), "nominal_inputs": [[...]] (L, m),
              "route": [[...]] (r, n), "margins": [...] (L,) } ] }, ... ],
      "self_loops": [ {"region": "R1", "exists": true, "reason": null,
                       "vertices": [[...]] (q, n), "vertex_inputs": [[...]] (q, m)} ],
      # and in every transition and self-loop entry (abstraction/costs.py):
      "transmissions_lower_bound": 7,                  # int (a transition) or float (a self-loop), or null
      "seed": 0, "package_version": "0.1.0"
    }

Tube ``l`` of a sample is ``X_l = {x : Hz (x - centers[l]) <= eps[l]}`` with
``Z = {z : Hz z <= 1}``; its vertex ``s`` is ``centers[l] + eps[l] * Z_vertices[s]``
and ``vertex_inputs[l, s]`` is the input ``u*_{s,l}`` of Problem 1 at that vertex.
All samples of one transition share the same ``L``. A missing transition has
``exists`` false and ``reason`` one of ``"no route"``, ``"LP infeasible"``,
``"D.1 fails"``, ``"D.2 fails"``; a missing self-loop has ``exists`` false and
its reason. Floats are written with
``repr`` precision, so a save/load round trip is exact. Timings are not stored
(they live on the in-memory objects only), so that the same scenario and seed
give the same file byte for byte.

``transmissions_lower_bound`` (:mod:`ncs_ltl.abstraction.costs`): for a
transition, an int, the fewest sends any scheme with the scenario's horizon
``H`` needs at steps ``0 .. L-1`` of its tubes (a send at entry, silence up to
``X_L``); for a self-loop, a float, ``1 / l`` sends per step of a stay, with
``l <= H`` the region's longest silence; null when the entry does not exist
(or the file predates the field). The planner's ``cost="transmissions"`` reads
it; the certificate recomputes it.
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


@dataclass(frozen=True, eq=False)
class SelfLoop:
    """Robust invariance of a region (IMPLEMENTATION-NOTES section 4)."""

    region: str
    exists: bool
    reason: str | None
    vertices: np.ndarray  # (q, n)
    vertex_inputs: np.ndarray  # (q, m)
    transmissions_lower_bound: float | None = None  # abstraction/costs.py: sends per step of a stay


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
            }
            for t in ab.transitions.values()
        ],
        "self_loops": [
            {"region": s.region, "exists": s.exists, "reason": s.reason,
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
                transmissions_lower_bound=_cost(t.get("transmissions_lower_bound"), int))
        loops = {
            s["region"]: SelfLoop(s["region"], bool(s["exists"]), s["reason"], f(s["vertices"]), f(s["vertex_inputs"]),
                                  _cost(s.get("transmissions_lower_bound"), float))
            for s in d["self_loops"]
        }
        return Abstraction(
            scenario_digest=str(d["scenario_digest"]), scenario_raw=dict(d["scenario"]),
            A=f(d["model"]["A"]), B=f(d["model"]["B"]), Z_vertices=f(d["Z_vertices"]),
            states=tuple(d["states"]), labels=dict(d["labels"]), init=str(d["init"]),
            transitions=transitions, self_loops=loops, seed=int(d.get("seed", 0)),
            build_time_s=float(d.get("build_time_s", 0.0)),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise AbstractionError(f"abstraction file is incomplete or malformed ({type(exc).__name__}: {exc})") from None


def _cost(value: Any, kind: type) -> Any:
    """A stored ``transmissions_lower_bound`` (None when absent); abstraction/costs.py."""
    return None if value is None else kind(value)
