#pragma once
/// \file
/// NeMo's refinement: Adam on the camera centre and theta (C, θ) with the exact loss L and its
/// gradient, re-rasterising every step (Wang et al., ICLR 2021).

#include <Eigen/Core>
#include <cmath>

#include "dinemo/ceres/parameterization.hpp"
#include "dinemo/ceres/pose_estimator_options.hpp"
#include "dinemo/ceres/pose_loss_gradient.hpp"
#include "dinemo/core/viewpoint.hpp"
#include "dinemo/likelihood/pose_loss.hpp"

namespace dinemo {

/// Adam from T0 with `options` (lr decayed by `decay` every `decay_every` steps); the result
/// carries L at the last step's pose.
template <int Dim>
PoseEstimate RefineAdam(PoseLoss<Dim>& loss, const Rigid3d& T0, const AdamOptions& options) {
  const auto& a = options;
  const Pascal3DViewpointd vp0 = PoseToViewpoint(T0);
  Eigen::Vector4d x;  // C_x, C_y, C_z, θ
  // Not `x << C, θ`: GCC 12 with AVX reads that 3-vector temporary as a 4-wide load (-Warray-bounds).
  x.head<3>() = ViewpointCameraCentre(vp0);
  x[3] = vp0.theta;
  Eigen::Vector4d m = Eigen::Vector4d::Zero(), v = Eigen::Vector4d::Zero();
  double lr = a.lr;
  for (int step = 0; step < a.steps; ++step) {
    if (step > 0 && step % a.decay_every == 0) lr *= a.decay;
    // (a, e, θ, d) of (C, θ) and M = ∂(a, e, θ, d)/∂(C, θ); then ∂(R, t)/∂(C, θ) = J M.
    const double rho2 = x[0] * x[0] + x[1] * x[1], rho = std::sqrt(rho2);
    const double d2 = rho2 + x[2] * x[2], d = std::sqrt(d2);
    const double vp[4] = {std::atan2(x[0], -x[1]), std::atan2(x[2], rho), x[3], d};
    Eigen::Matrix4d M;
    M << -x[1] / rho2, x[0] / rho2, 0, 0,                                   //
        -x[2] * x[0] / (d2 * rho), -x[2] * x[1] / (d2 * rho), rho / d2, 0,  //
        0, 0, 0, 1,                                                         //
        x[0] / d, x[1] / d, x[2] / d, 0;
    const double* blocks[1] = {vp};
    Eigen::Matrix3d R;
    Eigen::Vector3d t;
    Eigen::Matrix<double, 12, 4> J;
    ceres_pose::Pascal3DParameterization::PoseAndJacobian(blocks, R, t, J);
    Eigen::Vector4d g;
    LossAndGradientOfPose(loss, R, t, ceres_pose::PoseJacobian(J * M), g.data());
    m = a.beta1 * m + (1 - a.beta1) * g;
    v = a.beta2 * v + (1 - a.beta2) * g.cwiseProduct(g);
    const double bc1 = 1 - std::pow(a.beta1, step + 1), bc2 = 1 - std::pow(a.beta2, step + 1);
    x -= lr * (m / bc1).cwiseQuotient(((v / bc2).cwiseSqrt().array() + a.epsilon).matrix());
  }
  const double d = x.head<3>().norm();
  const Pascal3DViewpointd vp{std::atan2(x[0], -x[1]), std::atan2(x[2], std::hypot(x[0], x[1])), x[3], d};
  PoseEstimate e;
  e.T_cam_obj = ViewpointToPose(vp);
  e.loss = loss.Loss(e.T_cam_obj);
  e.iterations = a.steps;
  return e;
}

}  // namespace dinemo
