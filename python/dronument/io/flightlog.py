# SPDX-License-Identifier: BSD-3-Clause
"""Flight logs: one format for simulated and recorded flights. Written as ROS 2 bags in MCAP
storage with standard messages (sensor_msgs LaserScan, Range, Imu, Image; nav_msgs Odometry);
read from ROS 2 (MCAP or SQLite) and ROS 1 bags through rosbags, into NumPy arrays per stream."""

from __future__ import annotations

import json
import shutil
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Optional, Union

import numpy as np

from dronument.io.flight import Flight
from dronument.io.mcap import check_mcap
from dronument.io.ros1bag import MAGIC as ROS1_MAGIC
from dronument.io.ros1bag import Ros1Bag

PathLike = Union[str, Path]
TOPICS = {
    "scan": "/scan",
    "range_down": "/range/down",
    "range_up": "/range/up",
    "imu": "/imu",  # /imu0, /imu1, ... (or /imu alone)
    "depth": "/depth/image",
    "truth": "/ground_truth/odom",
    "meta": "/dronument/meta",
}


def _typestore():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def _stamp(ts, t_s: float):
    ns = int(round(t_s * 1e9))
    return ts.types["builtin_interfaces/msg/Time"](
        sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000
    ), ns


def _header(ts, t_s: float, frame: str):
    stamp, ns = _stamp(ts, t_s)
    return ts.types["std_msgs/msg/Header"](stamp=stamp, frame_id=frame), ns


@dataclass(frozen=True)
class _Topic:
    """One connection of a bag being written, with its message type."""

    writer: Any
    ts: Any
    connection: Any
    msgtype: str

    def write(self, ns: int, msg: Any) -> None:
        self.writer.write(self.connection, ns, self.ts.serialize_cdr(msg, self.msgtype))


def _topic(writer, ts, topic: str, msgtype: str) -> _Topic:
    return _Topic(writer, ts, writer.add_connection(topic, msgtype, typestore=ts), msgtype)


def _check_new_bag(path: Path) -> None:
    if path.exists():
        raise FileExistsError(f"'{path}' exists: a bag is written into a new folder")
    if not path.parent.is_dir():
        raise FileNotFoundError(f"cannot write '{path}': the folder '{path.parent}' does not exist")


