# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Task switches on the networked system (issue 12): ``ros2 param set /controller formula ...`` while the robot runs.

The formula is changed through the controller's ``set_parameters`` service, as
``ros2 param set`` does it, by :class:`ncs_ltl.ros.param_client.ParameterClient`
(an rclpy node on a private context of the test process) or the probe's
parameter client. What the networked run did is checked from the bag alone:
the switch records its controller announced (only the run's own controllers'),
each segment by :func:`ncs_ltl.simulation.verify_switched_run` (tubes from the
segment's own start, its trace against its own formula, the switch at a safe
point; no controller code), and the transmissions against the offline
``simulate`` given the steps the bag says the requests were decided at.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.parameter import Parameter  # noqa: E402
from rclpy.parameter_client import AsyncParameterClient  # noqa: E402

from ncs_ltl.control import SwitchingController  # noqa: E402
from ncs_ltl.control.switching import request_status  # noqa: E402
from ncs_ltl.planning import plan  # noqa: E402
from ncs_ltl.ros import messages as M  # noqa: E402
from ncs_ltl.ros.bag import load_run  # noqa: E402
from ncs_ltl.ros.param_client import run_with_requests  # noqa: E402
from ncs_ltl.simulation import PAPER_FORMULAS, simulate, verify_switched_run  # noqa: E402
from ncs_ltl.simulation.switches import recorded_switches, segments_of  # noqa: E402

import test_ros_nodes  # noqa: E402
from test_ros_nodes import P_NS, PLANT, RUN, Probe, _add, spin_until  # noqa: E402,F401

ctx = test_ros_nodes.ctx  # a fixture of that module, used here too

PHI1, PHI2, PHI3 = PAPER_FORMULAS["phi1"], PAPER_FORMULAS["phi2"], PAPER_FORMULAS["phi3"]
PB = M.Binding(RUN, plant=PLANT)


def _bad_requests(ab):
    """(value, what the refusal says): every kind of bad request; the start region is the initial one at k = 0."""
    other = next(r for r in ab.states if r != ab.init)
    return [
        ("p1 & (", "does not parse"),
        ("G F p9", "unknown proposition"),
        ("F p3 & X p4", "not stutter-invariant"),
        ("F G p1 & F G p2", "unsatisfiable"),
        (f"{ab.labels[other]} & G F {ab.labels[ab.init]}", "no plan"),  # it must start where the robot is
    ]


