# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The independent certificate: passes on a built file, fails on any corrupted stored number."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

from ncs_ltl.abstraction.certificate import certify

REPO = Path(__file__).resolve().parent.parent
CERT = REPO / "ncs_ltl" / "abstraction" / "certificate.py"


@pytest.fixture()
def doc(paper_abstraction_path) -> dict:
    return json.loads(Path(paper_abstraction_path).read_text())


def _save(tmp_path: Path, d: dict) -> Path:
    p = tmp_path / "corrupt.json"
    p.write_text(json.dumps(d))
    return p


def _failed(report) -> set[str]:
    return {c.name for c in report.failures}


def test_certificate_passes_on_the_built_file(paper_abstraction_path):
    report = certify(paper_abstraction_path)
    assert report.ok, report.format()
    assert len(report.checks) > 50
    assert "certificate OK" in report.format().splitlines()[-1]


def _pair(d: dict, src: str, dst: str) -> dict:
    return next(t for t in d["transitions"] if t["source"] == src and t["target"] == dst)


def test_vertex_input_outside_U_fails(doc, tmp_path):
    _pair(doc, "R2", "R3")["samples"][0]["vertex_inputs"][5][2][1] = 6.2
    report = certify(_save(tmp_path, doc))
    assert not report.ok
    assert "R2->R3 inputs_in_U" in _failed(report)


def test_enlarged_eps_fails(doc, tmp_path):
    s = _pair(doc, "R1", "R4")["samples"][0]
    k = len(s["eps"]) // 2
    s["eps"][k] *= 1.5
    report = certify(_save(tmp_path, doc))
    assert not report.ok
    # A larger tube at step k has vertices that no input maps into tube k+1.
    assert "R1->R4 vertex_map" in _failed(report)


def test_enlarged_initial_tube_cannot_fake_a_vertex_map(doc, tmp_path):
    s = _pair(doc, "R3", "R1")["samples"][0]
    s["eps"][0] = 0.49  # too small for D.1 now
    report = certify(_save(tmp_path, doc))
    assert "R3->R1 D1" in _failed(report)


def test_moved_last_centre_fails_terminal(doc, tmp_path):
    s = _pair(doc, "R4", "R2")["samples"][0]
    s["centers"][-1][0] += 0.6
    report = certify(_save(tmp_path, doc))
    assert {"R4->R2 terminal", "R4->R2 vertex_map"} <= _failed(report)


def test_tube_pushed_into_an_obstacle_fails_clear(doc, tmp_path):
    # Shift a whole transition's tubes together with their inputs' effect: centres into O1.
    s = _pair(doc, "R2", "R1")["samples"][0]
    s["centers"] = [[0.0, 0.0] for _ in s["centers"]]
    report = certify(_save(tmp_path, doc))
    assert "R2->R1 clear" in _failed(report)


def test_inflated_margin_fails(doc, tmp_path):
    s = _pair(doc, "R3", "R4")["samples"][0]
    s["margins"][3] += 0.5
    report = certify(_save(tmp_path, doc))
    assert _failed(report) == {"R3->R4 margins"}


def test_self_loop_input_changed_fails_invariance(doc, tmp_path):
    loop = next(s for s in doc["self_loops"] if s["region"] == "R1")
    loop["vertex_inputs"][0] = [-6.0, -6.0]
    report = certify(_save(tmp_path, doc))
    assert "R1->R1 invariance" in _failed(report)


def test_changed_scenario_or_model_fails(doc, tmp_path):
    doc["scenario"]["x0"] = [-4.1, -4.0]
    doc["model"]["A"][0][0] += 1e-6
    report = certify(_save(tmp_path, doc))
    assert {"digest", "model"} <= _failed(report)


def test_missing_pair_and_bad_shapes_fail(doc, tmp_path):
    doc["transitions"] = doc["transitions"][1:]
    s = doc["transitions"][0]["samples"][0]
    s["eps"] = s["eps"][:-1]
    report = certify(_save(tmp_path, doc))
    failed = _failed(report)
    assert "structure" in failed and any(name.endswith("shapes") for name in failed)


def test_malformed_file_is_one_failed_check(tmp_path):
    p = tmp_path / "x.json"
    p.write_text("{\"scenario\": 1}")
    report = certify(p)
    assert not report.ok and len(report.checks) == 1
    p.write_text("not json")
    assert not certify(p).ok


def test_certificate_uses_only_numpy_and_the_standard_library():
    tree = ast.parse(CERT.read_text())
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imported |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, "no package-relative imports"
            imported.add(node.module.split(".")[0])
    assert imported <= {"__future__", "hashlib", "itertools", "json", "dataclasses", "pathlib", "typing", "numpy"}


