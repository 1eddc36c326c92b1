"""The recorder node: every message of the run into a rosbag2-layout MCAP bag.

It subscribes to the four topics of :data:`ncs_ltl.ros.messages.TOPICS` with
serialized (raw) subscriptions and writes the CDR bytes as received, stamped
with the time of reception, through :class:`ncs_ltl.ros.bag.BagWriter`.
Besides the traffic it stores what the report needs to check the run from the
bag alone: the abstraction file (an MCAP attachment, once the controller has
announced it and its SHA-256 matches) and, at the end, a metadata record
``ncs_ltl.recording`` with the counts the nodes announced and the counts
recorded.

It announces ``ready`` on ``/ncs/run_info`` once it sees a publisher on the
state, packet and ground-truth topics (the plant waits for that before
``k = 0``); its own announcements go into the bag like everyone's (they say
when the recording was matched). It stops when the plant has announced the end
of the run (``done``, or ``failed`` when it gave up on a controller that is
gone) and every message the nodes said they sent is in the bag (or after
``done_timeout`` seconds, then reporting what is missing). A controller
restarted mid-run announces under a new ``instance``; only the last one's
packet count is known, so with several instances the bag must hold at least
that many packets (and the metadata says how many instances there were).

Run with ``ros2 run ncs_ltl recorder --ros-args -p bag:=out/run_bag``,
``ncs-ltl-recorder --ros-args ...`` or ``python -m ncs_ltl.ros.recorder_node --ros-args ...``.
"""

from __future__ import annotations

import hashlib
import sys
import time
from pathlib import Path
from typing import Any, Sequence

from rclpy.node import Node
from rclpy.task import Future

from . import messages as M
from .bag import BagWriter
from .common import Announcer, Param, declare, finish, run_node

PARAMS = (
    Param("bag", "out/bag", "bag folder to write (rosbag2 layout: metadata.yaml + one .mcap)"),
    Param("overwrite", False, "replace an existing bag folder"),
    Param("abstraction", "", "abstraction file to store in the bag ('' = the one the controller announces)"),
    Param("stop_on_done", True, "stop when the plant announces the end of the run"),
    Param("done_timeout", 10.0, "seconds to wait, after the plant's 'done', for the last messages", minimum=0),
    Param("flush_period", 0.5, "seconds between chunk flushes (what a crash can lose at most)", minimum=0.01),
    Param("chunk_size", 262144, "bytes per MCAP chunk", minimum=1024),
)

#: Recorded topic -> the announced counter that says how many were sent.
_EXPECTED = {M.TOPIC_STATE: ("plant", "states_sent"), M.TOPIC_GROUND_TRUTH: ("plant", "ground_truth_sent"),
             M.TOPIC_PACKET: ("controller", "packets_sent")}


