# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Seeing the run (issue 11): the scene and the run as data, their ROS messages, the bag, the figure, Foxglove.

The bag is written with the project's own writer and read back by an
independent reader (rosbags); the marker coordinates are compared with the
abstraction's numbers recomputed here from the stored tubes. The ROS
converters are checked on a private rclpy Context, the Foxglove stream with a
plain WebSocket client speaking the Foxglove WebSocket protocol.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent
DATA = Path(__file__).resolve().parent / "data"
TOL = 1e-9


# ---------------------------------------------------------------- plain data
def test_projection_parses_and_refuses_coordinates_that_do_not_exist():
    from ncs_ltl.errors import ScenarioError
    from ncs_ltl.scene import parse_projection

    assert parse_projection(None, 2) == (0, 1)
    assert parse_projection("", 5) == (0, 1)
    assert parse_projection("x1,x3", 3) == (0, 2)
    assert parse_projection("3, 1, 2", 4) == (2, 0, 1)
    assert parse_projection([2, 4], 4) == (1, 3)
    assert parse_projection(None, 1) == (0,)
    for spec, n, words in (("x1,x4", 3, "x4 does not exist"), ("x0,x1", 2, "x0 does not exist"),
                           ("x1", 3, "two or three"), ("x1,x2,x3,x4", 4, "two or three"),
                           ("x1,x1", 2, "named twice"), ("y1,x2", 2, "not a coordinate"), ([True, 2], 2, "not a")):
        with pytest.raises(ScenarioError) as err:
            parse_projection(spec, n)
        msg = str(err.value)
        assert msg.startswith("projection: ") and words in msg and "\n" not in msg


