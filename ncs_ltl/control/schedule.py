# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The tube schedule followed at run time (the paper's eq. optimal_polytopes).

A plan ``R0 R1 R2 ...`` (a prefix and a cycle of region names) is unrolled
pair by pair into a sequence of tubes ``X*_0 X*_1 ...`` and control sets
``U*_0 U*_1 ...`` (IMPLEMENTATION-NOTES section 6):

- inside pair ``(R_i, R_{i+1})`` with tubes ``X_0..X_L``, steps ``0..L-1`` use
  ``X_l`` both for the trigger test and for the vertex interpolation;
- at a junction (the pair's step ``L`` = the next pair's step 0) the trigger
  test uses the pair's ``X_L`` (inside ``R_{i+1}``) and the interpolation the
  next pair's ``X_0`` and ``U_0``;
- a pair ``(R, R)`` (a self-loop: the final stay, or a one-step stay) has
  ``L = 1`` and uses ``R`` and its vertex inputs for both;
- the cycle wraps from its last pair back to its first.

The schedule is prefix then periodic cycle, so everything is tabulated over
the prefix plus one cycle (plus one step, because the first step of the cycle
is a junction from the prefix the first time and from the cycle's last pair
afterwards) and step ``k`` is reduced modulo the period.

Every tube is stored once as a :class:`TubeSlot` carrying what the controller
needs per step: its H-representation, the right-hand sides of the trigger test
``b - S[l]`` with ``S[l, i] = h_{W_l}(H_i)`` (support of the disturbance reach
set, never its vertices), and the data of its vertex interpolation.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import Delaunay, QhullError

from ..abstraction.system import Abstraction
from ..config import Scenario, scenario_from_dict
from ..errors import ControlError, NcsLtlError
from ..geometry import Polytope, disturbance_reach_support, gauge_matrix
from ..limits import require_memory

FloatArray = NDArray[np.float64]

#: Slack for membership of a measured state in its tube (state units). The
#: tubes come from an LP solved to a primal feasibility tolerance near 1e-7,
#: so a state can sit a hair outside a tube that it provably never left.
CONTAINMENT_TOL = 1e-6

#: Slack of the trigger test (eq. nextcom) on predicted states: exact arithmetic
#: on the prediction, so only round-off needs absorbing.
TRIGGER_TOL = 1e-9


# ---------------------------------------------------------------- interpolation shapes
class BoxShape:
    """Multilinear vertex weights on an axis-aligned box.

    For ``x`` in the box ``[lo, lo + 1/invw]``, with ``t = (x - lo) * invw`` in
    ``[0, 1]^n``, vertex ``s`` gets ``prod_i (t_i if bits[s, i] else 1 - t_i)``:
    non-negative weights summing to one whose combination of the vertices is
    ``x`` (the multilinear interpolation). Deterministic and a few array ops.
    """

    kind = "box"

    def __init__(self, vertices: FloatArray, lo: FloatArray, hi: FloatArray) -> None:
        mid = 0.5 * (lo + hi)
        bits = vertices > mid
        # Every vertex must be a corner, and every corner must appear once.
        corners = np.where(bits, hi, lo)
        if not np.allclose(corners, vertices, atol=1e-9 * (1 + np.abs(hi - lo).max())):
            raise ControlError("interpolation: the vertex list of a box is not its corners")
        codes = bits @ (1 << np.arange(bits.shape[1]))
        if vertices.shape[0] != 2 ** bits.shape[1] or len(set(codes.tolist())) != vertices.shape[0]:
            raise ControlError("interpolation: the vertex list of a box does not list each corner once")
        self.bits = bits
        self.lo = lo
        self.hi = hi


class SimplexShape:
    """Barycentric vertex weights in a fixed triangulation of a polytope.

    The polytope ``co{v_1..v_p}`` is split once into simplices (Qhull's
    Delaunay triangulation of the vertices); a point gets the barycentric
    coordinates of the first simplex that contains it, placed on that simplex's
    vertices. This replaces the per-step LP of the notes with a table lookup,
    which keeps a control step in microseconds.
    """

    kind = "simplex"

    def __init__(self, vertices: FloatArray) -> None:
        p, n = vertices.shape
        try:
            tri = Delaunay(vertices)
        except (QhullError, ValueError):
            raise ControlError("interpolation: the tube shape is degenerate (no interior)") from None
        self.simplices = tri.simplices.copy()
        self.transform = tri.transform.copy()
        self.p = p
        self.n = n

    def weights(self, z: FloatArray) -> FloatArray:
        n = self.n
        T = self.transform
        bary = np.einsum("sij,sj->si", T[:, :n, :], z[None, :] - T[:, n, :])
        lam = np.concatenate([bary, 1.0 - bary.sum(axis=1, keepdims=True)], axis=1)
        worst = lam.min(axis=1)
        s = int(np.argmax(worst >= -1e-9)) if np.any(worst >= -1e-9) else int(np.argmax(worst))
        lam_s = np.clip(lam[s], 0.0, None)
        lam_s /= lam_s.sum()
        w = np.zeros(self.p)
        w[self.simplices[s]] = lam_s
        return w


