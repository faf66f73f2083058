# SPDX-License-Identifier: BSD-3-Clause
"""Fault campaigns: scenarios that break something in a closed-loop flight (a sensor, the
localization, the battery, a rotor, the reference, the operator link), each with the reaction
the supervisor must choose and a deadline, flown over seeds in the church with people and dust.

A spec is YAML (the default ships with the package, ``dronument/eval/data/faults.yaml``)::

    name: default
    seeds: 20                     # per scenario, counting up from first_seed
    nominal: {flights: 100, gust_every: 4}   # fault-free flights: none may see a reaction
    scenarios:
      - name: lidar_loss
        fault: {kind: stream_loss, stream: lidar, onset_s: 14}
        expect: land              # the first reaction (hold or above; warn if only warnings)
        detect: [sensor_timeout]  # the checks whose firing counts as the detection
        deadline_s: 1.0           # the reaction is enforced by onset + deadline

Fault kinds: those of `FaultKind` (stream_loss, stream_freeze, stream_blank, stream_rate_drop,
estimate_drift, estimate_jump, estimate_nan, covariance_growth, battery_sag, motor_loss,
reference_runaway, false_fix)
and five that act on the flight around the loop: ``operator_command`` (the operator sends
`command` at the onset), ``link_loss`` (the operator link goes silent), ``battery_soc`` (the
pack starts at state of charge `size`), ``geofence`` (the height limit is set `size` m above
the highest point of the mission and the reference then climbs at 0.5 m/s) and
``person_under`` (a person walks down the nave and passes under the vehicle at the onset: the
down rangefinder sees the head, nothing may react). A runaway's
`direction` may be ``nearest_wall`` (the nearest mapped surface from where the reference is at
the onset, on the floor plan) or ``up``; onsets are seconds after the reference's start.

Each run gives a row: detected, detection latency (the first firing of a `detect` check after
the onset), the reaction and the expected one, the delay from the supervisor demanding the
expected reaction to enforcing it (0 within the 10 ms cycle), the time to safe (touchdown for
landings and returns, the vehicle at rest for holds), the landing error of in-place landings
(touchdown against the true position at the reaction, or against the clear spot a controlled
landing moved to when the map shows furniture under the vehicle; the move is
`landing_moved_m`; `landing_holds` and `landing_replans`: how often a controlled landing held
level because its estimate was in doubt, and was laid out again after), the least clearance of
the true path from the mapped surfaces (guard radius off, evaluation only) and collisions."""

from __future__ import annotations

import functools
import json
import math
from dataclasses import asdict, dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any, Optional, Sequence, Union

import numpy as np
from numpy.typing import NDArray

from dronument.control.loop import ClosedLoop, ClosedLoopResult, FaultKind, SensorStream
from dronument.eval.closed_loop import FlightSpec
from dronument.map.localization_map import LocalizationMap, octree_of
from dronument.safety.settings import BatterySettings, SafetySettings
from dronument.safety.status import OperatorCommand, SafetyAction, SafetyCheck, SafetyState
from dronument.sim.world import World

PathLike = Union[str, Path]
FloatArray = NDArray[np.float64]

#: Kinds the runner applies around the loop (the rest are the loop's own `FaultKind`).
FLIGHT_KINDS = ("operator_command", "link_loss", "battery_soc", "geofence", "person_under")
#: Reactions a scenario can expect: a SafetyAction label, or the operator taking over.
REACTIONS = tuple(a.label for a in SafetyAction) + ("takeover",)
#: Reactions that land where they began (their landing error is reported).
IN_PLACE = ("land", "failsafe_land")
#: The climb of a geofence scenario's reference (m/s).
GEOFENCE_CLIMB_MPS = 0.5
#: A hold is safe once the true speed stays below this (m/s; evaluation only).
AT_REST_MPS = 0.1


def default_spec_path() -> Path:
    """The spec that ships with the package (at least 15 scenarios x 20 seeds)."""
    return Path(str(resources.files("dronument.eval") / "data" / "faults.yaml"))


