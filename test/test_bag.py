# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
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
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from ncs_ltl.ros import messages as M
from ncs_ltl.ros.bag import BagError, BagWriter, load_run, message_definition, read_bag

ROOT = Path(__file__).resolve().parents[1]
PERIOD_NS = 50_000_000  # h = 0.05 s
RUN, PLANT, CTL = "0123456789abcdef", "fedcba9876543210", "00112233aabbccdd"
BAG_TOPIC = {t: "/" + t for t in M.TOPICS}  # what the recorder writes in the root namespace


def _header(k: int) -> dict:
    t = k * PERIOD_NS
    return {"stamp": {"sec": t // 10**9, "nanosec": t % 10**9}, "frame_id": M.FRAME_ID}


def state_dict(k: int, x, u=(), run: str = RUN, plant: str = PLANT) -> dict:
    return {"header": _header(k), "name": [f"run_{run}/plant_{plant}/x{i + 1}" for i in range(len(x))],
            "position": list(x), "velocity": [], "effort": list(u)}


def packet_dict(k: int, inputs, run: str = RUN, ctl: str = CTL) -> dict:
    pts = []
    for l, u in enumerate(inputs):
        t = l * PERIOD_NS
        pts.append({"positions": [], "velocities": [], "accelerations": [], "effort": list(u),
                    "time_from_start": {"sec": t // 10**9, "nanosec": t % 10**9}})
    return {"header": _header(k), "joint_names": [f"run_{run}/ctl_{ctl}/u{i + 1}" for i in range(len(inputs[0]))],
            "points": pts}


def info_dict(node: str, event: str, values: dict, instance: str = "") -> dict:
    import json

    return {"header": _header(0), "status": [{
        "level": 0, "name": f"ncs_ltl/{node}", "message": event, "hardware_id": instance,
        "values": [{"key": k, "value": json.dumps(v)} for k, v in values.items()]}]}


def _writer(path: Path, **kw) -> BagWriter:
    w = BagWriter(path, **kw)
    for topic, spec in M.TOPICS.items():
        w.add_topic(BAG_TOPIC[topic], spec.type_name, [M.qos_dict(topic)])
    return w


@pytest.fixture()
def small_run(tmp_path):
    """A synthetic 12-step run: transmissions at 0, 4, 8 (8 sent twice), packets of 4 inputs; foreign traffic."""
    rng = np.random.default_rng(3)
    X = rng.normal(size=(13, 2))
    U = rng.uniform(-6, 6, size=(12, 2))
    path = tmp_path / "run"
    info = BAG_TOPIC[M.TOPIC_RUN_INFO]
    with _writer(path, chunk_size=512) as w:  # several chunks, so that a cut can fall between them
        w.write(info, info_dict("plant", "waiting", {"run_id": RUN, "period_ns": PERIOD_NS, "steps": 12}, PLANT), 1)
        w.write(info, info_dict("plant", "start", {"run_id": RUN, "period_ns": PERIOD_NS, "steps": 12,
                                                   "controller": CTL}, PLANT), 2)
        t = 10
        for k in range(13):
            if k in (0, 4, 8):
                for _ in range(2 if k == 8 else 1):
                    w.write(BAG_TOPIC[M.TOPIC_STATE], state_dict(k, X[k]), t)
                    t += 1
                w.write(BAG_TOPIC[M.TOPIC_PACKET], packet_dict(k, U[k:k + 4]), t)
                t += 1
                # foreign: another run's state, an impostor controller answering this run, an unbound packet
                w.write(BAG_TOPIC[M.TOPIC_STATE], state_dict(k, X[k] + 1, run="aaaaaaaaaaaaaaaa"), t)
                w.write(BAG_TOPIC[M.TOPIC_PACKET], packet_dict(k, U[k:k + 4] * 0.5, ctl="bbbbbbbbbbbbbbbb"), t)
                w.write(BAG_TOPIC[M.TOPIC_PACKET], {**packet_dict(k, U[k:k + 4]), "joint_names": ["u1", "u2"]}, t)
                t += 1
            w.write(BAG_TOPIC[M.TOPIC_GROUND_TRUTH], state_dict(k, X[k], U[k] if k < 12 else ()), t)
            t += 1
        w.write(info, info_dict("plant", "done", {"run_id": RUN, "counters": {"states_sent": 4}}, PLANT), t)
        w.write(info, info_dict("plant", "done", {"run_id": "aaaaaaaaaaaaaaaa"}, "cccccccccccccccc"), t)
    return path, X, U


def test_round_trip_is_exact(small_run):
    path, X, U = small_run
    run = load_run(path)
    assert not run.bag.truncated
    assert run.period_ns == PERIOD_NS and run.run_id == RUN
    assert run.plant_instances == (PLANT,) and run.controller_instances == (CTL,)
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
    # the foreign messages are set apart, per source, and never taken for the run's
    assert run.foreign == {
        "run aaaaaaaaaaaaaaaa plant fedcba9876543210": {M.TOPIC_STATE: 3},
        f"run {RUN} controller bbbbbbbbbbbbbbbb (controller it never paired with)": {M.TOPIC_PACKET: 3},
        M.UNBOUND: {M.TOPIC_PACKET: 3},
        "plant cccccccccccccccc (run aaaaaaaaaaaaaaaa)": {M.TOPIC_RUN_INFO: 1},
    }
    assert len(run.foreign_packets) == 3
    assert all(p.binding.controller == "bbbbbbbbbbbbbbbb" for p in run.foreign_packets)


def test_rosbag2_layout_and_metadata(small_run):
    path, _, _ = small_run
    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap" and meta["version"] == 9
    assert meta["relative_file_paths"] == ["run_0.mcap"] and (path / "run_0.mcap").is_file()
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    assert counts == {"/ncs/state": 7, "/ncs/packet": 9, "/ncs/ground_truth": 13, "/ncs/run_info": 4}
    assert meta["message_count"] == 33
    for t in meta["topics_with_message_count"]:
        tm = t["topic_metadata"]
        assert tm["serialization_format"] == "cdr"
        assert tm["type"] == M.TOPICS[M.role_of(tm["name"])].type_name
        assert tm["offered_qos_profiles"][0]["reliability"] == "reliable"
        assert tm["offered_qos_profiles"][0]["depth"] == M.TOPICS[M.role_of(tm["name"])].depth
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
        assert summary.statistics.message_count == 33
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        gt = [m for _, c, _, m in reader.iter_decoded_messages(topics=["/ncs/ground_truth"])]
    np.testing.assert_array_equal(np.array([m.position for m in gt]), X)


def test_schema_is_the_complete_ros2msg_definition():
    text = message_definition("trajectory_msgs/msg/JointTrajectory")
    blocks = text.split("=" * 80 + "\n")
    names = [b.splitlines()[0] for b in blocks[1:]]
    assert set(names) == {"MSG: std_msgs/msg/Header", "MSG: builtin_interfaces/msg/Time",
                          "MSG: trajectory_msgs/msg/JointTrajectoryPoint", "MSG: builtin_interfaces/msg/Duration"}
    assert "JointTrajectoryPoint[] points" in blocks[0]


def _writer_until_killed(path: Path, report_fd: int, seed: int) -> None:
    """In a forked child: write ground truth for ever, committing at random points and saying so on a pipe."""
    rng = np.random.default_rng(seed)
    w = BagWriter(path, chunk_size=int(rng.integers(600, 20000)))
    w.add_topic("/ncs/ground_truth", M.TYPE_STATE)
    k = 0
    while True:
        w.write("/ncs/ground_truth", state_dict(k, [float(k), -float(k)], [0.5, 0.5]), 1000 + k)
        k += 1
        if rng.random() < 0.05:
            w.flush()
            os.write(report_fd, f"{k}\n".encode())


def test_a_writer_killed_at_10_random_moments_leaves_a_bag_a_plain_mcap_reader_reads(tmp_path):
    """Kill -9 at random moments: ``mcap.reader.make_reader(f).iter_messages()`` reads every committed message."""
    from mcap.reader import make_reader

    rng = np.random.default_rng(11)
    for trial in range(10):
        path = tmp_path / f"crash{trial}"
        r, w = os.pipe()
        pid = os.fork()
        if pid == 0:  # the writer: pure Python and mcap, no ROS
            try:
                os.close(r)
                _writer_until_killed(path, w, trial)
            finally:
                os._exit(1)
        os.close(w)
        time.sleep(float(rng.uniform(0.05, 0.6)))
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        reports = b""
        while True:
            chunk = os.read(r, 65536)
            if not chunk:
                break
            reports += chunk
        os.close(r)
        committed = int(reports.split()[-1]) if reports.split() else 0
        with open(path / f"crash{trial}_0.mcap", "rb") as f:
            msgs = list(make_reader(f).iter_messages())
        got = [m.log_time - 1000 for _, _, m in msgs]
        assert got == list(range(len(got))), trial                # a prefix, in order, nothing garbled
        assert len(got) >= committed, (trial, len(got), committed)  # every commit before the kill is there
        bag = read_bag(path)
        assert bag.truncated and len(bag.messages) == len(got)     # the package's own reader agrees
        assert (path / "metadata.yaml").is_file()                 # the layout exists from the start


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
            w.write("/ncs/ground_truth", state_dict(k, [k * 0.5, 1.0]), 10 + k)
    bag = read_bag(path)
    ks = [M.state_from_msg(m, PERIOD_NS).k for m in bag.decoded("/ncs/ground_truth")]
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
