# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""A campaign: seeds x formulas x disturbance models (x packet strategies), every run checked independently.

:func:`plan_campaign` fixes everything before any run: the plans (one per
formula, by :func:`ncs_ltl.planning.plan`), the run length of each formula
(:func:`run_length`: enough for whole laps, or for a stretch of the final
stay), and the list of runs (:class:`RunSpec`, cycling through the cells
formula x disturbance x strategy, seed after seed). :func:`run_campaign` runs
them in chunks on the engine of :mod:`ncs_ltl.parallel_runs` (a process pool on
every core, or Dask), :func:`run_serial` in a plain loop; both call
:func:`run_one`, which keeps of a run only its figures (:class:`RunFigures`:
counts, not arrays). :func:`summarize_campaign` pools them per cell and
:func:`format_campaign_table` prints the table.

Every run is checked by :func:`~ncs_ltl.simulation.checks.verify_run` (tubes,
obstacles, the outer set, the trace against the plan and Spot's verdict), and
its disturbances are re-derived from the states, ``w_k = x_{k+1} - A x_k - B
u_k``, and tested against W's H-representation.

A run depends on its :class:`RunSpec` and the payload alone (the disturbance
draws on ``(seed, k)``, the start state on the seed, the controller is a pure
function of ``(k, x_k)``), so the figures are the same whatever the engine, the
number of workers or the chunking.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from ..abstraction.system import Abstraction
from ..config import Scenario
from ..control.self_triggered import SelfTriggeredController
from ..errors import ScenarioError
from .checks import verify_run
from .disturbance import DISTURBANCES, MIRRORS_PACKETS, uniform_in
from .loop import simulate
from .metrics import LapFigures, StayFigures, fewest_sends, fit_by_step, stay_limit_of, task_figures
from .tables import PAPER_WINDOW, aligned, resolve_formula

#: Default whole laps per run (besides the first, unfinished one), and steps of a final stay.
DEFAULT_LAPS = 2
DEFAULT_STAY_STEPS = 400

#: The disturbance models a campaign runs by default: every model but ``zero`` (which needs one run, not many).
DEFAULT_DISTURBANCES = tuple(d for d in DISTURBANCES if d != "zero")

STRATEGIES = ("interpolation", "optimized")
STARTS = ("random", "x0")

#: Tolerance of the test ``w_k in W`` on re-derived disturbances (round-off of ``A x + B u``).
W_TOL = 1e-9

#: The guarantee counters of a run (and of a cell, summed): all 0 when every guarantee holds.
COUNTERS = ("tube_exits", "obstacle_hits", "outer_exits", "trace_violations", "outside_packets", "w_outside")

_START_STREAM = 0x5354415254  # "START": the stream of the random start state, apart from the disturbance draws


# ---------------------------------------------------------------- the plan of a campaign
@dataclass(frozen=True)
class CampaignPlan:
    """One formula of a campaign: its plan and its run length.

    Attributes
    ----------
    name, formula : str
        ``"phi1"`` and its LTL formula (or the formula twice).
    prefix, cycle : tuple of str
        The plan's lasso.
    word, cost : str
        The plan as text, and what it minimised.
    steps : int
        Run length: states ``x_0 .. x_steps``.
    laps : int or None
        Whole laps every run completes (None for a final stay).
    stay_steps : int or None
        Steps every run spends in its final stay at least (None for laps).
    bound_per_lap : float or None
        Fewest sends any horizon-H scheme needs over one lap on these tubes (laps).
    stay_limit : int or None
        :func:`~ncs_ltl.simulation.metrics.stay_limit` of the final stay (stays).
    """

    name: str
    formula: str
    prefix: tuple[str, ...]
    cycle: tuple[str, ...]
    word: str
    cost: str
    steps: int
    laps: int | None
    stay_steps: int | None
    bound_per_lap: float | None = None
    stay_limit: int | None = None

    @property
    def is_stay(self) -> bool:
        return len(set(self.cycle)) == 1


@dataclass(frozen=True)
class RunSpec:
    """One run: ``index`` in the campaign, formula ``name``, disturbance model, packet strategy, seed."""

    index: int
    name: str
    disturbance: str
    strategy: str
    seed: int


@dataclass(frozen=True)
class Campaign:
    """Everything a campaign runs: the scenario, the abstraction, the plans and the runs."""

    scenario: Scenario
    abstraction: Abstraction
    plans: dict[str, CampaignPlan]
    runs: tuple[RunSpec, ...]
    disturbances: tuple[str, ...]
    strategies: tuple[str, ...]
    horizon: int
    start: str = "random"

    @property
    def cells(self) -> list[tuple[str, str, str]]:
        return [(n, d, s) for n in self.plans for d in self.disturbances for s in self.strategies]


def run_length(controller: SelfTriggeredController, laps: int = DEFAULT_LAPS,
               stay_steps: int = DEFAULT_STAY_STEPS) -> int:
    """Steps of a run that completes ``laps`` whole laps (or ``stay_steps`` steps of a final stay), always.

    The schedule fixes when every transition ends: at the end of the transition
    into a region (a junction) the state lies in the transition's last tube,
    inside the region. So the first lap (IMPLEMENTATION-NOTES section 10) is
    complete by the junction into the cycle's last region, and each further lap
    one period later; a final stay has begun by the junction into its region.
    """
    sch = controller.schedule
    q = len(sch.cycle)
    if len(set(sch.cycle)) == 1:
        return int(sch.offsets[sch.n_prefix_pairs]) + int(stay_steps)
    return int(sch.offsets[sch.n_prefix_pairs + q - 1]) + int(laps) * int(sch.period)


def plan_campaign(scenario: Scenario, abstraction: Abstraction, specs: Sequence[str], runs: int, *,
                  disturbances: Sequence[str] = DEFAULT_DISTURBANCES, strategies: Sequence[str] = ("interpolation",),
                  seed: int = 0, steps: int | None = None, laps: int = DEFAULT_LAPS,
                  stay_steps: int = DEFAULT_STAY_STEPS, horizon: int | None = None, cost: Any = None,
                  start: str = "random") -> Campaign:
    """Check the request, plan each formula once and list the runs.

    ``runs`` runs cycle through the cells (formula x disturbance x strategy) seed
    after seed, from ``seed`` on: run ``r`` has seed ``seed + r // cells`` and
    cell ``r % cells``, so the cells' run counts differ by one at most. A run
    lasts ``steps`` when given, else :func:`run_length` of its formula.
    ``start``: ``"random"`` draws ``x_0`` uniformly in the initial region from the
    seed (D.1 covers any start in it), ``"x0"`` uses the scenario's.
    """
    from ..planning import plan as make_plan

    if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or runs < 1:
        raise ScenarioError(f"--runs: must be a positive integer, got {runs!r}")
    if seed < 0:
        raise ScenarioError(f"--seed: must be non-negative, got {seed}")
    if steps is not None and steps < 1:
        raise ScenarioError(f"--steps: must be at least 1, got {steps}")
    if laps < 1:
        raise ScenarioError(f"--laps: must be at least 1, got {laps}")
    if stay_steps < 1:
        raise ScenarioError(f"--stay-steps: must be at least 1, got {stay_steps}")
    if start not in STARTS:
        raise ScenarioError(f"--start: expected one of {', '.join(STARTS)}, got {start!r}")
    for d in disturbances:
        if d not in DISTURBANCES:
            raise ScenarioError(f"--disturbance: unknown model {d!r} (expected one of {', '.join(DISTURBANCES)})")
    for s in strategies:
        if s not in STRATEGIES:
            raise ScenarioError(f"--strategy: unknown strategy {s!r} (expected one of {', '.join(STRATEGIES)})")
    if not specs or not disturbances or not strategies:
        raise ScenarioError("campaign: needs at least one formula, one disturbance model and one strategy")
    if len(set(disturbances)) != len(disturbances) or len(set(strategies)) != len(strategies):
        raise ScenarioError("--disturbance, --strategy: a model or a strategy is given twice")
    H = scenario.horizon if horizon is None else int(horizon)
    plans: dict[str, CampaignPlan] = {}
    for spec in specs:
        name, formula = resolve_formula(spec)
        if name in plans:
            raise ScenarioError(f"--spec: {name!r} is given twice")
        pl = make_plan(abstraction, formula, cost)
        ctrl = SelfTriggeredController.from_plan(abstraction, pl, H, scenario=scenario)
        n_steps = int(steps) if steps is not None else run_length(ctrl, laps, stay_steps)
        stay = len(set(pl.cycle)) == 1
        bound = None
        if not stay:  # fewest sends over one lap of the schedule, from the state known at the first lap's end
            sch = ctrl.schedule
            e0 = int(sch.offsets[sch.n_prefix_pairs + len(sch.cycle) - 1])
            fit = fit_by_step(ctrl, e0 + sch.period)
            bound = float(fewest_sends(fit[e0:], H) - 1)
        plans[name] = CampaignPlan(
            name=name, formula=formula, prefix=tuple(pl.prefix), cycle=tuple(pl.cycle), word=pl.word(),
            cost=pl.cost, steps=n_steps, laps=None if stay else _whole_laps(ctrl, n_steps),
            stay_steps=(n_steps - int(ctrl.schedule.offsets[ctrl.schedule.n_prefix_pairs])) if stay else None,
            bound_per_lap=bound, stay_limit=stay_limit_of(scenario, pl.cycle) if stay else None)
    cells = [(n, d, s) for n in plans for d in disturbances for s in strategies]
    specs_out = tuple(RunSpec(r, *cells[r % len(cells)], seed + r // len(cells)) for r in range(int(runs)))
    return Campaign(scenario=scenario, abstraction=abstraction, plans=plans, runs=specs_out,
                    disturbances=tuple(disturbances), strategies=tuple(strategies), horizon=H, start=start)


def _whole_laps(ctrl: SelfTriggeredController, steps: int) -> int:
    """Whole laps every run of ``steps`` steps completes (by the schedule's junctions)."""
    sch = ctrl.schedule
    first = int(sch.offsets[sch.n_prefix_pairs + len(sch.cycle) - 1])
    return max(0, (steps - first) // int(sch.period))


def start_state(region: Any, seed: int) -> np.ndarray:
    """The random start of seed ``seed``: uniform in the polytope ``region`` (its own seeded stream)."""
    return uniform_in(region, np.random.default_rng([int(seed), _START_STREAM]), 1)[0]


# ---------------------------------------------------------------- one run
@dataclass(frozen=True)
class RunFigures:
    """What a campaign keeps of one run: its figures and its check, no arrays.

    Attributes
    ----------
    index, name, disturbance, strategy, seed : as in :class:`RunSpec`
    steps : int
    transmissions, window_transmissions : int
        Transmission instants over ``k in [0, steps]`` and over ``[0, min(steps, 800)]``.
    task : LapFigures or StayFigures
        The per-task figures (:func:`~ncs_ltl.simulation.metrics.task_figures`).
    tube_exits, obstacle_hits, outer_exits, trace_violations : int
        From :func:`~ncs_ltl.simulation.checks.verify_run`.
    outside_packets : int
        Packets the controller answered with ``outside_tube``.
    w_outside : int
        Steps whose re-derived disturbance ``x_{k+1} - A x_k - B u_k`` is not in W.
    max_tube_violation : float
    loop_time_s : float
        Wall time of the closed loop.
    cpu_time_s : float
        Processor time of the whole run in its worker (simulation, checks, figures).
    """

    index: int
    name: str
    disturbance: str
    strategy: str
    seed: int
    steps: int
    transmissions: int
    window_transmissions: int
    task: LapFigures | StayFigures
    tube_exits: int
    obstacle_hits: int
    outer_exits: int
    trace_violations: int
    outside_packets: int
    w_outside: int
    max_tube_violation: float
    loop_time_s: float = field(default=0.0, compare=False)
    cpu_time_s: float = field(default=0.0, compare=False)

    @property
    def violations(self) -> int:
        """Every broken guarantee of the run, summed (0 when it holds)."""
        return sum(getattr(self, c) for c in COUNTERS)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["task"] = {"kind": "stay" if isinstance(self.task, StayFigures) else "laps", **asdict(self.task)}
        return d


class RememberingController(SelfTriggeredController):
    """Algorithm 1 that remembers its last few packets, by step and state (bit for bit).

    A packet is a pure function of ``(k, x_k)``, so answering a repeated
    question from memory changes nothing. It saves work where the same packet is
    asked for twice: the ``slack`` and ``lookahead`` models mirror the loop's
    packets, and ``lookahead`` asks for the packets of its candidate states,
    one of which is the state the plant then reaches (computed with the plant's
    own arithmetic).
    """

    MEMORY = 16

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._memory: dict[tuple[int, bytes], Any] = {}

    def packet(self, k: int, x: Any) -> Any:
        xv = np.asarray(x, dtype=float)
        key = (int(k), xv.tobytes()) if isinstance(k, (int, np.integer)) and not isinstance(k, bool) else None
        hit = self._memory.get(key) if key is not None else None
        if hit is not None:
            return hit
        pk = super().packet(k, x)
        if key is not None:
            if len(self._memory) >= self.MEMORY:
                self._memory.pop(next(iter(self._memory)))  # the oldest
            self._memory[key] = pk
        return pk


class CampaignContext:
    """What a worker keeps between runs: the payload, and one controller per formula and strategy."""

    def __init__(self, payload: dict[str, Any]) -> None:
        self.scenario: Scenario = payload["scenario"]
        self.abstraction: Abstraction = payload["abstraction"]
        self.plans: dict[str, CampaignPlan] = payload["plans"]
        self.horizon: int = payload["horizon"]
        self.start: str = payload["start"]
        sc = self.scenario
        self.regions = [(r.name, r.polytope) for r in sc.regions]
        self.init_region = sc.region(self.abstraction.init).polytope
        self._controllers: dict[tuple[str, str, bool], SelfTriggeredController] = {}

    def controller(self, name: str, strategy: str, disturbance: str) -> SelfTriggeredController:
        """The controller of a formula and strategy, built once.

        For the models that mirror the packets, it is one that remembers its packets.
        """
        mirrors = disturbance in MIRRORS_PACKETS
        key = (name, strategy, mirrors)
        ctrl = self._controllers.get(key)
        if ctrl is None:
            p = self.plans[name]
            cls = RememberingController if mirrors else SelfTriggeredController
            ctrl = self._controllers[key] = cls(self.abstraction, p.prefix, p.cycle, self.horizon,
                                                scenario=self.scenario, strategy=strategy)
        return ctrl


def payload_of(campaign: Campaign) -> dict[str, Any]:
    """The data every worker needs, sent once: the scenario, the abstraction, the plans."""
    return {"scenario": campaign.scenario, "abstraction": campaign.abstraction, "plans": campaign.plans,
            "horizon": campaign.horizon, "start": campaign.start}


def run_one(ctx: CampaignContext, spec: RunSpec) -> RunFigures:
    """Simulate one run, check it independently and keep its figures."""
    t0 = time.process_time()
    sc, ab = ctx.scenario, ctx.abstraction
    p = ctx.plans[spec.name]
    lasso = (p.prefix, p.cycle)
    ctrl = ctx.controller(spec.name, spec.strategy, spec.disturbance)
    x0 = start_state(ctx.init_region, spec.seed) if ctx.start == "random" else None
    r = simulate(sc, ab, lasso, p.steps, spec.disturbance, spec.seed, ctx.horizon, controller=ctrl, x0=x0)
    chk = verify_run(sc, ab, lasso, p.formula, r.states)
    task = task_figures(ctx.regions, p.prefix, p.cycle, r.states, r.comm_steps)
    w = r.states[1:] - r.states[:-1] @ sc.model.A.T - r.inputs @ sc.model.B.T
    w_out = int(np.count_nonzero((w @ sc.W.H.T - sc.W.b).max(axis=1) > W_TOL)) if w.shape[0] else 0
    return RunFigures(
        index=spec.index, name=spec.name, disturbance=spec.disturbance, strategy=spec.strategy, seed=spec.seed,
        steps=p.steps, transmissions=r.transmissions, window_transmissions=r.transmissions_until(PAPER_WINDOW),
        task=task, tube_exits=chk.tube_exits, obstacle_hits=chk.obstacle_hits, outer_exits=chk.outer_exits,
        trace_violations=chk.trace_violations, outside_packets=r.outside_packets, w_outside=w_out,
        max_tube_violation=chk.max_tube_violation, loop_time_s=r.loop_time_s,
        cpu_time_s=time.process_time() - t0)


def run_chunk(ctx: CampaignContext, chunk: Sequence[RunSpec]) -> list[RunFigures]:
    return [run_one(ctx, spec) for spec in chunk]


# ---------------------------------------------------------------- running
@dataclass(frozen=True)
class CampaignResult:
    """The runs' figures (in run order) and how they were computed."""

    runs: tuple[RunFigures, ...]
    engine: str
    workers: int
    chunks: int
    wall_time_s: float

    @property
    def runs_per_s(self) -> float:
        return len(self.runs) / self.wall_time_s if self.wall_time_s > 0 else math.inf

    @property
    def violations(self) -> int:
        return sum(r.violations for r in self.runs)

    @property
    def cpu_time_s(self) -> float:
        """Processor time of all runs, summed over the workers (what the campaign costs on free cores)."""
        return sum(r.cpu_time_s for r in self.runs)


def chunk_runs(runs: Sequence[RunSpec], workers: int, chunk_size: int | None = None) -> list[tuple[RunSpec, ...]]:
    """Consecutive runs in chunks (consecutive runs cycle through the cells, so chunks cost about the same).

    By default at least eight chunks per worker and at most 16 runs each (a
    few seconds of work): small enough to balance the load at the end, large
    enough that the engine's overhead per task (milliseconds) vanishes.
    """
    if chunk_size is None:
        chunk_size = max(1, min(16, math.ceil(len(runs) / (8 * max(workers, 1)))))
    if chunk_size < 1:
        raise ScenarioError(f"--chunk: must be at least 1, got {chunk_size}")
    return [tuple(runs[i:i + chunk_size]) for i in range(0, len(runs), chunk_size)]


def run_campaign(campaign: Campaign, *, workers: int | None = None, engine: str = "process",
                 scheduler: str | None = None, chunk_size: int | None = None,
                 progress: Callable[[int, int], None] | None = None, client: Any = None) -> CampaignResult:
    """Every run of the campaign on the engine (:func:`ncs_ltl.parallel_runs.run_chunks`), in run order."""
    from ..parallel_runs import check_engine, run_chunks

    n_workers, engine = check_engine(workers, engine, scheduler)
    if client is not None:
        engine = "dask"
    chunks = chunk_runs(campaign.runs, n_workers, chunk_size)
    done = [0]

    def on_chunk(_: int, res: list) -> None:
        done[0] += len(res)
        if progress is not None:
            progress(done[0], len(campaign.runs))

    t0 = time.perf_counter()
    out = run_chunks(run_chunk, CampaignContext, payload_of(campaign), chunks, workers=n_workers, engine=engine,
                     scheduler=scheduler, on_chunk=on_chunk, client=client)
    wall = time.perf_counter() - t0
    figs = tuple(sorted((f for res in out for f in res), key=lambda f: f.index))
    return CampaignResult(runs=figs, engine=engine, workers=n_workers, chunks=len(chunks), wall_time_s=wall)


def run_serial(campaign: Campaign) -> tuple[RunFigures, ...]:
    """The same runs in a plain loop in this process (one context, no engine)."""
    ctx = CampaignContext(payload_of(campaign))
    return tuple(run_one(ctx, spec) for spec in campaign.runs)


# ---------------------------------------------------------------- the summary
def quantiles(values: Sequence[float]) -> tuple[float, float, float, float] | None:
    """``(min, median, max, p99)`` of observed values (each one of them: the inverted-CDF percentile)."""
    if not len(values):
        return None
    v = np.asarray(values, dtype=float)
    med, p99 = np.percentile(v, [50, 99], method="inverted_cdf")
    return float(v.min()), float(med), float(v.max()), float(p99)


@dataclass(frozen=True)
class CampaignRow:
    """One cell of the campaign (formula x disturbance x strategy), pooled over its runs.

    Laps (a cycle of two or more regions): every whole lap of every run pooled;
    stays: one value per run that reached the stay. ``vs_adversarial`` is the
    ratio of this cell's mean transmissions per lap (stays: sends per 100 steps
    in the stay) to the ``adversarial`` cell's of the same formula and strategy.
    The guarantee counters are summed over the runs.
    """

    name: str
    word: str
    disturbance: str
    strategy: str
    kind: str
    runs: int
    steps: int
    laps: int = 0
    steps_per_lap: float | None = None
    tx_per_lap: tuple[float, float, float, float] | None = None
    tx_per_lap_mean: float | None = None
    bound_per_lap: float | None = None
    stay_reached: int = 0
    stay_step: tuple[float, float, float, float] | None = None
    tx_before: tuple[float, float, float, float] | None = None
    stay_rate: tuple[float, float, float, float] | None = None
    stay_rate_mean: float | None = None
    stay_limit: int | None = None
    window_tx: tuple[float, float, float, float] | None = None
    vs_adversarial: float | None = None
    tube_exits: int = 0
    obstacle_hits: int = 0
    outer_exits: int = 0
    trace_violations: int = 0
    outside_packets: int = 0
    w_outside: int = 0

    @property
    def violations(self) -> int:
        return sum(getattr(self, c) for c in COUNTERS)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["violations"] = self.violations
        return d


def summarize_campaign(campaign: Campaign, runs: Sequence[RunFigures]) -> list[CampaignRow]:
    """One :class:`CampaignRow` per cell, in the campaign's cell order (cells without runs left out)."""
    by_cell: dict[tuple[str, str, str], list[RunFigures]] = {}
    for f in runs:
        by_cell.setdefault((f.name, f.disturbance, f.strategy), []).append(f)
    rows = []
    for cell in campaign.cells:
        figs = by_cell.get(cell)
        if not figs:
            continue
        name, dist, strategy = cell
        p = campaign.plans[name]
        common = dict(name=name, word=p.word, disturbance=dist, strategy=strategy, runs=len(figs), steps=p.steps,
                      window_tx=quantiles([f.window_transmissions for f in figs]),
                      **{c: sum(getattr(f, c) for f in figs) for c in COUNTERS})
        if p.is_stay:
            reached = [f.task for f in figs if f.task.stay_step is not None]
            rates = [100.0 * t.stay_transmissions / t.stay_steps for t in reached if t.stay_steps]
            steps_in = sum(t.stay_steps for t in reached)
            rows.append(CampaignRow(
                kind="stay", stay_reached=len(reached), stay_step=quantiles([t.stay_step for t in reached]),
                tx_before=quantiles([t.transmissions_before for t in reached]), stay_rate=quantiles(rates),
                stay_rate_mean=100.0 * sum(t.stay_transmissions for t in reached) / steps_in if steps_in else None,
                stay_limit=p.stay_limit, **common))
        else:
            steps = [s for f in figs for s in f.task.steps_per_lap]
            tx = [t for f in figs for t in f.task.transmissions_per_lap]
            rows.append(CampaignRow(
                kind="laps", laps=len(tx), steps_per_lap=sum(steps) / len(steps) if steps else None,
                tx_per_lap=quantiles(tx), tx_per_lap_mean=sum(tx) / len(tx) if tx else None,
                bound_per_lap=p.bound_per_lap, **common))
    # the cost of each model against "adversarial", per lap (stays: per 100 steps in the stay)
    ref = {(r.name, r.strategy): r for r in rows if r.disturbance == "adversarial"}
    out = []
    for r in rows:
        a = ref.get((r.name, r.strategy))
        mine, theirs = ((r.tx_per_lap_mean, a.tx_per_lap_mean) if r.kind == "laps" else
                        (r.stay_rate_mean, a.stay_rate_mean)) if a is not None else (None, None)
        ratio = mine / theirs if mine is not None and theirs else None
        out.append(CampaignRow(**{**asdict(r), "vs_adversarial": ratio}))
    return out


def _q(t: tuple[float, float, float, float] | None, spec: str = ".0f") -> str:
    return "-" if t is None else "/".join(format(v, spec) for v in t)


def _num(x: float | None, spec: str = ".1f") -> str:
    return "-" if x is None else format(x, spec)


def _ratio(x: float | None) -> str:
    return "-" if x is None else f"{100.0 * (x - 1.0):+.1f}%"


def _counters(r: CampaignRow) -> list[str]:
    return [str(getattr(r, c)) for c in COUNTERS]


_COUNTER_HEAD = ["tube exits", "obst. hits", "outer exits", "trace viol.", "outside pk.", "w not in W"]


def format_campaign_table(rows: Sequence[CampaignRow]) -> str:
    """The summary: one table for plans with laps, one for plans ending in a stay.

    Figures as min/median/max/p99 (observed values); laps pooled over every
    whole lap of every run, stays one value per run. ``vs adv.``: the mean
    transmissions per lap (stays: sends per 100 steps in the stay) against the
    ``adversarial`` model's, same formula and strategy.
    """
    out = []
    lap_rows = [r for r in rows if r.kind == "laps"]
    stay_rows = [r for r in rows if r.kind == "stay"]
    if lap_rows:
        head = (["formula", "plan", "disturbance", "strategy", "runs", "steps", "laps", "steps/lap",
                 "tx/lap min/med/max/p99", "tx/lap", "vs adv.", "bound/lap", f"tx[0,{PAPER_WINDOW}] min/med/max/p99"]
                + _COUNTER_HEAD)
        body = [[r.name, r.word, r.disturbance, r.strategy, str(r.runs), str(r.steps), str(r.laps),
                 _num(r.steps_per_lap, ".0f"), _q(r.tx_per_lap), _num(r.tx_per_lap_mean), _ratio(r.vs_adversarial),
                 _num(r.bound_per_lap, ".0f"), _q(r.window_tx)] + _counters(r) for r in lap_rows]
        out.append(aligned(head, body, left=4))
    if stay_rows:
        head = (["formula", "plan", "disturbance", "strategy", "runs", "steps", "reached",
                 "stay from k min/med/max/p99", "tx before min/med/max/p99", "tx/100 in stay min/med/max/p99",
                 "tx/100", "vs adv.", "limit/100", f"tx[0,{PAPER_WINDOW}] min/med/max/p99"] + _COUNTER_HEAD)
        body = [[r.name, r.word, r.disturbance, r.strategy, str(r.runs), str(r.steps), str(r.stay_reached),
                 _q(r.stay_step), _q(r.tx_before), _q(r.stay_rate, ".1f"), _num(r.stay_rate_mean),
                 _ratio(r.vs_adversarial), _num(100.0 / r.stay_limit if r.stay_limit else None),
                 _q(r.window_tx)] + _counters(r) for r in stay_rows]
        out.append(aligned(head, body, left=4))
    return "\n\n".join(out) if out else "(no runs)"


def histogram_panels(campaign: Campaign, runs: Sequence[RunFigures]) -> list[tuple[str, str, dict[str, list[float]]]]:
    """The histogram's panels: per formula and strategy, one series per disturbance model.

    A series holds the transmissions per lap of every whole lap (a final stay: sends per 100 steps in the
    stay, one per run).
    """
    panels = []
    for name, p in campaign.plans.items():
        for strategy in campaign.strategies:
            series: dict[str, list[float]] = {}
            for dist in campaign.disturbances:
                figs = [f for f in runs if (f.name, f.disturbance, f.strategy) == (name, dist, strategy)]
                if p.is_stay:
                    series[dist] = [100.0 * f.task.stay_transmissions / f.task.stay_steps for f in figs
                                    if f.task.stay_step is not None and f.task.stay_steps]
                else:
                    series[dist] = [float(t) for f in figs for t in f.task.transmissions_per_lap]
            label = "sends per 100 steps in the stay" if p.is_stay else "transmissions per lap"
            panels.append((f"{name}: {p.word}, {strategy} packets", label, series))
    return panels
