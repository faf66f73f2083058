# SPDX-License-Identifier: BSD-3-Clause
"""Dronument: map-based localization of micro aerial vehicles in historical monuments.

The names a researcher starts from; the subpackages hold the rest:
:mod:`dronument.map` (occupancy and prepared maps, map preparation), :mod:`dronument.io` (file
formats, flight logs), :mod:`dronument.sim` (worlds, surveys, trajectories, simulated flights),
:mod:`dronument.localization` (MCL, local refinement, the pipeline) and :mod:`dronument.eval`
(references, metrics, experiments, figures). The compiled core (``dronument._core``) is private.
"""

from __future__ import annotations

try:
    from dronument import _core  # noqa: F401
except ImportError as error:  # pragma: no cover - only without a built extension
    raise ImportError(
        "dronument's compiled core is missing; install the package with `pip install .` "
        "(needs Debian's liboctomap-dev, libeigen3-dev) or run `make test` in the source tree"
    ) from error

from dronument.eval.reference import Reference
from dronument.io import read_flight, write_flight
from dronument.localization import GlobalLocalizer, Localizer, LocalizerSettings, PipelineSettings
from dronument.map import LocalizationMap, OccupancyMap, RayHits, prepare_map
from dronument.sim import ChurchParams, SensorConfig, World, church, paper_trial, simulate_flight

__all__ = [
    "ChurchParams",
    "GlobalLocalizer",
    "LocalizationMap",
    "Localizer",
    "LocalizerSettings",
    "OccupancyMap",
    "PipelineSettings",
    "RayHits",
    "Reference",
    "SensorConfig",
    "World",
    "church",
    "paper_trial",
    "prepare_map",
    "read_flight",
    "simulate_flight",
    "write_flight",
]
__version__ = "0.1.0"
