# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The ROS 2 side in one process: message validation (pure), then one test per node on a private Context.

Each node test runs the node under test with a probe node in the same
private :class:`rclpy.context.Context` (its own ROS domain id, localhost
discovery) and checks what crosses the topics against the core functions
computed independently here. The probe plays the node's peers, bound to a run
of its own (see :mod:`ncs_ltl.ros.messages`), and also plays foreign peers.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402

from ncs_ltl.control import SelfTriggeredController  # noqa: E402
from ncs_ltl.errors import AbstractionError, NcsLtlError  # noqa: E402
from ncs_ltl.geometry import Polytope  # noqa: E402
from ncs_ltl.planning import plan  # noqa: E402
from ncs_ltl.ros import messages as M  # noqa: E402
from ncs_ltl.ros.bag import BagWriter, load_run, read_bag  # noqa: E402
from ncs_ltl.ros.common import NodeParameterError, free_domain_id  # noqa: E402
from ncs_ltl.simulation import PAPER_FORMULAS, Plant, make_disturbance, simulate  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
P_NS = 50_000_000
PHI1 = PAPER_FORMULAS["phi1"]
U_BOX = Polytope.from_box([-6.0, -6.0], [6.0, 6.0])
RUN, PLANT, CTL = "0123456789abcdef", "fedcba9876543210", "00112233aabbccdd"
PB = M.Binding(RUN, plant=PLANT)          # the probe's plant messages
CB = M.Binding(RUN, controller=CTL)       # the probe's controller messages


# ---------------------------------------------------------------- message validation (no graph)
def _pkt(k=4, inputs=((1.0, 2.0), (0.5, -6.0)), binding=CB, key=None):
    return M.packet_to_msg(k, np.array(inputs, dtype=float), P_NS, binding, key)


def _waiting(k=4, last_k=0, key=None, controller=CTL):
    return M.PacketExpectation(waiting_k=k, last_k=last_k, m=2, U=U_BOX, horizon=10, run=RUN, controller=controller,
                               key=key)


def test_packet_round_trip_and_acceptance():
    msg = _pkt()
    assert msg.header.frame_id == "map" and msg.joint_names == [f"run_{RUN}/ctl_{CTL}/u1", f"run_{RUN}/ctl_{CTL}/u2"]
    got = M.check_packet(msg, _waiting(), P_NS)
    assert isinstance(got, M.PacketMsg)
    assert (got.k, got.l_star, got.next_comm_step) == (4, 2, 6) and got.binding == CB
    np.testing.assert_array_equal(got.inputs, [[1.0, 2.0], [0.5, -6.0]])


@pytest.mark.parametrize("mutate, reason", [
    (lambda m: setattr(m.points[1], "effort", [1.0, 2.0, 3.0]), "malformed"),       # wrong length
    (lambda m: setattr(m, "points", []), "malformed"),                              # no inputs
    (lambda m: setattr(m.points[0], "effort", [float("nan"), 0.0]), "nonfinite"),
    (lambda m: setattr(m.points[1], "effort", [float("inf"), 0.0]), "nonfinite"),
    (lambda m: setattr(m.points[1], "effort", [6.5, 0.0]), "outside_U"),
    (lambda m: setattr(m.points[1].time_from_start, "nanosec", 7), "malformed"),
    (lambda m: setattr(m.header.stamp, "nanosec", m.header.stamp.nanosec + 1), "malformed"),  # off the grid
])
def test_malformed_packets_of_the_run_are_rejected(mutate, reason):
    msg = _pkt()
    mutate(msg)
    got = M.check_packet(msg, _waiting(), P_NS)
    assert isinstance(got, M.Rejection) and got.reason == reason, got


def test_foreign_packets_are_refused_per_source():
    other_run = M.check_packet(_pkt(binding=M.Binding("aaaaaaaaaaaaaaaa", controller=CTL)), _waiting(), P_NS)
    assert isinstance(other_run, M.Foreign) and other_run.source == f"run aaaaaaaaaaaaaaaa controller {CTL}"
    impostor = M.check_packet(_pkt(binding=M.Binding(RUN, controller="bbbbbbbbbbbbbbbb")), _waiting(), P_NS)
    assert isinstance(impostor, M.Foreign) and "bbbbbbbbbbbbbbbb" in impostor.source
    unbound = _pkt()
    unbound.joint_names = ["u1", "u2"]
    assert M.check_packet(unbound, _waiting(), P_NS) == M.Foreign(M.UNBOUND)
    assert isinstance(M.check_packet(_pkt(), _waiting(controller=""), P_NS), M.Foreign)  # not paired yet


def test_authenticated_packets_need_the_key():
    key, other = b"k" * 32, b"x" * 32
    assert isinstance(M.check_packet(_pkt(key=key), _waiting(key=key), P_NS), M.PacketMsg)
    for msg in (_pkt(), _pkt(key=other)):                                       # no tag, a tag of another key
        got = M.check_packet(msg, _waiting(key=key), P_NS)
        assert isinstance(got, M.Foreign) and got.source.endswith("(bad or missing tag)")
    forged = _pkt(key=key)
    forged.points[0].effort = [6.0, 6.0]                                        # the binding copied, inputs changed
    assert isinstance(M.check_packet(forged, _waiting(key=key), P_NS), M.Foreign)
    info = M.info_to_msg("controller", "ready", {"run_id": RUN, "formula": "F p1"}, 0, CTL, key)
    assert M.info_authentic(info, key) and not M.info_authentic(info, other)
    info.status[0].values[1].value = "F p2"
    assert not M.info_authentic(info, key)


