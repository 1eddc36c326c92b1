# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Launch-free integration: plant, controller and recorder as separate processes over DDS.

Each test runs the nodes with ``sys.executable -m ncs_ltl.ros.<node>`` on its
own ROS_DOMAIN_ID with localhost discovery, and kills whatever is still
running at its end. What the processes did is checked against the offline
simulator (same seed: the same transmissions, bit for bit the same states) and
against the independent run check, from the bag alone.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from ncs_ltl import cli  # noqa: E402
from ncs_ltl.planning import plan  # noqa: E402
from ncs_ltl.ros import messages as M  # noqa: E402
from ncs_ltl.ros.bag import load_run, read_bag  # noqa: E402
from ncs_ltl.ros.network import NetworkError, NodeGraph, free_domain_id, run_network  # noqa: E402
from ncs_ltl.simulation import PAPER_FORMULAS, simulate, verify_run  # noqa: E402

from conftest import live_children  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
P_NS = 50_000_000


class Graph(NodeGraph):
    """The launcher's :class:`~ncs_ltl.ros.network.NodeGraph` with the test's assertions on exit codes."""

    def wait(self, name: str, timeout: float = 240.0) -> int:
        try:
            return super().wait(name, timeout)
        except NetworkError as exc:
            raise AssertionError(f"{exc}; its log:\n{self.log(name)}") from None

    def expect_ok(self, *names: str) -> None:
        for name in names:
            rc = self.wait(name)
            assert rc == 0, f"{name} exited with {rc}; its log:\n{self.log(name)}"


@pytest.fixture()
def graph(tmp_path, monkeypatch):
    """A domain of its own: one no participant on this host uses (other test runs may share the machine)."""
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")  # the test process's own nodes, too
    g = Graph(free_domain_id(), tmp_path)
    yield g
    g.close()


@pytest.fixture(scope="module")
def phi1_plan(paper_abstraction):
    return plan(paper_abstraction, PAPER_FORMULAS["phi1"])


def test_networked_run_equals_offline_and_replays_the_same(graph, tmp_path, paper_scenario, paper_abstraction,
                                                           paper_abstraction_path, phi1_plan):
    steps, seed = 800, 0
    bag = tmp_path / "run_bag"
    net = run_network(paper_abstraction_path, "phi1", bag=bag, steps=steps, seed=seed, disturbance="uniform",
                      time_scale=0.0, domain_id=graph.domain_id, logdir=tmp_path / "logs",
                      extra_params={"plant": {"packet_timeout": 20.0}})
    assert net.ok and net.exit_codes == {"recorder": 0, "controller": 0, "plant": 0}
    assert net.bag == bag.resolve() and all(p.is_file() for p in net.logs.values())

    sim = simulate(paper_scenario, paper_abstraction, phi1_plan, steps, "uniform", seed)
    run = load_run(bag)
    assert not run.bag.truncated
    assert run.comm_steps.tolist() == sim.comm_steps.tolist()           # the same transmissions, exactly
    X, U = run.trajectory()
    np.testing.assert_array_equal(X, sim.states)
    np.testing.assert_array_equal(U, sim.inputs)
    done = run.info("plant", "done")["counters"]
    assert done["states_sent"] == len(run.states) == sim.transmissions  # the bag holds every state sent
    assert done["resends"] == 0 and sum(done["rejected"].values()) == 0
    pk = run.packets_by_step()
    assert [pk[k].l_star for k in sim.comm_steps] == sim.l_star.tolist()
    assert run.info("controller", "done")["counters"]["packets_sent"] == len(run.packets)

    check = verify_run(paper_scenario, paper_abstraction, phi1_plan, PAPER_FORMULAS["phi1"], X)
    assert check.tube_exits == 0 and check.obstacle_hits == 0 and check.outer_exits == 0
    assert check.trace_consistent and check.accepted is True
    figure = tmp_path / "report.png"
    assert cli.main(["report", str(bag), "--figure", str(figure)]) == 0
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from ncs_ltl.commands.report import make_report

    rep = make_report(bag, draw=False)
    assert rep.ok and rep.transmissions == sim.transmissions and rep.periodic == steps + 1
    assert rep.lower_bound <= rep.transmissions and rep.tube_exits == 0 and rep.accepted is True
    assert sum(rep.l_star_histogram.values()) == sim.transmissions

    # The bag's log times are sim time: the recorder's reception time on the plant's clock (t_k = k h), so a
    # ground truth is logged at its step or later (never before the previous one; a burst of lockstep steps
    # may wait in the recorder's queue), and the bag spans [0, t_N], not the wall clock.
    logs = [m.log_time for m in run.bag.on("/ncs/ground_truth")]
    lag = np.array([(t - g.k * P_NS) / P_NS for t, g in zip(logs, run.ground_truth)])
    assert logs == sorted(logs) and 0 <= logs[0] and logs[-1] <= (steps + 20) * P_NS and lag.min() >= -1

    # Replay the bag (with its clock) and record it again: the same traffic.
    bag2 = tmp_path / "replayed_bag"
    graph.start("recorder2", "recorder", bag=bag2, use_sim_time=True)
    graph.start("replay", "replay", str(bag), "--rate", "40", wait_for_subscribers=1)
    graph.expect_ok("replay", "recorder2")
    again = load_run(bag2)
    for topic in ("/ncs/state", "/ncs/packet", "/ncs/ground_truth"):
        assert again.bag.count(topic) == run.bag.count(topic), topic
    assert again.comm_steps.tolist() == run.comm_steps.tolist()
    np.testing.assert_array_equal(again.trajectory()[0], X)
    assert again.bag.attachments["abstraction.json"] == run.bag.attachments["abstraction.json"]


