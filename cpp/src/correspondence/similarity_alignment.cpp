// The similarity alignment of a reference onto a source (see the header).
#include "blendcore/correspondence/similarity_alignment.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>

#include "utilities/parallel.hpp"

namespace blendcore {
namespace {

constexpr double kScoreCap = 0.1;  // truncation of the ranking residual (fraction of the radius)

/// Reference vertex indices spread evenly over the vertex list (deterministic).
std::vector<Index> spread_samples(Index n, int count) {
  std::vector<Index> out;
  const Index k = std::min<Index>(n, std::max(count, 1));
  out.reserve(static_cast<size_t>(k));
  for (Index i = 0; i < k; ++i) out.push_back((i * n) / k);
  return out;
}

struct Sampled {
  Vertices points;   // reference frame
  Vertices normals;  // reference frame
};

Sampled sample_reference(const VerticesRef& V, const Vertices& normals, const std::vector<Index>& rows) {
  Sampled s;
  s.points.resize(static_cast<Index>(rows.size()), 3);
  s.normals.resize(static_cast<Index>(rows.size()), 3);
  for (size_t i = 0; i < rows.size(); ++i) {
    s.points.row(static_cast<Index>(i)) = V.row(rows[i]);
    s.normals.row(static_cast<Index>(i)) = normals.row(rows[i]);
  }
  return s;
}

Eigen::Matrix3d skew(const Eigen::Vector3d& w) {
  Eigen::Matrix3d m;
  m << 0, -w.z(), w.y(), w.z(), 0, -w.x(), -w.y(), w.x(), 0;
  return m;
}

struct Evaluation {
  double score = 0.0;
  double median = 0.0;
  double matched = 0.0;
};

/// The other way: source points, matched onto the reference, where the reference reaches.
struct ReverseCheck {
  const MatchSurface* reference = nullptr;
  Sampled source;                      // source frame
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();  // the reference's (reference frame)
  double reach = 0.0;                  // reference units
};

/// The ranking residual of a similarity on the samples: the reference's samples matched onto
/// the source (truncated, a point past the source's rim at a quarter of the cap) and, where
/// `reverse` is given, the mean with the source's samples within the reference's reach matched
/// onto the reference (truncated; one past the reference's rim costs the cap: a part of the
/// face that this placement leaves out), so a placement that slides the face along itself
/// (the brows on the eyes of a cropped face) does not score as well as the right one.
Evaluation evaluate(const Similarity& sim, const Sampled& ref, const MatchSurface& source,
                    double radius, double min_cosine, int threads, const std::vector<Index>& hints,
                    double past_rim_share, const ReverseCheck* reverse) {
  const Vertices P = sim.to_source(ref.points);
  const Vertices N = ref.normals * sim.rotation.transpose();
  const auto matches = source.match_all(P, N, min_cosine, threads, hints);
  Evaluation e;
  std::vector<double> valid;
  double total = 0.0;
  for (const auto& m : matches) {
    // A point whose closest source point is on the source's rim hangs past it (a source
    // narrower than the reference: a face mask): it costs a quarter of the cap, so a reference
    // of the right size, part of it past the rim, is not beaten by one shrunk to fit inside.
    double r = m.boundary && m.normal_compatible ? past_rim_share * kScoreCap : kScoreCap;
    if (m.valid) {
      const double d = m.distance / sim.scale;
      valid.push_back(d);
      r = std::min(d / radius, kScoreCap);
    }
    total += r;
  }
  e.score = total / static_cast<double>(matches.size());
  if (reverse && reverse->reference && reverse->source.points.rows() > 0) {
    const Vertices Q = sim.to_reference(reverse->source.points);
    const Vertices QN = reverse->source.normals * sim.rotation;  // Rᵀ n, row by row
    std::vector<Index> near;
    for (Index i = 0; i < Q.rows(); ++i) {
      if ((Q.row(i).transpose() - reverse->centroid).norm() < reverse->reach) near.push_back(i);
    }
    double back = kScoreCap;
    if (!near.empty()) {
      Vertices P2(static_cast<Index>(near.size()), 3), N2(P2.rows(), 3);
      for (size_t k = 0; k < near.size(); ++k) {
        P2.row(static_cast<Index>(k)) = Q.row(near[k]);
        N2.row(static_cast<Index>(k)) = QN.row(near[k]);
      }
      const auto back_matches = reverse->reference->match_all(P2, N2, min_cosine, threads);
      double sum = 0.0;
      for (const auto& m : back_matches) sum += m.valid ? std::min(m.distance / radius, kScoreCap) : kScoreCap;
      back = sum / static_cast<double>(back_matches.size());
    }
    e.score = 0.5 * (e.score + back);
  }
  e.matched = static_cast<double>(valid.size()) / static_cast<double>(matches.size());
  if (!valid.empty()) {
    auto mid = valid.begin() + static_cast<std::ptrdiff_t>(valid.size() / 2);
    std::nth_element(valid.begin(), mid, valid.end());
    e.median = *mid;
  }
  return e;
}

/// `iterations` steps of scaled trimmed ICP from `sim`; returns the steps taken. hints: the
/// samples' last matched triangles (empty at first), kept up to date: each step's matches
/// start from the last step's (MatchSurface::match; they only speed the search up).
int refine(Similarity& sim, const Sampled& ref, const MatchSurface& source, int iterations,
           double trim, double min_cosine, int threads, double min_scale, double max_scale,
           std::vector<Index>& hints) {
  const Index n = ref.points.rows();
  int steps = 0;
  for (int it = 0; it < iterations; ++it, ++steps) {
    const Vertices P = sim.to_source(ref.points);
    const Vertices N = ref.normals * sim.rotation.transpose();
    // Early steps accept any orientation that is not opposite; later ones the given cosine.
    const double cosine = it < iterations / 2 ? -1.0 : min_cosine;
    const auto matches = source.match_all(P, N, cosine, threads, hints);
    hints.resize(matches.size());
    for (size_t i = 0; i < matches.size(); ++i) hints[i] = matches[i].face;
    std::vector<double> d;
    for (const auto& m : matches) {
      if (m.valid) d.push_back(m.distance);
    }
    if (d.size() < 7) break;
    const size_t keep = std::max<size_t>(7, static_cast<size_t>(trim * static_cast<double>(d.size())));
    std::vector<double> sorted = d;
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(keep - 1), sorted.end());
    const double threshold = sorted[keep - 1];
    // Centre of the kept points (conditioning of the rotation/scale about it).
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    int count = 0;
    for (Index i = 0; i < n; ++i) {
      const auto& m = matches[static_cast<size_t>(i)];
      if (m.valid && m.distance <= threshold) {
        c += P.row(i).transpose();
        ++count;
      }
    }
    c /= count;
    // Normal equations of Σ (nᵀ(x + δ − q))² + β |x + δ − q|², δ = σ(x − c) + ω×(x − c) + τ.
    constexpr double kPointShare = 0.1;
    Eigen::Matrix<double, 7, 7> A = Eigen::Matrix<double, 7, 7>::Zero();
    Eigen::Matrix<double, 7, 1> b = Eigen::Matrix<double, 7, 1>::Zero();
    for (Index i = 0; i < n; ++i) {
      const auto& m = matches[static_cast<size_t>(i)];
      if (!m.valid || m.distance > threshold) continue;
      const Eigen::Vector3d x = P.row(i).transpose();
      const Eigen::Vector3d y = x - c;
      const Eigen::Vector3d r = x - m.point;
      // δ = J θ with θ = (ω, τ, σ): J = [−[y]×, I, y]
      Eigen::Matrix<double, 3, 7> J;
      J.block<3, 3>(0, 0) = -skew(y);
      J.block<3, 3>(0, 3) = Eigen::Matrix3d::Identity();
      J.col(6) = y;
      const Eigen::Vector3d nq = m.normal;
      const Eigen::Matrix<double, 1, 7> jn = nq.transpose() * J;
      A += jn.transpose() * jn + kPointShare * J.transpose() * J;
      b -= jn.transpose() * nq.dot(r) + kPointShare * J.transpose() * r;
    }
    // Levenberg damping keeps a poorly constrained step (a flat patch) small.
    A.diagonal().array() += 1e-9 * (A.trace() / 7.0 + 1e-300);
    const Eigen::Matrix<double, 7, 1> theta = A.ldlt().solve(b);
    if (!theta.allFinite()) break;
    Eigen::Vector3d omega = theta.head<3>();
    const double angle = omega.norm();
    if (angle > 0.5) omega *= 0.5 / angle;
    const double sigma = std::clamp(theta(6), -0.3, 0.3);
    const Eigen::Matrix3d M =
        omega.norm() > 0 ? Eigen::AngleAxisd(omega.norm(), omega.normalized()).toRotationMatrix()
                         : Eigen::Matrix3d::Identity();
    const double s_step = std::exp(sigma);  // the scale change asked for (clamped below)
    const Eigen::Vector3d tau = theta.segment<3>(3);
    // x ↦ s_step M (x − c) + c + τ applied after the current similarity.
    sim.rotation = M * sim.rotation;
    const double clamped = std::clamp(sim.scale * s_step, min_scale, max_scale);
    const double applied = clamped / sim.scale;
    sim.scale = clamped;
    sim.translation = applied * M * (sim.translation - c) + c + tau;
    // Re-orthonormalise against drift.
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(sim.rotation, Eigen::ComputeFullU | Eigen::ComputeFullV);
    sim.rotation = svd.matrixU() * svd.matrixV().transpose();
    // converged: the step no longer moves anything
    if (angle < 1e-7 && std::abs(sigma) < 1e-7 && tau.norm() < 1e-7 * sim.scale) {
      ++steps;
      break;
    }
  }
  return steps;
}

}  // namespace