@dataclass(frozen=True)
class Fault:
    """What breaks, when (s after the reference's start), for how long, how badly."""

    kind: str
    onset_s: float = 14.0
    duration_s: float = math.inf
    size: float = 0.0
    stream: Optional[str] = None
    direction: Union[str, tuple[float, float, float]] = (1.0, 0.0, 0.0)
    rotor: int = 0
    command: Optional[str] = None

    def __post_init__(self) -> None:
        kinds = FaultKind.labels() + list(FLIGHT_KINDS)
        if self.kind not in kinds:
            raise ValueError(f"unknown fault kind {self.kind!r}; one of {sorted(kinds)}")
        for name in ("onset_s", "size"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ValueError(f"fault {self.kind}: {name} must be a finite number >= 0")
        if not (isinstance(self.duration_s, (int, float)) and self.duration_s > 0):
            raise ValueError(f"fault {self.kind}: duration_s must be positive")
        if self.kind in ("stream_loss", "stream_freeze", "stream_blank", "stream_rate_drop"):
            SensorStream.parse(self.stream)
        if self.kind == "operator_command":
            OperatorCommand.parse(self.command)
        if self.kind == "battery_soc" and not 0 < self.size <= 1:
            raise ValueError("fault battery_soc: size is the starting state of charge, in (0, 1]")
        if isinstance(self.direction, str):
            if self.direction not in ("nearest_wall", "up"):
                raise ValueError(
                    f"fault {self.kind}: direction must be 3 numbers, 'nearest_wall' or 'up'"
                )
        elif len(self.direction) != 3 or not all(math.isfinite(float(v)) for v in self.direction):
            raise ValueError(f"fault {self.kind}: direction must be 3 finite numbers")


@dataclass(frozen=True)
class Scenario:
    """A fault (None: a nominal flight), the reaction expected, the checks that count as its
    detection and the deadline; the flight it happens in (a paper trial with people, dust and
    gusts)."""

    name: str
    fault: Optional[Fault]
    expect: str = "none"
    detect: tuple[str, ...] = ()
    deadline_s: float = 2.0
    trial: int = 1
    people: int = 3
    dust: float = 0.01
    gust_mps: float = 0.0
    #: the flight goes on at most this long after the onset (to let a landing finish)
    after_s: float = 30.0
    #: the reaction the flight must end in, when it differs from the first (a link loss holds,
    #: then returns); "" for the first one
    final: str = ""

    def __post_init__(self) -> None:
        if self.expect not in REACTIONS:
            raise ValueError(
                f"scenario {self.name}: expect must be one of {REACTIONS}, got {self.expect!r}"
            )
        if self.final and self.final not in REACTIONS:
            raise ValueError(f"scenario {self.name}: final must be one of {REACTIONS}")
        checks = [c.label for c in SafetyCheck]
        for check in self.detect:
            if check not in checks:
                raise ValueError(
                    f"scenario {self.name}: unknown check {check!r} in detect; one of {checks}"
                )
        if self.fault is not None and self.expect != "none" and not self.detect:
            raise ValueError(f"scenario {self.name}: a fault needs the checks that detect it")
        if not self.deadline_s > 0 or not self.after_s > 0:
            raise ValueError(f"scenario {self.name}: deadline_s and after_s must be positive")

    @property
    def nominal(self) -> bool:
        return self.fault is None


@dataclass(frozen=True)
class FaultSpec:
    """Scenarios x seeds, and the nominal flights (the paper's trials, cycled, with people and
    dust, every `gust_every`-th with stack-effect gusts)."""

    name: str = "faults"
    scenarios: tuple[Scenario, ...] = ()
    seeds: int = 20
    first_seed: int = 0
    nominal_flights: int = 100
    gust_every: int = 4
    gust_mps: float = 2.0
    people: int = 3
    dust: float = 0.01

    def runs(self) -> list[tuple[Scenario, int]]:
        """(scenario, seed) for every run, nominal flights first."""
        out: list[tuple[Scenario, int]] = []
        for i in range(self.nominal_flights):
            gust = self.gust_mps if self.gust_every and i % self.gust_every == 0 else 0.0
            nominal = Scenario(
                "nominal", None, trial=1 + i % 3, people=self.people, dust=self.dust, gust_mps=gust
            )
            out.append((nominal, self.first_seed + i))
        for scenario in self.scenarios:
            out.extend((scenario, self.first_seed + s) for s in range(self.seeds))
        return out


def load_spec(path: PathLike) -> FaultSpec:
    """A fault spec from YAML; ValueError naming the file and the entry on a bad one."""
    import yaml

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"fault spec {path} not found (the default: {default_spec_path()})")
    try:
        data = yaml.safe_load(path.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as error:
        raise ValueError(f"fault spec {path}: not valid YAML ({error})") from None
    try:
        return spec_from_dict(data)
    except (ValueError, TypeError) as error:
        raise ValueError(f"fault spec {path}: {error}") from None


def spec_from_dict(data: Any) -> FaultSpec:
    if not isinstance(data, dict):
        raise ValueError("the spec must be a mapping with 'scenarios'")
    known = {"name", "seeds", "first_seed", "nominal", "scenarios", "people", "dust"}
    unknown = set(data) - known
    if unknown:
        raise ValueError(f"unknown keys {sorted(unknown)}; known: {sorted(known)}")
    entries = data.get("scenarios") or []
    if not isinstance(entries, list):
        raise ValueError("'scenarios' must be a list")
    people, dust = int(data.get("people", 3)), float(data.get("dust", 0.01))
    scenarios = []
    names = set()
    for k, entry in enumerate(entries):
        if not isinstance(entry, dict) or "name" not in entry:
            raise ValueError(f"scenario {k} must be a mapping with a name")
        entry = dict(entry)
        fault = entry.pop("fault", None)
        if fault is not None:
            if not isinstance(fault, dict):
                raise ValueError(f"scenario {entry['name']}: 'fault' must be a mapping")
            if isinstance(fault.get("direction"), list):
                fault = {**fault, "direction": tuple(float(v) for v in fault["direction"])}
            if fault.get("duration_s") in ("inf", None):
                fault = {**fault, "duration_s": math.inf}
            try:
                fault = Fault(**fault)
            except TypeError as error:
                raise ValueError(f"scenario {entry['name']}: fault: {error}") from None
        entry["detect"] = tuple(entry.get("detect", ()))
        entry.setdefault("people", people)
        entry.setdefault("dust", dust)
        try:
            scenario = Scenario(fault=fault, **entry)
        except TypeError as error:
            raise ValueError(f"scenario {entry['name']}: {error}") from None
        if scenario.name in names:
            raise ValueError(f"scenario {scenario.name} appears twice")
        names.add(scenario.name)
        scenarios.append(scenario)
    nominal = data.get("nominal") or {}
    if not isinstance(nominal, dict) or set(nominal) - {"flights", "gust_every", "gust_mps"}:
        raise ValueError("'nominal' takes flights, gust_every and gust_mps")
    spec = FaultSpec(
        name=str(data.get("name", "faults")),
        scenarios=tuple(scenarios),
        seeds=int(data.get("seeds", 20)),
        first_seed=int(data.get("first_seed", 0)),
        nominal_flights=int(nominal.get("flights", 100)),
        gust_every=int(nominal.get("gust_every", 4)),
        gust_mps=float(nominal.get("gust_mps", 2.0)),
        people=people,
        dust=dust,
    )
    if spec.seeds < 1 or spec.nominal_flights < 0:
        raise ValueError("seeds must be >= 1 and nominal.flights >= 0")
    return spec


# --- One run ------------------------------------------------------------------------------


def _nearest_wall(lmap: LocalizationMap, p_map: FloatArray) -> FloatArray:
    """The floor-plan direction of the nearest mapped surface from `p_map`."""
    angles = np.linspace(0.0, 2 * np.pi, 72, endpoint=False)
    d = np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], axis=1)
    hits = octree_of(lmap).cast_rays(np.asarray(p_map, np.float64)[None], d, max_range_m=30.0)
    return d[int(np.argmin(hits.range_m))]


