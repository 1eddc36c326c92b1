# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Packaging: ament index registration, `ros2 run` executables, package.xml, ROS-free core."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NODES = ("plant", "controller", "recorder", "replay")


def test_package_xml_is_format_3_ament_python():
    root = ET.parse(ROOT / "package.xml").getroot()
    assert root.tag == "package" and root.get("format") == "3"
    assert root.findtext("name") == "ncs_ltl"
    assert root.find("export/build_type").text == "ament_python"
    deps = {e.text for e in root if e.tag.endswith("depend")}
    for needed in ("rclpy", "std_msgs", "python3-numpy", "python3-scipy", "python3-yaml"):
        assert needed in deps, needed


def test_setup_and_package_versions_agree():
    root = ET.parse(ROOT / "package.xml").getroot()
    setup_text = (ROOT / "setup.py").read_text()
    assert f'version="{root.findtext("version")}"' in setup_text


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def test_core_does_not_import_ros():
    offenders = []
    for path in (ROOT / "ncs_ltl").rglob("*.py"):
        if "ros" in path.relative_to(ROOT / "ncs_ltl").parts[:1]:
            continue
        bad = {n for n in _imports(path) if n == "rclpy" or n.endswith("_msgs") or n == "builtin_interfaces"}
        if bad:
            offenders.append(f"{path.relative_to(ROOT)}: {sorted(bad)}")
    assert not offenders, offenders


def test_importing_the_core_loads_no_ros_module():
    code = (
        "import sys, ncs_ltl.config, ncs_ltl.geometry, ncs_ltl.abstraction.system, ncs_ltl.cli\n"
        "try:\n    ncs_ltl.cli.main(['--help'])  # imports every sub-command module\nexcept SystemExit:\n    pass\n"
        "bad = [m for m in sys.modules if m.startswith('rclpy') or m.endswith('_msgs')]\n"
        "print('ROS modules: ' + ','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "ROS modules:"


def test_registered_in_ament_index_with_ros2_run_executables():
    """What `ros2 run ncs_ltl <node>` does: find the prefix in the ament index, run lib/ncs_ltl/<node>."""
    ament_index_python = pytest.importorskip("ament_index_python")
    env_prefix = os.environ.get("AMENT_PREFIX_PATH")
    os.environ["AMENT_PREFIX_PATH"] = os.pathsep.join(p for p in (sys.prefix, env_prefix) if p)
    try:
        prefix = Path(ament_index_python.get_package_prefix("ncs_ltl"))
        share = Path(ament_index_python.get_package_share_directory("ncs_ltl"))
    finally:
        if env_prefix is None:
            del os.environ["AMENT_PREFIX_PATH"]
        else:
            os.environ["AMENT_PREFIX_PATH"] = env_prefix
    assert (share / "package.xml").is_file()
    assert (share / "config" / "paper_example.yaml").is_file()
    for node in NODES:
        exe = prefix / "lib" / "ncs_ltl" / node
        assert exe.is_file(), exe
        assert os.access(exe, os.X_OK), exe
        text = exe.read_text()
        assert text.startswith("#!") and f"ncs_ltl.ros.{node}_node" in text


def test_console_scripts_are_installed():
    bindir = Path(sys.prefix) / "bin"
    for name in ("ncs-ltl", *(f"ncs-ltl-{n}" for n in NODES)):
        assert (bindir / name).is_file(), name
