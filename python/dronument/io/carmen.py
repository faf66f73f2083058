# SPDX-License-Identifier: BSD-3-Clause
"""2-D laser logs in CARMEN format (3-D survey clouds are extruded from them by
:func:`dronument.map.extrude_survey`).

A CARMEN log is a text file (plain or gzip) of one record per line. The records read here:

* ``FLASER n r1 .. rn x y theta odom_x odom_y odom_theta ipc_timestamp ipc_hostname
  logger_timestamp``: a front-laser scan with its pose ``x y theta`` (SLAM-corrected in
  corrected logs; see "Laser position" below) and the odometry pose; ``RLASER`` has the same
  layout for the rear laser.
* ``ROBOTLASER1`` / ``ROBOTLASER2`` (newer logs): ``laser_type start_angle field_of_view
  angular_resolution maximum_range accuracy remission_mode n r1 .. rn m e1 .. em laser_x laser_y
  laser_theta robot_x robot_y robot_theta tv rv forward_safety_dist side_safety_dist turn_axis
  timestamp host logger_timestamp``; used for the front (rear) laser when a log has no FLASER
  (RLASER).
* ``ODOM x y theta tv rv accel ipc_timestamp host logger_timestamp`` and ``PARAM name value ...``.

``RAWLASER1..4`` (no pose), ``SYNC``, ``TRUEPOS``, ``NEFF``, ``LASER3/4``, ``ROBOTLASER0`` and
``REMISSIONLASER*`` are recognised and counted but not used; ``#`` lines are comments. Anything else
is counted per record name as unknown. A line that cannot be read (too few fields, as in the last
line of a cut file, a non-numeric or non-finite field where a number or pose is needed) is counted
as malformed, its line number and reason kept for the first few, and skipped: reading never fails
on a bad line.

Beam angles (robot frame, counter-clockwise, 0 = the robot's heading). FLASER/RLASER records carry
no angles; they are those of a SICK LMS with a 180 degree field of view centred on the heading
(rear laser: on the heading + pi): ``angle_min = -pi/2`` (rear: ``+pi/2``) and beam i at
``angle_min + i * increment``, where ``increment = pi / (n - 1)`` for an odd beam count (181, 361:
both ends of the field of view are beams) and ``pi / n`` for an even one (180, 360: the last beam
is one increment short of +pi/2, as CARMEN's own tools place them). ROBOTLASER records give
``start_angle`` and ``angular_resolution`` themselves.

Laser position: the laser sits ``laser_offset_m`` ahead of ``pose`` along its heading. CARMEN
writes the laser's pose (the robot pose moved by PARAM ``robot_frontlaser_offset``) as the first
pose of FLASER/RLASER records, so for them the offset is 0 by default and the PARAM value is only
reported (``stats["laser_offset_param_m"]``): on the real logs with a -0.04 m PARAM offset
(Belgioioso, Freiburg 079) the scans agree best with each other without moving the laser again.
ROBOTLASER records give both poses: ``pose`` is the robot pose and the offset the median forward
distance of the laser pose from it. ``read_carmen(laser_offset_m=...)`` sets it explicitly.
The maximum range is PARAM ``robot_front_laser_max`` (rear: ``robot_rear_laser_max``), else the
ROBOTLASER ``maximum_range``, else 81.9 m (SICK). Some logs mark "no return" with a saturation
value below that (81.83 m, 50 m): when the largest range of a log is repeated on many beams, it is
taken as the maximum range (see ``stats["max_range_source"]``). Ranges at or beyond the maximum,
zero, negative or non-finite mean "no return" and are stored as +inf.
"""

from __future__ import annotations

import gzip
import math
import zlib
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Optional, Sequence, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

PathLike = Union[str, Path]

SICK_MAX_RANGE_M = 81.9  #: default maximum range when a log does not state one
MALFORMED_KEPT = 20  #: how many malformed lines are kept (line number and reason) in stats
SATURATION_MIN_RANGE_M = 20.0  #: a repeated largest range below this is never taken as "no return"
SATURATION_MIN_SHARE = (
    1e-3  #: ... nor one repeated on fewer than this share of all beams (and 20 beams)
)