def test_certify_imports_no_builder_scipy_or_geometry(paper_abstraction_path):
    code = (
        "import sys\n"
        "from ncs_ltl.abstraction.certificate import certify\n"
        f"r = certify({str(paper_abstraction_path)!r})\n"
        "bad = [m for m in ('scipy', 'ncs_ltl.geometry', 'ncs_ltl.abstraction.build', 'ncs_ltl.config') "
        "if m in sys.modules]\n"
        "print(r.ok, bad)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert proc.stdout.strip() == "True []", proc.stderr


def test_cli_certify_exit_codes(paper_abstraction_path, doc, tmp_path):
    ok = subprocess.run([sys.executable, "-m", "ncs_ltl.cli", "certify", str(paper_abstraction_path)],
                        cwd=REPO, capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0 and "certificate OK" in ok.stdout
    _pair(doc, "R2", "R3")["samples"][0]["vertex_inputs"][0][0][0] = 7.0
    bad = subprocess.run([sys.executable, "-m", "ncs_ltl.cli", "certify", "--failures-only", str(_save(tmp_path, doc))],
                         cwd=REPO, capture_output=True, text=True, timeout=120)
    assert bad.returncode == 1 and "FAIL" in bad.stdout and "certificate FAILED" in bad.stdout
    missing = subprocess.run([sys.executable, "-m", "ncs_ltl.cli", "certify", str(tmp_path / "none.json")],
                             cwd=REPO, capture_output=True, text=True, timeout=120)
    assert missing.returncode == 2 and len(missing.stderr.strip().splitlines()) == 1


# ---------------------------------------------------------------- computed shapes and inner stay sets
@pytest.fixture(scope="module")
def di_doc(tmp_path_factory) -> dict:
    from ncs_ltl.abstraction.build import build_abstraction
    from ncs_ltl.abstraction.system import save_abstraction
    from ncs_ltl.config import load_scenario

    ab = build_abstraction(load_scenario(REPO / "config" / "double_integrator_4d.yaml"))
    path = save_abstraction(ab, tmp_path_factory.mktemp("di") / "di.json")
    return json.loads(path.read_text())


def test_certificate_passes_on_a_computed_shape_with_inner_stays(di_doc, tmp_path):
    report = certify(_save(tmp_path, di_doc))
    assert report.ok, report.format()
    names = {c.name for c in report.checks}
    assert {"Z", "R2->R2 inside", "R2->R2 invariance", "R1->R2 terminal"} <= names


def test_moved_stay_set_fails_inside_or_invariance(di_doc, tmp_path):
    d = json.loads(json.dumps(di_doc))
    loop = next(s for s in d["self_loops"] if s["region"] == "R2")
    loop["center"][0] += 0.3  # pushed against the region's face; vertices and inputs left as they were
    failed = _failed(certify(_save(tmp_path, d)))
    assert "R2->R2 inside" in failed or "R2->R2 vertex_inputs_in_U" in failed


def test_enlarged_stay_set_fails(di_doc, tmp_path):
    d = json.loads(json.dumps(di_doc))
    loop = next(s for s in d["self_loops"] if s["region"] == "R3")
    e = loop["eps"] * 1.5
    c = loop["center"]
    loop["eps"] = e
    loop["vertices"] = [[ci + e * zi for ci, zi in zip(c, z)] for z in d["Z_vertices"]]
    failed = _failed(certify(_save(tmp_path, d)))
    assert "R3->R3 inside" in failed


def test_landing_outside_the_stay_set_fails_terminal(di_doc, tmp_path):
    # Shrink R1's stay set around its centre: the transitions into R1 that ended in the old set now end
    # outside the new one (still inside R1), which the certificate must refuse.
    d = json.loads(json.dumps(di_doc))
    loop = next(s for s in d["self_loops"] if s["region"] == "R1")
    loop["eps"] *= 0.2
    failed = _failed(certify(_save(tmp_path, d)))
    assert {"R2->R1 terminal", "R3->R1 terminal"} <= failed


def test_computed_shape_must_contain_the_origin(di_doc, tmp_path):
    d = json.loads(json.dumps(di_doc))
    d["Z"]["b"][0] = -abs(d["Z"]["b"][0])
    assert "Z" in _failed(certify(_save(tmp_path, d))) or not certify(_save(tmp_path, d)).ok


@pytest.mark.parametrize("factor", [1.5, 1 / 1.5])
def test_a_stored_pace_that_does_not_give_L_fails(doc, tmp_path, factor):
    # Issue 8: the speed stored per transition must be the one its tubes (their L, on its route) were built for.
    t = _pair(doc, "R2", "R3")
    assert t["nominal_speed"] > 0
    t["nominal_speed"] *= factor
    assert _failed(certify(_save(tmp_path, doc))) == {"R2->R3 pace"}
