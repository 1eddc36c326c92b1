"""The traffic log: ROS 2 bags in the rosbag2 layout, written and read without rclpy.

A bag is a folder with ``metadata.yaml`` (rosbag2's ``rosbag2_bagfile_information``,
version 9, storage ``mcap``) and one MCAP file, ``<folder name>_0.mcap``, with the
``ros2`` profile: each topic is a channel with CDR-encoded messages and a
``ros2msg`` schema (the complete message definition: the type's ``.msg`` text,
then each nested type after a line of 80 ``=`` and ``MSG: pkg/msg/Type``).
Written with :mod:`mcap` and read with :mod:`mcap` and :mod:`mcap_ros2`, so
``ros2 bag``, Foxglove and any MCAP reader open it.

Crash safety: the MCAP writer builds each chunk in memory and emits it whole;
every record it emits goes straight to the operating system (no Python
buffer), and :meth:`BagWriter.flush` closes the chunk in progress. A writer
killed mid-run therefore leaves a file that :func:`read_bag` reads up to its
last complete chunk (``Bag.truncated`` is then True); ``metadata.yaml`` is
written when the bag is opened and rewritten with the counts when it is closed.

This module imports neither rclpy nor any ``*_msgs`` package: the report reads
bags where ROS is not installed. Writing needs the ``.msg`` files of the types
(from a ROS 2 install or the ROS 2 wheels), found under ``share/`` of
``AMENT_PREFIX_PATH`` and of this Python environment.
"""

from __future__ import annotations

import json
import os
import re
import struct
import sys
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence

import numpy as np
import yaml
from mcap.exceptions import McapError
from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import CompressionType, Writer as McapWriter
from mcap_ros2 import __version__ as _MCAP_ROS2_VERSION
from mcap_ros2._dynamic import serialize_dynamic
from mcap_ros2.decoder import DecoderFactory

from .. import safeio
from ..errors import NcsLtlError

try:  # the MCAP writer's zstd support; its error type is caught when reading a damaged chunk
    from zstandard import ZstdError as _ZstdError
except ImportError:  # pragma: no cover - zstandard comes with mcap's zstd extra
    class _ZstdError(Exception):  # type: ignore[no-redef]
        pass

_READ_ERRORS = (McapError, EOFError, struct.error, zlib.error, ValueError, _ZstdError)

METADATA_FILE = "metadata.yaml"
ROSBAG2_VERSION = 9
_DELIM = "=" * 80
_PRIMITIVES = {
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
    "int64", "uint64", "string", "wstring",
}


class BagError(NcsLtlError, ValueError):
    """A bag that cannot be written or read (the message names the file and the problem)."""


# ---------------------------------------------------------------- message definitions
def _share_dirs() -> list[Path]:
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    return [Path(p) / "share" for p in prefixes]


def _msg_file(type_name: str) -> Path:
    pkg, kind, name = _split_type(type_name)
    for share in _share_dirs():
        path = share / pkg / kind / f"{name}.msg"
        if path.is_file():
            return path
    raise BagError(f"message definition of {type_name} not found (is ROS 2 installed or sourced?)")


def _split_type(type_name: str) -> tuple[str, str, str]:
    parts = type_name.split("/")
    if len(parts) == 2:
        return parts[0], "msg", parts[1]
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    raise BagError(f"{type_name!r} is not a ROS type name (pkg/msg/Type)")


def _nested_types(text: str, pkg: str) -> list[str]:
    """Complex field types of a .msg text, as ``pkg/msg/Type``, in order of appearance."""
    found: list[str] = []
    for line in text.splitlines():
        words = line.split("#", 1)[0].split()
        if not words:
            continue
        base = re.sub(r"\[.*\]$", "", words[0]).split("<=")[0]  # drop array and string bounds
        if base in _PRIMITIVES:
            continue
        if base == "Header":  # the one bare name the .msg format resolves to another package
            full = "std_msgs/msg/Header"
        elif "/" in base:
            full = f"{base.split('/')[0]}/msg/{base.split('/')[-1]}"
        else:
            full = f"{pkg}/msg/{base}"
        if full not in found:
            found.append(full)
    return found


