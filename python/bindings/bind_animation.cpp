// Bindings for animation/ (marker_retargeter.hpp, marker_layout.hpp): conversion and checks at
// the edge, the solves in C++ with the GIL released. The documented Python API is
// blendcore.animation.retargeting (MarkerRetargeter, propose_marker_layout) over these.
#include <pybind11/stl.h>

#include <blendcore/animation/marker_layout.hpp>
#include <blendcore/animation/marker_retargeter.hpp>
#include <blendcore/io/validation.hpp>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "conversions.hpp"

namespace blendcore::python {
namespace {

py::array_t<double> matrix_to_numpy(const RowMatrixXd& M, std::vector<py::ssize_t> shape) {
  py::array_t<double> out(shape);
  std::copy(M.data(), M.data() + M.size(), out.mutable_data());
  return out;
}

py::array_t<std::int64_t> indices_to_numpy(const std::vector<int>& v) {
  py::array_t<std::int64_t> out(static_cast<py::ssize_t>(v.size()));
  std::copy(v.begin(), v.end(), out.mutable_data());
  return out;
}

}  // namespace

void bind_animation(py::module_& m) {
  py::class_<MarkerRetargeter> cls(m, "_MarkerRetargeterBase",
                                   "Marker capture to blendshape weights (see blendcore.MarkerRetargeter).");
  cls.def(py::init([](const py::handle& neutral, const py::handle& targets, const py::handle& marker_vertices,
                      const std::string& method, const py::object& key_frames, const py::object& key_weights,
                      const py::object& performer_neutral, const py::object& stable_markers, double temporal,
                      double sparsity, const py::object& min_markers, int rigid_refinements,
                      double variance_kept, double ridge, bool reject_outliers, const std::string& smoothing,
                      Index chunk_frames) {
            MarkerRetargeterOptions options;
            options.method = retarget_method_from_string(method);
            options.smoothing = smoothing_from_string(smoothing);
            options.chunk_frames = chunk_frames;
            options.temporal = temporal;
            options.sparsity = sparsity;
            options.rigid_refinements = rigid_refinements;
            options.reject_outliers = reject_outliers;
            options.cross_mapping.variance_kept = variance_kept;
            options.cross_mapping.ridge = ridge;
            if (!min_markers.is_none()) options.min_markers = min_markers.cast<int>();
            if (!stable_markers.is_none()) {
              options.stable_markers = as_index_vector(stable_markers, "stable_markers");
              if (options.stable_markers.empty()) {
                throw std::invalid_argument("stable_markers must name at least 3 markers, got none "
                                            "(None chooses them automatically)");
              }
            }
            if (key_frames.is_none() != key_weights.is_none()) {
              throw std::invalid_argument("key_poses must give both frames (K, m, 3) and weights (K, k)");
            }
            if (!key_frames.is_none()) {
              Index count = 0;
              const VerticesView frames = as_vertex_stack(key_frames, "key_poses frames", count);
              options.key_frames = frames.map;
              options.key_weights = as_real_matrix(key_weights, "key_poses weights").map;
            }
            if (!performer_neutral.is_none()) {
              options.performer_neutral = as_vertices(performer_neutral, "performer_neutral").map;
            }
            const VerticesView n = as_vertices(neutral, "neutral");
            Index k = 0;
            const VerticesView t = as_vertex_stack(targets, "targets", k);
            const std::vector<int> markers = as_index_vector(marker_vertices, "marker_vertices");
            py::gil_scoped_release release;
            return MarkerRetargeter(n.map, t.map, k, markers, std::move(options));
          }),
          py::arg("neutral"), py::arg("targets"), py::arg("marker_vertices"), py::arg("method") = "least-squares",
          py::arg("key_frames") = py::none(), py::arg("key_weights") = py::none(),
          py::arg("performer_neutral") = py::none(), py::arg("stable_markers") = py::none(),
          py::arg("temporal") = MarkerRetargeterOptions{}.temporal,
          py::arg("sparsity") = MarkerRetargeterOptions{}.sparsity, py::arg("min_markers") = py::none(),
          py::arg("rigid_refinements") = MarkerRetargeterOptions{}.rigid_refinements,
          py::arg("variance_kept") = CrossMappingOptions{}.variance_kept,
          py::arg("ridge") = CrossMappingOptions{}.ridge,
          py::arg("reject_outliers") = MarkerRetargeterOptions{}.reject_outliers,
          py::arg("smoothing") = to_string(MarkerRetargeterOptions{}.smoothing),
          py::arg("chunk_frames") = MarkerRetargeterOptions{}.chunk_frames)
      .def(
          "_solve",
          [](const MarkerRetargeter& self, const py::handle& frames, int threads) {
            py::array a = py::array::ensure(frames);
            if (a && a.ndim() != 3) {
              throw std::invalid_argument("frames must have shape (T, " + std::to_string(self.marker_count()) +
                                          ", 3) (T frames of the markers), got ndim " + std::to_string(a.ndim()));
            }
            Index T = 0;
            const VerticesView f = as_vertex_stack(frames, "frames", T);
            if (threads < 0) throw std::invalid_argument("threads must be >= 0 (0: all cores)");
            MarkerSolution out;
            {
              py::gil_scoped_release release;
              out = self.solve_detailed(f.map, T, threads);
            }
            const auto T_ = static_cast<py::ssize_t>(T);
            py::dict d;
            d["weights"] = matrix_to_numpy(out.weights, {T_, static_cast<py::ssize_t>(self.target_count())});
            d["head_rotation"] = matrix_to_numpy(out.head_rotation, {T_, 3, 3});
            d["head_translation"] = matrix_to_numpy(out.head_translation, {T_, 3});
            py::array_t<double> residual(T_);
            std::copy(out.residual.data(), out.residual.data() + T, residual.mutable_data());
            py::array_t<std::int64_t> missing(T_);
            std::copy(out.missing.data(), out.missing.data() + T, missing.mutable_data());
            py::array_t<std::int64_t> rejected(T_);
            std::copy(out.rejected.data(), out.rejected.data() + T, rejected.mutable_data());
            d["residual"] = residual;
            d["missing"] = missing;
            d["rejected"] = rejected;
            return d;
          },
          py::arg("frames"), py::arg("threads") = 0,
          "_solve(frames (T, m, 3), threads=0) -> dict of weights, head_rotation, head_translation, "
          "residual, missing, rejected")
      .def_property_readonly("method", [](const MarkerRetargeter& self) { return to_string(self.method()); })
      .def_property_readonly("smoothing", [](const MarkerRetargeter& self) { return to_string(self.smoothing()); })
      .def_property_readonly("chunk_frames", &MarkerRetargeter::chunk_frames)
      .def_property_readonly("marker_count", &MarkerRetargeter::marker_count)
      .def_property_readonly("target_count", &MarkerRetargeter::target_count)
      .def_property_readonly("marker_vertices",
                             [](const MarkerRetargeter& self) { return indices_to_numpy(self.marker_vertices()); })
      .def_property_readonly("stable_markers",
                             [](const MarkerRetargeter& self) { return indices_to_numpy(self.stable_markers()); })
      .def_property_readonly("min_markers", &MarkerRetargeter::min_markers)
      .def_property_readonly("regularizer_scale", &MarkerRetargeter::regularizer_scale)
      .def_property_readonly("temporal_weight", &MarkerRetargeter::temporal_weight)
      .def_property_readonly("sparsity_weight", &MarkerRetargeter::sparsity_weight)
      .def_property_readonly("performer_scale", &MarkerRetargeter::performer_scale)
      .def_property_readonly("ridge", &MarkerRetargeter::ridge)
      .def_property_readonly("pca_components", &MarkerRetargeter::pca_components)
      .def_property_readonly("kernel_width", &MarkerRetargeter::kernel_width)
      .def_property_readonly("key_pose_count", &MarkerRetargeter::key_pose_count)
      .def_property_readonly("rest_markers", [](const MarkerRetargeter& self) {
        const RowMatrixXd& r = self.rest_markers();
        return matrix_to_numpy(r, {static_cast<py::ssize_t>(r.rows()), 3});
      });

  m.def(
      "_propose_marker_layout",
      [](const py::handle& neutral, const py::handle& faces, const py::handle& targets, int count, double noise,
         double spacing) {
        MarkerLayoutOptions options;
        options.noise = noise;
        options.spacing = spacing;
        const VerticesView n = as_vertices(neutral, "neutral");
        const RowMatrixXi f = as_faces(faces, "faces");
        Index k = 0;
        const VerticesView t = as_vertex_stack(targets, "targets", k);
        std::vector<int> out;
        {
          py::gil_scoped_release release;
          out = propose_marker_layout(n.map, f, t.map, k, count, options);
        }
        return indices_to_numpy(out);
      },
      py::arg("neutral"), py::arg("faces"), py::arg("targets"), py::arg("count") = 60,
      py::arg("noise") = MarkerLayoutOptions{}.noise, py::arg("spacing") = MarkerLayoutOptions{}.spacing,
      "_propose_marker_layout(neutral, faces, targets, count=60, noise=0.1, spacing=0.8) -> (count,) vertex indices");
}

}  // namespace blendcore::python
