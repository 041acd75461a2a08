// fit_correspondence: the stages of the automatic correspondence in order (see fit.hpp).
#include "blendcore/correspondence/fit.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <numeric>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "blendcore/correspondence/coverage.hpp"
#include "blendcore/correspondence/deformation_graph.hpp"
#include "blendcore/correspondence/fit_reference.hpp"
#include "blendcore/correspondence/profile_start.hpp"
#include "blendcore/correspondence/similarity_alignment.hpp"
#include "blendcore/correspondence/symmetry_plane.hpp"
#include "correspondence/canonical_pose.hpp"
#include "correspondence/step_extrapolation.hpp"
#include "blendcore/correspondence/surface_matching.hpp"
#include "blendcore/correspondence/vertex_fit.hpp"
#include "blendcore/geometry/contact_detection.hpp"
#include "blendcore/io/validation.hpp"
#include "utilities/parallel.hpp"

namespace blendcore {
namespace {

void validate_landmarks(const std::vector<int>& source, const std::vector<int>& reference,
                        Index source_count, Index reference_count) {
  if (source.size() != reference.size()) {
    throw std::invalid_argument("source_landmarks and reference_landmarks must have the same length, got " +
                                std::to_string(source.size()) + " and " + std::to_string(reference.size()));
  }
  auto check = [](const std::vector<int>& list, Index count, const char* name) {
    std::vector<int> sorted = list;
    for (size_t k = 0; k < list.size(); ++k) {
      if (list[k] < 0 || list[k] >= count) {
        throw std::invalid_argument(std::string(name) + "[" + std::to_string(k) + "] = " +
                                    std::to_string(list[k]) + " is out of range [0, " +
                                    std::to_string(count) + ")");
      }
    }
    std::sort(sorted.begin(), sorted.end());
    const auto repeat = std::adjacent_find(sorted.begin(), sorted.end());
    if (repeat != sorted.end()) {
      throw std::invalid_argument(std::string(name) + " repeats vertex " + std::to_string(*repeat));
    }
  };
  check(source, source_count, "source_landmarks");
  check(reference, reference_count, "reference_landmarks");
}

/// Data targets for the current positions X (normals N): a mix of the closest point and its
/// tangent-plane projection, x − [β (x − q) + (1 − β) n nᵀ (x − q)].
void make_targets(const Vertices& X, const std::vector<SurfaceMatch>& matches, double point_share,
                  Vertices& targets) {
  targets.resize(X.rows(), 3);
  for (Index i = 0; i < X.rows(); ++i) {
    const auto& m = matches[static_cast<size_t>(i)];
    const Eigen::Vector3d x = X.row(i).transpose();
    const Eigen::Vector3d d = x - m.point;
    const Eigen::Vector3d step = point_share * d + (1.0 - point_share) * m.normal * m.normal.dot(d);
    targets.row(i) = (x - step).transpose();
  }
}

/// The triangles of earlier matches, as hints for the next matches of the same points (they
/// only speed the search up: MatchSurface::match).
std::vector<Index> faces_of(const std::vector<SurfaceMatch>& matches) {
  std::vector<Index> faces(matches.size());
  for (size_t i = 0; i < matches.size(); ++i) faces[i] = matches[i].face;
  return faces;
}

/// match_all for the rows `rows` of X only; the other rows get an invalid match. previous:
/// the last matches of X's rows (their triangles are the hints), or empty.
std::vector<SurfaceMatch> match_rows(const MatchSurface& surface, const Vertices& X, const Vertices& N,
                                     const std::vector<Index>& rows, double cosine, int threads,
                                     const std::vector<SurfaceMatch>& previous) {
  Vertices P(static_cast<Index>(rows.size()), 3), Q(static_cast<Index>(rows.size()), 3);
  std::vector<Index> hints;
  if (!previous.empty()) hints.resize(rows.size());
  for (size_t k = 0; k < rows.size(); ++k) {
    P.row(static_cast<Index>(k)) = X.row(rows[k]);
    Q.row(static_cast<Index>(k)) = N.row(rows[k]);
    if (!previous.empty()) hints[k] = previous[static_cast<size_t>(rows[k])].face;
  }
  const std::vector<SurfaceMatch> some = surface.match_all(P, Q, cosine, threads, hints);
  std::vector<SurfaceMatch> out(static_cast<size_t>(X.rows()));
  for (auto& m : out) {
    m.point = Eigen::Vector3d::Zero();
    m.valid = false;
  }
  for (size_t k = 0; k < rows.size(); ++k) out[static_cast<size_t>(rows[k])] = some[k];
  for (size_t i = 0; i < out.size(); ++i) {
    if (out[i].face < 0) out[i].point = X.row(static_cast<Index>(i)).transpose();  // no pull
  }
  return out;
}

/// Rim to rim: a reference boundary vertex may match the source's boundary (a source that is a
/// face region too has its rim where the reference has its own); every other boundary match
/// stays rejected.
void accept_rim_matches(std::vector<SurfaceMatch>& matches, const std::vector<std::uint8_t>& reference_rim) {
  for (size_t i = 0; i < matches.size(); ++i) {
    if (reference_rim[i] && matches[i].boundary && matches[i].normal_compatible) matches[i].valid = true;
  }
}

/// How aligned two successive graph steps must be (cosine) for the iteration to be extrapolated
/// along them: 0.9 (about 25°) is a level creeping one way, not turning or oscillating.
constexpr double kExtrapolationCosine = 0.9;

/// The floor of the Welsch scale of rim-to-rim matches in the graph stage (relative to h).
constexpr double kRimMinSigma = 0.5;

/// Rim-to-rim matches count rim_weight times.
void weight_rim_matches(const std::vector<SurfaceMatch>& matches, double rim_weight, std::vector<double>& w) {
  for (size_t i = 0; i < matches.size(); ++i) {
    if (matches[i].boundary) w[i] *= rim_weight;
  }
}

/// The reverse data term, source → reference (symmetric matching): every sampled source
/// point p is matched to its closest point q on the current reference X (triangle corners
/// v_k, barycentric b_k), normal-compatible and not on X's boundary unless p itself is on the
/// source's boundary (rim to rim). Each corner v_k is given the target x_k + (p − q) with
/// weight ω b_k; the targets are merged into the per-vertex forward targets (a weighted mean,
/// the same least-squares problem), so the systems' patterns do not change.
void add_reverse_targets(const Vertices& X, const Vertices& XN, const FacesRef& reference_F, MatchSurface& reference,
                         const Vertices& S,
                         const Vertices& source_normals, const std::vector<Index>& samples,
                         const std::vector<std::uint8_t>& source_rim, double cosine, double share,
                         double rim_weight,
                         double min_sigma, int threads, Vertices& targets, std::vector<double>& weights,
                         std::vector<Index>& hints, Index stride = 1) {
  if (samples.empty() || !(share > 0.0)) return;
  reference.refit(X, XN);  // XN: X's vertex normals
  std::vector<Index> used;
  for (size_t k = 0; k < samples.size(); ++k) {
    if (static_cast<Index>(k) % stride == 0 || source_rim[static_cast<size_t>(samples[k])]) used.push_back(samples[k]);
  }
  Vertices P(static_cast<Index>(used.size()), 3), N(static_cast<Index>(used.size()), 3);
  std::vector<Index> used_hints(used.size());
  for (size_t k = 0; k < used.size(); ++k) {
    P.row(static_cast<Index>(k)) = S.row(used[k]);
    N.row(static_cast<Index>(k)) = source_normals.row(used[k]);
    used_hints[k] = hints[static_cast<size_t>(used[k])];
  }
  std::vector<SurfaceMatch> matches = reference.match_all(P, N, cosine, threads, used_hints);
  for (size_t k = 0; k < used.size(); ++k) hints[static_cast<size_t>(used[k])] = matches[k].face;
  for (size_t k = 0; k < matches.size(); ++k) {
    auto& m = matches[k];
    m.valid = m.normal_compatible && (!m.boundary || source_rim[static_cast<size_t>(used[k])]);
  }
  std::vector<double> w = robust_weights(matches, 2.0, min_sigma, 3.0);
  for (size_t k = 0; k < matches.size(); ++k) {
    if (matches[k].boundary) w[k] *= rim_weight;
  }
  double forward_total = 0.0, reverse_total = 0.0;
  for (double x : weights) forward_total += x;
  for (double x : w) reverse_total += x;
  if (!(reverse_total > 0.0)) return;
  // the reverse term carries `share` of the forward term's total weight
  const double scale = share * (forward_total > 0.0 ? forward_total : 1.0) / reverse_total;
  Vertices sum = targets;
  for (Index i = 0; i < sum.rows(); ++i) sum.row(i) *= weights[static_cast<size_t>(i)];
  std::vector<double> total = weights;
  for (size_t k = 0; k < matches.size(); ++k) {
    if (!(w[k] > 0.0)) continue;
    const auto& m = matches[k];
    const Eigen::RowVector3d offset = (P.row(static_cast<Index>(k)) - m.point.transpose());
    for (int c = 0; c < 3; ++c) {
      const int v = reference_F(m.face, c);
      const double omega = scale * w[k] * m.barycentric(c);
      if (!(omega > 0.0)) continue;
      sum.row(v) += omega * (X.row(v) + offset);
      total[static_cast<size_t>(v)] += omega;
    }
  }
  for (Index i = 0; i < sum.rows(); ++i) {
    if (total[static_cast<size_t>(i)] > 0.0) targets.row(i) = sum.row(i) / total[static_cast<size_t>(i)];
  }
  weights = std::move(total);
}

double quantile(std::vector<double> values, double q) {
  if (values.empty()) return 0.0;
  const size_t k = std::min(values.size() - 1, static_cast<size_t>(q * static_cast<double>(values.size())));
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(k), values.end());
  return values[k];
}

}  // namespace

