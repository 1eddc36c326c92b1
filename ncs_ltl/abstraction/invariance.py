# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
r"""Self-loops by robust controlled invariance (paper Section IV-C, IMPLEMENTATION-NOTES section 4).

``(s_i, s_i)`` is a transition when every vertex ``v`` of ``R_i`` has an input
``u_v in U`` with ``A v + B u_v in R_i - W`` (eq. invariance_property); the vertex
inputs are kept, since vertex interpolation with them is the controller of a
final "stay" phase. Among the admissible inputs of each vertex we take the one
that lands deepest inside ``R_i - W``, which lengthens the silent intervals of
the self-triggered controller there:

.. math::

    \max_{u_v, t_v}\ t_v \quad\text{s.t.}\quad
    H_i (A v + B u_v) + t_v \mathbf{1} \le b_i - h_W(H_i),\quad H_U u_v \le b_U

(rows of ``H_i`` have unit norm, so ``t_v`` is a Euclidean depth). The self-loop
exists iff every ``t_v >= 0``. The LPs of a region's vertices share no variable;
they are stacked into one block-diagonal LP, which HiGHS solves as the
independent problems they are.

**Inner stay sets** (IMPLEMENTATION-NOTES section 9). When the region itself is
not robustly invariant (a double integrator's box region: at a corner whose
velocity points outward the state leaves whatever the input), the self-loop is
certified for a set ``S = x_e + eps Z`` inside the region instead, by one LP in
``(x_e, eps, d, u_s)``:

.. math::

    \max\ \varepsilon + d \quad\text{s.t.}\quad
    H_z\big(A(x_e + \varepsilon z_s) + B u_s - x_e\big) \le \varepsilon - h_W(H_z) - d,\quad
    H_i x_e + \varepsilon\, h_Z(H_i) \le b_i,\quad H_U u_s \le b_U,\quad d \ge 0

for every vertex ``z_s`` of Z: ``S`` is robustly invariant with the vertex inputs
``u_s`` (each vertex lands ``d`` deep inside ``S - W``), lies in ``R_i``, and is as
large as possible. Such an ``x_e`` is a point where the input can hold the state
with room to spare (``(I - A) x_e = B u_e`` with ``u_e`` the mean vertex input).
The builder then uses ``S`` as the terminal set of every transition into
``R_i`` (``S ⊆ R_i`` keeps (C.1)).
"""

from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.optimize import linprog

from ..config import Scenario
from ..geometry import Polytope, gauge_matrix
from .system import SelfLoop
from .tubes import LP_MARGIN

#: A landing depth above ``-INVARIANCE_TOL`` counts as inside ``R_i - W``.
INVARIANCE_TOL = 1e-9


def self_loop(scenario: Scenario, name: str, R: Polytope) -> SelfLoop:
    """Check robust invariance of one region and return its vertex inputs."""
    A, B = scenario.model.A, scenario.model.B
    m = B.shape[1]
    V = R.vertices
    q = V.shape[0]
    shrunk = R.pontryagin(scenario.W)  # R_i - W
    Hi, bi = shrunk.H, shrunk.b
    ki, ku = Hi.shape[0], scenario.U.H.shape[0]
    # Variables per vertex: (u_v, t_v).
    block = sparse.bmat([
        [sparse.csr_matrix(Hi @ B), sparse.csr_matrix(np.ones((ki, 1)))],
        [sparse.csr_matrix(scenario.U.H), sparse.csr_matrix((ku, 1))],
    ])
    A_ub = sparse.kron(sparse.eye(q), block, format="csr")
    # Tightened by LP_MARGIN: HiGHS meets constraints to 1e-7, the saved inputs must meet them exactly.
    b_ub = np.concatenate([np.concatenate([bi - Hi @ (A @ v), scenario.U.b]) for v in V]) - LP_MARGIN
    c = np.tile(np.r_[np.zeros(m), -1.0], q)
    res = linprog(c, A_ub=A_ub, b_ub=b_ub, bounds=[(None, None)] * ((m + 1) * q), method="highs")
    if res.status != 0 or res.x is None:
        return SelfLoop(name, False, "LP infeasible", V, np.zeros((q, m)))
    sol = res.x.reshape(q, m + 1)
    u, depth = sol[:, :m], sol[:, m]
    if np.any(depth < -INVARIANCE_TOL):
        worst = int(np.argmin(depth))
        return SelfLoop(name, False, f"not robustly invariant (vertex {worst} lands {-depth[worst]:.3g} outside R - W)",
                        V, u)
    return SelfLoop(name, True, None, V, u)


