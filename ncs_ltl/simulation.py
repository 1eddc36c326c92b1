"""The closed loop: disturbance models, the plant, the simulator and the run check.

- :func:`make_disturbance`: ``w_k`` for ``x_{k+1} = A x_k + B u_k + w_k`` (zero,
  uniform in W, random vertex of W, adversarial). Draws depend only on
  ``(seed, k)`` (and, for the adversary, on the state), so an offline run and a
  networked run with the same seed see the same disturbances and make the same
  transmissions.
- :class:`Plant`: the plant of eq. sys.
- :func:`simulate`: Algorithm 1 in closed loop for a number of steps; with
  ``periodic=True`` the periodic baseline (``l* = 1`` always); with
  ``strategy="optimized"`` the LP-chosen packets of :mod:`ncs_ltl.control.optimized`.
- :func:`verify_run`: checks a run (any array of states, e.g. the ground truth
  recorded in a bag) against the abstraction and plan *without* the controller
  code: tube exits per step, obstacle hits, leaving the outer set, the trace
  (Definitions 1-2), its consistency with the plan's word, and Spot's verdict
  on the lasso formed by the run's trace and the plan's cycle.
- :func:`transmission_lower_bound`: the bound of IMPLEMENTATION-NOTES section 7.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import linprog

from .abstraction.system import Abstraction
from .config import Scenario
from .control.schedule import CONTAINMENT_TOL
from .control.self_triggered import STATUS_OK, SelfTriggeredController
from .dynamics import LTIModel
from .errors import ControlError, ScenarioError
from .geometry import Polytope, gauge_matrix

FloatArray = NDArray[np.float64]

DISTURBANCES = ("zero", "uniform", "vertices", "adversarial")

#: Paper, Section VI: transmissions over k in [0, 800] (H = 10).
PAPER_TRANSMISSIONS = {"phi1": 121, "phi2": 141, "phi3": 190}
PAPER_PHI1_FIRST_40 = 8
PAPER_PERIODIC = 801

#: The paper's three formulas (Section VI).
PAPER_FORMULAS = {
    "phi1": "G(F p1 & F p2 & F p3 & F p4)",
    "phi2": "G(F p2 & F p3)",
    "phi3": "F p3 & F G p4",
}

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


class Plant:
    """The plant ``x_{k+1} = A x_k + B u_k + w_k`` (eq. sys).

    Parameters
    ----------
    model : LTIModel
    x0 : array_like, shape (n,)
    disturbance : callable ``(k, x, u) -> w``, optional
        Zero when omitted.

    Attributes
    ----------
    k : int
        Current step.
    x : ndarray, shape (n,)
        Current state ``x_k``.
    last_w : ndarray or None
        The disturbance of the last step.
    """

    def __init__(self, model: LTIModel, x0: ArrayLike,
                 disturbance: Callable[[int, FloatArray, FloatArray], FloatArray] | None = None) -> None:
        self.A = np.asarray(model.A, dtype=float)
        self.B = np.asarray(model.B, dtype=float)
        self.x = np.array(x0, dtype=float)
        if self.x.shape != (self.A.shape[0],):
            raise ScenarioError(f"x0: expected a vector of length {self.A.shape[0]}, got shape {self.x.shape}")
        self.k = 0
        self.disturbance = disturbance
        self.last_w: FloatArray | None = None

    def step(self, u: ArrayLike) -> FloatArray:
        """Apply ``u_k`` for one step; returns ``x_{k+1}``."""
        uv = np.asarray(u, dtype=float)
        if uv.shape != (self.B.shape[1],):
            raise ControlError(f"input: expected a vector of length {self.B.shape[1]}, got shape {uv.shape}")
        w = np.zeros(self.A.shape[0]) if self.disturbance is None else self.disturbance(self.k, self.x, uv)
        self.x = self.A @ self.x + self.B @ uv + w
        self.last_w = w
        self.k += 1
        return self.x


# ---------------------------------------------------------------- simulation
@dataclass(frozen=True, eq=False)
class SimResult:
    """One closed-loop run.

    Attributes
    ----------
    states : ndarray, shape (steps + 1, n)
        ``x_0 .. x_steps``.
    inputs : ndarray, shape (steps, m)
    disturbances : ndarray, shape (steps, n)
    comm_steps : ndarray of int
        The steps ``k`` in ``[0, steps]`` at which the plant sent its state.
    l_star : ndarray of int
        ``l*`` of each packet (same length as ``comm_steps``).
    statuses : tuple of str
        Packet statuses (``"ok"`` / ``"outside_tube"``).
    packet_times_s : ndarray
        Controller time per packet (seconds).
    loop_time_s : float
        Wall time of the whole closed loop.
    steps, horizon, seed : int
    disturbance : str
    periodic : bool
        The periodic baseline (``l* = 1`` always).
    prefix, cycle : tuple of str
        The plan followed.
    strategy : str
        The controller's packet strategy (``"interpolation"``: the paper's).
    """

    states: np.ndarray
    inputs: np.ndarray
    disturbances: np.ndarray
    comm_steps: np.ndarray
    l_star: np.ndarray
    statuses: tuple[str, ...]
    packet_times_s: np.ndarray
    loop_time_s: float
    steps: int
    horizon: int
    seed: int
    disturbance: str
    periodic: bool
    prefix: tuple[str, ...]
    cycle: tuple[str, ...]
    strategy: str = "interpolation"

    @property
    def transmissions(self) -> int:
        """Transmission instants over ``k in [0, steps]``."""
        return int(self.comm_steps.shape[0])

    def transmissions_until(self, k: int) -> int:
        """Transmission instants over ``[0, k]``."""
        return int(np.count_nonzero(self.comm_steps <= k))

    @property
    def outside_packets(self) -> int:
        return sum(s != STATUS_OK for s in self.statuses)


def _lasso(plan: Any) -> tuple[tuple[str, ...], tuple[str, ...]]:
    if isinstance(plan, tuple) and len(plan) == 2 and not isinstance(plan[0], str):
        return tuple(plan[0]), tuple(plan[1])
    try:
        return tuple(plan.prefix), tuple(plan.cycle)
    except (AttributeError, TypeError):
        raise ControlError("plan: expected a planning.Plan or a (prefix, cycle) pair of region-name tuples") from None


def simulate(scenario: Scenario, abstraction: Abstraction, plan: Any, steps: int = 800,
             disturbance: str | Callable[..., FloatArray] = "uniform", seed: int = 0, horizon: int | None = None,
             *, periodic: bool = False, x0: ArrayLike | None = None,
             controller: SelfTriggeredController | None = None, strategy: str | None = None) -> SimResult:
    """Run Algorithm 1 (or the periodic scheme) in closed loop.

    Parameters
    ----------
    scenario, abstraction : the example and its transition system.
    plan : planning.Plan or (prefix, cycle)
    steps : int
        Number of steps: states ``x_0 .. x_steps`` are produced.
    disturbance : str or callable
        A kind of :func:`make_disturbance`, or any ``(k, x, u) -> w``.
    seed : int
    horizon : int, optional
        ``H`` (the scenario's when omitted).
    periodic : bool
        Send every step (``l* = 1``, the baseline).
    x0 : array_like, optional
        Initial state (the scenario's when omitted).
    controller : SelfTriggeredController, optional
        Reuse a controller already built for this plan and horizon.
    strategy : str, optional
        ``"interpolation"`` (the paper's packets) or ``"optimized"``; by default
        the given controller's, else ``"interpolation"``. Ignored by the
        periodic baseline, which sends every step either way.
    """
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 0:
        raise ControlError(f"steps: expected a non-negative integer, got {steps!r}")
    steps = int(steps)
    abstraction.check_scenario(scenario)
    prefix, cycle = _lasso(plan)
    H = scenario.horizon if horizon is None else horizon
    if periodic:
        H = 1
    if strategy is None:
        strategy = controller.strategy if controller is not None else "interpolation"
    ctrl = controller if controller is not None else SelfTriggeredController(
        abstraction, prefix, cycle, H, scenario=scenario, strategy=strategy)
    if ctrl.horizon != H:
        raise ControlError(f"controller: built for horizon {ctrl.horizon}, but the run asks for {H}")
    if ctrl.strategy != strategy and not periodic:
        raise ControlError(f"controller: uses the {ctrl.strategy!r} strategy, but the run asks for {strategy!r}")
    if isinstance(disturbance, str):
        dist: Callable[..., FloatArray] = make_disturbance(disturbance, scenario.W, seed, controller=ctrl)
        kind = disturbance
    else:
        dist, kind = disturbance, getattr(disturbance, "kind", "custom")
    plant = Plant(scenario.model, scenario.x0 if x0 is None else x0, dist)
    n, m = scenario.n, scenario.m
    states = np.empty((steps + 1, n))
    inputs = np.empty((steps, m))
    ws = np.empty((steps, n))
    states[0] = plant.x
    comm: list[int] = []
    lstar: list[int] = []
    statuses: list[str] = []
    times: list[float] = []
    clock = time.perf_counter
    t_loop = clock()
    while True:
        k = plant.k
        t0 = clock()
        pk = ctrl.packet(k, plant.x)
        times.append(clock() - t0)
        comm.append(k)
        lstar.append(pk.next_comm_step - k)
        statuses.append(pk.status)
        if k >= steps:
            break
        for u in pk.inputs:
            if plant.k >= steps:
                break
            i = plant.k
            inputs[i] = u
            states[i + 1] = plant.step(u)
            ws[i] = plant.last_w
        if plant.k >= steps and pk.next_comm_step > steps:
            break
    loop_time = clock() - t_loop
    return SimResult(
        states=states, inputs=inputs, disturbances=ws, comm_steps=np.array(comm, dtype=int),
        l_star=np.array(lstar, dtype=int), statuses=tuple(statuses), packet_times_s=np.array(times),
        loop_time_s=loop_time, steps=steps, horizon=H, seed=int(seed), disturbance=kind, periodic=periodic,
        prefix=prefix, cycle=cycle, strategy=ctrl.strategy,
    )


# ---------------------------------------------------------------- independent run check
@dataclass(frozen=True)
class RunCheck:
    """The guarantees of a run, re-checked from the tubes and the scenario alone.

    Attributes
    ----------
    steps : int
        Number of states checked (``x_0 .. x_{steps-1}``).
    tube_exit_steps : tuple of int
        Steps ``k`` with ``x_k`` outside every start sample of its tube ``X*_k``.
    max_tube_violation : float
        Largest ``max_i (H_i x_k - b_i)`` over the run (``<= 0``: always inside).
    obstacle_hit_steps, outer_exit_steps : tuple of int
        Steps inside an obstacle's interior / outside the outer set.
    trace : tuple of str
        The run's trace (Definitions 1-2: drop pi_0, collapse repeats), as region names.
    letters_expected : int
        Letters of the plan's word the schedule has completed by the last step.
    trace_consistent : bool
        The trace is a prefix of the plan's word and reaches ``letters_expected``.
    trace_problem : str or None
        Why it is not.
    accepted : bool or None
        Spot: does the run's trace, continued by the plan (the rest of its
        prefix or of the current cycle pass, then the cycle forever; the cycle
        alone when the trace has left the plan), satisfy the formula (None: no
        formula given).
    """

    steps: int
    tube_exit_steps: tuple[int, ...]
    max_tube_violation: float
    obstacle_hit_steps: tuple[int, ...]
    outer_exit_steps: tuple[int, ...]
    trace: tuple[str, ...]
    letters_expected: int
    trace_consistent: bool
    trace_problem: str | None
    accepted: bool | None

    @property
    def tube_exits(self) -> int:
        return len(self.tube_exit_steps)

    @property
    def obstacle_hits(self) -> int:
        return len(self.obstacle_hit_steps)

    @property
    def outer_exits(self) -> int:
        return len(self.outer_exit_steps)

    @property
    def trace_violations(self) -> int:
        """1 when the trace breaks the plan or the formula, else 0."""
        return int(not self.trace_consistent or self.accepted is False)

    @property
    def ok(self) -> bool:
        return (self.tube_exits == 0 and self.obstacle_hits == 0 and self.outer_exits == 0
                and self.trace_violations == 0)


def run_trace(states: ArrayLike, regions: Sequence[tuple[str, Polytope]], tol: float = 1e-9) -> tuple[str, ...]:
    """The trace of a state trajectory (Definitions 1-2) as region names.

    States in no region (label pi_0) are dropped and consecutive repeats
    collapsed; a trajectory that stays in one region ends with that region.
    """
    X = np.atleast_2d(np.asarray(states, dtype=float))
    label = np.full(X.shape[0], -1)
    for i, (_, P) in enumerate(regions):
        inside = np.all(X @ P.H.T <= P.b + tol, axis=1)
        label[inside & (label < 0)] = i
    trace: list[str] = []
    for lab in label[label >= 0]:
        name = regions[int(lab)][0]
        if not trace or trace[-1] != name:
            trace.append(name)
    return tuple(trace)


def plan_word(prefix: Sequence[str], cycle: Sequence[str], length: int) -> tuple[str, ...]:
    """The first ``length`` letters of the collapsed word ``prefix (cycle)^omega``.

    Consecutive repeats are collapsed (a final stay ``(R,)`` contributes ``R``
    once), so this is the trace the plan promises.
    """
    out: list[str] = []
    for r in prefix:
        if not out or out[-1] != r:
            out.append(r)
    if len(set(cycle)) == 1:
        if not out or out[-1] != cycle[0]:
            out.append(cycle[0])
        return tuple(out[:length])
    i = 0
    while len(out) < length:
        r = cycle[i % len(cycle)]
        if not out or out[-1] != r:
            out.append(r)
        i += 1
    return tuple(out[:length])


def _tube_sequence(scenario: Scenario, abstraction: Abstraction, prefix: Sequence[str], cycle: Sequence[str],
                   n_steps: int) -> list[list[tuple[FloatArray, FloatArray]]]:
    """``X*_0 .. X*_{n_steps-1}`` by eq. optimal_polytopes, written out plainly from the stored tubes.

    ``X*_0`` is the first pair's ``X_0``; each pair then contributes its
    ``X_1 .. X_L`` (so ``X_L`` is the tube at the junction); a stay ``(R, R)``
    contributes ``R`` once. Each entry lists one ``(H, b)`` per start sample.
    """
    Hz = gauge_matrix(scenario.Z)
    word = list(prefix) + list(cycle)
    pairs = [(word[i], word[i + 1]) for i in range(len(prefix))]
    cyc = [(cycle[i], cycle[(i + 1) % len(cycle)]) for i in range(len(cycle))]
    regions = {r.name: r.polytope for r in scenario.regions}

    def tubes(pair: tuple[str, str]) -> list[list[tuple[FloatArray, FloatArray]]]:
        a, b = pair
        if a == b:
            R = regions[a]
            return [[(R.H, R.b)], [(R.H, R.b)]]
        t = abstraction.transitions[pair]
        return [[(Hz, s.eps[l] + Hz @ s.centers[l]) for s in t.samples] for l in range(t.L + 1)]

    seq: list[list[tuple[FloatArray, FloatArray]]] = []
    first = True
    j = 0
    while len(seq) < n_steps:
        pair = pairs[j] if j < len(pairs) else cyc[(j - len(pairs)) % len(cyc)]
        tl = tubes(pair)
        if first:
            seq.append(tl[0])
            first = False
        seq.extend(tl[1:])
        j += 1
    return seq[:n_steps]


def _letters_expected(abstraction: Abstraction, prefix: Sequence[str], cycle: Sequence[str], last_k: int) -> int:
    word = list(prefix) + list(cycle)
    pairs = [(word[i], word[i + 1]) for i in range(len(prefix))]
    cyc = [(cycle[i], cycle[(i + 1) % len(cycle)]) for i in range(len(cycle))]
    count, t, j = 1, 0, 0
    while True:
        a, b = pairs[j] if j < len(pairs) else cyc[(j - len(pairs)) % len(cyc)]
        if a == b:
            if j >= len(pairs) and len(cyc) == 1:
                return count  # the final stay adds no letter
            t += 1
            if t > last_k:
                return count
        else:
            t += abstraction.transitions[(a, b)].L
            if t > last_k:
                return count
            count += 1
        j += 1


def _continuation(prefix: Sequence[str], cycle: Sequence[str], trace: Sequence[str]) -> tuple[str, ...]:
    """What the plan still has to visit before its cycle starts again, after a run's ``trace``.

    When the trace is a prefix of the plan's word, the rest of the prefix (or
    of the current pass through the cycle), so that ``trace + continuation +
    cycle^omega`` is the word the run is on; otherwise nothing (the lasso is
    the trace followed by the cycle).
    """
    head = [r for i, r in enumerate(prefix) if i == 0 or prefix[i - 1] != r]  # the collapsed prefix
    word = plan_word(prefix, cycle, len(trace))
    if tuple(trace) != word[:len(trace)]:
        return ()
    n = len(trace)
    if n <= len(head):
        return tuple(head[n:])
    if len(set(cycle)) == 1:
        return ()
    # letters of the cycle already read in the current pass (the collapsed word repeats the cycle exactly,
    # except that its first letter merges into the prefix's last when they are equal)
    start = len(head) - (1 if head and head[-1] == cycle[0] else 0)
    done = (n - start) % len(cycle)
    return tuple(cycle[done:]) if done else ()


def verify_run(scenario: Scenario, abstraction: Abstraction, plan: Any, formula: str | None,
               states: ArrayLike, *, tol: float = CONTAINMENT_TOL) -> RunCheck:
    """Check a run ``x_0 .. x_{N-1}`` against the plan's tubes, the workspace and the formula.

    Independent of the controller: it re-derives the tube sequence from the
    stored tubes with plain numpy and uses only the scenario's polytopes and
    Spot (through :func:`ncs_ltl.planning.ltl.accepts`).

    Parameters
    ----------
    scenario, abstraction
    plan : planning.Plan or (prefix, cycle)
    formula : str or None
        The LTL formula the plan was made for; ``None`` skips Spot's check.
    states : array_like, shape (N, n)
        The states from ``k = 0`` on (simulated, or the ground truth recorded in a bag).
    tol : float
        Slack of the tube and workspace tests (state units).
    """
    X = np.asarray(states, dtype=float)
    if X.ndim != 2 or X.shape[1] != scenario.n or X.shape[0] == 0:
        raise ControlError(f"states: expected an array of shape (N, {scenario.n}), got {X.shape}")
    if not np.all(np.isfinite(X)):
        raise ControlError("states: contains NaN or infinite values")
    prefix, cycle = _lasso(plan)
    for r in prefix + cycle:
        if r not in abstraction.states:
            raise ControlError(f"plan: region {r!r} is not a state of the abstraction")
    word_pairs = [(a, b) for a, b in zip(prefix + cycle, (prefix + cycle)[1:]) if a != b]
    word_pairs += [(cycle[-1], cycle[0])] if cycle[-1] != cycle[0] else []
    for p in word_pairs:
        if p not in abstraction.transitions or not abstraction.transitions[p].exists:
            raise ControlError(f"plan: needs the transition {p[0]} -> {p[1]}, which the abstraction does not have")
    N = X.shape[0]

    # Tube containment, step by step (any start sample of Remark 2 will do).
    tubes = _tube_sequence(scenario, abstraction, prefix, cycle, N)
    viol = np.array([min(float(np.max(H @ x - b)) for H, b in cands) for x, cands in zip(X, tubes)])
    tube_exits = tuple(int(k) for k in np.flatnonzero(viol > tol))

    hits = np.zeros(N, dtype=bool)
    for o in scenario.obstacles:
        hits |= np.all(X @ o.polytope.H.T < o.polytope.b - tol, axis=1)  # strictly inside
    outer = np.any(X @ scenario.outer.H.T > scenario.outer.b + tol, axis=1)

    regions = [(r.name, r.polytope) for r in scenario.regions]
    trace = run_trace(X, regions)
    expected = _letters_expected(abstraction, prefix, cycle, N - 1)
    word = plan_word(prefix, cycle, max(len(trace), expected))
    problem = None
    for i, r in enumerate(trace):
        if i >= len(word) or word[i] != r:
            problem = (f"letter {i} of the run's trace is {r}, the plan's word has "
                       f"{word[i] if i < len(word) else 'nothing more'}")
            break
    if problem is None and len(trace) < expected:
        problem = (f"the run's trace has {len(trace)} letters, but the plan had reached "
                   f"{expected} ({' '.join(word[:expected])}) by step {N - 1}")

    accepted = None
    if formula is not None:
        from .planning.ltl import accepts

        labels = abstraction.labels
        lasso = [labels[r] for r in trace + _continuation(prefix, cycle, trace)]
        accepted = bool(accepts(formula, lasso, [labels[r] for r in cycle], scenario.propositions))
    return RunCheck(
        steps=N, tube_exit_steps=tube_exits, max_tube_violation=float(viol.max()),
        obstacle_hit_steps=tuple(int(k) for k in np.flatnonzero(hits)),
        outer_exit_steps=tuple(int(k) for k in np.flatnonzero(outer)), trace=trace, letters_expected=expected,
        trace_consistent=problem is None, trace_problem=problem, accepted=accepted,
    )


# ---------------------------------------------------------------- lower bound (notes section 7)
def _min_fit_offset(H: FloatArray, b: FloatArray | None, S: FloatArray) -> float:
    """``min t`` with ``H c + S <= b + t`` (or ``<= t`` when ``b`` is None) for some ``c``: one LP."""
    r, n = H.shape
    c = np.zeros(n + 1)
    c[-1] = 1.0
    A_ub = np.hstack([H, -np.ones((r, 1))])
    rhs = (np.zeros(r) if b is None else b) - S
    res = linprog(c, A_ub=A_ub, b_ub=rhs, bounds=[(None, None)] * (n + 1), method="highs")
    if res.status != 0:
        return np.inf
    return float(res.x[-1])


def max_silent_steps(controller: SelfTriggeredController) -> np.ndarray:
    """Per table step ``kk``: the largest ``j <= H`` with the reach set ``W_j`` fitting (centred anywhere)
    in the trigger tube at ``kk`` (some start sample).

    A tube ``c + eps Z`` admits ``W_j`` iff ``eps >= e_j = min{t : Hz c + S_j <= t}``,
    so one LP per ``j`` serves every tube; a region needs one LP per ``j``.
    """
    sch = controller.schedule
    H = sch.horizon
    z_need: list[float] | None = None
    region_fit: dict[int, int] = {}
    out = np.zeros(sch.table_len, dtype=int)
    for kk in range(sch.table_len):
        best = 1  # W_1 = W fits in every tube of a valid abstraction (Problem 1's constraint)
        for slot in sch.trigger_slots(kk):
            S = slot.b[None, :] - slot.b_reach  # (H + 1, r)
            if slot.eps is not None:
                if z_need is None:
                    z_need = [_min_fit_offset(slot.H, None, S[j]) for j in range(H + 1)]
                fit = max([j for j in range(1, H + 1) if slot.eps >= z_need[j] - 1e-12], default=1)
            else:
                key = id(slot)
                if key not in region_fit:
                    region_fit[key] = max([j for j in range(1, H + 1)
                                           if _min_fit_offset(slot.H, slot.b, S[j]) <= 1e-12], default=1)
                fit = region_fit[key]
            best = max(best, fit)
        out[kk] = best
    return out


def transmission_lower_bound(controller: SelfTriggeredController, steps: int) -> int:
    """Fewest transmissions over ``k in [0, steps]`` any scheme with horizon ``H`` needs on these tubes.

    No scheme can stay silent for ``l`` steps after sending at ``k`` unless the
    reach set ``W_j`` fits in the tube at ``k + j`` for every ``j <= l``, even
    when centred at the best point (IMPLEMENTATION-NOTES section 7). The fewest
    sends under that rule is a dynamic program over ``k`` (backwards).
    """
    sch = controller.schedule
    fit_tab = max_silent_steps(controller)
    fit = np.array([fit_tab[sch.index(k)] for k in range(steps + 1)])
    H = sch.horizon
    INF = 1 << 30
    f = np.full(steps + H + 2, 0, dtype=np.int64)  # f[k] = sends in [k, steps] given a send at k; 0 past the end
    for k in range(steps, -1, -1):
        best = INF
        for l in range(1, H + 1):
            if k + l <= steps and fit[k + l] < l:
                break  # the reach set outgrows the tube at k + l: silent for l (or more) steps is impossible
            best = min(best, f[k + l] if k + l <= steps else 0)
            if k + l > steps:
                break
        f[k] = 1 + best
    return int(f[0])


# ---------------------------------------------------------------- the paper's table
@dataclass(frozen=True)
class TableRow:
    """One line of the transmission table: a formula under one disturbance model over several seeds.

    Attributes
    ----------
    name, formula, plan : str
        ``"phi1"``, the LTL formula, the plan's word.
    disturbance : str
    seeds : tuple of int
    transmissions : tuple of int
        Transmission instants over ``k in [0, steps]``, one per seed.
    first : tuple of int
        The same over ``k in [0, first_steps]``.
    periodic : int
        Transmissions of the periodic baseline (``steps + 1``), run once per row.
    lower_bound : int
        :func:`transmission_lower_bound` over ``[0, steps]``.
    lower_bound_first : int
        The same over ``[0, first_steps]``.
    l_star : tuple of int
        ``(min, median, max)`` of ``l*`` over every packet of every seed.
    outside_packets, tube_exits, obstacle_hits, outer_exits, trace_violations : int
        Summed over the seeds and the periodic run (all must be 0).
    paper, paper_first : int or None
        The paper's counts, when it has them.
    steps, first_steps, horizon : int
    loop_time_s : float
        Median closed-loop wall time of one run.
    strategy : str
        The packet strategy of the self-triggered runs (the periodic run is the same either way).
    """

    name: str
    formula: str
    plan: str
    disturbance: str
    seeds: tuple[int, ...]
    transmissions: tuple[int, ...]
    first: tuple[int, ...]
    periodic: int
    lower_bound: int
    lower_bound_first: int
    l_star: tuple[int, int, int]
    outside_packets: int
    tube_exits: int
    obstacle_hits: int
    outer_exits: int
    trace_violations: int
    paper: int | None
    paper_first: int | None
    steps: int
    first_steps: int
    horizon: int
    loop_time_s: float
    strategy: str = "interpolation"

    @property
    def guarantees_hold(self) -> bool:
        return (self.outside_packets == 0 and self.tube_exits == 0 and self.obstacle_hits == 0
                and self.outer_exits == 0 and self.trace_violations == 0)


def resolve_formula(spec: str) -> tuple[str, str]:
    """``("phi1", formula)`` for a paper formula name, ``(spec, spec)`` for a formula."""
    key = spec.strip()
    if key in PAPER_FORMULAS:
        return key, PAPER_FORMULAS[key]
    for name, f in PAPER_FORMULAS.items():
        if key.replace(" ", "") == f.replace(" ", ""):
            return name, f
    return key, key


def transmission_table(scenario: Scenario, abstraction: Abstraction, specs: Sequence[str],
                       disturbances: Sequence[str] = ("uniform", "adversarial"), seeds: Sequence[int] = (0, 1, 2),
                       steps: int = 800, horizon: int | None = None, first_steps: int = 40,
                       runs: dict[tuple[str, str, int], SimResult] | None = None,
                       strategy: str = "interpolation") -> list[TableRow]:
    """Run every formula under every disturbance model and seed, check each run, and tabulate.

    Each formula is planned once (:func:`ncs_ltl.planning.plan`) and its
    controller built once. Every run, and one periodic run per row, is checked
    by :func:`verify_run`. ``runs``, when given, receives each self-triggered
    run under ``(name, disturbance, seed)``. ``strategy`` chooses the
    self-triggered controller's packets (the paper's ``"interpolation"`` or
    ``"optimized"``); the lower bound and the periodic run do not depend on it.
    """
    from .planning import plan as make_plan

    rows: list[TableRow] = []
    H = scenario.horizon if horizon is None else horizon
    for spec in specs:
        name, formula = resolve_formula(spec)
        pl = make_plan(abstraction, formula)
        ctrl = SelfTriggeredController.from_plan(abstraction, pl, H, scenario=scenario, strategy=strategy)
        lb = transmission_lower_bound(ctrl, steps)
        lb_first = transmission_lower_bound(ctrl, min(first_steps, steps))
        periodic_ctrl = SelfTriggeredController.from_plan(abstraction, pl, 1, scenario=scenario)
        for dist in disturbances:
            tx, first, lstars, times = [], [], [], []
            outside = exits = hits = outer = bad = 0
            for seed in seeds:
                r = simulate(scenario, abstraction, pl, steps, dist, seed, H, controller=ctrl)
                chk = verify_run(scenario, abstraction, pl, formula, r.states)
                if runs is not None:
                    runs[(name, dist, int(seed))] = r
                tx.append(r.transmissions)
                first.append(r.transmissions_until(first_steps))
                lstars.append(r.l_star)
                times.append(r.loop_time_s)
                outside += r.outside_packets
                exits, hits, outer = exits + chk.tube_exits, hits + chk.obstacle_hits, outer + chk.outer_exits
                bad += chk.trace_violations
            base = simulate(scenario, abstraction, pl, steps, dist, seeds[0] if seeds else 0, 1, periodic=True,
                            controller=periodic_ctrl)
            chk = verify_run(scenario, abstraction, pl, formula, base.states)
            outside += base.outside_packets
            exits, hits, outer = exits + chk.tube_exits, hits + chk.obstacle_hits, outer + chk.outer_exits
            bad += chk.trace_violations
            allst = np.concatenate(lstars) if lstars else np.array([1])
            rows.append(TableRow(
                name=name, formula=formula, plan=pl.word(), disturbance=dist, seeds=tuple(int(s) for s in seeds),
                transmissions=tuple(tx), first=tuple(first), periodic=base.transmissions, lower_bound=lb,
                lower_bound_first=lb_first,
                l_star=(int(allst.min()), int(np.median(allst)), int(allst.max())), outside_packets=outside,
                tube_exits=exits, obstacle_hits=hits, outer_exits=outer, trace_violations=bad,
                paper=PAPER_TRANSMISSIONS.get(name) if steps == 800 and H == 10 else None,
                paper_first=PAPER_PHI1_FIRST_40 if name == "phi1" and first_steps == 40 and H == 10 else None,
                steps=steps, first_steps=first_steps, horizon=H,
                loop_time_s=float(np.median(times)) if times else 0.0, strategy=strategy,
            ))
    return rows


def _spread(values: Sequence[int]) -> str:
    if not values:
        return "-"
    v = sorted(values)
    if v[0] == v[-1]:
        return str(v[0])
    return f"{v[0]}/{int(np.median(v))}/{v[-1]}"


def format_table(rows: Sequence[TableRow]) -> str:
    """The table as aligned text (counts over seeds as ``min/median/max``)."""
    if not rows:
        return "(no runs)"
    r0 = rows[0]
    head = ["formula", "plan", "disturbance", "seeds", f"tx[0,{r0.steps}]", "paper", "periodic", "bound",
            f"tx[0,{r0.first_steps}]", "paper", "bound", "l* min/med/max", "outside", "tube exits", "obstacle hits",
            "outer exits", "trace viol.", "loop ms"]
    body = []
    for r in rows:
        body.append([
            r.name, r.plan, r.disturbance, str(len(r.seeds)), _spread(r.transmissions),
            "-" if r.paper is None else str(r.paper), str(r.periodic), str(r.lower_bound), _spread(r.first),
            "-" if r.paper_first is None else str(r.paper_first), str(r.lower_bound_first),
            "/".join(map(str, r.l_star)), str(r.outside_packets), str(r.tube_exits), str(r.obstacle_hits),
            str(r.outer_exits), str(r.trace_violations), f"{r.loop_time_s * 1e3:.1f}",
        ])
    widths = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(head)]
    line = lambda cells: "  ".join(c.ljust(w) if i < 3 else c.rjust(w)  # noqa: E731
                                   for i, (c, w) in enumerate(zip(cells, widths)))
    out = [line(head), line(["-" * w for w in widths])] + [line(b) for b in body]
    return "\n".join(out)
