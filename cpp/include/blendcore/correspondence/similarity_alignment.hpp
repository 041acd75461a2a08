// blendcore/correspondence/similarity_alignment.hpp — the similarity (uniform scale, proper
// rotation, translation) that places a reference mesh onto a source surface, found without
// user input.
//
// 1. Both meshes are normalised by their area-weighted centroid and RMS radius, which gives
//    the initial scale (source radius / reference radius: units cm, mm, m are a factor) and
//    translation, and their principal axes (area-weighted covariance).
// 2. Every proper signed permutation of the principal axes (24 rotations) is a candidate
//    rotation (the principal axes of a face are not stable enough to pick one); when either
//    mesh's two largest variances are within `round_ratio` of each other (a nearly round or
//    square patch, whose axes turn freely in its plane), each is also turned by ±45° about
//    the source's least-variance axis (72 in all).
// 3. Each candidate is refined by a scaled, trimmed ICP on a subsample of the reference:
//    matches go FROM the reference TO the source surface (surface_matching.hpp), so the parts
//    of the source the reference lacks (neck, back of the head, eyeballs) are never asked to
//    match and do not pull; the linearised step minimises point-to-plane plus a small share
//    of point-to-point error over the 7 parameters (rotation ω, translation τ, log-scale σ),
//    over the best `trim` fraction of the normal-compatible, off-boundary matches.
// 4. The candidates are ranked by a truncated residual in reference units (distance / scale,
//    unmatched points count as the cap, so shrinking the reference is not rewarded and a
//    partial overlap costs every candidate the same); the best few are refined further on
//    more points and the best of those is returned. Two options change the ranking (the fit's
//    geometric start uses both, fit.hpp): a reference point whose closest source point is on
//    the source's rim (past a narrower source) may cost only a share of the cap
//    (past_rim_share), and source vertices within the reference's reach may be matched back
//    onto the reference, the two directions averaged (reverse_samples), so a placement that
//    slides the face along itself or leaves part of it out does not win.
// Further candidates can be passed in (profile_start.hpp: the face placed from the source's
// own mirror plane and midline profile), each refined within start_scale_range of its scale.
// With landmark pairs, the start is their least-squares similarity (Umeyama 1991) instead.
//
// References: Besl & McKay 1992 (ICP), Chen & Medioni 1992 (point-to-plane), Chetverikov et
// al. 2002 (trimmed ICP), Umeyama 1991 (closed-form similarity).
#pragma once

#include <vector>

#include "blendcore/correspondence/correspondence.hpp"
#include "blendcore/correspondence/surface_matching.hpp"
#include "blendcore/types.hpp"

namespace blendcore {

struct AlignmentOptions {
  int coarse_samples = 150;      ///< reference points per candidate in the coarse round
  int coarse_iterations = 6;     ///< ICP steps per candidate in the coarse round
  int fine_candidates = 2;       ///< how many of the best candidates are refined further
  int fine_samples = 800;        ///< reference points in the fine round
  int fine_iterations = 10;      ///< ICP steps in the fine round
  double trim = 0.75;            ///< fraction of the valid matches kept per step
  /// The scale stays within this factor of its start (the ratio of the RMS radii, or the
  /// landmarks' similarity), so that the reference cannot shrink onto a small part.
  double scale_range = 3.0;
  /// The same for the further starts, around each one's own scale.
  double start_scale_range = 1.5;
  /// Largest/second variance below which the ±45° candidates are added.
  double round_ratio = 1.3;
  double min_normal_cosine = 0.3;
  /// The ranking also matches this many source vertices (spread evenly) onto the reference,
  /// those within reverse_reach · the reference's RMS radius of its centroid (0: one-way; the
  /// fit's geometric start takes FitOptions::alignment_reverse_samples).
  int reverse_samples = 0;
  double reverse_reach = 1.0;
  /// What a reference sample whose closest source point is on the source's rim (it hangs past
  /// a narrower source) costs in the ranking, as a share of the cap (1: as if unmatched).
  double past_rim_share = 1.0;
  int threads = 0;               ///< 0: all cores (the candidates are refined one a thread; results do not depend on it)
};

struct AlignmentResult {
  Similarity similarity;
  /// The truncated residual the candidates were ranked by (reference units / reference RMS
  /// radius; 0 is a perfect fit, the cap 0.1 means nothing matched).
  double score = 0.0;
  /// Median distance (reference units) of the valid matches of the final similarity.
  double median_residual = 0.0;
  /// Fraction of the reference samples with a valid match at the end.
  double matched_fraction = 0.0;
  int candidates = 0;
  int iterations = 0;  ///< ICP steps over all candidates
};

/// Area-weighted moments of a mesh: centroid, RMS radius about it, principal axes (columns,
/// by decreasing variance, right-handed).
struct MeshMoments {
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  double rms_radius = 0.0;
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();
  Eigen::Vector3d variances = Eigen::Vector3d::Zero();  ///< along the axes, decreasing
  double area = 0.0;
};
MeshMoments mesh_moments(const VerticesRef& V, const FacesRef& F);

/// The least-squares similarity with target ≈ s R source + t (Umeyama 1991); needs at least
/// 3 non-collinear pairs (std::invalid_argument otherwise).
Similarity similarity_from_points(const VerticesRef& from, const VerticesRef& to);

/// Aligns (reference_V, reference_F) onto `source` (see the header comment). `initial`, when
/// given, replaces the 24 principal-axis candidates by itself. `starts`: further candidates
/// (profile_start.hpp: placements of the face found from the source's own geometry), ranked
/// with the others; each one's scale stays within start_scale_range of its own.
AlignmentResult align_similarity(const VerticesRef& reference_V, const FacesRef& reference_F,
                                 const MatchSurface& source, const MeshMoments& source_moments,
                                 const AlignmentOptions& options,
                                 const Similarity* initial = nullptr,
                                 const std::vector<Similarity>& starts = {});

}  // namespace blendcore
