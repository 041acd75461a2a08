#include "blendcore/animation/rigid_head_motion.hpp"

#include <Eigen/LU>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace blendcore {
namespace {

bool row_present(const Eigen::Ref<const RowMatrixXd>& X, Index i) {
  return !std::isnan(X(i, 0)) && !std::isnan(X(i, 1)) && !std::isnan(X(i, 2));
}

double median_of(std::vector<double>& values) {
  const size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(mid), values.end());
  double upper = values[mid];
  if (values.size() % 2 == 1) return upper;
  const double lower = *std::max_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(mid));
  return 0.5 * (lower + upper);
}

}  // namespace

RigidMotion weighted_rigid_fit(const Eigen::Ref<const RowMatrixXd>& rest,
                               const Eigen::Ref<const RowMatrixXd>& observed,
                               const Eigen::Ref<const Eigen::VectorXd>& weights) {
  RigidMotion out;
  double total = 0.0;
  Eigen::Vector3d p_mean = Eigen::Vector3d::Zero(), q_mean = Eigen::Vector3d::Zero();
  for (Index i = 0; i < rest.rows(); ++i) {
    if (!(weights(i) > 0.0)) continue;
    total += weights(i);
    p_mean += weights(i) * rest.row(i).transpose();
    q_mean += weights(i) * observed.row(i).transpose();
    ++out.markers_used;
  }
  if (!(total > 0.0)) return out;
  p_mean /= total;
  q_mean /= total;
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();  // Σ w (p − p̄)(q − q̄)ᵀ
  for (Index i = 0; i < rest.rows(); ++i) {
    if (!(weights(i) > 0.0)) continue;
    H.noalias() += weights(i) * (rest.row(i).transpose() - p_mean) *
                   (observed.row(i).transpose() - q_mean).transpose();
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0.0) D(2, 2) = -1.0;
  out.rotation = svd.matrixV() * D * svd.matrixU().transpose();
  out.translation = q_mean - out.rotation * p_mean;
  double sum = 0.0;
  for (Index i = 0; i < rest.rows(); ++i) {
    if (!(weights(i) > 0.0)) continue;
    sum += (out.rotation * rest.row(i).transpose() + out.translation - observed.row(i).transpose())
               .squaredNorm();
  }
  out.residual_rms = std::sqrt(sum / out.markers_used);
  return out;
}

RigidMotion fit_rigid_motion(const Eigen::Ref<const RowMatrixXd>& rest,
                             const Eigen::Ref<const RowMatrixXd>& observed,
                             const RigidFitOptions& options, const char* what) {
  const Index s = rest.rows();
  Eigen::VectorXd weights(s);
  int present = 0;
  for (Index i = 0; i < s; ++i) {
    weights(i) = row_present(observed, i) ? 1.0 : 0.0;
    present += weights(i) > 0.0;
  }
  if (present < kMinRigidMarkers) {
    throw std::invalid_argument(std::string(what) + " has " + std::to_string(present) + " of its " +
                                std::to_string(s) + " stable markers present; the head's rigid fit "
                                "needs at least " + std::to_string(kMinRigidMarkers));
  }
  RigidMotion fit = weighted_rigid_fit(rest, observed, weights);
  if (!std::isfinite(options.welsch_constant)) return fit;
  // The scale floor: 1e-9 of the rest markers' RMS radius (an exact fit has σ̂ = 0).
  const Eigen::Vector3d centre = rest.colwise().mean().transpose();
  const double radius = std::sqrt((rest.rowwise() - centre.transpose()).rowwise().squaredNorm().mean());
  const double floor = 1e-9 * std::max(radius, std::numeric_limits<double>::min());
  std::vector<double> residuals;
  residuals.reserve(static_cast<size_t>(present));
  Eigen::VectorXd r(s);
  for (int step = 0; step < options.iterations; ++step) {
    residuals.clear();
    for (Index i = 0; i < s; ++i) {
      if (!row_present(observed, i)) continue;
      r(i) = (fit.rotation * rest.row(i).transpose() + fit.translation - observed.row(i).transpose()).norm();
      residuals.push_back(r(i));
    }
    const double sigma = std::max(1.4826 * median_of(residuals), floor);
    const double c = options.welsch_constant * sigma;
    for (Index i = 0; i < s; ++i) {
      if (!row_present(observed, i)) continue;
      const double u = r(i) / c;
      // weights below 1e-300 would underflow to 0 and drop the marker; keep them tiny instead
      weights(i) = std::max(std::exp(-u * u), 1e-300);
    }
    const RigidMotion next = weighted_rigid_fit(rest, observed, weights);
    const double change = (next.rotation - fit.rotation).cwiseAbs().maxCoeff() +
                          (next.translation - fit.translation).norm() / std::max(radius, floor);
    fit = next;
    if (change < 1e-8) break;
  }
  // Report the residual over every present marker (what the weighted fit leaves), not the
  // weighted mean: an outlier shows up in it.
  double sum = 0.0;
  for (Index i = 0; i < s; ++i) {
    if (!row_present(observed, i)) continue;
    sum += (fit.rotation * rest.row(i).transpose() + fit.translation - observed.row(i).transpose()).squaredNorm();
  }
  fit.residual_rms = std::sqrt(sum / present);
  fit.markers_used = present;
  return fit;
}

std::vector<RigidMotion> fit_rigid_head_motion(const Eigen::Ref<const RowMatrixXd>& rest,
                                               const Eigen::Ref<const RowMatrixXd>& frames,
                                               Index frame_count, const std::vector<int>& stable,
                                               const RigidFitOptions& options) {
  const Index m = rest.rows();
  if (rest.cols() != 3) throw std::invalid_argument("rest must have shape (m, 3)");
  if (frames.cols() != 3 || frames.rows() != frame_count * m) {
    throw std::invalid_argument("frames must have shape (T·m, 3) with m = " + std::to_string(m));
  }
  for (size_t i = 0; i < stable.size(); ++i) {
    if (stable[i] < 0 || stable[i] >= m) {
      throw std::invalid_argument("stable[" + std::to_string(i) + "] = " + std::to_string(stable[i]) +
                                  " is not a marker index in [0, " + std::to_string(m) + ")");
    }
  }
  RowMatrixXd rest_s(static_cast<Index>(stable.size()), 3), observed_s(rest_s.rows(), 3);
  for (size_t i = 0; i < stable.size(); ++i) rest_s.row(static_cast<Index>(i)) = rest.row(stable[i]);
  std::vector<RigidMotion> out(static_cast<size_t>(frame_count));
  for (Index t = 0; t < frame_count; ++t) {
    for (size_t i = 0; i < stable.size(); ++i) {
      observed_s.row(static_cast<Index>(i)) = frames.row(t * m + stable[i]);
    }
    const std::string what = "frames[" + std::to_string(t) + "]";
    out[static_cast<size_t>(t)] = fit_rigid_motion(rest_s, observed_s, options, what.c_str());
  }
  return out;
}

}  // namespace blendcore
