# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The plant node: the disturbed LTI system on the far side of the network (Algorithm 1, plant side).

It simulates ``x_{k+1} = A x_k + B u_k + w_k`` with
:class:`ncs_ltl.simulation.Plant` and the disturbance of
:func:`ncs_ltl.simulation.make_disturbance` (draws depend only on the seed and
``k``, so a networked run and the offline ``simulate`` with the same seed make
the same transmissions). It is the simulator: it publishes ``clock`` with
``t_k = k h`` at every step and with every heartbeat.

Start-up, bound to a run (see :mod:`ncs_ltl.ros.messages` for the binding):

- the plant draws a run id ``R`` and announces ``waiting``. A controller that
  serves the same abstraction (same SHA-256) pairs with it and announces ``ready``
  for ``R``; a recorder binds to ``R`` and announces ``ready`` once it hears every
  topic. The plant waits for *its* controller (the first one ready for ``R``; with
  ``formula`` or ``controller`` set, only that one) and, unless
  ``wait_for_recorder`` is false, a recorder ready for ``R``; then it announces
  ``start`` naming the controller instance ``C`` and sends ``x_0``. From then on it
  applies only packets bound to ``(R, C)``: everything else is refused, counted
  per source (``foreign``), logged at debug level, and never answered;
- with ``key_file`` every state and packet carries an HMAC-SHA256 tag, and so does
  every announcement: the plant pairs only with a controller whose announcement
  has a valid tag and applies only packets with one;
- a controller restarted mid-run (``resume:=true``) announces ``resume`` for ``R``;
  the plant re-pairs with it (announcing ``paired``) only after its packet has
  timed out, and only if it serves the same plan, horizon, strategy and abstraction.

The run:

- on a packet that :func:`~ncs_ltl.ros.messages.check_packet` accepts, apply its
  inputs one per step and send the state again exactly at the step the packet
  asked for (``k + l*``), and at no other step;
- a rejected packet of the run (logged, counted, never applied) or no packet
  within ``packet_timeout`` seconds: resend the state (same ``k``). A stale or
  duplicated packet is an echo of an earlier request and is only counted;
- publish the true state and applied input every step on ``ncs/ground_truth``
  (not a transmission), so that the bag alone can be checked;
- ``time_scale`` 0: lockstep, as fast as the exchange allows, and no step runs
  without its input; ``s > 0``: one step every ``s * step_period`` seconds of
  wall time (1.0 = real time). It can be changed while the run goes on
  (``ros2 param set /plant time_scale 2.0``);
- a late packet (``late_packet``). In lockstep the plant waits: the simulated
  plant can, and waiting keeps the guarantee. A physical plant in real time
  cannot wait, so with ``time_scale > 0`` (``late_packet: auto`` or ``hold``) a
  step whose packet has not arrived when the step is due runs with the last
  applied input held (it lies in ``U``), and the plant then sends its new state at
  once and drops the late packet as stale. Such a step is outside Algorithm 1, so
  the tube guarantee is no longer certified: the plant says so, counts them
  (``late_steps``) and announces ``certified: false`` with ``done``;
- ``max_resends``: after that many consecutive transmissions without an accepted
  packet the plant gives up: one line ``plant: error: ...``, a ``failed``
  announcement, exit status 3;
- a heartbeat (``alive``, every ``heartbeat_period`` s): the controller and the
  recorder end (exit 4) when the plant has been silent for their ``plant_timeout``;
- after step ``steps``: announce ``done`` with the counters, wait (bounded) until
  a recorder of the run has closed its bag, and exit.

Resuming (``resume_from:=<bag>``): a plant killed mid-run is restarted from the
bag its recorder was writing. It takes the run id and the run's parameters from
the bag, the last recorded ground truth ``(x_K, u_K)`` and the packet being
applied, and continues at ``K + 1`` exactly as the dead plant would have (the
disturbance depends on ``(seed, k)`` only), announcing ``resumed``; or it says in
one line why it cannot (:func:`resume_point`).

``drop_packets`` is fault injection: a seeded fraction of the packets received
is discarded as if lost on the link.

