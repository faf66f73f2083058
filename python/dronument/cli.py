# SPDX-License-Identifier: BSD-3-Clause
"""The `dronument` command line."""

from __future__ import annotations

from pathlib import Path

import typer

app = typer.Typer(help="Dronument: localize micro aerial vehicles in historical monuments.", no_args_is_help=True)
map_app = typer.Typer(help="Occupancy maps: inspect octree files.", no_args_is_help=True)
app.add_typer(map_app, name="map")


@app.command()
def demo(
    output: Path = typer.Option(Path("out/demo"), "-o", "--output", help="Folder for the figure and summary."),
    seed: int = typer.Option(0, help="Seed of the procedural church."),
) -> None:
    """Build the default church, map it, cast a lidar scan and draw both."""
    from dronument.demo import run

    result = run(output, seed=seed)
    typer.echo(f"demo output in {result.output_dir.resolve()}")
    typer.echo(f"  figure:  {result.figure.resolve()}")
    typer.echo(f"  summary: {result.summary.resolve()}")


@map_app.command("info")
def map_info(path: Path = typer.Argument(..., help="An OctoMap .bt or .ot file.")) -> None:
    """Print resolution, bounds and leaf counts of an octree file."""
    import numpy as np

    from dronument.map import OccupancyMap

    try:
        occupancy_map = OccupancyMap.load(path)
    except (FileNotFoundError, ValueError) as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(code=2) from None
    lo, hi = occupancy_map.bounds()
    typer.echo(f"{path}: resolution {occupancy_map.resolution_m:g} m")
    typer.echo(f"  bounds min {np.round(lo, 3).tolist()} max {np.round(hi, 3).tolist()} m")
    typer.echo(f"  leaves {occupancy_map.num_leaves}, occupied {occupancy_map.num_occupied_leaves}")

if __name__ == "__main__":
    app()
