# SPDX-License-Identifier: BSD-3-Clause
"""Survey readers and writers: every format round-trips, real files read, bad files fail clearly."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from dronument.io import Cloud, read_cloud, write_cloud


@pytest.fixture()
def cloud() -> Cloud:
    rng = np.random.default_rng(0)
    return Cloud(
        points=rng.uniform(-5, 5, (500, 3)),
        intensity=rng.uniform(0, 1, 500).astype(np.float32),
        colour=rng.integers(0, 255, (500, 3)).astype(np.uint8),
    )


@pytest.mark.parametrize("suffix", [".ply", ".pcd"])
def test_binary_round_trip(cloud, tmp_path, suffix):
    back = read_cloud(write_cloud(cloud, tmp_path / f"c{suffix}"))
    np.testing.assert_array_equal(back.points, cloud.points)
    np.testing.assert_array_equal(back.intensity, cloud.intensity)
    if suffix == ".ply":
        np.testing.assert_array_equal(back.colour, cloud.colour)
    assert not list(tmp_path.glob("*.tmp"))


def test_ascii_ply_and_big_endian(tmp_path):
    (tmp_path / "a.ply").write_text(
        "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty "
        "float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nelement face 0\n"
        "property list uchar int vertex_indices\nend_header\n1 2 3 10 20 30\n4 5 6 40 50 60\n"
    )
    a = read_cloud(tmp_path / "a.ply")
    np.testing.assert_allclose(a.points, [[1, 2, 3], [4, 5, 6]])
    np.testing.assert_array_equal(a.colour, [[10, 20, 30], [40, 50, 60]])
    header = (
        b"ply\nformat binary_big_endian 1.0\nelement vertex 2\n"
        b"property double x\nproperty double y\nproperty double z\nend_header\n"
    )
    (tmp_path / "b.ply").write_bytes(header + np.array([[1, 2, 3], [4, 5, 6]], ">f8").tobytes())
    np.testing.assert_allclose(read_cloud(tmp_path / "b.ply").points, [[1, 2, 3], [4, 5, 6]])


def _pcd_header(kind: str, n: int) -> bytes:
    return (
        "VERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\nWIDTH "
        f"{n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {kind}\n"
    ).encode()


def _lzf_literals(data: bytes) -> bytes:
    """A valid LZF stream of literal runs only, then one back reference repeating the end."""
    out = bytearray()
    for i in range(0, len(data), 32):
        chunk = data[i : i + 32]
        out += bytes([len(chunk) - 1]) + chunk
    return bytes(out)


def test_pcd_ascii_binary_and_compressed(tmp_path):
    table = np.array(
        [[1.0, 2.0, 3.0, 0.5], [4.0, 5.0, 6.0, 0.25], [np.nan, np.nan, np.nan, 0.0]], np.float32
    )
    (tmp_path / "a.pcd").write_bytes(
        _pcd_header("ascii", 3) + b"\n".join(b" ".join(b"%g" % v for v in r) for r in table)
    )
    (tmp_path / "b.pcd").write_bytes(_pcd_header("binary", 3) + table.tobytes())
    soa = table.T.copy().tobytes()  # compressed PCD stores field after field
    (tmp_path / "c.pcd").write_bytes(
        _pcd_header("binary_compressed", 3)
        + struct.pack("<II", len(_lzf_literals(soa)), len(soa))
        + _lzf_literals(soa)
    )
    for name in ("a.pcd", "b.pcd", "c.pcd"):
        c = read_cloud(tmp_path / name)
        np.testing.assert_allclose(
            c.points, table[:2, :3], err_msg=name
        )  # the NaN point is dropped
        np.testing.assert_allclose(c.intensity, table[:2, 3], err_msg=name)


def test_lzf_back_references():
    from dronument import _core

    # "abc" literal, then a back reference of length 6 at offset 3: "abcabcabc".
    stream = bytes([2]) + b"abc" + bytes([(4 << 5) | 0, 2])
    assert _core.lzf_decompress(stream, 9) == b"abcabcabc"
    with pytest.raises(RuntimeError, match="corrupt LZF"):
        _core.lzf_decompress(bytes([31]) + b"ab", 33)


@pytest.mark.parametrize(
    "text, columns",
    [
        ("1 2 3\n4 5 6\n", 3),
        ("x,y,z,intensity\n1,2,3,0.5\n4,5,6,0.7\n", 4),
        ("2\n1;2;3;10;20;30\n4;5;6;40;50;60\n", 6),
    ],
)
def test_text_clouds(tmp_path, text, columns):
    (tmp_path / "c.xyz").write_text(text)
    c = read_cloud(tmp_path / "c.xyz")
    np.testing.assert_allclose(c.points, [[1, 2, 3], [4, 5, 6]])
    assert (c.intensity is not None) == (columns in (4, 7))
    assert (c.colour is not None) == (columns in (6, 7))


def test_las_round_trip(tmp_path):
    import laspy

    header = laspy.LasHeader(point_format=3, version="1.2")
    header.offsets, header.scales = [500000.0, 5500000.0, 200.0], [0.001, 0.001, 0.001]
    las = laspy.LasData(header)
    las.x = np.array([500001.5, 500002.5])
    las.y = np.array([5500003.25, 5500004.0])
    las.z = np.array([201.0, 202.5])
    las.intensity = np.array([100, 200], np.uint16)
    for suffix in (".las", ".laz"):
        las.write(tmp_path / f"c{suffix}")
        c = read_cloud(tmp_path / f"c{suffix}")
        np.testing.assert_allclose(
            c.points, [[500001.5, 5500003.25, 201.0], [500002.5, 5500004.0, 202.5]]
        )
        np.testing.assert_allclose(c.intensity, [100, 200])


def test_real_e57_pump_room(shared_data):
    c = read_cloud(shared_data / "e57" / "pumpAVisualReferenceImage.e57")
    assert len(c) == 155_201
    extent = c.points.max(axis=0) - c.points.min(axis=0)
    np.testing.assert_allclose(extent, [4.6, 4.5, 3.7], atol=0.1)
    assert c.intensity is not None and c.colour is not None
    assert len(c.station_origins_m) == 1 and (c.station == 0).all()


def test_octree_as_cloud(geb079_path):
    c = read_cloud(geb079_path)
    assert len(c) >= 143_729


@pytest.mark.parametrize(
    "name, content, message",
    [
        ("e.ply", b"", "empty"),
        ("x.ply", b"not a ply", "not a PLY"),
        (
            "t.ply",
            b"ply\nformat binary_little_endian 1.0\nelement vertex 10\nproperty double x\nproperty "
            b"double y\nproperty double z\nend_header\n\0\0",
            "truncated",
        ),
        ("n.xyz", b"nan nan nan\nnan nan nan\n", "no finite points"),
        ("w.xyz", b"1 2 3\n4 five 6\n", "non-numbers"),
        ("h.pcd", b"VERSION 0.7\nFIELDS x y\n", "no DATA line"),
        ("t.pcd", _pcd_header("binary", 10) + b"\0" * 8, "truncated"),
        ("f.e57", b"this is not an e57 file at all" * 100, "not a readable E57"),
        ("f.las", b"this is not a las file" * 100, "not a readable LAS"),
        ("f.bt", b"garbage\n", "not an OctoMap file"),
    ],
)
def test_bad_files(tmp_path, name, content, message):
    (tmp_path / name).write_bytes(content)
    with pytest.raises(ValueError, match=message):
        read_cloud(tmp_path / name)


def test_missing_and_unknown(tmp_path):
    with pytest.raises(FileNotFoundError):
        read_cloud(tmp_path / "nope.ply")
    (tmp_path / "c.obj").write_text("v 1 2 3")
    with pytest.raises(ValueError, match="unsupported point cloud format"):
        read_cloud(tmp_path / "c.obj")