class ParallelotopeShape:
    """Multilinear vertex weights on a parallelotope ``{z : -lo_i <= g_i . z <= hi_i}`` (n pairs of facets).

    The affine image of a box (the tube shapes of ``Z: auto`` are usually
    parallelotopes): with ``t_i = (g_i . z + lo_i) / (lo_i + hi_i)``, vertex ``s``
    gets ``prod_i (t_i if bits[s, i] else 1 - t_i)``, as on a box. One small
    matrix-vector product more than :class:`BoxShape`, far fewer operations than
    a triangulation in 4-D (measured: 34 simplices for the 4-D double
    integrator's shape).
    """

    kind = "parallelotope"

    def __init__(self, vertices: FloatArray, G: FloatArray, lo: FloatArray, hi: FloatArray) -> None:
        Y = vertices @ G.T
        bits = Y > 0.5 * (hi - lo)
        if not np.allclose(np.where(bits, hi, -lo), Y, atol=1e-7 * (1 + np.abs(Y).max())) or len(
                set((bits @ (1 << np.arange(bits.shape[1]))).tolist())) != vertices.shape[0]:
            raise ControlError("interpolation: the vertex list of a parallelotope does not list each corner once")
        self.G, self.lo, self.inv = G, lo, 1.0 / (lo + hi)
        self.bits = bits
        self.p = vertices.shape[0]

    def weights(self, z: FloatArray) -> FloatArray:
        t = (self.G @ z + self.lo) * self.inv
        np.clip(t, 0.0, 1.0, out=t)
        return np.where(self.bits, t, 1.0 - t).prod(axis=1)


def _parallelotope(P: Polytope) -> tuple[FloatArray, FloatArray, FloatArray] | None:
    """``(G, lo, hi)`` with ``P = {z : -lo <= G z <= hi}`` when P has n pairs of opposite facets, else None."""
    H, b = P.H, P.b
    n = H.shape[1]
    if H.shape[0] != 2 * n:
        return None
    used = np.zeros(2 * n, dtype=bool)
    G, lo, hi = [], [], []
    for a in range(2 * n):
        if used[a]:
            continue
        match = [k for k in range(2 * n) if not used[k] and k != a and np.allclose(H[k], -H[a], atol=1e-9)]
        if not match:
            return None
        k = match[0]
        used[a] = used[k] = True
        G.append(H[a])
        hi.append(b[a])
        lo.append(b[k])
    Gm = np.array(G)
    if abs(np.linalg.det(Gm)) < 1e-9:
        return None
    return Gm, np.array(lo), np.array(hi)


