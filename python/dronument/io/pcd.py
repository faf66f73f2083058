# SPDX-License-Identifier: BSD-3-Clause
"""PCD (Point Cloud Library) files: ascii, binary and binary_compressed (LZF) data."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from dronument.io.cloud import Cloud

_TYPES = {
    ("F", 4): "f4",
    ("F", 8): "f8",
    ("I", 1): "i1",
    ("I", 2): "i2",
    ("I", 4): "i4",
    ("I", 8): "i8",
    ("U", 1): "u1",
    ("U", 2): "u2",
    ("U", 4): "u4",
    ("U", 8): "u8",
}


def _header(raw: bytes, path: Path) -> tuple[dict[str, list[str]], int]:
    header: dict[str, list[str]] = {}
    pos = 0
    while True:
        end = raw.find(b"\n", pos)
        if end < 0:
            raise ValueError(f"'{path}' is not a PCD file: its header has no DATA line")
        line = raw[pos:end].decode("ascii", errors="replace").strip()
        pos = end + 1
        if not line or line.startswith("#"):
            continue
        key, *values = line.split()
        if not values:
            raise ValueError(
                f"'{path}' has an invalid PCD header: the line '{key[:20]}' has no value"
            )
        header[key.upper()] = values
        if key.upper() == "DATA":
            return header, pos
        if len(header) > 20:
            raise ValueError(f"'{path}' is not a PCD file: unexpected header line '{line[:40]}'")


MAX_COUNT = 4096  #: the most values one PCD field may hold per point
LZF_MAX_RATIO = 150  #: LZF turns a byte of input into at most ~132 bytes of output
FIELDS_USED = ("x", "y", "z", "intensity", "rgb")


def _dtype(header: dict[str, list[str]], path: Path) -> np.dtype:
    try:
        fields, sizes, types = header["FIELDS"], [int(s) for s in header["SIZE"]], header["TYPE"]
        counts = [int(c) for c in header.get("COUNT", ["1"] * len(fields))]
    except KeyError as error:
        raise ValueError(f"'{path}' has an invalid PCD header: no {error} line") from None
    except ValueError as error:
        raise ValueError(f"'{path}' has an invalid PCD header: {error}") from None
    if not (len(fields) == len(sizes) == len(types) == len(counts)) or not fields:
        raise ValueError(
            f"'{path}' has an invalid PCD header: FIELDS, SIZE, TYPE and COUNT give "
            f"{len(fields)}, {len(sizes)}, {len(types)} and {len(counts)} entries"
        )
    parts, seen = [], set()
    for i, (name, size, kind, count) in enumerate(zip(fields, sizes, types, counts)):
        base = _TYPES.get((kind.upper(), size))
        if base is None:
            raise ValueError(f"'{path}' has an invalid PCD header: no type {kind} of size {size}")
        if not 1 <= count <= MAX_COUNT or (name in FIELDS_USED and count != 1):
            raise ValueError(
                f"'{path}' has an invalid PCD header: field {name} has COUNT {count} (1 .. "
                f"{MAX_COUNT}; 1 for {', '.join(FIELDS_USED)})"
            )
        name = f"_padding{i}" if name == "_" else name  # PCL names every padding field '_'
        if name in seen:
            raise ValueError(f"'{path}' has an invalid PCD header: field {name} appears twice")
        seen.add(name)
        parts.append((name, base) if count == 1 else (name, base, (count,)))
    return np.dtype(parts)


def _count(header: dict[str, list[str]], path: Path) -> int:
    """The point count: POINTS, else WIDTH x HEIGHT."""

    def number(key: str, default: str) -> int:
        value = (header.get(key) or [default])[0]
        if not value.isdigit():
            raise ValueError(f"'{path}' has an invalid PCD header: {key} '{value[:20]}'")
        return int(value)

    return number("POINTS", "0") or number("WIDTH", "0") * number("HEIGHT", "1")


def read(path: Path) -> Cloud:
    raw = path.read_bytes()
    header, pos = _header(raw, path)
    dtype = _dtype(header, path)
    n = _count(header, path)
    kind = header["DATA"][0].lower()
    if kind == "ascii":
        data = _read_ascii(raw, pos, dtype, n, path)
    elif kind == "binary":
        if len(raw) - pos < n * dtype.itemsize:
            raise ValueError(
                f"'{path}' is truncated: {len(raw) - pos} bytes of data for {n} points"
            )
        records = np.frombuffer(raw, dtype=dtype, count=n, offset=pos)
        data = {name: records[name] for name in dtype.names}
    elif kind == "binary_compressed":
        data = _read_compressed(raw, pos, dtype, n, path)
    else:
        raise ValueError(f"'{path}': unknown PCD DATA kind '{kind[:20]}'")
    missing = {"x", "y", "z"} - set(data)
    if missing:
        raise ValueError(f"'{path}' has no {'/'.join(sorted(missing))} field")
    points = np.stack([np.asarray(data[a], np.float64) for a in "xyz"], axis=1)
    intensity = np.asarray(data["intensity"], np.float32) if "intensity" in data else None
    colour = None
    if "rgb" in data:
        packed = np.asarray(data["rgb"]).astype(np.float32).view(np.uint32)
        colour = np.stack([(packed >> 16) & 255, (packed >> 8) & 255, packed & 255], axis=1).astype(
            np.uint8
        )
    return Cloud(points=points, intensity=intensity, colour=colour, source=str(path))


def _read_ascii(raw: bytes, pos: int, dtype: np.dtype, n: int, path: Path) -> dict:
    if any(dtype[f].shape != () for f in dtype.names):
        raise ValueError(f"'{path}': ascii PCD with array fields is not supported")
    rows = raw[pos:].decode("ascii", errors="replace").split()
    try:
        table = np.array(rows, dtype=np.float64).reshape(-1, len(dtype.names))
    except ValueError:
        raise ValueError(f"'{path}': ascii PCD data is truncated or not numeric") from None
    if len(table) < n:
        raise ValueError(f"'{path}' is truncated: {len(table)} of {n} points")
    return {name: table[:n, i] for i, name in enumerate(dtype.names)}


def _read_compressed(raw: bytes, pos: int, dtype: np.dtype, n: int, path: Path) -> dict:
    from dronument import _core

    if len(raw) - pos < 8:
        raise ValueError(f"'{path}' is truncated: no compressed block")
    compressed, uncompressed = struct.unpack_from("<II", raw, pos)
    body = raw[pos + 8 : pos + 8 + compressed]
    if len(body) < compressed:
        raise ValueError(f"'{path}' is truncated: {len(body)} of {compressed} compressed bytes")
    if uncompressed != n * dtype.itemsize:
        raise ValueError(f"'{path}': compressed size {uncompressed} does not match {n} points")
    if uncompressed > LZF_MAX_RATIO * compressed + 64:
        raise ValueError(
            f"'{path}' is corrupt: {compressed} LZF bytes cannot hold the {uncompressed} bytes "
            f"its block declares (at most {LZF_MAX_RATIO} : 1)"
        )
    try:
        plain = _core.lzf_decompress(body, uncompressed)
    except RuntimeError as error:
        raise ValueError(f"'{path}': {error}") from None
    # Field by field (structure of arrays) in the compressed layout.
    data, offset = {}, 0
    for name in dtype.names:
        field = dtype[name]
        data[name] = np.frombuffer(
            plain, dtype=field.base, count=n * max(1, int(np.prod(field.shape))), offset=offset
        )
        offset += n * field.itemsize
    return data


def write(cloud: Cloud, path: Path) -> None:
    """Binary PCD with x y z (float32 would lose survey precision: float64) and intensity."""
    fields = [("x", "F", 8), ("y", "F", 8), ("z", "F", 8)]
    if cloud.intensity is not None:
        fields.append(("intensity", "F", 4))
    dtype = np.dtype([(name, _TYPES[(k, s)]) for name, k, s in fields])
    records = np.zeros(len(cloud), dtype)
    for i, axis in enumerate("xyz"):
        records[axis] = cloud.points[:, i]
    if cloud.intensity is not None:
        records["intensity"] = cloud.intensity
    header = (
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n"
        f"FIELDS {' '.join(f[0] for f in fields)}\nSIZE {' '.join(str(f[2]) for f in fields)}\n"
        f"TYPE {' '.join(f[1] for f in fields)}\nCOUNT {' '.join('1' for _ in fields)}\n"
        f"WIDTH {len(cloud)}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {len(cloud)}\nDATA binary\n"
    )
    with open(path, "wb") as out:
        out.write(header.encode("ascii"))
        out.write(records.tobytes())
