# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Independent re-check of a saved abstraction, from the file alone, with plain numpy.

This module imports only the standard library and numpy: not the builder, not
``geometry``, not scipy. Everything it needs is recomputed from the scenario
mapping stored in the file (sets from their ``box`` / ``linf`` / ``H, b`` /
``vertices`` specification, the discrete model from the continuous one by its own
matrix exponential, vertices and facets by brute-force enumeration), and then
every claim of the file is checked:

- ``digest``: the stored scenario hashes to the stored digest;
- ``model``: the stored ``A``, ``B`` are the (zero-order-hold) model of the scenario;
- ``structure``: states, labels and the initial state match the scenario, every
  ordered pair and every region has its entry, the stored ``Z_vertices`` are the
  vertices of ``Z``, and all samples of a transition share its ``L``;
- for each existing transition ``i -> j`` and each of its samples:
  ``inputs_in_U`` (every vertex input), ``vertex_map`` (every tube vertex
  ``x_{l,s} = c_l + eps_l z_s`` maps with its input into the next tube shrunk by
  ``W``: ``Hz (A x_{l,s} + B u_{l,s} - c_{l+1}) <= eps_{l+1} - h_W(Hz)``),
  ``margins`` (the stored second-stage margins ``d_{l+1} >= 0`` hold: the
  images land ``d_{l+1}`` deeper still),
  ``inside_outer`` (every tube vertex), ``clear`` (every tube is separated from
  every obstacle and every other region), ``terminal`` (the last tube's vertices
  lie in ``R_j``), ``D1`` and ``D2``;
- ``Z``: the stored tube shape is the scenario's polytope, or, for a shape the
  builder computed (``Z: auto`` / ``{lqr: ...}``), a bounded polytope with the
  origin inside whose vertices (enumerated here) are the stored ``Z_vertices``
  (any such shape is sound: the tube checks below use it as stored);
- for each self-loop: ``vertex_inputs_in_U`` and ``invariance``
  (``A v + B u_v in S - W`` for every vertex ``v`` of the stay set ``S``: the
  region, or an inner set ``center + eps Z``, which must lie ``inside`` the
  region); a transition into a region with an inner stay set must end in it
  (``terminal``).
- ``cost`` for each transition and self-loop: the stored
  ``transmissions_lower_bound`` is what its tubes give (abstraction/costs.py),
  recomputed here by other means (see :func:`_check_costs`).

How the set tests are decided: containment of a polytope in a convex set is a
vertex test (exact). Disjointness of a tube and a polytope is shown by a
separating axis among the facet normals of both and, in three dimensions, the
cross products of their edges; this is exact for n <= 3 and, for larger n, sound
but possibly incomplete (a failure may then be a false alarm, never a false
pass). For (D.2) "meets R_j" is "not shown separated" (so the test can only be
stricter) and "misses R_i" needs a strict separation. (D.1) is exact for one
sample (the vertices of ``R_i`` in ``X_0``); for a cover of several samples it is
sampled: every vertex of ``R_i`` and every point of a regular grid in ``R_i``
(``COVER_GRID`` points per axis) must lie in some initial tube.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

#: Absolute tolerance of every inequality (the builder tightens its LPs by 1e-6).
TOL = 1e-9
#: Grid points per axis for the sampled (D.1) test of a multi-sample cover.
COVER_GRID = 41


@dataclass(frozen=True)
class CheckResult:
    """One named check: whether it passed, and what was checked or what failed."""

    name: str
    ok: bool
    detail: str


@dataclass(frozen=True)
class CertificateReport:
    """The outcome of :func:`certify`: every check, and ``ok`` when all passed."""

    path: str
    checks: tuple[CheckResult, ...]

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.checks)

    @property
    def failures(self) -> tuple[CheckResult, ...]:
        return tuple(c for c in self.checks if not c.ok)

    def format(self) -> str:
        """A human-readable table, one line per check, and the verdict."""
        width = max((len(c.name) for c in self.checks), default=4)
        lines = [f"{'PASS' if c.ok else 'FAIL'}  {c.name.ljust(width)}  {c.detail}" for c in self.checks]
        n_bad = len(self.failures)
        lines.append(f"certificate {'OK' if self.ok else 'FAILED'}: {len(self.checks) - n_bad} of "
                     f"{len(self.checks)} checks passed ({self.path})")
        return "\n".join(lines)


