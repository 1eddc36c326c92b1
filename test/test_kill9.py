# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""kill -9 of each node at 10 random moments (seeded), on live runs of separate processes.

- **Recorders**: ten recorders record one run beside a survivor and are killed
  at ten random moments. Each killed bag must open with a plain MCAP reader
  (``mcap.reader.make_reader(f).iter_messages()``) and hold, on every topic, a
  contiguous run of what the survivor recorded (a recorder may match the plant
  after k = 0), with no hole. What a killed bag lacks is judged by publication
  time (the DDS source timestamps in the survivor's bag): every message
  published more than ``flush_period`` plus the delivery delay (measured in the
  killed bag: reception minus source time) plus :data:`BOUND_S` (a starved
  process's allowance) before the kill must be in it, unless the bag holds a
  newer message of another topic (then that topic was held back in DDS, waiting
  for a resend, and the recorder was committing). The killed recorders log
  on the wall clock (no ``use_sim_time``), so that a bag's log times are its
  reception times. The loss window itself is measured in
  ``benchmarks/bench_kill.py``.
- **Controllers**: the controller is killed ten times and restarted with
  ``resume:=true``: the run stays the offline run bit for bit, and the bag holds
  every packet the plant accepted from each instance (but for the one a killed
  instance may have published in its last moment, which only the plant got) and
  every packet the last one sent.
- **Plants**: the plant is killed ten times; nine times it is restarted with
  ``resume_from:=<the bag being recorded>`` and the run goes on as the offline
  run; after the tenth kill, the controller and the recorder notice the silence,
  close the bag and exit within 10 s.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytestmark = pytest.mark.alone  # scripts/test.sh runs these after the others, with nothing beside them

from ncs_ltl.planning import plan  # noqa: E402
from ncs_ltl.ros.bag import load_run, read_bag  # noqa: E402
from ncs_ltl.ros.network import NodeGraph, free_domain_id  # noqa: E402
from ncs_ltl.simulation import PAPER_FORMULAS, simulate  # noqa: E402

#: The recorder's commit period, and the test's allowance for a starved process (seconds), on top of the commit
#: period and the delivery delay measured in the killed recorder's own bag. Eleven recorders on two loaded cores can
#: go a second without being scheduled (0.92 s seen under the full suite beside other jobs; 2.21 s once, with 2.19 s
#: allowed, in a fresh-clone CI run), so the test proves
#: periodic commits (a recorder that commits only at close loses seconds), and the loss window itself is measured,
#: one recorder at a time, by ``benchmarks/bench_kill.py`` (a timing figure belongs in a benchmark).
FLUSH_PERIOD, BOUND_S = 0.1, 3.0
#: The run's volatile topics (the announcements are transient-local: received late by design).
LIVE = ("/ncs/state", "/ncs/packet", "/ncs/ground_truth")


@pytest.fixture()
def graph(tmp_path, monkeypatch):
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    g = NodeGraph(free_domain_id(), tmp_path)
    yield g
    g.close()


def _wait(predicate, timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > end:
            raise AssertionError(f"not reached within {timeout:g} s: {what}")
        time.sleep(0.05)


def _wait_exit(graph: NodeGraph, name: str, timeout: float = 240.0) -> int:
    return graph.wait(name, timeout)


def test_recorders_killed_at_10_random_moments_leave_bags_a_plain_reader_reads(graph, tmp_path,
                                                                               paper_abstraction_path):
    from mcap.reader import make_reader

    rng = np.random.default_rng(91)
    steps = 800  # 0.015 s a step (time_scale 0.3 of 0.05 s): 12 s, past the last kill
    graph.start("survivor", "recorder", bag=tmp_path / "survivor", use_sim_time=True)
    for i in range(10):  # wall-clock log times: a bag's log times are its reception times
        graph.start(f"rec{i}", "recorder", bag=tmp_path / f"rec{i}", flush_period=FLUSH_PERIOD)
    graph.start("controller", "controller", abstraction=paper_abstraction_path, formula="phi1")
    _wait(lambda: all("recording to" in graph.log(n) for n in graph.procs if n.startswith(("rec", "surv"))), 120,
          "eleven recorders up")
    graph.start("plant", "plant", abstraction=paper_abstraction_path, formula="phi1", steps=steps, seed=2,
                time_scale=0.3, late_packet="wait")
    _wait(lambda: "starting at k" in graph.log("plant"), 120, "the run started")
    t0 = time.time()
    moments = sorted(rng.uniform(0.3, 9.0, size=10))  # most after BOUND_S, where a close-only commit would fail
    kills = {}
    for i, dt in enumerate(moments):
        time.sleep(max(0.0, t0 + dt - time.time()))
        kills[i] = time.time_ns()
        graph.kill(f"rec{i}")
    assert graph.wait("plant", 240) == 0 and graph.wait("survivor", 60) == 0

    full = read_bag(tmp_path / "survivor")
    assert not full.truncated
    by_topic: dict[str, list] = {}
    for m in full.messages:
        by_topic.setdefault(m.topic, []).append(m)
    worst = 0.0
    for i, t_kill in kills.items():
        with open(tmp_path / f"rec{i}" / f"rec{i}_0.mcap", "rb") as f:
            msgs = [(c.topic, m) for _, c, m in make_reader(f).iter_messages(log_time_order=False)]
        got: dict[str, list] = {}
        for topic, m in msgs:
            got.setdefault(topic, []).append(m)
        # A recorder started beside ten others may match the plant's writers after k = 0 (the plant waits for one
        # recorder, not for all): what it holds on a topic is a contiguous run of the survivor's messages, from
        # the first it received; loss is judged from then on (from its first message on any topic, if none).
        first_heard = min(m.publish_time for _, m in msgs)
        starts = {}
        for topic in LIVE:
            mine, ref = [m.data for m in got.get(topic, [])], [m.data for m in by_topic[topic]]
            j = ref.index(mine[0]) if mine else len(ref)
            assert mine == ref[j:j + len(mine)], (i, topic)   # contiguous: nothing missing in between
            starts[topic] = j
        # What it lost: the survivor's messages after the prefix that were *published* before the kill (the
        # survivor's publish times are the DDS source timestamps, on the wall clock). A message published at p
        # reaches the recorder at p + d and is committed within flush_period of that, so a lost one has
        # t_kill - p < flush_period + d. The delivery delay d is measured on this recorder's own messages
        # (reception minus source time): on a loaded machine it is what grows, not the commit period.
        delay = max([(m.log_time - m.publish_time) / 1e9 for topic, m in msgs if topic in LIVE], default=0.0)
        # A message older than that bound may still be missing from one topic while the recorder went on
        # committing the others: a reliable DDS reader hands a topic's samples over in order, so one lost on
        # the wire holds back that topic until the writer's next heartbeat has it resent (Fast DDS: every
        # 3 s; seen once under the full suite: 2.55 s on /ncs/packet). What the recorder commits is then
        # judged by the newest message it holds on any topic: a message published before that one was not
        # lost to a late commit.
        newest = max((m.publish_time for topic, m in msgs if topic in LIVE), default=0)
        for topic in LIVE:
            ref = by_topic[topic]
            after = starts[topic] + len(got.get(topic, []))
            lost = [m for m in ref[after:] if first_heard <= m.publish_time < t_kill and m.publish_time >= newest]
            assert all(m.publish_time > 10**18 for m in ref), "the survivor's publish times are source timestamps"
            if lost:
                gap = (t_kill - min(m.publish_time for m in lost)) / 1e9
                worst = max(worst, gap)
                assert gap < FLUSH_PERIOD + delay + BOUND_S, (i, topic, gap, delay)
    print(f"killed recorders: at most what was published in the last {worst:.3f} s before the kill lost")


def test_controller_killed_10_times_and_restarted_loses_no_packet(graph, tmp_path, paper_scenario, paper_abstraction,
                                                                  paper_abstraction_path):
    rng = np.random.default_rng(92)
    steps, seed = 500, 4
    bag = tmp_path / "bag"
    graph.start("recorder", "recorder", bag=bag, use_sim_time=True)
    graph.start("c0", "controller", abstraction=paper_abstraction_path, formula="phi1")
    graph.start("plant", "plant", abstraction=paper_abstraction_path, formula="phi1", steps=steps, seed=seed,
                time_scale=0.1, late_packet="wait", packet_timeout=0.2, max_resends=1000)
    _wait(lambda: "starting at k" in graph.log("plant"), 120, "the run started")
    for i in range(10):
        name = f"c{i}"
        _wait(lambda: "paired" in graph.log(name) or not graph.running("plant"), 120, f"{name} paired")
        time.sleep(float(rng.uniform(0.1, 0.5)))
        if not graph.running("plant"):
            break
        graph.kill(name)
        graph.start(f"c{i + 1}", "controller", abstraction=paper_abstraction_path, formula="phi1", resume=True)
    assert graph.wait("plant", 240) == 0, graph.log("plant")
    t_end = time.monotonic()
    assert graph.wait("recorder", 60) == 0, graph.log("recorder")
    last = max((n for n in graph.procs if n.startswith("c")), key=lambda n: int(n[1:]))
    assert graph.wait(last, 60) == 0 and time.monotonic() - t_end < 10             # none left running after

    run = load_run(bag)
    sim = simulate(paper_scenario, paper_abstraction, plan(paper_abstraction, PAPER_FORMULAS["phi1"]), steps,
                   "uniform", seed)
    assert run.comm_steps.tolist() == sim.comm_steps.tolist()
    np.testing.assert_array_equal(run.trajectory()[0], sim.states)
    done = run.info("plant", "done")["counters"]
    kills = sum(1 for n in graph.procs if n.startswith("c")) - 1
    assert kills == 10 and len(run.controller_instances) == 11 and done["timeouts"] >= 10
    final = run.controller_info()
    # Every packet the plant applied is in the bag, except at most one per kill: the last one a killed
    # controller published. DDS hands a sample to its matched readers one after another, so a kill -9 between
    # the plant's copy and the recorder's leaves it with the plant alone (seen once in the full suite: "28
    # recorded, the plant accepted 29"). Such a packet's step is the last the killed instance answered.
    order = list(run.controller_instances)
    by_step = run.packets_by_step()
    steps = run.comm_steps.tolist()
    missing = [i for i, k in enumerate(steps) if k not in by_step]
    assert len(missing) <= kills, missing
    for i in missing:
        before = next((by_step[k] for k in reversed(steps[:i]) if k in by_step), None)
        after = next((by_step[k] for k in steps[i + 1:] if k in by_step), None)
        assert before is None or after is None or \
            order.index(after.binding.controller) > order.index(before.binding.controller), \
            f"step {steps[i]}: its packet is missing from the bag, and no controller was killed there"
    for inst, accepted in done["accepted_from"].items():
        recorded = sum(1 for p in run.packets if p.binding.controller == inst)
        assert recorded >= accepted - (0 if inst == final["instance"] else 1), (inst, recorded, accepted)
    assert final["instance"] == run.controller_instances[-1]
    assert sum(1 for p in run.packets if p.binding.controller == final["instance"]) == \
        final["counters"]["packets_sent"]                                    # every packet the last one sent
    assert run.bag.metadata["ncs_ltl.recording"]["complete"] == "true"


def test_plant_killed_10_times_resumes_from_the_bag_and_its_peers_end_when_it_is_gone(
        graph, tmp_path, paper_scenario, paper_abstraction, paper_abstraction_path):
    rng = np.random.default_rng(93)
    steps, seed = 700, 5
    bag = tmp_path / "bag"
    graph.start("recorder", "recorder", bag=bag, use_sim_time=True, plant_timeout=6.0)
    graph.start("controller", "controller", abstraction=paper_abstraction_path, formula="phi1", plant_timeout=6.0)
    common = dict(abstraction=paper_abstraction_path, formula="phi1", time_scale=0.3, late_packet="wait")
    graph.start("p0", "plant", steps=steps, seed=seed, **common)
    resumed_at = []
    for i in range(10):
        name = f"p{i}"
        _wait(lambda: "starting at k" in graph.log(name) or not graph.running(name), 120, f"{name} started")
        assert graph.running(name), graph.log(name)
        time.sleep(float(rng.uniform(0.2, 0.8)))
        graph.kill(name)
        t_kill = time.monotonic()
        if i < 9:
            graph.start(f"p{i + 1}", "plant", resume_from=bag, **common)
    # the plant is gone for good: the controller and the recorder notice, close the bag and exit
    rc_rec, rc_ctl = graph.wait("recorder", 30), graph.wait("controller", 30)
    assert time.monotonic() - t_kill < 10, time.monotonic() - t_kill
    assert rc_rec == 4 and rc_ctl == 4
    assert "silent" in graph.last_error("recorder") and "silent" in graph.last_error("controller")
    for i in range(1, 10):
        line = next(ln for ln in graph.log(f"p{i}", 100000).splitlines() if "resumed at k" in ln)
        resumed_at.append(int(line.split("resumed at k = ")[1].split(":")[0]))
    assert resumed_at == sorted(resumed_at) and resumed_at[-1] > 0

    from mcap.reader import make_reader

    with open(bag / "bag_0.mcap", "rb") as f:
        assert sum(1 for _ in make_reader(f).iter_messages()) > 0                 # a plain reader reads it
    run = load_run(bag)
    assert len(run.plant_instances) == 10 and not run.bag.truncated
    X, U = run.trajectory()
    K = X.shape[0] - 1
    sim = simulate(paper_scenario, paper_abstraction, plan(paper_abstraction, PAPER_FORMULAS["phi1"]), steps,
                   "uniform", seed)
    assert K > resumed_at[-1]
    np.testing.assert_array_equal(X, sim.states[:K + 1])                         # ten plants, one offline run
    assert run.comm_steps.tolist() == [k for k in sim.comm_steps.tolist() if k <= run.comm_steps.max()]
    assert run.bag.metadata["ncs_ltl.recording"]["complete"] == "false"
