"""The ROS 2 side in one process: message validation (pure), then one test per node on a private Context.

Each node test runs the node under test with a probe node in the same
private :class:`rclpy.context.Context` (its own ROS domain id, localhost
discovery) and checks what crosses the topics against the core functions
computed independently here.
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
import yaml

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
from ncs_ltl.ros.common import Announcer, NodeParameterError, free_domain_id  # noqa: E402
from ncs_ltl.simulation import PAPER_FORMULAS, Plant, make_disturbance, simulate  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
P_NS = 50_000_000
PHI1 = PAPER_FORMULAS["phi1"]
U_BOX = Polytope.from_box([-6.0, -6.0], [6.0, 6.0])


# ---------------------------------------------------------------- message validation (no graph)
def _pkt(k=4, seq=3, inputs=((1.0, 2.0), (0.5, -6.0))):
    return M.packet_to_msg(k, seq, np.array(inputs, dtype=float), P_NS)


def _waiting(k=4, last_k=0, last_seq=2):
    return M.PacketExpectation(waiting_k=k, last_k=last_k, last_seq=last_seq, m=2, U=U_BOX, horizon=10)


def test_packet_round_trip_and_acceptance():
    got = M.check_packet(_pkt(), _waiting(), P_NS)
    assert isinstance(got, M.PacketMsg)
    assert (got.k, got.seq, got.l_star, got.next_comm_step) == (4, 3, 2, 6)
    np.testing.assert_array_equal(got.inputs, [[1.0, 2.0], [0.5, -6.0]])


@pytest.mark.parametrize("mutate, reason", [
    (lambda m: setattr(m.points[1], "effort", [1.0, 2.0, 3.0]), "malformed"),       # wrong length
    (lambda m: setattr(m, "points", []), "malformed"),                              # no inputs
    (lambda m: setattr(m.points[0], "effort", [float("nan"), 0.0]), "nonfinite"),
    (lambda m: setattr(m.points[1], "effort", [float("inf"), 0.0]), "nonfinite"),
    (lambda m: setattr(m.points[1], "effort", [6.5, 0.0]), "outside_U"),
    (lambda m: setattr(m.points[1].time_from_start, "nanosec", 7), "malformed"),
    (lambda m: setattr(m.header.stamp, "nanosec", m.header.stamp.nanosec + 1), "malformed"),  # off the grid
    (lambda m: setattr(m.header, "frame_id", "map"), "malformed"),
])
def test_malformed_packets_are_rejected(mutate, reason):
    msg = _pkt()
    mutate(msg)
    got = M.check_packet(msg, _waiting(), P_NS)
    assert isinstance(got, M.Rejection) and got.reason == reason, got


def test_packet_steps_and_sequence_numbers():
    assert M.check_packet(_pkt(k=2), _waiting(), P_NS).reason == "stale"
    assert M.check_packet(_pkt(k=9), _waiting(), P_NS).reason == "future"
    assert M.check_packet(_pkt(k=0), _waiting(), P_NS).reason == "duplicate"     # already applied
    assert M.check_packet(_pkt(seq=2), _waiting(), P_NS).reason == "seq_back"
    assert M.check_packet(_pkt(seq=1), _waiting(), P_NS).reason == "seq_back"
    idle = M.PacketExpectation(None, 4, 3, 2, U_BOX, 10)                          # applying inputs, not waiting
    assert M.check_packet(_pkt(k=4, seq=9), idle, P_NS).reason == "duplicate"
    assert M.check_packet(_pkt(k=2, seq=9), idle, P_NS).reason == "stale"
    assert M.check_packet(_pkt(k=8, seq=9), idle, P_NS).reason == "future"
    long = _pkt(inputs=[(0.0, 0.0)] * 11)
    assert M.check_packet(long, _waiting(), P_NS).reason == "malformed"           # l* > H


def test_state_validation():
    n = 2

    def st(k, seq, x=(1.0, 2.0)):
        return M.state_to_msg(k, seq, np.array(x), P_NS)

    first = M.StateExpectation(None, None, None, n)
    assert isinstance(M.check_state(st(0, 0), first, P_NS), M.StateMsg)
    assert M.check_state(st(3, 0), first, P_NS).reason == "future"
    after = M.StateExpectation(last_k=5, last_seq=4, next_comm_step=9, n=n)
    assert isinstance(M.check_state(st(9, 5), after, P_NS), M.StateMsg)        # the requested step
    assert isinstance(M.check_state(st(5, 5), after, P_NS), M.StateMsg)        # a resend: answered again
    assert M.check_state(st(5, 4), after, P_NS).reason == "duplicate"
    assert M.check_state(st(9, 3), after, P_NS).reason == "seq_back"
    assert M.check_state(st(4, 6), after, P_NS).reason == "stale"
    assert M.check_state(st(7, 6), after, P_NS).reason == "future"
    later = M.StateExpectation(last_k=5, last_seq=4, next_comm_step=9, n=n, any_later=True)
    assert isinstance(M.check_state(st(12, 6), later, P_NS), M.StateMsg)       # real time: resync after a late packet
    assert M.check_state(st(4, 6), later, P_NS).reason == "stale"
    assert isinstance(M.check_state(st(3, 0), M.StateExpectation(None, None, None, n, resume=True), P_NS),
                      M.StateMsg)                                              # a restarted controller
    assert M.check_state(st(12, 6), after, P_NS).reason == "future"
    assert M.check_state(st(9, 5, (1.0, 2.0, 3.0)), after, P_NS).reason == "malformed"
    assert M.check_state(st(9, 5, (np.nan, 2.0)), after, P_NS).reason == "nonfinite"
    bad = st(9, 5)
    bad.name = ["x1"]
    assert M.check_state(bad, after, P_NS).reason == "malformed"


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


@pytest.fixture(scope="module")
def phi1_plan(paper_abstraction):
    return plan(paper_abstraction, PHI1)


def test_controller_node_answers_like_the_core_controller(ctx, paper_scenario, paper_abstraction,
                                                          paper_abstraction_path, phi1_plan):
    from ncs_ltl.ros.controller_node import ControllerNode

    context, executor, _ = ctx
    node = _add(ctx, ControllerNode(context=context, parameter_overrides=[
        Parameter("abstraction", value=str(paper_abstraction_path)), Parameter("formula", value="phi1")]))
    probe = _add(ctx, rclpy.create_node("probe", context=context))
    packets, infos = [], []
    probe.create_subscription(M.message_class(M.TYPE_PACKET), M.TOPIC_PACKET,
                              lambda m: packets.append(M.packet_from_msg(m, P_NS)), M.qos_profile(M.TOPIC_PACKET))
    probe.create_subscription(M.message_class(M.TYPE_RUN_INFO), M.TOPIC_RUN_INFO,
                              lambda m: infos.append(M.info_from_msg(m)), M.qos_profile(M.TOPIC_RUN_INFO))
    pub = probe.create_publisher(M.message_class(M.TYPE_STATE), M.TOPIC_STATE, M.qos_profile(M.TOPIC_STATE))
    spin_until(executor, lambda: any(n == "controller" and v.get("packet_subscribers", 0) >= 1
                                     for n, _, v in infos) and pub.get_subscription_count() >= 1)
    ready = [v for n, e, v in infos if n == "controller" and e == "ready"][-1]
    assert ready["scenario_digest"] == paper_scenario.digest
    assert ready["plan"] == {"prefix": list(phi1_plan.prefix), "cycle": list(phi1_plan.cycle)}
    assert ready["abstraction_sha256"] == hashlib.sha256(paper_abstraction_path.read_bytes()).hexdigest()

    core = SelfTriggeredController(paper_abstraction, phi1_plan.prefix, phi1_plan.cycle, paper_scenario.horizon)
    x0 = paper_scenario.x0
    bad = [M.state_to_msg(0, 0, np.array([1.0, 2.0, 3.0]), P_NS),         # wrong length
           M.state_to_msg(0, 1, np.array([np.nan, 0.0]), P_NS),           # NaN
           M.state_to_msg(5, 2, x0, P_NS)]                                 # first state not at k = 0
    for m in bad:
        pub.publish(m)
    pub.publish(M.state_to_msg(0, 3, x0, P_NS))
    spin_until(executor, lambda: len(packets) == 1)
    expect0 = core.packet(0, x0)
    np.testing.assert_array_equal(packets[0].inputs, expect0.inputs)
    assert packets[0].k == 0 and packets[0].next_comm_step == expect0.next_comm_step

    pub.publish(M.state_to_msg(0, 3, x0, P_NS))                            # the same message again
    pub.publish(M.state_to_msg(0, 4, x0, P_NS))                            # a resend: answered again
    spin_until(executor, lambda: len(packets) == 2)
    np.testing.assert_array_equal(packets[1].inputs, expect0.inputs)
    assert packets[1].seq == packets[0].seq + 1

    k1 = expect0.next_comm_step
    x1 = x0 + np.array([0.05, -0.02])
    pub.publish(M.state_to_msg(k1 + 3, 5, x1, P_NS))                       # a step it did not ask for
    pub.publish(M.state_to_msg(k1, 6, x1, P_NS))
    spin_until(executor, lambda: len(packets) == 3)
    np.testing.assert_array_equal(packets[2].inputs, core.packet(k1, x1).inputs)
    assert node.counters["rejected"] == {**M.counters_template(), "malformed": 1, "nonfinite": 1, "future": 2,
                                         "duplicate": 1}
    assert node.counters["packets_sent"] == 3 and node.counters["resends_answered"] == 1

    Announcer(probe, "plant").announce("done", {"steps": 10})
    spin_until(executor, lambda: node.done.done())
    assert node.done.result() == 0
    spin_until(executor, lambda: any(n == "controller" and e == "done" for n, e, _ in infos))


def test_plant_node_runs_the_protocol_and_never_applies_a_bad_packet(ctx, paper_scenario, paper_abstraction,
                                                                      paper_abstraction_path, phi1_plan):
    from ncs_ltl.ros.plant_node import PlantNode

    context, executor, _ = ctx
    steps, seed = 60, 7
    node = _add(ctx, PlantNode(context=context, parameter_overrides=[
        Parameter("abstraction", value=str(paper_abstraction_path)), Parameter("steps", value=steps),
        Parameter("seed", value=seed), Parameter("wait_for_recorder", value=False),
        Parameter("packet_timeout", value=30.0)]))
    probe = _add(ctx, rclpy.create_node("probe", context=context))
    core = SelfTriggeredController(paper_abstraction, phi1_plan.prefix, phi1_plan.cycle, paper_scenario.horizon)
    states, truth = [], []
    pk_pub = probe.create_publisher(M.message_class(M.TYPE_PACKET), M.TOPIC_PACKET, M.qos_profile(M.TOPIC_PACKET))
    seq = iter(range(10**6))

    def answer(msg):
        st = M.state_from_msg(msg, P_NS)
        states.append(st)
        pk = core.packet(st.k, st.x)
        if len(states) == 1:  # the first answer is broken: the plant must ask again
            bad = M.packet_to_msg(st.k, next(seq), pk.inputs, P_NS)
            bad.points[0].effort = [float("nan"), 0.0]
            pk_pub.publish(bad)
            return
        if len(states) == 3:  # outside U first, then the right packet
            pk_pub.publish(M.packet_to_msg(st.k, next(seq), np.full_like(pk.inputs, 7.0), P_NS))
            return
        good = M.packet_to_msg(st.k, next(seq), pk.inputs, P_NS)
        pk_pub.publish(good)
        if len(states) == 5:  # echoes of this answer arrive after it was applied: counted, no resend
            pk_pub.publish(good)
            pk_pub.publish(M.packet_to_msg(st.k - 1, next(seq), pk.inputs, P_NS))

    probe.create_subscription(M.message_class(M.TYPE_STATE), M.TOPIC_STATE, answer, M.qos_profile(M.TOPIC_STATE))
    probe.create_subscription(M.message_class(M.TYPE_STATE), M.TOPIC_GROUND_TRUTH,
                              lambda m: truth.append(M.state_from_msg(m, P_NS)), M.qos_profile(M.TOPIC_GROUND_TRUTH))
    announcer = Announcer(probe, "controller", P_NS)
    announcer.announce("ready", {"scenario_digest": paper_scenario.digest, "horizon": paper_scenario.horizon,
                                 "packet_subscribers": 1, "period_ns": P_NS})
    spin_until(executor, lambda: node.done.done(), timeout=60)
    spin_until(executor, lambda: len(truth) == steps + 1)
    assert node.done.result() == 0

    sim = simulate(paper_scenario, paper_abstraction, phi1_plan, steps, "uniform", seed)
    np.testing.assert_array_equal(np.array([g.x for g in truth]), sim.states)   # nothing else was applied
    np.testing.assert_array_equal(np.array([g.u for g in truth[:-1]]), sim.inputs)
    assert [g.k for g in truth] == list(range(steps + 1))
    assert sorted({s.k for s in states}) == sim.comm_steps.tolist()
    assert [s.k for s in states[:3]] == [0, 0, states[2].k] and states[3].k == states[2].k  # the two resends
    assert [s.seq for s in states] == list(range(len(states)))
    c = node.protocol.counters
    assert c["resends"] == 2 and c["states_sent"] == len(states) == sim.transmissions + 2
    assert c["rejected"] == {**M.counters_template(), "nonfinite": 1, "outside_U": 1, "duplicate": 1, "stale": 1}


def test_plant_and_controller_nodes_match_simulate_with_the_adversary(ctx, paper_scenario, paper_abstraction,
                                                                      paper_abstraction_path):
    """The adversarial disturbance needs the controller's tube schedule: the plant builds it from the plan
    the controller announces, so the networked run still equals the offline one (phi3, H = 6 here)."""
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
    plant = Plant(paper_scenario.model, paper_scenario.x0, make_disturbance("uniform", paper_scenario.W, 1))
    proto = __import__("ncs_ltl.ros.plant_node", fromlist=["PlantProtocol"]).PlantProtocol(
        plant, 20, paper_scenario.U, 10, P_NS)
    assert proto.state_due() and not proto.can_step()
    proto.state_message()
    rng = np.random.default_rng(0)
    for i in range(200):  # random packets, none valid for step 0 with a fresh sequence number
        k = int(rng.integers(1, 30))
        proto.on_packet(M.packet_to_msg(k, i, rng.uniform(-6, 6, size=(int(rng.integers(1, 5)), 2)), P_NS))
    assert plant.k == 0 and not proto.pending and proto.waiting_k == 0
    assert proto.counters["packets_accepted"] == 0 and sum(proto.counters["rejected"].values()) == 200


def test_recorder_node_records_everything_announced(ctx, tmp_path, paper_abstraction_path):
    from ncs_ltl.ros.recorder_node import RecorderNode

    context, executor, _ = ctx
    bag = tmp_path / "bag"
    node = _add(ctx, RecorderNode(context=context, parameter_overrides=[Parameter("bag", value=str(bag))]))
    probe = _add(ctx, rclpy.create_node("probe", context=context))
    pubs = {t: probe.create_publisher(M.message_class(s.type_name), t, M.qos_profile(t)) for t, s in M.TOPICS.items()}
    infos = []
    probe.create_subscription(M.message_class(M.TYPE_RUN_INFO), M.TOPIC_RUN_INFO,
                              lambda m: infos.append(M.info_from_msg(m)), M.qos_profile(M.TOPIC_RUN_INFO))
    spin_until(executor, lambda: any(n == "recorder" and v.get("matched") for n, _, v in infos))
    ctrl = Announcer(probe, "controller", P_NS)
    ctrl.announce("ready", {"abstraction_path": str(paper_abstraction_path), "period_ns": P_NS,
                            "abstraction_sha256": hashlib.sha256(paper_abstraction_path.read_bytes()).hexdigest()})
    rng = np.random.default_rng(5)
    X = rng.normal(size=(31, 2))
    sent = []
    for k in range(31):
        if k % 5 == 0:
            m = M.state_to_msg(k, k // 5, X[k], P_NS)
            pubs[M.TOPIC_STATE].publish(m)
            pubs[M.TOPIC_PACKET].publish(M.packet_to_msg(k, k // 5, rng.uniform(-1, 1, (5, 2)), P_NS))
            sent.append((k, k // 5, X[k].tolist()))
        pubs[M.TOPIC_GROUND_TRUTH].publish(M.state_to_msg(k, k, X[k], P_NS, np.zeros(2)))
    Announcer(probe, "plant", P_NS).announce("done", {"counters": {"states_sent": 7, "ground_truth_sent": 31}})
    ctrl.announce("done", {"counters": {"packets_sent": 7}})
    spin_until(executor, lambda: node.done.done())
    assert node.done.result() == 0
    b = read_bag(bag)
    assert (b.count(M.TOPIC_STATE), b.count(M.TOPIC_PACKET), b.count(M.TOPIC_GROUND_TRUTH)) == (7, 7, 31)
    got = [M.state_from_msg(m, P_NS) for m in b.decoded(M.TOPIC_STATE)]
    assert [(g.k, g.seq, g.x.tolist()) for g in got] == sent
    assert b.attachments["abstraction.json"] == paper_abstraction_path.read_bytes()
    assert b.metadata["ncs_ltl.recording"]["complete"] == "true"
    run = load_run(bag)
    np.testing.assert_array_equal(run.trajectory()[0], X)
    own = [(e, v) for n, e, v in run.infos if n == "recorder"]         # its own announcements are stored too
    assert own and own[-1] == ("ready", {"matched": True, "bag": str(bag)})


def test_replay_node_republishes_in_order_never_early(ctx, tmp_path):
    from ncs_ltl.ros.replay_node import ReplayNode

    context, executor, _ = ctx
    bag = tmp_path / "bag"
    span_ns, count = 400_000_000, 21
    with BagWriter(bag) as w:
        for t, s in M.TOPICS.items():
            w.add_topic(t, s.type_name, [M.qos_dict(t)])
        for i in range(count):
            w.write(M.TOPIC_GROUND_TRUTH, serialize_message(M.state_to_msg(i, i, np.array([i, -i], float), P_NS)),
                    10**18 + i * span_ns // (count - 1))
    node = _add(ctx, ReplayNode(bag=str(bag), context=context, parameter_overrides=[
        Parameter("rate", value=2.0), Parameter("wait_for_subscribers", value=1)]))
    probe = _add(ctx, rclpy.create_node("probe", context=context))
    got, first = [], []

    def on(data):
        first.append(time.monotonic()) if not got else None
        got.append((data, time.monotonic()))

    for t, s in M.TOPICS.items():
        probe.create_subscription(M.message_class(s.type_name), t, on if t == M.TOPIC_GROUND_TRUTH else
                                  (lambda d: None), M.qos_profile(t), raw=True)
    spin_until(executor, lambda: node.done.done() and len(got) == count)
    assert [d for d, _ in got] == [m.data for m in read_bag(bag).messages]
    # Message i is due (t_i - t_0) / rate after the first: the replay never sends early.
    assert got[-1][1] - got[0][1] >= span_ns / 2 / 1e9 - 0.005


# ---------------------------------------------------------------- start-up errors
def test_bad_parameters_are_one_line_errors(ctx, tmp_path, paper_abstraction_path, paper_example_path):
    from ncs_ltl.ros.controller_node import ControllerNode
    from ncs_ltl.ros.plant_node import PlantNode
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
        (ControllerNode, [ab, Parameter("strategy", value="greedy")], NodeParameterError, "'strategy': expected one"),
        (PlantNode, [ab, Parameter("steps", value="many")], NodeParameterError, "'steps': expected an integer"),
        (PlantNode, [ab, Parameter("disturbance", value="gusty")], NodeParameterError, "'disturbance'"),
        (PlantNode, [ab, Parameter("time_scale", value=-1.0)], NodeParameterError, "'time_scale'"),
        (PlantNode, [ab, Parameter("wait_for_recorder", value="yes")], NodeParameterError, "true or false"),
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


def test_config_files_hold_the_declared_defaults():
    from ncs_ltl.ros import controller_node, plant_node, recorder_node, replay_node

    for name, mod in (("plant", plant_node), ("controller", controller_node), ("recorder", recorder_node),
                      ("replay", replay_node)):
        data = yaml.safe_load((ROOT / "config" / f"{name}.yaml").read_text())
        assert list(data) == [name]
        assert data[name]["ros__parameters"] == {p.name: p.default for p in mod.PARAMS}, name
