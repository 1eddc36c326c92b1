# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The traffic log: ROS 2 bags in the rosbag2 layout, written and read without rclpy.

A bag is a folder with ``metadata.yaml`` (rosbag2's ``rosbag2_bagfile_information``,
version 9, storage ``mcap``) and one MCAP file, ``<folder name>_0.mcap``, with the
``ros2`` profile: each topic is a channel with CDR-encoded messages and a
``ros2msg`` schema (the complete message definition: the type's ``.msg`` text,
then each nested type after a line of 80 ``=`` and ``MSG: pkg/msg/Type``).
Written with :mod:`mcap` and read with :mod:`mcap` and :mod:`mcap_ros2`, so
``ros2 bag``, Foxglove and any MCAP reader open it.

Crash safety: the MCAP file is a valid MCAP file after every system call the
writer makes (:class:`_CrashSafeFile`): records become visible to readers only
through a 9-byte commit within one page, and the file always ends with a footer.
:meth:`BagWriter.flush` (the recorder calls it every ``flush_period``, 0.1 s by
default) commits everything written so far. A writer killed with -9 therefore
leaves a file that a plain MCAP reader (``mcap.reader.make_reader(f).iter_messages()``,
``ros2 bag``, Foxglove) reads up to its last commit, with no repair step;
:func:`read_bag` reads it too (``Bag.truncated`` is then True), and also a file
cut short anywhere (up to its last complete chunk). ``metadata.yaml`` is written
when the bag is opened, rewritten with the counts at most once a second while
recording, and at the end.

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
from mcap.records import Attachment, Channel, DataEnd, Header, Message, Metadata, Schema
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
#: Opcode of the private records the crash-safe file uses as gates and padding (0x80-0xFF: skipped by readers).
PAD_OPCODE = 0x80
_PAGE = 4096
_GATE = 9  # opcode (1) + length (8)


def _pad_record(length: int) -> bytes:
    """A private record of ``length`` payload bytes (its payload is never read: zeros, or a hole)."""
    return struct.pack("<BQ", PAD_OPCODE, length)


def _empty_footer() -> bytes:
    """A Footer that says "no summary" followed by the magic: readers then scan the data section."""
    from mcap.data_stream import RecordBuilder
    from mcap.records import Footer

    rb = RecordBuilder()
    Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(rb)
    return rb.end() + b"\x89MCAP0\r\n"


