// Bindings for correspondence/correspondence.hpp (and, below it, the fit): conversion and
// checks at the edge, the work in C++ with the GIL released.
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include <blendcore/correspondence/correspondence.hpp>
#include <blendcore/correspondence/fit.hpp>
#include <blendcore/correspondence/fit_reference.hpp>
#include <blendcore/io/validation.hpp>
#include <cstdint>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "conversions.hpp"

namespace blendcore::python {
namespace {

Vertices as_n_by_3(const py::handle& obj, const char* name) {
  const VerticesView v = as_vertices(obj, name);
  if (v.map.cols() != 3) {
    throw std::invalid_argument(std::string(name) + " must have shape (n, 3), got " +
                                shape_string(v.map.rows(), v.map.cols()));
  }
  return Vertices(v.map);
}

std::vector<int> as_landmarks(const py::object& obj, const char* name) {
  if (obj.is_none()) return {};
  return as_index_vector(obj, name);
}

py::dict report_to_python(const FitReport& r) {
  py::dict d;
  d["residual_median"] = r.residual_median;
  d["residual_p95"] = r.residual_p95;
  d["covered_fraction"] = r.covered_fraction;
  d["flipped_triangles"] = r.flipped_triangles;
  d["seconds"] = r.seconds;
  d["iterations"] = r.iterations;
  d["alignment_score"] = r.alignment_score;
  d["matched_fraction"] = r.matched_fraction;
  d["deformation"] = r.deformation;
  d["scale"] = r.scale;
  d["reference_edge_length"] = r.reference_edge_length;
  d["accepted"] = r.accepted;
  d["source_reoriented"] = r.source_reoriented;
  d["quality"] = r.quality;
  py::list components, fitted, left;
  for (size_t k = 0; k < r.components.size(); ++k) {
    const auto& c = r.components[k];
    py::dict e;
    e["index"] = k;
    e["vertex_count"] = c.vertex_count;
    e["face_count"] = c.face_count;
    e["covered_fraction"] = c.covered_fraction;
    e["fitted"] = c.fitted;
    components.append(e);
    (c.fitted ? fitted : left).append(k);
  }
  d["components"] = components;
  d["fitted_components"] = fitted;
  d["left_components"] = left;
  return d;
}

}  // namespace

void bind_correspondence(py::module_& m) {
  py::class_<Correspondence> cls(m, "_CorrespondenceBase",
                                 "A dense correspondence: for every source vertex a point on the "
                                 "reference surface (see blendcore.Correspondence).");
  cls.def(py::init([](const py::handle& reference_triangles, const py::handle& barycentric,
                      const py::handle& covered, double scale, const py::handle& rotation,
                      const py::handle& translation, const py::handle& fitted_reference,
                      const py::handle& reference_faces) {
            std::vector<int> t = as_index_vector(reference_triangles, "reference_triangles");
            Vertices w = as_n_by_3(barycentric, "barycentric");
            std::vector<std::uint8_t> c = as_flag_vector(covered, "covered");
            Similarity s = as_similarity(scale, rotation, translation);
            Vertices fitted = as_n_by_3(fitted_reference, "fitted_reference");
            Faces f = as_triangles(reference_faces, "reference_faces");
            return Correspondence(std::move(t), std::move(w), std::move(c), s, std::move(fitted),
                                  std::move(f));
          }),
          py::arg("reference_triangles"), py::arg("barycentric"), py::arg("covered"),
          py::arg("scale"), py::arg("rotation"), py::arg("translation"),
          py::arg("fitted_reference"), py::arg("reference_faces"))
      .def(py::init<const Correspondence&>(), py::arg("other"), "A copy of another correspondence.")
      .def_property_readonly("source_vertex_count", &Correspondence::source_vertex_count)
      .def_property_readonly("reference_vertex_count", &Correspondence::reference_vertex_count)
      .def_property_readonly("reference_triangles",
                             [](const Correspondence& self) {
                               const auto& t = self.reference_triangles();
                               py::array_t<std::int64_t> out(static_cast<py::ssize_t>(t.size()));
                               std::copy(t.begin(), t.end(), out.mutable_data());
                               return out;
                             })
      .def_property_readonly("barycentric",
                             [](const Correspondence& self) { return to_numpy(Vertices(self.barycentric())); })
      .def_property_readonly("covered",
                             [](const Correspondence& self) {
                               const auto& c = self.covered();
                               py::array_t<bool> out(static_cast<py::ssize_t>(c.size()));
                               for (size_t i = 0; i < c.size(); ++i) out.mutable_data()[i] = c[i] != 0;
                               return out;
                             })
      .def_property_readonly("scale", [](const Correspondence& self) { return self.similarity().scale; })
      .def_property_readonly("rotation",
                             [](const Correspondence& self) { return Eigen::Matrix3d(self.similarity().rotation); })
      .def_property_readonly("translation",
                             [](const Correspondence& self) { return Eigen::Vector3d(self.similarity().translation); })
      .def_property_readonly("fitted_reference",
                             [](const Correspondence& self) { return to_numpy(Vertices(self.fitted_reference())); })
      .def_property_readonly("reference_faces",
                             [](const Correspondence& self) { return Faces(self.reference_faces()); })
      .def(
          "sample",
          [](const Correspondence& self, const py::handle& X) {
            py::array a = py::array::ensure(X);
            if (a && a.ndim() == 3) {
              Index count = 0;
              const VerticesView stack = as_vertex_stack(X, "X", count);
              if (count < 1) throw std::invalid_argument("X must hold at least one (n_r, 3) block");
              Vertices out;
              {
                py::gil_scoped_release release;
                out = self.sample_many(stack.map, count);
              }
              return to_numpy_stack(std::move(out), count, self.source_vertex_count());
            }
            const VerticesView v = as_vertices(X, "X");
            Vertices out;
            {
              py::gil_scoped_release release;
              out = self.sample(v.map);
            }
            return to_numpy(std::move(out));
          },
          py::arg("X"),
          "sample(X) -> (n, 3) or (k, n, 3): reference-vertex data (n_r, 3) or (k, n_r, 3) at the "
          "source vertices' points.");

  const FitOptions defaults;
  m.def(
      "_fit_correspondence",
      [](const py::handle& source_V, const py::handle& source_F, const py::handle& reference_V,
         const py::handle& reference_F, const py::object& source_landmarks,
         const py::object& reference_landmarks, int node_count, std::vector<double> graph_smoothness,
         double rigidity_ratio, int graph_iterations, double settled_motion, double graph_extrapolation,
         double graph_min_sigma,
         int graph_samples,
         std::vector<double> vertex_stiffness,
         int vertex_iterations, double point_to_point, double min_normal_cosine,
         double landmark_weight, bool match_rims, double rim_weight, double reverse_share, int reverse_samples,
         double coverage_factor, double min_coverage_distance, double min_component_coverage,
         bool force,
         double max_alignment_score, double min_matched_fraction, double max_residual_p95,
         double max_flipped_fraction, double max_deformation, int profile_starts, int threads,
         const py::object& prepared) {
        const VerticesView s = as_vertices(source_V, "source_V");
        const RowMatrixXi sf = as_faces(source_F, "source_F");
        const VerticesView r = as_vertices(reference_V, "reference_V");
        const RowMatrixXi rf = as_faces(reference_F, "reference_F");
        const std::vector<int> sl = as_landmarks(source_landmarks, "source_landmarks");
        const std::vector<int> rl = as_landmarks(reference_landmarks, "reference_landmarks");
        if (source_landmarks.is_none() != reference_landmarks.is_none()) {
          throw std::invalid_argument(
              "source_landmarks and reference_landmarks must be given together (one is None)");
        }
        if (threads < 0) throw std::invalid_argument("threads must be >= 0 (0: all cores)");
        FitOptions o;
        o.node_count = node_count;
        o.graph_smoothness = std::move(graph_smoothness);
        o.rigidity_ratio = rigidity_ratio;
        o.graph_iterations = graph_iterations;
        o.graph_samples = graph_samples;
        o.graph_min_sigma = graph_min_sigma;
        o.settled_motion = settled_motion;
        o.graph_extrapolation = graph_extrapolation;
        o.vertex_stiffness = std::move(vertex_stiffness);
        o.vertex_iterations = vertex_iterations;
        o.point_to_point = point_to_point;
        o.min_normal_cosine = min_normal_cosine;
        o.landmark_weight = landmark_weight;
        o.match_rims = match_rims;
        o.rim_weight = rim_weight;
        o.reverse_share = reverse_share;
        o.reverse_samples = reverse_samples;
        o.coverage_factor = coverage_factor;
        o.min_coverage_distance = min_coverage_distance;
        o.min_component_coverage = min_component_coverage;
        o.force = force;
        o.max_alignment_score = max_alignment_score;
        o.min_matched_fraction = min_matched_fraction;
        o.max_residual_p95 = max_residual_p95;
        o.max_flipped_fraction = max_flipped_fraction;
        o.max_deformation = max_deformation;
        if (profile_starts < 0) throw std::invalid_argument("profile_starts must be >= 0 (0: none)");
        o.profile_starts = profile_starts;
        o.threads = threads;
        const FitReference* reference = nullptr;
        if (!prepared.is_none()) {
          if (!py::isinstance<FitReference>(prepared)) {
            throw std::invalid_argument("prepared must be a FitReference (blendcore.prepare_fit_reference), got " +
                                        std::string(py::str(py::type::of(prepared).attr("__name__"))));
          }
          reference = &prepared.cast<const FitReference&>();
          const bool same_shape = reference->vertices().rows() == r.map.rows() &&
                                  reference->vertices().cols() == r.map.cols() &&
                                  reference->faces().rows() == rf.rows() && reference->faces().cols() == rf.cols();
          if (!same_shape || reference->vertices() != r.map || reference->faces() != rf) {
            throw std::invalid_argument(
                "prepared: this FitReference was made from another reference mesh than reference_V / reference_F");
          }
        }
        FitReport report;
        std::unique_ptr<Correspondence> c;
        {
          py::gil_scoped_release release;
          c = std::make_unique<Correspondence>(
              reference ? fit_correspondence(s.map, sf, *reference, sl, rl, o, &report)
                        : fit_correspondence(s.map, sf, r.map, rf, sl, rl, o, &report));
        }
        return py::make_tuple(py::cast(std::move(c)), report_to_python(report));
      },
      py::arg("source_V"), py::arg("source_F"), py::arg("reference_V"), py::arg("reference_F"),
      py::arg("source_landmarks") = py::none(), py::arg("reference_landmarks") = py::none(),
      py::arg("node_count") = defaults.node_count,
      py::arg("graph_smoothness") = defaults.graph_smoothness,
      py::arg("rigidity_ratio") = defaults.rigidity_ratio,
      py::arg("graph_iterations") = defaults.graph_iterations,
      py::arg("settled_motion") = defaults.settled_motion,
      py::arg("graph_extrapolation") = defaults.graph_extrapolation,
      py::arg("graph_min_sigma") = defaults.graph_min_sigma,
      py::arg("graph_samples") = defaults.graph_samples,
      py::arg("vertex_stiffness") = defaults.vertex_stiffness,
      py::arg("vertex_iterations") = defaults.vertex_iterations,
      py::arg("point_to_point") = defaults.point_to_point,
      py::arg("min_normal_cosine") = defaults.min_normal_cosine,
      py::arg("landmark_weight") = defaults.landmark_weight,
      py::arg("match_rims") = defaults.match_rims,
      py::arg("rim_weight") = defaults.rim_weight,
      py::arg("reverse_share") = defaults.reverse_share,
      py::arg("reverse_samples") = defaults.reverse_samples,
      py::arg("coverage_factor") = defaults.coverage_factor,
      py::arg("min_coverage_distance") = defaults.min_coverage_distance,
      py::arg("min_component_coverage") = defaults.min_component_coverage,
      py::arg("force") = defaults.force,
      py::arg("max_alignment_score") = defaults.max_alignment_score,
      py::arg("min_matched_fraction") = defaults.min_matched_fraction,
      py::arg("max_residual_p95") = defaults.max_residual_p95,
      py::arg("max_flipped_fraction") = defaults.max_flipped_fraction,
      py::arg("max_deformation") = defaults.max_deformation,
      py::arg("profile_starts") = defaults.profile_starts,
      py::arg("threads") = defaults.threads, py::arg("prepared") = py::none(),
      "fit_correspondence(...) -> (Correspondence, report dict): see blendcore.fit_correspondence.");

  py::class_<FitReference>(m, "FitReference",
                           "The reference's side of the correspondence fit, prepared once for many sources "
                           "(blendcore.prepare_fit_reference; cpp/include/blendcore/correspondence/fit_reference.hpp).")
      .def(py::init([](const py::handle& reference_V, const py::handle& reference_F, int node_count, int threads) {
             const VerticesView r = as_vertices(reference_V, "reference_V");
             const RowMatrixXi rf = as_faces(reference_F, "reference_F");
             if (threads < 0) throw std::invalid_argument("threads must be >= 0 (0: all cores)");
             FitOptions o;
             o.node_count = node_count;
             o.threads = threads;
             py::gil_scoped_release release;
             return std::make_unique<FitReference>(r.map, rf, o);
           }),
           py::arg("reference_V"), py::arg("reference_F"), py::arg("node_count") = defaults.node_count,
           py::arg("threads") = defaults.threads)
      .def_property_readonly("vertex_count", [](const FitReference& f) { return f.vertices().rows(); })
      .def_property_readonly("face_count", [](const FitReference& f) { return f.faces().rows(); })
      .def_property_readonly("node_count", &FitReference::node_count)
      .def_property_readonly("mean_edge_length", &FitReference::mean_edge_length)
      .def("__repr__", [](const FitReference& f) {
        return "FitReference(" + std::to_string(f.vertices().rows()) + " vertices, " +
               std::to_string(f.faces().rows()) + " triangles, " + std::to_string(f.node_count()) + " graph nodes)";
      });
}

}  // namespace blendcore::python
