# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The wire format of the networked system: topics, QoS, the run binding, message conversions, validation.

Only ``common_interfaces`` types are used (this package has no ``.msg`` files),
plus ``rosgraph_msgs/Clock``. Topic names are relative, so that ``-r __ns:=/robot1``
moves a whole system to ``/robot1/ncs/...`` (the recorder records the resolved
names). Every message says which step it belongs to and which run it is part of:

- ``header.stamp`` is the step's ROS time ``t_k = k h`` (``h`` = the scenario's
  sampling period, 1 s for a discrete model without one). The plant is the
  simulator: it publishes ``clock`` (``/clock`` in the root namespace) with
  ``t_k``, and the other nodes follow it with ``use_sim_time``, so the stamps are
  ROS time and ``k = stamp / h`` exactly (a stamp off that grid is malformed).
- ``header.frame_id`` is ``map``: the state and the inputs are vectors in the
  workspace frame.
- **The run binding** is the prefix of every name in ``name``/``joint_names``,
  the way a robot's name prefixes its joints (``robot1/joint1``):
  ``run_<R>/plant_<P>/x1`` on the plant's messages (R = the plant's run id, P =
  the plant process instance, new after a resume) and ``run_<R>/ctl_<C>/u1`` on
  packets (C = the controller instance the plant paired with). A receiver
  applies only messages of its own run (and, at the plant, of the controller
  it paired with); everything else is *foreign*: refused, counted per source
  (:func:`source_of`), recorded as it came, never counted as the run's traffic.