class Injector:
    """Publishes faulty copies of the real traffic from the test process (its own private Context).

    The copies keep the run's binding (an attacker on the domain can copy it; only a key stops that):
    what the plant and the controller do with invalid messages of their own run.
    """

    STATE_FAULTS = ("malformed", "nonfinite", "stale", "future", "foreign")
    PACKET_FAULTS = ("malformed", "nonfinite", "outside_U", "stale", "duplicate", "future", "foreign")

    def __init__(self, domain: int, n_faults: int, stand_in_recorder: bool = True):
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("injector", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.n_faults = n_faults
        self.injected = {"state": [], "packet": []}
        self.truth: list = []
        self._seen: set[tuple[str, int]] = set()  # real (topic, k) already faked once
        self.state_pub = self.node.create_publisher(M.message_class(M.TYPE_STATE), M.TOPIC_STATE,
                                                    M.writer_qos(M.TOPIC_STATE))
        self.packet_pub = self.node.create_publisher(M.message_class(M.TYPE_PACKET), M.TOPIC_PACKET,
                                                     M.writer_qos(M.TOPIC_PACKET))
        self.node.create_subscription(M.message_class(M.TYPE_STATE), M.TOPIC_STATE, self.on_state,
                                      M.qos_profile(M.TOPIC_STATE))
        self.node.create_subscription(M.message_class(M.TYPE_PACKET), M.TOPIC_PACKET, self.on_packet,
                                      M.qos_profile(M.TOPIC_PACKET))
        self.node.create_subscription(M.message_class(M.TYPE_STATE), M.TOPIC_GROUND_TRUTH, self.on_truth,
                                      M.qos_profile(M.TOPIC_GROUND_TRUTH, history=True))
        self.done: dict[str, dict] = {}  # node -> the counters of its 'done' announcement
        self.run_id = ""
        self.node.create_subscription(M.message_class(M.TYPE_RUN_INFO), M.TOPIC_RUN_INFO, self.on_info,
                                      M.qos_profile(M.TOPIC_RUN_INFO))
        self.info_pub = self.node.create_publisher(M.message_class(M.TYPE_RUN_INFO), M.TOPIC_RUN_INFO,
                                                   M.writer_qos(M.TOPIC_RUN_INFO))
        self.stand_in = stand_in_recorder
        self._subs = {s.topic_name.lstrip("/"): s for s in self.node.subscriptions}
        self._announced = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            subs = self._subs  # its own state and packet publishers count once each
            if self.stand_in and self.run_id and not self._announced \
                    and subs[M.TOPIC_STATE].get_publisher_count() >= 2 \
                    and subs[M.TOPIC_PACKET].get_publisher_count() >= 2 \
                    and subs[M.TOPIC_GROUND_TRUTH].get_publisher_count() >= 1:
                # It stands in for the recorder: the plant then starts only once the injector hears every topic.
                self.info_pub.publish(M.info_to_msg("recorder", "ready", {"run_id": self.run_id, "matched": True,
                                                                          "plants": [self.plant]},
                                                    0, "1234567812345678"))
                self._announced = True
            self.executor.spin_once(timeout_sec=0.01)

    def on_info(self, msg) -> None:
        node, event, values = M.info_from_msg(msg)
        if node == "plant" and event == "waiting" and not self.run_id:
            self.run_id, self.plant = values["run_id"], values["instance"]
        if event == "done" and values.get("run_id") == self.run_id:
            self.done[node] = values.get("counters", {})

    def on_truth(self, msg) -> None:
        g = M.state_from_msg(msg, P_NS)
        if g.binding is not None and g.binding.run == self.run_id:
            self.truth.append(g)

    def _first_time(self, kind: str, k: int, binding) -> bool:
        """Real messages only, once each (the injector also hears its own faults)."""
        if binding is None or binding.run != self.run_id or (kind, k) in self._seen \
                or len(self.injected[kind]) >= self.n_faults:
            return False
        self._seen.add((kind, k))
        return True

    def _publish(self, pub, msg, kind: str, fault: str) -> None:
        self.injected[kind].append(fault)
        pub.publish(msg)

    def on_state(self, msg) -> None:
        try:
            st = M.state_from_msg(msg, P_NS, 2)
        except M.MessageError:
            return
        if not self._first_time("state", st.k, st.binding):
            return
        fault = self.STATE_FAULTS[len(self.injected["state"]) % len(self.STATE_FAULTS)]
        x, b = st.x, st.binding
        if fault == "malformed":
            bad = M.state_to_msg(st.k, np.append(x, 1.0), P_NS, b)
        elif fault == "nonfinite":
            bad = M.state_to_msg(st.k, np.array([np.nan, x[1]]), P_NS, b)
        elif fault == "stale":
            if st.k == 0:
                return
            bad = M.state_to_msg(st.k - 1, x, P_NS, b)
        elif fault == "future":
            bad = M.state_to_msg(st.k + 5000, x, P_NS, b)
        else:  # foreign: another run
            bad = M.state_to_msg(st.k, x + 3.0, P_NS, M.Binding("aaaaaaaaaaaaaaaa", plant=b.plant))
        self._publish(self.state_pub, bad, "state", fault)

    def on_packet(self, msg) -> None:
        try:
            pk = M.packet_from_msg(msg, P_NS, 2)
        except M.MessageError:
            return
        if not self._first_time("packet", pk.k, pk.binding):
            return
        fault = self.PACKET_FAULTS[len(self.injected["packet"]) % len(self.PACKET_FAULTS)]
        u, b = pk.inputs.copy(), pk.binding
        if fault == "malformed":
            bad = M.packet_to_msg(pk.k, np.hstack([u, u[:, :1]]), P_NS, b)
        elif fault == "nonfinite":
            u[0, 0] = np.inf
            bad = M.packet_to_msg(pk.k, u, P_NS, b)
        elif fault == "outside_U":
            bad = M.packet_to_msg(pk.k, u + 100.0, P_NS, b)
        elif fault == "stale":
            if pk.k == 0:
                return
            bad = M.packet_to_msg(pk.k - 1, u, P_NS, b)
        elif fault == "duplicate":
            bad = M.packet_to_msg(pk.k, u, P_NS, b)
        elif fault == "future":
            bad = M.packet_to_msg(pk.k + 5000, u, P_NS, b)
        else:  # foreign: an impostor controller of the run, answering with the worst inputs
            bad = M.packet_to_msg(pk.k, np.full_like(u, 6.0), P_NS, M.Binding(b.run, controller="bbbbbbbbbbbbbbbb"))
        self._publish(self.packet_pub, bad, "packet", fault)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=10)
        self.node.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)


