# SPDX-License-Identifier: BSD-3-Clause
"""ROS 1 bags (format 2.0) read record by record, every length checked against what holds it.

The reader walks the records in file order (bag header, chunks and the connection and message
records inside them, index and chunk-info records) instead of trusting the index: a bag whose
index records declare a wrong length (``rosbag`` of 2010 wrote 20 bytes per index entry into the
length and 12 into the record) reads as well as a fresh one. Chunks are inflated up to the size
they declare, at most MAX_CHUNK_BYTES and MAX_CHUNK_RATIO times their compressed size. Messages
are deserialized with the ROS 1 (Noetic) type store; the old ``roslib/Header`` has the wire
layout of ``std_msgs/Header``.
"""

from __future__ import annotations

import bz2
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Optional

MAGIC = b"#ROSBAG V2.0\n"
MAX_CHUNK_BYTES = 1 << 30  #: the largest uncompressed chunk read
MAX_CHUNK_RATIO = 1000  #: bz2 and lz4 chunks of real messages shrink far less than this
INDEX_ENTRY_BYTES = 12  #: time (8) and offset (4) of an IDXDATA version 1 entry
_OPS = {0x02: "message", 0x03: "bag header", 0x04: "index", 0x05: "chunk", 0x06: "chunk info"}
_OPS[0x07] = "connection"


@dataclass(frozen=True)
class Ros1Connection:
    """One topic connection of a ROS 1 bag."""

    id: int
    topic: str
    msgtype: str  #: normalized, e.g. sensor_msgs/msg/LaserScan


def _fields(raw: bytes, where: str) -> dict[str, bytes]:
    """The name=value fields of a record header."""
    fields: dict[str, bytes] = {}
    pos = 0
    while pos < len(raw):
        if pos + 4 > len(raw):
            raise ValueError(f"{where}: a header field is cut off")
        (length,) = struct.unpack_from("<I", raw, pos)
        field = raw[pos + 4 : pos + 4 + length]
        if len(field) != length or b"=" not in field:
            raise ValueError(f"{where}: a header field of {length} bytes is damaged")
        name, _, value = field.partition(b"=")
        fields[name.decode("latin-1")] = value
        pos += 4 + length
    return fields


def _uint(fields: dict[str, bytes], name: str, where: str, size: int = 4) -> int:
    value = fields.get(name)
    if value is None or len(value) != size:
        raise ValueError(f"{where}: the field '{name}' is missing or not {size} bytes")
    return int.from_bytes(value, "little")


