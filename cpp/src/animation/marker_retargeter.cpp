#include "blendcore/animation/marker_retargeter.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "blendcore/animation/bounded_least_squares.hpp"
#include "blendcore/animation/stable_markers.hpp"
#include "blendcore/animation/symmetric_smoothing.hpp"
#include "blendcore/io/validation.hpp"
#include "utilities/parallel.hpp"

namespace blendcore {

RetargetMethod retarget_method_from_string(const std::string& name) {
  if (name == "least-squares") return RetargetMethod::LeastSquares;
  if (name == "deng2006") return RetargetMethod::Deng2006;
  throw std::invalid_argument("method must be \"least-squares\" or \"deng2006\", got \"" + name + "\"");
}

std::string to_string(RetargetMethod method) {
  return method == RetargetMethod::LeastSquares ? "least-squares" : "deng2006";
}

Smoothing smoothing_from_string(const std::string& name) {
  if (name == "causal") return Smoothing::Causal;
  if (name == "symmetric") return Smoothing::Symmetric;
  throw std::invalid_argument("smoothing must be \"causal\" or \"symmetric\", got \"" + name + "\"");
}

std::string to_string(Smoothing smoothing) {
  return smoothing == Smoothing::Causal ? "causal" : "symmetric";
}

namespace {

bool marker_present(const Eigen::Ref<const RowMatrixXd>& frames, Index row) {
  return !std::isnan(frames(row, 0)) && !std::isnan(frames(row, 1)) && !std::isnan(frames(row, 2));
}

void check_weight_option(double value, const char* name) {
  if (!std::isfinite(value) || value < 0.0) {
    std::ostringstream out;
    out << name << " must be finite and >= 0, got " << value;
    throw std::invalid_argument(out.str());
  }
}

/// The performer's neutral markers (m, 3), checked: shape and finite values.
RowMatrixXd checked_performer_neutral(const RowMatrixXd& performer_neutral, Index m) {
  if (performer_neutral.rows() != m || performer_neutral.cols() != 3) {
    throw std::invalid_argument("performer_neutral must have shape (" + std::to_string(m) + ", 3), got " +
                                shape_string(performer_neutral.rows(), performer_neutral.cols()));
  }
  validate_vertices(performer_neutral, "performer_neutral");
  return performer_neutral;
}

}  // namespace

/// What the per-frame pass leaves for the symmetric smoother, frames [begin, end) of a range.
struct FrameRecords {
  Eigen::MatrixXd d;                  // (3m, N): the frame in the rest frame minus the rest markers
  Eigen::MatrixXd w;                  // (k, N): the per-frame (causal) weights
  std::vector<BoxBound> bounds;       // (k·N): their partition
  std::vector<std::uint8_t> present;  // (m·N): markers used (present and not rejected)
};

struct MarkerRetargeter::Impl {
  RetargetMethod method = RetargetMethod::LeastSquares;
  Smoothing smoothing = Smoothing::Causal;
  Index chunk = kChunkFrames;   // frames a chunk (the whole take when 0)
  Index m = 0, k = 0;
  std::vector<int> markers;
  std::vector<int> stable;
  int min_markers = 0;
  RowMatrixXd rest;             // (m, 3): what the rigid fit is onto
  RowMatrixXd rest_stable;      // (s, 3)
  RigidFitOptions rigid;
  int refinements = 1;
  bool reject_outliers = false;
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();  // the rest markers' centroid
  double radius = 1.0;                               // their RMS distance from it
  Eigen::Matrix<double, 3, Eigen::Dynamic> present_row_sum;  // Σ_i A_i (3 by k), all markers
  // least-squares
  Eigen::MatrixXd A;            // (3m, k)
  Eigen::MatrixXd normal;       // AᵀA + ridge
  Eigen::MatrixXd normal_temporal;  // AᵀA + ridge + λ_t I
  double scale = 0.0, temporal = 0.0, sparsity = 0.0, ridge = 0.0;
  Eigen::VectorXd temporal_j, sparsity_j;  // λ_t and λ_s per shape
  // deng2006
  std::optional<CrossMapping> mapping;
  Index key_poses = 0;
  double performer_scale = 1.0;  // least-squares with a performer's neutral: c of rig ≈ c·R0·p + t0

  /// One frame's rigid motion, onto `rest`; the stable markers' presence was checked.
  RigidMotion rigid_fit(const Eigen::Ref<const RowMatrixXd>& frames, Index t) const {
    RowMatrixXd observed(static_cast<Index>(stable.size()), 3);
    for (size_t i = 0; i < stable.size(); ++i) observed.row(static_cast<Index>(i)) = frames.row(t * m + stable[i]);
    const std::string what = "frames[" + std::to_string(t) + "]";
    return fit_rigid_motion(rest_stable, observed, rigid, what.c_str());
  }

