// Bindings for delta_transfer.hpp, deformation_transfer.hpp, contact_aware_transfer.hpp,
// boundary_loops.hpp and contact_detection.hpp. Solvers are built and every transfer runs with
// the GIL released, so Python threads can share one solver.
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include <blendcore/correspondence/correspondence.hpp>
#include <blendcore/geometry/boundary_loops.hpp>
#include <blendcore/methods/contact_aware_transfer.hpp>
#include <blendcore/geometry/contact_detection.hpp>
#include <blendcore/geometry/contact_shapes.hpp>
#include <blendcore/geometry/coverage_falloff.hpp>
#include <blendcore/methods/deformation_transfer.hpp>
#include <blendcore/methods/delta_transfer.hpp>
#include <blendcore/io/validation.hpp>
#include <limits>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

#include "bind_transfer_methods.hpp"
#include "conversions.hpp"
#include "docstrings_deformation.hpp"

namespace blendcore::python {
namespace {


/// None or a blendcore.Correspondence (the C++ object); TypeError names the argument otherwise.
const Correspondence* as_correspondence(const py::object& obj) {
  if (obj.is_none()) return nullptr;
  try {
    return &obj.cast<const Correspondence&>();
  } catch (const py::cast_error&) {
    throw std::invalid_argument(
        "correspondence must be a blendcore.Correspondence (from blendcore.fit_correspondence "
        "or blendcore.load_correspondence), got " +
        std::string(py::str(py::type::of(obj).attr("__name__"))));
  }
}

py::list loops_to_python(const std::vector<std::vector<int>>& loops) {
  py::list out;
  for (const auto& loop : loops) {
    py::array_t<int> a(static_cast<py::ssize_t>(loop.size()));
    std::copy(loop.begin(), loop.end(), a.mutable_data());
    out.append(a);
  }
  return out;
}

py::tuple contacts_to_python(const Contacts& c) {
  const py::ssize_t k = static_cast<py::ssize_t>(c.size());
  py::array_t<int> vertex(k), face(k);
  py::array_t<double> barycentric({k, py::ssize_t(3)}), distance(k);
  for (py::ssize_t i = 0; i < k; ++i) {
    vertex.mutable_data()[i] = c.vertex[static_cast<size_t>(i)];
    face.mutable_data()[i] = c.face[static_cast<size_t>(i)];
    distance.mutable_data()[i] = c.distance[static_cast<size_t>(i)];
    for (int j = 0; j < 3; ++j) {
      barycentric.mutable_data()[3 * i + j] = c.barycentric[static_cast<size_t>(i)](j);
    }
  }
  return py::make_tuple(vertex, face, barycentric, distance);
}

}  // namespace

void bind_deformation_transfer(py::module_& m) {
  py::class_<DeltaTransfer> delta(m, "DeltaTransfer", doc::delta_transfer);
  delta.def(py::init([](const py::handle& source_V, const py::handle& source_F,
                        const py::handle& reference_neutral, const py::object& correspondence,
                        double falloff_band) {
              const VerticesView s = as_vertices(source_V, "source_V");
              const RowMatrixXi f = as_faces(source_F, "source_F");
              const VerticesView r = as_vertices(reference_neutral, "reference_neutral");
              const Correspondence* through = as_correspondence(correspondence);
              py::gil_scoped_release release;
              if (through != nullptr) {
                return std::make_unique<DeltaTransfer>(s.map, f, r.map, *through, falloff_band);
              }
              return std::make_unique<DeltaTransfer>(s.map, f, r.map);
            }),
            py::arg("source_V"), py::arg("source_F"), py::arg("reference_neutral"),
            py::kw_only(), py::arg("correspondence") = py::none(),
            py::arg("falloff_band") = 0.0);
  bind_transfer_methods<DeltaTransfer>(delta, doc::method_transfer, doc::method_transfer_many);
  delta.def_property_readonly("reference_vertex_count", &DeltaTransfer::reference_vertex_count)
      .def_property_readonly(
          "falloff", [](const DeltaTransfer& self) { return Eigen::VectorXd(self.falloff()); },
          "(n,) through a correspondence: 1 where the reference covers the source, fading to 0; "
          "empty for the same topology.");
  delta.def("__repr__", [](const DeltaTransfer& self) {
    return "DeltaTransfer(vertex_count=" + std::to_string(self.vertex_count()) + ")";
  });

  py::class_<DeformationTransfer> dt(m, "DeformationTransfer", doc::deformation_transfer);
  dt.def(py::init([](const py::handle& source_V, const py::handle& source_F,
                     const py::handle& reference_neutral, const py::handle& reference_F,
                     const py::object& triangle_correspondence, const py::object& correspondence_,
                     double falloff_band) {
           const VerticesView s = as_vertices(source_V, "source_V");
           const RowMatrixXi f = as_faces(source_F, "source_F");
           const VerticesView r = as_vertices(reference_neutral, "reference_neutral");
           const RowMatrixXi rf = as_faces(reference_F, "reference_F");
           const Correspondence* through = as_correspondence(correspondence_);
           if (through != nullptr) {
             if (!triangle_correspondence.is_none()) {
               throw std::invalid_argument(
                   "give either correspondence or triangle_correspondence, not both");
             }
             py::gil_scoped_release release;
             return std::make_unique<DeformationTransfer>(s.map, f, r.map, rf, *through,
                                                          falloff_band);
           }
           std::vector<int> correspondence;
           if (!triangle_correspondence.is_none()) {
             correspondence = as_index_vector(triangle_correspondence, "triangle_correspondence");
             if (correspondence.empty()) {
               throw std::invalid_argument("triangle_correspondence must not be empty");
             }
           }
           py::gil_scoped_release release;
           return std::make_unique<DeformationTransfer>(s.map, f, r.map, rf, correspondence);
         }),
         py::arg("source_V"), py::arg("source_F"), py::arg("reference_neutral"),
         py::arg("reference_F"), py::arg("triangle_correspondence") = py::none(),
         py::kw_only(), py::arg("correspondence") = py::none(), py::arg("falloff_band") = 0.0);
  bind_transfer_methods<DeformationTransfer>(dt, doc::method_transfer, doc::method_transfer_many);
  dt.def_property_readonly("reference_vertex_count", &DeformationTransfer::reference_vertex_count)
      .def_property_readonly("component_count", &DeformationTransfer::component_count)
      .def_property_readonly("system_size", &DeformationTransfer::system_size)
      .def_property_readonly("factor_nonzeros", &DeformationTransfer::factor_nonzeros)
      .def_property_readonly("triangle_correspondence",
                             [](const DeformationTransfer& self) {
                               return self.triangle_correspondence();
                             })
      .def_property_readonly("anchors",
                             [](const DeformationTransfer& self) { return self.anchors(); },
                             "Source vertices held at rest (far from the covered region).")
      .def("__repr__", [](const DeformationTransfer& self) {
        return "DeformationTransfer(vertex_count=" + std::to_string(self.vertex_count()) +
               ", face_count=" + std::to_string(self.face_count()) + ")";
      });

  py::class_<ContactAwareTransfer> ca(m, "ContactAwareTransfer", doc::contact_aware_transfer);
  ca.def(py::init([](const py::handle& source_V, const py::handle& source_F,
                     const py::handle& reference_neutral, const py::handle& reference_F,
                     const py::object& openings, const py::object& contact_shapes,
                     double virtual_weight, double contact_weight, double laplacian_weight,
                     double contact_distance, double min_separation,
                     double min_virtual_quality, const py::object& correspondence,
                     double falloff_band, bool bridge_openings) {
           const VerticesView s = as_vertices(source_V, "source_V");
           const RowMatrixXi f = as_faces(source_F, "source_F");
           const VerticesView r = as_vertices(reference_neutral, "reference_neutral");
           const RowMatrixXi rf = as_faces(reference_F, "reference_F");
           ContactAwareOptions options;
           if (!openings.is_none()) {
             std::vector<std::vector<int>> loops;
             size_t i = 0;
             for (const py::handle& loop : openings) {
               loops.push_back(as_index_vector(loop, ("openings[" + std::to_string(i++) + "]").c_str()));
             }
             options.openings = std::move(loops);
           }
           options.virtual_weight = virtual_weight;
           options.contact_weight = contact_weight;
           options.laplacian_weight = laplacian_weight;
           options.contact_distance = contact_distance;
           options.min_separation = min_separation;
           options.min_virtual_quality = min_virtual_quality;
           options.falloff_band = falloff_band;
           options.bridge_openings = bridge_openings;
           const Correspondence* through = as_correspondence(correspondence);
           Index count = 0;
           std::optional<VerticesView> shapes;
           if (!contact_shapes.is_none()) shapes.emplace(as_vertex_stack(contact_shapes, "contact_shapes", count));
           const RowMatrixXd none(0, 3);
           const VerticesRef contact = shapes ? VerticesRef(shapes->map) : VerticesRef(none);
           py::gil_scoped_release release;
           if (through != nullptr) {
             return std::make_unique<ContactAwareTransfer>(s.map, f, r.map, rf, contact, count,
                                                           *through, options);
           }
           return std::make_unique<ContactAwareTransfer>(s.map, f, r.map, rf, contact, count,
                                                         options);
         }),
         py::arg("source_V"), py::arg("source_F"), py::arg("reference_neutral"),
         py::arg("reference_F"), py::arg("openings") = py::none(),
         py::arg("contact_shapes") = py::none(), py::arg("virtual_weight") = 1.0,
         py::arg("contact_weight") = 10.0, py::arg("laplacian_weight") = 0.1,
         py::arg("contact_distance") = 0.0, py::arg("min_separation") = 0.0,
         py::arg("min_virtual_quality") = 0.01, py::arg("correspondence") = py::none(),
         py::arg("falloff_band") = 0.0, py::arg("bridge_openings") = true);
  bind_transfer_methods<ContactAwareTransfer>(ca, doc::method_transfer, doc::method_transfer_many);
  ca.def_property_readonly("openings",
                           [](const ContactAwareTransfer& self) { return loops_to_python(self.openings()); })
      .def_property_readonly("virtual_faces",
                             [](const ContactAwareTransfer& self) { return Faces(self.virtual_faces()); })
      .def_property_readonly("contacts",
                             [](const ContactAwareTransfer& self) { return contacts_to_python(self.contacts()); })
      .def_property_readonly("bridged_faces",
                             [](const ContactAwareTransfer& self) { return self.bridged_faces(); },
                             "Source triangles bridging a reference opening the source has closed "
                             "over (they take the reference's virtual triangles' gradients).")
      .def_property_readonly("closed_openings",
                             [](const ContactAwareTransfer& self) {
                               return loops_to_python(self.closed_openings());
                             },
                             "The reference's openings (reference vertex loops) the source lacks.")
      .def_property_readonly("virtual_weight",
                             [](const ContactAwareTransfer& self) { return self.options().virtual_weight; })
      .def_property_readonly("contact_weight",
                             [](const ContactAwareTransfer& self) { return self.options().contact_weight; })
      .def_property_readonly("laplacian_weight",
                             [](const ContactAwareTransfer& self) { return self.options().laplacian_weight; })
      .def_property_readonly("anchors",
                             [](const ContactAwareTransfer& self) { return self.anchors(); },
                             "Source vertices held at rest (far from the covered region).")
      .def_property_readonly("component_count", &ContactAwareTransfer::component_count)
      .def_property_readonly("system_size", &ContactAwareTransfer::system_size)
      .def_property_readonly("factor_nonzeros", &ContactAwareTransfer::factor_nonzeros)
      .def("__repr__", [](const ContactAwareTransfer& self) {
        return "ContactAwareTransfer(vertex_count=" + std::to_string(self.vertex_count()) +
               ", openings=" + std::to_string(self.openings().size()) +
               ", virtual_faces=" + std::to_string(self.virtual_faces().rows()) +
               ", contacts=" + std::to_string(self.contacts().size()) + ")";
      });

  m.def(
      "boundary_loops",
      [](const py::handle& F, Index vertex_count) {
        return loops_to_python(boundary_loops(as_faces(F, "F"), vertex_count));
      },
      py::arg("F"), py::arg("vertex_count"), doc::boundary_loops);
  m.def(
      "distance_to_covered",
      [](const py::handle& V, const py::handle& F, const py::handle& covered) {
        const VerticesView v = as_vertices(V, "V");
        const RowMatrixXi f = as_faces(F, "F");
        const std::vector<std::uint8_t> mask = as_flag_vector(covered, "covered");
        py::gil_scoped_release release;
        return distance_to_covered(v.map, f, mask);
      },
      py::arg("V"), py::arg("F"), py::arg("covered"), doc::distance_to_covered);
  m.def(
      "coverage_falloff",
      [](const py::handle& V, const py::handle& F, const py::handle& covered, double band) {
        const VerticesView v = as_vertices(V, "V");
        const RowMatrixXi f = as_faces(F, "F");
        const std::vector<std::uint8_t> mask = as_flag_vector(covered, "covered");
        py::gil_scoped_release release;
        return coverage_falloff(v.map, f, mask, band);
      },
      py::arg("V"), py::arg("F"), py::arg("covered"), py::arg("band"), doc::coverage_falloff);
  m.def(
      "find_openings",
      [](const py::handle& V, const py::handle& F) {
        const VerticesView v = as_vertices(V, "V");
        return loops_to_python(find_openings(v.map, as_faces(F, "F")));
      },
      py::arg("V"), py::arg("F"), doc::find_openings);
  m.def(
      "span_opening",
      [](const py::handle& V, const py::handle& loop) {
        const VerticesView v = as_vertices(V, "V");
        validate_vertices(v.map, "V");
        return span_opening(v.map, as_index_vector(loop, "loop"));
      },
      py::arg("V"), py::arg("loop"), doc::span_opening);
  m.def(
      "find_contacts",
      [](const py::handle& neutral, const py::handle& F, const py::handle& blendshape,
         double contact_distance, double min_separation) {
        const VerticesView n = as_vertices(neutral, "neutral");
        const RowMatrixXi f = as_faces(F, "F");
        const VerticesView b = as_vertices(blendshape, "blendshape");
        Contacts c;
        {
          py::gil_scoped_release release;
          c = find_contacts(n.map, f, b.map, contact_distance, min_separation);
        }
        return contacts_to_python(c);
      },
      py::arg("neutral"), py::arg("F"), py::arg("blendshape"), py::arg("contact_distance") = 0.0,
      py::arg("min_separation") = 0.0, doc::find_contacts);
  m.def(
      "contact_pair_counts",
      [](const py::handle& neutral, const py::handle& F, const py::handle& targets, double close, double apart,
         int threads) {
        const VerticesView n = as_vertices(neutral, "neutral");
        const RowMatrixXi f = as_faces(F, "F");
        Index count = 0;
        const VerticesView t = as_vertex_stack(targets, "targets", count);
        std::vector<Index> counts;
        {
          py::gil_scoped_release release;
          counts = contact_pair_counts(n.map, f, t.map, count, close, apart, threads);
        }
        py::array_t<std::int64_t> out(static_cast<py::ssize_t>(counts.size()));
        std::copy(counts.begin(), counts.end(), out.mutable_data());
        return out;
      },
      py::arg("neutral"), py::arg("F"), py::arg("targets"), py::arg("close"), py::arg("apart"),
      py::arg("threads") = 0, doc::contact_pair_counts);
  m.def(
      "contact_gaps",
      [](const py::handle& V, const py::handle& F, const py::handle& vertex,
         const py::handle& face, const Eigen::MatrixXd& barycentric) {
        const VerticesView v = as_vertices(V, "V");
        Contacts c;
        c.vertex = as_index_vector(vertex, "vertex");
        c.face = as_index_vector(face, "face");
        if (c.face.size() != c.vertex.size() || barycentric.rows() != static_cast<Index>(c.vertex.size()) ||
            barycentric.cols() != 3) {
          throw std::invalid_argument("vertex, face and barycentric must describe the same "
                                      "number of contacts (barycentric (k, 3))");
        }
        for (Index i = 0; i < barycentric.rows(); ++i) c.barycentric.push_back(barycentric.row(i).transpose());
        c.distance.assign(c.vertex.size(), 0.0);
        return contact_gaps(v.map, as_faces(F, "F"), c);
      },
      py::arg("V"), py::arg("F"), py::arg("vertex"), py::arg("face"), py::arg("barycentric"),
      doc::contact_gaps);
}

}  // namespace blendcore::python