Run with ``ros2 run ncs_ltl plant --ros-args --params-file config/plant.yaml``,
``ncs-ltl-plant --ros-args ...`` or ``python -m ncs_ltl.ros.plant_node --ros-args ...``.
"""

from __future__ import annotations

import hashlib
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..abstraction.system import load_abstraction
from ..errors import NcsLtlError
from ..geometry import Polytope
from ..simulation import DISTURBANCES, Plant, make_disturbance
from . import messages as M
from . import viz as V
from .common import (
    EXIT_GAVE_UP, Announcer, NcsNode, NodeParameterError, Param, file_param, finish_when, run_node, scenario_for,
)

NODE_DISTURBANCES = tuple(d for d in DISTURBANCES if d in ("zero", "uniform", "vertices", "adversarial"))

PARAMS = (
    Param("abstraction", "out/abstraction.json",
          "abstraction file: its scenario is simulated when 'scenario' is empty; its SHA-256 must be the controller's"),
    Param("scenario", "", "scenario file ('' = the one stored in the abstraction)"),
    Param("steps", 800, "number of steps: states x_0 .. x_steps", minimum=0, maximum=1_000_000),
    # The campaign's hostile models (blocking, slack, lookahead) mirror one plan's packets offline; the node offers
    # the models that need at most the tube schedule, which it rebuilds from the controller's announcement.
    Param("disturbance", "uniform", "disturbance model", choices=NODE_DISTURBANCES),
    Param("seed", 0, "seed of the disturbance draws", minimum=0, maximum=2 ** 63 - 1),
    Param("step_period", 0.0, "seconds per step at time_scale 1 (0 = the scenario's sampling period)",
          minimum=0, maximum=3600),
    Param("time_scale", 0.0, "wall seconds per step = time_scale * step_period (0 = lockstep, as fast as possible)",
          minimum=0, maximum=1000, dynamic=True),
    Param("packet_timeout", 2.0, "seconds without a valid packet before the state is sent again",
          minimum=1e-3, maximum=3600, dynamic=True),
    Param("wait_for_recorder", True, "wait until a recorder of this run hears every topic before k = 0"),
    Param("match_timeout", 60.0, "seconds to wait for the controller (and recorder) before giving up",
          minimum=0.1, maximum=86400, dynamic=True),
    Param("max_resends", 50, "consecutive transmissions without an accepted packet before the plant gives up",
          minimum=1, maximum=1_000_000, dynamic=True),
    Param("late_packet", "auto", "a packet late at its step: wait, hold (the last input; real time) or auto "
          "(wait in lockstep, hold when time_scale > 0)", choices=("auto", "wait", "hold"), dynamic=True),
    Param("formula", "", "pair only with a controller serving this formula ('' = the first one that serves "
          "this abstraction)"),
    Param("controller", "", "pair only with this controller instance ('' = any)"),
    Param("key_file", "", "shared key file: authenticate every state, packet and announcement (HMAC-SHA256); "
          "'' = no authentication"),
    Param("resume_from", "", "bag of a run whose plant died: continue that run from its last recorded step"),
    Param("heartbeat_period", 0.5, "seconds between heartbeats (and /clock) while the run lasts",
          minimum=0.01, maximum=60),
    Param("done_timeout", 10.0, "seconds to wait, after 'done', for a recorder of the run to close its bag",
          minimum=0, maximum=3600),
    Param("drop_packets", 0.0, "fault injection: fraction of received packets discarded as if lost",
          minimum=0, maximum=0.99, dynamic=True),
    Param("drop_seed", 0, "seed of the drop_packets draws", minimum=0, maximum=2 ** 63 - 1),
    Param("visualization", True, "publish the run for Foxglove and RViz: ncs/position every step, the trajectory, "
          "the transmissions, the current tube, the metrics, the path (projected as the paired controller's scene)"),
)

#: A state farther than this outside its tube X*_k counts as outside (the controller's containment test uses 1e-7).
TUBE_TOL = 1e-7

SUMMARY = "The plant: simulates the disturbed system, sends its state when the controller asks, publishes /clock."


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
    binding : Binding
        The run and plant instance the plant's messages carry.
    key : bytes, optional
        The shared key (tags on every message, and required on packets).
    """

    def __init__(self, plant: Plant, steps: int, U: Polytope, horizon: int, period_ns: int,
                 binding: M.Binding | None = None, key: bytes | None = None) -> None:
        self.plant = plant
        self.steps = steps
        self.U = U
        self.m = int(plant.B.shape[1])
        self.horizon = horizon
        self.period_ns = period_ns
        self.binding = binding or M.Binding(M.new_id(), plant=M.new_id())
        self.key = key
        self.controller = ""  # the paired controller instance
        self.sent_count = {"state": 0, "ground_truth": 0}  # messages sent per topic (tagged runs: in the tag)
        self.packet_counts: dict[str, int] = {}  # controller -> count of its last packet accepted
        self.pending: deque[np.ndarray] = deque()
        self.next_comm_step = plant.k
        self.waiting_k: int | None = None
        self.last_k: int | None = None
        self.sent_steps: list[int] = []
        self.unanswered = 0  # state messages sent since the last accepted packet
        self.timed_out = False  # the packet awaited now has timed out at least once
        self.last_input: np.ndarray | None = None
        self.first_late_k: int | None = None
        self.counters: dict[str, Any] = {
            "states_sent": 0, "resends": 0, "timeouts": 0, "ground_truth_sent": 0,
            "packets_received": 0, "packets_accepted": 0, "dropped": 0, "late_steps": 0,
            "max_unanswered": 0, "rejected": M.counters_template(), "foreign": M.SourceCounts(),
            "accepted_from": {},
        }

    # ------------------------------------------------------------ queries
    @property
    def k(self) -> int:
        return self.plant.k

    def state_due(self) -> bool:
        """The plant is at the step the last packet asked for (or at the first step) and has not sent yet."""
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
        msg = M.state_to_msg(k, self.plant.x, self.period_ns, self.binding, self.key, count=self._count("state"))
        self.counters["states_sent"] += 1
        self.counters["resends"] += int(resend)
        self.unanswered += 1
        self.counters["max_unanswered"] = max(self.counters["max_unanswered"], self.unanswered)
        self.sent_steps.append(k)
        return msg

    def on_packet(self, msg: Any) -> M.PacketMsg | M.Rejection | M.Foreign:
        """Validate a packet; an accepted one replaces the pending inputs (nothing refused is applied)."""
        self.counters["packets_received"] += 1
        verdict = M.check_packet(msg, M.PacketExpectation(self.waiting_k, self.last_k, self.m, self.U, self.horizon,
                                                          self.binding.run, self.controller, self.key,
                                                          self.packet_counts.get(self.controller)),
                                 self.period_ns)
        if isinstance(verdict, M.Foreign):
            self.counters["foreign"].add(verdict.source)
            return verdict
        if isinstance(verdict, M.Rejection):
            self.counters["rejected"][verdict.reason] += 1
            return verdict
        self.counters["packets_accepted"] += 1
        self.counters["accepted_from"][self.controller] = self.counters["accepted_from"].get(self.controller, 0) + 1
        if verdict.binding is not None and verdict.binding.tag:
            self.packet_counts[self.controller] = verdict.binding.count
        self.pending = deque(verdict.inputs)
        self.next_comm_step = verdict.next_comm_step
        self.waiting_k = None
        self.unanswered = 0
        self.timed_out = False
        self.last_k = verdict.k
        return verdict

    def wants_resend(self, rejection: M.Rejection) -> bool:
        """Resend after a rejection while waiting; stale and duplicated packets echo earlier requests."""
        return self.waiting_k is not None and rejection.reason not in ("stale", "duplicate")

    def step(self) -> Any:
        """Apply the next pending input; returns the ground-truth message of the step taken."""
        return self._apply(self.pending.popleft())

    def _count(self, kind: str) -> int:
        self.sent_count[kind] += 1
        return self.sent_count[kind]

    def _apply(self, u: np.ndarray) -> Any:
        msg = M.state_to_msg(self.plant.k, self.plant.x, self.period_ns, self.binding, self.key, u,
                             count=self._count("ground_truth"))
        self.plant.step(u)
        self.last_input = u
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
        msg = M.state_to_msg(self.plant.k, self.plant.x, self.period_ns, self.binding, self.key,
                             kind="ground_truth", count=self._count("ground_truth"))
        self.counters["ground_truth_sent"] += 1
        return msg


