# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The launch file, and three complete systems in three namespaces on one ROS domain, launched together.

``launch`` is not installable here: ``launch/ncs_ltl.launch.py`` is loaded against
a stand-in of its API (:mod:`launch_stub`), which checks the executables and
files it names, and turns its ``Node`` actions into the command lines
``launch_ros`` runs. Those command lines then start three systems at once, one
per namespace, with different formulas and seeds: each must give exactly its
offline transmissions and states, with no message of another system in its bag
and nothing refused anywhere (no cross-talk).
"""

from __future__ import annotations

import ast
import time
from pathlib import Path

import numpy as np
import pytest

import launch_stub

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = ROOT / "launch" / "ncs_ltl.launch.py"


def _installed_files() -> dict[str, list[str]]:
    """setup.py's data_files: install folder -> the glob patterns put there (read from the file, not run)."""
    tree = ast.parse((ROOT / "setup.py").read_text())
    out: dict[str, list[str]] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Tuple) and len(node.elts) == 2 and isinstance(node.elts[1], ast.Call):
            folder = ast.unparse(node.elts[0]).replace("package_name", "'ncs_ltl'")
            folder = "".join(eval(part) for part in folder.split(" + "))  # noqa: S307 - literals of setup.py
            out.setdefault(folder, []).append(ast.literal_eval(node.elts[1].args[0].args[0]))
    return out


def test_the_launch_file_names_installed_executables_and_files():
    desc = launch_stub.load(LAUNCH)
    declared = {a.name for a in desc.of(launch_stub.DeclareLaunchArgument)}
    assert {"namespace", "formula", "abstraction", "steps"} <= declared
    nodes = desc.of(launch_stub.Node)
    assert sorted(n.kwargs["executable"] for n in nodes) == ["controller", "plant", "recorder"]
    installed = _installed_files()
    assert "launch/*.launch.py" in installed["share/ncs_ltl/launch"]                  # ros2 launch finds it there
    assert "scripts/ros/*" in installed["lib/ncs_ltl"] and "config/*.yaml" in installed["share/ncs_ltl/config"]
    cmds = launch_stub.node_commands(desc, {"namespace": "robot7"}, {"ncs_ltl": ROOT})
    for cmd in cmds:
        assert cmd["package"] == "ncs_ltl"
        script = ROOT / "scripts" / "ros" / cmd["executable"]                          # lib/ncs_ltl/<executable>
        assert script.is_file() and f"ncs_ltl.ros.{cmd['executable']}_node" in script.read_text()
        files = [cmd["ros_args"][i + 1] for i, a in enumerate(cmd["ros_args"]) if a == "--params-file"]
        assert files == [str(ROOT / "config" / f"{cmd['executable']}.yaml")] and Path(files[0]).is_file()
        assert "__ns:=/robot7" in cmd["ros_args"] and "/clock:=clock" in cmd["ros_args"]
    plant = next(c for c in cmds if c["executable"] == "plant")["ros_args"]
    assert 'steps:=800' in plant and 'formula:="phi1"' in plant                      # typed as the node wants
    ends = desc.of(launch_stub.RegisterEventHandler)
    assert ends and ends[0].args[0].kwargs["target_action"].kwargs["executable"] == "recorder"


def test_three_systems_in_three_namespaces_give_their_offline_runs_without_cross_talk(
        tmp_path, paper_scenario, paper_abstraction, paper_abstraction_path, monkeypatch):
    pytest.importorskip("rclpy")
    from ncs_ltl.planning import plan
    from ncs_ltl.ros.bag import load_run
    from ncs_ltl.ros.network import NodeGraph, free_domain_id
    from ncs_ltl.simulation import PAPER_FORMULAS, simulate

    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    desc = launch_stub.load(LAUNCH)
    systems = {"robot1": ("phi1", 3), "robot2": ("phi2", 4), "robot3": ("phi3", 5)}
    steps = 250
    with NodeGraph(free_domain_id(), tmp_path / "logs") as graph:
        for ns, (formula, seed) in systems.items():
            cmds = launch_stub.node_commands(desc, {
                "namespace": ns, "formula": formula, "abstraction": str(paper_abstraction_path), "steps": str(steps),
                "seed": str(seed), "bag": str(tmp_path / f"{ns}_bag")}, {"ncs_ltl": ROOT})
            for cmd in sorted(cmds, key=lambda c: c["executable"] != "recorder"):
                graph.start_command(f"{ns}_{cmd['executable']}", cmd["executable"], cmd["ros_args"])
        end = time.monotonic() + 240
        while any(graph.running(n) for n in graph.procs) and time.monotonic() < end:
            time.sleep(0.1)
        codes = graph.close()
    assert codes == {n: 0 for n in codes}, {n: graph.log(n)[-600:] for n, c in codes.items() if c}

    for ns, (formula, seed) in systems.items():
        run = load_run(tmp_path / f"{ns}_bag")
        from ncs_ltl.ros.viz import TOPICS as VIZ_TOPICS  # issue 11: the viz topics under the namespace too

        assert set(run.bag.topics) == ({f"/{ns}/ncs/{t}" for t in ("state", "packet", "ground_truth", "run_info")}
                                       | {f"/{ns}/{t}" for t in VIZ_TOPICS if not t.startswith("/")}
                                       | {"/diagnostics"})  # absolute: where diagnostic_aggregator listens
        sim = simulate(paper_scenario, paper_abstraction, plan(paper_abstraction, PAPER_FORMULAS[formula]), steps,
                       "uniform", seed)
        assert run.comm_steps.tolist() == sim.comm_steps.tolist(), ns          # exactly its offline transmissions
        np.testing.assert_array_equal(run.trajectory()[0], sim.states)
        assert run.foreign == {}, (ns, run.foreign)                             # nothing of the other systems
        plant, ctrl = run.info("plant", "done")["counters"], run.controller_info()["counters"]
        assert plant["foreign"] == {} and ctrl["foreign"] == {} and plant["resends"] == 0
        assert run.controller_info()["formula"] == PAPER_FORMULAS[formula]
        assert run.bag.metadata["ncs_ltl.recording"]["complete"] == "true"