MeshMoments mesh_moments(const VerticesRef& V, const FacesRef& F) {
  MeshMoments m;
  Eigen::Vector3d weighted = Eigen::Vector3d::Zero();
  double area = 0.0;
  std::vector<double> areas(static_cast<size_t>(F.rows()));
  for (Index f = 0; f < F.rows(); ++f) {
    const Eigen::Vector3d a = V.row(F(f, 0)).transpose(), b = V.row(F(f, 1)).transpose(),
                          c = V.row(F(f, 2)).transpose();
    const double A = 0.5 * (b - a).cross(c - a).norm();
    areas[static_cast<size_t>(f)] = A;
    weighted += A * (a + b + c) / 3.0;
    area += A;
  }
  if (!(area > 0.0)) throw std::invalid_argument("the mesh has zero area");
  m.area = area;
  m.centroid = weighted / area;
  // Second moment of each triangle (exact for a uniform density): A/12 (Σ d_k d_kᵀ + s sᵀ),
  // d_k the corners minus the centroid, s their sum.
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (Index f = 0; f < F.rows(); ++f) {
    Eigen::Vector3d s = Eigen::Vector3d::Zero();
    Eigen::Matrix3d outer = Eigen::Matrix3d::Zero();
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d d = V.row(F(f, k)).transpose() - m.centroid;
      s += d;
      outer += d * d.transpose();
    }
    C += areas[static_cast<size_t>(f)] / 12.0 * (outer + s * s.transpose());
  }
  C /= area;
  m.rms_radius = std::sqrt(std::max(C.trace(), 0.0));
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(C);
  Eigen::Matrix3d axes;
  for (int k = 0; k < 3; ++k) {
    axes.col(k) = eig.eigenvectors().col(2 - k);  // decreasing
    m.variances(k) = std::max(eig.eigenvalues()(2 - k), 0.0);
  }
  if (axes.determinant() < 0) axes.col(2) *= -1.0;
  m.axes = axes;
  return m;
}

