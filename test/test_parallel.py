# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Pairs in parallel: the same file, byte for byte, for any number of workers and either engine.

Each route is planned in a fresh child seeded from (seed, i, j) alone, so a route does not depend on which
other routes the same process planned; the tests compare whole files.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from ncs_ltl.abstraction.build import analyse_pair, build_abstraction
from ncs_ltl.abstraction.planner import route_seed
from ncs_ltl.abstraction.system import save_abstraction
from ncs_ltl.config import load_scenario

from conftest import live_children

REPO = Path(__file__).resolve().parent.parent
DATA = Path(__file__).resolve().parent / "data"


@pytest.fixture(scope="module")
def polygons():
    return load_scenario(DATA / "scenario_polygons.yaml")


@pytest.fixture(scope="module")
def one_process_file(polygons, tmp_path_factory) -> bytes:
    path = save_abstraction(build_abstraction(polygons, workers=1), tmp_path_factory.mktemp("p1") / "a.json")
    return path.read_bytes()


def test_process_pool_of_two_gives_the_same_file(polygons, one_process_file, tmp_path):
    two = save_abstraction(build_abstraction(polygons, workers=2), tmp_path / "two.json").read_bytes()
    assert two == one_process_file


def test_dask_local_cluster_of_two_gives_the_same_file(polygons, one_process_file, tmp_path):
    pytest.importorskip("distributed")
    seen = []
    ab = build_abstraction(polygons, workers=2, engine="dask", progress=lambda d, t, label: seen.append(label))
    assert save_abstraction(ab, tmp_path / "dask.json").read_bytes() == one_process_file
    assert len(seen) == len(ab.transitions) + len(ab.self_loops)  # progress for every pair and self-loop


def test_a_route_does_not_depend_on_the_routes_planned_before(polygons):
    # The same pair analysed first, and after every other pair in this process: the same tubes.
    names = [r.name for r in polygons.regions]
    first = analyse_pair(polygons, 0, 2, None)
    for i in range(len(names)):
        for j in range(len(names)):
            if i != j and (i, j) != (0, 2):
                analyse_pair(polygons, i, j, None)
    again = analyse_pair(polygons, 0, 2, None)
    assert first.exists == again.exists and first.L == again.L
    for a, b in zip(first.samples, again.samples):
        assert (a.route == b.route).all() and (a.eps == b.eps).all() and (a.vertex_inputs == b.vertex_inputs).all()


def test_route_seeds_differ_per_pair_and_are_valid_for_ompl():
    seeds = {route_seed(0, i, j) for i in range(6) for j in range(6)}
    assert len(seeds) == 36 and all(1 <= s < 2**31 for s in seeds)
    assert route_seed(0, 1, 2) != route_seed(1, 1, 2)


def test_cli_workers_and_engine_give_the_same_file(tmp_path):
    outs = []
    for extra in (["--workers", "1"], ["--workers", "2", "--engine", "dask"]):
        out = tmp_path / f"ab{len(outs)}.json"
        proc = subprocess.run([sys.executable, "-m", "ncs_ltl.cli", "abstract", "test/data/scenario_cover.yaml",
                               "-o", str(out), *extra], cwd=REPO, capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr
        assert "abstraction" in proc.stderr and "thin->goal" in proc.stdout  # progress bar and table
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]


def test_no_planner_process_outlives_a_build(polygons):
    from ncs_ltl.abstraction.planner import close_all

    close_all()
    before = set(live_children())
    build_abstraction(polygons, workers=1)
    build_abstraction(polygons, workers=2)
    assert set(live_children()) <= before