def test_packet_steps():
    assert M.check_packet(_pkt(k=2), _waiting(), P_NS).reason == "stale"
    assert M.check_packet(_pkt(k=9), _waiting(), P_NS).reason == "future"
    assert M.check_packet(_pkt(k=0), _waiting(), P_NS).reason == "duplicate"     # already applied
    idle = M.PacketExpectation(None, 4, 2, U_BOX, 10, RUN, CTL)                  # applying inputs, not waiting
    assert M.check_packet(_pkt(k=4), idle, P_NS).reason == "duplicate"
    assert M.check_packet(_pkt(k=2), idle, P_NS).reason == "stale"
    assert M.check_packet(_pkt(k=8), idle, P_NS).reason == "future"
    long = _pkt(inputs=[(0.0, 0.0)] * 11)
    assert M.check_packet(long, _waiting(), P_NS).reason == "malformed"           # l* > H


def test_state_validation():
    n = 2

    def st(k, x=(1.0, 2.0), binding=PB):
        return M.state_to_msg(k, np.array(x), P_NS, binding)

    def exp(last_k=None, ncs=None, **kw):
        return M.StateExpectation(last_k, ncs, n, run=RUN, **kw)

    assert st(0).header.frame_id == "map" and st(3).header.stamp.nanosec == 150_000_000  # t_k = k h
    assert isinstance(M.check_state(st(0), exp(), P_NS), M.StateMsg)
    assert M.check_state(st(3), exp(), P_NS).reason == "future"
    assert isinstance(M.check_state(st(9), exp(5, 9), P_NS), M.StateMsg)        # the requested step
    assert isinstance(M.check_state(st(5), exp(5, 9), P_NS), M.StateMsg)        # a resend: answered again
    assert M.check_state(st(4), exp(5, 9), P_NS).reason == "stale"
    assert M.check_state(st(7), exp(5, 9), P_NS).reason == "future"
    assert isinstance(M.check_state(st(12), exp(5, 9, any_later=True), P_NS), M.StateMsg)  # real time resync
    assert isinstance(M.check_state(st(3), exp(resume=True), P_NS), M.StateMsg)  # a restarted controller
    assert M.check_state(st(9, (1.0, 2.0, 3.0)), exp(5, 9), P_NS).reason == "malformed"
    assert M.check_state(st(9, (np.nan, 2.0)), exp(5, 9), P_NS).reason == "nonfinite"
    assert isinstance(M.check_state(st(0, binding=M.Binding("aaaaaaaaaaaaaaaa", plant=PLANT)), exp(), P_NS),
                      M.Foreign)                                               # another plant's run
    assert isinstance(M.check_state(st(0), M.StateExpectation(None, None, n), P_NS), M.Foreign)  # not paired


# ---------------------------------------------------------------- one process, private context
@pytest.fixture()
def ctx(monkeypatch):
    """A private Context on a domain no participant on this host uses, with localhost discovery."""
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    context = Context()
    rclpy.init(context=context, domain_id=free_domain_id())
    executor = SingleThreadedExecutor(context=context)
    nodes = []
    yield context, executor, nodes
    for node in nodes:
        node.destroy_node()
    executor.shutdown()
    rclpy.try_shutdown(context=context)


def spin_until(executor, predicate, timeout=30.0):
    """Spin until ``predicate()`` holds; a failure guard, not a timing claim."""
    end = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > end:
            raise AssertionError("condition not reached while spinning")
        executor.spin_once(timeout_sec=0.01)


def _add(ctx_tuple, node):
    _, executor, nodes = ctx_tuple
    nodes.append(node)
    executor.add_node(node)
    return node


class Probe:
    """A plain node that plays the peers of the node under test (publishers, subscribers, announcements)."""

    def __init__(self, ctx_tuple, name="probe"):
        self.node = _add(ctx_tuple, rclpy.create_node(name, context=ctx_tuple[0]))
        self.infos: list = []
        self.node.create_subscription(M.message_class(M.TYPE_RUN_INFO), M.TOPIC_RUN_INFO,
                                      lambda m: self.infos.append(M.info_from_msg(m)), M.qos_profile(M.TOPIC_RUN_INFO))
        self.info_pub = self.node.create_publisher(M.message_class(M.TYPE_RUN_INFO), M.TOPIC_RUN_INFO,
                                                   M.writer_qos(M.TOPIC_RUN_INFO))

    def announce(self, node, event, values, instance, key=None):
        self.info_pub.publish(M.info_to_msg(node, event, values, 0, instance, key))

    def pub(self, topic):
        return self.node.create_publisher(M.message_class(M.TOPICS[topic].type_name), topic, M.writer_qos(topic))

    def sub(self, topic, fn):
        return self.node.create_subscription(M.message_class(M.TOPICS[topic].type_name), topic, fn,
                                             M.qos_profile(topic))

    def heard(self, node, event, **values):
        return [v for n, e, v in self.infos if n == node and e == event
                and all(v.get(k) == want for k, want in values.items())]


