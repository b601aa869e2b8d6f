#pragma once
/// \file
/// The exact loss L (likelihood/pose_loss.hpp) and its gradient in the parameters of a pose
/// parameterisation (parameterization.hpp), by the chain rule through the closed-form ∂(R, t)/∂x.

#include <Eigen/Core>

#include "dinemo/ceres/parameterization.hpp"
#include "dinemo/core/pose.hpp"
#include "dinemo/core/se3.hpp"
#include "dinemo/likelihood/pose_loss.hpp"

namespace dinemo {

/// L at the pose (R, t) and ∂L/∂x into `grad` (J.cols() values; may be null), where column k of
/// J is ∂(vec R, t)/∂x_k (PoseLinearization's rows). The left-perturbation gradient (∇_ρ, ∇_φ) of
/// PoseLoss maps to x by ∂L/∂x_k = ∇_ρ · (∂t/∂x_k − φ_k × t) + ∇_φ · φ_k, φ_k = vee(∂R/∂x_k Rᵀ).
template <int Dim>
double LossAndGradientOfPose(PoseLoss<Dim>& loss, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                             const ceres_pose::PoseJacobian& J, double* grad, bool smooth = false) {
  Eigen::Matrix<double, 6, 1> g6;
  const double value = smooth ? loss.SmoothLossAndGradient(Rigid3d(R, t), grad ? &g6 : nullptr)
                              : loss.LossAndGradient(Rigid3d(R, t), grad ? &g6 : nullptr);
  if (!grad) return value;
  for (Eigen::Index k = 0; k < J.cols(); ++k) {
    const Eigen::Matrix3d dR = J.col(k).head<9>().reshaped(3, 3);
    const Eigen::Vector3d phi = Vee(Eigen::Matrix3d(dR * R.transpose()));
    const Eigen::Vector3d rho = J.col(k).tail<3>() - phi.cross(t);
    grad[k] = g6.head<3>().dot(rho) + g6.tail<3>().dot(phi);
  }
  return value;
}

/// L at the parameters x of `chart` (its blocks one after the other, chart.NumParams() values)
/// and ∂L/∂x into `grad` (may be null).
template <int Dim>
double LossAndGradientIn(PoseLoss<Dim>& loss, const ceres_pose::PoseChart& chart, const double* x, double* grad,
                         bool smooth = false) {
  const double* blocks[2] = {x, x + chart.BlockSize(0)};
  ceres_pose::PoseLinearization lin;
  lin.Compute(chart, blocks);
  return LossAndGradientOfPose(loss, lin.R, lin.t, lin.J, grad, smooth);
}

}  // namespace dinemo
