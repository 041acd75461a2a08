// Bindings for parts/ (a character's parts moving with its face): surface_binding.hpp and
// rigid_part_motion.hpp. Conversion and checks at the edge, the work in C++ with the GIL released.
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include <blendcore/parts/rigid_part_motion.hpp>
#include <blendcore/parts/surface_binding.hpp>
#include <memory>

#include "conversions.hpp"

namespace blendcore::python {

void bind_parts(py::module_& m) {
  py::class_<SurfaceBinding>(m, "SurfaceBinding", R"doc(
Points of a part (lashes, brows, an eye-occlusion mesh) bound to a skin so that they ride it.

SurfaceBinding(points (p, 3), skin_V (n, 3), skin_F (m, 3)): each point is bound to its closest
point on the skin (a part mesh: by its roots, the vertices nearest the skin); apply(deformed_skin_V)
moves each anchor with the surface and turns its offset with the skin around it (a point on the
skin moves exactly as the skin under it; one off it keeps its distance and turns with the skin). See cpp/include/blendcore/parts/surface_binding.hpp.)doc")
      .def(py::init([](const py::handle& points, const py::handle& skin_V, const py::handle& skin_F) {
             const VerticesView p = as_vertices(points, "points");
             const VerticesView v = as_vertices(skin_V, "skin_V");
             const RowMatrixXi f = as_faces(skin_F, "skin_F");
             py::gil_scoped_release release;
             return std::make_unique<SurfaceBinding>(p.map, v.map, f);
           }),
           py::arg("points"), py::arg("skin_V"), py::arg("skin_F"))
      .def(py::init([](const py::handle& points, const py::handle& part_F, const py::handle& skin_V,
                       const py::handle& skin_F) {
             const VerticesView p = as_vertices(points, "points");
             const RowMatrixXi pf = as_faces(part_F, "part_F");
             const VerticesView v = as_vertices(skin_V, "skin_V");
             const RowMatrixXi f = as_faces(skin_F, "skin_F");
             py::gil_scoped_release release;
             return std::make_unique<SurfaceBinding>(p.map, pf, v.map, f);
           }),
           py::arg("points"), py::arg("part_F"), py::arg("skin_V"), py::arg("skin_F"),
           "A part mesh bound by its roots: in each connected component the vertices nearest the skin are "
           "bound by their closest points, the others to their nearest root's (a lash card moves with the lid "
           "it grows from).")
      .def(
          "apply",
          [](const SurfaceBinding& self, const py::handle& deformed_skin_V) {
            const VerticesView v = as_vertices(deformed_skin_V, "deformed_skin_V");
            Vertices out;
            {
              py::gil_scoped_release release;
              out = self.apply(v.map);
            }
            return to_numpy(std::move(out));
          },
          py::arg("deformed_skin_V"), "The bound points (p, 3) on the skin at deformed_skin_V (n, 3).")
      .def(
          "apply_many",
          [](const SurfaceBinding& self, const py::handle& deformed_skins) {
            Index k = 0;
            const VerticesView v = as_vertex_stack(deformed_skins, "deformed_skins", k);
            Vertices out;
            {
              py::gil_scoped_release release;
              out = self.apply_many(v.map);
            }
            return to_numpy_stack(std::move(out), k, self.point_count());
          },
          py::arg("deformed_skins"), "apply() for k skins (k, n, 3) -> (k, p, 3).")
      .def_property_readonly("point_count", &SurfaceBinding::point_count)
      .def_property_readonly("faces", &SurfaceBinding::faces, "the skin triangle of every point (p,)")
      .def_property_readonly("roots", &SurfaceBinding::roots, "(p,) whether each point is bound by its own "
                             "closest point")
      .def_property_readonly("offsets", &SurfaceBinding::offsets,
                             "(p,): each point's distance to its anchor on the neutral skin");

  m.def(
      "keep_in_front",
      [](const py::handle& rest, const py::handle& moved, const py::handle& skin_rest, const py::handle& skin_moved,
         const py::handle& F, double margin) {
        const VerticesView r = as_vertices(rest, "rest");
        RowMatrixXd out = as_vertices(moved, "moved").map;
        const VerticesView a = as_vertices(skin_rest, "skin_rest");
        const VerticesView b = as_vertices(skin_moved, "skin_moved");
        const RowMatrixXi f = as_faces(F, "F");
        Index count = 0;
        {
          py::gil_scoped_release release;
          count = keep_in_front(r.map, out, a.map, b.map, f, margin);
        }
        return py::make_tuple(to_numpy(Vertices(out)), count);
      },
      py::arg("rest"), py::arg("moved"), py::arg("skin_rest"), py::arg("skin_moved"), py::arg("F"),
      py::arg("margin") = 0.0,
      "The part's points in one shape (p, 3) with every point that went behind the moved skin although it "
      "was in front of the rest skin put back onto it, margin in front: (points, how many were put back).");

  py::class_<RigidPartMotion>(m, "RigidPartMotion", R"doc(
The motion of a rigid part of the reference (its lower teeth, an eyeball), shape by shape,
carried onto the matching part of another character.

RigidPartMotion(rest (r, 3), shapes (k, r, 3)): the least-squares rigid motion of the rest
vertices onto each shape. apply_many(points (p, 3), scale, rotation, translation) -> (k, p, 3):
the character's part moved by each motion conjugated by the placement x = s R x_reference + t.
See cpp/include/blendcore/parts/rigid_part_motion.hpp.)doc")
      .def(py::init([](const py::handle& rest, const py::handle& shapes) {
             const VerticesView r = as_vertices(rest, "rest");
             Index k = 0;
             const VerticesView s = as_vertex_stack(shapes, "shapes", k);
             py::gil_scoped_release release;
             return std::make_unique<RigidPartMotion>(r.map, s.map);
           }),
           py::arg("rest"), py::arg("shapes"))
      .def_property_readonly("shape_count", &RigidPartMotion::shape_count)
      .def("rotation", [](const RigidPartMotion& self, Index j) { return Eigen::Matrix3d(self.motion(j).rotation); },
           py::arg("j"), "shape j's rotation (3, 3), in the reference's frame")
      .def("translation",
           [](const RigidPartMotion& self, Index j) { return Eigen::Vector3d(self.motion(j).translation); },
           py::arg("j"), "shape j's translation (3,)")
      .def("residual", [](const RigidPartMotion& self, Index j) { return self.motion(j).residual_rms; },
           py::arg("j"), "the RMS distance of the reference part's shape j from its rigid fit")
      .def("rotation_degrees", &RigidPartMotion::rotation_degrees, py::arg("j"))
      .def(
          "apply_many",
          [](const RigidPartMotion& self, const py::handle& points, double scale, const py::handle& rotation,
             const py::handle& translation) {
            const VerticesView p = as_vertices(points, "points");
            const Similarity placement = as_similarity(scale, rotation, translation);
            Vertices out;
            {
              py::gil_scoped_release release;
              out = self.apply_many(p.map, placement);
            }
            return to_numpy_stack(std::move(out), self.shape_count(), p.map.rows());
          },
          py::arg("points"), py::arg("scale"), py::arg("rotation"), py::arg("translation"));
}

}  // namespace blendcore::python