def test_faults_are_rejected_counted_and_the_run_completes(graph, tmp_path, paper_scenario, paper_abstraction,
                                                           paper_abstraction_path, phi1_plan):
    steps, seed, n_faults = 200, 3, 14
    injector = Injector(graph.domain_id, n_faults)
    try:
        graph.start("controller", "controller", abstraction=paper_abstraction_path, formula="phi1")
        graph.start("plant", "plant", abstraction=paper_abstraction_path, steps=steps, seed=seed,
                    time_scale=0.2, packet_timeout=20.0, late_packet="wait", done_timeout=1.0)
        graph.expect_ok("plant", "controller")
        end = time.monotonic() + 30
        while (len(injector.truth) < steps + 1 or len(injector.done) < 2) and time.monotonic() < end:
            time.sleep(0.05)
    finally:
        injector.close()
    plant_log, ctrl_log = graph.log("plant"), graph.log("controller")
    assert "packet rejected" in plant_log and "state rejected" in ctrl_log  # logged with the reason

    sim = simulate(paper_scenario, paper_abstraction, phi1_plan, steps, "uniform", seed)
    truth = sorted(injector.truth, key=lambda g: g.k)
    assert [g.k for g in truth] == list(range(steps + 1))
    np.testing.assert_array_equal(np.array([g.x for g in truth]), sim.states)  # nothing invalid was applied

    plant, ctrl = injector.done["plant"], injector.done["controller"]  # the counters they announced at the end
    assert plant["transmissions"] == sim.transmissions
    inj_p, inj_s = injector.injected["packet"], injector.injected["state"]
    assert len(inj_p) == n_faults and len(inj_s) >= n_faults - 2
    for reason in ("malformed", "nonfinite", "outside_U"):
        assert plant["rejected"][reason] == inj_p.count(reason), reason
    assert sum(plant["rejected"].values()) >= len(inj_p) - inj_p.count("foreign")  # plus echoes of resends
    assert plant["foreign"] == {"run " + injector.run_id + " controller bbbbbbbbbbbbbbbb": inj_p.count("foreign")}
    assert sum(ctrl["rejected"].values()) == len(inj_s) - inj_s.count("foreign")  # every faulty state, only those
    assert sum(ctrl["foreign"].values()) == inj_s.count("foreign")
    for reason in ("malformed", "nonfinite"):
        assert ctrl["rejected"][reason] == inj_s.count(reason), reason
    assert plant["resends"] >= 0 and plant["states_sent"] == sim.transmissions + plant["resends"]