class _CrashSafeFile:
    """The stream under the MCAP writer: a file that is a valid MCAP file after every system call.

    A kill -9 leaves a file that any MCAP reader reads up to the last commit,
    including ``mcap.reader.make_reader(f).iter_messages()``, which reads the
    footer at the end of the file first (and fails on a file merely cut short).
    Layout while recording::

        magic header [committed records] GATE [payload ...] FOOTER(no summary) magic

    ``GATE`` is a private record (:data:`PAD_OPCODE`, skipped by every reader)
    whose payload reaches the footer; the file's size is a multiple of 4096 and
    the footer sits in its last page. A commit (:meth:`commit`) writes the new
    records and a new gate *inside* the old gate's payload, where no reader
    looks, and then rewrites the old gate's 9 bytes to an empty private record:
    from that write on, readers see the new records. Only small writes that do
    not cross a page (the gate, the footer when the file grows) change what a
    reader sees; a file that must grow gets its new footer first, at the new end
    (a single 37-byte write, leaving a hole before it), and then the gate that
    reaches it. :meth:`finish` turns the file into a plain finished MCAP file (its
    summary and footer at the end) the same way, and truncates it.
    """

    GROW = 1 << 20

    def __init__(self, path: Path):
        self.path = path
        self._fd = -1
        self._buf = bytearray()
        self._gate = 0  # offset of the gate, = end of the committed records
        self._size = 0
        self._footer = _empty_footer()

    def open(self) -> None:
        """Create the file with what has been written so far (magic, header) as its first commit."""
        tmp = self.path.with_name(self.path.name + ".tmp")
        head = bytes(self._buf)
        self._buf.clear()
        self._gate = len(head)
        self._size = _round_up(self._gate + _GATE + len(self._footer) + self.GROW)
        fd = os.open(tmp, os.O_RDWR | os.O_CREAT | os.O_TRUNC, 0o644)
        self._pwrite(fd, head + _pad_record(self._size - len(self._footer) - self._gate - _GATE), 0)
        self._pwrite(fd, self._footer, self._size - len(self._footer))
        os.replace(tmp, self.path)  # the file appears complete, or not at all
        self._fd = fd

    # the stream interface of mcap.writer.Writer
    def write(self, data: bytes) -> int:
        self._buf += data
        return len(data)

    def tell(self) -> int:
        return (self._gate + _GATE if self._fd >= 0 else 0) + len(self._buf)

    def flush(self) -> None:
        pass

    @staticmethod
    def _pwrite(fd: int, data: bytes, offset: int) -> None:
        view = memoryview(data)
        while view:
            n = os.pwrite(fd, view, offset)
            view, offset = view[n:], offset + n

    def _ensure(self, end: int) -> None:
        """Grow the file so that its footer starts at or after ``end`` (readers always see a valid file)."""
        if end <= self._size - len(self._footer):
            return
        size = _round_up(max(2 * self._size, end + len(self._footer) + self.GROW))
        self._pwrite(self._fd, self._footer, size - len(self._footer))  # new footer at the new end (in a hole)
        self._pwrite(self._fd, _pad_record(size - len(self._footer) - self._gate - _GATE), self._gate)
        self._size = size

    @property
    def pending(self) -> int:
        return len(self._buf)

    def commit(self) -> None:
        """Make everything written so far visible to readers (see the class docstring)."""
        if self._fd < 0 or not self._buf:
            return
        data = bytes(self._buf)
        new_gate = self._gate + _GATE + len(data)
        if new_gate % _PAGE > _PAGE - _GATE:  # the next gate must not cross a page: 9 bytes of padding first
            data += _pad_record(0)
            new_gate += _GATE
        self._ensure(new_gate + _GATE)
        self._pwrite(self._fd, data + _pad_record(self._size - len(self._footer) - new_gate - _GATE),
                     self._gate + _GATE)
        self._pwrite(self._fd, _pad_record(0), self._gate)  # the commit: one write within one page
        self._gate = new_gate
        self._buf.clear()

    def finish(self) -> None:
        """Commit the writer's final records (summary, footer, magic) and cut the file after them."""
        data = bytes(self._buf)
        self._ensure(self._gate + _GATE + len(data))
        self._pwrite(self._fd, data, self._gate + _GATE)
        self._pwrite(self._fd, _pad_record(0), self._gate)
        end = self._gate + _GATE + len(data)
        os.ftruncate(self._fd, end)
        self._buf.clear()
        self._gate, self._size = end, end

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


