# SPDX-License-Identifier: BSD-3-Clause
"""OctoMap files (``.bt``, ``.ot``): read into the compiled occupancy octree, or as the cloud of
their occupied voxel centres.

A file is checked here before OctoMap's reader sees it, since that reader trusts its input (an
unbounded node stream recurses until the stack runs out): the header must be the plain layout
OctoMap writes (``id``, ``size``, ``res``, each with exactly one value, then ``data``), and the
node stream must end inside the file, stay within OctoMap's 16 levels and hold exactly ``size``
nodes.
"""

from __future__ import annotations

import math
import re
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Union

import numpy as np

from dronument import _core
from dronument.io.cloud import Cloud

PathLike = Union[str, Path]

TREE_DEPTH = 16  #: OctoMap's fixed depth: leaves at depth 16 are the finest voxels
MAX_HEADER_LINES = 100  #: a header longer than this is refused
MAX_VOXEL_CENTRES = 20_000_000  #: the largest cloud :func:`read` expands a tree into
MAGIC = {".bt": b"# Octomap OcTree binary file", ".ot": b"# Octomap OcTree file"}
_UNSIGNED = re.compile(rb"[0-9]{1,20}")
_DECIMAL = re.compile(rb"[0-9]*\.?[0-9]+([eE][-+]?[0-9]{1,3})?")


@dataclass(frozen=True)
class OctreeLayout:
    """What the checks learnt of a file: its header and node stream."""

    tree_id: str
    resolution_m: float
    nodes: int  #: nodes in the stream (the header's ``size``)
    occupied_voxels: int  #: finest voxels inside occupied leaves (the cloud :func:`read` gives)


def _byte_table(code_of_interest: tuple[int, ...]) -> list[int]:
    """For each byte of a .bt stream: how many of its four 2-bit child codes are in the tuple."""
    return [sum(((b >> (2 * i)) & 3) in code_of_interest for i in range(4)) for b in range(256)]


# .bt child codes (2 bits per child, low bits first): 1 free leaf, 2 occupied leaf, 3 inner node.
_BT_INNER = _byte_table((3,))
_BT_CHILDREN = _byte_table((1, 2, 3))
_BT_OCCUPIED = _byte_table((2,))
_POPCOUNT = [bin(b).count("1") for b in range(256)]


def _header(data: bytes, suffix: str, path: Path) -> tuple[str, float, int, int]:
    """(id, resolution, size, offset of the node stream) of an OctoMap header."""
    magic = MAGIC[suffix]
    if not data.startswith(magic):
        raise ValueError(
            f"'{path}' is not an OctoMap file: its first line must start with '{magic.decode()}'"
        )
    pos = data.find(b"\n") + 1 if b"\n" in data else len(data)
    values: dict[bytes, bytes] = {}
    for _ in range(MAX_HEADER_LINES):
        end = data.find(b"\n", pos)
        if end < 0:
            raise ValueError(f"'{path}' has no 'data' line: the header is truncated or corrupt")
        line, pos = data[pos:end], end + 1
        words = line.split()
        if not words or words[0].startswith(b"#"):
            continue
        key = words[0]
        if key == b"data" and len(words) == 1:
            return _header_values(values, path) + (pos,)
        if key not in (b"id", b"size", b"res"):
            raise ValueError(
                f"'{path}': unexpected header line '{_quote(line)}' "
                "(an OctoMap header holds id, size, res and data lines)"
            )
        if len(words) != 2:
            raise ValueError(
                f"'{path}': the header line '{key.decode()}' must hold exactly one value, "
                f"it holds {len(words) - 1}"
            )
        if key in values:
            raise ValueError(f"'{path}': the header gives '{key.decode()}' twice")
        values[key] = words[1]
    raise ValueError(f"'{path}' has no 'data' line in its first {MAX_HEADER_LINES} header lines")


def _header_values(values: dict[bytes, bytes], path: Path) -> tuple[str, float, int]:
    missing = [k.decode() for k in (b"id", b"size", b"res") if k not in values]
    if missing:
        raise ValueError(f"'{path}': the header has no {', '.join(missing)} line")
    tree_id = values[b"id"].decode("latin-1")
    if tree_id != "OcTree":
        raise ValueError(
            f"'{path}' holds an octree of type '{_quote(values[b'id'])}'; only OcTree "
            "(occupancy) files are supported"
        )
    if not _UNSIGNED.fullmatch(values[b"size"]):
        raise ValueError(
            f"'{path}': the header's size '{_quote(values[b'size'])}' is not a node count"
        )
    res = float(values[b"res"]) if _DECIMAL.fullmatch(values[b"res"]) else math.nan
    if not (0.0 < res < 1e6):
        raise ValueError(
            f"'{path}': the header's res '{_quote(values[b'res'])}' is not a positive "
            "resolution in metres"
        )
    return tree_id, res, int(values[b"size"])


def _quote(raw: bytes) -> str:
    return raw[:40].decode("latin-1").strip()


