# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Scenario validation: every bad input is one ScenarioError naming the field, also through the CLI."""

from __future__ import annotations

import copy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from ncs_ltl.config import AbstractionSettings, load_scenario, scenario_from_dict
from ncs_ltl.errors import ScenarioError

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def raw() -> dict:
    return yaml.safe_load((REPO / "config" / "paper_example.yaml").read_text())


def test_example_loads(paper_scenario):
    s = paper_scenario
    assert (s.n, s.m) == (2, 2)
    assert [r.name for r in s.regions] == ["R1", "R2", "R3", "R4"]
    assert s.propositions == ("p1", "p2", "p3", "p4")
    assert s.init_region.name == "R2"
    assert s.horizon == 10
    # Zero-order hold of the paper's continuous model with h = 0.05.
    from scipy.linalg import expm

    Ac = np.array([[0.2, -0.3], [0.5, -0.5]])
    np.testing.assert_allclose(s.model.A, expm(Ac * 0.05), rtol=1e-12)
    assert len(s.digest) == 64


def _edit(raw: dict, path: str, value) -> dict:
    d = copy.deepcopy(raw)
    keys = path.split(".")
    node = d
    for k in keys[:-1]:
        node = node[k]
    if value is _DELETE:
        del node[keys[-1]]
    else:
        node[keys[-1]] = value
    return d


_DELETE = object()

# (case id, path to edit, new value, text the message must contain)
BAD = [
    ("unknown top key", "colour", "blue", "colour: unknown key"),
    ("unknown set key", "sets.V", {"linf": 1.0}, "sets.V: unknown key"),
    ("unknown polytope key", "sets.U", {"linf": 1.0, "radius": 2}, "sets.U.radius: unknown key"),
    ("unknown setting", "abstraction.speed", 0.5, "abstraction.speed: unknown key"),
    ("missing regions", "regions", _DELETE, "regions: missing"),
    ("A not square", "dynamics.continuous.A", [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], "dynamics.continuous.A"),
    ("B wrong rows", "dynamics.continuous.B", [[1.0, 0.0]], "dynamics.continuous.B"),
    ("x0 wrong length", "x0", [0.0, 0.0, 0.0], "x0"),
    ("box wrong dimension", "regions.R1", {"box": [[-3, -2], [2, 3], [0, 1]]}, "regions.R1"),
    ("U wrong dimension", "sets.U", {"box": [[-1, 1], [-1, 1], [-1, 1]]}, "sets.U"),
    ("NaN in x0", "x0", [float("nan"), -4.0], "x0: contains NaN"),
    ("NaN in A", "dynamics.continuous.A", [[0.2, float("nan")], [0.5, -0.5]], "dynamics.continuous.A"),
    ("inf in a box", "workspace.obstacles.O1", {"box": [[-1, float("inf")], [-1, 1]]}, "workspace.obstacles.O1"),
    ("empty H-polytope", "workspace.obstacles.O1",
     {"H": [[1, 0], [-1, 0], [0, 1], [0, -1]], "b": [-1, -1, 1, 1]}, "workspace.obstacles.O1"),
    ("empty box", "regions.R3", {"box": [[3, 2], [-3, -2]]}, "regions.R3"),
    ("unbounded polytope", "workspace.obstacles.O2", {"H": [[1, 0], [0, 1]], "b": [1, 1]}, "unbounded"),
    ("flat vertices", "workspace.obstacles.O3", {"vertices": [[0, 0], [1, 1], [2, 2]]}, "workspace.obstacles.O3"),
    ("W without origin", "sets.W", {"box": [[0.05, 0.15], [-0.1, 0.1]]}, "sets.W: must contain the origin"),
    ("U without origin", "sets.U", {"box": [[1, 6], [-6, 6]]}, "sets.U: must contain the origin"),
    ("Z origin on boundary", "sets.Z", {"box": [[0, 1], [-1, 1]]}, "sets.Z: must contain the origin"),
    ("overlapping regions", "regions.R2", {"proposition": "p2", "box": [[-3.2, -2.5], [2.5, 3.5]]}, "overlaps region"),
    ("region outside outer", "regions.R4", {"proposition": "p4", "box": [[4.5, 5.5], [3.5, 4.5]]},
     "regions.R4: lies (partly) outside workspace.outer"),
    ("region in an obstacle", "regions.R3", {"proposition": "p3", "box": [[0.5, 1.5], [-0.5, 0.5]]},
     "regions.R3: overlaps obstacle O1"),
    ("x0 outside every region", "x0", [0.0, -4.0], "x0: [0.0, -4.0] is not inside any region"),
    ("bad proposition", "regions.R1", {"proposition": "G", "box": [[-3, -2], [2, 3]]}, "regions.R1.proposition"),
    ("bad horizon", "horizon", 0, "horizon"),
    ("bad planner", "abstraction.planner", "prm", "abstraction.planner"),
    ("bool as seed", "abstraction.seed", True, "abstraction.seed"),
    ("negative seed", "abstraction.seed", -1, "abstraction.seed"),
    ("speed fraction", "abstraction.speed_fraction", 1.5, "abstraction.speed_fraction"),
    ("second_stage not bool", "abstraction.second_stage", 1, "abstraction.second_stage"),
    ("negative weight", "abstraction.margin_weight", -1.0, "abstraction.margin_weight"),
]