  void check_frames(const Eigen::Ref<const RowMatrixXd>& frames, Index T) const;
  /// Frames [first, end) solved one after the other (causal); rows t − offset of `out` get
  /// frames [begin, end), and `records` (when given) what the smoother needs of them.
  void solve_range(const Eigen::Ref<const RowMatrixXd>& frames, Index first, Index begin, Index end,
                   MarkerSolution& out, Index offset, FrameRecords* records) const;
  /// The symmetric smoother over frames [begin, end) of a take of T frames (with kSmoothingOverlap
  /// frames each side whose results are dropped): rows [begin, end) of `out`.
  void solve_symmetric(const Eigen::Ref<const RowMatrixXd>& frames, Index T, Index begin, Index end,
                       MarkerSolution& out) const;
  /// `base` (AᵀA + ridge, + λ_t I for the causal term) over the markers `present` marks (m):
  /// `base` itself when all are, else `own` (downdated by the missing rows, or rebuilt from the
  /// present ones when fewer are present than missing).
  const Eigen::MatrixXd& normal_of(const std::uint8_t* present, const Eigen::MatrixXd& base,
                                   Eigen::MatrixXd& own) const;
};

const Eigen::MatrixXd& MarkerRetargeter::Impl::normal_of(const std::uint8_t* present, const Eigen::MatrixXd& base,
                                                        Eigen::MatrixXd& own) const {
  Index absent = 0;
  for (Index i = 0; i < m; ++i) absent += !present[i];
  if (absent == 0) return base;
  if (absent <= m - absent) {  // downdate by the missing rows
    own = base;
    for (Index i = 0; i < m; ++i) {
      if (present[i]) continue;
      const auto rows = A.middleRows(3 * i, 3);
      own.noalias() -= rows.transpose() * rows;
    }
  } else {  // fewer present than missing: build it from the present rows
    own = base - A.transpose() * A;
    for (Index i = 0; i < m; ++i) {
      if (!present[i]) continue;
      const auto rows = A.middleRows(3 * i, 3);
      own.noalias() += rows.transpose() * rows;
    }
  }
  return own;
}

void MarkerRetargeter::Impl::check_frames(const Eigen::Ref<const RowMatrixXd>& frames, Index T) const {
  for (Index t = 0; t < T; ++t) {
    int present = 0, stable_present = 0;
    for (Index i = 0; i < m; ++i) {
      const Index row = t * m + i;
      for (int c = 0; c < 3; ++c) {
        if (std::isinf(frames(row, c))) {
          std::ostringstream out;
          out << "frames[" << t << "] has an infinite coordinate at marker " << i
              << " (NaN marks a missing marker; infinity is not allowed)";
          throw std::invalid_argument(out.str());
        }
      }
      present += marker_present(frames, row);
    }
    for (int s : stable) stable_present += marker_present(frames, t * m + s);
    if (present < min_markers) {
      std::ostringstream out;
      out << "frames[" << t << "] has " << present << " of " << m << " markers present (" << (m - present)
          << " missing); at least min_markers = " << min_markers << " are needed";
      throw std::invalid_argument(out.str());
    }
    if (stable_present < kMinRigidMarkers) {
      std::ostringstream out;
      out << "frames[" << t << "] has " << stable_present << " of its " << stable.size()
          << " stable markers present; the head's rigid fit needs at least " << kMinRigidMarkers;
      throw std::invalid_argument(out.str());
    }
  }
}

namespace {

/// [u]×, the cross-product matrix: [u]× v = u × v.
Eigen::Matrix3d cross_matrix(const Eigen::Vector3d& u) {
  Eigen::Matrix3d M;
  M << 0.0, -u(2), u(1), u(2), 0.0, -u(0), -u(1), u(0), 0.0;
  return M;
}

}  // namespace

void MarkerRetargeter::Impl::solve_range(const Eigen::Ref<const RowMatrixXd>& frames, Index first,
                                         Index begin, Index end, MarkerSolution& out, Index offset,
                                         FrameRecords* records) const {
  // Frames [first, begin) are the warm-up: solved for their temporal term and warm start only.
  const Index unknowns = k + 6;  // the weights, then the head's update (ω, τ)
  Eigen::VectorXd w = Eigen::VectorXd::Zero(k), previous = Eigen::VectorXd::Zero(k);
  Eigen::VectorXd z = Eigen::VectorXd::Zero(unknowns);
  std::vector<BoxBound> bounds(static_cast<size_t>(k), BoxBound::Lower);
  std::vector<BoxBound> joint_bounds(static_cast<size_t>(unknowns), BoxBound::Lower);
  BoxQpWorkspace workspace;
  Eigen::VectorXd c(k), cj(unknowns), residual(3 * m), d(3 * m), predicted(3 * m), coefficients;
  Eigen::MatrixXd Q, J(unknowns, unknowns);
  Eigen::Matrix<double, 3, Eigen::Dynamic> row_sum(3, k);
  std::vector<std::uint8_t> present(static_cast<size_t>(m));
  for (Index t = first; t < end; ++t) {
    Index missing = 0;
    for (Index i = 0; i < m; ++i) {
      present[static_cast<size_t>(i)] = marker_present(frames, t * m + i);
      missing += !present[static_cast<size_t>(i)];
    }
    Index present_count = m - missing;
    const auto frame = frames.middleRows(t * m, m);
    // least-squares: the frame's system (the normal matrix without the missing rows)
    const bool has_previous = t > first;
    const Eigen::MatrixXd* system = has_previous ? &normal_temporal : &normal;
    const auto build_system = [&]() {
      system = has_previous ? &normal_temporal : &normal;
      if (method != RetargetMethod::LeastSquares || present_count == m) return;
      system = &normal_of(present.data(), *system, Q);
    };
    build_system();
    Index rejected = 0;
    RigidMotion motion = rigid_fit(frames, t);
    const auto to_rest = [&]() {  // d: the frame in the rest frame, minus the rest positions
      const Eigen::Matrix3d Rt = motion.rotation.transpose();
      for (Index i = 0; i < m; ++i) {
        if (!present[static_cast<size_t>(i)]) {
          d.segment<3>(3 * i).setZero();
          continue;
        }
        d.segment<3>(3 * i) = Rt * (frame.row(i).transpose() - motion.translation) - rest.row(i).transpose();
      }
    };
    double fit_residual = 0.0;
    if (method == RetargetMethod::LeastSquares) {
      // Gauss–Newton on the head's motion and the weights together: the frame in the rest frame,
      // y = Rᵀ(x − t), is moved by a small rotation ω about the markers' centre and a shift τ,
      // y + ω × (y − centre) + τ ≈ rest + A w, and (w, ω, τ) solve one bounded least squares
      // (ω, τ unbounded); R, t take the step; until the step is below 1e-12.
      const RigidMotion start = motion;
      const std::vector<BoxBound> start_bounds = bounds;
      const Eigen::VectorXd start_w = w;
      for (int pass = 0;; ++pass) {
        row_sum = present_row_sum;
        for (Index i = 0; i < m && present_count < m; ++i) {
          if (!present[static_cast<size_t>(i)]) row_sum -= A.middleRows(3 * i, 3);
        }
        for (int step = 0; step < refinements; ++step) {
          to_rest();
          J.topLeftCorner(k, k) = *system;
          Eigen::Matrix<double, Eigen::Dynamic, 3> w_omega = Eigen::Matrix<double, Eigen::Dynamic, 3>::Zero(k, 3);
          Eigen::Matrix3d omega_omega = Eigen::Matrix3d::Zero();
          Eigen::Vector3d u_sum = Eigen::Vector3d::Zero(), c_omega = Eigen::Vector3d::Zero(), c_tau = Eigen::Vector3d::Zero();
          for (Index i = 0; i < m; ++i) {
            if (!present[static_cast<size_t>(i)]) continue;
            const Eigen::Vector3d b = d.segment<3>(3 * i);
            const Eigen::Vector3d u = b + rest.row(i).transpose() - centre;
            const auto a = A.middleRows(3 * i, 3);
            w_omega.col(0) += u(2) * a.row(1).transpose() - u(1) * a.row(2).transpose();
            w_omega.col(1) += u(0) * a.row(2).transpose() - u(2) * a.row(0).transpose();
            w_omega.col(2) += u(1) * a.row(0).transpose() - u(0) * a.row(1).transpose();
            omega_omega += u.squaredNorm() * Eigen::Matrix3d::Identity() - u * u.transpose();
            u_sum += u;
            c_omega += b.cross(u);
            c_tau -= b;
          }
          J.block(0, k, k, 3) = w_omega;
          J.block(0, k + 3, k, 3) = -row_sum.transpose();
          J.block(k, 0, 3, k) = w_omega.transpose();
          J.block(k + 3, 0, 3, k) = -row_sum;
          J.block<3, 3>(k, k) = omega_omega;
          J.block<3, 3>(k, k + 3) = cross_matrix(u_sum);
          J.block<3, 3>(k + 3, k) = cross_matrix(u_sum).transpose();
          J.block<3, 3>(k + 3, k + 3) = static_cast<double>(present_count) * Eigen::Matrix3d::Identity();
          cj.head(k).noalias() = A.transpose() * d;
          if (has_previous) cj.head(k) += temporal_j.cwiseProduct(previous);
          cj.head(k) -= 0.5 * sparsity_j;
          cj.segment<3>(k) = c_omega;
          cj.segment<3>(k + 3) = c_tau;
          z.head(k) = w;
          z.tail(6).setZero();
          for (Index i = 0; i < k; ++i) joint_bounds[static_cast<size_t>(i)] = bounds[static_cast<size_t>(i)];
          solve_unit_box_qp(J, cj, z, joint_bounds, workspace, k);
          w = z.head(k);
          for (Index i = 0; i < k; ++i) bounds[static_cast<size_t>(i)] = joint_bounds[static_cast<size_t>(i)];
          const Eigen::Vector3d omega = z.segment<3>(k), tau = z.segment<3>(k + 3);
          const double angle = omega.norm();
          const Eigen::Matrix3d Rd = angle > 0.0 ? Eigen::AngleAxisd(angle, omega / angle).toRotationMatrix()
                                                 : Eigen::Matrix3d::Identity();
          // y' = centre + Rd (y − centre) + τ = R'ᵀ (x − t') with R' = R Rdᵀ, t' = t + R' (Rd c − c − τ)
          const Eigen::Matrix3d R_next = motion.rotation * Rd.transpose();
          motion.translation += R_next * (Rd * centre - centre - tau);
          motion.rotation = R_next;
          if (angle < 1e-12 && tau.norm() < 1e-12 * radius) break;
        }
        // the weights at the final head motion (what is reported is what they were solved with)
        to_rest();
        c.noalias() = A.transpose() * d;
        if (has_previous) c += temporal_j.cwiseProduct(previous);
        c -= 0.5 * sparsity_j;
        // *system is the weights' block of the joint system just solved: its factor's leading
        // block serves the first free-block solve when the free weights are the same
        workspace.leading_block_of_last = refinements > 0;
        solve_unit_box_qp(*system, c, w, bounds, workspace);
        if (pass == 1 || !reject_outliers) break;
        // Markers the fit cannot explain (mislabelled, or knocked off the face): a residual above
        // 5 σ̂, σ̂ = 1.4826 · median residual (kept above 1e-6 of the markers' RMS radius); with
        // Gaussian noise a 3-D residual that large has odds below 1e-20. They are dropped (at
        // most down to min_markers present, the largest first) and the frame solved again.
        residual.noalias() = A * w - d;
        std::vector<std::pair<double, Index>> errors;
        for (Index i = 0; i < m; ++i) {
          if (present[static_cast<size_t>(i)]) errors.emplace_back(residual.segment<3>(3 * i).norm(), i);
        }
        std::vector<std::pair<double, Index>> sorted = errors;
        const size_t mid = sorted.size() / 2;
        std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(mid), sorted.end());
        const double sigma = std::max(1.4826 * sorted[mid].first, 1e-6 * radius);
        std::sort(errors.begin(), errors.end(), [](const auto& a, const auto& b) {
          return a.first > b.first || (a.first == b.first && a.second < b.second);
        });
        for (const auto& [error, i] : errors) {
          if (error <= 5.0 * sigma || present_count <= min_markers) break;
          present[static_cast<size_t>(i)] = 0;
          --present_count;
          ++rejected;
        }
        if (rejected == 0) break;
        build_system();
        motion = start;
        bounds = start_bounds;
        w = start_w;
      }
      predicted.noalias() = A * w;
      previous = w;
      if (t < begin) continue;
      if (records) {
        const Index r = t - begin;
        records->d.col(r) = d;
        records->w.col(r) = w;
        std::copy(bounds.begin(), bounds.end(), records->bounds.begin() + r * k);
        std::copy(present.begin(), present.end(), records->present.begin() + r * m);
      }
      residual.noalias() = predicted - d;
      double sum = 0.0;
      for (Index i = 0; i < m; ++i) {
        if (present[static_cast<size_t>(i)]) sum += residual.segment<3>(3 * i).squaredNorm();
      }
      fit_residual = std::sqrt(sum / static_cast<double>(present_count));
    } else {
      to_rest();
      fit_residual = mapping->coefficients(d, present, coefficients);
      w = mapping->weights(coefficients);
    }
    if (t < begin) continue;
    const Index row = t - offset;
    out.weights.row(row) = w.transpose();
    for (int r = 0; r < 3; ++r) {
      for (int col = 0; col < 3; ++col) out.head_rotation(row, 3 * r + col) = motion.rotation(r, col);
    }
    out.head_translation.row(row) = motion.translation.transpose();
    out.residual(row) = fit_residual;
    out.missing(row) = static_cast<int>(missing);
    out.rejected(row) = static_cast<int>(rejected);
  }
}

