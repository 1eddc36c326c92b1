# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Issue 11 on the real nodes: the scene, the path and the transmission markers of a networked run, in its bag.

A lockstep run of plant, controller and recorder (three processes over DDS);
the bag is then read with ``rosbags`` (an independent reader and CDR decoder,
not the project's mcap path), and what the markers hold is compared with the
abstraction file and the scenario directly (hulls by scipy, tubes as
``c_l + eps_l Z`` from the stored samples), not with the code that drew them.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import ConvexHull

rclpy = pytest.importorskip("rclpy")
rosbags = pytest.importorskip("rosbags")

from rosbags.rosbag2 import Reader  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from ncs_ltl.ros.network import NodeGraph, free_domain_id, run_network  # noqa: E402
from ncs_ltl.simulation import PAPER_FORMULAS  # noqa: E402
from ncs_ltl.planning import plan  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TOL = 1e-9
STEPS = 120


@pytest.fixture(scope="module")
def run_bag(tmp_path_factory, paper_abstraction_path):
    tmp = tmp_path_factory.mktemp("viz_network")
    g = NodeGraph(free_domain_id(), tmp)
    try:
        bag = tmp / "run_bag"
        net = run_network(paper_abstraction_path, "phi1", bag=bag, steps=STEPS, seed=3, disturbance="uniform",
                          time_scale=0.0, domain_id=g.domain_id, logdir=tmp / "logs",
                          extra_params={"plant": {"packet_timeout": 20.0}})
        assert net.ok and net.exit_codes == {"recorder": 0, "controller": 0, "plant": 0}, net
    finally:
        g.close()
    return bag


def _read(bag: Path) -> dict[str, list]:
    """Every message of the bag, decoded by rosbags, per topic (resolved name), in log order."""
    store = get_typestore(Stores.ROS2_JAZZY)
    out: dict[str, list] = {}
    with Reader(bag) as reader:
        for conn, _, raw in reader.messages():
            out.setdefault(conn.topic, []).append(store.deserialize_cdr(raw, conn.msgtype))
    return out


def _xy(points) -> np.ndarray:
    return np.array([[p.x, p.y] for p in points], dtype=float).reshape(-1, 2)


def _same_set(got: np.ndarray, want: np.ndarray, what: str) -> None:
    """Every point of ``want`` within TOL of one of ``got``, and the other way round."""
    got = np.unique(np.round(got, 12), axis=0)
    d = np.linalg.norm(got[:, None, :] - want[None, :, :], axis=2)
    assert d.min(axis=0).max() <= TOL, f"{what}: a vertex of the abstraction is not drawn"
    assert d.min(axis=1).max() <= TOL, f"{what}: a drawn point is not a vertex of the abstraction"


def _hull(V: np.ndarray) -> np.ndarray:
    P = np.asarray(V, dtype=float)[:, :2]
    return P[ConvexHull(P).vertices]


def test_scene_path_and_transmissions_in_the_bag(run_bag, paper_scenario, paper_abstraction):
    topics = _read(run_bag)
    by_rel = {rel: next(t for t in topics if t.endswith(rel)) for rel in
              ("ncs/scene", "ncs/path", "ncs/transmissions", "ncs/state", "ncs/tube", "ncs/position", "/diagnostics")}

    # the scene: every region, obstacle and plan tube, at the abstraction's coordinates
    scene = topics[by_rel["ncs/scene"]][-1]
    markers = {}
    for m in scene.markers:
        markers.setdefault(m.ns, {})[m.id] = m
    assert scene.markers[0].action == 3 and scene.markers[0].text.startswith("ctl_")   # DELETEALL, bound
    assert all(m.header.frame_id == "map" for m in scene.markers)
    regions = {m.text.split(":")[0]: m for m in markers["regions"].values()}
    assert set(regions) == {r.name for r in paper_scenario.regions}
    for r in paper_scenario.regions:
        assert regions[r.name].text == f"{r.name}:{r.proposition}"
        _same_set(_xy(regions[r.name].points), _hull(r.polytope.vertices), f"region {r.name}")
    obstacles = {m.text: m for m in markers.get("obstacles", {}).values()}
    assert set(obstacles) == {o.name for o in paper_scenario.obstacles}
    for o in paper_scenario.obstacles:
        _same_set(_xy(obstacles[o.name].points), _hull(o.polytope.vertices), f"obstacle {o.name}")
    _same_set(_xy(markers["outer"][0].points), _hull(paper_scenario.outer.vertices), "outer set")

    pl = plan(paper_abstraction, PAPER_FORMULAS["phi1"])
    route = list(pl.prefix) + list(pl.cycle) + [pl.cycle[0]]
    pairs = {(a, b) for a, b in zip(route, route[1:]) if a != b}
    Zv = np.asarray(paper_abstraction.Z_vertices, dtype=float)
    tube_ns = {ns for ns in markers if ns.startswith("tubes/")}
    want_ns = {f"tubes/{a}->{b}/{si}" for a, b in pairs
               for si in range(len(paper_abstraction.transitions[(a, b)].samples))}
    assert tube_ns == want_ns                                   # every transition of the plan, every start sample
    n_tubes = 0
    for ns in sorted(tube_ns):
        name, si = ns[len("tubes/"):].rsplit("/", 1)
        s = paper_abstraction.transitions[tuple(name.split("->"))].samples[int(si)]
        ids = sorted(markers[ns])
        assert ids[0] == 0 and ids[-1] == s.L                   # first and last tube always, decimated between
        for l in ids:
            _same_set(_xy(markers[ns][l].points), _hull(s.centers[l] + s.eps[l] * Zv), f"{ns} tube {l}")
            n_tubes += 1
    assert n_tubes >= 2 * len(want_ns)
    assert any(m.ns == "plan" and "projection: x1,x2" in m.text for m in scene.markers)

    # the path: one pose per step, at the ground truth
    path = topics[by_rel["ncs/path"]][-1]
    assert len(path.poses) == STEPS + 1
    truth = [m for m in topics[next(t for t in topics if t.endswith("ncs/ground_truth"))]]
    X = np.array([list(m.position) for m in truth], dtype=float)
    assert X.shape[0] == STEPS + 1
    np.testing.assert_allclose(_xy([p.pose.position for p in path.poses]), X[:, :2], rtol=0, atol=TOL)
    period_ns = round(paper_scenario.model.period * 1e9)
    assert [p.header.stamp.sec * 10 ** 9 + p.header.stamp.nanosec for p in path.poses] == \
        [k * period_ns for k in range(STEPS + 1)]                      # pose k stamped t_k = k h
    positions = topics[by_rel["ncs/position"]]
    assert len(positions) == STEPS + 1
    np.testing.assert_allclose(_xy([m.point for m in positions]), X[:, :2], rtol=0, atol=TOL)

    # the transmissions: one marker per state message, at its x_k
    states = topics[by_rel["ncs/state"]]
    arrays = topics[by_rel["ncs/transmissions"]]
    tx = [m for a in arrays for m in a.markers if m.action == 0]
    assert len(arrays) <= STEPS // 10 + 2                 # one array per chunk (10 steps), not one per message
    assert len(tx) == len(states) > 1
    for marker, st in zip(tx, states):
        t_ns = st.header.stamp.sec * 10 ** 9 + st.header.stamp.nanosec
        assert marker.text.startswith("run_") and marker.text.endswith(f"/k={t_ns // period_ns}")
        x = np.array(st.position, dtype=float)
        p = marker.pose.position
        assert abs(p.x - x[0]) <= TOL and abs(p.y - x[1]) <= TOL
        assert (marker.header.stamp.sec, marker.header.stamp.nanosec) == (st.header.stamp.sec, st.header.stamp.nanosec)
    assert topics[by_rel["ncs/tube"]]                           # the current tube was drawn

    # /diagnostics: the three nodes, with levels and counters
    names = {s.name.split(": ")[0] for d in topics[by_rel["/diagnostics"]] for s in d.status}
    assert {"ncs_ltl/plant", "ncs_ltl/controller", "ncs_ltl/recorder"} <= names, names
    plant_tube = [s for d in topics[by_rel["/diagnostics"]] for s in d.status if s.name == "ncs_ltl/plant: tube"]
    assert plant_tube and all(s.level == 0 for s in plant_tube)            # every state in its tube
    assert any(kv.key == "states_sent" for kv in plant_tube[-1].values)
    rec = [s for d in topics[by_rel["/diagnostics"]] for s in d.status if s.name == "ncs_ltl/recorder: run"]
    assert rec[-1].message == "closed: complete" and rec[-1].level == 0    # its last word, written into the bag


def _report(bag: Path, figure: Path, capsys) -> dict:
    from ncs_ltl import cli

    capsys.readouterr()
    assert cli.main(["report", str(bag), "--figure", str(figure), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_report_draws_the_figure_from_the_markers(run_bag, tmp_path, capsys):
    fig = tmp_path / "fig.png"
    rep = _report(run_bag, fig, capsys)
    assert fig.is_file() and fig.stat().st_size > 10_000
    assert rep["scene"].startswith("markers of 4 regions"), rep["scene"]
    assert f"path of {STEPS + 1} poses" in rep["scene"] and "set apart" not in rep["scene"]


def test_a_bag_without_scene_markers_still_reports_and_says_so(tmp_path, paper_abstraction_path, capsys):
    g = NodeGraph(free_domain_id(), tmp_path)
    try:
        bag = tmp_path / "bag_no_scene"
        net = run_network(paper_abstraction_path, "phi1", bag=bag, steps=40, seed=1, time_scale=0.0,
                          domain_id=g.domain_id, logdir=tmp_path / "logs",
                          extra_params={"controller": {"visualization": False},
                                        "plant": {"packet_timeout": 0.3, "drop_packets": 0.3, "drop_seed": 2}})
        assert net.ok, net
    finally:
        g.close()
    fig = tmp_path / "fig.png"
    rep = _report(bag, fig, capsys)
    assert rep["scene"].startswith("missing: the bag holds no scene markers"), rep["scene"]
    assert fig.is_file()
    # the lossy link in /diagnostics: the plant's last word (published before its 'done') says WARN, with the counts
    topics = _read(bag)
    assert not any(t.endswith("ncs/scene") and topics[t] for t in topics)
    link = [s for d in topics["/diagnostics"] for s in d.status if s.name == "ncs_ltl/plant: link"]
    values = {kv.key: kv.value for kv in link[-1].values}
    assert int(values["resends"]) >= 1 and link[-1].level == 1, (link[-1].message, values)
    run = [s for d in topics["/diagnostics"] for s in d.status if s.name == "ncs_ltl/plant: run"]
    assert run[-1].message == "done" and run[-1].level == 0


def test_projection_naming_a_missing_coordinate_is_one_line(tmp_path, paper_abstraction_path):
    out = subprocess.run([sys.executable, "-m", "ncs_ltl.ros.controller_node", "--ros-args",
                          "-p", f"abstraction:={paper_abstraction_path}", "-p", "projection:=x1,x7"],
                         capture_output=True, text=True, cwd=ROOT, timeout=120,
                         env={**os.environ, "ROS_DOMAIN_ID": str(free_domain_id()),
                              "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"})
    assert out.returncode == 2, out
    lines = [ln for ln in out.stderr.splitlines() if ln.strip()]
    assert lines == ["controller: error: parameter projection: coordinate x7 does not exist "
                     "(the state has 2: x1 .. x2)"], out.stderr


def _copy_with(src: Path, dst: Path, extra: list[tuple[str, bytes]]) -> None:
    """The bag ``src`` written again to ``dst`` (every message, attachment and record), then ``extra`` messages."""
    from mcap.reader import make_reader

    from ncs_ltl.ros.bag import BagWriter, bag_file

    w = BagWriter(dst)
    last = 0
    with open(bag_file(src), "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            w.add_topic(channel.topic, schema.name)
            w.write(channel.topic, message.data, message.log_time, message.publish_time, message.sequence)
            last = max(last, message.log_time)
        f.seek(0)
        for att in make_reader(f).iter_attachments():
            w.attach(att.name, att.data, att.media_type)
        f.seek(0)
        for md in make_reader(f).iter_metadata():
            w.add_metadata(md.name, dict(md.metadata))
    for i, (topic, data) in enumerate(extra):
        w.write(topic, data, last + 1 + i)
    w.close()


def test_strangers_on_the_viz_topics_neither_crash_nor_draw_into_the_report(run_bag, tmp_path, capsys,
                                                                            paper_scenario):
    """The report still draws the run's own markers when strangers wrote after them.

    Garbage bytes, an unbound scene, another controller's scene, unbound and
    foreign transmission markers and a path that is not the plant's.
    """
    from ncs_ltl.ros import viz as V
    from ncs_ltl.scene import workspace_scene

    topics = _read(run_bag)
    scene_t = next(t for t in topics if t.endswith("ncs/scene"))
    tx_t = next(t for t in topics if t.endswith("ncs/transmissions"))
    path_t = next(t for t in topics if t.endswith("ncs/path"))
    fake = V.scene_markers(workspace_scene(paper_scenario), 0)
    fake["markers"] = fake["markers"][:1] + fake["markers"][3:]          # a region short: not the run's scene
    other = dict(fake, markers=[dict(fake["markers"][0], text="ctl_" + "0" * 16 + "/")] + fake["markers"][1:])
    extra = [(scene_t, b"\x00\x01\x00\x00garbage"), (scene_t, V.encode(V.TYPE_MARKER_ARRAY, fake)),
             (scene_t, V.encode(V.TYPE_MARKER_ARRAY, other)),
             (tx_t, V.encode(V.TYPE_MARKER_ARRAY, {"markers": [V.transmission_marker(0, 5, [9.0, 9.0], 0)]})),
             (tx_t, V.encode(V.TYPE_MARKER_ARRAY, {"markers": [V.transmission_marker(
                 1, 6, [9.0, 9.0], 0, tag=f"run_{'1' * 16}/plant_{'2' * 16}/")]})),
             (tx_t, b"\x00\x01\x00\x00\xff"),
             (path_t, V.encode(V.TYPE_PATH, V.path_msg([[9.0, 9.0]] * 3, 10 ** 8)))]
    bag = tmp_path / "hostile_bag"
    _copy_with(run_bag, bag, extra)
    rep = _report(bag, tmp_path / "fig.png", capsys)
    assert rep["scene"].startswith("markers of 4 regions"), rep["scene"]
    assert f"path of {STEPS + 1} poses" in rep["scene"]
    n_states = len(topics[next(t for t in topics if t.endswith("ncs/state"))])
    assert f"; {n_states} transmission markers" in rep["scene"]
    assert "7 markers of other plants or controllers set apart" in rep["scene"], rep["scene"]