@contextmanager
def _scratch_bag(path: Path) -> Iterator[Path]:
    """Where to write the bag: a path in a new temporary folder next to `path`, moved to `path`
    when the block ends without error. The temporary folder is removed either way."""
    scratch = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    tmp = scratch / path.name  # the bag's file names follow its folder's name
    try:
        yield tmp
        tmp.replace(path)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def write_flight(flight: Flight, path: PathLike) -> Path:
    """Write `flight` as a ROS 2 bag (a folder with metadata.yaml and one .mcap file)."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    path = Path(path)
    _check_new_bag(path)
    ts = _typestore()
    with _scratch_bag(path) as tmp:
        with Writer(tmp, version=8, storage_plugin=StoragePlugin.MCAP) as writer:
            _write_meta(writer, ts, flight)
            _write_scans(writer, ts, flight)
            _write_ranges(writer, ts, flight)
            _write_imus(writer, ts, flight)
            if len(flight.depth_stamp_s):
                _write_depth(writer, ts, flight)
            if len(flight.truth_stamp_s):
                _write_truth(writer, ts, flight)
    return path


def _write_meta(writer, ts, flight: Flight) -> None:
    """flight.meta as JSON in one std_msgs/String, stamped with the first ground-truth time."""
    topic = _topic(writer, ts, TOPICS["meta"], "std_msgs/msg/String")
    t_first = float(flight.truth_stamp_s[0]) if len(flight.truth_stamp_s) else 0.0
    msg = ts.types["std_msgs/msg/String"](data=json.dumps(flight.meta))
    topic.write(int(round(t_first * 1e9)), msg)


def _write_scans(writer, ts, flight: Flight) -> None:
    T = ts.types
    topic = _topic(writer, ts, TOPICS["scan"], "sensor_msgs/msg/LaserScan")
    beams = flight.scan_range_m.shape[1] if flight.scan_range_m.size else 0
    for t, ranges in zip(flight.scan_stamp_s, flight.scan_range_m):
        header, ns = _header(ts, t, "lidar")
        msg = T["sensor_msgs/msg/LaserScan"](
            header=header,
            angle_min=flight.scan_angle_min_rad,
            angle_max=flight.scan_angle_min_rad + (beams - 1) * flight.scan_angle_increment_rad,
            angle_increment=flight.scan_angle_increment_rad,
            time_increment=flight.scan_time_increment_s,
            scan_time=flight.scan_time_increment_s * beams,
            range_min=float(flight.meta.get("sensors", {}).get("lidar_min_range_m", 0.0)),
            range_max=float(flight.meta.get("sensors", {}).get("lidar_max_range_m", 0.0)),
            ranges=np.asarray(ranges, np.float32),
            intensities=np.zeros(0, np.float32),
        )
        topic.write(ns, msg)


def _write_ranges(writer, ts, flight: Flight) -> None:
    """The downward and upward range finders, one sensor_msgs/Range topic each."""
    for key, stamps, values in (
        ("range_down", flight.range_down_stamp_s, flight.range_down_m),
        ("range_up", flight.range_up_stamp_s, flight.range_up_m),
    ):
        topic = _topic(writer, ts, TOPICS[key], "sensor_msgs/msg/Range")
        sensors = flight.meta.get("sensors", {})
        for t, r in zip(stamps, values):
            header, ns = _header(ts, t, key)
            msg = ts.types["sensor_msgs/msg/Range"](
                header=header,
                radiation_type=1,
                field_of_view=0.008,
                min_range=float(sensors.get("range_min_range_m", 0.0)),
                max_range=float(sensors.get("range_max_range_m", 0.0)),
                range=float(r),
            )
            topic.write(ns, msg)


def _write_imus(writer, ts, flight: Flight) -> None:
    """Each IMU on its own topic (/imu0, /imu1, ...), frame imu0, imu1, ..."""
    T = ts.types
    for i, imu in enumerate(flight.imu):
        topic = _topic(writer, ts, f"{TOPICS['imu']}{i}", "sensor_msgs/msg/Imu")
        unknown = np.zeros(9)
        unknown[0] = -1.0  # orientation not provided (REP 145)
        for t, g, a in zip(imu["stamp_s"], imu["gyro_rps"], imu["accel_mps2"]):
            header, ns = _header(ts, t, f"imu{i}")
            msg = T["sensor_msgs/msg/Imu"](
                header=header,
                orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
                orientation_covariance=unknown,
                angular_velocity=T["geometry_msgs/msg/Vector3"](x=g[0], y=g[1], z=g[2]),
                angular_velocity_covariance=np.zeros(9),
                linear_acceleration=T["geometry_msgs/msg/Vector3"](x=a[0], y=a[1], z=a[2]),
                linear_acceleration_covariance=np.zeros(9),
            )
            topic.write(ns, msg)


def _write_depth(writer, ts, flight: Flight) -> None:
    """The depth images as 32FC1 (little-endian float32 metres) sensor_msgs/Image."""
    topic = _topic(writer, ts, TOPICS["depth"], "sensor_msgs/msg/Image")
    h, w = flight.depth_shape
    for t, image in zip(flight.depth_stamp_s, flight.depth_m):
        header, ns = _header(ts, t, "depth")
        msg = ts.types["sensor_msgs/msg/Image"](
            header=header,
            height=h,
            width=w,
            encoding="32FC1",
            is_bigendian=0,
            step=4 * w,
            data=np.frombuffer(np.asarray(image, "<f4").tobytes(), np.uint8),
        )
        topic.write(ns, msg)


def _write_truth(writer, ts, flight: Flight) -> None:
    """The ground truth as nav_msgs/Odometry in frame map (twist in the body frame)."""
    topic = _topic(writer, ts, TOPICS["truth"], "nav_msgs/msg/Odometry")
    for t, p, v, q, w_b in zip(
        flight.truth_stamp_s,
        flight.truth_p_world,
        flight.truth_v_world,
        flight.truth_q_world_body,
        flight.truth_omega_body,
    ):
        header, ns = _header(ts, t, "map")
        topic.write(ns, _odometry(ts.types, header, p, v, q, w_b))


def _odometry(T, header, p: np.ndarray, v: np.ndarray, q: np.ndarray, w_b: np.ndarray):
    """A nav_msgs/Odometry of position p, world velocity v, orientation q and body rate w_b."""
    v_body = _rotate(q, v, inverse=True)
    return T["nav_msgs/msg/Odometry"](
        header=header,
        child_frame_id="base_link",
        pose=T["geometry_msgs/msg/PoseWithCovariance"](
            pose=T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2]),
                orientation=T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]),
            ),
            covariance=np.zeros(36),
        ),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](
            twist=T["geometry_msgs/msg/Twist"](
                linear=T["geometry_msgs/msg/Vector3"](x=v_body[0], y=v_body[1], z=v_body[2]),
                angular=T["geometry_msgs/msg/Vector3"](x=w_b[0], y=w_b[1], z=w_b[2]),
            ),
            covariance=np.zeros(36),
        ),
    )


def _rotate(q: np.ndarray, v: np.ndarray, inverse: bool = False) -> np.ndarray:
    """Rotate v by the unit quaternion q (x y z w), or by its inverse."""
    u = -q[:3] if inverse else q[:3]
    w = q[3]
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


def _time(header) -> float:
    return (header.stamp.sec * 1_000_000_000 + header.stamp.nanosec) / 1e9


def read_flight(
    path: PathLike, require: tuple[str, ...] = ("scan",), topics: Optional[dict[str, str]] = None
) -> Flight:
    """Read a ROS 2 bag folder (MCAP or SQLite) or a ROS 1 .bag into a Flight. Streams named in
    `require` ('scan', 'imu', 'range_down', 'range_up', 'truth') must be present. `topics`
    overrides topic names (keys of TOPICS); ground truth may be nav_msgs/Odometry or
    geometry_msgs/PoseStamped (then without velocities)."""
    unknown = sorted(set(topics or {}) - set(TOPICS)) + sorted(
        set(require) - (set(TOPICS) - {"meta", "depth"})
    )
    if unknown:
        raise ValueError(f"unknown stream name(s) {unknown}; streams: {sorted(TOPICS)}")
    names = {**TOPICS, **(topics or {})}
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no flight log at '{path}'")
    reader = _open_bag(path)
    try:
        streams, imu_topics = _read_streams(reader, path, names, require)
    finally:
        reader.close()
    try:
        return _assemble(streams, imu_topics, names)
    except (ValueError, TypeError, AttributeError, IndexError, KeyError, OverflowError) as error:
        raise ValueError(
            f"'{path}' holds messages that do not make a flight: {type(error).__name__}: {error}"
        ) from None


#: What rosbags may raise for a damaged bag: its ReaderError and whatever its parsers meet
#: (struct.error, KeyError, UnicodeDecodeError, JSON and YAML errors, OverflowError, ...).
_BAG_ERRORS = (Exception,)


def _open_bag(path: Path) -> Any:
    """A reader over the bag: ROS 1 .bag files through :class:`Ros1Bag`, ROS 2 bag folders (MCAP
    or SQLite) through rosbags, after their MCAP files are checked."""
    if path.is_file():
        with open(path, "rb") as f:
            magic = f.read(len(ROS1_MAGIC))
        if magic == ROS1_MAGIC:
            return Ros1Bag(path)
    for mcap in sorted(path.glob("*.mcap")) if path.is_dir() else [path]:
        if mcap.suffix == ".mcap":
            check_mcap(mcap)
    from rosbags.highlevel import AnyReader

    try:
        reader = AnyReader([path], default_typestore=_typestore())
        reader.open()
    except MemoryError:
        raise
    except _BAG_ERRORS as error:
        raise ValueError(
            f"'{path}' is not a readable ROS bag: {type(error).__name__}: {error}"
        ) from None
    return reader


def _read_streams(
    reader: Any, path: Path, names: dict[str, str], require: tuple[str, ...]
) -> tuple[dict[str, list[Any]], list[str]]:
    """The deserialized messages of every stream a flight is made of, per topic."""
    available = {c.topic: c for c in reader.connections}
    imu_topics = sorted(
        t for t in available if t.startswith(names["imu"]) and available[t].msgtype.endswith("Imu")
    )
    present = {k for k in ("scan", "range_down", "range_up", "truth") if names[k] in available}
    if imu_topics:
        present.add("imu")
    missing = [k for k in require if k not in present]
    if missing:
        raise ValueError(
            f"'{path}' lacks the stream(s) {missing} (topics "
            f"{[names.get(k, k) for k in missing]}); it has {sorted(available)}"
        )
    wanted = {
        names[k] for k in present | {"meta", "depth"} if k != "imu" and names[k] in available
    } | set(imu_topics)
    streams: dict[str, list[Any]] = {names[k]: [] for k in TOPICS if k != "imu"}
    streams.update({t: [] for t in wanted})
    try:
        for connection, _, raw in reader.messages(
            connections=[c for c in reader.connections if c.topic in wanted]
        ):
            streams[connection.topic].append(reader.deserialize(raw, connection.msgtype))
    except MemoryError:
        raise
    except ValueError as error:
        if str(path) in str(error):
            raise
        raise ValueError(f"'{path}' has a damaged message: {error}") from None
    except _BAG_ERRORS as error:
        raise ValueError(
            f"'{path}' has a damaged message or record: {type(error).__name__}: {error}"
        ) from None
    return streams, imu_topics


def _meta(messages: list[Any]) -> dict[str, Any]:
    """The flight's metadata from the first message of the meta topic (JSON in a String)."""
    if not messages:
        return {"simulated": False}
    try:
        meta = json.loads(messages[0].data)
    except (json.JSONDecodeError, RecursionError) as error:
        raise ValueError(f"the {TOPICS['meta']} message is not JSON: {error}") from None
    if not isinstance(meta, dict):
        raise ValueError(f"the {TOPICS['meta']} message holds a {type(meta).__name__}, not a dict")
    return meta


