// blendcore/correspondence/correspondence.hpp — a dense correspondence between a source mesh
// (any topology) and a reference mesh: for every source vertex, a point on the reference
// surface (a reference triangle and barycentric coordinates in it).
//
// Frames. The reference and the source may differ by a similarity (units cm / mm / m, any
// rotation, any placement): source ≈ scale · rotation · reference + translation. The
// `fitted_reference` is the reference neutral deformed onto the source surface, in the
// SOURCE frame, with the reference's topology (reference_faces). A source vertex's
// point is the barycentric combination of the corners of its reference triangle; on
// `fitted_reference` that point lies on (or near) the source surface, on the reference
// neutral it is where that source vertex "is" on the reference face.
//
// Coverage. `covered[i]` is 0 where the reference does not reach source vertex i (a neck,
// ears, the back of a head, eyeballs, when the reference is a face region); such a vertex
// still has a point (its closest point on the fitted reference) so that sample() is defined
// everywhere, but callers should fade reference motion out there.
//
// Correspondences are usually produced by fit_correspondence (correspondence/fit.hpp); the
// constructor takes the arrays directly (a saved fit, or one built by hand) and checks them.
#pragma once

#include <cstdint>
#include <vector>

#include "blendcore/types.hpp"

namespace blendcore {

/// source ≈ scale · rotation · reference + translation (a proper rotation, scale > 0).
struct Similarity {
  double scale = 1.0;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  /// Points (q by 3) of the reference frame mapped into the source frame: s R x + t.
  Vertices to_source(const VerticesRef& reference_frame_points) const;
  /// Points (q by 3) of the source frame mapped into the reference frame: Rᵀ (x − t) / s.
  Vertices to_reference(const VerticesRef& source_frame_points) const;
};

/// Checks a similarity: scale finite and > 0, rotation orthonormal (‖RᵀR − I‖ ≤ 1e-6) with
/// det +1, translation finite. Throws std::invalid_argument naming `name`.
void validate_similarity(const Similarity& similarity, const char* name);

/// For every source vertex, a point on the reference surface (triangle + barycentric), whether
/// the reference covers it, the similarity, and the reference neutral fitted onto the source.
class Correspondence {
 public:
  /// reference_triangles  n entries, each in [0, m_r): the reference triangle of source vertex i;
  /// barycentric  n by 3, finite, each ≥ −1e-6 and each row summing to 1 within 1e-6
  ///              (weights of the triangle's corners reference_F(t, 0..2));
  /// covered      n entries, 0 or 1;
  /// similarity   see validate_similarity;
  /// fitted_reference  n_r by 3, finite: the reference neutral fitted onto the source (source frame);
  /// reference_F  m_r by 3 triangles of the reference, indices in [0, n_r).
  /// Every argument is validated; std::invalid_argument names the one that is wrong.
  Correspondence(std::vector<int> reference_triangles, Vertices barycentric,
                 std::vector<std::uint8_t> covered, Similarity similarity,
                 Vertices fitted_reference, Faces reference_F);

  /// n, the source's vertex count.
  Index source_vertex_count() const { return static_cast<Index>(reference_triangles_.size()); }
  /// n_r, the reference's vertex count.
  Index reference_vertex_count() const { return fitted_reference_.rows(); }
  const std::vector<int>& reference_triangles() const { return reference_triangles_; }
  const Vertices& barycentric() const { return barycentric_; }
  const std::vector<std::uint8_t>& covered() const { return covered_; }
  const Similarity& similarity() const { return similarity_; }
  const Vertices& fitted_reference() const { return fitted_reference_; }
  const Faces& reference_faces() const { return reference_faces_; }
  /// How many source vertices are covered.
  Index covered_count() const;

  /// Reference-vertex data (n_r by 3: positions, displacements, anything linear) evaluated at
  /// the source vertices' points: row i = Σ_k barycentric(i, k) · data(reference_F(t_i, k)),
  /// t_i = reference_triangles[i]. Returns n by 3. Data in the reference frame stays in the
  /// reference frame (map positions with similarity().to_source if needed).
  Vertices sample(const VerticesRef& reference_data) const;
  /// sample() for `count` blocks stacked (count·n_r by 3) -> (count·n by 3), block k of the
  /// result from block k of the input.
  Vertices sample_many(const VerticesRef& stacked, Index count) const;

 private:
  std::vector<int> reference_triangles_;
  Vertices barycentric_;
  std::vector<std::uint8_t> covered_;
  Similarity similarity_;
  Vertices fitted_reference_;
  Faces reference_faces_;
};

}  // namespace blendcore
