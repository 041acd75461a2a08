// Bindings for blendcore/methods/expression_cloning.hpp, example_based_cloning.hpp, rbf_warp.hpp and
// closest_point.hpp. Objects are built and every transfer runs with the GIL released.
#include <pybind11/eigen.h>

#include <blendcore/geometry/closest_point.hpp>
#include <blendcore/methods/example_based_cloning.hpp>
#include <blendcore/methods/expression_cloning.hpp>
#include <blendcore/geometry/rbf_warp.hpp>
#include <algorithm>
#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "bind_transfer_methods.hpp"
#include "conversions.hpp"
#include "docstrings_cloning.hpp"

namespace blendcore::python {
namespace {

/// Landmark vertex indices as the core takes them (conversions' as_index_vector, widened).
std::vector<Index> as_indices(const py::handle& obj, const char* name) {
  const std::vector<int> indices = as_index_vector(obj, name);
  return std::vector<Index>(indices.begin(), indices.end());
}

}  // namespace

void bind_expression_cloning(py::module_& m) {
  py::class_<RbfWarp>(m, "RbfWarp", doc::rbf_warp)
      .def(py::init([](const py::handle& centers, const py::handle& targets,
                       const std::string& kernel) {
             const RbfKernel k = parse_rbf_kernel(kernel);
             const VerticesView c = as_vertices(centers, "centers");
             const VerticesView t = as_vertices(targets, "targets");
             py::gil_scoped_release release;
             return std::make_unique<RbfWarp>(c.map, t.map, k);
           }),
           py::arg("centers"), py::arg("targets"), py::arg("kernel") = "multiquadric")
      .def(
          "apply",
          [](const RbfWarp& self, const py::handle& X) {
            const VerticesView points = as_vertices(X, "X");
            Vertices out;
            {
              py::gil_scoped_release release;
              out = self.apply(points.map);
            }
            return to_numpy(std::move(out));
          },
          py::arg("X"), doc::rbf_apply)
      .def_property_readonly("kernel",
                             [](const RbfWarp& self) { return std::string(to_string(self.kernel())); })
      .def_property_readonly("center_count", &RbfWarp::center_count)
      .def_property_readonly("affine_matrix", &RbfWarp::affine_matrix)
      .def_property_readonly("affine_offset", &RbfWarp::affine_offset);

  m.def(
      "closest_points",
      [](const py::handle& V, const py::handle& F, const py::handle& P) {
        const VerticesView vertices = as_vertices(V, "V");
        const RowMatrixXi faces = as_faces(F, "F");
        const VerticesView points = as_vertices(P, "P");
        std::vector<SurfacePoint> result;
        {
          py::gil_scoped_release release;
          result = closest_points(vertices.map, faces, points.map);
        }
        const Index q = static_cast<Index>(result.size());
        Eigen::Matrix<long long, Eigen::Dynamic, 1> face(q);
        Vertices barycentric(q, 3), closest(q, 3);
        Eigen::VectorXd distance(q);
        for (Index i = 0; i < q; ++i) {
          const SurfacePoint& s = result[static_cast<size_t>(i)];
          face(i) = s.face;
          barycentric.row(i) = s.barycentric.transpose();
          closest.row(i) = s.point.transpose();
          distance(i) = std::sqrt(s.squared_distance);
        }
        return py::make_tuple(face, to_numpy(std::move(barycentric)), to_numpy(std::move(closest)),
                              distance);
      },
      py::arg("V"), py::arg("F"), py::arg("P"), doc::closest_points);

  py::class_<ExpressionCloning> cloning(m, "ExpressionCloning", doc::expression_cloning);
  bind_transfer_methods<ExpressionCloning>(cloning, doc::cloning_transfer,
                                           doc::cloning_transfer_many);
  cloning.def(py::init([](const py::handle& source_V, const py::handle& source_F,
                       const py::handle& reference_neutral, const py::handle& reference_F,
                       const py::handle& source_landmarks, const py::handle& reference_landmarks,
                       const std::string& kernel, int adjustment_rings,
                       double projection_min_cosine) {
             const RbfKernel k = parse_rbf_kernel(kernel);
             const VerticesView s = as_vertices(source_V, "source_V");
             const RowMatrixXi sf = as_faces(source_F, "source_F");
             const VerticesView n = as_vertices(reference_neutral, "reference_neutral");
             const RowMatrixXi nf = as_faces(reference_F, "reference_F");
             const std::vector<Index> sl = as_indices(source_landmarks, "source_landmarks");
             const std::vector<Index> rl = as_indices(reference_landmarks, "reference_landmarks");
             py::gil_scoped_release release;
             return std::make_unique<ExpressionCloning>(s.map, sf, n.map, nf, sl, rl, k,
                                                        adjustment_rings, projection_min_cosine);
           }),
           py::arg("source_V"), py::arg("source_F"), py::arg("reference_neutral"),
           py::arg("reference_F"), py::arg("source_landmarks"), py::arg("reference_landmarks"),
           py::arg("kernel") = "multiquadric", py::arg("adjustment_rings") = 4,
           py::arg("projection_min_cosine") = 0.0)
      .def_property_readonly("reference_vertex_count", &ExpressionCloning::reference_vertex_count)
      .def_property_readonly("landmark_count", &ExpressionCloning::landmark_count)
      .def_property_readonly("adjustment_rings", &ExpressionCloning::adjustment_rings)
      .def_property_readonly("projection_min_cosine", &ExpressionCloning::projection_min_cosine)
      .def_property_readonly("kernel",
                             [](const ExpressionCloning& self) {
                               return std::string(to_string(self.kernel()));
                             })
      .def_property_readonly(
          "warped_reference",
          [](const ExpressionCloning& self) { return Vertices(self.warped_reference()); },
          "W(reference_neutral), (n_r, 3): the reference neutral warped onto the source.")
      .def_property_readonly(
          "correspondence_faces",
          [](const ExpressionCloning& self) { return Eigen::VectorXi(self.correspondence_faces()); },
          "(n,) the reference triangle each source vertex projects onto.")
      .def_property_readonly(
          "correspondence_barycentrics",
          [](const ExpressionCloning& self) {
            return Vertices(self.correspondence_barycentrics());
          },
          "(n, 3) barycentric coordinates of each projection on its reference triangle.")
      .def_property_readonly(
          "projection_distances",
          [](const ExpressionCloning& self) { return Eigen::VectorXd(self.projection_distances()); },
          "(n,) distance from each source vertex to the warped reference surface.")
      .def_property_readonly(
          "local_scales",
          [](const ExpressionCloning& self) { return Eigen::VectorXd(self.local_scales()); },
          "(n,) sigma_i, the per-vertex scale adjustment.")
      .def_property_readonly(
          "local_transforms",
          [](const ExpressionCloning& self) {
            const auto& T = self.local_transforms();
            py::array_t<double> out({T.rows(), Index(3), Index(3)});
            std::copy(T.data(), T.data() + T.size(), out.mutable_data());
            return out;
          },
          "(n, 3, 3) M_i = sigma_i R_i, the per-vertex motion-vector maps.")
      .def("__repr__", [](const ExpressionCloning& self) {
        return "ExpressionCloning(vertex_count=" + std::to_string(self.vertex_count()) +
               ", reference_vertex_count=" + std::to_string(self.reference_vertex_count()) +
               ", landmark_count=" + std::to_string(self.landmark_count()) + ", kernel=\"" +
               to_string(self.kernel()) + "\")";
      });

  py::class_<ExampleBasedCloning> example(m, "ExampleBasedCloning", doc::example_based_cloning);
  bind_transfer_methods<ExampleBasedCloning>(example, doc::cloning_transfer,
                                             doc::cloning_transfer_many);
  example.def(py::init([](const py::handle& source_neutral, const py::handle& source_F,
                       const py::handle& source_keys, const py::handle& reference_neutral,
                       const py::handle& reference_keys) {
             const VerticesView s = as_vertices(source_neutral, "source_neutral");
             const RowMatrixXi sf = as_faces(source_F, "source_F");
             Index source_count = 0, reference_count = 0;
             const VerticesView sk = as_vertex_stack(source_keys, "source_keys", source_count);
             const VerticesView n = as_vertices(reference_neutral, "reference_neutral");
             const VerticesView rk =
                 as_vertex_stack(reference_keys, "reference_keys", reference_count);
             if (source_count != reference_count) {
               throw std::invalid_argument(
                   "source_keys and reference_keys must hold the same number of key shapes, got " +
                   std::to_string(source_count) + " and " + std::to_string(reference_count));
             }
             py::gil_scoped_release release;
             return std::make_unique<ExampleBasedCloning>(s.map, sf, sk.map, n.map, rk.map,
                                                          source_count);
           }),
           py::arg("source_neutral"), py::arg("source_F"), py::arg("source_keys"),
           py::arg("reference_neutral"), py::arg("reference_keys"))
      .def(
          "weights",
          [](const ExampleBasedCloning& self, const py::handle& reference_V) {
            const VerticesView reference = as_vertices(reference_V, "reference_V");
            Eigen::VectorXd alpha;
            {
              py::gil_scoped_release release;
              alpha = self.weights(reference.map, 1).col(0);
            }
            return alpha;
          },
          py::arg("reference_V"), doc::example_weights)
      .def_property_readonly("reference_vertex_count",
                             &ExampleBasedCloning::reference_vertex_count)
      .def_property_readonly("key_count", &ExampleBasedCloning::key_count)
      .def("__repr__", [](const ExampleBasedCloning& self) {
        return "ExampleBasedCloning(vertex_count=" + std::to_string(self.vertex_count()) +
               ", reference_vertex_count=" + std::to_string(self.reference_vertex_count()) +
               ", key_count=" + std::to_string(self.key_count()) + ")";
      });
}

}  // namespace blendcore::python
