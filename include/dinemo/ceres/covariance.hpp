#pragma once
/// \file
/// Pose uncertainty from a refinement problem: standard deviations of azimuth, elevation and
/// theta, the one covariance routine of the estimator.

#include <ceres/covariance.h>
#include <ceres/problem.h>

#include <Eigen/Core>
#include <cmath>
#include <numbers>
#include <utility>
#include <vector>

namespace dinemo {

/// Std of (azimuth, elevation, theta) in degrees from ceres::Covariance (dense SVD,
/// pseudo-inverse) of the 4-value PASCAL3D+ block `x` of `problem`, scaled by the residual
/// variance 2·cost/(m − 4), m = `num_residuals`. NaN where the covariance cannot be computed or
/// m ≤ 4.
inline Eigen::Vector3d ViewpointStdDegrees(ceres::Problem& problem, const double* x, double cost,
                                           int num_residuals) {
  Eigen::Vector3d out = Eigen::Vector3d::Constant(std::nan(""));
  // No residual reached the pose (an empty mask): Ceres would abort on the unknown block.
  if (!problem.HasParameterBlock(x) || num_residuals <= 4) return out;
  ceres::Covariance::Options co;
  co.algorithm_type = ceres::DENSE_SVD;
  co.null_space_rank = -1;
  ceres::Covariance cov(co);
  const std::vector<std::pair<const double*, const double*>> pairs{{x, x}};
  if (!cov.Compute(pairs, &problem)) return out;
  Eigen::Matrix<double, 4, 4, Eigen::RowMajor> c;
  cov.GetCovarianceBlock(x, x, c.data());
  const double sigma2 = num_residuals > 4 ? 2.0 * cost / (num_residuals - 4) : std::nan("");
  for (int k = 0; k < 3; ++k) out[k] = std::sqrt(c(k, k) * sigma2) * 180.0 / std::numbers::pi;
  return out;
}

}  // namespace dinemo
