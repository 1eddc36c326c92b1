# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
r"""Tube generation (paper Section IV-B-2): Problem 1 on HiGHS, (D.1), (D.2), Remark 2's cover.

With ``Z = {z : Hz z <= 1}`` (vertices ``z_1..z_p``) the tube around the nominal
state ``xhat_l`` is ``X_l = {x : Hz (x - xhat_l) <= eps_l}`` (eq. xsets) with
vertices ``x_{l,s} = xhat_l + eps_l z_s``. Problem 1 is the LP

.. math::

    \max\ \varepsilon_0 \quad\text{s.t.}\quad
    0 \le \varepsilon_\ell \le \bar\varepsilon_\ell,\quad
    H_j (\hat x_L + \varepsilon_L z_s) \le b_j,\quad
    H_U u_{\ell,s} \le b_U,

    H_z\big(A(\hat x_\ell + \varepsilon_\ell z_s) + B u_{\ell,s} - \hat x_{\ell+1}\big)
    \le \varepsilon_{\ell+1} - h_W(H_z) - d_{\ell+1}

for all ``l < L`` and ``s``, with margins ``d = 0``: ``(L+1) + L p m`` variables,
assembled in one sparse matrix by Kronecker products (no loop per vertex or step)
and solved by HiGHS (highspy, :mod:`~ncs_ltl.abstraction.highs`: one model for both stages).

Its objective alone is a trap for communication (IMPLEMENTATION-NOTES section
3): a simplex vertex shrinks the tubes to about ``W`` right after the start. The
**second stage** keeps every constraint and the (D.1) test, holds ``eps_0`` at
what (D.1) needs, frees the margins ``d_{l+1} >= 0`` and maximises
``tube_weight * sum_{l>=1} eps_l + margin_weight * sum_l d_l``: large tubes, and
vertex inputs that land deep inside the next tube. It also caps the tube sizes
so that (D.2) keeps holding (see :func:`d2_caps`). Any solution of the second
stage is a solution of Problem 1's constraints, so Theorem 1 applies unchanged.

The weights are settings (``AbstractionSettings.tube_weight`` and
``margin_weight``, both 1 by default). On the example (``ncs-ltl simulate --all``,
uniform disturbance, k in [0, 800]) the margins matter: with
``margin_weight = 0`` the plant sent 214 / 314 / 265 times for phi1 / phi2 /
phi3, with 1 it sent 168 / 205 / 221, and a weight of 4 changed nothing more
(171 / 206 / 222); the paper's objective alone gives tubes that shrink to
about ``W`` after the start.

On a fixed nominal the second stage's tubes are the largest Problem 1 admits
(each ``eps_l`` maximised alone is no larger; ``test/test_tube_shaping.py``),
so no other objective can make them larger: what limits them is the nominal,
through ``eps_bar`` of its centres and through the input its motion leaves to
the vertex inputs. :func:`shape_nominal` (setting ``shape_nominal``) moves the
nominal with its tubes in one LP; the tubes on the moved nominal are then
solved and checked as on any nominal. On the example it took the lower bound
of a phi2 lap from 50 to 30 sends and of a phi1 lap from 56 to 40, in fewer
steps per lap (136 and 178 against 148 and 204).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import sparse

from ..geometry import Polytope, distance_to_blocking
from .highs import LP

FloatArray = NDArray[np.float64]

#: Tolerance on (D.1) and (D.2), in Z-gauge units.
TUBE_TOL = 1e-7
#: How far the second stage's (D.2) caps keep tubes from touching a region.
D2_GAP = 1e-6
#: Every inequality of the LP is tightened by this much, so that a solution that HiGHS
#: meets only to its feasibility tolerance (1e-7) still meets the untightened one exactly.
LP_MARGIN = 1e-6


@dataclass(frozen=True, eq=False)
class TubeProblem:
    """Data of Problem 1 for one nominal trajectory.

    Attributes
    ----------
    A, B : ndarray, shapes (n, n), (n, m)
    Hz : ndarray, shape (q, n)
        ``Z = {z : Hz z <= 1}``.
    Zv : ndarray, shape (p, n)
        Vertices of ``Z`` (the tube vertex order).
    hW : ndarray, shape (q,)
        ``h_W(Hz_k)``, support of ``W`` along each row of ``Hz``.
    U : Polytope
        Input set of the vertex inputs.
    target : Polytope
        ``R_j``.
    centers : ndarray, shape (L+1, n)
    eps_bar : ndarray, shape (L+1,)
    """

    A: FloatArray
    B: FloatArray
    Hz: FloatArray
    Zv: FloatArray
    hW: FloatArray
    U: Polytope
    target: Polytope
    centers: FloatArray
    eps_bar: FloatArray

    @property
    def L(self) -> int:
        return int(self.centers.shape[0] - 1)


@dataclass(frozen=True, eq=False)
class TubeSolution:
    """A solution of Problem 1 (first or second stage).

    Attributes
    ----------
    status : str
        ``"optimal"``, ``"infeasible"`` or the solver's message.
    eps : ndarray, shape (L+1,)
    vertex_inputs : ndarray, shape (L, p, m)
    margins : ndarray, shape (L,)
        ``d_1 .. d_L`` (zeros in the first stage).
    """

    status: str
    eps: FloatArray
    vertex_inputs: FloatArray
    margins: FloatArray

    @property
    def ok(self) -> bool:
        return self.status == "optimal"


class _Assembled:
    """The constraint matrix of Problem 1 (with margin columns), shared by both stages, as one HiGHS model.

    Assembled as one COO matrix from index arithmetic (no Python loop per vertex
    or step, and no chain of sparse products: those cost more than the solve on
    short transitions). The two stages change only costs and column bounds, so
    each solve after the first starts from the last basis (:class:`~.highs.LP`).
    """

    def __init__(self, tp: TubeProblem) -> None:
        L, p, q, m = tp.L, tp.Zv.shape[0], tp.Hz.shape[0], tp.B.shape[1]
        self.L, self.p, self.m = L, p, m
        self.n_eps, self.n_u = L + 1, L * p * m
        n_var = self.n_eps + self.n_u + L
        G = (tp.Zv @ tp.A.T) @ tp.Hz.T  # G[s, k] = Hz_k . A z_s, coefficient of eps_l
        HB = tp.Hz @ tp.B  # (q, m), coefficient of u_{l,s}
        # Rows ordered (l, s, k). Columns: eps_0..eps_L | u_{0,0}..u_{L-1,p-1} | d_1..d_L.
        n_dyn = L * p * q
        r = np.arange(n_dyn)
        l_of = r // (p * q)
        ls_of = r // q  # l * p + s
        rows = [r, r, np.repeat(r, m), r]
        cols = [l_of, l_of + 1, self.n_eps + (ls_of[:, None] * m + np.arange(m)[None, :]).reshape(-1),
                self.n_eps + self.n_u + l_of]
        vals = [np.tile(G.reshape(-1), L), -np.ones(n_dyn), np.tile(HB.reshape(-1), L * p), np.ones(n_dyn)]
        drift = tp.centers[:-1] @ tp.A.T - tp.centers[1:]  # A xhat_l - xhat_{l+1}
        dyn_rhs = (-tp.hW[None, None, :] - (drift @ tp.Hz.T)[:, None, :]).repeat(p, axis=1).reshape(-1)
        # Terminal (eq. terminal_constraints): eps_L max_s H_j z_s <= b_j - H_j xhat_L.
        Hj, bj = tp.target.H, tp.target.b
        kt = Hj.shape[0]
        rows.append(n_dyn + np.arange(kt))
        cols.append(np.full(kt, L))
        vals.append((Hj @ tp.Zv.T).max(axis=1))
        rhs = [dyn_rhs, bj - Hj @ tp.centers[-1]]
        n_row = n_dyn + kt
        # Inputs (eq. constraint_u): variable bounds for a box U, rows otherwise.
        self.u_lo = np.full(self.n_u, -np.inf)
        self.u_hi = np.full(self.n_u, np.inf)
        if tp.U.box is not None:
            self.u_lo = np.tile(tp.U.box[0] + LP_MARGIN, L * p)
            self.u_hi = np.tile(tp.U.box[1] - LP_MARGIN, L * p)
        else:
            ku = tp.U.H.shape[0]
            ru = np.arange(L * p * ku)
            rows.append(n_row + np.repeat(ru, m))
            cols.append(self.n_eps + ((ru // ku)[:, None] * m + np.arange(m)[None, :]).reshape(-1))
            vals.append(np.tile(tp.U.H.reshape(-1), L * p))
            rhs.append(np.tile(tp.U.b, L * p))
            n_row += L * p * ku
        self.A_ub = sparse.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                                      shape=(n_row, n_var))
        self.b_ub = np.concatenate(rhs) - LP_MARGIN
        self.n_var = n_var
        self._lp: LP | None = None

    def solve(self, c: FloatArray, eps_lo: FloatArray, eps_hi: FloatArray, free_margins: bool) -> TubeSolution:
        L = self.L
        lo = np.concatenate([eps_lo, self.u_lo, np.zeros(L)])
        hi = np.concatenate([eps_hi, self.u_hi, np.full(L, np.inf if free_margins else 0.0)])
        if np.any(hi < lo):
            return _infeasible(L, self.p, self.m)
        if self._lp is None:
            self._lp = LP(self.A_ub, np.full(self.b_ub.size, -np.inf), self.b_ub, lo, hi, c, devex=True)
            status, x = self._lp.solve()
        else:
            status, x = self._lp.solve(c, lo, hi)
        if x is None:
            return _infeasible(L, self.p, self.m, status)
        eps = np.clip(x[: self.n_eps], eps_lo, eps_hi)
        # Clipped into the bounds that HiGHS meets only to its tolerance (the margin absorbs the change).
        u = np.clip(x[self.n_eps: self.n_eps + self.n_u], self.u_lo, self.u_hi).reshape(L, self.p, self.m)
        d = np.maximum(x[self.n_eps + self.n_u:], 0.0)
        return TubeSolution("optimal", eps, u, d)


def _infeasible(L: int, p: int, m: int, status: str = "infeasible") -> TubeSolution:
    return TubeSolution(status, np.zeros(L + 1), np.zeros((L, p, m)), np.zeros(L))


def assemble(tp: TubeProblem) -> "_Assembled":
    """The sparse constraint matrix of Problem 1 (with margin columns), shared by both stages."""
    return _Assembled(tp)


def solve_problem1(tp: TubeProblem, asm: "_Assembled | None" = None) -> TubeSolution:
    """First stage: Problem 1 as written, maximise ``eps_0``."""
    asm = assemble(tp) if asm is None else asm
    hi = np.asarray(tp.eps_bar, dtype=float).copy()
    if np.any(hi < 0):
        return _infeasible(tp.L, asm.p, asm.m)
    c = np.zeros(asm.n_var)
    c[0] = -1.0
    return asm.solve(c, np.zeros(tp.L + 1), hi, free_margins=False)


def solve_second_stage(
    tp: TubeProblem, asm: "_Assembled", eps0: float, caps: FloatArray, tube_weight: float, margin_weight: float
) -> TubeSolution:
    """Second stage (module docstring): ``eps_0 = eps0``, tube sizes below ``caps``, maximise tubes and margins."""
    L = tp.L
    hi = np.minimum(np.asarray(tp.eps_bar, dtype=float), caps)
    if eps0 > hi[0]:
        return _infeasible(L, tp.Zv.shape[0], tp.B.shape[1])
    lo = np.zeros(L + 1)
    lo[0] = hi[0] = eps0
    c = np.zeros(asm.n_var)
    c[1: L + 1] = -tube_weight
    c[asm.n_eps + asm.n_u:] = -margin_weight
    return asm.solve(c, lo, hi, free_margins=True)


# ---------------------------------------------------------------- (D.1), (D.2)
def eps0_needed(start: FloatArray, piece_vertices: FloatArray, Hz: FloatArray) -> float:
    """Smallest ``eps_0`` with ``piece ⊆ start + eps_0 Z`` (D.1 for that piece): largest gauge of its vertices."""
    return float(np.max((piece_vertices - start[None, :]) @ Hz.T))


def tubes_meet(centers: FloatArray, eps: FloatArray, Z: Polytope, P: Polytope) -> tuple[FloatArray, FloatArray]:
    """Gauge distances ``dist_l`` from each centre to ``P`` and whether tube ``l`` meets ``P`` (closed sets)."""
    dist = distance_to_blocking(centers, Z, P)
    return dist, eps >= dist - TUBE_TOL


def check_d2(centers: FloatArray, eps: FloatArray, Z: Polytope, Ri: Polytope, Rj: Polytope) -> bool:
    """(D.2): once a tube ``X_l'`` (``1 <= l' <= L-1``) meets ``R_j``, no later inner tube meets ``R_i``."""
    L = centers.shape[0] - 1
    if L < 2:
        return True
    inner = slice(1, L)
    _, meet_j = tubes_meet(centers[inner], eps[inner], Z, Rj)
    if not np.any(meet_j):
        return True
    first = int(np.argmax(meet_j))
    di = distance_to_blocking(centers[inner][first:], Z, Ri)
    return bool(np.all(eps[inner][first:] < di - TUBE_TOL))


def d2_caps(centers: FloatArray, Z: Polytope, Ri: Polytope, Rj: Polytope, eps: FloatArray | None = None
            ) -> FloatArray:
    """Upper bounds on ``eps`` that imply (D.2) for any tube sizes below them.

    A switch step ``l'`` is chosen, the inner tubes before it are capped just
    short of ``R_j`` and the inner tubes from it on just short of ``R_i``.

    - Without ``eps`` (from the nominal alone): ``l'`` is the first inner step
      whose centre is at least as close (in the Z-gauge) to ``R_j`` as to ``R_i``.
    - With the tube sizes ``eps`` of a solution: ``l'`` is the first inner step
      at which those tubes meet ``R_j``, and a cap never goes below ``eps`` where
      that already keeps clear, so a solution that satisfied (D.2) stays
      feasible (a negative cap makes the second stage infeasible).
    """
    L = centers.shape[0] - 1
    caps = np.full(L + 1, np.inf)
    if L < 2:
        return caps
    idx = np.arange(1, L)
    dj = distance_to_blocking(centers[idx], Z, Rj)
    di = distance_to_blocking(centers[idx], Z, Ri)
    switch = (dj <= di) if eps is None else (eps[idx] >= dj - TUBE_TOL)
    first = int(np.argmax(switch)) if np.any(switch) else idx.size
    before, after = idx[:first], idx[first:]
    caps[before] = dj[:first] - D2_GAP
    caps[after] = di[first:] - D2_GAP
    if eps is not None:
        caps[before] = np.maximum(eps[before], caps[before])
        clear_i = eps[after] < di[first:] - TUBE_TOL
        caps[after] = np.where(clear_i, np.maximum(eps[after], caps[after]), caps[after])
    return caps


# ---------------------------------------------------------------- Remark 2: cover of R_i
@dataclass(frozen=True, eq=False)
class CoverPiece:
    """One piece ``R_i ∩ cell`` of a grid partition of ``R_i`` and its start sample (Chebyshev centre)."""

    start: FloatArray
    vertices: FloatArray


def cover_grids(R: Polytope, Z: Polytope, max_samples: int) -> list[tuple[int, ...]]:
    """Grid shapes ``(k_1, .., k_n)`` for Remark 2's cover, fewest pieces first, at most ``max_samples`` pieces.

    Axis ``i`` is cut in proportion to the extent of ``R`` along it measured in
    widths of ``Z``, so that the pieces are about the shape of ``Z`` (a long thin
    region is cut only across its length).
    """
    V = R.vertices
    n = V.shape[1]
    eye = np.eye(n)
    width = (V.max(axis=0) - V.min(axis=0)) / (Z.support(eye) + Z.support(-eye))
    width = width / width.max()
    shapes: set[tuple[int, ...]] = set()
    for res in np.linspace(1.0, float(max_samples), 64 * max_samples):
        k = tuple(int(v) for v in np.maximum(1, np.ceil(res * width - 1e-9)))
        if 2 <= int(np.prod(k)) <= max_samples:
            shapes.add(k)
    return sorted(shapes, key=lambda k: (int(np.prod(k)), k))


def cover_pieces(R: Polytope, shape: tuple[int, ...]) -> list[CoverPiece]:
    """Split ``R`` by a grid of ``shape`` cells over its bounding box; each piece gets its Chebyshev centre.

    The pieces are convex and their union is ``R``, so initial tubes that each
    contain their piece together cover ``R`` (Remark 2), and each containment is
    an exact vertex test.
    """
    V = R.vertices
    lo, hi = V.min(axis=0), V.max(axis=0)
    n = lo.size
    edges = [np.linspace(lo[i], hi[i], shape[i] + 1) for i in range(n)]
    pieces: list[CoverPiece] = []
    for idx in np.ndindex(*shape):
        clo = np.array([edges[i][idx[i]] for i in range(n)])
        chi = np.array([edges[i][idx[i] + 1] for i in range(n)])
        piece = R.intersection(Polytope.from_box(clo, chi))
        centre, radius = piece.chebyshev
        if radius <= 1e-9 * max(1.0, float(np.max(hi - lo))):
            continue
        pieces.append(CoverPiece(centre, piece.vertices))
    return pieces


# ---------------------------------------------------------------- a nominal shaped for silence
def silence_cost(e: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``(slopes, widths)`` of the convex piecewise-linear cost that interpolates ``1 / j`` at ``eps = e_j``.

    ``e_j`` (``j = 1 .. H``, :func:`~ncs_ltl.abstraction.costs.fit_offsets`) is the least tube size that
    admits ``j`` silent steps, so ``1 / j`` is the fewest sends per step that a run of such tubes allows.
    The points are convex in ``eps`` (``e_j`` grows about linearly in ``j``, ``1 / j`` is convex); below
    ``e_1`` no tube exists and beyond ``e_H`` the cost stays ``1 / H``. Segment ``j`` runs from ``e_j`` to
    ``e_{j+1}`` (``widths``) at ``slopes[j]`` (negative, increasing).
    """
    ej = np.asarray(e, dtype=float)[1:]
    widths = np.diff(ej)
    return np.diff(1.0 / np.arange(1, ej.size + 1)) / widths, widths


