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
"""

from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.optimize import linprog

from ..config import Scenario
from ..geometry import Polytope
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


def self_loops(scenario: Scenario) -> dict[str, SelfLoop]:
    """Self-loop of every region of interest, in file order."""
    return {r.name: self_loop(scenario, r.name, r.polytope) for r in scenario.regions}