def inner_stay(scenario: Scenario, name: str, R: Polytope) -> SelfLoop:
    """The largest robustly invariant ``S = x_e + eps Z`` inside ``R`` with its vertex inputs (module docstring)."""
    A, B = scenario.model.A, scenario.model.B
    n, m = B.shape
    Z = scenario.Z
    Hz = gauge_matrix(Z)
    Zv = Z.vertices
    p, q = Zv.shape[0], Hz.shape[0]
    U = scenario.U
    hW = scenario.W.support(Hz)
    # Variables: x_e (n), eps, d, u_0 .. u_{p-1} (p m).
    nv = n + 2 + p * m
    HzAI = Hz @ (A - np.eye(n))
    coef = ((Zv @ A.T) @ Hz.T - 1.0).reshape(p * q, 1)
    dyn = sparse.hstack([sparse.csr_matrix(np.tile(HzAI, (p, 1))), sparse.csr_matrix(coef),
                         sparse.csr_matrix(np.ones((p * q, 1))), sparse.kron(sparse.eye(p), Hz @ B)])
    inside = sparse.hstack([sparse.csr_matrix(R.H), sparse.csr_matrix(Z.support(R.H)[:, None]),
                            sparse.csr_matrix((R.H.shape[0], 1 + p * m))])
    ku = U.H.shape[0]
    inputs = sparse.hstack([sparse.csr_matrix((p * ku, n + 2)), sparse.kron(sparse.eye(p), U.H)])
    A_ub = sparse.vstack([dyn, inside, inputs], format="csr")
    b_ub = np.concatenate([np.tile(-hW, p), R.b, np.tile(U.b, p)]) - LP_MARGIN
    c = np.zeros(nv)
    c[n] = c[n + 1] = -1.0
    bounds = [(None, None)] * n + [(0, None), (0, None)] + [(None, None)] * (p * m)
    res = linprog(c, A_ub=A_ub, b_ub=b_ub, bounds=bounds, method="highs")
    V = R.vertices
    if res.status == 0 and res.x is not None and res.x[n] > 1e-9:
        # Among the optimal sets, the one centred nearest (inf-norm) the region's Chebyshev centre:
        # variables (x_e, eps, d, u, t) with |x_e - c| <= t and eps + d held at its optimum.
        centre = R.chebyshev[0]
        best = -float(res.fun)
        eye = sparse.eye(n)
        A2 = sparse.vstack([
            sparse.hstack([A_ub, sparse.csr_matrix((A_ub.shape[0], 1))]),
            sparse.hstack([sparse.csr_matrix(c[None, :]), sparse.csr_matrix((1, 1))]),
            sparse.hstack([eye, sparse.csr_matrix((n, nv - n)), -np.ones((n, 1))]),
            sparse.hstack([-eye, sparse.csr_matrix((n, nv - n)), -np.ones((n, 1))]),
        ], format="csr")
        b2 = np.concatenate([b_ub, [-(best - 1e-7 * max(1.0, best))], centre, -centre])
        c2 = np.zeros(nv + 1)
        c2[-1] = 1.0
        res2 = linprog(c2, A_ub=A2, b_ub=b2, bounds=bounds + [(0, None)], method="highs")
        if res2.status == 0 and res2.x is not None:
            res = res2
    if res.status != 0 or res.x is None or res.x[n] <= 1e-9:
        why = "LP infeasible" if res.status == 2 else (str(res.message) if res.status != 0 else "only eps = 0")
        return SelfLoop(name, False, f"{name} is not robustly invariant and holds no invariant set x_e + eps Z "
                                     f"({why})", V, np.zeros((V.shape[0], m)))
    x_e, eps = res.x[:n].copy(), float(res.x[n])
    u = res.x[n + 2:n + 2 + p * m].reshape(p, m).copy()
    return SelfLoop(name, True, None, x_e[None, :] + eps * Zv, u, center=x_e, eps=eps)


def self_loops(scenario: Scenario) -> dict[str, SelfLoop]:
    """Self-loop of every region of interest, in file order.

    The region itself when it is robustly invariant (the paper's test), else an
    inner stay set (:func:`inner_stay`); a region with neither has no self-loop.
    """
    out = {}
    for r in scenario.regions:
        loop = self_loop(scenario, r.name, r.polytope)
        if not loop.exists:
            inner = inner_stay(scenario, r.name, r.polytope)
            out[r.name] = inner if inner.exists else SelfLoop(
                r.name, False, f"{loop.reason}; {inner.reason}", loop.vertices, loop.vertex_inputs)
        else:
            out[r.name] = loop
    return out
