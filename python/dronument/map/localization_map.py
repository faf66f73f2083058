# SPDX-License-Identifier: BSD-3-Clause
"""The map the localizer flies with: an occupancy octree, the filtered survey cloud, the ground
plane and the metadata of how it was made, saved as one versioned file (``.dmap``)."""

from __future__ import annotations

import io
import json
import tempfile
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Union

import numpy as np
from numpy.typing import NDArray

from dronument.map.occupancy import OccupancyMap

FORMAT = "dronument-map"
VERSION = 1
PathLike = Union[str, Path]


@dataclass
class LocalizationMap:
    """A prepared map in the map frame (the survey frame minus `origin_shift_m`)."""

    octree: OccupancyMap
    points_m: NDArray[np.float64]  #: filtered, uniformly sampled survey points plus injected ground
    ground_mask: NDArray[np.bool_]  #: True for injected ground points
    ground_normal: NDArray[np.float64]  #: unit normal (up) of the floor plane normal . p = offset
    ground_offset_m: float
    granularity_m: float
    origin_shift_m: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    sources: list[dict[str, Any]] = field(default_factory=list)
    params: dict[str, Any] = field(default_factory=dict)
    stats: dict[str, Any] = field(default_factory=dict)

    def ground_z(self, x: float, y: float) -> float:
        """Floor height at (x, y) in the map frame."""
        n = self.ground_normal
        return float((self.ground_offset_m - n[0] * x - n[1] * y) / n[2])

    def metadata(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "version": VERSION,
            "granularity_m": self.granularity_m,
            "origin_shift_m": [float(v) for v in self.origin_shift_m],
            "ground_plane": {
                "normal": [float(v) for v in self.ground_normal],
                "offset_m": float(self.ground_offset_m),
            },
            "points": int(len(self.points_m)),
            "ground_points": int(self.ground_mask.sum()),
            "sources": self.sources,
            "params": self.params,
            "stats": self.stats,
        }

    def save(self, path: PathLike) -> Path:
        """Write the map as one zip file: meta.json, octree.ot, points.npy, ground_mask.npy.
        Written to a temporary file first and renamed, so a failure leaves nothing behind."""
        path = Path(path)
        if not path.parent.is_dir():
            raise FileNotFoundError(
                f"cannot save '{path}': the folder '{path.parent}' does not exist"
            )
        tmp = path.with_name(path.name + ".tmp")
        try:
            with tempfile.TemporaryDirectory() as scratch:
                octree_file = self.octree.save(Path(scratch) / "octree.ot")
                with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as z:
                    z.writestr("meta.json", json.dumps(self.metadata(), indent=2))
                    z.write(octree_file, "octree.ot")
                    z.writestr("points.npy", _npy(np.asarray(self.points_m, np.float64)))
                    z.writestr("ground_mask.npy", _npy(np.asarray(self.ground_mask, bool)))
            tmp.replace(path)
        finally:
            tmp.unlink(missing_ok=True)
        return path

    @classmethod
    def load(cls, path: PathLike) -> "LocalizationMap":
        """Read a ``.dmap`` file. Raises FileNotFoundError for a missing file and ValueError
        naming the file and the problem for anything else: not a zip, a member missing, damaged
        or larger than MEMBER_LIMITS, an array of the wrong shape or type, metadata that does not
        describe the arrays."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no map file at '{path}'")
        try:
            with zipfile.ZipFile(path) as z:
                members = _members(z, path)
                meta = _meta(_read_member(z, members["meta.json"], path), path)
                points = _read_npy(z, members["points.npy"], np.dtype("<f8"), 2, path)
                ground_mask = _read_npy(z, members["ground_mask.npy"], np.dtype("|b1"), 1, path)
                octree_bytes = _read_member(z, members["octree.ot"], path)
        except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, EOFError, zlib.error) as error:
            raise ValueError(f"'{path}' is not a readable dronument map (zip): {error}") from None
        except (NotImplementedError, RuntimeError) as error:  # compression method, encryption
            raise ValueError(f"'{path}' is not a readable dronument map: {error}") from None
        _check_arrays(points, ground_mask, meta, path)
        plane = meta["ground_plane"]
        return cls(
            octree=_octree(octree_bytes, path),
            points_m=points,
            ground_mask=ground_mask,
            ground_normal=np.asarray(plane["normal"], np.float64),
            ground_offset_m=float(plane["offset_m"]),
            granularity_m=float(meta["granularity_m"]),
            origin_shift_m=np.asarray(meta["origin_shift_m"], np.float64),
            sources=meta["sources"],
            params=meta["params"],
            stats=meta.get("stats", {}),
        )

    def to_bytes(self) -> bytes:
        """The map as the bytes of its ``.dmap`` file."""
        with tempfile.TemporaryDirectory() as scratch:
            return self.save(Path(scratch) / "map.dmap").read_bytes()

    @classmethod
    def from_bytes(cls, data: bytes) -> "LocalizationMap":
        """A map from the bytes of a ``.dmap`` file."""
        with tempfile.TemporaryDirectory() as scratch:
            path = Path(scratch) / "map.dmap"
            path.write_bytes(data)
            return cls.load(path)

    def __reduce__(self):
        # Pickled as its file: maps travel to worker processes (multiprocessing, Dask).
        return (LocalizationMap.from_bytes, (self.to_bytes(),))

    def __repr__(self) -> str:
        return (
            f"LocalizationMap(granularity_m={self.granularity_m}, points={len(self.points_m)}, "
            f"ground_points={int(self.ground_mask.sum())}, octree={self.octree!r})"
        )


#: The largest uncompressed size each member of a .dmap may declare, bytes.
MEMBER_LIMITS = {
    "meta.json": 16 << 20,
    "octree.ot": 2 << 30,
    "points.npy": 2 << 30,
    "ground_mask.npy": 1 << 30,
}
MAX_DEFLATE_RATIO = 1100  #: deflate cannot shrink data more than about 1032 : 1
_NPY_HEADER_BYTES = 65536  #: what is read of a .npy member to parse its header


def _members(z: zipfile.ZipFile, path: Path) -> dict[str, zipfile.ZipInfo]:
    """The four members of a map, each checked for its declared size before anything inflates."""
    infos = {info.filename: info for info in z.infolist()}
    missing = [name for name in MEMBER_LIMITS if name not in infos]
    if missing:
        raise ValueError(
            f"'{path}' is not a dronument map: it lacks {', '.join(missing)} (a map holds "
            f"{', '.join(MEMBER_LIMITS)})"
        )
    for name, limit in MEMBER_LIMITS.items():
        info = infos[name]
        if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
            raise ValueError(
                f"'{path}': member {name} uses zip compression method {info.compress_type}; "
                "maps are stored or deflated"
            )
        ratio = MAX_DEFLATE_RATIO if info.compress_type == zipfile.ZIP_DEFLATED else 1
        if info.file_size > limit or info.file_size > ratio * info.compress_size + 1024:
            raise ValueError(
                f"'{path}': member {name} declares {info.file_size} bytes uncompressed from "
                f"{info.compress_size} compressed (limit {limit} bytes, ratio {ratio}); the "
                "file is corrupt or not a map"
            )
    return infos


def _read_member(z: zipfile.ZipFile, info: zipfile.ZipInfo, path: Path) -> bytes:
    """A member's bytes, never more than it declares (a zip bomb stops at its declared size)."""
    with z.open(info) as member:
        data = member.read(info.file_size + 1)
    if len(data) != info.file_size:
        raise ValueError(
            f"'{path}': member {info.filename} holds {len(data)} bytes, it declares "
            f"{info.file_size}"
        )
    return data


