# SPDX-License-Identifier: BSD-3-Clause
"""Fault campaigns: the spec (YAML, its errors), the fault drills in the closed loop and the
reaction each scenario expects, the rows and the summary, the `dronument faults` command."""

from __future__ import annotations

import json

import numpy as np
import pytest
from dronument.control.loop import ClosedLoop, FaultKind
from dronument.eval.faults import (
    Fault,
    FaultSpec,
    Scenario,
    default_spec_path,
    fly_scenario,
    load_spec,
    spec_from_dict,
    summarize,
)
from dronument.safety.status import SafetyCheck


def test_the_default_spec_covers_every_fault_family():
    spec = load_spec(default_spec_path())
    assert len(spec.scenarios) >= 15 and spec.seeds >= 20 and spec.nominal_flights >= 100
    names = [s.name for s in spec.scenarios]
    assert len(set(names)) == len(names)
    kinds = {s.fault.kind for s in spec.scenarios}
    for family in ("stream_loss", "stream_freeze", "stream_blank", "estimate_drift"):
        assert family in kinds
    streams = {s.fault.stream for s in spec.scenarios if s.fault.stream}
    assert streams == {"lidar", "imu", "range_down", "range_up", "depth"}
    for needed in ("estimate_jump", "covariance_growth", "battery_soc", "battery_sag"):
        assert needed in kinds
    for needed in ("geofence", "reference_runaway", "motor_loss", "operator_command", "link_loss"):
        assert needed in kinds
    assert {"stream_rate_drop", "person_under"} <= kinds
    # Every scenario's detection names checks the supervisor has.
    checks = {c.label for c in SafetyCheck}
    assert all(set(s.detect) <= checks for s in spec.scenarios)
    assert len(spec.runs()) == spec.nominal_flights + spec.seeds * len(spec.scenarios)


@pytest.mark.parametrize(
    "data, words",
    [
        ({"scenarios": [{"name": "a", "fault": {"kind": "teleport"}}]}, "unknown fault kind"),
        (
            {"scenarios": [{"name": "a", "fault": {"kind": "stream_loss"}, "detect": ["x"]}]},
            "SensorStream",
        ),
        (
            {
                "scenarios": [
                    {"name": "a", "fault": {"kind": "battery_sag", "size": 0.1}, "expect": "land"}
                ]
            },
            "needs the checks",
        ),
        (
            {"scenarios": [{"name": "a", "fault": None, "expect": "panic"}]},
            "expect must be one of",
        ),
        ({"scenarios": [{"name": "a", "fault": {"kind": "battery_soc", "size": 2}}]}, "(0, 1]"),
        ({"scenario": []}, "unknown keys"),
        ({"scenarios": [{"name": "a"}, {"name": "a"}]}, "twice"),
        ({"scenarios": [{"name": "a", "fault": {"kind": "estimate_jump", "onset_s": -1}}]}, ">= 0"),
    ],
)
def test_bad_specs_are_refused_with_the_reason(data, words):
    with pytest.raises(ValueError, match=words.replace("(", r"\(").replace("]", r"\]")):
        spec_from_dict(data)


