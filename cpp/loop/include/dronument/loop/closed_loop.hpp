// SPDX-License-Identifier: BSD-3-Clause
// The closed loop of the paper's system-architecture figure, flown lockstep at the dynamics
// rate: the controllers act on the localization's estimate, the vehicle flies, its sensors
// measure the flown states and the localization turns their messages into the next estimate.
// Ground truth drives the dynamics, the sensors and the records, never the controllers.
#pragma once

#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <vector>

#include "dronument/control/flight_control.hpp"
#include "dronument/dynamics/contact.hpp"
#include "dronument/dynamics/wind_field.hpp"
#include "dronument/loop/reference_tracker.hpp"
#include "dronument/pipeline/localizer.hpp"
#include "dronument/sensors/sensor_suite.hpp"

namespace dronument {

/// Everything the loop flies with. The controllers and the localization work in the map frame
/// (the prepared map's), the dynamics, the sensors and the wind in the world frame; the two
/// differ by a translation: p_world = p_map + map_origin_world_m.
struct ClosedLoopParams {
  double dt_s = 0.002;    ///< dynamics and autopilot (rate loop, mixer) period: 500 Hz
  int control_every = 5;  ///< SO(3) controller and reference stage every 5 steps: 100 Hz
  Vec3 map_origin_world_m = Vec3::Zero();  ///< the map frame's origin in the world frame
  /// Height of the floor plane (world z); -inf: no floor.
  double floor_height_world_m = -std::numeric_limits<double>::infinity();
  /// 1-sigma of the known takeoff pose (x, y, z, yaw; m, rad) the localizer starts from.
  Eigen::Vector4d takeoff_sigma = Eigen::Vector4d(0.1, 0.1, 0.05, 0.03);
  int takeoff_particles = 1000;
  double history_horizon_s = 2.0;  ///< flown states kept for the sensors
  MultirotorParams vehicle;
  SensorSuiteParams sensors;
  PipelineParams pipeline;
  So3ControllerParams so3;
  RateControllerParams rate;
  WindFieldParams wind;  ///< no openings and no gusts: still air
};

/// Throws std::invalid_argument naming the first field out of range.
void validate(const ClosedLoopParams& params);

/// One control period's record, at the time of its controller update. True values are for
/// evaluation only. Rotor commands beyond the vehicle's rotor count are NaN.
struct ClosedLoopRecord {
  double t_s = 0.0;
  Vec3 p_true_map = Vec3::Zero(), v_true = Vec3::Zero();
  double yaw_true_rad = 0.0;
  Vec3 p_est_map = Vec3::Zero(), v_est = Vec3::Zero();
  double yaw_est_rad = 0.0;
  bool estimate_valid = true;     ///< every value of the estimate finite
  Vec3 p_des_map = Vec3::Zero();  ///< the desired trajectory
  double yaw_des_rad = 0.0;
  Vec3 p_ref_map = Vec3::Zero();  ///< the reference stage's output the controller tracked
  double yaw_ref_rad = 0.0;
  Eigen::Matrix<double, kMaxRotors, 1> rotor_speed_cmd_rad_s;
  ControlStatus control_status = ControlStatus::kOk;
  bool tilt_limited = false, thrust_limited = false, mixer_saturated = false;
  FusedStatus fused_status = FusedStatus::kUninitialized;
};

/// Alters the estimate after it is formed and before the controllers read it (fault drills and
/// tests: an offset, a NaN).
using EstimateFault = std::function<void(double t_s, StateEstimate& estimate_map)>;

/// The lockstep loop. Per dynamics step: (1) the controllers' command from the latest estimate
/// and the reference at t; (2) the dynamics step in the wind at the vehicle, then the contact
/// check (a collision ends the flight); (3) the new state into the state history; (4) every
/// sensor message completed by then to the localizer in time order; (5) the estimate for the
/// next step. The same inputs and seed give the same records, bit for bit.
class ClosedLoop {
 public:
  /// `world` (what the vehicle hits and the sensors see, with `walkers` and `dust`) and `map`
  /// (the localizer's, with its survey points `points_map`) must outlive the loop. The flight
  /// starts at `desired_map`'s first sample, at rest: on the floor when that pose is at most
  /// 5 cm above resting height, else hovering; the localizer starts from that known pose.
  /// `tracker` (default: the desired trajectory itself) makes the controller's reference.
  /// The sensors and the localizer draw from `seed`.
  ClosedLoop(const World& world, std::vector<Walker> walkers, Dust dust, const OccupancyMap& map,
             const PointsRef& points_map, const Trajectory& desired_map,
             const ClosedLoopParams& params, uint64_t seed,
             std::unique_ptr<ReferenceTracker> tracker = nullptr);
  // The sensors keep a reference to the loop's own scene: not copied, not moved.
  ClosedLoop(const ClosedLoop&) = delete;
  ClosedLoop& operator=(const ClosedLoop&) = delete;

  /// One dynamics step; false (and nothing done) once the flight has ended in a collision.
  bool step();
  /// Steps until `t_s` is reached or a collision ends the flight.
  void run_until(double t_s);

  double t_s() const { return t_s_; }
  long steps() const { return steps_; }
  const ClosedLoopParams& params() const { return params_; }
  const std::vector<ClosedLoopRecord>& records() const { return records_; }
  const std::optional<Collision>& collision() const { return collision_; }
  /// The estimate (map frame) the next step's controllers read, before any fault.
  const StateEstimate& estimate_map() const { return estimate_map_; }
  const Localizer& localizer() const { return localizer_; }
  const Multirotor& vehicle() const { return vehicle_; }  ///< ground truth, for evaluation
  void set_estimate_fault(EstimateFault fault) { fault_ = std::move(fault); }

 private:
  void append_state();
  void feed(const SensorMessages& messages);
  void record(const StateEstimate& estimate, const FlightControlOutput& out);

  ClosedLoopParams params_;
  Trajectory desired_;
  Scene scene_;
  Multirotor vehicle_;
  ContactMonitor contact_;
  WindField wind_;
  StateHistory history_;
  SensorSuite sensors_;
  Localizer localizer_;
  FlightControl control_;
  std::unique_ptr<ReferenceTracker> tracker_;
  EstimateFault fault_;

  double t0_s_, t_s_;
  long steps_ = 0;
  TrackingReference reference_;
  StateEstimate estimate_map_;
  Vec3 gyro_mean_ = Vec3::Zero();  // the latest IMU reading, mean of the IMUs
  bool have_gyro_ = false;
  std::vector<ClosedLoopRecord> records_;
  std::optional<Collision> collision_;
};

}  // namespace dronument