def _meta(raw: bytes, path: Path) -> dict[str, Any]:
    """meta.json, checked for every field the map is built from."""
    try:
        meta = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as error:
        raise ValueError(f"'{path}': meta.json is not JSON: {error}") from None
    if not isinstance(meta, dict):
        raise ValueError(f"'{path}': meta.json must hold an object, not {type(meta).__name__}")
    if meta.get("format") != FORMAT:
        raise ValueError(f"'{path}' is not a dronument map (format {meta.get('format')!r})")
    if meta.get("version") != VERSION:
        raise ValueError(
            f"'{path}' is map format version {meta.get('version')!r}; this dronument reads "
            f"{VERSION}"
        )
    _number(meta, "granularity_m", path, positive=True)
    _vector(meta, "origin_shift_m", path)
    plane = meta.get("ground_plane")
    if not isinstance(plane, dict):
        raise ValueError(f"'{path}': meta.json has no ground_plane object")
    normal = _vector(plane, "normal", path)
    if not (abs(np.linalg.norm(normal) - 1.0) < 1e-6 and normal[2] > 1e-6):
        raise ValueError(
            f"'{path}': meta.json's ground_plane normal {normal.tolist()} is not a unit vector "
            "pointing up"
        )
    _number(plane, "offset_m", path)
    for key, kind in (("sources", list), ("params", dict), ("stats", dict)):
        if not isinstance(meta.get(key, kind()), kind):
            raise ValueError(f"'{path}': meta.json's {key} must be a {kind.__name__}")
    for key in ("sources", "params"):
        if key not in meta:
            raise ValueError(f"'{path}': meta.json has no {key}")
    return meta