class RecorderNode(Node):
    """The bag recorder (see the module docstring).

    Parameters
    ----------
    **kwargs
        Passed to :class:`rclpy.node.Node` (``context``, ``parameter_overrides``, ``cli_args``).
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("recorder", **kwargs)
        self.done = Future()
        p = declare(self, PARAMS)
        self.params = p
        self.writer = BagWriter(p["bag"], overwrite=p["overwrite"], chunk_size=p["chunk_size"])
        self.subs = {}
        for topic, spec in M.TOPICS.items():
            self.writer.add_topic(topic, spec.type_name, [M.qos_dict(topic)])
            self.subs[topic] = self.create_subscription(
                M.message_class(spec.type_name), topic, self._make_callback(topic),
                M.qos_profile(topic, M.RECORDER_DEPTH), raw=True)
        self.announcer = Announcer(self, "recorder")
        self.attached: str | None = None
        if p["abstraction"]:
            self._attach(Path(p["abstraction"]), None)
        self.done_info: dict[str, dict[str, Any]] = {}
        self.controller_instances: set[str] = set()
        self.plant_failed = False
        self._done_at: float | None = None
        self._ready = False
        self.create_timer(0.02, self._check)
        self.create_timer(p["flush_period"], self.writer.flush)
        self.get_logger().info(f"recording to {self.writer.path}")

    def _make_callback(self, topic: str):
        def callback(data: bytes) -> None:
            if topic == M.TOPIC_RUN_INFO:
                self._on_info(data)
            self.writer.write(topic, data)
        return callback

    # ------------------------------------------------------------ run info
    def _on_info(self, data: bytes) -> str | None:
        """Act on an announcement; returns the announcing node's name."""
        from rclpy.serialization import deserialize_message

        try:
            node, event, values = M.info_from_msg(deserialize_message(data, M.message_class(M.TYPE_RUN_INFO)))
        except M.MessageError:
            return None
        if node == "controller" and values.get("instance"):
            self.controller_instances.add(str(values["instance"]))
        if node == "controller" and self.attached is None and values.get("abstraction_path"):
            self._attach(Path(str(values["abstraction_path"])), str(values.get("abstraction_sha256", "")))
        if (event == "done" and node in ("plant", "controller")) or (event == "failed" and node == "plant"):
            self.done_info[node] = values
            if node == "plant" and self._done_at is None:
                self.plant_failed = event == "failed"
                self._done_at = time.monotonic()
        return node

    def _attach(self, path: Path, sha256: str | None) -> None:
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

    # ------------------------------------------------------------ readiness and the end
    def _check(self) -> None:
        if self.done.done():
            return
        matched = all(self.subs[t].get_publisher_count() >= 1
                      for t in (M.TOPIC_STATE, M.TOPIC_PACKET, M.TOPIC_GROUND_TRUTH))
        if matched != self._ready:
            self._ready = matched
            self.announcer.announce("ready", {"matched": matched, "bag": str(self.writer.path)})
        if self._done_at is None or not self.params["stop_on_done"]:
            return
        missing = self.missing()
        if not missing:
            self.close()
        elif time.monotonic() - self._done_at > self.params["done_timeout"]:
            self.get_logger().error(f"bag incomplete after {self.params['done_timeout']:g} s: {missing}")
            self.close()

    def missing(self) -> dict[str, str]:
        """Topics whose recorded count is below what the nodes announced (or not yet announced)."""
        counts = self.writer.counts
        out = {}
        for topic, (node, key) in _EXPECTED.items():
            info = self.done_info.get(node)
            if info is None:
                if node == "controller" and self.plant_failed:
                    continue  # the plant gave up on it: it is gone and will never announce its count
                out[topic] = f"no 'done' from the {node} yet"
                continue
            sent = int(info.get("counters", {}).get(key, 0))
            if counts.get(topic, 0) < sent:
                out[topic] = f"{counts.get(topic, 0)} of {sent}"
        return out

    def _complete(self, topic: str, expected: int) -> bool:
        got = self.writer.counts.get(topic, 0)
        if topic == M.TOPIC_PACKET and (len(self.controller_instances) > 1 or self.plant_failed):
            return got >= expected  # earlier (crashed) controllers sent packets nobody announced
        return got == expected

    def close(self) -> None:
        """Write the summary record, finish the bag, end the node."""
        if self.done.done():
            return
        counts = self.writer.counts
        expected = {t: int(self.done_info.get(n, {}).get("counters", {}).get(k, -1)) for t, (n, k) in _EXPECTED.items()}
        complete = all(self._complete(t, e) for t, e in expected.items())
        self.writer.add_metadata("ncs_ltl.recording", {
            "complete": str(complete).lower(), "abstraction": self.attached or "",
            "controller_instances": str(len(self.controller_instances)),
            "plant_failed": str(self.plant_failed).lower(),
            **{f"recorded{t.replace('/', '.')}": str(counts.get(t, 0)) for t in M.TOPICS},
            **{f"sent{t.replace('/', '.')}": str(e) for t, e in expected.items()},
        })
        self.writer.close()
        self.get_logger().info(f"bag {self.writer.path} closed: " + ", ".join(f"{t} {c}" for t, c in counts.items()))
        finish(self, self.done, 0 if complete else 1)

    def destroy_node(self) -> None:
        self.writer.close()  # a bag stopped by Ctrl-C is still finished properly
        super().destroy_node()


def main(args: Sequence[str] | None = None) -> int:
    """``ros2 run ncs_ltl recorder`` / ``ncs-ltl-recorder``."""
    return run_node("recorder", lambda a: RecorderNode(), args)


if __name__ == "__main__":
    sys.exit(main())
