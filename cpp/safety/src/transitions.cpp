// SPDX-License-Identifier: BSD-3-Clause
// The state graph, derived from the same rules the step follows (see safety_supervisor.hpp).
#include <string>
#include <vector>

#include "dronument/safety/safety_supervisor.hpp"

namespace dronument {

namespace {

constexpr SafetyState kStates[] = {SafetyState::kNominal,
                                   SafetyState::kWarning,
                                   SafetyState::kHold,
                                   SafetyState::kTrajectoryTerminated,
                                   SafetyState::kReturning,
                                   SafetyState::kLanding,
                                   SafetyState::kFailsafeLanding,
                                   SafetyState::kOperatorControl,
                                   SafetyState::kDisarmed};

/// The rank of a reaction state (hold 2 ... failsafe landing 6), 0 for the others.
int rank(SafetyState s) {
  return s >= SafetyState::kHold && s <= SafetyState::kFailsafeLanding ? static_cast<int>(s) : 0;
}

/// What takes `from` to `to`, empty when nothing does.
std::string trigger(SafetyState from, SafetyState to) {
  using S = SafetyState;
  if (from == S::kDisarmed) return "";
  if (to == S::kDisarmed) return "tilt-error disarm, operator disarm or touchdown";
  if (to == S::kOperatorControl) return "operator takeover";
  if (rank(to) > 0) {
    if (from == S::kOperatorControl) return "operator order or operator-link loss";
    if (rank(from) == 0) return "a check demands it or the operator orders it";
    if (rank(to) > rank(from)) return "escalation (2 s spacing) or operator order";
    return "operator order, no cause demanding more";
  }
  if (from == S::kNominal && to == S::kWarning) return "a warning starts";
  if (from == S::kWarning && to == S::kNominal) return "the warnings clear";
  return "operator resumes a mode, no cause demanding a reaction";
}

}  // namespace

std::vector<SafetyTransition> safety_transitions() {
  std::vector<SafetyTransition> out;
  for (SafetyState from : kStates) {
    for (SafetyState to : kStates) {
      if (from == to) continue;
      std::string why = trigger(from, to);
      if (!why.empty()) out.push_back({from, to, std::move(why)});
    }
  }
  return out;
}

std::string safety_transitions_dot() {
  std::string dot = "digraph safety {\n  rankdir=LR;\n  node [shape=box, style=rounded];\n";
  dot += "  \"disarmed\" [shape=doubleoctagon];\n";
  for (const SafetyTransition& t : safety_transitions()) {
    dot += std::string("  \"") + name(t.from) + "\" -> \"" + name(t.to) + "\" [label=\"" +
           t.trigger + "\"];\n";
  }
  return dot + "}\n";
}

}  // namespace dronument