def _number(obj: dict[str, Any], key: str, path: Path, positive: bool = False) -> float:
    value = obj.get(key)
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if not (number and abs(value) < 1e300):  # also NaN, inf and integers beyond any float
        raise ValueError(f"'{path}': meta.json's {key} must be a finite number, got {value!r}")
    if positive and value <= 0:
        raise ValueError(f"'{path}': meta.json's {key} must be positive, got {value!r}")
    return float(value)


def _vector(obj: dict[str, Any], key: str, path: Path) -> NDArray[np.float64]:
    value = obj.get(key)
    if not (isinstance(value, list) and len(value) == 3):
        raise ValueError(f"'{path}': meta.json's {key} must be 3 numbers, got {value!r:.60}")
    return np.array([_number({key: v}, key, path) for v in value])


def _read_npy(
    z: zipfile.ZipFile, info: zipfile.ZipInfo, dtype: np.dtype, ndim: int, path: Path
) -> np.ndarray:
    """An array member, its .npy header checked against the member's size before reading."""
    name = info.filename
    with z.open(info) as member:
        head = member.read(min(info.file_size, _NPY_HEADER_BYTES))
    stream = io.BytesIO(head)
    try:
        version = np.lib.format.read_magic(stream)
        reader = (
            np.lib.format.read_array_header_1_0
            if version == (1, 0)
            else np.lib.format.read_array_header_2_0
        )
        shape, fortran, stored = reader(stream, max_header_size=_NPY_HEADER_BYTES)
    except (MemoryError, KeyboardInterrupt):
        raise
    except Exception as error:  # NumPy's header parser tokenizes and evaluates the header text
        raise ValueError(
            f"'{path}': member {name} is not a .npy array: {type(error).__name__}: {error}"
        ) from None
    width = (3,) if ndim == 2 else ()
    expected = f"{dtype} of shape (N{', 3' if ndim == 2 else ''})"
    if stored != dtype or fortran or len(shape) != ndim or tuple(shape[1:]) != width:
        raise ValueError(
            f"'{path}': member {name} holds a {stored} array of shape {shape}"
            f"{' (Fortran order)' if fortran else ''}; expected {expected}"
        )
    offset = stream.tell()
    if shape[0] * dtype.itemsize * max(1, int(np.prod(width))) != info.file_size - offset:
        raise ValueError(
            f"'{path}': member {name} declares shape {shape} but holds {info.file_size - offset} "
            "bytes of data"
        )
    raw = _read_member(z, info, path)
    return np.frombuffer(raw, dtype=dtype, offset=offset).reshape(shape).copy()


def _check_arrays(
    points: np.ndarray, ground_mask: np.ndarray, meta: dict[str, Any], path: Path
) -> None:
    if len(points) != len(ground_mask):
        raise ValueError(
            f"'{path}': {len(points)} points but {len(ground_mask)} ground-mask entries"
        )
    if meta.get("points", len(points)) != len(points):
        raise ValueError(
            f"'{path}': meta.json says {meta.get('points')!r} points, points.npy holds "
            f"{len(points)}"
        )
    if not np.isfinite(points).all():
        row = int(np.flatnonzero(~np.isfinite(points).all(axis=1))[0])
        raise ValueError(f"'{path}': points.npy has a non-finite point (row {row})")


def _octree(data: bytes, path: Path) -> OccupancyMap:
    """The octree member, through the checked OctoMap reader."""
    with tempfile.TemporaryDirectory() as scratch:
        octree_path = Path(scratch) / "octree.ot"
        octree_path.write_bytes(data)
        try:
            return OccupancyMap.load(octree_path)
        except ValueError as error:
            message = str(error).replace(str(octree_path), f"{path} (member octree.ot)")
            raise ValueError(message) from None


def _npy(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, array, allow_pickle=False)
    return buffer.getvalue()


def octree_of(map_: Union[LocalizationMap, OccupancyMap]) -> OccupancyMap:
    """The occupancy octree of a prepared map (or the octree itself)."""
    if isinstance(map_, LocalizationMap):
        return map_.octree
    if isinstance(map_, OccupancyMap):
        return map_
    raise TypeError(f"map must be a LocalizationMap or an OccupancyMap, got {type(map_).__name__}")
