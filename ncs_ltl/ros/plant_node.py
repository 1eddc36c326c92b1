"""The plant node: the disturbed LTI system on the far side of the network (Algorithm 1, plant side).

It simulates ``x_{k+1} = A x_k + B u_k + w_k`` with
:class:`ncs_ltl.simulation.Plant` and the disturbance of
:func:`ncs_ltl.simulation.make_disturbance` (draws depend only on the seed and
``k``, so a networked run and the offline ``simulate`` with the same seed make
the same transmissions). The protocol, in :class:`PlantProtocol`:

- wait until the controller (and, unless ``wait_for_recorder`` is false, the
  recorder) are matched on every topic; then send ``x_0``;
- on a packet that :func:`~ncs_ltl.ros.messages.check_packet` accepts, apply
  its inputs one per step and send the state again exactly at the step the
  packet asked for (``k + l*``), and at no other step;
- a rejected packet (logged, counted, never applied) or no packet within
  ``packet_timeout`` seconds: resend the state (same ``k``, next sequence
  number). A stale or duplicated packet is an echo of an earlier request and
  is only counted;
- publish the true state and applied input every step on ``/ncs/ground_truth``
  (not a transmission), so that the bag alone can be checked;
- ``time_scale`` 0: lockstep, as fast as the exchange allows, and no step runs
  without its input; ``s > 0``: one step every ``s * step_period`` seconds of
  wall time (1.0 = real time);
- a late packet (``late_packet``). In lockstep the plant waits: the simulated
  plant can, and waiting keeps the guarantee (the trajectory does not depend on
  how long the exchange took). A physical plant in real time cannot wait, so
  with ``time_scale > 0`` (``late_packet: auto`` or ``hold``) a step whose
  packet has not arrived when the step is due runs with the last applied
  input held (the zero-order hold an actuator keeps when no new command comes;
  it lies in ``U``), and the plant then sends its new state at once (an early
  transmission, which the controller answers) and drops the late packet as
  stale. Such a step is outside Algorithm 1, so the tube guarantee is no longer
  certified: the plant says so in its log at the first such step, counts them
  (``late_steps``) and announces ``certified: false`` with ``done``; the report
  flags the run. ``late_packet: wait`` makes a paced run wait like lockstep
  (a paced *simulation*, not a physical plant);
- ``max_resends``: after that many consecutive transmissions without an
  accepted packet (resends after timeouts or rejections, sends after late
  steps) the plant gives up: one line ``plant: error: ...``, a ``failed``
  announcement with its counters (so the recorder closes the bag), exit status 3;
- ``drop_packets`` is fault injection: a seeded fraction of the packets received
  is discarded as if lost on the link;
- after step ``steps``: announce ``done`` on ``/ncs/run_info`` with its
  counters (states sent, resends, timeouts, rejections per reason, and the
  round trip from each state's publication to its packet's acceptance) and exit.

Run with ``ros2 run ncs_ltl plant --ros-args --params-file config/plant.yaml``,
``ncs-ltl-plant --ros-args ...`` or ``python -m ncs_ltl.ros.plant_node --ros-args ...``.
"""

from __future__ import annotations

import sys
import time
from collections import deque
from typing import Any, Sequence

import numpy as np
from rclpy.node import Node
from rclpy.task import Future

from ..abstraction.system import load_abstraction
from ..errors import NcsLtlError
from ..geometry import Polytope
from ..simulation import DISTURBANCES, Plant, make_disturbance
from . import messages as M
from .common import Announcer, NodeParameterError, Param, declare, file_param, finish, run_node, scenario_for

PARAMS = (
    Param("abstraction", "out/abstraction.json",
          "abstraction file: its scenario is simulated when 'scenario' is empty (and the adversary needs it)"),
    Param("scenario", "", "scenario file ('' = the one stored in the abstraction)"),
    Param("steps", 800, "number of steps: states x_0 .. x_steps", minimum=0),
    Param("disturbance", "uniform", f"disturbance model: {', '.join(DISTURBANCES)}"),
    Param("seed", 0, "seed of the disturbance draws", minimum=0),
    Param("step_period", 0.0, "seconds per step at time_scale 1 (0 = the scenario's sampling period)", minimum=0),
    Param("time_scale", 0.0, "wall seconds per step = time_scale * step_period (0 = lockstep, as fast as possible)",
          minimum=0),
    Param("packet_timeout", 2.0, "seconds without a valid packet before the state is sent again", minimum=1e-3),
    Param("wait_for_recorder", True, "wait until a recorder has matched every topic before k = 0"),
    Param("match_timeout", 60.0, "seconds to wait for the controller (and recorder) before giving up", minimum=0.1),
    Param("max_resends", 50, "consecutive transmissions without an accepted packet before the plant gives up",
          minimum=1),
    Param("late_packet", "auto", "a packet late at its step: wait, hold (the last input; real time) or auto "
          "(wait in lockstep, hold when time_scale > 0)"),
    Param("drop_packets", 0.0, "fault injection: fraction of received packets discarded as if lost", minimum=0),
    Param("drop_seed", 0, "seed of the drop_packets draws", minimum=0),
)