@dataclass
class FaultRun:
    """A flown scenario: its result, the fault's onset on the loop's clock, the row."""

    scenario: Scenario
    seed: int
    result: ClosedLoopResult
    onset_t_s: float
    row: dict[str, Any]


def fly_scenario(world: World, lmap: LocalizationMap, scenario: Scenario, seed: int) -> FaultRun:
    """Fly one scenario with one seed and evaluate it (see the module's doc for the row)."""
    flight = FlightSpec(
        scenario.trial,
        seed=seed,
        people=scenario.people,
        dust=scenario.dust,
        gust_mps=scenario.gust_mps,
    )
    reference, effects, wind = flight.inputs(world, lmap)
    fault = scenario.fault
    if fault is not None and fault.kind == "person_under":
        effects = replace(
            effects, walkers=tuple(effects.walkers) + (_walker_under(reference, lmap, fault),)
        )
    t0 = float(reference.t_s[0])
    onset = t0 + (fault.onset_s if fault is not None else 0.0)
    safety, battery = SafetySettings(), BatterySettings()
    if fault is not None and fault.kind == "battery_soc":
        battery = replace(battery, initial_soc=float(fault.size))
        onset = t0
    if fault is not None and fault.kind == "geofence":
        top = float(reference.p_world[:, 2].max() + lmap.origin_shift_m[2])
        safety = replace(safety, max_height_m=top + float(fault.size))
    loop = ClosedLoop(
        world,
        lmap,
        reference,
        effects=effects,
        wind=wind,
        seed=seed,
        safety=safety,
        battery=battery,
    )
    end = loop.t_end_s + loop.landing_wait_s()
    if fault is not None:
        end = min(end, onset + scenario.after_s)
        _arm(loop, lmap, reference, fault, onset)
    if fault is not None and fault.kind in ("operator_command", "link_loss"):
        loop.run(until_s=onset)
        if fault.kind == "operator_command":
            loop.command(str(fault.command))
        else:
            loop.operator_link(False)
            if math.isfinite(fault.duration_s):
                loop.run(until_s=min(onset + fault.duration_s, end))
                loop.operator_link(True)
    result = loop.run(until_s=end)
    row = evaluate_run(scenario, seed, result, onset, lmap, loop.landing_spot_map)
    row["landing_replans"] = loop.landing_replans
    row["landing_holds"] = loop.landing_holds
    return FaultRun(scenario, seed, result, onset, row)


