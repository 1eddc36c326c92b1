# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Who is obeyed: impostors, a second plant, a second recorder and forged traffic on a live run.

A real run (recorder, controller, plant as processes) goes on while, on the same
topics and domain: a controller for another formula, a controller with an
abstraction built from another seed (another digest), a second plant (which
pairs with the impostor and makes a run of its own), a second recorder, and a
forger in the test process that answers every real state with inputs (6, 6),
sends states and announcements of runs and plant instances that do not exist,
unbound messages, and a burst of floods. The run must stay bit for bit the
offline run, its bag complete, and the report's verdict right, naming the
foreign sources. With a shared key, a forger that copies the run's binding
exactly (and replays real messages) is refused too.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from ncs_ltl.planning import plan  # noqa: E402
from ncs_ltl.ros import messages as M  # noqa: E402
from ncs_ltl.ros.bag import load_run, read_bag  # noqa: E402
from ncs_ltl.ros.network import NetworkError, NodeGraph, free_domain_id  # noqa: E402
from ncs_ltl.simulation import PAPER_FORMULAS, simulate  # noqa: E402

P_NS = 50_000_000
FAKE_PLANT, FAKE_CTL, OTHER_RUN = "feedfeedfeedfeed", "badcbadcbadcbadc", "0000aaaa0000aaaa"


class Graph(NodeGraph):
    def expect_ok(self, *names: str, timeout: float = 240.0) -> None:
        for name in names:
            try:
                rc = self.wait(name, timeout)
            except NetworkError as exc:
                raise AssertionError(f"{exc}; its log:\n{self.log(name)}") from None
            assert rc == 0, f"{name} exited with {rc}; its log:\n{self.log(name)}"


@pytest.fixture()
def graph(tmp_path, monkeypatch):
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    g = Graph(free_domain_id(), tmp_path)
    yield g
    g.close()


@pytest.fixture(scope="module")
def other_seed_abstraction(tmp_path_factory, paper_example_path):
    """The example's abstraction built from another seed: another scenario digest, another file digest.

    Built by ``ncs-ltl abstract`` in its own process: the build forks for OMPL, which a test process that
    already runs DDS threads (other ROS tests) must not do.
    """
    import os
    import subprocess
    import sys

    folder = tmp_path_factory.mktemp("other_seed")
    path = folder / "scenario.yaml"
    path.write_text(paper_example_path.read_text().replace("  seed: 0\n", "  seed: 7\n"))
    root = Path(__file__).resolve().parents[1]
    subprocess.run([sys.executable, "-m", "ncs_ltl.cli", "abstract", str(path), "-o", str(folder / "other.json")],
                   check=True, capture_output=True, timeout=300, cwd=folder,
                   env={**os.environ, "PYTHONPATH": str(root)})
    return folder / "other.json"


