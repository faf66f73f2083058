# SPDX-License-Identifier: BSD-3-Clause
"""CARMEN 2-D laser logs: parsing, bad lines, beam geometry, splits and extruded 3-D surveys."""

from __future__ import annotations

import gzip
import math
from pathlib import Path

import numpy as np
import pytest
from dronument.io import Cloud
from dronument.io.carmen import CarmenLog, read_carmen, scan_points, split_scans
from dronument.map import extrude_survey

HALF_M = 2.0  #: the synthetic room is the square [-2, 2] x [-2, 2]
POSES = [(0.0, 0.0, 0.0), (0.5, -0.3, 0.7), (-1.0, 1.0, -2.0), (0.2, 0.9, 3.0), (1.2, 1.1, -0.4)]


def _angles(n: int, rear: bool = False) -> np.ndarray:
    increment = math.pi / (n - 1) if n % 2 else math.pi / n
    return (math.pi / 2 if rear else -math.pi / 2) + increment * np.arange(n)


def _room_ranges(x: float, y: float, phi: np.ndarray) -> np.ndarray:
    """Exact distances from (x, y) along directions phi to the walls of the square room."""
    d = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    with np.errstate(divide="ignore"):
        tx = np.where(d[:, 0] > 0, (HALF_M - x) / d[:, 0], (-HALF_M - x) / d[:, 0])
        ty = np.where(d[:, 1] > 0, (HALF_M - y) / d[:, 1], (-HALF_M - y) / d[:, 1])
    return np.minimum(np.abs(tx), np.abs(ty))


def _flaser(n: int, pose, t: float, tag: str = "FLASER", ranges=None, rear: bool = False) -> str:
    x, y, th = pose
    if ranges is None:
        ranges = _room_ranges(x, y, th + _angles(n, rear))
    values = " ".join(r if isinstance(r, str) else repr(float(r)) for r in ranges)
    return f"{tag} {n} {values} {x!r} {y!r} {th!r} {x!r} {y!r} {th!r} {t!r} testhost {t!r}"


def _write(path: Path, lines: list[str], gz: bool = False, newline_at_end: bool = True) -> Path:
    text = "\n".join(lines) + ("\n" if newline_at_end else "")
    if gz:
        with gzip.open(path, "wt") as f:
            f.write(text)
    else:
        path.write_text(text)
    return path


def _room_log(
    tmp_path: Path, n: int = 361, name: str = "room.log", gz: bool = False, extra=()
) -> Path:
    lines = ["# CARMEN test log", "PARAM robot_frontlaser_offset 0.0 testhost 0"]
    for i, pose in enumerate(POSES):
        lines.append(
            f"ODOM {pose[0]!r} {pose[1]!r} {pose[2]!r} 0 0 0 {i + 0.5!r} testhost {i + 0.5!r}"
        )
        lines.append(_flaser(n, pose, float(i + 1)))
    return _write(tmp_path / name, lines + list(extra), gz=gz)


def _on_walls(xy: np.ndarray, tol: float) -> bool:
    return bool(np.all(np.abs(np.abs(xy).max(axis=1) - HALF_M) < tol))


def _expected_points(log: CarmenLog) -> np.ndarray:
    """Independent placement of every finite beam, from the stored (float32) ranges."""
    out = []
    for i in range(len(log)):
        x, y, th = log.pose[i]
        lx, ly = x + log.laser_offset_m * math.cos(th), y + log.laser_offset_m * math.sin(th)
        for b in range(log.n_beams):
            r = float(log.range_m[i, b])
            if math.isfinite(r):
                phi = th + log.angle_min_rad + b * log.angle_increment_rad
                out.append((lx + r * math.cos(phi), ly + r * math.sin(phi)))
    return np.array(out)


# ----------------------------------------------------------------------------------- synthetic logs