class _Bad(Exception):
    """A malformed file: reported as one failed check."""


# ---------------------------------------------------------------- polytopes, numpy only
@dataclass(frozen=True, eq=False)
class _Poly:
    H: np.ndarray  # (k, n), unit rows
    b: np.ndarray  # (k,)
    V: np.ndarray  # (q, n)

    def support(self, D: np.ndarray) -> np.ndarray:
        return (np.atleast_2d(D) @ self.V.T).max(axis=1)


def _unique(rows: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    keep: list[np.ndarray] = []
    for r in rows:
        if not any(np.max(np.abs(r - k)) < tol for k in keep):
            keep.append(r)
    return np.array(keep)


def _vertices_from_h(H: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Vertices by enumerating every n-subset of facets (brute force; the polytopes here are small)."""
    k, n = H.shape
    pts = []
    for idx in itertools.combinations(range(k), n):
        M = H[list(idx)]
        if abs(np.linalg.det(M)) < 1e-12:
            continue
        v = np.linalg.solve(M, b[list(idx)])
        if np.all(H @ v <= b + 1e-9):
            pts.append(v)
    if not pts:
        raise _Bad("a polytope of the scenario has no vertex")
    return _unique(np.array(pts))


def _facets_from_v(V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Facets of the convex hull of V by enumerating hyperplanes through n points (brute force)."""
    q, n = V.shape
    if n == 1:
        return np.array([[1.0], [-1.0]]), np.array([V.max(), -V.min()])
    rows = []
    centre = V.mean(axis=0)
    for idx in itertools.combinations(range(q), n):
        P = V[list(idx)]
        D = P[1:] - P[0]
        _, sv, Vt = np.linalg.svd(D.reshape(n - 1, n), full_matrices=True)
        if sv[-1] < 1e-12:  # the n points do not span a hyperplane
            continue
        normal = Vt[-1]
        off = normal @ P[0]
        if normal @ centre > off:
            normal, off = -normal, -off
        if np.all(V @ normal <= off + 1e-9):
            rows.append(np.r_[normal, off])
    if not rows:
        raise _Bad("vertex list spans no polytope")
    R = _unique(np.array(rows))
    return R[:, :-1], R[:, -1]


def _poly(spec: Any, n: int) -> _Poly:
    if not isinstance(spec, dict):
        raise _Bad("a set of the scenario is not a mapping")
    spec = {k: v for k, v in spec.items() if k != "proposition"}
    eye = np.eye(n)
    if "box" in spec:
        iv = np.asarray(spec["box"], dtype=float).reshape(n, 2)
        lo, hi = iv[:, 0], iv[:, 1]
    elif "linf" in spec:
        r = float(spec["linf"])
        lo, hi = -r * np.ones(n), r * np.ones(n)
    else:
        lo = hi = None
    if lo is not None:
        H = np.vstack([eye, -eye])
        b = np.concatenate([hi, -lo])
        corners = np.array(list(itertools.product(*[(0.0, 1.0)] * n)))
        return _Poly(H, b, lo + corners * (hi - lo))
    if "H" in spec:
        H = np.asarray(spec["H"], dtype=float).reshape(-1, n)
        b = np.asarray(spec["b"], dtype=float).reshape(-1)
        norms = np.linalg.norm(H, axis=1)
        H, b = H / norms[:, None], b / norms
        return _Poly(H, b, _vertices_from_h(H, b))
    if "vertices" in spec:
        pts = np.asarray(spec["vertices"], dtype=float).reshape(-1, n)
        H, b = _facets_from_v(pts)
        return _Poly(H, b, _vertices_from_h(H, b))
    raise _Bad("a set of the scenario has none of box, linf, H/b, vertices")


def _tube_shape(spec: Any, stored: Any, n: int, add) -> _Poly:
    """Z: from the scenario's polytope, or the stored one for a shape the builder computed.

    From the scenario's polytope (and the stored one must equal it), or, for a shape the builder computed
    (``auto``, ``{lqr: ...}``), the stored H-representation with its own vertices.
    """
    computed = spec == "auto" or (isinstance(spec, dict) and "lqr" in spec)
    if stored is not None:
        H = np.asarray(stored["H"], dtype=float).reshape(-1, n)
        b = np.asarray(stored["b"], dtype=float).reshape(-1)
        if H.shape[0] != b.shape[0] or not (np.all(np.isfinite(H)) and np.all(np.isfinite(b))):
            raise _Bad("stored Z: H and b do not fit or are not finite")
    if computed:
        if stored is None:
            raise _Bad("the scenario's Z is computed (auto/lqr) but the file stores no Z")
        ok = bool(np.all(b > TOL))
        norms = np.linalg.norm(H, axis=1)
        Hn, bn = H / norms[:, None], b / norms
        V = _vertices_from_h(Hn, bn)
        bounded = bool(np.all(np.isfinite(V))) and V.shape[0] >= n + 1
        add("Z", ok and bounded, f"computed tube shape ({spec if isinstance(spec, str) else 'lqr'}): "
            f"{H.shape[0]} facets, {V.shape[0]} vertices, origin inside" if ok and bounded
            else "stored Z does not contain the origin in its interior or is not a bounded polytope")
        return _Poly(Hn, bn, V)
    Z = _poly(spec, n)
    if stored is not None:
        norms = np.linalg.norm(H, axis=1)
        same = H.shape == Z.H.shape and np.allclose(H / norms[:, None], Z.H, atol=1e-9) and np.allclose(
            b / norms, Z.b, atol=1e-9)
        # Row order may differ: compare as sets of (normal, offset).
        if not same:
            rows = np.hstack([H / norms[:, None], (b / norms)[:, None]])
            ref = np.hstack([Z.H, Z.b[:, None]])
            same = rows.shape == ref.shape and all(np.min(np.abs(ref - r).max(axis=1)) < 1e-9 for r in rows)
        add("Z", same, "stored Z is the scenario's" if same else "stored Z differs from the scenario's Z")
    return Z


def _edges(P: _Poly) -> np.ndarray:
    """Unit edge directions of a polytope: vertex pairs sharing n-1 independent active facets."""
    n = P.V.shape[1]
    active = np.abs(P.V @ P.H.T - P.b[None, :]) < 1e-8
    dirs = []
    for a, c in itertools.combinations(range(P.V.shape[0]), 2):
        common = active[a] & active[c]
        if common.sum() >= n - 1 and np.linalg.matrix_rank(P.H[common]) == n - 1:
            d = P.V[c] - P.V[a]
            dirs.append(d / np.linalg.norm(d))
    return np.array(dirs).reshape(-1, n)


def _axes(Ztube: _Poly, P: _Poly) -> np.ndarray:
    """Candidate separating directions between a tube (shape Z) and P, both signs, unit length."""
    D = [Ztube.H, P.H]
    n = P.V.shape[1]
    if n == 3:
        E1, E2 = _edges(Ztube), _edges(P)
        if E1.size and E2.size:
            C = np.cross(E1[:, None, :], E2[None, :, :]).reshape(-1, 3)
            norms = np.linalg.norm(C, axis=1)
            C = C[norms > 1e-9] / norms[norms > 1e-9, None]
            D.append(C)
    D = np.vstack(D)
    return np.vstack([D, -D])


def _separation(centers: np.ndarray, eps: np.ndarray, Z: _Poly, P: _Poly, axes: np.ndarray) -> np.ndarray:
    """Largest gap ``min_{y in P} d.y - max_{x in tube} d.x`` over the axes, per tube (> 0: strictly apart)."""
    tube_max = centers @ axes.T + eps[:, None] * Z.support(axes)[None, :]
    p_min = -P.support(-axes)
    return (p_min[None, :] - tube_max).max(axis=1)


# ---------------------------------------------------------------- the model, numpy only
def _expm(M: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of a Taylor series (numpy only, for the small ``Ac h``)."""
    norm = np.linalg.norm(M, 1)
    s = max(0, int(np.ceil(np.log2(norm / 0.5))) if norm > 0.5 else 0)
    X = M / (2.0 ** s)
    E = np.eye(M.shape[0])
    term = np.eye(M.shape[0])
    for k in range(1, 30):
        term = term @ X / k
        E = E + term
    for _ in range(s):
        E = E @ E
    return E


def _model(dyn: dict) -> tuple[np.ndarray, np.ndarray]:
    if "continuous" in dyn:
        Ac = np.asarray(dyn["continuous"]["A"], dtype=float)
        Bc = np.asarray(dyn["continuous"]["B"], dtype=float)
        n, m = Bc.shape
        M = np.zeros((n + m, n + m))
        M[:n, :n], M[:n, n:] = Ac, Bc
        E = _expm(M * float(dyn["period"]))
        return E[:n, :n], E[:n, n:]
    return np.asarray(dyn["discrete"]["A"], dtype=float), np.asarray(dyn["discrete"]["B"], dtype=float)


# ---------------------------------------------------------------- certify
def certify(path: str | Path) -> CertificateReport:
    """Re-verify the abstraction file at ``path`` (see the module docstring for what is checked)."""
    p = Path(path)
    try:
        d = json.loads(p.read_text())
    except FileNotFoundError:
        return CertificateReport(str(p), (CheckResult("file", False, f"{p}: no such file"),))
    except (json.JSONDecodeError, UnicodeDecodeError):
        return CertificateReport(str(p), (CheckResult("file", False, f"{p}: not JSON"),))
    return certify_dict(d, str(p))


def certify_dict(d: Any, label: str = "<document>") -> CertificateReport:
    """Re-verify an abstraction document already parsed from JSON (see :func:`certify`)."""
    checks: list[CheckResult] = []
    try:
        _certify_dict(d, checks)
    except (_Bad, KeyError, TypeError, ValueError, IndexError, np.linalg.LinAlgError) as exc:
        checks.append(CheckResult("file", False, f"malformed abstraction file ({type(exc).__name__}: {exc})"))
    return CertificateReport(label, tuple(checks))


def _certify_dict(d: dict, checks: list[CheckResult]) -> None:
    def add(name: str, ok: bool, detail: str) -> None:
        checks.append(CheckResult(name, bool(ok), detail))

    raw = d["scenario"]
    digest = hashlib.sha256(json.dumps(raw, sort_keys=True, separators=(",", ":")).encode()).hexdigest()
    same_digest = digest == d["scenario_digest"]
    add("digest", same_digest, "stored scenario hashes to the stored digest" if same_digest
        else f"scenario hashes to {digest[:12]}, file says {d['scenario_digest'][:12]}")

    A, B = _model(raw["dynamics"])
    A_f, B_f = np.asarray(d["model"]["A"], dtype=float), np.asarray(d["model"]["B"], dtype=float)
    same = A.shape == A_f.shape and B.shape == B_f.shape and np.allclose(A, A_f, rtol=1e-9, atol=1e-12) \
        and np.allclose(B, B_f, rtol=1e-9, atol=1e-12)
    add("model", same, "stored A, B equal the scenario's discretised model" if same
        else "stored A, B differ from the scenario's model")
    n, m = B.shape

    U = _poly(raw["sets"]["U"], m)
    W = _poly(raw["sets"]["W"], n)
    Z = _tube_shape(raw["sets"]["Z"], d.get("Z"), n, add)
    Hz = Z.H / Z.b[:, None]
    hW = W.support(Hz)
    outer = _poly(raw["workspace"]["outer"], n)
    obstacles = {str(k): _poly(v, n) for k, v in (raw["workspace"].get("obstacles") or {}).items()}
    regions = {str(k): _poly(v, n) for k, v in raw["regions"].items()}
    names = list(regions)
    props = {str(k): (v.get("proposition") or f"p{i}") for i, (k, v) in enumerate(raw["regions"].items(), start=1)}

    # --- structure
    problems = []
    if list(d["states"]) != names:
        problems.append("states differ from the scenario's regions")
    if dict(d["labels"]) != props:
        problems.append("labels differ from the scenario's propositions")
    x0 = np.asarray(raw["x0"], dtype=float)
    inits = [k for k, R in regions.items() if np.all(R.H @ x0 <= R.b + TOL)]
    if d["init"] not in inits:
        problems.append(f"init {d['init']!r} does not contain x0")
    Zv = np.asarray(d["Z_vertices"], dtype=float).reshape(-1, n)
    if Zv.shape[0] != Z.V.shape[0] or not all(np.min(np.abs(Z.V - v).max(axis=1)) < 1e-9 for v in Zv):
        problems.append("Z_vertices are not the vertices of Z")
    trans = {(t["source"], t["target"]): t for t in d["transitions"]}
    wanted = {(a, b) for a in names for b in names if a != b}
    if set(trans) != wanted or len(d["transitions"]) != len(wanted):
        problems.append("transitions do not list every ordered pair of regions exactly once")
    loops = {s["region"]: s for s in d["self_loops"]}
    if set(loops) != set(names):
        problems.append("self_loops do not list every region exactly once")
    add("structure", not problems, "; ".join(problems) or
        f"{len(names)} states, {len(wanted)} pairs, {len(names)} self-loops, |Z vertices| = {Zv.shape[0]}")

    # Stay sets: the region, or an inner set center + eps Z; transitions into a region end in its stay set.
    stays: dict[str, _Poly] = {}
    for name in names:
        s = loops.get(name)
        if s is not None and s.get("exists") and s.get("center") is not None:
            c = np.asarray(s["center"], dtype=float).reshape(n)
            e = float(s["eps"])
            if not (np.all(np.isfinite(c)) and np.isfinite(e) and e > 0):
                raise _Bad(f"self-loop {name}: center/eps are not finite with eps > 0")
            stays[name] = _Poly(Hz / np.linalg.norm(Hz, axis=1)[:, None],
                                (e + Hz @ c) / np.linalg.norm(Hz, axis=1), c + e * Z.V)
        else:
            stays[name] = regions[name]

    # Separating axes per blocking polytope are computed once.
    axes = {("O", k): _axes(Z, P) for k, P in obstacles.items()}
    axes.update({("R", k): _axes(Z, P) for k, P in regions.items()})

    # --- transitions
    for (src, dst), t in sorted(trans.items(), key=lambda kv: (names.index(kv[0][0]), names.index(kv[0][1]))):
        label = f"{src}->{dst}"
        if not t["exists"]:
            add(f"{label}", bool(t.get("reason")), f"missing transition, reason: {t.get('reason')!r}")
            continue
        _check_transition(label, t, A, B, Hz, hW, Z, Zv, U, outer, obstacles, regions, src, dst, axes, add,
                          stays[dst])

    # --- self-loops
    for name in names:
        s = loops.get(name)
        if s is None:
            continue
        label = f"{name}->{name}"
        if not s["exists"]:
            add(label, bool(s.get("reason")), f"no self-loop, reason: {s.get('reason')!r}")
            continue
        R = regions[name]
        V = np.asarray(s["vertices"], dtype=float).reshape(-1, n)
        Uv = np.asarray(s["vertex_inputs"], dtype=float).reshape(-1, m)
        S = stays[name]
        if S is not R:  # an inner stay set center + eps Z: inside the region
            worst_in = float((R.b[None, :] - S.V @ R.H.T).min())
            add(f"{label} inside", worst_in >= -TOL,
                f"stay set center + eps Z (eps = {float(s['eps']):.4g}) inside {name} (worst slack {worst_in:.3g})")
        same = V.shape[0] == S.V.shape[0] and all(np.min(np.abs(V - v).max(axis=1)) < 1e-9 for v in S.V)
        in_u = Uv.shape[0] == V.shape[0] and bool(np.all(Uv @ U.H.T <= U.b + TOL))
        what = f"{name}" if S is R else "its stay set"
        add(f"{label} vertex_inputs_in_U", same and in_u,
            f"{V.shape[0]} vertices of {what}, inputs in U" if same and in_u
            else (f"stored vertices are not the vertices of {what}" if not same else "a vertex input is outside U"))
        if same and Uv.shape[0] == V.shape[0]:
            nxt = V @ A.T + Uv @ B.T
            slack = (S.b - W.support(S.H))[None, :] - nxt @ S.H.T
            worst = float(slack.min())
            add(f"{label} invariance", worst >= -TOL,
                f"A v + B u_v in {what} - W for every vertex (worst slack {worst:.3g})")

    _check_costs(trans, loops, names, A, W, Z, stays, int(raw.get("horizon", 10)), add)  # costs.py's field
    _check_pace(trans, names, raw, add)


def _check_transition(label, t, A, B, Hz, hW, Z, Zv, U, outer, obstacles, regions, src, dst, axes, add,
                      terminal: _Poly) -> None:
    n, m = B.shape
    samples = t["samples"]
    L = int(t["L"])
    if not samples:
        add(f"{label} samples", False, "an existing transition has no tube sample")
        return
    Ri, Rj = regions[src], regions[dst]
    others = [k for k in regions if k not in (src, dst)]
    init_tubes = []
    for k, s in enumerate(samples):
        tag = f"{label}[{k}]" if len(samples) > 1 else label
        c = np.asarray(s["centers"], dtype=float)
        eps = np.asarray(s["eps"], dtype=float)
        u = np.asarray(s["vertex_inputs"], dtype=float)
        p = Zv.shape[0]
        if c.shape != (L + 1, n) or eps.shape != (L + 1,) or u.shape != (L, p, m):
            add(f"{tag} shapes", False,
                f"centers {c.shape}, eps {eps.shape}, vertex_inputs {u.shape} do not fit L = {L}")
            continue
        finite = bool(np.all(np.isfinite(c)) and np.all(np.isfinite(eps)) and np.all(np.isfinite(u)))
        add(f"{tag} numbers", finite and bool(np.all(eps >= 0)),
            f"L = {L}, all numbers finite, eps >= 0" if finite and np.all(eps >= 0) else "NaN/inf or negative eps")
        if not finite:
            continue
        init_tubes.append((c[0], eps[0]))
        # Inputs in U (eq. constraint_u).
        worst_u = float((U.b[None, :] - u.reshape(-1, m) @ U.H.T).min())
        add(f"{tag} inputs_in_U", worst_u >= -TOL, f"{L * p} vertex inputs in U (worst slack {worst_u:.3g})")
        # Tube vertices x_{l,s} = c_l + eps_l z_s, shape (L+1, p, n).
        X = c[:, None, :] + eps[:, None, None] * Zv[None, :, :]
        # Vertex map (eq. constraint): Hz (A x + B u - c_{l+1}) <= eps_{l+1} - h_W(Hz).
        Y = X[:-1] @ A.T + u @ B.T - c[1:, None, :]
        slack = (eps[1:, None, None] - hW[None, None, :]) - Y @ Hz.T
        worst = float(slack.min())
        add(f"{tag} vertex_map", worst >= -TOL,
            f"every vertex maps into the next tube shrunk by W (worst slack {worst:.3g})")
        # Stored landing margins d_{l+1} (second stage): the images land d deeper still.
        d = np.asarray(s.get("margins", np.zeros(L)), dtype=float)
        if d.shape == (L,) and np.all(np.isfinite(d)):
            worst_d = float((slack - d[:, None, None]).min())
            add(f"{tag} margins", worst_d >= -TOL and bool(np.all(d >= 0)),
                f"images land at least the stored margins inside (worst slack {worst_d:.3g})")
        else:
            add(f"{tag} margins", False, f"margins have shape {d.shape}, expected ({L},), or are not finite")
        # Inside the outer polytope.
        worst_o = float((outer.b[None, None, :] - X @ outer.H.T).min())
        add(f"{tag} inside_outer", worst_o >= -TOL, f"every tube vertex in the outer set (worst slack {worst_o:.3g})")
        # Clear of obstacles and other regions (eps_bar constraint).
        bad = []
        for kind, key in [("O", o) for o in obstacles] + [("R", r) for r in others]:
            P = obstacles[key] if kind == "O" else regions[key]
            gap = _separation(c, eps, Z, P, axes[(kind, key)])
            if np.any(gap < -TOL):
                bad.append(f"tube {int(np.argmin(gap))} meets {key}")
        add(f"{tag} clear", not bad, "; ".join(bad) or
            f"all {L + 1} tubes clear of {len(obstacles)} obstacles and {len(others)} other regions")
        # Terminal tube inside R_j, or inside its inner stay set when it has one (then also inside R_j).
        worst_t = float((terminal.b[None, :] - X[-1] @ terminal.H.T).min())
        where = dst if terminal is Rj else f"the stay set of {dst}"
        add(f"{tag} terminal", worst_t >= -TOL, f"last tube inside {where} (worst slack {worst_t:.3g})")
        # (D.2).
        if L >= 2:
            gap_j = _separation(c[1:L], eps[1:L], Z, Rj, axes[("R", dst)])
            meets = gap_j <= TOL  # not shown strictly apart: counted as meeting R_j
            if np.any(meets):
                first = int(np.argmax(meets))
                gap_i = _separation(c[1:L][first:], eps[1:L][first:], Z, Ri, axes[("R", src)])
                ok2 = bool(np.all(gap_i > TOL))
                detail = (f"tubes from step {first + 1} (first to meet {dst}) to {L - 1} miss {src}" if ok2 else
                          f"tube {first + 1 + int(np.argmin(gap_i))} meets {src} after tube {first + 1} met {dst}")
            else:
                ok2, detail = True, f"no inner tube meets {dst}"
        else:
            ok2, detail = True, "L < 2: no inner tube"
        add(f"{tag} D2", ok2, detail)

    # (D.1).
    if not init_tubes:
        return
    if len(samples) == 1:
        c0, e0 = init_tubes[0]
        worst = float((e0 - (Ri.V - c0) @ Hz.T).min())
        add(f"{label} D1", worst >= -TOL, f"{src} inside X_0: all {Ri.V.shape[0]} vertices (worst slack {worst:.3g})")
        return
    lo, hi = Ri.V.min(axis=0), Ri.V.max(axis=0)
    axes_pts = [np.linspace(lo[i], hi[i], COVER_GRID) for i in range(n)]
    G = np.stack(np.meshgrid(*axes_pts, indexing="ij"), axis=-1).reshape(-1, n)
    G = G[np.all(G @ Ri.H.T <= Ri.b + TOL, axis=1)]
    pts = np.vstack([Ri.V, G])
    covered = np.zeros(pts.shape[0], dtype=bool)
    for c0, e0 in init_tubes:
        covered |= np.all((pts - c0) @ Hz.T <= e0 + TOL, axis=1)
    add(f"{label} D1", bool(covered.all()),
        f"cover of {src} by {len(init_tubes)} initial tubes, sampled: {Ri.V.shape[0]} vertices and "
        f"{G.shape[0]} grid points, {int((~covered).sum())} uncovered")


# ---------------------------------------------------------------- stored transmission costs (abstraction/costs.py)
def _centred_fit(H: np.ndarray, s: np.ndarray) -> float:
    """``min_y max_i (H_i y + s_i)``, numpy only, by LP duality.

    The largest ``lam . s`` over the vertices of ``{lam >= 0, sum lam = 1, H^T lam = 0}``, enumerated as
    bases of n + 1 rows (the builder solves the LP).
    """
    k, n = H.shape
    M = np.vstack([H.T, np.ones((1, k))])
    rhs = np.zeros(n + 1)
    rhs[-1] = 1.0
    best = -np.inf
    for idx in itertools.combinations(range(k), n + 1):
        Mj = M[:, list(idx)]
        if abs(np.linalg.det(Mj)) < 1e-12:
            continue
        lam = np.linalg.solve(Mj, rhs)
        if np.all(lam >= -1e-12):
            best = max(best, float(lam @ s[list(idx)]))
    return best


def _sends(fit: np.ndarray, horizon: int, send_at_end: bool) -> int:
    """Fewest sends over steps 0..N with a send at 0 (and at N when ``send_at_end``), by forward relaxation."""
    N = fit.shape[0] - 1
    best = np.full(N + 1, 1 << 30)
    best[0] = 1
    for k in range(N):  # best[k]: fewest sends in [0, k] ending with a send at k
        for l in range(1, horizon + 1):
            if k + l > N:
                if not send_at_end:
                    best[N] = min(best[N], best[k])  # silent through the end
                break
            if fit[k + l] < l:
                break
            best[k + l] = min(best[k + l], best[k] + 1)
    return int(best[N])


def _check_costs(trans, loops, names, A, W, Z, stays, horizon, add) -> None:
    """Each stored ``transmissions_lower_bound`` against the value its tubes give (see abstraction/costs.py).

    ``fit_l`` = the largest ``j <= H`` such that ``W_j`` fits, centred at the best point, in tube ``l`` of
    some start sample (at least 1); a transition's cost is the fewest sends at its steps ``0 .. L-1`` given
    a send at step 0 and one at ``L``; a self-loop's is ``1 / l`` for the longest such silence ``l`` in its
    stay set (the region or an inner set).
    The stored value must lie between the results with the fit test relaxed and tightened by ``COST_TOL``
    (the builder's LPs are solved to about that tolerance).
    """
    Hz = Z.H / Z.b[:, None]

    def reach(D: np.ndarray) -> np.ndarray:  # S[j, i] = h_{W_j}(D_i), j = 0..H
        S = np.zeros((horizon + 1, D.shape[0]))
        Dj = D.copy()
        for j in range(1, horizon + 1):
            S[j] = S[j - 1] + W.support(Dj)
            Dj = Dj @ A
        return S

    Sz = reach(Hz)
    e = np.array([_centred_fit(Hz, Sz[j]) for j in range(1, horizon + 1)])
    for (src, dst), t in sorted(trans.items(), key=lambda kv: (names.index(kv[0][0]), names.index(kv[0][1]))):
        if not t["exists"] or not t["samples"]:
            continue
        stored = t.get("transmissions_lower_bound")
        got = []
        for tol in (COST_TOL, -COST_TOL):
            fits = [np.maximum(np.cumprod(np.asarray(s["eps"], dtype=float)[:, None] >= e[None, :] - tol,
                                          axis=1).sum(axis=1), 1) for s in t["samples"]]
            got.append(_sends(np.max(np.stack(fits), axis=0), horizon, True) - 1)
        ok = stored is not None and got[0] <= stored <= got[1]
        add(f"{src}->{dst} cost", ok, f"transmissions_lower_bound {stored} = fewest sends on its tubes "
            f"(H = {horizon}), recomputed {got[0]}" + ("" if got[0] == got[1] else f"..{got[1]}"))
    for name in names:
        s = loops.get(name)
        if s is None or not s["exists"]:
            continue
        R = stays[name]
        S = reach(R.H)
        got = []
        for tol in (COST_TOL, -COST_TOL):
            silence = 1
            for j in range(1, horizon + 1):
                if _centred_fit(R.H, S[j] - R.b) > tol:
                    break
                silence = j
            got.append(1.0 / silence)
        stored = s.get("transmissions_lower_bound")
        ok = stored is not None and got[0] - 1e-12 <= float(stored) <= got[1] + 1e-12
        add(f"{name}->{name} cost", ok, f"transmissions_lower_bound {stored} = 1 / the longest silence in {name} "
            f"(H = {horizon}), recomputed {got[0]:.6g}")


def _check_pace(trans, names, raw, add) -> None:
    """Each stored ``nominal_speed`` gives the stored ``L``, and ``L`` keeps ``max_transition_steps``.

    ``L = max(2, ceil(|route| / ((1 - 0.2) v)))`` with ``|route|`` the Euclidean length of a sample's route
    (the nominal's trapezoidal profile ramps over a fifth of the steps at each end), the largest over the
    samples, ``v`` the speed per step (per second times the period). Which speed the build chose is not
    re-derived here; that the speed stored is the one the tubes were built for is.
    """
    dyn = raw["dynamics"]
    period = float(dyn.get("period", 0.0)) if "continuous" in dyn else 0.0
    bound = int((raw.get("abstraction") or {}).get("max_transition_steps", 0))
    for (src, dst), t in sorted(trans.items(), key=lambda kv: (names.index(kv[0][0]), names.index(kv[0][1]))):
        if not t["exists"] or t.get("nominal_speed") is None:
            continue
        v = float(t["nominal_speed"]) * (period if period > 0 else 1.0)
        L = int(t["L"])
        lo = hi = 2
        for smp in t["samples"]:
            r = np.asarray(smp["route"], dtype=float)
            x = float(np.linalg.norm(np.diff(r, axis=0), axis=1).sum()) / (0.8 * v) if v > 0 else np.inf
            lo, hi = max(lo, int(np.ceil(x - 1e-9))), max(hi, int(np.ceil(x + 1e-9)))
        ok = v > 0 and lo <= L <= hi and (not bound or L <= bound)
        add(f"{src}->{dst} pace", ok, f"L = {L} is what nominal_speed {t['nominal_speed']:.6g} gives on its route "
            f"(recomputed {lo}" + ("" if lo == hi else f"..{hi}") + ")" + (f", at most max_transition_steps {bound}"
                                                                           if bound else ""))


#: Slack of the recomputed fit test (state units), both ways.
COST_TOL = 1e-7
