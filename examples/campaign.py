# SPDX-License-Identifier: BSD-3-Clause
"""An experiment campaign through Dask: global localization from unknown starts, with two
particle-set sizes, on a local cluster of two worker processes. Pass a scheduler address
(run_campaign(spec, scheduler="tcp://host:8786")) to run it on a real cluster. Writes
campaign/ (campaign.json, results.csv, summary.csv, campaign.png)."""

from dronument.eval.campaign import CampaignSpec, run_campaign

if __name__ == "__main__":  # worker processes import this file: the campaign runs only here
    spec = CampaignSpec(
        name="starts",
        kind="global",
        worlds=(0,),
        seeds=4,
        grid={"localizer.global_particles": [30000, 100000]},
    )
    result = run_campaign(spec, workers=2, progress=False, output="campaign")
    for row in result.summary():
        print(
            f"{row['localizer.global_particles']:>7} particles: {row['success_rate']:.0%} of {row['runs']} starts "
            f"succeeded (median convergence {row['median_converged_after_s']} s)"
        )