def _round_up(n: int) -> int:
    return -(-n // _PAGE) * _PAGE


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
    """Write a rosbag2-layout bag (folder + ``metadata.yaml`` + one MCAP file), crash-safe.

    The MCAP file is valid after every system call (:class:`_CrashSafeFile`):
    :meth:`flush` commits what was written, so that a writer killed with -9
    leaves a bag that any MCAP reader reads up to its last commit;
    ``metadata.yaml`` is rewritten with the counts at most once a second on
    commits, and at :meth:`close`.

    Parameters
    ----------
    path : str or Path
        The bag folder; it must not exist unless ``overwrite``.
    overwrite : bool
        Replace an existing bag folder (only one that holds a ``metadata.yaml``).
    chunk_size : int
        Bytes per MCAP chunk before it is closed (every commit also closes one).
    compression : str
        ``"zstd"`` or ``"none"``.
    """

    def __init__(self, path: str | Path, *, overwrite: bool = False, chunk_size: int = 256 * 1024,
                 compression: str = "zstd") -> None:
        self.path = Path(path)
        if self.path.exists() or self.path.is_symlink():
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
        self._file = _CrashSafeFile(self.path / self.file_name)
        self._writer = McapWriter(
            self._file, chunk_size=chunk_size,
            compression=CompressionType.ZSTD if compression == "zstd" else CompressionType.NONE,
        )
        self._writer.start(profile="ros2", library=f"ncs_ltl, mcap-ros2-support/{_MCAP_ROS2_VERSION}")
        try:
            self._file.open()
        except OSError as exc:
            raise BagError(f"{self.path / self.file_name}: cannot create it ({exc.strerror})") from None
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, Schema] = {}
        self._first_ns: int | None = None
        self._last_ns: int | None = None
        self._closed = False
        self._meta_written = 0.0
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
              publish_time_ns: int | None = None, sequence: int | None = None) -> None:
        """Write one message: CDR bytes as received, or an object/dict encoded with its schema.

        ``log_time_ns`` is the reception time on the recorder's clock (ROS time),
        ``publish_time_ns`` the publisher's (DDS source timestamp), ``sequence``
        the publisher's sequence number; each defaults as rosbag2 does.
        """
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
                                 sequence=(t.count if sequence is None else int(sequence)) & 0xFFFFFFFF, data=data)
        t.count += 1
        self._first_ns = now if self._first_ns is None else min(self._first_ns, now)
        self._last_ns = now if self._last_ns is None else max(self._last_ns, now)

    def attach(self, name: str, data: bytes, media_type: str = "application/octet-stream") -> None:
        """Store a file in the bag (an MCAP attachment, committed at once)."""
        now = time.time_ns()
        self._writer.add_attachment(create_time=now, log_time=now, name=name, media_type=media_type, data=data)
        self._file.commit()

    def add_metadata(self, name: str, values: dict[str, str]) -> None:
        """Store string key/values in the bag (an MCAP metadata record, committed at once)."""
        self._writer.add_metadata(name, {str(k): str(v) for k, v in values.items()})
        self._file.commit()

    def flush(self) -> None:
        """Close the chunk in progress and commit: everything written so far survives a crash."""
        if self._closed:
            return
        self._writer.flush()
        self._file.commit()
        if time.monotonic() - self._meta_written > 1.0:
            self._write_metadata_yaml()

    def close(self) -> None:
        """Finish the MCAP file (summary, indexes, footer) and write ``metadata.yaml``."""
        if self._closed:
            return
        self._writer.finish()
        self._file.finish()
        self._file.close()
        self._closed = True
        self._write_metadata_yaml()

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # ------------------------------------------------------------ rosbag2 metadata
    def _write_metadata_yaml(self) -> None:
        self._meta_written = time.monotonic()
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
        True when the writer did not finish the file: it was killed while
        recording (the file then holds everything up to its last commit) or the
        file was cut short (the messages are those of the complete chunks).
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

    def decoded(self, topic: str, skip_bad: bool = False) -> list[Any]:
        """The messages of a topic decoded with their ``ros2msg`` schema (attribute access like rclpy's).

        ``skip_bad``: an undecodable message is None in the list (else a :class:`BagError`).
        """
        msgs = self.on(topic)
        if not msgs:
            return []
        schema = self._schemas.get(topic)
        if schema is None:
            raise BagError(f"{self.path}: {topic} has messages but no schema")
        try:
            decoder = DecoderFactory().decoder_for(MessageEncoding.CDR, schema)
            if skip_bad:
                return [_decode_or_none(decoder, m.data) for m in msgs]
            return [decoder(m.data) for m in msgs]
        except Exception as exc:  # the CDR decoder raises plain errors on corrupt data
            raise BagError(f"{self.path}: cannot decode a {schema.name} message on {topic} ({exc})") from None


def _decode_or_none(decoder: Any, data: bytes) -> Any:
    try:
        return decoder(data)
    except Exception:  # noqa: BLE001 - the CDR decoder raises plain errors on corrupt data
        return None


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
    data_end = False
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
            elif isinstance(rec, DataEnd):
                data_end = True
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
    truncated = truncated or not data_end  # cut short, or a writer that never finished (killed while recording)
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
#: Most foreign packets a :class:`RecordedRun` keeps decoded (to name what was applied instead of the run's own).
MAX_FOREIGN_KEPT = 10000


