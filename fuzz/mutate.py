# SPDX-License-Identifier: BSD-3-Clause
"""Seeded mutations of a file's bytes: bit flips, truncations, insertions (random bytes and long
runs of 0xFF), deletions, copies, overwritten integers, and edits of the numbers and values of a
text header (a count made huge, negative or NaN, a line left without its value). For zip inputs
(.dmap) a member is mutated and the zip rebuilt, or a member's declared sizes are edited."""

from __future__ import annotations

import io
import random
import re
import struct
import zipfile
from typing import Callable

_NUMBER = re.compile(rb"-?[0-9]+(\.[0-9]+)?([eE][-+]?[0-9]+)?")
_HEADER_BYTES = 4096
INTERESTING_TEXT = [
    b"0",
    b"-1",
    b"1",
    b"2",
    b"65535",
    b"4294967295",
    b"18446744073709551616",
    b"99999999999999999999",
    b"1e308",
    b"-1e308",
    b"nan",
    b"inf",
    b"",
    b"x",
    b"0.0",
    b"1e-300",
]
INTERESTING_INT = [0, 1, 0x7F, 0x80, 0xFF, 0xFFFF, 0x7FFFFFFF, 0xFFFFFFFF, 2**63 - 1, 2**64 - 1]


def bit_flip(data: bytes, rng: random.Random) -> bytes:
    out = bytearray(data)
    for _ in range(rng.choice((1, 1, 2, 4, 8))):
        i = rng.randrange(len(out))
        out[i] ^= 1 << rng.randrange(8)
    return bytes(out)


def truncate(data: bytes, rng: random.Random) -> bytes:
    return data[: rng.randrange(len(data))]


def insert(data: bytes, rng: random.Random) -> bytes:
    i = rng.randrange(len(data) + 1)
    if rng.random() < 0.3:
        blob = bytes([rng.choice((0x00, 0xFF))]) * rng.choice((16, 256, 4096, 65536))
    else:
        blob = bytes(rng.randrange(256) for _ in range(rng.randint(1, 16)))
    return data[:i] + blob + data[i:]


def delete(data: bytes, rng: random.Random) -> bytes:
    i = rng.randrange(len(data))
    return data[:i] + data[i + rng.randint(1, 64) :]


def copy(data: bytes, rng: random.Random) -> bytes:
    i, j = rng.randrange(len(data)), rng.randrange(len(data) + 1)
    return data[:j] + data[i : i + rng.randint(1, 256)] + data[j:]


def integer(data: bytes, rng: random.Random) -> bytes:
    size = rng.choice((1, 2, 4, 8))
    if len(data) < size:
        return bit_flip(data, rng)
    i = rng.randrange(len(data) - size + 1)
    value = rng.choice(INTERESTING_INT) & ((1 << (8 * size)) - 1)
    value = value if rng.random() < 0.7 else rng.randrange(1 << (8 * size))
    return data[:i] + value.to_bytes(size, rng.choice(("little", "big"))) + data[i + size :]


def header_field(data: bytes, rng: random.Random) -> bytes:
    """Replace a number of the text header with an awkward one, or drop a line's value."""
    head = data[:_HEADER_BYTES]
    numbers = list(_NUMBER.finditer(head))
    if numbers and rng.random() < 0.7:
        m = rng.choice(numbers)
        return data[: m.start()] + rng.choice(INTERESTING_TEXT) + data[m.end() :]
    lines = [m.start() for m in re.finditer(rb"\n", head)]
    if not lines:
        return bit_flip(data, rng)
    start = rng.choice(lines) + 1
    end = data.find(b"\n", start)
    if end < 0:
        return data
    line = data[start:end]
    key = line.split(b" ", 1)[0]
    choice = rng.random()
    if choice < 0.5:
        new = key  # the line without its value
    elif choice < 0.75:
        new = line + b" " + line  # the line's values repeated
    else:
        new = line + b"\n" + line  # the line twice
    return data[:start] + new + data[end:]


BYTE_MUTATORS: list[Callable[[bytes, random.Random], bytes]] = [
    bit_flip,
    bit_flip,
    truncate,
    insert,
    delete,
    copy,
    integer,
    integer,
]
TEXT_MUTATORS = BYTE_MUTATORS + [header_field] * 4


def zip_member(data: bytes, rng: random.Random) -> bytes:
    """Mutate one member of a zip (a .npy header, the JSON, the octree) and rebuild the zip."""
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            members = [(info.filename, z.read(info)) for info in z.infolist()]
    except Exception:
        return bit_flip(data, rng)
    if not members:
        return data
    k = rng.randrange(len(members))
    name, body = members[k]
    choice = rng.random()
    if choice < 0.1:
        members.pop(k)
    elif choice < 0.2:
        members[k] = (name, b"\0" * rng.choice((1 << 20, 16 << 20)))  # inflates far
    else:
        mutators = TEXT_MUTATORS if name.endswith((".json", ".npy", ".ot")) else BYTE_MUTATORS
        for _ in range(rng.choice((1, 1, 2, 3))):
            body = rng.choice(mutators)(body, rng) if body else body
        members[k] = (name, body)
    out = io.BytesIO()
    method = rng.choice((zipfile.ZIP_DEFLATED, zipfile.ZIP_STORED))
    with zipfile.ZipFile(out, "w", compression=method) as z:
        for member_name, member_body in members:
            z.writestr(member_name, member_body)
    return out.getvalue()


def zip_sizes(data: bytes, rng: random.Random) -> bytes:
    """Edit the declared sizes of a zip's local or central headers."""
    out = bytearray(data)
    marks = [m.start() for m in re.finditer(rb"PK\x01\x02|PK\x03\x04", data)]
    if not marks:
        return integer(data, rng)
    at = rng.choice(marks)
    central = data[at : at + 4] == b"PK\x01\x02"
    field = rng.choice((20, 24) if central else (18, 22))
    if at + field + 4 <= len(out):
        struct.pack_into("<I", out, at + field, rng.choice(INTERESTING_INT) & 0xFFFFFFFF)
    return bytes(out)


def mutate(data: bytes, kind: str, rng: random.Random) -> bytes:
    """One to four mutations of `data` for a target of the given kind."""
    if not data:
        return bytes(rng.randrange(256) for _ in range(rng.randint(1, 64)))
    if kind == "zip":
        roll = rng.random()
        if roll < 0.5:
            return zip_member(data, rng)
        if roll < 0.7:
            return zip_sizes(data, rng)
    mutators = TEXT_MUTATORS if kind == "text" else BYTE_MUTATORS
    for _ in range(rng.choice((1, 1, 1, 2, 3, 4))):
        if not data:
            break
        data = rng.choice(mutators)(data, rng)
    return data