def message_definition(type_name: str) -> str:
    """The complete ``ros2msg`` definition of a type, laid out as rosbag2 stores it.

    rosbag2 (which builds this text in C++) is not available from PyPI, hence
    this small resolver over the installed ``.msg`` files.
    """
    pkg, _, _ = _split_type(type_name)
    main = _msg_file(type_name).read_text()
    parts = [main.rstrip("\n")]
    seen = {type_name}
    queue = _nested_types(main, pkg)
    while queue:
        dep = queue.pop(0)
        if dep in seen:
            continue
        seen.add(dep)
        text = _msg_file(dep).read_text()
        parts.append(f"{_DELIM}\nMSG: {dep}\n{text.rstrip(chr(10))}")
        queue.extend(d for d in _nested_types(text, dep.split("/")[0]) if d not in seen)
    return "\n".join(parts) + "\n"


def type_description_hash(type_name: str) -> str:
    """The ``RIHS01_...`` type hash from the type's ``.json`` description, or ``""`` if absent."""
    try:
        path = _msg_file(type_name).with_suffix(".json")
        data = json.loads(path.read_text())
        for h in data.get("type_hashes", []):
            if h.get("type_name") == type_name:
                return str(h.get("hash_string", ""))
    except (BagError, OSError, ValueError, AttributeError):
        pass
    return ""


# ---------------------------------------------------------------- writing
class _DirectFile:
    """A binary file whose every write goes to the OS at once (see the module docstring)."""

    def __init__(self, path: Path):
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._pos = 0

    def write(self, data: bytes) -> int:
        view = memoryview(data)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]
        self._pos += len(data)
        return len(data)

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        pass

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


@dataclass
class _Topic:
    name: str
    type_name: str
    channel_id: int
    schema: Schema
    qos: list[dict[str, Any]]
    type_hash: str
    count: int = 0
    encoder: Any = None


