# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The campaign (issue 9 item 6) and the hostile disturbance models.

- The campaign's figures against a plain loop over the same runs (simulate, verify_run and task_figures called
  here directly, on controllers built here), whatever the engine, the worker count and the chunking.
- The hostile models keep ``w_k in W``: checked from the recorded states alone, ``w_k = x_{k+1} - A x_k - B u_k``,
  against W's H-representation from the scenario, on a box W, a triangular W and the 4-D double integrator.
- They cost at least as many transmissions as ``adversarial`` where that is expected (the example's phi1 and phi2).
- The CLI's errors: one line, exit 2, nothing written.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ncs_ltl.abstraction.system import save_abstraction
from ncs_ltl.cli import main
from ncs_ltl.config import load_scenario
from ncs_ltl.control import SelfTriggeredController
from ncs_ltl.errors import ScenarioError
from ncs_ltl.planning import plan
from ncs_ltl.simulation import PAPER_FORMULAS, Plant, make_disturbance, simulate, task_figures, verify_run
from ncs_ltl.simulation.campaign import (COUNTERS, plan_campaign, run_campaign, run_length, run_serial, start_state,
                                         summarize_campaign)
from ncs_ltl.simulation.disturbance import NEEDS_CONTROLLER

REPO = Path(__file__).resolve().parent.parent
DATA = Path(__file__).resolve().parent / "data"
HOSTILE = ("blocking", "slack", "lookahead")


@pytest.fixture(scope="module")
def example(paper_scenario, paper_abstraction):
    return paper_scenario, paper_abstraction


def _w(sc, states, inputs) -> np.ndarray:
    """The disturbances a run must have had, from its states and inputs alone (x_{k+1} = A x_k + B u_k + w_k)."""
    X, U = np.asarray(states), np.asarray(inputs)
    return X[1:] - X[:-1] @ sc.model.A.T - U @ sc.model.B.T


def _in_W(sc, w, tol=1e-9) -> bool:
    return bool(np.all(w @ sc.W.H.T <= sc.W.b + tol))


# ---------------------------------------------------------------- the campaign against a plain loop
def _plain_figures(sc, ab, campaign):
    """Every run of the campaign with simulate / verify_run / task_figures, one fresh controller per run."""
    regions = [(r.name, r.polytope) for r in sc.regions]
    R0 = sc.region(ab.init).polytope
    out = []
    for spec in campaign.runs:
        p = campaign.plans[spec.name]
        ctrl = SelfTriggeredController(ab, p.prefix, p.cycle, sc.horizon, scenario=sc, strategy=spec.strategy)
        x0 = start_state(R0, spec.seed) if campaign.start == "random" else sc.x0
        r = simulate(sc, ab, (p.prefix, p.cycle), p.steps, spec.disturbance, spec.seed, controller=ctrl, x0=x0)
        chk = verify_run(sc, ab, (p.prefix, p.cycle), p.formula, r.states)
        out.append((spec.index, r.transmissions, r.transmissions_until(800),
                    task_figures(regions, p.prefix, p.cycle, r.states, r.comm_steps),
                    chk.tube_exits, chk.obstacle_hits, chk.outer_exits, chk.trace_violations, r.outside_packets,
                    int(not _in_W(sc, _w(sc, r.states, r.inputs)))))
    return out


def _campaign_figures(runs):
    return [(f.index, f.transmissions, f.window_transmissions, f.task, f.tube_exits, f.obstacle_hits, f.outer_exits,
             f.trace_violations, f.outside_packets, int(f.w_outside > 0)) for f in runs]


@pytest.fixture(scope="module")
def small(example):
    sc, ab = example
    camp = plan_campaign(sc, ab, ["phi1", "phi3"], 16, disturbances=("uniform", "adversarial", "slack", "lookahead"),
                         strategies=("interpolation", "optimized"), seed=3, steps=700)
    return camp, _plain_figures(sc, ab, camp)


@pytest.mark.parametrize("engine, workers, chunk", [("process", 1, None), ("process", 2, 3), ("process", 2, None)])
def test_campaign_gives_the_plain_loops_figures(small, engine, workers, chunk):
    camp, plain = small
    res = run_campaign(camp, workers=workers, engine=engine, chunk_size=chunk)
    assert [f.index for f in res.runs] == list(range(16))
    assert _campaign_figures(res.runs) == plain
    assert res.violations == 0 and all(f.violations == 0 for f in res.runs)


def test_campaign_on_a_dask_local_cluster_gives_the_same_figures(small):
    pytest.importorskip("distributed")
    camp, plain = small
    res = run_campaign(camp, workers=2, engine="dask", chunk_size=5)
    assert res.engine == "dask" and _campaign_figures(res.runs) == plain
    assert tuple(res.runs) == run_serial(camp)


def test_runs_cycle_through_the_cells_and_seeds(example):
    sc, ab = example
    camp = plan_campaign(sc, ab, ["phi1", "phi2"], 13, disturbances=("uniform", "blocking", "slack"), seed=5,
                         steps=50)
    cells = camp.cells
    assert len(cells) == 6
    assert [(r.name, r.disturbance, r.strategy) for r in camp.runs] == [cells[i % 6] for i in range(13)]
    assert [r.seed for r in camp.runs] == [5 + i // 6 for i in range(13)]


def test_run_lengths_give_whole_laps_and_the_stay(example):
    """Every run completes the laps (or the stay) its length promises, whatever the disturbance model."""
    sc, ab = example
    camp = plan_campaign(sc, ab, ["phi1", "phi3"], 12, disturbances=("uniform", "vertices", "adversarial",
                                                                     "blocking", "slack", "lookahead"), laps=1,
                         stay_steps=50)
    p1, p3 = camp.plans["phi1"], camp.plans["phi3"]
    ctrl = SelfTriggeredController(ab, p1.prefix, p1.cycle, sc.horizon, scenario=sc)
    assert p1.steps == run_length(ctrl, 1) and p1.laps == 1 and p3.laps is None and p3.stay_steps == 50
    res = run_serial(camp)
    for f in res:
        if f.name == "phi1":
            assert len(f.task.steps_per_lap) == 1, f
        else:
            assert f.task.stay_step is not None and f.task.stay_steps >= 50, f
    rows = summarize_campaign(camp, res)
    assert len(rows) == 12 and all(r.violations == 0 for r in rows)
    assert {r.vs_adversarial for r in rows if r.disturbance == "adversarial"} == {1.0}


def test_random_starts_lie_in_the_initial_region_and_follow_the_seed(example):
    sc, ab = example
    R = sc.region(ab.init).polytope
    starts = np.array([start_state(R, s) for s in range(200)])
    assert np.all(R.contains(starts, tol=0.0))
    np.testing.assert_array_equal(starts[7], start_state(R, 7))
    assert len({tuple(x) for x in starts}) == 200
    # uniform: each quarter of the (box) region gets about a quarter of the starts
    lo, hi = R.box
    quarter = ((starts - lo) / (hi - lo) > 0.5) @ np.array([1, 2])
    assert np.bincount(quarter, minlength=4).min() > 30


def test_bad_campaign_requests(example):
    sc, ab = example
    for kwargs, match in [({"runs": 0}, "--runs"), ({"runs": -1}, "--runs"),
                          ({"runs": 2, "disturbances": ("gaussian",)}, "unknown model"),
                          ({"runs": 2, "strategies": ("fast",)}, "unknown strategy"),
                          ({"runs": 2, "laps": 0}, "--laps"), ({"runs": 2, "start": "anywhere"}, "--start")]:
        runs = kwargs.pop("runs")
        with pytest.raises(ScenarioError, match=match):
            plan_campaign(sc, ab, ["phi1"], runs, **kwargs)


# ---------------------------------------------------------------- the hostile models
def _scenarios():
    return [("example", REPO / "config" / "paper_example.yaml", ["phi1", "phi3"]),
            ("polygons", DATA / "scenario_polygons.yaml", ["G(F pw & F pe)", "F pn & F G pe"]),
            ("double integrator", REPO / "config" / "double_integrator_4d.yaml", ["G(F p1 & F p2 & F p3)"])]


@pytest.fixture(scope="module")
def built(example):
    from ncs_ltl.abstraction.build import build_abstraction

    out = {}
    for name, path, formulas in _scenarios():
        if name == "example":
            out[name] = (*example, formulas)
        else:
            sc = load_scenario(path)
            out[name] = (sc, build_abstraction(sc), formulas)
    return out


@pytest.mark.parametrize("scenario", [s[0] for s in _scenarios()])
@pytest.mark.parametrize("kind", HOSTILE)
def test_hostile_models_stay_in_W_and_keep_every_guarantee(built, scenario, kind):
    sc, ab, formulas = built[scenario]
    W = sc.W
    for formula in formulas:
        f = PAPER_FORMULAS.get(formula, formula)
        p = plan(ab, f)
        r = simulate(sc, ab, p, 600, kind, 4)
        w = _w(sc, r.states, r.inputs)
        assert _in_W(sc, w), (kind, scenario, float(np.max(w @ W.H.T - W.b)))
        # each w_k is a vertex of W (up to the round-off of re-deriving it)
        d = np.min(np.linalg.norm(w[:, None, :] - W.vertices[None, :, :], axis=2), axis=1)
        assert d.max() < 1e-9
        chk = verify_run(sc, ab, p, f, r.states)
        assert chk.ok and r.outside_packets == 0, (kind, scenario, formula, chk.problems())


# phi1 is not claimed: on the tubes of the automatic pace (one speed per transition) the adversarial model is the
# strongest there (seed 0: 161 sends a lap against slack's 142 and lookahead's 156); on the earlier tubes of one
# slow speed slack and lookahead found more. The hostile models are other search directions, not upper bounds.
@pytest.mark.parametrize("name", ["phi2"])
def test_slack_and_lookahead_send_at_least_as_often_as_adversarial(example, name):
    """On the example's phi2 (laps), per lap and over the paper's window, from three random starts."""
    sc, ab = example
    p = plan(ab, PAPER_FORMULAS[name])
    ctrl = SelfTriggeredController.from_plan(ab, p, sc.horizon, scenario=sc)
    steps = run_length(ctrl, 1)
    regions = [(r.name, r.polytope) for r in sc.regions]
    R0 = sc.region(ab.init).polytope
    for seed in range(3):
        figs = {}
        for kind in ("adversarial", "slack", "lookahead"):
            r = simulate(sc, ab, p, steps, kind, seed, controller=ctrl, x0=start_state(R0, seed))
            figs[kind] = (task_figures(regions, p.prefix, p.cycle, r.states, r.comm_steps).transmissions_per_lap,
                          r.transmissions_until(800))
        for kind in ("slack", "lookahead"):
            assert figs[kind][0][0] >= figs["adversarial"][0][0], figs
            assert figs[kind][1] >= figs["adversarial"][1], figs


@pytest.mark.parametrize("kind", HOSTILE)
def test_hostile_models_replay_from_the_plants_side(example, kind):
    """A plant that steps with a controller of its own (as the networked plant node does) sees the same w_k.

    The model is fed only what a plant has, ``(k, x_k, u_k)``, and builds on a controller other than the one
    that sends the packets; the run is the offline one, bit for bit.
    """
    sc, ab = example
    p = plan(ab, PAPER_FORMULAS["phi1"])
    offline = simulate(sc, ab, p, 400, kind, 2)
    sender = SelfTriggeredController.from_plan(ab, p, sc.horizon, scenario=sc)
    own = SelfTriggeredController.from_plan(ab, p, sc.horizon, scenario=sc)
    plant = Plant(sc.model, sc.x0, make_disturbance(kind, sc.W, 2, controller=own))
    states = [plant.x.copy()]
    while plant.k < 400:
        for u in sender.packet(plant.k, plant.x).inputs:
            if plant.k >= 400:
                break
            states.append(plant.step(u).copy())
    np.testing.assert_array_equal(np.array(states), offline.states)


def test_a_mirror_of_another_strategy_still_stays_in_W(example):
    """A mirror built on the paper's packets, in a run with optimised packets: it resynchronises, w stays in W."""
    sc, ab = example
    p = plan(ab, PAPER_FORMULAS["phi2"])
    paper = SelfTriggeredController.from_plan(ab, p, sc.horizon, scenario=sc)
    opt = SelfTriggeredController.from_plan(ab, p, sc.horizon, scenario=sc, strategy="optimized")
    for kind in ("slack", "lookahead"):
        r = simulate(sc, ab, p, 400, make_disturbance(kind, sc.W, 0, controller=paper), controller=opt)
        assert _in_W(sc, _w(sc, r.states, r.inputs))
        assert verify_run(sc, ab, p, PAPER_FORMULAS["phi2"], r.states).ok


def test_seeds_choose_the_tie_order_of_blocking(example):
    """The seed orders W's vertices for exact ties (a push along an axis of a box W): runs differ by seed."""
    sc, ab = example
    p = plan(ab, PAPER_FORMULAS["phi1"])
    runs = [simulate(sc, ab, p, 500, "blocking", s) for s in range(4)]
    again = simulate(sc, ab, p, 500, "blocking", 1)
    np.testing.assert_array_equal(again.states, runs[1].states)
    assert len({r.states.tobytes() for r in runs}) > 1


def test_hostile_models_need_a_plain_controller(example):
    from ncs_ltl.control.switching import SwitchingController

    sc, ab = example
    p = plan(ab, PAPER_FORMULAS["phi1"])
    sw = SwitchingController(ab, p.prefix, p.cycle, sc.horizon, scenario=sc)
    assert set(HOSTILE) < set(NEEDS_CONTROLLER)
    for kind in HOSTILE:
        with pytest.raises(ScenarioError, match="needs the controller"):
            make_disturbance(kind, sc.W, 0)
        with pytest.raises(ScenarioError, match="SelfTriggeredController"):
            make_disturbance(kind, sc.W, 0, controller=sw)


# ---------------------------------------------------------------- the command
@pytest.fixture(scope="module")
def abstraction_file(paper_abstraction_path) -> Path:
    return paper_abstraction_path


def test_campaign_command_prints_the_table_and_writes_its_files(abstraction_file, tmp_path, capsys):
    out_json, out_png = tmp_path / "c.json", tmp_path / "h.png"
    rc = main(["campaign", str(REPO / "config" / "paper_example.yaml"), "--runs", "8", "--abstraction",
               str(abstraction_file), "--spec", "phi2", "--spec", "phi3", "--disturbance", "uniform,adversarial",
               "--laps", "1", "--stay-steps", "60", "--workers", "2", "--no-progress", "--json", str(out_json),
               "--plot", str(out_png)])
    text = capsys.readouterr().out
    assert rc == 0
    assert "tx/lap min/med/max/p99" in text and "tx/100 in stay min/med/max/p99" in text
    assert "runs/s" in text and "violations: 0" in text
    doc = json.loads(out_json.read_text())
    assert len(doc["runs"]) == 8 and doc["violations"] == 0 and len(doc["rows"]) == 4
    assert all(r[c] == 0 for r in doc["rows"] for c in COUNTERS)
    assert out_png.stat().st_size > 10_000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.json", "h.png"]  # no temporary file left


@pytest.mark.parametrize("extra, field", [
    (["--runs", "0"], "--runs"), (["--runs", "-5"], "--runs"), (["--runs", "3", "--workers", "0"], "--workers"),
    (["--runs", "3", "--disturbance", "uniform,gaussian"], "--disturbance"),
    (["--runs", "3", "--spec", "G F q9"], "q9"), (["--runs", "3", "--spec", "G(F p1 &"], "does not parse"),
    (["--runs", "3", "--strategy", "fast"], "--strategy"), (["--runs", "3", "--chunk", "0"], "--chunk"),
])
def test_campaign_command_errors_are_one_line(abstraction_file, tmp_path, capsys, extra, field):
    out_json, out_png = tmp_path / "c.json", tmp_path / "h.png"
    rc = main(["campaign", str(REPO / "config" / "paper_example.yaml"), "--abstraction", str(abstraction_file),
               "--no-progress", "--json", str(out_json), "--plot", str(out_png), *extra])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert err.startswith("ncs-ltl: error: ") and "\n" not in err and field in err, err
    assert list(tmp_path.iterdir()) == []


def test_campaign_command_a_scheduler_that_does_not_answer(abstraction_file, tmp_path, capsys):
    pytest.importorskip("distributed")
    import socket

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    rc = main(["campaign", str(REPO / "config" / "paper_example.yaml"), "--runs", "3", "--abstraction",
               str(abstraction_file), "--scheduler", f"tcp://127.0.0.1:{port}", "--no-progress", "--json",
               str(tmp_path / "c.json")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.startswith("ncs-ltl: error: --scheduler: no Dask scheduler answers") and "\n" not in err
    assert list(tmp_path.iterdir()) == []


def test_an_abstraction_of_another_scenario_is_refused(tmp_path, capsys, built):
    sc, ab, _ = built["polygons"]
    path = save_abstraction(ab, tmp_path / "poly.json")
    rc = main(["campaign", str(REPO / "config" / "paper_example.yaml"), "--runs", "2", "--abstraction", str(path),
               "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.startswith("ncs-ltl: error: ") and "\n" not in err


def test_a_damaged_abstraction_file_is_refused(abstraction_file, tmp_path, capsys):
    """The campaign reads its abstraction through the gate: a cut file, a forged tube, one line each."""
    text = abstraction_file.read_text()
    cut = tmp_path / "cut.json"
    cut.write_text(text[: len(text) // 2])
    doc = json.loads(text)
    t = next(t for t in doc["transitions"] if t["exists"])
    t["samples"][0]["eps"][1] *= 3.0  # a tube three times too large: the certificate fails
    forged = tmp_path / "forged.json"
    forged.write_text(json.dumps(doc))
    for path in (cut, forged):
        rc = main(["campaign", str(REPO / "config" / "paper_example.yaml"), "--runs", "2", "--abstraction",
                   str(path), "--no-progress", "--json", str(tmp_path / "out.json")])
        err = capsys.readouterr().err.strip()
        assert rc == 2 and err.startswith("ncs-ltl: error: ") and "\n" not in err, err
    assert not (tmp_path / "out.json").exists()