# ---------------------------------------------------------------- resuming from a bag
@dataclass(frozen=True)
class ResumePoint:
    """Where a run recorded in a bag continues: step ``k`` with state ``x``, the inputs still to apply."""

    run_id: str
    k: int
    x: np.ndarray
    pending: tuple[np.ndarray, ...]
    next_comm_step: int
    last_k: int | None
    last_input: np.ndarray | None
    start: dict[str, Any]
    controller: str
    history: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))  # x_0 .. x_{k-1}, as recorded
    states_sent: int = 0  # state messages of the run in the bag


def resume_point(bag: str, scenario: Any, abstraction_sha256: str, key: bytes | None = None) -> ResumePoint:
    """The state of the run in ``bag`` after its last recorded step, or a one-line reason why it cannot continue.

    From the bag alone: the run (the recorder's binding), its ``start``
    announcement (steps, seed, disturbance), the last ground truth ``(x_K, u_K)``
    (so that ``x_{K+1}`` is recomputed exactly as the plant did) and the packet
    accepted at the last transmission step ``k0 <= K``, whose inputs after ``K``
    are still to apply.
    """
    from .bag import BagError, load_run

    try:
        run = load_run(bag, key=key)
    except (BagError, OSError) as exc:
        raise NodeParameterError(f"parameter 'resume_from': {exc}") from None
    where = f"parameter 'resume_from': {bag}"
    start = run.info("plant", "start")
    if start is None:
        raise NodeParameterError(f"{where}: the run never started (no 'start' of its plant in the bag)")
    if run.info("plant", "done") is not None or run.info("plant", "failed") is not None:
        raise NodeParameterError(f"{where}: the run is over (its plant announced the end): nothing to resume")
    if start.get("scenario_digest") != scenario.digest or start.get("abstraction_sha256") != abstraction_sha256:
        raise NodeParameterError(f"{where}: the run was made with another abstraction or scenario")
    gt = sorted(run.ground_truth, key=lambda g: g.k)
    by_k: dict[int, Any] = {}
    for g in gt:
        if g.k in by_k and not (np.array_equal(by_k[g.k].x, g.x) and np.array_equal(by_k[g.k].u, g.u)):
            raise NodeParameterError(f"{where}: the ground truth has two different states at k = {g.k}")
        by_k.setdefault(g.k, g)
    controller = str((run.info("plant", "paired") or start).get("controller", ""))
    steps = int(start.get("steps", 0))
    if not by_k:
        return ResumePoint(run.run_id, 0, scenario.x0.copy(), (), 0, None, None, start, controller)
    K = max(by_k)
    if sorted(by_k) != list(range(K + 1)):
        first = next(k for k in range(K + 1) if k not in by_k)
        raise NodeParameterError(f"{where}: the ground truth misses step {first} (of 0..{K})")
    last = by_k[K]
    if last.u.size == 0:
        raise NodeParameterError(f"{where}: the last recorded step {K} has no input: the run ended there")
    plant = Plant(scenario.model, last.x, make_disturbance(str(start.get("disturbance", "uniform")), scenario.W,
                                                           int(start.get("seed", 0))))
    plant.k = K
    plant.step(last.u)  # x_{K+1}, exactly as the dead plant computed it
    k1 = K + 1
    comm = sorted({s.k for s in run.states if s.k <= k1})
    if not comm:
        raise NodeParameterError(f"{where}: no transmission recorded before k = {k1}")
    k0 = comm[-1]
    history = np.vstack([by_k[k].x for k in range(k1)])
    if k0 == k1:  # the state of k1 was due (and maybe sent): send it (again)
        return ResumePoint(run.run_id, k1, plant.x, (), k1, comm[-2] if len(comm) > 1 else None, last.u, start,
                           controller, history, len(run.states))
    packets = run.packets_by_step()
    pkt = packets.get(k0)
    if pkt is None:
        raise NodeParameterError(f"{where}: the packet applied from k = {k0} is not in the bag")
    applied = np.vstack([by_k[k].u for k in range(k0, k1)])
    if k1 - k0 > pkt.l_star or not np.array_equal(applied, pkt.inputs[:k1 - k0]):
        raise NodeParameterError(f"{where}: the inputs applied from k = {k0} are not the packet's (late steps?)")
    if k1 > steps:
        raise NodeParameterError(f"{where}: the run has reached its last step {steps}")
    return ResumePoint(run.run_id, k1, plant.x, tuple(pkt.inputs[k1 - k0:]), pkt.next_comm_step, k0, last.u, start,
                       controller, history, len(run.states))


