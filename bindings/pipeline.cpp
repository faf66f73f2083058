// SPDX-License-Identifier: BSD-3-Clause
// The full localization pipeline (MCL, local refinement, Kalman filter) and the ICP it uses.
#include "columns.hpp"
#include "dronument/baselines/pcl_icp.hpp"
#include "dronument/pipeline/localizer.hpp"
#include "streams.hpp"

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

py::dict local_dict(const std::vector<LocalEstimate>& all) {
  using E = LocalEstimate;
  return Columns<E>(all)
      .add("t_s", [](const E& e) { return e.t_s; })
      .add("pose", [](const E& e) { return e.pose; })
      .add("covariance", [](const E& e) { return e.covariance; })
      .add("eps_m2", [](const E& e) { return e.eps_m2; })
      .add("disagreement_m", [](const E& e) { return e.disagreement_m; })
      .add("fit", [](const E& e) { return e.fit; })
      .add("status", [](const E& e) { return e.status; })
      .add("icp_status", [](const E& e) { return e.icp_status; })
      .add("points", [](const E& e) { return e.points; })
      .add("target_points", [](const E& e) { return e.target_points; })
      .add("correspondences", [](const E& e) { return e.correspondences; })
      .add("iterations", [](const E& e) { return e.iterations; })
      .dict();
}

py::dict fused_dict(const std::vector<FusedEstimate>& all) {
  using E = FusedEstimate;
  return Columns<E>(all)
      .add("t_s", [](const E& e) { return e.t_s; })
      .add("p_map", [](const E& e) { return e.pose.p; })
      .add("yaw_rad", [](const E& e) { return e.pose.yaw; })
      .add("covariance", [](const E& e) { return e.covariance; })
      .add("status", [](const E& e) { return e.status; })
      .dict();
}

py::dict vertical_dict(const std::vector<VerticalEstimate>& all) {
  using E = VerticalEstimate;
  return Columns<E>(all)
      .add("t_s", [](const E& e) { return e.t_s; })
      .add("z_m", [](const E& e) { return e.z_m; })
      .add("status", [](const E& e) { return e.status; })
      .add("obstacle_below", [](const E& e) { return e.obstacle_below; })
      .add("down_stuck", [](const E& e) { return e.down_stuck; })
      .add("up_stuck", [](const E& e) { return e.up_stuck; })
      .dict();
}

}  // namespace

void define_pipeline(py::module_& m) {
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
         const IcpParams& p, const VecX& weights) {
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
         const IcpParams& p) {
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
      .def(py::init([](const OccupancyMap& map, const PointsRef& points, const PipelineParams& p,
                       uint64_t seed) {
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
      .def(
          "drain",
          [](Localizer& l) {
            PipelineEstimates e = l.drain();
            py::dict out;
            out["global"] = estimates_dict(e.global, 0);
            out["local"] = local_dict(e.local);
            out["vertical"] = vertical_dict(e.vertical);
            out["fused"] = fused_dict(e.fused);
            return out;
          },
          "every stage's estimates so far, handed over and forgotten")
      .def("target_points", [](const Localizer& l) { return from_vec2(l.target().points()); })
      .def("last_reference", [](const Localizer& l) {
        const auto& w = l.last_weights();
        return py::make_tuple(from_vec2(l.last_reference()),
                              VecX(Eigen::Map<const VecX>(w.data(), Eigen::Index(w.size()))));
      });
}

}  // namespace dronument::bindings
