# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The replay node: republish a recorded run with its recorded timing and clock, like ``ros2 bag play --clock``.

Messages are published as the CDR bytes stored in the bag (serialized
publishing), in recording order, message ``i`` at ``(t_i - t_0) / rate`` seconds
after the start, where ``t_i`` is its log time (the recorder's ROS time: the
run's sim time). Before each new log time it publishes ``clock`` (``/clock`` in
the root namespace) with that time, so that nodes with ``use_sim_time`` follow
the replayed run. The package's topics are published under their relative
names (``ncs/state``, ...: ``-r __ns:=/robot2`` replays a run into another
namespace), any other topic under its recorded name; each gets the QoS it was
recorded with (the package's profiles, with a history deep enough for every
message). With ``wait_for_subscribers`` = N it waits until every topic has N
subscribers before the first message. ``rate`` can be changed while it plays.

Run with ``ros2 run ncs_ltl replay <bag> [--rate R]``, ``ncs-ltl-replay <bag>``
or ``python -m ncs_ltl.ros.replay_node <bag>``; the bag and rate can also be
given as the parameters ``bag`` and ``rate``.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from typing import Any, Sequence

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args

from ..errors import NcsLtlError
from . import messages as M
from .bag import read_bag
from .common import NcsNode, NodeParameterError, Param, finish_when, logging_to_stdout, run_node

PARAMS = (
    Param("bag", "", "bag folder (or .mcap file) to replay"),
    Param("rate", 1.0, "playback rate factor (2 = twice as fast)", minimum=1e-3, maximum=1e6, dynamic=True),
    Param("clock", True, "publish clock (/clock) from the bag's log times"),
    Param("wait_for_subscribers", 0, "subscribers every topic must have before the first message",
          minimum=0, maximum=1000),
    Param("match_timeout", 60.0, "seconds to wait for those subscribers", minimum=0.1, maximum=86400),
    Param("topics", "", "comma-separated topics to replay ('' = all)"),
)

SUMMARY = "The replay: republishes a recorded run with its timing and its clock."


def _type_class(type_name: str) -> type:
    try:
        return M.message_class(type_name)
    except KeyError:
        parts = type_name.split("/")
        if len(parts) != 3:
            raise NcsLtlError(f"bag topic type {type_name!r} is not a ROS type name") from None
        try:
            return getattr(importlib.import_module(f"{parts[0]}.{parts[1]}"), parts[2])
        except (ImportError, AttributeError, ValueError):
            raise NcsLtlError(f"bag topic type {type_name} is not installed") from None


def _qos(topic: str, role: str | None, recorded: list, count: int) -> QoSProfile:
    """The topic's QoS, with a history deep enough for every message of the bag.

    A writer's depth does not affect matching, and a fast replay must not overwrite messages not yet
    acknowledged.
    """
    if role is not None:
        return M.writer_qos(role, max(M.TOPICS[role].depth, count))
    q = recorded[0] if recorded and isinstance(recorded[0], dict) else {}
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=max(int(q.get("depth", 100) or 100), count, 1),
        reliability=ReliabilityPolicy.BEST_EFFORT if q.get("reliability") == "best_effort"
        else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if q.get("durability") == "transient_local"
        else DurabilityPolicy.VOLATILE)


