# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The recorder node: every message of the run into a crash-safe rosbag2-layout MCAP bag.

It subscribes to the four topics of :data:`ncs_ltl.ros.messages.TOPICS` (under
the node's namespace, as remapped: the bag holds the resolved names, and a
metadata record ``ncs_ltl.topics`` says which is which) with serialized (raw)
subscriptions that ask for the writers' history (TRANSIENT_LOCAL: a writer
matched late, such as a restarted controller's, still delivers what it sent),
and writes the CDR bytes as received through :class:`ncs_ltl.ros.bag.BagWriter`:
log time = reception time on the node's ROS clock (sim time under
``use_sim_time``: the plant's ``clock``), publish time = the publisher's DDS
source timestamp, sequence = the publisher's DDS sequence number. The bag is
committed every ``flush_period`` (0.1 s): a recorder killed with -9 leaves a bag
that a plain MCAP reader reads up to that bound.

Bound to one run: it binds to the first plant that announces itself (or to
``run_id``), records the binding at once (metadata ``ncs_ltl.binding``) and
announces ``ready`` for that run once it hears every topic (the plant waits for
that before ``k = 0``). Every message is recorded as it came; messages of other
runs, unbound ones and (with ``key_file``) those without a valid tag are
counted per source as foreign and never count as the run's traffic. Besides the
traffic it stores the abstraction file (an MCAP attachment: ``abstraction``, or
the one the run's plant or controller announced, if its SHA-256 matches) and, at the
end, the record ``ncs_ltl.recording``: the run, whether the bag is complete,
the run's own counts against what its nodes announced, the foreign sources.

It stops when the plant has announced the end of the run (``done``, or
``failed`` when it gave up) and every message the run's nodes said they sent
is in the bag (for a controller that crashed: every packet the plant accepted
from it), or after ``done_timeout`` seconds, reporting what is missing (exit
status 1). It announces ``closed`` (the plant and the controller wait for that
before they exit). A plant gone silent (no message of the run for
``plant_timeout`` s) closes the bag with one line and exit status 4; so does
waiting more than ``match_timeout`` s for a plant at all.

Run with ``ros2 run ncs_ltl recorder --ros-args -p bag:=out/run_bag``,
``ncs-ltl-recorder --ros-args ...`` or ``python -m ncs_ltl.ros.recorder_node --ros-args ...``.
"""

from __future__ import annotations

import hashlib
import json
import sys
import time
from pathlib import Path
from typing import Any, Sequence

from . import messages as M
from .bag import BagWriter
from .common import (
    EXIT_INCOMPLETE, EXIT_PLANT_LOST, Announcer, NcsNode, NodeParameterError, Param, file_param, finish_when, run_node,
)

PARAMS = (
    Param("bag", "out/bag", "bag folder to write (rosbag2 layout: metadata.yaml + one .mcap)", required=True),
    Param("overwrite", False, "replace an existing bag folder"),
    Param("abstraction", "", "abstraction file to store in the bag ('' = the one the run's controller announces)"),
    Param("stop_on_done", True, "stop when the plant announces the end of the run", dynamic=True),
    Param("done_timeout", 10.0, "seconds to wait, after the plant's 'done', for the last messages",
          minimum=0, maximum=3600, dynamic=True),
    Param("flush_period", 0.1, "seconds between commits of the bag (what a kill -9 can lose at most)",
          minimum=0.01, maximum=60, dynamic=True),
    Param("chunk_size", 262144, "bytes per MCAP chunk", minimum=1024, maximum=64 << 20),
    Param("run_id", "", "record this plant run ('' = the first plant that announces itself)"),
    Param("key_file", "", "shared key file: check the HMAC tags of the run (foreign without a valid one)"),
    Param("plant_timeout", 5.0, "seconds without any message of the run's plant before the bag is closed",
          minimum=0.1, maximum=3600, dynamic=True),
    Param("match_timeout", 60.0, "seconds to wait for a plant to announce itself before giving up",
          minimum=0.1, maximum=86400, dynamic=True),
)

SUMMARY = "The recorder: every message of one run into a crash-safe rosbag2-layout MCAP bag."

_KIND = {M.TOPIC_STATE: "state", M.TOPIC_GROUND_TRUTH: "ground_truth", M.TOPIC_PACKET: "packet"}


class RecorderNode(NcsNode):
    """The bag recorder (see the module docstring).

    Parameters
    ----------
    **kwargs
        Passed to :class:`rclpy.node.Node` (``context``, ``parameter_overrides``, ``cli_args``).
    """

    KIND = "recorder"
    PARAMS = PARAMS

    def setup(self) -> None:
        p = self.params
        self.key = M.read_key_file(p["key_file"]) if p["key_file"] else None
        abstraction_data = None
        if p["abstraction"]:
            path = file_param(p["abstraction"], "abstraction")
            try:
                abstraction_data = path.read_bytes()
                json.loads(abstraction_data)
            except (OSError, ValueError, RecursionError):
                raise NodeParameterError(f"parameter 'abstraction': {path}: not an abstraction file (JSON)") from None
        self.writer = BagWriter(p["bag"], overwrite=p["overwrite"], chunk_size=p["chunk_size"])
        self.subs: dict[str, Any] = {}
        self.bag_topics: dict[str, str] = {}
        for topic, spec in M.TOPICS.items():
            sub = self.create_subscription(M.message_class(spec.type_name), topic, self._make_callback(topic),
                                           M.qos_profile(topic, M.RECORDER_DEPTH, history=True), raw=True)
            self.subs[topic] = sub
            self.bag_topics[topic] = sub.topic_name  # resolved: namespace and remapping applied
            self.writer.add_topic(sub.topic_name, spec.type_name, [M.qos_dict(topic)])
        from . import viz as V

        for topic, spec in V.TOPICS.items():  # issue 11: recorded as they come, for the eye (never the run's counts)
            sub = self.create_subscription(V._message_class(spec.type_name), topic, self._make_viz_callback(topic),
                                           V.qos_profile(topic, M.RECORDER_DEPTH), raw=True)
            self.subs[topic] = sub
            self.bag_topics[topic] = sub.topic_name
            self.writer.add_topic(sub.topic_name, spec.type_name, [V.qos_dict(topic)])
        self.diag_pub = V.publisher(self, V.TOPIC_DIAGNOSTICS)
        self.writer.add_metadata("ncs_ltl.topics", dict(self.bag_topics))
        self.announcer = Announcer(self, key=self.key)
        self.attached: str | None = None
        if abstraction_data is not None:
            self.writer.attach("abstraction.json", abstraction_data, "application/json")
            self.attached = str(p["abstraction"])
        self.run_id: str | None = None
        self.plant_instances: set[str] = set()
        self.paired: list[str] = []  # controller instances the plant paired with, in order
        self.done_info: dict[str, dict[str, Any]] = {}  # "plant" or a controller instance -> its final values
        self.byes: set[str] = set()  # "plant" and controller instances that saw 'closed'
        self._alive_timer = None
        self.plant_failed = False
        self.accepted_from: dict[str, int] = {}
        # (topic, run, plant or controller instance) -> messages recorded; foreign: source -> topic -> count
        self.by_binding: dict[tuple[str, str, str], int] = {}
        self.foreign: dict[str, dict[str, int]] = {}
        self._counts_seen: dict[tuple[str, str], set[int]] = {}
        self.authenticated = False  # the run's plant announced an authenticated run
        self._foreign_sources = M.SourceCounts()
        self._done_at: float | None = None
        self._ready: bool | None = None
        self._closed = False
        self._t_created = time.monotonic()
        self._last_heard = time.monotonic()
        self._last_commit = time.monotonic()
        self._check_timer = self.steady_timer(0.02, self._check)
        self._flush_timer = self.steady_timer(p["flush_period"], self._flush)
        self._diag_timer = self.steady_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(f"recording to {self.writer.path} (topics {', '.join(self.bag_topics.values())})")

    # ------------------------------------------------------------ run-time parameter changes
    def on_parameter_change(self, name: str, value: Any) -> None:
        if name == "flush_period":
            self._flush_timer.cancel()
            self._flush_timer = self.steady_timer(value, self._flush)

    def _flush(self) -> None:
        if not self._closed:
            self.writer.flush()
            self._last_commit = time.monotonic()

    # ------------------------------------------------------------ messages
    def _make_callback(self, topic: str):
        cls = M.message_class(M.TOPICS[topic].type_name)

        def callback(data: bytes, info: dict) -> None:  # two arguments: rclpy then passes the message info
            if self._closed:  # the bag is finished; only the others' 'bye' still matters
                if topic == M.TOPIC_RUN_INFO:
                    self._classify(topic, data, cls)
                return
            self.writer.write(self.bag_topics[topic], data, self.ros_now_ns(), info.get("source_timestamp"),
                              info.get("publication_sequence_number"))
            self._classify(topic, data, cls)
            if time.monotonic() - self._last_commit > self.params["flush_period"]:
                self._flush()
        return callback

    def _make_viz_callback(self, topic: str):
        def callback(data: bytes, info: dict) -> None:
            if not self._closed:
                self.writer.write(self.bag_topics[topic], data, self.ros_now_ns(), info.get("source_timestamp"),
                                  info.get("publication_sequence_number"))
        return callback

    def _publish_diagnostics(self, phase: str = "", final: bool = False) -> None:
        """``/diagnostics`` about 1 Hz and at the close: the bag's state and what it misses (WARN), foreign sources."""
        from . import viz as V

        if self._closed:
            return
        own = {t: self.own_count(t) for t in (M.TOPIC_STATE, M.TOPIC_PACKET, M.TOPIC_GROUND_TRUTH)}
        n_foreign = sum(sum(v.values()) for v in self._unowned().values())
        missing = self.missing() if self._done_at is not None else {}
        extra = [("bag", V.WARN if missing else V.OK, f"missing {missing}" if missing else f"{self.writer.path}"),
                 ("sources", V.WARN if n_foreign else V.OK,
                  f"{n_foreign} foreign messages" if n_foreign else "no foreign messages")]
        counters = {"run_id": self.run_id or "", **{f"own {t}": n for t, n in own.items()},
                    "recorded": dict(self.writer.counts), "foreign_messages": n_foreign}
        phase = phase or (f"recording run {self.run_id}" if self.run_id else "waiting for a plant")
        raw = V.diagnostics_bytes(self, counters, phase, self.ros_now_ns(), extra)
        self.diag_pub.publish(raw)
        if final:  # its own last word goes into the bag directly (the bag is closed before DDS brings it back)
            self.writer.write(self.bag_topics[V.TOPIC_DIAGNOSTICS], raw, self.ros_now_ns())

    def _foreign(self, source: str, topic: str) -> None:
        if self._closed:
            return
        self._foreign_sources.add(source)
        if source not in self._foreign_sources:
            source = "other sources"
        per = self.foreign.setdefault(source, {})
        per[topic] = per.get(topic, 0) + 1

    def _classify(self, topic: str, data: bytes, cls: type) -> None:
        from rclpy.serialization import deserialize_message

        try:
            msg = deserialize_message(data, cls)
        except Exception:  # noqa: BLE001 - bytes that are not the type (cannot come from DDS, but be safe)
            self._foreign(f"{M.UNBOUND}: undecodable", topic)
            return
        if topic == M.TOPIC_RUN_INFO:
            self._on_info(msg)
            return
        binding = M.binding_of(msg)
        if binding is None:
            self._foreign(M.UNBOUND, topic)
            return
        if self.run_id is None or binding.run != self.run_id:
            if self.run_id is not None:
                self._foreign(binding.source, topic)
            else:  # not bound yet: counted under its binding, sorted out when the recorder binds
                key_ = (topic, binding.run, binding.controller or binding.plant)
                self.by_binding[key_] = self.by_binding.get(key_, 0) + 1
            return
        bad_tag = self.key is not None and not M.tag_ok(self.key, _KIND[topic], msg)
        if bad_tag or (self.authenticated and not binding.tag):  # the run's own always carry a valid tag
            self._foreign(M.source_of(binding, bad_tag=True), topic)
            return
        if binding.tag:  # a tagged run: a message whose count was seen already from that sender is a replay
            seen = self._counts_seen.setdefault((topic, binding.sender), set())
            if binding.count in seen:
                self._foreign(binding.source + " (replayed)", topic)
                return
            seen.add(binding.count)
        if topic != M.TOPIC_PACKET:
            self._last_heard = time.monotonic()
        key_ = (topic, binding.run, binding.controller or binding.plant)
        self.by_binding[key_] = self.by_binding.get(key_, 0) + 1
        self.debug(lambda: f"{topic} of run {binding.run} recorded")

    # ------------------------------------------------------------ run info
    def _on_info(self, msg: Any) -> None:
        try:
            node, event, values = M.info_from_msg(msg)
        except M.MessageError:
            self._foreign(M.UNBOUND, M.TOPIC_RUN_INFO)
            return
        if node == "recorder" and values.get("instance") == self.instance:
            return
        if event == "bye" and M.info_run(values) == self.run_id and self.run_id:
            self.byes.add("plant" if node == "plant" else str(values.get("instance", "")))
            return
        run = M.info_run(values)
        if self.key is not None and not M.info_authentic(msg, self.key):
            self._foreign(f"{node} {values.get('instance', '?')} (bad or missing tag)", M.TOPIC_RUN_INFO)
            return
        if self.run_id is None and not self._closed and node == "plant" and run and (not self.params["run_id"]
                                                                                     or run == self.params["run_id"]):
            self._bind(run)
        if run != self.run_id or self.run_id is None:
            if self.run_id is not None:
                self._foreign(f"{node} {values.get('instance', '?')} (run {run or 'none'})", M.TOPIC_RUN_INFO)
            return
        inst = str(values.get("instance", ""))
        if node == "plant":
            self._last_heard = time.monotonic()
            if event in ("waiting", "resumed") and values.get("authenticated"):
                self.authenticated = True
            if event in ("waiting", "resumed", "start"):
                self.plant_instances.add(inst)
                if self.attached is None and values.get("abstraction_path") and not self._closed:
                    self._attach(Path(str(values["abstraction_path"])), str(values.get("abstraction_sha256", "")))
            if event in ("start", "paired") and inst in self.plant_instances and values.get("controller") \
                    and values["controller"] not in self.paired:
                self.paired.append(str(values["controller"]))
            if event in ("done", "failed") and inst in self.plant_instances:
                self.done_info["plant"] = values
                self.accepted_from = dict(values.get("counters", {}).get("accepted_from", {}))
                if self._done_at is None:
                    self.plant_failed = event == "failed"
                    self._done_at = time.monotonic()
        elif node == "controller" and not self._closed:
            if event == "done":
                self.done_info[inst] = values
            if self.attached is None and values.get("abstraction_path"):
                self._attach(Path(str(values["abstraction_path"])), str(values.get("abstraction_sha256", "")))

    def _bind(self, run: str) -> None:
        self.run_id = run
        self.writer.add_metadata("ncs_ltl.binding", {"run_id": run, "recorder": self.instance})
        self.heartbeat = Announcer(self, key=self.key, depth=1)
        self._alive_timer = self.steady_timer(1.0, lambda: None if self._closed else self.heartbeat.announce(
            "alive", {"run_id": self.run_id}))
        # Messages of this run recorded before the binding were counted under their binding: nothing to move.
        for (topic, r, who), n in list(self.by_binding.items()):
            if r != run:
                del self.by_binding[(topic, r, who)]
                for _ in range(n):
                    self._foreign(M.Binding(r, plant=who if topic != M.TOPIC_PACKET else "",
                                            controller=who if topic == M.TOPIC_PACKET else "").source, topic)
        self.get_logger().info(f"recording run {run}")

    def _attach(self, path: Path, sha256: str) -> None:
        try:
            data = path.read_bytes()
        except OSError:
            self.get_logger().warning(f"abstraction {path} not readable: not stored in the bag")
            return
        if sha256 and hashlib.sha256(data).hexdigest() != sha256:
            self.get_logger().warning(f"abstraction {path} differs from the one the controller loaded: not stored")
            return
        self.writer.attach("abstraction.json", data, "application/json")
        self.attached = str(path)

    # ------------------------------------------------------------ readiness, liveness and the end
    def _check(self) -> None:
        if self._closed or self.done.done():
            return
        now = time.monotonic()
        clock = self.clock_note()
        if self.run_id is None:
            if now - self._t_created > self.params["match_timeout"]:
                self._close(f"no plant announced itself within {self.params['match_timeout']:g} s"
                            + (f"; {clock}" if clock else ""), EXIT_PLANT_LOST)
            return
        matched = all(self.subs[t].get_publisher_count() >= 1
                      for t in (M.TOPIC_STATE, M.TOPIC_PACKET, M.TOPIC_GROUND_TRUTH))
        known = tuple(sorted(self.plant_instances))
        if (matched, known) != self._ready:
            self._ready = (matched, known)
            self.announcer.announce("ready", {"run_id": self.run_id, "matched": matched, "bag": str(self.writer.path),
                                              "plants": list(known)})
        if self._done_at is None:
            if self.plant_silent(self._last_heard, self.params["plant_timeout"]):
                self._close(f"the plant of run {self.run_id} has been silent for {self.params['plant_timeout']:g} s "
                            f"(no state, no announcement, no heartbeat)", EXIT_PLANT_LOST)
            return
        if not self.params["stop_on_done"]:
            return
        missing = self.missing()
        if not missing:
            self._close(None, 0)
        elif now - self._done_at > self.params["done_timeout"]:
            self._close(f"bag incomplete after {self.params['done_timeout']:g} s: {missing}", EXIT_INCOMPLETE)

    def own_count(self, topic: str, who: set[str] | None = None) -> int:
        """Messages of the run recorded on ``topic``, from the given instances or else from the run's own.

        The run's own are the plant instances that announced themselves and the controllers the plant paired with.
        """
        if who is None:
            who = set(self.paired) if topic == M.TOPIC_PACKET else set(self.plant_instances)
        return sum(n for (t, r, w), n in self.by_binding.items() if t == topic and r == self.run_id and w in who)

    def _unowned(self) -> dict[str, dict[str, int]]:
        """The foreign sources, with the messages of this run from instances that are not its own."""
        out = {s: dict(v) for s, v in self.foreign.items()}
        for (t, r, w), n in self.by_binding.items():
            own = set(self.paired) if t == M.TOPIC_PACKET else set(self.plant_instances)
            if r == self.run_id and w not in own:
                role = "controller" if t == M.TOPIC_PACKET else "plant"
                per = out.setdefault(f"run {r} {role} {w} (not the run's own)", {})
                per[t] = per.get(t, 0) + n
        return out

    def missing(self) -> dict[str, str]:
        """What the run's nodes announced as sent and the bag does not hold yet (empty when complete)."""
        out: dict[str, str] = {}
        plant = self.done_info.get("plant")
        if plant is None:
            return {"ncs/run_info": "no 'done' from the plant yet"}
        counters = plant.get("counters", {})
        last = {str(plant.get("instance", ""))}
        for topic, key in ((M.TOPIC_STATE, "states_sent"), (M.TOPIC_GROUND_TRUTH, "ground_truth_sent")):
            got, sent = self.own_count(topic, last), int(counters.get(key, 0))
            if got < sent:
                out[topic] = f"{got} of {sent} from plant {plant.get('instance')}"
        for inst in self.paired:
            got = self.own_count(M.TOPIC_PACKET, {inst})
            done = self.done_info.get(inst)
            if done is not None:
                sent = int(done.get("counters", {}).get("packets_sent", 0))
                if got < sent:
                    out[f"{M.TOPIC_PACKET} {inst}"] = f"{got} of {sent}"
            elif inst == (self.paired[-1] if self.paired else None) and not self.plant_failed:
                out[f"{M.TOPIC_PACKET} {inst}"] = "no 'done' from the controller yet"
            elif got < int(self.accepted_from.get(inst, 0)):
                out[f"{M.TOPIC_PACKET} {inst}"] = f"{got} recorded, the plant accepted {self.accepted_from[inst]}"
        return out

    def _close(self, problem: str | None, status: int) -> None:
        """Write the summary record, finish the bag, announce ``closed``, end the node."""
        if self._closed:
            return
        complete = problem is None
        counts = self.writer.counts
        own = {t: self.own_count(t) for t in (M.TOPIC_STATE, M.TOPIC_PACKET, M.TOPIC_GROUND_TRUTH)}
        sent = {}
        plant = self.done_info.get("plant", {}).get("counters", {})
        sent[M.TOPIC_STATE] = int(plant.get("states_sent", -1))
        sent[M.TOPIC_GROUND_TRUTH] = int(plant.get("ground_truth_sent", -1))
        sent[M.TOPIC_PACKET] = sum(int(v.get("counters", {}).get("packets_sent", 0))
                                   for k, v in self.done_info.items() if k != "plant") if self.done_info else -1
        self._publish_diagnostics("closed: complete" if complete else f"failed: {problem}", final=True)
        self.writer.add_metadata("ncs_ltl.recording", {
            "run_id": self.run_id or "", "complete": str(complete).lower(), "problem": problem or "",
            "abstraction": self.attached or "", "controller_instances": str(len(self.paired)),
            "controllers": json.dumps(self.paired), "plant_instances": json.dumps(sorted(self.plant_instances)),
            "plant_failed": str(self.plant_failed).lower(), "authenticated_check": str(self.key is not None).lower(),
            "foreign": json.dumps(self._unowned(), sort_keys=True),
            **{f"recorded.{t}": str(counts.get(self.bag_topics[t], 0)) for t in M.TOPICS},
            **{f"own.{t}": str(n) for t, n in own.items()},
            **{f"sent.{t}": str(n) for t, n in sent.items()},
        })
        self.writer.close()
        self._closed = True
        line = (f"bag {self.writer.path} closed: " + ", ".join(f"{t} {n}" for t, n in own.items())
                + f" of run {self.run_id}; {sum(sum(v.values()) for v in self._unowned().values())} foreign messages")
        self.get_logger().info(line)
        if problem is not None:
            self.error_line(problem + f" (bag {self.writer.path} closed)")
        if self.run_id is not None:
            self.announcer.announce("closed", {"run_id": self.run_id, "complete": complete, "own": own})
        finish_when(self, status, self._byes, 2.0)

    def _byes(self) -> bool:
        """The plant and the controller of the run have seen ``closed`` (they say ``bye``), or are gone."""
        need = {"plant"} if self.done_info.get("plant") else set()
        if self.paired and self.paired[-1] in self.done_info:
            need.add(self.paired[-1])
        return need <= self.byes

    def before_teardown(self) -> None:
        if not self._closed:  # stopped (Ctrl-C) before the end: the bag is still finished properly
            self._closed = True
            self.writer.add_metadata("ncs_ltl.recording", {"run_id": self.run_id or "", "complete": "false",
                                                           "problem": "the recorder was stopped",
                                                           "controller_instances": str(len(self.paired)),
                                                           "foreign": json.dumps(self.foreign, sort_keys=True)})
            self.writer.close()


def main(args: Sequence[str] | None = None) -> int:
    """``ros2 run ncs_ltl recorder`` / ``ncs-ltl-recorder``."""
    return run_node(lambda argv: RecorderNode(), args, kind="recorder", params=PARAMS, summary=SUMMARY)


if __name__ == "__main__":
    sys.exit(main())