def test_bad_projection_on_the_command_line_is_one_line_exit_2(paper_abstraction_path):
    proc = subprocess.run([sys.executable, "-m", "ncs_ltl.cli", "simulate", str(REPO / "config" / "paper_example.yaml"),
                           "--spec", "phi1", "--steps", "10", "--abstraction", str(paper_abstraction_path),
                           "--projection", "x1,x3"], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert lines == ["ncs-ltl: error: projection: coordinate x3 does not exist (the state has 2: x1 .. x2)"]


def test_lower_bound_curve_is_the_backward_program_at_every_step():
    from ncs_ltl.abstraction.costs import fewest_sends
    from ncs_ltl.scene import lower_bound_curve

    rng = np.random.default_rng(7)
    for trial in range(60):
        H = int(rng.integers(1, 8))
        N = int(rng.integers(0, 60))
        fit = rng.integers(1, H + 2, size=N + 1)
        curve = lower_bound_curve(fit, H)
        ref = [fewest_sends(fit[:K + 1], H) for K in range(N + 1)]
        assert curve.tolist() == ref, (trial, H, fit.tolist())


def test_decimate_keeps_the_ends_and_the_count():
    from ncs_ltl.scene import decimate

    assert decimate(5, 12) == [0, 1, 2, 3, 4, 5]
    for L in (11, 12, 57, 300):
        idx = decimate(L, 12)
        assert idx[0] == 0 and idx[-1] == L and len(idx) <= 12 and idx == sorted(set(idx))


def test_three_dimensional_scene_projects_exact_vertices():
    from ncs_ltl.abstraction.build import build_abstraction
    from ncs_ltl.config import load_scenario
    from ncs_ltl.planning import plan
    from ncs_ltl.scene import build_scene, parse_projection

    sc = load_scenario(DATA / "scenario_3d.yaml")
    ab = build_abstraction(sc)
    names = sc.propositions
    pl = plan(ab, f"F {names[-1]}")
    for spec in ("x1,x3", "x3,x2,x1"):
        axes = parse_projection(spec, sc.n)
        scene = build_scene(sc, ab, pl.prefix, pl.cycle, axes=axes)
        assert scene.dim == len(axes)
        for r, shape in zip(sc.regions, scene.regions):
            _same_points(shape.points, np.asarray(r.polytope.vertices)[:, list(axes)], hull_only=True)
        Zv = np.asarray(ab.Z_vertices)
        for t in scene.tubes:
            s = ab.transitions[tuple(t.name.split("->"))].samples[t.sample]
            _same_points(t.points, (s.centers[t.step] + s.eps[t.step] * Zv)[:, list(axes)], hull_only=True)
        if scene.dim == 3:  # a box in 3-D: 8 corners, 12 edges (no face diagonals), 12 triangles
            assert all(t.points.shape[0] == 8 and t.edges.shape[0] == 12 and t.triangles.shape[0] == 12
                       for t in scene.tubes)


def _same_points(got, expected, hull_only=False):
    """Every point of ``got`` is a row of ``expected`` within TOL, and (unless hull_only) conversely."""
    got = np.unique(np.round(np.asarray(got, dtype=float), 12), axis=0)
    exp = np.unique(np.round(np.asarray(expected, dtype=float), 12), axis=0)
    for p in got:
        assert np.min(np.max(np.abs(exp - p), axis=1)) <= TOL, p
    if not hull_only:
        for p in exp:
            assert np.min(np.max(np.abs(got - p), axis=1)) <= TOL, p


def test_diagnostic_levels():
    from ncs_ltl.ros import viz as V

    ok = V.diagnostic_statuses("plant", {"outside_tube": 0, "late_steps": 0, "resends": 0, "timeouts": 0,
                                         "rejected": {"stale": 0}})
    assert [s["level"] for s in ok] == [V.OK] * 4
    assert {s["name"] for s in ok} == {"ncs_ltl/plant: tube", "ncs_ltl/plant: timing", "ncs_ltl/plant: link",
                                       "ncs_ltl/plant: messages"}
    bad = {s["name"].split(": ")[1]: s for s in V.diagnostic_statuses(
        "plant", {"outside_tube": 2, "late_steps": 1, "resends": 3, "timeouts": 0, "rejected": {"stale": 1}})}
    assert bad["tube"]["level"] == V.ERROR and bad["timing"]["level"] == V.WARN
    assert bad["link"]["level"] == V.WARN and bad["messages"]["level"] == V.WARN
    assert {"key": "resends", "value": "3"} in bad["link"]["values"]
    assert {"key": "rejected", "value": json.dumps({"stale": 1})} in bad["link"]["values"]
    ctl = V.diagnostic_statuses("controller", {"rejected": {"future": 0}})
    assert [s["name"] for s in ctl] == ["ncs_ltl/controller: messages"] and ctl[0]["level"] == V.OK


# ---------------------------------------------------------------- the messages, on a private rclpy Context
@pytest.mark.ros
def test_converters_give_the_ros_types_and_the_same_content_as_the_bag_bytes(paper_scenario, paper_abstraction):
    rclpy = pytest.importorskip("rclpy")
    from rclpy.serialization import deserialize_message, serialize_message

    from ncs_ltl.planning import plan
    from ncs_ltl.ros import viz as V
    from ncs_ltl.ros.network import free_domain_id
    from ncs_ltl.scene import build_scene

    pl = plan(paper_abstraction, "G(F p1 & F p2 & F p3 & F p4)")
    scene = build_scene(paper_scenario, paper_abstraction, pl.prefix, pl.cycle)
    built = {
        V.TYPE_MARKER_ARRAY: V.scene_markers(scene, 0),
        V.TYPE_MARKER: V.transmission_marker(4, 17, [1.5, -2.0], 17 * 50_000_000),
        V.TYPE_PATH: V.path_msg(np.arange(12.0).reshape(6, 2), 50_000_000),
        V.TYPE_POINT: V.position_msg([0.25, -3.5], 5),
        V.TYPE_JOINT_STATE: V.metrics_msg(5, {"l_star": 4, "transmissions": 7, "margin": 0.5}),
        V.TYPE_DIAGNOSTICS: V.diagnostics_msg(5, V.diagnostic_statuses("plant", {"outside_tube": 1})),
    }
    for type_name, data in built.items():
        msg = V.to_msg(type_name, data)
        assert type(msg).__module__.startswith(type_name.split("/")[0])
        # Our CDR (mcap_ros2, what the bag and Foxglove get) decodes in rclpy to the message rclpy itself
        # serialises (compared after the wire: float32 fields round; padding bytes may differ, Fast CDR
        # leaves them uninitialised).
        wire = deserialize_message(serialize_message(msg), type(msg))
        assert deserialize_message(V.encode(type_name, data), type(msg)) == wire
    arr = V.to_msg(V.TYPE_MARKER_ARRAY, built[V.TYPE_MARKER_ARRAY])
    assert all(m.header.frame_id == "map" for m in arr.markers)
    assert V.scene_from_markers(arr).plan_text == scene.plan_text

    # Publish on a private context: a subscriber that joins after the scene was published still gets it
    # (transient local), both as an rclpy message and as the bytes of encode().
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=free_domain_id())
    try:
        from rclpy.executors import SingleThreadedExecutor
        from visualization_msgs.msg import MarkerArray

        pub_node = rclpy.create_node("viz_pub", context=ctx)
        sub_node = rclpy.create_node("viz_sub", context=ctx)
        pub = pub_node.create_publisher(MarkerArray, V.TOPIC_SCENE, V.qos_profile(V.TOPIC_SCENE))
        raw_pub = pub_node.create_publisher(MarkerArray, "ncs/scene_raw", V.qos_profile(V.TOPIC_SCENE))
        pub.publish(arr)
        raw_pub.publish(V.encode(V.TYPE_MARKER_ARRAY, built[V.TYPE_MARKER_ARRAY]))
        got: dict[str, object] = {}
        sub_node.create_subscription(MarkerArray, V.TOPIC_SCENE, lambda m: got.setdefault("obj", m),
                                     V.qos_profile(V.TOPIC_SCENE))
        sub_node.create_subscription(MarkerArray, "ncs/scene_raw", lambda m: got.setdefault("raw", m),
                                     V.qos_profile(V.TOPIC_SCENE))
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(pub_node)
        ex.add_node(sub_node)
        end = time.monotonic() + 30
        while len(got) < 2 and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.1)
        wire = deserialize_message(serialize_message(arr), MarkerArray)
        assert got.get("obj") == wire and got.get("raw") == wire
        assert pub_node.resolve_topic_name(V.TOPIC_SCENE) == "/ncs/scene"
        ex.shutdown()
        pub_node.destroy_node()
        sub_node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


