# SPDX-License-Identifier: BSD-3-Clause
"""Localize a recorded flight (a ROS 2 bag) and evaluate it: the paper's table per stage and
evo-style APE, from the files alone. The bag is simulated here (trial 2 in the default church);
use your own bag and map in its place. Writes trial2/ (the bag), trial2_*.tum and errors.png."""

from dronument.eval.evo import evo_stats, poses_of
from dronument.eval.experiments import church_survey_map, localize_flight
from dronument.eval.paper_table import (
    evaluate_tracks,
    read_estimates,
    stage_errors,
    stage_tracks,
    table_markdown,
)
from dronument.eval.plotting import errors_figure
from dronument.eval.reference import Reference
from dronument.io import read_flight, write_flight, write_tum
from dronument.sim import church, paper_trial, simulate_flight

world = church()
lmap = church_survey_map(world)
write_flight(simulate_flight(world, paper_trial(2, world), seed=3, name="trial2"), "trial2")

# Localize the bag from its takeoff pose, and keep each stage's estimates as a TUM file.
flight = read_flight("trial2", require=("scan", "imu", "truth"))
run = localize_flight(lmap, flight, name="trial2")
for stage, (t, p, yaw) in stage_tracks(run.result).items():
    write_tum(f"trial2_{stage}.tum", t, p, yaw)

# Evaluate from the files: the reference from the bag, the estimates from the TUM files.
reference = Reference.from_flight(flight, lmap.origin_shift_m)
tracks = {stage: read_estimates(f"trial2_{stage}.tum") for stage in ("global", "local", "fused")}
print(table_markdown([evaluate_tracks("trial2", tracks, reference)]))
evo = evo_stats(reference.t_s, poses_of(reference.p_map, reference.yaw_rad), *tracks["fused"])
print(
    f"fused APE (SE(3)-aligned, {evo['pairs']} pairs): rmse {evo['ape_m']['rmse']:.4f} m, max {evo['ape_m']['max']:.4f} m"
)
errors_figure({k: stage_errors(*v, reference) for k, v in tracks.items()}, title="trial 2").savefig(
    "errors.png", dpi=100
)