std::vector<int> connected_components(const FacesRef& F, Index vertex_count, Index* component_count) {
  std::vector<int> parent(static_cast<size_t>(vertex_count));
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int v) {
    while (parent[static_cast<size_t>(v)] != v) {
      parent[static_cast<size_t>(v)] = parent[static_cast<size_t>(parent[static_cast<size_t>(v)])];
      v = parent[static_cast<size_t>(v)];
    }
    return v;
  };
  for (Index f = 0; f < F.rows(); ++f) {
    for (int k = 1; k < 3; ++k) {
      const int a = find(F(f, 0)), b = find(F(f, k));
      if (a != b) parent[static_cast<size_t>(std::max(a, b))] = std::min(a, b);
    }
  }
  std::vector<int> root(static_cast<size_t>(vertex_count));
  std::vector<Index> size(static_cast<size_t>(vertex_count), 0);
  for (Index v = 0; v < vertex_count; ++v) {
    root[static_cast<size_t>(v)] = find(static_cast<int>(v));
    ++size[static_cast<size_t>(root[static_cast<size_t>(v)])];
  }
  std::vector<int> roots;
  for (Index v = 0; v < vertex_count; ++v) {
    if (root[static_cast<size_t>(v)] == v) roots.push_back(static_cast<int>(v));
  }
  std::stable_sort(roots.begin(), roots.end(), [&](int a, int b) {
    return size[static_cast<size_t>(a)] > size[static_cast<size_t>(b)];
  });
  std::vector<int> number(static_cast<size_t>(vertex_count), -1);
  for (size_t k = 0; k < roots.size(); ++k) number[static_cast<size_t>(roots[k])] = static_cast<int>(k);
  std::vector<int> label(static_cast<size_t>(vertex_count));
  for (Index v = 0; v < vertex_count; ++v) label[static_cast<size_t>(v)] = number[static_cast<size_t>(root[static_cast<size_t>(v)])];
  if (component_count) *component_count = static_cast<Index>(roots.size());
  return label;
}