# ---------------------------------------------------------------- the bag, read by rosbags
@pytest.fixture(scope="module")
def offline_bag(tmp_path_factory, paper_scenario, paper_abstraction):
    """An offline run written as the nodes will publish it (ncs_ltl.ros.live, BagWriter), and the run."""
    from ncs_ltl.planning import plan
    from ncs_ltl.ros.live import stream_run
    from ncs_ltl.simulation import simulate

    pl = plan(paper_abstraction, "G(F p1 & F p2 & F p3 & F p4)")
    res = simulate(paper_scenario, paper_abstraction, pl, 400, "uniform", 2)
    bag = tmp_path_factory.mktemp("viz") / "bag"
    summary = stream_run(paper_scenario, paper_abstraction, res, bag, formula="phi1", rate=0, say=lambda s: None)
    return bag, res, pl, summary


def _rosbags_read(bag):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out: dict[str, list] = {}
    with AnyReader([Path(bag)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, _, raw in reader.messages():
            out.setdefault(conn.topic, []).append((conn.msgtype, reader.deserialize(raw, conn.msgtype)))
    return out


def test_bag_markers_hold_the_abstraction_exactly_read_by_rosbags(offline_bag, paper_scenario, paper_abstraction):
    from ncs_ltl.control.schedule import plan_pairs
    from ncs_ltl.scene import TUBES_PER_TRANSITION, decimate

    bag, res, pl, _ = offline_bag
    msgs = _rosbags_read(bag)
    assert {t for t, _ in msgs["/ncs/scene"]} == {"visualization_msgs/msg/MarkerArray"}
    markers = msgs["/ncs/scene"][-1][1].markers
    assert all(m.header.frame_id == "map" for m in markers)

    def xy(m):
        return np.array([[p.x, p.y] for p in m.points])

    by_ns: dict[str, list] = {}
    for m in markers:
        by_ns.setdefault(m.ns, []).append(m)
    # Every region (with its proposition) and every obstacle, with the scenario's vertices.
    regions = {m.text: m for m in by_ns["regions"]}
    assert set(regions) == {f"{r.name}:{r.proposition}" for r in paper_scenario.regions}
    for r in paper_scenario.regions:
        _same_points(xy(regions[f"{r.name}:{r.proposition}"]), r.polytope.vertices)
    obstacles = {m.text: m for m in by_ns["obstacles"]}
    assert set(obstacles) == {o.name for o in paper_scenario.obstacles}
    for o in paper_scenario.obstacles:
        _same_points(xy(obstacles[o.name]), o.polytope.vertices)
    _same_points(xy(by_ns["outer"][0]), paper_scenario.outer.vertices)
    # Every tube of every transition the plan crosses (decimated), each equal to centers + eps * Z_vertices.
    pre, cyc = plan_pairs(pl.prefix, pl.cycle)
    crossed = {p for p in pre + cyc if p[0] != p[1]}
    Zv = np.asarray(paper_abstraction.Z_vertices)
    drawn = 0
    for src, dst in crossed:
        t = paper_abstraction.transitions[(src, dst)]
        for si, s in enumerate(t.samples):
            tubes = {m.id: m for m in by_ns[f"tubes/{src}->{dst}/{si}"]}
            assert sorted(tubes) == decimate(t.L, TUBES_PER_TRANSITION)
            for l, m in tubes.items():
                _same_points(xy(m), s.centers[l] + s.eps[l] * Zv)
                drawn += 1
            nominal = by_ns[f"nominal/{src}->{dst}"][si]
            np.testing.assert_allclose(xy(nominal), s.centers, rtol=0, atol=TOL)
    assert drawn == sum(1 for ns in by_ns if ns.startswith("tubes/") for _ in by_ns[ns])
    # The path: one pose per step, at the ground truth.
    truth = np.array([m.position for _, m in msgs["/ncs/ground_truth"]])
    assert truth.shape == (res.steps + 1, 2)
    path = msgs["/ncs/path"][-1][1]
    assert len(path.poses) == res.steps + 1
    np.testing.assert_allclose([[p.pose.position.x, p.pose.position.y] for p in path.poses], truth, rtol=0, atol=0)
    assert [p.header.stamp.sec * 10**9 + p.header.stamp.nanosec for p in path.poses] == \
        [k * 50_000_000 for k in range(res.steps + 1)]
    chunks = sorted(msgs["/ncs/trajectory"], key=lambda tm: tm[1].id)
    joined = np.vstack([xy(m) if i == 0 else xy(m)[1:] for i, (_, m) in enumerate(chunks)])
    np.testing.assert_allclose(joined, truth, rtol=0, atol=0)
    # The transmission markers: as many as state messages, at their positions.
    states = [m for _, m in msgs["/ncs/state"]]
    tx = [mk for _, m in msgs["/ncs/transmissions"] for mk in m.markers]
    assert len(tx) == len(states) == res.transmissions
    for st, m in zip(states, tx):
        assert (m.pose.position.x, m.pose.position.y) == tuple(st.position)
        assert m.header.stamp == st.header.stamp
    # The current tube follows the state; the x(t) point is every step.
    assert len(msgs["/ncs/position"]) == res.steps + 1
    assert {t for t, _ in msgs["/diagnostics"]} == {"diagnostic_msgs/msg/DiagnosticArray"}
    assert len(msgs["/ncs/metrics"]) == res.transmissions
    l_star = [int(m.position[0]) for _, m in msgs["/ncs/metrics"]]
    assert l_star == res.l_star.tolist()


def test_our_reader_agrees_and_the_figure_is_drawn_from_the_markers(offline_bag, paper_scenario, paper_abstraction,
                                                                    tmp_path):
    from ncs_ltl.control import SelfTriggeredController
    from ncs_ltl.plotting import draw_run_figure
    from ncs_ltl.ros.bag import read_bag
    from ncs_ltl.ros.viz import bag_figure_data, describe_scene, load_viz

    bag, res, pl, _ = offline_bag
    rec = load_viz(read_bag(bag))
    assert rec.scene is not None and len(rec.scene.regions) == len(paper_scenario.regions)
    assert rec.path.shape == (res.steps + 1, 2)
    np.testing.assert_array_equal(rec.path, res.states)
    assert [k for _, k, _ in rec.transmissions] == res.comm_steps.tolist()
    assert "4 regions, 3 obstacles" in describe_scene(rec)
    ctrl = SelfTriggeredController(paper_abstraction, pl.prefix, pl.cycle, paper_scenario.horizon,
                                   scenario=paper_scenario)
    data = bag_figure_data(rec, paper_scenario, ctrl, res.states, res.comm_steps, res.l_star)
    assert data.note == "" and data.scene is rec.scene
    assert data.series.sent[-1] == res.transmissions and data.series.margin.min() > 0
    assert draw_run_figure(data, tmp_path / "fig.png").stat().st_size > 10_000


def test_a_bag_without_scene_markers_still_draws_and_says_so(tmp_path, paper_scenario, paper_abstraction):
    from ncs_ltl.control import SelfTriggeredController
    from ncs_ltl.planning import plan
    from ncs_ltl.plotting import draw_run_figure
    from ncs_ltl.ros import viz as V
    from ncs_ltl.ros.bag import BagWriter, read_bag
    from ncs_ltl.simulation import simulate

    pl = plan(paper_abstraction, "G(F p2 & F p3)")
    res = simulate(paper_scenario, paper_abstraction, pl, 60, "uniform", 0)
    with BagWriter(tmp_path / "old") as w:  # the traffic only, as bags were recorded before issue 11
        w.add_topic("/ncs/ground_truth", V.TYPE_STATE)
        for k, x in enumerate(res.states):
            w.write("/ncs/ground_truth", V.joint_state_msg(k * 50_000_000, ["x1", "x2"], x))
    rec = V.load_viz(read_bag(tmp_path / "old"))
    assert rec.scene is None and rec.path is None and not rec.transmissions
    assert V.describe_scene(rec).startswith("missing: ")
    ctrl = SelfTriggeredController(paper_abstraction, pl.prefix, pl.cycle, paper_scenario.horizon,
                                   scenario=paper_scenario)
    data = V.bag_figure_data(rec, paper_scenario, ctrl, res.states, res.comm_steps, res.l_star)
    assert data.note == V.NO_SCENE
    np.testing.assert_array_equal(data.path, res.states)
    assert draw_run_figure(data, tmp_path / "old.png").is_file()


# ---------------------------------------------------------------- Foxglove, live
def test_foxglove_stream_reaches_a_websocket_client(tmp_path, paper_abstraction_path):
    pytest.importorskip("foxglove")
    from websockets.sync.client import connect

    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    bag = tmp_path / "fox_bag"
    proc = subprocess.Popen(
        [sys.executable, "-u", "-m", "ncs_ltl.cli", "simulate", str(REPO / "config" / "paper_example.yaml"),
         "--spec", "phi1", "--steps", "120", "--abstraction", str(paper_abstraction_path), "--foxglove", "0",
         "--foxglove-bag", str(bag), "--rate", "4", "--wait-client", "120", "--linger", "2"],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        url = None
        end = time.monotonic() + 240
        while url is None and time.monotonic() < end:
            line = proc.stdout.readline()
            if not line:
                break
            if line.startswith("foxglove: ws://"):
                url = line.split()[1]
        assert url, proc.stderr.read() if proc.poll() is not None else "no URL announced"
        got: dict[str, list] = {}
        with connect(url, subprotocols=["foxglove.sdk.v1"], open_timeout=30) as ws:
            channels: dict[int, dict] = {}
            subs: dict[int, dict] = {}
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and not ("/ncs/scene" in got and "/ncs/state" in got):
                try:
                    frame = ws.recv(timeout=5)
                except TimeoutError:
                    continue
                if isinstance(frame, str):
                    op = json.loads(frame)
                    if op.get("op") == "advertise":
                        new = [c for c in op["channels"] if c["id"] not in channels]
                        channels.update({c["id"]: c for c in new})
                        req = [{"id": len(subs) + i, "channelId": c["id"]} for i, c in enumerate(new)]
                        subs.update({r["id"]: channels[r["channelId"]] for r in req})
                        ws.send(json.dumps({"op": "subscribe", "subscriptions": req}))
                elif frame[0] == 0x01:  # MessageData: opcode, subscription id, log time, payload
                    ch = subs[int.from_bytes(frame[1:5], "little")]
                    got.setdefault(ch["topic"], []).append((ch, frame[13:]))
        assert "/ncs/scene" in got and "/ncs/state" in got, sorted(got)
        factory = DecoderFactory()
        for topic, want in (("/ncs/scene", "visualization_msgs/msg/MarkerArray"),
                            ("/ncs/state", "sensor_msgs/msg/JointState")):
            ch, payload = got[topic][0]
            assert ch["encoding"] == "cdr" and ch["schemaEncoding"] == "ros2msg" and ch["schemaName"] == want
            schema = Schema(id=ch["id"], name=ch["schemaName"], encoding="ros2msg", data=ch["schema"].encode())
            msg = factory.decoder_for("cdr", schema)(payload)
            if topic == "/ncs/scene":
                assert {m.ns for m in msg.markers} >= {"outer", "obstacles", "regions", "plan"}
            else:
                assert len(msg.position) == 2 and msg.header.frame_id == "map"
        out, err = proc.communicate(timeout=240)
        assert proc.returncode == 0, err
        assert "1 client(s)" in out
        assert (bag / "metadata.yaml").is_file()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_layout_is_the_generators_and_names_our_topics():
    pytest.importorskip("foxglove")
    sys.path.insert(0, str(REPO / "foxglove"))
    try:
        import make_layout
    finally:
        sys.path.pop(0)
    from ncs_ltl.ros import viz as V

    text = (REPO / "foxglove" / "ncs_ltl.json").read_text()
    assert text == make_layout.layout_json(), "foxglove/ncs_ltl.json is stale: run python foxglove/make_layout.py"
    for t in (V.TOPIC_SCENE, V.TOPIC_TRAJECTORY, V.TOPIC_TRANSMISSIONS, V.TOPIC_TUBE, V.TOPIC_PATH,
              V.TOPIC_METRICS, V.TOPIC_POSITION):
        assert f'"/{t}' in text
    assert '"/diagnostics"' in text and '"panelType": "ThreeDee"' in text and '"panelType": "Plot"' in text
    setup = (REPO / "setup.py").read_text()
    assert '("share/" + package_name + "/foxglove", ["foxglove/ncs_ltl.json"])' in setup


def test_run_events_bytes_are_the_libraries_encoding_of_the_builders(paper_scenario, paper_abstraction):
    """The CDR templates (fields written in place) give exactly mcap_ros2's bytes of the builders' messages."""
    from ncs_ltl.control import SelfTriggeredController
    from ncs_ltl.planning import plan
    from ncs_ltl.ros import viz as V
    from ncs_ltl.scene import TubeTracker
    from ncs_ltl.simulation import PAPER_FORMULAS, simulate

    pl = plan(paper_abstraction, PAPER_FORMULAS["phi1"])
    sim = simulate(paper_scenario, paper_abstraction, pl, 60, "uniform", 4)
    ctrl = SelfTriggeredController(paper_abstraction, pl.prefix, pl.cycle, sim.horizon, scenario=paper_scenario)
    period, tag, axes = 10 ** 8, "run_" + "a" * 16 + "/plant_" + "b" * 16 + "/", (0, 1)
    ev = V.RunEvents(axes, period, TubeTracker(ctrl, axes), tag=tag)
    comm = set(sim.comm_steps.tolist())
    seen: dict[str, int] = {}
    n_tx, pending, drawn = 0, [], []

    def check(out, k, x):
        for topic, type_name, raw in out:
            seen[topic] = seen.get(topic, 0) + 1
            t = k * period
            p = np.asarray(x)[list(axes)]
            if topic == V.TOPIC_POSITION:
                want = V.position_msg(p, t)
            elif topic == V.TOPIC_TRANSMISSIONS:  # the markers of the messages sent since the last array
                want = {"markers": [V.transmission_marker(i, kk, pp, kk * period, tag=tag) for i, kk, pp in pending]}
                drawn.extend(kk for _, kk, _ in pending)
                pending.clear()
            elif topic == V.TOPIC_TRAJECTORY:
                first = (k - 1) // V.TRAJECTORY_CHUNK * V.TRAJECTORY_CHUNK
                want = V.trajectory_marker(first // V.TRAJECTORY_CHUNK, sim.states[first:k + 1][:, list(axes)], t,
                                           tag=tag)
            elif topic == V.TOPIC_TUBE:
                slot = ev.tracker.at(k, x)[0]
                want = V.tube_marker(ev.tracker.shape(slot), t, tag=tag)
            elif topic == V.TOPIC_METRICS:
                want = V.metrics_msg(t, {"l_star": 3.0, "transmissions": float(n_tx - 1), "resends": 0.0,
                                         "margin": ev.margin})
            elif topic == V.TOPIC_PATH:
                want = V.path_msg(sim.states[:, list(axes)], period, t)
            else:
                raise AssertionError(topic)
            assert raw == V.encode(type_name, want), (topic, k)

    for k, x in enumerate(sim.states):
        check(ev.step(k, x, last=k == len(sim.states) - 1), k, x)
        if k in comm:
            pending.append((n_tx, k, np.asarray(x)[list(axes)]))
            n_tx += 1
            check(ev.transmission(k, x), k, x)
            check(ev.packet(k, {"l_star": 3.0, "transmissions": float(n_tx - 1), "resends": 0.0,
                                "margin": ev.margin}), k, x)
    check(ev.finish(60), 60, sim.states[-1])
    assert drawn == sorted(comm) and not pending                 # every marker once, in order, none left over
    assert seen[V.TOPIC_TRANSMISSIONS] <= 7                      # one array per chunk (and the end), not per message
    assert seen[V.TOPIC_POSITION] == len(sim.states)
    assert seen[V.TOPIC_PATH] == 1 and seen[V.TOPIC_TUBE] >= 1 and seen[V.TOPIC_TRAJECTORY] == 6
    assert ev.finish(60) == []                                  # the last step gave its chunk and path already


def test_run_events_without_a_tracker_draw_no_stale_tube(paper_scenario, paper_abstraction):
    """A plan the plant cannot follow (tracker dropped mid-run): no current tube, never the last one's."""
    from ncs_ltl.control import SelfTriggeredController
    from ncs_ltl.planning import plan
    from ncs_ltl.ros import viz as V
    from ncs_ltl.scene import TubeTracker
    from ncs_ltl.simulation import simulate

    pl = plan(paper_abstraction, "G(F p2 & F p3)")
    sim = simulate(paper_scenario, paper_abstraction, pl, 30, "uniform", 0)
    ctrl = SelfTriggeredController(paper_abstraction, pl.prefix, pl.cycle, sim.horizon, scenario=paper_scenario)
    ev = V.RunEvents((0, 1), 10 ** 8, TubeTracker(ctrl, (0, 1)))
    topics = [t for k in range(14) for t, _, _ in ev.step(k, sim.states[k])]
    assert topics.count(V.TOPIC_TUBE) == 2                      # k = 0 and k = 10
    ev.tracker = None                                           # e.g. a switched plan it cannot draw
    later = [t for k in range(14, 31) for t, _, _ in ev.step(k, sim.states[k], last=k == 30)]
    assert V.TOPIC_TUBE not in later and np.isnan(ev.margin)
    assert later.count(V.TOPIC_TRAJECTORY) == 2 and later.count(V.TOPIC_PATH) == 1
