// blendcore/correspondence/fit.hpp — the automatic dense correspondence: the reference
// neutral (any topology) fitted onto a source mesh (any other topology, pose and units) with
// no input beyond the two meshes.
//
//   1. similarity_alignment.hpp: scale, rotation and translation, found twice (or from
//      landmark pairs when given): from the principal axes with every proper sign/permutation
//      choice, as suits a source shaped like the reference; and from those together with the
//      placements of the face that the source's own mirror plane and midline profile give
//      (symmetry_plane.hpp, profile_start.hpp: a head or a body, whose axes are not a face
//      region's), ranked both ways. Where the two agree the fit goes on once; where they
//      differ it goes on from both (side by side, the threads shared between the two fits,
//      when there are two or more) and keeps the fit that passes its gates with the lighter
//      load on them (a cropped face that the profile tilts, a head the axes turn upside down);
//   2. deformation_graph.hpp: a coarse non-rigid fit, an embedded deformation graph of a few
//      hundred nodes (Sumner et al. 2007), stiffness annealed from high to low, each level's
//      steps extrapolated while they keep pointing the same way (an accelerated ICP, Besl &
//      McKay 1992; step_extrapolation.hpp in cpp/src);
//   3. vertex_fit.hpp: a per-vertex fit with a displacement membrane, stiffness annealed
//      (Amberg et al. 2007);
//   both with robust matching (surface_matching.hpp: closest points onto the source, Welsch
//   weights, normal and boundary rejection; Li et al. 2008's point-to-plane/point-to-point mix);
//   4. coverage.hpp: every source vertex projected onto the fitted reference. Where both starts
//      went on, only the fit kept is projected (the gates other than coverage choose it; the
//      other is projected too only if the one kept covers none of the source).
// All work is done in the reference's frame (the source mapped by the inverse similarity),
// so the fit is equivariant under rotating, scaling and moving the source, and every length
// option is relative to the reference's mean edge length h.
//
// Bad input. Wrong shapes, non-finite values, indices out of range, a reference with
// degenerate triangles, and landmark lists of different lengths, out of range or repeated
// throw std::invalid_argument naming the argument. A source the reference cannot be fitted
// onto (not face-like, a sphere, a plane, most of the face missing) throws
// std::invalid_argument that says so and gives the fit-quality figures, unless
// FitOptions::force. Degenerate triangles, non-manifold edges and extra components of the
// source are allowed (extra components the reference does not reach are left uncovered and
// listed in the report).
//
// Deterministic: the result is bit-identical across runs and thread counts (threads only
// split the closest-point queries, the alignment's candidates and the two starts' fits, each
// written to its own slot; every query's hint, its last match, changes only how fast it is
// answered).
#pragma once

#include <string>
#include <vector>

#include "blendcore/correspondence/correspondence.hpp"
#include "blendcore/types.hpp"

