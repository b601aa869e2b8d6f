#pragma once
/// \file
/// Pose parameterisations for refinement, generic over the Scalar (double or ceres::Jet).
///
///  - Pascal3DParameterization: one block x = (azimuth, elevation, theta, distance) (radians, CAD
///    units), T_cam_obj = ViewpointToPose(x). The object origin stays on the optical axis (the
///    principal point is fixed), as in NeMo. Euclidean, no manifold.
///  - Se3Parameterization: a unit quaternion block (x, y, z, w: Eigen's order, with
///    ceres::EigenQuaternionManifold) and a translation block, T_cam_obj = (q, t).
///
/// Each provides Pose<T>(params, R, t) and conversions to and from Rigid3d; PoseJacobian gives
/// ∂(R, t)/∂params by one forward-mode pass, shared by every analytic cost at an evaluation point.

#include <ceres/jet.h>
#include <ceres/manifold.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <numbers>

#include "dinemo/ceres/pose_estimator_options.hpp"
#include "dinemo/core/pose.hpp"
#include "dinemo/core/viewpoint.hpp"

namespace dinemo::ceres_pose {

template <typename T>
using Mat3 = Eigen::Matrix<T, 3, 3>;
template <typename T>
using Vec3 = Eigen::Matrix<T, 3, 1>;

/// R_cam_obj, t_cam_obj of PASCAL3D+ (a, e, θ, d) without going through a quaternion (cheap for Jets).
template <typename T>
void ViewpointPoseMatrices(const T& a, const T& e, const T& theta, const T& d, Mat3<T>& R, Vec3<T>& t) {
  const Pascal3DViewpoint<T> vp{a, e, theta, d};
  R = PascalToCvAxes<T>() * ViewpointRotation(vp);
  t = -(R * ViewpointCameraCentre(vp));
}

struct Pascal3DParameterization {
  static constexpr int kNumBlocks = 1;
  static constexpr std::array<int, 2> kBlockSizes{4, 0};
  static constexpr int kNumParams = 4;

  template <typename T>
  static void Pose(T const* const* x, Mat3<T>& R, Vec3<T>& t) {
    ViewpointPoseMatrices(x[0][0], x[0][1], x[0][2], x[0][3], R, t);
  }
  static void FromPose(const Rigid3d& T_cam_obj, double* b0, double* /*b1*/) {
    const Pascal3DViewpointd vp = PoseToViewpoint(T_cam_obj);
    b0[0] = vp.azimuth;
    b0[1] = vp.elevation;
    b0[2] = vp.theta;
    b0[3] = vp.distance;
  }
  static ceres::Manifold* NewManifold(int /*block*/) { return nullptr; }
};

struct Se3Parameterization {
  static constexpr int kNumBlocks = 2;
  static constexpr std::array<int, 2> kBlockSizes{4, 3};
  static constexpr int kNumParams = 7;

  template <typename T>
  static void Pose(T const* const* x, Mat3<T>& R, Vec3<T>& t) {
    // q = (x, y, z, w), kept unit by the manifold. With 2/|q|² the formula is the rotation of
    // q/|q|, so it stays a rotation off the unit sphere (where finite differences step).
    const T qx = x[0][0], qy = x[0][1], qz = x[0][2], qw = x[0][3];
    const T n2 = qx * qx + qy * qy + qz * qz + qw * qw;
    const T s = T(2) / n2;
    R << T(1) - s * (qy * qy + qz * qz), s * (qx * qy - qz * qw), s * (qx * qz + qy * qw),
        s * (qx * qy + qz * qw), T(1) - s * (qx * qx + qz * qz), s * (qy * qz - qx * qw),
        s * (qx * qz - qy * qw), s * (qy * qz + qx * qw), T(1) - s * (qx * qx + qy * qy);
    t << x[1][0], x[1][1], x[1][2];
  }
  static void FromPose(const Rigid3d& T_cam_obj, double* b0, double* b1) {
    const Eigen::Quaterniond& q = T_cam_obj.rotation();
    b0[0] = q.x();
    b0[1] = q.y();
    b0[2] = q.z();
    b0[3] = q.w();
    for (int k = 0; k < 3; ++k) b1[k] = T_cam_obj.translation()[k];
  }
  static ceres::Manifold* NewManifold(int block) {
    return block == 0 ? new ceres::EigenQuaternionManifold : nullptr;
  }
};

/// Rigid3d of a parameter vector.
template <typename Param>
[[nodiscard]] Rigid3d ToPose(double const* const* x) {
  Mat3<double> R;
  Vec3<double> t;
  Param::Pose(x, R, t);
  return Rigid3d(R, t);
}

/// The pose at the parameters and ∂(vec R, t)/∂x: rows 0..8 are R(r, c) at 3c + r (column-major
/// vec), rows 9..11 are t; columns follow the parameter blocks in order.
template <typename Param>
struct PoseLinearization {
  static constexpr int N = Param::kNumParams;
  std::array<double, N> x{};
  Mat3<double> R;
  Vec3<double> t;
  Eigen::Matrix<double, 12, N> J;
  bool valid = false;

  void Compute(double const* const* params) {
    using J_t = ceres::Jet<double, N>;
    std::array<std::array<J_t, 4>, 2> jx{};
    J_t const* ptrs[2] = {jx[0].data(), jx[1].data()};
    int k = 0;
    for (int b = 0; b < Param::kNumBlocks; ++b)
      for (int i = 0; i < Param::kBlockSizes[b]; ++i, ++k) {
        x[k] = params[b][i];
        jx[b][i] = J_t(params[b][i], k);
      }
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
    valid = true;
  }
  [[nodiscard]] bool Matches(double const* const* params) const {
    if (!valid) return false;
    int k = 0;
    for (int b = 0; b < Param::kNumBlocks; ++b)
      for (int i = 0; i < Param::kBlockSizes[b]; ++i, ++k)
        if (x[k] != params[b][i]) return false;
    return true;
  }
  /// ∂P/∂x (3 × N) for the object point X, P = R X + t.
  [[nodiscard]] Eigen::Matrix<double, 3, N> PointJacobian(const Eigen::Vector3d& X) const {
    Eigen::Matrix<double, 3, N> d = J.template bottomRows<3>();
    for (int c = 0; c < 3; ++c) d += X[c] * J.template middleRows<3>(3 * c);
    return d;
  }
};

/// `fn.template operator()<Param>()` with the parameterisation type that `p` names: one dispatch
/// from the runtime option to the compile-time Param for every refinement stage.
template <typename Fn>
decltype(auto) WithParameterization(PoseParameterization p, Fn&& fn) {
  if (p == PoseParameterization::kPascal3D) return fn.template operator()<Pascal3DParameterization>();
  return fn.template operator()<Se3Parameterization>();
}

}  // namespace dinemo::ceres_pose
