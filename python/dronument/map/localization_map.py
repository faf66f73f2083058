# SPDX-License-Identifier: BSD-3-Clause
"""The map the localizer flies with: an occupancy octree, the filtered survey cloud, the ground
plane and the metadata of how it was made, saved as one versioned file (``.dmap``)."""

from __future__ import annotations

import io
import json
import tempfile
import zipfile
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
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no map file at '{path}'")
        try:
            with zipfile.ZipFile(path) as z:
                meta = json.loads(z.read("meta.json"))
                if meta.get("format") != FORMAT:
                    raise ValueError(
                        f"'{path}' is not a dronument map (format {meta.get('format')!r})"
                    )
                if meta.get("version") != VERSION:
                    raise ValueError(
                        f"'{path}' is map format version {meta.get('version')}; this dronument "
                        f"reads {VERSION}"
                    )
                points = np.load(io.BytesIO(z.read("points.npy")), allow_pickle=False)
                ground_mask = np.load(io.BytesIO(z.read("ground_mask.npy")), allow_pickle=False)
                with tempfile.TemporaryDirectory() as scratch:
                    octree_path = Path(scratch) / "octree.ot"
                    octree_path.write_bytes(z.read("octree.ot"))
                    octree = OccupancyMap.load(octree_path)
        except (zipfile.BadZipFile, KeyError, json.JSONDecodeError, EOFError) as error:
            raise ValueError(f"'{path}' is not a readable dronument map: {error}") from None
        plane = meta["ground_plane"]
        return cls(
            octree=octree,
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