def _rows(values: list, width: int, dtype=np.float64) -> np.ndarray:
    return (
        np.array(values, dtype).reshape(len(values), width)
        if values
        else np.zeros((0, width), dtype)
    )


def _assemble(
    streams: dict[str, list[Any]], imu_topics: list[str], names: dict[str, str]
) -> Flight:
    scans = streams.get(names["scan"], [])
    meta = _meta(streams.get(names["meta"], []))

    def ranges(key):
        msgs = streams.get(names[key], [])
        return np.array([_time(m.header) for m in msgs]), np.array(
            [m.range for m in msgs], np.float32
        )

    rd_t, rd = ranges("range_down")
    ru_t, ru = ranges("range_up")
    imus = []
    for topic in imu_topics:
        msgs = streams[topic]
        imus.append(
            {
                "stamp_s": np.array([_time(m.header) for m in msgs]),
                "gyro_rps": np.array(
                    [
                        [m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z]
                        for m in msgs
                    ]
                ).reshape(-1, 3),
                "accel_mps2": np.array(
                    [
                        [m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z]
                        for m in msgs
                    ]
                ).reshape(-1, 3),
            }
        )
    depth = streams.get(names["depth"], [])
    shape = (int(depth[0].height), int(depth[0].width)) if depth else (0, 0)
    truth = streams.get(names["truth"], [])
    odometry = bool(truth) and hasattr(truth[0], "twist")
    poses = [m.pose.pose if odometry else m.pose for m in truth]
    q = _rows(
        [[p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w] for p in poses], 4
    )
    if odometry:
        v_body = _rows(
            [
                [m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.linear.z]
                for m in truth
            ],
            3,
        )
        v_world = _rows([_rotate(qi, vi) for qi, vi in zip(q, v_body)], 3)
        omega = _rows(
            [
                [m.twist.twist.angular.x, m.twist.twist.angular.y, m.twist.twist.angular.z]
                for m in truth
            ],
            3,
        )
    else:
        v_world = omega = np.full((len(truth), 3), np.nan)
    beams = len(scans[0].ranges) if scans else 0
    return Flight(
        scan_stamp_s=np.array([_time(m.header) for m in scans]),
        scan_range_m=_rows([np.asarray(m.ranges, np.float32) for m in scans], beams, np.float32),
        scan_angle_min_rad=float(scans[0].angle_min) if scans else 0.0,
        scan_angle_increment_rad=float(scans[0].angle_increment) if scans else 0.0,
        scan_time_increment_s=float(scans[0].time_increment) if scans else 0.0,
        range_down_stamp_s=rd_t,
        range_down_m=rd,
        range_up_stamp_s=ru_t,
        range_up_m=ru,
        imu=imus,
        depth_stamp_s=np.array([_time(m.header) for m in depth]),
        depth_m=_rows(
            [np.frombuffer(np.asarray(m.data, np.uint8).tobytes(), "<f4") for m in depth],
            shape[0] * shape[1],
            np.float32,
        ),
        depth_shape=shape,
        truth_stamp_s=np.array([_time(m.header) for m in truth]),
        truth_p_world=_rows([[p.position.x, p.position.y, p.position.z] for p in poses], 3),
        truth_v_world=v_world,
        truth_q_world_body=q,
        truth_omega_body=omega,
        meta=meta,
    )
