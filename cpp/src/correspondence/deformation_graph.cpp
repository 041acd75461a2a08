// The embedded deformation graph stage of the correspondence fit (see the header).
#include "blendcore/correspondence/deformation_graph.hpp"

#include <Eigen/LU>
#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <array>
#include <queue>
#include <stdexcept>
#include <utility>

#include "blendcore/errors.hpp"

namespace blendcore {
namespace {

std::vector<std::vector<int>> vertex_adjacency(const FacesRef& F, Index n) {
  std::vector<std::vector<int>> adj(static_cast<size_t>(n));
  for (Index f = 0; f < F.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int a = F(f, k), b = F(f, (k + 1) % 3);
      adj[static_cast<size_t>(a)].push_back(b);
      adj[static_cast<size_t>(b)].push_back(a);
    }
  }
  for (auto& list : adj) {
    std::sort(list.begin(), list.end());
    list.erase(std::unique(list.begin(), list.end()), list.end());
  }
  return adj;
}

Eigen::Matrix3d nearest_rotation(const Eigen::Matrix3d& A) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(A, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) D(2, 2) = -1.0;
  return svd.matrixU() * D * svd.matrixV().transpose();
}

}  // namespace

DeformationGraph build_deformation_graph(const VerticesRef& V, const FacesRef& F, int node_count) {
  const Index n = V.rows();
  const Index N = std::max<Index>(1, std::min<Index>(node_count, n));
  DeformationGraph g;
  // Farthest-point sampling (Euclidean), from vertex 0; ties: the lowest index.
  std::vector<double> nearest(static_cast<size_t>(n), std::numeric_limits<double>::infinity());
  Index next = 0;
  for (Index j = 0; j < N; ++j) {
    g.node_vertex.push_back(static_cast<int>(next));
    const Eigen::RowVector3d p = V.row(next);
    Index far = 0;
    double far_d = -1.0;
    for (Index i = 0; i < n; ++i) {
      const double d = (V.row(i) - p).squaredNorm();
      double& m = nearest[static_cast<size_t>(i)];
      if (d < m) m = d;
      if (m > far_d) {
        far_d = m;
        far = i;
      }
    }
    next = far;
  }
  g.nodes.resize(N, 3);
  for (Index j = 0; j < N; ++j) g.nodes.row(j) = V.row(g.node_vertex[static_cast<size_t>(j)]);

  // Geodesic Voronoi cells: multi-source Dijkstra over the edges.
  const auto adj = vertex_adjacency(F, n);
  std::vector<double> dist(static_cast<size_t>(n), std::numeric_limits<double>::infinity());
  std::vector<int> label(static_cast<size_t>(n), -1);
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> heap;
  for (Index j = 0; j < N; ++j) {
    const int v = g.node_vertex[static_cast<size_t>(j)];
    dist[static_cast<size_t>(v)] = 0.0;
    label[static_cast<size_t>(v)] = static_cast<int>(j);
    heap.emplace(0.0, v);
  }
  while (!heap.empty()) {
    const auto [d, v] = heap.top();
    heap.pop();
    if (d > dist[static_cast<size_t>(v)]) continue;
    for (int w : adj[static_cast<size_t>(v)]) {
      const double nd = d + (V.row(v) - V.row(w)).norm();
      if (nd < dist[static_cast<size_t>(w)] ||
          (nd == dist[static_cast<size_t>(w)] && label[static_cast<size_t>(v)] < label[static_cast<size_t>(w)])) {
        dist[static_cast<size_t>(w)] = nd;
        label[static_cast<size_t>(w)] = label[static_cast<size_t>(v)];
        heap.emplace(nd, w);
      }
    }
  }
  for (Index i = 0; i < n; ++i) {
    if (label[static_cast<size_t>(i)] >= 0) continue;
    double best = std::numeric_limits<double>::infinity();
    for (Index j = 0; j < N; ++j) {
      const double d = (V.row(i) - g.nodes.row(j)).squaredNorm();
      if (d < best) {
        best = d;
        label[static_cast<size_t>(i)] = static_cast<int>(j);
      }
    }
  }
  // Node graph: cells that touch; nodes left with fewer than 3 neighbours also get their
  // Euclidean nearest nodes (a small component, an isolated cell).
  g.neighbours.assign(static_cast<size_t>(N), {});
  for (Index v = 0; v < n; ++v) {
    for (int w : adj[static_cast<size_t>(v)]) {
      const int a = label[static_cast<size_t>(v)], b = label[static_cast<size_t>(w)];
      if (a != b) g.neighbours[static_cast<size_t>(a)].push_back(b);
    }
  }
  for (Index j = 0; j < N; ++j) {
    auto& list = g.neighbours[static_cast<size_t>(j)];
    std::sort(list.begin(), list.end());
    list.erase(std::unique(list.begin(), list.end()), list.end());
  }
  for (Index j = 0; j < N && N > 1; ++j) {
    if (g.neighbours[static_cast<size_t>(j)].size() >= 3) continue;
    std::vector<std::pair<double, int>> by_distance;
    for (Index k = 0; k < N; ++k) {
      if (k != j) by_distance.emplace_back((g.nodes.row(j) - g.nodes.row(k)).squaredNorm(), static_cast<int>(k));
    }
    std::sort(by_distance.begin(), by_distance.end());
    for (size_t q = 0; q < std::min<size_t>(3, by_distance.size()); ++q) {
      g.neighbours[static_cast<size_t>(j)].push_back(by_distance[q].second);
      g.neighbours[static_cast<size_t>(by_distance[q].second)].push_back(static_cast<int>(j));
    }
  }
  double spacing = 0.0;
  Index edges = 0;
  for (Index j = 0; j < N; ++j) {
    auto& list = g.neighbours[static_cast<size_t>(j)];
    std::sort(list.begin(), list.end());
    list.erase(std::unique(list.begin(), list.end()), list.end());
    for (int k : list) {
      spacing += (g.nodes.row(j) - g.nodes.row(k)).norm();
      ++edges;
    }
  }
  g.spacing = edges > 0 ? spacing / static_cast<double>(edges) : 1.0;

  // Vertex weights over the 4 nearest candidates.
  g.vertex_nodes.setConstant(n, 4, -1);
  g.vertex_weights.setZero(n, 4);
  std::vector<std::pair<double, int>> cand;
  for (Index i = 0; i < n; ++i) {
    const int own = label[static_cast<size_t>(i)];
    cand.clear();
    cand.emplace_back((V.row(i) - g.nodes.row(own)).norm(), own);
    for (int k : g.neighbours[static_cast<size_t>(own)]) {
      cand.emplace_back((V.row(i) - g.nodes.row(k)).norm(), k);
    }
    std::sort(cand.begin(), cand.end());
    const size_t used = std::min<size_t>(4, cand.size());
    const double d_max = cand.size() > used ? cand[used].first : 1.5 * cand[used - 1].first + 1e-12;
    double total = 0.0;
    for (size_t q = 0; q < used; ++q) {
      const double w = std::pow(std::max(0.0, 1.0 - cand[q].first / std::max(d_max, 1e-300)), 2);
      g.vertex_nodes(i, static_cast<Index>(q)) = cand[q].second;
      g.vertex_weights(i, static_cast<Index>(q)) = w;
      total += w;
    }
    if (total > 0.0) {
      g.vertex_weights.row(i) /= total;
    } else {
      g.vertex_weights.row(i).setZero();
      g.vertex_weights(i, 0) = 1.0;
    }
  }
  return g;
}

