# SPDX-License-Identifier: BSD-3-Clause
"""Crafted files of the kinds a fuzzer finds: each reader refuses them with a ValueError naming
the file and the problem, before anything is allocated from a count the file states."""

from __future__ import annotations

import io
import json
import struct
import zipfile
from pathlib import Path

import numpy as np
import pytest
from dronument.io import read_cloud, read_flight
from dronument.map import LocalizationMap, OccupancyMap

BT_HEADER = b"# Octomap OcTree binary file\nid OcTree\n"


@pytest.fixture(scope="module")
def dmap_bytes(tmp_path_factory) -> bytes:
    points = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.5]])
    lmap = LocalizationMap(
        octree=OccupancyMap.from_points(points, resolution_m=0.2),
        points_m=points,
        ground_mask=np.array([True, False, False]),
        ground_normal=np.array([0.0, 0.0, 1.0]),
        ground_offset_m=0.0,
        granularity_m=0.2,
    )
    return lmap.save(tmp_path_factory.mktemp("dmap") / "m.dmap").read_bytes()


def _rezip(original: bytes, replace: dict[str, bytes], drop: tuple[str, ...] = ()) -> bytes:
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(original)) as src, zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            if info.filename in drop:
                continue
            data = replace.get(info.filename, src.read(info))
            dst.writestr(info.filename, data, compress_type=zipfile.ZIP_DEFLATED)
    return out.getvalue()


def _npy(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, array)
    return buffer.getvalue()


def _load(tmp_path: Path, data: bytes) -> LocalizationMap:
    path = tmp_path / "crafted.dmap"
    path.write_bytes(data)
    return LocalizationMap.load(path)


def test_crafted_map_files(dmap_bytes, tmp_path):
    assert len(_load(tmp_path, dmap_bytes).points_m) == 3
    meta = json.loads(zipfile.ZipFile(io.BytesIO(dmap_bytes)).read("meta.json"))
    huge = _npy(np.zeros((3, 3))).replace(b"(3, 3)", b"(4000000000000, 3)")
    no_granularity = json.dumps({k: v for k, v in meta.items() if k != "granularity_m"})
    cases = {
        "lacks ground_mask.npy": _rezip(dmap_bytes, {}, drop=("ground_mask.npy",)),
        "declares shape": _rezip(dmap_bytes, {"points.npy": huge}),
        r"expected float64 of shape \(N, 3\)": _rezip(
            dmap_bytes, {"points.npy": _npy(np.zeros((3, 2)))}
        ),
        "3 points but 2 ground-mask": _rezip(
            dmap_bytes, {"ground_mask.npy": _npy(np.zeros(2, bool))}
        ),
        "non-finite point": _rezip(dmap_bytes, {"points.npy": _npy(np.full((3, 3), np.nan))}),
        "granularity_m must be a finite number": _rezip(
            dmap_bytes, {"meta.json": no_granularity.encode()}
        ),
        "meta.json is not JSON": _rezip(dmap_bytes, {"meta.json": b"\xff\xfe{"}),
        "not a readable dronument map": dmap_bytes[: len(dmap_bytes) // 2],
    }
    for message, data in cases.items():
        with pytest.raises(ValueError, match=message) as error:
            _load(tmp_path, data)
        assert "crafted.dmap" in str(error.value)


def test_zip_bomb_is_refused_before_inflating(dmap_bytes, tmp_path):
    # A deflated member whose declared size is far beyond what deflate can reach.
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(dmap_bytes)) as src, zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            dst.writestr(info, src.read(info), compress_type=zipfile.ZIP_DEFLATED)
    bomb = bytearray(out.getvalue())
    # Patch the central directory's uncompressed size of points.npy to 40 GB.
    name = b"points.npy"
    central = bomb.rfind(b"PK\x01\x02", 0, bomb.rfind(name))
    struct.pack_into("<I", bomb, central + 24, 0xFFFFFFF0)
    with pytest.raises(ValueError, match="declares 4294967280 bytes uncompressed"):
        _load(tmp_path, bytes(bomb))


@pytest.mark.parametrize(
    "body, message",
    [
        (b"size 1 res 0.1\ndata\n" + b"\xff" * 200_000, "header line 'size'"),
        (b"size\nres 0.1\ndata\n", "header line 'size' must hold exactly one value"),
        (b"size 5\nres 0.1\ndata\n" + b"\xff" * 200_000, "deeper than OctoMap's 16 levels"),
        (b"size 3\nres 0.1\ndata\n\x03\x00", "truncated or corrupt: its node stream ends early"),
        (b"size 100\nres 0.1\ndata\n\x02\x00", "declares 100 nodes, more than"),
        (b"size 3\nres 0.1\ndata\n\x02\x00\x00\x00", "declares 3 nodes, its node stream holds 2"),
        (b"size 2\nres nan\ndata\n\x02\x00", "not a positive resolution"),
    ],
)
def test_crafted_octrees_never_reach_octomap(tmp_path, body, message):
    path = tmp_path / "crafted.bt"
    path.write_bytes(BT_HEADER + body)
    with pytest.raises(ValueError, match=message):
        OccupancyMap.load(path)


