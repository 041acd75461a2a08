// blendcore/methods/example_based_cloning.hpp — Pyun et al. 2003, "An example-based approach for
// facial expression cloning", as a transfer object built once per key-shape set.
//
// Inputs: the source neutral s with k key shapes S_1..S_k sculpted for it, and the reference
// neutral n with the matching reference key shapes K_1..K_k (key j of the source is the
// artist's version of key j of the reference). A reference blendshape r is
//  1. parametrized by the reference keys: α = argmin_α ‖Σ_j α_j (K_j − n) − (r − n)‖²,
//     the least-squares coordinates of its displacement in the key displacements
//     (a column-pivoting Householder QR of the 3n_r by k key matrix, computed once);
//  2. rebuilt on the source with the same weights: o = s + Σ_j α_j (S_j − s).
// Pyun et al. place each key at a point of a parameter space and blend the target keys with
// cardinal basis functions (a linear part fitted by least squares plus an RBF correction) so
// that key j gets weight 1 at its own point and 0 at the others. With the keys' own
// displacement coordinates as parameters — key j at the unit vector e_j, the neutral at 0 —
// the linear part already interpolates every key exactly, the RBF correction is zero, and
// the cardinal weights are α itself: this class computes exactly those weights.
//
// Consequences: reproducing reference key j returns S_j (to solver precision); the
// neutral returns s; r outside the span of the keys is replaced by its projection onto it.
// The two meshes need no common topology (only the keys must match one to one).
// Immutable after construction; const members are safe to call from several threads.
#pragma once

#include <memory>
#include <vector>

#include "blendcore/types.hpp"

namespace blendcore {

class ExampleBasedCloning {
 public:
  /// source_neutral  n by 3, source_F  m by 3 (validated; kept for face_count);
  /// source_keys  (k·n) by 3, the k source key shapes stacked;
  /// reference_neutral  n_r by 3; reference_keys  (k·n_r) by 3; key_count  k >= 1.
  /// Throws std::invalid_argument naming the argument for bad shapes or values, and if the
  /// reference key displacements are linearly dependent (a key equal to the neutral, or a
  /// combination of others), which would leave the weights undetermined.
  ExampleBasedCloning(const VerticesRef& source_neutral, const FacesRef& source_F,
                      const VerticesRef& source_keys, const VerticesRef& reference_neutral,
                      const VerticesRef& reference_keys, Index key_count);
  ~ExampleBasedCloning();
  ExampleBasedCloning(ExampleBasedCloning&&) noexcept;
  ExampleBasedCloning& operator=(ExampleBasedCloning&&) noexcept;
  ExampleBasedCloning(const ExampleBasedCloning&) = delete;
  ExampleBasedCloning& operator=(const ExampleBasedCloning&) = delete;

  /// One reference blendshape, n_r by 3 → o, n by 3.
  Vertices transfer(const VerticesRef& reference_V) const;
  /// shape_count blendshapes stacked, (shape_count·n_r) by 3 → (shape_count·n) by 3, in one
  /// multi-column least-squares solve. An empty batch gives an empty result.
  Vertices transfer_many(const VerticesRef& references, Index shape_count) const;
  /// The same for a list of blendshapes (each n_r by 3).
  std::vector<Vertices> transfer_many(const std::vector<Eigen::MatrixXd>& references) const;

  /// The key weights α of step 1 for shape_count stacked blendshapes: k by shape_count.
  Eigen::MatrixXd weights(const VerticesRef& references, Index shape_count = 1) const;

  Index vertex_count() const;
  Index face_count() const;
  Index reference_vertex_count() const;
  Index key_count() const;
  const Vertices& source_vertices() const;

 private:
  struct Impl;
  std::unique_ptr<const Impl> impl_;
};

}  // namespace blendcore