def _arm(loop: ClosedLoop, lmap: LocalizationMap, reference, fault: Fault, onset: float) -> None:
    """The loop's own faults, scheduled before the flight."""
    if fault.kind in FLIGHT_KINDS and fault.kind != "geofence":
        return
    kind, size, direction = fault.kind, fault.size, fault.direction
    if kind == "geofence":
        kind, size, direction = "reference_runaway", GEOFENCE_CLIMB_MPS, (0.0, 0.0, 1.0)
    if direction == "up":
        direction = (0.0, 0.0, 1.0)
    elif direction == "nearest_wall":
        k = min(int(np.searchsorted(reference.t_s, onset)), len(reference.t_s) - 1)
        direction = tuple(_nearest_wall(lmap, reference.p_world[k]))
    loop.inject(
        kind,
        onset,
        fault.duration_s,
        size,
        stream=fault.stream,
        direction=direction,
        rotor=fault.rotor,
    )


def _walker_under(reference, lmap: LocalizationMap, fault: Fault) -> tuple[float, ...]:
    """A 1.8 m person walking along the nave at 0.6 m/s who passes under the reference's
    point at the onset (walkers start at their first point at time 0): from that far up the
    nave, on to 3 m past the point, and back."""
    speed = 0.6
    t_on = float(reference.t_s[0]) + fault.onset_s
    k = min(int(np.searchsorted(reference.t_s, t_on)), len(reference.t_s) - 1)
    x, y = (reference.p_world[k, :2] + np.asarray(lmap.origin_shift_m)[:2]).tolist()
    return (x + speed * t_on, y, 0.0, x - 3.0, y, 0.0, speed, 0.25, 1.8)


def _first(mask: NDArray[np.bool_]) -> Optional[int]:
    k = np.flatnonzero(mask)
    return int(k[0]) if len(k) else None


def clearance_m(lmap: LocalizationMap, p_map: FloatArray, guard_radius_m: float) -> FloatArray:
    """Distance from each point to the nearest mapped surface, less the guard's radius."""
    values, origin = octree_of(lmap).distance_field()
    res = octree_of(lmap).resolution_m
    idx = np.floor((np.asarray(p_map) - origin) / res).astype(np.int64)
    shape = np.array(values.shape[::-1])  # x, y, z
    inside = np.all((idx >= 0) & (idx < shape), axis=1)
    out = np.full(len(idx), np.inf)
    i = idx[inside]
    out[inside] = values[i[:, 2], i[:, 1], i[:, 0]]
    return out - guard_radius_m