@pytest.mark.parametrize(
    "n, increment",
    [(361, math.pi / 360), (181, math.pi / 180), (180, math.pi / 180), (360, math.pi / 360)],
)
def test_scan_points_reproduce_the_room(tmp_path, n, increment):
    log = read_carmen(_room_log(tmp_path, n))
    assert len(log) == len(POSES) and log.n_beams == n
    assert log.angle_min_rad == pytest.approx(-math.pi / 2, abs=1e-15)
    assert log.angle_increment_rad == pytest.approx(increment, abs=1e-15)
    assert log.range_m.dtype == np.float32 and log.pose.dtype == np.float64
    np.testing.assert_allclose(log.pose, np.array(POSES), atol=0)
    np.testing.assert_allclose(log.odom_pose, np.array(POSES), atol=0)
    points = scan_points(log)
    assert points.shape == (len(POSES) * n, 2)
    # The geometry to 1e-9 against an independent placement of the stored ranges ...
    np.testing.assert_allclose(points, _expected_points(log), atol=1e-9, rtol=0)
    # ... and the walls to the float32 rounding of the ranges.
    assert _on_walls(points, 1e-6)
    per_scan = scan_points(log, indices=[1, 3], per_scan=True)
    assert len(per_scan) == 2 and all(p.shape == (n, 2) for p in per_scan)
    np.testing.assert_allclose(np.concatenate(per_scan), scan_points(log, [1, 3]), atol=0)
    assert log.stats["malformed"] == 0 and log.stats["unknown"] == {}
    assert log.stats["records"] == {"PARAM": 1, "ODOM": len(POSES), "FLASER": len(POSES)}
    assert len(log.odom["t_s"]) == len(POSES) and log.odom["pose"].shape == (len(POSES), 3)


def test_robot_and_laser_frames(tmp_path):
    log = read_carmen(_room_log(tmp_path, 181), laser_offset_m=0.25)
    local = scan_points(log, [0], frame="laser")
    r = log.range_m[0].astype(np.float64)
    np.testing.assert_allclose(
        local, np.stack([r * np.cos(log.angles_rad), r * np.sin(log.angles_rad)], 1), atol=1e-12
    )
    np.testing.assert_allclose(
        scan_points(log, [0], frame="robot"), local + [0.25, 0.0], atol=1e-12
    )
    np.testing.assert_allclose(log.laser_positions([0]), [[0.25, 0.0]], atol=1e-12)
    with pytest.raises(ValueError, match="frame"):
        scan_points(log, frame="map")


def test_gzip_reads_like_plain(tmp_path):
    plain = read_carmen(_room_log(tmp_path, 361, "a.log"))
    packed = read_carmen(_room_log(tmp_path, 361, "a.log.gz", gz=True))
    np.testing.assert_array_equal(plain.range_m, packed.range_m)
    np.testing.assert_array_equal(plain.pose, packed.pose)
    # Detected by content, not by name.
    renamed = tmp_path / "packed.txt"
    renamed.write_bytes((tmp_path / "a.log.gz").read_bytes())
    np.testing.assert_array_equal(read_carmen(renamed).range_m, plain.range_m)


def test_truncated_last_line_is_counted_not_fatal(tmp_path):
    path = _room_log(tmp_path, 361)
    cut = _flaser(361, (0.1, 0.1, 0.1), 99.0)[:1000]
    with open(path, "a") as f:
        f.write(cut)  # no newline: a file cut while being written
    log = read_carmen(path)
    assert len(log) == len(POSES)
    assert log.stats["malformed"] == 1
    line_no, reason = log.stats["malformed_lines"][0]
    assert line_no == 2 + 2 * len(POSES) + 1 and "truncated" in reason
    assert log.stats["records"]["FLASER"] == len(POSES) + 1


def test_unknown_and_ignored_records_are_counted(tmp_path):
    extra = [
        "FOO 1 2 3",
        "FOO",
        "SYNC tag",
        "NEFF 12.5",
        "RAWLASER1 0 -1.57 3.14 0.0087 81.9 0.01 0 1 1.0 0 1 h 1",
        "TRUEPOS 0 0 0 0 0 0 1 h 1",
        "",
        "   ",
    ]
    log = read_carmen(_room_log(tmp_path, 361, extra=extra))
    assert len(log) == len(POSES)
    assert log.stats["unknown"] == {"FOO": 2}
    assert log.stats["records"]["SYNC"] == 1 and log.stats["records"]["RAWLASER1"] == 1
    assert log.stats["empty_lines"] == 2 and log.stats["malformed"] == 0


