# SPDX-License-Identifier: BSD-3-Clause
"""Localize a simulated flight in a map prepared from a simulated laser survey of the church:
survey -> map -> flight -> global localization -> errors. Writes localize_flight.png."""

import dronument
import numpy as np
from dronument.eval.plotting import localization_figure
from dronument.eval.reference import Reference
from dronument.localization import GlobalLocalizer, MclStatus
from dronument.map import prepare_map
from dronument.sim import TlsScanner, church_stations, plan, simulate_flight, simulate_survey

world = dronument.church()
survey = simulate_survey(
    world,
    church_stations(count=4, loft=True),
    TlsScanner(azimuth_step_deg=0.4, elevation_step_deg=0.4),
    seed=1,
    progress=False,
)
church_map = prepare_map([survey], progress=False)

# Hover in the nave, fly 3 m along it while turning, hover again; the localizer is not told where.
trajectory = plan(
    np.array([[9.0, 1.5, 3.0], [12.0, 1.0, 3.0]]), 0.6, hover_s=[1.0, 3.0], yaw_rad=[0.5, 1.2]
)
flight = simulate_flight(world, trajectory, seed=7)
track = GlobalLocalizer(church_map, seed=0).run(flight, progress=False)

reference = Reference.from_flight(flight, church_map.origin_shift_m)
_, dp, dyaw = reference.errors(track.t_s, track.p_map, track.yaw_rad)
err, yaw_err = np.linalg.norm(dp, axis=1), np.abs(dyaw)
converged = track.status == MclStatus.CONVERGED
print(
    f"{len(track)} MCL updates; converged after {track.t_s[np.argmax(converged)] - track.t_s[0]:.1f} s"
)
print(
    f"final error {err[-1]:.3f} m, {np.degrees(yaw_err[-1]):.2f} deg; "
    f"1-sigma x {np.sqrt(track.covariance[-1, 0, 0]):.3f} m"
)
localization_figure(church_map.octree, track, reference, title="Global localization").savefig(
    "localize_flight.png", dpi=100
)
assert err[-1] < 0.3, "the flight was not localized"
