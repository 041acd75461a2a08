// Extrapolation along aligned ICP steps (see the header).
#include "correspondence/step_extrapolation.hpp"

#include <algorithm>
#include <cmath>

namespace blendcore::detail {

StepExtrapolation::StepExtrapolation(double min_cosine, double max_factor)
    : min_cosine_(min_cosine), max_factor_(std::max(max_factor, 0.0)) {}

double StepExtrapolation::factor(const Vertices& step) {
  double out = 0.0;
  if (has_last_ && last_.rows() == step.rows() && max_factor_ > 0.0) {
    const double now = step.squaredNorm();
    const double before = last_.squaredNorm();
    if (now > 0.0 && before > 0.0) {
      const double cosine = (step.array() * last_.array()).sum() / std::sqrt(now * before);
      const double ratio = std::sqrt(now / before);
      if (cosine >= min_cosine_ && ratio < 1.0) out = std::min(ratio / (1.0 - ratio), max_factor_);
    }
  }
  last_ = step;
  has_last_ = true;
  return out;
}

}  // namespace blendcore::detail