#: Exit status of a plant that gave up after max_resends.
EXIT_GAVE_UP = 3


class PlantProtocol:
    """The plant side of the exchange, without ROS: what to send, what to apply, when.

    Parameters
    ----------
    plant : Plant
        The simulated plant (its ``k`` and ``x`` are the run's).
    steps : int
        Last step ``N``: the run produces ``x_0 .. x_N``.
    U : Polytope
        Input set (packets with an input outside it are rejected).
    horizon : int
        Most inputs a packet may carry.
    period_ns : int
        Grid of the header stamps.
    """

    def __init__(self, plant: Plant, steps: int, U: Polytope, horizon: int, period_ns: int) -> None:
        self.plant = plant
        self.steps = steps
        self.U = U
        self.m = int(plant.B.shape[1])
        self.horizon = horizon
        self.period_ns = period_ns
        self.pending: deque[np.ndarray] = deque()
        self.next_comm_step = 0
        self.waiting_k: int | None = None
        self.last_k: int | None = None
        self.last_seq: int | None = None
        self.state_seq = 0
        self.gt_seq = 0
        self.sent_steps: list[int] = []
        self.unanswered = 0  # state messages sent since the last accepted packet
        self.last_input: np.ndarray | None = None
        self.first_late_k: int | None = None
        self.counters: dict[str, Any] = {
            "states_sent": 0, "resends": 0, "timeouts": 0, "ground_truth_sent": 0,
            "packets_received": 0, "packets_accepted": 0, "dropped": 0, "late_steps": 0,
            "max_unanswered": 0, "rejected": M.counters_template(),
        }

    # ------------------------------------------------------------ queries
    @property
    def k(self) -> int:
        return self.plant.k

    def state_due(self) -> bool:
        """The plant is at the step the last packet asked for (or at k = 0) and has not sent yet."""
        return self.waiting_k is None and self.plant.k == self.next_comm_step and self.last_k != self.plant.k

    def can_step(self) -> bool:
        return self.waiting_k is None and bool(self.pending) and self.plant.k < self.steps

    @property
    def finished(self) -> bool:
        return self.plant.k >= self.steps and self.waiting_k is None and not self.state_due()

    # ------------------------------------------------------------ actions
    def state_message(self, resend: bool = False) -> Any:
        """The state message to publish now (a transmission); the plant then waits for its packet."""
        k = self.plant.k
        self.waiting_k = k
        msg = M.state_to_msg(k, self.state_seq, self.plant.x, self.period_ns)
        self.state_seq += 1
        self.counters["states_sent"] += 1
        self.counters["resends"] += int(resend)
        self.unanswered += 1
        self.counters["max_unanswered"] = max(self.counters["max_unanswered"], self.unanswered)
        self.sent_steps.append(k)
        return msg

    def on_packet(self, msg: Any) -> M.PacketMsg | M.Rejection:
        """Validate a packet; an accepted one replaces the pending inputs (nothing rejected is applied)."""
        self.counters["packets_received"] += 1
        verdict = M.check_packet(msg, M.PacketExpectation(self.waiting_k, self.last_k, self.last_seq, self.m,
                                                          self.U, self.horizon), self.period_ns)
        if isinstance(verdict, M.Rejection):
            self.counters["rejected"][verdict.reason] += 1
            return verdict
        self.counters["packets_accepted"] += 1
        self.pending = deque(verdict.inputs)
        self.next_comm_step = verdict.next_comm_step
        self.waiting_k = None
        self.unanswered = 0
        self.last_k, self.last_seq = verdict.k, verdict.seq
        return verdict

    def wants_resend(self, rejection: M.Rejection) -> bool:
        """Resend after a rejection while waiting; stale and duplicated packets echo earlier requests."""
        return self.waiting_k is not None and rejection.reason not in ("stale", "duplicate")

    def step(self) -> Any:
        """Apply the next pending input; returns the ground-truth message of the step taken."""
        return self._apply(self.pending.popleft())

    def _apply(self, u: np.ndarray) -> Any:
        msg = M.state_to_msg(self.plant.k, self.gt_seq, self.plant.x, self.period_ns, u)
        self.plant.step(u)
        self.last_input = u
        self.gt_seq += 1
        self.counters["ground_truth_sent"] += 1
        return msg

    def can_step_late(self) -> bool:
        """Real time: the packet for ``waiting_k`` is overdue and the run has begun (an input was applied)."""
        return self.waiting_k is not None and self.last_input is not None and self.plant.k < self.steps

    def late_step(self) -> Any:
        """Run the due step without its packet: hold the last applied input, then send the new state at once.

        Outside Algorithm 1 (the guarantee is not certified from here); the
        packet for the old step is rejected as stale when it comes.
        """
        assert self.last_input is not None
        if self.first_late_k is None:
            self.first_late_k = self.plant.k
        self.counters["late_steps"] += 1
        self.pending.clear()
        self.waiting_k = None
        msg = self._apply(self.last_input)
        self.next_comm_step = self.plant.k
        return msg

    @property
    def certified(self) -> bool:
        """Every step ran with the controller's input (no late step)."""
        return self.counters["late_steps"] == 0

    def final_message(self) -> Any:
        """Ground truth of the last step (no input applied there)."""
        msg = M.state_to_msg(self.plant.k, self.gt_seq, self.plant.x, self.period_ns)
        self.gt_seq += 1
        self.counters["ground_truth_sent"] += 1
        return msg


