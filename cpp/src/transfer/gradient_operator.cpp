#include "blendcore/transfer/gradient_operator.hpp"

#include <stdexcept>
#include <vector>

#include "blendcore/io/validation.hpp"
#include "geometry/hat_gradients.hpp"

namespace blendcore {

SparseMatrix gradient_operator(const VerticesRef& V, const FacesRef& F) {
  validate_mesh(V, F, "V", "F");
  const Index m = F.rows();
  const auto gradients = detail::hat_gradients(V, F);
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(static_cast<size_t>(9 * m));
  for (Index f = 0; f < m; ++f) {
    const Eigen::Matrix3d& hat = gradients[static_cast<size_t>(f)].hat;
    for (int axis = 0; axis < 3; ++axis) {
      for (int corner = 0; corner < 3; ++corner) {
        triplets.emplace_back(static_cast<int>(axis * m + f), F(f, corner), hat(corner, axis));
      }
    }
  }
  SparseMatrix G(3 * m, V.rows());
  G.setFromTriplets(triplets.begin(), triplets.end());
  return G;
}

Eigen::VectorXd face_areas(const VerticesRef& V, const FacesRef& F) {
  validate_mesh(V, F, "V", "F");
  const auto gradients = detail::hat_gradients(V, F);
  Eigen::VectorXd areas(F.rows());
  for (Index f = 0; f < F.rows(); ++f) areas(f) = gradients[static_cast<size_t>(f)].area;
  return areas;
}

GradientWeighting parse_gradient_weighting(const std::string& weighting) {
  if (weighting == "uniform") return GradientWeighting::uniform;
  if (weighting == "area") return GradientWeighting::area;
  throw std::invalid_argument("weighting must be \"uniform\" or \"area\", got \"" + weighting +
                              "\"");
}

const char* to_string(GradientWeighting weighting) {
  return weighting == GradientWeighting::area ? "area" : "uniform";
}

SparseMatrix gradient_energy(const VerticesRef& V, const FacesRef& F,
                             GradientWeighting weighting) {
  validate_mesh(V, F, "V", "F");
  const auto gradients = detail::hat_gradients(V, F);
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(static_cast<size_t>(9 * F.rows()));
  for (Index f = 0; f < F.rows(); ++f) {
    const detail::FaceGradients& g = gradients[static_cast<size_t>(f)];
    const double w = weighting == GradientWeighting::area ? g.area : 1.0;
    // Local stiffness: K_jl = w ∇φ_j · ∇φ_l (summed over the three rows of Dx, Dy, Dz).
    const Eigen::Matrix3d local = w * g.hat * g.hat.transpose();
    for (int j = 0; j < 3; ++j) {
      for (int l = 0; l < 3; ++l) triplets.emplace_back(F(f, j), F(f, l), local(j, l));
    }
  }
  SparseMatrix K(V.rows(), V.rows());
  K.setFromTriplets(triplets.begin(), triplets.end());
  return K;
}

}  // namespace blendcore
