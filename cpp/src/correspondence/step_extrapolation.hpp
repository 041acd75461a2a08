// correspondence/step_extrapolation.hpp (private) — acceleration of an ICP-style iteration by
// extrapolating along its steps while they keep pointing the same way (the accelerated ICP of
// Besl & McKay, "A Method for Registration of 3-D Shapes", PAMI 1992, section IV.C, here on
// the displacements of a deforming mesh).
//
// Why. Closest-point fitting converges fast along the surface normals and slowly along the
// surface: a smooth, featureless region (a jaw line, a neck) slides into place only as fast as
// the regularizer drags it from the features, a fraction of the remaining way per step, so a
// fixed step budget leaves it where the alignment left it (the jaw of a cropped face 3.4 mm
// forward after the graph stage's 8 steps a level; converged, 1.6 mm). Such a creeping
// iteration makes steps s_k that point the same way and shrink by a nearly constant ratio
// ρ = |s_k| / |s_(k−1)|: a geometric series whose remaining sum is s_k ρ / (1 − ρ).
//
// Rule. With the step s_k (n by 3, the change of the positions in the last step) and the one
// before, s_(k−1): when cos(s_k, s_(k−1)) ≥ min_cosine and ρ < 1, the factor is
// min(ρ / (1 − ρ), max_factor), and the caller moves the state a further factor · s_k (for a
// state that positions depend on linearly, such as a deformation graph's affine maps, the same
// factor applied to the state's own step). Otherwise (the first step, a turn, a growing step)
// it is 0. The next comparison is against s_k, the step the iteration itself made: an
// extrapolation that overshoots is followed by a step back, which turns, and stops it.
// reset() forgets the history (a new annealing level changes the energy). Deterministic.
#pragma once

#include "blendcore/types.hpp"

namespace blendcore::detail {

class StepExtrapolation {
 public:
  /// min_cosine in (0, 1]: how aligned two steps must be; max_factor ≥ 0 (0: never).
  StepExtrapolation(double min_cosine, double max_factor);

  /// The factor for the step just made (see above), and remembers it.
  double factor(const Vertices& step);

  void reset() { has_last_ = false; }

 private:
  double min_cosine_;
  double max_factor_;
  Vertices last_;
  bool has_last_ = false;
};

}  // namespace blendcore::detail
