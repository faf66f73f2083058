# SPDX-License-Identifier: BSD-3-Clause
"""Write the seed corpus of every fuzz target into fuzz/corpus/<target>/: tiny files made by the
package's own writers (and by laspy, pye57 and rosbags for their formats), plus a few crafted
layouts the writers never produce (ascii PLY and PCD, compressed PCD, CARMEN, KITTI).

    python fuzz/make_corpus.py                         # every target
    python fuzz/make_corpus.py cast_rays localizer     # the seeds of some binding targets

A binding target's seeds are the first seeded random byte strings whose call succeeds.
"""

from __future__ import annotations

import shutil
import struct
import sys
import tempfile
import zlib
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from targets import TARGETS, bag_folder_template  # noqa: E402


def _cloud():
    from dronument.io import Cloud

    rng = np.random.default_rng(7)
    return Cloud(
        points=rng.uniform(-2.0, 2.0, (24, 3)),
        intensity=rng.uniform(0.0, 1.0, 24).astype(np.float32),
        colour=rng.integers(0, 255, (24, 3)).astype(np.uint8),
    )


def _lzf_literals(data: bytes) -> bytes:
    out = bytearray()
    for i in range(0, len(data), 32):
        chunk = data[i : i + 32]
        out += bytes([len(chunk) - 1]) + chunk
    return bytes(out)


def _pcd_header(kind: str, n: int) -> bytes:
    return (
        "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\n"
        f"COUNT 1 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {kind}\n"
    ).encode()


def clouds(out: dict[str, Path]) -> None:
    from dronument.io import write_cloud

    cloud = _cloud()
    write_cloud(cloud, out["ply_binary"] / "writer.ply")
    table = np.c_[cloud.points, cloud.intensity].astype(np.float32)[:6]
    rows = b"\n".join(b" ".join(b"%.4f" % v for v in r) for r in table) + b"\n"
    (out["ply_ascii"] / "vertex_face.ply").write_bytes(
        b"ply\nformat ascii 1.0\ncomment crafted\nelement vertex 6\nproperty float x\n"
        b"property float y\nproperty float z\nproperty float intensity\nelement face 1\n"
        b"property list uchar int vertex_indices\nend_header\n" + rows + b"3 0 1 2\n"
    )
    big = b"ply\nformat binary_big_endian 1.0\nelement vertex 4\nproperty double x\n"
    big += b"property double y\nproperty double z\nproperty uchar red\nproperty uchar green\n"
    big += b"property uchar blue\nend_header\n"
    records = np.zeros(4, [("x", ">f8"), ("y", ">f8"), ("z", ">f8"), ("rgb", "u1", 3)])
    records["x"], records["rgb"] = np.arange(4), 200
    (out["ply_binary"] / "big_endian.ply").write_bytes(big + records.tobytes())
    write_cloud(cloud, out["pcd_binary"] / "writer.pcd")
    (out["pcd_ascii"] / "ascii.pcd").write_bytes(_pcd_header("ascii", 6) + rows)
    soa = table.T.copy().tobytes()
    packed = _lzf_literals(soa)
    (out["pcd_compressed"] / "compressed.pcd").write_bytes(
        _pcd_header("binary_compressed", 6) + struct.pack("<II", len(packed), len(soa)) + packed
    )
    text = "x,y,z,intensity\n" + "".join(
        f"{a:.3f},{b:.3f},{c:.3f},{d:.2f}\n" for a, b, c, d in table
    )
    (out["xyz"] / "cloud.xyz").write_text(text)


def las(out: dict[str, Path]) -> None:
    import laspy

    header = laspy.LasHeader(point_format=3, version="1.2")
    header.offsets, header.scales = [100.0, 200.0, 10.0], [0.001, 0.001, 0.001]
    data = laspy.LasData(header)
    cloud = _cloud()
    data.x, data.y, data.z = (cloud.points[:8, i] + o for i, o in enumerate((100, 200, 10)))
    data.intensity = np.arange(8, dtype=np.uint16) * 100
    data.write(out["las"] / "v12.las")
    data.write(out["laz"] / "v12.laz")
    header14 = laspy.LasHeader(point_format=6, version="1.4")
    data14 = laspy.LasData(header14)
    data14.x, data14.y, data14.z = cloud.points[:5].T
    data14.write(out["las"] / "v14.las")
    data14.write(out["laz"] / "v14.laz")  # layered chunks (compressor 3)