def evaluate_run(
    scenario: Scenario,
    seed: int,
    r: ClosedLoopResult,
    onset_t_s: float,
    lmap: LocalizationMap,
    landing_spot_map: Optional[FloatArray] = None,
) -> dict[str, Any]:
    """The row of one run (see the module's doc). `landing_spot_map`: where the loop's
    landing went down (the spot under the vehicle, or the nearest clear one)."""
    from dronument.sim.dynamics import MultirotorSettings

    after = r.t_s >= onset_t_s - 1e-9
    action = r.safety_action
    row: dict[str, Any] = {
        "scenario": scenario.name,
        "seed": seed,
        "nominal": scenario.nominal,
        "expected_reaction": scenario.expect,
        "collision": r.collision is not None,
        "end": r.end.label,
    }
    # Detection: a `detect` check firing at or after the onset.
    mask = 0
    for check in scenario.detect:
        mask |= 1 << int(SafetyCheck.parse(check))
    fired = (r.safety_checks & mask) != 0
    if "operator_command" in scenario.detect:  # a takeover shows as the state, not a cause
        fired |= r.safety_state == SafetyState.OPERATOR_CONTROL
    k_detect = _first(after & fired) if mask else None
    row["detected"] = k_detect is not None
    row["detection_latency_s"] = (
        float(r.t_s[k_detect] - onset_t_s) if k_detect is not None else None
    )
    # The reaction: the first enforced one (hold or above) after the onset, else warn if any;
    # the operator's takeover shows as the state.
    k_react = _first(after & (action >= SafetyAction.HOLD))
    k_takeover = _first(after & (r.safety_state == SafetyState.OPERATOR_CONTROL))
    if k_takeover is not None and (k_react is None or k_takeover <= k_react):
        reaction, k_react = "takeover", k_takeover
    elif k_react is not None:
        reaction = SafetyAction(int(action[k_react])).label
    elif np.any(after & (action == SafetyAction.WARN)):
        reaction = "warn"
        k_react = _first(after & (action == SafetyAction.WARN))
    else:
        reaction = "none"
    row["reaction"] = reaction
    row["reaction_t_s"] = float(r.t_s[k_react] - onset_t_s) if k_react is not None else None
    # The most severe reaction before the vehicle is down (the touchdown disarms).
    from dronument.control.loop import FlightPhase

    before_down = after & (r.phase != FlightPhase.LANDED)
    row["final_reaction"] = SafetyAction(int(action[before_down].max(initial=0))).label
    if scenario.expect == "none":  # nothing may take the vehicle from its mission
        row["correct"] = reaction in ("none", "warn")
    else:
        row["correct"] = bool(
            reaction == scenario.expect
            and (not scenario.final or row["final_reaction"] == scenario.final)
        )
    # How far the vehicle strayed from its reference between the onset and the reaction.
    upto = k_react if k_react is not None and reaction not in ("warn", "none") else len(r)
    span = after & r.tracked & (np.arange(len(r)) < upto)
    strayed = np.abs(r.p_true_map[span, 2] - r.p_des_reachable_map[span, 2])
    row["height_error_max_m"] = float(strayed.max()) if span.any() else None
    # Enforced in the cycle the supervisor first demanded it (the threshold crossing's cycle).
    delay = None
    if scenario.expect in REACTIONS[:-1] and scenario.expect != "none":
        expected = SafetyAction.parse(scenario.expect)
        k_demand = _first(after & (r.safety_demanded >= expected))
        k_enforce = _first(after & (action == expected))
        if k_demand is not None and k_enforce is not None:
            delay = float(r.t_s[k_enforce] - r.t_s[k_demand])
    elif scenario.expect == "takeover" and k_react is not None:
        delay = 0.0
    row["reaction_delay_s"] = delay
    row["within_deadline"] = scenario.expect == "none" or bool(
        reaction == scenario.expect
        and row["reaction_t_s"] is not None
        and row["reaction_t_s"] <= scenario.deadline_s + 1e-9
    )
    # Safe: touchdown (or disarmed on the floor) for landings, at rest for holds.
    safe = None
    if k_react is not None and reaction in ("land", "failsafe_land", "return_to_takeoff"):
        if r.end.label in ("touchdown", "disarmed"):
            safe = float(r.t_s[-1] - r.t_s[k_react])
    elif k_react is not None and reaction in ("hold", "terminate_trajectory"):
        speed = np.linalg.norm(r.v_true, axis=1)
        moving = np.flatnonzero((np.arange(len(r)) >= k_react) & (speed >= AT_REST_MPS))
        last = int(moving[-1]) + 1 if len(moving) else k_react
        if last < len(r):
            safe = float(r.t_s[last] - r.t_s[k_react])
    elif k_react is not None:
        safe = 0.0
    row["time_to_safe_s"] = safe
    landing, moved = None, None
    if reaction in IN_PLACE and k_react is not None and r.end.label in ("touchdown", "disarmed"):
        # Against the spot the landing chose (under the vehicle when clear); the move to a
        # clear spot is its own figure.
        spot = r.p_true_map[k_react, :2]
        chosen = reaction == "land" and landing_spot_map is not None
        if chosen and np.all(np.isfinite(landing_spot_map)):
            moved = float(np.linalg.norm(np.asarray(landing_spot_map)[:2] - spot))
            spot = np.asarray(landing_spot_map)[:2] if moved > 0.05 else spot
        landing = float(np.linalg.norm(r.p_true_map[-1, :2] - spot))
    row["landing_error_m"] = landing
    row["landing_moved_m"] = moved
    guard = MultirotorSettings().guard_radius_m
    aloft = r.p_true_map[:, 2] > r.rest_z_map + 0.5
    clear = clearance_m(lmap, r.p_true_map[aloft], guard) if aloft.any() else np.array([np.inf])
    row["min_clearance_m"] = float(clear.min())
    # A nominal flight's false alarm: any enforced reaction.
    row["false_alarm"] = bool(scenario.nominal and np.any(action >= SafetyAction.HOLD))
    row["reactions"] = r.reactions()
    return row