# ---------------------------------------------------------------- one process: the parameter callback
def test_formula_set_at_run_time_is_decided_at_once_and_refusals_fail_with_the_reason(
        ctx, paper_scenario, paper_abstraction, paper_abstraction_path, tmp_path):
    from rcl_interfaces.msg import ParameterType

    from ncs_ltl.ros.controller_node import ControllerNode

    context, executor, _ = ctx
    ab = paper_abstraction
    node = _add(ctx, ControllerNode(context=context, parameter_overrides=[
        Parameter("abstraction", value=str(paper_abstraction_path)), Parameter("formula", value="phi1")]))
    probe = Probe(ctx)
    client = AsyncParameterClient(probe.node, "controller")
    spin_until(executor, client.services_are_ready)

    def call(future):
        spin_until(executor, future.done)
        return future.result()

    def set_(name, value):
        return call(client.set_parameters([Parameter(name, value=value)])).results[0]

    desc = {d.name: d for d in call(client.describe_parameters(["formula", "plan", "switch_history"])).descriptors}
    assert not desc["formula"].read_only and not desc["plan"].read_only and desc["switch_history"].read_only
    assert desc["formula"].type == ParameterType.PARAMETER_STRING
    assert "can change at run time" in desc["formula"].additional_constraints

    refusals = _bad_requests(ab) + [("missing_plan.json", "no such file")]
    for value, why in refusals:
        res = set_("plan" if value.endswith(".json") else "formula", str(tmp_path / value) if value.endswith(".json")
                   else value)
        assert not res.successful and why in res.reason and "refused" in res.reason, (value, res.reason)
        assert "\n" not in res.reason
    for name, value in (("formula", 5), ("formula", 1.5), ("formula", True), ("formula", ""), ("plan", 3)):
        res = set_(name, value)                                                  # wrong type, empty: not a request
        assert not res.successful and res.reason, (name, value)
    assert node.get_parameter("formula").value == "phi1" and node.get_parameter("plan").value == ""
    ctrl = node.controller
    assert [r.accepted for r in ctrl.history] == [False] * len(refusals) and ctrl.pending is None
    assert len(ctrl.segments) == 1 and ctrl.next_step == 0

    # Accepted: the pending switch, announced with its record; the parameter holds the new value.
    res = set_("formula", "phi3")
    assert res.successful and node.get_parameter("formula").value == "phi3"
    rec = ctrl.pending
    assert rec is not None and rec.formula == PHI3 and rec.start == ab.init and rec.step == 0
    spin_until(executor, lambda: any(v.get("record", {}).get("request") == rec.request
                                     for v in probe.heard("controller", "switch_request")))
    heard = {v["record"]["request"]: v for v in probe.heard("controller", "switch_request")}
    assert len(heard) == len(refusals) + 1
    assert [heard[i]["record"]["accepted"] for i in sorted(heard)] == [False] * len(refusals) + [True]
    assert all(heard[i]["record"]["reason"] for i in range(len(refusals)))
    assert heard[rec.request]["status"][-1] == "pending" and heard[rec.request]["pending"] == rec.request

    # A plan file, set at run time: checked against its formula (the file's, else the formula parameter) and start.
    pl = plan(ab, PHI2, start=ab.init)
    good = tmp_path / "phi2_plan.json"
    good.write_text(json.dumps({"formula": PHI2, "prefix": list(pl.prefix), "cycle": list(pl.cycle)}))
    bad = tmp_path / "bad_plan.json"
    bad.write_text(json.dumps({"formula": PHI1, "prefix": list(pl.prefix), "cycle": list(pl.cycle)}))
    res = set_("plan", str(bad))
    assert not res.successful and "does not satisfy" in res.reason
    assert ctrl.pending.request == rec.request                                    # the old pending one stays
    assert set_("plan", str(good)).successful
    assert ctrl.pending.cost == "given" and ctrl.pending.cycle == pl.cycle

    # A flood: 100 changes sent without waiting; at most one pending switch, the last accepted.
    pool = ["phi2", "G(F p1 & F p3)", "p1 & (", "phi3", "G F p9", "F p4 & F G p1"]
    futures = [client.set_parameters([Parameter("formula", value=pool[i % len(pool)])]) for i in range(100)]
    spin_until(executor, lambda: all(f.done() for f in futures))
    answers = [f.result().results[0].successful for f in futures]
    status = request_status(ctrl.history)
    assert len(ctrl.history) == len(refusals) + 3 + 100 and status.count("pending") == 1
    last = [r for r in ctrl.history if r.accepted][-1]
    assert ctrl.pending == last and last.formula == PHI3 and node.params["formula"] == pool[99 % len(pool)] == "phi3"
    assert answers == [r.accepted for r in ctrl.history[-100:]]

    # The run: the pending switch (decided at k = 0, before the plant came) is immediate at k = 0; the packets are
    # those of an offline controller given the same requests.
    offline = SwitchingController.from_plan(ab, plan(ab, PHI1), paper_scenario.horizon, scenario=paper_scenario)
    for r in ctrl.history:
        if r.accepted:  # a refused request changes nothing
            offline.request(r.formula, r.step, plan=(r.prefix, r.cycle) if r.cost == "given" else None)
    packets = []
    probe.sub(M.TOPIC_PACKET, lambda m: packets.append(M.packet_from_msg(m, P_NS)))
    state_pub = probe.pub(M.TOPIC_STATE)
    import hashlib

    plant_info = {"run_id": RUN, "scenario_digest": paper_scenario.digest, "period_ns": P_NS,
                  "abstraction_sha256": hashlib.sha256(paper_abstraction_path.read_bytes()).hexdigest(),
                  "wait_for_recorder": False}
    probe.announce("plant", "waiting", plant_info, PLANT)
    spin_until(executor, lambda: probe.heard("controller", "ready", run_id=RUN, packet_subscribers=1)
               and state_pub.get_subscription_count() >= 1)
    ready = probe.heard("controller", "ready", run_id=RUN)[-1]
    assert [d["request"] for d in ready["switches"]] == [r.request for r in ctrl.history]  # the history, bound now
    from ncs_ltl.simulation import Plant, make_disturbance

    plant = Plant(paper_scenario.model, paper_scenario.x0, make_disturbance("uniform", paper_scenario.W, 3))
    while plant.k < 60:
        state_pub.publish(M.state_to_msg(plant.k, plant.x, P_NS, PB))
        spin_until(executor, lambda: packets and packets[-1].k == plant.k)
        want = offline.packet(plant.k, plant.x)
        np.testing.assert_array_equal(packets[-1].inputs, want.inputs)
        for u in packets[-1].inputs:
            plant.step(u)
    assert len(ctrl.segments) == 2 and ctrl.segments[1].step == 0 and ctrl.segments[1].request == last.request
    spin_until(executor, lambda: probe.heard("controller", "switch", run_id=RUN))
    sw = probe.heard("controller", "switch", run_id=RUN)[0]
    assert sw["step"] == 0 and sw["record"]["took_over"] == 0 and sw["old"]["cycle"] == list(plan(ab, PHI1).cycle)
    assert sw["new"]["cycle"] == list(last.cycle)