def e57(out: dict[str, Path]) -> None:
    import pye57

    cloud = _cloud()
    e = pye57.E57(str(out["e57"] / "scan.e57"), mode="w")
    e.write_scan_raw(
        {
            "cartesianX": cloud.points[:8, 0],
            "cartesianY": cloud.points[:8, 1],
            "cartesianZ": cloud.points[:8, 2],
        }
    )
    e.close()


def octrees(out: dict[str, Path]) -> None:
    from dronument.map import OccupancyMap

    octree = OccupancyMap.from_points(_cloud().points[:10], resolution_m=0.5)
    octree.insert_free([[0.1, 0.1, 0.1]])
    octree.save(out["bt"] / "writer.bt")
    octree.save(out["ot"] / "writer.ot")


def dmap(out: dict[str, Path]) -> None:
    from dronument.map import LocalizationMap, OccupancyMap

    points = _cloud().points[:10]
    LocalizationMap(
        octree=OccupancyMap.from_points(points, resolution_m=0.5),
        points_m=points,
        ground_mask=np.arange(10) < 3,
        ground_normal=np.array([0.0, 0.0, 1.0]),
        ground_offset_m=-2.0,
        granularity_m=0.5,
        sources=[{"path": "seed"}],
        params={"granularity_m": 0.5},
    ).save(out["dmap"] / "writer.dmap")


def trajectories(out: dict[str, Path]) -> None:
    from dronument.io import write_tum

    t = np.arange(5) * 0.1
    write_tum(out["tum"] / "writer.tum", t, np.c_[t, 2 * t, 0 * t + 1], 0.1 * t)
    poses = np.tile(np.eye(4)[:3].ravel(), (4, 1))
    poses[:, 3] = np.arange(4)
    np.savetxt(out["kitti"] / "poses.txt", poses, fmt="%.6f")
    scan = " ".join(["1.5"] * 9)
    log = "# CARMEN log\nPARAM robot_front_laser_max 50.0 nohost 0\n"
    for i in range(3):
        log += f"FLASER 9 {scan} {i * 0.1} 0 0 {i * 0.1} 0 0 {i} host {i}\n"
        log += f"ODOM {i * 0.1} 0 0 0 0 0 {i} host {i}\n"
    (out["carmen"] / "log.log").write_text(log)


def bags(out: dict[str, Path]) -> None:
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    T = ts.types
    for compression in ("none", "bz2", "lz4"):
        path = out["bag1"] / f"{compression}.bag"
        writer = Writer(path)
        if compression != "none":
            writer.set_compression(getattr(Writer.CompressionFormat, compression.upper()))
        with writer:
            scan = writer.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=ts)
            imu = writer.add_connection("/imu0", "sensor_msgs/msg/Imu", typestore=ts)
            for i in range(3):
                stamp = T["builtin_interfaces/msg/Time"](sec=1, nanosec=i * 1000)
                header = T["std_msgs/msg/Header"](seq=i, stamp=stamp, frame_id="lidar")
                msg = T["sensor_msgs/msg/LaserScan"](
                    header=header,
                    angle_min=-1.0,
                    angle_max=1.0,
                    angle_increment=0.5,
                    time_increment=0.0,
                    scan_time=0.1,
                    range_min=0.1,
                    range_max=30.0,
                    ranges=np.full(5, 2.0, np.float32),
                    intensities=np.zeros(0, np.float32),
                )
                writer.write(scan, 1_000_000_000 + i * 1000, ts.serialize_ros1(msg, scan.msgtype))
                vec = T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=9.81)
                msg = T["sensor_msgs/msg/Imu"](
                    header=header,
                    orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
                    orientation_covariance=np.zeros(9),
                    angular_velocity=vec,
                    angular_velocity_covariance=np.zeros(9),
                    linear_acceleration=vec,
                    linear_acceleration_covariance=np.zeros(9),
                )
                writer.write(imu, 1_000_000_000 + i * 1000, ts.serialize_ros1(msg, imu.msgtype))
    with tempfile.TemporaryDirectory() as scratch:
        folder = bag_folder_template(Path(scratch))
        shutil.copy(folder / "bag.mcap", out["bag2"] / "flight.mcap")
        shutil.copy(folder / "metadata.yaml", HERE / "corpus" / "bag2_metadata.yaml")