# --- Campaigns ----------------------------------------------------------------------------


@functools.lru_cache(maxsize=1)
def _church() -> World:
    from dronument.sim.world import church

    return church()


def _church_lmap() -> LocalizationMap:
    """The default church's map from its simulated survey (shipped to the workers; the world
    itself is made anew in each, it does not pickle)."""
    from dronument.eval.experiments import church_survey_map

    return church_survey_map(_church())


def _church_map() -> tuple[World, LocalizationMap]:
    return _church(), _church_lmap()


def timeline(run: FaultRun, rate_hz: float = 20.0) -> dict[str, Any]:
    """A run's supervisor state, verdict and true height over time (s after the onset),
    decimated to `rate_hz`: what the report draws."""
    r = run.result
    step = max(1, int(round(1.0 / (rate_hz * max(float(np.median(np.diff(r.t_s))), 1e-3)))))
    k = np.arange(0, len(r), step)
    return {
        "scenario": run.scenario.name,
        "seed": run.seed,
        "t_s": np.round(r.t_s[k] - run.onset_t_s, 3).tolist(),
        "state": r.safety_state[k].astype(int).tolist(),
        "action": r.safety_action[k].astype(int).tolist(),
        "height_m": np.round(r.p_true_map[k, 2] - r.rest_z_map, 3).tolist(),
        "expect": run.scenario.expect,
    }


def _run_one(
    scenario: Scenario, seed: int, lmap: Any = None, keep_timeline: bool = False
) -> dict[str, Any]:
    world = _church()
    lmap = lmap if lmap is not None else _church_lmap()
    try:
        run = fly_scenario(world, lmap, scenario, seed)
        return {**run.row, "timeline": timeline(run)} if keep_timeline else run.row
    except Exception as error:  # one bad run must not lose the others' results
        return {
            "scenario": scenario.name,
            "seed": seed,
            "nominal": scenario.nominal,
            "error": f"{type(error).__name__}: {error}",
        }


