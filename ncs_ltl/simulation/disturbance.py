# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Disturbance models ``w_k`` of ``x_{k+1} = A x_k + B u_k + w_k``.

Random models (``zero``, ``uniform`` in W, a random ``vertices`` of W) and
models that play against the controller, hostile to its transmissions:

- ``adversarial``: each step the vertex of W that pushes ``A x_k + B u_k + w``
  furthest out of the next tube ``X*_{k+1}`` (greedy, one step).
- ``blocking``: each step the vertex of W that pushes the state towards the
  nearest blocking set of the transition it is on (an obstacle, a region other
  than the transition's two, the outside of the outer set): where the tubes
  are thin.
- ``slack``: follows the controller's packets (it mirrors them: a packet is a
  pure function of ``(k, x_k)``) and, for the whole silence of a packet, pushes
  along the constraint that ended that silence, i.e. the row of the trigger
  test (eq. nextcom) one step past the packet with the least slack; the
  state then reaches the next communication step where the tube closes first.
- ``lookahead``: mirrors the packets too and, at each communication step,
  chooses the silence's pushes (one direction, each ``w_j`` the vertex of W
  that moves the state furthest along it at the next communication step)
  among a few directions (the corners or the facet normals of the tube shape Z,
  whichever are fewer) so that the *next* packet's silence ``l*`` is shortest.

