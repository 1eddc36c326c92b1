# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The bag report on bags written here from an offline run: the run's own messages, foreign ones, named causes.

No ROS: the bags are written with :class:`~ncs_ltl.ros.bag.BagWriter` from plain
mappings, the run's messages taken from :func:`ncs_ltl.simulation.simulate`.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from ncs_ltl.commands.report import make_report
from ncs_ltl.planning import plan
from ncs_ltl.ros import messages as M
from ncs_ltl.ros.bag import BagWriter
from ncs_ltl.simulation import PAPER_FORMULAS, simulate

P_NS = 50_000_000
RUN, PLANT, CTL, IMPOSTOR = "1111222233334444", "5555666677778888", "9999aaaabbbbcccc", "ddddeeeeffff0000"


def _hdr(k):
    t = k * P_NS
    return {"stamp": {"sec": t // 10**9, "nanosec": t % 10**9}, "frame_id": "map"}


def _state(k, x, u=(), plant=PLANT):
    return {"header": _hdr(k), "name": [f"run_{RUN}/plant_{plant}/x{i + 1}" for i in range(len(x))],
            "position": [float(v) for v in x], "velocity": [], "effort": [float(v) for v in u]}


def _packet(k, U, ctl=CTL):
    pts = [{"positions": [], "velocities": [], "accelerations": [], "effort": [float(v) for v in u],
            "time_from_start": {"sec": (l * P_NS) // 10**9, "nanosec": (l * P_NS) % 10**9}} for l, u in enumerate(U)]
    return {"header": _hdr(k), "joint_names": [f"run_{RUN}/ctl_{ctl}/u{i + 1}" for i in range(U.shape[1])],
            "points": pts}


def _info(node, event, values, inst):
    return {"header": _hdr(0), "status": [{"level": 0, "name": f"ncs_ltl/{node}", "message": event,
                                           "hardware_id": inst, "values": [
                                               {"key": k, "value": json.dumps(v)} for k, v in values.items()]}]}


@pytest.fixture(scope="module")
def offline(paper_scenario, paper_abstraction):
    p = plan(paper_abstraction, PAPER_FORMULAS["phi1"])
    return p, simulate(paper_scenario, paper_abstraction, p, 120, "uniform", 3)


def _write(path, scenario, abstraction_path, p, sim, *, inputs=None, drop_packet_at=None, impostor=False):
    """A bag of the offline run (the plant applying ``inputs``, default the run's own), foreign traffic beside."""
    U = sim.inputs if inputs is None else inputs
    sha = __import__("hashlib").sha256(abstraction_path.read_bytes()).hexdigest()
    start = {"run_id": RUN, "period_ns": P_NS, "steps": sim.steps, "seed": 3, "disturbance": "uniform",
             "controller": CTL, "scenario_digest": scenario.digest, "abstraction_sha256": sha}
    ctl = {"run_id": RUN, "formula": PAPER_FORMULAS["phi1"], "plan": {"prefix": list(p.prefix), "cycle": list(p.cycle)},
           "horizon": scenario.horizon, "scenario_digest": scenario.digest, "abstraction_sha256": sha,
           "period_ns": P_NS}
    with BagWriter(path) as w:
        for t, s in M.TOPICS.items():
            w.add_topic("/" + t, s.type_name, [M.qos_dict(t)])
        w.attach("abstraction.json", abstraction_path.read_bytes(), "application/json")
        w.write("/ncs/run_info", _info("plant", "waiting", start, PLANT), 0)
        w.write("/ncs/run_info", _info("plant", "start", start, PLANT), 0)
        w.write("/ncs/run_info", _info("controller", "ready", ctl, CTL), 0)
        comm = sim.comm_steps.tolist()
        for i, k in enumerate(comm):
            w.write("/ncs/state", _state(k, sim.states[k]), k * P_NS)
            end = comm[i + 1] if i + 1 < len(comm) else sim.steps
            if k != drop_packet_at:  # (the last transmission, at the last step, is answered too)
                inputs = sim.inputs[k:end] if k < sim.steps else np.zeros((1, 2))
                w.write("/ncs/packet", _packet(k, inputs), k * P_NS)
            if impostor:  # an impostor controller answering the run: recorded, set apart
                w.write("/ncs/packet", _packet(k, np.full((3, 2), 6.0), ctl=IMPOSTOR), k * P_NS)
        for k in range(sim.steps + 1):
            w.write("/ncs/ground_truth", _state(k, sim.states[k], U[k] if k < sim.steps else ()), k * P_NS)
        counters = {"states_sent": len(comm), "ground_truth_sent": sim.steps + 1, "late_steps": 0}
        w.write("/ncs/run_info", _info("plant", "done", {**start, "counters": counters}, PLANT), sim.steps * P_NS)
        w.write("/ncs/run_info", _info("controller", "done", {**ctl, "counters": {"packets_sent": len(comm)}}, CTL),
                sim.steps * P_NS)
        w.add_metadata("ncs_ltl.recording", {"run_id": RUN, "complete": "true"})


def test_a_run_with_an_impostor_beside_it_is_ok_and_the_impostor_is_named(tmp_path, paper_scenario,
                                                                          paper_abstraction_path, offline):
    p, sim = offline
    _write(tmp_path / "bag", paper_scenario, paper_abstraction_path, p, sim, impostor=True)
    rep = make_report(tmp_path / "bag", draw=False)
    assert rep.ok, rep.problems
    assert rep.transmissions == sim.transmissions and rep.formula == PAPER_FORMULAS["phi1"]
    assert rep.foreign == {f"run {RUN} controller {IMPOSTOR} (controller it never paired with)":
                           {M.TOPIC_PACKET: sim.transmissions}}


def test_the_report_names_foreign_packets_applied(tmp_path, paper_scenario, paper_abstraction_path, offline):
    p, sim = offline
    U = sim.inputs.copy()
    k = int(sim.comm_steps[5])
    U[k:k + 3] = 6.0  # the plant applied the impostor's packet at that transmission
    _write(tmp_path / "bag", paper_scenario, paper_abstraction_path, p, sim, inputs=U, impostor=True)
    rep = make_report(tmp_path / "bag", draw=False)
    assert not rep.ok
    assert any(c.startswith(f"foreign packets applied: the input at k = {k} is the packet of run {RUN} controller "
                            f"{IMPOSTOR}") for c in rep.causes), rep.causes


def test_the_report_names_packets_missing_from_the_bag(tmp_path, paper_scenario, paper_abstraction_path, offline):
    p, sim = offline
    k = int(sim.comm_steps[3])
    _write(tmp_path / "bag", paper_scenario, paper_abstraction_path, p, sim, drop_packet_at=k)
    rep = make_report(tmp_path / "bag", draw=False)
    assert not rep.ok and any(f"first k = {k}" in c and "packets missing" in c for c in rep.causes), rep.causes