def _text(fields: dict[str, bytes], name: str, where: str) -> str:
    value = fields.get(name)
    if value is None:
        raise ValueError(f"{where}: the field '{name}' is missing")
    try:
        return value.decode("utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"{where}: the field '{name}' is not UTF-8 text") from None


def _records(buffer: bytes, start: int, where: str) -> Iterator[tuple[int, dict, bytes, int]]:
    """(op, header fields, data, position) of each record of `buffer` from `start`."""
    pos = start
    while pos < len(buffer):
        at = f"{where}, record at byte {pos}"
        if pos + 4 > len(buffer):
            raise ValueError(f"{at}: cut off in its header length")
        (header_len,) = struct.unpack_from("<I", buffer, pos)
        if pos + 8 + header_len > len(buffer):
            raise ValueError(f"{at}: its header of {header_len} bytes runs past the end")
        fields = _fields(buffer[pos + 4 : pos + 4 + header_len], at)
        op = fields.get("op", b"")
        if len(op) != 1 or op[0] not in _OPS:
            raise ValueError(f"{at}: unknown record op {op[:4]!r}")
        (data_len,) = struct.unpack_from("<I", buffer, pos + 4 + header_len)
        data_start = pos + 8 + header_len
        if op[0] == 0x04 and _uint(fields, "ver", at) == 1:
            # The entries' own count, not the declared length (wrong in bags of 2010).
            data_len = _uint(fields, "count", at) * INDEX_ENTRY_BYTES
        if data_start + data_len > len(buffer):
            raise ValueError(
                f"{at}: its {_OPS[op[0]]} data of {data_len} bytes runs past the end "
                f"({len(buffer)} bytes)"
            )
        yield op[0], fields, buffer[data_start : data_start + data_len], pos
        pos = data_start + data_len


def _inflate(fields: dict, data: bytes, where: str) -> bytes:
    """The records of a chunk, decompressed up to the size it declares."""
    compression = _text(fields, "compression", where)
    size = _uint(fields, "size", where)
    if compression == "none":
        if size != len(data):
            raise ValueError(f"{where}: chunk declares {size} bytes, holds {len(data)}")
        return data
    if size > MAX_CHUNK_BYTES or size > MAX_CHUNK_RATIO * max(len(data), 1):
        raise ValueError(
            f"{where}: a {compression} chunk of {len(data)} bytes declares {size} bytes "
            f"uncompressed (at most {MAX_CHUNK_BYTES}, {MAX_CHUNK_RATIO} : 1)"
        )
    decompress: Callable[[bytes, int], bytes]
    if compression == "bz2":
        decompress = bz2.BZ2Decompressor().decompress
    elif compression == "lz4":
        import lz4.frame

        decompress = lz4.frame.LZ4FrameDecompressor().decompress
    else:
        raise ValueError(f"{where}: unknown chunk compression '{compression[:20]}'")
    try:
        plain = decompress(data, size + 1)
    except (OSError, RuntimeError, ValueError, EOFError) as error:
        raise ValueError(f"{where}: damaged {compression} chunk: {error}") from None
    if len(plain) != size:
        raise ValueError(f"{where}: chunk declares {size} bytes, inflates to {len(plain)}")
    return plain


def _normalize(msgtype: str) -> str:
    package, _, name = msgtype.partition("/")
    if msgtype == "roslib/Header":
        return "std_msgs/msg/Header"
    return f"{package}/msg/{name}" if "/msg/" not in msgtype else msgtype


class Ros1Bag:
    """A ROS 1 bag: its connections, then its messages of chosen connections in time order."""

    def __init__(self, path: Path):
        self.path = path
        self.data = path.read_bytes()
        if not self.data.startswith(MAGIC):
            raise ValueError(f"'{path}' is not a ROS 1 bag of format 2.0 (no '#ROSBAG V2.0')")
        self.connections: list[Ros1Connection] = []
        seen: dict[int, Ros1Connection] = {}
        for op, fields, data, at in self._all_records():
            if op == 0x07:
                connection = self._connection(fields, data, at)
                seen.setdefault(connection.id, connection)
        self.connections = list(seen.values())
        self._typestore: Optional[Any] = None

    def _all_records(self) -> Iterator[tuple[int, dict, bytes, str]]:
        where = f"'{self.path}'"
        for op, fields, data, pos in _records(self.data, len(MAGIC), where):
            at = f"{where}, record at byte {pos}"
            if op != 0x05:
                yield op, fields, data, at
                continue
            for inner_op, inner, inner_data, inner_pos in _records(
                _inflate(fields, data, at), 0, f"{at} (chunk)"
            ):
                yield inner_op, inner, inner_data, f"{at} (chunk), record at byte {inner_pos}"

    def _connection(self, fields: dict, data: bytes, at: str) -> Ros1Connection:
        description = _fields(data, at)
        return Ros1Connection(
            _uint(fields, "conn", at),
            _text(fields, "topic", at),
            _normalize(_text(description, "type", at)),
        )

    def messages(
        self, connections: Iterable[Ros1Connection]
    ) -> Iterator[tuple[Ros1Connection, int, bytes]]:
        """(connection, receive time in ns, raw message) of the chosen connections, by time."""
        wanted = {c.id: c for c in connections}
        known = {c.id for c in self.connections}
        found = []
        for op, fields, data, at in self._all_records():
            if op != 0x02:
                continue
            conn = _uint(fields, "conn", at)
            if conn not in known:
                raise ValueError(f"{at}: a message of connection {conn}, which the bag lacks")
            if conn in wanted:
                time = fields.get("time", b"")
                if len(time) != 8:
                    raise ValueError(f"{at}: the message has no 8-byte time")
                sec, nsec = struct.unpack("<II", time)
                found.append((sec * 1_000_000_000 + nsec, len(found), wanted[conn], data))
        found.sort(key=lambda entry: entry[:2])
        for t_ns, _, connection, data in found:
            yield connection, t_ns, data

    def deserialize(self, raw: bytes, msgtype: str) -> Any:
        if self._typestore is None:
            from rosbags.typesys import Stores, get_typestore

            self._typestore = get_typestore(Stores.ROS1_NOETIC)
        if msgtype not in self._typestore.types:
            raise ValueError(f"'{self.path}': the message type {msgtype} is not a ROS 1 type")
        return self._typestore.deserialize_ros1(raw, msgtype)

    def close(self) -> None:
        self.data = b""