namespace {

/// One fit with the source as oriented; fills the report, never refuses (the caller does).
/// Every check of the fit's input and options (std::invalid_argument naming the argument), before
/// any numerics.
/// (The reference was checked when its FitReference was made.)
void validate_fit_input(const VerticesRef& source_V, const FacesRef& source_F, const FitReference& reference,
                        const std::vector<int>& source_landmarks, const std::vector<int>& reference_landmarks,
                        const FitOptions& options) {
  validate_vertices(source_V, "source_V");
  validate_faces(source_F, source_V.rows(), "source_F");
  validate_landmarks(source_landmarks, reference_landmarks, source_V.rows(), reference.vertices().rows());
  if (options.node_count < 4) throw std::invalid_argument("node_count must be >= 4");
  if (options.graph_smoothness.empty() || options.vertex_stiffness.empty()) {
    throw std::invalid_argument("graph_smoothness and vertex_stiffness must not be empty");
  }
  for (double v : options.graph_smoothness) {
    if (!(v > 0.0) || !std::isfinite(v)) throw std::invalid_argument("graph_smoothness must be finite and > 0");
  }
  for (double v : options.vertex_stiffness) {
    if (!(v > 0.0) || !std::isfinite(v)) throw std::invalid_argument("vertex_stiffness must be finite and > 0");
  }
  if (!(options.graph_min_sigma >= 0.0) || !std::isfinite(options.graph_min_sigma)) {
    throw std::invalid_argument("graph_min_sigma must be finite and >= 0");
  }
  if (options.graph_iterations < 0 || options.vertex_iterations < 0) {
    throw std::invalid_argument("graph_iterations and vertex_iterations must be >= 0");
  }
  if (!(options.graph_extrapolation >= 0.0) || !std::isfinite(options.graph_extrapolation)) {
    throw std::invalid_argument("graph_extrapolation must be finite and >= 0");
  }
  if (!(options.point_to_point >= 0.0 && options.point_to_point <= 1.0)) {
    throw std::invalid_argument("point_to_point must be in [0, 1]");
  }
  if (!(options.min_normal_cosine >= -1.0 && options.min_normal_cosine <= 1.0)) {
    throw std::invalid_argument("min_normal_cosine must be in [-1, 1]");
  }
  if (!(options.landmark_weight >= 0.0) || !std::isfinite(options.landmark_weight)) {
    throw std::invalid_argument("landmark_weight must be finite and >= 0");
  }
  if (!(options.coverage_factor > 0.0) || !(options.min_coverage_distance >= 0.0)) {
    throw std::invalid_argument("coverage_factor must be > 0 and min_coverage_distance >= 0");
  }
  if (options.profile_starts < 0) throw std::invalid_argument("profile_starts must be >= 0 (0: none)");
  if (options.alignment_fine_candidates < 1) throw std::invalid_argument("alignment_fine_candidates must be >= 1");
  if (options.alignment_reverse_samples < 0) throw std::invalid_argument("alignment_reverse_samples must be >= 0");
  if (!(options.alignment_past_rim_share >= 0.0 && options.alignment_past_rim_share <= 1.0)) {
    throw std::invalid_argument("alignment_past_rim_share must be in [0, 1]");
  }
  if (!(options.landmark_deformation_factor >= 1.0) || !std::isfinite(options.landmark_deformation_factor)) {
    throw std::invalid_argument("landmark_deformation_factor must be finite and >= 1");
  }
}

/// Two starts put the reference in the same place when its vertices lie within this fraction of
/// its RMS radius of each other, RMS.
constexpr double kSamePlacement = 0.05;

/// Stage 1, the similarity. geometric = false: the principal-axis candidates ranked one way (the
/// reference onto the source), as for a source shaped like the reference; true: also the
/// placements of the face found from the source's own mirror plane and midline profile
/// (profile_start.hpp, for heads and bodies), ranked both ways with a point past the source's
/// rim at a quarter of the cap (similarity_alignment.hpp). With landmarks, their similarity.
AlignmentResult align_for_fit(const VerticesRef& source_V, const FacesRef& source_F, const MatchSurface& source,
                              const MeshMoments& source_moments, const FitReference& reference,
                              const std::vector<int>& source_landmarks,
                              const std::vector<int>& reference_landmarks, const FitOptions& options,
                              bool geometric) {
  const int threads = options.threads;
  const Vertices& reference_V = reference.vertices();
  const Faces& reference_F = reference.faces();
  AlignmentOptions align;
  align.threads = threads;
  align.reverse_samples = 0;
  align.past_rim_share = 1.0;
  Similarity initial;
  const bool use_landmarks = source_landmarks.size() >= 3;
  if (use_landmarks) {
    RowMatrixXd from(static_cast<Index>(reference_landmarks.size()), 3), to(from.rows(), 3);
    for (size_t k = 0; k < reference_landmarks.size(); ++k) {
      from.row(static_cast<Index>(k)) = reference_V.row(reference_landmarks[k]);
      to.row(static_cast<Index>(k)) = source_V.row(source_landmarks[k]);
    }
    try {
      initial = similarity_from_points(from, to);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(std::string("source_landmarks / reference_landmarks: ") + e.what());
    }
  }
  std::vector<Similarity> starts;
  if (geometric && !use_landmarks) {
    SymmetryOptions symmetry;
    symmetry.threads = threads;
    const SymmetryPlane source_plane = find_symmetry_plane(source, source_moments, symmetry);
    const SymmetryPlane& reference_plane = reference.mirror_plane();
    ProfileStartOptions profile;
    profile.count = options.profile_starts;
    profile.threads = threads;
    starts = profile_start_candidates(reference_V, reference_F, reference_plane, source_V, source_F, source_plane,
                                      profile);
    align.fine_candidates = options.alignment_fine_candidates;
    align.reverse_samples = options.alignment_reverse_samples;
    align.past_rim_share = options.alignment_past_rim_share;
  }
  return align_similarity(reference_V, reference_F, source, source_moments, align,
                          use_landmarks ? &initial : nullptr, starts);
}

/// Whether two similarities put the reference in the same place: the RMS distance between the
/// reference's vertices under each, over the reference's RMS radius there, below `tolerance`.
bool same_placement(const Similarity& a, const Similarity& b, const VerticesRef& reference_V, double rms_radius,
                    double tolerance) {
  const Vertices A = a.to_source(reference_V), B = b.to_source(reference_V);
  const double rms = std::sqrt((A - B).rowwise().squaredNorm().mean());
  return rms < tolerance * rms_radius * std::min(a.scale, b.scale);
}

/// How far a fit is from its gates, summed as fractions of each limit (the lower the better).
double gate_load(const FitReport& r, const FitOptions& options, Index reference_faces) {
  const double flipped = static_cast<double>(r.flipped_triangles) / static_cast<double>(std::max<Index>(reference_faces, 1));
  return flipped / options.max_flipped_fraction + r.deformation / options.max_deformation +
         r.residual_p95 / (r.scale * options.max_residual_p95 * r.reference_edge_length);
}

/// A fit with its surface stages done (the similarity, the graph and the vertex level, and
/// every figure that needs no projection of the source): what finish_fit needs to project the
/// source onto it. fit_best makes one per start and projects only the one it keeps.
struct SurfaceFit {
  std::chrono::steady_clock::time_point start;
  Similarity sim;
  Vertices S;                        ///< the source in the reference frame
  Vertices source_normals;           ///< S's vertex normals
  Vertices X;                        ///< the fitted reference
  std::vector<Index> reverse_hints;  ///< per source vertex, its last reverse match (or −1)
  double median = 0.0, p95 = 0.0;    ///< residuals, reference units
  double alignment_score = 0.0;
  /// A gate other than "the source is covered somewhere" fails already.
  bool poor = false;
  FitReport report;                  ///< all but the coverage, the components and the verdict
};

SurfaceFit fit_surface(const VerticesRef& source_V, const FacesRef& source_F, const MatchSurface& source,
                       const FitReference& reference, const std::vector<int>& source_landmarks,
                       const std::vector<int>& reference_landmarks, const FitOptions& options,
                       const AlignmentResult& start_alignment) {
  SurfaceFit fit;
  fit.start = std::chrono::steady_clock::now();
  const int threads = options.threads;
  FitReport& r = fit.report;

  const Vertices& reference_V = reference.vertices();
  const Faces& reference_F = reference.faces();
  const double h = reference.mean_edge_length();
  r.reference_edge_length = h;

  // 1. Similarity (align_for_fit, chosen by the caller).
  const AlignmentResult& aligned = start_alignment;
  const bool use_landmarks = source_landmarks.size() >= 3;
  const Similarity& sim = aligned.similarity;

  r.iterations += aligned.iterations;
  r.alignment_score = aligned.score;
  r.scale = sim.scale;

  // Everything below in the reference frame.
  Vertices S = sim.to_reference(source_V);  // moved into the SurfaceFit at the end
  const MatchSurface target(S, source_F, source.boundary_edges());
  std::vector<int> lm_ref = reference_landmarks;
  Vertices lm_pos(static_cast<Index>(source_landmarks.size()), 3);
  for (size_t k = 0; k < source_landmarks.size(); ++k) lm_pos.row(static_cast<Index>(k)) = S.row(source_landmarks[k]);

  // The reference as it deforms, for the source → reference matches (its tree refitted).
  MatchSurface moving(reference_V, reference_F);
  const std::vector<std::uint8_t> rim = boundary_vertex_flags(reference_F, moving.boundary_edges(), reference_V.rows());
  const std::vector<std::uint8_t> source_rim =
      boundary_vertex_flags(source_F, source.boundary_edges(), source_V.rows());
  std::vector<Index> source_samples;
  // The last reverse match of every sampled source vertex (its reference triangle): the hint
  // of its next match.
  std::vector<Index> reverse_hints(static_cast<size_t>(source_V.rows()), -1);
  {
    const Index n = source_V.rows();
    const Index k = std::min<Index>(n, std::max(options.reverse_samples, 0));
    for (Index i = 0; i < k; ++i) source_samples.push_back((i * n) / k);
  }
  // The graph stage matches a spread subset of the reference (its few hundred nodes need no
  // more) and every rim vertex.
  std::vector<Index> graph_rows;
  {
    const Index stride = std::max<Index>(1, reference_V.rows() / std::max(options.graph_samples, 1));
    for (Index i = 0; i < reference_V.rows(); ++i) {
      if (i % stride == 0 || rim[static_cast<size_t>(i)]) graph_rows.push_back(i);
    }
  }
  // 2. Deformation graph.
  const double cosine = options.min_normal_cosine;
  std::vector<SurfaceMatch> matches;
  Vertices targets;
  Vertices X = reference_V;
  {
    DeformationGraphSolver graph(options.node_count == reference.node_count()
                                     ? reference.graph()
                                     : build_deformation_graph(reference_V, reference_F, options.node_count),
                                 reference_V);
    detail::StepExtrapolation accelerate(kExtrapolationCosine, options.graph_extrapolation);
    for (size_t level = 0; level < options.graph_smoothness.size(); ++level) {
      const double smooth = options.graph_smoothness[level];
      accelerate.reset();
      // Welsch scale: generous at first, tighter as the fit settles.
      const double sigma_factor = level == 0 ? 3.0 : 2.0;
      for (int it = 0; it < options.graph_iterations; ++it, ++r.iterations) {
        const Vertices N = vertex_normals(X, reference_F);
        matches = match_rows(target, X, N, graph_rows, level == 0 && it == 0 ? std::min(cosine, 0.0) : cosine, threads,
                             matches);
        if (options.match_rims) accept_rim_matches(matches, rim);
        std::vector<double> w = robust_weights(matches, sigma_factor, options.graph_min_sigma * h, 3.0);
        // Rim-to-rim matches keep the tight scale: a far rim match is the reference's rim
        // pulled onto a cut that is not its own (the chin cut of a cropped face), and at 32
        // times the weight it would drag the jaw along.
        const std::vector<double> tight = robust_weights(matches, sigma_factor, kRimMinSigma * h, 3.0);
        for (size_t i = 0; i < w.size(); ++i) {
          if (matches[i].boundary) w[i] = tight[i];
        }
        weight_rim_matches(matches, options.rim_weight, w);
        make_targets(X, matches, options.point_to_point, targets);
        add_reverse_targets(X, N, reference_F, moving, S, target.normals(), source_samples, source_rim, cosine,
                            options.reverse_share, options.rim_weight, 2.0 * h, threads, targets, w, reverse_hints,
                            2);
        graph.step(targets, w, smooth, options.rigidity_ratio * smooth, lm_ref, lm_pos, options.landmark_weight);
        Vertices next = graph.deformed();
        const Vertices step = next - X;
        const double moved = step.rowwise().norm().maxCoeff();
        // a level creeping along the surface: go on along its steps (step_extrapolation.hpp)
        const double further = accelerate.factor(step);
        if (further > 0.0) {
          graph.extend_last_step(further);
          next = graph.deformed();
        }
        X = std::move(next);
        // the level has settled: on to a softer one
        if (it >= 1 && moved < options.settled_motion * h) {
          ++r.iterations;
          break;
        }
      }
    }
  }
  // 3. Vertex level.
  {
    VertexFitSolver fine(X, reference_F);
    for (double stiffness : options.vertex_stiffness) {
      for (int it = 0; it < options.vertex_iterations; ++it, ++r.iterations) {
        const Vertices N = vertex_normals(X, reference_F);
        matches = target.match_all(X, N, cosine, threads, faces_of(matches));
        if (options.match_rims) accept_rim_matches(matches, rim);
        std::vector<double> w = robust_weights(matches, 2.0, 0.1 * h, 3.0);
        weight_rim_matches(matches, options.rim_weight, w);
        make_targets(X, matches, options.point_to_point, targets);
        add_reverse_targets(X, N, reference_F, moving, S, target.normals(), source_samples, source_rim, cosine,
                            options.reverse_share, options.rim_weight, 1.0 * h, threads, targets, w, reverse_hints);
        X = fine.step(targets, w, stiffness, lm_ref, lm_pos, options.landmark_weight);
      }
    }
  }
  // Residuals of the final fit.
  const Vertices XN = vertex_normals(X, reference_F);
  matches = target.match_all(X, XN, cosine, threads, faces_of(matches));
  // The residual figures leave out the reference vertices that hang past the source's rim (a
  // source narrower than the reference, a face mask): their closest point is an ordinary point
  // near the rim, nearer the rim than the vertex is to it. They are no part of the overlap.
  std::vector<double> residual;
  {
    std::vector<Eigen::Vector3d> rim_points;
    for (Index v = 0; v < S.rows(); ++v) {
      if (source_rim[static_cast<size_t>(v)]) rim_points.push_back(S.row(v).transpose());
    }
    for (const auto& m : matches) {
      if (!m.valid) continue;
      bool past_rim = false;
      if (m.distance > 0.5 * h) {
        for (const auto& q : rim_points) {
          if ((q - m.point).norm() < m.distance) {
            past_rim = true;
            break;
          }
        }
      }
      if (!past_rim) residual.push_back(m.distance);
    }
  }
  Index valid_matches = 0;
  for (const auto& m : matches) valid_matches += m.valid ? 1 : 0;
  r.matched_fraction = static_cast<double>(valid_matches) / static_cast<double>(X.rows());
  const double median = quantile(residual, 0.5);
  const double p95 = quantile(residual, 0.95);
  r.residual_median = median * sim.scale;
  r.residual_p95 = p95 * sim.scale;
  {
    // How far the fit had to bend the part of the reference that found the source: the RMS
    // distance of the matched vertices from the similarity that best maps them (Umeyama) over
    // the reference's RMS radius. Only the matched part counts: the rest (the neck and scalp
    // of a reference fitted onto a cropped face) just follows the regularisation. And only
    // the bending: a scale or pose the alignment left slightly off (9 % on a cropped face)
    // is no sign of a poor fit.
    const MeshMoments& moments = reference.moments();
    std::vector<Index> matched_rows;
    for (Index i = 0; i < X.rows(); ++i) {
      if (matches[static_cast<size_t>(i)].valid) matched_rows.push_back(i);
    }
    r.deformation = 0.0;
    if (matched_rows.size() >= 3) {
      Vertices from(static_cast<Index>(matched_rows.size()), 3), to(from.rows(), 3);
      for (size_t k = 0; k < matched_rows.size(); ++k) {
        from.row(static_cast<Index>(k)) = reference_V.row(matched_rows[k]);
        to.row(static_cast<Index>(k)) = X.row(matched_rows[k]);
      }
      double total = 0.0;
      try {
        const Vertices moved = similarity_from_points(from, to).to_source(from);
        total = (moved - to).rowwise().squaredNorm().sum();
      } catch (const std::invalid_argument&) {
        total = (from - to).rowwise().squaredNorm().sum();  // matched points all in a line
      }
      r.deformation = std::sqrt(total / static_cast<double>(from.rows())) / moments.rms_radius;
    }
  }
  const Vertices N0 = face_normals(reference_V, reference_F);
  const Vertices N1 = face_normals(X, reference_F);
  for (Index f = 0; f < N0.rows(); ++f) r.flipped_triangles += N0.row(f).dot(N1.row(f)) < 0.0 ? 1 : 0;

  // Landmarks vouch for the face: a stylized one (a cartoon 40 % wider, its nose pushed out)
  // bends the reference further than any real face does, and the gate that tells a sphere or a
  // plane from a face is then the user's (a sphere has no eye corners to click).
  const double deformation_limit = options.max_deformation * (use_landmarks ? options.landmark_deformation_factor : 1.0);
  const double flipped_fraction =
      static_cast<double>(r.flipped_triangles) / static_cast<double>(reference_F.rows());
  fit.poor = !(aligned.score <= options.max_alignment_score) ||
             !(r.matched_fraction >= options.min_matched_fraction) ||
             !(p95 <= options.max_residual_p95 * h) ||
             !(flipped_fraction <= options.max_flipped_fraction) ||
             !(r.deformation <= deformation_limit);
  fit.sim = sim;
  fit.S = std::move(S);
  fit.source_normals = target.normals();
  fit.X = std::move(X);
  fit.reverse_hints = std::move(reverse_hints);
  fit.median = median;
  fit.p95 = p95;
  fit.alignment_score = aligned.score;
  return fit;
}

/// The source projected onto a surface fit (coverage), its components, the quality gates and
/// their figures: the correspondence.
Correspondence finish_fit(const SurfaceFit& fit, const FacesRef& source_F, const FitReference& reference,
                          const FitOptions& options, FitReport* report) {
  const int threads = options.threads;
  FitReport local;
  FitReport& r = report ? *report : local;
  r = fit.report;
  const Faces& reference_F = reference.faces();
  const double h = reference.mean_edge_length();
  const double p95 = fit.p95, median = fit.median;
  const Vertices& X = fit.X;

  // 4. Projection and coverage.
  CoverageOptions cover;
  cover.max_distance = std::max(options.coverage_factor * p95, options.min_coverage_distance * h);
  cover.boundary_distance = std::max(p95, 0.1 * h);
  cover.min_normal_cosine = options.min_normal_cosine;
  cover.threads = threads;
  // the sampled source vertices' last reverse matches (onto X a step ago) as hints
  SourceProjection projection = project_onto_fitted(X, reference_F, fit.S, fit.source_normals, cover, fit.reverse_hints);
  const Index n = fit.S.rows();
  Index covered = 0;
  for (auto c : projection.covered) covered += c;
  r.covered_fraction = static_cast<double>(covered) / static_cast<double>(n);

  // Components of the source.
  Index component_count = 0;
  const std::vector<int> label = connected_components(source_F, n, &component_count);
  r.components.assign(static_cast<size_t>(component_count), SourceComponent());
  for (Index v = 0; v < n; ++v) {
    auto& c = r.components[static_cast<size_t>(label[static_cast<size_t>(v)])];
    ++c.vertex_count;
    c.covered_fraction += projection.covered[static_cast<size_t>(v)];
  }
  for (Index f = 0; f < source_F.rows(); ++f) ++r.components[static_cast<size_t>(label[static_cast<size_t>(source_F(f, 0))])].face_count;
  // A part other than the one the reference mostly lies on that is covered only in places
  // (an eyeball behind the lid opening, teeth behind the lips) is left whole: its covered
  // vertices are where it passes close to the reference, not where it is the reference.
  size_t main_part = 0;
  for (size_t k = 0; k < r.components.size(); ++k) {
    if (r.components[k].covered_fraction > r.components[main_part].covered_fraction) main_part = k;
  }
  std::vector<std::uint8_t> leave(r.components.size(), 0);
  for (size_t k = 0; k < r.components.size(); ++k) {
    auto& c = r.components[k];
    c.covered_fraction /= static_cast<double>(std::max<Index>(c.vertex_count, 1));
    if (k != main_part && c.covered_fraction < options.min_component_coverage) {
      leave[k] = 1;
      c.covered_fraction = 0.0;
    }
    c.fitted = c.covered_fraction > 0.0;
  }
  for (Index v = 0; v < n; ++v) {
    if (leave[static_cast<size_t>(label[static_cast<size_t>(v)])] && projection.covered[static_cast<size_t>(v)]) {
      projection.covered[static_cast<size_t>(v)] = 0;
      --covered;
    }
  }
  r.covered_fraction = static_cast<double>(covered) / static_cast<double>(n);

  // Quality gates.
  std::ostringstream figures;
  figures << "alignment score " << fit.alignment_score << " (limit " << options.max_alignment_score
          << "), reference matched " << 100.0 * r.matched_fraction << " % (at least "
          << 100.0 * options.min_matched_fraction << " %), residual p95 " << p95 / h
          << " reference edge lengths (limit " << options.max_residual_p95 << "), median "
          << median / h << ", source covered " << 100.0 * r.covered_fraction << " %, flipped triangles "
          << r.flipped_triangles << " (at most " << 100.0 * options.max_flipped_fraction
          << " %), deformation " << r.deformation << " of the reference's radius (limit "
          << options.max_deformation << ")";
  r.quality = figures.str();
  r.accepted = !(fit.poor || covered == 0);
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - fit.start).count();
  return Correspondence(std::move(projection.triangles), std::move(projection.barycentric),
                        std::move(projection.covered), fit.sim, fit.sim.to_source(X), Faces(reference_F));
}

