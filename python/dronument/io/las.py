# SPDX-License-Identifier: BSD-3-Clause
"""LAS and LAZ clouds through laspy (LAZ through its lazrs backend).

The public header block is checked here before laspy reads the file, so that its counts cannot
make laspy allocate or loop beyond what the file holds: the point data must start inside the
file after the header and its variable-length records, the points of a LAS file must fit in it,
and a LAZ file may declare at most LAZ_MAX_POINTS_PER_BYTE points per byte of point data.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from dronument.io.cloud import Cloud

HEADER_MIN_BYTES = 227  #: the public header block of LAS 1.0 - 1.2
VLR_HEADER_BYTES = 54
EVLR_HEADER_BYTES = 60
#: LAZ compresses a run of identical points to about 75 points per byte; more is a corrupt count.
LAZ_MAX_POINTS_PER_BYTE = 200


def _check_header(raw: bytes, size: int, path: Path) -> None:
    """Check the counts and offsets of a LAS/LAZ public header block (`raw`, its first bytes)
    against the file's size."""
    if len(raw) < HEADER_MIN_BYTES or not raw.startswith(b"LASF"):
        raise ValueError(
            f"'{path}' is not a readable LAS/LAZ file: no LASF header block ({size} bytes)"
        )
    major, minor = raw[24], raw[25]
    header_size, point_offset, vlrs = struct.unpack_from("<HII", raw, 94)
    point_format, record_length, legacy_count = struct.unpack_from("<BHI", raw, 104)
    if (major, minor) not in {(1, m) for m in range(5)}:
        raise ValueError(f"'{path}' is not a readable LAS/LAZ file: LAS version {major}.{minor}")
    if not HEADER_MIN_BYTES <= header_size <= point_offset <= size:
        raise ValueError(
            f"'{path}' is not a readable LAS/LAZ file: header of {header_size} bytes, point data "
            f"at byte {point_offset}, file of {size} bytes"
        )
    if vlrs * VLR_HEADER_BYTES > point_offset - header_size:
        raise ValueError(
            f"'{path}' is not a readable LAS/LAZ file: {vlrs} variable-length records cannot "
            f"fit in the {point_offset - header_size} bytes before the point data"
        )
    count = legacy_count
    if (major, minor) == (1, 4) and header_size >= 375 and len(raw) >= 255:
        evlr_start, evlrs, count_64 = struct.unpack_from("<QIQ", raw, 235)
        count = count_64 or legacy_count
        if evlrs and evlr_start + evlrs * EVLR_HEADER_BYTES > size:
            raise ValueError(
                f"'{path}' is not a readable LAS/LAZ file: {evlrs} extended variable-length "
                f"records at byte {evlr_start} run past the end of the file ({size} bytes)"
            )
    data_bytes = size - point_offset
    compressed = bool(point_format & 0xC0) or path.suffix.lower() == ".laz"
    if compressed and count > LAZ_MAX_POINTS_PER_BYTE * data_bytes:
        raise ValueError(
            f"'{path}' is not a readable LAZ file: {count} points declared for {data_bytes} bytes "
            f"of compressed point data (at most {LAZ_MAX_POINTS_PER_BYTE} per byte)"
        )
    if not compressed and count * record_length > data_bytes:
        raise ValueError(
            f"'{path}' is truncated: {count} points of {record_length} bytes declared, "
            f"{data_bytes} bytes of point data"
        )


def read(path: Path) -> Cloud:
    try:
        import laspy
    except ImportError as error:  # pragma: no cover - laspy is a dependency
        raise ImportError("reading LAS/LAZ needs laspy: pip install 'laspy[lazrs]'") from error
    with open(path, "rb") as f:
        _check_header(f.read(375), path.stat().st_size, path)
    try:
        las = laspy.read(str(path))
        points = np.stack([np.asarray(las.x), np.asarray(las.y), np.asarray(las.z)], axis=1)
        names = set(las.point_format.dimension_names)
        intensity = np.asarray(las.intensity, np.float32) if "intensity" in names else None
        rgb = None
        if {"red", "green", "blue"} <= names:
            rgb = np.stack([np.asarray(las.red), np.asarray(las.green), np.asarray(las.blue)], 1)
    except MemoryError:
        raise
    except Exception as error:  # laspy and lazrs raise many types for a damaged file
        raise ValueError(f"'{path}' is not a readable LAS/LAZ file: {error}") from None
    colour = None
    if rgb is not None:
        colour = (rgb >> 8).astype(np.uint8) if rgb.max(initial=0) > 255 else rgb.astype(np.uint8)
    return Cloud(
        points=points.astype(np.float64), intensity=intensity, colour=colour, source=str(path)
    )
