// SPDX-License-Identifier: BSD-3-Clause
#include "common.hpp"
#include "dronument/map/survey_integration.hpp"
#include "dronument/prep/cloud_filters.hpp"
#include "dronument/prep/ground.hpp"
#include "dronument/prep/lzf.hpp"

namespace dronument::bindings {

void define_prep(py::module_& m) {
  const auto release = py::call_guard<py::gil_scoped_release>();
  m.def(
      "voxel_average",
      [](const PointsRef& p, const Eigen::Ref<const IndexVector>& labels, double voxel_m) {
        LabelledPoints out;
        {
          py::gil_scoped_release unlocked;
          out = voxel_average(p, labels, voxel_m);
        }
        return py::make_tuple(std::move(out.points), std::move(out.labels));
      },
      py::arg("p_map"), py::arg("labels"), py::arg("voxel_m"));
  m.def(
      "median_and_outliers",
      [](const PointsRef& p, int k, double std_ratio) {
        Points smooth;
        MaskVector keep;
        {
          py::gil_scoped_release unlocked;
          const Neighbours nn = nearest_neighbours(p, k);
          smooth = median_filter(p, nn);
          keep = statistical_inliers(nn, std_ratio);
        }
        return py::make_tuple(std::move(smooth), std::move(keep));
      },
      py::arg("p_map"), py::arg("k"), py::arg("std_ratio"),
      "Median filter and statistical outlier flags from one k-nearest-neighbour search");
  m.def("uniform_sample", &uniform_sample, py::arg("p_map"), py::arg("voxel_m"), release);

  py::class_<GroundFitParams>(m, "GroundFitParams")
      .def(py::init<>())
      .def_readwrite("band_m", &GroundFitParams::band_m)
      .def_readwrite("lowest_quantile", &GroundFitParams::lowest_quantile)
      .def_readwrite("inlier_m", &GroundFitParams::inlier_m)
      .def_readwrite("max_tilt_deg", &GroundFitParams::max_tilt_deg)
      .def_readwrite("iterations", &GroundFitParams::iterations)
      .def_readwrite("min_inlier_fraction", &GroundFitParams::min_inlier_fraction);
  m.def(
      "fit_ground_plane",
      [](const PointsRef& p, const GroundFitParams& params) {
        GroundFit fit;
        {
          py::gil_scoped_release unlocked;
          fit = fit_ground_plane(p, params);
        }
        py::dict out;
        out["normal"] = fit.plane.normal;
        out["offset"] = fit.plane.offset;
        out["candidates"] = fit.candidates;
        out["inliers"] = fit.inliers;
        out["rms_m"] = fit.rms_m;
        return out;
      },
      py::arg("p_map"), py::arg("params"));
  m.def(
      "ground_fill",
      [](const PointsRef& p, const Vec3& normal, double offset, double spacing_m,
         double tolerance_m) {
        return ground_fill(p, Plane{normal.normalized(), offset / normal.norm()}, spacing_m,
                           tolerance_m);
      },
      py::arg("p_map"), py::arg("normal"), py::arg("offset"), py::arg("spacing_m"),
      py::arg("tolerance_m"), release);
  m.def(
      "lzf_decompress",
      [](const py::bytes& data, size_t expected_size) {
        const std::string_view view(data);
        std::string out = lzf_decompress(reinterpret_cast<const uint8_t*>(view.data()), view.size(),
                                         expected_size);
        return py::bytes(out);
      },
      py::arg("data"), py::arg("expected_size"));
  m.def("integrate_survey", &integrate_survey, py::arg("p_map"), py::arg("station"),
        py::arg("station_origins_m"), py::arg("resolution_m"), py::arg("max_range_m"), release);
}

}  // namespace dronument::bindings