# ---------------------------------------------------------------- three processes: a parameter client sets it
import test_integration  # noqa: E402

graph = test_integration.graph  # a fixture of that module, used here too

STEPS = 1600


def _networked(graph, tmp_path, abstraction_path, steps, requests, *, name="bag", seed=0):
    """A lockstep run (recorder, controller on phi1, plant) whose formula a parameter client sets: bag, answers.

    The client sets each ``value`` of ``requests`` at step ``k``
    (:func:`ncs_ltl.ros.param_client.run_with_requests`).
    """
    bag = tmp_path / name
    answers, _ = run_with_requests(graph, abstraction_path, bag, steps, P_NS, requests, seed=seed)
    graph.expect_ok("plant", "controller", "recorder")
    return bag, answers


def test_networked_switches_phi1_phi3_phi2_at_safe_points_and_equal_offline(
        graph, tmp_path, paper_scenario, paper_abstraction, paper_abstraction_path):
    from ncs_ltl import cli
    from ncs_ltl.commands.report import make_report

    ab = paper_abstraction
    bag, answers = _networked(graph, tmp_path, paper_abstraction_path, STEPS, [(500, "phi3"), (1100, "phi2")])
    assert [a.successful for a in answers] == [True, True], [a.reason for a in answers]
    run = load_run(bag)
    X, U = run.trajectory()
    assert X.shape[0] == STEPS + 1
    records, problems = recorded_switches(run.infos, run.controller_instances)
    assert problems == [] and [r.formula for r in records] == [PHI3, PHI2] and all(r.accepted for r in records)
    assert 500 <= records[0].step and records[0].took_over is not None and records[1].took_over is not None
    assert records[0].took_over < records[1].step <= records[1].took_over <= STEPS
    assert run.comm_steps.tolist().count(records[0].took_over) == 1  # a switch is a communication step
    assert records[1].took_over in run.comm_steps.tolist()
    assert "cannot be drawn" not in graph.log("plant")  # its current tube follows each switched plan

    # The independent check, from the bag's records alone: each segment's tubes from its own start, its trace
    # against its own formula, the switch at a safe point (its start region reached at a junction).
    ctrl_info = run.controller_info()
    segments = segments_of(PHI1, ctrl_info["plan"]["prefix"], ctrl_info["plan"]["cycle"], records)
    chk = verify_switched_run(paper_scenario, ab, segments, X, run.comm_steps)
    assert len(chk.segments) == 3 and not chk.problems, chk.problems
    for s in chk.segments:
        assert s.check.tube_exits == 0 and s.check.trace_violations == 0 and s.switch_problem is None
        assert s.check.obstacle_hits == 0 and s.check.outer_exits == 0
    assert [s.formula for s in chk.segments] == [PHI1, PHI3, PHI2]
    assert chk.segments[-1].check.accepted is not False

    # The offline run given the same requests, decided at the steps the bag says: the same run, bit for bit.
    sim = simulate(paper_scenario, ab, plan(ab, PHI1), STEPS, "uniform", 0, switches=[r.as_request() for r in records])
    assert run.comm_steps.tolist() == sim.comm_steps.tolist()
    np.testing.assert_array_equal(X, sim.states)
    np.testing.assert_array_equal(U, sim.inputs)
    assert [(r.step, r.took_over, r.cycle) for r in sim.switches] == [(r.step, r.took_over, r.cycle) for r in records]

    # The report splits the run at the switches: per segment, its transmissions and its checks.
    rep = make_report(bag, draw=False)
    assert rep.ok, rep.problems
    assert [r.formula for r in rep.segments] == [PHI1, PHI3, PHI2] and len(rep.switches) == 2
    assert [r.step for r in rep.segments] == [0, records[0].took_over, records[1].took_over]
    comm = run.comm_steps
    assert [r.transmissions for r in rep.segments] == [
        int(((comm >= a) & (comm < b)).sum()) for a, b in zip([0, records[0].took_over, records[1].took_over],
                                                              [records[0].took_over, records[1].took_over, STEPS + 1])]
    assert sum(r.transmissions for r in rep.segments) == rep.transmissions == sim.transmissions
    assert all(r.tube_exits == 0 and r.trace_violations == 0 and r.switch_ok for r in rep.segments)
    assert rep.tube_exits == 0 and rep.trace_consistent and rep.lower_bound <= rep.transmissions
    assert cli.main(["report", str(bag), "--no-figure"]) == 0


