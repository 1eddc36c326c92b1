"""The traffic log: rosbag2 layout, round trips, other readers, a writer killed mid-run.

Nothing here imports rclpy: messages are written as plain mappings in the
layout of the ROS types (an encoding independent of the nodes' rclpy
messages) and decoded through the package's duck-typed decoders.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml

from ncs_ltl.ros import messages as M
from ncs_ltl.ros.bag import BagError, BagWriter, load_run, message_definition, read_bag

ROOT = Path(__file__).resolve().parents[1]
PERIOD_NS = 50_000_000  # h = 0.05 s


def _header(k: int, seq: int) -> dict:
    t = k * PERIOD_NS
    return {"stamp": {"sec": t // 10**9, "nanosec": t % 10**9}, "frame_id": f"seq={seq}"}


def state_dict(k: int, seq: int, x, u=()) -> dict:
    return {"header": _header(k, seq), "name": [f"x{i + 1}" for i in range(len(x))], "position": list(x),
            "velocity": [], "effort": list(u)}


def packet_dict(k: int, seq: int, inputs) -> dict:
    pts = []
    for l, u in enumerate(inputs):
        t = l * PERIOD_NS
        pts.append({"positions": [], "velocities": [], "accelerations": [], "effort": list(u),
                    "time_from_start": {"sec": t // 10**9, "nanosec": t % 10**9}})
    return {"header": _header(k, seq), "joint_names": ["u1", "u2"], "points": pts}


def info_dict(node: str, event: str, seq: int, values: dict) -> dict:
    import json

    return {"header": _header(0, seq), "status": [{
        "level": 0, "name": f"ncs_ltl/{node}", "message": event, "hardware_id": "",
        "values": [{"key": k, "value": v if isinstance(v, str) else json.dumps(v)} for k, v in values.items()]}]}


def _writer(path: Path, **kw) -> BagWriter:
    w = BagWriter(path, **kw)
    for topic, spec in M.TOPICS.items():
        w.add_topic(topic, spec.type_name, [M.qos_dict(topic)])
    return w


@pytest.fixture()
def small_run(tmp_path):
    """A synthetic 12-step run: transmissions at 0, 4, 8 (8 sent twice), packets of 4 inputs."""
    rng = np.random.default_rng(3)
    X = rng.normal(size=(13, 2))
    U = rng.uniform(-6, 6, size=(12, 2))
    path = tmp_path / "run"
    with _writer(path, chunk_size=512) as w:  # several chunks, so that a cut can fall between them
        w.write(M.TOPIC_RUN_INFO, info_dict("plant", "start", 0, {"period_ns": PERIOD_NS, "steps": 12}), 1)
        seq = 0
        t = 10
        for k in range(13):
            if k in (0, 4, 8):
                for _ in range(2 if k == 8 else 1):
                    w.write(M.TOPIC_STATE, state_dict(k, seq, X[k]), t)
                    seq += 1
                    t += 1
                w.write(M.TOPIC_PACKET, packet_dict(k, k // 4, U[k:k + 4]), t)
                t += 1
            w.write(M.TOPIC_GROUND_TRUTH, state_dict(k, k, X[k], U[k] if k < 12 else ()), t)
            t += 1
        w.write(M.TOPIC_RUN_INFO, info_dict("plant", "done", 1, {"counters": {"states_sent": 4}}), t)
    return path, X, U


def test_round_trip_is_exact(small_run):
    path, X, U = small_run
    run = load_run(path)
    assert not run.bag.truncated
    assert run.period_ns == PERIOD_NS
    assert run.comm_steps.tolist() == [0, 4, 8]
    assert run.transmissions == 3 and run.resends == 1 and len(run.states) == 4
    Xr, Ur = run.trajectory()
    np.testing.assert_array_equal(Xr, X)  # float64 through CDR is exact
    np.testing.assert_array_equal(Ur, U)
    pk = run.packets_by_step()
    assert sorted(pk) == [0, 4, 8]
    np.testing.assert_array_equal(pk[4].inputs, U[4:8])
    assert pk[4].next_comm_step == 8
    assert run.info("plant", "done")["counters"]["states_sent"] == 4
    assert all(v == 0 for v in run.undecodable.values())


def test_rosbag2_layout_and_metadata(small_run):
    path, _, _ = small_run
    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap" and meta["version"] == 9
    assert meta["relative_file_paths"] == ["run_0.mcap"] and (path / "run_0.mcap").is_file()
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    assert counts == {M.TOPIC_STATE: 4, M.TOPIC_PACKET: 3, M.TOPIC_GROUND_TRUTH: 13, M.TOPIC_RUN_INFO: 2}
    assert meta["message_count"] == 22
    for t in meta["topics_with_message_count"]:
        tm = t["topic_metadata"]
        assert tm["serialization_format"] == "cdr"
        assert tm["type"] == M.TOPICS[tm["name"]].type_name
        assert tm["offered_qos_profiles"][0]["reliability"] == "reliable"
        assert tm["offered_qos_profiles"][0]["depth"] == M.TOPICS[tm["name"]].depth
        assert tm["type_description_hash"].startswith("RIHS01_")


def test_other_mcap_readers_open_it(small_run):
    """The plain mcap reader (seeking, with the summary) and mcap_ros2's decoder read the same bag."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    path, X, _ = small_run
    with open(path / "run_0.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary.statistics.message_count == 22
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        gt = [m for _, c, _, m in reader.iter_decoded_messages(topics=[M.TOPIC_GROUND_TRUTH])]
    np.testing.assert_array_equal(np.array([m.position for m in gt]), X)


def test_schema_is_the_complete_ros2msg_definition():
    text = message_definition("trajectory_msgs/msg/JointTrajectory")
    blocks = text.split("=" * 80 + "\n")
    names = [b.splitlines()[0] for b in blocks[1:]]
    assert set(names) == {"MSG: std_msgs/msg/Header", "MSG: builtin_interfaces/msg/Time",
                          "MSG: trajectory_msgs/msg/JointTrajectoryPoint", "MSG: builtin_interfaces/msg/Duration"}
    assert "JointTrajectoryPoint[] points" in blocks[0]


_KILLED_WRITER = textwrap.dedent("""
    import sys, time
    sys.path.insert(0, {root!r})
    from ncs_ltl.ros import messages as M
    from ncs_ltl.ros.bag import BagWriter
    w = BagWriter({path!r}, chunk_size=1 << 30)
    w.add_topic(M.TOPIC_GROUND_TRUTH, M.TYPE_STATE)
    k = 0
    while True:
        t = k * 50_000_000
        w.write(M.TOPIC_GROUND_TRUTH, {{"header": {{"stamp": {{"sec": t // 10**9, "nanosec": t % 10**9}},
                                                 "frame_id": f"seq={{k}}"}}, "position": [float(k), -float(k)]}},
                1000 + k)
        k += 1
        if k % 50 == 0 and k <= 300:
            w.flush()
            print("flushed", k, flush=True)
        if k == 300:
            print("written", k, flush=True)
        if k > 330:
            time.sleep(60)  # unflushed messages sit in the open chunk when the kill comes
""")


def test_bag_of_a_killed_writer_reads_up_to_its_last_complete_chunk(tmp_path):
    path = tmp_path / "crash"
    code = _KILLED_WRITER.format(root=str(ROOT), path=str(path))
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        flushed = 0
        for line in proc.stdout:
            word, n = line.split()
            if word == "flushed":
                flushed = int(n)
            if word == "written":
                break
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL and flushed == 300
    assert (path / "metadata.yaml").is_file()  # the layout exists from the start
    bag = read_bag(path)
    assert bag.truncated
    gt = [M.state_from_msg(m, PERIOD_NS) for m in bag.decoded(M.TOPIC_GROUND_TRUTH)]
    assert [g.k for g in gt] == list(range(300))  # every flushed chunk, nothing of the open one
    assert all(g.x.tolist() == [float(g.k), -float(g.k)] for g in gt)


def test_a_bag_cut_anywhere_reads_a_prefix(small_run, tmp_path):
    path, _, _ = small_run
    data = (path / "run_0.mcap").read_bytes()
    full = [m.data for m in read_bag(path).messages]
    seen = set()
    for cut in range(200, len(data), max(1, len(data) // 60)):
        cut_file = tmp_path / "cut.mcap"
        cut_file.write_bytes(data[:cut])
        bag = read_bag(cut_file)
        assert bag.truncated
        assert [m.data for m in bag.messages] == full[:len(bag.messages)]
        seen.add(len(bag.messages))
    assert len(seen - {0, len(full)}) >= 3  # cuts between chunks kept partial runs


def test_chunked_writer_keeps_every_message(tmp_path):
    path = tmp_path / "many"
    with _writer(path, chunk_size=2048) as w:
        for k in range(500):
            w.write(M.TOPIC_GROUND_TRUTH, state_dict(k, k, [k * 0.5, 1.0]), 10 + k)
    bag = read_bag(path)
    ks = [M.state_from_msg(m, PERIOD_NS).k for m in bag.decoded(M.TOPIC_GROUND_TRUTH)]
    assert ks == list(range(500)) and not bag.truncated


def test_errors_are_one_line_bag_errors(tmp_path):
    with pytest.raises(BagError, match="no such bag"):
        read_bag(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagError, match="no .mcap file"):
        read_bag(tmp_path / "empty")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    with pytest.raises(BagError, match="not a readable MCAP file"):
        read_bag(junk)
    w = _writer(tmp_path / "b")
    w.close()
    with pytest.raises(BagError, match="already exists"):
        BagWriter(tmp_path / "b")
    BagWriter(tmp_path / "b", overwrite=True).close()
    with pytest.raises(BagError, match="not a bag folder"):
        BagWriter(tmp_path / "empty", overwrite=True)
    with pytest.raises(BagError, match="not a run of ncs_ltl"):
        load_run(tmp_path / "b")


def test_bag_reader_needs_no_ros():
    code = ("import sys, ncs_ltl.ros.bag, ncs_ltl.ros.messages, ncs_ltl.commands.report\n"
            "print(','.join(m for m in sys.modules if m.startswith('rclpy') or m.endswith('_msgs')))\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