Correspondence fit_once(const VerticesRef& source_V, const FacesRef& source_F, const MatchSurface& source,
                        const FitReference& reference, const std::vector<int>& source_landmarks,
                        const std::vector<int>& reference_landmarks, const FitOptions& options,
                        const AlignmentResult& start_alignment, FitReport* report) {
  return finish_fit(fit_surface(source_V, source_F, source, reference, source_landmarks, reference_landmarks, options,
                                start_alignment),
                    source_F, reference, options, report);
}

/// The fit from the better of the two starts (align_for_fit): the principal axes alone, and with
/// the placements found from the source's own geometry. Where both put the reference in the
/// same place (a source shaped like the reference) the fit runs once, as before the geometric
/// start existed; where they differ (a head or a body, whose principal axes are not a face
/// region's; a cropped face the profile tilts) both run and the one that passes its gates, with
/// the lighter load on them, is kept.
Correspondence fit_best(const VerticesRef& source_V, const FacesRef& source_F, const FitReference& reference,
                        const std::vector<int>& source_landmarks,
                        const std::vector<int>& reference_landmarks, const FitOptions& options,
                        FitReport* report) {
  const auto start = std::chrono::steady_clock::now();
  validate_fit_input(source_V, source_F, reference, source_landmarks, reference_landmarks, options);
  FitReport local;
  if (!report) report = &local;
  // the report's seconds: the whole fit, alignments included
  struct Clock {
    std::chrono::steady_clock::time_point start;
    FitReport* report;
    ~Clock() { report->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); }
  } clock{start, report};
  // the source's side, once for both starts and their fits
  const MatchSurface source(source_V, source_F);
  MeshMoments source_moments;
  try {
    source_moments = mesh_moments(source_V, source_F);
  } catch (const std::invalid_argument&) {
    throw std::invalid_argument("source_F: the source has zero area; nothing to fit onto");
  }
  const AlignmentResult axes = align_for_fit(source_V, source_F, source, source_moments, reference, source_landmarks,
                                             reference_landmarks, options, false);
  if (source_landmarks.size() >= 3 || options.profile_starts <= 0) {
    return fit_once(source_V, source_F, source, reference, source_landmarks, reference_landmarks, options, axes,
                    report);
  }
  const AlignmentResult geometric = align_for_fit(source_V, source_F, source, source_moments, reference,
                                                  source_landmarks, reference_landmarks, options, true);
  if (same_placement(axes.similarity, geometric.similarity, reference.vertices(), reference.moments().rms_radius,
                     kSamePlacement)) {
    return fit_once(source_V, source_F, source, reference, source_landmarks, reference_landmarks, options, axes,
                    report);
  }
  // The two fits are independent: with two threads or more they run side by side, the threads
  // shared between them (a fit's result does not depend on its thread count, so this changes no
  // answer; its serial parts, the factorizations, then overlap). One thread: one after the other.
  // Only the surface stages run for both: the source is projected (every vertex of it, most of
  // a second at 500k) onto the one kept, with all the threads.
  std::optional<SurfaceFit> from_axes, from_geometry;
  const int threads = detail::resolve_thread_count(options.threads);
  if (threads >= 2) {
    FitOptions first = options, second = options;
    first.threads = threads / 2;
    second.threads = threads - threads / 2;
    std::exception_ptr failed_first, failed_second;
    std::thread beside([&] {
      try {
        from_axes.emplace(fit_surface(source_V, source_F, source, reference, source_landmarks, reference_landmarks,
                                      first, axes));
      } catch (...) {
        failed_first = std::current_exception();
      }
    });
    try {
      from_geometry.emplace(fit_surface(source_V, source_F, source, reference, source_landmarks, reference_landmarks,
                                        second, geometric));
    } catch (...) {
      failed_second = std::current_exception();
    }
    beside.join();
    if (failed_first) std::rethrow_exception(failed_first);
    if (failed_second) std::rethrow_exception(failed_second);
  } else {
    from_axes.emplace(fit_surface(source_V, source_F, source, reference, source_landmarks, reference_landmarks,
                                  options, axes));
    from_geometry.emplace(fit_surface(source_V, source_F, source, reference, source_landmarks, reference_landmarks,
                                      options, geometric));
  }
  const int iterations = from_axes->report.iterations + from_geometry->report.iterations;
  const Index reference_faces = reference.faces().rows();
  // The one that passes its gates, else the lighter load on them. Chosen before the projection
  // on the gates that need none: the same choice as after it unless the one chosen then turns
  // out to cover none of the source (its last gate), and then both are projected and chosen again.
  const double geometry_load = gate_load(from_geometry->report, options, reference_faces);
  const double axes_load = gate_load(from_axes->report, options, reference_faces);
  const auto geometry_wins = [&](bool geometry_accepted, bool axes_accepted) {
    return geometry_accepted != axes_accepted ? geometry_accepted : geometry_load < axes_load;
  };
  const bool take_geometry = geometry_wins(!from_geometry->poor, !from_axes->poor);
  const SurfaceFit& chosen = take_geometry ? *from_geometry : *from_axes;
  const SurfaceFit& other = take_geometry ? *from_axes : *from_geometry;
  FitReport chosen_report;
  Correspondence kept = finish_fit(chosen, source_F, reference, options, &chosen_report);
  if (!chosen.poor && !chosen_report.accepted && !other.poor) {
    // the chosen fit covers none of the source: the other, projected too, may pass
    FitReport other_report;
    Correspondence second = finish_fit(other, source_F, reference, options, &other_report);
    const bool geometry_accepted = take_geometry ? chosen_report.accepted : other_report.accepted;
    const bool axes_accepted = take_geometry ? other_report.accepted : chosen_report.accepted;
    if (geometry_wins(geometry_accepted, axes_accepted) != take_geometry) {
      other_report.iterations = iterations;
      *report = other_report;
      return second;
    }
  }
  chosen_report.iterations = iterations;
  *report = chosen_report;
  return kept;
}