_IGNORED = frozenset(
    {
        "SYNC",
        "TRUEPOS",
        "NEFF",
        "LASER3",
        "LASER4",
        "ROBOTLASER0",
        "RAWLASER1",
        "RAWLASER2",
        "RAWLASER3",
        "RAWLASER4",
        "REMISSIONLASER1",
        "REMISSIONLASER2",
        "REMISSIONLASER3",
        "REMISSIONLASER4",
        "GPSNMEA",
        "GPSGGA",
        "GPSRMC",
        "SONAR",
        "BUMPER",
        "SCANMARK",
        "POSITIONLASER",
        "VECTORMOVE",
        "ROBOTVELOCITY",
        "FOLLOWTRAJECTORY",
        "BASEVELOCITY",
    }
)


@dataclass(frozen=True)
class CarmenScan:
    """One laser scan of a :class:`CarmenLog` (a view of its arrays)."""

    t_s: float
    range_m: NDArray[np.float32]
    pose: NDArray[np.float64]
    odom_pose: NDArray[np.float64]


@dataclass(frozen=True)
class CarmenLog:
    """The laser scans of one CARMEN log (one laser), sorted by time, with poses and odometry.

    ``range_m`` is scans x beams (+inf: no return); ``pose`` and ``odom_pose`` are N x 3 (x, y,
    theta) in metres and radians; ``line`` is the 1-based line of each scan in the file. Timestamps
    of some logs are printed with six significant digits only (about 1e4 s resolution for epoch
    times), so scans can share a time; sorting is stable, so they stay in file order.

    ``odom`` holds the ODOM records in file order, not sorted: ``t_s``, ``pose`` (N x 3), ``tv``,
    ``rv``, ``accel``. Pose-corrected logs insert after each scan an ODOM record with time 0 that
    repeats the scan's corrected pose (counted in ``stats["odom_zero_time"]``); select
    ``odom["t_s"] != 0`` for the odometry as it was recorded.

    ``stats``: ``records`` (lines per known record type, malformed ones included), ``unknown``
    (lines per unknown record name), ``malformed`` and ``malformed_lines`` (the first
    (line, reason) pairs), ``beam_counts`` and ``skipped_other_beam_count`` (scans of another
    beam count than the dominant one, dropped), ``beams_beyond_max``, ``nonpositive`` and
    ``nonfinite`` (ranges stored as +inf), ``max_range_source``, ``time_reversals`` (scans whose
    time is earlier than the previous one's in the file), ``odom_time_reversals``,
    ``odom_zero_time``, ``params_redefined`` (PARAMs given several values: the last is kept) and
    ``laser_offset_param_m``.
    """

    t_s: NDArray[np.float64]
    range_m: NDArray[np.float32]
    angle_min_rad: float
    angle_increment_rad: float
    max_range_m: float
    pose: NDArray[np.float64]
    odom_pose: NDArray[np.float64]
    laser_offset_m: float
    odom: dict[str, NDArray[np.float64]]
    params: dict[str, str]
    source: str
    stats: dict = field(default_factory=dict)
    laser: str = "front"
    line: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, np.int64))

    def __len__(self) -> int:
        return len(self.t_s)

    @property
    def n_beams(self) -> int:
        """Beams per scan."""
        return int(self.range_m.shape[1])

    @property
    def angles_rad(self) -> NDArray[np.float64]:
        """The beam angles in the robot frame (0 = heading, counter-clockwise)."""
        return self.angle_min_rad + self.angle_increment_rad * np.arange(
            self.n_beams, dtype=np.float64
        )

    def laser_positions(self, indices: Optional[ArrayLike] = None) -> NDArray[np.float64]:
        """The laser's x, y in the world (the corrected pose moved by the forward offset), K x 2."""
        idx = scan_indices(self, indices)
        pose = self.pose[idx]
        return pose[:, :2] + self.laser_offset_m * np.stack(
            [np.cos(pose[:, 2]), np.sin(pose[:, 2])], axis=1
        )

    def scan(self, i: int) -> CarmenScan:
        """Scan i (in time order)."""
        return CarmenScan(float(self.t_s[i]), self.range_m[i], self.pose[i], self.odom_pose[i])


# ------------------------------------------------------------------------------------------ reading


