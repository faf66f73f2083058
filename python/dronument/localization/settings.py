# SPDX-License-Identifier: BSD-3-Clause
"""Settings of the localization: the global stage (MCL and the inertial navigator), the ICP
target, and the local refinement and fusion. Each dataclass mirrors a C++ params struct field by
field; :func:`dronument.core.settings.to_native` fills the struct."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from dronument import _core
from dronument.core.settings import Mount, build_settings, to_native


@dataclass(frozen=True)
class MotionNoise:
    """1-sigma odometry noise: proportional to the motion plus a random walk in time."""

    xy_per_m: float = 0.10
    yaw_per_rad: float = 0.10
    yaw_per_m: float = 0.03
    z_per_m: float = 0.05
    xy_per_sqrt_s: float = 0.20
    z_per_sqrt_s: float = 0.30
    yaw_per_sqrt_s: float = 0.02


@dataclass(frozen=True)
class FieldModel:
    """Likelihood field p(d) = z_hit exp(-d^2 / 2 sigma^2) + z_rand on the map's distance field;
    endpoints in unknown space beyond `unknown_after_m` count as `p_unknown`."""

    sigma_hit_m: float = 0.15
    z_hit: float = 0.95
    z_rand: float = 0.05
    max_distance_m: float = 1.0
    unknown_after_m: float = 0.3
    p_unknown: float = 0.2
    log_penalty_occupied: float = -12.0
    log_penalty_unknown: float = -2.0


@dataclass(frozen=True)
class BeamModel:
    """Beam model mixture (hit, short, max, random) by ray casting in the map."""

    sigma_hit_m: float = 0.15
    z_hit: float = 0.8
    z_short: float = 0.05
    z_max: float = 0.05
    z_rand: float = 0.1
    lambda_short: float = 0.5


@dataclass(frozen=True)
class MclSettings:
    """The particle filter. `model`: "likelihood_field" (fast default), "beam" (ray casts with
    the fast caster) or "beam_octomap" (the reference, OctoMap castRay)."""

    min_particles: int = 300
    max_particles: int = 100000
    search_min_particles: int = 5000
    kld_epsilon: float = 0.05
    kld_z: float = 2.326
    bin_xy_m: float = 0.5
    bin_z_m: float = 0.5
    bin_yaw_rad: float = 0.1745
    alpha_slow: float = 0.002
    alpha_fast: float = 0.1
    static_injection: int = 40
    injection_cap: float = 0.5
    model: str = "likelihood_field"
    likelihood_exponent: float = 0.5
    min_ess_share: float = 0.2
    search_exponent: float = 0.1
    sigma_search_m: float = 0.6
    resample_threshold: float = 0.5
    beam_max_range_m: float = 25.0
    clearance_m: float = 0.25
    min_height_m: float = 0.2
    max_height_m: float = 12.0
    range_proposal_sigma_m: float = 0.1
    cluster_radius_m: float = 1.0
    cluster_yaw_rad: float = 0.5
    converged_sigma_xy_m: float = 0.3
    converged_sigma_yaw_rad: float = 0.1
    converged_weight: float = 0.7
    converged_updates: int = 10
    min_fit: float = 0.2
    lost_ratio: float = 0.2
    lost_updates: int = 5
    covariance_floor_xy_m: float = 0.02
    covariance_floor_z_m: float = 0.02
    covariance_floor_yaw_rad: float = 0.005
    field: FieldModel = FieldModel()
    beam: BeamModel = BeamModel()
    motion: MotionNoise = MotionNoise()


@dataclass(frozen=True)
class InertialSettings:
    """Inertial navigation (error-state EKF over the averaged IMUs)."""

    gyro_noise_density: float = 2.4e-4
    accel_noise_density: float = 2.0e-3
    gyro_bias_walk: float = 2.0e-5
    accel_bias_walk: float = 3.0e-4
    imu_count: int = 3
    initial_gyro_bias_rps: float = 5.0e-3
    initial_accel_bias_mps2: float = 0.1
    gravity_noise_mps2: float = 0.5
    gravity_gate_mps2: float = 0.1


@dataclass(frozen=True)
class MatcherSettings:
    """The global scan match: a coarse grid over the flight space (one layer at the vehicle's
    height above the floor, every heading) scored on a widened likelihood field, the best distinct
    poses refined on the narrow one."""

    coarse_xy_m: float = 0.5
    coarse_yaw_rad: float = 0.0873
    coarse_sigma_m: float = 0.5
    fine_xy_m: float = 0.05
    fine_yaw_rad: float = 0.0175
    coarse_points: int = 90
    candidates: int = 32
    coarse_distinct_m: float = 2.0
    distinct_m: float = 1.0
    distinct_yaw_rad: float = 0.35
    layer_m: float = 0.3
    refine_z_m: float = 0.3


@dataclass(frozen=True)
class LocalizerSettings:
    """Everything the global localizer needs; defaults match SensorConfig's mounts."""

    mcl: MclSettings = MclSettings()
    inertial: InertialSettings = InertialSettings()
    global_particles: int = 100000
    scan_beams: int = 60
    update_interval_s: float = 0.1
    range_weight: float = 3.0
    lidar_min_range_m: float = 0.15
    lidar_max_range_m: float = 25.0
    range_min_m: float = 0.05
    range_max_m: float = 40.0
    range_median: int = 5
    range_max_age_s: float = 0.1
    feed_back: bool = True
    fix_inflation: float = 4.0
    track_restart_s: float = 1.0  # a lost MCL restarts around a pose the ICP held this recently
    # Never confidently wrong: a tight cluster is matched against the whole map before it is
    # reported converged; a rival pose within ambiguity_log_odds makes it "ambiguous".
    check_ambiguity: bool = True
    matcher: MatcherSettings = MatcherSettings()
    check_bundle_s: float = 2.0  # the scans of the last 2 s, and at least the last check_scans
    check_scans: int = 5
    check_points: int = 180
    ambiguity_log_odds: float = 3.0
    proposal_interval_s: float = 1.0  # while searching, the global match seeds MCL this often
    proposal_particles: int = 500
    lidar: Mount = Mount((0.0, 0.0, 0.12))
    range_up: Mount = Mount((0.0, 0.0, 0.10))
    range_down: Mount = Mount((0.0, 0.0, -0.08))

    def native(self) -> _core.GlobalLocalizerParams:
        """The C++ params struct."""
        return to_native(self, _core.GlobalLocalizerParams())

    @classmethod
    def from_dict(cls, settings: dict[str, Any]) -> "LocalizerSettings":
        return build_settings(cls, settings, "localizer")


