"""The controller node: answers each valid state with one input packet (Algorithm 1).

A thin shell around :class:`ncs_ltl.control.SelfTriggeredController`: it loads
the saved abstraction (refusing one built for another scenario), takes the plan
from a plan file or plans the ``formula`` parameter, and for every state on
``/ncs/state`` that :func:`~ncs_ltl.ros.messages.check_state` accepts publishes
``controller.packet(k, x)`` on ``/ncs/packet``. Rejected states are logged with
the reason and counted; they are never answered. It announces itself on
``/ncs/run_info`` (with the number of packet subscribers it has matched, which
the plant waits for) and exits when the plant announces the end of the run.

The controller is stateless in what it answers (a packet is a pure function
of ``(k, x_k)``), so a controller restarted mid-run with ``resume: true``
answers the plant's next resend exactly as the crashed one would have; its
packets carry the sequence number of the state they answer, so the plant's
``seq_back`` check passes across the restart. A plant that announces
``late_packet: hold`` (real time) may send a state after the requested step
when a packet came late; only then is such a state accepted. ``drop_states`` is fault
injection: a seeded fraction of the states received is discarded as if lost on
the link (the plant's timeout and resend recover).

Run with ``ros2 run ncs_ltl controller --ros-args --params-file config/controller.yaml``,
``ncs-ltl-controller --ros-args ...`` or ``python -m ncs_ltl.ros.controller_node --ros-args ...``.
"""

from __future__ import annotations

import hashlib
import os
import sys
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from rclpy.node import Node
from rclpy.task import Future

from .. import safeio
from ..abstraction.system import load_abstraction
from ..control import SelfTriggeredController
from ..control.optimized import STRATEGIES
from ..errors import PlanningError
from . import messages as M
from .common import Announcer, NodeParameterError, Param, declare, file_param, finish, run_node, scenario_for

PARAMS = (
    Param("abstraction", "out/abstraction.json", "abstraction file written by 'ncs-ltl abstract'"),
    Param("scenario", "", "scenario file to check the abstraction against ('' = the one stored in it)"),
    Param("formula", "G(F p1 & F p2 & F p3 & F p4)", "LTL formula (Spot syntax) to plan for, or phi1/phi2/phi3"),
    Param("plan", "", "plan file (JSON with prefix and cycle, as 'ncs-ltl plan --json' prints); '' = plan the formula"),
    Param("horizon", 0, "prediction horizon H (0 = the scenario's; 1 = periodic)", minimum=0),
    Param("strategy", "interpolation", "packet inputs: 'interpolation' (the paper's Algorithm 1) or 'optimized' "
                                       "(an LP picks inputs for the longest silence; same trigger test and guarantee)"),
    Param("cost", "transmissions", "what a planned formula minimises: 'transmissions' (its cycle's sends per lap, then "
                                   "the prefix's), 'steps' (the transitions' L), 'hops' (the paper's fewest regions)"),
    Param("exit_on_done", True, "exit when the plant announces the end of the run"),
    Param("resume", False, "accept a first state at any step (a controller restarted mid-run), not only k = 0"),
    Param("drop_states", 0.0, "fault injection: fraction of received states discarded as if lost", minimum=0),
    Param("drop_seed", 0, "seed of the drop_states draws", minimum=0),
)


def load_plan(path: Path, abstraction: Any, formula: str) -> tuple[tuple[str, ...], tuple[str, ...], str]:
    """Prefix, cycle and formula from a plan file; the plan must satisfy its formula (checked with Spot)."""
    from ..planning.ltl import accepts

    d = safeio.load_json(path, limit=safeio.MAX_SMALL_FILE_BYTES, what="plan file",
                         error=lambda msg: NodeParameterError(f"parameter 'plan': {msg}"))
    try:
        prefix, cycle = tuple(str(r) for r in d["prefix"]), tuple(str(r) for r in d["cycle"])
        formula = str(d.get("formula") or formula)
    except (AttributeError, KeyError, TypeError):
        raise NodeParameterError(f"parameter 'plan': {path}: not a plan file (JSON with prefix and cycle)") from None
    if not cycle:
        raise NodeParameterError(f"parameter 'plan': {path}: the cycle is empty")
    unknown = [r for r in prefix + cycle if r not in abstraction.states]
    if unknown:
        raise NodeParameterError(f"parameter 'plan': {path}: region {unknown[0]!r} is not in the abstraction")
    props = tuple(abstraction.labels[s] for s in abstraction.states)
    word = [abstraction.labels[r] for r in prefix + cycle]
    try:
        ok = accepts(formula, word[:len(prefix)], word[len(prefix):], props)
    except PlanningError as exc:
        raise NodeParameterError(f"parameter 'formula': {exc}") from None
    if not ok:
        raise NodeParameterError(f"parameter 'plan': {path}: the plan does not satisfy {formula!r}")
    return prefix, cycle, formula


