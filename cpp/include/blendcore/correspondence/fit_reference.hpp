// blendcore/correspondence/fit_reference.hpp — the reference's side of the correspondence fit,
// prepared once for any number of sources.
//
// fit_correspondence (fit.hpp) fits one reference onto many sources in a batch, a crowd or a
// dataset. What it needs of the reference alone does not depend on the source: its checked
// mesh, its mean edge length and moments, its deformation graph (deformation_graph.hpp) and
// its mirror plane (symmetry_plane.hpp, for the start found from the source's own geometry;
// about a fifth of a 10k-vertex fit). A FitReference holds them, so a fit through it does only
// the source's work. The fit through a FitReference is bit-identical to the fit through the
// reference's arrays.
//
// The mirror plane is found on first use (a fit with landmarks never needs it), once, also
// when fits run concurrently from several threads. A FitReference is neither copied nor moved
// (it is shared by reference or by pointer).
#pragma once

#include <memory>
#include <mutex>

#include "blendcore/correspondence/deformation_graph.hpp"
#include "blendcore/correspondence/fit.hpp"
#include "blendcore/correspondence/similarity_alignment.hpp"
#include "blendcore/correspondence/symmetry_plane.hpp"
#include "blendcore/types.hpp"

namespace blendcore {

class FitReference {
 public:
  /// The reference mesh (copied), checked (std::invalid_argument naming reference_V /
  /// reference_F), and its graph for options.node_count (a fit with another node_count builds
  /// its own). options.threads: for the mirror plane (the result does not depend on it).
  FitReference(const VerticesRef& reference_V, const FacesRef& reference_F, const FitOptions& options = FitOptions());
  FitReference(const FitReference&) = delete;
  FitReference& operator=(const FitReference&) = delete;

  const Vertices& vertices() const { return V_; }
  const Faces& faces() const { return F_; }
  double mean_edge_length() const { return mean_edge_; }
  const MeshMoments& moments() const { return moments_; }
  int node_count() const { return node_count_; }
  /// The deformation graph for node_count() nodes.
  const DeformationGraph& graph() const { return graph_; }
  /// The reference's mirror plane, found on the first call (thread-safe).
  const SymmetryPlane& mirror_plane() const;

 private:
  Vertices V_;
  Faces F_;
  double mean_edge_ = 0.0;
  MeshMoments moments_;
  int node_count_ = 0;
  DeformationGraph graph_;
  int threads_ = 0;
  mutable std::once_flag plane_once_;
  mutable SymmetryPlane plane_;
};

}  // namespace blendcore