Every model returns a point of W: the random ones draw from W, all the others
return a vertex of W. Draws depend only on ``(seed, k)``; the hostile models
are deterministic functions of the run (the state, the input, the
controller's schedule), with exact ties between vertices (a direction along
an axis of a box W) going to the vertex first in an order drawn from the seed
once per run (``blocking``, ``slack``, ``lookahead``; ``adversarial`` keeps
the first vertex, as it always has). So an offline run and a networked
run with the same seed see the same disturbances.
"""

from __future__ import annotations

import weakref
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ControlError, ScenarioError
from ..geometry import Polytope

if TYPE_CHECKING:  # pragma: no cover
    from ..control.self_triggered import SelfTriggeredController

FloatArray = NDArray[np.float64]

DISTURBANCES = ("zero", "uniform", "vertices", "adversarial", "blocking", "slack", "lookahead")

#: The models that need the controller: its tube schedule (and, for ``slack`` and ``lookahead``, its packets).
NEEDS_CONTROLLER = ("adversarial", "blocking", "slack", "lookahead")

#: The models that mirror the controller's packets (a SwitchingController's packets are not a pure function).
MIRRORS_PACKETS = ("slack", "lookahead")

_BLOCK = 256  # disturbance draws are made in blocks of steps, each block seeded by (seed, block)
_RANK_STREAM = 1 << 40  # the stream of the tie order (block indices never reach it)
_TIE = 1e-12  # relative tolerance of an exact tie between vertices of W


# ---------------------------------------------------------------- disturbances
class Disturbance:
    """A disturbance model ``w_k = d(k, x_k, u_k)`` with ``w_k in W``.

    Parameters
    ----------
    kind : str
        One of :data:`DISTURBANCES` (module docstring).
    W : Polytope
    seed : int
    controller : SelfTriggeredController, optional
        Needed by the models of :data:`NEEDS_CONTROLLER` (they know the tube
        schedule, and ``slack`` / ``lookahead`` the packets).

    Notes
    -----
    Random draws for step ``k`` come from a generator seeded with
    ``(seed, k // 256)`` and depend on nothing else, so they are the same
    whatever the order or process in which steps are asked for. The packet
    mirrors of ``slack`` and ``lookahead`` resynchronise whenever the input
    they are given is not the one they expect (another packet strategy, a
    resend): their ``w_k`` stays in W either way.
    """

    def __init__(self, kind: str, W: Polytope, seed: int = 0, controller: SelfTriggeredController | None = None):
        if kind not in DISTURBANCES:
            raise ScenarioError(f"disturbance: unknown kind {kind!r} (expected one of {', '.join(DISTURBANCES)})")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ScenarioError(f"disturbance seed: expected a non-negative integer, got {seed!r}")
        if kind in NEEDS_CONTROLLER and controller is None:
            raise ScenarioError(f"disturbance: {kind!r} needs the controller (its tube schedule)")
        if kind in ("blocking",) + MIRRORS_PACKETS and not hasattr(controller, "interpolation_packet"):
            raise ScenarioError(f"disturbance: {kind!r} follows one plan's schedule and packets; it needs a "
                                "SelfTriggeredController (runs with task switches: use 'adversarial')")
        self.kind = kind
        self.W = W
        self.seed = int(seed)
        self.controller = controller
        self.n = W.dim
        self._V = W.vertices
        self._blocks: dict[int, FloatArray] = {}
        # Exact ties between vertices (a direction along an axis of a box W) go to the vertex first in a
        # seeded order, the same all run long: a hostile model keeps pushing one way.
        self._rank = np.random.default_rng([self.seed, _RANK_STREAM]).permutation(self._V.shape[0])
        self._model: Any = None
        if kind == "blocking":
            self._model = _Blocking(self, controller)
        elif kind == "slack":
            self._model = _Slack(self, controller)
        elif kind == "lookahead":
            self._model = _Lookahead(self, controller)

    def _block(self, b: int) -> FloatArray:
        blk = self._blocks.get(b)
        if blk is None:
            rng = np.random.default_rng([self.seed, b])
            if self.kind == "vertices":
                blk = self._V[rng.integers(self._V.shape[0], size=_BLOCK)]
            else:
                blk = uniform_in(self.W, rng, _BLOCK)
            if len(self._blocks) > 64:
                self._blocks.clear()
            self._blocks[b] = blk
        return blk

    def vertex_along(self, d: FloatArray) -> int:
        """Index of the vertex of W furthest along ``d``; exact ties go to the first in the run's seeded order."""
        score = self._V @ d
        i = int(score.argmax())
        top = score[i]
        close = score >= top - _TIE * (1.0 + abs(top))
        if np.count_nonzero(close) == 1:
            return i
        best = np.flatnonzero(close)
        return int(best[np.argmin(self._rank[best])])

    def __call__(self, k: int, x: ArrayLike | None = None, u: ArrayLike | None = None) -> FloatArray:
        """``w_k`` for the step from ``x`` under input ``u`` (both needed only by the hostile models)."""
        if self.kind == "zero":
            return np.zeros(self.n)
        if self.kind in NEEDS_CONTROLLER:
            if x is None or u is None:
                raise ControlError(f"{self.kind} disturbance: needs the state and the input of the step")
            xv, uv = np.asarray(x, dtype=float), np.asarray(u, dtype=float)
            if self._model is not None:
                return self._V[self._model(int(k), xv, uv)].copy()
            ctrl = self.controller
            x_nom = ctrl.A @ xv + ctrl.B @ uv
            H, b = ctrl.trigger_tube(k + 1, x_nom)
            # How far each vertex of W pushes the state outside X*_{k+1} (largest row excess).
            excess = (H @ (x_nom[:, None] + self._V.T)).T - b
            return self._V[int(np.argmax(excess.max(axis=1)))].copy()
        b, i = divmod(int(k), _BLOCK)
        return self._block(b)[i].copy()


def uniform_in(P: Polytope, rng: np.random.Generator, count: int) -> FloatArray:
    """``count`` points drawn uniformly in the polytope ``P`` (shape ``(count, n)``).

    Exact for a box; otherwise by rejection from the bounding box of the
    vertices, in batches of 64 candidates per point.
    """
    n = P.dim
    if P.box is not None:
        lo, hi = P.box
        return lo + rng.random((count, n)) * (hi - lo)
    V = P.vertices
    lo, hi = V.min(axis=0), V.max(axis=0)
    out = np.empty((count, n))
    for i in range(count):
        while True:
            cand = lo + rng.random((64, n)) * (hi - lo)
            inside = P.contains(cand, tol=0.0)
            if np.any(inside):
                out[i] = cand[int(np.argmax(inside))]
                break
    return out


def make_disturbance(kind: str, W: Polytope, seed: int = 0,
                     controller: SelfTriggeredController | None = None) -> Disturbance:
    """A disturbance model (see :class:`Disturbance`)."""
    return Disturbance(kind, W, seed, controller)


# ---------------------------------------------------------------- hostile models
def _trigger_pair(schedule: Any, k: int) -> int:
    """Index (into ``schedule.pairs``) of the pair whose tube is the trigger tube ``X*_k``."""
    kk = schedule.index(k)
    return int(schedule.prev_pair_at[kk] if schedule.junction_at[kk] else schedule.pair_at[kk])


# schedule -> per pair: (box lo, box hi, other facets H, b, owner) of its blocking sets; built once per controller.
_BLOCKING_SETS: "weakref.WeakKeyDictionary[Any, list]" = weakref.WeakKeyDictionary()
_SCENARIOS: dict[str, Any] = {}  # scenario digest -> Scenario (the blocking sets of an abstraction's scenario)


def _scenario_of_controller(ctrl: Any) -> Any:
    ab = ctrl.abstraction
    sc = _SCENARIOS.get(ab.scenario_digest)
    if sc is None:
        from ..config import scenario_from_dict

        if len(_SCENARIOS) > 8:
            _SCENARIOS.clear()
        sc = _SCENARIOS[ab.scenario_digest] = scenario_from_dict(ab.scenario_raw)
    return sc


def _blocking_sets(ctrl: Any) -> list:
    sch = ctrl.schedule
    hit = _BLOCKING_SETS.get(sch)
    if hit is None:
        sc = _scenario_of_controller(ctrl)
        hit = []
        for p in sch.pairs:
            sets = [o.polytope for o in sc.obstacles] + [r.polytope for r in sc.regions
                                                         if r.name not in (p.source, p.target)]
            boxes = [P.box for P in sets if P.box is not None]
            other = [P for P in sets if P.box is None]
            lo = np.array([bx[0] for bx in boxes]).reshape(-1, sc.n)
            hi = np.array([bx[1] for bx in boxes]).reshape(-1, sc.n)
            H = np.vstack([P.H for P in other]) if other else np.zeros((0, sc.n))
            b = np.concatenate([P.b for P in other]) if other else np.zeros(0)
            owner = np.concatenate([np.full(P.b.shape[0], i) for i, P in enumerate(other)]) if other else np.zeros(0)
            hit.append((lo, hi, H, b, owner.astype(int), len(other)))
        hit.append((sc.outer.H, sc.outer.b))
        _BLOCKING_SETS[sch] = hit
    return hit


class _Blocking:
    """Push towards the nearest blocking set of the transition the state is on.

    The blocking sets of a pair ``(R_i, R_j)`` are those of ``X_ij``
    (IMPLEMENTATION-NOTES section 2): the obstacles, the regions other than
    ``R_i`` and ``R_j``, and the outside of the outer set; the tubes of the pair
    keep clear of them (``eps_bar``), so they are where the tubes are thin. The
    direction is taken from ``A x + B u``: to the nearest point of a box (exact),
    into the nearest facet half-space of another polytope (its distance is the
    largest facet excess, exact unless the nearest point is on a lower face), and
    out through the nearest facet of the outer set.
    """

    def __init__(self, dist: Disturbance, ctrl: Any) -> None:
        self.dist = dist
        self.ctrl = ctrl
        self.sets = _blocking_sets(ctrl)
        sch = ctrl.schedule
        self.pair_at = [_trigger_pair(sch, kk) for kk in range(sch.table_len)]  # per table step, as a plain list

    def __call__(self, k: int, x: FloatArray, u: FloatArray) -> int:
        ctrl = self.ctrl
        xn = ctrl.A @ x + ctrl.B @ u
        lo, hi, H, b, owner, n_other = self.sets[self.pair_at[ctrl.schedule.index(k + 1)]]
        oH, ob = self.sets[-1]
        gap = ob - oH @ xn  # distance to the outside of the outer set, per facet
        i = int(np.argmin(gap))
        best, d = gap[i], oH[i]
        if lo.shape[0]:
            diff = np.clip(xn, lo, hi) - xn
            sq = np.einsum("ij,ij->i", diff, diff)
            j = int(np.argmin(sq))
            if sq[j] < best * abs(best):  # squared distances (best < 0 only outside the outer set)
                best, d = float(np.sqrt(sq[j])), diff[j]
        if n_other:
            exc = H @ xn - b
            per = np.full(n_other, -np.inf)
            np.maximum.at(per, owner, exc)
            j = int(np.argmin(per))
            if per[j] < best:
                rows = np.flatnonzero(owner == j)
                d = -H[rows[int(np.argmax(exc[rows]))]]
        return self.dist.vertex_along(d)


class _PacketMirror:
    """The controller's packets, recomputed by the disturbance (a packet is a pure function of ``(k, x_k)``).

    At a communication step it asks the controller for the packet of ``x_k`` and
    plans the vertex of W of every step of the silence (:meth:`plan`); it starts
    over whenever the step or the input is not the one the mirrored packet
    predicts.
    """

    def __init__(self, dist: Disturbance, ctrl: Any) -> None:
        self.dist = dist
        self.ctrl = ctrl
        self.A = np.asarray(ctrl.A, dtype=float)
        self.B = np.asarray(ctrl.B, dtype=float)
        self.powers = [np.eye(self.A.shape[0])]
        for _ in range(ctrl.horizon + 1):
            self.powers.append(self.A @ self.powers[-1])
        self._along: dict[Any, list[int]] = {}
        self.start = -1
        self.inputs: FloatArray | None = None
        self.picks: list[int] = []

    def __call__(self, k: int, x: FloatArray, u: FloatArray) -> int:
        i = k - self.start
        if self.inputs is None or not 0 <= i < len(self.picks) or not np.array_equal(u, self.inputs[i]):
            pk = self.ctrl.packet(k, x)
            self.start, self.inputs = k, pk.inputs
            self.picks = self.plan(k, x, pk)
            i = 0
        return self.picks[i]

    def pushes(self, key: Any, d: FloatArray, L: int, at: int) -> list[int]:
        """The vertices ``w_{k+j}`` (``j < L``) moving the state at step ``k + at`` furthest along ``d``.

        ``w_{k+j}`` reaches step ``k + at`` as ``A^{at-1-j} w_{k+j}``, so it is the vertex
        furthest along ``(A^{at-1-j})^T d``; tabulated per direction ``key``, once a run.
        """
        tab = self._along.get(key)
        if tab is None:
            tab = self._along[key] = [self.dist.vertex_along(d @ P) for P in self.powers]
        return [tab[at - 1 - j] for j in range(L)]

    def plan(self, k: int, x: FloatArray, pk: Any) -> list[int]:  # pragma: no cover - abstract
        raise NotImplementedError


class _Slack(_PacketMirror):
    """Push, for the whole silence, along the row of the trigger test one step past the packet with least slack.

    The packet's prediction is continued by one step of vertex interpolation
    (eq. com_input) in the tube at ``k + l*``; the trigger tubes at ``k + l* + 1``
    (one per start sample) give the slacks ``b_reach[l] - H xhat`` with
    ``l = min(l* + 1, H)``; in the sample with the largest least slack (the one
    the controller can follow), the row with the least slack is the constraint
    that ended the silence.
    """

    def plan(self, k: int, x: FloatArray, pk: Any) -> list[int]:
        ctrl = self.ctrl
        L = pk.l_star
        xL = pk.predicted[L]
        sch = ctrl.schedule
        slots = sch.interp_slots(k + L)
        slot = slots[0] if len(slots) == 1 else min(slots, key=lambda s: s.violation(xL))
        xf = self.A @ xL + (slot.weights(xL) @ slot.vertex_effect)[ctrl.m:]
        lf = min(L + 1, ctrl.horizon)
        best = None
        for s in sch.trigger_slots(k + L + 1):
            slack = s.b_reach[lf] - s.H @ xf
            i = int(np.argmin(slack))
            if best is None or slack[i] > best[0]:
                best = (slack[i], s.H, i)
        _, H, i = best
        return self.pushes((id(H), i), H[i], L, L + 1)


class _Lookahead(_PacketMirror):
    """Choose the silence's pushes that make the next packet's silence shortest.

    Inputs are fixed during a silence, so the state at the next communication
    step ``c = k + l*`` is known for any choice of the silence's disturbances. For
    each candidate direction ``d`` (the corners of Z, or its facet normals when
    they are fewer) the pushes along ``d`` (:meth:`pushes`) give one such state,
    computed step by step exactly as the plant does; the controller's own packet
    at ``c`` for it is computed, and the direction whose packet has the smallest
    ``l*`` wins (then the state nearest its tube's boundary; then the first
    direction; the first with ``l* = 1``, the least there is, ends the search).
    """

    def __init__(self, dist: Disturbance, ctrl: Any) -> None:
        super().__init__(dist, ctrl)
        Zv = np.asarray(ctrl.abstraction.Z_vertices, dtype=float)
        Hz = ctrl.schedule.Hz
        D = Zv if Zv.shape[0] <= Hz.shape[0] else Hz
        self.directions = D / np.linalg.norm(D, axis=1, keepdims=True)

    def plan(self, k: int, x: FloatArray, pk: Any) -> list[int]:
        L = pk.l_star
        A, B, V = self.A, self.B, self.dist._V
        best: tuple | None = None
        for di, d in enumerate(self.directions):
            picks = self.pushes(di, d, L, L)
            xc = x
            for u, w in zip(pk.inputs, picks):  # the plant's own arithmetic (Plant.step)
                xc = A @ xc + B @ u + V[w]
            nxt = self.ctrl.packet(k + L, xc)
            score = (nxt.l_star, -nxt.violation)
            if best is None or score < best[0]:
                best = (score, picks)
                if nxt.l_star == 1:  # no packet is shorter: the other directions need not be tried
                    break
        return best[1]