# ---------------------------------------------------------------- the node
class PlantNode(NcsNode):
    """The networked plant (see the module docstring).

    Parameters
    ----------
    **kwargs
        Passed to :class:`rclpy.node.Node` (``context``, ``parameter_overrides``, ``cli_args``).
    """

    KIND = "plant"
    PARAMS = PARAMS

    def setup(self) -> None:
        p = self.params
        self.abstraction = None
        self.abstraction_sha256 = ""
        self.abstraction_path = ""
        if p["abstraction"]:  # its SHA-256 is part of the run's binding (and the adversary needs its tubes)
            path = file_param(p["abstraction"], "abstraction")
            self.abstraction_path = str(path.resolve())
            self.abstraction = load_abstraction(path)
            self.abstraction_sha256 = hashlib.sha256(path.read_bytes()).hexdigest()
        elif not p["scenario"]:
            raise NodeParameterError("parameter 'scenario': give a scenario file or an abstraction file")
        self.scenario = scenario_for(p["scenario"], self.abstraction.scenario_raw if self.abstraction else None)
        if self.abstraction is not None:
            self.abstraction.check_scenario(self.scenario)
        self.key = M.read_key_file(p["key_file"]) if p["key_file"] else None
        self.period_ns = M.step_period_ns(self.scenario.model.period)
        if p["late_packet"] == "hold" and p["time_scale"] == 0:
            raise NodeParameterError("parameter 'late_packet': hold needs time_scale > 0 (lockstep always waits)")
        self._drop_rng = np.random.default_rng(p["drop_seed"])
        self.resume: ResumePoint | None = None
        if p["resume_from"]:
            self.resume = resume_point(p["resume_from"], self.scenario, self.abstraction_sha256, self.key)
            for name in ("steps", "seed", "disturbance"):
                self.params[name] = type(PARAMS_BY_NAME[name].default)(self.resume.start.get(name, p[name]))
        self.run_id = self.resume.run_id if self.resume else M.new_id()
        self.binding = M.Binding(self.run_id, plant=self.instance)
        self._set_pacing()
        self.protocol: PlantProtocol | None = None

        JointState = M.message_class(M.TYPE_STATE)
        self.state_pub = self.create_publisher(JointState, M.TOPIC_STATE, M.writer_qos(M.TOPIC_STATE))
        self.gt_pub = self.create_publisher(JointState, M.TOPIC_GROUND_TRUTH, M.writer_qos(M.TOPIC_GROUND_TRUTH))
        self.clock_pub = self.create_publisher(M.message_class(M.TYPE_CLOCK), M.TOPIC_CLOCK,
                                               M.qos_profile(M.TOPIC_CLOCK))
        self.packet_sub = self.create_subscription(M.message_class(M.TYPE_PACKET), M.TOPIC_PACKET, self.on_packet,
                                                   M.qos_profile(M.TOPIC_PACKET))
        self.create_subscription(M.message_class(M.TYPE_RUN_INFO), M.TOPIC_RUN_INFO, self.on_info,
                                 M.qos_profile(M.TOPIC_RUN_INFO))
        self.announcer = Announcer(self, key=self.key, stamp=self._t_ns)
        self.heartbeat = Announcer(self, key=self.key, depth=1, stamp=self._t_ns)
        self._setup_viz()
        self.candidates: dict[str, dict[str, Any]] = {}  # controller instance -> its 'ready' for this run
        self.resumers: dict[str, dict[str, Any]] = {}  # controller instance -> its 'resume' for this run
        self.retired: set[str] = set()  # controllers the plant re-paired away from: never taken back
        self.recorders: set[str] = set()  # recorder instances ready for this run
        self.recorder_seen: dict[str, float] = {}  # recorder instance -> when it last announced itself
        self.controller_done = False
        self.closed_by: set[str] = set()  # recorder instances that closed their bag of this run
        self.foreign_info = M.SourceCounts()
        self.paired_info: dict[str, Any] = {}
        self._t_created = time.monotonic()
        self._announced_at = time.monotonic()
        self._sent_at = 0.0
        self._t_start = 0.0
        self.round_trips: list[float] = []  # seconds from a state's publication to its packet's acceptance
        self._match_timer = self.steady_timer(0.02, self._check_matched)
        self._heartbeat_timer = self.steady_timer(p["heartbeat_period"], self._beat)
        self._timeout_timer = None
        self._step_timer = None
        self.announcer.announce("resumed" if self.resume else "waiting", self.describe())
        self._publish_clock()
        self.get_logger().info(
            f"run {self.run_id}" + (f" resumed at k = {self.resume.k}" if self.resume else "")
            + f": scenario {self.scenario.name!r}, {self.params['steps']} steps, disturbance "
            f"{self.params['disturbance']} (seed {self.params['seed']}), time scale {p['time_scale']:g}"
            + (", authenticated" if self.key else ""))

    # ------------------------------------------------------------ time
    def _t_ns(self) -> int:
        k = self.protocol.k if self.protocol is not None else (self.resume.k if self.resume else 0)
        return k * self.period_ns

    def _publish_clock(self) -> None:
        msg = M.message_class(M.TYPE_CLOCK)()
        msg.clock.sec, msg.clock.nanosec = M.stamp_of(self._t_ns())
        self.clock_pub.publish(msg)

    def _beat(self) -> None:
        if self.done.done():
            return
        self.heartbeat.announce("alive", {"run_id": self.run_id, "k": self.protocol.k if self.protocol else -1})
        self._publish_clock()

    def _set_pacing(self) -> None:
        p = self.params
        period_s = p["step_period"] or self.scenario.model.period or 1.0
        self.step_interval = p["time_scale"] * period_s
        self.hold_when_late = self.step_interval > 0 and p["late_packet"] in ("auto", "hold")

    # ------------------------------------------------------------ visualisation and diagnostics (issue 11)
    def _setup_viz(self) -> None:
        """The writers of the run's visualisation topics (with ``visualization`` on) and of ``/diagnostics``."""
        self.events: V.RunEvents | None = None
        self.viz_pubs: dict[str, Any] = {}
        if self.params["visualization"]:
            for topic in V.PLANT_TOPICS:
                self.viz_pubs[topic] = V.publisher(self, topic)
        self.diag_pub = V.publisher(self, V.TOPIC_DIAGNOSTICS)
        self._diag_timer = self.steady_timer(1.0, self._publish_diagnostics)
        self._viz_key = ""  # the plan the tube tracker follows
        self._viz_pending: list = []  # lockstep: what the view must draw of the steps since the last state sent

    def _start_viz(self, info: dict[str, Any], horizon: int, sched: Any = None) -> None:
        """The run's view, projected as the paired controller's scene, its tubes from the controller's plan."""
        if not self.params["visualization"]:
            return
        from ..scene import parse_projection

        try:
            axes = parse_projection(info.get("projection") or None, self.scenario.n)
        except NcsLtlError as exc:
            self.get_logger().warning(f"the controller's projection is refused ({exc}): drawing x1, x2")
            axes = parse_projection(None, self.scenario.n)
        plan = info.get("plan") or {}
        tracker = self._tracker(plan.get("prefix", ()), plan.get("cycle", ()), horizon, axes, sched)
        r = self.resume
        self.events = V.RunEvents(axes, self.period_ns, tracker, tag=self.binding.prefix(),
                                  history=r.history if r is not None else None,
                                  transmissions=r.states_sent if r is not None else 0)
        assert self.protocol is not None  # paired: the run's protocol starts before its view
        self.events.warm_up(self.protocol.plant.x, self.protocol.k)  # first-use costs before k = 0
        self.outside_tube = 0

    def _tracker(self, prefix: Sequence[str], cycle: Sequence[str], horizon: int, axes: Sequence[int],
                 sched: Any = None, start: int = 0, region: str | None = None) -> Any:
        """The current-tube tracker of a plan (None without an abstraction, or for a plan it cannot follow).

        ``region``: where the plan starts when not in the abstraction's initial region (a task switch's plan
        starts where the robot is).
        """
        from ..scene import TubeTracker

        if self.abstraction is None:
            return None
        try:
            if sched is None:
                from ..control import SelfTriggeredController

                sched = SelfTriggeredController(self.abstraction, tuple(prefix), tuple(cycle), horizon,
                                                scenario=self.scenario, start=region)
        except NcsLtlError as exc:
            self.get_logger().warning(f"the controller's plan cannot be drawn ({exc}): no current tube")
            return None
        self._viz_key = f"{' '.join(prefix)} ({' '.join(cycle)})"
        return TubeTracker(sched, axes, start=start)

    def _on_switch(self, values: dict[str, Any]) -> None:
        """Its controller switched plans (a task switch): the current tube follows the new plan (visualisation only).

        The steps between the switch and this announcement were drawn with the old plan's tubes; the report
        checks the run from the bag's records, not from these markers.
        """
        new = values.get("new")
        try:
            prefix, cycle, step = new.get("prefix", []), new["cycle"], int(new["step"])
            if not all(isinstance(r, str) for r in [*prefix, *cycle]) or not cycle or step < 0:
                raise ValueError("not a plan")
        except (AttributeError, KeyError, TypeError, ValueError):
            self.get_logger().warning("a 'switch' announcement without a readable new plan: the tubes drawn stay")
            return
        self.viz_replan(prefix, cycle, step)

    def viz_replan(self, prefix: Sequence[str], cycle: Sequence[str], start_step: int) -> None:
        """Follow a new plan from ``start_step`` on (a task switch): the current tube and the margins are its tubes'."""
        if self.events is None or self.protocol is None:
            return
        self._viz_flush()  # the steps before drawn with the plan they ran under
        first = (list(prefix) or list(cycle))[0]
        tracker = self._tracker(prefix, cycle, self.protocol.horizon, self.events.axes, start=start_step,
                                region=first)
        self.events.tracker = tracker

    def _viz_step(self) -> None:
        proto = self.protocol
        assert proto is not None and self.events is not None
        self._viz(("step", proto.k, proto.plant.x.copy(), proto.k >= proto.steps))

    def _viz(self, item: tuple) -> None:
        """Draw a step, a state message or a packet: in lockstep later, at the next flush; paced: now.

        In lockstep the view's work (its messages, and the margins behind them) waits until the next state is
        sent and is done while the controller computes the packet, when the plant would only wait: measured
        on the 800-step run, the same work done in each step slowed the run by a quarter. Items are done in
        their order, so a packet's margin is its step's.
        """
        if self.step_interval == 0:
            self._viz_pending.append(item)
            return
        self._viz_do(item)

    def _viz_do(self, item: tuple) -> None:
        ev = self.events
        assert ev is not None
        kind, k = item[0], item[1]
        if kind == "step":
            out = ev.step(k, item[2], last=item[3])
            if ev.margin < -TUBE_TOL:
                self.outside_tube += 1
                if self.outside_tube == 1:
                    self.get_logger().warning(f"x_{k} is outside its tube X*_k (by {-ev.margin:.3g})")
        elif kind == "state":
            out = ev.transmission(k, item[2])
        elif kind == "packet":
            out = ev.packet(k, {**item[2], "margin": ev.margin})
        else:  # "finish"
            out = ev.finish(k)
        for topic, _, raw in out:
            self.viz_pubs[topic].publish(raw)

    def _viz_flush(self) -> None:
        pending, self._viz_pending = self._viz_pending, []
        for item in pending:
            self._viz_do(item)

    def _viz_counters(self) -> dict[str, Any]:
        if self.events is None:
            return {}
        out: dict[str, Any] = {"viz_sent": dict(self.events.sent)}
        if self.events.tracker is not None:
            out["outside_tube"] = self.outside_tube
        return out

    def _publish_diagnostics(self, phase: str = "") -> None:
        """``/diagnostics`` (about 1 Hz, and at the end): the run's health and the plant's counters."""
        proto = self.protocol
        if proto is None:
            counters: dict[str, Any] = {"run_id": self.run_id}
            phase = phase or "waiting for a controller" + (" and a recorder" if self.params["wait_for_recorder"]
                                                           else "")
        else:
            counters = {"run_id": self.run_id, "k": proto.k, "steps": proto.steps, **proto.counters,
                        "foreign": dict(proto.counters["foreign"]), **self._viz_counters()}
            counters.pop("viz_sent", None)
            phase = phase or f"running: k = {proto.k} of {proto.steps}"
        self.diag_pub.publish(V.diagnostics_bytes(self, counters, phase, self._t_ns()))

    # ------------------------------------------------------------ run-time parameter changes
    def check_parameter_change(self, name: str, value: Any) -> None:
        if name == "late_packet" and value == "hold" and self.params["time_scale"] == 0:
            raise NodeParameterError("parameter 'late_packet': hold needs time_scale > 0 (lockstep always waits)")
        if name == "time_scale" and value == 0 and self.params["late_packet"] == "hold":
            raise NodeParameterError("parameter 'time_scale': 0 (lockstep) with late_packet hold; set late_packet "
                                     "to auto or wait first")

    def on_parameter_change(self, name: str, value: Any) -> None:
        if name in ("time_scale", "late_packet"):
            self._set_pacing()
            if self._step_timer is not None:
                self._step_timer.cancel()
                self._step_timer = None
            if self.protocol is not None and not self.done.done():
                if self.step_interval > 0:
                    self._step_timer = self.steady_timer(self.step_interval, self._tick)
                else:
                    self._advance()
            self.get_logger().info(f"{name} is now {value!r}: "
                                   + (f"{self.step_interval:g} s per step" if self.step_interval else "lockstep"))

    # ------------------------------------------------------------ start-up
    def on_info(self, msg: Any) -> None:
        try:
            node, event, values = M.info_from_msg(msg)
        except M.MessageError:
            self.foreign_info.add(M.UNBOUND)
            return
        if M.info_run(values) != self.run_id or node == "plant":
            return
        if self.key is not None and not M.info_authentic(msg, self.key):
            self.foreign_info.add(f"{node} {values.get('instance', '?')} (bad or missing tag)")
            return
        inst = str(values.get("instance", ""))
        mine = self.instance in (values.get("plants") or ())  # it has heard this plant process itself
        if node == "controller" and event == "ready" and mine:
            self.candidates[inst] = values
        elif node == "controller" and event == "resume":
            self.resumers.pop(inst, None)
            self.resumers[inst] = values  # the newest last: a restarted controller replaces the older ones
            if self.protocol is None and mine:
                self.candidates[inst] = values  # a plant that starts (or resumes) takes it like a 'ready'
            self._maybe_repair()
        elif node == "controller" and event == "done" and inst == (self.protocol.controller if self.protocol else ""):
            self.controller_done = True
        elif node == "controller" and event == "switch" and inst == (self.protocol.controller if self.protocol else ""):
            self._on_switch(values)
        elif node == "recorder":
            self.recorder_seen[inst] = time.monotonic()
            if event == "ready" and values.get("matched") and mine:
                self.recorders.add(inst)
            elif event == "ready":
                self.recorders.discard(inst)
            elif event == "closed":
                self.closed_by.add(inst)

    def _eligible(self, info: dict[str, Any]) -> str | None:
        """Why a controller announcement does not fit this plant (None when it does)."""
        p = self.params
        if info.get("scenario_digest") != self.scenario.digest:
            return "serves another scenario"
        if self.abstraction_sha256 and info.get("abstraction_sha256") != self.abstraction_sha256:
            return "serves another abstraction (SHA-256 differs)"
        if p["formula"] and info.get("formula") != _formula_text(p["formula"]):
            return f"serves formula {info.get('formula')!r}"
        if p["controller"] and info.get("instance") != p["controller"]:
            return "is not the controller asked for"
        if bool(info.get("authenticated")) != (self.key is not None):
            return "authentication differs"
        return None

    def _controller(self) -> tuple[str, dict[str, Any]] | None:
        preferred = self.resume.controller if self.resume else ""
        order = sorted(self.candidates.items(), key=lambda kv: kv[0] != preferred)
        for inst, info in order:
            if self._eligible(info) is None:
                return inst, info
        return None

    def _unmatched(self) -> list[str]:
        """What the plant still waits for before it starts (empty when everything is there)."""
        rec = 1 if self.params["wait_for_recorder"] else 0
        missing = []
        found = self._controller()
        if found is None:
            why = "; ".join(f"{i}: {self._eligible(v)}" for i, v in self.candidates.items())
            missing.append(f"a controller ready for run {self.run_id}" + (f" (refused {why})" if why else ""))
        elif int(found[1].get("packet_subscribers", 0)) < 1 + rec:
            missing.append(f"the controller to match {1 + rec} packet subscribers "
                           f"(it has {found[1].get('packet_subscribers', 0)})")
        if self.packet_sub.get_publisher_count() < 1:
            missing.append("a packet publisher")
        if self.state_pub.get_subscription_count() < 1 + rec:
            missing.append(f"{1 + rec} state subscribers (has {self.state_pub.get_subscription_count()})")
        if rec and not self.recorders:
            missing.append(f"a recorder ready for run {self.run_id}")
        if rec and self.gt_pub.get_subscription_count() < 1:
            missing.append("a ground-truth subscriber")
        return missing

    def _check_matched(self) -> None:
        if self.protocol is not None or self.done.done():
            return
        if time.monotonic() - self._announced_at > 1.0:  # again: a peer may discover our first writer late
            self._announced_at = time.monotonic()
            self.announcer.announce("resumed" if self.resume else "waiting", self.describe())
        missing = self._unmatched()
        if missing:
            if time.monotonic() - self._t_created > self.params["match_timeout"]:
                raise NcsLtlError(f"not matched within {self.params['match_timeout']:g} s, still waiting for "
                                  f"{'; '.join(missing)} (is everything on the same ROS_DOMAIN_ID and namespace?)")
            return
        self._match_timer.cancel()
        found = self._controller()
        assert found is not None
        self._start(*found)

    def _start(self, controller: str, info: dict[str, Any]) -> None:
        p = self.params
        horizon = int(info.get("horizon", self.scenario.horizon))
        sched = None
        if p["disturbance"] == "adversarial":  # the adversary needs the tube schedule the controller follows
            from ..control import SelfTriggeredController

            plan = info.get("plan") or {}
            sched = SelfTriggeredController(self.abstraction, plan.get("prefix", ()), plan.get("cycle", ()),
                                            horizon, scenario=self.scenario)
        dist = make_disturbance(p["disturbance"], self.scenario.W, p["seed"], controller=sched)
        plant = Plant(self.scenario.model, self.scenario.x0, dist)
        proto = PlantProtocol(plant, p["steps"], self.scenario.U, horizon, self.period_ns, self.binding, self.key)
        if self.resume is not None:
            r = self.resume
            plant.k, plant.x = r.k, np.array(r.x, dtype=float)
            proto.pending = deque(np.array(u) for u in r.pending)
            proto.next_comm_step, proto.last_k = r.next_comm_step, r.last_k
            proto.last_input = None if r.last_input is None else np.array(r.last_input)
        proto.controller = controller
        self.protocol = proto
        self.paired_info = info
        self._start_viz(info, horizon, sched)
        self.announcer.announce("start", {**self.describe(), "controller": controller,
                                          "formula": info.get("formula", ""), "plan": info.get("plan", {}),
                                          "horizon": horizon, "strategy": info.get("strategy", "")})
        self._t_start = time.monotonic()
        self._timeout_timer = self.steady_timer(min(0.05, p["packet_timeout"] / 4), self._check_timeout)
        if self.step_interval > 0:
            self._step_timer = self.steady_timer(self.step_interval, self._tick)
        self.get_logger().info(f"paired with controller {controller} ({info.get('formula', '?')})"
                               + (" and a recorder" if p["wait_for_recorder"] else "")
                               + f": starting at k = {proto.k}")
        if self.events is not None:
            self._viz_step()
        self._advance()

    def _maybe_repair(self) -> None:
        """Re-pair with a restarted controller once the paired one has let a packet time out."""
        proto = self.protocol
        if proto is None or not proto.timed_out or self.done.done():
            return
        for inst, info in reversed(list(self.resumers.items())):  # the newest restart first
            if inst == proto.controller or inst in self.retired or self._eligible(info) is not None:
                continue
            same = all(info.get(key) == self.paired_info.get(key) for key in ("plan", "horizon", "strategy"))
            if not same:
                self.get_logger().warning(f"controller {inst} asks to resume run {self.run_id} with another plan, "
                                          "horizon or strategy: refused")
                continue
            old, proto.controller = proto.controller, inst
            self.retired.add(old)
            self.paired_info = info
            self.announcer.announce("paired", {"run_id": self.run_id, "controller": inst, "replaces": old,
                                               "k": proto.k})
            self.get_logger().info(f"controller {old} silent at k = {proto.k}: re-paired with {inst} (resume)")
            return

    def describe(self) -> dict[str, Any]:
        p = self.params
        return {"run_id": self.run_id, "scenario_digest": self.scenario.digest,
                "abstraction_sha256": self.abstraction_sha256, "abstraction_path": self.abstraction_path,
                "steps": p["steps"], "seed": p["seed"],
                "disturbance": p["disturbance"], "period_ns": self.period_ns, "time_scale": p["time_scale"],
                "step_interval_s": self.step_interval, "x0": self.scenario.x0.tolist(),
                "n": self.scenario.n, "m": self.scenario.m, "late_packet": "hold" if self.hold_when_late else "wait",
                "max_resends": p["max_resends"], "drop_packets": p["drop_packets"],
                "authenticated": self.key is not None, "wait_for_recorder": p["wait_for_recorder"],
                "visualization": p["visualization"],
                "resumed_at": self.resume.k if self.resume else None}

    # ------------------------------------------------------------ the run
    def _send_state(self, resend: bool = False) -> None:
        proto = self.protocol
        assert proto is not None
        if proto.unanswered > self.params["max_resends"]:
            self._give_up(f"no packet accepted for {proto.unanswered} consecutive transmissions (max_resends "
                          f"{self.params['max_resends']}) at k = {proto.k}: is the controller running?")
            return
        self.state_pub.publish(proto.state_message(resend))
        if self.events is not None:
            self._viz(("state", proto.k, proto.plant.x.copy()))
            self._viz_flush()
        self.debug(lambda: f"state k = {proto.k} sent" + (" (resend)" if resend else "")
                   + f": x = {proto.plant.x.tolist()}")
        self._sent_at = time.monotonic()

    def _publish_truth(self, msg: Any, stepped: bool = True) -> None:
        self.gt_pub.publish(msg)
        self._publish_clock()
        if stepped and self.events is not None:
            self._viz_step()

    def _advance(self) -> None:
        """Lockstep: step until the next transmission (or the end); paced runs leave steps to the timer."""
        proto = self.protocol
        assert proto is not None
        while not self.done.done():
            if proto.finished:
                self._end()
                return
            if proto.state_due():
                self._send_state()
                return
            if not proto.can_step() or self.step_interval > 0:
                return
            self._publish_truth(proto.step())

    def _tick(self) -> None:
        proto = self.protocol
        if proto is None or self.done.done():
            return
        if proto.can_step():
            self._publish_truth(proto.step())
        elif self.hold_when_late and proto.can_step_late():
            if proto.first_late_k is None:
                self.get_logger().warning(
                    f"packet for step {proto.waiting_k} late: the step runs with the last input held; "
                    f"the tube guarantee is NOT certified from k = {proto.k} on")
            self._publish_truth(proto.late_step())
        self._advance()

    def on_packet(self, msg: Any) -> None:
        proto = self.protocol
        if proto is None or self.done.done():
            return
        if self.params["drop_packets"] and self._drop_rng.random() < self.params["drop_packets"]:
            proto.counters["dropped"] += 1  # fault injection: lost on the link, never seen
            return
        verdict = proto.on_packet(msg)
        if isinstance(verdict, M.Foreign):
            self.debug(lambda: f"packet refused at k = {proto.k}: {verdict}")
            return
        if isinstance(verdict, M.Rejection):
            self.get_logger().warning(f"packet rejected at k = {proto.k}: {verdict}")
            if proto.wants_resend(verdict):
                self._send_state(resend=True)
            return
        self.round_trips.append(time.monotonic() - self._sent_at)
        if self.events is not None:
            c = proto.counters
            self._viz(("packet", verdict.k, {"l_star": verdict.l_star, "transmissions": c["states_sent"] - c["resends"],
                                             "resends": c["resends"]}))
        self.debug(lambda: f"packet for k = {verdict.k} accepted: l* = {verdict.l_star}, next state at "
                           f"k = {verdict.next_comm_step}")
        if self.step_interval == 0:
            self._advance()

    def _check_timeout(self) -> None:
        proto = self.protocol
        if proto is None or proto.waiting_k is None or self.done.done():
            return
        if time.monotonic() - self._sent_at > self.params["packet_timeout"]:
            proto.counters["timeouts"] += 1
            proto.timed_out = True
            self._maybe_repair()
            self.get_logger().warning(f"no packet for step {proto.waiting_k} within "
                                      f"{self.params['packet_timeout']:g} s: sending the state again")
            self._send_state(resend=True)

    def _confirmed(self) -> bool:
        """Whether the end of the run has reached who needs it.

        Either a recorder of the run closed its bag, or, with no recorder alive (recorders announce themselves
        every second), the controller announced its own end.
        """
        if self.closed_by:
            return True
        if any(time.monotonic() - t < 3.0 for t in self.recorder_seen.values()):
            return False
        return self.controller_done

    def _bye(self) -> None:
        self.announcer.announce("bye", {"run_id": self.run_id})

    def _end(self) -> None:
        proto = self.protocol
        assert proto is not None
        if self.done.done() or self._finishing:
            return
        self._stop()
        counters = self._final_counters()
        self._publish_diagnostics("done")  # before 'done': the recorder may close its bag right after it
        self.announcer.announce("done", {**self.describe(), "counters": counters, "certified": proto.certified,
                                         "first_late_step": proto.first_late_k, "controller": proto.controller})
        self.get_logger().info(f"run over at k = {proto.k}: {counters['transmissions']} transmissions "
                               f"({proto.counters['resends']} resends), {counters['wall_time_s']:.2f} s")
        if not proto.certified:
            self.get_logger().warning(f"{proto.counters['late_steps']} steps ran without their packet (first at "
                                      f"k = {proto.first_late_k}): the tube guarantee is not certified for this run")
        finish_when(self, 0, self._confirmed, self.params["done_timeout"], self._bye)

    _finishing = False

    def _stop(self) -> None:
        """No more steps or resends; the ground truth of the step the run ends at."""
        assert self.protocol is not None
        self._finishing = True
        for timer in (self._timeout_timer, self._step_timer):
            if timer is not None:
                timer.cancel()
        self._publish_truth(self.protocol.final_message(), stepped=False)
        if self.events is not None:  # a run that ends early (the plant gave up): its path so far
            self._viz(("finish", self.protocol.k))
        self._viz_flush()

    def _final_counters(self) -> dict[str, Any]:
        proto = self.protocol
        assert proto is not None
        rtt = np.array(self.round_trips) * 1e3
        foreign = dict(proto.counters["foreign"])
        return {**proto.counters, "foreign": foreign, "foreign_announcements": dict(self.foreign_info),
                **self._viz_counters(),
                "transmissions": len(set(proto.sent_steps)), "wall_time_s": time.monotonic() - self._t_start,
                "round_trip_ms": {"n": int(rtt.size), "median": float(np.median(rtt)) if rtt.size else None,
                                  "p99": float(np.percentile(rtt, 99)) if rtt.size else None,
                                  "max": float(rtt.max()) if rtt.size else None}}

    def _give_up(self, reason: str) -> None:
        """The bounded resends are used up: record where the run stopped, announce ``failed``, exit 3."""
        proto = self.protocol
        assert proto is not None
        if self.done.done() or self._finishing:
            return
        proto.waiting_k = None
        self._stop()  # the ground truth ends at the step the plant stopped at
        self._publish_diagnostics("failed: " + reason)
        self.announcer.announce("failed", {**self.describe(), "counters": self._final_counters(), "reason": reason,
                                           "certified": False, "first_late_step": proto.first_late_k,
                                           "controller": proto.controller})
        self.error_line(reason)
        finish_when(self, EXIT_GAVE_UP, self._confirmed, self.params["done_timeout"], self._bye)


PARAMS_BY_NAME = {p.name: p for p in PARAMS}


def _formula_text(text: str) -> str:
    from ..simulation import resolve_formula

    return resolve_formula(text)[1]


def main(args: Sequence[str] | None = None) -> int:
    """``ros2 run ncs_ltl plant`` / ``ncs-ltl-plant``."""
    return run_node(lambda argv: PlantNode(), args, kind="plant", params=PARAMS, summary=SUMMARY)


if __name__ == "__main__":
    sys.exit(main())
