# SPDX-License-Identifier: BSD-3-Clause
"""LAS and LAZ clouds through laspy (LAZ through its lazrs backend).

The public header block is checked here before laspy reads the file, so that its counts cannot
make laspy allocate or loop beyond what the file holds: the point data must start inside the
file after the header and its variable-length records, the points of a LAS file must fit in it,
and a LAZ file may declare at most LAZ_MAX_POINTS_PER_BYTE points per byte of point data, needs a
laszip record whose items make up the point record and a chunk table inside the file. LAZ is
decompressed by lazrs' sequential decompressor: the parallel one sizes its buffers from the
chunk table's entries, which a damaged file can make terabytes large (the process aborts).
"""

from __future__ import annotations

import signal
import struct
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import BinaryIO, Optional

import numpy as np

from dronument.io.cloud import Cloud

HEADER_MIN_BYTES = 227  #: the public header block of LAS 1.0 - 1.2
VLR_HEADER_BYTES = 54
EVLR_HEADER_BYTES = 60
#: LAZ compresses a run of identical points to about 75 points per byte; more is a corrupt count.
LAZ_MAX_POINTS_PER_BYTE = 200


LAZ_CHILD_SLACK_BYTES = 512 << 20  #: memory for laspy's own work in the child
LAZ_CHILD_TIMEOUT_S = 600
LASZIP_USER_ID = b"laszip encoded"
LASZIP_RECORD_ID = 22204


def _check_header(f: BinaryIO, size: int, path: Path) -> tuple[int, int, bool]:
    """Check the counts and offsets of a LAS/LAZ file against its size: the public header
    block, the variable-length records before the point data, the extended ones after it and,
    for LAZ, the laszip record and the chunk table. Returns the point count, the point record
    length and whether the points are LAZ of layered compression."""
    raw = f.read(375)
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
    laszip = _check_vlrs(f, header_size, point_offset, vlrs, path)
    count = legacy_count
    if (major, minor) == (1, 4) and header_size >= 375 and len(raw) >= 255:
        evlr_start, evlrs, count_64 = struct.unpack_from("<QIQ", raw, 235)
        count = count_64 or legacy_count
        if evlrs:
            _check_evlrs(f, evlr_start, evlrs, size, path)
    data_bytes = size - point_offset
    compressed = bool(point_format & 0xC0) or path.suffix.lower() == ".laz"
    if compressed:
        if count > LAZ_MAX_POINTS_PER_BYTE * data_bytes:
            raise ValueError(
                f"'{path}' is not a readable LAZ file: {count} points declared for {data_bytes} "
                f"bytes of compressed point data (at most {LAZ_MAX_POINTS_PER_BYTE} per byte)"
            )
        if laszip is None:
            raise ValueError(f"'{path}' is compressed but has no laszip record")
        layered = _check_laszip(laszip, record_length, f, point_offset, size, path)
        return count, record_length, layered
    if count * record_length > data_bytes:
        raise ValueError(
            f"'{path}' is truncated: {count} points of {record_length} bytes declared, "
            f"{data_bytes} bytes of point data"
        )
    return count, record_length, False


def _check_vlrs(f: BinaryIO, start: int, end: int, count: int, path: Path) -> Optional[bytes]:
    """Walk the variable-length records between the header and the point data; returns the
    laszip record's data if there is one."""
    pos, laszip = start, None
    for i in range(count):
        f.seek(pos)
        head = f.read(VLR_HEADER_BYTES)
        length = struct.unpack_from("<H", head, 20)[0] if len(head) == VLR_HEADER_BYTES else 0
        if len(head) < VLR_HEADER_BYTES or pos + VLR_HEADER_BYTES + length > end:
            raise ValueError(
                f"'{path}' is not a readable LAS/LAZ file: variable-length record {i} of "
                f"{count} runs past the start of the point data (byte {end})"
            )
        if head[2:18].rstrip(b"\0") == LASZIP_USER_ID and head[18:20] == b"\xbc\x56":
            laszip = f.read(length)
        pos += VLR_HEADER_BYTES + length
    return laszip


def _check_evlrs(f: BinaryIO, pos: int, count: int, size: int, path: Path) -> None:
    """Walk the extended variable-length records after the point data."""
    for i in range(count):
        head = b""
        if pos + EVLR_HEADER_BYTES <= size:
            f.seek(pos)
            head = f.read(EVLR_HEADER_BYTES)
        length = struct.unpack_from("<Q", head, 20)[0] if len(head) == EVLR_HEADER_BYTES else 0
        if len(head) < EVLR_HEADER_BYTES or pos + EVLR_HEADER_BYTES + length > size:
            raise ValueError(
                f"'{path}' is not a readable LAS/LAZ file: extended variable-length record {i} "
                f"of {count} at byte {pos} runs past the end of the file ({size} bytes)"
            )
        pos += EVLR_HEADER_BYTES + length


