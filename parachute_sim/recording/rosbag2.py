"""MCAP recorder that writes files the way rosbag2's MCAP storage plugin does.

The simulator serializes every ROS 2 message once (``rclpy.serialization``)
and hands the same CDR bytes to the publisher and to :class:`McapRecorder`.
The resulting ``.mcap`` file matches what ``ros2 bag record -s mcap`` (Jazzy)
produces:

* header profile ``ros2``;
* one schema per message type, name ``pkg/msg/Type``, encoding ``ros2msg``,
  data = the full ``.msg`` text with all dependencies, concatenated exactly
  like rosbag2's ``MessageDefinitionCache::get_full_text`` (IDL fallback with
  encoding ``ros2idl`` if no ``.msg`` file exists);
* one channel per topic, message encoding ``cdr``, metadata
  ``offered_qos_profiles`` (rosbag2 v9 QoS YAML) and ``topic_type_hash``
  (``RIHS01_...`` from the installed type description ``.json``);
* a ``rosbag2`` metadata record with key ``serialized_metadata`` (the
  BagMetadata YAML, version 9) written at close, like
  ``MCAPStorage::update_metadata``;
* chunked, uncompressed by default, chunk size 768 KiB (mcap-cpp default used
  by rosbag2), with message indexes, chunk indexes, statistics, repeated
  schemas/channels and summary offsets.

Deliberate difference: chunk CRCs are written (rosbag2 sets ``noChunkCRC``);
every reader accepts both, and the CRC lets :func:`read_messages` reject a
torn chunk in a truncated file.

The records are written by :class:`_McapWriter`, a small chunk writer whose
output is byte-for-byte that of ``mcap.writer.Writer`` (mcap-python 1.6.0)
for the same calls (``test_file_is_byte_identical_to_mcap_writer``), at a
fraction of its cost per message (``bench/bench_recorder.py``).
:meth:`McapRecorder.write_many` takes one simulation tick's messages in one
call.

The module needs only the standard library and ``mcap`` (reading; ``zstandard``
or ``lz4`` for compressed chunks) (``ament_index_python`` is used when
available to locate message definitions, otherwise ``AMENT_PREFIX_PATH`` is
scanned).
"""

from __future__ import annotations

import io
import json
import os
import re
import struct
import threading
import time
import warnings
import zlib
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from functools import cache
from typing import NamedTuple

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import breakup_chunk
from mcap.writer import LIBRARY_IDENTIFIER

from parachute_sim.physics.errors import ParachuteSimError

__all__ = [
    "DEFAULT_CHUNK_SIZE",
    "McapRecorder",
    "QosDescription",
    "RecordedMessage",
    "RecorderError",
    "Recording",
    "TruncatedRecording",
    "message_definition",
    "read_messages",
    "render_qos_profiles",
    "type_description_hash",
]

#: mcap-cpp's default chunk size, which rosbag2's MCAP plugin uses unchanged.
DEFAULT_CHUNK_SIZE = 768 * 1024

MCAP_MAGIC = b"\x89MCAP0\r\n"
_FOOTER_RECORD_LEN = 1 + 8 + 20  # opcode + length + (summary_start, offset_start, crc)
_SEPARATOR = "=" * 80 + "\n"

# RMW_DURATION_INFINITE as rosbag2 (Jazzy, Fast DDS) writes it.
INFINITE_DURATION = (9223372036, 854775807)


class RecorderError(ParachuteSimError, OSError):
    """Recording file cannot be created, written or read.

    ``path`` is the recording file; the underlying ``OSError`` (with its
    errno) is chained as ``__cause__`` when there is one.  ``errno`` and
    ``filename`` are left unset on purpose so that ``str()`` is exactly the
    message.
    """

    def __init__(self, message: str, path: str | None = None):
        super().__init__(message)
        self.path = path

    @property
    def cause_errno(self) -> int | None:
        cause = self.__cause__
        return getattr(cause, "errno", None)


class TruncatedRecording(UserWarning):
    """Emitted by :func:`read_messages` for a file without summary/index
    (writer killed or failed); its messages are read by a linear scan."""


# --------------------------------------------------------------------------
# QoS
# --------------------------------------------------------------------------

_RELIABILITY = ("reliable", "best_effort", "system_default", "best_available", "unknown")
_DURABILITY = ("volatile", "transient_local", "system_default", "best_available", "unknown")
_HISTORY = ("keep_last", "keep_all", "system_default", "unknown")
_LIVELINESS = ("automatic", "manual_by_topic", "system_default", "best_available", "unknown")


@dataclass(frozen=True)
class QosDescription:
    """Offered QoS of one publisher, as recorded in ``offered_qos_profiles``.

    Values use rmw's string names (rosbag2 metadata version 9).
    Durations are ``(sec, nsec)``; the default is RMW_DURATION_INFINITE,
    which is what Fast DDS reports for an unset deadline/lifespan/lease.
    """

    reliability: str = "reliable"
    durability: str = "volatile"
    history: str = "keep_last"
    depth: int = 10
    liveliness: str = "automatic"
    deadline: tuple[int, int] = INFINITE_DURATION
    lifespan: tuple[int, int] = INFINITE_DURATION
    liveliness_lease_duration: tuple[int, int] = INFINITE_DURATION
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self):
        for name, allowed in (("reliability", _RELIABILITY), ("durability", _DURABILITY),
                              ("history", _HISTORY), ("liveliness", _LIVELINESS)):
            value = getattr(self, name)
            if value not in allowed:
                raise ValueError(f"QoS {name} must be one of {allowed}, got {value!r}")
        if not isinstance(self.depth, int) or isinstance(self.depth, bool) or self.depth < 0:
            raise ValueError(f"QoS depth must be a non-negative int, got {self.depth!r}")
        for name in ("deadline", "lifespan", "liveliness_lease_duration"):
            sec, nsec = getattr(self, name)
            if sec < 0 or nsec < 0:
                raise ValueError(f"QoS {name} must be non-negative, got {(sec, nsec)!r}")

    def yaml_lines(self) -> list[str]:
        """The mapping in rosbag2's key order (``convert<Rosbag2QoS>::encode``)."""
        lines = [
            f"history: {self.history}",
            f"depth: {self.depth}",
            f"reliability: {self.reliability}",
            f"durability: {self.durability}",
        ]
        for name in ("deadline", "lifespan"):
            sec, nsec = getattr(self, name)
            lines += [f"{name}:", f"  sec: {int(sec)}", f"  nsec: {int(nsec)}"]
        lines.append(f"liveliness: {self.liveliness}")
        sec, nsec = self.liveliness_lease_duration
        lines += ["liveliness_lease_duration:", f"  sec: {int(sec)}", f"  nsec: {int(nsec)}"]
        lines.append("avoid_ros_namespace_conventions: "
                     + ("true" if self.avoid_ros_namespace_conventions else "false"))
        return lines