DeformationGraphSolver::DeformationGraphSolver(DeformationGraph graph, const VerticesRef& V)
    : graph_(std::move(graph)), V_(V) {
  const Index N = graph_.nodes.rows();
  const Index n = V_.rows();
  A_.assign(static_cast<size_t>(N), Eigen::Matrix3d::Identity());
  t_.assign(static_cast<size_t>(N), Eigen::Vector3d::Zero());
  // Every block the steps ever touch: vertex couplings (the same summation rule as step's
  // point term: the pair (s, q) adds to block (node_s, node_q) when node_s < node_q, or
  // node_s == node_q and s ≤ q), node diagonals and smoothness edges.
  std::vector<std::pair<int, int>> keys;
  for (Index j = 0; j < N; ++j) keys.emplace_back(static_cast<int>(j), static_cast<int>(j));
  for (Index i = 0; i < n; ++i) {
    for (int s = 0; s < 4; ++s) {
      const int a = graph_.vertex_nodes(i, s);
      if (a < 0) continue;
      for (int q = 0; q < 4; ++q) {
        const int b = graph_.vertex_nodes(i, q);
        if (b < 0 || b < a || (b == a && q < s)) continue;
        keys.emplace_back(a, b);
      }
    }
  }
  for (Index j = 0; j < N; ++j) {
    for (int k : graph_.neighbours[static_cast<size_t>(j)]) {
      keys.emplace_back(std::min(static_cast<int>(j), k), std::max(static_cast<int>(j), k));
    }
  }
  std::sort(keys.begin(), keys.end());
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
  slot_keys_ = std::move(keys);
  vertex_slots_.assign(static_cast<size_t>(n), {});
  for (Index i = 0; i < n; ++i) {
    auto& slots = vertex_slots_[static_cast<size_t>(i)];
    slots.fill(-1);
    for (int s = 0; s < 4; ++s) {
      const int a = graph_.vertex_nodes(i, s);
      if (a < 0) continue;
      for (int q = 0; q < 4; ++q) {
        const int b = graph_.vertex_nodes(i, q);
        if (b < 0 || b < a || (b == a && q < s)) continue;
        slots[static_cast<size_t>(4 * s + q)] = slot_of(a, b);
      }
    }
  }
  for (Index j = 0; j < N; ++j) {
    node_slots_.push_back(slot_of(static_cast<int>(j), static_cast<int>(j)));
    for (int k : graph_.neighbours[static_cast<size_t>(j)]) {
      const int jj = static_cast<int>(j);
      edge_slots_.push_back({slot_of(jj, jj), slot_of(k, k), slot_of(std::min(jj, k), std::max(jj, k))});
    }
  }
  // The matrix's pattern (full symmetric storage) and where each block entry is stored.
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(slot_keys_.size() * 32);
  for (const auto& [j, k] : slot_keys_) {
    for (int u = 0; u < 4; ++u) {
      for (int v = 0; v < 4; ++v) {
        triplets.emplace_back(4 * j + u, 4 * k + v, 0.0);
        if (j != k) triplets.emplace_back(4 * k + v, 4 * j + u, 0.0);
      }
    }
  }
  matrix_.resize(4 * N, 4 * N);
  matrix_.setFromTriplets(triplets.begin(), triplets.end());
  matrix_.makeCompressed();
  auto storage_index = [&](Index row, Index col) -> Index {
    const auto* begin = matrix_.innerIndexPtr() + matrix_.outerIndexPtr()[col];
    const auto* end = matrix_.innerIndexPtr() + matrix_.outerIndexPtr()[col + 1];
    const auto* at = std::lower_bound(begin, end, static_cast<SparseMatrix::StorageIndex>(row));
    return static_cast<Index>(at - matrix_.innerIndexPtr());
  };
  value_index_.resize(slot_keys_.size());
  mirror_index_.resize(slot_keys_.size());
  for (size_t slot = 0; slot < slot_keys_.size(); ++slot) {
    const auto [j, k] = slot_keys_[slot];
    for (int u = 0; u < 4; ++u) {
      for (int v = 0; v < 4; ++v) {
        value_index_[slot][static_cast<size_t>(4 * u + v)] = storage_index(4 * j + u, 4 * k + v);
        mirror_index_[slot][static_cast<size_t>(4 * u + v)] = j != k ? storage_index(4 * k + v, 4 * j + u) : -1;
      }
    }
  }
}