- **Authentication** (optional, for domains that are not trusted): with a shared
  key the prefix ends in ``hmac_<n>_<64 hex>/``: the sender's message count ``n``
  and an HMAC-SHA256 (:mod:`hmac`) over the kind of message, the binding, ``n``,
  the stamp and the payload's float64 bytes (:func:`tag`); announcements carry
  one in the value ``hmac``. Without the key a tagged message cannot be forged,
  and an untagged one is not applied; a replayed one (its ``n`` not above the
  sender's last) is refused as ``replayed``.
- The sequence number is otherwise the one DDS gives every sample (rmw's
  ``publication_sequence_number``); the recorder stores it as the MCAP message's
  ``sequence``. Nothing in the protocol needs more: the controller is a pure
  function of ``(k, x_k)``, so a resend (same ``k``) is answered with the same
  packet (and, without a key, a replayed message is indistinguishable from a resend).

Topics (all RELIABLE, KEEP_LAST with the depth given, offered TRANSIENT_LOCAL:
a subscriber that matches a writer late, such as the recorder and a restarted
controller's packet writer, still gets the writer's recent history; the plant
and the controller subscribe VOLATILE and see only what is new; ``clock`` is
BEST_EFFORT depth 1, as ``rosgraph_msgs/Clock`` publishers are):

===================  ==================================  =====  ==========  ===========================================
topic (relative)     type                                depth  publisher   field meanings
===================  ==================================  =====  ==========  ===========================================
``ncs/state``        sensor_msgs/msg/JointState          1000   plant       a *transmission* of ``x_k`` (Algorithm 1
                                                                            step 1): only at ``k = 0``, at each
                                                                            requested communication step, and again
                                                                            (same ``k``) when a packet was rejected or
                                                                            timed out. ``name`` =
                                                                            ``run_R/plant_P/x1..xn``, ``position`` =
                                                                            ``x_k``.
``ncs/packet``       trajectory_msgs/msg/JointTrajectory 1000   controller  the answer to the state of step ``k``
                                                                            (Algorithm 1 step 4): ``joint_names`` =
                                                                            ``run_R/ctl_C/u1..um``; one point per step,
                                                                            ``points[l].effort`` = ``u_{k+l}``,
                                                                            ``time_from_start`` = ``l h``, ``l =
                                                                            0..l*-1``; the next communication step is
                                                                            ``k + l*`` = ``k + len(points)``.
``ncs/ground_truth`` sensor_msgs/msg/JointState          1000   plant       the true state every step (*not* a
                                                                            transmission): ``position`` = ``x_k``,
                                                                            ``effort`` = the input ``u_k`` applied from
                                                                            ``k`` to ``k+1`` (empty at the last step);
                                                                            names as on ``ncs/state``.
``ncs/run_info``     diagnostic_msgs/msg/DiagnosticArray 100    all nodes   announcements: one status named
                                                                            ``ncs_ltl/<node>``, ``message`` = event,
                                                                            ``hardware_id`` = the node's instance,
                                                                            ``values`` = key/value strings (each value
                                                                            JSON): ``run_id``, digests, formula, plan,
                                                                            counters. The plant's heartbeat (``alive``)
                                                                            comes from a second writer of depth 1.
``clock``            rosgraph_msgs/msg/Clock             1      plant       ``t_k``, at every step and with each
                                                                            heartbeat.
===================  ==================================  =====  ==========  ===========================================

The decoders accept any object with the message's attributes, so the same
functions read live rclpy messages and messages decoded from a bag by
``mcap_ros2`` (where ROS is not installed). Validation (:func:`check_packet`,
:func:`check_state`) is a pure function of a decoded message and what the
receiver expects next.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import re
import secrets
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from .. import safeio
from ..errors import NcsLtlError
from ..geometry import TOL, Polytope

TOPIC_STATE = "ncs/state"
TOPIC_PACKET = "ncs/packet"
TOPIC_GROUND_TRUTH = "ncs/ground_truth"
TOPIC_RUN_INFO = "ncs/run_info"
TOPIC_CLOCK = "clock"

TYPE_STATE = "sensor_msgs/msg/JointState"
TYPE_PACKET = "trajectory_msgs/msg/JointTrajectory"
TYPE_RUN_INFO = "diagnostic_msgs/msg/DiagnosticArray"
TYPE_CLOCK = "rosgraph_msgs/msg/Clock"

#: The frame of every state and input vector.
FRAME_ID = "map"


@dataclass(frozen=True)
class TopicSpec:
    """One row of the topic table (see the module docstring)."""

    name: str
    type_name: str
    depth: int
    publisher: str
    meaning: str


TOPICS: dict[str, TopicSpec] = {
    TOPIC_STATE: TopicSpec(TOPIC_STATE, TYPE_STATE, 1000, "plant", "state transmissions x_k"),
    TOPIC_PACKET: TopicSpec(TOPIC_PACKET, TYPE_PACKET, 1000, "controller", "input packets u_k..u_{k+l*-1}"),
    TOPIC_GROUND_TRUTH: TopicSpec(TOPIC_GROUND_TRUTH, TYPE_STATE, 1000, "plant",
                                  "true state and applied input every step (not a transmission)"),
    TOPIC_RUN_INFO: TopicSpec(TOPIC_RUN_INFO, TYPE_RUN_INFO, 100, "all nodes", "node announcements"),
}

#: History depth of the recorder's subscriptions (a deep reader absorbs bursts its callbacks lag behind).
RECORDER_DEPTH = 10000


def role_of(topic: str) -> str | None:
    """Which topic of :data:`TOPICS` a resolved bag topic is (``/robot1/ncs/state`` -> ``ncs/state``)."""
    for name in TOPICS:
        if topic == name or topic.endswith("/" + name):
            return name
    return None


def qos_profile(topic: str, depth: int | None = None, history: bool = False) -> Any:
    """The :class:`rclpy.qos.QoSProfile` of a topic of :data:`TOPICS` (or ``clock``).

    Writers offer TRANSIENT_LOCAL; a reader asks for it only with ``history``
    (the recorder, and every ``ncs/run_info`` reader), otherwise VOLATILE.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    if topic == TOPIC_CLOCK:
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                          durability=DurabilityPolicy.VOLATILE)
    spec = TOPICS[topic]
    durable = history or topic == TOPIC_RUN_INFO
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth or spec.depth, reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if durable else DurabilityPolicy.VOLATILE,
    )


def writer_qos(topic: str, depth: int | None = None) -> Any:
    """The QoS a writer of the topic offers (TRANSIENT_LOCAL)."""
    return qos_profile(topic, depth, history=True)


def qos_dict(topic: str) -> dict[str, Any]:
    """The offered QoS of a topic as rosbag2 writes it (``offered_qos_profiles`` entries)."""
    spec = TOPICS[topic]
    infinite = {"sec": 9223372036, "nsec": 854775807}  # rmw's "infinite" duration, as rosbag2 prints it
    return {
        "history": "keep_last", "depth": spec.depth, "reliability": "reliable", "durability": "transient_local",
        "deadline": dict(infinite), "lifespan": dict(infinite), "liveliness": "automatic",
        "liveliness_lease_duration": dict(infinite), "avoid_ros_namespace_conventions": False,
    }


def message_class(type_name: str) -> type:
    """The rclpy message class of ``pkg/msg/Type`` (one of the types of :data:`TOPICS`, or Clock)."""
    if type_name == TYPE_STATE:
        from sensor_msgs.msg import JointState

        return JointState
    if type_name == TYPE_PACKET:
        from trajectory_msgs.msg import JointTrajectory

        return JointTrajectory
    if type_name == TYPE_RUN_INFO:
        from diagnostic_msgs.msg import DiagnosticArray

        return DiagnosticArray
    if type_name == TYPE_CLOCK:
        from rosgraph_msgs.msg import Clock

        return Clock
    raise KeyError(type_name)


# ---------------------------------------------------------------- core types
class MessageError(NcsLtlError, ValueError):
    """A message that cannot be decoded (the reason is one of :data:`REASONS`)."""

    def __init__(self, reason: str, detail: str):
        super().__init__(f"{reason}: {detail}")
        self.reason = reason
        self.detail = detail


#: Why a message of the run itself is rejected (the counters of the nodes use these keys).
REASONS = ("malformed", "nonfinite", "outside_U", "stale", "duplicate", "future")

_ID = r"[0-9a-f]{16}"
_TAG = r"[0-9a-f]{64}"
_PREFIX_RE = re.compile(rf"^run_({_ID})/(?:plant_({_ID})/|ctl_({_ID})/)(?:hmac_(\d{{1,19}})_({_TAG})/)?$")


def new_id() -> str:
    """A fresh run or instance id (16 hex digits, 64 random bits)."""
    return secrets.token_hex(8)


@dataclass(frozen=True)
class Binding:
    """Whose a message is: the plant's run, and the plant instance or the controller instance.

    Attributes
    ----------
    run : str
        The plant's run id (kept across a resume).
    plant : str
        The plant instance (state and ground-truth messages; '' on packets).
    controller : str
        The controller instance (packets; '' on the plant's messages).
    tag : str
        The HMAC-SHA256 tag in hex, '' when the run is not authenticated.
    count : int
        The sender's message count on the topic, covered by the tag (0 when not authenticated).
    """

    run: str
    plant: str = ""
    controller: str = ""
    tag: str = ""
    count: int = 0

    def prefix(self) -> str:
        who = f"plant_{self.plant}/" if self.plant else f"ctl_{self.controller}/"
        return f"run_{self.run}/{who}" + (f"hmac_{self.count}_{self.tag}/" if self.tag else "")

    @property
    def source(self) -> str:
        """The source this message counts under when it is foreign (no tag)."""
        return f"run {self.run} " + (f"plant {self.plant}" if self.plant else f"controller {self.controller}")

    def with_tag(self, tag: str, count: int | None = None) -> "Binding":
        return Binding(self.run, self.plant, self.controller, tag, self.count if count is None else count)

    @property
    def sender(self) -> str:
        return self.plant or self.controller


#: The source of a message with no binding (or no readable header).
UNBOUND = "unbound (no run binding)"


def parse_names(names: Sequence[str], base: str) -> tuple[Binding | None, int]:
    """The binding of ``run_R/<who>/[hmac_T/]<base>1..<base>N`` names, and N; (None, N) when there is none."""
    names = [str(n) for n in names]
    if not names:
        return None, 0
    prefix = names[0][: len(names[0]) - len(f"{base}1")] if names[0].endswith(f"{base}1") else None
    if prefix is None or names != [f"{prefix}{base}{i + 1}" for i in range(len(names))]:
        return None, len(names)
    m = _PREFIX_RE.match(prefix)
    if m is None:
        return None, len(names)
    return Binding(m.group(1), m.group(2) or "", m.group(3) or "", m.group(5) or "", int(m.group(4) or 0)), len(names)


def read_key_file(path: str) -> bytes:
    """The shared key of a key file (its content, surrounding white space removed; at least 16 bytes)."""
    from pathlib import Path

    from .params import NodeParameterError

    p = Path(path).expanduser()
    try:
        if not p.is_file():
            raise NodeParameterError(f"parameter 'key_file': {p}: no such file")
        if p.stat().st_size > 4096:
            raise NodeParameterError(f"parameter 'key_file': {p}: more than 4096 bytes: not a key file")
        key = p.read_bytes().strip()
    except OSError as exc:
        raise NodeParameterError(f"parameter 'key_file': {p}: cannot read it ({exc.strerror})") from None
    if len(key) < 16:
        raise NodeParameterError(f"parameter 'key_file': {p}: the key has {len(key)} bytes, at least 16 are needed")
    return key


def tag(key: bytes, kind: str, binding: Binding, stamp_ns: int, *arrays: np.ndarray) -> str:
    """HMAC-SHA256 (hex) of a message: its kind, binding, stamp and payload (float64, little endian, with shapes)."""
    h = hmac.new(key, digestmod=hashlib.sha256)
    h.update(f"ncs_ltl/1|{kind}|{binding.run}|{binding.plant}|{binding.controller}|{binding.count}|"
             f"{int(stamp_ns)}".encode())
    for a in arrays:
        arr = np.ascontiguousarray(np.asarray(a, dtype="<f8"))
        h.update(f"|{arr.shape}|".encode())
        h.update(arr.tobytes())
    return h.hexdigest()


def tag_ok(key: bytes, kind: str, msg: Any) -> bool:
    """Whether a state, ground-truth or packet message carries a valid tag for ``key`` (its kind given)."""
    binding = binding_of(msg)
    if binding is None or not binding.tag:
        return False
    try:
        stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        if kind == "packet":
            arrays: tuple = (np.array([list(p.effort) for p in msg.points], dtype=float),)
        else:
            arrays = (np.asarray(list(msg.position), dtype=float), np.asarray(list(msg.effort), dtype=float))
    except (AttributeError, TypeError, ValueError):
        return False
    return hmac.compare_digest(binding.tag, tag(key, kind, binding.with_tag(""), stamp, *arrays))


@dataclass(frozen=True, eq=False)
class StateMsg:
    """A decoded state (``ncs/state``) or ground-truth (``ncs/ground_truth``) message.

    Attributes
    ----------
    k : int
        Time step.
    x : ndarray, shape (n,)
        The state ``x_k``.
    u : ndarray, shape (m,) or (0,)
        The input applied at step ``k`` (ground truth only; empty otherwise).
    binding : Binding or None
        Whose message it is (None: no binding).
    seq : int
        The DDS sequence number of the sample (from the message info or the bag; 0 when unknown).
    """

    k: int
    x: np.ndarray
    u: np.ndarray = field(default_factory=lambda: np.zeros(0))
    binding: Binding | None = None
    seq: int = 0


@dataclass(frozen=True, eq=False)
class PacketMsg:
    """A decoded input packet (``ncs/packet``).

    Attributes
    ----------
    k : int
        Step of the state this packet answers; ``inputs[0]`` is ``u_k``.
    inputs : ndarray, shape (l*, m)
        ``u_k .. u_{k+l*-1}``.
    binding : Binding or None
    seq : int
        The DDS sequence number of the sample (0 when unknown).
    """

    k: int
    inputs: np.ndarray
    binding: Binding | None = None
    seq: int = 0

    @property
    def l_star(self) -> int:
        return int(self.inputs.shape[0])

    @property
    def next_comm_step(self) -> int:
        return self.k + self.l_star


@dataclass(frozen=True)
class Rejection:
    """Why a message of the run was not accepted; ``reason`` is one of :data:`REASONS`."""

    reason: str
    detail: str

    def __str__(self) -> str:
        return f"{self.reason}: {self.detail}"


@dataclass(frozen=True)
class Foreign:
    """A message that is not the run's own (or fails its authentication): refused and counted under ``source``."""

    source: str
    detail: str = ""

    def __str__(self) -> str:
        return f"foreign ({self.source})" + (f": {self.detail}" if self.detail else "")


def source_of(binding: Binding | None, bad_tag: bool = False) -> str:
    if binding is None:
        return UNBOUND
    return binding.source + (" (bad or missing tag)" if bad_tag else "")


class SourceCounts(dict):
    """Foreign messages per source; at most :attr:`LIMIT` sources are told apart (a flood cannot grow it)."""

    LIMIT = 64

    def add(self, source: str, n: int = 1) -> None:
        if source not in self and len(self) >= self.LIMIT:
            source = "other sources"
        self[source] = self.get(source, 0) + n


# ---------------------------------------------------------------- time
def step_period_ns(period: float) -> int:
    """The grid of ``header.stamp`` in nanoseconds: ``h`` (or 1 s when the model has no period)."""
    ns = int(round(period * 1e9)) if period > 0 else 1_000_000_000
    if ns <= 0:
        raise MessageError("malformed", f"sampling period {period!r} s is below 1 ns")
    return ns


def stamp_of(t_ns: int) -> tuple[int, int]:
    return t_ns // 1_000_000_000, t_ns % 1_000_000_000


def _header_k(header: Any, period_ns: int) -> int:
    try:
        sec, nanosec = int(header.stamp.sec), int(header.stamp.nanosec)
    except (AttributeError, TypeError, ValueError):
        raise MessageError("malformed", "no header with a stamp") from None
    t = sec * 1_000_000_000 + nanosec
    if t < 0 or t % period_ns:
        raise MessageError("malformed", f"stamp {sec}.{nanosec:09d} s is not a multiple of the period")
    return t // period_ns


def _float_array(values: Any, what: str) -> np.ndarray:
    try:
        arr = np.asarray(list(values), dtype=float)
    except (TypeError, ValueError):
        raise MessageError("malformed", f"{what} is not a list of numbers") from None
    return arr


def state_names(n: int, binding: Binding | None = None) -> list[str]:
    prefix = binding.prefix() if binding is not None else ""
    return [f"{prefix}x{i + 1}" for i in range(n)]


def input_names(m: int, binding: Binding | None = None) -> list[str]:
    prefix = binding.prefix() if binding is not None else ""
    return [f"{prefix}u{i + 1}" for i in range(m)]


# ---------------------------------------------------------------- encode (rclpy messages)
def state_to_msg(k: int, x: np.ndarray, period_ns: int, binding: Binding, key: bytes | None = None,
                 u: np.ndarray | None = None, kind: str | None = None, count: int = 0) -> Any:
    """A ``sensor_msgs/JointState`` for ``x_k``, bound and maybe tagged.

    ``u`` (the input applied) only on the ground-truth topic; ``kind`` (``state`` or
    ``ground_truth``, what the tag covers) defaults to ``ground_truth`` when ``u`` is given;
    ``count`` is the sender's message count on the topic (tagged messages only).
    """
    JointState = message_class(TYPE_STATE)
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp_of(k * period_ns)
    msg.header.frame_id = FRAME_ID
    xv = np.asarray(x, dtype=float)
    uv = np.zeros(0) if u is None else np.asarray(u, dtype=float)
    if key is not None:
        kind = kind or ("ground_truth" if u is not None else "state")
        counted = binding.with_tag("", count)
        binding = counted.with_tag(tag(key, kind, counted, k * period_ns, xv, uv))
    msg.name = state_names(xv.size, binding)
    msg.position = [float(v) for v in xv]
    if u is not None:
        msg.effort = [float(v) for v in uv]
    return msg


def packet_to_msg(k: int, inputs: np.ndarray, period_ns: int, binding: Binding, key: bytes | None = None,
                  count: int = 0) -> Any:
    """A ``trajectory_msgs/JointTrajectory`` with one point per step of ``inputs`` (l*, m), bound and maybe tagged."""
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectoryPoint

    JointTrajectory = message_class(TYPE_PACKET)
    msg = JointTrajectory()
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp_of(k * period_ns)
    msg.header.frame_id = FRAME_ID
    U = np.asarray(inputs, dtype=float)
    if key is not None:
        counted = binding.with_tag("", count)
        binding = counted.with_tag(tag(key, "packet", counted, k * period_ns, U))
    msg.joint_names = input_names(U.shape[1], binding)
    points = []
    for l, u in enumerate(U):
        sec, nsec = stamp_of(l * period_ns)
        points.append(JointTrajectoryPoint(effort=[float(v) for v in u],
                                           time_from_start=Duration(sec=sec, nanosec=nsec)))
    msg.points = points
    return msg


def _info_tag(key: bytes, node: str, event: str, instance: str, pairs: Iterable[tuple[str, str]]) -> str:
    h = hmac.new(key, digestmod=hashlib.sha256)
    h.update(f"ncs_ltl/1|info|{node}|{event}|{instance}".encode())
    for k_, v in pairs:
        h.update(b"\x00" + k_.encode() + b"\x00" + v.encode())
    return h.hexdigest()


def info_to_msg(node: str, event: str, values: Mapping[str, Any], stamp_ns: int = 0, instance: str = "",
                key: bytes | None = None) -> Any:
    """A ``diagnostic_msgs/DiagnosticArray`` announcement, tagged with a key.

    Every value is JSON-encoded (a run id of digits stays a string).
    """
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

    DiagnosticArray = message_class(TYPE_RUN_INFO)
    msg = DiagnosticArray()
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp_of(max(0, int(stamp_ns)))
    msg.header.frame_id = ""
    pairs = [(str(k_), json.dumps(v)) for k_, v in values.items() if k_ != "hmac"]
    if key is not None:
        pairs.append(("hmac", json.dumps(_info_tag(key, node, event, instance, pairs))))
    msg.status = [DiagnosticStatus(level=DiagnosticStatus.OK, name=f"ncs_ltl/{node}", message=event,
                                   hardware_id=instance, values=[KeyValue(key=k_, value=v) for k_, v in pairs])]
    return msg


# ---------------------------------------------------------------- decode (any object with the fields)
def state_from_msg(msg: Any, period_ns: int, n: int | None = None) -> StateMsg:
    """Decode a JointState; raises :class:`MessageError` (malformed/nonfinite). ``binding`` is None when unbound."""
    k = _header_k(getattr(msg, "header", None), period_ns)
    x = _float_array(getattr(msg, "position", ()), "position")
    u = _float_array(getattr(msg, "effort", ()), "effort")
    binding, count = parse_names(getattr(msg, "name", ()), "x")
    if x.ndim != 1 or x.size == 0 or (n is not None and x.size != n):
        raise MessageError("malformed", f"position has {x.size} entries, expected {n}")
    if count != x.size:
        raise MessageError("malformed", f"{count} names for {x.size} positions")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(u))):
        raise MessageError("nonfinite", "state contains NaN or infinite values")
    return StateMsg(k, x, u, binding)