Similarity similarity_from_points(const VerticesRef& from, const VerticesRef& to) {
  if (from.rows() != to.rows() || from.cols() != 3 || to.cols() != 3 || from.rows() < 3) {
    throw std::invalid_argument("a similarity needs at least 3 point pairs of shape (k, 3)");
  }
  const Index k = from.rows();
  const Eigen::RowVector3d mf = from.colwise().mean(), mt = to.colwise().mean();
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  double var = 0.0;
  for (Index i = 0; i < k; ++i) {
    const Eigen::Vector3d a = (from.row(i) - mf).transpose(), b = (to.row(i) - mt).transpose();
    cov += b * a.transpose();
    var += a.squaredNorm();
  }
  cov /= static_cast<double>(k);
  var /= static_cast<double>(k);
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d sv = svd.singularValues();
  if (!(var > 0.0) || !(sv(1) > 1e-9 * sv(0))) {
    throw std::invalid_argument("the landmark points are collinear or coincide: no similarity");
  }
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) D(2, 2) = -1.0;
  Similarity s;
  s.rotation = svd.matrixU() * D * svd.matrixV().transpose();
  s.scale = (sv.asDiagonal() * D).trace() / var;
  s.translation = mt.transpose() - s.scale * s.rotation * mf.transpose();
  return s;
}

