// blendcore/correspondence/deformation_graph.hpp — the coarse stage of the non-rigid fit: an
// embedded deformation graph on the reference (Sumner, Schmid & Pauly, "Embedded Deformation
// for Shape Manipulation", SIGGRAPH 2007).
//
// Nodes g_j (a few hundred) are reference vertices chosen by farthest-point sampling. Each
// node carries an affine map (A_j, t_j); a reference vertex v moves to
//     ṽ = Σ_j w_j(v) [A_j (v − g_j) + g_j + t_j]
// over its (up to) 4 nearest nodes, w_j = (1 − |v − g_j| / d_max)² normalised, d_max the
// distance to the next-nearest candidate. The candidates are the vertex's geodesically
// nearest node (multi-source Dijkstra over the mesh edges) and that node's neighbours in the
// node graph (nodes whose geodesic Voronoi cells touch), so the upper lip never binds to a
// node of the lower lip through the mouth opening.
//
// Energy (reference units, minimised by DeformationGraphSolver::step):
//   E = Σ_i ω_i |ṽ_i − c_i|² / Σ ω                                  (data: robust targets c_i)
//     + λ_smooth · Σ_(j,k) |A_j (g_k − g_j) + g_j + t_j − (g_k + t_k)|² / #edges   (Sumner's E_reg)
//     + λ_rigid · ℓ² · Σ_j |A_j − R_j|²_F / N                      (R_j: nearest rotation of A_j)
//     + λ_landmark · Σ_l |ṽ_l − p_l|² / #landmarks
// with ℓ the mean node spacing. E_rot of Sumner et al. is replaced by the distance of A_j to
// its nearest rotation (the polar factor of the previous step), which keeps every step a
// linear least-squares problem. With isotropic data weights the system splits into three
// (one per coordinate) with one matrix of 4N unknowns (row c of A_j and t_j,c per node): its
// sparsity pattern is fixed by the graph, so SimplicialLDLT's symbolic analysis runs once and
// each step only refactorizes (the weights change).
#pragma once

#include <Eigen/SparseCholesky>

#include <array>
#include <vector>

#include "blendcore/types.hpp"

namespace blendcore {

/// The graph: nodes, their neighbours and every vertex's node weights.
struct DeformationGraph {
  Vertices nodes;                             ///< N by 3, the rest positions g_j
  std::vector<int> node_vertex;               ///< the reference vertex each node sits on
  std::vector<std::vector<int>> neighbours;   ///< node graph (symmetric, sorted)
  Eigen::Matrix<int, Eigen::Dynamic, 4, Eigen::RowMajor> vertex_nodes;      ///< n by 4, −1 unused
  Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor> vertex_weights; ///< n by 4, rows sum to 1
  double spacing = 0.0;                       ///< mean distance between neighbouring nodes
};

/// Builds the graph on the mesh (V, F) with about node_count nodes (at most the vertex count).
/// Vertices in components without a node get their nearest node by Euclidean distance.
DeformationGraph build_deformation_graph(const VerticesRef& V, const FacesRef& F, int node_count);

/// The state (A_j, t_j) of a graph and its Gauss–Newton-style steps.
class DeformationGraphSolver {
 public:
  /// graph built on the reference vertices V (n by 3). The state starts at the identity.
  DeformationGraphSolver(DeformationGraph graph, const VerticesRef& V);

  /// The deformed reference vertices, n by 3.
  Vertices deformed() const;

  /// One step: minimise E for targets (n by 3) with weights (n, ≥ 0), landmark vertex
  /// indices and positions (k and k by 3; may be empty), the rotations R_j taken from the
  /// current A_j. Refactorizes; the pattern was analysed at construction.
  void step(const Vertices& targets, const std::vector<double>& weights, double smooth_weight,
            double rigid_weight, const std::vector<int>& landmark_vertices,
            const Vertices& landmark_positions, double landmark_weight);

  /// Moves the state a further factor times its last step: (A, t) ← (A, t) + factor · ((A, t)
  /// − (A, t) before the last step()). The deformed positions are linear in (A, t), so they
  /// move by factor times their last step too (step_extrapolation: accelerated ICP).
  void extend_last_step(double factor);

  const DeformationGraph& graph() const { return graph_; }
  /// A_j (3 by 3) of every node.
  const std::vector<Eigen::Matrix3d>& affine() const { return A_; }

 private:
  /// The fixed block pattern of the 4N system, found once at construction: the node pairs
  /// (j ≤ k) a vertex, an edge or a node couples, each a 4×4 block ("slot"); for every vertex
  /// the slot of each of its node pairs (s, q), −1 where the pair is summed under (q, s); for
  /// every smoothness edge its three slots; and where each block entry lives in the
  /// compressed matrix (and its mirror below the diagonal).
  int slot_of(int j, int k) const;

  DeformationGraph graph_;
  Vertices V_;
  std::vector<Eigen::Matrix3d> A_;
  std::vector<Eigen::Vector3d> t_;
  std::vector<Eigen::Matrix3d> A_before_;  // the state before the last step()
  std::vector<Eigen::Vector3d> t_before_;
  std::vector<std::pair<int, int>> slot_keys_;            // sorted (j, k), j ≤ k
  std::vector<std::array<int, 16>> vertex_slots_;         // n: slot of pair (s, q) at 4 s + q
  std::vector<std::array<int, 3>> edge_slots_;            // per directed edge: (j, j), (k, k), (min, max)
  std::vector<int> node_slots_;                           // (j, j)
  std::vector<std::array<Index, 16>> value_index_;        // slot → storage index of entry (u, v)
  std::vector<std::array<Index, 16>> mirror_index_;       // the same for (v, u) of the mirror, −1 on the diagonal
  SparseMatrix matrix_;                                   // full symmetric storage, fixed pattern
  Eigen::SimplicialLDLT<SparseMatrix> solver_;
  bool analysed_ = false;
};

}  // namespace blendcore
