// blendcore/transfer/transfer_error.hpp — the paper's evaluation metric, Eq. 8:
//     e = e_distribution + λ · e_gradient
//
// Normalization (the paper divides by M, the number of vertices; so do we, for both terms,
// which makes e the objective of Eq. 1 divided by n):
//   e_distribution = (1/n_o) Σ_k Σ_axis (sort(o)_k,axis − G⁻¹_r,axis((k + 0.5)/n_o))²
//       the mean squared distance between the per-axis sorted coordinates of the output and
//       the reference; with equal counts G⁻¹_r((k + 0.5)/n) is simply sort(r)_k (see
//       cdf_table.hpp for the quantile convention when the counts differ).
//   e_gradient = (1/n) Σ_f w_f ‖∇o|_f − ∇s|_f‖²_F = (1/n) ‖W^{1/2} D (o − s)‖²_F
//       with D the source mesh's gradient operator and w_f = 1 (uniform) or A_f (area).
// e_distribution has units of length²; e_gradient is dimensionless for uniform weighting
// (and length² for area weighting), which is why λ has units (gradient_operator.hpp).
#pragma once

#include "blendcore/transfer/gradient_operator.hpp"
#include "blendcore/types.hpp"

namespace blendcore {

struct TransferError {
  double total;         ///< e = distribution + λ · gradient
  double distribution;  ///< e_distribution
  double gradient;      ///< e_gradient
};

/// The distribution term alone: output_V (n_o by 3) against reference_V (n_r by 3).
double distribution_error(const VerticesRef& output_V, const VerticesRef& reference_V);

/// Eq. 8 for an output o of the source mesh (source_V, F) and the reference blendshape.
/// output_V and source_V are n by 3 on the triangles F; reference_V is n_r by 3.
TransferError transfer_error(const VerticesRef& output_V, const VerticesRef& reference_V,
                             const VerticesRef& source_V, const FacesRef& F, double lam = 1.0,
                             GradientWeighting weighting = GradientWeighting::uniform);

}  // namespace blendcore
