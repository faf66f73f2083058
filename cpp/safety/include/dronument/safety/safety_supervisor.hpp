// SPDX-License-Identifier: BSD-3-Clause
// The fault-detection state machine: observations in, one ranked reaction out, at 100 Hz.
#pragma once

#include <string>
#include <vector>

#include "dronument/safety/safety_params.hpp"
#include "dronument/safety/safety_types.hpp"

namespace dronument {

/// How an enforced action ends.
enum class ClearCondition : int {
  kCauseClears = 0,  ///< by itself once no cause demands it (warn)
  kOperator = 1,     ///< only by an operator command (hold up to failsafe landing)
  kNever = 2,        ///< final (disarm)
};
ClearCondition clear_condition(SafetyAction action);

/// One edge of the state graph and what takes it.
struct SafetyTransition {
  SafetyState from = SafetyState::kNominal;
  SafetyState to = SafetyState::kNominal;
  std::string trigger;
};

/// Every transition the supervisor can take (the graph the tests hold it to).
std::vector<SafetyTransition> safety_transitions();
/// The transition table as Graphviz DOT text (states ranked by severity).
std::string safety_transitions_dot();

/// A pure state machine (PX4's failsafe design): the time is passed in, nothing is read from a
/// clock, the same inputs give the same outputs. Step it at 100 Hz.
///
/// Reactions. Every check maps its observation to a demanded action; the most severe active one
/// wins. Warn follows the causes (it clears with them). Hold and above latch: the enforced
/// reaction only rises, never falls by itself, whether or not its cause clears.
///
/// Escalation. The first reaction (from nominal, warning or operator control) is enforced at
/// the step its threshold is crossed. A further automatic rise waits until
/// `escalation_spacing_s` after the previous rise (the control manager's 2 s); disarm does not
/// wait (a flip is not survivable). The operator's `kEscalate` climbs one rung (hold, land,
/// failsafe landing) and is refused within the spacing.
///
/// Muting. The control checks (position, tilt, tilt error, heading, throttle) are muted for
/// `mute_after_switch_s` after an input with `controller_switched`; the estimation, sensor,
/// battery, area and link checks are not (a switch cannot explain them).
///
/// Operator priority, in this order:
///  1. Disarmed is final: every command is refused.
///  2. `kDisarm` is always accepted.
///  3. `kTakeover` is accepted in every other state (also during holds and failsafe landings):
///     manual mode, enforced reaction dropped. In manual mode the automatic checks are capped at
///     warn, except the operator-link loss (nobody is steering) and the tilt-error disarm.
///  4. An ordered reaction (hold ... failsafe landing) is enforced at once, no spacing; a rise
///     counts as an escalation for the spacing of the next automatic one. A lower order than the
///     enforced reaction is accepted only when no active cause demands more.
///  5. `kSemiAutonomous` / `kAutonomous` (resume) are accepted only when no active cause
///     demands hold or more; they drop the enforced reaction.
///  Any command counts as a heartbeat of the operator link (it came over the link).
///
/// Link loss. No heartbeat for `link_loss_s`: hold; `link_loss_hold_s` later: the
/// `link_loss_action` (return, or land where the battery says a return cannot be made).
///
/// Touchdown (the loop's detector) disarms from any state.
class SafetySupervisor {
 public:
  explicit SafetySupervisor(const SafetyParams& params = {});

  const SafetyParams& params() const { return params_; }
  /// One step at time `t_s` (s, finite, not before the previous step).
  const SafetyStatus& step(double t_s, const SafetyInputs& inputs);
  const SafetyStatus& status() const { return status_; }
  SafetyState state() const { return status_.state; }

 private:
  /// The causes active at `t_s`, with the actions their rules demand before any mode cap.
  std::vector<SafetyCause> evaluate(double t_s, const SafetyInputs& in);
  void check_sensors(double t_s, const SafetyInputs& in, std::vector<SafetyCause>& out) const;
  void check_estimation(double t_s, const SafetyInputs& in, std::vector<SafetyCause>& out);
  void check_control(double t_s, const SafetyInputs& in, std::vector<SafetyCause>& out);
  void check_battery(const SafetyInputs& in, std::vector<SafetyCause>& out) const;
  void check_area(const SafetyInputs& in, std::vector<SafetyCause>& out) const;
  void check_link(double t_s, const SafetyInputs& in, std::vector<SafetyCause>& out) const;
  /// The most severe action of `causes` once capped for `mode`.
  SafetyAction demanded(const std::vector<SafetyCause>& causes, FlightMode mode) const;
  void escalate_automatically(double t_s, SafetyAction demanded);
  void apply_command(double t_s, OperatorCommand command, const std::vector<SafetyCause>& causes);
  void order(double t_s, SafetyAction action, SafetyAction demanded);
  void escalate_by_operator(double t_s);
  void accept(const std::string& message);
  void refuse(const std::string& message);
  void publish(double t_s, std::vector<SafetyCause> causes);

  struct Persistence {
    bool running = false;
    double since_s = 0.0;  ///< start of the present run of the condition
    /// True once `condition` has held for `hold_s`.
    bool update(bool condition, double t_s, double hold_s);
  };

  SafetyParams params_;
  SafetyStatus status_;
  FlightMode mode_;
  SafetyAction reaction_ = SafetyAction::kNone;  ///< the latched reaction (hold and above)
  bool ordered_ = false;                         ///< the latched reaction is the operator's order
  bool started_ = false;
  double last_t_s_ = 0.0;
  bool escalated_ = false;
  double last_escalation_s_ = 0.0;
  bool muting_ = false;
  double muted_until_s_ = 0.0;
  double last_contact_s_;
  double time_to_land_s_ = 0.0, time_to_return_s_ = 0.0;
  Persistence tilt_error_, throttle_, mcl_lost_, diverged_;
};

}  // namespace dronument