class Forger:
    """A hostile participant in the test process (its own Context): forged states, packets and announcements."""

    def __init__(self, domain: int, key_copy: bool = False):
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("forger", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.key_copy = key_copy  # copy the run's binding exactly (only a key stops that)
        self.run = self.plant = self.controller = ""
        self.sent = 0
        self.pubs = {t: self.node.create_publisher(M.message_class(M.TOPICS[t].type_name), t, M.writer_qos(t))
                     for t in M.TOPICS}
        self.node.create_subscription(M.message_class(M.TYPE_RUN_INFO), M.TOPIC_RUN_INFO, self.on_info,
                                      M.qos_profile(M.TOPIC_RUN_INFO))
        self.node.create_subscription(M.message_class(M.TYPE_STATE), M.TOPIC_STATE, self.on_state,
                                      M.qos_profile(M.TOPIC_STATE))
        self.node.create_subscription(M.message_class(M.TYPE_PACKET), M.TOPIC_PACKET, self.on_packet,
                                      M.qos_profile(M.TOPIC_PACKET))
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.01)

    def _pub(self, topic: str, msg) -> None:
        self.pubs[topic].publish(msg)
        self.sent += 1

    def on_info(self, msg) -> None:
        node, event, values = M.info_from_msg(msg)
        if node == "plant" and event == "waiting" and not self.run:  # the first plant: the real run's
            self.run, self.plant = values["run_id"], values["instance"]
            x0 = np.array(values["x0"], dtype=float)
            # Before the run starts: a forged first state (k = 0) of the run from a plant that is not its own,
            # and a 'done' of the run in the name of a plant that does not exist, and another run's 'failed'.
            self._pub(M.TOPIC_STATE, M.state_to_msg(0, x0 + 0.5, P_NS, M.Binding(self.run, plant=FAKE_PLANT)))
            self._pub(M.TOPIC_RUN_INFO, M.info_to_msg("plant", "done", {"run_id": self.run}, 0, FAKE_PLANT))
            self._pub(M.TOPIC_RUN_INFO, M.info_to_msg("plant", "failed", {"run_id": OTHER_RUN}, 0, FAKE_PLANT))
        elif node == "plant" and event == "start" and values.get("run_id") == self.run:
            self.controller = values["controller"]

    def on_state(self, msg) -> None:
        st = M.state_from_msg(msg, P_NS)
        if st.binding is None or st.binding.run != self.run or st.binding.plant != self.plant:
            return
        ctl = self.controller if self.key_copy else FAKE_CTL
        worst = np.full((10, 2), 6.0)  # every state answered with 10 inputs of (6, 6), the forgery
        self._pub(M.TOPIC_PACKET, M.packet_to_msg(st.k, worst, P_NS, M.Binding(self.run, controller=ctl)))
        self._pub(M.TOPIC_PACKET, M.packet_to_msg(st.k, worst, P_NS, M.Binding(OTHER_RUN, controller=ctl)))
        unbound = M.packet_to_msg(st.k, worst, P_NS, M.Binding(self.run, controller=ctl))
        unbound.joint_names = ["u1", "u2"]
        self._pub(M.TOPIC_PACKET, unbound)
        if self.key_copy:
            self._pub(M.TOPIC_STATE, msg)  # a replay of the real state: answered like a resend, nothing else

    def on_packet(self, msg) -> None:
        pk = M.packet_from_msg(msg, P_NS)
        if pk.binding is None or pk.binding.run != self.run or pk.binding.controller != self.controller:
            return
        plant = self.plant if self.key_copy else FAKE_PLANT
        x = np.array([4.0, 4.0])
        self._pub(M.TOPIC_STATE, M.state_to_msg(pk.next_comm_step, x, P_NS, M.Binding(self.run, plant=plant)))
        self._pub(M.TOPIC_GROUND_TRUTH, M.state_to_msg(pk.k, x, P_NS, M.Binding(self.run, plant=plant),
                                                       u=np.zeros(2)))
        if pk.k % 7 == 0:  # now and then a flood on every topic: 200 unbound messages
            for i in range(50):
                for topic in (M.TOPIC_STATE, M.TOPIC_GROUND_TRUTH):
                    bad = M.state_to_msg(i, x, P_NS, M.Binding(OTHER_RUN, plant=FAKE_PLANT))
                    bad.name = ["q"] * 2
                    self._pub(topic, bad)
                self._pub(M.TOPIC_PACKET, M.packet_to_msg(i, np.ones((1, 2)), P_NS,
                                                          M.Binding(OTHER_RUN, controller=FAKE_CTL)))
                self._pub(M.TOPIC_RUN_INFO, M.info_to_msg("controller", "ready", {"run_id": self.run}, 0,
                                                          FAKE_CTL))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=10)
        self.node.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)


def _wait_for(predicate, timeout: float = 120.0, what: str = "") -> None:
    end = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > end:
            raise AssertionError(f"not reached within {timeout:g} s: {what}")
        time.sleep(0.05)


def _truth_in(bag: Path) -> int:
    f = bag / f"{bag.name}_0.mcap"
    return read_bag(f).count("/ncs/ground_truth") if f.is_file() else 0


