#pragma once
/// \file
/// NeMo's refinement: Adam on the camera centre and theta (C, θ) with the exact loss L and its
/// gradient, re-rasterising every step (Wang et al., ICLR 2021).

#include <ceres/jet.h>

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
    using J = ceres::Jet<double, 4>;
    const J C0(x[0], 0), C1(x[1], 1), C2(x[2], 2), th(x[3], 3);
    ceres_pose::Mat3<J> R;
    ceres_pose::Vec3<J> t;
    using std::atan2;
    using std::sqrt;
    const J d = sqrt(C0 * C0 + C1 * C1 + C2 * C2);
    ceres_pose::ViewpointPoseMatrices(atan2(C0, -C1), atan2(C2, sqrt(C0 * C0 + C1 * C1)), th, d, R, t);
    Eigen::Vector4d g;
    LossAndGradientOfJets<4>(loss, R, t, g.data());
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
