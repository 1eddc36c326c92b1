# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""An offline run, live in Foxglove without ROS: foxglove-sdk's WebSocket server, and the same bag.

:func:`stream_run` plays a closed-loop run of :func:`ncs_ltl.simulation.simulate`
step by step, at the scenario's rate (or faster), as the networked nodes
publish it: the scene (``ncs/scene``), the run's visualisation topics
(:class:`ncs_ltl.ros.viz.RunEvents`) and the traffic (``ncs/state`` at each
transmission, ``ncs/packet`` with its inputs, ``ncs/ground_truth`` every step).
Every message is encoded once to CDR with its ROS 2 ``ros2msg`` schema
(:func:`ncs_ltl.ros.viz.encode`) and the same bytes go to

- a bag (:class:`ncs_ltl.ros.bag.BagWriter`: rosbag2 layout, one MCAP), with the
  abstraction attached so that the figure can be drawn from it; and
- foxglove-sdk's WebSocket server (channels with ``ros2msg`` schemas and ``cdr``
  messages), when a port is given.

The WebSocket protocol has no latching, so the transient-local topics (the
scene, the path, the trajectory chunks and the transmission markers) are kept
and logged again whenever a client subscribes to them, as a late DDS reader
of a transient-local writer would get them. Neither rclpy nor a ROS
installation is needed: only the ``.msg`` definitions (``share/`` of the ROS 2
message wheels), for the schemas.

The run itself is the offline one, computed first (it takes well under a
second); the stream then replays it at ``rate`` times real time (``rate`` 0: as
fast as the encoding goes).
"""

from __future__ import annotations

import json
import threading
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from ..errors import NcsLtlError
from ..scene import TubeTracker, build_scene
from . import viz as V
from .bag import BagWriter, message_definition

TOPIC_STATE = "ncs/state"
TOPIC_PACKET = "ncs/packet"
TOPIC_GROUND_TRUTH = "ncs/ground_truth"

#: The run's traffic as the networked nodes publish it: topic -> (type, depth, transient local).
TRAFFIC = {TOPIC_STATE: (V.TYPE_STATE, 1000, False), TOPIC_PACKET: (V.TYPE_PACKET, 1000, False),
           TOPIC_GROUND_TRUTH: (V.TYPE_STATE, 1000, False)}


@dataclass(frozen=True)
class StreamSummary:
    """What :func:`stream_run` sent."""

    bag: Path
    url: str | None
    counts: dict[str, int]
    clients: int
    wall_time_s: float


def _resolved(topic: str) -> str:
    return topic if topic.startswith("/") else "/" + topic


class _Listener:
    """foxglove-sdk server callbacks: note subscriptions (the main loop answers them; no logging here)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.pending: set[str] = set()
        self.subscribed = threading.Event()
        self.clients: set[int] = set()

    def on_subscribe(self, client: Any, channel: Any) -> None:
        with self.lock:
            self.pending.add(str(channel.topic))
            self.clients.add(int(client.id))
        self.subscribed.set()

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        return None

    def take(self) -> set[str]:
        with self.lock:
            out, self.pending = self.pending, set()
        return out


class _Sinks:
    """Encode once, write to the bag and log on the WebSocket channels; keep the transient-local history."""

    def __init__(self, writer: BagWriter, server_ctx: Any | None, listener: _Listener | None) -> None:
        self.writer = writer
        self.ctx = server_ctx
        self.listener = listener
        self.channels: dict[str, Any] = {}
        self.latched: dict[str, deque] = {}

    def add(self, topic: str, type_name: str, qos: dict[str, Any], depth: int, transient_local: bool) -> None:
        name = _resolved(topic)
        self.writer.add_topic(name, type_name, [qos])
        if transient_local:
            self.latched[name] = deque(maxlen=depth)
        if self.ctx is not None:
            import foxglove

            schema = foxglove.Schema(name=type_name, encoding="ros2msg", data=message_definition(type_name).encode())
            self.channels[name] = foxglove.Channel(name, schema=schema, message_encoding="cdr", context=self.ctx)

    def log(self, topic: str, type_name: str, data: dict[str, Any] | bytes, log_time_ns: int) -> None:
        name = _resolved(topic)
        raw = data if isinstance(data, bytes) else V.encode(type_name, data)
        self.writer.write(name, raw, log_time_ns=log_time_ns, publish_time_ns=log_time_ns)
        if name in self.latched:
            self.latched[name].append((raw, log_time_ns))
        ch = self.channels.get(name)
        if ch is not None:
            ch.log(raw, log_time=log_time_ns)

    def answer_subscriptions(self) -> None:
        """Log the kept history of the topics a client has just subscribed to."""
        if self.listener is None:
            return
        for name in self.listener.take():
            ch = self.channels.get(name)
            for raw, t in self.latched.get(name, ()):
                ch.log(raw, log_time=t)