class ReplayNode(NcsNode):
    """Bag playback (see the module docstring).

    Parameters
    ----------
    bag : str, optional
        Overrides the ``bag`` parameter (the command line's positional argument).
    rate : float, optional
        Overrides the ``rate`` parameter.
    **kwargs
        Passed to :class:`rclpy.node.Node`.
    """

    KIND = "replay"
    PARAMS = PARAMS

    def __init__(self, bag: str | None = None, rate: float | None = None, **kwargs: Any) -> None:
        self._bag_arg, self._rate_arg = bag, rate
        super().__init__(**kwargs)

    def setup(self) -> None:
        p = self.params
        bag_path = self._bag_arg or p["bag"]
        if not bag_path:
            raise NodeParameterError("no bag given (ncs-ltl-replay <bag>, or the parameter 'bag')")
        self.rate = p["rate"] if self._rate_arg is None else self._rate_arg
        if not 0 < self.rate <= 1e6:
            raise NodeParameterError(f"rate: must be in (0, 1e6], got {self.rate!r}")
        self.bag = read_bag(bag_path)
        wanted = {t.strip() for t in p["topics"].split(",") if t.strip()}
        unknown = wanted - set(self.bag.topics)
        if unknown:
            raise NodeParameterError(f"parameter 'topics': {sorted(unknown)[0]} is not in the bag")
        self.messages = [m for m in self.bag.messages if not wanted or m.topic in wanted]
        if not self.messages:
            raise NodeParameterError(f"{bag_path}: nothing to replay (no messages)")
        self.pubs = {}
        for t, ty in self.bag.topics.items():
            if wanted and t not in wanted:
                continue
            role = M.role_of(t)
            self.pubs[t] = self.create_publisher(_type_class(ty), role or t,
                                                 _qos(t, role, self.bag.qos.get(t, []), self.bag.count(t)))
        self.clock_pub = (self.create_publisher(M.message_class(M.TYPE_CLOCK), M.TOPIC_CLOCK,
                                                M.qos_profile(M.TOPIC_CLOCK)) if p["clock"] else None)
        self._last_clock: int | None = None
        self.sent = {t: 0 for t in self.pubs}
        self._next = 0
        self._t0_bag = self.messages[0].log_time
        self._t0: float | None = None
        self._t_created = time.monotonic()
        self._timer = self.steady_timer(0.001, self._tick)
        self.get_logger().info(f"replaying {len(self.messages)} messages of {self.bag.path} at rate {self.rate:g}"
                               + (" (bag was cut short)" if self.bag.truncated else ""))

    def on_parameter_change(self, name: str, value: Any) -> None:
        if name == "rate" and self._t0 is not None:  # keep the bag position, go on at the new pace
            now = time.monotonic()
            elapsed_bag = (now - self._t0) * self.rate
            self.rate = value
            self._t0 = now - elapsed_bag / value
        elif name == "rate":
            self.rate = value

    def _subscribed(self) -> bool:
        need = self.params["wait_for_subscribers"]
        return all(pub.get_subscription_count() >= need for pub in self.pubs.values())

    def _tick(self) -> None:
        if self.done.done():
            return
        now = time.monotonic()
        if self._t0 is None:
            if not self._subscribed():
                if now - self._t_created > self.params["match_timeout"]:
                    raise NcsLtlError(f"not every topic had {self.params['wait_for_subscribers']} subscribers "
                                      f"within {self.params['match_timeout']:g} s")
                return
            self._t0 = now
        elapsed_ns = (now - self._t0) * 1e9 * self.rate
        while self._next < len(self.messages):
            m = self.messages[self._next]
            if m.log_time - self._t0_bag > elapsed_ns:
                return
            if self.clock_pub is not None and m.log_time != self._last_clock:
                clock = M.message_class(M.TYPE_CLOCK)()
                clock.clock.sec, clock.clock.nanosec = M.stamp_of(max(0, m.log_time))
                self.clock_pub.publish(clock)
                self._last_clock = m.log_time
            self.pubs[m.topic].publish(m.data)
            self.sent[m.topic] += 1
            self._next += 1
        self._timer.cancel()
        self.get_logger().info("replay over: " + ", ".join(f"{t} {c}" for t, c in self.sent.items()))
        # Every subscriber must have the messages before the writers go: wait for DDS acknowledgements
        # (they come with Fast DDS's periodic heartbeat, so this takes up to a few seconds).
        from rclpy.duration import Duration

        zero = Duration(seconds=0)
        finish_when(self, 0, lambda: all(p.wait_for_all_acked(zero) for p in self.pubs.values()), 10.0)


def main(args: Sequence[str] | None = None) -> int:
    """``ros2 run ncs_ltl replay <bag> [--rate R]`` / ``ncs-ltl-replay <bag>``."""
    logging_to_stdout()  # before remove_ros_args, which starts rcutils logging
    argv = list(sys.argv if args is None else args)
    user = remove_ros_args(argv)[1:]
    if any(a in ("-h", "--help") for a in user):
        return run_node(lambda a: ReplayNode(), argv, kind="replay", params=PARAMS, summary=SUMMARY,
                        positional="[BAG] [--rate R] ")
    parser = argparse.ArgumentParser(prog="ncs-ltl-replay", description="republish a recorded run", add_help=False)
    parser.add_argument("bag", nargs="?", default=None, help="bag folder or .mcap file")
    parser.add_argument("-r", "--rate", type=float, default=None, help="playback rate factor")
    try:
        ns = parser.parse_args(user)
    except SystemExit:
        return 2
    return run_node(lambda a: ReplayNode(bag=ns.bag, rate=ns.rate), argv, kind="replay", params=PARAMS,
                    summary=SUMMARY, positional="[BAG] [--rate R] ")


if __name__ == "__main__":
    sys.exit(main())