@dataclass(frozen=True, eq=False)
class RecordedRun:
    """A networked run decoded from its bag, its own messages apart from foreign ones.

    The run is the one the recorder was bound to (its ``ncs_ltl.binding``
    record), else the plant run with the most ground truth. Its own messages
    are those bound to that run (see :mod:`ncs_ltl.ros.messages`): states and
    ground truth of a plant instance that announced itself for the run, packets
    of a controller instance the plant paired with (``start``/``paired``), and,
    when a key is given, only those with a valid tag. Everything else is
    foreign and counted per source.

    Attributes
    ----------
    bag : Bag
    period_ns : int
        The stamp grid of the run (from the plant's announcement).
    run_id : str
    plant_instances, controller_instances : tuple of str
        The plant processes of the run (more than one after a resume) and the
        controllers the plant paired with, in order.
    states : tuple of StateMsg
        The run's ``ncs/state`` messages in bag order: every transmission, resends included.
    packets : tuple of PacketMsg
        The run's ``ncs/packet`` messages in bag order.
    ground_truth : tuple of StateMsg
        The run's ``ncs/ground_truth`` messages in bag order.
    infos : tuple of (node, event, values)
        The run's announcements (``run_id`` of the run), in bag order.
    foreign : dict
        source -> {topic: count} of every message that is not the run's own.
    foreign_packets : tuple of PacketMsg
        Foreign packets that decode (at most :data:`MAX_FOREIGN_KEPT`), with their binding.
    abstraction_json : dict or None
        The abstraction stored in the bag.
    topics : dict
        ``ncs/state`` etc. -> the topic name in the bag (``/robot1/ncs/state`` under a namespace).
    verified : bool or None
        True when a key was given and the tags were checked; False when the run
        is authenticated but no key was given (tags unchecked); None when the run
        is not authenticated.
    """

    bag: Bag
    period_ns: int
    run_id: str
    plant_instances: tuple[str, ...]
    controller_instances: tuple[str, ...]
    states: tuple
    packets: tuple
    ground_truth: tuple
    infos: tuple
    foreign: dict[str, dict[str, int]]
    foreign_packets: tuple
    abstraction_json: dict | None
    topics: dict[str, str] = field(default_factory=dict)
    verified: bool | None = None

    @property
    def undecodable(self) -> dict[str, int]:
        """Foreign messages per topic (kept under this name for the report's older readers)."""
        out: dict[str, int] = {}
        for per_topic in self.foreign.values():
            for topic, n in per_topic.items():
                out[topic] = out.get(topic, 0) + n
        return out

    def info(self, node: str, event: str | None = None) -> dict[str, Any] | None:
        """The last announcement of the run by a node (of one event, if given)."""
        found = None
        for n, e, v in self.infos:
            if n == node and (event is None or e == event):
                found = v
        return found

    def announcements(self, node: str, event: str | None = None) -> list[dict[str, Any]]:
        return [v for n, e, v in self.infos if n == node and (event is None or e == event)]

    def controller_info(self) -> dict[str, Any] | None:
        """The last announcement of the run's own (paired) controller, preferring its ``done``."""
        own = set(self.controller_instances)
        best = None
        for n, e, v in self.infos:
            if n == "controller" and v.get("instance") in own and (best is None or e == "done" or best[0] != "done"):
                best = (e, v)
        return best[1] if best else None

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
        """The first packet of the run recorded for each transmission step (what the plant applied)."""
        steps = set(self.comm_steps.tolist())
        out: dict[int, Any] = {}
        for p in self.packets:
            if p.k in steps and p.k not in out:
                out[p.k] = p
        return out

    def trajectory(self) -> tuple["np.ndarray", "np.ndarray"]:
        """States ``x_0 .. x_N`` and inputs ``u_0 .. u_{N-1}`` from the run's ground truth.

        A step recorded twice (a plant resumed from the bag repeats nothing, but
        a recorder may hear both) must hold the same state and input both times.

        Raises
        ------
        BagError
            When the ground truth does not cover ``0 .. N`` (a bag cut short keeps its prefix),
            or holds two different records of one step.
        """
        by_k: dict[int, Any] = {}
        for g in self.ground_truth:
            seen = by_k.get(g.k)
            if seen is not None:
                if not (np.array_equal(seen.x, g.x) and (seen.u.size == 0 or g.u.size == 0
                                                         or np.array_equal(seen.u, g.u))):
                    raise BagError(f"{self.bag.path}: ground truth has two different records of step {g.k}")
                if seen.u.size == 0 and g.u.size:
                    by_k[g.k] = g
                continue
            by_k[g.k] = g
        if not by_k:
            raise BagError(f"{self.bag.path}: no ground truth of run {self.run_id or '?'} recorded")
        N = max(by_k)
        missing = [k for k in range(N + 1) if k not in by_k]
        if missing:
            raise BagError(f"{self.bag.path}: ground truth misses step {missing[0]} (of 0..{N})")
        if N > 0 and any(by_k[k].u.size == 0 for k in range(N)):
            k = next(k for k in range(N) if by_k[k].u.size == 0)
            raise BagError(f"{self.bag.path}: ground truth of step {k} has no input")
        try:
            X = np.vstack([by_k[k].x for k in range(N + 1)])
            U = np.vstack([by_k[k].u for k in range(N)]) if N > 0 else np.zeros((0, 0))
        except ValueError:
            raise BagError(f"{self.bag.path}: ground truth states or inputs of different sizes") from None
        return X, U


