# SPDX-License-Identifier: BSD-3-Clause
"""A check of an MCAP file's record structure (the storage of ROS 2 bags written here) before
rosbags reads it: every record ends inside the file, and every chunk and chunk index declares an
uncompressed size within MAX_CHUNK_BYTES and MAX_CHUNK_RATIO times its compressed size, so that
no count read from the file makes the reader allocate more than the file can mean."""

from __future__ import annotations

import struct
from pathlib import Path

MAGIC = b"\x89MCAP0\r\n"
MAX_CHUNK_BYTES = 1 << 30  #: the largest uncompressed chunk accepted
MAX_CHUNK_RATIO = 1000  #: zstd and lz4 chunks of real messages shrink far less than this
_CHUNK, _MESSAGE_INDEX, _CHUNK_INDEX, _FOOTER, _SUMMARY_OFFSET = 0x06, 0x07, 0x08, 0x02, 0x0E


def _string(content: bytes, pos: int, where: str) -> tuple[str, int]:
    if pos + 4 > len(content):
        raise ValueError(f"{where}: a string is cut off")
    (length,) = struct.unpack_from("<I", content, pos)
    if pos + 4 + length > len(content):
        raise ValueError(f"{where}: a string of {length} bytes runs past its record")
    return content[pos + 4 : pos + 4 + length].decode("utf-8", errors="replace"), pos + 4 + length


def _sizes(compression: str, compressed: int, uncompressed: int, where: str) -> None:
    limit = min(MAX_CHUNK_BYTES, MAX_CHUNK_RATIO * max(compressed, 1))
    if compression == "" and compressed != uncompressed:
        raise ValueError(
            f"{where}: an uncompressed chunk of {compressed} bytes declares {uncompressed}"
        )
    if uncompressed > limit:
        raise ValueError(
            f"{where}: a {compression or 'plain'} chunk of {compressed} bytes declares "
            f"{uncompressed} bytes uncompressed (at most {MAX_CHUNK_BYTES}, "
            f"{MAX_CHUNK_RATIO} : 1)"
        )


def _chunk(content: bytes, where: str) -> None:
    if len(content) < 28:
        raise ValueError(f"{where}: a chunk record of {len(content)} bytes is cut off")
    (uncompressed,) = struct.unpack_from("<Q", content, 16)
    compression, pos = _string(content, 28, where)
    if pos + 8 > len(content):
        raise ValueError(f"{where}: a chunk record is cut off")
    (records,) = struct.unpack_from("<Q", content, pos)
    if pos + 8 + records != len(content):
        raise ValueError(f"{where}: a chunk declares {records} bytes of records, holds fewer")
    _sizes(compression, records, uncompressed, where)


def _chunk_index(content: bytes, records: dict[int, int], where: str) -> None:
    if len(content) < 36:
        raise ValueError(f"{where}: a chunk index record is cut off")
    start, length, offsets = struct.unpack_from("<QQI", content, 16)
    if records.get(start) != _CHUNK or offsets % 10 or 36 + offsets > len(content):
        raise ValueError(f"{where}: a chunk index does not point at a chunk record")
    for i in range(offsets // 10):
        (_, offset) = struct.unpack_from("<HQ", content, 36 + 10 * i)
        if records.get(offset) != _MESSAGE_INDEX:
            raise ValueError(f"{where}: a chunk index does not point at a message index")
    pos = 36 + offsets + 8
    compression, pos = _string(content, pos, where)
    if pos + 16 > len(content):
        raise ValueError(f"{where}: a chunk index record is cut off")
    compressed, uncompressed = struct.unpack_from("<QQ", content, pos)
    if compressed > length:
        raise ValueError(f"{where}: a chunk index declares more bytes than its chunk holds")
    _sizes(compression, compressed, uncompressed, where)


def check_mcap(path: Path) -> None:
    """Raise ValueError naming the file and the record if its structure is damaged: a record
    past the end, a chunk that inflates too far, an index or footer that points anywhere but at
    the start of a record of the right kind."""
    data = path.read_bytes()
    if not data.startswith(MAGIC):
        raise ValueError(f"'{path}' is not an MCAP file (no MCAP magic)")
    records: dict[int, int] = {}  # start -> opcode
    pos, size = len(MAGIC), len(data)
    while True:
        where = f"'{path}', record at byte {pos}"
        if pos + 9 > size:
            raise ValueError(f"'{path}' is truncated: it ends before its footer record")
        opcode, length = data[pos], struct.unpack_from("<Q", data, pos + 1)[0]
        if pos + 9 + length > size:
            raise ValueError(f"{where}: a record of {length} bytes runs past the end ({size})")
        records[pos] = opcode
        content = data[pos + 9 : pos + 9 + length]
        if opcode == _CHUNK:
            _chunk(content, where)
        elif opcode == _CHUNK_INDEX:
            _chunk_index(content, records, where)
        elif opcode == _FOOTER:
            _footer(content, records, where)
            if data[pos + 9 + length :] != MAGIC:
                raise ValueError(f"'{path}' does not end with the MCAP magic after its footer")
            return
        pos += 9 + length


def _footer(content: bytes, records: dict[int, int], where: str) -> None:
    if len(content) < 16:
        raise ValueError(f"{where}: the footer record is cut off")
    summary, summary_offsets = struct.unpack_from("<QQ", content)
    for offset in (summary, summary_offsets):
        if offset and offset not in records:
            raise ValueError(f"{where}: the footer points at byte {offset}, not at a record")
