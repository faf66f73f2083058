// SPDX-License-Identifier: BSD-3-Clause
#include <set>

#include "dronument/core/check.hpp"
#include "dronument/mcl/global_localizer.hpp"
#include "dronument/refinement/scan_target.hpp"
#include "settings.hpp"

namespace dronument::bindings {

namespace {

using Rows5 = Eigen::Matrix<double, Eigen::Dynamic, 5, Eigen::RowMajor>;

MclParams mcl_params(py::dict d) {
  MclParams p;
  Settings s(d, "MCL settings");
  s.read("min_particles", p.min_particles);
  s.read("max_particles", p.max_particles);
  s.read("search_min_particles", p.search_min_particles);
  s.read("kld_epsilon", p.kld_epsilon);
  s.read("kld_z", p.kld_z);
  s.read("bin_xy_m", p.bin_xy_m);
  s.read("bin_z_m", p.bin_z_m);
  s.read("bin_yaw_rad", p.bin_yaw_rad);
  s.read("alpha_slow", p.alpha_slow);
  s.read("alpha_fast", p.alpha_fast);
  s.read("static_injection", p.static_injection);
  s.read("injection_cap", p.injection_cap);
  std::string model = "likelihood_field";
  s.read("model", model);
  if (model == "likelihood_field")
    p.model = ObservationModel::kLikelihoodField;
  else if (model == "beam")
    p.model = ObservationModel::kBeamFast;
  else if (model == "beam_octomap")
    p.model = ObservationModel::kBeamOctomap;
  else
    throw std::invalid_argument("unknown observation model '" + model +
                                "' (likelihood_field, beam, beam_octomap)");
  s.read("likelihood_exponent", p.likelihood_exponent);
  s.read("min_ess_share", p.min_ess_share);
  s.read("search_exponent", p.search_exponent);
  s.read("converged_updates", p.converged_updates);
  s.read("sigma_search_m", p.sigma_search_m);
  s.read("resample_threshold", p.resample_threshold);
  s.read("beam_max_range_m", p.beam_max_range_m);
  s.read("clearance_m", p.clearance_m);
  s.read("min_height_m", p.min_height_m);
  s.read("max_height_m", p.max_height_m);
  s.read("range_proposal_sigma_m", p.range_proposal_sigma_m);
  s.read("cluster_radius_m", p.cluster_radius_m);
  s.read("cluster_yaw_rad", p.cluster_yaw_rad);
  s.read("converged_sigma_xy_m", p.converged_sigma_xy_m);
  s.read("converged_sigma_yaw_rad", p.converged_sigma_yaw_rad);
  s.read("converged_weight", p.converged_weight);
  s.read("lost_ratio", p.lost_ratio);
  s.read("min_fit", p.min_fit);
  s.read("lost_updates", p.lost_updates);
  s.read("covariance_floor_xy_m", p.covariance_floor_xy_m);
  s.read("covariance_floor_z_m", p.covariance_floor_z_m);
  s.read("covariance_floor_yaw_rad", p.covariance_floor_yaw_rad);
  Settings f(s.sub("field"), "likelihood field settings");
  f.read("sigma_hit_m", p.field.sigma_hit_m);
  f.read("z_hit", p.field.z_hit);
  f.read("z_rand", p.field.z_rand);
  f.read("max_distance_m", p.field.max_distance_m);
  f.read("unknown_after_m", p.field.unknown_after_m);
  f.read("p_unknown", p.field.p_unknown);
  f.read("log_penalty_occupied", p.field.log_penalty_occupied);
  f.read("log_penalty_unknown", p.field.log_penalty_unknown);
  f.finish();
  Settings b(s.sub("beam"), "beam model settings");
  b.read("sigma_hit_m", p.beam.sigma_hit_m);
  b.read("z_hit", p.beam.z_hit);
  b.read("z_short", p.beam.z_short);
  b.read("z_max", p.beam.z_max);
  b.read("z_rand", p.beam.z_rand);
  b.read("lambda_short", p.beam.lambda_short);
  b.finish();
  Settings m(s.sub("motion"), "motion noise settings");
  m.read("xy_per_m", p.motion.xy_per_m);
  m.read("yaw_per_rad", p.motion.yaw_per_rad);
  m.read("yaw_per_m", p.motion.yaw_per_m);
  m.read("z_per_m", p.motion.z_per_m);
  m.read("xy_per_sqrt_s", p.motion.xy_per_sqrt_s);
  m.read("z_per_sqrt_s", p.motion.z_per_sqrt_s);
  m.read("yaw_per_sqrt_s", p.motion.yaw_per_sqrt_s);
  m.finish();
  s.finish();
  return p;
}

SensorMount mount(py::dict d, const char* where, SensorMount m) {
  Settings s(d, where);
  s.read("p_body_m", m.p_body_m);
  s.read("rpy_rad", m.rpy_rad);
  s.finish();
  return m;
}

InertialParams inertial_params(py::dict d) {
  InertialParams p;
  Settings i(d, "inertial settings");
  i.read("gyro_noise_density", p.gyro_noise_density);
  i.read("accel_noise_density", p.accel_noise_density);
  i.read("gyro_bias_walk", p.gyro_bias_walk);
  i.read("accel_bias_walk", p.accel_bias_walk);
  i.read("imu_count", p.imu_count);
  i.read("initial_gyro_bias_rps", p.initial_gyro_bias_rps);
  i.read("initial_accel_bias_mps2", p.initial_accel_bias_mps2);
  i.read("gravity_noise_mps2", p.gravity_noise_mps2);
  i.read("gravity_gate_mps2", p.gravity_gate_mps2);
  i.finish();
  return p;
}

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

}  // namespace

py::dict estimates_dict(const std::vector<GlobalEstimate>& all, size_t from) {
  const Eigen::Index n = Eigen::Index(all.size() - std::min(from, all.size()));
  VecX t(n), yaw(n), cluster(n), w_slow(n), w_fast(n), exponent(n), fit(n);
  Points p(n, 3);
  Eigen::Matrix<double, Eigen::Dynamic, 16, Eigen::RowMajor> cov(n, 16);
  Eigen::VectorXi status(n), particles(n), beams(n), injected(n);
  for (Eigen::Index k = 0; k < n; ++k) {
    const GlobalEstimate& g = all[from + size_t(k)];
    t[k] = g.t_s;
    p.row(k) = g.mcl.pose.p.transpose();
    yaw[k] = g.mcl.pose.yaw;
    Eigen::Matrix<double, 4, 4, Eigen::RowMajor> c = g.mcl.covariance;
    cov.row(k) = Eigen::Map<Eigen::Matrix<double, 1, 16>>(c.data());
    cluster[k] = g.mcl.cluster_weight;
    w_slow[k] = g.mcl.w_slow;
    w_fast[k] = g.mcl.w_fast;
    exponent[k] = g.mcl.exponent;
    fit[k] = g.mcl.fit;
    status[k] = int(g.mcl.status);
    particles[k] = g.mcl.particles;
    beams[k] = g.beams;
    injected[k] = g.mcl.injected;
  }
  py::dict d;
  d["t_s"] = t;
  d["p_map"] = p;
  d["yaw_rad"] = yaw;
  d["covariance"] = cov;
  d["cluster_weight"] = cluster;
  d["status"] = status;
  d["particles"] = particles;
  d["beams"] = beams;
  d["injected"] = injected;
  d["w_slow"] = w_slow;
  d["w_fast"] = w_fast;
  d["exponent"] = exponent;
  d["fit"] = fit;
  return d;
}

GlobalLocalizerParams localizer_params(py::dict d) {
  GlobalLocalizerParams p;
  Settings s(d, "localizer settings");
  p.mcl = mcl_params(s.sub("mcl"));
  p.inertial = inertial_params(s.sub("inertial"));
  s.read("global_particles", p.global_particles);
  s.read("scan_beams", p.scan_beams);
  s.read("update_interval_s", p.update_interval_s);
  s.read("range_weight", p.range_weight);
  s.read("lidar_min_range_m", p.lidar_min_range_m);
  s.read("lidar_max_range_m", p.lidar_max_range_m);
  s.read("range_min_m", p.range_min_m);
  s.read("range_max_m", p.range_max_m);
  s.read("range_median", p.range_median);
  s.read("range_max_age_s", p.range_max_age_s);
  s.read("feed_back", p.feed_back);
  s.read("fix_inflation", p.fix_inflation);
  p.lidar = mount(s.sub("lidar"), "lidar mount", p.lidar);
  p.range_up = mount(s.sub("range_up"), "up rangefinder mount", p.range_up);
  p.range_down = mount(s.sub("range_down"), "down rangefinder mount", p.range_down);
  s.finish();
  return p;
}

TargetParams target_params(py::dict d) {
  TargetParams p;
  Settings s(d, "target settings");
  s.read("d_pla_m", p.d_pla_m);
  s.read("max_range_m", p.max_range_m);
  s.read("azimuth_step_rad", p.azimuth_step_rad);
  s.read("elevation_step_rad", p.elevation_step_rad);
  s.read("point_radius_m", p.point_radius_m);
  s.read("tolerance_m", p.tolerance_m);
  s.finish();
  return p;
}

void define_localization(py::module_& m) {
  const auto release = py::call_guard<py::gil_scoped_release>();
  m.def(
      "slab_points",
      [](const PointsRef& q, const Vec3& o, const Vec3& n, py::dict d) {
        return slab_points(q, o, n, target_params(d));
      },
      py::arg("points_map"), py::arg("origin_map"), py::arg("normal_map"), py::arg("settings"));
  m.def(
      "visible_target",
      [](const PointsRef& q, const Vec3& o, const Vec3& n, py::dict d) {
        const TargetParams p = target_params(d);
        py::gil_scoped_release unlocked;
        return visible_target(q, o, n, p);
      },
      py::arg("points_map"), py::arg("origin_map"), py::arg("normal_map"), py::arg("settings"));
  m.def(
      "visible_mask",
      [](const PointsRef& q, const Vec3& o, const Vec3& n, py::dict d) {
        const TargetParams p = target_params(d);
        py::gil_scoped_release unlocked;
        return visible_mask(q, o, n, p);
      },
      py::arg("q_pla"), py::arg("origin_map"), py::arg("normal_map"), py::arg("settings"));
  m.def(
      "visible_mask_octomap",
      [](const OccupancyMap& map, const PointsRef& q, const Vec3& o, py::dict d) {
        const TargetParams p = target_params(d);
        py::gil_scoped_release unlocked;
        return visible_mask_octomap(map, q, o, p);
      },
      py::arg("map"), py::arg("q_pla"), py::arg("origin_map"), py::arg("settings"));
  m.def(
      "visible_target_octomap",
      [](const OccupancyMap& map, const PointsRef& q, const Vec3& o, const Vec3& n, py::dict d) {
        const TargetParams p = target_params(d);
        py::gil_scoped_release unlocked;
        return visible_target_octomap(map, q, o, n, p);
      },
      py::arg("map"), py::arg("points_map"), py::arg("origin_map"), py::arg("normal_map"),
      py::arg("settings"));
  m.def("kld_bound", &MonteCarloLocalizer::kld_bound, py::arg("bins"), py::arg("epsilon"),
        py::arg("z"));
  m.def(
      "check_mcl_settings", [](py::dict d) { mcl_params(d); }, py::arg("settings"));
  m.def(
      "check_localizer_settings", [](py::dict d) { localizer_params(d); }, py::arg("settings"));

  py::class_<InertialNavigator>(m, "InertialNavigator")
      .def(py::init([](py::dict settings) {
             return std::make_unique<InertialNavigator>(inertial_params(settings));
           }),
           py::arg("settings"))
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

  py::class_<MonteCarloLocalizer>(m, "MonteCarloLocalizer")
      .def(py::init([](const OccupancyMap& map, py::dict settings, uint64_t seed) {
             const MclParams p = mcl_params(settings);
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
            const auto cells = mcl.field().flight_space(clearance, lo, hi);
            Points out(Eigen::Index(cells.size()), 3);
            for (size_t k = 0; k < cells.size(); ++k)
              out.row(Eigen::Index(k)) = mcl.field().center_of(cells[k]).transpose();
            return out;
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

  py::class_<GlobalLocalizer> global_localizer(m, "GlobalLocalizer");
  def_stream_inputs(global_localizer);
  global_localizer
      .def(py::init([](const OccupancyMap& map, py::dict settings, uint64_t seed) {
             const GlobalLocalizerParams p = localizer_params(settings);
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

}  // namespace dronument::bindings