def test_networked_refused_formula_leaves_the_run_bit_identical(
        graph, tmp_path, paper_scenario, paper_abstraction, paper_abstraction_path):
    steps = 600
    bad = [("p1 & (", "does not parse"), ("G F p9", "unknown proposition"), ("F p3 & X p4", "not stutter-invariant"),
           ("F G p1 & F G p2", "unsatisfiable")]
    bag, answers = _networked(graph, tmp_path, paper_abstraction_path, steps, [(200, v) for v, _ in bad])
    for (value, why), a in zip(bad, answers):
        assert not a.successful and why in a.reason, (value, a.reason)
    run = load_run(bag)
    records, problems = recorded_switches(run.infos, run.controller_instances)
    assert problems == [] and len(records) == len(bad) and not any(r.accepted for r in records)
    sim = simulate(paper_scenario, paper_abstraction, plan(paper_abstraction, PHI1), steps, "uniform", 0)
    X, U = run.trajectory()
    assert run.comm_steps.tolist() == sim.comm_steps.tolist()
    np.testing.assert_array_equal(X, sim.states)
    np.testing.assert_array_equal(U, sim.inputs)
    pk = run.packets_by_step()
    assert [pk[k].l_star for k in sim.comm_steps] == sim.l_star.tolist()


FLOOD = ["phi2", "G(F p1 & F p3)", "p1 & (", "phi3", "G F p9", "F p4 & F G p1", "F p3 & X p4", "phi1"]