void MarkerRetargeter::Impl::solve_symmetric(const Eigen::Ref<const RowMatrixXd>& frames, Index T, Index begin,
                                             Index end, MarkerSolution& out) const {
  // The head's motion and each frame's rows: the causal per-frame pass over the chunk and its
  // overlap on both sides (itself after its warm-up), whose weights and partitions are also the
  // smoother's warm start.
  const Index lo = std::max<Index>(0, begin - kSmoothingOverlap), hi = std::min(T, end + kSmoothingOverlap);
  const Index first = std::max<Index>(0, lo - kWarmupFrames), N = hi - lo;
  MarkerSolution local;
  local.weights.resize(N, k);
  local.head_rotation.resize(N, 9);
  local.head_translation.resize(N, 3);
  local.residual.resize(N);
  local.missing.resize(N);
  local.rejected.resize(N);
  FrameRecords records;
  records.d.resize(3 * m, N);
  records.w.resize(k, N);
  records.bounds.resize(static_cast<size_t>(k * N));
  records.present.resize(static_cast<size_t>(m * N));
  solve_range(frames, first, lo, hi, local, lo, &records);
  // The take's problem at that fixed motion: G_t = A_tᵀA_t + ridge (frame t's present rows),
  // c_t = A_tᵀ d_t − λ_s / 2 (d_t is 0 at the rows dropped), λ = λ_t.
  std::vector<Eigen::MatrixXd> own(static_cast<size_t>(N));
  std::vector<const Eigen::MatrixXd*> G(static_cast<size_t>(N));
  for (Index t = 0; t < N; ++t) {
    G[static_cast<size_t>(t)] = &normal_of(records.present.data() + t * m, normal, own[static_cast<size_t>(t)]);
  }
  Eigen::MatrixXd c = A.transpose() * records.d;
  c.array().colwise() -= 0.5 * sparsity_j.array();
  Eigen::MatrixXd w;
  SmoothingWorkspace workspace;
  solve_smoothing_qp(G, c, temporal, w, records.bounds, workspace);
  Eigen::VectorXd residual(3 * m);
  for (Index t = begin; t < end; ++t) {
    const Index r = t - lo;
    out.weights.row(t) = w.col(r).transpose();
    out.head_rotation.row(t) = local.head_rotation.row(r);
    out.head_translation.row(t) = local.head_translation.row(r);
    out.missing(t) = local.missing(r);
    out.rejected(t) = local.rejected(r);
    residual.noalias() = A * w.col(r) - records.d.col(r);
    double sum = 0.0;
    Index used = 0;
    for (Index i = 0; i < m; ++i) {
      if (!records.present[static_cast<size_t>(r * m + i)]) continue;
      sum += residual.segment<3>(3 * i).squaredNorm();
      ++used;
    }
    out.residual(t) = std::sqrt(sum / static_cast<double>(used));
  }
}

