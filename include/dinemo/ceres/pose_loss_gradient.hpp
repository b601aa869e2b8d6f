#pragma once
/// \file
/// The exact loss L (likelihood/pose_loss.hpp) and its gradient in the parameters of a pose
/// parameterisation (parameterization.hpp), by the chain rule through ceres::Jet.

#include <ceres/jet.h>

#include <Eigen/Core>
#include <array>
#include <cstddef>

#include "dinemo/ceres/parameterization.hpp"
#include "dinemo/core/pose.hpp"
#include "dinemo/core/se3.hpp"
#include "dinemo/likelihood/pose_loss.hpp"

namespace dinemo {

/// L at the pose (R, t) given as Jets over N parameters x, and ∂L/∂x into `grad` (N values; may
/// be null). The left-perturbation gradient (∇_ρ, ∇_φ) of PoseLoss maps to x by
/// ∂L/∂x_k = ∇_ρ · (∂t/∂x_k − φ_k × t) + ∇_φ · φ_k, φ_k = vee(∂R/∂x_k Rᵀ).
template <int N, int Dim>
double LossAndGradientOfJets(PoseLoss<Dim>& loss, const ceres_pose::Mat3<ceres::Jet<double, N>>& R,
                             const ceres_pose::Vec3<ceres::Jet<double, N>>& t, double* grad) {
  Eigen::Matrix3d Rd;
  Eigen::Vector3d td;
  for (int i = 0; i < 3; ++i) {
    td[i] = t[i].a;
    for (int j = 0; j < 3; ++j) Rd(i, j) = R(i, j).a;
  }
  Eigen::Matrix<double, 6, 1> g6;
  const double value = loss.LossAndGradient(Rigid3d(Rd, td), grad ? &g6 : nullptr);
  if (!grad) return value;
  for (int k = 0; k < N; ++k) {
    Eigen::Matrix3d dR;
    Eigen::Vector3d dt;
    for (int i = 0; i < 3; ++i) {
      dt[i] = t[i].v[k];
      for (int j = 0; j < 3; ++j) dR(i, j) = R(i, j).v[k];
    }
    const Eigen::Vector3d phi = Vee(Eigen::Matrix3d(dR * Rd.transpose()));
    const Eigen::Vector3d rho = dt - phi.cross(td);
    grad[k] = g6.head<3>().dot(rho) + g6.tail<3>().dot(phi);
  }
  return value;
}

/// L at the parameters x of `Param` (its blocks one after the other, Param::kNumParams values)
/// and ∂L/∂x into `grad` (may be null).
template <typename Param, int Dim>
double LossAndGradientIn(PoseLoss<Dim>& loss, const double* x, double* grad) {
  using J = ceres::Jet<double, Param::kNumParams>;
  std::array<J, Param::kNumParams> xj;
  for (int k = 0; k < Param::kNumParams; ++k) xj[static_cast<std::size_t>(k)] = J(x[k], k);
  const J* blocks[2] = {xj.data(), xj.data() + Param::kBlockSizes[0]};
  ceres_pose::Mat3<J> R;
  ceres_pose::Vec3<J> t;
  Param::Pose(blocks, R, t);
  return LossAndGradientOfJets<Param::kNumParams>(loss, R, t, grad);
}

}  // namespace dinemo
