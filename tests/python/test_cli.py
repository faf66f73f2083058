# SPDX-License-Identifier: BSD-3-Clause
"""The command line: the demo writes its figure and summary; map info reads real octrees."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from dronument.cli import app
from typer.testing import CliRunner


def test_demo_writes_the_report_with_the_numbers_the_tests_measure(tmp_path, paper_runs):
    result = CliRunner().invoke(app, ["demo", "-o", str(tmp_path / "demo")])
    assert result.exit_code == 0, result.output
    out = tmp_path / "demo"
    metrics = json.loads((out / "metrics.json").read_text())
    assert [t["name"] for t in metrics["trials"]] == ["trial1", "trial2", "trial3"]
    assert isinstance(metrics["realtime_factor"], float)  # reported; measured in bench/
    for trial in metrics["trials"]:
        assert set(trial) >= {"name", "length_m", "avg_velocity_mps", "max_velocity_mps", "stages"}
        assert set(trial["stages"]) == {"global", "local", "fused"}
        for stage in trial["stages"].values():
            assert set(stage) >= {
                "rmse_translation_m",
                "rmse_yaw_deg",
                "max_translation_error_m",
                "max_yaw_error_deg",
            }
        # The same world, seeds and settings as tests/python/test_pipeline.py: the same numbers.
        tested = paper_runs[int(trial["name"][-1])].metrics
        assert trial["length_m"] == pytest.approx(tested.length_m, rel=1e-12)
        for stage, values in trial["stages"].items():
            for key, value in tested.stages[stage].table_dict().items():
                assert values[key] == pytest.approx(value, rel=1e-9), (trial["name"], stage, key)
    report = (out / "report.md").read_text()
    fused1 = metrics["trials"][0]["stages"]["fused"]
    assert f"{fused1['rmse_translation_m']:.3f} (0.179)" in report  # ours beside the paper's
    assert "| RMSE absolute orientation [deg] |" in report and "From an unknown start" in report
    names = ("paths", "trial1", "trial2", "trial3", "global_start", "nees_fused", "nees_local")
    for name in (*names, "error_budget"):
        png = (out / f"{name}.png").read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000, name
        assert f"]({name}.png)" in report
    assert metrics["global_start"]["held_within_0.3_m_after_s"] is not None
    # The error budget: the plain case (trial 1 as tested), each source once, all at once.
    budget = metrics["error_budget"]
    assert [r["source"] for r in budget][:2] == ["none", "lidar_yaw_deg"] and len(budget) == 10
    plain = paper_runs[1].metrics.stages["fused"].rmse_translation_m
    assert budget[0]["rmse_translation_m"] == pytest.approx(plain, rel=1e-9)
    assert "## Error budget" in report and "the paper's real flights" in report
    assert "report:" in result.output and "fused RMSE" in result.output


def test_map_info(geb079_path):
    result = CliRunner().invoke(app, ["map", "info", str(geb079_path)])
    assert result.exit_code == 0, result.output
    assert "resolution 0.08 m" in result.output
    assert "occupied 143729" in result.output


def test_map_info_missing_file(tmp_path):
    result = CliRunner().invoke(app, ["map", "info", str(tmp_path / "nope.bt")])
    assert result.exit_code == 2
    assert "no octree file" in result.output


def test_console_script_help():
    out = subprocess.run(
        [sys.executable, "-m", "dronument.cli", "--help"], capture_output=True, text=True
    )
    assert out.returncode == 0
    assert "demo" in out.stdout


def test_config_prints_the_defaults_and_reads_them_back(tmp_path):
    import yaml
    from dronument import config
    from dronument.localization import LocalizerSettings

    result = CliRunner().invoke(app, ["config"])
    assert result.exit_code == 0, result.output
    defaults = yaml.safe_load(result.output)
    assert json.loads(CliRunner().invoke(app, ["config", "--format", "json"]).output) == defaults
    path = tmp_path / "settings.yaml"
    defaults["localizer"]["mcl"]["motion"]["xy_per_m"] = 0.2
    defaults["sensors"]["lidar"]["beams"] = 400
    path.write_text(yaml.safe_dump(defaults))
    loaded = config.load(path)
    assert loaded["sensors"].lidar.beams == 400 and loaded["sensors"].lidar.mount.p_body_m == (
        0.0,
        0.0,
        0.12,
    )
    assert (
        loaded["localizer"].mcl.motion.xy_per_m == 0.2
        and loaded["localizer"].mcl.kld_epsilon == LocalizerSettings().mcl.kld_epsilon
    )
    path.write_text("localizer:\n  mcl:\n    particles: 5\n")
    import pytest

    with pytest.raises(ValueError, match="particles.*localizer.mcl"):
        config.load(path)
    path.write_text("flight: {}\n")
    with pytest.raises(ValueError, match="unknown section"):
        config.load(path)
    bad = CliRunner().invoke(
        app, ["simulate", "-o", str(tmp_path / "log"), "--config", str(tmp_path / "nope.yaml")]
    )
    assert bad.exit_code == 2 and "no settings file" in bad.output
    assert defaults["sensors"]["lidar"]["beams"] == 400
    assert defaults["prepare"]["granularity_m"] == 0.1
    assert defaults["church"]["nave_length_m"] == 30.0


def test_survey_prepare_simulate_localize(tmp_path):
    runner = CliRunner()
    cloud = tmp_path / "survey.ply"
    steps = [
        ["survey", "-o", str(cloud), "--step", "0.4"],
        ["map", "prepare", str(cloud), "-o", str(tmp_path / "church.dmap")],
        ["simulate", "--trial", "3", "-o", str(tmp_path / "trial3")],
        # trial 3 starts on the floor at (10, 0) heading +x: tracked from there
        [
            "localize",
            str(tmp_path / "church.dmap"),
            str(tmp_path / "trial3"),
            "-o",
            str(tmp_path / "track.csv"),
            "--initial",
            "10.0,0.0,0.15,0.0",
        ],
    ]
    for step in steps:
        result = runner.invoke(app, step)
        assert result.exit_code == 0, (step, result.output)
    # The full pipeline (the default): fused estimates at IMU rate.
    assert "fused: position RMSE" in result.output
    rmse = float(result.output.split("position RMSE")[1].split("m")[0])
    assert rmse < 0.05
    import numpy as np

    table = np.loadtxt(tmp_path / "track.csv", delimiter=",", skiprows=1)
    assert table.shape[1] == 10 and np.isfinite(table).all() and (table[:, 5] == 2).mean() > 0.8
    assert len(table) > 3000  # 100 Hz over the 41 s flight
    assert (tmp_path / "track.png").read_bytes()[:4] == b"\x89PNG"
    # MCL alone.
    result = runner.invoke(
        app,
        steps[-1][:-2]
        + ["--initial", "10.0,0.0,0.15,0.0", "--stage", "global", "-o", str(tmp_path / "mcl.csv")],
    )
    assert result.exit_code == 0, result.output
    assert "while converged: position RMSE" in result.output
    # Evaluate the stages' TUM files against the log's ground truth: the table and evo's APE/RPE.
    tums = [str(tmp_path / f"track_{stage}.tum") for stage in ("global", "local", "fused")]
    result = runner.invoke(
        app,
        [
            "evaluate",
            str(tmp_path / "trial3"),
            *tums,
            "--map",
            str(tmp_path / "church.dmap"),
            "--name",
            "trial3",
            "-o",
            str(tmp_path / "eval"),
        ],
    )
    assert result.exit_code == 0, result.output
    assert "RMSE translation [m]" in result.output and "APE (SE(3)-aligned" in result.output
    evaluated = json.loads((tmp_path / "eval" / "metrics.json").read_text())
    fused = evaluated["trials"][0]["stages"]["fused"]
    assert fused["rmse_translation_m"] == pytest.approx(
        rmse, abs=6e-4
    )  # the CLI printed 3 decimals
    assert evaluated["trials"][0]["length_m"] == pytest.approx(21.16, rel=0.05)
    assert (
        evaluated["evo"]["fused"]["ape_m"]["rmse"] <= fused["rmse_translation_m"] + 1e-9
    )  # aligned: never worse
    assert (tmp_path / "eval" / "errors.png").read_bytes()[:4] == b"\x89PNG"
    result = runner.invoke(
        app,
        [
            "evaluate",
            str(tmp_path / "trial3"),
            str(tmp_path / "track.csv"),
            "--map",
            str(tmp_path / "church.dmap"),
        ],
    )  # the CSV reads too
    assert result.exit_code == 0, result.output
    bad = runner.invoke(app, ["evaluate", str(tmp_path / "trial3"), str(tmp_path / "nope.tum")])
    assert bad.exit_code == 2 and "no estimate file" in bad.output
    table = np.loadtxt(tmp_path / "mcl.csv", delimiter=",", skiprows=1)
    assert table.shape[1] == 11 and np.isfinite(table).all() and (table[:, 5] == 2).mean() > 0.9
    bad = runner.invoke(
        app,
        [
            "localize",
            str(tmp_path / "church.dmap"),
            str(tmp_path / "missing"),
            "-o",
            str(tmp_path / "x.csv"),
        ],
    )
    assert bad.exit_code == 2 and "error" in bad.output


def test_fly_writes_the_flight_and_refuses_a_reference_through_a_wall(tmp_path):
    runner = CliRunner()
    good = tmp_path / "nave.txt"
    good.write_text("# x y z yaw\n10 0 1.5 0\n12 0 1.5 0.3\n")
    result = runner.invoke(app, ["fly", "-o", str(tmp_path / "fly"), "--waypoints", str(good)])
    assert result.exit_code == 0, result.output
    summary = json.loads((tmp_path / "fly" / "flight.json").read_text())
    assert set(summary) >= {
        "tracking_rmse_m",
        "tracking_max_m",
        "heading_rmse_deg",
        "fused_rmse_m",
        "collisions",
        "realtime_factor",
    }
    assert summary["collisions"] == 0 and summary["tracking_rmse_m"] < 0.1
    assert summary["fused_rmse_m"] < 0.1
    assert summary["end"] == "touchdown"  # a landing is appended where the waypoints end
    # A flight that starts in the air: the supervisor raises nothing above a warning.
    assert not [a for _, a in summary["reactions"] if a not in ("none", "warn")]
    assert (tmp_path / "fly" / "flight.png").stat().st_size > 10_000
    log = np.load(tmp_path / "fly" / "log.npz")
    assert log["horizons"].shape[1:] == (40, 4) and len(log["t_s"]) == len(log["horizons"])
    assert len((tmp_path / "fly" / "records.csv").read_text().splitlines()) > 100
    wall = tmp_path / "wall.txt"
    wall.write_text("15 0 2\n15 -12 2\n")
    refused = runner.invoke(app, ["fly", "-o", str(tmp_path / "no"), "--waypoints", str(wall)])
    assert refused.exit_code != 0 and "refused" in refused.output
    assert not (tmp_path / "no").exists()  # nothing flew, nothing was written


@pytest.mark.slow
def test_fly_campaign_writes_its_summary(tmp_path):
    out = tmp_path / "campaign"
    result = CliRunner().invoke(
        app, ["fly-campaign", "-o", str(out), "--flights", "1", "--gust-flights", "1"]
    )
    assert result.exit_code == 0, result.output
    data = json.loads((out / "closed_loop.json").read_text())
    assert set(data) >= {
        "flights",
        "collisions",
        "tracking_rmse_m",
        "tracking_max_m",
        "heading_rmse_deg",
        "gust_tracking_rmse_m",
    }
    assert data["flights"] == 1 and data["gust_flights"] == 1 and len(data["runs"]) == 2
    assert data["command"].startswith("dronument")
