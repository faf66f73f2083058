# SPDX-License-Identifier: BSD-3-Clause
"""Health statuses of the localization stages. Each mirrors a C++ enum value for value (a test
checks them against the bound ``dronument._core`` enums); status columns hold their codes, so
``track.status == MclStatus.CONVERGED`` selects rows."""

from __future__ import annotations

import enum

import numpy as np
from numpy.typing import ArrayLike


class Status(enum.IntEnum):
    """A status whose lower-case name is the one reports and files use."""

    @property
    def label(self) -> str:
        return self.name.lower()

    @classmethod
    def labels(cls, codes: ArrayLike) -> list[str]:
        """The names of a column of status codes."""
        return [cls(int(c)).label for c in np.asarray(codes).ravel()]


class MclStatus(Status):
    """Monte Carlo localization: not started, searching globally, converged, lost, or ambiguous
    (a tight cluster that another pose of the map explains as well: a self-similar building)."""

    UNINITIALIZED = 0
    SEARCHING = 1
    CONVERGED = 2
    LOST = 3
    AMBIGUOUS = 4


class IcpStatus(Status):
    """The scan-bundle ICP's own result."""

    OK = 0
    TOO_FEW_POINTS = 1
    TOO_FEW_CORRESPONDENCES = 2
    NOT_CONVERGED = 3


class LocalStatus(Status):
    """What the supervisor made of a local refinement: waiting for MCL, accepted (ok), invalid,
    rejected by a gate, or a reset of the filter to the global estimate."""

    WAITING = 0
    OK = 1
    INVALID = 2
    REJECTED = 3
    RESET = 4


class VerticalStatus(Status):
    """Which rangefinders the vertical estimate used (propagated: neither)."""

    BOTH = 0
    DOWN = 1
    UP = 2
    PROPAGATED = 3


class FusedStatus(Status):
    """The fused state: not started, last corrected by MCL, by the local refinement, dead
    reckoning since, or diverged (the scans do not fit the map at the fused pose)."""

    UNINITIALIZED = 0
    GLOBAL = 1
    LOCAL = 2
    DEAD_RECKONING = 3
    DIVERGED = 4