class _Stats:
    def __init__(self) -> None:
        self.lines = 0
        self.comments = 0
        self.empty = 0
        self.records: Counter[str] = Counter()
        self.unknown: Counter[str] = Counter()
        self.malformed = 0
        self.malformed_lines: list[tuple[int, str]] = []

    def bad(self, line_no: int, tag: str, reason: str) -> None:
        self.malformed += 1
        if len(self.malformed_lines) < MALFORMED_KEPT:
            self.malformed_lines.append((line_no, f"{tag}: {reason}"))


def _lines(path: Path) -> Iterator[str]:
    with open(path, "rb") as probe:
        magic = probe.read(2)
    if magic == b"\x1f\x8b":
        try:
            with gzip.open(path, "rt", encoding="utf-8", errors="replace") as f:
                yield from f
        except (OSError, EOFError, zlib.error) as error:
            raise ValueError(
                f"'{path}' is a damaged gzip file ({error}); hint: re-copy it, or recover its "
                f"readable part with `zcat '{path}' > log.txt` and read that"
            ) from None
    else:
        with open(path, "r", encoding="utf-8", errors="replace") as f:
            yield from f


def _count(token: str, what: str = "beam count", least: int = 1) -> int:
    value = float(token) if _is_float(token) else math.nan
    if not value.is_integer() or not least <= value < 1e6:
        raise ValueError(f"{what} '{token[:20]}' is not an integer of at least {least}")
    return int(value)


def _floats(tokens: Sequence[str], what: str) -> NDArray[np.float64]:
    try:
        return np.array(tokens, dtype=np.float64)
    except ValueError:
        bad = next(t for t in tokens if not _is_float(t))
        raise ValueError(f"non-numeric {what} '{bad[:20]}'") from None


def _is_float(token: str) -> bool:
    try:
        float(token)
        return True
    except ValueError:
        return False


def _parse_flaser(tokens: list[str]) -> dict:
    if len(tokens) < 2:
        raise ValueError("truncated: no beam count")
    n = _count(tokens[1])
    need = n + 11
    if len(tokens) < need:
        raise ValueError(f"truncated: {len(tokens)} fields, {need} expected for {n} beams")
    ranges = _floats(tokens[2 : 2 + n], "range")
    tail = _floats(tokens[2 + n : 9 + n], "pose or timestamp")
    if not np.isfinite(tail).all():
        raise ValueError("non-finite pose or timestamp")
    return {
        "n": n,
        "ranges": ranges,
        "pose": tail[0:3],
        "odom": tail[3:6],
        "t": tail[6],
        "geometry": None,
    }


def _parse_robotlaser(tokens: list[str]) -> dict:
    if len(tokens) < 9:
        raise ValueError(f"truncated: {len(tokens)} fields before the beam count")
    head = _floats(tokens[2:8], "laser setting")
    n = _count(tokens[8])
    if len(tokens) < n + 10:
        raise ValueError(
            f"truncated: {len(tokens)} fields, more than {n + 10} expected for {n} beams"
        )
    m = _count(tokens[9 + n], "remission count", least=0)
    need = n + m + 24
    if len(tokens) < need:
        raise ValueError(
            f"truncated: {len(tokens)} fields, {need} expected for {n} beams, {m} remissions"
        )
    ranges = _floats(tokens[9 : 9 + n], "range")
    tail = _floats(tokens[10 + n + m : 10 + n + m + 12], "pose or timestamp")
    if not (np.isfinite(tail).all() and np.isfinite(head[[0, 2, 3]]).all()):
        raise ValueError("non-finite pose, angle or timestamp")
    laser_pose, robot_pose = tail[0:3], tail[3:6]
    dx, dy = laser_pose[:2] - robot_pose[:2]
    forward = dx * math.cos(robot_pose[2]) + dy * math.sin(robot_pose[2])
    return {
        "n": n,
        "ranges": ranges,
        "pose": robot_pose,
        "odom": np.full(3, np.nan),
        "t": tail[11],
        "geometry": (float(head[0]), float(head[2])),
        "max_range": float(head[3]),
        "offset": forward,
    }


def _parse_odom(tokens: list[str]) -> NDArray[np.float64]:
    if len(tokens) < 10:
        raise ValueError(f"truncated: {len(tokens)} fields, 10 expected")
    values = _floats(tokens[1:8], "field")
    if not np.isfinite(values).all():
        raise ValueError("non-finite field")
    return values


def _beam_geometry(n: int, rear: bool) -> tuple[float, float]:
    increment = math.pi / (n - 1) if n % 2 and n > 1 else math.pi / n
    return (math.pi / 2 if rear else -math.pi / 2), increment


