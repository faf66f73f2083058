// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/safety/battery.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "dronument/core/check.hpp"

namespace dronument {

namespace {

constexpr double kJoulesPerWh = 3600.0;

struct Draw {
  double current_a;
  bool limited;
};

/// The current that delivers `power_w` at the terminals of U_oc behind `r_ohm`: the smaller
/// root of R I^2 - U_oc I + P = 0; beyond the pack's most power (U_oc^2 / 4R) it gives that.
Draw current_for(double power_w, double ocv_v, double r_ohm) {
  if (power_w <= 0.0 || ocv_v <= 0.0) return {0.0, power_w > 0.0};
  if (r_ohm <= 0.0) return {power_w / ocv_v, false};
  const double disc = ocv_v * ocv_v - 4.0 * r_ohm * power_w;
  if (disc < 0.0) return {ocv_v / (2.0 * r_ohm), true};
  // The numerically stable form of (U - sqrt(disc)) / 2R.
  return {2.0 * power_w / (ocv_v + std::sqrt(disc)), false};
}

}  // namespace

void validate(const BatteryParams& p) {
  require_positive(p.capacity_wh, "capacity_wh");
  require(p.cells > 0, "cells must be a positive count, got " + std::to_string(p.cells));
  require(std::isfinite(p.internal_resistance_ohm) && p.internal_resistance_ohm >= 0.0,
          "internal_resistance_ohm must be finite and non-negative");
  require(p.ocv_soc.size() >= 2 && p.ocv_soc.size() == p.ocv_cell_v.size(),
          "ocv_soc and ocv_cell_v must have the same length, at least 2");
  require(p.ocv_soc.front() == 0.0 && p.ocv_soc.back() == 1.0, "ocv_soc must run from 0 to 1");
  for (size_t i = 1; i < p.ocv_soc.size(); ++i) {
    require(p.ocv_soc[i] > p.ocv_soc[i - 1], "ocv_soc must increase strictly");
    require(std::isfinite(p.ocv_cell_v[i]) && p.ocv_cell_v[i] >= p.ocv_cell_v[i - 1],
            "ocv_cell_v must be finite and non-decreasing");
  }
  require(std::isfinite(p.ocv_cell_v.front()) && p.ocv_cell_v.front() > 0.0,
          "ocv_cell_v must be positive");
  require(p.initial_soc >= 0.0 && p.initial_soc <= 1.0, "initial_soc must lie in [0, 1]");
}

Battery::Battery(const BatteryParams& params) : params_(params) {
  validate(params_);
  status_.state_of_charge = params_.initial_soc;
  status_.open_circuit_v = open_circuit_v(params_.initial_soc);
  status_.voltage_v = status_.expected_voltage_v = status_.open_circuit_v;
  status_.remaining_time_s = std::numeric_limits<double>::infinity();
  status_.empty = params_.initial_soc <= 0.0;
}

double Battery::open_circuit_v(double soc) const {
  const std::vector<double>& x = params_.ocv_soc;
  const std::vector<double>& y = params_.ocv_cell_v;
  soc = std::clamp(soc, 0.0, 1.0);
  const size_t i =
      std::min<size_t>(std::upper_bound(x.begin(), x.end(), soc) - x.begin(), x.size() - 1);
  const double w = (soc - x[i - 1]) / (x[i] - x[i - 1]);
  return params_.cells * (y[i - 1] + w * (y[i] - y[i - 1]));
}

void Battery::set_fault_resistance_ohm(double resistance_ohm) {
  require(std::isfinite(resistance_ohm) && resistance_ohm >= 0.0,
          "resistance_ohm must be finite and non-negative");
  fault_ohm_ = resistance_ohm;
}

const BatteryStatus& Battery::step(double power_w, double dt_s) {
  require(std::isfinite(power_w) && power_w >= 0.0,
          "power_w must be a finite non-negative power in watts");
  require_positive(dt_s, "dt_s");
  BatteryStatus& s = status_;
  const double ocv = open_circuit_v(s.state_of_charge);
  const double r_healthy = params_.internal_resistance_ohm;
  const Draw draw =
      s.empty ? Draw{0.0, power_w > 0.0} : current_for(power_w, ocv, r_healthy + fault_ohm_);
  const double i = draw.current_a;
  const double loss_w = i * i * (r_healthy + fault_ohm_);
  const double delivered_w = ocv * i - loss_w;
  // Energy balance: the chemical energy released, U_oc I dt, is the delivered plus the loss.
  const double released_wh = ocv * i * dt_s / kJoulesPerWh;
  const double soc = std::max(0.0, s.state_of_charge - released_wh / params_.capacity_wh);
  s.state_of_charge = soc;
  s.open_circuit_v = ocv;
  s.current_a = i;
  s.voltage_v = ocv - i * (r_healthy + fault_ohm_);
  s.expected_voltage_v = ocv - i * r_healthy;
  s.power_w = delivered_w;
  s.energy_drawn_wh += delivered_w * dt_s / kJoulesPerWh;
  s.energy_lost_wh += loss_w * dt_s / kJoulesPerWh;
  s.power_limited = draw.limited;
  s.empty = soc <= 0.0;
  const double draw_w = ocv * i;
  s.remaining_time_s = draw_w > 0.0 ? soc * params_.capacity_wh * kJoulesPerWh / draw_w
                                    : std::numeric_limits<double>::infinity();
  return s;
}

}  // namespace dronument
