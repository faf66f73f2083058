// SPDX-License-Identifier: BSD-3-Clause
// A battery pack as an open-circuit voltage behind an internal resistance, discharged by the
// electrical power the vehicle draws.
#pragma once

#include <limits>
#include <vector>

namespace dronument {

/// A lithium-polymer pack. Default: 6 cells in series, 266 Wh (12 Ah at 22.2 V), 15 mOhm, for
/// the 5 kg platform (about 17 min of hover at 900 W).
struct BatteryParams {
  /// Chemical energy between full (state of charge 1) and empty (0), watt hours.
  double capacity_wh = 266.4;
  int cells = 6;
  /// Pack resistance (cells, wiring, connectors), ohms.
  double internal_resistance_ohm = 0.015;
  /// Open-circuit voltage of one cell against state of charge: a piecewise-linear curve with
  /// strictly increasing `ocv_soc` from 0 to 1 and non-decreasing `ocv_cell_v`.
  std::vector<double> ocv_soc = {0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0};
  std::vector<double> ocv_cell_v = {3.27, 3.50, 3.61, 3.69, 3.73, 3.77,
                                    3.80, 3.84, 3.90, 3.97, 4.06, 4.20};
  double initial_soc = 1.0;
};

/// Throws std::invalid_argument naming the first field out of range.
void validate(const BatteryParams& params);

/// The pack after a step: what a power module measures plus what the model predicts.
struct BatteryStatus {
  double state_of_charge = 1.0;     ///< 0 empty, 1 full (by chemical energy)
  double open_circuit_v = 0.0;      ///< at this state of charge
  double voltage_v = 0.0;           ///< at the terminals, under the load
  double expected_voltage_v = 0.0;  ///< the healthy model's terminal voltage at this current
  double current_a = 0.0;
  double power_w = 0.0;          ///< delivered at the terminals
  double energy_drawn_wh = 0.0;  ///< delivered at the terminals since the start
  double energy_lost_wh = 0.0;   ///< dissipated in the internal resistance
  /// Remaining chemical energy over the present draw (terminal power plus the resistive loss);
  /// infinite at zero draw.
  double remaining_time_s = std::numeric_limits<double>::infinity();
  bool power_limited = false;  ///< the pack cannot deliver the power asked: it gives its most
  bool empty = false;
};

/// The discharge model: each step solves P = (U_oc - R I) I for the current, then removes
/// U_oc I dt of chemical energy. A fault (a damaged cell) adds resistance the healthy model does
/// not know, so the terminal voltage sags below `expected_voltage_v`.
class Battery {
 public:
  explicit Battery(const BatteryParams& params = {});

  const BatteryParams& params() const { return params_; }
  /// Draw `power_w` (W, >= 0) for `dt_s` (s, > 0).
  const BatteryStatus& step(double power_w, double dt_s);
  const BatteryStatus& status() const { return status_; }
  /// Extra series resistance from a fault (ohms, >= 0); 0 heals it.
  void set_fault_resistance_ohm(double resistance_ohm);
  double fault_resistance_ohm() const { return fault_ohm_; }
  /// Open-circuit voltage of the pack at a state of charge (clamped to [0, 1]).
  double open_circuit_v(double soc) const;

 private:
  BatteryParams params_;
  BatteryStatus status_;
  double fault_ohm_ = 0.0;
};

}  // namespace dronument
