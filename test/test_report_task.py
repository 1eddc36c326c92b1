# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""`ncs-ltl report` on a bag gives the same per-task figures as the offline tables (issue 8).

One networked run (three processes, own ROS domain), reported from the bag
alone; the figures are recomputed offline from the simulated run of the same
seed, with the same functions (simulation.metrics), and the laps recounted
from the bag's ground truth by plain loops.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rclpy")


def test_report_of_a_bag_gives_the_offline_per_task_figures(tmp_path, paper_scenario, paper_abstraction,
                                                            paper_abstraction_path, capsys):
    from ncs_ltl import cli
    from ncs_ltl.commands.report import make_report
    from ncs_ltl.control import SelfTriggeredController
    from ncs_ltl.planning import plan
    from ncs_ltl.ros.bag import load_run
    from ncs_ltl.ros.network import run_network
    from ncs_ltl.simulation import PAPER_FORMULAS, fit_by_step, simulate, summarize, task_figures

    sc, ab = paper_scenario, paper_abstraction
    steps = 1400
    bag = tmp_path / "bag"
    net = run_network(paper_abstraction_path, "phi2", bag=bag, steps=steps, seed=3, disturbance="uniform",
                      logdir=tmp_path / "logs", extra_params={"controller": {"cost": "steps"},
                                                              "plant": {"packet_timeout": 20.0}})
    assert net.ok
    rep = make_report(bag, draw=False)
    assert rep.ok and rep.task is not None and rep.task.kind == "laps" and rep.task.laps >= 1

    pl = plan(ab, PAPER_FORMULAS["phi2"], "steps")
    assert (pl.prefix, pl.cycle) == (rep.prefix, rep.cycle)
    sim = simulate(sc, ab, pl, steps, "uniform", 3)
    ctrl = SelfTriggeredController.from_plan(ab, pl, sc.horizon, scenario=sc)
    offline = summarize([task_figures([(r.name, r.polytope) for r in sc.regions], pl.prefix, pl.cycle, sim.states,
                                      sim.comm_steps, fit_by_step(ctrl, steps), sc.horizon)])
    assert rep.task == offline

    # recount from the bag's ground truth, step by step: a lap ends when the state is in the cycle's regions in
    # turn (the prefix is empty here); the sends between two lap ends
    assert pl.prefix == ()
    run = load_run(bag)
    X, _ = run.trajectory()
    entries, i = [], 0
    for k, x in enumerate(X):
        R = sc.region(pl.cycle[i]).polytope
        if np.all(R.H @ x <= R.b + 1e-9):
            i += 1
            if i == len(pl.cycle):
                entries.append(k)
                i = 0
    comm = run.comm_steps.tolist()
    per_lap = [sum(1 for k in comm if a < k <= b) for a, b in zip(entries, entries[1:])]
    assert rep.task.laps == len(per_lap) and rep.task.transmissions_per_lap_mean == pytest.approx(np.mean(per_lap))

    assert cli.main(["report", str(bag), "--no-figure"]) == 0
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if ln.startswith("per task"))
    assert "steps/lap" in line and "transmissions/lap" in line and "steps per transmission" in line


@pytest.fixture()
def ros_context(monkeypatch):
    """A private Context on a free ROS domain (localhost discovery)."""
    import rclpy
    from rclpy.context import Context

    from ncs_ltl.ros.common import free_domain_id

    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    context = Context()
    rclpy.init(context=context, domain_id=free_domain_id())
    yield context
    rclpy.try_shutdown(context=context)


def test_controller_cost_parameter_chooses_the_plan(ros_context, paper_abstraction, paper_abstraction_path):
    from rclpy.parameter import Parameter

    from ncs_ltl.planning import plan
    from ncs_ltl.ros.common import NodeParameterError
    from ncs_ltl.ros.controller_node import ControllerNode
    from ncs_ltl.simulation import PAPER_FORMULAS

    ab = Parameter("abstraction", value=str(paper_abstraction_path))
    for cost in ("hops", "steps", "transmissions"):
        node = ControllerNode(context=ros_context, parameter_overrides=[ab, Parameter("cost", value=cost)])
        try:
            want = plan(paper_abstraction, PAPER_FORMULAS["phi1"], cost)
            assert (node.prefix, node.cycle) == (want.prefix, want.cycle)
            assert node.describe()["cost"] == cost
        finally:
            node.destroy_node()
    node = ControllerNode(context=ros_context, parameter_overrides=[ab])  # default: transmissions
    try:
        assert node.cycle == plan(paper_abstraction, PAPER_FORMULAS["phi1"]).cycle != \
            plan(paper_abstraction, PAPER_FORMULAS["phi1"], "hops").cycle
    finally:
        node.destroy_node()
    for bad in ("fuel", ""):
        with pytest.raises(NodeParameterError,
                           match="parameter 'cost': .* not one of transmissions, steps, hops") as info:
            ControllerNode(context=ros_context, parameter_overrides=[ab, Parameter("cost", value=bad)])
        assert "\n" not in str(info.value)