void DeformationGraphSolver::extend_last_step(double factor) {
  if (A_before_.size() != A_.size()) return;  // no step yet
  for (size_t j = 0; j < A_.size(); ++j) {
    const Eigen::Matrix3d dA = A_[j] - A_before_[j];
    const Eigen::Vector3d dt = t_[j] - t_before_[j];
    A_[j] += factor * dA;
    t_[j] += factor * dt;
  }
}

int DeformationGraphSolver::slot_of(int j, int k) const {
  const auto it = std::lower_bound(slot_keys_.begin(), slot_keys_.end(), std::make_pair(j, k));
  if (it == slot_keys_.end() || *it != std::make_pair(j, k)) {
    throw std::logic_error("deformation graph: a node pair outside the system's pattern");
  }
  return static_cast<int>(it - slot_keys_.begin());
}

Vertices DeformationGraphSolver::deformed() const {
  Vertices out(V_.rows(), 3);
  for (Index i = 0; i < V_.rows(); ++i) {
    Eigen::Vector3d p = Eigen::Vector3d::Zero();
    const Eigen::Vector3d v = V_.row(i).transpose();
    for (int s = 0; s < 4; ++s) {
      const int j = graph_.vertex_nodes(i, s);
      if (j < 0) continue;
      const Eigen::Vector3d g = graph_.nodes.row(j).transpose();
      p += graph_.vertex_weights(i, s) * (A_[static_cast<size_t>(j)] * (v - g) + g + t_[static_cast<size_t>(j)]);
    }
    out.row(i) = p.transpose();
  }
  return out;
}