def resolve_formula(text: str) -> str:
    """The formula text; ``phi1``/``phi2``/``phi3`` name the paper's formulas."""
    from ..simulation import resolve_formula as named_formula

    if not text.strip():
        raise NodeParameterError("parameter 'formula': is empty")
    return named_formula(text)[1]


class ControllerNode(Node):
    """The networked controller (see the module docstring).

    Parameters
    ----------
    **kwargs
        Passed to :class:`rclpy.node.Node` (``context``, ``parameter_overrides``, ``cli_args``).
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("controller", **kwargs)
        self.done = Future()
        self._t_created_ns = time.time_ns()
        p = declare(self, PARAMS)
        self.params = p
        path = file_param(p["abstraction"], "abstraction")
        self.abstraction = load_abstraction(path)
        self.abstraction_path = path.resolve()
        self.abstraction_sha256 = hashlib.sha256(path.read_bytes()).hexdigest()
        self.scenario = scenario_for(p["scenario"], self.abstraction.scenario_raw)
        self.abstraction.check_scenario(self.scenario)
        horizon = p["horizon"] or self.scenario.horizon
        if p["plan"]:
            prefix, cycle, formula = load_plan(file_param(p["plan"], "plan"), self.abstraction,
                                               resolve_formula(p["formula"]))
        else:
            from ..planning import check_cost, plan

            formula = resolve_formula(p["formula"])
            try:
                cost = check_cost(p["cost"])
            except PlanningError as exc:
                raise NodeParameterError(f"parameter 'cost': {exc}") from None
            try:
                pl = plan(self.abstraction, formula, cost)
            except PlanningError as exc:
                raise NodeParameterError(f"parameter 'formula': {exc}") from None
            prefix, cycle = pl.prefix, pl.cycle
        self.formula, self.prefix, self.cycle, self.horizon = formula, tuple(prefix), tuple(cycle), horizon
        if p["strategy"] not in STRATEGIES:
            raise NodeParameterError(f"parameter 'strategy': expected one of {', '.join(STRATEGIES)}, "
                                     f"got {p['strategy']!r}")
        self.strategy = p["strategy"]
        self.controller = SelfTriggeredController(self.abstraction, prefix, cycle, horizon, scenario=self.scenario,
                                                  strategy=self.strategy)
        self.period_ns = M.step_period_ns(self.scenario.model.period)

        self.last_k: int | None = None
        self.last_seq: int | None = None
        self.next_comm_step: int | None = None
        self.last_packet: Any = None
        self.plant_holds_late = False  # the plant announced real time with late packets held: see check_state
        if p["drop_states"] >= 1.0:
            raise NodeParameterError(f"parameter 'drop_states': must be below 1, got {p['drop_states']!r}")
        self._drop_rng = np.random.default_rng(p["drop_seed"])
        self.counters: dict[str, Any] = {"states_received": 0, "states_accepted": 0, "resends_answered": 0,
                                         "packets_sent": 0, "outside_tube": 0, "dropped": 0,
                                         "rejected": M.counters_template()}

        self.packet_pub = self.create_publisher(M.message_class(M.TYPE_PACKET), M.TOPIC_PACKET,
                                                M.qos_profile(M.TOPIC_PACKET))
        self.create_subscription(M.message_class(M.TYPE_STATE), M.TOPIC_STATE, self.on_state,
                                 M.qos_profile(M.TOPIC_STATE))
        self.create_subscription(M.message_class(M.TYPE_RUN_INFO), M.TOPIC_RUN_INFO, self.on_info,
                                 M.qos_profile(M.TOPIC_RUN_INFO))
        self.announcer = Announcer(self, "controller", self.period_ns)
        self._matched = -1
        self._match_timer = self.create_timer(0.05, self._announce_matches)
        self.get_logger().info(
            f"plan {' '.join(self.prefix)} ({' '.join(self.cycle)})^w for {self.formula!r}, H = {horizon}, "
            f"abstraction {self.abstraction_path.name} ({self.abstraction_sha256[:12]})")

    # ------------------------------------------------------------ announcements
    def describe(self) -> dict[str, Any]:
        return {
            "scenario_digest": self.scenario.digest, "abstraction_path": str(self.abstraction_path),
            "abstraction_sha256": self.abstraction_sha256, "formula": self.formula,
            "plan": {"prefix": list(self.prefix), "cycle": list(self.cycle)}, "horizon": self.horizon,
            "strategy": self.strategy, "cost": self.params["cost"], "period_ns": self.period_ns, "packet_subscribers": self._matched,
            "instance": f"{os.getpid()}@{self._t_created_ns}", "resume": self.params["resume"],
        }

    def _announce_matches(self) -> None:
        count = self.packet_pub.get_subscription_count()
        if count != self._matched:
            self._matched = count
            self.announcer.announce("ready", self.describe())
        if self.last_k is not None:
            self._match_timer.cancel()  # the run has started: the plant no longer needs these

    # ------------------------------------------------------------ callbacks
    def on_state(self, msg: Any) -> None:
        """One state in, at most one packet out (the pure controller behind a check)."""
        if self.params["drop_states"] and self._drop_rng.random() < self.params["drop_states"]:
            self.counters["dropped"] += 1  # fault injection: lost on the link, never seen
            return
        self.counters["states_received"] += 1
        verdict = M.check_state(msg, M.StateExpectation(self.last_k, self.last_seq, self.next_comm_step,
                                                        self.controller.n, self.params["resume"],
                                                        self.plant_holds_late), self.period_ns)
        if isinstance(verdict, M.Rejection):
            self.counters["rejected"][verdict.reason] += 1
            self.get_logger().warning(f"state rejected: {verdict}")
            return
        resend = verdict.k == self.last_k  # same answer: the controller is a pure function of (k, x_k)
        pkt = self.last_packet if resend else self.controller.packet(verdict.k, verdict.x)
        self.last_k, self.last_seq = verdict.k, verdict.seq
        self.next_comm_step, self.last_packet = pkt.next_comm_step, pkt
        self.counters["states_accepted"] += 1
        self.counters["resends_answered"] += int(resend)
        self.counters["outside_tube"] += int(pkt.status != "ok" and not resend)
        if pkt.status != "ok" and not resend:
            self.get_logger().warning(f"step {verdict.k}: {pkt.reason}")
        # The packet's sequence number is its state's: increasing, and continued by a restarted controller.
        self.packet_pub.publish(M.packet_to_msg(verdict.k, verdict.seq, pkt.inputs, self.period_ns))
        self.counters["packets_sent"] += 1

    def on_info(self, msg: Any) -> None:
        try:
            node, event, values = M.info_from_msg(msg)
        except M.MessageError:
            return
        if node == "plant" and event == "start":
            self.plant_holds_late = values.get("late_packet") == "hold"
        if node == "plant" and event in ("done", "failed") and not self.done.done():
            self.announcer.announce("done", {**self.describe(), "counters": self.counters},
                                    k=int(values.get("steps", 0)) if isinstance(values.get("steps"), int) else 0)
            self.get_logger().info(f"run over: {self.counters['packets_sent']} packets sent, "
                                   f"{sum(self.counters['rejected'].values())} states rejected")
            if self.params["exit_on_done"]:
                finish(self, self.done, 0, [self.announcer.publisher])


def main(args: Sequence[str] | None = None) -> int:
    """``ros2 run ncs_ltl controller`` / ``ncs-ltl-controller``."""
    return run_node("controller", lambda a: ControllerNode(), args)


if __name__ == "__main__":
    sys.exit(main())