@pytest.fixture(scope="module")
def phi1_plan(paper_abstraction):
    return plan(paper_abstraction, PHI1)


@pytest.fixture(scope="module")
def ab_sha(paper_abstraction_path):
    return hashlib.sha256(paper_abstraction_path.read_bytes()).hexdigest()


def test_controller_node_answers_its_plant_like_the_core_controller(ctx, paper_scenario, paper_abstraction,
                                                                    paper_abstraction_path, phi1_plan, ab_sha):
    from ncs_ltl.ros.controller_node import ControllerNode

    context, executor, _ = ctx
    node = _add(ctx, ControllerNode(context=context, parameter_overrides=[
        Parameter("abstraction", value=str(paper_abstraction_path)), Parameter("formula", value="phi1")]))
    probe = Probe(ctx)
    packets = []
    probe.sub(M.TOPIC_PACKET, lambda m: packets.append(M.packet_from_msg(m, P_NS)))
    pub = probe.pub(M.TOPIC_STATE)
    plant_info = {"run_id": RUN, "scenario_digest": paper_scenario.digest, "abstraction_sha256": ab_sha,
                  "period_ns": P_NS, "wait_for_recorder": False}
    probe.announce("plant", "waiting", {"run_id": "aaaaaaaaaaaaaaaa", **{**plant_info, "run_id": "aaaaaaaaaaaaaaaa",
                                                                         "abstraction_sha256": "0" * 64}}, "1" * 16)
    probe.announce("plant", "waiting", plant_info, PLANT)
    spin_until(executor, lambda: probe.heard("controller", "ready", run_id=RUN, packet_subscribers=1)
               and pub.get_subscription_count() >= 1)
    ready = probe.heard("controller", "ready", run_id=RUN)[-1]
    assert ready["scenario_digest"] == paper_scenario.digest and ready["instance"] == node.instance
    assert ready["plan"] == {"prefix": list(phi1_plan.prefix), "cycle": list(phi1_plan.cycle)}
    assert ready["abstraction_sha256"] == ab_sha
    assert not probe.heard("controller", "ready", run_id="aaaaaaaaaaaaaaaa")    # another abstraction: not paired

    core = SelfTriggeredController(paper_abstraction, phi1_plan.prefix, phi1_plan.cycle, paper_scenario.horizon)
    x0 = paper_scenario.x0
    bad = [M.state_to_msg(0, np.array([1.0, 2.0, 3.0]), P_NS, PB),                # wrong length
           M.state_to_msg(0, np.array([np.nan, 0.0]), P_NS, PB),                  # NaN
           M.state_to_msg(5, x0, P_NS, PB),                                       # first state not at k = 0
           M.state_to_msg(0, x0 + 1, P_NS, M.Binding("aaaaaaaaaaaaaaaa", plant=PLANT)),  # another run: foreign
           M.state_to_msg(0, x0 + 1, P_NS, M.Binding(RUN))]                       # no plant instance: unbound
    unbound = M.state_to_msg(0, x0 + 1, P_NS, PB)
    unbound.name = ["x1", "x2"]
    for m in bad + [unbound]:
        pub.publish(m)
    pub.publish(M.state_to_msg(0, x0, P_NS, PB))
    spin_until(executor, lambda: len(packets) == 1)
    expect0 = core.packet(0, x0)
    np.testing.assert_array_equal(packets[0].inputs, expect0.inputs)
    assert packets[0].k == 0 and packets[0].next_comm_step == expect0.next_comm_step
    assert packets[0].binding == M.Binding(RUN, controller=node.instance)       # bound to the run and itself

    pub.publish(M.state_to_msg(0, x0, P_NS, PB))                                  # a resend: answered again
    spin_until(executor, lambda: len(packets) == 2)
    np.testing.assert_array_equal(packets[1].inputs, expect0.inputs)

    k1 = expect0.next_comm_step
    x1 = x0 + np.array([0.05, -0.02])
    pub.publish(M.state_to_msg(k1 + 3, x1, P_NS, PB))                             # a step it did not ask for
    pub.publish(M.state_to_msg(k1, x1, P_NS, PB))
    spin_until(executor, lambda: len(packets) == 3)
    np.testing.assert_array_equal(packets[2].inputs, core.packet(k1, x1).inputs)
    assert node.counters["rejected"] == {**M.counters_template(), "malformed": 1, "nonfinite": 1, "future": 2}
    assert dict(node.counters["foreign"]) == {f"run aaaaaaaaaaaaaaaa plant {PLANT}": 1, M.UNBOUND: 2}
    assert node.counters["packets_sent"] == 3 and node.counters["resends_answered"] == 1

    probe.announce("plant", "done", {"run_id": "aaaaaaaaaaaaaaaa"}, "1" * 16)     # another plant's end: ignored
    probe.announce("plant", "done", {"run_id": RUN, "steps": 10}, PLANT)
    spin_until(executor, lambda: node.done.done())
    assert node.done.result() == 0
    spin_until(executor, lambda: probe.heard("controller", "done", run_id=RUN))