/// Interior edges whose two triangles run through them the same way (inconsistent winding).
Index inconsistent_edges(const FacesRef& F) {
  std::vector<std::pair<std::int64_t, int>> directed;  // key a·2³² + b (a < b), +1 for a→b, −1 for b→a
  directed.reserve(static_cast<size_t>(3 * F.rows()));
  for (Index f = 0; f < F.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const std::int64_t a = F(f, k), b = F(f, (k + 1) % 3);
      if (a == b) continue;
      directed.emplace_back(std::min(a, b) * (std::int64_t(1) << 32) + std::max(a, b), a < b ? 1 : -1);
    }
  }
  std::sort(directed.begin(), directed.end());
  Index bad = 0;
  for (size_t i = 0; i + 1 < directed.size();) {
    size_t j = i + 1;
    while (j < directed.size() && directed[j].first == directed[i].first) ++j;
    if (j - i == 2 && directed[i].second == directed[i + 1].second) ++bad;
    i = j;
  }
  return bad;
}

}  // namespace

Correspondence fit_correspondence(const VerticesRef& source_V, const FacesRef& source_F,
                                  const VerticesRef& reference_V, const FacesRef& reference_F,
                                  const std::vector<int>& source_landmarks,
                                  const std::vector<int>& reference_landmarks,
                                  const FitOptions& options, FitReport* report) {
  validate_vertices(source_V, "source_V");
  validate_faces(source_F, source_V.rows(), "source_F");
  const FitReference reference(reference_V, reference_F, options);
  return fit_correspondence(source_V, source_F, reference, source_landmarks, reference_landmarks, options, report);
}

