// blendcore/parts/surface_binding.hpp — points of a part (lashes, brows, an eye-occlusion mesh,
// hair cards) bound to the skin so that they ride it as it deforms.
//
// Every point p is bound to an anchor: a point c on the skin's neutral (triangle f, barycentric
// coordinates b). A point without part triangles is its own anchor's point, its closest point on
// the skin. A part with its own triangles (a lash card, a strand) is bound by its roots: in every
// connected component, the vertices nearest the skin (within a tenth of the component's span of
// distances above its nearest: the row of a lash card that sits on the lid) are anchored at their
// closest points, and every other vertex at its nearest root's, so a card moves with the stretch
// of skin it grows from (the upper lid), never with a surface its tip happens to be nearer (the
// lower lid, the brow).
//
// On a deformed skin the anchor moves with the surface, c' = Σ b_k V'(F(f, k)), and the offset
// p − c turns: p' = c' + R (p − c). For a part mesh, R is the weighted least-squares rotation
// (Kabsch) of the anchors of its component's roots within ρ = 4 × the anchor's reach (the longest
// |p − c| of a point anchored there: a lash's length) onto their deformed positions, Gaussian
// weights exp(−(d/ρ)²): a lash card turns with the row of lid it grows from, as the lid slides
// over the eye (on ICT-FaceKit's blink this follows its artist-made lashes to 2.7 mm where the
// turn of the skin under each root misses by 8.7). Where those roots do not fix a rotation (fewer
// than three, or on one line), for points without part triangles and for the roots themselves
// (whose offsets are short: their distance to the lid is kept by the lid's own turn), R is the
// rotation of the skin vertices within ρ' = max(reach, 3 mean skin edges) of c (the roots: 3 mean
// skin edges). A point on the skin (p = c) moves
// exactly as the surface point under it. The binding is immutable; apply() is const and
// thread-safe.
#pragma once

#include <cstdint>
#include <vector>

#include "blendcore/types.hpp"

namespace blendcore {

class SurfaceBinding {
 public:
  /// points  p by 3, finite; skin_V n by 3, skin_F m by 3 (a valid mesh). Every point is its own
  /// anchor. std::invalid_argument names the bad argument.
  SurfaceBinding(const VerticesRef& points, const VerticesRef& skin_V, const FacesRef& skin_F);
  /// The same for a part mesh (points, part_F: m_p by 3 triangles of the points), bound by its
  /// roots (header comment).
  SurfaceBinding(const VerticesRef& points, const FacesRef& part_F, const VerticesRef& skin_V,
                 const FacesRef& skin_F);

  /// The bound points on the skin at deformed_skin_V (n by 3, the neutral's vertex order).
  Vertices apply(const VerticesRef& deformed_skin_V) const;
  /// apply() for k deformed skins stacked as (k·n) by 3; returns (k·p) by 3.
  Vertices apply_many(const VerticesRef& deformed_skins) const;

  Index point_count() const { return static_cast<Index>(anchor_of_.size()); }
  Index skin_vertex_count() const { return skin_vertex_count_; }
  /// The skin triangle each point is anchored on (p entries).
  std::vector<Index> faces() const;
  /// Each point's distance to its anchor's point on the neutral skin (p entries).
  Eigen::VectorXd offsets() const;
  /// Whether each point is its own anchor (a root, or every point without part triangles).
  const std::vector<std::uint8_t>& roots() const { return roots_; }

 private:
  struct Anchor {
    Index face = -1;
    Eigen::Vector3d barycentric = Eigen::Vector3d::Zero();
    Eigen::Vector3d point = Eigen::Vector3d::Zero();
    /// what turns the anchor's offsets: other anchors (its component's roots, when they fix a
    /// rotation) or else skin vertices, within its radius, with their Gaussian weights
    bool by_roots = false;
    std::vector<Index> neighbours;
    Eigen::VectorXd weights;
    /// the skin vertices that turn the anchor's own point's offset, and their weights
    std::vector<Index> skin_neighbours;
    Eigen::VectorXd skin_weights;
  };
  Faces skin_F_;
  Vertices skin_V_;
  Index skin_vertex_count_ = 0;
  std::vector<Anchor> anchors_;
  std::vector<Index> anchor_of_;   ///< the anchor of every point
  Vertices offsets_;               ///< p − c of every point (the neutral's frame)
  std::vector<std::uint8_t> roots_;

  void bind(const VerticesRef& points, const std::vector<Index>& anchor_point,
            const std::vector<Index>* component = nullptr);
};

/// Where lids or lips meet in a shape, a part that rides one of them (a lash) can pass behind the
/// other. This puts back every point of `moved` (p by 3, the part in one shape) that is behind
/// the moved skin (its closest point's face normal points away from it) although its rest position
/// (`rest`, p by 3) is in front of the rest skin: onto its closest point on the moved skin, `margin`
/// in front along that face's normal. skin_rest and skin_moved are the skin (n by 3, faces F) at rest
/// and in the shape. Returns how many points were put back. std::invalid_argument names a bad
/// argument.
Index keep_in_front(const VerticesRef& rest, Eigen::Ref<RowMatrixXd> moved, const VerticesRef& skin_rest,
                    const VerticesRef& skin_moved, const FacesRef& F, double margin);

}  // namespace blendcore