def test_plant_node_applies_only_its_controllers_valid_packets(ctx, paper_scenario, paper_abstraction,
                                                               paper_abstraction_path, phi1_plan, ab_sha):
    from ncs_ltl.ros.plant_node import PlantNode

    context, executor, _ = ctx
    steps, seed = 60, 7
    node = _add(ctx, PlantNode(context=context, parameter_overrides=[
        Parameter("abstraction", value=str(paper_abstraction_path)), Parameter("steps", value=steps),
        Parameter("seed", value=seed), Parameter("wait_for_recorder", value=False),
        Parameter("packet_timeout", value=30.0), Parameter("done_timeout", value=0.5)]))
    probe = Probe(ctx)
    core = SelfTriggeredController(paper_abstraction, phi1_plan.prefix, phi1_plan.cycle, paper_scenario.horizon)
    states, truth, clock = [], [], []
    pk_pub = probe.pub(M.TOPIC_PACKET)
    run = node.run_id
    mine = M.Binding(run, controller=CTL)
    impostor = M.Binding(run, controller="bbbbbbbbbbbbbbbb")

    def answer(msg):
        st = M.state_from_msg(msg, P_NS)
        states.append(st)
        pk = core.packet(st.k, st.x)
        pk_pub.publish(M.packet_to_msg(st.k, np.full_like(pk.inputs, 6.0), P_NS, impostor))  # first, always
        if len(states) == 1:  # the first answer is broken: the plant must ask again
            bad = M.packet_to_msg(st.k, pk.inputs, P_NS, mine)
            bad.points[0].effort = [float("nan"), 0.0]
            pk_pub.publish(bad)
            return
        if len(states) == 3:  # outside U first, then the right packet
            pk_pub.publish(M.packet_to_msg(st.k, np.full_like(pk.inputs, 7.0), P_NS, mine))
            return
        good = M.packet_to_msg(st.k, pk.inputs, P_NS, mine)
        pk_pub.publish(good)
        if len(states) == 5:  # echoes of this answer arrive after it was applied: counted, no resend
            pk_pub.publish(good)
            pk_pub.publish(M.packet_to_msg(st.k - 1, pk.inputs, P_NS, mine))

    probe.sub(M.TOPIC_STATE, answer)
    probe.sub(M.TOPIC_GROUND_TRUTH, lambda m: truth.append(M.state_from_msg(m, P_NS)))
    probe.node.create_subscription(M.message_class(M.TYPE_CLOCK), "/clock", lambda m: clock.append(m),
                                   M.qos_profile(M.TOPIC_CLOCK))
    spin_until(executor, lambda: probe.heard("plant", "waiting", run_id=run))
    waiting = probe.heard("plant", "waiting", run_id=run)[-1]
    assert waiting["abstraction_sha256"] == ab_sha and waiting["instance"] == node.instance
    ctl_info = {"run_id": run, "scenario_digest": paper_scenario.digest, "abstraction_sha256": ab_sha,
                "horizon": paper_scenario.horizon, "packet_subscribers": 1, "period_ns": P_NS, "formula": PHI1,
                "plants": [node.instance]}
    probe.announce("controller", "ready", {**ctl_info, "abstraction_sha256": "0" * 64}, "c" * 16)  # refused
    probe.announce("controller", "ready", {**ctl_info, "run_id": "aaaaaaaaaaaaaaaa"}, "d" * 16)     # not this run
    probe.announce("controller", "ready", ctl_info, CTL)
    spin_until(executor, lambda: node.done.done(), timeout=60)
    spin_until(executor, lambda: len(truth) == steps + 1)
    assert node.done.result() == 0
    assert probe.heard("plant", "start", run_id=run)[-1]["controller"] == CTL    # it paired with the right one

    sim = simulate(paper_scenario, paper_abstraction, phi1_plan, steps, "uniform", seed)
    np.testing.assert_array_equal(np.array([g.x for g in truth]), sim.states)   # nothing else was applied
    np.testing.assert_array_equal(np.array([g.u for g in truth[:-1]]), sim.inputs)
    assert [g.k for g in truth] == list(range(steps + 1))
    assert all(g.binding == M.Binding(run, plant=node.instance) for g in truth + states)
    assert sorted({s.k for s in states}) == sim.comm_steps.tolist()
    assert [s.k for s in states[:3]] == [0, 0, states[2].k] and states[3].k == states[2].k  # the two resends
    c = node.protocol.counters
    assert c["resends"] == 2 and c["states_sent"] == len(states) == sim.transmissions + 2
    assert c["rejected"] == {**M.counters_template(), "nonfinite": 1, "outside_U": 1, "duplicate": 1, "stale": 1}
    assert dict(c["foreign"]) == {f"run {run} controller bbbbbbbbbbbbbbbb": len(states)}
    ks = {(m.clock.sec * 10**9 + m.clock.nanosec) // P_NS for m in clock}
    assert ks <= set(range(steps + 1)) and steps in ks                          # /clock is t_k = k h


def test_plant_and_controller_nodes_match_simulate_with_the_adversary(ctx, paper_scenario, paper_abstraction,
                                                                      paper_abstraction_path):
    """With the adversarial disturbance, the networked run still equals the offline one (phi3, H = 6 here).

    The adversarial disturbance needs the controller's tube schedule: the plant builds it from the plan the
    controller announces.
    """
    from ncs_ltl.ros.controller_node import ControllerNode
    from ncs_ltl.ros.plant_node import PlantNode

    context, executor, _ = ctx
    ab = Parameter("abstraction", value=str(paper_abstraction_path))
    _add(ctx, ControllerNode(context=context, parameter_overrides=[ab, Parameter("formula", value="phi3"),
                                                                   Parameter("horizon", value=6)]))
    plant = _add(ctx, PlantNode(context=context, parameter_overrides=[
        ab, Parameter("steps", value=150), Parameter("disturbance", value="adversarial"),
        Parameter("wait_for_recorder", value=False)]))
    spin_until(executor, lambda: plant.done.done(), timeout=60)
    sim = simulate(paper_scenario, paper_abstraction, plan(paper_abstraction, PAPER_FORMULAS["phi3"]), 150,
                   "adversarial", 0, horizon=6)
    assert sorted(set(plant.protocol.sent_steps)) == sim.comm_steps.tolist()
    np.testing.assert_array_equal(plant.protocol.plant.x, sim.states[-1])


def test_plant_protocol_keeps_its_state_on_rejections(paper_scenario):
    from ncs_ltl.ros.plant_node import PlantProtocol

    plant = Plant(paper_scenario.model, paper_scenario.x0, make_disturbance("uniform", paper_scenario.W, 1))
    proto = PlantProtocol(plant, 20, paper_scenario.U, 10, P_NS, PB)
    proto.controller = CTL
    assert proto.state_due() and not proto.can_step()
    proto.state_message()
    rng = np.random.default_rng(0)
    for i in range(200):  # random packets, none valid for step 0; some of the run, some foreign
        k = int(rng.integers(1, 30))
        b = CB if i % 2 else M.Binding(RUN, controller=f"{i:016x}")
        proto.on_packet(M.packet_to_msg(k, rng.uniform(-6, 6, size=(int(rng.integers(1, 5)), 2)), P_NS, b))
    assert plant.k == 0 and not proto.pending and proto.waiting_k == 0
    assert proto.counters["packets_accepted"] == 0 and sum(proto.counters["rejected"].values()) == 100
    assert sum(proto.counters["foreign"].values()) == 100 and len(proto.counters["foreign"]) <= M.SourceCounts.LIMIT + 1


def test_recorder_node_records_everything_and_sets_foreign_traffic_apart(ctx, tmp_path, paper_abstraction_path,
                                                                         ab_sha):
    from ncs_ltl.ros.recorder_node import RecorderNode

    context, executor, _ = ctx
    bag = tmp_path / "bag"
    node = _add(ctx, RecorderNode(context=context, parameter_overrides=[Parameter("bag", value=str(bag))]))
    probe = Probe(ctx)
    pubs = {t: probe.pub(t) for t in (M.TOPIC_STATE, M.TOPIC_PACKET, M.TOPIC_GROUND_TRUTH)}
    probe.announce("plant", "waiting", {"run_id": RUN, "period_ns": P_NS}, PLANT)
    spin_until(executor, lambda: probe.heard("recorder", "ready", run_id=RUN, matched=True))
    probe.announce("plant", "start", {"run_id": RUN, "period_ns": P_NS, "controller": CTL}, PLANT)
    probe.announce("controller", "ready", {"run_id": RUN, "abstraction_path": str(paper_abstraction_path),
                                           "period_ns": P_NS, "abstraction_sha256": ab_sha}, CTL)
    rng = np.random.default_rng(5)
    X = rng.normal(size=(31, 2))
    sent = []
    other = M.Binding("aaaaaaaaaaaaaaaa", plant=PLANT)
    for k in range(31):
        if k % 5 == 0:
            pubs[M.TOPIC_STATE].publish(M.state_to_msg(k, X[k], P_NS, PB))
            pubs[M.TOPIC_PACKET].publish(M.packet_to_msg(k, rng.uniform(-1, 1, (5, 2)), P_NS, CB))
            sent.append((k, X[k].tolist()))
            # a second plant's run and an impostor controller on the same topics: recorded, set apart
            pubs[M.TOPIC_STATE].publish(M.state_to_msg(k, X[k] + 1, P_NS, other))
            pubs[M.TOPIC_PACKET].publish(M.packet_to_msg(k, np.ones((5, 2)), P_NS,
                                                         M.Binding(RUN, controller="bbbbbbbbbbbbbbbb")))
        pubs[M.TOPIC_GROUND_TRUTH].publish(M.state_to_msg(k, X[k], P_NS, PB, u=np.zeros(2)))
    probe.announce("plant", "done", {"run_id": "aaaaaaaaaaaaaaaa"}, "1" * 16)   # another plant's end: ignored
    probe.announce("plant", "done", {"run_id": RUN, "counters": {"states_sent": 7, "ground_truth_sent": 31}},
                   PLANT)
    probe.announce("controller", "done", {"run_id": RUN, "counters": {"packets_sent": 7}}, CTL)
    spin_until(executor, lambda: node.done.done())
    assert node.done.result() == 0
    assert probe.heard("recorder", "closed", run_id=RUN, complete=True)
    b = read_bag(bag)
    assert (b.count("/ncs/state"), b.count("/ncs/packet"), b.count("/ncs/ground_truth")) == (14, 14, 31)
    assert b.attachments["abstraction.json"] == paper_abstraction_path.read_bytes()
    rec = b.metadata["ncs_ltl.recording"]
    assert rec["complete"] == "true" and rec["run_id"] == RUN and rec["own.ncs/state"] == "7"
    assert b.metadata["ncs_ltl.topics"][M.TOPIC_STATE] == "/ncs/state"
    run = load_run(bag)
    assert [(s.k, s.x.tolist()) for s in run.states] == sent
    np.testing.assert_array_equal(run.trajectory()[0], X)
    assert run.foreign[f"run aaaaaaaaaaaaaaaa plant {PLANT}"] == {M.TOPIC_STATE: 7}
    assert run.foreign[f"run {RUN} controller bbbbbbbbbbbbbbbb (controller it never paired with)"] == \
        {M.TOPIC_PACKET: 7}
    own = [(e, v) for n, e, v in run.infos if n == "recorder"]         # its own announcements are stored too
    assert own and own[0][0] == "ready" and own[0][1]["run_id"] == RUN


def test_replay_node_republishes_in_order_never_early_with_its_clock(ctx, tmp_path):
    from ncs_ltl.ros.replay_node import ReplayNode

    context, executor, _ = ctx
    bag = tmp_path / "bag"
    span_ns, count = 400_000_000, 21
    with BagWriter(bag) as w:
        for t, s in M.TOPICS.items():
            w.add_topic("/" + t, s.type_name, [M.qos_dict(t)])
        for i in range(count):
            w.write("/" + M.TOPIC_GROUND_TRUTH,
                    serialize_message(M.state_to_msg(i, np.array([i, -i], float), P_NS, PB)),
                    i * span_ns // (count - 1))
    node = _add(ctx, ReplayNode(bag=str(bag), context=context, parameter_overrides=[
        Parameter("rate", value=2.0), Parameter("wait_for_subscribers", value=1)]))
    probe = Probe(ctx)
    got, clock = [], []

    def on(data):
        got.append((data, time.monotonic()))

    for t, s in M.TOPICS.items():
        probe.node.create_subscription(M.message_class(s.type_name), t, on if t == M.TOPIC_GROUND_TRUTH else
                                       (lambda d: None), M.qos_profile(t), raw=True)
    probe.node.create_subscription(M.message_class(M.TYPE_CLOCK), "/clock", clock.append,
                                   M.qos_profile(M.TOPIC_CLOCK))
    spin_until(executor, lambda: node.done.done() and len(got) == count)
    assert [d for d, _ in got] == [m.data for m in read_bag(bag).messages]
    # Message i is due (t_i - t_0) / rate after the first: the replay never sends early.
    assert got[-1][1] - got[0][1] >= span_ns / 2 / 1e9 - 0.005
    stamps = [m.clock.sec * 10**9 + m.clock.nanosec for m in clock]
    assert stamps == sorted(stamps) and stamps and stamps[-1] == span_ns     # /clock follows the bag's log times


# ---------------------------------------------------------------- parameters at run time (as ros2 param does)
def test_parameters_are_typed_ranged_read_only_and_checked_when_set(ctx, paper_abstraction_path):
    """Through the parameter services, as ``ros2 param describe / set`` use them."""
    from rcl_interfaces.msg import ParameterType
    from rclpy.parameter_client import AsyncParameterClient

    from ncs_ltl.ros.plant_node import PlantNode

    context, executor, _ = ctx
    node = _add(ctx, PlantNode(context=context, parameter_overrides=[
        Parameter("abstraction", value=str(paper_abstraction_path)), Parameter("wait_for_recorder", value=False),
        Parameter("match_timeout", value=600.0)]))
    probe = Probe(ctx)
    client = AsyncParameterClient(probe.node, "plant")
    spin_until(executor, lambda: client.services_are_ready())

    def call(future):
        spin_until(executor, future.done)
        return future.result()

    desc = {d.name: d for d in call(client.describe_parameters(["time_scale", "steps", "disturbance"])).descriptors}
    assert desc["time_scale"].type == ParameterType.PARAMETER_DOUBLE and not desc["time_scale"].read_only
    assert desc["time_scale"].floating_point_range[0].to_value == 1000
    assert desc["steps"].read_only and desc["steps"].integer_range[0].to_value == 1_000_000
    assert "uniform" in desc["disturbance"].additional_constraints

    def set_(name, value):
        return call(client.set_parameters([Parameter(name, value=value)])).results[0]

    for name, value, why in (("time_scale", "abc", "type"), ("time_scale", 1e300, "range"),
                             ("time_scale", -1.0, "range"), ("steps", 10, "read-only"),
                             ("late_packet", "sometimes", "one of"), ("late_packet", "hold", "needs time_scale")):
        result = set_(name, value)
        assert not result.successful and result.reason, (name, value, why)
    assert node.get_parameter("time_scale").value == 0.0 and node.params["late_packet"] == "auto"
    assert set_("time_scale", 2.0).successful                                    # applied at once
    assert node.step_interval == pytest.approx(2.0 * 0.05) and node.params["time_scale"] == 2.0
    assert set_("packet_timeout", 0.5).successful and node.params["packet_timeout"] == 0.5


# ---------------------------------------------------------------- start-up errors
def test_bad_parameters_are_one_line_errors(ctx, tmp_path, paper_abstraction_path, paper_example_path):
    from ncs_ltl.ros.controller_node import ControllerNode
    from ncs_ltl.ros.plant_node import PlantNode
    from ncs_ltl.ros.recorder_node import RecorderNode
    from ncs_ltl.ros.replay_node import ReplayNode

    context = ctx[0]
    ab = Parameter("abstraction", value=str(paper_abstraction_path))
    other = tmp_path / "other.yaml"
    other.write_text(paper_example_path.read_text().replace("x0: [-4.0, -4.0]", "x0: [-3.9, -4.0]"))
    cases = [
        (ControllerNode, [Parameter("abstraction", value=str(tmp_path / "none.json"))], NodeParameterError,
         "no such file"),
        (ControllerNode, [ab, Parameter("scenario", value=str(other))], AbstractionError, "built for scenario"),
        (ControllerNode, [ab, Parameter("formula", value="G F p7")], NodeParameterError, "unknown proposition"),
        (ControllerNode, [ab, Parameter("formula", value="G(p1 U")], NodeParameterError, "formula"),
        (ControllerNode, [ab, Parameter("horizon", value=-2)], NodeParameterError, "'horizon': must be at least"),
        (ControllerNode, [ab, Parameter("horizon", value=1000000)], NodeParameterError, "'horizon': must be at most"),
        (ControllerNode, [ab, Parameter("strategy", value="greedy")], NodeParameterError, "'strategy'"),
        (ControllerNode, [ab, Parameter("formulaa", value="phi2")], NodeParameterError, "did you mean 'formula'"),
        (PlantNode, [ab, Parameter("steps", value="many")], NodeParameterError, "'steps': expected an integer"),
        (PlantNode, [ab, Parameter("disturbance", value="gusty")], NodeParameterError, "'disturbance'"),
        (PlantNode, [ab, Parameter("time_scale", value=-1.0)], NodeParameterError, "'time_scale'"),
        (PlantNode, [ab, Parameter("time_scale", value=1e300)], NodeParameterError, "'time_scale'"),
        (PlantNode, [ab, Parameter("wait_for_recorder", value="yes")], NodeParameterError, "true or false"),
        (RecorderNode, [Parameter("bag", value=str(tmp_path / "b")),
                        Parameter("abstraction", value=str(tmp_path / "none.json"))], NodeParameterError,
         "no such file"),
        (ReplayNode, [], NodeParameterError, "no bag given"),
        (ReplayNode, [Parameter("bag", value=str(tmp_path / "nobag"))], NcsLtlError, "no such bag"),
    ]
    for cls, overrides, exc, text in cases:
        with pytest.raises(exc, match=text) as info:
            cls(context=context, parameter_overrides=overrides)
        assert "\n" not in str(info.value)


def test_node_main_prints_one_line_and_exits_2(tmp_path, paper_abstraction_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "ROS_DOMAIN_ID": str(free_domain_id()),
           "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    out = subprocess.run([sys.executable, "-m", "ncs_ltl.ros.controller_node", "--ros-args", "-p",
                          f"abstraction:={paper_abstraction_path}", "-p", "formula:=F p9"],
                         capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120)
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == [out.stderr.strip()]
    assert out.stderr.startswith("controller: error: parameter 'formula':") and "Traceback" not in out.stderr
    assert "[ERROR]" in out.stdout and "parameter 'formula'" in out.stdout        # also through the node's logger
    helped = subprocess.run([sys.executable, "-m", "ncs_ltl.ros.recorder_node", "--help"], capture_output=True,
                            text=True, env=env, cwd=tmp_path, timeout=120)
    assert helped.returncode == 0 and helped.stdout.startswith("usage: ncs-ltl-recorder")
    assert "flush_period" in helped.stdout and not (tmp_path / "out").exists()    # it did not start recording


def test_config_files_hold_the_declared_defaults():
    import yaml

    from ncs_ltl.ros import controller_node, plant_node, recorder_node, replay_node
    from ncs_ltl.ros.params import config_text

    for name, mod in (("plant", plant_node), ("controller", controller_node), ("recorder", recorder_node),
                      ("replay", replay_node)):
        text = (ROOT / "config" / f"{name}.yaml").read_text()
        assert text == config_text(name, mod.PARAMS, name in ("controller", "recorder")), name
        data = yaml.safe_load(text)
        assert list(data) == ["/**"]                                            # any namespace, any node name
        values = data["/**"]["ros__parameters"]
        values.pop("use_sim_time", None)
        assert values == {p.name: p.default for p in mod.PARAMS}, name


def test_every_node_prints_usage_on_help(tmp_path):
    code = ("import sys, io, contextlib\n"
            "from ncs_ltl.ros import plant_node, controller_node, recorder_node, replay_node\n"
            "for mod in (plant_node, controller_node, recorder_node, replay_node):\n"
            "    out = io.StringIO()\n"
            "    with contextlib.redirect_stdout(out):\n"
            "        rc = mod.main(['x', '--help'])\n"
            "    print(rc, out.getvalue().splitlines()[0], len(out.getvalue().splitlines()))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, timeout=120,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    lines = out.stdout.strip().splitlines()
    assert [ln.split()[:2] for ln in lines] == [["0", "usage:"]] * 4, out.stdout + out.stderr
    assert [ln.split()[2] for ln in lines] == [f"ncs-ltl-{n}" for n in ("plant", "controller", "recorder", "replay")]
    assert not list(tmp_path.iterdir())                                     # nothing started, nothing written


def test_resume_point_refuses_in_one_line_what_cannot_be_resumed(tmp_path, paper_scenario, ab_sha):
    from ncs_ltl.ros.plant_node import resume_point

    def bag_with(name, events, truth=()):
        path = tmp_path / name
        with BagWriter(path) as w:
            for t, s in M.TOPICS.items():
                w.add_topic("/" + t, s.type_name, [M.qos_dict(t)])
            for event, values in events:
                w.write("/ncs/run_info", serialize_message(M.info_to_msg("plant", event, {"run_id": RUN, **values},
                                                                         0, PLANT)), 1)
            for k, x, u in truth:
                w.write("/ncs/ground_truth", serialize_message(M.state_to_msg(k, x, P_NS, PB, u=u)), 2)
        return path

    start = {"scenario_digest": paper_scenario.digest, "abstraction_sha256": ab_sha, "period_ns": P_NS, "steps": 10,
             "controller": CTL}
    x0 = paper_scenario.x0
    cases = [
        (bag_with("never", [("waiting", {"period_ns": P_NS})]), "never started"),
        (bag_with("over", [("waiting", {"period_ns": P_NS}), ("start", start), ("done", {})]), "the run is over"),
        (bag_with("other", [("waiting", {"period_ns": P_NS}), ("start", {**start, "abstraction_sha256": "0" * 64})]),
         "another abstraction"),
        (bag_with("gap", [("waiting", {"period_ns": P_NS}), ("start", start)],
                  [(0, x0, np.zeros(2)), (2, x0, np.zeros(2))]), "misses step 1"),
        (tmp_path / "nothing", "no such bag"),
    ]
    for path, text in cases:
        with pytest.raises(NodeParameterError, match=text) as info:
            resume_point(str(path), paper_scenario, ab_sha)
        assert "\n" not in str(info.value) and str(info.value).startswith("parameter 'resume_from'")


def test_the_sros2_policy_allows_each_node_exactly_the_topics_it_uses(ctx, tmp_path, paper_abstraction_path):
    """The policy is checked against the graph: the topics each node really publishes and subscribes."""
    import xml.etree.ElementTree as ET

    from ncs_ltl.ros.controller_node import ControllerNode
    from ncs_ltl.ros.plant_node import PlantNode
    from ncs_ltl.ros.recorder_node import RecorderNode
    from ncs_ltl.ros.replay_node import ReplayNode

    context, executor, _ = ctx
    bag = tmp_path / "bag"
    with BagWriter(bag) as w:
        for t, s in M.TOPICS.items():
            w.add_topic("/" + t, s.type_name, [M.qos_dict(t)])
        w.write("/" + M.TOPIC_GROUND_TRUTH, serialize_message(M.state_to_msg(0, np.zeros(2), P_NS, PB)), 0)
    ab = Parameter("abstraction", value=str(paper_abstraction_path))
    sim = Parameter("use_sim_time", value=True)  # as config/{controller,recorder}.yaml have it
    nodes = [_add(ctx, PlantNode(context=context, parameter_overrides=[ab, Parameter("match_timeout", value=600.0)])),
             _add(ctx, ControllerNode(context=context, parameter_overrides=[ab, sim])),
             _add(ctx, RecorderNode(context=context, parameter_overrides=[Parameter("bag", value=str(tmp_path / "r")),
                                                                          sim])),
             _add(ctx, ReplayNode(bag=str(bag), context=context, parameter_overrides=[
                 Parameter("wait_for_subscribers", value=5)]))]
    policy = ET.parse(ROOT / "security" / "ncs_ltl.policy.xml").getroot()
    allowed = {}
    for profile in policy.iter("profile"):
        pub = {"/" + t.text for ts in profile.findall("topics") if ts.get("publish") == "ALLOW" for t in ts}
        sub = {"/" + t.text for ts in profile.findall("topics") if ts.get("subscribe") == "ALLOW" for t in ts}
        allowed[profile.get("node")] = (pub, sub)
    for node in nodes:
        used_pub = {n for n, _ in node.get_publisher_names_and_types_by_node(node.get_name(), "/")}
        used_sub = {n for n, _ in node.get_subscriber_names_and_types_by_node(node.get_name(), "/")}
        pub, sub = allowed[node.get_name()]
        assert used_pub == pub, (node.get_name(), used_pub ^ pub)
        assert used_sub == sub, (node.get_name(), used_sub ^ sub)