Correspondence fit_correspondence(const VerticesRef& source_V, const FacesRef& source_F, const FitReference& reference,
                                  const std::vector<int>& source_landmarks,
                                  const std::vector<int>& reference_landmarks,
                                  const FitOptions& options, FitReport* report) {
  const Faces& reference_F = reference.faces();
  // The fit runs on the source in its own canonical pose (canonical_pose.hpp), so a moved,
  // rotated or rescaled copy of a source gets the same fit, moved with it.
  validate_vertices(source_V, "source_V");
  validate_faces(source_F, source_V.rows(), "source_F");
  const detail::CanonicalPose canonical = detail::canonical_pose(source_V, source_F);
  FitReport first;
  Correspondence result = fit_best(canonical.vertices, source_F, reference, source_landmarks,
                                   reference_landmarks, options, &first);
  if (!first.accepted) {
    // A source whose triangles all wind the other way (normals inward) fails every normal
    // test: try it turned out. The correspondence does not depend on the source's winding
    // except through its normals, so the result stands for the source as given.
    Faces flipped(source_F.rows(), 3);
    flipped.col(0) = source_F.col(0);
    flipped.col(1) = source_F.col(2);
    flipped.col(2) = source_F.col(1);
    FitReport second;
    Correspondence turned = fit_best(canonical.vertices, flipped, reference, source_landmarks,
                                     reference_landmarks, options, &second);
    second.seconds += first.seconds;
    second.iterations += first.iterations;
    if (second.accepted) {
      second.source_reoriented = true;
      result = std::move(turned);
      first = std::move(second);
    } else {
      first.seconds = second.seconds;
      first.iterations = second.iterations;
    }
  }
  // Back from the canonical pose: source = P(canonical), canonical ≈ s R reference + t.
  const Similarity& pose = canonical.pose;
  const Similarity& fitted = result.similarity();
  Similarity similarity;
  similarity.scale = pose.scale * fitted.scale;
  similarity.rotation = pose.rotation * fitted.rotation;
  similarity.translation = pose.scale * (pose.rotation * fitted.translation) + pose.translation;
  first.scale = similarity.scale;
  first.residual_median *= pose.scale;
  first.residual_p95 *= pose.scale;
  result = Correspondence(std::vector<int>(result.reference_triangles()), Vertices(result.barycentric()),
                          std::vector<std::uint8_t>(result.covered()), similarity,
                          pose.to_source(result.fitted_reference()), Faces(reference_F));
  if (report) *report = first;
  if (!first.accepted && !options.force) {
    const Index inconsistent = inconsistent_edges(source_F);
    const std::string orientation =
        inconsistent > 0 ? " The source's triangles are not consistently oriented (" + std::to_string(inconsistent) +
                               " edges are run through the same way by both their triangles): orient them "
                               "consistently and try again."
                         : std::string();
    throw std::invalid_argument(
        "source_V: the reference could not be fitted onto this source (it does not look like the "
        "reference's surface, or too little of it is there): " + first.quality +
        (source_landmarks.empty() ? ". Pass force=True to accept the fit anyway, or give landmarks."
                                  : ". Pass force=True to accept the fit anyway, or check the landmarks.") +
        orientation);
  }
  return result;
}

}  // namespace blendcore