# ---------------------------------------------------------------- tube slots
class TubeSlot:
    """One tube (or region) of the schedule with everything a control step needs.

    Attributes
    ----------
    H : ndarray, shape (r, n)
    b : ndarray, shape (r,)
        The tube is ``{x : H x <= b}``.
    b_reach : ndarray, shape (horizon + 1, r)
        ``b - S[l]`` with ``S[l, i] = h_{W_l}(H_i)``: the trigger test of
        eq. nextcom at ``l`` steps after a transmission is ``H xhat <= b_reach[l]``.
    shape : BoxShape or SimplexShape
        How vertex weights are computed.
    lo, invw : ndarray, shape (n,)
        Box shapes: ``t = (x - lo) * invw`` maps the tube to ``[0, 1]^n``.
    origin, inv_scale : ndarray (n,), float
        Simplex shapes: ``z = (x - origin) * inv_scale`` maps the tube to its shape.
    vertex_inputs : ndarray, shape (p, m)
        ``u*_s`` at the tube's vertices, in the shape's vertex order.
    vertex_effect : ndarray, shape (p, m + n)
        ``[u*_s, B u*_s]`` stacked, so one product gives both ``u`` and ``B u``.
    label : str
        ``"R1->R2 sample 0 step 5"`` or ``"R4 (stay)"``, for messages and plots.
    """

    __slots__ = ("H", "b", "b_reach", "shape", "is_box", "lo", "invw", "gain", "offset", "origin", "inv_scale",
                 "vertex_inputs", "vertex_effect", "label", "center", "eps")

    def weights(self, x: FloatArray) -> FloatArray:
        """Convex weights ``lambda`` over the tube's vertices with ``sum lambda_s x_s = x`` (x inside).

        A point slightly outside the tube is first moved to its nearest point
        of the box (boxes) or the weights are clipped (simplices), so the
        weights are always convex.
        """
        if self.is_box:
            t = (x - self.lo) * self.invw
            np.clip(t, 0.0, 1.0, out=t)
            return np.where(self.shape.bits, t, 1.0 - t).prod(axis=1)
        return self.shape.weights((x - self.origin) * self.inv_scale)

    def box_weights_unclipped(self, x: FloatArray) -> FloatArray:
        """The multilinear weights for a point known to be inside the box, in three array operations.

        Weight ``s`` is ``prod_i (gain[s, i] x_i + offset[s, i])``, the affine
        form of ``t_i`` or ``1 - t_i`` precomputed per tube.
        """
        return (self.gain * x + self.offset).prod(axis=1)

    def violation(self, x: FloatArray) -> float:
        """``max_i (H_i x - b_i)``: positive when ``x`` lies outside the tube."""
        return float(np.max(self.H @ x - self.b))


@dataclass(frozen=True, eq=False)
class PairTubes:
    """The tubes of one plan pair ``(source, target)`` as the schedule uses them.

    ``slots[m][l]`` is the tube ``X_l`` of start sample ``m`` (``l = 0..L``);
    a stay ``(R, R)`` has one sample, ``L = 1`` and ``slots[0] = [R, R]``.
    """

    source: str
    target: str
    L: int
    is_stay: bool
    slots: tuple[tuple[TubeSlot, ...], ...]

    @property
    def n_samples(self) -> int:
        return len(self.slots)


@dataclass(frozen=True, eq=False)
class Schedule:
    """The unrolled plan: which tubes act at each time step.

    Attributes
    ----------
    pairs : tuple of PairTubes
        Prefix pairs, then cycle pairs (the last one wraps to the first cycle pair).
    n_prefix_pairs : int
    offsets : ndarray of int, shape (len(pairs) + 1,)
        First step of each pair in the first pass (``offsets[-1]`` = end of the first cycle).
    cycle_start : int
        First step of the cycle (``offsets[n_prefix_pairs]``).
    period : int
        Steps per cycle ``T``.
    table_start : int
        ``cycle_start + 1``; steps ``k >= table_start + period`` are reduced to
        ``table_start + (k - table_start) mod period``.
    pair_at, step_at : ndarray of int, shape (table_len,)
        Pair index (into ``pairs``) and step inside it used for interpolation at each table step.
    junction_at : ndarray of bool, shape (table_len,)
        Whether the step is a junction: its trigger tube is the previous pair's ``X_L``.
    prev_pair_at : ndarray of int
        Previous pair index (valid where ``junction_at``).
    horizon : int
    Hz : ndarray
        Gauge matrix of Z (rows of every tube's H-representation).
    W, U : Polytope
    """

    pairs: tuple[PairTubes, ...]
    n_prefix_pairs: int
    offsets: np.ndarray
    cycle_start: int
    period: int
    table_start: int
    pair_at: np.ndarray
    step_at: np.ndarray
    junction_at: np.ndarray
    prev_pair_at: np.ndarray
    horizon: int
    Hz: np.ndarray
    W: Polytope
    U: Polytope
    prefix: tuple[str, ...]
    cycle: tuple[str, ...]

    @property
    def table_len(self) -> int:
        return int(self.pair_at.shape[0])

    def index(self, k: int) -> int:
        """Table index of time step ``k >= 0``."""
        if k < self.table_len:
            return k
        return self.table_start + (k - self.table_start) % self.period

    def next_index(self, kk: int) -> int:
        """Table index of the step after table index ``kk``."""
        nxt = kk + 1
        return nxt if nxt < self.table_len else self.table_start

    def interp_slots(self, k: int) -> tuple[TubeSlot, ...]:
        """The tubes used for vertex interpolation at step ``k``, one per start sample."""
        kk = self.index(k)
        pair = self.pairs[self.pair_at[kk]]
        step = int(self.step_at[kk])
        return tuple(s[step] for s in pair.slots)

    def trigger_slots(self, k: int) -> tuple[TubeSlot, ...]:
        """The tubes ``X*_k`` of the trigger test at step ``k``, one per start sample."""
        kk = self.index(k)
        if self.junction_at[kk]:
            prev = self.pairs[self.prev_pair_at[kk]]
            return tuple(s[prev.L] for s in prev.slots)
        return self.interp_slots(k)

    def locate(self, k: int) -> tuple[int, int]:
        """``(pair index, step inside the pair)`` used for interpolation at step ``k``."""
        kk = self.index(k)
        return int(self.pair_at[kk]), int(self.step_at[kk])


