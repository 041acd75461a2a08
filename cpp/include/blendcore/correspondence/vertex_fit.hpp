// blendcore/correspondence/vertex_fit.hpp — the fine stage of the non-rigid fit: every
// reference vertex moves on its own, held together by a membrane on the displacement from a
// rest shape (the deformation graph's result), with the stiffness annealed from high to low
// (the stiffness schedule of Amberg, Romdhani & Vetter, "Optimal Step Nonrigid ICP
// Algorithms for Surface Registration", CVPR 2007, on per-vertex translations).
//
// Energy per step (reference units):
//   E(x) = Σ_i ω_i |x_i − c_i|² / Σ ω
//        + μ · Σ_(i,j) |(x_i − x_j) − (r_i − r_j)|² / #edges          (r: the rest shape)
//        + λ_landmark · Σ_l |x_l − p_l|² / #landmarks
// With isotropic weights the three coordinates share one n by n matrix
//   diag(ω / Σω + landmarks) + μ / #edges · L     (L the graph Laplacian of the mesh edges),
// whose pattern never changes: SimplicialLDLT analyses it once, and every step refactorizes
// and solves three right-hand sides.
#pragma once

#include <Eigen/SparseCholesky>

#include <vector>

#include "blendcore/types.hpp"

namespace blendcore {

class VertexFitSolver {
 public:
  /// rest  n by 3 (the rest shape r, also the start), F  the mesh's triangles.
  VertexFitSolver(const VerticesRef& rest, const FacesRef& F);

  /// One step: targets (n by 3), weights (n, ≥ 0), stiffness μ > 0, landmarks (vertex
  /// indices, k by 3 positions, weight). Updates and returns the positions.
  const Vertices& step(const Vertices& targets, const std::vector<double>& weights, double stiffness,
                       const std::vector<int>& landmark_vertices, const Vertices& landmark_positions,
                       double landmark_weight);

  const Vertices& positions() const { return X_; }

 private:
  Vertices rest_;
  Vertices X_;
  SparseMatrix laplacian_;       // L (n by n), fixed
  Vertices laplacian_rest_;      // L r
  std::vector<Index> diagonal_;  // value index of (i, i) in laplacian_'s storage
  Eigen::SimplicialLDLT<SparseMatrix> solver_;
  bool analysed_ = false;
};

}  // namespace blendcore
