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

#include <ceres/gradient_problem.h>
#include <ceres/manifold.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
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
    // Products of two 3 × 3 matrices only (one Eigen expression type: cheap to compile).
    const Mat3<double> A = PascalToCvAxes<double>();
    const Mat3<double> Hz = Hat(Vec3<double>(0, 0, 1)), Hx = Hat(Vec3<double>(1, 0, 0));
    const Mat3<double> Z = detail::Rz(theta), X = detail::Rx(e - std::numbers::pi / 2), Y = detail::Rz(-a);
    const Mat3<double> AZ = A * Z, AZX = AZ * X, XY = X * Y, HzY = Hz * Y, HxXY = Hx * XY, AHz = A * Hz;
    const Mat3<double> AHzZ = AHz * Z;
    R = AZX * Y;
    std::array<Mat3<double>, 4> dR{AZX * HzY, AZ * HxXY, AHzZ * XY, Mat3<double>::Zero()};
    dR[0] *= -1.0;
    const double ca = std::cos(a), sa = std::sin(a), ce = std::cos(e), se = std::sin(e);
    const Vec3<double> C(d * ce * sa, -d * ce * ca, d * se);
    const std::array<Vec3<double>, 4> dC{Vec3<double>(d * ce * ca, d * ce * sa, 0.0),
                                         Vec3<double>(-d * se * sa, d * se * ca, d * ce), Vec3<double>::Zero(),
                                         Vec3<double>(ce * sa, -ce * ca, se)};
    t = R * C;
    t *= -1.0;
    for (std::size_t k = 0; k < 4; ++k) {
      const Vec3<double> dRC = dR[k] * C, RdC = R * dC[k];
      for (int i = 0; i < 9; ++i) J(i, static_cast<int>(k)) = dR[k].data()[i];  // column-major vec
      for (int i = 0; i < 3; ++i) J(9 + i, static_cast<int>(k)) = -(dRC[i] + RdC[i]);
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
    for (int c = 0; c < 3; ++c)
      for (int r = 0; r < 3; ++r) R(r, c) = (r == c ? 1.0 : 0.0) + s * M(r, c);
    t << x[1][0], x[1][1], x[1][2];
    std::array<Mat3<double>, 4> dM;
    dM[0] << 0, qy, qz, qy, -2 * qx, -qw, qz, qw, -2 * qx;
    dM[1] << -2 * qy, qx, qw, qx, 0, qz, -qw, qz, -2 * qy;
    dM[2] << -2 * qz, -qw, qx, qw, -2 * qz, qy, qx, qy, 0;
    dM[3] << 0, -qz, qy, qz, 0, -qx, -qy, qx, 0;
    const double q[4] = {qx, qy, qz, qw};
    J.setZero();
    for (int k = 0; k < 4; ++k) {
      const double ds = -2.0 * s * q[k] / n2;
      const double* dMk = dM[static_cast<std::size_t>(k)].data();
      for (int i = 0; i < 9; ++i) J(i, k) = ds * M.data()[i] + s * dMk[i];  // column-major vec
    }
    for (int i = 0; i < 3; ++i) J(9 + i, 4 + i) = 1.0;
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

/// The SE(3) blocks stored one after the other, (q, t) with q = (x, y, z, w): Eigen's quaternion
/// manifold on q, Euclidean on t. What ceres::ProductManifold of the two gives, in closed form
/// and compiled once (the product's variadic template costs a header-only consumer more).
class QuaternionTranslationManifold final : public ceres::Manifold {
 public:
  [[nodiscard]] int AmbientSize() const override { return 7; }
  [[nodiscard]] int TangentSize() const override { return 6; }
  bool Plus(const double* x, const double* delta, double* x_plus_delta) const override {
    for (int k = 4; k < 7; ++k) x_plus_delta[k] = x[k] + delta[k - 1];
    return q_.Plus(x, delta, x_plus_delta);
  }
  /// 7 × 6, row-major.
  bool PlusJacobian(const double* x, double* jacobian) const override {
    std::array<double, 12> jq{};
    if (!q_.PlusJacobian(x, jq.data())) return false;
    WithTranslation(jq.data(), 4, 3, jacobian);
    return true;
  }
  bool Minus(const double* y, const double* x, double* y_minus_x) const override {
    for (int k = 4; k < 7; ++k) y_minus_x[k - 1] = y[k] - x[k];
    return q_.Minus(y, x, y_minus_x);
  }
  /// 6 × 7, row-major.
  bool MinusJacobian(const double* x, double* jacobian) const override {
    std::array<double, 12> jq{};
    if (!q_.MinusJacobian(x, jq.data())) return false;
    WithTranslation(jq.data(), 3, 4, jacobian);
    return true;
  }

 private:
  /// [jq 0; 0 I₃] (row-major) from the quaternion block's rows × cols Jacobian jq.
  static void WithTranslation(const double* jq, int rows, int cols, double* out) {
    const int n = cols + 3;
    std::fill(out, out + (rows + 3) * n, 0.0);
    for (int r = 0; r < rows; ++r)
      for (int c = 0; c < cols; ++c) out[n * r + c] = jq[cols * r + c];
    for (int k = 0; k < 3; ++k) out[n * (rows + k) + cols + k] = 1.0;
  }
  ceres::EigenQuaternionManifold q_;
};

/// ∂(vec R, t)/∂x of a chart's n ≤ 7 parameters (PoseLinearization's rows).
using PoseJacobian = Eigen::Matrix<double, 12, Eigen::Dynamic, 0, 12, 7>;

/// The parameterisation that a refinement runs in, chosen at run time: its blocks and the
/// formulas of Pascal3DParameterization or Se3Parameterization behind them. Every stage and cost
/// takes a chart rather than a Param type, so each is compiled once for both (a header-only
/// consumer compiles every stage; docs/architecture.md).
class PoseChart {
 public:
  explicit PoseChart(PoseParameterization kind = PoseParameterization::kPascal3D) : kind_(kind) {}

  [[nodiscard]] PoseParameterization kind() const { return kind_; }
  [[nodiscard]] bool IsSe3() const { return kind_ == PoseParameterization::kSe3; }
  [[nodiscard]] int NumBlocks() const { return IsSe3() ? Se3Parameterization::kNumBlocks : 1; }
  [[nodiscard]] int BlockSize(int block) const {
    const auto b = static_cast<std::size_t>(block);
    return IsSe3() ? Se3Parameterization::kBlockSizes[b] : Pascal3DParameterization::kBlockSizes[b];
  }
  [[nodiscard]] int NumParams() const {
    return IsSe3() ? Se3Parameterization::kNumParams : Pascal3DParameterization::kNumParams;
  }

  void PoseAndJacobian(double const* const* x, Mat3<double>& R, Vec3<double>& t, PoseJacobian& J) const {
    if (IsSe3()) {
      Eigen::Matrix<double, 12, 7> Jf;
      Se3Parameterization::PoseAndJacobian(x, R, t, Jf);
      J.resize(12, 7);
      std::copy_n(Jf.data(), 12 * 7, J.data());
    } else {
      Eigen::Matrix<double, 12, 4> Jf;
      Pascal3DParameterization::PoseAndJacobian(x, R, t, Jf);
      J.resize(12, 4);
      std::copy_n(Jf.data(), 12 * 4, J.data());
    }
  }
  [[nodiscard]] Rigid3d ToPose(double const* const* x) const {
    Mat3<double> R;
    Vec3<double> t;
    if (IsSe3())
      Se3Parameterization::Pose(x, R, t);
    else
      Pascal3DParameterization::Pose(x, R, t);
    return Rigid3d(R, t);
  }
  /// The blocks of T_cam_obj (b1 is not written for one block).
  void FromPose(const Rigid3d& T_cam_obj, double* b0, double* b1) const {
    if (IsSe3())
      Se3Parameterization::FromPose(T_cam_obj, b0, b1);
    else
      Pascal3DParameterization::FromPose(T_cam_obj, b0, b1);
  }
  /// The manifold of one block in a ceres::Problem (null: Euclidean); the caller owns it.
  [[nodiscard]] ceres::Manifold* NewManifold(int block) const {
    return IsSe3() ? Se3Parameterization::NewManifold(block) : nullptr;
  }
  /// A ceres::GradientProblem of `f` (which it takes ownership of) on all blocks stored one after
  /// the other, with their joint manifold (none for PASCAL3D+).
  [[nodiscard]] std::unique_ptr<ceres::GradientProblem> NewGradientProblem(ceres::FirstOrderFunction* f) const {
    if (!IsSe3()) return std::make_unique<ceres::GradientProblem>(f);
    return std::make_unique<ceres::GradientProblem>(f, new QuaternionTranslationManifold);
  }

 private:
  PoseParameterization kind_;
};

/// The pose at a chart's parameters and ∂(vec R, t)/∂x: rows 0..8 are R(r, c) at 3c + r
/// (column-major vec), rows 9..11 are t; columns follow the parameter blocks in order.
struct PoseLinearization {
  std::array<double, 7> x{};
  int n = 0;
  Mat3<double> R;
  Vec3<double> t;
  PoseJacobian J;
  bool valid = false;

  void Compute(const PoseChart& chart, double const* const* params) {
    n = 0;
    for (int b = 0; b < chart.NumBlocks(); ++b)
      for (int i = 0; i < chart.BlockSize(b); ++i, ++n) x[static_cast<std::size_t>(n)] = params[b][i];
    chart.PoseAndJacobian(params, R, t, J);
    valid = true;
  }
  /// Whether this linearisation is at `params` (of a chart with the same blocks).
  [[nodiscard]] bool Matches(const PoseChart& chart, double const* const* params) const {
    if (!valid) return false;
    int k = 0;
    for (int b = 0; b < chart.NumBlocks(); ++b)
      for (int i = 0; i < chart.BlockSize(b); ++i, ++k)
        if (x[static_cast<std::size_t>(k)] != params[b][i]) return false;
    return k == n;
  }
  /// ∂P/∂x (3 × n) for the object point X, P = R X + t.
  [[nodiscard]] Eigen::Matrix<double, 3, Eigen::Dynamic, 0, 3, 7> PointJacobian(const Eigen::Vector3d& X) const {
    Eigen::Matrix<double, 3, Eigen::Dynamic, 0, 3, 7> d(3, n);
    for (int k = 0; k < n; ++k)
      for (int r = 0; r < 3; ++r) d(r, k) = J(9 + r, k) + X[0] * J(r, k) + X[1] * J(3 + r, k) + X[2] * J(6 + r, k);
    return d;
  }
  /// ∂f/∂x (n values into `grad`) of a function whose gradient in (vec R, t) is g (J's rows).
  void Pullback(const Eigen::Matrix<double, 12, 1>& g, double* grad) const {
    for (int k = 0; k < n; ++k) {
      double sum = 0.0;
      for (int i = 0; i < 12; ++i) sum += J(i, k) * g[i];
      grad[k] = sum;
    }
  }
};

/// Zeroes a ceres::CostFunction's per-block Jacobians of `rows` residuals; null blocks are skipped.
inline void ZeroJacobians(const PoseChart& chart, int rows, double** jacobians) {
  for (int b = 0; b < chart.NumBlocks(); ++b)
    if (jacobians[b]) std::fill(jacobians[b], jacobians[b] + rows * chart.BlockSize(b), 0.0);
}

/// Writes ∂r/∂x of residual `row` (n values, blocks in order) into a ceres::CostFunction's
/// per-block Jacobians (row-major, one row per residual); null blocks are skipped.
inline void ScatterJacobianRow(const PoseChart& chart, const double* dr_dx, int row, double** jacobians) {
  int col0 = 0;
  for (int b = 0; b < chart.NumBlocks(); ++b) {
    const int nb = chart.BlockSize(b);
    if (jacobians[b])
      for (int j = 0; j < nb; ++j) jacobians[b][row * nb + j] = dr_dx[col0 + j];
    col0 += nb;
  }
}

}  // namespace dinemo::ceres_pose
