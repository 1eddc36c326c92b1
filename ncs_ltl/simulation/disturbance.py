"""Disturbance models ``w_k`` of ``x_{k+1} = A x_k + B u_k + w_k`` (zero, uniform in W, random vertex, adversarial).

Draws depend only on ``(seed, k)`` (and, for the adversary, on the state), so an
offline run and a networked run with the same seed see the same disturbances.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ControlError, ScenarioError
from ..geometry import Polytope

if TYPE_CHECKING:  # pragma: no cover
    from ..control.self_triggered import SelfTriggeredController

FloatArray = NDArray[np.float64]

DISTURBANCES = ("zero", "uniform", "vertices", "adversarial")

_BLOCK = 256  # disturbance draws are made in blocks of steps, each block seeded by (seed, block)


# ---------------------------------------------------------------- disturbances
class Disturbance:
    """A disturbance model ``w_k = d(k, x_k, u_k)`` with ``w_k in W``.

    Parameters
    ----------
    kind : str
        ``"zero"``, ``"uniform"`` (uniform in W), ``"vertices"`` (a random
        vertex of W each step) or ``"adversarial"`` (each step the vertex of W
        that pushes ``A x_k + B u_k + w`` furthest out of the tube ``X*_{k+1}``).
    W : Polytope
    seed : int
    controller : SelfTriggeredController, optional
        Needed by ``"adversarial"`` (it knows the tube schedule).

    Notes
    -----
    Random draws for step ``k`` come from a generator seeded with
    ``(seed, k // 256)`` and depend on nothing else, so they are the same
    whatever the order or process in which steps are asked for.
    """

    def __init__(self, kind: str, W: Polytope, seed: int = 0, controller: SelfTriggeredController | None = None):
        if kind not in DISTURBANCES:
            raise ScenarioError(f"disturbance: unknown kind {kind!r} (expected one of {', '.join(DISTURBANCES)})")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ScenarioError(f"disturbance seed: expected a non-negative integer, got {seed!r}")
        if kind == "adversarial" and controller is None:
            raise ScenarioError("disturbance: 'adversarial' needs the controller (its tube schedule)")
        self.kind = kind
        self.W = W
        self.seed = int(seed)
        self.controller = controller
        self.n = W.dim
        self._V = W.vertices
        self._blocks: dict[int, FloatArray] = {}

    def _block(self, b: int) -> FloatArray:
        blk = self._blocks.get(b)
        if blk is None:
            rng = np.random.default_rng([self.seed, b])
            if self.kind == "vertices":
                blk = self._V[rng.integers(self._V.shape[0], size=_BLOCK)]
            elif self.W.box is not None:  # exact: uniform in a box
                lo, hi = self.W.box
                blk = lo + rng.random((_BLOCK, self.n)) * (hi - lo)
            else:  # rejection from the bounding box, a fixed number of tries per step
                lo, hi = self._V.min(axis=0), self._V.max(axis=0)
                blk = np.empty((_BLOCK, self.n))
                for i in range(_BLOCK):
                    while True:
                        cand = lo + rng.random((64, self.n)) * (hi - lo)
                        inside = self.W.contains(cand, tol=0.0)
                        if np.any(inside):
                            blk[i] = cand[int(np.argmax(inside))]
                            break
            if len(self._blocks) > 64:
                self._blocks.clear()
            self._blocks[b] = blk
        return blk

    def __call__(self, k: int, x: ArrayLike | None = None, u: ArrayLike | None = None) -> FloatArray:
        """``w_k`` for the step from ``x`` under input ``u`` (both needed only by the adversary)."""
        if self.kind == "zero":
            return np.zeros(self.n)
        if self.kind == "adversarial":
            if x is None or u is None:
                raise ControlError("adversarial disturbance: needs the state and the input of the step")
            ctrl = self.controller
            x_nom = ctrl.A @ np.asarray(x, dtype=float) + ctrl.B @ np.asarray(u, dtype=float)
            H, b = ctrl.trigger_tube(k + 1, x_nom)
            # How far each vertex of W pushes the state outside X*_{k+1} (largest row excess).
            excess = (H @ (x_nom[:, None] + self._V.T)).T - b
            return self._V[int(np.argmax(excess.max(axis=1)))].copy()
        b, i = divmod(int(k), _BLOCK)
        return self._block(b)[i].copy()


def make_disturbance(kind: str, W: Polytope, seed: int = 0,
                     controller: SelfTriggeredController | None = None) -> Disturbance:
    """A disturbance model (see :class:`Disturbance`)."""
    return Disturbance(kind, W, seed, controller)