def test_recorder_killed_mid_run_leaves_a_readable_bag(graph, tmp_path, paper_scenario, paper_abstraction,
                                                       paper_abstraction_path, phi1_plan):
    steps, seed = 400, 1
    bag = tmp_path / "killed_bag"
    rec = graph.start("recorder", "recorder", bag=bag, flush_period=0.1)
    graph.start("controller", "controller", abstraction=paper_abstraction_path, formula="phi1")
    graph.start("plant", "plant", abstraction=paper_abstraction_path, steps=steps, seed=seed,
                time_scale=0.15, packet_timeout=20.0, late_packet="wait")
    _wait_for_truth(bag, 40)  # a few commits of the run are on disk (read while it is being written)
    os.kill(rec.pid, signal.SIGKILL)
    rec.wait(timeout=30)
    graph.expect_ok("plant", "controller")  # the run goes on without the recorder

    b = read_bag(bag)
    assert b.truncated
    run = load_run(bag)
    X, _ = run.trajectory()  # the ground truth recorded is one gap-free prefix 0..K
    K = X.shape[0] - 1
    assert 0 < K < steps
    sim = simulate(paper_scenario, paper_abstraction, phi1_plan, steps, "uniform", seed)
    np.testing.assert_array_equal(X, sim.states[:K + 1])
    assert run.comm_steps.tolist() == [k for k in sim.comm_steps.tolist() if k <= run.comm_steps.max()]
    assert run.info("plant", "done") is None  # the end of the run is not in the bag


def test_ctrl_c_stops_the_nodes_cleanly(graph, tmp_path, paper_abstraction_path):
    """SIGINT before the run is over: every node exits with 0 and no traceback; the bag is finished.

    Exit status 0 is what ``ros2 run`` expects.
    """
    bag = tmp_path / "interrupted"
    graph.start("recorder", "recorder", bag=bag)
    graph.start("controller", "controller", abstraction=paper_abstraction_path, formula="phi1")
    graph.start("plant", "plant", abstraction=paper_abstraction_path, steps=100000, time_scale=0.05,
                late_packet="wait")
    end = time.monotonic() + 120
    while time.monotonic() < end and "starting at k = 0" not in graph.log("plant"):
        time.sleep(0.05)
    time.sleep(0.5)
    for name in ("plant", "controller", "recorder"):
        graph.procs[name].send_signal(signal.SIGINT)
    for name in ("plant", "controller", "recorder"):
        assert graph.wait(name, timeout=30) == 0, graph.log(name)
        assert "Traceback" not in graph.log(name)
    b = read_bag(bag)
    assert not b.truncated and b.count("/ncs/ground_truth") > 0  # finished by the recorder's shut-down


