// SPDX-License-Identifier: BSD-3-Clause
// Every params struct bound once, field by field: the Python settings dataclasses mirror these
// and dronument.core.settings.to_native copies them in (a test checks that the defaults agree).
#include "common.hpp"
#include "dronument/pipeline/localizer.hpp"
#include "dronument/sensors/sensors.hpp"
#include "dronument/world/church.hpp"

namespace dronument::bindings {

namespace {

template <typename T>
py::class_<T> params(py::module_& m, const char* name) {
  return std::move(py::class_<T>(m, name).def(py::init<>()));
}

void define_sensor_params(py::module_& m) {
  params<Mount>(m, "Mount")
      .def_readwrite("p_body_m", &Mount::p_body_m)
      .def_readwrite("rpy_rad", &Mount::rpy_rad);
  params<LidarParams>(m, "LidarParams")
      .def_readwrite("rate_hz", &LidarParams::rate_hz)
      .def_readwrite("beams", &LidarParams::beams)
      .def_readwrite("min_range_m", &LidarParams::min_range_m)
      .def_readwrite("max_range_m", &LidarParams::max_range_m)
      .def_readwrite("noise_fraction", &LidarParams::noise_fraction)
      .def_readwrite("dropout_probability", &LidarParams::dropout_probability)
      .def_readwrite("mount", &LidarParams::mount);
  params<RangefinderParams>(m, "RangefinderParams")
      .def_readwrite("rate_hz", &RangefinderParams::rate_hz)
      .def_readwrite("min_range_m", &RangefinderParams::min_range_m)
      .def_readwrite("max_range_m", &RangefinderParams::max_range_m)
      .def_readwrite("noise_m", &RangefinderParams::noise_m)
      .def_readwrite("up", &RangefinderParams::up)
      .def_readwrite("mount", &RangefinderParams::mount);
  params<ImuParams>(m, "ImuParams")
      .def_readwrite("rate_hz", &ImuParams::rate_hz)
      .def_readwrite("gyro_noise_density", &ImuParams::gyro_noise_density)
      .def_readwrite("accel_noise_density", &ImuParams::accel_noise_density)
      .def_readwrite("gyro_bias_walk", &ImuParams::gyro_bias_walk)
      .def_readwrite("accel_bias_walk", &ImuParams::accel_bias_walk)
      .def_readwrite("gyro_bias_initial", &ImuParams::gyro_bias_initial)
      .def_readwrite("accel_bias_initial", &ImuParams::accel_bias_initial)
      .def_readwrite("misalignment_rad", &ImuParams::misalignment_rad);
  params<DepthCameraParams>(m, "DepthCameraParams")
      .def_readwrite("rate_hz", &DepthCameraParams::rate_hz)
      .def_readwrite("width", &DepthCameraParams::width)
      .def_readwrite("height", &DepthCameraParams::height)
      .def_readwrite("hfov_rad", &DepthCameraParams::hfov_rad)
      .def_readwrite("vfov_rad", &DepthCameraParams::vfov_rad)
      .def_readwrite("min_range_m", &DepthCameraParams::min_range_m)
      .def_readwrite("max_range_m", &DepthCameraParams::max_range_m)
      .def_readwrite("noise_fraction", &DepthCameraParams::noise_fraction)
      .def_readwrite("mount", &DepthCameraParams::mount);
  params<SensorSuiteParams>(m, "SensorSuiteParams")
      .def_readwrite("lidar", &SensorSuiteParams::lidar)
      .def_readwrite("range_down", &SensorSuiteParams::range_down)
      .def_readwrite("range_up", &SensorSuiteParams::range_up)
      .def_readwrite("imu_count", &SensorSuiteParams::imu_count)
      .def_readwrite("imu", &SensorSuiteParams::imu)
      .def_readwrite("depth", &SensorSuiteParams::depth);
}

void define_mcl_params(py::module_& m) {
  py::enum_<ObservationModel>(m, "ObservationModel")
      .value("likelihood_field", ObservationModel::kLikelihoodField)
      .value("beam", ObservationModel::kBeamFast)
      .value("beam_octomap", ObservationModel::kBeamOctomap);
  params<MotionNoise>(m, "MotionNoise")
      .def_readwrite("xy_per_m", &MotionNoise::xy_per_m)
      .def_readwrite("yaw_per_rad", &MotionNoise::yaw_per_rad)
      .def_readwrite("yaw_per_m", &MotionNoise::yaw_per_m)
      .def_readwrite("z_per_m", &MotionNoise::z_per_m)
      .def_readwrite("xy_per_sqrt_s", &MotionNoise::xy_per_sqrt_s)
      .def_readwrite("z_per_sqrt_s", &MotionNoise::z_per_sqrt_s)
      .def_readwrite("yaw_per_sqrt_s", &MotionNoise::yaw_per_sqrt_s);
  params<FieldParams>(m, "FieldParams")
      .def_readwrite("sigma_hit_m", &FieldParams::sigma_hit_m)
      .def_readwrite("z_hit", &FieldParams::z_hit)
      .def_readwrite("z_rand", &FieldParams::z_rand)
      .def_readwrite("max_distance_m", &FieldParams::max_distance_m)
      .def_readwrite("unknown_after_m", &FieldParams::unknown_after_m)
      .def_readwrite("p_unknown", &FieldParams::p_unknown)
      .def_readwrite("log_penalty_occupied", &FieldParams::log_penalty_occupied)
      .def_readwrite("log_penalty_unknown", &FieldParams::log_penalty_unknown);
  params<BeamModelParams>(m, "BeamModelParams")
      .def_readwrite("sigma_hit_m", &BeamModelParams::sigma_hit_m)
      .def_readwrite("z_hit", &BeamModelParams::z_hit)
      .def_readwrite("z_short", &BeamModelParams::z_short)
      .def_readwrite("z_max", &BeamModelParams::z_max)
      .def_readwrite("z_rand", &BeamModelParams::z_rand)
      .def_readwrite("lambda_short", &BeamModelParams::lambda_short);
  params<MclParams>(m, "MclParams")
      .def_readwrite("min_particles", &MclParams::min_particles)
      .def_readwrite("max_particles", &MclParams::max_particles)
      .def_readwrite("search_min_particles", &MclParams::search_min_particles)
      .def_readwrite("kld_epsilon", &MclParams::kld_epsilon)
      .def_readwrite("kld_z", &MclParams::kld_z)
      .def_readwrite("bin_xy_m", &MclParams::bin_xy_m)
      .def_readwrite("bin_z_m", &MclParams::bin_z_m)
      .def_readwrite("bin_yaw_rad", &MclParams::bin_yaw_rad)
      .def_readwrite("alpha_slow", &MclParams::alpha_slow)
      .def_readwrite("alpha_fast", &MclParams::alpha_fast)
      .def_readwrite("static_injection", &MclParams::static_injection)
      .def_readwrite("injection_cap", &MclParams::injection_cap)
      .def_readwrite("model", &MclParams::model)
      .def_readwrite("field", &MclParams::field)
      .def_readwrite("beam", &MclParams::beam)
      .def_readwrite("beam_max_range_m", &MclParams::beam_max_range_m)
      .def_readwrite("likelihood_exponent", &MclParams::likelihood_exponent)
      .def_readwrite("min_ess_share", &MclParams::min_ess_share)
      .def_readwrite("search_exponent", &MclParams::search_exponent)
      .def_readwrite("sigma_search_m", &MclParams::sigma_search_m)
      .def_readwrite("resample_threshold", &MclParams::resample_threshold)
      .def_readwrite("motion", &MclParams::motion)
      .def_readwrite("clearance_m", &MclParams::clearance_m)
      .def_readwrite("min_height_m", &MclParams::min_height_m)
      .def_readwrite("max_height_m", &MclParams::max_height_m)
      .def_readwrite("range_proposal_sigma_m", &MclParams::range_proposal_sigma_m)
      .def_readwrite("cluster_radius_m", &MclParams::cluster_radius_m)
      .def_readwrite("cluster_yaw_rad", &MclParams::cluster_yaw_rad)
      .def_readwrite("converged_sigma_xy_m", &MclParams::converged_sigma_xy_m)
      .def_readwrite("converged_sigma_yaw_rad", &MclParams::converged_sigma_yaw_rad)
      .def_readwrite("converged_weight", &MclParams::converged_weight)
      .def_readwrite("converged_updates", &MclParams::converged_updates)
      .def_readwrite("min_fit", &MclParams::min_fit)
      .def_readwrite("lost_ratio", &MclParams::lost_ratio)
      .def_readwrite("lost_updates", &MclParams::lost_updates)
      .def_readwrite("covariance_floor_xy_m", &MclParams::covariance_floor_xy_m)
      .def_readwrite("covariance_floor_z_m", &MclParams::covariance_floor_z_m)
      .def_readwrite("covariance_floor_yaw_rad", &MclParams::covariance_floor_yaw_rad);
  params<InertialParams>(m, "InertialParams")
      .def_readwrite("gyro_noise_density", &InertialParams::gyro_noise_density)
      .def_readwrite("accel_noise_density", &InertialParams::accel_noise_density)
      .def_readwrite("gyro_bias_walk", &InertialParams::gyro_bias_walk)
      .def_readwrite("accel_bias_walk", &InertialParams::accel_bias_walk)
      .def_readwrite("imu_count", &InertialParams::imu_count)
      .def_readwrite("initial_gyro_bias_rps", &InertialParams::initial_gyro_bias_rps)
      .def_readwrite("initial_accel_bias_mps2", &InertialParams::initial_accel_bias_mps2)
      .def_readwrite("gravity_noise_mps2", &InertialParams::gravity_noise_mps2)
      .def_readwrite("gravity_gate_mps2", &InertialParams::gravity_gate_mps2);
  params<SensorMount>(m, "SensorMount")
      .def_readwrite("p_body_m", &SensorMount::p_body_m)
      .def_readwrite("rpy_rad", &SensorMount::rpy_rad);
  params<MatcherParams>(m, "MatcherParams")
      .def_readwrite("coarse_xy_m", &MatcherParams::coarse_xy_m)
      .def_readwrite("coarse_yaw_rad", &MatcherParams::coarse_yaw_rad)
      .def_readwrite("coarse_sigma_m", &MatcherParams::coarse_sigma_m)
      .def_readwrite("fine_xy_m", &MatcherParams::fine_xy_m)
      .def_readwrite("fine_yaw_rad", &MatcherParams::fine_yaw_rad)
      .def_readwrite("coarse_points", &MatcherParams::coarse_points)
      .def_readwrite("candidates", &MatcherParams::candidates)
      .def_readwrite("coarse_distinct_m", &MatcherParams::coarse_distinct_m)
      .def_readwrite("distinct_m", &MatcherParams::distinct_m)
      .def_readwrite("distinct_yaw_rad", &MatcherParams::distinct_yaw_rad)
      .def_readwrite("layer_m", &MatcherParams::layer_m)
      .def_readwrite("refine_z_m", &MatcherParams::refine_z_m);
  params<GlobalLocalizerParams>(m, "GlobalLocalizerParams")
      .def_readwrite("mcl", &GlobalLocalizerParams::mcl)
      .def_readwrite("inertial", &GlobalLocalizerParams::inertial)
      .def_readwrite("global_particles", &GlobalLocalizerParams::global_particles)
      .def_readwrite("scan_beams", &GlobalLocalizerParams::scan_beams)
      .def_readwrite("update_interval_s", &GlobalLocalizerParams::update_interval_s)
      .def_readwrite("range_weight", &GlobalLocalizerParams::range_weight)
      .def_readwrite("lidar_min_range_m", &GlobalLocalizerParams::lidar_min_range_m)
      .def_readwrite("lidar_max_range_m", &GlobalLocalizerParams::lidar_max_range_m)
      .def_readwrite("range_min_m", &GlobalLocalizerParams::range_min_m)
      .def_readwrite("range_max_m", &GlobalLocalizerParams::range_max_m)
      .def_readwrite("range_median", &GlobalLocalizerParams::range_median)
      .def_readwrite("range_max_age_s", &GlobalLocalizerParams::range_max_age_s)
      .def_readwrite("feed_back", &GlobalLocalizerParams::feed_back)
      .def_readwrite("fix_inflation", &GlobalLocalizerParams::fix_inflation)
      .def_readwrite("track_restart_s", &GlobalLocalizerParams::track_restart_s)
      .def_readwrite("check_ambiguity", &GlobalLocalizerParams::check_ambiguity)
      .def_readwrite("matcher", &GlobalLocalizerParams::matcher)
      .def_readwrite("check_bundle_s", &GlobalLocalizerParams::check_bundle_s)
      .def_readwrite("check_scans", &GlobalLocalizerParams::check_scans)
      .def_readwrite("check_points", &GlobalLocalizerParams::check_points)
      .def_readwrite("ambiguity_log_odds", &GlobalLocalizerParams::ambiguity_log_odds)
      .def_readwrite("proposal_interval_s", &GlobalLocalizerParams::proposal_interval_s)
      .def_readwrite("proposal_particles", &GlobalLocalizerParams::proposal_particles)
      .def_readwrite("lidar", &GlobalLocalizerParams::lidar)
      .def_readwrite("range_up", &GlobalLocalizerParams::range_up)
      .def_readwrite("range_down", &GlobalLocalizerParams::range_down);
}

void define_refinement_params(py::module_& m) {
  params<TargetParams>(m, "TargetParams")
      .def_readwrite("d_pla_m", &TargetParams::d_pla_m)
      .def_readwrite("max_range_m", &TargetParams::max_range_m)
      .def_readwrite("azimuth_step_rad", &TargetParams::azimuth_step_rad)
      .def_readwrite("elevation_step_rad", &TargetParams::elevation_step_rad)
      .def_readwrite("point_radius_m", &TargetParams::point_radius_m)
      .def_readwrite("tolerance_m", &TargetParams::tolerance_m);
  params<BundleParams>(m, "BundleParams")
      .def_readwrite("scans", &BundleParams::scans)
      .def_readwrite("voxel_m", &BundleParams::voxel_m)
      .def_readwrite("outlier_jump_m", &BundleParams::outlier_jump_m)
      .def_readwrite("min_range_m", &BundleParams::min_range_m)
      .def_readwrite("max_range_m", &BundleParams::max_range_m)
      .def_readwrite("noise_floor_m", &BundleParams::noise_floor_m)
      .def_readwrite("noise_fraction", &BundleParams::noise_fraction);
  params<IcpParams>(m, "IcpParams")
      .def_readwrite("max_iterations", &IcpParams::max_iterations)
      .def_readwrite("max_correspondence_m", &IcpParams::max_correspondence_m)
      .def_readwrite("median_factor", &IcpParams::median_factor)
      .def_readwrite("median_floor_m", &IcpParams::median_floor_m)
      .def_readwrite("one_to_one", &IcpParams::one_to_one)
      .def_readwrite("ransac", &IcpParams::ransac)
      .def_readwrite("ransac_iterations", &IcpParams::ransac_iterations)
      .def_readwrite("ransac_sample", &IcpParams::ransac_sample)
      .def_readwrite("ransac_threshold_m", &IcpParams::ransac_threshold_m)
      .def_readwrite("kernel_m", &IcpParams::kernel_m)
      .def_readwrite("point_to_line_steps", &IcpParams::point_to_line_steps)
      .def_readwrite("degenerate_ratio", &IcpParams::degenerate_ratio)
      .def_readwrite("translation_epsilon_m", &IcpParams::translation_epsilon_m)
      .def_readwrite("rotation_epsilon_rad", &IcpParams::rotation_epsilon_rad)
      .def_readwrite("min_correspondences", &IcpParams::min_correspondences)
      .def_readwrite("min_inlier_share", &IcpParams::min_inlier_share)
      .def_readwrite("covariance_inflation", &IcpParams::covariance_inflation)
      .def_readwrite("covariance_floor_xy_m", &IcpParams::covariance_floor_xy_m)
      .def_readwrite("covariance_floor_yaw_rad", &IcpParams::covariance_floor_yaw_rad)
      .def_readwrite("seed", &IcpParams::seed);
  params<VerticalParams>(m, "VerticalParams")
      .def_readwrite("interval_s", &VerticalParams::interval_s)
      .def_readwrite("obstacle_gate_m", &VerticalParams::obstacle_gate_m)
      .def_readwrite("gate_m", &VerticalParams::gate_m)
      .def_readwrite("sigma_m", &VerticalParams::sigma_m)
      .def_readwrite("sigma_up_only_m", &VerticalParams::sigma_up_only_m)
      .def_readwrite("stuck_readings", &VerticalParams::stuck_readings)
      .def_readwrite("max_range_m", &VerticalParams::max_range_m)
      .def_readwrite("voxel_offset", &VerticalParams::voxel_offset)
      .def_readwrite("ray_spread_m", &VerticalParams::ray_spread_m)
      .def_readwrite("agree_m", &VerticalParams::agree_m)
      .def_readwrite("reacquire_after_s", &VerticalParams::reacquire_after_s)
      .def_readwrite("reacquire_gate_m", &VerticalParams::reacquire_gate_m);
}

void define_pipeline_params(py::module_& m) {
  params<PoseFilterParams>(m, "PoseFilterParams")
      .def_readwrite("sigma_xy_m", &PoseFilterParams::sigma_xy_m)
      .def_readwrite("sigma_z_m", &PoseFilterParams::sigma_z_m)
      .def_readwrite("sigma_yaw_rad", &PoseFilterParams::sigma_yaw_rad)
      .def_readwrite("xy_per_m", &PoseFilterParams::xy_per_m);
  params<SupervisorParams>(m, "SupervisorParams")
      .def_readwrite("icp_interval_s", &SupervisorParams::icp_interval_s)
      .def_readwrite("global_interval_s", &SupervisorParams::global_interval_s)
      .def_readwrite("max_eps_m2", &SupervisorParams::max_eps_m2)
      .def_readwrite("max_disagreement_m", &SupervisorParams::max_disagreement_m)
      .def_readwrite("max_disagreement_yaw_rad", &SupervisorParams::max_disagreement_yaw_rad)
      .def_readwrite("reset_after", &SupervisorParams::reset_after)
      .def_readwrite("mcl_inflation", &SupervisorParams::mcl_inflation)
      .def_readwrite("mcl_gate", &SupervisorParams::mcl_gate)
      .def_readwrite("icp_gate", &SupervisorParams::icp_gate)
      .def_readwrite("target_refresh_m", &SupervisorParams::target_refresh_m)
      .def_readwrite("target_refresh_z_m", &SupervisorParams::target_refresh_z_m)
      .def_readwrite("target_refresh_rad", &SupervisorParams::target_refresh_rad)
      .def_readwrite("target_cell_m", &SupervisorParams::target_cell_m)
      .def_readwrite("raster_cell_m", &SupervisorParams::raster_cell_m)
      .def_readwrite("normal_radius_m", &SupervisorParams::normal_radius_m)
      .def_readwrite("fused_feeds_navigator", &SupervisorParams::fused_feeds_navigator)
      .def_readwrite("fit_distance_m", &SupervisorParams::fit_distance_m)
      .def_readwrite("min_fit", &SupervisorParams::min_fit)
      .def_readwrite("diverge_after", &SupervisorParams::diverge_after);
  params<PipelineParams>(m, "PipelineParams")
      .def_readwrite("global_localizer", &PipelineParams::global)
      .def_readwrite("bundle", &PipelineParams::bundle)
      .def_readwrite("target", &PipelineParams::target)
      .def_readwrite("icp", &PipelineParams::icp)
      .def_readwrite("vertical", &PipelineParams::vertical)
      .def_readwrite("fusion", &PipelineParams::fusion)
      .def_readwrite("supervisor", &PipelineParams::supervisor);
}

void define_statuses(py::module_& m) {
  py::enum_<MclStatus>(m, "MclStatus")
      .value("uninitialized", MclStatus::kUninitialized)
      .value("searching", MclStatus::kSearching)
      .value("converged", MclStatus::kConverged)
      .value("lost", MclStatus::kLost)
      .value("ambiguous", MclStatus::kAmbiguous);
  py::enum_<IcpStatus>(m, "IcpStatus")
      .value("ok", IcpStatus::kOk)
      .value("too_few_points", IcpStatus::kTooFewPoints)
      .value("too_few_correspondences", IcpStatus::kTooFewCorrespondences)
      .value("not_converged", IcpStatus::kNotConverged);
  py::enum_<LocalStatus>(m, "LocalStatus")
      .value("waiting", LocalStatus::kWaiting)
      .value("ok", LocalStatus::kOk)
      .value("invalid", LocalStatus::kInvalid)
      .value("rejected", LocalStatus::kRejected)
      .value("reset", LocalStatus::kReset);
  py::enum_<VerticalStatus>(m, "VerticalStatus")
      .value("both", VerticalStatus::kBoth)
      .value("down", VerticalStatus::kDown)
      .value("up", VerticalStatus::kUp)
      .value("propagated", VerticalStatus::kPropagated);
  py::enum_<FusedStatus>(m, "FusedStatus")
      .value("uninitialized", FusedStatus::kUninitialized)
      .value("global", FusedStatus::kGlobal)
      .value("local", FusedStatus::kLocal)
      .value("dead_reckoning", FusedStatus::kDeadReckoning)
      .value("diverged", FusedStatus::kDiverged);
}

}  // namespace

void define_params(py::module_& m) {
  params<ChurchParams>(m, "ChurchParams")
      .def_readwrite("nave_length_m", &ChurchParams::nave_length_m)
      .def_readwrite("nave_width_m", &ChurchParams::nave_width_m)
      .def_readwrite("aisle_width_m", &ChurchParams::aisle_width_m)
      .def_readwrite("nave_height_m", &ChurchParams::nave_height_m)
      .def_readwrite("aisle_height_m", &ChurchParams::aisle_height_m)
      .def_readwrite("bays", &ChurchParams::bays)
      .def_readwrite("choir_loft", &ChurchParams::choir_loft)
      .def_readwrite("seed", &ChurchParams::seed);
  define_sensor_params(m);
  define_mcl_params(m);
  define_refinement_params(m);
  define_pipeline_params(m);
  define_statuses(m);
}

}  // namespace dronument::bindings
