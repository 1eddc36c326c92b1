# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Convex polytopes in H-representation, with the operations the paper needs.

Every set in the method (regions, obstacles, tubes, U, W, Z) is a convex
polytope ``{x : H x <= b}``. Vertices are computed once and cached (exactly for
boxes, with scipy's ``HalfspaceIntersection`` otherwise). Support functions,
Pontryagin differences and gauge distances follow
``IMPLEMENTATION-NOTES.md`` section 2.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError

from .errors import GeometryError

FloatArray = NDArray[np.float64]

#: Tolerance for membership and inclusion tests (absolute, in state units).
TOL = 1e-9


def _as_matrix(value: ArrayLike, name: str) -> FloatArray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 2:
        raise GeometryError(f"{name}: expected a 2-D array, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise GeometryError(f"{name}: contains NaN or infinite values")
    return arr


@dataclass(frozen=True, eq=False)
class Polytope:
    """A convex polytope ``{x : H x <= b}``.

    Attributes
    ----------
    H : ndarray, shape (k, n)
        Facet normals, each row scaled to unit Euclidean norm.
    b : ndarray, shape (k,)
        Offsets.
    box : tuple of ndarray or None
        ``(lo, hi)`` when the polytope is an axis-aligned box (exact vertices
        and closed-form distances are then used).
    """

    H: FloatArray
    b: FloatArray
    box: tuple[FloatArray, FloatArray] | None = None

    # ------------------------------------------------------------ builders
    @staticmethod
    def from_hrep(H: ArrayLike, b: ArrayLike) -> "Polytope":
        """Build from ``H x <= b``; rows are normalised and zero rows rejected."""
        Hm = _as_matrix(H, "H")
        bv = np.asarray(b, dtype=float).reshape(-1)
        if bv.shape[0] != Hm.shape[0]:
            raise GeometryError(f"H has {Hm.shape[0]} rows but b has {bv.shape[0]} entries")
        if not np.all(np.isfinite(bv)):
            raise GeometryError("b: contains NaN or infinite values")
        norms = np.linalg.norm(Hm, axis=1)
        if np.any(norms < 1e-12):
            raise GeometryError("H has a zero row")
        Hn, bn = Hm / norms[:, None], bv / norms
        box = _detect_box(Hn, bn)
        return Polytope(Hn, bn, box)

    @staticmethod
    def from_box(lo: ArrayLike, hi: ArrayLike) -> "Polytope":
        """The box ``{x : lo <= x <= hi}``."""
        lo_v = np.asarray(lo, dtype=float).reshape(-1)
        hi_v = np.asarray(hi, dtype=float).reshape(-1)
        if lo_v.shape != hi_v.shape:
            raise GeometryError("box: lower and upper corners differ in size")
        if not (np.all(np.isfinite(lo_v)) and np.all(np.isfinite(hi_v))):
            raise GeometryError("box: contains NaN or infinite values")
        if np.any(hi_v <= lo_v):
            raise GeometryError("box: empty (some upper bound is not above its lower bound)")
        n = lo_v.size
        eye = np.eye(n)
        return Polytope(np.vstack([eye, -eye]), np.concatenate([hi_v, -lo_v]), (lo_v, hi_v))

    @staticmethod
    def from_vertices(V: ArrayLike) -> "Polytope":
        """Convex hull of the rows of ``V`` (full-dimensional)."""
        Vm = _as_matrix(V, "vertices")
        n = Vm.shape[1]
        if n == 1:
            return Polytope.from_box([Vm.min()], [Vm.max()])
        if Vm.shape[0] <= n:
            raise GeometryError(f"vertices: {Vm.shape[0]} points cannot span {n} dimensions")
        try:
            hull = ConvexHull(Vm)
        except QhullError as exc:
            raise GeometryError("vertices: the points are degenerate (the polytope has no interior)") from exc
        # Qhull gives unit normals: normal . x + offset <= 0.
        P = Polytope.from_hrep(hull.equations[:, :-1], -hull.equations[:, -1])
        return _dedupe_facets(P)

    # ------------------------------------------------------------ basics
    @property
    def dim(self) -> int:
        return int(self.H.shape[1])

    @cached_property
    def chebyshev(self) -> tuple[FloatArray, float]:
        """Chebyshev centre and radius (largest inscribed ball), by one LP.

        For a box it is the box's centre (the LP's centre is not unique when the
        box is not a cube).
        """
        if self.box is not None:
            lo, hi = self.box
            return 0.5 * (lo + hi), float(0.5 * np.min(hi - lo))
        n = self.dim
        c = np.zeros(n + 1)
        c[-1] = -1.0
        A = np.hstack([self.H, np.ones((self.H.shape[0], 1))])
        res = linprog(c, A_ub=A, b_ub=self.b, bounds=[(None, None)] * n + [(0, None)], method="highs")
        if res.status == 3:
            # Unbounded radius means an unbounded polytope.
            raise GeometryError("polytope is unbounded")
        if res.status != 0:
            raise GeometryError("polytope is empty")
        return res.x[:n].copy(), float(res.x[-1])

    @cached_property
    def vertices(self) -> FloatArray:
        """Vertices, shape (p, n)."""
        if self.box is not None:
            lo, hi = self.box
            n = lo.size
            corners = np.array(np.meshgrid(*[[0, 1]] * n, indexing="ij")).reshape(n, -1).T
            return lo + corners * (hi - lo)
        center, radius = self.chebyshev
        if radius <= 1e-12:
            raise GeometryError("polytope has no interior")
        if self.dim == 1:
            lo = max(self.b[i] / self.H[i, 0] for i in range(len(self.b)) if self.H[i, 0] < 0)
            hi = min(self.b[i] / self.H[i, 0] for i in range(len(self.b)) if self.H[i, 0] > 0)
            return np.array([[lo], [hi]])
        try:
            hs = HalfspaceIntersection(np.hstack([self.H, -self.b[:, None]]), center)
        except QhullError as exc:
            raise GeometryError("polytope vertices could not be computed (unbounded?)") from exc
        pts = hs.intersections
        if not np.all(np.isfinite(pts)):
            raise GeometryError("polytope is unbounded")
        return _unique_rows(pts)

    def check_bounded_with_interior(self) -> None:
        """Raise GeometryError unless the polytope is bounded with non-empty interior."""
        _, radius = self.chebyshev
        if radius <= 1e-9:
            raise GeometryError("polytope is empty or has no interior")
        n = self.dim
        for d in np.vstack([np.eye(n), -np.eye(n)]):
            res = linprog(-d, A_ub=self.H, b_ub=self.b, bounds=[(None, None)] * n, method="highs")
            if res.status == 3:
                raise GeometryError("polytope is unbounded")

    # ------------------------------------------------------------ set operations
    def support(self, D: ArrayLike) -> FloatArray:
        """Support function ``h(d) = max_{x in P} d . x`` for each row of ``D``."""
        Dm = np.atleast_2d(np.asarray(D, dtype=float))
        return (Dm @ self.vertices.T).max(axis=1)

    def contains(self, x: ArrayLike, tol: float = TOL) -> bool | NDArray[np.bool_]:
        """Membership of one point (n,) or of each row of (N, n)."""
        X = np.asarray(x, dtype=float)
        if X.ndim == 1:
            return bool(np.all(self.H @ X <= self.b + tol))
        return np.all(X @ self.H.T <= self.b + tol, axis=1)

    def is_subset_of(self, other: "Polytope", tol: float = TOL) -> bool:
        """``self ⊆ other``, by checking every vertex of ``self``."""
        return bool(np.all(self.vertices @ other.H.T <= other.b + tol))

    def pontryagin(self, W: "Polytope") -> "Polytope":
        """``self ⊖ W = {x : H_i x <= b_i - h_W(H_i)}``."""
        return Polytope(self.H, self.b - W.support(self.H), None if self.box is None else _shrink_box(self, W))

    def intersects(self, other: "Polytope", tol: float = TOL) -> bool:
        """Whether the two polytopes share a point with positive depth ``tol``.

        Touching boundaries do not count as intersecting, so that adjacent
        sets (a tube touching an obstacle face) are reported as disjoint.
        """
        if self.box is not None and other.box is not None:
            (l1, h1), (l2, h2) = self.box, other.box
            return bool(np.all(np.minimum(h1, h2) - np.maximum(l1, l2) > tol))
        A = np.vstack([self.H, other.H])
        b = np.concatenate([self.b, other.b])
        n = self.dim
        c = np.zeros(n + 1)
        c[-1] = -1.0
        res = linprog(c, A_ub=np.hstack([A, np.ones((A.shape[0], 1))]), b_ub=b,
                      bounds=[(None, None)] * n + [(None, 1.0)], method="highs")
        return bool(res.status == 0 and -res.fun > tol)

    def translate(self, t: ArrayLike) -> "Polytope":
        tv = np.asarray(t, dtype=float)
        box = None if self.box is None else (self.box[0] + tv, self.box[1] + tv)
        return Polytope(self.H, self.b + self.H @ tv, box)

    def intersection(self, other: "Polytope") -> "Polytope":
        """``self ∩ other`` (H-representations stacked; may be empty, check before use)."""
        if self.box is not None and other.box is not None:
            lo = np.maximum(self.box[0], other.box[0])
            hi = np.minimum(self.box[1], other.box[1])
            if np.all(hi > lo):
                return Polytope.from_box(lo, hi)
        return Polytope.from_hrep(np.vstack([self.H, other.H]), np.concatenate([self.b, other.b]))

    def minkowski_sum(self, other: "Polytope") -> "Polytope":
        """``self ⊕ other`` (exact for two boxes; convex hull of vertex sums otherwise)."""
        if self.box is not None and other.box is not None:
            return Polytope.from_box(self.box[0] + other.box[0], self.box[1] + other.box[1])
        V = (self.vertices[:, None, :] + other.vertices[None, :, :]).reshape(-1, self.dim)
        return Polytope.from_vertices(V)

    def scaled(self, factor: float) -> "Polytope":
        """``factor * self`` for ``factor > 0``."""
        if factor <= 0:
            raise GeometryError("scale factor must be positive")
        box = None if self.box is None else (factor * self.box[0], factor * self.box[1])
        return Polytope(self.H, factor * self.b, box)

    def to_dict(self) -> dict:
        return {"H": self.H.tolist(), "b": self.b.tolist()}


# ---------------------------------------------------------------- gauge form of Z
def gauge_matrix(Z: Polytope) -> FloatArray:
    """``Hz`` with ``Z = {z : Hz z <= 1}``; requires the origin in the interior of Z."""
    if np.any(Z.b <= TOL):
        raise GeometryError("Z must contain the origin in its interior")
    return Z.H / Z.b[:, None]


def tube_hrep(Hz: FloatArray, center: FloatArray, eps: float) -> tuple[FloatArray, FloatArray]:
    """H-representation of the tube ``center + eps Z`` (``Hz (x - center) <= eps``)."""
    return Hz, eps + Hz @ center


def distance_to_blocking(x: ArrayLike, Z: Polytope, P: Polytope, exact: bool = True) -> FloatArray:
    """Smallest ``eps >= 0`` for which ``x + eps Z`` meets ``P`` (its interior), per row of x.

    For an obstacle or a forbidden region ``P`` this is the largest ``eps`` for
    which the tube ``x + eps Z`` stays clear of it (the Z-gauge distance of
    IMPLEMENTATION-NOTES section 2).

    ``x + eps Z`` meets ``P`` iff ``x`` lies in ``P + (-eps Z)``, whose facet
    normals in the plane (and for two boxes in any dimension) are among the
    facet normals of ``P`` and of ``Z``: there the distance has the closed form

    ``max( max_i (H_i x - b_i) / h_Z(-H_i),  max_k (-Hz_k x - h_P(-Hz_k)) )``

    (a separating-axis test), evaluated for all points at once. Otherwise (n >= 3
    and not both boxes) the facet normals of ``P (+) (-Z)`` are more than those
    (Qhull finds them once per pair of sets, from the sums of their vertices), and
    the same closed form over them is exact:
    ``max_f (f . x - h_P(f)) / h_Z(-f)``, since ``P (+) (-eps Z)`` has the same
    facet normals ``f`` for every ``eps > 0``, with offsets ``h_P(f) + eps h_Z(-f)``.
    ``exact=False`` keeps the (cheaper, lower-bound) separating-axis formula.
    """
    X = np.atleast_2d(np.asarray(x, dtype=float))
    Hz = gauge_matrix(Z)
    if X.shape[0] == 0:
        return np.zeros(0)
    if not exact or X.shape[1] <= 2 or (Z.box is not None and P.box is not None):
        return _separating_axis_distance(X, Z, Hz, P)
    F, hP, hZ = _sum_normals(Z, P)
    return np.maximum(((X @ F.T - hP[None, :]) / hZ[None, :]).max(axis=1), 0.0)


# (id(Z), id(P)) -> (Z, P, (normals, h_P, h_Z(-normals))), see _per_pair.
_SUM_NORMALS: dict[tuple[int, int], tuple] = {}


def _sum_normals(Z: "Polytope", P: "Polytope") -> tuple[FloatArray, FloatArray, FloatArray]:
    """Facet normals ``f`` of ``P (+) (-Z)`` with ``h_P(f)`` and ``h_Z(-f)`` (cached per pair of sets)."""
    def make() -> tuple:
        V = (P.vertices[:, None, :] - Z.vertices[None, :, :]).reshape(-1, P.dim)
        try:
            hull = ConvexHull(V)
        except QhullError as exc:
            raise GeometryError("gauge distance: the Minkowski sum of a set and Z is degenerate") from exc
        F = _unique_rows(np.round(hull.equations[:, :-1], 12), 1e-9)
        return F, P.support(F), Z.support(-F)

    return _per_pair(_SUM_NORMALS, Z, P, make)


def _per_pair(cache: dict, Z: "Polytope", P: "Polytope", make: Callable[[], tuple]) -> tuple:
    """``make()`` for the pair of sets ``(Z, P)``, computed once: keyed by ids, the sets kept so ids stay theirs."""
    key = (id(Z), id(P))
    hit = cache.get(key)
    if hit is None:
        if len(cache) > 4096:
            cache.clear()
        hit = cache[key] = (Z, P, make())
    return hit[2]


# (id(Z), id(P)) -> (Z, P, (h_Z(-H_P), h_P(-Hz))), see _per_pair. The clearance of
# every nominal and route asks about the same few pairs thousands of times (the 16-region map: 22,000 calls).
_AXIS_SUPPORTS: dict[tuple[int, int], tuple] = {}


def _separating_axis_distance(X: FloatArray, Z: Polytope, Hz: FloatArray, P: Polytope) -> FloatArray:
    # Hz is gauge_matrix(Z) (its one caller's), so the pair of sets decides both support vectors.
    hZ, hP = _per_pair(_AXIS_SUPPORTS, Z, P, lambda: (Z.support(-P.H), P.support(-Hz)))
    # Facets of P: x + eps Z reaches {H_i y <= b_i} iff H_i x - eps h_Z(-H_i) <= b_i.
    from_p = (X @ P.H.T - P.b[None, :]) / hZ[None, :]
    # Facets of Z: P reaches {Hz_k (y - x) <= eps} iff min_{y in P} Hz_k y - Hz_k x <= eps.
    from_z = -(X @ Hz.T) - hP[None, :]
    need = np.maximum(from_p.max(axis=1), from_z.max(axis=1))
    return np.maximum(need, 0.0)


def _distance_lp(X: FloatArray, Hz: FloatArray, P: Polytope) -> FloatArray:
    from scipy import sparse

    N, n = X.shape
    kp, kz = P.H.shape[0], Hz.shape[0]
    # Per point r the variables are (y_r, eps_r); the blocks do not interact.
    block = sparse.bmat([[sparse.csr_matrix(P.H), None],
                         [sparse.csr_matrix(Hz), sparse.csr_matrix(-np.ones((kz, 1)))]], format="csr")
    A = sparse.kron(sparse.eye(N), block, format="csr")
    b = np.hstack([np.broadcast_to(P.b, (N, kp)), X @ Hz.T]).reshape(-1)
    c = np.tile(np.r_[np.zeros(n), 1.0], N)
    lb = np.tile(np.r_[np.full(n, -np.inf), 0.0], N)
    res = linprog(c, A_ub=A, b_ub=b, bounds=np.column_stack([lb, np.full(N * (n + 1), np.inf)]), method="highs")
    if res.status != 0:
        raise GeometryError(f"gauge distance LP failed ({res.message})")
    return np.maximum(res.x.reshape(N, n + 1)[:, -1], 0.0)


def inner_distance(x: ArrayLike, Z: Polytope, P: Polytope) -> FloatArray:
    """Largest ``eps`` with ``x + eps Z ⊆ P`` (negative when x is outside P), per row of x."""
    X = np.atleast_2d(np.asarray(x, dtype=float))
    hz = Z.support(P.H)  # h_Z(H_i) > 0 since 0 is interior to Z
    return ((P.b[None, :] - X @ P.H.T) / hz[None, :]).min(axis=1)


def disturbance_reach_support(A: FloatArray, W: Polytope, D: FloatArray, horizon: int) -> FloatArray:
    """Support values of the reach sets ``W_l = W ⊕ A W ⊕ ... ⊕ A^{l-1} W``.

    Returns ``S`` of shape (horizon + 1, k) with ``S[l, i] = h_{W_l}(D_i)``
    ``= sum_{j<l} h_W((A^j)^T D_i)``; ``S[0] = 0``. No vertices of ``W_l`` are built.
    """
    k = D.shape[0]
    S = np.zeros((horizon + 1, k))
    Dj = D.copy()  # rows are (A^j)^T d_i, i.e. d_i^T A^j
    for l in range(1, horizon + 1):
        S[l] = S[l - 1] + W.support(Dj)
        Dj = Dj @ A
    return S


# ---------------------------------------------------------------- helpers
def _detect_box(H: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray] | None:
    n = H.shape[1]
    if H.shape[0] != 2 * n:
        return None
    lo = np.full(n, np.nan)
    hi = np.full(n, np.nan)
    for row, off in zip(H, b):
        nz = np.flatnonzero(np.abs(row) > 1e-12)
        if nz.size != 1 or abs(abs(row[nz[0]]) - 1.0) > 1e-12:
            return None
        i = nz[0]
        if row[i] > 0:
            hi[i] = off
        else:
            lo[i] = -off
    if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(hi <= lo):
        return None
    return lo, hi


def _shrink_box(P: Polytope, W: Polytope) -> tuple[FloatArray, FloatArray] | None:
    lo, hi = P.box  # type: ignore[misc]
    n = lo.size
    eye = np.eye(n)
    new_hi = hi - W.support(eye)
    new_lo = lo + W.support(-eye)
    if np.any(new_hi <= new_lo):
        return None
    return new_lo, new_hi


def _unique_rows(pts: FloatArray, tol: float = 1e-9) -> FloatArray:
    keep: list[FloatArray] = []
    for p in pts:
        if not any(np.max(np.abs(p - q)) < tol for q in keep):
            keep.append(p)
    return np.array(keep)


def _dedupe_facets(P: Polytope) -> Polytope:
    rows = np.hstack([P.H, P.b[:, None]])
    uniq = _unique_rows(rows, 1e-9)
    return Polytope.from_hrep(uniq[:, :-1], uniq[:, -1])
