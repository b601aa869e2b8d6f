#pragma once
/// \file
/// Pose parameterisations for refinement (Pose is generic over the Scalar: double or ceres::Jet).
///
///  - Pascal3DParameterization: one block x = (azimuth, elevation, theta, distance) (radians, CAD
///    units), T_cam_obj = ViewpointToPose(x). The object origin stays on the optical axis (the
///    principal point is fixed), as in NeMo. Euclidean, no manifold.
///  - Se3Parameterization: a unit quaternion block (x, y, z, w: Eigen's order, with
///    ceres::EigenQuaternionManifold) and a translation block, T_cam_obj = (q, t).
///
/// Each provides Pose<T>(params, R, t), PoseAndJacobian (R, t and ∂(vec R, t)/∂params in closed
/// form, the analytic costs' linearisation) and conversions to and from Rigid3d.

#include <ceres/manifold.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <numbers>

#include "dinemo/ceres/pose_estimator_options.hpp"
#include "dinemo/core/pose.hpp"
#include "dinemo/core/se3.hpp"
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
  /// R = Rx(π) Rz(θ) Rx(e − π/2) Rz(−a), t = −R C(a, e, d); column k of J is ∂(vec R, t)/∂x_k,
  /// from Rz(φ)' = Hat(z) Rz(φ) and Rx(φ)' = Hat(x) Rx(φ).
  static void PoseAndJacobian(double const* const* x, Mat3<double>& R, Vec3<double>& t,
                              Eigen::Matrix<double, 12, 4>& J) {
    const double a = x[0][0], e = x[0][1], theta = x[0][2], d = x[0][3];
    const Mat3<double> A = PascalToCvAxes<double>();
    const Mat3<double> Z = detail::Rz(theta), X = detail::Rx(e - std::numbers::pi / 2), Y = detail::Rz(-a);
    const Mat3<double> Hz = Hat(Vec3<double>(0, 0, 1)), Hx = Hat(Vec3<double>(1, 0, 0));
    R = A * Z * X * Y;
    const double ca = std::cos(a), sa = std::sin(a), ce = std::cos(e), se = std::sin(e);
    const Vec3<double> C_dir(ce * sa, -ce * ca, se);  // C / d
    t = -(R * (d * C_dir));
    const std::array<Mat3<double>, 4> dR{-(A * Z * X * Hz * Y), A * Z * Hx * X * Y, A * Hz * Z * X * Y,
                                         Mat3<double>::Zero()};
    const std::array<Vec3<double>, 4> dC{d * Vec3<double>(ce * ca, ce * sa, 0.0),
                                         d * Vec3<double>(-se * sa, se * ca, ce), Vec3<double>::Zero(), C_dir};
    for (int k = 0; k < 4; ++k) {
      const auto ku = static_cast<std::size_t>(k);
      J.col(k).head<9>() = dR[ku].reshaped();
      J.col(k).tail<3>() = -(dR[ku] * (d * C_dir)) - R * dC[ku];
    }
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
  /// R = I + s M(q) with s = 2/|q|² and M quadratic in q (the formula of Pose), t = x[1]; column k
  /// of J is ∂(vec R, t)/∂x_k: ∂R/∂q_k = (∂s/∂q_k) M + s ∂M/∂q_k, ∂t/∂t_k = e_k.
  static void PoseAndJacobian(double const* const* x, Mat3<double>& R, Vec3<double>& t,
                              Eigen::Matrix<double, 12, 7>& J) {
    const double qx = x[0][0], qy = x[0][1], qz = x[0][2], qw = x[0][3];
    const double n2 = qx * qx + qy * qy + qz * qz + qw * qw;
    const double s = 2.0 / n2;
    Mat3<double> M;
    M << -(qy * qy + qz * qz), qx * qy - qz * qw, qx * qz + qy * qw,  //
        qx * qy + qz * qw, -(qx * qx + qz * qz), qy * qz - qx * qw,   //
        qx * qz - qy * qw, qy * qz + qx * qw, -(qx * qx + qy * qy);
    R = Mat3<double>::Identity() + s * M;
    t << x[1][0], x[1][1], x[1][2];
    std::array<Mat3<double>, 4> dM;
    dM[0] << 0, qy, qz, qy, -2 * qx, -qw, qz, qw, -2 * qx;
    dM[1] << -2 * qy, qx, qw, qx, 0, qz, -qw, qz, -2 * qy;
    dM[2] << -2 * qz, -qw, qx, qw, -2 * qz, qy, qx, qy, 0;
    dM[3] << 0, -qz, qy, qz, 0, -qx, -qy, qx, 0;
    const double q[4] = {qx, qy, qz, qw};
    J.setZero();
    for (int k = 0; k < 4; ++k) {
      const Mat3<double> dR = (-2.0 * s * q[k] / n2) * M + s * dM[static_cast<std::size_t>(k)];
      J.col(k).head<9>() = dR.reshaped();
    }
    J.bottomRightCorner<3, 3>().setIdentity();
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
    int k = 0;
    for (int b = 0; b < Param::kNumBlocks; ++b)
      for (int i = 0; i < Param::kBlockSizes[b]; ++i, ++k) x[k] = params[b][i];
    Param::PoseAndJacobian(params, R, t, J);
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