# ---------------------------------------------------------------- network faults
def _wait_for_truth(bag: Path, count: int, timeout: float = 120.0) -> None:
    """Until the bag being written holds ``count`` ground-truth messages (the run is that far)."""
    mcap = bag / f"{bag.name}_0.mcap"
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if mcap.is_file() and read_bag(mcap).count("/" + M.TOPIC_GROUND_TRUTH) >= count:
            return
        time.sleep(0.05)
    raise AssertionError(f"the run did not reach {count} steps in {timeout:g} s")


def _check_equals_offline(run, sim, scenario, abstraction, plan_):
    """Same transmissions and, bit for bit, the same states as the offline run; the guarantees re-checked."""
    assert run.comm_steps.tolist() == sim.comm_steps.tolist()
    X, U = run.trajectory()
    np.testing.assert_array_equal(X, sim.states)
    np.testing.assert_array_equal(U, sim.inputs)
    check = verify_run(scenario, abstraction, plan_, PAPER_FORMULAS["phi1"], X)
    assert check.tube_exits == 0 and check.obstacle_hits == 0 and check.outer_exits == 0
    assert check.trace_consistent and check.accepted is True


def test_controller_killed_and_restarted_mid_run(graph, tmp_path, paper_scenario, paper_abstraction,
                                                 paper_abstraction_path, phi1_plan):
    """Kill -9 of the controller, a new one started with resume: the plant's resend is answered, nothing changes."""
    steps, seed = 400, 4
    bag = tmp_path / "restart_bag"
    graph.start("recorder", "recorder", bag=bag, flush_period=0.1)
    graph.start("controller", "controller", abstraction=paper_abstraction_path, formula="phi1")
    graph.start("plant", "plant", abstraction=paper_abstraction_path, steps=steps, seed=seed, time_scale=0.1,
                late_packet="wait", packet_timeout=0.2)
    _wait_for_truth(bag, 100)
    assert graph.kill("controller") == -signal.SIGKILL
    time.sleep(0.5)  # the plant reaches its next communication step and resends into the void
    graph.start("controller2", "controller", abstraction=paper_abstraction_path, formula="phi1", resume=True)
    graph.expect_ok("plant", "controller2", "recorder")

    run = load_run(bag)
    sim = simulate(paper_scenario, paper_abstraction, phi1_plan, steps, "uniform", seed)
    _check_equals_offline(run, sim, paper_scenario, paper_abstraction, phi1_plan)
    done = run.info("plant", "done")["counters"]
    assert done["timeouts"] >= 1 and done["resends"] == run.resends >= 1   # the bag's count, independently
    echoes = ("duplicate", "stale")  # answers to two resends in flight: counted, not applied
    assert all(v == 0 for r, v in done["rejected"].items() if r not in echoes)  # the new packets' seq went on
    assert run.bag.metadata["ncs_ltl.recording"]["controller_instances"] == "2"
    assert run.bag.metadata["ncs_ltl.recording"]["complete"] == "true"
    assert "Traceback" not in graph.log("plant") + graph.log("controller2")


def test_lossy_link_recovers_with_the_same_run(tmp_path, paper_scenario, paper_abstraction, paper_abstraction_path,
                                               phi1_plan, monkeypatch):
    """10 % of states and of packets lost (seeded): timeouts and resends recover, the run is the offline one."""
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    steps, seed = 400, 5
    net = run_network(paper_abstraction_path, "phi1", bag=tmp_path / "lossy", steps=steps, seed=seed,
                      extra_params={"plant": {"drop_packets": 0.1, "drop_seed": 1, "packet_timeout": 0.05},
                                    "controller": {"drop_states": 0.1, "drop_seed": 2}}, timeout=240)
    run = load_run(net.bag)
    sim = simulate(paper_scenario, paper_abstraction, phi1_plan, steps, "uniform", seed)
    _check_equals_offline(run, sim, paper_scenario, paper_abstraction, phi1_plan)
    plant, ctrl = run.info("plant", "done")["counters"], run.info("controller", "done")["counters"]
    assert plant["dropped"] > 0 and ctrl["dropped"] > 0
    assert plant["resends"] == run.resends >= 1 and plant["timeouts"] >= 1  # the bag's count, independently
    assert plant["late_steps"] == 0
    from ncs_ltl.commands.report import make_report

    rep = make_report(net.bag, draw=False)
    assert rep.ok, rep.problems
    assert rep.resends == plant["resends"] and rep.timeouts == plant["timeouts"] >= 1
    assert rep.transmissions == sim.transmissions and rep.tube_exits == 0 and rep.accepted is True