class PlantNode(Node):
    """The networked plant (see the module docstring).

    Parameters
    ----------
    **kwargs
        Passed to :class:`rclpy.node.Node` (``context``, ``parameter_overrides``, ``cli_args``).
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("plant", **kwargs)
        self.done = Future()
        p = declare(self, PARAMS)
        self.params = p
        if p["disturbance"] not in DISTURBANCES:
            raise NodeParameterError(f"parameter 'disturbance': {p['disturbance']!r} is not one of "
                                     f"{', '.join(DISTURBANCES)}")
        self.abstraction = None
        if p["abstraction"] and (not p["scenario"] or p["disturbance"] == "adversarial"):
            self.abstraction = load_abstraction(file_param(p["abstraction"], "abstraction"))
        elif not p["scenario"]:
            raise NodeParameterError("parameter 'scenario': give a scenario file or an abstraction file")
        self.scenario = scenario_for(p["scenario"], self.abstraction.scenario_raw if self.abstraction else None)
        if self.abstraction is not None:
            self.abstraction.check_scenario(self.scenario)
        self.period_ns = M.step_period_ns(self.scenario.model.period)
        period_s = p["step_period"] or self.scenario.model.period or 1.0
        self.step_interval = p["time_scale"] * period_s
        if p["late_packet"] not in ("auto", "wait", "hold"):
            raise NodeParameterError(f"parameter 'late_packet': {p['late_packet']!r} is not one of auto, wait, hold")
        if p["late_packet"] == "hold" and self.step_interval == 0:
            raise NodeParameterError("parameter 'late_packet': hold needs time_scale > 0 (lockstep always waits)")
        self.hold_when_late = self.step_interval > 0 and p["late_packet"] in ("auto", "hold")
        if p["drop_packets"] >= 1.0:
            raise NodeParameterError(f"parameter 'drop_packets': must be below 1, got {p['drop_packets']!r}")
        self._drop_rng = np.random.default_rng(p["drop_seed"])
        self.protocol: PlantProtocol | None = None

        JointState = M.message_class(M.TYPE_STATE)
        self.state_pub = self.create_publisher(JointState, M.TOPIC_STATE, M.qos_profile(M.TOPIC_STATE))
        self.gt_pub = self.create_publisher(JointState, M.TOPIC_GROUND_TRUTH, M.qos_profile(M.TOPIC_GROUND_TRUTH))
        self.packet_sub = self.create_subscription(M.message_class(M.TYPE_PACKET), M.TOPIC_PACKET, self.on_packet,
                                                   M.qos_profile(M.TOPIC_PACKET))
        self.create_subscription(M.message_class(M.TYPE_RUN_INFO), M.TOPIC_RUN_INFO, self.on_info,
                                 M.qos_profile(M.TOPIC_RUN_INFO))
        self.announcer = Announcer(self, "plant", self.period_ns)
        self.controller_info: dict[str, Any] | None = None
        self.recorder_ready = False
        self._t_created = time.monotonic()
        self._sent_at = 0.0
        self._t_start = 0.0
        self.round_trips: list[float] = []  # seconds from a state's publication to its packet's acceptance
        self._match_timer = self.create_timer(0.02, self._check_matched)
        self._timeout_timer = None
        self._step_timer = None
        self.get_logger().info(f"scenario {self.scenario.name!r}, {p['steps']} steps, disturbance "
                               f"{p['disturbance']} (seed {p['seed']}), time scale {p['time_scale']:g}")

    # ------------------------------------------------------------ start-up
    def on_info(self, msg: Any) -> None:
        try:
            node, event, values = M.info_from_msg(msg)
        except M.MessageError:
            return
        if node == "controller" and event == "ready":
            self.controller_info = values
        elif node == "recorder" and event == "ready":
            self.recorder_ready = bool(values.get("matched", False))

    def _unmatched(self) -> list[str]:
        """What the plant still waits for before k = 0 (empty when everything is matched)."""
        rec = 1 if self.params["wait_for_recorder"] else 0
        info = self.controller_info
        missing = []
        if info is None:
            missing.append("the controller's announcement")
        elif int(info.get("packet_subscribers", 0)) < 1 + rec:
            missing.append(f"the controller to match {1 + rec} packet subscribers "
                           f"(it has {info.get('packet_subscribers', 0)})")
        if self.packet_sub.get_publisher_count() < 1:
            missing.append("a packet publisher")
        if self.state_pub.get_subscription_count() < 1 + rec:
            missing.append(f"{1 + rec} state subscribers (has {self.state_pub.get_subscription_count()})")
        if rec and not self.recorder_ready:
            missing.append("the recorder's announcement")
        if rec and self.gt_pub.get_subscription_count() < 1:
            missing.append("a ground-truth subscriber")
        return missing

    def _check_matched(self) -> None:
        if self.protocol is not None:
            return
        missing = self._unmatched()
        if missing:
            if time.monotonic() - self._t_created > self.params["match_timeout"]:
                raise NcsLtlError(f"not matched within {self.params['match_timeout']:g} s, still waiting for "
                                  f"{'; '.join(missing)} (is everything on the same ROS_DOMAIN_ID?)")
            return
        self._match_timer.cancel()
        self._start(self.controller_info or {})

    def _start(self, info: dict[str, Any]) -> None:
        p = self.params
        if info.get("scenario_digest") != self.scenario.digest:
            raise NcsLtlError(f"the controller serves scenario {str(info.get('scenario_digest'))[:12]}, "
                              f"this plant simulates {self.scenario.digest[:12]}: give both the same abstraction")
        horizon = int(info.get("horizon", self.scenario.horizon))
        controller = None
        if p["disturbance"] == "adversarial":  # the adversary needs the tube schedule the controller follows
            from ..control import SelfTriggeredController

            plan = info.get("plan") or {}
            controller = SelfTriggeredController(self.abstraction, plan.get("prefix", ()), plan.get("cycle", ()),
                                                 horizon, scenario=self.scenario)
        dist = make_disturbance(p["disturbance"], self.scenario.W, p["seed"], controller=controller)
        self.protocol = PlantProtocol(Plant(self.scenario.model, self.scenario.x0, dist), p["steps"],
                                      self.scenario.U, horizon, self.period_ns)
        self.announcer.announce("start", self.describe())
        self._t_start = time.monotonic()
        self._timeout_timer = self.create_timer(min(0.05, p["packet_timeout"] / 4), self._check_timeout)
        if self.step_interval > 0:
            self._step_timer = self.create_timer(self.step_interval, self._tick)
        self.get_logger().info("controller" + (" and recorder" if p["wait_for_recorder"] else "")
                               + " matched: starting at k = 0")
        self._advance()

    def describe(self) -> dict[str, Any]:
        p = self.params
        return {"scenario_digest": self.scenario.digest, "steps": p["steps"], "seed": p["seed"],
                "disturbance": p["disturbance"], "period_ns": self.period_ns, "time_scale": p["time_scale"],
                "step_interval_s": self.step_interval, "x0": self.scenario.x0.tolist(),
                "n": self.scenario.n, "m": self.scenario.m, "late_packet": "hold" if self.hold_when_late else "wait",
                "max_resends": p["max_resends"], "drop_packets": p["drop_packets"]}

    # ------------------------------------------------------------ the run
    def _send_state(self, resend: bool = False) -> None:
        proto = self.protocol
        assert proto is not None
        if proto.unanswered > self.params["max_resends"]:
            self._give_up(f"no packet accepted for {proto.unanswered} consecutive transmissions (max_resends "
                          f"{self.params['max_resends']}) at k = {proto.k}: is the controller running?")
            return
        self.state_pub.publish(proto.state_message(resend))
        self._sent_at = time.monotonic()

    def _advance(self) -> None:
        """Lockstep: step until the next transmission (or the end); paced runs leave steps to the timer."""
        proto = self.protocol
        assert proto is not None
        while True:
            if proto.finished:
                self._end()
                return
            if proto.state_due():
                self._send_state()
                return
            if not proto.can_step() or self.step_interval > 0:
                return
            self.gt_pub.publish(proto.step())

    def _tick(self) -> None:
        proto = self.protocol
        if proto is None or self.done.done():
            return
        if proto.can_step():
            self.gt_pub.publish(proto.step())
        elif self.hold_when_late and proto.can_step_late():
            if proto.first_late_k is None:
                self.get_logger().warning(
                    f"packet for step {proto.waiting_k} late: the step runs with the last input held; "
                    f"the tube guarantee is NOT certified from k = {proto.k} on")
            self.gt_pub.publish(proto.late_step())
        self._advance()

    def on_packet(self, msg: Any) -> None:
        proto = self.protocol
        if proto is None or self.done.done():
            return
        if self.params["drop_packets"] and self._drop_rng.random() < self.params["drop_packets"]:
            proto.counters["dropped"] += 1  # fault injection: lost on the link, never seen
            return
        verdict = proto.on_packet(msg)
        if not isinstance(verdict, M.Rejection):
            self.round_trips.append(time.monotonic() - self._sent_at)
        if isinstance(verdict, M.Rejection):
            self.get_logger().warning(f"packet rejected at k = {proto.k}: {verdict}")
            if proto.wants_resend(verdict):
                self._send_state(resend=True)
            return
        if self.step_interval == 0:
            self._advance()

    def _check_timeout(self) -> None:
        proto = self.protocol
        if proto is None or proto.waiting_k is None or self.done.done():
            return
        if time.monotonic() - self._sent_at > self.params["packet_timeout"]:
            proto.counters["timeouts"] += 1
            self.get_logger().warning(f"no packet for step {proto.waiting_k} within "
                                      f"{self.params['packet_timeout']:g} s: sending the state again")
            self._send_state(resend=True)

    def _end(self) -> None:
        proto = self.protocol
        assert proto is not None
        if self.done.done():
            return
        self._stop()
        counters = self._final_counters()
        self.announcer.announce("done", {**self.describe(), "counters": counters, "certified": proto.certified,
                                         "first_late_step": proto.first_late_k}, k=proto.k)
        self.get_logger().info(f"run over at k = {proto.k}: {counters['transmissions']} transmissions "
                               f"({proto.counters['resends']} resends), {counters['wall_time_s']:.2f} s")
        if not proto.certified:
            self.get_logger().warning(f"{proto.counters['late_steps']} steps ran without their packet (first at "
                                      f"k = {proto.first_late_k}): the tube guarantee is not certified for this run")
        finish(self, self.done, 0, [self.gt_pub, self.announcer.publisher])

    def _stop(self) -> None:
        """No more steps or resends; the ground truth of the step the run ends at."""
        assert self.protocol is not None
        for timer in (self._timeout_timer, self._step_timer):
            if timer is not None:
                timer.cancel()
        self.gt_pub.publish(self.protocol.final_message())

    def _final_counters(self) -> dict[str, Any]:
        proto = self.protocol
        assert proto is not None
        rtt = np.array(self.round_trips) * 1e3
        return {**proto.counters, "transmissions": len(set(proto.sent_steps)),
                "wall_time_s": time.monotonic() - self._t_start,
                "round_trip_ms": {"n": int(rtt.size), "median": float(np.median(rtt)) if rtt.size else None,
                                  "p99": float(np.percentile(rtt, 99)) if rtt.size else None,
                                  "max": float(rtt.max()) if rtt.size else None}}

    def _give_up(self, reason: str) -> None:
        """The bounded resends are used up: record where the run stopped, announce ``failed``, exit 3."""
        proto = self.protocol
        assert proto is not None
        if self.done.done():
            return
        proto.waiting_k = None
        self._stop()  # the ground truth ends at the step the plant stopped at
        self.announcer.announce("failed", {**self.describe(), "counters": self._final_counters(), "reason": reason,
                                           "certified": False, "first_late_step": proto.first_late_k}, k=proto.k)
        print(f"plant: error: {reason}", file=sys.stderr, flush=True)
        finish(self, self.done, EXIT_GAVE_UP, [self.gt_pub, self.announcer.publisher])


def main(args: Sequence[str] | None = None) -> int:
    """``ros2 run ncs_ltl plant`` / ``ncs-ltl-plant``."""
    return run_node("plant", lambda a: PlantNode(), args)


if __name__ == "__main__":
    sys.exit(main())