MarkerRetargeter::MarkerRetargeter(const VerticesRef& neutral, const VerticesRef& targets,
                                   Index target_count, const std::vector<int>& marker_vertices,
                                   MarkerRetargeterOptions options) {
  auto impl = std::make_unique<Impl>();
  validate_vertices(neutral, "neutral");
  const Index n = neutral.rows();
  if (target_count < 1) {
    throw std::invalid_argument("targets: a rig without targets (k = 0); marker solving needs at least one");
  }
  if (targets.cols() != 3 || targets.rows() != target_count * n) {
    throw std::invalid_argument("targets must have shape (k, " + std::to_string(n) +
                                ", 3) (the neutral's vertex count), got " + std::to_string(target_count) +
                                " blocks of " + shape_string(targets.rows() / std::max<Index>(target_count, 1),
                                                             targets.cols()));
  }
  for (Index j = 0; j < target_count; ++j) {
    const std::string name = "targets[" + std::to_string(j) + "]";
    validate_vertices(targets.middleRows(j * n, n), name.c_str());
  }
  const Index m = static_cast<Index>(marker_vertices.size());
  if (m < 4) {
    throw std::invalid_argument("marker_vertices must hold at least 4 markers (3 for the head's rigid "
                                "fit and one more), got " + std::to_string(m));
  }
  std::vector<int> seen(static_cast<size_t>(n), -1);
  for (Index i = 0; i < m; ++i) {
    const int v = marker_vertices[static_cast<size_t>(i)];
    if (v < 0 || v >= n) {
      throw std::invalid_argument("marker_vertices[" + std::to_string(i) + "] = " + std::to_string(v) +
                                  " is not a vertex index in [0, " + std::to_string(n) + ")");
    }
    if (seen[static_cast<size_t>(v)] >= 0) {
      throw std::invalid_argument("marker_vertices[" + std::to_string(i) + "] = " + std::to_string(v) +
                                  " repeats marker_vertices[" + std::to_string(seen[static_cast<size_t>(v)]) +
                                  "]; each marker needs a vertex of its own");
    }
    seen[static_cast<size_t>(v)] = static_cast<int>(i);
  }
  check_weight_option(options.temporal, "temporal");
  check_weight_option(options.sparsity, "sparsity");
  impl->method = options.method;
  impl->smoothing = options.smoothing;
  if (options.smoothing == Smoothing::Symmetric && options.method != RetargetMethod::LeastSquares) {
    throw std::invalid_argument("smoothing \"symmetric\" is an option of method \"least-squares\" (deng2006 "
                                "maps each frame on its own)");
  }
  if (options.chunk_frames < 0) {
    throw std::invalid_argument("chunk_frames must be >= 0 (0: the whole take as one chunk), got " +
                                std::to_string(options.chunk_frames));
  }
  impl->chunk = options.chunk_frames;
  impl->m = m;
  impl->k = target_count;
  impl->markers = marker_vertices;
  impl->rigid = options.rigid;
  if (options.rigid_refinements < 0 || options.rigid_refinements > 100) {
    throw std::invalid_argument("rigid_refinements must be in [0, 100], got " + std::to_string(options.rigid_refinements));
  }
  impl->refinements = options.rigid_refinements;
  impl->reject_outliers = options.reject_outliers;
  impl->min_markers = options.min_markers < 0 ? static_cast<int>((m + 1) / 2) : options.min_markers;
  if (impl->min_markers < 1 || impl->min_markers > m) {
    throw std::invalid_argument("min_markers must be in [1, " + std::to_string(m) + "] (the marker count), got " +
                                std::to_string(options.min_markers));
  }
  if (!(options.cross_mapping.variance_kept > 0.0 && options.cross_mapping.variance_kept <= 1.0)) {
    throw std::invalid_argument("variance_kept must be in (0, 1]");
  }
  check_weight_option(options.cross_mapping.ridge, "ridge");

  // Stable markers: given, or the least-moving quarter.
  if (options.stable_markers.empty()) {
    impl->stable = least_moving_markers(marker_motion(neutral, targets, target_count, marker_vertices));
  } else {
    std::vector<char> used(static_cast<size_t>(m), 0);
    for (size_t i = 0; i < options.stable_markers.size(); ++i) {
      const int s = options.stable_markers[i];
      if (s < 0 || s >= m) {
        throw std::invalid_argument("stable_markers[" + std::to_string(i) + "] = " + std::to_string(s) +
                                    " is not a marker index in [0, " + std::to_string(m) + ")");
      }
      if (used[static_cast<size_t>(s)]) {
        throw std::invalid_argument("stable_markers[" + std::to_string(i) + "] = " + std::to_string(s) +
                                    " is repeated");
      }
      used[static_cast<size_t>(s)] = 1;
    }
    if (options.stable_markers.size() < static_cast<size_t>(kMinRigidMarkers)) {
      throw std::invalid_argument("stable_markers must name at least " + std::to_string(kMinRigidMarkers) +
                                  " markers (a rotation needs 3), got " +
                                  std::to_string(options.stable_markers.size()));
    }
    impl->stable = options.stable_markers;
  }

  RowMatrixXd rig_markers(m, 3);
  for (Index i = 0; i < m; ++i) rig_markers.row(i) = neutral.row(marker_vertices[static_cast<size_t>(i)]);

  if (impl->method == RetargetMethod::LeastSquares) {
    if (options.key_frames.size() > 0 || options.key_weights.size() > 0) {
      throw std::invalid_argument("key_poses are used by method \"deng2006\" only, not by \"least-squares\"");
    }
    // A performer whose face is not the rig's: the rest is the performer's neutral, and the rig's
    // marker displacements are carried into the performer's frame and size by the similarity
    // that best takes the performer's neutral markers onto the rig's (Umeyama: rig ≈ c·R0·p + t0),
    // so a displacement d on the rig reads as R0ᵀ d / c on the performer.
    Eigen::Matrix3d onto_performer = Eigen::Matrix3d::Identity();
    impl->rest = rig_markers;
    if (options.performer_neutral.size() > 0) {
      impl->rest = checked_performer_neutral(options.performer_neutral, m);
      const Eigen::Matrix4d similarity = Eigen::umeyama(impl->rest.transpose(), rig_markers.transpose(), true);
      const double c = similarity.block<3, 1>(0, 0).norm();
      if (!(std::isfinite(c) && c > 0.0) || !similarity.allFinite()) {
        throw std::invalid_argument("performer_neutral: the markers are degenerate (all in one point or on one "
                                    "line), no similarity takes them onto the rig's markers");
      }
      onto_performer = similarity.block<3, 3>(0, 0).transpose() / (c * c);  // (c·R0)ᵀ / c² = R0ᵀ / c
      impl->performer_scale = c;
    }
    impl->A.resize(3 * m, target_count);
    for (Index j = 0; j < target_count; ++j) {
      for (Index i = 0; i < m; ++i) {
        const Index v = marker_vertices[static_cast<size_t>(i)];
        impl->A.block<3, 1>(3 * i, j) = onto_performer * (targets.row(j * n + v) - neutral.row(v)).transpose();
      }
    }
    const Eigen::MatrixXd gram = impl->A.transpose() * impl->A;
    impl->scale = gram.trace() / static_cast<double>(target_count);
    if (!(impl->scale > 0.0)) {
      throw std::invalid_argument("targets: no target moves any marker vertex (the markers see no motion)");
    }
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(gram, Eigen::EigenvaluesOnly);
    const double largest = eigen.eigenvalues().maxCoeff(), smallest = eigen.eigenvalues().minCoeff();
    impl->ridge = smallest < 1e-10 * largest ? 1e-10 * largest : 0.0;
    impl->temporal = options.temporal * impl->scale;
    impl->sparsity = options.sparsity * impl->scale;
    // One λ for every shape (a shape the markers barely see is pulled harder, relative to its
    // data, than the jaw: what the noise calls for; scaling each by its own ‖A_j‖² measured worse
    // on the ICT rig with 1 mm noise, 0.22 against 0.12 RMS).
    impl->temporal_j = Eigen::VectorXd::Constant(target_count, impl->temporal);
    impl->sparsity_j = Eigen::VectorXd::Constant(target_count, impl->sparsity);
    impl->normal = gram;
    impl->normal.diagonal().array() += impl->ridge;
    impl->normal_temporal = impl->normal;
    impl->normal_temporal.diagonal() += impl->temporal_j;
  } else {
    // deng2006: the key poses, the performer's neutral, the cross-mapping.
    const Index rows = options.key_frames.rows();
    if (rows == 0 && options.key_weights.rows() == 0) {
      throw std::invalid_argument("key_poses: method \"deng2006\" needs key poses (frames (K, m, 3), weights (K, k))");
    }
    if (options.key_frames.cols() != 3 || rows % m != 0) {
      throw std::invalid_argument("key_poses frames must have shape (K, " + std::to_string(m) +
                                  ", 3) (m = the marker count), got " + std::to_string(rows) + " rows of " +
                                  std::to_string(options.key_frames.cols()));
    }
    const Index K = rows / m;
    if (options.key_weights.rows() != K || options.key_weights.cols() != target_count) {
      throw std::invalid_argument("key_poses weights must have shape (" + std::to_string(K) + ", " +
                                  std::to_string(target_count) + ") (key poses, targets), got " +
                                  shape_string(options.key_weights.rows(), options.key_weights.cols()));
    }
    if (K < 2) {
      throw std::invalid_argument("key_poses holds " + std::to_string(K) +
                                  " pose; deng2006 needs at least 2 (the neutral and one expression)");
    }
    for (Index j = 0; j < K; ++j) {
      for (Index s = 0; s < target_count; ++s) {
        const double v = options.key_weights(j, s);
        if (!(v >= 0.0 && v <= 1.0)) {
          std::ostringstream out;
          out << "key_poses weights[" << j << ", " << s << "] = " << v << " is outside [0, 1]";
          throw std::invalid_argument(out.str());
        }
      }
      for (Index i = 0; i < m; ++i) {
        if (!options.key_frames.row(j * m + i).allFinite()) {
          throw std::invalid_argument("key_poses frames[" + std::to_string(j) + "] marker " + std::to_string(i) +
                                      " is missing or not finite; key poses need every marker");
        }
      }
    }
    RowMatrixXd performer;
    if (options.performer_neutral.size() > 0) {
      performer = checked_performer_neutral(options.performer_neutral, m);
    } else {
      Index zero = -1;
      for (Index j = 0; j < K && zero < 0; ++j) {
        if (options.key_weights.row(j).cwiseAbs().maxCoeff() == 0.0) zero = j;
      }
      if (zero < 0) {
        throw std::invalid_argument("performer_neutral: deng2006 needs the performer's neutral: give "
                                    "performer_neutral, or a key pose whose weights are all zero");
      }
      performer = options.key_frames.middleRows(zero * m, m);
    }
    impl->rest = performer;
    impl->key_poses = K;
  }
  impl->centre = impl->rest.colwise().mean().transpose();
  impl->radius = std::max(1e-300, std::sqrt((impl->rest.rowwise() - impl->centre.transpose()).rowwise().squaredNorm().mean()));
  if (impl->method == RetargetMethod::LeastSquares) {
    impl->present_row_sum = Eigen::Matrix<double, 3, Eigen::Dynamic>::Zero(3, target_count);
    for (Index i = 0; i < m; ++i) impl->present_row_sum += impl->A.middleRows(3 * i, 3);
  }
  impl->rest_stable.resize(static_cast<Index>(impl->stable.size()), 3);
  for (size_t i = 0; i < impl->stable.size(); ++i) impl->rest_stable.row(static_cast<Index>(i)) = impl->rest.row(impl->stable[i]);

  if (impl->method == RetargetMethod::Deng2006) {
    const Index K = impl->key_poses;
    RowMatrixXd displacements(K, 3 * m);
    for (Index j = 0; j < K; ++j) {
      const std::string what = "key_poses frames[" + std::to_string(j) + "]";
      RowMatrixXd observed(static_cast<Index>(impl->stable.size()), 3);
      for (size_t i = 0; i < impl->stable.size(); ++i) observed.row(static_cast<Index>(i)) = options.key_frames.row(j * m + impl->stable[i]);
      const RigidMotion motion = fit_rigid_motion(impl->rest_stable, observed, impl->rigid, what.c_str());
      for (Index i = 0; i < m; ++i) {
        const Eigen::Vector3d x = motion.rotation.transpose() *
                                  (options.key_frames.row(j * m + i).transpose() - motion.translation);
        displacements.block<1, 3>(j, 3 * i) = (x - impl->rest.row(i).transpose()).transpose();
      }
    }
    impl->mapping.emplace(displacements, options.key_weights, options.cross_mapping);
  }
  impl_ = std::move(impl);
}

