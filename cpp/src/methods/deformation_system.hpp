// Internal: the sparse least-squares machinery shared by DeformationTransfer and
// ContactAwareTransfer (Sumner & Popović 2004, Saito 2013).
//
// Unknowns are the n source vertices followed by one "fourth vertex" per triangle term
// (Sumner & Popović's normal-offset vertex, free in the deformed mesh). Every energy term is a
// set of weighted rows whose target is a 3-vector (one column per axis), so the three axes
// share one normal matrix M = Aᵀ D² A: it is factorized once (CholeskySolver) and every
// blendshape, every axis, is a column of one multi-column right-hand side.
//
// M is singular along translations of each connected component (all terms see only
// differences of positions). One vertex per component is pinned at 0 (its row and column are
// removed, which makes M positive definite) and the caller shifts each component afterwards
// (shift_components), which changes no residual. Vertices can also be fixed (fix_vertices:
// used where a correspondence leaves the source uncovered, so that far vertices stay exactly
// where they are): they leave the system like the pinned ones, their known positions move to
// the right-hand side (Dirichlet conditions), and a component holding one is determined by it:
// it is not pinned and not shifted.
#pragma once

#include <algorithm>
#include <cstdint>
#include <memory>
#include <vector>

#include "blendcore/linalg/cholesky_solver.hpp"
#include "blendcore/types.hpp"

namespace blendcore::detail {

/// Sumner & Popović's frame of triangle (a, b, c): columns b − a, c − a and the normal offset
/// (b − a) × (c − a) / sqrt(|(b − a) × (c − a)|). A collapsed triangle gets a zero third column.
Eigen::Matrix3d triangle_frame(const Eigen::RowVector3d& a, const Eigen::RowVector3d& b,
                               const Eigen::RowVector3d& c);

/// Double area over longest edge squared: 0 for a degenerate triangle, sqrt(3)/2 equilateral.
double triangle_quality(const Eigen::RowVector3d& a, const Eigen::RowVector3d& b,
                        const Eigen::RowVector3d& c);

/// Deformation gradient Q = Ṽ V⁻¹ of triangle f from (V_rest, V_inverse) to deformed V.
Eigen::Matrix3d deformation_gradient(const Eigen::Matrix3d& rest_inverse, const VerticesRef& V,
                                     const Eigen::RowVector3i& f);

class DeformationSystem {
 public:
  /// vertex_count n: the source's vertices (unknowns 0..n-1).
  explicit DeformationSystem(Index vertex_count);

  /// Appends 3 rows per triangle of F (indices into the source vertices) measuring
  /// T_f − Q_f in the Frobenius norm, T_f = [x2−x1, x3−x1, x4−x1] S_f⁻¹ with S_f the frame of
  /// the triangle on the rest (source) positions, and one new fourth-vertex unknown each.
  /// Returns the first row; row 3f + b holds column b of Q_f as its target.
  Index add_triangles(const VerticesRef& rest, const Faces& F, double weight);

  /// Appends `row_count` rows; entries are (local row, vertex, coefficient). Returns the first
  /// row.
  Index add_rows(Index row_count, const std::vector<Eigen::Triplet<double>>& entries,
                 double weight);

  /// Holds `vertices` (source vertex indices, increasing) at positions given to solve(). Call
  /// before finalize(). Components holding a fixed vertex are not pinned (see above).
  void fix_vertices(const std::vector<int>& vertices);

  /// Builds M, pins one vertex per connected component (components are joined by every row)
  /// and factorizes. No rows may be added afterwards.
  void finalize();

  /// Least-squares vertex positions for targets (rows by 3k: blendshape k in columns 3k..3k+2),
  /// with each component's pinned vertex at 0 and the fixed vertices at `fixed` (one row per
  /// fixed vertex, in fix_vertices' order, 3k columns; empty when none are fixed). Returns
  /// n by 3k. Row-major throughout: the sparse Aᵀ D² product then reads and writes whole rows,
  /// and the solve takes row panels.
  RowMatrixXd solve(const RowMatrixXd& targets, const RowMatrixXd& fixed = RowMatrixXd()) const;
  const std::vector<int>& fixed_vertices() const { return fixed_; }

  Index row_count() const { return rows_; }
  Index vertex_count() const { return n_; }
  /// Connected component of every vertex (vertices in no row are components of their own).
  const std::vector<int>& component() const { return component_; }
  int component_count() const { return component_count_; }
  /// 1 for the components that hold a fixed vertex (absolute positions, not to be shifted).
  const std::vector<std::uint8_t>& component_anchored() const { return component_anchored_; }
  Index factor_nonzeros() const { return solver_->factor_nonzeros(); }
  const SparseMatrix& normal_matrix() const { return normal_; }

