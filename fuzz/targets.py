# SPDX-License-Identifier: BSD-3-Clause
"""The fuzz targets: for each, the file suffix of its inputs and the reader an input is given to.

An input is one file's bytes; `run(target, data, folder)` writes it into `folder` under the
target's suffix and calls the reader. The outcome a reader may have on any input: it returns, or
it raises ValueError, FileNotFoundError or TypeError with the file's name in the message.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Optional

import bindings

HERE = Path(__file__).resolve().parent
CORPUS = HERE / "corpus"
REGRESSIONS = HERE / "regressions"
CLEAN = (ValueError, FileNotFoundError, TypeError)
BAG2_METADATA = CORPUS / "bag2_metadata.yaml"


@dataclass(frozen=True)
class Target:
    suffix: str
    read: Callable[[Path], Any]
    kind: str  #: "text" (a text header the header-field edits aim at), "binary" or "zip"
    #: what a clean error names: the input file (None), or one of these arguments (bindings)
    names: Optional[tuple[str, ...]] = None


def _cloud(path: Path) -> Any:
    from dronument.io import read_cloud

    return read_cloud(path)


def _dmap(path: Path) -> Any:
    from dronument.map import LocalizationMap

    return LocalizationMap.load(path)


def _tum(path: Path) -> Any:
    from dronument.io import read_tum

    return read_tum(path)


def _kitti(path: Path) -> Any:
    from dronument.io import read_kitti

    return read_kitti(path)


def _carmen(path: Path) -> Any:
    from dronument.io.carmen import read_carmen

    return read_carmen(path)


def _bag(path: Path) -> Any:
    from dronument.io import read_flight

    return read_flight(path, require=())


TARGETS: dict[str, Target] = {
    "ply_binary": Target(".ply", _cloud, "text"),
    "ply_ascii": Target(".ply", _cloud, "text"),
    "pcd_ascii": Target(".pcd", _cloud, "text"),
    "pcd_binary": Target(".pcd", _cloud, "text"),
    "pcd_compressed": Target(".pcd", _cloud, "text"),
    "xyz": Target(".xyz", _cloud, "text"),
    "las": Target(".las", _cloud, "binary"),
    "laz": Target(".laz", _cloud, "binary"),
    "e57": Target(".e57", _cloud, "binary"),
    "bt": Target(".bt", _cloud, "text"),
    "ot": Target(".ot", _cloud, "text"),
    "dmap": Target(".dmap", _dmap, "zip"),
    "tum": Target(".tum", _tum, "text"),
    "kitti": Target(".txt", _kitti, "text"),
    "carmen": Target(".log", _carmen, "text"),
    "bag1": Target(".bag", _bag, "binary"),
    "bag2": Target(".mcap", _bag, "binary"),
}


def _binding(call: Callable[[bindings.Fuzzed], None]) -> Callable[[Path], Any]:
    return lambda path: call(bindings.Fuzzed(path.read_bytes()))


for _name, (_call, _names) in bindings.TARGETS.items():
    TARGETS[_name] = Target(".bin", _binding(_call), "binary", _names)


def input_path(target: str, data: bytes, folder: Path) -> Path:
    """Write an input where its reader expects it: a file, or for ROS 2 bags (`bag2`) the MCAP
    file of a bag folder beside the corpus' metadata.yaml. Returns what the reader is given."""
    spec = TARGETS[target]
    if target == "bag2":
        bag = folder / "bag"
        bag.mkdir(parents=True, exist_ok=True)
        (bag / "metadata.yaml").write_bytes(BAG2_METADATA.read_bytes())
        (bag / "bag.mcap").write_bytes(data)
        return bag
    path = folder / f"input{spec.suffix}"
    path.write_bytes(data)
    return path


def run(target: str, data: bytes, folder: Path) -> None:
    """Give one input to the target's reader (exceptions propagate)."""
    path = input_path(target, data, folder)
    TARGETS[target].read(path)


def verdict(error: BaseException, path_name: str, target: str = "") -> str:
    """'clean' for an error a user can act on (it names the file, or for a binding target one
    of its arguments), else 'memory' or 'unclean'."""
    if isinstance(error, MemoryError) or "bad_alloc" in str(error):
        return "memory"
    names = TARGETS[target].names if target in TARGETS else None
    named = path_name in str(error) if names is None else any(n in str(error) for n in names)
    if type(error) in CLEAN and named:
        return "clean"
    return "unclean"


def bag_folder_template(folder: Path) -> Path:
    """A ROS 2 bag folder `folder/bag` (metadata.yaml, bag.mcap) of a tiny flight."""
    import numpy as np
    from dronument.io import Flight, write_flight

    two = np.array([0.0, 0.1])
    flight = Flight(
        scan_stamp_s=two,
        scan_range_m=np.full((2, 6), 2.0, np.float32),
        scan_angle_min_rad=-1.0,
        scan_angle_increment_rad=0.4,
        scan_time_increment_s=1e-4,
        range_down_stamp_s=two,
        range_down_m=np.ones(2, np.float32),
        range_up_stamp_s=two,
        range_up_m=np.ones(2, np.float32),
        imu=[{"stamp_s": two, "gyro_rps": np.zeros((2, 3)), "accel_mps2": np.zeros((2, 3))}],
        depth_stamp_s=np.zeros(0),
        depth_m=np.zeros((0, 0), np.float32),
        depth_shape=(0, 0),
        truth_stamp_s=two,
        truth_p_world=np.zeros((2, 3)),
        truth_v_world=np.zeros((2, 3)),
        truth_q_world_body=np.tile([0.0, 0.0, 0.0, 1.0], (2, 1)),
        truth_omega_body=np.zeros((2, 3)),
        meta={"simulated": True},
    )
    return write_flight(flight, folder / "bag")
