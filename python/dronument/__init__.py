# SPDX-License-Identifier: BSD-3-Clause
"""Dronument: map-based localization of micro aerial vehicles in historical monuments.

The compiled core (``dronument._core``) is private; this package is the typed public face.
"""

from __future__ import annotations

try:
    from dronument import _core  # noqa: F401
except ImportError as error:  # pragma: no cover - only without a built extension
    raise ImportError(
        "dronument's compiled core is missing; install the package with `pip install .` "
        "(needs Debian's liboctomap-dev, libeigen3-dev) or run `make test` in the source tree"
    ) from error

from dronument.map import OccupancyMap, RayHits
from dronument.world import ChurchParams, World, church

__all__ = ["ChurchParams", "OccupancyMap", "RayHits", "World", "church"]
__version__ = "0.1.0"