@pytest.mark.parametrize("case,path,value,needle", BAD, ids=[b[0] for b in BAD])
def test_bad_input_is_one_scenario_error_naming_the_field(raw, case, path, value, needle):
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(_edit(raw, path, value))
    msg = str(info.value)
    assert needle in msg, msg
    assert "\n" not in msg


def test_settings_accept_new_fields(raw):
    d = _edit(raw, "abstraction", {"seed": 4, "planner": "rrtconnect", "planner_iterations": 50,
                                   "second_stage": False, "tube_weight": 2, "margin_weight": 0.5})
    s = scenario_from_dict(d).abstraction
    assert s == AbstractionSettings(seed=4, planner="rrtconnect", planner_iterations=50, second_stage=False,
                                    tube_weight=2.0, margin_weight=0.5)


def test_vertices_and_hrep_polytopes_are_accepted(raw):
    d = _edit(raw, "workspace.obstacles.O1", {"vertices": [[-1, -1], [1, -1], [1, 1], [-1, 1], [0, 0]]})
    d = _edit(d, "workspace.obstacles.O2", {"H": [[2, 0], [-1, 0], [0, 1], [0, -3]], "b": [-2, 2, -2, 15]})
    s = scenario_from_dict(d)
    O1, O2 = s.obstacles[0].polytope, s.obstacles[1].polytope
    assert O1.vertices.shape == (4, 2)
    np.testing.assert_allclose(sorted(map(tuple, O2.vertices)), sorted([(-2, -5), (-1, -5), (-2, -2), (-1, -2)]),
                               atol=1e-9)


def test_digest_changes_with_the_scenario(raw):
    a = scenario_from_dict(raw)
    b = scenario_from_dict(_edit(raw, "x0", [-4.1, -4.0]))
    assert a.digest != b.digest
    assert scenario_from_dict(copy.deepcopy(raw)).digest == a.digest


def _write(tmp_path: Path, d: dict) -> Path:
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


CLI_CASES = [BAD[0], BAD[7], BAD[10], BAD[13], BAD[15], BAD[17], BAD[20], BAD[21], BAD[23]]


@pytest.mark.parametrize("case,path,value,needle", CLI_CASES, ids=[b[0] for b in CLI_CASES])
def test_bad_input_through_the_cli(tmp_path, raw, case, path, value, needle):
    scen = _write(tmp_path, _edit(raw, path, value))
    proc = subprocess.run([sys.executable, "-m", "ncs_ltl.cli", "abstract", str(scen), "-o", str(tmp_path / "o.json")],
                          cwd=REPO, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("ncs-ltl: error: ") and needle in lines[0]
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "o.json").exists()


def test_not_yaml_and_missing_file(tmp_path):
    p = tmp_path / "x.yaml"
    p.write_text("a: [1, 2\n")
    with pytest.raises(ScenarioError, match="not valid YAML"):
        load_scenario(p)
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(tmp_path / "missing.yaml")
