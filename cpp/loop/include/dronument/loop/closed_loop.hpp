// SPDX-License-Identifier: BSD-3-Clause
// The closed loop of the paper's system-architecture figure, flown lockstep at the dynamics
// rate: the controllers act on the localization's estimate, the vehicle flies, its sensors
// measure the flown states and the localization turns their messages into the next estimate.
// Ground truth drives the dynamics, the sensors and the records, never the controllers.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <deque>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <vector>

#include "dronument/control/flight_control.hpp"
#include "dronument/dynamics/contact.hpp"
#include "dronument/dynamics/wind_field.hpp"
#include "dronument/loop/fault_drill.hpp"
#include "dronument/loop/mpc_reference.hpp"
#include "dronument/loop/reference_tracker.hpp"
#include "dronument/pipeline/localizer.hpp"
#include "dronument/safety/battery.hpp"
#include "dronument/safety/safety_supervisor.hpp"
#include "dronument/sensors/sensor_suite.hpp"

namespace dronument {

/// What makes the controller's reference from the desired trajectory.
enum class ReferenceStage {
  kMpc,     ///< the MPC tracker (MpcReference): the paper's architecture
  kDirect,  ///< the desired trajectory itself (DirectReference)
};

/// What the vehicle is doing. A flight that starts on the floor waits there with its motors
/// idling (controller off) until the desired trajectory rises above resting height: a vehicle
/// armed on the floor does not fight the floor, and friction holds it in the wind.
enum class FlightPhase {
  kGrounded,  ///< on the floor before takeoff, motors idling
  kFlying,    ///< the controllers fly the reference
  kLanded,    ///< touchdown detected, motors stopped
};

/// How the flight ended, if it has.
enum class FlightEnd {
  kFlying,     ///< not ended
  kCollision,  ///< the guarded airframe touched the world
  kTouchdown,  ///< touchdown detected on a landing reference; motors stopped
  kDisarmed,   ///< the supervisor stopped the motors and the vehicle lies on the floor
};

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
  ReferenceStage reference_stage = ReferenceStage::kMpc;
  /// The MPC's settings; its control period must be dt_s * control_every.
  TrackerParams tracker;
  /// Touchdown: once the desired trajectory has been above resting height + 0.2 m and is back
  /// at or below resting height, a commanded thrust below this fraction of the weight (the
  /// floor carries the rest) for `touchdown_time_s` ends the flight with the motors stopped. In
  /// the air the tracker's descending limit (1 m/s^2) keeps the command above ~0.85 of the
  /// weight; a landing reference 0.3 m below the floor brings it to ~0.55.
  double touchdown_thrust_fraction = 0.6;
  double touchdown_time_s = 2.0;
  /// The safety supervisor at the control rate on what the loop observes (sensor streams, the
  /// estimate, the localizer, the controller, the battery, the map): its reaction replaces the
  /// desired trajectory (hold, terminate, return, land), flies level without position feedback
  /// (failsafe landing) or stops the motors (disarm).
  bool supervise = true;
  SafetyParams safety;
  BatteryParams battery;
  /// Failsafe landing: level, thrust = weight - gain * (v_z - descent), v_z the estimate's
  /// vertical speed (0 when not finite).
  double failsafe_descent_mps = 0.5;
  double failsafe_gain_n_s_per_m = 50.0;
  /// ... and the horizontal velocity of the inertial estimate damped at this rate (1/s; the
  /// desired horizontal acceleration is -rate * v, within 3 m/s^2), the attitude turned to it.
  double failsafe_damping_per_s = 2.0;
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
  Vec3 v_ref = Vec3::Zero(), a_ref = Vec3::Zero(), j_ref = Vec3::Zero();
  double yaw_ref_rad = 0.0;
  /// The SO(3) controller's command: collective thrust, desired tilt and body rates.
  double thrust_cmd_n = 0.0;
  double tilt_des_rad = 0.0;
  double tilt_true_rad = 0.0;  ///< evaluation only
  Vec3 omega_cmd_body_rad_s = Vec3::Zero();
  Eigen::Matrix<double, kMaxRotors, 1> rotor_speed_cmd_rad_s;
  Eigen::Matrix<double, kMaxRotors, 1> rotor_speed_rad_s;  ///< the motors' true speeds
  /// The MPC's four QPs (x, y, z, heading): status, total iterations and solve time; solved
  /// with zero iterations and time for the direct stage.
  std::array<QpStatus, kTrackerAxes> tracker_status{};
  int tracker_iterations = 0;
  double tracker_solve_s = 0.0;
  ControlStatus control_status = ControlStatus::kOk;
  bool tilt_limited = false, thrust_limited = false, mixer_saturated = false;
  FusedStatus fused_status = FusedStatus::kUninitialized;
  FlightPhase phase = FlightPhase::kFlying;
  SafetyAction safety_action = SafetyAction::kNone;  ///< the supervisor's verdict this period
  SafetyState safety_state = SafetyState::kNominal;
  /// The most severe action the active causes demand (above `safety_action` while an escalation
  /// waits) and the active checks, bit `SafetyCheck` set for each.
  SafetyAction safety_demanded = SafetyAction::kNone;
  uint32_t safety_checks = 0;
  /// What the supervisor's obstacle check saw: the nearest surface ahead in the direction of
  /// horizontal motion (map and depth camera, from the guard's rim; inf when hovering) and the
  /// stopping distance at the present speed.
  double obstacle_distance_m = std::numeric_limits<double>::infinity();
  double stopping_distance_m = 0.0;
  /// The estimate against the converged global localization (m, floor plan; 0 while MCL has
  /// not converged).
  double mcl_disagreement_m = 0.0;
  double battery_soc = 1.0;
};

