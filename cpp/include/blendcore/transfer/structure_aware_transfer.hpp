// blendcore/transfer/structure_aware_transfer.hpp — the paper's method (section 3) as a solver
// object built once per source mesh.
//
// For a source mesh s (V, F) and a reference blendshape r the output o solves Eq. 6:
//     (I + λK) o = f + λ K s,      K = Dxᵀ W Dx + Dyᵀ W Dy + Dzᵀ W Dz   (Eq. 7)
// where f is the distribution transfer of s onto r (Eq. 4, see cdf_table.hpp).
//
// Relative mode (beyond the paper): when the reference neutral n is given,
//     f = s + T_r(s) − T_n(s),
// so transferring the neutral itself returns s and only the change from the reference's
// neutral to its blendshape is carried over.
//
// Everything that depends only on the source and λ is computed in the constructor and
// kept: the source's CDF levels, λKs and the LDLᵀ factorization of I + λK (Eigen's
// SimplicialLDLT; AMD ordering, or METIS nested dissection on large meshes, see
// fill_ordering.hpp). A transfer is then table look-ups and one back-substitution;
// transfer_many solves all blendshapes as one multi-column right-hand side. The object is
// immutable after construction: every const member is safe to call from several threads
// at once.
//
// Two paths give the same result (to rounding, ~1e-15 relative; see TransferMethod):
//   * fast (default): each reference axis is radix-sorted (no CDF table is built for it),
//     the look-ups are written straight into row-major panels of up to 4 blendshapes in the
//     factor's order, and each panel is solved in one pass over L per direction. Several
//     panels run on several std::threads (sorting included); a lone panel (one blendshape,
//     the interactive case) on a mesh of 16k+ vertices, and every panel of a large mesh, is
//     worked by all threads together: parallel sorts and row fills, and a solve split along
//     the factor's elimination tree — bit for bit the one-thread result;
//   * reference: the original code path — a CdfTable per reference and Eigen's per-column
//     SimplicialLDLT solve — kept as the correctness reference for every fast path.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "blendcore/linalg/fill_ordering.hpp"
#include "blendcore/transfer/gradient_operator.hpp"
#include "blendcore/types.hpp"

namespace blendcore {

/// Which code path a transfer takes (both compute the same o; see the header comment).
enum class TransferMethod { fast, reference };

/// Per-call options of a transfer.
struct TransferOptions {
  TransferMethod method = TransferMethod::fast;
  /// Threads for the fast path: 0 uses every hardware thread, 1 only the calling thread.
  int threads = 0;
  /// Fast path, tuning only (results are bit for bit the same either way): right-hand-side
  /// panels up to this many bytes are given one per thread; larger ones (large meshes), and
  /// a lone panel, are worked by all threads together. The default, 48 MiB, splits a batch
  /// by panels up to ~500k vertices.
  Index panel_per_thread_bytes = Index(48) << 20;
};

/// "fast" or "reference"; anything else throws std::invalid_argument naming `method`.
TransferMethod parse_transfer_method(const std::string& method);
/// The name parse_transfer_method accepts.
const char* to_string(TransferMethod method);

class StructureAwareTransfer {
 public:
  /// V  n by 3 source vertices; F  m by 3 source triangles; lam  λ > 0 (Eq. 1's weight of
  /// gradient maintenance); ordering  the factorization's fill-reducing ordering
  /// (fill_ordering.hpp; automatic: AMD, or METIS from kMetisMinRows vertices). Throws
  /// std::invalid_argument for bad input (metis included, in a build without METIS) and
  /// NumericalError if the factorization fails.
  StructureAwareTransfer(const VerticesRef& V, const FacesRef& F, double lam = 1.0,
                         GradientWeighting weighting = GradientWeighting::uniform,
                         FillOrdering ordering = FillOrdering::automatic);
  ~StructureAwareTransfer();
  StructureAwareTransfer(StructureAwareTransfer&&) noexcept;
  StructureAwareTransfer& operator=(StructureAwareTransfer&&) noexcept;
  StructureAwareTransfer(const StructureAwareTransfer&) = delete;
  StructureAwareTransfer& operator=(const StructureAwareTransfer&) = delete;

  /// One blendshape: reference_V is n_r by 3 (any n_r >= 1, no correspondence needed).
  /// Returns o, n by 3.
  Vertices transfer(const VerticesRef& reference_V) const;
  /// Relative mode: reference_neutral has the same number of rows as reference_V.
  Vertices transfer(const VerticesRef& reference_V, const VerticesRef& reference_neutral) const;

  /// Many blendshapes at once: `references` stacks shape_count blendshapes of n_r vertices
  /// each, (shape_count·n_r) by 3; returns the outputs stacked the same way,
  /// (shape_count·n) by 3. Equal to calling transfer() for each. An empty batch
  /// (shape_count 0, no rows) gives an empty result.
  Vertices transfer_many(const VerticesRef& references, Index shape_count) const;
  Vertices transfer_many(const VerticesRef& references, Index shape_count,
                         const VerticesRef& reference_neutral) const;
  /// The same for a list of blendshapes (each n_r by 3, all with the same n_r).
  std::vector<Vertices> transfer_many(const std::vector<Eigen::MatrixXd>& references) const;

  /// The four transfers above with explicit options (method, threads); same results.
  Vertices transfer(const VerticesRef& reference_V, const TransferOptions& options) const;
  Vertices transfer(const VerticesRef& reference_V, const VerticesRef& reference_neutral,
                    const TransferOptions& options) const;
  Vertices transfer_many(const VerticesRef& references, Index shape_count,
                         const TransferOptions& options) const;
  Vertices transfer_many(const VerticesRef& references, Index shape_count,
                         const VerticesRef& reference_neutral,
                         const TransferOptions& options) const;

  /// The gradient-maintenance step alone (Eq. 6) for a given intermediate f (n by 3).
  Vertices maintain_gradients(const VerticesRef& f) const;

  Index vertex_count() const;
  Index face_count() const;
  double lam() const;
  GradientWeighting weighting() const;
  /// The source vertices the solver was built from.
  const Vertices& source_vertices() const;
  /// I + λK, the matrix that is factorized (for inspection and tests).
  const SparseMatrix& system_matrix() const;
  /// Non-zeros of the factor L (strictly lower part) — the work of one back-substitution.
  Index factor_nonzeros() const;
  /// The fill-reducing ordering the factorization used: amd or metis (automatic resolved).
  FillOrdering fill_ordering() const;

 private:
  struct Impl;
  std::unique_ptr<const Impl> impl_;
};

}  // namespace blendcore
