// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/sensors/sensors.hpp"
#include "common.hpp"

namespace dronument::bindings {

namespace {

std::vector<Walker> walkers_from(
    const Eigen::Ref<const Eigen::Matrix<double, Eigen::Dynamic, 9, Eigen::RowMajor>>& w) {
  std::vector<Walker> out;
  for (Eigen::Index i = 0; i < w.rows(); ++i) {
    out.push_back(Walker{Vec3(w(i, 0), w(i, 1), w(i, 2)), Vec3(w(i, 3), w(i, 4), w(i, 5)), w(i, 6),
                         w(i, 7), w(i, 8)});
  }
  return out;
}

}  // namespace

void define_sensors(py::module_& m) {
  py::class_<Trajectory>(m, "Trajectory")
      .def(py::init<const VecX&, const PointsRef&, const PointsRef&, const PointsRef&, const VecX&,
                    bool>(),
           py::arg("t_s"), py::arg("p_world"), py::arg("v_world"), py::arg("a_world"),
           py::arg("yaw_rad"), py::arg("level") = false)
      .def_property_readonly("level", &Trajectory::level)
      .def_property_readonly("t_begin", &Trajectory::t_begin)
      .def_property_readonly("t_end", &Trajectory::t_end)
      .def(
          "states",
          [](const Trajectory& tr, const VecX& t) {
            const Eigen::Index n = t.size();
            Points p(n, 3), v(n, 3), omega(n, 3);
            Eigen::Matrix<double, Eigen::Dynamic, 9, Eigen::RowMajor> R(n, 9);
            for (Eigen::Index i = 0; i < n; ++i) {
              const BodyState s = tr.at(t[i]);
              p.row(i) = s.p_world.transpose();
              v.row(i) = s.v_world.transpose();
              omega.row(i) = s.omega_body.transpose();
              Eigen::Matrix<double, 3, 3, Eigen::RowMajor> r = s.R_world_body;
              R.row(i) = Eigen::Map<Eigen::Matrix<double, 1, 9>>(r.data());
            }
            return py::make_tuple(p, v, R, omega);
          },
          py::arg("t_s"),
          "p_world, v_world, R_world_body (N x 9, row-major), omega_body at the given times");

  // One call simulates every stream of a flight; the GIL is released throughout.
  m.def(
      "simulate_sensors",
      [](const World& world, const Trajectory& tr, double t0, double t1, uint64_t seed,
         const SensorSuiteParams& sensors,
         const Eigen::Ref<const Eigen::Matrix<double, Eigen::Dynamic, 9, Eigen::RowMajor>>& walkers,
         double dust) {
        const std::vector<Walker> people = walkers_from(walkers);
        LidarScans scans;
        RangeReadings range_down, range_up;
        std::vector<ImuReadings> imus(size_t(std::max(sensors.imu_count, 0)));
        DepthImages depth;
        {
          py::gil_scoped_release unlocked;
          const Scene scene(world, people, Dust{dust});
          scans = simulate_lidar(tr, scene, sensors.lidar, t0, t1, seed * 8 + 1);
          range_down = simulate_rangefinder(tr, scene, sensors.range_down, t0, t1, seed * 8 + 2);
          range_up = simulate_rangefinder(tr, scene, sensors.range_up, t0, t1, seed * 8 + 3);
          std::vector<uint64_t> imu_seeds;
          for (size_t i = 0; i < imus.size(); ++i) imu_seeds.push_back(seed * 8 + 4 + i);
          if (!imus.empty()) imus = simulate_imus(tr, sensors.imu, t0, t1, imu_seeds);
          if (sensors.depth.rate_hz > 0)
            depth = simulate_depth_camera(tr, scene, sensors.depth, t0, t1, seed * 8 + 7);
        }
        py::dict out;
        out["scan_stamp_s"] = scans.stamp_s;
        out["scan_range_m"] = scans.range_m;
        out["scan_angle_min_rad"] = scans.angle_min_rad;
        out["scan_angle_increment_rad"] = scans.angle_increment_rad;
        out["scan_time_increment_s"] = scans.time_increment_s;
        out["range_down_stamp_s"] = range_down.stamp_s;
        out["range_down_m"] = range_down.range_m;
        out["range_up_stamp_s"] = range_up.stamp_s;
        out["range_up_m"] = range_up.range_m;
        py::list imu_list;
        for (const auto& r : imus) {
          py::dict d;
          d["stamp_s"] = r.stamp_s;
          d["gyro_rps"] = r.gyro_rps;
          d["accel_mps2"] = r.accel_mps2;
          d["gyro_bias_rps"] = r.gyro_bias_rps;
          d["accel_bias_mps2"] = r.accel_bias_mps2;
          d["R_body_imu"] = r.R_body_imu;
          imu_list.append(d);
        }
        out["imu"] = imu_list;
        out["depth_stamp_s"] = depth.stamp_s;
        out["depth_m"] = depth.depth_m;
        return out;
      },
      py::arg("world"), py::arg("trajectory"), py::arg("t0_s"), py::arg("t1_s"), py::arg("seed"),
      py::arg("sensors"), py::arg("walkers"), py::arg("dust_probability"));
}

}  // namespace dronument::bindings
