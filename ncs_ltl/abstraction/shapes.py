# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
r"""Tube shapes that fit the dynamics, and the test whether a shape can be kept (IMPLEMENTATION-NOTES section 9).

``Z: auto`` and ``Z: {lqr: {Q, R}}`` in a scenario ask for a shape computed here
from a stabilising feedback ``K`` of the discrete model (discrete LQR,
:func:`ncs_ltl.dynamics.lqr_gain`), ``A_K = A + B K``.

**The shape.** A λ-contractive polytope that is also robustly positively
invariant (RPI) for ``A_K`` under ``W``, built as the level set of a polyhedral
Lyapunov function in the real modal coordinates of ``A_K``:

- ``A_K = T M T^{-1}`` with ``M`` block diagonal: a 1 x 1 block per real
  eigenvalue ``mu`` and a 2 x 2 block ``r [[cos t, sin t], [-sin t, cos t]]``
  per complex pair ``r e^{+-i t}`` (columns of ``T``: real eigenvectors, and
  the real and imaginary parts of complex ones);
- each block ``B`` gets a polygon gauge ``G_B``: the interval ``[-1, 1]`` for a
  real block; for a complex block the regular ``N``-gon (``N = 4, 6, 8, ...``)
  with the fewest sides whose gauge the block contracts, ``gamma_B =
  max_vertex gauge(M_B v) < 1``;
- ``Z = {x : G_B T_B^{-1} x <= rho_B for every block}`` with
  ``rho_B = max_k h_W(G_{B,k} T_B^{-1}) / (1 - gamma_B)``.

Then ``A_K Z (+) W ⊆ Z`` block by block (``gamma_B rho_B + h_W <= rho_B``): Z is an
RPI outer bound of the minimal RPI set of ``A_K`` under ``W`` (Raković et al.
2005 bound the same set by support functions), and it is λ-contractive with
``lambda = max_B gamma_B``, so every ``eps Z`` with ``eps >= 1`` is kept by
``u = K x`` (``A_K eps Z (+) W ⊆ eps (A_K Z (+) W) ⊆ eps Z``). It has
``sum_B |G_B|`` facets (``2n`` when every block is contracted by a square, a
parallelotope) and ``prod_B N_B`` vertices (``2^n`` for a parallelotope); both are
bounded by settings (``abstraction.z_max_facets``, ``abstraction.z_max_vertices``).
The shape is rescaled so that its largest half-width along a state axis is 1,
and its numbers are rounded to 12 significant digits, so that the same scenario
gives the same shape on any machine to the last bit that matters.

Why this and not the support-function outer bound of Raković et al. in a fixed
set of directions, or the backward recursion ``P_{k+1} = P_k ∩ A_K^{-1} λ P_k``:
on the 4-D double integrator those give 48 to 124 facets and 576 to 3844
vertices (measured), and the tube LP has ``L p m`` input variables, ``p`` the
vertex count; the controller's interpolation (a Delaunay triangulation of the
vertices) grows with ``p`` too. The modal shape has 8 facets and 16 vertices
there, like the box.

**Cost.** One Riccati solution, one eigen-decomposition and a few polygon
gauges: about a millisecond, paid when the scenario is loaded (every process
that loads it computes the same shape).

**Keepability** (:func:`keepability`). Whatever its origin, a shape ``Z`` can be
kept when some ``eps > 0`` and vertex inputs ``u_s`` in ``U`` give
``A (eps z_s) + B u_s in eps Z - W`` for every vertex ``z_s`` (one small LP).
If none does, tubes of that shape can only grow along any trajectory and all but
the shortest transitions must fail; the builder says so in one line before any
tube LP.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import sparse
from scipy.optimize import linprog

from ..dynamics import LTIModel, lqr_gain
from ..geometry import Polytope, gauge_matrix

FloatArray = NDArray[np.float64]

#: Default bounds on the computed shape.
MAX_FACETS = 32
MAX_VERTICES = 64
#: A block must contract its gauge at least this much below 1 (of the gap 1 - r).
CONTRACTION_MARGIN = 0.1


class ShapeError(ValueError):
    """The shape cannot be computed as asked (one line, the caller adds the field name)."""


@dataclass(frozen=True, eq=False)
class TubeShape:
    """A computed tube shape and how it was obtained.

    Attributes
    ----------
    Z : Polytope
        The shape (origin in its interior).
    K : ndarray, shape (m, n)
        The feedback it was built for.
    contraction : float
        ``lambda`` with ``A_K Z ⊆ lambda Z``.
    """

    Z: Polytope
    K: FloatArray
    contraction: float


def auto_weights(model: LTIModel, U: Polytope, outer: Polytope) -> tuple[FloatArray, FloatArray]:
    """The LQR weights of ``Z: auto``: Bryson's rule on the workspace and the input set.

    ``Q = diag(1 / x_i^2)`` with ``x_i`` the half-width of the outer polytope
    along axis ``i``, ``R = diag(1 / u_i^2)`` with ``u_i`` the half-width of U:
    a state at the workspace's edge costs as much as a full input.
    """
    n, m = model.n, model.m
    V = outer.vertices
    half = 0.5 * (V.max(axis=0) - V.min(axis=0))
    Uv = U.vertices
    uhalf = 0.5 * (Uv.max(axis=0) - Uv.min(axis=0))
    return np.diag(1.0 / half[:n] ** 2), np.diag(1.0 / uhalf[:m] ** 2)


#: Aggressiveness levels tried by ``Z: auto``: ``Q`` is Bryson's times each of these.
AUTO_LEVELS = (0.1, 1.0, 10.0, 100.0, 1000.0)


def auto_shape(model: LTIModel, U: Polytope, W: Polytope, outer: Polytope, reference: FloatArray,
               max_facets: int = MAX_FACETS, max_vertices: int = MAX_VERTICES) -> TubeShape:
    """``Z: auto``: :func:`lqr_shape` for Bryson's weights with ``Q`` scaled by each of :data:`AUTO_LEVELS`.

    For each level, with ``need`` and ``fit`` the sizes at which the shape contains
    and fits in the reference box and ``[eps_min, eps_max]`` the sizes it can be
    kept at with U (:func:`keepability`), the level *fits* when
    ``eps_min <= fit / 2`` (a stay set and a landing tube fit in a region, with
    room) and ``need <= eps_max`` (one initial tube around a region can be kept).
    Among the levels that fit, the most box-like one (smallest ``need / fit``) is
    taken; when none fits, the one closest to fitting. A more aggressive feedback
    gives a more box-like shape that is kept smaller but needs more input for a
    given size. Measured on the 4-D double integrator (regions 1 x 1 x 1 x 1):
    level 10 fits (``need / fit`` 2.08, kept for eps in [0.34, 2.48] against fit 1
    and need 2.08); 1 keeps no stay set with room (eps_min 0.97), 100 keeps no
    initial tube (eps_max 0.68).
    """
    Q0, R0 = auto_weights(model, U, outer)
    ref = np.asarray(reference, dtype=float)
    box = Polytope.from_box(-ref, ref)
    best: tuple[tuple, TubeShape] | None = None
    errors = []
    for level in AUTO_LEVELS:
        try:
            sh = lqr_shape(model, W, level * Q0, R0, ref, max_facets, max_vertices)
        except ShapeError as exc:
            errors.append(str(exc))
            continue
        Hz = gauge_matrix(sh.Z)
        need = float(np.max(box.vertices @ Hz.T))
        fit = float(np.min(box.b / sh.Z.support(box.H)))
        keep = keepability(model, sh.Z, U, W)
        if not keep.ok:
            continue
        fits = keep.eps_min <= 0.5 * fit and need <= keep.eps_max
        score = (0, need / fit) if fits else (1, max(2 * keep.eps_min / fit, need / keep.eps_max))
        if best is None or score < best[0]:
            best = (score, sh)
    if best is None:
        raise ShapeError(errors[0] if errors else "no LQR feedback gives a shape that U can keep under W "
                         "(the input cannot reject the disturbance: enlarge U or shrink W)")
    return best[1]


_CACHE: dict[str, Polytope] = {}


def cached_shape(weights: tuple, model: LTIModel, U: Polytope, W: Polytope, outer: Polytope, reference: FloatArray,
                 max_facets: int, max_vertices: int) -> Polytope:
    """``Z`` for ``weights`` (``()`` for auto, else ``(Q, R)``), computed once per process for the same data.

    A scenario is loaded many times in one process (the schedule rebuilds it from an
    abstraction file); the shape's few hundred milliseconds are paid once.
    """
    import hashlib

    h = hashlib.sha256()
    for a in (model.A, model.B, U.H, U.b, W.H, W.b, outer.H, outer.b, reference, *weights):
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    h.update(f"{len(weights)},{max_facets},{max_vertices}".encode())
    key = h.hexdigest()
    if key not in _CACHE:
        if weights == ():
            _CACHE[key] = auto_shape(model, U, W, outer, reference, max_facets, max_vertices).Z
        else:
            _CACHE[key] = lqr_shape(model, W, weights[0], weights[1], reference, max_facets, max_vertices).Z
    return _CACHE[key]


def lqr_shape(model: LTIModel, W: Polytope, Q: FloatArray, R: FloatArray, reference: FloatArray | None = None,
              max_facets: int = MAX_FACETS, max_vertices: int = MAX_VERTICES) -> TubeShape:
    """The λ-contractive RPI shape of the LQR feedback for ``Q``, ``R`` (module docstring)."""
    try:
        K = lqr_gain(model, Q, R)
    except ValueError as exc:
        raise ShapeError(str(exc)) from None
    return contractive_shape(model.A + model.B @ K, W, K, reference, max_facets, max_vertices)


def _modal_blocks(AK: FloatArray) -> tuple[FloatArray, list[tuple[int, int, complex]]]:
    """Real modal basis ``T`` (columns) and the blocks ``(start, size, eigenvalue)``, in a fixed order."""
    vals, vecs = np.linalg.eig(AK)
    order = np.lexsort((np.round(vals.imag, 12), np.round(-np.abs(vals), 12)))
    cols: list[FloatArray] = []
    blocks: list[tuple[int, int, complex]] = []
    used = np.zeros(vals.size, dtype=bool)
    for i in order:
        if used[i]:
            continue
        mu, v = vals[i], vecs[:, i]
        if abs(mu.imag) <= 1e-12 * max(1.0, abs(mu)):
            used[i] = True
            w = np.real(v)
            blocks.append((len(cols), 1, complex(mu.real, 0.0)))
            cols.append(w / np.linalg.norm(w))
            continue
        # A complex pair: keep the one with positive imaginary part, mark its conjugate used.
        j = next(k for k in order if not used[k] and k != i and abs(vals[k] - np.conj(mu)) <= 1e-9 * max(1, abs(mu)))
        used[i] = used[j] = True
        if mu.imag < 0:
            mu, v = vals[j], vecs[:, j]
        # Scale the complex eigenvector so that its real and imaginary parts are orthogonal and
        # of equal length: then A_K acts on (Re v, Im v) as r times a rotation.
        vr, vi = np.real(v), np.imag(v)
        phi = 0.5 * math.atan2(2 * vr @ vi, vr @ vr - vi @ vi)
        v = v * np.exp(-1j * phi)
        vr, vi = np.real(v), np.imag(v)
        scale = np.linalg.norm(vr)
        blocks.append((len(cols), 2, complex(mu)))
        cols += [vr / scale, vi / scale]
    T = np.column_stack(cols)
    return T, blocks


def _polygon(N: int) -> FloatArray:
    """Unit facet normals of the regular N-gon with inradius 1, one facet normal along the first axis."""
    ang = 2 * np.pi * np.arange(N) / N
    return np.column_stack([np.cos(ang), np.sin(ang)])


def _block_gauge(M: FloatArray, N: int) -> float:
    """``max_v gauge(M v)`` over the vertices of the regular N-gon (its induced gauge norm)."""
    G = _polygon(N)
    ang = 2 * np.pi * (np.arange(N) + 0.5) / N
    V = np.column_stack([np.cos(ang), np.sin(ang)]) / math.cos(math.pi / N)
    return float(np.max((V @ M.T) @ G.T))


def contractive_shape(AK: FloatArray, W: Polytope, K: FloatArray, reference: FloatArray | None = None,
                      max_facets: int = MAX_FACETS, max_vertices: int = MAX_VERTICES) -> TubeShape:
    """The λ-contractive polytope of ``A_K`` in real modal coordinates (module docstring).

    ``reference`` (shape (n,)) are the half-widths of the box the shape should
    resemble (the regions' mean half-widths); the free parameters of the modal
    basis (a rotation per complex block, a scale per block) are chosen to make
    the ratio "size that contains the box / size that fits in it" smallest.
    """
    n = AK.shape[0]
    ref = np.ones(n) if reference is None else np.asarray(reference, dtype=float)
    T, blocks = _modal_blocks(AK)
    if np.linalg.cond(T) > 1e8:
        raise ShapeError("the closed loop A + B K is not diagonalisable (repeated eigenvalues in one Jordan "
                         "block); give other LQR weights")
    Tinv = np.linalg.inv(T)
    gauges: list[FloatArray] = []  # facet normals of each block's polygon (block coordinates)
    corners: list[FloatArray] = []  # its vertices
    lam = 0.0
    n_facets, n_vertices = 0, 1
    for start, size, mu in blocks:
        r = abs(mu)
        target = 1.0 - CONTRACTION_MARGIN * (1.0 - r)
        if size == 1:
            G, P, gamma = np.array([[1.0], [-1.0]]), np.array([[1.0], [-1.0]]), r
        else:
            M = Tinv[start:start + 2] @ AK @ T[:, start:start + 2]
            N = 4
            gamma = _block_gauge(M, N)
            while gamma > target:
                N += 2
                if N > max_facets:
                    raise ShapeError(f"a rotating mode (|mu| = {r:.4f}, angle {abs(np.angle(mu)):.4f} rad per step) "
                                     f"needs a polygon of more than {max_facets} sides to be contracted "
                                     f"(abstraction.z_max_facets); give LQR weights with more damping")
                gamma = _block_gauge(M, N)
            G = _polygon(N)
            ang = 2 * np.pi * (np.arange(N) + 0.5) / N
            P = np.column_stack([np.cos(ang), np.sin(ang)]) / math.cos(math.pi / N)
        gauges.append(G)
        corners.append(P)
        lam = max(lam, gamma)
        n_facets += G.shape[0]
        n_vertices *= P.shape[0]
    if n_facets > max_facets:
        raise ShapeError(f"the shape needs {n_facets} facets, more than abstraction.z_max_facets = {max_facets}")
    if n_vertices > max_vertices:
        raise ShapeError(f"the shape has {n_vertices} vertices, more than abstraction.z_max_vertices = "
                         f"{max_vertices}")
    # Vertex combinations in block coordinates, shape (n_vertices, n).
    combos = np.zeros((1, 0))
    for P in corners:
        combos = np.hstack([np.repeat(combos, P.shape[0], axis=0), np.tile(P, (combos.shape[0], 1))])

    def basis(theta: FloatArray) -> FloatArray:
        cols = []
        k = 0
        for (start, size, _), th in zip(blocks, _split(theta, blocks)):
            Tb = T[:, start:start + size] * math.exp(th[0])
            if size == 2:
                c, s = math.cos(th[1]), math.sin(th[1])
                Tb = Tb @ np.array([[c, -s], [s, c]])
            cols.append(Tb)
            k += 1
        return np.hstack(cols)

    def ratio(theta: FloatArray) -> float:
        Tb = basis(theta)
        V = combos @ Tb.T
        D = _facets(Tb, blocks, gauges)
        need = float(np.max(np.abs(D) @ ref))  # box ⊆ need Z
        fit = float(np.min(ref / np.max(np.abs(V), axis=0)))  # fit Z ⊆ box
        return need / fit

    from scipy.optimize import minimize

    x0 = np.zeros(sum(1 + (size == 2) for _, size, _ in blocks))
    best = x0
    if x0.size > 1 or any(size == 2 for _, size, _ in blocks):
        starts = [x0] + [np.where(_rot_mask(blocks), a, 0.0) for a in (np.pi / 4,)]
        results = [minimize(ratio, s0, method="Nelder-Mead", options={"xatol": 1e-4, "fatol": 1e-6, "maxiter": 800})
                   for s0 in starts]
        best = min(results, key=lambda r: (r.fun, tuple(r.x))).x
    Tb = basis(best)
    D = _facets(Tb, blocks, gauges)
    V = combos @ Tb.T
    half = float(np.max(np.abs(V) / ref[None, :]))
    # Rounded so that tiny differences of the eigen-solver between machines do not reach the file.
    Z = Polytope.from_hrep(_round(D), _round(np.full(D.shape[0], 1.0 / half)))
    return TubeShape(Z, K, lam)


def _rot_mask(blocks) -> NDArray[np.bool_]:
    out = []
    for _, size, _ in blocks:
        out += [False] + ([True] if size == 2 else [])
    return np.array(out)


def _split(theta: FloatArray, blocks) -> list[FloatArray]:
    out, k = [], 0
    for _, size, _ in blocks:
        w = 1 + (size == 2)
        out.append(theta[k:k + w])
        k += w
    return out


def _facets(Tb: FloatArray, blocks, gauges) -> FloatArray:
    """Facet normals (rows, right-hand side 1) of ``{x : G_B (Tb^{-1})_B x <= 1}``."""
    Ti = np.linalg.inv(Tb)
    return np.vstack([G @ Ti[start:start + size] for (start, size, _), G in zip(blocks, gauges)])


def _round(a: FloatArray, digits: int = 12) -> FloatArray:
    a = np.asarray(a, dtype=float)
    out = np.zeros_like(a)
    nz = a != 0
    mag = np.floor(np.log10(np.abs(a[nz])))
    out[nz] = np.round(a[nz] / 10.0 ** mag, digits - 1) * 10.0 ** mag
    return out


# ---------------------------------------------------------------- keepability
@dataclass(frozen=True)
class Keepability:
    """Whether a shape can be kept, and the smallest tube size that can.

    Attributes
    ----------
    ok : bool
    eps_min, eps_max : float
        Smallest and largest ``eps`` for which ``eps Z`` is kept (``inf`` and 0
        when none is; the kept sizes form the interval between them).
    """

    ok: bool
    eps_min: float
    eps_max: float


def keepability(model: LTIModel, Z: Polytope, U: Polytope, W: Polytope, input_fraction: float = 1.0) -> Keepability:
    r"""Can ``Z`` be kept at all under ``A``, ``B``, ``U``, ``W``? One LP.

    .. math::

        \min\ \varepsilon \quad\text{s.t.}\quad
        H_z\big(A \varepsilon z_s + B u_s\big) \le \varepsilon - h_W(H_z),\quad
        H_U u_s \le f\, b_U\quad(\text{every vertex } z_s),\quad \varepsilon \ge 0

    with ``f = input_fraction`` (the share of U left to the vertex inputs). Around
    the origin (an equilibrium with input 0) this is the most room a tube of
    shape Z ever has for its vertex inputs, so infeasibility means no tube of
    this shape can be held at constant size anywhere.
    """
    A, B = model.A, model.B
    Hz = gauge_matrix(Z)
    Zv = Z.vertices
    p, m = Zv.shape[0], B.shape[1]
    q = Hz.shape[0]
    hW = W.support(Hz)
    coef = ((Zv @ A.T) @ Hz.T - 1.0).reshape(p * q, 1)  # eps coefficient, rows (s, k)
    HB = sparse.kron(sparse.eye(p), Hz @ B)
    A_dyn = sparse.hstack([sparse.csr_matrix(coef), HB])
    A_u = sparse.hstack([sparse.csr_matrix((p * U.H.shape[0], 1)), sparse.kron(sparse.eye(p), U.H)])
    A_ub = sparse.vstack([A_dyn, A_u], format="csr")
    b_ub = np.concatenate([np.tile(-hW, p), np.tile(input_fraction * U.b, p)])
    c = np.zeros(1 + p * m)
    c[0] = 1.0
    bounds = [(0, None)] + [(None, None)] * (p * m)
    res = linprog(c, A_ub=A_ub, b_ub=b_ub, bounds=bounds, method="highs")
    if res.status != 0 or res.x is None:
        return Keepability(False, math.inf, 0.0)
    top = linprog(-c, A_ub=A_ub, b_ub=b_ub, bounds=bounds, method="highs")
    eps_max = math.inf if top.status == 3 else (float(top.x[0]) if top.status == 0 else float(res.x[0]))
    return Keepability(True, float(res.x[0]), eps_max)