@dataclass(frozen=True)
class TargetSettings:
    """The target Q = Q_pla minus Q_occ: the map points within +-d_pla_m of the scan plane, seen
    from the sensor. The z-buffer's pixels, the disc each point covers in it and the range
    tolerance decide what counts as seen."""

    d_pla_m: float = 0.3
    max_range_m: float = 25.0
    azimuth_step_rad: float = 0.004
    elevation_step_rad: float = 0.004
    point_radius_m: float = 0.06
    tolerance_m: float = 0.15

    def native(self) -> _core.TargetParams:
        """The C++ params struct."""
        return to_native(self, _core.TargetParams())


@dataclass(frozen=True)
class BundleSettings:
    """The scan bundle: the last `scans` scans stitched by dead reckoning, isolated returns
    dropped, voxel sampled; each point weighted by the lidar's range noise."""

    scans: int = 3
    voxel_m: float = 0.12
    outlier_jump_m: float = 0.3
    min_range_m: float = 0.15
    max_range_m: float = 25.0
    noise_floor_m: float = 0.01
    noise_fraction: float = 0.01


@dataclass(frozen=True)
class IcpSettings:
    """Weighted point-to-point ICP on the horizontal plane and its rejectors."""

    max_iterations: int = 30
    max_correspondence_m: float = 0.3
    median_factor: float = 3.0
    median_floor_m: float = 0.05
    one_to_one: bool = True
    ransac: bool = True
    ransac_iterations: int = 25
    ransac_sample: int = 100
    ransac_threshold_m: float = 0.1
    kernel_m: float = 0.0
    point_to_line_steps: int = 1  # Gauss-Newton point-to-line steps after point-to-point
    degenerate_ratio: float = 1e-6  # directions with less information are left unmoved
    translation_epsilon_m: float = 1e-3
    rotation_epsilon_rad: float = 5e-4
    min_correspondences: int = 30
    min_inlier_share: float = 0.3
    covariance_inflation: float = 2.0
    covariance_floor_xy_m: float = 0.005
    covariance_floor_yaw_rad: float = 0.001
    seed: int = 1