def test_non_numeric_and_non_finite_fields(tmp_path):
    n = 181
    ranges = list(_room_ranges(0, 0, _angles(n)))
    bad_range = ranges[:10] + ["1.2.3"] + ranges[11:]
    nan_range = ranges[:5] + ["nan"] + ranges[6:]
    lines = [
        _flaser(n, (0.0, 0.0, 0.0), 1.0),
        _flaser(n, (0.0, 0.0, 0.0), 2.0, ranges=bad_range),
        _flaser(n, (0.0, 0.0, 0.0), 3.0).replace(" 3.0 testhost", " notanumber testhost"),
        _flaser(n, (0.0, 0.0, 0.0), 4.0, ranges=nan_range),
        _flaser(n, (float("nan"), 0.0, 0.0), 5.0),
        "FLASER abc 1 2 3",
        "ODOM 1 2 x 0 0 0 1 h 1",
        "PARAM",
    ]
    log = read_carmen(_write(tmp_path / "bad.log", lines))
    assert len(log) == 2 and list(log.t_s) == [1.0, 4.0]
    assert log.stats["malformed"] == 6
    reasons = dict(log.stats["malformed_lines"])
    assert "non-numeric range '1.2.3'" in reasons[2]
    assert "non-numeric" in reasons[3] and "non-finite" in reasons[5]
    assert "beam count 'abc'" in reasons[6] and "ODOM" in reasons[7] and "PARAM" in reasons[8]
    assert log.stats["nonfinite"] == 1 and np.isinf(log.range_m[1, 5])


def test_beams_beyond_max_range_and_non_positive(tmp_path):
    n = 361
    ranges = _room_ranges(0.0, 0.0, _angles(n))
    ranges[0], ranges[1] = 0.0, -1.0
    lines = ["PARAM robot_front_laser_max 2.5 h 0", _flaser(n, (0.0, 0.0, 0.0), 1.0, ranges=ranges)]
    log = read_carmen(_write(tmp_path / "max.log", lines))
    assert log.max_range_m == 2.5 and log.stats["max_range_source"] == "PARAM robot_front_laser_max"
    beyond = int(np.count_nonzero(ranges >= 2.5))
    assert beyond > 0 and log.stats["beams_beyond_max"] == beyond
    assert log.stats["nonpositive"] == 2
    assert np.count_nonzero(np.isinf(log.range_m)) == beyond + 2
    assert len(scan_points(log)) == n - beyond - 2
    # Without the PARAM: the SICK default; an explicit maximum overrides both.
    assert read_carmen(_write(tmp_path / "nomax.log", lines[1:])).max_range_m == pytest.approx(81.9)
    assert (
        read_carmen(_write(tmp_path / "nomax.log", lines), max_range_m=2.0).stats[
            "beams_beyond_max"
        ]
        > beyond
    )


def test_repeated_saturation_value_means_no_return(tmp_path):
    n = 180
    lines = []
    for i, pose in enumerate(POSES):
        ranges = _room_ranges(pose[0], pose[1], pose[2] + _angles(n))
        ranges[::4] = 81.83  # how some SICK logs mark "no return", below the 81.9 m default
        lines.append(_flaser(n, pose, float(i), ranges=ranges))
    log = read_carmen(_write(tmp_path / "sat.log", lines))
    assert log.max_range_m == pytest.approx(81.83)
    assert (
        log.stats["beams_beyond_max"] == len(POSES) * 45
        and "saturation" in log.stats["max_range_source"]
    )
    assert _on_walls(scan_points(log), 1e-6)


def test_missing_file_empty_and_scanless_logs(tmp_path):
    missing = tmp_path / "nowhere.log"
    with pytest.raises(FileNotFoundError, match="nowhere.log"):
        read_carmen(missing)
    with pytest.raises(ValueError, match="no usable front laser scan"):
        read_carmen(_write(tmp_path / "empty.log", [], newline_at_end=False))
    only_odom = _write(
        tmp_path / "odom.log", ["PARAM a 1 h 0", "ODOM 0 0 0 0 0 0 1 h 1", "RAWLASER1 junk"]
    )
    with pytest.raises(ValueError, match=r"odom\.log.*RAWLASER"):
        read_carmen(only_odom)
    with pytest.raises(ValueError, match="no usable rear laser"):
        read_carmen(_room_log(tmp_path), laser="rear")
    with pytest.raises(ValueError, match="laser must be"):
        read_carmen(_room_log(tmp_path), laser="left")


