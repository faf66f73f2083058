// SPDX-License-Identifier: BSD-3-Clause
#include <set>

#include "columns.hpp"
#include "dronument/core/check.hpp"
#include "dronument/mcl/global_localizer.hpp"
#include "dronument/refinement/scan_target.hpp"
#include "streams.hpp"

namespace dronument::bindings {

namespace {

using Rows5 = Eigen::Matrix<double, Eigen::Dynamic, 5, Eigen::RowMajor>;

BeamSet beams_from(const PointsRef& offset_h, const PointsRef& dir_h, const VecX& range_m,
                   const VecX& weight) {
  const Eigen::Index n = offset_h.rows();
  require(dir_h.rows() == n && range_m.size() == n && (weight.size() == n || weight.size() == 0),
          "beams: offset_h, dir_h, range_m (and weight) need one row per beam");
  require_finite(offset_h, "offset_h");
  require_finite(dir_h, "dir_h");
  BeamSet b;
  for (Eigen::Index i = 0; i < n; ++i) {
    b.add(offset_h.row(i).transpose(), dir_h.row(i).transpose().normalized(), range_m[i],
          weight.size() ? float(weight[i]) : 1.0f);
  }
  return b;
}

py::dict estimate_dict(const MclEstimate& e) {
  py::dict d;
  d["p_map"] = e.pose.p;
  d["yaw_rad"] = e.pose.yaw;
  d["covariance"] = Eigen::Matrix4d(e.covariance);
  d["cluster_weight"] = e.cluster_weight;
  d["status"] = int(e.status);
  d["particles"] = e.particles;
  d["w_slow"] = e.w_slow;
  d["w_fast"] = e.w_fast;
  d["injected"] = e.injected;
  d["exponent"] = e.exponent;
  d["fit"] = e.fit;
  return d;
}

Points flight_space(const LikelihoodField& field, double clearance_m, double min_height_m,
                    double max_height_m) {
  const auto cells = field.flight_space(clearance_m, min_height_m, max_height_m);
  Points out(Eigen::Index(cells.size()), 3);
  for (size_t k = 0; k < cells.size(); ++k)
    out.row(Eigen::Index(k)) = field.center_of(cells[k]).transpose();
  return out;
}

}  // namespace

namespace {

// Hypotheses as rows (x, y, z, yaw, score).
Eigen::Matrix<double, Eigen::Dynamic, 5, Eigen::RowMajor> hypotheses_rows(
    const std::vector<Hypothesis>& hs) {
  Eigen::Matrix<double, Eigen::Dynamic, 5, Eigen::RowMajor> out(Eigen::Index(hs.size()), 5);
  for (size_t k = 0; k < hs.size(); ++k)
    out.row(Eigen::Index(k)) << hs[k].pose.p.x(), hs[k].pose.p.y(), hs[k].pose.p.z(),
        hs[k].pose.yaw, hs[k].score;
  return out;
}

Points points_of(const std::vector<Vec3>& v) {
  Points out(Eigen::Index(v.size()), 3);
  for (size_t k = 0; k < v.size(); ++k) out.row(Eigen::Index(k)) = v[k].transpose();
  return out;
}

}  // namespace

py::dict estimates_dict(const std::vector<GlobalEstimate>& all, size_t from) {
  return Columns<GlobalEstimate>(all, from)
      .add("t_s", [](const GlobalEstimate& g) { return g.t_s; })
      .add("p_map", [](const GlobalEstimate& g) { return g.mcl.pose.p; })
      .add("yaw_rad", [](const GlobalEstimate& g) { return g.mcl.pose.yaw; })
      .add("covariance", [](const GlobalEstimate& g) { return g.mcl.covariance; })
      .add("status", [](const GlobalEstimate& g) { return g.mcl.status; })
      .add("particles", [](const GlobalEstimate& g) { return g.mcl.particles; })
      .add("cluster_weight", [](const GlobalEstimate& g) { return g.mcl.cluster_weight; })
      .add("w_slow", [](const GlobalEstimate& g) { return g.mcl.w_slow; })
      .add("w_fast", [](const GlobalEstimate& g) { return g.mcl.w_fast; })
      .add("beams", [](const GlobalEstimate& g) { return g.beams; })
      .add("injected", [](const GlobalEstimate& g) { return g.mcl.injected; })
      .add("exponent", [](const GlobalEstimate& g) { return g.mcl.exponent; })
      .add("fit", [](const GlobalEstimate& g) { return g.mcl.fit; })
      .add("hypotheses", [](const GlobalEstimate& g) { return int(g.hypotheses.size()); })
      .dict();
}

namespace {

// The ICP target Q = Q_pla minus Q_occ, and the flight space of a map.
void define_target(py::module_& m) {
  m.def(
      "slab_points",
      [](const PointsRef& q, const Vec3& o, const Vec3& n, const TargetParams& p) {
        return slab_points(q, o, n, p);
      },
      py::arg("points_map"), py::arg("origin_map"), py::arg("normal_map"), py::arg("settings"));
  m.def(
      "visible_target",
      [](const PointsRef& q, const Vec3& o, const Vec3& n, const TargetParams& p) {
        py::gil_scoped_release unlocked;
        return visible_target(q, o, n, p);
      },
      py::arg("points_map"), py::arg("origin_map"), py::arg("normal_map"), py::arg("settings"));
  m.def(
      "visible_mask",
      [](const PointsRef& q, const Vec3& o, const Vec3& n, const TargetParams& p) {
        py::gil_scoped_release unlocked;
        return visible_mask(q, o, n, p);
      },
      py::arg("q_pla"), py::arg("origin_map"), py::arg("normal_map"), py::arg("settings"));
  m.def(
      "visible_mask_octomap",
      [](const OccupancyMap& map, const PointsRef& q, const Vec3& o, const TargetParams& p) {
        py::gil_scoped_release unlocked;
        return visible_mask_octomap(map, q, o, p);
      },
      py::arg("map"), py::arg("q_pla"), py::arg("origin_map"), py::arg("settings"));
  m.def(
      "visible_target_octomap",
      [](const OccupancyMap& map, const PointsRef& q, const Vec3& o, const Vec3& n,
         const TargetParams& p) {
        py::gil_scoped_release unlocked;
        return visible_target_octomap(map, q, o, n, p);
      },
      py::arg("map"), py::arg("points_map"), py::arg("origin_map"), py::arg("normal_map"),
      py::arg("settings"));
  m.def(
      "flight_space",
      [](const OccupancyMap& map, double clearance_m, double min_height_m, double max_height_m) {
        py::gil_scoped_release unlocked;
        return flight_space(LikelihoodField(map), clearance_m, min_height_m, max_height_m);
      },
      py::arg("map"), py::arg("clearance_m"), py::arg("min_height_m"), py::arg("max_height_m"),
      "Centres of the free voxels where a vehicle may fly (clearance, height above the floor "
      "below)");
}

// The inertial navigator (error-state EKF over the averaged IMUs).
void define_inertial_navigator(py::module_& m) {
  py::class_<InertialNavigator>(m, "InertialNavigator")
      .def(py::init<const InertialParams&>(), py::arg("settings"))
      .def("initialize", &InertialNavigator::initialize, py::arg("t_s"), py::arg("accel_mps2"),
           py::arg("yaw_rad"), py::arg("p_world"), py::arg("sigma_p_m"), py::arg("sigma_yaw_rad"))
      .def("propagate", &InertialNavigator::propagate, py::arg("t_s"), py::arg("gyro_rps"),
           py::arg("accel_mps2"))
      .def(
          "run",
          [](InertialNavigator& n, const VecX& t, const PointsRef& gyro, const PointsRef& accel) {
            require(gyro.rows() == t.size() && accel.rows() == t.size(),
                    "imu: one gyro and accel row per stamp");
            Points p(t.size(), 3), v(t.size(), 3);
            VecX yaw(t.size());
            Eigen::Matrix<double, Eigen::Dynamic, 9, Eigen::RowMajor> R(t.size(), 9);
            py::gil_scoped_release unlocked;
            for (Eigen::Index i = 0; i < t.size(); ++i) {
              n.propagate(t[i], gyro.row(i).transpose(), accel.row(i).transpose());
              p.row(i) = n.p_world().transpose();
              v.row(i) = n.v_world().transpose();
              yaw[i] = n.yaw_rad();
              Eigen::Matrix<double, 3, 3, Eigen::RowMajor> r = n.R_world_body();
              R.row(i) = Eigen::Map<Eigen::Matrix<double, 1, 9>>(r.data());
            }
            py::gil_scoped_acquire locked;
            return py::make_tuple(p, v, R, yaw);
          },
          py::arg("t_s"), py::arg("gyro_rps"), py::arg("accel_mps2"))
      .def("correct_position", &InertialNavigator::correct_position, py::arg("p_world"),
           py::arg("covariance"), py::arg("gate") = 1e9)
      .def("correct_yaw", &InertialNavigator::correct_yaw, py::arg("yaw_rad"), py::arg("variance"),
           py::arg("gate") = 1e9)
      .def_property_readonly("p_world", &InertialNavigator::p_world)
      .def_property_readonly("v_world", &InertialNavigator::v_world)
      .def_property_readonly(
          "R_world_body",
          [](const InertialNavigator& n) { return Eigen::Matrix3d(n.R_world_body()); })
      .def_property_readonly("gyro_bias", &InertialNavigator::gyro_bias)
      .def_property_readonly("accel_bias", &InertialNavigator::accel_bias)
      .def_property_readonly(
          "covariance", [](const InertialNavigator& n) { return Eigen::MatrixXd(n.covariance()); });
}

// The particle filter itself, for tests and benchmarks.
void define_monte_carlo_localizer(py::module_& m) {
  const auto release = py::call_guard<py::gil_scoped_release>();
  m.def("kld_bound", &MonteCarloLocalizer::kld_bound, py::arg("bins"), py::arg("epsilon"),
        py::arg("z"));

  py::class_<MonteCarloLocalizer>(m, "MonteCarloLocalizer")
      .def(py::init([](const OccupancyMap& map, const MclParams& p, uint64_t seed) {
             py::gil_scoped_release unlocked;
             return std::make_unique<MonteCarloLocalizer>(map, p, seed);
           }),
           py::arg("map"), py::arg("settings"), py::arg("seed"), py::keep_alive<1, 2>())
      .def("init_global", &MonteCarloLocalizer::init_global, py::arg("particles"),
           py::arg("z_down_m"), release)
      .def(
          "init_pose",
          [](MonteCarloLocalizer& mcl, const Vec3& p, double yaw, const Eigen::Vector4d& sigma,
             int n) {
            mcl.init_pose({p, yaw}, sigma, n);
          },
          py::arg("p_map"), py::arg("yaw_rad"), py::arg("sigma"), py::arg("particles"))
      .def(
          "predict",
          [](MonteCarloLocalizer& mcl, const Vec3& dp, double dyaw, double dt) {
            mcl.predict({dp, dyaw}, dt);
          },
          py::arg("dp_heading_m"), py::arg("dyaw_rad"), py::arg("dt_s"), release)
      .def(
          "update",
          [](MonteCarloLocalizer& mcl, const PointsRef& o, const PointsRef& d, const VecX& r,
             const VecX& w, double z_down) {
            const BeamSet beams = beams_from(o, d, r, w);
            MclEstimate e;
            {
              py::gil_scoped_release unlocked;
              e = mcl.update(beams, z_down);
            }
            return estimate_dict(e);
          },
          py::arg("offset_h"), py::arg("dir_h"), py::arg("range_m"), py::arg("weight"),
          py::arg("z_down_m"))
      .def(
          "log_likelihoods",
          [](const MonteCarloLocalizer& mcl, const PointsRef& o, const PointsRef& d, const VecX& r,
             const VecX& w) {
            const BeamSet beams = beams_from(o, d, r, w);
            std::vector<double> ll;
            {
              py::gil_scoped_release unlocked;
              ll = mcl.log_likelihoods(beams);
            }
            return VecX(Eigen::Map<const VecX>(ll.data(), Eigen::Index(ll.size())));
          },
          py::arg("offset_h"), py::arg("dir_h"), py::arg("range_m"), py::arg("weight"))
      .def("particles", &MonteCarloLocalizer::particles)
      .def("set_particles", &MonteCarloLocalizer::set_particles, py::arg("rows"))
      .def("estimate", [](const MonteCarloLocalizer& mcl) { return estimate_dict(mcl.estimate()); })
      .def_property_readonly("size", &MonteCarloLocalizer::size)
      .def(
          "flight_space",
          [](const MonteCarloLocalizer& mcl, double clearance, double lo, double hi) {
            return flight_space(mcl.field(), clearance, lo, hi);
          },
          py::arg("clearance_m"), py::arg("min_height_m"), py::arg("max_height_m"),
          "Centres of the free voxels where a vehicle may fly (clearance, height above the floor "
          "below)")
      .def(
          "field_log_likelihood",
          [](const MonteCarloLocalizer& mcl, const PointsRef& p) {
            VecX out(p.rows());
            for (Eigen::Index i = 0; i < p.rows(); ++i)
              out[i] = mcl.field().log_likelihood(p.row(i).transpose());
            return out;
          },
          py::arg("p_map"));
}

// MCL with its message-driven front end.
void define_global_localizer(py::module_& m) {
  py::class_<GlobalLocalizer> global_localizer(m, "GlobalLocalizer");
  def_stream_inputs(global_localizer);
  global_localizer
      .def(py::init([](const OccupancyMap& map, const GlobalLocalizerParams& p, uint64_t seed) {
             py::gil_scoped_release unlocked;
             return std::make_unique<GlobalLocalizer>(map, p, seed);
           }),
           py::arg("map"), py::arg("settings"), py::arg("seed"), py::keep_alive<1, 2>())
      .def(
          "set_initial_pose",
          [](GlobalLocalizer& g, const Vec3& p, double yaw, const Eigen::Vector4d& sigma, int n) {
            g.set_initial_pose({p, yaw}, sigma, n);
          },
          py::arg("p_map"), py::arg("yaw_rad"), py::arg("sigma"), py::arg("particles"))
      .def(
          "estimates",
          [](const GlobalLocalizer& g, size_t from) { return estimates_dict(g.estimates(), from); },
          py::arg("start") = 0)
      .def_property_readonly("num_estimates",
                             [](const GlobalLocalizer& g) { return g.estimates().size(); })
      .def("particles", [](const GlobalLocalizer& g) { return g.mcl().particles(); })
      .def("recent_points", [](const GlobalLocalizer& g) { return points_of(g.recent_points()); })
      .def(
          "global_match",
          [](const GlobalLocalizer& g, const PointsRef& points_h, double z_above_floor_m,
             double z_hint_m) {
            require(points_h.rows() > 0 && points_h.allFinite(),
                    "global_match: points_h must be finite and not empty");
            std::vector<Vec3> q(size_t(points_h.rows()));
            for (Eigen::Index i = 0; i < points_h.rows(); ++i) q[size_t(i)] = points_h.row(i);
            py::gil_scoped_release unlocked;
            return hypotheses_rows(g.matcher().search(q, z_above_floor_m, z_hint_m));
          },
          py::arg("points_h"), py::arg("z_above_floor_m"), py::arg("z_hint_m"))
      .def(
          "hypotheses",
          [](const GlobalLocalizer& g, size_t k) {
            require(k < g.estimates().size(), "hypotheses: no estimate with that index");
            return hypotheses_rows(g.estimates()[k].hypotheses);
          },
          py::arg("index"))
      .def("navigator_state",
           [](const GlobalLocalizer& g) {
             const InertialNavigator& n = g.navigator();
             py::dict d;
             d["t_s"] = n.t_s();
             d["p_world"] = n.p_world();
             d["v_world"] = n.v_world();
             d["yaw_rad"] = n.yaw_rad();
             d["R_world_body"] = Eigen::Matrix3d(n.R_world_body());
             d["gyro_bias"] = n.gyro_bias();
             d["accel_bias"] = n.accel_bias();
             return d;
           })
      .def("last_beams", [](const GlobalLocalizer& g) {
        const BeamSet& b = g.last_beams();
        Points o(Eigen::Index(b.size()), 3), d(Eigen::Index(b.size()), 3);
        VecX r(Eigen::Index(b.size())), w(Eigen::Index(b.size()));
        for (size_t k = 0; k < b.size(); ++k) {
          o.row(Eigen::Index(k)) = b.offset_h[k].transpose();
          d.row(Eigen::Index(k)) = b.dir_h[k].transpose();
          r[Eigen::Index(k)] = b.range_m[k];
          w[Eigen::Index(k)] = b.weight[k];
        }
        return py::make_tuple(o, d, r, w);
      });
}

}  // namespace

void define_localization(py::module_& m) {
  define_target(m);
  define_inertial_navigator(m);
  define_monte_carlo_localizer(m);
  define_global_localizer(m);
}

}  // namespace dronument::bindings