AlignmentResult align_similarity(const VerticesRef& reference_V, const FacesRef& reference_F,
                                 const MatchSurface& source, const MeshMoments& source_moments,
                                 const AlignmentOptions& options, const Similarity* initial,
                                 const std::vector<Similarity>& starts) {
  const MeshMoments ref = mesh_moments(reference_V, reference_F);
  const Vertices ref_normals = vertex_normals(reference_V, reference_F);
  const double radius = ref.rms_radius;

  std::vector<Similarity> candidates;
  // The scale may move within a factor scale_range of its start (the radius ratio): a
  // reference shrunk onto a small part of the source (an eyeball) is not a fit.
  const double s_start = initial ? initial->scale : source_moments.rms_radius / ref.rms_radius;
  const double min_scale = s_start / options.scale_range, max_scale = s_start * options.scale_range;
  if (initial) {
    candidates.push_back(*initial);
  } else {
    const double s0 = source_moments.rms_radius / ref.rms_radius;
    // the 24 proper signed permutations
    const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
    for (const auto& p : perms) {
      for (int signs = 0; signs < 8; ++signs) {
        Eigen::Matrix3d P = Eigen::Matrix3d::Zero();
        for (int r = 0; r < 3; ++r) P(r, p[r]) = (signs >> r) & 1 ? -1.0 : 1.0;
        if (P.determinant() < 0) continue;
        // and turned by ±45° about the source's least-variance axis: the principal axes of a
        // nearly round or square surface (a cropped face) can turn freely in its plane
        const bool round = source_moments.variances(0) < options.round_ratio * source_moments.variances(1) ||
                           ref.variances(0) < options.round_ratio * ref.variances(1);
        for (double turn : {0.0, 0.25 * M_PI, -0.25 * M_PI}) {
          if (turn != 0.0 && !round) continue;
          Similarity s;
          s.scale = s0;
          const Eigen::Matrix3d spin =
              Eigen::AngleAxisd(turn, source_moments.axes.col(2)).toRotationMatrix();
          s.rotation = spin * source_moments.axes * P * ref.axes.transpose();
          s.translation = source_moments.centroid - s0 * s.rotation * ref.centroid;
          candidates.push_back(s);
        }
      }
    }
  }

  // every candidate's scale range: the principal-axis ones around the radius ratio, the
  // further starts around their own
  std::vector<std::pair<double, double>> scale_bounds(candidates.size(), {min_scale, max_scale});
  for (const Similarity& s : starts) {
    candidates.push_back(s);
    scale_bounds.emplace_back(s.scale / options.start_scale_range, s.scale * options.start_scale_range);
  }
  AlignmentResult result;
  result.candidates = static_cast<int>(candidates.size());
  const Sampled coarse = sample_reference(reference_V, ref_normals,
                                          spread_samples(reference_V.rows(), options.coarse_samples));
  const Sampled fine = sample_reference(reference_V, ref_normals,
                                        spread_samples(reference_V.rows(), options.fine_samples));
  // The candidates are refined independently, one a thread (each writes its own slots; the
  // queries inside on one thread: a coarse round's 150 samples are a single chunk anyway), and
  // ranked afterwards in their own order: the result does not depend on the thread count.
  const int threads = detail::resolve_thread_count(options.threads);
  // the two-way ranking (evaluate): the reference as a surface, source vertices spread evenly
  const MatchSurface reference_surface(reference_V, reference_F);
  ReverseCheck reverse;
  if (options.reverse_samples > 0) {
    reverse.reference = &reference_surface;
    reverse.source = sample_reference(source.vertices(), source.normals(),
                                      spread_samples(source.vertices().rows(), options.reverse_samples));
    reverse.centroid = ref.centroid;
    reverse.reach = options.reverse_reach * ref.rms_radius;
  }
  std::vector<int> coarse_steps(candidates.size(), 0);
  std::vector<double> coarse_score(candidates.size(), 0.0);
  detail::parallel_tasks(static_cast<Index>(candidates.size()), threads, [&](Index c, int) {
    std::vector<Index> hints;
    coarse_steps[static_cast<size_t>(c)] =
        refine(candidates[static_cast<size_t>(c)], coarse, source, options.coarse_iterations, options.trim,
               options.min_normal_cosine, 1, scale_bounds[static_cast<size_t>(c)].first,
               scale_bounds[static_cast<size_t>(c)].second, hints);
    coarse_score[static_cast<size_t>(c)] =
        evaluate(candidates[static_cast<size_t>(c)], coarse, source, radius, options.min_normal_cosine, 1, hints,
                 options.past_rim_share, options.reverse_samples > 0 ? &reverse : nullptr)
            .score;
  });
  std::vector<std::pair<double, int>> ranked;
  for (size_t c = 0; c < candidates.size(); ++c) {
    result.iterations += coarse_steps[c];
    ranked.emplace_back(coarse_score[c], static_cast<int>(c));
  }
  std::sort(ranked.begin(), ranked.end());  // ties: the lower index (deterministic)
  double best_score = std::numeric_limits<double>::infinity();
  const int fine_count = std::min<int>(options.fine_candidates, static_cast<int>(ranked.size()));
  // The fine round's few candidates likewise, each on its share of the threads.
  const int inner = std::max(1, threads / std::max(fine_count, 1));
  std::vector<Similarity> refined(static_cast<size_t>(std::max(fine_count, 0)));
  std::vector<int> fine_steps(refined.size(), 0);
  std::vector<Evaluation> fine_evaluation(refined.size());
  detail::parallel_tasks(fine_count, threads, [&](Index k, int) {
    const size_t c = static_cast<size_t>(ranked[static_cast<size_t>(k)].second);
    Similarity s = candidates[c];
    std::vector<Index> hints;
    fine_steps[static_cast<size_t>(k)] = refine(s, fine, source, options.fine_iterations, options.trim,
                                                options.min_normal_cosine, inner, scale_bounds[c].first,
                                                scale_bounds[c].second, hints);
    fine_evaluation[static_cast<size_t>(k)] = evaluate(s, fine, source, radius, options.min_normal_cosine, inner, hints,
                                                       options.past_rim_share, options.reverse_samples > 0 ? &reverse : nullptr);
    refined[static_cast<size_t>(k)] = s;
  });
  for (int k = 0; k < fine_count; ++k) {
    result.iterations += fine_steps[static_cast<size_t>(k)];
    const Evaluation& e = fine_evaluation[static_cast<size_t>(k)];
    if (e.score < best_score) {
      best_score = e.score;
      result.similarity = refined[static_cast<size_t>(k)];
      result.score = e.score;
      result.median_residual = e.median;
      result.matched_fraction = e.matched;
    }
  }
  return result;
}

}  // namespace blendcore