# ---------------------------------------------------------------- building
def plan_pairs(prefix: Sequence[str], cycle: Sequence[str]) -> tuple[list[tuple[str, str]], list[tuple[str, str]]]:
    """The pairs of the word ``prefix + cycle^omega``: prefix pairs and cycle pairs.

    Prefix pairs lead from each prefix letter to the next (the last one to
    ``cycle[0]``); cycle pairs go round the cycle, the last one back to its
    first letter. A cycle of one region is the final stay ``(R, R)``.
    """
    word = list(prefix) + list(cycle)
    pre = [(word[i], word[i + 1]) for i in range(len(prefix))]
    cyc = [(cycle[i], cycle[(i + 1) % len(cycle)]) for i in range(len(cycle))]
    return pre, cyc


def _scenario_of(abstraction: Abstraction, scenario: Scenario | None) -> Scenario:
    if scenario is not None:
        if scenario.digest != abstraction.scenario_digest:
            raise ControlError(f"abstraction was built for scenario {abstraction.scenario_digest[:12]}, "
                               f"not for {scenario.name!r}")
        return scenario
    try:
        sc = scenario_from_dict(abstraction.scenario_raw)
        abstraction.check_scenario(sc)  # also: a computed tube shape Z is the stored one
    except NcsLtlError as exc:
        raise ControlError(f"abstraction: its scenario does not validate ({exc})") from None
    return sc


def _check_names(seq: Sequence[str], where: str, states: Sequence[str]) -> tuple[str, ...]:
    if isinstance(seq, str):
        raise ControlError(f"plan {where}: expected a sequence of region names, got the string {seq!r}")
    out = tuple(seq)
    for r in out:
        if not isinstance(r, str):
            raise ControlError(f"plan {where}: {r!r} is not a region name")
        if r not in states:
            raise ControlError(f"plan {where}: region {r!r} is not a state of the abstraction "
                               f"({', '.join(states)})")
    return out