def packet_from_msg(msg: Any, period_ns: int, m: int | None = None) -> PacketMsg:
    """Decode a JointTrajectory; raises :class:`MessageError` (malformed/nonfinite).

    ``binding`` is None when unbound.
    """
    k = _header_k(getattr(msg, "header", None), period_ns)
    binding, count = parse_names(getattr(msg, "joint_names", ()), "u")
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
    if count != inputs.shape[1]:
        raise MessageError("malformed", f"{count} joint names for {inputs.shape[1]} inputs")
    if not np.all(np.isfinite(inputs)):
        raise MessageError("nonfinite", "inputs contain NaN or infinite values")
    return PacketMsg(k, inputs, binding)


def binding_of(msg: Any) -> Binding | None:
    """The binding of a state, ground-truth or packet message, without decoding the rest (None if unbound)."""
    names = getattr(msg, "joint_names", None)
    if names is not None:
        return parse_names(names, "u")[0]
    return parse_names(getattr(msg, "name", ()), "x")[0]


def info_from_msg(msg: Any) -> tuple[str, str, dict[str, Any]]:
    """``(node, event, values)`` of a run-info message (values JSON-decoded; a value that is not JSON is kept as text).

    ``values["instance"]`` is the status's ``hardware_id`` unless the values give one.
    """
    status = list(getattr(msg, "status", ()))
    if len(status) != 1 or not str(status[0].name).startswith("ncs_ltl/"):
        raise MessageError("malformed", "run_info must have one status named ncs_ltl/<node>")
    values: dict[str, Any] = {}
    for kv in status[0].values:
        try:  # bounded and strict (no NaN, no 10,000-deep nesting): the values come off the wire
            values[str(kv.key)] = safeio.parse_json(str(kv.value), where=str(kv.key), error=_NotJson)
        except _NotJson:
            values[str(kv.key)] = str(kv.value)
    values.setdefault("instance", str(getattr(status[0], "hardware_id", "")))
    return str(status[0].name)[len("ncs_ltl/"):], str(status[0].message), values