def test_networked_flood_leaves_at_most_one_pending_switch_the_last_accepted(
        graph, tmp_path, paper_scenario, paper_abstraction, paper_abstraction_path):
    """100 formula changes a second for the whole lockstep run, without waiting for answers."""
    ab = paper_abstraction
    bag = tmp_path / "flood_bag"
    _, flooded = run_with_requests(graph, paper_abstraction_path, bag, STEPS, P_NS, flood=FLOOD)
    graph.expect_ok("plant", "controller", "recorder")
    run = load_run(bag)
    records, problems = recorded_switches(run.infos, run.controller_instances)
    answered = [a for a in flooded if a is not None]
    assert flooded[:len(answered)] == answered and len(answered) >= 50  # unanswered (the run over): only the last
    # Requests answered after the run's last step are refused ("the run is over") without a record.
    n = min(len(records), len(answered))
    assert problems == [] and 50 <= len(records) <= len(flooded) and not any(answered[n:])
    assert [r.accepted for r in records[:n]] == answered[:n]            # each answer is its record's verdict
    assert [r.formula for r in records[:n] if not r.accepted] == [
        f for f, ok in zip((FLOOD[i % len(FLOOD)] for i in range(n)), answered) if not ok]
    # A plan takes over only as the last request accepted by then: an older pending one never switches after a
    # newer was accepted (the one pending switch is replaced, not queued).
    accepted = [r for r in records if r.accepted]
    switched = [r for r in accepted if r.took_over is not None]
    assert switched, "no switch in the whole run"
    for r in switched:
        assert max(q.request for q in accepted if q.step <= r.took_over) == r.request, r
    # After each request, as the controller announced it: the one pending switch is the last accepted (or none).
    last_accepted = None
    announced = [v for node, event, v in run.infos if node == "controller" and event == "switch_request"]
    assert [v["record"]["request"] for v in announced] == [r.request for r in records]
    for v in announced:
        if v["record"]["accepted"]:
            last_accepted = v["record"]["request"]
            assert v["pending"] == last_accepted
        else:
            assert v["pending"] in (None, last_accepted)
    # ... and the run is the offline run given the same requests: bit for bit, each segment checked.
    X, U = run.trajectory()
    sim = simulate(paper_scenario, ab, plan(ab, PHI1), STEPS, "uniform", 0, switches=[r.as_request() for r in accepted])
    assert run.comm_steps.tolist() == sim.comm_steps.tolist()
    np.testing.assert_array_equal(X, sim.states)
    ctrl_info = run.controller_info()
    segments = segments_of(PHI1, ctrl_info["plan"]["prefix"], ctrl_info["plan"]["cycle"], records)
    chk = verify_switched_run(paper_scenario, ab, segments, X, run.comm_steps)
    assert not chk.problems and all(s.check.tube_exits == 0 and s.check.trace_violations == 0 for s in chk.segments)


def test_param_set_from_a_shell_fails_with_the_reason_under_a_namespace_too(graph, paper_abstraction,
                                                                            paper_abstraction_path):
    """``python -m ncs_ltl.ros.param_client NODE formula VALUE``, what ``ros2 param set`` does.

    Exit 1 and the controller's reason for every kind of bad formula, exit 0 for a good one; the same for
    ``/robot1/controller``.
    """
    import subprocess
    import sys

    graph.start("controller", "controller", abstraction=paper_abstraction_path, formula="phi1", match_timeout=900.0)
    graph.start("robot1", "controller", namespace="robot1", abstraction=paper_abstraction_path, formula="phi2",
                match_timeout=900.0)

    def param_set(node, value):
        p = subprocess.run([sys.executable, "-m", "ncs_ltl.ros.param_client", node, "formula", value],
                           env=graph.env, capture_output=True, text=True, timeout=120)
        return p.returncode, p.stdout.strip(), p.stderr.strip()

    bad = _bad_requests(paper_abstraction)
    for node, requests in (("/controller", bad), ("/robot1/controller", bad[1:2])):
        for value, why in requests:
            rc, out, err = param_set(node, value)
            assert rc == 1 and why in err and "refused" in err and err.startswith("ncs-ltl-param: error: "), \
                (node, value, rc, out, err)
            assert len(err.splitlines()) == 1 and "Traceback" not in err
        rc, out, err = param_set(node, "F p3 & F G p4")
        assert (rc, out) == (0, "set"), (node, rc, out, err)
    rc, out, err = param_set("/nobody", "phi1")
    assert rc == 2 and "no parameter services" in err
    assert graph.running("controller") and graph.running("robot1")