def _yaml_sequence(items: Sequence[list[str]], indent: int) -> list[str]:
    pad = " " * indent
    out = []
    for lines in items:
        for i, line in enumerate(lines):
            out.append(pad + ("- " if i == 0 else "  ") + line)
    return out


def render_qos_profiles(profiles: Sequence[QosDescription]) -> str:
    """Channel metadata ``offered_qos_profiles``: YAML list like
    ``rosbag2_storage::serialize_rclcpp_qos_vector`` (yaml-cpp Dump, no
    trailing newline)."""
    if not profiles:
        return "[]"
    return "\n".join(_yaml_sequence([p.yaml_lines() for p in profiles], 0))


# --------------------------------------------------------------------------
# Message definitions (rosbag2_storage_mcap/src/message_definition_cache.cpp)
# --------------------------------------------------------------------------

_PACKAGE_TYPENAME_RE = re.compile(
    r"^([a-zA-Z][a-zA-Z0-9_]*)/((?:msg|srv)/)?([a-zA-Z][a-zA-Z0-9_]*)$")
_MSG_FIELD_TYPE_RE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_IDL_FIELD_TYPE_RE = re.compile(r'(?:^|\n)#include\s+(?:"|<)([a-zA-Z0-9_/]+)\.idl(?:"|>)')
_PRIMITIVE_TYPES = frozenset([
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string"])


class _DefinitionNotFound(LookupError):
    pass


def _split_type(type_name: str) -> tuple[str, str, str]:
    m = _PACKAGE_TYPENAME_RE.match(type_name)
    if not m:
        raise ValueError(f"message type {type_name!r} is not of the form pkg/msg/Type")
    return m.group(1), (m.group(2) or "msg/").rstrip("/"), m.group(3)


@cache
def _share_dir(package: str) -> str | None:
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError:
        pass
    else:
        try:
            return get_package_share_directory(package, print_warning=False)
        except (PackageNotFoundError, ValueError, LookupError):
            pass
    # Fallback: scan AMENT_PREFIX_PATH for <prefix>/share/<package>.
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix and os.path.isdir(os.path.join(prefix, "share", package)):
            return os.path.join(prefix, "share", package)
    return None


def _interface_file(type_name: str, ext: str) -> str:
    package, namespace, name = _split_type(type_name)
    share = _share_dir(package)
    if share is None:
        raise _DefinitionNotFound(f"package {package!r} not found (AMENT_PREFIX_PATH?)")
    path = os.path.join(share, namespace, name + ext)
    if not os.path.isfile(path):
        raise _DefinitionNotFound(f"{path} does not exist")
    return path


@cache
def _load_spec(fmt: str, type_name: str) -> tuple[str, tuple[str, ...]]:
    """(text, sorted dependencies) of one .msg/.idl file, parsed as rosbag2 does."""
    path = _interface_file(type_name, ".msg" if fmt == "msg" else ".idl")
    with open(path, encoding="utf-8", newline="") as f:
        text = f.read()
    package = _split_type(type_name)[0]
    deps = set()
    if fmt == "msg":
        for m in _MSG_FIELD_TYPE_RE.finditer(text):
            t = m.group(1)
            if t in _PRIMITIVE_TYPES:
                continue
            deps.add(t if "/" in t else f"{package}/{t}")
    else:
        deps.update(m.group(1) for m in _IDL_FIELD_TYPE_RE.finditer(text))
    return text, tuple(sorted(deps))  # std::set<std::string> order


def _full_text(fmt: str, root: str) -> str:
    seen = set()
    label = "MSG: " if fmt == "msg" else "IDL: "

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise ValueError(f"max recursion depth reached resolving definition of {root}")
        text, deps = _load_spec(fmt, name)
        result = text
        for dep in deps:
            if dep not in seen:
                seen.add(dep)
                result += "\n" + _SEPARATOR + label + dep + "\n" + append(dep, depth - 1)
        return result

    if fmt == "msg":
        return append(root, 50)
    return _SEPARATOR + label + root + "\n" + append(root, 50)


@cache
def message_definition(msg_type: str) -> tuple[str, str]:
    """``(schema_encoding, full_text)`` for ``msg_type`` exactly as rosbag2
    stores it: ``('ros2msg', text)``, or ``('ros2idl', text)`` when only an
    ``.idl`` is installed.  Raises ``ValueError`` if nothing is found."""
    try:
        return "ros2msg", _full_text("msg", msg_type)
    except _DefinitionNotFound as msg_err:
        try:
            return "ros2idl", _full_text("idl", msg_type)
        except _DefinitionNotFound:
            raise ValueError(f"no message definition found for {msg_type!r}: {msg_err}") from None


@cache
def type_description_hash(msg_type: str) -> str:
    """``RIHS01_<sha256>`` from the installed ``<Type>.json``, or '' if absent."""
    package, namespace, name = _split_type(msg_type)
    full = f"{package}/{namespace}/{name}"
    try:
        path = _interface_file(msg_type, ".json")
        with open(path, encoding="utf-8") as f:
            desc = json.load(f)
    except (_DefinitionNotFound, OSError, ValueError):
        return ""
    for entry in desc.get("type_hashes", []):
        if entry.get("type_name") == full:
            return str(entry.get("hash_string", ""))
    return ""


# --------------------------------------------------------------------------
# Writer
# --------------------------------------------------------------------------

class _FileSink:
    """Unbuffered output that knows which bytes are on disk.

    ``pos`` is the file offset reached so far; ``committed`` the offset after
    the last :meth:`write` call that completed.  :class:`_McapWriter` only
    ever passes whole records (or the magic) to one call, so ``committed`` is
    always a record boundary.
    """

    def __init__(self, fd: int):
        self.fd = fd
        self.pos = 0
        self.committed = 0

    def write(self, *parts) -> None:
        """Write ``parts`` (bytes-like) back to back with one ``writev``."""
        total = 0
        for part in parts:
            total += len(part)
        if not total:
            return
        n = os.writev(self.fd, parts)
        self.pos += n
        if n < total:  # short write (disk nearly full, signal): finish piecewise
            view = memoryview(b"".join(parts))[n:]
            while view:
                n = os.write(self.fd, view)
                self.pos += n
                view = view[n:]
        self.committed = self.pos


# Record layouts (https://mcap.dev/spec), little endian.  Every record is
# opcode (u8) + body length (u64) + body.
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL = 0x01, 0x02, 0x03, 0x04
_OP_MESSAGE, _OP_CHUNK, _OP_MESSAGE_INDEX, _OP_CHUNK_INDEX = 0x05, 0x06, 0x07, 0x08
_OP_ATTACHMENT_INDEX, _OP_STATISTICS, _OP_METADATA = 0x0A, 0x0B, 0x0C
_OP_METADATA_INDEX, _OP_SUMMARY_OFFSET, _OP_DATA_END = 0x0D, 0x0E, 0x0F

_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_RECORD_HEAD = struct.Struct("<BQ")
#: Message: opcode, length, channel_id u16, sequence u32, log_time u64, publish_time u64
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")
_MESSAGE_HEAD_LEN = _MESSAGE_HEAD.size - 9  # 22: body bytes before the data
#: Chunk: opcode, length, message_start_time, message_end_time, uncompressed_size, crc
_CHUNK_HEAD = struct.Struct("<BQQQQI")
#: MessageIndex: opcode, length, channel_id u16, records byte length u32
_MESSAGE_INDEX_HEAD = struct.Struct("<BQHI")
#: ChunkIndex: opcode, length, start, end, chunk_start_offset, chunk_length, offsets byte length
_CHUNK_INDEX_HEAD = struct.Struct("<BQQQQQI")
_ID_U64 = struct.Struct("<HQ")  # (channel id, value) entries of ChunkIndex/Statistics maps
#: Statistics after the record head: message_count, schema_count u16, channel_count,
#: attachment_count, metadata_count, chunk_count, message_start_time, message_end_time
_STATISTICS_BODY = struct.Struct("<QHIIIIQQ")
_SUMMARY_OFFSET = struct.Struct("<BQBQQ")
_FOOTER = struct.Struct("<BQQQI")
_DATA_END = _RECORD_HEAD.pack(_OP_DATA_END, 4) + _U32.pack(0)


def _mcap_str(value: str) -> bytes:
    raw = value.encode()
    return _U32.pack(len(raw)) + raw


def _mcap_map(values: dict[str, str]) -> bytes:
    body = b"".join(_mcap_str(k) + _mcap_str(v) for k, v in values.items())
    return _U32.pack(len(body)) + body


def _mcap_record(opcode: int, body: bytes) -> bytes:
    return _RECORD_HEAD.pack(opcode, len(body)) + body


def _u64_array(values: list[int]) -> bytes:
    return struct.pack(f"<{len(values)}Q", *values)


class _McapWriter:
    """Chunked MCAP writer producing the same bytes as ``mcap.writer.Writer``
    (mcap 1.6.0, ``IndexType.ALL``, CRCs on, data-section CRC off, chunking,
    repeated schemas/channels, statistics, summary offsets), several times
    faster per message.

    Layout, as mcap's Writer does it:

    * magic, Header;
    * Schema/Channel records go into the chunk that is open when they are
      registered (a chunk is only written once it holds a message, so records
      registered after the last message appear in the summary only);
    * Chunk (uncompressed, ``zstd`` or ``lz4``; CRC of the uncompressed
      records) followed by one MessageIndex per channel, in order of the
      channel's first message in the chunk; a chunk is finished when its
      uncompressed records exceed ``chunk_size`` bytes, or by :meth:`flush`;
    * Metadata records outside chunks (:meth:`add_metadata` does not finish
      the open chunk, like mcap's);
    * DataEnd (CRC 0), summary: Schemas, Channels, Statistics, ChunkIndexes,
      (no AttachmentIndexes), MetadataIndexes, one SummaryOffset per group
      (also for empty groups), Footer with the summary CRC, magic.

    The open chunk is a ``bytearray``; each message costs one precompiled
    ``struct`` pack plus the data, and two ints appended to its channel's
    flat ``[log_time, offset, ...]`` index list.  Callers guarantee valid
    channel ids, non-negative times and u32 sequence numbers.
    """

    def __init__(self, sink: _FileSink, chunk_size: int, compression: str = ""):
        self._sink = sink
        self.chunk_size = chunk_size
        self.compression = compression
        if compression == "zstd":
            import zstandard  # the library mcap itself uses
            self._compress = zstandard.compress
        elif compression == "lz4":
            import lz4.frame
            self._compress = lz4.frame.compress
        elif compression == "":
            self._compress = None
        else:
            raise ValueError(f"unsupported compression {compression!r}")
        self._compression_str = _mcap_str(compression)
        self.chunk = bytearray()            # records of the open chunk
        self.index: dict[int, list[int]] = {}  # channel -> [log_time, offset, ...] in chunk
        self._schemas: list[bytes] = []     # encoded records, repeated in the summary
        self._channels: list[bytes] = []
        self._chunk_indexes: list[bytes] = []
        self._metadata_indexes: list[bytes] = []
        self.channel_message_counts: dict[int, int] = {}  # written chunks only
        self.chunk_count = 0
        self._metadata_count = 0
        self._message_start = 0
        self._message_end = 0

    # -- data section ---------------------------------------------------------

    def start(self, profile: str, library: str) -> None:
        self._sink.write(MCAP_MAGIC, _mcap_record(_OP_HEADER, _mcap_str(profile)
                                                  + _mcap_str(library)))

    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema_id = len(self._schemas) + 1
        record = _mcap_record(_OP_SCHEMA, _U16.pack(schema_id) + _mcap_str(name)
                              + _mcap_str(encoding) + _U32.pack(len(data)) + bytes(data))
        self._schemas.append(record)
        self._add_to_chunk(record)
        return schema_id

    def add_channel(self, topic: str, message_encoding: str, schema_id: int,
                    metadata: dict[str, str]) -> int:
        channel_id = len(self._channels) + 1
        record = _mcap_record(_OP_CHANNEL, _U16.pack(channel_id) + _U16.pack(schema_id)
                              + _mcap_str(topic) + _mcap_str(message_encoding)
                              + _mcap_map(metadata))
        self._channels.append(record)
        self._add_to_chunk(record)
        return channel_id

    def _add_to_chunk(self, record: bytes) -> None:
        self.chunk += record
        if len(self.chunk) > self.chunk_size:
            self.flush()

    def add_message(self, channel_id: int, sequence: int, log_time: int, publish_time: int,
                    data: bytes) -> None:
        """Append one Message record to the open chunk (then write the chunk
        if it is full).  Out-of-range numbers raise ``struct.error`` before
        anything changes.  McapRecorder.write_many inlines this."""
        head = _MESSAGE_HEAD.pack(_OP_MESSAGE, _MESSAGE_HEAD_LEN + len(data), channel_id,
                                  sequence, log_time, publish_time)  # may raise struct.error
        chunk = self.chunk
        entries = self.index.get(channel_id)
        if entries is None:
            entries = self.index[channel_id] = []
        entries += (log_time, len(chunk))
        chunk += head
        chunk += data
        if len(chunk) > self.chunk_size:
            self.flush()

    @property
    def buffered_messages(self) -> int:
        """Messages in the open chunk (not yet handed to the OS)."""
        return sum(len(entries) for entries in self.index.values()) // 2

    def discard(self) -> None:
        """Forget the open chunk (storage failed)."""
        self.chunk = bytearray()
        self.index = {}

    def flush(self) -> bool:
        """Write the open chunk and its message indexes; False if it holds no
        message (then it stays open, like mcap's Writer.flush)."""
        index = self.index
        if not index:
            return False
        records = self.chunk
        start = min(min(entries[0::2]) for entries in index.values())
        end = max(max(entries[0::2]) for entries in index.values())
        size = len(records)
        crc = zlib.crc32(records)
        payload = self._compress(bytes(records)) if self._compress is not None else records
        comp = self._compression_str
        sink = self._sink
        chunk_start = sink.pos
        head = (_CHUNK_HEAD.pack(_OP_CHUNK, 8 + 8 + 8 + 4 + len(comp) + 8 + len(payload),
                                 start, end, size, crc)
                + comp + _U64.pack(len(payload)))
        chunk_length = len(head) + len(payload)
        parts = []
        offsets = []
        pos = chunk_start + chunk_length
        for channel_id, entries in index.items():
            n = len(entries)
            parts.append(_MESSAGE_INDEX_HEAD.pack(_OP_MESSAGE_INDEX, 6 + 8 * n, channel_id,
                                                  8 * n))
            parts.append(_u64_array(entries))
            offsets.append(_ID_U64.pack(channel_id, pos))
            pos += 9 + 6 + 8 * n
        message_indexes = b"".join(parts)
        # Chunk and message indexes in one write: the file only ever holds
        # whole chunks with their indexes, so a failure here loses (and counts
        # as lost) exactly this chunk's messages.
        sink.write(head, payload, message_indexes)

        self.chunk = bytearray()
        self.index = {}
        self.chunk_count += 1
        if self.chunk_count == 1:
            self._message_start = start
        else:
            self._message_start = min(self._message_start, start)
        self._message_end = max(self._message_end, end)
        counts = self.channel_message_counts
        for channel_id, entries in index.items():
            counts[channel_id] = counts.get(channel_id, 0) + len(entries) // 2
        body_tail = (_U64.pack(len(message_indexes)) + comp + _U64.pack(len(payload))
                     + _U64.pack(size))
        offsets_raw = b"".join(offsets)
        self._chunk_indexes.append(
            _CHUNK_INDEX_HEAD.pack(_OP_CHUNK_INDEX, 8 * 4 + 4 + len(offsets_raw) + len(body_tail),
                                   start, end, chunk_start, chunk_length, len(offsets_raw))
            + offsets_raw + body_tail)
        return True

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        record = _mcap_record(_OP_METADATA, _mcap_str(name) + _mcap_map(data))
        offset = self._sink.pos
        self._metadata_count += 1
        self._metadata_indexes.append(_mcap_record(
            _OP_METADATA_INDEX, _U64.pack(offset) + _U64.pack(len(record)) + _mcap_str(name)))
        self._sink.write(record)

    # -- summary ----------------------------------------------------------------

    def finish(self) -> None:
        """Write the open chunk, DataEnd, summary, footer and magic."""
        self.flush()
        summary_start = self._sink.pos + len(_DATA_END)
        counts = self.channel_message_counts
        statistics = _STATISTICS_BODY.pack(
            sum(counts.values()), len(self._schemas), len(self._channels), 0,
            self._metadata_count, self.chunk_count, self._message_start, self._message_end)
        statistics += _U32.pack(10 * len(counts)) + b"".join(
            _ID_U64.pack(cid, n) for cid, n in counts.items())
        groups = [
            (_OP_SCHEMA, b"".join(self._schemas)),
            (_OP_CHANNEL, b"".join(self._channels)),
            (_OP_STATISTICS, _mcap_record(_OP_STATISTICS, statistics)),
            (_OP_CHUNK_INDEX, b"".join(self._chunk_indexes)),
            (_OP_ATTACHMENT_INDEX, b""),
            (_OP_METADATA_INDEX, b"".join(self._metadata_indexes)),
        ]
        summary = []
        offsets = []
        pos = summary_start
        for opcode, group in groups:
            summary.append(group)
            offsets.append(_SUMMARY_OFFSET.pack(_OP_SUMMARY_OFFSET, 17, opcode, pos, len(group)))
            pos += len(group)
        summary_offset_start = pos
        summary_data = b"".join(summary + offsets)
        footer_head = _FOOTER.pack(_OP_FOOTER, 20, summary_start, summary_offset_start, 0)[:-4]
        crc = zlib.crc32(footer_head, zlib.crc32(summary_data))
        self._sink.write(_DATA_END, summary_data, footer_head + _U32.pack(crc), MCAP_MAGIC)


_COMPRESSION = {None: "", "": "", "none": "", "zstd": "zstd", "lz4": "lz4"}


def _yaml_str(value: str) -> str:
    if value and re.fullmatch(r"[A-Za-z_/][A-Za-z0-9_/.\-]*", value) and value.lower() not in (
            "true", "false", "yes", "no", "on", "off", "null", "y", "n"):
        return value
    return json.dumps(value)  # a JSON string is a valid double-quoted YAML scalar


class _Topic(NamedTuple):
    name: str
    msg_type: str
    qos: tuple[QosDescription, ...]
    type_hash: str


class McapRecorder:
    """Writes ROS 2 messages to an MCAP file in rosbag2's format (profile
    'ros2', ros2msg schemas, cdr).

    Thread-safe.  ``counts`` maps topic -> messages accepted by :meth:`write`
    and :meth:`write_many`; ``dropped`` counts messages refused after a
    failure or after close;
    ``lost`` counts accepted messages that were still buffered in memory when
    storage failed.  After a storage failure the file is cut back to the last
    complete record and terminated with DataEnd + Footer (no summary) when the
    disk allows it, so it stays readable by :func:`read_messages`, mcap and
    rosbags.
    """

    def __init__(self, path: str | os.PathLike, *, flush_period: float = 1.0,
                 chunk_size: int = DEFAULT_CHUNK_SIZE, compression: str | None = None,
                 overwrite: bool = True):
        self.path = os.fspath(path)
        comp_key = compression.lower() if isinstance(compression, str) else compression
        if comp_key not in _COMPRESSION:
            raise ValueError(f"compression must be None, 'zstd' or 'lz4', got {compression!r}")
        if flush_period < 0:
            raise ValueError("flush_period must be >= 0")
        self.flush_period = float(flush_period)
        self.counts: dict[str, int] = {}
        self.dropped = 0
        self.lost = 0
        self.error: RecorderError | None = None
        self._lock = threading.RLock()
        self._closed = False
        self._topics: dict[int, _Topic] = {}
        self._channel_by_topic: dict[str, int] = {}
        self._schema_by_type: dict[str, int] = {}
        self._names: dict[int, str] = {}  # channel id -> topic (hot path)
        self._last_log_time = 0  # also the end time of the recording
        self._start_time: int | None = None
        self._finish_boundary: int | None = None

        flags = os.O_WRONLY | os.O_CREAT | getattr(os, "O_CLOEXEC", 0)
        flags |= os.O_TRUNC if overwrite else os.O_EXCL
        try:
            self._fd: int | None = os.open(self.path, flags, 0o644)
        except OSError as exc:
            raise RecorderError(
                f"cannot create recording file {self.path!r}: {exc.strerror or exc}",
                self.path) from exc
        self._sink = _FileSink(self._fd)
        try:
            self._writer = _McapWriter(self._sink, int(chunk_size), _COMPRESSION[comp_key])
            # mcap-python's identifier stays: the layout is byte-for-byte its Writer's.
            self._writer.start(profile="ros2",
                               library=f"parachute_sim.recording.rosbag2; {LIBRARY_IDENTIFIER}")
        except OSError as exc:
            os.close(self._fd)
            self._fd = None
            raise RecorderError(
                f"cannot write recording file {self.path!r}: {exc.strerror or exc}",
                self.path) from exc
        except Exception as exc:  # e.g. zstandard / lz4 not installed
            os.close(self._fd)
            self._fd = None
            raise RecorderError(f"cannot start recording {self.path!r}: {exc}", self.path) from exc
        self._last_flush = time.monotonic()

    # -- state ---------------------------------------------------------------

    @property
    def failed(self) -> bool:
        return self.error is not None

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())

    # -- topics --------------------------------------------------------------

    def add_topic(self, topic: str, msg_type: str,
                  qos: QosDescription | Sequence[QosDescription] | None = None) -> int:
        """Register ``topic`` (schema once per type, one channel per topic).

        ``qos`` is the offered QoS of the topic's publisher (a list for several
        publishers); ``None`` means :class:`QosDescription` defaults.  Adding
        the same topic again with the same type returns the existing id.
        """
        package, namespace, name = _split_type(msg_type)
        msg_type = f"{package}/{namespace}/{name}"
        if qos is None:
            profiles: tuple[QosDescription, ...] = (QosDescription(),)
        elif isinstance(qos, QosDescription):
            profiles = (qos,)
        else:
            profiles = tuple(qos)
        with self._lock:
            if topic in self._channel_by_topic:
                cid = self._channel_by_topic[topic]
                if self._topics[cid].msg_type != msg_type:
                    raise ValueError(f"topic {topic!r} already registered with type "
                                     f"{self._topics[cid].msg_type!r}, not {msg_type!r}")
                return cid
            if self._closed:
                raise RecorderError(f"recording {self.path!r} is closed", self.path)
            if self.failed:
                # Storage is gone: hand out an id whose messages are dropped.
                cid = max(self._topics, default=0) + 1
                self._topics[cid] = _Topic(topic, msg_type, profiles, "")
                self._channel_by_topic[topic] = cid
                self._names[cid] = topic
                self.counts[topic] = 0
                return cid
            encoding, text = message_definition(msg_type)
            type_hash = type_description_hash(msg_type)
            try:
                schema_id = self._schema_by_type.get(msg_type)
                if schema_id is None:
                    schema_id = self._writer.add_schema(msg_type, encoding, text.encode("utf-8"))
                    self._schema_by_type[msg_type] = schema_id
                cid = self._writer.add_channel(
                    topic, "cdr", schema_id,
                    {"offered_qos_profiles": render_qos_profiles(profiles),
                     "topic_type_hash": type_hash})
            except OSError as exc:  # a chunk may be finalized here
                raise self._fail(exc, "registering topic " + topic) from exc
            self._topics[cid] = _Topic(topic, msg_type, profiles, type_hash)
            self._channel_by_topic[topic] = cid
            self._names[cid] = topic
            self.counts[topic] = 0
            return cid

    # -- writing -------------------------------------------------------------

    def write(self, channel_id: int, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """Write one CDR-serialized message.

        Raises :class:`RecorderError` once when storage fails; afterwards (and
        after close) messages are silently dropped and counted in ``dropped``.
        Raises ``ValueError`` for an unknown channel or a log time that is
        negative or earlier than the previous one.
        """
        with self._lock:
            if self._closed or self.error is not None:
                self.dropped += 1
                return
            name = self._names.get(channel_id)
            if name is None:
                raise ValueError(f"unknown channel id {channel_id!r}")
            if type(log_time_ns) is not int:
                log_time_ns = int(log_time_ns)
            if log_time_ns < self._last_log_time:  # the last one is >= 0
                self._bad_time(name, log_time_ns)
            pub = log_time_ns if publish_time_ns is None else int(publish_time_ns)
            if type(data) is not bytes:
                data = bytes(data)
            count = self.counts[name] + 1
            try:
                # sequence: per-topic counter (newer rosbag2 stores the publisher's
                # sequence number here; older ones wrote 0).
                self._writer.add_message(channel_id, count & 0xFFFFFFFF, log_time_ns, pub, data)
            except OSError as exc:  # the message was accepted, then its chunk failed
                failure = exc
            else:
                failure = None
            self.counts[name] = count
            self._last_log_time = log_time_ns
            if self._start_time is None:
                self._start_time = log_time_ns
            if failure is not None:
                raise self._fail(failure, f"writing a message on {name}") from failure
            if time.monotonic() - self._last_flush >= self.flush_period:
                self._flush_locked()

    def write_many(self, items: Iterable[tuple[int, bytes, int]]) -> None:
        """Write several messages ``(channel_id, data, log_time_ns)`` (publish
        time = log time) under one lock acquisition and with one flush-period
        check at the end: the per-tick call of the simulation node.

        Same rules as :meth:`write` for each item, in order.  On a
        ``ValueError`` the items before the bad one are written and the rest
        are not.  When storage fails :class:`RecorderError` is raised and the
        items not yet accepted are counted in ``dropped``; after a failure or
        close all items are dropped silently.
        """
        with self._lock:
            if self._closed or self.error is not None:
                n = 0
                for _ in items:
                    n += 1
                self.dropped += n
                return
            names = self._names
            counts = self.counts
            # _McapWriter.add_message inlined (saves a call per message).
            writer = self._writer
            chunk = writer.chunk
            index = writer.index
            limit = writer.chunk_size
            pack = _MESSAGE_HEAD.pack
            last = self._last_log_time
            start = self._start_time
            it = iter(items)
            name = None
            try:
                for channel_id, data, log_time_ns in it:
                    name = names.get(channel_id)
                    if name is None:
                        raise ValueError(f"unknown channel id {channel_id!r}")
                    if type(log_time_ns) is not int:
                        log_time_ns = int(log_time_ns)
                    if log_time_ns < last:
                        self._bad_time(name, log_time_ns, last)
                    if type(data) is not bytes:
                        data = bytes(data)
                    count = counts[name] + 1
                    head = pack(_OP_MESSAGE, _MESSAGE_HEAD_LEN + len(data), channel_id,
                                count & 0xFFFFFFFF, log_time_ns, log_time_ns)
                    counts[name] = count
                    last = log_time_ns
                    if start is None:
                        start = log_time_ns
                    entries = index.get(channel_id)
                    if entries is None:
                        entries = index[channel_id] = []
                    entries += (log_time_ns, len(chunk))
                    chunk += head
                    chunk += data
                    if len(chunk) > limit:
                        writer.flush()
                        chunk = writer.chunk
                        index = writer.index
            except OSError as exc:
                self._last_log_time = last
                self._start_time = start
                error = self._fail(exc, f"writing a message on {name}")
                for _ in it:
                    self.dropped += 1
                raise error from exc
            finally:
                self._last_log_time = last
                self._start_time = start
            if time.monotonic() - self._last_flush >= self.flush_period:
                self._flush_locked()

    def _bad_time(self, topic: str, log_time_ns: int, last: int | None = None) -> None:
        if log_time_ns < 0:
            raise ValueError(f"log time must be >= 0, got {log_time_ns}")
        last = self._last_log_time if last is None else last
        raise ValueError(f"log time went backwards on {topic}: {log_time_ns} < {last}")

    def flush(self) -> None:
        """Finish the open chunk and hand everything to the OS (no fsync)."""
        with self._lock:
            if not (self._closed or self.failed):
                self._flush_locked()

    def _flush_locked(self) -> None:
        try:
            self._writer.flush()  # the open chunk and its message indexes
        except OSError as exc:
            raise self._fail(exc, "flushing") from exc
        self._last_flush = time.monotonic()
        self._check_not_deleted()

    def _check_not_deleted(self) -> None:
        try:
            nlink = os.fstat(self._fd).st_nlink
        except OSError as exc:
            raise self._fail(exc, "checking") from exc
        if nlink == 0:
            raise self._fail(None, "checking", f"recording file {self.path!r} was deleted "
                             "while recording; nothing more will be written")

    def _fail(self, exc: BaseException | None, doing: str,
              message: str | None = None) -> RecorderError:
        """Enter the failed state, salvage the file, return the error to raise."""
        if message is None:
            reason = getattr(exc, "strerror", None) or str(exc)
            message = f"recording to {self.path!r} failed while {doing}: {reason}"
        err = RecorderError(message, self.path)
        if exc is not None:
            err.__cause__ = exc
        self.error = err
        self.lost += self._writer.buffered_messages
        self._writer.discard()
        fd, self._fd = self._fd, None
        if fd is not None:
            try:
                if os.fstat(fd).st_nlink > 0:
                    self._salvage(fd)
            except OSError:
                pass
            finally:
                os.close(fd)
        return err

    def _salvage(self, fd: int) -> None:
        """Cut the file back to the last complete record and terminate it with
        DataEnd + Footer(no summary) + magic: a valid, summary-less MCAP."""
        boundary = self._sink.committed
        if self._finish_boundary is not None:
            boundary = min(boundary, self._finish_boundary)
        os.ftruncate(fd, boundary)
        tail = _DATA_END + _FOOTER.pack(_OP_FOOTER, 20, 0, 0, 0) + MCAP_MAGIC
        try:
            written = os.pwrite(fd, tail, boundary)
            if written != len(tail):
                raise OSError("short write")
        except OSError:
            os.ftruncate(fd, boundary)  # leave a clean truncated stream instead

    # -- closing -------------------------------------------------------------

    def _bag_metadata_yaml(self) -> str:
        """BagMetadata (version 9) as rosbag2 serializes it into the 'rosbag2'
        metadata record (``YAML::convert<BagMetadata>::encode``)."""
        count = self.message_count
        start = self._start_time if self._start_time is not None else 2 ** 63 - 1
        duration = (self._last_log_time - self._start_time) if self._start_time is not None else 0
        fname = os.path.basename(self.path)
        lines = [
            "version: 9",
            "storage_identifier: mcap",
            "duration:",
            f"  nanoseconds: {duration}",
            "starting_time:",
            f"  nanoseconds_since_epoch: {start}",
            f"message_count: {count}",
            "topics_with_message_count:" if self._topics else "topics_with_message_count: []",
        ]
        items = []
        for cid in sorted(self._topics):
            t = self._topics[cid]
            item = [
                "topic_metadata:",
                f"  name: {_yaml_str(t.name)}",
                f"  type: {_yaml_str(t.msg_type)}",
                "  serialization_format: cdr",
                "  offered_qos_profiles:" if t.qos else "  offered_qos_profiles: []",
            ]
            item += _yaml_sequence([q.yaml_lines() for q in t.qos], 4)
            item += [f"  type_description_hash: {_yaml_str(t.type_hash)}",
                     f"message_count: {self.counts[t.name]}"]
            items.append(item)
        lines += _yaml_sequence(items, 2)
        lines += [
            'compression_format: ""',
            'compression_mode: ""',
            "relative_file_paths:",
            f"  - {_yaml_str(fname)}",
            "files:",
        ]
        lines += _yaml_sequence([[
            f"path: {_yaml_str(fname)}",
            "starting_time:",
            f"  nanoseconds_since_epoch: {start}",
            "duration:",
            f"  nanoseconds: {duration}",
            f"message_count: {count}",
        ]], 2)
        lines += ["custom_data: ~",
                  f'ros_distro: {_yaml_str(os.environ.get("ROS_DISTRO") or "jazzy")}']
        return "\n".join(lines)

    def close(self) -> None:
        """Write the rosbag2 metadata record, summary and index; idempotent.

        Raises :class:`RecorderError` if this final write fails (the file is
        then salvaged like for any other storage failure).
        """
        with self._lock:
            if self._closed:
                return
            self._closed = True
            if self.failed:
                return
            try:
                self._writer.flush()
                self._writer.add_metadata("rosbag2",
                                          {"serialized_metadata": self._bag_metadata_yaml()})
                self._finish_boundary = self._sink.committed
                self._writer.finish()
            except OSError as exc:
                raise self._fail(exc, "closing") from exc
            fd, self._fd = self._fd, None
            try:
                if os.fstat(fd).st_nlink == 0:
                    self.error = RecorderError(
                        f"recording file {self.path!r} was deleted while recording", self.path)
                    raise self.error
            finally:
                os.close(fd)

    def __enter__(self) -> McapRecorder:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "failed" if self.failed else "closed" if self._closed else "open"
        return f"<McapRecorder {self.path!r} {state} messages={self.message_count}>"


# --------------------------------------------------------------------------
# Reader
# --------------------------------------------------------------------------

class RecordedMessage(NamedTuple):
    topic: str
    msg_type: str
    log_time_ns: int
    data: bytes


class Recording:
    """Iterable of :class:`RecordedMessage` returned by :func:`read_messages`.

    ``truncated`` is True when the file has no usable summary/index (writer
    killed or failed before close); then messages are read by a linear scan
    that stops at the first incomplete or corrupt record.  ``has_footer``
    tells whether the file ends with a valid footer; after iterating,
    ``stopped_reason`` says why a linear scan stopped early (None if it reached
    the end of the data) and ``message_count`` how many messages were yielded.
    """

    def __init__(self, path: str, topics: Iterable[str] | None = None):
        self.path = os.fspath(path)
        if isinstance(topics, str):
            topics = [topics]
        self.topics = None if topics is None else frozenset(topics)
        self.stopped_reason: str | None = None
        self.message_count = 0
        try:
            with open(self.path, "rb") as f:
                head = f.read(len(MCAP_MAGIC))
                size = os.fstat(f.fileno()).st_size
                footer = None
                if size >= 2 * len(MCAP_MAGIC) + _FOOTER_RECORD_LEN:
                    f.seek(size - len(MCAP_MAGIC) - _FOOTER_RECORD_LEN)
                    footer = f.read()
        except OSError as exc:
            raise RecorderError(f"cannot read recording {self.path!r}: {exc.strerror or exc}",
                                self.path) from exc
        if head != MCAP_MAGIC:
            raise RecorderError(f"{self.path!r} is not an MCAP file", self.path)
        self.has_footer = bool(footer and footer.endswith(MCAP_MAGIC)
                               and footer[:9] == struct.pack("<BQ", Opcode.FOOTER, 20))
        summary_start = struct.unpack_from("<Q", footer, 9)[0] if self.has_footer else 0
        self.has_summary = summary_start != 0
        if self.has_summary:
            try:
                with open(self.path, "rb") as f:
                    summary = make_reader(f, validate_crcs=True).get_summary()
                self.has_summary = summary is not None and bool(summary.chunk_indexes)
            except (McapError, struct.error, ValueError, KeyError, EOFError) as exc:
                self.has_summary = False
                self.stopped_reason = f"unreadable summary: {exc!r}"
        self.truncated = not self.has_summary
        if self.truncated:
            warnings.warn(TruncatedRecording(
                f"{self.path}: no summary/index (recording was not closed); reading "
                "messages sequentially"), stacklevel=3)

    def __iter__(self) -> Iterator[RecordedMessage]:
        self.message_count = 0
        gen = self._iter_linear() if self.truncated else self._iter_indexed()
        for item in gen:
            self.message_count += 1
            yield item

    def _iter_indexed(self) -> Iterator[RecordedMessage]:
        with open(self.path, "rb") as f:
            reader = make_reader(f, validate_crcs=True)
            try:
                for schema, channel, message in reader.iter_messages(
                        topics=None if self.topics is None else list(self.topics),
                        log_time_order=True):
                    yield RecordedMessage(channel.topic, schema.name if schema else "",
                                          message.log_time, message.data)
            except (McapError, ValueError, struct.error) as exc:
                raise RecorderError(f"{self.path!r} is corrupt: {exc}", self.path) from exc

    def _iter_linear(self) -> Iterator[RecordedMessage]:
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        wanted = self.topics

        def handle(record) -> RecordedMessage | None:
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                channel = channels.get(record.channel_id)
                if channel is None:
                    return None
                if wanted is not None and channel.topic not in wanted:
                    return None
                schema = schemas.get(channel.schema_id)
                return RecordedMessage(channel.topic, schema.name if schema else "",
                                       record.log_time, record.data)
            return None

        with open(self.path, "rb") as f:
            size = os.fstat(f.fileno()).st_size
            pos = f.seek(len(MCAP_MAGIC))
            while True:
                head = f.read(9)
                if len(head) < 9:
                    if head or not self.has_footer:
                        self.stopped_reason = f"file ends inside a record header at {pos}"
                    break
                opcode, length = struct.unpack("<BQ", head)
                if length > size - pos - 9:
                    self.stopped_reason = (f"incomplete record (opcode 0x{opcode:02x}) at offset "
                                           f"{pos}: {length} bytes announced")
                    break
                body = f.read(length)
                if len(body) != length:
                    self.stopped_reason = f"file ends inside record at offset {pos}"
                    break
                if opcode in (Opcode.DATA_END, Opcode.FOOTER):
                    break
                stream = ReadDataStream(io.BytesIO(body))
                try:
                    if opcode == Opcode.SCHEMA:
                        records = [Schema.read(stream)]
                    elif opcode == Opcode.CHANNEL:
                        records = [Channel.read(stream)]
                    elif opcode == Opcode.MESSAGE:
                        records = [Message.read(stream, length)]
                    elif opcode == Opcode.CHUNK:
                        records = breakup_chunk(Chunk.read(stream), validate_crc=True)
                    else:
                        records = []
                except Exception as exc:  # noqa: BLE001 - torn/corrupt record: stop here
                    self.stopped_reason = (
                        f"corrupt record (opcode 0x{opcode:02x}) at {pos}: {exc!r}")
                    break
                for record in records:
                    item = handle(record)
                    if item is not None:
                        yield item
                pos += 9 + length


def read_messages(path: str | os.PathLike,
                  topics: Iterable[str] | None = None) -> Recording:
    """Messages of an MCAP recording as ``(topic, msg_type, log_time_ns, data)``.

    Uses the index when the file was closed properly (log-time order);
    otherwise (SIGKILLed or failed writer) reads sequentially as far as the
    data is complete, sets ``.truncated`` on the returned :class:`Recording`
    and emits a :class:`TruncatedRecording` warning.  Raises
    :class:`RecorderError` for a missing or non-MCAP file.
    """
    return Recording(os.fspath(path), topics)
