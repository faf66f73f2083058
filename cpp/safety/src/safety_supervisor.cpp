// SPDX-License-Identifier: BSD-3-Clause
// The supervisor's step: causes, the automatic escalation, the operator's command, the state.
#include "dronument/safety/safety_supervisor.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "dronument/core/check.hpp"

namespace dronument {

namespace {

constexpr double kTimeSlackS = 1e-9;

bool is_reaction(SafetyAction a) {
  return a >= SafetyAction::kHold;
}

/// A distance still to fly; an unknown one (NaN) is taken as endless, so the battery checks
/// fail rather than pass on it.
double way_m(double distance_m) {
  return std::isnan(distance_m) ? std::numeric_limits<double>::infinity()
                                : std::max(0.0, distance_m);
}

SafetyAction ordered_action(OperatorCommand c) {
  switch (c) {
    case OperatorCommand::kHold:
      return SafetyAction::kHold;
    case OperatorCommand::kTerminateTrajectory:
      return SafetyAction::kTerminateTrajectory;
    case OperatorCommand::kReturnToTakeoff:
      return SafetyAction::kReturnToTakeoff;
    case OperatorCommand::kLand:
      return SafetyAction::kLand;
    case OperatorCommand::kFailsafeLand:
      return SafetyAction::kFailsafeLand;
    case OperatorCommand::kDisarm:
      return SafetyAction::kDisarm;
    default:
      return SafetyAction::kNone;
  }
}

SafetyState state_of(SafetyAction reaction) {
  switch (reaction) {
    case SafetyAction::kHold:
      return SafetyState::kHold;
    case SafetyAction::kTerminateTrajectory:
      return SafetyState::kTrajectoryTerminated;
    case SafetyAction::kReturnToTakeoff:
      return SafetyState::kReturning;
    case SafetyAction::kLand:
      return SafetyState::kLanding;
    case SafetyAction::kFailsafeLand:
      return SafetyState::kFailsafeLanding;
    case SafetyAction::kDisarm:
      return SafetyState::kDisarmed;
    default:
      return SafetyState::kNominal;
  }
}

/// In manual mode the operator steers: the checks only warn, except a silent link (nobody
/// steers) and the tilt-error disarm (the vehicle is not controllable).
SafetyAction capped(const SafetyCause& c, FlightMode mode) {
  if (mode != FlightMode::kManual) return c.action;
  if (c.check == SafetyCheck::kOperatorLink || c.check == SafetyCheck::kTiltError) return c.action;
  return std::min(c.action, SafetyAction::kWarn);
}

}  // namespace

ClearCondition clear_condition(SafetyAction action) {
  if (action == SafetyAction::kDisarm) return ClearCondition::kNever;
  return is_reaction(action) ? ClearCondition::kOperator : ClearCondition::kCauseClears;
}

SafetySupervisor::SafetySupervisor(const SafetyParams& params)
    : params_(params),
      mode_(params.initial_mode),
      last_contact_s_(-std::numeric_limits<double>::infinity()) {
  validate(params_);
  status_.mode = mode_;
  status_.state =
      mode_ == FlightMode::kManual ? SafetyState::kOperatorControl : SafetyState::kNominal;
}

SafetyAction SafetySupervisor::demanded(const std::vector<SafetyCause>& causes,
                                        FlightMode mode) const {
  SafetyAction most = SafetyAction::kNone;
  for (const SafetyCause& c : causes) most = std::max(most, capped(c, mode));
  return most;
}

const SafetyStatus& SafetySupervisor::step(double t_s, const SafetyInputs& in) {
  require(std::isfinite(t_s), "t_s must be a finite time in seconds");
  require(!started_ || t_s >= last_t_s_, [&] {
    return "t_s must not go back: " + std::to_string(t_s) + " s after " +
           std::to_string(last_t_s_) + " s";
  });
  started_ = true;
  last_t_s_ = t_s;
  status_.command_result = CommandResult::kNone;
  status_.command_message.clear();
  if (std::isfinite(in.operator_heartbeat_s)) {
    last_contact_s_ = std::max(last_contact_s_, in.operator_heartbeat_s);
  }
  // A command came over the link, so it proves the link as a heartbeat does.
  if (in.command != OperatorCommand::kNone) last_contact_s_ = std::max(last_contact_s_, t_s);
  if (in.controller_switched) {
    muting_ = true;
    muted_until_s_ = t_s + params_.mute_after_switch_s;
  }
  time_to_land_s_ = way_m(in.height_above_ground_m) / params_.land_speed_mps;
  time_to_return_s_ = way_m(in.distance_to_takeoff_m) / params_.return_speed_mps + time_to_land_s_;

  std::vector<SafetyCause> causes = evaluate(t_s, in);
  if (reaction_ != SafetyAction::kDisarm) {
    escalate_automatically(t_s, demanded(causes, mode_));
    if (in.command != OperatorCommand::kNone) apply_command(t_s, in.command, causes);
    if (in.touchdown && reaction_ != SafetyAction::kDisarm) {
      reaction_ = SafetyAction::kDisarm;
      ordered_ = false;
      causes.insert(causes.begin(),
                    {SafetyCheck::kTouchdown, SafetyAction::kDisarm, "touchdown: motors off"});
    }
  } else if (in.command != OperatorCommand::kNone) {
    refuse("disarmed is final");
  }
  publish(t_s, std::move(causes));
  return status_;
}

void SafetySupervisor::escalate_automatically(double t_s, SafetyAction demanded) {
  status_.escalation_pending = false;
  if (!is_reaction(demanded) || demanded <= reaction_) return;
  const bool first = !is_reaction(reaction_);
  const bool spaced =
      !escalated_ || t_s - last_escalation_s_ >= params_.escalation_spacing_s - kTimeSlackS;
  if (first || spaced || demanded == SafetyAction::kDisarm) {
    reaction_ = demanded;
    ordered_ = false;
    escalated_ = true;
    last_escalation_s_ = t_s;
  } else {
    status_.escalation_pending = true;
  }
}

void SafetySupervisor::apply_command(double t_s, OperatorCommand command,
                                     const std::vector<SafetyCause>& causes) {
  switch (command) {
    case OperatorCommand::kTakeover:
      mode_ = FlightMode::kManual;
      reaction_ = SafetyAction::kNone;
      ordered_ = false;
      // The causes are capped anew for manual mode: a silent link or a flip still act.
      escalate_automatically(t_s, demanded(causes, mode_));
      accept("takeover: manual mode");
      return;
    case OperatorCommand::kSemiAutonomous:
    case OperatorCommand::kAutonomous: {
      const FlightMode target = command == OperatorCommand::kAutonomous
                                    ? FlightMode::kAutonomous
                                    : FlightMode::kSemiAutonomous;
      const SafetyAction need = demanded(causes, target);
      if (is_reaction(need)) {
        refuse(std::string("cannot resume ") + name(target) + ": an active cause demands " +
               name(need));
        return;
      }
      mode_ = target;
      reaction_ = SafetyAction::kNone;
      ordered_ = false;
      accept(std::string("resumed ") + name(target));
      return;
    }
    case OperatorCommand::kEscalate:
      escalate_by_operator(t_s);
      return;
    default:
      order(t_s, ordered_action(command), demanded(causes, mode_));
  }
}

void SafetySupervisor::order(double t_s, SafetyAction action, SafetyAction demanded) {
  if (action < reaction_ && demanded > action) {
    refuse(std::string("cannot lower to ") + name(action) + ": an active cause demands " +
           name(demanded));
    return;
  }
  if (action > reaction_) {
    escalated_ = true;
    last_escalation_s_ = t_s;
  }
  reaction_ = action;
  ordered_ = true;
  accept(std::string("ordered ") + name(action));
}

void SafetySupervisor::escalate_by_operator(double t_s) {
  if (escalated_ && t_s - last_escalation_s_ < params_.escalation_spacing_s - kTimeSlackS) {
    refuse("escalation within " + std::to_string(params_.escalation_spacing_s) +
           " s of the previous one");
    return;
  }
  SafetyAction next = SafetyAction::kHold;
  if (reaction_ == SafetyAction::kFailsafeLand) {
    refuse("nothing to escalate to: disarm must be ordered");
    return;
  }
  if (reaction_ == SafetyAction::kLand) {
    next = SafetyAction::kFailsafeLand;
  } else if (is_reaction(reaction_)) {
    next = SafetyAction::kLand;
  }
  reaction_ = next;
  ordered_ = true;
  escalated_ = true;
  last_escalation_s_ = t_s;
  accept(std::string("escalated to ") + name(next));
}

void SafetySupervisor::accept(const std::string& message) {
  status_.command_result = CommandResult::kAccepted;
  status_.command_message = message;
}

void SafetySupervisor::refuse(const std::string& message) {
  status_.command_result = CommandResult::kRefused;
  status_.command_message = message;
}

void SafetySupervisor::publish(double t_s, std::vector<SafetyCause> causes) {
  SafetyStatus& s = status_;
  s.t_s = t_s;
  s.mode = mode_;
  for (SafetyCause& c : causes) c.action = capped(c, mode_);
  if (ordered_ && is_reaction(reaction_)) {
    causes.push_back({SafetyCheck::kOperatorCommand, reaction_,
                      std::string("operator ordered ") + name(reaction_)});
  }
  std::stable_sort(causes.begin(), causes.end(),
                   [](const SafetyCause& a, const SafetyCause& b) { return a.action > b.action; });
  s.demanded = demanded(causes, mode_);
  if (is_reaction(reaction_)) {
    s.action = reaction_;
  } else {
    s.action = s.demanded >= SafetyAction::kWarn ? SafetyAction::kWarn : SafetyAction::kNone;
  }
  if (is_reaction(reaction_)) {
    s.state = state_of(reaction_);
  } else if (mode_ == FlightMode::kManual) {
    s.state = SafetyState::kOperatorControl;
  } else {
    s.state = s.action == SafetyAction::kWarn ? SafetyState::kWarning : SafetyState::kNominal;
  }
  s.causes = std::move(causes);
  s.muted = muting_ && t_s < muted_until_s_ - kTimeSlackS;
  s.time_to_land_s = time_to_land_s_;
  s.time_to_return_s = time_to_return_s_;
}

}  // namespace dronument
