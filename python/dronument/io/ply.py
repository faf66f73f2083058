# SPDX-License-Identifier: BSD-3-Clause
"""PLY (Stanford polygon) files: the vertex element, ascii or binary of either byte order."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from dronument.io.cloud import Cloud

_TYPES = {
    "char": "i1",
    "int8": "i1",
    "uchar": "u1",
    "uint8": "u1",
    "short": "i2",
    "int16": "i2",
    "ushort": "u2",
    "uint16": "u2",
    "int": "i4",
    "int32": "i4",
    "uint": "u4",
    "uint32": "u4",
    "float": "f4",
    "float32": "f4",
    "double": "f8",
    "float64": "f8",
}


def read(path: Path) -> Cloud:
    raw = path.read_bytes()
    if not raw.startswith(b"ply"):
        raise ValueError(f"'{path}' is not a PLY file (no 'ply' magic)")
    end = raw.find(b"end_header")
    body = raw.find(b"\n", end) + 1
    if end < 0 or body == 0:
        raise ValueError(f"'{path}' is not a PLY file: no end_header line")
    fmt, elements = _header(raw[:end].decode("ascii", errors="replace"), path)
    offset = body
    for name, count, props in elements:
        if name == "vertex":
            return _vertices(raw, offset, fmt, count, props, path)
        if any(t == "list" for _, t in props) or fmt == "ascii":
            raise ValueError(
                f"'{path}': elements before 'vertex' must be fixed-size binary to be skipped"
            )
        offset += count * sum(np.dtype(_TYPES[t]).itemsize for _, t in props)
        if offset > len(raw):
            raise ValueError(
                f"'{path}' is truncated: the element '{name}' of {count} entries before the "
                f"vertices runs past the end of the file ({len(raw)} bytes)"
            )
    raise ValueError(f"'{path}' has no vertex element")


def _header(text: str, path: Path) -> tuple[str, list[tuple[str, int, list[tuple[str, str]]]]]:
    """The format and the elements (name, count, [(property, type)]) of a PLY header."""
    fmt, elements = None, []
    for number, line in enumerate(text.splitlines()[1:], start=2):
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        where = f"'{path}', header line {number} '{line.strip()[:40]}'"
        if words[0] == "format":
            if len(words) < 2:
                raise ValueError(f"{where}: the format line names no format")
            fmt = words[1]
        elif words[0] == "element":
            if len(words) != 3 or not words[2].isdigit():
                raise ValueError(f"{where}: expected 'element <name> <count>'")
            elements.append((words[1], int(words[2]), []))
        elif words[0] == "property" and elements:
            elements[-1][2].append(_property(words, where))
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise ValueError(f"'{path}': unknown PLY format '{fmt}'")
    for name, _, props in elements:
        names = [n for n, _ in props]
        if len(set(names)) != len(names):
            raise ValueError(f"'{path}': the element '{name}' repeats a property name")
    return fmt, elements


def _property(words: list[str], where: str) -> tuple[str, str]:
    if len(words) >= 2 and words[1] == "list":
        if len(words) != 5:
            raise ValueError(f"{where}: expected 'property list <count type> <type> <name>'")
        return words[-1], "list"
    if len(words) != 3:
        raise ValueError(f"{where}: expected 'property <type> <name>'")
    if words[1] not in _TYPES:
        raise ValueError(f"{where}: unknown PLY property type '{words[1]}'")
    return words[2], words[1]


def _vertices(raw: bytes, offset: int, fmt: str, count: int, props, path: Path) -> Cloud:
    if any(t == "list" for _, t in props):
        raise ValueError(f"'{path}': list properties in the vertex element are not supported")
    names = [n for n, _ in props]
    if count == 0 or not names:
        raise ValueError(f"'{path}' has no vertices (an empty vertex element)")
    if fmt == "ascii":
        lines = raw[offset:].decode("ascii", errors="replace").split("\n")
        try:
            table = np.array([ln.split() for ln in lines[:count]], dtype=np.float64)
        except ValueError:
            raise ValueError(f"'{path}': ascii vertex data is truncated or not numeric") from None
        if table.shape != (count, len(names)):
            raise ValueError(
                f"'{path}' is truncated: expected {count} vertices of {len(names)} values"
            )
        data = {n: table[:, i] for i, n in enumerate(names)}
    else:
        order = "<" if fmt == "binary_little_endian" else ">"
        dtype = np.dtype([(n, order + _TYPES[t]) for n, t in props])
        if len(raw) - offset < count * dtype.itemsize:
            raise ValueError(
                f"'{path}' is truncated: {len(raw) - offset} bytes for {count} vertices"
            )
        records = np.frombuffer(raw, dtype=dtype, count=count, offset=offset)
        data = {n: records[n] for n in names}
    if not {"x", "y", "z"} <= set(data):
        raise ValueError(f"'{path}': the vertex element has no x, y, z properties")
    points = np.stack([np.asarray(data[a], np.float64) for a in "xyz"], axis=1)
    key = next(
        (k for k in ("intensity", "scalar_intensity", "scalar_Intensity") if k in data), None
    )
    intensity = np.asarray(data[key], np.float32) if key else None
    colour = None
    if {"red", "green", "blue"} <= set(data):
        colour = np.stack([np.asarray(data[c]) for c in ("red", "green", "blue")], axis=1).astype(
            np.uint8
        )
    station, origins = np.zeros(0, np.int32), np.zeros((0, 3))
    if "station" in data:
        origins = _station_origins(path)
        if len(origins):  # indices mean something only with the scanner positions beside them
            station = np.asarray(data["station"], np.int32)
            if station.min(initial=-1) < -1 or station.max(initial=-1) >= len(origins):
                raise ValueError(
                    f"'{path}': station indices {station.min()} .. {station.max()} do not all "
                    f"name one of the {len(origins)} scanner positions in its .stations.json "
                    "(-1 for none)"
                )
    return Cloud(
        points=points,
        intensity=intensity,
        colour=colour,
        station=station,
        station_origins_m=origins,
        source=str(path),
    )


def _station_origins(path: Path) -> np.ndarray:
    """Scanner positions from `<name>.stations.json` beside the file (as `dronument survey`
    writes it); none when it is absent."""
    sidecar = path.with_suffix(".stations.json")
    if not sidecar.is_file():
        return np.zeros((0, 3))
    try:
        return np.asarray(json.loads(sidecar.read_text())["station_origins_m"], np.float64).reshape(
            -1, 3
        )
    except (ValueError, KeyError, TypeError, RecursionError) as error:
        raise ValueError(
            f"'{sidecar}' is not a stations file (station_origins_m: K x 3): {error}"
        ) from None


def write(cloud: Cloud, path: Path) -> None:
    """Binary little-endian PLY: double x y z, float intensity, uchar colour and int station
    (the scanner position index) when present."""
    props = [("x", "f8"), ("y", "f8"), ("z", "f8")]
    with_station = len(cloud.station) and cloud.station.max(initial=-1) >= 0
    if with_station:
        props.append(("station", "i4"))
    if cloud.intensity is not None:
        props.append(("intensity", "f4"))
    if cloud.colour is not None:
        props += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
    records = np.zeros(len(cloud), np.dtype([(n, "<" + t) for n, t in props]))
    for i, axis in enumerate("xyz"):
        records[axis] = cloud.points[:, i]
    if cloud.intensity is not None:
        records["intensity"] = cloud.intensity
    if cloud.colour is not None:
        for i, c in enumerate(("red", "green", "blue")):
            records[c] = cloud.colour[:, i]
    if with_station:
        records["station"] = cloud.station
    names = {"f8": "double", "f4": "float", "u1": "uchar", "i4": "int"}
    header = "ply\nformat binary_little_endian 1.0\ncomment written by dronument\n"
    header += f"element vertex {len(cloud)}\n" + "".join(
        f"property {names[t]} {n}\n" for n, t in props
    )
    header += "end_header\n"
    with open(path, "wb") as out:
        out.write(header.encode("ascii"))
        out.write(records.tobytes())
