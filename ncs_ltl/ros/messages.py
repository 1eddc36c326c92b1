"""The wire format of the networked system: topics, message conversions, validation.

Only ``common_interfaces`` types are used (this package has no ``.msg`` files).
Every message carries the time step ``k`` it belongs to and a sequence number:

- ``header.stamp`` is the plant's simulated time ``t_k = k h`` of step ``k``
  (``h`` = the scenario's sampling period, 1 s for a discrete model without
  one), so ``k = stamp / h`` exactly; a stamp off that grid is malformed.
- ``header.frame_id`` is ``"seq=<n>"``, a sequence number that starts at 0 and
  never goes back (ROS 2 dropped ``Header.seq``): the plant counts its state and
  ground-truth messages; a packet carries the sequence number of the state it
  answers, so that a restarted controller (which knows no counter) still numbers
  its packets after the old one's.

Topics (all RELIABLE, KEEP_LAST with the depth given; the state, packet and
ground-truth topics are VOLATILE, ``/ncs/run_info`` is TRANSIENT_LOCAL so that a
late subscriber still gets each node's last announcements; the recorder
subscribes with depth :data:`RECORDER_DEPTH` to absorb bursts):

==================  ==================================  =====  ==========  ======================================================
topic               type                                depth  publisher   field meanings
==================  ==================================  =====  ==========  ======================================================
/ncs/state          sensor_msgs/msg/JointState          100    plant       a *transmission* of ``x_k`` (Algorithm 1 step 1): only at
                                                                           ``k = 0``, at each requested communication step, and
                                                                           again (same ``k``, new seq) when a packet was rejected
                                                                           or timed out. ``name`` = ``x1..xn``, ``position`` = ``x_k``;
                                                                           ``velocity``/``effort`` empty.
/ncs/packet         trajectory_msgs/msg/JointTrajectory 100    controller  the answer to the state of step ``k`` (Algorithm 1 step 4):
                                                                           ``joint_names`` = ``u1..um``; one point per step,
                                                                           ``points[l].effort`` = ``u_{k+l}``, ``time_from_start`` =
                                                                           ``l h``, ``l = 0..l*-1``. The next communication step is
                                                                           ``k + l*`` = ``k + len(points)``.
/ncs/ground_truth   sensor_msgs/msg/JointState          1000   plant       the plant's true state every step (*not* a transmission):
                                                                           ``position`` = ``x_k``, ``effort`` = the input ``u_k``
                                                                           applied from ``k`` to ``k+1`` (empty at the last step).
/ncs/run_info       diagnostic_msgs/msg/DiagnosticArray 10     all nodes   announcements: one status named ``ncs_ltl/<node>``,
                                                                           ``message`` = event (``ready``, ``start``, ``done``),
                                                                           ``values`` = key/value strings (JSON where structured):
                                                                           scenario digest, formula, plan, seed, counters.
==================  ==================================  =====  ==========  ======================================================

The decoders accept any object with the message's attributes, so the same
functions read live rclpy messages and messages decoded from a bag by
``mcap_ros2`` (where ROS is not installed). Validation (:func:`check_packet`,
:func:`check_state`) is a pure function of a decoded message and what the
receiver expects next.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from .. import safeio
from ..errors import NcsLtlError
from ..geometry import TOL, Polytope

TOPIC_STATE = "/ncs/state"
TOPIC_PACKET = "/ncs/packet"
TOPIC_GROUND_TRUTH = "/ncs/ground_truth"
TOPIC_RUN_INFO = "/ncs/run_info"

TYPE_STATE = "sensor_msgs/msg/JointState"
TYPE_PACKET = "trajectory_msgs/msg/JointTrajectory"
TYPE_RUN_INFO = "diagnostic_msgs/msg/DiagnosticArray"


@dataclass(frozen=True)
class TopicSpec:
    """One row of the topic table (see the module docstring)."""

    name: str
    type_name: str
    depth: int
    transient_local: bool
    publisher: str
    meaning: str


TOPICS: dict[str, TopicSpec] = {
    TOPIC_STATE: TopicSpec(TOPIC_STATE, TYPE_STATE, 100, False, "plant", "state transmissions x_k"),
    TOPIC_PACKET: TopicSpec(TOPIC_PACKET, TYPE_PACKET, 100, False, "controller", "input packets u_k..u_{k+l*-1}"),
    TOPIC_GROUND_TRUTH: TopicSpec(TOPIC_GROUND_TRUTH, TYPE_STATE, 1000, False, "plant",
                                  "true state and applied input every step (not a transmission)"),
    TOPIC_RUN_INFO: TopicSpec(TOPIC_RUN_INFO, TYPE_RUN_INFO, 10, True, "all nodes", "node announcements"),
}


#: History depth of the recorder's subscriptions: a reader's depth does not affect matching, and a deep
#: one absorbs bursts that arrive faster than the recorder's Python callbacks take them.
RECORDER_DEPTH = 10000


def qos_profile(topic: str, depth: int | None = None) -> Any:
    """The :class:`rclpy.qos.QoSProfile` of a topic of :data:`TOPICS` (``depth`` overrides the history depth)."""
    # Imported here: this module is also used by the bag reader, where ROS may be absent.
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    spec = TOPICS[topic]
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth or spec.depth, reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if spec.transient_local else DurabilityPolicy.VOLATILE,
    )


def qos_dict(topic: str) -> dict[str, Any]:
    """The offered QoS of a topic as rosbag2 writes it (``offered_qos_profiles`` entries)."""
    spec = TOPICS[topic]
    infinite = {"sec": 9223372036, "nsec": 854775807}  # rmw's "infinite" duration, as rosbag2 prints it
    return {
        "history": "keep_last", "depth": spec.depth, "reliability": "reliable",
        "durability": "transient_local" if spec.transient_local else "volatile",
        "deadline": dict(infinite), "lifespan": dict(infinite), "liveliness": "automatic",
        "liveliness_lease_duration": dict(infinite), "avoid_ros_namespace_conventions": False,
    }


def message_class(type_name: str) -> type:
    """The rclpy message class of ``pkg/msg/Type`` (one of the types of :data:`TOPICS`)."""
    if type_name == TYPE_STATE:
        from sensor_msgs.msg import JointState

        return JointState
    if type_name == TYPE_PACKET:
        from trajectory_msgs.msg import JointTrajectory

        return JointTrajectory
    if type_name == TYPE_RUN_INFO:
        from diagnostic_msgs.msg import DiagnosticArray

        return DiagnosticArray
    raise KeyError(type_name)


# ---------------------------------------------------------------- core types
class MessageError(NcsLtlError, ValueError):
    """A message that cannot be decoded (the reason is one of :data:`REASONS`)."""

    def __init__(self, reason: str, detail: str):
        super().__init__(f"{reason}: {detail}")
        self.reason = reason
        self.detail = detail


#: Why a message is rejected (the counters of the nodes use these keys).
REASONS = ("malformed", "nonfinite", "outside_U", "stale", "duplicate", "future", "seq_back")


@dataclass(frozen=True, eq=False)
class StateMsg:
    """A decoded state (``/ncs/state``) or ground-truth (``/ncs/ground_truth``) message.

    Attributes
    ----------
    k : int
        Time step.
    seq : int
        Sequence number of the publisher on that topic.
    x : ndarray, shape (n,)
        The state ``x_k``.
    u : ndarray, shape (m,) or (0,)
        The input applied at step ``k`` (ground truth only; empty otherwise).
    """

    k: int
    seq: int
    x: np.ndarray
    u: np.ndarray = field(default_factory=lambda: np.zeros(0))


@dataclass(frozen=True, eq=False)
class PacketMsg:
    """A decoded input packet (``/ncs/packet``).

    Attributes
    ----------
    k : int
        Step of the state this packet answers; ``inputs[0]`` is ``u_k``.
    seq : int
        Sequence number of the controller.
    inputs : ndarray, shape (l*, m)
        ``u_k .. u_{k+l*-1}``.
    """

    k: int
    seq: int
    inputs: np.ndarray

    @property
    def l_star(self) -> int:
        return int(self.inputs.shape[0])

    @property
    def next_comm_step(self) -> int:
        return self.k + self.l_star


@dataclass(frozen=True)
class Rejection:
    """Why a message was not accepted; ``reason`` is one of :data:`REASONS`."""

    reason: str
    detail: str

    def __str__(self) -> str:
        return f"{self.reason}: {self.detail}"


# ---------------------------------------------------------------- time and sequence numbers
def step_period_ns(period: float) -> int:
    """The grid of ``header.stamp`` in nanoseconds: ``h`` (or 1 s when the model has no period)."""
    ns = int(round(period * 1e9)) if period > 0 else 1_000_000_000
    if ns <= 0:
        raise MessageError("malformed", f"sampling period {period!r} s is below 1 ns")
    return ns


_SEQ_RE = re.compile(r"^seq=(\d{1,19})$")


def _stamp_of(k: int, period_ns: int) -> tuple[int, int]:
    t = k * period_ns
    return t // 1_000_000_000, t % 1_000_000_000


def _header_k_seq(header: Any, period_ns: int) -> tuple[int, int]:
    try:
        sec, nanosec, frame = int(header.stamp.sec), int(header.stamp.nanosec), str(header.frame_id)
    except (AttributeError, TypeError, ValueError):
        raise MessageError("malformed", "no header with stamp and frame_id") from None
    t = sec * 1_000_000_000 + nanosec
    if t < 0 or t % period_ns:
        raise MessageError("malformed", f"stamp {sec}.{nanosec:09d} s is not a multiple of the period")
    match = _SEQ_RE.match(frame)
    if match is None:
        raise MessageError("malformed", f"frame_id {frame!r} is not 'seq=<n>'")
    return t // period_ns, int(match.group(1))


def _float_array(values: Any, what: str) -> np.ndarray:
    try:
        arr = np.asarray(list(values), dtype=float)
    except (TypeError, ValueError):
        raise MessageError("malformed", f"{what} is not a list of numbers") from None
    return arr


def state_names(n: int) -> list[str]:
    return [f"x{i + 1}" for i in range(n)]


def input_names(m: int) -> list[str]:
    return [f"u{i + 1}" for i in range(m)]


# ---------------------------------------------------------------- encode (rclpy messages)
def state_to_msg(k: int, seq: int, x: np.ndarray, period_ns: int, u: np.ndarray | None = None) -> Any:
    """A ``sensor_msgs/JointState`` for ``x_k`` (``u`` only on the ground-truth topic)."""
    JointState = message_class(TYPE_STATE)
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = _stamp_of(k, period_ns)
    msg.header.frame_id = f"seq={seq}"
    msg.name = state_names(len(x))
    msg.position = [float(v) for v in x]
    if u is not None:
        msg.effort = [float(v) for v in u]
    return msg


def packet_to_msg(k: int, seq: int, inputs: np.ndarray, period_ns: int) -> Any:
    """A ``trajectory_msgs/JointTrajectory`` with one point per step of ``inputs`` (l*, m)."""
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectoryPoint

    JointTrajectory = message_class(TYPE_PACKET)
    msg = JointTrajectory()
    msg.header.stamp.sec, msg.header.stamp.nanosec = _stamp_of(k, period_ns)
    msg.header.frame_id = f"seq={seq}"
    U = np.asarray(inputs, dtype=float)
    msg.joint_names = input_names(U.shape[1])
    points = []
    for l, u in enumerate(U):
        sec, nsec = _stamp_of(l, period_ns)
        points.append(JointTrajectoryPoint(effort=[float(v) for v in u], time_from_start=Duration(sec=sec, nanosec=nsec)))
    msg.points = points
    return msg


def info_to_msg(node: str, event: str, seq: int, values: Mapping[str, Any], k: int = 0, period_ns: int = 1) -> Any:
    """A ``diagnostic_msgs/DiagnosticArray`` announcement; non-string values are JSON-encoded."""
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

    DiagnosticArray = message_class(TYPE_RUN_INFO)
    msg = DiagnosticArray()
    msg.header.stamp.sec, msg.header.stamp.nanosec = _stamp_of(k, period_ns)
    msg.header.frame_id = f"seq={seq}"
    kv = [KeyValue(key=str(key), value=v if isinstance(v, str) else json.dumps(v)) for key, v in values.items()]
    msg.status = [DiagnosticStatus(level=DiagnosticStatus.OK, name=f"ncs_ltl/{node}", message=event,
                                   hardware_id="", values=kv)]
    return msg


# ---------------------------------------------------------------- decode (any object with the fields)
def state_from_msg(msg: Any, period_ns: int, n: int | None = None) -> StateMsg:
    """Decode a JointState; raises :class:`MessageError` (malformed/nonfinite)."""
    k, seq = _header_k_seq(getattr(msg, "header", None), period_ns)
    x = _float_array(getattr(msg, "position", ()), "position")
    u = _float_array(getattr(msg, "effort", ()), "effort")
    if x.ndim != 1 or x.size == 0 or (n is not None and x.size != n):
        raise MessageError("malformed", f"position has {x.size} entries, expected {n}")
    names = list(getattr(msg, "name", ()))
    if names and len(names) != x.size:
        raise MessageError("malformed", f"{len(names)} names for {x.size} positions")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(u))):
        raise MessageError("nonfinite", "state contains NaN or infinite values")
    return StateMsg(k, seq, x, u)


def packet_from_msg(msg: Any, period_ns: int, m: int | None = None) -> PacketMsg:
    """Decode a JointTrajectory; raises :class:`MessageError` (malformed/nonfinite)."""
    k, seq = _header_k_seq(getattr(msg, "header", None), period_ns)
    points = list(getattr(msg, "points", ()))
    if not points:
        raise MessageError("malformed", "packet has no points")
    rows = []
    for l, p in enumerate(points):
        u = _float_array(getattr(p, "effort", ()), f"points[{l}].effort")
        if u.size == 0 or (m is not None and u.size != m) or (rows and u.size != rows[0].size):
            raise MessageError("malformed", f"points[{l}].effort has {u.size} entries, expected {m or rows[0].size}")
        tfs = getattr(p, "time_from_start", None)
        try:
            t = int(tfs.sec) * 1_000_000_000 + int(tfs.nanosec)
        except (AttributeError, TypeError, ValueError):
            raise MessageError("malformed", f"points[{l}] has no time_from_start") from None
        if t != l * period_ns:
            raise MessageError("malformed", f"points[{l}].time_from_start is not {l} periods")
        rows.append(u)
    inputs = np.vstack(rows)
    if not np.all(np.isfinite(inputs)):
        raise MessageError("nonfinite", "inputs contain NaN or infinite values")
    return PacketMsg(k, seq, inputs)


def info_from_msg(msg: Any) -> tuple[str, str, dict[str, Any]]:
    """``(node, event, values)`` of a run-info message (values JSON-decoded where they are JSON)."""
    status = list(getattr(msg, "status", ()))
    if len(status) != 1 or not str(status[0].name).startswith("ncs_ltl/"):
        raise MessageError("malformed", "run_info must have one status named ncs_ltl/<node>")
    values: dict[str, Any] = {}
    for kv in status[0].values:
        try:  # bounded and strict (no NaN, no 10,000-deep nesting): the values come off the wire
            values[str(kv.key)] = safeio.parse_json(str(kv.value), where=str(kv.key), error=_NotJson)
        except _NotJson:
            values[str(kv.key)] = str(kv.value)
    return str(status[0].name)[len("ncs_ltl/"):], str(status[0].message), values


class _NotJson(NcsLtlError):
    """A run-info value that is not (bounded, finite) JSON: it is kept as text."""


# ---------------------------------------------------------------- validation (pure)
@dataclass(frozen=True)
class PacketExpectation:
    """What the plant will accept next.

    Attributes
    ----------
    waiting_k : int or None
        The step whose state the plant sent and for which it awaits a packet
        (None while it is applying inputs it already has).
    last_k : int or None
        Step of the last packet accepted.
    last_seq : int or None
        Sequence number of the last packet accepted.
    m : int
        Input dimension.
    U : Polytope
        Input set; every input must lie in it (tolerance :data:`~ncs_ltl.geometry.TOL`).
    horizon : int
        Most inputs a packet may carry (``l* <= H``).
    """

    waiting_k: int | None
    last_k: int | None
    last_seq: int | None
    m: int
    U: Polytope
    horizon: int


def check_packet(msg: Any, expect: PacketExpectation, period_ns: int) -> PacketMsg | Rejection:
    """Decode and validate a packet at the plant; nothing rejected here is ever applied.

    The order of the checks: structure (malformed), values (nonfinite), the
    input set (outside_U), the step against what the plant waits for (stale,
    duplicate, future), then the sequence number (seq_back).
    """
    try:
        pkt = packet_from_msg(msg, period_ns, expect.m)
    except MessageError as exc:
        return Rejection(exc.reason, exc.detail)
    if pkt.l_star > expect.horizon:
        return Rejection("malformed", f"{pkt.l_star} inputs, more than the horizon {expect.horizon}")
    outside = np.any(pkt.inputs @ expect.U.H.T > expect.U.b + TOL, axis=1)
    if np.any(outside):
        return Rejection("outside_U", f"input for step {pkt.k + int(np.argmax(outside))} is outside U")
    if expect.last_k is not None and pkt.k == expect.last_k:
        return Rejection("duplicate", f"packet for step {pkt.k} was already applied")
    if expect.waiting_k is None:
        if expect.last_k is not None and pkt.k < expect.last_k:
            return Rejection("stale", f"packet for step {pkt.k}, the last applied was for {expect.last_k}")
        return Rejection("future", f"packet for step {pkt.k}, the plant has not sent that state")
    if pkt.k < expect.waiting_k:
        return Rejection("stale", f"packet for step {pkt.k}, the plant waits for {expect.waiting_k}")
    if pkt.k > expect.waiting_k:
        return Rejection("future", f"packet for step {pkt.k}, the plant waits for {expect.waiting_k}")
    if expect.last_seq is not None and pkt.seq <= expect.last_seq:
        return Rejection("seq_back", f"sequence number {pkt.seq} after {expect.last_seq}")
    return pkt


@dataclass(frozen=True)
class StateExpectation:
    """What the controller will answer next.

    Attributes
    ----------
    last_k : int or None
        Step of the last state answered (None before k = 0).
    last_seq : int or None
        Its sequence number.
    next_comm_step : int or None
        The step the last packet asked the plant to send its state at.
    n : int
        State dimension.
    """

    last_k: int | None
    last_seq: int | None
    next_comm_step: int | None
    n: int
    resume: bool = False
    any_later: bool = False


def check_state(msg: Any, expect: StateExpectation, period_ns: int) -> StateMsg | Rejection:
    """Decode and validate a state at the controller.

    Accepted: the first state at ``k = 0`` (at any step when ``resume``: a
    controller restarted mid-run); the state at the requested
    ``next_comm_step`` (any later step when ``any_later``: a plant in real
    time that ran a step without its late packet resynchronises with the state
    it has then); and a resend
    of the last state (same ``k``, a newer sequence number: the plant did not
    get or rejected the packet), which is answered again with the same packet.
    """
    try:
        st = state_from_msg(msg, period_ns, expect.n)
    except MessageError as exc:
        return Rejection(exc.reason, exc.detail)
    if expect.last_seq is not None and st.seq <= expect.last_seq:
        if st.seq == expect.last_seq and st.k == expect.last_k:
            return Rejection("duplicate", f"state of step {st.k} with sequence number {st.seq} seen twice")
        return Rejection("seq_back", f"sequence number {st.seq} after {expect.last_seq}")
    if expect.last_k is None:
        if st.k != 0 and not expect.resume:
            return Rejection("future", f"first state is for step {st.k}, expected 0")
        return st
    if st.k < expect.last_k:
        return Rejection("stale", f"state of step {st.k}, the last answered was {expect.last_k}")
    if st.k == expect.last_k or st.k == expect.next_comm_step or expect.any_later:
        return st
    return Rejection("future", f"state of step {st.k}, the controller asked for {expect.next_comm_step}")


def counters_template() -> dict[str, int]:
    """A zeroed rejection counter per reason."""
    return {r: 0 for r in REASONS}