def test_optimized_strategy_over_the_network_equals_offline(tmp_path, paper_scenario, paper_abstraction,
                                                            paper_abstraction_path, phi1_plan, monkeypatch):
    """The controller node with strategy=optimized sends what the offline optimised controller sends."""
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    steps, seed = 800, 3
    net = run_network(paper_abstraction_path, "phi1", bag=tmp_path / "optimized", steps=steps, seed=seed,
                      extra_params={"controller": {"strategy": "optimized"}}, timeout=240)
    run = load_run(net.bag)
    sim = simulate(paper_scenario, paper_abstraction, phi1_plan, steps, "uniform", seed, strategy="optimized")
    paper = simulate(paper_scenario, paper_abstraction, phi1_plan, steps, "uniform", seed)
    _check_equals_offline(run, sim, paper_scenario, paper_abstraction, phi1_plan)
    assert run.info("controller", "done")["strategy"] == "optimized"
    from ncs_ltl.commands.report import make_report

    rep = make_report(net.bag, draw=False)
    assert rep.ok and rep.strategy == "optimized" and rep.transmissions == sim.transmissions >= rep.lower_bound
    assert sim.transmissions < paper.transmissions


def test_controller_gone_for_good_plant_gives_up(graph, tmp_path, paper_scenario, paper_abstraction,
                                                 paper_abstraction_path, phi1_plan):
    """Bounded resends: one clear line, exit 3, a readable and finished bag that says where the run stopped."""
    steps, seed, max_resends = 400, 6, 4
    bag = tmp_path / "gave_up"
    graph.start("recorder", "recorder", bag=bag, flush_period=0.1)
    graph.start("controller", "controller", abstraction=paper_abstraction_path, formula="phi1")
    graph.start("plant", "plant", abstraction=paper_abstraction_path, steps=steps, seed=seed, time_scale=0.1,
                late_packet="wait", packet_timeout=0.1, max_resends=max_resends)
    _wait_for_truth(bag, 60)
    graph.kill("controller")
    assert graph.wait("plant", 60) == 3
    assert graph.wait("recorder", 60) == 0
    log = graph.log("plant", 100000)
    errors = [ln for ln in log.splitlines() if ln.startswith("plant: error:")]
    assert len(errors) == 1 and "max_resends 4" in errors[0] and "Traceback" not in log

    b = read_bag(bag)
    assert not b.truncated and b.metadata["ncs_ltl.recording"]["plant_failed"] == "true"
    run = load_run(bag)
    failed = run.info("plant", "failed")
    assert failed is not None and run.info("plant", "done") is None
    assert failed["counters"]["max_unanswered"] == max_resends + 1
    X, _ = run.trajectory()
    K = X.shape[0] - 1
    assert 0 < K < steps and K == run.comm_steps.max()                   # it stopped at its last transmission
    sim = simulate(paper_scenario, paper_abstraction, phi1_plan, steps, "uniform", seed)
    np.testing.assert_array_equal(X, sim.states[:K + 1])
    assert [s.k for s in run.states][-(max_resends + 1):] == [K] * (max_resends + 1)  # the bounded resends
    from ncs_ltl.commands.report import make_report

    rep = make_report(bag, draw=False)
    assert not rep.ok and rep.gave_up and any("gave up" in p for p in rep.problems)