def _check_laszip(
    record: bytes, record_length: int, f: BinaryIO, point_offset: int, size: int, path: Path
) -> bool:
    """The laszip record (compressor, chunk size, items) and the chunk table it points to; True
    for layered compression (compressor 3)."""
    bad = f"'{path}' is not a readable LAZ file: its laszip record"
    if len(record) < 34:
        raise ValueError(f"{bad} is {len(record)} bytes long")
    compressor, _, _, _, _, _, chunk_size = struct.unpack_from("<HHBBHII", record, 0)
    (items,) = struct.unpack_from("<H", record, 32)
    if len(record) != 34 + 6 * items or items == 0:
        raise ValueError(f"{bad} declares {items} items in {len(record)} bytes")
    sizes = [struct.unpack_from("<HHH", record, 34 + 6 * i) for i in range(items)]
    if compressor not in (1, 2, 3) or chunk_size == 0:
        raise ValueError(f"{bad} has compressor {compressor} and chunk size {chunk_size}")
    if sum(item_size for _, item_size, _ in sizes) != record_length:
        raise ValueError(
            f"{bad}'s items do not add up to the point record of {record_length} bytes"
        )
    f.seek(point_offset)
    head = f.read(8)
    if len(head) < 8:
        raise ValueError(f"'{path}' is truncated: no LAZ chunk table offset")
    (table,) = struct.unpack("<q", head)
    if compressor == 1:  # point-wise compression: no chunks, no chunk table
        return False
    if table == -1 and size >= 8:  # written while streaming: the offset ends the file
        f.seek(size - 8)
        (table,) = struct.unpack("<q", f.read(8))
    entry = b""
    if point_offset + 8 <= table <= size - 8:
        f.seek(table)
        entry = f.read(8)
    if len(entry) < 8:
        raise ValueError(
            f"'{path}' is not a readable LAZ file: its chunk table at {table} is not in the file"
        )
    _, chunks = struct.unpack("<II", entry)
    if chunks > size - point_offset:
        raise ValueError(
            f"'{path}' is not a readable LAZ file: {chunks} chunks in {size - point_offset} bytes"
        )
    return compressor == 3


def _arrays(path: Path) -> dict[str, np.ndarray]:
    """x y z (N x 3), intensity and rgb (N x 3) where the point format has them, through laspy."""
    import laspy

    try:
        las = laspy.read(str(path), laz_backend=laspy.LazBackend.Lazrs)  # see _check_header
        out = {"points": np.stack([np.asarray(las.x), np.asarray(las.y), np.asarray(las.z)], 1)}
        names = set(las.point_format.dimension_names)
        if "intensity" in names:
            out["intensity"] = np.asarray(las.intensity, np.float32)
        if {"red", "green", "blue"} <= names:
            out["rgb"] = np.stack([np.asarray(las[c]) for c in ("red", "green", "blue")], 1)
    except (MemoryError, KeyboardInterrupt, SystemExit):
        raise
    except BaseException as error:  # laspy raises many types; lazrs panics (BaseException)
        raise ValueError(
            f"'{path}' is not a readable LAS/LAZ file: {type(error).__name__}: {error}"
        ) from None
    return out


def _vm_bytes() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmSize:"):
            return int(line.split()[1]) * 1024
    return 0


def _child_main() -> None:
    """In a child process: read argv[1] into the .npz argv[2] under an address-space limit of
    argv[3] bytes above what the imports hold; a readable error on stderr and exit 2 if not."""
    import resource

    path, out, extra = Path(sys.argv[1]), sys.argv[2], int(sys.argv[3])
    import laspy  # noqa: F401  (before the limit)

    limit = _vm_bytes() + extra
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    try:
        np.savez(out, **_arrays(path))
    except (ValueError, MemoryError) as error:
        sys.stderr.write(f"{type(error).__name__}: {error}")
        sys.exit(2)


def _arrays_in_child(path: Path, point_bytes: int) -> dict[str, np.ndarray]:
    """_arrays in a child process: lazrs' layered decompressor (point formats 6 - 10) sizes its
    buffers from the layer sizes each chunk states and aborts the process when one cannot be
    allocated, so it runs under a memory limit of a few times the points' own size."""
    with tempfile.TemporaryDirectory(prefix="dronument-laz-") as scratch:
        out = Path(scratch) / "points.npz"
        extra = 6 * point_bytes + LAZ_CHILD_SLACK_BYTES
        code = "from dronument.io.las import _child_main; _child_main()"
        try:
            done = subprocess.run(
                [sys.executable, "-c", code, str(path), str(out), str(extra)],
                capture_output=True,
                text=True,
                timeout=LAZ_CHILD_TIMEOUT_S,
            )
        except subprocess.TimeoutExpired:
            raise ValueError(
                f"'{path}': decompressing its points took over {LAZ_CHILD_TIMEOUT_S} s"
            ) from None
        if done.returncode != 0:
            said = done.stderr.strip().splitlines()[-1:] or [f"exit status {done.returncode}"]
            if done.returncode < 0:
                said = [f"the decompressor died ({signal.Signals(-done.returncode).name})"]
            raise ValueError(f"'{path}' is not a readable LAZ file: {said[0][:300]}")
        with np.load(out, allow_pickle=False) as arrays:
            return {name: arrays[name] for name in arrays.files}


def read(path: Path) -> Cloud:
    try:
        import laspy  # noqa: F401
    except ImportError as error:  # pragma: no cover - laspy is a dependency
        raise ImportError("reading LAS/LAZ needs laspy: pip install 'laspy[lazrs]'") from error
    with open(path, "rb") as f:
        count, record_length, layered = _check_header(f, path.stat().st_size, path)
    arrays = _arrays_in_child(path, count * record_length) if layered else _arrays(path)
    colour, rgb = None, arrays.get("rgb")
    if rgb is not None:
        colour = (rgb >> 8).astype(np.uint8) if rgb.max(initial=0) > 255 else rgb.astype(np.uint8)
    return Cloud(
        points=arrays["points"].astype(np.float64),
        intensity=arrays.get("intensity"),
        colour=colour,
        source=str(path),
    )
