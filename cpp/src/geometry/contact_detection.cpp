#include "blendcore/geometry/contact_detection.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

#include "blendcore/geometry/closest_point.hpp"
#include "blendcore/io/validation.hpp"

namespace blendcore {

double mean_edge_length(const VerticesRef& V, const FacesRef& F) {
  double total = 0.0;
  for (Index f = 0; f < F.rows(); ++f) {
    for (int k = 0; k < 3; ++k) total += (V.row(F(f, k)) - V.row(F(f, (k + 1) % 3))).norm();
  }
  return F.rows() > 0 ? total / static_cast<double>(3 * F.rows()) : 0.0;
}

namespace {
void validate_distance(double value, const char* name) {
  if (!std::isfinite(value) || value < 0.0) {
    std::ostringstream out;
    out << name << " must be finite and >= 0 (0: the default), got " << value;
    throw std::invalid_argument(out.str());
  }
}
}  // namespace

Contacts find_contacts(const VerticesRef& neutral, const FacesRef& F, const VerticesRef& blendshape,
                       double contact_distance, double min_separation) {
  validate_mesh(neutral, F, "neutral", "F");
  validate_vertices(blendshape, "blendshape");
  if (blendshape.rows() != neutral.rows()) {
    throw std::invalid_argument("blendshape must have the neutral's shape " +
                                shape_string(neutral.rows(), 3) + ", got " +
                                shape_string(blendshape.rows(), blendshape.cols()));
  }
  validate_distance(contact_distance, "contact_distance");
  validate_distance(min_separation, "min_separation");
  const double ell = mean_edge_length(neutral, F);
  if (contact_distance == 0.0) contact_distance = 0.1 * ell;
  if (min_separation == 0.0) min_separation = 0.5 * ell;

  const Index n = neutral.rows();
  const Index m = F.rows();
  // Hash every triangle into the cells (of about one mean edge on the blendshape) that its
  // bounding box, grown by contact_distance, overlaps; a vertex then only meets the few
  // triangles listed in its own cell.
  const double cell = std::max(mean_edge_length(blendshape, F), contact_distance) + 1e-300;
  auto coordinate = [cell](double x) { return static_cast<long long>(std::floor(x / cell)); };
  auto key = [](long long x, long long y, long long z) {
    return (x * 73856093LL) ^ (y * 19349663LL) ^ (z * 83492791LL);
  };
  std::unordered_map<long long, std::vector<int>> grid;
  for (Index t = 0; t < m; ++t) {
    Eigen::RowVector3d lo = blendshape.row(F(t, 0)), hi = lo;
    for (int k = 1; k < 3; ++k) {
      lo = lo.cwiseMin(blendshape.row(F(t, k)));
      hi = hi.cwiseMax(blendshape.row(F(t, k)));
    }
    lo.array() -= contact_distance;
    hi.array() += contact_distance;
    for (long long x = coordinate(lo(0)); x <= coordinate(hi(0)); ++x) {
      for (long long y = coordinate(lo(1)); y <= coordinate(hi(1)); ++y) {
        for (long long z = coordinate(lo(2)); z <= coordinate(hi(2)); ++z) {
          grid[key(x, y, z)].push_back(static_cast<int>(t));
        }
      }
    }
  }

  Contacts out;
  for (Index i = 0; i < n; ++i) {
    const Eigen::RowVector3d p = blendshape.row(i);
    auto it = grid.find(key(coordinate(p(0)), coordinate(p(1)), coordinate(p(2))));
    if (it == grid.end()) continue;
    double best = contact_distance;
    int best_face = -1;
    Eigen::Vector3d best_beta;
    for (int t : it->second) {  // hash collisions only add candidates, never lose one
      if (F(t, 0) == i || F(t, 1) == i || F(t, 2) == i) continue;
      const SurfacePoint q = closest_point_on_triangle(
          p.transpose(), blendshape.row(F(t, 0)).transpose(), blendshape.row(F(t, 1)).transpose(),
          blendshape.row(F(t, 2)).transpose());
      const double d = std::sqrt(q.squared_distance);
      if (d > best) continue;
      const Eigen::RowVector3d on_neutral = q.barycentric(0) * neutral.row(F(t, 0)) +
                                            q.barycentric(1) * neutral.row(F(t, 1)) +
                                            q.barycentric(2) * neutral.row(F(t, 2));
      if ((neutral.row(i) - on_neutral).norm() < min_separation) continue;
      best = d;
      best_face = t;
      best_beta = q.barycentric;
    }
    if (best_face >= 0) {
      out.vertex.push_back(static_cast<int>(i));
      out.face.push_back(best_face);
      out.barycentric.push_back(best_beta);
      out.distance.push_back(best);
    }
  }
  return out;
}

Eigen::VectorXd contact_gaps(const VerticesRef& V, const FacesRef& F, const Contacts& contacts) {
  validate_vertices(V, "V");
  validate_faces(F, V.rows(), "F");
  Eigen::VectorXd gaps(static_cast<Index>(contacts.size()));
  for (size_t c = 0; c < contacts.size(); ++c) {
    const int i = contacts.vertex[c], t = contacts.face[c];
    if (i < 0 || i >= V.rows() || t < 0 || t >= F.rows()) {
      throw std::invalid_argument("contacts refer to vertex " + std::to_string(i) +
                                  " / triangle " + std::to_string(t) + ", out of range for V, F");
    }
    const Eigen::Vector3d& b = contacts.barycentric[c];
    const Eigen::RowVector3d p =
        b(0) * V.row(F(t, 0)) + b(1) * V.row(F(t, 1)) + b(2) * V.row(F(t, 2));
    gaps(static_cast<Index>(c)) = (V.row(i) - p).norm();
  }
  return gaps;
}

}  // namespace blendcore
