#include "blendcore/transfer/transfer_error.hpp"

#include <stdexcept>

#include "blendcore/transfer/cdf_table.hpp"
#include "blendcore/io/validation.hpp"
#include "geometry/hat_gradients.hpp"

namespace blendcore {

double distribution_error(const VerticesRef& output_V, const VerticesRef& reference_V) {
  validate_vertices(output_V, "output_V");
  validate_vertices(reference_V, "reference_V");
  const CdfTable output(output_V);
  const CdfTable reference(reference_V);
  const Index n = output.size();
  double sum = 0.0;
  for (Index k = 0; k < n; ++k) {
    for (int axis = 0; axis < 3; ++axis) {
      const double d = output.sorted()(k, axis) -
                       reference.quantile_of_rank(axis, static_cast<double>(k), n);
      sum += d * d;
    }
  }
  return sum / static_cast<double>(n);
}

TransferError transfer_error(const VerticesRef& output_V, const VerticesRef& reference_V,
                             const VerticesRef& source_V, const FacesRef& F, double lam,
                             GradientWeighting weighting) {
  validate_mesh(source_V, F, "source_V", "F");
  validate_vertices(output_V, "output_V");
  validate_lambda(lam, "lam");
  if (output_V.rows() != source_V.rows()) {
    throw std::invalid_argument("output_V must have the source's shape " +
                                shape_string(source_V.rows(), 3) + ", got " +
                                shape_string(output_V.rows(), output_V.cols()));
  }
  TransferError e{};
  e.distribution = distribution_error(output_V, reference_V);
  // ‖W^{1/2} D (o − s)‖² face by face: the gradient of the displacement on each face.
  const auto gradients = detail::hat_gradients(source_V, F);
  double sum = 0.0;
  for (Index f = 0; f < F.rows(); ++f) {
    const detail::FaceGradients& g = gradients[static_cast<size_t>(f)];
    Eigen::Matrix3d displacement;  // row j: o − s at corner j
    for (int j = 0; j < 3; ++j) {
      displacement.row(j) = output_V.row(F(f, j)) - source_V.row(F(f, j));
    }
    // (∇ of each coordinate of the displacement) = hatᵀ · displacement, 3 by 3.
    const double w = weighting == GradientWeighting::area ? g.area : 1.0;
    sum += w * (g.hat.transpose() * displacement).squaredNorm();
  }
  e.gradient = sum / static_cast<double>(source_V.rows());
  e.total = e.distribution + lam * e.gradient;
  return e;
}

}  // namespace blendcore
