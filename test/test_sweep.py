# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""``ncs-ltl sweep``: the front of transmissions against steps per task over nominal speeds (issue 8)."""

from __future__ import annotations

import json

import pytest

from ncs_ltl.cli import main as cli_main
from ncs_ltl.commands.sweep import FrontPoint, mark_front, parse_speeds


def test_parse_speeds():
    assert parse_speeds("0.75,1.5, 2,3,5") == [0.75, 1.5, 2.0, 3.0, 5.0]
    assert parse_speeds("0") == [0.0]  # automatic


def _point(speed, strategy, x, y):
    return FrontPoint(speed, strategy, "p", "laps", x, y, None, None, None, None, None, 1, True)


def test_the_front_is_the_undominated_points_of_each_strategy():
    pts = mark_front([_point(1, "a", 900, 200), _point(2, "a", 400, 100), _point(3, "a", 300, 120),
                      _point(4, "a", 400, 100), _point(1, "b", 900, 50),
                      FrontPoint(5, "a", None, None, None, None, None, None, None, None, None, 0, None, error="x")])
    assert [p.on_front for p in pts] == [False, True, True, True, True, False]


@pytest.mark.parametrize("speeds, match", [
    ("", "--speeds: expected a comma-separated list"),
    ("1,,2", "--speeds: expected a comma-separated list"),
    ("-1", "--speeds: '-1' is negative"),
    ("1,nan", "--speeds: 'nan' is not finite"),
    ("inf", "--speeds: 'inf' is not finite"),
    ("fast", "--speeds: 'fast' is not a number"),
])
def test_bad_speeds_are_one_line_exit_2(paper_example_path, capsys, speeds, match):
    rc = cli_main(["sweep", str(paper_example_path), "--spec", "phi1", "--speeds", speeds])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("ncs-ltl: error: ") and match in err and err.count("\n") == 1


@pytest.mark.parametrize("extra, match", [
    (["--cost", "fuel"], "cost: expected one of hops, steps, transmissions"),
    (["--cost", ""], "got empty"),
    (["--seeds", "0"], "--seeds"),
    (["--disturbance", "gaussian"], "--disturbance"),
    (["--spec", "F p9"], "p9"),
])
def test_bad_arguments_are_one_line_exit_2(paper_example_path, capsys, extra, match):
    args = ["sweep", str(paper_example_path), "--spec", "phi1", "--speeds", "1.5"] + extra
    rc = cli_main(args)
    err = capsys.readouterr().err
    assert rc == 2 and match in err and err.count("\n") == 1


def test_sweep_prints_the_front_and_plots_it(paper_example_path, tmp_path, capsys):
    png, js = tmp_path / "front.png", tmp_path / "front.json"
    rc = cli_main(["sweep", str(paper_example_path), "--spec", "phi2", "--speeds", "1.5,3", "--steps", "1200",
                   "--seeds", "1", "--plot", str(png), "--json", str(js)])
    out = capsys.readouterr().out
    assert rc == 0
    assert "transmissions per lap against steps per lap" in out and "steps/lap" in out
    points = json.loads(js.read_text())
    assert [(p["speed"], p["strategy"]) for p in points] == [(1.5, "interpolation"), (1.5, "optimized"),
                                                             (3.0, "interpolation"), (3.0, "optimized")]
    for p in points:
        assert p["guarantees_hold"] and p["kind"] == "laps" and p["laps"] >= 1 and p["error"] is None
        assert p["lower_bound"] <= p["y"] and p["x"] > 0
    # a faster nominal finishes a lap sooner
    assert points[2]["x"] < points[0]["x"]
    assert any(p["on_front"] for p in points if p["strategy"] == "optimized")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_sweep_of_a_stay(paper_example_path, tmp_path, capsys):
    js = tmp_path / "front.json"
    rc = cli_main(["sweep", str(paper_example_path), "--spec", "phi3", "--speeds", "3", "--steps", "900",
                   "--seeds", "1", "--json", str(js)])
    out = capsys.readouterr().out
    assert rc == 0 and "steps to stay" in out and "tx/100 in stay" in out
    p = json.loads(js.read_text())[1]
    assert p["kind"] == "stay" and p["x"] > 0 and p["y"] > 0 and p["stay_limit_rate"] == pytest.approx(100 / 3)