 private:
  Index n_;
  Index unknowns_;
  Index rows_ = 0;
  std::vector<Eigen::Triplet<double>> entries_;  // (row, unknown, weighted coefficient)
  std::vector<double> row_weight_;               // sqrt(weight) per row
  // Aᵀ D², unknowns by rows. Row-major: applied to a row-major n by 3k block of targets, each
  // output row is a sum of contiguous target rows (column-major made a batch of 53 shapes
  // 2.5x slower per shape than one).
  Eigen::SparseMatrix<double, Eigen::RowMajor> weighted_transpose_;
  SparseMatrix normal_;                          // reduced Aᵀ D² A
  std::vector<Index> reduced_;                   // unknown -> reduced index or -1 (pinned)
  std::vector<int> component_;
  std::vector<int> fixed_;                         // fixed vertices, increasing
  SparseMatrix coupling_;                          // reduced unknowns by fixed: M's block
  std::vector<std::uint8_t> component_anchored_;   // per component: holds a fixed vertex
  int component_count_ = 0;
  std::unique_ptr<CholeskySolver> solver_;
};

/// Checks a stack of shape_count blendshapes of `rows_per_shape` vertices each,
/// (shape_count·rows_per_shape) by 3 and finite; throws std::invalid_argument naming `name`.
/// shape_count 0 with no rows is an empty batch.
void validate_reference_stack(const VerticesRef& references, Index shape_count,
                              Index rows_per_shape, const char* name);

/// Shifts every connected component of X (n by 3) so that the mean displacement of the
/// centroids of its triangles, X − rest, equals the mean of `target` over the same triangles
/// (target: one 3-vector per triangle of F). Components without triangles get the mean
/// target over all triangles. This fixes the translation the gradient terms leave free.
/// Components flagged in `anchored` (if not null) already have absolute positions: unchanged.
void shift_components(Eigen::Ref<RowMatrixXd> X, const VerticesRef& rest, const Faces& F,
                      const Eigen::MatrixXd& target, const std::vector<int>& component,
                      int component_count,
                      const std::vector<std::uint8_t>* anchored = nullptr);

/// The real-triangle targets of one blendshape r (reference topology, n_r by 3) for the source
/// triangles: rows 3j..3j+2, columns 3k..3k+2 of `targets` get Q_c(j)ᵀ, the deformation gradient
/// from the reference neutral to r of the reference triangle c(j) = triangle_map[j] (the
/// identity where c(j) < 0: that triangle keeps its shape), and row j of `shift` (resized to
/// m by 3) the displacement of c(j)'s centroid (0 where c(j) < 0), for shift_components.
/// reference_inverse: the neutral's rest frames inverted, one per reference triangle.
void fill_triangle_targets(const std::vector<Eigen::Matrix3d>& reference_inverse,
                           const VerticesRef& neutral, const Faces& reference_F,
                           const VerticesRef& r, const std::vector<int>& triangle_map, Index k,
                           RowMatrixXd& targets, Eigen::MatrixXd& shift);

/// Shapes solved together: 4 blendshapes are 12 columns, one panel of the blocked solve, and
/// keep the 3m by 3k target block in cache (all 53 ICT shapes at once made a 70 MB block and
/// were slower per shape than one at a time). Results do not depend on the chunking.
inline constexpr Index kShapesPerSolve = 4;

/// Splits a validated stack of shape_count blendshapes (rows_per_shape rows each) into chunks
/// of at most kShapesPerSolve, calls transfer_chunk(chunk, count) on each (returning
/// count·rows_per_result rows) and stacks the results.
template <typename TransferChunk>
Vertices transfer_in_chunks(const VerticesRef& references, Index shape_count,
                            Index rows_per_shape, Index rows_per_result,
                            TransferChunk&& transfer_chunk) {
  Vertices out(rows_per_result * shape_count, 3);
  for (Index first = 0; first < shape_count; first += kShapesPerSolve) {
    const Index count = std::min(kShapesPerSolve, shape_count - first);
    out.middleRows(first * rows_per_result, count * rows_per_result) = transfer_chunk(
        references.middleRows(first * rows_per_shape, count * rows_per_shape), count);
  }
  return out;
}

}  // namespace blendcore::detail