def test_corrupt_gzip_raises_value_error(tmp_path):
    good = _room_log(tmp_path, 361, "ok.log.gz", gz=True).read_bytes()
    broken = tmp_path / "broken.log.gz"
    broken.write_bytes(good[:20] + bytes(b ^ 0x5A for b in good[20:200]) + good[200:])
    with pytest.raises(ValueError, match="broken.log.gz.*gzip"):
        read_carmen(broken)
    cut = tmp_path / "cut.log.gz"
    cut.write_bytes(good[: len(good) // 2])
    with pytest.raises(ValueError, match="gzip"):
        read_carmen(cut)


def test_time_going_backwards_is_sorted_stably(tmp_path):
    times = [1.0, 3.0, 2.0, 2.0, 5.0]
    lines = [_flaser(181, pose, t) for pose, t in zip(POSES, times)]
    log = read_carmen(_write(tmp_path / "t.log", lines))
    assert list(log.t_s) == [1.0, 2.0, 2.0, 3.0, 5.0]
    assert list(log.line) == [1, 3, 4, 2, 5]
    np.testing.assert_array_equal(log.pose[1], POSES[2])
    assert log.stats["time_reversals"] == 1


def test_other_beam_counts_are_skipped(tmp_path):
    lines = [_flaser(361, pose, float(i)) for i, pose in enumerate(POSES)] + [
        _flaser(180, POSES[0], 9.0)
    ]
    log = read_carmen(_write(tmp_path / "mixed.log", lines))
    assert len(log) == len(POSES) and log.n_beams == 361
    assert log.stats["skipped_other_beam_count"] == 1 and log.stats["beam_counts"] == {
        361: 5,
        180: 1,
    }


def _robotlaser(tag: str, pose, t: float, n: int, forward_m: float) -> str:
    x, y, th = pose
    lx, ly = x + forward_m * math.cos(th), y + forward_m * math.sin(th)
    start, step = -math.pi / 2, math.pi / (n - 1)
    ranges = _room_ranges(lx, ly, th + start + step * np.arange(n))
    values = " ".join(repr(float(r)) for r in ranges)
    return (
        f"{tag} 0 {start!r} {math.pi!r} {step!r} 81.9 0.01 0 {n} {values} 2 10 20 "
        f"{lx!r} {ly!r} {th!r} {x!r} {y!r} {th!r} 0.1 0.0 0.5 0.2 0.3 {t!r} h {t!r}"
    )


def test_robotlaser_garbage_counts(tmp_path):
    good = _robotlaser("ROBOTLASER1", POSES[0], 1.0, 181, 0.0)
    tokens = good.split()
    bad_remissions = " ".join(tokens[:190] + ["inf"] + tokens[191:])
    bad_beams = " ".join(tokens[:8] + ["-3"] + tokens[9:])
    log = read_carmen(
        _write(tmp_path / "g.log", [good, bad_remissions, bad_beams, "ROBOTLASER1 0 1"])
    )
    assert len(log) == 1 and log.stats["malformed"] == 3
    reasons = dict(log.stats["malformed_lines"])
    assert (
        "remission count 'inf'" in reasons[2]
        and "beam count '-3'" in reasons[3]
        and "truncated" in reasons[4]
    )


def test_robotlaser1_logs(tmp_path):
    lines = ["PARAM robot_front_laser_max 81.9 h 0"] + [
        _robotlaser("ROBOTLASER1", pose, float(i), 181, 0.1) for i, pose in enumerate(POSES)
    ]
    lines.append(_robotlaser("ROBOTLASER1", POSES[0], 9.0, 181, 0.1)[:300])
    log = read_carmen(_write(tmp_path / "new.log", lines))
    assert (
        log.stats["laser_record"] == "ROBOTLASER1"
        and len(log) == len(POSES)
        and log.stats["malformed"] == 1
    )
    assert log.laser_offset_m == pytest.approx(0.1, abs=1e-12)
    np.testing.assert_allclose(log.pose, np.array(POSES), atol=1e-15)
    assert np.isnan(log.odom_pose).all()
    assert log.angle_increment_rad == pytest.approx(math.pi / 180)
    assert _on_walls(scan_points(log), 1e-6)


def test_rear_laser(tmp_path):
    lines = [_flaser(180, pose, float(i), tag="RLASER", rear=True) for i, pose in enumerate(POSES)]
    lines += [_flaser(361, pose, float(i)) for i, pose in enumerate(POSES[:2])]
    path = _write(tmp_path / "rear.log", lines)
    rear = read_carmen(path, laser="rear")
    assert len(rear) == len(POSES) and rear.angle_min_rad == pytest.approx(math.pi / 2)
    assert _on_walls(scan_points(rear), 1e-6)
    assert len(read_carmen(path)) == 2


@pytest.mark.parametrize("count", [2, 5, 6])
def test_split_scans_are_disjoint_and_cover(tmp_path, count):
    lines = [_flaser(181, POSES[i % len(POSES)], float(i)) for i in range(count)]
    log = read_carmen(_write(tmp_path / "s.log", lines))
    for mode in ("alternate", "halves"):
        a, b = split_scans(log, mode)
        assert len(a) and len(b) and not set(a) & set(b)
        np.testing.assert_array_equal(np.sort(np.concatenate([a, b])), np.arange(count))
    a, b = split_scans(log, "halves")
    assert log.t_s[a].max() <= log.t_s[b].min() and len(a) - len(b) in (0, 1)
    a, b = split_scans(log, "alternate")
    assert list(a) == list(range(0, count, 2))
    with pytest.raises(ValueError, match="mode"):
        split_scans(log, "random")


def test_split_needs_two_scans(tmp_path):
    with pytest.raises(ValueError, match="split"):
        split_scans(read_carmen(_write(tmp_path / "one.log", [_flaser(181, POSES[0], 0.0)])))


def test_extruded_room(tmp_path):
    log = read_carmen(_room_log(tmp_path, 361))
    cloud = extrude_survey(log, floor_z_m=-0.5, ceiling_z_m=2.5, spacing_m=0.1, plane_spacing_m=0.1)
    assert isinstance(cloud, Cloud) and cloud.points.dtype == np.float64
    z = cloud.points[:, 2]
    assert z.min() == -0.5 and z.max() == 2.5
    xy = cloud.points[:, :2]
    wall = np.abs(xy).max(axis=1) > HALF_M - 1e-3
    inner = ~wall
    # Walls: vertical columns at the walls, from the floor to the ceiling, at most spacing apart.
    assert _on_walls(xy[wall & (z > -0.5) & (z < 2.5)], 0.1)
    column = cloud.points[wall][np.all(np.isclose(xy[wall], xy[wall][0]), axis=1)]
    np.testing.assert_allclose(np.sort(column[:, 2]), np.linspace(-0.5, 2.5, 31), atol=1e-12)
    # Floor and ceiling: the observed interior, in full, at both heights.
    floor, ceiling = xy[inner & (z == -0.5)], xy[inner & (z == 2.5)]
    assert len(floor) == len(ceiling) and inner.sum() == len(floor) + len(ceiling)
    np.testing.assert_array_equal(floor, ceiling)
    cells = np.floor(floor / 0.1).astype(int)
    assert len({tuple(c) for c in cells}) == len(floor) and cells.min() >= -20 and cells.max() <= 19
    assert len(floor) >= 0.95 * 40 * 40
    # Stations: scan positions at mid-height; every point has one.
    assert cloud.station.min() >= 0 and cloud.station.max() < len(log)
    np.testing.assert_allclose(
        cloud.station_origins_m, np.column_stack([log.pose[:, :2], np.ones(len(log))])
    )
    assert len(extrude_survey(log, stations="none").station_origins_m) == 0


def test_extrusion_does_not_grow_with_repeated_scans(tmp_path):
    log = read_carmen(_room_log(tmp_path, 361))
    once = extrude_survey(log, spacing_m=0.1)
    many = extrude_survey(log, indices=np.tile(np.arange(len(log)), 6), spacing_m=0.1)
    assert len(many) == len(once)


def test_no_return_beams_open_floor_up_to_free_range(tmp_path):
    n = 181
    ranges = np.full(n, 100.0)
    ranges[90] = 1.0  # one return straight ahead
    log = read_carmen(
        _write(tmp_path / "open.log", [_flaser(n, (0.0, 0.0, 0.0), 0.0, ranges=ranges)])
    )
    cloud = extrude_survey(log, spacing_m=0.1, plane_spacing_m=0.1, free_range_m=1.5)
    plane = cloud.points[cloud.points[:, 2] == 0.0]
    reach = np.hypot(plane[:, 0], plane[:, 1])
    assert 1.3 < reach.max() <= 1.5 + 0.1 * math.sqrt(2)
    assert np.count_nonzero(plane[:, 1] < -1.0) > 0  # the half-disc in front, to both sides


def test_extrude_validation(tmp_path):
    log = read_carmen(_room_log(tmp_path, 181))
    for kwargs, message in [
        ({"floor_z_m": 1.0, "ceiling_z_m": 1.0}, "above the floor"),
        ({"floor_z_m": 2.0, "ceiling_z_m": 1.0}, "above the floor"),
        ({"ceiling_z_m": float("nan")}, "finite"),
        ({"spacing_m": 0.0}, "spacing_m"),
        ({"spacing_m": -0.1}, "spacing_m"),
        ({"plane_spacing_m": float("inf")}, "plane_spacing_m"),
        ({"free_range_m": 0}, "free_range_m"),
        ({"indices": [0, len(POSES)]}, r"indices must lie in \[0, 5\)"),
        ({"indices": [-1]}, "indices"),
        ({"indices": [0.5]}, "integers"),
        ({"indices": []}, "no scans"),
        ({"indices": np.ones(3, bool)}, "boolean"),
        ({"stations": "one"}, "stations"),
        ({"max_points": 1000}, "max_points"),
    ]:
        with pytest.raises(ValueError, match=message):
            extrude_survey(log, **kwargs)
    everything_far = tmp_path / "far.log"
    _write(everything_far, [_flaser(181, (0.0, 0.0, 0.0), 0.0, ranges=np.full(181, 90.0))])
    with pytest.raises(ValueError, match="no return"):
        extrude_survey(read_carmen(everything_far))


# ---------------------------------------------------------------------------------------- real logs


def _nearest_median_m(reference: np.ndarray, query: np.ndarray, cell_m: float = 0.02) -> float:
    """Median distance from query points to the reference, through a grid hash of cell centroids."""
    keys = np.floor(reference / cell_m).astype(np.int64)
    packed = keys[:, 0] * 100_000_000 + keys[:, 1]
    unique, inverse, counts = np.unique(packed, return_inverse=True, return_counts=True)
    sums = np.stack(
        [np.bincount(inverse, reference[:, 0]), np.bincount(inverse, reference[:, 1])], 1
    )
    centroid = sums / counts[:, None]
    q = np.floor(query / cell_m).astype(np.int64)
    best = np.full(len(query), np.inf)
    for dx in range(-3, 4):
        for dy in range(-3, 4):
            wanted = (q[:, 0] + dx) * 100_000_000 + q[:, 1] + dy
            pos = np.clip(np.searchsorted(unique, wanted), 0, len(unique) - 1)
            hit = unique[pos] == wanted
            best[hit] = np.minimum(best[hit], np.hypot(*(query[hit] - centroid[pos[hit]]).T))
    return float(np.median(best))


REAL = {  # name: scans, beams, increment, maximum range, time reversals
    "belgioioso": (395, 361, math.pi / 360, 80.99, 0),
    "intel": (910, 180, math.pi / 180, 81.83, 4),
    "aces": (440, 180, math.pi / 180, 50.0, 0),
    "csail": (406, 361, math.pi / 360, 50.0, 0),
    "freiburg-079": (4791, 360, math.pi / 360, 80.99, 0),
}


@pytest.mark.parametrize("name", sorted(REAL))
def test_real_logs_parse(shared_data, name):
    path = shared_data / "carmen" / f"{name}-corrected.log.gz"
    if not path.is_file():
        pytest.skip(f"{path} not found")
    scans, beams, increment, max_range, reversals = REAL[name]
    log = read_carmen(path)
    assert (len(log), log.n_beams) == (scans, beams)
    assert log.angle_increment_rad == pytest.approx(
        increment
    ) and log.angle_min_rad == pytest.approx(-math.pi / 2)
    assert log.max_range_m == pytest.approx(max_range)
    assert (
        log.stats["malformed"] == 0
        and log.stats["unknown"] == {}
        and log.stats["skipped_other_beam_count"] == 0
    )
    assert log.stats["records"]["FLASER"] == scans and log.stats["time_reversals"] == reversals
    assert (
        np.isfinite(log.pose).all() and np.isfinite(log.t_s).all() and np.all(np.diff(log.t_s) >= 0)
    )
    assert log.laser_offset_m == 0.0
    finite = np.isfinite(log.range_m)
    assert 0.9 < finite.mean() < 1.0 and log.range_m[finite].max() < max_range
    assert len(log.odom["t_s"]) == log.stats["records"]["ODOM"]


def test_intel_halves_overlap(shared_data):
    path = shared_data / "carmen" / "intel-corrected.log.gz"
    if not path.is_file():
        pytest.skip(f"{path} not found")
    log = read_carmen(path)
    first, second = split_scans(log, "halves")
    assert _nearest_median_m(scan_points(log, first), scan_points(log, second)) < 0.1


def test_belgioioso_extruded_survey(shared_data):
    path = shared_data / "carmen" / "belgioioso-corrected.log.gz"
    if not path.is_file():
        pytest.skip(f"{path} not found")
    log = read_carmen(path)
    cloud = extrude_survey(log, spacing_m=0.1, plane_spacing_m=0.2)
    z = cloud.points[:, 2]
    assert 200_000 < len(cloud) < 1_000_000 and z.min() == 0.0 and z.max() == 3.0
    assert np.isfinite(cloud.points).all() and cloud.station.min() >= 0
    walls = extrude_survey(
        log, spacing_m=0.1, plane_spacing_m=0.2, indices=np.arange(0, len(log), 2)
    )
    assert len(walls) < len(cloud)


def test_free_area_sparse_path_matches_dense(tmp_path):
    from dronument.map import extrude

    log = read_carmen(_room_log(tmp_path, 181))
    origin = log.laser_positions()
    dense_keys, dense_scan = extrude._free_cells(log, np.arange(len(log)), origin, 0.1, 10.0)
    sparse_keys, sparse_scan = extrude._free_cells(
        log, np.arange(len(log)), origin, 0.1, 10.0, dense_limit=0
    )
    np.testing.assert_array_equal(dense_keys, sparse_keys)
    assert np.mean(dense_scan == sparse_scan) > 0.95  # equal but for ties between scans


def test_extruded_room_prepares_a_map(tmp_path):
    from dronument.map import PrepareParams, prepare_map

    log = read_carmen(_room_log(tmp_path, 361))
    cloud = extrude_survey(log, floor_z_m=0.0, ceiling_z_m=2.5)
    prepared = prepare_map([cloud], PrepareParams(granularity_m=0.1), progress=False)
    np.testing.assert_allclose(prepared.ground_normal, [0, 0, 1], atol=1e-2)
    assert prepared.ground_offset_m == pytest.approx(0.0, abs=0.05)
    octree = prepared.octree
    # Free space carved along the station-to-point segments; walls occupied.
    assert list(octree.occupancy([[0.0, 0.0, 1.2], [1.0, -1.0, 0.5], [-1.2, 1.3, 2.0]])) == [
        0,
        0,
        0,
    ]
    east = [[HALF_M - 0.05, 0.3, 1.2], [HALF_M + 0.05, 0.3, 1.2]]
    south = [[0.5, -HALF_M - 0.05, 2.2], [0.5, -HALF_M + 0.05, 2.2]]
    for across in (east, south):
        assert (
            octree.occupancy(across).max() == 1
        )  # the wall's voxel, on one side of the exact wall
    hits = octree.cast_rays(
        [0.0, 0.0, 1.2], [[1, 0, 0], [0, -1, 0], [-1, 0, 0.2]], max_range_m=10.0
    )
    assert hits.hit.all() and np.all(np.abs(hits.range_m[:2] - HALF_M) < 0.15)