#: Most a centre of :func:`shape_nominal` moves, in each coordinate (state units).
SHAPE_MOVE = 0.5


def shape_nominal(tp: TubeProblem, Z: Polytope, input_bound: Polytope, blocking: tuple[Polytope, ...],
                  outer: Polytope, eps0: float, e: FloatArray) -> tuple[FloatArray, FloatArray] | None:
    """A nominal of the same ``L`` shaped for silence: ``(centres, inputs)``, or None when its LP fails.

    The second stage already gives, on a fixed nominal, the largest tubes Problem 1 admits (on the
    example every positive weighting of ``eps`` gave the same tubes and costs): what limits them is the
    nominal, through ``eps_bar`` of its centres and through the input its motion leaves to the vertex
    inputs (a tube shrinks by at most ``h_{BU}`` less the nominal's own input and ``W`` per step). So
    this moves the nominal.

    Problem 1's constraints are linear in the nominal ``xhat`` as well as in the tube sizes and vertex
    inputs; only ``eps_l <= eps_bar(xhat_l)`` is not (the clearance is a minimum of convex distances).
    Each blocking set's Z-gauge distance is a maximum of linear pieces
    (:func:`~ncs_ltl.abstraction.trajectory._distance_pieces`), each of which bounds it from below
    everywhere, so ``eps_l <= piece(xhat_l)`` (the piece active at the current nominal) keeps the tube
    clear of that set wherever the nominal moves. With those rows, the nominal (``xhat_{l+1} = A xhat_l
    + B uhat_l``, ``uhat_l`` in ``input_bound``, the nominal's share of U; ``xhat_0`` fixed, every
    centre within :data:`SHAPE_MOVE` of the current one), the tube sizes (``eps_0 = eps0``, at most
    ``e_H``) and the vertex inputs are one LP (on HiGHS). Its objective is :func:`silence_cost` summed
    over the steps ``1 .. L``, in incremental form (exact for a convex piecewise-linear cost). The vertex
    rows are kept only for the facets of Z that each vertex lies on: a relaxation, since the tubes are
    recomputed exactly. ``xhat_L`` may move inside the target with its tube.

    Only the nominal is kept: the caller solves Problem 1 and its second stage on it as on any nominal,
    with (D.1), (D.2) and the exact clearance, and keeps it only when its tubes need fewer sends, so
    nothing downstream changes and Theorem 1 applies as before.
    """
    from .trajectory import _distance_pieces

    A, B, Hz, Zv = tp.A, tp.B, tp.Hz, tp.Zv
    L, n, m, p, q = tp.L, A.shape[0], B.shape[1], Zv.shape[0], Hz.shape[0]
    pieces = [_distance_pieces(Z, P) for P in blocking]
    ho = Z.support(outer.H)
    slopes, widths = silence_cost(e)
    nseg = slopes.size
    # Columns: x_0..x_L | uhat_0..uhat_{L-1} | eps_0..eps_L | u_{l,s} | s_{l,j} (l = 1..L, j = 1..H-1).
    nx, nu, ne, nv, nc = (L + 1) * n, L * m, L + 1, L * p * m, L * nseg
    ox, ou, oe, ov, oc = 0, nx, nx + nu, nx + nu + ne, nx + nu + ne + nv
    nvar = oc + nc
    G = (Zv @ A.T) @ Hz.T  # (p, q): Hz_k . A z_s
    on_facet = (Zv @ Hz.T) >= 1.0 - 1e-9
    HA, HB = Hz @ A, Hz @ B
    centres = tp.centers.copy()
    eps_cap = float(e[-1])  # beyond e_H a larger tube buys nothing (the cost is flat)
    # A row of a set (or outer facet) whose piece is at least `reach` now cannot bind: no centre moves
    # more than SHAPE_MOVE per coordinate and no tube exceeds eps_cap.
    g1 = max([float(np.abs(Gp).sum(axis=1).max()) for Gp, _ in pieces]
             + [float((np.abs(outer.H).sum(axis=1) / ho).max())])
    reach = eps_cap + SHAPE_MOVE * g1 + 1e-9
    R, C, V, lo, hi = [], [], [], [], []
    row = 0

    def block(r, c, v, rlo, rhi):
        nonlocal row
        R.append(np.asarray(r) + row)
        C.append(np.asarray(c))
        V.append(np.asarray(v, dtype=float))
        lo.append(np.asarray(rlo, dtype=float))
        hi.append(np.asarray(rhi, dtype=float))
        row += len(rlo)

    # Dynamics x_{l+1} - A x_l - B uhat_l = 0, rows l n + a.
    k, a = np.divmod(np.arange(L * n), n)
    rr = k * n + a
    block(np.concatenate([rr, np.repeat(rr, n), np.repeat(rr, m)]),
          np.concatenate([ox + (k + 1) * n + a, ox + (k[:, None] * n + np.arange(n)).reshape(-1),
                          ou + (k[:, None] * m + np.arange(m)).reshape(-1)]),
          np.concatenate([np.ones(L * n), -np.tile(A.reshape(-1), L), -np.tile(B.reshape(-1), L)]),
          np.zeros(L * n), np.zeros(L * n))
    # Tube rows (l, s, k): HA_k x_l + G[s,k] eps_l + HB_k u_{l,s} - Hz_k x_{l+1} - eps_{l+1} <= -hW_k.
    r = np.flatnonzero(np.tile(on_facet.reshape(-1), L))
    l_of, s_of, k_of = r // (p * q), (r // q) % p, r % q
    r = np.arange(r.size)
    ls = l_of * p + s_of
    block(np.concatenate([np.repeat(r, n), np.repeat(r, n), r, r, np.repeat(r, m)]),
          np.concatenate([ox + (l_of[:, None] * n + np.arange(n)).reshape(-1),
                          ox + ((l_of + 1)[:, None] * n + np.arange(n)).reshape(-1),
                          oe + l_of, oe + l_of + 1, ov + (ls[:, None] * m + np.arange(m)).reshape(-1)]),
          np.concatenate([HA[k_of].reshape(-1), -Hz[k_of].reshape(-1), G[s_of, k_of], -np.ones(r.size),
                          HB[k_of].reshape(-1)]),
          np.full(r.size, -np.inf), -tp.hW[k_of])
    # Terminal: H_j x_L + eps_L max_s H_j z_s <= b_j.
    Hj, bj = tp.target.H, tp.target.b
    kt = Hj.shape[0]
    block(np.concatenate([np.repeat(np.arange(kt), n), np.arange(kt)]),
          np.concatenate([np.tile(ox + L * n + np.arange(n), kt), np.full(kt, oe + L)]),
          np.concatenate([Hj.reshape(-1), (Hj @ Zv.T).max(axis=1)]), np.full(kt, -np.inf), bj)
    # Vertex inputs in U, nominal inputs in the nominal's share: column bounds for a box, else rows.
    for off, count, P_u in ((ov, L * p, tp.U), (ou, L, input_bound)):
        if P_u.box is not None:
            continue
        ku = P_u.H.shape[0]
        ru = np.arange(count * ku)
        block(np.repeat(ru, m), off + ((ru // ku)[:, None] * m + np.arange(m)).reshape(-1),
              np.tile(P_u.H.reshape(-1), count), np.full(ru.size, -np.inf), np.tile(P_u.b, count))
    # Clearance, steps 1..L: eps_l - (G_r x_l - g_r) <= 0 for the piece active at the current centre.
    steps = np.arange(1, L + 1)
    for Gp, gp in pieces:
        val = centres[steps] @ Gp.T - gp[None, :]
        act = val.argmax(axis=1)
        st = steps[val.max(axis=1) < reach]
        a_st = act[val.max(axis=1) < reach]
        rs = np.arange(st.size)
        block(np.concatenate([rs, np.repeat(rs, n)]),
              np.concatenate([oe + st, ox + (st[:, None] * n + np.arange(n)).reshape(-1)]),
              np.concatenate([np.ones(st.size), -Gp[a_st].reshape(-1)]), np.full(st.size, -np.inf),
              -gp[a_st])
    # Outer polytope: Ho_f x_l + eps_l h_Z(Ho_f) <= bo_f.
    for f in range(outer.H.shape[0]):
        st = steps[(outer.b[f] - centres[steps] @ outer.H[f]) / ho[f] < reach]
        rs = np.arange(st.size)
        block(np.concatenate([np.repeat(rs, n), rs]),
              np.concatenate([ox + (st[:, None] * n + np.arange(n)).reshape(-1), oe + st]),
              np.concatenate([np.tile(outer.H[f], st.size), np.full(st.size, ho[f])]),
              np.full(st.size, -np.inf), np.full(st.size, outer.b[f]))
    # Cost in incremental form (exact for a convex piecewise-linear cost): the segment
    # s_{l,j} in [0, e_{j+1} - e_j] costs slope_j < 0 per unit, and sum_j s_{l,j} <= eps_l - e_1.
    rs = np.arange(L)
    block(np.concatenate([np.repeat(rs, nseg), rs]), np.concatenate([oc + np.arange(L * nseg), oe + 1 + rs]),
          np.concatenate([np.ones(L * nseg), -np.ones(L)]), np.full(L, -np.inf), np.full(L, -float(e[1])))
    Am = sparse.csc_matrix((np.concatenate(V), (np.concatenate(R), np.concatenate(C))), shape=(row, nvar))
    col_lo = np.full(nvar, -np.inf)
    col_hi = np.full(nvar, np.inf)
    col_lo[ox: ox + nx] = (centres - SHAPE_MOVE).reshape(-1)
    col_hi[ox: ox + nx] = (centres + SHAPE_MOVE).reshape(-1)
    col_lo[ox: ox + n] = col_hi[ox: ox + n] = centres[0]
    col_lo[oe: oe + ne] = 0.0
    col_hi[oe: oe + ne] = eps_cap
    for off, count, P_u in ((ov, L * p, tp.U), (ou, L, input_bound)):
        if P_u.box is not None:
            col_lo[off: off + count * m] = np.tile(P_u.box[0], count)
            col_hi[off: off + count * m] = np.tile(P_u.box[1], count)
    col_lo[oe] = col_hi[oe] = eps0
    cost = np.zeros(nvar)
    cost[oc:] = np.tile(slopes, L)
    col_lo[oc:] = 0.0
    col_hi[oc:] = np.tile(widths, L)
    _, z = LP(Am, np.concatenate(lo), np.concatenate(hi), col_lo, col_hi, cost, devex=True).solve()
    if z is None:
        return None
    uhat = z[ou: ou + nu].reshape(L, m)
    # Back into the share (HiGHS meets it to its tolerance) by scaling each input, as the nominal QP does.
    scale = np.max(uhat @ input_bound.H.T / input_bound.b[None, :], axis=1)
    uhat = uhat / np.maximum(scale, 1.0)[:, None]
    x = np.empty((L + 1, n))
    x[0] = centres[0]
    for k_ in range(L):  # the recursion is inherently sequential
        x[k_ + 1] = A @ x[k_] + B @ uhat[k_]
    return x, uhat