def test_real_time_late_packets_hold_the_input_and_are_reported(graph, tmp_path, paper_scenario, paper_abstraction,
                                                                paper_abstraction_path):
    """time_scale > 0: a lost state makes its packet late; the plant does not wait, holds, and says so.

    Steps of 25 ms (time scale 0.5): the round trip must stay shorter than a step for hold mode to keep up,
    which 10 ms steps did not always give on this loaded machine (the plant then gave up, as documented).
    """
    steps = 200
    bag = tmp_path / "late"
    graph.start("recorder", "recorder", bag=bag)
    graph.start("controller", "controller", abstraction=paper_abstraction_path, formula="phi1",
                drop_states=0.2, drop_seed=3)
    graph.start("plant", "plant", abstraction=paper_abstraction_path, steps=steps, seed=7, time_scale=0.5,
                packet_timeout=0.5)
    graph.expect_ok("plant", "controller", "recorder")
    run = load_run(bag)
    done = run.info("plant", "done")
    late = done["counters"]["late_steps"]
    assert late > 0 and done["certified"] is False and "NOT certified" in graph.log("plant", 100000)
    X, U = run.trajectory()
    assert X.shape[0] == steps + 1                                       # the plant never waited
    held = int(np.sum(np.all(U[1:] == U[:-1], axis=1)))
    assert held >= late                                                  # each late step repeated the last input
    from ncs_ltl.commands.report import make_report

    rep = make_report(bag, draw=False)
    assert rep.late_steps == late and not rep.ok and any("not certified" in p for p in rep.problems)


def test_run_network_errors_are_one_line_and_leave_no_process(tmp_path, paper_abstraction_path, monkeypatch):
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    # The children this process had before (a Dask test earlier in the same worker leaves multiprocessing's
    # resource_tracker running for the process's life): none of run_network's may be added to them.
    before = set(live_children())
    with pytest.raises(NetworkError, match="abstraction: .*no such file"):
        run_network(tmp_path / "missing.json", bag=tmp_path / "b0")
    with pytest.raises(NetworkError, match="extra_params: unknown node 'plnat'"):
        run_network(paper_abstraction_path, bag=tmp_path / "b0", extra_params={"plnat": {}})
    # A controller that cannot start: the run is stopped at once and the error names the controller's own line.
    with pytest.raises(NetworkError) as info:
        run_network(paper_abstraction_path, "F nosuchprop", bag=tmp_path / "b1", steps=10, timeout=120,
                    logdir=tmp_path / "logs")
    assert "\n" not in str(info.value)
    assert str(info.value).startswith("controller exited with 2: controller: error: parameter 'formula'")
    assert set(live_children()) <= before  # every node process was stopped
    # A plant that cannot start (bad parameter): it never announces the end, the others are stopped anyway.
    with pytest.raises(NetworkError) as info:
        run_network(paper_abstraction_path, bag=tmp_path / "b2", steps=10, timeout=120, logdir=tmp_path / "logs2",
                    extra_params={"plant": {"packet_timeout": 0.0005}})
    assert str(info.value).startswith("plant exited with 2: plant: error: parameter 'packet_timeout'")
    assert set(live_children()) <= before
    # A node that never ends within the timeout is stopped and named.
    with pytest.raises(NetworkError, match="did not finish within the run's timeout"):
        run_network(paper_abstraction_path, bag=tmp_path / "b3", steps=10, timeout=3, logdir=tmp_path / "logs3",
                    extra_params={"plant": {"match_timeout": 60.0, "wait_for_recorder": True},
                                  "recorder": {"bag": tmp_path / "b3", "stop_on_done": False}})
    assert set(live_children()) <= before


def test_without_a_clock_nothing_hangs(graph, tmp_path, paper_abstraction_path):
    """use_sim_time and no plant (so no /clock): each node says so and exits after its own timeout, in one line."""
    graph.start("recorder", "recorder", bag=tmp_path / "noclock", use_sim_time=True, match_timeout=2.0)
    graph.start("controller", "controller", abstraction=paper_abstraction_path, formula="phi1", use_sim_time=True,
                match_timeout=2.0)
    for name in ("recorder", "controller"):
        assert graph.wait(name, 60) == 4, graph.log(name)
        log = graph.log(name)
        assert "no /clock has come" in log and "Traceback" not in log
        errors = [ln for ln in log.splitlines() if ln.startswith(f"{name}: error:")]
        assert len(errors) == 1 and "no /clock" in errors[0]
    assert not read_bag(tmp_path / "noclock").truncated                  # the recorder closed its (empty) bag