_LASER_TAGS = {"front": ("FLASER", "ROBOTLASER1"), "rear": ("RLASER", "ROBOTLASER2")}
_LASER_RECORDS = ("FLASER", "RLASER", "ROBOTLASER1", "ROBOTLASER2")


@dataclass
class _Records:
    """What the line loop of :func:`read_carmen` collects for one laser."""

    old_tag: str  #: FLASER or RLASER
    new_tag: str  #: ROBOTLASER1 or ROBOTLASER2
    stats: _Stats = field(default_factory=_Stats)
    params: dict[str, str] = field(default_factory=dict)
    redefined: dict[str, list[str]] = field(default_factory=dict)
    scans: dict[str, list[tuple[int, dict]]] = field(default_factory=dict)
    odom_rows: list[NDArray[np.float64]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.scans = {self.old_tag: [], self.new_tag: []}


@dataclass(frozen=True)
class _Ranges:
    """The kept scans' ranges with "no return" set to +inf, and what was set so."""

    range_m: NDArray[np.float64]
    max_range_m: float
    max_source: str
    beyond: NDArray[np.bool_]
    nonpositive: NDArray[np.bool_]
    nonfinite: NDArray[np.bool_]


def _check_arguments(
    path: Path, laser: str, max_range_m: Optional[float], laser_offset_m: Optional[float]
) -> None:
    if laser not in ("front", "rear"):
        raise ValueError(f"laser must be 'front' or 'rear', got {laser!r}")
    if not path.is_file():
        raise FileNotFoundError(f"no CARMEN log file at '{path}'")
    if max_range_m is not None and not (math.isfinite(max_range_m) and max_range_m > 0):
        raise ValueError(f"max_range_m must be a positive number of metres, got {max_range_m}")
    if laser_offset_m is not None and not math.isfinite(laser_offset_m):
        raise ValueError(f"laser_offset_m must be a finite number of metres, got {laser_offset_m}")


def _read_records(path: Path, old_tag: str, new_tag: str) -> _Records:
    records = _Records(old_tag, new_tag)
    for line_no, raw in enumerate(_lines(path), start=1):
        records.stats.lines += 1
        _read_line(records, line_no, raw.split())
    return records


def _read_line(records: _Records, line_no: int, tokens: list[str]) -> None:
    """Count one line in ``records.stats`` and keep what it holds."""
    stats = records.stats
    if not tokens:
        stats.empty += 1
        return
    tag = tokens[0]
    if tag.startswith("#"):
        stats.comments += 1
    elif tag in (records.old_tag, records.new_tag):
        stats.records[tag] += 1
        _read_scan(records, line_no, tag, tokens)
    elif tag == "ODOM":
        stats.records[tag] += 1
        try:
            records.odom_rows.append(_parse_odom(tokens))
        except ValueError as error:
            stats.bad(line_no, tag, str(error))
    elif tag == "PARAM":
        stats.records[tag] += 1
        _read_param(records, line_no, tokens)
    elif tag in _IGNORED or tag in _LASER_RECORDS:
        stats.records[tag] += 1
    else:
        stats.unknown[tag[:40]] += 1


def _read_scan(records: _Records, line_no: int, tag: str, tokens: list[str]) -> None:
    parse = _parse_flaser if tag == records.old_tag else _parse_robotlaser
    try:
        record = parse(tokens)
    except (ValueError, IndexError) as error:
        records.stats.bad(line_no, tag, str(error))
        return
    records.scans[tag].append((line_no, record))


def _read_param(records: _Records, line_no: int, tokens: list[str]) -> None:
    if len(tokens) < 3:
        records.stats.bad(line_no, "PARAM", "truncated: no value")
        return
    name, value = tokens[1], tokens[2]
    params = records.params
    if name in params and params[name] != value:
        records.redefined.setdefault(name, [params[name]]).append(value)
    params[name] = value


def _usable_scans(path: Path, laser: str, records: _Records) -> tuple[str, list[tuple[int, dict]]]:
    """The record type used (FLASER/RLASER if any, else ROBOTLASER) and its scans, or raise."""
    old_tag, new_tag = records.old_tag, records.new_tag
    used_tag = old_tag if records.scans[old_tag] else new_tag
    found = records.scans[used_tag]
    if not found:
        stats = records.stats
        summary = (
            ", ".join(f"{k} {v}" for k, v in sorted(stats.records.items())) or "no known records"
        )
        raise ValueError(
            f"'{path}' holds no usable {laser} laser scan ({stats.lines} lines: {summary}; "
            f"{stats.malformed} malformed). Hint: the reader needs {old_tag} or {new_tag} records, "
            "which carry the robot pose; RAWLASER records carry none"
        )
    return used_tag, found


def _layout(record: dict) -> tuple:
    """A scan's beam layout: its beam count, and for ROBOTLASER its (rounded) angles too."""
    geometry = record["geometry"]
    return record["n"], geometry and (round(geometry[0], 6), round(geometry[1], 9))


def _dominant_layout(
    found: list[tuple[int, dict]],
) -> tuple[Counter, list[tuple[int, dict]]]:
    """The scans per layout, and the scans of the most common one (in file order)."""
    layouts = Counter(_layout(rec) for _, rec in found)
    layout = layouts.most_common(1)[0][0]
    return layouts, [(ln, rec) for ln, rec in found if _layout(rec) == layout]


def _beam_angles(kept: list[tuple[int, dict]], old: bool, laser: str) -> tuple[float, float]:
    """angle_min and increment: SICK defaults for FLASER/RLASER, as recorded for ROBOTLASER."""
    if old:
        return _beam_geometry(kept[0][1]["n"], rear=laser == "rear")
    return kept[0][1]["geometry"]


def _log_max_range(
    kept: list[tuple[int, dict]], used_tag: str, old: bool, laser: str, params: dict[str, str]
) -> tuple[float, str]:
    """The maximum range the log states (PARAM, else ROBOTLASER, else SICK) and its source."""
    param_max = params.get(f"robot_{laser}_laser_max")
    if param_max is not None and _is_float(param_max) and 0 < float(param_max) < math.inf:
        return float(param_max), f"PARAM robot_{laser}_laser_max"
    if old:
        return SICK_MAX_RANGE_M, "default SICK 81.9 m"
    return float(np.median([rec["max_range"] for _, rec in kept])), f"{used_tag} maximum_range"


def _saturation_max_range(
    valid: NDArray[np.float64], n_ranges: int, log_max: float, log_source: str
) -> tuple[float, str]:
    """The largest valid range if it is repeated on many beams (a "no return" value), else the
    log's maximum range; with its source."""
    if valid.size:
        top = valid.max()
        repeats = int(np.count_nonzero(valid == top))
        if top >= SATURATION_MIN_RANGE_M and repeats >= max(20, SATURATION_MIN_SHARE * n_ranges):
            return float(top), (
                f"saturation value {top:g} m on {repeats} beams (log maximum {log_max:g} m)"
            )
    return log_max, log_source


def _no_return_ranges(
    kept: list[tuple[int, dict]], log_max: float, log_source: str, max_range_m: Optional[float]
) -> _Ranges:
    """The kept scans' ranges (scans x beams) with beams beyond the maximum range, non-positive
    and non-finite ones set to +inf."""
    ranges = np.stack([rec["ranges"] for _, rec in kept]).astype(np.float64)
    nonfinite = ~np.isfinite(ranges)
    nonpositive = ranges <= 0
    if max_range_m is not None:
        max_range, max_source = float(max_range_m), "argument max_range_m"
    else:
        valid = ranges[~nonfinite & ~nonpositive & (ranges < log_max)]
        max_range, max_source = _saturation_max_range(valid, ranges.size, log_max, log_source)
    beyond = ~nonfinite & (ranges >= max_range)
    ranges[nonfinite | nonpositive | beyond] = np.inf
    return _Ranges(ranges, max_range, max_source, beyond, nonpositive, nonfinite)


def _laser_offset(
    kept: list[tuple[int, dict]], old: bool, laser_offset_m: Optional[float]
) -> float:
    """The laser's forward offset: the argument, else 0 for FLASER/RLASER (their pose is the
    laser's), else the median ROBOTLASER offset."""
    if laser_offset_m is not None:
        return float(laser_offset_m)
    if old:
        return 0.0
    return float(np.median([rec["offset"] for _, rec in kept]))


def _offset_param(params: dict[str, str], laser: str) -> Optional[float]:
    value = params.get(f"robot_{laser}laser_offset")
    return float(value) if value is not None and _is_float(value) else None


def _beam_counts(layouts: Counter, old: bool) -> dict:
    if old:
        return {k[0]: v for k, v in layouts.items()}
    return {f"{k[0]} beams, start {k[1][0]:g}, step {k[1][1]:g}": v for k, v in layouts.items()}


def _log_stats(
    records: _Records,
    used_tag: str,
    layouts: Counter,
    n_found: int,
    ranges: _Ranges,
    t: NDArray[np.float64],
    odom: NDArray[np.float64],
    laser: str,
) -> dict:
    """``CarmenLog.stats``."""
    stats = records.stats
    return {
        "lines": stats.lines,
        "records": dict(stats.records),
        "unknown": dict(stats.unknown),
        "comments": stats.comments,
        "empty_lines": stats.empty,
        "malformed": stats.malformed,
        "malformed_lines": stats.malformed_lines,
        "laser_record": used_tag,
        "beam_counts": _beam_counts(layouts, used_tag == records.old_tag),
        "skipped_other_beam_count": n_found - len(t),
        "scans": len(t),
        "beams_beyond_max": int(np.count_nonzero(ranges.beyond)),
        "nonpositive": int(np.count_nonzero(ranges.nonpositive)),
        "nonfinite": int(np.count_nonzero(ranges.nonfinite)),
        "max_range_source": ranges.max_source,
        "time_reversals": int(np.count_nonzero(np.diff(t) < 0)),
        "odom_time_reversals": int(np.count_nonzero(np.diff(odom[:, 6]) < 0)),
        "odom_zero_time": int(np.count_nonzero(odom[:, 6] == 0)),
        "params_redefined": records.redefined,
        "laser_offset_param_m": _offset_param(records.params, laser),
    }


def _odom_streams(odom: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
    """``CarmenLog.odom`` from the ODOM rows (x y theta tv rv accel t)."""
    return {
        "t_s": odom[:, 6].copy(),
        "pose": odom[:, 0:3].copy(),
        "tv": odom[:, 3].copy(),
        "rv": odom[:, 4].copy(),
        "accel": odom[:, 5].copy(),
    }


def _sorted_log(
    path: Path,
    laser: str,
    params: dict[str, str],
    kept: list[tuple[int, dict]],
    t: NDArray[np.float64],
    odom: NDArray[np.float64],
    ranges: _Ranges,
    angles: tuple[float, float],
    offset: float,
    stats: dict,
) -> CarmenLog:
    """The CarmenLog of the kept scans (scan times `t`), sorted stably by time."""
    order = np.argsort(t, kind="stable")
    return CarmenLog(
        t_s=t[order],
        range_m=ranges.range_m[order].astype(np.float32),
        angle_min_rad=float(angles[0]),
        angle_increment_rad=float(angles[1]),
        max_range_m=ranges.max_range_m,
        pose=np.array([rec["pose"] for _, rec in kept])[order],
        odom_pose=np.array([rec["odom"] for _, rec in kept])[order],
        laser_offset_m=offset,
        odom=_odom_streams(odom),
        params=params,
        source=str(path),
        stats=stats,
        laser=laser,
        line=np.array([ln for ln, _ in kept], np.int64)[order],
    )


def read_carmen(
    path: PathLike,
    laser: str = "front",
    max_range_m: Optional[float] = None,
    laser_offset_m: Optional[float] = None,
) -> CarmenLog:
    """Read the scans of one laser of a CARMEN log (plain text or gzip, detected by content).

    `laser` is "front" (FLASER, else ROBOTLASER1) or "rear" (RLASER, else ROBOTLASER2).
    `max_range_m` and `laser_offset_m` override the log's maximum range and the laser's forward
    offset from ``pose`` (see the module docstring for how they are found otherwise). Bad lines are
    counted in ``stats`` and skipped. Raises FileNotFoundError for a missing file, ValueError for
    a damaged gzip file or a log without a usable scan of that laser.
    """
    path = Path(path)
    _check_arguments(path, laser, max_range_m, laser_offset_m)
    records = _read_records(path, *_LASER_TAGS[laser])
    used_tag, found = _usable_scans(path, laser, records)
    layouts, kept = _dominant_layout(found)
    old = used_tag == records.old_tag
    log_max, log_source = _log_max_range(kept, used_tag, old, laser, records.params)
    ranges = _no_return_ranges(kept, log_max, log_source, max_range_m)
    t = np.array([rec["t"] for _, rec in kept])
    odom = np.array(records.odom_rows).reshape(-1, 7)
    stats = _log_stats(records, used_tag, layouts, len(found), ranges, t, odom, laser)
    return _sorted_log(
        path,
        laser,
        records.params,
        kept,
        t,
        odom,
        ranges,
        angles=_beam_angles(kept, old, laser),
        offset=_laser_offset(kept, old, laser_offset_m),
        stats=stats,
    )


# --------------------------------------------------------------------------------- scans and points


def scan_indices(log: CarmenLog, indices: Optional[ArrayLike]) -> NDArray[np.int64]:
    """Scan indices into `log` from None (all), a boolean mask or integer indices, checked."""
    n = len(log)
    if indices is None:
        return np.arange(n, dtype=np.int64)
    idx = np.asarray(indices)
    if idx.dtype == bool:
        if idx.shape != (n,):
            raise ValueError(
                f"a boolean scan mask must have one entry per scan ({n}), got shape {idx.shape}"
            )
        return np.flatnonzero(idx)
    if idx.size == 0:
        return np.zeros(0, np.int64)
    if idx.ndim != 1 or not np.issubdtype(idx.dtype, np.integer):
        raise ValueError(
            f"scan indices must be a 1-D array of integers, got {idx.dtype} of shape {idx.shape}"
        )
    if idx.min() < 0 or idx.max() >= n:
        raise ValueError(f"scan indices must lie in [0, {n}), got {idx.min()} .. {idx.max()}")
    return idx.astype(np.int64)


def split_scans(
    log: CarmenLog, mode: str = "alternate"
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Two disjoint sets of scan indices covering the log: one to build a map, one to localize in
    it.

    "alternate": even and odd scans (both span the whole run). "halves": the first half by time
    and the second (the first has the extra scan of an odd count).
    """
    n = len(log)
    if n < 2:
        raise ValueError(f"cannot split {n} scan(s) in two")
    all_idx = np.arange(n, dtype=np.int64)
    if mode == "alternate":
        return all_idx[0::2], all_idx[1::2]
    if mode == "halves":
        half = (n + 1) // 2
        return all_idx[:half], all_idx[half:]
    raise ValueError(f"mode must be 'alternate' or 'halves', got {mode!r}")


def scan_returns(log: CarmenLog, idx: NDArray[np.int64], frame: str):
    """The finite beams of scans `idx` in `frame`: xy, scan (position in idx), range, beam; laser
    origins."""
    if frame in ("world", "odom"):
        pose = (log.pose if frame == "world" else log.odom_pose)[idx]
    elif frame in ("robot", "laser"):
        pose = np.zeros((len(idx), 3))
    else:
        raise ValueError(f"frame must be 'world', 'odom', 'robot' or 'laser', got {frame!r}")
    offset = 0.0 if frame == "laser" else log.laser_offset_m
    heading = np.stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])], axis=1)
    origin = pose[:, :2] + offset * heading
    ranges = log.range_m[idx]
    scan, beam = np.nonzero(np.isfinite(ranges))
    r = ranges[scan, beam].astype(np.float64)
    phi = pose[scan, 2] + log.angles_rad[beam]
    xy = origin[scan] + r[:, None] * np.stack([np.cos(phi), np.sin(phi)], axis=1)
    return xy, scan, r, beam, origin


def scan_points(
    log: CarmenLog,
    indices: Optional[ArrayLike] = None,
    frame: str = "world",
    per_scan: bool = False,
) -> Union[NDArray[np.float64], list[NDArray[np.float64]]]:
    """The returns (finite beams) of the selected scans as x, y points.

    `frame`: "world" (the corrected pose, laser at its forward offset), "odom" (the odometry pose),
    "robot" (the robot frame) or "laser" (the laser's own frame). Returns one K x 2 array, or with
    `per_scan` a list of one array per selected scan.
    """
    idx = scan_indices(log, indices)
    xy, scan, _, _, _ = scan_returns(log, idx, frame)
    if not per_scan:
        return xy
    return np.split(xy, np.cumsum(np.bincount(scan, minlength=len(idx)))[:-1])
