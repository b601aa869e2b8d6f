#pragma once
/// \file
/// Rotation error and the PASCAL3D+ pose accuracy summary (Acc@π/6, Acc@π/18, median error).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <span>
#include <vector>

namespace dinemo {

/// Geodesic angle between two rotations, in radians in [0, π]:
/// arccos((tr(R_aᵀ R_b) − 1) / 2), computed as 2 atan2(|v|, |w|) of the relative quaternion, which
/// keeps full precision near 0 and near π where arccos loses half the digits.
/// Returns NaN when either input is not finite.
[[nodiscard]] inline double GeodesicError(const Eigen::Matrix3d& R_a, const Eigen::Matrix3d& R_b) {
  if (!R_a.allFinite() || !R_b.allFinite()) return std::numeric_limits<double>::quiet_NaN();
  const Eigen::Quaterniond q(Eigen::Matrix3d(R_a.transpose() * R_b));
  return 2.0 * std::atan2(q.vec().norm(), std::abs(q.w()));
}

struct PoseAccuracyOptions {
  /// Error assigned to a non-finite (failed) prediction. NeMo's evaluation uses π/2; dinemo keeps
  /// that default so its numbers are comparable, and reports the count separately.
  double failed_error = std::numbers::pi / 2;
};

struct PoseAccuracy {
  std::size_t count = 0;
  std::size_t failed = 0;      ///< non-finite errors, scored as options.failed_error
  double acc_pi_6 = 0.0;       ///< fraction with error < π/6
  double acc_pi_18 = 0.0;      ///< fraction with error < π/18
  double median_deg = 0.0;     ///< median error, degrees
};

/// Summarises rotation errors (radians). An empty input gives count 0 and NaN statistics.
[[nodiscard]] inline PoseAccuracy SummarizeRotationErrors(std::span<const double> errors,
                                                          const PoseAccuracyOptions& options = {}) {
  PoseAccuracy acc;
  acc.count = errors.size();
  if (errors.empty()) {
    acc.acc_pi_6 = acc.acc_pi_18 = acc.median_deg = std::numeric_limits<double>::quiet_NaN();
    return acc;
  }
  std::vector<double> e(errors.begin(), errors.end());
  for (double& x : e) {
    if (!std::isfinite(x)) {
      x = options.failed_error;
      ++acc.failed;
    }
  }
  const auto below = [&](double thr) {
    return static_cast<double>(std::count_if(e.begin(), e.end(), [&](double x) { return x < thr; })) /
           static_cast<double>(e.size());
  };
  acc.acc_pi_6 = below(std::numbers::pi / 6);
  acc.acc_pi_18 = below(std::numbers::pi / 18);
  std::sort(e.begin(), e.end());
  const std::size_t n = e.size();
  const double median = n % 2 ? e[n / 2] : 0.5 * (e[n / 2 - 1] + e[n / 2]);
  acc.median_deg = median * 180.0 / std::numbers::pi;
  return acc;
}

}  // namespace dinemo