def crafted_regressions() -> None:
    """Inputs crafted to fail the readers as they were (a crash, a memory blow-up, an error that
    did not name the problem), kept beside the fuzzer's findings in fuzz/regressions/."""
    import io
    import zipfile

    found = HERE / "regressions"
    bt = b"# Octomap OcTree binary file\nid OcTree\n"
    crafted = {
        # OctoMap reads `size` from the res line; 0xFF nodes then recurse until the stack ends.
        "bt/crafted-size-on-res-line.bt": bt + b"res 0.1 size 100\ndata\n" + b"\xff" * 200_000,
        # One occupied leaf just below the root: 8^15 voxel centres.
        "bt/crafted-large-leaf.bt": bt + b"size 2\nres 0.1\ndata\n\x02\x00",
        "bt/crafted-size-without-value.bt": bt + b"size\nres 0.1\ndata\n\x02\x00",
        # A chain of single children 40 levels deep.
        "ot/crafted-deep.ot": b"# Octomap OcTree file\nid OcTree\nsize 41\nres 0.1\ndata\n"
        + (b"\0\0\0\0\x01" * 40)
        + b"\0\0\0\0\0",
        "pcd_ascii/crafted-points-without-value.pcd": b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\n"
        b"TYPE F F F\nPOINTS\nDATA ascii\n1 2 3\n",
        "ply_binary/crafted-count-past-file.ply": b"ply\nformat binary_little_endian 1.0\n"
        b"element vertex 4000000000\nproperty double x\nproperty double y\nproperty double z\n"
        b"end_header\n" + b"\0" * 48,
    }
    seed = (HERE / "corpus" / "dmap" / "writer.dmap").read_bytes()
    with zipfile.ZipFile(io.BytesIO(seed)) as z:
        members = {info.filename: z.read(info) for info in z.infolist()}
    huge = members["points.npy"].replace(b"(10, 3)", b"(4000000000000, 3)")
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for name, body in members.items():
            z.writestr(name, huge if name == "points.npy" else body)
    crafted["dmap/crafted-npy-30-tib.dmap"] = out.getvalue()
    bomb = bytearray(seed)  # points.npy declaring 4 GiB uncompressed in the central directory
    central = bomb.rfind(b"PK\x01\x02", 0, bomb.rfind(b"points.npy"))
    struct.pack_into("<I", bomb, central + 24, 0xFFFFFFF0)
    crafted["dmap/crafted-declared-4-gib.dmap"] = bytes(bomb)
    for name, data in crafted.items():
        (found / name).parent.mkdir(parents=True, exist_ok=True)
        (found / name).write_bytes(data)


def binding_seeds(out: dict[str, Path], per_target: int = 6) -> None:
    """For each binding target, the first `per_target` seeded byte strings whose call succeeds."""
    import bindings

    for name, (call, _) in bindings.TARGETS.items():
        if name not in out:
            continue
        rng = np.random.default_rng(zlib.crc32(name.encode()))
        kept = 0
        for _ in range(2000):
            data = rng.integers(0, 256, 192, dtype=np.uint8).tobytes()
            try:
                call(bindings.Fuzzed(data))
            except Exception:
                continue
            (out[name] / f"seed-{kept}.bin").write_bytes(data)
            kept += 1
            if kept == per_target:
                break
        if kept < per_target:
            raise SystemExit(f"{name}: only {kept} of 2000 random calls succeeded")


def main() -> None:
    """Every seed (no arguments), or those of the binding targets named on the command line."""
    only = set(sys.argv[1:])
    out = {name: HERE / "corpus" / name for name in TARGETS if not only or name in only}
    for folder in out.values():
        shutil.rmtree(folder, ignore_errors=True)
        folder.mkdir(parents=True)
    if not only:
        for make in (clouds, las, e57, octrees, dmap, trajectories, bags):
            make(out)
    binding_seeds(out)
    if not only:
        crafted_regressions()
    total = sum(f.stat().st_size for f in (HERE / "corpus").rglob("*") if f.is_file())
    print(f"corpus: {sum(1 for _ in (HERE / 'corpus').rglob('*.*'))} files, {total} bytes")


if __name__ == "__main__":
    main()