namespace blendcore {

struct FitOptions {
  /// Starting placements of the face found from the source's own mirror plane and midline
  /// profile (profile_start.hpp), ranked with the principal-axis ones (0: none; not used with
  /// landmarks).
  int profile_starts = 24;
  /// The geometric start's alignment: how many of its best coarse candidates are refined
  /// further, how many source vertices its two-way ranking matches back onto the reference,
  /// and what a reference point past the source's rim costs there (of the cap;
  /// similarity_alignment.hpp). The principal-axis start keeps 2, 0 and 1.
  int alignment_fine_candidates = 4;
  int alignment_reverse_samples = 400;
  double alignment_past_rim_share = 0.25;
  /// Deformation graph nodes (farthest-point samples of the reference).
  int node_count = 200;
  /// Graph stage: smoothness weights per level (Sumner's E_reg, relative to the data term)
  /// and ICP steps per level; the rigidity weight is rigidity_ratio · smoothness.
  /// The schedule ends soft (0.1): a face further from the reference's (a longer nose, a
  /// wider jaw) needs the graph to bend locally before the vertex stage, which only refines.
  std::vector<double> graph_smoothness = {1000.0, 300.0, 100.0, 30.0, 10.0, 3.0, 1.0, 0.3, 0.1};
  double rigidity_ratio = 0.001;
  int graph_iterations = 8;
  /// A graph level ends early once no vertex moved more than settled_motion · h in a step.
  double settled_motion = 0.02;
  /// The graph stage's steps are extrapolated while they keep pointing the same way (an
  /// accelerated ICP: a smooth region sliding into place moves a shrinking fraction of the way
  /// each step): by up to this many times the step (0: never). See step_extrapolation.hpp.
  double graph_extrapolation = 10.0;
  /// Floor of the graph stage's Welsch scale σ (relative to h; σ = max(2 · median distance,
  /// graph_min_sigma · h)). Once most of the face has settled the median is small, and a
  /// region that differs more than the rest (the nose of a face further from the reference)
  /// would be weighed out as an outlier and never pulled into place; with the floor it keeps
  /// pulling. (0.25 h left 3–6 mm nose-tip errors on the evaluation's identity_B.)
  double graph_min_sigma = 1.0;
  /// Reference vertices matched per graph step (spread evenly; rim vertices always).
  int graph_samples = 1500;
  /// Vertex stage: membrane stiffness per level (relative to the data term) and steps per level.
  std::vector<double> vertex_stiffness = {3.0, 1.0};
  int vertex_iterations = 2;
  /// Share of point-to-point in the data term (the rest is point-to-plane).
  double point_to_point = 0.8;
  /// Matches whose normals differ by more than acos(min_normal_cosine) are rejected.
  double min_normal_cosine = 0.5;
  /// Let the reference's boundary vertices match the source's boundary (rim to rim: a source
  /// that is a face region too); other matches on a boundary are always rejected.
  bool match_rims = true;
  /// Weight of a rim-to-rim match relative to an ordinary one.
  double rim_weight = 32.0;
  /// The reverse data term (source → reference matches, symmetric ICP): its share of the
  /// forward term's weight, and how many source vertices (spread evenly) it samples.
  double reverse_share = 0.5;
  int reverse_samples = 4000;
  /// Soft landmark weight (relative to the data term).
  /// (0.1: every landmark still lands within 0.1 mm of its source vertex, but a landmark a
  /// little off its true point, such as the nearest vertex of a remeshed source, no longer
  /// drags the soft last graph levels with it: 1.0 cost 0.12 mm mean error there.)
  double landmark_weight = 0.1;
  /// A source vertex is covered when within coverage_factor · residual p95 (and at least
  /// min_coverage_distance · h) of the fitted reference.
  double coverage_factor = 4.0;
  double min_coverage_distance = 0.5;
  /// A source component other than the main one (the one with the most covered vertices)
  /// that is covered on less than this fraction is left whole (eyeballs, teeth, lashes).
  double min_component_coverage = 0.5;
  /// Accept a poor fit instead of throwing.
  bool force = false;
  /// Quality gates (see FitReport): the fit is refused when alignment_score exceeds
  /// max_alignment_score, matched_fraction is below min_matched_fraction, residual_p95
  /// exceeds max_residual_p95 · h, more than max_flipped_fraction of the reference's
  /// triangles turned over, deformation exceeds max_deformation, or no source vertex is
  /// covered. Measured on ICT faces: good fits score 0.007–0.06 (a cropped central face, 0.04–
  /// 0.06) with residual p95 0.06–0.3 h, under 0.5 % flipped and deformation 0.01–0.08; a
  /// sphere, a plane, a triangle soup, the nose alone or half a face fail at least one of
  /// residual p95 (4–22 h), flipped (3–25 %) or deformation (0.2–0.8).
  double max_alignment_score = 0.08;
  double min_matched_fraction = 0.5;
  double max_residual_p95 = 1.0;
  double max_flipped_fraction = 0.02;
  double max_deformation = 0.1;
  /// With landmarks (at least 3 pairs) max_deformation is this many times larger: a stylized
  /// face the landmarks place (a cartoon 40 % wider, 15 % shorter, its nose 1.5 cm out) bends
  /// the reference 0.22 of its radius.
  double landmark_deformation_factor = 4.0;
  /// Threads for the closest-point queries (0: all cores). The result does not depend on it.
  int threads = 0;
};

/// One connected component of the source and how much of it the reference covers.
struct SourceComponent {
  Index vertex_count = 0;
  Index face_count = 0;
  double covered_fraction = 0.0;
  bool fitted = false;  ///< some of it is covered: the reference was fitted onto (part of) it
};

struct FitReport {
  double residual_median = 0.0;   ///< source units: fitted reference vertices to the source surface
  double residual_p95 = 0.0;      ///< source units
  double covered_fraction = 0.0;  ///< of the source's vertices
  Index flipped_triangles = 0;    ///< fitted reference triangles whose normal turned over
  double seconds = 0.0;
  int iterations = 0;             ///< ICP steps, all stages
  double alignment_score = 0.0;   ///< the similarity's truncated residual / reference radius
  double matched_fraction = 0.0;  ///< reference vertices with a valid match at the end
  /// How much the reference had to be bent to fit: the RMS distance of the matched reference
  /// vertices (fitted) from the similarity that best maps them from their rest positions
  /// (Umeyama), over the reference's RMS radius. Only the matched part counts (a reference
  /// fitted onto a cropped face leaves its neck and scalp to the regularisation). A face onto
  /// another face: 0.01–0.08; a sphere 0.2, a plane 0.66, the nose alone 0.34.
  double deformation = 0.0;
  double scale = 1.0;             ///< the similarity's scale (source units per reference unit)
  double reference_edge_length = 0.0;  ///< h, mean edge length of the reference (its units)
  std::vector<SourceComponent> components;  ///< largest first
  bool accepted = true;           ///< false only with force, when a quality gate failed
  /// The source's triangles all wind inward (clockwise seen from outside): the fit ran on it
  /// turned outward, after the source as given failed the quality gates.
  bool source_reoriented = false;
  std::string quality;            ///< the figures in words
};

/// The fit. source_V (n by 3) / source_F (m by 3); reference_V (n_r by 3) / reference_F
/// (m_r by 3); landmarks: equal-length lists of vertex indices, source_landmarks[k] ↔
/// reference_landmarks[k] (may be empty). report may be null.
Correspondence fit_correspondence(const VerticesRef& source_V, const FacesRef& source_F,
                                  const VerticesRef& reference_V, const FacesRef& reference_F,
                                  const std::vector<int>& source_landmarks,
                                  const std::vector<int>& reference_landmarks,
                                  const FitOptions& options = FitOptions(), FitReport* report = nullptr);

class FitReference;  // fit_reference.hpp

/// The same fit through a reference prepared once (fit_reference.hpp): for many sources onto
/// one reference (a batch, a crowd), its own work is not redone per source. The result is
/// bit-identical to the overload above's with the reference's arrays. options.node_count other
/// than the FitReference's builds that fit's graph anew.
Correspondence fit_correspondence(const VerticesRef& source_V, const FacesRef& source_F, const FitReference& reference,
                                  const std::vector<int>& source_landmarks,
                                  const std::vector<int>& reference_landmarks,
                                  const FitOptions& options = FitOptions(), FitReport* report = nullptr);

/// The connected components of a mesh (through shared vertices): a label per vertex (vertices
/// in no face get their own component), components numbered largest first (ties: lowest vertex).
std::vector<int> connected_components(const FacesRef& F, Index vertex_count, Index* component_count);

}  // namespace blendcore
