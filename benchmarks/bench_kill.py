# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Benchmark of the recorder's crash safety: what a ``kill -9`` loses, one recorder at a time.

Each run starts plant, controller, a survivor recorder and one victim recorder
as separate processes (:class:`ncs_ltl.ros.network.NodeGraph`), kills the victim
with SIGKILL at a seeded random moment of the run, and compares its bag, read
with the plain MCAP reader, with the survivor's:

- the victim's bag opens and holds, per topic, a contiguous run of the
  survivor's messages (no hole);
- the loss window: how long before the kill the first message the victim lacks
  was published (DDS source timestamps, wall clock); messages published after
  the kill do not count;
- the delivery delay the victim saw (reception minus source time, largest).

The recorder commits every ``flush_period`` (0.1 s): the target is a loss window
of at most ``flush_period`` plus the delivery delay plus 50 ms of scheduling.
``test/test_kill9.py`` kills ten recorders of one run (structure, and a starved
process's allowance); the figure lives here, with one victim per run so that the
machine is not what is measured.

Usage: ``.venv/bin/python benchmarks/bench_kill.py [--runs 10] [--flush-period 0.1]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ncs_ltl.abstraction.system import save_abstraction  # noqa: E402
from ncs_ltl.config import load_scenario  # noqa: E402
from ncs_ltl.ros.bag import read_bag  # noqa: E402
from ncs_ltl.ros.network import NodeGraph, free_domain_id  # noqa: E402

LIVE = ("/ncs/state", "/ncs/packet", "/ncs/ground_truth")
SCHEDULING_S = 0.05


def _wait(predicate, timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > end:
            raise RuntimeError(f"not reached within {timeout:g} s: {what}")
        time.sleep(0.02)


def one_run(abstraction: Path, tmp: Path, moment: float, flush: float) -> dict:
    """Kill the victim ``moment`` seconds after the plant's k = 0; the loss window and the delay it saw."""
    from mcap.reader import make_reader

    g = NodeGraph(free_domain_id(), tmp)
    try:
        g.start("survivor", "recorder", bag=tmp / "survivor", use_sim_time=True)
        g.start("victim", "recorder", bag=tmp / "victim", flush_period=flush)
        g.start("controller", "controller", abstraction=abstraction, formula="phi1")
        _wait(lambda: all("recording to" in g.log(n) for n in ("survivor", "victim")), 120, "recorders up")
        # wait_for_recorder: the plant starts once a recorder heard every topic; both were up before it started
        g.start("plant", "plant", abstraction=abstraction, formula="phi1", steps=300, seed=2, time_scale=0.3,
                late_packet="wait")
        _wait(lambda: "starting at k" in g.log("plant"), 120, "the run started")
        time.sleep(moment)
        t_kill = time.time_ns()
        g.kill("victim")
        if g.wait("plant", 240) != 0 or g.wait("survivor", 60) != 0:
            raise RuntimeError("the run did not end cleanly")
    finally:
        g.close()
    ref = {t: [m for m in read_bag(tmp / "survivor").messages if m.topic == t] for t in LIVE}
    with open(tmp / "victim" / "victim_0.mcap", "rb") as f:
        msgs = [(c.topic, m) for _, c, m in make_reader(f).iter_messages(log_time_order=False)]
    first_heard = min(m.publish_time for _, m in msgs)
    delay = max((m.log_time - m.publish_time) / 1e9 for t, m in msgs if t in LIVE)
    window, lost = 0.0, 0
    for topic in LIVE:
        mine = [m.data for t, m in msgs if t == topic]
        theirs = [m.data for m in ref[topic]]
        j = theirs.index(mine[0]) if mine else len(theirs)
        if mine != theirs[j:j + len(mine)]:
            raise RuntimeError(f"{topic}: the victim's bag has a hole")
        gone = [m for m in ref[topic][j + len(mine):] if first_heard <= m.publish_time < t_kill]
        lost += len(gone)
        if gone:
            window = max(window, (t_kill - min(m.publish_time for m in gone)) / 1e9)
    return {"moment": moment, "lost": lost, "window": window, "delay": delay, "kept": len(msgs)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--seed", type=int, default=91)
    ap.add_argument("--flush-period", type=float, default=0.1)
    args = ap.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    rng = np.random.default_rng(args.seed)
    from ncs_ltl.abstraction.build import build_abstraction

    with tempfile.TemporaryDirectory() as tmpname:
        tmp = Path(tmpname)
        ab = save_abstraction(build_abstraction(load_scenario(ROOT / "config" / "paper_example.yaml")),
                              tmp / "abstraction.json")
        rows = []
        for i in range(args.runs):
            (tmp / f"run{i}").mkdir()
            rows.append(one_run(ab, tmp / f"run{i}", float(rng.uniform(0.3, 3.0)), args.flush_period))
    load = os.getloadavg()[0]
    print(f"\nkill -9 of a recorder, {args.runs} runs (flush_period {args.flush_period:g} s; "
          f"load average {load:.1f} on {os.cpu_count()} cores)\n")
    print("| run | killed at (s after k = 0) | messages kept | lost (published before the kill) "
          "| loss window (s) | delivery delay (s) | target: window ≤ flush + delay + 0.05 s |")
    print("|---|---|---|---|---|---|---|")
    for i, r in enumerate(rows):
        ok = r["window"] <= args.flush_period + r["delay"] + SCHEDULING_S
        print(f"| {i} | {r['moment']:.2f} | {r['kept']} | {r['lost']} | {r['window']:.3f} | {r['delay']:.3f} "
              f"| {'met' if ok else 'MISSED'} |")
    windows = [r["window"] for r in rows]
    print(f"\nloss window: median {statistics.median(windows):.3f} s, largest {max(windows):.3f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
