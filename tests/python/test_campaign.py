# SPDX-License-Identifier: BSD-3-Clause
"""Experiment campaigns through Dask: the rows a cluster returns are the runs made in process."""

from __future__ import annotations

import json

import pytest
from dronument.cli import app
from dronument.eval.campaign import CampaignSpec, run_campaign, run_job
from typer.testing import CliRunner


def test_a_campaign_on_a_local_cluster_matches_the_runs_in_process(tmp_path, church_lmap):
    spec = CampaignSpec(
        name="small",
        kind="tracking",
        trials=(3,),
        seeds=(3, 4),
        grid={"pipeline.bundle.scans": [3]},
    )
    result = run_campaign(spec, workers=2, progress=False, output=tmp_path / "tracking")
    assert not result.failed and [r["job"] for r in result.rows] == [0, 1]
    for row, job in zip(result.rows, spec.jobs()):
        here = run_job(
            spec, job, church_lmap
        )  # same world seed 0: the map the workers prepared themselves
        for key in (
            "fused.rmse_translation_m",
            "fused.max_yaw_error_deg",
            "global.rmse_translation_m",
            "length_m",
        ):
            assert row[key] == pytest.approx(here[key], rel=1e-12), key
        assert row["fused.rmse_translation_m"] < 0.05 and row["pipeline.bundle.scans"] == 3
    saved = json.loads((tmp_path / "tracking" / "campaign.json").read_text())
    assert len(saved["rows"]) == 2 and saved["summary"][0]["runs"] == 2
    assert (tmp_path / "tracking" / "results.csv").read_text().count("\n") == 3
    assert (tmp_path / "tracking" / "campaign.png").read_bytes()[:4] == b"\x89PNG"


def test_global_start_campaign_from_the_command_line(tmp_path, church_lmap):
    spec_file = tmp_path / "spec.yaml"
    spec_file.write_text("name: starts\nkind: global\nseeds: [1, 2, 3]\n")
    result = CliRunner().invoke(
        app, ["campaign", str(spec_file), "-o", str(tmp_path / "out"), "--workers", "2"]
    )
    assert result.exit_code == 0, result.output
    saved = json.loads((tmp_path / "out" / "campaign.json").read_text())
    spec = CampaignSpec.load(spec_file)
    expected = [run_job(spec, job, church_lmap)["success"] for job in spec.jobs()]
    assert [r["success"] for r in saved["rows"]] == expected
    assert saved["summary"][0]["success_rate"] == pytest.approx(sum(expected) / 3)
    assert "success_rate=" in result.output


def test_campaign_specs_are_checked(tmp_path):
    with pytest.raises(ValueError, match="kind"):
        CampaignSpec(kind="fly")
    with pytest.raises(ValueError, match="trials must be among"):
        CampaignSpec(trials=(4,))
    with pytest.raises(ValueError, match="unknown setting"):
        CampaignSpec(grid={"localizer.particles": [1]})
    with pytest.raises(ValueError, match="section"):
        CampaignSpec(grid={"particles": [1]})
    with pytest.raises(ValueError, match="non-empty"):
        CampaignSpec(grid={"localizer.global_particles": []})
    with pytest.raises(ValueError, match="unknown campaign key"):
        CampaignSpec.from_dict({"worldz": [0]})
    with pytest.raises(ValueError, match="empty"):
        CampaignSpec(seeds=())
    assert CampaignSpec(seeds=4).seeds == (0, 1, 2, 3)
    with pytest.raises(FileNotFoundError, match="no campaign file"):
        CampaignSpec.load(tmp_path / "nope.yaml")
    (tmp_path / "bad.yaml").write_text("[1, 2]\n")
    with pytest.raises(ValueError, match="mapping"):
        CampaignSpec.load(tmp_path / "bad.yaml")
    assert (
        len(
            CampaignSpec(
                worlds=(0, 1), trials=(1, 2), seeds=3, grid={"pipeline.bundle.scans": [3, 5]}
            ).jobs()
        )
        == 24
    )
