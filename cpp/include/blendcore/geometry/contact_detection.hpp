// blendcore/geometry/contact_detection.hpp — where a blendshape makes the surface touch itself
// (closed eyelids, pressed lips), found from the blendshape and its neutral.
//
// A contact is a vertex i and a point p on a triangle t (barycentric β) such that the
// blendshape brings them within `contact_distance` although they are at least
// `min_separation` apart on the neutral (so neighbours that are merely close are not contacts).
// Triangles that contain i are skipped. Each vertex keeps its closest contact. Distances are in
// the mesh's units; 0 means the default, a fraction of the neutral's mean edge length ℓ:
// contact_distance = 0.1 ℓ, min_separation = 0.5 ℓ.
#pragma once

#include <vector>

#include "blendcore/types.hpp"

namespace blendcore {

struct Contacts {
  std::vector<int> vertex;                    ///< the touching vertex i
  std::vector<int> face;                      ///< the triangle t it touches
  std::vector<Eigen::Vector3d> barycentric;   ///< β of the contact point on t
  std::vector<double> distance;               ///< |r_i − p| on the blendshape
  size_t size() const { return vertex.size(); }
};

/// Mean edge length of the triangle mesh (V, F) (each triangle's three edges averaged).
double mean_edge_length(const VerticesRef& V, const FacesRef& F);

/// Contacts of `blendshape` (n by 3, same vertex order as `neutral`) on the mesh (neutral, F).
Contacts find_contacts(const VerticesRef& neutral, const FacesRef& F, const VerticesRef& blendshape,
                       double contact_distance = 0.0, double min_separation = 0.0);

/// |V_i − Σ β_k V(F(t, k))| for every contact: the gap that a result leaves where the
/// blendshape touched. Returns one distance per contact.
Eigen::VectorXd contact_gaps(const VerticesRef& V, const FacesRef& F, const Contacts& contacts);

}  // namespace blendcore
