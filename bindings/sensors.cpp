// SPDX-License-Identifier: BSD-3-Clause
#include <limits>
#include <memory>

#include "common.hpp"
#include "dronument/core/check.hpp"
#include "dronument/sensors/sensor_suite.hpp"
#include "dronument/sensors/sensors.hpp"
#include "walkers.hpp"

namespace dronument::bindings {

namespace {

using Rows4 = Eigen::Ref<const Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>>;

// Every stream's messages by name (the keys simulate_sensors has always returned).
py::dict messages_dict(SensorMessages&& m) {
  py::dict out;
  out["scan_stamp_s"] = std::move(m.lidar.stamp_s);
  out["scan_range_m"] = std::move(m.lidar.range_m);
  out["scan_angle_min_rad"] = m.lidar.angle_min_rad;
  out["scan_angle_increment_rad"] = m.lidar.angle_increment_rad;
  out["scan_time_increment_s"] = m.lidar.time_increment_s;
  out["range_down_stamp_s"] = std::move(m.range_down.stamp_s);
  out["range_down_m"] = std::move(m.range_down.range_m);
  out["range_up_stamp_s"] = std::move(m.range_up.stamp_s);
  out["range_up_m"] = std::move(m.range_up.range_m);
  py::list imu_list;
  for (auto& r : m.imu) {
    py::dict d;
    d["stamp_s"] = std::move(r.stamp_s);
    d["gyro_rps"] = std::move(r.gyro_rps);
    d["accel_mps2"] = std::move(r.accel_mps2);
    d["gyro_bias_rps"] = std::move(r.gyro_bias_rps);
    d["accel_bias_mps2"] = std::move(r.accel_bias_mps2);
    d["R_body_imu"] = r.R_body_imu;
    imu_list.append(d);
  }
  out["imu"] = imu_list;
  out["depth_stamp_s"] = std::move(m.depth.stamp_s);
  out["depth_m"] = std::move(m.depth.depth_m);
  return out;
}

// A SensorSuite with the scene it casts into (the World is kept alive by the Python object).
struct LiveSuite {
  LiveSuite(const World& world, std::vector<Walker> walkers, double dust,
            const SensorSuiteParams& params, uint64_t seed, double t0_s, double t1_s)
      : scene(world, std::move(walkers), Dust{dust}), suite(scene, params, seed, t0_s, t1_s) {}
  Scene scene;
  SensorSuite suite;
};

template <typename Source>
py::dict poll(LiveSuite& live, const Source& source, double t_now_s) {
  SensorMessages m;
  {
    py::gil_scoped_release unlocked;
    m = live.suite.poll(source, t_now_s);
  }
  return messages_dict(std::move(m));
}

void append_rows(StateHistory& h, const VecX& t, const PointsRef& p, const PointsRef& v,
                 const PointsRef& a, const Rows4& q_wxyz, const PointsRef& omega,
                 const PointsRef& f) {
  const Eigen::Index n = t.size();
  require(p.rows() == n && v.rows() == n && a.rows() == n && q_wxyz.rows() == n &&
              omega.rows() == n && f.rows() == n,
          "StateHistory.append_many: every array needs one row per time stamp");
  for (Eigen::Index i = 0; i < n; ++i) {
    h.append(t[i], p.row(i).transpose(), v.row(i).transpose(), a.row(i).transpose(),
             Eigen::Quaterniond(q_wxyz(i, 0), q_wxyz(i, 1), q_wxyz(i, 2), q_wxyz(i, 3)),
             omega.row(i).transpose(), f.row(i).transpose());
  }
}

void define_live_sensors(py::module_& m) {
  py::class_<StateHistory>(m, "StateHistory")
      .def(py::init<double>(), py::arg("horizon_s") = 5.0)
      .def(
          "append",
          [](StateHistory& h, double t, const Vec3& p, const Vec3& v, const Vec3& a,
             const Eigen::Vector4d& q, const Vec3& omega, const Vec3& f) {
            h.append(t, p, v, a, Eigen::Quaterniond(q[0], q[1], q[2], q[3]), omega, f);
          },
          py::arg("t_s"), py::arg("p_world"), py::arg("v_world"), py::arg("a_world"),
          py::arg("q_world_body"), py::arg("omega_body"), py::arg("specific_force_body"),
          "one state; q_world_body as (w, x, y, z)")
      .def("append_many", &append_rows, py::arg("t_s"), py::arg("p_world"), py::arg("v_world"),
           py::arg("a_world"), py::arg("q_world_body"), py::arg("omega_body"),
           py::arg("specific_force_body"),
           "N states at once (rows), q_world_body N x 4 (w, x, y, z)")
      .def("__len__", &StateHistory::size)
      .def_property_readonly("horizon_s", &StateHistory::horizon_s)
      .def_property_readonly("t_begin", &StateHistory::t_begin)
      .def_property_readonly("t_end", &StateHistory::t_end)
      .def_property_readonly("dropped", &StateHistory::dropped);

  py::class_<LiveSuite>(m, "SensorSuite")
      .def(py::init(
               [](const World& world, const SensorSuiteParams& sensors, uint64_t seed,
                  const Eigen::Ref<const Eigen::Matrix<double, Eigen::Dynamic, 9, Eigen::RowMajor>>&
                      walkers,
                  double dust, double t0_s, double t1_s) {
                 return std::make_unique<LiveSuite>(world, walkers_from(walkers), dust, sensors,
                                                    seed, t0_s, t1_s);
               }),
           py::arg("world"), py::arg("sensors"), py::arg("seed"), py::arg("walkers"),
           py::arg("dust_probability"), py::arg("t0_s") = 0.0,
           py::arg("t1_s") = std::numeric_limits<double>::infinity(), py::keep_alive<1, 2>())
      .def("poll", &poll<StateHistory>, py::arg("history"), py::arg("t_now_s"))
      .def("poll", &poll<Trajectory>, py::arg("trajectory"), py::arg("t_now_s"))
      .def_property_readonly("t_polled_s", [](const LiveSuite& s) { return s.suite.t_polled_s(); });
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
        SensorMessages out;
        {
          py::gil_scoped_release unlocked;
          const Scene scene(world, people, Dust{dust});
          out.lidar = simulate_lidar(tr, scene, sensors.lidar, t0, t1, seed * 8 + 1);
          out.range_down =
              simulate_rangefinder(tr, scene, sensors.range_down, t0, t1, seed * 8 + 2);
          out.range_up = simulate_rangefinder(tr, scene, sensors.range_up, t0, t1, seed * 8 + 3);
          std::vector<uint64_t> imu_seeds;
          for (int i = 0; i < std::max(sensors.imu_count, 0); ++i)
            imu_seeds.push_back(seed * 8 + 4 + uint64_t(i));
          if (!imu_seeds.empty()) out.imu = simulate_imus(tr, sensors.imu, t0, t1, imu_seeds);
          if (sensors.depth.rate_hz > 0)
            out.depth = simulate_depth_camera(tr, scene, sensors.depth, t0, t1, seed * 8 + 7);
        }
        return messages_dict(std::move(out));
      },
      py::arg("world"), py::arg("trajectory"), py::arg("t0_s"), py::arg("t1_s"), py::arg("seed"),
      py::arg("sensors"), py::arg("walkers"), py::arg("dust_probability"));

  define_live_sensors(m);
}

}  // namespace dronument::bindings