@dataclass(frozen=True)
class VerticalSettings:
    """z from the up and down rangefinders against the map (alpha-weighted least squares)."""

    interval_s: float = 0.02
    obstacle_gate_m: float = 0.15
    gate_m: float = 0.2
    sigma_m: float = 0.03
    sigma_up_only_m: float = 0.1
    stuck_readings: int = 20
    max_range_m: float = 40.0
    voxel_offset: float = 0.5
    ray_spread_m: float = 0.06
    agree_m: float = 0.1
    reacquire_after_s: float = 0.3
    reacquire_gate_m: float = 1.0


@dataclass(frozen=True)
class FusionSettings:
    """Process noise of the Kalman filter over (x, y, z, yaw)."""

    sigma_xy_m: float = 0.05
    sigma_z_m: float = 0.05
    sigma_yaw_rad: float = 0.01
    xy_per_m: float = 0.02


@dataclass(frozen=True)
class SupervisorSettings:
    """When each stage runs, which fixes the filter takes, and when it resets."""

    icp_interval_s: float = 0.1
    global_interval_s: float = 0.33
    max_eps_m2: float = 0.01
    max_disagreement_m: float = 0.5
    max_disagreement_yaw_rad: float = 0.2
    reset_after: int = 3
    mcl_inflation: float = 4.0
    mcl_gate: float = 25.0
    icp_gate: float = 25.0
    target_refresh_m: float = 0.5
    target_refresh_z_m: float = 0.1  # ... this far vertically ...
    target_refresh_rad: float = 0.02  # ... or the scan plane tilted this far
    target_cell_m: float = 0.02
    raster_cell_m: float = 0.05
    normal_radius_m: float = 0.15
    fused_feeds_navigator: bool = True
    # Divergence: the share of the scan bundle within fit_distance_m of the visible map at the
    # fused pose (before each ICP run); diverge_after fits in a row below min_fit: diverged.
    fit_distance_m: float = 0.3
    min_fit: float = 0.5
    diverge_after: int = 3


@dataclass(frozen=True)
class PipelineSettings:
    """The local refinement and fusion; the global stage and the target have their own sections."""

    bundle: BundleSettings = BundleSettings()
    icp: IcpSettings = IcpSettings()
    vertical: VerticalSettings = VerticalSettings()
    fusion: FusionSettings = FusionSettings()
    supervisor: SupervisorSettings = SupervisorSettings()

    def native(
        self,
        global_localizer: LocalizerSettings = LocalizerSettings(),
        target: TargetSettings = TargetSettings(),
    ) -> _core.PipelineParams:
        """The C++ params struct, with the global stage's and the target's settings."""
        params = to_native(self, _core.PipelineParams())
        params.global_localizer = global_localizer.native()
        params.target = target.native()
        return params

    @classmethod
    def from_dict(cls, settings: dict[str, Any]) -> "PipelineSettings":
        return build_settings(cls, settings, "pipeline")
