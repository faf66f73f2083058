# SPDX-License-Identifier: BSD-3-Clause
"""Closed-loop flights as experiments: the references users fly (paper trials with a landing,
waypoint files), seeded people kept clear of the takeoff, the campaign's summary and the
report."""

import numpy as np
import pytest
from dronument.eval.closed_loop import (
    CampaignSpec,
    FlightSpec,
    flight_report,
    fly,
    nave_walkers,
    summarize,
    waypoint_reference,
    write_flight,
)


def test_people_are_seeded_and_keep_clear_of_the_takeoff_spot():
    spot = [(8.0, 0.0)]
    a, b = nave_walkers(6, 3, spot), nave_walkers(6, 3, spot)
    assert a == b and a != nave_walkers(6, 4, spot)
    rows = np.asarray(a)
    assert rows.shape == (6, 9)
    for x0, y0, _, x1, y1, _, *_ in rows:  # every walk passes >= 1.5 m from the spot
        s = np.clip((8.0 - x0) / (x1 - x0), 0, 1)
        assert np.hypot(x0 + s * (x1 - x0) - 8.0, y0 + s * (y1 - y0)) >= 1.5
    with pytest.raises(ValueError, match="people"):
        nave_walkers(-1, 0)


def test_every_paper_trial_ends_in_a_landing_the_map_accepts(church_world, church_lmap):
    from dronument.control.references import check_reference
    from dronument.map.localization_map import octree_of

    for trial in (1, 2, 3):
        reference, effects, wind = FlightSpec(trial, people=2, gust_mps=1.0).inputs(
            church_world, church_lmap
        )
        check_reference(reference, octree_of(church_lmap))
        floor = church_lmap.ground_z(*reference.p_world[-1, :2])
        assert reference.p_world[-1, 2] < floor  # pressing through the floor: a landing
        assert len(effects.walkers) == 2 and wind is not None


def test_waypoint_files_are_checked(tmp_path):
    with pytest.raises(FileNotFoundError):
        waypoint_reference(tmp_path / "none.txt")
    bad = tmp_path / "bad.txt"
    bad.write_text("1 2\n3 4\n")
    with pytest.raises(ValueError, match="x y z"):
        waypoint_reference(bad)
    nan = tmp_path / "nan.txt"
    nan.write_text("1 2 3\nnan 4 5\n")
    with pytest.raises(ValueError, match="NaN"):
        waypoint_reference(nan)


def test_summary_takes_the_worst_flight():
    rows = [
        {
            "gust_mps": 0.0,
            "tracking_rmse_m": r,
            "tracking_max_m": 2 * r,
            "heading_rmse_deg": 0.1,
            "fused_rmse_m": 0.02,
            "fused_max_m": 0.05,
            "fused_airborne_rmse_m": 0.02,
            "collisions": 0,
            "end": "touchdown",
            "invalid_estimates": 0,
        }
        for r in (0.02, 0.05)
    ] + [
        {
            "gust_mps": 2.0,
            "tracking_rmse_m": 0.09,
            "tracking_max_m": 0.2,
            "heading_rmse_deg": 0.3,
            "fused_rmse_m": 0.04,
            "fused_max_m": 0.1,
            "fused_airborne_rmse_m": 0.03,
            "collisions": 1,
            "end": "collision",
            "invalid_estimates": 0,
        }
    ]
    s = summarize(rows)
    assert s["flights"] == 2 and s["gust_flights"] == 1 and s["collisions"] == 1
    assert s["tracking_rmse_m"] == 0.05 and s["tracking_max_m"] == 0.1
    assert s["gust_tracking_rmse_m"] == 0.09 and s["touchdowns"] == 2
    assert len(CampaignSpec(flights=4, gust_flights=2).specs()) == 6


@pytest.mark.slow
def test_a_paper_trial_with_people_and_dust_is_flown_to_touchdown(
    church_world, church_lmap, tmp_path
):
    flown = fly(church_world, church_lmap, FlightSpec(2, seed=11, people=3, dust=0.01))
    s = write_flight(tmp_path / "f", flown, church_lmap)
    # Measured (seed 11): see bench/closed_loop/closed_loop.json for the campaign over seeds.
    assert s["collisions"] == 0 and s["end"] == "touchdown"
    assert s["tracking_rmse_m"] < 0.10 and s["tracking_max_m"] < 0.30
    assert s["heading_rmse_deg"] < 2.0 and s["fused_rmse_m"] < 0.05
    for name in ("flight.json", "log.npz", "records.csv", "flight.png"):
        assert (tmp_path / "f" / name).stat().st_size > 300
    fig = flight_report(church_lmap, flown.result)
    assert len(fig.axes) >= 6
