// SPDX-License-Identifier: BSD-3-Clause
// What both localizer bindings share: the stream feeders and the MCL estimate columns.
#pragma once

#include <algorithm>
#include <limits>
#include <string>
#include <vector>

#include "common.hpp"
#include "dronument/core/check.hpp"
#include "dronument/mcl/global_localizer.hpp"
#include "dronument/refinement/scan_target.hpp"

namespace dronument::bindings {

/// MCL estimates from index `from` on, as arrays.
py::dict estimates_dict(const std::vector<GlobalEstimate>& all, size_t from);

using FloatRows =
    Eigen::Ref<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>;
using PosesRef = Eigen::Ref<const Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>>;

// Feeds whole streams in time order (motion before rangefinders before scans at equal times);
// `motion(i)` feeds the i-th motion message (IMU or odometry).
template <typename Localizer, typename Motion>
void run_merged(Localizer& loc, const VecX& motion_t, Motion&& motion, const VecX& down_t,
                const VecX& down_r, const VecX& up_t, const VecX& up_r, const VecX& scan_t,
                const FloatRows& scans, double angle_min, double angle_inc, double time_inc) {
  require(down_r.size() == down_t.size() && up_r.size() == up_t.size(),
          "ranges: one reading per stamp");
  require(scans.rows() == scan_t.size(), "scans: one row per stamp");
  Eigen::Index i = 0, d = 0, u = 0, s = 0;
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<float> row(size_t(scans.cols()));
  while (i < motion_t.size() || d < down_t.size() || u < up_t.size() || s < scan_t.size()) {
    const double ti = i < motion_t.size() ? motion_t[i] : inf,
                 td = d < down_t.size() ? down_t[d] : inf;
    const double tu = u < up_t.size() ? up_t[u] : inf, ts = s < scan_t.size() ? scan_t[s] : inf;
    const double t = std::min({ti, td, tu, ts});
    if (ti == t) {
      motion(i++);
    } else if (td == t) {
      loc.add_range(td, false, down_r[d++]);
    } else if (tu == t) {
      loc.add_range(tu, true, up_r[u++]);
    } else {
      for (Eigen::Index k = 0; k < scans.cols(); ++k) row[size_t(k)] = scans(s, k);
      loc.add_scan(ts, row, angle_min, angle_inc, time_inc);
      ++s;
    }
  }
}

template <typename Localizer>
void run_streams(Localizer& loc, const VecX& imu_t, const PointsRef& gyro, const PointsRef& accel,
                 const VecX& down_t, const VecX& down_r, const VecX& up_t, const VecX& up_r,
                 const VecX& scan_t, const FloatRows& scans, double angle_min, double angle_inc,
                 double time_inc) {
  require(gyro.rows() == imu_t.size() && accel.rows() == imu_t.size(),
          "imu: gyro and accel need one row per stamp");
  run_merged(
      loc, imu_t,
      [&](Eigen::Index i) {
        loc.add_imu(imu_t[i], gyro.row(i).transpose(), accel.row(i).transpose());
      },
      down_t, down_r, up_t, up_r, scan_t, scans, angle_min, angle_inc, time_inc);
}

// As run_streams, with odometry poses (N x 4: x, y, z, yaw) instead of IMU readings.
template <typename Localizer>
void run_odometry_streams(Localizer& loc, const VecX& odom_t, const PosesRef& odom_pose,
                          const VecX& down_t, const VecX& down_r, const VecX& up_t,
                          const VecX& up_r, const VecX& scan_t, const FloatRows& scans,
                          double angle_min, double angle_inc, double time_inc) {
  require(odom_pose.rows() == odom_t.size(), "odometry: one x, y, z, yaw row per stamp");
  run_merged(
      loc, odom_t,
      [&](Eigen::Index i) {
        loc.add_odometry(odom_t[i], Pose4{Vec3(odom_pose(i, 0), odom_pose(i, 1), odom_pose(i, 2)),
                                          odom_pose(i, 3)});
      },
      down_t, down_r, up_t, up_r, scan_t, scans, angle_min, angle_inc, time_inc);
}

// The stream inputs both localizers take, one sample at a time or whole streams at once; the
// GIL is released while they run.
template <typename Localizer, typename... Options>
void def_stream_inputs(py::class_<Localizer, Options...>& cls) {
  const auto release = py::call_guard<py::gil_scoped_release>();
  cls.def("add_imu", &Localizer::add_imu, py::arg("t_s"), py::arg("gyro_rps"),
          py::arg("accel_mps2"), release)
      .def("add_range", &Localizer::add_range, py::arg("t_s"), py::arg("up"), py::arg("range_m"),
           release)
      .def("add_scan", &Localizer::add_scan, py::arg("t_s"), py::arg("range_m"),
           py::arg("angle_min_rad"), py::arg("angle_increment_rad"), py::arg("time_increment_s"),
           release)
      .def("run", &run_streams<Localizer>, py::arg("imu_t_s"), py::arg("gyro_rps"),
           py::arg("accel_mps2"), py::arg("down_t_s"), py::arg("down_m"), py::arg("up_t_s"),
           py::arg("up_m"), py::arg("scan_t_s"), py::arg("scan_range_m"), py::arg("angle_min_rad"),
           py::arg("angle_increment_rad"), py::arg("time_increment_s"), release)
      .def("run_odometry", &run_odometry_streams<Localizer>, py::arg("odom_t_s"),
           py::arg("odom_pose"), py::arg("down_t_s"), py::arg("down_m"), py::arg("up_t_s"),
           py::arg("up_m"), py::arg("scan_t_s"), py::arg("scan_range_m"), py::arg("angle_min_rad"),
           py::arg("angle_increment_rad"), py::arg("time_increment_s"), release)
      .def(
          "add_odometry",
          [](Localizer& l, double t_s, const Vec3& p, double yaw) {
            l.add_odometry(t_s, Pose4{p, yaw});
          },
          py::arg("t_s"), py::arg("p_odom"), py::arg("yaw_rad"), release);
}

}  // namespace dronument::bindings