MarkerRetargeter::~MarkerRetargeter() = default;
MarkerRetargeter::MarkerRetargeter(MarkerRetargeter&&) noexcept = default;
MarkerRetargeter& MarkerRetargeter::operator=(MarkerRetargeter&&) noexcept = default;

MarkerSolution MarkerRetargeter::solve_detailed(const Eigen::Ref<const RowMatrixXd>& frames,
                                                Index frame_count, int threads) const {
  const Impl& s = *impl_;
  if (frame_count < 0 || frames.cols() != 3 || frames.rows() != frame_count * s.m) {
    throw std::invalid_argument("frames must have shape (T, " + std::to_string(s.m) +
                                ", 3) (T frames of the " + std::to_string(s.m) + " markers), got " +
                                std::to_string(frames.rows()) + " rows of " + std::to_string(frames.cols()) +
                                " for " + std::to_string(frame_count) + " frames");
  }
  s.check_frames(frames, frame_count);
  MarkerSolution out;
  out.weights.resize(frame_count, s.k);
  out.head_rotation.resize(frame_count, 9);
  out.head_translation.resize(frame_count, 3);
  out.residual.resize(frame_count);
  out.missing.resize(frame_count);
  out.rejected.resize(frame_count);
  const Index size = s.chunk > 0 ? s.chunk : std::max<Index>(1, frame_count);
  const Index chunks = (frame_count + size - 1) / size;
  detail::parallel_tasks(chunks, detail::resolve_thread_count(threads), [&](Index chunk, int) {
    const Index begin = chunk * size;
    const Index end = std::min(frame_count, begin + size);
    if (s.smoothing == Smoothing::Symmetric) {
      s.solve_symmetric(frames, frame_count, begin, end, out);
    } else {
      s.solve_range(frames, std::max<Index>(0, begin - kWarmupFrames), begin, end, out, 0, nullptr);
    }
  });
  return out;
}