def build_schedule(abstraction: Abstraction, prefix: Sequence[str], cycle: Sequence[str], horizon: int,
                   scenario: Scenario | None = None, *, start: str | None = None,
                   pair_cache: dict[tuple[str, str], PairTubes] | None = None,
                   extra_pairs: Sequence[tuple[str, str]] = ()) -> Schedule:
    """Unroll a plan over an abstraction into the per-step tube tables.

    Parameters
    ----------
    abstraction : Abstraction
    prefix, cycle : sequence of str
        The plan's lasso ``prefix (cycle)^omega`` of region names; the first
        letter must be the abstraction's initial region.
    horizon : int
        Prediction horizon ``H``; the reach-set supports are tabulated up to it.
    scenario : Scenario, optional
        The scenario the abstraction was built for (rebuilt from the file when omitted).
    start : str, optional
        The plan's first region when it is not the initial one (a plan made
        after a task switch, :mod:`ncs_ltl.control.switching`).
    pair_cache : dict, optional
        ``(source, target) -> PairTubes`` shared between schedules of the same
        abstraction, scenario and horizon (filled as pairs are built).
    extra_pairs : sequence of (str, str)
        Pairs to build into ``pair_cache`` as well (a controller that may switch
        plans builds every transition's tubes once, up front).

    Raises
    ------
    ControlError
        When the plan does not belong to the abstraction (unknown region, a
        pair without a transition or a stay without a self-loop, wrong initial
        region) or the horizon is not a positive integer.
    """
    if not isinstance(horizon, (int, np.integer)) or isinstance(horizon, bool) or horizon < 1:
        raise ControlError(f"horizon: must be a positive integer, got {horizon!r}")
    horizon = int(horizon)
    states = tuple(abstraction.states)
    prefix = _check_names(prefix, "prefix", states)
    cycle = _check_names(cycle, "cycle", states)
    if not cycle:
        raise ControlError("plan cycle: is empty (a plan is prefix (cycle)^omega with a non-empty cycle)")
    first = (prefix + cycle)[0]
    if start is None and first != abstraction.init:
        raise ControlError(f"plan: starts in {first!r}, but the abstraction's initial region is {abstraction.init!r}")
    if start is not None and first != start:
        raise ControlError(f"plan: starts in {first!r}, but its start region is {start!r}")

    sc = _scenario_of(abstraction, scenario)
    n = abstraction.A.shape[0]
    if abstraction.B.shape[0] != n:
        raise ControlError("abstraction: A and B have different numbers of rows")
    Hz = gauge_matrix(sc.Z)
    Zv = np.asarray(abstraction.Z_vertices, dtype=float)
    if Zv.ndim != 2 or Zv.shape[1] != n:
        raise ControlError(f"abstraction: Z_vertices must have {n} columns")
    z_shape = _shape_for(sc.Z, Zv)
    pre_pairs, cyc_pairs = plan_pairs(prefix, cycle)
    # Each tube slot tabulates its reach supports over 0..H: check the memory before any table is built.
    slots = sum((t.L + 1) * len(t.samples) if (t := abstraction.transitions.get(pr)) is not None else 1
                for pr in set(pre_pairs + cyc_pairs + list(extra_pairs)))
    rows = max([Hz.shape[0]] + [r.polytope.H.shape[0] for r in sc.regions])
    require_memory(f"horizon: H = {horizon}", 8.0 * (slots + 1) * (horizon + 1) * rows)
    S_z = disturbance_reach_support(abstraction.A, sc.W, Hz, horizon)
    Bt = abstraction.B.T

    cache: dict[tuple[str, str], PairTubes] = {} if pair_cache is None else pair_cache
    pairs: list[PairTubes] = []
    for pair in extra_pairs:
        if pair not in cache:
            cache[pair] = _pair_tubes(abstraction, sc, pair, Hz, z_shape, S_z, Bt, horizon)
    for pair in pre_pairs + cyc_pairs:
        if pair not in cache:
            cache[pair] = _pair_tubes(abstraction, sc, pair, Hz, z_shape, S_z, Bt, horizon)
        pairs.append(cache[pair])

    lengths = np.array([p.L for p in pairs], dtype=int)
    offsets = np.concatenate([[0], np.cumsum(lengths)])
    n_pre = len(pre_pairs)
    cycle_start = int(offsets[n_pre])
    period = int(offsets[-1] - cycle_start)
    table_start = cycle_start + 1
    table_len = table_start + period
    # Unrolled pair sequence: prefix pairs, the cycle, then the cycle again (enough to cover table_len).
    seq = list(range(len(pairs))) + list(range(n_pre, len(pairs)))
    pair_at = np.empty(table_len, dtype=int)
    step_at = np.empty(table_len, dtype=int)
    junction_at = np.zeros(table_len, dtype=bool)
    prev_pair_at = np.full(table_len, -1, dtype=int)
    k = 0
    for pos, j in enumerate(seq):
        for l in range(pairs[j].L):
            if k >= table_len:
                break
            pair_at[k], step_at[k] = j, l
            if l == 0 and pos > 0:
                junction_at[k] = True
                prev_pair_at[k] = seq[pos - 1]
            k += 1
    return Schedule(
        pairs=tuple(pairs), n_prefix_pairs=n_pre, offsets=offsets, cycle_start=cycle_start, period=period,
        table_start=table_start, pair_at=pair_at, step_at=step_at, junction_at=junction_at,
        prev_pair_at=prev_pair_at, horizon=horizon, Hz=Hz, W=sc.W, U=sc.U, prefix=prefix, cycle=cycle,
    )


def _shape_for(P: Polytope, vertices: FloatArray) -> BoxShape | ParallelotopeShape | SimplexShape:
    if P.box is not None:
        lo, hi = P.box
        return BoxShape(vertices, lo, hi)
    par = _parallelotope(P)
    if par is not None and vertices.shape[0] == 2 ** P.dim:
        return ParallelotopeShape(vertices, *par)
    return SimplexShape(vertices)


