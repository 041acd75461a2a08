#include "transfer/system_assembly.hpp"

#include <algorithm>
#include <vector>

#include "geometry/hat_gradients.hpp"

namespace blendcore::detail {

/// The sparsity pattern of I + λK (values 1): the diagonal and both directions of every edge
/// of F, columns sorted. It depends on F alone, so its fill-reducing ordering can be computed
/// on another thread while K is assembled.
///
/// Built without sorting: vertex i's neighbours (itself and the corners of its faces) are
/// collected once each with a marker array, in no particular order; the pattern is symmetric,
/// so column v is {i : v is a neighbour of i}, and writing those i in ascending order (one
/// counting-sort transposition) gives sorted columns whose sizes are the neighbour counts.
SparseMatrix mesh_pattern(const FacesRef& F, Index n) {
  const Index m = F.rows();
  // The faces around each vertex (a counting sort of the 3m corners by vertex).
  std::vector<int> face_start(static_cast<size_t>(n + 1), 0);
  for (Index f = 0; f < m; ++f) {
    for (int j = 0; j < 3; ++j) ++face_start[static_cast<size_t>(F(f, j)) + 1];
  }
  for (Index i = 0; i < n; ++i) face_start[static_cast<size_t>(i + 1)] += face_start[static_cast<size_t>(i)];
  std::vector<int> faces_of(static_cast<size_t>(3 * m));
  {
    std::vector<int> at(face_start.begin(), face_start.end() - 1);
    for (Index f = 0; f < m; ++f) {
      for (int j = 0; j < 3; ++j) faces_of[static_cast<size_t>(at[static_cast<size_t>(F(f, j))]++)] = int(f);
    }
  }
  // Each vertex's distinct neighbours, itself included, unordered (branch-free: a candidate is
  // always written and kept only if the marker says it is new). Vertex i keeps itself and at
  // most 2 vertices per face around it, so n + 6m entries bound the total; a candidate is
  // written at `count` before it is known to be kept, which is at most the bound's last entry
  // plus the corner written after it: one more slot.
  std::vector<int> outer(static_cast<size_t>(n + 1), 0);
  std::vector<int> neighbours(static_cast<size_t>(n + 6 * m + 1));
  std::vector<int> mark(static_cast<size_t>(n), -1);
  size_t count = 0;
  for (Index i = 0; i < n; ++i) {
    const int self = static_cast<int>(i);
    mark[static_cast<size_t>(i)] = self;
    neighbours[count++] = self;
    for (int k = face_start[static_cast<size_t>(i)]; k < face_start[static_cast<size_t>(i + 1)]; ++k) {
      const Index f = faces_of[static_cast<size_t>(k)];
      for (int j = 0; j < 3; ++j) {
        const int v = F(f, j);
        neighbours[count] = v;
        count += mark[static_cast<size_t>(v)] != self;
        mark[static_cast<size_t>(v)] = self;
      }
    }
    outer[static_cast<size_t>(i + 1)] = static_cast<int>(count);
  }
  SparseMatrix pattern(n, n);
  pattern.resizeNonZeros(static_cast<Index>(count));
  std::copy(outer.begin(), outer.end(), pattern.outerIndexPtr());
  int* inner = pattern.innerIndexPtr();
  std::vector<int> at(outer.begin(), outer.end() - 1);
  for (Index i = 0; i < n; ++i) {
    for (int k = outer[static_cast<size_t>(i)]; k < outer[static_cast<size_t>(i + 1)]; ++k) {
      inner[at[static_cast<size_t>(neighbours[static_cast<size_t>(k)])]++] = static_cast<int>(i);
    }
  }
  std::fill(pattern.valuePtr(), pattern.valuePtr() + count, 1.0);
  return pattern;
}

/// K = Σ_f w_f ∇φ ∇φᵀ (gradient_operator.hpp's gradient_energy) assembled straight into the
/// mesh pattern, without a triplet list: per entry the face contributions are summed in face
/// order from the first one, as setFromTriplets sums them, so K is bit-identical to
/// gradient_energy(V, F, weighting) and needs no memory beyond its own arrays. Faces are
/// processed in chunks so the per-face gradients never exist for the whole mesh at once.
SparseMatrix assemble_energy(const VerticesRef& V, const FacesRef& F,
                             GradientWeighting weighting, const SparseMatrix& pattern) {
  SparseMatrix K = pattern;
  std::fill(K.valuePtr(), K.valuePtr() + K.nonZeros(), 0.0);
  std::vector<char> touched(static_cast<size_t>(K.nonZeros()), 0);
  const int* outer = K.outerIndexPtr();
  const int* inner = K.innerIndexPtr();
  double* values = K.valuePtr();
  constexpr Index kChunk = 1 << 15;
  for (Index f0 = 0; f0 < F.rows(); f0 += kChunk) {
    const Index count = std::min(kChunk, F.rows() - f0);
    const auto gradients = detail::hat_gradients(V, F.middleRows(f0, count));
    for (Index f = 0; f < count; ++f) {
      const detail::FaceGradients& g = gradients[static_cast<size_t>(f)];
      const double w = weighting == GradientWeighting::area ? g.area : 1.0;
      const Eigen::Matrix3d local = w * g.hat * g.hat.transpose();
      for (int l = 0; l < 3; ++l) {
        const int column = F(f0 + f, l);
        for (int j = 0; j < 3; ++j) {
          const int row = F(f0 + f, j);
          int p = outer[column];
          while (inner[p] != row) ++p;  // the pattern holds every (row, column) of a face
          values[p] = touched[static_cast<size_t>(p)] ? values[p] + local(j, l) : local(j, l);
          touched[static_cast<size_t>(p)] = 1;
        }
      }
    }
  }
  return K;
}

/// K s as Eigen's K * s computes it, bit for bit (row i accumulates K(i, j) s_j column after
/// column, from zero; K assembled by assemble_energy is symmetric only to rounding, so
/// gathering rows instead would differ), without its per-entry cost for a dynamic-width
/// row-major right-hand side (2–4 ms on the head, this loop 0.3 ms).
Vertices product_with_vertices(const SparseMatrix& K, const VerticesRef& s) {
  const Index n = K.cols();
  Vertices out = Vertices::Zero(n, 3);
  const int* outer = K.outerIndexPtr();
  const int* inner = K.innerIndexPtr();
  const double* values = K.valuePtr();
  for (Index j = 0; j < n; ++j) {
    const double x = s(j, 0), y = s(j, 1), z = s(j, 2);
    for (int p = outer[j]; p < outer[j + 1]; ++p) {
      const double v = values[p];
      double* row = out.data() + static_cast<Index>(inner[p]) * 3;
      row[0] += v * x;
      row[1] += v * y;
      row[2] += v * z;
    }
  }
  return out;
}

/// I + λK in the mesh pattern, entry for entry as identity + lam * K computes it, and (if
/// asked) λKs as lam * (K * s).
SparseMatrix system_matrix_of(const VerticesRef& V, const FacesRef& F, double lam,
                              GradientWeighting weighting, const SparseMatrix& pattern,
                              Vertices* lam_K_source) {
  SparseMatrix system = assemble_energy(V, F, weighting, pattern);
  if (lam_K_source != nullptr) *lam_K_source = lam * product_with_vertices(system, V);
  const Index n = system.cols();
  for (Index c = 0; c < n; ++c) {
    for (SparseMatrix::InnerIterator it(system, c); it; ++it) {
      it.valueRef() = it.row() == c ? 1.0 + lam * it.value() : lam * it.value();
    }
  }
  return system;
}

}  // namespace blendcore::detail
