# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The main job: `ncs-ltl demo` runs the whole pipeline on the built-in example and leaves its files."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from ncs_ltl.commands.demo import example_scenario_path

ROOT = Path(__file__).resolve().parents[1]

pytest.importorskip("rclpy")


def test_example_scenario_is_found():
    assert example_scenario_path().name == "paper_example.yaml"


def test_demo_runs_end_to_end_and_leaves_bag_report_and_figures(tmp_path):
    out = tmp_path / "demo"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p)}
    proc = subprocess.run([sys.executable, "-m", "ncs_ltl.cli", "demo", "--out", str(out)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    text = proc.stdout
    assert "states: 4  transitions: 16" in text
    assert "certificate" in text or "checks pass" in text
    assert "-> equal" in text                      # network transmissions == offline, same seed
    assert "Traceback" not in proc.stderr
    for rel in ("abstraction.json", "figures/paper_figure.png", "figures/phi1_run.png", "figures/bag_report.png",
                "bag/metadata.yaml"):
        assert (out / rel).is_file(), rel
    assert list((out / "bag").glob("*.mcap"))
    # The bag is checked again here from the file alone, independently of the demo's own report.
    from ncs_ltl.ros.bag import load_run

    run = load_run(out / "bag")
    assert not run.bag.truncated
    assert run.transmissions == len(run.comm_steps) > 0