def run_faults(
    spec: FaultSpec,
    workers: int = 2,
    scheduler: Optional[str] = None,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Every run of `spec` on a Dask cluster (a local one of `workers` single-threaded
    processes, or the scheduler at `scheduler`); `workers` 0 runs them here, one after the
    other. Rows come back in run order."""
    from tqdm.auto import tqdm

    runs = spec.runs()
    # The first run of every scenario keeps its timeline for the report.
    keep, named = [], set()
    for s, _ in runs:
        keep.append(s.name not in named)
        named.add(s.name)
    if workers == 0 and scheduler is None:
        lmap = _church_lmap()
        return [
            _run_one(s, seed, lmap, k)
            for (s, seed), k in tqdm(
                list(zip(runs, keep)), desc=spec.name, unit="run", disable=not progress
            )
        ]
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise ImportError("fault campaigns need Dask: pip install 'dask[distributed]'") from None
    from dronument.eval.campaign import local_cluster

    if scheduler is None and workers < 0:
        raise ValueError(f"workers must be >= 0, got {workers}")
    cluster = local_cluster(workers) if scheduler is None else None
    rows: list[Optional[dict[str, Any]]] = [None] * len(runs)
    try:
        with Client(cluster if cluster is not None else scheduler) as client:
            lmap = client.submit(_church_lmap, key="faults-church-map")
            futures = {
                client.submit(_run_one, s, seed, lmap, keep[i], key=f"{spec.name}-{i}"): i
                for i, (s, seed) in enumerate(runs)
            }
            for future in tqdm(
                as_completed(futures),
                total=len(futures),
                desc=spec.name,
                unit="run",
                disable=not progress,
            ):
                rows[futures[future]] = future.result()
    finally:
        if cluster is not None:
            cluster.close()
    return [r for r in rows if r is not None]


def summarize(spec: FaultSpec, rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The campaign's figures over all runs, and per scenario."""
    faulty = [r for r in rows if not r["nominal"]]
    nominal = [r for r in rows if r["nominal"]]
    scored = [r for r in faulty if "error" not in r]
    detectable = [r for r in scored if r["expected_reaction"] != "none"]

    def share(group: list[dict[str, Any]], key: str) -> Optional[float]:
        return float(np.mean([bool(r[key]) for r in group])) if group else None

    def worst(group: list[dict[str, Any]], key: str) -> Optional[float]:
        values = [r[key] for r in group if r.get(key) is not None]
        return float(max(values)) if values else None

    per: dict[str, Any] = {}
    for s in spec.scenarios:
        group = [r for r in scored if r["scenario"] == s.name]
        per[s.name] = {
            "runs": len(group),
            "expected_reaction": s.expect,
            "detected_share": share(group, "detected") if s.expect != "none" else None,
            "correct_reaction_share": share(group, "correct"),
            "within_deadline_share": share(group, "within_deadline"),
            "detection_latency_max_s": worst(group, "detection_latency_s"),
            "reaction_delay_max_s": worst(group, "reaction_delay_s"),
            "time_to_safe_max_s": worst(group, "time_to_safe_s"),
            "landing_error_max_m": worst(group, "landing_error_m"),
            "landing_moved_max_m": worst(group, "landing_moved_m"),
            "height_error_max_m": worst(group, "height_error_max_m"),
            "min_clearance_m": min((r["min_clearance_m"] for r in group), default=None),
            "collisions": sum(r["collision"] for r in group),
            "reactions": sorted({r["reaction"] for r in group}),
        }
    return {
        "scenarios": len(spec.scenarios),
        "runs": len(faulty),
        "errors": sum("error" in r for r in rows),
        "detected_share": share(detectable, "detected"),
        "correct_reaction_share": share(scored, "correct"),
        "within_deadline_share": share(detectable, "within_deadline"),
        "reaction_delay_max_s": worst(scored, "reaction_delay_s"),
        "in_place_landing_error_max_m": worst(
            [r for r in scored if r["expected_reaction"] in IN_PLACE], "landing_error_m"
        ),
        "collisions": sum(bool(r.get("collision")) for r in rows),
        "false_alarms": sum(bool(r.get("false_alarm")) for r in nominal),
        "nominal_runs": len(nominal),
        "per_scenario": per,
    }


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON serializable")


def _write_json(path: Path, data: Any) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=1, default=_json_default, allow_nan=False) + "\n")
    tmp.replace(path)


def write_faults(
    output: PathLike, spec: FaultSpec, rows: Sequence[dict[str, Any]], command: str = ""
) -> dict[str, Any]:
    """DIR/faults.json ({summary, runs, command}), DIR/timelines.json (one run per scenario),
    DIR/report.png (the state graph, every scenario's timeline, the figures per scenario) and
    DIR/state_graph.dot; each file written whole or not at all."""
    output = Path(output)
    output.mkdir(parents=True, exist_ok=True)
    timelines = [r["timeline"] for r in rows if "timeline" in r]
    runs = [{k: v for k, v in r.items() if k != "timeline"} for r in rows]
    out = {"summary": summarize(spec, runs), "runs": runs, "command": command}
    _write_json(output / "faults.json", out)
    _write_json(output / "timelines.json", timelines)
    from dronument.safety.graph import write_transition_graph

    write_transition_graph(output / "state_graph.dot")
    fig = fault_report(out["summary"], timelines)
    tmp = output / "report.tmp.png"
    fig.savefig(tmp, dpi=110)
    tmp.replace(output / "report.png")
    import matplotlib.pyplot as plt

    plt.close(fig)
    return out