def test_impostors_a_second_plant_a_second_recorder_and_forgeries_change_nothing(
        graph, tmp_path, paper_scenario, paper_abstraction, paper_abstraction_path, other_seed_abstraction):
    steps, seed = 300, 8
    bag = tmp_path / "run_bag"
    forger = Forger(graph.domain_id)
    try:
        graph.start("recorder", "recorder", bag=bag, use_sim_time=True)
        graph.start("controller", "controller", abstraction=paper_abstraction_path, formula="phi1")
        graph.start("plant", "plant", abstraction=paper_abstraction_path, formula="phi1", steps=steps, seed=seed,
                    time_scale=0.3, late_packet="wait", packet_timeout=5.0)
        _wait_for(lambda: _truth_in(bag) >= 20, what="the run under way")
        # Now, on the same topics: impostor controllers (another formula; another digest), a second plant
        # (it pairs with the impostor serving its formula: a run of its own), a second recorder.
        graph.start("impostor_phi2", "controller", abstraction=paper_abstraction_path, formula="phi2",
                    match_timeout=60.0)
        graph.start("impostor_digest", "controller", abstraction=other_seed_abstraction, formula="phi1",
                    match_timeout=60.0)
        graph.start("plant2", "plant", abstraction=paper_abstraction_path, formula="phi2", steps=100000,
                    seed=1, time_scale=0.3, wait_for_recorder=False, late_packet="wait")
        graph.start("recorder2", "recorder", bag=tmp_path / "second_bag", use_sim_time=True)
        graph.expect_ok("plant", "controller", "recorder")
    finally:
        forger.close()
    for name in ("impostor_phi2", "impostor_digest", "plant2", "recorder2"):
        assert graph.running(name) or graph.procs[name].returncode in (0, 1, 4), graph.log(name)

    sim = simulate(paper_scenario, paper_abstraction, plan(paper_abstraction, PAPER_FORMULAS["phi1"]), steps,
                   "uniform", seed)
    run = load_run(bag)
    assert run.comm_steps.tolist() == sim.comm_steps.tolist()           # the run is the offline run, bit for bit
    X, U = run.trajectory()
    np.testing.assert_array_equal(X, sim.states)
    np.testing.assert_array_equal(U, sim.inputs)
    assert len(run.controller_instances) == 1 and run.bag.metadata["ncs_ltl.recording"]["complete"] == "true"
    plant = run.info("plant", "done")["counters"]
    assert plant["resends"] == 0 and sum(plant["rejected"].values()) == 0   # nothing of the run was disturbed
    assert plant["foreign"][f"run {run.run_id} controller {FAKE_CTL}"] >= 10   # the forger's (6, 6): refused
    ctrl = run.controller_info()["counters"]
    assert ctrl["foreign"].get(f"run {run.run_id} plant {FAKE_PLANT}", 0) >= 1 and ctrl["packets_sent"] == \
        sim.transmissions                                                    # the forged k = 0 state: not answered
    assert forger.sent > 1000

    from ncs_ltl.commands.report import make_report

    rep = make_report(bag, draw=False)
    assert rep.ok, rep.problems
    assert rep.formula == PAPER_FORMULAS["phi1"] and rep.transmissions == sim.transmissions
    sources = " | ".join(rep.foreign)
    assert f"controller {FAKE_CTL}" in sources and f"plant {FAKE_PLANT}" in sources and M.UNBOUND in sources
    assert any(s.startswith("run ") and run.run_id not in s for s in rep.foreign)   # the second plant's run
    assert rep.foreign_total > 1000


def test_an_authenticated_run_refuses_a_forger_that_copies_its_binding(graph, tmp_path, paper_scenario,
                                                                       paper_abstraction, paper_abstraction_path):
    steps, seed = 200, 9
    key = tmp_path / "key"
    key.write_bytes(b"a shared secret of the three nodes, 32 bytes+\n")
    wrong = tmp_path / "wrong_key"
    wrong.write_bytes(b"another secret, not the run's one, 32 bytes\n")
    bag = tmp_path / "keyed"
    forger = Forger(graph.domain_id, key_copy=True)
    try:
        graph.start("recorder", "recorder", bag=bag, key_file=key, use_sim_time=True)
        graph.start("controller", "controller", abstraction=paper_abstraction_path, formula="phi1", key_file=key)
        graph.start("plant", "plant", abstraction=paper_abstraction_path, formula="phi1", steps=steps, seed=seed,
                    time_scale=0.3, late_packet="wait", key_file=key)
        _wait_for(lambda: _truth_in(bag) >= 10, what="the run under way")
        graph.start("impostor_key", "controller", abstraction=paper_abstraction_path, formula="phi1",
                    key_file=wrong, resume=True, match_timeout=30.0)  # with another key: never believed
        graph.expect_ok("plant", "controller", "recorder")
    finally:
        forger.close()
    sim = simulate(paper_scenario, paper_abstraction, plan(paper_abstraction, PAPER_FORMULAS["phi1"]), steps,
                   "uniform", seed)
    from ncs_ltl.commands.report import make_report

    run = load_run(bag, key=key.read_bytes().strip())
    assert run.verified is True and run.comm_steps.tolist() == sim.comm_steps.tolist()
    np.testing.assert_array_equal(run.trajectory()[0], sim.states)
    plant = run.info("plant", "done")["counters"]
    copied = f"run {run.run_id} controller {run.controller_instances[0]} (bad or missing tag)"
    assert plant["foreign"][copied] >= 10                                # the exact copies of its binding: refused
    rep = make_report(bag, draw=False, key_file=key)
    assert rep.ok, rep.problems
    assert rep.authenticated is True and any("bad or missing tag" in s for s in rep.foreign)
    unkeyed = make_report(bag, draw=False)                                # without the key the report cannot tell
    assert not unkeyed.ok and any("no key" in p for p in unkeyed.problems)