def test_bad_spec_files_name_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="not found"):
        load_spec(tmp_path / "none.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("scenarios: [unclosed\n")
    with pytest.raises(ValueError, match="bad.yaml: not valid YAML"):
        load_spec(bad)
    wrong = tmp_path / "wrong.yaml"
    wrong.write_text("scenarios:\n  - name: x\n    fault: {kind: nope}\n")
    with pytest.raises(ValueError, match="wrong.yaml: unknown fault kind 'nope'"):
        load_spec(wrong)


def test_injection_is_checked_before_flight(church_world, church_lmap):
    from dronument.eval.closed_loop import in_map_frame
    from dronument.sim.trajectory import paper_trial

    reference = in_map_frame(paper_trial(1, church_world), church_lmap)
    loop = ClosedLoop(church_world, church_lmap, reference, seed=0)
    with pytest.raises(ValueError, match="FaultKind 'melt'"):
        loop.inject("melt", 1.0)
    with pytest.raises(ValueError, match="needs a stream"):
        loop.inject(FaultKind.STREAM_LOSS, 1.0)
    with pytest.raises(ValueError, match="direction must be 3 finite"):
        loop.inject("estimate_drift", 1.0, size=0.1, direction=(1.0, np.nan, 0.0))
    with pytest.raises(ValueError, match="size must be positive"):
        loop.inject("reference_runaway", 1.0)
    with pytest.raises(ValueError, match="rotor 7"):
        loop.inject("motor_loss", 1.0, size=0.3, rotor=7)


@pytest.fixture(scope="module")
def default_scenarios():
    return {s.name: s for s in load_spec(default_spec_path()).scenarios}


# Each reaction family once (seed 0): detected, the expected reaction in the cycle the
# supervisor demands it, in time, safe, no collision.
@pytest.mark.parametrize(
    "name",
    [
        "lidar_freeze",
        "depth_blackout",
        "kidnapping",
        "battery_sag",
        "reference_into_wall",
        "operator_link_loss",
        "lidar_rate_drop",
        "person_under",
    ],
)
def test_a_scenario_gets_its_expected_reaction(church_world, church_lmap, default_scenarios, name):
    scenario = default_scenarios[name]
    run = fly_scenario(church_world, church_lmap, scenario, seed=0)
    row = run.row
    assert row["correct"], row
    assert row["detected"] or scenario.expect == "none"
    if scenario.expect != "none":
        assert row["reaction_delay_s"] == pytest.approx(0.0, abs=0.011)
    assert row["within_deadline"]
    assert not row["collision"]
    assert row["min_clearance_m"] > 0.0
    if scenario.expect in ("land", "failsafe_land"):
        assert row["end"] in ("touchdown", "disarmed")
        assert row["landing_error_m"] < 0.3
    if scenario.expect == "hold":
        assert row["time_to_safe_s"] is not None
    if scenario.final:
        assert row["final_reaction"] == scenario.final
    if scenario.expect == "none":  # a person under the vehicle: it keeps its height
        assert row["reaction"] in ("none", "warn") and row["height_error_max_m"] < 0.1


def test_a_false_fix_in_the_localizer_is_flagged_diverged_and_recovered(church_world, church_lmap):
    # Every stage of the localizer takes a fix 1 m off (below the position-error landing): the
    # MCL agrees with the fused state, so only the fit of the scans can show it.
    fault = Fault("false_fix", onset_s=14.0, size=1.0, direction=(1.0, 1.0, 0.0))
    scenario = Scenario("false_fix", fault, "warn", ("estimate_diverged",), 1.0)
    run = fly_scenario(church_world, church_lmap, scenario, seed=0)
    row = run.row
    assert row["detected"] and row["detection_latency_s"] < 1.0, row
    assert row["correct"] and row["reaction"] == "warn" and not row["collision"], row
    r = run.result
    after = r.t_s >= run.onset_t_s
    status = np.array(r.fused_status_names())
    diverged = r.t_s[after & (status == "diverged")] - run.onset_t_s
    assert 0.0 < diverged.min() < 1.0 and diverged.max() < 2.0  # within the supervisor's grace
    assert np.nanmax(r.fused_error_m[after][:10]) > 0.9  # the fix was false
    assert np.nanmax(r.fused_error_m[r.t_s > run.onset_t_s + 3.0]) < 0.3  # and is undone


def test_a_landing_holds_on_a_false_fix_and_is_laid_out_again(church_world, church_lmap):
    # A false fix 2 m off: the position error lands the vehicle at once. The landing does not
    # descend on the jumped estimate: it holds level without position feedback until the
    # localizer has pulled the estimate back, then goes down from where the vehicle is (laid
    # out from the false position, it flew 0.5-0.8 m towards it and passed a pew).
    fault = Fault("false_fix", onset_s=14.0, size=2.0, direction=(0.0052, -1.0, 0.0))
    scenario = Scenario("false_fix_2m", fault, "land", ("position_error",), 0.5)
    row = fly_scenario(church_world, church_lmap, scenario, seed=12).row
    assert row["reaction"] == "land" and row["final_reaction"] == "land", row
    assert row["landing_holds"] >= 1 and row["landing_replans"] >= 1, row
    assert row["landing_moved_m"] < 0.3 and row["landing_error_m"] < 0.15, row
    assert row["min_clearance_m"] > 0.0, row
    assert not row["collision"] and row["end"] == "touchdown", row


def test_a_nominal_flight_has_no_false_alarm_and_the_summary_counts(church_world, church_lmap):
    nominal = Scenario("nominal", None, trial=2, gust_mps=2.0)
    row = fly_scenario(church_world, church_lmap, nominal, seed=3).row
    assert not row["false_alarm"] and not row["collision"] and row["end"] == "touchdown"
    fault = Scenario(
        "sag", Fault("battery_sag", onset_s=14.0, size=0.1), "land", ("battery_sag",), 0.5
    )
    spec = FaultSpec(scenarios=(fault,), seeds=1, nominal_flights=1)
    sag = fly_scenario(church_world, church_lmap, fault, seed=0).row
    summary = summarize(spec, [row, sag])
    assert summary["nominal_runs"] == 1 and summary["false_alarms"] == 0
    assert summary["runs"] == 1 and summary["detected_share"] == 1.0
    assert summary["correct_reaction_share"] == 1.0
    assert summary["per_scenario"]["sag"]["expected_reaction"] == "land"
    # The same seed flies the same run.
    again = fly_scenario(church_world, church_lmap, fault, seed=0).row
    assert again == sag


def test_a_missed_reaction_is_reported_as_such(church_world, church_lmap):
    # A drift too slow to cross the land threshold within the flight: detected late or not,
    # never counted as the failsafe landing it expects.
    slow = Scenario(
        "creep",
        Fault("estimate_drift", onset_s=14.0, size=0.01, direction=(1.0, 0.0, 0.0)),
        "failsafe_land",
        ("disagreement",),
        deadline_s=5.0,
        after_s=8.0,
    )
    row = fly_scenario(church_world, church_lmap, slow, seed=0).row
    assert row["reaction"] != "failsafe_land" and not row["correct"]
    assert not row["within_deadline"]


def test_the_faults_command_writes_the_campaign(tmp_path):
    from dronument.cli import app
    from typer.testing import CliRunner

    out = tmp_path / "faults"
    result = CliRunner().invoke(
        app,
        [
            "faults",
            "-o",
            str(out),
            "--seeds",
            "1",
            "--nominal",
            "1",
            "--only",
            "lidar_loss,operator_land",
            "--workers",
            "0",
        ],
    )
    assert result.exit_code == 0, result.output
    data = json.loads((out / "faults.json").read_text())
    fields = {
        "scenario",
        "seed",
        "detected",
        "detection_latency_s",
        "reaction",
        "expected_reaction",
        "time_to_safe_s",
        "landing_error_m",
        "min_clearance_m",
        "collision",
    }
    assert len(data["runs"]) == 3
    assert all(fields <= set(r) for r in data["runs"])
    s = data["summary"]
    for key in (
        "scenarios",
        "runs",
        "detected_share",
        "correct_reaction_share",
        "collisions",
        "false_alarms",
        "nominal_runs",
    ):
        assert key in s
    assert s["scenarios"] == 2 and s["runs"] == 2 and s["nominal_runs"] == 1
    assert (out / "report.png").stat().st_size > 10_000
    assert "digraph" in (out / "state_graph.dot").read_text()
    timelines = json.loads((out / "timelines.json").read_text())
    assert {t["scenario"] for t in timelines} == {"lidar_loss", "operator_land", "nominal"}
    bad = CliRunner().invoke(app, ["faults", "-o", str(out), "--only", "nope"])
    assert bad.exit_code != 0 and "unknown scenarios" in bad.output


def _trial_loop(world, lmap, seed: int = 0):
    from dronument.eval.closed_loop import in_map_frame
    from dronument.sim.trajectory import paper_trial

    return ClosedLoop(world, lmap, in_map_frame(paper_trial(1, world), lmap), seed=seed)


def test_manual_mode_flies_the_operators_set_points_and_tags_the_map(church_world, church_lmap):
    loop = _trial_loop(church_world, church_lmap)
    loop.run(until_s=12.0)
    loop.set_point(loop.p_est_map + [0.0, 1.0, 0.0])  # ignored: the mission flies
    loop.run(until_s=12.1)
    assert np.isnan(loop.flown_set_point).all()
    loop.command("takeover")
    loop.run(until_s=12.2)
    assert loop.safety_state.label == "operator_control"
    here = loop.p_est_map.copy()
    target = here + np.array([0.0, 1.0, -0.3])
    loop.set_point(target, yaw_rad=0.5)
    loop.run(until_s=18.0)
    result = loop.result()
    np.testing.assert_allclose(loop.flown_set_point, target)
    np.testing.assert_allclose(result.p_true_map[-1], target, atol=0.15)
    assert abs(result.yaw_true_rad[-1] - 0.5) < 0.05
    tag = loop.tag("crack on the pillar", photo="img_0001.jpg")
    assert tag["label"] == "crack on the pillar" and len(tag["p_est_map"]) == 3
    assert loop.result().tags == [tag]
    with pytest.raises(ValueError, match="3 finite numbers"):
        loop.set_point([1.0, np.nan, 2.0])
    # Back to the mission: it goes on from where it was left.
    loop.command("autonomous")
    end = loop.run()
    assert end.end.label == "touchdown" and end.collision is None


def test_semi_autonomous_set_points_stop_short_of_obstacles(church_world, church_lmap):
    loop = _trial_loop(church_world, church_lmap, seed=1)
    loop.run(until_s=12.0)
    loop.command("semi_autonomous")
    loop.run(until_s=12.1)
    here = loop.p_est_map.copy()
    # Straight at the nearest wall, 20 m away on the floor plan: cut short of it.
    from dronument.eval.faults import _nearest_wall

    way = _nearest_wall(church_lmap, here)
    loop.set_point(here + 20.0 * way)
    loop.run(until_s=25.0)
    assert loop.set_point_limited
    flown = loop.flown_set_point
    hits = church_lmap_octree_hit(church_lmap, here, way)
    # The flown set-point is short of the wall by the guard's radius and the margin at least.
    assert np.linalg.norm(flown - here) < hits - 0.45 - 0.3 + 0.06
    result = loop.result()
    assert result.collision is None
    np.testing.assert_allclose(result.p_true_map[-1], flown, atol=0.2)
    # A set-point clear of everything is flown as asked.
    p, limited = loop._loop.filter_set_point(here, here + 0.5 * way)
    assert not limited and np.allclose(p, here + 0.5 * way)


def church_lmap_octree_hit(lmap, origin, direction) -> float:
    from dronument.map.localization_map import octree_of

    hits = octree_of(lmap).cast_rays(origin[None], direction[None], max_range_m=30.0)
    return float(hits.range_m[0])


def test_a_landing_over_the_pews_moves_to_a_clear_spot(church_world, church_lmap):
    loop = _trial_loop(church_world, church_lmap, seed=2)
    loop.run(until_s=12.0)
    loop.command("takeover")
    loop.run(until_s=12.1)
    here = loop.p_est_map.copy()
    over_pews = here + np.array([0.0, 1.6, 0.0])
    loop.set_point(over_pews)
    loop.run(until_s=20.0)
    loop.command("land")
    result = loop.run(until_s=40.0)
    spot = loop.landing_spot_map
    assert np.all(np.isfinite(spot))
    assert np.linalg.norm(spot[:2] - over_pews[:2]) > 0.2  # moved off the pews
    assert result.end.label == "touchdown" and result.collision is None
    np.testing.assert_allclose(result.p_true_map[-1, :2], spot[:2], atol=0.3)