def stream_run(scenario: Any, abstraction: Any, result: Any, bag: str | Path, *, formula: str = "",
               axes: Sequence[int] | None = None, port: int | None = None, host: str = "127.0.0.1",
               rate: float = 1.0, wait_client: float | None = None, linger: float = 0.0,
               say: Callable[[str], None] = print) -> StreamSummary:
    """Play ``result`` (a :class:`ncs_ltl.simulation.SimResult`) to a bag and, with ``port``, to Foxglove.

    Parameters
    ----------
    bag : path
        Bag folder to write (an existing bag folder is replaced).
    axes : sequence of int, optional
        The projection (default: the first two coordinates).
    port : int, optional
        Serve foxglove-sdk's WebSocket on ``host:port`` (0: any free port; the
        URL is announced through ``say`` before the run starts).
    rate : float
        Real-time factor (1: one step per sampling period ``h``; 0: no pacing).
    wait_client : float, optional
        Seconds to wait for a client to subscribe before the run starts (None:
        until one does; 0: do not wait). Only with ``port``.
    linger : float
        Seconds to keep serving after the last step (late clients still get the latched topics).
    """
    from ..control import SelfTriggeredController
    from ..abstraction.system import to_json_dict
    from .messages import step_period_ns

    if rate < 0:
        raise NcsLtlError(f"--rate: must be non-negative, got {rate:g}")
    ctrl = SelfTriggeredController(abstraction, result.prefix, result.cycle, result.horizon, scenario=scenario,
                                   strategy=result.strategy)
    axes = tuple(axes) if axes is not None else tuple(range(min(scenario.n, 2)))
    scene = build_scene(scenario, abstraction, result.prefix, result.cycle, axes=axes, formula=formula)
    period_ns = step_period_ns(scenario.model.period)
    events = V.RunEvents(axes, period_ns, TubeTracker(ctrl, axes))
    X = np.asarray(result.states, dtype=float)
    N = X.shape[0] - 1
    xs, us = [f"x{i + 1}" for i in range(scenario.n)], [f"u{i + 1}" for i in range(scenario.m)]

    ctx = listener = server = None
    url = None
    if port is not None:
        try:
            import foxglove
        except ImportError:
            raise NcsLtlError("--foxglove: needs foxglove-sdk, a dependency of ncs_ltl: reinstall the package") \
                from None
        ctx = foxglove.Context()
        listener = _Listener()
        try:
            server = foxglove.start_server(name="ncs_ltl", host=host, port=int(port), server_listener=listener,
                                           context=ctx)
        except Exception as exc:  # foxglove-sdk raises its own (Rust) error types for a port in use
            raise NcsLtlError(f"--foxglove: cannot serve on {host}:{port} ({exc})") from None
        url = f"ws://{host}:{server.port}"
    writer = BagWriter(bag, overwrite=True)
    try:
        sinks = _Sinks(writer, ctx, listener)
        for topic, spec in V.TOPICS.items():
            sinks.add(topic, spec.type_name, V.qos_dict(topic), spec.depth, spec.transient_local)
        for topic, (type_name, depth, latched) in TRAFFIC.items():
            sinks.add(topic, type_name, V.offered_qos(depth, latched), depth, latched)
        writer.attach("abstraction.json", json.dumps(to_json_dict(abstraction)).encode(), "application/json")
        writer.add_metadata("ncs_ltl.offline_run", {
            "formula": formula, "prefix": " ".join(result.prefix), "cycle": " ".join(result.cycle),
            "horizon": str(result.horizon), "strategy": result.strategy, "steps": str(N),
            "disturbance": result.disturbance, "seed": str(result.seed), "period_ns": str(period_ns),
            "projection": ",".join(scene.axis_names)})
        if url is not None:
            say(f"foxglove: {url}   (Foxglove: Open connection -> Foxglove WebSocket -> {url}; "
                f"layout: foxglove/ncs_ltl.json)")
            if wait_client != 0:
                say("foxglove: waiting for a client to subscribe" + (f" (up to {wait_client:g} s)"
                                                                     if wait_client else " (Ctrl-C to stop)"))
                listener.subscribed.wait(timeout=wait_client)
        t0 = time.monotonic()
        wall0 = time.time_ns()
        sinks.log(V.TOPIC_SCENE, V.TYPE_MARKER_ARRAY, V.scene_markers(scene, 0), wall0)
        comm = set(int(k) for k in np.asarray(result.comm_steps).tolist())
        diag_every = max(1, int(round(1e9 / period_ns)))
        sent = outside = 0
        for k in range(N + 1):
            if rate > 0:
                delay = t0 + k * period_ns * 1e-9 / rate - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
            sinks.answer_subscriptions()
            t_log = wall0 + k * period_ns
            tk = k * period_ns
            for ev in events.step(k, X[k], last=k == N):
                sinks.log(*ev, t_log)
            if events.margin < -1e-6:
                outside += 1
            if k in comm:
                sent += 1
                sinks.log(TOPIC_STATE, V.TYPE_STATE, V.joint_state_msg(tk, xs, X[k]), t_log)
                for ev in events.transmission(k, X[k]):
                    sinks.log(*ev, t_log)
                pkt = ctrl.packet(k, X[k])
                sinks.log(TOPIC_PACKET, V.TYPE_PACKET, V.packet_msg(tk, us, pkt.inputs, period_ns), t_log)
                for ev in events.packet(k, {"l_star": pkt.inputs.shape[0], "transmissions": sent, "resends": 0,
                                            "margin": events.margin}):
                    sinks.log(*ev, t_log)
            u = result.inputs[k] if k < N else ()
            sinks.log(TOPIC_GROUND_TRUTH, V.TYPE_STATE, V.joint_state_msg(tk, xs, X[k], u), t_log)
            if k % diag_every == 0 or k == N:
                counters = {"step": k, "transmissions": sent, "outside_tube": outside, "late_steps": 0,
                            "resends": 0, "timeouts": 0, "rejected": {}}
                for ev in events.diagnostics(k, V.diagnostic_statuses("plant", counters, "offline")):
                    sinks.log(*ev, t_log)
        wall = time.monotonic() - t0
        end = time.monotonic() + max(0.0, linger)
        while time.monotonic() < end:
            sinks.answer_subscriptions()
            time.sleep(0.05)
        sinks.answer_subscriptions()
        counts = dict(writer.counts)
    finally:
        writer.close()
        if server is not None:
            server.stop()
    return StreamSummary(writer.path, url, counts, len(listener.clients) if listener else 0, wall)
