#pragma once
// Autodiff twins of the refinement's closed-form derivatives, for the tests only: Ceres' Jets
// run through the same Scalar-generic formulas (Param::Pose, BilinearSampler's Jet overload),
// so the analytic Jacobians are checked against an independent forward-mode pass.
#include <ceres/jet.h>

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <type_traits>
#include <vector>

#include "dinemo/ceres/cost_functions.hpp"
#include "dinemo/ceres/parameterization.hpp"

namespace dinemo::ceres_pose {

/// R, t and ∂(vec R, t)/∂x of `Param` at the blocks `params` by one forward-mode pass through
/// Param::Pose<Jet>: the twin of Param::PoseAndJacobian.
template <typename Param>
void JetPoseAndJacobian(double const* const* params, Mat3<double>& R, Vec3<double>& t,
                        Eigen::Matrix<double, 12, Param::kNumParams>& J) {
  using J_t = ceres::Jet<double, Param::kNumParams>;
  std::array<std::array<J_t, 4>, 2> jx{};
  J_t const* ptrs[2] = {jx[0].data(), jx[1].data()};
  int k = 0;
  for (int b = 0; b < Param::kNumBlocks; ++b)
    for (int i = 0; i < Param::kBlockSizes[static_cast<std::size_t>(b)]; ++i, ++k)
      jx[static_cast<std::size_t>(b)][static_cast<std::size_t>(i)] = J_t(params[b][i], k);
  Mat3<J_t> Rj;
  Vec3<J_t> tj;
  Param::Pose(ptrs, Rj, tj);
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < 3; ++r) {
      R(r, c) = Rj(r, c).a;
      J.row(3 * c + r) = Rj(r, c).v.transpose();
    }
  for (int r = 0; r < 3; ++r) {
    t(r) = tj(r).a;
    J.row(9 + r) = tj(r).v.transpose();
  }
}

/// Autodiff twin of VertexFeatureCost: use with
/// ceres::AutoDiffCostFunction<VertexFeatureFunctor<P>, ceres::DYNAMIC, sizes...>(f, D).
template <typename Param>
struct VertexFeatureFunctor {
  const BilinearSampler<float>* sampler;
  PinholeCamera<double> camera;
  Eigen::Vector3d X;
  const float* feature;
  const std::uint8_t* visible;
  double weight = 1.0;
  mutable std::vector<double> scratch;

  template <typename T>
  bool Eval(T const* const* x, T* residuals) const {
    const int D = sampler->dim();
    Mat3<T> R;
    Vec3<T> t;
    Param::Pose(x, R, t);
    const Vec3<T> P = R * X.cast<T>() + t;
    if (!*visible || !(P.z() > T(kMinDepth))) {
      for (int k = 0; k < D; ++k) residuals[k] = T(0);
      return true;
    }
    const T u = T(camera.fx) * P.x() / P.z() + T(camera.cx);
    const T v = T(camera.fy) * P.y() / P.z() + T(camera.cy);
    if constexpr (std::is_same_v<T, double>) {
      sampler->Evaluate(u, v, residuals);
    } else {
      scratch.resize(static_cast<std::size_t>(3 * D));
      sampler->Evaluate(u, v, residuals, scratch.data());
    }
    for (int k = 0; k < D; ++k) residuals[k] = T(weight) * (residuals[k] - T(double(feature[k])));
    return true;
  }
  template <typename T>
  bool operator()(const T* x0, T* residuals) const {
    const T* xs[1] = {x0};
    return Eval(xs, residuals);
  }
  template <typename T>
  bool operator()(const T* x0, const T* x1, T* residuals) const {
    const T* xs[2] = {x0, x1};
    return Eval(xs, residuals);
  }
};

}  // namespace dinemo::ceres_pose