def fault_report(summary: dict[str, Any], timelines: Sequence[dict[str, Any]]) -> Any:
    """The campaign at a glance: the supervisor's state graph, one timeline per scenario (its
    state over time from the onset, the true height), and per scenario the share of runs with
    the expected reaction. Returns the matplotlib figure."""
    import matplotlib.pyplot as plt
    from matplotlib.gridspec import GridSpec

    from dronument.safety.graph import draw_transition_graph

    faulty = [t for t in timelines if t["scenario"] != "nominal"]
    nominal = [t for t in timelines if t["scenario"] == "nominal"]
    shown = faulty + nominal[:1]
    cols = 4
    rows = max(1, math.ceil(len(shown) / cols))
    fig = plt.figure(figsize=(4.2 * cols + 7, 2.1 * rows + 1.5), constrained_layout=True)
    grid = GridSpec(rows, cols + 2, figure=fig)
    draw_transition_graph(fig.add_subplot(grid[: max(1, rows // 2), cols:]))
    states = list(SafetyState)
    cmap = plt.get_cmap("RdYlGn_r")
    for i, t in enumerate(shown):
        ax = fig.add_subplot(grid[i // cols, i % cols])
        time = np.asarray(t["t_s"])
        state = np.asarray(t["state"])
        ax.step(time, state, where="post", color="black", lw=1.2)
        for s in np.unique(state):
            ax.fill_between(
                time,
                0,
                state,
                where=state == s,
                step="post",
                color=cmap(s / (len(states) - 1)),
                alpha=0.35,
            )
        ax.axvline(0.0, color="tab:red", ls="--", lw=1)
        height = ax.twinx()
        height.plot(time, t["height_m"], color="tab:blue", lw=0.8, alpha=0.7)
        height.set_ylim(-0.2, max(3.0, max(t["height_m"], default=0) + 0.2))
        height.tick_params(labelsize=6, colors="tab:blue")
        ax.set_yticks(range(len(states)))
        ax.set_yticklabels([s.label for s in states] if i % cols == 0 else [], fontsize=6)
        ax.set_ylim(-0.5, len(states) - 0.5)
        ax.set_xlim(max(time[0], -5.0), time[-1])
        ax.tick_params(axis="x", labelsize=7)
        per = summary["per_scenario"].get(t["scenario"], {})
        share = per.get("correct_reaction_share")
        verdict = f" {share:.0%} ok" if share is not None else ""
        ax.set_title(f"{t['scenario']} -> {t['expect']}{verdict}", fontsize=8)
    bars = fig.add_subplot(grid[max(1, rows // 2) :, cols:]) if rows > 1 else None
    if bars is not None:
        names = list(summary["per_scenario"])
        detected = [summary["per_scenario"][n]["detected_share"] or 0 for n in names]
        correct = [summary["per_scenario"][n]["correct_reaction_share"] or 0 for n in names]
        y = np.arange(len(names))
        bars.barh(y - 0.2, detected, 0.4, label="detected", color="tab:blue")
        bars.barh(y + 0.2, correct, 0.4, label="expected reaction", color="tab:green")
        bars.set_yticks(y)
        bars.set_yticklabels(names, fontsize=7)
        bars.invert_yaxis()
        bars.set_xlim(0, 1.05)
        bars.legend(fontsize=7, loc="lower left")
        s = summary
        bars.set_title(
            f"{s['runs']} fault runs: {s['collisions']} collisions; "
            f"{s['false_alarms']} false alarms in {s['nominal_runs']} nominal flights",
            fontsize=8,
        )
    fig.suptitle(
        "Fault campaign: supervisor state from the fault's onset (red dashed), true height (blue)"
    )
    return fig


def spec_dict(spec: FaultSpec) -> dict[str, Any]:
    """The spec as plain data (for the record)."""
    return asdict(spec)


__all__ = [
    "Fault",
    "fault_report",
    "timeline",
    "FaultRun",
    "FaultSpec",
    "Scenario",
    "default_spec_path",
    "evaluate_run",
    "fly_scenario",
    "load_spec",
    "run_faults",
    "spec_from_dict",
    "summarize",
    "write_faults",
]
