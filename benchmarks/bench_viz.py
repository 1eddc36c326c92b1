# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""What the visualisation topics add per step: messages, bytes, and the cost of building them (issue 11).

Plays the offline run of phi1 (800 steps by default) through
:func:`ncs_ltl.ros.live.stream_run` into a bag, then prints per topic: messages
per step, mean and total CDR bytes, and the time to build one message and turn
it into bytes on the two paths a node can take (rclpy: ``to_msg`` then
``serialize_message``, which ``publish`` does in C; mcap_ros2: ``encode``). The
last lines compare the visualisation topics with the run's own traffic
(state, packet, ground truth), which is what the recorder handles today; the
20 % throughput target of the issue is measured on the networked run in
``bench_network.py`` once the nodes publish these topics.

Usage: ``.venv/bin/python benchmarks/bench_viz.py [--steps 800] [--repeat 300]``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ncs_ltl.abstraction.build import build_abstraction  # noqa: E402
from ncs_ltl.config import load_scenario  # noqa: E402
from ncs_ltl.planning import plan  # noqa: E402
from ncs_ltl.ros import viz as V  # noqa: E402
from ncs_ltl.ros.bag import read_bag  # noqa: E402
from ncs_ltl.ros.live import TRAFFIC, stream_run  # noqa: E402
from ncs_ltl.simulation import PAPER_FORMULAS, simulate  # noqa: E402


def _time(fn, repeat: int) -> float:
    t = time.perf_counter()
    for _ in range(repeat):
        fn()
    return (time.perf_counter() - t) / repeat * 1e6


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=800)
    ap.add_argument("--repeat", type=int, default=300)
    args = ap.parse_args()
    sc = load_scenario(ROOT / "config" / "paper_example.yaml")
    ab = build_abstraction(sc)
    pl = plan(ab, PAPER_FORMULAS["phi1"])
    res = simulate(sc, ab, pl, args.steps, "uniform", 0)
    with tempfile.TemporaryDirectory() as tmp:
        bag_path = Path(tmp) / "bag"
        summary = stream_run(sc, ab, res, bag_path, formula="phi1", rate=0, say=lambda s: None)
        bag = read_bag(bag_path)
    sizes: dict[str, list[int]] = {}
    last: dict[str, bytes] = {}
    for m in bag.messages:
        sizes.setdefault(m.topic, []).append(len(m.data))
        last[m.topic] = m.data
    types = dict(bag.topics)

    try:
        from rclpy.serialization import serialize_message
    except ImportError:  # pragma: no cover - without the ROS wheels only the mcap_ros2 path is timed
        serialize_message = None
    steps = res.steps
    traffic = {"/" + t for t in TRAFFIC}
    print(f"phi1, {steps} steps, {res.transmissions} transmissions; offline stream wrote "
          f"{sum(summary.counts.values())} messages in {summary.wall_time_s:.2f} s (shared machine)")
    head = f"{'topic':<20} {'type':<37} {'msg/step':>8} {'mean B':>8} {'B/step':>8} {'total kB':>9} " \
           f"{'rclpy us':>9} {'mcap us':>8}"
    print(head)
    print("-" * len(head))
    tot = {"viz": [0.0, 0.0, 0.0], "traffic": [0.0, 0.0, 0.0]}
    for topic in sorted(sizes, key=lambda t: (t in traffic, t)):
        s = np.array(sizes[topic])
        tname = types[topic]
        sample = bag.decoded(topic)[-1]
        t_mcap = t_rclpy = float("nan")
        data = _as_dict(sample)
        reps = max(3, args.repeat // (50 if s.mean() > 5000 else 1))
        t_mcap = _time(lambda: V.encode(tname, data), reps)
        if serialize_message is not None:
            t_rclpy = _time(lambda: serialize_message(V.to_msg(tname, data)), reps)
        rate = s.size / (steps + 1)
        group = "traffic" if topic in traffic else "viz"
        tot[group][0] += rate
        tot[group][1] += s.sum() / (steps + 1)
        tot[group][2] += rate * (t_rclpy if t_rclpy == t_rclpy else t_mcap)
        print(f"{topic:<20} {tname:<37} {rate:>8.3f} {s.mean():>8.0f} {s.sum() / (steps + 1):>8.1f} "
              f"{s.sum() / 1e3:>9.1f} {t_rclpy:>9.1f} {t_mcap:>8.1f}")
    for group, (rate, bps, us) in tot.items():
        print(f"{'all ' + group:<58} {rate:>8.3f} {'':>8} {bps:>8.1f}   build+serialise ~{us:.0f} us/step (rclpy path)")
    print("(the scene is one message at the start; the path one at the end: O(k) bytes once, not per step)")
    return 0


def _as_dict(msg) -> dict:
    """A decoded mcap_ros2 message as the nested dict the builders produce (for timing them)."""
    if hasattr(msg, "__slots__"):
        return {k: _as_dict(getattr(msg, k)) for k in msg.__slots__}
    if isinstance(msg, list):
        return [_as_dict(v) for v in msg]  # type: ignore[return-value]
    return msg


if __name__ == "__main__":
    sys.exit(main())