def _pair_tubes(ab: Abstraction, sc: Scenario, pair: tuple[str, str], Hz: FloatArray,
                z_shape: BoxShape | SimplexShape, S_z: FloatArray, Bt: FloatArray, horizon: int) -> PairTubes:
    src, dst = pair
    m = ab.B.shape[1]
    if src == dst:
        loop = ab.self_loops.get(src)
        if loop is None or not loop.exists:
            why = "" if loop is None or not loop.reason else f" ({loop.reason})"
            raise ControlError(f"plan: stays in {src} but the abstraction has no self-loop ({src}, {src}){why}")
        R = sc.region(src).polytope
        V = np.asarray(loop.vertices, dtype=float)
        Uv = np.asarray(loop.vertex_inputs, dtype=float)
        if V.ndim != 2 or Uv.shape != (V.shape[0], m):
            raise ControlError(f"abstraction: self-loop {src} has {Uv.shape} vertex inputs for {V.shape} vertices")
        if getattr(loop, "center", None) is not None:  # an inner stay set center + eps Z (a tube slot)
            c, e = np.asarray(loop.center, dtype=float), float(loop.eps)
            slot = _make_slot(Hz, e + Hz @ c, S_z, z_shape, Uv, Bt, f"{src} (stay set)", center=c, eps=e)
            return PairTubes(src, dst, 1, True, ((slot, slot),))
        shape = _shape_for(R, V)
        S = disturbance_reach_support(ab.A, sc.W, R.H, horizon)
        slot = _make_slot(R.H, R.b, S, shape, Uv, Bt, f"{src} (stay)", center=None, eps=None)
        return PairTubes(src, dst, 1, True, ((slot, slot),))
    t = ab.transitions.get(pair)
    if t is None or not t.exists:
        why = "" if t is None or not t.reason else f" ({t.reason})"
        raise ControlError(f"plan: needs the transition {src} -> {dst}, which the abstraction does not have{why}")
    if not t.samples:
        raise ControlError(f"abstraction: transition {src} -> {dst} has no tube samples")
    p = z_shape.bits.shape[0] if isinstance(z_shape, BoxShape) else z_shape.p
    samples = []
    for si, s in enumerate(t.samples):
        L = s.L
        if L != t.L or s.centers.shape != (L + 1, Hz.shape[1]) or s.vertex_inputs.shape != (L, p, m):
            raise ControlError(f"abstraction: transition {src} -> {dst} sample {si} has inconsistent array shapes")
        slots = []
        for l in range(L + 1):
            c, e = s.centers[l], float(s.eps[l])
            Uv = s.vertex_inputs[l] if l < L else np.zeros((p, m))  # X_L never interpolates
            slots.append(_make_slot(Hz, e + Hz @ c, S_z, z_shape, Uv, Bt,
                                    f"{src}->{dst} sample {si} step {l}", center=c, eps=e))
        samples.append(tuple(slots))
    return PairTubes(src, dst, t.L, False, tuple(samples))


def _make_slot(H: FloatArray, b: FloatArray, S: FloatArray, shape: BoxShape | SimplexShape, Uv: FloatArray,
               Bt: FloatArray, label: str, center: FloatArray | None, eps: float | None) -> TubeSlot:
    slot = TubeSlot()
    slot.H = H
    slot.b = np.asarray(b, dtype=float)
    slot.b_reach = slot.b[None, :] - S
    slot.shape = shape
    slot.is_box = isinstance(shape, BoxShape)
    slot.center = center
    slot.eps = eps
    if center is None:  # a region: the shape is the region itself
        if slot.is_box:
            slot.lo = shape.lo
            slot.invw = 1.0 / (shape.hi - shape.lo)
        slot.origin = np.zeros(H.shape[1])
        slot.inv_scale = 1.0
    else:  # a tube center + eps Z
        if slot.is_box:
            slot.lo = center + eps * shape.lo
            width = eps * (shape.hi - shape.lo)
            # A tube of size 0 is a point: any weights are exact there.
            slot.invw = np.divide(1.0, width, out=np.zeros_like(width), where=width > 1e-12)
        slot.origin = center
        slot.inv_scale = 1.0 / eps if eps > 1e-12 else 0.0
    if slot.is_box:
        # t_i = (x_i - lo_i) invw_i; the factor of vertex s is t_i (bit set) or 1 - t_i.
        sign = np.where(shape.bits, 1.0, -1.0)
        slot.gain = sign * slot.invw[None, :]
        slot.offset = np.where(shape.bits, 0.0, 1.0) - sign * (slot.lo * slot.invw)[None, :]
    slot.vertex_inputs = np.asarray(Uv, dtype=float)
    slot.vertex_effect = np.hstack([slot.vertex_inputs, slot.vertex_inputs @ Bt])
    slot.label = label
    return slot