class _NotJson(NcsLtlError):
    """A run-info value that is not (bounded, finite) JSON: it is kept as text."""


def info_authentic(msg: Any, key: bytes) -> bool:
    """Whether a run-info message carries a valid HMAC for ``key``."""
    try:
        st = list(msg.status)[0]
        pairs = [(str(kv.key), str(kv.value)) for kv in st.values]
    except (AttributeError, IndexError, TypeError):
        return False
    given = [v for k_, v in pairs if k_ == "hmac"]
    if len(given) != 1 or pairs[-1][0] != "hmac":
        return False
    node = str(st.name)[len("ncs_ltl/"):]
    want = json.dumps(_info_tag(key, node, str(st.message), str(st.hardware_id), pairs[:-1]))
    return hmac.compare_digest(given[0], want)


def info_run(values: Mapping[str, Any]) -> str:
    """The run id an announcement is about ('' when none)."""
    run = values.get("run_id", "")
    return run if isinstance(run, str) else ""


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
    m : int
        Input dimension.
    U : Polytope
        Input set; every input must lie in it (tolerance :data:`~ncs_ltl.geometry.TOL`).
    horizon : int
        Most inputs a packet may carry (``l* <= H``).
    run : str
        The plant's run id.
    controller : str
        The controller instance the plant is paired with ('' = none yet: every packet is foreign).
    key : bytes or None
        The shared key: packets must carry a valid tag.
    last_count : int or None
        The message count of the last packet accepted from the paired controller (tagged runs: a packet
        whose count is not above it is a replay, refused).
    """

    waiting_k: int | None
    last_k: int | None
    m: int
    U: Polytope
    horizon: int
    run: str = ""
    controller: str = ""
    key: bytes | None = None
    last_count: int | None = None


def _foreign(binding: Binding | None, run: str, who: str, expected: str | frozenset) -> Foreign | None:
    if binding is None:
        return Foreign(UNBOUND)
    if binding.run != run:
        return Foreign(binding.source, f"another run (this is run {run})")
    if who == "controller" and binding.controller != expected:
        return Foreign(binding.source, f"not the paired controller {expected or '(none yet)'}")
    if who == "plant" and (not binding.plant or (expected and binding.plant not in expected)):
        return Foreign(binding.source, "not a plant instance that announced itself for the run")
    return None


def check_packet(msg: Any, expect: PacketExpectation, period_ns: int) -> PacketMsg | Rejection | Foreign:
    """Decode and validate a packet at the plant; nothing rejected or foreign here is ever applied.

    The order of the checks: the binding (another run, another controller, no
    binding: :class:`Foreign`), the tag when the run is authenticated (a bad or
    missing one: :class:`Foreign`), the structure (malformed), values (nonfinite),
    the input set (outside_U), then the step against what the plant waits for
    (stale, duplicate, future).
    """
    binding = binding_of(msg)
    foreign = _foreign(binding, expect.run, "controller", expect.controller)
    if foreign is not None:
        return foreign
    assert binding is not None
    try:
        pkt = packet_from_msg(msg, period_ns, expect.m)
    except MessageError as exc:
        if expect.key is not None:
            return Foreign(source_of(binding, bad_tag=True), exc.detail)
        return Rejection(exc.reason, exc.detail)
    if expect.key is not None and not tag_ok(expect.key, "packet", msg):
        return Foreign(source_of(binding, bad_tag=True))
    if expect.key is not None and expect.last_count is not None and binding.count <= expect.last_count:
        return Foreign(binding.source + " (replayed)", f"message {binding.count} after {expect.last_count}")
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
    return pkt


@dataclass(frozen=True)
class StateExpectation:
    """What the controller will answer next.

    Attributes
    ----------
    last_k : int or None
        Step of the last state answered (None before the first).
    next_comm_step : int or None
        The step the last packet asked the plant to send its state at.
    n : int
        State dimension.
    resume : bool
        Accept a first state at any step (a restarted controller, or a resumed plant).
    any_later : bool
        Accept any later step (a plant in real time that held a late packet's input).
    run : str
        The run the controller is paired with ('' = none yet: every state is foreign).
    key : bytes or None
        The shared key: states must carry a valid tag.
    plants : frozenset of str
        The plant instances that announced themselves for the run (empty = any instance of the run).
    last_counts : mapping
        Plant instance -> the message count of its last state accepted (tagged runs: replays are refused).
    """

    last_k: int | None
    next_comm_step: int | None
    n: int
    resume: bool = False
    any_later: bool = False
    run: str = ""
    key: bytes | None = None
    plants: frozenset = frozenset()
    last_counts: Mapping[str, int] = field(default_factory=dict)


def check_state(msg: Any, expect: StateExpectation, period_ns: int) -> StateMsg | Rejection | Foreign:
    """Decode and validate a state at the controller.

    Foreign (another run, no binding, a bad tag) comes first. Accepted: the
    first state at ``k = 0`` (at any step when ``resume``); the state at the
    requested ``next_comm_step`` (any later step when ``any_later``); and a resend
    of the last state (same ``k``), which is answered again with the same packet.
    """
    binding = binding_of(msg)
    foreign = _foreign(binding, expect.run, "plant", expect.plants)
    if foreign is not None:
        return foreign
    assert binding is not None
    try:
        st = state_from_msg(msg, period_ns, expect.n)
    except MessageError as exc:
        if expect.key is not None:
            return Foreign(source_of(binding, bad_tag=True), exc.detail)
        return Rejection(exc.reason, exc.detail)
    if expect.key is not None and not tag_ok(expect.key, "state", msg):
        return Foreign(source_of(binding, bad_tag=True))
    last = expect.last_counts.get(binding.plant)
    if expect.key is not None and last is not None and binding.count <= last:
        return Foreign(binding.source + " (replayed)", f"message {binding.count} after {last}")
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
