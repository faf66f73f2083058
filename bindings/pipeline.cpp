// SPDX-License-Identifier: BSD-3-Clause
// The full localization pipeline (MCL, local refinement, Kalman filter) and the ICP it uses.
#include "dronument/baselines/pcl_icp.hpp"
#include "dronument/pipeline/localizer.hpp"
#include "settings.hpp"

namespace dronument::bindings {

namespace {

using Points2 = Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>;
using Points2Ref = Eigen::Ref<const Points2>;

std::vector<Vec2> to_vec2(const Points2Ref& p, const char* what) {
  require_finite(p, what);
  std::vector<Vec2> out(static_cast<size_t>(p.rows()));
  for (Eigen::Index i = 0; i < p.rows(); ++i) out[size_t(i)] = p.row(i).transpose();
  return out;
}

Points2 from_vec2(const std::vector<Vec2>& v) {
  Points2 out(Eigen::Index(v.size()), 2);
  for (size_t i = 0; i < v.size(); ++i) out.row(Eigen::Index(i)) = v[i].transpose();
  return out;
}

IcpParams icp_params(py::dict d) {
  IcpParams p;
  Settings s(d, "ICP settings");
  s.read("max_iterations", p.max_iterations);
  s.read("max_correspondence_m", p.max_correspondence_m);
  s.read("median_factor", p.median_factor);
  s.read("median_floor_m", p.median_floor_m);
  s.read("one_to_one", p.one_to_one);
  s.read("ransac", p.ransac);
  s.read("ransac_iterations", p.ransac_iterations);
  s.read("ransac_sample", p.ransac_sample);
  s.read("ransac_threshold_m", p.ransac_threshold_m);
  s.read("kernel_m", p.kernel_m);
  s.read("translation_epsilon_m", p.translation_epsilon_m);
  s.read("rotation_epsilon_rad", p.rotation_epsilon_rad);
  s.read("min_correspondences", p.min_correspondences);
  s.read("min_inlier_share", p.min_inlier_share);
  s.read("covariance_inflation", p.covariance_inflation);
  s.read("covariance_floor_xy_m", p.covariance_floor_xy_m);
  s.read("covariance_floor_yaw_rad", p.covariance_floor_yaw_rad);
  s.read("seed", p.seed);
  s.finish();
  return p;
}

PipelineParams pipeline_params(py::dict d) {
  PipelineParams p;
  Settings s(d, "pipeline settings");
  p.global = localizer_params(s.sub("global_localizer"));
  p.target = target_params(s.sub("target"));
  p.icp = icp_params(s.sub("icp"));
  Settings b(s.sub("bundle"), "bundle settings");
  b.read("scans", p.bundle.scans);
  b.read("voxel_m", p.bundle.voxel_m);
  b.read("outlier_jump_m", p.bundle.outlier_jump_m);
  b.read("min_range_m", p.bundle.min_range_m);
  b.read("max_range_m", p.bundle.max_range_m);
  b.read("noise_floor_m", p.bundle.noise_floor_m);
  b.read("noise_fraction", p.bundle.noise_fraction);
  b.finish();
  Settings v(s.sub("vertical"), "vertical settings");
  v.read("interval_s", p.vertical.interval_s);
  v.read("obstacle_gate_m", p.vertical.obstacle_gate_m);
  v.read("gate_m", p.vertical.gate_m);
  v.read("sigma_m", p.vertical.sigma_m);
  v.read("sigma_up_only_m", p.vertical.sigma_up_only_m);
  v.read("stuck_readings", p.vertical.stuck_readings);
  v.read("max_range_m", p.vertical.max_range_m);
  v.read("voxel_offset", p.vertical.voxel_offset);
  v.read("ray_spread_m", p.vertical.ray_spread_m);
  v.read("agree_m", p.vertical.agree_m);
  v.read("reacquire_after_s", p.vertical.reacquire_after_s);
  v.read("reacquire_gate_m", p.vertical.reacquire_gate_m);
  v.finish();
  Settings f(s.sub("fusion"), "fusion settings");
  f.read("sigma_xy_m", p.fusion.sigma_xy_m);
  f.read("sigma_z_m", p.fusion.sigma_z_m);
  f.read("sigma_yaw_rad", p.fusion.sigma_yaw_rad);
  f.read("xy_per_m", p.fusion.xy_per_m);
  f.finish();
  Settings u(s.sub("supervisor"), "supervisor settings");
  SupervisorParams& sp = p.supervisor;
  u.read("icp_interval_s", sp.icp_interval_s);
  u.read("global_interval_s", sp.global_interval_s);
  u.read("max_eps_m2", sp.max_eps_m2);
  u.read("max_disagreement_m", sp.max_disagreement_m);
  u.read("max_disagreement_yaw_rad", sp.max_disagreement_yaw_rad);
  u.read("reset_after", sp.reset_after);
  u.read("mcl_inflation", sp.mcl_inflation);
  u.read("mcl_gate", sp.mcl_gate);
  u.read("icp_gate", sp.icp_gate);
  u.read("target_refresh_m", sp.target_refresh_m);
  u.read("target_cell_m", sp.target_cell_m);
  u.read("raster_cell_m", sp.raster_cell_m);
  u.read("normal_radius_m", sp.normal_radius_m);
  u.read("fused_feeds_navigator", sp.fused_feeds_navigator);
  u.finish();
  s.finish();
  return p;
}

py::dict icp_dict(const IcpResult& r) {
  py::dict d;
  d["pose"] = Eigen::Vector3d(r.pose);
  d["covariance"] = Eigen::Matrix3d(r.covariance);
  d["eps_m2"] = r.eps_m2;
  d["iterations"] = r.iterations;
  d["correspondences"] = r.correspondences;
  d["inlier_share"] = r.inlier_share;
  d["status"] = int(r.status);
  return d;
}

template <int N>
using RowsN = Eigen::Matrix<double, Eigen::Dynamic, N, Eigen::RowMajor>;

template <int N, typename M>
void put(RowsN<N>& rows, Eigen::Index k, const M& m) {
  Eigen::Matrix<double, M::RowsAtCompileTime, M::ColsAtCompileTime, Eigen::RowMajor> r = m;
  rows.row(k) = Eigen::Map<const Eigen::Matrix<double, 1, N>>(r.data());
}

py::dict local_dict(const std::vector<LocalEstimate>& all) {
  const Eigen::Index n = Eigen::Index(all.size());
  VecX t(n), eps(n), disagree(n);
  RowsN<3> pose(n, 3);
  RowsN<9> cov(n, 9);
  Eigen::VectorXi status(n), icp_status(n), points(n), target(n), corr(n), iters(n);
  for (Eigen::Index k = 0; k < n; ++k) {
    const LocalEstimate& e = all[size_t(k)];
    t[k] = e.t_s;
    pose.row(k) = e.pose.transpose();
    put<9>(cov, k, e.covariance);
    eps[k] = e.eps_m2;
    disagree[k] = e.disagreement_m;
    status[k] = int(e.status);
    icp_status[k] = int(e.icp_status);
    points[k] = e.points;
    target[k] = e.target_points;
    corr[k] = e.correspondences;
    iters[k] = e.iterations;
  }
  py::dict d;
  d["t_s"] = t;
  d["pose"] = pose;
  d["covariance"] = cov;
  d["eps_m2"] = eps;
  d["disagreement_m"] = disagree;
  d["status"] = status;
  d["icp_status"] = icp_status;
  d["points"] = points;
  d["target_points"] = target;
  d["correspondences"] = corr;
  d["iterations"] = iters;
  return d;
}

py::dict fused_dict(const std::vector<FusedEstimate>& all) {
  const Eigen::Index n = Eigen::Index(all.size());
  VecX t(n), yaw(n);
  Points p(n, 3);
  RowsN<16> cov(n, 16);
  Eigen::VectorXi status(n);
  for (Eigen::Index k = 0; k < n; ++k) {
    const FusedEstimate& e = all[size_t(k)];
    t[k] = e.t_s;
    p.row(k) = e.pose.p.transpose();
    yaw[k] = e.pose.yaw;
    put<16>(cov, k, e.covariance);
    status[k] = int(e.status);
  }
  py::dict d;
  d["t_s"] = t;
  d["p_map"] = p;
  d["yaw_rad"] = yaw;
  d["covariance"] = cov;
  d["status"] = status;
  return d;
}

py::dict vertical_dict(const std::vector<VerticalEstimate>& all) {
  const Eigen::Index n = Eigen::Index(all.size());
  VecX t(n), z(n);
  Eigen::VectorXi status(n), obstacle(n), down_stuck(n), up_stuck(n);
  for (Eigen::Index k = 0; k < n; ++k) {
    const VerticalEstimate& e = all[size_t(k)];
    t[k] = e.t_s;
    z[k] = e.z_m;
    status[k] = int(e.status);
    obstacle[k] = e.obstacle_below;
    down_stuck[k] = e.down_stuck;
    up_stuck[k] = e.up_stuck;
  }
  py::dict d;
  d["t_s"] = t;
  d["z_m"] = z;
  d["status"] = status;
  d["obstacle_below"] = obstacle;
  d["down_stuck"] = down_stuck;
  d["up_stuck"] = up_stuck;
  return d;
}

}  // namespace

void define_pipeline(py::module_& m) {
  m.def(
      "check_pipeline_settings", [](py::dict d) { pipeline_params(d); }, py::arg("settings"));

  py::class_<IcpTarget>(m, "IcpTarget")
      .def(py::init(
               [](const Points2Ref& points, double cell_m, double normal_radius_m, double reach_m) {
                 std::vector<Vec2> v = to_vec2(points, "target points");
                 py::gil_scoped_release unlocked;
                 return std::make_unique<IcpTarget>(std::move(v), cell_m, normal_radius_m, reach_m);
               }),
           py::arg("points_map"), py::arg("cell_m") = 0.05, py::arg("normal_radius_m") = 0.15,
           py::arg("reach_m") = 0.5)
      .def_property_readonly("points", [](const IcpTarget& t) { return from_vec2(t.points()); })
      .def_property_readonly("normals", [](const IcpTarget& t) { return from_vec2(t.normals()); })
      .def("__len__", &IcpTarget::size);
  m.def(
      "icp2d",
      [](const Points2Ref& reference, const IcpTarget& target, const Eigen::Vector3d& guess,
         py::dict settings, const VecX& weights) {
        const IcpParams p = icp_params(settings);
        std::vector<Vec2> ref = to_vec2(reference, "reference points");
        require(weights.size() == 0 || weights.size() == reference.rows(),
                "icp2d: one weight per reference point");
        const std::vector<double> w(weights.data(), weights.data() + weights.size());
        IcpResult r;
        {
          py::gil_scoped_release unlocked;
          r = icp2d(ref, target, guess, p, w.empty() ? nullptr : &w);
        }
        return icp_dict(r);
      },
      py::arg("reference"), py::arg("target"), py::arg("guess"), py::arg("settings"),
      py::arg("weights") = VecX());
  m.def(
      "icp2d_pcl",
      [](const Points2Ref& reference, const Points2Ref& target, const Eigen::Vector3d& guess,
         py::dict settings) {
        const IcpParams p = icp_params(settings);
        std::vector<Vec2> ref = to_vec2(reference, "reference points"),
                          tgt = to_vec2(target, "target points");
        IcpResult r;
        {
          py::gil_scoped_release unlocked;
          r = icp2d_pcl(ref, tgt, guess, p);
        }
        return icp_dict(r);
      },
      py::arg("reference"), py::arg("target"), py::arg("guess"), py::arg("settings"),
      "PCL's IterativeClosestPoint with the same rejectors (the baseline)");
  m.def(
      "project_dedup",
      [](const PointsRef& p, double cell_m) {
        require_finite(p, "points");
        std::vector<Eigen::Vector3d> v(static_cast<size_t>(p.rows()));
        for (Eigen::Index i = 0; i < p.rows(); ++i) v[size_t(i)] = p.row(i).transpose();
        return from_vec2(project_dedup(v, cell_m));
      },
      py::arg("points_map"), py::arg("cell_m"));

  py::class_<Localizer> localizer(m, "Localizer");
  def_stream_inputs(localizer);
  localizer
      .def(py::init([](const OccupancyMap& map, const PointsRef& points, py::dict settings,
                       uint64_t seed) {
             const PipelineParams p = pipeline_params(settings);
             py::gil_scoped_release unlocked;
             return std::make_unique<Localizer>(map, points, p, seed);
           }),
           py::arg("map"), py::arg("points_map"), py::arg("settings"), py::arg("seed"),
           py::keep_alive<1, 2>())
      .def(
          "set_initial_pose",
          [](Localizer& g, const Vec3& p, double yaw, const Eigen::Vector4d& sigma, int n) {
            g.set_initial_pose({p, yaw}, sigma, n);
          },
          py::arg("p_map"), py::arg("yaw_rad"), py::arg("sigma"), py::arg("particles"))
      .def("global_estimates",
           [](const Localizer& l) { return estimates_dict(l.global().estimates(), 0); })
      .def("local_estimates", [](const Localizer& l) { return local_dict(l.local()); })
      .def("vertical_estimates", [](const Localizer& l) { return vertical_dict(l.vertical()); })
      .def("fused_estimates", [](const Localizer& l) { return fused_dict(l.fused()); })
      .def("target_points", [](const Localizer& l) { return from_vec2(l.target().points()); })
      .def("last_reference", [](const Localizer& l) {
        const auto& w = l.last_weights();
        return py::make_tuple(from_vec2(l.last_reference()),
                              VecX(Eigen::Map<const VecX>(w.data(), Eigen::Index(w.size()))));
      });
}

}  // namespace dronument::bindings
