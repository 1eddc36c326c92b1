# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The closed loop: Algorithm 1 (or the periodic baseline) against the simulated plant.

:func:`simulate` runs Algorithm 1 for a number of steps; with ``periodic=True``
the periodic baseline (``l* = 1`` always); with ``strategy="optimized"`` the
LP-chosen packets of :mod:`ncs_ltl.control.optimized`; with ``switches`` the
task switches of :mod:`ncs_ltl.control.switching`.

The step of a switch request ``(s, formula)``: the request is visible to the
controller from the first communication step ``c >= s``, and is decided there
(:meth:`~ncs_ltl.control.switching.SwitchingController.request` at ``c``,
before the packet of ``c``). A networked controller decides a request at its
next communication step and records it, so an offline run given the recorded
steps reproduces the networked one exactly.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..abstraction.system import Abstraction
from ..config import Scenario
from ..control.self_triggered import STATUS_OK, SelfTriggeredController
from ..control.switching import Segment, SwitchingController, SwitchRecord
from ..errors import ControlError
from ..limits import require_memory, simulation_bytes
from .disturbance import make_disturbance
from .plant import Plant

FloatArray = NDArray[np.float64]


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
    switches : tuple of SwitchRecord
        Every switch request of the run as decided (empty without requests).
    segments : tuple of Segment
        The plans followed, from the step each took over (empty without requests).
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
    switches: tuple[SwitchRecord, ...] = ()
    segments: tuple[Segment, ...] = ()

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


def lasso_of(plan: Any) -> tuple[tuple[str, ...], tuple[str, ...]]:
    if isinstance(plan, tuple) and len(plan) == 2 and not isinstance(plan[0], str):
        return tuple(plan[0]), tuple(plan[1])
    try:
        return tuple(plan.prefix), tuple(plan.cycle)
    except (AttributeError, TypeError):
        raise ControlError("plan: expected a planning.Plan or a (prefix, cycle) pair of region-name tuples") from None


def simulate(scenario: Scenario, abstraction: Abstraction, plan: Any, steps: int = 800,
             disturbance: str | Callable[..., FloatArray] = "uniform", seed: int = 0, horizon: int | None = None,
             *, periodic: bool = False, x0: ArrayLike | None = None,
             controller: SelfTriggeredController | SwitchingController | None = None, strategy: str | None = None,
             switches: Sequence[tuple] = (), cost: Any = None) -> SimResult:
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
    switches : sequence of (int, str) or (int, str, (prefix, cycle))
        Task switch requests ``(step, formula)``: each is decided at the first
        communication step at or after ``step`` (module docstring); with a plan,
        that plan is checked and followed instead of planning the formula
        (``SwitchRecord.as_request`` gives a record back in this form). A
        :class:`~ncs_ltl.control.switching.SwitchingController` is built (or
        ``controller`` must be a fresh one).
    cost : str, optional
        What the plans of the switches minimise (default ``"transmissions"``).
    """
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 0:
        raise ControlError(f"steps: expected a non-negative integer, got {steps!r}")
    steps = int(steps)
    require_memory(f"steps: {steps} steps", simulation_bytes(steps, scenario.n, scenario.m))
    abstraction.check_scenario(scenario)
    prefix, cycle = lasso_of(plan)
    H = scenario.horizon if horizon is None else horizon
    if periodic:
        H = 1
    if strategy is None:
        strategy = controller.strategy if controller is not None else "interpolation"
    requests = _check_requests(switches)
    if requests and controller is not None and not isinstance(controller, SwitchingController):
        raise ControlError("controller: switch requests need a SwitchingController (or none: one is built)")
    if isinstance(controller, SwitchingController) and (controller.history or controller.next_step):
        raise ControlError("controller: this SwitchingController has already run; give a fresh one")
    if controller is not None:
        ctrl = controller
    elif requests:
        ctrl = SwitchingController(abstraction, prefix, cycle, H, formula=getattr(plan, "formula", None),
                                   scenario=scenario, strategy=strategy, cost=cost)
    else:
        ctrl = SelfTriggeredController(abstraction, prefix, cycle, H, scenario=scenario, strategy=strategy)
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
    pending = 0
    while True:
        k = plant.k
        while pending < len(requests) and requests[pending][0] <= k:
            _, formula, given = requests[pending]
            ctrl.request(formula, k, plan=given)  # decided at this communication step
            pending += 1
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
        switches=ctrl.history if isinstance(ctrl, SwitchingController) else (),
        segments=ctrl.segments if isinstance(ctrl, SwitchingController) else (),
    )


def _check_requests(switches: Sequence[tuple]) -> list[tuple[int, Any, Any]]:
    """``(step, formula, plan or None)``, checked and in order of step (requests at one step keep their order)."""
    out = []
    for item in switches:
        if not isinstance(item, (tuple, list)) or len(item) not in (2, 3):
            raise ControlError(f"switch: expected (step, formula) or (step, formula, (prefix, cycle)), got {item!r}")
        step = item[0]
        if isinstance(step, bool) or not isinstance(step, (int, np.integer)) or step < 0:
            raise ControlError(f"switch: the step must be a non-negative integer, got {step!r}")
        out.append((int(step), item[1], item[2] if len(item) == 3 else None))
    return sorted(out, key=lambda r: r[0])
