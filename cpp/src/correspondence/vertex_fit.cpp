// The per-vertex stage of the correspondence fit (see the header).
#include "blendcore/correspondence/vertex_fit.hpp"

#include <algorithm>
#include <utility>

#include "blendcore/errors.hpp"

namespace blendcore {

VertexFitSolver::VertexFitSolver(const VerticesRef& rest, const FacesRef& F) : rest_(rest), X_(rest) {
  const Index n = rest.rows();
  std::vector<std::pair<int, int>> edges;
  edges.reserve(static_cast<size_t>(3 * F.rows()));
  for (Index f = 0; f < F.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int a = F(f, k), b = F(f, (k + 1) % 3);
      edges.emplace_back(std::min(a, b), std::max(a, b));
    }
  }
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  std::vector<Eigen::Triplet<double>> t;
  t.reserve(4 * edges.size() + static_cast<size_t>(n));
  for (Index i = 0; i < n; ++i) t.emplace_back(static_cast<int>(i), static_cast<int>(i), 0.0);
  for (const auto& [a, b] : edges) {
    t.emplace_back(a, a, 1.0);
    t.emplace_back(b, b, 1.0);
    t.emplace_back(a, b, -1.0);
    t.emplace_back(b, a, -1.0);
  }
  laplacian_.resize(n, n);
  laplacian_.setFromTriplets(t.begin(), t.end());
  laplacian_.makeCompressed();
  const double scale = edges.empty() ? 0.0 : 1.0 / static_cast<double>(edges.size());
  laplacian_ *= scale;
  laplacian_rest_ = laplacian_ * rest_;
  diagonal_.resize(static_cast<size_t>(n));
  for (Index c = 0; c < n; ++c) {
    for (SparseMatrix::InnerIterator it(laplacian_, c); it; ++it) {
      if (it.row() == c) diagonal_[static_cast<size_t>(c)] = &it.valueRef() - laplacian_.valuePtr();
    }
  }
}

const Vertices& VertexFitSolver::step(const Vertices& targets, const std::vector<double>& weights,
                                      double stiffness, const std::vector<int>& landmark_vertices,
                                      const Vertices& landmark_positions, double landmark_weight) {
  const Index n = rest_.rows();
  double total = 0.0;
  for (double w : weights) total += w;
  const double data_scale = total > 0.0 ? 1.0 / total : 0.0;
  SparseMatrix M = laplacian_ * stiffness;
  Vertices rhs = laplacian_rest_ * stiffness;
  double* values = M.valuePtr();
  // a tiny pull to the current positions keeps vertices of unmatched components determined
  const double tiny = 1e-9 * (stiffness + data_scale + 1e-300);
  for (Index i = 0; i < n; ++i) {
    const double w = weights[static_cast<size_t>(i)] * data_scale;
    values[diagonal_[static_cast<size_t>(i)]] += w + tiny;
    rhs.row(i) += w * targets.row(i) + tiny * X_.row(i);
  }
  if (!landmark_vertices.empty()) {
    const double lw = landmark_weight / static_cast<double>(landmark_vertices.size());
    for (size_t l = 0; l < landmark_vertices.size(); ++l) {
      const int i = landmark_vertices[l];
      values[diagonal_[static_cast<size_t>(i)]] += lw;
      rhs.row(i) += lw * landmark_positions.row(static_cast<Index>(l));
    }
  }
  if (!analysed_) {
    solver_.analyzePattern(M);
    analysed_ = true;
  }
  solver_.factorize(M);
  if (solver_.info() != Eigen::Success) throw NumericalError("the vertex fit system could not be factorized");
  for (int c = 0; c < 3; ++c) {
    const Eigen::VectorXd x = solver_.solve(Eigen::VectorXd(rhs.col(c)));
    X_.col(c) = x;
  }
  return X_;
}

}  // namespace blendcore