class BagWriter:
    """Write a rosbag2-layout bag (folder + ``metadata.yaml`` + one MCAP file).

    Parameters
    ----------
    path : str or Path
        The bag folder; it must not exist unless ``overwrite``.
    overwrite : bool
        Replace an existing bag folder (only one that holds a ``metadata.yaml``).
    chunk_size : int
        Bytes per MCAP chunk before it is closed and written.
    compression : str
        ``"zstd"`` or ``"none"``.
    """

    def __init__(self, path: str | Path, *, overwrite: bool = False, chunk_size: int = 256 * 1024,
                 compression: str = "zstd") -> None:
        self.path = Path(path)
        if self.path.exists():
            if not overwrite:
                raise BagError(f"{self.path}: already exists (choose another bag path or allow overwrite)")
            if not self.path.is_dir() or not (self.path / METADATA_FILE).is_file():
                raise BagError(f"{self.path}: exists and is not a bag folder; refusing to overwrite it")
            for child in self.path.iterdir():
                if child.is_file() and (child.suffix == ".mcap" or child.name == METADATA_FILE):
                    child.unlink()
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BagError(f"{self.path}: cannot create the bag folder ({exc.strerror})") from None
        if compression not in ("zstd", "none"):
            raise BagError(f"compression: expected 'zstd' or 'none', got {compression!r}")
        self.file_name = f"{self.path.name}_0.mcap"
        self._file = _DirectFile(self.path / self.file_name)
        self._writer = McapWriter(
            self._file, chunk_size=chunk_size,
            compression=CompressionType.ZSTD if compression == "zstd" else CompressionType.NONE,
        )
        self._writer.start(profile="ros2", library=f"ncs_ltl, mcap-ros2-support/{_MCAP_ROS2_VERSION}")
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, Schema] = {}
        self._first_ns: int | None = None
        self._last_ns: int | None = None
        self._closed = False
        self._write_metadata_yaml()

    # ------------------------------------------------------------ topics
    def add_topic(self, topic: str, type_name: str, qos: Sequence[dict[str, Any]] = ()) -> None:
        """Register a topic (its channel and schema); a second call for the same topic is a no-op."""
        if topic in self._topics:
            if self._topics[topic].type_name != type_name:
                raise BagError(f"{topic}: already recorded as {self._topics[topic].type_name}, not {type_name}")
            return
        schema = self._schemas.get(type_name)
        if schema is None:
            data = message_definition(type_name).encode()
            sid = self._writer.register_schema(type_name, SchemaEncoding.ROS2, data)
            schema = Schema(id=sid, name=type_name, encoding=SchemaEncoding.ROS2, data=data)
            self._schemas[type_name] = schema
        type_hash = type_description_hash(type_name)
        metadata = {"offered_qos_profiles": yaml.safe_dump(list(qos), sort_keys=False)}
        if type_hash:
            metadata["topic_type_hash"] = type_hash
        cid = self._writer.register_channel(topic, MessageEncoding.CDR, schema.id, metadata)
        self._topics[topic] = _Topic(topic, type_name, cid, schema, list(qos), type_hash)

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic."""
        return {t.name: t.count for t in self._topics.values()}

    # ------------------------------------------------------------ records
    def write(self, topic: str, message: bytes | Any, log_time_ns: int | None = None,
              publish_time_ns: int | None = None) -> None:
        """Write one message: CDR bytes as received, or an object/dict encoded with its schema."""
        if self._closed:
            raise BagError(f"{self.path}: bag is closed")
        t = self._topics.get(topic)
        if t is None:
            raise BagError(f"{topic}: topic not added to the bag")
        if isinstance(message, (bytes, bytearray, memoryview)):
            data = bytes(message)
        else:
            if t.encoder is None:
                t.encoder = serialize_dynamic(t.type_name, t.schema.data.decode())[t.type_name]
            data = t.encoder(message)
        now = time.time_ns() if log_time_ns is None else int(log_time_ns)
        self._writer.add_message(channel_id=t.channel_id, log_time=now,
                                 publish_time=now if publish_time_ns is None else int(publish_time_ns),
                                 sequence=t.count, data=data)
        t.count += 1
        self._first_ns = now if self._first_ns is None else min(self._first_ns, now)
        self._last_ns = now if self._last_ns is None else max(self._last_ns, now)

    def attach(self, name: str, data: bytes, media_type: str = "application/octet-stream") -> None:
        """Store a file in the bag (an MCAP attachment, written at once)."""
        now = time.time_ns()
        self._writer.add_attachment(create_time=now, log_time=now, name=name, media_type=media_type, data=data)

    def add_metadata(self, name: str, values: dict[str, str]) -> None:
        """Store string key/values in the bag (an MCAP metadata record, written at once)."""
        self._writer.add_metadata(name, {str(k): str(v) for k, v in values.items()})

    def flush(self) -> None:
        """Close the chunk in progress so that everything written so far survives a crash."""
        if not self._closed:
            self._writer.flush()

    def close(self) -> None:
        """Finish the MCAP file (summary, indexes, footer) and write ``metadata.yaml``."""
        if self._closed:
            return
        self._writer.finish()
        self._file.close()
        self._closed = True
        self._write_metadata_yaml()

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # ------------------------------------------------------------ rosbag2 metadata
    def _write_metadata_yaml(self) -> None:
        first = self._first_ns or 0
        duration = (self._last_ns - first) if self._last_ns is not None else 0
        total = sum(t.count for t in self._topics.values())
        info = {
            "version": ROSBAG2_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": first},
            "message_count": total,
            "topics_with_message_count": [
                {"topic_metadata": {"name": t.name, "type": t.type_name, "serialization_format": "cdr",
                                    "offered_qos_profiles": t.qos, "type_description_hash": t.type_hash},
                 "message_count": t.count}
                for t in self._topics.values()
            ],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [self.file_name],
            "files": [{"path": self.file_name, "starting_time": {"nanoseconds_since_epoch": first},
                       "duration": {"nanoseconds": duration}, "message_count": total}],
            "custom_data": {},
            "ros_distro": os.environ.get("ROS_DISTRO", "jazzy"),
        }
        tmp = self.path / (METADATA_FILE + ".tmp")
        tmp.write_text(yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False))
        tmp.replace(self.path / METADATA_FILE)


# ---------------------------------------------------------------- reading
@dataclass(frozen=True, eq=False)
class BagMessage:
    """One recorded message: raw CDR bytes with its topic, type and times (ns since the epoch)."""

    topic: str
    type_name: str
    log_time: int
    publish_time: int
    sequence: int
    data: bytes


@dataclass(frozen=True, eq=False)
class Bag:
    """Everything in a bag, in the order it was written.

    Attributes
    ----------
    path : Path
        The MCAP file read.
    messages : tuple of BagMessage
    topics : dict
        topic -> type name.
    qos : dict
        topic -> offered QoS profiles (list of dicts) as recorded.
    attachments : dict
        name -> bytes.
    metadata : dict
        name -> dict of strings.
    truncated : bool
        True when the file ends before its footer (a crashed writer); the
        messages are those of the complete chunks.
    """

    path: Path
    messages: tuple[BagMessage, ...]
    topics: dict[str, str]
    qos: dict[str, list]
    attachments: dict[str, bytes]
    metadata: dict[str, dict[str, str]]
    truncated: bool
    _schemas: dict[str, Schema] = field(default_factory=dict, repr=False)

    def count(self, topic: str) -> int:
        return sum(1 for m in self.messages if m.topic == topic)

    def on(self, topic: str) -> list[BagMessage]:
        return [m for m in self.messages if m.topic == topic]

    def decoded(self, topic: str) -> list[Any]:
        """The messages of a topic decoded with their ``ros2msg`` schema (attribute access like rclpy's)."""
        msgs = self.on(topic)
        if not msgs:
            return []
        schema = self._schemas.get(topic)
        if schema is None:
            raise BagError(f"{self.path}: {topic} has messages but no schema")
        try:
            decoder = DecoderFactory().decoder_for(MessageEncoding.CDR, schema)
            return [decoder(m.data) for m in msgs]
        except Exception as exc:  # the CDR decoder raises plain errors on corrupt data
            raise BagError(f"{self.path}: cannot decode a {schema.name} message on {topic} ({exc})") from None


def bag_file(path: str | Path) -> Path:
    """The MCAP file of a bag folder (from its ``metadata.yaml``), or ``path`` itself if it is a file.

    A damaged ``metadata.yaml`` is passed over (the MCAP file holds the data);
    only regular files inside the folder are taken, so a directory named like
    the ``.mcap`` or a path out of the folder is never opened.
    """
    p = Path(path)
    if p.is_file():
        return p
    if not p.is_dir():
        raise BagError(f"{p}: no such bag" if not p.exists() else f"{p}: neither a bag folder nor a file")
    if (p / METADATA_FILE).is_file():
        try:
            info = read_metadata_yaml(p)
            names = info.get("relative_file_paths", [])
            files = [p / f for f in (names if isinstance(names, list) else []) if isinstance(f, str)]
            files = [f for f in files if f.is_file() and f.resolve().parent == p.resolve()]
            if files:
                return files[0]
        except BagError:
            pass
    found = [f for f in sorted(p.glob("*.mcap")) if f.is_file()]
    if not found:
        raise BagError(f"{p}: no .mcap file in the bag folder")
    return found[0]


def read_bag(path: str | Path) -> Bag:
    """Read a bag folder (or an .mcap file), tolerating a file cut short by a crash."""
    f = bag_file(path)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[BagMessage] = []
    attachments: dict[str, bytes] = {}
    metadata: dict[str, dict[str, str]] = {}
    truncated = False
    header_seen = False
    try:
        fh = open(f, "rb")
    except OSError as exc:
        raise BagError(f"{f}: cannot open the MCAP file ({exc.strerror})") from None
    with fh:
        reader = StreamReader(fh, validate_crcs=True)
        records: Iterator[Any] = iter(reader.records)
        while True:
            try:
                rec = next(records)
            except StopIteration:
                break
            except _READ_ERRORS as exc:
                if not header_seen:
                    raise BagError(f"{f}: not a readable MCAP file ({type(exc).__name__})") from None
                truncated = True  # cut short (a crashed writer): keep what the complete chunks hold
                break
            if isinstance(rec, Header):
                header_seen = True
            elif isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                channels[rec.id] = rec
            elif isinstance(rec, Message):
                ch = channels.get(rec.channel_id)
                if ch is None:
                    raise BagError(f"{f}: message on unknown channel {rec.channel_id}")
                sc = schemas.get(ch.schema_id)
                messages.append(BagMessage(ch.topic, sc.name if sc else "", rec.log_time, rec.publish_time,
                                           rec.sequence, bytes(rec.data)))
            elif isinstance(rec, Attachment):
                attachments[rec.name] = bytes(rec.data)
            elif isinstance(rec, Metadata):
                metadata[rec.name] = dict(rec.metadata)
    topics = {c.topic: (schemas[c.schema_id].name if c.schema_id in schemas else "") for c in channels.values()}
    qos = {}
    for c in channels.values():
        try:
            qos[c.topic] = safeio.parse_yaml(c.metadata.get("offered_qos_profiles", ""), where=c.topic,
                                             error=BagError) or []
        except BagError:
            qos[c.topic] = []
    by_topic = {c.topic: schemas[c.schema_id] for c in channels.values() if c.schema_id in schemas}
    return Bag(f, tuple(messages), topics, qos, attachments, metadata, truncated, by_topic)


def read_metadata_yaml(path: str | Path) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping of a bag folder (read bounded and strict: :mod:`ncs_ltl.safeio`)."""
    meta = Path(path) / METADATA_FILE
    doc = safeio.load_yaml(meta, limit=safeio.MAX_SMALL_FILE_BYTES, error=BagError, what="rosbag2 metadata file")
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise BagError(f"{meta}: not a rosbag2 metadata file (no rosbag2_bagfile_information mapping)")
    return info


def iter_topics(bag: Bag, topics: Iterable[str]) -> Iterator[BagMessage]:
    wanted = set(topics)
    return (m for m in bag.messages if m.topic in wanted)


# ---------------------------------------------------------------- a recorded run
@dataclass(frozen=True, eq=False)
class RecordedRun:
    """A networked run decoded from its bag (the input of the report and of the tests).

    Attributes
    ----------
    bag : Bag
    period_ns : int
        The stamp grid of the run (from the plant's announcement).
    states : tuple of StateMsg
        ``/ncs/state`` in bag order: every transmission, resends included.
    packets : tuple of PacketMsg
        ``/ncs/packet`` in bag order.
    ground_truth : tuple of StateMsg
        ``/ncs/ground_truth`` in bag order.
    infos : tuple of (node, event, values)
        The announcements on ``/ncs/run_info``.
    undecodable : dict
        topic -> number of messages that do not decode (malformed ones, e.g. injected faults).
    abstraction_json : dict or None
        The abstraction stored in the bag.
    """

    bag: Bag
    period_ns: int
    states: tuple
    packets: tuple
    ground_truth: tuple
    infos: tuple
    undecodable: dict[str, int]
    abstraction_json: dict | None

    def info(self, node: str, event: str | None = None) -> dict[str, Any] | None:
        """The last announcement of a node (of one event, if given)."""
        found = None
        for n, e, v in self.infos:
            if n == node and (event is None or e == event):
                found = v
        return found

    @property
    def comm_steps(self) -> "np.ndarray":
        """The distinct steps at which the plant sent its state (resends counted once), sorted."""
        return np.array(sorted({s.k for s in self.states}), dtype=int)

    @property
    def transmissions(self) -> int:
        return int(self.comm_steps.shape[0])

    @property
    def resends(self) -> int:
        return len(self.states) - self.transmissions

    def packets_by_step(self) -> dict[int, Any]:
        """The first packet recorded for each transmission step (what the plant applied)."""
        steps = set(self.comm_steps.tolist())
        out: dict[int, Any] = {}
        for p in self.packets:
            if p.k in steps and p.k not in out:
                out[p.k] = p
        return out

    def trajectory(self) -> tuple["np.ndarray", "np.ndarray"]:
        """States ``x_0 .. x_N`` and inputs ``u_0 .. u_{N-1}`` from the ground truth.

        Raises
        ------
        BagError
            When the ground truth does not cover ``0 .. N`` once each (a bag cut short keeps its prefix).
        """
        by_k: dict[int, Any] = {}
        for g in self.ground_truth:
            if g.k in by_k:
                raise BagError(f"{self.bag.path}: ground truth has step {g.k} twice")
            by_k[g.k] = g
        if not by_k:
            raise BagError(f"{self.bag.path}: no ground truth recorded")
        N = max(by_k)
        missing = [k for k in range(N + 1) if k not in by_k]
        if missing:
            raise BagError(f"{self.bag.path}: ground truth misses step {missing[0]} (of 0..{N})")
        try:
            X = np.vstack([by_k[k].x for k in range(N + 1)])
            U = np.vstack([by_k[k].u for k in range(N)]) if N > 0 else np.zeros((0, 0))
        except ValueError:
            raise BagError(f"{self.bag.path}: ground truth states or inputs of different sizes") from None
        return X, U


def load_run(path: str | Path) -> RecordedRun:
    """Read a bag and decode the run in it (see :class:`RecordedRun`)."""
    from . import messages as M

    bag = read_bag(path)
    infos = []
    for msg in bag.decoded(M.TOPIC_RUN_INFO):
        try:
            infos.append(M.info_from_msg(msg))
        except M.MessageError:
            continue
    period_ns = None
    for node, _, values in infos:
        v = values.get("period_ns")
        if node in ("plant", "controller") and isinstance(v, int) and not isinstance(v, bool):
            if v <= 0:
                raise BagError(f"{bag.path}: the {node} announced a period of {v} ns")
            period_ns = int(v)
    abstraction_json = None
    if "abstraction.json" in bag.attachments:
        where = f"{bag.path}: the stored abstraction"
        data = bag.attachments["abstraction.json"]
        if len(data) > safeio.MAX_ABSTRACTION_BYTES:
            raise BagError(f"{where} is larger than {safeio.MAX_ABSTRACTION_BYTES} bytes")
        abstraction_json = safeio.parse_json(safeio.decode_text(data, where=where, error=BagError), where=where,
                                             error=BagError)
    if period_ns is None and abstraction_json is not None:
        from ..config import scenario_from_dict
        from ..errors import ScenarioError

        try:
            period_ns = M.step_period_ns(scenario_from_dict(abstraction_json["scenario"]).model.period)
        except (KeyError, TypeError, ScenarioError, M.MessageError) as exc:
            raise BagError(f"{bag.path}: the stored abstraction has no valid scenario ({exc})") from None
    if period_ns is None:
        raise BagError(f"{bag.path}: no plant or controller announcement and no abstraction: not a run of ncs_ltl")
    undecodable = {M.TOPIC_STATE: 0, M.TOPIC_PACKET: 0, M.TOPIC_GROUND_TRUTH: 0}

    def decode(topic: str, fn: Any) -> tuple:
        out = []
        for msg in bag.decoded(topic):
            try:
                out.append(fn(msg, period_ns))
            except M.MessageError:
                undecodable[topic] += 1
        return tuple(out)

    return RecordedRun(
        bag=bag, period_ns=period_ns, states=decode(M.TOPIC_STATE, M.state_from_msg),
        packets=decode(M.TOPIC_PACKET, M.packet_from_msg),
        ground_truth=decode(M.TOPIC_GROUND_TRUTH, M.state_from_msg), infos=tuple(infos),
        undecodable=undecodable, abstraction_json=abstraction_json,
    )