void DeformationGraphSolver::step(const Vertices& targets, const std::vector<double>& weights,
                                  double smooth_weight, double rigid_weight,
                                  const std::vector<int>& landmark_vertices,
                                  const Vertices& landmark_positions, double landmark_weight) {
  const Index N = graph_.nodes.rows();
  const Index n = V_.rows();
  A_before_ = A_;
  t_before_ = t_;
  // 4x4 blocks per node pair (j <= k) in the fixed slots, and the right-hand sides (4N by 3).
  std::vector<Eigen::Matrix4d> blocks(slot_keys_.size(), Eigen::Matrix4d::Zero());
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(4 * N, 3);
  double total = 0.0;
  for (double w : weights) total += w;
  const double data_scale = total > 0.0 ? 1.0 / total : 0.0;

  // One point term: weight ω on |Σ_s w_s [A_s (v − g_s) + g_s + t_s] − target|².
  auto point_term = [&](Index i, double omega, const Eigen::Vector3d& target) {
    const Eigen::Vector3d v = V_.row(i).transpose();
    Eigen::Vector4d y[4];
    int node[4];
    Eigen::Vector3d offset = Eigen::Vector3d::Zero();  // Σ w_s g_s
    for (int s = 0; s < 4; ++s) {
      node[s] = graph_.vertex_nodes(i, s);
      if (node[s] < 0) continue;
      const double w = graph_.vertex_weights(i, s);
      const Eigen::Vector3d g = graph_.nodes.row(node[s]).transpose();
      y[s] << w * (v - g), w;
      offset += w * g;
    }
    const Eigen::Vector3d r = target - offset;
    const auto& slots = vertex_slots_[static_cast<size_t>(i)];
    for (int s = 0; s < 4; ++s) {
      if (node[s] < 0) continue;
      for (int q = 0; q < 4; ++q) {
        const int slot = slots[static_cast<size_t>(4 * s + q)];
        if (slot < 0) continue;
        Eigen::Matrix4d contribution = omega * y[s] * y[q].transpose();
        if (node[q] == node[s] && q != s) contribution += contribution.transpose().eval();
        blocks[static_cast<size_t>(slot)] += contribution;
      }
      rhs.block(4 * node[s], 0, 4, 3) += omega * y[s] * r.transpose();
    }
  };
  // Vertices without weight add nothing (their blocks are in the fixed pattern regardless).
  for (Index i = 0; i < n; ++i) {
    const double omega = weights[static_cast<size_t>(i)] * data_scale;
    if (omega != 0.0) point_term(i, omega, targets.row(i).transpose());
  }
  if (!landmark_vertices.empty()) {
    const double lw = landmark_weight / static_cast<double>(landmark_vertices.size());
    for (size_t l = 0; l < landmark_vertices.size(); ++l) {
      point_term(landmark_vertices[l], lw, landmark_positions.row(static_cast<Index>(l)).transpose());
    }
  }
  // Smoothness (Sumner's E_reg), over both directions of every node edge.
  Index edge_count = 0;
  for (Index j = 0; j < N; ++j) edge_count += static_cast<Index>(graph_.neighbours[static_cast<size_t>(j)].size());
  const double ls = edge_count > 0 ? smooth_weight / static_cast<double>(edge_count) : 0.0;
  size_t edge = 0;
  for (Index j = 0; j < N; ++j) {
    for (int k : graph_.neighbours[static_cast<size_t>(j)]) {
      const Eigen::Vector3d d = (graph_.nodes.row(k) - graph_.nodes.row(j)).transpose();
      Eigen::Vector4d aj, ak;
      aj << d, 1.0;
      ak << 0.0, 0.0, 0.0, -1.0;
      const int jj = static_cast<int>(j);
      const auto& slots = edge_slots_[edge++];
      blocks[static_cast<size_t>(slots[0])] += ls * aj * aj.transpose();
      blocks[static_cast<size_t>(slots[1])] += ls * ak * ak.transpose();
      if (jj < k) {
        blocks[static_cast<size_t>(slots[2])] += ls * aj * ak.transpose();
      } else {
        blocks[static_cast<size_t>(slots[2])] += ls * ak * aj.transpose();
      }
      rhs.block(4 * j, 0, 4, 3) += ls * aj * d.transpose();
      rhs.block(4 * k, 0, 4, 3) += ls * ak * d.transpose();
    }
  }
  // Rigidity: |A_j − R_j|², and a tiny pull of every unknown to its current value so that
  // nodes without data or neighbours stay determined.
  const double lr = rigid_weight * graph_.spacing * graph_.spacing / static_cast<double>(N);
  const double tiny = 1e-8 * (ls + lr + data_scale + 1e-300);
  for (Index j = 0; j < N; ++j) {
    const Eigen::Matrix3d R = nearest_rotation(A_[static_cast<size_t>(j)]);
    Eigen::Matrix4d& b = blocks[static_cast<size_t>(node_slots_[static_cast<size_t>(j)])];
    for (int u = 0; u < 3; ++u) b(u, u) += lr + tiny;
    b(3, 3) += tiny;
    for (int c = 0; c < 3; ++c) {
      for (int u = 0; u < 3; ++u) rhs(4 * j + u, c) += lr * R(c, u) + tiny * A_[static_cast<size_t>(j)](c, u);
      rhs(4 * j + 3, c) += tiny * t_[static_cast<size_t>(j)](c);
    }
  }
  // Into the fixed pattern (full symmetric storage), entry by entry.
  double* values = matrix_.valuePtr();
  for (size_t slot = 0; slot < blocks.size(); ++slot) {
    const Eigen::Matrix4d& B = blocks[slot];
    const auto& at = value_index_[slot];
    const auto& mirror = mirror_index_[slot];
    for (int u = 0; u < 4; ++u) {
      for (int v = 0; v < 4; ++v) {
        values[at[static_cast<size_t>(4 * u + v)]] = B(u, v);
        if (mirror[static_cast<size_t>(4 * u + v)] >= 0) values[mirror[static_cast<size_t>(4 * u + v)]] = B(u, v);
      }
    }
  }
  const SparseMatrix& M = matrix_;
  if (!analysed_) {
    solver_.analyzePattern(M);
    analysed_ = true;
  }
  solver_.factorize(M);
  if (solver_.info() != Eigen::Success) {
    throw NumericalError("the deformation graph system could not be factorized");
  }
  for (int c = 0; c < 3; ++c) {
    const Eigen::VectorXd x = solver_.solve(rhs.col(c));
    for (Index j = 0; j < N; ++j) {
      for (int u = 0; u < 3; ++u) A_[static_cast<size_t>(j)](c, u) = x(4 * j + u);
      t_[static_cast<size_t>(j)](c) = x(4 * j + 3);
    }
  }
}

}  // namespace blendcore