def _leaf_done(pending: list[int]) -> bool:
    """One node read where no children open: count it off its level, close the levels it
    completes; True once the whole tree is read."""
    while pending:
        pending[-1] -= 1
        if pending[-1]:
            return False
        pending.pop()
    return True


def _walk_binary(data: bytes, pos: int, path: Path) -> tuple[int, int]:
    """(nodes, occupied finest voxels) of a .bt node stream: two bytes per inner node, in
    depth-first order, each child's 2-bit code saying free leaf, occupied leaf or inner node."""
    nodes, occupied = 1, 0
    pending: list[int] = []  # inner children still to read, per open level (its depth)
    size = len(data)
    while True:
        if pos + 2 > size:
            raise ValueError(f"'{path}' is truncated or corrupt: its node stream ends early")
        lo, hi = data[pos], data[pos + 1]
        pos += 2
        inner = _BT_INNER[lo] + _BT_INNER[hi]
        nodes += _BT_CHILDREN[lo] + _BT_CHILDREN[hi]
        depth = len(pending)
        occupied += (_BT_OCCUPIED[lo] + _BT_OCCUPIED[hi]) << (3 * (TREE_DEPTH - depth - 1))
        if inner:
            if depth + 1 >= TREE_DEPTH:
                raise ValueError(
                    f"'{path}' is corrupt: its node stream goes deeper than OctoMap's "
                    f"{TREE_DEPTH} levels"
                )
            pending.append(inner)
            continue
        if _leaf_done(pending):
            return nodes, occupied


def _walk_full(data: bytes, pos: int, path: Path) -> tuple[int, int]:
    """(nodes, occupied finest voxels) of a .ot node stream: per node a float log-odds and a
    byte of child flags, in depth-first order."""
    nodes, occupied = 0, 0
    pending: list[int] = []  # children still to read, per open level (its depth)
    size = len(data)
    while True:
        if pos + 5 > size:
            raise ValueError(f"'{path}' is truncated or corrupt: its node stream ends early")
        children = data[pos + 4]
        nodes += 1
        depth = len(pending)
        if children:
            if depth >= TREE_DEPTH:
                raise ValueError(
                    f"'{path}' is corrupt: its node stream goes deeper than OctoMap's "
                    f"{TREE_DEPTH} levels"
                )
            pending.append(_POPCOUNT[children])
            pos += 5
            continue
        (log_odds,) = struct.unpack_from("<f", data, pos)
        pos += 5
        if not math.isfinite(log_odds):
            raise ValueError(f"'{path}' is corrupt: a leaf has the log-odds {log_odds}")
        if log_odds >= 0.0:  # OctoMap's default occupancy threshold, probability 0.5
            occupied += 1 << (3 * (TREE_DEPTH - depth))
        if _leaf_done(pending):
            return nodes, occupied


def check_octree_file(path: PathLike) -> OctreeLayout:
    """Check an OctoMap file without building the tree: FileNotFoundError for a missing file,
    ValueError naming the problem for a header or node stream OctoMap cannot read safely."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no octree file at '{path}'")
    suffix = path.suffix.lower()
    if suffix not in MAGIC:
        raise ValueError(f"'{path}' is not an OctoMap file: expected the extension .bt or .ot")
    data = path.read_bytes()
    if not data:
        raise ValueError(f"octree file '{path}' is empty")
    tree_id, res, size, pos = _header(data, suffix, path)
    if size > 4 * (len(data) - pos) + 1:  # a .bt node of 2 bytes announces at most 8 children
        raise ValueError(
            f"'{path}' is truncated or corrupt: its header declares {size} nodes, more than "
            f"{len(data) - pos} bytes of node stream can hold"
        )
    nodes, occupied = (0, 0)
    if size:
        walk = _walk_binary if suffix == ".bt" else _walk_full
        nodes, occupied = walk(data, pos, path)
    if nodes != size:
        raise ValueError(
            f"'{path}' is corrupt: its header declares {size} nodes, its node stream holds {nodes}"
        )
    return OctreeLayout(tree_id, res, nodes, occupied)


def read_octree(path: PathLike) -> _core.OccupancyMap:
    """The octree of an OctoMap file. Raises FileNotFoundError for a missing file and ValueError
    for one that is truncated, corrupt or not an occupancy octree."""
    path = Path(path)
    check_octree_file(path)
    try:
        return _core.OccupancyMap.load(str(path))
    except (RuntimeError, MemoryError) as error:
        raise ValueError(f"'{path}' cannot be read as an octree: {error}") from None


def read(path: Path) -> Cloud:
    """The occupied voxel centres of an OctoMap file as a cloud (at most MAX_VOXEL_CENTRES)."""
    layout = check_octree_file(path)
    if layout.occupied_voxels > MAX_VOXEL_CENTRES:
        raise ValueError(
            f"'{path}': its occupied leaves hold {layout.occupied_voxels} finest voxels, more "
            f"than the {MAX_VOXEL_CENTRES} centres a cloud is read into (large pruned leaves); "
            "hint: load it with OccupancyMap.load instead"
        )
    return Cloud(points=np.asarray(read_octree(path).occupied_voxel_centers()), source=str(path))
