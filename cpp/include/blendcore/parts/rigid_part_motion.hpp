// blendcore/parts/rigid_part_motion.hpp — the motion of a rigid part of the reference (its lower
// teeth on jawOpen, an eyeball on eyeLookUp), shape by shape, carried onto the matching part of
// another character.
//
// For every reference shape j the part's motion is the least-squares rigid motion (Kabsch /
// Umeyama, no scale) of its rest vertices onto their positions in that shape,
//     shape_j(x) ≈ R_j x + t_j        (the reference's frame),
// with its RMS residual (how rigid the reference's own part is). A character's part is placed
// against the reference by a similarity S (x_character = s R x_reference + T: the fit's
// similarity, its translation shifted by where the character's part sits against the
// reference's, see blendcore.parts), and moves by the conjugated motion
//     x ↦ S(R_j S⁻¹(x) + t_j)  =  x + s R ((R_j − I) S⁻¹(x) + t_j),
// which is rigid in the character's frame, turned by R R_j Rᵀ: the same angle as the
// reference's part, about the same axis carried by R.
#pragma once

#include <vector>

#include "blendcore/animation/rigid_head_motion.hpp"
#include "blendcore/correspondence/correspondence.hpp"
#include "blendcore/types.hpp"

namespace blendcore {

class RigidPartMotion {
 public:
  /// rest  r by 3 (r ≥ 3, not all on one line), the reference part's neutral; shapes  (k·r) by 3,
  /// the same vertices in each of k ≥ 0 shapes, stacked. std::invalid_argument names the bad one.
  RigidPartMotion(const VerticesRef& rest, const VerticesRef& shapes);

  Index shape_count() const { return static_cast<Index>(motions_.size()); }
  /// The fitted motion of shape j in the reference's frame (residual_rms: the reference part's
  /// own departure from rigidity).
  const RigidMotion& motion(Index j) const;
  /// The rotation angle of shape j's motion, in degrees.
  double rotation_degrees(Index j) const;

  /// The character's part points (p by 3, its frame) moved by every shape's conjugated motion:
  /// (k·p) by 3, shape j in rows [j·p, (j+1)·p). placement: see the header comment.
  Vertices apply_many(const VerticesRef& points, const Similarity& placement) const;

 private:
  std::vector<RigidMotion> motions_;
};

}  // namespace blendcore
