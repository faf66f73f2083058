# SPDX-License-Identifier: BSD-3-Clause
"""Localization in a prepared map (paper, "State Estimation"): Monte Carlo localization
(:class:`GlobalLocalizer`), the local refinement (ICP target, scan-bundle ICP, vertical
estimate) and the full pipeline with its Kalman filter (:class:`Localizer`)."""

from dronument.localization.mcl import GlobalLocalizer, GlobalTrack, flight_space
from dronument.localization.pipeline import (
    FusedTrack,
    Localizer,
    LocalTrack,
    PipelineResult,
    VerticalTrack,
)
from dronument.localization.refinement import icp_target
from dronument.localization.settings import (
    BeamModel,
    BundleSettings,
    FieldModel,
    FusionSettings,
    IcpSettings,
    InertialSettings,
    LocalizerSettings,
    MatcherSettings,
    MclSettings,
    MotionNoise,
    PipelineSettings,
    SupervisorSettings,
    TargetSettings,
    VerticalSettings,
)
from dronument.localization.status import (
    FusedStatus,
    IcpStatus,
    LocalStatus,
    MclStatus,
    VerticalStatus,
)
from dronument.localization.streams import imu_mean

__all__ = [
    "BeamModel",
    "BundleSettings",
    "FieldModel",
    "FusedStatus",
    "FusedTrack",
    "FusionSettings",
    "GlobalLocalizer",
    "GlobalTrack",
    "IcpSettings",
    "IcpStatus",
    "InertialSettings",
    "LocalStatus",
    "LocalTrack",
    "Localizer",
    "LocalizerSettings",
    "MatcherSettings",
    "MclSettings",
    "MclStatus",
    "MotionNoise",
    "PipelineResult",
    "PipelineSettings",
    "SupervisorSettings",
    "TargetSettings",
    "VerticalSettings",
    "VerticalStatus",
    "VerticalTrack",
    "flight_space",
    "icp_target",
    "imu_mean",
]
