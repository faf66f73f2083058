# SPDX-License-Identifier: BSD-3-Clause
"""Prepare a localization map from a laser survey file: here a simulated terrestrial laser survey
of the default church, written as PLY, as a scanner's export would be. Writes church.dmap."""

from dronument.io import write_cloud
from dronument.map import LocalizationMap, PrepareParams, prepare_map
from dronument.sim import TlsScanner, church, church_stations, simulate_survey

survey = simulate_survey(
    church(),
    church_stations(count=4, loft=True),
    TlsScanner(azimuth_step_deg=0.4, elevation_step_deg=0.4),
    seed=1,
    progress=False,
)
write_cloud(survey, "survey.ply")

lmap = prepare_map(["survey.ply"], PrepareParams(granularity_m=0.1), progress=False)
lmap.save("church.dmap")
again = LocalizationMap.load("church.dmap")
print(
    f"{len(survey):,} survey points -> {len(again.points_m):,} map points, "
    f"{again.octree.num_occupied_leaves:,} occupied {again.granularity_m} m voxels; written to church.dmap"
)
