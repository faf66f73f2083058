# SPDX-License-Identifier: BSD-3-Clause
"""The whole localization pipeline on the paper's trial 3 in the church, from an unknown start:
MCL finds the vehicle, then the scan-bundle ICP, the vertical estimate and the Kalman filter take
over. The map comes from a simulated laser survey of the church. Writes full_pipeline.png."""

import dronument
import numpy as np
from dronument.eval.plotting import pipeline_figure
from dronument.eval.reference import Reference
from dronument.localization import Localizer, LocalStatus
from dronument.map import prepare_map
from dronument.sim import TlsScanner, church_stations, paper_trial, simulate_flight, simulate_survey

world = dronument.church()
survey = simulate_survey(
    world,
    church_stations(count=4, loft=True),
    TlsScanner(azimuth_step_deg=0.4, elevation_step_deg=0.4),
    seed=1,
    progress=False,
)
church_map = prepare_map([survey], progress=False)
flight = simulate_flight(world, paper_trial(3, world), seed=2)

result = Localizer(church_map, seed=0).run(
    flight, progress=False
)  # no initial pose: a global start
reference = Reference.from_flight(flight, church_map.origin_shift_m)
fused = result.fused
valid, dp, dyaw = reference.errors(fused.t_s, fused.p_map, fused.yaw_rad)
err = np.linalg.norm(dp, axis=1)
print(
    f"fused estimates from {fused.t_s[0] - flight.scan_stamp_s[0]:.1f} s after the first scan, {len(fused)} in all"
)
# From the floor MCL may first settle on a wrong pose (the church is nearly symmetric); once it
# finds the right one after takeoff, the supervisor resets the filter to it.
resets = result.local.t_s[result.local.status == LocalStatus.RESET]
settled = valid & (
    fused.t_s > max(resets.max() if len(resets) else fused.t_s[0], fused.t_s[0]) + 2.0
)
print(
    f"last reset at {resets.max() if len(resets) else float('nan'):.1f} s; after it, fused RMSE "
    f"{np.sqrt(np.mean(err[settled] ** 2)):.3f} m, {np.degrees(np.sqrt(np.mean(dyaw[settled] ** 2))):.2f} deg, "
    f"max {err[settled].max():.3f} m"
)
print("local refinement:", {s.label: int(np.sum(result.local.status == s)) for s in LocalStatus})
pipeline_figure(
    church_map.octree, result, reference, title="Trial 3 from an unknown start"
).savefig("full_pipeline.png", dpi=90)
assert np.sqrt(np.mean(err[settled] ** 2)) < 0.1, "the flight was not localized"
