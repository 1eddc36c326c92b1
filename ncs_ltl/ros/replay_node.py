"""The replay node: republish a recorded run on its topics with the recorded timing, like ``ros2 bag play``.

Messages are published as the CDR bytes stored in the bag (serialized
publishing), in recording order, message ``i`` at ``(t_i - t_0) / rate`` seconds
after the start, where ``t_i`` is its recorded (reception) time. Each topic
gets the QoS it was recorded with (the profiles of
:data:`ncs_ltl.ros.messages.TOPICS` for this package's topics). With
``wait_for_subscribers`` = N it waits until every topic has N subscribers
before the first message (so a recorder started alongside misses nothing).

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

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from rclpy.utilities import remove_ros_args

from ..errors import NcsLtlError
from . import messages as M
from .bag import read_bag
from .common import NodeParameterError, Param, declare, finish, run_node

PARAMS = (
    Param("bag", "", "bag folder (or .mcap file) to replay"),
    Param("rate", 1.0, "playback rate factor (2 = twice as fast)", minimum=1e-6),
    Param("wait_for_subscribers", 0, "subscribers every topic must have before the first message", minimum=0),
    Param("match_timeout", 60.0, "seconds to wait for those subscribers", minimum=0.1),
    Param("topics", "", "comma-separated topics to replay ('' = all)"),
)


def _type_class(type_name: str) -> type:
    try:
        return M.message_class(type_name)
    except KeyError:
        pkg, kind, name = type_name.split("/")
        try:
            return getattr(importlib.import_module(f"{pkg}.{kind}"), name)
        except (ImportError, AttributeError):
            raise NcsLtlError(f"bag topic type {type_name} is not installed") from None


def _qos(topic: str, recorded: list, count: int) -> QoSProfile:
    """The topic's QoS, with a history deep enough for every message of the bag (a writer's depth
    does not affect matching, and a fast replay must not overwrite messages not yet acknowledged)."""
    if topic in M.TOPICS:
        return M.qos_profile(topic, max(M.TOPICS[topic].depth, count))
    q = recorded[0] if recorded else {}
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=max(int(q.get("depth", 100) or 100), count),
        reliability=ReliabilityPolicy.BEST_EFFORT if q.get("reliability") == "best_effort"
        else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if q.get("durability") == "transient_local"
        else DurabilityPolicy.VOLATILE)


class ReplayNode(Node):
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

    def __init__(self, bag: str | None = None, rate: float | None = None, **kwargs: Any) -> None:
        super().__init__("replay", **kwargs)
        self.done = Future()
        p = declare(self, PARAMS)
        bag_path = bag or p["bag"]
        if not bag_path:
            raise NodeParameterError("no bag given (ncs-ltl-replay <bag>, or the parameter 'bag')")
        self.rate = p["rate"] if rate is None else rate
        if not self.rate > 0:
            raise NodeParameterError(f"rate: must be positive, got {self.rate!r}")
        self.params = p
        self.bag = read_bag(bag_path)
        wanted = {t.strip() for t in p["topics"].split(",") if t.strip()}
        unknown = wanted - set(self.bag.topics)
        if unknown:
            raise NodeParameterError(f"parameter 'topics': {sorted(unknown)[0]} is not in the bag")
        self.messages = [m for m in self.bag.messages if not wanted or m.topic in wanted]
        if not self.messages:
            raise NodeParameterError(f"{bag_path}: nothing to replay (no messages)")
        self.pubs = {t: self.create_publisher(_type_class(ty), t,
                                              _qos(t, self.bag.qos.get(t, []), self.bag.count(t)))
                     for t, ty in self.bag.topics.items() if not wanted or t in wanted}
        self.sent = {t: 0 for t in self.pubs}
        self._next = 0
        self._t0_bag = self.messages[0].log_time
        self._t0: float | None = None
        self._t_created = time.monotonic()
        self._timer = self.create_timer(0.001, self._tick)
        self.get_logger().info(f"replaying {len(self.messages)} messages of {self.bag.path} at rate {self.rate:g}"
                               + (" (bag was cut short)" if self.bag.truncated else ""))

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
            self.pubs[m.topic].publish(m.data)
            self.sent[m.topic] += 1
            self._next += 1
        self._timer.cancel()
        self.get_logger().info("replay over: " + ", ".join(f"{t} {c}" for t, c in self.sent.items()))
        finish(self, self.done, 0, list(self.pubs.values()))


def main(args: Sequence[str] | None = None) -> int:
    """``ros2 run ncs_ltl replay <bag> [--rate R]`` / ``ncs-ltl-replay <bag>``."""
    argv = list(sys.argv if args is None else args)
    parser = argparse.ArgumentParser(prog="ncs-ltl-replay", description="republish a recorded run")
    parser.add_argument("bag", nargs="?", default=None, help="bag folder or .mcap file")
    parser.add_argument("-r", "--rate", type=float, default=None, help="playback rate factor")
    ns = parser.parse_args(remove_ros_args(argv)[1:])
    return run_node("replay", lambda a: ReplayNode(bag=ns.bag, rate=ns.rate), argv)


if __name__ == "__main__":
    sys.exit(main())