def test_a_large_pruned_leaf_is_not_expanded_into_a_cloud(tmp_path):
    path = tmp_path / "big.bt"  # one occupied leaf at depth 1: 8^15 finest voxels
    path.write_bytes(BT_HEADER + b"size 2\nres 0.1\ndata\n\x02\x00")
    assert OccupancyMap.load(path).num_occupied_leaves == 1
    with pytest.raises(ValueError, match="more than the 20000000 centres"):
        read_cloud(path)


@pytest.mark.parametrize(
    "name, content, message",
    [
        (
            "n.pcd",
            b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS\nDATA\n",
            "POINTS' has no value",
        ),
        ("c.pcd", b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F\nPOINTS 1\nDATA ascii\n1 2 3", "entries"),
        (
            "z.pcd",
            b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 100000000\nDATA binary_compressed\n"
            + struct.pack("<II", 4, 1_200_000_000)
            + b"\0" * 4,
            "cannot hold",
        ),
        ("e.ply", b"ply\nformat ascii 1.0\nelement vertex\nend_header\n", "element <name>"),
        ("f.ply", b"ply\nformat\nend_header\n", "names no format"),
        (
            "g.ply",
            b"ply\nformat binary_little_endian 1.0\nelement face 99999999999\nproperty int a\n"
            b"element vertex 1\nproperty float x\nend_header\n",
            "runs past the end",
        ),
    ],
)
def test_crafted_clouds(tmp_path, name, content, message):
    (tmp_path / name).write_bytes(content)
    with pytest.raises(ValueError, match=message) as error:
        read_cloud(tmp_path / name)
    assert name in str(error.value)


def test_las_point_count_is_bounded_by_the_file(tmp_path):
    import laspy

    las = laspy.LasData(laspy.LasHeader(point_format=3, version="1.2"))
    las.x, las.y, las.z = np.zeros(3), np.zeros(3), np.zeros(3)
    las.write(tmp_path / "c.las")
    raw = bytearray((tmp_path / "c.las").read_bytes())
    struct.pack_into("<I", raw, 107, 0xFFFFFFF)
    (tmp_path / "c.las").write_bytes(bytes(raw))
    with pytest.raises(ValueError, match="c.las' is truncated: 268435455 points"):
        read_cloud(tmp_path / "c.las")


def test_the_2010_bag_with_wrong_index_lengths_reads(shared_data):
    flight = read_flight(shared_data / "bags" / "laser_scan_matcher_demo_2010.bag")
    assert flight.scan_range_m.shape == (360, 681)
    assert np.allclose(np.diff(flight.scan_stamp_s).mean(), 0.1, atol=0.005)


def test_damaged_ros1_bags(shared_data, tmp_path):
    raw = (shared_data / "bags" / "laser_scan_matcher_demo_2010.bag").read_bytes()
    cut = tmp_path / "cut.bag"
    cut.write_bytes(raw[: len(raw) // 3])
    with pytest.raises(ValueError, match="cut.bag.*runs past the end"):
        read_flight(cut)
    flipped = bytearray(raw)
    flipped[0x1000 + 40] ^= 0xFF  # inside the first chunk's record header
    (tmp_path / "flip.bag").write_bytes(bytes(flipped))
    with pytest.raises(ValueError, match="flip.bag"):
        read_flight(tmp_path / "flip.bag")


def test_a_dense_grid_beyond_the_stated_limit_is_refused(monkeypatch):
    sparse = OccupancyMap.from_points([[0.0, 0.0, 0.0], [200.0, 200.0, 10.0]], 0.1)
    with pytest.raises(ValueError, match="DRONUMENT_MAX_GRID_VOXELS"):
        sparse.prepare_fast_queries()  # 2000 x 2000 x 100 voxels for two points
    monkeypatch.setenv("DRONUMENT_MAX_GRID_VOXELS", str(10**9))
    assert OccupancyMap.from_points([[0.0, 0.0, 0.0], [2.0, 2.0, 2.0]], 0.1).occupancy(
        [[0.0, 0.0, 0.0]]
    ).tolist() == [1]


def test_castray_of_a_huge_range_ends_at_the_known_space():
    room = OccupancyMap.from_points([[3.0, 0.0, 1.0]], 0.1)
    hits = room.cast_rays([0.0, 0.0, 1.0], [[1.0, 0.0, 0.0], [0.0, 1.0, 0.2]], 1e18, "octomap")
    assert abs(hits.range_m[0] - 3.0) < 0.1 and np.isinf(hits.range_m[1])


@pytest.mark.parametrize(
    "points, message",
    [
        ([[0.0, 0.0, 0.0]], None),  # a list is taken
        (np.zeros((4, 2)), "must be N x 3"),
        (np.array([["a", "b", "c"]]), "must be numbers"),
        (np.zeros(3), "must be N x 3"),
    ],
)
def test_cloud_checks_its_arrays(points, message):
    from dronument.io import Cloud

    if message is None:
        assert Cloud(points).points.dtype == np.float64
    else:
        with pytest.raises(ValueError, match=message):
            Cloud(points)