RowMatrixXd MarkerRetargeter::solve(const Eigen::Ref<const RowMatrixXd>& frames, Index frame_count,
                                    int threads) const {
  return solve_detailed(frames, frame_count, threads).weights;
}

RetargetMethod MarkerRetargeter::method() const { return impl_->method; }
Smoothing MarkerRetargeter::smoothing() const { return impl_->smoothing; }
Index MarkerRetargeter::chunk_frames() const { return impl_->chunk; }
Index MarkerRetargeter::marker_count() const { return impl_->m; }
Index MarkerRetargeter::target_count() const { return impl_->k; }
const std::vector<int>& MarkerRetargeter::marker_vertices() const { return impl_->markers; }
const std::vector<int>& MarkerRetargeter::stable_markers() const { return impl_->stable; }
int MarkerRetargeter::min_markers() const { return impl_->min_markers; }
double MarkerRetargeter::regularizer_scale() const { return impl_->scale; }
double MarkerRetargeter::temporal_weight() const { return impl_->temporal; }
double MarkerRetargeter::sparsity_weight() const { return impl_->sparsity; }
double MarkerRetargeter::ridge() const { return impl_->ridge; }
Index MarkerRetargeter::pca_components() const { return impl_->mapping ? impl_->mapping->components() : 0; }
double MarkerRetargeter::kernel_width() const { return impl_->mapping ? impl_->mapping->kernel_width() : 0.0; }
Index MarkerRetargeter::key_pose_count() const { return impl_->key_poses; }
const RowMatrixXd& MarkerRetargeter::rest_markers() const { return impl_->rest; }
double MarkerRetargeter::performer_scale() const { return impl_->performer_scale; }

}  // namespace blendcore