/// The newest depth frame as the supervisor sees it, placed with the estimate's pose (never the
/// true one), map frame: one row per pixel.
struct DepthFrame {
  double stamp_s = std::numeric_limits<double>::quiet_NaN();  ///< NaN: none (or no estimate)
  /// The camera's position.
  Vec3 origin_map = Vec3::Constant(std::numeric_limits<double>::quiet_NaN());
  Points directions_map;  ///< per pixel, unit
  VecX range_m;           ///< along the ray (depth / axial factor); NaN without a return
  /// Per pixel: 1 when two of its four neighbours see the same surface (within 5 % of its
  /// depth), 0 for a lone return (dust, speckle) or none.
  std::vector<uint8_t> supported;
};

/// Alters the estimate after it is formed and before the controllers read it (fault drills and
/// tests: an offset, a NaN).
using EstimateFault = std::function<void(double t_s, StateEstimate& estimate_map)>;
/// Alters the sensor messages of a step before the localizer and the supervisor see them
/// (fault drills: a stream cut, frozen values, a blank scan).
using MessageFault = std::function<void(double t_s, SensorMessages& messages)>;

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
  /// `tracker` (default: the one `params.reference_stage` names) makes the controller's
  /// reference.
  /// The sensors and the localizer draw from `seed`.
  ClosedLoop(const World& world, std::vector<Walker> walkers, Dust dust, const OccupancyMap& map,
             const PointsRef& points_map, const Trajectory& desired_map,
             const ClosedLoopParams& params, uint64_t seed,
             std::unique_ptr<ReferenceTracker> tracker = nullptr);
  // The sensors keep a reference to the loop's own scene: not copied, not moved.
  ClosedLoop(const ClosedLoop&) = delete;
  ClosedLoop& operator=(const ClosedLoop&) = delete;

  /// One dynamics step; false (and nothing done) once the flight has ended.
  bool step();
  /// Steps until `t_s` is reached or the flight ends (collision or touchdown).
  void run_until(double t_s);

  double t_s() const { return t_s_; }
  long steps() const { return steps_; }
  const ClosedLoopParams& params() const { return params_; }
  const std::vector<ClosedLoopRecord>& records() const { return records_; }
  const std::optional<Collision>& collision() const { return collision_; }
  FlightEnd end() const { return end_; }
  FlightPhase phase() const { return phase_; }
  /// Time of the detected touchdown (NaN before).
  double touchdown_t_s() const { return touchdown_t_s_; }
  /// The desired trajectory flown now (the reaction's when one replaced it).
  const Trajectory& desired() const { return desired_; }
  /// Per record, the MPC's predicted (x, y, z, heading) at its horizon times (rows), map frame;
  /// empty matrices for the direct stage.
  const std::vector<HorizonSamples>& horizons() const { return horizons_; }
  const ReferenceTracker& tracker() const { return *tracker_; }
  /// The estimate (map frame) the next step's controllers read, before any fault.
  const StateEstimate& estimate_map() const { return estimate_map_; }
  const Localizer& localizer() const { return localizer_; }
  const Multirotor& vehicle() const { return vehicle_; }  ///< ground truth, for evaluation
  void set_estimate_fault(EstimateFault fault) { fault_ = std::move(fault); }
  void set_message_fault(MessageFault fault) { message_fault_ = std::move(fault); }
  /// Schedules a fault (validated; a rotor beyond the vehicle's throws).
  void add_fault(const FaultDrill& fault);
  const std::vector<FaultDrill>& faults() const { return faults_; }
  /// The operator's command, handed to the supervisor at the next control period.
  void command(OperatorCommand command) { pending_command_ = command; }
  /// Whether the operator link delivers heartbeats (it does unless cut).
  void set_operator_link(bool up) { link_up_ = up; }
  /// The operator's set-point (map frame, heading), flown from the next control period while
  /// the supervisor is in manual or semi-autonomous mode and enforces no reaction; ignored
  /// otherwise. Semi-autonomous: first cut short of what the map or the depth camera shows on
  /// the straight way there (see `filter_set_point`). A takeover hovers where the vehicle is
  /// until the first set-point; resuming the autonomous mode flies the mission on from where it
  /// was left (time-shifted).
  void set_point(const Vec3& p_map, double yaw_rad);
  /// The last set-point flown (NaN before any), and whether the filter cut it short.
  const Vec3& flown_set_point() const { return flown_set_point_; }
  bool set_point_limited() const { return set_point_limited_; }
  /// Where the supervisor's landing goes down (map frame; NaN before one): under the vehicle
  /// when the map knows the guard's column there to be clear, else the nearest clear spot
  /// within 2 m; a failsafe landing's is where it began.
  const Vec3& landing_spot_map() const { return landing_spot_map_; }
  /// How often a controlled landing was laid out again after the estimate jumped or was
  /// diverged, and how often it held level without position feedback for that (a landing does
  /// not descend on an estimate in doubt: diverged, or within 0.5 s of a jump of 0.3 m beyond
  /// its velocity).
  int landing_replans() const { return landing_replans_; }
  int landing_holds() const { return landing_holds_; }
  /// The semi-autonomous filter: walking the straight way from `from` to `to` (5 cm steps),
  /// the first point where a mapped surface comes within the guard's radius plus
  /// `obstacle_margin_m` and closer than it is at `from`, or six or more points of the newest depth
  /// frame lie inside the guard's cylinder; the set-point becomes the last point before it less the
  /// margin (or `from`). `limited` tells whether it was cut.
  Vec3 filter_set_point(const Vec3& from, const Vec3& to, bool& limited) const;
  const SafetyStatus& safety_status() const { return safety_.status(); }
  const BatteryStatus& battery() const { return battery_.status(); }
  /// The reaction the loop flies (none while the desired trajectory is flown).
  SafetyAction reaction() const { return reaction_; }
  /// The mission's desired trajectory from now on (a mission executor repairing its plan
  /// online): flown at once through a new reference stage (the controllers keep their state);
  /// what a later resume or return to takeoff flies. Before `desired`'s first sample the
  /// mission keeps what it was (a return to takeoff flies the way flown). Throws std::runtime_error
  /// while a supervisor's reaction is flown or its mode is not autonomous, std::invalid_argument
  /// when `desired` begins after now.
  void set_mission(Trajectory desired);
  /// The newest depth frame (see DepthFrame).
  const DepthFrame& depth_frame() const { return depth_frame_; }

 private:
  MultirotorOutputs append_state();
  void feed(const SensorMessages& messages);
  void record(const StateEstimate& estimate, const FlightControlOutput& out);
  void watch_touchdown();
  void watch_takeoff();
  void note_messages(const SensorMessages& m);
  SafetyInputs safety_inputs(const StateEstimate& estimate) const;
  /// Steps the supervisor; true when a new reaction replaced the reference stage.
  bool supervise(const StateEstimate& estimate);
  void react(SafetyAction action, const StateEstimate& estimate);
  /// A controlled landing laid out again from `estimate`, once it is trusted after a doubt.
  void replan_landing(const StateEstimate& estimate);
  /// A controlled landing holds level without position feedback (its estimate is in doubt).
  void hold_landing();
  double landing_bottom_map() const;  ///< where a landing's descent ends (through the floor)
  /// The supervisor's mode changed (takeover, resume): what the loop flies follows it.
  bool follow_mode(FlightMode mode, const StateEstimate& estimate);
  bool depth_blocked(const Vec3& p_map) const;
  bool column_clear(const Vec3& p_map) const;
  Vec3 landing_spot(const Vec3& from_map) const;
  void replace_desired(Trajectory desired);
  /// The mission at `t_s`, the way flown before a `set_mission` trajectory's first sample.
  void mission_at(double t_s, Vec3& p, Vec3& v, Vec3& a, double& yaw) const;
  /// The faults acting on the vehicle, the battery and the desired trajectory at this step.
  void apply_faults();
  void apply_false_fixes();
  void fault_estimate(StateEstimate& estimate) const;
  /// The obstacle check's distance ahead (see ClosedLoopRecord::obstacle_distance_m).
  double obstacle_distance(const StateEstimate& estimate) const;
  double stopping_distance(const StateEstimate& estimate) const;
  FlightControlOutput failsafe_command(const StateEstimate& estimate, double descent_mps);

  ClosedLoopParams params_;
  Trajectory desired_;
  Trajectory mission_;                      // the flight's first desired trajectory or the last set
  std::optional<Trajectory> flown_before_;  // the mission before set_mission's first sample
  double mission_left_s_ = std::nan("");    // when a reaction replaced it
  Scene scene_;
  Multirotor vehicle_;
  ContactMonitor contact_;
  WindField wind_;
  StateHistory history_;
  SensorSuite sensors_;
  Localizer localizer_;
  FlightControl control_;
  std::unique_ptr<ReferenceTracker> tracker_;
  const OccupancyMap& map_;
  EstimateFault fault_;
  MessageFault message_fault_;
  std::vector<FaultDrill> faults_;
  std::vector<char> fault_started_;  // per fault: its onset has been applied
  StreamFaults stream_faults_;
  std::vector<Vec3> depth_rays_body_;  // the depth camera's pixel rays (body frame, unit)
  std::vector<double> depth_axial_;    // their length along the optical axis per unit range
  Points depth_points_map_;            // the newest depth frame's points (map frame)
  DepthFrame depth_frame_;             // ... and its rays
  SafetySupervisor safety_;
  Battery battery_;
  SafetyAction reaction_ = SafetyAction::kNone;
  OperatorCommand pending_command_ = OperatorCommand::kNone;
  bool have_set_point_ = false;
  Vec3 pending_set_point_ = Vec3::Zero();
  double pending_yaw_ = 0.0;
  Vec3 flown_set_point_ = Vec3::Constant(std::numeric_limits<double>::quiet_NaN());
  bool set_point_limited_ = false;
  Vec3 landing_spot_map_ = Vec3::Constant(std::numeric_limits<double>::quiet_NaN());
  Vec3 supervised_p_ = Vec3::Zero(), supervised_v_ = Vec3::Zero();  // the last cycle's estimate
  double supervised_t_ = std::numeric_limits<double>::quiet_NaN();  // NaN: no cycle yet
  int landing_replans_ = 0, landing_holds_ = 0;
  bool landing_held_ = false;  // a landing holding level while its estimate is in doubt
  double jump_t_s_ = -std::numeric_limits<double>::infinity();  // the estimate's last jump
  FlightMode mode_seen_ = FlightMode::kAutonomous;
  bool link_up_ = true;
  double last_heartbeat_s_ = 0.0;
  bool switched_ = false;  // a controller or reference-stage switch at this control period
  bool touchdown_now_ = false;
  double obstacle_m_ = std::numeric_limits<double>::infinity(), stopping_m_ = 0.0;
  double disagreement_m_ = 0.0;
  Vec3 takeoff_map_ = Vec3::Zero();
  // The sensor streams as the supervisor sees them: newest stamp, frozen, blank.
  struct StreamSeen {
    double last_s = -std::numeric_limits<double>::infinity();
    bool frozen = false, blank = false;
    std::vector<double> previous;
    std::deque<double> stamps;  // of the last second, for the measured rate
  };
  StreamSeen lidar_seen_, imu_seen_, down_seen_, up_seen_, depth_seen_;
  /// Messages per second of a stream over the last second (inf during the flight's first).
  double rate_of(const StreamSeen& seen) const;

  double t0_s_, t_s_;
  long steps_ = 0;
  TrackingReference reference_;
  StateEstimate estimate_map_;
  Vec3 gyro_mean_ = Vec3::Zero();  // the latest IMU reading, mean of the IMUs
  bool have_gyro_ = false;
  std::vector<ClosedLoopRecord> records_;
  std::vector<HorizonSamples> horizons_;
  std::optional<Collision> collision_;
  FlightEnd end_ = FlightEnd::kFlying;
  double rest_z_map_;
  FlightPhase phase_ = FlightPhase::kFlying;
  bool airborne_ = false;                // the desired trajectory has left the floor
  double light_since_s_ = std::nan("");  // start of the current low-thrust run on landing
  double touchdown_t_s_ = std::nan("");
};

}  // namespace dronument