def _decoder_for(bag: Bag, topic: str) -> Any:
    schema = bag._schemas.get(topic)
    if schema is None:
        return None
    try:
        return DecoderFactory().decoder_for(MessageEncoding.CDR, schema)
    except Exception:  # noqa: BLE001 - a schema the ROS 2 decoder cannot build
        return None


def load_run(path: str | Path, key: bytes | None = None) -> RecordedRun:
    """Read a bag and decode the run in it, its own messages apart from foreign ones (see :class:`RecordedRun`)."""
    from . import messages as M

    bag = read_bag(path)
    topics: dict[str, str] = {}
    for topic in bag.topics:
        role = M.role_of(topic)
        if role is not None and role not in topics:
            topics[role] = topic
    recorded_roles = bag.metadata.get("ncs_ltl.topics", {})
    for role, topic in recorded_roles.items():
        if role in M.TOPICS and topic in bag.topics:
            topics[role] = topic
    by_role: dict[str, list[BagMessage]] = {role: [] for role in M.TOPICS}
    role_of_topic = {t: r for r, t in topics.items()}
    for m in bag.messages:
        role = role_of_topic.get(m.topic)
        if role is not None:
            by_role[role].append(m)
    foreign: dict[str, dict[str, int]] = {}

    def count(source: str, role: str) -> None:
        per = foreign.setdefault(source, {})
        per[role] = per.get(role, 0) + 1

    def decode_all(role: str) -> list[tuple[BagMessage, Any]]:
        topic = topics.get(role)
        dec = _decoder_for(bag, topic) if topic else None
        out = []
        for m in by_role[role]:
            try:
                if dec is None:
                    raise ValueError("no decoder")
                out.append((m, dec(m.data)))
            except Exception:  # noqa: BLE001 - the CDR decoder raises plain errors on corrupt data
                count(f"{M.UNBOUND}: undecodable", role)
        return out

    # announcements: the run and who belongs to it
    raw_infos = []
    for m, msg in decode_all(M.TOPIC_RUN_INFO):
        try:
            raw_infos.append((M.info_from_msg(msg), msg))
        except M.MessageError:
            count(M.UNBOUND, M.TOPIC_RUN_INFO)
    run_id = ""
    for name in ("ncs_ltl.recording", "ncs_ltl.binding"):
        run_id = run_id or str(bag.metadata.get(name, {}).get("run_id", ""))
    if not run_id:
        starts = [M.info_run(v) for (n, e, v), _ in raw_infos if n == "plant" and e in ("start", "waiting")]
        if starts:
            run_id = max(dict.fromkeys(starts), key=lambda r: sum(
                1 for bm in by_role[M.TOPIC_GROUND_TRUTH] if f"run_{r}/".encode() in bm.data))
    infos = []
    authenticated = False
    plant_set: set[str] = set()
    for (node, event, values), msg in raw_infos:
        if M.info_run(values) != run_id or not run_id:
            count(f"{node} {values.get('instance', '?')} (run {M.info_run(values) or 'none'})", M.TOPIC_RUN_INFO)
            continue
        if key is not None and not M.info_authentic(msg, key):
            count(f"{node} {values.get('instance', '?')} (bad or missing tag)", M.TOPIC_RUN_INFO)
            continue
        inst = str(values.get("instance", ""))
        if node == "plant" and event in ("waiting", "resumed"):
            plant_set.add(inst)
        elif node == "plant" and inst not in plant_set:  # a plant's word counts only from a plant of the run
            count(f"plant {inst} (not a plant instance of run {run_id})", M.TOPIC_RUN_INFO)
            continue
        if node == "plant" and values.get("authenticated"):
            authenticated = True
        infos.append((node, event, values))
    plants = tuple(dict.fromkeys(str(v.get("instance", "")) for n, e, v in infos
                                 if n == "plant" and e in ("waiting", "resumed")))
    controllers = tuple(dict.fromkeys(str(v.get("controller", "")) for n, e, v in infos
                                      if n == "plant" and e in ("start", "paired") and v.get("controller")))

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
    if period_ns is None and isinstance(abstraction_json, dict) and "scenario" in abstraction_json:
        from ..config import scenario_from_dict
        from ..errors import ScenarioError

        try:
            period_ns = M.step_period_ns(scenario_from_dict(abstraction_json["scenario"]).model.period)
        except (KeyError, TypeError, ScenarioError, M.MessageError) as exc:
            raise BagError(f"{bag.path}: the stored abstraction has no valid scenario ({exc})") from None
    if period_ns is None:
        raise BagError(f"{bag.path}: no plant or controller announcement and no abstraction: not a run of ncs_ltl")

    counts_seen: dict[tuple[str, str], set[int]] = {}

    def classify(role: str, fn: Any, kind: str) -> tuple:
        own = []
        kept_foreign: list = []
        for m, msg in decode_all(role):
            binding = M.binding_of(msg)
            if binding is None:
                count(M.UNBOUND, role)
                continue
            mine = binding.controller in controllers if role == M.TOPIC_PACKET else binding.plant in plants
            if binding.run != run_id or not mine:
                who = ("" if binding.run != run_id else " (controller it never paired with)"
                       if role == M.TOPIC_PACKET else " (plant instance it does not know)")
                count(binding.source + who, role)
                if role == M.TOPIC_PACKET and len(kept_foreign) < MAX_FOREIGN_KEPT:
                    try:  # kept to name what was applied instead of the run's own packets
                        kept_foreign.append(fn(msg, period_ns))
                    except M.MessageError:
                        pass
                continue
            try:
                dec = fn(msg, period_ns)
            except M.MessageError as exc:
                count(f"{binding.source} ({exc.reason})", role)
                continue
            if (key is not None and not M.tag_ok(key, kind, msg)) or (authenticated and not binding.tag):
                count(M.source_of(binding, bad_tag=True), role)  # the run's own always carry a valid tag
                continue
            if binding.tag:  # a tagged run: the second message with one sender's count is a replay
                seen = counts_seen.setdefault((role, binding.sender), set())
                if binding.count in seen:
                    count(binding.source + " (replayed)", role)
                    continue
                seen.add(binding.count)
            own.append(type(dec)(**{**dec.__dict__, "seq": m.sequence}))
        return tuple(own), tuple(kept_foreign)

    states, _ = classify(M.TOPIC_STATE, M.state_from_msg, "state")
    packets, foreign_packets = classify(M.TOPIC_PACKET, M.packet_from_msg, "packet")
    truth, _ = classify(M.TOPIC_GROUND_TRUTH, M.state_from_msg, "ground_truth")
    verified = (key is not None) if authenticated else None
    return RecordedRun(
        bag=bag, period_ns=period_ns, run_id=run_id, plant_instances=plants, controller_instances=controllers,
        states=states, packets=packets, ground_truth=truth, infos=tuple(infos), foreign=foreign,
        foreign_packets=foreign_packets, abstraction_json=abstraction_json, topics=topics, verified=verified,
    )
